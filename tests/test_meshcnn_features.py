"""MeshCNN's edge features (:mod:`nmr_lite.nmr.meshcnn_features`), the input of the Table 5 ablation."""

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from nmr_lite.nmr.connectivity import half_flaps
from nmr_lite.nmr.descriptor import feature_dim, intrinsic_descriptor, intrinsic_descriptor_explicit
from nmr_lite.nmr.meshcnn_features import meshcnn_features, meshcnn_features_explicit
from nmr_lite.nmr.topology import midpoint_subdivide, subdivision_levels
from tests.fixtures import bumpy_icosphere


def test_meshcnn_features_known_values_on_a_hinge_and_a_tetrahedron():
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


def test_meshcnn_features_explicit_and_vectorized_agree(closed_mesh):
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
def test_meshcnn_features_are_invariant_to_similarity_transforms(seed):
    V, F = bumpy_icosphere(seed)
    rng = np.random.default_rng(seed)
    W = rng.uniform(0.01, 100) * V @ Rotation.random(random_state=seed).as_matrix().T + rng.uniform(-100, 100, 3)
    flaps = half_flaps(F)
    assert np.allclose(meshcnn_features(torch.tensor(W), flaps).numpy(), meshcnn_features(torch.tensor(V), flaps).numpy(), atol=1e-9)


def test_meshcnn_features_gradient_is_finite_through_flat_edges():
    """Midpoint subdivision makes many exactly flat edges; atan2 keeps their gradient finite."""
    V, F = bumpy_icosphere()
    V1, F1, _ = midpoint_subdivide(V, F)
    P = torch.tensor(V1, requires_grad=True)
    features = meshcnn_features(P, subdivision_levels(F, 1)[0].flaps)
    assert np.isclose(features[..., 0].detach().numpy(), np.pi).mean() > 0.3  # flat: dihedral pi
    features.sum().backward()
    assert torch.isfinite(P.grad).all()
