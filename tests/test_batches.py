"""Samples and batches: a batch is the disjoint union of its meshes, closed or open, for one forward pass."""

import numpy as np
import pytest
import torch

from nmr_lite.batches import collate, load_samples
from nmr_lite.operators import join_levels
from nmr_lite.topology import subdivision_levels
from nmr_lite.train_config import TrainConfig, build_model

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
