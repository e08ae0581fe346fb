"""Mesh arrays: validation, the queries validation needs, and the float64 unit cube.

NMR (paper Sec. 4.1) refines edge-manifold, consistently oriented triangle
meshes; a network built for boundaries (and every classic scheme) also takes
open ones. :func:`check_arrays` and :func:`validate_mesh` refuse anything else
with one :class:`MeshError` naming the problem and the source, before any
geometry code sees the arrays. Reading and writing files is
:mod:`nmr_lite.mesh.io`.
"""

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph

from nmr_lite.nmr.connectivity import edge_topology, half_edge_twins, half_edges, next_half_edge


REPAIR_HINT = (
    "NMR needs a closed, edge-manifold mesh: repair it first, for example with "
    "fTetWild (Hu et al. 2020, the paper's Sec. 4.1) or ManifoldPlus"
)


COORDINATE_LIMIT = 1e150
"""The largest coordinate (in absolute value) the package refines: squared lengths of edges and
differences stay far below float64's largest number (1.8e308), so no arithmetic of validation,
refinement or placement can overflow; :func:`check_arrays` refuses larger ones as "coordinates too large"."""


class MeshError(ValueError):
    """A mesh that NMR cannot refine; the message names the problem and the source.

    :func:`nmr_lite.mesh.io.load_mesh`, :func:`validate_mesh` and
    :func:`nmr_lite.refine` raise it.

    Examples
    --------
    >>> try:
    ...     check_arrays(np.zeros((4, 2)), [[0, 1, 2]], "flat.obj")
    ... except ValueError as error:  # a MeshError is a ValueError
    ...     print(type(error).__name__, error)
    MeshError flat.obj: vertices must be an (nV, 3) array, got shape (4, 2)
    """


def edge_face_incidence(F):
    """Undirected edges of a triangle soup and how many faces use each.

    :func:`validate_mesh` calls it to find boundary and non-manifold edges.

    Parameters
    ----------
    F : (nF, 3) int array

    Returns
    -------
    E : (nE, 2) int64 array
        Unique edges ``(a, b)`` with ``a < b``, sorted lexicographically
        (:func:`nmr_lite.nmr.connectivity.edge_topology`).
    counts : (nE,) int64 array
        Number of faces containing each edge.

    Examples
    --------
    >>> E, counts = edge_face_incidence(np.array([[0, 1, 2]]))
    >>> counts.tolist()  # a single triangle: three boundary edges
    [1, 1, 1]
    """
    E, FE = edge_topology(F)
    return E, np.bincount(FE.ravel(), minlength=len(E))


def check_arrays(V, F, name="<array>"):
    """Check the shapes, types and ranges of a triangle mesh's arrays (nothing about its surface).

    The one array check of the package: :func:`validate_mesh`, the metrics and
    the viewers all start with it.

    Parameters
    ----------
    V : (nV, 3) float array
    F : (nF, 3) int array
    name : str
        Where the arrays came from, used in error messages.

    Returns
    -------
    V : (nV, 3) float64 array
    F : (nF, 3) int64 array

    Raises
    ------
    MeshError
        Naming ``name`` and the first problem: wrong shape, no faces, non-integer
        indices, coordinates that are not real numbers (complex ones
        included), NaN/inf coordinates, coordinates too large
        (:data:`COORDINATE_LIMIT`), out-of-range or negative indices.

    Examples
    --------
    >>> check_arrays(np.zeros((3, 3)), [[0, 1, 3]], "tri")
    Traceback (most recent call last):
    ...
    nmr_lite.mesh.checks.MeshError: tri: face 0 has vertex index out of range 0..2: [0, 1, 3]
    """
    V = np.asarray(V)
    F = np.asarray(F)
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
        raise MeshError(f"{name}: NaN or infinite coordinates (vertex {bad} is {V[bad].tolist()})")
    if len(V) and float(np.abs(V).max()) > COORDINATE_LIMIT:
        bad = int(np.abs(V).max(axis=1).argmax())
        raise MeshError(f"{name}: coordinates too large (vertex {bad} is {V[bad].tolist()}); float64 refines "
                        f"coordinates up to {COORDINATE_LIMIT:.0e} in absolute value: scale the mesh down first")
    if F.min() < 0 or F.max() >= len(V):
        bad = int(np.flatnonzero((F < 0).any(axis=1) | (F >= len(V)).any(axis=1))[0])
        raise MeshError(f"{name}: face {bad} has vertex index out of range 0..{len(V) - 1}: {F[bad].tolist()}")
    return V.astype(np.float64), F.astype(np.int64)


def validate_mesh(V, F, name="<array>", allow_boundary=False):
    """Check that ``(V, F)`` is a closed (or, if allowed, open), manifold, oriented triangle mesh.

    :func:`nmr_lite.mesh.io.load_mesh`, :func:`nmr_lite.refine` and the
    training data call it.

    Parameters
    ----------
    V : (nV, 3) float array
    F : (nF, 3) int array
    name : str
        Where the mesh came from (a file name), used in error messages.
    allow_boundary : bool
        Accept boundary edges (edges of one face), as the classic schemes do;
        the networks need closed meshes (the default). Non-manifold edges and
        vertices are refused either way, bowtie vertices on a boundary included.

    Raises
    ------
    MeshError
        Naming the first problem found: the array problems of
        :func:`check_arrays`, unreferenced vertices, zero-area faces,
        non-manifold edges, boundary edges (unless allowed), inconsistent
        orientation, non-manifold vertices.

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> validate_mesh(V, [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])  # a tetrahedron: no error
    >>> validate_mesh(V, [[0, 2, 1], [0, 1, 3], [0, 3, 2]], "open.obj")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    nmr_lite.mesh.checks.MeshError: open.obj: 3 boundary edges (first: [1, 2]); the mesh is not closed. ...
    >>> validate_mesh(V, [[0, 2, 1], [0, 1, 3], [0, 3, 2]], "open.obj", allow_boundary=True)  # no error
    """
    V, F = check_arrays(V, F, name)
    used = np.zeros(len(V), dtype=bool)
    used[F.ravel()] = True
    if not used.all():
        raise MeshError(f"{name}: {int((~used).sum())} unreferenced vertices (first: {int(np.flatnonzero(~used)[0])}); remove them before refining")
    extent = float(np.ptp(V, axis=0).max())
    U = (V - V.min(axis=0)) / (extent if extent > 0 else 1.0)  # the unit cube: no area over- or underflows
    a, b, c = U[F[:, 0]], U[F[:, 1]], U[F[:, 2]]
    double_area = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    degenerate = (double_area <= 1e-14) | (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])
    if degenerate.any():
        bad = int(np.flatnonzero(degenerate)[0])
        raise MeshError(f"{name}: {int(degenerate.sum())} zero-area faces (first: face {bad}, vertices {F[bad].tolist()})")
    E, counts = edge_face_incidence(F)
    if np.any(counts > 2):
        bad = E[np.flatnonzero(counts > 2)[0]].tolist()
        raise MeshError(f"{name}: {int((counts > 2).sum())} non-manifold edges shared by more than two faces (first: {bad}). {REPAIR_HINT}")
    if np.any(counts == 1) and not allow_boundary:
        bad = E[np.flatnonzero(counts == 1)[0]].tolist()
        raise MeshError(f"{name}: {int((counts == 1).sum())} boundary edges (first: {bad}); the mesh is not closed. {REPAIR_HINT}")
    directed = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    _, directed_counts = np.unique(directed, axis=0, return_counts=True)
    if np.any(directed_counts > 1):
        raise MeshError(f"{name}: inconsistent face orientation (an edge is traversed twice in the same direction); orient the faces consistently, e.g. with igl.bfs_orient")
    bad_vertices = non_manifold_vertices(F)
    if len(bad_vertices):
        raise MeshError(f"{name}: {len(bad_vertices)} non-manifold vertices whose faces form more than one fan (first: {int(bad_vertices[0])}). {REPAIR_HINT}")


def non_manifold_vertices(F):
    """Vertices whose incident faces form more than one fan.

    Assumes every edge is shared by at most two consistently oriented faces
    (boundaries allowed). Corner ``(f, k)`` at vertex ``F[f, k]`` is joined to
    the corner at the same vertex across the edge ``F[f, k] -> F[f, k+1]``,
    where a face lies across; a manifold vertex has all its corners in one
    connected component (a bowtie of two fans meeting at a boundary vertex has
    two). :func:`validate_mesh` calls it.

    Parameters
    ----------
    F : (nF, 3) int array

    Returns
    -------
    (m,) int64 array
        Indices of non-manifold vertices, sorted.

    Examples
    --------
    >>> tet = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]
    >>> other = [[0, 5, 4], [0, 4, 6], [0, 6, 5], [4, 5, 6]]  # a second tetrahedron, also at vertex 0
    >>> non_manifold_vertices(tet).tolist(), non_manifold_vertices(tet + other).tolist()
    ([], [0])
    >>> non_manifold_vertices([[0, 1, 2], [0, 3, 4]]).tolist()  # two triangles touching at vertex 0
    [0]
    """
    F = np.asarray(F, dtype=np.int64)
    n_faces = len(F)
    n = int(F.max()) + 1
    src = F.ravel()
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
    """Every boundary loop of a manifold mesh as its vertices in order.

    Each boundary vertex starts one boundary half-edge (no twin,
    :func:`nmr_lite.nmr.connectivity.half_edge_twins`), so "the boundary vertex after
    ``v``" is the end of that half-edge. A loop is walked from its smallest
    vertex along these successors until it closes, with the mesh on its left.
    The tests of meshes with boundary call it.

    Parameters
    ----------
    F : (nF, 3) int array

    Returns
    -------
    list of int64 arrays
        One per loop (none if closed), sorted by their smallest vertex, where each starts.

    Examples
    --------
    >>> [loop.tolist() for loop in boundary_loops([[0, 1, 2], [0, 2, 3]])]  # a square
    [[0, 1, 2, 3]]
    """
    src, dst, _ = half_edges(F)
    boundary = half_edge_twins(F) < 0
    after = dict(zip(src[boundary].tolist(), dst[boundary].tolist()))  # boundary vertex -> the next one
    loops, seen = [], set()
    for start in sorted(after):  # the first unseen vertex is the smallest of its loop
        if start in seen:
            continue
        loop = [start]
        while after[loop[-1]] != start:
            loop.append(after[loop[-1]])
        seen.update(loop)
        loops.append(np.array(loop, dtype=np.int64))
    return loops


def triangle_quality(P, faces):
    """Shape quality ``4 sqrt(3) area / (l0^2 + l1^2 + l2^2)``: 1 equilateral, 0 degenerate.

    :mod:`nmr_lite.data.ssp` refuses collapses that make bad triangles with it, and the tests check
    remeshed shapes with it.

    Parameters
    ----------
    P : (n, 2) or (n, 3) float array
        Positions (plane or space).
    faces : (m, 3) int array

    Returns
    -------
    (m,) float64 array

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

    In float64 by default, so the result does not depend on where the mesh
    sits or how big it is: a mesh at 1e6 or of size 1e-9 normalises to the
    same unit-cube coordinates as at the origin. ``authors=True`` does what the
    authors' code does instead (cast to float32 first, then subtract and
    divide in float32; ``docs/reference.md``): needed only to reproduce their
    released outputs bit for bit, and inaccurate far from the origin.

    :func:`nmr_lite.refine` and :func:`nmr_lite.data.batches.load_samples` call it.

    Parameters
    ----------
    V : (nV, 3) float array
    authors : bool

    Returns
    -------
    Vn : (nV, 3) float64 array (float32 with ``authors=True``)
        Normalised positions: the largest bounding-box extent becomes 1.
    offset : (3,) float64 array (float32 with ``authors=True``)
        The per-axis minimum that was subtracted.
    scale : float
        The divisor (a float32 value with ``authors=True``).
        The divisor.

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
    V = np.asarray(V).astype(np.float32 if authors else np.float64)
    offset = V.min(axis=0)
    Vn = V - offset
    scale = Vn.max()
    if not scale > 0:
        raise MeshError("the mesh has zero extent: all vertices coincide")
    return Vn / scale, offset, float(scale)


def denormalize(Vn, offset, scale):
    """Undo :func:`normalize_unit_cube`: map normalised positions back, in float64.

    :func:`nmr_lite.api.iter_refine` maps every level back with it.

    Parameters
    ----------
    Vn : (n, 3) float array
    offset : (3,) float array
    scale : float

    Returns
    -------
    (n, 3) float64 array
        ``Vn * scale + offset``.

    Examples
    --------
    >>> V = np.array([[1e6, 0, 0], [1e6 + 2, 1, 0], [1e6, 0, 1]])
    >>> bool((denormalize(*normalize_unit_cube(V)) == V).all())
    True
    """
    return np.asarray(Vn, dtype=np.float64) * float(scale) + np.asarray(offset, dtype=np.float64)
