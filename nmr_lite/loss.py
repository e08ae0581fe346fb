"""Training losses (paper Sec. 4.4, eq. 11).

Every loss compares predicted and ground-truth positions vertex by vertex
(the bijective map of the training data gives the correspondence), reduces
each vertex's error to one number, and averages over vertices, optionally
with weights (a batch of several meshes weighs each mesh's vertices by
``1 / (K nV_k)`` so that every mesh counts once, eq. 11's ``1/N``).
"""

import torch


def _reduce(per_vertex, weight):
    """Mean of ``per_vertex`` (n,), or ``sum(weight * per_vertex)`` when weights are given."""
    return per_vertex.mean() if weight is None else (weight * per_vertex).sum()


def charbonnier(pred, target, eps=1e-3, weight=None):
    """Charbonnier penalty ``rho(x) = sqrt(||x||_1^2 + eps^2)`` per vertex (eq. 11), averaged.

    Note the L1 norm, squared, under the root (GUIDE Sec. 1).

    Parameters
    ----------
    pred, target : (n, 3) float tensor
    eps : float
    weight : (n,) float tensor, optional
        Per-vertex weights summing to 1; the plain mean by default.

    Returns
    -------
    scalar tensor
    """
    l1 = (pred - target).abs().sum(dim=1)
    return _reduce(torch.sqrt(l1 * l1 + eps * eps), weight)


def l2(pred, target, weight=None):
    """Squared Euclidean distance per vertex, averaged (neural subdivision's loss).

    Parameters
    ----------
    pred, target : (n, 3) float tensor
    weight : (n,) float tensor, optional
        Per-vertex weights summing to 1; the plain mean by default.

    Returns
    -------
    scalar tensor
    """
    return _reduce(((pred - target) ** 2).sum(dim=1), weight)


LOSSES = {"charbonnier": charbonnier, "l2": l2}
"""The losses of the Table 7 ablation, by name."""


def deep_supervision(levels_pred, gt, loss=charbonnier, weights=None):
    """Sum of ``loss`` over refinement levels against each level's ground truth (eq. 11).

    Parameters
    ----------
    levels_pred : list of (nV_l, 3) float tensors
        Positions of levels 1..L, as the networks' ``forward`` returns them.
    gt : (nV_L', 3) float tensor, nV_L' >= nV_L
        Ground truth of the finest level (or finer); old vertices keep their
        indices, so level ``l``'s ground truth is its first ``nV_l`` rows
        (``nmr_lite.data``).
    loss : callable
        ``loss(pred, target, weight=None)``, e.g. :func:`charbonnier` or :func:`l2`.
    weights : list of (nV_l,) float tensors, optional
        Per-vertex weights of each level, passed on to ``loss``.

    Returns
    -------
    total : scalar tensor
        The sum over levels.
    per_level : list of scalar tensors
        Each level's term.
    """
    if len(gt) < len(levels_pred[-1]):
        raise ValueError(f"ground truth has {len(gt)} vertices, the finest predicted level {len(levels_pred[-1])}")
    weights = weights or [None] * len(levels_pred)
    per_level = [loss(P, gt[: len(P)], weight=w) for P, w in zip(levels_pred, weights)]
    return sum(per_level), per_level
