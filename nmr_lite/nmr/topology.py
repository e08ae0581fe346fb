"""Topology update (paper Sec. 4.1): midpoint subdivision and the half-flaps of the new vertices, level by level.

New vertex ``nV + e`` sits on edge ``e`` of :func:`nmr_lite.nmr.connectivity.edge_topology`; vertex, face
and ring orders are the authors' (``docs/reference.md``, "Vertex and face order of the subdivision").
"""

from typing import NamedTuple

import numpy as np
import scipy.sparse

from nmr_lite.nmr.connectivity import edge_topology, opposite_vertex_dict


def subdivision_operator(E, n_vertices):
    """The midpoint-subdivision operator ``S`` of edges ``E`` (nE, 2) over ``n_vertices`` coarse vertices.

    Returns an (nV + nE, nV) float64 ``scipy.sparse.csr_matrix``: the identity on the old vertices, row
    ``nV + e`` averaging the ends of edge ``e``.

    Examples
    --------
    >>> subdivision_operator([[0, 1], [1, 2]], 3).toarray().tolist()
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.5, 0.5, 0.0], [0.0, 0.5, 0.5]]
    """
    n_edges = len(E)
    rows = np.concatenate([np.arange(n_vertices), np.repeat(np.arange(n_vertices, n_vertices + n_edges), 2)])
    cols = np.concatenate([np.arange(n_vertices), np.asarray(E, dtype=np.int64).ravel()])
    vals = np.concatenate([np.ones(n_vertices), np.full(2 * n_edges, 0.5)])
    return scipy.sparse.csr_matrix((vals, (rows, cols)), shape=(n_vertices + n_edges, n_vertices))


def midpoint_faces(F, FE, n_vertices):
    """Faces (4 nF, 3) int64 of the midpoint-subdivided mesh, in the authors' order.

    Takes the coarse faces ``F`` and their edges ``FE`` (nF, 3) (:func:`edge_topology`) and ``n_vertices``.

    Examples
    --------
    >>> midpoint_faces([[0, 1, 2]], edge_topology([[0, 1, 2]])[1], 3).tolist()  # ab = 3, ca = 4, bc = 5
    [[0, 3, 4], [1, 5, 3], [2, 4, 5], [5, 4, 3]]
    """
    F = np.asarray(F, dtype=np.int64)
    a, b, c = F.T
    ab, bc, ca = (np.asarray(FE, dtype=np.int64) + n_vertices).T
    return np.concatenate([np.stack(t, axis=1) for t in ((a, ab, ca), (b, bc, ab), (c, ca, bc), (bc, ca, ab))])


def midpoint_subdivide(V, F):
    """Midpoint subdivision of ``V`` (nV, 3) float, ``F`` (nF, 3) int: one new vertex per edge.

    Returns
    -------
    V1 : (nV + nE, 3) array, dtype of ``V``
    F1 : (4 nF, 3) int64 array
    S : (nV + nE, nV) scipy.sparse.csr_matrix
        :func:`subdivision_operator`: ``V1 == S @ V``.

    Examples
    --------
    >>> V1, F1, S = midpoint_subdivide(np.eye(4)[:, :3], [[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])
    >>> V1.shape, F1.shape, S.shape, V1[4].tolist()  # vertex 4 + 0 sits on edge 0 = (0, 1)
    ((10, 3), (16, 3), (10, 4), [0.5, 0.5, 0.0])
    """
    V = np.asarray(V)
    E, FE = edge_topology(F)
    S = subdivision_operator(E, len(V))
    midpoints = (V[E[:, 0]] + V[E[:, 1]]) * V.dtype.type(0.5)
    V1 = np.concatenate([V, midpoints])
    return V1, midpoint_faces(F, FE, len(V)), S


def midpoint_subdivide_explicit(V, F):
    """Explicit-loop twin of :func:`midpoint_subdivide`.

    Examples
    --------
    >>> V, F = np.eye(4)[:, :3], [[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]]
    >>> np.array_equal(midpoint_subdivide_explicit(V, F)[1], midpoint_subdivide(V, F)[1])
    True
    """
    V = np.asarray(V)
    n = len(V)
    edge_set = set()
    for a, b, c in np.asarray(F).tolist():
        for i, j in ((a, b), (b, c), (c, a)):
            edge_set.add((min(i, j), max(i, j)))
    edges = sorted(edge_set)
    index = {e: n + k for k, e in enumerate(edges)}
    new_positions = [(V[i] + V[j]) * V.dtype.type(0.5) for i, j in edges]
    V1 = np.concatenate([V, np.asarray(new_positions, dtype=V.dtype).reshape(-1, 3)])
    S = scipy.sparse.lil_matrix((n + len(edges), n))
    for i in range(n):
        S[i, i] = 1.0
    for (i, j), m in index.items():
        S[m, i] = 0.5
        S[m, j] = 0.5
    corners = [], [], [], []
    for a, b, c in np.asarray(F).tolist():
        ab, bc, ca = (index[(min(x, y), max(x, y))] for x, y in ((a, b), (b, c), (c, a)))
        corners[0].append((a, ab, ca))
        corners[1].append((b, bc, ab))
        corners[2].append((c, ca, bc))
        corners[3].append((bc, ca, ab))
    F1 = np.asarray(corners[0] + corners[1] + corners[2] + corners[3], dtype=np.int64)
    return V1, F1, S.tocsr()


def new_vertex_rings(F, E, FE):
    """The one-ring of every new vertex in six fixed slots, ``-1`` where a boundary empties one.

    New vertex ``m`` on edge ``(a, b)``, ``a < b``: ``R = (a, m(a, o1), m(o1, b), b, m(b, o0), m(o0, a))``,
    counter-clockwise, ``o0`` opposite ``a -> b``, ``o1`` opposite ``b -> a``; on a boundary edge slots 1, 2
    (no ``b -> a``) or 4, 5 (no ``a -> b``) are empty. Takes the coarse faces ``F`` (nF, 3) int
    (edge-manifold, consistently oriented, boundaries allowed) and ``E, FE = edge_topology(F)``.

    Returns
    -------
    ring : (nE, 6) int64 array
    used : (nE, 6) bool array
        ``ring >= 0``.

    Examples
    --------
    >>> F = [[0, 1, 2], [0, 2, 3]]  # a square; new vertices 4..8 on (0, 1), (0, 2), (0, 3), (1, 2), (2, 3)
    >>> ring, used = new_vertex_rings(F, *edge_topology(F))
    >>> ring[0].tolist(), used.sum(axis=1).tolist()  # vertex 4 on the boundary edge (0, 1) of face (0, 1, 2)
    ([0, -1, -1, 1, 7, 5], [4, 6, 4, 4, 4])
    """
    F = np.asarray(F, dtype=np.int64)
    n = int(F.max()) + 1
    e = FE.ravel()
    forward = F.ravel() < F[:, [1, 2, 0]].ravel()  # half-edge a -> b of its edge
    next_mid = FE[:, [1, 2, 0]].ravel() + n  # midpoint of the face's next edge
    prev_mid = FE[:, [2, 0, 1]].ravel() + n  # midpoint of the face's previous edge
    ring = np.full((len(E), 6), -1, dtype=np.int64)
    ring[:, 0], ring[:, 3] = E[:, 0], E[:, 1]
    ring[e[~forward], 1], ring[e[~forward], 2] = next_mid[~forward], prev_mid[~forward]
    ring[e[forward], 4], ring[e[forward], 5] = next_mid[forward], prev_mid[forward]
    return ring, ring >= 0


def new_vertex_half_flaps(F, E, FE):
    """The six outgoing half-flaps of every new vertex, (nE, 6, 4) int64 into the subdivided mesh.

    Takes what :func:`new_vertex_rings` takes; returns :func:`ring_half_flaps` of its ring.

    Examples
    --------
    >>> new_vertex_half_flaps([[0, 1, 2]], *edge_topology([[0, 1, 2]]))[0].tolist()  # a triangle's edge (0, 1)
    [[3, 0, -1, 4], [3, -1, -1, -1], [3, -1, -1, -1], [3, 1, 5, -1], [3, 5, 4, 1], [3, 4, 0, 5]]
    """
    return ring_half_flaps(new_vertex_rings(F, E, FE)[0], int(np.asarray(F).max()) + 1)


def ring_half_flaps(ring, first):
    """The half-flaps ``(m, R[t], R[t+1], R[t-1])`` (n, 6, 4) int64 of new vertices ``m = first + e``.

    ``ring`` (n, 6) int as :func:`new_vertex_rings` gives it. An empty slot gives ``(m, -1, -1, -1)``; a
    half-flap naming an empty slot keeps ``-1`` for that corner.

    Examples
    --------
    >>> ring_half_flaps(np.array([[0, 5, -1, 1, 6, 7]]), 4)[0, :3].tolist()
    [[4, 0, 5, 7], [4, 5, -1, 0], [4, -1, -1, -1]]
    """
    ring = np.asarray(ring, dtype=np.int64)
    centre = np.broadcast_to((first + np.arange(len(ring)))[:, None], ring.shape)
    flaps = np.stack([centre, ring, np.roll(ring, -1, axis=1), np.roll(ring, 1, axis=1)], axis=2)
    flaps[ring < 0, 1:] = -1
    return flaps


def new_vertex_half_flaps_explicit(F, E):
    """Explicit-loop twin of :func:`new_vertex_half_flaps` (column 1: :func:`new_vertex_rings`).

    Examples
    --------
    >>> F = [[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]]
    >>> E, FE = edge_topology(F)
    >>> np.array_equal(new_vertex_half_flaps_explicit(F, E), new_vertex_half_flaps(F, E, FE))
    True
    """
    n = int(np.asarray(F).max()) + 1
    opposite = opposite_vertex_dict(midpoint_subdivide_explicit(np.zeros((n, 3)), F)[1])
    flaps = []
    for e, (a, b) in enumerate(np.asarray(E).tolist()):
        m, ring = n + e, [a, -1, -1, b, -1, -1]
        for s in (1, 2, 4, 5):
            ring[s] = opposite.get((m, ring[s - 1]), -1)  # (m, -1) is never there
        six = []
        for t in range(6):
            if ring[t] < 0:
                six.append((m, -1, -1, -1))  # an empty slot: no neighbour across a boundary edge
            else:
                six.append((m, ring[t], ring[(t + 1) % 6], ring[t - 1]))
        flaps.append(six)
    return np.asarray(flaps, dtype=np.int64).reshape(-1, 6, 4)


class Level(NamedTuple):
    """The topology of one refinement level, independent of vertex positions.

    Attributes
    ----------
    edges : (nE, 2) int64 array
        Coarse edges; new vertex ``n_coarse + e`` is the midpoint of ``edges[e]``.
    faces : (4 nF, 3) int64 array
        Faces of the subdivided mesh.
    flaps : (nE, 6, 4) int64 array
        :func:`new_vertex_half_flaps`.
    n_coarse : int

    Examples
    --------
    >>> level = subdivision_levels([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]], 1)[0]
    >>> level.edges.shape, level.faces.shape, level.flaps.shape, level.n_coarse
    ((6, 2), (16, 3), (6, 6, 4), 4)
    """

    edges: np.ndarray
    faces: np.ndarray
    flaps: np.ndarray
    n_coarse: int


def iter_subdivision_levels(F, levels):
    """Lazily, the :class:`Level` of each of ``levels`` successive midpoint subdivisions of ``F`` (nF, 3) int.

    Examples
    --------
    >>> tet = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])
    >>> [len(level.faces) for level in iter_subdivision_levels(tet, 3)]
    [16, 64, 256]
    """
    F = np.asarray(F, dtype=np.int64)
    n = int(F.max()) + 1
    for _ in range(levels):
        E, FE = edge_topology(F)
        F1 = midpoint_faces(F, FE, n)
        yield Level(E, F1, new_vertex_half_flaps(F, E, FE), n)
        F, n = F1, n + len(E)


def subdivision_levels(F, levels):
    """:func:`iter_subdivision_levels` in a list, coarsest first.

    Examples
    --------
    >>> [(lv.n_coarse, len(lv.edges)) for lv in subdivision_levels([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]], 2)]
    [(4, 6), (10, 24)]
    """
    return list(iter_subdivision_levels(F, levels))


def subdivision_barycentric(F, levels):
    """Where every vertex of the ``levels``-times midpoint-subdivided mesh sits on the coarse mesh ``F`` (nF, 3) int.

    Returns
    -------
    face_ids : (nV_L,) int64 array
        A coarse face holding each vertex of level ``levels``.
    barycentric : (nV_L, 3) float64 array
    faces : list of (4^l nF, 3) int64 arrays
        Faces of levels 1..levels.
    parents : list of (4^l nF,) int64 arrays
        The coarse face each of those faces lies in.

    Raises
    ------
    ValueError
        If a vertex ``0..max(F)`` is in no face, or a face repeats a vertex.

    Examples
    --------
    >>> face_ids, W, _, _ = subdivision_barycentric(np.array([[0, 1, 2], [0, 2, 1]]), 1)
    >>> W[3].tolist()  # the midpoint of edge (0, 1)
    [0.5, 0.5, 0.0]
    """
    F = np.asarray(F, dtype=np.int64)
    n = int(F.max()) + 1
    unused = np.setdiff1d(np.arange(n), F)
    if len(unused):  # it would lie in no coarse face
        raise ValueError(f"vertex {unused[0]} is in no face ({len(unused)} of {n} vertices are unused)")
    repeated = np.flatnonzero((F == F[:, [1, 2, 0]]).any(axis=1))
    if len(repeated):  # a corner counted twice would give weights that do not sum to 1
        raise ValueError(f"face {repeated[0]} repeats a vertex: {F[repeated[0]].tolist()}")
    S = scipy.sparse.identity(n, format="csr")
    Fl, parent = F, np.arange(len(F))
    faces, parents = [], []
    for _ in range(levels):
        E, FE = edge_topology(Fl)
        Sl = subdivision_operator(E, int(Fl.max()) + 1)
        Fl = midpoint_faces(Fl, FE, int(Fl.max()) + 1)
        S = (Sl @ S).tocsr()  # a subdivided vertex stays in its coarse face: its row of S holds its weights there
        parent = np.tile(parent, 4)  # children c * nF + f of face f (midpoint_faces)
        faces.append(Fl)
        parents.append(parent)
    nv = S.shape[0]
    first = np.full(nv, -1)
    order = np.arange(Fl.size)[::-1]
    first[Fl.ravel()[order]] = order // 3  # some face of the finest level holding the vertex
    face_ids = parent[first]
    corners = F[face_ids]
    W = np.asarray(S[np.repeat(np.arange(nv), 3), corners.ravel()]).reshape(nv, 3)
    return face_ids, W, faces, parents
