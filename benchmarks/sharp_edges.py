"""How far each model moves the new vertices of a coarse mesh's sharp edges, against how far they should move.

    python benchmarks/sharp_edges.py out/real/real_val_inputs_subset/couplingdown MODEL [MODEL ...] [--rules none]
    python benchmarks/sharp_edges.py out/subset/real_subset_train/turbine_subset_000.npz MODEL [MODEL ...]

Reads ``FOLDER/NAME_coarse.ply`` and ``FOLDER/NAME_gt.ply`` (what ``make-data --only real_val_inputs`` and
``eval`` use), or a training pair, whose fine surface is the ground truth of its last level (to see whether a
model fits its own training pairs). It refines the coarse mesh one level with every model and, for the new
vertices of the coarse edges whose dihedral angle is above ``--angle`` (45 degrees), binned by how far the closest
point of the fine surface lies from the edge's midpoint (in edge lengths), prints: the count, the share whose
closest point lies outward (along the two faces' normals), the median angle, and per model the median move in edge
lengths, the median cosine between the move and the way to the closest point, and the mean squared distance left
to the fine surface (units of the fine mesh's largest extent, squared, x 1e-6), beside midpoint subdivision's.
"""

import argparse
import warnings

import igl
import numpy as np
import trimesh

from nmr_lite.api import refine
from nmr_lite.checkpoints.format import load_checkpoint
from nmr_lite.data.pairs import load_pair
from nmr_lite.mesh.io import load_mesh
from nmr_lite.nmr.topology import subdivision_levels

BINS = (0.0, 0.02, 0.1, 0.3, np.inf)
"""Bin edges of the closest point's distance from the midpoint, in edge lengths."""


def sharp_edge_table(V, F, V_fine, F_fine, models, angle=45.0, rules="all"):
    """The rows this script prints, as strings, for the coarse mesh ``(V, F)`` and its fine surface."""
    edges = subdivision_levels(F, 1)[0].edges  # new vertex len(V) + e is the midpoint of edges[e]
    mesh = trimesh.Trimesh(V, F, process=False)
    adjacent = np.sort(mesh.face_adjacency_edges, axis=1)
    order = {tuple(e): k for k, e in enumerate(adjacent)}
    flap = np.array([order.get(tuple(e), -1) for e in np.sort(edges, axis=1)])
    dihedral = np.where(flap >= 0, np.degrees(mesh.face_adjacency_angles[flap]), 0.0)
    normal = mesh.face_normals[mesh.face_adjacency[flap]].sum(axis=1)
    mid = V[edges].mean(axis=1)
    length = np.linalg.norm(V[edges[:, 0]] - V[edges[:, 1]], axis=1)
    scale = np.ptp(V_fine, axis=0).max()
    to_surface = igl.point_mesh_squared_distance(mid, V_fine, F_fine)[2] - mid
    ratio = np.linalg.norm(to_surface, axis=1) / length
    moves = {label: np.asarray(refine(V, F, 1, load_checkpoint(path, rules=rules))[-1][0])[len(V):] - mid
             for label, path in models.items()}
    sharp = (flap >= 0) & (dihedral > angle)
    rows = [f"{sharp.sum()} of {len(edges)} coarse edges sharper than {angle:g} degrees"]
    for lo, hi in zip(BINS[:-1], BINS[1:]):
        pick = sharp & (ratio >= lo) & (ratio < hi)
        if not pick.any():
            continue
        outward = np.mean(np.sum(to_surface[pick] * normal[pick], axis=1) > 0)
        row = f"closest point {lo:g}-{hi:g} edge lengths away: {pick.sum()} edges, {outward:.0%} outward, " \
              f"median angle {np.median(dihedral[pick]):.0f};"
        for label, move in moves.items():
            m, g = move[pick], to_surface[pick]
            cosine = np.sum(m * g, axis=1) / (np.linalg.norm(m, axis=1) * np.linalg.norm(g, axis=1) + 1e-30)
            left = igl.point_mesh_squared_distance(mid[pick] + m, V_fine, F_fine)[0] / scale ** 2
            row += f" {label}: move {np.median(np.linalg.norm(m, axis=1) / length[pick]):.3f}, cosine " \
                   f"{np.median(cosine):.2f}, left {1e6 * left.mean():.1f};"
        rows.append(row + f" midpoint left {1e6 * np.mean(np.sum(to_surface[pick] ** 2, axis=1)) / scale ** 2:.1f}")
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("source", help="FOLDER/NAME of a coarse and fine mesh, or a training pair (.npz)")
    parser.add_argument("models", nargs="+", help="checkpoint files or shipped names")
    parser.add_argument("--angle", type=float, default=45.0, help="dihedral angle above which an edge is sharp")
    parser.add_argument("--rules", default="all", help="the rules the models refine with (all, none, names)")
    args = parser.parse_args()
    warnings.simplefilter("ignore")  # trimesh's chatter on reading
    if args.source.endswith(".npz"):
        pair = load_pair(args.source)
        V, F = pair.V, pair.F
        V_fine, F_fine = pair.gt_level(pair.levels), subdivision_levels(F, pair.levels)[-1].faces
    else:
        V, F = load_mesh(f"{args.source}_coarse.ply")
        V_fine, F_fine = load_mesh(f"{args.source}_gt.ply")
    models = {str(path).split("/")[-1].removesuffix(".pt"): path for path in args.models}
    print("\n".join(sharp_edge_table(V, F, V_fine, F_fine, models, args.angle, args.rules)))


if __name__ == "__main__":
    main()
