"""Training pairs on disk: a coarse mesh and the ground truth of its subdivided vertices.

A pair is one ``.npz`` file (:data:`PAIR_FIELDS`): ``V`` (nV0, 3) float32, the coarse
positions (:data:`PLACEMENTS`); ``F`` (nF0, 3) int64; ``gt`` (nV_L, 3) float32, the
fine-surface positions of every vertex of L midpoint subdivisions (old vertices keep their
indices: level ``l`` is ``gt[:nV_l]``); ``levels``, L. Positions are in the fine mesh's unit
cube, computed as the authors' code does (``normalize_unit_cube(V, authors=True)``, float32).
"""

import io
import zipfile
import zlib
from pathlib import Path
from typing import NamedTuple

import igl
import numpy as np

from nmr_lite.arguments import ArgumentError, check_bool, check_int, check_path, check_real, check_str
from nmr_lite.mesh.checks import (
    MeshError,
    check_arrays,
    check_refinement_size,
    edge_face_incidence,
    normalize_unit_cube,
    validate_mesh,
)
from nmr_lite.mesh.files import atomic_write, claim_output_folder
from nmr_lite.mesh.io import load_mesh
from nmr_lite.data.ssp import decimate, map_to_fine
from nmr_lite.nmr.topology import subdivision_barycentric

PLACEMENTS = ("surface", "quadric")
"""Where a pair's coarse vertices sit: on the fine surface (``V == gt[:nV0]``), or where SSP's quadrics put them."""

COARSE_STYLES = (*PLACEMENTS, "qslim", "meshlab", "subset")
"""Decimation styles of a coarse test input: the SSP :data:`PLACEMENTS`, ``igl.qslim``, PyMeshLab's quadric collapse
(optimal placement, or keeping a subset of the fine vertices)."""


class TrainingPair(NamedTuple):
    """A coarse mesh ``(V, F)`` and the ground truth ``gt`` of its ``levels`` subdivisions, as in a pair file.

    Examples
    --------
    >>> F = np.array([[3, 1, 0], [3, 0, 2], [3, 2, 1], [0, 1, 2]])  # a tetrahedron
    >>> TrainingPair("tet", np.eye(4, 3), F, np.zeros((34, 3)), levels=2).gt_level(1).shape  # 4 + 6 vertices
    (10, 3)
    """

    name: str
    V: np.ndarray
    F: np.ndarray
    gt: np.ndarray
    levels: int

    def gt_level(self, level):
        """Ground-truth positions of level ``level`` (0: the coarse vertices): the first ``nV_level`` rows."""
        n_boundary = int((edge_face_incidence(self.F)[1] == 1).sum())
        return self.gt[: level_vertex_counts(len(self.V), len(self.F), level, n_boundary)[-1]]


def level_vertex_counts(n_vertices, n_faces, levels, n_boundary_edges=0):
    """Vertex counts of levels 0..``levels`` of midpoint subdivision (``levels + 1`` ints, the coarse mesh's first).

    Examples
    --------
    >>> level_vertex_counts(4, 4, 3), level_vertex_counts(3, 1, 2, 3)  # a tetrahedron; a triangle (3 boundary edges)
    ([4, 10, 34, 130], [3, 6, 15])
    """
    counts = [n_vertices]
    for _ in range(levels):
        counts.append(counts[-1] + (3 * n_faces + n_boundary_edges) // 2)
        n_faces, n_boundary_edges = 4 * n_faces, 2 * n_boundary_edges
    return counts


def save_pair(path, pair, overwrite=True):
    """Write a :class:`TrainingPair` to ``path`` (``.npz``: float32 positions, int64 faces), atomically.

    With ``overwrite=False`` the name is claimed by exclusive creation (:func:`nmr_lite.mesh.files.atomic_write`).

    Examples
    --------
    >>> import tempfile
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    >>> save_pair(path := Path(tempfile.mkdtemp()) / "tet.npz", TrainingPair("tet", V, F, np.zeros((10, 3)), 1))
    >>> load_pair(path).V.dtype, load_pair(path).gt.shape
    (dtype('float32'), (10, 3))
    """
    buffer = io.BytesIO()
    np.savez_compressed(buffer, V=pair.V.astype(np.float32), F=pair.F.astype(np.int64),
                        gt=pair.gt.astype(np.float32), levels=np.int64(pair.levels))
    atomic_write(path, buffer.getvalue(), overwrite)


def load_pair(path):
    """Read and check one pair file: a :class:`TrainingPair` named after the file's stem.

    Refuses (``MeshError``) a missing, truncated or foreign file, a field missing or of the wrong
    dtype or shape (:data:`PAIR_FIELDS`; Python objects are never unpickled), an invalid coarse
    mesh (a boundary is allowed), and a ``gt`` of the wrong size or with non-finite values.

    Examples
    --------
    >>> import tempfile
    >>> np.savez(path := Path(tempfile.mkdtemp()) / "pair.npz", V=np.zeros((3, 3)))
    >>> load_pair(path)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    nmr_lite.mesh.checks.MeshError: ...pair.npz: not a training pair (.npz with V, F, gt, levels): missing ['F', 'gt', 'levels']
    """
    path = check_path("path", path)
    if not path.is_file():
        raise MeshError(f"{path}: no such file" + (" (a folder)" if path.is_dir() else ""))
    arrays = _read_fields(path)
    for key, (kinds, ndim, description) in PAIR_FIELDS.items():
        a = arrays[key]
        if a.dtype.kind not in kinds or a.ndim != ndim or (ndim == 2 and a.shape[1] != 3):
            raise MeshError(f"{path}: field {key!r} must be {description}, holds {a.dtype} of shape {a.shape}")
    V, F, gt, levels = arrays["V"], arrays["F"], arrays["gt"], int(arrays["levels"])
    if levels < 1 or levels > 1 + np.log(max(len(gt), 1)) / np.log(4):  # level L has more than 4^(L-1) vertices
        raise MeshError(f"{path}: field 'levels' is {levels}, which gt of shape {gt.shape} cannot hold")
    validate_mesh(V, F, str(path), allow_boundary=True)
    expected = level_vertex_counts(len(V), len(F), levels, int((edge_face_incidence(F)[1] == 1).sum()))[-1]
    if gt.shape != (expected, 3):
        raise MeshError(f"{path}: gt has shape {gt.shape}, expected ({expected}, 3) for {levels} levels")
    if not np.all(np.isfinite(gt)):
        raise MeshError(f"{path}: gt has NaN or infinite values")
    return TrainingPair(path.stem, V, F, gt, levels)


PAIR_FIELDS = {
    "V": ("f", 2, "a float array of shape (nV, 3)"), "F": ("iu", 2, "an integer array of shape (nF, 3)"),
    "gt": ("f", 2, "a float array of shape (nV_L, 3)"), "levels": ("iu", 0, "an integer (a 0-d array)")}
"""The fields of a pair file: dtype kinds, dimensions and what :func:`load_pair` says they must be."""

_UNREADABLE = (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error, NotImplementedError,
               RuntimeError)
"""What numpy and zipfile raise on a truncated, corrupt or foreign file."""


def _read_fields(path):
    """The arrays of a pair file by field, each read here, or a :class:`MeshError` naming the file and the field."""
    what = "not a training pair (.npz with V, F, gt, levels)"
    try:
        archive = np.load(path)  # never unpickles: allow_pickle=False
    except _UNREADABLE:
        raise MeshError(f"{path}: {what}: it cannot be read as .npz (truncated, corrupt or another format)") from None
    if not isinstance(archive, np.lib.npyio.NpzFile):
        raise MeshError(f"{path}: {what}: it holds one array, not an archive of fields")
    with archive:
        missing = [key for key in PAIR_FIELDS if key not in archive.files]
        if missing:
            raise MeshError(f"{path}: {what}: missing {missing}")
        arrays = {}
        for key in PAIR_FIELDS:
            try:
                arrays[key] = archive[key]
            except ValueError as exc:
                if "allow_pickle" not in str(exc):
                    raise MeshError(f"{path}: field {key!r} cannot be read (truncated or corrupt file)") from None
                raise MeshError(f"{path}: field {key!r} holds Python objects, not numbers; a pair file holds numeric "
                                "arrays only, and nmr_lite never unpickles one") from None
            except _UNREADABLE:
                raise MeshError(f"{path}: field {key!r} cannot be read (truncated or corrupt file)") from None
    return arrays


def pair_files(sources):
    """The ``.npz`` pairs named by ``sources`` (a folder or ``.npz`` file, or a list of them), in order.

    A folder gives its ``*.npz`` sorted by name. Refuses (``MeshError``) a folder without pairs,
    a path that is neither a folder nor an ``.npz`` file, and a pair named twice.

    Examples
    --------
    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> _ = [(folder / name).write_bytes(b"") for name in ("b.npz", "a.npz")]
    >>> [f.name for f in pair_files(folder)], [f.name for f in pair_files([folder / "b.npz", folder / "a.npz"])]
    (['a.npz', 'b.npz'], ['b.npz', 'a.npz'])
    """
    seen = {}  # resolved path -> the path as named, in order
    for source in [sources] if isinstance(sources, (str, Path)) else sources:
        source = Path(source)
        if source.is_dir():
            found = sorted(source.glob("*.npz"))
            if not found:
                raise MeshError(f"{source}: no training pairs (*.npz) found")
        elif source.suffix == ".npz" and source.is_file():
            found = [source]
        else:
            raise MeshError(f"{source}: no training pairs (*.npz) found: not a folder or an .npz file")
        for f in found:
            if f.resolve() in seen:
                raise MeshError(f"{f}: named twice among the training pairs")
            seen[f.resolve()] = f
    return list(seen.values())


def load_training_set(folder):
    """Every pair of :func:`pair_files` ``(folder)``, read by :func:`load_pair`: a list of :class:`TrainingPair`.

    Examples
    --------
    >>> import tempfile, trimesh
    >>> ico, folder = trimesh.creation.icosphere(1), Path(tempfile.mkdtemp())  # 80 faces
    >>> _ = make_training_set((ico.vertices, ico.faces), folder, n_pairs=2, n_faces=40, levels=1, progress=False)
    >>> [pair.name for pair in load_training_set(folder)]
    ['mesh_000', 'mesh_001']
    """
    return [load_pair(f) for f in pair_files(folder)]


def make_pair(V_fine, F_fine, n_faces, levels=3, seed=0, method="ssp", *, name="pair", progress=True,
              placement="surface"):
    """One training pair: an SSP decimation of a fine mesh and the fine-surface ground truth of its subdivisions.

    Parameters
    ----------
    V_fine, F_fine : (nV, 3) float array, (nF, 3) int array
        Edge-manifold, closed or with boundary; moved into its unit cube as the authors' code does.
    n_faces, levels : int
        The coarse mesh's face count (at most nF) and the ground truth's levels L (0 or more).
    seed : int or None
        Collapse order (:func:`nmr_lite.data.ssp.decimate`).
    method : {"ssp", "project"}
        Ground truth through SSP's successive map, or by closest points (:func:`projected_ground_truth`).
    name, progress : str, bool
    placement : {"surface", "quadric"}
        :data:`PLACEMENTS`; ``F`` and ``gt`` do not depend on it.

    Returns
    -------
    TrainingPair
        In the fine mesh's unit cube: ``V`` and ``gt`` float32, ``F`` int64.

    Raises
    ------
    MeshError, nmr_lite.arguments.ArgumentError
        For arrays that are not a triangle mesh; for another argument of the wrong type or out of range.

    Examples
    --------
    >>> import trimesh
    >>> ico = trimesh.creation.icosphere(1)  # 80 faces
    >>> pair = make_pair(ico.vertices, ico.faces, 40, levels=1, progress=False)
    >>> pair.V.shape, pair.F.shape, pair.gt.shape, bool((pair.gt[:len(pair.V)] == pair.V).all())
    ((22, 3), (40, 3), (82, 3), True)
    """
    placement = check_str("placement", placement, PLACEMENTS)
    return make_placed_pairs(V_fine, F_fine, n_faces, levels, seed, method, name=name, progress=progress,
                             placements=(placement,))[placement]


def _check_placements(placements):
    """The placements asked for, each one of :data:`PLACEMENTS`, at least one."""
    placements = tuple(check_str("placement", p, PLACEMENTS) for p in placements)
    if not placements:
        raise ArgumentError(f"placement: name at least one of {', '.join(map(repr, PLACEMENTS))}")
    return placements


def make_placed_pairs(V_fine, F_fine, n_faces, levels=3, seed=0, method="ssp", *, name="pair", progress=True,
                      placements=PLACEMENTS, max_miss=None):
    """The pairs of one decimation, one per placement: a dict placement -> :class:`TrainingPair`.

    The arguments are :func:`make_pair`'s; the pairs share ``F`` and ``gt``. ``max_miss``
    (a fraction of ``n_faces``) refuses with ``MeshError``, before any ground truth is
    mapped, a decimation that stops farther than that (and more than one face) from
    ``n_faces``; an empty ``placements`` is an ``ArgumentError``.

    Examples
    --------
    >>> import trimesh
    >>> ico = trimesh.creation.icosphere(1)  # 80 faces
    >>> pairs = make_placed_pairs(ico.vertices, ico.faces, 40, levels=1, progress=False)
    >>> [(p, pair.V.shape) for p, pair in pairs.items()], bool((pairs["quadric"].gt == pairs["surface"].gt).all())
    ([('surface', (22, 3)), ('quadric', (22, 3))], True)
    """
    name = check_str("name", name)
    V_fine, F_fine = check_arrays(V_fine, F_fine, name)
    n_faces, levels = check_int("n_faces", n_faces, minimum=1), check_int("levels", levels, minimum=0)
    if n_faces > len(F_fine):
        raise ArgumentError(f"n_faces must be at most the fine mesh's {len(F_fine)} faces, got {n_faces}")
    seed = None if seed is None else check_int("seed", seed, minimum=0)
    method, progress = check_str("method", method, ("ssp", "project")), check_bool("progress", progress)
    placements = _check_placements(placements)
    max_miss = None if max_miss is None else check_real("max_miss", max_miss, minimum=0)
    if levels:
        check_refinement_size(n_faces, levels, kind="scheme", name=name)  # the ground truth of every level, before SSP
    Vn = normalize_unit_cube(V_fine, authors=True)[0].astype(np.float64)  # as data_small was made
    dec = decimate(Vn, F_fine, n_faces, seed=seed, progress=progress)
    if max_miss is not None and abs(len(dec.F) - n_faces) > max(max_miss * n_faces, 1):  # one below: an open mesh
        raise MeshError(f"{name}: SSP decimation stopped at {len(dec.F)} faces (target {n_faces}): "
                        "no collapse left that passes its checks")
    face_ids, W, _, _ = subdivision_barycentric(dec.F, levels)
    nc = len(dec.V)
    if method == "ssp":
        gt = map_to_fine(dec, face_ids, W)
    else:
        Vc = igl.point_mesh_squared_distance(dec.V, Vn, F_fine)[2]
        gt = projected_ground_truth(Vc, dec.F, Vn, F_fine, levels)
        gt[:nc] = Vc
    V = {"surface": gt[:nc], "quadric": dec.V}
    return {p: TrainingPair(name, V[p].astype(np.float32), dec.F, gt.astype(np.float32), levels) for p in placements}


def projected_ground_truth(V, F, V_fine, F_fine, levels):
    """The closest point on ``(V_fine, F_fine)`` of every vertex of ``levels`` midpoint subdivisions of ``(V, F)``.

    Both meshes in one frame; returns an (nV_levels, 3) float64 array in the vertex order of
    :func:`nmr_lite.nmr.topology.subdivision_levels`.

    Examples
    --------
    >>> import trimesh
    >>> coarse, fine = trimesh.creation.icosphere(0), trimesh.creation.icosphere(4)
    >>> gt = projected_ground_truth(coarse.vertices, coarse.faces, fine.vertices, fine.faces, 1)
    >>> gt.shape, bool(np.abs(np.linalg.norm(gt, axis=1) - 1).max() < 0.01)  # the midpoints, onto the sphere
    ((42, 3), True)
    """
    face_ids, W, _, _ = subdivision_barycentric(np.asarray(F), levels)
    P = np.einsum("kc,kcd->kd", W, np.asarray(V, dtype=np.float64)[np.asarray(F)[face_ids]])
    return igl.point_mesh_squared_distance(P, np.asarray(V_fine, dtype=np.float64), np.asarray(F_fine))[2]


def face_counts(n_faces, spread, count, rng):
    """``count`` even face counts (an (count,) int array) drawn uniformly in ``n_faces * (1 +- spread)`` from ``rng``.

    Examples
    --------
    >>> counts = face_counts(500, 0.1, 4, np.random.default_rng(0))
    >>> bool(((counts >= 450) & (counts <= 550)).all()), bool((counts % 2 == 0).all())
    (True, True)
    """
    return 2 * np.round(n_faces * (1 + spread * rng.uniform(-1, 1, count)) / 2).astype(int)


def make_training_set(fine_mesh, out_dir, n_pairs=10, n_faces=500, levels=3, seed=0, *, method="ssp",
                      face_spread=0.1, prefix=None, progress=True, overwrite=False, placement="surface"):
    """Write ``n_pairs`` random decimations of one fine mesh as ``PREFIX_000.npz``, ... in ``out_dir``.

    Parameters
    ----------
    fine_mesh : str or Path or (V, F)
        A mesh file (:func:`nmr_lite.mesh.io.load_mesh`) or arrays.
    out_dir : str or Path
    n_pairs, n_faces, levels, seed : int
        Pair ``k`` draws its face count from ``n_faces * (1 +- face_spread)`` (:func:`face_counts`)
        and uses collapse seed ``seed + k``.
    method, face_spread, progress
        As for :func:`make_pair`.
    prefix : str, optional
        The mesh file's stem (or ``"mesh"``) by default.
    overwrite : bool
        Replace the ``*.npz`` in ``out_dir``; without it they are a ``ValueError``.
    placement : str or sequence of str
        Pair ``k`` takes ``placement[k % len(placement)]``.

    Returns
    -------
    list of Path

    Raises
    ------
    MeshError, nmr_lite.arguments.ArgumentError
        For an invalid fine mesh, ``n_faces`` not below its face count, or a decimation that stops
        short of its face count (no collapse left that SSP's checks pass); for another bad argument
        (``levels`` is at least 1).
    nmr_lite.mesh.checks.RefinementError
        For ground truth of more levels than memory holds (before any decimation).
    nmr_lite.mesh.files.WriteError
        If a pair cannot be written, or another run wrote one of its names.

    Examples
    --------
    >>> import tempfile, trimesh
    >>> ico = trimesh.creation.icosphere(1)
    >>> paths = make_training_set((ico.vertices, ico.faces), tempfile.mkdtemp(), n_pairs=2, n_faces=40, levels=1,
    ...                           prefix="ico", progress=False)
    >>> [path.name for path in paths]
    ['ico_000.npz', 'ico_001.npz']
    """
    n_pairs, n_faces = check_int("n_pairs", n_pairs, minimum=1), check_int("n_faces", n_faces, minimum=1)
    levels, seed = check_int("levels", levels, minimum=1), check_int("seed", seed, minimum=0)  # 0: no ground truth
    face_spread = check_real("face_spread", face_spread, minimum=0, maximum=0.99)
    prefix = None if prefix is None else check_str("prefix", prefix)
    progress, overwrite = check_bool("progress", progress), check_bool("overwrite", overwrite)
    if isinstance(fine_mesh, (str, Path)):
        V, F = load_mesh(fine_mesh)
        prefix = prefix or Path(fine_mesh).stem
    elif isinstance(fine_mesh, (tuple, list)) and len(fine_mesh) == 2:
        prefix = prefix or "mesh"
        V, F = check_arrays(*fine_mesh, prefix)
    else:
        raise ArgumentError(f"fine_mesh must be a mesh file or a (V, F) pair, got {type(fine_mesh).__name__}")
    if n_faces >= len(F):
        raise MeshError(f"{prefix}: asked for {n_faces}-face coarse meshes of a mesh with only {len(F)} faces")
    placements = _check_placements([placement] if isinstance(placement, str) else placement)
    out_dir = Path(out_dir)
    claim_output_folder(out_dir, ["*.npz"], overwrite)
    out_dir.mkdir(parents=True, exist_ok=True)
    counts = face_counts(n_faces, face_spread, n_pairs, np.random.default_rng(seed))
    paths = []
    for k in range(n_pairs):
        name = f"{prefix}_{k:03d}"
        chosen = placements[k % len(placements)]
        pair = make_placed_pairs(V, F, int(counts[k]), levels, seed=seed + k, method=method, name=name,
                                 progress=progress, placements=(chosen,),
                                 max_miss=0)[chosen]  # a decimation that stops short is refused, not written
        path = out_dir / f"{name}.npz"
        save_pair(path, pair, overwrite=False)  # the folder was claimed: a pair another run writes is an error
        paths.append(path)
    return paths


def coarse_mesh(V_fine, F_fine, n_faces, seed=0, progress=False, style="surface"):
    """A coarse test input in one of :data:`COARSE_STYLES`, in the fine mesh's unit cube.

    ``"surface"``, ``"quadric"``: :func:`make_pair`'s decimation (``seed`` orders it) and placement;
    ``"qslim"``: ``igl.qslim``; ``"meshlab"``: PyMeshLab's quadric edge collapse (topology and
    orientations kept, optimal placement; the ``data`` extra, else ``ImportError``); ``"subset"``: the
    same collapse keeping every vertex where it was (``optimalplacement=False``), so the coarse
    vertices are a subset of the fine ones, on the surface.

    Returns
    -------
    V, F : (nVc, 3) float64 array, (nFc, 3) int64 array
    V_fine : (nV, 3) float64 array
        The fine mesh in its unit cube (``normalize_unit_cube(V_fine, authors=True)``).

    Raises
    ------
    nmr_lite.arguments.ArgumentError
        For an unknown style, and as :func:`make_pair`.
    MeshError
        For arrays that are not a triangle mesh, or an outside decimator's result that is not
        manifold and oriented or misses ``n_faces`` by more than 2%.

    Examples
    --------
    >>> import trimesh
    >>> ico = trimesh.creation.icosphere(1)
    >>> V, F, V_fine = coarse_mesh(ico.vertices, ico.faces, 40)
    >>> V.shape, F.shape, V_fine.shape, coarse_mesh(ico.vertices, ico.faces, 40, style="qslim")[1].shape
    ((22, 3), (40, 3), (42, 3), (40, 3))
    """
    style = check_str("style", style, COARSE_STYLES)
    if style in PLACEMENTS:
        pair = make_pair(V_fine, F_fine, n_faces, levels=0, seed=seed, progress=progress, placement=style)
        return pair.V.astype(np.float64), pair.F, normalize_unit_cube(V_fine, authors=True)[0].astype(np.float64)
    V_fine, F_fine = check_arrays(V_fine, F_fine, "fine mesh")
    n_faces = check_int("n_faces", n_faces, minimum=1)
    Vn = normalize_unit_cube(V_fine, authors=True)[0].astype(np.float64)  # as data_small was made
    if style == "qslim":
        V, F = igl.qslim(Vn, F_fine, n_faces)[:2]
    else:
        import pymeshlab  # the data extra: imported only where it is used
        meshes = pymeshlab.MeshSet()
        meshes.add_mesh(pymeshlab.Mesh(Vn, F_fine))
        meshes.meshing_decimation_quadric_edge_collapse(targetfacenum=n_faces, preservetopology=True,
                                                        preservenormal=True, optimalplacement=style == "meshlab")
        V, F = meshes.current_mesh().vertex_matrix(), meshes.current_mesh().face_matrix()
    V, F = np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64)
    validate_mesh(V, F, f"{style} decimation to {n_faces} faces", allow_boundary=True)
    if abs(len(F) - n_faces) > 0.02 * n_faces:
        raise MeshError(f"{style} decimation to {n_faces} faces stopped at {len(F)} faces")
    return V, F, Vn


def warped_copy(V, rng, *, stretch=0.4, bends=2):
    """``V`` stretched along a random frame and bent by smooth waves: a new shape of the same mesh's faces.

    In units of the largest extent about the centroid, the copy is ``X S`` with ``S = Q diag(exp(s)) Q^T``
    (``Q`` a random orthonormal frame, ``s`` uniform in ``+-stretch``), then ``bends`` times
    ``x + a sin(w . x + phi) d`` (``d`` a random unit direction, ``|w|`` between pi and 3 pi, ``a |w|`` between
    0.2 and 0.5). Each wave is one-to-one (its Jacobian's determinant ``1 + a cos(.) w . d`` stays at least
    0.5), so the copy of a valid mesh neither folds nor intersects itself. The draws come from ``rng``.

    Parameters
    ----------
    V : (nV, 3) float array
    rng : numpy.random.Generator
    stretch : float
        Largest log-stretch of an axis.
    bends : int
        Waves after the stretch (0: the stretch alone).

    Returns
    -------
    (nV, 3) float64 array, about where ``V`` is and of about its size.

    Raises
    ------
    nmr_lite.arguments.ArgumentError
        For a ``stretch`` that is negative or not finite, a ``bends`` that is not a non-negative integer, or a ``V``
        that is not finite or all at one point.

    Examples
    --------
    >>> import trimesh
    >>> ball = trimesh.creation.icosphere(2)
    >>> W = warped_copy(ball.vertices, np.random.default_rng(0))
    >>> trimesh.Trimesh(W, ball.faces).is_volume, bool(np.ptp(W, axis=0).std() > 0.1)
    (True, True)
    """
    stretch, bends = check_real("stretch", stretch, minimum=0.0), check_int("bends", bends, minimum=0)
    V = np.asarray(V, dtype=np.float64)
    centre, extent = V.mean(axis=0), np.ptp(V, axis=0).max()
    if not np.isfinite(V).all() or not extent > 0:
        raise ArgumentError("V: warped_copy needs finite vertices that are not all at one point")
    X = (V - centre) / extent
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    X = X @ Q @ np.diag(np.exp(rng.uniform(-stretch, stretch, 3))) @ Q.T
    for _ in range(bends):
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        w = rng.normal(size=3)
        w *= 2 * np.pi * rng.uniform(0.5, 1.5) / np.linalg.norm(w)
        a = rng.uniform(0.2, 0.5) / np.linalg.norm(w)  # a |w| <= 0.5: the wave stays one-to-one
        X = X + a * np.sin(X @ w + rng.uniform(0, 2 * np.pi))[:, None] * d
    return X * extent + centre


def make_subset_pair(V_fine, F_fine, n_faces, levels=3, *, name="pair", ground_truth=projected_ground_truth):
    """A pair whose coarse vertices are fine vertices, where they were: :func:`coarse_mesh`'s ``"subset"`` style.

    The decimator keeps no map, so the ground truth is ``ground_truth(V, F, V_fine, F_fine, levels)`` of
    the coarse mesh (:func:`projected_ground_truth`: the closest points of its midpoint subdivisions),
    both in the fine mesh's unit cube; the coarse vertices are their own truth.

    Returns
    -------
    TrainingPair
        ``V`` (nV0, 3) float32 with ``V == gt[:nV0]``, ``F`` (nF0, 3) int64, ``gt`` (nV_levels, 3) float32.

    Raises
    ------
    MeshError
        As :func:`coarse_mesh`: a decimation that is not manifold and oriented or misses ``n_faces`` by more
        than 2%.

    Examples
    --------
    >>> import trimesh
    >>> ico = trimesh.creation.icosphere(3)
    >>> pair = make_subset_pair(ico.vertices, ico.faces, 80, levels=1, name="ball")
    >>> pair.F.shape, pair.gt.shape, bool((pair.gt[:len(pair.V)] == pair.V).all())
    ((80, 3), (162, 3), True)
    """
    V, F, Vn = coarse_mesh(V_fine, F_fine, n_faces, style="subset")
    gt = ground_truth(V, F, Vn, np.asarray(F_fine), levels)
    gt[: len(V)] = V
    return TrainingPair(name, V.astype(np.float32), F, gt.astype(np.float32), levels)
