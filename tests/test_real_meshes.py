"""The real-mesh corpus: the split table, the checks, and the dataset made from it."""

import tarfile
import zlib

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from nmr_lite.evaluation.benchmark import find_pairs
from nmr_lite.cli import main
from nmr_lite.data.pairs import COARSE_STYLES, load_training_set, make_placed_pairs, warped_copy
from nmr_lite.data import datasets
from nmr_lite.data.datasets import make_real_data
from nmr_lite.mesh.io import load_mesh, save_mesh
from nmr_lite.mesh.checks import MeshError, normalize_unit_cube
from nmr_lite.mesh.files import WriteError
from nmr_lite.data.real_meshes import (
    CGAL_DATA,
    HELD_OUT,
    SPLIT_COLUMNS,
    default_sources,
    is_held_out,
    read_corpus,
    read_split,
)
from tests.fixtures import wavy_cylinder


def write_table(path, rows):
    path.write_text("\n".join([",".join(SPLIT_COLUMNS), *(",".join(map(str, row)) for row in rows)]) + "\n")
    return path


def test_the_split_holds_published_test_shapes_out_of_training():
    split = read_split()
    for entry in split.values():
        if entry.split in ("train", "val"):
            assert not is_held_out(entry.file) and not is_held_out(entry.shape), entry
    held = {entry.shape for entry in split.values() if is_held_out(entry.file + " " + entry.shape)}
    assert held <= set(HELD_OUT) and {"bunny", "elephant", "dragon", "gear", "cactus"} <= held
    assert split["pinion.off"].shape == "gear"  # a gear by another name is held out too
    shapes = {}
    for entry in split.values():
        if entry.split != "unused":
            assert shapes.setdefault(entry.shape, entry.split) == entry.split, entry  # one set per shape
    assert all(entry.note for entry in split.values() if entry.split == "unused")  # every unused one says why


def test_bad_split_tables_are_refused(tmp_path):
    with pytest.raises(ValueError, match="bunny_big.off .bunny. is a held-out shape"):
        read_split(write_table(tmp_path / "a.csv", [("bunny_big.off", "bunny", "train", 100, 0, "")]))
    with pytest.raises(ValueError, match="Rocker-Arm.off .arm. is a held-out shape"):
        read_split(write_table(tmp_path / "b.csv", [("Rocker-Arm.off", "arm", "val", 100, 0, "")]))
    with pytest.raises(ValueError, match="shape cow is in both train and test"):
        read_split(write_table(tmp_path / "c.csv", [("cow.off", "cow", "train", 10, 0, ""),
                                                    ("cow2.off", "cow", "test", 10, 0, "")]))
    with pytest.raises(ValueError, match="unknown set 'holdout'"):
        read_split(write_table(tmp_path / "d.csv", [("cow.off", "cow", "holdout", 10, 0, "")]))
    with pytest.raises(ValueError, match=":2: face and boundary-edge counts must be integers"):
        read_split(write_table(tmp_path / "e.csv", [("cow.off", "cow", "train", "many", 0, "")]))
    (tmp_path / "f.csv").write_text("name,set\ncow.off,train\n")
    with pytest.raises(ValueError, match="not a split table"):
        read_split(tmp_path / "f.csv")


@pytest.fixture
def source(tmp_path):
    """A folder of meshes and a split table naming them: closed, open, broken, in two pieces, unknown."""
    folder = tmp_path / "meshes"
    folder.mkdir()
    ball = trimesh.creation.icosphere(3)  # 1,280 faces
    V = ball.vertices * (1 + 0.1 * np.sin(3 * ball.vertices[:, :1]))
    save_mesh(folder / "ball.off", V, ball.faces)
    save_mesh(folder / "bunny_ball.obj", V * [1, 0.8, 1.2], ball.faces)
    keep = ball.vertices[ball.faces].mean(axis=1)[:, 2] > -0.3  # a sphere with a hole: open
    used, faces = np.unique(ball.faces[keep], return_inverse=True)
    faces = faces.reshape(-1, 3)
    save_mesh(folder / "cup.ply", V[used], faces)
    two = trimesh.creation.icosphere(1)
    save_mesh(folder / "twins.off", np.concatenate([two.vertices, two.vertices + 3]),
              np.concatenate([two.faces, two.faces + len(two.vertices)]))
    (folder / "square.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n")
    save_mesh(folder / "stranger.off", V, ball.faces)
    save_mesh(folder / "small.off", two.vertices, two.faces)
    table = write_table(tmp_path / "split.csv", [
        ("ball.off", "ball", "train", 1280, 0, ""),
        ("bunny_ball.obj", "bunny", "test", 1280, 0, "held out"),
        ("cup.ply", "cup", "test", len(faces), _boundary_edges(faces), ""),
        ("twins.off", "twins", "train", 160, 0, ""),
        ("square.obj", "square", "train", 1, 4, ""),
        ("small.off", "small", "val", 80, 0, ""),
    ])
    return folder, table


def _boundary_edges(F):
    E = np.sort(F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    return int((np.unique(E, axis=0, return_counts=True)[1] == 1).sum())


def test_read_corpus_checks_every_mesh_and_says_why_it_skipped(source):
    folder, table = source
    meshes, skipped = read_corpus([folder], {"train": 200, "val": 200, "test": 400}, read_split(table))
    assert [(m.name, m.entry.split, m.closed) for m in meshes] == [
        ("ball", "train", True), ("bunny_ball", "test", True), ("cup", "test", False)]
    why = {where.split("/")[-1]: reason for where, reason in skipped}
    assert why == {
        "small.off": "80 faces, fewer than the 200 a val mesh needs (twice its coarse face count)",
        "square.obj": f"{folder / 'square.obj'}:5: non-triangle face (4 corners); NMR refines triangle meshes only",
        "stranger.off": "not in the split table (nmr_lite/data/real_split.csv)",
        "twins.off": "2 connected components; the corpus takes one-piece meshes",
    }, why
    V, F = load_mesh(folder / "ball.off")
    assert np.array_equal(meshes[0].V, V) and np.array_equal(meshes[0].F, F)  # as read, not normalised


def test_an_archive_reads_as_its_folder_does(source, tmp_path):
    folder, table = source
    with tarfile.open(tmp_path / "meshes.tar.gz", "w:gz") as archive:
        archive.add(folder, arcname="data/meshes")
    split = read_split(table)
    meshes, skipped = read_corpus([tmp_path / "meshes.tar.gz"], split=split)
    direct, _ = read_corpus([folder], split=split)
    assert [m.name for m in meshes] == [m.name for m in direct]
    assert all(np.array_equal(a.V, b.V) and np.array_equal(a.F, b.F) for a, b in zip(meshes, direct))
    assert meshes[0].source == f"{tmp_path / 'meshes.tar.gz'}:data/meshes/ball.off"
    assert dict(skipped)[f"{tmp_path / 'meshes.tar.gz'}:data/meshes/square.obj"].startswith(
        f"{tmp_path / 'meshes.tar.gz'}:data/meshes/square.obj:5: non-triangle face")  # the member, not a scratch file
    _, twice = read_corpus([folder, folder], split=split)
    assert sum("a second file named ball.off" in why for _, why in twice) == 1
    with pytest.raises(MeshError, match="not a folder or a tar archive"):
        read_corpus([tmp_path / "split.csv"], split=split)


def test_make_real_data_writes_pairs_in_both_placements_and_test_inputs_in_every_style(source, tmp_path, capsys):
    folder, table = source
    out = tmp_path / "real"
    counts, skipped = make_real_data(out, [folder], n_faces=100, test_faces=200, pairs=1, levels=1, split=table,
                                     workers=1)
    assert counts == {"real_train": 2, **{f"real_test_{s}": 1 for s in COARSE_STYLES},
                      **{f"real_test_open_{s}": 1 for s in COARSE_STYLES}}
    surface, quadric = (load_training_set(out / "real_train" / f"ball_{p}_000.npz")[0] for p in ("surface", "quadric"))
    assert np.array_equal(surface.gt, quadric.gt) and np.array_equal(surface.F, quadric.F)
    assert np.array_equal(surface.V, surface.gt[: len(surface.V)]) and not np.array_equal(quadric.V, surface.V)
    assert 80 <= len(surface.F) <= 120
    for style in COARSE_STYLES:
        [(name, coarse, gt)] = find_pairs(out / f"real_test_{style}")  # what nmr-lite eval reads
        Vc, Fc = load_mesh(coarse)
        Vg, Fg = load_mesh(gt)
        assert name == "bunny_ball" and abs(len(Fc) - 200) <= 4 and len(Fg) == 1280
        assert Vg.min() == 0 and Vg.max() == 1  # the real mesh in its unit cube
        assert find_pairs(out / f"real_test_open_{style}")[0][0] == "cup"
    listed = (out / "real_pairs.csv").read_text()
    assert "twins.off,,2 connected components" in listed and "ball.off,train," in listed
    assert "bunny_ball.obj,test," in (out / "real_test.csv").read_text() and "bunny_ball.obj" not in listed
    with pytest.raises(WriteError, match="already holds"):
        make_real_data(out, [folder], split=table, workers=1)
    assert main(["make-data", str(tmp_path / "cli"), "--source", str(folder), "--split", str(table), "--faces", "100",
                 "--test-faces", "200", "--pairs", "1", "--levels", "1", "--workers", "1", "--only", "real_pairs",
                 "--placement", "quadric"]) == 0
    printed = capsys.readouterr().out
    assert "skipped " + str(folder / "twins.off") + ": 2 connected components" in printed
    assert sorted(p.name for p in (tmp_path / "cli" / "real_train").iterdir()) == ["ball_quadric_000.npz"]
    assert main(["make-data", str(tmp_path / "cli"), "--source", str(folder), "--split", str(table), "--test-faces",
                 "200", "--workers", "1", "--only", "real_test", "--styles", "qslim"]) == 0  # the other part, beside
    assert [name for name, _, _ in find_pairs(tmp_path / "cli" / "real_test_qslim")] == ["bunny_ball"]
    assert main(["make-data", str(tmp_path / "x"), "--source", str(folder), "--only", "fish"]) == 1
    assert "--only fish: not a part of this dataset" in capsys.readouterr().err
    assert main(["make-data", str(tmp_path / "x"), "--styles", "qslim"]) == 1
    assert "apply to the real-mesh dataset (--source) only" in capsys.readouterr().err


def test_the_validation_inputs_are_the_validation_meshes_in_each_style(source, tmp_path):
    folder, table = source
    out = tmp_path / "val"
    counts, _ = make_real_data(out, [folder], n_faces=40, test_faces=40, split=table, workers=1,
                               sets=["real_val_inputs"], styles=["qslim", "subset"])
    assert counts == {"real_val_inputs_qslim": 1, "real_val_inputs_subset": 1}
    [(name, coarse, gt)] = find_pairs(out / "real_val_inputs_subset")
    (Vc, Fc), (Vg, Fg) = load_mesh(coarse), load_mesh(gt)
    assert name == "small" and abs(len(Fc) - 40) <= 1 and len(Fg) == 80
    assert cKDTree(Vg).query(Vc)[0].max() < 1e-6  # the subset style keeps fine vertices (PLY stores float32)
    assert "small.off,val," in (out / "real_val_inputs.csv").read_text()
    assert sorted(p.name for p in out.iterdir()) == ["real_val_inputs.csv", "real_val_inputs_qslim",
                                                     "real_val_inputs_subset"]  # nothing of the other parts


def test_make_real_data_writes_subset_pairs_whose_coarse_vertices_are_fine_vertices(source, tmp_path, monkeypatch):
    folder, table = source
    monkeypatch.setattr(datasets, "REAL_SUBSET_PAIRS", (3, 600, 0.2))
    monkeypatch.setattr(datasets, "REAL_WARPED_PAIRS", (2, 1))
    counts, _ = make_real_data(tmp_path / "subset", [folder], levels=1, split=table, workers=1,
                               sets=["real_subset_pairs"])
    assert counts == {"real_subset_train": 3, "real_subset_warped_train": 2}  # the ball; the val mesh is too small
    V_ball, F_ball = load_mesh(folder / "ball.off")
    Vn = normalize_unit_cube(V_ball, authors=True)[0]
    sizes = []
    for k in range(3):
        pair = load_training_set(tmp_path / "subset" / "real_subset_train" / f"ball_subset_{k:03d}.npz")[0]
        assert np.array_equal(pair.gt[:len(pair.V)], pair.V) and len(pair.gt) == len(pair.gt_level(1))
        assert cKDTree(Vn).query(pair.V)[0].max() < 1e-6  # fine vertices, in the fine mesh's unit cube
        sizes.append(len(pair.F))
    assert all(480 <= n <= 720 for n in sizes) and len(set(sizes)) == 3
    for copy in range(2):  # a warped copy's pairs: vertices of that copy of the ball, in its unit cube
        pair = load_training_set(tmp_path / "subset" / "real_subset_warped_train" / f"ball_warp{copy}_subset_000.npz")[0]
        W = warped_copy(V_ball, np.random.default_rng([copy, zlib.crc32(b"ball")]))
        assert cKDTree(normalize_unit_cube(W, authors=True)[0]).query(pair.V)[0].max() < 1e-6
        assert cKDTree(Vn).query(pair.V)[0].max() > 1e-2 and 480 <= len(pair.F) <= 720  # not the ball's own
    assert "ball.off,train," in (tmp_path / "subset" / "real_subset_pairs.csv").read_text()
    monkeypatch.setattr(datasets, "REAL_SUBSET_PAIRS", (1, 2000, 0.0))  # more faces than the ball has
    counts, skipped = make_real_data(tmp_path / "more", [folder], levels=1, split=table, workers=1,
                                     sets=["real_subset_pairs"])
    assert counts == {"real_subset_train": 0, "real_subset_warped_train": 0}
    assert ("ball (2000 faces)", "subset decimation to 2000 faces stopped at 1280 faces; no pair of this decimation "
            "is written") in skipped
    assert "ball (2000 faces),,subset decimation" in (tmp_path / "more" / "real_subset_pairs.csv").read_text()


def test_a_decimation_that_stops_short_is_refused_before_its_ground_truth_is_mapped(tmp_path):
    V, F = wavy_cylinder(n=6, m=4)  # 48 faces: a tube of two 6-vertex loops keeps 6 faces at least
    with pytest.raises(MeshError, match=r"tube: SSP decimation stopped at 6 faces \(target 4\)"):
        with pytest.warns(UserWarning, match="decimation stopped"):
            make_placed_pairs(V, F, 4, levels=1, name="tube", progress=False, max_miss=0.02)
    assert len(make_placed_pairs(V, F, 12, levels=1, progress=False, max_miss=0.02)["surface"].F) == 11  # one below
    folder = tmp_path / "meshes"
    folder.mkdir()
    save_mesh(folder / "tube.off", V, F)
    table = write_table(tmp_path / "split.csv", [("tube.off", "tube", "train", len(F), _boundary_edges(F), "")])
    counts, skipped = make_real_data(tmp_path / "real", [folder], n_faces=4, pairs=1, levels=1, sets=["real_pairs"],
                                     split=table, workers=1, seed=3)
    assert counts == {"real_open_train": 0}
    assert len(skipped) == 1 and skipped[0][0] == "tube (seed 3)", skipped
    assert "SSP decimation stopped at 6 faces" in skipped[0][1] and "no pair of this decimation is written" in skipped[0][1]


def test_the_installed_corpus_matches_the_split_table():
    """CGAL's data set and PyMeshLab's samples, where installed: every mesh the table names reads as it says."""
    if not CGAL_DATA.is_file():
        pytest.skip(f"{CGAL_DATA} is absent: the real-mesh corpus needs `apt-get install libcgal-demo`")
    sources = default_sources()
    split = read_split()
    meshes, skipped = read_corpus(sources, {"train": 1000, "val": 1000, "test": 1600})
    found = {m.entry.file for m in meshes} | {where.split("/")[-1] for where, _ in skipped}
    expected = {entry.file for entry in split.values()
                if len(sources) > 1 or not entry.file.endswith(".obj")}  # PyMeshLab's are OBJ
    assert expected <= found, sorted(expected - found)
    for where, why in skipped:
        name = where.split("/")[-1]
        if name in split:  # skipped only as the table says: unused, or too small for its set
            assert why.startswith("unused: ") or split[name].faces < 1600, (name, why)
    kept = {(m.entry.split, m.closed) for m in meshes}
    assert kept == {(s, c) for s in ("train", "val", "test") for c in (True, False)}
    assert all(not is_held_out(m.entry.file) for m in meshes if m.entry.split != "test")
