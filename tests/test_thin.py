"""Thin triangles and planar neighbourhoods: what every shipped model guarantees on CAD-like meshes.

Shapes where midpoint subdivision is exact or nearly so (``benchmarks/bench_thin.py``
builds them and prints the figures; ``docs/reference.md``, "Thin triangles and
planar neighbourhoods", explains the rules behind them):

* a planar fan of slivers (aspect up to 1:1,000), in any orientation, stays in
  its plane to 1e-9 of its extent after 3 levels, open (``nmr-open``) and
  closed (a flat mesh with a fan beneath it, every NMR model): guaranteed by
  the flat-ring rule, whatever the weights; ``ns-fish`` keeps planes planar
  off the slivers (a turned grid) and on axis-aligned ones;
* a box ``L x 1 x 1``, ``L = 1 ... 10,000``, stays that box to 1e-6 of its
  half-width: its sides are flat faces of the part meeting at 90 degrees,
  and rule 4 (planar pieces) keeps every crease's new vertex at its
  midpoint and every side's in its plane;
* flat grids keep their rims straight to 1% of the edge length;
* a faceted cylinder: rule 4 keeps the caps planar and level 1 on the prism,
  but from level 2 on the side overshoots with every shipped model (a style
  learned from smooth shapes), so that check is an expected failure, strict,
  naming what it measured;
* the planar pieces themselves: the vectorized and the loop version agree,
  on CAD parts, boxes, prisms and smooth meshes (no piece at all), whatever
  the pose and the scale.

Neural subdivision (``ns-fish``) is not scale-equivariant (the paper's Sec. 3):
its offsets are absolute, so no local rule bounds them by a cross-section; its
box and rim checks are expected failures too.
"""

from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh
from scipy.spatial.transform import Rotation

from benchmarks.bench_thin import (
    box,
    box_half_width,
    cylinder,
    cylinder_figures,
    fan,
    flat_figures,
    flat_shapes,
    grid,
    pillow,
)
from nmr_lite.api import refine
from nmr_lite.checkpoints.format import PRETRAINED, load_checkpoint, warm_start
from nmr_lite.nmr.connectivity import edge_rows, edge_topology
from nmr_lite.rules.domain import FilterDomain, checked_domain, extend_filter
from nmr_lite.mesh.io import load_mesh
from nmr_lite.nmr.model import NMR, Refined
from nmr_lite.baselines.neural_subdivision import NeuralSubdivision
from nmr_lite.rules.cad import (
    FACET,
    FLAT,
    FREE,
    child_cells,
    facet_cells,
    facet_cells_explicit,
    keep_to_pieces,
    planar_pieces,
    planar_pieces_explicit,
)
from nmr_lite.nmr.topology import subdivision_levels

MODELS = list(PRETRAINED)
DATA = Path(__file__).resolve().parents[1] / "data_small" / "test"
ASPECTS = (1, 10, 100, 1_000, 10_000)


def model(name):
    return load_checkpoint(name)


def rotated_plane_error(name, V, F, seed):
    """Largest distance from the mesh's plane after 3 levels, the flat mesh turned and moved, over its extent."""
    R = Rotation.random(random_state=seed).as_matrix()
    offset = np.random.default_rng(seed).normal(size=3) * 10
    P = refine(V @ R.T + offset, F, 3, model=model(name))[-1][0]
    normal = R[:, 2]  # the plane z = 0, turned
    return np.abs((P - offset) @ normal).max() / np.ptp(V, axis=0).max()


@pytest.mark.parametrize("name", MODELS)
def test_a_planar_fan_of_slivers_stays_in_its_plane(name, request):
    if name == "ns-fish":
        request.applymarker(pytest.mark.xfail(strict=True, reason="neural subdivision's displacements are absolute: "
                                              "a plane turned off the axes is bent by rounding (1e-10 of a 1:1,000 "
                                              "sliver) about as much as the flattest half-flap it was trained on (2e-8), "
                                              "so its flat rule cannot tell the two apart; see the grid test below"))
    V, F = fan()
    assert np.ptp(V[1:, 1]) / np.diff(V[1:, 1]).min() > 300  # slivers: 1,000 times longer than the thinnest is wide
    shapes = [pillow(V, F)] + ([(V, F)] if getattr(model(name), "boundary", False) else [])
    for Vs, Fs in shapes:
        errors = [rotated_plane_error(name, Vs, Fs, seed) for seed in (0, 1)]
        print(f"{name}: {len(Fs)} faces, distance from the plane after 3 levels {max(errors):.2g} of the extent")
        assert max(errors) < 1e-9


def test_neural_subdivision_keeps_a_turned_grid_in_its_plane():
    V, F = pillow(*grid())
    errors = [rotated_plane_error("ns-fish", V, F, seed) for seed in (0, 1)]
    print(f"ns-fish: a turned grid is {max(errors):.2g} of its extent off its plane after 3 levels")
    assert max(errors) < 1e-9


@pytest.mark.parametrize("name", MODELS)
def test_flat_grids_stay_flat(name):
    for label, (V, F, loop, is_open) in flat_shapes().items():
        if is_open and not getattr(model(name), "boundary", False):
            continue
        z = max(z for z, _ in flat_figures(model(name), V, F, loop))
        assert z < 1e-9, f"{label}: {z:.3g} out of the plane"


@pytest.mark.parametrize("name", MODELS)
def test_flat_grids_keep_their_rims_straight(name, request):
    if name == "ns-fish":
        request.applymarker(pytest.mark.xfail(strict=True, reason="neural subdivision moves rims by absolute offsets "
                                              "(0.037 on a unit grid, 22% of an edge): not scale-equivariant"))
    edge = 1 / 6  # grid(6)
    for label, (V, F, loop, is_open) in flat_shapes().items():
        if label.startswith("fan") or (is_open and not getattr(model(name), "boundary", False)):
            continue
        drift = max(d for _, d in flat_figures(model(name), V, F, loop))
        print(f"{name} {label}: rim drift {drift:.2g} ({drift / edge:.2%} of an edge)")
        assert drift < 0.01 * edge


@pytest.mark.parametrize("name", MODELS)
def test_a_box_keeps_its_cross_section_at_every_aspect_ratio(name, request):
    if name == "ns-fish":
        request.applymarker(pytest.mark.xfail(strict=True, reason="neural subdivision's offsets are absolute (not "
                                              "scale-equivariant): a 10,000 x 1 x 1 box's half-width reaches about 1,500"))
    widths = {L: max(box_half_width(model(name), *box(float(L)))) for L in ASPECTS}
    widths["100, 192 faces"] = max(box_half_width(model(name), *box(100.0, 2)))
    print(name, "half-width (0.5 as made):", {k: round(w, 3) for k, w in widths.items()})
    # the sides are flat faces of the part meeting at 90 degrees: rule 4 keeps every crease's new vertex at its
    # midpoint and every face's in its plane, so the box stays the box it was (measured: 0.5 to rounding)
    assert max(abs(w - 0.5) for w in widths.values()) <= 1e-6


@pytest.mark.parametrize("name", MODELS)
def test_a_faceted_cylinders_new_vertices_move_toward_the_cylinder(name, request):
    if name == "ns-fish":
        request.applymarker(pytest.mark.xfail(strict=True, reason="neural subdivision has no rule 4: it bulges the caps "
                                              "(0.25-0.29 of the radius) and its side overshoots by 10 sagittas (24 segments)"))
    for segments in (12, 24):
        rows = cylinder_figures(model(name), segments)
        print(name, segments, rows)
        sagitta = 1 - np.cos(np.pi / segments)
        assert max(r["cap"] for r in rows) < 1e-9
        assert max(r["over"] for r in rows) < 0.1 * sagitta
        assert max(r["away"] for r in rows) == 0.0  # no side vertex ends farther from it than the midpoint it left


# ---------------------------------------------------------------------------
# the rules themselves


def _partition(piece):
    """A labelling's partition of the faces, independent of the labels."""
    return sorted(map(tuple, (np.flatnonzero(piece == p).tolist() for p in np.unique(piece))))


@pytest.fixture(scope="module")
def piece_meshes():
    prism = trimesh.creation.cylinder(1.0, 2.0, sections=12)
    sphere = trimesh.creation.icosphere(2)
    V, F = load_mesh(Path(__file__).resolve().parents[1] / "data_small" / "test_cad" / "plate_coarse.ply")
    shaft = load_mesh(Path(__file__).resolve().parents[1] / "data_small" / "test_cad" / "shaft_coarse.ply")
    return {"box": box(100.0), "prism": (prism.vertices, prism.faces), "plate": (V, F), "shaft": shaft,
            "sphere": (sphere.vertices, sphere.faces), "blob": load_mesh(DATA / "blob_coarse.ply")}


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


def test_rule_4_keeps_offsets_to_the_planes_and_leaves_smooth_meshes_alone(piece_meshes):
    V, F = piece_meshes["prism"]
    E = edge_topology(F)[0]
    rng = np.random.default_rng(0)
    offsets = torch.as_tensor(rng.normal(size=(len(E), 3)))
    kept = keep_to_pieces(torch.as_tensor(V), F, E, offsets).numpy()
    alpha = 2 * np.pi / 12
    four_point = 9 / 8 * np.cos(alpha / 2) - 1 / 8 * np.cos(3 * alpha / 2)  # the scheme's new radius on a 12-gon
    rims = 0
    for e, (a, b) in enumerate(E):
        new = 0.5 * (V[a] + V[b]) + kept[e]
        if V[a, 2] == V[b, 2] and min(np.hypot(*V[a, :2]), np.hypot(*V[b, :2])) > 0.5:  # a rim chord: four-point
            angle = np.arctan2(V[a, 1] + V[b, 1], V[a, 0] + V[b, 0])
            assert np.allclose(new, [four_point * np.cos(angle), four_point * np.sin(angle), V[a, 2]], atol=1e-12)
            rims += 1
        elif V[a, 2] == V[b, 2] or np.allclose(V[a, :2], V[b, :2]):  # inside a cap, or a ruling: at its midpoint
            assert np.abs(kept[e]).max() == 0.0
        else:  # a cell's diagonal: at the mean of the new vertices on its two chords
            quad = set(F[np.any(F == a, axis=1) & np.any(F == b, axis=1)].ravel().tolist())  # its four corners
            chords = [c for c, (x, y) in enumerate(E) if {x, y} <= quad and V[x, 2] == V[y, 2]]
            ends = [0.5 * (V[E[c, 0]] + V[E[c, 1]]) + kept[c] for c in chords]
            assert len(chords) == 2 and np.allclose(new, 0.5 * (ends[0] + ends[1]), atol=1e-12)
    assert rims == 24
    V, F = piece_meshes["blob"]
    E = edge_topology(F)[0]
    offsets = torch.as_tensor(rng.normal(size=(len(E), 3)))
    assert keep_to_pieces(torch.as_tensor(V), F, E, offsets) is offsets


@pytest.mark.parametrize("name", ["box", "prism", "plate", "shaft", "sphere", "blob"])
def test_facet_cells_and_their_loop_twin_agree_in_any_pose(piece_meshes, name):
    V, F = piece_meshes[name]
    cells = facet_cells(V, F)
    assert np.array_equal(cells, facet_cells_explicit(V, F))
    R = Rotation.random(random_state=2).as_matrix()
    assert np.array_equal(facet_cells(1e3 * V @ R.T - 1e5, F), cells)  # a thousand times the size, turned, far away
    # the shaft: 66 quads between two rulings, 56 of them sharing a third side with another facet
    expected = {"box": 0, "prism": 12, "plate": 5 * 14, "shaft": 66, "sphere": 0, "blob": 0}[name]
    assert len(cells) == expected
    E = edge_topology(F)[0]
    assert np.array_equal(cells[:, 4:], np.c_[np.arange(len(cells)), np.zeros((len(cells), 2), dtype=int), np.ones(len(cells), dtype=int)])
    for q in cells[:, :4]:  # chords q0 q1, q2 q3 and rulings q1 q2, q3 q0 are edges, and one diagonal is
        assert np.all(edge_rows(E, len(V), q, np.roll(q, -1)) >= 0)
        assert (edge_rows(E, len(V), q[[0, 1]], q[[2, 3]]) >= 0).tolist() == [True, False]  # the diagonal: q0 q2


@pytest.mark.parametrize("name", ["nmr-open", "nmr-fish"])
def test_a_cylinders_cells_stay_cells_and_its_rulings_straight_at_every_level(name):
    V, F = cylinder(12)
    net = model(name)
    state, faces = net.initial_state(torch.as_tensor(V), F), F
    assert isinstance(state, Refined) and len(state.cells) == 12
    homes = refine(V, F, 3, method="midpoint")
    for l, level in enumerate(subdivision_levels(F, 3), 1):
        q, n = state.cells, len(state.positions)
        with torch.no_grad():
            state = net.refine_level(state, faces, level)
        faces, P = level.faces, state.positions.numpy()
        chord_a, chord_b, first, second = (n + edge_rows(level.edges, n, q[:, i], q[:, j])
                                           for i, j in ((0, 1), (2, 3), (0, 2), (1, 3)))
        across = np.maximum(first, second)  # the diagonal's new vertex (the other is n - 1)
        assert np.abs(P[across] - 0.5 * (P[chord_a] + P[chord_b])).max() < 1e-12
        H = homes[l - 1][0]  # where midpoint subdivision puts each vertex: a coarse ruling's stay on it
        on_ruling = np.abs(np.hypot(H[:, 0], H[:, 1]) - 1.0) < 1e-12
        assert np.abs(P[on_ruling] - H[on_ruling]).max() < 1e-12
        assert len(state.cells) == 12 * 4**l
        E = edge_topology(faces)[0]
        for i, j in ((0, 1), (1, 2), (2, 3), (3, 0)):  # every side of every cell is an edge of the level
            assert np.all(edge_rows(E, len(P), state.cells[:, i], state.cells[:, j]) >= 0)


@pytest.mark.parametrize("part", ["plate", "shaft"])
def test_a_cad_part_refines_alike_turned_tiny_huge_and_far_away(part):
    # rule 4 follows the input's flat faces and cells through the levels: far away, where rounding turns a sliver's
    # normal by about the planar tolerance, a flat face must not fall apart into pieces (measured: within 5.5e-9)
    V, F = load_mesh(Path(__file__).resolve().parents[1] / "data_small" / "test_cad" / f"{part}_coarse.ply")
    levels = refine(V, F, 3, model=model("nmr-open"))
    extent = np.ptp(V, axis=0).max()
    for seed, (scale, offset) in enumerate(((1e-3, 1e4), (1e3, -1e2), (1.0, 1e6))):
        R = Rotation.random(random_state=seed).as_matrix()
        moved = refine(scale * V @ R.T + offset, F, 3, model=model("nmr-open"))
        for (Pm, Fm), (P0, F0) in zip(moved, levels):
            assert np.array_equal(Fm, F0)
            assert np.abs(Pm - (scale * P0 @ R.T + offset)).max() < 1e-6 * scale * extent


def test_child_cells_split_a_cell_in_four_that_tile_it():
    cells = np.array([[0, 1, 2, 3, 0, 0, 0, 1]])
    F = np.array([[0, 1, 2], [0, 2, 3]])
    level = subdivision_levels(F, 1)[0]
    children = child_cells(cells, level.edges, 4)
    assert children.shape == (4, 8)
    assert sorted(map(tuple, children[:, 5:7].tolist())) == [(0, 0), (0, 1), (1, 0), (1, 1)]  # columns, rows
    assert np.all(children[:, 7] == 2)  # of a strip of two rows
    # each child is two of the level's faces, and the four children are all of them
    faces = {tuple(sorted(f)) for f in level.faces.tolist()}
    covered = set()
    for q in children[:, :4].tolist():
        halves = [tuple(sorted(t)) for t in ((q[0], q[1], q[2]), (q[0], q[2], q[3]), (q[1], q[2], q[3]), (q[0], q[1], q[3]))]
        inside = [t for t in halves if t in faces]
        assert len(inside) == 2
        covered |= set(inside)
    assert covered == faces


def test_inside_the_domain_the_shipped_filter_is_the_trained_one():
    # a smooth unseen shape never leaves nmr-mix's domain: its refinement is the trained network's, bit for bit
    net = model("nmr-mix")
    plain = NMR(**{k: v for k, v in net.config.items() if k != "domain"})
    plain.load_state_dict(net.state_dict())
    V, F = load_mesh(DATA / "blob_coarse.ply")
    a, b = refine(V, F, 2, model=net)[-1][0], refine(V, F, 2, model=plain.eval())[-1][0]
    assert np.array_equal(a, b)


def test_each_rule_acts_only_outside_the_domain():
    net = lambda X, used: torch.stack([X[:, :, 0].sum(1), X[:, :, 1].sum(1), X[:, :, 2].sum(1) + 1.0], 1)
    domain = FilterDomain((1.0,) * 9, thinnest=0.1, flattest=0.01)
    X = torch.zeros(1, 6, 9, dtype=torch.float64)
    X[0, :, 0:3] = torch.tensor([0.5, 0.4, 0.2], dtype=torch.float64)  # inside: the filter itself
    assert torch.equal(extend_filter(net, X, None, domain, 9), net(X, None))
    thin = X.clone()
    thin[0, :, 1:3] *= 0.01  # 100 times thinner: 22 times thinner than the thinnest
    r = extend_filter(net, thin, None, domain, 9)
    stretched = thin.clone()
    stretched[0, :, 1:3] /= torch.linalg.vector_norm(thin[0, 0, 1:3]) / 0.1
    expected = net(stretched, None)
    expected[:, 1:] *= torch.linalg.vector_norm(thin[0, 0, 1:3]) / 0.1
    assert torch.allclose(r, expected)
    far = X.clone()
    far[0, :, 0] = 4.0  # four times beyond the bound: clipped, and faded by 4
    assert torch.allclose(extend_filter(net, far, None, domain, 9), net(far.clamp(-1, 1), None) / 4)
    flat = X.clone()
    flat[0, :, 2] = 0.0  # a planar input: the +1 in z has no side to go to
    assert extend_filter(net, flat, None, domain, 9)[0, 2].item() == 0.0
    half = X.clone()
    half[0, :, 2] = 0.0075  # three quarters of the flattest: half of r_z stays
    assert torch.allclose(extend_filter(net, half, None, domain, 9)[0, 2], torch.tensor(0.5 * (6 * 0.0075 + 1.0), dtype=torch.float64))
    half[0, :, 2] = 0.005  # half the flattest, or flatter: none
    assert extend_filter(net, half, None, domain, 9)[0, 2].item() == 0.0
    # p+l1 (D = 21): the positions are vectors 1, 3 and 5 (z in columns 5, 11, 17), the Laplacians 0, 2, 4, 6
    net21 = lambda X, used: torch.stack([X[:, :, 3].sum(1), X[:, :, 4].sum(1), X[:, :, 2].sum(1) + 1.0], 1)
    walls = torch.zeros(1, 6, 21, dtype=torch.float64)
    walls[0, :, 3:5] = torch.tensor([0.5, 0.4], dtype=torch.float64)
    walls[0, :, [2, 8, 14, 20]] = 0.3  # a planar one-ring whose Laplacians leave its plane (a CAD face's walls)
    domain21 = FilterDomain((1.0,) * 21, thinnest=0.1, flattest=0.01)
    assert extend_filter(net21, walls, None, domain21, 21)[0, 2].item() == 0.0
    walls[0, :, 11] = 0.3  # v_k off the plane: not planar, the filter's r_z
    assert extend_filter(net21, walls, None, domain21, 21)[0, 2].item() == net21(walls, None)[0, 2].item()


def test_a_domain_is_checked_and_saved_only_when_set():
    assert "domain" not in NMR().config and NMR().domain is None
    for bad, message in (({"bound": [1.0] * 33, "thinnest": 0.1}, "fields"),
                         ({"bound": [1.0] * 9, "thinnest": 0.1, "flattest": 0.01}, "33 positive"),
                         ({"bound": [1.0] * 33, "thinnest": -1.0, "flattest": 0.01}, "thinnest")):
        with pytest.raises(ValueError, match=message):
            NMR(domain=bad)
    with pytest.raises(ValueError, match="vertex features"):
        NMR(features="meshcnn", domain={"bound": [1.0] * 5, "thinnest": 0.1, "flattest": 0.01})
    assert checked_domain(model("nmr-open").domain._asdict(), 33) == model("nmr-open").domain


def test_every_shipped_model_has_its_domain_and_the_authors_have_none(official):
    for name in MODELS:
        net = model(name)
        assert (net.domain if isinstance(net, NMR) else net.flattest) is not None, name
    thingi = load_checkpoint(official / "ckpt" / "thingi10k_netparams.dat")
    assert thingi.domain is None and "domain" not in thingi.config


def test_warm_start_from_a_model_with_a_domain_does_not_copy_it():
    started = warm_start(NMR(boundary=True), "nmr-mix")
    assert started.domain is None and "domain" not in started.config


def test_neural_subdivision_keeps_planes_planar_by_its_flat_rule():
    plain = NeuralSubdivision(hidden=16, latent=8)
    flat = NeuralSubdivision(hidden=16, latent=8, flattest=1e-3)
    flat.load_state_dict(plain.state_dict())
    V, F = pillow(*grid(4))
    with torch.no_grad():
        P_plain = plain(torch.as_tensor(V), F, levels=2)[-1]
        P_flat = flat(torch.as_tensor(V), F, levels=2)[-1]
    assert P_plain[:, 2].abs().max() > 1e-4  # an untrained network leaves the plane
    assert P_flat[:, 2].abs().max() < 1e-12
    with pytest.raises(ValueError, match="flattest"):
        NeuralSubdivision(flattest=0.0)
