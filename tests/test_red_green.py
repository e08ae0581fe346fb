"""nmr_lite.adaptive.red_green: the topology of red-green refinement, its explicit twin, its invariants, its refusals."""

import numpy as np
import pytest

from nmr_lite.adaptive.red_green import (
    coarse_level,
    level_output_faces,
    level_red_green,
    output_faces,
    red_green,
    red_green_explicit,
    uniform_level,
)
from nmr_lite.arguments import ArgumentError
from nmr_lite.mesh.checks import boundary_loops, edge_face_incidence, validate_mesh
from nmr_lite.nmr.connectivity import edge_topology, half_edge_twins
from nmr_lite.nmr.topology import subdivision_levels
from tests.fixtures import TETRA_F, adaptive_shapes, midpoint_place

NAMES = sorted(adaptive_shapes())
LEVELS = 3


def random_levels(name, seed=0, fraction=0.15, levels=LEVELS):
    """``levels`` levels of red-green refinement by random marks, midpoint positions: [(F, green, level, P), ...]."""
    V, F = adaptive_shapes()[name]
    rng = np.random.default_rng(seed)
    out, green = [], None
    for _ in range(levels):
        level = red_green(F, rng.random(len(F)) < fraction, green)
        V = midpoint_place(V, F, level)
        out.append((F, green, level, V))
        F, green = level.faces, level.green
    return out


def is_closed(F):
    return not (edge_face_incidence(F)[1] == 1).any()


@pytest.mark.parametrize("name", NAMES)
def test_explicit_twin_agrees(name):
    rng = np.random.default_rng(1)
    for F, green, level, _ in random_levels(name, seed=1):
        marked = rng.random(len(F)) < 0.15
        a, b = red_green(F, marked, green), red_green_explicit(F, marked, green)
        for field, x, y in zip(a._fields, a, b):
            assert np.array_equal(np.asarray(x), np.asarray(y)), (name, field)


@pytest.mark.parametrize("name", NAMES)
def test_every_face_marked_is_midpoint_subdivision(name):
    _, F = adaptive_shapes()[name]
    uniform = subdivision_levels(F, 2)
    green = None
    for expected in uniform:
        level = red_green(F, np.ones(len(F), dtype=bool), green)
        assert np.array_equal(level.edges, expected.edges)
        assert np.array_equal(level.faces, expected.faces)
        assert np.array_equal(level.flaps, expected.flaps)
        assert level.n_coarse == expected.n_coarse and len(level.green) == 0
        F, green = level.faces, level.green


@pytest.mark.parametrize("name", NAMES)
def test_conforming_manifold_and_closed(name):
    V0, F0 = adaptive_shapes()[name]
    closed, loops = is_closed(F0), len(boundary_loops(F0))
    euler = len(V0) - len(edge_topology(F0)[0]) + len(F0)
    for _, _, level, V in random_levels(name, seed=2):
        F = level.faces
        validate_mesh(V, F, name, allow_boundary=not closed)  # edge-manifold, oriented, no repeated face
        counts = edge_face_incidence(F)[1]
        assert closed == (counts == 2).all()  # crack-free: every edge has two faces on a closed input
        assert len(boundary_loops(F)) == loops
        assert len(V) - len(edge_topology(F)[0]) + len(F) == euler  # no crack, no fold-over changes the topology
        assert len(np.unique(F)) == len(V)  # every vertex in a face: no hanging vertex
        assert np.isfinite(V).all()


@pytest.mark.parametrize("name", NAMES)
def test_new_vertices_sit_on_their_edges_and_old_ones_stay(name):
    for F, _, level, V in random_levels(name, seed=3):
        n = level.n_coarse
        assert len(V) == n + len(level.edges)
        a, b = level.edges.T
        assert np.allclose(V[n:], (V[a] + V[b]) / 2)
        assert np.isin(level.edges, F).all()


@pytest.mark.parametrize("name", NAMES)
def test_rings_are_neighbours_in_ring_order(name):
    for _, _, level, _ in random_levels(name, seed=4):
        E = edge_topology(level.faces)[0]
        edges = set(map(tuple, E.tolist()))
        ring = level.flaps[:, :, 1]
        centre = level.n_coarse + np.arange(len(ring))
        for m, r in zip(centre.tolist(), ring.tolist()):
            assert all((min(m, v), max(m, v)) in edges for v in r if v >= 0)
        valence = np.bincount(E.ravel(), minlength=centre[-1] + 1)[centre] if len(centre) else centre
        used = (ring >= 0).sum(axis=1)
        # every neighbour has a slot, but beside a corner child closed green in the same level (one left out,
        # on each side of the edge at most)
        assert np.isin(valence - used, [0, 1, 2]).all()
        flaps = level.flaps
        ordered = (flaps[:, :, 2] == np.roll(ring, -1, axis=1)) | (ring < 0)
        assert ordered.all()


@pytest.mark.parametrize("name", ["test/gear_coarse", "test_open/mask_coarse", "bipyramid8"])
def test_green_faces_are_never_split_further(name):
    levels = random_levels(name, seed=5, fraction=0.3, levels=4)
    for (_, _, before, _), (_, _, after, _) in zip(levels, levels[1:]):
        first, second = before.green.T
        assert not np.isin(after.parent, second).any()  # an undone pair: its faces map to its first child
        counts = np.bincount(after.parent, minlength=len(before.faces))[first]
        assert np.isin(counts, [2, 4, 5, 6]).all()  # green again, or the parent split red (corners closed green)


@pytest.mark.parametrize("name", ["test/rock_coarse", "test_open/cloth_coarse"])
def test_triangle_quality_stays_bounded(name):
    def smallest_angle(V, F):
        e = [V[F[:, (k + 1) % 3]] - V[F[:, k]] for k in range(3)]
        cos = [(-(e[k] * e[k - 1]).sum(1)) / np.linalg.norm(e[k], axis=1) / np.linalg.norm(e[k - 1], axis=1)
               for k in range(3)]
        return np.degrees(np.arccos(np.clip(np.max(cos, axis=0), -1, 1))).min()

    V, F = adaptive_shapes()[name]
    start = smallest_angle(V, F)
    for _, _, level, V in random_levels(name, seed=6, fraction=0.3, levels=5):
        assert smallest_angle(V, level.faces) >= start / 4  # a green of a green would halve it at every level


@pytest.mark.parametrize("name", ["test/blob_coarse", "test_open/terrain_coarse", "bipyramid5"])
def test_output_faces_counts_without_building(name):
    for F, green, level, _ in random_levels(name, seed=7):
        rng = np.random.default_rng(len(F))
        marked = rng.random(len(F)) < 0.2
        assert output_faces(F, marked, green) == len(red_green(F, marked, green).faces)


@pytest.mark.parametrize("name", NAMES)
def test_one_coarse_level_serves_every_step_of_its_level(name):
    rng = np.random.default_rng(8)
    for F, green, _, _ in random_levels(name, seed=8):
        marked = rng.random(len(F)) < 0.2
        mesh = coarse_level(F, green)
        assert mesh.twins is None and mesh.edges is None and mesh.face_edges is None  # only what was asked for
        explicit = red_green_explicit(F, marked, green)
        for field, x, y in zip(explicit._fields, level_red_green(mesh, marked), explicit):
            assert np.array_equal(np.asarray(x), np.asarray(y)), (name, field)
        assert level_output_faces(mesh, marked) == len(explicit.faces)
        asked = coarse_level(F, green, twins=True, edges=True)
        assert np.array_equal(asked.twins, half_edge_twins(F))
        assert all(np.array_equal(x, y) for x, y in zip((asked.edges, asked.face_edges), edge_topology(F)))
        # the uniform step splits the faces as they are, green ones too: every face marked, no pair undone
        uniform = red_green(F, np.ones(len(F), dtype=bool))
        assert len(uniform.faces) == 4 * len(F)
        for field, x, y in zip(uniform._fields, uniform_level(asked), uniform):
            assert np.asarray(x).dtype == np.asarray(y).dtype and np.array_equal(x, y), (name, field)


@pytest.mark.parametrize("refine", [red_green, red_green_explicit, output_faces])
def test_bad_faces_marks_and_pairs_are_refused_by_name(refine):
    marks = [True, False, False, False]
    with pytest.raises(ArgumentError, match="marked: a face mask needs one entry per face, 4; got shape \\(3,\\)"):
        refine(TETRA_F, marks[:3])
    with pytest.raises(ArgumentError, match="F must be a non-empty \\(nF, 3\\) face array, got shape \\(0,\\)"):
        refine([], [])
    with pytest.raises(ArgumentError, match="F must be a non-empty \\(nF, 3\\) face array, got shape \\(4, 4\\)"):
        refine(np.zeros((4, 4), dtype=int), marks)
    with pytest.raises(ArgumentError, match="green: pairs of rows of F's 4 faces, got rows 2 to 4"):
        refine(TETRA_F, marks, [[2, 4]])


@pytest.mark.parametrize("refine", [level_red_green, level_output_faces])
def test_a_coarse_level_refuses_what_red_green_refuses(refine):
    with pytest.raises(ArgumentError, match="marked: a face mask needs one entry per face, 4; got shape \\(3,\\)"):
        refine(coarse_level(TETRA_F), [True, False, False])
    with pytest.raises(ArgumentError, match="F must be a non-empty \\(nF, 3\\) face array, got shape \\(0,\\)"):
        coarse_level([])
    with pytest.raises(ArgumentError, match="green: pairs of rows of F's 4 faces, got rows 2 to 4"):
        coarse_level(TETRA_F, [[2, 4]])
