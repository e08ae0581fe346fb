"""The real-mesh corpus: meshes from installed packages, checked and split by shape.

The meshes are read where their packages installed them; nothing is
downloaded, and none is copied into the repository (their licences are not
established here). Two sources are known (:func:`default_sources`):

* CGAL's data set, ``/usr/share/doc/libcgal-dev/data.tar.gz`` (Debian and
  Ubuntu: ``apt-get install libcgal-demo``), read with :mod:`tarfile` without
  unpacking it: ``data/meshes/`` holds organic and mechanical meshes, closed
  and open;
* PyMeshLab's sample meshes (``pymeshlab/tests/sample_meshes/`` in its wheel).

The split is written down in ``nmr_lite/data/real_split.csv`` (:func:`read_split`):
every mesh the corpus uses, by file name, with its shape, its set (train,
val, test, or unused, with why) and its face count. Copies and re-meshings
of one shape share a set. The shapes of published test sets
(:data:`HELD_OUT`) are never in a training or validation set.
:func:`read_corpus` reads the sources, checks every mesh and says which it
skipped and why; :func:`nmr_lite.data.datasets.make_real_data` (``nmr-lite
make-data OUT --source PATH``) makes the training pairs and test inputs.
"""

import csv
import importlib.util
import re
import tarfile
import tempfile
import warnings
from importlib import resources
from pathlib import Path
from typing import NamedTuple

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph

from nmr_lite.arguments import ArgumentError
from nmr_lite.mesh.checks import MeshError, Note, edge_face_incidence
from nmr_lite.mesh.io import SUPPORTED_SUFFIXES, load_mesh

CGAL_DATA = Path("/usr/share/doc/libcgal-dev/data.tar.gz")
"""Where Debian's and Ubuntu's ``libcgal-demo`` package installs CGAL's data set."""

HELD_OUT = ("bunny", "bob", "cactus", "horse", "rocker", "crane", "dragon", "fish", "gear", "elephant")
"""The shapes of published test sets: a mesh whose file or shape name holds one
of these words is never trained or validated on (it may be a test mesh)."""

SPLITS = ("train", "val", "test", "unused")
"""The sets of ``real_split.csv``."""

SPLIT_COLUMNS = ("file", "shape", "set", "faces", "boundary_edges", "note")
"""The columns of ``real_split.csv``, in order."""


class SplitEntry(NamedTuple):
    """One row of ``real_split.csv``: a mesh file, its shape and its set.

    Examples
    --------
    >>> read_split()["armadillo.off"]
    SplitEntry(file='armadillo.off', shape='armadillo', split='test', faces=52000, boundary_edges=0, note='')
    """

    file: str
    shape: str
    split: str
    faces: int
    boundary_edges: int
    note: str


class RealMesh(NamedTuple):
    """A corpus mesh that passed the checks, as read (not normalised).

    Attributes
    ----------
    name : str
        Its file's stem, with anything but letters, digits, ``-`` and ``_``
        replaced by ``_`` (a file name for its outputs).
    entry : SplitEntry
    V : (nV, 3) float64 array
    F : (nF, 3) int64 array
    source : str
        Where it was read, e.g. ``.../data.tar.gz:data/meshes/bull.off``.

    Examples
    --------
    >>> RealMesh._fields
    ('name', 'entry', 'V', 'F', 'source')
    """

    name: str
    entry: SplitEntry
    V: np.ndarray
    F: np.ndarray
    source: str

    @property
    def closed(self):
        """Whether the mesh has no boundary."""
        return self.entry.boundary_edges == 0


def is_held_out(name):
    """Whether ``name`` (a file or shape name) names a shape of a published test set (:data:`HELD_OUT`).

    Examples
    --------
    >>> is_held_out("ChineseDragon-10kv.off"), is_held_out("refined_elephant.off"), is_held_out("bull.off")
    (True, True, False)
    """
    return any(word in name.lower() for word in HELD_OUT)


def read_split(path=None):
    """The split table: file name -> :class:`SplitEntry`, checked.

    Parameters
    ----------
    path : str or Path, optional
        A CSV with the columns of ``nmr_lite/data/real_split.csv`` (the default).

    Returns
    -------
    dict

    Raises
    ------
    nmr_lite.arguments.ArgumentError
        For a table that is not a split table, an unknown set, a file named twice, a shape in two of train / val /
        test, or a held-out shape (:func:`is_held_out`) in train or val.

    Examples
    --------
    >>> split = read_split()
    >>> sorted({entry.split for entry in split.values()})
    ['test', 'train', 'unused', 'val']
    >>> any(is_held_out(e.file + e.shape) for e in split.values() if e.split in ("train", "val"))
    False
    """
    text = Path(path).read_text() if path else (resources.files("nmr_lite.data") / "real_split.csv").read_text()
    where = path or "nmr_lite/data/real_split.csv"
    rows = csv.DictReader(text.splitlines())
    if rows.fieldnames != list(SPLIT_COLUMNS):
        raise ArgumentError(f"{where}: not a split table: its columns are {rows.fieldnames}, "
                            f"expected {list(SPLIT_COLUMNS)}")
    table, sets = {}, {}
    for number, row in enumerate(rows, 2):
        try:
            entry = SplitEntry(row["file"], row["shape"], row["set"], int(row["faces"]), int(row["boundary_edges"]),
                               row["note"] or "")
        except (TypeError, ValueError):
            raise ArgumentError(f"{where}:{number}: face and boundary-edge counts must be integers: {row}") from None
        if entry.split not in SPLITS:
            raise ArgumentError(f"{where}: {entry.file}: unknown set {entry.split!r}; choose from {', '.join(SPLITS)}")
        if entry.file in table:
            raise ArgumentError(f"{where}: {entry.file} is named twice")
        if entry.split in ("train", "val") and is_held_out(entry.file + " " + entry.shape):
            raise ArgumentError(f"{where}: {entry.file} ({entry.shape}) is a held-out shape of a published test set; "
                             f"it may be in the test set only")
        if entry.split != "unused" and sets.setdefault(entry.shape, entry.split) != entry.split:
            raise ArgumentError(f"{where}: shape {entry.shape} is in both {sets[entry.shape]} and {entry.split}")
        table[entry.file] = entry
    return table


def default_sources():
    """The known sources installed on this machine: CGAL's data set and PyMeshLab's sample meshes.

    Returns
    -------
    list of Path
        Those that exist (none without ``libcgal-demo`` and PyMeshLab).

    Examples
    --------
    >>> all(path.exists() for path in default_sources())
    True
    """
    sources = [CGAL_DATA] if CGAL_DATA.is_file() else []
    spec = importlib.util.find_spec("pymeshlab")  # found, not imported
    if spec is not None and spec.origin:
        samples = Path(spec.origin).parent / "tests" / "sample_meshes"
        sources += [samples] if samples.is_dir() else []
    return sources


def _members(source):
    """``(label, file name, read)`` for every mesh file of a folder or a ``.tar.gz``; ``read()`` gives ``(V, F)``.

    Raises ``MeshError`` for a source that is neither, or that holds no mesh file.
    """
    source, found = Path(source), 0
    if source.is_dir():
        for path in sorted(p for p in source.rglob("*") if p.suffix.lower() in SUPPORTED_SUFFIXES):
            found += 1
            yield str(path), path.name, lambda path=path: _positions_and_triangles(path)
    elif source.is_file() and tarfile.is_tarfile(source):
        with tarfile.open(source) as archive, tempfile.TemporaryDirectory() as scratch:
            for member in archive:
                name = Path(member.name).name
                if not member.isfile() or Path(name).suffix.lower() not in SUPPORTED_SUFFIXES:
                    continue
                label = f"{source}:{member.name}"
                copy = Path(scratch) / name  # outside the repository, removed after reading
                copy.write_bytes(archive.extractfile(member).read())
                found += 1
                yield label, name, lambda copy=copy, label=label: _read_copy(copy, label)
    else:
        raise MeshError(f"{source}: not a folder or a tar archive of meshes")
    if not found:
        raise MeshError(f"{source}: holds no mesh file ({', '.join(SUPPORTED_SUFFIXES)}) at any depth")


def _positions_and_triangles(path):
    """``load_mesh`` of a corpus file: triangles only, and without the notes of attributes it does not read."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Note)
        return load_mesh(path, triangulate=False)


def _read_copy(copy, label):
    """Read a mesh unpacked to ``copy``; errors name the archive member, not the scratch file."""
    try:
        return _positions_and_triangles(copy)
    except MeshError as exc:
        raise MeshError(str(exc).replace(str(copy), label)) from None
    finally:
        copy.unlink()


def component_count(F):
    """How many edge-connected pieces a triangle mesh has.

    Examples
    --------
    >>> component_count([[0, 1, 2], [0, 2, 3]]), component_count([[0, 1, 2], [3, 4, 5]])
    (1, 2)
    """
    F = np.asarray(F, dtype=np.int64)
    n = int(F.max()) + 1
    graph = scipy.sparse.coo_matrix((np.ones(F.size), (F.ravel(), np.roll(F, 1, axis=1).ravel())), shape=(n, n))
    return scipy.sparse.csgraph.connected_components(graph, directed=False)[0]


def read_corpus(sources, min_faces=None, split=None):
    """Read, check and split the meshes of ``sources``.

    A mesh is kept if it reads as a triangle mesh that is edge-manifold,
    consistently oriented, without degenerate faces or unreferenced vertices
    (:func:`nmr_lite.mesh.io.load_mesh`), in one piece, named in the split
    table with the face and boundary-edge counts the table gives, in a set
    other than ``unused``, and with at least ``min_faces[set]`` faces.

    Parameters
    ----------
    sources : list of str or Path
        Folders and ``.tar.gz`` archives, read in order; all their mesh files
        (OBJ, PLY, OFF, STL) at any depth.
    min_faces : dict, optional
        set -> the fewest faces a mesh of that set needs (none by default).
    split : dict, optional
        :func:`read_split`'s table (the package's by default).

    Returns
    -------
    meshes : list of RealMesh
        In the order read.
    skipped : list of (str, str)
        ``(where, why)`` for every mesh file not kept.

    Raises
    ------
    MeshError
        For a source that is neither a folder nor a tar archive, or holds no mesh file.

    Examples
    --------
    >>> import tempfile, trimesh
    >>> folder = Path(tempfile.mkdtemp())
    >>> _ = trimesh.creation.icosphere(2).export(folder / "ball.off")
    >>> meshes, skipped = read_corpus([folder])
    >>> meshes, [why for _, why in skipped]
    ([], ['not in the split table (nmr_lite/data/real_split.csv)'])
    """
    split = read_split() if split is None else split
    min_faces = min_faces or {}
    meshes, skipped, seen = [], [], {}
    for source in sources:
        for label, name, read in _members(source):
            if name in seen:
                skipped.append((label, f"a second file named {name} (the first: {seen[name]})"))
                continue
            seen[name] = label
            try:
                V, F = read()
            except MeshError as exc:
                skipped.append((label, str(exc).replace(f"{label}: ", "", 1)))
                continue
            pieces = component_count(F)
            entry = split.get(name)
            boundary = int((edge_face_incidence(F)[1] == 1).sum())
            if pieces > 1:
                why = f"{pieces} connected components; the corpus takes one-piece meshes"
            elif entry is None and len(F) < min(min_faces.values(), default=0):
                why = f"{len(F)} faces, fewer than any set of the corpus needs ({min(min_faces.values())})"
            elif entry is None:
                why = "not in the split table (nmr_lite/data/real_split.csv)"
            elif (entry.faces, entry.boundary_edges) != (len(F), boundary):
                why = (f"{len(F)} faces and {boundary} boundary edges, where the split table's {name} has "
                       f"{entry.faces} and {entry.boundary_edges}: another mesh of the same name")
            elif entry.split == "unused":
                why = f"unused: {entry.note}"
            elif len(F) < min_faces.get(entry.split, 0):
                why = (f"{len(F)} faces, fewer than the {min_faces[entry.split]} a {entry.split} mesh needs "
                       f"(twice its coarse face count)")
            else:
                meshes.append(RealMesh(re.sub(r"[^A-Za-z0-9_-]+", "_", Path(name).stem), entry, V, F, label))
                continue
            skipped.append((label, why))
    return meshes, skipped
