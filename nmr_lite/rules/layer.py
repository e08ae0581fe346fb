"""The project's rules as one layer on top of a refinement network, with one switch.

A network as published (:class:`~nmr_lite.nmr.model.NMR`,
:class:`~nmr_lite.baselines.neural_subdivision.NeuralSubdivision`) moves every new vertex as it was trained;
:class:`~nmr_lite.rules.layer.Ruled` adds the rules its checkpoint records: ``"thin-rings"``,
``"bounded-inputs"``, ``"flat-rings"`` on the filter (:mod:`nmr_lite.rules.domain`,
:mod:`nmr_lite.rules.flat_half_flaps`), ``"planar-faces"``, ``"faceted-cylinders"``, ``"curved-rims"`` on a
CAD part's new vertices (:mod:`nmr_lite.rules.cad`). The switch ``rules=``: ``"all"`` (the default), ``"none"``
(the network as published) or names. What each does: ``docs/reference.md``, "The rules".
"""

from typing import NamedTuple

import numpy as np
import torch

from nmr_lite.arguments import ArgumentError
from nmr_lite.baselines.neural_subdivision import NeuralSubdivision
from nmr_lite.nmr.descriptor import feature_dim
from nmr_lite.nmr.model import NMR, RefinementNetwork
from nmr_lite.rules.cad import CAD_RULES, Cells, child_cells, facet_cells, flat_labels, keep_to_pieces
from nmr_lite.rules.domain import FILTER_RULES, checked_domain, extend_filter
from nmr_lite.rules.flat_half_flaps import planar_displacements

RULES = FILTER_RULES + CAD_RULES
"""Every rule's name, in the order they act."""


def available_rules(network, settings):
    """``(possible, recorded)``, tuples of rule names: what ``network`` can apply, and what ``"all"`` means.

    ``settings`` (dict) is what a checkpoint records: ``{"domain": ...}`` (NMR), ``{"flattest": ...}`` (neural
    subdivision) or nothing. The CAD rules need nothing recorded, so ``recorded`` may be empty while
    ``possible`` is not (the authors' checkpoints).

    Examples
    --------
    >>> available_rules(NMR(), {})
    (('planar-faces', 'faceted-cylinders', 'curved-rims'), ())
    >>> available_rules(NeuralSubdivision(), {"flattest": 1e-3})
    (('flat-rings',), ('flat-rings',))
    """
    if isinstance(network, NeuralSubdivision):
        possible = ("flat-rings",) if "flattest" in settings else ()
        return possible, possible
    if isinstance(network, NMR) and network.features != "meshcnn":
        if "domain" in settings:
            return RULES, RULES
        return CAD_RULES, ()
    return (), ()


def select_rules(rules, network, settings, name="the network"):
    """The names (tuple of str, in :data:`~nmr_lite.rules.layer.RULES`' order) ``rules`` turns on for ``network``.

    Parameters
    ----------
    rules : "all", "none", str or sequence of str
        Every rule recorded, none, or names (a str may join them with commas).
    network : torch.nn.Module
    settings : dict
        As :func:`~nmr_lite.rules.layer.available_rules` takes it.
    name : str
        The network's name, for error messages.

    Raises
    ------
    nmr_lite.arguments.ArgumentError
        For an unknown name, or a rule the network cannot apply.

    Examples
    --------
    >>> select_rules("curved-rims,planar-faces", NMR(), {})
    ('planar-faces', 'curved-rims')
    >>> select_rules("all", NMR(), {}), select_rules(["none"], NMR(), {})
    ((), ())
    """
    if isinstance(rules, str):
        rules = [r.strip() for r in rules.split(",") if r.strip()]
    if not isinstance(rules, (list, tuple)) or not all(isinstance(r, str) for r in rules):
        raise ArgumentError(f"rules must be 'all', 'none' or a list of rule names, got {rules!r}")
    possible, recorded = available_rules(network, settings)
    if list(rules) in (["all"], ["none"]):
        return recorded if rules[0] == "all" else ()
    unknown = [r for r in rules if r not in RULES]
    if unknown:
        raise ArgumentError(f"unknown rule {unknown[0]!r}; choose 'all', 'none' or names of {', '.join(RULES)}")
    missing = [r for r in rules if r not in possible]
    if missing:
        why = ("its checkpoint records no filter domain" if isinstance(network, NMR) and missing[0] in FILTER_RULES
               else "it has no such rule")
        raise ArgumentError(f"rule {missing[0]!r} does not apply to {name}: {why}; it can apply "
                            f"{', '.join(possible) or 'no rule'}")
    return tuple(r for r in RULES if r in rules)


def with_rules(network, rules="all", settings=None):
    """``network`` with the ``rules`` on top: a :class:`~nmr_lite.rules.layer.Ruled`, or the network itself for none.

    ``network`` may be a Ruled: its rules are chosen anew (the same Ruled back if they and the settings are
    unchanged). ``rules`` as :func:`~nmr_lite.rules.layer.select_rules` takes them; ``settings`` (dict) what the
    rules need, by default a Ruled's own. Raises as select_rules does.

    Examples
    --------
    >>> type(with_rules(NMR(), "planar-faces")).__name__, type(with_rules(NMR(), "none")).__name__
    ('Ruled', 'NMR')
    """
    given = network if isinstance(network, Ruled) else None
    if given is not None:
        settings = given.settings if settings is None else settings
        network = given.network
    settings = dict(settings or {})
    names = select_rules(rules, network, settings, getattr(network, "name", type(network).__name__))
    if not names:
        return network
    if given is not None and names == given.rules and settings == given.settings:
        return given  # the same rules: the same wrapper, not a copy
    return Ruled(network, settings, names).train(network.training)


class RuleState(NamedTuple):
    """What a :class:`~nmr_lite.rules.layer.Ruled` NMR network carries from one level to the next.

    Attributes
    ----------
    positions : (nV, 3) float tensor
    cells : nmr_lite.rules.cad.Cells or None
        The input's :func:`~nmr_lite.rules.cad.facet_cells`, followed through the levels; None without CAD rules.
    flats : (nF,) int64 array or None
        Each face's flat face (:func:`~nmr_lite.rules.cad.flat_labels`), followed likewise.

    Examples
    --------
    >>> RuleState(torch.zeros(4, 3)).cells is None
    True
    """

    positions: torch.Tensor
    cells: Cells = None
    flats: np.ndarray = None


class Ruled(RefinementNetwork):
    """A refinement network with the project's rules on top (:data:`~nmr_lite.rules.layer.RULES`).

    Parameters
    ----------
    network : NMR or NeuralSubdivision
        The network as published; held as ``network``, unchanged.
    settings : dict
        ``{"domain": FilterDomain or dict}`` for rules 1-3 of NMR, ``{"flattest": float}`` for neural
        subdivision's; the CAD rules need nothing.
    rules : sequence of str
        Checked by :func:`~nmr_lite.rules.layer.select_rules` (raises its ArgumentError).

    Examples
    --------
    >>> import trimesh; prism = trimesh.creation.cylinder(1.0, 2.0, sections=12)
    >>> ruled = Ruled(NMR(), {}, ["planar-faces", "faceted-cylinders"])
    >>> with torch.no_grad():
    ...     (P,) = ruled(torch.as_tensor(prism.vertices), prism.faces, levels=1)
    >>> top = prism.vertices[:, 2].max()
    >>> bool((abs(P[P[:, 2] > top - 1e-9, 2] - top) < 1e-12).all())  # the caps stay in their planes
    True
    """

    def __init__(self, network, settings, rules):
        super().__init__()
        self.network = network
        self.settings = dict(settings)
        self.rules = select_rules(list(rules), network, self.settings, getattr(network, "name", "the network"))
        self.name = getattr(network, "name", type(network).__name__)
        self.metadata = getattr(network, "metadata", {})
        domain = self.settings.get("domain")
        self.domain = None if domain is None else checked_domain(domain, feature_dim(network.features))
        self.filter_rules = tuple(r for r in self.rules if r in FILTER_RULES)
        self.cad_rules = tuple(r for r in self.rules if r in CAD_RULES)

    @property
    def boundary(self):
        """Whether the network refines meshes with boundary."""
        return getattr(self.network, "boundary", False)

    def _hook(self):
        """Neural subdivision's flat-half-flap rule as the network's hook (None without it)."""
        if "flat-rings" not in self.rules:
            return None
        flattest = self.settings["flattest"]
        return lambda mlp, X, y, D, rotate: planar_displacements(mlp, X, y, D, rotate, flattest)

    def _residual(self, X, spatial, used):
        """Rules 1-3 around the network's filter (eq. 7's input read again from the ruled ``X``)."""
        network = self.network
        return extend_filter(lambda Xd, u: network.filter(Xd, None, u), X, used, self.domain,
                             feature_dim(network.features), self.filter_rules)

    def initial_state(self, V, F, chunk_size=None):
        """The coarse state: the network's, or positions with the CAD rules' cells and flat faces."""
        if isinstance(self.network, NeuralSubdivision):
            return self.network.initial_state(V, F, chunk_size, hook=self._hook())
        if not self.cad_rules:
            return RuleState(V)
        P = V.detach().cpu().numpy()
        cells = facet_cells(P, F) if "faceted-cylinders" in self.cad_rules else Cells.empty()
        return RuleState(V, cells, flat_labels(P, F))

    def positions(self, state):
        """The positions held in a state."""
        return self.network.positions(state) if isinstance(self.network, NeuralSubdivision) else state.positions

    def refine_level(self, state, coarse_faces, level, chunk_size=None):
        """One level of the network, with the rules: the next state."""
        if isinstance(self.network, NeuralSubdivision):
            return self.network.refine_level(state, coarse_faces, level, chunk_size, hook=self._hook())
        P, cells, flats = state
        ops = self.network.operators(level, P)
        midpoints, offsets = self.network.new_vertices(P, ops, chunk_size, self._residual if self.filter_rules else None)
        if not len(offsets):  # a level that splits no edge
            refined = P.clone()
        else:
            if cells is not None and coarse_faces is not None:
                offsets, flats = keep_to_pieces(P, coarse_faces, ops.level.edges, offsets, cells, flats, rules=self.cad_rules)
            refined = torch.cat([P, midpoints + offsets])
        if cells is None:
            return RuleState(refined)
        faces = ops.level.faces  # each face's parent: an adaptive level says; a uniform one splits face f into f + k nF
        parent = getattr(ops.level, "parent", np.arange(len(faces)) % (len(faces) // 4))
        return RuleState(refined, child_cells(cells, ops.level.edges, len(P)), flats[parent])
