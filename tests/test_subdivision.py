"""Classic schemes: loop/vectorized twins, libigl's Loop, PyMeshLab's butterfly."""

import igl
import numpy as np
import pymeshlab
import pytest
import trimesh
from scipy.spatial import cKDTree

from nmr_lite.cli import main
from nmr_lite.nmr.connectivity import edge_topology, opposite_vertex_dict, vertex_valence
from nmr_lite.mesh.checks import boundary_loops, validate_mesh
from nmr_lite.mesh.io import load_mesh, save_mesh
from nmr_lite.baselines.subdivision import (
    SCHEMES,
    butterfly_subdivide,
    butterfly_subdivide_explicit,
    loop_beta,
    loop_subdivide,
    loop_subdivide_explicit,
    modified_butterfly_subdivide,
    modified_butterfly_subdivide_explicit,
    modified_butterfly_weights,
    subdivide,
)
from nmr_lite.nmr.topology import midpoint_subdivide
from tests.fixtures import fan, SQUARE

TWINS = {
    "loop": (loop_subdivide, loop_subdivide_explicit, [{}, {"rule": "warren"}]),
    "butterfly": (butterfly_subdivide, butterfly_subdivide_explicit, [{}, {"w": 0.02}]),
    "modified-butterfly": (modified_butterfly_subdivide, modified_butterfly_subdivide_explicit, [{}, {"w": 0.03}]),
}


def _flip(F, a, b):
    """Flip edge (a, b) of a closed mesh: faces (a, b, c), (b, a, d) become (d, b, c), (c, a, d).

    Returns the new faces and the new edge (c, d).
    """
    rolled = [np.roll(F, -s, axis=1) for s in range(3)]
    f1, c = next((int(f), int(r[f, 2])) for r in rolled for f in np.flatnonzero((r[:, 0] == a) & (r[:, 1] == b)))
    f2, d = next((int(f), int(r[f, 2])) for r in rolled for f in np.flatnonzero((r[:, 0] == b) & (r[:, 1] == a)))
    F = F.copy()
    F[f1], F[f2] = (d, b, c), (c, a, d)
    return F, (c, d)


def _has_edge(F, a, b):
    return bool(np.any((F == a).any(axis=1) & (F == b).any(axis=1)))


def irregular_sphere():
    """An icosphere whose valences span 3..10, made by deterministic edge flips.

    Vertices 0..5 (original icosahedron corners, four edges apart) are driven
    to valences 10, 9, 8, 7, 3, 4: raising ``v`` flips an edge opposite ``v``
    in one of its faces (``v`` gains one), lowering ``v`` flips an edge at
    ``v`` (``v`` loses one). A flip is taken only if it keeps every valence
    >= 3, creates no duplicate edge and leaves the other targets alone.
    """
    mesh = trimesh.creation.icosphere(2)
    V, F = np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)
    targets = {0: 10, 1: 9, 2: 8, 3: 7, 4: 3, 5: 4}
    for v, target in targets.items():
        while (valence := vertex_valence(F))[v] != target:
            for f in np.flatnonzero((F == v).any(axis=1)):
                x, y = np.roll(F[f], -int(np.flatnonzero(F[f] == v)[0]))[1:]
                a, b = (x, y) if valence[v] < target else (v, x)  # these two lose one each
                G, (c, d) = _flip(F, a, b)
                if valence[a] > 3 and valence[b] > 3 and not _has_edge(F, c, d) and not {a, b, c, d} & (set(targets) - {v}):
                    F = G
                    break
            else:
                raise AssertionError(f"no valid flip left at vertex {v}")
    validate_mesh(V, F, "irregular sphere")
    return V, F


IRREGULAR = irregular_sphere()


def test_irregular_sphere_has_valences_3_to_10():
    V, F = IRREGULAR
    assert set(range(3, 11)) <= set(vertex_valence(F).tolist())
    assert vertex_valence(F).min() == 3 and vertex_valence(F).max() == 10


def _meshes(closed_mesh):
    name, V, F = closed_mesh
    return [(name, V, F), ("irregular", *IRREGULAR)]


@pytest.mark.parametrize("scheme", sorted(TWINS))
def test_explicit_and_vectorized_versions_agree(closed_mesh, scheme):
    vectorized, looped, options = TWINS[scheme]
    for name, V, F in _meshes(closed_mesh):
        for kw in options:
            V1, F1 = vectorized(V, F, **kw)
            V2, F2 = looped(V, F, **kw)
            assert np.allclose(V1, V2, rtol=0, atol=1e-12), (name, kw)
            assert np.array_equal(F1, F2), (name, kw)


@pytest.mark.parametrize("method", sorted(SCHEMES))
def test_every_scheme_keeps_the_midpoint_topology_and_is_affine_invariant(closed_mesh, method):
    """Same faces as midpoint subdivision; S(A V + t) = A S(V) + t (weights sum to 1)."""
    _, V, F = closed_mesh
    V1, F1 = SCHEMES[method](V, F)
    _, F_mid, _ = midpoint_subdivide(V, F)
    assert np.array_equal(F1, F_mid) and len(V1) == len(V) + len(edge_topology(F)[0])
    A = np.array([[1.2, 0.3, -0.1], [0.0, 0.8, 0.4], [0.2, -0.5, 1.1]])
    t = np.array([3.0, -1.0, 2.0])
    W1, _ = SCHEMES[method](V @ A.T + t, F)
    assert np.allclose(W1, V1 @ A.T + t, atol=1e-12)


@pytest.mark.parametrize("method", ["butterfly", "modified-butterfly"])
def test_interpolating_schemes_keep_old_vertices(closed_mesh, method):
    _, V, F = closed_mesh
    V1, _ = SCHEMES[method](V, F)
    assert np.array_equal(V1[: len(V)], V)


def _new_vertex_order(n_old, F_ref, E):
    """Index, in a reference subdivision, of the new vertex on each of our edges.

    In any midpoint-topology subdivision the new vertex on edge (a, b) is the
    only new vertex adjacent to both a and b: read that off the reference faces
    (both directions of every edge, so that boundary edges count too).
    """
    pairs = np.concatenate([F_ref[:, [0, 1]], F_ref[:, [1, 2]], F_ref[:, [2, 0]]])
    pairs = np.concatenate([pairs, pairs[:, ::-1]])
    pairs = pairs[(pairs[:, 0] >= n_old) & (pairs[:, 1] < n_old)]  # (new, old) neighbours
    pairs = np.unique(pairs, axis=0)
    old_ends = pairs[:, 1].reshape(-1, 2)  # every new vertex has exactly two old neighbours
    assert np.array_equal(pairs[::2, 0], pairs[1::2, 0])
    lookup = {tuple(e): int(m) for e, m in zip(np.sort(old_ends, axis=1).tolist(), pairs[::2, 0])}
    return np.array([lookup[tuple(e)] for e in E.tolist()])


def _canonical_faces(F):
    """Faces as a sorted array of cyclic rotations starting at the smallest index (orientation kept)."""
    r = np.argmin(F, axis=1)
    rolled = np.stack([np.roll(f, -k) for f, k in zip(F, r)])
    return rolled[np.lexsort(rolled.T[::-1])]


def _compare_to_reference(V, F, V1, F1, V_ref, F_ref):
    """Map a reference subdivision's vertices onto ours; check its faces, return max |dV|.

    ``V, F`` is the coarse mesh, ``V1, F1`` our subdivision, ``V_ref, F_ref`` the
    reference's (old vertices first, in any order; new ones in any order). Old
    vertices are matched by nearest position, new ones by topology.
    """
    n = len(V)
    _, old = cKDTree(V_ref).query(V1[:n])
    assert len(np.unique(old)) == n and np.all(old < n), "old vertices must map one to one"
    ref_to_ours = np.full(len(V_ref), -1)
    ref_to_ours[old] = np.arange(n)
    new = _new_vertex_order(n, np.where(F_ref < n, ref_to_ours[F_ref], F_ref), edge_topology(F)[0])
    ref_to_ours[new] = n + np.arange(len(new))
    assert np.array_equal(_canonical_faces(ref_to_ours[F_ref]), _canonical_faces(F1))
    return np.abs(V_ref[np.concatenate([old, new])] - V1).max()


def test_loop_with_warren_weights_matches_igl_loop(closed_mesh):
    """igl.loop (libigl 2.6) uses Warren's beta; ours with rule="warren" matches it.

    igl numbers its new vertices by a face walk, not by sorted edges: its new
    vertices are mapped onto our edges through the subdivided faces (the new
    vertex adjacent to both old ends), and the mapped faces must coincide.
    Measured: max |difference| about 2e-16 on every mesh here.
    """
    for name, V, F in _meshes(closed_mesh):
        V1, F1 = loop_subdivide(V, F, rule="warren")
        V_igl, F_igl = igl.loop(V, F)
        assert _compare_to_reference(V, F, V1, F1, V_igl, F_igl) < 1e-6, name
        # a second level, from our first level, checks the mesh with valence-6 new vertices too
        V2, F2 = loop_subdivide(V1, F1, rule="warren")
        assert _compare_to_reference(V1, F1, V2, F2, *igl.loop(V1, F1)) < 1e-6, name


def test_loop_original_beta_differs_from_warren_only_off_valence_3_and_6():
    assert loop_beta(3) == pytest.approx(3 / 16) and loop_beta(3, "warren") == pytest.approx(3 / 16)
    assert loop_beta(6) == pytest.approx(1 / 16) and loop_beta(6, "warren") == pytest.approx(1 / 16)
    assert loop_beta(5) == pytest.approx((5 / 8 - (3 / 8 + np.cos(2 * np.pi / 5) / 4) ** 2) / 5)
    V, F = IRREGULAR
    original, _ = loop_subdivide(V, F)
    warren, _ = loop_subdivide(V, F, rule="warren")
    valence = vertex_valence(F)
    moved = np.abs(original - warren).max(axis=1) > 1e-12
    assert np.array_equal(moved[: len(V)], ~np.isin(valence, [3, 6]))
    assert not moved[len(V):].any()  # edge points do not depend on beta
    with pytest.raises(ValueError, match="warren"):
        loop_beta(5, "catmull")


def _pymeshlab_butterfly(V, F):
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(V, F))
    ms.meshing_surface_subdivision_butterfly(iterations=1, threshold=pymeshlab.PercentageValue(0))
    m = ms.current_mesh()
    return m.vertex_matrix(), m.face_matrix().astype(np.int64)


def test_butterfly_matches_pymeshlab(closed_mesh):
    """PyMeshLab's butterfly filter (vcglib MidPointButterfly) is the 8-point
    stencil 1/2, 1/8, -1/16 at every valence: our butterfly with w = 1/16.
    Compared vertex by vertex (old vertices matched by position, new ones by
    topology) and as point sets; measured max difference about 1e-16."""
    for name, V, F in _meshes(closed_mesh):
        V1, F1 = butterfly_subdivide(V, F)
        V_ml, F_ml = _pymeshlab_butterfly(V, F)
        assert _compare_to_reference(V, F, V1, F1, V_ml, F_ml) < 1e-10, name
        assert cKDTree(V_ml).query(V1)[0].max() < 1e-10 and cKDTree(V1).query(V_ml)[0].max() < 1e-10


def test_modified_butterfly_matches_pymeshlab_on_regular_edges_only(closed_mesh):
    """Where both ends of an edge have valence 6 the modified butterfly (w = 0) is
    the 8-point stencil, so it agrees with PyMeshLab there; at extraordinary
    vertices PyMeshLab keeps the 8-point stencil and the two differ."""
    for name, V, F in _meshes(closed_mesh):
        V1, F1 = modified_butterfly_subdivide(V, F)
        E, _ = edge_topology(F)
        regular = np.all(vertex_valence(F)[E] == 6, axis=1)
        V_ml, _ = _pymeshlab_butterfly(V, F)
        ours_to_ml = cKDTree(V_ml).query(V1)[0]
        assert np.all(ours_to_ml[len(V):][regular] < 1e-10), name
        if not regular.all():
            assert ours_to_ml[len(V):][~regular].max() > 1e-3, name


def test_modified_butterfly_is_butterfly_on_an_all_regular_mesh():
    torus = trimesh.creation.torus(1.0, 0.35, major_sections=16, minor_sections=8)
    V, F = np.asarray(torus.vertices), np.asarray(torus.faces, dtype=np.int64)
    assert np.all(vertex_valence(F) == 6)
    assert np.allclose(modified_butterfly_subdivide(V, F)[0], butterfly_subdivide(V, F)[0], atol=1e-14)


@pytest.mark.parametrize("K", range(3, 13))
def test_modified_butterfly_weights(K):
    """Weights sum to 1/4 (with the 3/4 of the centre, an affine rule), are symmetric,
    and put the new vertex of a regular planar K-fan at the middle of the edge."""
    j = np.arange(K)
    s = modified_butterfly_weights(K, j)
    angle = 2 * np.pi * j / K
    assert s.sum() == pytest.approx(1 / 4)
    assert np.allclose(s[1:], s[1:][::-1])
    assert (s * np.cos(angle)).sum() == pytest.approx(1 / 2) and abs((s * np.sin(angle)).sum()) < 1e-12
    if K == 3:
        assert np.allclose(s, [5 / 12, -1 / 12, -1 / 12])
    if K == 4:
        assert np.allclose(s, [3 / 8, 0, -1 / 8, 0])


def test_modified_butterfly_extraordinary_rule_on_an_octahedron():
    """Every vertex of the octahedron has valence 4, so every new vertex averages two K=4 rules.

    Edge (+x, +y): the ring of +x from +y is +y, +-z, -y, -+z, so its rule gives
    3/4 (1,0,0) + 3/8 (0,1,0) - 1/8 (0,-1,0) = (3/4, 1/2, 0); the rule at +y gives
    (1/2, 3/4, 0); the new vertex is their average (5/8, 5/8, 0).
    """
    octa = trimesh.Trimesh([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]],
                           [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]], process=False)
    V, F = np.asarray(octa.vertices, dtype=np.float64), np.asarray(octa.faces, dtype=np.int64)
    validate_mesh(V, F, "octahedron")
    V1, _ = modified_butterfly_subdivide(V, F)
    E, _ = edge_topology(F)
    e = int(np.flatnonzero((E == [0, 2]).all(axis=1))[0])
    assert np.allclose(V1[len(V) + e], [5 / 8, 5 / 8, 0])


@pytest.mark.parametrize("method", sorted(SCHEMES))
def test_cli_refine_offers_every_scheme(tmp_path, method):
    box = trimesh.creation.box()
    save_mesh(tmp_path / "box.obj", box.vertices, box.faces)
    assert main(["refine", str(tmp_path / "box.obj"), "-o", str(tmp_path / "out.obj"), "--levels", "2", "--method", method]) == 0
    V, F = load_mesh(tmp_path / "out.obj")
    assert np.allclose(V, subdivide(box.vertices, box.faces, 2, method)[-1][0], atol=1e-6)


# ---------------------------------------------------------------- boundary rules on meshes with boundary


OPEN_TWINS = [(loop_subdivide, loop_subdivide_explicit, {}), (loop_subdivide, loop_subdivide_explicit, {"rule": "warren"}),
         (butterfly_subdivide, butterfly_subdivide_explicit, {}), (butterfly_subdivide, butterfly_subdivide_explicit, {"w": 0.02}),
         (modified_butterfly_subdivide, modified_butterfly_subdivide_explicit, {}),
         (modified_butterfly_subdivide, modified_butterfly_subdivide_explicit, {"w": 0.03})]


@pytest.mark.parametrize("vectorized, looped, kw", OPEN_TWINS, ids=[f"{v.__name__}{kw}" for v, _, kw in OPEN_TWINS])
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
