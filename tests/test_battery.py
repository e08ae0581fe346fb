"""A property-based battery: every method on many closed meshes, far away, tiny and huge, turned any way.

For random closed meshes (icospheres, a torus, the procedural test shapes of
data_small, SSP decimations, bipyramids with vertices of valence 3 to 20)
under random rigid motions, offsets up to 1e8 times the extent and scales from
1e-12 to 1e12, every classic scheme and every shipped model must give finite
positions, the expected faces, and the result at the origin moved the same
way, within 1e-5 of the extent.

Neural subdivision is not scale-equivariant (the paper's point against it):
its input is the mesh in its bounding box's unit cube, which a general
rotation changes. It is checked under the rotations that keep the bounding
box (the 24 of the cube) and any offset and scale.
"""

from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from nmr_lite.api import refine
from nmr_lite.checkpoints.format import load_checkpoint
from nmr_lite.checkpoints.shipped import PRETRAINED
from nmr_lite.mesh.io import load_mesh
from nmr_lite.data.ssp import decimate
from nmr_lite.baselines.subdivision import SCHEMES, subdivide
from tests.fixtures import bipyramid

LEVELS = 2
TOLERANCE = 1e-5
EXAMPLES = 20
DATA = Path(__file__).resolve().parents[1] / "data_small" / "test"


@lru_cache(maxsize=None)
def meshes():
    rng = np.random.default_rng(0)
    out = {f"icosphere{k}": trimesh.creation.icosphere(k) for k in (1, 2)}
    out["torus"] = trimesh.creation.torus(1.0, 0.3, major_sections=20, minor_sections=10)
    out = {name: (np.asarray(m.vertices), np.asarray(m.faces)) for name, m in out.items()}
    for path in sorted(DATA.glob("*_coarse.ply")):
        out[path.stem] = load_mesh(path)
    bumpy = trimesh.creation.icosphere(3)
    V = np.asarray(bumpy.vertices) * (1 + 0.1 * rng.standard_normal((len(bumpy.vertices), 1)))
    for seed in (1, 2):
        dec = decimate(V, np.asarray(bumpy.faces), 300, seed=seed, progress=False)
        out[f"ssp{seed}"] = dec.V, dec.F
    for n in (3, 5, 8, 13, 20):
        out[f"bipyramid{n}"] = bipyramid(n)
    return out


NAMES = sorted(meshes())
METHODS = [*SCHEMES, *PRETRAINED]
CUBE_ROTATIONS = [m for m in Rotation.create_group("O").as_matrix()]


@lru_cache(maxsize=None)
def model(name):
    return load_checkpoint(name)


def run(method, V, F):
    if method in SCHEMES:
        return subdivide(V, F, LEVELS, method)
    return refine(V, F, LEVELS, model=model(method))


@lru_cache(maxsize=None)
def at_origin(method, name):
    V, F = meshes()[name]
    return run(method, V, F)


def transforms(method):
    rotation = (st.sampled_from(CUBE_ROTATIONS) if method == "ns-fish" else
                st.integers(0, 2**31 - 1).map(lambda seed: Rotation.random(random_state=seed).as_matrix()))
    direction = st.integers(0, 2**31 - 1).map(lambda seed: Rotation.random(random_state=seed).apply([1.0, 0, 0]))
    return st.tuples(rotation, st.floats(-12, 12), st.floats(0, 8), direction)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("method", METHODS)
def test_every_method_is_finite_and_equivariant(method, name):
    V, F = meshes()[name]
    extent = float(np.ptp(V, axis=0).max())
    errors = []

    @settings(max_examples=EXAMPLES, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
    @given(transform=transforms(method))
    def check(transform):
        R, log_scale, log_offset, direction = transform
        scale = 10.0**log_scale
        offset = direction * 10.0**log_offset * extent * scale
        moved = run(method, V @ R.T * scale + offset, F)
        assert len(moved) == LEVELS and len(moved[-1][1]) == 4**LEVELS * len(F)
        for l, ((Vl, Fl), (V0, F0)) in enumerate(zip(moved, at_origin(method, name)), 1):
            assert np.isfinite(Vl).all(), f"level {l}: non-finite output"
            assert np.array_equal(Fl, F0), f"level {l}: other faces"
            error = np.abs(Vl - (V0 @ R.T * scale + offset)).max() / (extent * scale)
            assert error < TOLERANCE, f"level {l}, scale {scale:.1e}, offset {10.0**log_offset:.1e}: {error:.2e}"
            errors.append(error)

    check()
    print(f"{method} on {name}: {len(errors) // LEVELS} transforms, worst relative error {max(errors):.1e}")
