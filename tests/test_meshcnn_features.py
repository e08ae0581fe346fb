"""The MeshCNN input-feature variant of NMR (Table 5 ablation)."""

import numpy as np
import pytest
import torch
import trimesh
from scipy.spatial.transform import Rotation

from nmr_lite.checkpoint import model_from_checkpoint_dict, save_checkpoint
from nmr_lite.descriptor import (
    feature_dim,
    intrinsic_descriptor,
    intrinsic_descriptor_explicit,
    local_frames,
    meshcnn_features,
    meshcnn_features_explicit,
)
from nmr_lite.model import NMR, count_parameters
from nmr_lite.topology import half_flaps, midpoint_subdivide, subdivision_levels


def bumpy_icosphere(seed=3):
    mesh = trimesh.creation.icosphere(1)
    rng = np.random.default_rng(seed)
    return mesh.vertices * (1 + 0.2 * rng.random((len(mesh.vertices), 1))), np.asarray(mesh.faces)


def test_known_values_on_a_hinge_and_a_tetrahedron():
    # half-edge i -> j along x, k above it in the xy plane, l below it folded up by 60 degrees
    t = np.pi / 3
    P = torch.tensor([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -np.cos(t), np.sin(t)]], dtype=torch.float64)
    f = meshcnn_features(P, [0, 1, 2, 3]).numpy()
    assert np.allclose(f, [np.pi - t, np.pi / 4, np.pi / 4, 1, 1])  # dihedral, inner angles, height / base
    # regular tetrahedron: dihedral arccos(1/3), inner angles 60 degrees, height / base sqrt(3) / 2
    V = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float)
    F = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
    f = meshcnn_features(torch.tensor(V), half_flaps(F)).numpy()
    assert np.allclose(f, [np.arccos(1 / 3), np.pi / 3, np.pi / 3, np.sqrt(3) / 2, np.sqrt(3) / 2])


def test_explicit_and_vectorized_agree(closed_mesh):
    _, V, F = closed_mesh
    V1, F1, _ = midpoint_subdivide(V, F)
    flaps = subdivision_levels(F, 1)[0].flaps
    X, R, s = intrinsic_descriptor(torch.tensor(V1), F1, flaps, "meshcnn")
    X2, R2, s2 = intrinsic_descriptor_explicit(V1, F1, flaps, "meshcnn")
    assert X.shape == (len(flaps), 6, feature_dim("meshcnn")) == (len(flaps), 6, 5)
    assert np.allclose(X.numpy(), X2, atol=1e-7)  # arccos (loop) loses ~1e-8 near 0 and pi; atan2 does not
    assert np.allclose(R.numpy(), R2, atol=1e-12) and np.allclose(s.numpy(), s2)
    # a half-edge and its twin describe the same edge
    flaps = half_flaps(F)
    assert np.allclose(meshcnn_features_explicit(V, flaps), meshcnn_features_explicit(V, flaps[:, [1, 0, 3, 2]]))


@pytest.mark.parametrize("seed", range(5))
def test_invariant_to_similarity_transforms(seed):
    V, F = bumpy_icosphere(seed)
    rng = np.random.default_rng(seed)
    W = rng.uniform(0.01, 100) * V @ Rotation.random(random_state=seed).as_matrix().T + rng.uniform(-100, 100, 3)
    flaps = half_flaps(F)
    assert np.allclose(meshcnn_features(torch.tensor(W), flaps).numpy(), meshcnn_features(torch.tensor(V), flaps).numpy(), atol=1e-9)


def test_gradient_is_finite_through_flat_edges():
    """Midpoint subdivision makes many exactly flat edges; atan2 keeps their gradient finite."""
    V, F = bumpy_icosphere()
    V1, F1, _ = midpoint_subdivide(V, F)
    P = torch.tensor(V1, requires_grad=True)
    features = meshcnn_features(P, subdivision_levels(F, 1)[0].flaps)
    assert np.isclose(features[..., 0].detach().numpy(), np.pi).mean() > 0.3  # flat: dihedral pi
    features.sum().backward()
    assert torch.isfinite(P.grad).all()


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
