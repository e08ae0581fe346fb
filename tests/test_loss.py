import math

import pytest
import torch

from nmr_lite.nmr.loss import charbonnier, charbonnier_l2, deep_supervision, l2, log_l2


def test_charbonnier_squares_the_l1_norm():
    pred = torch.tensor([[1.0, -2.0, 2.0], [0.0, 0.0, 0.0]])
    target = torch.zeros(2, 3)
    # ||(1,-2,2)||_1 = 5, so rho = sqrt(25 + eps^2); the exact vertex gives eps
    assert charbonnier(pred, target).item() == pytest.approx((math.sqrt(25 + 1e-6) + 1e-3) / 2, rel=1e-6)
    assert charbonnier(pred, target, eps=0.0).item() == pytest.approx(2.5)


def test_l2_is_mean_squared_distance():
    pred = torch.tensor([[1.0, -2.0, 2.0], [0.0, 3.0, 0.0]])
    assert l2(pred, torch.zeros(2, 3)).item() == pytest.approx((9 + 9) / 2)
    assert l2(pred, pred.clone()).item() == 0.0


def test_log_l2_is_the_log_of_l2_floored_by_eps():
    pred = torch.tensor([[1.0, -2.0, 2.0], [0.0, 3.0, 0.0]])
    assert log_l2(pred, torch.zeros(2, 3)).item() == pytest.approx(math.log(9 + 1e-8), rel=1e-6)
    assert log_l2(pred, pred.clone()).item() == pytest.approx(math.log(1e-8), rel=1e-6)


def test_log_l2_weighs_a_mesh_by_the_inverse_of_its_error():
    # an error c times smaller: L2's gradient c times smaller, log_l2's c times larger (eps aside)
    target, error = torch.zeros(6, 3), torch.randn(6, 3)
    norms = {}
    for loss in (l2, log_l2):
        for c in (1.0, 0.1):
            pred = (c * error).requires_grad_(True)
            loss(pred, target).backward()
            norms[loss, c] = pred.grad.norm().item()
    assert norms[l2, 0.1] / norms[l2, 1.0] == pytest.approx(0.1, rel=1e-5)
    assert norms[log_l2, 0.1] / norms[log_l2, 1.0] == pytest.approx(10.0, rel=1e-4)


def test_charbonnier_l2_adds_the_squared_error_over_twice_the_scale():
    pred, target = torch.randn(5, 3), torch.randn(5, 3)
    expected = charbonnier(pred, target) + l2(pred, target) / (2 * 3e-3)
    assert charbonnier_l2(pred, target).item() == pytest.approx(expected.item(), rel=1e-6)


def test_charbonnier_l2_follows_charbonnier_below_the_scale_and_l2_above():
    # one vertex's gradient, its error along x: Charbonnier's is 1 at any error, the squared term's error / scale
    def grad(loss, error):
        pred = torch.tensor([[error, 0.0, 0.0]], requires_grad=True)
        loss(pred, torch.zeros(1, 3)).backward()
        return pred.grad[0, 0].item()
    assert grad(charbonnier_l2, 3e-5) == pytest.approx(grad(charbonnier, 3e-5) + 0.01, rel=1e-4)
    assert grad(charbonnier_l2, 0.3) == pytest.approx(1.0 + 100.0, rel=1e-4)  # the squared term leads


@pytest.mark.parametrize("loss", [charbonnier, l2, log_l2, charbonnier_l2])
def test_weights_replace_the_mean(loss):
    pred, target = torch.randn(4, 3), torch.randn(4, 3)
    uniform = torch.full((4,), 0.25)
    assert loss(pred, target, weight=uniform).item() == pytest.approx(loss(pred, target).item(), rel=1e-6)
    first = torch.tensor([1.0, 0.0, 0.0, 0.0])
    assert loss(pred, target, weight=first).item() == pytest.approx(loss(pred[:1], target[:1]).item(), rel=1e-6)


@pytest.mark.parametrize("loss", [charbonnier, l2, log_l2, charbonnier_l2])
def test_gradient_is_finite_at_zero_error(loss):
    target = torch.randn(5, 3)
    pred = target.clone().requires_grad_(True)
    loss(pred, target).backward()
    assert torch.isfinite(pred.grad).all() and (pred.grad == 0).all()


def test_deep_supervision_sums_levels_against_prefixes():
    gt = torch.randn(10, 3)
    levels = [gt[:4] + 1.0, gt[:10] + 0.5]  # level 1 has 4 vertices, level 2 all 10
    total, per_level = deep_supervision(levels, gt, l2)
    assert per_level[0].item() == pytest.approx(3.0) and per_level[1].item() == pytest.approx(0.75)
    assert total.item() == pytest.approx(3.75)
    with pytest.raises(ValueError, match="ground truth has 4 vertices"):
        deep_supervision(levels, gt[:4], l2)


def test_deep_supervision_weighs_each_level_and_returns_them_unweighted():
    gt = torch.randn(10, 3)
    levels = [gt[:4] + 1.0, gt[:10] + 0.5]  # level losses 3 and 0.75, as above
    total, per_level = deep_supervision(levels, gt, l2, level_weights=[2.0, 0.0])
    assert total.item() == pytest.approx(6.0) and [t.item() for t in per_level] == pytest.approx([3.0, 0.75])
    plain, ones = deep_supervision(levels, gt, l2)[0], deep_supervision(levels, gt, l2, level_weights=[1, 1])[0]
    assert torch.equal(plain, ones)  # weights of 1 are eq. 11 exactly
    with pytest.raises(ValueError, match="1 level weights for 2 levels"):
        deep_supervision(levels, gt, l2, level_weights=[1.0])
