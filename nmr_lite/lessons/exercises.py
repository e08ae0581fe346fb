"""How a check of a notebook's exercise runs and what it says, and the comparisons it makes.

A lesson and its solutions notebook call the same check with the learner's answer and the
exercise's inputs, e.g. ``check_valences(valence_from_faces, TEST_MESHES)``; the checks live
in :mod:`nmr_lite.lessons.exercises_mesh`, :mod:`nmr_lite.lessons.exercises_network` and
:mod:`nmr_lite.lessons.exercises_refinement`. A check decorated with :func:`exercise` says one of:

* ``exercise N: correct``, once the answer matched ``nmr_lite`` on every input;
* ``exercise N: not attempted yet`` while the answer is the stub raising ``NotImplementedError``
  (an :class:`ExerciseError` with ``strict=True``, as in the solutions notebooks);
* ``exercise N: you edited the cell of `f` but did not run it``, where the kernel knows its
  saved notebook (JupyterLab, VS Code) and that holds another version of the cell;
* an :class:`ExerciseError` of one line for a wrong answer (input, expected and actual value),
  shown without the check's traceback; an error inside the answer keeps its traceback from
  the answer's frame on.

A check calls the answer first, so a stub is found at once, and reads no files.
"""

import functools
import inspect
import json
import linecache
import re
import sys
from pathlib import Path

import numpy as np
import torch


class ExerciseError(AssertionError):
    """A check found a wrong (or, with ``strict=True``, a missing) answer; IPython shows the message alone.

    Examples
    --------
    >>> ExerciseError("exercise 1, torus: expected 6, got 5")._render_traceback_()
    ['ExerciseError: exercise 1, torus: expected 6, got 5']
    """

    def _render_traceback_(self):
        return [f"{type(self).__name__}: {self}"]


class WrongAnswer(Exception):
    """Raised inside a check for a wrong answer; :func:`exercise` adds the exercise number.

    Examples
    --------
    >>> @exercise(1)
    ... def check_six(answer):
    ...     if answer() != 6:
    ...         raise WrongAnswer(f"expected 6, got {answer()}")
    >>> check_six(lambda: 5)
    Traceback (most recent call last):
    nmr_lite.lessons.exercises.ExerciseError: exercise 1, expected 6, got 5
    """


def as_array(x):
    """A numpy array of ``x``, a torch tensor (detached) or anything ``np.asarray`` takes.

    Examples
    --------
    >>> as_array(torch.ones(2, requires_grad=True))
    array([1., 1.], dtype=float32)
    """
    return x.detach().cpu().numpy() if isinstance(x, torch.Tensor) else np.asarray(x)


def _show(x):
    """``x`` on one line: arrays to 6 digits (long ones elided), floats to 6 significant digits."""
    if np.ndim(x):
        return re.sub(r"\s+", " ", np.array2string(np.asarray(x), precision=6, threshold=12, edgeitems=3, separator=", "))
    return f"{x:.6g}" if isinstance(x, (float, np.floating)) else str(x)


def compare(where, expected, actual, axes=("entry",), atol=0.0, rtol=0.0):
    """Raise :class:`WrongAnswer` at the first entry where ``actual`` is not ``expected``.

    ``axes`` names the leading axes (trailing ones are shown whole); exact unless ``atol`` or ``rtol``.

    Examples
    --------
    >>> compare("torus", np.array([6, 6, 6]), np.array([6, 5, 4]), ("vertex",))
    Traceback (most recent call last):
    nmr_lite.lessons.exercises.WrongAnswer: torus, vertex 1: expected 6, got 5 (2 of 3 differ)
    """
    expected, actual = as_array(expected), as_array(actual)
    if actual.shape != expected.shape:
        raise WrongAnswer(f"{where}: expected shape {expected.shape}, got {actual.shape}")
    if expected.size == 0:
        return
    close = np.isclose(actual, expected, rtol=rtol, atol=atol) if atol or rtol else actual == expected
    bad = ~close.reshape(*expected.shape[:len(axes)], -1).all(axis=-1)
    if bad.any():
        index = np.unravel_index(np.argmax(bad), bad.shape)
        at = "".join(f", {axis} {int(i)}" for axis, i in zip(axes, index))
        count = f" ({bad.sum()} of {bad.size} differ)" if bad.size > 1 else ""
        raise WrongAnswer(f"{where}{at}: expected {_show(expected[index])}, got {_show(actual[index])}{count}")


def expect(where, expected, actual):
    """Raise :class:`WrongAnswer` unless ``actual == expected`` (numbers, tuples, lists).

    Examples
    --------
    >>> expect("the number of boundary edges", 3, 0)
    Traceback (most recent call last):
    nmr_lite.lessons.exercises.WrongAnswer: the number of boundary edges: expected 3, got 0
    """
    if actual != expected:
        raise WrongAnswer(f"{where}: expected {_show(expected)}, got {_show(actual)}")


def require(ok, message):
    """Raise :class:`WrongAnswer` with ``message`` unless ``ok``.

    Examples
    --------
    >>> require(0.5 < 1e-3, "expected a gap below 1e-3, got 0.5")
    Traceback (most recent call last):
    nmr_lite.lessons.exercises.WrongAnswer: expected a gap below 1e-3, got 0.5
    """
    if not ok:
        raise WrongAnswer(message)


def _codes(answer):
    """The code objects of an answer: a function's, or those of a class's methods."""
    if inspect.isclass(answer):
        return [f.__code__ for f in vars(answer).values() if inspect.isfunction(f)]
    code = getattr(answer, "__code__", None)
    return [] if code is None else [code]


def _saved_notebook_cells():
    """Code cells of the notebook this kernel runs, as saved; None outside JupyterLab and VS Code."""
    ipython = sys.modules.get("IPython")
    shell = ipython.get_ipython() if ipython is not None else None
    if shell is None:
        return None
    name = shell.user_ns.get("__session__") or shell.user_ns.get("__vsc_ipynb_file__")  # the notebook's path
    if not isinstance(name, str) or not name.endswith(".ipynb"):
        return None
    path = Path(name) if Path(name).is_file() else Path.cwd() / Path(name).name  # or relative to the server root
    try:
        cells = json.loads(path.read_text(encoding="utf-8"))["cells"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return ["".join(c["source"]) for c in cells if c.get("cell_type") == "code"]


def _plain(text):
    return "\n".join(line.rstrip() for line in text.strip().splitlines())


def edited_but_not_run(answers, cells):
    """Names of the ``answers`` (functions or classes) whose cell in ``cells`` (saved code cells) is not the one that ran.

    An answer counts when some cell defines its name and none of those is the text that ran
    (IPython keeps every cell's text in ``linecache``).

    Examples
    --------
    >>> ran = "def f():\\n    raise NotImplementedError\\n"
    >>> linecache.cache["<cell 1>"] = (len(ran), None, ran.splitlines(True), "<cell 1>")
    >>> exec(compile(ran, "<cell 1>", "exec"), namespace := {})
    >>> edited_but_not_run([namespace["f"]], [ran]), edited_but_not_run([namespace["f"]], ["def f():\\n    return 1\\n"])
    ([], ['f'])
    """
    stale = []
    for answer in answers:
        ran = {_plain("".join(linecache.getlines(code.co_filename))) for code in _codes(answer)} - {""}
        pattern = re.compile(rf"^\s*(def|class)\s+{re.escape(answer.__name__)}\b", re.MULTILINE)
        saved = {_plain(cell) for cell in cells if pattern.search(cell)}
        if ran and saved and not ran & saved:
            stale.append(answer.__name__)
    return stale


def _stub(error, answers):
    """The answer whose own code raised ``error`` (a NotImplementedError), or None."""
    codes = {code: answer for answer in answers for code in _codes(answer)}
    tb = error.__traceback__
    while tb.tb_next is not None:
        tb = tb.tb_next
    return codes.get(tb.tb_frame.f_code)


def _from_answer(tb, answers):
    """The part of traceback ``tb`` that starts in an answer's code, or None."""
    codes = {code for answer in answers for code in _codes(answer)}
    while tb is not None and tb.tb_frame.f_code not in codes:
        tb = tb.tb_next
    return tb


def exercise(number):
    """Decorator: the check of exercise ``number``, which says one of four things (the module docstring).

    The check takes the answers (functions or classes) and their inputs; the decorated one also
    takes ``strict=True`` (a stub is then an :class:`ExerciseError`). It returns None.

    Examples
    --------
    >>> @exercise(5)
    ... def check_double(double):
    ...     compare("2 doubled", 4, double(2), ())
    >>> check_double(lambda x: 2 * x)
    exercise 5: correct
    """
    def decorate(check):
        @functools.wraps(check)
        def run(*args, strict=False, **kwargs):
            answers = [a for a in args if inspect.isfunction(a) or inspect.isclass(a)]
            cells = _saved_notebook_cells()
            stale = [] if cells is None else edited_but_not_run(answers, cells)
            rerun = f"you edited the cell of `{'`, `'.join(stale)}` but did not run it: run it, then this cell"
            try:
                check(*args, **kwargs)
            except NotImplementedError as error:
                stub = _stub(error, answers)
                if stub is None:  # raised by something else than a stub: an ordinary error
                    raise
                if stale:
                    message = f"exercise {number}: {rerun}"
                else:
                    message = f"exercise {number}: not attempted yet (`{stub.__name__}` is still the stub)"
                if strict:
                    raise ExerciseError(message) from None
                print(message)
                return
            except WrongAnswer as wrong:
                hint = f" ({rerun})" if stale else ""
                raise ExerciseError(f"exercise {number}, {wrong}{hint}") from None
            except Exception as error:
                tb = _from_answer(error.__traceback__, answers)
                if tb is None:  # the answer returned something the check cannot use
                    raise ExerciseError(f"exercise {number}: the check could not use what your answer returned: "
                                        f"{type(error).__name__}: {error}") from None
                raise error.with_traceback(tb)
            print(f"exercise {number}: correct")
        return run
    return decorate
