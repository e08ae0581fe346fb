"""refine on meshes with boundary: the classic schemes keep the rim, and a bad method is named."""

import numpy as np
import pytest
import torch

from nmr_lite import refine
from nmr_lite.arguments import ArgumentError
from nmr_lite.mesh.checks import MeshError, Note, boundary_loops, validate_mesh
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


def test_a_model_that_is_no_refinement_network_is_refused_by_type():
    V, F = SQUARE
    with pytest.raises(ArgumentError, match="model must be a refinement network .* got Linear"):
        refine(V, F, 1, model=torch.nn.Linear(3, 3))


def test_midpoint_refines_a_non_manifold_non_orientable_soup_and_the_others_refuse_it():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -1, 0.2], [0.5, 0, 1]])
    F = np.array([[0, 1, 2], [0, 1, 3], [0, 1, 4]])  # three faces on (0, 1), two of them traversing it alike
    (V1, F1), = refine(V, F, 1, method="midpoint")
    assert len(F1) == 12 and np.allclose(V1[5:], [(V[a] + V[b]) / 2 for a, b in [(0, 1), (0, 2), (0, 3), (0, 4),
                                                                               (1, 2), (1, 3), (1, 4)]])
    for kwargs in ({"method": "butterfly"}, {}, {"method": "midpoint", "where": 20}):
        with pytest.raises(MeshError, match="non-manifold edges .* or refine it as it is with method='midpoint'"):
            refine(V, F, 1, **kwargs)


def test_a_budget_with_no_room_returns_the_input_with_a_note():
    V, F = SQUARE
    with pytest.warns(Note, match="a budget of 2 faces is at most the input's 2: every level is the input as it is"):
        levels = refine(V, F, 2, method="loop", where=2)
    assert all(np.array_equal(Fl, F) for _, Fl in levels)
