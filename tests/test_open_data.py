"""Training data on meshes with boundary: SSP, pairs, batches and training.

SSP keeps the rim (boundary vertices move only along it, every loop survives),
its map still lands on the fine surface without flipped subfaces, and boundary
points land on the fine boundary. Pairs of open meshes save, load, batch and
train with ``NMR(boundary=True)``; a closed-mesh network refuses them. Closed
meshes are covered, unchanged, by tests/test_ssp.py and tests/test_data.py.
"""

import igl
import numpy as np
import pytest
import torch
import trimesh

from benchmarks.bench_ssp import (
    flipped_fractions,  # what the benchmark prints, the fraction per level
)
from nmr_lite import ssp
from nmr_lite.checkpoint import CheckpointError, load_checkpoint
from nmr_lite.cli import main
from nmr_lite.batches import collate, load_samples
from nmr_lite.data import level_vertex_counts, load_pair, make_pair, save_pair
from nmr_lite.mesh import boundary_loops, MeshError, normalize_unit_cube, validate_mesh
from nmr_lite.operators import join_levels
from nmr_lite.topology import (
    half_edge_twins,
    half_edges,
    subdivision_barycentric,
    subdivision_levels,
)
from nmr_lite.train import TrainConfig, build_model, train


def _grid(n, m, periodic=False):
    """Faces of an (n + 1) x (m + 1) vertex grid, alternating diagonals; u wraps round if ``periodic``."""
    nu = n if periodic else n + 1
    F = []
    for j in range(m):
        for i in range(n):
            a, b, c, d = i % nu + nu * j, (i + 1) % nu + nu * j, (i + 1) % nu + nu * (j + 1), i % nu + nu * (j + 1)
            F += [[a, b, c], [a, c, d]] if (i + j) % 2 else [[a, b, d], [b, c, d]]
    return np.array(F, dtype=np.int64), nu


def heightfield(n=24):
    F, _ = _grid(n, n)
    x, y = (g.ravel() for g in np.meshgrid(np.linspace(-1, 1, n + 1), np.linspace(-1, 1, n + 1)))
    return np.stack([x, y, 0.2 * np.sin(3 * x) * np.cos(2 * y) + 0.1 * x * y], axis=1), F


def cylinder(n=32, m=16):
    F, nu = _grid(n, m, periodic=True)
    u, v = (g.ravel() for g in np.meshgrid(np.arange(nu) * 2 * np.pi / nu, np.linspace(0, 2.0, m + 1)))
    r = 0.5 * (1 + 0.1 * np.sin(3 * v))
    return np.stack([r * np.cos(u), r * np.sin(u), v], axis=1), F


def hemisphere():
    """The faces of a bumpy icosphere above its equator (a jagged rim)."""
    ico = trimesh.creation.icosphere(3)
    keep = np.asarray(ico.vertices)[ico.faces].mean(axis=1)[:, 2] > 0
    used, F = np.unique(ico.faces[keep], return_inverse=True)
    V = np.asarray(ico.vertices)[used]
    return V * (1 + 0.05 * np.sin(6 * V[:, :1]) * np.cos(5 * V[:, 1:2])), F.reshape(-1, 3).astype(np.int64)


OPEN = {"heightfield": heightfield(), "cylinder": cylinder(), "hemisphere": hemisphere()}
LOOPS = {"heightfield": 1, "cylinder": 2, "hemisphere": 1}


def _rim(F):
    src, dst, _ = half_edges(F)
    b = half_edge_twins(F) < 0
    return src[b], dst[b]


def test_the_open_test_meshes_are_what_they_say():
    for name, (V, F) in OPEN.items():
        validate_mesh(V, F, name, allow_boundary=True)
        assert len(boundary_loops(F)) == LOOPS[name] and 600 <= len(F) <= 1200, (name, len(F))


@pytest.mark.parametrize("seed", [None, 2])
@pytest.mark.parametrize("name", sorted(OPEN))
def test_decimation_keeps_the_rim(name, seed):
    V, F = OPEN[name]
    dec = ssp.decimate(V, F, 200, seed=seed, progress=False)
    validate_mesh(dec.V, dec.F, name, allow_boundary=True)
    assert len(dec.F) in (199, 200)
    loops = boundary_loops(dec.F)
    assert len(loops) == LOOPS[name] and min(len(loop) for loop in loops) >= 3
    fine_rim = np.zeros(len(V), dtype=bool)
    fine_rim[_rim(F)[0]] = True
    coarse_rim = np.zeros(len(dec.V), dtype=bool)
    coarse_rim[_rim(dec.F)[0]] = True
    # rim vertices are fine rim vertices and interior ones stay inside (where they lie on the fine
    # surface, the map says: the next test)
    assert np.array_equal(coarse_rim, fine_rim[dec.vertex_ids])
    # no interior edge joining two boundary vertices was collapsed: the Euler characteristic is the fine one
    euler = lambda W, G: len(W) - len(np.unique(np.sort(G[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), 1), axis=0)) + len(G)
    assert euler(dec.V, dec.F) == euler(V, F)


@pytest.mark.parametrize("name", sorted(OPEN))
def test_ground_truth_on_the_fine_surface_unflipped_and_the_rim_on_the_rim(name):
    V, F = OPEN[name]
    pair = make_pair(V, F, 200, levels=2, seed=1, progress=False)
    Vn = normalize_unit_cube(V, authors=True)[0].astype(np.float64)
    gt = pair.gt.astype(np.float64)
    assert np.sqrt(igl.point_mesh_squared_distance(gt, Vn, F)[0].max()) <= 1e-6, name
    assert max(flipped_fractions(pair)) <= 0.002, (name, flipped_fractions(pair))
    # the finest level's boundary vertices map onto the fine mesh's boundary polyline
    finest = subdivision_levels(pair.F, 2)[-1].faces
    on_rim = np.unique(np.concatenate(_rim(finest)))
    a, b = _rim(F)
    A, B, P = Vn[a][None], Vn[b][None], gt[on_rim][:, None]
    t = np.clip(((P - A) * (B - A)).sum(2) / ((B - A) ** 2).sum(2), 0, 1)
    assert np.linalg.norm(P - (A + t[..., None] * (B - A)), axis=2).min(1).max() < 1e-6, name
    # and the map lands in real fine faces, with valid barycentric coordinates
    dec = ssp.decimate(Vn, F, 200, seed=1, progress=False)
    T, W = ssp.map_to_fine_faces(dec, *subdivision_barycentric(dec.F, 1)[:2])
    assert {tuple(sorted(t)) for t in T.tolist()} <= {tuple(sorted(f)) for f in F.tolist()}
    assert W.min() >= 0 and np.allclose(W.sum(1), 1)


def test_boundary_quadrics_are_the_rim_planes():
    V, F = OPEN["hemisphere"]
    Q = ssp.vertex_quadrics(V, F, boundary_weight=3.0) - ssp.vertex_quadrics(V, F, boundary_weight=0.0)
    expected = np.zeros_like(Q)  # explicitly, edge by edge
    for a, b, face in zip(*_rim(F), np.flatnonzero(half_edge_twins(F) < 0) // 3):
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
    V, F = OPEN["heightfield"]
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
    V, F = cylinder(n=6, m=4)  # 48 faces, two loops of 6; a tube needs 6 faces at least
    with pytest.warns(UserWarning, match="decimation stopped"):
        dec = ssp.decimate(V, F, 4, seed=0, progress=False)
    assert len(boundary_loops(dec.F)) == 2 and min(len(loop) for loop in boundary_loops(dec.F)) >= 3


def test_decimation_refuses_non_manifold_meshes():
    V, F = OPEN["heightfield"]
    r = int(_rim(F)[0][0])  # a triangle hung on a rim vertex by its corner: a bowtie
    Vb = np.concatenate([V, V[r] + [[0, -0.1, 0.5], [0.1, -0.1, 0.5]]])
    with pytest.raises(MeshError, match="non-manifold"):
        ssp.decimate(Vb, np.concatenate([F, [[r, len(V), len(V) + 1]]]), 200, progress=False)


# ---------------------------------------------------------------- pairs, batches, training


@pytest.fixture(scope="module")
def open_pairs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("open")
    for k, name in enumerate(("heightfield", "cylinder")):
        V, F = OPEN[name]
        save_pair(folder / f"{name}.npz", make_pair(V, F, 120 + 10 * k, levels=2, seed=k, name=name, progress=False))
    return folder


def test_open_pairs_save_load_and_count_their_vertices(open_pairs):
    for path in sorted(open_pairs.glob("*.npz")):
        pair = load_pair(path)
        levels = subdivision_levels(pair.F, 2)
        assert len(pair.gt) == levels[-1].n_coarse + len(levels[-1].edges)
        n_boundary = len(_rim(pair.F)[0])
        counts = level_vertex_counts(len(pair.V), len(pair.F), 2, n_boundary)
        assert counts == [len(pair.V)] + [lv.n_coarse + len(lv.edges) for lv in levels]
        assert pair.gt_level(1).shape == (counts[1], 3)


def test_load_pair_still_refuses_non_manifold_pairs(tmp_path):
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]])
    F = np.array([[0, 1, 2], [0, 1, 3], [1, 0, 4]])  # three faces on edge (0, 1)
    np.savez(tmp_path / "bad.npz", V=V, F=F, gt=np.zeros((20, 3)), levels=1)
    with pytest.raises(MeshError, match="non-manifold"):
        load_pair(tmp_path / "bad.npz")


def test_collate_of_open_meshes_equals_the_union_built_directly(open_pairs):
    samples = load_samples(open_pairs, 2)
    batch = collate(samples)
    union = subdivision_levels(batch.F, 2)
    for joined, direct, ops in zip(batch.topology, union, batch.topology):
        assert np.array_equal(joined.level.edges, direct.edges)
        assert np.array_equal(joined.level.flaps, direct.flaps)  # -1 corners stay -1
        assert (direct.flaps == -1).any()
        assert {tuple(f) for f in joined.level.faces.tolist()} == {tuple(f) for f in direct.faces.tolist()}
        assert torch.equal(ops.used, torch.as_tensor(direct.flaps[:, :, 1] >= 0))
    for w in batch.weights:
        assert float(w.sum()) == pytest.approx(1.0)
    _, _, maps = join_levels([(len(s.V), s.F, [lv.level for lv in s.topology]) for s in samples])
    for m, s in zip(maps, samples):
        assert torch.equal(batch.gt[torch.as_tensor(m)], s.gt)


def test_training_on_open_pairs_needs_a_boundary_network(open_pairs, tmp_path):
    config = TrainConfig(epochs=2, levels=2, batch_meshes=2, model_kwargs={"boundary": True}, lr=0.004)
    result = train(config, open_pairs, out_dir=tmp_path / "run", progress=False)
    assert len(result.history) == 2 and all(np.isfinite(row["train"]) for row in result.history)
    with pytest.raises(ValueError, match=r"have a boundary .*NMR\(boundary=True\)"):
        train(TrainConfig(epochs=1, levels=2), open_pairs, out_dir=tmp_path / "closed", progress=False)
    assert not (tmp_path / "closed").exists()
    pair = load_pair(open_pairs / "cylinder.npz")
    with torch.no_grad():
        (P,) = result.model(torch.as_tensor(pair.V), pair.F, levels=1)
    assert P.shape == (len(pair.gt_level(1)), 3) and torch.isfinite(P).all()


def test_warm_start_from_a_closed_model_keeps_its_closed_outputs_and_learns_the_rim(open_pairs, tmp_path, capsys):
    closed = load_checkpoint("nmr-fish")
    model = build_model(TrainConfig(model_kwargs={"boundary": True}, init="nmr-fish"))
    first = model.edge_feature_embedding.mlp.layer_in.weight
    assert first.shape[1] == closed.edge_feature_embedding.mlp.layer_in.weight.shape[1] + 1
    assert torch.equal(first[:, -1], torch.zeros(len(first)))  # the boundary flag's column starts at 0
    ico = trimesh.creation.icosphere(1)
    V, F = torch.as_tensor(ico.vertices, dtype=torch.float32), ico.faces
    with torch.no_grad():
        for ours, theirs in zip(model(V, F, levels=2), closed(V, F, levels=2)):
            assert torch.equal(ours, theirs)
    # the command line: --boundary builds NMR(boundary=True), --init starts it from the shipped model
    code = main(["train", str(open_pairs), "-o", str(tmp_path / "run"), "--epochs", "1", "--levels", "2",
                 "--boundary", "--init", "nmr-fish"])
    assert code == 0 and "best.pt" in capsys.readouterr().out
    trained = load_checkpoint(tmp_path / "run" / "best.pt")
    assert trained.boundary and trained.metadata["train_config"]["init"] == "nmr-fish"
    assert not torch.equal(trained.edge_feature_embedding.mlp.layer_in.weight[:, -1], first[:, -1])


def test_warm_start_refuses_another_network():
    with pytest.raises(ValueError, match="ns-fish: holds NeuralSubdivision, not the NMR being trained"):
        build_model(TrainConfig(init="ns-fish"))
    with pytest.raises(ValueError, match="holds NMR with features='p\\+l1\\+l2', not the features='p'"):
        build_model(TrainConfig(model_kwargs={"features": "p"}, init="nmr-fish"))
    with pytest.raises(ValueError, match="nmr-open: holds NMR with boundary=True, not the boundary=False"):
        build_model(TrainConfig(init="nmr-open"))
    with pytest.raises(CheckpointError, match="no such checkpoint"):
        build_model(TrainConfig(init="missing.pt"))
