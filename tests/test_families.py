"""Training families: closed, deterministic, seeded, of the style they are meant to teach."""

import numpy as np
import pytest
import trimesh

from nmr_lite import families
from nmr_lite.datasets import STYLE_SETS
from nmr_lite.mesh import validate_mesh
from nmr_lite.shapes import TEST_SHAPES


@pytest.fixture(scope="module")
def meshes():
    """Three seeds of every family, on a coarse grid (data_small uses 90,000 faces at step 0.01)."""
    return {(name, seed): fn(seed, n_faces=3000, spacing=0.03) for name, fn in families.FAMILIES.items()
            for seed in range(3)}


def _dihedral_degrees(V, F):
    return np.degrees(trimesh.Trimesh(V, F, process=False).face_adjacency_angles)


def test_every_member_is_closed_outward_and_sized(meshes):
    for (name, seed), (V, F) in meshes.items():
        validate_mesh(V, F, f"{name} {seed}")
        mesh = trimesh.Trimesh(V, F, process=False)
        assert mesh.volume > 0 and len(mesh.split(only_watertight=False)) == 1, (name, seed)
        assert 0.8 * 3000 <= len(F) <= 1.2 * 3000, (name, seed, len(F))


def test_members_are_deterministic_and_seeds_differ(meshes):
    for name, fn in families.FAMILIES.items():
        V, F = fn(1, n_faces=3000, spacing=0.03)
        assert np.array_equal(V, meshes[name, 1][0]) and np.array_equal(F, meshes[name, 1][1])
        assert len(meshes[name, 0][0]) != len(V) or not np.allclose(meshes[name, 0][0], V)


def test_parts_have_creases_and_organic_shapes_do_not(meshes):
    for (name, seed), (V, F) in meshes.items():
        angles = _dihedral_degrees(V, F)
        if name == "part":
            # the block's 90-degree edges and the chamfers' 20-70-degree creases survive meshing
            assert np.count_nonzero(angles > 60) > 30, (name, seed)
            assert np.count_nonzero((angles > 15) & (angles < 75)) > 30, (name, seed)
        else:
            assert np.percentile(angles, 99.5) < 45, (name, seed, np.percentile(angles, 99.5))


def test_part_genus_counts_its_holes():
    sdf_holes = []
    for seed in range(3):
        V, F = families.part(seed, n_faces=3000, spacing=0.03)
        sdf_holes.append((2 - (len(V) - len(F) // 2)) // 2)
    assert all(g >= 1 for g in sdf_holes), sdf_holes  # every part has at least one through hole


def test_style_sets_use_only_training_families():
    used = {family for entries in STYLE_SETS.values() for family, _, _ in entries}
    assert used <= set(families.FAMILIES) and not used & set(TEST_SHAPES)
    train = {(f, s) for folder in ("part_train", "mix_train") for f, s, _ in STYLE_SETS[folder]}
    assert ("part", 4) not in train and ("worm", 2) not in train  # the mix validation shapes are held out
