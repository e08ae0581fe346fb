"""Adaptive against uniform refinement: P2F-PSNR against face count, and the cost at the same output size.

    python benchmarks/bench_adaptive.py                  # both parts, writes docs/rate_distortion.png
    python benchmarks/bench_adaptive.py --part quality|cost [--samples 30000] [--figure PATH]
    python benchmarks/bench_adaptive.py --part quality --adaptive-model runs/nmr-adaptive/nmr-adaptive.pt

* quality: on data_small/test (closed) and data_small/test_open, P2F-PSNR
  against the ground truth (``nmr_lite.evaluation.metrics.evaluate``) for uniform NMR
  (nmr-open) at levels 1-3, adaptive NMR with face budgets of 10% ... 60% of
  level 3's faces over 3 levels and 25%, 40% over 4, and midpoint, uniform
  (level 1) and adaptive (25%): midpoint leaves the surface as it is, so one
  figure holds for every face count (drawn as a line). Prints the mean face
  count and P2F-PSNR of every setting, whether the target is met (adaptive NMR
  at most 40% of uniform level 3's faces at its mean P2F-PSNR, or at level 2's
  face count at least 1 dB above it), and draws the curves. ``--model`` and
  ``--adaptive-model`` name the networks of the uniform and the adaptive runs
  (``nmr-open``, the model for sampled inputs as data_small's are, unless given).
* cost: a bumpy torus of 1,600 faces refined by uniform NMR to levels 2 and 3
  and adaptively to the same face counts, each in a fresh process: wall and
  CPU seconds, and peak resident memory.
"""

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import matplotlib
import numpy as np
import trimesh

from nmr_lite import load_checkpoint, load_mesh, refine
from nmr_lite.checkpoints.shipped import INPUT_KINDS
from nmr_lite.evaluation.benchmark import find_pairs
from nmr_lite.evaluation.metrics import evaluate

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SETS = {"closed": ROOT / "data_small" / "test", "open": ROOT / "data_small" / "test_open"}
SAMPLED_MODEL = INPUT_KINDS["sampled"][0]  # data_small's coarse vertices lie on the surface: nmr-open
FRACTIONS = (0.1, 0.15, 0.25, 0.4, 0.6)
"""Budgets as fractions of uniform level 3's face count (0.25: level 2's)."""


def settings():
    """``(label, method, levels, fractions)``: uniform runs give every level up to ``levels``."""
    return [("uniform midpoint", "midpoint", 1, None),  # midpoint leaves the surface as it is, at every level
            ("adaptive midpoint, 3 levels", "midpoint", 3, (0.25,)),
            ("uniform nmr", "nmr", 3, None),
            ("adaptive nmr, 3 levels", "nmr", 3, FRACTIONS),
            ("adaptive nmr, 4 levels", "nmr", 4, (0.25, 0.4))]


def quality(samples, uniform_model=SAMPLED_MODEL, adaptive_model=SAMPLED_MODEL):
    model, adaptive = load_checkpoint(uniform_model), load_checkpoint(adaptive_model)
    rows = []
    for kind, folder in SETS.items():
        for name, coarse, gt in find_pairs(folder):
            V, F = load_mesh(coarse, validate=False)
            V_gt, F_gt = load_mesh(gt, validate=False)
            for label, method, levels, fractions in settings():
                net = None if method != "nmr" else model if fractions is None else adaptive
                if fractions is None:
                    runs = [(l, None, mesh) for l, mesh in enumerate(refine(V, F, levels, model=net, method=method), 1)]
                else:
                    runs = [(levels, f, refine(V, F, levels, model=net, method=method,
                                               where=int(round(f * 64 * len(F))))[-1]) for f in fractions]
                for l, fraction, (Vl, Fl) in runs:
                    psnr = evaluate(Vl, Fl, V_gt, F_gt, n_samples=samples)["P2F_PSNR"]
                    rows.append(dict(set=kind, mesh=name, setting=label, levels=l, fraction=fraction,
                                     faces=len(Fl), ratio=len(Fl) / (64 * len(F)), psnr=psnr))
                    print(f"{kind:6s} {name:18s} {label:28s} L{l} {fraction or '':>5} {len(Fl):7d} faces "
                          f"{psnr:6.2f} dB", flush=True)
    return rows


def summarize(rows):
    """Mean face ratio (to uniform level 3) and P2F-PSNR per set and setting, in the order of :func:`settings`."""
    out = {}
    for row in rows:
        key = (row["set"], row["setting"], row["levels"], row["fraction"])
        out.setdefault(key, []).append((row["ratio"], row["psnr"]))
    return {key: tuple(np.mean(values, axis=0)) for key, values in out.items()}


def interpolate(points, ratio):
    """P2F-PSNR of a curve ``[(ratio, psnr), ...]`` at ``ratio`` (linear in log ratio)."""
    points = sorted(points)
    x, y = np.log([p[0] for p in points]), [p[1] for p in points]
    return float(np.interp(np.log(ratio), x, y))


def report(summary, figure):
    fig, axes = plt.subplots(1, len(SETS), figsize=(11, 4.2))
    lines = []
    for ax, kind in zip(axes, SETS):
        print(f"\n{kind} test shapes: mean faces / uniform level 3's, mean P2F-PSNR (dB)")
        curves = {}
        for (k, label, levels, fraction), (ratio, psnr) in summary.items():
            if k == kind:
                curves.setdefault(label, []).append((ratio, psnr))
                print(f"  {label:28s} {f'L{levels}' if fraction is None else f'{fraction:.2f}':>5}  "
                      f"{ratio:6.3f}  {psnr:6.2f}")
        for label, points in curves.items():
            points = sorted(points)
            if "midpoint" in label:  # the coarse surface at every face count
                ax.axhline(np.mean([p[1] for p in points]), linestyle="-" if label.startswith("uniform") else "--",
                           color="grey" if label.startswith("uniform") else "black", label=label, linewidth=1)
                continue
            style = "-o" if label.startswith("uniform") else "--s"
            ax.semilogx([p[0] * 64 for p in points], [p[1] for p in points], style, label=label, markersize=4)
        l2 = summary[(kind, "uniform nmr", 2, None)]
        l3 = summary[(kind, "uniform nmr", 3, None)]
        for label in ("adaptive nmr, 3 levels", "adaptive nmr, 4 levels"):
            points = curves[label]
            reach = [r for r, p in points if p >= l3[1]]
            at_l2 = interpolate(points, l2[0])
            lines.append(f"{kind}, {label}: reaches uniform level 3's {l3[1]:.2f} dB with "
                         f"{min(reach) * 100:.0f}% of its faces" if reach else
                         f"{kind}, {label}: best {max(p for _, p in points):.2f} dB, below uniform level 3's "
                         f"{l3[1]:.2f} dB")
            lines.append(f"{kind}, {label}: at level 2's face count {at_l2:.2f} dB against uniform level 2's "
                         f"{l2[1]:.2f} dB ({at_l2 - l2[1]:+.2f} dB)")
        ax.set_title(f"data_small/test{'_open' if kind == 'open' else ''} ({kind})")
        ax.set_xlabel("faces / coarse faces")
        ax.set_ylabel("mean P2F-PSNR (dB)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(figure, dpi=120)
    print("\n" + "\n".join(lines))
    print(f"wrote {figure}")


def bumpy_torus(n_faces=1600, seed=0):
    minor = int(np.sqrt(n_faces / 4))
    mesh = trimesh.creation.torus(1.0, 0.4, major_sections=n_faces // (2 * minor), minor_sections=minor)
    rng = np.random.default_rng(seed)
    return mesh.vertices * (1 + 0.02 * rng.standard_normal((len(mesh.vertices), 1))), np.asarray(mesh.faces)


def cost_child(levels, budget):
    """In a fresh process: refine the torus, print wall s, CPU s, faces and peak RSS as JSON."""
    model = load_checkpoint("nmr-open")
    V, F = bumpy_torus()
    wall, cpu = time.perf_counter(), time.process_time()
    Vl, Fl = refine(V, F, levels, model=model, where=budget)[-1]
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**10
    print(json.dumps(dict(levels=levels, budget=budget, faces=len(Fl), wall=wall, cpu=cpu, peak_mb=peak)))


def cost():
    n = len(bumpy_torus()[1])
    runs = [(2, None), (3, 16 * n), (3, None), (4, 64 * n)]
    print(f"\nbumpy torus of {n} faces, nmr-open, one thread per process:")
    print("| refinement | faces | wall (s) | CPU (s) | peak RSS (MB) |\n|---|---:|---:|---:|---:|")
    for levels, budget in runs:
        out = subprocess.run([sys.executable, __file__, "--cost-child", str(levels), str(budget or 0)],
                             check=True, capture_output=True, text=True).stdout
        r = json.loads(out.strip().splitlines()[-1])
        label = f"uniform, level {levels}" if budget is None else f"adaptive, {levels} levels, budget {budget:,}"
        print(f"| {label} | {r['faces']:,} | {r['wall']:.2f} | {r['cpu']:.2f} | {r['peak_mb']:.0f} |", flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--part", choices=["quality", "cost", "all"], default="all")
    parser.add_argument("--samples", type=int, default=20_000, help="surface samples per mesh for P2F")
    parser.add_argument("--figure", default=str(ROOT / "docs" / "rate_distortion.png"))
    parser.add_argument("--model", default=SAMPLED_MODEL, help="the network of the uniform runs")
    parser.add_argument("--adaptive-model", default=SAMPLED_MODEL, help="the network of the adaptive runs")
    parser.add_argument("--cost-child", nargs=2, type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.cost_child:
        levels, budget = args.cost_child
        return cost_child(levels, budget or None)
    if args.part in ("quality", "all"):
        report(summarize(quality(args.samples, args.model, args.adaptive_model)), args.figure)
    if args.part in ("cost", "all"):
        cost()


if __name__ == "__main__":
    main()
