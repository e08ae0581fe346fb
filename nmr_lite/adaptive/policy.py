"""Where to refine: ``where=`` checked, the marks of every adaptive level, and the levels driven from them.

``where``: a face mask or face indices, a callable or a face budget (:func:`~nmr_lite.adaptive.policy.check_where`).
Why the budget is spent as it is: ``docs/reference.md``, "Adaptive refinement".
"""

import inspect

import numpy as np

from nmr_lite.adaptive.red_green import coarse_level, level_output_faces, level_red_green, uniform_level
from nmr_lite.arguments import ArgumentError, check_int
from nmr_lite.nmr.connectivity import half_edge_twins


def dihedral_indicator(V, F):
    """The budget's error indicator of every face, (nF,) float64: ``A_f (sum_e theta_e |e|)^2``.

    ``A_f`` is the face's area, ``theta_e`` the angle between the normals at its edge ``e`` (0 on a boundary).
    ``V`` (nV, 3) float, ``F`` (nF, 3) int, edge-manifold and consistently oriented (not checked).

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 1]])
    >>> dihedral_indicator(V, [[0, 1, 2], [1, 3, 2]]).round(3).tolist()  # folded along (1, 2)
    [0.913, 1.581]
    """
    F = np.asarray(F, dtype=np.int64)
    return _dihedral(V, F, half_edge_twins(F))


def _dihedral(V, F, twin):
    """:func:`dihedral_indicator` of ``V``, ``F`` (nF, 3) int64, with ``F``'s half-edge twins ``twin`` (3 nF,)."""
    V = np.asarray(V, dtype=np.float64)
    normal = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    n, m = np.repeat(normal, 3, axis=0), normal[np.maximum(twin, 0) // 3]
    theta = np.where(twin >= 0, np.arctan2(np.linalg.norm(np.cross(n, m), axis=1), (n * m).sum(axis=1)), 0.0)
    length = np.linalg.norm(V[F[:, [1, 2, 0]]] - V[F], axis=2).ravel()
    area = np.linalg.norm(normal, axis=1) / 2
    return area * (theta * length).reshape(-1, 3).sum(axis=1) ** 2


def budget_marks(F, indicator, target, green=None):
    """The marks (nF,) bool of the faces of highest ``indicator`` (nF,) that keep the output within ``target`` faces.

    The largest ``k`` (ties: lower index first) whose :func:`~nmr_lite.adaptive.red_green.output_faces` of ``F``
    (nF, 3) and its ``green`` pairs is at most ``target``, by bisection; no face if one mark gives more.

    Examples
    --------
    >>> tet = [[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]]
    >>> budget_marks(tet, np.array([0.0, 3, 1, 2]), 12).tolist()  # one red face gives 10 faces, two 16
    [False, True, False, False]
    """
    return _budget_marks(coarse_level(F, green), indicator, target)


def _budget_marks(mesh, indicator, target):
    """:func:`budget_marks` of a :class:`~nmr_lite.adaptive.red_green.CoarseLevel` ``mesh``: one topology, every try."""
    order = np.argsort(-np.asarray(indicator, dtype=np.float64), kind="stable")
    lo, hi = 0, len(order)

    def marks(k):
        out = np.zeros(len(order), dtype=bool)
        out[order[:k]] = True
        return out

    while lo < hi:  # output_faces(marks(lo)) <= target, or lo = 0; monotone: the closure grows with the marks
        mid = (lo + hi + 1) // 2
        if level_output_faces(mesh, marks(mid)) <= target:
            lo = mid
        else:
            hi = mid - 1
    return marks(lo)


def check_where(where, n_faces):
    """``where`` checked: None, a callable, a face budget (int), a (``n_faces``,) bool mask of the input's faces, or
    a 1-D int array (or list) of their 0-based indices, repeats allowed, returned as the mask of those faces.

    Raises
    ------
    nmr_lite.arguments.ArgumentError
        For anything else, a mask of another length, an index out of range (naming the first), or a budget below 1.

    Examples
    --------
    >>> check_where(500, 20), check_where([True, False], 2).tolist(), check_where([2, 0, 2], 4).tolist()
    (500, [True, False], [True, False, True, False])
    """
    if where is None or callable(where):
        return where
    if isinstance(where, (int, np.integer)) and not isinstance(where, (bool, np.bool_)):
        return check_int("where", where, minimum=1)
    mask = np.asarray(where)
    if mask.dtype.kind in "iu" and mask.ndim == 1:
        outside = (mask < 0) | (mask >= n_faces)
        if outside.any():
            raise ArgumentError(f"where: face index {mask[outside][0]} is out of range for the input's {n_faces} "
                                f"faces (face indices are 0-based: 0 to {n_faces - 1})")
        mask, indices = np.zeros(n_faces, dtype=bool), mask
        mask[indices] = True
    if mask.dtype != bool:
        raise ArgumentError("where must be a face mask of bool, a callable or a face budget (int); face indices, a 1-D "
                            f"int array (0-based); got {mask.dtype} array of shape {mask.shape}")
    if mask.shape != (n_faces,):
        raise ArgumentError(f"where: a face mask needs one entry per input face, {n_faces}; got shape {mask.shape}")
    return mask


def level_target(n_faces, budget, level, levels):
    """The face count (int) a ``budget`` aims at after ``level`` of ``levels``, from ``n_faces`` before it.

    Level 1: ``min(4 nF, B)``; later: ``nF (B / nF)^(1 / levels left)``, the same growth at every level left.

    Examples
    --------
    >>> level_target(100, 1600, 1, 3), level_target(400, 1600, 2, 3), level_target(800, 1600, 3, 3)
    (400, 800, 1600)
    """
    if level == 1:
        return min(4 * n_faces, budget)
    return int(round(n_faces * (budget / n_faces) ** (1 / (levels - level + 1))))


def takes_offsets(where):
    """Whether a ``where`` callable gets offsets: three positional parameters without a default, or ``*args``.

    Examples
    --------
    >>> takes_offsets(lambda V, F: None), takes_offsets(lambda V, F, offsets: None), takes_offsets(lambda V, F, k=0: 0)
    (False, True, False)
    """
    try:  # the signature is the documented way to ask for offsets: `lambda V, F, offsets: ...` works as it is
        parameters = list(inspect.signature(where).parameters.values())
    except (TypeError, ValueError):  # no signature to read: called with the two arguments
        return False
    positional = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    required = sum(p.kind in positional and p.default is inspect.Parameter.empty for p in parameters)
    return required >= 3 or any(p.kind is inspect.Parameter.VAR_POSITIONAL for p in parameters)


def predicted_offsets(P, F, place, view):
    """Per face of ``F``, (nF,) float64: the farthest one uniform step of ``place`` moves a new vertex on its edges.

    Distances from the edges' midpoints in ``view``'s coordinates, ``F`` refined as it is (green faces included);
    ``P``, ``place`` and ``view`` as :func:`~nmr_lite.adaptive.policy.iter_adaptive` takes them.

    Examples
    --------
    >>> V, F = np.eye(4)[:, :3], np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])
    >>> lift = lambda P, F, level: np.concatenate([P, P[level.edges].mean(axis=1) + [0, 0, 0.1]])
    >>> predicted_offsets(V, F, lift, np.asarray).round(6).tolist()  # every new vertex lifted by 0.1
    [0.1, 0.1, 0.1, 0.1]
    """
    return _predicted_offsets(P, coarse_level(F, edges=True), place, view)


def _predicted_offsets(P, mesh, place, view):
    """:func:`predicted_offsets` of a :class:`~nmr_lite.adaptive.red_green.CoarseLevel` ``mesh`` with ``edges``."""
    uniform = uniform_level(mesh)
    V, Vu = view(P), view(place(P, mesh.faces, uniform))
    moved = np.linalg.norm(Vu[len(V):] - V[uniform.edges].mean(axis=1), axis=1)
    return moved[mesh.face_edges].max(axis=1)  # uniform.edges are mesh.edges, the rows face_edges holds


def level_marks(where, V, mesh, *, origin, level, levels, offsets=None):
    """One level's marks, (nF,) bool, from a checked ``where`` (not None) on ``V`` (nV, 3) and ``mesh``.

    ``mesh``: its :class:`~nmr_lite.adaptive.red_green.CoarseLevel` (``twins`` for a budget), faces ``F`` (nF, 3). A
    mask marks the faces in marked ones (``origin`` (nF,): each face's input face); a callable gets ``(V, F)``, or
    ``(V, F, offsets)`` if given (ArgumentError unless it returns an (nF,) bool mask); a budget by ``budget_marks``.

    Examples
    --------
    >>> tet, pick = coarse_level([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]]), lambda V, F, offsets: offsets > 0.5
    >>> level_marks(pick, None, tet, origin=None, level=1, levels=1, offsets=np.arange(4.0)).tolist()
    [False, True, True, True]
    """
    F = mesh.faces
    if callable(where):
        mask = where(V, F) if offsets is None else where(V, F, offsets)
        if not (isinstance(mask, np.ndarray) and mask.dtype == bool and mask.shape == (len(F),)):
            raise ArgumentError(f"where: the callable must return a bool array of shape ({len(F)},) for level {level}, "
                                f"got {type(mask).__name__} {getattr(mask, 'dtype', '')} {getattr(mask, 'shape', '')}")
        return mask
    if isinstance(where, int):
        return _budget_marks(mesh, _dihedral(V, F, mesh.twins), level_target(len(F), where, level, levels))
    return where[origin]


def iter_adaptive(P, F, levels, where, place, view=np.asarray):
    """Adaptive refinement, level by level: yields ``(P_l, AdaptiveLevel)`` for levels 1..``levels``.

    Each level: its topology (:func:`~nmr_lite.adaptive.red_green.coarse_level`), marks (:func:`level_marks`, raising
    as it does), red-green refinement, then ``place(P, F, level) -> P_l``, old vertices first. ``P``: (nV, 3)
    positions or what ``place`` takes; ``F``: (nF, 3) int; ``view(P)``: the positions to mark by.

    Examples
    --------
    >>> V, F = np.eye(4)[:, :3], np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])
    >>> mid = lambda P, F, level: np.concatenate([P, P[level.edges].mean(axis=1)])
    >>> [(len(P), len(level.faces)) for P, level in iter_adaptive(V, F, 2, np.eye(4, dtype=bool)[0], mid)]
    [(7, 10), (19, 34)]
    """
    F = np.asarray(F, dtype=np.int64)
    origin, green = np.arange(len(F)), None
    budget, wants_offsets = isinstance(where, int), callable(where) and takes_offsets(where)
    for level in range(1, levels + 1):
        mesh = coarse_level(F, green, twins=budget, edges=wants_offsets)  # read by every step below, built once
        predicted = _predicted_offsets(P, mesh, place, view) if wants_offsets else None
        marked = level_marks(where, view(P), mesh, origin=origin, level=level, levels=levels, offsets=predicted)
        topology = level_red_green(mesh, marked)
        P = place(P, F, topology)
        F, green, origin = topology.faces, topology.green, origin[topology.parent]
        yield P, topology
