"""The shipped models by name and the authors' released files (``nmr_lite.checkpoints.shipped``)."""

from pathlib import Path

import pytest

from nmr_lite.checkpoints import shipped
from nmr_lite.checkpoints.files import CheckpointError
from nmr_lite.checkpoints.shipped import AUTHORS_RELEASE_ENV, DEFAULT_MODEL, PRETRAINED, authors_release, checkpoint_path


def test_every_shipped_name_has_its_file():
    assert DEFAULT_MODEL in PRETRAINED
    for name, file in PRETRAINED.items():
        path = checkpoint_path(name)
        assert path.name == file and path.parent.name == "weights" and path.is_file()


def test_a_path_is_taken_as_it_is(tmp_path):
    (tmp_path / "m.pt").write_bytes(b"x")
    assert checkpoint_path(tmp_path / "m.pt") == tmp_path / "m.pt"
    assert checkpoint_path(str(tmp_path / "m.pt")) == tmp_path / "m.pt"


def test_neither_a_name_nor_a_file_is_refused(tmp_path):
    with pytest.raises(CheckpointError, match=r"nmr-fsh: no such checkpoint file \(shipped models: nmr-fish, "):
        checkpoint_path("nmr-fsh")
    with pytest.raises(CheckpointError, match="no such checkpoint file"):
        checkpoint_path(tmp_path)  # a folder is not a checkpoint


def test_the_variable_names_the_authors_folder(tmp_path, monkeypatch):
    monkeypatch.setenv(AUTHORS_RELEASE_ENV, str(tmp_path))
    assert authors_release() == tmp_path
    monkeypatch.setenv(AUTHORS_RELEASE_ENV, str(tmp_path / "typo"))
    with pytest.raises(CheckpointError, match=f"{AUTHORS_RELEASE_ENV}=.*typo: no such folder"):
        authors_release()


def test_without_the_variable_the_folder_beside_the_repository_or_none(tmp_path, monkeypatch):
    monkeypatch.delenv(AUTHORS_RELEASE_ENV, raising=False)
    monkeypatch.setattr(shipped, "_AUTHORS_FALLBACK", tmp_path)
    assert authors_release() == tmp_path
    monkeypatch.setenv(AUTHORS_RELEASE_ENV, "")  # empty reads as unset
    monkeypatch.setattr(shipped, "_AUTHORS_FALLBACK", tmp_path / "absent")
    assert authors_release() is None


def test_the_fallback_lies_beside_the_repository():
    repository = Path(shipped.__file__).resolve().parents[2]
    assert shipped._AUTHORS_FALLBACK == repository.parent / "shared" / "reference" / "official_nmr"
