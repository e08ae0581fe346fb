"""The rules layer (:mod:`nmr_lite.rules.layer`): one switch, and what the shipped models guarantee with their rules.

The switch, ``rules=``: ``"all"`` (the default) is every rule a checkpoint
records, ``"none"`` the network as published, bit for bit, names just those;
an unknown name, or a rule a network cannot apply, is refused by name.

With their rules, on CAD-like meshes where midpoint subdivision is exact or
nearly so (``benchmarks/bench_thin.py`` prints the figures; ``docs/reference.md``,
"Thin triangles and planar neighbourhoods", explains the rules):

* a planar fan of slivers (aspect up to 1:1,000), in any orientation, stays in
  its plane to 1e-9 of its extent after 3 levels, open (``nmr-open``,
  ``nmr-real``) and closed (a flat mesh with a fan beneath it, every NMR
  model): the flat-ring rule, whatever the weights. ``ns-fish`` keeps planes
  planar off the slivers (a turned grid), not on a turned fan of them;
* flat grids stay flat (every model) and keep their rims straight to 1% of
  an edge (every NMR model);
* a box ``L x 1 x 1``, ``L = 1 ... 10,000``, stays that box to 1e-6 of its
  half-width with every NMR model: its sides are flat faces of the part
  meeting at 90 degrees, and the CAD rules keep every crease's new vertex at
  its midpoint and every side's in its plane;
* a faceted cylinder (12 and 24 segments) keeps its caps planar, its side
  vertices within a tenth of a sagitta beyond the radius and none farther from
  the cylinder than the midpoint it left, with every NMR model; its cells
  stay cells and its rulings straight at every level.

Neural subdivision (``ns-fish``) is not scale-equivariant (the paper's Sec. 3):
its offsets are absolute, so no local rule bounds them by a cross-section, and
the CAD rules are NMR's. Its fan, rim, box and cylinder checks are expected
failures, strict, each naming what was measured.
"""

import functools
from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh
from scipy.spatial.transform import Rotation

from nmr_lite.api import refine
from nmr_lite.arguments import ArgumentError
from nmr_lite.baselines.neural_subdivision import NeuralSubdivision
from nmr_lite.checkpoints.format import load_checkpoint, save_checkpoint, warm_start
from nmr_lite.checkpoints.shipped import PRETRAINED
from nmr_lite.data.flat_shapes import box, cylinder, fan, flat_shapes, grid, pillow, segment_distance
from nmr_lite.data.shapes import sd_cylinder
from nmr_lite.mesh.checks import denormalize, normalize_unit_cube
from nmr_lite.mesh.io import load_mesh
from nmr_lite.nmr.connectivity import edge_rows, edge_topology
from nmr_lite.nmr.model import NMR
from nmr_lite.nmr.topology import subdivision_levels
from nmr_lite.rules.cad import CAD_RULES
from nmr_lite.rules.domain import FILTER_RULES
from nmr_lite.rules.layer import RULES, RuleState, Ruled, available_rules, select_rules, with_rules

MODELS = list(PRETRAINED)
ROOT = Path(__file__).resolve().parents[1]
ASPECTS = (1, 10, 100, 1_000, 10_000)
LEVELS = 3
SHIPPED_RULES = {name: RULES for name in MODELS} | {"ns-fish": ("flat-rings",)}


model = functools.lru_cache(load_checkpoint)  # a shipped model with its rules, loaded once


# ---------------------------------------------------------------------------
# the switch


def test_select_rules_reads_all_none_names_and_commas():
    shipped = model("nmr-open")
    assert select_rules("all", shipped.network, shipped.settings) == RULES
    assert select_rules("none", shipped.network, shipped.settings) == ()
    assert select_rules(["none"], shipped.network, shipped.settings) == ()
    assert select_rules(" curved-rims, thin-rings ", shipped.network, shipped.settings) == ("thin-rings", "curved-rims")
    assert select_rules(["flat-rings", "planar-faces"], shipped.network, shipped.settings) == ("flat-rings", "planar-faces")
    assert select_rules((), shipped.network, shipped.settings) == ()
    assert available_rules(NMR(), {}) == (CAD_RULES, ())  # the CAD rules need nothing recorded, "all" is none of them
    assert available_rules(NMR(features="meshcnn"), {}) == ((), ())


def test_an_unknown_rule_is_refused_by_name():
    V, F = trimesh.creation.icosphere(1).vertices, trimesh.creation.icosphere(1).faces
    calls = (lambda: select_rules("planar-faces,flat-faces", NMR(), {}), lambda: with_rules(NMR(), ["flat-faces"]),
             lambda: load_checkpoint("nmr-open", rules="flat-faces"), lambda: refine(V, F, 1, rules="flat-faces"))
    for call in calls:
        with pytest.raises(ArgumentError, match="unknown rule 'flat-faces'; choose 'all', 'none' or names of thin-rings"):
            call()
    for bad in (3, ["planar-faces", 3], None):
        with pytest.raises(ArgumentError, match="rules must be 'all', 'none' or a list of rule names"):
            select_rules(bad, NMR(), {})
    with pytest.raises(ArgumentError, match="rules= applies to the networks"):
        refine(V, F, 1, method="loop", rules="none")


def test_filter_rules_need_a_recorded_domain_and_the_cad_rules_any_nmr(tmp_path):
    save_checkpoint(tmp_path / "fresh.pt", NMR(boundary=True))  # fresh from training: no rules recorded
    assert isinstance(load_checkpoint(tmp_path / "fresh.pt"), NMR)  # "all" is no rule
    for rule in FILTER_RULES:
        with pytest.raises(ArgumentError, match=f"rule '{rule}' does not apply to .*fresh.pt: its checkpoint records "
                                                "no filter domain; it can apply planar-faces, faceted-cylinders, curved-rims"):
            load_checkpoint(tmp_path / "fresh.pt", rules=rule)
    for network in (NMR(), NMR(boundary=True), NMR(features="p", aggregation="max")):
        ruled = with_rules(network, CAD_RULES)
        assert isinstance(ruled, Ruled) and ruled.rules == CAD_RULES and ruled.domain is None
    assert load_checkpoint(tmp_path / "fresh.pt", rules="planar-faces").rules == ("planar-faces",)
    with pytest.raises(ArgumentError, match="rule 'planar-faces' does not apply to ns-fish: it has no such rule; "
                                            "it can apply flat-rings"):
        load_checkpoint("ns-fish", rules="planar-faces")
    with pytest.raises(ArgumentError, match="does not apply .* it can apply no rule"):
        with_rules(NMR(features="meshcnn"), "planar-faces")


def test_with_rules_none_is_the_network_itself_and_a_ruled_network_chooses_anew():
    shipped = model("nmr-open")
    assert with_rules(shipped, "none") is shipped.network
    assert with_rules(shipped.network, "none") is shipped.network
    some = with_rules(shipped, "planar-faces,flat-rings")
    assert some.rules == ("flat-rings", "planar-faces") and some.network is shipped.network
    assert some.settings == shipped.settings and some.domain == shipped.domain
    assert with_rules(some, "all").rules == RULES  # the rules of a Ruled network are chosen anew, from its settings
    assert some.name == "nmr-open" and some.boundary and some.metadata is shipped.metadata
    network = NMR().train()
    assert with_rules(network, "planar-faces").training and not with_rules(network.eval(), "planar-faces").training


def test_every_shipped_model_records_its_rules():
    for name in MODELS:
        shipped = model(name)
        assert isinstance(shipped, Ruled) and shipped.rules == SHIPPED_RULES[name], name
        assert set(shipped.settings) == ({"flattest"} if name == "ns-fish" else {"domain"}), name
        assert (shipped.domain is None) == (name == "ns-fish"), name
        bare = load_checkpoint(name, rules="none")
        assert type(bare) is type(shipped.network) and bare.name == name and bare.metadata == shipped.metadata


def test_the_authors_checkpoint_records_no_rules(official):
    thingi = load_checkpoint(official / "ckpt" / "thingi10k_netparams.dat")
    assert isinstance(thingi, NMR) and not hasattr(thingi, "domain")
    assert load_checkpoint(official / "ckpt" / "thingi10k_netparams.dat", rules=CAD_RULES).rules == CAD_RULES
    with pytest.raises(ArgumentError, match="records no filter domain"):
        load_checkpoint(official / "ckpt" / "thingi10k_netparams.dat", rules="thin-rings")


def network_alone(network, V, F, levels):
    """The finest level of ``network`` called on the mesh in the unit cube, outside :func:`refine`."""
    Vn, offset, scale = normalize_unit_cube(V)
    with torch.no_grad():
        P = network(torch.as_tensor(Vn), F, levels)[-1]
    return denormalize(P.numpy(), offset, scale)


@pytest.mark.parametrize("name", MODELS)
def test_rules_none_is_the_network_as_published_and_all_the_default(name):
    # where the rules act: on a CAD part for NMR, on a flat closed mesh for neural subdivision's flat rule
    V, F = pillow(*grid()) if name == "ns-fish" else load_mesh(ROOT / "data_small" / "test_cad" / "plate_coarse.ply")
    none = refine(V, F, 2, model=name, rules="none")[-1][0]
    assert np.array_equal(none, refine(V, F, 2, model=load_checkpoint(name, rules="none"))[-1][0])
    assert np.array_equal(none, network_alone(model(name).network, V, F, 2))
    default = refine(V, F, 2, model=name)[-1][0]
    assert np.array_equal(default, refine(V, F, 2, model=name, rules="all")[-1][0])
    assert np.array_equal(default, refine(V, F, 2, model=model(name))[-1][0])
    assert np.array_equal(default, refine(V, F, 2, model=name, rules=list(SHIPPED_RULES[name]))[-1][0])
    assert np.abs(default - none).max() > 1e-3 * np.ptp(V, axis=0).max()  # the switch does something


# ---------------------------------------------------------------------------
# shapes where midpoint subdivision is exact or nearly so (benchmarks/bench_thin.py prints their figures)


def flat_figures(net, V, F, loop):
    """Per level: the largest |z| (the plane is z = 0) and the rim's drift, the largest in-plane distance of a
    vertex on the coarse rim (where midpoint subdivision puts it) from that rim."""
    A, B = V[loop] * [1, 1, 0], V[np.roll(loop, -1)] * [1, 1, 0]
    homes = refine(V, F, LEVELS, method="midpoint")
    rows = []
    for (P, _), (H, _) in zip(refine(V, F, LEVELS, model=net), homes):
        on_rim = (np.abs(H[:, 2]) < 1e-12) & (segment_distance(H * [1, 1, 0], A, B) < 1e-12)
        rows.append((np.abs(P[:, 2]).max(), segment_distance(P[on_rim] * [1, 1, 0], A, B).max()))
    return rows


def box_half_width(net, V, F):
    """Per level: the box's half-width, ``max(|y|, |z|)`` over the vertices (0.5 as made)."""
    return [np.abs(P[:, 1:]).max() for P, _ in refine(V, F, LEVELS, model=net)]


def cylinder_figures(net, segments):
    """Per level, for a cylinder of radius 1 and height 2: where its new vertices went.

    ``cap``: largest distance of a cap vertex from its cap's plane; ``over``:
    largest distance of a side vertex beyond the radius; ``away``: share of
    side vertices farther from the cylinder than the midpoint they started from.
    """
    V, F = cylinder(segments)
    homes = refine(V, F, LEVELS, method="midpoint")  # where each vertex sits on the coarse mesh
    rows, P0, F0 = [], V, F
    for (P, Fl), (H, _) in zip(refine(V, F, LEVELS, model=net), homes):
        E = edge_topology(F0)[0]
        n, mid = len(P0), 0.5 * (P0[E[:, 0]] + P0[E[:, 1]])
        new, on_cap = P[n:], np.abs(np.abs(H[n:, 2]) - 1) < 1e-12
        rim = segment_distance(H[n:] * [1, 1, 0], V[:segments] * [1, 1, 0], np.roll(V[:segments], -1, 0) * [1, 1, 0])
        cap, side = on_cap & (rim > 1e-12), ~on_cap
        before, after = np.abs(sd_cylinder(mid, 1.0, 1.0)), np.abs(sd_cylinder(new, 1.0, 1.0))
        rows.append({"cap": np.abs(np.abs(new[cap, 2]) - 1).max(),
                     "over": max(0.0, (np.hypot(new[side, 0], new[side, 1]) - 1).max()),
                     "away": float((after[side] > before[side] + 1e-9).mean())})
        P0, F0 = P, Fl
    return rows


def rotated_plane_error(name, V, F, seed):
    """Largest distance from the mesh's plane after 3 levels, the flat mesh turned and moved, over its extent."""
    R = Rotation.random(random_state=seed).as_matrix()
    offset = np.random.default_rng(seed).normal(size=3) * 10
    P = refine(V @ R.T + offset, F, LEVELS, model=model(name))[-1][0]
    normal = R[:, 2]  # the plane z = 0, turned
    return np.abs((P - offset) @ normal).max() / np.ptp(V, axis=0).max()


# ---------------------------------------------------------------------------
# what the shipped models guarantee with their rules


@pytest.mark.parametrize("name", MODELS)
def test_a_planar_fan_of_slivers_stays_in_its_plane(name, request):
    if name == "ns-fish":
        request.applymarker(pytest.mark.xfail(strict=True, reason="neural subdivision's displacements are absolute: "
                                              "a plane turned off the axes is bent by rounding (1e-10 of a 1:1,000 "
                                              "sliver) about as much as the flattest half-flap it was trained on (2e-8), "
                                              "so its flat rule cannot tell the two apart; see the grid test below"))
    V, F = fan()
    assert np.ptp(V[1:, 1]) / np.diff(V[1:, 1]).min() > 300  # slivers: 1,000 times longer than the thinnest is wide
    shapes = [pillow(V, F)] + ([(V, F)] if model(name).boundary else [])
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
        if is_open and not model(name).boundary:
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
        if label.startswith("fan") or (is_open and not model(name).boundary):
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
    # the sides are flat faces of the part meeting at 90 degrees: the CAD rules keep every crease's new vertex at
    # its midpoint and every face's in its plane, so the box stays the box it was (measured: 0.5 to rounding)
    assert max(abs(w - 0.5) for w in widths.values()) <= 1e-6


@pytest.mark.parametrize("name", MODELS)
def test_a_faceted_cylinders_new_vertices_move_toward_the_cylinder(name, request):
    if name == "ns-fish":
        request.applymarker(pytest.mark.xfail(strict=True, reason="the CAD rules are NMR's: neural subdivision bulges "
                                              "the caps (0.25-0.29 of the radius) and its side overshoots by 10 sagittas "
                                              "(24 segments)"))
    for segments in (12, 24):
        rows = cylinder_figures(model(name), segments)
        print(name, segments, rows)
        sagitta = 1 - np.cos(np.pi / segments)
        assert max(r["cap"] for r in rows) < 1e-9
        assert max(r["over"] for r in rows) < 0.1 * sagitta
        assert max(r["away"] for r in rows) == 0.0  # no side vertex ends farther from it than the midpoint it left


@pytest.mark.parametrize("name", ["nmr-open", "nmr-fish"])
def test_a_cylinders_cells_stay_cells_and_its_rulings_straight_at_every_level(name):
    V, F = cylinder(12)
    net = model(name)
    state, faces = net.initial_state(torch.as_tensor(V), F), F
    assert isinstance(state, RuleState) and len(state.cells.q0) == 12
    homes = refine(V, F, 3, method="midpoint")
    for l, level in enumerate(subdivision_levels(F, 3), 1):
        q, n = state.cells, len(state.positions)
        with torch.no_grad():
            state = net.refine_level(state, faces, level)
        faces, P = level.faces, state.positions.numpy()
        chord_a, chord_b, first, second = (n + edge_rows(level.edges, n, x, y)
                                           for x, y in ((q.q0, q.q1), (q.q2, q.q3), (q.q0, q.q2), (q.q1, q.q3)))
        across = np.maximum(first, second)  # the diagonal's new vertex (the other is n - 1)
        assert np.abs(P[across] - 0.5 * (P[chord_a] + P[chord_b])).max() < 1e-12
        H = homes[l - 1][0]  # where midpoint subdivision puts each vertex: a coarse ruling's stay on it
        on_ruling = np.abs(np.hypot(H[:, 0], H[:, 1]) - 1.0) < 1e-12
        assert np.abs(P[on_ruling] - H[on_ruling]).max() < 1e-12
        assert len(state.cells.q0) == 12 * 4**l and len(state.flats) == len(faces)
        E = edge_topology(faces)[0]
        c = state.cells
        for x, y in ((c.q0, c.q1), (c.q1, c.q2), (c.q2, c.q3), (c.q3, c.q0)):  # every side of every cell: an edge
            assert np.all(edge_rows(E, len(P), x, y) >= 0)
    assert with_rules(net, FILTER_RULES).initial_state(torch.as_tensor(V), F).cells is None  # no CAD rule, no cells


def test_neural_subdivision_keeps_planes_planar_by_its_flat_rule():
    plain = NeuralSubdivision(hidden=16, latent=8)
    flat = with_rules(plain, "flat-rings", {"flattest": 1e-3})
    assert flat.network is plain
    V, F = pillow(*grid(4))
    with torch.no_grad():
        P_plain = plain(torch.as_tensor(V), F, levels=2)[-1]
        P_flat = flat(torch.as_tensor(V), F, levels=2)[-1]
    assert P_plain[:, 2].abs().max() > 1e-4  # an untrained network leaves the plane
    assert P_flat[:, 2].abs().max() < 1e-12


@pytest.mark.xfail(strict=True, reason="Ruled does not check neural subdivision's setting: {'flattest': 0.0} is taken, "
                                       "and the rule then does nothing")
def test_neural_subdivisions_flattest_is_checked():
    with pytest.raises(ValueError, match="flattest"):
        with_rules(NeuralSubdivision(hidden=16, latent=8), "flat-rings", {"flattest": 0.0})


def test_warm_start_takes_the_network_and_leaves_its_rules():
    started = warm_start(NMR(boundary=True), "nmr-mix")
    assert type(started) is NMR and "domain" not in started.config  # a network fresh from training has no rules
