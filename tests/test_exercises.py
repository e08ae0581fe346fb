"""The exercise checks: what a right, a wrong, a missing and a stale answer get.

How a check runs is :mod:`nmr_lite.lessons.exercises`; the lessons' checks are in
:mod:`nmr_lite.lessons.exercises_mesh`, :mod:`nmr_lite.lessons.exercises_network` and
:mod:`nmr_lite.lessons.exercises_refinement`. The notebooks run every check on the
real inputs under nbval (the solutions must pass, the lessons print "not
attempted yet"); here each behaviour is pinned on small meshes, with answers
built from the library.
"""

import json

import numpy as np
import pytest
import torch
import trimesh
from IPython.core.interactiveshell import InteractiveShell

from nmr_lite.adaptive.red_green import output_faces
from nmr_lite.nmr.connectivity import edge_topology, one_ring_explicit, opposite_vertex_dict
from nmr_lite.nmr.descriptor import uniform_laplacian
from nmr_lite.lessons.exercises import ExerciseError
from nmr_lite.lessons.exercises_mesh import (check_boundary_counts, check_edge_counts, check_laplacian_at, check_one_ring,
                                     check_valences)
from nmr_lite.lessons.exercises_network import check_channel_normalize, check_pooling_weights, check_psnr_from_distances
from nmr_lite.lessons.exercises_refinement import (check_butterfly_point, check_closure_faces, check_feature_edges,
                                           check_loop_beta, check_next_to_green)
from nmr_lite.mesh.checks import boundary_loops
from nmr_lite.evaluation.metrics import feature_edges, psnr
from nmr_lite.nmr.model import channel_normalize
from nmr_lite.baselines.subdivision import butterfly_subdivide, loop_beta
from nmr_lite.nmr.topology import midpoint_subdivide

ICO = trimesh.creation.icosphere(1)
TORUS = trimesh.creation.torus(1.0, 0.3, major_sections=12, minor_sections=6)
CLOSED = {"icosphere": (np.asarray(ICO.vertices), np.asarray(ICO.faces), 0),
          "torus": (np.asarray(TORUS.vertices), np.asarray(TORUS.faces), 1)}
OPEN = {"icosphere, one face off": (np.asarray(ICO.vertices), np.asarray(ICO.faces)[1:])}


def valences(F):
    return np.bincount(edge_topology(F)[0].ravel())


def stub(*args):
    raise NotImplementedError("exercise: your code here")


def ring(F, v):
    E = edge_topology(F)[0]
    start = int(E[(E == v).any(axis=1)][0].sum() - v)  # any neighbour of v
    return one_ring_explicit(opposite_vertex_dict(F), v, start)


def new_valences(F):
    n = F.max() + 1
    return valences(midpoint_subdivide(np.zeros((n, 3)), F)[1])[n:]


def test_a_right_answer_is_correct(capsys):
    check_valences(valences, CLOSED)
    check_edge_counts(lambda nV, nF, g: nV + nF - 2 + 2 * g, lambda nV, nF, g, levels: (
        nV + (4 ** levels - 1) * nF // 2, 3 * nF * 4 ** levels // 2, nF * 4 ** levels), CLOSED)
    check_one_ring(ring, CLOSED)
    check_boundary_counts(lambda nE, nF: 2 * nE - 3 * nF, new_valences, CLOSED, OPEN)
    V, F = CLOSED["icosphere"][:2]
    check_laplacian_at(lambda V, F, v: uniform_laplacian(torch.as_tensor(V), F).numpy()[v], V, F)
    check_loop_beta(loop_beta)
    E = edge_topology(F)[0].tolist()
    check_butterfly_point(lambda V, F, a, b, w=1 / 16: butterfly_subdivide(V, F, w)[0][len(V) + E.index([a, b])],
                          V, F)
    f = torch.randn(50, 6, 8, generator=torch.Generator().manual_seed(0))
    check_channel_normalize(channel_normalize, f)
    check_pooling_weights(lambda f: torch.full_like(f, 1 / 6),
                          lambda f: torch.zeros_like(f).scatter_(1, f.argmax(dim=1, keepdim=True), 1.0), f)
    check_psnr_from_distances(lambda d: psnr(np.mean(np.square(d))), np.linspace(0, 0.01, 20))
    out = capsys.readouterr().out
    for n in (1, 2, 3, 4):
        assert f"exercise {n}: correct" in out


def test_a_wrong_answer_names_the_mesh_the_expected_and_the_actual_value():
    with pytest.raises(ExerciseError) as info:
        check_valences(lambda F: valences(F) + (np.arange(F.max() + 1) == 5), CLOSED)
    assert str(info.value) == "exercise 1, icosphere, vertex 5: expected 5, got 6 (1 of 42 differ)"
    with pytest.raises(ExerciseError, match=r"^exercise 2, torus: edge_count\(72, 144, 1\): expected 216, got 214$"):
        check_edge_counts(lambda nV, nF, g: nV + nF - 2, stub, {"torus": CLOSED["torus"]})
    V, F = CLOSED["icosphere"][:2]
    wrong = uniform_laplacian(torch.as_tensor(V), F).numpy() * 2
    with pytest.raises(ExerciseError, match=r"^exercise 1, vertex 0: expected \[-0\.078\d*, .*\], got \[-0\.157\d*, .*\]$"):
        check_laplacian_at(lambda V, F, v: wrong[v], V, F)
    with pytest.raises(ExerciseError, match=r"^exercise 1, valence 3: expected 0\.1875, got 0\.125$"):
        check_loop_beta(lambda n: 3 / (8 * n))


def test_a_wrong_shape_is_named():
    with pytest.raises(ExerciseError, match=r"icosphere: expected shape \(42,\), got \(41,\)"):
        check_valences(lambda F: valences(F)[1:], CLOSED)


def test_a_stub_is_not_attempted_yet_and_fails_when_strict(capsys):
    def valence_from_faces(F):
        raise NotImplementedError("exercise 1: your code here")

    check_valences(valence_from_faces, CLOSED)
    assert capsys.readouterr().out == "exercise 1: not attempted yet (`valence_from_faces` is still the stub)\n"
    with pytest.raises(ExerciseError, match="^exercise 1: not attempted yet"):
        check_valences(valence_from_faces, CLOSED, strict=True)


def test_the_stub_that_is_left_is_named(capsys):
    def counts_after(n_vertices, n_faces, genus, levels):
        raise NotImplementedError("exercise 2: your code here")

    check_edge_counts(lambda nV, nF, g: nV + nF - 2 + 2 * g, counts_after, CLOSED)
    assert "not attempted yet (`counts_after` is still the stub)" in capsys.readouterr().out


def test_an_error_inside_the_answer_keeps_the_answers_traceback():
    def valence_from_faces(F):
        return F[10 ** 6]

    with pytest.raises(IndexError) as info:
        check_valences(valence_from_faces, CLOSED)
    assert info.traceback[-1].name == "valence_from_faces"
    # the wrapper's re-raise, then the answer: none of the check's own frames (check_valences) in between
    assert [entry.name for entry in info.traceback[1:]] == ["run", "valence_from_faces"]


def test_an_answer_the_check_cannot_use_is_a_short_error():
    with pytest.raises(ExerciseError, match="^exercise 3: the check could not use what your answer returned: "
                                            "TypeError: 'NoneType' object is not iterable$"):
        check_one_ring(lambda F, v: None, CLOSED)


def test_a_not_implemented_error_raised_elsewhere_than_in_a_stub_is_an_error():
    def valence_from_faces(F):
        return stub(F)  # a helper that is not the answer raises it

    with pytest.raises(NotImplementedError):
        check_valences(valence_from_faces, CLOSED)


@pytest.fixture
def shell(tmp_path, monkeypatch):
    """An in-process IPython shell whose notebook (``__session__``) is ``tmp_path / "lesson.ipynb"``."""
    monkeypatch.chdir(tmp_path)
    shell = InteractiveShell.instance()
    shell.user_ns.update(__session__=str(tmp_path / "lesson.ipynb"), CLOSED=CLOSED)
    shell.run_cell("from nmr_lite.lessons.exercises_mesh import check_valences")
    yield shell
    InteractiveShell.clear_instance()


def save_notebook(path, *cells):
    path.write_text(json.dumps({"cells": [{"cell_type": "code", "source": c.splitlines(True)} for c in cells],
                                "metadata": {}, "nbformat": 4, "nbformat_minor": 5}))


STUB = 'def valence_from_faces(F):\n    raise NotImplementedError("exercise 1: your code here")\n'
ANSWER = "def valence_from_faces(F):\n    return np.bincount(F.ravel())\n"
CHECK = "check_valences(valence_from_faces, CLOSED)"


def test_a_stub_edited_but_not_run_is_told_to_run_its_cell(shell, tmp_path, capsys):
    shell.run_cell(STUB)
    save_notebook(tmp_path / "lesson.ipynb", STUB, CHECK)
    shell.run_cell(CHECK)
    assert "exercise 1: not attempted yet" in capsys.readouterr().out  # saved as it ran: an untouched stub
    save_notebook(tmp_path / "lesson.ipynb", ANSWER, CHECK)  # edited and saved, not run
    shell.run_cell(CHECK)
    assert "exercise 1: you edited the cell of `valence_from_faces` but did not run it" in capsys.readouterr().out


def test_a_wrong_answer_shows_one_line_in_ipython(shell, tmp_path, capsys):
    wrong = "import numpy as np\ndef valence_from_faces(F):\n    return np.bincount(F.ravel()) + 1\n"
    shell.run_cell(wrong)
    save_notebook(tmp_path / "lesson.ipynb", wrong, CHECK)
    result = shell.run_cell(CHECK)
    assert isinstance(result.error_in_exec, ExerciseError)
    shown = capsys.readouterr().out.strip().splitlines()
    assert shown == ["ExerciseError: exercise 1, icosphere, vertex 0: expected 5, got 6 (42 of 42 differ)"]


def test_the_boundary_counts_of_an_open_mesh_are_checked(capsys):
    V, F = OPEN["icosphere, one face off"]
    assert sum(len(loop) for loop in boundary_loops(F)) == 3
    with pytest.raises(ExerciseError, match=r"^exercise 4, icosphere, one face off: boundary_edge_count\(120, 79\): "
                                            r"expected 3, got 0$"):
        check_boundary_counts(lambda nE, nF: 0, stub, {}, OPEN)
    check_feature_edges(feature_edges, CLOSED["icosphere"][:2], midpoint_subdivide(*_box())[:2])
    assert "exercise 1: correct" in capsys.readouterr().out


def _box():
    box = trimesh.creation.box()
    return np.asarray(box.vertices), np.asarray(box.faces)


def test_adaptive_checks_accept_right_answers_and_name_wrong_ones(capsys):
    meshes = {"icosphere": (np.asarray(ICO.vertices), np.asarray(ICO.faces)),
              "open icosphere": (np.asarray(ICO.vertices), np.asarray(ICO.faces)[1:])}

    def next_to_green(level):
        ring = level.flaps[:, :, 1]
        return ((ring[:, 1] >= 0) & (ring[:, 2] < 0)) | ((ring[:, 4] >= 0) & (ring[:, 5] < 0))

    check_next_to_green(next_to_green, meshes)
    check_closure_faces(output_faces, meshes)
    assert capsys.readouterr().out.count("correct") == 2
    with pytest.raises(ExerciseError, match="exercise 1, open icosphere, level 1, new vertex"):
        check_next_to_green(lambda level: (level.flaps[:, :, 1] < 0).any(axis=1), meshes)  # boundaries counted too
    with pytest.raises(ExerciseError, match="exercise 2, icosphere, marks"):
        check_closure_faces(lambda F, marked: len(F) + 3 * int(marked.sum()), meshes)  # no closure
    check_closure_faces(stub, meshes)
    assert "exercise 2: not attempted yet (`stub` is still the stub)" in capsys.readouterr().out
