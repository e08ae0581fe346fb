"""Open surfaces: meshing a parametric patch with its rim, open training families, open test shapes.

:func:`open_patch` meshes a parametric surface over a 2-D domain with its rim
sampled at the edge length, which remeshing keeps, and every vertex back on
the smooth surface. On it are built :data:`OPEN_FAMILIES` to train
``NMR(boundary=True)`` on (:func:`open_fish`, :func:`shell`, :func:`tube`,
:func:`heightfield`) and :data:`OPEN_TEST_SHAPES` (:func:`open_test_shape`),
unseen shapes of other kinds to test on (a bumpy hemisphere, a ridged terrain,
a pinched cylinder, a folded cloth, a mask with eye holes).
"""

import functools

import igl
import igl.triangle
import numpy as np
import scipy.sparse.csgraph
import scipy.spatial
import trimesh

from nmr_lite.nmr.connectivity import half_edge_twins
from nmr_lite.mesh.checks import boundary_loops, validate_mesh
from nmr_lite.data.shapes import fish, remesh, rotate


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


def _waves(rng, dim, count, low, high, amplitude, ridged=False):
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


def open_fish(seed=0, n_faces=20000, spacing=0.011):
    """Open training shape: the fish with its head cut off by a seeded plane (one boundary loop).

    The plane ``x . n = d`` has ``d`` in 0.55-0.85 (behind the eyes to the
    mouth; no fin reaches it) and ``n`` the x axis tilted up to 15 degrees
    about y and z. Faces of the closed fish (:func:`nmr_lite.data.shapes.fish`)
    beyond it are removed; faces with two rim edges and faces at pinched
    rim vertices are trimmed until the rim is one simple loop; its vertices
    are smoothed along it onto the plane and the fish's surface, and the
    piece remeshed (rim kept).

    Parameters
    ----------
    seed : int
    n_faces : int
    spacing : float
        Marching-cubes grid step of the closed fish.

    Returns
    -------
    V : (nV, 3) float64 array
    F : (nF, 3) int64 array
        Edge-manifold, outward oriented, one boundary loop.

    The ``open`` training set of ``nmr-lite make-data`` is made of it.

    Examples
    --------
    >>> V, F = open_fish(0, n_faces=1000, spacing=0.05)  # coarse, for speed
    >>> 800 < len(F) < 1200, len(boundary_loops(F))
    (True, 1)
    """
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.55, 0.85)
    normal = rotate(rotate(np.array([[1.0, 0.0, 0.0]]), 1, rng.uniform(-15, 15)), 2, rng.uniform(-15, 15))[0]
    Vc, Fc = fish(n_faces, spacing)
    F = Fc[(Vc[Fc] @ normal).max(axis=1) < d]
    while True:
        rim = half_edge_twins(F) < 0
        pinched = np.bincount(F.ravel()[rim], minlength=len(Vc)) > 1
        _, label = scipy.sparse.csgraph.connected_components(igl.adjacency_matrix(F), directed=False)
        bad = (rim.reshape(-1, 3).sum(axis=1) > 1) | pinched[F].any(axis=1)
        bad |= label[F[:, 0]] != np.bincount(label[F[:, 0]]).argmax()  # keep the largest piece
        if not bad.any():
            break
        F = F[~bad]
    used, F = np.unique(F, return_inverse=True)
    V, F = Vc[used], F.reshape(-1, 3)
    for loop in boundary_loops(F):
        for _ in range(10):
            R = 0.5 * V[loop] + 0.25 * (np.roll(V[loop], 1, axis=0) + np.roll(V[loop], -1, axis=0))
            V[loop] = igl.point_mesh_squared_distance(R - np.outer(R @ normal - d, normal), Vc, Fc)[2]
    return _checked(*remesh(V, F, n_faces), f"open fish {seed}", 1)


def shell(seed=0, n_faces=20000):
    """Open training shape: a sphere cap or bowl, ellipsoidal, with smooth waves over it (one boundary loop).

    The cap reaches a seeded polar angle of 45-75 degrees (shallow) or
    105-135 (a bowl past its equator; never a hemisphere), the sphere is
    scaled to radii ``(1, a, b)``, ``a, b`` in 0.7-1, and displaced radially
    by twelve seeded waves of frequencies 2-6 (a few percent of the radius).

    Parameters
    ----------
    seed : int
    n_faces : int

    Returns
    -------
    V : (nV, 3) float64 array
    F : (nF, 3) int64 array
        Edge-manifold, facing outwards (convex side), one boundary loop.

    The ``open`` training set of ``nmr-lite make-data`` is made of it.

    Examples
    --------
    >>> V, F = shell(0, n_faces=300)
    >>> 240 < len(F) < 360, len(boundary_loops(F))
    (True, 1)
    """
    rng = np.random.default_rng(seed)
    extent = np.radians(rng.uniform(45, 75) if rng.random() < 0.5 else rng.uniform(105, 135))
    radii = np.r_[1.0, rng.uniform(0.7, 1.0, 2)]
    waves = _waves(rng, 3, 12, 2.0, 6.0, 0.15)

    def surface(Q):
        P = _sphere(Q)
        return P * (1.0 + waves(P))[:, None] * radii
    return open_patch(surface, [_ellipse((0, 0), (extent, extent))], n_faces, f"shell {seed}")


def tube(seed=0, n_faces=20000):
    """Open training shape: a tube bent along a seeded smooth curve, open at both ends (two boundary loops).

    The centreline ``(1.2 t, a sin(f pi t + p), b sin(g pi t + q))``, ``t`` in
    -1..1, has ``a`` in 0.15-0.35, ``b`` up to 0.25 and ``f, g`` in 0.5-1 (it
    bends gently: its radius of curvature stays above 0.3); the tube's radius
    is 0.15-0.25 with a seeded wave of up to 10 percent along it. The rims are
    the circles across the curve's ends.

    Parameters
    ----------
    seed : int
    n_faces : int

    Returns
    -------
    V : (nV, 3) float64 array
    F : (nF, 3) int64 array
        Edge-manifold, facing outwards, two boundary loops.

    The ``open`` training set of ``nmr-lite make-data`` is made of it.

    Examples
    --------
    >>> V, F = tube(0, n_faces=300)
    >>> 240 < len(F) < 360, len(boundary_loops(F))
    (True, 2)
    """
    rng = np.random.default_rng(seed)
    (a, b), (f, g), (p, q) = rng.uniform([0.15, 0.0], [0.35, 0.25]), rng.uniform(0.5, 1.0, 2), rng.uniform(0, 6.3, 2)
    r0, wobble, k, phase = rng.uniform(0.15, 0.25), rng.uniform(0.0, 0.1), rng.uniform(1.0, 3.0), rng.uniform(0, 6.3)
    t = np.linspace(-1.0, 1.0, 2001)
    centre = np.c_[1.2 * t, a * np.sin(f * np.pi * t + p), b * np.sin(g * np.pi * t + q)]
    return _tube(centre, lambda s: r0 * (1.0 + wobble * np.sin(k * s + phase)), n_faces, f"tube {seed}")


def heightfield(seed=0, n_faces=20000):
    """Open training shape: a height field ``z = f(x, y)`` of smooth seeded noise over a rectangle (one loop).

    The rectangle is ``[-1, 1] x [-h, h]``, ``h`` in 0.6-1; ``f`` is ten
    seeded plane waves of frequencies 1.5-6 (heights about 0.1). The rim has
    the rectangle's four corners.

    Parameters
    ----------
    seed : int
    n_faces : int

    Returns
    -------
    V : (nV, 3) float64 array
    F : (nF, 3) int64 array
        Edge-manifold, facing up (+z), one boundary loop.

    The ``open`` training set of ``nmr-lite make-data`` is made of it.

    Examples
    --------
    >>> V, F = heightfield(0, n_faces=300)
    >>> 240 < len(F) < 360, len(boundary_loops(F))
    (True, 1)
    """
    rng = np.random.default_rng(seed)
    h = rng.uniform(0.6, 1.0)
    waves = _waves(rng, 2, 10, 1.5, 6.0, 0.4)
    return open_patch(lambda Q: np.c_[Q, waves(Q)], [_polygon([(-1, -h), (1, -h), (1, h), (-1, h)])], n_faces,
                      f"heightfield {seed}")


OPEN_FAMILIES = {"open_fish": open_fish, "shell": shell, "tube": tube, "heightfield": heightfield}
"""Family name -> function ``(seed, n_faces=...) -> (V, F)`` of open shapes; training only.

Boundary loops: 1, 1, 2, 1. Disjoint from :data:`OPEN_TEST_SHAPES` (see there).
"""


def open_test_shape(name, n_faces=20000):
    """An unseen open test shape of :data:`OPEN_TEST_SHAPES`, of a kind no open family makes.

    * ``bumpy_hemisphere``: the unit hemisphere with twelve round bosses (one
      loop, the equator); shells are ellipsoidal caps short of or past the
      equator with waves over them, never a hemisphere, never bosses.
    * ``terrain``: ridged noise (creased crests) over the unit disc (one
      loop); height fields are smooth noise over rectangles.
    * ``pinched_cylinder``: a straight open cylinder pinched to half its
      radius (two loops); tubes bend and never narrow by more than 10 percent.
    * ``cloth``: a rectangular sheet bent round a cylinder, with regular folds
      deepening downwards (one loop with four corners); no family folds.
    * ``mask``: a face-like shell with a nose, brows, a mouth and two eye
      holes (three loops); no family has a hole.

    Parameters
    ----------
    name : str
    n_faces : int

    Returns
    -------
    V : (nV, 3) float64 array
    F : (nF, 3) int64 array
        Edge-manifold, consistently oriented (outwards or up).

    ``nmr-lite make-data --only open`` writes them to ``test_open/``.

    Examples
    --------
    >>> V, F = open_test_shape("mask", n_faces=400)
    >>> 320 < len(F) < 480, len(boundary_loops(F))
    (True, 3)
    """
    disc, loops = [_ellipse((0, 0), (1, 1))], 1
    if name == "bumpy_hemisphere":
        k = np.arange(12)
        z = 0.1 + 0.8 * (k + 0.5) / 12
        bosses = np.c_[np.sqrt(1 - z**2) * np.cos(2.4 * k), np.sqrt(1 - z**2) * np.sin(2.4 * k), z]
        disc = [_ellipse((0, 0), (np.pi / 2, np.pi / 2))]

        def surface(Q):
            P = _sphere(Q)
            return P * (1.0 + 0.08 * np.exp(-((P[:, None] - bosses) ** 2).sum(-1) / 0.03).sum(1))[:, None]
    elif name == "terrain":
        ridges = _waves(np.random.default_rng(7), 2, 8, 1.5, 4.0, 0.5, ridged=True)

        def surface(Q):
            return np.c_[Q, ridges(Q)]
    elif name == "pinched_cylinder":
        x = np.linspace(-1.0, 1.0, 2001)
        return _tube(np.c_[x, 0 * x, 0 * x], lambda s: 0.4 - 0.2 * np.exp(-((s - 1.1) / 0.15) ** 2), n_faces, name)
    elif name == "cloth":
        disc = [_polygon([(-1.2, -0.7), (1.2, -0.7), (1.2, 0.7), (-1.2, 0.7)])]

        def surface(Q):
            u, v = Q[:, 0], Q[:, 1]
            r = 1.5 + (0.02 + 0.05 * (0.7 - v)) * np.sin(5 * np.pi * u / 1.2) + 0.02 * np.sin(4 * (u + v))
            return np.c_[r * np.sin(u / 1.5), v, r * np.cos(u / 1.5) - 1.5]
    elif name == "mask":
        disc, loops = [_ellipse((0, 0), (0.75, 0.95)), _ellipse((-0.28, 0.2), (0.14, 0.08)),
                       _ellipse((0.28, 0.2), (0.14, 0.08))], 3

        def surface(Q):
            x, y = Q[:, 0], Q[:, 1]
            z = 0.55 * np.sqrt(np.clip(1 - (x / 0.95) ** 2 - (y / 1.2) ** 2, 0, None))
            z += 0.13 * np.exp(-0.5 * (x / 0.07) ** 2 - 0.5 * ((y + 0.1) / 0.18) ** 2)  # nose
            z += 0.04 * np.exp(-0.5 * ((y - 0.36 - 0.1 * x**2) / 0.05) ** 2 - (x / 0.45) ** 2)  # brows
            return np.c_[x, y, z - 0.03 * np.exp(-0.5 * ((y + 0.5) / 0.04) ** 2 - 0.5 * (x / 0.18) ** 2)]  # mouth
    else:
        raise ValueError(f"unknown open test shape {name!r}; choose from {', '.join(OPEN_TEST_SHAPES)}")
    return open_patch(surface, disc, n_faces, name, loops)


OPEN_TEST_SHAPES = {name: functools.partial(open_test_shape, name)
                    for name in ("bumpy_hemisphere", "terrain", "pinched_cylinder", "cloth", "mask")}
"""Shape name -> function ``(n_faces=20000) -> (V, F)``, like :data:`nmr_lite.data.shapes.SHAPES`; never trained on.

Boundary loops: 1, 1, 2, 1, 3.
"""
