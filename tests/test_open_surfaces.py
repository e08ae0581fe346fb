"""Open training families and open test shapes (nmr_lite.data.open_families, nmr_lite.data.open_shapes).

Every member is edge-manifold, consistently oriented and one piece, with its
designed number of boundary loops, near-equilateral triangles and a rim
sampled at the edge length; deterministic, seeds differ; its points lie on
the smooth surface; SSP pairs and coarse test inputs are made from it.
make-data's ``open`` set: tests/test_datasets.py.
"""

import igl
import numpy as np
import pytest
import trimesh

from nmr_lite.nmr.connectivity import half_edge_twins, half_edges
from nmr_lite.data.pairs import coarse_mesh, make_pair
from nmr_lite.data.datasets import OPEN_SETS
from nmr_lite.data.open_families import OPEN_FAMILIES
from nmr_lite.data.open_shapes import OPEN_TEST_SHAPES, open_test_shape
from nmr_lite.mesh.checks import boundary_loops, triangle_quality, validate_mesh
from tests.fixtures import OPEN_SHAPE_LOOPS

SIZE = 600


def _make(name, seed):
    if name in OPEN_FAMILIES:  # the fish on a coarse grid, for speed (its fins come apart; not near the cut)
        return OPEN_FAMILIES[name](seed, n_faces=SIZE, **({"spacing": 0.04} if name == "open_fish" else {}))
    return OPEN_TEST_SHAPES[name](SIZE)


@pytest.fixture(scope="module")
def meshes():
    """Seeds 0 and 1 of every open family and every open test shape (seed None), at 600 faces."""
    keys = [(name, seed) for name in OPEN_FAMILIES for seed in (0, 1)] + [(name, None) for name in OPEN_TEST_SHAPES]
    return {key: _make(*key) for key in keys}


def test_every_open_shape_is_valid_with_its_loops_and_near_equilateral(meshes):
    assert set(OPEN_SHAPE_LOOPS) == set(OPEN_FAMILIES) | set(OPEN_TEST_SHAPES)
    for (name, seed), (V, F) in meshes.items():
        validate_mesh(V, F, f"{name} {seed}", allow_boundary=True)
        assert V.dtype == np.float64 and F.dtype == np.int64
        assert len(boundary_loops(F)) == OPEN_SHAPE_LOOPS[name], (name, seed)
        assert len(trimesh.Trimesh(V, F, process=False).split(only_watertight=False)) == 1, (name, seed)
        assert 0.8 * SIZE <= len(F) <= 1.2 * SIZE, (name, seed, len(F))
        quality = triangle_quality(V, F)
        assert quality.mean() > 0.9 and quality.min() > 0.3, (name, seed, quality.mean(), quality.min())


def test_rims_are_sampled_at_the_edge_length(meshes):
    for (name, seed), (V, F) in meshes.items():
        src, dst, _ = half_edges(F)
        length = np.linalg.norm(V[dst] - V[src], axis=1)
        rim = length[half_edge_twins(F) < 0]
        assert 0.6 < rim.mean() / length.mean() < 1.4 and rim.max() < 2.5 * length.mean(), (name, seed)


def test_open_shapes_are_deterministic_and_seeds_differ(meshes):
    for name in OPEN_FAMILIES:
        V, F = _make(name, 1)
        assert np.array_equal(V, meshes[name, 1][0]) and np.array_equal(F, meshes[name, 1][1]), name
        V0 = meshes[name, 0][0]
        assert len(V0) != len(V) or not np.allclose(V0, V), name
    for name in OPEN_TEST_SHAPES:
        V, F = _make(name, None)
        assert np.array_equal(V, meshes[name, None][0]) and np.array_equal(F, meshes[name, None][1]), name
    with pytest.raises(ValueError, match="unknown open test shape"):
        open_test_shape("sphere", 100)


def test_points_lie_on_the_smooth_surfaces(meshes):
    V, _ = meshes["pinched_cylinder", None]  # radius 0.4 - 0.2 exp(-((x + 1 - 1.1) / 0.15)^2) about the x axis
    np.testing.assert_allclose(np.hypot(V[:, 1], V[:, 2]), 0.4 - 0.2 * np.exp(-((V[:, 0] - 0.1) / 0.15) ** 2),
                               atol=1e-9)
    V, F = meshes["bumpy_hemisphere", None]
    assert np.abs(V[boundary_loops(F)[0], 2]).max() < 1e-12 and V[:, 2].min() > -1e-12  # the rim is the equator
    V, F = meshes["heightfield", 0]
    rim = V[boundary_loops(F)[0]]
    corners = (np.isclose(np.abs(rim[:, 0]), 1) & np.isclose(np.abs(rim[:, 1]), np.abs(rim[:, 1]).max()))
    assert np.isclose(np.abs(rim[:, 0]), 1).sum() > 4 and corners.sum() == 4  # the rectangle's sides and corners


def test_the_fish_is_cut_by_a_plane_near_its_head(meshes):
    for seed in (0, 1):
        V, F = meshes["open_fish", seed]
        rim = V[boundary_loops(F)[0]]
        centred = rim - rim.mean(axis=0)
        normal = np.linalg.svd(centred)[2][-1]
        assert np.abs(centred @ normal).max() < 0.02, seed  # planar (up to the coarse fish's surface)
        assert abs(normal[0]) > np.cos(np.radians(25)) and 0.45 < rim[:, 0].mean() < 0.9, (seed, normal)
        assert V[:, 0].min() < -0.8  # the body is kept to the tail (a coarse grid loses thin parts of its fin)


def test_families_and_test_shapes_are_disjoint():
    assert not set(OPEN_FAMILIES) & set(OPEN_TEST_SHAPES)
    used = {(family, number) for entries in OPEN_SETS.values() for family, number, _ in entries}
    train = {(family, number) for family, number, _ in OPEN_SETS["open_train"]}
    assert {family for family, _ in used} == set(OPEN_FAMILIES)
    assert not train & {(family, number) for family, number, _ in OPEN_SETS["open_val"]}  # held-out seeds
    assert sum(count for _, _, count in OPEN_SETS["open_train"]) == 12


def test_ssp_pairs_and_coarse_inputs_of_open_shapes(meshes):
    V, F = meshes["mask", None]
    pair = make_pair(V, F, 120, levels=2, seed=0, progress=False)
    validate_mesh(pair.V, pair.F, "mask pair", allow_boundary=True)
    assert len(boundary_loops(pair.F)) == 3 and 100 <= len(pair.F) <= 140
    Vc, Fc, Vn = coarse_mesh(V, F, 120, seed=0)
    validate_mesh(Vc, Fc, "coarse mask", allow_boundary=True)
    assert len(boundary_loops(Fc)) == 3
    assert igl.point_mesh_squared_distance(Vc, Vn, F)[0].max() < 1e-10  # the coarse vertices lie on the fine surface
