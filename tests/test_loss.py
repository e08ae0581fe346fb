import math

import pytest
import torch

from nmr_lite.nmr.loss import charbonnier, deep_supervision, l2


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


@pytest.mark.parametrize("loss", [charbonnier, l2])
def test_weights_replace_the_mean(loss):
    pred, target = torch.randn(4, 3), torch.randn(4, 3)
    uniform = torch.full((4,), 0.25)
    assert loss(pred, target, weight=uniform).item() == pytest.approx(loss(pred, target).item(), rel=1e-6)
    first = torch.tensor([1.0, 0.0, 0.0, 0.0])
    assert loss(pred, target, weight=first).item() == pytest.approx(loss(pred[:1], target[:1]).item(), rel=1e-6)


@pytest.mark.parametrize("loss", [charbonnier, l2])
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
