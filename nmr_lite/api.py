"""The user-facing entry points: :func:`refine` and :func:`iter_refine`, with their checks.

Every result is either correct to the precision it was given or a named
error: the mesh is validated and moved to the unit cube in float64 (float32
only with ``normalization="authors"``, to reproduce the authors' outputs),
the size of the requested levels is checked against the machine's memory
before any work, and a level with a non-finite vertex or an out-of-memory
failure raises :class:`RefinementError` naming the level and the input.
The classic schemes (``method="loop"``, ...) run through the same checks and
accept meshes with boundary; so does a network built with boundary support
(``NMR(boundary=True)``); the others need closed meshes. ``rules=`` is the
switch of the rules layer (:mod:`nmr_lite.rules.layer`): ``"all"`` (the
default) refines with every rule a checkpoint records, ``"none"`` with the
network as published.
"""

import os

import numpy as np
import torch

from nmr_lite.adaptive.policy import check_where, iter_adaptive
from nmr_lite.arguments import ArgumentError, check_device, check_int, check_str
from nmr_lite.checkpoints.format import load_checkpoint
from nmr_lite.checkpoints.shipped import DEFAULT_MODEL
from nmr_lite.mesh.checks import (
    REPAIR_HINT,
    MeshError,
    RefinementError,
    check_arrays,
    check_refinement_size,
    denormalize,
    normalize_unit_cube,
    validate_mesh,
)
from nmr_lite.baselines.subdivision import SCHEMES, iter_subdivide
from nmr_lite.nmr.model import NMR
from nmr_lite.rules.layer import with_rules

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


def _finite(P, level, label, name):
    """``P``, or a :class:`RefinementError` if a vertex of this level is not finite."""
    finite = np.isfinite(P).all(axis=1)
    if not finite.all():
        raise RefinementError(f"{name}: level {level}: {int((~finite).sum())} of {len(P)} vertices are not finite "
                              f"({label}); nothing is returned")
    return P


def iter_refine(V, F, levels=3, model=None, *, device="cpu", chunk_size=200_000, name="<array>",
                normalization="float64", force=False, method="nmr", where=None, rules="all"):
    """Refine a triangle mesh with a trained network (NMR or neural subdivision), level by level.

    With ``method`` one of the classic schemes, the mesh is refined by that
    scheme instead (:func:`nmr_lite.baselines.subdivision.iter_subdivide`), after the
    same checks; these accept meshes with boundary and use their boundary
    rules. A network refuses open meshes unless it was built with boundary
    support (``NMR(boundary=True)``).

    The mesh is validated, moved into the unit cube in float64, refined with
    float64 geometry and the network's float32 MLPs, and mapped back in
    float64; each level's topology is built when that level is made. With
    ``normalization="authors"`` the unit cube and the geometry are float32
    instead, as in the authors' code. Every check runs when it is called,
    before it returns the levels to iterate over: every argument's type and
    range (:mod:`nmr_lite.arguments`), the levels' memory
    (:func:`check_refinement_size`), the mesh
    (:func:`nmr_lite.mesh.checks.validate_mesh`, boundaries allowed), then the model
    is loaded and an open mesh refused if the model has no boundary support.

    :func:`refine` and :func:`nmr_lite.evaluation.benchmark.run_benchmark` run it.

    Parameters
    ----------
    V : (nV, 3) float array
    F : (nF, 3) int array
    levels : int
        Number of refinement levels, at least 1.
    model : torch.nn.Module or str or Path, optional
        A network, or what :func:`load_checkpoint` accepts; :data:`DEFAULT_MODEL`
        if omitted.
    device : str or torch.device
        ``"cpu"``, ``"cuda"`` or ``"cuda:N"``; a GPU is checked for only where
        a network runs.
    chunk_size : int
        New vertices per network call, at least 1; bounds memory on big meshes.
    name : str
        Where the mesh came from, for error messages.
    normalization : {"float64", "authors"}
        ``"authors"``: the authors' float32 unit cube
        (:func:`nmr_lite.mesh.checks.normalize_unit_cube` with ``authors=True``) and
        float32 geometry, only to reproduce their released outputs.
    force : bool
        Skip the memory check of :func:`check_refinement_size`.
    method : str
        ``"nmr"`` (a network: ``model``) or a classic scheme, a key of
        :data:`nmr_lite.baselines.subdivision.SCHEMES` (``"midpoint"``, ``"loop"``,
        ``"butterfly"``, ``"modified-butterfly"``; ``_`` for ``-`` is accepted).
    where : optional
        Refine adaptively, with conforming red-green refinement
        (:mod:`nmr_lite.adaptive.red_green`; ``docs/reference.md``, "Adaptive
        refinement"): a bool mask of the input's faces or their 0-based indices
        (every level refines the faces inside marked ones), a callable
        ``(V_l, F_l) -> mask`` called before every level with that level's mesh
        in the input's coordinates (``(V_l, F_l, offsets) -> mask`` if it needs
        three arguments: each face's largest predicted offset, how far one
        uniform step would move the new vertices on its edges from their
        midpoints, :func:`nmr_lite.adaptive.policy.predicted_offsets`), or a
        face budget (int): at most that many faces at the last level, spent
        where :func:`nmr_lite.adaptive.policy.dihedral_indicator` is highest.
        None (the default) refines every face. A network needs boundary support
        (``NMR(boundary=True)``, the shipped ``nmr-open``): the new vertices
        next to green faces have masked ring slots, read as on a boundary.
    rules : "all", "none", str or list of str
        The rules on top of the network (:data:`nmr_lite.rules.layer.RULES`):
        ``"all"``, every rule its checkpoint records (none for the authors'
        checkpoints and for a network built here); ``"none"``, the network as
        published; names (a list, or joined by commas), just those. Only
        ``"all"`` with a classic scheme, which has no rules.

    Returns
    -------
    iterator of (V_l, F_l)
        For levels 1..levels, in order, each made when it is asked for:
        ``(nV_l, 3)`` float64 positions in the input's coordinates (old
        vertices first, then one per edge, as
        :func:`nmr_lite.nmr.topology.midpoint_faces` numbers them; with ``where``,
        one per split edge, as :func:`nmr_lite.adaptive.red_green.red_green` numbers
        them) and ``(nF_l, 3)`` int64 faces.

    Raises
    ------
    nmr_lite.arguments.ArgumentError
        For an argument of the wrong type or out of range (``levels`` 2.5 or
        ``"2"``, ``chunk_size`` 0), an unknown ``normalization`` or
        ``method``, a ``model`` with a classic scheme, ``device="cuda"``
        where torch sees no GPU, a ``where`` that is no mask of the input's
        faces, callable or budget (or a callable that returns no mask), or
        ``where`` with a network without boundary support.
    MeshError
        For arrays that are not a mesh (complex or string coordinates
        included) or an invalid mesh (an open one, for a network without
        boundary support).
    CheckpointError
        For a ``model`` that names no usable checkpoint.
    RefinementError
        For a refinement too big for the machine, a level that ran out of
        memory, or a level with a non-finite vertex (never returned).

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])  # a tetrahedron
    >>> [(Vl.shape, Vl.dtype.name, Fl.shape) for Vl, Fl in iter_refine(V, F, levels=2)]
    [((10, 3), 'float64', (16, 3)), ((34, 3), 'float64', (64, 3))]
    >>> square = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]), [[0, 1, 2], [0, 2, 3]]  # open
    >>> [Fl.shape for _, Fl in iter_refine(*square, levels=2, method="loop")]
    [(8, 3), (32, 3)]
    >>> from nmr_lite.nmr.model import NMR
    >>> [Fl.shape for _, Fl in iter_refine(*square, levels=1, model=NMR(boundary=True))]  # untrained, open
    [(8, 3)]
    >>> [Fl.shape for _, Fl in iter_refine(V, F, levels=2, where=40)]  # a budget of 40 faces
    [(16, 3), (40, 3)]
    """
    levels = check_int("levels", levels, minimum=1)
    normalization = check_str("normalization", normalization, ("float64", "authors"))
    scheme = check_str("method", method).replace("_", "-")
    if scheme != "nmr" and scheme not in SCHEMES:
        raise ArgumentError(f"unknown method {method!r}; choose 'nmr' (a network) or one of {sorted(SCHEMES)}")
    if scheme != "nmr" and model is not None:
        raise ArgumentError(f"model= applies to the networks (method='nmr'), not to {method!r}")
    if scheme != "nmr" and rules != "all":
        raise ArgumentError(f"rules= applies to the networks (method='nmr'), not to {method!r}")
    if not (model is None or isinstance(model, (str, os.PathLike, torch.nn.Module))):
        raise ArgumentError(f"model must be a network, a checkpoint file or a shipped model's name, "
                            f"got {type(model).__name__}")
    check_device("device", device, used=scheme == "nmr")
    chunk_size = check_int("chunk_size", chunk_size, minimum=1)
    name = check_str("name", name)
    if scheme == "nmr":  # the network first: whether it takes open meshes decides what the mesh must be
        model = DEFAULT_MODEL if model is None else model
        model = with_rules(model, rules) if isinstance(model, torch.nn.Module) else load_checkpoint(model, device, rules)
        label = getattr(model, "name", type(model).__name__)
        if where is not None and not (isinstance(getattr(model, "network", model), NMR) and model.boundary):
            raise ArgumentError(f"where= needs an NMR network with boundary support (the shipped nmr-open, the "
                                f"default, or NMR(boundary=True)): the new vertices next to green faces have masked "
                                f"ring slots; {label} has none")
    open_ok = scheme != "nmr" or getattr(model, "boundary", False)
    F = _integral_faces(F, name)
    V, F = check_arrays(V, F, name)
    where = check_where(where, len(F))
    check_refinement_size(len(F), levels, "network" if scheme == "nmr" else "scheme", force, name)
    validate_mesh(V, F, name, allow_boundary=open_ok, boundary_hint=REPAIR_HINT if open_ok else (
        f"{REPAIR_HINT}. To refine it as it is, use a classic scheme (method='loop', 'butterfly', ...) or a network "
        f"built with boundary support (the shipped nmr-open, the default, or NMR(boundary=True)); {label} has none"))
    if scheme != "nmr":
        return ((_finite(Vl, l, scheme, name), Fl)
                for l, (Vl, Fl) in enumerate(iter_subdivide(V, F, levels, scheme, where), 1))
    return _network_levels(V, F, levels, model.to(device), device=device, chunk_size=chunk_size, name=name,
                           normalization=normalization, where=where)


def _network_levels(V, F, levels, model, *, device, chunk_size, name, normalization, where):
    """The levels of a checked refinement by a network (:func:`iter_refine`), made one by one."""
    Vn, offset, scale = normalize_unit_cube(V, authors=normalization == "authors")
    dtype = torch.float32 if normalization == "authors" else torch.float64
    P = torch.as_tensor(Vn, dtype=dtype, device=device)
    if where is not None:  # the marks read the mesh in the input's own coordinates (view)
        steps = ((model.positions(state), level.faces) for state, level in iter_adaptive(
            model.initial_state(P, F, chunk_size), F, levels, where,
            lambda state, F, level: model.refine_level(state, F, level, chunk_size),
            lambda state: denormalize(model.positions(state).cpu().numpy(), offset, scale)))
    else:
        steps = model.iter_levels(P, F, levels, chunk_size=chunk_size)
    for l in range(1, levels + 1):
        try:
            with torch.no_grad():  # per step: the caller's grad mode is untouched between levels
                P, faces = next(steps)
        except (MemoryError, RuntimeError) as exc:  # torch.OutOfMemoryError is a RuntimeError
            if not isinstance(exc, MemoryError) and "memory" not in str(exc).lower():
                raise
            raise RefinementError(f"{name}: out of memory at level {l} ({len(F) * 4**l:,} faces); "
                                  "refine fewer levels or pass a smaller chunk_size") from exc
        P = _finite(P.cpu().numpy(), l, getattr(model, "name", type(model).__name__), name)
        yield denormalize(P, offset, scale), faces


def refine(V, F, levels=3, model=None, *, device="cpu", chunk_size=200_000, name="<array>", normalization="float64",
           force=False, method="nmr", where=None, rules="all"):
    """Refine a triangle mesh with a trained network, or with a classic scheme (``method``): the list of levels.

    Closed meshes with every network; open ones with a network built with ``NMR(boundary=True)`` (the shipped
    ``nmr-open``, the default, and ``nmr-real``) and with every classic scheme.

    Parameters, errors and results as :func:`iter_refine`, all levels in a list
    ``[(V_1, F_1), ..., (V_levels, F_levels)]``.

    Examples
    --------
    >>> import trimesh
    >>> ico = trimesh.creation.icosphere(1)
    >>> (V1, F1), (V2, F2) = refine(ico.vertices + 1e6, ico.faces, levels=2)
    >>> F2.shape, bool(np.isfinite(V2).all())
    ((1280, 3), True)
    >>> used, cap = np.unique(ico.faces[ico.vertices[ico.faces].mean(axis=1)[:, 2] > 0.5], return_inverse=True)
    >>> V_cap, F_cap = ico.vertices[used], cap.reshape(-1, 3)  # an open cap: the networks refuse it
    >>> [len(Fl) for _, Fl in refine(V_cap, F_cap, 2, method="butterfly")]
    [88, 352]
    """
    return list(iter_refine(V, F, levels, model, device=device, chunk_size=chunk_size, name=name,
                            normalization=normalization, force=force, method=method, where=where, rules=rules))
