"""The CAD rules: a CAD part's flat faces, its faceted cylinders' ruled strips and its curved rims.

A one-ring sees two faces; a CAD part's flat face is many, and its straight
creases, the rulings of its cylinders and the rims of its holes are
invisible from one edge. The coarse mesh shows them:

* :func:`planar_pieces` finds its *planar pieces*, connected sets of
  coplanar faces: *facets* of curved surfaces (an exporter's quads, meeting
  their neighbours at small angles) and *flat* faces (everything else);
* :func:`facet_cells` finds the facets between two opposite rulings, the
  *cells* of ruled strips (a cylinder's or cone's side), and
  :func:`child_cells` follows them through the levels;
* :func:`keep_to_pieces` keeps each level's new vertices to them: at their
  midpoints inside flat faces, on straight creases and on rulings; on a flat
  face's curved rim by the four-point scheme in its plane; inside a strip
  linear along its rulings, between its end curves.

The three rules have names (:data:`CAD_RULES`): ``"planar-faces"`` (flat
faces and straight creases), ``"faceted-cylinders"`` (ruled strips) and
``"curved-rims"`` (the four-point rims). :class:`nmr_lite.rules.layer.Ruled`
applies them to a network's offsets. What they fix, with the measurements:
``docs/reference.md``, "The rules".
"""

from typing import NamedTuple

import numpy as np
import scipy.sparse
import torch
from scipy.sparse.csgraph import connected_components

from nmr_lite.nmr.connectivity import edge_rows, edge_topology
from nmr_lite.rules.domain import PLANAR_TOLERANCE

FACET_ANGLE = np.pi / 4
"""A planar piece of two faces (an exporter's quad) that meets another piece at less than this
(45 degrees) is a facet of a curved surface: a cylinder or cone exported with more than 8
segments a circle (rule 4). Every other piece is a flat face of the part, as a box's sides or a
plate's face, which meets a fillet's first facet at a small angle."""

FREE = 0
"""A face in no planar piece (:func:`planar_pieces`): on a smooth surface, every face."""

FACET = 1
"""A face in a facet of a curved surface (:func:`planar_pieces`)."""

FLAT = 2
"""A face in a flat face of the part (:func:`planar_pieces`)."""


def edge_faces(F):
    """Every edge of a mesh and the faces on its two sides: ``E`` (nE, 2) and ``(nE, 2)`` int64, ``-1`` for none.

    ``E`` is :func:`nmr_lite.nmr.connectivity.edge_topology`'s (lexicographic); the faces of an edge are listed
    in face order.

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
    """The edges, the faces of each, unit normals, and which edges join two coplanar faces (:func:`planar_pieces`)."""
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
    """:func:`planar_pieces`' kind, piece and normal, with the edges and their faces it read them from."""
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

    A planar piece is a connected set of at least two faces, each pair of
    neighbours coplanar: parallel unit normals (cross product below
    ``tolerance``; a face folded over in its plane, its normal reversed,
    stays in the piece) and the corners of one within ``tolerance`` of the
    mesh's extent from the other's plane. A piece of two faces (a quad, as
    exporters write a cylinder's facets) that meets another piece across an
    edge at less than :data:`FACET_ANGLE` is a facet of a curved surface;
    every other piece is a flat face of the part. A face in no piece is
    free: on a smooth surface, every face. The loop twin is
    :func:`planar_pieces_explicit`.

    Parameters
    ----------
    P : (nV, 3) float array
    F : (nF, 3) int array
    tolerance : float

    Returns
    -------
    kind : (nF,) int64 array
        :data:`FREE`, :data:`FACET` or :data:`FLAT`.
    piece : (nF,) int64 array
        A label per face: faces of one piece share it (a free face has its own).
    normal : (nF, 3) float64 array
        Unit face normals (0 for a face of zero area).

    Examples
    --------
    >>> import trimesh
    >>> box = trimesh.creation.box()  # six sides of two triangles, meeting at 90 degrees
    >>> kind, piece, _ = planar_pieces(box.vertices, box.faces)
    >>> sorted(set(kind.tolist())), len(set(piece.tolist()))
    ([2], 6)
    >>> prism = trimesh.creation.cylinder(1.0, 2.0, sections=12)  # sides meet at 30 degrees
    >>> kind, _, _ = planar_pieces(prism.vertices, prism.faces)
    >>> int((kind == FACET).sum()), int((kind == FLAT).sum())  # 12 side quads of 2 triangles; the caps
    (24, 24)
    >>> sphere = trimesh.creation.icosphere(2)  # a smooth surface: no two faces coplanar
    >>> bool((planar_pieces(sphere.vertices, sphere.faces)[0] == FREE).all())
    True
    """
    P, F = np.asarray(P, dtype=np.float64), np.asarray(F, dtype=np.int64)
    return _pieces(P, F, tolerance)[:3]


def planar_pieces_explicit(P, F, tolerance=PLANAR_TOLERANCE):
    """:func:`planar_pieces` with explicit loops: a flood fill from face to face across coplanar edges.

    Pieces are labelled in the order of their first face; :func:`planar_pieces`'
    labels may differ, the partition and the kinds may not.

    Examples
    --------
    >>> import trimesh
    >>> prism = trimesh.creation.cylinder(1.0, 2.0, sections=12)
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
    """Which edges join two facets of two pieces (the rulings of :func:`facet_cells`): (nE,) bool."""
    f, g = sides[:, 0], np.maximum(sides[:, 1], 0)
    return (sides[:, 1] >= 0) & (kind[f] == FACET) & (kind[g] == FACET) & (piece[f] != piece[g])


def _cells(F, kind, piece, E, sides):
    """:func:`facet_cells` from :func:`_pieces`' kinds, pieces, edges and their faces."""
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


def _in_strips(corners):
    """Cells of the input: the corners, then each its own strip, in its column 0 and row 0 of 1 row."""
    corners = np.asarray(corners, dtype=np.int64).reshape(-1, 4)
    at = np.zeros((len(corners), 4), dtype=np.int64)
    at[:, 0], at[:, 3] = np.arange(len(corners)), 1
    return np.concatenate([corners, at], axis=1)


def facet_cells(P, F, tolerance=PLANAR_TOLERANCE):
    """The cells of a mesh's faceted surfaces: facets of two faces between two opposite rulings.

    A facet (:func:`planar_pieces`) is a quad of two coplanar faces. The
    edges it shares with the facets of its own strip (a cylinder's or cone's
    side) are rulings, on opposite sides of it; a third side shared with a
    facet is where two strips meet (a cylinder and its chamfer), a chord of
    both. So a facet that shares two opposite sides with other facets, and
    not all four, is a cell: a piece of a ruled strip, refined linearly along
    its rulings (:func:`keep_to_pieces`); one that shares all four (a quad of
    a surface of revolution's grid) is not. Each cell is its four
    corners ``q0, q1, q2, q3`` round the quad, ``q0 q1`` and ``q2 q3`` its
    chords, ``q1 q2`` and ``q3 q0`` its rulings, ``q0 q2`` its diagonal (the
    edge its two faces share). :func:`child_cells` follows
    them through the levels, each in the strip of the input's cell it came
    from: a grid of ``2**l`` columns across the rulings and ``2**l`` rows along
    them after ``l`` uniform levels (an adaptive level drops the cells it
    does not split whole). The loop twin is :func:`facet_cells_explicit`.

    Parameters
    ----------
    P : (nV, 3) float array
    F : (nF, 3) int array
    tolerance : float

    Returns
    -------
    (nC, 8) int64 array
        Per cell its corners ``q0 .. q3``, then its strip (the input's cell it
        lies in), its column and row in it and the strip's rows: here
        ``i, 0, 0, 1`` for cell ``i``. In the order of the cells' diagonals in
        :func:`nmr_lite.nmr.connectivity.edge_topology`.

    Examples
    --------
    >>> import trimesh
    >>> prism = trimesh.creation.cylinder(1.0, 2.0, sections=12)  # 12 side quads between 12 rulings
    >>> cells = facet_cells(prism.vertices, prism.faces)
    >>> cells.shape
    (12, 8)
    >>> z = prism.vertices[cells[:, :4], 2]  # a ruling joins the two caps; a chord lies in one of them
    >>> bool(np.all(z[:, 0] == z[:, 1]) and np.all(z[:, 1] != z[:, 2]))
    True
    >>> box = trimesh.creation.box()  # flat faces only
    >>> facet_cells(box.vertices, box.faces).shape
    (0, 8)
    """
    P, F = np.asarray(P, dtype=np.float64), np.asarray(F, dtype=np.int64)
    kind, piece, _, E, sides = _pieces(P, F, tolerance)
    return _cells(F, kind, piece, E, sides)


def facet_cells_explicit(P, F, tolerance=PLANAR_TOLERANCE):
    """:func:`facet_cells` with explicit loops over the facets' diagonals and their quads' sides.

    Examples
    --------
    >>> import trimesh
    >>> prism = trimesh.creation.cylinder(1.0, 2.0, sections=12)
    >>> bool(np.array_equal(facet_cells_explicit(prism.vertices, prism.faces), facet_cells(prism.vertices, prism.faces)))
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
    """The four cells each cell of a level splits into at the next (midpoint subdivision).

    With ``m_ij`` the new vertex on side ``q_i q_j`` and ``m`` the one on the
    diagonal, cell ``(q0, q1, q2, q3)`` gives ``(q0, m01, m, m30)``,
    ``(m01, q1, m12, m)``, ``(m, m12, q2, m23)`` and ``(m30, m, m23, q3)``:
    their first and third sides lie on the chords' halves or on the line
    ``m30 m m12`` across the cell, their second and fourth on the rulings'
    halves or on the line ``m01 m m23`` along them, and their first and
    third corners are joined by their diagonals (midpoint subdivision splits
    the two faces so). Column ``c`` and row
    ``r`` of a strip of ``R`` rows become columns ``2c, 2c + 1`` and rows
    ``2r, 2r + 1`` of ``2R``. A cell whose sides and diagonal are not all
    split (an adaptive level's) has no children.

    Parameters
    ----------
    cells : (nC, 8) int array
        As :func:`facet_cells` gives them.
    edges : (nE, 2) int array
        The level's split edges (lexicographic, as :attr:`nmr_lite.nmr.topology.Level.edges`):
        new vertex ``n_coarse + e`` on edge ``e``.
    n_coarse : int

    Returns
    -------
    (4 nC', 8) int64 array
        The children of the ``nC'`` cells split whole.

    Examples
    --------
    >>> cells = np.array([[0, 1, 2, 3, 0, 0, 0, 1]])  # a quad with diagonal 0-2, a strip of one row
    >>> edges = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [2, 3]])
    >>> child_cells(cells, edges, 4)[:, :7].tolist()
    [[0, 4, 5, 6, 0, 0, 0], [4, 1, 7, 5, 0, 1, 0], [5, 7, 2, 8, 0, 1, 1], [6, 5, 8, 3, 0, 0, 1]]
    >>> child_cells(cells, edges[[0, 1, 3, 4]], 4).shape  # side 0-3 not split: no children
    (0, 8)
    """
    cells, edges = np.asarray(cells, dtype=np.int64), np.asarray(edges, dtype=np.int64)
    q0, q1, q2, q3 = cells[:, :4].T
    sides = np.stack([edge_rows(edges, n_coarse, x, y) for x, y in ((q0, q1), (q1, q2), (q2, q3), (q3, q0))])
    across = edge_rows(edges, n_coarse, q0, q2)
    whole = np.all(sides >= 0, axis=0) & (across >= 0)
    (q0, q1, q2, q3, strip, column, row, rows), (m01, m12, m23, m30), m = (
        cells[whole].T, n_coarse + sides[:, whole], n_coarse + across[whole])
    children = ((q0, m01, m, m30, 0, 0), (m01, q1, m12, m, 1, 0), (m, m12, q2, m23, 1, 1), (m30, m, m23, q3, 0, 1))
    return np.concatenate([np.stack([a, b, c, d, strip, 2 * column + u, 2 * row + t, 2 * rows], axis=1)
                           for a, b, c, d, u, t in children]).reshape(-1, 8)


def _rim_neighbours(kind, piece, E, sides):
    """The vertices before and after each edge of a flat face's curved rim, along it: (nE, 2) int64, -1 elsewhere.

    A curved rim edge has a flat face on one side and a facet on the other.
    The vertex before it is the far end of the flat face's other boundary edge
    at its first vertex, after it the same at its second, if both of those
    are curved rim edges too (:func:`keep_to_pieces`).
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
    """The flat face of the part each face lies in: its label, -1 for none.

    The flat pieces of :func:`planar_pieces`, and where ``inherited`` gives a
    label (the flat face a face's parent lay in, a level before), that one:
    rule 4 keeps a flat face in its plane, so its subfaces stay a flat face
    at every level, however thin. Read again, a sliver's normal is only as
    good as its width allows (far from the origin, 1e-9 of the extent in
    position turns a 1:1,000 sliver's normal by 1e-6, the tolerance), and a
    flat face could fall apart into pieces.

    Parameters
    ----------
    P : (nV, 3) float array
    F : (nF, 3) int array
    inherited : (nF,) int array, optional
        A flat face's label per face, -1 for none.
    tolerance : float

    Returns
    -------
    (nF,) int64 array
        The inherited labels, then the flat pieces found on faces without
        one, labelled after them.

    Examples
    --------
    >>> import trimesh
    >>> box = trimesh.creation.box()  # six sides of two triangles
    >>> flat_labels(box.vertices, box.faces).tolist() == planar_pieces(box.vertices, box.faces)[1].tolist()
    True
    >>> labels = flat_labels(box.vertices, box.faces, inherited=np.full(12, 7))  # told: one flat face
    >>> sorted(set(labels.tolist()))
    [7]
    """
    P, F = np.asarray(P, dtype=np.float64), np.asarray(F, dtype=np.int64)
    kind, piece, _ = _pieces(P, F, tolerance)[:3]
    return _flat_labels(kind, piece, inherited)


def _flat_labels(kind, piece, inherited):
    """:func:`flat_labels` from :func:`_pieces`' kinds and pieces."""
    found = np.where(kind == FLAT, piece, -1).astype(np.int64)
    if inherited is None:
        return found
    inherited = np.asarray(inherited, dtype=np.int64)
    return np.where(inherited >= 0, inherited, np.where(found >= 0, inherited.max(initial=-1) + 1 + found, -1))


CAD_RULES = ("planar-faces", "faceted-cylinders", "curved-rims")
"""The names of the CAD rules: flat faces and creases kept, ruled strips along their rulings, rims by the four-point scheme."""


def keep_to_pieces(P, F, edges, offsets, cells=None, flats=None, *, rules=CAD_RULES):
    """Rule 4: the offsets of new vertices on the edges between planar pieces, kept to their planes.

    For the new vertex on edge ``(a, b)`` with faces ``f`` and ``g``
    (:func:`planar_pieces`):

    * offset 0 if both are flat (inside a flat face, where midpoint
      subdivision is exact, or on a crease between two), or on a ruling
      (a side ``q1 q2`` or ``q3 q0`` of a cell, :func:`facet_cells`, or an
      edge between two facets that are no cells); a chord two cells of two
      strips share (a cylinder's edge to its chamfer) is the network's;
    * on a flat face's curved rim (a flat face on one side, a facet on the
      other, and so on the rim's edges before and after it): the four-point
      scheme along the rim, ``(9 (a + b) - (p + q)) / 16`` with ``p`` and
      ``q`` the rim's vertices before ``a`` and after ``b``. The rim is a
      plane curve the one-ring does not show: the flat face's triangulation
      dominates the network's input there;
    * on any other edge of a flat face (a crease to a free face, the end of a
      rim, a boundary): the offset without its part along the face's normal;
    * in a strip of cells: a chord inside it at ``(1 - t) a + t b`` between
      the new vertices ``a, b`` on its end chords (``t = row / rows``), a
      diagonal at the mean of its cell's two chords'. The strip stays the
      ruled surface between its two end curves: a cylinder's or cone's side
      between its caps' rims.

    Everything else keeps its offset: a mesh without planar pieces (a smooth
    surface) gets ``offsets`` back unchanged.

    Parameters
    ----------
    P : (nV, 3) float tensor
        The coarse positions.
    F : (nF, 3) int array
        The coarse faces.
    edges : (nS, 2) int array
        The edges that get a new vertex, ``a < b`` (every edge of ``F``, or
        the split edges of an adaptive level).
    offsets : (nS, 3) float tensor
        Each new vertex's position minus its edge's midpoint.
    cells : (nC, 8) int array, optional
        The cells of this level, followed from the input by :func:`child_cells`
        (a refined cell is a facet that is not planar); found on ``(P, F)`` if
        omitted. Their faces are facets, each cell a piece of its own.
    flats : (nF,) int array, optional
        The flat face each face's parent lay in, a level before (-1 for
        none; :func:`flat_labels`' ``inherited``): faces with a label stay
        flat faces, the others are read on ``(P, F)``. All are read if
        omitted.

    rules : sequence of str
        Names of :data:`CAD_RULES` to apply; all by default.

    Returns
    -------
    offsets : (nS, 3) float tensor
    flats : (nF,) int64 array
        The labels of :func:`flat_labels` this level used, for the next level's ``flats``.

    Examples
    --------
    >>> import trimesh
    >>> box = trimesh.creation.box()
    >>> E = edge_topology(box.faces)[0]
    >>> offsets = torch.ones(len(E), 3, dtype=torch.float64)
    >>> kept, _ = keep_to_pieces(torch.as_tensor(box.vertices), box.faces, E, offsets)
    >>> int((kept.abs().sum(dim=1) == 0).sum()), len(E)  # every edge of a box: its creases and its sides' diagonals
    (18, 18)
    """
    F, edges = np.asarray(F, dtype=np.int64), np.asarray(edges, dtype=np.int64)
    kind, piece, normal, E, sides = _pieces(P.detach().cpu().numpy().astype(np.float64), F, PLANAR_TOLERANCE)
    if "faceted-cylinders" not in rules:
        cells = np.zeros((0, 8), dtype=np.int64)
    cells = _cells(F, kind, piece, E, sides) if cells is None else np.asarray(cells, dtype=np.int64)
    used = None if flats is None else _flat_labels(kind, piece, flats)
    pieces = Pieces(kind, piece, normal, E, sides)
    kept = _kept(P, F, edges, offsets, cells=cells, flats=used, pieces=pieces, rules=rules)
    return kept, (_flat_labels(kind, piece, None) if used is None else used)


class Pieces(NamedTuple):
    """A mesh's planar pieces as :func:`planar_pieces` reads them, with its edges.

    Attributes
    ----------
    kind : (nF,) int array
        :data:`FREE`, :data:`FACET` or :data:`FLAT` per face.
    piece : (nF,) int array
        The piece each face lies in.
    normal : (nF, 3) float array
        The unit normal of each face's piece.
    E : (nE, 2) int array
        The mesh's edges, ``a < b``.
    sides : (nE, 2) int array
        The faces on either side of each edge (-1 on a boundary).

    Examples
    --------
    >>> import trimesh
    >>> box = trimesh.creation.box()
    >>> len(Pieces(*_pieces(box.vertices, box.faces, PLANAR_TOLERANCE)).E)
    18
    """

    kind: np.ndarray
    piece: np.ndarray
    normal: np.ndarray
    E: np.ndarray
    sides: np.ndarray


def _kept(P, F, edges, offsets, *, cells, flats, pieces, rules):
    """:func:`keep_to_pieces` on the pieces read: the offsets."""
    kind, piece, normal, E, sides = pieces
    planar, rims = "planar-faces" in rules, "curved-rims" in rules
    n = len(P)
    q0, q1, q2, q3 = cells[:, :4].T
    diagonal = edge_rows(E, n, q0, q2)
    in_cell = np.full(len(F), -1)
    in_cell[sides[diagonal[diagonal >= 0]].ravel()] = np.repeat(np.flatnonzero(diagonal >= 0), 2)
    if flats is not None:  # the flat faces followed from the input: labels apart from every other
        kind = np.where(flats >= 0, FLAT, np.where(kind == FLAT, FREE, kind))
        piece = np.where(flats >= 0, len(F) + len(cells) + flats, piece)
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
    if not (still.any() or in_f.any() or in_g.any() or len(cells) or len(curve)):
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
    """:func:`keep_to_pieces`' last step: each strip's inner chords and its cells' diagonals, linear along the rulings.

    The new vertex on a chord inside a strip (row ``r > 0`` of ``R``, at
    ``t = r / R``) goes to ``(1 - t) a + t b``, ``a`` and ``b`` the new
    vertices on the strip's end chords in its column; then each cell's
    diagonal vertex to the mean of its two chords'.
    """
    q0, q1, q2, q3, strip, column, row, rows = cells.T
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
