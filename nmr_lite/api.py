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
import warnings

import numpy as np
import torch

from nmr_lite.adaptive.policy import check_where, iter_adaptive
from nmr_lite.arguments import ArgumentError, check_device, check_int, check_str
from nmr_lite.checkpoints.format import load_checkpoint
from nmr_lite.checkpoints.shipped import DEFAULT_MODEL
from nmr_lite.mesh.checks import (
    REPAIR_HINT,
    MeshError,
    Note,
    RefinementError,
    check_arrays,
    check_refinement_size,
    denormalize,
    normalize_unit_cube,
    validate_mesh,
)
from nmr_lite.baselines.subdivision import SCHEMES, iter_subdivide
from nmr_lite.nmr.model import NMR, RefinementNetwork
from nmr_lite.rules.layer import with_rules

def _integral_faces(F, name):
    """``F`` as int64 if it is a float array of whole numbers; refuses fractions instead of truncating them."""
    try:
        F = np.asarray(F)
    except (ValueError, TypeError):  # ragged: check_arrays names it
        return F
    if F.dtype.kind != "f" or F.ndim != 2:
        return F  # check_arrays names any other problem
    whole = (np.isfinite(F) & (F == np.round(F))).all(axis=1)
    if not whole.all():
        bad = int(np.flatnonzero(~whole)[0])
        raise MeshError(f"{name}: face indices must be whole numbers; face {bad} (0-based) is {F[bad].tolist()}")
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
    """The levels of :func:`refine`, each made when it is asked for: the same arguments, checks and errors.

    Every check runs when it is called, before it returns the iterator: the
    arguments, the levels' memory, the model (loaded first: whether it takes
    open meshes decides what the mesh must be), then the mesh.

    Yields
    ------
    (V_l, F_l)
        For levels 1..levels, in order: as :func:`refine` returns them.

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])  # a tetrahedron
    >>> [(Vl.shape, Vl.dtype.name, Fl.shape) for Vl, Fl in iter_refine(V, F, levels=2)]
    [((10, 3), 'float64', (16, 3)), ((34, 3), 'float64', (64, 3))]
    >>> from nmr_lite.nmr.model import NMR
    >>> [Fl.shape for _, Fl in iter_refine(V[:3], F[:1], levels=1, model=NMR(boundary=True))]  # untrained, open
    [(4, 3)]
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
    if not (model is None or isinstance(model, (str, os.PathLike, RefinementNetwork))):
        raise ArgumentError(f"model must be a refinement network (an nmr_lite.nmr.model.RefinementNetwork: NMR, "
                            f"NeuralSubdivision), a checkpoint file or a shipped model's name, got {type(model).__name__}")
    check_device("device", device, used=scheme == "nmr")
    chunk_size = check_int("chunk_size", chunk_size, minimum=1)
    name = check_str("name", name)
    if scheme == "nmr":  # the network first: whether it takes open meshes decides what the mesh must be
        model = DEFAULT_MODEL if model is None else model
        model = with_rules(model, rules) if isinstance(model, RefinementNetwork) else load_checkpoint(model, device, rules)
        label = getattr(model, "name", type(model).__name__)
        if where is not None and not (isinstance(getattr(model, "network", model), NMR) and model.boundary):
            raise ArgumentError(f"where= needs an NMR network with boundary support (the shipped nmr-real, the "
                                f"default, nmr-open, or NMR(boundary=True)): the new vertices next to green faces "
                                f"have masked ring slots; {label} has none")
    open_ok = scheme != "nmr" or getattr(model, "boundary", False)
    F = _integral_faces(F, name)
    V, F = check_arrays(V, F, name)
    where = check_where(where, len(F))
    if isinstance(where, int) and where <= len(F):  # a split adds faces: within the budget, none is split
        warnings.warn(Note(f"{name}: a budget of {where} faces is at most the input's {len(F)}: every level is the "
                           "input as it is"), stacklevel=2)
    check_refinement_size(len(F), levels, "network" if scheme == "nmr" else "scheme", force, name)
    # midpoint subdivision splits every edge of any triangle soup; the others read each edge's two faces
    user = (f"{label}'s half-flaps need" if scheme == "nmr" else "red-green refinement (where=) needs"
            if scheme == "midpoint" else f"{scheme}'s stencils need")
    validate_mesh(V, F, name, allow_boundary=open_ok, manifold=scheme != "midpoint" or where is not None,
                  boundary_hint=REPAIR_HINT if open_ok else (
                      f"{label} was trained on closed meshes. {REPAIR_HINT}, or refine it as it is with a classic scheme "
                      f"(method='loop', 'butterfly', ...) or a network built with boundary support (the shipped "
                      f"nmr-real, the default, nmr-open, or NMR(boundary=True))"),
                  manifold_hint=f"{user} every edge in at most two consistently oriented faces. {REPAIR_HINT}, "
                                f"or refine it as it is with method='midpoint'{' and where=None' if scheme == 'midpoint' else ''}")
    if scheme != "nmr":
        steps = ((_finite(Vl, l, scheme, name), Fl)
                 for l, (Vl, Fl) in enumerate(iter_subdivide(V, F, levels, scheme, where), 1))
    else:
        steps = _network_levels(V, F, levels, model.to(device), device=device, chunk_size=chunk_size, name=name,
                                normalization=normalization, where=where)
    return steps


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
    """Refine a triangle mesh, closed or open, with a trained network or a classic scheme: the list of levels.

    The mesh is validated, moved into the unit cube in float64, refined
    (float64 geometry, the network's float32 MLPs) and mapped back in float64.
    Which shipped network fits which input: :data:`nmr_lite.checkpoints.shipped.INPUT_KINDS`
    (``nmr-real``, the default, for meshes made by a quadric decimator;
    ``nmr-open`` for meshes whose vertices lie on the surface).

    Parameters
    ----------
    V : (nV, 3) float array
    F : (nF, 3) int array
        Triangles, 0-based indices into ``V``. Closed or open; any triangle soup with ``method="midpoint"``.
    levels : int
        Refinement levels, at least 1; each splits every face in four.
    model : RefinementNetwork or str or Path, optional
        A network (:class:`nmr_lite.nmr.model.NMR`, ``NeuralSubdivision``), a checkpoint file or a shipped
        name (:data:`nmr_lite.checkpoints.shipped.PRETRAINED`); :data:`DEFAULT_MODEL` if omitted.
    device : str or torch.device
        ``"cpu"``, ``"cuda"`` or ``"cuda:N"``; checked only where a network runs.
    chunk_size : int
        New vertices per network call, at least 1; bounds memory on big meshes.
    name : str
        Where the mesh came from, for error messages.
    normalization : {"float64", "authors"}
        ``"authors"``: the authors' float32 unit cube and geometry, only to reproduce their released outputs.
    force : bool
        Skip the memory check (:func:`~nmr_lite.mesh.checks.check_refinement_size`).
    method : str
        ``"nmr"`` (the network ``model``) or a classic scheme of
        :data:`nmr_lite.baselines.subdivision.SCHEMES`: ``"midpoint"`` (any triangle soup,
        non-manifold and non-orientable included), ``"loop"``, ``"butterfly"``, ``"modified-butterfly"``
        (edge-manifold and oriented, closed or open, with boundary rules).
    where : optional
        Refine adaptively, by conforming red-green refinement (``docs/reference.md``, "Adaptive refinement"):
        a bool mask of the input's faces, or an int array of 0-based face indices (every level refines the
        faces inside those); a callable ``(V_l, F_l) -> mask`` called before every level in the input's
        coordinates (``(V_l, F_l, offsets) -> mask`` with three parameters: each face's largest predicted
        offset, :func:`nmr_lite.adaptive.policy.predicted_offsets`); or a face budget (int): at most that many
        faces at the last level, spent where :func:`nmr_lite.adaptive.policy.dihedral_indicator` is highest
        (a budget at most the input's face count returns the input unchanged, with a :class:`~nmr_lite.mesh.checks.Note`).
        None (the default) refines every face. A network needs boundary support (``NMR(boundary=True)``).
    rules : "all", "none", str or list of str
        The project's rules on top of the network (:data:`nmr_lite.rules.layer.RULES`): ``"all"``, every rule
        the checkpoint records; ``"none"``, the network as published; or names (a list, or joined by commas).

    Returns
    -------
    list of (V_l, F_l)
        Levels 1..levels: ``(nV_l, 3)`` float64 positions in the input's coordinates (old vertices first,
        then one per edge, as :func:`nmr_lite.nmr.topology.midpoint_faces` numbers them; with ``where``, one
        per split edge) and ``(nF_l, 3)`` int64 faces.

    Raises
    ------
    nmr_lite.arguments.ArgumentError
        An argument of the wrong type or range, an unknown ``method``, ``model`` or ``rules`` with a classic
        scheme, a ``model`` that is no refinement network, ``device="cuda"`` without a GPU, a ``where`` that
        is none of the above, or ``where`` with a network without boundary support.
    MeshError
        Arrays that are no mesh, or a mesh the method cannot refine (non-manifold for all but midpoint, open
        for a network trained on closed meshes), with the method's reason.
    CheckpointError
        A ``model`` that names no usable checkpoint.
    RefinementError
        A refinement too big for the machine, a level out of memory, or a level with a non-finite vertex.

    Examples
    --------
    >>> import trimesh
    >>> ico = trimesh.creation.icosphere(1)
    >>> (V1, F1), (V2, F2) = refine(ico.vertices + 1e6, ico.faces, levels=2)
    >>> F2.shape, bool(np.isfinite(V2).all())
    ((1280, 3), True)
    >>> used, cap = np.unique(ico.faces[ico.vertices[ico.faces].mean(axis=1)[:, 2] > 0.5], return_inverse=True)
    >>> V_cap, F_cap = ico.vertices[used], cap.reshape(-1, 3)  # an open cap
    >>> [len(Fl) for _, Fl in refine(V_cap, F_cap, 2)], [len(Fl) for _, Fl in refine(V_cap, F_cap, 2, method="butterfly")]
    ([88, 352], [88, 352])
    >>> [len(Fl) for _, Fl in refine(V_cap, F_cap, 1, where=[0, 1])]  # faces 0 and 1 (0-based), red-green
    [34]
    """
    return list(iter_refine(V, F, levels, model, device=device, chunk_size=chunk_size, name=name,
                            normalization=normalization, force=force, method=method, where=where, rules=rules))
