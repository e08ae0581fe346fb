"""Every way a user was once given a wrong result with exit status 0, or a raw traceback: one test each.

Each test reproduces a case that used to fail and asserts the behaviour now:
a correct result to the precision the input had, or a clear, named refusal,
with nothing half-written and nothing earlier lost.
"""

import errno
import os
import pickle
import re
import signal
import socket
import stat
import subprocess
import sys
import textwrap
import threading
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh

from nmr_lite import cli, refine
from nmr_lite.evaluation import benchmark
from nmr_lite.api import iter_refine
from nmr_lite.checkpoints.files import CheckpointError
from nmr_lite.checkpoints.format import load_checkpoint, save_checkpoint
from nmr_lite.cli import main
from nmr_lite.arguments import ArgumentError
from nmr_lite.data.datasets import make_data_small
from nmr_lite.data.pairs import load_pair, make_training_set
from nmr_lite.evaluation.benchmark import run_benchmark
from nmr_lite.evaluation.metrics import evaluate
from nmr_lite.data.real_meshes import SPLIT_COLUMNS
from nmr_lite.nmr.descriptor import local_frames, local_frames_explicit
from nmr_lite.mesh.checks import (
    boundary_loops,
    check_refinement_size,
    MeshError,
    Note,
    RefinementError,
    validate_mesh,
)
from nmr_lite.mesh.files import WriteError, stale_temporaries
from nmr_lite.mesh.io import load_mesh, save_mesh
from nmr_lite.nmr.model import NMR
from nmr_lite.baselines.subdivision import subdivide
from nmr_lite.training.config import TrainConfig
from nmr_lite.training.train import TrainingError, train
from tests.fixtures import write_set  # the small ellipsoid pairs of the training tests

ICO = trimesh.creation.icosphere(2)
ICO_1 = trimesh.creation.icosphere(1)
V_ICO, F_ICO = np.asarray(ICO.vertices), np.asarray(ICO.faces)
PILLOW = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2], [0, 2, 1]])


def write(path, V=V_ICO, F=F_ICO):
    save_mesh(path, V, F)
    return str(path)


# ---------------------------------------------------------------- precision


@pytest.mark.parametrize("model", ["nmr-fish", "ns-fish"])
def test_a_mesh_far_from_the_origin_refines_like_at_the_origin(model):
    at_origin = refine(V_ICO, F_ICO, 2, model=model)[-1][0]
    for offset in (1e5, 1e6, 1e8):
        moved = refine(V_ICO + offset, F_ICO, 2, model=model)[-1][0]
        assert np.isfinite(moved).all()
        assert np.abs(moved - offset - at_origin).max() / 2 < 1e-5  # extent 2


def test_a_ten_metre_mesh_in_world_coordinates_keeps_its_place():
    V = V_ICO * 5 + [4.5e5, 5.2e6, 100]
    fine = refine(V, F_ICO, 1)[-1][0]
    at_origin = refine(V_ICO * 5, F_ICO, 1)[-1][0]
    assert np.abs(fine - [4.5e5, 5.2e6, 100] - at_origin).max() < 1e-4  # sub-millimetre on a 10 m mesh 5,000 km away


@pytest.mark.parametrize("scale", [1e-12, 1e-6, 1e6, 1e12])
def test_tiny_and_huge_meshes_refine_alike(scale):
    at_one = refine(V_ICO, F_ICO, 2)[-1][0]
    scaled = refine(V_ICO * scale, F_ICO, 2)[-1][0]
    assert np.abs(scaled / scale - at_one).max() / 2 < 1e-5


def test_a_shifted_mesh_is_not_called_zero_extent(tmp_path):
    path = write(tmp_path / "far.obj", V_ICO * 1e-3 + 1e6)
    assert main(["refine", path, "-o", str(tmp_path / "o.obj"), "--levels", "1"]) == 0


# ---------------------------------------------------------------- no NaN


@pytest.mark.parametrize("model", ["nmr-fish", "ns-fish"])
def test_the_closed_pillow_refines_to_finite_positions(model):
    for Vl, Fl in refine(*PILLOW, 3, model=model):
        assert np.isfinite(Vl).all()


def test_neural_subdivision_on_the_folded_gear_stays_finite():
    V, F = load_mesh(os.path.join(os.path.dirname(__file__), "..", "data_small", "test", "gear_coarse.ply"))
    for Vl, _ in refine(V, F, 3, model="ns-fish"):
        assert np.isfinite(Vl).all()


def test_frames_of_folded_flat_and_empty_flaps_are_defined_in_both_twins():
    P = np.array([[0.0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, 1, 1e-9],  # 0-1 with a flap folded onto itself
                  [2, 0, 0], [3, 0, 0]])  # 4-5: a zero-length, zero-area flap beside
    flaps = np.array([[[0, 1, 2, 3]], [[0, 1, 2, 2]], [[4, 4, 4, 4]], [[0, 1, 0, 1]]])
    R, s = local_frames(torch.tensor(P), flaps)
    R2, s2 = local_frames_explicit(P, flaps)
    assert torch.isfinite(R).all() and np.allclose(R.numpy(), R2) and np.allclose(s.numpy(), s2)
    assert np.allclose(R.numpy() @ R.numpy().transpose(0, 2, 1), np.eye(3), atol=1e-9)  # still rotations
    assert np.allclose(R[0, 2].numpy(), [0, 0, 1])  # folded: the normal of face (i, j, k)


def test_a_non_finite_level_is_an_error_never_a_result(monkeypatch):
    model = load_checkpoint("nmr-fish", rules="none")  # the network's own level step, patched
    monkeypatch.setattr(model, "refine_level", lambda P, F, level, chunk=None: torch.full(
        (level.n_coarse + len(level.edges), 3), float("nan")))
    with pytest.raises(RefinementError, match=r"mine\.obj: level 1: 642 of 642 vertices are not finite"):
        refine(V_ICO, F_ICO, 2, model=model, name="mine.obj")


# ---------------------------------------------------------------- output


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".off"])
@pytest.mark.parametrize("scale", [1e-30, 1e-8, 1.0, 1e30])
def test_files_keep_every_digit(tmp_path, suffix, scale):
    V = np.random.default_rng(0).normal(size=(len(V_ICO), 3)) * scale
    save_mesh(tmp_path / f"m{suffix}", V, F_ICO)
    V2, F2 = load_mesh(tmp_path / f"m{suffix}", validate=False)
    assert np.array_equal(V2, V) and np.array_equal(F2, F_ICO)


def test_an_interrupted_write_leaves_the_old_file_and_the_next_write_removes_its_remains(tmp_path):
    old = write(tmp_path / "out.obj")
    before = open(old, "rb").read()
    script = textwrap.dedent(f"""
        import os, signal, numpy as np
        from nmr_lite.mesh import io as mesh_io
        def die(fd):
            os.kill(os.getpid(), signal.SIGKILL)  # killed mid-write, before the rename
        mesh_io.os.fsync = die
        mesh_io.save_mesh({old!r}, np.random.rand(2000, 3), np.zeros((1, 3), int))
    """)
    result = subprocess.run([sys.executable, "-c", script], capture_output=True)
    assert result.returncode == -signal.SIGKILL
    assert open(old, "rb").read() == before  # the old file, whole
    leftovers = [p for p in tmp_path.iterdir() if p.name != "out.obj"]
    assert len(leftovers) == 1 and leftovers[0].name.startswith(".out.obj.")  # a hidden temporary file
    assert stale_temporaries(old) == leftovers  # its process has ended: known to be stale
    running = tmp_path / f".out.obj.{os.getpid()}@{socket.gethostname()}.00000000.tmp"
    running.write_bytes(b"being written")  # a write of a process that still runs
    write(tmp_path / "out.obj")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([running.name, "out.obj"])  # stale one removed


def test_an_unknown_output_suffix_is_refused_before_any_work(tmp_path, capsys):
    path = write(tmp_path / "in.obj")
    assert main(["refine", path, "-o", str(tmp_path / "out.xyz")]) == 1
    assert "unsupported output format '.xyz'" in capsys.readouterr().err
    assert not (tmp_path / "out.xyz").exists()


def test_writing_over_the_input_is_refused(tmp_path, capsys):
    path = write(tmp_path / "in.obj")
    before = open(path, "rb").read()
    assert main(["refine", path, "-o", path, "--method", "loop"]) == 1
    assert "is also the input" in capsys.readouterr().err and open(path, "rb").read() == before


def test_the_output_folder_is_not_made_when_the_arguments_are_wrong(tmp_path):
    path = write(tmp_path / "in.obj")
    assert main(["refine", path, "-o", str(tmp_path / "new" / "o.obj"), "--checkpoint", "nope.pt"]) == 1
    assert not (tmp_path / "new").exists()


# ---------------------------------------------------------------- size before work


def test_too_many_levels_are_refused_with_the_numbers(tmp_path, capsys):
    path = write(tmp_path / "in.obj", *[np.asarray(a) for a in (trimesh.creation.icosphere(3).vertices,
                                                              trimesh.creation.icosphere(3).faces)])
    assert main(["refine", path, "-o", str(tmp_path / "o.obj"), "--levels", "9"]) == 1
    err = capsys.readouterr().err
    assert "level 9 has 335,544,320 faces" in err and "GiB is available" in err and "largest level that fits" in err
    with pytest.raises(RefinementError, match="--force"):
        check_refinement_size(1280, 9, "scheme")
    check_refinement_size(1280, 9, "scheme", force=True)  # the user's call


@pytest.mark.parametrize("levels", [32, 100_000, 10**20])
def test_levels_past_any_index_are_refused_at_once_even_with_force(levels, tmp_path, capsys):
    start = time.process_time()
    for force in (False, True):
        with pytest.raises(RefinementError, match=rf"level {levels} would have more than 2\^62 faces.*is 25$"):
            check_refinement_size(1280, levels, force=force, name="ico.obj")
    path = tmp_path / "ico.obj"
    trimesh.creation.icosphere(3).export(path)
    assert main(["refine", str(path), "-o", str(tmp_path / "out.obj"), "--levels", str(levels), "--force"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "more than 2^62 faces" in err[0] and not (tmp_path / "out.obj").exists()
    assert time.process_time() - start < 2


def test_each_level_time_is_taken_around_that_level_s_work(tmp_path, capsys, monkeypatch):
    """A fake clock that only work advances: reading the mesh 100 s, level l 4**l s, writing a file 1000 s.

    Each printed time is exactly its own level's: taken around that level's
    work, not from the start of the command, and without the reading before
    or the files written between levels (``--all-levels``).
    """
    now = [0.0]
    real_load_mesh, real_iter_refine, real_save_mesh = cli.load_mesh, cli.iter_refine, cli.save_mesh

    def costs(seconds, function):
        def timed(*args, **kwargs):
            now[0] += seconds
            return function(*args, **kwargs)
        return timed

    def levels(*args, **kwargs):
        for l, level in enumerate(real_iter_refine(*args, **kwargs), 1):
            now[0] += 4.0**l
            yield level

    monkeypatch.setattr(cli, "clock", lambda: now[0])
    monkeypatch.setattr(cli, "load_mesh", costs(100.0, real_load_mesh))
    monkeypatch.setattr(cli, "iter_refine", levels)
    monkeypatch.setattr(cli, "save_mesh", costs(1000.0, real_save_mesh))
    path = write(tmp_path / "in.obj")
    assert main(["refine", path, "-o", str(tmp_path / "o.obj"), "--levels", "3", "--method", "midpoint",
                 "--all-levels"]) == 0
    lines = capsys.readouterr().out.splitlines()[:3]
    assert [line.split(", ")[2] for line in lines] == ["4.000 s (midpoint)", "16.000 s (midpoint)", "64.000 s (midpoint)"]
    assert now[0] == 100 + 4 + 16 + 64 + 4 * 1000  # every level and every file went through the fake costs


def test_out_of_memory_names_the_level(monkeypatch):
    model = load_checkpoint("nmr-fish")

    def oom(*args):
        raise RuntimeError("[enforce fail at alloc_cpu.cpp] DefaultCPUAllocator: not enough memory")
    monkeypatch.setattr(model, "refine_level", oom)
    with pytest.raises(RefinementError, match=r"m\.obj: out of memory at level 1 \(1,280 faces\)"):
        refine(V_ICO, F_ICO, 1, model=model, name="m.obj")


# ---------------------------------------------------------------- named errors


def test_levels_below_one_are_refused_for_every_method(tmp_path, capsys):
    path = write(tmp_path / "in.obj")
    for method in ("nmr", "midpoint", "loop", "butterfly", "modified-butterfly"):
        assert main(["refine", path, "-o", str(tmp_path / "o.obj"), "--levels", "0", "--method", method]) == 1
        assert "--levels must be at least 1" in capsys.readouterr().err


@pytest.mark.parametrize("content, message", [
    (b"", "empty file"),
    (os.urandom(4096), "cannot be read as a checkpoint"),
    (b"PK\x03\x04" + b"\x00" * 100, "cannot be read as a checkpoint"),
])
def test_unreadable_checkpoints_are_one_named_error(tmp_path, capsys, content, message):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(content)
    with pytest.raises(CheckpointError, match=message) as info:
        load_checkpoint(bad)
    assert str(bad) in str(info.value) and "weights_only=False" not in str(info.value)
    assert main(["refine", write(tmp_path / "in.obj"), "-o", str(tmp_path / "o.obj"), "--checkpoint", str(bad)]) == 1
    assert message in capsys.readouterr().err


def test_truncated_and_mismatched_checkpoints_are_named(tmp_path):
    good = tmp_path / "good.pt"
    save_checkpoint(good, NMR())
    (tmp_path / "cut.pt").write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(CheckpointError, match=r"cut\.pt: cannot be read"):
        load_checkpoint(tmp_path / "cut.pt")
    ckpt = torch.load(good, weights_only=True)
    ckpt["config"]["channels"] = 32
    torch.save(ckpt, tmp_path / "mismatch.pt")
    with pytest.raises(CheckpointError, match="do not fit the NMR network"):
        load_checkpoint(tmp_path / "mismatch.pt")
    torch.save({"format": "nmr_lite", "architecture": "Transformer"}, tmp_path / "foreign.pt")
    with pytest.raises(CheckpointError, match="unknown architecture 'Transformer'"):
        load_checkpoint(tmp_path / "foreign.pt")


OPEN_CAP = np.asarray(ICO.vertices), ICO.faces[ICO.vertices[ICO.faces].mean(axis=1)[:, 2] > -0.3]  # a cut sphere


@pytest.mark.parametrize("model", ["nmr-mix", "nmr-fish", "ns-fish"])
def test_the_closed_networks_refuse_open_meshes_and_the_schemes_refine_them(tmp_path, capsys, model):
    used, F = np.unique(OPEN_CAP[1], return_inverse=True)
    V, F = OPEN_CAP[0][used], F.reshape(-1, 3)
    with pytest.raises(MeshError, match=r"cap.obj: \d+ boundary edges \(first: vertices \[\d+, \d+\], 0-based\); the mesh is not closed\. "
                                        rf"{model} was trained on closed meshes\. Repair it first, for example with "
                                        r"fTetWild .*, or refine it as it is with a classic scheme"):
        refine(V, F, 1, model=model, name="cap.obj")
    assert len(refine(V, F, 1, method="loop")[0][1]) == 4 * len(F)
    path = write(tmp_path / "cap.obj", V, F)
    args = ["refine", path, "-o", str(tmp_path / "o.obj"), "--checkpoint", model]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert err.startswith("nmr-lite: error: ") and "cap.obj" in err and "the mesh is not closed" in err and "ManifoldPlus" in err
    assert not (tmp_path / "o.obj").exists()
    assert main(args[:-2] + ["--method", "butterfly"]) == 0 and (tmp_path / "o.obj").is_file()  # less --checkpoint


def test_the_default_model_refines_open_meshes(tmp_path, capsys):
    used, F = np.unique(OPEN_CAP[1], return_inverse=True)
    V, F = OPEN_CAP[0][used], F.reshape(-1, 3)
    path = write(tmp_path / "cap.obj", V, F)
    assert main(["refine", path, "-o", str(tmp_path / "o.obj"), "--levels", "2"]) == 0  # nmr-open
    assert "wrote" in capsys.readouterr().out
    V2, F2 = load_mesh(tmp_path / "o.obj", validate=False)
    validate_mesh(V2, F2, "o.obj", allow_boundary=True)
    assert len(F2) == 16 * len(F) and len(boundary_loops(F2)) == len(boundary_loops(F)) == 1
    assert np.abs(V2[: len(V)] - V).max() < 1e-12  # the old vertices, rim included, stay where they were


def test_cuda_is_checked_only_where_a_network_runs(tmp_path, capsys):
    path = write(tmp_path / "in.obj")
    assert main(["refine", path, "-o", str(tmp_path / "o.obj"), "--method", "loop", "--device", "cuda"]) == 0
    if not torch.cuda.is_available():
        assert main(["refine", path, "-o", str(tmp_path / "o2.obj"), "--device", "cuda"]) == 1
        assert "torch sees no GPU" in capsys.readouterr().err


# ---------------------------------------------------------------- no silent repairs


@pytest.mark.parametrize("text, message", [
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 0 1 2\n", "face index 0; OBJ indices start at 1"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n", "face corner 'x' is not an integer"),
    ("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\nf 1 2\n", "a face needs 3 corners, got 2"),
    ("v 0 0\n", "a vertex needs 3 numbers"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999\n", "face index 99999999999999999999 is out of range"),
])
def test_bad_obj_records_are_refused_with_their_line(tmp_path, text, message):
    (tmp_path / "m.obj").write_text(text)
    with pytest.raises(MeshError, match=f"m.obj:[0-9]+: {message}".replace("(", r"\(").replace(")", r"\)")):
        load_mesh(tmp_path / "m.obj")


def test_obj_comments_and_texture_indices_are_read(tmp_path):
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in V_ICO.tolist()] + [f"vt 0.{i} 0.5" for i in range(3)]
    lines += [f"f {a + 1}/{1 + a % 3}/1 {b + 1}/{1 + b % 3} {c + 1}//1 # face" for a, b, c in F_ICO.tolist()]
    (tmp_path / "m.obj").write_text("# a comment\n" + "\n".join(lines) + "\n")
    V, F = load_mesh(tmp_path / "m.obj")
    assert np.array_equal(V, V_ICO) and np.array_equal(F, F_ICO)


def test_ply_quads_are_fanned_with_a_note(tmp_path):
    box = trimesh.creation.box()
    quads = np.array([[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]])
    header = "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\n" \
             "element face 6\nproperty list uchar int vertex_indices\nend_header\n"
    body = "\n".join(" ".join(map(str, v)) for v in box.vertices) + "\n"
    body += "\n".join("4 " + " ".join(map(str, q)) for q in quads) + "\n"
    (tmp_path / "q.ply").write_text(header + body)
    with pytest.warns(Note, match="q.ply: 6 of 6 faces had more than 3 corners: fanned into 12 triangles"):
        V, F = load_mesh(tmp_path / "q.ply")
    assert F.tolist() == [[q[0], q[j], q[j + 1]] for q in quads.tolist() for j in (1, 2)]
    with pytest.raises(MeshError, match=r"q.ply:face 0: non-triangle face \(4 corners\)"):
        load_mesh(tmp_path / "q.ply", triangulate=False)


def test_fractional_face_indices_are_refused_not_truncated():
    with pytest.raises(MeshError, match="face indices must be whole numbers; face 0"):
        refine(V_ICO, F_ICO.astype(float) + 0.5, 1)
    (V1, F1), = refine(V_ICO, F_ICO.astype(float), 1)  # whole numbers in a float array are fine
    assert len(F1) == 4 * len(F_ICO)


# ---------------------------------------------------------------- no lost work


def test_make_data_refuses_a_folder_with_earlier_pairs(tmp_path):
    box = trimesh.creation.icosphere(3)
    kwargs = dict(n_pairs=1, n_faces=200, levels=1, progress=False)
    make_training_set((box.vertices, box.faces), tmp_path, prefix="old", **kwargs)
    with pytest.raises(WriteError, match=r"already holds 1 file\(s\) this would replace \(old_000\.npz\)"):
        make_training_set((box.vertices, box.faces), tmp_path, prefix="new", **kwargs)
    make_training_set((box.vertices, box.faces), tmp_path, prefix="new", overwrite=True, **kwargs)
    assert sorted(p.name for p in tmp_path.glob("*.npz")) == ["new_000.npz"]  # no stale pair left mixed in


def test_train_refuses_an_existing_run_and_names_a_corrupt_resume(tmp_path, capsys):

    data = write_set(tmp_path / "train", 2)
    run = tmp_path / "run"
    args = ["train", str(data), "-o", str(run), "--epochs", "1", "--levels", "1", "--step", "1"]
    assert main(args) == 0
    best = (run / "best.pt").read_bytes()
    assert main(args) == 1
    assert "already holds a training run" in capsys.readouterr().err and (run / "best.pt").read_bytes() == best
    (run / "resume.pt").write_bytes(os.urandom(1000))
    assert main(args + ["--resume", "--epochs", "2"]) == 1
    assert "resume.pt: cannot be read as a checkpoint" in capsys.readouterr().err
    assert main(args + ["--overwrite"]) == 0


# ---------------------------------------------------------------- honest labels


def test_the_cli_names_the_model_it_ran(tmp_path, capsys):
    path = write(tmp_path / "in.obj")
    assert main(["refine", path, "-o", str(tmp_path / "o.obj"), "--levels", "1", "--checkpoint", "ns-fish"]) == 0
    assert "(ns-fish, for sampled inputs, rules: flat-rings)" in capsys.readouterr().out
    save_checkpoint(tmp_path / "mine.pt", NMR())
    assert main(["refine", path, "-o", str(tmp_path / "o.obj"), "--levels", "1", "--checkpoint",
                 str(tmp_path / "mine.pt"), "--overwrite"]) == 0
    assert f"({tmp_path / 'mine.pt'}, rules: none (as published))" in capsys.readouterr().out


def test_classic_schemes_stay_in_float64_far_away():
    at_origin = subdivide(V_ICO, F_ICO, 2, "loop")[-1][0]
    far = subdivide(V_ICO + 1e8, F_ICO, 2, "loop")[-1][0]
    assert np.abs(far - 1e8 - at_origin).max() < 1e-7
    assert list(iter_refine(V_ICO, F_ICO, 1))[0][1].shape == (1280, 3)


# ---------------------------------------------------------------- every field of a file checked


@pytest.mark.parametrize("change, message", [
    ({"architecture": ["NMR"]}, "field 'architecture' must be a string, holds list"),
    ({"config": [64]}, "field 'config' must be a dict, holds list"),
    ({"config": {1: 64}}, "field 'config' must map setting names"),
    ({"state_dict": "weights"}, "field 'state_dict' must be a dict, holds str"),
    ({"state_dict": {"w": [1.0]}}, "state_dict must map parameter names to tensors; 'w' holds list"),
    ({"metadata": "trained"}, "field 'metadata' must be a dict, holds str"),
    ({"config": {"channels": "64"}}, "the weights do not fit the NMR network"),
])
def test_every_field_of_a_checkpoint_is_checked(tmp_path, change, message):
    ckpt = {"format": "nmr_lite", "architecture": "NMR", "config": NMR().config, "state_dict": NMR().state_dict(),
            "metadata": {}, **change}
    torch.save(ckpt, tmp_path / "m.pt")
    with pytest.raises(CheckpointError, match=message) as info:
        load_checkpoint(tmp_path / "m.pt")
    assert str(tmp_path / "m.pt") in str(info.value)


def test_an_authors_state_dict_of_other_values_is_named(tmp_path):
    torch.save({"edge_feature_embedding.layerIn.weight": "w"}, tmp_path / "a.dat")
    with pytest.raises(CheckpointError, match=r"a\.dat: the authors' state_dict must map parameter names to tensors"):
        load_checkpoint(tmp_path / "a.dat")


@pytest.fixture
def trained_run(tmp_path):
    data = write_set(tmp_path / "train", 2)
    run = tmp_path / "run"
    args = ["train", str(data), "-o", str(run), "--epochs", "1", "--levels", "1", "--step", "1"]
    assert main(args) == 0
    return run, args


@pytest.mark.parametrize("change, message", [
    ({"train_config": ["lr", 0.002]}, "field 'train_config' must be a dict, holds list"),
    ({"epochs_done": "1"}, "field 'epochs_done' must be an integer, holds str"),
    ({"epochs_done": True}, "field 'epochs_done' must be an integer, holds bool"),
    ({"data": "data_small"}, "field 'data' must be a dict of data fingerprints, holds str"),
    ({"data": {"train": None, "val": None}}, r"field 'data' \('train'\) \(it holds a NoneType"),
    ({"data": {"train": {"sha256": 5, "files": 1, "path": "x"}, "val": None}}, "field 'sha256' must be a string"),
    ({"history": {"epoch": 1}}, "field 'history' must be a list of epochs, holds dict"),
    ({"history": []}, r"'epochs_done' \(1\), 'best_epoch' \(1\) and 'history' \(0 rows\) do not describe one run"),
    ({"best_loss": "low"}, "field 'best_loss' must be a number, holds str"),
    ({"model": {"w": "x"}}, "field 'model' must map parameter names to tensors"),
    ({"optimizer": {"state": {}, "param_groups": "all"}}, "its state does not fit this run"),
    ({"scheduler": {"step_size": "1"}}, r"its state does not fit this run \(scheduler field 'step_size' holds str\)"),
    ({"train_config": {"lr": 0.002, "levels": 1, "step": 1}}, "run was trained with"),
])
def test_every_field_of_a_resume_file_is_checked(trained_run, capsys, change, message):
    run, args = trained_run
    state = torch.load(run / "resume.pt", weights_only=True)
    torch.save({**state, **change}, run / "resume.pt")
    assert main(args + ["--resume", "--epochs", "2"]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"nmr-lite: error: {run / 'resume.pt'}") and err.count("\n") == 1, err
    assert re.search(message, err), err


# ---------------------------------------------------------------- eval's folder, before the work


def test_eval_refuses_a_folder_with_an_earlier_evaluation_before_any_work(tmp_path, capsys, monkeypatch):
    bench = tmp_path / "bench"
    write(bench / "ball_coarse.obj", *[np.asarray(a) for a in (ICO_1.vertices, ICO_1.faces)])
    write(bench / "ball_gt.obj")
    args = ["eval", str(bench), "--methods", "loop", "--levels", "1", "-o", str(tmp_path / "ev"), "--samples", "200"]
    assert main(args) == 0
    table = (tmp_path / "ev" / "table_L1.md").read_bytes()
    monkeypatch.setattr(benchmark, "refine_timed", lambda *a, **k: pytest.fail("the benchmark ran before the check"))
    assert main(args) == 1
    err = capsys.readouterr().err
    assert "ev: already holds 4 file(s) this would replace (p2f_psnr_L1.png, per_mesh.csv, table_L1.csv, table_L1.md)" \
           in err and "--overwrite" in err
    assert (tmp_path / "ev" / "table_L1.md").read_bytes() == table
    monkeypatch.undo()
    assert main(args + ["--overwrite", "--methods", "midpoint"]) == 0
    assert "| midpoint |" in (tmp_path / "ev" / "table_L1.md").read_text()


# ---------------------------------------------------------------- Ctrl-C


def _wait_for(condition, timeout=120):
    """Poll ``condition()`` until it is true (a test of a moment, not of a time)."""
    end = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < end, "the moment never came"
        time.sleep(0.01)


def _start(args, **kwargs):
    """A child process that takes SIGINT as a terminal's Ctrl-C (a background test run would ignore it)."""
    return subprocess.Popen(args, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL), text=True,
                            env={**os.environ, "PYTHONPATH": os.path.dirname(os.path.dirname(__file__))}, **kwargs)


def _loading_torch(pid):
    with open(f"/proc/{pid}/maps") as fh:
        return "libtorch" in fh.read()


@pytest.mark.parametrize("moment", ["while the package loads", "during the work"])
def test_ctrl_c_at_any_moment_gives_one_line_and_status_130(tmp_path, moment):
    big = trimesh.creation.icosphere(5)
    path = write(tmp_path / "in.obj", big.vertices, big.faces)
    process = _start([sys.executable, "-m", "nmr_lite_cli", "refine", path, "-o", str(tmp_path / "o.obj"),
                      "--levels", "3", "--input", "decimated"], stderr=subprocess.PIPE, stdout=subprocess.PIPE)
    if moment == "while the package loads":
        _wait_for(lambda: _loading_torch(process.pid))  # torch is imported after the launcher's handler
    else:
        assert process.stdout.readline().startswith("level 1: ")  # levels 2 and 3 still to come
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    assert err.count("\n") == 1 and err.startswith("nmr-lite: interrupted") and "Traceback" not in err, err
    assert not (tmp_path / "o.obj").exists()


def _children(pid):
    """The ids of a process's children, from /proc."""
    found = []
    for stat_file in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat_file.read_text().rsplit(")", 1)[1].split()
        except OSError:  # the process ended meanwhile
            continue
        if int(fields[1]) == pid:  # field 4 of stat: the parent's id
            found.append(int(stat_file.parent.name))
    return found


def _ignores_sigint(pid):
    with open(f"/proc/{pid}/status") as fh:
        ignored = next(int(line.split()[1], 16) for line in fh if line.startswith("SigIgn:"))
    return bool(ignored & 1 << (signal.SIGINT - 1))


def test_ctrl_c_stops_the_worker_processes_without_their_tracebacks(tmp_path):
    """``nmr-lite make-data --workers 2`` interrupted while both workers decimate: one line, status 130, at once."""
    folder = tmp_path / "meshes"
    folder.mkdir()
    big = trimesh.creation.icosphere(5)  # 20,480 faces: each decimation to 100 takes longer than the test waits
    write(folder / "ball.off", big.vertices, big.faces)
    (tmp_path / "split.csv").write_text(",".join(SPLIT_COLUMNS) + f"\nball.off,ball,train,{len(big.faces)},0,\n")
    process = _start([sys.executable, "-m", "nmr_lite_cli", "make-data", str(tmp_path / "out"), "--source", str(folder),
                      "--split", str(tmp_path / "split.csv"), "--only", "real_pairs", "--faces", "100", "--pairs", "4",
                      "--levels", "1", "--workers", "2"], stderr=subprocess.PIPE, start_new_session=True)
    _wait_for(lambda: len(_children(process.pid)) == 2 and all(map(_ignores_sigint, _children(process.pid))))
    os.killpg(process.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
    start = time.monotonic()
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130 and time.monotonic() - start < 30, err  # not after the decimations
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert err.rstrip().splitlines()[-1].startswith("nmr-lite: interrupted"), err
    assert not list((tmp_path / "out" / "real_train").glob("*.npz"))


# ---------------------------------------------------------------- writes as users expect


@pytest.mark.parametrize("F, message", [
    ([[0, 1, 5]], r"face 0 has vertex index out of range 0\.\.2: \[0, 1, 5\]"),
    ([[0, 1, -1]], r"face 0 has vertex index out of range 0\.\.2: \[0, 1, -1\]"),
    ([[0, 1, 2.0]], "face indices must be integers"),
])
def test_save_mesh_refuses_what_load_mesh_would_refuse(tmp_path, F, message):
    with pytest.raises(MeshError, match=message):
        save_mesh(tmp_path / "o.obj", np.eye(3), np.array(F))
    assert not (tmp_path / "o.obj").exists()


@pytest.mark.parametrize("umask", [0o022, 0o002, 0o077])
def test_every_output_gets_the_mode_of_the_users_umask(tmp_path, umask):
    before = os.umask(umask)
    try:
        save_mesh(tmp_path / "m.ply", V_ICO, F_ICO)
        save_checkpoint(tmp_path / "m.pt", NMR(channels=8))
        make_training_set((V_ICO, F_ICO), tmp_path / "pairs", n_pairs=1, n_faces=200, levels=1, progress=False)
        benchmark.write_report([{"mesh": "a", "method": "x", "level": 1, **dict.fromkeys(benchmark.FIGURES, 1.0),
                                 "seconds": 0.1}], tmp_path / "report")
    finally:
        os.umask(before)
    written = [tmp_path / "m.ply", tmp_path / "m.pt", *(tmp_path / "pairs").iterdir(), *(tmp_path / "report").iterdir()]
    assert len(written) == 7 and {stat.S_IMODE(p.stat().st_mode) for p in written} == {0o666 & ~umask}


def test_two_writers_of_one_new_output_cannot_both_succeed(tmp_path, monkeypatch):
    target, barrier = tmp_path / "out.obj", threading.Barrier(8)

    def writer(k):
        barrier.wait()  # all at once
        try:
            save_mesh(target, V_ICO + k, F_ICO, overwrite=False)
            return k
        except WriteError as exc:
            assert exc.errno == errno.EEXIST and "out.obj: already exists; nothing was replaced" in str(exc)
            return None

    def no_hard_links(*args):
        raise PermissionError(errno.EPERM, "Operation not permitted")

    for hard_links in (True, False):  # and a file system without them
        if not hard_links:
            monkeypatch.setattr(os, "link", no_hard_links)
        target.unlink(missing_ok=True)
        with ThreadPoolExecutor(8) as pool:
            won = [k for k in pool.map(writer, range(8)) if k is not None]
        assert len(won) == 1 and np.array_equal(load_mesh(target)[0], V_ICO + won[0])  # the one that said so
        assert [p.name for p in tmp_path.iterdir()] == ["out.obj"]  # no temporary file left


def test_two_refine_runs_into_one_new_output_cannot_both_report_success(tmp_path):
    path = write(tmp_path / "in.obj")
    args = [sys.executable, "-m", "nmr_lite_cli", "refine", path, "-o", str(tmp_path / "o.obj"), "--method", "loop"]
    runs = [_start(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE) for _ in range(2)]
    results = [(run.wait(timeout=300), run.stdout.read(), run.stderr.read()) for run in runs]
    assert sorted(rc for rc, _, _ in results) == [0, 1], results
    (_, out, _), = [r for r in results if r[0] == 0]
    (_, _, err), = [r for r in results if r[0] == 1]
    assert "wrote" in out and "o.obj: already exists" in err and err.count("\n") == 1


def test_a_write_error_names_the_file(tmp_path):
    path = write(tmp_path / "in.obj")
    script = textwrap.dedent(f"""
        import resource, signal, sys
        from nmr_lite.cli import main
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # the write fails with EFBIG instead of killing the process
        resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))
        sys.exit(main(["refine", {path!r}, "-o", {str(tmp_path / "o.obj")!r}, "--method", "loop", "--levels", "2"]))
    """)
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert result.returncode == 1
    assert result.stderr == f"nmr-lite: error: {tmp_path / 'o.obj'}: could not be written (File too large)\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.obj"]  # nothing half-written, no temporary file


# ---------------------------------------------------------------- paths named for what they are


def test_folders_given_for_files_and_files_for_folders_are_named(tmp_path, capsys):
    path = write(tmp_path / "in.obj")
    (tmp_path / "out").mkdir()
    for output, message in [(str(tmp_path / "out") + "/", "out/: is a folder; give a file name, e.g. "),
                            (str(tmp_path / "new") + "/", "new/: is a folder; give a file name"),
                            (str(tmp_path / "noext"), "noext: no file suffix; give a name ending in one of .obj"),
                            (str(tmp_path / "out"), "out: is a folder; give a file name")]:
        assert main(["refine", path, "-o", output, "--method", "loop"]) == 1
        assert message in capsys.readouterr().err
    assert main(["refine", str(tmp_path / "out"), "-o", str(tmp_path / "o.obj"), "--method", "loop"]) == 1
    assert "out: is a folder, not a mesh file" in capsys.readouterr().err
    bench = tmp_path / "bench"
    write(bench / "ball_coarse.obj")
    write(bench / "ball_gt.obj")
    (tmp_path / "report.txt").write_text("mine")
    assert main(["eval", str(bench), "--methods", "loop", "-o", str(tmp_path / "report.txt")]) == 1
    assert "report.txt: is a file, not a folder" in capsys.readouterr().err


# ---------------------------------------------------------------- reading without silent repair


def test_an_obj_with_a_byte_order_mark_is_read_whole(tmp_path):
    write(tmp_path / "m.obj")
    (tmp_path / "bom.obj").write_bytes(b"\xef\xbb\xbf" + (tmp_path / "m.obj").read_bytes().split(b"\n", 1)[1])
    V, F = load_mesh(tmp_path / "bom.obj")  # the first record is a vertex: it must not be lost
    assert np.array_equal(V, V_ICO) and np.array_equal(F, F_ICO)


@pytest.mark.parametrize("scale", [1e-9, 1e-3, 1.0, 1e9])
def test_stl_vertices_are_merged_relative_to_the_mesh_size(tmp_path, scale):
    trimesh.Trimesh(V_ICO * scale, F_ICO, process=False).export(tmp_path / "m.stl")
    V, F = load_mesh(tmp_path / "m.stl")
    assert V.shape == V_ICO.shape and len(F) == len(F_ICO)
    assert np.abs(np.sort(V, axis=0) / scale - np.sort(V_ICO, axis=0)).max() < 1e-6  # float32 corners


def test_coordinates_beyond_float64_refinement_are_named(tmp_path):
    V, F = np.asarray(ICO_1.vertices), np.asarray(ICO_1.faces)
    for method in ("nmr", "loop", "butterfly", "modified-butterfly", "midpoint"):
        (V1, _), = refine(V * 1e149, F, 1, method=method)  # near the largest scale refined: as at scale 1
        assert np.isfinite(V1).all() and np.abs(V1 / 1e149 - refine(V, F, 1, method=method)[0][0]).max() < 1e-9
        with pytest.raises(MeshError, match=r"m\.obj: coordinates too large \(vertex \d+, 0-based, is"):
            refine(V * 1e151, F, 1, method=method, name="m.obj")
    validate_mesh(V * 1e-200, F)  # tiny: the unit cube of validation does not underflow
    (tmp_path / "big.obj").write_text("".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in (V * 1e200).tolist())
                                      + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in F.tolist()))
    with pytest.raises(MeshError, match="big.obj: coordinates too large"):
        load_mesh(tmp_path / "big.obj")


@pytest.mark.parametrize("suffix", [".off", ".ply"])
def test_a_truncated_off_or_ascii_ply_is_called_truncated(tmp_path, suffix):
    trimesh.Trimesh(V_ICO, F_ICO, process=False).export(tmp_path / f"m{suffix}", encoding="ascii") \
        if suffix == ".ply" else write(tmp_path / "m.off")
    text = (tmp_path / f"m{suffix}").read_text()
    (tmp_path / f"cut{suffix}").write_text(text[: int(len(text) * 0.8)])
    with pytest.raises(MeshError, match=r"cut\.(off|ply): truncated: the header declares (162 vertices and 320 "
                                        r"faces|vertex 162, face 320)"):
        load_mesh(tmp_path / f"cut{suffix}")


# ---------------------------------------------------------------- every field of a pair file checked


def _pair_fields(tmp_path):
    make_training_set((V_ICO, F_ICO), tmp_path / "good", n_pairs=1, n_faces=200, levels=1, prefix="p", progress=False)
    with np.load(tmp_path / "good" / "p_000.npz") as z:
        return {key: z[key] for key in z.files}


@pytest.mark.parametrize("field, value, message", [
    ("gt", np.array(["a", "b", "c"]), r"field 'gt' must be a float array of shape \(nV_L, 3\), holds <U1 of shape \(3,\)"),
    ("V", np.zeros((5, 2)), r"field 'V' must be a float array of shape \(nV, 3\), holds float64 of shape \(5, 2\)"),
    ("F", np.zeros((5, 3)), r"field 'F' must be an integer array of shape \(nF, 3\), holds float64"),
    ("levels", np.array([1, 2]), r"field 'levels' must be an integer \(a 0-d array\), holds int64 of shape \(2,\)"),
    ("levels", np.float64(1.0), r"field 'levels' must be an integer"),
    ("levels", np.int64(40), r"field 'levels' is 40, which gt of shape"),
    ("levels", np.int64(-1), r"field 'levels' is -1"),
    ("gt", np.array([object()], dtype=object), "field 'gt' holds Python objects, not numbers"),
    ("V", np.zeros((3, 3), dtype=complex), r"field 'V' must be a float array .*holds complex128"),
    ("gt", None, r"not a training pair \(\.npz with V, F, gt, levels\): missing \['gt'\]"),
])
def test_every_field_of_a_pair_file_is_checked(tmp_path, capsys, field, value, message):
    fields = _pair_fields(tmp_path)
    fields = {k: v for k, v in fields.items() if k != field} | ({} if value is None else {field: value})
    (tmp_path / "bad").mkdir()
    np.savez(tmp_path / "bad" / "p.npz", **fields)
    with pytest.raises(MeshError, match=message) as info:
        load_pair(tmp_path / "bad" / "p.npz")
    assert str(tmp_path / "bad" / "p.npz") in str(info.value) and "allow_pickle" not in str(info.value)
    assert main(["train", str(tmp_path / "bad"), "-o", str(tmp_path / "run"), "--levels", "1", "--epochs", "1"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and re.search(message, err), err


@pytest.mark.parametrize("damage", ["truncated", "not a zip", "one array"])
def test_an_unreadable_pair_file_is_named_in_one_line(tmp_path, capsys, damage):
    fields = _pair_fields(tmp_path)
    good = (tmp_path / "good" / "p_000.npz").read_bytes()
    (tmp_path / "bad").mkdir()
    bad = tmp_path / "bad" / "p.npz"
    if damage == "one array":
        np.save(bad.with_suffix(".npy"), fields["V"])
        bad.with_suffix(".npy").rename(bad)
    else:
        bad.write_bytes(good[: len(good) // 2] if damage == "truncated" else os.urandom(500))
    assert main(["train", str(tmp_path / "bad"), "-o", str(tmp_path / "run"), "--levels", "1", "--epochs", "1"]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"nmr-lite: error: {bad}: ") and err.count("\n") == 1 and "allow_pickle" not in err, err


# ---------------------------------------------------------------- adaptive refinement


def test_refine_budget_from_the_command_line(tmp_path, capsys):
    path = write(tmp_path / "ico.obj")
    assert main(["refine", path, "-o", str(tmp_path / "o.obj"), "--levels", "2", "--budget", "1000"]) == 0
    V, F = load_mesh(tmp_path / "o.obj", validate=False)
    assert 900 <= len(F) <= 1000
    validate_mesh(V, F)  # closed, manifold: no crack
    assert main(["refine", path, "-o", str(tmp_path / "m.obj"), "--levels", "2", "--budget", "1000",
                 "--method", "midpoint"]) == 0


def test_refine_select_from_the_command_line(tmp_path):
    path = write(tmp_path / "ico.obj")
    (tmp_path / "faces.txt").write_text("0\n3\n\n17\n")
    assert main(["refine", path, "-o", str(tmp_path / "o.obj"), "--levels", "1", "--select",
                 str(tmp_path / "faces.txt")]) == 0
    V, F = load_mesh(tmp_path / "o.obj", validate=False)
    validate_mesh(V, F)
    expected = refine(V_ICO, F_ICO, 1, where=np.isin(np.arange(len(F_ICO)), [0, 3, 17]))[0][1]
    assert np.array_equal(F, expected)


@pytest.mark.parametrize("text, message", [
    ("0\nx\n", "faces.txt:2: 'x' is not a face index (one integer a line)"),
    ("0\n1.5\n", "faces.txt:2: '1.5' is not a face index"),
    ("3\n-1\n", "faces.txt:2: face -1 is out of range 0..319 (the mesh has 320 faces)"),
    ("320\n", "faces.txt:1: face 320 is out of range 0..319"),
    ("\n\n", "faces.txt: names no face"),
])
def test_a_bad_select_file_is_refused_naming_file_and_line(tmp_path, capsys, text, message):
    path = write(tmp_path / "ico.obj")
    (tmp_path / "faces.txt").write_text(text)
    assert main(["refine", path, "-o", str(tmp_path / "o.obj"), "--select", str(tmp_path / "faces.txt")]) == 1
    assert message in capsys.readouterr().err
    assert not (tmp_path / "o.obj").exists()


def test_select_and_budget_arguments_are_checked(tmp_path, capsys):
    path = write(tmp_path / "ico.obj")
    assert main(["refine", path, "-o", str(tmp_path / "o.obj"), "--select", str(tmp_path / "none.txt")]) == 1
    assert "none.txt: no such file (--select takes a file of face indices, one a line)" in capsys.readouterr().err
    assert main(["refine", path, "-o", str(tmp_path / "o.obj"), "--budget", "0"]) == 1
    assert "--budget must be at least 1, got 0" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # argparse: one or the other
        main(["refine", path, "-o", str(tmp_path / "o.obj"), "--budget", "9", "--select", "f.txt"])
    assert main(["refine", path, "-o", str(tmp_path / "o.obj"), "--budget", "900", "--checkpoint", "nmr-fish"]) == 1
    assert "where= needs an NMR network with boundary support" in capsys.readouterr().err


def test_where_is_refused_unless_a_mask_callable_or_budget():
    with pytest.raises(ValueError, match="where: a face mask needs one entry per input face, 320"):
        refine(V_ICO, F_ICO, 1, where=np.ones(3, dtype=bool))
    with pytest.raises(ValueError, match="where must be a face mask of bool, a callable or a face budget"):
        refine(V_ICO, F_ICO, 1, where="everywhere")
    with pytest.raises(ValueError, match="the callable must return a bool array of shape \\(320,\\) for level 1"):
        refine(V_ICO, F_ICO, 1, where=lambda V, F: [True] * len(F))


# ---------------------------------------------------------------- round three: files as declared, limits first, own words


def test_a_legal_long_output_name_is_written_and_an_illegal_one_refused_before_any_work(tmp_path, capsys):
    path = write(tmp_path / "ico.obj")
    longest = tmp_path / ("a" * 251 + ".obj")  # 255 bytes: what the file system holds; its temporary name is longer
    assert main(["refine", path, "-o", str(longest), "--method", "midpoint", "--levels", "1"]) == 0
    assert len(load_mesh(longest)[1]) == 4 * len(F_ICO) and not [p for p in tmp_path.iterdir() if p.suffix == ".tmp"]
    capsys.readouterr()
    start = time.perf_counter()
    assert main(["refine", path, "-o", str(tmp_path / ("a" * 252 + ".obj")), "--levels", "9", "--force"]) == 1
    err = capsys.readouterr().err
    assert time.perf_counter() - start < 2 and "the file name is 256 bytes long; file systems take 255 at most" in err
    assert ".tmp" not in err and err.count("\n") == 1


@pytest.mark.parametrize("V, F, message", [
    ([[0, 0, 0], [1, 0], [0, 1, 0]], [[0, 1, 2]], "vertices must be an array of rows of 3; its rows differ in length"),
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2], [0, 1]], "faces must be an array of rows of 3"),
])
def test_ragged_arrays_are_refused_in_the_packages_words(V, F, message):
    with pytest.raises(MeshError, match=re.escape(f"<array>: {message}")):
        refine(V, F, 1)


@pytest.mark.parametrize("encoding", ["binary", "ascii"])
def test_an_stl_with_a_nan_is_named_without_foreign_warnings(tmp_path, encoding):
    V = V_ICO.copy()
    V[5] = [np.nan, 0, np.inf]
    data = trimesh.Trimesh(V, F_ICO, process=False).export(file_type="stl" if encoding == "binary" else "stl_ascii")
    (tmp_path / "m.stl").write_bytes(data if isinstance(data, bytes) else data.encode())
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning of trimesh's on the way
        with pytest.raises(MeshError, match=r"m\.stl: NaN or infinite coordinates \(vertex \d+, 0-based, is"):
            load_mesh(tmp_path / "m.stl")


def test_an_off_with_pentagons_among_triangles_is_fanned(tmp_path):
    text = "OFF\n6 3 0\n0 0 0\n1 0 0\n1.5 1 0\n0.5 1.5 0\n-0.5 1 0\n0.5 -1 0\n5 0 1 2 3 4\n3 1 0 5\n3 0 4 5\n"
    (tmp_path / "p.off").write_text(text)
    with pytest.warns(Note, match="1 of 3 faces had more than 3 corners: fanned into 3 triangles"):
        V, F = load_mesh(tmp_path / "p.off", validate=False)
    assert F.tolist() == [[0, 1, 2], [0, 2, 3], [0, 3, 4], [1, 0, 5], [0, 4, 5]]


@pytest.mark.parametrize("flag", ["--checkpoint", "--init"])
def test_a_plain_pickle_as_a_checkpoint_is_one_line_without_torchs_warning(tmp_path, flag):
    (tmp_path / "plain.pt").write_bytes(pickle.dumps({"a": 1}, protocol=4))
    write_set(tmp_path / "pairs", 2)
    args = (["refine", write(tmp_path / "ico.obj"), "-o", str(tmp_path / "o.obj"), "--checkpoint", str(tmp_path / "plain.pt")]
            if flag == "--checkpoint" else
            ["train", str(tmp_path / "pairs"), "-o", str(tmp_path / "run"), "--epochs", "1", "--levels", "2", "--init", str(tmp_path / "plain.pt")])
    result = subprocess.run([sys.executable, "-m", "nmr_lite.cli", *args], capture_output=True, text=True)
    assert result.returncode == 1 and result.stderr.count("\n") == 1, result.stderr
    assert result.stderr.startswith("nmr-lite: error: ") and "plain.pt: cannot be read as a checkpoint" in result.stderr


@pytest.mark.parametrize("args, message", [
    (["--pairs", "0"], "--pairs must be at least 1, got 0"),
    (["--levels", "0"], "--levels must be at least 1, got 0"),
    (["--faces", "0"], "--faces must be at least 1, got 0"),
    (["--workers", "0"], "--workers must be at least 1, got 0"),
])
def test_make_data_counts_that_mean_nothing_are_refused(tmp_path, capsys, args, message):
    assert main(["make-data", str(tmp_path / "out"), "--from-mesh", write(tmp_path / "ico.obj"), *args]) == 1
    assert capsys.readouterr().err == f"nmr-lite: error: {message}\n" and not (tmp_path / "out").exists()


def test_make_data_from_a_source_without_meshes_is_refused(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["make-data", str(tmp_path / "out"), "--source", str(tmp_path / "empty")]) == 1
    assert "empty: holds no mesh file (.obj, .ply, .stl, .off) at any depth" in capsys.readouterr().err
    assert not (tmp_path / "out" / "real_pairs.csv").exists()


def test_a_pair_of_zero_levels_is_refused(tmp_path):
    make_training_set((V_ICO, F_ICO), tmp_path / "good", n_pairs=1, n_faces=200, levels=1, prefix="p", progress=False)
    with np.load(tmp_path / "good" / "p_000.npz") as z:
        fields = {key: z[key] for key in z.files}
    np.savez(tmp_path / "zero.npz", **{**fields, "gt": fields["V"], "levels": np.array(0)})
    with pytest.raises(MeshError, match="zero.npz: field 'levels' is 0"):
        load_pair(tmp_path / "zero.npz")


@pytest.mark.parametrize("command", [
    ["refine", "IN", "-o", "o.obj", "--levels", "1.5"],
    ["refine", "IN", "-o", "o.obj", "--budget", "abc"],
    ["refine", "IN", "-o", "o.obj", "--method", "sqrt3"],
    ["refine", "IN", "-o", "o.obj", "--device", "tpu"],
    ["refine", "IN", "-o", "o.obj", "--budget", "9", "--select", "f.txt"],
    ["refine", "IN", "-o", "o.obj", "--input", "scanned"],
    ["eval", "DIR", "--methods", "loop", "-o", "ev", "--samples", "abc"],
    ["train", "DIR", "-o", "run", "--epochs", "abc"],
    ["make-data", "OUT", "--pairs", "two"],
    ["make-data", "OUT", "--source", "S", "--from-mesh", "m.obj"],
    ["ablations", "DIR", "--test", "T", "-o", "run", "--eval-level", "x"],
    ["refine"],
])
def test_a_usage_error_is_one_line_and_status_2(tmp_path, command):
    result = subprocess.run([sys.executable, "-m", "nmr_lite.cli", *command], capture_output=True, text=True,
                            cwd=tmp_path)
    assert result.returncode == 2 and result.stdout == "", result
    (line,) = result.stderr.splitlines()
    assert line.startswith(f"nmr-lite {command[0]}: error: ") and line.endswith(f"(nmr-lite {command[0]} --help lists the flags)")


@pytest.mark.parametrize("command, message", [
    (["eval", "DIR", "--methods", "loop", "-o", "ev", "--samples", "0"], "--samples must be at least 1, got 0"),
    (["eval", "DIR", "--methods", "loop", "-o", "ev", "--levels", "2", "0"], "--levels must be at least 1, got 0"),
])
def test_eval_values_that_mean_nothing_are_refused(tmp_path, capsys, command, message):
    assert main(command) == 1 and capsys.readouterr().err == f"nmr-lite: error: {message}\n"


def _flags_with_a_type_or_choices():
    parser = cli.build_parser()
    (commands,) = [a for a in parser._actions if a.dest == "command"]
    for name, sub in commands.choices.items():
        for action in sub._actions:
            if action.option_strings and (action.type in (int, float) or action.choices):
                yield name, action.option_strings[-1]


@pytest.mark.parametrize("command, flag", list(_flags_with_a_type_or_choices()))
def test_every_typed_flag_of_every_sub_command_refuses_a_bad_value_in_one_line(capsys, command, flag):
    positional = {"refine": ["IN", "-o", "o.obj"], "train": ["DIR", "-o", "run"], "eval": ["DIR", "--methods", "loop", "-o", "ev"],
                  "make-data": ["OUT"], "ablations": ["DIR", "--test", "T", "-o", "run"]}[command]
    with pytest.raises(SystemExit) as info:
        main([command, *positional, flag, "not-a-value"])
    err = capsys.readouterr().err
    assert info.value.code == 2 and err.count("\n") == 1 and err.startswith(f"nmr-lite {command}: error: argument {flag}"), err


# ---------------------------------------------------------------- every failure of the library functions, named

PACKAGE_ERRORS = (MeshError, CheckpointError, ArgumentError, RefinementError, TrainingError, WriteError)


@pytest.fixture(scope="module")
def audit(tmp_path_factory):
    """Folders for the audit: a pair, an empty folder, junk, a benchmark folder, a run, a file where a folder goes."""
    tmp = tmp_path_factory.mktemp("audit")
    make_training_set((ICO_1.vertices, ICO_1.faces), tmp / "good", n_pairs=1, n_faces=40, levels=1, progress=False)
    (tmp / "empty").mkdir()
    (tmp / "junk").mkdir()
    (tmp / "junk" / "a.npz").write_bytes(b"junk")
    (tmp / "afile").write_text("x")
    for name, parts in (("bench", ("coarse", "gt")), ("lonely", ("coarse",))):
        (tmp / name).mkdir()
        for part in parts:
            save_mesh(tmp / name / f"b_{part}.obj", ICO_1.vertices, ICO_1.faces)
    train(TrainConfig(epochs=1, levels=1), tmp / "good", out_dir=tmp / "ran", progress=False)
    return tmp


def _config(**changes):
    return TrainConfig(**{"epochs": 1, "levels": 1, **changes})


V1, F1 = np.asarray(ICO_1.vertices), np.asarray(ICO_1.faces)
AUDIT = {  # what is called -> what the message must name
    "evaluate: ground truth of zero extent": (lambda t: evaluate(V1, F1, np.zeros_like(V1), F1, n_samples=10), "zero extent"),
    "evaluate: more samples than memory": (lambda t: evaluate(V1, F1, V1, F1, n_samples=10**15), "n_samples="),
    "eval: no folder": (lambda t: run_benchmark(t / "nope", ["midpoint"], [1], t / "o", progress=False), "nope: no such folder"),
    "eval: no pairs": (lambda t: run_benchmark(t / "empty", ["midpoint"], [1], t / "o", progress=False), "empty: no NAME_coarse"),
    "eval: no ground truth": (lambda t: run_benchmark(t / "lonely", ["midpoint"], [1], t / "o", progress=False), "b_coarse.obj"),
    "eval: no methods": (lambda t: run_benchmark(t / "bench", [], [1], t / "o", progress=False), "methods"),
    "eval: a label twice": (lambda t: run_benchmark(t / "bench", ["loop", "loop"], [1], t / "o", progress=False), "share a label"),
    "eval: a file for the report": (lambda t: run_benchmark(t / "bench", ["loop"], [1], t / "afile", progress=False), "afile"),
    "eval: too many samples": (lambda t: run_benchmark(t / "bench", ["loop"], [1], t / "o", n_samples=10**15, progress=False), "n_samples="),
    "train: a run in the folder": (lambda t: train(_config(), t / "good", out_dir=t / "ran", progress=False), "ran: already holds"),
    "train: nothing to resume": (lambda t: train(_config(), t / "good", out_dir=t / "fresh", resume=True, progress=False), "resume.pt"),
    "train: resumed with another lr": (lambda t: train(_config(lr=0.1), t / "good", out_dir=t / "ran", resume=True, progress=False), "lr=0.002"),
    "train: a file for the run": (lambda t: train(_config(), t / "good", out_dir=t / "afile", progress=False), "afile"),
    "train: another network to start from": (lambda t: train(_config(init="ns-fish"), t / "good", out_dir=t / "r1", progress=False), "ns-fish"),
    "train: an unknown aggregation": (lambda t: train(_config(model_kwargs={"aggregation": "mean"}), t / "good", out_dir=t / "r2", progress=False), "aggregation"),
    "train: junk pairs": (lambda t: train(_config(), t / "junk", out_dir=t / "r3", progress=False), "a.npz"),
    "make_training_set: a file for the folder": (lambda t: make_training_set((V1, F1), t / "afile", n_faces=40, levels=1, n_pairs=1, progress=False), "afile"),
    "make_training_set: pairs in the folder": (lambda t: make_training_set((V1, F1), t / "good", n_faces=40, levels=1, n_pairs=1, progress=False), "good: already holds"),
    "make_training_set: 0 levels": (lambda t: make_training_set((V1, F1), t / "m0", n_faces=40, levels=0, progress=False), "levels"),
    "make_training_set: levels past any index": (lambda t: make_training_set((V1, F1), t / "m1", n_faces=40, levels=40, progress=False), "level 40"),
    "make_training_set: a count SSP cannot reach": (lambda t: make_training_set((V1, F1), t / "m2", n_faces=2, levels=1, n_pairs=1, progress=False), "stopped at"),
    "make_data_small: an unknown part": (lambda t: make_data_small(t / "m3", sets=["fishes"]), "fishes"),
}


@pytest.mark.parametrize("case", list(AUDIT))
def test_every_failure_of_the_library_functions_is_a_named_package_error(audit, case):
    call, named = AUDIT[case]
    start = time.process_time()
    with pytest.raises(PACKAGE_ERRORS) as info:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # SSP's "decimation stopped" precedes its refusal
            call(audit)
    assert named in str(info.value), info.value
    assert time.process_time() - start < 10  # refused before the work, not after


def test_a_loss_that_is_not_finite_stops_the_run_with_a_training_error(audit, monkeypatch):
    monkeypatch.setattr("nmr_lite.training.train.run_epoch", lambda *args, **kwargs: torch.full((2,), float("nan")))
    with pytest.raises(TrainingError, match="epoch 1: training loss is not finite; lower lr or check the data"):
        train(_config(), audit / "good", out_dir=audit / "nan", progress=False)
    assert main(["train", str(audit / "good"), "-o", str(audit / "nan2"), "--epochs", "1", "--levels", "1"]) == 1
