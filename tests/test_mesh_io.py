"""Reading and writing mesh files: round trips, bad files named, open meshes read."""

from pathlib import Path

import warnings

import numpy as np
import pytest
import trimesh

from nmr_lite.mesh.checks import boundary_loops, MeshError, Note, validate_mesh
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


SQUARE_AND_ROOF = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 1.5, 0]]), [[3, 2, 4], [0, 1, 2, 3]]


def polygon_files(folder):
    """The square-and-roof (a triangle, then a quad) as OBJ, OFF, ASCII PLY and binary PLY, with a colour each."""
    V, faces = SQUARE_AND_ROOF
    rows = [f"{x} {y} {z}" for x, y, z in V]
    polygons = [f"{len(f)} " + " ".join(map(str, f)) for f in faces]
    header = ("ply\nformat {} 1.0\nelement vertex 5\nproperty double x\nproperty double y\nproperty double z\n"
              "property uchar red\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n")
    (folder / "m.obj").write_text("".join(f"v {r}\nvn 0 0 1\n" for r in rows)
                                  + "".join("f " + " ".join(f"{i + 1}//1" for i in f) + "\n" for f in faces))
    (folder / "m.off").write_text("COFF\n5 2 0\n" + "".join(f"{r} 255 0 0 255\n" for r in rows)
                                  + "".join(f"{p}\n" for p in polygons))
    (folder / "m.ply").write_text(header.format("ascii") + "".join(f"{r} 7\n" for r in rows)
                                  + "".join(f"{p}\n" for p in polygons))
    binary = b"".join(np.array(v, "<f8").tobytes() + b"\x07" for v in V) + b"".join(
        np.uint8(len(f)).tobytes() + np.array(f, "<i4").tobytes() for f in faces)
    (folder / "b.ply").write_bytes(header.format("binary_little_endian").encode() + binary)
    return [folder / name for name in ("m.obj", "m.off", "m.ply", "b.ply")]


def test_polygons_are_fanned_in_file_order_with_one_note_and_unread_attributes_named(tmp_path):
    for path in polygon_files(tmp_path):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            V, F = load_mesh(path)
        notes = [str(w.message) for w in caught if issubclass(w.category, Note)]
        assert np.array_equal(V, SQUARE_AND_ROOF[0]), path
        assert F.tolist() == [[3, 2, 4], [0, 1, 2], [0, 2, 3]], path  # the quad's two triangles where it was
        assert notes[0] == f"{path}: 1 of 2 faces had more than 3 corners: fanned into 2 triangles", path
        assert len(notes) == 2 and notes[1].startswith(f"{path}: ") and notes[1].endswith(" not read"), notes
        assert {"m.obj": "normals", "m.off": "vertex colours", "m.ply": "red", "b.ply": "red"}[path.name] in notes[1]


def test_polygons_are_refused_when_not_triangulated(tmp_path):
    for path, where in zip(polygon_files(tmp_path), (":12:", ":face 1:", ":face 1:", ":face 1:")):  # OBJ: its line
        with pytest.raises(MeshError, match=f"{where} non-triangle face \\(4 corners\\)"):
            load_mesh(path, triangulate=False)


def test_a_triangle_mesh_reads_without_a_note(tmp_path):
    save_mesh(tmp_path / "t.ply", TETRA_V, TETRA_F)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.array_equal(load_mesh(tmp_path / "t.ply")[1], TETRA_F)


ICO = trimesh.creation.icosphere(2)


@pytest.mark.parametrize("kind", ["ascii PLY", "binary PLY", "OFF", "binary STL"])
@pytest.mark.parametrize("change", [-1, +1, 10 ** 9])
def test_declared_counts_are_checked_in_both_directions(tmp_path, kind, change):
    """A header that declares fewer faces than the file holds, more, or far more: refused, naming the file."""
    path = tmp_path / {"OFF": "m.off", "binary STL": "m.stl"}.get(kind, "m.ply")
    if kind == "binary STL":
        data = trimesh.exchange.stl.export_stl(ICO)
        path.write_bytes(data[:80] + (len(ICO.faces) + change).to_bytes(4, "little") + data[84:])
    elif kind == "OFF":
        text = trimesh.exchange.off.export_off(ICO)
        path.write_text(text.replace(f" {len(ICO.faces)} ", f" {len(ICO.faces) + change} ", 1))
    else:
        data = trimesh.exchange.ply.export_ply(ICO, encoding="ascii" if kind == "ascii PLY" else "binary")
        path.write_bytes(data.replace(f"element face {len(ICO.faces)}".encode(),
                                      f"element face {len(ICO.faces) + change}".encode(), 1))
    with pytest.raises(MeshError, match=str(path)) as info:
        load_mesh(path)
    assert any(word in str(info.value) for word in ("declare", "truncated")), info.value


@pytest.mark.parametrize("text, message", [
    ("", "not an OFF file"),
    ("OFF\n", "needs the vertex and face counts"),
    ("OFF\n3 x 0\n", "needs the vertex and face counts"),
    ("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n", "declares 4 corners and has 3 indices"),
    ("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1\n3 0 1 2\n", r"vertex 2 \(0-based\) has 2 numbers; OFF vertices have 3"),
    ("COFF\n3 1 0\n0 0 0 1 1 1\n1 0 0 1 1 1\n0 1 0\n3 0 1 2\n", "has 3 numbers; COFF vertices have 6 or 7"),
    ("OFF\n3 1 x\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "at most the edge count"),
    ("4OFF\n3 1 0\n", "not an OFF file"),
])
def test_broken_off_files_are_named(tmp_path, text, message):
    path = tmp_path / "m.off"
    path.write_text(text)
    with pytest.raises(MeshError, match=message):
        load_mesh(path)


def test_undecodable_and_headless_files_are_named(tmp_path):
    (tmp_path / "g.off").write_bytes(b"\x1f\x8b\x08\x00\xff\xfe")
    with pytest.raises(MeshError, match="not a text OFF file"):
        load_mesh(tmp_path / "g.off")
    (tmp_path / "h.ply").write_text(trimesh.exchange.ply.export_ply(ICO, encoding="ascii").decode().replace("end_header", ""))
    with pytest.raises(MeshError, match="no end_header"):
        load_mesh(tmp_path / "h.ply")
