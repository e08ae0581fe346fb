"""Meshes with boundary: topology, the classic schemes' boundary rules, refine and the CLI.

The open meshes below have one or more boundary loops. Every topology update
and every scheme is checked loop against vectorized on them; Loop is checked
against PyMeshLab, butterfly against PyMeshLab where vcglib's stencil is the
same and against vcglib's own rule where it is not, and all three against
positions worked out by hand. Networks without boundary support still refuse
open meshes (tests/test_refusals.py; part B, NMR(boundary=True), is tested in
tests/test_descriptor.py and tests/test_model.py); closed meshes are covered, unchanged, by
tests/test_topology.py and tests/test_subdivision.py.
"""

import numpy as np
import pymeshlab
import pytest
import trimesh

from nmr_lite import refine
from nmr_lite.cli import main
from nmr_lite.mesh import boundary_loops, validate_mesh
from nmr_lite.mesh_io import load_mesh, save_mesh
from nmr_lite.subdivision import (
    SCHEMES,
    butterfly_subdivide,
    butterfly_subdivide_explicit,
    loop_subdivide,
    loop_subdivide_explicit,
    modified_butterfly_subdivide,
    modified_butterfly_subdivide_explicit,
    modified_butterfly_weights,
    subdivide,
)
from nmr_lite.topology import (
    edge_topology,
    half_edge_twins,
    half_flaps,
    half_flaps_explicit,
    midpoint_subdivide,
    midpoint_subdivide_explicit,
    new_vertex_half_flaps,
    new_vertex_half_flaps_explicit,
    new_vertex_rings,
    opposite_vertex_dict,
    subdivision_levels,
)
from tests.conftest import MESHES
from tests.test_subdivision import _canonical_faces, _new_vertex_order


def _compact(V, F):
    """Drop unreferenced vertices, keeping the order of the others."""
    used, inverse = np.unique(F, return_inverse=True)
    return np.asarray(V, dtype=np.float64)[used], inverse.reshape(-1, 3).astype(np.int64)


def grid(n=6, seed=0, height=None):
    """An n x n height-field patch over the unit square, two triangles per cell (one boundary loop)."""
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    if height is None:
        height = 0.2 * np.sin(3 * x) * np.cos(2 * y) + 0.02 * np.random.default_rng(seed).standard_normal(x.shape)
    V = np.stack([x.ravel(), y.ravel(), np.asarray(height).ravel()], axis=1)
    i = (np.arange(n - 1)[:, None] * n + np.arange(n - 1)).ravel()
    return V, np.concatenate([np.stack([i, i + 1, i + n + 1], 1), np.stack([i, i + n + 1, i + n], 1)])


def cylinder(k=10, rings=4):
    """An open, twisted tube: two boundary loops."""
    t = np.linspace(0, 2 * np.pi, k, endpoint=False)
    V = np.concatenate([np.stack([np.cos(t + 0.3 * r), np.sin(t + 0.3 * r), np.full(k, 0.5 * r)], 1) for r in range(rings)])
    j = np.arange(k)
    F = [f for r in range(rings - 1) for f in (np.stack([r * k + j, r * k + (j + 1) % k, (r + 1) * k + (j + 1) % k], 1),
                                                np.stack([r * k + j, (r + 1) * k + (j + 1) % k, (r + 1) * k + j], 1))]
    return V, np.concatenate(F)


def hemisphere():
    """An icosphere cut below z = -0.1 and made bumpy: one loop, interior valences 5 and 6."""
    ico = trimesh.creation.icosphere(2)
    V, F = _compact(ico.vertices, ico.faces[ico.vertices[ico.faces].mean(axis=1)[:, 2] > -0.1])
    return V * (1 + 0.05 * np.sin(5 * V[:, :1])), F


def annulus():
    """A grid patch with a square hole: a disk with a hole, two loops."""
    V, F = grid(8, 1)
    return _compact(V, F[np.abs(V[F].mean(axis=1)[:, :2] - 0.5).max(axis=1) > 0.2])


def fan(k, seed=0):
    """A centre of valence k, interior, and its ring of k boundary vertices (bumpy)."""
    t = 2 * np.pi * np.arange(k) / k
    z = 0.3 * np.random.default_rng(seed).standard_normal(k)
    V = np.vstack([[0.0, 0.0, 0.2], np.stack([np.cos(t), np.sin(t), z], axis=1)])
    return V, np.array([[0, 1 + j, 1 + (j + 1) % k] for j in range(k)])


SQUARE = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 1], [0, 1, 0]]), np.array([[0, 1, 2], [0, 2, 3]])
OPEN = {"triangle": (np.eye(3), np.array([[0, 1, 2]])), "square": SQUARE, "grid": grid(), "cylinder": cylinder(),
        "hemisphere": hemisphere(), "annulus": annulus(), "fan5": fan(5), "fan6": fan(6)}
LOOPS = {"triangle": 1, "square": 1, "grid": 1, "cylinder": 2, "hemisphere": 1, "annulus": 2, "fan5": 1, "fan6": 1}


@pytest.fixture(params=sorted(OPEN))
def open_mesh(request):
    """``(name, V, F)`` of a small open, manifold, oriented mesh."""
    V, F = OPEN[request.param]
    return request.param, V, F


def _boundary_edges(F):
    """The boundary edges as a set of sorted pairs, from the half-edges without a twin."""
    twin = half_edge_twins(F)
    F = np.asarray(F)
    pairs = np.stack([F.ravel(), F[:, [1, 2, 0]].ravel()], axis=1)[twin < 0]
    return {tuple(sorted(p)) for p in pairs.tolist()}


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


# ---------------------------------------------------------------- topology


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
    assert edges == _boundary_edges(F)


def test_boundary_loops_on_holes_in_a_sphere():
    """Random holes (the one-rings of random vertices) in an icosphere: one loop per hole, as the walk finds."""
    ico = trimesh.creation.icosphere(3)
    rng = np.random.default_rng(1)
    checked = 0
    for _ in range(30):
        centres = rng.choice(len(ico.vertices), rng.integers(1, 12), replace=False)
        V, F = _compact(ico.vertices, ico.faces[~np.isin(ico.faces, centres).any(axis=1)])
        try:
            validate_mesh(V, F, allow_boundary=True)  # holes that touch make bowtie vertices: skipped
        except ValueError:
            continue
        assert [loop.tolist() for loop in boundary_loops(F)] == _walk_loops(F)
        checked += 1
    assert checked > 20 and boundary_loops(ico.faces) == []


def test_twins_are_minus_one_exactly_on_the_boundary(open_mesh):
    _, _, F = open_mesh
    twin = half_edge_twins(F)
    inside = twin >= 0
    assert np.array_equal(twin[twin[inside]], np.flatnonzero(inside))
    assert int((~inside).sum()) == len(_boundary_edges(F))  # one twinless half-edge per boundary edge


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
    rim = np.array([tuple(e) in _boundary_edges(F) for e in E.tolist()])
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


# ---------------------------------------------------------------- boundary rules of the classic schemes

TWINS = [(loop_subdivide, loop_subdivide_explicit, {}), (loop_subdivide, loop_subdivide_explicit, {"rule": "warren"}),
         (butterfly_subdivide, butterfly_subdivide_explicit, {}), (butterfly_subdivide, butterfly_subdivide_explicit, {"w": 0.02}),
         (modified_butterfly_subdivide, modified_butterfly_subdivide_explicit, {}),
         (modified_butterfly_subdivide, modified_butterfly_subdivide_explicit, {"w": 0.03})]


@pytest.mark.parametrize("vectorized, looped, kw", TWINS, ids=[f"{v.__name__}{kw}" for v, _, kw in TWINS])
def test_explicit_and_vectorized_schemes_agree_on_open_meshes(open_mesh, vectorized, looped, kw):
    name, V, F = open_mesh
    V1, F1 = vectorized(V, F, **kw)
    V2, F2 = looped(V, F, **kw)
    assert np.allclose(V1, V2, rtol=0, atol=1e-12) and np.array_equal(F1, F2), name
    assert np.array_equal(F1, midpoint_subdivide(V, F)[1]) and np.isfinite(V1).all()


@pytest.mark.parametrize("method", sorted(SCHEMES))
def test_schemes_are_affine_invariant_on_open_meshes(open_mesh, method):
    """Every rule, reflected wings included, is an affine combination: S(A V + t) = A S(V) + t."""
    _, V, F = open_mesh
    A, t = np.array([[1.2, 0.3, -0.1], [0.0, 0.8, 0.4], [0.2, -0.5, 1.1]]), np.array([3.0, -1.0, 2.0])
    assert np.allclose(SCHEMES[method](V @ A.T + t, F)[0], SCHEMES[method](V, F)[0] @ A.T + t, atol=1e-12)


@pytest.mark.parametrize("method", sorted(SCHEMES))
def test_the_boundary_is_computed_from_boundary_vertices_only(open_mesh, method):
    """Moving interior vertices leaves every boundary vertex of the result where it was, to the bit."""
    _, V, F = open_mesh
    rim = np.zeros(len(V), dtype=bool)
    rim[np.concatenate(boundary_loops(F))] = True
    moved = V + np.where(rim[:, None], 0.0, np.random.default_rng(2).standard_normal(V.shape))
    V1, F1 = SCHEMES[method](V, F)
    W1, _ = SCHEMES[method](moved, F)
    fine_rim = np.concatenate(boundary_loops(F1))
    assert np.array_equal(V1[fine_rim], W1[fine_rim])
    if (~rim).any():
        assert not np.array_equal(V1, W1)


def test_loop_boundary_is_the_cubic_b_spline_of_the_boundary_polygon(open_mesh):
    """Along each boundary loop Loop is the 1-D cubic B-spline rule: 1/8 (p_-1 + 6 p + p_+1) and 1/2 (p + p_+1)."""
    _, V, F = open_mesh
    curves = [V[loop] for loop in boundary_loops(F)]
    Vl, Fl = V, F
    for _ in range(3):
        Vl, Fl = loop_subdivide(Vl, Fl)
        curves = [np.stack([(np.roll(p, 1, 0) + 6 * p + np.roll(p, -1, 0)) / 8, (p + np.roll(p, -1, 0)) / 2], axis=1).reshape(-1, 3)
                  for p in curves]
        loops = boundary_loops(Fl)  # each starts at its smallest vertex, an old one: the coarse loop's start
        assert [len(loop) for loop in loops] == [len(p) for p in curves]
        assert all(np.allclose(Vl[loop], p, rtol=0, atol=1e-12) for loop, p in zip(loops, curves))


def _ml(V, F, name):
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(np.asarray(V, dtype=np.float64), np.asarray(F)))
    getattr(ms, f"meshing_surface_subdivision_{name}")(iterations=1, threshold=pymeshlab.PercentageValue(0))
    m = ms.current_mesh()
    return m.vertex_matrix(), m.face_matrix().astype(np.int64)


def _reference_order(V, F, V_ref, F_ref):
    """Our vertex order in PyMeshLab's result: it keeps the old vertices first and in order, and the new vertex
    on edge (a, b) is the one new vertex next to both a and b. Checks that the faces then coincide."""
    order = np.concatenate([np.arange(len(V)), _new_vertex_order(len(V), F_ref, edge_topology(F)[0])])
    inverse = np.empty_like(order)
    inverse[order] = np.arange(len(order))
    assert np.array_equal(_canonical_faces(inverse[F_ref]), _canonical_faces(midpoint_subdivide(V, F)[1]))
    return order


def test_loop_matches_pymeshlab_on_open_meshes(open_mesh):
    """PyMeshLab's Loop (vcglib, loopweight "Loop") has the same boundary rules; measured max |difference| 2.2e-16."""
    name, V, F = open_mesh
    V1, _ = loop_subdivide(V, F)
    V_ml, F_ml = _ml(V, F, "loop")
    assert np.abs(V_ml[_reference_order(V, F, V_ml, F_ml)] - V1).max() < 1e-12, name


def test_butterfly_matches_pymeshlab_where_the_stencils_agree(open_mesh):
    """PyMeshLab's butterfly (vcglib MidPointButterfly) uses the same four-point rule on boundary edges and the
    same 8-point stencil where all four wings exist; where a wing is missing across a boundary edge (x, y) of
    face (x, y, z), vcglib puts z itself in its place, and we its reflection x + y - z. So PyMeshLab's result is
    ours plus 1/16 (x + y - 2 z) for each missing wing: checked to round-off (2.2e-16 measured); the rule
    itself moves such vertices by up to 7e-2 on these meshes of extent 1-2."""
    name, V, F = open_mesh
    V1, _ = butterfly_subdivide(V, F)
    V_ml, F_ml = _ml(V, F, "butterfly")
    V_ml = V_ml[_reference_order(V, F, V_ml, F_ml)]
    opposite = opposite_vertex_dict(F)
    vcglib = V1.copy()
    complete = np.ones(len(V1), dtype=bool)
    for e, (a, b) in enumerate(edge_topology(F)[0].tolist()):
        if (a, b) in opposite and (b, a) in opposite:
            o0, o1 = opposite[(a, b)], opposite[(b, a)]
            for x, y, z in ((b, o0, a), (o0, a, b), (a, o1, b), (o1, b, a)):
                if (y, x) not in opposite:
                    vcglib[len(V) + e] += (V[x] + V[y] - 2 * V[z]) / 16
                    complete[len(V) + e] = False
    assert np.abs(V_ml[complete] - V1[complete]).max() < 1e-12, name  # old vertices, boundary edges, full stencils
    assert np.abs(V_ml - vcglib).max() < 1e-12, name


def test_hand_worked_square_of_two_triangles():
    """The square (0,0,0), (1,0,0), (1,1,1), (0,1,0) cut along (0, 2): loop 0 -> 1 -> 2 -> 3.

    New vertices 4..8 sit on the edges (0, 1), (0, 2), (0, 3), (1, 2), (2, 3); only (0, 2) is interior.
    Loop: boundary vertices 3/4 v + 1/8 (neighbours on the loop), boundary edges their midpoints, (0, 2)
    3/8 (v0 + v2) + 1/8 (v1 + v3). Butterfly: four-point 9/16, -1/16 along the loop (edge (0, 1) uses v3 and
    v2); on (0, 2) all four wings are reflected, which cancels the 1/8 and -1/16 terms: the midpoint.
    Modified butterfly: the same (both ends of (0, 2) are boundary vertices).
    """
    V, F = SQUARE
    loop = np.array([[1 / 8, 1 / 8, 0], [7 / 8, 1 / 8, 1 / 8], [7 / 8, 7 / 8, 3 / 4], [1 / 8, 7 / 8, 1 / 8],
                     [1 / 2, 0, 0], [1 / 2, 1 / 2, 3 / 8], [0, 1 / 2, 0], [1, 1 / 2, 1 / 2], [1 / 2, 1, 1 / 2]])
    butterfly = np.vstack([V, [[1 / 2, -1 / 8, -1 / 16], [1 / 2, 1 / 2, 1 / 2], [-1 / 8, 1 / 2, -1 / 16],
                               [9 / 8, 1 / 2, 9 / 16], [1 / 2, 9 / 8, 9 / 16]]])
    assert np.array_equal(loop_subdivide(V, F)[0], loop)
    assert np.array_equal(loop_subdivide(V, F, rule="warren")[0], loop)  # no interior vertex: beta unused
    assert np.array_equal(butterfly_subdivide(V, F)[0], butterfly)
    assert np.array_equal(modified_butterfly_subdivide(V, F)[0], butterfly)
    assert np.array_equal(butterfly_subdivide(V, F, w=0)[0], midpoint_subdivide(V, F)[0])  # w = 0: midpoint, rims too


def test_modified_butterfly_next_to_the_boundary():
    """A fan: centre 0 interior, spokes (0, r) interior edges with a boundary end r, rim edges on the boundary.

    Valence 5: a spoke uses the centre's K = 5 rule alone, 3/4 c + sum_j s_j r_j from r. Valence 6 (regular):
    the 8-point stencil with the two wings beyond the rim reflected. The rim: the four-point rule.
    """
    V, F = fan(5)
    V1, _ = modified_butterfly_subdivide(V, F)
    E = edge_topology(F)[0].tolist()
    s = modified_butterfly_weights(5, np.arange(5))
    for r in range(1, 6):
        ring = [1 + (r - 1 + j) % 5 for j in range(5)]  # counter-clockwise about the centre, from r
        assert np.allclose(V1[6 + E.index([0, r])], 3 / 4 * V[0] + s @ V[ring], atol=1e-15)
    V, F = fan(6)
    V1, _ = modified_butterfly_subdivide(V, F)
    E = edge_topology(F)[0].tolist()
    c, r = V[0], V[1:]
    for k in range(6):
        r0, r1, r2, r4, r5 = (r[(k + d) % 6] for d in (0, 1, 2, 4, 5))
        wings = (r0 + r1 - c) + r2 + (r5 + r0 - c) + r4  # across (r0, r1) and (r5, r0): none, reflected
        expected = (c + r0) / 2 + (r1 + r5) / 8 - wings / 16
        assert np.allclose(V1[7 + E.index([0, 1 + k])], expected, atol=1e-15)
        rim = [min(1 + k, 1 + (k + 1) % 6), max(1 + k, 1 + (k + 1) % 6)]
        four = 9 / 16 * (r0 + r1) - 1 / 16 * (r5 + r2)  # along the loop r5 -> r0 -> r1 -> r2
        assert np.allclose(V1[7 + E.index(rim)], four, atol=1e-15)


# ---------------------------------------------------------------- refine and the CLI


def _patch():
    """A bump over the unit square whose boundary lies in z = 0 (the rim must stay there)."""
    x, y = np.meshgrid(np.linspace(0, 1, 7), np.linspace(0, 1, 7))
    return grid(7, height=5 * x * (1 - x) * y * (1 - y) * (1 + x))


def _half_sphere():
    ico = trimesh.creation.icosphere(2)
    return _compact(ico.vertices, ico.faces[ico.vertices[ico.faces].mean(axis=1)[:, 2] >= 0])


@pytest.mark.parametrize("method", ["midpoint", "loop", "butterfly", "modified-butterfly", "modified_butterfly"])
def test_refine_open_meshes_with_every_classic_scheme(method):
    for V, F in (_patch(), _half_sphere()):
        levels = refine(V, F, 3, method=method)
        coarse = boundary_loops(F)
        for l, (Vl, Fl) in enumerate(levels, 1):
            assert np.isfinite(Vl).all() and len(Fl) == 4**l * len(F) and Vl.dtype == np.float64
            validate_mesh(Vl, Fl, allow_boundary=True)
            loops = boundary_loops(Fl)
            assert sorted(map(len, loops)) == sorted(2**l * len(loop) for loop in coarse)
            assert set(np.concatenate(loops).tolist()) >= set(np.concatenate(coarse).tolist())  # rims stay rims
        assert np.array_equal(levels[-1][0], subdivide(V, F, 3, method.replace("_", "-"))[-1][0])
    V, F = _patch()
    Vl, Fl = refine(V, F, 3, method=method)[-1]
    assert np.all(Vl[np.concatenate(boundary_loops(Fl)), 2] == 0)  # the rim of the patch stays in its plane


@pytest.mark.parametrize("method", sorted(SCHEMES))
def test_cli_refines_an_open_mesh(tmp_path, capsys, method):
    V, F = _half_sphere()
    save_mesh(tmp_path / "cap.obj", V, F)
    out = tmp_path / "cap_out.obj"
    assert main(["refine", str(tmp_path / "cap.obj"), "-o", str(out), "--levels", "2", "--method", method]) == 0
    assert f"({method})" in capsys.readouterr().out
    V2, F2 = load_mesh(out, validate=False)
    validate_mesh(V2, F2, "cap_out.obj", allow_boundary=True)
    assert np.array_equal(V2, subdivide(V, F, 2, method)[-1][0]) and len(boundary_loops(F2)) == 1


def test_refine_refuses_an_unknown_method_and_a_model_with_a_scheme():
    V, F = SQUARE
    with pytest.raises(ValueError, match="unknown method 'cubic'"):
        refine(V, F, 1, method="cubic")
    with pytest.raises(ValueError, match="model= applies to the networks"):
        refine(V, F, 1, model="nmr-fish", method="loop")


def test_closed_meshes_have_no_boundary():
    for name, mesh in MESHES.items():
        F = np.asarray(mesh.faces)
        assert boundary_loops(F) == [] and np.all(half_edge_twins(F) >= 0), name
        assert new_vertex_rings(F, *edge_topology(F))[1].all(), name
