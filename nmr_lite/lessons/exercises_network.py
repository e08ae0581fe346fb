"""The checks of the exercises of the network lessons: graph attention aggregation and training on one fish.

Each is an :func:`nmr_lite.lessons.exercises.exercise`, compared with :mod:`nmr_lite.nmr.model`,
:mod:`nmr_lite.nmr.loss`, :mod:`nmr_lite.evaluation.metrics` and :mod:`nmr_lite.data.pairs`.
"""

import igl
import numpy as np
import torch

from nmr_lite.data.pairs import TrainingPair, level_vertex_counts
from nmr_lite.lessons.exercises import as_array, compare, exercise, expect, require
from nmr_lite.nmr.loss import deep_supervision
from nmr_lite.mesh.checks import normalize_unit_cube
from nmr_lite.evaluation.metrics import psnr, vertex_distances
from nmr_lite.nmr.model import NMR, GraphAttentionAggregation, channel_normalize
from nmr_lite.baselines.subdivision import subdivide


# --- notebook 03: graph attention aggregation --------------------------------------------------------


@exercise(1)
def check_channel_normalize(my_channel_normalize, f):
    """The attention lesson's exercise 1: eq. 6 on the features ``f`` (n, 6, C), and on six equal edges.

    Examples
    --------
    >>> check_channel_normalize(channel_normalize, torch.randn(10, 6, 4))
    exercise 1: correct
    """
    mine = my_channel_normalize(f)
    compare("the edge features f_ex", channel_normalize(f), mine, ("vertex", "edge", "channel"), atol=1e-5)
    flat = torch.full((1, 6, f.shape[2]), 0.7)
    compare("six equal edges", torch.zeros_like(flat), my_channel_normalize(flat), ("vertex", "edge", "channel"))


@exercise(2)
def check_pooling_weights(average_weights, max_weights, f):
    """The attention lesson's exercise 2: eq. 9 with your weights is average and max pooling of ``f`` (n, 6, C).

    Examples
    --------
    >>> uniform = lambda f: torch.full_like(f, 1 / 6)
    >>> check_pooling_weights(uniform, uniform, torch.arange(6.0).reshape(1, 6, 1))
    Traceback (most recent call last):
    nmr_lite.lessons.exercises.ExerciseError: exercise 2, max pooling by eq. 9, vertex 0, channel 0: expected 5, got 2.5
    """
    spatial = torch.zeros(len(f), 6, 3)  # average and max pooling ignore it
    for name, weights_of in (("average", average_weights), ("max", max_weights)):
        w = torch.as_tensor(weights_of(f), dtype=f.dtype)
        expect(f"{name}_weights: the shape", tuple(f.shape), tuple(w.shape))
        require((w >= 0).all(), f"{name}_weights: expected weights >= 0, got {w.min().item():.6g}")
        compare(f"{name}_weights: the sum over the six edges", torch.ones(len(f), f.shape[2]), w.sum(dim=1),
                 ("vertex", "channel"), atol=1e-6)
        compare(f"{name} pooling by eq. 9", GraphAttentionAggregation(f.shape[2], name)(f, spatial),
                 (w * f).sum(dim=1), ("vertex", "channel"), atol=1e-6)


@exercise(3)
def check_median_aggregation(MedianAggregation, train_median, f, tiny_training):
    """The attention lesson's exercise 3: the median of the six edges, then an NMR with it, trained a few steps.

    Examples
    --------
    >>> class MedianAggregation(torch.nn.Module):
    ...     def forward(self, f, spatial):
    ...         raise NotImplementedError("exercise 3: your code here")
    >>> check_median_aggregation(MedianAggregation, None, torch.randn(10, 6, 4), None)
    exercise 3: not attempted yet (`MedianAggregation` is still the stub)
    """
    pooled = as_array(MedianAggregation()(f, torch.zeros(len(f), 6, 3)))
    lower = f.median(dim=1).values.numpy()  # torch's convention: the lower of the two middle values
    middle = f.sort(dim=1).values[:, 2:4].mean(dim=1).numpy()  # numpy's: their mean
    if pooled.shape != lower.shape or not np.allclose(pooled, lower):
        compare("the median of the edge features f_ex (numpy's or torch's)", middle, pooled, ("vertex", "channel"),
                 atol=1e-6)
    model, losses = train_median()
    expect("train_median: the model's graph_attention_aggregation", MedianAggregation.__name__,
            type(model.graph_attention_aggregation).__name__)
    require(len(losses) >= 2 and np.isfinite(losses).all() and losses[-1] < losses[0],
             f"train_median: expected losses that go down, got {np.round(losses, 5).tolist()}")
    torch.manual_seed(0)
    average = tiny_training(NMR(aggregation="average"), steps=len(losses))
    print(f"loss over {len(losses)} steps: median {losses[0]:.5f} -> {losses[-1]:.5f}, "
          f"average pooling {average[0]:.5f} -> {average[-1]:.5f}")


# --- notebook 04: one fish -----------------------------------------------------------------------------


@exercise(1)
def check_psnr_from_distances(psnr_from_distances, d):
    """The fish lesson's exercise 1: the PSNR of the distances ``d``, and of random ones.

    Examples
    --------
    >>> check_psnr_from_distances(lambda d: 10 * np.log10(3 / np.mean(np.square(d))), np.full(10, 0.01))
    your PSNR of d: 44.77 dB
    exercise 1: correct
    """
    for name, dist in (("d", d), ("random distances", np.random.default_rng(1).uniform(0, 0.01, 1000))):
        mine = float(psnr_from_distances(dist))
        compare(name, psnr(np.mean(dist ** 2)), mine, (), rtol=1e-6)
    print(f"your PSNR of d: {psnr_from_distances(d):.2f} dB")


@exercise(2)
def check_midpoint_loss(midpoint_loss, samples):
    """The fish lesson's exercise 2: eq. 11 for midpoint subdivision of every sample, 1 and 2 levels.

    Examples
    --------
    >>> def midpoint_loss(sample, levels):
    ...     raise NotImplementedError("exercise 2: your code here")
    >>> check_midpoint_loss(midpoint_loss, ["a sample"])  # the stub raises before the sample is read
    exercise 2: not attempted yet (`midpoint_loss` is still the stub)
    """
    for sample in samples:
        for levels in (1, 2):
            mine = float(midpoint_loss(sample, levels))
            pred = [torch.as_tensor(V, dtype=torch.float32) for V, _ in subdivide(sample.V.numpy(), sample.F, levels)]
            expected = float(deep_supervision(pred, sample.gt[:len(pred[-1])])[0])
            compare(f"{sample.name}, {levels} levels", expected, mine, (), rtol=1e-4)


@exercise(3)
def check_training_pair(make_and_measure_pair, fine):
    """The fish lesson's exercise 3: a pair of about 100 faces and 2 levels from ``fine`` (V, F), and its distances.

    Examples
    --------
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> check_training_pair(lambda V_fine, F_fine: ((V_fine, F_fine), None), (V, F))
    Traceback (most recent call last):
    nmr_lite.lessons.exercises.ExerciseError: exercise 3, expected a TrainingPair, got tuple
    """
    pair, distances = make_and_measure_pair(*fine)
    require(isinstance(pair, TrainingPair), f"expected a TrainingPair, got {type(pair).__name__}")
    expect("the pair's levels", 2, pair.levels)
    require(abs(len(pair.F) - 100) <= 4, f"expected about 100 coarse faces (96 to 104), got {len(pair.F)}")
    expect("ground-truth points, one per level-2 vertex", level_vertex_counts(len(pair.V), len(pair.F), 2)[-1],
            len(pair.gt))
    compare("the coarse vertices are their own ground truth", pair.V, pair.gt[:len(pair.V)], ("vertex",))
    expected = vertex_distances(pair.gt, normalize_unit_cube(fine[0])[0], fine[1])
    compare("the distances of the ground-truth points, in the pair's coordinates", expected, distances,
             ("point",), atol=1e-7)
    print(f"{len(pair.F)} coarse faces, {len(pair.gt)} ground-truth points, "
          f"farthest from the fine surface: {expected.max():.1e} (unit cube)")


@exercise(4)
def check_signed_offsets(signed_offsets, inputs):
    """The fish lesson's exercise 4: every coarse vertex's signed distance to its fine surface, outside positive.

    ``inputs`` maps a name to ``(V_coarse, V_fine, F_fine)`` (closed fine meshes); compared with
    ``igl.signed_distance`` to 1e-9 of the unit cube.

    Examples
    --------
    >>> import trimesh
    >>> ball = trimesh.creation.icosphere(3)
    >>> outside = lambda V, V_fine, F_fine: np.linalg.norm(V, axis=1) - 1  # the unit sphere's signed distance
    >>> check_signed_offsets(outside, {"ball": (1.01 * ball.vertices[:12], ball.vertices, ball.faces)})
    ball: median offset +1.00e-02, 100% of the coarse vertices outside
    exercise 4: correct
    """
    for name, (V, V_fine, F_fine) in inputs.items():
        mine = as_array(signed_offsets(V, V_fine, F_fine)).astype(np.float64)
        expected = igl.signed_distance(np.asarray(V, dtype=np.float64), np.asarray(V_fine, dtype=np.float64),
                                       np.asarray(F_fine, dtype=np.int64), sign_type=igl.SIGNED_DISTANCE_TYPE_WINDING_NUMBER)[0]
        compare(f"{name}: the signed offsets", expected, mine, ("vertex",), atol=1e-9)
        print(f"{name}: median offset {np.median(mine):+.2e}, {np.mean(mine > 0):.0%} of the coarse vertices outside")
