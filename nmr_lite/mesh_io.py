"""Mesh files: strict reading, exact atomic writing, and output paths checked before any work.

:func:`load_mesh` reads OBJ (parsed here, strictly), PLY, OFF and STL (with
trimesh, without its silent repairs) and validates what it read with
:func:`nmr_lite.mesh.validate_mesh`: closed and open meshes are read, anything
non-manifold or degenerate is refused with one :class:`~nmr_lite.mesh.MeshError`
naming the problem and the file. :func:`save_mesh` writes every float64 digit
(STL excepted) through :func:`atomic_write`, which every file the package
writes goes through. :func:`check_output_path` and :func:`claim_output_folder`
refuse, before any work, outputs that cannot be written or would replace
earlier results.
"""

import os
import tempfile
from pathlib import Path

import numpy as np
import trimesh

from nmr_lite.mesh import MeshError, validate_mesh

SUPPORTED_SUFFIXES = (".obj", ".ply", ".stl", ".off")


def _read_obj(path):
    """Positions and triangles of an OBJ file, read strictly (``v`` and ``f`` records only).

    trimesh's OBJ reader repairs silently (index 0 read as vertex 1, texture
    seams split into separate vertices), so OBJ is parsed here: ``#`` comments
    are dropped, ``f`` corners may carry ``/vt/vn`` (the position index is
    used), negative indices count back from the last vertex (OBJ's relative
    indices), and anything else wrong is an error naming the line.
    """
    V, F = [], []
    with open(path, encoding="utf-8", errors="replace") as fh:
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
                    corners.append(index - 1 if index > 0 else len(V) + index)
                if len(corners) != 3:
                    raise MeshError(f"{path}:{number}: non-triangle face ({len(corners)} corners); "
                                    "NMR refines triangle meshes only")
                F.append(corners)
    return np.asarray(V, dtype=np.float64).reshape(-1, 3), np.asarray(F, dtype=np.int64).reshape(-1, 3)


def _declared_face_count(path):
    """The face count a PLY or OFF header declares, or None; trimesh triangulates polygons without saying so."""
    with open(path, "rb") as fh:
        head = fh.read(65536).decode("latin-1")
    if path.suffix.lower() == ".ply":
        for line in head.splitlines():
            parts = line.split()
            if len(parts) == 3 and parts[:2] == ["element", "face"] and parts[2].isdigit():
                return int(parts[2])
            if line.strip() == "end_header":
                return None
        return None
    tokens = [t for line in head.splitlines() for t in line.split("#", 1)[0].split()]
    if len(tokens) >= 3 and tokens[0].upper().endswith("OFF") and tokens[1].isdigit() and tokens[2].isdigit():
        return int(tokens[2])
    return None


def load_mesh(path, validate=True):
    """Read a triangle mesh without silent repairs.

    OBJ is parsed strictly here (``#`` comments and ``/vt/vn`` corners are
    read, index 0 and polygons refused); PLY, OFF and STL are read with
    trimesh, without its processing, and refused if trimesh had to
    triangulate polygons.

    Parameters
    ----------
    path : str or Path
        An OBJ, PLY, STL or OFF file.
    validate : bool
        Run :func:`~nmr_lite.mesh.validate_mesh` with boundaries allowed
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
        If the file is missing, unreadable, holds polygons or bad indices, or
        fails validation.

    Examples
    --------
    >>> import tempfile
    >>> path = Path(tempfile.mkdtemp()) / "quad.obj"
    >>> _ = path.write_text("v 0 0 0\\nv 1 0 0\\nv 1 1 0\\nv 0 1 0\\nf 1 2 3 4\\n")
    >>> load_mesh(path)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    nmr_lite.mesh.MeshError: ...quad.obj:5: non-triangle face (4 corners); NMR refines triangle meshes only
    """
    path = Path(path)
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
        if suffix == ".stl":
            # STL stores every triangle with its own corners: join coincident
            # positions, the one step the format itself needs
            mesh.merge_vertices()
        V = np.asarray(mesh.vertices, dtype=np.float64)
        F = np.asarray(mesh.faces, dtype=np.int64)
        declared = _declared_face_count(path) if suffix in (".ply", ".off") else None
        if declared is not None and declared != len(F):
            raise MeshError(f"{path}: non-triangle faces ({declared} faces declared, {len(F)} triangles after "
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
        For an unsupported suffix, an output that is one of the inputs or a
        folder, or a folder that cannot be written.

    Examples
    --------
    >>> check_output_path("out.xyz")
    Traceback (most recent call last):
    ...
    nmr_lite.mesh.MeshError: out.xyz: unsupported output format '.xyz'; use one of .obj, .ply, .stl, .off
    """
    path = Path(path)
    if path.suffix.lower() not in SUPPORTED_SUFFIXES:
        raise MeshError(f"{path}: unsupported output format {path.suffix!r}; use one of {', '.join(SUPPORTED_SUFFIXES)}")
    if any(path.resolve() == Path(other).resolve() for other in inputs):
        raise MeshError(f"{path}: is also the input; write the result to another file")
    if path.is_dir():
        raise MeshError(f"{path}: is a folder; give a file name")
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


def save_mesh(path, V, F):
    """Write ``(V, F)`` atomically, keeping the vertex and face order and float64 precision.

    OBJ and OFF are written as text with every float64 digit (``repr``), PLY as
    binary with double coordinates: all three read back bit for bit. STL can
    only hold float32 (:data:`STL_NOTE`). The bytes go to a temporary file in
    the same folder, which is then renamed over ``path``: an interruption
    leaves either the old file or the new one, never a partial one.

    ``nmr-lite refine`` and :func:`nmr_lite.datasets.make_data_small` write
    their meshes with it.

    Parameters
    ----------
    path : str or Path
        Output file; the suffix picks the format. Its folder is created.
    V : (nV, 3) float array
    F : (nF, 3) int array

    Raises
    ------
    MeshError
        For an unsupported suffix or non-finite coordinates (nothing is written).

    Examples
    --------
    >>> import tempfile
    >>> V = np.array([[1e-30, 0, 0], [0, 1e30, 0], [0, 0, 1 / 3]])
    >>> path = Path(tempfile.mkdtemp()) / "tri.obj"
    >>> save_mesh(path, V, [[0, 1, 2]])
    >>> bool((load_mesh(path, validate=False)[0] == V).all())
    True
    """
    path = check_output_path(path)
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    if not np.all(np.isfinite(V)):
        raise MeshError(f"{path}: refusing to write {int((~np.isfinite(V).all(axis=1)).sum())} non-finite vertices")
    atomic_write(path, _mesh_bytes(path.suffix.lower(), V, F))


def atomic_write(path, data):
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename.

    An interruption at any point leaves either the old file or the new one,
    never a partial one. The folder is created.

    :func:`save_mesh`, the checkpoints, the training pairs and the training
    history are written through it.

    Parameters
    ----------
    path : str or Path
    data : bytes

    Examples
    --------
    >>> import tempfile
    >>> path = Path(tempfile.mkdtemp()) / "a" / "b.txt"
    >>> atomic_write(path, b"hello")
    >>> path.read_bytes()
    b'hello'
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def claim_output_folder(folder, patterns, overwrite):
    """Refuse to mix new results with earlier ones in ``folder``; with ``overwrite``, remove the earlier ones.

    :func:`nmr_lite.data.make_training_set` and
    :func:`nmr_lite.datasets.make_data_small` call it.

    Parameters
    ----------
    folder : str or Path
    patterns : sequence of str
        Glob patterns (relative to ``folder``) of what a run writes, e.g. ``["*.npz"]``.
    overwrite : bool

    Raises
    ------
    ValueError
        Naming what would be replaced, when something matches and ``overwrite`` is False.

    Examples
    --------
    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> _ = (folder / "old.npz").write_bytes(b"")
    >>> claim_output_folder(folder, ["*.npz"], overwrite=False)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: ...: already holds 1 file(s) this would replace (old.npz); pass --overwrite ...
    """
    folder = Path(folder)
    found = sorted(p for pattern in patterns for p in folder.glob(pattern) if p.is_file())
    if not found:
        return
    if not overwrite:
        names = ", ".join(str(p.relative_to(folder)) for p in found[:5]) + (", ..." if len(found) > 5 else "")
        raise ValueError(f"{folder}: already holds {len(found)} file(s) this would replace ({names}); "
                         "pass --overwrite (overwrite=True) to replace them")
    for p in found:
        p.unlink()
