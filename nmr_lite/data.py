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

:func:`make_pair` and :func:`make_training_set` make pairs from a fine mesh
with successive self-parameterization (:mod:`nmr_lite.ssp`). Taught in
notebook 04.
"""

import io
from pathlib import Path
from typing import NamedTuple

import igl
import numpy as np

from nmr_lite.mesh import (
    MeshError,
    atomic_write,
    load_mesh,
    normalize_unit_cube,
    validate_mesh,
)
from nmr_lite.ssp import decimate, map_to_fine
from nmr_lite.topology import subdivision_barycentric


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
    """Write a :class:`TrainingPair` to ``path`` (``.npz``), atomically."""
    buffer = io.BytesIO()
    np.savez_compressed(buffer, V=pair.V.astype(np.float32), F=pair.F.astype(np.int64),
                        gt=pair.gt.astype(np.float32), levels=np.int64(pair.levels))
    atomic_write(path, buffer.getvalue())


def claim_output_folder(folder, patterns, overwrite):
    """Refuse to mix new results with earlier ones in ``folder``; with ``overwrite``, remove the earlier ones.

    Parameters
    ----------
    folder : str or Path
    patterns : sequence of str
        Glob patterns (relative to ``folder``) of what a run writes, e.g. ``["*.npz"]``.
    overwrite : bool

    Raises
    ------
    ValueError
        Naming what would be replaced, when something matches and ``overwrite`` is False.

    Examples
    --------
    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> _ = (folder / "old.npz").write_bytes(b"")
    >>> claim_output_folder(folder, ["*.npz"], overwrite=False)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: ...: already holds 1 file(s) this would replace (old.npz); pass --overwrite ...
    """
    folder = Path(folder)
    found = sorted(p for pattern in patterns for p in folder.glob(pattern) if p.is_file())
    if not found:
        return
    if not overwrite:
        names = ", ".join(str(p.relative_to(folder)) for p in found[:5]) + (", ..." if len(found) > 5 else "")
        raise ValueError(f"{folder}: already holds {len(found)} file(s) this would replace ({names}); "
                         "pass --overwrite (overwrite=True) to replace them")
    for p in found:
        p.unlink()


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


def make_pair(V_fine, F_fine, n_faces, levels=3, seed=0, method="ssp", name="pair", progress=True):
    """One training pair: a coarse mesh and the fine-surface ground truth of its subdivisions.

    Parameters
    ----------
    V_fine : (nV, 3) float array
    F_fine : (nF, 3) int array
        Closed, edge-manifold fine mesh.
    n_faces : int
        Face count of the coarse mesh.
    levels : int
        Subdivision levels ``L`` of the ground truth.
    seed : int or None
        Collapse order (see :func:`decimate`).
    method : {"ssp", "project"}
        ``"ssp"``: ground truth through the successive map (coarse vertices too);
        ``"project"``: the closest point on the fine surface of the coarse
        vertices and then of the midpoints of those.
    name : str
    progress : bool

    Returns
    -------
    TrainingPair
        ``V`` (float32) is the ground truth of the coarse vertices (on the fine
        surface, ``V == gt[:nV0]``), everything in the fine mesh's unit cube.
    """
    if method not in ("ssp", "project"):
        raise ValueError(f"method must be 'ssp' or 'project', got {method!r}")
    Vn = normalize_unit_cube(V_fine, authors=True)[0].astype(np.float64)  # as data_small was made
    F_fine = np.asarray(F_fine, dtype=np.int64)
    dec = decimate(Vn, F_fine, n_faces, seed=seed, progress=progress)
    face_ids, W, _, _ = subdivision_barycentric(dec.F, levels)
    nc = len(dec.V)
    if method == "ssp":
        gt = map_to_fine(dec, face_ids, W)
    else:
        Vc = igl.point_mesh_squared_distance(dec.V, Vn, F_fine)[2]
        mid = np.einsum("kc,kcd->kd", W, Vc[dec.F[face_ids]])
        gt = igl.point_mesh_squared_distance(mid, Vn, F_fine)[2]
        gt[:nc] = Vc
    return TrainingPair(name, gt[:nc].astype(np.float32), dec.F, gt.astype(np.float32), levels)


def face_counts(n_faces, spread, count, rng):
    """``count`` even coarse face counts drawn uniformly in ``n_faces * (1 +- spread)``.

    Even, because a closed triangle mesh has an even face count.
    """
    return 2 * np.round(n_faces * (1 + spread * rng.uniform(-1, 1, count)) / 2).astype(int)


def make_training_set(fine_mesh, out_dir, n_pairs=10, n_faces=500, levels=3, seed=0, method="ssp",
                      face_spread=0.1, prefix=None, progress=True, overwrite=False):
    """Write ``n_pairs`` random decimations of one fine mesh as training pairs.

    Parameters
    ----------
    fine_mesh : str or Path or tuple
        A mesh file (read with :func:`nmr_lite.mesh.load_mesh`) or ``(V, F)``.
    out_dir : str or Path
        Folder for ``PREFIX_000.npz`` ... (created).
    n_pairs : int
    n_faces : int
        Mean coarse face count; pair ``k`` draws it uniformly within
        ``n_faces * (1 +- face_spread)`` (even).
    levels : int
    seed : int
        Pair ``k`` uses collapse seed ``seed + k``.
    method : {"ssp", "project"}
    face_spread : float
    prefix : str or None
        File name prefix; the mesh file's stem by default.
    progress : bool
    overwrite : bool
        Replace the pairs (``*.npz``) already in ``out_dir``; without it they
        are an error, so new and stale pairs never mix.

    Returns
    -------
    list of Path
        The files written.
    """
    if isinstance(fine_mesh, (str, Path)):
        V, F = load_mesh(fine_mesh)
        prefix = prefix or Path(fine_mesh).stem
    else:
        V, F = fine_mesh
        prefix = prefix or "mesh"
    if n_faces >= len(F):
        raise MeshError(f"{prefix}: asked for {n_faces}-face coarse meshes of a mesh with only {len(F)} faces")
    out_dir = Path(out_dir)
    claim_output_folder(out_dir, ["*.npz"], overwrite)
    out_dir.mkdir(parents=True, exist_ok=True)
    counts = face_counts(n_faces, face_spread, n_pairs, np.random.default_rng(seed))
    paths = []
    for k in range(n_pairs):
        name = f"{prefix}_{k:03d}"
        pair = make_pair(V, F, int(counts[k]), levels, seed=seed + k, method=method, name=name, progress=progress)
        path = out_dir / f"{name}.npz"
        save_pair(path, pair)
        paths.append(path)
    return paths


def coarse_mesh(V_fine, F_fine, n_faces, seed=0, progress=False):
    """A coarse test input: SSP decimation with its vertices mapped onto the fine surface.

    Parameters
    ----------
    V_fine : (nV, 3) float array
    F_fine : (nF, 3) int array
    n_faces : int
    seed : int or None
    progress : bool

    Returns
    -------
    V : (nVc, 3) float64 array
        In the fine mesh's unit cube.
    F : (nFc, 3) int64 array
    V_fine : (nV, 3) float64 array
        The fine mesh in its unit cube.
    """
    pair = make_pair(V_fine, F_fine, n_faces, levels=0, seed=seed, progress=progress)
    return pair.V.astype(np.float64), pair.F, normalize_unit_cube(V_fine, authors=True)[0].astype(np.float64)  # as data_small was made
