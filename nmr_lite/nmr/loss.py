"""Training losses (paper Sec. 4.4, eq. 11).

Every loss compares predicted and ground-truth positions vertex by vertex
(the bijective map of the training data gives the correspondence), reduces
each vertex's error to one number, and averages over vertices, optionally
with weights (a batch of several meshes weighs each mesh's vertices by
``1 / (K nV_k)`` so that every mesh counts once, eq. 11's ``1/N``).

The Table 7 ablation (:mod:`nmr_lite.training.ablations`) compares the two losses.
"""

import torch


def _reduce(per_vertex, weight):
    """Mean of ``per_vertex`` (n,), or ``sum(weight * per_vertex)`` when weights are given."""
    return per_vertex.mean() if weight is None else (weight * per_vertex).sum()


def charbonnier(pred, target, eps=1e-3, weight=None):
    """Charbonnier penalty ``rho(x) = sqrt(||x||_1^2 + eps^2)`` per vertex (eq. 11), averaged.

    Note the L1 norm, squared, under the root, as eq. 11 writes it (not the
    more common L2 form; ``docs/reference.md``, "The authors' released code and
    where it departs from the paper"). It is :func:`deep_supervision`'s
    default loss.

    Parameters
    ----------
    pred, target : (n, 3) float tensor
    eps : float
    weight : (n,) float tensor, optional
        Per-vertex weights summing to 1; the plain mean by default.

    Returns
    -------
    scalar tensor

    Examples
    --------
    >>> pred = torch.zeros(2, 3)
    >>> target = torch.tensor([[1.0, 2.0, -2.0], [0.0, 0.0, 0.0]])  # L1 errors 5 and 0
    >>> round(float(charbonnier(pred, target)), 6)  # (sqrt(25 + 1e-6) + sqrt(1e-6)) / 2
    2.5005
    >>> round(float(charbonnier(pred, target, weight=torch.tensor([1.0, 0.0]))), 6)
    5.0
    """
    l1 = (pred - target).abs().sum(dim=1)
    return _reduce(torch.sqrt(l1 * l1 + eps * eps), weight)


def l2(pred, target, weight=None):
    """Squared Euclidean distance per vertex, averaged (neural subdivision's loss).

    The shipped ``ns-fish`` baseline was trained with it (``nmr-lite train
    --loss l2``), and the Table 7 ablation
    (:mod:`nmr_lite.training.ablations`) compares it with :func:`charbonnier`.

    Parameters
    ----------
    pred, target : (n, 3) float tensor
    weight : (n,) float tensor, optional
        Per-vertex weights summing to 1; the plain mean by default.

    Returns
    -------
    scalar tensor

    Examples
    --------
    >>> pred = torch.zeros(2, 3)
    >>> target = torch.tensor([[1.0, 2.0, -2.0], [0.0, 0.0, 0.0]])  # squared errors 9 and 0
    >>> float(l2(pred, target))
    4.5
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
        (``nmr_lite.data.pairs``).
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

    Examples
    --------
    >>> gt = torch.ones(5, 3)  # the finest ground truth; level l is its first nV_l rows
    >>> levels = [torch.zeros(3, 3), torch.zeros(5, 3)]
    >>> total, per_level = deep_supervision(levels, gt, loss=l2)
    >>> float(total), [float(t) for t in per_level]
    (6.0, [3.0, 3.0])
    """
    if len(gt) < len(levels_pred[-1]):
        raise ValueError(f"ground truth has {len(gt)} vertices, the finest predicted level {len(levels_pred[-1])}")
    weights = weights or [None] * len(levels_pred)
    per_level = [loss(P, gt[: len(P)], weight=w) for P, w in zip(levels_pred, weights)]
    return sum(per_level), per_level
