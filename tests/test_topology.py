import numpy as np
import pytest

from nmr_lite.nmr.connectivity import edge_topology, half_edge_twins, half_flaps, half_flaps_explicit, vertex_valence
from nmr_lite.mesh.checks import boundary_loops, validate_mesh
from nmr_lite.nmr.topology import (
    midpoint_subdivide,
    midpoint_subdivide_explicit,
    new_vertex_half_flaps,
    new_vertex_half_flaps_explicit,
    new_vertex_rings,
    subdivision_barycentric,
    subdivision_levels,
)
from tests.fixtures import boundary_edges, LOOPS, MESHES


def test_edge_topology_order_matches_numpy_unique(closed_mesh):
    _, _, F = closed_mesh
    E, FE = edge_topology(F)
    pairs = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    expected, inverse = np.unique(pairs, axis=0, return_inverse=True)
    assert np.array_equal(E, expected)
    assert np.array_equal(FE, inverse.reshape(3, -1).T)


def test_midpoint_explicit_and_vectorized_agree(closed_mesh):
    _, V, F = closed_mesh
    V1, F1, S = midpoint_subdivide(V, F)
    V2, F2, S2 = midpoint_subdivide_explicit(V, F)
    assert np.array_equal(V1, V2) and np.array_equal(F1, F2)
    assert abs(S - S2).max() == 0


def test_midpoint_structure(closed_mesh):
    _, V, F = closed_mesh
    E, _ = edge_topology(F)
    V1, F1, S = midpoint_subdivide(V, F)
    assert V1.shape == (len(V) + len(E), 3) and F1.shape == (4 * len(F), 3)
    assert np.array_equal(V1[: len(V)], V)  # old vertices keep their indices
    assert np.allclose(S @ V, V1)
    assert np.allclose(V1[len(V):], (V[E[:, 0]] + V[E[:, 1]]) / 2)
    valence = vertex_valence(F1)
    assert np.all(valence[len(V):] == 6)  # every new vertex has valence 6
    assert np.array_equal(valence[: len(V)], vertex_valence(F))
    # Euler characteristic is preserved
    assert len(V) - len(E) + len(F) == len(V1) - len(edge_topology(F1)[0]) + len(F1)


def test_face_order_follows_the_authors():
    F = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])
    _, F1, _ = midpoint_subdivide(np.eye(4, 3), F)
    E, FE = edge_topology(F)
    a, b, c = F[0]
    ab, bc, ca = FE[0] + 4
    assert F1[0].tolist() == [a, ab, ca]
    assert F1[4].tolist() == [b, bc, ab]
    assert F1[8].tolist() == [c, ca, bc]
    assert F1[12].tolist() == [bc, ca, ab]


def test_half_flaps_loop_and_vectorized_agree(closed_mesh):
    _, _, F = closed_mesh
    assert np.array_equal(half_flaps(F), half_flaps_explicit(F))


def test_half_flap_definition(closed_mesh):
    _, _, F = closed_mesh
    faces = {tuple(np.roll(f, r)) for f in F.tolist() for r in range(3)}
    for i, j, k, l in half_flaps(F).tolist():
        assert (i, j, k) in faces and (j, i, l) in faces


def test_new_vertex_half_flaps(closed_mesh):
    _, V, F = closed_mesh
    E, FE = edge_topology(F)
    flaps = new_vertex_half_flaps(F, E, FE)
    assert np.array_equal(flaps, new_vertex_half_flaps_explicit(F, E))
    assert flaps.shape == (len(E), 6, 4)
    assert np.array_equal(flaps[:, :, 0], np.repeat(len(V) + np.arange(len(E))[:, None], 6, axis=1))
    _, F1, _ = midpoint_subdivide(V, F)
    # the six are exactly the half-flaps of the subdivided mesh that leave the new vertices
    all_flaps = half_flaps(F1)
    expected = {tuple(h) for h in all_flaps.tolist() if h[0] >= len(V)}
    assert {tuple(h) for h in flaps.reshape(-1, 4).tolist()} == expected
    # ring order: the first target is the edge's lower end, the fourth its upper end
    assert np.array_equal(flaps[:, 0, 1], E[:, 0]) and np.array_equal(flaps[:, 3, 1], E[:, 1])


def test_subdivision_levels(closed_mesh):
    _, V, F = closed_mesh
    levels = subdivision_levels(F, 3)
    Vl, Fl = V, F
    for level in levels:
        Vl, Fl, _ = midpoint_subdivide(Vl, Fl)
        assert np.array_equal(level.faces, Fl)
        assert level.flaps.shape == (len(level.edges), 6, 4)
    assert len(levels[-1].faces) == 64 * len(F)


def test_half_flaps_of_an_open_mesh_mark_the_missing_corner():
    """A single triangle: every half-edge is on the boundary, so no face lies across it (more: the tests of meshes with boundary below)."""
    F = np.array([[0, 1, 2]])
    assert half_flaps(F).tolist() == [[0, 1, 2, -1], [1, 2, 0, -1], [2, 0, 1, -1]]
    assert np.array_equal(half_flaps(F), half_flaps_explicit(F))


def _neighbour_counts(F):
    """The number of distinct vertices sharing a face with each vertex, by sets."""
    neighbours = {}
    for face in np.asarray(F).tolist():
        for v in face:
            neighbours.setdefault(v, set()).update(set(face) - {v})
    return [len(neighbours[v]) for v in range(len(neighbours))]


def test_vertex_valence_counts_neighbours_with_and_without_a_boundary(closed_mesh):
    _, _, F = closed_mesh
    assert vertex_valence(F).tolist() == _neighbour_counts(F) == np.bincount(F.ravel()).tolist()  # closed: faces
    k = 5
    fan = np.array([[0, 1 + j, 1 + (j + 1) % k] for j in range(k)])  # a centre and its ring: the ring is the rim
    strip = np.array([[0, 1, 2], [2, 1, 3], [2, 3, 4]])  # three triangles in a row
    for F in (fan, strip, F[1:], np.array([[0, 1, 2]])):
        assert vertex_valence(F).tolist() == _neighbour_counts(F)
    assert vertex_valence(fan).tolist() == [5] + [3] * 5  # a rim vertex: two faces, three neighbours


def test_vertex_valence_counts_neighbours_on_open_meshes(open_mesh):
    name, _, F = open_mesh
    valence = vertex_valence(F)
    assert valence.tolist() == _neighbour_counts(F), name
    rim = np.unique(list(boundary_edges(F)))
    assert np.array_equal(valence[rim], np.bincount(F.ravel())[rim] + 1), name  # a rim vertex: one more than faces


def test_subdivision_barycentric_refuses_an_unused_vertex_and_a_repeated_corner():
    with pytest.raises(ValueError, match=r"vertex 1 is in no face \(1 of 4 vertices are unused\)"):
        subdivision_barycentric(np.array([[0, 2, 3]]), 1)
    with pytest.raises(ValueError, match=r"face 1 repeats a vertex: \[2, 2, 1\]"):
        subdivision_barycentric(np.array([[0, 1, 2], [2, 2, 1]]), 1)


# ---------------------------------------------------------------- meshes with boundary


def test_twins_are_minus_one_exactly_on_the_boundary(open_mesh):
    _, _, F = open_mesh
    twin = half_edge_twins(F)
    inside = twin >= 0
    assert np.array_equal(twin[twin[inside]], np.flatnonzero(inside))
    assert int((~inside).sum()) == len(boundary_edges(F))  # one twinless half-edge per boundary edge


def test_midpoint_subdivision_of_open_meshes(open_mesh):
    name, V, F = open_mesh
    V1, F1, S = midpoint_subdivide(V, F)
    V2, F2, S2 = midpoint_subdivide_explicit(V, F)
    assert np.array_equal(V1, V2) and np.array_equal(F1, F2) and abs(S - S2).max() == 0
    E, _ = edge_topology(F)
    assert np.allclose(S @ V, V1) and len(F1) == 4 * len(F)
    assert len(V) - len(E) + len(F) == len(V1) - len(edge_topology(F1)[0]) + len(F1)  # Euler characteristic
    validate_mesh(V1, F1, name, allow_boundary=True)
    coarse, fine = boundary_loops(F), boundary_loops(F1)
    assert len(fine) == len(coarse) == LOOPS[name]
    assert sorted(map(len, fine)) == sorted(2 * len(loop) for loop in coarse)  # every boundary edge splits in two
    # old boundary vertices stay on the boundary, and every second fine boundary vertex is an old one
    assert set(np.concatenate(fine).tolist()) >= set(np.concatenate(coarse).tolist())


def test_half_flaps_of_boundary_half_edges_mark_the_missing_corner(open_mesh):
    _, _, F = open_mesh
    flaps = half_flaps(F)
    assert np.array_equal(flaps, half_flaps_explicit(F))
    rim = half_edge_twins(F) < 0
    assert np.all(flaps[rim, 3] == -1) and np.all(flaps[~rim] >= 0)
    faces = {tuple(np.roll(f, r)) for f in F.tolist() for r in range(3)}
    for i, j, k, l in flaps.tolist():
        assert (i, j, k) in faces and (l == -1 or (j, i, l) in faces)


def test_new_vertex_rings_and_half_flaps_on_open_meshes(open_mesh):
    _, V, F = open_mesh
    E, FE = edge_topology(F)
    n = len(V)
    ring, used = new_vertex_rings(F, E, FE)
    flaps = new_vertex_half_flaps(F, E, FE)
    assert ring.shape == used.shape == (len(E), 6) and ring.dtype == np.int64 and used.dtype == bool
    assert np.array_equal(flaps, new_vertex_half_flaps_explicit(F, E))
    assert np.array_equal(flaps[:, :, 1], ring) and np.array_equal(used, ring >= 0)
    assert np.all(flaps[:, :, 0] == n + np.arange(len(E))[:, None])
    # six slots on an interior edge, four on a boundary edge: a, b and the midpoints of the one face's other edges
    rim = np.array([tuple(e) in boundary_edges(F) for e in E.tolist()])
    assert np.array_equal(used.sum(axis=1), np.where(rim, 4, 6))
    assert np.array_equal(ring[:, 0], E[:, 0]) and np.array_equal(ring[:, 3], E[:, 1])
    empty = ~used
    assert not empty[:, [0, 3]].any() and np.all(empty[:, 1] == empty[:, 2]) and np.all(empty[:, 4] == empty[:, 5])
    assert np.all(flaps[empty][:, 1:] == -1)
    # the used slots are exactly the neighbours of the new vertex in the subdivided mesh, in counter-clockwise order
    _, F1, _ = midpoint_subdivide(V, F)
    faces = {tuple(np.roll(f, r)) for f in F1.tolist() for r in range(3)}
    for e in range(len(E)):
        m = n + e
        neighbours = set(F1[(F1 == m).any(axis=1)].ravel().tolist()) - {m}
        assert set(ring[e][used[e]].tolist()) == neighbours
        for t in range(6):
            if used[e, t] and used[e, (t + 1) % 6]:
                assert (m, ring[e, t], ring[e, (t + 1) % 6]) in faces
    # and the used half-flaps are the subdivided mesh's half-flaps leaving new vertices, plus, along the
    # boundary, the reverse (j, i, -1, k) of each twinless half-flap (i, j, k, -1) that enters one
    fine = half_flaps(F1).tolist()
    expected = {tuple(h) for h in fine if h[0] >= n} | {(j, i, -1, k) for i, j, k, l in fine if j >= n and l == -1}
    assert {tuple(h) for h in flaps[used].tolist()} == expected


def test_the_boundary_edge_of_one_triangle():
    """Triangle (0, 1, 2): new vertex 3 on (0, 1) has the neighbours 0, m(2, 0) = 4, m(1, 2) = 5 and 1."""
    F = np.array([[0, 1, 2]])
    ring, _ = new_vertex_rings(F, *edge_topology(F))
    assert ring[0].tolist() == [0, -1, -1, 1, 5, 4]
    flaps = new_vertex_half_flaps(F, *edge_topology(F))
    assert flaps[0, 0].tolist() == [3, 0, -1, 4]  # 3 -> 0 runs along the boundary: no face on its left
    assert flaps[0, 3].tolist() == [3, 1, 5, -1]  # 3 -> 1: no face on its right


def test_subdivision_levels_of_open_meshes(open_mesh):
    _, V, F = open_mesh
    Vl, Fl = V, F
    for level in subdivision_levels(F, 3):
        assert np.array_equal(level.flaps, new_vertex_half_flaps(Fl, *edge_topology(Fl)))
        Vl, Fl, _ = midpoint_subdivide(Vl, Fl)
        assert np.array_equal(level.faces, Fl)


def test_closed_meshes_have_no_boundary():
    for name, mesh in MESHES.items():
        F = np.asarray(mesh.faces)
        assert boundary_loops(F) == [] and np.all(half_edge_twins(F) >= 0), name
        assert new_vertex_rings(F, *edge_topology(F))[1].all(), name
