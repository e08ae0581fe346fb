"""nmr_lite's checkpoint format (``nmr_lite.checkpoints.format``), and the authors' released checkpoints against the
outputs of their released script."""

import numpy as np
import pytest
import torch

from nmr_lite import load_checkpoint, load_mesh, refine
from nmr_lite.checkpoints.files import CheckpointError, read_checkpoint, save_torch
from nmr_lite.checkpoints.format import (
    check_fields,
    first_line,
    model_from_checkpoint_dict,
    rule_settings,
    save_checkpoint,
    training_epochs,
    warm_start,
)
from nmr_lite.mesh.checks import normalize_unit_cube
from nmr_lite.nmr.model import NMR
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


def test_a_network_with_rules_is_saved_with_them(tmp_path):
    shipped = load_checkpoint("nmr-fish")
    save_checkpoint(tmp_path / "m.pt", shipped, note="copy")
    saved = read_checkpoint(tmp_path / "m.pt")
    assert saved["architecture"] == "NMR" and set(saved["rules"]) == set(shipped.settings) == {"domain"}
    again = load_checkpoint(tmp_path / "m.pt")
    assert again.metadata == {"note": "copy"} and again.settings == shipped.settings
    for k, v in shipped.network.state_dict().items():
        assert torch.equal(again.network.state_dict()[k], v)


def test_the_rules_field_wins_over_the_config_and_must_be_a_dict(tmp_path):
    assert rule_settings({"format": "nmr_lite", "config": {"flattest": 1.0}, "rules": {"flattest": 2.0}}) == {"flattest": 2.0}
    assert rule_settings({"edge_feature_embedding.x": torch.zeros(1)}) == {}  # the authors' format: no rules
    ckpt = {"format": "nmr_lite", "architecture": "NMR", "config": NMR().config, "state_dict": NMR().state_dict(),
            "rules": ["domain"]}
    save_torch(tmp_path / "m.pt", ckpt)
    with pytest.raises(CheckpointError, match=r"m.pt: field 'rules' must be a dict, holds list"):
        load_checkpoint(tmp_path / "m.pt")


@pytest.mark.parametrize("change, message", [
    ({"architecture": "ResNet"}, r"unknown architecture 'ResNet'; nmr_lite knows \['NMR', 'NeuralSubdivision'\]"),
    ({"config": {"hidden": 7}}, "the weights do not fit the NMR network the checkpoint describes"),
    ({"config": {1: 2}}, "field 'config' must map setting names"),
    ({"metadata": [1]}, "field 'metadata' must be a dict, holds list"),
])
def test_a_checkpoint_that_describes_no_network_of_its_weights_is_refused(change, message):
    ckpt = {"format": "nmr_lite", "architecture": "NMR", "config": NMR().config, "state_dict": NMR().state_dict()}
    with pytest.raises(CheckpointError, match=message):
        model_from_checkpoint_dict({**ckpt, **change}, "m.pt")


def test_a_closed_network_warm_starts_only_its_own_settings():
    with pytest.raises(CheckpointError, match="nmr-fish: holds NMR with aggregation='attention', not the aggregation='max'"):
        warm_start(NMR(aggregation="max"), "nmr-fish")


def test_the_epochs_a_trained_checkpoint_records():
    full = {"epoch": 62, "best_epoch": 62, "epochs_run": 162, "epochs_configured": 500}
    assert training_epochs(full) == full
    assert training_epochs({}) == {"epoch": None, "best_epoch": None, "epochs_run": None, "epochs_configured": None}


def test_field_checks_take_no_bool_for_an_integer():
    with pytest.raises(CheckpointError, match="r.pt: field 'n' must be an integer, holds bool"):
        check_fields("r.pt", {"n": True}, {"n": (int, "an integer")}, "a file")
    with pytest.raises(CheckpointError, match=r"r.pt: not a file \(missing \['n'\]\)"):
        check_fields("r.pt", {}, {"n": (int, "an integer")}, "a file")
    assert first_line(ValueError("a\nb")) == "a" and first_line(ValueError()) == "ValueError"
