"""The CAD rules (:mod:`nmr_lite.rules.cad`): planar pieces, facet cells, flat labels, and offsets kept to them.

The vectorized functions and their loop twins agree, on CAD parts, boxes,
prisms and smooth meshes (no piece at all), whatever the pose and the scale.
:func:`keep_to_pieces` keeps a prism's caps, rims, rulings and cells, leaves a
smooth mesh alone, and each CAD rule, turned on alone, changes only the new
vertices it is about: ``"planar-faces"`` those inside and on the edges of flat
faces, ``"faceted-cylinders"`` the rulings and the cells' diagonals,
``"curved-rims"`` the edges between a flat face and a facet.
"""

from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh
from scipy.spatial.transform import Rotation

from nmr_lite.api import refine
from nmr_lite.mesh.io import load_mesh
from nmr_lite.nmr.connectivity import edge_rows, edge_topology
from nmr_lite.nmr.topology import subdivision_levels
from nmr_lite.rules.cad import (
    CAD_RULES,
    FACET,
    FLAT,
    FREE,
    Cells,
    child_cells,
    edge_faces,
    facet_cells,
    facet_cells_explicit,
    flat_labels,
    keep_to_pieces,
    planar_pieces,
    planar_pieces_explicit,
)

ROOT = Path(__file__).resolve().parents[1]


def _same_cells(a, b):
    """Whether two :class:`Cells` hold the same cells in the same order, field by field."""
    return a._fields == b._fields and all(np.array_equal(x, y) and x.dtype == y.dtype for x, y in zip(a, b))


def _partition(piece):
    """A labelling's partition of the faces, independent of the labels."""
    return sorted(map(tuple, (np.flatnonzero(piece == p).tolist() for p in np.unique(piece))))


@pytest.fixture(scope="module")
def piece_meshes():
    box = trimesh.creation.box(extents=(100.0, 1.0, 1.0))
    prism = trimesh.creation.cylinder(1.0, 2.0, sections=12)
    sphere = trimesh.creation.icosphere(2)
    return {"box": (box.vertices, box.faces), "prism": (prism.vertices, prism.faces),
            "plate": load_mesh(ROOT / "data_small" / "test_cad" / "plate_coarse.ply"),
            "shaft": load_mesh(ROOT / "data_small" / "test_cad" / "shaft_coarse.ply"),
            "sphere": (sphere.vertices, sphere.faces), "blob": load_mesh(ROOT / "data_small" / "test" / "blob_coarse.ply")}


@pytest.mark.parametrize("name", ["box", "prism", "plate", "sphere", "blob"])
def test_planar_pieces_and_their_loop_twin_agree_in_any_pose(piece_meshes, name):
    V, F = piece_meshes[name]
    kind, piece, _ = planar_pieces(V, F)
    kind_loop, piece_loop, _ = planar_pieces_explicit(V, F)
    assert np.array_equal(kind, kind_loop) and _partition(piece) == _partition(piece_loop)
    R = Rotation.random(random_state=1).as_matrix()
    moved = planar_pieces(1e-3 * V @ R.T + 1e4, F)  # a thousandth the size, turned, far from the origin
    assert np.array_equal(moved[0], kind) and _partition(moved[1]) == _partition(piece)
    counts = {k: int((kind == k).sum()) for k in (FREE, FACET, FLAT)}
    expected = {"box": {FREE: 0, FACET: 0, FLAT: 12}, "prism": {FREE: 0, FACET: 24, FLAT: 24},
                "sphere": {FREE: 320, FACET: 0, FLAT: 0}, "blob": {FREE: len(F), FACET: 0, FLAT: 0}}
    if name in expected:
        assert counts == expected[name]
    else:  # the plate: its top, bottom and four sides are flat, its five holes' walls facets (14 quads each)
        assert counts[FREE] == 0 and counts[FACET] == 5 * 14 * 2 and len(np.unique(piece[kind == FLAT])) == 6


@pytest.mark.parametrize("name", ["box", "prism", "plate", "shaft", "sphere", "blob"])
def test_facet_cells_and_their_loop_twin_agree_in_any_pose(piece_meshes, name):
    V, F = piece_meshes[name]
    cells = facet_cells(V, F)
    assert isinstance(cells, Cells) and all(x.dtype == np.int64 and x.shape == cells.q0.shape for x in cells)
    assert _same_cells(cells, facet_cells_explicit(V, F))
    R = Rotation.random(random_state=2).as_matrix()
    assert _same_cells(facet_cells(1e3 * V @ R.T - 1e5, F), cells)  # a thousand times the size, turned, far away
    # the shaft: 66 quads between two rulings, 56 of them sharing a third side with another facet
    expected = {"box": 0, "prism": 12, "plate": 5 * 14, "shaft": 66, "sphere": 0, "blob": 0}[name]
    n = len(cells.q0)
    assert n == expected
    E = edge_topology(F)[0]
    assert np.array_equal(cells.strip, np.arange(n)) and np.all(cells.column == 0) and np.all(cells.row == 0)
    assert np.all(cells.strip_rows == 1)
    for x, y in ((cells.q0, cells.q1), (cells.q2, cells.q3)):  # the chords
        assert np.all(edge_rows(E, len(V), x, y) >= 0)
    for x, y in ((cells.q1, cells.q2), (cells.q3, cells.q0)):  # the rulings
        assert np.all(edge_rows(E, len(V), x, y) >= 0)
    assert np.all(edge_rows(E, len(V), cells.q0, cells.q2) >= 0)  # the diagonal is q0 q2, not q1 q3
    assert not np.any(edge_rows(E, len(V), cells.q1, cells.q3) >= 0)


def test_child_cells_split_a_cell_in_four_that_tile_it():
    cells = Cells(*np.array([[0], [1], [2], [3], [0], [0], [0], [1]]))
    F = np.array([[0, 1, 2], [0, 2, 3]])
    level = subdivision_levels(F, 1)[0]
    children = child_cells(cells, level.edges, 4)
    assert isinstance(children, Cells) and all(x.shape == (4,) and x.dtype == np.int64 for x in children)
    assert sorted(zip(children.column.tolist(), children.row.tolist())) == [(0, 0), (0, 1), (1, 0), (1, 1)]
    assert np.all(children.strip == 0) and np.all(children.strip_rows == 2)  # of a strip of two rows
    # each child is two of the level's faces, and the four children are all of them
    faces = {tuple(sorted(f)) for f in level.faces.tolist()}
    covered = set()
    for q in zip(*(x.tolist() for x in (children.q0, children.q1, children.q2, children.q3))):
        halves = [tuple(sorted(t)) for t in ((q[0], q[1], q[2]), (q[0], q[2], q[3]), (q[1], q[2], q[3]), (q[0], q[1], q[3]))]
        inside = [t for t in halves if t in faces]
        assert len(inside) == 2
        covered |= set(inside)
    assert covered == faces
    assert all(len(x) == 0 for x in child_cells(cells, level.edges[[0, 1, 3, 4]], 4))  # side 0-3 not split: none
    assert _same_cells(child_cells(Cells.empty(), level.edges, 4), Cells.empty())


def test_flat_labels_are_the_flat_pieces_and_keep_what_they_inherit(piece_meshes):
    for name in ("box", "prism", "plate", "sphere"):
        V, F = piece_meshes[name]
        kind, piece, _ = planar_pieces(V, F)
        labels = flat_labels(V, F)
        assert np.array_equal(labels, np.where(kind == FLAT, piece, -1)), name
    V, F = piece_meshes["prism"]
    labels = flat_labels(V, F)
    assert len(np.unique(labels[labels >= 0])) == 2  # the two caps; the sides' facets have none
    inherited = np.full(len(F), -1)
    inherited[planar_pieces(V, F)[0] == FACET] = 3  # told: the sides lay in a flat face a level before
    told = flat_labels(V, F, inherited=inherited)
    assert np.all(told[inherited == 3] == 3)
    assert np.array_equal(told[inherited < 0], 4 + labels[inherited < 0])  # found ones labelled after the inherited


def prism_edges(V, E):
    """The prism's edges by kind: rim chords, edges inside a cap, rulings, cells' diagonals (bool masks)."""
    a, b = E.T
    level = V[a, 2] == V[b, 2]
    rim = level & (np.minimum(np.hypot(*V[a, :2].T), np.hypot(*V[b, :2].T)) > 0.5)
    ruling = np.all(np.isclose(V[a, :2], V[b, :2]), axis=1)
    return rim, level & ~rim, ruling, ~level & ~ruling


def four_point_rims(V, E, rim, new):
    """Whether the new vertices on the 12-gon's rim chords lie where the four-point scheme puts them."""
    alpha = 2 * np.pi / 12
    radius = 9 / 8 * np.cos(alpha / 2) - 1 / 8 * np.cos(3 * alpha / 2)  # the scheme's new radius on a 12-gon
    a, b = E[rim].T
    angle = np.arctan2(V[a, 1] + V[b, 1], V[a, 0] + V[b, 0])
    expected = np.stack([radius * np.cos(angle), radius * np.sin(angle), V[a, 2]], axis=1)
    return np.allclose(new[rim], expected, atol=1e-12)


def diagonals_at_their_chords_mean(V, F, E, diagonal, new):
    """Whether each cell's diagonal vertex lies at the mean of the new vertices on its two chords."""
    for e in np.flatnonzero(diagonal):
        a, b = E[e]
        quad = set(F[np.any(F == a, axis=1) & np.any(F == b, axis=1)].ravel().tolist())  # its four corners
        chords = [c for c, (x, y) in enumerate(E) if {x, y} <= quad and V[x, 2] == V[y, 2]]
        if len(chords) != 2 or not np.allclose(new[e], 0.5 * (new[chords[0]] + new[chords[1]]), atol=1e-12):
            return False
    return True


@pytest.fixture(scope="module")
def prism_offsets(piece_meshes):
    V, F = piece_meshes["prism"]
    E = edge_topology(F)[0]
    offsets = torch.as_tensor(np.random.default_rng(0).normal(size=(len(E), 3)))
    return V, F, E, offsets, 0.5 * (V[E[:, 0]] + V[E[:, 1]])


def test_the_cad_rules_keep_a_prisms_caps_rims_rulings_and_cells(prism_offsets):
    V, F, E, offsets, mid = prism_offsets
    kept, labels = keep_to_pieces(torch.as_tensor(V), F, E, offsets)
    rim, cap, ruling, diagonal = prism_edges(V, E)
    assert rim.sum() == 24 and diagonal.sum() == 12
    new = mid + kept.numpy()
    assert four_point_rims(V, E, rim, new)  # a rim chord: the four-point scheme along the rim
    assert np.abs(kept.numpy()[cap | ruling]).max() == 0.0  # inside a cap, or a ruling: at its midpoint
    assert diagonals_at_their_chords_mean(V, F, E, diagonal, new)
    assert np.array_equal(labels, flat_labels(V, F))  # the flat labels it read, for the next level


def test_planar_faces_alone_keeps_flat_faces_and_leaves_the_cylinder(prism_offsets):
    V, F, E, offsets, _ = prism_offsets
    kept, _ = keep_to_pieces(torch.as_tensor(V), F, E, offsets, rules=("planar-faces",))
    rim, cap, ruling, diagonal = prism_edges(V, E)
    assert np.abs(kept.numpy()[cap]).max() == 0.0  # inside a cap: at its midpoint
    assert np.abs(kept.numpy()[rim, 2]).max() == 0.0  # on a cap's edge: in its plane, nothing else taken away
    assert torch.equal(kept[rim, :2], offsets[rim, :2])
    assert torch.equal(kept[ruling | diagonal], offsets[ruling | diagonal])  # the strip's vertices: the network's


def test_faceted_cylinders_alone_keeps_the_strips_and_leaves_the_caps(prism_offsets):
    V, F, E, offsets, mid = prism_offsets
    kept, _ = keep_to_pieces(torch.as_tensor(V), F, E, offsets, rules=("faceted-cylinders",))
    rim, cap, ruling, diagonal = prism_edges(V, E)
    assert np.abs(kept.numpy()[ruling]).max() == 0.0  # a ruling: at its midpoint
    assert diagonals_at_their_chords_mean(V, F, E, diagonal, mid + kept.numpy())
    assert torch.equal(kept[rim | cap], offsets[rim | cap])  # the caps and their rims: the network's


def test_curved_rims_alone_moves_the_rims_and_nothing_else(prism_offsets, piece_meshes):
    V, F, E, offsets, mid = prism_offsets
    kept, _ = keep_to_pieces(torch.as_tensor(V), F, E, offsets, rules=("curved-rims",))
    rim, _, _, _ = prism_edges(V, E)
    assert four_point_rims(V, E, rim, mid + kept.numpy())
    assert torch.equal(kept[~rim], offsets[~rim])
    # the plate: every edge between a flat face and a facet (its holes' rims, 5 x 14 x 2), as with every rule
    V, F = piece_meshes["plate"]
    E, sides = edge_faces(F)
    kind = planar_pieces(V, F)[0]
    pair = np.sort(np.stack([kind[sides[:, 0]], np.where(sides[:, 1] >= 0, kind[np.maximum(sides[:, 1], 0)], FREE)]), 0)
    between = (pair[0] == FACET) & (pair[1] == FLAT)
    offsets = torch.as_tensor(np.random.default_rng(1).normal(size=(len(E), 3)))
    kept, _ = keep_to_pieces(torch.as_tensor(V), F, E, offsets, rules=("curved-rims",))
    changed = (kept != offsets).any(dim=1).numpy()
    assert changed.sum() == between.sum() == 140 and np.array_equal(changed, between)
    assert torch.equal(kept[changed], keep_to_pieces(torch.as_tensor(V), F, E, offsets)[0][changed])


def test_a_box_is_all_flat_faces_and_creases(piece_meshes):
    V, F = piece_meshes["box"]
    E = edge_topology(F)[0]
    offsets = torch.as_tensor(np.random.default_rng(0).normal(size=(len(E), 3)))
    for rules in (CAD_RULES, ("planar-faces",)):  # every crease's and every side's new vertex at its midpoint
        assert np.abs(keep_to_pieces(torch.as_tensor(V), F, E, offsets, rules=rules)[0].numpy()).max() == 0.0
    for rules in (("faceted-cylinders",), ("curved-rims",), ()):  # a box has no strip and no curved rim
        assert torch.equal(keep_to_pieces(torch.as_tensor(V), F, E, offsets, rules=rules)[0], offsets)


def test_a_smooth_mesh_is_left_alone(piece_meshes):
    V, F = piece_meshes["blob"]
    E = edge_topology(F)[0]
    offsets = torch.as_tensor(np.random.default_rng(0).normal(size=(len(E), 3)))
    kept, labels = keep_to_pieces(torch.as_tensor(V), F, E, offsets)
    assert kept is offsets and np.all(labels == -1)


@pytest.mark.parametrize("part", ["plate", "shaft"])
def test_a_cad_part_refines_alike_turned_tiny_huge_and_far_away(part):
    # the CAD rules follow the input's flat faces and cells through the levels: far away, where rounding turns a
    # sliver's normal by about the planar tolerance, a flat face must not fall apart into pieces (measured: within 5.5e-9)
    V, F = load_mesh(ROOT / "data_small" / "test_cad" / f"{part}_coarse.ply")
    levels = refine(V, F, 3, model="nmr-open")
    extent = np.ptp(V, axis=0).max()
    for seed, (scale, offset) in enumerate(((1e-3, 1e4), (1e3, -1e2), (1.0, 1e6))):
        R = Rotation.random(random_state=seed).as_matrix()
        moved = refine(scale * V @ R.T + offset, F, 3, model="nmr-open")
        for (Pm, Fm), (P0, F0) in zip(moved, levels):
            assert np.array_equal(Fm, F0)
            assert np.abs(Pm - (scale * P0 @ R.T + offset)).max() < 1e-6 * scale * extent
