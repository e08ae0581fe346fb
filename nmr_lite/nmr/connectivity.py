"""Half-edges, twins, edges, half-flaps and one-rings of a triangle mesh ``F`` (nF, 3) int.

Half-edge ``h = 3 f + c`` runs ``F[f, c] -> F[f, (c+1) % 3]``; ``-1`` marks what a boundary leaves out.
"""

import numpy as np


def half_edges(F):
    """Start, end and opposite vertex of every half-edge: ``src, dst, opp``, (3 nF,) int64 arrays.

    Examples
    --------
    >>> src, dst, opp = half_edges(np.array([[0, 1, 2]]))
    >>> src.tolist(), dst.tolist(), opp.tolist()
    ([0, 1, 2], [1, 2, 0], [2, 0, 1])
    """
    F = np.asarray(F, dtype=np.int64)
    return F.ravel(), F[:, [1, 2, 0]].ravel(), F[:, [2, 0, 1]].ravel()


def next_half_edge(h):
    """The next half-edge of ``h`` (int array) in its face, counter-clockwise: ``3 f + (c+1) % 3``.

    Examples
    --------
    >>> next_half_edge(np.arange(6)).tolist()
    [1, 2, 0, 4, 5, 3]
    """
    return h - h % 3 + (h + 1) % 3


def prev_half_edge(h):
    """The previous half-edge of ``h`` (int array) in its face: ``3 f + (c+2) % 3``.

    Examples
    --------
    >>> prev_half_edge(np.arange(6)).tolist()
    [2, 0, 1, 5, 3, 4]
    """
    return h - h % 3 + (h + 2) % 3


def half_edge_twins(F):
    """The twin (3 nF,) int64 of every half-edge, ``-1`` where no face lies across it (a boundary).

    ``F`` must be edge-manifold and consistently oriented; boundaries are allowed.

    Examples
    --------
    >>> half_edge_twins([[0, 1, 2], [0, 2, 3]]).tolist()  # a square: only 2 -> 0 and 0 -> 2 are paired
    [-1, -1, 3, 2, -1, -1]
    """
    src, dst, _ = half_edges(F)
    n = int(max(src.max(), dst.max())) + 1
    key, wanted = src * n + dst, dst * n + src
    order = np.argsort(key)
    twin = order[np.minimum(np.searchsorted(key[order], wanted), len(key) - 1)]
    return np.where(key[twin] == wanted, twin, -1)


def opposite_vertex_dict(F):
    """``{(i, j): k}``: the vertex opposite each half-edge ``i -> j``.

    Examples
    --------
    >>> opposite_vertex_dict([[0, 1, 2]])
    {(0, 1): 2, (1, 2): 0, (2, 0): 1}
    """
    opposite = {}
    for a, b, c in np.asarray(F).tolist():
        for i, j, k in ((a, b, c), (b, c, a), (c, a, b)):
            opposite[(i, j)] = k
    return opposite


def one_ring_explicit(opposite, a, start):
    """The neighbours (list of int) of vertex ``a``, counter-clockwise from its neighbour ``start``.

    ``opposite``: :func:`opposite_vertex_dict` of a closed mesh; after ``x`` comes ``opposite[(a, x)]``.

    Examples
    --------
    >>> one_ring_explicit(opposite_vertex_dict([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]]), 0, 1)
    [1, 2, 3]
    """
    ring = [start]
    while (nxt := opposite[(a, ring[-1])]) != start:
        ring.append(nxt)
    return ring


def edge_topology(F):
    """Unique edges ``E`` (nE, 2) int64, ``(a, b)`` with ``a < b`` in lexicographic order, and face edges ``FE``.

    ``FE`` (nF, 3) int64: the rows of ``E`` holding ``(a, b), (b, c), (c, a)`` of face ``(a, b, c)``.

    Examples
    --------
    >>> E, FE = edge_topology([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])  # a tetrahedron
    >>> E.tolist(), FE[0].tolist()  # face (0, 1, 2) has edges (0, 1), (1, 2), (2, 0)
    ([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]], [0, 3, 1])
    """
    F = np.asarray(F, dtype=np.int64)
    n = int(F.max()) + 1
    pairs = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    lo, hi = pairs.min(axis=1), pairs.max(axis=1)
    # one int64 key per pair sorts exactly like the lexicographic row order
    keys, inverse = np.unique(lo * n + hi, return_inverse=True)
    E = np.stack([keys // n, keys % n], axis=1)
    FE = inverse.reshape(3, -1).T
    return E, np.ascontiguousarray(FE)


def edge_rows(E, n, a, b):
    """Rows of ``E`` (as from :func:`edge_topology`) holding the edges ``(a, b)``, either order; -1 where none.

    ``n`` is more than every vertex index.

    Examples
    --------
    >>> edge_rows(np.array([[0, 1], [0, 2], [1, 2]]), 4, np.array([2, 3]), np.array([1, 0])).tolist()
    [2, -1]
    >>> edge_rows(np.zeros((0, 2), dtype=np.int64), 4, np.array([2]), np.array([1])).tolist()  # no edges
    [-1]
    """
    keys, want = E[:, 0] * n + E[:, 1], np.minimum(a, b) * n + np.maximum(a, b)
    if not len(keys):
        return np.full(np.shape(want), -1, dtype=np.int64)
    at = np.minimum(np.searchsorted(keys, want), len(keys) - 1)
    return np.where(keys[at] == want, at, -1)


def half_flaps(F):
    """Half-flap ``(i, j, k, l)`` (3 nF, 4) int64 of every half-edge ``i -> j``, as :func:`half_edge_twins` takes ``F``.

    ``k`` is opposite ``i -> j``, ``l`` opposite its twin ``j -> i`` (``-1`` on a boundary).

    Examples
    --------
    >>> half_flaps([[0, 1, 2]])[0].tolist()  # one triangle: no face across 0 -> 1
    [0, 1, 2, -1]
    """
    i, j, k = half_edges(F)
    twin = half_edge_twins(F)
    return np.stack([i, j, k, np.where(twin >= 0, k[twin], -1)], axis=1)


def half_flaps_explicit(F):
    """Explicit-loop twin of :func:`half_flaps`.

    Examples
    --------
    >>> F = [[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]]
    >>> np.array_equal(half_flaps_explicit(F), half_flaps(F))
    True
    """
    opposite = opposite_vertex_dict(F)
    flaps = []
    for a, b, c in np.asarray(F).tolist():
        for i, j, k in ((a, b, c), (b, c, a), (c, a, b)):
            flaps.append((i, j, k, opposite.get((j, i), -1)))
    return np.asarray(flaps, dtype=np.int64)


def vertex_valence(F):
    """Number of neighbours (edges) of every vertex, (nV,) int64.

    Examples
    --------
    >>> vertex_valence([[0, 1, 2], [0, 2, 3]]).tolist()  # a square of two triangles: 0 and 2 have three neighbours
    [3, 2, 3, 2]
    """
    return np.bincount(edge_topology(F)[0].ravel())


def laplacian_neighbours(F, n_vertices):
    """The neighbours ``N(i)`` of eq. 1's Laplacian: ``src, dst`` (m,) int64 pairs and ``degree`` (nV,) int64.

    Inside, the one-ring (the directed edges of ``F`` in face order); on a boundary, the two neighbours
    along it (the boundary-curve Laplacian, ``docs/reference.md``, "Meshes with boundary"), degree 2.
    ``F`` must be edge-manifold, consistently oriented, without bowtie vertices; boundaries are allowed.

    Examples
    --------
    >>> src, dst, degree = laplacian_neighbours([[0, 1, 2], [0, 2, 3]], 4)  # a square: all four on its rim
    >>> sorted(dst[src == 0].tolist()), degree.tolist()  # 0's rim neighbours are 1 and 3, not 2
    ([1, 3], [2, 2, 2, 2])
    """
    src, dst, _ = half_edges(F)
    rim = half_edge_twins(F) < 0  # boundary half-edges a -> b: b is a's next rim neighbour, a is b's previous
    keep = ~np.isin(src, src[rim])
    src, dst = np.concatenate([src[keep], src[rim], dst[rim]]), np.concatenate([dst[keep], dst[rim], src[rim]])
    return src, dst, np.bincount(src, minlength=n_vertices)
