"""Open training families: seeded shapes with boundary to train ``NMR(boundary=True)`` on.

Each family of :data:`OPEN_FAMILIES` takes ``(seed=0, n_faces=20000)`` and returns ``(V, F)``: float64
vertices and about ``n_faces`` near-equilateral int64 faces, edge-manifold, consistently oriented, with
its designed boundary loops; it raises ValueError or MeshError if the mesh comes out otherwise
(:func:`nmr_lite.data.open_surfaces.open_patch`). ``nmr-lite make-data``'s ``open`` sets are made of
them. The closed families are :mod:`nmr_lite.data.families`.
"""

import igl
import numpy as np
import scipy.sparse.csgraph

from nmr_lite.nmr.connectivity import half_edge_twins
from nmr_lite.mesh.checks import boundary_loops
from nmr_lite.data.open_surfaces import _checked, _ellipse, _polygon, _sphere, _tube, _waves, open_patch
from nmr_lite.data.shapes import fish, remesh, rotate


def open_fish(seed=0, n_faces=20000, spacing=0.011):
    """Open training shape: the fish with its head cut off by a seeded plane (one boundary loop).

    The plane ``x . n = d`` has ``d`` in 0.55-0.85 and ``n`` the x axis tilted up to 15 degrees about
    y and z; the rim is trimmed to one simple loop and smoothed onto the plane and the closed fish
    (:func:`nmr_lite.data.shapes.fish`, grid step ``spacing``), the piece remeshed; outward oriented.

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

    The cap reaches a polar angle of 45-75 or 105-135 degrees (never a hemisphere), the sphere is
    scaled to radii ``(1, a, b)``, ``a, b`` in 0.7-1, and displaced radially by twelve waves of
    frequencies 2-6; the faces face outwards (the convex side).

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

    The centreline ``(1.2 t, a sin(f pi t + p), b sin(g pi t + q))``, ``t`` in -1..1, bends gently
    (radius of curvature above 0.3); the radius is 0.15-0.25 with a wave of up to 10 percent along
    it; the rims are the circles across the ends; the faces face outwards.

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

    The rectangle ``[-1, 1] x [-h, h]``, ``h`` in 0.6-1, its four corners on the rim; ``f`` is ten
    plane waves of frequencies 1.5-6 (heights about 0.1); the faces face up (+z).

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

Boundary loops: 1, 1, 2, 1. Disjoint from :data:`nmr_lite.data.open_shapes.OPEN_TEST_SHAPES` (see there).
"""
