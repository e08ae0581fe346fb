"""Speed of NMR refinement on this machine, in the columns of the paper's Table 4.

    python benchmarks/bench_refine.py            # all four parts
    python benchmarks/bench_refine.py --part table4|loop|memory|adaptive

* table4: one level for inputs of 100 ... 25,600 faces: preprocessing (topology
  update + half-flaps + descriptor), network, I/O (read input OBJ, write output
  OBJ), total. Median of several runs.
* loop: 3 levels of an 800-face mesh, NMR against libigl's ``igl.loop``.
* memory: level 3 of a 25,600-face mesh (1.6M faces) in a fresh process,
  peak resident memory.
* adaptive: adaptive refinement against uniform refinement at the same output
  size, wall and CPU seconds and peak memory, each in a fresh process
  (``benchmarks/bench_adaptive.py --part cost``, which it runs).

Uses the authors' Thingi10K checkpoint when their files are found
(``nmr_lite.checkpoints.shipped.authors_release``), otherwise a randomly initialised
network of the same size (the cost is the same).
"""

import argparse
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import igl
import numpy as np
import torch
import trimesh

from nmr_lite import load_checkpoint, load_mesh, refine, save_mesh
from nmr_lite.checkpoints.shipped import authors_release
from nmr_lite.nmr.descriptor import ring_input
from nmr_lite.mesh.checks import normalize_unit_cube
from nmr_lite.nmr.model import NMR
from nmr_lite.nmr.operators import level_operators
from nmr_lite.nmr.topology import subdivision_levels

RELEASE = authors_release()


def bumpy_torus(n_faces, seed=0):
    """A closed, gently perturbed torus with exactly ``n_faces = 2 * major * minor`` faces."""
    minor = int(np.sqrt(n_faces / 4))
    while n_faces % (2 * minor):
        minor -= 1
    mesh = trimesh.creation.torus(1.0, 0.4, major_sections=n_faces // (2 * minor), minor_sections=minor)
    rng = np.random.default_rng(seed)
    V = mesh.vertices * (1 + 0.02 * rng.standard_normal((len(mesh.vertices), 1)))
    return V, np.asarray(mesh.faces)


def network():
    if RELEASE is not None and (RELEASE / "ckpt" / "thingi10k_netparams.dat").is_file():
        return load_checkpoint(RELEASE / "ckpt" / "thingi10k_netparams.dat"), "authors' Thingi10K checkpoint"
    torch.manual_seed(0)
    return NMR().eval(), "random-init NMR (the authors' files were not found)"


def one_level_timings(model, V, F, tmp):
    """Seconds for (preprocessing, network, I/O) of one NMR level."""
    t0 = time.perf_counter()
    save_mesh(tmp / "in.obj", V, F)
    V, F = load_mesh(tmp / "in.obj")
    t_in = time.perf_counter() - t0
    Vn, _, _ = normalize_unit_cube(V)
    P = torch.as_tensor(Vn, dtype=torch.float32)
    with torch.no_grad():  # the steps of NMR.refine_level, timed apart
        t0 = time.perf_counter()
        (level,) = subdivision_levels(F, 1)
        ops = level_operators(level, P.dtype, gradients=False)
        P1 = ops.subdivide @ P
        l1 = ops.laplacian @ P1
        f = torch.cat([P1, l1, ops.laplacian @ l1], dim=1)
        X, R, s = ring_input(f[ops.ring], model.tie_tolerance)
        t_pre = time.perf_counter() - t0
        t0 = time.perf_counter()
        r = model.filter(X)
        P1[len(P):] += s[:, None] * torch.einsum("nab,na->nb", R, r)  # eq. 10
        t_net = time.perf_counter() - t0
    t0 = time.perf_counter()
    save_mesh(tmp / "out.obj", P1.numpy(), level.faces)
    t_io = t_in + time.perf_counter() - t0
    return t_pre, t_net, t_io


def table4(model, repeats=5):
    print("| input faces | output faces | preprocessing (s) | network (s) | I/O (s) | total (s) |")
    print("|---:|---:|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as tmp:
        for n_faces in (100, 400, 1600, 6400, 25600):
            V, F = bumpy_torus(n_faces)
            runs = np.array([one_level_timings(model, V, F, Path(tmp)) for _ in range(repeats)])
            pre, net, io = np.median(runs, axis=0)
            print(f"| {n_faces:,} | {4 * n_faces:,} | {pre:.4f} | {net:.4f} | {io:.4f} | {pre + net + io:.4f} |")


def loop_comparison(model, repeats=5):
    V, F = bumpy_torus(800)
    t_nmr, t_loop = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        refine(V, F, 3, model=model)
        t_nmr.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        igl.loop(V, F, 3)
        t_loop.append(time.perf_counter() - t0)
    a, b = np.median(t_nmr), np.median(t_loop)
    print(f"3 levels of an 800-face mesh: NMR {a:.4f} s, igl.loop {b:.4f} s, ratio {a / b:.1f}x (median of {repeats})")


def memory_child():
    model, _ = network()
    V, F = bumpy_torus(25600)
    t0 = time.perf_counter()
    levels = refine(V, F, 3, model=model, chunk_size=100_000)
    seconds = time.perf_counter() - t0
    peak_gb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    print(f"level 3 of a 25,600-face mesh: {len(levels[-1][1]):,} faces in {seconds:.2f} s, peak resident memory {peak_gb:.2f} GB")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--part", choices=["table4", "loop", "memory", "adaptive", "all"], default="all")
    parser.add_argument("--memory-child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.memory_child:
        memory_child()
        return
    model, label = network()
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, network: {label}\n")
    if args.part in ("table4", "all"):
        table4(model)
        print()
    if args.part in ("loop", "all"):
        loop_comparison(model)
    if args.part in ("memory", "all"):
        # a fresh process, so the peak belongs to this run alone
        subprocess.run([sys.executable, __file__, "--memory-child"], check=True)
    if args.part in ("adaptive", "all"):
        subprocess.run([sys.executable, str(Path(__file__).with_name("bench_adaptive.py")), "--part", "cost"], check=True)


if __name__ == "__main__":
    main()
