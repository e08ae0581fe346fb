import numpy as np
import pytest
import torch
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from nmr_lite.nmr.connectivity import laplacian_neighbours
from nmr_lite.nmr.descriptor import (
    TIE_TOLERANCE,
    complete_half_flaps,
    feature_dim,
    intrinsic_descriptor,
    intrinsic_descriptor_explicit,
    local_frames,
    local_frames_explicit,
    ring_frames,
    uniform_laplacian,
    uniform_laplacian_explicit,
)
from nmr_lite.mesh.checks import edge_face_incidence
from nmr_lite.nmr.operators import laplacian_operator
from nmr_lite.nmr.topology import midpoint_subdivide, subdivision_levels
from tests.fixtures import cylinder, grid, hemisphere

ICO = trimesh.creation.icosphere(1)
OPEN_MESHES = {"hemisphere": hemisphere(), "cylinder": cylinder(), "grid": grid()}


def subdivided(V, F):
    level = subdivision_levels(F, 1)[0]
    V1, F1, _ = midpoint_subdivide(V, F)
    return V1, F1, level.flaps


def test_uniform_laplacian_loop_and_vectorized_agree(closed_mesh):
    _, V, F = closed_mesh
    for order in (1, 2):
        expected = uniform_laplacian_explicit(V, F, order)
        assert np.allclose(uniform_laplacian(torch.tensor(V), F, order).numpy(), expected, atol=1e-12)


@pytest.mark.parametrize("name", sorted(OPEN_MESHES))
def test_boundary_laplacian_loop_vectorized_and_matrix_agree(name):
    V, F = OPEN_MESHES[name]
    V1, F1, _ = midpoint_subdivide(V, F)
    for order in (1, 2):
        expected = uniform_laplacian_explicit(V1, F1, order)
        assert np.allclose(uniform_laplacian(torch.tensor(V1), F1, order).numpy(), expected, atol=1e-12)
    assert np.allclose(laplacian_operator(F1, len(V1)) @ V1, uniform_laplacian_explicit(V1, F1), atol=1e-12)
    src, dst, degree = laplacian_neighbours(F1, len(V1))
    E, counts = edge_face_incidence(F1)
    rim = np.unique(E[counts == 1])
    assert (degree[rim] == 2).all() and len(src) == degree.sum() and (degree[np.setdiff1d(src, rim)] >= 3).all()


def test_boundary_laplacian_is_the_curve_laplacian():
    """On a flat grid the rim is straight: l1 is 0 along it, away from the corners (one-sided, it would not be)."""
    V, F = grid(5, height=np.zeros((5, 5)))
    l1 = uniform_laplacian(torch.tensor(V), F).numpy()
    edge_middles = [1, 2, 3, 5, 10, 15, 9, 14, 19, 21, 22, 23]
    assert np.allclose(l1[edge_middles], 0, atol=1e-15)
    assert np.allclose(l1[0], V[0] - (V[1] + V[5]) / 2)  # a corner: its two rim neighbours
    assert np.allclose(l1[12], V[12] - V[[7, 11, 13, 17, 6, 18]].mean(axis=0))  # inside: the one-ring


def test_uniform_laplacian_of_regular_tet_points_outward():
    V = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float)
    F = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
    l1 = uniform_laplacian(torch.tensor(V), F).numpy()
    assert np.allclose(l1, V * 4 / 3)  # p - mean of the other three = p + p/3
    l2 = uniform_laplacian(torch.tensor(V), F, 2).numpy()
    assert np.allclose(l2, l1 * 4 / 3)


def test_local_frames_loop_and_vectorized_agree(closed_mesh):
    _, V, F = closed_mesh
    V1, _, flaps = subdivided(V, F)
    R, s = local_frames(torch.tensor(V1), flaps)
    R2, s2 = local_frames_explicit(V1, flaps)
    assert np.allclose(R.numpy(), R2, atol=1e-12) and np.allclose(s.numpy(), s2)
    assert np.allclose(R.numpy() @ R.numpy().transpose(0, 2, 1), np.eye(3), atol=1e-12)  # orthonormal
    assert np.allclose(np.linalg.det(R.numpy()), 1)  # right-handed


@pytest.mark.parametrize("features", ["p", "p+l1", "p+l1+l2"])
def test_descriptor_loop_and_vectorized_agree(closed_mesh, features):
    _, V, F = closed_mesh
    V1, F1, flaps = subdivided(V, F)
    X, _, _ = intrinsic_descriptor(torch.tensor(V1), F1, flaps, features)
    X2, _, _ = intrinsic_descriptor_explicit(V1, F1, flaps, features)
    assert X.shape == (len(flaps), 6, feature_dim(features))
    assert np.allclose(X.numpy(), X2, atol=1e-12)


def test_descriptor_layout(closed_mesh):
    _, V, F = closed_mesh
    V1, F1, flaps = subdivided(V, F)
    X, _, _ = intrinsic_descriptor(torch.tensor(V1), F1, flaps)
    X = X.numpy()
    # the centre's Laplacians (columns 0-5) are the same for all six half-flaps
    assert np.allclose(X[:, :, :6].std(axis=1), 0)
    # v_j lies on the unit sphere for the chosen edge, inside it for the others (eq. 2), up to the
    # tie tolerance: a half-edge at most TIE_TOLERANCE shorter than the longest may be the chosen one
    r = np.linalg.norm(X[:, :, 6:9], axis=2)
    assert np.all(r <= 1 / (1 - TIE_TOLERANCE) + 1e-12) and np.allclose(np.abs(r - 1).min(axis=1), 0)
    # and the chosen half-edge is the x axis
    assert np.all(np.isclose(X[:, :, 6:9], [1, 0, 0], atol=1e-12).all(axis=2).any(axis=1))


@pytest.mark.parametrize("name", sorted(OPEN_MESHES))
def test_descriptor_loop_and_vectorized_agree_on_open_meshes(name):
    V, F = OPEN_MESHES[name]
    V1, F1, flaps = subdivided(V, F)
    assert (flaps == -1).any()
    X, R, s = intrinsic_descriptor(torch.tensor(V1), F1, flaps)
    X2, R2, s2 = intrinsic_descriptor_explicit(V1, F1, flaps)
    assert np.allclose(X.numpy(), X2, atol=1e-12) and np.allclose(R.numpy(), R2, atol=1e-12) and np.allclose(s, s2)
    R3, s3 = local_frames(torch.tensor(V1), flaps)
    assert torch.equal(R3, R) and torch.equal(s3, s)
    assert np.allclose(R.numpy() @ R.numpy().transpose(0, 2, 1), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(R.numpy()), 1)
    # no invented corner: a far-away vertex at index -1 (where a missing corner would read) changes nothing
    far = torch.tensor(np.concatenate([V1, [[1e6, -1e6, 1e6]]]))
    Y, Q, t = intrinsic_descriptor(far, F1, flaps)
    assert torch.equal(Y, X) and torch.equal(Q, R) and torch.equal(t, s)
    # the frame's x is the longest complete half-flap's edge; empty slots have an all-zero input
    used = torch.as_tensor(flaps[:, :, 1] >= 0)
    complete = complete_half_flaps(used)
    assert (complete.sum(dim=1) >= 2).all() and torch.equal(complete, torch.as_tensor((flaps >= 0).all(axis=2)))
    assert (X[~used] == 0).all()
    ring = torch.tensor(V1)[torch.as_tensor(flaps[:, :, 1])] - torch.tensor(V1)[torch.as_tensor(flaps[:, :, 0])]
    assert torch.equal(ring_frames(torch.where(used[:, :, None], ring, 0), TIE_TOLERANCE, complete)[0], R)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    scale=st.floats(0.01, 100.0),
    shift=st.tuples(*[st.floats(-100, 100)] * 3),
)
@pytest.mark.parametrize("name", ["icosphere", "hemisphere"])
def test_descriptor_is_invariant_to_similarity_transforms(name, seed, scale, shift):
    V, F = (np.asarray(ICO.vertices), ICO.faces) if name == "icosphere" else OPEN_MESHES[name]
    V = V * (1 + 0.2 * np.random.default_rng(seed).random((len(V), 1)))
    V1, F1, flaps = subdivided(V, F)
    rotation = Rotation.random(random_state=seed).as_matrix()
    W1 = scale * V1 @ rotation.T + np.asarray(shift)
    X, _, s = intrinsic_descriptor(torch.tensor(V1), F1, flaps)
    Y, _, t = intrinsic_descriptor(torch.tensor(W1), F1, flaps)
    assert np.allclose(t.numpy(), scale * s.numpy())
    # The two halves of a split edge have the same length in exact arithmetic;
    # where they are the longest, rounding alone picks the frame's x axis, so
    # the descriptor is defined up to that choice. Elsewhere it must not move.
    lengths = np.linalg.norm(V1[flaps[:, :, 1]] - V1[flaps[:, :, 0]], axis=2)
    lengths = np.sort(np.where((flaps >= 0).all(axis=2), lengths, -1.0), axis=1)  # frames: complete half-flaps
    tied = lengths[:, -1] - lengths[:, -2] < 1e-9 * lengths[:, -1]
    assert tied.mean() < 0.5
    assert np.allclose(Y.numpy()[~tied], X.numpy()[~tied], atol=1e-5)
    # a tied vertex keeps its descriptor or takes the other half as x: the same
    # faces give z, so that is a half-turn about z, (x, y, z) -> (-x, -y, z)
    half_turn = np.tile([-1.0, -1.0, 1.0], 11)
    for n in np.flatnonzero(tied):
        same = np.allclose(Y[n].numpy(), X[n].numpy(), atol=1e-5)
        assert same or np.allclose(Y[n].numpy(), X[n].numpy() * half_turn, atol=1e-5)


