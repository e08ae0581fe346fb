"""Recording what a trained network's rules need: NMR's filter domain, neural subdivision's flattest half-flap.

:func:`~nmr_lite.rules.record.record_domain` saves it with a checkpoint; the shipped models got theirs so.
"""

import numpy as np
import torch

from nmr_lite.checkpoints.files import CheckpointError
from nmr_lite.checkpoints.format import load_checkpoint, save_checkpoint
from nmr_lite.data.pairs import load_pair, pair_files
from nmr_lite.nmr.descriptor import feature_dim
from nmr_lite.nmr.model import NMR
from nmr_lite.nmr.operators import level_operators
from nmr_lite.nmr.topology import iter_subdivision_levels
from nmr_lite.rules.domain import domain_of
from nmr_lite.rules.flat_half_flaps import flattest_half_flap
from nmr_lite.rules.layer import Ruled, RULES


def filter_domain(model, meshes, levels=3):
    """The :class:`~nmr_lite.rules.domain.FilterDomain` of an NMR ``model``'s filter inputs as it refines ``meshes``.

    ``meshes``: ``(V, F)`` pairs, each refined ``levels`` times by the network as published, each level from the
    last one's output, as in training. Raises ValueError for a network without vertex features.

    Examples
    --------
    >>> import trimesh; ico = trimesh.creation.icosphere(1)
    >>> domain = filter_domain(NMR(), [(ico.vertices, ico.faces)], levels=2)
    >>> len(domain.bound), 0 < domain.flattest < domain.thinnest <= 1
    (33, True)
    """
    if not isinstance(model, NMR) or model.features == "meshcnn":
        raise ValueError("filter_domain needs an NMR network with vertex features")
    def inputs():
        for V, F in meshes:
            P = torch.as_tensor(np.asarray(V), dtype=torch.float64)
            for level in iter_subdivision_levels(np.asarray(F), levels):
                ops = level_operators(level, P.dtype, P.device, gradients=False)
                yield from ((X, used) for _, X, _, _, _, used in model.level_inputs(P, ops))
                P = model.refine_level(P, None, ops)

    with torch.no_grad():
        return domain_of(inputs(), feature_dim(model.features))


def record_domain(path_or_name, out, sources=None, levels=3, thresholds_from=None):
    """Save a copy of a checkpoint with what its rules need, read on its training pairs; return it ruled.

    NMR gets :func:`~nmr_lite.rules.record.filter_domain`, neural subdivision
    :func:`~nmr_lite.rules.flat_half_flaps.flattest_half_flap`, over ``levels`` levels; weights and metadata are
    kept. Returns the saved network, a :class:`~nmr_lite.rules.layer.Ruled`.

    Parameters
    ----------
    path_or_name, out : str or Path
        The checkpoint (:func:`~nmr_lite.checkpoints.format.load_checkpoint`); the copy (may be the same file).
    sources : str, Path or list of them, optional
        Training pairs (:func:`~nmr_lite.data.pairs.pair_files`); by default the metadata's ``data.train.path``.
    levels : int
    thresholds_from : str or Path, optional
        An NMR checkpoint whose domain's ``thinnest`` and ``flattest`` replace the pairs' (``nmr-real`` takes
        ``nmr-open``'s: its CAD-like pairs would leave rules 1 and 3 nothing to act on).

    Raises
    ------
    CheckpointError
        For ``features="meshcnn"``, no training data named, or a ``thresholds_from`` without a domain.

    Examples
    --------
    >>> import tempfile, trimesh; from pathlib import Path; from nmr_lite.data.pairs import TrainingPair, save_pair
    >>> folder = Path(tempfile.mkdtemp()); save_checkpoint(folder / "m.pt", NMR())
    >>> ico = trimesh.creation.icosphere(1)  # a pair whose ground truth is its midpoint subdivision
    >>> save_pair(folder / "p.npz", TrainingPair("ico", ico.vertices, ico.faces, ico.subdivide().vertices, levels=1))
    >>> model = record_domain(folder / "m.pt", folder / "m.pt", sources=folder / "p.npz", levels=1)
    >>> load_checkpoint(folder / "m.pt").domain == model.domain, len(model.domain.bound), model.rules == RULES
    (True, 33, True)
    """
    model = load_checkpoint(path_or_name, rules="none")
    if isinstance(model, NMR) and model.features == "meshcnn":
        raise CheckpointError(f"{path_or_name}: a filter domain needs vertex features, not features='meshcnn'")
    if sources is None:
        data = model.metadata.get("data")
        sources = data.get("train", {}).get("path") if isinstance(data, dict) else None
        if not sources:
            raise CheckpointError(f"{path_or_name}: its metadata names no training data; pass the training pairs")
    meshes = [(pair.V, pair.F) for pair in map(load_pair, pair_files(sources))]
    if isinstance(model, NMR):
        domain = filter_domain(model, meshes, levels)
        if thresholds_from is not None:
            like = getattr(load_checkpoint(thresholds_from), "domain", None)
            if like is None:
                raise CheckpointError(f"{thresholds_from}: has no domain to take the thresholds from")
            domain = domain._replace(thinnest=like.thinnest, flattest=like.flattest)
        settings = {"domain": domain._asdict()}
    else:
        settings = {"flattest": flattest_half_flap(model, meshes, levels)}
    recorded = Ruled(model, settings, RULES if isinstance(model, NMR) else ("flat-rings",)).eval()
    save_checkpoint(out, recorded, **model.metadata)
    return recorded
