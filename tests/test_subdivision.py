"""Classic schemes: loop/vectorized twins, libigl's Loop, PyMeshLab's butterfly."""

import igl
import numpy as np
import pymeshlab
import pytest
import trimesh
from scipy.spatial import cKDTree

from nmr_lite.cli import main
from nmr_lite.mesh import validate_mesh
from nmr_lite.mesh_io import load_mesh, save_mesh
from nmr_lite.subdivision import (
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
from nmr_lite.topology import edge_topology, midpoint_subdivide, vertex_valence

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
