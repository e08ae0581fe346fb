"""The CAD test parts (:mod:`nmr_lite.data.cad_parts`) and the CAD test set, ``data_small/test_cad``.

The set is what a CAD exporter writes: closed, manifold, one piece, no vertex
inside a flat face (each flat face triangulated from its outline, into
slivers), circles of 14 segments in the input and 256 in the ground truth.
On its flat faces midpoint subdivision is exact; every shipped model moves
them (strict expected failure, naming what it measured).
"""

from pathlib import Path

import igl
import numpy as np
import pytest
import scipy.sparse.csgraph
import scipy.spatial

from nmr_lite.data import datasets
from nmr_lite.api import refine
from nmr_lite.data.cad_parts import (
    CAD_PARTS,
    COARSE_SEGMENTS,
    FINE_SEGMENTS,
    arc_segments,
    aspect_ratios,
    cad_pair,
    face_planes,
    flat_faces,
    part_mesh,
    plane_distances,
    remeshed_part,
    solid_mesh,
    training_part,
)
from nmr_lite.data.pairs import load_pair
from nmr_lite.checkpoints.format import load_checkpoint
from nmr_lite.checkpoints.shipped import PRETRAINED
from nmr_lite.mesh.checks import normalize_unit_cube, validate_mesh
from nmr_lite.mesh.io import load_mesh
from nmr_lite.mesh.files import WriteError
from nmr_lite.nmr.topology import midpoint_subdivide

DATA = Path(__file__).resolve().parents[1] / "data_small" / "test_cad"

EXTENTS = {"plate": (4.0, 2.5, 0.4), "flange": (4.0, 4.0, 0.8), "pipe_tee": (3.0, 2.0, 1.0), "nut": (2.0, 3 ** 0.5, 0.8),
           "knob": (1.7 + np.cos(np.pi / 5), 2 * np.sin(2 * np.pi / 5) + 0.7, 1.0), "l_bracket": (2.0, 1.6, 2.0), "pulley": (3.0, 3.0, 0.8), "shaft": (3.6, 0.9, 0.9)}
"""Each part's bounding box as its docstring describes it (a circle of 256 segments reaches it to 1e-4 of a radius)."""


def pieces(F):
    """How many connected pieces the faces ``F`` form (through shared vertices)."""
    n = int(F.max()) + 1
    rows = np.repeat(np.arange(len(F)), 3)
    incidence = scipy.sparse.coo_matrix((np.ones(F.size), (rows, F.ravel())), shape=(len(F), n)).tocsr()
    return scipy.sparse.csgraph.connected_components(incidence @ incidence.T, directed=False)[0]


def signed_volume(V, F):
    P = V[F]
    return np.einsum("ij,ij->i", P[:, 0], np.cross(P[:, 1], P[:, 2])).sum() / 6.0


def inner_vertices(V, F):
    """Vertices whose faces all lie in one plane (a vertex inside a flat face): none in a CAD export."""
    normals, _ = face_planes(V, F)
    lowest, highest = np.full((len(V), 3), np.inf), np.full((len(V), 3), -np.inf)
    for corner in range(3):
        np.minimum.at(lowest, F[:, corner], normals)
        np.maximum.at(highest, F[:, corner], normals)
    return np.flatnonzero((highest - lowest).max(axis=1) < 1e-9)


def test_arc_segments_share_a_circle():
    for segments in (COARSE_SEGMENTS, FINE_SEGMENTS):
        assert arc_segments(segments, 2 * np.pi) == segments
        assert arc_segments(segments, np.pi) == segments // 2
        counts = [arc_segments(segments, angle) for angle in np.linspace(1e-6, 2 * np.pi, 50)]
        assert min(counts) == 1 and np.all(np.diff(counts) >= 0)


@pytest.mark.parametrize("name", CAD_PARTS)
def test_every_part_is_one_closed_outward_piece_of_its_size(name):
    meshes = {segments: part_mesh(name, segments) for segments in (COARSE_SEGMENTS, FINE_SEGMENTS)}
    volumes = {}
    for segments, (V, F) in meshes.items():
        validate_mesh(V, F, f"{name} {segments}")  # closed, manifold, consistently oriented
        assert pieces(F) == 1
        volumes[segments] = signed_volume(V, F)
        assert volumes[segments] == pytest.approx(CAD_PARTS[name](segments).volume(), rel=1e-9)  # outward
        assert len(inner_vertices(V, F)) == 0  # every vertex on the outline of its faces
    assert volumes[COARSE_SEGMENTS] == pytest.approx(volumes[FINE_SEGMENTS], rel=0.05)
    assert len(meshes[FINE_SEGMENTS][1]) > 6 * len(meshes[COARSE_SEGMENTS][1])
    extent = np.ptp(meshes[FINE_SEGMENTS][0], axis=0)
    assert np.allclose(extent, EXTENTS[name], atol=1e-3), extent


def test_part_mesh_refuses_an_unknown_part():
    with pytest.raises(ValueError, match="unknown CAD part 'gear'"):
        part_mesh("gear", 14)


def test_cad_pair_puts_both_meshes_in_the_ground_truths_unit_cube():
    Vc, Fc, Vg, Fg = cad_pair("flange")
    assert Vg.min(axis=0).tolist() == [0.0, 0.0, 0.0] and np.ptp(Vg, axis=0).max() == 1.0
    scale = np.ptp(part_mesh("flange", FINE_SEGMENTS)[0], axis=0).max()
    V14, F14 = part_mesh("flange", COARSE_SEGMENTS)
    assert np.array_equal(Fc, F14)
    assert np.allclose(np.diff(Vc, axis=0), np.diff(V14, axis=0) / scale, atol=1e-15)  # the same map, a translation
    assert np.all(Vc >= -1e-12) and np.all(Vc <= 1 + 1e-12)  # the 14-gons are inscribed in the 256-gons' box


def test_aspect_ratios_measure_the_longest_edge_over_its_height():
    equilateral = np.array([[0.0, 0, 0], [1, 0, 0], [0.5, 3 ** 0.5 / 2, 0]])
    assert aspect_ratios(equilateral, [[0, 1, 2]])[0] == pytest.approx(2 / 3 ** 0.5)
    sliver = np.array([[0.0, 0, 0], [1, 0, 0], [0.3, 1e-4, 0]])
    for V in (sliver, 7.0 * sliver + 3.0, sliver[:, ::-1]):  # scale, translation and axes do not change it
        assert aspect_ratios(V, [[0, 1, 2]])[0] == pytest.approx(1e4)


def test_face_planes_hold_their_faces():
    V, F = part_mesh("nut", COARSE_SEGMENTS)
    normals, offsets = face_planes(V, F)
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)
    assert np.abs(np.einsum("fj,fkj->fk", normals, V[F]) - offsets[:, None]).max() < 1e-12
    assert signed_volume(V, F) > 0 and np.einsum("fj,fj->f", normals, V[F].mean(axis=1) - V.mean(axis=0)).mean() > 0


def test_flat_faces_are_the_plates_box_faces_not_its_hole_facets():
    Vc, Fc, Vg, Fg = cad_pair("plate")
    on_box = np.zeros(len(Fc), dtype=bool)
    for axis in range(3):
        for side in (Vc[:, axis].min(), Vc[:, axis].max()):
            on_box |= np.all(Vc[Fc, axis] == side, axis=1)
    assert np.array_equal(flat_faces(Vc, Fc, Vg, Fg), on_box)
    assert on_box.sum() < len(Fc)  # the 5 holes' facets are planar too, and are not flat faces


def test_plane_distances_of_a_refinement():
    Vc, Fc, _, _ = cad_pair("l_bracket")
    V1, F1, _ = midpoint_subdivide(Vc, Fc)
    V, F, _ = midpoint_subdivide(V1, F1)
    assert plane_distances(Vc, Fc, V, F).max() < 1e-15
    vertex = len(Vc) + 3  # a midpoint of level 1
    touching = np.flatnonzero(np.any(F == vertex, axis=1))
    moved = V.copy()
    moved[vertex] += 1e-3 * face_planes(Vc, Fc)[0][touching[0] % len(Fc)]  # off the plane of that face's parent
    distances = plane_distances(Vc, Fc, moved, F)
    assert np.delete(distances, touching).max() < 1e-15 and distances[touching[0]] == pytest.approx(1e-3)
    with pytest.raises(ValueError, match="4\\^l times"):
        plane_distances(Vc, Fc, V, F[:-4])


def test_make_data_makes_the_cad_set(tmp_path, monkeypatch):
    monkeypatch.setattr(datasets, "CAD_PARTS", {name: CAD_PARTS[name] for name in ("nut", "shaft")})
    assert datasets.make_data_small(tmp_path, sets=["cad"], workers=1) == {"test_cad": 2}
    assert sorted(p.name for p in (tmp_path / "test_cad").iterdir()) == [
        "nut_coarse.ply", "nut_gt.ply", "shaft_coarse.ply", "shaft_gt.ply"]
    Vc, Fc = load_mesh(tmp_path / "test_cad" / "nut_coarse.ply")
    assert np.array_equal(Vc, cad_pair("nut")[0]) and np.array_equal(Fc, cad_pair("nut")[1])
    with pytest.raises(WriteError, match="already holds 4 file"):
        datasets.make_data_small(tmp_path, sets=["cad"], workers=1)


@pytest.mark.parametrize("seed", range(6))
def test_a_training_part_is_one_valid_piece_at_every_segment_count_and_no_test_part(seed):
    build = training_part(seed)
    volumes = []
    for segments in (10, 17, 24, FINE_SEGMENTS):
        V, F = solid_mesh(build(segments), f"part {seed}")  # validated: closed, manifold, one piece
        volumes.append(signed_volume(V, F))
    assert build(10).genus() == build(FINE_SEGMENTS).genus()
    assert volumes[-1] == pytest.approx(volumes[0], rel=0.1)  # the same design at 10 and 256 segments
    extents = np.sort(np.ptp(V, axis=0))
    for name in CAD_PARTS:  # not a test part: another size or another volume
        Vt, Ft = part_mesh(name, FINE_SEGMENTS)
        same_box = np.allclose(np.sort(np.ptp(Vt, axis=0)), extents, rtol=0.01)
        assert not (same_box and signed_volume(Vt, Ft) == pytest.approx(volumes[-1], rel=0.01)), name


def test_training_parts_are_drawn_from_their_seed():
    a, b = solid_mesh(training_part(7)(12), "a"), solid_mesh(training_part(7)(12), "b")
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert len(solid_mesh(training_part(8)(12), "c")[1]) != len(a[1]) or not np.array_equal(
        solid_mesh(training_part(8)(12), "c")[0], a[0])


def test_make_data_makes_the_cad_training_pairs_only_when_asked(tmp_path, monkeypatch):
    assert "cad_pairs" in datasets.SETS and "cad_pairs" not in datasets.DATA_SMALL_SETS
    monkeypatch.setattr(datasets, "CAD_PAIRS", {"cad_train": (0, 2), "cad_val": (100, 1)})
    assert datasets.make_data_small(tmp_path, sets=["cad_pairs"], levels=2, workers=1) == {"cad_train": 2, "cad_val": 1}
    pair = load_pair(tmp_path / "cad_train" / "cad_001.npz")
    assert pair.levels == 2 and len(pair.gt) == len(pair.gt_level(2))
    Vg, Fg = solid_mesh(training_part(1)(FINE_SEGMENTS), "part 1")
    lo, hi = Vg.min(axis=0), np.ptp(Vg, axis=0).max()
    d = np.sqrt(igl.point_mesh_squared_distance(pair.gt.astype(np.float64), (Vg - lo) / hi, Fg)[0])
    assert d.max() < 1e-6  # the ground truth lies on the fine part (float32)
    assert np.abs(pair.gt[:len(pair.V)] - pair.V).max() < 1e-3  # the coarse vertices: on the part, near the 256-gon
    again = datasets.make_data_small(tmp_path / "again", sets=["cad_pairs"], levels=2, workers=1)
    assert again == {"cad_train": 2, "cad_val": 1}
    twin = load_pair(tmp_path / "again" / "cad_train" / "cad_001.npz")
    assert np.array_equal(twin.V, pair.V) and np.array_equal(twin.gt, pair.gt)  # deterministic


def test_a_remeshed_part_samples_the_same_solid_evenly():
    V, F = remeshed_part(2, segments=64, edge=2)  # validated inside: closed, manifold, oriented
    Vs, Fs = solid_mesh(training_part(2)(64), "part 2")
    assert signed_volume(V, F) == pytest.approx(signed_volume(Vs, Fs), rel=0.01)
    assert np.sqrt(igl.point_mesh_squared_distance(V, Vs, Fs)[0]).max() < 1e-9 * np.ptp(Vs, axis=0).max()  # on it
    assert np.percentile(aspect_ratios(V, F), 95) < 4 < np.median(aspect_ratios(Vs, Fs))  # even, not slivers


def test_make_data_makes_the_cad_subset_pairs_of_remeshed_parts_only_when_asked(tmp_path, monkeypatch):
    assert "cad_subset_pairs" in datasets.SETS and "cad_subset_pairs" not in datasets.DATA_SMALL_SETS
    monkeypatch.setattr(datasets, "CAD_SUBSET_PAIRS", {"cad_subset_train": (0, 1), "cad_subset_val": (100, 1)})
    counts = datasets.make_data_small(tmp_path, sets=["cad_subset_pairs"], levels=1, workers=1)
    assert counts == {"cad_subset_train": 2, "cad_subset_val": 2}
    assert sorted(p.name for p in (tmp_path / "cad_subset_val").iterdir()) == ["part100_subset_000.npz",
                                                                               "part100_subset_001.npz"]
    Vg, Fg = remeshed_part(0)
    Vg = normalize_unit_cube(Vg, authors=True)[0]
    for k in range(2):
        pair = load_pair(tmp_path / "cad_subset_train" / f"part000_subset_{k:03d}.npz")
        assert 400 <= len(pair.F) <= 600 and np.array_equal(pair.gt[:len(pair.V)], pair.V)
        assert scipy.spatial.cKDTree(Vg).query(pair.V)[0].max() < 1e-6  # fine vertices (float32)
        assert np.sqrt(igl.point_mesh_squared_distance(pair.gt.astype(np.float64), Vg, Fg)[0]).max() < 1e-6
    with pytest.raises(WriteError, match="already holds 4 file"):
        datasets.make_data_small(tmp_path, sets=["cad_subset_pairs"], levels=1, workers=1)


@pytest.fixture(scope="module")
def cad_set():
    """The pairs of data_small/test_cad, read with validation: name -> (Vc, Fc, Vg, Fg)."""
    return {name: (*load_mesh(DATA / f"{name}_coarse.ply"), *load_mesh(DATA / f"{name}_gt.ply")) for name in CAD_PARTS}


def test_data_small_holds_the_cad_set_as_a_cad_exporter_writes_it(cad_set):
    assert sorted(p.name for p in DATA.iterdir()) == sorted(f"{n}_{p}.ply" for n in CAD_PARTS for p in ("coarse", "gt"))
    slivers = {}
    for name, (Vc, Fc, Vg, Fg) in cad_set.items():
        assert pieces(Fc) == 1 and pieces(Fg) == 1
        assert len(inner_vertices(Vc, Fc)) == 0 and len(inner_vertices(Vg, Fg)) == 0  # flats from their outlines
        assert Vg.min() == 0 and np.ptp(Vg, axis=0).max() == 1  # the gt's unit cube
        assert len(Fg) > 6 * len(Fc) and 0 < flat_faces(Vc, Fc, Vg, Fg).sum() < len(Fc)
        assert signed_volume(Vc, Fc) == pytest.approx(signed_volume(Vg, Fg), rel=0.05)  # the same part
        flat = flat_faces(Vc, Fc, Vg, Fg)
        slivers[name] = aspect_ratios(Vc, Fc)[flat].max()
    print({name: round(a) for name, a in slivers.items()})
    assert max(slivers.values()) > 200  # a flat fan of slivers: the longest 200 times its height
    assert sum(a > 50 for a in slivers.values()) >= len(CAD_PARTS) // 2


def test_midpoint_keeps_every_flat_face_in_its_plane(cad_set):
    for name, (Vc, Fc, Vg, Fg) in cad_set.items():
        flat = flat_faces(Vc, Fc, Vg, Fg)
        V, F = refine(Vc, Fc, 2, method="midpoint")[-1]
        assert plane_distances(Vc, Fc, V, F)[np.tile(flat, 16)].max() < 1e-12, name


@pytest.mark.parametrize("name", [pytest.param(name, marks=pytest.mark.xfail(
    strict=True, reason="neural subdivision has no rule 4: its flat rule is per half-flap, and it moves the plate's "
    "flat faces by 1.4% of the extent in the median over their subfaces at level 2, up to 9%")) if name == "ns-fish"
    else name for name in PRETRAINED])
def test_a_model_keeps_a_cad_plates_flat_faces_in_their_planes(name, cad_set):
    Vc, Fc, Vg, Fg = cad_set["plate"]
    V, F = refine(Vc, Fc, 2, model=load_checkpoint(name))[-1]
    distances = plane_distances(Vc, Fc, V, F)[np.tile(flat_faces(Vc, Fc, Vg, Fg), 16)]
    print(f"{name}: flat faces off their plane at level 2, largest {distances.max():.2g}, "
          f"median {np.median(distances):.2g} of the extent")
    assert distances.max() <= 1e-6
