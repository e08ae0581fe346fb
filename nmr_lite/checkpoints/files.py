"""Torch files written atomically and read safely, and :class:`CheckpointError` for one that cannot be used."""

import io
import pickle
import warnings
import zipfile
from pathlib import Path

import torch

from nmr_lite.mesh.files import atomic_write


class CheckpointError(ValueError):
    """A checkpoint that cannot be used; the message names the file and what is wrong with it.

    Examples
    --------
    >>> isinstance(CheckpointError("m.pt: empty file (0 bytes), not a checkpoint"), ValueError)
    True
    """


def save_torch(path, obj, overwrite=True):
    """``torch.save`` ``obj`` to ``path`` by :func:`nmr_lite.mesh.files.atomic_write`: its ``overwrite``, refusals.

    Examples
    --------
    >>> import tempfile; path = Path(tempfile.mkdtemp()) / "state.pt"
    >>> save_torch(path, {"step": 3, "w": torch.ones(2)}); read_checkpoint(path)
    {'step': 3, 'w': tensor([1., 1.])}
    """
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    atomic_write(path, buffer.getvalue(), overwrite)  # an interrupted save leaves the old file whole


def read_checkpoint(path):
    """What the file ``path`` holds, by ``torch.load`` with ``weights_only=True`` onto the CPU.

    Raises :class:`CheckpointError` for a missing, empty, truncated, corrupt or non-PyTorch file.

    Examples
    --------
    >>> read_checkpoint("no-such.pt")
    Traceback (most recent call last):
    ...
    nmr_lite.checkpoints.files.CheckpointError: no-such.pt: no such checkpoint file
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint file")
    if path.stat().st_size == 0:
        raise CheckpointError(f"{path}: empty file (0 bytes), not a checkpoint")
    try:
        with open(path, "rb") as fh, warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # torch's warnings about a foreign pickle: the error says it
            return torch.load(fh, map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, EOFError, zipfile.BadZipFile, RuntimeError, OSError, ValueError,
            TypeError, AttributeError, IndexError, KeyError) as exc:
        # torch's own message advises unpickling untrusted files unsafely: not repeated here
        raise CheckpointError(f"{path}: cannot be read as a checkpoint: truncated, corrupt, or not a PyTorch "
                              f"file of tensors and plain containers ({type(exc).__name__})") from None
