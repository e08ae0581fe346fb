"""Mesh arrays: validation, the queries validation needs, and the float64 unit cube.

:func:`check_arrays` and :func:`validate_mesh` refuse what NMR cannot refine (paper Sec. 4.1)
with one :class:`MeshError` naming the problem and the source, before any geometry code sees
the arrays.
"""

import numpy as np
import psutil
import scipy.sparse
import scipy.sparse.csgraph

from nmr_lite.arguments import check_bool, check_int
from nmr_lite.nmr.connectivity import edge_topology, half_edge_twins, half_edges, next_half_edge


REPAIR_HINT = (
    "Repair it first, for example with fTetWild (Hu et al. 2020, the paper's Sec. 4.1) or ManifoldPlus"
)


COORDINATE_LIMIT = 1e150
"""The largest coordinate (in absolute value) the package refines: squared differences stay far below 1.8e308."""


class MeshError(ValueError):
    """A mesh that NMR cannot refine (a ``ValueError``); the message names the problem and the source.

    Examples
    --------
    >>> check_arrays(np.zeros((4, 2)), [[0, 1, 2]], "flat.obj")
    Traceback (most recent call last):
    ...
    nmr_lite.mesh.checks.MeshError: flat.obj: vertices must be an (nV, 3) array, got shape (4, 2)
    """


class Note(UserWarning):
    """Something to know about a result that is still correct (a polygon split, an attribute not carried).

    Raised with :func:`warnings.warn`; ``nmr-lite`` prints each as one ``note:`` line.

    Examples
    --------
    >>> import warnings
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     warnings.warn(Note("m.obj: normals not read"))
    >>> [(w.category.__name__, str(w.message)) for w in caught]
    [('Note', 'm.obj: normals not read')]
    """


def edge_face_incidence(F):
    """The undirected edges of ``F`` (nF, 3) and how many faces use each.

    Returns ``E`` (nE, 2) int64, ``a < b``, sorted lexicographically
    (:func:`nmr_lite.nmr.connectivity.edge_topology`), and ``counts`` (nE,) int64.

    Examples
    --------
    >>> E, counts = edge_face_incidence(np.array([[0, 1, 2]]))
    >>> counts.tolist()  # a single triangle: three boundary edges
    [1, 1, 1]
    """
    E, FE = edge_topology(F)
    return E, np.bincount(FE.ravel(), minlength=len(E))


def check_arrays(V, F, name="<array>"):
    """Check the shapes, types and ranges of a triangle mesh's arrays; ``V`` float64 and ``F`` int64.

    Nothing about the surface is checked. ``name`` (where the arrays came from) leads the
    message of the :class:`MeshError` that refuses the first problem: a wrong shape, no faces,
    non-integer indices, coordinates that are not real, finite and at most
    :data:`COORDINATE_LIMIT`, and indices out of range.

    Examples
    --------
    >>> check_arrays(np.zeros((3, 3)), [[0, 1, 3]], "tri")
    Traceback (most recent call last):
    ...
    nmr_lite.mesh.checks.MeshError: tri: face 0 has vertex index out of range 0..2: [0, 1, 3]
    """
    arrays = []
    for label, value in (("vertices", V), ("faces", F)):
        try:
            arrays.append(np.asarray(value))
        except (ValueError, TypeError):  # a ragged list: numpy cannot make it an array
            raise MeshError(f"{name}: {label} must be an array of rows of 3; its rows differ in length") from None
    V, F = arrays
    if V.ndim != 2 or V.shape[1] != 3:
        raise MeshError(f"{name}: vertices must be an (nV, 3) array, got shape {V.shape}")
    if F.size == 0:
        raise MeshError(f"{name}: the mesh has no faces")
    if F.ndim != 2 or F.shape[1] != 3:
        raise MeshError(f"{name}: non-triangle faces (face array of shape {F.shape}); NMR refines triangle meshes only")
    if not np.issubdtype(F.dtype, np.integer):
        raise MeshError(f"{name}: face indices must be integers, got {F.dtype}")
    if not np.issubdtype(V.dtype, np.number) or np.iscomplexobj(V):
        raise MeshError(f"{name}: vertex coordinates must be real numbers, got {V.dtype}")
    if not np.all(np.isfinite(V)):
        bad = int(np.flatnonzero(~np.isfinite(V).all(axis=1))[0])
        raise MeshError(f"{name}: NaN or infinite coordinates (vertex {bad}, 0-based, is {V[bad].tolist()})")
    if len(V) and float(np.abs(V).max()) > COORDINATE_LIMIT:
        bad = int(np.abs(V).max(axis=1).argmax())
        raise MeshError(f"{name}: coordinates too large (vertex {bad}, 0-based, is {V[bad].tolist()}); float64 refines "
                        f"coordinates up to {COORDINATE_LIMIT:.0e} in absolute value: scale the mesh down first")
    if F.min() < 0 or F.max() >= len(V):
        bad = int(np.flatnonzero((F < 0).any(axis=1) | (F >= len(V)).any(axis=1))[0])
        raise MeshError(f"{name}: face {bad} has vertex index out of range 0..{len(V) - 1}: {F[bad].tolist()}")
    return V.astype(np.float64), F.astype(np.int64)


def validate_mesh(V, F, name="<array>", allow_boundary=False, *, manifold=True, boundary_hint=REPAIR_HINT,
                  manifold_hint=REPAIR_HINT):
    """Check that ``(V, F)`` is a closed (or, with ``allow_boundary``, open), manifold, oriented triangle mesh.

    Raises :class:`MeshError`, led by ``name``, for the first problem: those of
    :func:`check_arrays`, unreferenced vertices, zero-area faces, then (unless ``manifold`` is False, for a
    method that refines any triangle soup) non-manifold edges, inconsistent orientation, non-manifold
    vertices (bowties on a boundary included), and last boundary edges (unless allowed). The messages of the
    manifold problems end in ``manifold_hint``, that of boundary edges in ``boundary_hint``.

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> validate_mesh(V, [[0, 2, 1], [0, 1, 3], [0, 3, 2]], "open.obj")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    nmr_lite.mesh.checks.MeshError: open.obj: 3 boundary edges (first: vertices [1, 2], 0-based); the mesh is not closed. ...
    """
    V, F = check_arrays(V, F, name)
    used = np.zeros(len(V), dtype=bool)
    used[F.ravel()] = True
    if not used.all():
        raise MeshError(f"{name}: {int((~used).sum())} unreferenced vertices (first: vertex {int(np.flatnonzero(~used)[0])}, 0-based); remove them before refining")
    extent = float(np.ptp(V, axis=0).max())
    U = (V - V.min(axis=0)) / (extent if extent > 0 else 1.0)  # the unit cube: no area over- or underflows
    a, b, c = U[F[:, 0]], U[F[:, 1]], U[F[:, 2]]
    double_area = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    degenerate = (double_area <= 1e-14) | (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])
    if degenerate.any():
        bad = int(np.flatnonzero(degenerate)[0])
        raise MeshError(f"{name}: {int(degenerate.sum())} zero-area faces (first: face {bad}, vertices {F[bad].tolist()}, 0-based)")
    if not manifold:
        return
    bad_vertices = non_manifold_vertices(F)  # read now, refused after the edges and the orientation
    E, FE = edge_topology(F)
    counts = np.bincount(FE.ravel(), minlength=len(E))  # edge_face_incidence's counts, from the edges read here once
    if np.any(counts > 2):
        bad = E[np.flatnonzero(counts > 2)[0]].tolist()
        raise MeshError(f"{name}: {int((counts > 2).sum())} non-manifold edges shared by more than two faces (first: vertices {bad}, 0-based). {manifold_hint}")
    directed = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    _, directed_counts = np.unique(directed, axis=0, return_counts=True)
    if np.any(directed_counts > 1):
        raise MeshError(f"{name}: inconsistent face orientation (an edge is traversed twice in the same direction); orient the faces consistently, e.g. with igl.bfs_orient. {manifold_hint}")
    if len(bad_vertices):
        raise MeshError(f"{name}: {len(bad_vertices)} non-manifold vertices whose faces form more than one fan (first: vertex {int(bad_vertices[0])}, 0-based). {manifold_hint}")
    if np.any(counts == 1) and not allow_boundary:  # last: a mesh that is only open is named as such
        bad = E[np.flatnonzero(counts == 1)[0]].tolist()
        raise MeshError(f"{name}: {int((counts == 1).sum())} boundary edges (first: vertices {bad}, 0-based); the mesh is not closed. "
                        f"{boundary_hint}")


def non_manifold_vertices(F):
    """The sorted vertices (an int64 array) whose faces form more than one fan.

    ``F`` (nF, 3) must have every edge in at most two consistently oriented faces (boundaries allowed).

    Examples
    --------
    >>> tet = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]
    >>> non_manifold_vertices(tet).tolist(), non_manifold_vertices([[0, 1, 2], [0, 3, 4]]).tolist()  # touching at 0
    ([], [0])
    """
    F = np.asarray(F, dtype=np.int64)
    n_faces = len(F)
    n = int(F.max()) + 1
    src = F.ravel()
    # corner (f, k) at F[f, k] joins the corner at the same vertex across edge F[f, k] -> F[f, k+1];
    # a manifold vertex has all its corners in one connected component
    corner = np.arange(3 * n_faces)
    # the corner at dst of the half-edge (src, dst): the next corner in the same face
    next_corner = next_half_edge(corner)
    twin = half_edge_twins(F)
    across = twin >= 0  # no face across a boundary half-edge
    # corner (f, k) at v and corner next_corner(twin) sit at the same vertex across an edge
    graph = scipy.sparse.coo_matrix((np.ones(int(across.sum())), (corner[across], next_corner[twin[across]])),
                                    shape=(3 * n_faces,) * 2)
    _, labels = scipy.sparse.csgraph.connected_components(graph, directed=False)
    fans = np.unique(np.stack([src, labels], axis=1), axis=0)[:, 0]
    counts = np.bincount(fans, minlength=n)
    return np.flatnonzero(counts > 1)


def boundary_loops(F):
    """Every boundary loop of a manifold mesh: int64 vertex arrays, the mesh on their left.

    Sorted by their smallest vertex, where each starts; none for a closed mesh.

    Examples
    --------
    >>> [loop.tolist() for loop in boundary_loops([[0, 1, 2], [0, 2, 3]])]  # a square
    [[0, 1, 2, 3]]
    """
    src, dst, _ = half_edges(F)
    boundary = half_edge_twins(F) < 0
    after = dict(zip(src[boundary].tolist(), dst[boundary].tolist()))  # boundary vertex -> the next one
    loops, seen = [], set()
    for start in sorted(after):  # the first unseen vertex is the smallest of its loop; walk its successors
        if start in seen:
            continue
        loop = [start]
        while after[loop[-1]] != start:
            loop.append(after[loop[-1]])
        seen.update(loop)
        loops.append(np.array(loop, dtype=np.int64))
    return loops


def triangle_quality(P, faces):
    """Shape quality ``4 sqrt(3) area / (l0^2 + l1^2 + l2^2)`` of ``faces`` (m, 3) on ``P`` (n, 2) or (n, 3).

    An (m,) float64 array: 1 equilateral, 0 degenerate.

    Examples
    --------
    >>> triangle_quality(np.array([[0.0, 0], [1, 0], [0.5, 0.75 ** 0.5]]), np.array([[0, 1, 2]]))  # equilateral
    array([1.])
    """
    a, b, c = P[faces[:, 0]], P[faces[:, 1]], P[faces[:, 2]]
    u, w = b - a, c - a
    if P.shape[1] == 2:
        area = 0.5 * np.abs(u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0])
    else:  # column arithmetic: cheaper than np.cross on the few faces of a one-ring
        n = np.stack([u[:, 1] * w[:, 2] - u[:, 2] * w[:, 1], u[:, 2] * w[:, 0] - u[:, 0] * w[:, 2],
                      u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]], axis=1)
        area = 0.5 * np.sqrt((n * n).sum(1))
    lengths = (u ** 2).sum(1) + ((c - b) ** 2).sum(1) + ((a - c) ** 2).sum(1)
    return 4.0 * np.sqrt(3.0) * area / np.maximum(lengths, 1e-300)


def normalize_unit_cube(V, authors=False):
    """Move a mesh into the unit cube: subtract the per-axis minimum, divide by the largest extent.

    In float64, so the result does not depend on where the mesh sits or how big it is;
    ``authors=True`` computes in float32, as the authors' code does (``docs/reference.md``).

    Returns
    -------
    Vn : (nV, 3) float64 array (float32 with ``authors``)
    offset : (3,) float64 array (float32 with ``authors``)
    scale : float

    Raises
    ------
    MeshError
        If all vertices coincide.

    Examples
    --------
    >>> Vn, offset, scale = normalize_unit_cube(np.array([[1e6, 0, 0], [1e6 + 2, 1, 0], [1e6, 0, 1]]))
    >>> Vn.tolist(), offset.tolist(), scale
    ([[0.0, 0.0, 0.0], [1.0, 0.5, 0.0], [0.0, 0.0, 0.5]], [1000000.0, 0.0, 0.0], 2.0)
    """
    V = np.asarray(V).astype(np.float32 if authors else np.float64)  # authors: float32, inaccurate far away
    offset = V.min(axis=0)
    Vn = V - offset
    scale = Vn.max()
    if not scale > 0:
        raise MeshError("the mesh has zero extent: all vertices coincide")
    return Vn / scale, offset, float(scale)


def denormalize(Vn, offset, scale):
    """Undo :func:`normalize_unit_cube`: ``Vn * scale + offset`` in float64.

    Examples
    --------
    >>> V = np.array([[1e6, 0, 0], [1e6 + 2, 1, 0], [1e6, 0, 1]])
    >>> bool((denormalize(*normalize_unit_cube(V)) == V).all())
    True
    """
    return np.asarray(Vn, dtype=np.float64) * float(scale) + np.asarray(offset, dtype=np.float64)


FACE_LIMIT = 2**62
"""The most faces a level may have: its face indices must fit in int64."""

BYTES_PER_FACE = {"network": 4000, "scheme": 400}
"""Peak memory per face of the finest level, rounded up from a measurement (an icosphere of 5,120 faces
refined to level 3, 327,680 faces: 3.5 kB per face for NMR, 0.17 kB for the classic schemes, which keep
every level)."""


class RefinementError(RuntimeError):
    """A refinement that could not give a correct result; the message names the level and the input.

    :func:`check_refinement_size`, :func:`nmr_lite.api.iter_refine` and
    :func:`nmr_lite.api.refine` raise it.

    Examples
    --------
    >>> try:
    ...     check_refinement_size(20, 30, name="ico.obj")
    ... except RuntimeError as error:  # a RuntimeError, not a MeshError: the mesh itself was fine
    ...     print(type(error).__name__, str(error).split(":")[0])
    RefinementError ico.obj
    """


def available_memory():
    """Bytes of memory this machine can give a new allocation (psutil's ``available``, on any OS).

    :func:`check_refinement_size` calls it.

    Returns
    -------
    int

    Examples
    --------
    >>> available_memory() > 0
    True
    """
    return psutil.virtual_memory().available


def check_refinement_size(n_faces, levels, kind="network", force=False, name="<array>"):
    """Refuse, before any work, a refinement whose finest level needs more memory than the machine has.

    :func:`nmr_lite.api.iter_refine`, ``nmr-lite refine`` and :func:`nmr_lite.data.pairs.make_placed_pairs` call it.

    Parameters
    ----------
    n_faces : int
        Faces of the coarse mesh.
    levels : int
    kind : {"network", "scheme"}
        A network (:func:`nmr_lite.api.iter_refine`) or a classic scheme
        (:func:`nmr_lite.baselines.subdivision.iter_subdivide`); see :data:`BYTES_PER_FACE`.
    force : bool
        Skip the memory check (``levels`` is still checked).
    name : str
        Where the mesh came from, for the error message.

    Raises
    ------
    nmr_lite.arguments.ArgumentError
        If ``levels`` is not an integer of at least 1 (``force`` skips only the memory check).
    RefinementError
        Giving the faces and the memory needed, the memory available, and the
        largest level that fits; ``force=True`` skips the check. Also, ``force``
        or not, for a level of more than ``FACE_LIMIT`` faces (any ``levels``, in
        closed form: nothing is listed per level).

    Examples
    --------
    >>> check_refinement_size(20, 2)  # 320 faces: fits, nothing happens
    >>> check_refinement_size(20, 20, name="ico.obj")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    nmr_lite.mesh.checks.RefinementError: ico.obj: level 20 has 21,990,232,555,520 faces and needs about ...
    >>> check_refinement_size(20, 10**20, force=True)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    nmr_lite.mesh.checks.RefinementError: <array>: level 100000000000000000000 would have more than 2^62 faces, ...
    """
    levels = check_int("levels", levels, minimum=1)
    force = check_bool("force", force)
    if n_faces * 4 ** min(levels, 64) > FACE_LIMIT:  # 4 ** 64 bounds the work: levels may be astronomically large
        countable = max(l for l in range(65) if n_faces * 4**l <= FACE_LIMIT)
        raise RefinementError(f"{name}: level {levels} would have more than 2^62 faces, more than an index can "
                              f"count; the largest level that can be refined is {countable}")
    if force:
        return
    free, per_level = available_memory(), BYTES_PER_FACE[kind] * n_faces
    need = per_level * 4**levels
    if need > free:
        fits = max(l for l in range(levels) if per_level * 4**l <= free or l == 0)  # levels <= 31 here
        raise RefinementError(f"{name}: level {levels} has {n_faces * 4**levels:,} faces and needs about "
                              f"{need / 2**30:.1f} GiB, but {free / 2**30:.1f} GiB is available; the largest level "
                              f"that fits is {fits} (--force to try anyway)")
