import json
import os
import random
import socket

import matplotlib
import numpy as np
import pytest
import torch
import torch.multiprocessing as mp
import trimesh
from scipy.spatial.transform import Rotation

from nmr_lite import load_checkpoint, save_mesh
from nmr_lite.ablations import run_ablations, variant_config
from nmr_lite.cli import main
from nmr_lite.batches import collate, load_samples
from nmr_lite.data import save_pair, TrainingPair
from nmr_lite.mesh import MeshError
from nmr_lite.topology import subdivision_levels
from nmr_lite.train import (
    TrainConfig,
    build_model,
    epoch_order,
    quick_config,
    train,
)
from nmr_lite.viz import plot_history

matplotlib.use("Agg")


def ellipsoid_pair(name, seed, levels=2):
    """Icosphere (20 or 80 faces) mapped to a random ellipsoid; ground truth = midpoints pushed onto it."""
    rng = np.random.default_rng(seed)
    ico = trimesh.creation.icosphere(seed % 2)
    V = ico.vertices
    for level in subdivision_levels(ico.faces, levels):
        mid = V[level.edges].mean(axis=1)
        V = np.concatenate([V, mid / np.linalg.norm(mid, axis=1, keepdims=True)])
    A = np.diag(rng.uniform(0.5, 1.5, 3)) @ Rotation.random(random_state=seed).as_matrix()
    return TrainingPair(name, (ico.vertices @ A.T).astype(np.float32), ico.faces, (V @ A.T).astype(np.float32), levels)


def write_set(folder, n, seed=0):
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        save_pair(folder / f"e{i}.npz", ellipsoid_pair(f"e{i}", seed + i))
    return folder


@pytest.fixture(autouse=True)
def one_thread():
    """Tiny meshes train several times faster on one thread than on two busy cores."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture
def data(tmp_path):
    return write_set(tmp_path / "train", 4), write_set(tmp_path / "val", 2, seed=100)


def small(**overrides):
    return TrainConfig(**{"epochs": 2, "step": 1, "levels": 2, "batch_meshes": 2, "lr": 0.005, **overrides})


def weights(model):
    return {k: v.clone() for k, v in model.state_dict().items()}


def same(a, b):
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_collate_joins_meshes_into_one_disjoint_union(data):
    samples = load_samples(data[0], 2)[:3]
    batch = collate(samples)
    for mine, direct in zip((ops.level for ops in batch.topology), subdivision_levels(batch.F, 2)):  # the union's own
        assert np.array_equal(mine.edges, direct.edges) and mine.n_coarse == direct.n_coarse
        assert np.array_equal(np.unique(np.sort(mine.faces, axis=1), axis=0), np.unique(np.sort(direct.faces, axis=1), axis=0))
    for l, ops in enumerate(batch.topology):  # every mesh's own topology, read through the union's gt
        for key in ("edges", "faces", "flaps"):  # the same elements, as rows of vertex positions
            union = batch.gt[torch.as_tensor(getattr(ops.level, key))].flatten(1).numpy()
            own = torch.cat([s.gt[torch.as_tensor(getattr(s.topology[l].level, key))] for s in samples])
            own = own.flatten(1).numpy()
            assert len(union) == len(own) and np.array_equal(np.unique(union, axis=0), np.unique(own, axis=0)), key
        sizes = [s.topology[l].level.n_coarse + len(s.topology[l].level.edges) for s in samples]
        expected = torch.cat([torch.full((n,), 1 / (3 * n)) for n in sizes])  # 1 / (K nV_l(k))
        torch.testing.assert_close(batch.weights[l].sort().values, expected.sort().values)


@pytest.mark.parametrize("kind, levels", [("nmr", 1), ("ns", 2)])
def test_one_forward_on_a_batch_equals_one_per_mesh(data, kind, levels):
    # NMR over one level only: from level 2 on, float rounding in bigger matrix products can flip the
    # exact longest-edge ties between the two halves of a split edge (docs/reference.md, Tie-breaking) and so the frame.
    # Neural subdivision has no such ties and recomputes its edges from the faces, so two levels
    # check that the union numbers new vertices as subdivision_levels would.
    samples = load_samples(data[0], levels)[:3]
    torch.manual_seed(0)
    model = build_model(TrainConfig(model=kind))
    with torch.no_grad():  # each mesh's own refinement as its "ground truth"
        samples = [s._replace(gt=model(s.V, s.F, levels, topology=s.topology)[-1]) for s in samples]
        batch = collate(samples)
        union = model(batch.V, batch.F, levels, topology=batch.topology)[-1]
    torch.testing.assert_close(union, batch.gt, rtol=0, atol=1e-5)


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
    assert best.metadata["epochs_done"] == result.best_epoch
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


@pytest.mark.parametrize("kind", ["nmr", "ns"])
def test_bfloat16_trains_in_mixed_precision_and_repeats_bit_for_bit(data, tmp_path, kind):
    exact = train(small(epochs=3, model=kind), *data, tmp_path / "fp32", progress=False)
    a = train(small(epochs=3, model=kind, precision="bfloat16"), *data, tmp_path / "a", progress=False)
    b = train(small(epochs=3, model=kind, precision="bfloat16"), *data, tmp_path / "b", progress=False)
    assert same(weights(a.model), weights(b.model)) and [r["val"] for r in a.history] == [r["val"] for r in b.history]
    assert all(v.dtype == torch.float32 for v in weights(a.model).values())  # float32 weights, bfloat16 products
    assert not same(weights(a.model), weights(exact.model))  # the products really ran in bfloat16
    for mixed, full in zip(a.history, exact.history):  # ... and learn what float32 learns, to bfloat16's rounding
        assert mixed["train"] == pytest.approx(full["train"], rel=0.05)
        assert mixed["val"] == pytest.approx(full["val"], rel=0.05)
    assert a.history[-1]["train"] < a.history[0]["train"]
    assert load_checkpoint(tmp_path / "a" / "best.pt").metadata["train_config"]["precision"] == "bfloat16"
    train(small(epochs=1, model=kind, precision="bfloat16"), *data, tmp_path / "split", progress=False)
    resumed = train(small(epochs=3, model=kind, precision="bfloat16"), *data, tmp_path / "split", resume=True,
                    progress=False)
    assert same(weights(resumed.model), weights(a.model))  # --resume continues exactly in bfloat16 too
    with pytest.raises(ValueError, match="precision='bfloat16', resuming with 'float32'"):
        train(small(epochs=4, model=kind), *data, tmp_path / "split", resume=True, progress=False)
    with pytest.raises(ValueError, match="unknown precision 'float16'"):
        train(small(precision="float16"), *data, tmp_path / "c", progress=False)


def test_resume_continues_exactly(data, tmp_path):
    straight = train(small(epochs=4), *data, tmp_path / "straight", progress=False)
    train(small(epochs=2), *data, tmp_path / "split", progress=False)
    resumed = train(small(epochs=4), *data, tmp_path / "split", resume=True, progress=False)
    assert same(weights(straight.model), weights(resumed.model))
    assert [r["train"] for r in straight.history] == [r["train"] for r in resumed.history]
    with pytest.raises(ValueError, match="lr=0.005"):
        train(small(epochs=6, lr=0.1), *data, tmp_path / "split", resume=True, progress=False)
    save_pair(data[0] / "e9.npz", ellipsoid_pair("e9", 9))
    with pytest.raises(ValueError, match="the data changed"):
        train(small(epochs=6), *data, tmp_path / "split", resume=True, progress=False)
    with pytest.raises(FileNotFoundError, match="nothing to resume"):
        train(small(), *data, tmp_path / "never", resume=True, progress=False)


def test_bad_data_and_config_are_named(data, tmp_path):
    with pytest.raises(MeshError, match="e0.npz: ground truth for 2 levels, training asks for 3"):
        train(small(levels=3), *data, tmp_path / "run", progress=False)
    with pytest.raises(ValueError, match="unknown loss"):
        train(small(loss="l1"), *data, tmp_path / "run", progress=False)
    with pytest.raises(ValueError, match="batch_meshes must be at least 1"):
        train(small(batch_meshes=0), *data, tmp_path / "run", progress=False)


def test_cli_trains_with_l2_and_average_pooling(data, tmp_path, capsys):
    run = tmp_path / "cli"
    args = ["train", str(data[0]), "--val", str(data[1]), "-o", str(run), "--epochs", "1", "--levels", "1",
            "--loss", "l2", "--aggregation", "average", "--batch-meshes", "3"]
    assert main(args) == 0
    model = load_checkpoint(run / "best.pt")
    assert model.config["aggregation"] == "average" and model.metadata["train_config"]["loss"] == "l2"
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


def _ddp_worker(rank, port, data, out):
    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), WORLD_SIZE="2", RANK=str(rank),
                      LOCAL_RANK=str(rank))
    torch.set_num_threads(1)
    result = train(small(epochs=2), data[0], data[1], out / "run", progress=False)
    torch.save(result.model.state_dict(), out / f"rank{rank}.pt")


def test_ddp_replicas_stay_identical(data, tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    # spawn, as torchrun starts fresh processes: a forked child can hang in a thread pool (OpenMP, the sparse
    # products of nmr_lite.operators) that the parent had started
    mp.start_processes(_ddp_worker, args=(port, data, tmp_path), nprocs=2, start_method="spawn")
    r0, r1 = (torch.load(tmp_path / f"rank{r}.pt", weights_only=True) for r in range(2))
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
    with pytest.raises(ValueError, match="unknown ablation tables"):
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
