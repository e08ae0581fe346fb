"""Training data with correspondences: successive self-parameterization (SSP).

NMR's ground truth (paper Sec. 4, after Liu et al. 2020, "Neural subdivision",
Sec. 4) needs, for every vertex of the L-times midpoint-subdivided coarse mesh,
a point on the fine surface that it "is". SSP builds that correspondence while
decimating:

1. **Decimate** the fine mesh by edge collapses in quadric-error order
   (Garland and Heckbert 1997), or in random order among the cheapest edges;
   a boundary stays where it is (:func:`decimate`).
2. **Flatten** the one-ring of every collapsed edge ``(i, j)`` (all faces
   touching ``i`` or ``j``) to the plane with a least-squares conformal map
   (``igl.lscm``, ``i`` and ``j`` pinned), collapse ``j`` into ``i`` there and
   place ``i`` again by LSCM with the ring's boundary held fixed. Before and
   after the collapse the ring tiles the same plane polygon, so a point of the
   new faces has a unique preimage among the old faces: a bijection. On a
   boundary the ring is an open fan: ``i`` stays on the polygon's rim, and a
   boundary edge's ring is flattened with the rim around it on a straight line.
3. **Map back.** A point of the coarse mesh, given as (face, barycentric),
   walks the collapses in reverse order (Liu et al.'s direction): at every
   collapse whose new faces hold it, its plane position is located among the
   old faces and re-expressed in barycentric coordinates there. After the
   first collapse it is a fine face and barycentric, hence a 3D point on the
   fine surface. The walk is vectorized over all points at each collapse.
   It needs only each collapse's two plane tilings and serves any query
   points afterwards (tracking fine vertices forward would give fine -> coarse).

A collapse is refused (and retried later if its neighbourhood changes) if it
breaks the link condition (manifoldness), flips or badly shapes a face in 3D,
or gives a folded or badly shaped flattening before or after.

:func:`nmr_lite.data.pairs.make_pair` subdivides the coarse mesh and maps every
vertex of every level through this map, giving a training pair.
"""

import heapq
import warnings
from typing import NamedTuple

import igl
import numpy as np
from tqdm.auto import tqdm

from nmr_lite.arguments import ArgumentError
from nmr_lite.nmr.connectivity import edge_topology, half_edge_twins, half_edges
from nmr_lite.mesh.checks import boundary_loops, triangle_quality, validate_mesh
from nmr_lite.nmr.topology import subdivision_barycentric


class Collapse(NamedTuple):
    """The local parameterization of one edge collapse ``j -> i``.

    Attributes
    ----------
    kept : int
        The surviving vertex ``i`` (fine-mesh numbering).
    ids : (n,) int64 array
        Sorted vertices of the one-ring of the edge, ``i`` and ``j`` included.
    uv : (n, 2) float64 array
        Their plane positions before the collapse.
    faces : (m, 3) int64 array
        The one-ring's faces before the collapse, as indices into ``ids``.
    uv_kept : (2,) float64 array
        The plane position of ``i`` after the collapse (all others stay).

    Examples
    --------
    >>> from trimesh.creation import icosphere  # 42 vertices, 80 faces
    >>> c = decimate(icosphere(1).vertices, icosphere(1).faces, 60, seed=0, progress=False).collapses[0]
    >>> c.uv.shape[1], c.faces.shape[1], c.uv_kept.shape, int(c.kept) in c.ids
    (2, 3, (2,), True)
    """

    kept: int
    ids: np.ndarray
    uv: np.ndarray
    faces: np.ndarray
    uv_kept: np.ndarray


class Decimation(NamedTuple):
    """A coarse mesh and the successive map from it back to the fine mesh.

    Attributes
    ----------
    V : (nVc, 3) float64 array
        Coarse vertex positions where the collapses placed them (quadric optimum; off the fine surface).
    F : (nFc, 3) int64 array
        Coarse faces, indices into ``V``.
    vertex_ids : (nVc,) int64 array
        Fine-mesh index of every coarse vertex (collapses keep one endpoint).
    collapses : list of Collapse
        In the order they were made.
    V_fine : (nV, 3) float64 array
    F_fine : (nF, 3) int64 array
    refused : int
        Collapses tried and refused by the checks.

    Examples
    --------
    >>> from trimesh.creation import icosphere  # 42 vertices, 80 faces
    >>> d = decimate(icosphere(1).vertices, icosphere(1).faces, 60, seed=0, progress=False)
    >>> d.V.shape, d.F.shape, len(d.collapses), d.V_fine.shape
    ((32, 3), (60, 3), 10, (42, 3))
    """

    V: np.ndarray
    F: np.ndarray
    vertex_ids: np.ndarray
    collapses: list
    V_fine: np.ndarray
    F_fine: np.ndarray
    refused: int


# ---------------------------------------------------------------------------
# small geometric helpers (plain column arithmetic: np.cross and np.linalg.norm
# cost more in call overhead than in work on the few faces of a one-ring)

def _cross(u, v):
    """Row-wise cross products of (m, 3) arrays."""
    return np.stack([u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1],
                     u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2],
                     u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]], axis=1)


def _unit(u):
    """Rows scaled to unit length (zero rows stay zero)."""
    return u / np.maximum(np.sqrt((u * u).sum(1)), 1e-300)[:, None]


def signed_area(uv, faces):
    """Twice the signed area of plane triangles (positive: counter-clockwise).

    Parameters
    ----------
    uv : (n, 2) float array
    faces : (m, 3) int array

    Returns
    -------
    (m,) float64 array

    Examples
    --------
    >>> signed_area(np.array([[0.0, 0], [1, 0], [0, 1]]), np.array([[0, 1, 2], [0, 2, 1]])).tolist()
    [1.0, -1.0]
    """
    a, b, c = uv[faces[:, 0]], uv[faces[:, 1]], uv[faces[:, 2]]
    return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])


def angle_sum(uv, faces, vertex):
    """Sum of the plane angles at local vertex ``vertex`` over the faces that hold it.

    ``2 pi`` for an interior vertex of an embedded patch; more means the
    flattening winds around it more than once (a fold).

    Examples
    --------
    >>> uv = np.array([[0.0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]])  # a fan of four around vertex 0
    >>> angle_sum(uv, np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]]), 0) / np.pi
    2.0
    """
    rows, cols = np.nonzero(faces == vertex)
    f = faces[rows]
    p = uv[vertex]
    u = uv[f[np.arange(len(rows)), (cols + 1) % 3]] - p
    w = uv[f[np.arange(len(rows)), (cols + 2) % 3]] - p
    cos = (_unit(u) * _unit(w)).sum(1)
    return float(np.arccos(np.clip(cos, -1.0, 1.0)).sum())


def plane_barycentric(points, uv, faces):
    """Barycentric coordinates of plane points in every one of a few triangles.

    Parameters
    ----------
    points : (k, 2) float array
    uv : (n, 2) float array
    faces : (m, 3) int array

    Returns
    -------
    (k, m, 3) float64 array
        ``[p, t]`` are the coordinates of ``points[p]`` in triangle ``t``.

    Examples
    --------
    >>> plane_barycentric(np.array([[0.25, 0.25]]), np.array([[0.0, 0], [1, 0], [0, 1]]), np.array([[0, 1, 2]])).tolist()
    [[[0.5, 0.25, 0.25]]]
    """
    a, b, c = uv[faces[:, 0]], uv[faces[:, 1]], uv[faces[:, 2]]
    d = signed_area(uv, faces)
    q = points[:, None, :]
    # each coordinate is the signed area of the sub-triangle opposite its corner
    wa = ((b - q)[..., 0] * (c - q)[..., 1] - (b - q)[..., 1] * (c - q)[..., 0]) / d
    wb = ((c - q)[..., 0] * (a - q)[..., 1] - (c - q)[..., 1] * (a - q)[..., 0]) / d
    return np.stack([wa, wb, 1.0 - wa - wb], axis=-1)


# ---------------------------------------------------------------------------
# quadric error metric (Garland and Heckbert 1997)

def vertex_quadrics(V, F, boundary_weight=10.0):
    """Area-weighted sums of the plane quadrics of the faces around each vertex.

    Every boundary edge adds to both ends the plane through it perpendicular to its face (Garland and
    Heckbert's boundary constraint), weighted ``boundary_weight * length^2``: the rim keeps its shape.

    Parameters
    ----------
    V : (nV, 3) float array
    F : (nF, 3) int array
    boundary_weight : float

    Returns
    -------
    (nV, 4, 4) float64 array
        ``Q[v]``; the squared-distance error of position ``p`` is ``[p 1] Q [p 1]^T``.

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> Q = vertex_quadrics(V, np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]]))  # a tetrahedron
    >>> Q.shape, float(np.r_[V[0], 1] @ Q[0] @ np.r_[V[0], 1])  # a vertex lies on its own planes
    ((4, 4, 4), 0.0)
    >>> float(np.r_[-1, 0, 0, 1] @ vertex_quadrics(V[:3], np.array([[0, 1, 2]]))[0] @ np.r_[-1, 0, 0, 1])  # off the rim
    10.0
    """
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    n = np.cross(b - a, c - a)
    double_area = np.linalg.norm(n, axis=1)
    n = n / np.maximum(double_area, 1e-300)[:, None]
    plane = np.concatenate([n, -(n * a).sum(1, keepdims=True)], axis=1)
    Kf = 0.5 * double_area[:, None, None] * plane[:, :, None] * plane[:, None, :]
    Q = np.zeros((len(V), 4, 4))
    for k in range(3):
        np.add.at(Q, F[:, k], Kf)
    src, dst, _ = half_edges(F)
    rim = np.flatnonzero(half_edge_twins(F) < 0)
    if len(rim):  # closed meshes: nothing added, the sums stay bit for bit what they were
        pa, pb = V[src[rim]], V[dst[rim]]
        m = _unit(_cross(pb - pa, n[rim // 3]))  # in the face's plane, across the rim
        plane = np.concatenate([m, -(m * pa).sum(1, keepdims=True)], axis=1)
        Kb = boundary_weight * ((pb - pa) ** 2).sum(1)[:, None, None] * plane[:, :, None] * plane[:, None, :]
        np.add.at(Q, src[rim], Kb)
        np.add.at(Q, dst[rim], Kb)
    return Q


def collapse_cost(Q, pa, pb, kind=None):
    """Quadric cost and position of collapsing edges ``(a, b)`` into one vertex.

    The position is the best of the quadric's minimiser (if well conditioned and within one edge length
    of the midpoint; far minimisers of nearly flat quadrics make slivers), the two ends and the midpoint.
    Where ``kind`` says so (boundaries: :func:`decimate`), it is ``pa`` or on the segment ``[pa, pb]``.

    Parameters
    ----------
    Q : (k, 4, 4) float array
        ``Q[a] + Q[b]`` per edge (eq. of Garland and Heckbert: error ``[p 1] Q [p 1]^T``).
    pa, pb : (k, 3) float arrays
        End positions.
    kind : (k,) int array or None
        Per edge: 0 free (as above; all edges if None), 1 at ``pa``, 2 the quadric's minimiser on the segment.

    Returns
    -------
    cost : (k,) float64 array
    position : (k, 3) float64 array

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])  # a flat square: every plane is z = 0
    >>> Q = vertex_quadrics(V, np.array([[0, 1, 2], [0, 2, 3]]), boundary_weight=0.0)  # the surface only
    >>> collapse_cost((Q[0] + Q[1])[None], V[[0]], V[[1]])  # free; flat quadric: the midpoint
    (array([0.]), array([[0.5, 0. , 0. ]]))
    >>> Q = vertex_quadrics(V, np.array([[0, 1, 2], [0, 2, 3]]), boundary_weight=1.0)  # the rim too
    >>> collapse_cost((Q[0] + Q[1])[None], V[[0]], V[[1]], kind=np.array([2]))  # on the rim; corners cost
    (array([0.5]), array([[0.5, 0. , 0. ]]))
    """
    A, rhs = Q[:, :3, :3], -Q[:, :3, 3]
    mid = 0.5 * (pa + pb)
    length = np.linalg.norm(pb - pa, axis=1)
    det = np.linalg.det(A)
    scale = np.einsum("kii->k", A) / 3.0
    ok = np.abs(det) > 1e-9 * np.maximum(scale, 1e-300) ** 3
    opt = mid.copy()
    if ok.any():
        opt[ok] = np.linalg.solve(A[ok], rhs[ok][..., None])[..., 0]
    ok &= np.linalg.norm(opt - mid, axis=1) <= length
    candidates = np.stack([np.where(ok[:, None], opt, mid), pa, pb, mid], axis=1)  # (k, 4, 3)
    h = np.concatenate([candidates, np.ones(candidates.shape[:2] + (1,))], axis=2)
    costs = np.einsum("kci,kij,kcj->kc", h, Q, h)
    best = costs.argmin(axis=1)
    k = np.arange(len(best))
    cost, position = np.maximum(costs[k, best], 0.0), candidates[k, best]
    if kind is None:
        return cost, position
    kind = np.asarray(kind)
    ha, d = h[:, 1], np.concatenate([pb - pa, np.zeros((len(pa), 1))], axis=1)  # at pa + t (pb - pa):
    c0, c1, c2 = (np.einsum("ki,kij,kj->k", x, Q, y) for x, y in ((ha, ha), (d, ha), (d, d)))  # c0 + 2 c1 t + c2 t^2
    t = np.where(kind == 2, np.clip(-c1 / np.maximum(c2, 1e-300), 0.0, 1.0), 0.0)  # convex: clipped minimiser
    on = kind > 0
    cost[on] = np.maximum(c0 + t * (2 * c1 + c2 * t), 0.0)[on]
    position[on] = (pa + t[:, None] * (pb - pa))[on]
    return cost, position


# ---------------------------------------------------------------------------
# decimation with the local parameterizations

class _Mesh:
    """Mutable mesh for edge collapses: Python lists of faces, vertex-face sets."""

    def __init__(self, V, F):
        self.V = np.array(V, dtype=np.float64)
        self.F = F.tolist()
        self.face_alive = [True] * len(F)
        self.vf = [set() for _ in range(len(V))]
        for f, tri in enumerate(self.F):
            for v in tri:
                self.vf[v].add(f)
        self.n_faces = len(F)

    def ring(self, v):
        """Vertices adjacent to ``v``."""
        out = {u for f in self.vf[v] for u in self.F[f]}
        out.discard(v)
        return out


def _try_collapse(mesh, a, b, position, kind, chain, *, min_quality, min_normal_dot, min_uv_quality):
    """Check collapsing ``b`` into ``a`` at ``position`` without changing the mesh.

    ``kind`` 0: interior vertices; 1: interior ``b`` onto boundary ``a``; 2: the boundary edge ``a -> b``
    (the mesh on its left), ``chain`` the rim vertices before ``a`` and after ``b``.

    Returns
    -------
    None if refused, else ``(Collapse, kept_faces, shared)``: the record for
    the map, the faces that survive (renamed ``b -> a``) and the two (one on a boundary edge) that go.
    """
    fa, fb = mesh.vf[a], mesh.vf[b]
    shared = fa & fb
    if len(shared) != (1 if kind == 2 else 2):
        return None
    ring_a, ring_b = mesh.ring(a), mesh.ring(b)
    if len(ring_a & ring_b) != len(shared):  # link condition (Dey et al. 1999): keeps the mesh manifold
        return None
    ring_faces = sorted(fa | fb)
    kept_faces = [f for f in ring_faces if f not in shared]
    tri = np.array([mesh.F[f] for f in ring_faces], dtype=np.int64)
    ids = np.unique(tri)
    local = np.searchsorted(ids, tri)
    la, lb = int(np.searchsorted(ids, a)), int(np.searchsorted(ids, b))
    keep = np.array([f not in shared for f in ring_faces])
    before_faces = local[keep]
    after = before_faces.copy()
    after[after == lb] = la

    # 3D: no flipped normal, no bad triangle
    P = mesh.V[ids]
    Pnew = P.copy()
    Pnew[la] = position
    n0 = _unit(_cross(P[before_faces[:, 1]] - P[before_faces[:, 0]], P[before_faces[:, 2]] - P[before_faces[:, 0]]))
    n1 = _unit(_cross(Pnew[after[:, 1]] - Pnew[after[:, 0]], Pnew[after[:, 2]] - Pnew[after[:, 0]]))
    if np.any((n0 * n1).sum(1) < min_normal_dot) or np.any(triangle_quality(Pnew, after) < min_quality):
        return None

    # flatten the one-ring, i and j pinned on the x axis (LSCM, Levy et al. 2002); a boundary
    # edge's ring with the rim before and after it straight along the axis: an open fan, a half-plane
    length = float(np.linalg.norm(P[lb] - P[la]))
    pins, x = np.array([la, lb]), np.array([0.0, length])
    if kind == 2:
        lp, ln = np.searchsorted(ids, chain)
        pins = np.array([lp, la, lb, ln])
        x = np.array([-np.linalg.norm(P[la] - P[lp]), 0.0, length, length + np.linalg.norm(P[ln] - P[lb])])
    uv, _ = igl.lscm(P, local, pins, np.stack([x, np.zeros_like(x)], axis=1))
    if not np.all(np.isfinite(uv)) or np.any(signed_area(uv, local) <= 1e-12 * length**2):
        return None
    if angle_sum(uv, local, la) > 2 * np.pi + 1e-6 or angle_sum(uv, local, lb) > 2 * np.pi + 1e-6:
        return None

    uv_after = uv.copy()
    if kind == 0:  # collapse in the plane: i moves, the ring's boundary stays (LSCM again)
        others = np.array([k for k in range(len(ids)) if k != lb])
        remap = np.full(len(ids), -1)
        remap[others] = np.arange(len(others))
        boundary = np.array([k for k in others if k != la])
        uv_new, _ = igl.lscm(Pnew[others], remap[after], remap[boundary], uv[boundary])
        uv_after[la] = uv_new[remap[la]]
    else:  # i is on the ring's boundary: it stays (kind 1) or slides along the straight rim (kind 2)
        t = float(np.dot(position - P[la], P[lb] - P[la])) / length**2
        uv_after[la] = uv[la] + t * (uv[lb] - uv[la])
    if not np.all(np.isfinite(uv_after)) or np.any(signed_area(uv_after, after) <= 1e-12 * length**2):
        return None
    if angle_sum(uv_after, after, la) > 2 * np.pi + 1e-6 or np.any(triangle_quality(uv_after, after) < min_uv_quality):
        return None
    return Collapse(a, ids, uv, local, uv_after[la]), kept_faces, shared


def _apply_collapse(mesh, a, b, position, kept_faces, shared):
    """Collapse ``b`` into ``a`` at ``position`` (checked by :func:`_try_collapse`)."""
    for f in shared:
        mesh.face_alive[f] = False
        for v in mesh.F[f]:
            mesh.vf[v].discard(f)
    for f in kept_faces:
        mesh.F[f] = [a if v == b else v for v in mesh.F[f]]
        mesh.vf[a].add(f)
    mesh.vf[b] = set()
    mesh.V[a] = position
    mesh.n_faces -= len(shared)


def decimate(V, F, n_faces, seed=None, pool=8, min_quality=0.2, *, min_normal_dot=0.2,
             min_uv_quality=0.1, boundary_weight=10.0, progress=True):
    """Decimate a manifold mesh (closed or with boundary) by edge collapses, keeping the SSP map.

    The rim is kept: an interior vertex collapses onto a boundary neighbour, a boundary edge into a
    point of itself (each loop keeps 3 vertices or more), an interior edge joining two boundary vertices
    never (it would pinch the surface); the quadrics hold the rim's shape (:func:`vertex_quadrics`).

    Parameters
    ----------
    V : (nV, 3) float array
        Fine vertex positions.
    F : (nF, 3) int array
        Fine faces (edge-manifold, oriented; boundaries allowed).
    n_faces : int
        Target face count (reached, or one below on an open mesh, unless no valid collapse is left: a warning).
    seed : int or None
        None: greedy quadric-error order. An int: at every step one of the ``pool`` cheapest valid
        edges is drawn at random (seeded), so different seeds give different coarse meshes of one shape.
    pool : int
        Candidate pool size of the random order.
    min_quality : float
        Smallest shape quality (:func:`triangle_quality`) of a new face in 3D.
    min_normal_dot : float
        Smallest cosine between a face's normal before and after a collapse.
    min_uv_quality : float
        Smallest shape quality of a new face in the flattened one-ring.
    boundary_weight : float
        Weight of the boundary-constraint planes (no effect on a closed mesh).
    progress : bool
        Show a tqdm bar.

    Returns
    -------
    Decimation

    Examples
    --------
    >>> from trimesh.creation import icosphere  # 42 vertices, 80 faces
    >>> d = decimate(icosphere(1).vertices, icosphere(1).faces, 60, seed=0, progress=False)
    >>> d.F.shape, len(d.collapses)  # every collapse removes two faces
    ((60, 3), 10)
    >>> d = decimate(icosphere(1).vertices, icosphere(1).faces[1:], 59, seed=0, progress=False)  # a hole
    >>> len(d.F), [len(loop) for loop in boundary_loops(d.F)]
    (59, [3])
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    validate_mesh(V, F, "decimate input", allow_boundary=True)
    if n_faces >= len(F):
        raise ArgumentError(f"target of {n_faces} faces is not below the mesh's {len(F)} faces")
    rng = np.random.default_rng(seed) if seed is not None else None
    mesh = _Mesh(V, F)
    Q = vertex_quadrics(V, F, boundary_weight)
    version = np.zeros(len(V), dtype=np.int64)
    heap, rejected = [], set()
    counter = iter(range(1 << 62))  # unique tie-breaker: heap entries never compare positions
    loops = boundary_loops(F)  # the rim: its vertices, their successors (mesh on the left), loop sizes
    rim, succ, pred, loop_of = np.zeros(len(V), dtype=bool), {}, {}, {}
    for k, loop in enumerate(loops):
        rim[loop] = True
        for u, w in zip(loop.tolist(), np.roll(loop, -1).tolist()):
            succ[u], pred[w], loop_of[u] = w, u, k
    loop_size = [len(loop) for loop in loops]

    def orient(x, y):
        """``((a, b), kind)`` of edge ``(x, y)`` for :func:`_try_collapse`; None if it never collapses."""
        if not rim[x] and not rim[y]:
            return (x, y), 0  # interior
        if not rim[y]:
            return (x, y), 1  # interior y onto the rim's x
        if not rim[x]:
            return (y, x), 1
        if succ[x] == y:
            return (x, y), 2  # the boundary edge x -> y
        if succ[y] == x:
            return (y, x), 2
        return None  # an interior edge joining two rim vertices: it would pinch the surface

    def push(edges):
        kind = None  # a closed mesh: every edge is interior
        if loops:
            typed = [orient(x, y) for x, y in edges]
            typed = [t for t in typed if t is not None]
            edges = [e for e, _ in typed]
            kind = np.array([k for _, k in typed], dtype=np.int64)
        if not edges:
            return
        e = np.array(edges, dtype=np.int64)
        cost, pos = collapse_cost(Q[e[:, 0]] + Q[e[:, 1]], mesh.V[e[:, 0]], mesh.V[e[:, 1]], kind)
        for (x, y), c, p in zip(edges, cost.tolist(), pos):
            heapq.heappush(heap, (c, x, y, int(version[x]), int(version[y]), next(counter), p))

    def fresh(entry):
        _, x, y, vx, vy, _, _ = entry
        return version[x] == vx and version[y] == vy and mesh.vf[x] and mesh.vf[y]

    E, _ = edge_topology(F)
    push([tuple(e) for e in E.tolist()])
    collapses, refused = [], 0
    bar = tqdm(total=(len(F) - n_faces) // 2, desc="SSP decimation", disable=not progress, unit="collapse")
    while mesh.n_faces > n_faces and heap:
        if rng is None:
            entry = heapq.heappop(heap)
            if not fresh(entry):
                continue
        else:
            candidates = []
            while heap and len(candidates) < pool:
                entry = heapq.heappop(heap)
                if fresh(entry):
                    candidates.append(entry)
            if not candidates:
                break
            entry = candidates.pop(int(rng.integers(len(candidates))))
            for other in candidates:
                heapq.heappush(heap, other)
        # which end survives does not matter: the new faces and both flattenings agree up to a similarity
        _, a, b, _, _, _, position = entry
        kind = orient(a, b)[1]  # 0 on a closed mesh
        chain = (pred[a], succ[b]) if kind == 2 else None
        result = None
        if kind < 2 or loop_size[loop_of[a]] > 3:
            result = _try_collapse(mesh, a, b, position, kind, chain, min_quality=min_quality,
                                   min_normal_dot=min_normal_dot, min_uv_quality=min_uv_quality)
        if result is None:
            rejected.add((min(a, b), max(a, b)))
            refused += 1
            continue
        record, kept_faces, shared = result
        _apply_collapse(mesh, a, b, position, kept_faces, shared)
        collapses.append(record)
        if kind == 2:  # the rim goes pred[a] -> a -> succ[b] now
            succ[a], pred[succ[b]] = succ[b], a
            loop_size[loop_of[a]] -= 1
        Q[a] += Q[b]
        version[a] += 1
        version[b] += 1
        ring = sorted(mesh.ring(a))
        new_edges = [(min(a, u), max(a, u)) for u in ring]
        rejected.difference_update(new_edges)
        # edges refused before may pass now that their neighbourhood changed
        for u in ring:
            for w in mesh.ring(u):
                e = (min(u, w), max(u, w))
                if e in rejected:
                    rejected.discard(e)
                    new_edges.append(e)
        push(new_edges)
        bar.update(1)
    bar.close()
    if mesh.n_faces > n_faces:
        warnings.warn(f"decimation stopped at {mesh.n_faces} faces (target {n_faces}): no valid collapse left")

    alive = np.flatnonzero(mesh.face_alive)
    Fc_fine_ids = np.array([mesh.F[f] for f in alive], dtype=np.int64)
    vertex_ids = np.unique(Fc_fine_ids)
    Fc = np.searchsorted(vertex_ids, Fc_fine_ids)
    return Decimation(mesh.V[vertex_ids], Fc, vertex_ids, collapses, V, F, refused)


# ---------------------------------------------------------------------------
# the successive map, coarse -> fine

def map_to_fine_faces(decimation, face_ids, barycentric):
    """Carry points of the coarse mesh back through the collapses to fine faces.

    Parameters
    ----------
    decimation : Decimation
    face_ids : (k,) int array
        Coarse faces (rows of ``decimation.F``).
    barycentric : (k, 3) float array
        Coordinates in those faces (non-negative, summing to 1).

    Returns
    -------
    corners : (k, 3) int64 array
        Fine-mesh vertex indices of the face each point lands in.
    barycentric : (k, 3) float64 array
        Its coordinates there.

    Examples
    --------
    >>> from trimesh.creation import icosphere  # 42 vertices, 80 faces
    >>> d = decimate(icosphere(1).vertices, icosphere(1).faces, 60, seed=0, progress=False)
    >>> corners, W = map_to_fine_faces(d, np.arange(60), np.full((60, 3), 1 / 3))  # the face centroids
    >>> corners.shape, bool(np.all(W >= 0) and np.allclose(W.sum(axis=1), 1))
    ((60, 3), True)
    """
    T = decimation.vertex_ids[decimation.F[np.asarray(face_ids, dtype=np.int64)]]
    W = np.array(barycentric, dtype=np.float64)
    holders = [set() for _ in range(len(decimation.V_fine))]  # vertex -> points on a face at it
    for p, tri in enumerate(T.tolist()):
        for v in tri:
            holders[v].add(p)
    for c in reversed(decimation.collapses):
        if not holders[c.kept]:
            continue
        # the points on faces at the kept vertex lie in this collapse's new faces
        hit = np.fromiter(holders[c.kept], dtype=np.int64)
        uv_after = c.uv.copy()
        uv_after[np.searchsorted(c.ids, c.kept)] = c.uv_kept
        q = np.einsum("kc,kcd->kd", W[hit], uv_after[np.searchsorted(c.ids, T[hit])])
        B = plane_barycentric(q, c.uv, c.faces)
        # the containing old face (largest smallest coordinate; rounding can put a
        # point a hair outside all of them, then the nearest is clipped onto)
        best = B.min(axis=2).argmax(axis=1)
        w = np.clip(B[np.arange(len(hit)), best], 0.0, None)
        W[hit] = w / w.sum(axis=1, keepdims=True)
        before = c.ids[c.faces[best]]
        for p, old, tri in zip(hit.tolist(), T[hit].tolist(), before.tolist()):
            for v in old:
                holders[v].discard(p)
            for v in tri:
                holders[v].add(p)
        T[hit] = before
    return T, W


def map_to_fine(decimation, face_ids, barycentric):
    """Points on the fine surface that coarse points correspond to under SSP.

    Parameters
    ----------
    decimation : Decimation
    face_ids : (k,) int array
        Coarse faces.
    barycentric : (k, 3) float array

    Returns
    -------
    (k, 3) float64 array

    Examples
    --------
    >>> from trimesh.creation import icosphere  # 42 vertices, 80 faces
    >>> d = decimate(icosphere(1).vertices, icosphere(1).faces, 60, seed=0, progress=False)
    >>> P = map_to_fine(d, np.arange(60), np.full((60, 3), 1 / 3))  # the centroids land on the fine surface
    >>> P.shape, bool(igl.point_mesh_squared_distance(P, d.V_fine, d.F_fine)[0].max() < 1e-20)
    ((60, 3), True)
    """
    T, W = map_to_fine_faces(decimation, face_ids, barycentric)
    return np.einsum("kc,kcd->kd", W, decimation.V_fine[T])


def flipped_fractions(pair):
    """Per level, the share of a pair's ground-truth subfaces whose normal opposes their coarse face's.

    SSP's map is a bijection in the plane of every collapse, so its ground truth should flip no
    subface against the coarse faces as placed; ``benchmarks/bench_ssp.py`` prints these shares.

    Parameters
    ----------
    pair : nmr_lite.data.pairs.TrainingPair
        Its coarse mesh ``V``, ``F`` and the ground truth ``gt`` of its ``levels`` subdivisions.

    Returns
    -------
    list of float
        For levels 1..``pair.levels``: the share of the level's faces, at their ground-truth
        positions, whose unit normal has a non-positive dot product with their coarse face's.

    Examples
    --------
    >>> from trimesh.creation import icosphere
    >>> from nmr_lite.data.pairs import make_pair
    >>> pair = make_pair(icosphere(1).vertices, icosphere(1).faces, 40, levels=2, progress=False)
    >>> flipped_fractions(pair)
    [0.0, 0.0]
    >>> [share > 0.5 for share in flipped_fractions(pair._replace(gt=pair.gt * [1, 1, -1]))]  # mirrored in z
    [True, True]
    """
    def normals(P, F):
        n = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
    _, _, faces, parents = subdivision_barycentric(pair.F, pair.levels)
    coarse = normals(pair.V.astype(np.float64), pair.F)
    return [float(((normals(pair.gt.astype(np.float64), Fl) * coarse[p]).sum(1) <= 0).mean())
            for Fl, p in zip(faces, parents)]
