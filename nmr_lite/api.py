"""The user-facing entry points: :func:`refine` and :func:`iter_refine`.

Taught in notebooks 03-05.
"""

import numpy as np
import torch

from nmr_lite.checkpoint import DEFAULT_MODEL, load_checkpoint
from nmr_lite.mesh import denormalize, normalize_unit_cube, validate_mesh
from nmr_lite.topology import subdivision_levels


def iter_refine(V, F, levels=3, model=None, device="cpu", chunk_size=200_000, name="<array>"):
    """Refine a closed triangle mesh with a trained network (NMR or neural subdivision), level by level.

    The mesh is validated, moved into the unit cube in float32 as the authors
    do, refined in float32, and mapped back.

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

    Yields
    ------
    (V_l, F_l)
        For levels 1..levels: ``(nV_l, 3)`` float64 positions in the input's
        coordinates and ``(nF_l, 3)`` int64 faces.
    """
    if model is None:
        model = DEFAULT_MODEL
    if not isinstance(model, torch.nn.Module):
        model = load_checkpoint(model, device)
    if levels < 1:
        raise ValueError(f"levels must be at least 1, got {levels}")
    F = np.asarray(F, dtype=np.int64)
    validate_mesh(V, F, name)
    Vn, offset, scale = normalize_unit_cube(V)
    topology = subdivision_levels(F, levels)
    model = model.to(device)
    steps = model.iter_levels(torch.as_tensor(Vn, device=device), F, levels, topology, chunk_size)
    for level in topology:
        with torch.no_grad():  # per step: the caller's grad mode is untouched between levels
            P = next(steps)
        yield denormalize(P.cpu().numpy(), offset, scale), level.faces


def refine(V, F, levels=3, model=None, device="cpu", chunk_size=200_000, name="<array>"):
    """Refine a closed triangle mesh with a trained network.

    Parameters and results as :func:`iter_refine`, all levels in a list.
    """
    return list(iter_refine(V, F, levels, model, device, chunk_size, name))
