"""Open test shapes: unseen shapes with boundary, of kinds no open training family makes.

:data:`OPEN_TEST_SHAPES` (:func:`open_test_shape`): a bumpy hemisphere, a
ridged terrain, a pinched cylinder, a folded cloth, a mask with eye holes;
never trained on. The closed test shapes are :mod:`nmr_lite.data.shapes`.
"""

import functools

import numpy as np

from nmr_lite.arguments import ArgumentError
from nmr_lite.data.open_surfaces import _ellipse, _polygon, _sphere, _tube, _waves, open_patch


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
    >>> from nmr_lite.mesh.checks import boundary_loops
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
        raise ArgumentError(f"unknown open test shape {name!r}; choose from {', '.join(OPEN_TEST_SHAPES)}")
    return open_patch(surface, disc, n_faces, name, loops)


OPEN_TEST_SHAPES = {name: functools.partial(open_test_shape, name)
                    for name in ("bumpy_hemisphere", "terrain", "pinched_cylinder", "cloth", "mask")}
"""Shape name -> function ``(n_faces=20000) -> (V, F)``, like :data:`nmr_lite.data.shapes.SHAPES`; never trained on.

Boundary loops: 1, 1, 2, 1, 3.
"""
