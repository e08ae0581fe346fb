"""The six figures of the paper's Tables 2 and 3 (Sec. 5.1.2; ``docs/reference.md``, "Metrics").

Both meshes are put in the ground truth's unit cube, 100,000 points are sampled
uniformly by area on each surface, and squared distances are measured from each
sample set to the other surface (point-to-surface, libigl's AABB tree) and to
the other sample set (nearest sample, scipy's KD-tree).

Taught in notebook 04 (the benchmark on unseen shapes) and notebook 05
(metrics against the level).
"""

import igl
import numpy as np
from scipy.spatial import cKDTree

from nmr_lite.mesh import check_arrays

METRICS = ("HD", "CD", "P2P", "P2F", "P2P_PSNR", "P2F_PSNR")
"""Keys of :func:`evaluate`, in the column order of Table 2."""


def sample_surface(V, F, n, seed=0):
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

    Returns
    -------
    (n, 3) float64 array

    Not called in the notebooks directly: :func:`evaluate` samples with it
    for the benchmarks of notebooks 04 and 05.

    Examples
    --------
    >>> square = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]), np.array([[0, 1, 2], [0, 2, 3]])
    >>> P = sample_surface(*square, 1000, seed=0)
    >>> P.shape, bool(np.all(P[:, 2] == 0) and np.all((0 <= P[:, :2]) & (P[:, :2] <= 1)))
    ((1000, 3), True)
    >>> bool(np.array_equal(P, sample_surface(*square, 1000, seed=0)))  # same seed, same points
    True
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    area = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    rng = np.random.default_rng(seed)
    face = rng.choice(len(F), size=n, p=area / area.sum())
    r1, r2 = rng.random((2, n, 1))
    s = np.sqrt(r1)
    return (1 - s) * a[face] + s * (1 - r2) * b[face] + s * r2 * c[face]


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

    Used in notebooks 04 and 05 (to show meshes in the ground truth's unit cube).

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

    Not called in the notebooks by name: it makes the P2P-PSNR and P2F-PSNR of
    :func:`evaluate`, which notebooks 04 and 05 plot.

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

    What the per-vertex error heat maps of the notebooks show; its maximum is the
    one-sided (vertices to surface) Hausdorff distance of the vertex set.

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

    Taught in notebooks 04 and 05 (the per-vertex error heat maps).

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


def evaluate(V, F, V_gt, F_gt, n_samples=100_000, seed=0):
    """Compare a mesh with its ground truth by the paper's six figures.

    Both meshes are moved into the ground truth's unit cube (:func:`unit_cube`).
    ``n_samples`` points are sampled on each surface (:func:`sample_surface`,
    seeds ``seed`` for the mesh and ``seed + 1`` for the ground truth). With
    A the mesh, B the ground truth:

    - ``HD``: sqrt of the largest point-to-surface squared distance, A->B and B->A;
    - ``CD``: mean nearest-sample squared distance A->B plus B->A;
    - ``P2P``: the larger of those two means;
    - ``P2F``: the larger of the two mean point-to-surface squared distances;
    - ``P2P_PSNR``, ``P2F_PSNR``: ``10 log10(3 / MSE)`` with MSE = P2P or P2F.

    Parameters
    ----------
    V, F : (nV, 3) float array, (nF, 3) int array
        The mesh to score (for example a refined one).
    V_gt, F_gt : (mV, 3) float array, (mF, 3) int array
        The ground truth. Neither mesh needs to be closed.
    n_samples : int
        Points per surface.
    seed : int

    Returns
    -------
    dict
        ``{"HD", "CD", "P2P", "P2F", "P2P_PSNR", "P2F_PSNR"}`` as floats, unscaled
        (tables print HD x1e-2 and CD, P2P, P2F x1e-6). PSNRs are ``inf`` when
        the MSE is exactly 0.

    Notes
    -----
    The exact definitions are in ``docs/reference.md``, "Metrics". Taught in
    notebooks 04 and 05 through :func:`nmr_lite.benchmark.run_benchmark`, which
    calls it for every mesh, method and level.

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]])  # a tetrahedron, outward
    >>> m = evaluate(V, F, V, F, n_samples=2000)  # a mesh against itself
    >>> list(m) == list(METRICS)
    True
    >>> m["HD"] < 1e-12, m["P2F"] < 1e-24, m["P2P"] > 0  # samples on the surface; sample spacing remains
    (True, True, True)
    >>> m = evaluate(V + [0, 0, 0.01], F, V, F, n_samples=2000)  # shifted by 1% of the extent
    >>> round(m["HD"], 6), round(m["P2F_PSNR"])  # HD: the shift; P2F-PSNR about 50 dB
    (0.01, 50)
    """
    V, F = check_arrays(V, F, "mesh to evaluate")
    V_gt, F_gt = check_arrays(V_gt, F_gt, "ground-truth mesh")
    offset, scale = unit_cube(V_gt)
    A, B = (V - offset) / scale, (V_gt - offset) / scale
    samples_a = sample_surface(A, F, n_samples, seed)
    samples_b = sample_surface(B, F_gt, n_samples, seed + 1)
    to_surface_ab = igl.point_mesh_squared_distance(samples_a, B, F_gt)[0]
    to_surface_ba = igl.point_mesh_squared_distance(samples_b, A, F)[0]
    to_sample_ab = cKDTree(samples_b).query(samples_a, workers=-1)[0] ** 2
    to_sample_ba = cKDTree(samples_a).query(samples_b, workers=-1)[0] ** 2
    p2p = max(to_sample_ab.mean(), to_sample_ba.mean())
    p2f = max(to_surface_ab.mean(), to_surface_ba.mean())
    return {
        "HD": float(np.sqrt(max(to_surface_ab.max(), to_surface_ba.max()))),
        "CD": float(to_sample_ab.mean() + to_sample_ba.mean()),
        "P2P": float(p2p),
        "P2F": float(p2f),
        "P2P_PSNR": psnr(p2p),
        "P2F_PSNR": psnr(p2f),
    }
