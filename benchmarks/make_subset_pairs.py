"""Training pairs whose coarse vertices are a subset of the fine ones, for the on-surface experiments of docs/training.md.

    python benchmarks/make_subset_pairs.py OUT [--cad-seeds 40] [--cad-val-seeds 6] [--levels 3]

Writes, each pair a decimation by PyMeshLab's quadric collapse that keeps the fine vertices where they were
(``nmr_lite.data.pairs.coarse_mesh(style="subset")``) to 500 +-20% faces, with the closest points on the fine
surface of its midpoint subdivisions as ground truth (``projected_ground_truth``; no SSP: the decimator keeps no map):

* ``OUT/real/{train,val,open_train,open_val}/``: 2 pairs of every training and validation mesh of the real-mesh
  split (``nmr_lite/data/real_split.csv``), read from CGAL's data set and PyMeshLab's sample meshes;
* ``OUT/cad/{train,val}/``: 2 pairs of each random CAD part ``training_part(seed)`` (seeds 0.. and 100..), at 256
  segments to a circle, remeshed by PyMeshLab's isotropic remeshing (0.8% of the diagonal, creases of 30 degrees
  kept) into the even sampling of a scanned or remeshed part.

Deterministic: the same files on every run. Nothing here ships; it feeds the experiments until one pays.
"""

import argparse
import warnings
import zlib
from pathlib import Path

import numpy as np
import pymeshlab

from nmr_lite.data.cad_parts import solid_mesh, training_part
from nmr_lite.data.pairs import TrainingPair, coarse_mesh, face_counts, projected_ground_truth, save_pair
from nmr_lite.data.real_meshes import default_sources, read_corpus
from nmr_lite.mesh.checks import MeshError, validate_mesh


def subset_pairs(V, F, name, folder, seed, levels):
    """Two subset-style pairs of the fine mesh ``(V, F)`` in ``folder``; the number written (a decimation may stop short)."""
    written = 0
    for k, n_faces in enumerate(face_counts(500, 0.2, 2, np.random.default_rng(seed))):
        try:
            Vc, Fc, Vn = coarse_mesh(V, F, int(n_faces), style="subset")
        except MeshError as exc:
            print(f"skipped {name} ({n_faces} faces): {exc}")
            continue
        gt = projected_ground_truth(Vc, Fc, Vn, F, levels)
        gt[:len(Vc)] = Vc  # the coarse vertices are fine vertices: their own ground truth
        save_pair(folder / f"{name}_subset_{k:03d}.npz",
                  TrainingPair(f"{name}_subset", Vc.astype(np.float32), Fc, gt.astype(np.float32), levels),
                  overwrite=False)
        written += 1
    return written


def remeshed_part(seed):
    """The CAD training part of ``seed`` at 256 segments, remeshed isotropically: ``(V, F)``, closed and valid."""
    V, F = solid_mesh(training_part(seed)(256), f"part {seed}")
    meshes = pymeshlab.MeshSet()
    meshes.add_mesh(pymeshlab.Mesh(V, F))
    meshes.meshing_isotropic_explicit_remeshing(iterations=6, targetlen=pymeshlab.PercentageValue(0.8), featuredeg=30)
    V, F = meshes.current_mesh().vertex_matrix(), meshes.current_mesh().face_matrix().astype(np.int64)
    validate_mesh(V, F, f"remeshed part {seed}")
    return V, F


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out")
    parser.add_argument("--cad-seeds", type=int, default=40, help="CAD training parts (seeds 0..N-1)")
    parser.add_argument("--cad-val-seeds", type=int, default=6, help="CAD validation parts (seeds 100..)")
    parser.add_argument("--levels", type=int, default=3)
    args = parser.parse_args()
    out = Path(args.out)
    warnings.simplefilter("ignore")  # trimesh's and PyMeshLab's chatter while the corpus is read
    meshes, _ = read_corpus(default_sources(), {"train": 1000, "val": 1000, "test": 1600})
    count = 0
    for mesh in meshes:
        if mesh.entry.split in ("train", "val"):
            folder = out / "real" / f"{'' if mesh.closed else 'open_'}{mesh.entry.split}"
            folder.mkdir(parents=True, exist_ok=True)
            count += subset_pairs(mesh.V, mesh.F, mesh.name, folder, [0, zlib.crc32(mesh.name.encode())], args.levels)
    for split, seeds in (("train", range(args.cad_seeds)), ("val", range(100, 100 + args.cad_val_seeds))):
        folder = out / "cad" / split
        folder.mkdir(parents=True, exist_ok=True)
        for seed in seeds:
            try:
                V, F = remeshed_part(seed)
            except MeshError as exc:
                print(f"skipped part {seed}: {exc}")
                continue
            count += subset_pairs(V, F, f"part{seed:03d}", folder, seed, args.levels)
    print(f"wrote {count} pairs to {out}")


if __name__ == "__main__":
    main()
