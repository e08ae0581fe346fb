"""Reading and writing mesh files: round trips, bad files named, open meshes read."""

from pathlib import Path

import numpy as np
import pytest
import trimesh

from nmr_lite.mesh.checks import boundary_loops, MeshError, validate_mesh
from nmr_lite.mesh.io import load_mesh, save_mesh
from nmr_lite.data.shapes import TEST_SHAPES
from tests.fixtures import TETRA_F, TETRA_V


def write_obj(path, V, faces):
    lines = [f"v {x} {y} {z}" for x, y, z in V] + ["f " + " ".join(str(i + 1) for i in f) for f in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_load_roundtrip_keeps_order(tmp_path, closed_mesh):
    name, V, F = closed_mesh
    for suffix in (".obj", ".ply", ".off", ".stl"):
        path = tmp_path / f"{name}{suffix}"
        save_mesh(path, V, F)
        V2, F2 = load_mesh(path)
        if suffix == ".stl":  # STL stores triangle soups: trimesh must merge, order may change
            assert len(F2) == len(F)
            continue
        assert np.allclose(V2, V, atol=1e-6) and np.array_equal(F2, F)


@pytest.mark.parametrize(
    "faces, V, message",
    [
        ([], TETRA_V, "no faces"),
        ([[0, 1, 2, 3], [0, 1, 3], [0, 3, 2], [1, 2, 3]], TETRA_V, "non-triangle"),
        (TETRA_F, np.vstack([TETRA_V[:3], [np.nan, 0, 1]]), "NaN"),
        (np.vstack([TETRA_F[:3], [[1, 3, 2]]]), TETRA_V, "inconsistent face orientation"),
        (TETRA_F, np.vstack([TETRA_V, [[5, 5, 5]]]), "unreferenced"),
    ],
)
def test_load_rejects_bad_files(tmp_path, faces, V, message):
    path = write_obj(tmp_path / "bad.obj", V, faces)
    with pytest.raises(MeshError, match=message) as info:
        load_mesh(path)
    assert "bad.obj" in str(info.value)


def test_load_reads_open_meshes_and_validation_without_boundaries_refuses_them(tmp_path):
    V, F = load_mesh(write_obj(tmp_path / "open.obj", TETRA_V, TETRA_F[:3]))
    assert np.array_equal(F, TETRA_F[:3])
    with pytest.raises(MeshError, match="3 boundary edges.*not closed"):
        validate_mesh(V, F, "open.obj")


def test_load_reads_the_shipped_open_test_meshes():
    folder = Path(__file__).resolve().parents[1] / "data_small" / "test_open"
    paths = sorted(folder.glob("mask*.ply"))
    assert paths, f"no mask*.ply in {folder}"
    for path in paths:
        V, F = load_mesh(path)
        assert len(boundary_loops(F)) == 3, path  # the mask's rim and its two eye holes


def test_the_shipped_closed_test_meshes_read_back_from_an_exporters_obj(tmp_path):
    # data_small/test is binary PLY; trimesh's OBJ of the same arrays (a comment line, 8 decimals) reads back equal
    folder = Path(__file__).resolve().parents[1] / "data_small" / "test"
    paths = sorted(folder.glob("*.ply"))
    assert len(paths) == 2 * len(TEST_SHAPES), f"{len(paths)} PLY files in {folder}"
    for path in paths:
        V, F = load_mesh(path, validate=path.stem.endswith("_coarse"))
        obj = tmp_path / f"{path.stem}.obj"
        obj.write_text(trimesh.Trimesh(V, F, process=False).export(file_type="obj"))
        V2, F2 = load_mesh(obj, validate=False)
        assert np.array_equal(V2, V) and np.array_equal(F2, F), path


def test_missing_and_unsupported(tmp_path):
    with pytest.raises(MeshError, match="no such file"):
        load_mesh(tmp_path / "nothing.obj")
    (tmp_path / "a.xyz").write_text("1 2 3\n")
    with pytest.raises(MeshError, match="unsupported format"):
        load_mesh(tmp_path / "a.xyz")
