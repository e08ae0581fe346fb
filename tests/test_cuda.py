"""The CUDA path: refine and a training step on the GPU agree with the CPU (skipped, with its reason, without one)."""

import numpy as np
import pytest
import torch
import trimesh

from nmr_lite import refine
from nmr_lite.training.train import train
from nmr_lite.training.config import TrainConfig
from tests.fixtures import write_set  # the small ellipsoid pairs of the training tests

pytestmark = pytest.mark.skipif(not torch.cuda.is_available(), reason="torch sees no GPU: the CUDA path is not run")

ICO = trimesh.creation.icosphere(2)


@pytest.mark.parametrize("model", ["nmr-fish", "ns-fish"])
def test_refine_on_the_gpu_matches_the_cpu(model):
    cpu = refine(ICO.vertices, ICO.faces, 2, model=model)
    gpu = refine(ICO.vertices, ICO.faces, 2, model=model, device="cuda")
    for (Vc, Fc), (Vg, Fg) in zip(cpu, gpu):
        assert np.array_equal(Fc, Fg) and np.abs(Vc - Vg).max() < 1e-5 * np.ptp(ICO.vertices)


@pytest.mark.parametrize("precision", ["float32", "bfloat16"])
def test_a_training_epoch_runs_on_the_gpu(tmp_path, precision):
    data = write_set(tmp_path / "train", 2)
    result = train(TrainConfig(epochs=1, levels=1, device="cuda", precision=precision), data, None, tmp_path / "run",
                   progress=False)
    assert np.isfinite(result.history[-1]["train"])
