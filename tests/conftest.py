"""Pytest fixtures over the shared meshes and builders of tests/fixtures.py, the authors' files, and the ``kernels`` mark."""

import numpy as np
import pytest
import torch

from nmr_lite.checkpoints.shipped import AUTHORS_RELEASE_ENV, authors_release
from nmr_lite.data.pairs import make_pair, save_pair
from tests.fixtures import MESHES, OPEN, OPEN_PATCHES, write_set


@pytest.fixture(params=sorted(MESHES))
def closed_mesh(request):
    """``(name, V, F)`` of a small closed, manifold, oriented mesh."""
    m = MESHES[request.param]
    return request.param, np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


@pytest.fixture(params=sorted(OPEN))
def open_mesh(request):
    """``(name, V, F)`` of a small open, manifold, oriented mesh."""
    V, F = OPEN[request.param]
    return request.param, V, F


@pytest.hookimpl(tryfirst=True)  # before -m selects by marks
def pytest_collection_modifyitems(items):
    """Mark every test that uses :func:`official` ``kernels``: ``.ci/run`` runs them again on AVX2 and default kernels."""
    for item in items:
        if "official" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.kernels)


@pytest.fixture
def official():
    """The folder of the authors' released files (:func:`nmr_lite.checkpoints.shipped.authors_release`), or skip."""
    folder = authors_release()
    if folder is None:
        pytest.skip(f"the authors' released files were not found: set {AUTHORS_RELEASE_ENV} to a folder laid out "
                    "like their repository (ckpt/, meshes/, outputs/), or put it at ../shared/reference/official_nmr")
    return folder


@pytest.fixture
def one_thread():
    """Tiny meshes train several times faster on one thread than on two busy cores."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture
def data(tmp_path):
    """``(train, val)``: folders of 4 and 2 small ellipsoid pairs (:func:`tests.fixtures.write_set`)."""
    return write_set(tmp_path / "train", 4), write_set(tmp_path / "val", 2, seed=100)


@pytest.fixture(scope="session")
def open_pairs(tmp_path_factory):
    """A folder of two open training pairs (a heightfield and a cylinder, two levels), made once."""
    folder = tmp_path_factory.mktemp("open")
    for k, name in enumerate(("heightfield", "cylinder")):
        V, F = OPEN_PATCHES[name]
        save_pair(folder / f"{name}.npz", make_pair(V, F, 120 + 10 * k, levels=2, seed=k, name=name, progress=False))
    return folder
