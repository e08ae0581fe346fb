"""Mesh files: strict reading, exact writing, and output names checked before any work.

:func:`load_mesh` reads OBJ (parsed here, strictly), PLY, OFF and STL (with
trimesh, without its silent repairs) and validates what it read with
:func:`nmr_lite.mesh.checks.validate_mesh`: closed and open meshes are read, anything
non-manifold or degenerate is refused with one :class:`~nmr_lite.mesh.checks.MeshError`
naming the problem and the file. :func:`save_mesh` writes every float64 digit
(STL excepted) through :func:`nmr_lite.mesh.files.atomic_write`, which every
file the package writes goes through. :func:`check_output_path` refuses,
before any work, a mesh output that cannot be written.
"""

import os
from pathlib import Path

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph
import trimesh
from scipy.spatial import cKDTree

from nmr_lite.arguments import check_bool, check_path
from nmr_lite.mesh.checks import MeshError, check_arrays, validate_mesh
from nmr_lite.mesh.files import atomic_write

SUPPORTED_SUFFIXES = (".obj", ".ply", ".stl", ".off")


def _read_obj(path):
    """Positions and triangles of an OBJ file, read strictly (``v`` and ``f`` records only).

    trimesh's OBJ reader repairs silently (index 0 read as vertex 1, texture
    seams split into separate vertices), so OBJ is parsed here: a UTF-8
    byte-order mark is skipped, ``#`` comments are dropped, ``f`` corners may carry ``/vt/vn`` (the position index is
    used), negative indices count back from the last vertex (OBJ's relative
    indices), and anything else wrong is an error naming the line.
    """
    V, F = [], []
    with open(path, encoding="utf-8-sig", errors="replace") as fh:  # a byte-order mark is not part of a record
        for number, line in enumerate(fh, 1):
            tokens = line.split("#", 1)[0].split()
            if not tokens:
                continue
            if tokens[0] == "v":
                try:
                    x, y, z = map(float, tokens[1:4])  # fewer than three numbers fails to unpack
                except ValueError:
                    raise MeshError(f"{path}:{number}: a vertex needs 3 numbers: {line.strip()!r}") from None
                V.append([x, y, z])
            elif tokens[0] == "f":
                corners = []
                for t in tokens[1:]:
                    try:
                        index = int(t.split("/", 1)[0])
                    except ValueError:
                        raise MeshError(f"{path}:{number}: face corner {t!r} is not an integer index") from None
                    if index == 0:
                        raise MeshError(f"{path}:{number}: face index 0; OBJ indices start at 1")
                    if abs(index) >= 2 ** 62:  # past any vertex count, and past what an int64 array holds
                        raise MeshError(f"{path}:{number}: face index {index} is out of range")
                    corners.append(index - 1 if index > 0 else len(V) + index)
                if len(corners) != 3:
                    raise MeshError(f"{path}:{number}: non-triangle face ({len(corners)} corners); "
                                    "NMR refines triangle meshes only")
                F.append(corners)
    return np.asarray(V, dtype=np.float64).reshape(-1, 3), np.asarray(F, dtype=np.int64).reshape(-1, 3)


def _declared_counts(path):
    """The vertex and face counts a PLY or OFF header declares, or None; trimesh triangulates polygons without saying so."""
    with open(path, "rb") as fh:
        head = fh.read(65536).decode("latin-1")
    if path.suffix.lower() == ".ply":
        counts = {}
        for line in head.splitlines():
            parts = line.split()
            if len(parts) == 3 and parts[0] == "element" and parts[1] in ("vertex", "face") and parts[2].isdigit():
                counts[parts[1]] = int(parts[2])
            if line.strip() == "end_header":
                break
        return (counts["vertex"], counts["face"]) if len(counts) == 2 else None
    tokens = [t for line in head.splitlines() for t in line.split("#", 1)[0].split()]
    if len(tokens) >= 3 and tokens[0].upper().endswith("OFF") and tokens[1].isdigit() and tokens[2].isdigit():
        return int(tokens[1]), int(tokens[2])
    return None


STL_MERGE_TOLERANCE = 1e-8
"""STL corners closer than this times the mesh's largest extent are one vertex (STL stores no shared vertices):
at a unit extent, trimesh's fixed grid of 1e-8, and below float32's resolution at that size."""


def merge_stl_vertices(V, F):
    """Join the corners of an STL's triangles that lie within :data:`STL_MERGE_TOLERANCE` of the extent.

    STL stores every triangle with its own three corners; the shared vertices
    must be found again. The tolerance is relative to the mesh's size, so a
    mesh of extent 1e-9 merges as one of extent 1e9 (a fixed grid, as
    trimesh's, merges every corner of a tiny mesh into a few). Corners closer
    than the tolerance, directly or through a chain, are one vertex, placed
    at the first of them; vertices are numbered in the order they first
    appear. :func:`load_mesh` calls it.

    Parameters
    ----------
    V : (nV, 3) float64 array
        The corners as read.
    F : (nF, 3) int array

    Returns
    -------
    V : (mV, 3) float64 array
    F : (nF, 3) int64 array

    Examples
    --------
    >>> V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]) * 1e-9
    >>> Vm, Fm = merge_stl_vertices(V, [[0, 1, 2], [3, 5, 4]])  # two triangles of a tiny square
    >>> len(Vm), Fm.tolist()
    (4, [[0, 1, 2], [1, 3, 2]])
    """
    V, F = np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64)
    if len(V) == 0:
        return V, F
    pairs = cKDTree(V).query_pairs(STL_MERGE_TOLERANCE * float(np.ptp(V, axis=0).max()), output_type="ndarray")
    graph = scipy.sparse.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(V),) * 2)
    labels = scipy.sparse.csgraph.connected_components(graph, directed=False)[1]
    _, first, inverse = np.unique(labels, return_index=True, return_inverse=True)
    rank = np.empty(len(first), dtype=np.int64)
    rank[np.argsort(first)] = np.arange(len(first))  # number the vertices in the order they first appear
    return V[np.sort(first)], rank[inverse][F]


def load_mesh(path, validate=True):
    """Read a triangle mesh without silent repairs.

    OBJ is parsed strictly here (``#`` comments and ``/vt/vn`` corners are
    read, index 0 and polygons refused); PLY, OFF and STL are read with
    trimesh, without its processing, and refused if trimesh had to
    triangulate polygons or read fewer vertices or faces than the header
    declares (a truncated file). STL's corners are joined into vertices
    relative to the mesh's size (:func:`merge_stl_vertices`).

    Parameters
    ----------
    path : str or Path
        An OBJ, PLY, STL or OFF file.
    validate : bool
        Run :func:`~nmr_lite.mesh.checks.validate_mesh` with boundaries allowed
        (default): closed and open meshes are read, non-manifold and degenerate
        ones refused. Whether a mesh with boundary can be refined is decided by
        the method that refines it (:func:`nmr_lite.refine`). Turn off only for
        meshes you will repair yourself.

    Returns
    -------
    V : (nV, 3) float64 array
        Vertex positions, in file order.
    F : (nF, 3) int64 array
        Triangle indices into ``V``, in file order.

    Raises
    ------
    MeshError
        If the file is missing or a folder, unreadable or truncated, holds
        polygons or bad indices, or fails validation.

    Examples
    --------
    >>> import tempfile
    >>> path = Path(tempfile.mkdtemp()) / "quad.obj"
    >>> _ = path.write_text("v 0 0 0\\nv 1 0 0\\nv 1 1 0\\nv 0 1 0\\nf 1 2 3 4\\n")
    >>> load_mesh(path)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    nmr_lite.mesh.checks.MeshError: ...quad.obj:5: non-triangle face (4 corners); NMR refines triangle meshes only
    """
    path = check_path("path", path)
    if path.is_dir():
        raise MeshError(f"{path}: is a folder, not a mesh file")
    if not path.is_file():
        raise MeshError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix not in SUPPORTED_SUFFIXES:
        raise MeshError(f"{path}: unsupported format {path.suffix!r}; use one of {', '.join(SUPPORTED_SUFFIXES)}")
    if suffix == ".obj":
        V, F = _read_obj(path)
    else:
        try:
            mesh = trimesh.load(path, process=False, maintain_order=True, force="mesh")
        except Exception as exc:  # trimesh raises many types; report them as one
            raise MeshError(f"{path}: could not be read as a mesh ({exc})") from exc
        V = np.asarray(mesh.vertices, dtype=np.float64).reshape(-1, 3)
        F = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3)
        if suffix == ".stl":  # every triangle has its own corners: joining them is the one step the format needs
            V, F = merge_stl_vertices(V, F)
        declared = _declared_counts(path) if suffix in (".ply", ".off") else None
        if declared is not None and (declared[0] > len(V) or declared[1] > len(F)):
            raise MeshError(f"{path}: truncated or corrupt: {declared[0]} vertices and {declared[1]} faces declared, "
                            f"{len(V)} and {len(F)} read")
        if declared is not None and declared[1] != len(F):  # more triangles than faces: polygons were split
            raise MeshError(f"{path}: non-triangle faces ({declared[1]} faces declared, {len(F)} triangles after "
                            "triangulation); NMR refines triangle meshes only")
    if validate:
        validate_mesh(V, F, name=str(path), allow_boundary=True)
    return V, F


STL_NOTE = "STL stores float32 coordinates (about 7 significant digits); use OBJ, PLY or OFF to keep float64"
"""Why STL output is the one format that does not keep a result exactly."""


def check_output_path(path, inputs=()):
    """Check, before any work, that a mesh can be written to ``path``.

    Nothing is written. :func:`save_mesh` and ``nmr-lite refine`` call it.

    Parameters
    ----------
    path : str or Path
        The output file; its suffix must be one of :data:`SUPPORTED_SUFFIXES`.
    inputs : sequence of str or Path
        Files the run reads: writing over one of them is refused.

    Returns
    -------
    Path
        ``path`` as a :class:`~pathlib.Path`.

    Raises
    ------
    MeshError
        For a folder (``out/``), a missing or unsupported suffix, an output
        that is one of the inputs, or a folder that cannot be written.

    Examples
    --------
    >>> check_output_path("out.xyz")
    Traceback (most recent call last):
    ...
    nmr_lite.mesh.checks.MeshError: out.xyz: unsupported output format '.xyz'; use one of .obj, .ply, .stl, .off
    """
    path, given = check_path("path", path), os.fspath(path)  # given: as typed, a trailing "/" kept
    if path.is_dir() or given.endswith(("/", os.sep)):
        raise MeshError(f"{given}: is a folder; give a file name, e.g. {path / 'mesh.obj'}")
    if path.suffix.lower() not in SUPPORTED_SUFFIXES:
        raise MeshError(f"{path}: unsupported output format {path.suffix!r}; use one of {', '.join(SUPPORTED_SUFFIXES)}"
                        if path.suffix else f"{path}: no file suffix; give a name ending in one of "
                        f"{', '.join(SUPPORTED_SUFFIXES)}, e.g. {path.name}.obj")
    if any(path.resolve() == Path(other).resolve() for other in inputs):
        raise MeshError(f"{path}: is also the input; write the result to another file")
    folder = path.resolve().parent
    while not folder.exists():
        folder = folder.parent
    if not folder.is_dir() or not os.access(folder, os.W_OK):
        raise MeshError(f"{path}: cannot write in {folder}")
    return path


def _mesh_bytes(suffix, V, F):
    """The file contents of ``(V, F)`` in a format; float64 kept exactly except in STL."""
    if suffix == ".obj":
        lines = ["# nmr_lite"] + [f"v {x!r} {y!r} {z!r}" for x, y, z in V.tolist()]
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in F.tolist()]
        return ("\n".join(lines) + "\n").encode()
    if suffix == ".off":
        lines = ["OFF", f"{len(V)} {len(F)} 0"] + [f"{x!r} {y!r} {z!r}" for x, y, z in V.tolist()]
        lines += [f"3 {a} {b} {c}" for a, b, c in F.tolist()]
        return ("\n".join(lines) + "\n").encode()
    if suffix == ".ply":  # binary PLY with double coordinates (trimesh's exporter writes float32)
        header = (f"ply\nformat binary_little_endian 1.0\ncomment nmr_lite\nelement vertex {len(V)}\n"
                  "property double x\nproperty double y\nproperty double z\n"
                  f"element face {len(F)}\nproperty list uchar int vertex_indices\nend_header\n")
        faces = np.zeros(len(F), dtype=[("n", "u1"), ("v", "<i4", (3,))])
        faces["n"], faces["v"] = 3, F
        return header.encode() + V.astype("<f8").tobytes() + faces.tobytes()
    return trimesh.Trimesh(V, F, process=False).export(file_type="stl")


def save_mesh(path, V, F, overwrite=True):
    """Write ``(V, F)`` atomically, keeping the vertex and face order and float64 precision.

    OBJ and OFF are written as text with every float64 digit (``repr``), PLY as
    binary with double coordinates: all three read back bit for bit. STL can
    only hold float32 (:data:`STL_NOTE`). The arrays are checked as
    :func:`load_mesh` checks what it reads (:func:`nmr_lite.mesh.checks.check_arrays`:
    real coordinates, integer faces, no index out of range or negative), so
    that every file written reads back. The bytes are written by
    :func:`~nmr_lite.mesh.files.atomic_write`: an interruption leaves either the old file or the
    new one, never a partial one.

    ``nmr-lite refine`` and :func:`nmr_lite.data.datasets.make_data_small` write
    their meshes with it.

    Parameters
    ----------
    path : str or Path
        Output file; the suffix picks the format. Its folder is created.
    V : (nV, 3) float array
    F : (nF, 3) int array
    overwrite : bool
        Replace a file already at ``path`` (default). With False the name is
        claimed by exclusive creation: if a file is there, or another writer
        creates one meanwhile, nothing is written and
        :class:`~nmr_lite.mesh.files.WriteError` says so (``nmr-lite refine`` without ``--overwrite``).

    Raises
    ------
    MeshError
        For an unsupported suffix, non-finite coordinates or arrays that are
        not a triangle mesh (nothing is written).
    WriteError
        If the file cannot be written (naming it and the system's reason), or
        exists and ``overwrite`` is False.

    Examples
    --------
    >>> import tempfile
    >>> V = np.array([[1e-30, 0, 0], [0, 1e30, 0], [0, 0, 1 / 3]])
    >>> path = Path(tempfile.mkdtemp()) / "tri.obj"
    >>> save_mesh(path, V, [[0, 1, 2]])
    >>> bool((load_mesh(path, validate=False)[0] == V).all())
    True
    >>> save_mesh(path, V, [[0, 1, 3]])  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    nmr_lite.mesh.checks.MeshError: ...tri.obj: face 0 has vertex index out of range 0..2: [0, 1, 3]
    """
    path = check_output_path(path)
    overwrite = check_bool("overwrite", overwrite)
    V = np.asarray(V)
    if V.ndim == 2 and np.issubdtype(V.dtype, np.number) and not np.isfinite(V).all():
        raise MeshError(f"{path}: refusing to write {int((~np.isfinite(V).all(axis=1)).sum())} non-finite vertices")
    V, F = check_arrays(V, F, str(path))
    atomic_write(path, _mesh_bytes(path.suffix.lower(), V, F), overwrite)
