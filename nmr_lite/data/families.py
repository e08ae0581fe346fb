"""Procedural closed training families: mechanical parts and organic shapes.

The paper's Sec. 5.4 (Figs. 13, 14): a network trained on one shape learns
that shape's *style*, and one trained on diverse shapes learns where to keep a
crease sharp and where to smooth. :mod:`nmr_lite.data.shapes` makes the fish and the
seven unseen test shapes; this module makes shapes of other kinds to train on,
each a seeded, parametric signed distance function meshed like the test
shapes (:func:`nmr_lite.data.shapes.implicit_mesh`: marching cubes, then isotropic
remeshing that keeps edges sharper than 60 degrees).

* :func:`part`: a block with a boss, chamfer planes at random angles (creases
  of dihedral angles between about 20 and 70 degrees besides the block's 90),
  some edges filleted at a random radius, through holes and a slot.
* :func:`vase`: a solid of revolution with a wavy profile and ribs.
* :func:`worm`: a tube of varying radius along a random smooth curve, with a head.

They are disjoint from the test shapes by construction: no teeth (gear), no
hollow cup or handle (mug), no two plates at a right angle (bracket), no
tori or knots (pretzel, torus knot), no noise-displaced sphere (rock), no
ellipsoid creature with ears (blob).

Meshes with boundary are :mod:`nmr_lite.data.open_families`.
"""


import numpy as np
import scipy.sparse.csgraph
import scipy.spatial

from nmr_lite.data.shapes import implicit_mesh, rotate, sd_box, sd_cylinder, smooth_union


def _axis_cylinder(P, centre, axis, radius, half_height):
    """A capped cylinder along the x, y or z axis (0, 1, 2) through ``centre``."""
    Q = np.asarray(P, dtype=np.float64) - centre
    Q = Q[:, [(axis + 1) % 3, (axis + 2) % 3, axis]]  # the axis becomes z
    return sd_cylinder(Q, radius, half_height)


def part_sdf(seed):
    """The signed distance function of mechanical part number ``seed`` (see :func:`part`).

    Parameters
    ----------
    seed : int

    Returns
    -------
    callable
        ``(n, 3) float64 -> (n,)`` (negative inside; exact for the block,
        a bound near the cuts), defined in the box ``(-1.2, 1.2)^3``.

    Examples
    --------
    >>> sdf = part_sdf(0)
    >>> grid = np.stack(np.meshgrid(*[np.linspace(-1.2, 1.2, 25)] * 3), axis=-1).reshape(-1, 3)
    >>> inside = sdf(grid) < 0  # the part fills some of its box, and the box's corner is outside
    >>> bool(0 < inside.mean() < 0.5), bool(sdf(np.full((1, 3), 1.19))[0] > 0)
    (True, True)
    """
    rng = np.random.default_rng(seed)
    half = rng.uniform([0.65, 0.4, 0.18], [0.95, 0.7, 0.35])
    fillet = rng.choice([0.0, rng.uniform(0.03, 0.1)])  # the block's edges: sharp or filleted
    boss_round = rng.choice([0.0, rng.uniform(0.02, 0.06)])  # the boss meets the block sharply or blended
    boss_cylinder = rng.random() < 0.5
    boss_centre = np.array([rng.uniform(-0.4, 0.4) * half[0], rng.uniform(-0.3, 0.3) * half[1], half[2]])
    boss_size = rng.uniform([0.15, 0.15, 0.12], [0.35, 0.3, 0.3])
    # chamfer planes: normals tilted from an axis by 20-70 degrees, each cutting one corner or edge
    chamfers = []
    for _ in range(rng.integers(1, 4)):
        axis = rng.integers(0, 3)
        n = np.zeros(3)
        n[axis] = 1.0
        other = (axis + rng.integers(1, 3)) % 3
        tilt = np.radians(rng.uniform(20, 70))
        n = np.cos(tilt) * n * rng.choice([-1, 1]) + np.sin(tilt) * np.eye(3)[other] * rng.choice([-1, 1])
        reach = np.abs(n) @ half  # the block's support in direction n
        chamfers.append((n, reach * rng.uniform(0.75, 0.92)))
    holes = []
    for _ in range(rng.integers(1, 4)):
        axis = rng.choice([0, 1, 2], p=[0.2, 0.2, 0.6])
        centre = rng.uniform(-0.5, 0.5, 3) * half
        centre[axis] = 0.0
        across = np.delete(half, axis).min()  # keep the walls around a hole thick
        holes.append((centre, axis, rng.uniform(0.15, 0.3) * across))
    slot_centre = np.array([rng.uniform(-0.5, 0.5) * half[0], rng.uniform(-0.5, 0.5) * half[1], 0.0])
    slot = (slot_centre, np.array([rng.uniform(0.12, 0.3), rng.uniform(0.04, 0.08), 1.0]), rng.uniform(0, 180))
    has_slot = rng.random() < 0.6

    def sdf(P):
        d = sd_box(P, half, fillet)
        if boss_cylinder:
            boss = _axis_cylinder(P, boss_centre, 2, boss_size[0], boss_size[2])
        else:
            boss = sd_box(P - boss_centre, boss_size, 0.0)
        d = smooth_union(d, boss, boss_round) if boss_round > 0 else np.minimum(d, boss)
        for n, offset in chamfers:
            d = np.maximum(d, P @ n - offset)
        for centre, axis, radius in holes:
            d = np.maximum(d, -_axis_cylinder(P, centre, axis, radius, 2.0))
        if has_slot:
            centre, slot_half, angle = slot
            d = np.maximum(d, -sd_box(rotate(P - centre, 2, angle), slot_half, slot_half[1] * 0.999))
        return d
    return sdf


def part(seed=0, n_faces=20000, spacing=0.012):
    """Mechanical part number ``seed``: a block with a boss, chamfers, holes and a slot.

    Every choice is drawn from ``numpy.random.default_rng(seed)``: the
    block's half extents (0.65-0.95, 0.4-0.7, 0.18-0.35), its edges sharp or
    filleted (radius 0.03-0.1), a cylindrical or box boss on top joined
    sharply or blended, one to three chamfer planes tilted 20-70 degrees
    from an axis, one to three through holes (radius 0.15-0.3 of the
    block's thinner side across them, mostly vertical) and, more often than not, a rounded slot.

    Parameters
    ----------
    seed : int
    n_faces : int
        Face count of the result (approximately).
    spacing : float
        Marching-cubes grid step: creases are resolved to about this size.

    Returns
    -------
    V : (nV, 3) float64 array
    F : (nF, 3) int64 array
        Closed, edge-manifold, outward oriented.

    Part 0 is the training shape of ``nmr-part``.

    Examples
    --------
    >>> V, F = part(0, n_faces=1000, spacing=0.05)  # coarse, for speed
    >>> V.dtype, F.dtype, 800 < len(F) < 1200
    (dtype('float64'), dtype('int64'), True)
    """
    return implicit_mesh(part_sdf(seed), (-1.2,) * 3, (1.2,) * 3, spacing, n_faces, f"part {seed}")


def vase(seed=0, n_faces=20000, spacing=0.012):
    """Organic shape: a solid of revolution about y with a wavy profile and soft ribs.

    The radius ``r(y) = r0 + a1 sin(f1 y + p1) + a2 sin(f2 y + p2)`` with
    seeded amplitudes and frequencies, ``k`` ribs of seeded depth around it,
    and caps blended into the sides (no sharp rim: an organic style).

    Parameters
    ----------
    seed : int
    n_faces : int
    spacing : float

    Returns
    -------
    V : (nV, 3) float64 array
    F : (nF, 3) int64 array

    ``nmr-mix`` trains on its pairs.

    Examples
    --------
    >>> V, F = vase(0, n_faces=1000, spacing=0.05)
    >>> 800 < len(F) < 1200
    True
    """
    rng = np.random.default_rng(seed)
    height, r0 = rng.uniform(0.8, 1.0), rng.uniform(0.35, 0.45)
    a, f, p = rng.uniform(0.03, 0.1, 2), rng.uniform(2.0, 5.0, 2), rng.uniform(0, 2 * np.pi, 2)
    ribs, rib_depth = int(rng.integers(5, 12)), rng.uniform(0.01, 0.03)

    def sdf(P):
        y, rho = P[:, 1], np.hypot(P[:, 0], P[:, 2])
        r = r0 + a[0] * np.sin(f[0] * y + p[0]) + a[1] * np.sin(f[1] * y + p[1])
        slope = a[0] * f[0] * np.cos(f[0] * y + p[0]) + a[1] * f[1] * np.cos(f[1] * y + p[1])
        r = r + rib_depth * np.cos(ribs * np.arctan2(P[:, 2], P[:, 0]))
        side = (rho - r) / np.sqrt(1.0 + slope**2)  # a distance bound despite the slope
        return -smooth_union(-side, -(np.abs(y) - height), 0.12)  # smooth intersection: rounded caps
    return implicit_mesh(sdf, (-0.85, -1.1, -0.85), (0.85, 1.1, 0.85), spacing, n_faces, f"vase {seed}")


def worm(seed=0, n_faces=20000, spacing=0.012):
    """Organic shape: a tube of varying radius along a random smooth space curve, with a head.

    The curve is a sum of three seeded sinusoids per coordinate (about 2.4
    long), the radius varies along it between about 0.12 and 0.23 with a
    seeded wave, and the head is an ellipsoid blended at one end. The
    distance is to the nearest curve point, so where the curve passes close
    to itself the tube folds into a crease (worm 1 has one such fold).

    Parameters
    ----------
    seed : int
    n_faces : int
    spacing : float

    Returns
    -------
    V : (nV, 3) float64 array
    F : (nF, 3) int64 array

    ``nmr-mix`` trains on its pairs.

    Examples
    --------
    >>> V, F = worm(0, n_faces=1000, spacing=0.05)
    >>> 800 < len(F) < 1200
    True
    """
    rng = np.random.default_rng(seed)
    t = np.linspace(-1.0, 1.0, 3000)
    curve = np.stack([1.2 * t, np.zeros_like(t), np.zeros_like(t)], axis=1)
    for k in range(3):
        amp, freq, phase = rng.uniform(0.05, 0.2, 3) / (k + 1), rng.uniform(1.0, 3.0), rng.uniform(0, 2 * np.pi, 3)
        curve[:, 1:] += amp[1:] * np.sin(freq * np.pi * t[:, None] + phase[1:])
    radius = 0.19 + 0.04 * np.sin(rng.uniform(2, 5) * np.pi * t + rng.uniform(0, 2 * np.pi)) - 0.03 * t**2
    tree = scipy.spatial.cKDTree(curve)
    head = curve[-1] + np.array([0.05, 0.0, 0.0])
    head_radii = rng.uniform([0.25, 0.2, 0.18], [0.32, 0.26, 0.24])

    def sdf(P):
        dist, nearest = tree.query(P, workers=1)
        body = dist - radius[nearest]
        Q = (P - head) / head_radii
        return smooth_union(body, (np.linalg.norm(Q, axis=1) - 1.0) * head_radii.min(), 0.08)
    return implicit_mesh(sdf, (-1.5, -0.8, -0.8), (1.7, 0.8, 0.8), spacing, n_faces, f"worm {seed}")


FAMILIES = {"part": part, "vase": vase, "worm": worm}
"""Family name -> function ``(seed, n_faces=..., spacing=...) -> (V, F)``; training only."""
