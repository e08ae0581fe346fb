"""Training families: closed, deterministic, seeded, of the style they are meant to teach."""

import numpy as np
import pytest
import trimesh

from nmr_lite import datasets, families
from nmr_lite.data import load_pair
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


def test_style_sets_use_only_training_families():
    used = {family for entries in STYLE_SETS.values() for family, _, _ in entries}
    assert used <= set(families.FAMILIES) and not used & set(TEST_SHAPES)
    train = {(f, s) for folder in ("part_train", "mix_train") for f, s, _ in STYLE_SETS[folder]}
    assert ("part", 4) not in train and ("worm", 2) not in train  # the mix validation shapes are held out


def test_make_data_makes_only_the_sets_asked_for(tmp_path, monkeypatch):
    monkeypatch.setattr(datasets, "STYLE_SETS", {"part_train": [("part", 0, 1)], "mix_val": [("vase", 0, 1)]})
    (tmp_path / "fish_fine.ply").write_bytes(b"an earlier fish: not in the styles set, so not in the way")
    kwargs = dict(levels=1, style_faces=150, style_fine_faces=1500, style_spacing=0.06, sets=["styles"], workers=1)
    counts = datasets.make_data_small(tmp_path, **kwargs)
    assert counts == {"part_train": 1, "mix_val": 1}
    pair = load_pair(tmp_path / "part_train" / "part0_000.npz")
    assert pair.levels == 1 and len(pair.F) <= 180 and not (tmp_path / "test").exists()
    assert (tmp_path / "mix_val" / "vase0_100.npz").is_file()  # validation pairs take seeds from 100
    with pytest.raises(ValueError, match="already holds 2 file"):
        datasets.make_data_small(tmp_path, **kwargs)
    again = datasets.make_data_small(tmp_path, **{**kwargs, "workers": 2}, overwrite=True)
    assert again == counts and np.array_equal(load_pair(tmp_path / "part_train" / "part0_000.npz").gt, pair.gt)
    assert (tmp_path / "fish_fine.ply").read_bytes().startswith(b"an earlier fish")
    with pytest.raises(ValueError, match="unknown dataset part"):
        datasets.make_data_small(tmp_path, sets=["fishes"])
