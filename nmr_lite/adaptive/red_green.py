"""Conforming red-green refinement (Bank, Sherman and Weiser): the topology of one level from a face mask.

A marked face is split 1 -> 4 (*red*, into midpoint subdivision's four children); a face with two
or three split edges becomes red, to the closure's fixed point; a face with one split edge is
closed 1 -> 2 (*green*). A green face is never split further: the next level undoes its pair and
splits or closes its parent. The rules in full, the order of the new vertices and faces and the
rings next to green faces: ``docs/reference.md``, "Adaptive refinement". Which faces to mark:
:mod:`nmr_lite.adaptive.policy`.
"""

from typing import NamedTuple

import numpy as np

from nmr_lite.arguments import ArgumentError
from nmr_lite.nmr.connectivity import edge_rows, edge_topology, half_edge_twins, opposite_vertex_dict
from nmr_lite.nmr.topology import midpoint_faces, new_vertex_half_flaps, ring_half_flaps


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


def _checked(F, green):
    """``F`` (nF, 3) int64 and ``green`` (nG, 2) int64, or :func:`red_green`'s refusal."""
    F = np.asarray(F, dtype=np.int64)
    if F.ndim != 2 or F.shape[1] != 3 or not len(F):
        raise ArgumentError(f"F must be a non-empty (nF, 3) face array, got shape {F.shape}")
    green = np.empty((0, 2), np.int64) if green is None else np.asarray(green, dtype=np.int64).reshape(-1, 2)
    if green.size and not 0 <= green.min() <= green.max() < len(F):
        raise ArgumentError(f"green: pairs of rows of F's {len(F)} faces, got rows {green.min()} to {green.max()}")
    return F, green


def _checked_marks(marked, n_faces):
    """``marked`` (n_faces,) bool, or :func:`red_green`'s refusal."""
    marked = np.asarray(marked, dtype=bool)
    if marked.shape != (n_faces,):
        raise ArgumentError(f"marked: a face mask needs one entry per face, {n_faces}; got shape {marked.shape}")
    return marked


class _Coarse(NamedTuple):
    """A level's input with its green pairs undone (the coarse mesh) and its topology: what the closure reads."""

    n_coarse: int  # vertices of the input
    faces: np.ndarray  # (nFc, 3): the input's faces outside green pairs, then the pairs' parents
    edges: np.ndarray  # (nE, 2): edge_topology's edges of faces
    face_edges: np.ndarray  # (nFc, 3): edge_topology's edges of every face
    origin: np.ndarray  # (nFc,): the input row each coarse face comes from (a parent: its first child)
    second: np.ndarray  # (nG,): the input row of each parent's second child
    parents: np.ndarray  # (nG,): the rows of the green pairs' parents
    hanging: np.ndarray  # (nG,): the vertex m on each parent's hanging edge x -> y
    halves: np.ndarray  # (nG, 2): the edge rows of x -> m and m -> y, -1 for no edge


def _undone(F, green):
    """The :class:`_Coarse` of ``F`` (nF, 3) int64 with its ``green`` pairs (nG, 2) int64 undone."""
    c1, c2 = green.T
    kept = np.setdiff1d(np.arange(len(F)), green.ravel())
    parents = np.stack([F[c1, 0], F[c2, 1], F[c1, 2]], axis=1)  # (x, y, z), hanging edge x -> y
    Fc = np.concatenate([F[kept], parents])
    E, FE = edge_topology(Fc)
    n, prow, hang = int(F.max()) + 1, len(kept) + np.arange(len(green)), F[c1, 1]
    sub = np.stack([edge_rows(E, n, Fc[prow, 0], hang), edge_rows(E, n, hang, Fc[prow, 1])], axis=1)
    return _Coarse(n, Fc, E, FE, np.concatenate([kept, c1]), c2, prow, hang, sub)


class _Closure(NamedTuple):
    """The red-green closure of one level's marks, on its :class:`_Coarse` mesh."""

    red: np.ndarray  # (nFc,) bool: the faces split red
    split: np.ndarray  # (nE,) bool: the split edges
    vertex: np.ndarray  # (nE,): the hanging vertex on an edge, -1 where none
    twice: np.ndarray  # (nG, 2) bool: a split half under a red parent, whose corner child is closed green too


def _closure(mesh, marked):
    """The :class:`_Closure` of ``marked`` (nF,) bool on a :class:`CoarseLevel`'s coarse mesh, or the refusal."""
    marked, coarse = _checked_marks(marked, len(mesh.faces)), mesh.coarse
    FE, prow, sub = coarse.face_edges, coarse.parents, coarse.halves
    red = marked[coarse.origin]
    red[prow] |= marked[coarse.second]  # a parent is marked where either child is
    vertex = np.full(len(coarse.edges), -1)
    vertex[FE[prow, 0]] = coarse.hanging
    split = vertex >= 0
    while True:  # to the fixed point: a loop over closure rounds, not over mesh elements
        split[FE[red]] = True
        grown = red | (split[FE].sum(axis=1) >= 2)
        grown[prow] |= (split[sub] & (sub >= 0)).any(axis=1)
        if np.array_equal(grown, red):
            break
        red = grown
    return _Closure(red, split, vertex, split[sub] & (sub >= 0) & red[prow, None])


class CoarseLevel(NamedTuple):
    """One adaptive level's input and the topology its steps read, built once, first, by :func:`coarse_level`.

    Examples
    --------
    >>> mesh = coarse_level([[0, 1, 2], [0, 2, 3]], twins=True); mesh.coarse.face_edges.tolist(), mesh.twins.tolist()
    ([[0, 3, 1], [1, 4, 2]], [-1, -1, 3, 2, -1, -1])
    """

    faces: np.ndarray  # (nF, 3) int64: the input, green faces included
    green: np.ndarray  # (nG, 2) int64: its green pairs
    coarse: _Coarse  # the faces with the pairs undone, their edges and face_edges (edge_topology's), the pairs' parents
    twins: np.ndarray  # (3 nF,) int64: half_edge_twins of faces, if asked for (else None)
    edges: np.ndarray  # (nE, 2) int64: edge_topology's edges of faces, if asked for (else None)
    face_edges: np.ndarray  # (nF, 3) int64: every face's rows of edges, built with them


def coarse_level(F, green=None, *, twins=False, edges=False):
    """The :class:`CoarseLevel` of what :func:`red_green` takes and refuses; ``twins``, ``edges``: build those too.

    Examples
    --------
    >>> coarse_level([[0, 1, 2], [0, 2, 3]], edges=True).edges.tolist()
    [[0, 1], [0, 2], [0, 3], [1, 2], [2, 3]]
    """
    F, green = _checked(F, green)
    coarse, E, FE = _undone(F, green), None, None
    if edges:  # the faces' own edges: the coarse mesh's where there is no pair to undo
        E, FE = edge_topology(F) if len(green) else (coarse.edges, coarse.face_edges)
    return CoarseLevel(F, green, coarse, half_edge_twins(F) if twins else None, E, FE)


def uniform_level(mesh):
    """The :class:`AdaptiveLevel` of every face of ``mesh`` (``edges=True``) split red, no green pair undone.

    Examples
    --------
    >>> len(uniform_level(coarse_level([[0, 1, 2], [0, 2, 3]], edges=True)).faces)
    8
    """
    # that is midpoint subdivision of the faces as they are, whose vertex and face orders red_green keeps
    F, E, FE, n = mesh.faces, mesh.edges, mesh.face_edges, mesh.coarse.n_coarse
    return AdaptiveLevel(E, midpoint_faces(F, FE, n), new_vertex_half_flaps(F, E, FE), n, mesh.green[:0],
                         np.tile(np.arange(len(F)), 4))


def level_output_faces(mesh, marked):
    """:func:`output_faces` of a :class:`CoarseLevel` ``mesh`` and ``marked`` (nF,) bool, from its topology.

    Examples
    --------
    >>> level_output_faces(coarse_level([[0, 1, 2], [0, 2, 3]]), [True, False])
    6
    """
    closure, coarse = _closure(mesh, marked), mesh.coarse
    green_faces = (closure.split[coarse.face_edges].sum(axis=1) == 1) & ~closure.red
    return int(len(coarse.faces) + 3 * closure.red.sum() + green_faces.sum() + closure.twice.sum())


def level_red_green(mesh, marked):
    """:func:`red_green` of a :class:`CoarseLevel` ``mesh`` and ``marked`` (nF,) bool, from its topology.

    Examples
    --------
    >>> level_red_green(coarse_level([[0, 1, 2], [0, 2, 3]]), [True, False]).green.tolist()
    [[4, 5]]
    """
    closure, coarse = _closure(mesh, marked), mesh.coarse
    n, Fc, E, FE, origin, prow, sub = (coarse.n_coarse, coarse.faces, coarse.edges, coarse.face_edges,
                                       coarse.origin, coarse.parents, coarse.halves)
    red, split, vertex = closure.red, closure.split, closure.vertex
    new = split & (vertex < 0)
    vertex[new] = n + np.arange(new.sum())
    mid = np.where(split[FE], vertex[FE], -1)  # (nFc, 3): the vertex on edges ab, bc, ca
    count = split[FE].sum(axis=1)
    R, G, U = np.flatnonzero(red), np.flatnonzero(~red & (count == 1)), np.flatnonzero(count == 0)
    children = midpoint_faces(Fc[R], mid[R], 0)
    # a red parent's corner children (x, m, zx) and (y, yz, m) closed green where a half of x -> y is split
    rank = np.full(len(Fc), -1)
    rank[R] = np.arange(len(R))
    p, side = np.nonzero(closure.twice)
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


def output_faces(F, marked, green=None):
    """How many faces :func:`red_green` gives (an int), without building them; takes and refuses what it does.

    Examples
    --------
    >>> output_faces([[0, 1, 2], [0, 2, 3]], [True, False])
    6
    """
    return level_output_faces(coarse_level(F, green), marked)


def red_green(F, marked, green=None):
    """One level of conforming red-green refinement (vectorized).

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

    Raises
    ------
    nmr_lite.arguments.ArgumentError
        If ``F`` is no non-empty (nF, 3) array, ``marked`` has another length or ``green`` names no face of ``F``.

    Examples
    --------
    >>> tet = [[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]]
    >>> level = red_green(tet, [True, False, False, False])  # one red face, three green ones
    >>> len(level.faces), len(level.green), level.flaps[0, :, 1].tolist()  # vertex 4 on (0, 1): green side 0, 3, -1
    (10, 3, [0, 3, -1, 1, 6, 5])
    >>> red_green(tet, [True])
    Traceback (most recent call last):
    ...
    nmr_lite.arguments.ArgumentError: marked: a face mask needs one entry per face, 4; got shape (1,)
    """
    return level_red_green(coarse_level(F, green), marked)


def red_green_explicit(F, marked, green=None):
    """Explicit-loop twin of :func:`red_green` (for teaching): dictionaries, a work list, walks about vertices.

    The rings are read off the refined mesh: about new vertex ``m`` on edge ``(a, b)``, the neighbours
    counter-clockwise from ``a`` up to ``b`` fill slots 1, 2 (one neighbour: slot 1, and slot 2 is
    empty; none, a boundary: both empty), those from ``b`` up to ``a`` slots 4, 5. Three neighbours on
    a side occur only beside a corner child of a red parent closed green in the same level; the one on
    the child's split edge is left out, so the ring is that of the parent's red split. Takes, gives
    and refuses what :func:`red_green` does.

    Examples
    --------
    >>> tet = [[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]]
    >>> a, b = red_green(tet, [True, False, False, False]), red_green_explicit(tet, [True, False, False, False])
    >>> all(np.array_equal(x, y) for x, y in zip(a, b))
    True
    """
    F, green = _checked(F, green)
    marked = _checked_marks(marked, len(F))
    F = [tuple(f) for f in F.tolist()]
    n = max(max(f) for f in F) + 1
    pairs = [tuple(g) for g in green.tolist()]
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
