"""The one check of arguments at the package's boundary: type, range and choice, named in the message.

Each check returns the value in the type the package works with, or raises :class:`ArgumentError`.
"""

import argparse
import math
import numbers
import os
from pathlib import Path

import numpy as np
import torch


class ArgumentError(ValueError):
    """An argument of the wrong type or out of range (a ``ValueError``): the message names it and what it got.

    Examples
    --------
    >>> check_int("levels", "2", minimum=1)
    Traceback (most recent call last):
    ...
    nmr_lite.arguments.ArgumentError: levels must be an integer, got '2' (str)
    """


def _got(value):
    """What an argument got, for a message: its repr (shortened) and its type."""
    text = repr(value)
    return f"{text if len(text) <= 60 else text[:57] + '...'} ({type(value).__name__})"


def check_int(name, value, minimum=None):
    """An integer (a Python or numpy integer; not a bool, a float or a string) of at least ``minimum``, as ``int``.

    Examples
    --------
    >>> check_int("levels", np.int64(2), minimum=1)
    2
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise ArgumentError(f"{name} must be an integer, got {_got(value)}")
    if minimum is not None and value < minimum:
        raise ArgumentError(f"{name} must be at least {minimum}, got {int(value)}")
    return int(value)


def check_real(name, value, positive=False, minimum=None, maximum=None):
    """A finite real number (not a bool or complex), above 0 if ``positive``, within the inclusive bounds, as ``float``.

    Examples
    --------
    >>> check_real("lr", 0.002, positive=True, maximum=1)
    0.002
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ArgumentError(f"{name} must be a real number, got {_got(value)}")
    if not math.isfinite(value):
        raise ArgumentError(f"{name} must be a finite number, got {_got(value)}")
    if positive and not value > 0:
        raise ArgumentError(f"{name} must be positive, got {value}")
    if minimum is not None and value < minimum:
        raise ArgumentError(f"{name} must be at least {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise ArgumentError(f"{name} must be at most {maximum}, got {value}")
    return float(value)


def check_reals(name, value, length=None, minimum=None):
    """A tuple or list of finite reals (:func:`check_real`), of ``length`` items if given, as a tuple of floats.

    Examples
    --------
    >>> check_reals("level_weights", [1, 0.5], length=2, minimum=0)
    (1.0, 0.5)
    """
    if not isinstance(value, (tuple, list)):
        raise ArgumentError(f"{name} must be a tuple of numbers, got {_got(value)}")
    if length is not None and len(value) != length:
        raise ArgumentError(f"{name} must have {length} numbers, got {len(value)}: {_got(value)}")
    return tuple(check_real(f"{name}[{i}]", v, minimum=minimum) for i, v in enumerate(value))


def real_list(text):
    """Parse a command line's comma-separated numbers (``"1,0.5"``) into a tuple of floats; ``""`` is ``()``.

    For argparse's ``type=``: an ``argparse.ArgumentTypeError``, which argparse prints as it is, names the text.

    Examples
    --------
    >>> real_list("1, 0.5"), real_list("")
    ((1.0, 0.5), ())
    """
    try:
        return tuple(float(item) for item in text.split(",")) if text.strip() else ()
    except ValueError:
        raise argparse.ArgumentTypeError(f"not comma-separated numbers: {text!r}") from None


def check_bool(name, value):
    """A Python or numpy bool (not 0, 1 or a string), as ``bool``.

    Examples
    --------
    >>> check_bool("force", np.True_)
    True
    """
    if not isinstance(value, (bool, np.bool_)):
        raise ArgumentError(f"{name} must be True or False, got {_got(value)}")
    return bool(value)


def check_str(name, value, choices=None):
    """A string, one of ``choices`` (a sequence of str) if given.

    Examples
    --------
    >>> check_str("normalization", "authors", ("float64", "authors"))
    'authors'
    """
    if not isinstance(value, str):
        raise ArgumentError(f"{name} must be a string, got {_got(value)}")
    if choices is not None and value not in choices:
        raise ArgumentError(f"unknown {name} {value!r}; choose one of {', '.join(map(repr, choices))}")
    return value


def check_path(name, value):
    """A file or folder name: a non-empty ``str`` or ``os.PathLike`` (not bytes), as ``Path``.

    Examples
    --------
    >>> check_path("out_dir", "runs/a")
    PosixPath('runs/a')
    """
    if not isinstance(value, (str, os.PathLike)) or isinstance(value, bytes):
        raise ArgumentError(f"{name} must be a file name (str or Path), got {_got(value)}")
    if not str(os.fspath(value)):
        raise ArgumentError(f"{name} must be a file name, got ''")
    return Path(value)


def check_paths(name, value):
    """One path or a non-empty list or tuple of them, as a list of ``Path`` (one path gives a list of one).

    Examples
    --------
    >>> check_paths("train_dir", "a"), check_paths("train_dir", ["a", Path("b.npz")])
    ([PosixPath('a')], [PosixPath('a'), PosixPath('b.npz')])
    """
    if isinstance(value, (list, tuple)):
        if not value:
            raise ArgumentError(f"{name} must be a folder, a file or a non-empty list of them, got {_got(value)}")
        return [check_path(f"{name}[{i}]", v) for i, v in enumerate(value)]
    return [check_path(name, value)]


def check_device(name, value, used=True):
    """``"cpu"``, ``"cuda"``, ``"cuda:N"`` or a ``torch.device`` of those, returned as given.

    With ``used`` (a network runs there), a GPU device torch does not see is refused too.

    Examples
    --------
    >>> check_device("device", "cpu")
    'cpu'
    """
    try:
        device = torch.device(value) if isinstance(value, (str, torch.device)) else None
    except RuntimeError:
        device = None
    if device is None or device.type not in ("cpu", "cuda") or (device.type == "cpu" and device.index):
        raise ArgumentError(f"{name} must be 'cpu', 'cuda' or 'cuda:N', got {_got(value)}")
    if used and device.type == "cuda":
        said = f"{name} {value}" if name.startswith("--") else f"{name}={str(value)!r}"
        if not torch.cuda.is_available():
            raise ArgumentError(f"{said} asked for, but torch sees no GPU")
        if (device.index or 0) >= torch.cuda.device_count():
            raise ArgumentError(f"{said} asked for, but torch sees {torch.cuda.device_count()} GPU(s)")
    return value
