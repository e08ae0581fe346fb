"""The checks of the notebooks' exercises, one function per exercise.

A lesson (``notebooks/*.ipynb``) and its solutions notebook
(``notebooks/solutions/*_solutions.ipynb``) import the same check and call it
with the learner's answer and the inputs of the notebook's exercise setup
cell, e.g. ``check_valences(valence_from_faces, TEST_MESHES)``. A check says
one of four things:

* ``exercise N: correct``, after it has compared the answer with ``nmr_lite``
  on every input (some checks also print what they measured);
* ``exercise N: not attempted yet``, while the answer is still the stub that
  raises ``NotImplementedError``; with ``strict=True`` (the solutions
  notebooks) that is an :class:`ExerciseError` instead;
* ``exercise N: you edited the cell of `f` but did not run it``, when the
  saved notebook holds another version of the cell that defined ``f`` than
  the one that ran (seen where the kernel knows its notebook file: JupyterLab
  and VS Code; the notebook must have been saved, as JupyterLab does every two
  minutes);
* an :class:`ExerciseError` of one line for a wrong answer: the input, the
  expected and the actual value. IPython shows that line only, without a
  traceback through the check. An error raised inside the answer keeps its
  traceback, from the answer's frame on.

The inputs stay in the notebooks, where the exercises describe them; the checks
take them as arguments, so nothing here reads files or depends on the working
folder. Each check calls the answer before it computes what to compare with, so
that a stub is found at once.
"""

import functools
import inspect
import json
import linecache
import re
import sys
import tempfile
from pathlib import Path

import igl
import numpy as np
import torch

from nmr_lite.adaptive import budget_marks, dihedral_indicator, output_faces, red_green
from nmr_lite.api import refine
from nmr_lite.cad_parts import plane_distances
from nmr_lite.data import TrainingPair, level_vertex_counts
from nmr_lite.descriptor import TIE_TOLERANCE, intrinsic_descriptor, local_frames, uniform_laplacian
from nmr_lite.loss import deep_supervision
from nmr_lite.mesh import boundary_loops, normalize_unit_cube
from nmr_lite.metrics import evaluate, feature_edges, psnr, vertex_distances
from nmr_lite.model import NMR, GraphAttentionAggregation, channel_normalize
from nmr_lite.subdivision import butterfly_subdivide, loop_beta, loop_subdivide, subdivide
from nmr_lite.topology import edge_topology, midpoint_subdivide, one_ring_explicit, opposite_vertex_dict


class ExerciseError(AssertionError):
    """A check found a wrong (or, with ``strict=True``, a missing) answer.

    Its message is the whole story, so IPython shows it alone
    (``_render_traceback_``), without the frames of the check.

    Examples
    --------
    >>> ExerciseError("exercise 1, torus: expected 6, got 5")._render_traceback_()
    ['ExerciseError: exercise 1, torus: expected 6, got 5']
    """

    def _render_traceback_(self):
        return [f"{type(self).__name__}: {self}"]


class _Wrong(Exception):
    """Raised inside a check for a wrong answer; the check's wrapper adds the exercise number."""


def _array(x):
    """A numpy array of ``x``, a torch tensor (detached) or anything ``np.asarray`` takes."""
    return x.detach().cpu().numpy() if isinstance(x, torch.Tensor) else np.asarray(x)


def _show(x):
    """``x`` on one line: arrays to 6 digits (long ones elided), floats to 6 significant digits."""
    if np.ndim(x):
        return re.sub(r"\s+", " ", np.array2string(np.asarray(x), precision=6, threshold=12, edgeitems=3, separator=", "))
    return f"{x:.6g}" if isinstance(x, (float, np.floating)) else str(x)


def _compare(where, expected, actual, axes=("entry",), atol=0.0, rtol=0.0):
    """Raise :class:`_Wrong` at the first entry where ``actual`` is not ``expected``.

    ``axes`` names the leading axes (e.g. ``("vertex",)``); trailing axes are
    shown whole (a vertex's 3-vector). Exact comparison unless ``atol`` or
    ``rtol`` is given.
    """
    expected, actual = _array(expected), _array(actual)
    if actual.shape != expected.shape:
        raise _Wrong(f"{where}: expected shape {expected.shape}, got {actual.shape}")
    if expected.size == 0:
        return
    close = np.isclose(actual, expected, rtol=rtol, atol=atol) if atol or rtol else actual == expected
    bad = ~close.reshape(*expected.shape[:len(axes)], -1).all(axis=-1)
    if bad.any():
        index = np.unravel_index(np.argmax(bad), bad.shape)
        at = "".join(f", {axis} {int(i)}" for axis, i in zip(axes, index))
        count = f" ({bad.sum()} of {bad.size} differ)" if bad.size > 1 else ""
        raise _Wrong(f"{where}{at}: expected {_show(expected[index])}, got {_show(actual[index])}{count}")


def _expect(where, expected, actual):
    """Raise :class:`_Wrong` unless ``actual == expected`` (numbers, tuples, lists)."""
    if actual != expected:
        raise _Wrong(f"{where}: expected {_show(expected)}, got {_show(actual)}")


def _require(ok, message):
    """Raise :class:`_Wrong` with ``message`` unless ``ok``."""
    if not ok:
        raise _Wrong(message)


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
    """Names of the answers whose cell in ``cells`` is not the one that defined them.

    Parameters
    ----------
    answers : list of functions or classes
        Defined in notebook cells (IPython keeps every cell's text in
        ``linecache`` under the file name of its code).
    cells : list of str
        The code cells of the saved notebook.

    Returns
    -------
    list of str
        An answer counts when some cell of ``cells`` defines its name
        (``def name`` or ``class name``) and none of those cells is the text
        that ran.

    Examples
    --------
    >>> ran = "def f():\\n    raise NotImplementedError\\n"
    >>> linecache.cache["<cell 1>"] = (len(ran), None, ran.splitlines(True), "<cell 1>")
    >>> exec(compile(ran, "<cell 1>", "exec"), namespace := {})
    >>> edited_but_not_run([namespace["f"]], [ran])
    []
    >>> edited_but_not_run([namespace["f"]], ["def f():\\n    return 1\\n"])
    ['f']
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


def _exercise(number):
    """Decorator: the check of exercise ``number`` (see the module docstring for what it says)."""
    def decorate(check):
        @functools.wraps(check)
        def run(*args, strict=False):
            answers = [a for a in args if inspect.isfunction(a) or inspect.isclass(a)]
            cells = _saved_notebook_cells()
            stale = [] if cells is None else edited_but_not_run(answers, cells)
            rerun = f"you edited the cell of `{'`, `'.join(stale)}` but did not run it: run it, then this cell"
            try:
                check(*args)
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
            except _Wrong as wrong:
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


# --- notebook 01: the topology update ----------------------------------------------------------------


def _valences(F):
    """The number of neighbours of every vertex: how often it is an end of an edge."""
    return np.bincount(edge_topology(F)[0].ravel())


@_exercise(1)
def check_valences(valence_from_faces, meshes):
    """The topology lesson's exercise 1: ``valence_from_faces(F)`` on ``meshes`` (name -> (V, F, genus)).

    Examples
    --------
    >>> tetrahedron = {"tetrahedron": (np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]]), 0)}
    >>> check_valences(lambda F: np.full(4, 3), tetrahedron)
    exercise 1: correct
    >>> check_valences(lambda F: np.bincount(F.ravel()) - 1, tetrahedron)
    Traceback (most recent call last):
    nmr_lite.exercises.ExerciseError: exercise 1, tetrahedron, vertex 0: expected 3, got 2 (4 of 4 differ)
    >>> def valence_from_faces(F):
    ...     raise NotImplementedError("exercise 1: your code here")
    >>> check_valences(valence_from_faces, tetrahedron)
    exercise 1: not attempted yet (`valence_from_faces` is still the stub)
    """
    for name, (V, F, _) in meshes.items():
        mine = valence_from_faces(F)
        _compare(name, _valences(F), mine, ("vertex",))


@_exercise(2)
def check_edge_counts(edge_count, counts_after, meshes):
    """The topology lesson's exercise 2: Euler's formula, and the counts after 1 and 2 midpoint steps.

    Examples
    --------
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> check_edge_counts(lambda n_vertices, n_faces, genus: n_faces, None, {"tetrahedron": (V, F, 0)})
    Traceback (most recent call last):
    nmr_lite.exercises.ExerciseError: exercise 2, tetrahedron: edge_count(4, 4, 0): expected 6, got 4
    """
    for name, (V, F, genus) in meshes.items():
        mine = edge_count(len(V), len(F), genus)
        _expect(f"{name}: edge_count({len(V)}, {len(F)}, {genus})", len(edge_topology(F)[0]), mine)
        V_l, F_l = V, F
        for levels in (1, 2):
            mine = tuple(int(c) for c in counts_after(len(V), len(F), genus, levels))
            V_l, F_l, _ = midpoint_subdivide(V_l, F_l)
            _expect(f"{name}: counts_after({len(V)}, {len(F)}, {genus}, {levels})",
                    (len(V_l), len(edge_topology(F_l)[0]), len(F_l)), mine)


@_exercise(3)
def check_one_ring(one_ring, meshes):
    """The topology lesson's exercise 3: ``one_ring(F, v)`` against ``one_ring_explicit``, ~40 vertices a mesh.

    Examples
    --------
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> check_one_ring(lambda F, v: [u for u in range(4) if u != v], {"tetrahedron": (V, F, 0)})
    Traceback (most recent call last):
    nmr_lite.exercises.ExerciseError: exercise 3, tetrahedron, vertex 1: the ring counter-clockwise from 0: expected [0, 3, 2], got [0, 2, 3]
    """
    for name, (V, F, _) in meshes.items():
        opposite, E = opposite_vertex_dict(F), edge_topology(F)[0]
        for v in range(0, len(V), max(1, len(V) // 40)):
            ring = [int(x) for x in one_ring(F, v)]
            neighbours = sorted(E[(E == v).any(axis=1)].sum(axis=1) - v)
            _expect(f"{name}, vertex {v}: the neighbours (sorted)", neighbours, sorted(ring))
            _expect(f"{name}, vertex {v}: the ring counter-clockwise from {ring[0]}",
                    one_ring_explicit(opposite, v, ring[0]), ring)


@_exercise(4)
def check_boundary_counts(boundary_edge_count, new_vertex_valences, closed, open_meshes):
    """The topology lesson's exercise 4: boundary edges by counting, and the valences of the new vertices.

    Examples
    --------
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> check_boundary_counts(lambda n_edges, n_faces: 2 * n_edges - 3 * n_faces, lambda F: np.full(6, 6),
    ...                       {"tetrahedron": (V, F, 0)}, {"tetrahedron, one face off": (V, F[1:])})
    Traceback (most recent call last):
    nmr_lite.exercises.ExerciseError: exercise 4, tetrahedron, one face off: new_vertex_valences, edge 0: expected 4, got 6 (3 of 6 differ)
    """
    meshes = {**{name: (V, F) for name, (V, F, _) in closed.items()}, **open_meshes}
    for name, (V, F) in meshes.items():
        E, _ = edge_topology(F)
        mine = int(boundary_edge_count(len(E), len(F)))
        _expect(f"{name}: boundary_edge_count({len(E)}, {len(F)})", sum(len(loop) for loop in boundary_loops(F)), mine)
        mine = new_vertex_valences(F)
        after = _valences(midpoint_subdivide(V, F)[1])[len(V):]  # the neighbours of new vertex nV + e
        _compare(f"{name}: new_vertex_valences", after, mine, ("edge",))


# --- notebook 02: the intrinsic descriptor -----------------------------------------------------------


@_exercise(1)
def check_laplacian_at(laplacian_at, V, F):
    """The descriptor lesson's exercise 1: ``laplacian_at(V, F, v)`` against ``uniform_laplacian``, every 40th vertex.

    Examples
    --------
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> check_laplacian_at(lambda V, F, v: V[v] - V.mean(axis=0), V, F)
    Traceback (most recent call last):
    nmr_lite.exercises.ExerciseError: exercise 1, vertex 0: expected [ 1. , -0.333333, -0.333333], got [ 0.75, -0.25, -0.25]
    """
    for v in [*range(0, len(V), 40), len(V) - 1]:
        mine = np.asarray(laplacian_at(V, F, v), dtype=float)
        _compare(f"vertex {v}", uniform_laplacian(torch.as_tensor(V), F).numpy()[v], mine, (), atol=1e-12)


@_exercise(2)
def check_descriptor_without_scale(descriptor_without_scale, P, F, flaps, tie, a=3.7):
    """The descriptor lesson's exercise 2: the descriptor times ``s``, and how it moves when the mesh is scaled.

    Examples
    --------
    >>> def descriptor_without_scale(P, F, flaps):
    ...     raise NotImplementedError("exercise 2: your code here")
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> check_descriptor_without_scale(descriptor_without_scale, torch.as_tensor(V), F, None, None)
    exercise 2: not attempted yet (`descriptor_without_scale` is still the stub)
    """
    mine = torch.as_tensor(descriptor_without_scale(P, F, flaps))
    X, _, s = intrinsic_descriptor(P, F, flaps)
    _compare("divided by s", X, mine / s[:, None, None], ("new vertex", "half-flap"), atol=1e-12)
    moved = torch.as_tensor(descriptor_without_scale(a * P, F, flaps))
    change = (moved - mine)[~tie].abs().amax(dim=(1, 2))
    print(f"scaling the mesh by {a} moves your features by up to {change.max():.3f} "
          f"(section 4 asserts < 1e-5: `assert change[~tie].max() < 1e-5` fails)")
    _compare(f"the mesh scaled by {a}", a * mine[~tie], moved[~tie], ("untied new vertex", "half-flap"), atol=1e-12)


@_exercise(3)
def check_frame_of_half_edge(frame_of_half_edge, V, flaps, tie):
    """The descriptor lesson's exercise 3: the frame of the longest half-edge, and of the other half at a tie.

    Examples
    --------
    >>> from nmr_lite.topology import subdivision_levels
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> flaps = subdivision_levels(F, 1)[0].flaps
    >>> check_frame_of_half_edge(lambda V, six, t: (np.eye(3), 1.0), midpoint_subdivide(V, F)[0], flaps, None)
    ... # doctest: +ELLIPSIS
    Traceback (most recent call last):
    nmr_lite.exercises.ExerciseError: exercise 3, new vertex 0, R of half-flap 0: expected [[ 0.707107, ...]], got [[1., 0., 0.], [0., 1., 0.], [0., 0., 1.]]
    """
    P = torch.as_tensor(V)
    R, s = local_frames(P, flaps)
    lengths = torch.linalg.vector_norm(P[flaps[:, :, 1]] - P[flaps[:, :, 0]], dim=-1)
    longest = (lengths >= lengths.max(dim=1, keepdim=True).values * (1 - TIE_TOLERANCE)).int().argmax(dim=1)
    for m in range(len(flaps)):
        R_m, s_m = frame_of_half_edge(V, flaps[m], int(longest[m]))
        _compare(f"new vertex {m}, R of half-flap {int(longest[m])}", R[m], R_m, (), atol=1e-12)
        _compare(f"new vertex {m}, s of half-flap {int(longest[m])}", s[m], s_m, (), rtol=1e-9)
    tied = torch.nonzero(tie).ravel().tolist()
    for m in tied:
        other = {0: 3, 3: 0}[int(longest[m])]
        R_other, _ = frame_of_half_edge(V, flaps[m], other)
        _compare(f"tied new vertex {m}, R of half-flap {other} (the half-turn)",
                 np.diag([-1.0, -1.0, 1.0]) @ R[m].numpy(), R_other, (), atol=1e-9)
    print(f"{len(tied)} tied vertices: the frame of the other half of the split edge is the half-turn of R")


# --- notebook 03: graph attention aggregation --------------------------------------------------------


@_exercise(1)
def check_channel_normalize(my_channel_normalize, f):
    """The attention lesson's exercise 1: eq. 6 on the features ``f`` (n, 6, C), and on six equal edges.

    Examples
    --------
    >>> check_channel_normalize(channel_normalize, torch.randn(10, 6, 4))
    exercise 1: correct
    """
    mine = my_channel_normalize(f)
    _compare("the edge features f_ex", channel_normalize(f), mine, ("vertex", "edge", "channel"), atol=1e-5)
    flat = torch.full((1, 6, f.shape[2]), 0.7)
    _compare("six equal edges", torch.zeros_like(flat), my_channel_normalize(flat), ("vertex", "edge", "channel"))


@_exercise(2)
def check_pooling_weights(average_weights, max_weights, f):
    """The attention lesson's exercise 2: eq. 9 with your weights is average and max pooling of ``f`` (n, 6, C).

    Examples
    --------
    >>> uniform = lambda f: torch.full_like(f, 1 / 6)
    >>> check_pooling_weights(uniform, uniform, torch.arange(6.0).reshape(1, 6, 1))
    Traceback (most recent call last):
    nmr_lite.exercises.ExerciseError: exercise 2, max pooling by eq. 9, vertex 0, channel 0: expected 5, got 2.5
    """
    spatial = torch.zeros(len(f), 6, 3)  # average and max pooling ignore it
    for name, weights_of in (("average", average_weights), ("max", max_weights)):
        w = torch.as_tensor(weights_of(f), dtype=f.dtype)
        _expect(f"{name}_weights: the shape", tuple(f.shape), tuple(w.shape))
        _require((w >= 0).all(), f"{name}_weights: expected weights >= 0, got {w.min().item():.6g}")
        _compare(f"{name}_weights: the sum over the six edges", torch.ones(len(f), f.shape[2]), w.sum(dim=1),
                 ("vertex", "channel"), atol=1e-6)
        _compare(f"{name} pooling by eq. 9", GraphAttentionAggregation(f.shape[2], name)(f, spatial),
                 (w * f).sum(dim=1), ("vertex", "channel"), atol=1e-6)


@_exercise(3)
def check_median_aggregation(MedianAggregation, train_median, f, tiny_training):
    """The attention lesson's exercise 3: the median of the six edges, then an NMR with it, trained a few steps.

    Examples
    --------
    >>> class MedianAggregation(torch.nn.Module):
    ...     def forward(self, f, spatial):
    ...         raise NotImplementedError("exercise 3: your code here")
    >>> check_median_aggregation(MedianAggregation, None, torch.randn(10, 6, 4), None)
    exercise 3: not attempted yet (`MedianAggregation` is still the stub)
    """
    pooled = _array(MedianAggregation()(f, torch.zeros(len(f), 6, 3)))
    lower = f.median(dim=1).values.numpy()  # torch's convention: the lower of the two middle values
    middle = f.sort(dim=1).values[:, 2:4].mean(dim=1).numpy()  # numpy's: their mean
    if pooled.shape != lower.shape or not np.allclose(pooled, lower):
        _compare("the median of the edge features f_ex (numpy's or torch's)", middle, pooled, ("vertex", "channel"),
                 atol=1e-6)
    model, losses = train_median()
    _expect("train_median: the model's graph_attention_aggregation", MedianAggregation.__name__,
            type(model.graph_attention_aggregation).__name__)
    _require(len(losses) >= 2 and np.isfinite(losses).all() and losses[-1] < losses[0],
             f"train_median: expected losses that go down, got {np.round(losses, 5).tolist()}")
    torch.manual_seed(0)
    average = tiny_training(NMR(aggregation="average"), steps=len(losses))
    print(f"loss over {len(losses)} steps: median {losses[0]:.5f} -> {losses[-1]:.5f}, "
          f"average pooling {average[0]:.5f} -> {average[-1]:.5f}")


# --- notebook 04: one fish -----------------------------------------------------------------------------


@_exercise(1)
def check_psnr_from_distances(psnr_from_distances, d):
    """The fish lesson's exercise 1: the PSNR of the distances ``d``, and of random ones.

    Examples
    --------
    >>> check_psnr_from_distances(lambda d: 10 * np.log10(3 / np.mean(np.square(d))), np.full(10, 0.01))
    your PSNR of d: 44.77 dB
    exercise 1: correct
    """
    for name, dist in (("d", d), ("random distances", np.random.default_rng(1).uniform(0, 0.01, 1000))):
        mine = float(psnr_from_distances(dist))
        _compare(name, psnr(np.mean(dist ** 2)), mine, (), rtol=1e-6)
    print(f"your PSNR of d: {psnr_from_distances(d):.2f} dB")


@_exercise(2)
def check_midpoint_loss(midpoint_loss, samples):
    """The fish lesson's exercise 2: eq. 11 for midpoint subdivision of every sample, 1 and 2 levels.

    Examples
    --------
    >>> def midpoint_loss(sample, levels):
    ...     raise NotImplementedError("exercise 2: your code here")
    >>> check_midpoint_loss(midpoint_loss, ["a sample"])  # the stub raises before the sample is read
    exercise 2: not attempted yet (`midpoint_loss` is still the stub)
    """
    for sample in samples:
        for levels in (1, 2):
            mine = float(midpoint_loss(sample, levels))
            pred = [torch.as_tensor(V, dtype=torch.float32) for V, _ in subdivide(sample.V.numpy(), sample.F, levels)]
            expected = float(deep_supervision(pred, sample.gt[:len(pred[-1])])[0])
            _compare(f"{sample.name}, {levels} levels", expected, mine, (), rtol=1e-4)


@_exercise(3)
def check_training_pair(make_and_measure_pair, fine):
    """The fish lesson's exercise 3: a pair of about 100 faces and 2 levels from ``fine`` (V, F), and its distances.

    Examples
    --------
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> check_training_pair(lambda V_fine, F_fine: ((V_fine, F_fine), None), (V, F))
    Traceback (most recent call last):
    nmr_lite.exercises.ExerciseError: exercise 3, expected a TrainingPair, got tuple
    """
    pair, distances = make_and_measure_pair(*fine)
    _require(isinstance(pair, TrainingPair), f"expected a TrainingPair, got {type(pair).__name__}")
    _expect("the pair's levels", 2, pair.levels)
    _require(abs(len(pair.F) - 100) <= 4, f"expected about 100 coarse faces (96 to 104), got {len(pair.F)}")
    _expect("ground-truth points, one per level-2 vertex", level_vertex_counts(len(pair.V), len(pair.F), 2)[-1],
            len(pair.gt))
    _compare("the coarse vertices are their own ground truth", pair.V, pair.gt[:len(pair.V)], ("vertex",))
    expected = vertex_distances(pair.gt, normalize_unit_cube(fine[0])[0], fine[1])
    _compare("the distances of the ground-truth points, in the pair's coordinates", expected, distances,
             ("point",), atol=1e-7)
    print(f"{len(pair.F)} coarse faces, {len(pair.gt)} ground-truth points, "
          f"farthest from the fine surface: {expected.max():.1e} (unit cube)")


@_exercise(4)
def check_signed_offsets(signed_offsets, inputs):
    """The fish lesson's exercise 4: every coarse vertex's signed distance to its fine surface, outside positive.

    ``inputs`` maps a name to ``(V_coarse, V_fine, F_fine)`` (closed fine meshes).
    Compared with ``igl.signed_distance`` (winding-number sign), to 1e-9 of
    the unit cube; prints each input's median offset and share of vertices
    outside.

    Examples
    --------
    >>> import trimesh
    >>> ball = trimesh.creation.icosphere(3)
    >>> outside = lambda V, V_fine, F_fine: np.linalg.norm(V, axis=1) - 1  # the unit sphere's signed distance
    >>> check_signed_offsets(outside, {"ball": (1.01 * ball.vertices[:12], ball.vertices, ball.faces)})
    ball: median offset +1.00e-02, 100% of the coarse vertices outside
    exercise 4: correct
    """
    for name, (V, V_fine, F_fine) in inputs.items():
        mine = _array(signed_offsets(V, V_fine, F_fine)).astype(np.float64)
        expected = igl.signed_distance(np.asarray(V, dtype=np.float64), np.asarray(V_fine, dtype=np.float64),
                                       np.asarray(F_fine, dtype=np.int64), sign_type=igl.SIGNED_DISTANCE_TYPE_WINDING_NUMBER)[0]
        _compare(f"{name}: the signed offsets", expected, mine, ("vertex",), atol=1e-9)
        print(f"{name}: median offset {np.median(mine):+.2e}, {np.mean(mine > 0):.0%} of the coarse vertices outside")

# --- notebook 05: past the training level ------------------------------------------------------------


@_exercise(1)
def check_loop_beta(my_loop_beta):
    """The levels lesson's exercise 1: Loop's (1987) beta at valences 3 to 12.

    Examples
    --------
    >>> check_loop_beta(lambda n: 3 / 16 if n == 3 else 3 / (8 * n))  # Warren's weights
    Traceback (most recent call last):
    nmr_lite.exercises.ExerciseError: exercise 1, valence 4: expected 0.121094, got 0.09375
    """
    for n in range(3, 13):
        mine = float(my_loop_beta(n))
        _compare(f"valence {n}", loop_beta(n, "loop"), mine, (), rtol=1e-9)


@_exercise(2)
def check_butterfly_point(butterfly_point, V, F):
    """The levels lesson's exercise 2: every edge's butterfly point against ``butterfly_subdivide``, and w = 0.

    Examples
    --------
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> check_butterfly_point(lambda V, F, a, b, w=1 / 16: V[a], V, F)
    Traceback (most recent call last):
    nmr_lite.exercises.ExerciseError: exercise 2, edge (0, 1): expected [0.5, 0.5, 0. ], got [1., 0., 0.]
    """
    E, _ = edge_topology(F)
    V1, _ = butterfly_subdivide(V, F)
    for e, (a, b) in enumerate(E.tolist()):  # new vertex nV + e sits on edge e
        mine = butterfly_point(V, F, a, b)
        _compare(f"edge {(a, b)}", V1[len(V) + e], mine, (), atol=1e-12)
        _compare(f"edge {(a, b)}, w = 0 (the midpoint)", (V[a] + V[b]) / 2, butterfly_point(V, F, a, b, w=0),
                 (), atol=1e-12)


@_exercise(3)
def check_scale_gap(scale_gap, networks, V, F, a=0.25):
    """The levels lesson's exercise 3: ``scale_gap`` of every network on (V, F) scaled by ``a``; NMR's is 0.

    Examples
    --------
    >>> def scale_gap(model, V, F, a, levels=2):
    ...     raise NotImplementedError("exercise 3: your code here")
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> check_scale_gap(scale_gap, {"an untrained NMR": NMR()}, torch.as_tensor(V, dtype=torch.float32), F)
    exercise 3: not attempted yet (`scale_gap` is still the stub)
    """
    for name, net in networks.items():
        mine = float(scale_gap(net, V, F, a))
        with torch.no_grad():
            expected = float((net(a * V, F, 2)[-1] / a - net(V, F, 2)[-1]).abs().max())
        _compare(name, expected, mine, (), rtol=1e-3, atol=1e-9)
        print(f"{name}: refining the blob scaled by {a} and scaling back moves a vertex by up to {mine:.2e}")
        if isinstance(net, NMR):  # what the notebook argues: NMR divides the scale out, neural subdivision does not
            _require(mine < 1e-6, f"{name}: NMR divides the scale out, expected a gap below 1e-6, got {mine:.2e}")
        else:
            _require(mine > 1e-3, f"{name}: neural subdivision reads the scale, expected a gap above 1e-3, "
                                  f"got {mine:.2e}")


@_exercise(4)
def check_rim_points(rim_points, V, F):
    """The levels lesson's exercise 4: the four-point rule on every boundary edge, against ``butterfly_subdivide``.

    Examples
    --------
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> check_rim_points(lambda V, F: {}, V, F[1:])  # the tetrahedron without a face: a triangular hole
    Traceback (most recent call last):
    nmr_lite.exercises.ExerciseError: exercise 4, the number of boundary edges: expected 3, got 0
    """
    mine = rim_points(V, F)
    E, _ = edge_topology(F)
    index = {tuple(e): k for k, e in enumerate(E.tolist())}
    _expect("the number of boundary edges", sum(len(loop) for loop in boundary_loops(F)), len(mine))
    butterfly, loop = butterfly_subdivide(V, F)[0], loop_subdivide(V, F)[0]
    for (a, b), point in mine.items():
        if (a, b) not in index:
            raise _Wrong(f"edge {(a, b)}: not an edge (a, b) with a < b of the mesh")
        new = len(V) + index[a, b]  # new vertex nV + e sits on edge e
        _compare(f"boundary edge {(a, b)}", butterfly[new], point, (), atol=1e-12)
        _compare(f"boundary edge {(a, b)}, Loop's rim (the midpoint)", (V[a] + V[b]) / 2, loop[new], (),
                 atol=1e-12)


# --- notebook 06: refinement styles --------------------------------------------------------------------


@_exercise(1)
def check_feature_edges(my_feature_edges, gt, cube):
    """The styles lesson's exercise 1: feature edges of ``gt`` (V, F) at 20, 30, 60 degrees and of ``cube``.

    Examples
    --------
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> check_feature_edges(lambda V, F, angle=30.0: np.zeros((0, 2), int), (V, F), (V, F))
    Traceback (most recent call last):
    nmr_lite.exercises.ExerciseError: exercise 1, the gear's ground truth, 20 degrees: expected shape (6, 2), got (0, 2)
    """
    for deg in (20, 30, 60):
        mine = my_feature_edges(*gt, deg)
        _compare(f"the gear's ground truth, {deg} degrees", feature_edges(*gt, deg), mine, ("edge",))
    for deg, n in ((30, 24), (95, 0)):
        _expect(f"the cube, {deg} degrees: the number of feature edges", n, len(my_feature_edges(*cube, deg)))


@_exercise(2)
def check_sharpness(sharpness, refined, gt):
    """The styles lesson's exercise 2: (NE_feat, NE_smooth) of every refined mesh against ``evaluate``.

    Examples
    --------
    >>> def sharpness(V, F, V_gt, F_gt, n_samples=20_000, seed=0, angle=30.0, radius=0.01):
    ...     raise NotImplementedError("exercise 2: your code here")
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> check_sharpness(sharpness, {"midpoint": (V, F)}, (V, F))
    exercise 2: not attempted yet (`sharpness` is still the stub)
    """
    for name, (V, F) in refined.items():
        for deg in (30, 60):
            mine = np.asarray(sharpness(V, F, *gt, n_samples=20_000, angle=deg), dtype=float)
            expected = evaluate(V, F, *gt, n_samples=20_000, feature_angle=deg)
            _compare(f"the gear refined by {name}, {deg} degrees: (NE_feat, NE_smooth)",
                     [expected["NE_feat"], expected["NE_smooth"]], mine, ("figure",), rtol=1e-6)


@_exercise(3)
def check_box_style(train_box_style, cube, fish, bulge):
    """The styles lesson's exercise 3: a model trained on a box keeps ``cube`` flatter (``bulge``) than ``fish``.

    Examples
    --------
    >>> def train_box_style(workdir):
    ...     raise NotImplementedError("exercise 3: your code here")
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> check_box_style(train_box_style, (V, F), NMR(), lambda V: 0.0)
    exercise 3: not attempted yet (`train_box_style` is still the stub)
    """
    with tempfile.TemporaryDirectory(prefix="nmr_lite_06_ex3_") as workdir:
        model = train_box_style(workdir)
    _expect("the model", "NMR", type(model).__name__)
    _require(model.metadata.get("data", {}).get("train", {}).get("files", 0) >= 1,
             "expected a model loaded from a checkpoint of nmr_lite.train (its metadata names the training pairs)")
    mine = bulge(refine(*cube, 2, model=model)[-1][0])
    theirs = bulge(refine(*cube, 2, model=fish)[-1][0])
    print(f"cube bulge at level 2: your box style {mine:.4f}, nmr-fish {theirs:.4f}")
    _require(mine < 0.5 * theirs, f"the cube refined by your model: expected a bulge below half of nmr-fish's "
                                  f"({0.5 * theirs:.4f}), got {mine:.4f}")


@_exercise(4)
def check_plane_distances(off_plane, coarse, refined):
    """The styles lesson's exercise 4: how far every refined face of a CAD part is from its coarse face's plane.

    ``coarse`` is ``(Vc, Fc)``, ``refined`` maps a method's name to its refinement ``(V, F)`` of ``coarse``.

    Examples
    --------
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> refined = {"midpoint": midpoint_subdivide(V, F)[:2]}
    >>> check_plane_distances(lambda Vc, Fc, V, F: np.ones(len(F)), (V, F), refined)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    nmr_lite.exercises.ExerciseError: exercise 4, the plate refined by midpoint, face 0: expected ..., got 1 (16 of 16 differ)
    >>> check_plane_distances(plane_distances, (V, F), refined)
    exercise 4: correct
    """
    for name, (V, F) in refined.items():
        mine = off_plane(*coarse, V, F)
        _compare(f"the plate refined by {name}", plane_distances(*coarse, V, F), mine, ("face",), atol=1e-12)


# --- notebook 07: adaptive refinement ------------------------------------------------------------------


def _random_levels(F, levels=3, fraction=0.2, seed=0):
    """``levels`` red-green levels of ``F`` by random marks: ``[(F_l, green_l, marks_l, level_l), ...]``."""
    rng, out, green = np.random.default_rng(seed), [], None
    for _ in range(levels):
        marked = rng.random(len(F)) < fraction
        level = red_green(F, marked, green)
        out.append((F, green, marked, level))
        F, green = level.faces, level.green
    return out


@_exercise(1)
def check_next_to_green(next_to_green, meshes):
    """The adaptive lesson's exercise 1: which new vertices have a green face beside their edge.

    Examples
    --------
    >>> square = {"square": (np.eye(4, 3), np.array([[0, 1, 2], [0, 2, 3]]))}
    >>> check_next_to_green(lambda level: np.zeros(len(level.edges), dtype=bool), square)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    nmr_lite.exercises.ExerciseError: exercise 1, square, level 1, new vertex 0: expected True, got False ...
    """
    for name, (V, F) in meshes.items():
        for l, (_, _, _, level) in enumerate(_random_levels(F, fraction=0.5), 1):
            mine = next_to_green(level)
            first = level.faces[level.green[:, 0], 1]  # (x, q, z): the new vertex q of every green pair
            _compare(f"{name}, level {l}", np.isin(level.n_coarse + np.arange(len(level.edges)), first), mine,
                     ("new vertex",))


@_exercise(2)
def check_closure_faces(closure_faces, meshes):
    """The adaptive lesson's exercise 2: the face count of one red-green level, against ``output_faces``.

    Examples
    --------
    >>> tet = {"tetrahedron": (np.eye(4, 3), np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]]))}
    >>> check_closure_faces(lambda F, marked: len(F) + 3 * int(marked.sum()), tet)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    nmr_lite.exercises.ExerciseError: exercise 2, tetrahedron, marks ...: expected ..., got ...
    """
    for name, (V, F) in meshes.items():
        rng = np.random.default_rng(len(F))
        for fraction in (0.0, 0.05, 0.2, 0.5, 1.0):
            marked = rng.random(len(F)) < fraction
            mine = int(closure_faces(F, marked))
            _expect(f"{name}, marks {np.flatnonzero(marked)[:4].tolist()}...", output_faces(F, marked), mine)


@_exercise(3)
def check_longest_edge(longest_edge, V, F, V_gt, F_gt, budget, model):
    """The adaptive lesson's exercise 3: the longest edge of every face, then P2F-PSNR at one budget by it.

    Examples
    --------
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])
    >>> check_longest_edge(lambda V, F: np.ones(len(F)), V, F, V, F, 10, None)
    Traceback (most recent call last):
    nmr_lite.exercises.ExerciseError: exercise 3, longest edges, face 0: expected 1.41421, got 1 (4 of 4 differ)
    """
    mine = longest_edge(V, F)
    expected = np.linalg.norm(V[F[:, [1, 2, 0]]] - V[F], axis=2).max(axis=1)
    _compare("longest edges", expected, mine, ("face",), rtol=1e-9)
    for label, indicator in (("longest edge", longest_edge), ("dihedral_indicator", dihedral_indicator)):
        where = budget_marks(F, indicator(V, F), budget)  # one level: no green faces to count
        Vl, Fl = refine(V, F, 1, model=model, where=where)[0]
        print(f"{label}: {len(Fl)} faces, P2F-PSNR {evaluate(Vl, Fl, V_gt, F_gt, n_samples=20_000)['P2F_PSNR']:.2f} dB")
