"""A training run's ``resume.pt``: every field checked on reading, then loaded into the run's network and optimisers."""

from nmr_lite.checkpoints.files import CheckpointError, read_checkpoint
from nmr_lite.checkpoints.format import check_fields, check_state_dict, first_line

RESUME_FIELDS = {
    "model": (dict, "a state_dict"), "optimizer": (dict, "Adam's state_dict"),
    "scheduler": (dict, "StepLR's state_dict"), "history": (list, "a list of epochs"),
    "best_epoch": (int, "an integer"), "best_loss": ((int, float), "a number"), "train_config": (dict, "a dict"),
    "data": (dict, "a dict of data fingerprints"), "epochs_done": (int, "an integer")}
"""The fields of ``resume.pt`` (:func:`nmr_lite.training.train.train` writes it) and their types."""

_FINGERPRINT_FIELDS = {"sha256": (str, "a string"), "files": (int, "an integer"), "path": ((str, list), "a path")}


def read_resume(path):
    """Read a training run's ``resume.pt`` (str or Path) and check every field: the dict of :data:`RESUME_FIELDS`.

    Raises
    ------
    CheckpointError
        For an unreadable file, a field missing or of the wrong type, a ``model`` not of tensors,
        ``data`` without the ``train`` and ``val`` (or None) fingerprints of
        :func:`nmr_lite.training.train.data_fingerprint`, or ``epochs_done``, ``best_epoch`` and
        ``history`` (a dict per epoch) that do not describe one run.

    Examples
    --------
    >>> import tempfile; from pathlib import Path; from nmr_lite.checkpoints.files import save_torch
    >>> path = Path(tempfile.mkdtemp()) / "resume.pt"
    >>> save_torch(path, {"train_config": [], "epochs_done": "3"})
    >>> read_resume(path)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    nmr_lite.checkpoints.files.CheckpointError: ...resume.pt: not a resume.pt of an nmr_lite run (missing ['model', ...])
    """
    state = read_checkpoint(path)
    check_fields(path, state, RESUME_FIELDS, "a resume.pt of an nmr_lite run")
    check_state_dict(path, state["model"], "field 'model'")
    if set(state["data"]) != {"train", "val"}:
        raise CheckpointError(f"{path}: field 'data' must hold the 'train' and 'val' fingerprints, "
                              f"holds {sorted(map(str, state['data']))}")
    for split, fingerprint in state["data"].items():
        if fingerprint is not None or split == "train":
            check_fields(path, fingerprint, _FINGERPRINT_FIELDS, f"a resume.pt of an nmr_lite run: field 'data' ({split!r})")
    done = state["epochs_done"]
    if not 0 <= state["best_epoch"] <= done or len(state["history"]) != done \
            or not all(isinstance(row, dict) for row in state["history"]):
        raise CheckpointError(f"{path}: fields 'epochs_done' ({done}), 'best_epoch' ({state['best_epoch']}) and "
                              f"'history' ({len(state['history'])} rows) do not describe one run")
    return state


def load_resume(path, state, model, optimizer, scheduler):
    """Load a checked ``resume.pt``'s ``state`` (:func:`read_resume`) into ``model``, its Adam and StepLR, in place.

    Raises :class:`CheckpointError`, naming ``path``, if a state does not fit or the scheduler's lacks
    a field of a fresh one's or holds it with another type.

    Examples
    --------
    >>> import torch; from nmr_lite.nmr.model import NMR
    >>> model = NMR(); optimizer = torch.optim.Adam(model.parameters())
    >>> scheduler = torch.optim.lr_scheduler.StepLR(optimizer, 10)
    >>> load_resume("r.pt", {"scheduler": {"step_size": "10"}}, model, optimizer, scheduler)
    Traceback (most recent call last):
    ...
    nmr_lite.checkpoints.files.CheckpointError: r.pt: its state does not fit this run (scheduler field 'step_size' holds str)
    """
    fresh = scheduler.state_dict()
    # StepLR's load_state_dict takes any dict: check every field of a fresh state first
    wrong = [key for key, value in fresh.items() if type(state["scheduler"].get(key)) is not type(value)]
    try:
        if wrong:
            raise CheckpointError(f"scheduler field {wrong[0]!r} holds "
                                  f"{type(state['scheduler'].get(wrong[0])).__name__}")
        model.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
    except (RuntimeError, ValueError, KeyError, TypeError, IndexError, AttributeError) as exc:
        raise CheckpointError(f"{path}: its state does not fit this run ({first_line(exc)})") from exc
