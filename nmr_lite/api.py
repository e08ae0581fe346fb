"""The user-facing entry points: :func:`refine` and :func:`iter_refine`, with their checks.

Every result is either correct to the precision it was given or a named
error: the mesh is validated and moved to the unit cube in float64, the size
of the requested levels is checked against the machine's memory before any
work, and a level with a non-finite vertex or an out-of-memory failure raises
:class:`RefinementError` naming the level and the input. Taught in notebooks
03-05.
"""

import os

import numpy as np
import torch

from nmr_lite.checkpoint import DEFAULT_MODEL, load_checkpoint
from nmr_lite.mesh import (
    MeshError,
    check_arrays,
    denormalize,
    normalize_unit_cube,
    validate_mesh,
)
from nmr_lite.topology import iter_subdivision_levels

BYTES_PER_FACE = {"network": 4000, "scheme": 400}
"""Peak memory per face of the finest level, rounded up from a measurement (an icosphere of 5,120 faces
refined to level 3, 327,680 faces: 3.5 kB per face for NMR, 0.17 kB for the classic schemes, which keep
every level)."""


class RefinementError(RuntimeError):
    """A refinement that could not give a correct result; the message names the level and the input."""


def available_memory():
    """Bytes of memory this machine can give a new allocation (``MemAvailable``, else physical memory)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def refinement_size(n_faces, levels, kind="network"):
    """Faces and estimated peak memory of every level of a refinement, before doing it.

    Parameters
    ----------
    n_faces : int
        Faces of the coarse mesh.
    levels : int
    kind : {"network", "scheme"}

    Returns
    -------
    list of (faces, bytes)
        For levels 1..levels.

    Examples
    --------
    >>> [faces for faces, _ in refinement_size(20, 3)]
    [80, 320, 1280]
    """
    return [(n_faces * 4**l, BYTES_PER_FACE[kind] * n_faces * 4**l) for l in range(1, levels + 1)]


def check_refinement_size(n_faces, levels, kind="network", force=False, name="<array>"):
    """Refuse, before any work, a refinement whose finest level needs more memory than the machine has.

    Raises
    ------
    RefinementError
        Giving the faces and the memory needed, the memory available, and the
        largest level that fits; ``force=True`` skips the check.
    """
    if levels < 1:
        raise ValueError(f"levels must be at least 1, got {levels}")
    if force:
        return
    sizes, free = refinement_size(n_faces, levels, kind), available_memory()
    faces, need = sizes[-1]
    if need > free:
        fits = max([l for l, (_, b) in enumerate(sizes, 1) if b <= free], default=0)
        raise RefinementError(f"{name}: level {levels} has {faces:,} faces and needs about {need / 2**30:.1f} GiB, "
                              f"but {free / 2**30:.1f} GiB is available; the largest level that fits is {fits} "
                              "(--force to try anyway)")


def _integral_faces(F, name):
    """``F`` as int64 if it is a float array of whole numbers; refuses fractions instead of truncating them."""
    F = np.asarray(F)
    if F.dtype.kind != "f" or F.ndim != 2:
        return F  # check_arrays names any other problem
    whole = (np.isfinite(F) & (F == np.round(F))).all(axis=1)
    if not whole.all():
        bad = int(np.flatnonzero(~whole)[0])
        raise MeshError(f"{name}: face indices must be whole numbers; face {bad} is {F[bad].tolist()}")
    return F.astype(np.int64)


def iter_refine(V, F, levels=3, model=None, device="cpu", chunk_size=200_000, name="<array>",
                normalization="float64", force=False):
    """Refine a closed triangle mesh with a trained network (NMR or neural subdivision), level by level.

    The mesh is validated, moved into the unit cube in float64, refined with
    float64 geometry and the network's float32 MLPs, and mapped back in
    float64; each level's topology is built when that level is made.

    Parameters
    ----------
    V : (nV, 3) float array
    F : (nF, 3) int array
    levels : int
        Number of refinement levels.
    model : torch.nn.Module or str or Path, optional
        A network, or what :func:`load_checkpoint` accepts; :data:`DEFAULT_MODEL`
        if omitted.
    device : str
        ``"cpu"`` or ``"cuda"``.
    chunk_size : int
        New vertices per network call; bounds memory on big meshes.
    name : str
        Where the mesh came from, for error messages.
    normalization : {"float64", "authors"}
        ``"authors"``: the authors' float32 unit cube
        (:func:`nmr_lite.mesh.normalize_unit_cube`), only to reproduce their
        released outputs.
    force : bool
        Skip the memory check of :func:`check_refinement_size`.

    Raises
    ------
    MeshError
        For an invalid mesh.
    RefinementError
        For a refinement too big for the machine, a level that ran out of
        memory, or a level with a non-finite vertex (never returned).

    Yields
    ------
    (V_l, F_l)
        For levels 1..levels: ``(nV_l, 3)`` float64 positions in the input's
        coordinates and ``(nF_l, 3)`` int64 faces.
    """
    if normalization not in ("float64", "authors"):
        raise ValueError(f"normalization must be 'float64' or 'authors', got {normalization!r}")
    V, F = check_arrays(V, _integral_faces(F, name), name)
    check_refinement_size(len(F), levels, "network", force, name)
    validate_mesh(V, F, name)
    if model is None:
        model = DEFAULT_MODEL
    if not isinstance(model, torch.nn.Module):
        model = load_checkpoint(model, device)
    Vn, offset, scale = normalize_unit_cube(V, authors=normalization == "authors")
    model = model.to(device)
    topology = iter_subdivision_levels(F, levels)
    levels_made = []  # the Level of each step, in order, as the network takes them from the generator
    # float64 geometry (float32 to reproduce the authors' outputs); the MLPs run in the network's float32
    dtype = torch.float32 if normalization == "authors" else torch.float64
    steps = model.iter_levels(torch.as_tensor(Vn, dtype=dtype, device=device), F, levels,
                              _recording(topology, levels_made), chunk_size)
    for l in range(1, levels + 1):
        try:
            with torch.no_grad():  # per step: the caller's grad mode is untouched between levels
                P = next(steps).cpu().numpy()
        except (MemoryError, torch.OutOfMemoryError) as exc:
            raise RefinementError(f"{name}: out of memory at level {l} ({len(F) * 4**l:,} faces); "
                                  "refine fewer levels or pass a smaller chunk_size") from exc
        except RuntimeError as exc:
            if "memory" not in str(exc).lower():
                raise
            raise RefinementError(f"{name}: out of memory at level {l} ({len(F) * 4**l:,} faces); "
                                  "refine fewer levels or pass a smaller chunk_size") from exc
        finite = np.isfinite(P).all(axis=1)
        if not finite.all():
            raise RefinementError(f"{name}: level {l}: {int((~finite).sum())} of {len(P)} vertices are not finite "
                                  f"({getattr(model, 'name', type(model).__name__)}); nothing is returned")
        yield denormalize(P, offset, scale), levels_made[-1].faces


def _recording(levels, made):
    """Pass ``levels`` through, appending each to ``made`` as the network takes it (to return its faces)."""
    for level in levels:
        made.append(level)
        yield level


def refine(V, F, levels=3, model=None, device="cpu", chunk_size=200_000, name="<array>", normalization="float64",
           force=False):
    """Refine a closed triangle mesh with a trained network.

    Parameters and results as :func:`iter_refine`, all levels in a list.

    Examples
    --------
    >>> import trimesh
    >>> ico = trimesh.creation.icosphere(1)
    >>> (V1, F1), (V2, F2) = refine(ico.vertices + 1e6, ico.faces, levels=2)
    >>> F2.shape, bool(np.isfinite(V2).all())
    ((1280, 3), True)
    """
    return list(iter_refine(V, F, levels, model, device, chunk_size, name, normalization, force))
