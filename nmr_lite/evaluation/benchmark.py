"""A Table-2-style benchmark: refine coarse meshes with many methods, score them.

A folder of pairs ``NAME_coarse.*`` / ``NAME_gt.*`` is refined by every method (a classic scheme of
:data:`~nmr_lite.baselines.subdivision.SCHEMES` or a checkpoint), every level asked for is scored by
:func:`~nmr_lite.evaluation.metrics.evaluate`, and the means are written as the paper's tables (best in bold),
with the sharpness figures and, when some ground truth is open, the rim figures; CSVs and plots beside them.
``nmr-lite eval`` runs :func:`~nmr_lite.evaluation.benchmark.run_benchmark`. The metrics: ``docs/reference.md``,
"Metrics".
"""

import csv
import io
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np
from matplotlib.figure import Figure  # draws to files without touching pyplot's backend
from tqdm.auto import tqdm

from nmr_lite.api import iter_refine
from nmr_lite.arguments import ArgumentError, check_bool, check_device, check_int, check_path
from nmr_lite.checkpoints.format import load_checkpoint
from nmr_lite.checkpoints.shipped import MADE_FOR, PRETRAINED
from nmr_lite.rules.layer import with_rules
from nmr_lite.mesh.checks import MeshError, validate_mesh
from nmr_lite.mesh.files import atomic_write, claim_output_folder
from nmr_lite.mesh.io import SUPPORTED_SUFFIXES, load_mesh
from nmr_lite.evaluation.metrics import METRICS, RIM, SHARPNESS, check_n_samples, evaluate
from nmr_lite.baselines.subdivision import SCHEMES, iter_subdivide

COLUMNS = (  # (metric key, table header, scale, higher is better)
    ("HD", "HD (x1e-2) ↓", 1e2, False),
    ("CD", "CD (x1e-6) ↓", 1e6, False),
    ("P2P", "P2P (x1e-6) ↓", 1e6, False),
    ("P2F", "P2F (x1e-6) ↓", 1e6, False),
    ("P2P_PSNR", "P2P-PSNR (dB) ↑", 1.0, True),
    ("P2F_PSNR", "P2F-PSNR (dB) ↑", 1.0, True),
    ("NE_feat", "NE feat (°) ↓", 1.0, False),
    ("NE_smooth", "NE smooth (°) ↓", 1.0, False),
    ("RIM_mean", "RIM mean (x1e-2) ↓", 1e2, False),
    ("RIM_max", "RIM max (x1e-2) ↓", 1e2, False),
)
"""The columns of the paper's Table 2, the sharpness and the rim figures, with the scale each is printed at.

A table shows the rim columns only when one of its methods has a rim figure (some ground truth is open)."""

clock = time.perf_counter
"""The clock of :func:`~nmr_lite.evaluation.benchmark.refine_timed`, in seconds (a test can replace it)."""

FIGURES = (*METRICS, *SHARPNESS, *RIM)
"""Every key of :func:`~nmr_lite.evaluation.metrics.evaluate`: the figures of a row, in column order."""

REPORT_FILES = ("per_mesh.csv", "table_L*.md", "table_L*.csv", "p2f_psnr_L*.png", "p2f_psnr_vs_level.png")
"""What :func:`~nmr_lite.evaluation.benchmark.write_report` writes into its folder (glob patterns)."""


class Method(NamedTuple):
    """A refinement method: a classic scheme by name, or a loaded network (made by ``resolve_methods``).

    Attributes
    ----------
    label : str
        The name in the tables.
    scheme : str or None
        A key of :data:`~nmr_lite.baselines.subdivision.SCHEMES`, or None for a network.
    model : torch.nn.Module or None
        A loaded network (NMR or neural subdivision), or None for a scheme.

    Examples
    --------
    >>> Method("loop", scheme="loop")
    Method(label='loop', scheme='loop', model=None)
    """

    label: str
    scheme: str | None = None
    model: object | None = None


class Benchmark(NamedTuple):
    """What :func:`~nmr_lite.evaluation.benchmark.run_benchmark` returns.

    Attributes
    ----------
    rows : list of dict
        One per (mesh, method, level): ``mesh, method, level``, the ``FIGURES`` (unscaled; a sharpness or rim
        figure may be None) and ``seconds`` (refinement from the coarse mesh to that level).
    summary : list of dict
        One per (level, method): the means over meshes, ``meshes`` their count.
    tables : dict
        ``level -> Markdown table``.
    files : list of Path
        Everything written.

    Examples
    --------
    >>> import tempfile, trimesh; from nmr_lite.mesh.io import save_mesh
    >>> folder = Path(tempfile.mkdtemp())
    >>> for name, detail in (("ball_coarse.obj", 0), ("ball_gt.obj", 2)):  # an icosahedron and a finer sphere
    ...     ico = trimesh.creation.icosphere(detail)
    ...     save_mesh(folder / name, ico.vertices, ico.faces)
    >>> result = run_benchmark(folder, ["midpoint"], [1, 2], folder / "out", n_samples=500, progress=False)
    >>> [(row["mesh"], row["level"]) for row in result.rows], sorted(result.tables)
    ([('ball', 1), ('ball', 2)], [1, 2])
    >>> all(path.is_file() for path in result.files)
    True
    """

    rows: list
    summary: list
    tables: dict
    files: list


def find_pairs(data_dir):
    """The ``(name, coarse, gt)`` triples (str, Path, Path) of a folder's ``NAME_coarse.EXT`` / ``NAME_gt.EXT`` pairs.

    Raises
    ------
    MeshError
        If the folder is missing or holds no pair, a coarse mesh has no ground truth, or a name has two.

    Examples
    --------
    >>> import tempfile, trimesh; from nmr_lite.mesh.io import save_mesh
    >>> folder, ico = Path(tempfile.mkdtemp()), trimesh.creation.icosphere(0)
    >>> save_mesh(folder / "ball_coarse.obj", ico.vertices, ico.faces)
    >>> save_mesh(folder / "ball_gt.ply", ico.vertices, ico.faces)
    >>> [(name, coarse.name, gt.name) for name, coarse, gt in find_pairs(folder)]
    [('ball', 'ball_coarse.obj', 'ball_gt.ply')]
    """
    data_dir = Path(data_dir)
    if not data_dir.is_dir():
        raise MeshError(f"{data_dir}: no such folder")
    meshes = [p for p in sorted(data_dir.iterdir()) if p.suffix.lower() in SUPPORTED_SUFFIXES]
    coarse = {p.stem[: -len("_coarse")]: p for p in meshes if p.stem.endswith("_coarse")}
    gt = {}
    for p in meshes:
        if p.stem.endswith("_gt"):
            name = p.stem[: -len("_gt")]
            if name in gt:
                raise MeshError(f"{data_dir}: two ground truths for {name!r}: {gt[name].name} and {p.name}")
            gt[name] = p
    if not coarse:
        raise MeshError(f"{data_dir}: no NAME_coarse.* / NAME_gt.* mesh pairs ({', '.join(SUPPORTED_SUFFIXES)})")
    missing = sorted(set(coarse) - set(gt))
    if missing:
        raise MeshError(f"{coarse[missing[0]]}: no ground truth {missing[0]}_gt.* beside it")
    return [(name, coarse[name], gt[name]) for name in sorted(coarse)]


def resolve_methods(methods, device="cpu", rules="all"):
    """The :class:`~nmr_lite.evaluation.benchmark.Method` (list) of each name or checkpoint, networks loaded once.

    Parameters
    ----------
    methods : list of str or Path
        Names of :data:`~nmr_lite.baselines.subdivision.SCHEMES`, checkpoint files (labelled by their stem) or
        names of :data:`~nmr_lite.checkpoints.shipped.PRETRAINED` models.
    device : str
    rules : "all", "none", str or list of str
        The rules on every network (:func:`~nmr_lite.rules.layer.select_rules`); one run otherwise than as shipped
        is labelled ``"nmr-open (as published)"`` (none) or ``"nmr-open (+planar-faces)"`` (some).

    Raises
    ------
    nmr_lite.arguments.ArgumentError
        If no method is given or two share a label.
    nmr_lite.checkpoints.files.CheckpointError
        For a name that is neither a scheme nor a loadable checkpoint.

    Examples
    --------
    >>> [(m.label, m.scheme, type(m.model).__name__) for m in resolve_methods(["midpoint", "nmr-fish"])]
    [('midpoint', 'midpoint', 'NoneType'), ('nmr-fish', None, 'Ruled')]
    >>> [m.label for m in resolve_methods(["nmr-fish"], rules="none")]
    ['nmr-fish (as published)']
    """
    out = []
    for spec in methods:
        spec = str(spec)
        if spec in SCHEMES:
            out.append(Method(spec, scheme=spec))
        else:
            label = spec if spec in PRETRAINED else Path(spec).stem
            shipped = load_checkpoint(spec, device)
            model = with_rules(shipped, rules)
            applied = getattr(model, "rules", ())
            if applied != getattr(shipped, "rules", ()):
                label += f" (+{','.join(applied)})" if applied else " (as published)"
            out.append(Method(label, model=model))
    labels = [m.label for m in out]
    if len(set(labels)) < len(labels):
        raise ArgumentError(f"two methods share a label: {labels}; rename a checkpoint file")
    if not out:
        raise ArgumentError("methods: none given")
    return out


def refine_timed(V, F, method, levels, device="cpu", name="<array>"):
    """Levels 1..``levels`` of ``V`` (nV, 3) float, ``F`` (nF, 3) int by ``method``, timed: ``(V_l, F_l, seconds)``.

    ``seconds`` runs from the coarse mesh to that level; ``device`` is where a network runs, ``name`` where the
    mesh came from (for error messages).

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]])
    >>> [(Vl.shape, Fl.shape) for Vl, Fl, _ in refine_timed(V, F, Method("loop", scheme="loop"), 2)]
    [((10, 3), (16, 3)), ((34, 3), (64, 3))]
    """
    if method.scheme is not None:
        steps = iter_subdivide(V, F, levels, method.scheme)
    else:
        steps = iter_refine(V, F, levels, model=method.model, device=device, name=name)
    out, start = [], clock()
    for Vl, Fl in steps:
        out.append((Vl, Fl, clock() - start))
    return out


def summarize(rows):
    """The means over meshes of ``rows`` (as ``Benchmark.rows``) per (level, method): a list of dict.

    In first-seen order: ``level, method, meshes``, the ``FIGURES`` and ``seconds`` of each, and ``counts``:
    figure -> the meshes its mean is over. A figure None for some meshes (no feature edges, a closed mesh's
    rim) is the others' mean, None if None for all.

    Examples
    --------
    >>> def row(mesh, method, p2f_psnr):  # a row as run_benchmark makes them (other metrics 0; closed: no rim)
    ...     return {"mesh": mesh, "method": method, "level": 1, **dict.fromkeys(FIGURES, 0.0),
    ...             **dict.fromkeys(RIM), "P2F_PSNR": p2f_psnr, "seconds": 0.5}
    >>> rows = [row("blob", "loop", 46.0), row("gear", "loop", 44.0), row("blob", "nmr", 56.0), row("gear", "nmr", 50.0)]
    >>> [(s["method"], s["meshes"], s["P2F_PSNR"], s["NE_feat"]) for s in summarize(rows)]
    [('loop', 2, 45.0, 0.0), ('nmr', 2, 53.0, 0.0)]
    >>> summarize([{**rows[0], "NE_feat": None}, {**rows[1], "NE_feat": 12.0}])[0]["NE_feat"]  # None is left out
    12.0
    """
    groups = {}
    for row in rows:
        groups.setdefault((row["level"], row["method"]), []).append(row)
    summary = []
    for (level, method), group in sorted(groups.items(), key=lambda kv: kv[0][0]):
        entry = {"level": level, "method": method, "meshes": len(group), "counts": {}}
        for key in (*FIGURES, "seconds"):
            values = [r[key] for r in group if r[key] is not None]
            entry[key] = float(np.mean(values)) if values else None
            entry["counts"][key] = len(values)
        summary.append(entry)
    return summary


def markdown_table(summary, level):
    """The paper's Table 2 (str, Markdown) of ``summary`` (``summarize``'s) at ``level``: best of each column in bold.

    A None figure prints ``-``; the rim columns are left out when no method has one (every ground truth closed).
    The caption says what each column is averaged over, and ranks the methods by P2F-PSNR.

    Examples
    --------
    >>> def row(mesh, method, p2f_psnr):  # a row as run_benchmark makes them (other metrics 0; closed: no rim)
    ...     return {"mesh": mesh, "method": method, "level": 1, **dict.fromkeys(FIGURES, 0.0),
    ...             **dict.fromkeys(RIM), "P2F_PSNR": p2f_psnr, "seconds": 0.5}
    >>> rows = [row("blob", "loop", 46.0), row("gear", "loop", 44.0), row("blob", "nmr", 56.0), row("gear", "nmr", 50.0)]
    >>> print(markdown_table(summarize(rows), 1))  # closed meshes: no rim columns
    | Method | HD (x1e-2) ↓ | CD (x1e-6) ↓ | P2P (x1e-6) ↓ | P2F (x1e-6) ↓ | P2P-PSNR (dB) ↑ | P2F-PSNR (dB) ↑ | NE feat (°) ↓ | NE smooth (°) ↓ | refine (s) |
    |---|---:|---:|---:|---:|---:|---:|---:|---:|---:|
    | loop | **0.000** | **0.000** | **0.000** | **0.000** | **0.000** | 45.000 | **0.000** | **0.000** | 0.500 |
    | nmr | **0.000** | **0.000** | **0.000** | **0.000** | **0.000** | **53.000** | **0.000** | **0.000** | 0.500 |
    <BLANKLINE>
    Level 1, mean over 2 meshes; best in bold. The PSNR columns average each mesh's PSNR, the distance columns each mesh's distance: their best can differ.
    Ranked by P2F-PSNR: nmr 53.000 > loop 45.000
    <BLANKLINE>
    >>> rows[2] |= {"RIM_mean": 0.002, "RIM_max": 0.01}  # nmr's blob open: the rim columns are shown
    >>> table = markdown_table(summarize(rows), 1).splitlines()
    >>> [cell.strip() for cell in table[2].split("|")[-4:-1]], table[-2].split(". ")[1]
    (['-', '-', '0.500'], 'RIM mean and RIM max: over the 1 mesh with them')
    """
    entries = [s for s in summary if s["level"] == level]
    columns = _shown_columns(entries)
    header = ["Method", *(c[1] for c in columns), "refine (s)"]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] + ["---:"] * (len(header) - 1)) + "|"]
    # compare the printed values, so that equal-looking entries are all bold
    printed = {key: [None if s[key] is None else round(s[key] * scale, 3) for s in entries]
               for key, _, scale, _ in columns}
    best = {key: (max if higher else min)((v for v in printed[key] if v is not None), default=None)
            for key, _, _, higher in columns}
    for i, s in enumerate(entries):
        cells = [s["method"]]
        for key, _, _, _ in columns:
            value = printed[key][i]
            text = "-" if value is None else f"{value:.3f}"
            cells.append(f"**{text}**" if value is not None and value == best[key] else text)
        cells.append(f"{s['seconds']:.3f}")
        lines.append("| " + " | ".join(cells) + " |")
    n = max((s["meshes"] for s in entries), default=0)
    fewer = {}  # columns some meshes have no figure for, by how many have one
    for key, title, _, _ in columns:
        count = max(s["counts"][key] for s in entries)
        if count < n:
            fewer.setdefault(count, []).append(title.split(" (")[0])
    over = "".join(f" {' and '.join(titles)}: over the {count} mesh{'es' if count != 1 else ''} with them."
                   for count, titles in fewer.items())
    ranked = sorted((s for s in entries if s["P2F_PSNR"] is not None), key=lambda s: -s["P2F_PSNR"])
    return ("\n".join(lines) + f"\n\nLevel {level}, mean over {n} meshes; best in bold.{over} The PSNR columns "
            "average each mesh's PSNR, the distance columns each mesh's distance: their best can differ.\n"
            f"{ranking_line(ranked)}\n")


def ranking_line(ranked):
    """The line that ranks summary entries (as :func:`summarize` makes them, best first) by P2F-PSNR.

    A shipped model is followed by the input kind it is for (:data:`nmr_lite.checkpoints.shipped.MADE_FOR`).

    Examples
    --------
    >>> ranking_line([{"method": "nmr-real", "P2F_PSNR": 60.0}, {"method": "midpoint", "P2F_PSNR": 55.25}])
    'Ranked by P2F-PSNR: nmr-real (for decimated inputs) 60.000 > midpoint 55.250'
    """
    def kind(label):
        made_for = MADE_FOR.get(label.split(" (")[0])
        return f" (for {made_for} inputs)" if made_for else ""

    return "Ranked by P2F-PSNR: " + " > ".join(f"{s['method']}{kind(s['method'])} {s['P2F_PSNR']:.3f}" for s in ranked)


def _shown_columns(entries):
    """``COLUMNS`` less the rim columns when no entry has a rim figure."""
    return [c for c in COLUMNS if c[0] not in RIM or any(s[c[0]] is not None for s in entries)]


def _csv_bytes(rows, fields):
    text = io.StringIO(newline="")
    writer = csv.DictWriter(text, fieldnames=fields)
    writer.writeheader()
    writer.writerows({k: row[k] for k in fields} for row in rows)
    return text.getvalue().encode("utf-8")


def _png_bytes(fig):
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, dpi=120, format="png")
    return buffer.getvalue()


def _bar_chart(entries, level):
    fig = Figure(figsize=(1.2 + 1.1 * len(entries), 3.2))
    ax = fig.subplots()
    labels = [s["method"] for s in entries]
    values = [s["P2F_PSNR"] for s in entries]
    ax.bar(labels, values, color="tab:blue")
    for i, v in enumerate(values):
        ax.text(i, v, f"{v:.2f}", ha="center", va="bottom", fontsize=8)
    finite = [v for v in values if np.isfinite(v)]
    if finite:
        ax.set_ylim(min(finite) - 3, max(finite) + 2)
    ax.set_ylabel("P2F-PSNR (dB)")
    ax.set_title(f"P2F-PSNR at level {level}")
    ax.tick_params(axis="x", rotation=20)
    return _png_bytes(fig)


def _level_plot(summary):
    fig = Figure(figsize=(5, 3.5))
    ax = fig.subplots()
    for method in dict.fromkeys(s["method"] for s in summary):
        points = [(s["level"], s["P2F_PSNR"]) for s in summary if s["method"] == method]
        ax.plot(*zip(*points), marker="o", label=method)
    ax.set_xlabel("level")
    ax.set_ylabel("P2F-PSNR (dB)")
    ax.set_xticks(sorted({s["level"] for s in summary}))
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return _png_bytes(fig)


def write_report(rows, out_dir, overwrite=True):
    """Write a benchmark's tables, CSVs and plots into ``out_dir`` (created if needed): ``(summary, tables, files)``.

    ``per_mesh.csv`` (``rows``, as :attr:`~nmr_lite.evaluation.benchmark.Benchmark.rows`, unscaled; None an
    empty cell), per level ``table_L{L}.md``, ``table_L{L}.csv`` (scaled) and ``p2f_psnr_L{L}.png``, with
    several levels ``p2f_psnr_vs_level.png``. ``overwrite=False`` claims each name by exclusive creation
    (:func:`~nmr_lite.mesh.files.atomic_write`): an existing file is an error. ``tables``: ``level -> Markdown``.

    Examples
    --------
    >>> import tempfile
    >>> def row(mesh, method, p2f_psnr):  # a row as run_benchmark makes them (other metrics 0; closed: no rim)
    ...     return {"mesh": mesh, "method": method, "level": 1, **dict.fromkeys(FIGURES, 0.0),
    ...             **dict.fromkeys(RIM), "P2F_PSNR": p2f_psnr, "seconds": 0.5}
    >>> summary, tables, files = write_report([row("blob", "loop", 46.0), row("blob", "nmr", 56.0)], tempfile.mkdtemp())
    >>> [f.name for f in files]
    ['per_mesh.csv', 'table_L1.md', 'table_L1.csv', 'p2f_psnr_L1.png']
    """
    out_dir = Path(out_dir)
    summary = summarize(rows)
    contents = {"per_mesh.csv": _csv_bytes(rows, ["mesh", "method", "level", *FIGURES, "seconds"])}
    tables = {}
    levels = sorted({s["level"] for s in summary})
    for level in levels:
        entries = [s for s in summary if s["level"] == level]
        tables[level] = markdown_table(summary, level)
        columns = _shown_columns(entries)
        scaled = [{"method": s["method"], "meshes": s["meshes"],
                   **{h: None if s[k] is None else s[k] * c for k, h, c, _ in columns},
                   "refine (s)": s["seconds"]} for s in entries]
        contents |= {f"table_L{level}.md": tables[level].encode("utf-8"),
                     f"table_L{level}.csv": _csv_bytes(scaled, ["method", "meshes", *(c[1] for c in columns),
                                                                "refine (s)"]),
                     f"p2f_psnr_L{level}.png": _bar_chart(entries, level)}
    if len(levels) > 1:
        contents["p2f_psnr_vs_level.png"] = _level_plot(summary)
    for name, data in contents.items():  # each atomically, with the user's file mode and named write errors
        atomic_write(out_dir / name, data, overwrite)
    return summary, tables, [out_dir / name for name in contents]


def run_benchmark(data_dir, methods, levels, out_dir, *, n_samples=100_000, device="cpu", seed=0, progress=True,
                  overwrite=False, rules="all"):
    """Refine every coarse mesh of a folder with every method and score every level: a ``Benchmark``.

    Each mesh is refined once per method, to ``max(levels)``, and every level in ``levels`` scored against its
    ground truth by :func:`~nmr_lite.evaluation.metrics.evaluate`; the report goes to ``out_dir``
    (:func:`~nmr_lite.evaluation.benchmark.write_report`). Coarse meshes may be open: the classic schemes refine
    them with their boundary rules, a network without boundary support refuses them.

    Parameters
    ----------
    data_dir : str or Path
        A folder of ``NAME_coarse.*`` / ``NAME_gt.*`` pairs (:func:`~nmr_lite.evaluation.benchmark.find_pairs`).
    methods : str or Path, or list of them
        Scheme names, checkpoint files or shipped model names (``resolve_methods``).
    levels : int or list of int
        The levels to score, each at least 1.
    out_dir : str or Path
    n_samples, seed : int, keyword-only
        Surface samples per mesh for the metrics, and their seed.
    device : str, keyword-only
        Where networks run (the metrics run on the CPU).
    progress, overwrite : bool, keyword-only
        A tqdm bar over meshes; replace an earlier report in ``out_dir`` (``REPORT_FILES``).
    rules : "all", "none", str or list of str, keyword-only
        The rules on every network, as ``resolve_methods`` takes them.

    Raises
    ------
    nmr_lite.arguments.ArgumentError
        For an argument of the wrong type or out of range (a level of 2.5, ``device="cuda"`` without a GPU).
    nmr_lite.mesh.files.WriteError
        If ``out_dir`` holds an earlier report and ``overwrite`` is False, or cannot be written.
    MeshError, CheckpointError
        For a folder without pairs, or a mesh or checkpoint that cannot be used. All are raised before any mesh
        is refined: every file is read and every argument checked first.

    Examples
    --------
    >>> import tempfile, trimesh; from nmr_lite.mesh.io import save_mesh
    >>> folder = Path(tempfile.mkdtemp())
    >>> for name, detail in (("ball_coarse.obj", 0), ("ball_gt.obj", 3)):  # an icosahedron and a fine sphere
    ...     ico = trimesh.creation.icosphere(detail)
    ...     save_mesh(folder / name, ico.vertices, ico.faces)
    >>> result = run_benchmark(folder, ["midpoint", "loop"], [1], folder / "out", n_samples=2000, progress=False)
    >>> psnr = {s["method"]: s["P2F_PSNR"] for s in result.summary}
    >>> sorted(psnr), psnr["midpoint"] > psnr["loop"]  # Loop shrinks the coarse icosahedron
    (['loop', 'midpoint'], True)
    """
    given = list(levels) if isinstance(levels, (list, tuple, np.ndarray)) else [levels]
    levels = sorted({check_int("levels", level, minimum=1) for level in given})
    if not levels:
        raise ArgumentError("levels must name at least one level, got none")
    methods = [methods] if isinstance(methods, (str, Path)) else methods
    if not isinstance(methods, (list, tuple)) or not all(isinstance(m, (str, Path)) for m in methods):
        raise ArgumentError(f"methods must be a list of scheme names and checkpoints (str or Path), got {methods!r}")
    out_dir = check_path("out_dir", out_dir)
    n_samples, seed = check_n_samples(n_samples), check_int("seed", seed, minimum=0)
    check_device("device", device, used=any(str(m) not in SCHEMES for m in methods))
    progress, overwrite = check_bool("progress", progress), check_bool("overwrite", overwrite)
    pairs = find_pairs(check_path("data_dir", data_dir))
    resolved = resolve_methods(methods, device, rules)
    claim_output_folder(out_dir, REPORT_FILES, overwrite)  # last: with overwrite, it removes the earlier report
    meshes = []  # every file read before any work
    for name, coarse_path, gt_path in pairs:
        V, F = load_mesh(coarse_path, validate=False)
        validate_mesh(V, F, str(coarse_path), allow_boundary=True)
        meshes.append((name, coarse_path, (V, F), gt_path, load_mesh(gt_path, validate=False)))
    rows = []
    for name, coarse_path, (V, F), gt_path, (V_gt, F_gt) in tqdm(meshes, desc="meshes", unit="mesh",
                                                                 disable=not progress):
        for method in resolved:
            refined = refine_timed(V, F, method, levels[-1], device, name=str(coarse_path))
            for level in levels:
                Vl, Fl, seconds = refined[level - 1]
                try:
                    metrics = evaluate(Vl, Fl, V_gt, F_gt, n_samples, seed)
                except MeshError as exc:
                    raise MeshError(f"{name} ({method.label}, level {level}; ground truth {gt_path}): {exc}") from exc
                rows.append({"mesh": name, "method": method.label, "level": level, **metrics, "seconds": seconds})
    summary, tables, files = write_report(rows, out_dir, overwrite=False)  # the folder was claimed above
    return Benchmark(rows, summary, tables, files)
