import numpy as np
import torch
import trimesh
from scipy.spatial.transform import Rotation

from nmr_lite import load_checkpoint
from nmr_lite.checkpoints.format import save_checkpoint
from nmr_lite.nmr.connectivity import half_flaps
from nmr_lite.nmr.descriptor import uniform_laplacian
from nmr_lite.nmr.model import count_parameters
from nmr_lite.baselines.neural_subdivision import (
    NeuralSubdivision,
    mean_pool,
    rigid_half_flap_input,
)
from nmr_lite.nmr.topology import midpoint_subdivide, subdivision_levels

ICO = trimesh.creation.icosphere(1)


def bumpy_icosphere(subdivisions=1, seed=3):
    mesh = trimesh.creation.icosphere(subdivisions)
    rng = np.random.default_rng(seed)
    return mesh.vertices * (1 + 0.2 * rng.random((len(mesh.vertices), 1))), np.asarray(mesh.faces)


def test_parameter_count_follows_the_formula():
    H, D = 64, 32
    mlp = lambda d_in: d_in * H + H + H * H + H + H * D + D  # noqa: E731  three linear layers
    model = NeuralSubdivision(hidden=H, latent=D)
    assert count_parameters(model.initialization) == mlp(4 * 6 - 3)
    assert count_parameters(model.vertex_step) == count_parameters(model.edge_step) == mlp(4 * D - 3)
    assert count_parameters(model) == mlp(21) + 2 * mlp(125) == 36_256
    print(f"NeuralSubdivision(hidden=64, latent=32): {count_parameters(model):,} parameters")


def test_input_l1_is_liu_et_al_differential_coordinate(closed_mesh):
    """Their input: the mean of v_i - v_j over the outgoing half-edges, which is the uniform Laplacian l1."""
    _, V, F = closed_mesh
    flaps = half_flaps(F)
    differential = mean_pool(torch.tensor(V[flaps[:, 0]] - V[flaps[:, 1]]), torch.tensor(flaps[:, 0]), len(V))
    assert torch.allclose(differential, uniform_laplacian(torch.tensor(V), F, 1), atol=1e-12)


def test_rigid_half_flap_input_is_unscaled_and_in_the_half_edge_frame():
    V, F = bumpy_icosphere()
    flaps = torch.as_tensor(half_flaps(F))
    h = torch.cat([torch.tensor(V), torch.randn(len(V), 5, dtype=torch.float64)], dim=1)
    X, R = rigid_half_flap_input(h, flaps)
    length = torch.linalg.vector_norm(h[flaps[:, 1], :3] - h[flaps[:, 0], :3], dim=1)
    assert X.shape == (len(flaps), 4 * 8 - 3)
    assert torch.allclose(X[:, :5], h[flaps[:, 0], 3:])  # v_i's latent, unrotated
    assert torch.allclose(X[:, 5:8], torch.stack([length, 0 * length, 0 * length], dim=1), atol=1e-12)  # v_j on +x at its distance
    assert torch.allclose(R @ R.transpose(1, 2), torch.eye(3, dtype=torch.float64).expand_as(R), atol=1e-12)


def test_mean_pool():
    values = torch.tensor([[1.0], [3.0], [10.0]])
    assert torch.equal(mean_pool(values, torch.tensor([1, 1, 0]), 2), torch.tensor([[10.0], [2.0]]))


def test_shapes_and_finiteness_over_three_levels(closed_mesh):
    _, V, F = closed_mesh
    torch.manual_seed(0)
    model = NeuralSubdivision()
    topology = subdivision_levels(F, 3)
    with torch.no_grad():
        out = model(torch.tensor(V, dtype=torch.float32), F, 3, topology)
    assert len(out) == 3
    for P, level in zip(out, topology):
        assert P.shape == (level.n_coarse + len(level.edges), 3) and P.dtype == torch.float32
        assert torch.isfinite(P).all()
    # unlike NMR, old vertices move too
    assert not torch.allclose(out[0][: len(V)], torch.tensor(V, dtype=torch.float32))


def test_chunking_does_not_change_the_result():
    V, F = bumpy_icosphere()
    torch.manual_seed(0)
    model = NeuralSubdivision().double()
    with torch.no_grad():
        a = model(torch.tensor(V), F, 2)
        b = model(torch.tensor(V), F, 2, chunk_size=37)
    assert all(torch.allclose(x, y, atol=1e-12) for x, y in zip(a, b))


def test_output_is_rigid_motion_equivariant():
    """Every half-flap has its own frame (its own edge), so no ties: all vertices follow."""
    V, F = bumpy_icosphere()
    torch.manual_seed(0)
    model = NeuralSubdivision().double()
    Q = Rotation.random(random_state=4).as_matrix()
    t = np.array([1.0, -2.0, 3.0])
    with torch.no_grad():
        a = model(torch.tensor(V), F, 3)
        b = model(torch.tensor(V @ Q.T + t), F, 3)
    for x, y in zip(a, b):
        assert np.abs(y.numpy() - (x.numpy() @ Q.T + t)).max() < 1e-5


def test_output_is_not_scale_equivariant():
    """Paper Sec. 3: no scale normalisation, so 10x the input is not 10x the output."""
    V, F = bumpy_icosphere()
    torch.manual_seed(0)
    model = NeuralSubdivision().double()
    V1, _, _ = midpoint_subdivide(V, F)
    with torch.no_grad():
        (a,) = model(torch.tensor(V), F, 1)
        (b,) = model(torch.tensor(10 * V), F, 1)
    displacement, displacement_10 = a.numpy() - V1, b.numpy() - 10 * V1
    gap = np.linalg.norm(displacement_10 - 10 * displacement) / np.linalg.norm(10 * displacement)
    print(f"relative gap between f(10 V) - 10 M(V) and 10 (f(V) - M(V)): {gap:.3f}")
    assert gap > 0.1


def test_the_hook_reads_every_mlp_and_may_change_what_it_gives():
    """The hook of a layer above the network: called on every chunk of every MLP, its output used in place of y."""
    V, F = bumpy_icosphere()
    torch.manual_seed(0)
    model = NeuralSubdivision(hidden=16, latent=8).double()
    P = torch.tensor(V)
    level = subdivision_levels(F, 1)[0]
    calls = []

    def hook(mlp, X, y, D, rotate_features):
        calls.append((mlp, len(X), D, rotate_features))
        return y

    with torch.no_grad():
        plain = model.refine_level(model.initial_state(P, F), F, level)
        hooked = model.refine_level(model.initial_state(P, F, chunk_size=100, hook=hook), F, level, chunk_size=100, hook=hook)
        assert torch.equal(plain, hooked)
        n = 3 * len(F)  # half-flaps: 240, in chunks of 100
        assert calls == [(mlp, m, D, rotate) for mlp, D, rotate in ((model.initialization, 6, True), (model.vertex_step, 8, False),
                                                                    (model.edge_step, 8, False)) for m in (100, 100, n - 200)]
        still = lambda mlp, X, y, D, rotate_features: torch.zeros_like(y)  # noqa: E731  nothing moves
        h = model.refine_level(model.initial_state(P, F, hook=still), F, level, hook=still)
    assert torch.equal(h[:len(V), :3], P) and not h[:, 3:].any()
    assert torch.equal(h[len(V):, :3], 0.5 * (P[level.edges[:, 0]] + P[level.edges[:, 1]]))


def test_checkpoint_roundtrip(tmp_path):
    torch.manual_seed(0)
    model = NeuralSubdivision(hidden=16, latent=8)
    save_checkpoint(tmp_path / "ns.pt", model, loss="l2")
    loaded = load_checkpoint(tmp_path / "ns.pt")
    assert isinstance(loaded, NeuralSubdivision) and loaded.config == {"hidden": 16, "latent": 8}
    assert loaded.metadata == {"loss": "l2"} and not loaded.training
    V, F = bumpy_icosphere(0)
    with torch.no_grad():
        a = model(torch.tensor(V, dtype=torch.float32), F, 2)
        b = loaded(torch.tensor(V, dtype=torch.float32), F, 2)
    assert all(torch.equal(x, y) for x, y in zip(a, b))


def test_overfits_one_pair_with_l2():
    """A few dozen Adam steps on coarse icosahedron -> midpoints on the unit sphere cut the L2 loss."""
    mesh = trimesh.creation.icosphere(0)
    V, F = torch.tensor(mesh.vertices, dtype=torch.float32), np.asarray(mesh.faces)
    topology = subdivision_levels(F, 2)
    fine, _, _ = midpoint_subdivide(*midpoint_subdivide(mesh.vertices, F)[:2])  # level 2, then onto the sphere
    gt = torch.tensor(fine / np.linalg.norm(fine, axis=1, keepdims=True), dtype=torch.float32)
    torch.manual_seed(0)
    model = NeuralSubdivision()
    optimizer = torch.optim.Adam(model.parameters(), lr=2e-3)
    losses = []
    for _ in range(60):
        out = model(V, F, 2, topology)
        loss = sum(torch.mean((P - gt[: len(P)]) ** 2) for P in out)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    print(f"L2 loss: {losses[0]:.2e} -> {losses[-1]:.2e} in {len(losses)} steps")
    assert losses[-1] < 0.1 * losses[0]
