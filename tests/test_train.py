import json
import os
import random
import socket
from dataclasses import replace

import matplotlib
import numpy as np
import pytest
import torch
import torch.multiprocessing as mp
import trimesh

from nmr_lite import load_checkpoint, save_mesh
from nmr_lite.training.ablations import run_ablations, variant_config
from nmr_lite.arguments import ArgumentError
from nmr_lite.checkpoints.files import CheckpointError
from nmr_lite.checkpoints.format import training_epochs
from nmr_lite.cli import main
from nmr_lite.data.pairs import load_pair, save_pair
from nmr_lite.mesh.checks import MeshError
from nmr_lite.nmr.topology import midpoint_subdivide, subdivision_levels
from nmr_lite.training.train import epoch_order, train
from nmr_lite.training.config import TrainConfig, build_model, quick_config
from nmr_lite.lessons.viz import plot_history
from tests.fixtures import ellipsoid_pair, write_set

matplotlib.use("Agg")

pytestmark = pytest.mark.usefixtures("one_thread")


def small(**overrides):
    return TrainConfig(**{"epochs": 2, "step": 1, "levels": 2, "batch_meshes": 2, "lr": 0.005, **overrides})


def weights(model):
    return {k: v.clone() for k, v in model.state_dict().items()}


def same(a, b):
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_epoch_order_shards_a_seeded_shuffle():
    shards = [epoch_order(7, 3, 0, r, 2) for r in range(2)]
    assert len(shards[0]) == len(shards[1]) == 4  # padded by wrapping around
    assert set(np.concatenate(shards)) == set(range(7))
    assert np.array_equal(epoch_order(7, 3, 0), epoch_order(7, 3, 0))
    assert not np.array_equal(epoch_order(50, 3, 0), epoch_order(50, 4, 0))


def test_training_lowers_the_loss_and_writes_the_run(data, tmp_path):
    result = train(small(epochs=8, step=4, lr=0.01), *data, tmp_path / "run", progress=False)
    h = result.history
    assert [row["epoch"] for row in h] == list(range(1, 9))
    assert h[-1]["train"] < h[0]["train"] and min(row["val"] for row in h) < h[0]["val"]
    assert h[0]["lr"] == 0.01 and h[4]["lr"] == 0.005  # halved after step epochs
    assert h[0]["train"] == pytest.approx(h[0]["train_L1"] + h[0]["train_L2"])
    assert json.loads((tmp_path / "run" / "history.json").read_text()) == h
    assert (tmp_path / "run" / "history.csv").read_text().splitlines()[0].startswith("epoch,lr,train,train_L1")
    best = load_checkpoint(tmp_path / "run" / "best.pt")
    assert best.metadata["epoch"] == best.metadata["best_epoch"] == result.best_epoch
    assert best.metadata["epochs_run"] == best.metadata["epochs_configured"] == 8
    last = load_checkpoint(tmp_path / "run" / "last.pt").metadata
    assert (last["epoch"], last["best_epoch"], last["epochs_run"]) == (8, result.best_epoch, 8)
    assert training_epochs(best.metadata) == {"epoch": result.best_epoch, "best_epoch": result.best_epoch,
                                              "epochs_run": 8, "epochs_configured": 8}
    assert best.metadata["loss"] == pytest.approx(min(row["val"] for row in h))
    assert best.metadata["data"]["train"]["files"] == 4 and len(best.metadata["data"]["train"]["sha256"]) == 64
    assert best.metadata["torch_version"] == torch.__version__ and best.metadata["seed"] == 0
    assert same(weights(load_checkpoint(tmp_path / "run" / "last.pt")), weights(result.model))
    ax = plot_history(tmp_path / "run")
    assert len(ax.get_lines()) == 4  # train and val, two levels


def test_seed_repeats_bit_for_bit(data, tmp_path):
    a = train(small(), *data, tmp_path / "a", progress=False)
    b = train(small(), *data, tmp_path / "b", progress=False)
    c = train(small(seed=1), *data, tmp_path / "c", progress=False)
    assert same(weights(a.model), weights(b.model)) and a.history[-1]["train"] == b.history[-1]["train"]
    assert not same(weights(a.model), weights(c.model))


def test_training_leaves_the_callers_random_state_and_settings_as_they_were(data, tmp_path):
    """train() seeds its own run and gives torch's, numpy's and Python's generators back untouched."""
    torch.manual_seed(123)
    np.random.seed(123)
    random.seed(123)
    states = torch.get_rng_state(), np.random.get_state(), random.getstate()
    deterministic = torch.are_deterministic_algorithms_enabled()
    environment = dict(os.environ)
    first = train(small(epochs=1), *data, tmp_path / "a", progress=False)
    assert torch.equal(torch.get_rng_state(), states[0])
    after = np.random.get_state()
    assert after[0] == states[1][0] and np.array_equal(after[1], states[1][1]) and after[2:] == states[1][2:]
    assert random.getstate() == states[2]
    assert torch.are_deterministic_algorithms_enabled() == deterministic and dict(os.environ) == environment
    torch.rand(10)  # the caller draws: the next run starts from its own seed all the same
    second = train(small(epochs=1), *data, tmp_path / "b", progress=False)
    assert same(weights(first.model), weights(second.model))


@pytest.mark.kernels
@pytest.mark.parametrize("kind", ["nmr", "ns"])
def test_bfloat16_trains_in_mixed_precision_and_repeats_bit_for_bit(data, tmp_path, kind):
    """bfloat16 products learn what float32 learns, to a tolerance set by the kernels' bfloat16 rounding.

    Largest relative difference of an epoch's train or val loss from float32's,
    3 epochs, measured on an AMD EPYC without AVX-512 with
    ``ATEN_CPU_CAPABILITY=avx2`` / ``default``: nmr 0.13% / 0.16%, ns 2.0% /
    13% (the default kernels' bfloat16 arithmetic differs, and each training
    step carries the difference on). 25% is about twice the largest; a change
    of seed moves ns's first-epoch losses by 23% (val) and 34% (train), and a
    run that does not learn stays at its first epoch's loss (ns: 3x float32's
    by the third).
    """
    exact = train(small(epochs=3, model=kind), *data, tmp_path / "fp32", progress=False)
    a = train(small(epochs=3, model=kind, precision="bfloat16"), *data, tmp_path / "a", progress=False)
    b = train(small(epochs=3, model=kind, precision="bfloat16"), *data, tmp_path / "b", progress=False)
    assert same(weights(a.model), weights(b.model)) and [r["val"] for r in a.history] == [r["val"] for r in b.history]
    assert all(v.dtype == torch.float32 for v in weights(a.model).values())  # float32 weights, bfloat16 products
    assert not same(weights(a.model), weights(exact.model))  # the products really ran in bfloat16
    for mixed, full in zip(a.history, exact.history):  # ... and learn what float32 learns, to bfloat16's rounding
        assert mixed["train"] == pytest.approx(full["train"], rel=0.25)
        assert mixed["val"] == pytest.approx(full["val"], rel=0.25)
    assert a.history[-1]["train"] < a.history[0]["train"]
    assert load_checkpoint(tmp_path / "a" / "best.pt").metadata["train_config"]["precision"] == "bfloat16"
    train(small(epochs=1, model=kind, precision="bfloat16"), *data, tmp_path / "split", progress=False)
    resumed = train(small(epochs=3, model=kind, precision="bfloat16"), *data, tmp_path / "split", resume=True,
                    progress=False)
    assert same(weights(resumed.model), weights(a.model))  # --resume continues exactly in bfloat16 too
    with pytest.raises(ArgumentError, match="precision='bfloat16', resuming with 'float32'"):
        train(small(epochs=4, model=kind), *data, tmp_path / "split", resume=True, progress=False)
    with pytest.raises(ValueError, match="unknown precision 'float16'"):
        train(small(precision="float16"), *data, tmp_path / "c", progress=False)


def test_resume_continues_exactly(data, tmp_path):
    straight = train(small(epochs=4), *data, tmp_path / "straight", progress=False)
    train(small(epochs=2), *data, tmp_path / "split", progress=False)
    resumed = train(small(epochs=4), *data, tmp_path / "split", resume=True, progress=False)
    assert same(weights(straight.model), weights(resumed.model))
    assert [r["train"] for r in straight.history] == [r["train"] for r in resumed.history]
    with pytest.raises(ArgumentError, match="lr=0.005"):
        train(small(epochs=6, lr=0.1), *data, tmp_path / "split", resume=True, progress=False)
    save_pair(data[0] / "e9.npz", ellipsoid_pair("e9", 9))
    with pytest.raises(ArgumentError, match="the data changed"):
        train(small(epochs=6), *data, tmp_path / "split", resume=True, progress=False)
    with pytest.raises(CheckpointError, match="nothing to resume"):
        train(small(), *data, tmp_path / "never", resume=True, progress=False)


def flat_set(folder, n):
    """Validation pairs whose truth is plain midpoint subdivision: training on the ellipsoids makes them worse."""
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        pair = ellipsoid_pair(f"f{i}", 200 + i)
        V, F = pair.V.astype(np.float64), pair.F
        for _ in range(pair.levels):
            V, F, _ = midpoint_subdivide(V, F)
        save_pair(folder / f"f{i}.npz", pair._replace(gt=V.astype(np.float32)))
    return folder


@pytest.fixture
def worsening(tmp_path):
    return write_set(tmp_path / "train", 4), flat_set(tmp_path / "flat", 2)


def test_patience_stops_early_and_keeps_the_best_epoch(worsening, tmp_path, capsys):
    config = small(epochs=40, step=40, lr=0.01, patience=3)
    result = train(config, *worsening, tmp_path / "run", progress=False)
    val = [row["val"] for row in result.history]
    assert len(val) == result.best_epoch + 3 < 40, val  # stopped 3 epochs after the best
    assert val[result.best_epoch - 1] == min(val) == result.best_loss
    assert min(val[result.best_epoch:]) >= result.best_loss  # no improvement in the last 3
    best = load_checkpoint(tmp_path / "run" / "best.pt")
    assert training_epochs(best.metadata) == {"epoch": result.best_epoch, "best_epoch": result.best_epoch,
                                              "epochs_run": len(val), "epochs_configured": 40}
    assert training_epochs(load_checkpoint(tmp_path / "run" / "last.pt").metadata)["epoch"] == len(val)
    # best.pt holds the weights the best epoch ended with: a run of that many epochs ends with them
    short = train(replace(config, epochs=result.best_epoch, patience=0), *worsening, tmp_path / "short",
                  progress=False)
    assert same(weights(best), weights(short.model))
    # resuming a run that stopped early trains no further; more patience continues it
    again = train(config, *worsening, tmp_path / "run", resume=True, progress=False)
    assert len(again.history) == len(val)
    more = train(replace(config, patience=5), *worsening, tmp_path / "run", resume=True, progress=False)
    assert len(more.history) == min(40, more.best_epoch + 5) > len(val)
    run = tmp_path / "cli"
    assert main(["train", str(worsening[0]), "--val", str(worsening[1]), "-o", str(run), "--epochs", "40",
                 "--step", "40", "--levels", "2", "--batch-meshes", "2", "--lr", "0.01", "--patience", "3"]) == 0
    assert f"best epoch {result.best_epoch} of {len(val)} run, 40 configured (stopped early" in capsys.readouterr().out
    with pytest.raises(ValueError, match="patience must be at least 0"):
        train(small(patience=-1), *worsening, tmp_path / "bad", progress=False)


def test_bad_data_and_config_are_named(data, tmp_path):
    with pytest.raises(MeshError, match="e0.npz: ground truth for 2 levels, training asks for 3"):
        train(small(levels=3), *data, tmp_path / "run", progress=False)
    with pytest.raises(ValueError, match="unknown loss"):
        train(small(loss="l1"), *data, tmp_path / "run", progress=False)
    with pytest.raises(ValueError, match="batch_meshes must be at least 1"):
        train(small(batch_meshes=0), *data, tmp_path / "run", progress=False)


def test_level_weights_weigh_the_levels_in_the_loss_and_the_choice_of_best(data, tmp_path, capsys):
    plain = train(small(), *data, tmp_path / "plain", progress=False)
    ones = train(small(level_weights=(1, 1)), *data, tmp_path / "ones", progress=False)
    def losses(history):
        return [{k: v for k, v in row.items() if k != "seconds"} for row in history]

    assert same(weights(plain.model), weights(ones.model)) and losses(plain.history) == losses(ones.history)  # eq. 11
    weighed = train(small(level_weights=(0.0, 2.0)), *data, tmp_path / "weighed", progress=False)
    for row in weighed.history:  # level 1 weighs nothing: the sum that is minimised and followed is level 2's, twice
        assert row["train"] == pytest.approx(2 * row["train_L2"]) and row["val"] == pytest.approx(2 * row["val_L2"])
        assert row["train_L1"] > 0
    assert weighed.best_loss == min(row["val"] for row in weighed.history)
    assert not same(weights(plain.model), weights(weighed.model))
    for bad, message in (((1.0,), "level_weights must have 2 numbers"), ((0, 0), "level_weights are all 0"),
                         ((1, -1), r"level_weights\[1\] must be at least 0"), ((1, float("nan")), "finite"),
                         ("1,1", "level_weights must be a tuple")):
        with pytest.raises(ArgumentError, match=message):
            train(small(level_weights=bad), *data, tmp_path / "bad", progress=False)
    run = tmp_path / "cli"
    common = ["train", str(data[0]), "--val", str(data[1]), "-o", str(run), "--epochs", "1", "--levels", "2"]
    assert main([*common, "--level-weights", "0.5, 2"]) == 0
    assert load_checkpoint(run / "best.pt").metadata["train_config"]["level_weights"] == (0.5, 2.0)
    assert main([*common, "--level-weights", "0.5, 2", "--epochs", "2", "--resume"]) == 0
    capsys.readouterr()
    assert main([*common, "--level-weights", "1,2", "--epochs", "3", "--resume"]) == 1
    assert "run was trained with level_weights=(0.5, 2.0), resuming with (1.0, 2.0)" in capsys.readouterr().err
    assert main([*common, "--level-weights", "1", "--overwrite"]) == 1
    assert "level_weights must have 2 numbers" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:
        main([*common, "--level-weights", "1;2", "--overwrite"])
    assert exit_info.value.code == 2 and "--level-weights: not comma-separated numbers: '1;2'" in capsys.readouterr().err


def test_cli_trains_with_l2_average_pooling_and_another_width(data, tmp_path, capsys):
    run = tmp_path / "cli"
    args = ["train", str(data[0]), "--val", str(data[1]), "-o", str(run), "--epochs", "1", "--levels", "1",
            "--loss", "l2", "--aggregation", "average", "--batch-meshes", "3", "--channels", "16"]
    assert main(args) == 0
    model = load_checkpoint(run / "best.pt")
    assert model.config["aggregation"] == "average" and model.metadata["train_config"]["loss"] == "l2"
    assert model.config["channels"] == 16 and sum(p.numel() for p in model.parameters()) < 25_891 / 4
    assert "best epoch 1" in capsys.readouterr().out
    assert main(["train", str(tmp_path / "nowhere"), "-o", str(run)]) == 1
    assert "no training pairs" in capsys.readouterr().err


def test_neural_subdivision_trains_and_reloads(data, tmp_path):
    result = train(small(model="ns", loss="l2", epochs=3, lr=0.002), *data, tmp_path / "ns", progress=False)
    assert result.history[-1]["train"] < result.history[0]["train"]
    model = load_checkpoint(tmp_path / "ns" / "last.pt")
    assert type(model).__name__ == "NeuralSubdivision" and same(weights(model), weights(result.model))


def test_quick_config_runs_a_short_recipe(data, tmp_path):
    result = train(quick_config(seed=3), *data, tmp_path / "quick", progress=False)
    assert len(result.history) == quick_config().epochs <= 50 and "train_L2" in result.history[0]
    assert result.history[0]["lr"] == quick_config().lr and result.history[-1]["lr"] < quick_config().lr


def _ddp_worker(rank, port, data, out, overrides):
    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), WORLD_SIZE="2", RANK=str(rank),
                      LOCAL_RANK=str(rank))
    torch.set_num_threads(1)
    result = train(small(**{"epochs": 2, **overrides}), data[0], data[1], out / "run", progress=False)
    torch.save(result.model.state_dict(), out / f"rank{rank}.pt")


def _run_ddp(data, out, **overrides):
    """Train on two ranks (``small(**overrides)``); the two replicas' final weights."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    # spawn, as torchrun starts fresh processes: a forked child can hang in a thread pool (OpenMP, the sparse
    # products of nmr_lite.nmr.operators) that the parent had started
    mp.start_processes(_ddp_worker, args=(port, data, out, overrides), nprocs=2, start_method="spawn")
    return [torch.load(out / f"rank{r}.pt", weights_only=True) for r in range(2)]


def test_ddp_stops_early_on_every_rank(worsening, tmp_path):
    r0, r1 = _run_ddp(worsening, tmp_path, epochs=40, step=40, lr=0.01, patience=2)  # a rank left behind would hang
    assert same(r0, r1)
    epochs = training_epochs(load_checkpoint(tmp_path / "run" / "last.pt").metadata)
    assert epochs["epochs_run"] == epochs["best_epoch"] + 2 < 40


def test_ddp_replicas_stay_identical(data, tmp_path):
    r0, r1 = _run_ddp(data, tmp_path)
    assert same(r0, r1)
    assert same(r0, weights(load_checkpoint(tmp_path / "run" / "last.pt")))  # only rank 0 wrote files
    single = train(small(epochs=2), *data, tmp_path / "single", progress=False)
    assert not same(r0, weights(single.model))  # two ranks did take different steps than one


def test_ablation_smoke_run_writes_the_tables(data, tmp_path):
    test = tmp_path / "test"
    test.mkdir()
    for i in range(2):
        pair = ellipsoid_pair(f"t{i}", 200 + i, levels=1)
        save_mesh(test / f"t{i}_coarse.obj", pair.V, pair.F)
        save_mesh(test / f"t{i}_gt.obj", pair.gt, subdivision_levels(pair.F, 1)[0].faces)
    tables = run_ablations(*data, test, tmp_path / "abl", TrainConfig(epochs=1, step=1, levels=1, batch_meshes=4),
                           tables=["loss"], eval_level=1, n_samples=2000, progress=False)
    text = (tmp_path / "abl" / "ablations.md").read_text()
    assert text == tables["loss"] and "Table 7" in text and "| L2 |" in text and "| Charbonnier |" in text
    assert load_checkpoint(tmp_path / "abl" / "runs" / "loss-l2" / "best.pt").metadata["train_config"]["loss"] == "l2"
    assert variant_config(TrainConfig(), {"aggregation": "max"}).model_kwargs == {"aggregation": "max"}
    with pytest.raises(ArgumentError, match="unknown ablation tables"):
        run_ablations(*data, test, tmp_path / "abl", tables=["dropout"])


def test_training_on_several_folders_sees_every_pair_and_records_them(data, tmp_path):
    extra = write_set(tmp_path / "extra", 2, seed=50)
    run = tmp_path / "multi"
    assert main(["train", str(data[0]), str(extra / "e1.npz"), "--val", str(data[1]), str(extra / "e0.npz"),
                 "-o", str(run), "--epochs", "1", "--levels", "1"]) == 0
    source = load_checkpoint(run / "best.pt").metadata["data"]
    assert source["train"]["files"] == 5 and source["val"]["files"] == 3
    assert source["train"]["path"] == [str(data[0].resolve()), str((extra / "e1.npz").resolve())]
    joined = train(small(epochs=1), [data[0], extra], None, tmp_path / "api", progress=False)
    assert joined.history[0]["train"] > 0


# ---------------------------------------------------------------- meshes with boundary, and warm starts


def test_training_on_open_pairs_needs_a_boundary_network(open_pairs, tmp_path):
    config = TrainConfig(epochs=2, levels=2, batch_meshes=2, model_kwargs={"boundary": True}, lr=0.004)
    result = train(config, open_pairs, out_dir=tmp_path / "run", progress=False)
    assert len(result.history) == 2 and all(np.isfinite(row["train"]) for row in result.history)
    with pytest.raises(MeshError, match=r"have a boundary .*NMR\(boundary=True\)"):
        train(TrainConfig(epochs=1, levels=2), open_pairs, out_dir=tmp_path / "closed", progress=False)
    assert not (tmp_path / "closed").exists()
    pair = load_pair(open_pairs / "cylinder.npz")
    with torch.no_grad():
        (P,) = result.model(torch.as_tensor(pair.V), pair.F, levels=1)
    assert P.shape == (len(pair.gt_level(1)), 3) and torch.isfinite(P).all()


def test_adaptive_copies_train_beside_the_pairs_and_need_a_boundary_network(data, tmp_path, capsys):
    config = TrainConfig(epochs=2, levels=2, batch_meshes=3, adaptive=2, model_kwargs={"boundary": True}, lr=0.004)
    result = train(config, data[0], data[1], out_dir=tmp_path / "run", progress=False)
    assert len(result.history) == 2 and all(np.isfinite(row["train"]) and np.isfinite(row["val"])
                                            for row in result.history)
    assert result.history[-1]["train"] < result.history[0]["train"]
    assert load_checkpoint(tmp_path / "run" / "best.pt").metadata["train_config"]["adaptive"] == 2
    for bad in (dict(), dict(model="ns")):  # a closed NMR, neural subdivision: no masked rings
        with pytest.raises(ArgumentError, match=r"adaptive=1 needs NMR\(boundary=True\)"):
            train(TrainConfig(epochs=1, adaptive=1, **bad), data[0], out_dir=tmp_path / "closed", progress=False)
    assert not (tmp_path / "closed").exists()
    assert main(["train", str(data[0]), "-o", str(tmp_path / "cli"), "--epochs", "1", "--adaptive", "1"]) == 1
    assert "adaptive=1 needs NMR(boundary=True)" in capsys.readouterr().err


def test_warm_start_from_a_closed_model_keeps_its_closed_outputs_and_learns_the_rim(open_pairs, tmp_path, capsys):
    closed = load_checkpoint("nmr-fish", rules="none")  # the network warm_start copies, without its rules
    model = build_model(TrainConfig(model_kwargs={"boundary": True}, init="nmr-fish"))
    first = model.edge_feature_embedding.mlp.layer_in.weight
    assert first.shape[1] == closed.edge_feature_embedding.mlp.layer_in.weight.shape[1] + 1
    assert torch.equal(first[:, -1], torch.zeros(len(first)))  # the boundary flag's column starts at 0
    ico = trimesh.creation.icosphere(1)
    V, F = torch.as_tensor(ico.vertices, dtype=torch.float32), ico.faces
    with torch.no_grad():
        for ours, theirs in zip(model(V, F, levels=2), closed(V, F, levels=2)):
            assert torch.equal(ours, theirs)
    # the command line: --boundary builds NMR(boundary=True), --init starts it from the shipped model
    code = main(["train", str(open_pairs), "-o", str(tmp_path / "run"), "--epochs", "1", "--levels", "2",
                 "--boundary", "--init", "nmr-fish"])
    assert code == 0 and "best.pt" in capsys.readouterr().out
    trained = load_checkpoint(tmp_path / "run" / "best.pt")
    assert trained.boundary and trained.metadata["train_config"]["init"] == "nmr-fish"
    assert not torch.equal(trained.edge_feature_embedding.mlp.layer_in.weight[:, -1], first[:, -1])


def test_warm_start_refuses_another_network():
    with pytest.raises(CheckpointError, match="ns-fish: holds NeuralSubdivision, not the NMR being trained"):
        build_model(TrainConfig(init="ns-fish"))
    with pytest.raises(CheckpointError, match="holds NMR with features='p\\+l1\\+l2', not the features='p'"):
        build_model(TrainConfig(model_kwargs={"features": "p"}, init="nmr-fish"))
    with pytest.raises(CheckpointError, match="nmr-open: holds NMR with boundary=True, not the boundary=False"):
        build_model(TrainConfig(init="nmr-open"))
    with pytest.raises(CheckpointError, match="no such checkpoint"):
        build_model(TrainConfig(init="missing.pt"))
