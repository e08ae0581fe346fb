"""Training families: closed, deterministic, seeded, of the style they are meant to teach."""

import numpy as np
import pytest
import trimesh

from nmr_lite.data import families
from nmr_lite.mesh.checks import validate_mesh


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


def test_parts_have_creases_and_organic_shapes_few(meshes):
    for (name, seed), (V, F) in meshes.items():
        angles = _dihedral_degrees(V, F)
        sharp = np.mean(angles > 60)
        if name == "part":
            # the block's 90-degree edges and the chamfers' 20-70-degree creases survive meshing
            assert sharp > 0.03 and np.count_nonzero((angles > 15) & (angles < 75)) > 300, (name, seed, sharp)
        else:  # smooth but for a fold where a worm's curve passes close to itself (worm 1)
            assert sharp < 0.02 and np.median(angles) < 10, (name, seed, sharp)


def test_part_genus_counts_its_holes():
    sdf_holes = []
    for seed in range(3):
        V, F = families.part(seed, n_faces=3000, spacing=0.03)
        sdf_holes.append((2 - (len(V) - len(F) // 2)) // 2)
    assert all(g >= 1 for g in sdf_holes), sdf_holes  # every part has at least one through hole
