"""The paper's ablations (Sec. 6, Tables 5-7) in small: train every variant, score it, write the tables.

Each variant is the paper's NMR with one switch changed: the input features
(Table 5), the feature aggregation (Table 6) or the loss (Table 7). All train
with the same shorter schedule (60 epochs, lr halved every 20 by default) on
the same training pairs, and are scored on a benchmark folder
(``NAME_coarse.*`` / ``NAME_gt.*``, :mod:`nmr_lite.evaluation.benchmark`) at one level.
The default NMR ("Ours") appears in all three tables and is trained once::

    nmr-lite ablations data_small/fish_train --val data_small/fish_val \\
        --test data_small/test -o runs/ablations [--epochs 60 --step 20 --tables loss]

Writes ``ablations.md`` (the three tables), per table the benchmark's report
folder, and per variant its run folder under ``runs/``.
"""

from dataclasses import replace
from pathlib import Path

from nmr_lite.arguments import ArgumentError
from nmr_lite.evaluation.benchmark import markdown_table, run_benchmark
from nmr_lite.mesh.files import atomic_write
from nmr_lite.training.train import train
from nmr_lite.training.config import TrainConfig

OURS = {}
"""The paper's NMR: p+l1+l2 features, graph attention aggregation, Charbonnier loss."""

TABLES = {
    "features": ("Table 5 Ablation on different input features", {
        "MeshCNN": {"features": "meshcnn"},
        "PointNet (p)": {"features": "p"},
        "Neural subdivision (p & l1)": {"features": "p+l1"},
        "Ours (p & l1 & l2)": OURS,
    }),
    "aggregation": ("Table 6 Ablation on different feature aggregation methods", {
        "Average pooling": {"aggregation": "average"},
        "Max pooling": {"aggregation": "max"},
        "Concatenation&MLP": {"aggregation": "concat"},
        "Ours (graph attention)": OURS,
    }),
    "loss": ("Table 7 Ablation on different loss functions", {
        "L2": {"loss": "l2"},
        "Charbonnier": OURS,
    }),
}
"""Table name -> (caption, {row label: what differs from NMR}); ``loss`` is a training setting,
everything else goes to the network."""


SHORT_SCHEDULE = {"epochs": 60, "step": 20, "levels": 3, "batch_meshes": 4}
"""The default shared settings: lr halved every 20 of 60 epochs (the paper's is 100 of 500)."""


def variant_config(base, change):
    """``base`` with one ablation switch changed (``loss`` or a model keyword).

    :func:`run_ablations` builds every variant with it.

    Parameters
    ----------
    base : nmr_lite.training.config.TrainConfig
    change : dict
        One row of :data:`TABLES`: ``{"loss": ...}`` or network keywords.

    Returns
    -------
    nmr_lite.training.config.TrainConfig
        A copy; ``base`` is unchanged.

    Examples
    --------
    >>> base = TrainConfig(**SHORT_SCHEDULE)
    >>> variant_config(base, {"loss": "l2"}).loss, variant_config(base, {"aggregation": "max"}).model_kwargs
    ('l2', {'aggregation': 'max'})
    >>> base.loss, base.model_kwargs
    ('charbonnier', {})
    """
    change = dict(change)
    loss = change.pop("loss", base.loss)
    return replace(base, loss=loss, model_kwargs={**base.model_kwargs, **change})


def _slug(change):
    """A file-name-safe name of a variant: ``ours``, ``features-p+l1``, ``loss-l2``, ..."""
    return "-".join(f"{k}-{v}" for k, v in sorted(change.items())) or "ours"


def run_ablations(train_dir, val_dir, test_dir, out_dir, base=None, *, tables=tuple(TABLES), eval_level=3,
                  n_samples=100_000, progress=True):
    """Train and score the variants of the chosen tables; write them as Markdown.

    Parameters
    ----------
    train_dir, val_dir : str or Path
        Training and validation pairs (``.npz``, :mod:`nmr_lite.data.pairs`); ``val_dir`` may be None.
    test_dir : str or Path
        Benchmark folder of ``NAME_coarse.*`` / ``NAME_gt.*`` meshes.
    out_dir : str or Path
    base : TrainConfig, optional
        The settings every variant shares (the schedule, levels, batch, seed,
        device); each variant changes one switch of it. By default the shorter
        schedule of :data:`SHORT_SCHEDULE`.
    tables : sequence of {"features", "aggregation", "loss"}
    eval_level : int
        Level scored (the paper scores level 3).
    n_samples : int
        Surface samples per mesh for the metrics.
    progress : bool

    Returns
    -------
    dict
        Table name -> Markdown (caption and table); all of them also in ``out_dir/ablations.md``.

    Raises
    ------
    nmr_lite.arguments.ArgumentError
        For an unknown table name (before anything is trained).

    ``nmr-lite ablations`` runs it.

    Examples
    --------
    Every run trains networks (minutes), so this example only shows what a
    table trains, and the check that comes first:

    >>> TABLES["loss"]
    ('Table 7 Ablation on different loss functions', {'L2': {'loss': 'l2'}, 'Charbonnier': {}})
    >>> run_ablations("train", None, "test", "out", tables=["losses"])
    Traceback (most recent call last):
        ...
    nmr_lite.arguments.ArgumentError: unknown ablation tables ['losses']; choose from ['features', 'aggregation', 'loss']
    """
    base = base or TrainConfig(**SHORT_SCHEDULE)
    epochs, step, device = base.epochs, base.step, base.device
    unknown = set(tables) - set(TABLES)
    if unknown:
        raise ArgumentError(f"unknown ablation tables {sorted(unknown)}; choose from {list(TABLES)}")
    out_dir = Path(out_dir)
    checkpoints = {}  # slug -> best.pt, each variant trained once even if several tables show it
    markdown = {}
    for name in tables:
        caption, rows = TABLES[name]
        for change in rows.values():
            slug = _slug(change)
            if slug not in checkpoints:
                run = out_dir / "runs" / slug
                train(variant_config(base, change), train_dir, val_dir, run, progress=progress)
                checkpoints[slug] = run / "best.pt"
        labelled = out_dir / "checkpoints"  # the benchmark labels a checkpoint by its file name
        paths = []
        for change in rows.values():
            path = labelled / f"{_slug(change)}.pt"
            atomic_write(path, checkpoints[_slug(change)].read_bytes())
            paths.append(path)
        result = run_benchmark(test_dir, paths, [eval_level], out_dir / name, n_samples=n_samples, device=device,
                               progress=progress)
        label_of = {_slug(change): label for label, change in rows.items()}
        summary = [{**s, "method": label_of[s["method"]]} for s in result.summary]
        markdown[name] = f"**{caption}** ({epochs} epochs, lr step {step}, trained on {Path(train_dir).name})\n\n" \
                         + markdown_table(summary, eval_level)
    text = "\n".join(markdown.values())
    atomic_write(out_dir / "ablations.md", text.encode("utf-8"))
    return markdown
