"""Training (paper Sec. 4.4 and 5.1.3): the run of a :class:`~nmr_lite.training.config.TrainConfig`, batching over meshes, resume, DDP.

``nmr-lite train`` runs it; the settings, the paper's recipe by default, are
:mod:`nmr_lite.training.config`.

One training step runs the network once on a *batch* of K meshes joined into
one disjoint union (:func:`collate`), so a large data set does not cost one
Python call per mesh per step. The topology of every mesh is computed once
(it does not depend on positions); joining it into a batch is only index
offsetting, so batches are re-drawn every epoch. Gradients flow through the
geometry of earlier levels (level 2's descriptor depends on level 1's output):
that is the recursive refinement the paper trains, and it is kept.

A run writes into its folder: ``history.csv`` / ``history.json`` (losses per
level, train and validation, every epoch), ``best.pt`` (lowest validation
loss) and ``last.pt`` (both load with :func:`nmr_lite.load_checkpoint`; their
metadata name the epoch of their weights, the best epoch, the epochs run and
the epochs configured), and ``resume.pt`` (optimizer and scheduler state for
``resume=True``). With ``patience`` the run stops once validation has not
improved for that many epochs.

Under ``torchrun`` (``WORLD_SIZE`` set) the same code trains with
DistributedDataParallel: every rank takes its share of the meshes of each
epoch, gradients are averaged, and only rank 0 validates and writes files::

    python -m torch.distributed.run --nproc_per_node 2 -m nmr_lite.cli train DATA --val VAL -o RUN
"""

import csv
import errno
import hashlib
import io
import json
import os
import time
from contextlib import contextmanager
from dataclasses import asdict, fields
from importlib.metadata import version
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch
import torch.distributed as dist
from tqdm.auto import tqdm

from nmr_lite.arguments import ArgumentError, check_bool, check_path, check_paths
from nmr_lite.data.batches import collate, load_samples
from nmr_lite.checkpoints.files import CheckpointError, read_checkpoint, save_torch
from nmr_lite.checkpoints.format import save_checkpoint
from nmr_lite.checkpoints.resume import load_resume, read_resume
from nmr_lite.data.pairs import pair_files
from nmr_lite.nmr.loss import LOSSES, deep_supervision
from nmr_lite.mesh.checks import MeshError
from nmr_lite.mesh.files import WriteError, atomic_write, claim_output_folder
from nmr_lite.training.config import TrainConfig, build_model


class TrainingError(RuntimeError):
    """A run that cannot go on correctly (a loss that is not finite); the message names the epoch.

    Examples
    --------
    >>> str(TrainingError("epoch 3: training loss is not finite; lower lr or check the data"))
    'epoch 3: training loss is not finite; lower lr or check the data'
    """

# ---------------------------------------------------------------- data


def refuse_open_pairs(model, samples):
    """Refuse pairs with a boundary for a network without boundary support, naming the way out.

    :func:`train` calls it before the first step.

    Parameters
    ----------
    model : torch.nn.Module
        Open pairs need ``NMR(boundary=True)`` (``model_kwargs={"boundary": True}``).
    samples : list of nmr_lite.data.batches.Sample

    Raises
    ------
    MeshError
        Naming how many pairs are open and the first.

    Examples
    --------
    >>> from nmr_lite.data.batches import Sample
    >>> from nmr_lite.nmr.model import NMR
    >>> from nmr_lite.nmr.operators import level_operators
    >>> from nmr_lite.nmr.topology import subdivision_levels
    >>> F = np.array([[0, 1, 2]])  # one triangle: open
    >>> tri = Sample("tri", torch.eye(3), F, torch.zeros(6, 3), [level_operators(lv) for lv in subdivision_levels(F, 1)])
    >>> refuse_open_pairs(NMR(boundary=True), [tri])  # fine
    >>> refuse_open_pairs(NMR(), [tri])  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    nmr_lite.mesh.checks.MeshError: 1 training pair(s) have a boundary (first: tri): this network trains on closed meshes only; ...
    """
    open_pairs = [s.name for s in samples if s.topology and s.topology[0].used is not None]
    if open_pairs and not getattr(model, "boundary", False):
        raise MeshError(f"{len(open_pairs)} training pair(s) have a boundary (first: {open_pairs[0]}): this network "
                         "trains on closed meshes only; build NMR(boundary=True) (model_kwargs={'boundary': True}; "
                         "nmr-lite train --boundary)")


def data_fingerprint(folder):
    """Where the data came from and a SHA-256 of its ``.npz`` files (names and bytes), for checkpoints.

    :func:`train` stores it in every checkpoint and checks it on resume.

    Parameters
    ----------
    folder : str, Path, or list of them
        Folders and pair files (:func:`nmr_lite.data.pairs.pair_files`).

    Returns
    -------
    dict
        ``path`` (the resolved source, or a list of them), ``sha256`` and ``files``.

    Examples
    --------
    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> _ = (folder / "a.npz").write_bytes(b"")
    >>> data_fingerprint(folder)["sha256"][:12], data_fingerprint(folder)["files"]
    ('b122ffec6cf0', 1)
    """
    digest = hashlib.sha256()
    files = pair_files(folder)
    for f in files:
        digest.update(f.name.encode())
        digest.update(f.read_bytes())
    sources = [folder] if isinstance(folder, (str, Path)) else list(folder)
    paths = [str(Path(source).resolve()) for source in sources]
    return {"path": paths[0] if len(paths) == 1 else paths, "sha256": digest.hexdigest(), "files": len(files)}


def epoch_order(n, epoch, seed, rank=0, world=1):
    """The meshes one rank trains on in one epoch, in order: a seeded shuffle, sharded.

    Like ``torch.utils.data.DistributedSampler``: the shuffle depends only on
    ``(seed, epoch)``, is padded by wrapping around to a multiple of ``world``,
    and rank ``r`` takes every ``world``-th index from ``r``, so all ranks run
    the same number of steps. :func:`train` calls it every epoch.

    Returns
    -------
    (ceil(n / world),) int array

    Examples
    --------
    >>> ranks = [epoch_order(5, epoch=0, seed=0, rank=r, world=2) for r in (0, 1)]
    >>> [len(order) for order in ranks], sorted(set(np.concatenate(ranks).tolist()))  # one mesh twice, none left out
    ([3, 3], [0, 1, 2, 3, 4])
    >>> bool((epoch_order(5, 0, seed=0) == epoch_order(5, 0, seed=0)).all())  # the same (seed, epoch), the same order
    True
    """
    order = np.random.default_rng([seed, epoch]).permutation(n)
    total = -(-n // world) * world
    order = np.concatenate([order, order[: total - n]])
    return order[rank::world]


# ---------------------------------------------------------------- training


class TrainResult(NamedTuple):
    """What :func:`train` returns.

    Attributes
    ----------
    model : nn.Module
        The network after the last epoch (every rank), in eval mode.
    history : list of dict
        One row per epoch, as in ``history.json``.
    run_dir : Path
    best_epoch : int
        The epoch whose weights are in ``best.pt``.
    best_loss : float
        Its validation loss (training loss when there is no validation set).

    Examples
    --------
    >>> import tempfile, trimesh
    >>> from nmr_lite.data.pairs import make_training_set
    >>> ico, data = trimesh.creation.icosphere(1), tempfile.mkdtemp()
    >>> _ = make_training_set((ico.vertices, ico.faces), data, n_pairs=1, n_faces=20, levels=1, progress=False)
    >>> result = train(TrainConfig(epochs=2, levels=1), data, out_dir=Path(tempfile.mkdtemp()) / "run", progress=False)
    >>> [row["epoch"] for row in result.history], result.best_loss == min(row["train"] for row in result.history)
    ([1, 2], True)
    """

    model: torch.nn.Module
    history: list
    run_dir: Path
    best_epoch: int
    best_loss: float


@contextmanager
def _seeded(seed):
    """Seed torch's CPU generator and switch on deterministic algorithms; give the caller back both after.

    The network is initialised on the CPU (:func:`build_model`) and nothing
    else in a run draws random numbers (:func:`epoch_order` has its own
    generator), so the caller's random state is what it was before the run.
    """
    state, before = torch.get_rng_state(), torch.are_deterministic_algorithms_enabled()
    torch.default_generator.manual_seed(seed)
    torch.use_deterministic_algorithms(True, warn_only=True)
    try:
        yield
    finally:
        torch.set_rng_state(state)
        torch.use_deterministic_algorithms(before)


def _distributed(device):
    """``(rank, world, device, started)`` from torchrun's environment; starts the process group if needed."""
    world = int(os.environ.get("WORLD_SIZE", 1))
    if world == 1:
        return 0, 1, device, False
    started = not dist.is_initialized()
    if started:
        dist.init_process_group("nccl" if device == "cuda" else "gloo")
    if device == "cuda":
        device = f"cuda:{int(os.environ.get('LOCAL_RANK', 0))}"
        torch.cuda.set_device(device)
    return dist.get_rank(), world, device, started


def run_epoch(model, batches, loss, levels, optimizer=None, *, precision="float32", level_weights=()):
    """One pass over ``batches``; a training step per batch when ``optimizer`` is given.

    Without ``optimizer``, no gradients (validation); ``loss`` is a value of
    :data:`nmr_lite.nmr.loss.LOSSES`; ``precision`` is :attr:`TrainConfig.precision`
    (``"bfloat16"``: the forward pass under ``torch.autocast``, the loss
    outside it); ``level_weights`` is :attr:`TrainConfig.level_weights`, the
    weights of the levels' losses in the step's sum. :func:`train` calls it.

    Returns
    -------
    (levels + 1,) float64 tensor
        Sum over meshes of each level's loss (unweighted), then the mesh count.

    Examples
    --------
    >>> V, F = torch.eye(4, 3), np.array([[3, 1, 0], [3, 0, 2], [3, 2, 1], [0, 1, 2]])  # a tetrahedron
    >>> from nmr_lite.data.batches import Sample
    >>> from nmr_lite.nmr.model import NMR
    >>> from nmr_lite.nmr.operators import level_operators
    >>> from nmr_lite.nmr.topology import subdivision_levels
    >>> tet = Sample("tet", V, F, torch.zeros(10, 3), [level_operators(lv) for lv in subdivision_levels(F, 1)])
    >>> totals = run_epoch(NMR(), [collate([tet, tet])], LOSSES["charbonnier"], levels=1)
    >>> tuple(totals.shape), totals[-1].item()  # level 1's loss summed over 2 meshes, then 2
    ((2,), 2.0)
    """
    totals = torch.zeros(levels + 1, dtype=torch.float64)
    for batch in batches:
        with torch.set_grad_enabled(optimizer is not None):
            with torch.autocast(batch.V.device.type, dtype=torch.bfloat16, enabled=precision == "bfloat16"):
                pred = model(batch.V, batch.F, levels, topology=batch.topology)
            total, per_level = deep_supervision(pred, batch.gt, loss, batch.weights, level_weights or None)  # eq. 11
        if optimizer is not None:
            optimizer.zero_grad()
            total.backward()
            optimizer.step()
        totals += torch.cat([torch.stack(per_level).detach().cpu().double() * batch.size,
                             torch.tensor([batch.size], dtype=torch.float64)])
    return totals


def _means(totals, prefix, level_weights=()):
    """A history row's losses: the levels' mean losses summed with ``level_weights`` (all 1 if ``()``), then each."""
    per_level = (totals[:-1] / totals[-1]).tolist()
    total = sum(w * v for w, v in zip(level_weights, per_level)) if level_weights else sum(per_level)
    return {prefix: total, **{f"{prefix}_L{l}": v for l, v in enumerate(per_level, 1)}}


def write_history(run_dir, history, overwrite=True):
    """Write the loss history as ``history.json`` and ``history.csv`` in ``run_dir`` (each atomically).

    ``overwrite=False`` claims both names by exclusive creation
    (:func:`nmr_lite.mesh.files.atomic_write`), as a new run's first epoch does.
    :func:`train` calls it every epoch.

    Examples
    --------
    >>> import tempfile
    >>> run = Path(tempfile.mkdtemp())
    >>> write_history(run, [{"epoch": 1, "train": 0.5}, {"epoch": 2, "train": 0.25}])
    >>> (run / "history.csv").read_text().splitlines()
    ['epoch,train', '1,0.5', '2,0.25']
    """
    run_dir = Path(run_dir)
    atomic_write(run_dir / "history.json", json.dumps(history, indent=1).encode(), overwrite)
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=list(history[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(history)
    atomic_write(run_dir / "history.csv", text.getvalue().encode(), overwrite)


def _checkpoint_metadata(config, data, epoch, loss_value, best_epoch, epochs_run):
    """A checkpoint's metadata: weights of ``epoch``, the run's best epoch so far, the epochs run and configured."""
    return {"train_config": asdict(config), "data": data, "epoch": epoch, "best_epoch": best_epoch,
            "epochs_run": epochs_run, "epochs_configured": config.epochs, "seed": config.seed, "loss": loss_value,
            "nmr_lite_version": version("nmr_lite"), "torch_version": str(torch.__version__),
            "torch_threads": torch.get_num_threads()}


def _resume_state(run_dir, config, data):
    """Load ``resume.pt`` (every field checked) and check it belongs to the same run (all settings but ``epochs``, ``patience`` and ``device``)."""
    path = Path(run_dir) / "resume.pt"
    if not path.is_file():
        raise CheckpointError(f"{path}: nothing to resume (no resume.pt in the run folder)")
    state = read_resume(path)
    saved = state["train_config"]
    for f in fields(TrainConfig):
        before = saved.get(f.name, f.default)  # a field added since the run started has its default
        if f.name not in ("epochs", "patience", "device") and before != getattr(config, f.name):
            raise ArgumentError(f"{path}: run was trained with {f.name}={before!r}, "
                             f"resuming with {getattr(config, f.name)!r}")
    def contents(fingerprints):  # what the data is, not where it lies: a moved folder still resumes
        return {split: d and (d["sha256"], d["files"]) for split, d in fingerprints.items()}

    if contents(state["data"]) != contents(data):
        raise ArgumentError(f"{path}: run was trained on other data ({state['data']['train']['path']}, "
                         f"sha256 {state['data']['train']['sha256'][:12]}); the data changed")
    return state


def _patience_ran_out(config, epochs_run, best_epoch):
    """Whether ``config.patience`` epochs have passed since the best one (never with patience 0)."""
    return config.patience > 0 and epochs_run - best_epoch >= config.patience


def _record_epochs_run(path, epochs_run):
    """Write into ``best.pt`` how many epochs the run has run (its weights stay those of the best epoch)."""
    ckpt = read_checkpoint(path)
    ckpt["metadata"]["epochs_run"] = epochs_run
    save_torch(path, ckpt)


RUN_FILES = ("best.pt", "last.pt", "resume.pt", "history.csv", "history.json")
"""What a run writes into its folder."""


def _claim_run_folder(run_dir, resume, overwrite):
    """Refuse to write over an earlier run unless asked to; with ``overwrite``, clear its files first."""
    claim_output_folder(run_dir, (), overwrite)  # a file, or a folder that cannot be written, is refused here
    existing = [name for name in RUN_FILES if (Path(run_dir) / name).exists()]
    if not existing or resume:
        return
    if not overwrite:
        raise WriteError(errno.EEXIST, f"{run_dir}: already holds a training run ({', '.join(existing)}); pass "
                         "--overwrite (overwrite=True) to replace it, or --resume to continue it")
    for name in existing:
        (Path(run_dir) / name).unlink()


def train(config, train_dir, val_dir=None, out_dir="run", resume=False, progress=True, *, overwrite=False,
          on_epoch=None):
    """Train a network on a folder of training pairs.

    Parameters
    ----------
    config : TrainConfig
    train_dir : str, Path, or list of them
        Folder of ``.npz`` training pairs (:mod:`nmr_lite.data.pairs`), or several
        folders and pair files (:func:`nmr_lite.data.pairs.pair_files`).
    val_dir : str, Path, or list of them, optional
        Folder(s) of validation pairs; ``best.pt`` keeps the epoch of lowest
        validation loss. Without it, the lowest training loss decides.
    out_dir : str or Path
        The run folder (created).
    resume : bool
        Continue the run in ``out_dir`` from its ``resume.pt`` up to
        ``config.epochs`` (or until ``config.patience`` stops it); the result
        equals an uninterrupted run.
    progress : bool
        Show a tqdm bar with the current losses.
    overwrite : bool
        Replace a run already in ``out_dir``; without it (and without
        ``resume``) an earlier run there is an error, never lost.
    on_epoch : callable, optional
        Called with the history (list of dict) after every epoch's files are
        written, on rank 0 (to draw the loss curves while it trains, say).

    Returns
    -------
    TrainResult

    Raises
    ------
    nmr_lite.arguments.ArgumentError
        For an argument or a config field of the wrong type or out of range
        (:meth:`TrainConfig.check`), ``device="cuda"`` without a GPU included.
        A resume with other settings or data is an ``ArgumentError`` too.
    MeshError
        For bad pairs (a folder without pairs, a pair file missing a field, or holding one
        of the wrong type, dtype or shape), and open pairs for a network without boundary
        support (:func:`refuse_open_pairs`).
    CheckpointError
        For ``resume=True`` without a usable ``resume.pt`` (every field of it is checked:
        :data:`nmr_lite.checkpoints.resume.RESUME_FIELDS`), or an ``init`` checkpoint that
        cannot start this network.
    nmr_lite.mesh.files.WriteError
        For an earlier run in ``out_dir`` (``errno.EEXIST``), or an ``out_dir`` that is a
        file or cannot be written.
    TrainingError
        For a loss that is not finite.

    Examples
    --------
    >>> import tempfile, trimesh
    >>> from nmr_lite.data.pairs import make_training_set
    >>> ico, data, run = trimesh.creation.icosphere(1), tempfile.mkdtemp(), Path(tempfile.mkdtemp()) / "run"
    >>> _ = make_training_set((ico.vertices, ico.faces), data, n_pairs=1, n_faces=20, levels=1, progress=False)
    >>> result = train(TrainConfig(epochs=1, levels=1), data, out_dir=run, progress=False)  # one 20-face pair
    >>> result.best_epoch, sorted(path.name for path in run.iterdir())
    (1, ['best.pt', 'history.csv', 'history.json', 'last.pt', 'resume.pt'])
    """
    if not isinstance(config, TrainConfig):
        raise ArgumentError(f"config must be a TrainConfig, got {type(config).__name__}")
    config.check()
    train_dir = check_paths("train_dir", train_dir)
    val_dir = None if val_dir is None else check_paths("val_dir", val_dir)
    run_dir = check_path("out_dir", out_dir)
    resume, progress, overwrite = (check_bool(name, value) for name, value in
                                   (("resume", resume), ("progress", progress), ("overwrite", overwrite)))
    if on_epoch is not None and not callable(on_epoch):
        raise ArgumentError(f"on_epoch must be callable or None, got {type(on_epoch).__name__}")
    rank, world, device, started = _distributed(config.device)
    loss = LOSSES[config.loss]
    try:
        with _seeded(config.seed):
            train_set = load_samples(train_dir, config.levels, device, config.adaptive)
            val_set, val_batches = [], []
            if val_dir is not None and rank == 0:
                val_set = load_samples(val_dir, config.levels, device, config.adaptive)
                val_batches = [collate(val_set[i:i + config.batch_meshes])
                               for i in range(0, len(val_set), config.batch_meshes)]
            data = {"train": data_fingerprint(train_dir),
                    "val": data_fingerprint(val_dir) if val_dir is not None else None}
            model = build_model(config).to(device)
            refuse_open_pairs(model, train_set + val_set)
            optimizer = torch.optim.Adam(model.parameters(), lr=config.lr)
            scheduler = torch.optim.lr_scheduler.StepLR(optimizer, config.step, config.gamma)
            history, best_epoch, best_loss, start = [], 0, float("inf"), 0
            if resume:
                state = _resume_state(run_dir, config, data)
                load_resume(run_dir / "resume.pt", state, model, optimizer, scheduler)
                history, best_epoch, best_loss, start = (state["history"], state["best_epoch"],
                                                         state["best_loss"], state["epochs_done"])
            net = torch.nn.parallel.DistributedDataParallel(model) if world > 1 else model
            stop = torch.tensor([float(_patience_ran_out(config, start, best_epoch))], device=device)
            if rank == 0:
                _claim_run_folder(run_dir, resume, overwrite)
                run_dir.mkdir(parents=True, exist_ok=True)
            bar = tqdm(range(start, config.epochs), initial=start, total=config.epochs,
                       desc=f"train {config.model}", disable=not progress or rank != 0)
            for epoch in bar:
                if world > 1:
                    dist.broadcast(stop, 0)  # rank 0 validates, so it decides when to stop early
                if stop.item():
                    break
                tic = time.perf_counter()
                order = epoch_order(len(train_set), epoch, config.seed, rank, world)
                batches = (collate([train_set[i] for i in order[j:j + config.batch_meshes]])
                           for j in range(0, len(order), config.batch_meshes))
                model.train()
                totals = run_epoch(net, batches, loss, config.levels, optimizer, precision=config.precision,
                                   level_weights=config.level_weights)
                if world > 1:
                    dist.all_reduce(totals)
                if not torch.isfinite(totals).all():
                    raise TrainingError(f"epoch {epoch + 1}: training loss is not finite; lower lr or check the data")
                row = {"epoch": epoch + 1, "lr": optimizer.param_groups[0]["lr"],
                       **_means(totals, "train", config.level_weights)}
                scheduler.step()
                if rank != 0:
                    continue
                if val_batches:
                    model.eval()
                    row.update(_means(run_epoch(model, val_batches, loss, config.levels, precision=config.precision),
                                      "val", config.level_weights))
                row["seconds"] = time.perf_counter() - tic
                history.append(row)
                score = row["val"] if val_batches else row["train"]
                bar.set_postfix(loss=f"{row['train']:.3g}", **({"val": f"{row['val']:.3g}"} if val_batches else {}))
                replace = resume or epoch > start  # a new run claims its files: of two runs in one folder, one writes
                if score < best_loss:
                    best_epoch, best_loss = epoch + 1, score
                    save_checkpoint(run_dir / "best.pt", model, replace,
                                    **_checkpoint_metadata(config, data, epoch + 1, score, best_epoch, epoch + 1))
                meta = _checkpoint_metadata(config, data, epoch + 1, score, best_epoch, epoch + 1)
                save_checkpoint(run_dir / "last.pt", model, replace, **meta)
                save_torch(run_dir / "resume.pt", {
                    "model": model.state_dict(), "optimizer": optimizer.state_dict(),
                    "scheduler": scheduler.state_dict(), "history": history, "best_loss": best_loss,
                    "epochs_done": epoch + 1, **meta}, replace)
                if best_epoch != epoch + 1:
                    _record_epochs_run(run_dir / "best.pt", epoch + 1)
                stop[0] = float(_patience_ran_out(config, epoch + 1, best_epoch))
                write_history(run_dir, history, replace)
                if on_epoch is not None:
                    on_epoch(history)
    finally:
        if started:
            dist.destroy_process_group()
    return TrainResult(model.eval(), history, run_dir, best_epoch, best_loss)
