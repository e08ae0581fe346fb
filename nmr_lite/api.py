"""The user-facing entry points: :func:`refine` and :func:`load_checkpoint`."""

from importlib import resources
from pathlib import Path

import numpy as np
import torch

from nmr_lite.mesh import denormalize, normalize_unit_cube, validate_mesh
from nmr_lite.model import model_from_checkpoint_dict
from nmr_lite.topology import subdivision_levels

PRETRAINED = {"nmr-fish": "nmr-fish.pt", "ns-fish": "ns-fish.pt"}
"""Models shipped inside the package, by name -> file in ``nmr_lite/weights``.

``nmr-fish``: NMR trained on data_small's single fish with the paper's recipe;
``ns-fish``: the neural subdivision baseline trained on the same pairs (README).
"""

DEFAULT_MODEL = "nmr-fish"
"""What :func:`refine` and ``nmr-lite refine`` use when no model is given."""


def load_checkpoint(path_or_name, device="cpu"):
    """Load a trained network from a file or by the name of a shipped model.

    Reads nmr_lite's own checkpoints and the authors' released ``.dat``
    state_dicts (which switch on their attention input, GUIDE Sec. 2).

    Parameters
    ----------
    path_or_name : str or Path
        A checkpoint file, or a key of :data:`PRETRAINED`.
    device : str
        Where to put the network.

    Returns
    -------
    torch.nn.Module
        The network in eval mode, with a ``metadata`` dict.
    """
    if str(path_or_name) in PRETRAINED:
        path = resources.files("nmr_lite") / "weights" / PRETRAINED[str(path_or_name)]
    else:
        path = Path(path_or_name)
        if not path.is_file():
            names = ", ".join(sorted(PRETRAINED)) or "none yet"
            raise FileNotFoundError(f"{path_or_name}: no such checkpoint file (shipped models: {names})")
    with open(path, "rb") as fh:
        ckpt = torch.load(fh, map_location="cpu", weights_only=True)
    return model_from_checkpoint_dict(ckpt, str(path_or_name)).to(device)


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
