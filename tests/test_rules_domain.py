"""Rules 1-3 (:mod:`nmr_lite.rules.domain`): the filter domain, its checks, and the filter extended outside it.

Inside the domain the extended filter is the trained one, bit for bit; outside
it each rule acts alone (``"thin-rings"``, ``"bounded-inputs"``,
``"flat-rings"``) and only on what it is about. A smooth unseen shape never
leaves ``nmr-mix``'s domain.
"""

from pathlib import Path

import numpy as np
import pytest
import torch

from nmr_lite.api import refine
from nmr_lite.checkpoints.format import load_checkpoint
from nmr_lite.mesh.io import load_mesh
from nmr_lite.nmr.model import NMR
from nmr_lite.rules.domain import (
    DOMAIN_FLOOR,
    FILTER_RULES,
    PLANAR_TOLERANCE,
    FilterDomain,
    checked_domain,
    domain_of,
    extend_filter,
    flatness,
    half_flap_vectors,
    ring_widths,
)
from nmr_lite.rules.layer import Ruled

DATA = Path(__file__).resolve().parents[1] / "data_small" / "test"


def net(X, used):
    """A "filter" of ``p`` inputs (D = 9) that reads every column it is about: r = sum of v_j, plus 1 in z."""
    return torch.stack([X[:, :, 0].sum(1), X[:, :, 1].sum(1), X[:, :, 2].sum(1) + 1.0], 1)


DOMAIN = FilterDomain((1.0,) * 9, thinnest=0.1, flattest=0.01)


def ring(x=0.5, y=0.4, z=0.2):
    """One new vertex's input (features="p"), every half-flap's v_j at ``(x, y, z)``."""
    X = torch.zeros(1, 6, 9, dtype=torch.float64)
    X[0, :, 0:3] = torch.tensor([x, y, z], dtype=torch.float64)
    return X


def test_each_rule_acts_only_outside_the_domain():
    X = ring()  # inside: the filter itself
    assert torch.equal(extend_filter(net, X, None, DOMAIN, 9), net(X, None))
    thin = X.clone()
    thin[0, :, 1:3] *= 0.01  # 100 times thinner: 22 times thinner than the thinnest
    r = extend_filter(net, thin, None, DOMAIN, 9)
    stretched = thin.clone()
    stretched[0, :, 1:3] /= torch.linalg.vector_norm(thin[0, 0, 1:3]) / 0.1
    expected = net(stretched, None)
    expected[:, 1:] *= torch.linalg.vector_norm(thin[0, 0, 1:3]) / 0.1
    assert torch.allclose(r, expected)
    far = X.clone()
    far[0, :, 0] = 4.0  # four times beyond the bound: clipped, and faded by 4
    assert torch.allclose(extend_filter(net, far, None, DOMAIN, 9), net(far.clamp(-1, 1), None) / 4)
    flat = X.clone()
    flat[0, :, 2] = 0.0  # a planar input: the +1 in z has no side to go to
    assert extend_filter(net, flat, None, DOMAIN, 9)[0, 2].item() == 0.0
    half = X.clone()
    half[0, :, 2] = 0.0075  # three quarters of the flattest: half of r_z stays
    assert torch.allclose(extend_filter(net, half, None, DOMAIN, 9)[0, 2],
                          torch.tensor(0.5 * (6 * 0.0075 + 1.0), dtype=torch.float64))
    half[0, :, 2] = 0.005  # half the flattest, or flatter: none
    assert extend_filter(net, half, None, DOMAIN, 9)[0, 2].item() == 0.0
    # p+l1 (D = 21): the positions are vectors 1, 3 and 5 (z in columns 5, 11, 17), the Laplacians 0, 2, 4, 6
    net21 = lambda X, used: torch.stack([X[:, :, 3].sum(1), X[:, :, 4].sum(1), X[:, :, 2].sum(1) + 1.0], 1)  # noqa: E731
    walls = torch.zeros(1, 6, 21, dtype=torch.float64)
    walls[0, :, 3:5] = torch.tensor([0.5, 0.4], dtype=torch.float64)
    walls[0, :, [2, 8, 14, 20]] = 0.3  # a planar one-ring whose Laplacians leave its plane (a CAD face's walls)
    domain21 = FilterDomain((1.0,) * 21, thinnest=0.1, flattest=0.01)
    assert extend_filter(net21, walls, None, domain21, 21)[0, 2].item() == 0.0
    walls[0, :, 11] = 0.3  # v_k off the plane: not planar, the filter's r_z
    assert extend_filter(net21, walls, None, domain21, 21)[0, 2].item() == net21(walls, None)[0, 2].item()


def outside_in_every_way():
    """An input thinner than the thinnest (width 0.02), beyond the bound (x = 4) and flatter than the flattest."""
    return ring(x=4.0, y=0.02, z=0.0)


def test_thin_rings_alone_stretches_the_ring_and_nothing_else():
    X = outside_in_every_way()
    r = extend_filter(net, X, None, DOMAIN, 9, rules=("thin-rings",))
    a = 0.1 / 0.02  # the thinnest over the ring's width
    stretched = X.clone()
    stretched[0, :, 1:3] *= a
    expected = net(stretched, None) * torch.tensor([1.0, 1 / a, 1 / a], dtype=torch.float64)
    assert torch.allclose(r, expected, rtol=1e-12)
    assert r[0, 0].item() == 6 * 4.0  # not clipped, not faded: x is beyond the bound
    assert r[0, 2].item() != 0.0  # the flat ring keeps its normal residual


def test_bounded_inputs_alone_clips_and_fades_and_nothing_else():
    X = outside_in_every_way()
    r = extend_filter(net, X, None, DOMAIN, 9, rules=("bounded-inputs",))
    assert torch.equal(r, net(X.clamp(-1, 1), None) / 4)  # y is not stretched, r_z not taken away
    assert r[0, 2].item() == 0.25


def test_flat_rings_alone_takes_away_the_normal_residual_and_nothing_else():
    X = outside_in_every_way()
    r = extend_filter(net, X, None, DOMAIN, 9, rules=("flat-rings",))
    expected = net(X, None)
    assert r[0, :2].tolist() == expected[0, :2].tolist() and r[0, 2].item() == 0.0


def test_no_rule_is_the_filter_and_every_rule_is_the_default():
    X = outside_in_every_way()
    assert torch.equal(extend_filter(net, X, None, DOMAIN, 9, rules=()), net(X, None))
    assert torch.equal(extend_filter(net, X, None, DOMAIN, 9),
                       extend_filter(net, X, None, DOMAIN, 9, rules=FILTER_RULES))
    # all three: stretched, then clipped (x to 1, y 0.1 stays), no r_z, y squeezed back, faded by 4
    r = extend_filter(net, X, None, DOMAIN, 9)
    assert torch.allclose(r, torch.tensor([[6.0 / 4, 6 * 0.1 * 0.2 / 4, 0.0]], dtype=torch.float64), rtol=1e-12)


def test_inside_the_domain_the_shipped_filter_is_the_trained_one():
    # a smooth unseen shape never leaves nmr-mix's domain: its refinement is the trained network's, bit for bit
    V, F = load_mesh(DATA / "blob_coarse.ply")
    a = refine(V, F, 2, model="nmr-mix", rules=list(FILTER_RULES))[-1][0]
    b = refine(V, F, 2, model="nmr-mix", rules="none")[-1][0]
    assert np.array_equal(a, b)


def test_a_domain_is_checked_for_its_fields_and_the_input_width():
    for bad, message in (({"bound": [1.0] * 33, "thinnest": 0.1}, "fields"),
                         ({"bound": [1.0] * 9, "thinnest": 0.1, "flattest": 0.01}, "33 positive"),
                         ({"bound": [1.0] * 33, "thinnest": -1.0, "flattest": 0.01}, "thinnest"),
                         ({"bound": [1.0] * 33, "thinnest": 0.1, "flattest": True}, "flattest")):
        with pytest.raises(ValueError, match=message):
            checked_domain(bad, 33)
        with pytest.raises(ValueError, match=message):  # the rules layer checks the domain it is given
            Ruled(NMR(), {"domain": bad}, ["thin-rings"])
    with pytest.raises(TypeError, match="FilterDomain or a dict"):
        checked_domain([1.0, 0.1, 0.01], 33)
    shipped = load_checkpoint("nmr-open").domain
    assert isinstance(shipped, FilterDomain) and checked_domain(shipped._asdict(), 33) == shipped


def test_ring_widths_and_flatness_read_the_positions_of_the_one_ring():
    X = torch.zeros(2, 6, 33, dtype=torch.float64)  # p+l1+l2: v_j, v_k, v_l are vectors 2, 5, 8
    X[:, :, 6:9] = torch.tensor([1.0, 0.03, 0.04], dtype=torch.float64)  # v_j: 0.05 off the x axis
    X[1, 2, 17] = -0.2  # v_k of half-flap 2 off the plane
    X[:, :, 2] = 0.5  # the centre's position leaves the plane: not one of the one-ring's positions
    assert torch.allclose(ring_widths(X, 33), torch.tensor([0.05, 0.05], dtype=torch.float64))
    assert flatness(X, 33).tolist() == [0.04, 0.2]
    used = torch.ones(2, 6, dtype=torch.bool)
    used[:, 5] = False  # a boundary edge: the one-ring lies in one face, its Laplacians count too
    assert flatness(X, 33, used).tolist() == [0.5, 0.5]
    X[:, 5, 7] = 9.0  # an unused slot does not widen the ring
    assert torch.allclose(ring_widths(X, 33, used), torch.tensor([0.05, 0.05], dtype=torch.float64))
    assert half_flap_vectors(X, 33).data_ptr() == X.data_ptr()  # a view


def test_a_domain_of_inputs_is_their_bound_thinnest_and_flattest_with_floors():
    X = ring(x=0.5, y=0.3, z=0.2)
    X[0, 0, 3] = -2.0  # the largest |value| of column 3
    domain = domain_of([(X, None), (X[:0], None)], 9)  # an empty chunk is skipped
    assert domain.bound[:4] == (0.5, 0.3, 0.2, 2.0)
    assert domain.bound[4:] == (0.2,) * 5  # columns never nonzero: the smallest bound of the others
    assert domain.thinnest == pytest.approx(np.hypot(0.3, 0.2)) and domain.flattest == 0.2
    line = ring(x=1.0, y=0.0, z=0.0)  # collinear and planar: the floors
    assert domain_of([(line, None)], 9)[1:] == (DOMAIN_FLOOR, PLANAR_TOLERANCE)
    with pytest.raises(ValueError, match="at least one input"):
        domain_of([], 9)
