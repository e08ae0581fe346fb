"""Procedural shapes: closed, manifold, deterministic, the requested size; fish poses."""

import numpy as np
import pytest
import trimesh

from nmr_lite.data import shapes
from nmr_lite.mesh.checks import validate_mesh

# coarse grids keep these fast; data_small uses the defaults (about 20,000 faces)
FAST = {
    "blob": dict(spacing=0.05),
    "gear": dict(spacing=0.03),
    "mug": dict(spacing=0.03),
    "pretzel": dict(spacing=0.04),
    "torus_knot": dict(spacing=0.05),
    "rock": dict(subdivisions=4),
    "bracket": dict(spacing=0.03),
}


@pytest.fixture(scope="module")
def small_fish():
    return shapes.fish(4000, spacing=0.016)


GENUS = {"blob": 0, "gear": 1, "mug": 1, "pretzel": 3, "torus_knot": 1, "rock": 0, "bracket": 3}


@pytest.mark.parametrize("name", shapes.TEST_SHAPES)
def test_test_shapes_closed_manifold_sized_and_of_their_genus(name):
    V, F = shapes.SHAPES[name](3000, **FAST[name])
    validate_mesh(V, F, name)  # closed, edge-manifold, oriented, no zero-area faces
    assert 0.8 * 3000 <= len(F) <= 1.2 * 3000, len(F)
    assert trimesh.Trimesh(V, F, process=False).volume > 0  # outward
    euler = len(V) - 3 * len(F) // 2 + len(F)
    assert (2 - euler) // 2 == GENUS[name]


def test_shapes_are_deterministic():
    a = shapes.gear(2000, spacing=0.04)
    b = shapes.gear(2000, spacing=0.04)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert np.array_equal(shapes.rock(2000, subdivisions=4)[0], shapes.rock(2000, subdivisions=4)[0])


def test_fish_has_body_and_fins(small_fish):
    V, F = small_fish
    validate_mesh(V, F, "fish")
    assert 0.8 * 4000 <= len(F) <= 1.2 * 4000
    assert len(trimesh.Trimesh(V, F, process=False).split(only_watertight=False)) == 1
    lo, hi = V.min(0), V.max(0)
    assert lo[0] < -1.2  # the tail fin reaches past the body's tail end
    assert hi[1] > 0.55 and lo[1] < -0.35  # dorsal and anal fins above and below the body
    # pectoral fins stick out sideways beyond the body behind the gills
    side = V[(V[:, 0] > 0.05) & (V[:, 0] < 0.45) & (V[:, 1] < -0.15)]
    assert np.abs(side[:, 2]).max() > 0.22
    assert abs(hi[2] + lo[2]) < 0.02  # left-right symmetric


def edge_ratios(V, W, F):
    E = np.unique(np.sort(F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), axis=0)
    return np.linalg.norm(W[E[:, 0]] - W[E[:, 1]], axis=1) / np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)


def test_bend_is_near_isometric(small_fish):
    V, F = small_fish
    assert np.allclose(shapes.bend(V, 0.0), V)
    W = shapes.bend(V, 60.0)
    validate_mesh(W, F, "bent fish")
    r = edge_ratios(V, W, F)
    assert np.percentile(np.abs(r - 1), 99) < 0.08
    assert np.abs(W[V[:, 0] < -0.9, 2]).max() > 0.3  # the tail really moved sideways
    assert np.allclose(W[V[:, 0] > 0.45], V[V[:, 0] > 0.45])  # the head stays


def test_stretch_and_bulge_are_not_isometric(small_fish):
    V, F = small_fish
    for name in ("fish_stretch", "fish_bulge"):
        W = shapes.POSES[name](V)
        validate_mesh(W, F, name)
        assert np.percentile(np.abs(edge_ratios(V, W, F) - 1), 90) > 0.1, name


def test_sampling_box_too_small_is_an_error():
    with pytest.raises(ValueError, match="touches the sampling box"):
        shapes.implicit_mesh(lambda P: np.linalg.norm(P, axis=1) - 1.0, (-0.5,) * 3, (0.5,) * 3, 0.1, 500, "ball")
