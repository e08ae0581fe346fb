"""The checks of the exercises of the refinement lessons: past the training level, styles, adaptive refinement.

Each is an :func:`nmr_lite.lessons.exercises.exercise`, compared with :mod:`nmr_lite.baselines.subdivision`,
:mod:`nmr_lite.evaluation.metrics`, :func:`nmr_lite.api.refine` and :mod:`nmr_lite.adaptive.red_green`.
"""

import tempfile

import numpy as np
import torch

from nmr_lite.adaptive.policy import budget_marks, dihedral_indicator
from nmr_lite.adaptive.red_green import output_faces, red_green
from nmr_lite.api import refine
from nmr_lite.data.cad_parts import plane_distances
from nmr_lite.nmr.connectivity import edge_topology
from nmr_lite.lessons.exercises import WrongAnswer, compare, exercise, expect, require
from nmr_lite.mesh.checks import boundary_loops
from nmr_lite.evaluation.metrics import evaluate, feature_edges
from nmr_lite.nmr.model import NMR
from nmr_lite.baselines.subdivision import butterfly_subdivide, loop_beta, loop_subdivide


# --- notebook 05: past the training level ------------------------------------------------------------


@exercise(1)
def check_loop_beta(my_loop_beta):
    """The levels lesson's exercise 1: Loop's (1987) beta at valences 3 to 12.

    Examples
    --------
    >>> check_loop_beta(lambda n: 3 / 16 if n == 3 else 3 / (8 * n))  # Warren's weights
    Traceback (most recent call last):
    nmr_lite.lessons.exercises.ExerciseError: exercise 1, valence 4: expected 0.121094, got 0.09375
    """
    for n in range(3, 13):
        mine = float(my_loop_beta(n))
        compare(f"valence {n}", loop_beta(n, "loop"), mine, (), rtol=1e-9)


@exercise(2)
def check_butterfly_point(butterfly_point, V, F):
    """The levels lesson's exercise 2: every edge's butterfly point against ``butterfly_subdivide``, and w = 0.

    Examples
    --------
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> check_butterfly_point(lambda V, F, a, b, w=1 / 16: V[a], V, F)
    Traceback (most recent call last):
    nmr_lite.lessons.exercises.ExerciseError: exercise 2, edge (0, 1): expected [0.5, 0.5, 0. ], got [1., 0., 0.]
    """
    E, _ = edge_topology(F)
    V1, _ = butterfly_subdivide(V, F)
    for e, (a, b) in enumerate(E.tolist()):  # new vertex nV + e sits on edge e
        mine = butterfly_point(V, F, a, b)
        compare(f"edge {(a, b)}", V1[len(V) + e], mine, (), atol=1e-12)
        compare(f"edge {(a, b)}, w = 0 (the midpoint)", (V[a] + V[b]) / 2, butterfly_point(V, F, a, b, w=0),
                 (), atol=1e-12)


@exercise(3)
def check_scale_gap(scale_gap, networks, V, F, a=0.25):
    """The levels lesson's exercise 3: ``scale_gap`` of every network on (V, F) scaled by ``a``; NMR's is 0.

    Examples
    --------
    >>> def scale_gap(model, V, F, a, levels=2):
    ...     raise NotImplementedError("exercise 3: your code here")
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> check_scale_gap(scale_gap, {"an untrained NMR": NMR()}, torch.as_tensor(V, dtype=torch.float32), F)
    exercise 3: not attempted yet (`scale_gap` is still the stub)
    """
    for name, net in networks.items():
        mine = float(scale_gap(net, V, F, a))
        with torch.no_grad():
            expected = float((net(a * V, F, 2)[-1] / a - net(V, F, 2)[-1]).abs().max())
        compare(name, expected, mine, (), rtol=1e-3, atol=1e-9)
        print(f"{name}: refining the blob scaled by {a} and scaling back moves a vertex by up to {mine:.2e}")
        if isinstance(getattr(net, "network", net), NMR):  # what the notebook argues: NMR divides the scale out, neural subdivision does not
            require(mine < 1e-6, f"{name}: NMR divides the scale out, expected a gap below 1e-6, got {mine:.2e}")
        else:
            require(mine > 1e-3, f"{name}: neural subdivision reads the scale, expected a gap above 1e-3, "
                                  f"got {mine:.2e}")


@exercise(4)
def check_rim_points(rim_points, V, F):
    """The levels lesson's exercise 4: the four-point rule on every boundary edge, against ``butterfly_subdivide``.

    Examples
    --------
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> check_rim_points(lambda V, F: {}, V, F[1:])  # the tetrahedron without a face: a triangular hole
    Traceback (most recent call last):
    nmr_lite.lessons.exercises.ExerciseError: exercise 4, the number of boundary edges: expected 3, got 0
    """
    mine = rim_points(V, F)
    E, _ = edge_topology(F)
    index = {tuple(e): k for k, e in enumerate(E.tolist())}
    expect("the number of boundary edges", sum(len(loop) for loop in boundary_loops(F)), len(mine))
    butterfly, loop = butterfly_subdivide(V, F)[0], loop_subdivide(V, F)[0]
    for (a, b), point in mine.items():
        if (a, b) not in index:
            raise WrongAnswer(f"edge {(a, b)}: not an edge (a, b) with a < b of the mesh")
        new = len(V) + index[a, b]  # new vertex nV + e sits on edge e
        compare(f"boundary edge {(a, b)}", butterfly[new], point, (), atol=1e-12)
        compare(f"boundary edge {(a, b)}, Loop's rim (the midpoint)", (V[a] + V[b]) / 2, loop[new], (),
                 atol=1e-12)


# --- notebook 06: refinement styles --------------------------------------------------------------------


@exercise(1)
def check_feature_edges(my_feature_edges, gt, cube):
    """The styles lesson's exercise 1: feature edges of ``gt`` (V, F) at 20, 30, 60 degrees and of ``cube``.

    Examples
    --------
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> check_feature_edges(lambda V, F, angle=30.0: np.zeros((0, 2), int), (V, F), (V, F))
    Traceback (most recent call last):
    nmr_lite.lessons.exercises.ExerciseError: exercise 1, the gear's ground truth, 20 degrees: expected shape (6, 2), got (0, 2)
    """
    for deg in (20, 30, 60):
        mine = my_feature_edges(*gt, deg)
        compare(f"the gear's ground truth, {deg} degrees", feature_edges(*gt, deg), mine, ("edge",))
    for deg, n in ((30, 24), (95, 0)):
        expect(f"the cube, {deg} degrees: the number of feature edges", n, len(my_feature_edges(*cube, deg)))


@exercise(2)
def check_sharpness(sharpness, refined, gt):
    """The styles lesson's exercise 2: (NE_feat, NE_smooth) of every refined mesh against ``evaluate``.

    Examples
    --------
    >>> def sharpness(V, F, V_gt, F_gt, n_samples=20_000, seed=0, angle=30.0, radius=0.01):
    ...     raise NotImplementedError("exercise 2: your code here")
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> check_sharpness(sharpness, {"midpoint": (V, F)}, (V, F))
    exercise 2: not attempted yet (`sharpness` is still the stub)
    """
    for name, (V, F) in refined.items():
        for deg in (30, 60):
            mine = np.asarray(sharpness(V, F, *gt, n_samples=20_000, angle=deg), dtype=float)
            expected = evaluate(V, F, *gt, n_samples=20_000, feature_angle=deg)
            compare(f"the gear refined by {name}, {deg} degrees: (NE_feat, NE_smooth)",
                     [expected["NE_feat"], expected["NE_smooth"]], mine, ("figure",), rtol=1e-6)


@exercise(3)
def check_box_style(train_box_style, cube, fish, bulge):
    """The styles lesson's exercise 3: a model trained on a box keeps ``cube`` flatter (``bulge``) than ``fish``.

    Both networks as published (``rules="none"``): ``fish``'s rules (:mod:`nmr_lite.rules.layer`) are left off,
    since a model fresh from ``nmr-lite train`` records none, and the CAD rules would keep the cube a cube.

    Examples
    --------
    >>> def train_box_style(workdir):
    ...     raise NotImplementedError("exercise 3: your code here")
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> check_box_style(train_box_style, (V, F), NMR(), lambda V: 0.0)
    exercise 3: not attempted yet (`train_box_style` is still the stub)
    """
    with tempfile.TemporaryDirectory(prefix="nmr_lite_06_ex3_") as workdir:
        model = train_box_style(workdir)
    expect("the model", "NMR", type(model).__name__)
    require(model.metadata.get("data", {}).get("train", {}).get("files", 0) >= 1,
             "expected a model loaded from a checkpoint of nmr_lite.training.train (its metadata names the training pairs)")
    mine = bulge(refine(*cube, 2, model=model, rules="none")[-1][0])
    theirs = bulge(refine(*cube, 2, model=fish, rules="none")[-1][0])  # the fish's network as published
    print(f"cube bulge at level 2: your box style {mine:.4f}, nmr-fish's network {theirs:.4f}")
    require(mine < 0.5 * theirs, f"the cube refined by your model: expected a bulge below half of nmr-fish's "
                                  f"network's ({0.5 * theirs:.4f}), got {mine:.4f}")


@exercise(4)
def check_plane_distances(off_plane, coarse, refined):
    """The styles lesson's exercise 4: how far every refined face of a CAD part is from its coarse face's plane.

    ``coarse`` is ``(Vc, Fc)``, ``refined`` maps a method's name to its refinement ``(V, F)`` of ``coarse``.

    Examples
    --------
    >>> from nmr_lite.nmr.topology import midpoint_subdivide
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> refined = {"midpoint": midpoint_subdivide(V, F)[:2]}
    >>> check_plane_distances(lambda Vc, Fc, V, F: np.ones(len(F)), (V, F), refined)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    nmr_lite.lessons.exercises.ExerciseError: exercise 4, the plate refined by midpoint, face 0: expected ..., got 1 (16 of 16 differ)
    >>> check_plane_distances(plane_distances, (V, F), refined)
    exercise 4: correct
    """
    for name, (V, F) in refined.items():
        mine = off_plane(*coarse, V, F)
        compare(f"the plate refined by {name}", plane_distances(*coarse, V, F), mine, ("face",), atol=1e-12)


# --- notebook 07: adaptive refinement ------------------------------------------------------------------


def _random_levels(F, levels=3, fraction=0.2, seed=0):
    """``levels`` red-green levels of ``F`` by random marks: ``[(F_l, green_l, marks_l, level_l), ...]``."""
    rng, out, green = np.random.default_rng(seed), [], None
    for _ in range(levels):
        marked = rng.random(len(F)) < fraction
        level = red_green(F, marked, green)
        out.append((F, green, marked, level))
        F, green = level.faces, level.green
    return out


@exercise(1)
def check_next_to_green(next_to_green, meshes):
    """The adaptive lesson's exercise 1: which new vertices have a green face beside their edge.

    Examples
    --------
    >>> square = {"square": (np.eye(4, 3), np.array([[0, 1, 2], [0, 2, 3]]))}
    >>> check_next_to_green(lambda level: np.zeros(len(level.edges), dtype=bool), square)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    nmr_lite.lessons.exercises.ExerciseError: exercise 1, square, level 1, new vertex 0: expected True, got False ...
    """
    for name, (V, F) in meshes.items():
        for l, (_, _, _, level) in enumerate(_random_levels(F, fraction=0.5), 1):
            mine = next_to_green(level)
            first = level.faces[level.green[:, 0], 1]  # (x, q, z): the new vertex q of every green pair
            compare(f"{name}, level {l}", np.isin(level.n_coarse + np.arange(len(level.edges)), first), mine,
                     ("new vertex",))


@exercise(2)
def check_closure_faces(closure_faces, meshes):
    """The adaptive lesson's exercise 2: the face count of one red-green level, against ``output_faces``.

    Examples
    --------
    >>> tet = {"tetrahedron": (np.eye(4, 3), np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]]))}
    >>> check_closure_faces(lambda F, marked: len(F) + 3 * int(marked.sum()), tet)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    nmr_lite.lessons.exercises.ExerciseError: exercise 2, tetrahedron, marks ...: expected ..., got ...
    """
    for name, (V, F) in meshes.items():
        rng = np.random.default_rng(len(F))
        for fraction in (0.0, 0.05, 0.2, 0.5, 1.0):
            marked = rng.random(len(F)) < fraction
            mine = int(closure_faces(F, marked))
            expect(f"{name}, marks {np.flatnonzero(marked)[:4].tolist()}...", output_faces(F, marked), mine)


@exercise(3)
def check_longest_edge(longest_edge, V, F, V_gt, F_gt, budget, *, model):
    """The adaptive lesson's exercise 3: the longest edge of every face, then P2F-PSNR at one budget by it.

    Examples
    --------
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])
    >>> check_longest_edge(lambda V, F: np.ones(len(F)), V, F, V, F, 10, model=None)
    Traceback (most recent call last):
    nmr_lite.lessons.exercises.ExerciseError: exercise 3, longest edges, face 0: expected 1.41421, got 1 (4 of 4 differ)
    """
    mine = longest_edge(V, F)
    expected = np.linalg.norm(V[F[:, [1, 2, 0]]] - V[F], axis=2).max(axis=1)
    compare("longest edges", expected, mine, ("face",), rtol=1e-9)
    for label, indicator in (("longest edge", longest_edge), ("dihedral_indicator", dihedral_indicator)):
        where = budget_marks(F, indicator(V, F), budget)  # one level: no green faces to count
        Vl, Fl = refine(V, F, 1, model=model, where=where)[0]
        print(f"{label}: {len(Fl)} faces, P2F-PSNR {evaluate(Vl, Fl, V_gt, F_gt, n_samples=20_000)['P2F_PSNR']:.2f} dB")
