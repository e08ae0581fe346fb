"""The recipe of the repository's small dataset, ``data_small/`` (``nmr-lite make-data data_small``).

Procedural shapes (:mod:`nmr_lite.shapes`) made into SSP training pairs
(:mod:`nmr_lite.data`) and test meshes, in a process pool. Deterministic:
the same command writes the same arrays.
"""

from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from nmr_lite.data import (
    claim_output_folder,
    coarse_mesh,
    face_counts,
    make_pair,
    save_pair,
)
from nmr_lite.mesh import denormalize, normalize_unit_cube, save_mesh
from nmr_lite.shapes import POSES, SHAPES, TEST_SHAPES, fish

DATASET_FILES = ("fish_fine.ply", "fish_train/*.npz", "fish_val/*.npz", "test/*.obj", "poses/*.obj")
"""What :func:`make_data_small` writes, as glob patterns under its folder."""


def _fish_pair_job(job):
    """Worker: one fish training pair (module level so that a process pool can run it)."""
    V, F, path, n_faces, levels, seed = job
    save_pair(path, make_pair(V, F, n_faces, levels, seed=seed, name=Path(path).stem, progress=False))
    return path


def _test_shape_job(job):
    """Worker: an unseen test shape's fine mesh and coarse input."""
    name, folder, fine_faces, n_faces, seed = job
    V, F = SHAPES[name](fine_faces)
    Vc, Fc, Vn = coarse_mesh(V, F, n_faces, seed)
    save_mesh(Path(folder) / f"{name}_coarse.obj", Vc, Fc)
    save_mesh(Path(folder) / f"{name}_gt.obj", Vn, F)
    return name


def _pose_job(job):
    """Worker: one held-out coarse fish, posed and edited with its fine fish (paper Figs. 9, 10)."""
    V, F, folder, n_faces, seed = job
    Vc, Fc, _ = coarse_mesh(V, F, n_faces, seed)
    _, offset, scale = normalize_unit_cube(V, authors=True)  # as data_small was made
    Vc = denormalize(Vc, offset, scale)  # back to the fish's own frame, where the poses are defined
    for name, pose in {"fish_rest": lambda P: P, **POSES}.items():
        gt = pose(V)
        Vn, offset, scale = normalize_unit_cube(gt, authors=True)
        save_mesh(Path(folder) / f"{name}_coarse.obj", (pose(Vc) - offset.astype(np.float64)) / float(scale), Fc)
        save_mesh(Path(folder) / f"{name}_gt.obj", Vn, F)
    return "poses"


def make_data_small(out_dir, n_train=12, n_val=3, n_faces=500, levels=3, fine_faces=20000, fish_faces=140000,
                    fish_spacing=0.0045, workers=2, seed=0, overwrite=False):
    """Build the repository's small dataset (``nmr-lite make-data data_small``).

    Not called in the notebooks, which read the dataset it wrote (notebook 04
    describes it and quotes the command; its topic: notebook 04).

    Layout under ``out_dir``:

    * ``fish_fine.ply``: the procedural training fish
      (:func:`nmr_lite.shapes.fish` of ``fish_faces``, grid step ``fish_spacing``:
      131,196 faces by default, four times level 3 of a 500-face input, so
      that the level-3 ground truth samples it below its own resolution), in
      the fish's own frame (not normalised), binary PLY with float64
      coordinates (:func:`nmr_lite.mesh.save_mesh`; it reads back bit for bit).
    * ``fish_train/fish_NNN.npz``: ``n_train`` SSP pairs, random decimations
      (seeds ``seed + k``) to ``n_faces * (1 +- 0.2)`` faces (400-600 by
      default), ground truth of levels 1..``levels``.
    * ``fish_val/fish_NNN.npz``: ``n_val`` more with seeds from ``seed + 100``.
    * ``test/NAME_coarse.obj``, ``test/NAME_gt.obj``: every unseen shape of
      :data:`nmr_lite.shapes.TEST_SHAPES`, coarse input (``n_faces``) and fine truth.
    * ``poses/NAME_coarse.obj``, ``poses/NAME_gt.obj``: one held-out coarse fish
      (seed ``seed + 1000``) at rest and under :data:`nmr_lite.shapes.POSES`,
      the same map applied to the coarse and the fine fish; this fish is
      ``fish(fine_faces)`` at the default grid step, not the training fish.

    Every file but ``fish_fine.ply`` is in its fine mesh's unit cube, computed
    as the authors' code does (float32, ``normalize_unit_cube(..., authors=True)``).
    The run is deterministic.

    Parameters
    ----------
    out_dir : str or Path
    n_train, n_val : int
    n_faces : int
        Coarse face count (training pairs spread it by +-20%).
    levels : int
    fine_faces : int
        Face count of the fine test shapes and of the posed fish.
    fish_faces : int
        Face count asked of the fine training fish.
    fish_spacing : float
        Its marching-cubes grid step (see :func:`nmr_lite.shapes.fish`).
    workers : int
        Processes to run the jobs on (results do not depend on it).
    seed : int
    overwrite : bool
        Replace an earlier dataset in ``out_dir`` (its meshes and pairs; other
        files such as a README stay); without it an earlier one is an error.

    Returns
    -------
    dict
        Counts of what was written: ``{"train": ..., "val": ..., "test": ...,
        "poses": ...}``.

    Raises
    ------
    ValueError
        If ``out_dir`` already holds a dataset (:data:`DATASET_FILES`) and
        ``overwrite`` is False; checked before any work.

    Examples
    --------
    Building it takes 15-20 minutes on two cores (and about 10 GB of memory for
    the fine fish's marching cubes); refusing to mix with an earlier one does not:

    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> _ = (folder / "fish_fine.ply").write_bytes(b"")
    >>> make_data_small(folder)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: ...: already holds 1 file(s) this would replace (fish_fine.ply); pass --overwrite ...
    """
    out = Path(out_dir)
    claim_output_folder(out, DATASET_FILES, overwrite)
    for sub in ("fish_train", "fish_val", "test", "poses"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    V, F = fish(fish_faces, spacing=fish_spacing)
    save_mesh(out / "fish_fine.ply", V, F)
    rng = np.random.default_rng(seed)
    jobs = []
    for folder, count, first in (("fish_train", n_train, seed), ("fish_val", n_val, seed + 100)):
        faces = face_counts(n_faces, 0.2, count, rng)
        for k in range(count):
            path = out / folder / f"fish_{first + k:03d}.npz"
            jobs.append((_fish_pair_job, (V, F, path, int(faces[k]), levels, first + k)))
    jobs.append((_pose_job, (*fish(fine_faces), out / "poses", n_faces, seed + 1000)))  # not the training fish
    jobs += [(_test_shape_job, (name, out / "test", fine_faces, n_faces, seed)) for name in TEST_SHAPES]
    bar = tqdm(total=len(jobs), desc="make-data", unit="job")
    if workers > 1:
        with ProcessPoolExecutor(workers) as pool:
            for _ in pool.map(_run_job, jobs):
                bar.update(1)
    else:
        for job in jobs:
            _run_job(job)
            bar.update(1)
    bar.close()
    return {"train": n_train, "val": n_val, "test": len(TEST_SHAPES), "poses": 1 + len(POSES)}


def _run_job(job):
    """Worker entry: ``(function, arguments)``."""
    fn, args = job
    return fn(args)
