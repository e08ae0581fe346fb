"""Seconds per training epoch on this machine, against the number of meshes joined per step.

    python benchmarks/bench_train.py                                  # 200 meshes, batches 1, 8, 32
    python benchmarks/bench_train.py --meshes 12 --batch 1 4 12       # a fish-sized set
    python benchmarks/bench_train.py --data data_small/fish_train      # real pairs instead
    python benchmarks/bench_train.py --data data_small/fish_train --batch 1 --precision float32 bfloat16 --repeat 3
    python benchmarks/bench_train.py --data data_small/fish_train --batch 1 --channels 64 128   # a wider filter's cost
    python benchmarks/bench_train.py --data data_small/fish_train --val data_small/fish_val --target nmr-fish \
        --epochs 500 --patience 30 --batch 1 --threads 1 --precision bfloat16   # time to the shipped model's loss

Synthetic pairs: a bumpy icosphere decimated to about ``--faces`` faces by
libigl (irregular valences, like real coarse meshes); the ground truth is the
midpoint subdivision plus noise (its values do not change the cost). Every
setting trains ``--epochs`` epochs with the paper's recipe (no validation set)
and prints the median wall-clock seconds per epoch, the CPU seconds per epoch
(``time.process_time``, the whole run divided by its epochs: on a shared machine
this is the figure that does not depend on what else runs; with ``--threads 1``
it is what an idle core would take), the CPU microseconds per supervised vertex
(every vertex of levels 1..L of every pair: comparable across data sets) and
the wall time extrapolated to 500 epochs. Several ``--precision`` values
(:attr:`nmr_lite.training.config.TrainConfig.precision`), ``--channels`` (NMR's width) and ``--repeat`` take turns, so
on a shared machine their ratio is measured under the same load.

With ``--target MODEL`` (and ``--val``) it trains the recipe once per setting,
``--patience`` stopping it, and prints when the validation loss first reached
that of ``MODEL`` (a shipped name or checkpoint) on the same validation pairs:
the epoch, the wall seconds and the CPU seconds from the start of training,
and where the run's best epoch came.
"""

import argparse
import itertools
import statistics
import tempfile
import time
from pathlib import Path

import igl
import numpy as np
import torch
import trimesh

from nmr_lite.data.batches import collate, load_samples
from nmr_lite.checkpoints.format import load_checkpoint
from nmr_lite.data.pairs import level_vertex_counts, load_training_set, save_pair, TrainingPair
from nmr_lite.nmr.loss import LOSSES
from nmr_lite.nmr.topology import subdivision_levels
from nmr_lite.training.train import run_epoch, train
from nmr_lite.training.config import PRECISIONS, TrainConfig


def synthetic_pair(seed, faces, levels):
    """A decimated bumpy sphere of about ``faces`` faces and a plausible ground truth."""
    rng = np.random.default_rng(seed)
    ico = trimesh.creation.icosphere(4)
    V = ico.vertices * (1 + 0.05 * rng.standard_normal((len(ico.vertices), 1)))
    V, F, _, _ = igl.decimate(np.asfortranarray(V), np.asfortranarray(ico.faces, dtype=np.int32), faces)
    F = np.asarray(F, dtype=np.int64)
    P = V
    for level in subdivision_levels(F, levels):
        P = np.concatenate([P, P[level.edges].mean(axis=1)])
    gt = P + 0.01 * rng.standard_normal(P.shape)
    return TrainingPair(f"s{seed}", V.astype(np.float32), F, gt.astype(np.float32), levels)


def validation_loss(model, val, levels, loss="charbonnier"):
    """A network's validation loss as :func:`nmr_lite.training.train.train` records it: eq. 11's levels, each a mean over the pairs, summed."""
    with torch.no_grad():
        totals = run_epoch(model.eval(), [collate([s]) for s in load_samples(val, levels)], LOSSES[loss], levels)
    return float((totals[:-1] / totals[-1]).sum())


def time_to_target(config, data, val, run_dir, target):
    """Train ``config`` and print when its validation loss first reached ``target``'s on ``val``."""
    goal = validation_loss(load_checkpoint(target), val, config.levels, config.loss)
    clocks = []  # (wall, CPU) seconds since the start, after every epoch
    start = time.perf_counter(), time.process_time()
    result = train(config, data, val, run_dir, progress=False, overwrite=True,
                   on_epoch=lambda h: clocks.append((time.perf_counter() - start[0], time.process_time() - start[1])))
    reached = next((k for k, row in enumerate(result.history) if row["val"] <= goal), None)
    where = ("never reached it" if reached is None else
             f"reached it at epoch {reached + 1}: {clocks[reached][0]:.0f} s wall, {clocks[reached][1]:.0f} CPU-s")
    print(f"{config.precision}: {target}'s validation loss {goal:.6f}; this run {where}; best epoch "
          f"{result.best_epoch} ({result.best_loss:.6f}) of {len(result.history)} run: {clocks[-1][0]:.0f} s wall, "
          f"{clocks[-1][1]:.0f} CPU-s in all", flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", type=int, default=200)
    parser.add_argument("--faces", type=int, default=500)
    parser.add_argument("--levels", type=int, default=3)
    parser.add_argument("--batch", type=int, nargs="+", default=[1, 8, 32])
    parser.add_argument("--epochs", type=int, default=2)
    parser.add_argument("--model", default="nmr", choices=["nmr", "ns"])
    parser.add_argument("--data", help="a folder of training pairs instead of synthetic ones")
    parser.add_argument("--device", default="cpu", choices=["cpu", "cuda"])
    parser.add_argument("--threads", type=int, help="torch intra-op threads (torch's default if omitted)")
    parser.add_argument("--precision", nargs="+", default=[TrainConfig.precision], choices=PRECISIONS,
                        help="TrainConfig.precision; several take turns")
    parser.add_argument("--channels", type=int, nargs="+", default=[None],
                        help="NMR's hidden width (the network's default if omitted); several take turns")
    parser.add_argument("--repeat", type=int, default=1, help="measure every setting this many times, in turn")
    parser.add_argument("--val", help="a folder of validation pairs, validated every epoch as in the recipe")
    parser.add_argument("--target", help="a shipped name or checkpoint: time the training to its validation loss")
    parser.add_argument("--patience", type=int, default=0, help="TrainConfig.patience (with --target)")
    args = parser.parse_args()
    if args.target and not args.val:
        parser.error("--target needs --val: the validation pairs both losses are measured on")
    if args.threads:
        torch.set_num_threads(args.threads)
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(args.data) if args.data else Path(tmp) / "pairs"
        if not args.data:
            data.mkdir()
            tic = time.perf_counter()
            for i in range(args.meshes):
                save_pair(data / f"s{i:04d}.npz", synthetic_pair(i, args.faces, args.levels))
            print(f"made {args.meshes} synthetic pairs of ~{args.faces} faces in {time.perf_counter() - tic:.1f} s")
        n = len(list(data.glob("*.npz")))
        # supervised vertices per epoch: every vertex of every level 1..L of every pair (eq. 11 sums them)
        supervised = sum(sum(level_vertex_counts(len(p.V), len(p.F), args.levels)[1:]) for p in load_training_set(data))
        print(f"{n} meshes, L={args.levels}, {supervised:,} supervised vertices per epoch, model {args.model}, "
              f"device {args.device}, torch threads {torch.get_num_threads()}, torch {torch.__version__}, "
              f"validation {args.val or 'none'}")
        if not args.target:
            print(f"{'precision':>9} {'channels':>8} {'meshes/step':>11} {'wall s/epoch':>12} {'CPU s/epoch':>11} {'CPU us/vertex':>13} "
                  f"{'wall ms/mesh':>12} {'500 epochs':>10}")
        for _, precision, width, k in itertools.product(range(args.repeat), args.precision, args.channels, args.batch):
            config = TrainConfig(model=args.model, epochs=args.epochs, levels=args.levels, batch_meshes=k,
                                 device=args.device, precision=precision, patience=args.patience,
                                 model_kwargs={} if width is None else {"channels": width})
            if args.target:
                time_to_target(config, data, args.val, Path(tmp) / "run", args.target)
                continue
            cpu = time.process_time()
            result = train(config, data, args.val, Path(tmp) / "run", progress=False, overwrite=True)
            cpu = (time.process_time() - cpu) / args.epochs
            wall = statistics.median(row["seconds"] for row in result.history)
            print(f"{precision:>9} {width or 'default':>8} {k:>11} {wall:>12.2f} {cpu:>11.2f} {1e6 * cpu / supervised:>13.2f} "
                  f"{1000 * wall / n:>12.1f} {500 * wall / 3600:>9.2f}h", flush=True)


if __name__ == "__main__":
    main()
