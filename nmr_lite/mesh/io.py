"""Mesh files: strict reading, exact writing, and output names checked before any work.

:func:`load_mesh` reads OBJ and OFF (parsed here, strictly), PLY and STL (with
trimesh, without its silent repairs), fans polygons into triangles with a
:class:`~nmr_lite.mesh.checks.Note`, and validates what it read with
:func:`nmr_lite.mesh.checks.validate_mesh`: closed and open meshes are read, anything
non-manifold or degenerate is refused with one :class:`~nmr_lite.mesh.checks.MeshError`
naming the problem and the file. :func:`save_mesh` writes every float64 digit
(STL excepted) through :func:`nmr_lite.mesh.files.atomic_write`, which every
file the package writes goes through. :func:`check_output_path` refuses,
before any work, a mesh output that cannot be written.
"""

import os
import warnings
from pathlib import Path

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph
import trimesh
from scipy.spatial import cKDTree

from nmr_lite.arguments import check_bool, check_path
from nmr_lite.mesh.checks import MeshError, Note, check_arrays, validate_mesh
from nmr_lite.mesh.files import NAME_MAX, atomic_write

SUPPORTED_SUFFIXES = (".obj", ".ply", ".stl", ".off")


def _fan(polygons, path, triangulate, where=lambda i: f"face {i}"):
    """Triangles (nT, 3) int64 of ``polygons`` (corner-index sequences, in file order), and a note or None.

    Each polygon of ``k > 3`` corners becomes the fan of ``k - 2`` triangles from its first corner, in place;
    without ``triangulate`` it is refused, and so is a face of fewer than three corners. ``where(i)`` names
    face ``i`` in a message (an OBJ line, say).
    """
    try:
        uniform = np.asarray(polygons, dtype=np.int64)  # every face with as many corners: one array, no loop
    except OverflowError:
        raise MeshError(f"{path}: a face index is out of range") from None
    except ValueError:
        uniform = None
    if uniform is not None and uniform.ndim == 2:
        sizes = np.full(len(uniform), uniform.shape[1])
    else:
        sizes = np.fromiter((len(p) for p in polygons), dtype=np.int64, count=len(polygons))
    small = np.flatnonzero(sizes < 3)
    if len(small):
        raise MeshError(f"{path}:{where(int(small[0]))}: a face needs 3 corners, got {int(sizes[small[0]])}")
    split = np.flatnonzero(sizes > 3)
    if len(split) and not triangulate:
        raise MeshError(f"{path}:{where(int(split[0]))}: non-triangle face ({int(sizes[split[0]])} corners); "
                        "NMR refines triangle meshes only")
    if not len(split):
        return (uniform if uniform is not None else np.empty((0, 3), dtype=np.int64)).reshape(-1, 3), None
    note = (f"{len(split)} of {len(polygons)} faces had more than 3 corners: fanned into "
            f"{int(sizes[split].sum() - 2 * len(split))} triangles")
    if uniform is not None and uniform.ndim == 2:
        k = uniform.shape[1]
        return np.stack([uniform[:, [0, j, j + 1]] for j in range(1, k - 1)], axis=1).reshape(-1, 3), note
    F = [(p[0], p[j], p[j + 1]) for p in polygons for j in range(1, len(p) - 1)]
    try:
        return np.asarray(F, dtype=np.int64).reshape(-1, 3), note
    except OverflowError:
        raise MeshError(f"{path}: a face index is out of range") from None


def _read_obj(path, triangulate):
    """Positions, triangles, the polygons' note and the attributes not read of an OBJ file, read strictly.

    trimesh's OBJ reader repairs silently (index 0 read as vertex 1, texture
    seams split into separate vertices), so OBJ is parsed here: a UTF-8
    byte-order mark is skipped, ``#`` comments are dropped, ``f`` corners may carry ``/vt/vn`` (the position index is
    used), negative indices count back from the last vertex (OBJ's relative
    indices), and anything else wrong is an error naming the line.
    """
    V, faces, lines, dropped = [], [], [], set()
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
                if len(tokens) > 4:
                    dropped.add("vertex colours")
            elif tokens[0] in OBJ_ATTRIBUTES:
                dropped.add(OBJ_ATTRIBUTES[tokens[0]])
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
                faces.append(corners)
                lines.append(number)
    F, note = _fan(faces, path, triangulate, where=lambda i: lines[i])
    return np.asarray(V, dtype=np.float64).reshape(-1, 3), F, note, sorted(dropped)


OBJ_ATTRIBUTES = {"vt": "texture coordinates", "vn": "normals"}
"""OBJ records of per-vertex attributes the package does not carry to its output, and what they hold."""


def _read_off(path, triangulate):
    """Positions, triangles, the polygons' note and the attributes not read of an ASCII OFF file, read strictly.

    trimesh's OFF reader takes what it can (extra lines ignored, a pentagon among triangles misread), so OFF
    is parsed here: the header (``OFF`` with the prefixes ``ST``, ``C``, ``N`` of texture coordinates,
    colours and normals), the counts, one vertex a line, one face a line (its corner count first); ``#``
    comments are dropped. Fewer or more lines than declared are refused, naming both counts.
    """
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError:
        raise MeshError(f"{path}: not a text OFF file (binary OFF and compressed files are not read)") from None
    rows = [line.split("#", 1)[0].split() for line in text.splitlines()]
    rows = [r for r in rows if r]
    keyword = rows[0][0] if rows else ""
    prefix = keyword[:-3] if keyword.endswith("OFF") else None
    if prefix is None or prefix.replace("ST", "", 1).replace("C", "", 1).replace("N", "", 1):
        raise MeshError(f"{path}: not an OFF file (the first word is {keyword[:20]!r}, not OFF)")
    counts = rows[0][1:] or (rows[1] if len(rows) > 1 else [])
    body = rows[1:] if len(rows[0]) > 1 else rows[2:]
    if len(counts) not in (2, 3) or not all(c.isdigit() for c in counts):  # the edge count, if given, is read too
        raise MeshError(f"{path}: the OFF header needs the vertex and face counts (and at most the edge count), "
                        f"got {' '.join(counts)[:40]!r}")
    n_vertices, n_faces = int(counts[0]), int(counts[1])
    if len(body) < n_vertices + n_faces:
        raise MeshError(f"{path}: truncated: the header declares {n_vertices} vertices and {n_faces} faces, the file "
                        f"holds {len(body)} of their {n_vertices + n_faces} records")
    if len(body) > n_vertices + n_faces:
        raise MeshError(f"{path}: holds more than its header declares ({n_vertices} vertices and {n_faces} faces): "
                        f"{len(body)} records")
    numbers = 3 + 2 * ("ST" in prefix) + 3 * ("N" in prefix) + 3 * ("C" in prefix)
    allowed = (numbers, numbers + 1) if "C" in prefix else (numbers,)  # a colour is RGB or RGBA
    wrong = next((i for i, r in enumerate(body[:n_vertices]) if len(r) not in allowed), None)
    if wrong is not None:
        raise MeshError(f"{path}: vertex {wrong} (0-based) has {len(body[wrong])} numbers; {keyword} vertices have "
                        f"{' or '.join(map(str, allowed))}")
    try:
        V = np.array([r[:3] for r in body[:n_vertices]], dtype=np.float64).reshape(-1, 3)
        try:  # every face a triangle without colour, as most files: one array, no loop
            block = np.array(body[n_vertices:], dtype=np.int64).reshape(n_faces, -1)
        except ValueError:
            block = None
        triangles = block is not None and block.shape[1] == 4 and bool((block[:, 0] == 3).all())
        if not triangles:
            corners = [int(r[0]) for r in body[n_vertices:]]
            faces = [[int(c) for c in r[1:1 + k]] for r, k in zip(body[n_vertices:], corners)]
    except (ValueError, OverflowError):
        raise MeshError(f"{path}: a vertex needs 3 numbers, a face its corner count and as many indices") from None
    dropped = [name for letter, name in (("ST", "texture coordinates"), ("C", "vertex colours"), ("N", "normals"))
               if letter in prefix]
    if triangles:
        F, note = _fan(block[:, 1:], path, triangulate)
        return V, F, note, dropped
    short = [i for i, k in enumerate(corners) if len(faces[i]) != k]
    if short:
        raise MeshError(f"{path}: face {short[0]} declares {corners[short[0]]} corners and has "
                        f"{len(faces[short[0]])} indices")
    if any(len(r) > 1 + k for r, k in zip(body[n_vertices:], corners)):
        dropped.append("face colours")
    F, note = _fan(faces, path, triangulate)
    return V, F, note, dropped


def _counts(elements):
    """``{"vertex": 8, "face": 12}`` as ``"vertex 8, face 12"``, for messages."""
    return ", ".join(f"{name} {count:,}" for name, count in elements.items())


PLY_POSITIONS = ("x", "y", "z")
PLY_FACE_LISTS = ("vertex_indices", "vertex_index")


PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2", "ushort": "u2",
             "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4", "float": "f4",
             "float32": "f4", "double": "f8", "float64": "f8"}
"""PLY's scalar types as numpy type codes (without the byte order)."""

PLY_FORMATS = ("ascii", "binary_little_endian", "binary_big_endian")
"""The encodings a PLY ``format`` line may name (version 1.0, the only one)."""


def _ply_header(path, header):
    """The elements of a PLY header: ``[(name, count, [(property, type code or (count code, index code))])]``.

    Type codes carry the byte order of a binary file. The header is read as the PLY format defines it: one
    ``format`` line of a known encoding and version 1.0, elements of distinct names and counts of 0 or more,
    properties of known types and distinct names, list counts and face indices of integer types, and a
    vertex element with x, y and z. Raises :class:`MeshError` for anything else, naming the line or the name.
    """
    lines = [line.strip() for line in header.splitlines()[1:] if line.strip()]
    formats = [line.split() for line in lines if line.startswith("format")]
    if len(formats) != 1 or len(formats[0]) != 3 or formats[0][1] not in PLY_FORMATS or formats[0][2] != "1.0":
        raise MeshError(f"{path}: a PLY header needs one 'format ascii|binary_little_endian|binary_big_endian 1.0' "
                        f"line, got {[' '.join(f) for f in formats]}"[:200])
    order = "<" if formats[0][1] == "binary_little_endian" else ">"
    integer = {name for name, code in PLY_TYPES.items() if code[0] in "iu"}
    elements = []
    for line in lines:
        words = line.split()
        if words[0] in ("comment", "obj_info", "format"):
            continue
        if words[0] == "element" and len(words) == 3 and words[2].isdigit():
            elements.append((words[1], int(words[2]), []))
        elif elements and words[:2] == ["property", "list"] and len(words) == 5 and words[2] in integer \
                and words[3] in (integer if words[4] in PLY_FACE_LISTS else PLY_TYPES):
            elements[-1][2].append((words[4], (order + PLY_TYPES[words[2]], order + PLY_TYPES[words[3]])))
        elif elements and words[0] == "property" and len(words) == 3 and words[1] in PLY_TYPES:
            elements[-1][2].append((words[2], order + PLY_TYPES[words[1]]))
        else:
            raise MeshError(f"{path}: PLY header line {line[:60]!r} cannot be read")
    named = [("element", [e for e, _, _ in elements])]
    named += [(f"property of element {e!r}", [p for p, _ in properties]) for e, _, properties in elements]
    for what, names in named:  # a second x, or a second vertex element: which one would be read?
        repeated = sorted({name for name in names if names.count(name) > 1})
        if repeated:
            raise MeshError(f"{path}: the PLY header declares the {what} {repeated[0][:40]!r} twice")
    vertex = next((properties for name, _, properties in elements if name == "vertex"), None)
    if vertex is None or not set(PLY_POSITIONS) <= {p for p, _ in vertex}:
        raise MeshError(f"{path}: the PLY header declares no vertex element with x, y and z")
    face = next((properties for name, _, properties in elements if name == "face"), [])
    if face and not any(p in PLY_FACE_LISTS for p, _ in face):
        raise MeshError(f"{path}: the PLY header's face element has no {' or '.join(PLY_FACE_LISTS)} list")
    return elements


def _binary_ply_polygons(path, elements, start):
    """Positions and face lists of a binary PLY whose faces have different corner counts, in file order.

    ``elements`` as :func:`_ply_header` gives them; the data begin at byte ``start``. Every element but
    ``face`` must have fixed-size records; the file's size must be exactly what the header and the face
    lists make. Raises :class:`MeshError` otherwise.
    """
    data, offset, V, faces = np.memmap(path, dtype=np.uint8, mode="r"), start, None, None
    wrong = MeshError(f"{path}: {len(data):,} bytes, not what its header declares "
                      f"({_counts({name: count for name, count, _ in elements})}): truncated or extended")
    for name, count, properties in elements:
        if name == "face":
            faces, column = [], next(i for i, (p, _) in enumerate(properties) if p in PLY_FACE_LISTS)
            for _ in range(count):
                for i, (_, code) in enumerate(properties):
                    size = np.dtype(code if isinstance(code, str) else code[0]).itemsize
                    if offset + size > len(data):
                        raise wrong
                    if isinstance(code, str):
                        offset += size
                        continue
                    n = int(np.frombuffer(data[offset:offset + size], dtype=code[0])[0])
                    end = offset + size + n * np.dtype(code[1]).itemsize
                    if n < 0 or end > len(data):
                        raise wrong
                    if i == column:
                        faces.append(np.frombuffer(data[offset + size:end], dtype=code[1]).tolist())
                    offset = end
            continue
        if any(not isinstance(code, str) for _, code in properties):
            raise MeshError(f"{path}: element {name!r} has lists of different lengths; only faces may")
        record = np.dtype(properties)
        if offset + count * record.itemsize > len(data):
            raise wrong
        if name == "vertex":
            rows = np.frombuffer(data[offset:offset + count * record.itemsize], dtype=record)
            V = np.stack([rows[c] for c in PLY_POSITIONS], axis=1).astype(np.float64) if len(rows) == count else None
        offset += count * record.itemsize
    if offset != len(data) or V is None or faces is None:
        raise wrong
    return V, faces


def _read_ply(path, triangulate):
    """Positions, triangles, the polygons' note and the attributes not read of a PLY file (ASCII or binary).

    trimesh parses the format; the counts the header declares are checked against the data in both
    directions (trimesh reads what is declared and ignores what follows), and polygons are fanned in file
    order (trimesh would regroup them by size).
    """
    with open(path, "rb") as fh:
        head = fh.read(65536)
    end = head.find(b"end_header")
    if not head.startswith(b"ply") or end < 0:
        raise MeshError(f"{path}: not a PLY file (no 'ply' first line or no end_header in its first 64 KiB)")
    elements = _ply_header(path, head[:end].decode("latin-1"))
    declared = {name: count for name, count, _ in elements}
    unread = {name: [p for p, _ in properties if p not in PLY_POSITIONS + PLY_FACE_LISTS]
              for name, _, properties in elements if name in ("vertex", "face")}
    dropped = [f"{name} properties {', '.join(names)}" for name, names in unread.items() if names]
    size = path.stat().st_size
    if sum(declared.values()) > size:  # every record takes a byte at least: refused before any allocation
        raise MeshError(f"{path}: truncated: the header declares {sum(declared.values()):,} records in "
                        f"{size:,} bytes")
    try:
        with warnings.catch_warnings():  # trimesh warns of a NaN it casts; check_arrays names it in refine
            warnings.simplefilter("ignore", RuntimeWarning)
            mesh = trimesh.load(path, process=False, maintain_order=True, force="mesh")
    except Exception as exc:  # trimesh raises many types; report them as one
        if "unexpected length" not in str(exc):
            raise MeshError(f"{path}: could not be read as a mesh ({exc})") from exc
        # trimesh sizes a binary file from its first face: faces of mixed lengths read here, or the size is wrong
        V, faces = _binary_ply_polygons(path, elements, end + len("end_header\n"))
        F, note = _fan(faces, path, triangulate)
        return V, F, note, dropped
    raw = mesh.metadata.get("_ply_raw", {})
    read = {name: len(next(iter(e["data"].values())) if isinstance(e["data"], dict) else e["data"])
            for name, e in raw.items()}
    if read != declared:
        raise MeshError(f"{path}: truncated: the header declares {_counts(declared)}; read {_counts(read)}")
    if b"ascii" in head[:end]:  # trimesh checks a binary file's length, and reads an ASCII one only as declared
        records = sum(1 for line in path.read_bytes()[end:].splitlines()[1:] if line.strip())
        if records > sum(declared.values()):
            raise MeshError(f"{path}: holds {records:,} records, more than the header declares ({_counts(declared)})")
    V = np.asarray(mesh.vertices, dtype=np.float64).reshape(-1, 3)
    face = raw.get("face", {}).get("data", {})
    column = next((face[c] for c in PLY_FACE_LISTS if c in (face if isinstance(face, dict) else face.dtype.names or ())),
                  None)
    if column is None:
        faces = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3)
    else:
        column = column[column.dtype.names[1]] if column.dtype.names else column  # binary: (count, indices) records
        faces = [list(p) for p in column] if column.dtype == object else column.reshape(len(column), -1)
    F, note = _fan(faces, path, triangulate)
    return V, F, note, dropped


def _check_stl_size(path):
    """Refuse a binary STL whose size is not what its triangle count declares (84 + 50 bytes a triangle).

    A file of another size is read as ASCII STL if it begins with ``solid`` (as ASCII STL does, and some
    binary headers too), and refused otherwise: trimesh would read a cut or extended binary file as an
    empty ASCII one.
    """
    with open(path, "rb") as fh:
        head = fh.read(84)
    size = path.stat().st_size
    declared = int.from_bytes(head[80:84], "little") if len(head) == 84 else None
    if declared is not None and size == 84 + 50 * declared or head.lstrip().startswith(b"solid"):
        return
    raise MeshError(f"{path}: binary STL of {size:,} bytes; its header declares {declared or 0:,} triangles "
                    f"({84 + 50 * (declared or 0):,} bytes): truncated or extended")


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


def load_mesh(path, validate=True, triangulate=True):
    """Read a triangle mesh without silent repairs; polygons are triangulated, with a note.

    OBJ and OFF are parsed strictly here, PLY and STL read with trimesh
    without its processing. Every count a PLY or OFF header declares is
    checked against the data, in both directions. A polygon of ``k`` corners
    becomes ``k - 2`` triangles fanned from its first corner, in its place in
    the face order; one :class:`~nmr_lite.mesh.checks.Note` (a warning) says
    how many were split, another which per-vertex or per-face attributes the
    file holds that are not read (normals, colours, texture coordinates).
    STL's corners are joined into vertices relative to the mesh's size
    (:func:`merge_stl_vertices`).

    Parameters
    ----------
    path : str or Path
        An OBJ, PLY, STL or OFF file.
    validate : bool
        Run :func:`~nmr_lite.mesh.checks.validate_mesh` with boundaries allowed
        (default): closed and open meshes are read, non-manifold and degenerate
        ones refused. What a mesh must be to be refined is decided by the
        method that refines it (:func:`nmr_lite.refine`), which is why
        ``nmr-lite refine`` reads without it.
    triangulate : bool
        Fan polygons into triangles (default); False refuses them.

    Returns
    -------
    V : (nV, 3) float64 array
        Vertex positions, in file order.
    F : (nF, 3) int64 array
        Triangle indices into ``V``, in file order (a polygon's triangles where the polygon was).

    Raises
    ------
    MeshError
        If the file is missing or a folder, unreadable, truncated or longer
        than declared, holds bad indices, or fails validation.

    Examples
    --------
    >>> import tempfile, warnings
    >>> path = Path(tempfile.mkdtemp()) / "quad.obj"
    >>> _ = path.write_text("v 0 0 0\\nv 1 0 0\\nv 1 1 0\\nv 0 1 0\\nvn 0 0 1\\nf 1//1 2//1 3//1 4//1\\n")
    >>> with warnings.catch_warnings(record=True) as notes:
    ...     V, F = load_mesh(path)
    >>> F.tolist(), [str(n.message).split(": ", 1)[1] for n in notes]
    ([[0, 1, 2], [0, 2, 3]], ['1 of 1 faces had more than 3 corners: fanned into 2 triangles', 'normals not read'])
    """
    path = check_path("path", path)
    triangulate = check_bool("triangulate", triangulate)
    if path.is_dir():
        raise MeshError(f"{path}: is a folder, not a mesh file")
    if not path.is_file():
        raise MeshError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix not in SUPPORTED_SUFFIXES:
        raise MeshError(f"{path}: unsupported format {path.suffix!r}; use one of {', '.join(SUPPORTED_SUFFIXES)}")
    if suffix == ".stl":
        _check_stl_size(path)
        try:
            with warnings.catch_warnings():  # trimesh warns of a NaN it reads; check_arrays names it below
                warnings.simplefilter("ignore", RuntimeWarning)
                mesh = trimesh.load(path, process=False, maintain_order=True, force="mesh")
        except Exception as exc:  # trimesh raises many types; report them as one
            raise MeshError(f"{path}: could not be read as a mesh ({exc})") from exc
        V, F = check_arrays(mesh.vertices, mesh.faces, str(path))  # a NaN corner is named before joining
        # every triangle has its own corners: joining them is the one step the format needs
        V, F = merge_stl_vertices(V, F)
        note, dropped = None, []
    else:
        V, F, note, dropped = {".obj": _read_obj, ".off": _read_off, ".ply": _read_ply}[suffix](path, triangulate)
    if note:
        warnings.warn(Note(f"{path}: {note}"), stacklevel=2)
    if dropped:
        warnings.warn(Note(f"{path}: {', '.join(dropped)} not read"), stacklevel=2)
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
    if len(os.fsencode(path.name)) > NAME_MAX:
        raise MeshError(f"{path}: the file name is {len(os.fsencode(path.name))} bytes long; file systems take "
                        f"{NAME_MAX} at most")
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
