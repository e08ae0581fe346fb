"""Neural subdivision's flat-half-flap rule (:mod:`nmr_lite.rules.flat_half_flaps`).

A half-flap's flatness is 0 on a plane and does not change with the mesh's
scale; the rule takes the normal displacement away on a planar half-flap,
fades the even part of it below ``flattest``, and leaves every other output
and every half-flap at least that flat alone. A network's recorded flattest
half-flap (:func:`flattest_half_flap`) is the smallest it gets, so on those
meshes the rule changes nothing.
"""

import numpy as np
import pytest
import torch
import trimesh
from torch import nn

from nmr_lite.baselines.neural_subdivision import NeuralSubdivision, rigid_half_flap_input
from nmr_lite.nmr.connectivity import half_flaps
from nmr_lite.nmr.descriptor import vertex_features
from nmr_lite.nmr.model import MLP
from nmr_lite.rules.domain import DOMAIN_FLOOR
from nmr_lite.rules.flat_half_flaps import flattest_half_flap, half_flap_flatness, planar_displacements
from nmr_lite.rules.layer import Ruled
from tests.fixtures import bumpy_icosphere

Z_COLUMNS = [5, 11, 17, 2, 8, 14, 20]
"""The z columns of an initialization half-flap input ((p, l1), D = 6, features rotated): v_i's position is
left out, so v_j, v_k, v_l's positions end at columns 5, 11 and 17, and the l1 of v_i, v_j, v_k, v_l starts
at columns 0, 6, 12 and 18."""


def initialization_inputs(V, F):
    """The inputs of neural subdivision's initialization MLP on a mesh: (4 D - 3) columns, D = 6."""
    V = torch.as_tensor(np.asarray(V, dtype=np.float64))
    flaps = torch.as_tensor(half_flaps(F))
    return rigid_half_flap_input(vertex_features(V, F, "p+l1"), flaps, rotate_features=True)[0]


def flat_sided_box():
    """A unit box, twice subdivided: the half-flaps inside a side are planar, Laplacians and all."""
    box = trimesh.creation.box().subdivide().subdivide()
    return box.vertices, box.faces


def test_a_planar_half_flap_has_flatness_0_at_any_scale():
    z = half_flap_flatness(initialization_inputs(*flat_sided_box()), 6, rotate_features=True)
    assert (z == 0).sum() == 96 and z.max() > 0.1  # 16 per side; the others reach a crease
    box = trimesh.creation.box()  # the positions alone: the half-flaps across the sides' diagonals are planar
    assert (half_flap_flatness(initialization_inputs(box.vertices, box.faces), 6) == 0).sum() == 12
    V, F = bumpy_icosphere()
    X = initialization_inputs(V, F)
    z = half_flap_flatness(X, 6, rotate_features=True)
    assert (z > 0).all()
    assert torch.allclose(half_flap_flatness(initialization_inputs(1e3 * V, F), 6, rotate_features=True), z)
    X[:, Z_COLUMNS[3:]] = 0  # without the features, only the positions count
    assert torch.equal(half_flap_flatness(X, 6), half_flap_flatness(initialization_inputs(V, F), 6))


def mirror(X):
    """The mirror image of initialization inputs through each half-flap's tangent plane: every z negated."""
    X = X.clone()
    X[:, Z_COLUMNS] *= -1
    return X


def test_the_rule_fades_the_even_normal_displacement_and_keeps_the_rest():
    torch.manual_seed(0)
    mlp = MLP((21, 16, 8), nn.ReLU()).double()
    V, F = bumpy_icosphere()
    X = initialization_inputs(V, F)
    y = mlp(X)
    z = half_flap_flatness(X, 6, True)
    flattest = z.median().item()  # half the half-flaps below it
    out = planar_displacements(mlp, X, y, 6, True, flattest)
    fade = ((z / flattest) ** 2).clamp(max=1)
    even = 0.5 * (y[:, 2] + mlp(mirror(X))[:, 2])
    assert torch.allclose(out[:, 2], y[:, 2] - (1 - fade) * even, atol=1e-12)
    below = z < flattest
    assert below.any() and torch.equal(out[~below], y[~below])  # at least as flat: untouched
    assert torch.equal(out[:, [0, 1, *range(3, 8)]], y[:, [0, 1, *range(3, 8)]])  # latents and x, y: kept
    assert planar_displacements(mlp, X, y, 6, True, z.min().item()) is y  # nothing flatter than flattest


def test_a_planar_half_flap_gets_no_normal_displacement():
    torch.manual_seed(0)
    mlp = MLP((21, 16, 8), nn.ReLU()).double()
    X = initialization_inputs(*flat_sided_box())
    y = mlp(X)
    out = planar_displacements(mlp, X, y, 6, True, flattest=1e-3)
    planar = half_flap_flatness(X, 6, True) == 0
    assert out[planar, 2].abs().max().item() == 0.0 and y[planar, 2].abs().min() > 0
    assert torch.equal(out[~planar], y[~planar])


def test_on_the_meshes_it_was_read_from_the_flattest_half_flap_changes_nothing():
    torch.manual_seed(0)
    network = NeuralSubdivision(hidden=16, latent=8).double()
    V, F = bumpy_icosphere()
    flattest = flattest_half_flap(network, [(V, F)], levels=2)
    assert DOMAIN_FLOOR < flattest < 1
    ruled = Ruled(network, {"flattest": flattest}, ["flat-rings"])
    with torch.no_grad():
        a, b = network(torch.as_tensor(V), F, 2), ruled(torch.as_tensor(V), F, 2)
    assert all(torch.equal(x, y) for x, y in zip(a, b))
    ruled = Ruled(network, {"flattest": 2 * flattest}, ["flat-rings"])  # a flatter one than it has seen: the rule acts
    with torch.no_grad():
        assert not torch.equal(ruled(torch.as_tensor(V), F, 2)[-1], a[-1])


def test_the_flattest_half_flap_has_a_floor_and_needs_a_mesh():
    network = NeuralSubdivision(hidden=16, latent=8)
    assert flattest_half_flap(network, [flat_sided_box()], levels=1) == DOMAIN_FLOOR  # planar half-flaps: flatness 0
    with pytest.raises(ValueError, match="at least one mesh"):
        flattest_half_flap(NeuralSubdivision(hidden=16, latent=8), [], levels=1)
