"""Shared fixtures: small closed meshes of different character."""

from pathlib import Path

import numpy as np
import pytest
import trimesh

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
OFFICIAL = SHARED / "reference" / "official_nmr"


def _closed_meshes():
    rng = np.random.default_rng(0)
    ico = trimesh.creation.icosphere(2)
    bumpy = trimesh.creation.icosphere(2)
    bumpy.vertices *= 1 + 0.1 * rng.standard_normal((len(bumpy.vertices), 1))
    return {
        "cube": trimesh.creation.box(),
        "icosphere": ico,
        "torus": trimesh.creation.torus(1.0, 0.35, major_sections=16, minor_sections=8),
        "bumpy": bumpy,
        "capsule": trimesh.creation.capsule(height=1.0, radius=0.4, count=[8, 8]),
    }


MESHES = _closed_meshes()


@pytest.fixture(params=sorted(MESHES))
def closed_mesh(request):
    """``(name, V, F)`` of a small closed, manifold, oriented mesh."""
    m = MESHES[request.param]
    return request.param, np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


@pytest.fixture
def official():
    """Path to the authors' released artefacts, or skip with the reason."""
    if not OFFICIAL.is_dir():
        pytest.skip(f"the authors' reference data is not at {OFFICIAL} (../shared absent)")
    return OFFICIAL
