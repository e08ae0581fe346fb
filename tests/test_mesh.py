"""Mesh validation and queries: what is refused and named, the unit cube, boundary loops."""

import numpy as np
import pytest
import trimesh

from nmr_lite.nmr.connectivity import opposite_vertex_dict
from nmr_lite.mesh.checks import boundary_loops, denormalize, MeshError, non_manifold_vertices, normalize_unit_cube, validate_mesh
from tests.fixtures import boundary_edges, compact, LOOPS, TETRA_F, TETRA_V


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
        assert "Repair it first" in str(info.value) and "fTetWild" in str(info.value)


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
    with pytest.raises(MeshError, match=r"open.obj: 3 boundary edges \(first: vertices \[1, 2\], 0-based\); the mesh is not closed. Repair it"):
        validate_mesh(V, F, "open.obj")


def test_without_manifold_only_what_every_triangle_soup_needs_is_checked():
    """Three faces on one edge, a bowtie, a face flipped: what midpoint subdivision refines as it is."""
    V = np.vstack([OPEN_V, [[0.5, 0.5, -1]]])
    F = [[0, 1, 2], [1, 0, 4], [0, 1, 5], [0, 3, 7], [1, 2, 7], [0, 6, 3]]
    validate_mesh(V, F, "soup.obj", manifold=False)
    with pytest.raises(MeshError, match="non-manifold edges .* midpoint refines it$"):
        validate_mesh(V, F, "soup.obj", allow_boundary=True, manifold_hint="midpoint refines it")
    with pytest.raises(MeshError, match="unreferenced vertices"):  # still refused: 6 is used by no face
        validate_mesh(V, F[:5], "soup.obj", manifold=False)


def test_closed_meshes_pass(closed_mesh):
    name, V, F = closed_mesh
    validate_mesh(V, F, name)
    assert len(non_manifold_vertices(F)) == 0


def test_normalize_unit_cube_matches_authors_float32():
    rng = np.random.default_rng(1)
    V = rng.normal(size=(50, 3)) * [3, 1, 2] + 10
    Vn, offset, scale = normalize_unit_cube(V, authors=True)
    V32 = V.astype(np.float32)
    expected = (V32 - V32.min(0)) / (V32 - V32.min(0)).max()
    assert Vn.dtype == np.float32 and np.array_equal(Vn, expected)
    assert Vn.min() == 0 and Vn.max() == 1
    assert np.allclose(denormalize(Vn, offset, scale), V, atol=1e-5 * np.abs(V).max())


# ---------------------------------------------------------------- boundary loops


def _walk_loops(F):
    """The boundary loops by an explicit walk over the twinless half-edges (the loop twin of boundary_loops)."""
    opposite = opposite_vertex_dict(F)
    after = {i: j for i, j in opposite if (j, i) not in opposite}
    loops, seen = [], set()
    for start in sorted(after):
        if start not in seen:
            loop = [start]
            while after[loop[-1]] != start:
                loop.append(after[loop[-1]])
            seen.update(loop)
            loops.append(loop)
    return loops


def test_open_meshes_are_valid_with_boundaries_allowed(open_mesh):
    name, V, F = open_mesh
    validate_mesh(V, F, name, allow_boundary=True)
    assert len(boundary_loops(F)) == LOOPS[name]


def test_boundary_loops_follow_the_twinless_half_edges(open_mesh):
    _, _, F = open_mesh
    loops = boundary_loops(F)
    assert [loop.tolist() for loop in loops] == _walk_loops(F)
    assert all(loop.dtype == np.int64 for loop in loops)
    edges = {tuple(sorted((int(a), int(b)))) for loop in loops for a, b in zip(loop, np.roll(loop, -1))}
    assert edges == boundary_edges(F)


def test_boundary_loops_on_holes_in_a_sphere():
    """Random holes (the one-rings of random vertices) in an icosphere: one loop per hole, as the walk finds."""
    ico = trimesh.creation.icosphere(3)
    rng = np.random.default_rng(1)
    checked = 0
    for _ in range(30):
        centres = rng.choice(len(ico.vertices), rng.integers(1, 12), replace=False)
        V, F = compact(ico.vertices, ico.faces[~np.isin(ico.faces, centres).any(axis=1)])
        try:
            validate_mesh(V, F, allow_boundary=True)  # holes that touch make bowtie vertices: skipped
        except ValueError:
            continue
        assert [loop.tolist() for loop in boundary_loops(F)] == _walk_loops(F)
        checked += 1
    assert checked > 20 and boundary_loops(ico.faces) == []
