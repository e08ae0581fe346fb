"""The six metrics, the sharpness figures and the rim figures against cases with known answers."""

import numpy as np
import pytest
import trimesh

import nmr_lite
from nmr_lite.mesh.checks import boundary_loops
from nmr_lite.evaluation.metrics import (
    METRICS,
    RIM,
    SHARPNESS,
    boundary_errors,
    boundary_errors_explicit,
    evaluate,
    feature_distances,
    feature_edges,
    feature_edges_explicit,
    normal_angles,
    psnr,
    sample_surface,
    unit_cube,
    vertex_distances,
)
from nmr_lite.baselines.subdivision import subdivide
from tests.fixtures import annulus, grid, hemisphere, MESHES


def test_sample_surface_is_uniform_by_area_and_deterministic():
    # two triangles of area 1/2 and 3/2 in the plane z = 0
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [4, 0, 0], [0, 1, 0]], dtype=float)
    F = np.array([[0, 1, 2], [1, 3, 4]])
    P, faces = sample_surface(V, F, 20_000, seed=3)
    assert P.shape == (20_000, 3) and np.all(P[:, 2] == 0)
    in_first = P[:, 0] + P[:, 1] <= 1 + 1e-12
    in_second = (P[:, 0] + 4 * P[:, 1] <= 4 + 1e-12) & ~in_first
    assert np.all(in_first | in_second) and np.all(P[:, :2] >= -1e-12)
    # binomial standard error sqrt(0.25 * 0.75 / 20000) = 0.003: allow 4 of them
    assert abs(in_first.mean() - 0.25) < 0.012
    # uniform inside a triangle: the mean is its centroid (standard error ~0.002)
    assert np.allclose(P[in_first, :2].mean(axis=0), [1 / 3, 1 / 3], atol=0.01)
    assert np.array_equal(P, sample_surface(V, F, 20_000, seed=3)[0])
    assert not np.array_equal(P, sample_surface(V, F, 20_000, seed=4)[0])
    # each point lies in its face
    assert faces.dtype == np.int64
    assert np.array_equal(faces == 0, in_first)


def test_unit_cube_and_psnr():
    offset, scale = unit_cube(np.array([[1.0, 2.0, 3.0], [2.0, 6.0, 4.0]]))
    assert np.allclose(offset, [1, 2, 3]) and scale == 4.0
    assert psnr(3e-6) == pytest.approx(60.0) and psnr(3e-4) == pytest.approx(40.0)
    assert psnr(0.0) == np.inf
    with pytest.raises(ValueError, match="zero extent"):
        unit_cube(np.ones((4, 3)))


def test_concentric_spheres():
    """Sphere of radius 1.02 against the unit sphere: every distance is 0.02 / scale.

    Both are the same 5,120-face icosphere, one scaled about the centre, so a
    point r q (q on a unit-sphere face) is r - 1 = 0.02 |q| from the other mesh,
    and |q| >= 1 - 1e-3 (the sagitta of these faces): the figures match the
    analytic sphere to 0.2%; 1% leaves room for the sampling.
    """
    ico = trimesh.creation.icosphere(4)
    V, F = np.asarray(ico.vertices), np.asarray(ico.faces)
    _, scale = unit_cube(V)
    d = 0.02 / scale
    m = evaluate(1.02 * V, F, V, F, n_samples=20_000)
    assert list(m) == [*METRICS, *SHARPNESS, *RIM]
    assert m["HD"] == pytest.approx(d, rel=0.01)
    assert m["P2F"] == pytest.approx(d**2, rel=0.01)
    assert m["P2F_PSNR"] == pytest.approx(10 * np.log10(3 / d**2), abs=0.05)
    # the nearest sample is never nearer than the nearest surface point
    assert m["P2P"] >= m["P2F"] and m["CD"] >= m["P2P"]
    assert m["P2P_PSNR"] == pytest.approx(psnr(m["P2P"])) and m["P2P_PSNR"] <= m["P2F_PSNR"]


def test_vertex_distances_of_a_scaled_sphere():
    """Vertices of the 1.02-scaled icosphere are 0.02 / scale from the unit one (up to the faces' sagitta)."""
    ico = trimesh.creation.icosphere(4)
    V, F = np.asarray(ico.vertices), np.asarray(ico.faces)
    _, scale = unit_cube(V)
    assert vertex_distances(V, V, F).max() < 1e-12
    d = vertex_distances(1.02 * V, V, F)
    assert d.shape == (len(V),)
    assert np.allclose(d, 0.02 / scale, rtol=0.01)
    with pytest.raises(ValueError, match="vertices to score"):
        vertex_distances(np.full((3, 3), np.nan), V, F)


def test_mesh_against_itself():
    V, F = np.asarray(MESHES["bumpy"].vertices), np.asarray(MESHES["bumpy"].faces)
    m = evaluate(V, F, V, F, n_samples=20_000)
    assert m["HD"] < 1e-12 and m["P2F"] < 1e-24 and m["P2F_PSNR"] > 200
    # nearest-sample distances stay positive: the two sample sets differ
    assert 0 < m["P2P"] < 1e-3 and m["CD"] == pytest.approx(2 * m["P2P"], rel=0.1)


def test_translated_box_at_the_default_sample_count():
    """Unit box translated by d along x, against itself: known P2F and HD.

    From the moved box to the original: the outer x-face is d away (d^2); the
    inner x-face, inside the box, is min(d, distance to a side) away, mean
    d^2 - 8/3 d^3 + 2 d^4; each of the four side faces is 0 except its last
    strip of width d, mean d^3 / 3. Over the area 6:
    P2F = d^2 / 3 - 2/9 d^3 + d^4 / 3, the same both ways; HD = d. The box's
    extent is 1, so the unit cube changes nothing. With 100,000 samples the
    relative standard error of P2F is about 0.5%: allow 1.5%.
    """
    box = trimesh.creation.box()
    V, F = np.asarray(box.vertices), np.asarray(box.faces)
    d = 0.01
    m = evaluate(V + [d, 0, 0], F, V, F)
    assert m["HD"] == pytest.approx(d, rel=1e-6)
    assert m["P2F"] == pytest.approx(d**2 / 3 - 2 / 9 * d**3 + d**4 / 3, rel=0.015)
    assert m["P2F_PSNR"] == pytest.approx(10 * np.log10(3 / (d**2 / 3)), abs=0.1)


def test_figures_are_stable_across_seeds():
    """Unit icosphere against the noisy 'bumpy' sphere, 20,000 samples, 4 seeds.

    Measured spread over 5 seeds: P2F-PSNR 0.11 dB, P2F 2.6%, HD 2%: the
    bounds below allow about twice that. The same seed gives the same numbers.
    """
    ico = trimesh.creation.icosphere(3)
    bumpy = MESHES["bumpy"]
    runs = [evaluate(ico.vertices, ico.faces, bumpy.vertices, bumpy.faces, n_samples=20_000, seed=s) for s in range(4)]
    values = {k: np.array([r[k] for r in runs]) for k in METRICS}
    assert np.ptp(values["P2F_PSNR"]) < 0.25 and np.ptp(values["P2P_PSNR"]) < 0.25
    for k in ("P2F", "P2P", "CD", "HD"):
        assert np.ptp(values[k]) / values[k].mean() < 0.06, k
    assert np.ptp(values["P2F"]) > 0  # the seed does change the samples
    assert evaluate(ico.vertices, ico.faces, bumpy.vertices, bumpy.faces, n_samples=20_000, seed=2) == runs[2]


def test_bad_input_names_the_mesh():
    ico = trimesh.creation.icosphere(1)
    V, F = np.array(ico.vertices), np.asarray(ico.faces)
    V[3, 1] = np.nan
    with pytest.raises(ValueError, match="mesh to evaluate: NaN or infinite coordinates"):
        evaluate(V, F, ico.vertices, F, n_samples=100)
    with pytest.raises(ValueError, match=r"ground-truth mesh: face \d+ has vertex index out of range"):
        evaluate(ico.vertices, F, ico.vertices[:10], F, n_samples=100)


def test_our_refinement_matches_the_authors_output(official):
    """Elephant, 3 levels, Thingi10K checkpoint: ours against the authors' released output, as surfaces.

    Refined in their float32 unit cube (``normalization="authors"``) and in the
    default float64 one. A vertex-wise check cannot be the criterion: exact and
    near ties between the two halves of a split edge go one way or the other
    with the last bits of the input and of the CPU's floating-point kernels
    (docs/reference.md, "Tie-breaking"), and at level 3 about 30% (float32 unit
    cube) or 60% (float64) of the vertices differ from theirs beyond 1e-5. Two
    surface criteria hold however the ties fall:

    1. with their level 3 as the ground truth, our P2F-PSNR is far above what
       a 1e-3 offset in the unit cube gives (about 65 dB): > 60 dB;
    2. against a common reference, the coarse input (how far refinement moved
       from it), our P2F-PSNR and theirs differ by less than 0.1 dB. Breaking
       the ties by another rule moves this difference within -0.053 .. +0.008
       dB (measured over tie_tolerance 0 and 1e-3, both unit cubes, both
       kernels below), so 0.1 dB is about twice the widest spread ties make.

    Measured on an AMD EPYC without AVX-512, ``ATEN_CPU_CAPABILITY=default`` /
    ``avx2`` (torch's choice there; ``avx512`` stops with an illegal
    instruction on such a CPU):

    =========================  ====================  ====================
    unit cube                  ours vs theirs (dB)   difference vs coarse
    =========================  ====================  ====================
    float32 (their script's)   79.82 / 80.17         +0.0067 / +0.0080 dB
    float64 (the default)      76.14 / 76.15         -0.0533 / -0.0518 dB
    =========================  ====================  ====================

    Printed by ``ATEN_CPU_CAPABILITY=avx2 python -m pytest -s tests/test_metrics.py -k authors_output``.
    """
    V, F = nmr_lite.load_mesh(official / "meshes" / "elephant.obj")
    model = nmr_lite.load_checkpoint(official / "ckpt" / "thingi10k_netparams.dat")
    theirs, F_theirs = nmr_lite.load_mesh(official / "outputs" / "elephant_thingi10k" / "elephant_subd3.obj")
    theirs_vs_coarse = evaluate(theirs, F_theirs, V, F, n_samples=50_000)["P2F_PSNR"]
    for normalization in ("authors", "float64"):
        ours, F3 = nmr_lite.refine(V, F, 3, model=model, normalization=normalization)[-1]
        assert np.array_equal(F3, F_theirs)
        ours_vs_theirs = evaluate(ours, F3, theirs, F_theirs)["P2F_PSNR"]
        difference = evaluate(ours, F3, V, F, n_samples=50_000)["P2F_PSNR"] - theirs_vs_coarse
        print(f"{normalization} unit cube: ours vs theirs {ours_vs_theirs:.2f} dB, "
              f"difference vs coarse {difference:+.4f} dB")
        assert ours_vs_theirs > 60, normalization
        assert abs(difference) < 0.1, normalization


def _box(levels=0):
    """The unit box of trimesh (12 triangles), midpoint-subdivided ``levels`` times: still sharp and flat."""
    box = trimesh.creation.box()
    V, F = np.asarray(box.vertices), np.asarray(box.faces)
    return subdivide(V, F, levels, "midpoint")[-1] if levels else (V, F)


def test_feature_edges_of_a_cube_are_its_twelve_edges():
    V, F = _box()
    E = feature_edges(V, F)
    assert E.dtype == np.int64 and E.shape == (12, 2)
    # every cube edge joins corners that differ in one coordinate; the face diagonals differ in two
    assert np.all(np.count_nonzero(V[E[:, 0]] != V[E[:, 1]], axis=1) == 1)
    assert len(feature_edges(V, F, angle=89.0)) == 12 and len(feature_edges(V, F, angle=91.0)) == 0
    # subdivided: the 12 edges in 8 pieces each, nothing inside the faces
    V3, F3 = _box(3)
    E3 = feature_edges(V3, F3)
    assert len(E3) == 96 and np.all(np.count_nonzero(np.isclose(np.abs(V3[E3]), 0.5), axis=2) >= 2)


@pytest.mark.parametrize("name", ["box", "box3", "loop_box", "bumpy", "open"])
def test_feature_edges_match_the_explicit_loops(name):
    if name == "bumpy":
        V, F = np.asarray(MESHES["bumpy"].vertices), np.asarray(MESHES["bumpy"].faces)
    elif name == "loop_box":
        V, F = subdivide(*_box(), 2, "loop")[-1]
    elif name == "open":  # boundary edges and a face of zero area
        V, F = _box(1)
        F = F[4:]
        V = V.copy()
        V[F[0, 1]] = V[F[0, 0]]
    else:
        V, F = _box(3 if name == "box3" else 0)
    for angle in (5.0, 30.0, 60.0):
        assert np.array_equal(feature_edges(V, F, angle), feature_edges_explicit(V, F, angle)), angle
    assert len(feature_edges(V, F, 5.0)) > 0


def test_feature_distances_and_normal_angles():
    V, E = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0]]), np.array([[0, 1], [1, 2]])
    P = np.array([[0.5, 0.3, 0.4], [2.0, 0, 0], [-3.0, 0, 4]])
    assert np.allclose(feature_distances(P, V, E), [0.5, 1.0, 5.0])
    assert np.all(feature_distances(P, V, np.zeros((0, 2), int)) == np.inf)
    V, F = _box()
    angles = normal_angles(V, F, np.arange(12), V, F[:, ::-1], np.arange(12))  # every face flipped
    assert np.allclose(angles, 180.0)


def test_cube_against_itself_has_no_normal_error():
    V, F = _box()
    m = evaluate(V, F, V, F, n_samples=20_000)
    assert m["NE_feat"] < 1e-6 and m["NE_smooth"] < 1e-6
    # a finer triangulation of the same cube: the same surface, the same normals
    m = evaluate(*_box(3), V, F, n_samples=20_000)
    assert m["NE_feat"] < 1e-6 and m["NE_smooth"] < 1e-6


def test_rounded_cube_is_far_off_near_the_edges():
    """Loop-subdivided cube against the sharp cube: measured 47.6 degrees near the edges, 32.9 away.

    The share of samples near an edge is about 12 edges x 2 x 0.01 / area 6 = 4%, 800 of
    20,000: their mean moves by well under a degree between seeds.
    """
    V, F = _box()
    m = evaluate(*subdivide(V, F, 3, "loop")[-1], V, F, n_samples=20_000)
    assert m["NE_feat"] > 40 and m["NE_smooth"] < m["NE_feat"] - 10
    # a wider radius takes in more of the flatter face interiors
    wide = evaluate(*subdivide(V, F, 3, "loop")[-1], V, F, n_samples=20_000, feature_radius=0.2)
    assert wide["NE_feat"] < m["NE_feat"]
    # the six figures do not depend on the sharpness settings
    assert all(wide[k] == m[k] for k in METRICS)


def test_no_feature_edges_gives_none_not_nan():
    ico = trimesh.creation.icosphere(3)
    assert len(feature_edges(ico.vertices, ico.faces)) == 0
    m = evaluate(1.01 * ico.vertices, ico.faces, ico.vertices, ico.faces, n_samples=5000)
    assert m["NE_feat"] is None and 0 <= m["NE_smooth"] < 1
    assert all(isinstance(m[k], float) for k in METRICS)


def _flat_patch():
    """A 6 x 6 grid over the unit square in z = 0: 50 faces, one boundary loop of 20 edges, the square's sides."""
    return grid(6, height=np.zeros((6, 6)))


def _shrunk_rim(V, F, factor):
    """The patch with its boundary loop scaled by ``factor`` about the square's centre (the inside stays put)."""
    V = V.copy()
    rim = np.concatenate(boundary_loops(F))
    V[rim, :2] = 0.5 + factor * (V[rim, :2] - 0.5)
    return V


def test_a_patch_against_itself_has_no_rim_error():
    V, F = _flat_patch()
    m = boundary_errors(V, F, V, F, n_samples=20_000)
    assert list(m) == list(RIM) and m["RIM_mean"] < 1e-12 and m["RIM_max"] < 1e-12
    # a finer triangulation of the same square has the same rim
    assert boundary_errors(*subdivide(V, F, 2, "midpoint")[-1], V, F, n_samples=20_000)["RIM_max"] < 1e-12


def test_a_shrunk_rim_is_its_distance_plus_the_corners():
    """The rim scaled by 0.9 about the centre: every side of the square moves in by d = 0.05.

    From the shrunk rim to the original, every point is exactly d away. From the
    original to the shrunk one, d too except within d of a corner, where a
    point u from the corner is sqrt(u^2 + d^2) from the shrunk corner: over a
    side of length 1 the mean is d (1 - 2d) + d^2 (sqrt(2) + ln(1 + sqrt(2))),
    0.050739, and the largest is the corner's d sqrt(2). The extent is 1, so
    the unit cube changes nothing. The relative standard error of the sampled
    mean is about 1e-4.
    """
    V, F = _flat_patch()
    d = 0.05
    shrunk = _shrunk_rim(V, F, 0.9)
    m = boundary_errors(shrunk, F, V, F, n_samples=20_000)
    assert m["RIM_mean"] == pytest.approx(d * (1 - 2 * d) + d**2 * (np.sqrt(2) + np.log(1 + np.sqrt(2))), rel=2e-3)
    assert d * np.sqrt(2) * (1 - 5e-3) < m["RIM_max"] <= d * np.sqrt(2) + 1e-12
    # swapped roles: the ground truth's unit cube is now 0.9 wide, distances in its units
    swapped = boundary_errors(V, F, shrunk, F, n_samples=20_000)
    assert swapped["RIM_mean"] == pytest.approx(m["RIM_mean"] / 0.9, rel=2e-3)
    # the same seed gives the same figures, another seed others
    assert boundary_errors(shrunk, F, V, F, n_samples=20_000) == m
    assert boundary_errors(shrunk, F, V, F, n_samples=20_000, seed=1) != m


def test_closed_ground_truth_gives_none_and_a_lost_rim_inf():
    ico = trimesh.creation.icosphere(2)
    V, F = np.asarray(ico.vertices), np.asarray(ico.faces)
    assert boundary_errors(V, F, V, F) == {"RIM_mean": None, "RIM_max": None}
    assert boundary_errors(*_flat_patch(), V, F) == {"RIM_mean": None, "RIM_max": None}  # nothing to compare with
    assert boundary_errors(V, F, *_flat_patch()) == {"RIM_mean": np.inf, "RIM_max": np.inf}  # the rim is gone
    m = evaluate(1.01 * V, F, V, F, n_samples=2000)
    assert m["RIM_mean"] is None and m["RIM_max"] is None


def test_loop_moves_the_rim_a_little_and_midpoint_not_at_all():
    """Loop's boundary rule makes the rim a cubic B-spline of the boundary polygon: it cuts the corners.

    On the flat patch (spacing 0.2) one Loop step moves each corner in by 1/8 of the spacing along both
    sides, to (0.025, 0.025) from it: the original corner is then 0.025 sqrt(2) from the new rim, the
    largest distance. The sides' other points stay on the rim, so the mean is small (measured 0.0032 to
    0.0033 over three seeds).
    """
    V, F = _flat_patch()
    m = boundary_errors(*subdivide(V, F, 1, "loop")[-1], V, F, n_samples=20_000)
    assert 2e-3 < m["RIM_mean"] < 5e-3
    assert 0.025 * np.sqrt(2) * (1 - 1e-2) < m["RIM_max"] <= 0.025 * np.sqrt(2) + 1e-12
    V, F = grid(6)  # the bumpy patch: its rim is a curve in space
    loop = evaluate(*subdivide(V, F, 2, "loop")[-1], V, F, n_samples=20_000)
    assert 1e-4 < loop["RIM_mean"] < 0.02 and loop["RIM_mean"] < loop["RIM_max"] < 0.1
    midpoint = evaluate(*subdivide(V, F, 2, "midpoint")[-1], V, F, n_samples=20_000)
    assert midpoint["RIM_max"] < 1e-12  # midpoints lie on the old boundary edges
    # evaluate's rim figures are boundary_errors with seed + 2
    assert {k: loop[k] for k in RIM} == boundary_errors(*subdivide(V, F, 2, "loop")[-1], V, F, 20_000, seed=2)


@pytest.mark.parametrize("name", ["shrunk", "loop", "hemisphere", "annulus", "closed"])
def test_boundary_errors_match_the_explicit_loops(name):
    V, F = _flat_patch()
    if name == "shrunk":
        A, B = (_shrunk_rim(V, F, 0.9), F), (V, F)
    elif name == "loop":
        A, B = subdivide(*grid(6), 1, "loop")[-1], grid(6)
    elif name == "hemisphere":
        A, B = subdivide(*hemisphere(), 1, "butterfly")[-1], hemisphere()
    elif name == "annulus":  # two loops each
        A, B = (0.97 * annulus()[0], annulus()[1]), annulus()
    else:
        ico = trimesh.creation.icosphere(1)
        A = B = (np.asarray(ico.vertices), np.asarray(ico.faces))
    for seed in (0, 5):
        fast, slow = boundary_errors(*A, *B, n_samples=300, seed=seed), boundary_errors_explicit(*A, *B, n_samples=300, seed=seed)
        assert list(fast) == list(slow) == list(RIM)
        if name == "closed":
            assert fast == slow == {"RIM_mean": None, "RIM_max": None}
        else:
            assert all(abs(fast[k] - slow[k]) < 1e-12 for k in RIM), (fast, slow)
