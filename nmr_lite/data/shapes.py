"""Procedural closed meshes: the training fish, its poses, and unseen test shapes.

The paper trains on a single fish (Figs. 2 and 11), tests on poses of it
(Fig. 9: near-isometric bends), non-isometric edits (Fig. 10: stretch, bulge)
and shapes of other kinds (Fig. 11). We have no licence to ship those meshes,
so this module makes stand-ins from signed distance functions (SDFs):
primitives joined by smooth unions, surface detail added as displacement,
extracted with marching cubes (``igl.marching_cubes``) and remeshed to
near-equilateral triangles at a target face count (PyMeshLab's isotropic
remeshing). Every function is deterministic and returns a closed,
edge-manifold, outward-oriented ``(V, F)`` that passes
:func:`nmr_lite.mesh.checks.validate_mesh`.

Units: shapes fit in a box of about 2-3 across; normalise before use.
"""

import importlib

import igl
import numpy as np
import scipy.spatial
import trimesh

from nmr_lite.mesh.checks import validate_mesh

# ---------------------------------------------------------------------------
# signed distance primitives, on (n, 3) point arrays (negative inside)


def sd_ellipsoid(P, radii):
    """Approximate signed distance to an axis-aligned ellipsoid at the origin (Quilez's bound).

    Examples
    --------
    >>> sd_ellipsoid(np.array([[2.0, 0, 0], [0.5, 0, 0]]), (1, 1, 1))  # negative inside
    array([ 1. , -0.5])
    """
    r = np.asarray(radii, dtype=np.float64)
    k0 = np.linalg.norm(P / r, axis=1)
    k1 = np.linalg.norm(P / r**2, axis=1)
    return k0 * (k0 - 1.0) / np.maximum(k1, 1e-12)


def sd_box(P, half, rounding=0.0):
    """Signed distance to an axis-aligned box with half extents ``half``, edges rounded by ``rounding``.

    A building block of the procedural shapes.

    Examples
    --------
    >>> sd_box(np.array([[2.0, 0, 0], [0.0, 0, 0]]), (1, 1, 1))
    array([ 1., -1.])
    """
    q = np.abs(P) - (np.asarray(half, dtype=np.float64) - rounding)
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    return outside + np.minimum(q.max(axis=1), 0.0) - rounding


def sd_torus(P, major, minor):
    """Signed distance to a torus around the z axis.

    Examples
    --------
    >>> sd_torus(np.array([[1.0, 0, 0], [0.0, 0, 0]]), major=1.0, minor=0.25)
    array([-0.25,  0.75])
    """
    q = np.stack([np.hypot(P[:, 0], P[:, 1]) - major, P[:, 2]], axis=1)
    return np.linalg.norm(q, axis=1) - minor


def sd_cylinder(P, radius, half_height):
    """Signed distance to a capped cylinder along the z axis.

    Examples
    --------
    >>> sd_cylinder(np.array([[0.0, 0, 0], [0.0, 0, 3]]), radius=1.0, half_height=1.0)
    array([-1.,  2.])
    """
    d = np.stack([np.hypot(P[:, 0], P[:, 1]) - radius, np.abs(P[:, 2]) - half_height], axis=1)
    return np.minimum(d.max(axis=1), 0.0) + np.linalg.norm(np.maximum(d, 0.0), axis=1)


def sd_polygon(Q, polygon):
    """Signed distance from plane points ``Q`` (n, 2) to a simple polygon (m, 2) (even-odd rule).

    A building block of the procedural shapes (the outline of the fish's fins).

    Examples
    --------
    >>> sd_polygon(np.array([[0.5, 0.5], [2.0, 0.5]]), [(0, 0), (1, 0), (1, 1), (0, 1)])
    array([-0.5,  1. ])
    """
    poly = np.asarray(polygon, dtype=np.float64)
    d2 = np.full(len(Q), np.inf)
    inside = np.zeros(len(Q), dtype=bool)
    for a, b in zip(poly, np.roll(poly, -1, axis=0)):
        e, w = b - a, Q - a
        t = np.clip(w @ e / (e @ e), 0.0, 1.0)
        d2 = np.minimum(d2, ((w - t[:, None] * e) ** 2).sum(1))
        crosses = (a[1] > Q[:, 1]) != (b[1] > Q[:, 1])
        x_at = a[0] + (Q[:, 1] - a[1]) * e[0] / np.where(e[1] == 0, 1e-300, e[1])
        inside ^= crosses & (Q[:, 0] < x_at)
    return np.where(inside, -1.0, 1.0) * np.sqrt(d2)


def sd_plate(P, polygon, half_thickness, margin=0.15):
    """A plate of the given outline in the xy plane, ``half_thickness`` either side of z = 0, rounded rim.

    The fish's fins are such plates. Exact only within ``margin`` of the
    plate's bounding box; farther points get ``margin`` (a value that no union
    with blend radius below ``margin / 2`` can tell from the truth), which
    keeps dense grids fast.

    Examples
    --------
    >>> sd_plate(np.array([[0.5, 0.5, 0.0], [5.0, 5.0, 5.0]]), [(0, 0), (1, 0), (1, 1), (0, 1)], 0.1).round(12)
    array([-0.1 ,  0.15])
    """
    poly = np.asarray(polygon, dtype=np.float64)
    near = (np.abs(P[:, 2]) < margin) & np.all((P[:, :2] > poly.min(0) - margin) & (P[:, :2] < poly.max(0) + margin), axis=1)
    out = np.full(len(P), margin)
    Q = P[near]
    d2 = sd_polygon(Q[:, :2], poly) + half_thickness
    q = np.stack([d2, np.abs(Q[:, 2])], axis=1)
    out[near] = np.minimum(q.max(axis=1), 0.0) + np.linalg.norm(np.maximum(q, 0.0), axis=1) - half_thickness
    return np.minimum(out, margin)


def smooth_union(a, b, k):
    """Polynomial smooth minimum of two SDFs with blend radius ``k``.

    Examples
    --------
    >>> smooth_union(np.array([1.0, 0.0]), np.array([1.0, 2.0]), 0.5)  # blended where close, else min(a, b)
    array([0.875, 0.   ])
    """
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return b * (1 - h) + a * h - k * h * (1 - h)


def rotate(P, axis, degrees):
    """Rotate points about the x, y or z axis (0, 1, 2) by ``degrees``.

    Examples
    --------
    >>> rotate(np.array([[1.0, 0, 0]]), 2, 90.0).round(12)  # about z
    array([[0., 1., 0.]])
    """
    t = np.radians(degrees)
    c, s = np.cos(t), np.sin(t)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out = P.copy()
    out[:, i] = c * P[:, i] - s * P[:, j]
    out[:, j] = s * P[:, i] + c * P[:, j]
    return out


# ---------------------------------------------------------------------------
# SDF -> clean mesh


def remesh(V, F, n_faces, iterations=8):
    """Near-equilateral remesh of a closed surface to about ``n_faces`` faces.

    PyMeshLab's isotropic explicit remeshing (splits, collapses, flips,
    tangential smoothing, reprojection onto the input) with the edge length
    that tiles the surface area with ``n_faces`` equilateral triangles.

    Parameters
    ----------
    V : (nV, 3) float array
    F : (nF, 3) int array
    n_faces : int
    iterations : int

    Returns
    -------
    V : (nV', 3) float64 array
    F : (nF', 3) int64 array

    Needs pymeshlab (the ``[data]`` extra).

    Examples
    --------
    >>> from trimesh.creation import icosphere
    >>> V, F = remesh(icosphere(2).vertices, icosphere(2).faces, 200)  # 320 faces to about 200
    >>> V.dtype, F.dtype, 150 < len(F) < 250
    (dtype('float64'), dtype('int64'), True)
    """
    try:  # imported here: only data making needs it (the ``[data]`` extra)
        pymeshlab = importlib.import_module("pymeshlab")
    except ImportError as exc:
        raise ImportError("making the procedural shapes needs pymeshlab: pip install 'nmr_lite[data]'") from exc
    area = trimesh.Trimesh(V, F, process=False).area
    length = np.sqrt(4.0 * area / (np.sqrt(3.0) * n_faces))
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int32)))
    ms.meshing_remove_duplicate_vertices()
    ms.meshing_remove_null_faces()
    ms.meshing_isotropic_explicit_remeshing(iterations=iterations, targetlen=pymeshlab.PureValue(length),
                                            featuredeg=60.0)
    ms.meshing_remove_unreferenced_vertices()
    m = ms.current_mesh()
    return np.asarray(m.vertex_matrix(), dtype=np.float64), np.asarray(m.face_matrix(), dtype=np.int64)


def implicit_mesh(sdf, lower, upper, spacing, n_faces, name="shape"):
    """Mesh the zero level set of an SDF: marching cubes, then :func:`remesh`.

    Parameters
    ----------
    sdf : callable
        ``(n, 3) float64 -> (n,)`` signed distance (negative inside).
    lower, upper : (3,) float
        The sampling box (the shape must lie strictly inside).
    spacing : float
        Grid step of marching cubes.
    n_faces : int
        Face count of the result (approximately).
    name : str
        For error messages.

    Returns
    -------
    V : (nV, 3) float64 array
    F : (nF, 3) int64 array
        Closed, manifold, outward oriented (checked by :func:`validate_mesh`).

    Examples
    --------
    >>> V, F = implicit_mesh(lambda P: np.linalg.norm(P, axis=1) - 1, (-1.3,) * 3, (1.3,) * 3, 0.2, 200)
    >>> 150 < len(F) < 250, bool(np.allclose(np.linalg.norm(V, axis=1), 1.0, atol=0.05))  # a unit sphere
    (True, True)
    """
    lower, upper = np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64)
    n = np.ceil((upper - lower) / spacing).astype(int) + 1
    axes = [lower[k] + spacing * np.arange(n[k]) for k in range(3)]
    # igl wants x fastest: S(x + y nx + z nx ny)
    z, y, x = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    GV = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    S = sdf(GV)
    boundary = (x == axes[0][0]) | (x == axes[0][-1]) | (y == axes[1][0]) | (y == axes[1][-1]) | (z == axes[2][0]) | (z == axes[2][-1])
    if np.any(S[boundary.ravel()] <= 0):
        raise ValueError(f"{name}: the shape touches the sampling box; enlarge it")
    # keep the surface off grid corners, where marching cubes makes zero-area faces
    S = np.where(np.abs(S) < 1e-9 * spacing, 1e-9 * spacing, S)
    V, F, _ = igl.marching_cubes(S, GV, int(n[0]), int(n[1]), int(n[2]), 0.0)
    V, F = remesh(V, F, n_faces)
    if trimesh.Trimesh(V, F, process=False).volume < 0:
        F = F[:, ::-1].copy()
    validate_mesh(V, F, name)
    return V, F


# ---------------------------------------------------------------------------
# the fish (x: tail -> head, y: up, z: left-right; symmetric in z)

TAIL_FIN = [(-0.78, 0.07), (-1.32, 0.52), (-1.18, 0.0), (-1.32, -0.50), (-0.78, -0.07)]
DORSAL_FIN = [(0.28, 0.22), (-0.08, 0.62), (-0.22, 0.52), (-0.52, 0.24)]
ANAL_FIN = [(-0.22, -0.18), (-0.44, -0.40), (-0.62, -0.15)]
PECTORAL_FIN = [(0.0, 0.0), (-0.34, 0.30), (-0.24, 0.02)]


def fish_sdf(P):
    """Signed distance (approximately) to the fish: body, fins, eyes, scales and lateral line.

    Parameters
    ----------
    P : (n, 3) float array

    Returns
    -------
    (n,) float64 array
        Negative inside; :func:`fish` meshes it for the training fish.

    Examples
    --------
    >>> fish_sdf(np.array([[0.3, 0.0, 0.0], [0.0, 3.0, 0.0]])) < 0  # in the body; far above it
    array([ True, False])
    """
    x, y, z = P[:, 0], P[:, 1], P[:, 2]
    # body: an ellipsoid narrowing towards the tail (the caudal peduncle)
    taper = 1.0 - 0.62 * np.clip(-x - 0.05, 0.0, None) ** 1.3
    B = np.stack([x, (y - 0.02 * x) / taper, z / taper], axis=1)
    body = sd_ellipsoid(B, (1.0, 0.36, 0.19)) * taper
    # scales: rows of overlapping rounded bumps over the flank (paper Fig. 2's detail)
    u = x / 0.10
    v = np.arctan2(y, np.abs(z) + 1e-9) * 0.28 / 0.10
    row = np.floor(v)
    su = u + 0.5 * row - np.floor(u + 0.5 * row)
    sv = v - row
    bump = 6.75 * su * (1 - su) ** 2 * np.sin(np.pi * sv)
    flank = np.clip((0.55 - x) / 0.15, 0, 1) * np.clip((x + 0.85) / 0.15, 0, 1)
    body = body - 0.007 * flank * bump
    # lateral line: a shallow groove along each side
    body = body + 0.006 * flank * np.exp(-(((y - 0.03 + 0.03 * x) / 0.012) ** 2)) * (np.abs(z) > 0.02)
    d = body
    d = smooth_union(d, sd_plate(P, TAIL_FIN, 0.016), 0.05)
    d = smooth_union(d, sd_plate(P, DORSAL_FIN, 0.014), 0.04)
    d = smooth_union(d, sd_plate(P, ANAL_FIN, 0.014), 0.04)
    mirrored = np.stack([x, y, np.abs(z)], axis=1)
    pec = rotate(mirrored - np.array([0.42, -0.14, 0.13]), 0, -35.0)  # tilt the fin plane down-outwards
    d = smooth_union(d, sd_plate(pec[:, [0, 2, 1]], PECTORAL_FIN, 0.012), 0.03)
    eye = np.linalg.norm(mirrored - np.array([0.70, 0.08, 0.10]), axis=1) - 0.055
    d = smooth_union(d, eye, 0.02)
    return d


def fish(n_faces=20000, spacing=0.011):
    """The training fish: body with scales and a lateral line, tail, dorsal, anal and pectoral fins, eyes.

    Parameters
    ----------
    n_faces : int
        Approximate face count.
    spacing : float
        Marching-cubes grid step: the fins are about 3 steps thick at the
        default; coarser grids are faster but lose the fins.

    Returns
    -------
    V : (nV, 3) float64 array
    F : (nF, 3) int64 array

    ``data_small/fish_fine.ply`` is ``fish(140000, spacing=0.0045)``
    (131,196 faces); the posed fish of ``data_small/poses`` is ``fish(20000)``.

    Examples
    --------
    >>> V, F = fish(n_faces=2000, spacing=0.04)  # a coarse grid: fast, but the thin fins come apart
    >>> V.dtype, F.dtype, 1800 < len(F) < 2200
    (dtype('float64'), dtype('int64'), True)
    """
    return implicit_mesh(fish_sdf, (-1.45, -0.62, -0.5), (1.08, 0.72, 0.5), spacing, n_faces, "fish")


# ---------------------------------------------------------------------------
# poses (near-isometric) and non-isometric edits of the fish, as maps of points


def bend(V, angle):
    """Bend the fish sideways along its body, as when swimming (near-isometric, paper Fig. 9).

    The body axis (x) is mapped onto a planar curve in the xz plane whose
    curvature grows towards the tail and whose total turning is ``angle``
    (degrees); every cross-section stays rigid and perpendicular to the curve,
    so lengths along the axis are kept exactly.

    Parameters
    ----------
    V : (nV, 3) float array
    angle : float
        Total turning in degrees (sign: direction).

    Returns
    -------
    (nV, 3) float64 array

    The poses ``fish_bend_left`` and ``fish_bend_right`` of :data:`POSES`.

    Examples
    --------
    >>> bend(np.array([[0.5, 0.1, 0.1], [-1.0, 0.1, 0.1]]), 50.0).round(3)  # the head stays, the tail swings
    array([[ 0.5  ,  0.1  ,  0.1  ],
           [-0.85 ,  0.1  ,  0.355]])
    """
    V = np.asarray(V, dtype=np.float64)
    head = 0.4
    s = np.linspace(V[:, 0].min() - 1e-9, head, 2048)  # arc length from the tail end
    weight = (head - s) ** 2  # curvature profile: zero at the head, largest at the tail
    kappa = weight / np.trapezoid(weight, s) * np.radians(angle)
    theta = np.concatenate([[0.0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * np.diff(s))])
    theta = theta - theta[-1]  # the head part (x >= head) stays put
    cx = np.concatenate([[0.0], np.cumsum(0.5 * (np.cos(theta[1:]) + np.cos(theta[:-1])) * np.diff(s))])
    cz = np.concatenate([[0.0], np.cumsum(0.5 * (np.sin(theta[1:]) + np.sin(theta[:-1])) * np.diff(s))])
    cx, cz = cx - cx[-1] + head, cz - cz[-1]
    x = V[:, 0]
    tail = x < head
    th = np.interp(x, s, theta)
    px, pz = np.interp(x, s, cx), np.interp(x, s, cz)
    out = V.copy()
    out[tail, 0] = px[tail] - np.sin(th[tail]) * V[tail, 2]
    out[tail, 2] = pz[tail] + np.cos(th[tail]) * V[tail, 2]
    return out


def stretch(V, factors):
    """Scale each axis by its factor: a non-isometric edit (paper Fig. 10; the pose ``fish_stretch``).

    Examples
    --------
    >>> stretch(np.array([[1.0, 1.0, 1.0]]), (1.35, 0.8, 1.0))
    array([[1.35, 0.8 , 1.  ]])
    """
    return np.asarray(V, dtype=np.float64) * np.asarray(factors, dtype=np.float64)


def bulge(V, amount, centre=0.0, width=0.35):
    """Inflate the cross-sections around ``x = centre`` by up to ``1 + amount`` (non-isometric, Fig. 10).

    The edit ``fish_bulge`` of :data:`POSES`.

    Examples
    --------
    >>> bulge(np.array([[0.0, 1.0, 1.0], [3.0, 1.0, 1.0]]), 0.5).round(6)  # full at x = centre, none far away
    array([[0. , 1.5, 1.5],
           [3. , 1. , 1. ]])
    """
    V = np.asarray(V, dtype=np.float64)
    g = 1.0 + amount * np.exp(-(((V[:, 0] - centre) / width) ** 2))
    return np.stack([V[:, 0], V[:, 1] * g, V[:, 2] * g], axis=1)


POSES = {
    "fish_bend_left": lambda V: bend(V, 50.0),
    "fish_bend_right": lambda V: bend(V, -80.0),
    "fish_stretch": lambda V: stretch(V, (1.35, 0.8, 1.0)),
    "fish_bulge": lambda V: bulge(V, 0.45),
}
"""Fish poses and edits: name -> map of vertex positions (applied to a fine and a coarse fish alike)."""


# ---------------------------------------------------------------------------
# unseen test shapes: each takes ``n_faces`` (approximate face count) and, for
# the implicit ones, ``spacing`` (the marching-cubes grid step), and returns
# ``(V, F)`` as :func:`fish` does


def blob(n_faces=20000, spacing=0.02):
    """Smooth organic shape: a bunny-like blobby union of ellipsoids (body, head, ears, tail).

    An unseen test shape (:data:`TEST_SHAPES`): the benchmark scores it in ``data_small/test``.

    Examples
    --------
    >>> V, F = blob(n_faces=500, spacing=0.1)  # coarse, for speed
    >>> V.dtype, F.dtype, 400 < len(F) < 600
    (dtype('float64'), dtype('int64'), True)
    """
    def sdf(P):
        d = sd_ellipsoid(P - [0.0, 0.0, 0.0], (0.75, 0.55, 0.5))
        d = smooth_union(d, sd_ellipsoid(P - [0.65, 0.45, 0.0], (0.38, 0.33, 0.3)), 0.2)
        for side in (-1, 1):
            ear = rotate(P - [0.62, 0.95, 0.13 * side], 2, 15.0)
            d = smooth_union(d, sd_ellipsoid(ear, (0.09, 0.35, 0.06)), 0.08)
            d = smooth_union(d, sd_ellipsoid(P - [0.3, -0.45, 0.3 * side], (0.35, 0.16, 0.15)), 0.12)
        return smooth_union(d, np.linalg.norm(P - [-0.78, 0.1, 0.0], axis=1) - 0.16, 0.1)
    return implicit_mesh(sdf, (-1.05, -0.72, -0.62), (1.1, 1.38, 0.62), spacing, n_faces, "blob")


def gear(n_faces=20000, spacing=0.015, teeth=14):
    """Sharp mechanical part: a spur gear with an axle hole and a keyway (genus 1).

    An unseen test shape (:data:`TEST_SHAPES`): the benchmark scores it in ``data_small/test``.

    Examples
    --------
    >>> V, F = gear(n_faces=1000, spacing=0.05)  # coarse, for speed
    >>> V.dtype, F.dtype, 800 < len(F) < 1200
    (dtype('float64'), dtype('int64'), True)
    """
    def sdf(P):
        r = np.hypot(P[:, 0], P[:, 1])
        phase = np.arctan2(P[:, 1], P[:, 0]) * teeth / (2 * np.pi)
        tooth = np.abs(phase - np.round(phase))  # 0 at a tooth's centre, 0.5 between teeth
        side = (tooth - 0.22) * 2 * np.pi * r / teeth  # signed arc distance to the tooth's flank
        profile = np.minimum(r - 0.82, np.maximum(r - 1.0, side))  # root disk union teeth
        d = np.maximum(profile, np.abs(P[:, 2]) - 0.18)
        keyway = np.maximum(np.abs(P[:, 1]) - 0.06, np.maximum(P[:, 0] - 0.32, -P[:, 0]))
        return np.maximum(d, -np.minimum(r - 0.25, keyway))
    return implicit_mesh(sdf, (-1.08, -1.08, -0.26), (1.08, 1.08, 0.26), spacing, n_faces, "gear")


def mug(n_faces=20000, spacing=0.012):
    """Thin parts: a thin-walled mug with a thin handle (genus 1).

    An unseen test shape (:data:`TEST_SHAPES`): the benchmark scores it in ``data_small/test``.

    Examples
    --------
    >>> V, F = mug(n_faces=1000, spacing=0.04)  # coarse, for speed
    >>> V.dtype, F.dtype, 800 < len(F) < 1200
    (dtype('float64'), dtype('int64'), True)
    """
    def sdf(P):
        outer = sd_cylinder(P, 0.5, 0.6)
        inner = sd_cylinder(P - [0.0, 0.0, 0.12], 0.44, 0.6)
        cup = np.maximum(outer, -inner)
        handle = sd_torus(rotate(P - [0.55, 0.0, 0.0], 0, 90.0), 0.28, 0.045)
        handle = np.maximum(handle, 0.47 - P[:, 0])
        return smooth_union(cup, handle, 0.03)
    return implicit_mesh(sdf, (-0.6, -0.6, -0.7), (0.95, 0.6, 0.7), spacing, n_faces, "mug")


def pretzel(n_faces=20000, spacing=0.015):
    """High genus: three smoothly joined tori in a row (genus 3).

    An unseen test shape (:data:`TEST_SHAPES`): the benchmark scores it in ``data_small/test``.

    Examples
    --------
    >>> V, F = pretzel(n_faces=800, spacing=0.06)  # coarse, for speed
    >>> V.dtype, F.dtype, 600 < len(F) < 1000
    (dtype('float64'), dtype('int64'), True)
    """
    def sdf(P):
        d = sd_torus(P - [-0.8, 0.0, 0.0], 0.45, 0.14)
        for cx in (0.0, 0.8):
            d = smooth_union(d, sd_torus(P - [cx, 0.0, 0.0], 0.45, 0.14), 0.06)
        return d
    return implicit_mesh(sdf, (-1.5, -0.72, -0.25), (1.5, 0.72, 0.25), spacing, n_faces, "pretzel")


def torus_knot(n_faces=20000, spacing=0.016, p=2, q=3, tube=0.17):
    """High genus curve: a tube around a (p, q) torus knot (trefoil by default; genus 1, knotted).

    An unseen test shape (:data:`TEST_SHAPES`): the benchmark scores it in ``data_small/test``.

    Examples
    --------
    >>> V, F = torus_knot(n_faces=800, spacing=0.08)  # coarse, for speed
    >>> V.dtype, F.dtype, 600 < len(F) < 1000
    (dtype('float64'), dtype('int64'), True)
    """
    t = np.linspace(0, 2 * np.pi, 4000, endpoint=False)
    r = 0.7 + 0.3 * np.cos(q * t)
    curve = np.stack([r * np.cos(p * t), r * np.sin(p * t), 0.3 * np.sin(q * t)], axis=1)
    tree = scipy.spatial.cKDTree(curve)

    def sdf(P):
        return tree.query(P)[0] - tube
    return implicit_mesh(sdf, (-1.25, -1.25, -0.55), (1.25, 1.25, 0.55), spacing, n_faces, "torus_knot")


def rock(n_faces=20000, subdivisions=6, seed=3):
    """A rock: an icosphere displaced by seeded multi-octave smooth noise.

    An unseen test shape (:data:`TEST_SHAPES`): the benchmark scores it in ``data_small/test``.

    Examples
    --------
    >>> V, F = rock(n_faces=500, subdivisions=2)  # coarse, for speed
    >>> V.dtype, F.dtype, 400 < len(F) < 600
    (dtype('float64'), dtype('int64'), True)
    """
    rng = np.random.default_rng(seed)
    sphere = trimesh.creation.icosphere(subdivisions)
    V, F = np.asarray(sphere.vertices), np.asarray(sphere.faces, dtype=np.int64)
    h = np.zeros(len(V))
    for octave in range(5):
        freq, amp = 1.5 * 2**octave, 0.18 / 1.9**octave
        for _ in range(6):
            direction = rng.standard_normal(3)
            h += amp / 6 * np.sin(freq * V @ (direction / np.linalg.norm(direction)) + rng.uniform(0, 2 * np.pi)) * 2.4
    V = V * (1.0 + h)[:, None] * np.array([1.0, 0.8, 0.7])
    V, F = remesh(V, F, n_faces)
    validate_mesh(V, F, "rock")
    return V, F


def bracket(n_faces=20000, spacing=0.015):
    """Mechanical part with holes: an L-bracket with two bolt holes and a rib (genus 3).

    An unseen test shape (:data:`TEST_SHAPES`): the benchmark scores it in ``data_small/test``.

    Examples
    --------
    >>> V, F = bracket(n_faces=1000, spacing=0.05)  # coarse, for speed
    >>> V.dtype, F.dtype, 800 < len(F) < 1200
    (dtype('float64'), dtype('int64'), True)
    """
    def sdf(P):
        base = sd_box(P - [0.0, 0.0, 0.0], (0.9, 0.5, 0.1), 0.03)
        wall = sd_box(P - [-0.8, 0.0, 0.5], (0.1, 0.5, 0.5), 0.03)
        rib = sd_box(rotate(P - [-0.55, 0.0, 0.25], 1, 45.0), (0.3, 0.05, 0.05), 0.01)
        d = smooth_union(smooth_union(base, wall, 0.06), rib, 0.04)
        for hx in (0.2, 0.6):
            d = np.maximum(d, -sd_cylinder(P - [hx, 0.0, 0.0], 0.14, 0.3))
        return np.maximum(d, -sd_cylinder(rotate(P - [-0.8, 0.0, 0.6], 1, 90.0), 0.16, 0.3))
    return implicit_mesh(sdf, (-1.0, -0.6, -0.2), (1.0, 0.6, 1.1), spacing, n_faces, "bracket")


SHAPES = {
    "fish": fish,
    "blob": blob,
    "gear": gear,
    "mug": mug,
    "pretzel": pretzel,
    "torus_knot": torus_knot,
    "rock": rock,
    "bracket": bracket,
}
"""Shape name -> function ``(n_faces=...) -> (V, F)``; every one except the fish is unseen in training."""

TEST_SHAPES = [name for name in SHAPES if name != "fish"]
