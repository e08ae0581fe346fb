"""refine on meshes with boundary: the classic schemes keep the rim, and a bad method is named."""

import numpy as np
import pytest

from nmr_lite import refine
from nmr_lite.mesh.checks import boundary_loops, validate_mesh
from nmr_lite.baselines.subdivision import subdivide
from tests.fixtures import grid, half_sphere, SQUARE


def _patch():
    """A bump over the unit square whose boundary lies in z = 0 (the rim must stay there)."""
    x, y = np.meshgrid(np.linspace(0, 1, 7), np.linspace(0, 1, 7))
    return grid(7, height=5 * x * (1 - x) * y * (1 - y) * (1 + x))


@pytest.mark.parametrize("method", ["midpoint", "loop", "butterfly", "modified-butterfly", "modified_butterfly"])
def test_refine_open_meshes_with_every_classic_scheme(method):
    for V, F in (_patch(), half_sphere()):
        levels = refine(V, F, 3, method=method)
        coarse = boundary_loops(F)
        for l, (Vl, Fl) in enumerate(levels, 1):
            assert np.isfinite(Vl).all() and len(Fl) == 4**l * len(F) and Vl.dtype == np.float64
            validate_mesh(Vl, Fl, allow_boundary=True)
            loops = boundary_loops(Fl)
            assert sorted(map(len, loops)) == sorted(2**l * len(loop) for loop in coarse)
            assert set(np.concatenate(loops).tolist()) >= set(np.concatenate(coarse).tolist())  # rims stay rims
        assert np.array_equal(levels[-1][0], subdivide(V, F, 3, method.replace("_", "-"))[-1][0])
    V, F = _patch()
    Vl, Fl = refine(V, F, 3, method=method)[-1]
    assert np.all(Vl[np.concatenate(boundary_loops(Fl)), 2] == 0)  # the rim of the patch stays in its plane


def test_refine_refuses_an_unknown_method_and_a_model_with_a_scheme():
    V, F = SQUARE
    with pytest.raises(ValueError, match="unknown method 'cubic'"):
        refine(V, F, 1, method="cubic")
    with pytest.raises(ValueError, match="model= applies to the networks"):
        refine(V, F, 1, model="nmr-fish", method="loop")
