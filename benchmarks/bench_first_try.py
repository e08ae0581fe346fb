"""A newcomer's first try: real meshes decimated by igl.qslim, refined 3 levels by each method, scored against the original.

    python benchmarks/bench_first_try.py [--faces 1000] [--samples 20000]

Reads CGAL's data set (Debian's libcgal-demo, /usr/share/doc/libcgal-dev/data.tar.gz): the closed meshes of the
real-mesh dataset's test split that no model saw in training (armadillo, elephant, fandisk, homer, rotor). Prints
P2F-PSNR (dB) at level 3 of midpoint subdivision, the default model and the model for sampled inputs, and each
network's lead over midpoint. docs/results.md, "Which model for which input", holds the figures.
"""

import argparse
import tarfile
import tempfile
import warnings
from pathlib import Path

import igl

from nmr_lite import refine
from nmr_lite.checkpoints.shipped import DEFAULT_MODEL, INPUT_KINDS
from nmr_lite.evaluation.metrics import evaluate
from nmr_lite.mesh.checks import Note
from nmr_lite.mesh.io import load_mesh

SOURCE = Path("/usr/share/doc/libcgal-dev/data.tar.gz")
MESHES = ("armadillo.off", "elephant.off", "fandisk.off", "homer.off", "rotor_small.off")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--faces", type=int, default=1000, help="faces of the qslim decimation")
    parser.add_argument("--samples", type=int, default=20_000, help="surface samples of the metric")
    args = parser.parse_args()
    methods = {"midpoint": {"method": "midpoint"}, DEFAULT_MODEL: {}, INPUT_KINDS["sampled"][0]: {"model": INPUT_KINDS["sampled"][0]}}
    print("| mesh | " + " | ".join(methods) + " |\n|---|" + "---:|" * len(methods))
    with tempfile.TemporaryDirectory() as scratch, tarfile.open(SOURCE) as archive:
        for member in archive:
            if Path(member.name).name not in MESHES:
                continue
            path = Path(scratch) / Path(member.name).name
            path.write_bytes(archive.extractfile(member).read())
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", Note)  # colours of CGAL's files are not read
                V, F = load_mesh(path)
            coarse = igl.qslim(V, F, args.faces)[:2]
            psnr = {label: evaluate(*refine(*coarse, 3, **kwargs)[-1], V, F, n_samples=args.samples)["P2F_PSNR"]
                    for label, kwargs in methods.items()}
            cells = [f"{psnr[label]:.2f}" + ("" if label == "midpoint" else f" ({psnr[label] - psnr['midpoint']:+.2f})")
                     for label in methods]
            print(f"| {path.stem} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
