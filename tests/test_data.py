import numpy as np
import pytest
import trimesh

from nmr_lite.data.pairs import (
    TrainingPair,
    level_vertex_counts,
    load_pair,
    load_training_set,
    pair_files,
    save_pair,
)
from nmr_lite.mesh.checks import MeshError
from nmr_lite.nmr.topology import subdivision_levels
from tests.fixtures import rim_half_edges


def sphere_pair(levels=2):
    """Coarse icosphere; ground truth = midpoints pushed onto the unit sphere."""
    ico = trimesh.creation.icosphere(1)
    V = ico.vertices
    for level in subdivision_levels(ico.faces, levels):
        mid = V[level.edges].mean(axis=1)
        V = np.concatenate([V, mid / np.linalg.norm(mid, axis=1, keepdims=True)])
    return TrainingPair("sphere", ico.vertices.astype(np.float32), ico.faces, V.astype(np.float32), levels)


def test_level_vertex_counts_match_subdivision():
    ico = trimesh.creation.icosphere(1)
    counts = level_vertex_counts(len(ico.vertices), len(ico.faces), 3)
    levels = subdivision_levels(ico.faces, 3)
    assert counts == [len(ico.vertices)] + [lv.n_coarse + len(lv.edges) for lv in levels]


def test_roundtrip_and_levels(tmp_path):
    pair = sphere_pair()
    save_pair(tmp_path / "a.npz", pair)
    loaded = load_training_set(tmp_path)[0]
    assert loaded.name == "a" and loaded.levels == 2
    assert np.array_equal(loaded.gt, pair.gt)
    assert np.array_equal(loaded.gt_level(1), pair.gt[: level_vertex_counts(42, 80, 1)[-1]])


def test_bad_pairs_are_named(tmp_path):
    pair = sphere_pair()
    save_pair(tmp_path / "short.npz", pair._replace(gt=pair.gt[:-1]))
    with pytest.raises(MeshError, match="short.npz.*gt has shape"):
        load_pair(tmp_path / "short.npz")
    (tmp_path / "junk.npz").write_bytes(b"nope")
    with pytest.raises(MeshError, match="junk.npz: not a training pair"):
        load_pair(tmp_path / "junk.npz")
    with pytest.raises(MeshError, match="no training pairs"):
        load_training_set(tmp_path / "empty")


def test_pairs_from_several_folders_and_files_in_the_order_given(tmp_path):
    pair = sphere_pair(1)
    for folder, names in (("a", ("y", "x")), ("b", ("z",))):
        for name in names:
            save_pair(tmp_path / folder / f"{name}.npz", pair)
    files = pair_files([tmp_path / "b", tmp_path / "a"])
    assert [f"{f.parent.name}/{f.stem}" for f in files] == ["b/z", "a/x", "a/y"]
    assert [p.name for p in load_training_set([tmp_path / "a" / "y.npz", tmp_path / "b"])] == ["y", "z"]
    with pytest.raises(MeshError, match="x.npz: named twice"):
        pair_files([tmp_path / "a", tmp_path / "a" / "x.npz"])
    with pytest.raises(MeshError, match="missing.npz: no training pairs"):
        pair_files([tmp_path / "a", tmp_path / "missing.npz"])


# ---------------------------------------------------------------- meshes with boundary


def test_open_pairs_save_load_and_count_their_vertices(open_pairs):
    for path in sorted(open_pairs.glob("*.npz")):
        pair = load_pair(path)
        levels = subdivision_levels(pair.F, 2)
        assert len(pair.gt) == levels[-1].n_coarse + len(levels[-1].edges)
        n_boundary = len(rim_half_edges(pair.F)[0])
        counts = level_vertex_counts(len(pair.V), len(pair.F), 2, n_boundary)
        assert counts == [len(pair.V)] + [lv.n_coarse + len(lv.edges) for lv in levels]
        assert pair.gt_level(1).shape == (counts[1], 3)


def test_load_pair_still_refuses_non_manifold_pairs(tmp_path):
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]])
    F = np.array([[0, 1, 2], [0, 1, 3], [1, 0, 4]])  # three faces on edge (0, 1)
    np.savez(tmp_path / "bad.npz", V=V, F=F, gt=np.zeros((20, 3)), levels=1)
    with pytest.raises(MeshError, match="non-manifold"):
        load_pair(tmp_path / "bad.npz")
