"""Variants of ``nmr-subset``'s training pairs, for the on-surface experiments of docs/training.md.

    python benchmarks/make_subset_pairs.py OUT [--cad-seeds 40] [--cad-val-seeds 6] [--levels 3]
        [--cad-mesh remeshed|tessellated] [--ground-truth closest|normal] [--no-real]
        [--real-pairs 2] [--real-faces 500] [--real-spread 0.2] [--warped-copies 0] [--warp-bends 2]

``nmr-lite make-data --only real_subset_pairs`` and ``--only cad_subset_pairs`` make the pairs ``nmr-subset`` was
trained on; this script makes the variants its table compares. Each pair is a decimation by PyMeshLab's quadric
collapse that keeps the fine vertices where they were (``nmr_lite.data.pairs.make_subset_pair``), with the closest
points on the fine surface of its midpoint subdivisions as ground truth or, with ``--ground-truth normal``, where
the line along the coarse surface's normal meets it (:func:`normal_ground_truth`):

* ``OUT/real/{train,val,open_train,open_val}/``: 2 pairs of every training and validation mesh of the real-mesh
  split (``nmr_lite/data/real_split.csv``), read from CGAL's data set and PyMeshLab's sample meshes, each to
  500 +-20% faces (``--real-pairs``, ``--real-faces``, ``--real-spread``; none with ``--no-real``);
* ``OUT/real/{warped_train,warped_open_train}/``: with ``--warped-copies N``, the pairs of N warped copies of
  every training mesh (``nmr_lite.data.datasets.write_warped_subset_pairs``, its waves ``--warp-bends``);
* ``OUT/cad/{train,val}/``: 2 pairs of each random CAD part ``training_part(seed)`` (seeds 0.. and 100..):
  ``remeshed`` (``nmr_lite.data.cad_parts.remeshed_part``), to 500 +-20% faces;
  ``tessellated``, at 32 or 64 segments as a coarse CAD export tessellates it, decimated 4 to 8 times (at least
  60 faces), so that coarse edges cut across its holes, steps and grooves.

Deterministic: the same files on every run. With ``--real-pairs 6 --real-faces 800 --real-spread 0.5
--warped-copies 1`` it writes the files of ``make-data``'s two parts.
"""

import argparse
import warnings
import zlib
from pathlib import Path

import igl
import numpy as np

from nmr_lite.data.cad_parts import remeshed_part, solid_mesh, training_part
from nmr_lite.data.datasets import REAL_WARPED_PAIRS, write_subset_pairs, write_warped_subset_pairs
from nmr_lite.data.pairs import face_counts, projected_ground_truth
from nmr_lite.data.real_meshes import default_sources, read_corpus
from nmr_lite.mesh.checks import MeshError
from nmr_lite.nmr.topology import subdivision_barycentric


def normal_ground_truth(V, F, V_fine, F_fine, levels, max_ratio=4.0):
    """Where the line along the coarse surface's normal through every subdivision vertex meets ``(V_fine, F_fine)``.

    The normal is the barycentric blend of the coarse mesh's angle-weighted vertex normals; of the hits in
    both directions the nearer is kept, and a vertex whose hit is more than ``max_ratio`` times farther than
    its closest point (or that has none) keeps the closest point. Returns an (nV_levels, 3) float64 array in the
    vertex order of :func:`nmr_lite.nmr.topology.subdivision_barycentric`.
    """
    V, F = np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64)
    V_fine, F_fine = np.asarray(V_fine, dtype=np.float64), np.asarray(F_fine, dtype=np.int64)
    face_ids, W, _, _ = subdivision_barycentric(F, levels)
    P = np.einsum("kc,kcd->kd", W, V[F[face_ids]])
    N = np.einsum("kc,kcd->kd", W, igl.per_vertex_normals(V, F)[F[face_ids]])
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    d2, _, closest = igl.point_mesh_squared_distance(P, V_fine, F_fine)
    tree = igl.AABB()
    tree.init(V_fine, F_fine)
    best_t = np.full(len(P), np.inf)
    gt = closest
    for sign in (1.0, -1.0):
        hit, t, _ = tree.intersect_ray_first(V_fine, F_fine, P, sign * N)
        t = np.where(hit >= 0, np.abs(t), np.inf)
        take = (t < best_t) & (t <= max_ratio * np.sqrt(d2) + 1e-12)
        gt[take] = P[take] + sign * t[take, None] * N[take]
        best_t = np.where(take, t, best_t)
    return gt


def subset_pairs(V, F, name, folder, seed, levels, *, ground_truth="closest", n_faces=500, count=2, spread=0.2):
    """``count`` subset-style pairs of the fine mesh ``(V, F)`` in ``folder``, of ``n_faces`` +-``spread`` faces each.

    Returns the number written (a decimation may stop short of its count)."""
    sizes = face_counts(n_faces, spread, count, np.random.default_rng(seed))
    truth = projected_ground_truth if ground_truth == "closest" else normal_ground_truth
    return written(write_subset_pairs(V, F, name, folder, sizes, levels, ground_truth=truth), count)


def written(failed, asked):
    """Print the decimations that ``failed`` (``[(decimation, why)]``); the number of the ``asked`` ones written."""
    for where, why in failed:
        print(f"skipped {where}: {why}")
    return asked - len(failed)


def tessellated_part(seed):
    """The CAD training part of ``seed`` as a coarse CAD export tessellates it (long thin faces): 32 or 64 segments."""
    return solid_mesh(training_part(seed)(32 * (1 + seed % 2)), f"part {seed}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out")
    parser.add_argument("--cad-seeds", type=int, default=40, help="CAD training parts (seeds 0..N-1)")
    parser.add_argument("--cad-val-seeds", type=int, default=6, help="CAD validation parts (seeds 100..)")
    parser.add_argument("--levels", type=int, default=3)
    parser.add_argument("--no-real", dest="real", action="store_false", help="CAD parts only")
    parser.add_argument("--real-pairs", type=int, default=2, help="pairs of each real mesh")
    parser.add_argument("--real-faces", type=int, default=500, help="their mean face count")
    parser.add_argument("--real-spread", type=float, default=0.2, help="their face counts' spread, a fraction")
    parser.add_argument("--warped-copies", type=int, default=0, help="warped copies of each real training mesh")
    parser.add_argument("--warp-bends", type=int, default=2, help="their waves after the stretch (0: stretch only)")
    parser.add_argument("--cad-mesh", choices=("remeshed", "tessellated"), default="remeshed",
                        help="CAD parts remeshed evenly, or as tessellated and decimated 4 to 8 times")
    parser.add_argument("--ground-truth", choices=("closest", "normal"), default="closest",
                        help="closest points, or where the coarse normal's line meets the fine surface")
    args = parser.parse_args()
    out = Path(args.out)
    warnings.simplefilter("ignore")  # trimesh's and PyMeshLab's chatter while the corpus is read
    meshes, _ = read_corpus(default_sources(), {"train": 1000, "val": 1000, "test": 1600}) if args.real else ([], None)
    count = 0
    for mesh in meshes:
        if mesh.entry.split in ("train", "val"):
            folder = out / "real" / f"{'' if mesh.closed else 'open_'}{mesh.entry.split}"
            folder.mkdir(parents=True, exist_ok=True)
            count += subset_pairs(mesh.V, mesh.F, mesh.name, folder, [0, zlib.crc32(mesh.name.encode())], args.levels,
                                  ground_truth=args.ground_truth, n_faces=args.real_faces, count=args.real_pairs,
                                  spread=args.real_spread)
        if mesh.entry.split == "train" and args.warped_copies:
            folder = out / "real" / f"warped_{'' if mesh.closed else 'open_'}train"
            folder.mkdir(parents=True, exist_ok=True)
            for copy in range(args.warped_copies):
                count += written(write_warped_subset_pairs(mesh.V, mesh.F, mesh.name, folder, copy, args.levels,
                                                           bends=args.warp_bends), REAL_WARPED_PAIRS[1])
    for split, seeds in (("train", range(args.cad_seeds)), ("val", range(100, 100 + args.cad_val_seeds))):
        folder = out / "cad" / split
        folder.mkdir(parents=True, exist_ok=True)
        for seed in seeds:
            try:
                V, F = (remeshed_part if args.cad_mesh == "remeshed" else tessellated_part)(seed)
            except MeshError as exc:
                print(f"skipped part {seed}: {exc}")
                continue
            # a tessellation loses its features to a decimation by 4 to 8, as a CAD export decimated to 800 faces does
            n_faces = 500 if args.cad_mesh == "remeshed" else max(60, len(F) // (4 + seed % 5))
            count += subset_pairs(V, F, f"part{seed:03d}", folder, seed, args.levels, ground_truth=args.ground_truth,
                                  n_faces=n_faces)
    print(f"wrote {count} pairs to {out}")


if __name__ == "__main__":
    main()
