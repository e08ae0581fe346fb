"""Training losses (paper Sec. 4.4, eq. 11): per-vertex errors, averaged or weighted, summed over levels."""

import torch


def _reduce(per_vertex, weight):
    """Mean of ``per_vertex`` (n,), or ``sum(weight * per_vertex)`` when weights are given."""
    return per_vertex.mean() if weight is None else (weight * per_vertex).sum()


def _rho(d, eps):
    """Eq. (11)'s ``sqrt(||d||_1^2 + eps^2)`` of each row of ``d`` (n, 3) -> (n,)."""
    l1 = d.abs().sum(dim=1)  # the L1 norm, squared, under the root
    return torch.sqrt(l1 * l1 + eps * eps)


def _squared(d):
    """``||d||_2^2`` of each row of ``d`` (n, 3) -> (n,)."""
    return (d**2).sum(dim=1)


def charbonnier(pred, target, eps=1e-3, weight=None):
    """``sqrt(||x||_1^2 + eps^2)`` per vertex, averaged: (n, 3), (n, 3) float tensors -> scalar tensor.

    ``weight`` (n,) float tensor: per-vertex weights summing to 1 (the plain mean if None).

    Examples
    --------
    >>> float(charbonnier(torch.zeros(1, 3), torch.tensor([[1.0, 2.0, -2.0]]), eps=0.0))  # L1 error 5
    5.0
    """
    return _reduce(_rho(pred - target, eps), weight)


def l2(pred, target, weight=None):
    """Squared Euclidean distance per vertex, averaged (neural subdivision's loss); as :func:`charbonnier`.

    Examples
    --------
    >>> float(l2(torch.zeros(2, 3), torch.tensor([[1.0, 2.0, -2.0], [0.0, 0.0, 0.0]])))  # (9 + 0) / 2
    4.5
    """
    return _reduce(_squared(pred - target), weight)


def log_l2(pred, target, eps=1e-4, weight=None):
    """``log(mean squared distance + eps^2)``: the log of :func:`l2`'s value; as :func:`charbonnier`.

    Not the paper's. A level's mean P2F-PSNR over meshes is the mean of ``-10 log10`` of each mesh's mean
    squared distance, so with one mesh a step (``batch_meshes=1``) this loss, averaged over the steps of an
    epoch, has its shape: a mesh whose error is small weighs as much as one whose error is large (in L2 and
    Charbonnier the large errors lead), and within a mesh the large errors lead, as in L2. With several meshes
    a step it is the log of their mean. ``eps`` (in the pair's units) floors the log where the error vanishes.

    Examples
    --------
    >>> round(float(log_l2(torch.zeros(2, 3), torch.tensor([[1.0, 2.0, -2.0], [0.0, 0.0, 0.0]]), eps=0.0)), 4)  # log 4.5
    1.5041
    """
    return torch.log(l2(pred, target, weight) + eps * eps)


def charbonnier_l2(pred, target, eps=1e-3, scale=3e-3, weight=None):
    """:func:`charbonnier` plus ``||x||^2 / (2 scale)`` per vertex, averaged; as :func:`charbonnier`.

    Not the paper's. Below an error of about ``scale`` (in the pair's units) Charbonnier's gradient leads, which
    has the same size at every vertex and so holds the vertices where the truth is the midpoint; above it the
    squared term's, which grows with the error, as L2's does, and so weighs the few large errors (sharp
    edges that need a long move) more than Charbonnier alone.

    Examples
    --------
    >>> float(charbonnier_l2(torch.zeros(1, 3), torch.tensor([[1.0, 2.0, -2.0]]), eps=0.0, scale=0.5))  # 5 + 9
    14.0
    """
    d = pred - target
    return _reduce(_rho(d, eps) + _squared(d) / (2 * scale), weight)


# by name: Table 7's losses (eq. 11's Charbonnier, neural subdivision's L2), then the project's
LOSSES = {"charbonnier": charbonnier, "l2": l2, "log_l2": log_l2, "charbonnier_l2": charbonnier_l2}


def deep_supervision(levels_pred, gt, loss=charbonnier, weights=None, level_weights=None):
    """Sum over levels of ``lambda_l * loss(P_l, gt[:nV_l], weight=weights[l])`` (eq. 11) -> (total, per-level list).

    ``levels_pred``: (nV_l, 3) float tensors of levels 1..L; ``gt``: the finest level's ground truth (old
    vertices first, so level ``l``'s is its first ``nV_l`` rows); ``level_weights``: L floats ``lambda_l``,
    every one 1 if None (eq. 11 as written). The per-level losses are returned unweighted. Raises ValueError
    if ``gt`` is too short or ``level_weights`` has another length than ``levels_pred``.

    Examples
    --------
    >>> float(deep_supervision([torch.zeros(3, 3), torch.zeros(5, 3)], torch.ones(5, 3), loss=l2)[0])  # 3 + 3
    6.0
    >>> float(deep_supervision([torch.zeros(3, 3), torch.zeros(5, 3)], torch.ones(5, 3), l2, level_weights=[0.5, 2])[0])
    7.5
    """
    if len(gt) < len(levels_pred[-1]):
        raise ValueError(f"ground truth has {len(gt)} vertices, the finest predicted level {len(levels_pred[-1])}")
    if level_weights is not None and len(level_weights) != len(levels_pred):
        raise ValueError(f"{len(level_weights)} level weights for {len(levels_pred)} levels")
    weights = weights or [None] * len(levels_pred)
    level_weights = [1.0] * len(levels_pred) if level_weights is None else level_weights  # 1.0 * x is x exactly
    per_level = [loss(P, gt[: len(P)], weight=w) for P, w in zip(levels_pred, weights)]
    return sum(lam * term for lam, term in zip(level_weights, per_level)), per_level
