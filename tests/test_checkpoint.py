"""The authors' released checkpoints, against the outputs of their released script."""

import numpy as np
import pytest
import torch

from nmr_lite import load_checkpoint, load_mesh, refine
from nmr_lite.mesh.checks import normalize_unit_cube
from nmr_lite.nmr.topology import subdivision_levels


TIE_GAP = 4 * torch.finfo(torch.float32).eps
"""Two float32 lengths closer than this, relative to the longer (4 machine epsilons: 4 to 8 ulps), may come out
equal or in either order on another CPU's kernels: each is a rounded sqrt of a rounded sum of three squares, and
the order of that sum and its fused multiply-adds differ between kernels (up to about 1.5 ulps a length)."""


def near_ties(Vn, F):
    """New vertices of level 1 whose two longest half-edges are within :data:`TIE_GAP`: ties on some CPU.

    The lengths are computed in float32, as the model does. Measured on the
    authors' meshes (``ATEN_CPU_CAPABILITY=default`` / ``avx2``): sphere 12.7%
    exact ties, 47.3% / 47.0% near ties; elephant 4.1% / 3.9% exact, 12.1% /
    11.9% near. One sphere vertex, 0.88 epsilons from a tie, ties in their
    output and not in ours with ``default``.
    """
    level = subdivision_levels(F, 1)[0]
    P = torch.as_tensor(Vn)
    edges = torch.as_tensor(level.edges)
    P1 = torch.cat([P, (P[edges[:, 0]] + P[edges[:, 1]]) * 0.5])
    flaps = torch.as_tensor(level.flaps)
    lengths = torch.linalg.vector_norm(P1[flaps[:, :, 1]] - P1[flaps[:, :, 0]], dim=-1)
    top = lengths.topk(2, dim=1).values
    return (top[:, 0] - top[:, 1] <= TIE_GAP * top[:, 0]).numpy()


def test_official_checkpoint_loads_with_released_attention_input(official):
    model = load_checkpoint(official / "ckpt" / "thingi10k_netparams.dat")
    assert model.attention_input == "centre_l2"
    assert sum(p.numel() for p in model.parameters()) == 25_827


@pytest.mark.parametrize("name", ["sphere", "cube", "elephant"])
def test_thingi10k_checkpoint_reproduces_the_released_outputs(official, name):
    model = load_checkpoint(official / "ckpt" / "thingi10k_netparams.dat")
    V, F = load_mesh(official / "meshes" / f"{name}.obj")
    Vn, _, scale = normalize_unit_cube(V, authors=True)
    levels = refine(V, F, 3, model=model, normalization="authors")
    fractions = []
    for l, (Vl, Fl) in enumerate(levels, 1):
        Vr, Fr = load_mesh(official / "outputs" / f"{name}_thingi10k" / f"{name}_subd{l}.obj", validate=False)
        assert np.array_equal(Fl, Fr), "connectivity must match the released code exactly"
        error = np.linalg.norm(Vl - Vr, axis=1) / scale  # in the unit cube
        fractions.append((error < 1e-5).mean())
        if l == 1:
            tied = near_ties(Vn, F)
            new_error = error[len(V):]
            assert np.all(new_error[~tied] < 1e-5), f"{(new_error[~tied] >= 1e-5).sum()} tie-free vertices differ"
            assert np.all(error[: len(V)] < 1e-5)  # old vertices do not move
            print(f"{name}: {tied.mean():.1%} of level-1 new vertices tie to within 4 float32 epsilons")
    print(f"{name}: vertices within 1e-5 of the released output, levels 1-3: " + ", ".join(f"{f:.1%}" for f in fractions))
    if name == "elephant":
        assert fractions[0] >= 0.95


def test_without_the_switch_nothing_matches(official):
    """The paper's eq. 7 input on their weights moves most vertices elsewhere: the switch is needed."""
    model = load_checkpoint(official / "ckpt" / "thingi10k_netparams.dat")
    model.attention_input = "v_j"
    V, F = load_mesh(official / "meshes" / "elephant.obj")
    (Vl, _), = refine(V, F, 1, model=model)
    Vr, _ = load_mesh(official / "outputs" / "elephant_thingi10k" / "elephant_subd1.obj", validate=False)
    _, _, scale = normalize_unit_cube(V)
    assert (np.linalg.norm(Vl - Vr, axis=1)[len(V):] / scale < 1e-5).mean() < 0.25
