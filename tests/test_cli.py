import argparse
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from nmr_lite.cli import build_parser, main
from nmr_lite.mesh.checks import boundary_loops, validate_mesh
from nmr_lite.mesh.io import load_mesh, save_mesh
from nmr_lite.baselines.subdivision import SCHEMES, subdivide
from tests.fixtures import half_sphere


def test_refine_midpoint_writes_all_levels(tmp_path, capsys):
    box = trimesh.creation.box()
    save_mesh(tmp_path / "box.obj", box.vertices, box.faces)
    out = tmp_path / "new_folder" / "out.obj"  # the output folder is made if missing
    assert main(["refine", str(tmp_path / "box.obj"), "-o", str(out), "--levels", "2", "--method", "midpoint", "--all-levels"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("level 1: 48 faces") and lines[1].startswith("level 2: 192 faces")
    V, F = load_mesh(out)
    assert len(F) == 192 and (out.parent / "out_L1.obj").is_file() and (out.parent / "out_L2.obj").is_file()
    assert np.allclose(np.sort(V.max(axis=0)), 0.5)  # midpoint stays inside the box


def test_refine_with_official_checkpoint(tmp_path, official):
    out = tmp_path / "sphere3.obj"
    assert main(["refine", str(official / "meshes" / "sphere.obj"), "-o", str(out), "--levels", "2",
                 "--checkpoint", str(official / "ckpt" / "bunny_netparams.dat")]) == 0
    assert len(load_mesh(out)[1]) == 220 * 16


def test_bad_input_exits_nonzero_with_the_mesh_error(tmp_path):
    """An open mesh is refused by a closed-mesh network (the default nmr-open and the classic schemes refine it:
    tests/test_refusals.py, test_cli_refines_an_open_mesh below)."""
    (tmp_path / "open.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    result = subprocess.run([sys.executable, "-m", "nmr_lite.cli", "refine", str(tmp_path / "open.obj"), "-o",
                             str(tmp_path / "x.obj"), "--checkpoint", "nmr-mix"], capture_output=True, text=True)
    assert result.returncode == 1
    assert "open.obj" in result.stderr and "boundary edges" in result.stderr and "Traceback" not in result.stderr


def test_default_model_refines_and_a_missing_checkpoint_is_named(tmp_path, capsys):
    box = trimesh.creation.box()
    save_mesh(tmp_path / "box.obj", box.vertices, box.faces)
    assert main(["refine", str(tmp_path / "box.obj"), "-o", str(tmp_path / "o.obj"), "--levels", "2"]) == 0  # nmr-real
    assert len(load_mesh(tmp_path / "o.obj")[1]) == 12 * 16
    code = main(["refine", str(tmp_path / "box.obj"), "-o", str(tmp_path / "o2.obj"), "--checkpoint", str(tmp_path / "none.pt")])
    err = capsys.readouterr().err
    assert code == 1 and "none.pt: no such checkpoint file" in err and "nmr-fish" in err


def test_refine_never_overwrites_an_earlier_result_unasked(tmp_path, capsys):
    box = trimesh.creation.box()
    save_mesh(tmp_path / "box.obj", box.vertices, box.faces)
    args = ["refine", str(tmp_path / "box.obj"), "-o", str(tmp_path / "o.obj"), "--levels", "1", "--method", "loop"]
    assert main(args) == 0
    (tmp_path / "o.obj").write_text("my earlier result\n")
    assert main(args) == 1 and "o.obj: already exists; pass --overwrite" in capsys.readouterr().err
    assert (tmp_path / "o.obj").read_text() == "my earlier result\n"  # untouched
    assert main(args + ["--all-levels"]) == 1  # o_L1.obj is new, but o.obj is not
    assert not (tmp_path / "o_L1.obj").exists()
    assert main(args + ["--overwrite"]) == 0 and len(load_mesh(tmp_path / "o.obj")[1]) == 48


@pytest.mark.parametrize("method", sorted(SCHEMES))
def test_cli_refines_an_open_mesh(tmp_path, capsys, method):
    V, F = half_sphere()
    save_mesh(tmp_path / "cap.obj", V, F)
    out = tmp_path / "cap_out.obj"
    assert main(["refine", str(tmp_path / "cap.obj"), "-o", str(out), "--levels", "2", "--method", method]) == 0
    assert f"({method})" in capsys.readouterr().out
    V2, F2 = load_mesh(out, validate=False)
    validate_mesh(V2, F2, "cap_out.obj", allow_boundary=True)
    assert np.array_equal(V2, subdivide(V, F, 2, method)[-1][0]) and len(boundary_loops(F2)) == 1


def test_every_flag_of_every_sub_command_has_a_help_line_that_shows_its_default():
    parser = build_parser()
    (commands,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    assert set(commands.choices) == {"refine", "train", "eval", "make-data", "ablations"}
    for name, sub in commands.choices.items():
        formatter = sub._get_formatter()
        for action in sub._actions:
            if not action.option_strings or action.dest == "help":
                continue
            text = formatter._get_help_string(action)
            assert action.help, f"{name} {action.option_strings[-1]}: no help line"
            assert action.required or "default" in text, f"{name} {action.option_strings[-1]}: no default in {text!r}"
        assert "(default )" not in sub.format_help() and "(default: )" not in sub.format_help()


def test_refine_names_the_input_kind_of_its_model_and_input_picks_the_model(tmp_path, capsys):
    box = trimesh.creation.box()
    save_mesh(tmp_path / "box.obj", box.vertices, box.faces)
    args = ["refine", str(tmp_path / "box.obj"), "-o", str(tmp_path / "o.obj"), "--levels", "1", "--overwrite"]
    assert main(args) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("note: nmr-real is for decimated inputs (vertices off the surface")
    assert "; --input sampled picks nmr-open, for inputs with vertices on the fine surface; --input subset picks " \
           "nmr-subset, for inputs with vertices a subset of the fine mesh's, where they were" in out[0]
    assert "(nmr-real, for decimated inputs, rules: " in out[1]
    assert main(args + ["--input", "sampled"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("level 1: 48 faces") and "(nmr-open, for sampled inputs, rules: " in out[0]
    assert main(args + ["--input", "subset"]) == 0
    assert "(nmr-subset, for subset inputs, rules: " in capsys.readouterr().out.splitlines()[0]
    assert main(args + ["--checkpoint", "nmr-fish"]) == 0 and "(nmr-fish, for sampled inputs" in capsys.readouterr().out
    with pytest.raises(SystemExit):  # one or the other
        build_parser().parse_args(args + ["--input", "sampled", "--checkpoint", "nmr-fish"])


@pytest.mark.parametrize("flags, named", [(["--checkpoint", "nmr-real"], "--checkpoint applies"),
                                          (["--input", "sampled"], "--input applies"),
                                          (["--rules", "none", "--checkpoint", "nmr-fish"], "--checkpoint and --rules apply")])
def test_network_flags_with_a_scheme_are_refused_as_the_api_refuses_them(tmp_path, capsys, flags, named):
    box = trimesh.creation.box()
    save_mesh(tmp_path / "box.obj", box.vertices, box.faces)
    args = ["refine", str(tmp_path / "box.obj"), "-o", str(tmp_path / "o.obj"), "--method", "loop", *flags]
    assert main(args) == 1
    assert capsys.readouterr().err == f"nmr-lite: error: {named} to --method nmr (a network), not to loop\n"
    assert not (tmp_path / "o.obj").exists()


def test_a_quad_mesh_refines_triangulated_with_one_note(tmp_path, capsys):
    V = [[x, y, 0.0] for y in range(3) for x in range(3)]  # a 2 x 2 grid of quads, open
    quads = [[i + j * 3, i + 1 + j * 3, i + 4 + j * 3, i + 3 + j * 3] for j in range(2) for i in range(2)]
    (tmp_path / "quads.obj").write_text("".join(f"v {x} {y} {z}\n" for x, y, z in V)
                                        + "".join("f " + " ".join(str(c + 1) for c in q) + "\n" for q in quads))
    assert main(["refine", str(tmp_path / "quads.obj"), "-o", str(tmp_path / "o.obj"), "--levels", "1"]) == 0
    out = capsys.readouterr().out.splitlines()
    notes = [line for line in out if line.startswith("note: ") and "quads.obj" in line]
    assert notes == [f"note: {tmp_path / 'quads.obj'}: 4 of 4 faces had more than 3 corners: fanned into 8 triangles"]
    assert len(load_mesh(tmp_path / "o.obj")[1]) == 32


NON_MANIFOLD = (np.array([[0.0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -1, 0.2], [0.5, 0, 1]]),
                np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]]))  # three faces on the edge (0, 1)


def test_a_non_manifold_mesh_refines_with_midpoint_and_the_others_give_their_reason(tmp_path, capsys):
    save_mesh(tmp_path / "fins.obj", *NON_MANIFOLD)
    args = ["refine", str(tmp_path / "fins.obj"), "-o", str(tmp_path / "o.obj"), "--levels", "2"]
    assert main(args + ["--method", "midpoint"]) == 0
    V2, F2 = load_mesh(tmp_path / "o.obj", validate=False)
    assert np.array_equal(V2, subdivide(*NON_MANIFOLD, 2, "midpoint")[-1][0]) and len(F2) == 48
    capsys.readouterr()
    for method, reason in (("loop", "loop's stencils"), ("nmr", "nmr-real's half-flaps")):
        assert main(args + ["--method", method, "--overwrite"]) == 1
        err = capsys.readouterr().err
        assert "fins.obj: 1 non-manifold edges" in err and reason in err and "method='midpoint'" in err, err
    assert main(args + ["--method", "midpoint", "--overwrite", "--budget", "30"]) == 1
    assert "red-green refinement (where=) needs every edge" in capsys.readouterr().err


def test_a_budget_with_no_room_writes_the_input_with_a_note(tmp_path, capsys):
    box = trimesh.creation.box()
    save_mesh(tmp_path / "box.obj", box.vertices, box.faces)
    assert main(["refine", str(tmp_path / "box.obj"), "-o", str(tmp_path / "o.obj"), "--levels", "2",
                 "--method", "loop", "--budget", "12"]) == 0
    out = capsys.readouterr().out
    assert "note: " in out and "a budget of 12 faces is at most the input's 12: every level is the input as it is" in out
    assert len(load_mesh(tmp_path / "o.obj")[1]) == 12
