"""The CAD rules: a CAD part's flat faces, its faceted cylinders' ruled strips and its curved rims.

A one-ring sees two faces; the coarse mesh shows a CAD part's flat faces, straight creases, rulings and rims.
:func:`~nmr_lite.rules.cad.planar_pieces` finds its planar pieces (facets of curved surfaces and flat faces),
:func:`~nmr_lite.rules.cad.facet_cells` the cells of its ruled strips (:func:`~nmr_lite.rules.cad.child_cells`
follows them through the levels), and :func:`~nmr_lite.rules.cad.keep_to_pieces` keeps each level's new
vertices to them by the rules named in :data:`~nmr_lite.rules.cad.CAD_RULES`, which
:class:`~nmr_lite.rules.layer.Ruled` applies. What they fix, measured: ``docs/reference.md``, "The rules".
"""

from typing import NamedTuple

import numpy as np
import scipy.sparse
import torch
from scipy.sparse.csgraph import connected_components

from nmr_lite.nmr.connectivity import edge_rows, edge_topology
from nmr_lite.rules.domain import PLANAR_TOLERANCE

FACET_ANGLE = np.pi / 4
"""A piece of two faces (an exporter's quad) meeting another piece at less than this (45 degrees) is a facet of
a curved surface: a cylinder or cone of more than 8 segments a circle. Every other piece is a flat face."""

FREE = 0
"""A face in no planar piece (:func:`~nmr_lite.rules.cad.planar_pieces`): on a smooth surface, every face."""

FACET = 1
"""A face in a facet of a curved surface (:func:`~nmr_lite.rules.cad.planar_pieces`)."""

FLAT = 2
"""A face in a flat face of the part (:func:`~nmr_lite.rules.cad.planar_pieces`)."""


def edge_faces(F):
    """Every edge of a mesh and the faces on its two sides: ``E`` (nE, 2) and ``(nE, 2)`` int64, ``-1`` for none.

    ``F`` is an (nF, 3) int array. ``E`` is :func:`~nmr_lite.nmr.connectivity.edge_topology`'s (lexicographic);
    an edge's faces are in face order.

    Examples
    --------
    >>> E, sides = edge_faces(np.array([[0, 1, 2], [0, 2, 3]]))
    >>> E.tolist(), sides.tolist()
    ([[0, 1], [0, 2], [0, 3], [1, 2], [2, 3]], [[0, -1], [0, 1], [1, -1], [0, -1], [1, -1]])
    """
    E, FE = edge_topology(F)
    order = np.argsort(FE.ravel(), kind="stable")
    face = np.repeat(np.arange(len(F)), 3)[order]
    first = np.searchsorted(FE.ravel()[order], np.arange(len(E)))
    count = np.bincount(FE.ravel(), minlength=len(E))
    return E, np.stack([face[first], np.where(count == 2, face[np.minimum(first + 1, len(face) - 1)], -1)], axis=1)


def _piece_graph(P, F, tolerance):
    """The edges, the faces of each, unit normals, and which edges join two coplanar faces (``planar_pieces``)."""
    E, sides = edge_faces(F)
    normal = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])
    area = np.linalg.norm(normal, axis=1)
    normal = normal / np.where(area > 0, area, 1.0)[:, None]
    a, b = sides[:, 0], np.maximum(sides[:, 1], 0)
    corners_off = np.abs(((P[F[b]] - P[F[a]][:, :1]) * normal[a][:, None]).sum(axis=2)).max(axis=1)
    coplanar = ((sides[:, 1] >= 0) & (area[a] > 0) & (area[b] > 0)
                & (np.linalg.norm(np.cross(normal[a], normal[b]), axis=1) < tolerance)
                & (corners_off <= tolerance * np.ptp(P, axis=0).max()))
    return E, sides, normal, coplanar


def _pieces(P, F, tolerance):
    """``planar_pieces``' kind, piece and normal, with the edges and their faces it read them from."""
    E, sides, normal, coplanar = _piece_graph(P, F, tolerance)
    a, b = sides[coplanar, 0], sides[coplanar, 1]
    graph = scipy.sparse.coo_matrix((np.ones(len(a)), (a, b)), shape=(len(F), len(F)))
    _, piece = connected_components(graph, directed=False)
    size = np.bincount(piece, minlength=len(F))
    planar = size[piece] >= 2
    a, b = sides[:, 0], np.maximum(sides[:, 1], 0)
    angle = np.arctan2(np.linalg.norm(np.cross(normal[a], normal[b]), axis=1), (normal[a] * normal[b]).sum(axis=1))
    meet = (sides[:, 1] >= 0) & ~coplanar & planar[a] & planar[b] & (angle < FACET_ANGLE)
    facet = np.zeros(len(F), dtype=bool)
    facet[piece[a[meet]]] = facet[piece[b[meet]]] = True
    facet &= size == 2
    kind = np.where(planar, np.where(facet[piece], FACET, FLAT), FREE)
    return kind, piece.astype(np.int64), normal, E, sides


def planar_pieces(P, F, tolerance=PLANAR_TOLERANCE):
    """The planar pieces of a mesh: what each face is (free, facet or flat) and which piece it is in.

    A planar piece is a connected set of two or more faces, neighbours coplanar: unit normals parallel (cross
    product below ``tolerance``; a face folded over in its plane stays in) and each one's corners within
    ``tolerance`` of the mesh's extent of the other's plane. A piece of two faces meeting another across an edge
    at less than ``FACET_ANGLE`` is a facet of a curved surface, every other piece a flat face of the part; a face
    in no piece is free. The loop twin is :func:`~nmr_lite.rules.cad.planar_pieces_explicit`.

    Parameters
    ----------
    P : (nV, 3) float array
    F : (nF, 3) int array
    tolerance : float

    Returns
    -------
    kind : (nF,) int64 array
        ``FREE``, ``FACET`` or ``FLAT``.
    piece : (nF,) int64 array
        A label per face, shared by the faces of a piece (a free face has its own).
    normal : (nF, 3) float64 array
        Unit face normals (0 for a face of zero area).

    Examples
    --------
    >>> import trimesh; box = trimesh.creation.box()  # six sides of two triangles, meeting at 90 degrees
    >>> kind, piece, _ = planar_pieces(box.vertices, box.faces)
    >>> sorted(set(kind.tolist())), len(set(piece.tolist()))
    ([2], 6)
    >>> prism = trimesh.creation.cylinder(1.0, 2.0, sections=12)  # sides meet at 30 degrees
    >>> kind, _, _ = planar_pieces(prism.vertices, prism.faces)
    >>> int((kind == FACET).sum()), int((kind == FLAT).sum())  # 12 side quads of 2 triangles; the caps
    (24, 24)
    """
    P, F = np.asarray(P, dtype=np.float64), np.asarray(F, dtype=np.int64)
    return _pieces(P, F, tolerance)[:3]


def planar_pieces_explicit(P, F, tolerance=PLANAR_TOLERANCE):
    """:func:`~nmr_lite.rules.cad.planar_pieces` with explicit loops: a flood fill across coplanar edges.

    Pieces are labelled in the order of their first face: the labels may differ, the partition and kinds may not.

    Examples
    --------
    >>> import trimesh; prism = trimesh.creation.cylinder(1.0, 2.0, sections=12)
    >>> kind, piece, _ = planar_pieces_explicit(prism.vertices, prism.faces)
    >>> bool(np.array_equal(kind, planar_pieces(prism.vertices, prism.faces)[0])), len(set(piece.tolist()))
    (True, 14)
    """
    P, F = np.asarray(P, dtype=np.float64), np.asarray(F, dtype=np.int64)
    _, sides, normal, coplanar = _piece_graph(P, F, tolerance)
    neighbours = [[] for _ in F]
    for (f, g), joined in zip(sides.tolist(), coplanar.tolist()):
        if joined:
            neighbours[f].append(g)
            neighbours[g].append(f)
    piece = [-1] * len(F)
    for start in range(len(F)):
        if piece[start] < 0:
            piece[start], stack = start, [start]
            while stack:
                for g in neighbours[stack.pop()]:
                    if piece[g] < 0:
                        piece[g] = start
                        stack.append(g)
    size = {}
    for p in piece:
        size[p] = size.get(p, 0) + 1
    facet = set()
    for (f, g), joined in zip(sides.tolist(), coplanar.tolist()):
        if g >= 0 and not joined and size[piece[f]] >= 2 and size[piece[g]] >= 2:  # two pieces meet here
            cosine = float(normal[f] @ normal[g])
            sine = float(np.linalg.norm(np.cross(normal[f], normal[g])))
            if np.arctan2(sine, cosine) < FACET_ANGLE:
                facet.update((piece[f], piece[g]))
    kind = [FREE if size[p] < 2 else FACET if p in facet and size[p] == 2 else FLAT for p in piece]
    return np.array(kind, dtype=np.int64), np.array(piece, dtype=np.int64), normal


def _between_facets(kind, piece, sides):
    """Which edges join two facets of two pieces (the rulings of ``facet_cells``): (nE,) bool."""
    f, g = sides[:, 0], np.maximum(sides[:, 1], 0)
    return (sides[:, 1] >= 0) & (kind[f] == FACET) & (kind[g] == FACET) & (piece[f] != piece[g])


def _cells(F, kind, piece, E, sides):
    """``facet_cells`` from ``_pieces``' kinds, pieces, edges and their faces."""
    n = int(F.max()) + 1 if len(F) else 0
    f, g = sides[:, 0], sides[:, 1]
    inner = (g >= 0) & (kind[f] == FACET) & (kind[np.maximum(g, 0)] == FACET) & (piece[f] == piece[np.maximum(g, 0)])
    f, g, (u, v) = f[inner], g[inner], E[inner].T
    at = np.argmax((F[f] != u[:, None]) & (F[f] != v[:, None]), axis=1)  # the corner of f off the diagonal
    b, a, c = F[f, at], F[f, (at + 2) % 3], F[f, (at + 1) % 3]  # a -> b -> c in f's order
    d = F[g][(F[g] != u[:, None]) & (F[g] != v[:, None])]
    quad = np.stack([a, b, c, d], axis=1)
    ruling = _between_facets(kind, piece, sides)[edge_rows(E, n, quad, np.roll(quad, -1, axis=1))]  # ab, bc, cd, da
    first = ruling[:, 1] & ruling[:, 3] & ~(ruling[:, 0] & ruling[:, 2])  # bc and da rulings: (a, b, c, d)
    second = ruling[:, 0] & ruling[:, 2] & ~(ruling[:, 1] & ruling[:, 3])  # ab and cd: (a, d, c, b)
    corners = np.where(second[:, None], quad[:, [0, 3, 2, 1]], quad)[first | second]
    return _in_strips(corners)


class Cells(NamedTuple):
    """Cells of ruled strips (:func:`~nmr_lite.rules.cad.facet_cells`): each field holds one entry per cell.

    Attributes
    ----------
    q0, q1, q2, q3 : (nC,) int64 array
        The corners round the quad: chords ``q0 q1`` and ``q2 q3``, rulings ``q1 q2`` and ``q3 q0``, diagonal
        ``q0 q2`` (the edge its two faces share).
    strip : (nC,) int64 array
        The input's cell it lies in.
    column, row : (nC,) int64 array
        Where in its strip: across the rulings, along them.
    strip_rows : (nC,) int64 array
        How many rows its strip has.

    Examples
    --------
    >>> Cells.empty().q0.shape, Cells(*np.arange(8)[:, None]).strip_rows.tolist()
    ((0,), [7])
    """

    q0: np.ndarray
    q1: np.ndarray
    q2: np.ndarray
    q3: np.ndarray
    strip: np.ndarray
    column: np.ndarray
    row: np.ndarray
    strip_rows: np.ndarray

    @classmethod
    def empty(cls):
        """No cells: every field a (0,) int64 array."""
        return _in_strips(np.zeros((0, 4), dtype=np.int64))


def _in_strips(corners):
    """Cells of the input from their (nC, 4) corners: each its own strip, in its column 0 and row 0 of 1 row."""
    corners = np.asarray(corners, dtype=np.int64).reshape(-1, 4)
    n = len(corners)
    return Cells(q0=corners[:, 0], q1=corners[:, 1], q2=corners[:, 2], q3=corners[:, 3],
                 strip=np.arange(n, dtype=np.int64), column=np.zeros(n, dtype=np.int64),
                 row=np.zeros(n, dtype=np.int64), strip_rows=np.ones(n, dtype=np.int64))


def facet_cells(P, F, tolerance=PLANAR_TOLERANCE):
    """The cells of a mesh's faceted surfaces: facets of two faces between two opposite rulings.

    A facet's sides shared with facets of its own strip (a cylinder's or cone's side) are rulings; a third side
    shared with a facet is where two strips meet, a chord of both. A facet sharing two opposite sides with other
    facets, and not all four (a quad of a surface of revolution's grid), is a cell. The loop twin is
    :func:`~nmr_lite.rules.cad.facet_cells_explicit`.

    Parameters
    ----------
    P : (nV, 3) float array
    F : (nF, 3) int array
    tolerance : float

    Returns
    -------
    Cells
        Each cell its own strip (``strip`` its index, ``column = row = 0``, ``strip_rows = 1``), in the order
        of the cells' diagonals in :func:`~nmr_lite.nmr.connectivity.edge_topology`.

    Examples
    --------
    >>> import trimesh; prism = trimesh.creation.cylinder(1.0, 2.0, sections=12)  # 12 side quads, 12 rulings
    >>> cells = facet_cells(prism.vertices, prism.faces); z = prism.vertices[:, 2]
    >>> len(cells.q0), bool(np.all(z[cells.q0] == z[cells.q1]) and np.all(z[cells.q1] != z[cells.q2]))  # chord, ruling
    (12, True)
    >>> box = trimesh.creation.box()  # flat faces only
    >>> len(facet_cells(box.vertices, box.faces).q0)
    0
    """
    P, F = np.asarray(P, dtype=np.float64), np.asarray(F, dtype=np.int64)
    kind, piece, _, E, sides = _pieces(P, F, tolerance)
    return _cells(F, kind, piece, E, sides)


def facet_cells_explicit(P, F, tolerance=PLANAR_TOLERANCE):
    """:func:`~nmr_lite.rules.cad.facet_cells` with explicit loops over the facets' diagonals and their quads' sides.

    Examples
    --------
    >>> import trimesh; prism = trimesh.creation.cylinder(1.0, 2.0, sections=12)
    >>> loops, vectorized = facet_cells_explicit(prism.vertices, prism.faces), facet_cells(prism.vertices, prism.faces)
    >>> all(np.array_equal(a, b) for a, b in zip(loops, vectorized))
    True
    """
    P, F = np.asarray(P, dtype=np.float64), np.asarray(F, dtype=np.int64)
    kind, piece, _, E, sides = _pieces(P, F, tolerance)
    faces_of = {tuple(e): tuple(s) for e, s in zip(E.tolist(), sides.tolist())}

    def ruling(x, y):
        s, t = faces_of[(min(x, y), max(x, y))]
        return t >= 0 and kind[s] == FACET and kind[t] == FACET and piece[s] != piece[t]

    cells = []
    for (u, v), (f, g) in zip(E.tolist(), sides.tolist()):
        if g < 0 or kind[f] != FACET or kind[g] != FACET or piece[f] != piece[g]:
            continue
        face = F[f].tolist()
        at = next(i for i in range(3) if face[i] not in (u, v))
        a, b, c = face[(at + 2) % 3], face[at], face[(at + 1) % 3]
        d = next(x for x in F[g].tolist() if x not in (u, v))
        quad = [a, b, c, d]
        shared = [ruling(quad[i], quad[(i + 1) % 4]) for i in range(4)]  # the sides shared with another facet
        if shared[1] and shared[3] and not (shared[0] and shared[2]):
            cells.append(quad)
        elif shared[0] and shared[2] and not (shared[1] and shared[3]):
            cells.append([a, d, c, b])
    return _in_strips(cells)


def child_cells(cells, edges, n_coarse):
    """The four cells each cell splits into at the next level (midpoint subdivision).

    With ``m_ij`` the new vertex on side ``q_i q_j`` and ``m`` the diagonal's, cell ``(q0, q1, q2, q3)`` gives
    ``(q0, m01, m, m30)``, ``(m01, q1, m12, m)``, ``(m, m12, q2, m23)`` and ``(m30, m, m23, q3)``, each child a
    block over all cells, in this order: chords, rulings and diagonals stay such. Column ``c`` and row ``r`` of a
    strip of ``R`` rows become columns ``2c, 2c + 1`` and rows ``2r, 2r + 1`` of ``2R``. A cell whose sides and
    diagonal are not all split (an adaptive level's) has no children.

    Parameters
    ----------
    cells : Cells
        As :func:`~nmr_lite.rules.cad.facet_cells` gives them.
    edges : (nE, 2) int array
        The level's split edges (lexicographic, as :attr:`~nmr_lite.nmr.topology.Level.edges`): new vertex
        ``n_coarse + e`` on edge ``e``.
    n_coarse : int

    Returns
    -------
    Cells
        The children of the ``nC'`` cells split whole: ``4 nC'``.

    Examples
    --------
    >>> cells = Cells(*np.array([[0], [1], [2], [3], [0], [0], [0], [1]]))  # a quad with diagonal 0-2, one row
    >>> edges = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [2, 3]])
    >>> children = child_cells(cells, edges, 4)
    >>> children.q1.tolist(), children.column.tolist(), children.row.tolist(), children.strip_rows.tolist()
    ([4, 1, 7, 5], [0, 1, 1, 0], [0, 0, 1, 1], [2, 2, 2, 2])
    >>> len(child_cells(cells, edges[[0, 1, 3, 4]], 4).q0)  # side 0-3 not split: no children
    0
    """
    edges = np.asarray(edges, dtype=np.int64)
    q0, q1, q2, q3 = cells.q0, cells.q1, cells.q2, cells.q3
    sides = np.stack([edge_rows(edges, n_coarse, x, y) for x, y in ((q0, q1), (q1, q2), (q2, q3), (q3, q0))])
    across = edge_rows(edges, n_coarse, q0, q2)
    whole = np.all(sides >= 0, axis=0) & (across >= 0)
    split = Cells(*(x[whole] for x in cells))  # the cells split whole
    (m01, m12, m23, m30), m = n_coarse + sides[:, whole], n_coarse + across[whole]
    q0, q1, q2, q3 = split.q0, split.q1, split.q2, split.q3
    children = [Cells(q0=a, q1=b, q2=c, q3=d, strip=split.strip, column=2 * split.column + u, row=2 * split.row + t,
                      strip_rows=2 * split.strip_rows)  # (u, t): the child's column and row in its parent
                for a, b, c, d, u, t in ((q0, m01, m, m30, 0, 0), (m01, q1, m12, m, 1, 0), (m, m12, q2, m23, 1, 1),
                                         (m30, m, m23, q3, 0, 1))]
    return Cells(*map(np.concatenate, zip(*children)))  # field by field: each child's block over all cells


def _rim_neighbours(kind, piece, E, sides):
    """The vertices before and after each edge of a flat face's curved rim, along it: (nE, 2) int64, -1 elsewhere.

    A curved rim edge has a flat face on one side and a facet on the other. The vertex before it is the far end
    of the flat face's other boundary edge at its first vertex, after it the same at its second, if both of
    those are curved rim edges too (``keep_to_pieces``).
    """
    f, g = sides[:, 0], np.maximum(sides[:, 1], 0)
    across = np.where(sides[:, 1] >= 0, piece[g], -1)
    kind_g = np.where(sides[:, 1] >= 0, kind[g], FREE)
    on_f, on_g = (kind[f] == FLAT) & (across != piece[f]), (kind_g == FLAT) & (across != piece[f])
    edge = np.concatenate([np.flatnonzero(on_f), np.flatnonzero(on_g)])  # (edge, flat piece): its boundary edges
    owner = np.concatenate([piece[f[on_f]], across[on_g]])
    curved = np.concatenate([kind_g[on_f] == FACET, kind[f[on_g]] == FACET])
    out = np.full((len(E), 2), -1, dtype=np.int64)
    if not curved.any():
        return out
    # each boundary vertex of a piece has two boundary edges (one if the piece is pinched there: no neighbour)
    ends = E[edge]
    key = (owner[:, None] * (int(E.max()) + 1) + ends).T.ravel()  # every edge at its first vertex, then at its second
    slot = np.tile(np.arange(len(edge)), 2)
    order = np.argsort(key, kind="stable")
    unique, start, count = np.unique(key[order], return_index=True, return_counts=True)
    at = np.searchsorted(unique, key)  # each entry's (piece, vertex)
    pair = start[at] + (order[start[at]] == np.arange(len(key)))  # where the other entry of it sits in `order`
    other = np.where(count[at] == 2, slot[order[np.minimum(pair, len(key) - 1)]], -1).reshape(2, -1).T
    whole = curved & np.all(other >= 0, axis=1)
    whole[whole] &= curved[other[whole, 0]] & curved[other[whole, 1]]
    for side in (0, 1):
        neighbour = ends[np.maximum(other[:, side], 0)]
        far = np.where(neighbour[:, 0] == ends[:, side], neighbour[:, 1], neighbour[:, 0])
        out[edge[whole], side] = far[whole]
    return out


def flat_labels(P, F, inherited=None, tolerance=PLANAR_TOLERANCE):
    """The flat face of the part each face lies in, (nF,) int64: its label, -1 for none.

    The flat pieces of :func:`~nmr_lite.rules.cad.planar_pieces` on ``P`` (nV, 3) and ``F`` (nF, 3), except where
    ``inherited`` ((nF,) int, -1 for none: the flat face a face's parent lay in) gives one: a flat face stays one
    at every level, however thin its subfaces. Labels found come after the inherited ones.

    Examples
    --------
    >>> import trimesh; box = trimesh.creation.box()  # six sides of two triangles
    >>> flat_labels(box.vertices, box.faces).tolist() == planar_pieces(box.vertices, box.faces)[1].tolist()
    True
    >>> sorted(set(flat_labels(box.vertices, box.faces, inherited=np.full(12, 7)).tolist()))  # told: one flat face
    [7]
    """
    P, F = np.asarray(P, dtype=np.float64), np.asarray(F, dtype=np.int64)
    kind, piece, _ = _pieces(P, F, tolerance)[:3]
    return _flat_labels(kind, piece, inherited)


def _flat_labels(kind, piece, inherited):
    """``flat_labels`` from ``_pieces``' kinds and pieces."""
    found = np.where(kind == FLAT, piece, -1).astype(np.int64)
    if inherited is None:
        return found
    inherited = np.asarray(inherited, dtype=np.int64)
    return np.where(inherited >= 0, inherited, np.where(found >= 0, inherited.max(initial=-1) + 1 + found, -1))


CAD_RULES = ("planar-faces", "faceted-cylinders", "curved-rims")
"""The CAD rules' names: flat faces and creases kept, ruled strips along rulings, rims by the four-point scheme."""


def keep_to_pieces(P, F, edges, offsets, cells=None, flats=None, *, rules=CAD_RULES):
    """Rule 4: the offsets of new vertices on the edges between planar pieces, kept to their planes.

    For the new vertex on edge ``(a, b)``, by :func:`~nmr_lite.rules.cad.planar_pieces`:

    * ``"planar-faces"``: offset 0 inside a flat face or on a crease between two; on a flat face's other edges
      (to a free face, a rim's end, a boundary), the offset less its part along the face's normal;
    * ``"faceted-cylinders"``: offset 0 on a ruling (a cell's ``q1 q2`` or ``q3 q0``, or between two facets that
      are no cells); in a strip, a chord inside it at ``(1 - t) a + t b`` between the new vertices on its end
      chords (``t = row / strip_rows``), a cell's diagonal at the mean of its two chords'; a chord two strips
      share is the network's;
    * ``"curved-rims"``: on a flat face's curved rim (a facet across it, and so on the rim's edges before and
      after), the four-point scheme ``(9 (a + b) - (p + q)) / 16``, ``p`` and ``q`` the rim's vertices before
      ``a`` and after ``b``.

    Everything else keeps its offset: a mesh without planar pieces gets ``offsets`` back, the same tensor.

    Parameters
    ----------
    P : (nV, 3) float tensor
        The coarse positions.
    F : (nF, 3) int array
        The coarse faces.
    edges : (nS, 2) int array
        The edges that get a new vertex, ``a < b``: all of ``F``'s, or an adaptive level's split edges.
    offsets : (nS, 3) float tensor
        Each new vertex's position minus its edge's midpoint.
    cells : Cells, optional
        This level's, followed from the input by :func:`~nmr_lite.rules.cad.child_cells` (a refined facet is not
        planar); found on ``(P, F)`` if omitted.
    flats : (nF,) int array, optional
        :func:`~nmr_lite.rules.cad.flat_labels`' ``inherited``; every face read on ``(P, F)`` if omitted.
    rules : sequence of str, keyword-only
        Names of :data:`~nmr_lite.rules.cad.CAD_RULES`; all by default.

    Returns
    -------
    offsets : (nS, 3) float tensor
    flats : (nF,) int64 array
        The flat labels used, for the next level's ``flats``.

    Examples
    --------
    >>> import trimesh; box = trimesh.creation.box()
    >>> E = edge_topology(box.faces)[0]; offsets = torch.ones(len(E), 3, dtype=torch.float64)
    >>> kept, _ = keep_to_pieces(torch.as_tensor(box.vertices), box.faces, E, offsets)
    >>> int((kept.abs().sum(dim=1) == 0).sum()), len(E)  # every edge of a box: its creases and its sides' diagonals
    (18, 18)
    """
    F, edges = np.asarray(F, dtype=np.int64), np.asarray(edges, dtype=np.int64)
    kind, piece, normal, E, sides = _pieces(P.detach().cpu().numpy().astype(np.float64), F, PLANAR_TOLERANCE)
    if "faceted-cylinders" not in rules:
        cells = Cells.empty()
    cells = _cells(F, kind, piece, E, sides) if cells is None else cells
    used = None if flats is None else _flat_labels(kind, piece, flats)
    pieces = Pieces(kind, piece, normal, E, sides)
    kept = _kept(P, F, edges, offsets, cells=cells, flats=used, pieces=pieces, rules=rules)
    return kept, (_flat_labels(kind, piece, None) if used is None else used)


class Pieces(NamedTuple):
    """A mesh's planar pieces as :func:`~nmr_lite.rules.cad.planar_pieces` reads them, with its edges.

    Attributes
    ----------
    kind, piece : (nF,) int64 array
        ``FREE``, ``FACET`` or ``FLAT``; the piece each face lies in.
    normal : (nF, 3) float64 array
        Unit face normals.
    E, sides : (nE, 2) int64 array
        The edges, ``a < b``; the faces on either side of each (-1 on a boundary).

    Examples
    --------
    >>> import trimesh; box = trimesh.creation.box()
    >>> len(Pieces(*_pieces(box.vertices, box.faces, PLANAR_TOLERANCE)).E)
    18
    """

    kind: np.ndarray
    piece: np.ndarray
    normal: np.ndarray
    E: np.ndarray
    sides: np.ndarray


def _kept(P, F, edges, offsets, *, cells, flats, pieces, rules):
    """``keep_to_pieces`` on the pieces read: the offsets."""
    kind, piece, normal, E, sides = pieces
    planar, rims = "planar-faces" in rules, "curved-rims" in rules
    n, n_cells = len(P), len(cells.q0)  # len(cells) is the number of fields
    q0, q1, q2, q3 = cells.q0, cells.q1, cells.q2, cells.q3
    diagonal = edge_rows(E, n, q0, q2)
    in_cell = np.full(len(F), -1)
    in_cell[sides[diagonal[diagonal >= 0]].ravel()] = np.repeat(np.flatnonzero(diagonal >= 0), 2)
    if flats is not None:  # the flat faces followed from the input: labels apart from every other
        kind = np.where(flats >= 0, FLAT, np.where(kind == FLAT, FREE, kind))
        piece = np.where(flats >= 0, len(F) + n_cells + flats, piece)
    kind = np.where(in_cell >= 0, FACET, kind)
    piece = np.where(in_cell >= 0, len(F) + in_cell, piece)  # each cell a piece, apart from every other label
    rows = edge_rows(E, n, edges[:, 0], edges[:, 1])  # the split edges of an adaptive level are a subset
    f, g = np.where(rows >= 0, sides[rows, 0], -1), np.where(rows >= 0, sides[rows, 1], -1)
    kf, kg = np.where(f >= 0, kind[f], FREE), np.where(g >= 0, kind[np.maximum(g, 0)], FREE)
    uncelled = (in_cell[np.maximum(f, 0)] < 0) & (in_cell[np.maximum(g, 0)] < 0)  # a cell's sides: rulings, chords
    joint = (rows >= 0) & _between_facets(kind, piece, sides)[np.maximum(rows, 0)]
    flat = (g >= 0) & (kf == FLAT) & (kg == FLAT) if planar else np.zeros(len(edges), dtype=bool)
    still = flat | (joint & uncelled) if "faceted-cylinders" in rules else flat
    for x, y in ((q1, q2), (q3, q0)):  # the cells' rulings
        ruling = edge_rows(edges, n, x, y)
        still[ruling[ruling >= 0]] = True
    in_f = (f >= 0) & ~still & (kf == FLAT) & planar
    in_g = (g >= 0) & ~still & ~in_f & (kg == FLAT) & planar
    rim = _rim_neighbours(kind, piece, E, sides)[np.maximum(rows, 0)]
    curve = np.flatnonzero((rows >= 0) & np.all(rim >= 0, axis=1)) if rims else np.zeros(0, dtype=np.int64)
    if not (still.any() or in_f.any() or in_g.any() or n_cells or len(curve)):
        return offsets
    plane = np.zeros((len(edges), 3))
    plane[in_f], plane[in_g] = normal[f[in_f]], normal[g[in_g]]
    plane = torch.as_tensor(plane, dtype=offsets.dtype, device=offsets.device)
    offsets = offsets - (offsets * plane).sum(dim=1, keepdim=True) * plane
    offsets = torch.where(torch.as_tensor(still, device=offsets.device)[:, None], 0, offsets)
    if len(curve):  # a curved rim: the four-point scheme along it, in the flat face's plane, for eq. 10's offset
        a, b, before, after = (torch.as_tensor(x, device=P.device)
                               for x in (edges[curve, 0], edges[curve, 1], rim[curve, 0], rim[curve, 1]))
        four_point = ((9 * (P[a] + P[b]) - (P[before] + P[after])) / 16 - (P[a] + P[b]) / 2).to(offsets)
        offsets = offsets.index_copy(0, torch.as_tensor(curve, device=offsets.device), four_point)
    return _ruled(P, edges, offsets, cells)


def _ruled(P, edges, offsets, cells):
    """``keep_to_pieces``' last step: each strip's inner chords and its cells' diagonals, linear along the rulings.

    The new vertex on a chord inside a strip (row ``r > 0`` of ``R``, at ``t = r / R``) goes to
    ``(1 - t) a + t b``, ``a`` and ``b`` the new vertices on the strip's end chords in its column; then each
    cell's diagonal vertex to the mean of its two chords'.
    """
    q0, q1, q2, q3, strip, column, row, rows = (cells.q0, cells.q1, cells.q2, cells.q3, cells.strip, cells.column,
                                                 cells.row, cells.strip_rows)
    n = len(P)
    chord_a, chord_b, across = edge_rows(edges, n, q0, q1), edge_rows(edges, n, q2, q3), edge_rows(edges, n, q0, q2)
    whole = (chord_a >= 0) & (chord_b >= 0) & (across >= 0)  # an adaptive level may split some of a cell only
    if not whole.any():
        return offsets
    ends = torch.as_tensor(edges, device=P.device)
    new = (0.5 * (P[ends[:, 0]] + P[ends[:, 1]])).to(offsets) + offsets
    key = strip * (column.max() + 1) + column  # the columns of all strips
    top, bottom = np.full(key.max() + 1, -1), np.full(key.max() + 1, -1)
    top[key[whole & (row == 0)]] = chord_a[whole & (row == 0)]
    bottom[key[whole & (row == rows - 1)]] = chord_b[whole & (row == rows - 1)]
    inner = whole & (row > 0) & (top[key] >= 0) & (bottom[key] >= 0)
    t = torch.as_tensor(row[inner] / rows[inner], dtype=offsets.dtype, device=offsets.device)[:, None]
    a, b, at = (torch.as_tensor(x, device=offsets.device) for x in (top[key[inner]], bottom[key[inner]], chord_a[inner]))
    new = new.index_copy(0, at, (1 - t) * new[a] + t * new[b])
    chord_a, chord_b, across = (torch.as_tensor(x[whole], device=offsets.device) for x in (chord_a, chord_b, across))
    new = new.index_copy(0, across, 0.5 * (new[chord_a] + new[chord_b]))
    moved = torch.cat([at, across])
    return offsets.index_copy(0, moved, new[moved] - (0.5 * (P[ends[moved, 0]] + P[ends[moved, 1]])).to(offsets))
