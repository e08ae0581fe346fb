"""Neural subdivision's flat-half-flap rule: a half-flap flatter than any in training gets no normal displacement.

``"flat-rings"`` for :class:`~nmr_lite.baselines.neural_subdivision.NeuralSubdivision`: a plane stays a plane.
"""

import numpy as np
import torch

from nmr_lite.nmr.topology import iter_subdivision_levels
from nmr_lite.rules.domain import DOMAIN_FLOOR


def _vector_z_columns(D, rotate_features):
    """The z columns of a half-flap input row: of ``v_j, v_k, v_l`` and, if ``rotate_features``, of the features."""
    columns = [v * D - 1 for v in (1, 2, 3)]
    return columns + ([v * D + 2 for v in range(4)] if rotate_features else [])


def half_flap_flatness(X, D, rotate_features=False):
    """The flatness of half-flap inputs ``X`` (m, 4 D - 3), (m,): largest ``|z|`` over the farthest ``v_j, v_k, v_l``.

    Examples
    --------
    >>> X = torch.zeros(2, 4 * 6 - 3); X[:, 3] = 2.0; X[1, 11] = 0.5  # v_j at x = 2; v_k 0.5 above the plane
    >>> half_flap_flatness(X, 6).tolist()
    [0.0, 0.25]
    """
    size = torch.stack([torch.linalg.vector_norm(X[:, v * D - 3:v * D], dim=1) for v in (1, 2, 3)], dim=1).amax(dim=1)
    z = X[:, _vector_z_columns(D, rotate_features)].abs().amax(dim=1)
    return z / torch.where(size > 0, size, torch.ones_like(size))


def planar_displacements(mlp, X, y, D, rotate_features, flattest):
    """``y`` (m, D_out), ``mlp`` of ``X`` (m, 4 D - 3), with its z (column 2) faded where a half-flap is flat.

    Below ``flattest``, ``y_z`` loses ``1 - (z / flattest)^2`` of its even part ``(y_z(X) + y_z(mirror X)) / 2``
    (``z``: :func:`~nmr_lite.rules.flat_half_flaps.half_flap_flatness`; the mirror negates every z); latents kept.

    Examples
    --------
    >>> from nmr_lite.nmr.model import MLP; mlp = MLP((21, 8, 6), torch.nn.ReLU())
    >>> X = torch.rand(5, 21); X[:, _vector_z_columns(6, True)] = 0  # planar half-flaps
    >>> y = planar_displacements(mlp, X, mlp(X), 6, True, flattest=1e-3)
    >>> y[:, 2].abs().max().item(), bool(torch.equal(y[:, 3:], mlp(X)[:, 3:]))
    (0.0, True)
    """
    fade = ((half_flap_flatness(X, D, rotate_features) / flattest) ** 2).clamp(max=1.0)
    near = torch.nonzero(fade < 1)[:, 0]
    if not len(near):
        return y
    mirrored = X[near].clone()
    mirrored[:, _vector_z_columns(D, rotate_features)] *= -1
    even = (y[near, 2] + mlp(mirrored.to(mlp.layer_in.weight.dtype)).to(y.dtype)[:, 2]) * 0.5
    return y - torch.zeros_like(y).index_put((near, torch.full_like(near, 2)), (1 - fade[near]) * even)


def flattest_half_flap(model, meshes, levels=3):
    """The ``flattest`` of a neural subdivision ``model``: its inputs' least flatness on ``meshes``, ``(V, F)`` pairs.

    Each mesh is refined ``levels`` times by the network as trained; the result is at least ``DOMAIN_FLOOR``.
    Raises ValueError for no mesh.

    Examples
    --------
    >>> import trimesh; from nmr_lite.baselines.neural_subdivision import NeuralSubdivision
    >>> ico = trimesh.creation.icosphere(1)
    >>> 0 < flattest_half_flap(NeuralSubdivision(), [(ico.vertices, ico.faces)], levels=1) < 1
    True
    """
    record = []

    def hook(mlp, X, y, D, rotate_features):
        record.append(half_flap_flatness(X, D, rotate_features))
        return y

    with torch.no_grad():
        for V, F in meshes:
            faces = np.asarray(F)
            state = model.initial_state(torch.as_tensor(np.asarray(V), dtype=torch.float64), faces, hook=hook)
            for level in iter_subdivision_levels(faces, levels):
                state = model.refine_level(state, faces, level, hook=hook)
                faces = level.faces
    if not record:
        raise ValueError("flattest_half_flap needs at least one mesh")
    return max(torch.cat(record).min().item(), DOMAIN_FLOOR)
