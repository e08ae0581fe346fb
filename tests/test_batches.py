"""Samples and batches: a batch is the disjoint union of its meshes, closed or open, for one forward pass."""

import numpy as np
import pytest
import torch

from nmr_lite.data.batches import ADAPTIVE_MARKS, adaptive_sample, collate, load_samples
from nmr_lite.nmr.operators import join_levels
from nmr_lite.nmr.topology import subdivision_levels
from nmr_lite.training.config import TrainConfig, build_model

pytestmark = pytest.mark.usefixtures("one_thread")


def test_collate_joins_meshes_into_one_disjoint_union(data):
    samples = load_samples(data[0], 2)[:3]
    batch = collate(samples)
    for mine, direct in zip((ops.level for ops in batch.topology), subdivision_levels(batch.F, 2)):  # the union's own
        assert np.array_equal(mine.edges, direct.edges) and mine.n_coarse == direct.n_coarse
        assert np.array_equal(np.unique(np.sort(mine.faces, axis=1), axis=0), np.unique(np.sort(direct.faces, axis=1), axis=0))
    for l, ops in enumerate(batch.topology):  # every mesh's own topology, read through the union's gt
        for key in ("edges", "faces", "flaps"):  # the same elements, as rows of vertex positions
            union = batch.gt[torch.as_tensor(getattr(ops.level, key))].flatten(1).numpy()
            own = torch.cat([s.gt[torch.as_tensor(getattr(s.topology[l].level, key))] for s in samples])
            own = own.flatten(1).numpy()
            assert len(union) == len(own) and np.array_equal(np.unique(union, axis=0), np.unique(own, axis=0)), key
        sizes = [s.topology[l].level.n_coarse + len(s.topology[l].level.edges) for s in samples]
        expected = torch.cat([torch.full((n,), 1 / (3 * n)) for n in sizes])  # 1 / (K nV_l(k))
        torch.testing.assert_close(batch.weights[l].sort().values, expected.sort().values)


@pytest.mark.parametrize("kind, levels", [("nmr", 1), ("ns", 2)])
def test_one_forward_on_a_batch_equals_one_per_mesh(data, kind, levels):
    # NMR over one level only: from level 2 on, float rounding in bigger matrix products can flip the
    # exact longest-edge ties between the two halves of a split edge (docs/reference.md, Tie-breaking) and so the frame.
    # Neural subdivision has no such ties and recomputes its edges from the faces, so two levels
    # check that the union numbers new vertices as subdivision_levels would.
    samples = load_samples(data[0], levels)[:3]
    torch.manual_seed(0)
    model = build_model(TrainConfig(model=kind))
    with torch.no_grad():  # each mesh's own refinement as its "ground truth"
        samples = [s._replace(gt=model(s.V, s.F, levels, topology=s.topology)[-1]) for s in samples]
        batch = collate(samples)
        union = model(batch.V, batch.F, levels, topology=batch.topology)[-1]
    torch.testing.assert_close(union, batch.gt, rtol=0, atol=1e-5)


def test_collate_of_open_meshes_equals_the_union_built_directly(open_pairs):
    samples = load_samples(open_pairs, 2)
    batch = collate(samples)
    union = subdivision_levels(batch.F, 2)
    for joined, direct, ops in zip(batch.topology, union, batch.topology):
        assert np.array_equal(joined.level.edges, direct.edges)
        assert np.array_equal(joined.level.flaps, direct.flaps)  # -1 corners stay -1
        assert (direct.flaps == -1).any()
        assert {tuple(f) for f in joined.level.faces.tolist()} == {tuple(f) for f in direct.faces.tolist()}
        assert torch.equal(ops.used, torch.as_tensor(direct.flaps[:, :, 1] >= 0))
    for w in batch.weights:
        assert float(w.sum()) == pytest.approx(1.0)
    _, _, maps = join_levels([(len(s.V), s.F, [lv.level for lv in s.topology]) for s in samples])
    for m, s in zip(maps, samples):
        assert torch.equal(batch.gt[torch.as_tensor(m)], s.gt)


@pytest.mark.parametrize("marks", ADAPTIVE_MARKS)
@pytest.mark.parametrize("kind", ["closed", "open"])
def test_an_adaptive_sample_takes_the_ground_truth_of_the_uniform_vertex_at_its_point(data, open_pairs, marks, kind):
    # with the uniform midpoint subdivision as "ground truth", an adaptive vertex's ground truth must be
    # the adaptive midpoint subdivision's position: both are the same point of the coarse surface
    [uniform] = load_samples(data[0] if kind == "closed" else open_pairs, 2)[:1]
    P = uniform.V
    for ops in uniform.topology:
        P = ops.subdivide @ P
    uniform = uniform._replace(gt=P)
    sample = adaptive_sample(uniform, marks, seed=3)
    P = uniform.V
    for ops in sample.topology:
        P = ops.subdivide @ P
    assert len(sample.gt) == len(sample.known) == len(P) < len(uniform.gt)  # refined somewhere, not everywhere
    assert bool(sample.known.all())  # these two levels split only edges of the uniform hierarchy
    torch.testing.assert_close(sample.gt, P, rtol=0, atol=1e-6)
    if kind == "open":
        assert all(ops.used is not None and not bool(ops.used.all()) for ops in sample.topology)


def test_adaptive_copies_join_a_batch_with_each_mesh_counted_once(data):
    samples = load_samples(data[0], 2, adaptive=2)
    assert [s.name for s in samples[4:7]] == ["e0~random0", "e0~curvature1", "e1~random2"]
    assert len(samples) == 12 and samples[5].known is not None and samples[0].known is None
    batch = collate([samples[0], samples[5], samples[6]])
    for w, ops in zip(batch.weights, batch.topology):
        assert len(w) == ops.subdivide.shape[0] and float(w.sum()) == pytest.approx(1.0)
    model = build_model(TrainConfig(model="nmr", model_kwargs={"boundary": True}))
    levels = model(batch.V, batch.F, 2, topology=batch.topology)
    assert [len(P) for P in levels] == [ops.subdivide.shape[0] for ops in batch.topology]
    assert all(bool(torch.isfinite(P).all()) for P in levels)


def test_an_unknown_vertex_gets_no_weight(data):
    sample = adaptive_sample(load_samples(data[0], 2)[0], "curvature", seed=0)
    known = sample.known.clone()
    known[len(sample.V)] = False  # as for a vertex on an edge the uniform levels never split
    batch = collate([sample._replace(known=known)])
    assert float(batch.weights[0][len(sample.V)]) == 0.0
    assert float(batch.weights[0].sum()) == pytest.approx(1.0) and float(batch.weights[1].sum()) == pytest.approx(1.0)


def test_adaptive_sample_names_the_marks_it_knows():
    with pytest.raises(ValueError, match="marks must be one of"):
        adaptive_sample(None, "uniform", 0)
