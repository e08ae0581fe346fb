"""Mesh input: load, validate and normalise closed triangle meshes.

NMR (paper Sec. 4.1) needs closed, edge-manifold, consistently oriented triangle
meshes. Everything that reads a mesh from disk goes through :func:`load_mesh`,
which refuses anything else with one :class:`MeshError` naming the problem and
the file, before any geometry code sees the arrays.
"""

from pathlib import Path

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph
import trimesh

from nmr_lite.topology import edge_topology, half_edge_twins, next_half_edge

SUPPORTED_SUFFIXES = (".obj", ".ply", ".stl", ".off")

REPAIR_HINT = (
    "NMR needs a closed, edge-manifold mesh: repair it first, for example with "
    "fTetWild (Hu et al. 2020, the paper's Sec. 4.1) or ManifoldPlus"
)


class MeshError(ValueError):
    """A mesh that NMR cannot refine; the message names the problem and the source."""


def _raw_polygon_sizes(path):
    """Vertex counts of the faces as written in an OBJ or OFF file, or None.

    trimesh triangulates polygons on load without saying so; this reads just the
    face records so that :func:`load_mesh` can refuse non-triangle input.
    """
    suffix = path.suffix.lower()
    if suffix == ".obj":
        sizes = []
        with open(path, encoding="utf-8", errors="replace") as fh:
            for line in fh:
                if line.startswith("f ") or line.startswith("f\t"):
                    sizes.append(len(line.split()) - 1)
        return np.asarray(sizes, dtype=np.int64)
    if suffix == ".off":
        with open(path, encoding="utf-8", errors="replace") as fh:
            tokens = [ln.split("#")[0].split() for ln in fh]
        tokens = [t for t in tokens if t]
        if not tokens or not tokens[0][0].upper().endswith("OFF"):
            return None
        header = tokens[0][1:] if len(tokens[0]) > 1 else tokens[1]
        start = 1 if len(tokens[0]) > 1 else 2
        n_vertices, n_faces = int(header[0]), int(header[1])
        faces = tokens[start + n_vertices:start + n_vertices + n_faces]
        return np.asarray([int(t[0]) for t in faces], dtype=np.int64)
    return None


def load_mesh(path, validate=True):
    """Read a triangle mesh with trimesh, without trimesh's silent repairs.

    Parameters
    ----------
    path : str or Path
        An OBJ, PLY, STL or OFF file.
    validate : bool
        Run :func:`validate_mesh` (default). Turn off only for meshes you will
        repair yourself.

    Returns
    -------
    V : (nV, 3) float64 array
        Vertex positions, in file order.
    F : (nF, 3) int64 array
        Triangle indices into ``V``, in file order.

    Raises
    ------
    MeshError
        If the file is missing, unreadable, or fails validation.
    """
    path = Path(path)
    if not path.is_file():
        raise MeshError(f"{path}: no such file")
    if path.suffix.lower() not in SUPPORTED_SUFFIXES:
        raise MeshError(f"{path}: unsupported format {path.suffix!r}; use one of {', '.join(SUPPORTED_SUFFIXES)}")
    sizes = _raw_polygon_sizes(path)
    if sizes is not None and np.any(sizes != 3):
        bad = int(np.flatnonzero(sizes != 3)[0])
        raise MeshError(f"{path}: non-triangle faces (face {bad} has {sizes[bad]} vertices); NMR refines triangle meshes only")
    try:
        mesh = trimesh.load(path, process=False, maintain_order=True, force="mesh")
    except Exception as exc:  # trimesh raises many types; report them as one
        raise MeshError(f"{path}: could not be read as a mesh ({exc})") from exc
    if path.suffix.lower() == ".stl":
        # STL stores every triangle with its own corners: join coincident
        # positions, the one step the format itself needs
        mesh.merge_vertices()
    V = np.asarray(mesh.vertices, dtype=np.float64)
    F = np.asarray(mesh.faces, dtype=np.int64)
    if validate:
        validate_mesh(V, F, name=str(path))
    return V, F


def save_mesh(path, V, F):
    """Write ``(V, F)`` with trimesh, keeping the vertex and face order.

    Parameters
    ----------
    path : str or Path
        Output file; the suffix picks the format.
    V : (nV, 3) float array
    F : (nF, 3) int array
    """
    trimesh.Trimesh(np.asarray(V, dtype=np.float64), np.asarray(F), process=False).export(path)


def edge_face_incidence(F):
    """Undirected edges of a triangle soup and how many faces use each.

    Parameters
    ----------
    F : (nF, 3) int array

    Returns
    -------
    E : (nE, 2) int64 array
        Unique edges ``(a, b)`` with ``a < b``, sorted lexicographically
        (:func:`nmr_lite.topology.edge_topology`).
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
        or non-numeric arrays, NaN/inf coordinates, out-of-range indices.

    Examples
    --------
    >>> check_arrays(np.zeros((3, 3)), [[0, 1, 3]], "tri")
    Traceback (most recent call last):
    ...
    nmr_lite.mesh.MeshError: tri: face 0 has vertex index out of range 0..2: [0, 1, 3]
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
    if not np.issubdtype(V.dtype, np.number):
        raise MeshError(f"{name}: vertex coordinates must be numbers, got {V.dtype}")
    if not np.all(np.isfinite(V)):
        bad = int(np.flatnonzero(~np.isfinite(V).all(axis=1))[0])
        raise MeshError(f"{name}: NaN or infinite coordinates (vertex {bad} is {V[bad].tolist()})")
    if F.min() < 0 or F.max() >= len(V):
        bad = int(np.flatnonzero((F < 0).any(axis=1) | (F >= len(V)).any(axis=1))[0])
        raise MeshError(f"{name}: face {bad} has vertex index out of range 0..{len(V) - 1}: {F[bad].tolist()}")
    return V.astype(np.float64), F.astype(np.int64)


def validate_mesh(V, F, name="<array>"):
    """Check that ``(V, F)`` is a closed, manifold, oriented triangle mesh.

    Taught in notebook 01.

    Parameters
    ----------
    V : (nV, 3) float array
    F : (nF, 3) int array
    name : str
        Where the mesh came from (a file name), used in error messages.

    Raises
    ------
    MeshError
        Naming the first problem found: the array problems of
        :func:`check_arrays`, unreferenced vertices, zero-area faces,
        non-manifold edges, boundary edges, inconsistent orientation,
        non-manifold vertices.

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> validate_mesh(V, [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])  # a tetrahedron: no error
    >>> validate_mesh(V, [[0, 2, 1], [0, 1, 3], [0, 3, 2]], "open.obj")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    nmr_lite.mesh.MeshError: open.obj: 3 boundary edges (first: [1, 2]); the mesh is not closed. ...
    """
    V, F = check_arrays(V, F, name)
    used = np.zeros(len(V), dtype=bool)
    used[F.ravel()] = True
    if not used.all():
        raise MeshError(f"{name}: {int((~used).sum())} unreferenced vertices (first: {int(np.flatnonzero(~used)[0])}); remove them before refining")
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    double_area = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    extent = float(np.ptp(V, axis=0).max())
    degenerate = (double_area <= 1e-14 * extent**2) | (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])
    if degenerate.any():
        bad = int(np.flatnonzero(degenerate)[0])
        raise MeshError(f"{name}: {int(degenerate.sum())} zero-area faces (first: face {bad}, vertices {F[bad].tolist()})")
    E, counts = edge_face_incidence(F)
    if np.any(counts > 2):
        bad = E[np.flatnonzero(counts > 2)[0]].tolist()
        raise MeshError(f"{name}: {int((counts > 2).sum())} non-manifold edges shared by more than two faces (first: {bad}). {REPAIR_HINT}")
    if np.any(counts == 1):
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

    Assumes every edge is shared by exactly two consistently oriented faces.
    Corner ``(f, k)`` at vertex ``F[f, k]`` is joined to the corner at the same
    vertex across the edge ``F[f, k] -> F[f, k+1]``; a manifold vertex has all
    its corners in one connected component.

    Parameters
    ----------
    F : (nF, 3) int array

    Returns
    -------
    (m,) int64 array
        Indices of non-manifold vertices, sorted.
    """
    F = np.asarray(F, dtype=np.int64)
    n_faces = len(F)
    n = int(F.max()) + 1
    src = F.ravel()
    corner = np.arange(3 * n_faces)
    # the corner at dst of the half-edge (src, dst): the next corner in the same face
    next_corner = next_half_edge(corner)
    twin = half_edge_twins(F)
    # corner (f, k) at v and corner next_corner(twin) sit at the same vertex across an edge
    graph = scipy.sparse.coo_matrix((np.ones(3 * n_faces), (corner, next_corner[twin])), shape=(3 * n_faces,) * 2)
    n_comp, labels = scipy.sparse.csgraph.connected_components(graph, directed=False)
    fans = np.unique(np.stack([src, labels], axis=1), axis=0)[:, 0]
    counts = np.bincount(fans, minlength=n)
    return np.flatnonzero(counts > 1)


def normalize_unit_cube(V):
    """Move a mesh into the unit cube exactly as the authors' code does.

    Cast to float32 first, subtract the per-axis minimum, divide by the largest
    coordinate of the result, all in float32 (GUIDE Sec. 2): the largest
    bounding-box extent becomes 1.

    Parameters
    ----------
    V : (nV, 3) float array

    Returns
    -------
    Vn : (nV, 3) float32 array
        Normalised positions.
    offset : (3,) float32 array
        The per-axis minimum that was subtracted.
    scale : float32
        The divisor.
    """
    V = np.asarray(V).astype(np.float32)
    offset = V.min(axis=0)
    Vn = V - offset
    scale = Vn.max()
    if not scale > 0:
        raise MeshError("the mesh has zero extent: all vertices coincide")
    return Vn / scale, offset, scale


def denormalize(Vn, offset, scale):
    """Undo :func:`normalize_unit_cube`: map normalised positions back.

    Parameters
    ----------
    Vn : (n, 3) float array
    offset : (3,) float array
    scale : float

    Returns
    -------
    (n, 3) float64 array
    """
    return np.asarray(Vn, dtype=np.float64) * float(scale) + np.asarray(offset, dtype=np.float64)
