from pathlib import Path

import numpy as np
import pytest

from nmr_lite.mesh import boundary_loops, denormalize, MeshError, non_manifold_vertices, normalize_unit_cube, validate_mesh
from nmr_lite.mesh_io import load_mesh, save_mesh

TETRA_V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
TETRA_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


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


def test_out_of_range_index():
    with pytest.raises(MeshError, match="out of range"):
        validate_mesh(TETRA_V, np.vstack([TETRA_F[:3], [[1, 2, 7]]]), "x")


def test_zero_area_face():
    V = TETRA_V.copy()
    V[3] = [0.5, 0.5, 0.0]  # on the plane and the line through 1 and 2: face (1, 2, 3) collapses
    with pytest.raises(MeshError, match="zero-area"):
        validate_mesh(V, TETRA_F, "flat")


def test_non_manifold_edge():
    # two tetrahedra sharing the edge (0, 1): four faces on one edge
    V = np.vstack([TETRA_V, [[0.2, -1, -1], [0.3, -1, 0.5]]])
    F = np.vstack([TETRA_F, np.where(TETRA_F == 2, 4, np.where(TETRA_F == 3, 5, TETRA_F))])
    with pytest.raises(MeshError, match="non-manifold edges"):
        validate_mesh(V, F, "fan")


def test_non_manifold_vertex():
    # two tetrahedra sharing only vertex 0
    V = np.vstack([TETRA_V, -TETRA_V[1:]])
    second = np.where(TETRA_F == 0, 0, TETRA_F + 3)[:, [0, 2, 1]]  # mirrored, so flip orientation
    F = np.vstack([TETRA_F, second])
    assert non_manifold_vertices(F).tolist() == [0]
    with pytest.raises(MeshError, match="non-manifold vertices"):
        validate_mesh(V, F, "bowtie")


OPEN_V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0], [1, 1, 1], [0.5, -1, 1]])


@pytest.mark.parametrize("faces, message", [
    ([[0, 1, 2], [0, 3, 4]], "non-manifold vertices"),  # two triangles touching at vertex 0: a bowtie on the boundary
    ([[0, 1, 2], [1, 5, 2], [0, 3, 4], [0, 4, 6]], "non-manifold vertices"),  # two open fans at vertex 0
    ([[0, 1, 2], [1, 0, 4], [0, 1, 5]], "non-manifold edges"),  # three faces on the edge (0, 1)
    ([[0, 1, 2], [0, 1, 4]], "inconsistent face orientation"),  # both traverse 0 -> 1
])
def test_boundaries_allowed_non_manifold_still_refused(faces, message):
    used = np.unique(faces)  # the vertices these faces use, renumbered in order
    with pytest.raises(MeshError, match=message) as info:
        validate_mesh(OPEN_V[used], np.searchsorted(used, faces), "m.obj", allow_boundary=True)
    if message.startswith("non-manifold"):
        assert "repair it first" in str(info.value) and "fTetWild" in str(info.value)


def test_a_closed_fan_and_an_open_one_at_one_vertex_are_refused():
    """A tetrahedron and a triangle sharing vertex 0: closed and open fans at one vertex."""
    V = np.vstack([TETRA_V, [[-1, -1, 0], [-1, 0, -1]]])
    F = np.vstack([TETRA_F, [[0, 4, 5]]])
    assert non_manifold_vertices(F).tolist() == [0]
    with pytest.raises(MeshError, match="non-manifold vertices"):
        validate_mesh(V, F, "m.obj", allow_boundary=True)


def test_open_meshes_pass_only_where_allowed():
    V, F = TETRA_V, TETRA_F[:3]
    validate_mesh(V, F, "open.obj", allow_boundary=True)
    assert len(non_manifold_vertices(F)) == 0
    with pytest.raises(MeshError, match=r"open.obj: 3 boundary edges \(first: \[1, 2\]\); the mesh is not closed. NMR needs"):
        validate_mesh(V, F, "open.obj")


def test_closed_meshes_pass(closed_mesh):
    name, V, F = closed_mesh
    validate_mesh(V, F, name)
    assert len(non_manifold_vertices(F)) == 0


def test_missing_and_unsupported(tmp_path):
    with pytest.raises(MeshError, match="no such file"):
        load_mesh(tmp_path / "nothing.obj")
    (tmp_path / "a.xyz").write_text("1 2 3\n")
    with pytest.raises(MeshError, match="unsupported format"):
        load_mesh(tmp_path / "a.xyz")


def test_normalize_unit_cube_matches_authors_float32():
    rng = np.random.default_rng(1)
    V = rng.normal(size=(50, 3)) * [3, 1, 2] + 10
    Vn, offset, scale = normalize_unit_cube(V, authors=True)
    V32 = V.astype(np.float32)
    expected = (V32 - V32.min(0)) / (V32 - V32.min(0)).max()
    assert Vn.dtype == np.float32 and np.array_equal(Vn, expected)
    assert Vn.min() == 0 and Vn.max() == 1
    assert np.allclose(denormalize(Vn, offset, scale), V, atol=1e-5 * np.abs(V).max())
