"""A training run's ``resume.pt`` checked on reading and loaded into the run (``nmr_lite.checkpoints.resume``)."""

import pytest
import torch

from nmr_lite.checkpoints.files import CheckpointError, save_torch
from nmr_lite.checkpoints.resume import RESUME_FIELDS, load_resume, read_resume
from nmr_lite.nmr.model import NMR


def _run(seed=0):
    torch.manual_seed(seed)
    model = NMR()
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    scheduler = torch.optim.lr_scheduler.StepLR(optimizer, 10, 0.5)
    return model, optimizer, scheduler


def _state(**changes):
    model, optimizer, scheduler = _run()
    fingerprint = {"path": "/data/train", "sha256": "ab" * 32, "files": 4}
    state = {"model": model.state_dict(), "optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict(),
             "history": [{"epoch": 1}, {"epoch": 2}], "best_epoch": 2, "best_loss": 0.25, "train_config": {},
             "data": {"train": fingerprint, "val": None}, "epochs_done": 2}
    return {**state, **changes}


def test_a_whole_resume_file_reads_back_and_loads(tmp_path):
    save_torch(tmp_path / "resume.pt", _state())
    state = read_resume(tmp_path / "resume.pt")
    assert set(state) == set(RESUME_FIELDS)
    model, optimizer, scheduler = _run(seed=1)
    load_resume(tmp_path / "resume.pt", state, model, optimizer, scheduler)
    for k, v in _run()[0].state_dict().items():
        assert torch.equal(model.state_dict()[k], v)
    assert scheduler.state_dict() == state["scheduler"]


@pytest.mark.parametrize("changes, message", [
    ({"epochs_done": True}, "field 'epochs_done' must be an integer, holds bool"),
    ({"model": {"w": [1.0]}}, "field 'model' must map parameter names to tensors"),
    ({"data": {"train": None}}, "field 'data' must hold the 'train' and 'val' fingerprints"),
    ({"data": {"train": None, "val": None}}, r"field 'data' \('train'\)"),
    ({"epochs_done": 3}, "do not describe one run"),
    ({"best_epoch": 5}, "do not describe one run"),
    ({"history": [{"epoch": 1}, 2]}, "do not describe one run"),
])
def test_a_resume_file_that_does_not_describe_a_run_is_refused(tmp_path, changes, message):
    save_torch(tmp_path / "resume.pt", _state(**changes))
    with pytest.raises(CheckpointError, match=message) as info:
        read_resume(tmp_path / "resume.pt")
    assert str(info.value).startswith(str(tmp_path / "resume.pt"))


def test_a_state_that_does_not_fit_the_run_is_refused():
    model, optimizer, scheduler = _run()
    with pytest.raises(CheckpointError, match=r"r.pt: its state does not fit this run \(Error\(s\) in loading state_dict"):
        load_resume("r.pt", _state(model={**model.state_dict(), "edge_feature_embedding.mlp.layer_in.weight":
                                          torch.zeros(1, 1)}), model, optimizer, scheduler)
    with pytest.raises(CheckpointError, match="scheduler field 'gamma' holds NoneType"):
        scheduler_state = {k: v for k, v in scheduler.state_dict().items() if k != "gamma"}
        load_resume("r.pt", _state(scheduler=scheduler_state), model, optimizer, scheduler)
