"""The half-edge building blocks of a triangle mesh: twins, opposite vertices, edges, half-flaps, one-rings.

This is the one place where the package finds twins, next/previous half-edges,
opposite vertices, edge lists, half-flaps and one-rings (:mod:`nmr_lite.nmr.topology`,
:mod:`nmr_lite.mesh.checks`, :mod:`nmr_lite.baselines.subdivision`, :mod:`nmr_lite.data.ssp` import
them), and the neighbours of eq. 1's Laplacian (:func:`laplacian_neighbours`).
Where a query has an ``*_explicit`` twin with Python loops, the tests check
that they agree.

Conventions (they match the authors' released code; ``docs/reference.md``):

* Half-edge ``h = 3 f + c`` runs from ``F[f, c]`` to ``F[f, (c+1) % 3]``; its face's next and
  previous half-edges are ``3 f + (c+1) % 3`` and ``3 f + (c+2) % 3``; ``twin[h]`` runs the other
  way, ``-1`` on a boundary. Rotating an outgoing half-edge ``a -> x`` counter-clockwise about ``a`` gives
  ``twin[prev[h]]``.
* Edges are the unique sorted vertex pairs of ``F[:, [0,1]]``, ``F[:, [1,2]]``, ``F[:, [2,0]]`` in
  lexicographic order; midpoint subdivision puts new vertex ``nV + e`` on edge ``e``.
* A half-flap of the half-edge ``i -> j`` is ``(i, j, k, l)``: ``k`` is opposite ``i -> j`` in its
  face, ``l`` is opposite ``j -> i`` in the twin face; a corner that a boundary leaves out is ``-1``.
"""

import numpy as np


def half_edges(F):
    """Start, end and opposite vertex of every half-edge (a building block of the half-flaps).

    Parameters
    ----------
    F : (nF, 3) int array

    Returns
    -------
    src, dst, opp : (3 nF,) int64 arrays
        Half-edge ``3 f + c`` runs ``src -> dst`` = ``F[f, c] -> F[f, (c+1) % 3]``; ``opp`` is its third corner.

    Examples
    --------
    >>> src, dst, opp = half_edges(np.array([[0, 1, 2]]))
    >>> src.tolist(), dst.tolist(), opp.tolist()
    ([0, 1, 2], [1, 2, 0], [2, 0, 1])
    """
    F = np.asarray(F, dtype=np.int64)
    return F.ravel(), F[:, [1, 2, 0]].ravel(), F[:, [2, 0, 1]].ravel()


def next_half_edge(h):
    """The next half-edge in the same face (counter-clockwise): ``3 f + (c+1) % 3``.

    Examples
    --------
    >>> next_half_edge(np.arange(6)).tolist()
    [1, 2, 0, 4, 5, 3]
    """
    return h - h % 3 + (h + 1) % 3


def prev_half_edge(h):
    """The previous half-edge in the same face: ``3 f + (c+2) % 3``.

    Examples
    --------
    >>> prev_half_edge(np.arange(6)).tolist()
    [2, 0, 1, 5, 3, 4]
    """
    return h - h % 3 + (h + 2) % 3


def half_edge_twins(F):
    """The opposite half-edge of every half-edge, ``-1`` on a boundary (a building block of the half-flaps).

    Parameters
    ----------
    F : (nF, 3) int array
        Edge-manifold, consistently oriented; boundaries allowed.

    Returns
    -------
    (3 nF,) int64 array
        ``twin[h]`` runs from the end of ``h`` to its start; ``-1`` if no face lies across ``h``. These
        boundary half-edges are the mesh's boundary edges, their ends its boundary vertices.

    Examples
    --------
    >>> twin = half_edge_twins([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])
    >>> int(twin[0]), bool((twin[twin] == np.arange(12)).all())  # 0 -> 1 is half-edge 0, 1 -> 0 is 8
    (8, True)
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
    """``{(i, j): k}``: the vertex opposite each half-edge ``i -> j``, for the explicit-loop twins.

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
    """Neighbours of ``a`` counter-clockwise from ``start``: after ``x`` comes ``opposite[(a, x)]``.

    Parameters
    ----------
    opposite : dict
        From :func:`opposite_vertex_dict` of a closed mesh.
    a, start : int
        The centre and one of its neighbours.

    Returns
    -------
    list of int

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
    """Unique edges of a triangle mesh and the edges of every face.

    Parameters
    ----------
    F : (nF, 3) int array

    Returns
    -------
    E : (nE, 2) int64 array
        Unique undirected edges ``(a, b)``, ``a < b``, in lexicographic order.
    FE : (nF, 3) int64 array
        ``FE[f] = (edge of (a, b), edge of (b, c), edge of (c, a))`` for face ``F[f] = (a, b, c)``.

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
    """Rows of ``E`` (lexicographic, from ``edge_topology``) holding the edges ``(a, b)``; -1 where none.

    ``n`` is more than every vertex index; ``a`` and ``b`` may come in either order.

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
    """Half-flap ``(i, j, k, l)`` of every half-edge ``3 f + c``.

    Parameters
    ----------
    F : (nF, 3) int array
        An edge-manifold, consistently oriented mesh; boundaries allowed.

    Returns
    -------
    (3 nF, 4) int64 array
        Row ``3 f + c`` is half-edge ``F[f, c] -> F[f, (c+1) % 3]``: ``i, j`` its ends, ``k`` the
        vertex opposite it in its face, ``l`` the vertex opposite its twin ``j -> i``, ``-1`` on a boundary.

    Examples
    --------
    >>> half_flaps([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])[0].tolist()  # 0 -> 1: opposite 2 here, 3 across
    [0, 1, 2, 3]
    >>> half_flaps([[0, 1, 2]])[0].tolist()  # one triangle: no face across 0 -> 1
    [0, 1, 2, -1]
    """
    i, j, k = half_edges(F)
    twin = half_edge_twins(F)
    return np.stack([i, j, k, np.where(twin >= 0, k[twin], -1)], axis=1)


def half_flaps_explicit(F):
    """Explicit-loop twin of :func:`half_flaps` (for teaching).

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
    """Number of neighbours of every vertex: the edges at it.

    On a closed mesh that is also the number of faces around the vertex; a
    boundary vertex has one neighbour more than faces.

    Parameters
    ----------
    F : (nF, 3) int array

    Returns
    -------
    (nV,) int64 array

    Examples
    --------
    >>> from nmr_lite.nmr.topology import midpoint_subdivide
    >>> vertex_valence(midpoint_subdivide(np.zeros((4, 3)), [[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])[1]).tolist()
    [3, 3, 3, 3, 6, 6, 6, 6, 6, 6]
    >>> vertex_valence([[0, 1, 2], [0, 2, 3]]).tolist()  # a square of two triangles: 0 and 2 have three neighbours
    [3, 2, 3, 2]
    """
    return np.bincount(edge_topology(F)[0].ravel())


def laplacian_neighbours(F, n_vertices):
    """The neighbour pairs of eq. 1's uniform Laplacian: rows ``i``, columns ``j``, ``N(i)`` once each.

    An interior vertex's neighbours are the targets of its outgoing
    half-edges (its one-ring). A boundary vertex's are its two neighbours
    along the boundary only: the *boundary-curve* Laplacian
    ``l_i = p_i - (p_prev + p_next) / 2``, not the one-sided umbrella over
    all its neighbours. The classic boundary rules (Loop's and butterfly's,
    :mod:`nmr_lite.baselines.subdivision`) treat the rim as a curve in the same way;
    the umbrella's mean lies inside the surface, so at a rim vertex ``l1``
    would point outward across the rim by about half an edge length even on
    a flat patch: a signal of "boundary", not of shape, at every rim vertex.
    The curve Laplacian is 0 on a straight rim and measures the rim's
    curvature, as ``l1`` measures the surface's inside. On a closed mesh the
    pairs are the directed edges of ``F`` in face order, as before.
    :func:`nmr_lite.nmr.descriptor.uniform_laplacian_explicit` is the
    explicit-loop twin (the tests check that it agrees with
    :func:`nmr_lite.nmr.descriptor.uniform_laplacian` and
    :func:`nmr_lite.nmr.operators.laplacian_operator`, which build on this).

    Parameters
    ----------
    F : (nF, 3) int array
        Edge-manifold, consistently oriented, no bowtie vertex; boundaries allowed.
    n_vertices : int

    Returns
    -------
    src, dst : (m,) int64 arrays
        ``dst`` is a neighbour of ``src``.
    degree : (n_vertices,) int64 array
        ``|N(i)|``: the valence inside, 2 on the boundary.

    :func:`nmr_lite.nmr.operators.laplacian_operator` and :func:`nmr_lite.nmr.descriptor.uniform_laplacian`
    call it.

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
