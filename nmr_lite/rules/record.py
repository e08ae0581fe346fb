"""Recording what a trained network's rules need: the domain of its training inputs.

A network fresh from training carries no rules. :func:`record_domain` refines
its training pairs' coarse meshes with it and saves a copy of the checkpoint
with what the rules of :mod:`nmr_lite.rules.layer` read: NMR's filter domain
(:func:`filter_domain`), neural subdivision's flattest half-flap
(:func:`nmr_lite.rules.flat_half_flaps.flattest_half_flap`). The shipped
models were given theirs this way.
"""

import numpy as np
import torch

from nmr_lite.checkpoints.format import CheckpointError, load_checkpoint, save_checkpoint
from nmr_lite.data.pairs import load_pair, pair_files
from nmr_lite.nmr.descriptor import feature_dim
from nmr_lite.nmr.model import NMR
from nmr_lite.nmr.operators import level_operators
from nmr_lite.nmr.topology import iter_subdivision_levels
from nmr_lite.rules.domain import domain_of
from nmr_lite.rules.flat_half_flaps import flattest_half_flap
from nmr_lite.rules.layer import Ruled, RULES


def filter_domain(model, meshes, levels=3):
    """The domain of an NMR network's filter: what its input takes when it refines ``meshes``.

    Each mesh is refined ``levels`` times by the network as published, as in
    training: each level from the previous level's output.

    Parameters
    ----------
    model : nmr_lite.nmr.model.NMR
        The network as published.
    meshes : iterable of (V, F)
        The coarse inputs of the training pairs, as training reads them.
    levels : int

    Returns
    -------
    nmr_lite.domain.FilterDomain

    Examples
    --------
    >>> import trimesh
    >>> ico = trimesh.creation.icosphere(1)
    >>> from nmr_lite.nmr.model import NMR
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
    """Save a copy of a checkpoint with the domain of its training inputs.

    For NMR, the filter domain (:func:`nmr_lite.model.filter_domain`): what
    the filter's input took when the network refined its training pairs'
    coarse meshes, ``levels`` levels each; a network with one extends its
    filter outside it (:meth:`nmr_lite.model.NMR.residual`). For neural
    subdivision, its flattest half-flap
    (:func:`nmr_lite.neural_subdivision.flattest_half_flap`). Weights and
    metadata are kept. The shipped models were given theirs this way, from
    the repository root:
    ``record_domain("nmr_lite/weights/nmr-fish.pt", "nmr_lite/weights/nmr-fish.pt")``
    (``docs/reference.md``, "Thin triangles and planar neighbourhoods").

    Parameters
    ----------
    path_or_name : str or Path
        A checkpoint of nmr_lite's format (:func:`nmr_lite.checkpoint.load_checkpoint`).
    out : str or Path
        Where to write the copy (may be the checkpoint itself).
    sources : str, Path or list of them, optional
        Training pairs (folders or ``.npz`` files, :func:`nmr_lite.data.pair_files`);
        by default those the checkpoint's metadata names (``data.train.path``,
        as training recorded them, relative to the folder it ran in).
    levels : int
    thresholds_from : str or Path, optional
        An NMR checkpoint with a domain whose thinnest and flattest one-rings
        (the thresholds of rules 1 and 3 of :mod:`nmr_lite.domain`) replace
        those of the training pairs; the bounds (rule 2) stay the pairs'.
        For a network trained on meshes with exactly planar or sliver
        one-rings (CAD-like real meshes), whose own thresholds would leave
        those rules nothing to act on: ``nmr-real`` takes ``nmr-open``'s.

    Returns
    -------
    nmr_lite.rules.layer.Ruled
        The network with its rules, as saved.

    Raises
    ------
    CheckpointError
        For an NMR network without vertex features (``"meshcnn"``), or a
        checkpoint that names no training data when ``sources`` is not given.

    Examples
    --------
    >>> import tempfile, trimesh
    >>> from pathlib import Path
    >>> from nmr_lite.data import TrainingPair, save_pair
    >>> folder = Path(tempfile.mkdtemp())
    >>> save_checkpoint(folder / "m.pt", NMR())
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
