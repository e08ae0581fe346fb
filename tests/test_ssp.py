"""Successive self-parameterization: decimation, the coarse-to-fine map, training pairs.

On open meshes SSP keeps the rim (boundary vertices move only along it, every loop survives), its map
still lands on the fine surface without flipped subfaces, and boundary points land on the fine boundary.
"""

import igl
import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from nmr_lite.arguments import ArgumentError
from nmr_lite.data import datasets, ssp
from nmr_lite.data.shapes import POSES
from nmr_lite.data.ssp import flipped_fractions  # what benchmarks/bench_ssp.py prints, the share per level
from nmr_lite.nmr.connectivity import half_edge_twins
from nmr_lite.data.pairs import (
    coarse_mesh,
    face_counts,
    level_vertex_counts,
    load_training_set,
    make_pair,
    make_placed_pairs,
    make_subset_pair,
    make_training_set,
    projected_ground_truth,
    warped_copy,
)
from nmr_lite.mesh.checks import boundary_loops, MeshError, normalize_unit_cube, validate_mesh
from nmr_lite.mesh.io import load_mesh, save_mesh
from nmr_lite.nmr.topology import subdivision_barycentric, subdivision_levels
from tests.fixtures import OPEN_PATCHES, PATCH_LOOPS, rim_half_edges, wavy_cylinder


def bumpy_sphere():
    """A smooth closed surface with curvature everywhere: 1,280 faces."""
    m = trimesh.creation.icosphere(3)
    V = np.asarray(m.vertices)
    V = V * (1 + 0.08 * np.sin(5 * V[:, :1]) * np.cos(4 * V[:, 1:2]))
    return V, np.asarray(m.faces, dtype=np.int64)


def bumpy_torus():
    """Genus one, 1,600 faces."""
    m = trimesh.creation.torus(1.0, 0.4, major_sections=50, minor_sections=16)
    V = np.asarray(m.vertices)
    return V * (1 + 0.03 * np.sin(7 * np.arctan2(V[:, 1:2], V[:, :1]))), np.asarray(m.faces, dtype=np.int64)


MESHES = {"sphere": bumpy_sphere(), "torus": bumpy_torus()}


@pytest.fixture(scope="module", params=sorted(MESHES))
def pair(request):
    V, F = MESHES[request.param]
    return request.param, V, F, make_pair(V, F, 160, levels=3, seed=1, progress=False)


def test_decimation_reaches_target_and_stays_manifold():
    V, F = MESHES["torus"]
    for seed in (None, 3):
        dec = ssp.decimate(V, F, 200, seed=seed, progress=False)
        assert len(dec.F) == 200
        validate_mesh(dec.V, dec.F, "coarse torus")
        assert len(dec.collapses) == (len(F) - 200) // 2
        # the genus survives (link condition): V - E + F = 0
        assert len(dec.V) - 3 * len(dec.F) // 2 + len(dec.F) == 0


def test_ground_truth_on_fine_surface_and_in_fine_faces(pair):
    name, V, F, p = pair
    Vn = normalize_unit_cube(V)[0].astype(np.float64)
    d2 = igl.point_mesh_squared_distance(p.gt.astype(np.float64), Vn, F)[0]
    assert np.sqrt(d2.max()) <= 1e-6, name
    assert np.array_equal(p.V, p.gt[: len(p.V)])
    # the map lands in real fine faces with valid barycentric coordinates
    dec = ssp.decimate(Vn, F, 160, seed=1, progress=False)
    face_ids, W, _, _ = subdivision_barycentric(dec.F, 2)
    T, B = ssp.map_to_fine_faces(dec, face_ids, W)
    fine_faces = {tuple(sorted(f)) for f in F.tolist()}
    assert all(tuple(sorted(t)) in fine_faces for t in T.tolist())
    assert B.min() >= 0 and np.allclose(B.sum(1), 1)


def test_ground_truth_faces_not_flipped(pair):
    """Gt subfaces face the way their coarse face does.

    Where a coarse face spans strong curvature (the torus's inner ring at 160
    faces has coarse edges longer than the tube radius) a subface can turn
    past 90 degrees legitimately. Measured: sphere 0 flips, torus 1 of 2,560
    at level 2; the fish pairs of data_small 0.13% / 0.22% / 0.28% at levels 1-3 (data_small/README.md).
    A broken map flips about half.
    """
    name, V, F, p = pair
    for level, flipped in enumerate(flipped_fractions(p), 1):
        assert flipped <= 0.002, f"{name} level {level}: {flipped:.2%} of the subfaces flipped"


def test_map_is_close_to_projection(pair):
    """SSP and closest-point ground truth agree to a small fraction of a coarse edge."""
    name, V, F, p = pair
    q = make_pair(V, F, 160, levels=3, seed=1, method="project", progress=False)
    assert np.array_equal(q.F, p.F)
    E = subdivision_levels(p.F, 1)[0].edges
    edge = np.linalg.norm(p.V[E[:, 0]] - p.V[E[:, 1]], axis=1).mean()
    gap = np.linalg.norm(q.gt - p.gt, axis=1)
    assert gap.mean() < 0.05 * edge and gap.max() < 0.5 * edge, (name, gap.mean() / edge, gap.max() / edge)


def test_pair_shapes_and_determinism():
    V, F = MESHES["sphere"]
    a = make_pair(V, F, 150, levels=2, seed=4, progress=False)
    b = make_pair(V, F, 150, levels=2, seed=4, progress=False)
    c = make_pair(V, F, 150, levels=2, seed=5, progress=False)
    assert a.gt.shape == (level_vertex_counts(len(a.V), len(a.F), 2)[-1], 3)
    assert a.gt.dtype == np.float32 and a.V.dtype == np.float32
    assert np.array_equal(a.V, b.V) and np.array_equal(a.F, b.F) and np.array_equal(a.gt, b.gt)
    assert not (a.F.shape == c.F.shape and np.array_equal(a.F, c.F))


def test_subdivision_barycentric_reproduces_midpoints():
    ico = trimesh.creation.icosahedron()
    V, F = np.asarray(ico.vertices), np.asarray(ico.faces, dtype=np.int64)
    face_ids, W, faces, parents = subdivision_barycentric(F, 2)
    P = np.einsum("kc,kcd->kd", W, V[F[face_ids]])
    expected = V
    for level in subdivision_levels(F, 2):
        expected = np.concatenate([expected, expected[level.edges].mean(axis=1)])
    assert np.allclose(P, expected)
    assert np.array_equal(faces[-1], subdivision_levels(F, 2)[-1].faces)
    assert len(parents[-1]) == 16 * len(F) and np.bincount(parents[-1]).tolist() == [16] * len(F)


def test_collapse_cost_prefers_flat_collapses():
    V, F = MESHES["sphere"]
    Q = ssp.vertex_quadrics(V, F)
    # on a plane the quadric of a vertex is zero at every point of the plane
    plane = trimesh.creation.box().subdivide().subdivide()
    Qp = ssp.vertex_quadrics(np.asarray(plane.vertices), np.asarray(plane.faces))
    p = np.asarray(plane.vertices)
    a = int(np.flatnonzero((np.abs(p[:, 2] - 0.5) < 1e-9) & (np.abs(p[:, :2]).max(1) < 0.3))[0])
    cost, _ = ssp.collapse_cost(Qp[[a]] * 2, p[[a]], p[[a]] + [0.1, 0, 0])
    assert cost[0] == pytest.approx(0.0, abs=1e-12)
    cost, pos = ssp.collapse_cost(Q[F[:, 0]] + Q[F[:, 1]], V[F[:, 0]], V[F[:, 1]])
    assert np.all(cost >= 0) and np.all(np.isfinite(pos))
    assert np.all(np.linalg.norm(pos - 0.5 * (V[F[:, 0]] + V[F[:, 1]]), axis=1)
                  <= np.linalg.norm(V[F[:, 1]] - V[F[:, 0]], axis=1) + 1e-12)


def test_plane_barycentric_and_checks():
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    faces = np.array([[0, 1, 2], [1, 3, 2]])
    B = ssp.plane_barycentric(np.array([[0.25, 0.25], [0.75, 0.75]]), uv, faces)
    assert np.allclose(B[0, 0], [0.5, 0.25, 0.25]) and B[0, 1].min() < 0
    assert np.allclose(B[1, 1], [0.25, 0.5, 0.25]) and B[1, 0].min() < 0
    assert np.all(ssp.signed_area(uv, faces) > 0) and np.all(ssp.signed_area(uv, faces[:, ::-1]) < 0)
    fan = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]])
    square = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    assert ssp.angle_sum(square, fan, 0) == pytest.approx(2 * np.pi)
    assert ssp.triangle_quality(np.array([[0, 0, 0], [1, 0, 0], [0.5, np.sqrt(3) / 2, 0]]), faces[:1])[0] == pytest.approx(1)


def test_make_training_set_from_file(tmp_path):
    V, F = MESHES["sphere"]
    save_mesh(tmp_path / "mine.obj", V, F)
    paths = make_training_set(tmp_path / "mine.obj", tmp_path / "out", n_pairs=2, n_faces=150, levels=2, seed=7, progress=False)
    assert [p.name for p in paths] == ["mine_000.npz", "mine_001.npz"]
    pairs = load_training_set(tmp_path / "out")
    assert all(134 <= len(p.F) <= 166 and p.levels == 2 for p in pairs)
    make_training_set(tmp_path / "mine.obj", tmp_path / "again", n_pairs=2, n_faces=150, levels=2, seed=7, progress=False)
    for a, b in zip(pairs, load_training_set(tmp_path / "again")):
        assert np.array_equal(a.gt, b.gt) and np.array_equal(a.F, b.F)
    with pytest.raises(MeshError, match="only 1280 faces"):
        make_training_set(tmp_path / "mine.obj", tmp_path / "x", n_faces=2000, progress=False)
    with pytest.raises(MeshError, match="missing.obj: no such file"):
        make_training_set(tmp_path / "missing.obj", tmp_path / "x", progress=False)


def test_bad_arguments():
    V, F = MESHES["sphere"]
    with pytest.raises(ValueError, match="not below"):
        ssp.decimate(V, F, len(F), progress=False)
    with pytest.raises(ValueError, match="method"):
        make_pair(V, F, 200, method="nearest", progress=False)
    with pytest.raises(MeshError, match="unreferenced"):  # open meshes are fine (the tests below)
        ssp.decimate(np.concatenate([V, [[9.0, 9.0, 9.0]]]), F, 200, progress=False)


def test_make_data_command_from_mesh(tmp_path, capsys):
    from nmr_lite.cli import main
    V, F = MESHES["sphere"]
    save_mesh(tmp_path / "mine.obj", V, F)
    out = tmp_path / "pairs"
    assert main(["make-data", str(out), "--from-mesh", str(tmp_path / "mine.obj"), "--pairs", "1",
                 "--faces", "150", "--levels", "1", "--method", "project"]) == 0
    assert "wrote 1 training pairs (project)" in capsys.readouterr().out
    assert load_training_set(out)[0].levels == 1
    assert main(["make-data", str(out), "--from-mesh", str(tmp_path / "none.obj")]) == 1
    assert "none.obj: no such file" in capsys.readouterr().err


def test_face_counts_even_and_in_range():
    counts = face_counts(500, 0.2, 200, np.random.default_rng(0))
    assert np.all(counts % 2 == 0) and counts.min() >= 400 and counts.max() <= 600 and len(set(counts)) > 20


def test_coarse_mesh_and_pose_files(tmp_path):
    V, F = MESHES["sphere"]
    Vc, Fc, Vn = coarse_mesh(V, F, 150, seed=2)
    assert len(Fc) == 150 and Vn.min() == 0 and Vn.max() == 1
    assert np.sqrt(igl.point_mesh_squared_distance(Vc, Vn, F)[0].max()) < 1e-6
    counts = datasets.make_data_small(tmp_path, n_faces=150, fine_faces=3000, sets=["poses"], workers=1, seed=2)
    assert counts == {"poses": 1 + len(POSES)}
    (_, Fc), (_, Fg) = (load_mesh(tmp_path / "poses" / f"fish_rest_{kind}.ply") for kind in ("coarse", "gt"))
    assert len(Fc) == 150
    for name in ("fish_rest", *POSES):
        Wc, Gc = load_mesh(tmp_path / "poses" / f"{name}_coarse.ply")
        Wg, Gg = load_mesh(tmp_path / "poses" / f"{name}_gt.ply")
        assert np.array_equal(Gc, Fc) and np.array_equal(Gg, Fg)  # one coarse fish and one fine fish, posed
        # the coarse mesh was posed with the same map as the fine one: it still lies on it
        assert np.sqrt(igl.point_mesh_squared_distance(Wc, Wg, Gg)[0].max()) < 0.02, name


def test_quadric_placement_keeps_the_exact_ground_truth(pair):
    """The two placements of one decimation: the same faces and truth; coarse vertices on or off the surface."""
    name, V, F, p = pair
    pairs = make_placed_pairs(V, F, 160, levels=3, seed=1, progress=False)
    surface, quadric = pairs["surface"], pairs["quadric"]
    assert np.array_equal(surface.V, p.V) and np.array_equal(surface.gt, p.gt)  # make_pair's pair
    assert np.array_equal(quadric.F, p.F) and np.array_equal(quadric.gt, p.gt)
    Vn = normalize_unit_cube(V, authors=True)[0].astype(np.float64)
    dec = ssp.decimate(Vn, F, 160, seed=1, progress=False)
    assert np.array_equal(quadric.V, dec.V.astype(np.float32))  # where the collapses placed them
    off = np.sqrt(igl.point_mesh_squared_distance(quadric.V.astype(np.float64), Vn, F)[0])
    edge = np.linalg.norm(np.diff(quadric.V[quadric.F[:, :2]], axis=1), axis=2).mean()
    assert np.median(off) > 1e-3 * edge, name  # off the fine surface, as a quadric decimator leaves them
    assert off.max() < 0.2 * edge, name  # and near it
    for level, flipped in enumerate(flipped_fractions(quadric), 1):  # measured against the quadric-placed faces
        assert flipped <= 0.002, f"{name} level {level}: {flipped:.2%} of the subfaces flipped"


def test_placement_in_training_sets_and_the_command(tmp_path, capsys):
    from nmr_lite.cli import main
    V, F = MESHES["sphere"]
    paths = make_training_set((V, F), tmp_path / "both", n_pairs=2, n_faces=150, levels=1, seed=7,
                              placement=("surface", "quadric"), progress=False)
    on, off = load_training_set(tmp_path / "both")
    assert [path.name for path in paths] == ["mesh_000.npz", "mesh_001.npz"]
    assert np.array_equal(on.V, on.gt[: len(on.V)]) and not np.array_equal(off.V, off.gt[: len(off.V)])
    with pytest.raises(ValueError, match="unknown placement"):
        make_training_set((V, F), tmp_path / "x", n_pairs=1, n_faces=150, placement="nearest", progress=False)
    with pytest.raises(ValueError, match="unknown placement"):
        make_pair(V, F, 150, placement="middle", progress=False)
    save_mesh(tmp_path / "mine.obj", V, F)
    assert main(["make-data", str(tmp_path / "q"), "--from-mesh", str(tmp_path / "mine.obj"), "--pairs", "1",
                 "--faces", "150", "--levels", "1", "--placement", "quadric"]) == 0
    [q] = load_training_set(tmp_path / "q")
    assert not np.array_equal(q.V, q.gt[: len(q.V)])
    assert main(["make-data", str(tmp_path / "d"), "--placement", "quadric"]) == 1
    assert "--placement applies to --from-mesh and --source" in capsys.readouterr().err


@pytest.mark.parametrize("style", ["qslim", "meshlab"])
def test_outside_decimators_give_valid_inputs_near_the_fine_surface(style):
    for name, (V, F) in MESHES.items():
        Vc, Fc, Vn = coarse_mesh(V, F, 300, style=style)
        validate_mesh(Vc, Fc, f"{style} {name}")
        assert abs(len(Fc) - 300) <= 6 and Vn.min() == 0 and Vn.max() == 1
        assert len(Vc) - len(Fc) // 2 == len(V) - len(F) // 2  # V - E + F: the genus survives
        d = np.sqrt(igl.point_mesh_squared_distance(Vc, Vn, F)[0])
        edge = np.linalg.norm(np.diff(Vc[Fc[:, :2]], axis=1), axis=2).mean()
        assert np.median(d) > 1e-3 * edge and d.max() < 0.2 * edge, (style, name)  # off the surface, near it
    with pytest.raises(ValueError, match="unknown style"):
        coarse_mesh(V, F, 300, style="blender")


def test_the_subset_style_keeps_fine_vertices_where_they_were():
    for name, (V, F) in MESHES.items():
        Vc, Fc, Vn = coarse_mesh(V, F, 300, style="subset")
        validate_mesh(Vc, Fc, f"subset {name}")
        assert abs(len(Fc) - 300) <= 6
        d, _ = cKDTree(Vn).query(Vc)
        assert d.max() < 1e-12, name  # every coarse vertex is a fine vertex: on the surface


def test_a_subset_pair_has_its_coarse_vertices_as_their_truth_and_the_closest_points_for_the_rest():
    V, F = MESHES["torus"]
    pair = make_subset_pair(V, F, 300, levels=2, name="p")
    Vn = normalize_unit_cube(V, authors=True)[0]
    assert pair.V.dtype == pair.gt.dtype == np.float32 and len(pair.gt) == len(pair.gt_level(2))
    assert np.array_equal(pair.gt[:len(pair.V)], pair.V) and cKDTree(Vn).query(pair.V)[0].max() < 1e-6
    assert np.sqrt(igl.point_mesh_squared_distance(pair.gt.astype(np.float64), Vn, F)[0]).max() < 1e-6  # on it
    seen = []
    moved = make_subset_pair(V, F, 300, levels=1, ground_truth=lambda *args: seen.append(args) or
                             projected_ground_truth(*args) + 1)  # another ground truth, called once
    assert len(seen) == 1 and seen[0][4] == 1 and np.array_equal(moved.gt[:len(moved.V)], moved.V)
    assert np.allclose(moved.gt[len(moved.V):], pair.gt[len(pair.V):len(moved.gt)] + 1, atol=1e-6)
    with pytest.raises(MeshError, match=f"subset decimation to {2 * len(F)} faces stopped at {len(F)} faces"):
        make_subset_pair(V, F, 2 * len(F))


def test_a_warped_copy_is_a_stretch_then_waves_that_keep_the_mesh_a_volume():
    V, F = MESHES["torus"]
    far = V * 1e3 + 5e4  # far from the origin and large: the copy is made about the centroid, in extent units
    stretched = warped_copy(far, np.random.default_rng(3), bends=0)
    A, residual = np.linalg.lstsq(np.c_[far - far.mean(0), np.ones(len(V))], stretched - far.mean(0), rcond=None)[:2]
    assert residual.max() < 1e-12 * np.abs(stretched).max() ** 2  # affine
    assert np.allclose(A[:3], A[:3].T) and np.allclose(A[3], 0, atol=1e-9)  # a stretch about the centroid
    assert np.all((np.linalg.eigvalsh(A[:3]) > np.exp(-0.4) - 1e-12) & (np.linalg.eigvalsh(A[:3]) < np.exp(0.4) + 1e-12))
    W = warped_copy(far, np.random.default_rng(3))  # the same stretch, then two waves
    assert np.array_equal(W, warped_copy(far, np.random.default_rng(3))) and not np.allclose(W, stretched)
    assert not np.allclose(W, warped_copy(far, np.random.default_rng(4)))
    copy = trimesh.Trimesh(W, F, process=False)
    assert copy.volume > 0 and 0.5 < np.ptp(W, 0).max() / np.ptp(far, 0).max() < 2  # not turned inside out
    assert not np.allclose(copy.face_normals, trimesh.Trimesh(stretched, F, process=False).face_normals, atol=0.05)
    for bad in (dict(stretch=-0.1), dict(stretch=float("nan")), dict(bends=-1), dict(bends=1.5)):
        with pytest.raises(ArgumentError, match=next(iter(bad))):
            warped_copy(V, np.random.default_rng(0), **bad)
    for bad in (np.zeros((4, 3)), np.r_[V[:-1], [[np.inf, 0, 0]]]):
        with pytest.raises(ArgumentError, match="finite vertices that are not all at one point"):
            warped_copy(bad, np.random.default_rng(0))


# ---------------------------------------------------------------- meshes with boundary


def test_the_open_test_meshes_are_what_they_say():
    for name, (V, F) in OPEN_PATCHES.items():
        validate_mesh(V, F, name, allow_boundary=True)
        assert len(boundary_loops(F)) == PATCH_LOOPS[name] and 600 <= len(F) <= 1200, (name, len(F))


@pytest.mark.parametrize("seed", [None, 2])
@pytest.mark.parametrize("name", sorted(OPEN_PATCHES))
def test_decimation_keeps_the_rim(name, seed):
    V, F = OPEN_PATCHES[name]
    dec = ssp.decimate(V, F, 200, seed=seed, progress=False)
    validate_mesh(dec.V, dec.F, name, allow_boundary=True)
    assert len(dec.F) in (199, 200)
    loops = boundary_loops(dec.F)
    assert len(loops) == PATCH_LOOPS[name] and min(len(loop) for loop in loops) >= 3
    fine_rim = np.zeros(len(V), dtype=bool)
    fine_rim[rim_half_edges(F)[0]] = True
    coarse_rim = np.zeros(len(dec.V), dtype=bool)
    coarse_rim[rim_half_edges(dec.F)[0]] = True
    # rim vertices are fine rim vertices and interior ones stay inside (where they lie on the fine
    # surface, the map says: the next test)
    assert np.array_equal(coarse_rim, fine_rim[dec.vertex_ids])
    # no interior edge joining two boundary vertices was collapsed: the Euler characteristic is the fine one
    euler = lambda W, G: len(W) - len(np.unique(np.sort(G[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), 1), axis=0)) + len(G)
    assert euler(dec.V, dec.F) == euler(V, F)


@pytest.mark.parametrize("name", sorted(OPEN_PATCHES))
def test_ground_truth_on_the_fine_surface_unflipped_and_the_rim_on_the_rim(name):
    V, F = OPEN_PATCHES[name]
    pair = make_pair(V, F, 200, levels=2, seed=1, progress=False)
    Vn = normalize_unit_cube(V, authors=True)[0].astype(np.float64)
    gt = pair.gt.astype(np.float64)
    assert np.sqrt(igl.point_mesh_squared_distance(gt, Vn, F)[0].max()) <= 1e-6, name
    assert max(flipped_fractions(pair)) <= 0.002, (name, flipped_fractions(pair))
    # the finest level's boundary vertices map onto the fine mesh's boundary polyline
    finest = subdivision_levels(pair.F, 2)[-1].faces
    on_rim = np.unique(np.concatenate(rim_half_edges(finest)))
    a, b = rim_half_edges(F)
    A, B, P = Vn[a][None], Vn[b][None], gt[on_rim][:, None]
    t = np.clip(((P - A) * (B - A)).sum(2) / ((B - A) ** 2).sum(2), 0, 1)
    assert np.linalg.norm(P - (A + t[..., None] * (B - A)), axis=2).min(1).max() < 1e-6, name
    # and the map lands in real fine faces, with valid barycentric coordinates
    dec = ssp.decimate(Vn, F, 200, seed=1, progress=False)
    T, W = ssp.map_to_fine_faces(dec, *subdivision_barycentric(dec.F, 1)[:2])
    assert {tuple(sorted(t)) for t in T.tolist()} <= {tuple(sorted(f)) for f in F.tolist()}
    assert W.min() >= 0 and np.allclose(W.sum(1), 1)


def test_boundary_quadrics_are_the_rim_planes():
    V, F = OPEN_PATCHES["hemisphere"]
    Q = ssp.vertex_quadrics(V, F, boundary_weight=3.0) - ssp.vertex_quadrics(V, F, boundary_weight=0.0)
    expected = np.zeros_like(Q)  # explicitly, edge by edge
    for a, b, face in zip(*rim_half_edges(F), np.flatnonzero(half_edge_twins(F) < 0) // 3):
        p, q, r = V[F[face]]
        n = np.cross(q - p, r - p)
        m = np.cross(V[b] - V[a], n / np.linalg.norm(n))
        m /= np.linalg.norm(m)
        plane = np.append(m, -m @ V[a])
        for v in (a, b):
            expected[v] += 3.0 * np.sum((V[b] - V[a]) ** 2) * np.outer(plane, plane)
    assert np.allclose(Q, expected, atol=1e-12)
    Vc, Fc = np.asarray(trimesh.creation.icosphere(2).vertices), np.asarray(trimesh.creation.icosphere(2).faces)
    assert np.array_equal(ssp.vertex_quadrics(Vc, Fc, 3.0), ssp.vertex_quadrics(Vc, Fc, 0.0))  # closed: no planes


def test_collapse_cost_kinds():
    V, F = OPEN_PATCHES["heightfield"]
    Q = ssp.vertex_quadrics(V, F)
    rng = np.random.default_rng(0)
    e = F[rng.integers(len(F), size=40)][:, :2]
    Qe, pa, pb = Q[e[:, 0]] + Q[e[:, 1]], V[e[:, 0]], V[e[:, 1]]
    free = ssp.collapse_cost(Qe, pa, pb)
    assert all(np.array_equal(x, y) for x, y in zip(free, ssp.collapse_cost(Qe, pa, pb, np.zeros(40, dtype=int))))
    cost, pos = ssp.collapse_cost(Qe, pa, pb, np.ones(40, dtype=int))
    assert np.array_equal(pos, pa) and np.allclose(cost, np.einsum("ki,kij,kj->k", np.c_[pa, np.ones(40)], Qe, np.c_[pa, np.ones(40)]))
    cost, pos = ssp.collapse_cost(Qe, pa, pb, np.full(40, 2))
    t = np.linspace(0, 1, 1001)
    H = np.concatenate([pa[:, None] + t[None, :, None] * (pb - pa)[:, None], np.ones((40, len(t), 1))], axis=2)
    sampled = np.einsum("kti,kij,ktj->kt", H, Qe, H).min(1)
    assert np.all(cost <= sampled + 1e-12) and np.all(cost >= sampled - 1e-6 * (1 + sampled))
    s = ((pos - pa) * (pb - pa)).sum(1) / ((pb - pa) ** 2).sum(1)
    assert np.allclose(pos, pa + s[:, None] * (pb - pa)) and s.min() >= 0 and s.max() <= 1


def test_decimation_keeps_every_loop_at_three_vertices_or_more():
    V, F = wavy_cylinder(n=6, m=4)  # 48 faces, two loops of 6; a tube needs 6 faces at least
    with pytest.warns(UserWarning, match="decimation stopped"):
        dec = ssp.decimate(V, F, 4, seed=0, progress=False)
    assert len(boundary_loops(dec.F)) == 2 and min(len(loop) for loop in boundary_loops(dec.F)) >= 3


def test_decimation_refuses_non_manifold_meshes():
    V, F = OPEN_PATCHES["heightfield"]
    r = int(rim_half_edges(F)[0][0])  # a triangle hung on a rim vertex by its corner: a bowtie
    Vb = np.concatenate([V, V[r] + [[0, -0.1, 0.5], [0.1, -0.1, 0.5]]])
    with pytest.raises(MeshError, match="non-manifold"):
        ssp.decimate(Vb, np.concatenate([F, [[r, len(V), len(V) + 1]]]), 200, progress=False)
