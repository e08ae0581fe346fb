"""nmr_lite.adaptive.policy: where to refine (indicator, budgets, marks, ``where=``) on every path that takes it."""

from functools import lru_cache

import numpy as np
import pytest
import torch

from nmr_lite.adaptive.policy import (
    budget_marks,
    check_where,
    dihedral_indicator,
    iter_adaptive,
    level_marks,
    level_target,
    predicted_offsets,
    takes_offsets,
)
import nmr_lite.adaptive.red_green as red_green_module
from nmr_lite.adaptive.red_green import coarse_level, output_faces
from nmr_lite.api import refine
from nmr_lite.arguments import ArgumentError
from nmr_lite.baselines.subdivision import SCHEMES, subdivide
from nmr_lite.checkpoints.format import load_checkpoint
from nmr_lite.checkpoints.shipped import PRETRAINED
from nmr_lite.mesh.checks import boundary_loops, denormalize, edge_face_incidence, normalize_unit_cube, validate_mesh
from nmr_lite.mesh.io import load_mesh
from nmr_lite.nmr.connectivity import edge_topology
from tests.fixtures import DATA_SMALL, LOOPS, OPEN, adaptive_shapes, bipyramid, midpoint_place

NAMES = sorted(adaptive_shapes())


def test_budget_marks_fill_the_budget():
    V, F = adaptive_shapes()["test/gear_coarse"]
    eta = dihedral_indicator(V, F)
    for target in (len(F), 2 * len(F), 3 * len(F) + 7):
        marks = budget_marks(F, eta, target)
        assert output_faces(F, marks) <= target
        more = marks.copy()
        more[np.argsort(-eta, kind="stable")[marks.sum()]] = True
        assert output_faces(F, more) > target


def test_indicator_is_rigid_invariant_and_flat_faces_score_zero():
    V, F = adaptive_shapes()["test/gear_coarse"]
    rng = np.random.default_rng(0)
    Q = np.linalg.qr(rng.standard_normal((3, 3)))[0]
    assert np.allclose(dihedral_indicator(V @ Q.T * 3 + 5, F), 81 * dihedral_indicator(V, F))
    square = OPEN["square"][0] * [1, 1, 0], OPEN["square"][1]
    assert not dihedral_indicator(*square).any()


def test_level_targets_grow_by_one_factor_to_the_budget():
    assert [level_target(10, 10_000, 1, 3), level_target(40, 10_000, 1, 3)] == [40, 160]  # the first: every face
    assert level_target(100, 50, 1, 3) == 50  # a budget below 4 nF: the budget
    assert level_target(160, 10_000, 2, 3) == 1265  # 160 (10,000 / 160)^(1 / 2)
    assert level_target(1_234, 10_000, 3, 3) == 10_000  # the last: the budget


def test_level_marks_read_a_mask_through_the_origins_and_a_budget_by_the_indicator():
    V, F = adaptive_shapes()["bipyramid8"]
    mask, origin = np.arange(len(F)) % 3 == 0, np.repeat(np.arange(len(F)), 2)[::-1]
    mesh, common = coarse_level(F, twins=True), {"origin": origin, "level": 2, "levels": 3}
    assert np.array_equal(level_marks(mask, V, mesh, **common), mask[origin])
    expected = budget_marks(F, dihedral_indicator(V, F), level_target(len(F), 100, 2, 3))
    assert np.array_equal(level_marks(100, V, mesh, **common), expected)
    with pytest.raises(TypeError):  # origin, level, levels and offsets by name only
        level_marks(mask, V, mesh, origin, 2, 3)


def test_where_is_checked():
    assert check_where(None, 3) is None
    with pytest.raises(ArgumentError, match="one entry per input face, 3"):
        check_where(np.ones(4, dtype=bool), 3)
    with pytest.raises(ArgumentError, match="where"):
        check_where(0, 3)
    with pytest.raises(ArgumentError, match="where"):
        check_where("all", 3)
    V, F = adaptive_shapes()["bipyramid5"]
    with pytest.raises(ArgumentError, match="callable must return a bool array of shape \\(10,\\) for level 1"):
        list(iter_adaptive(V, F, 1, lambda V, F: np.ones(len(F)), midpoint_place))


def test_where_takes_face_indices_as_the_mask_of_those_faces():
    expected = [True, False, True, False, False]
    for indices in ([2, 0, 2], np.array([0, 2], dtype=np.uint8), np.array([2, 0], dtype=np.int32)):  # repeats allowed
        assert check_where(indices, 5).tolist() == expected
    assert check_where(np.array(expected), 5).tolist() == expected  # a bool mask stays a mask
    assert check_where([1, 0, 1, 0, 0], 5).tolist() == [True, True, False, False, False]  # ints are indices
    assert check_where(3, 5) == 3 and check_where(np.int64(3), 5) == 3  # a plain int stays a budget
    with pytest.raises(ArgumentError, match="face index 5 is out of range for the input's 5 faces "
                                            "\\(face indices are 0-based: 0 to 4\\)"):
        check_where([0, 5, 7], 5)
    with pytest.raises(ArgumentError, match="face index -1 is out of range"):
        check_where(np.array([1, -1]), 5)
    with pytest.raises(ArgumentError, match="where must be a face mask of bool.*face indices, a 1-D int array"):
        check_where(np.zeros((2, 2), dtype=int), 5)  # indices are 1-D
    V, F = adaptive_shapes()["test/gear_coarse"]
    mask = np.arange(len(F)) % 4 == 1
    for method in ("midpoint", "loop"):
        by_index = refine(V, F, 2, method=method, where=np.flatnonzero(mask))
        for (Vi, Fi), (Vm, Fm) in zip(by_index, refine(V, F, 2, method=method, where=mask)):
            assert np.array_equal(Vi, Vm) and np.array_equal(Fi, Fm)


def test_each_level_builds_its_topology_once(monkeypatch):
    calls = []

    def counted(name):
        original = getattr(red_green_module, name)
        return lambda F: calls.append(name) or original(F)

    for name in ("edge_topology", "half_edge_twins"):
        monkeypatch.setattr(red_green_module, name, counted(name))
    V, F = adaptive_shapes()["test/gear_coarse"]
    levels = list(iter_adaptive(V, F, 3, 2 * len(F), midpoint_place))
    assert calls.count("half_edge_twins") == 3  # the budget's indicator: once a level
    assert calls.count("edge_topology") == 3  # the coarse mesh's edges: once a level, however long the bisection
    assert len(levels[-1][1].faces) <= 2 * len(F)
    calls.clear()
    list(iter_adaptive(V, F, 3, lambda V, F, offsets: np.arange(len(F)) % 3 == 0, midpoint_place))  # gets offsets
    # the uniform step's edges too where the level has green pairs (levels 2 and 3); level 1's are the coarse ones
    assert calls == ["edge_topology"] * 5


@pytest.mark.parametrize("name", sorted(OPEN))
def test_small_open_meshes_keep_their_loops(name):
    V, F = OPEN[name]
    rng = np.random.default_rng(8)
    for P, level in iter_adaptive(V, F, 3, lambda V, F: rng.random(len(F)) < 0.5, midpoint_place):
        validate_mesh(P, level.faces, name, allow_boundary=True)
        assert len(boundary_loops(level.faces)) == LOOPS[name]


@pytest.mark.parametrize("name", ["test/gear_coarse", "test_open/mask_coarse", "bipyramid8"])
def test_schemes_every_face_marked(name):
    V, F = adaptive_shapes()[name]
    everything = lambda V, F: np.ones(len(F), dtype=bool)  # noqa: E731
    for (Vu, Fu), (Va, Fa) in zip(subdivide(V, F, 2, "midpoint"), subdivide(V, F, 2, "midpoint", where=everything)):
        assert np.array_equal(Vu, Va) and np.array_equal(Fu, Fa)
    (Vu, Fu), = subdivide(V, F, 1, "loop")
    (Va, Fa), = subdivide(V, F, 1, "loop", where=np.ones(len(F), dtype=bool))
    assert np.array_equal(Fu, Fa) and np.array_equal(Vu[len(V):], Va[len(V):])  # Loop's edge points
    assert np.array_equal(Va[:len(V)], V)  # old vertices stay in adaptive mode


@pytest.mark.parametrize("method", sorted(SCHEMES))
@pytest.mark.parametrize("name", ["test/rock_coarse", "test_open/cloth_coarse"])
def test_schemes_adaptive_old_vertices_fixed(method, name):
    V, F = adaptive_shapes()[name]
    rng = np.random.default_rng(9)
    levels = subdivide(V, F, 3, method, where=lambda V, F: rng.random(len(F)) < 0.2)
    previous = np.asarray(V, dtype=np.float64)
    for Vl, Fl in levels:
        assert np.array_equal(Vl[:len(previous)], previous) and np.isfinite(Vl).all()
        validate_mesh(Vl, Fl, name, allow_boundary=True)
        previous = Vl
    assert len(levels[-1][1]) < len(F) * 4 ** 3


@lru_cache(maxsize=None)
def network(name):
    return load_checkpoint(name)


def fixed_marks(F, seed=10, fraction=0.2):
    """Random marks that depend on the face list only, so that a moved mesh gets the same ones."""
    return np.random.default_rng(seed + len(F)).random(len(F)) < fraction


@pytest.mark.parametrize("name", NAMES)
def test_nmr_adaptive_is_manifold_finite_equivariant(name):
    V, F = adaptive_shapes()[name]
    closed = not (edge_face_incidence(F)[1] == 1).any()
    where = lambda V, F: fixed_marks(F)  # noqa: E731
    levels = refine(V, F, 2, model=network("nmr-open"), where=where)
    previous, extent = V, float(np.ptp(V, axis=0).max())
    for Vl, Fl in levels:
        assert np.isfinite(Vl).all()
        assert np.abs(Vl[:len(previous)] - previous).max() <= 1e-12 * extent  # old vertices fixed (unit cube and back)
        validate_mesh(Vl, Fl, name, allow_boundary=not closed)
        assert closed == (edge_face_incidence(Fl)[1] == 2).all()
        previous = Vl
    rng = np.random.default_rng(11)
    for scale, offset in ((1e-6, 1e3), (1e6, -5.0), (3.0, 1e6)):
        Q = np.linalg.qr(rng.standard_normal((3, 3)))[0]
        Q *= np.sign(np.linalg.det(Q))  # a rotation
        t = rng.standard_normal(3) * offset * extent * scale
        moved = refine(V @ Q.T * scale + t, F, 2, model=network("nmr-open"), where=where)
        for (Vm, Fm), (V0, F0) in zip(moved, levels):
            assert np.array_equal(Fm, F0)
            assert np.abs(Vm - (V0 @ Q.T * scale + t)).max() / (extent * scale) < 1e-5


@pytest.mark.parametrize("name", ["test/gear_coarse", "test_open/mask_coarse", "bipyramid13", "test_cad/plate_coarse"])
def test_nmr_every_face_marked_is_uniform_bit_for_bit(name):
    # the CAD plate: rule 4's cells of its holes' walls are followed through the adaptive levels as through the uniform
    V, F = adaptive_shapes()[name] if not name.startswith("test_cad") else load_mesh(DATA_SMALL / f"{name}.ply")
    uniform = refine(V, F, 2, model=network("nmr-open"))
    everything = refine(V, F, 2, model=network("nmr-open"), where=np.ones(len(F), dtype=bool))
    for (Vu, Fu), (Va, Fa) in zip(uniform, everything):
        assert torch.equal(torch.as_tensor(Vu), torch.as_tensor(Va)) and np.array_equal(Fu, Fa)


@pytest.mark.parametrize("model", sorted(PRETRAINED))
def test_uniform_path_is_the_networks_own(model):
    V, F = adaptive_shapes()["test/blob_coarse"]
    net = network(model)
    Vn, offset, scale = normalize_unit_cube(V)
    with torch.no_grad():
        direct = [denormalize(P.numpy(), offset, scale) for P in net(torch.as_tensor(Vn), F, levels=2)]
    for (Vl, _), P in zip(refine(V, F, 2, model=net), direct):
        assert torch.equal(torch.as_tensor(Vl), torch.as_tensor(P))
    if not getattr(net, "boundary", False):
        with pytest.raises(ArgumentError, match="where= needs an NMR network with boundary support"):
            refine(V, F, 2, model=net, where=np.ones(len(F), dtype=bool))


def test_an_adaptive_cad_part_keeps_its_flat_faces_flat():
    V, F = load_mesh(DATA_SMALL / "test_cad" / "plate_coarse.ply")
    marked = np.random.default_rng(3).random(len(F)) < 0.5  # a fixed mask: the same red-green levels for every method
    refined = refine(V, F, 3, model=network("nmr-open"), where=marked)
    homes = refine(V, F, 3, method="midpoint", where=marked)  # where each vertex sits on the coarse plate
    extent = np.ptp(V, axis=0).max()
    for (Vl, Fl), (H, Fh) in zip(refined, homes):
        assert np.array_equal(Fl, Fh) and np.isfinite(Vl).all()
        for z in (V[:, 2].min(), V[:, 2].max()):  # the plate's top and bottom
            on = np.abs(H[:, 2] - z) < 1e-12 * extent
            assert on.sum() > len(V) and np.abs(Vl[on, 2] - z).max() < 1e-12 * extent


def test_budget_is_kept_and_spent():
    V, F = adaptive_shapes()["test/gear_coarse"]
    for budget in (2 * len(F), 6 * len(F)):
        Vl, Fl = refine(V, F, 2, model=network("nmr-open"), where=budget)[-1]
        assert 0.9 * budget <= len(Fl) <= budget
    assert len(refine(V, F, 2, model=network("nmr-open"), where=16 * len(F))[-1][1]) == 16 * len(F)


def test_a_callable_of_three_arguments_gets_the_networks_predicted_offsets():
    V, F = adaptive_shapes()["test/blob_coarse"]
    model, seen = network("nmr-open"), []

    def where(V, F, offsets):
        seen.append((len(F), offsets.copy()))
        return offsets >= np.median(offsets)  # refine where the network would move vertices most

    levels = refine(V, F, 2, model=model, where=where)
    assert [n for n, _ in seen] == [len(F), len(levels[0][1])]
    uniform = refine(V, F, 1, model=model)[0][0]  # what one uniform level moves, face by face
    E, FE = edge_topology(F)
    moved = np.linalg.norm(uniform[len(V):] - V[E].mean(axis=1), axis=1)[FE].max(axis=1)
    assert np.allclose(seen[0][1], moved, rtol=1e-9, atol=1e-12 * np.ptp(V))
    assert (seen[0][1] > 0).all() and seen[1][1].shape == (len(levels[0][1]),)
    two = refine(V, F, 2, model=model, where=lambda V, F: np.ones(len(F), dtype=bool))
    assert len(levels[-1][1]) < len(two[-1][1])  # the marks acted: not every face refined


def test_predicted_offsets_of_midpoint_subdivision_are_zero_and_twoargument_callables_get_none():
    V, F = bipyramid(5)
    assert np.array_equal(predicted_offsets(V, F, midpoint_place, np.asarray), np.zeros(len(F)))
    assert not takes_offsets(lambda V, F: None) and takes_offsets(lambda V, F, offsets: None)
    assert takes_offsets(lambda *args: None) and not takes_offsets(lambda V, F, *, offsets=None: None)
    assert not takes_offsets(lambda V, F, state=None: None)  # a default: state the caller keeps, not offsets
    calls = []
    subdivide(V, F, 1, "loop", where=lambda V, F, offsets: calls.append(offsets) or np.ones(len(F), dtype=bool))
    assert len(calls) == 1 and (calls[0] > 0).all()  # Loop moves every new vertex off its midpoint
