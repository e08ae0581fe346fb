"""Training pairs on disk: a coarse mesh and the ground truth of its subdivided vertices.

One pair is one ``.npz`` file holding

* ``V`` (nV0, 3) float32: the coarse mesh's positions,
* ``F`` (nF0, 3) int64: its faces,
* ``gt`` (nV_L, 3) float32: ground-truth positions of every vertex of the
  L-times midpoint-subdivided mesh on the fine surface. Old vertices keep their
  indices, so the ground truth of level ``l`` is ``gt[:nV_l]``.
* ``levels`` (int): L.

All positions are in the fine mesh's unit cube (the paper scales every mesh to
a unit cube before making data). A training set is a folder of such files.
"""

from pathlib import Path
from typing import NamedTuple

import numpy as np

from nmr_lite.mesh import MeshError, validate_mesh


class TrainingPair(NamedTuple):
    """A coarse mesh ``(V, F)`` and the ground truth ``gt`` of its ``levels`` subdivisions."""

    name: str
    V: np.ndarray
    F: np.ndarray
    gt: np.ndarray
    levels: int

    def gt_level(self, level):
        """Ground-truth positions of level ``level`` (1-based): the first ``nV_level`` rows."""
        return self.gt[: level_vertex_counts(len(self.V), len(self.F), level)[-1]]


def level_vertex_counts(n_vertices, n_faces, levels):
    """Vertex counts of levels 0..levels of midpoint subdivision of a closed mesh.

    A closed triangle mesh has ``3 nF / 2`` edges; each level adds one vertex per
    edge and quadruples the faces.

    Parameters
    ----------
    n_vertices, n_faces : int
        Of the coarse mesh.
    levels : int

    Returns
    -------
    list of int
        ``levels + 1`` counts, the coarse mesh's first.
    """
    counts = [n_vertices]
    for _ in range(levels):
        counts.append(counts[-1] + 3 * n_faces // 2)
        n_faces *= 4
    return counts


def save_pair(path, pair):
    """Write a :class:`TrainingPair` to ``path`` (``.npz``)."""
    np.savez_compressed(path, V=pair.V.astype(np.float32), F=pair.F.astype(np.int64),
                        gt=pair.gt.astype(np.float32), levels=np.int64(pair.levels))


def load_pair(path):
    """Read and check one training pair.

    Raises
    ------
    MeshError
        If the file is not a pair, the coarse mesh is invalid, or ``gt`` has the
        wrong size or non-finite values.
    """
    path = Path(path)
    try:
        with np.load(path) as z:
            V, F, gt, levels = z["V"], z["F"], z["gt"], int(z["levels"])
    except (OSError, KeyError, ValueError) as exc:
        raise MeshError(f"{path}: not a training pair (.npz with V, F, gt, levels): {exc}") from exc
    validate_mesh(V, F, str(path))
    expected = level_vertex_counts(len(V), len(F), levels)[-1]
    if gt.shape != (expected, 3):
        raise MeshError(f"{path}: gt has shape {gt.shape}, expected ({expected}, 3) for {levels} levels")
    if not np.all(np.isfinite(gt)):
        raise MeshError(f"{path}: gt has NaN or infinite values")
    return TrainingPair(path.stem, V, F, gt, levels)


def load_training_set(folder):
    """All pairs in a folder, sorted by file name.

    Parameters
    ----------
    folder : str or Path

    Returns
    -------
    list of TrainingPair
    """
    folder = Path(folder)
    files = sorted(folder.glob("*.npz"))
    if not files:
        raise MeshError(f"{folder}: no training pairs (*.npz) found")
    return [load_pair(f) for f in files]
