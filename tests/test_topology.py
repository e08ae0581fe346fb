import numpy as np
import pytest

from nmr_lite.topology import (
    edge_topology,
    half_flaps,
    half_flaps_explicit,
    midpoint_subdivide,
    midpoint_subdivide_explicit,
    new_vertex_half_flaps,
    new_vertex_half_flaps_explicit,
    subdivision_barycentric,
    subdivision_levels,
    vertex_valence,
)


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
    """A single triangle: every half-edge is on the boundary, so no face lies across it (more: test_boundary.py)."""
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


def test_subdivision_barycentric_refuses_an_unused_vertex_and_a_repeated_corner():
    with pytest.raises(ValueError, match=r"vertex 1 is in no face \(1 of 4 vertices are unused\)"):
        subdivision_barycentric(np.array([[0, 2, 3]]), 1)
    with pytest.raises(ValueError, match=r"face 1 repeats a vertex: \[2, 2, 1\]"):
        subdivision_barycentric(np.array([[0, 1, 2], [2, 2, 1]]), 1)
