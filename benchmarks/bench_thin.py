"""Thin triangles and planar neighbourhoods: what the shipped models do to CAD-like meshes, and why.

    python benchmarks/bench_thin.py                          # every part but candidates, every shipped model
    python benchmarks/bench_thin.py --part shapes --models nmr-open nmr-mix
    python benchmarks/bench_thin.py --part cad               # the CAD test parts, as published and with the rules
    python benchmarks/bench_thin.py --part facets            # the CAD parts' facet edges at level 1
    python benchmarks/bench_thin.py --part cad_training --samples 20000 --models nmr-open
    python benchmarks/bench_thin.py --part candidates --models nmr-open

Every model is run twice: ``published``, its network as published
(``rules="none"``: what every model computed before it had rules), and
``rules``, the shipped model with its rules (``rules="all"``, the default:
:class:`nmr_lite.rules.layer.Ruled`, :mod:`nmr_lite.rules.domain`,
:mod:`nmr_lite.rules.cad`). Parts:

* ``shapes``: boxes ``L x 1 x 1`` of 12 faces (``L = 1 ... 10,000``) and of
  192 (``L = 100``), a flat fan of slivers (aspect up to 1:1,000) and a flat
  6 x 6 grid, open (for ``nmr-open``) and closed (the flat mesh and a fan
  beneath it, of zero volume), and faceted cylinders (radius 1, height 2, 12
  and 24 segments, caps fan-triangulated from one rim vertex); levels 1-3.
  Figures against the local cross-section: the boxes' half-width (0.5 as
  made), the flat shapes' largest ``|z|`` and rim drift (unit extent), the
  cylinders' cap drift, radial overshoot and the share of side vertices moved
  away from the cylinder.
* ``inputs``: what drives the offsets: descriptor values beyond the bound of
  the training inputs, the residual's size against the training residuals,
  ring widths, and the normal residual on exactly planar inputs.
* ``experiments``: the controlled experiments: eq. 10's scale replaced, the
  frame taken from the shortest half-edge, the descriptor clipped to the
  training bound, the filter symmetrised under the mirror through the tangent
  plane (and the one through x and z): their figures on the shapes.
* ``procedural``: the test shapes (``data_small/test``, ``test_open``) at
  level 3: the largest vertex difference between published and rules, and mean
  P2F-PSNR of both where they differ (100,000 samples, as ``nmr-lite eval``).
* ``cad``: the CAD test parts (``data_small/test_cad``,
  :mod:`nmr_lite.data.cad_parts`) at level 3: P2F-PSNR per part and the mean
  (100,000 samples, as ``nmr-lite eval``), the largest vertex difference
  between published and rules, and how far the faces on the parts' flat faces
  end up from their plane (the largest and the median distance, units of the
  ground truth's extent; the share within 1e-9), both runs, midpoint as the
  reference.
* ``facets``: the CAD test parts at level 1, both runs, the new vertices on the edges
  between two facets of a cylinder, cone or hole (neither face on a flat
  face of the part, the faces not coplanar), convex and concave apart: the
  share a model moves to the outside of the bend (along the sum of the two
  face normals), and their median distance from the ground truth (units of
  its extent), midpoint's beside it. A facet edge of a 14-segment prism runs
  along the true cylinder, so midpoint leaves its new vertex almost on it.
* ``cad_training``: the 24 CAD training parts (``nmr_lite.data.cad_parts.training_part``,
  seeds 0-23 at the coarse segments their training pairs have) at level 3:
  P2F-PSNR per part and the mean, midpoint and every model as shipped
  (what rule 4 does on parts no test measured).
* ``candidates``: mean P2F-PSNR at level 3 on the same shapes of the
  experiments' candidate fixes that change every vertex (the symmetrised
  filters, eq. 10 with the shortest half-edge), against the network as
  published (slow: about 1-5 minutes a row).

Neural subdivision (``ns-fish``) has no eq. 10 and no filter domain:
``shapes`` and ``procedural`` run it with its one rule (``flat-rings``, its
flattest half-flap) and as published.
"""

import argparse
import time
from pathlib import Path

import igl
import numpy as np
import torch

from nmr_lite import refine
from nmr_lite.evaluation.benchmark import find_pairs
from nmr_lite.data.cad_parts import (
    TRAINING_SEGMENTS,
    flat_faces,
    plane_distances,
    solid_pair,
    training_part,
)
from nmr_lite.checkpoints.format import load_checkpoint
from nmr_lite.checkpoints.shipped import PRETRAINED
from nmr_lite.nmr.connectivity import edge_topology
from nmr_lite.data.pairs import load_pair, pair_files
from nmr_lite.nmr.descriptor import feature_dim
from nmr_lite.rules.domain import flatness, half_flap_vectors, ring_widths
from nmr_lite.mesh.io import load_mesh
from nmr_lite.evaluation.metrics import evaluate
from nmr_lite.nmr.model import NMR, RefinementNetwork
from nmr_lite.rules.cad import edge_faces
from nmr_lite.rules.layer import with_rules
from nmr_lite.data.flat_shapes import box, cylinder, flat_shapes, segment_distance
from nmr_lite.data.shapes import sd_cylinder

LEVELS = 3
ROOT = Path(__file__).resolve().parents[1]
ASPECTS = (1, 10, 100, 1000, 10000)

# ---------------------------------------------------------------------------
# figures


def levels_of(V, F, refined):
    """Per level: positions, first new index, and the midpoint each new vertex started from."""
    out, P, faces = [], V, F
    for Pl, Fl in refined:
        E, _ = edge_topology(faces)
        out.append((Pl, len(P), 0.5 * (P[E[:, 0]] + P[E[:, 1]]), E))
        P, faces = Pl, Fl
    return out


def rim_vertices(loop, steps):
    """The vertices on the coarse rim at every level, following its edges through the subdivision."""
    rim = {tuple(sorted(e)) for e in zip(loop, np.roll(loop, -1))}
    out = []
    for _, n, _, E in steps:
        halves = set()
        for e, (a, b) in enumerate(E):
            if (min(a, b), max(a, b)) in rim:
                halves |= {tuple(sorted((a, n + e))), tuple(sorted((b, n + e)))}
        rim = halves
        out.append(np.array(sorted({v for edge in rim for v in edge})))
    return out


def run(model, V, F):
    """Levels 1-3 of a shipped model (a network) or of a classic scheme (a name)."""
    if isinstance(model, str):
        return refine(V, F, LEVELS, method=model)
    return refine(V, F, LEVELS, model=model)


def box_half_width(model, V, F):
    """Per level: the box's half-width, ``max(|y|, |z|)`` over the vertices (0.5 as made)."""
    return [np.abs(P[:, 1:]).max() for P, _ in run(model, V, F)]


def flat_figures(model, V, F, loop):
    """Per level: largest |z| (the plane is z = 0) and largest in-plane distance of a rim vertex from the coarse rim."""
    steps = levels_of(V, F, run(model, V, F))
    A, B = V[loop] * [1, 1, 0], V[np.roll(loop, -1)] * [1, 1, 0]
    return [(np.abs(P[:, 2]).max(), segment_distance(P[rim] * [1, 1, 0], A, B).max())
            for (P, _, _, _), rim in zip(steps, rim_vertices(loop, steps))]


def cylinder_figures(model, segments):
    """Per level, for a cylinder of radius 1 and height 2: where its new vertices went.

    ``cap``: largest distance of a cap vertex from its cap's plane; ``over``:
    largest distance of a side vertex beyond the radius; ``away``: share of
    side vertices farther from the cylinder than the midpoint they started from.
    """
    V, F = cylinder(segments)
    steps = levels_of(V, F, run(model, V, F))
    homes = refine(V, F, LEVELS, method="midpoint")  # where each vertex sits on the coarse mesh
    rows = []
    for (P, n, mid, _), (H, _) in zip(steps, homes):
        new, on_cap = P[n:], np.abs(np.abs(H[n:, 2]) - 1) < 1e-12
        rim = segment_distance(H[n:] * [1, 1, 0], V[:segments] * [1, 1, 0], np.roll(V[:segments], -1, 0) * [1, 1, 0])
        cap, side = on_cap & (rim > 1e-12), ~on_cap
        before, after = np.abs(sd_cylinder(mid, 1.0, 1.0)), np.abs(sd_cylinder(new, 1.0, 1.0))
        rows.append({"cap": np.abs(np.abs(new[cap, 2]) - 1).max(),
                     "over": max(0.0, (np.hypot(new[side, 0], new[side, 1]) - 1).max()),
                     "away": float((after[side] > before[side] + 1e-9).mean())})
    return rows


PUBLISHED, RULED = "published", "rules"
"""The two runs of every model: its network as published (``rules="none"``), and with its rules (``"all"``)."""


def as_published(model):
    """The shipped model's network as published: no rule on top (``rules="none"``)."""
    return with_rules(model, "none")


def is_nmr(model):
    """Whether ``model`` is an NMR network, bare or with its rules."""
    return isinstance(getattr(model, "network", model), NMR)


def both_runs(model):
    """``[(label, network)]``: the model as published and with its rules."""
    return [(PUBLISHED, as_published(model)), (RULED, model)]


def part_shapes(models):
    print("## Shapes: levels 1 / 2 / 3\n")
    print("Box half-width, 0.5 as made (midpoint keeps 0.5; Loop 0.5 / 0.45 / 0.44 and butterfly 0.75 at every L):\n")
    print("| model | run | " + " | ".join(f"L = {L:,}" for L in ASPECTS) + " | L = 100, 192 faces |")
    print("|---|---|" + "---:|" * (len(ASPECTS) + 1))
    for name, model in models:
        for label, net in both_runs(model):
            cells = [" / ".join(f"{w:.3g}" for w in box_half_width(net, *box(float(L)))) for L in ASPECTS]
            cells.append(" / ".join(f"{w:.3g}" for w in box_half_width(net, *box(100.0, 2))))
            print(f"| {name} | {label} | " + " | ".join(cells) + " |", flush=True)
    print("\nFlat shapes of unit extent: largest |z|, and rim drift in the plane (levels 1 / 2 / 3):\n")
    shapes = flat_shapes()
    print("| model | run | " + " | ".join(shapes) + " |")
    print("|---|---|" + "---|" * len(shapes))
    for name, model in models:
        for label, net in both_runs(model):
            cells = []
            for V, F, loop, is_open in shapes.values():
                if is_open and not getattr(net, "boundary", False):
                    cells.append("-")
                    continue
                rows = flat_figures(net, V, F, loop)
                cells.append("z " + "/".join(f"{z:.2g}" for z, _ in rows) + "; rim " + "/".join(f"{d:.2g}" for _, d in rows))
            print(f"| {name} | {label} | " + " | ".join(cells) + " |", flush=True)
    print("\nFaceted cylinders (radius 1): cap drift, radial overshoot of side vertices, share of side vertices "
          "moved away (levels 1 / 2 / 3):\n")
    print("| model | run | 12 segments | 24 segments |")
    print("|---|---|---|---|")
    for name, model in [("midpoint", "midpoint"), ("loop", "loop"), ("butterfly", "butterfly"), *models]:
        runs = [("-", model)] if isinstance(model, str) else both_runs(model)
        for label, net in runs:
            cells = []
            for segments in (12, 24):
                rows = cylinder_figures(net, segments)
                cells.append("cap " + "/".join(f"{r['cap']:.2g}" for r in rows) + "; over "
                             + "/".join(f"{r['over']:.2g}" for r in rows) + "; away "
                             + "/".join(f"{r['away']:.0%}" for r in rows))
            print(f"| {name} | {label} | " + " | ".join(cells) + " |", flush=True)


# ---------------------------------------------------------------------------
# inputs and controlled experiments (NMR networks)


class Probe(RefinementNetwork):
    """An NMR network as published, its residual ``transform(filter, X, used)``, recording inputs and residuals.

    The residual goes in through :meth:`nmr_lite.nmr.model.NMR.new_vertices`'s hook, as the rules layer's does.
    """

    def __init__(self, model, transform=None):
        super().__init__()
        self.net = as_published(model)
        self.name = f"probe of {getattr(self.net, 'name', 'NMR')}"
        self.D = feature_dim(self.net.features)
        self.records = []
        self.transform = transform or (lambda f, X, used: f(X, used))

    @property
    def boundary(self):
        return self.net.boundary

    def residual(self, X, spatial=None, used=None):
        r = self.transform(lambda Xd, u: self.net.filter(Xd, None, u), X, used)
        self.records.append((X, r, used))
        return r

    def refine_level(self, P, coarse_faces, level, chunk_size=None):
        midpoints, offsets = self.net.new_vertices(P, self.net.operators(level, P), chunk_size, self.residual)
        return torch.cat([P, midpoints + offsets]) if len(offsets) else P.clone()

    def refine(self, V, F):
        self.records = []
        return refine(V, F, LEVELS, model=self)


def training_residuals(model):
    """Largest |r| of the network as published on the coarse meshes of its training pairs (levels 1-3)."""
    probe = Probe(model)
    largest = 0.0
    for path in pair_files([ROOT / p for p in np.atleast_1d(model.metadata["data"]["train"]["path"])]):
        pair = load_pair(path)
        probe.refine(pair.V, pair.F)
        largest = max(largest, max(r.abs().max().item() for _, r, _ in probe.records))
    return largest


def part_inputs(models):
    print("\n## Inputs that drive the offsets (levels 1 / 2 / 3)\n")
    print("`out`: share of new vertices with a descriptor value beyond the training bound; `x bound`: the largest "
          "value over its bound; `|r|`: the largest residual (eq. 10, units of s) against the largest on the "
          "training pairs; `of big r, out`: share of residuals larger than any in training whose input is beyond the "
          "bound; `width`: the thinnest ring, against the thinnest in training.\n")
    shapes = {"box 10,000 (12 f)": box(1e4), "box 100 (192 f)": box(100.0, 2), "cube": box(1.0),
              **{k: v[:2] for k, v in flat_shapes().items() if not v[3]},
              "cylinder 12": cylinder(12), "cylinder 24": cylinder(24)}
    for name, model in models:
        if not is_nmr(model):
            continue
        domain, r_train = model.settings["domain"], training_residuals(model)  # what the filter rules read
        bound = torch.tensor(domain["bound"], dtype=torch.float64)
        print(f"\n{name}: training |r| at most {r_train:.3g}, thinnest ring {domain['thinnest']:.3g}, "
              f"flattest {domain['flattest']:.2g}\n")
        print("| shape | out | x bound | \\|r\\| | of big r, out | width |")
        print("|---|---|---|---|---|---|")
        probe = Probe(model)
        for shape, (V, F) in shapes.items():
            probe.refine(V, F)
            cols = []
            for X, r, used in probe.records:
                ratio = (X[:, :, :probe.D].abs() / bound).amax(dim=(1, 2))
                big = r.abs().amax(dim=1) > r_train
                cols.append((f"{(ratio > 1).double().mean().item():.0%}", f"{ratio.max().item():.3g}",
                             f"{r.abs().max().item():.3g}",
                             f"{(big & (ratio > 1)).sum().item() / max(big.sum().item(), 1):.0%}" if big.any() else "-",
                             f"{ring_widths(X, probe.D, used).min().item():.2g}"))
            print(f"| {shape} | " + " | ".join(" / ".join(c[i] for c in cols) for i in range(5)) + " |", flush=True)
        # the normal residual on exactly planar one-rings (every z of their positions below 1e-12)
        planar = []
        for V, F, _, is_open in flat_shapes().values():
            if is_open and not getattr(model, "boundary", False):
                continue
            probe.refine(V, F)
            for X, r, _ in probe.records:
                flat = flatness(X, probe.D) < 1e-12
                planar.append(r[flat, 2].abs())
        planar = torch.cat(planar)
        print(f"\nOn {len(planar)} exactly planar inputs (flat shapes, levels 1-3) the published filter's |r_z| is up "
              f"to {planar.max().item():.3g} (median {planar.median().item():.2g}); with the rules it is 0.")


def _lengths(X, D, used):
    k = (D + 3) // 12
    L = torch.linalg.vector_norm(half_flap_vectors(X, D)[:, :, k - 1], dim=-1)
    return L if used is None else torch.where(used, L, torch.nan)


def scaled(statistic):
    """Eq. 10 with ``s`` replaced by ``statistic`` of the six half-edge lengths (the descriptor unchanged)."""
    def transform(f, X, used):
        D = X.shape[2] - (X.shape[2] % 3)
        return f(X, used) * statistic(_lengths(X, D, used))[:, None]
    return transform


def reframed(f, X, used):
    """Frame and scale from the shortest half-edge (x along it, z the sum of its two face normals)."""
    D = X.shape[2] - (X.shape[2] % 3)
    k = (D + 3) // 12
    V = half_flap_vectors(X, D)
    L = _lengths(X, D, used)
    t = L.nan_to_num(np.inf).argmin(dim=1)
    rows = torch.arange(len(X))
    j, kk, ll = V[rows, t, k - 1], V[rows, t, 2 * k - 1], V[rows, t, 3 * k - 1]
    s = L[rows, t]
    x = j / s[:, None]
    z = torch.nn.functional.normalize(torch.nn.functional.normalize(torch.linalg.cross(j, kk), dim=1)
                                      + torch.nn.functional.normalize(torch.linalg.cross(-j, ll - j), dim=1), dim=1)
    R = torch.stack([x, torch.linalg.cross(z, x), z], dim=1)
    V = torch.einsum("nab,ntcb->ntca", R, V) / s[:, None, None, None]
    r = f(torch.cat([V.reshape(len(X), 6, D), X[:, :, D:]], dim=2), used)
    return s[:, None] * torch.einsum("nab,na->nb", R, r)


def clipped(bound):
    def transform(f, X, used):
        D = len(bound)
        return f(torch.cat([torch.maximum(torch.minimum(X[:, :, :D], bound), -bound), X[:, :, D:]], dim=2), used)
    return transform


REVERSE = [0, 5, 4, 3, 2, 1]


def mirror_half_flaps(X, D):
    """The mirror through each frame's tangent plane: every 3-vector's z negated (columns after ``D`` kept)."""
    flip = X.new_tensor([1.0, 1.0, -1.0]).repeat(D // 3)
    return torch.cat([X[:, :, :D] * flip, X[:, :, D:]], dim=2)


def mirror_y(X, used, k):
    """The mirror through the frame's x-z plane: y negated, v_k and v_l exchanged, the ring reversed."""
    D = 12 * k - 3
    V = half_flap_vectors(X, D) * X.new_tensor([1.0, -1.0, 1.0])
    order = list(range(2 * k - 1)) + list(range(3 * k - 1, 4 * k - 1)) + list(range(2 * k - 1, 3 * k - 1))
    V = V[:, :, order][:, REVERSE]
    return torch.cat([V.reshape(len(X), 6, D), X[:, REVERSE, D:]], dim=2), None if used is None else used[:, REVERSE]


def symmetrised(both):
    """The filter averaged over the mirror through the tangent plane (and, ``both``, the one through x and z)."""
    def transform(f, X, used):
        D = X.shape[2] - (X.shape[2] % 3)
        flip_z, flip_y = X.new_tensor([1.0, 1.0, -1.0]), X.new_tensor([1.0, -1.0, 1.0])
        terms = [f(X, used), f(mirror_half_flaps(X, D), used) * flip_z]
        if both:
            Xy, uy = mirror_y(X, used, (D + 3) // 12)
            terms += [f(Xy, uy) * flip_y, f(mirror_half_flaps(Xy, D), uy) * flip_y * flip_z]
        return sum(terms) / len(terms)
    return transform


def experiment_figures(net):
    """Level-3 (worst over levels) figures of one network (a probe, or a model with its rules) on the shapes."""
    cells = []
    for L in (100, 10000):
        V, F = box(float(L))
        cells.append(f"{max(np.abs(P[:, 1:]).max() for P, _ in run(net, V, F)):.3g}")
    for V, F, loop, is_open in flat_shapes().values():
        if is_open:
            continue
        steps = levels_of(V, F, run(net, V, F))
        cells.append(f"{max(np.abs(P[:, 2]).max() for P, _, _, _ in steps):.2g}")
    for segments in (12, 24):
        rows = cylinder_figures(net, segments)
        cells.append(f"{max(r['cap'] for r in rows):.2g} / {max(r['over'] for r in rows):.2g}")
    return cells


def part_experiments(models):
    print("\n## Controlled experiments (worst over levels 1-3)\n")
    print("Box half-width (0.5 as made), largest |z| of the closed flat shapes, cylinder cap drift / radial overshoot:\n")
    print("| model | variant | box 100 | box 10,000 | fan | grid | cylinder 12 | cylinder 24 |")
    print("|---|---|---:|---:|---:|---:|---|---|")
    for name, model in models:
        if not is_nmr(model):
            continue
        variants = {
            "eq. 10 as is": None,
            "eq. 10 with the shortest half-edge": scaled(lambda L: L.nan_to_num(np.inf).amin(dim=1)),
            "eq. 10 with the median half-edge": scaled(lambda L: L.nanmedian(dim=1).values),
            "frame and s from the shortest half-edge": reframed,
            "descriptor clipped to the training bound": clipped(torch.tensor(model.settings["domain"]["bound"],
                                                                             dtype=torch.float64)),
            "symmetrised, tangent-plane mirror": symmetrised(False),
            "symmetrised, both mirrors": symmetrised(True),
        }
        for label, transform in variants.items():
            print(f"| {name} | {label} | " + " | ".join(experiment_figures(Probe(model, transform))) + " |", flush=True)
        print(f"| {name} | the rules (shipped) | " + " | ".join(experiment_figures(model)) + " |", flush=True)


# ---------------------------------------------------------------------------
# procedural test shapes


def part_procedural(models, samples):
    print("\n## Procedural test shapes, level 3\n")
    print("| model | set | meshes that differ | largest vertex difference | mean P2F-PSNR published | "
          "mean P2F-PSNR rules |")
    print("|---|---|---:|---:|---:|---:|")
    for name, model in models:
        plain = as_published(model)
        for folder in ("test", "test_open"):
            if folder == "test_open" and not getattr(model, "boundary", False):
                continue
            differ, largest, scores = 0, 0.0, {PUBLISHED: [], RULED: []}
            for mesh, coarse, gt in find_pairs(ROOT / "data_small" / folder):
                (V, F), (Vg, Fg) = load_mesh(coarse, validate=False), load_mesh(gt, validate=False)
                a, b = refine(V, F, LEVELS, model=plain)[-1], refine(V, F, LEVELS, model=model)[-1]
                d = np.abs(a[0] - b[0]).max() / np.ptp(V, axis=0).max()
                differ, largest = differ + (d > 0), max(largest, d)
                psnr_a = evaluate(*a, Vg, Fg, n_samples=samples)["P2F_PSNR"]
                scores[PUBLISHED].append(psnr_a)
                scores[RULED].append(psnr_a if d == 0 else evaluate(*b, Vg, Fg, n_samples=samples)["P2F_PSNR"])
            print(f"| {name} | {folder} | {differ} | {largest:.2g} of the extent | {np.mean(scores[PUBLISHED]):.3f} | "
                  f"{np.mean(scores[RULED]):.3f} |", flush=True)


def part_cad(models, samples):
    pairs = [(name, load_mesh(coarse), load_mesh(gt)) for name, coarse, gt in find_pairs(ROOT / "data_small" / "test_cad")]
    print("\n## CAD parts (data_small/test_cad), level 3: P2F-PSNR, and the flat faces' distance from their planes\n")
    print("| model | run | " + " | ".join(name for name, _, _ in pairs) + " | mean | largest vertex difference "
          "published - rules | flat faces off their plane: largest, median, share within 1e-9 |")
    print("|---|---|" + "---:|" * (len(pairs) + 2) + "---|")
    for name, model in [("midpoint", "midpoint"), *models]:
        runs = [("-", model)] if isinstance(model, str) else both_runs(model)
        results, plain_psnr = {}, []
        for label, net in runs:
            kwargs = {"method": net} if isinstance(net, str) else {"model": net}
            results[label] = [refine(V, F, LEVELS, **kwargs)[-1] for _, (V, F), _ in pairs]
        for label, meshes in results.items():
            psnr, off, differ = [], [], 0.0
            for k, ((_, (V, F), (Vg, Fg)), mesh) in enumerate(zip(pairs, meshes)):
                other = results.get(RULED if label == PUBLISHED else PUBLISHED, meshes)[k]
                d = np.abs(mesh[0] - other[0]).max()
                differ = max(differ, d)
                same = label == RULED and d == 0  # the published run's figure, not sampled again
                psnr.append(plain_psnr[k] if same else evaluate(*mesh, Vg, Fg, n_samples=samples)["P2F_PSNR"])
                off.append(plane_distances(V, F, *mesh)[np.tile(flat_faces(V, F, Vg, Fg), 4 ** LEVELS)])
            plain_psnr = psnr
            off = np.concatenate(off)
            print(f"| {name} | {label} | " + " | ".join(f"{x:.2f}" for x in psnr) + f" | {np.mean(psnr):.2f} | "
                  f"{differ:.2g} | {off.max():.2g}, {np.median(off):.2g}, {(off <= 1e-9).mean():.0%} |", flush=True)


def facet_edges(V, F, Vg, Fg):
    """The edges between two facets of a curved part of a CAD input.

    Returns ``(e, faces, convex, normal, midpoints)``: their indices in
    :func:`nmr_lite.nmr.connectivity.edge_topology`'s order (the new vertex of
    level 1 on edge ``e`` is ``nV + e``), their two faces, whether the bend is
    convex, the unit normals of ``F`` and the edges' midpoints.
    """
    E, faces = edge_faces(F)
    normal = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    closed = faces[:, 1] >= 0
    bend = np.linalg.norm(np.cross(normal[faces[:, 0]], normal[np.maximum(faces[:, 1], 0)]), axis=1)
    e = np.flatnonzero(closed & ~flat_faces(V, F, Vg, Fg)[faces].any(axis=1) & (bend > 1e-6))
    opposite = F[faces[e, 1]].sum(axis=1) - E[e].sum(axis=1)  # face 1's corner off the edge
    convex = ((V[opposite] - V[E[e, 0]]) * normal[faces[e, 0]]).sum(axis=1) < 0  # below face 0's plane
    return e, faces[e], convex, normal, V[E[e]].mean(axis=1)


def part_facets(models):
    pairs = [(load_mesh(coarse), load_mesh(gt)) for _, coarse, gt in find_pairs(ROOT / "data_small" / "test_cad")]
    print("\n## CAD parts, level 1: new vertices on the edges between the facets of curved parts\n")
    print("| model | run | convex: moved outward, median distance from the truth | "
          "concave: moved outward, median distance from the truth |")
    print("|---|---|---|---|")
    runs = [("midpoint", "-", "midpoint")]
    for name, model in models:
        runs += [(name, label, net) for label, net in both_runs(model)]
    for name, label, model in runs:
        kwargs = {"method": model} if isinstance(model, str) else {"model": model}
        moved, distance = {True: [], False: []}, {True: [], False: []}
        for (V, F), (Vg, Fg) in pairs:
            e, faces, convex, normal, mid = facet_edges(V, F, Vg, Fg)
            new = refine(V, F, 1, **kwargs)[-1][0][len(V) + e]
            step = ((new - mid) * normal[faces].sum(axis=1)).sum(axis=1)
            d = np.sqrt(igl.point_mesh_squared_distance(new, Vg, np.asarray(Fg, dtype=np.int64))[0])
            for c in (True, False):
                moved[c].append(step[convex == c] > 1e-12)
                distance[c].append(d[convex == c] / np.ptp(Vg, axis=0).max())
        cells = [f"{np.concatenate(moved[c]).mean():.0%}, {np.median(np.concatenate(distance[c])):.2e} "
                 f"({sum(map(len, moved[c]))} vertices)" for c in (True, False)]
        print(f"| {name} | {label} | " + " | ".join(cells) + " |", flush=True)


def part_cad_training(models, samples):
    pairs = []
    for seed in range(24):  # the seeds and segments of make-data's cad_train pairs
        segments = int(np.random.default_rng(seed).integers(TRAINING_SEGMENTS[0], TRAINING_SEGMENTS[1] + 1))
        pairs.append(solid_pair(training_part(seed), f"CAD training part {seed}", segments))
    print("\n## CAD training parts 0-23, level 3: P2F-PSNR per part (dB)\n")
    print("| model | " + " | ".join(str(k) for k in range(len(pairs))) + " | mean |")
    print("|---|" + "---:|" * (len(pairs) + 1))
    for name, model in [("midpoint", "midpoint"), *models]:
        if not (isinstance(model, str) or is_nmr(model)):
            continue
        kwargs = {"method": model} if isinstance(model, str) else {"model": model}
        psnr = [evaluate(*refine(Vc, Fc, LEVELS, **kwargs)[-1], Vg, Fg, n_samples=samples)["P2F_PSNR"]
                for Vc, Fc, Vg, Fg in pairs]
        print(f"| {name} | " + " | ".join(f"{x:.1f}" for x in psnr) + f" | {np.mean(psnr):.2f} |", flush=True)


def mean_psnr(net, folder, samples):
    """Mean P2F-PSNR at level 3 of a network on a folder of test pairs, and the per-mesh figures."""
    scores = []
    for _, coarse, gt in find_pairs(ROOT / "data_small" / folder):
        (V, F), (Vg, Fg) = load_mesh(coarse, validate=False), load_mesh(gt, validate=False)
        scores.append(evaluate(*refine(V, F, LEVELS, model=net)[-1], Vg, Fg, n_samples=samples)["P2F_PSNR"])
    return np.mean(scores), scores


def part_candidates(models, samples):
    print("\n## Candidates that change every vertex: mean P2F-PSNR at level 3 (per mesh in brackets)\n")
    print("| model | variant | closed (data_small/test) | open (data_small/test_open) |")
    print("|---|---|---|---|")
    variants = {"as published": None, "symmetrised, tangent-plane mirror": symmetrised(False),
                "symmetrised, both mirrors": symmetrised(True),
                "eq. 10 with the shortest half-edge": scaled(lambda L: L.nan_to_num(np.inf).amin(dim=1))}
    for name, model in models:
        if not is_nmr(model):
            continue
        for label, transform in variants.items():
            net = Probe(model, transform)
            cells = []
            for folder in ("test", "test_open") if getattr(model, "boundary", False) else ("test",):
                mean, scores = mean_psnr(net, folder, samples)
                cells.append(f"{mean:.3f} [" + " ".join(f"{x:.2f}" for x in scores) + "]")
            print(f"| {name} | {label} | " + " | ".join(cells + ["-"] * (2 - len(cells))) + " |", flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", choices=("shapes", "inputs", "experiments", "procedural", "cad", "facets",
                                           "cad_training", "candidates"),
                        nargs="+",
                        default=["shapes", "inputs", "experiments", "procedural", "cad", "facets"])
    parser.add_argument("--models", nargs="+", default=list(PRETRAINED), choices=list(PRETRAINED))
    parser.add_argument("--samples", type=int, default=100_000, help="surface samples of the P2F figures")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    models = [(name, load_checkpoint(name)) for name in args.models]
    start = time.perf_counter()
    for part in args.part:
        {"shapes": part_shapes, "inputs": part_inputs, "experiments": part_experiments,
         "procedural": lambda m: part_procedural(m, args.samples), "cad": lambda m: part_cad(m, args.samples),
         "facets": part_facets,
         "cad_training": lambda m: part_cad_training(m, args.samples),
         "candidates": lambda m: part_candidates(m, args.samples)}[part](models)
    print(f"\n({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
