"""One argument check at the package's boundary: every bad argument is named, before any work.

Each public entry point (``refine``, ``iter_refine``, ``evaluate``,
``run_benchmark``, ``TrainConfig`` / ``train``, ``make_pair``, ``save_mesh``)
gets arguments of the wrong type, out of range or of the wrong dtype, and must
raise the package's error naming the argument and what it got, never a
``TypeError`` or ``AssertionError`` from inside numpy or torch, and never a
result. The command line shares the same checks.
"""

import re

import numpy as np
import pytest
import torch
import trimesh

from nmr_lite import refine
from nmr_lite.api import iter_refine
from nmr_lite.mesh.checks import check_refinement_size
from nmr_lite.arguments import ArgumentError, check_device, check_int, check_path, check_real
from nmr_lite.evaluation.benchmark import run_benchmark
from nmr_lite.cli import main
from nmr_lite.data.pairs import make_pair, make_training_set
from nmr_lite.mesh.checks import MeshError
from nmr_lite.mesh.io import save_mesh
from nmr_lite.evaluation.metrics import evaluate
from nmr_lite.training.train import train
from nmr_lite.training.config import TrainConfig
from tests.fixtures import write_set

ICO = trimesh.creation.icosphere(1)
V, F = np.asarray(ICO.vertices), np.asarray(ICO.faces)
NO_GPU = not torch.cuda.is_available()


def _refusal(call):
    """The message of the ArgumentError ``call()`` raises; the test fails if it raises none (or another error)."""
    with pytest.raises(ArgumentError) as info:
        call()
    return str(info.value)


@pytest.mark.parametrize("kwargs, message", [
    ({"levels": 2.5}, r"levels must be an integer, got 2\.5 \(float\)"),
    ({"levels": "2"}, r"levels must be an integer, got '2' \(str\)"),
    ({"levels": True}, r"levels must be an integer, got True \(bool\)"),
    ({"levels": 0}, "levels must be at least 1, got 0"),
    ({"levels": None}, r"levels must be an integer, got None"),
    ({"chunk_size": -5}, "chunk_size must be at least 1, got -5"),
    ({"chunk_size": 0}, "chunk_size must be at least 1, got 0"),
    ({"chunk_size": 100.0}, r"chunk_size must be an integer, got 100\.0"),
    ({"device": "tpu"}, "device must be 'cpu', 'cuda' or 'cuda:N', got 'tpu'"),
    ({"device": 0}, "device must be 'cpu', 'cuda' or 'cuda:N', got 0"),
    ({"normalization": "float32"}, "unknown normalization 'float32'"),
    ({"method": "catmull"}, "unknown method 'catmull'"),
    ({"method": 3}, r"method must be a string, got 3 \(int\)"),
    ({"model": 3}, "model must be a refinement network .*, a checkpoint file or a shipped model's name, got int"),
    ({"model": "nmr-fish", "method": "loop"}, "model= applies to the networks"),
    ({"force": "yes"}, "force must be True or False, got 'yes'"),
    ({"name": 7}, r"name must be a string, got 7 \(int\)"),
])
@pytest.mark.parametrize("entry", [refine, iter_refine])
def test_refine_names_every_bad_argument_when_called(entry, kwargs, message):
    assert re.search(message, _refusal(lambda: entry(V, F, **{"levels": 1, **kwargs})))  # iter_refine too: before any next()


@pytest.mark.skipif(not NO_GPU, reason="this machine has a GPU: the no-GPU refusal cannot be seen here")
def test_cuda_without_a_gpu_is_refused_by_the_api_as_by_the_cli(tmp_path, capsys):
    assert "device='cuda' asked for, but torch sees no GPU" in _refusal(lambda: refine(V, F, 1, device="cuda"))
    assert "torch sees no GPU" in _refusal(lambda: iter_refine(V, F, 1, device="cuda:1"))
    assert len(refine(V, F, 1, method="loop", device="cuda")[0][1]) == 4 * len(F)  # a scheme runs on the CPU
    assert "device='cuda' asked for, but torch sees no GPU" in _refusal(lambda: TrainConfig(device="cuda").check())
    save_mesh(tmp_path / "in.obj", V, F)
    assert main(["refine", str(tmp_path / "in.obj"), "-o", str(tmp_path / "o.obj"), "--device", "cuda"]) == 1
    assert "--device cuda asked for, but torch sees no GPU" in capsys.readouterr().err


def test_a_small_chunk_size_gives_the_same_refinement():
    """chunk_size only bounds memory: any positive value gives the same levels."""
    for (Va, Fa), (Vb, Fb) in zip(refine(V, F, 2, chunk_size=7), refine(V, F, 2)):
        assert np.array_equal(Fa, Fb) and np.abs(Va - Vb).max() < 1e-6  # the MLPs run in float32, in other batches


def test_numpy_integers_and_bools_are_accepted():
    assert len(refine(V, F, np.int64(1), chunk_size=np.int32(50), force=np.False_)[0][1]) == 4 * len(F)
    check_refinement_size(len(F), np.int16(2))


@pytest.mark.parametrize("kwargs, message", [
    ({"n_samples": 0}, "n_samples must be at least 1, got 0"),
    ({"n_samples": 2000.0}, "n_samples must be an integer"),
    ({"seed": -1}, "seed must be at least 0, got -1"),
    ({"seed": "0"}, "seed must be an integer"),
    ({"feature_angle": 200}, "feature_angle must be at most 180"),
    ({"feature_angle": "30"}, "feature_angle must be a real number"),
    ({"feature_radius": -0.1}, "feature_radius must be at least 0"),
    ({"feature_radius": float("nan")}, "feature_radius must be a finite number"),
])
def test_evaluate_names_every_bad_argument(kwargs, message):
    assert re.search(message, _refusal(lambda: evaluate(V, F, V, F, **{"n_samples": 100, **kwargs})))


@pytest.fixture
def bench(tmp_path):
    folder = tmp_path / "bench"
    folder.mkdir()
    save_mesh(folder / "ball_coarse.obj", V, F)
    save_mesh(folder / "ball_gt.obj", trimesh.creation.icosphere(2).vertices, trimesh.creation.icosphere(2).faces)
    return folder


@pytest.mark.parametrize("kwargs, message", [
    ({"levels": [1, 2.5]}, r"levels must be an integer, got 2\.5"),
    ({"levels": 1.0}, r"levels must be an integer, got 1\.0"),
    ({"levels": []}, "levels must name at least one level"),
    ({"levels": [0]}, "levels must be at least 1, got 0"),
    ({"methods": 3}, "methods must be a list of scheme names and checkpoints"),
    ({"methods": ["loop", None]}, "methods must be a list"),
    ({"n_samples": -1}, "n_samples must be at least 1"),
    ({"seed": 0.5}, "seed must be an integer"),
    ({"progress": "no"}, "progress must be True or False"),
    ({"overwrite": 1}, "overwrite must be True or False"),
    ({"out_dir": 5}, r"out_dir must be a file name \(str or Path\), got 5"),
])
def test_run_benchmark_names_every_bad_argument_before_any_work(bench, tmp_path, kwargs, message):
    args = {"data_dir": bench, "methods": ["loop"], "levels": [1], "out_dir": tmp_path / "out", "n_samples": 100,
            "progress": False, **kwargs}
    assert re.search(message, _refusal(lambda: run_benchmark(**args)))
    assert not (tmp_path / "out").exists()


def test_run_benchmark_takes_one_method_and_one_level(bench, tmp_path):
    result = run_benchmark(bench, "midpoint", 1, tmp_path / "out", n_samples=200, progress=False)
    assert [(s["method"], s["level"]) for s in result.summary] == [("midpoint", 1)]


@pytest.mark.parametrize("field, value, message", [
    ("epochs", "3", r"epochs must be an integer, got '3' \(str\)"),
    ("epochs", 2.5, "epochs must be an integer"),
    ("levels", 0, "levels must be at least 1"),
    ("step", True, "step must be an integer, got True"),
    ("batch_meshes", -1, "batch_meshes must be at least 1"),
    ("seed", -3, "seed must be at least 0"),
    ("lr", 0, "lr must be positive"),
    ("lr", float("inf"), "lr must be a finite number"),
    ("lr", "0.1", "lr must be a real number"),
    ("gamma", 1j, "gamma must be a real number"),
    ("model", "transformer", "unknown model 'transformer'"),
    ("loss", None, "loss must be a string"),
    ("precision", "float16", "unknown precision 'float16'"),
    ("device", "tpu", "unknown device 'tpu'"),
    ("init", None, "init must be a string"),
    ("model_kwargs", [], "model_kwargs must be a dict, got list"),
    ("model_kwargs", {"heads": 4}, "NMR has no setting 'heads'"),
    ("model_kwargs", {"channels": 0}, r"model_kwargs\['channels'\] must be at least 1"),
    ("model_kwargs", {"channels": "64"}, r"model_kwargs\['channels'\] must be an integer"),
    ("model_kwargs", {"boundary": 1}, r"model_kwargs\['boundary'\] must be True or False"),
    ("model_kwargs", {"features": ["p"]}, r"model_kwargs\['features'\] must be a string"),
])
def test_every_train_config_field_is_checked(field, value, message):
    assert re.search(message, _refusal(lambda: TrainConfig(**{field: value}).check()))


def test_train_names_its_bad_arguments_before_any_work(tmp_path):
    data = write_set(tmp_path / "data", 1)
    config = TrainConfig(epochs=1, levels=1)
    for kwargs, message in [({"config": {"epochs": 1}}, "config must be a TrainConfig, got dict"),
                            ({"train_dir": 3}, "train_dir must be a file name"),
                            ({"train_dir": []}, "train_dir must be a folder, a file or a non-empty list"),
                            ({"val_dir": [data, 4]}, r"val_dir\[1\] must be a file name"),
                            ({"out_dir": None}, "out_dir must be a file name"),
                            ({"resume": "yes"}, "resume must be True or False"),
                            ({"on_epoch": 3}, "on_epoch must be callable or None"),
                            ({"config": TrainConfig(model="ns", model_kwargs={"latent": 1.5})},
                             r"model_kwargs\['latent'\] must be an integer")]:
        args = {"config": config, "train_dir": data, "out_dir": tmp_path / "run", "progress": False, **kwargs}
        assert re.search(message, _refusal(lambda: train(**args))), kwargs
    assert not (tmp_path / "run").exists()


def test_the_cli_refuses_with_the_same_checks(tmp_path, capsys):
    save_mesh(tmp_path / "in.obj", V, F)
    assert main(["refine", str(tmp_path / "in.obj"), "-o", str(tmp_path / "o.obj"), "--levels", "0"]) == 1
    assert capsys.readouterr().err == "nmr-lite: error: --levels must be at least 1, got 0\n"
    data = write_set(tmp_path / "data", 1)
    assert main(["train", str(data), "-o", str(tmp_path / "run"), "--epochs", "0"]) == 1
    assert capsys.readouterr().err == "nmr-lite: error: epochs must be at least 1, got 0\n"
    assert main(["train", str(data), "-o", str(tmp_path / "run"), "--lr", "nan"]) == 1
    assert "lr must be a finite number" in capsys.readouterr().err
    assert main(["eval", str(tmp_path), "--methods", "loop", "--levels", "0", "-o", str(tmp_path / "ev")]) == 1
    assert "levels must be at least 1, got 0" in capsys.readouterr().err


def test_the_checks_return_what_the_package_works_with():
    assert type(check_int("n", np.int64(3))) is int and type(check_real("x", np.float32(0.5))) is float
    assert check_path("p", "a/b").name == "b" and check_device("d", torch.device("cpu")) == torch.device("cpu")
    for bad in (b"bytes", ""):
        with pytest.raises(ArgumentError, match="must be a file name"):
            check_path("p", bad)
    with pytest.raises(ArgumentError, match="device must be"):
        check_device("device", "cpu:3")


def test_complex_or_string_coordinates_are_refused_not_cast():
    for bad, dtype in ((V + 1j * V, "complex128"), (V.astype(str), "<U")):
        with pytest.raises(MeshError, match=f"vertex coordinates must be real numbers, got {dtype}"):
            refine(bad, F, 1)
        with pytest.raises(MeshError, match="vertex coordinates must be real numbers"):
            evaluate(bad, F, V, F, n_samples=100)


@pytest.mark.parametrize("call, error, message", [
    (lambda p: save_mesh(p, V, F, overwrite="yes"), ArgumentError, "overwrite must be True or False"),
    (lambda p: save_mesh(3, V, F), ArgumentError, r"path must be a file name \(str or Path\), got 3"),
    (lambda p: save_mesh(p, V + 1j, F), MeshError, "vertex coordinates must be real numbers, got complex128"),
    (lambda p: save_mesh(p, V, -F), MeshError, "vertex index out of range"),
    (lambda p: save_mesh(p, V, F.astype(float)), MeshError, "face indices must be integers, got float64"),
    (lambda p: save_mesh(p, V[:, :2], F), MeshError, r"vertices must be an \(nV, 3\) array"),
])
def test_save_mesh_names_every_bad_argument(tmp_path, call, error, message):
    with pytest.raises(error, match=message):
        call(tmp_path / "o.obj")
    assert not (tmp_path / "o.obj").exists()


@pytest.mark.parametrize("kwargs, error, message", [
    ({"n_faces": 40.0}, ArgumentError, "n_faces must be an integer, got 40.0"),
    ({"n_faces": 0}, ArgumentError, "n_faces must be at least 1"),
    ({"n_faces": 500}, ArgumentError, "n_faces must be at most the fine mesh's 80 faces, got 500"),
    ({"levels": -1}, ArgumentError, "levels must be at least 0"),
    ({"levels": "1"}, ArgumentError, "levels must be an integer"),
    ({"seed": -1}, ArgumentError, "seed must be at least 0"),
    ({"method": "closest"}, ArgumentError, "unknown method 'closest'; choose one of 'ssp', 'project'"),
    ({"name": None}, ArgumentError, "name must be a string"),
    ({"progress": "no"}, ArgumentError, "progress must be True or False"),
    ({"V_fine": V + 1j}, MeshError, "vertex coordinates must be real numbers"),
    ({"F_fine": F - 100}, MeshError, "vertex index out of range"),
])
def test_make_pair_names_every_bad_argument(kwargs, error, message):
    args = {"V_fine": V, "F_fine": F, "n_faces": 40, "levels": 1, "progress": False, **kwargs}
    with pytest.raises(error, match=message):
        make_pair(**args)


@pytest.mark.parametrize("kwargs, message", [
    ({"n_pairs": 0}, "n_pairs must be at least 1"),
    ({"face_spread": 1.5}, "face_spread must be at most 0.99"),
    ({"prefix": 3}, "prefix must be a string"),
    ({"fine_mesh": V}, "fine_mesh must be a mesh file or a"),
])
def test_make_training_set_names_every_bad_argument(tmp_path, kwargs, message):
    args = {"fine_mesh": (V, F), "out_dir": tmp_path / "pairs", "n_pairs": 1, "n_faces": 40, "levels": 1,
            "progress": False, **kwargs}
    with pytest.raises(ArgumentError, match=message):
        make_training_set(**args)
    assert not (tmp_path / "pairs").exists()
