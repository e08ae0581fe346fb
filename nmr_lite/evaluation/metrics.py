"""The six figures of the paper's Tables 2 and 3 (Sec. 5.1.2; ``docs/reference.md``, "Metrics"), a sharpness measure and a rim measure.

Both meshes are put in the ground truth's unit cube, 100,000 points are sampled
uniformly by area on each surface, and squared distances are measured from each
sample set to the other surface (point-to-surface, libigl's AABB tree) and to
the other sample set (nearest sample, scipy's KD-tree).

Distances alone do not say whether an edge stayed sharp. The two figures of
:data:`SHARPNESS` measure, at the same samples of the scored mesh, the angle
between its face normal and the ground truth's face normal at the closest
point, averaged separately near the ground truth's feature edges
(:func:`feature_edges`) and away from them.

Nor do they say whether the rim of an open mesh stayed in place: a rim that
shrinks inward by a little leaves only a thin strip of surface uncovered, which
barely moves P2F. The two figures of :data:`RIM` measure the distance between
the boundary curves of the two meshes (:func:`boundary_errors`).
"""

import igl
import numpy as np
from scipy.spatial import cKDTree

from nmr_lite.arguments import check_int, check_real
from nmr_lite.nmr.connectivity import edge_topology
from nmr_lite.mesh.checks import check_arrays, edge_face_incidence

METRICS = ("HD", "CD", "P2P", "P2F", "P2P_PSNR", "P2F_PSNR")
"""Keys of :func:`evaluate`, in the column order of Table 2."""

SHARPNESS = ("NE_feat", "NE_smooth")
"""Keys of :func:`evaluate` after :data:`METRICS`: mean normal errors in degrees, near and away from feature edges."""

RIM = ("RIM_mean", "RIM_max")
"""Keys of :func:`evaluate` after :data:`SHARPNESS`: distances between boundary curves (None on a closed ground truth)."""


def sample_surface(V, F, n, seed=0, return_faces=False):
    """Points uniformly distributed by area on a triangle mesh.

    A face is drawn with probability proportional to its area, then a point
    uniformly inside it (``sqrt`` trick for uniform barycentric coordinates).

    Parameters
    ----------
    V : (nV, 3) float array
    F : (nF, 3) int array
    n : int
        Number of samples.
    seed : int
        Seed of the numpy generator: the same seed gives the same points.
    return_faces : bool
        Also return the face of every point (the points are the same either way).

    Returns
    -------
    P : (n, 3) float64 array
    faces : (n,) int64 array
        Only with ``return_faces``: the face each point lies in.

    :func:`evaluate` samples with it.

    Examples
    --------
    >>> square = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]), np.array([[0, 1, 2], [0, 2, 3]])
    >>> P = sample_surface(*square, 1000, seed=0)
    >>> P.shape, bool(np.all(P[:, 2] == 0) and np.all((0 <= P[:, :2]) & (P[:, :2] <= 1)))
    ((1000, 3), True)
    >>> bool(np.array_equal(P, sample_surface(*square, 1000, seed=0)))  # same seed, same points
    True
    >>> P2, faces = sample_surface(*square, 1000, seed=0, return_faces=True)
    >>> bool(np.array_equal(P, P2)), bool(np.all((P2[:, 0] >= P2[:, 1]) == (faces == 0)))  # face 0 is below the diagonal
    (True, True)
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    area = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    rng = np.random.default_rng(seed)
    face = rng.choice(len(F), size=n, p=area / area.sum())
    r1, r2 = rng.random((2, n, 1))
    s = np.sqrt(r1)
    P = (1 - s) * a[face] + s * (1 - r2) * b[face] + s * r2 * c[face]
    return (P, face.astype(np.int64)) if return_faces else P


def unit_cube(V_gt):
    """The ground truth's unit-cube transform: ``(V - offset) / scale``.

    Parameters
    ----------
    V_gt : (nV, 3) float array

    Returns
    -------
    offset : (3,) float64 array
        Per-axis minimum of the ground truth.
    scale : float
        Its largest bounding-box extent.

    Examples
    --------
    >>> offset, scale = unit_cube(np.array([[1.0, 0, 0], [3, 1, 0], [2, 4, 1]]))
    >>> offset.tolist(), scale
    ([1.0, 0.0, 0.0], 4.0)
    """
    V_gt = np.asarray(V_gt, dtype=np.float64)
    offset = V_gt.min(axis=0)
    scale = float((V_gt.max(axis=0) - offset).max())
    if not scale > 0:
        raise ValueError("the ground-truth mesh has zero extent: all its vertices coincide")
    return offset, scale


def psnr(mse):
    """``10 log10(3 / MSE)`` (peak 1 in the unit cube, 3 coordinates); ``inf`` for MSE 0.

    It makes the P2P-PSNR and P2F-PSNR of :func:`evaluate`.

    Parameters
    ----------
    mse : float
        A mean squared distance in the unit cube (P2P or P2F).

    Returns
    -------
    float
        In dB.

    Examples
    --------
    >>> psnr(3e-6), psnr(0.0)
    (60.0, inf)
    """
    with np.errstate(divide="ignore"):
        return float(10 * np.log10(3 / np.float64(mse)))


def vertex_distances(V, V_gt, F_gt):
    """Distance of every vertex to the ground-truth surface, in the ground truth's unit cube.

    What a per-vertex error heat map shows; its maximum is the one-sided
    (vertices to surface) Hausdorff distance of the vertex set.

    Parameters
    ----------
    V : (nV, 3) float array
        Vertices of a mesh to score (for example a refined one).
    V_gt, F_gt : (mV, 3) float array, (mF, 3) int array
        The ground-truth surface.

    Returns
    -------
    (nV,) float64 array
        Unsquared distances, in units of the ground truth's largest extent.

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]])  # a tetrahedron, outward
    >>> vertex_distances(np.array([[0.2, 0.2, -0.5], [0.0, 0.0, 0.0]]), V, F).tolist()
    [0.5, 0.0]
    """
    V = np.asarray(V, dtype=np.float64)
    if V.ndim != 2 or V.shape[1] != 3 or not np.all(np.isfinite(V)):
        raise ValueError(f"vertices to score: need finite (nV, 3) coordinates, got shape {V.shape}")
    V_gt, F_gt = check_arrays(V_gt, F_gt, "ground-truth mesh")
    offset, scale = unit_cube(V_gt)
    return np.sqrt(igl.point_mesh_squared_distance((V - offset) / scale, (V_gt - offset) / scale, F_gt)[0])


def _unit_normals(V, F):
    """Unit face normals, ``(nF, 3)``; zero for a face of zero area."""
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)


def _angles(a, b):
    """Row-wise angle in degrees between vectors, ``atan2(|a x b|, a . b)`` (0 where either is zero)."""
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1)))


def feature_edges(V, F, angle=30.0):
    """The feature edges of a mesh: edges whose two faces' normals differ by more than ``angle``.

    The angle between the normals of the two faces of an edge is 0 on a flat
    region and 90 degrees on a cube's edge (it is 180 degrees minus the
    dihedral angle inside the solid, for consistently oriented faces). Only
    edges with exactly two faces count: boundary and non-manifold edges are
    never feature edges, nor is an edge next to a face of zero area (which has
    no normal).

    Parameters
    ----------
    V : (nV, 3) float array
    F : (nF, 3) int array
    angle : float
        Threshold in degrees.

    Returns
    -------
    (k, 2) int64 array
        Vertex pairs ``(a, b)``, ``a < b``, in the lexicographic order of
        :func:`nmr_lite.nmr.connectivity.edge_topology`.

    :func:`evaluate` finds the ground truth's features with it.
    :func:`feature_edges_explicit` is the same with loops.

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 1, 2], [0, 2, 3], [0, 4, 1]])  # a square in z = 0 and a wall on its edge (0, 1)
    >>> feature_edges(V, F).tolist()  # the diagonal (0, 2) is flat; the boundary edges do not count
    [[0, 1]]
    """
    V, F = np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64)
    E, FE = edge_topology(F)
    counts = np.bincount(FE.ravel(), minlength=len(E))
    # the face slots of every edge, consecutive after a stable sort by edge
    order = np.argsort(FE.ravel(), kind="stable")
    first = np.cumsum(counts) - counts
    two = np.flatnonzero(counts == 2)
    f0, f1 = order[first[two]] // 3, order[first[two] + 1] // 3
    N = _unit_normals(V, F)
    return E[two[_angles(N[f0], N[f1]) > angle]]


def feature_edges_explicit(V, F, angle=30.0):
    """:func:`feature_edges` with a loop over faces and one over edges; the tests check they agree.

    Parameters
    ----------
    V : (nV, 3) float array
    F : (nF, 3) int array
    angle : float
        Threshold in degrees.

    Returns
    -------
    (k, 2) int64 array

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 1, 2], [0, 2, 3], [0, 4, 1]])
    >>> feature_edges_explicit(V, F).tolist()
    [[0, 1]]
    """
    V, F = np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64)
    faces_of = {}
    for f, (a, b, c) in enumerate(F.tolist()):
        for i, j in ((a, b), (b, c), (c, a)):
            faces_of.setdefault((min(i, j), max(i, j)), []).append(f)
    N = _unit_normals(V, F)
    out = [edge for edge, faces in sorted(faces_of.items())
           if len(faces) == 2 and _angles(N[faces[0]], N[faces[1]]) > angle]
    return np.array(out, dtype=np.int64).reshape(-1, 2)


def feature_distances(P, V, E):
    """Distance of every point to the nearest of a set of edges (exact, libigl's AABB tree).

    Parameters
    ----------
    P : (n, 3) float array
    V : (nV, 3) float array
    E : (k, 2) int array
        Edges as vertex pairs, for example :func:`feature_edges`.

    Returns
    -------
    (n,) float64 array
        Unsquared distances; ``inf`` everywhere when ``E`` is empty.

    :func:`evaluate` splits its samples with it.

    Examples
    --------
    >>> V, E = np.array([[0.0, 0, 0], [1, 0, 0]]), np.array([[0, 1]])
    >>> feature_distances(np.array([[0.5, 0.3, 0.4], [2.0, 0, 0]]), V, E).tolist()
    [0.5, 1.0]
    """
    P = np.asarray(P, dtype=np.float64)
    E = np.asarray(E, dtype=np.int64).reshape(-1, 2)
    if len(E) == 0:
        return np.full(len(P), np.inf)
    return np.sqrt(igl.point_mesh_squared_distance(P, np.asarray(V, dtype=np.float64), E)[0])


def normal_angles(V, F, faces, V_gt, F_gt, faces_gt):
    """Angle in degrees between face normals of two meshes, pair by pair.

    For samples of one mesh lying in ``faces`` whose closest points on the
    other lie in ``faces_gt`` (``igl.point_mesh_squared_distance`` gives
    those), this is the normal error of each sample; :func:`evaluate` samples
    the ground truth. The angle is symmetric in the two meshes. Orientation
    counts: a flipped face is 180 degrees off. A face of zero area has no
    normal and gives 0.

    Parameters
    ----------
    V, F : (nV, 3) float array, (nF, 3) int array
    faces : (n,) int array
        Faces of ``F``.
    V_gt, F_gt : (mV, 3) float array, (mF, 3) int array
    faces_gt : (n,) int array
        Faces of ``F_gt``, one per entry of ``faces``.

    Returns
    -------
    (n,) float64 array
        In ``[0, 180]``.

    :func:`evaluate` averages it.

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F, F_gt = np.array([[0, 1, 2]]), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 1]])
    >>> normal_angles(V, F, [0, 0, 0], V, F_gt, [0, 1, 2]).round(6).tolist()  # same, at right angles, flipped
    [0.0, 90.0, 180.0]
    """
    V, F = np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64)
    V_gt, F_gt = np.asarray(V_gt, dtype=np.float64), np.asarray(F_gt, dtype=np.int64)
    return _angles(_unit_normals(V, F)[faces], _unit_normals(V_gt, F_gt)[faces_gt])


def _draw_on_segments(rng, length, n):
    """Segment and position ``t`` in ``[0, 1)`` of ``n`` points uniform by length (uniform over segments if all are 0)."""
    total = length.sum()
    segment = rng.choice(len(length), size=n, p=length / total if total > 0 else None)
    return segment, rng.random(n)


def _rim_figures(d_ab, d_ba):
    """:data:`RIM` from the curve-to-curve distances both ways."""
    return {"RIM_mean": float(max(d_ab.mean(), d_ba.mean())), "RIM_max": float(max(d_ab.max(), d_ba.max()))}


def boundary_errors(V, F, V_gt, F_gt, n_samples=100_000, seed=0):
    """How far the boundary curve of a mesh lies from the ground truth's: the figures of :data:`RIM`.

    Both meshes are moved into the ground truth's unit cube (:func:`unit_cube`).
    The boundary curve of a mesh is the union of its boundary edges (edges
    with exactly one face) as straight segments. ``n_samples`` points are
    drawn on each curve uniformly by length (a segment with probability
    proportional to its length, then a uniform position on it; numpy
    generators seeded ``seed`` for the mesh, A, and ``seed + 1`` for the
    ground truth, B), and each point's exact distance to the nearest segment
    of the other curve is taken (:func:`feature_distances`). With d(A->B)
    and d(B->A) those unsquared distances:

    - ``RIM_mean``: the larger of mean d(A->B) and mean d(B->A);
    - ``RIM_max``: the largest of all of them, the Hausdorff distance of the
      two curves as far as the samples see it.

    A rim that shrinks or grows shows in both; a mesh whose rim has one
    boundary loop fewer than the ground truth's shows in d(B->A).

    Parameters
    ----------
    V, F : (nV, 3) float array, (nF, 3) int array
        The mesh to score (for example a refined one).
    V_gt, F_gt : (mV, 3) float array, (mF, 3) int array
        The ground truth.
    n_samples : int
        Points per boundary curve.
    seed : int

    Returns
    -------
    dict
        ``{"RIM_mean", "RIM_max"}`` as floats, in units of the ground truth's
        largest extent. Both are None when the ground truth is closed (no rim
        to compare with: never NaN), both ``inf`` when it is open and the
        mesh to score is closed (its rim is gone).

    Notes
    -----
    :func:`evaluate` returns these after its other figures (seed ``seed + 2``);
    the definition is in ``docs/reference.md``, "Metrics".
    :func:`boundary_errors_explicit` is the same with loops.

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    >>> F = np.array([[0, 1, 2], [0, 2, 3]])  # a unit square: its rim is its four sides
    >>> shrunk = [0.5, 0.5, 0] + 0.9 * (V - [0.5, 0.5, 0])  # 0.05 smaller on every side
    >>> m = boundary_errors(shrunk, F, V, F, n_samples=10_000)
    >>> round(m["RIM_mean"], 3), round(m["RIM_max"], 2)  # 0.05 plus the corners; the corners' 0.05 sqrt(2)
    (0.051, 0.07)
    >>> boundary_errors(V, F, V, F, n_samples=1000)["RIM_max"] < 1e-12
    True
    >>> tet = np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]])  # closed: no rim
    >>> boundary_errors(np.eye(4, 3), tet, np.eye(4, 3), tet)
    {'RIM_mean': None, 'RIM_max': None}
    """
    V, F = check_arrays(V, F, "mesh to evaluate")
    V_gt, F_gt = check_arrays(V_gt, F_gt, "ground-truth mesh")
    (E, count), (E_gt, count_gt) = edge_face_incidence(F), edge_face_incidence(F_gt)
    E, E_gt = E[count == 1], E_gt[count_gt == 1]  # the boundary edges: one face each
    if len(E_gt) == 0:
        return dict.fromkeys(RIM)
    if len(E) == 0:
        return dict.fromkeys(RIM, np.inf)
    offset, scale = unit_cube(V_gt)
    A, B = (V - offset) / scale, (V_gt - offset) / scale
    samples = []
    for W, edges, s in ((A, E, seed), (B, E_gt, seed + 1)):
        a, b = W[edges[:, 0]], W[edges[:, 1]]
        segment, t = _draw_on_segments(np.random.default_rng(s), np.linalg.norm(b - a, axis=1), n_samples)
        samples.append(a[segment] + t[:, None] * (b - a)[segment])
    return _rim_figures(feature_distances(samples[0], B, E_gt), feature_distances(samples[1], A, E))


def boundary_errors_explicit(V, F, V_gt, F_gt, n_samples=100_000, seed=0):
    """:func:`boundary_errors` with loops over faces, segments and samples; the tests check they agree.

    The boundary edges are counted in a dictionary, and every distance is the
    closest point on every segment worked out in turn: ``a + t (b - a)``
    with ``t`` the projection clamped to ``[0, 1]``. The random draws are the
    same as there. Slow (samples times segments): for checking only.

    Parameters
    ----------
    V, F : (nV, 3) float array, (nF, 3) int array
    V_gt, F_gt : (mV, 3) float array, (mF, 3) int array
    n_samples : int
    seed : int

    Returns
    -------
    dict
        As :func:`boundary_errors`.

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    >>> F = np.array([[0, 1, 2], [0, 2, 3]])
    >>> shrunk = [0.5, 0.5, 0] + 0.9 * (V - [0.5, 0.5, 0])
    >>> mine = boundary_errors_explicit(shrunk, F, V, F, n_samples=200)
    >>> ref = boundary_errors(shrunk, F, V, F, n_samples=200)
    >>> all(abs(mine[k] - ref[k]) < 1e-12 for k in RIM)
    True
    """
    V, F = check_arrays(V, F, "mesh to evaluate")
    V_gt, F_gt = check_arrays(V_gt, F_gt, "ground-truth mesh")
    curves = []
    for faces in (F, F_gt):
        count = {}
        for a, b, c in faces.tolist():
            for i, j in ((a, b), (b, c), (c, a)):
                count[min(i, j), max(i, j)] = count.get((min(i, j), max(i, j)), 0) + 1
        curves.append([edge for edge, n in sorted(count.items()) if n == 1])
    if not curves[1]:
        return dict.fromkeys(RIM)
    if not curves[0]:
        return dict.fromkeys(RIM, np.inf)
    offset, scale = unit_cube(V_gt)
    points = [(V - offset) / scale, (V_gt - offset) / scale]
    segments = [[(points[m][a], points[m][b]) for a, b in curves[m]] for m in (0, 1)]
    distances = []
    for m, s in ((0, seed), (1, seed + 1)):
        length = np.array([np.linalg.norm(b - a) for a, b in segments[m]])
        drawn = zip(*_draw_on_segments(np.random.default_rng(s), length, n_samples))
        d = []
        for k, t in drawn:
            a, b = segments[m][k]
            p = a + t * (b - a)
            nearest = np.inf
            for q, r in segments[1 - m]:
                denom = float((r - q) @ (r - q))
                u = 0.0 if denom == 0 else min(max(float((p - q) @ (r - q)) / denom, 0.0), 1.0)
                nearest = min(nearest, float(np.linalg.norm(p - (q + u * (r - q)))))
            d.append(nearest)
        distances.append(np.array(d))
    return _rim_figures(*distances)


def _mean_or_none(x):
    """The mean of an array as a float, or None for an empty one (no NaN in written files)."""
    return float(x.mean()) if len(x) else None


def evaluate(V, F, V_gt, F_gt, n_samples=100_000, seed=0, feature_angle=30.0, feature_radius=0.01):
    """Compare a mesh with its ground truth by the paper's six figures, two sharpness and two rim figures.

    Both meshes are moved into the ground truth's unit cube (:func:`unit_cube`).
    ``n_samples`` points are sampled on each surface (:func:`sample_surface`,
    seeds ``seed`` for the mesh and ``seed + 1`` for the ground truth). With
    A the mesh, B the ground truth:

    - ``HD``: sqrt of the largest point-to-surface squared distance, A->B and B->A;
    - ``CD``: mean nearest-sample squared distance A->B plus B->A;
    - ``P2P``: the larger of those two means;
    - ``P2F``: the larger of the two mean point-to-surface squared distances;
    - ``P2P_PSNR``, ``P2F_PSNR``: ``10 log10(3 / MSE)`` with MSE = P2P or P2F;
    - ``NE_feat``, ``NE_smooth``: at B's samples, the angle in degrees between
      B's face normal and A's face normal at the closest point of A
      (:func:`normal_angles`), averaged over the samples within
      ``feature_radius`` of a feature edge of B (:func:`feature_edges`,
      :func:`feature_distances`), and over the others. The split is made on
      the ground truth, so every mesh scored against it is averaged over the
      same regions, however far its surface has moved (a rounded edge that
      has shrunk inward is still scored). No extra samples are drawn: the six
      figures are the same as without these two.
    - ``RIM_mean``, ``RIM_max``: the distances between the two boundary
      curves, :func:`boundary_errors` with seed ``seed + 2``: its own
      generators and samples, so the figures above are the same as without it.

    Parameters
    ----------
    V, F : (nV, 3) float array, (nF, 3) int array
        The mesh to score (for example a refined one).
    V_gt, F_gt : (mV, 3) float array, (mF, 3) int array
        The ground truth. Neither mesh needs to be closed.
    n_samples : int
        Points per surface, at least 1.
    seed : int
        At least 0.
    feature_angle : float
        Threshold of :func:`feature_edges` on the ground truth, in degrees (0 to 180).
    feature_radius : float
        At least 0: how near a feature edge a closest point must be, in the
        unit cube (0.01: 1% of the ground truth's largest extent).

    Returns
    -------
    dict
        ``{"HD", "CD", "P2P", "P2F", "P2P_PSNR", "P2F_PSNR"}`` (:data:`METRICS`)
        as floats, unscaled (tables print HD x1e-2 and CD, P2P, P2F x1e-6), then
        ``{"NE_feat", "NE_smooth"}`` (:data:`SHARPNESS`) in degrees. PSNRs are
        ``inf`` when the MSE is exactly 0. ``NE_feat`` is None when no sample
        is near a feature edge (a ground truth without feature edges, such as
        a sphere), ``NE_smooth`` when every sample is: never NaN; tables print
        ``-`` and CSVs leave the cell empty. Then ``{"RIM_mean", "RIM_max"}``
        (:data:`RIM`), unsquared like ``HD``: None when the ground truth is
        closed, ``inf`` when it is open and the mesh closed.

    Raises
    ------
    MeshError
        For arrays that are not a triangle mesh (:func:`nmr_lite.mesh.checks.check_arrays`).
    nmr_lite.arguments.ArgumentError
        For another argument of the wrong type or out of range.

    Notes
    -----
    The exact definitions are in ``docs/reference.md``, "Metrics".
    :func:`nmr_lite.evaluation.benchmark.run_benchmark` calls it for every mesh, method
    and level.

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]])  # a tetrahedron, outward
    >>> m = evaluate(V, F, V, F, n_samples=2000)  # a mesh against itself
    >>> list(m) == [*METRICS, *SHARPNESS, *RIM]
    True
    >>> m["HD"] < 1e-12, m["P2F"] < 1e-24, m["P2P"] > 0  # samples on the surface; sample spacing remains
    (True, True, True)
    >>> m["NE_feat"], m["NE_smooth"]  # no normal error near the six (feature) edges or away from them
    (0.0, 0.0)
    >>> m["RIM_mean"], m["RIM_max"]  # closed: no rim to compare
    (None, None)
    >>> m = evaluate(V + [0, 0, 0.01], F, V, F, n_samples=2000)  # shifted by 1% of the extent
    >>> round(m["HD"], 6), 45 < m["P2F_PSNR"] < 55  # HD: the shift; P2F-PSNR about 50 dB
    (0.01, True)
    """
    V, F = check_arrays(V, F, "mesh to evaluate")
    V_gt, F_gt = check_arrays(V_gt, F_gt, "ground-truth mesh")
    n_samples, seed = check_int("n_samples", n_samples, minimum=1), check_int("seed", seed, minimum=0)
    feature_angle = check_real("feature_angle", feature_angle, minimum=0, maximum=180)
    feature_radius = check_real("feature_radius", feature_radius, minimum=0)
    offset, scale = unit_cube(V_gt)
    A, B = (V - offset) / scale, (V_gt - offset) / scale
    samples_a = sample_surface(A, F, n_samples, seed)
    samples_b, faces_b = sample_surface(B, F_gt, n_samples, seed + 1, return_faces=True)
    to_surface_ab = igl.point_mesh_squared_distance(samples_a, B, F_gt)[0]
    to_surface_ba, faces_ba, _ = igl.point_mesh_squared_distance(samples_b, A, F)
    to_sample_ab = cKDTree(samples_b).query(samples_a, workers=-1)[0] ** 2
    to_sample_ba = cKDTree(samples_a).query(samples_b, workers=-1)[0] ** 2
    p2p = max(to_sample_ab.mean(), to_sample_ba.mean())
    p2f = max(to_surface_ab.mean(), to_surface_ba.mean())
    errors = normal_angles(B, F_gt, faces_b, A, F, faces_ba)
    near = feature_distances(samples_b, B, feature_edges(B, F_gt, feature_angle)) <= feature_radius
    return {
        "HD": float(np.sqrt(max(to_surface_ab.max(), to_surface_ba.max()))),
        "CD": float(to_sample_ab.mean() + to_sample_ba.mean()),
        "P2P": float(p2p),
        "P2F": float(p2f),
        "P2P_PSNR": psnr(p2p),
        "P2F_PSNR": psnr(p2f),
        "NE_feat": _mean_or_none(errors[near]),
        "NE_smooth": _mean_or_none(errors[~near]),
        **boundary_errors(V, F, V_gt, F_gt, n_samples, seed + 2),
    }
