"""Shared fixtures (small closed meshes of different character, the authors' files) and the ``kernels`` mark."""

import numpy as np
import pytest
import trimesh

from nmr_lite.checkpoint import AUTHORS_RELEASE_ENV, authors_release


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


@pytest.hookimpl(tryfirst=True)  # before -m selects by marks
def pytest_collection_modifyitems(items):
    """Mark every test that uses :func:`official` ``kernels``: ``.ci/run`` runs them again on AVX2 and default kernels."""
    for item in items:
        if "official" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.kernels)


@pytest.fixture
def official():
    """The folder of the authors' released files (:func:`nmr_lite.checkpoint.authors_release`), or skip."""
    folder = authors_release()
    if folder is None:
        pytest.skip(f"the authors' released files were not found: set {AUTHORS_RELEASE_ENV} to a folder laid out "
                    "like their repository (ckpt/, meshes/, outputs/), or put it at ../shared/reference/official_nmr")
    return folder
