"""Topology update (paper Sec. 4.1): midpoint subdivision and half-flaps.

Every function here exists twice: a ``*_loop`` version written with explicit
Python loops that reads like the paper, for teaching, and a vectorized version
(no Python loop over mesh elements) that the rest of the package uses. The
tests assert that each pair agrees.

Conventions, matching the authors' released code:

* Edges are the unique sorted vertex pairs of ``F[:, [0,1]]``, ``F[:, [1,2]]``,
  ``F[:, [2,0]]`` in lexicographic order; new vertex ``nV + e`` sits on edge ``e``.
* Old vertices keep their indices. The faces of the subdivided mesh are, for
  every input face ``(a, b, c)`` with edge vertices ``ab, bc, ca``: first all
  ``(a, ab, ca)``, then all ``(b, bc, ab)``, then all ``(c, ca, bc)``, then all
  ``(bc, ca, ab)``.
* A half-flap of the half-edge ``i -> j`` is ``(i, j, k, l)``: ``k`` is opposite
  ``i -> j`` in its face, ``l`` is opposite ``j -> i`` in the twin face.
"""

from typing import NamedTuple

import numpy as np
import scipy.sparse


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
        ``FE[f] = (edge of (a, b), edge of (b, c), edge of (c, a))`` for face
        ``F[f] = (a, b, c)``.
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


def subdivision_operator(E, n_vertices):
    """The sparse midpoint-subdivision operator ``S``, new positions from old.

    Parameters
    ----------
    E : (nE, 2) int array
        Edges, as from :func:`edge_topology`.
    n_vertices : int
        Number of vertices ``nV`` of the coarse mesh.

    Returns
    -------
    S : (nV + nE, nV) scipy.sparse.csr_matrix, float64
        Identity on the old vertices; row ``nV + e`` averages the ends of edge ``e``.
    """
    n_edges = len(E)
    rows = np.concatenate([np.arange(n_vertices), np.repeat(np.arange(n_vertices, n_vertices + n_edges), 2)])
    cols = np.concatenate([np.arange(n_vertices), np.asarray(E, dtype=np.int64).ravel()])
    vals = np.concatenate([np.ones(n_vertices), np.full(2 * n_edges, 0.5)])
    return scipy.sparse.csr_matrix((vals, (rows, cols)), shape=(n_vertices + n_edges, n_vertices))


def midpoint_faces(F, FE, n_vertices):
    """Faces of the midpoint-subdivided mesh, in the authors' order.

    Parameters
    ----------
    F : (nF, 3) int array
        Coarse faces.
    FE : (nF, 3) int array
        Edges of every face, from :func:`edge_topology`.
    n_vertices : int
        Number of coarse vertices.

    Returns
    -------
    (4 nF, 3) int64 array
    """
    F = np.asarray(F, dtype=np.int64)
    a, b, c = F.T
    ab, bc, ca = (np.asarray(FE, dtype=np.int64) + n_vertices).T
    return np.concatenate([np.stack(t, axis=1) for t in ((a, ab, ca), (b, bc, ab), (c, ca, bc), (bc, ca, ab))])


def midpoint_subdivide(V, F):
    """Midpoint subdivision: one new vertex per edge, every face split in four.

    Parameters
    ----------
    V : (nV, 3) float array
    F : (nF, 3) int array

    Returns
    -------
    V1 : (nV + nE, 3) array, dtype of ``V``
        Old vertices first, then the midpoint of edge ``e`` at row ``nV + e``.
    F1 : (4 nF, 3) int64 array
    S : (nV + nE, nV) scipy.sparse.csr_matrix
        The subdivision operator: ``V1 == S @ V``.
    """
    V = np.asarray(V)
    E, FE = edge_topology(F)
    S = subdivision_operator(E, len(V))
    midpoints = (V[E[:, 0]] + V[E[:, 1]]) * V.dtype.type(0.5)
    V1 = np.concatenate([V, midpoints])
    return V1, midpoint_faces(F, FE, len(V)), S


def midpoint_subdivide_loop(V, F):
    """Explicit-loop twin of :func:`midpoint_subdivide` (for teaching).

    Walks the faces, gives every edge seen for the first time a key, then
    numbers the edges in sorted order and emits the four children of each face.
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


def half_flaps(F):
    """Half-flap ``(i, j, k, l)`` of every half-edge of a closed mesh.

    Half-edge ``3 f + c`` runs from ``F[f, c]`` to ``F[f, (c+1) % 3]``.

    Parameters
    ----------
    F : (nF, 3) int array
        A closed, edge-manifold, consistently oriented mesh.

    Returns
    -------
    (3 nF, 4) int64 array
        ``i, j`` the half-edge's ends, ``k`` the vertex opposite it in its face,
        ``l`` the vertex opposite its twin ``j -> i``.
    """
    F = np.asarray(F, dtype=np.int64)
    n = int(F.max()) + 1
    i = F.ravel()
    j = F[:, [1, 2, 0]].ravel()
    k = F[:, [2, 0, 1]].ravel()
    key = i * n + j
    order = np.argsort(key)
    twin = order[np.searchsorted(key[order], j * n + i)]
    return np.stack([i, j, k, k[twin]], axis=1)


def half_flaps_loop(F):
    """Explicit-loop twin of :func:`half_flaps` (for teaching)."""
    F = np.asarray(F).tolist()
    opposite = {}
    for a, b, c in F:
        for i, j, k in ((a, b, c), (b, c, a), (c, a, b)):
            opposite[(i, j)] = k
    flaps = []
    for a, b, c in F:
        for i, j, k in ((a, b, c), (b, c, a), (c, a, b)):
            flaps.append((i, j, k, opposite[(j, i)]))
    return np.asarray(flaps, dtype=np.int64)


def new_vertex_half_flaps(F, E, FE):
    """The six outgoing half-flaps of every new vertex, from the coarse mesh.

    New vertex ``m = nV + e`` on edge ``e = (a, b)``, ``a < b``, has valence 6.
    Its one-ring, counter-clockwise and starting at ``a``, is
    ``R = (a, m(a, o1), m(o1, b), b, m(b, o0), m(o0, a))``, where ``o0`` is
    opposite the half-edge ``a -> b`` and ``o1`` opposite ``b -> a`` in the coarse
    mesh and ``m(x, y)`` is the new vertex on edge ``(x, y)``. Half-flap ``t`` is
    ``(m, R[t], R[t+1], R[t-1])`` (indices mod 6): the next neighbour is opposite
    ``m -> R[t]``, the previous one opposite ``R[t] -> m``.

    Parameters
    ----------
    F : (nF, 3) int array
        Coarse faces (closed, edge-manifold, consistently oriented).
    E, FE : int arrays
        ``edge_topology(F)``.

    Returns
    -------
    (nE, 6, 4) int64 array
        Row ``e`` holds the half-flaps of new vertex ``nV + e``, indices into the
        subdivided mesh; column 0 is that vertex.
    """
    F = np.asarray(F, dtype=np.int64)
    n = int(F.max()) + 1
    e = FE.ravel()
    forward = F.ravel() < F[:, [1, 2, 0]].ravel()  # half-edge a -> b of its edge
    next_mid = FE[:, [1, 2, 0]].ravel() + n  # midpoint of the face's next edge
    prev_mid = FE[:, [2, 0, 1]].ravel() + n  # midpoint of the face's previous edge
    ring = np.empty((len(E), 6), dtype=np.int64)
    ring[:, 0], ring[:, 3] = E[:, 0], E[:, 1]
    ring[e[~forward], 1], ring[e[~forward], 2] = next_mid[~forward], prev_mid[~forward]
    ring[e[forward], 4], ring[e[forward], 5] = next_mid[forward], prev_mid[forward]
    centre = np.broadcast_to((n + np.arange(len(E)))[:, None], ring.shape)
    return np.stack([centre, ring, np.roll(ring, -1, axis=1), np.roll(ring, 1, axis=1)], axis=2)


def new_vertex_half_flaps_loop(F, E):
    """Explicit-loop twin of :func:`new_vertex_half_flaps` (for teaching).

    Subdivides, then walks each new vertex's one-ring in the fine mesh:
    the neighbour after ``j`` (counter-clockwise) is the vertex opposite the
    half-edge ``m -> j``.
    """
    n = int(np.asarray(F).max()) + 1
    _, F1, _ = midpoint_subdivide_loop(np.zeros((n, 3)), F)
    opposite = {}
    for a, b, c in F1.tolist():
        for i, j, k in ((a, b, c), (b, c, a), (c, a, b)):
            opposite[(i, j)] = k
    flaps = []
    for e, (a, _) in enumerate(np.asarray(E).tolist()):
        m = n + e
        ring = [a]
        while len(ring) < 6:
            ring.append(opposite[(m, ring[-1])])
        flaps.append([(m, ring[t], ring[(t + 1) % 6], ring[t - 1]) for t in range(6)])
    return np.asarray(flaps, dtype=np.int64)


def vertex_valence(F):
    """Number of neighbours of every vertex of a closed mesh.

    Parameters
    ----------
    F : (nF, 3) int array

    Returns
    -------
    (nV,) int64 array
    """
    return np.bincount(np.asarray(F, dtype=np.int64).ravel())


class Level(NamedTuple):
    """The topology of one refinement level, independent of vertex positions.

    Attributes
    ----------
    edges : (nE, 2) int64 array
        Edges of the coarse mesh; new vertex ``n_coarse + e`` is the midpoint of ``edges[e]``.
    faces : (4 nF, 3) int64 array
        Faces of the subdivided mesh.
    flaps : (nE, 6, 4) int64 array
        Outgoing half-flaps of every new vertex.
    n_coarse : int
        Vertex count of the coarse mesh.
    """

    edges: np.ndarray
    faces: np.ndarray
    flaps: np.ndarray
    n_coarse: int


def subdivision_levels(F, levels):
    """Precompute the topology of ``levels`` successive midpoint subdivisions.

    Parameters
    ----------
    F : (nF, 3) int array
        Coarse faces.
    levels : int

    Returns
    -------
    list of Level
        One per level, coarsest first.
    """
    out = []
    F = np.asarray(F, dtype=np.int64)
    n = int(F.max()) + 1
    for _ in range(levels):
        E, FE = edge_topology(F)
        F1 = midpoint_faces(F, FE, n)
        out.append(Level(E, F1, new_vertex_half_flaps(F, E, FE), n))
        F, n = F1, n + len(E)
    return out
