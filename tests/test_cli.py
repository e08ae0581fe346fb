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
    assert main(["refine", str(tmp_path / "box.obj"), "-o", str(tmp_path / "o.obj"), "--levels", "2"]) == 0  # nmr-open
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
