"""Open surfaces: meshing a parametric patch with its rim, and the pieces open shapes are built of.

:func:`open_patch` meshes a parametric surface over a 2-D domain with its rim
sampled at the edge length, which remeshing keeps, and every vertex back on
the smooth surface. The private helpers beside it (domain loops, seeded
waves, the sphere over polar angles, open tubes) are shared by the open
training families (:mod:`nmr_lite.data.open_families`) and the open test
shapes (:mod:`nmr_lite.data.open_shapes`).
"""

import igl
import igl.triangle
import numpy as np
import scipy.spatial
import trimesh

from nmr_lite.mesh.checks import boundary_loops, validate_mesh
from nmr_lite.data.shapes import remesh


def _loop_points(loop, surface, length):
    """Points along a parameter-space loop (pieces ``t in [0, 1] -> (m, 2)``, each
    starting where the one before ended), about ``length`` apart on the surface;
    each piece keeps its start (a corner)."""
    points = []
    for piece in loop:
        t = np.linspace(0.0, 1.0, 2049)
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(surface(piece(t)), axis=0), axis=1))])
        n = max(int(np.ceil(3 / len(loop))), int(round(s[-1] / length)))
        points.append(piece(np.interp(np.linspace(0.0, s[-1], n + 1)[:-1], s, t)))
    return np.concatenate(points)


def _triangulate(surface, loops, length, max_area=None):
    """Quality Delaunay mesh (Triangle, no points added on the rim) of the domain inside
    the first loop, outside the others (convex holes): 2-D vertices, counter-clockwise faces, area."""
    P = [_loop_points(loop, surface, length) for loop in loops]
    first = np.cumsum([0] + [len(p) for p in P[:-1]])
    E = np.concatenate([f + np.stack([np.arange(len(p)), np.roll(np.arange(len(p)), -1)], axis=1)
                        for f, p in zip(first, P)])
    holes = np.array([p.mean(axis=0) for p in P[1:]]).reshape(-1, 2)
    flags = "pq30YQ" + (f"a{max_area:.17f}" if max_area else "")
    V2, F2, *_ = igl.triangle.triangulate(np.concatenate(P), E, holes, flags=flags)
    d1, d2 = V2[F2[:, 1]] - V2[F2[:, 0]], V2[F2[:, 2]] - V2[F2[:, 0]]
    area = 0.5 * (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
    return V2, np.where((area < 0)[:, None], F2[:, ::-1], F2), float(np.abs(area).sum())


def _weld(V, F, tol=1e-9):
    """Merge vertices closer than ``tol`` (a periodic domain's seam); drop unreferenced ones."""
    pairs = scipy.spatial.cKDTree(V).query_pairs(tol, output_type="ndarray")
    target = np.arange(len(V))
    target[pairs.max(axis=1)] = pairs.min(axis=1)
    used, F = np.unique(target[F], return_inverse=True)
    return V[used], F.reshape(-1, 3)


def _checked(V, F, name, n_loops):
    """Validate an open mesh and its designed number of boundary loops."""
    validate_mesh(V, F, name, allow_boundary=True)
    if len(boundary_loops(F)) != n_loops:
        raise ValueError(f"{name}: {len(boundary_loops(F))} boundary loops, designed {n_loops}")
    return V, F


def open_patch(surface, loops, n_faces, name="patch", n_loops=1):
    """Near-equilateral mesh of a parametric surface over a 2-D domain, rim included.

    The rim is sampled at the target edge length on the surface (the length
    that tiles its area with ``n_faces`` equilateral triangles), the domain
    meshed by Triangle without points added on the rim, mapped by ``surface``,
    seams welded (a periodic domain: its two sides map to the same points),
    remeshed (:func:`nmr_lite.data.shapes.remesh` keeps the rim vertices) and every
    vertex moved back onto the smooth surface through its parameters.

    Parameters
    ----------
    surface : callable
        ``(n, 2) float64 -> (n, 3) float64``; counter-clockwise parameter
        triangles map to the side the faces are to face.
    loops : list of list of callable
        The domain's boundary, outer loop first, then convex holes: each loop
        a list of pieces ``t in [0, 1] -> (m, 2)`` (a polygon's sides from
        corner to corner, or one closed curve).
    n_faces : int
    name : str
    n_loops : int
        Boundary loops of the surface (a seam joins parameter loops).

    Returns
    -------
    V : (nV, 3) float64 array
    F : (nF, 3) int64 array
        Edge-manifold, consistently oriented, ``n_loops`` boundary loops.

    Raises
    ------
    ValueError
        If the mesh has another number of boundary loops (MeshError if it is not valid).

    The open families and test shapes are made with it.

    Examples
    --------
    >>> V, F = open_patch(lambda Q: np.c_[Q, 0.1 * Q[:, 0] ** 2], [_polygon([(0, 0), (1, 0), (1, 1), (0, 1)])], 200)
    >>> 150 < len(F) < 250, len(boundary_loops(F))
    (True, 1)
    """
    t = np.linspace(0.0, 1.0, 257)
    rim = sum(np.linalg.norm(np.diff(surface(piece(t)), axis=0), axis=1).sum() for loop in loops for piece in loop)
    _, _, area2 = _triangulate(surface, loops, rim / 300)
    V2, F2, _ = _triangulate(surface, loops, rim / 300, area2 / 2000)
    area3 = trimesh.Trimesh(surface(V2), F2, process=False).area
    length = np.sqrt(4.0 * area3 / (np.sqrt(3.0) * n_faces))
    V2, F2, _ = _triangulate(surface, loops, length, area2 / area3 * np.sqrt(3.0) / 4.0 * length**2)
    Vb, Fb = _weld(surface(V2), F2)
    V, F = remesh(Vb, Fb, n_faces)
    _, face, closest = igl.point_mesh_squared_distance(V, Vb, Fb)
    corners = V2[F2[face]]  # each point's parameters from its base face's corners (a seam has two)
    b = igl.barycentric_coordinates(closest, *(Vb[Fb[face, k]] for k in range(3)))
    return _checked(surface(np.einsum("nk,nkd->nd", b, corners)), F, name, n_loops)


def _polygon(corners):
    """A polygon's sides as loop pieces."""
    c = np.asarray(corners, dtype=np.float64)
    return [lambda t, a=a, b=b: a + t[:, None] * (b - a) for a, b in zip(c, np.roll(c, -1, axis=0))]


def _ellipse(centre, radii):
    """An ellipse as a loop of one piece."""
    return [lambda t: np.asarray(centre) + np.asarray(radii) * np.c_[np.cos(2 * np.pi * t), np.sin(2 * np.pi * t)]]


def _waves(rng, dim, count, low, high, amplitude, *, ridged=False):
    """Seeded noise ``(n, dim) -> (n,)``: plane waves of frequencies ``low``-``high``, amplitude falling as 1/frequency.

    Ridged waves are ``1 - |sin|``: a crease along every crest.
    """
    k = rng.standard_normal((count, dim))
    k *= (rng.uniform(low, high, count) / np.linalg.norm(k, axis=1))[:, None]
    phase = rng.uniform(0.0, 2.0 * np.pi, count)
    amp = amplitude * low / np.linalg.norm(k, axis=1) / np.sqrt(count)
    wave = (lambda x: 1.0 - np.abs(np.sin(x))) if ridged else np.sin
    return lambda P: wave(P @ k.T + phase) @ amp


def _sphere(Q):
    """The unit sphere over the disc of polar angles: ``(x, y) -> `` the point ``|(x, y)|`` radians from +z."""
    rho = np.hypot(Q[:, 0], Q[:, 1])
    return np.c_[np.sinc(rho / np.pi)[:, None] * Q, np.cos(rho)]


def _tube(centre, radius, n_faces, name):
    """An open tube (two rims) about a centreline that never runs along z.

    ``centre``: (m, 3) dense samples of the centreline; ``radius``: arc length
    -> radius. The domain is the rectangle (mean circumference) x (length),
    its two long sides welded into a seam.
    """
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(centre, axis=0), axis=1))])
    T = np.gradient(centre, s, axis=0)
    T /= np.linalg.norm(T, axis=1, keepdims=True)
    N = np.array([0.0, 0.0, 1.0]) - T[:, 2:] * T
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    frames = np.stack([centre, N, np.cross(T, N)])  # B = T x N: counter-clockwise (u, v) faces outwards
    C = 2.0 * np.pi * radius(s).mean()

    def surface(Q):
        c, n, b = (np.stack([np.interp(Q[:, 1], s, A[:, k]) for k in range(3)], axis=1) for A in frames)
        theta = 2.0 * np.pi * Q[:, :1] / C
        return c + radius(Q[:, 1])[:, None] * (np.cos(theta) * n + np.sin(theta) * b)
    return open_patch(surface, [_polygon([(0, 0), (C, 0), (C, s[-1]), (0, s[-1])])], n_faces, name, 2)

