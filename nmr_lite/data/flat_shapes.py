"""Shapes where midpoint subdivision is exact or nearly so: flat fans and grids, boxes, faceted cylinders.

A refinement that keeps what midpoint subdivision keeps here (planes planar, rims straight, a box its
cross-section) is what the rules guarantee (:mod:`nmr_lite.rules.layer`); the tests of the rules and
``benchmarks/bench_thin.py`` read these shapes.
"""

import numpy as np
import trimesh

from nmr_lite.mesh.checks import boundary_loops
from nmr_lite.nmr.topology import midpoint_subdivide


def box(length, subdivisions=0):
    """A box ``length x 1 x 1`` about the origin (trimesh's 12 faces), midpoint-subdivided ``subdivisions`` times.

    Examples
    --------
    >>> V, F = box(10.0, 1)
    >>> V.shape, F.shape, float(V[:, 0].max())
    ((26, 3), (48, 3), 5.0)
    """
    mesh = trimesh.creation.box(extents=(length, 1.0, 1.0))
    V, F = np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces)
    for _ in range(subdivisions):
        V, F, _ = midpoint_subdivide(V, F)
    return V, np.asarray(F)


FAN_WIDTHS = tuple(np.geomspace(1e-3, 0.3, 12))
"""The fan's triangles: from 1,000 times longer than wide to about 3 times."""


def fan(widths=FAN_WIDTHS):
    """Triangles from the apex (0, 0, 0) to the line x = 1, of widths ``widths`` (aspect up to 1 / min width).

    Examples
    --------
    >>> V, F = fan()
    >>> F.shape, float(V[:, 2].max())
    ((12, 3), 0.0)
    """
    y = np.concatenate([[0.0], np.cumsum(widths)])
    V = np.concatenate([[[0.0, 0, 0]], np.stack([np.ones_like(y), y, np.zeros_like(y)], axis=1)])
    k = np.arange(1, len(y))
    return V, np.stack([np.zeros_like(k), k, k + 1], axis=1)


def grid(n=6):
    """A flat unit square of ``n x n`` cells, two triangles each.

    Examples
    --------
    >>> [a.shape for a in grid(2)]
    [(9, 3), (8, 3)]
    """
    x = np.linspace(0, 1, n + 1)
    X, Y = np.meshgrid(x, x, indexing="ij")
    V = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1)
    i = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = i[:-1, :-1].ravel(), i[1:, :-1].ravel(), i[1:, 1:].ravel(), i[:-1, 1:].ravel()
    return V, np.concatenate([np.stack([a, b, c], axis=1), np.stack([a, c, d], axis=1)])


def pillow(V, F):
    """A flat open mesh with one convex rim, closed by a fan from the rim's centroid beneath it (zero volume).

    Examples
    --------
    >>> V, F = pillow(*grid(2))
    >>> V.shape, F.shape, boundary_loops(F)
    ((10, 3), (16, 3), [])
    """
    (loop,) = boundary_loops(F)
    under = np.stack([np.full(len(loop), len(V)), np.roll(loop, -1), loop], axis=1)  # the rim run backwards
    return np.concatenate([V, V[loop].mean(axis=0, keepdims=True)]), np.concatenate([F, under])


def cylinder(segments, radius=1.0, height=2.0):
    """A capped prism about the z axis; each side quad two triangles, each cap a fan from its rim vertex 0.

    Examples
    --------
    >>> [a.shape for a in cylinder(12)]
    [(24, 3), (44, 3)]
    """
    t = 2 * np.pi * np.arange(segments) / segments
    rim = np.stack([radius * np.cos(t), radius * np.sin(t)], axis=1)
    V = np.concatenate([np.c_[rim, np.full(segments, -height / 2)], np.c_[rim, np.full(segments, height / 2)]])
    i = np.arange(segments)
    j = (i + 1) % segments
    k = np.arange(1, segments - 1)
    F = np.concatenate([np.stack([i, j, j + segments], 1), np.stack([i, j + segments, i + segments], 1),
                        np.stack([np.zeros_like(k), k + 1, k], 1),
                        np.stack([np.full_like(k, segments), k + segments, k + 1 + segments], 1)])
    return V, F


def flat_shapes():
    """Name -> ``(V, F, rim loop of the flat mesh, open?)``: the fan and the 6 x 6 grid, open and closed.

    Examples
    --------
    >>> sorted(flat_shapes())
    ['fan, closed', 'fan, open', 'grid, closed', 'grid, open']
    """
    out = {}
    for name, (V, F) in (("fan", fan()), ("grid", grid())):
        (loop,) = boundary_loops(F)
        out[f"{name}, open"] = (V, F, loop, True)
        out[f"{name}, closed"] = (*pillow(V, F), loop, False)
    return out


def segment_distance(P, A, B):
    """Distance of every point ``P`` (n, 3) to the nearest of the segments ``A[k] B[k]`` (A, B: (m, 3)): (n,).

    Examples
    --------
    >>> segment_distance(np.array([[0.5, 1.0, 0], [2, 0, 0]]), np.zeros((1, 3)), np.array([[1.0, 0, 0]])).tolist()
    [1.0, 1.0]
    """
    AB = B - A
    t = np.clip(np.einsum("nkd,kd->nk", P[:, None] - A[None], AB) / (AB * AB).sum(axis=1), 0, 1)
    return np.linalg.norm(P[:, None] - (A[None] + t[..., None] * AB[None]), axis=2).min(axis=1)
