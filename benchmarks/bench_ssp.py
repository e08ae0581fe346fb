"""Speed of successive self-parameterization (SSP) training-data generation.

    python benchmarks/bench_ssp.py                  # the 30,020-face fish to 500 faces
    python benchmarks/bench_ssp.py --faces 20000 --target 500 --levels 3
    python benchmarks/bench_ssp.py --shape tube --faces 20000 --target 300   # an open shape (two boundary loops)
    python benchmarks/bench_ssp.py --mesh bull.off   # a mesh file, e.g. one of CGAL's (docs/training.md, "Real meshes")

Builds the procedural fish (or, with ``--shape``, seed 0 of an open training
family of ``nmr_lite.data.open_families.OPEN_FAMILIES``) at ``--faces`` faces, or
reads ``--mesh``, then times, separately:

* decimation with the local LSCM flattenings (tqdm bar), greedy (QEM) and
  random (seeded) order: collapses made, collapses refused, seconds;
* the map back to the fine surface of every vertex of levels 0..L;
* the closest-point alternative (``method="project"``) for the same points;
* the whole ``make_placed_pairs`` call (one decimation, both placements of
  its coarse vertices: ``nmr_lite.data.pairs.PLACEMENTS``).

and, per placement, the flipped-subface fraction of the resulting ground truth
per level (against the coarse faces as placed) and the coarse vertices'
distance to the fine surface; the ground truth's largest distance to the fine
surface and, on an open shape, the largest distance of a rim vertex of the
finest level to the fine mesh's rim.
"""

import argparse
import time

import igl
import numpy as np

from nmr_lite.data import ssp
from nmr_lite.data.ssp import flipped_fractions
from nmr_lite.data.pairs import make_placed_pairs
from nmr_lite.mesh.io import load_mesh
from nmr_lite.data.open_families import OPEN_FAMILIES
from nmr_lite.mesh.checks import edge_face_incidence, normalize_unit_cube
from nmr_lite.evaluation.metrics import feature_distances
from nmr_lite.data.shapes import fish
from nmr_lite.nmr.topology import subdivision_barycentric, subdivision_levels


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--faces", type=int, default=31500, help="fine fish face count asked for (31,500 gives 30,020)")
    parser.add_argument("--target", type=int, default=500, help="coarse face count")
    parser.add_argument("--levels", type=int, default=3)
    parser.add_argument("--shape", default="fish", choices=("fish", *OPEN_FAMILIES),
                        help="the fish, or seed 0 of an open training family (a mesh with boundary)")
    parser.add_argument("--mesh", help="a mesh file instead of --shape (closed or open)")
    args = parser.parse_args()

    start = time.perf_counter()
    if args.mesh:
        V, F = load_mesh(args.mesh)
        args.shape = args.mesh
    else:
        V, F = fish(args.faces) if args.shape == "fish" else OPEN_FAMILIES[args.shape](0, n_faces=args.faces)
    print(f"fine {args.shape}: {len(F)} faces, {len(V)} vertices, built in {time.perf_counter() - start:.1f} s")
    Vn = normalize_unit_cube(V, authors=True)[0].astype(np.float64)  # the unit cube make_pair's ground truth is in

    for seed in (None, 0):
        start = time.perf_counter()
        dec = ssp.decimate(Vn, F, args.target, seed=seed, progress=True)
        t_dec = time.perf_counter() - start
        order = "QEM greedy" if seed is None else f"random (seed {seed})"
        print(f"decimate {order}: {len(F)} -> {len(dec.F)} faces, {len(dec.collapses)} collapses ({dec.refused} refused) in {t_dec:.1f} s "
              f"({1e3 * t_dec / len(dec.collapses):.2f} ms per collapse)")

    face_ids, W, _, _ = subdivision_barycentric(dec.F, args.levels)
    start = time.perf_counter()
    ssp.map_to_fine(dec, face_ids, W)
    t_map = time.perf_counter() - start
    mid = np.einsum("kc,kcd->kd", W, dec.V[dec.F[face_ids]])
    start = time.perf_counter()
    igl.point_mesh_squared_distance(mid, Vn, F)
    t_proj = time.perf_counter() - start
    print(f"map {len(W)} level-0..{args.levels} vertices to the fine surface: SSP {t_map:.2f} s, closest point {t_proj:.2f} s")

    start = time.perf_counter()
    pairs = make_placed_pairs(V, F, args.target, levels=args.levels, seed=0, progress=False)
    print(f"make_placed_pairs (ssp, seed 0): {time.perf_counter() - start:.1f} s")
    for placement, pair in pairs.items():
        off = np.sqrt(igl.point_mesh_squared_distance(pair.V.astype(np.float64), Vn, F)[0])
        print(f"  {placement}: coarse vertices to the fine surface: mean {off.mean():.1e}, max {off.max():.1e}; "
              "flipped gt subfaces per level: "
              + ", ".join(f"L{l} {100 * f:.2f}%" for l, f in enumerate(flipped_fractions(pair), 1)))
    pair = pairs["surface"]
    gt = pair.gt.astype(np.float64)
    print(f"ground truth to the fine surface: max {np.sqrt(igl.point_mesh_squared_distance(gt, Vn, F)[0].max()):.1e}")
    rims = [E[count == 1] for E, count in (edge_face_incidence(F), edge_face_incidence(subdivision_levels(pair.F, args.levels)[-1].faces))]
    if len(rims[0]):
        print(f"level-{args.levels} rim vertices to the fine rim: max "
              f"{feature_distances(gt[np.unique(rims[1])], Vn, rims[0]).max():.1e}")


if __name__ == "__main__":
    main()
