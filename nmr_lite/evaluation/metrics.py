"""The six figures of the paper's Tables 2 and 3 (Sec. 5.1.2), two sharpness and two rim figures.

Both meshes are put in the ground truth's unit cube and sampled uniformly by area; the
figures are distances between each sample set and the other surface or sample set, normal
errors near and away from the ground truth's feature edges, and distances between the two
boundary curves. ``docs/reference.md`` ("Metrics") defines every figure.
"""

import igl
import numpy as np
from scipy.spatial import cKDTree

from nmr_lite.arguments import ArgumentError, check_int, check_real
from nmr_lite.nmr.connectivity import edge_topology
from nmr_lite.mesh.checks import MeshError, available_memory, check_arrays, edge_face_incidence

METRICS = ("HD", "CD", "P2P", "P2F", "P2P_PSNR", "P2F_PSNR")
"""Keys of :func:`evaluate`, in the column order of Table 2."""

SHARPNESS = ("NE_feat", "NE_smooth")
"""Keys of :func:`evaluate` after :data:`METRICS`: mean normal errors in degrees, near and away from feature edges."""

RIM = ("RIM_mean", "RIM_max")
"""Keys of :func:`evaluate` after :data:`SHARPNESS`: distances between boundary curves (None on a closed ground truth)."""


def sample_surface(V, F, n, seed=0):
    """``n`` points uniform by area on a triangle mesh, and the face each lies in.

    Returns ``P`` (n, 3) float64 and ``faces`` (n,) int64; the same ``seed`` gives the same points.

    Examples
    --------
    >>> square = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]), np.array([[0, 1, 2], [0, 2, 3]])
    >>> P, faces = sample_surface(*square, 1000, seed=0)
    >>> P.shape, bool(np.all((P[:, 0] >= P[:, 1]) == (faces == 0)))  # face 0 is below the diagonal
    ((1000, 3), True)
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    area = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    rng = np.random.default_rng(seed)
    face = rng.choice(len(F), size=n, p=area / area.sum())
    r1, r2 = rng.random((2, n, 1))
    s = np.sqrt(r1)  # uniform barycentric coordinates (1 - s, s (1 - r2), s r2)
    P = (1 - s) * a[face] + s * (1 - r2) * b[face] + s * r2 * c[face]
    return P, face.astype(np.int64)


def unit_cube(V_gt):
    """The ground truth's unit-cube transform ``(V - offset) / scale``: the per-axis minimum and the largest extent.

    Refuses (``ValueError``) a ground truth whose vertices all coincide.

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
        raise MeshError("the ground-truth mesh has zero extent: all its vertices coincide")
    return offset, scale


def psnr(mse):
    """``10 log10(3 / mse)`` in dB (peak 1 in the unit cube, 3 coordinates); ``inf`` for 0.

    Examples
    --------
    >>> psnr(3e-6), psnr(0.0)
    (60.0, inf)
    """
    with np.errstate(divide="ignore"):
        return float(10 * np.log10(3 / np.float64(mse)))


def vertex_distances(V, V_gt, F_gt):
    """Unsquared distance of every vertex of ``V`` (nV, 3) to the surface ``(V_gt, F_gt)``, in its unit cube.

    Returns an (nV,) float64 array; refuses (``MeshError``) non-finite or misshapen ``V``.

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]])  # a tetrahedron, outward
    >>> vertex_distances(np.array([[0.2, 0.2, -0.5], [0.0, 0.0, 0.0]]), V, F).tolist()
    [0.5, 0.0]
    """
    V = np.asarray(V, dtype=np.float64)
    if V.ndim != 2 or V.shape[1] != 3 or not np.all(np.isfinite(V)):
        raise MeshError(f"vertices to score: need finite (nV, 3) coordinates, got shape {V.shape}")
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
    """The edges of exactly two faces whose unit normals differ by more than ``angle`` degrees.

    Boundary and non-manifold edges, and edges next to a zero-area face, are never feature
    edges. Returns a (k, 2) int64 array of ``(a, b)``, ``a < b``, in the lexicographic order of
    :func:`nmr_lite.nmr.connectivity.edge_topology`.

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
    """:func:`feature_edges` with a loop over faces and one over edges, for the tests.

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1]])
    >>> feature_edges_explicit(V, np.array([[0, 1, 2], [0, 2, 3], [0, 4, 1]])).tolist()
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
    """Unsquared distance of every point of ``P`` (n, 3) to the nearest edge of ``E`` (k, 2) on ``V``.

    Exact (libigl's AABB tree); ``inf`` everywhere when ``E`` is empty.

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
    """Angle in degrees, in [0, 180], between the normals of ``F[faces]`` and ``F_gt[faces_gt]``, pair by pair.

    ``faces`` and ``faces_gt`` are (n,) int arrays. Orientation counts (a flipped face is 180
    degrees off); a face of zero area gives 0.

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
    """How far the boundary curve of ``(V, F)`` lies from the ground truth's: the figures of :data:`RIM`.

    ``n_samples`` points per curve, uniform by length (seeds ``seed`` and ``seed + 1``), each
    measured to the nearest segment of the other curve, in the ground truth's unit cube.
    Returns ``{"RIM_mean", "RIM_max"}`` as floats; None for both when the ground truth is
    closed, ``inf`` when only the mesh to score is. Refuses (``MeshError``) arrays that are not
    a triangle mesh.

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    >>> F = np.array([[0, 1, 2], [0, 2, 3]])  # a unit square: its rim is its four sides
    >>> shrunk = [0.5, 0.5, 0] + 0.9 * (V - [0.5, 0.5, 0])  # 0.05 smaller on every side
    >>> m = boundary_errors(shrunk, F, V, F, n_samples=10_000)
    >>> round(m["RIM_mean"], 3), round(m["RIM_max"], 2)  # 0.05 plus the corners; the corners' 0.05 sqrt(2)
    (0.051, 0.07)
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
    """:func:`boundary_errors` with loops over faces, segments and samples (the same draws), for the tests.

    Examples
    --------
    >>> V, F = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]), np.array([[0, 1, 2], [0, 2, 3]])
    >>> shrunk = [0.5, 0.5, 0] + 0.9 * (V - [0.5, 0.5, 0])
    >>> mine, ref = boundary_errors_explicit(shrunk, F, V, F, 200), boundary_errors(shrunk, F, V, F, 200)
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


BYTES_PER_SAMPLE = 400
"""Peak memory per surface sample of :func:`evaluate`, rounded up from a measurement (200 bytes traced by
``tracemalloc`` at 100,000 and 400,000 samples; the KD-trees' and libigl's arrays are not traced)."""


def check_n_samples(n_samples):
    """``n_samples`` as ``int``: at least 1, and no more than this machine's memory holds (:data:`BYTES_PER_SAMPLE`).

    Raises ``nmr_lite.arguments.ArgumentError`` naming it, the memory it needs and the memory available.

    Examples
    --------
    >>> check_n_samples(np.int64(1000))
    1000
    >>> check_n_samples(10**15)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    nmr_lite.arguments.ArgumentError: n_samples=1,000,000,000,000,000 needs about 372,529,029.8 GiB, but ... is available
    """
    n_samples = check_int("n_samples", n_samples, minimum=1)
    need, free = n_samples * BYTES_PER_SAMPLE, available_memory()
    if need > free:
        raise ArgumentError(f"n_samples={n_samples:,} needs about {need / 2**30:,.1f} GiB, but "
                            f"{free / 2**30:,.1f} GiB is available")
    return n_samples


def evaluate(V, F, V_gt, F_gt, n_samples=100_000, seed=0, *, feature_angle=30.0, feature_radius=0.01):
    """Score a mesh against its ground truth: :data:`METRICS`, then :data:`SHARPNESS` and :data:`RIM`.

    Parameters
    ----------
    V, F : (nV, 3) float array, (nF, 3) int array
        The mesh to score; neither mesh needs to be closed.
    V_gt, F_gt : (mV, 3) float array, (mF, 3) int array
    n_samples, seed : int
        Points per surface (at least 1, and at most what memory holds: :data:`BYTES_PER_SAMPLE`); the
        mesh's samples use ``seed``, the ground truth's ``seed + 1``, the rims ``seed + 2``
        (:func:`boundary_errors`).
    feature_angle : float
        :func:`feature_edges` threshold on the ground truth, in degrees (0 to 180).
    feature_radius : float
        How near a feature edge a sample counts as near, in the unit cube (0 or more).

    Returns
    -------
    dict
        Floats, unscaled, in the order of the keys; a PSNR is ``inf`` for an MSE of 0.
        ``NE_feat`` (``NE_smooth``) is None when no sample is near (away from) a feature edge;
        the :data:`RIM` figures as :func:`boundary_errors`. Never NaN.

    Raises
    ------
    MeshError, nmr_lite.arguments.ArgumentError
        For arrays that are not a triangle mesh; for another argument of the wrong type or out of range.

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]])  # a tetrahedron, outward
    >>> m = evaluate(V + [0, 0, 0.01], F, V, F, n_samples=2000)  # shifted by 1% of the extent
    >>> list(m) == [*METRICS, *SHARPNESS, *RIM], round(m["HD"], 6), 45 < m["P2F_PSNR"] < 55, m["RIM_max"]
    (True, 0.01, True, None)
    """
    V, F = check_arrays(V, F, "mesh to evaluate")
    V_gt, F_gt = check_arrays(V_gt, F_gt, "ground-truth mesh")
    n_samples, seed = check_n_samples(n_samples), check_int("seed", seed, minimum=0)
    feature_angle = check_real("feature_angle", feature_angle, minimum=0, maximum=180)
    feature_radius = check_real("feature_radius", feature_radius, minimum=0)
    offset, scale = unit_cube(V_gt)
    A, B = (V - offset) / scale, (V_gt - offset) / scale
    samples_a = sample_surface(A, F, n_samples, seed)[0]
    samples_b, faces_b = sample_surface(B, F_gt, n_samples, seed + 1)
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
