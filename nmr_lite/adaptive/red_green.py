"""Adaptive refinement: conforming red-green refinement (Bank, Sherman and Weiser) and where to refine.

One level of :func:`red_green` refines the faces a mask marks and closes the
rest so that the mesh stays conforming (no T-junction, no crack):

* a marked face is split 1 -> 4 (*red*), as midpoint subdivision splits it;
* a face with two or three split edges becomes red (the closure is iterated
  to its fixed point);
* a face with one split edge is closed 1 -> 2 (*green*);
* a green face is never split further: before the next level every green pair
  is undone and its parent restored, with the vertex on its split edge kept
  (a *hanging* vertex). The parent is split red if a child of it is marked, if
  one more of its edges is split, or if one of the two halves of its split
  edge is split (a red face across it is refined); otherwise it is closed green
  again, as it was.

A red parent whose corner child touches a split half of the hanging edge has
that corner child closed green in the same level; it is the only face split
twice in one level. Marking every face of a mesh without green faces gives
:func:`nmr_lite.nmr.topology.midpoint_subdivide`'s vertices and faces, bit for bit.

Numbering (``docs/reference.md``, "Adaptive refinement"): old vertices keep
their indices; the new vertex of the ``s``-th split edge without a vertex, in
the lexicographic edge order of :func:`nmr_lite.nmr.connectivity.edge_topology`, is
``nV + s``. Faces: the children of the red faces in the block order of
:func:`nmr_lite.nmr.topology.midpoint_faces` (less the corner children closed
green), then the first children of all green faces, then their second
children, then the faces left whole, each group in the order of the faces
it comes from. The coarse mesh these orders refer to is the input with its
green pairs undone: its faces that are no green child, in order, then the
parents of the green pairs, in the pairs' order.

The six-slot ring of a new vertex is that of
:func:`nmr_lite.nmr.topology.new_vertex_rings`; on the side of a green face with
opposite vertex ``o`` the ring has ``o`` in the first slot after the edge's
end (slot 1 or 4) and an empty slot (``-1``) after it: a missing corner is
marked, never invented, as on a boundary.
"""

import inspect
from typing import NamedTuple

import numpy as np

from nmr_lite.arguments import ArgumentError, check_int
from nmr_lite.nmr.connectivity import edge_rows, edge_topology, half_edge_twins, opposite_vertex_dict
from nmr_lite.nmr.topology import midpoint_faces, ring_half_flaps


class AdaptiveLevel(NamedTuple):
    """The topology of one adaptive level; a :class:`nmr_lite.nmr.topology.Level` with two more fields.

    Attributes
    ----------
    edges : (nS, 2) int64 array
        The split edges that get a new vertex: new vertex ``n_coarse + s`` is the midpoint of ``edges[s]``.
    faces : (nF1, 3) int64 array
        Faces of the refined mesh.
    flaps : (nS, 6, 4) int64 array
        Outgoing half-flaps of every new vertex, ``-1`` for missing corners and empty slots.
    n_coarse : int
        Vertex count of the coarse mesh.
    green : (nG, 2) int64 array
        The green pairs: rows of ``faces`` ``(x, m, z)`` and ``(m, y, z)`` that split the parent
        ``(x, y, z)`` at ``m``; the next level undoes them.
    parent : (nF1,) int64 array
        The face of the input mesh (before its green pairs were undone) every face lies in.

    Examples
    --------
    >>> level = red_green([[0, 1, 2], [0, 2, 3]], [True, False])  # a square, one triangle marked
    >>> level.edges.tolist(), level.faces.tolist(), level.green.tolist()
    ([[0, 1], [0, 2], [1, 2]], [[0, 4, 5], [1, 6, 4], [2, 5, 6], [6, 5, 4], [0, 5, 3], [5, 2, 3]], [[4, 5]])
    """

    edges: np.ndarray
    faces: np.ndarray
    flaps: np.ndarray
    n_coarse: int
    green: np.ndarray
    parent: np.ndarray


def _undo_green(F, marked, green):
    """The coarse mesh with green pairs undone: faces, marks, origins, parents' rows and hanging vertices."""
    c1, c2 = green.T
    kept = np.setdiff1d(np.arange(len(F)), green.ravel())
    parents = np.stack([F[c1, 0], F[c2, 1], F[c1, 2]], axis=1)  # (x, y, z), hanging edge x -> y
    Fc = np.concatenate([F[kept], parents])
    return (Fc, np.concatenate([marked[kept], marked[c1] | marked[c2]]), np.concatenate([kept, c1]),
            len(kept) + np.arange(len(green)), F[c1, 1])


def _closure(F, marked, green):
    """The red-green closure of one level (vectorized): what :func:`red_green` and the budget need."""
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    n = int(F.max()) + 1
    marked = np.asarray(marked, dtype=bool)
    green = np.empty((0, 2), np.int64) if green is None else np.asarray(green, dtype=np.int64).reshape(-1, 2)
    Fc, red, origin, prow, hang = _undo_green(F, marked, green)
    E, FE = edge_topology(Fc)
    vertex = np.full(len(E), -1)
    vertex[FE[prow, 0]] = hang
    sub = np.stack([edge_rows(E, n, Fc[prow, 0], hang), edge_rows(E, n, hang, Fc[prow, 1])], axis=1)
    split = vertex >= 0
    while True:  # to the fixed point: a loop over closure rounds, not over mesh elements
        split[FE[red]] = True
        grown = red | (split[FE].sum(axis=1) >= 2)
        grown[prow] |= (split[sub] & (sub >= 0)).any(axis=1)
        if np.array_equal(grown, red):
            break
        red = grown
    return n, Fc, E, FE, red, split, vertex, origin, prow, sub


def output_faces(F, marked, green=None):
    """How many faces :func:`red_green` gives, without building them (the budget's count).

    Examples
    --------
    >>> output_faces([[0, 1, 2], [0, 2, 3]], [True, False])
    6
    """
    _, Fc, _, FE, red, split, _, _, prow, sub = _closure(F, marked, green)
    twice = (split[sub] & (sub >= 0) & red[prow, None]).sum()
    return int(len(Fc) + 3 * red.sum() + ((split[FE].sum(axis=1) == 1) & ~red).sum() + twice)


def red_green(F, marked, green=None):
    """One level of conforming red-green refinement (vectorized): the rules of the module docstring.

    Parameters
    ----------
    F : (nF, 3) int array
        Edge-manifold, consistently oriented faces; boundaries allowed.
    marked : (nF,) bool array
        The faces to split red.
    green : (nG, 2) int array, optional
        The green pairs of ``F`` (the previous level's :attr:`AdaptiveLevel.green`); none if omitted.

    Returns
    -------
    AdaptiveLevel

    Examples
    --------
    >>> tet = [[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]]
    >>> level = red_green(tet, [True, False, False, False])  # one red face, three green ones
    >>> len(level.faces), len(level.green), level.flaps[0, :, 1].tolist()  # vertex 4 on (0, 1): green side 0, 3, -1
    (10, 3, [0, 3, -1, 1, 6, 5])
    """
    n, Fc, E, FE, red, split, vertex, origin, prow, sub = _closure(F, marked, green)
    new = split & (vertex < 0)
    vertex[new] = n + np.arange(new.sum())
    mid = np.where(split[FE], vertex[FE], -1)  # (nFc, 3): the vertex on edges ab, bc, ca
    count = split[FE].sum(axis=1)
    R, G, U = np.flatnonzero(red), np.flatnonzero(~red & (count == 1)), np.flatnonzero(count == 0)
    children = midpoint_faces(Fc[R], mid[R], 0)
    # a red parent's corner children (x, m, zx) and (y, yz, m) closed green where a half of x -> y is split
    rank = np.full(len(Fc), -1)
    rank[R] = np.arange(len(R))
    twice = split[sub] & (sub >= 0) & red[prow, None]
    p, side = np.nonzero(twice)
    rows = rank[prow[p]] + side * len(R)
    corner = children[rows[:, None], (np.arange(3) - side[:, None]) % 3]  # (x, m, zx) or (m, y, yz): split half first
    c = np.argmax(split[FE[G]], axis=1)
    x, y, z = (Fc[G, (c + k) % 3] for k in range(3))
    gx, gy, gz, gm = (np.concatenate([a, b]) for a, b in
                      ((x, corner[:, 0]), (y, corner[:, 1]), (z, corner[:, 2]), (mid[G, c], vertex[sub[p, side]])))
    first, second = np.stack([gx, gm, gz], axis=1), np.stack([gm, gy, gz], axis=1)
    keep = np.setdiff1d(np.arange(len(children)), rows)
    faces = np.concatenate([children[keep], first, second, Fc[U]])
    g0 = len(keep)
    pair = np.stack([g0 + np.arange(len(first)), g0 + len(first) + np.arange(len(first))], axis=1)
    source = np.concatenate([np.tile(R, 4)[keep], G, prow[p], G, prow[p], U])
    # rings: each side of a new edge is a red face (its two edge vertices) or a green one (its corner, then -1)
    ring = np.full((int(new.sum()), 6), -1, dtype=np.int64)
    ring[:, 0], ring[:, 3] = E[new, 0], E[new, 1]
    s = FE.ravel()
    ab, bc, ca = mid[:, 0], mid[:, 1], mid[:, 2]
    nxt = np.where(red[:, None], np.stack([bc, ca, ab], axis=1), Fc[:, [2, 0, 1]]).ravel()
    prv = np.where(red[:, None], np.stack([ca, ab, bc], axis=1), -1).ravel()
    src, dst = Fc.ravel(), Fc[:, [1, 2, 0]].ravel()
    # the split halves of a red parent's hanging edge: their far side is the corner child closed green
    m = mid[prow[p], 0]
    src = np.concatenate([src, np.where(side == 0, Fc[prow[p], 0], m)])  # x -> m or m -> y
    dst = np.concatenate([dst, np.where(side == 0, m, Fc[prow[p], 1])])
    s = np.concatenate([s, sub[p, side]])
    nxt = np.concatenate([nxt, np.where(side == 0, ca[prow[p]], bc[prow[p]])])
    prv = np.concatenate([prv, np.full(len(p), -1)])
    on = new[s]
    e, forward, nxt, prv = vertex[s[on]] - n, (src < dst)[on], nxt[on], prv[on]
    ring[e[~forward], 1], ring[e[~forward], 2] = nxt[~forward], prv[~forward]
    ring[e[forward], 4], ring[e[forward], 5] = nxt[forward], prv[forward]
    return AdaptiveLevel(E[new], faces, ring_half_flaps(ring, n), n, pair, origin[source])



def red_green_explicit(F, marked, green=None):
    """Explicit-loop twin of :func:`red_green` (for teaching): dictionaries, a work list, walks about vertices.

    The rings are read off the refined mesh: about new vertex ``m`` on edge ``(a, b)``, the neighbours
    counter-clockwise from ``a`` up to ``b`` fill slots 1, 2 (one neighbour: slot 1, and slot 2 is
    empty; none, a boundary: both empty), those from ``b`` up to ``a`` slots 4, 5. Three neighbours on
    a side occur only beside a corner child of a red parent closed green in the same level; the one on
    the child's split edge is left out, so the ring is that of the parent's red split.

    Examples
    --------
    >>> tet = [[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]]
    >>> a, b = red_green(tet, [True, False, False, False]), red_green_explicit(tet, [True, False, False, False])
    >>> all(np.array_equal(x, y) for x, y in zip(a, b))
    True
    """
    F = [tuple(f) for f in np.asarray(F, dtype=np.int64).reshape(-1, 3).tolist()]
    n = max(max(f) for f in F) + 1
    pairs = [] if green is None else [tuple(g) for g in np.asarray(green).reshape(-1, 2).tolist()]
    in_pair = {c for pair in pairs for c in pair}
    coarse = [(f, bool(marked[i]), i) for i, f in enumerate(F) if i not in in_pair]
    hanging = {}  # parent row -> (x, m, y): the vertex m on its edge x -> y
    for c1, c2 in pairs:
        (x, m, z), y = F[c1], F[c2][1]
        hanging[len(coarse)] = (x, m, y)
        coarse.append(((x, y, z), bool(marked[c1] or marked[c2]), c1))
    key = lambda i, j: (min(i, j), max(i, j))  # noqa: E731
    vertex = {key(x, y): m for x, m, y in hanging.values()}
    split = set(vertex)
    red = [mark for _, mark, _ in coarse]
    changed = True
    while changed:
        changed = False
        for r, (f, _, _) in enumerate(coarse):
            if red[r]:
                split.update(key(f[c], f[(c + 1) % 3]) for c in range(3))
        for r, (f, _, _) in enumerate(coarse):
            edges = [key(f[c], f[(c + 1) % 3]) for c in range(3)]
            halves = [key(x, m) for x, m, y in [hanging[r]] for x, m in ((x, m), (m, y))] if r in hanging else []
            if not red[r] and (sum(e in split for e in edges) >= 2 or any(h in split for h in halves)):
                red[r], changed = True, True
    edges = sorted({key(f[c], f[(c + 1) % 3]) for f, _, _ in coarse for c in range(3)})
    new = [e for e in edges if e in split and e not in vertex]
    for s, e in enumerate(new):
        vertex[e] = n + s
    blocks, firsts, seconds, whole, position = [[], [], [], []], [], [], [], {}
    for r, (f, _, origin) in enumerate(coarse):
        a, b, c = f
        ab, bc, ca = (vertex.get(key(i, j)) for i, j in ((a, b), (b, c), (c, a)))
        if red[r]:
            position[r] = len(blocks[0])
            for k, child in enumerate([(a, ab, ca), (b, bc, ab), (c, ca, bc), (bc, ca, ab)]):
                blocks[k].append((child, origin))
        elif ab is None and bc is None and ca is None:
            whole.append((f, origin))
        else:
            x, y, z = next((f[c], f[(c + 1) % 3], f[(c + 2) % 3]) for c in range(3) if key(f[c], f[(c + 1) % 3]) in split)
            q = vertex[key(x, y)]
            firsts.append(((x, q, z), origin))
            seconds.append(((q, y, z), origin))
    # corner children of red parents whose halves of the hanging edge are split: closed green
    closed, skip = set(), set()
    for r, (x, m, y) in hanging.items():
        if not red[r]:
            continue
        for k, (u, v) in enumerate(((x, m), (m, y))):
            if key(u, v) in split:  # child (x, m, zx) or (y, yz, m), read from u -> v: (u, v, w)
                child, origin = blocks[k][position[r]]
                w = child[2] if k == 0 else child[1]
                q = vertex[key(u, v)]
                firsts.append(((u, q, w), origin))
                seconds.append(((q, v, w), origin))
                closed.add((k, position[r]))
                skip.add((w, q))  # w's ring is that of the parent's red split: without q
    faces = [fo for k in range(4) for row, fo in enumerate(blocks[k]) if (k, row) not in closed]
    g0 = len(faces)
    faces += firsts + seconds + whole
    pair = [(g0 + i, g0 + len(firsts) + i) for i in range(len(firsts))]
    opposite = opposite_vertex_dict([f for f, _ in faces])
    flaps = []
    for s, (a, b) in enumerate(new):
        m, ring = n + s, [a, -1, -1, b, -1, -1]
        for start, end, slot in ((a, b, 1), (b, a, 4)):
            between, x = [], opposite.get((m, start))
            while x is not None and x != end:
                between.append(x)
                x = opposite[(m, x)]
            between = [v for v in between if (m, v) not in skip]  # beside a corner child closed green
            ring[slot:slot + len(between)] = between
        flaps.append([(m, -1, -1, -1) if ring[t] < 0 else (m, ring[t], ring[(t + 1) % 6], ring[t - 1])
                      for t in range(6)])
    return AdaptiveLevel(np.asarray(new, dtype=np.int64).reshape(-1, 2),
                         np.asarray([f for f, _ in faces], dtype=np.int64).reshape(-1, 3),
                         np.asarray(flaps, dtype=np.int64).reshape(-1, 6, 4), n,
                         np.asarray(pair, dtype=np.int64).reshape(-1, 2),
                         np.asarray([o for _, o in faces], dtype=np.int64))


# ---------------------------------------------------------------------------
# where to refine: masks, callables, face budgets


def dihedral_indicator(V, F):
    """The budget's error indicator of every face: ``A_f (sum_e theta_e |e|)^2``.

    ``theta_e`` is the angle between the normals of the two faces at edge ``e`` (0 on a boundary), so
    ``theta_e |e|`` is about eight times the distance of the face's midpoint subdivision from a smooth
    surface through its corners, and ``A_f`` times its square that face's share of a mean squared
    point-to-surface distance. Invariant to rigid motions; a scale ``s`` multiplies it by ``s^4``.

    Parameters
    ----------
    V : (nV, 3) float array
    F : (nF, 3) int array

    Returns
    -------
    (nF,) float64 array

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 1]])
    >>> dihedral_indicator(V, [[0, 1, 2], [1, 3, 2]]).round(3).tolist()  # folded along (1, 2)
    [0.913, 1.581]
    >>> dihedral_indicator(V[:3], [[0, 1, 2]]).tolist()  # one flat triangle
    [0.0]
    """
    V, F = np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64)
    normal = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    twin = half_edge_twins(F)
    n, m = np.repeat(normal, 3, axis=0), normal[np.maximum(twin, 0) // 3]
    theta = np.where(twin >= 0, np.arctan2(np.linalg.norm(np.cross(n, m), axis=1), (n * m).sum(axis=1)), 0.0)
    length = np.linalg.norm(V[F[:, [1, 2, 0]]] - V[F], axis=2).ravel()
    area = np.linalg.norm(normal, axis=1) / 2
    return area * (theta * length).reshape(-1, 3).sum(axis=1) ** 2


def budget_marks(F, indicator, target, green=None):
    """Mark the faces of highest indicator, as many as keep :func:`red_green`'s output within ``target`` faces.

    The largest ``k`` whose ``k`` highest faces (ties: the lower index first) give at most ``target``
    faces, found by bisection on :func:`output_faces` (the closure only grows with the marks).

    Parameters
    ----------
    F : (nF, 3) int array
    indicator : (nF,) float array
    target : int
    green : (nG, 2) int array, optional

    Returns
    -------
    (nF,) bool array

    Examples
    --------
    >>> tet = [[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]]
    >>> budget_marks(tet, np.array([0.0, 3, 1, 2]), 12).tolist()  # one red face gives 10 faces, two 16
    [False, True, False, False]
    """
    order = np.argsort(-np.asarray(indicator, dtype=np.float64), kind="stable")
    lo, hi = 0, len(order)

    def marks(k):
        out = np.zeros(len(order), dtype=bool)
        out[order[:k]] = True
        return out

    while lo < hi:  # output_faces(marks(lo)) <= target, or lo = 0
        mid = (lo + hi + 1) // 2
        if output_faces(F, marks(mid), green) <= target:
            lo = mid
        else:
            hi = mid - 1
    return marks(lo)


def check_where(where, n_faces):
    """``where`` checked: None, a boolean mask of the ``n_faces`` input faces, a callable or a face budget.

    :func:`nmr_lite.refine` and :func:`nmr_lite.baselines.subdivision.iter_subdivide` call it before any work.

    Returns
    -------
    None, (n_faces,) bool array, callable or int

    Raises
    ------
    nmr_lite.arguments.ArgumentError
        For anything else, a mask of another length, or a budget below 1.

    Examples
    --------
    >>> check_where(500, 20), check_where([True, False], 2).tolist()
    (500, [True, False])
    >>> check_where([1, 0], 2)
    Traceback (most recent call last):
    ...
    nmr_lite.arguments.ArgumentError: where must be a face mask of bool, a callable or a face budget (int), got int64 array
    """
    if where is None or callable(where):
        return where
    if isinstance(where, (int, np.integer)) and not isinstance(where, (bool, np.bool_)):
        return check_int("where", where, minimum=1)
    mask = np.asarray(where)
    if mask.dtype != bool:
        raise ArgumentError("where must be a face mask of bool, a callable or a face budget (int), "
                            f"got {mask.dtype} array")
    if mask.shape != (n_faces,):
        raise ArgumentError(f"where: a face mask needs one entry per input face, {n_faces}; got shape {mask.shape}")
    return mask


def level_target(n_faces, budget, level, levels):
    """The face count a budget aims at after ``level`` of ``levels``, from ``n_faces`` before it.

    The first level refines every face the budget allows (``min(4 nF, B)``): on every test shape the
    first level of NMR gains the most, about 6 dB of P2F-PSNR over the coarse mesh. The later levels
    grow the face count by the same factor each, ``nF (B / nF)^(1 / levels left)``, the last to ``B``.
    ``docs/results.md``, "Adaptive refinement", has the measurements behind the choice.

    Examples
    --------
    >>> level_target(100, 1600, 1, 3), level_target(400, 1600, 2, 3), level_target(800, 1600, 3, 3)
    (400, 800, 1600)
    """
    if level == 1:
        return min(4 * n_faces, budget)
    return int(round(n_faces * (budget / n_faces) ** (1 / (levels - level + 1))))


def takes_offsets(where):
    """Whether a ``where`` callable needs a third argument, the predicted offsets (:func:`level_marks`).

    It does if it has three positional parameters without a default, or takes ``*args``; a third
    parameter with a default (``def marks(V, F, state=state)``) gets nothing.

    Examples
    --------
    >>> takes_offsets(lambda V, F: None), takes_offsets(lambda V, F, offsets: None), takes_offsets(print)
    (False, True, True)
    >>> takes_offsets(lambda V, F, counts=None: None)
    False
    """
    try:
        parameters = list(inspect.signature(where).parameters.values())
    except (TypeError, ValueError):  # no signature to read: called with the two arguments
        return False
    positional = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    required = sum(p.kind in positional and p.default is inspect.Parameter.empty for p in parameters)
    return required >= 3 or any(p.kind is inspect.Parameter.VAR_POSITIONAL for p in parameters)


def predicted_offsets(P, F, place, view):
    """How far the refinement would move the new vertices of ``F``'s faces if it refined them all, (nF,) float64.

    One uniform step of ``place`` (every face marked, :func:`red_green`): for each
    face, the largest distance of the new vertex on one of its three edges from
    that edge's midpoint, in the coordinates of ``view``. A ``where`` callable
    that takes three arguments gets these as its third (:func:`level_marks`).

    Examples
    --------
    >>> V, F = np.eye(4)[:, :3], np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])
    >>> lift = lambda P, F, level: np.concatenate([P, P[level.edges].mean(axis=1) + [0, 0, 0.1]])
    >>> predicted_offsets(V, F, lift, np.asarray).round(6).tolist()  # every new vertex lifted by 0.1
    [0.1, 0.1, 0.1, 0.1]
    """
    uniform = red_green(F, np.ones(len(F), dtype=bool))
    V, Vu = view(P), view(place(P, F, uniform))
    moved = np.linalg.norm(Vu[len(V):] - V[uniform.edges].mean(axis=1), axis=1)
    return moved[edge_topology(F)[1]].max(axis=1)  # uniform.edges are edge_topology's edges, in its order


def level_marks(where, V, F, origin, green, level, levels, offsets=None):
    """The marks of one level from a checked ``where`` (:func:`check_where`).

    A mask marks the faces lying in marked input faces (``origin``: the input face of each face); a
    callable gets ``(V, F)``, or ``(V, F, offsets)`` if it takes three arguments (``offsets``:
    :func:`predicted_offsets`), and must return a bool mask of ``F``'s faces; a budget ``B`` gives this
    level the target :func:`level_target` and marks by :func:`dihedral_indicator` (:func:`budget_marks`).

    Examples
    --------
    >>> tet = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])
    >>> level_marks(np.array([True, False, False, False]), None, tet, np.arange(4), None, 1, 1).tolist()
    [True, False, False, False]
    >>> level_marks(lambda V, F, offsets: offsets > 0.5, None, tet, None, None, 1, 1, np.arange(4.0)).tolist()
    [False, True, True, True]
    """
    if callable(where):
        mask = where(V, F) if offsets is None else where(V, F, offsets)
        if not (isinstance(mask, np.ndarray) and mask.dtype == bool and mask.shape == (len(F),)):
            raise ArgumentError(f"where: the callable must return a bool array of shape ({len(F)},) for level {level}, "
                                f"got {type(mask).__name__} {getattr(mask, 'dtype', '')} {getattr(mask, 'shape', '')}")
        return mask
    if isinstance(where, int):
        return budget_marks(F, dihedral_indicator(V, F), level_target(len(F), where, level, levels), green)
    return where[origin]


def iter_adaptive(P, F, levels, where, place, view=np.asarray):
    """Adaptive refinement, level by level: marks, then :func:`red_green`, then positions.

    Parameters
    ----------
    P : (nV, 3) array or tensor, or a state
        Coarse positions, or whatever ``place`` takes (a network's state,
        :meth:`nmr_lite.nmr.model.NMR.initial_state`).
    F : (nF, 3) int array
    levels : int
    where : checked by :func:`check_where` (not None)
    place : callable
        ``place(P, F, level) -> P1``: the positions (or state) of the refined mesh (old vertices first).
    view : callable
        ``view(P)``: the positions the marks are computed from (``where``'s coordinates).

    Yields
    ------
    (P_l, AdaptiveLevel)
        For levels 1..levels; ``P_l`` as ``place`` returned it.

    Examples
    --------
    >>> V, F = np.eye(4)[:, :3], np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])
    >>> mid = lambda P, F, level: np.concatenate([P, P[level.edges].mean(axis=1)])
    >>> [(len(P), len(level.faces)) for P, level in iter_adaptive(V, F, 2, np.eye(4, dtype=bool)[0], mid)]
    [(7, 10), (19, 34)]
    """
    F = np.asarray(F, dtype=np.int64)
    origin, green = np.arange(len(F)), None
    wants_offsets = callable(where) and takes_offsets(where)
    for level in range(1, levels + 1):
        predicted = predicted_offsets(P, F, place, view) if wants_offsets else None
        marked = level_marks(where, view(P), F, origin, green, level, levels, predicted)
        topology = red_green(F, marked, green)
        P = place(P, F, topology)
        F, green, origin = topology.faces, topology.green, origin[topology.parent]
        yield P, topology
