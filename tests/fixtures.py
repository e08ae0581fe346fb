"""Meshes and builders shared by the test files (``from tests.fixtures import grid``).

conftest.py makes pytest fixtures of them (``closed_mesh``, ``open_mesh``,
``open_pairs``, ``data``); a test file imports shared helpers from here only,
never from another test file.
"""

from functools import lru_cache
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from nmr_lite.mesh.io import load_mesh
from nmr_lite.nmr.connectivity import half_edge_twins, half_edges
from nmr_lite.data.pairs import save_pair, TrainingPair
from nmr_lite.nmr.topology import subdivision_levels


# ---------------------------------------------------------------- closed meshes


def _closed_meshes():
    rng = np.random.default_rng(0)
    ico = trimesh.creation.icosphere(2)
    bumpy = trimesh.creation.icosphere(2)
    bumpy.vertices *= 1 + 0.1 * rng.standard_normal((len(bumpy.vertices), 1))
    return {
        "cube": trimesh.creation.box(),
        "icosphere": ico,
        "torus": trimesh.creation.torus(1.0, 0.35, major_sections=16, minor_sections=8),
        "bumpy": bumpy,
        "capsule": trimesh.creation.capsule(height=1.0, radius=0.4, count=[8, 8]),
    }


MESHES = _closed_meshes()
"""Small closed, manifold, oriented meshes of different character (trimesh objects): the ``closed_mesh`` fixture."""

TETRA_V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
TETRA_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


def bipyramid(n):
    """Two poles of valence ``n`` over an ``n``-gon of valence-4 vertices."""
    angle = 2 * np.pi * np.arange(n) / n
    V = np.concatenate([np.stack([np.cos(angle), np.sin(angle), np.zeros(n)], axis=1), [[0, 0, 1.3], [0, 0, -1.1]]])
    ring = np.arange(n)
    F = np.concatenate([np.stack([ring, (ring + 1) % n, np.full(n, n)], axis=1),
                        np.stack([(ring + 1) % n, ring, np.full(n, n + 1)], axis=1)])
    return V, F


def bumpy_icosphere(seed=3):
    """An icosphere (80 faces) with every vertex pushed out by up to 20%, at random."""
    mesh = trimesh.creation.icosphere(1)
    rng = np.random.default_rng(seed)
    return mesh.vertices * (1 + 0.2 * rng.random((len(mesh.vertices), 1))), np.asarray(mesh.faces)


# ---------------------------------------------------------------- small open meshes: one or more boundary loops


def compact(V, F):
    """Drop unreferenced vertices, keeping the order of the others."""
    used, inverse = np.unique(F, return_inverse=True)
    return np.asarray(V, dtype=np.float64)[used], inverse.reshape(-1, 3).astype(np.int64)


def grid(n=6, seed=0, height=None):
    """An n x n height-field patch over the unit square, two triangles per cell (one boundary loop)."""
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    if height is None:
        height = 0.2 * np.sin(3 * x) * np.cos(2 * y) + 0.02 * np.random.default_rng(seed).standard_normal(x.shape)
    V = np.stack([x.ravel(), y.ravel(), np.asarray(height).ravel()], axis=1)
    i = (np.arange(n - 1)[:, None] * n + np.arange(n - 1)).ravel()
    return V, np.concatenate([np.stack([i, i + 1, i + n + 1], 1), np.stack([i, i + n + 1, i + n], 1)])


def cylinder(k=10, rings=4):
    """An open, twisted tube: two boundary loops."""
    t = np.linspace(0, 2 * np.pi, k, endpoint=False)
    V = np.concatenate([np.stack([np.cos(t + 0.3 * r), np.sin(t + 0.3 * r), np.full(k, 0.5 * r)], 1) for r in range(rings)])
    j = np.arange(k)
    F = [f for r in range(rings - 1) for f in (np.stack([r * k + j, r * k + (j + 1) % k, (r + 1) * k + (j + 1) % k], 1),
                                                np.stack([r * k + j, (r + 1) * k + (j + 1) % k, (r + 1) * k + j], 1))]
    return V, np.concatenate(F)


def hemisphere():
    """An icosphere cut below z = -0.1 and made bumpy: one loop, interior valences 5 and 6."""
    ico = trimesh.creation.icosphere(2)
    V, F = compact(ico.vertices, ico.faces[ico.vertices[ico.faces].mean(axis=1)[:, 2] > -0.1])
    return V * (1 + 0.05 * np.sin(5 * V[:, :1])), F


def annulus():
    """A grid patch with a square hole: a disk with a hole, two loops."""
    V, F = grid(8, 1)
    return compact(V, F[np.abs(V[F].mean(axis=1)[:, :2] - 0.5).max(axis=1) > 0.2])


def fan(k, seed=0):
    """A centre of valence k, interior, and its ring of k boundary vertices (bumpy)."""
    t = 2 * np.pi * np.arange(k) / k
    z = 0.3 * np.random.default_rng(seed).standard_normal(k)
    V = np.vstack([[0.0, 0.0, 0.2], np.stack([np.cos(t), np.sin(t), z], axis=1)])
    return V, np.array([[0, 1 + j, 1 + (j + 1) % k] for j in range(k)])


# the open_mesh fixture's meshes, and their numbers of boundary loops
SQUARE = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 1], [0, 1, 0]]), np.array([[0, 1, 2], [0, 2, 3]])
OPEN = {"triangle": (np.eye(3), np.array([[0, 1, 2]])), "square": SQUARE, "grid": grid(), "cylinder": cylinder(),
        "hemisphere": hemisphere(), "annulus": annulus(), "fan5": fan(5), "fan6": fan(6)}
LOOPS = {"triangle": 1, "square": 1, "grid": 1, "cylinder": 2, "hemisphere": 1, "annulus": 2, "fan5": 1, "fan6": 1}


def boundary_edges(F):
    """The boundary edges as a set of sorted pairs, from the half-edges without a twin."""
    twin = half_edge_twins(F)
    F = np.asarray(F)
    pairs = np.stack([F.ravel(), F[:, [1, 2, 0]].ravel()], axis=1)[twin < 0]
    return {tuple(sorted(p)) for p in pairs.tolist()}


def half_sphere():
    """The 168 faces of an icosphere (320 faces) whose centres lie on or above its equator: one loop."""
    ico = trimesh.creation.icosphere(2)
    return compact(ico.vertices, ico.faces[ico.vertices[ico.faces].mean(axis=1)[:, 2] >= 0])


# ---------------------------------------------------------------- open patches for SSP and training pairs


def _grid_faces(n, m, periodic=False):
    """Faces of an (n + 1) x (m + 1) vertex grid, alternating diagonals; u wraps round if ``periodic``."""
    nu = n if periodic else n + 1
    F = []
    for j in range(m):
        for i in range(n):
            a, b, c, d = i % nu + nu * j, (i + 1) % nu + nu * j, (i + 1) % nu + nu * (j + 1), i % nu + nu * (j + 1)
            F += [[a, b, c], [a, c, d]] if (i + j) % 2 else [[a, b, d], [b, c, d]]
    return np.array(F, dtype=np.int64), nu


def heightfield(n=24):
    """A wavy height field over [-1, 1]^2, 2 n^2 faces: one loop."""
    F, _ = _grid_faces(n, n)
    x, y = (g.ravel() for g in np.meshgrid(np.linspace(-1, 1, n + 1), np.linspace(-1, 1, n + 1)))
    return np.stack([x, y, 0.2 * np.sin(3 * x) * np.cos(2 * y) + 0.1 * x * y], axis=1), F


def wavy_cylinder(n=32, m=16):
    """An open cylinder whose radius waves along its axis, 2 n m faces: two loops."""
    F, nu = _grid_faces(n, m, periodic=True)
    u, v = (g.ravel() for g in np.meshgrid(np.arange(nu) * 2 * np.pi / nu, np.linspace(0, 2.0, m + 1)))
    r = 0.5 * (1 + 0.1 * np.sin(3 * v))
    return np.stack([r * np.cos(u), r * np.sin(u), v], axis=1), F


def bumpy_hemisphere():
    """The faces of a bumpy icosphere above its equator (a jagged rim)."""
    ico = trimesh.creation.icosphere(3)
    keep = np.asarray(ico.vertices)[ico.faces].mean(axis=1)[:, 2] > 0
    used, F = np.unique(ico.faces[keep], return_inverse=True)
    V = np.asarray(ico.vertices)[used]
    return V * (1 + 0.05 * np.sin(6 * V[:, :1]) * np.cos(5 * V[:, 1:2])), F.reshape(-1, 3).astype(np.int64)


# open meshes of 600-1200 faces, and their numbers of boundary loops
OPEN_PATCHES = {"heightfield": heightfield(), "cylinder": wavy_cylinder(), "hemisphere": bumpy_hemisphere()}
PATCH_LOOPS = {"heightfield": 1, "cylinder": 2, "hemisphere": 1}


def rim_half_edges(F):
    """``(src, dst)``: start and end vertex of every boundary half-edge (no twin), the mesh on its left."""
    src, dst, _ = half_edges(F)
    b = half_edge_twins(F) < 0
    return src[b], dst[b]


# ---------------------------------------------------------------- open families and test shapes (nmr_lite.data.open_families, nmr_lite.data.open_shapes)

OPEN_SHAPE_LOOPS = {"open_fish": 1, "shell": 1, "tube": 2, "heightfield": 1,
                    "bumpy_hemisphere": 1, "terrain": 1, "pinched_cylinder": 2, "cloth": 1, "mask": 3}
"""The designed number of boundary loops of every open training family and open test shape."""


# ---------------------------------------------------------------- training pairs


def ellipsoid_pair(name, seed, levels=2):
    """Icosphere (20 or 80 faces) mapped to a random ellipsoid; ground truth = midpoints pushed onto it."""
    rng = np.random.default_rng(seed)
    ico = trimesh.creation.icosphere(seed % 2)
    V = ico.vertices
    for level in subdivision_levels(ico.faces, levels):
        mid = V[level.edges].mean(axis=1)
        V = np.concatenate([V, mid / np.linalg.norm(mid, axis=1, keepdims=True)])
    A = np.diag(rng.uniform(0.5, 1.5, 3)) @ Rotation.random(random_state=seed).as_matrix()
    return TrainingPair(name, (ico.vertices @ A.T).astype(np.float32), ico.faces, (V @ A.T).astype(np.float32), levels)


def write_set(folder, n, seed=0):
    """``folder`` holding ``n`` ellipsoid pairs ``e0.npz``, ``e1.npz``, ... of seeds ``seed``, ``seed + 1``, ..."""
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        save_pair(folder / f"e{i}.npz", ellipsoid_pair(f"e{i}", seed + i))
    return folder


# ---------------------------------------------------------------- adaptive refinement

DATA_SMALL = Path(__file__).resolve().parents[1] / "data_small"


@lru_cache(maxsize=None)
def adaptive_shapes():
    """The closed and open test shapes of data_small (``"test/gear_coarse"``, ...) and four bipyramids, by name."""
    out = {f"bipyramid{n}": bipyramid(n) for n in (3, 5, 8, 13)}
    for folder in ("test", "test_open"):
        for path in sorted((DATA_SMALL / folder).glob("*_coarse.*")):
            out[f"{folder}/{path.stem}"] = load_mesh(path, validate=False)
    return out


def midpoint_place(P, F, level):
    """The positions of an adaptive level (``iter_adaptive``'s ``place``): every new vertex at its edge's midpoint."""
    return np.concatenate([P, (P[level.edges[:, 0]] + P[level.edges[:, 1]]) / 2])
