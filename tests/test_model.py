from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh
from scipy.spatial.transform import Rotation

from nmr_lite import load_checkpoint, refine
from nmr_lite.checkpoints.files import CheckpointError
from nmr_lite.checkpoints.format import model_from_checkpoint_dict, save_checkpoint
from nmr_lite.checkpoints.shipped import DEFAULT_MODEL, INPUT_KINDS, MADE_FOR, PRETRAINED, checkpoint_path
from nmr_lite.nmr.descriptor import local_frames
from nmr_lite.nmr.meshcnn_features import meshcnn_features
from nmr_lite.nmr.model import (
    AGGREGATIONS,
    NMR,
    GraphAttentionAggregation,
    channel_normalize,
    count_parameters,
)
from nmr_lite.mesh.checks import MeshError
from nmr_lite.baselines.neural_subdivision import NeuralSubdivision
from nmr_lite.nmr.operators import level_operators
from nmr_lite.nmr.topology import midpoint_subdivide, subdivision_levels
from tests.fixtures import bumpy_icosphere, hemisphere


def test_table1_sizes_give_25827_parameters():
    model = NMR()
    assert count_parameters(model) == 25_827
    assert count_parameters(model.edge_feature_embedding) == 33 * 64 + 64 + 2 * (64 * 64 + 64)
    assert count_parameters(model.graph_attention_aggregation) == 67 * 64 + 64 + 2 * (64 * 64 + 64)
    assert count_parameters(model.vertex_reposition) == 64 * 32 + 32 + 32 * 16 + 16 + 16 * 3 + 3


def test_channel_normalize_uses_unbiased_std():
    f = torch.randn(5, 6, 8, dtype=torch.float64)
    g = channel_normalize(f)
    assert torch.allclose(g.mean(dim=1), torch.zeros(5, 8, dtype=torch.float64), atol=1e-12)
    assert torch.allclose(g.std(dim=1, unbiased=True), torch.ones(5, 8, dtype=torch.float64), atol=1e-6)


def test_attention_weights_are_a_softmax_over_the_six_edges():
    torch.manual_seed(0)
    g = GraphAttentionAggregation(64)
    f, spatial = torch.randn(10, 6, 64), torch.randn(10, 6, 3)
    a = g.attention_weights(f, spatial)
    assert torch.allclose(a.sum(dim=1), torch.ones(10, 64), atol=1e-6) and (a > 0).all()
    assert torch.allclose(g(f, spatial), (a * f).sum(dim=1))  # eq. 9 weights the un-normalised features


@pytest.mark.parametrize("aggregation", AGGREGATIONS)
@pytest.mark.parametrize("features", ["p", "p+l1", "p+l1+l2"])
def test_every_variant_refines_and_keeps_old_vertices(closed_mesh, aggregation, features):
    _, V, F = closed_mesh
    torch.manual_seed(0)
    model = NMR(features=features, aggregation=aggregation)
    topology = subdivision_levels(F, 2)
    out = model(torch.tensor(V, dtype=torch.float32), F, 2, topology)
    for P, level in zip(out, topology):
        assert P.shape == (level.n_coarse + len(level.edges), 3) and torch.isfinite(P).all()
    assert torch.equal(out[0][: len(V)], torch.tensor(V, dtype=torch.float32))
    assert torch.equal(out[1][: len(out[0])], out[0])


def test_chunking_does_not_change_the_result(closed_mesh):
    _, V, F = closed_mesh
    torch.manual_seed(0)
    model = NMR()
    P = torch.tensor(V, dtype=torch.float64)
    model = model.double()
    a = model(P, F, 2)
    b = model(P, F, 2, chunk_size=7)
    assert all(torch.allclose(x, y, atol=1e-12) for x, y in zip(a, b))


def test_network_output_is_similarity_equivariant():
    """Scale, rotate and translate the input: the refined mesh follows (the paper's claim)."""
    mesh = trimesh.creation.icosphere(1)
    rng = np.random.default_rng(3)
    V = mesh.vertices * (1 + 0.2 * rng.random((len(mesh.vertices), 1)))
    torch.manual_seed(0)
    model = NMR().double()
    Q = Rotation.random(random_state=4).as_matrix()
    W = 7.5 * V @ Q.T + [1.0, -2.0, 3.0]
    with torch.no_grad():
        (a,) = model(torch.tensor(V), mesh.faces, 1)
        (b,) = model(torch.tensor(W), mesh.faces, 1)
    expected = 7.5 * a.numpy() @ Q.T + [1.0, -2.0, 3.0]
    # new vertices follow the transform wherever the longest half-edge is unambiguous
    level = subdivision_levels(mesh.faces, 1)[0]
    P1 = np.concatenate([V, (V[level.edges[:, 0]] + V[level.edges[:, 1]]) / 2])
    lengths = np.sort(np.linalg.norm(P1[level.flaps[:, :, 1]] - P1[level.flaps[:, :, 0]], axis=2), axis=1)
    clear = lengths[:, -1] - lengths[:, -2] > 1e-9 * lengths[:, -1]
    assert clear.mean() > 0.5
    assert np.allclose(b.numpy()[: len(V)], W)
    assert np.allclose(b.numpy()[len(V):][clear], expected[len(V):][clear], atol=1e-9)


def test_checkpoint_roundtrip(tmp_path):
    torch.manual_seed(0)
    model = NMR(aggregation="max", features="p+l1")
    save_checkpoint(tmp_path / "m.pt", model, seed=1)
    ckpt = torch.load(tmp_path / "m.pt", weights_only=True)
    loaded = model_from_checkpoint_dict(ckpt, "m.pt")
    assert loaded.config == model.config and loaded.metadata == {"seed": 1}
    for (k, v), (k2, v2) in zip(model.state_dict().items(), loaded.state_dict().items()):
        assert k == k2 and torch.equal(v, v2)


def test_not_a_checkpoint():
    with pytest.raises(CheckpointError, match="not an NMR checkpoint"):
        model_from_checkpoint_dict({"foo": torch.zeros(1)}, "x.pt")


def test_released_attention_input_needs_l2():
    with pytest.raises(ValueError, match="needs features"):
        NMR(features="p", attention_input="centre_l2")


def test_shipped_models_load_and_refine():
    nmr, ns = load_checkpoint("nmr-fish"), load_checkpoint("ns-fish")  # the networks with their rules on top
    assert set(PRETRAINED) == {"nmr-fish", "ns-fish", "nmr-part", "nmr-mix", "nmr-open", "nmr-real", "nmr-subset"}
    assert isinstance(nmr.network, NMR) and count_parameters(nmr) == 25_827 and nmr.network.attention_input == "v_j"
    assert isinstance(ns.network, NeuralSubdivision)
    assert nmr.metadata["train_config"]["epochs"] == 500 and nmr.metadata["seed"] == 0
    for name in ("nmr-part", "nmr-mix"):  # the style models: the paper's network and recipe on other data
        style = load_checkpoint(name)
        assert count_parameters(style) == 25_827 and style.metadata["train_config"] == nmr.metadata["train_config"]
        assert checkpoint_path(name).stat().st_size < 1_000_000
    sampled = load_checkpoint("nmr-open")  # the boundary network, started from nmr-mix
    assert sampled.boundary and count_parameters(sampled) == 25_891
    assert sampled.metadata["train_config"]["init"] == "nmr-mix" and checkpoint_path("nmr-open").stat().st_size < 1_000_000
    assert DEFAULT_MODEL == "nmr-real"  # the default: nmr-open trained further on quadric-placed real pairs
    real = load_checkpoint(DEFAULT_MODEL)
    assert real.boundary and count_parameters(real) == 25_891 and real.metadata["train_config"]["init"] == "nmr-open"
    assert real.domain is not None and checkpoint_path("nmr-real").stat().st_size < 1_000_000
    subset = load_checkpoint(INPUT_KINDS["subset"][0])  # nmr-open trained further on subset-style pairs
    assert subset.name == "nmr-subset" and MADE_FOR["nmr-subset"] == "subset"
    assert subset.boundary and count_parameters(subset) == 25_891 and subset.metadata["train_config"]["init"] == "nmr-open"
    assert subset.domain is not None and checkpoint_path("nmr-subset").stat().st_size < 1_000_000
    train = subset.metadata["data"]["train"]  # real_subset_pairs' (three warped copies too) and cad_subset_pairs'
    assert train["files"] == 586 and [Path(p).name for p in train["path"][:3]] == ["real_subset_train",
                                                                                   "real_subset_open_train",
                                                                                   "cad_subset_train"]
    copies = [int(Path(p).name.split("_warp")[1][0]) for p in train["path"][3:]]  # the warped pairs, file by file
    assert len(copies) == 586 - 283 and set(copies[:102]) == {0} and set(copies[102:]) == {1, 2}  # copy 0 first
    mesh = trimesh.creation.icosphere(1)
    for model in (None, nmr, ns):  # None: the default, nmr-real
        (V1, F1), (V2, F2) = refine(mesh.vertices, mesh.faces, 2, model=model)
        assert len(F2) == 16 * len(mesh.faces) and np.isfinite(V2).all()
        # a refined sphere stays close to the sphere
        assert np.abs(np.linalg.norm(V2, axis=1) - 1).max() < 0.1


def test_new_vertices_are_midpoints_and_offsets_of_the_filter_or_the_residual_hook(closed_mesh):
    _, V, F = closed_mesh
    torch.manual_seed(0)
    model = NMR().double()
    P = torch.tensor(V)
    level = subdivision_levels(F, 1)[0]
    with torch.no_grad():
        ops = model.operators(level, P)
        assert model.operators(ops, P) is ops  # operators built once (training's) are taken as they are
        midpoints, offsets = model.new_vertices(P, ops)
        assert torch.allclose(midpoints, 0.5 * (P[level.edges[:, 0]] + P[level.edges[:, 1]]), atol=1e-15)
        assert torch.equal(model.refine_level(P, F, level), torch.cat([P, midpoints + offsets]))
        seen = []

        def residual(X, spatial, used):  # the hook a layer above the network changes the residual through
            seen.append(len(X))
            assert used is None and torch.equal(spatial, model.spatial_vectors(X))
            return model.filter(X, spatial, used)

        assert torch.equal(model.new_vertices(P, ops, chunk_size=7, residual=residual)[1],
                           model.new_vertices(P, ops, chunk_size=7)[1])  # the same chunks: the same sums
        assert seen == [7] * (len(offsets) // 7) + [len(offsets) % 7] * (len(offsets) % 7 > 0)  # once per chunk
        still = model.new_vertices(P, ops, residual=lambda X, spatial, used: torch.zeros(len(X), 3, dtype=X.dtype))
        assert torch.equal(still[0], midpoints) and not still[1].any()  # no residual: midpoint subdivision


# ---------------------------------------------------------------- meshes with boundary

HEMISPHERE = hemisphere()


def test_the_boundary_flag_adds_one_input_and_64_parameters():
    model = NMR(boundary=True)
    assert count_parameters(model) == 25_827 + 64 == 25_891
    assert model.edge_feature_embedding.mlp.layer_in.in_features == 34 and model.config["boundary"] is True
    assert "boundary" not in NMR().config  # closed-mesh models and their checkpoints are as they were
    torch.manual_seed(0)
    a = NMR(boundary=False).state_dict()
    torch.manual_seed(0)
    assert all(torch.equal(v, w) for v, w in zip(a.values(), NMR().state_dict().values()))
    with pytest.raises(ValueError, match="boundary=True needs vertex features"):
        NMR(features="meshcnn", boundary=True)


@pytest.mark.parametrize("aggregation", AGGREGATIONS)
def test_masked_aggregation_reads_only_the_used_edges(aggregation):
    torch.manual_seed(0)
    g = GraphAttentionAggregation(64, aggregation)
    f, spatial = torch.randn(10, 6, 64), torch.randn(10, 6, 3)
    used = torch.ones(10, 6, dtype=torch.bool)
    used[::2, 1:3] = False  # a boundary edge: slots 1, 2 (or 4, 5) empty
    used[1::2, 4:] = False
    noise = torch.where(used[:, :, None], 0.0, 1e3 * torch.randn(10, 6, 64))
    assert torch.equal(g(f, spatial, used), g(f + noise, spatial + noise[:, :, :3], used))
    all_used = torch.ones(10, 6, dtype=torch.bool)
    assert torch.equal(g(f, spatial, all_used), g(f, spatial))  # the masked path with every slot used: bit for bit
    if aggregation == "attention":
        a = g.attention_weights(f, spatial, used)
        assert (a[~used] == 0).all() and (a[used] > 0).all()
        assert torch.allclose(a.sum(dim=1), torch.ones(10, 64), atol=1e-6)
        assert torch.allclose(g(f, spatial, used), (a * f).sum(dim=1))
    if aggregation == "average":
        assert torch.allclose(g(f, spatial, used)[0], f[0, [0, 3, 4, 5]].mean(dim=0))


def test_masked_channel_normalize_is_eq6_over_the_used_edges():
    f = torch.randn(5, 6, 8, dtype=torch.float64)
    used = torch.tensor([[True, False, False, True, True, True]] * 5)
    g = channel_normalize(f, used=used)
    assert (g[~used] == 0).all()
    assert torch.allclose(g[:, [0, 3, 4, 5]], channel_normalize(f[:, [0, 3, 4, 5]]), atol=1e-12)


@pytest.mark.parametrize("aggregation", AGGREGATIONS)
def test_closed_meshes_take_the_unmasked_path_bit_for_bit(closed_mesh, aggregation):
    _, V, F = closed_mesh
    ops = level_operators(subdivision_levels(F, 1)[0], torch.float64)
    assert ops.used is None  # a closed mesh: nothing masked, the arithmetic of before
    torch.manual_seed(0)
    model = NMR(aggregation=aggregation, boundary=True).double()  # an all-zero flag and, below, an all-True mask
    masked = ops._replace(used=torch.ones(len(ops.ring), 6, dtype=torch.bool))
    P = torch.tensor(V)
    with torch.no_grad():
        assert torch.equal(model.refine_level(P, F, ops), model.refine_level(P, F, masked))


@pytest.mark.parametrize("aggregation", AGGREGATIONS)
def test_a_boundary_model_refines_an_open_mesh(aggregation):
    V, F = HEMISPHERE
    torch.manual_seed(0)
    model = NMR(aggregation=aggregation, boundary=True)
    out = model(torch.tensor(V, dtype=torch.float32), F, 2)
    assert all(torch.isfinite(P).all() for P in out) and torch.equal(out[0][: len(V)], torch.tensor(V, dtype=torch.float32))
    out[-1].sum().backward()  # gradients flow through the masked path, finite
    assert all(torch.isfinite(p.grad).all() for p in model.parameters() if p.grad is not None)
    with pytest.raises(ValueError, match="the mesh has a boundary"):
        NMR()(torch.tensor(V), F, 1)
    with pytest.raises(ValueError, match=r"refines closed meshes only \(build NMR\(boundary=True\)\)"):
        NMR().operators(subdivision_levels(F, 1)[0], torch.tensor(V))


@pytest.mark.parametrize("name", ["icosphere", "hemisphere"])
def test_a_boundary_model_is_similarity_equivariant(name):
    V, F = (trimesh.creation.icosphere(1).vertices, trimesh.creation.icosphere(1).faces) if name == "icosphere" else HEMISPHERE
    V = V * (1 + 0.2 * np.random.default_rng(3).random((len(V), 1)))
    torch.manual_seed(0)
    model = NMR(boundary=True).double()
    Q = Rotation.random(random_state=4).as_matrix()
    W = 7.5 * V @ Q.T + [1.0, -2.0, 3.0]
    with torch.no_grad():
        (a,) = model(torch.tensor(V), F, 1)
        (b,) = model(torch.tensor(W), F, 1)
    level = subdivision_levels(F, 1)[0]
    P1 = np.concatenate([V, (V[level.edges[:, 0]] + V[level.edges[:, 1]]) / 2])
    lengths = np.linalg.norm(P1[level.flaps[:, :, 1]] - P1[level.flaps[:, :, 0]], axis=2)
    lengths = np.sort(np.where((level.flaps >= 0).all(axis=2), lengths, -1.0), axis=1)
    clear = lengths[:, -1] - lengths[:, -2] > 1e-9 * lengths[:, -1]
    assert clear.mean() > 0.5
    expected = 7.5 * a.numpy() @ Q.T + [1.0, -2.0, 3.0]
    assert np.allclose(b.numpy()[len(V):][clear], expected[len(V):][clear], atol=1e-9)


def test_refine_takes_an_open_mesh_only_with_a_boundary_model(tmp_path):
    V, F = HEMISPHERE
    torch.manual_seed(0)
    model = NMR(boundary=True)
    save_checkpoint(tmp_path / "b.pt", model)
    for m in (model, tmp_path / "b.pt"):
        (V1, F1), (V2, F2) = refine(V, F, 2, model=m, name="cap.obj")
        assert len(F2) == 16 * len(F) and np.isfinite(V2).all() and np.allclose(V1[: len(V)], V)
    (_, _), (V2, F2) = refine(V, F, 2, name="cap.obj")  # the default model, nmr-real, has seen boundaries
    assert len(F2) == 16 * len(F) and np.isfinite(V2).all()
    for m in ("nmr-mix", "ns-fish", NMR()):
        with pytest.raises(MeshError, match=r"cap.obj: \d+ boundary edges .* the mesh is not closed\. .*classic scheme "
                                            r"\(method='loop'.*NMR\(boundary=True\)"):
            refine(V, F, 1, model=m, name="cap.obj")
    bowtie = np.concatenate([V, V[:1] + [0.0, 0.0, 5.0], V[:1] + [1.0, 0.0, 5.0]])
    with pytest.raises(MeshError, match="non-manifold"):  # a second fan at vertex 0
        refine(bowtie, np.concatenate([F, [[0, len(V), len(V) + 1]]]), 1, model=model)


# ---------------------------------------------------------------- NMR on MeshCNN input features (Table 5's ablation)


def test_nmr_meshcnn_sizes_and_wiring():
    torch.manual_seed(0)
    model = NMR(features="meshcnn").double()
    assert model.edge_feature_embedding.mlp.layer_in.in_features == 5
    assert count_parameters(model) == 25_827 - (33 - 5) * 64
    V, F = bumpy_icosphere()
    level = subdivision_levels(F, 1)[0]
    with torch.no_grad():
        out = model.refine_level(torch.tensor(V), None, level)
        # by hand: MeshCNN features into E, v_j in the longest half-edge's frame (over s) into G, eq. 10
        V1 = torch.tensor(midpoint_subdivide(V, F)[0])
        flaps = torch.as_tensor(level.flaps)
        R, s = local_frames(V1, flaps)
        v_j = torch.einsum("nab,nfb->nfa", R, V1[flaps[:, :, 1]] - V1[flaps[:, :1, 0]]) / s[:, None, None]
        r = model.filter(meshcnn_features(V1, flaps), v_j)
        expected = V1[len(V):] + s[:, None] * torch.einsum("nab,na->nb", R, r)
    assert torch.allclose(out[len(V):], expected, atol=1e-12) and torch.equal(out[: len(V)], torch.tensor(V))
    with pytest.raises(ValueError, match="pass spatial"):
        model.filter(meshcnn_features(V1, flaps))
    with pytest.raises(ValueError, match="needs features"):
        NMR(features="meshcnn", attention_input="centre_l2")


def test_nmr_meshcnn_refines_similarity_equivariantly():
    V, F = bumpy_icosphere()
    torch.manual_seed(0)
    model = NMR(features="meshcnn").double()
    Q = Rotation.random(random_state=4).as_matrix()
    W = 7.5 * V @ Q.T + [1.0, -2.0, 3.0]
    with torch.no_grad():
        a = model(torch.tensor(V), F, 2)
        b = model(torch.tensor(W), F, 2)
    assert all(torch.isfinite(x).all() for x in a)
    # level 1, where the frame's longest half-edge is unambiguous (elsewhere rounding picks the frame)
    level = subdivision_levels(F, 1)[0]
    P1 = midpoint_subdivide(V, F)[0]
    lengths = np.sort(np.linalg.norm(P1[level.flaps[:, :, 1]] - P1[level.flaps[:, :, 0]], axis=2), axis=1)
    clear = lengths[:, -1] - lengths[:, -2] > 1e-9 * lengths[:, -1]
    assert clear.mean() > 0.5
    expected = 7.5 * a[0].numpy() @ Q.T + [1.0, -2.0, 3.0]
    assert np.allclose(b[0].numpy()[len(V):][clear], expected[len(V):][clear], atol=1e-9)


def test_nmr_meshcnn_checkpoint_roundtrip(tmp_path):
    torch.manual_seed(0)
    model = NMR(features="meshcnn")
    save_checkpoint(tmp_path / "m.pt", model)
    loaded = model_from_checkpoint_dict(torch.load(tmp_path / "m.pt", weights_only=True), "m.pt")
    assert loaded.config == model.config and loaded.config["features"] == "meshcnn"
    assert all(torch.equal(v, w) for v, w in zip(model.state_dict().values(), loaded.state_dict().values()))
