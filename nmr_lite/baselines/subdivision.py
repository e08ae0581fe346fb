"""Classic subdivision schemes on the midpoint topology, the baselines of Sec. 5: midpoint, Loop, (modified) butterfly.

Every scheme returns the connectivity of :func:`nmr_lite.nmr.topology.midpoint_subdivide` (old vertices first,
new vertex ``nV + e`` on edge ``e`` of :func:`nmr_lite.nmr.connectivity.edge_topology`) and differs only in where
the vertices go. Each takes an edge-manifold, consistently oriented mesh, closed or open, and has boundary rules;
each beyond midpoint has an ``*_explicit`` twin in Python loops that reads like its paper (``docs/reference.md``,
"Baselines" and "Meshes with boundary"). The examples use the octahedron, whose first edge ``(0, 2)`` carries new
vertex 6.
"""

import functools

import numpy as np

from nmr_lite.arguments import ArgumentError
from nmr_lite.adaptive.policy import check_where, iter_adaptive
from nmr_lite.nmr.connectivity import (
    edge_rows,
    edge_topology,
    half_edge_twins,
    half_edges,
    next_half_edge,
    one_ring_explicit,
    opposite_vertex_dict,
    prev_half_edge,
)
from nmr_lite.nmr.topology import midpoint_faces, midpoint_subdivide, midpoint_subdivide_explicit


def midpoint(V, F):
    """One level of midpoint subdivision, the topology update alone: the ``"midpoint"`` baseline.

    Returns
    -------
    V1 : (nV + nE, 3) array, dtype of ``V``
    F1 : (4 nF, 3) int64 array

    Examples
    --------
    >>> V = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
    >>> F = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    >>> V1, F1 = midpoint(V, F); V1.shape, F1.shape, V1[6].tolist()
    ((18, 3), (32, 3), [0.5, 0.5, 0.0])
    """
    V1, F1, _ = midpoint_subdivide(V, F)
    return V1, F1


def _half_edge_arrays(V, F):
    """What the vectorized schemes share: float64 ``V``, int64 ``F``, ``edge_topology(F)``; per half-edge its start,
    end, opposite vertex and twin (-1: none); per edge ``(a, b)`` its half-edge ``a -> b`` (else ``b -> a``); per
    vertex the boundary vertices before and after it (twinless ``before -> v -> after``), -1 inside."""
    V, F = np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64)
    E, FE = edge_topology(F)
    src, dst, opp = half_edges(F)
    twin, h = half_edge_twins(F), np.empty(len(E), dtype=np.int64)
    for side in (np.flatnonzero(src > dst), np.flatnonzero(src < dst)):  # a -> b wins where it exists
        h[FE.ravel()[side]] = side
    rim = twin < 0
    before, after = np.full(len(V), -1), np.full(len(V), -1)
    after[src[rim]], before[dst[rim]] = dst[rim], src[rim]
    return V, F, E, FE, src, dst, opp, twin, h, before, after


def _wing_sum(V, src, dst, opp, twin, *, h, t):
    """Sum of the four butterfly wings of the edges with half-edges ``h`` and twins ``t``. A wing missing
    across a boundary half-edge ``x -> y`` of face ``(x, y, z)`` is reflected, ``x + y - z``."""
    total = 0
    for g in (next_half_edge(h), prev_half_edge(h), next_half_edge(t), prev_half_edge(t)):
        total = total + np.where((twin[g] >= 0)[:, None], V[opp[twin[g]]], V[src[g]] + V[dst[g]] - V[opp[g]])
    return total


def _four_point(V, src, dst, before, after, *, g, w):
    """The four-point rule on boundary half-edges ``g = x -> y``: ``(1/2 + w)(x + y) - w (before[x] + after[y])``."""
    x, y = src[g], dst[g]
    return (1 / 2 + w) * (V[x] + V[y]) - w * (V[before[x]] + V[after[y]])


def _edges_explicit(opposite):
    """The edges ``(a, b)``, ``a < b``, of a half-edge dict, boundary edges included, in edge_topology's order."""
    return sorted({(min(i, j), max(i, j)) for i, j in opposite})


def _boundary_explicit(opposite):
    """``(before, after)`` dicts: for a boundary vertex ``v``, the twinless half-edges ``before -> v -> after``."""
    after = {i: j for i, j in opposite if (j, i) not in opposite}
    return {j: i for i, j in after.items()}, after


def _four_point_explicit(V, opposite, before, after, a, b, *, w):
    """Explicit twin of :func:`_four_point` for the boundary edge ``(a, b)``."""
    x, y = (a, b) if (a, b) in opposite else (b, a)  # the boundary half-edge: the mesh on its left
    return (1 / 2 + w) * (V[x] + V[y]) - w * (V[before[x]] + V[after[y]])


# --------------------------------------------------------------------------
# Loop (1987)


def loop_beta(n, rule="loop"):
    """Loop's weight ``beta`` (float64) of each of the ``n`` (int or int array) neighbours of an old vertex.

    ``rule="loop"``: Loop's (1987); ``"warren"``: Warren's simplification, as ``igl.loop`` (libigl 2.6). The two
    agree at ``n = 3`` and ``n = 6``. Raises ValueError for another ``rule``.

    Examples
    --------
    >>> loop_beta(np.array([3, 4, 6])).tolist(), loop_beta(np.array([3, 4, 6]), rule="warren").tolist()
    ([0.1875, 0.12109375, 0.0625], [0.1875, 0.09375, 0.0625])
    """
    n = np.asarray(n, dtype=np.float64)
    if rule == "loop":
        return (5 / 8 - (3 / 8 + np.cos(2 * np.pi / n) / 4) ** 2) / n  # Loop (1987); v -> (1 - n beta) v + beta sum
    if rule == "warren":
        return np.where(n == 3, 3 / 16, 3 / (8 * n))  # Warren's simplification, igl.loop's
    raise ArgumentError(f"unknown Loop weight rule {rule!r}; choose 'loop' or 'warren'")


def loop_subdivide(V, F, rule="loop"):
    """One level of Loop subdivision (Loop 1987), vectorized, with the crease rules on boundaries.

    Parameters
    ----------
    V : (nV, 3) float array
    F : (nF, 3) int array
        Edge-manifold, consistently oriented; boundaries allowed.
    rule : {"loop", "warren"}
        The ``beta`` of :func:`loop_beta`; ``"warren"`` reproduces ``igl.loop``.

    Returns
    -------
    V1 : (nV + nE, 3) float64 array
    F1 : (4 nF, 3) int64 array

    Examples
    --------
    >>> V = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
    >>> F = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    >>> V1, F1 = loop_subdivide(V, F); V1[0].tolist(), V1[6].tolist()  # (1 - 4 beta) v; 3/8 (a + b)
    ([0.515625, 0.0, 0.0], [0.375, 0.375, 0.0])
    >>> loop_subdivide(V[[0, 2, 4]], [[0, 1, 2]])[0].tolist()[:4]  # one triangle: all boundary
    [[0.75, 0.125, 0.125], [0.125, 0.75, 0.125], [0.125, 0.125, 0.75], [0.5, 0.5, 0.0]]
    """
    V, F, _, FE, src, dst, opp, twin, h, before, after = _half_edge_arrays(V, F)
    edge_points = 3 / 8 * (V[src[h]] + V[dst[h]]) + 1 / 8 * (V[opp[h]] + V[opp[twin[h]]])
    rim = twin[h] < 0  # boundary edges: their midpoints
    edge_points[rim] = 1 / 2 * (V[src[h[rim]]] + V[dst[h[rim]]])
    # every neighbour of v is the end of exactly one half-edge leaving v
    valence = np.bincount(src, minlength=len(V))
    ring_sum = np.zeros_like(V)
    np.add.at(ring_sum, src, V[dst])
    beta = loop_beta(valence, rule)[:, None]
    vertex_points = (1 - valence[:, None] * beta) * V + beta * ring_sum
    b = after >= 0  # boundary vertices: from their two boundary neighbours only
    vertex_points[b] = 3 / 4 * V[b] + 1 / 8 * (V[before[b]] + V[after[b]])
    return np.concatenate([vertex_points, edge_points]), midpoint_faces(F, FE, len(V))


def loop_subdivide_explicit(V, F, rule="loop"):
    """Explicit-loop twin of :func:`loop_subdivide`, reading like Loop's paper: the same arguments and result.

    Examples
    --------
    >>> V = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
    >>> F = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    >>> bool(np.allclose(loop_subdivide_explicit(V, F)[0], loop_subdivide(V, F)[0]))
    True
    """
    V = np.asarray(V, dtype=np.float64)
    V1, F1, _ = midpoint_subdivide_explicit(V, F)
    n = len(V)
    opposite = opposite_vertex_dict(F)
    before, after = _boundary_explicit(opposite)
    for e, (a, b) in enumerate(_edges_explicit(opposite)):
        if (a, b) in opposite and (b, a) in opposite:
            V1[n + e] = 3 / 8 * (V[a] + V[b]) + 1 / 8 * (V[opposite[(a, b)]] + V[opposite[(b, a)]])
        else:  # a boundary edge
            V1[n + e] = 1 / 2 * (V[a] + V[b])
    some_neighbour = {a: b for a, b in opposite}
    for v in range(n):
        if v in after:  # a boundary vertex
            V1[v] = 3 / 4 * V[v] + 1 / 8 * (V[before[v]] + V[after[v]])
            continue
        ring = one_ring_explicit(opposite, v, some_neighbour[v])
        beta = float(loop_beta(len(ring), rule))
        V1[v] = (1 - len(ring) * beta) * V[v] + beta * sum(V[x] for x in ring)
    return V1, F1


# --------------------------------------------------------------------------
# butterfly (Dyn, Levin, Gregory 1990)


def butterfly_subdivide(V, F, w=1 / 16):
    """One level of butterfly subdivision (Dyn, Levin, Gregory 1990), vectorized: old vertices stay.

    The 8-point stencil ``1/2 (a + b) + 2w (o0 + o1) - w (wings)`` at every valence, as PyMeshLab's; a boundary
    edge by DLG's four-point rule with the same ``w``; a wing missing across a boundary edge reflected.

    Parameters
    ----------
    V, F
        As :func:`loop_subdivide`.
    w : float
        Tension: ``1/16`` gives the classic ``1/2, 1/8, -1/16``; ``0`` is midpoint subdivision.

    Returns
    -------
    V1, F1
        As :func:`loop_subdivide`.

    Examples
    --------
    >>> V = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
    >>> F = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    >>> V1, F1 = butterfly_subdivide(V, F); V1[0].tolist(), V1[6].tolist()  # old vertices stay
    ([1.0, 0.0, 0.0], [0.625, 0.625, 0.0])
    >>> butterfly_subdivide(V[[0, 2, 4]], [[0, 1, 2]])[0][3].tolist()  # a triangle: 9/16 (a + b) - 1/8 c
    [0.5625, 0.5625, -0.125]
    """
    V, F, _, FE, src, dst, opp, twin, h, before, after = _half_edge_arrays(V, F)
    t = twin[h]  # -1 on boundary edges: what they get here is replaced below
    wings = _wing_sum(V, src, dst, opp, twin, h=h, t=t)
    edge_points = 1 / 2 * (V[src[h]] + V[dst[h]]) + 2 * w * (V[opp[h]] + V[opp[t]]) - w * wings
    edge_points[t < 0] = _four_point(V, src, dst, before, after, g=h[t < 0], w=w)
    return np.concatenate([V, edge_points]), midpoint_faces(F, FE, len(V))


def _wings(V, opposite, a, b):
    """The four wing points of interior edge ``(a, b)``, across the other edges of its faces; one missing across a
    boundary edge ``(x, y)`` of face ``(x, y, z)`` reflected, ``x + y - z``."""
    o0, o1 = opposite[(a, b)], opposite[(b, a)]
    sides = ((b, o0, a), (o0, a, b), (a, o1, b), (o1, b, a))
    return [V[opposite[(y, x)]] if (y, x) in opposite else V[x] + V[y] - V[z] for x, y, z in sides]


def butterfly_subdivide_explicit(V, F, w=1 / 16):
    """Explicit-loop twin of :func:`butterfly_subdivide`, reading like DLG's paper: the same arguments and result.

    Examples
    --------
    >>> V = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
    >>> F = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    >>> bool(np.allclose(butterfly_subdivide_explicit(V, F)[0], butterfly_subdivide(V, F)[0]))
    True
    """
    V = np.asarray(V, dtype=np.float64)
    V1, F1, _ = midpoint_subdivide_explicit(V, F)
    opposite = opposite_vertex_dict(F)
    before, after = _boundary_explicit(opposite)
    for e, (a, b) in enumerate(_edges_explicit(opposite)):
        if (a, b) not in opposite or (b, a) not in opposite:  # a boundary edge
            V1[len(V) + e] = _four_point_explicit(V, opposite, before, after, a, b, w=w)
            continue
        wings = sum(_wings(V, opposite, a, b))
        V1[len(V) + e] = 1 / 2 * (V[a] + V[b]) + 2 * w * (V[opposite[(a, b)]] + V[opposite[(b, a)]]) - w * wings
    return V1, F1


# --------------------------------------------------------------------------
# modified butterfly (Zorin, Schroeder, Sweldens 1996)


def modified_butterfly_weights(K, j):
    """ZSS96's weight (float64) of neighbour ``j`` of an end of valence ``K != 6`` (int or int arrays, broadcast).

    ``K`` at least 3, ``j`` in ``0 .. K-1``: ``v_0`` the edge's other end, then the following neighbours. The new
    vertex is ``3/4 v + sum_j s_j v_j``; the weights are symmetric in ``j <-> K - j`` and sum to ``1/4``.

    Examples
    --------
    >>> modified_butterfly_weights(3, np.arange(3)).round(4).tolist()
    [0.4167, -0.0833, -0.0833]
    >>> modified_butterfly_weights(4, np.arange(4)).tolist()
    [0.375, 0.0, -0.125, 0.0]
    """
    K, j = np.broadcast_arrays(np.asarray(K, dtype=np.int64), np.asarray(j, dtype=np.int64))
    angle = 2 * np.pi * j / K
    general = (1 / 4 + np.cos(angle) + 1 / 2 * np.cos(2 * angle)) / K  # ZSS96, K >= 5
    k3 = np.where(j == 0, 5 / 12, -1 / 12)  # ZSS96, K = 3: 5/12, -1/12, -1/12
    k4 = np.select([j == 0, j == 2], [3 / 8, -1 / 8], 0.0)  # ZSS96, K = 4: 3/8, 0, -1/8, 0
    return np.select([K == 3, K == 4], [k3, k4], general)


def modified_butterfly_subdivide(V, F, w=0.0):
    """One level of modified butterfly subdivision (Zorin, Schroeder, Sweldens 1996), vectorized: old vertices stay.

    An edge with both ends of valence 6 takes the regular 10-point stencil, an end of valence ``K != 6`` its
    ``K``-point rule (:func:`modified_butterfly_weights`; two such ends, the average); boundaries as OpenMesh's
    ``ModifiedButterFlyT``.

    Parameters
    ----------
    V, F
        As :func:`loop_subdivide`.
    w : float
        Tension of the 10-point stencil; ``0`` is the classic 8-point butterfly.

    Returns
    -------
    V1, F1
        As :func:`loop_subdivide`.

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]])
    >>> modified_butterfly_subdivide(V, F)[0][4].round(4).tolist()  # edge (0, 1) of a tetrahedron: K = 3
    [0.5833, -0.0833, -0.0833]
    """
    V, F, E, FE, src, dst, opp, twin, h, before, after = _half_edge_arrays(V, F)
    valence = np.bincount(src, minlength=len(V))

    def rotate(g):  # a -> x becomes a -> (the next neighbour of a, counter-clockwise)
        return twin[prev_half_edge(g)]

    def far(g):  # the neighbour of a straight across from x, for valence 6
        return dst[rotate(rotate(rotate(g)))]

    t = twin[h]  # -1 on boundary edges; where a stencil leaves the mesh, it is replaced below
    wings = _wing_sum(V, src, dst, opp, twin, h=h, t=t)
    edge_points = ((1 / 2 - w) * (V[src[h]] + V[dst[h]]) + (1 / 8 + 2 * w) * (V[opp[h]] + V[opp[t]])
                   - (1 / 16 + w) * wings + w * (V[far(h)] + V[far(t)]))
    inside = after < 0  # interior vertices
    near = (t >= 0) & ~(inside[src[h]] & inside[dst[h]])  # interior edges with an end on the boundary
    hn, tn = h[near], t[near]
    edge_points[near] = 1 / 2 * (V[src[hn]] + V[dst[hn]]) + 1 / 8 * (V[opp[hn]] + V[opp[tn]]) - 1 / 16 * wings[near]

    # extraordinary ends: 3/4 v + sum_j s_j v_j over the one-ring from the other end,
    # all such (edge, end) pairs at once, one rotation step per ring position j
    outgoing = np.concatenate([h, t])  # a -> b, then b -> a
    K = valence[src[outgoing]]
    pick = np.flatnonzero((K != 6) & inside[src[outgoing]] & np.tile(t >= 0, 2))
    g, K = outgoing[pick], K[pick]
    points = 3 / 4 * V[src[g]]
    for j in range(int(K.max(initial=0))):
        active = j < K
        points[active] += modified_butterfly_weights(K[active], j)[:, None] * V[dst[g[active]]]
        g = rotate(g)
    total = np.zeros((len(E), 3))
    count = np.zeros(len(E))
    edge = pick % len(E)
    np.add.at(total, edge, points)
    np.add.at(count, edge, 1)
    irregular = count > 0
    edge_points[irregular] = total[irregular] / count[irregular, None]
    edge_points[t < 0] = _four_point(V, src, dst, before, after, g=h[t < 0], w=1 / 16)
    return np.concatenate([V, edge_points]), midpoint_faces(F, FE, len(V))


def modified_butterfly_subdivide_explicit(V, F, w=0.0):
    """Explicit-loop twin of :func:`modified_butterfly_subdivide`, reading like ZSS96: the same arguments and result.

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]])
    >>> bool(np.allclose(modified_butterfly_subdivide_explicit(V, F)[0], modified_butterfly_subdivide(V, F)[0]))
    True
    """
    V = np.asarray(V, dtype=np.float64)
    V1, F1, _ = midpoint_subdivide_explicit(V, F)
    opposite = opposite_vertex_dict(F)
    before, after = _boundary_explicit(opposite)
    for e, (a, b) in enumerate(_edges_explicit(opposite)):
        if (a, b) not in opposite or (b, a) not in opposite:  # a boundary edge
            V1[len(V) + e] = _four_point_explicit(V, opposite, before, after, a, b, w=1 / 16)
            continue
        rings = {v: one_ring_explicit(opposite, v, u) for v, u in ((a, b), (b, a)) if v not in after}  # interior ends
        o0, o1 = opposite[(a, b)], opposite[(b, a)]
        if any(len(ring) != 6 for ring in rings.values()):
            rules = []
            for v, ring in rings.items():
                if len(ring) != 6:
                    s = [float(modified_butterfly_weights(len(ring), j)) for j in range(len(ring))]
                    rules.append(3 / 4 * V[v] + sum(sj * V[x] for sj, x in zip(s, ring)))
            p = sum(rules) / len(rules)
        elif len(rings) < 2:  # an end on the boundary: the 8-point stencil, missing wings reflected
            p = 1 / 2 * (V[a] + V[b]) + 1 / 8 * (V[o0] + V[o1]) - 1 / 16 * sum(_wings(V, opposite, a, b))
        else:
            wings = sum(_wings(V, opposite, a, b))
            p = ((1 / 2 - w) * (V[a] + V[b]) + (1 / 8 + 2 * w) * (V[o0] + V[o1])
                 - (1 / 16 + w) * wings + w * (V[rings[a][3]] + V[rings[b][3]]))
        V1[len(V) + e] = p
    return V1, F1


SCHEMES = {
    "midpoint": midpoint,
    "loop": loop_subdivide,
    "butterfly": butterfly_subdivide,
    "modified-butterfly": modified_butterfly_subdivide,
}
"""Classic schemes by name: ``name -> function(V, F) -> (V1, F1)`` for one level."""


def adaptive_positions(V, F, level, method="midpoint"):
    """The positions ((nV + nS, 3) float64) of one adaptive ``level`` of ``(V, F)`` by the scheme ``method``.

    ``level``: :func:`nmr_lite.adaptive.red_green.red_green` of ``F``; ``method``: a key of :data:`SCHEMES`. Old
    vertices stay; a split edge's new vertex goes where the uniform scheme puts it (``docs/reference.md``,
    "Adaptive refinement").

    Examples
    --------
    >>> from nmr_lite.adaptive.red_green import red_green
    >>> V, F = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 1], [0, 1, 0]]), np.array([[0, 1, 2], [0, 2, 3]])
    >>> adaptive_positions(V, F, red_green(F, [True, False]), "loop")[4:].tolist()  # (0, 1), (0, 2), (1, 2)
    [[0.5, 0.0, 0.0], [0.5, 0.5, 0.375], [1.0, 0.5, 0.5]]
    """
    V = np.asarray(V, dtype=np.float64)
    uniform, _ = SCHEMES[method](V, F)
    rows = edge_rows(edge_topology(F)[0], len(V), level.edges[:, 0], level.edges[:, 1])
    return np.concatenate([V, uniform[len(V) + rows]])


def iter_subdivide(V, F, levels, method="midpoint", where=None):
    """Apply a classic scheme ``levels`` times, yielding every level.

    Parameters
    ----------
    V : (nV, 3) float array
    F : (nF, 3) int array
    levels : int
    method : str
        A key of :data:`SCHEMES`.
    where : optional
        Refine adaptively (positions by :func:`adaptive_positions`): a bool mask of ``F``'s faces, a callable
        ``(V_l, F_l) -> mask`` (or ``(V_l, F_l, offsets) -> mask``, :func:`nmr_lite.adaptive.policy.level_marks`)
        called at every level, or a face budget (int) for the last level. None refines every face.

    Yields
    ------
    (V_l, F_l)
        Levels 1..levels, float64 positions and int64 faces.

    Raises
    ------
    ValueError
        For an unknown ``method``, when the first level is asked for.

    Examples
    --------
    >>> V = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
    >>> F = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    >>> [Fl.shape for _, Fl in iter_subdivide(V, F, 2, "loop", where=60)]  # a budget of 60 faces
    [(32, 3), (56, 3)]
    """
    if method not in SCHEMES:
        raise ArgumentError(f"unknown subdivision method {method!r}; choose one of {sorted(SCHEMES)}")
    V, F = np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64)
    if where is not None:
        where, place = check_where(where, len(F)), functools.partial(adaptive_positions, method=method)
        for P, level in iter_adaptive(V, F, levels, where, place):
            yield P, level.faces
        return
    for _ in range(levels):
        V, F = SCHEMES[method](V, F)
        yield V, F


def subdivide(V, F, levels, method="midpoint", where=None):
    """The list of :func:`iter_subdivide`'s levels ``(V_l, F_l)``: the same arguments and refusals.

    Examples
    --------
    >>> V = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
    >>> F = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    >>> [(Vl.shape, Fl.shape) for Vl, Fl in subdivide(V, F, 2, "modified-butterfly")]
    [((18, 3), (32, 3)), ((66, 3), (128, 3))]
    """
    return list(iter_subdivide(V, F, levels, method, where))
