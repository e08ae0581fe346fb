"""The sparse operators of a refinement level equal the maps they stand for, forwards and backwards."""

import numpy as np
import pytest
import torch

from nmr_lite.nmr.descriptor import (
    half_flap_input,
    local_frames,
    ring_frames,
    ring_input,
    uniform_laplacian,
    vertex_features,
)
from nmr_lite.nmr.model import NMR
from nmr_lite.nmr.operators import laplacian_operator, level_operators, sparse_matrix
from nmr_lite.nmr.topology import midpoint_subdivide, subdivision_levels


def test_sparse_product_and_its_gradient_equal_the_dense_ones():
    rng = np.random.default_rng(0)
    M = rng.standard_normal((7, 5)) * (rng.random((7, 5)) < 0.4)
    x = torch.tensor(rng.standard_normal((5, 3)), requires_grad=True)
    g = torch.tensor(rng.standard_normal((7, 3)))
    y = sparse_matrix(M, torch.float64) @ x
    y.backward(g)
    torch.testing.assert_close(y, torch.tensor(M) @ x.detach(), rtol=1e-14, atol=1e-14)
    torch.testing.assert_close(x.grad, torch.tensor(M).T @ g, rtol=1e-14, atol=1e-14)


def test_sparse_products_stay_in_the_input_dtype_under_autocast():
    rng = np.random.default_rng(1)
    M = rng.standard_normal((6, 4)) * (rng.random((6, 4)) < 0.5)
    x = torch.tensor(rng.standard_normal((4, 2)), dtype=torch.float32, requires_grad=True)
    exact = sparse_matrix(M) @ x
    with torch.autocast("cpu", dtype=torch.bfloat16):  # as training with precision="bfloat16" runs it
        y = sparse_matrix(M) @ x
        y_inference = sparse_matrix(M, gradients=False) @ x.detach()
    assert y.dtype == y_inference.dtype == torch.float32
    assert torch.equal(y, exact) and torch.equal(y_inference, exact.detach())
    y.sum().backward()
    torch.testing.assert_close(x.grad, torch.tensor(M.T.sum(axis=1, keepdims=True), dtype=torch.float32).expand(4, 2))


def test_laplacian_operator_is_eq_1(closed_mesh):
    _, V, F = closed_mesh
    L = laplacian_operator(F, len(V))
    expected = uniform_laplacian(torch.tensor(V), F).numpy()
    assert np.allclose(L @ V, expected, atol=1e-12)
    assert np.allclose(L @ np.ones(len(V)), 0, atol=1e-12)  # constants have no Laplacian


def test_level_operators_subdivide_gather_and_differentiate_like_indexing(closed_mesh):
    _, V, F = closed_mesh
    level = subdivision_levels(F, 1)[0]
    ops = level_operators(level, torch.float64)
    P = torch.tensor(V)
    P1 = ops.subdivide @ P
    assert torch.equal(P1, torch.tensor(midpoint_subdivide(V, F)[0]))
    assert np.array_equal(ops.faces, level.faces)
    assert torch.equal(ops.ring[:, 0], torch.as_tensor(level.flaps[:, 0, 0]))
    f = vertex_features(P1, level.faces).requires_grad_()
    g = torch.randn(len(ops.ring), 7, f.shape[1], dtype=torch.float64)
    gathered = (ops.gather @ f).reshape(len(ops.ring), 7, -1)
    assert torch.equal(gathered, f[ops.ring])
    (grad_sparse,) = torch.autograd.grad(gathered, f, g)
    (grad_index,) = torch.autograd.grad(f[ops.ring], f, g)
    torch.testing.assert_close(grad_sparse, grad_index, rtol=1e-12, atol=1e-12)


def test_ring_frames_and_ring_input_equal_the_half_flap_forms(closed_mesh):
    _, V, F = closed_mesh
    level = subdivision_levels(F, 1)[0]
    P = torch.tensor(midpoint_subdivide(V, F)[0])
    ring = P[torch.as_tensor(level.flaps[:, :, 1])] - P[torch.as_tensor(level.flaps[:, 0, 0])][:, None]
    R, s = ring_frames(ring)
    R2, s2 = local_frames(P, level.flaps)
    torch.testing.assert_close(R, R2, rtol=0, atol=1e-12)
    torch.testing.assert_close(s, s2, rtol=0, atol=1e-14)
    f = vertex_features(P, level.faces)
    X, R3, _ = ring_input(f[torch.as_tensor(np.concatenate([level.flaps[:, :1, 0], level.flaps[:, :, 1]], 1))])
    X2, _, _ = half_flap_input(f, level.flaps)
    assert torch.equal(X, X2) and torch.equal(R3, R)


def test_half_flap_input_refuses_flaps_out_of_ring_order(closed_mesh):
    _, V, F = closed_mesh
    level = subdivision_levels(F, 1)[0]
    P = torch.tensor(midpoint_subdivide(V, F)[0])
    with pytest.raises(ValueError, match="one-ring order"):
        half_flap_input(vertex_features(P, level.faces), level.flaps[:, ::-1].copy())


def test_nmr_refines_the_same_from_a_level_or_its_operators(closed_mesh):
    _, V, F = closed_mesh
    torch.manual_seed(0)
    model = NMR()
    levels = subdivision_levels(F, 2)
    P = torch.tensor(V, dtype=torch.float32)
    with torch.no_grad():
        direct = model(P, F, 2, topology=levels)
        built = model(P, F, 2, topology=[level_operators(lv) for lv in levels])
        chunked = model(P, F, 2, topology=levels, chunk_size=7)
    for a, b, c in zip(direct, built, chunked):
        assert torch.equal(a, b)
        torch.testing.assert_close(a, c, rtol=0, atol=1e-6)  # chunks gather by indexing instead of a product


def test_operators_without_gradients_refine_alike_and_refuse_a_backward_pass(closed_mesh):
    _, V, F = closed_mesh
    level = subdivision_levels(F, 1)[0]
    lean, full = level_operators(level, torch.float64, gradients=False), level_operators(level, torch.float64)
    assert lean.gather is None and lean.subdivide.AT is None
    P = torch.tensor(V)
    assert torch.equal(lean.subdivide @ P, full.subdivide @ P)
    with pytest.raises(RuntimeError, match="without its transpose"):
        lean.laplacian @ P.clone().requires_grad_()
