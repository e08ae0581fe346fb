"""The recipes of the datasets: the repository's small one, ``data_small/``, and the real-mesh one.

Both run in a process pool and are deterministic: the same command writes the same arrays.
Every file is claimed by exclusive creation once the folder was checked: of two runs writing
into one folder, one fails where the other wrote.
"""

import contextlib
import csv
import io
import multiprocessing
import signal
import warnings
import zlib
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from nmr_lite.arguments import ArgumentError, check_bool, check_int, check_path, check_paths, check_str
from nmr_lite.data.cad_parts import CAD_PARTS, TRAINING_SEGMENTS, cad_pair, remeshed_part, solid_pair, training_part
from nmr_lite.data.pairs import (
    COARSE_STYLES,
    PLACEMENTS,
    TrainingPair,
    coarse_mesh,
    face_counts,
    make_pair,
    make_placed_pairs,
    make_subset_pair,
    projected_ground_truth,
    save_pair,
    warped_copy,
)
from nmr_lite.data.families import FAMILIES
from nmr_lite.mesh.checks import MeshError, denormalize, normalize_unit_cube
from nmr_lite.mesh.files import atomic_write, claim_output_folder
from nmr_lite.mesh.io import save_mesh
from nmr_lite.data.open_families import OPEN_FAMILIES
from nmr_lite.data.open_shapes import OPEN_TEST_SHAPES
from nmr_lite.data.real_meshes import read_corpus, read_split
from nmr_lite.data.shapes import POSES, SHAPES, TEST_SHAPES, fish

STYLE_SETS = {
    "part_train": [("part", 0, 6)],
    "part_val": [("part", 0, 2)],
    "mix_train": [("part", 1, 2), ("part", 2, 2), ("part", 3, 2), ("vase", 0, 2), ("vase", 1, 2), ("worm", 0, 2),
                  ("worm", 1, 2)],
    "mix_val": [("part", 4, 1), ("worm", 2, 1)],
}
"""The style models' training shapes: folder -> ``(family, seed, pairs)`` (``part_*``: ``nmr-part``'s; ``mix_*``: ``nmr-mix``'s)."""

OPEN_SETS = {
    "open_train": [("open_fish", 0, 2), ("open_fish", 1, 1), ("shell", 0, 2), ("shell", 1, 1), ("tube", 0, 2),
                   ("tube", 1, 1), ("heightfield", 0, 2), ("heightfield", 1, 1)],
    "open_val": [("open_fish", 2, 1), ("tube", 2, 1), ("heightfield", 2, 1)],
}
"""Training shapes with boundary: folder -> ``(family, seed, pairs)`` of :data:`nmr_lite.data.open_families.OPEN_FAMILIES`."""

SETS = {
    "fish": ("fish_fine.ply", "fish_train/*.npz", "fish_val/*.npz"),
    "test": ("test/*.ply",),
    "poses": ("poses/*.ply",),
    "styles": tuple(f"{folder}/*.npz" for folder in STYLE_SETS),
    "open": (*(f"{folder}/*.npz" for folder in OPEN_SETS), "test_open/*.ply"),
    "cad": ("test_cad/*.ply",),
    "cad_pairs": ("cad_train/*.npz", "cad_val/*.npz"),
    "cad_subset_pairs": ("cad_subset_train/*.npz", "cad_subset_val/*.npz"),
}
"""The parts of the dataset :func:`make_data_small` can make, and what each writes (globs under its folder)."""

DATA_SMALL_SETS = tuple(name for name in SETS if name not in ("cad_pairs", "cad_subset_pairs"))
"""The parts ``data_small/`` holds: all but the CAD training pairs, which are made where they are trained."""

CAD_PAIRS = {"cad_train": (0, 24), "cad_val": (100, 6)}
"""The CAD training pairs: folder -> (first seed, count) of :func:`nmr_lite.data.cad_parts.training_part`."""

CAD_SUBSET_PAIRS = {"cad_subset_train": (0, 40), "cad_subset_val": (100, 6)}
"""``nmr-subset``'s CAD pairs: folder -> (first seed, count) of the parts, each remeshed evenly."""

CAD_SUBSET_DECIMATIONS = (2, 500, 0.2)
"""``cad_subset_pairs``: decimations of each part, their mean face count and its spread (400 to 600 faces)."""

DATASET_FILES = tuple(pattern for name in DATA_SMALL_SETS for pattern in SETS[name])
"""What ``data_small/`` holds, as glob patterns under its folder."""


def _pair_job(job):
    """Worker: one training pair (module level so that a process pool can run it)."""
    V, F, path, n_faces, levels, seed = job
    save_pair(path, make_pair(V, F, n_faces, levels, seed=seed, name=Path(path).stem, progress=False), overwrite=False)
    return path


def _test_shape_job(job):
    """Worker: an unseen test shape's fine mesh (``make(fine_faces)``) and coarse input, as binary PLY."""
    make, name, folder, fine_faces, n_faces, seed = job
    V, F = make(fine_faces)
    Vc, Fc, Vn = coarse_mesh(V, F, n_faces, seed)
    save_mesh(Path(folder) / f"{name}_coarse.ply", Vc, Fc, overwrite=False)
    save_mesh(Path(folder) / f"{name}_gt.ply", Vn, F, overwrite=False)
    return name


def _cad_part_job(job):
    """Worker: a CAD test part (:func:`nmr_lite.data.cad_parts.cad_pair`), its coarse input and ground truth as PLY."""
    name, folder = job
    Vc, Fc, Vg, Fg = cad_pair(name)
    save_mesh(Path(folder) / f"{name}_coarse.ply", Vc, Fc, overwrite=False)
    save_mesh(Path(folder) / f"{name}_gt.ply", Vg, Fg, overwrite=False)
    return name


def _cad_training_pair_job(job):
    """Worker: the CAD training pair of ``seed``: the part at its coarse segments, the truth projected on it at 256."""
    seed, levels, path = job
    build = training_part(seed)
    segments = int(np.random.default_rng(seed).integers(TRAINING_SEGMENTS[0], TRAINING_SEGMENTS[1] + 1))
    Vc, Fc, Vg, Fg = solid_pair(build, f"CAD training part {seed}", segments)
    gt = projected_ground_truth(Vc, Fc, Vg, Fg, levels)
    save_pair(path, TrainingPair(f"cad_{seed:03d}", Vc, Fc, gt, levels), overwrite=False)
    return seed


def write_subset_pairs(V, F, name, folder, sizes, levels, *, ground_truth=projected_ground_truth):
    """Write a subset-style pair of ``(V, F)`` per face count of ``sizes`` as ``NAME_subset_K.npz`` in ``folder``.

    Each is :func:`nmr_lite.data.pairs.make_subset_pair` (``ground_truth`` passed on), never replacing a file.
    Returns ``[(decimation, why)]`` for each decimation that failed (nothing written for it).

    Examples
    --------
    >>> import tempfile, trimesh
    >>> ico, folder = trimesh.creation.icosphere(3), Path(tempfile.mkdtemp())
    >>> write_subset_pairs(ico.vertices, ico.faces, "ball", folder, [80, 4000], 1)
    [('ball (4000 faces)', 'subset decimation to 4000 faces stopped at 1280 faces; no pair of this decimation is written')]
    >>> [p.name for p in folder.iterdir()]
    ['ball_subset_000.npz']
    """
    failed = []
    for k, n_faces in enumerate(sizes):
        try:
            pair = make_subset_pair(V, F, int(n_faces), levels, name=f"{name}_subset", ground_truth=ground_truth)
        except MeshError as exc:
            failed.append((f"{name} ({n_faces} faces)", f"{exc}; no pair of this decimation is written"))
            continue
        save_pair(Path(folder) / f"{name}_subset_{k:03d}.npz", pair, overwrite=False)
    return failed


def _cad_subset_pairs_job(job):
    """Worker: the subset-style pairs (:data:`CAD_SUBSET_DECIMATIONS`) of the CAD training part of ``seed``, remeshed."""
    seed, levels, folder = job
    count, faces, spread = CAD_SUBSET_DECIMATIONS
    failed = write_subset_pairs(*remeshed_part(seed), f"part{seed:03d}", folder,
                                face_counts(faces, spread, count, np.random.default_rng(seed)), levels)
    if failed:  # the recipe of a shipped model: every part must make its pairs
        raise MeshError("; ".join(f"{where}: {why}" for where, why in failed))
    return seed


def _fine_shape_job(job):
    """Worker: the fine mesh of one training shape of a family, ``make(seed, **kwargs)``."""
    make, seed, kwargs = job
    return make(seed, **kwargs)


def _family_pair_jobs(out, folders, families, rng, faces, levels, *, seed, workers, **fine):
    """Make the fine shapes of ``folders`` (folder -> ``(family, seed, pairs)``); the jobs of their pairs, their counts.

    Pairs ``out/FOLDER/FAMILYSEED_NNN.npz`` of ``faces * (1 +- 0.2)`` coarse faces (drawn from ``rng``),
    decimation seeds ``seed + k`` (``seed + 100 + k`` in ``*_val``); ``fine``: ``families[family]``'s keywords.
    """
    shapes = sorted({(family, number) for entries in folders.values() for family, number, _ in entries})
    made = dict(zip(shapes, _run_jobs([(_fine_shape_job, (families[family], number, fine)) for family, number in shapes],
                                      workers, "fine shapes")))
    jobs = []
    for folder, entries in folders.items():
        (out / folder).mkdir(parents=True, exist_ok=True)
        first = seed + 100 if folder.endswith("_val") else seed
        for family, number, count in entries:
            sizes = face_counts(faces, 0.2, count, rng)
            for k in range(count):
                path = out / folder / f"{family}{number}_{first + k:03d}.npz"
                jobs.append((_pair_job, (*made[family, number], path, int(sizes[k]), levels, first + k)))
    return jobs, {folder: sum(count for _, _, count in entries) for folder, entries in folders.items()}


def _pose_job(job):
    """Worker: one held-out coarse fish, posed and edited with its fine fish (paper Figs. 9, 10)."""
    V, F, folder, n_faces, seed = job
    Vc, Fc, _ = coarse_mesh(V, F, n_faces, seed)
    _, offset, scale = normalize_unit_cube(V, authors=True)  # as data_small was made
    Vc = denormalize(Vc, offset, scale)  # back to the fish's own frame, where the poses are defined
    for name, pose in {"fish_rest": lambda P: P, **POSES}.items():
        gt = pose(V)
        Vn, offset, scale = normalize_unit_cube(gt, authors=True)
        save_mesh(Path(folder) / f"{name}_coarse.ply", (pose(Vc) - offset.astype(np.float64)) / float(scale), Fc,
                  overwrite=False)
        save_mesh(Path(folder) / f"{name}_gt.ply", Vn, F, overwrite=False)
    return "poses"


def make_data_small(out_dir, n_train=12, n_val=3, n_faces=500, levels=3, fine_faces=20000, *, fish_faces=140000,
                    fish_spacing=0.0045, style_faces=320, style_fine_faces=50000, style_spacing=0.01,
                    open_fine_faces=40000, sets=DATA_SMALL_SETS, workers=2, seed=0, overwrite=False):
    """Build the repository's small dataset (``nmr-lite make-data data_small``) in ``out_dir``.

    ``sets`` picks the parts (:data:`SETS`; :data:`DATA_SMALL_SETS` by default): ``fish``
    (``fish_fine.ply``, the training fish ``fish(fish_faces, spacing=fish_spacing)`` in its own
    frame; ``fish_train/``, ``fish_val/``: ``n_train`` and ``n_val`` SSP pairs of
    ``n_faces * (1 +- 0.2)`` faces), ``test`` (:data:`nmr_lite.data.shapes.TEST_SHAPES` of
    ``fine_faces``, coarse input and truth as PLY), ``poses`` (a held-out fish under
    :data:`nmr_lite.data.shapes.POSES`), ``styles`` (:data:`STYLE_SETS` from ``style_fine_faces``
    shapes to ``style_faces``, grid step ``style_spacing``), ``open`` (:data:`OPEN_SETS` from
    ``open_fine_faces`` shapes, and ``test_open/``), ``cad`` (``test_cad/``,
    :func:`nmr_lite.data.cad_parts.cad_pair`), ``cad_pairs`` (:data:`CAD_PAIRS`, truth by
    :func:`nmr_lite.data.pairs.projected_ground_truth`) and ``cad_subset_pairs``
    (:data:`CAD_SUBSET_PAIRS`: :func:`nmr_lite.data.cad_parts.remeshed_part` decimated by
    :func:`nmr_lite.data.pairs.make_subset_pair` (:data:`CAD_SUBSET_DECIMATIONS`), as
    ``PARTSEED_subset_K.npz``; a decimation that fails is a ``MeshError``). Training pairs use decimation seeds
    ``seed + k``, validation ones ``seed + 100 + k``; every file but ``fish_fine.ply`` is in its
    fine mesh's unit cube. ``data_small/README.md`` describes every file.

    Parameters
    ----------
    out_dir : str or Path
    n_train, n_val, n_faces, levels, fine_faces, fish_faces, style_faces, style_fine_faces, open_fine_faces : int
    fish_spacing, style_spacing : float
        Marching-cubes grid steps (:func:`nmr_lite.data.shapes.fish`, the families).
    sets : sequence of str
    workers : int
        Processes (the results do not depend on it).
    seed : int
    overwrite : bool
        Replace the meshes and pairs of the sets asked for (other files stay).

    Returns
    -------
    dict
        Files written per part: ``{"train": ..., "val": ..., "test": ..., "part_train": ..., ...}``.

    Raises
    ------
    nmr_lite.arguments.ArgumentError
        For an unknown set, checked before any work.
    nmr_lite.mesh.files.WriteError
        For ``out_dir`` holding files of the sets asked for without ``overwrite``, checked before any work.

    Examples
    --------
    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> _ = (folder / "fish_fine.ply").write_bytes(b"")
    >>> make_data_small(folder)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    nmr_lite.mesh.files.WriteError: ...: already holds 1 file(s) this would replace (fish_fine.ply); pass --overwrite ...
    """
    unknown = sorted(set(sets) - set(SETS))
    if unknown:
        raise ArgumentError(f"unknown dataset part(s) {', '.join(unknown)}; choose from {', '.join(SETS)}")
    out = Path(out_dir)
    claim_output_folder(out, [pattern for name in sets for pattern in SETS[name]], overwrite)
    jobs, counts = [], {}
    if "fish" in sets:
        for sub in ("fish_train", "fish_val"):
            (out / sub).mkdir(parents=True, exist_ok=True)
        V, F = fish(fish_faces, spacing=fish_spacing)
        save_mesh(out / "fish_fine.ply", V, F, overwrite=False)
        rng = np.random.default_rng(seed)
        for folder, count, first in (("fish_train", n_train, seed), ("fish_val", n_val, seed + 100)):
            faces = face_counts(n_faces, 0.2, count, rng)
            for k in range(count):
                path = out / folder / f"fish_{first + k:03d}.npz"
                jobs.append((_pair_job, (V, F, path, int(faces[k]), levels, first + k)))
        counts.update(train=n_train, val=n_val)
    if "poses" in sets:
        (out / "poses").mkdir(parents=True, exist_ok=True)
        jobs.append((_pose_job, (*fish(fine_faces), out / "poses", n_faces, seed + 1000)))  # not the training fish
        counts["poses"] = 1 + len(POSES)
    if "test" in sets:
        (out / "test").mkdir(parents=True, exist_ok=True)
        jobs += [(_test_shape_job, (SHAPES[name], name, out / "test", fine_faces, n_faces, seed))
                 for name in TEST_SHAPES]
        counts["test"] = len(TEST_SHAPES)
    if "styles" in sets:
        more, made = _family_pair_jobs(out, STYLE_SETS, FAMILIES, np.random.default_rng(seed + 2000), style_faces,
                                       levels, seed=seed, workers=workers, n_faces=style_fine_faces,
                                       spacing=style_spacing)
        jobs, counts = jobs + more, {**counts, **made}
    if "open" in sets:
        more, made = _family_pair_jobs(out, OPEN_SETS, OPEN_FAMILIES, np.random.default_rng(seed + 3000), style_faces,
                                       levels, seed=seed, workers=workers, n_faces=open_fine_faces)
        jobs, counts = jobs + more, {**counts, **made}
        (out / "test_open").mkdir(parents=True, exist_ok=True)
        jobs += [(_test_shape_job, (make, name, out / "test_open", fine_faces, n_faces, seed))
                 for name, make in OPEN_TEST_SHAPES.items()]
        counts["test_open"] = len(OPEN_TEST_SHAPES)
    if "cad" in sets:
        (out / "test_cad").mkdir(parents=True, exist_ok=True)
        jobs += [(_cad_part_job, (name, out / "test_cad")) for name in CAD_PARTS]
        counts["test_cad"] = len(CAD_PARTS)
    if "cad_pairs" in sets:
        for folder, (first, count) in CAD_PAIRS.items():
            (out / folder).mkdir(parents=True, exist_ok=True)
            jobs += [(_cad_training_pair_job, (first + k, levels, out / folder / f"cad_{first + k:03d}.npz"))
                     for k in range(count)]
            counts[folder] = count
    if "cad_subset_pairs" in sets:
        for folder, (first, count) in CAD_SUBSET_PAIRS.items():
            (out / folder).mkdir(parents=True, exist_ok=True)
            jobs += [(_cad_subset_pairs_job, (first + k, levels, out / folder)) for k in range(count)]
            counts[folder] = CAD_SUBSET_DECIMATIONS[0] * count
    _run_jobs(jobs, workers, "make-data")
    return counts


REAL_SETS = {
    "real_pairs": ("real_train/*.npz", "real_val/*.npz", "real_open_train/*.npz", "real_open_val/*.npz",
                   "real_pairs.csv"),
    "real_test": ("real_test_*/*.ply", "real_test.csv"),
    "real_val_inputs": ("real_val_inputs_*/*.ply", "real_val_inputs.csv"),
    "real_subset_pairs": ("real_subset_train/*.npz", "real_subset_val/*.npz", "real_subset_open_train/*.npz",
                          "real_subset_open_val/*.npz", "real_subset_warped_train/*.npz",
                          "real_subset_warped_open_train/*.npz", "real_subset_pairs.csv"),
}
"""The parts of the real-mesh dataset :func:`make_real_data` can make, and what each writes (globs under its folder)."""

REAL_DEFAULT = ("real_pairs", "real_test")
"""The parts :func:`make_real_data` makes unless asked: ``real_val_inputs`` only serves comparing models per style."""

REAL_SPLITS = {"real_pairs": ("train", "val"), "real_test": ("test",), "real_val_inputs": ("val",),
               "real_subset_pairs": ("train", "val")}
"""The sets of the split table (``nmr_lite/data/real_split.csv``) each part of :data:`REAL_SETS` is made from."""


REAL_SUBSET_PAIRS = (6, 800, 0.5)
"""``real_subset_pairs``: decimations of each mesh, their mean face count and its spread (400 to 1200 faces)."""

REAL_WARPED_PAIRS = (3, 3)
"""``real_subset_pairs``: warped copies of each training mesh (:func:`nmr_lite.data.pairs.warped_copy`), and
decimations of each copy at :data:`REAL_SUBSET_PAIRS`' face counts."""

MAX_MISS = 0.02
"""How far (a fraction of the face count asked for) a real mesh's decimation may stop from it; farther, it is skipped."""


def _decimated_pairs(V, F, n_faces, levels, seed, placements, *, name):
    """:func:`nmr_lite.data.pairs.make_placed_pairs` within :data:`MAX_MISS`, its early-stop warning left to the MeshError."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="decimation stopped")
        return make_placed_pairs(V, F, n_faces, levels, seed=seed, name=name, progress=False, placements=placements,
                                 max_miss=MAX_MISS)


def _placed_pairs_job(job):
    """Worker: one decimation's pairs of a real mesh, one per placement, as ``NAME_PLACEMENT_SEED.npz``.

    Returns ``[(mesh, why)]`` if the decimation stopped short (nothing written), else ``[]``.
    """
    V, F, folder, name, n_faces, levels, seed, placements = job
    try:
        pairs = _decimated_pairs(V, F, n_faces, levels, seed, placements, name=f"{name} (seed {seed})")
    except MeshError as exc:
        return [(f"{name} (seed {seed})", str(exc).split(": ", 1)[1] + "; no pair of this decimation is written")]
    for placement, pair in pairs.items():
        save_pair(Path(folder) / f"{name}_{placement}_{seed:03d}.npz", pair._replace(name=f"{name}_{placement}"),
                  overwrite=False)
    return []


def _real_subset_pairs_job(job):
    """Worker: a real mesh's subset-style pairs, one per face count; ``[(decimation, why)]`` for those not made."""
    V, F, folder, name, sizes, levels = job
    return write_subset_pairs(V, F, name, folder, sizes, levels)


def write_warped_subset_pairs(V, F, name, folder, copy, levels, *, seed=0, bends=2):
    """Write the subset-style pairs of one warped copy of ``(V, F)`` as ``NAME_warpC_subset_K.npz`` in ``folder``.

    The copy is :func:`nmr_lite.data.pairs.warped_copy` (``bends`` passed on), then :data:`REAL_WARPED_PAIRS`
    decimations at :data:`REAL_SUBSET_PAIRS`' face counts by :func:`write_subset_pairs`, each pair in the copy's unit
    cube. Both are drawn from ``default_rng([seed + copy, crc32(name)])``. Returns the decimations that failed.

    Examples
    --------
    >>> import tempfile, trimesh
    >>> ico, folder = trimesh.creation.icosphere(3), Path(tempfile.mkdtemp())
    >>> write_warped_subset_pairs(ico.vertices, ico.faces, "ball", folder, 0, 1)
    []
    >>> sorted(p.name for p in folder.iterdir())
    ['ball_warp0_subset_000.npz', 'ball_warp0_subset_001.npz', 'ball_warp0_subset_002.npz']
    """
    _, faces, spread = REAL_SUBSET_PAIRS
    rng = np.random.default_rng([seed + copy, zlib.crc32(name.encode())])
    W = warped_copy(V, rng, bends=bends)  # drawn before the face counts, from the same rng
    sizes = face_counts(faces, spread, REAL_WARPED_PAIRS[1], rng)
    return write_subset_pairs(W, F, f"{name}_warp{copy}", folder, sizes.tolist(), levels)


def _warped_subset_pairs_job(job):
    """Worker: :func:`write_warped_subset_pairs` of one copy of a real mesh."""
    V, F, folder, name, copy, levels, seed = job
    return write_warped_subset_pairs(V, F, name, folder, copy, levels, seed=seed)


def _real_test_job(job):
    """Worker: a real test mesh's coarse inputs, one per style in ``folders`` (style -> folder).

    Written for every style or, where one decimator fails or misses by more than :data:`MAX_MISS`,
    for none (so the styles' means stay comparable); returns ``(mesh, why)`` for each failure.
    """
    V, F, name, folders, n_faces, seed = job
    coarse, failed = {}, []
    placed = [style for style in folders if style in PLACEMENTS]  # the SSP styles share one decimation
    if placed:
        try:
            pairs = _decimated_pairs(V, F, n_faces, 0, seed, placed, name=name)
            coarse.update({style: (pair.V.astype(np.float64), pair.F) for style, pair in pairs.items()})
        except MeshError as exc:
            failed += [(f"{name} ({style})", str(exc).split(": ", 1)[1]) for style in placed]
    for style in [style for style in folders if style not in placed]:
        try:
            coarse[style] = coarse_mesh(V, F, n_faces, style=style)[:2]  # refused beyond 2% of n_faces
        except MeshError as exc:
            failed.append((f"{name} ({style})", str(exc)))
    if failed:
        return [(where, f"{why}; no test input of this mesh is written") for where, why in failed]
    Vn = normalize_unit_cube(V, authors=True)[0].astype(np.float64)  # as coarse_mesh's
    for style, (Vc, Fc) in coarse.items():
        save_mesh(Path(folders[style]) / f"{name}_coarse.ply", Vc, Fc, overwrite=False)
        save_mesh(Path(folders[style]) / f"{name}_gt.ply", Vn, F, overwrite=False)
    return []


def make_real_data(out_dir, sources, n_faces=500, test_faces=800, pairs=2, levels=3, *, placements=PLACEMENTS,
                   styles=COARSE_STYLES, sets=REAL_DEFAULT, split=None, workers=2, seed=0, overwrite=False):
    """Build the real-mesh dataset (``nmr-lite make-data OUT --source PATH``) in ``out_dir``.

    :func:`nmr_lite.data.real_meshes.read_corpus` reads, checks and splits the meshes of
    ``sources`` (a mesh needs twice the faces asked of it). ``real_pairs`` writes ``real_train/``, ``real_val/``, ``real_open_train/`` and
    ``real_open_val/``: ``pairs`` SSP decimations per mesh to ``n_faces * (1 +- 0.2)`` faces, once
    per placement as ``NAME_PLACEMENT_SEED.npz``; a decimation missing its count by more than
    :data:`MAX_MISS` is skipped. ``real_test`` writes ``real_test_STYLE/`` and
    ``real_test_open_STYLE/``: a ``test_faces``-face input per style (``NAME_coarse.ply``) and the
    whole mesh (``NAME_gt.ply``); ``real_val_inputs`` writes the same of the validation meshes, in
    ``real_val_inputs_STYLE/`` and ``real_val_inputs_open_STYLE/``, to compare models per style.
    ``real_subset_pairs`` writes ``real_subset_train/``, ``real_subset_val/``, ``real_subset_open_train/``
    and ``real_subset_open_val/``: :data:`REAL_SUBSET_PAIRS` decimations of each training and validation
    mesh by :func:`nmr_lite.data.pairs.make_subset_pair`, as ``NAME_subset_K.npz``; and
    ``real_subset_warped_train/`` and ``real_subset_warped_open_train/``: those of :data:`REAL_WARPED_PAIRS`
    warped copies of each training mesh, as ``NAME_warpC_subset_K.npz``. Each
    part writes a CSV of every mesh file read and its set, or why it was skipped. Everything is in its
    mesh's unit cube.

    Parameters
    ----------
    out_dir : str or Path
    sources : str or Path, or a list of them
        Folders and ``.tar.gz`` archives (:func:`nmr_lite.data.real_meshes.default_sources`).
    n_faces, test_faces, pairs, levels, workers, seed : int
    placements, styles, sets : sequence of str
        Of :data:`nmr_lite.data.pairs.PLACEMENTS`, :data:`nmr_lite.data.pairs.COARSE_STYLES`, :data:`REAL_SETS`.
    split : str or Path, optional
        A split table laid out as ``nmr_lite/data/real_split.csv`` (the default).
    overwrite : bool

    Returns
    -------
    counts : dict
        Files written per folder.
    skipped : list of (str, str)
        ``(mesh, why)`` for every mesh file or test input not made.

    Raises
    ------
    nmr_lite.arguments.ArgumentError
        For a bad argument or a bad split table, before any work.
    nmr_lite.mesh.files.WriteError
        For an earlier dataset in ``out_dir`` without ``overwrite``, before any work.
    MeshError
        For a source that is neither a folder nor a tar archive, or holds no mesh file.

    Examples
    --------
    >>> import tempfile, trimesh
    >>> source, out = Path(tempfile.mkdtemp()), Path(tempfile.mkdtemp())
    >>> _ = trimesh.creation.icosphere(2).export(source / "ball.off")
    >>> counts, skipped = make_real_data(out, [source], workers=1)
    >>> counts, [why for _, why in skipped]
    ({}, ['320 faces, fewer than any set of the corpus needs (1000)'])
    """
    sources = check_paths("sources", sources)
    n_faces, test_faces = check_int("n_faces", n_faces, minimum=4), check_int("test_faces", test_faces, minimum=4)
    pairs, levels = check_int("pairs", pairs, minimum=1), check_int("levels", levels, minimum=0)
    workers, seed, overwrite = check_int("workers", workers, minimum=1), check_int("seed", seed, minimum=0), \
        check_bool("overwrite", overwrite)
    sets = [check_str("set", name, tuple(REAL_SETS)) for name in sets]
    placements = [check_str("placement", name, PLACEMENTS) for name in placements]
    styles = [check_str("style", name, COARSE_STYLES) for name in styles]
    table = read_split(split)
    out = check_path("out_dir", out_dir)
    claim_output_folder(out, [pattern for name in sets for pattern in REAL_SETS[name]], overwrite)
    needs = {"train": 2 * n_faces, "val": 2 * n_faces, "test": 2 * test_faces}
    meshes, skipped = read_corpus(sources, needs, table)
    jobs, parts, folders = [], [], set()  # parts[k]: the part job k makes
    for mesh in meshes:
        kind, split = "" if mesh.closed else "open_", mesh.entry.split
        for part, first in (("real_test", 1000), ("real_val_inputs", 2000)):  # first: the decimations' seed
            if split in REAL_SPLITS[part] and part in sets:
                made = {style: out / f"{part}_{kind}{style}" for style in styles}
                jobs.append((_real_test_job, (mesh.V, mesh.F, mesh.name, made, test_faces, seed + first)))
                parts.append(part)
                folders.update(made.values())
        if split in REAL_SPLITS["real_pairs"] and "real_pairs" in sets:
            folder = out / f"real_{kind}{split}"
            first = seed + 100 if split == "val" else seed
            sizes = face_counts(n_faces, 0.2, pairs, np.random.default_rng([seed, zlib.crc32(mesh.name.encode())]))
            jobs += [(_placed_pairs_job, (mesh.V, mesh.F, folder, mesh.name, int(sizes[k]), levels, first + k,
                                          tuple(placements))) for k in range(pairs)]
            parts += ["real_pairs"] * pairs
            folders.add(folder)
        if split in REAL_SPLITS["real_subset_pairs"] and "real_subset_pairs" in sets:
            folder = out / f"real_subset_{kind}{split}"
            count, faces, spread = REAL_SUBSET_PAIRS
            sizes = face_counts(faces, spread, count, np.random.default_rng([seed, zlib.crc32(mesh.name.encode())]))
            jobs.append((_real_subset_pairs_job, (mesh.V, mesh.F, folder, mesh.name, sizes.tolist(), levels)))
            parts.append("real_subset_pairs")
            folders.add(folder)
            if split == "train":  # warped copies train only: the validation meshes stay as they are
                folder = out / f"real_subset_warped_{kind}train"
                jobs += [(_warped_subset_pairs_job, (mesh.V, mesh.F, folder, mesh.name, copy, levels, seed))
                         for copy in range(REAL_WARPED_PAIRS[0])]
                parts += ["real_subset_pairs"] * REAL_WARPED_PAIRS[0]
                folders.add(folder)
    for folder in folders:
        folder.mkdir(parents=True, exist_ok=True)
    results = _run_jobs(jobs, workers, "make-data real")
    failed = [(part, why) for part, found in zip(parts, results) for why in found]
    for part, splits in REAL_SPLITS.items():
        if part in sets:
            text = io.StringIO()
            writer = csv.writer(text, lineterminator="\n")
            writer.writerow(["where", "set", "skipped because"])
            writer.writerows([(m.source, m.entry.split, "") for m in meshes if m.entry.split in splits]
                             + [(where, "", why) for where, why in skipped]
                             + [(where, "", why) for made_by, (where, why) in failed if made_by == part])
            atomic_write(out / f"{part}.csv", text.getvalue().encode(), overwrite=False)
    counts = {f.name: len(list(f.glob("*.npz" if f.name.endswith(("train", "val")) else "*_coarse.ply")))
              for f in sorted(folders)}
    return counts, skipped + [why for _, why in failed]


def _run_jobs(jobs, workers, desc):
    """Run ``(function, arguments)`` jobs on ``workers`` processes, in order, with a progress bar; their results.

    The workers ignore Ctrl-C; the parent takes it, and leaving the pool's block terminates them.
    """
    # The workers keep the jobs from their start and the pool sends indices: a job's arrays sent through the
    # pool's pipe can leave Pool.terminate() waiting for ever on a half-sent task after Ctrl-C.
    with multiprocessing.Pool(workers, _start_worker, (jobs,)) if workers > 1 else contextlib.nullcontext() as pool:
        results = pool.imap(_run_kept_job, range(len(jobs))) if pool else map(_run_job, jobs)
        return list(tqdm(results, total=len(jobs), desc=desc, unit="job"))


_KEPT_JOBS = []
"""A pool worker's jobs (:func:`_start_worker`)."""


def _start_worker(jobs):
    """Pool initializer: ignore Ctrl-C (the parent takes it) and keep ``jobs`` for :func:`_run_kept_job`."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _KEPT_JOBS[:] = jobs


def _run_kept_job(index):
    """Worker entry: job ``index`` of those :func:`_start_worker` kept."""
    return _run_job(_KEPT_JOBS[index])


def _run_job(job):
    """Run one ``(function, arguments)`` job."""
    fn, args = job
    return fn(args)
