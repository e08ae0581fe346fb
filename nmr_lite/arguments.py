"""The one check of arguments at the package's boundary: type, range and choice, named in the message.

:func:`nmr_lite.refine` and :func:`nmr_lite.api.iter_refine`,
:func:`nmr_lite.evaluation.metrics.evaluate`, :func:`nmr_lite.evaluation.benchmark.run_benchmark`,
:class:`nmr_lite.training.config.TrainConfig` and :func:`nmr_lite.training.train.train`,
:func:`nmr_lite.data.pairs.make_pair` and :func:`nmr_lite.mesh.io.save_mesh` check
every argument with these functions before any work, so that no argument
reaches numpy or torch unchecked; ``nmr-lite`` checks its flags with the same
functions, naming the flag (``--levels``) instead of the argument. Each
returns the value in the type the package works with (``int``, ``float``,
``Path``) or raises :class:`ArgumentError` naming the argument and what it
got.
"""

import math
import numbers
import os
from pathlib import Path

import numpy as np
import torch


class ArgumentError(ValueError):
    """An argument of the wrong type or out of range; the message names the argument and what it got.

    A ``ValueError``, so ``except ValueError`` catches it, and ``nmr-lite``
    prints it as one ``nmr-lite: error:`` line.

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
    """An integer argument (a Python or numpy integer, not a bool, a float or a string) of at least ``minimum``.

    The functions of the module docstring call it.

    Parameters
    ----------
    name : str
        The argument's name (or the command-line flag) for the message.
    value : object
    minimum : int, optional

    Returns
    -------
    int

    Raises
    ------
    ArgumentError

    Examples
    --------
    >>> check_int("levels", np.int64(2), minimum=1)
    2
    >>> check_int("chunk_size", -5, minimum=1)
    Traceback (most recent call last):
    ...
    nmr_lite.arguments.ArgumentError: chunk_size must be at least 1, got -5
    >>> check_int("levels", 2.5)
    Traceback (most recent call last):
    ...
    nmr_lite.arguments.ArgumentError: levels must be an integer, got 2.5 (float)
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise ArgumentError(f"{name} must be an integer, got {_got(value)}")
    if minimum is not None and value < minimum:
        raise ArgumentError(f"{name} must be at least {minimum}, got {int(value)}")
    return int(value)


def check_real(name, value, positive=False, minimum=None, maximum=None):
    """A finite real number (an integer or a float, not a bool, a complex number or a string).

    The functions of the module docstring call it.

    Parameters
    ----------
    name : str
    value : object
    positive : bool
        Refuse 0 and below.
    minimum, maximum : float, optional
        Inclusive bounds.

    Returns
    -------
    float

    Raises
    ------
    ArgumentError

    Examples
    --------
    >>> check_real("lr", 0.002, positive=True)
    0.002
    >>> check_real("lr", float("nan"), positive=True)
    Traceback (most recent call last):
    ...
    nmr_lite.arguments.ArgumentError: lr must be a finite number, got nan (float)
    >>> check_real("gamma", 1j)
    Traceback (most recent call last):
    ...
    nmr_lite.arguments.ArgumentError: gamma must be a real number, got 1j (complex)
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


def check_bool(name, value):
    """A ``True`` / ``False`` argument (a Python or numpy bool; not 0, 1 or a string).

    The functions of the module docstring call it.

    Returns
    -------
    bool

    Raises
    ------
    ArgumentError

    Examples
    --------
    >>> check_bool("force", np.True_)
    True
    >>> check_bool("force", "no")
    Traceback (most recent call last):
    ...
    nmr_lite.arguments.ArgumentError: force must be True or False, got 'no' (str)
    """
    if not isinstance(value, (bool, np.bool_)):
        raise ArgumentError(f"{name} must be True or False, got {_got(value)}")
    return bool(value)


def check_str(name, value, choices=None):
    """A string argument, one of ``choices`` if given.

    The functions of the module docstring call it.

    Parameters
    ----------
    name : str
    value : object
    choices : sequence of str, optional

    Returns
    -------
    str

    Raises
    ------
    ArgumentError

    Examples
    --------
    >>> check_str("normalization", "authors", ("float64", "authors"))
    'authors'
    >>> check_str("normalization", "float32", ("float64", "authors"))
    Traceback (most recent call last):
    ...
    nmr_lite.arguments.ArgumentError: unknown normalization 'float32'; choose one of 'float64', 'authors'
    """
    if not isinstance(value, str):
        raise ArgumentError(f"{name} must be a string, got {_got(value)}")
    if choices is not None and value not in choices:
        raise ArgumentError(f"unknown {name} {value!r}; choose one of {', '.join(map(repr, choices))}")
    return value


def check_path(name, value):
    """A file or folder argument: a string or a path (``os.PathLike``), not empty.

    The functions of the module docstring call it.

    Returns
    -------
    Path

    Raises
    ------
    ArgumentError

    Examples
    --------
    >>> check_path("out_dir", "runs/a")
    PosixPath('runs/a')
    >>> check_path("path", 3)
    Traceback (most recent call last):
    ...
    nmr_lite.arguments.ArgumentError: path must be a file name (str or Path), got 3 (int)
    """
    if not isinstance(value, (str, os.PathLike)) or isinstance(value, bytes):
        raise ArgumentError(f"{name} must be a file name (str or Path), got {_got(value)}")
    if not str(os.fspath(value)):
        raise ArgumentError(f"{name} must be a file name, got ''")
    return Path(value)


def check_paths(name, value):
    """One path or a non-empty list or tuple of them (folders and files a function reads).

    :func:`nmr_lite.training.train.train` checks its data
    folders with it.

    Returns
    -------
    Path or list of Path
        As given: one, or a list.

    Raises
    ------
    ArgumentError

    Examples
    --------
    >>> check_paths("train_dir", ["a", Path("b.npz")])
    [PosixPath('a'), PosixPath('b.npz')]
    >>> check_paths("train_dir", [])
    Traceback (most recent call last):
    ...
    nmr_lite.arguments.ArgumentError: train_dir must be a folder, a file or a non-empty list of them, got [] (list)
    """
    if isinstance(value, (list, tuple)):
        if not value:
            raise ArgumentError(f"{name} must be a folder, a file or a non-empty list of them, got {_got(value)}")
        return [check_path(f"{name}[{i}]", v) for i, v in enumerate(value)]
    return check_path(name, value)


def check_device(name, value, used=True):
    """A torch device argument: ``"cpu"``, ``"cuda"``, ``"cuda:N"`` or a ``torch.device`` of those.

    With ``used`` (a network will run there), a GPU device is refused where
    torch sees no GPU, or not that many, before any work; without it only the
    spelling is checked (the classic schemes run on the CPU whatever the
    device). The functions of the module docstring
    and ``nmr-lite`` (``--device``) call it.

    Parameters
    ----------
    name : str
        ``"device"``, or the flag ``"--device"``.
    value : object
    used : bool

    Returns
    -------
    str or torch.device
        ``value``.

    Raises
    ------
    ArgumentError

    Examples
    --------
    >>> check_device("device", "cpu")
    'cpu'
    >>> check_device("device", "gpu")
    Traceback (most recent call last):
    ...
    nmr_lite.arguments.ArgumentError: device must be 'cpu', 'cuda' or 'cuda:N', got 'gpu' (str)
    >>> torch.cuda.is_available() or check_device("--device", "cuda", used=False) == "cuda"
    True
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
