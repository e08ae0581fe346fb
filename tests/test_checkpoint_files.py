"""Torch files written atomically and read safely (``nmr_lite.checkpoints.files``)."""

from fractions import Fraction

import pytest
import torch

from nmr_lite.checkpoints.files import CheckpointError, read_checkpoint, save_torch
from nmr_lite.mesh.files import WriteError


def test_a_saved_state_reads_back_on_the_cpu(tmp_path):
    state = {"step": 3, "w": torch.arange(4.0), "rows": [{"loss": 0.5}]}
    save_torch(tmp_path / "s.pt", state)
    back = read_checkpoint(tmp_path / "s.pt")
    assert back["step"] == 3 and back["rows"] == [{"loss": 0.5}] and torch.equal(back["w"], state["w"])
    assert back["w"].device.type == "cpu"


def test_overwrite_false_keeps_the_old_file(tmp_path):
    save_torch(tmp_path / "s.pt", {"v": 1})
    with pytest.raises(WriteError, match="already exists"):
        save_torch(tmp_path / "s.pt", {"v": 2}, overwrite=False)
    assert read_checkpoint(tmp_path / "s.pt") == {"v": 1}
    save_torch(tmp_path / "s.pt", {"v": 2})
    assert read_checkpoint(tmp_path / "s.pt") == {"v": 2}


@pytest.mark.parametrize("content, message", [
    (None, "no such checkpoint file"),
    (b"", r"empty file \(0 bytes\), not a checkpoint"),
    (b"not a torch file", "cannot be read as a checkpoint"),
])
def test_unusable_files_are_refused_by_name(tmp_path, content, message):
    path = tmp_path / "bad.pt"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(CheckpointError, match=message) as info:
        read_checkpoint(path)
    assert str(info.value).startswith(str(path)) and "weights_only" not in str(info.value)
    assert isinstance(info.value, ValueError)


def test_a_truncated_file_is_refused(tmp_path):
    save_torch(tmp_path / "s.pt", {"w": torch.ones(1000)})
    data = (tmp_path / "s.pt").read_bytes()
    (tmp_path / "s.pt").write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="truncated, corrupt, or not a PyTorch file"):
        read_checkpoint(tmp_path / "s.pt")


def test_an_arbitrary_object_is_not_unpickled(tmp_path):
    torch.save({"f": Fraction(1, 3)}, tmp_path / "evil.pt")  # an object of a class: not a tensor or plain container
    with pytest.raises(CheckpointError, match="cannot be read as a checkpoint"):
        read_checkpoint(tmp_path / "evil.pt")
