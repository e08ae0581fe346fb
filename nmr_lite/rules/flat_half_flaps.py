"""Neural subdivision's flat-half-flap rule: a half-flap flatter than any in training gets no normal displacement.

The rule of :mod:`nmr_lite.rules.domain`'s flat rings, for a network that
reads half-flaps (:class:`nmr_lite.baselines.neural_subdivision.NeuralSubdivision`):
where a half-flap is flatter than the flattest the network saw in training,
its displacement along the normal loses the part that its mirror image through
the tangent plane would get with the same sign. A plane stays a plane.
"""

import numpy as np
import torch

from nmr_lite.nmr.topology import iter_subdivision_levels
from nmr_lite.rules.domain import DOMAIN_FLOOR


def _vector_z_columns(D, rotate_features):
    """Columns of a :func:`nmr_lite.baselines.neural_subdivision.rigid_half_flap_input` row that are z components: of v_j, v_k, v_l's positions,
    and of the rotated features (``l1``, D = 6) of all four vertices."""
    columns = [v * D - 1 for v in (1, 2, 3)]
    return columns + ([v * D + 2 for v in range(4)] if rotate_features else [])


def half_flap_flatness(X, D, rotate_features=False):
    """The largest ``|z|`` of the 3-vectors of each half-flap input over its size, (m,).

    The size is the farthest of ``v_j, v_k, v_l`` from ``v_i`` (as NMR's
    descriptor is divided by its longest half-edge, eqs. 2-4). 0 for a planar
    half-flap: in its own frame z is the normal.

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
    """The flat-half-flap rule: fade the part of the z displacement that the tangent-plane mirror keeps.

    Where a half-flap's :func:`half_flap_flatness` ``z`` is below
    ``flattest``, the displacement's z component (column 2 of ``y``) loses
    ``1 - (z / flattest)^2`` of its even part ``(y_z(X) + y_z(mirror X)) / 2``
    (the fade of :func:`nmr_lite.rules.domain.extend_filter`),
    the mirror negating every z of the input; latent outputs are kept. A
    planar half-flap is its own mirror image, so it gets no normal
    displacement. 

    Parameters
    ----------
    mlp : nmr_lite.nmr.model.MLP
    X : (m, 4 D - 3) float tensor
        :func:`nmr_lite.baselines.neural_subdivision.rigid_half_flap_input`'s rows.
    y : (m, D_out) float tensor
        ``mlp`` of them, displacement first.
    D : int
    rotate_features : bool
    flattest : float

    Returns
    -------
    (m, D_out) float tensor

    Examples
    --------
    >>> from torch import nn
    >>> from nmr_lite.nmr.model import MLP
    >>> mlp = MLP((21, 8, 6), nn.ReLU())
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
    """The flattest half-flap input a neural subdivision network gets on ``meshes``: its ``flattest``.

    Every mesh is refined ``levels`` times by the network as trained; the result is the smallest
    :func:`half_flap_flatness` of the inputs of its three MLPs, at least
    :data:`DOMAIN_FLOOR`. :func:`nmr_lite.api.record_domain`
    gives ``ns-fish`` its value.

    Parameters
    ----------
    model : nmr_lite.baselines.neural_subdivision.NeuralSubdivision
        The network as trained, without the rule.
    meshes : iterable of (V, F)
    levels : int

    Returns
    -------
    float

    Examples
    --------
    >>> import trimesh
    >>> ico = trimesh.creation.icosphere(1)
    >>> from nmr_lite.baselines.neural_subdivision import NeuralSubdivision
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
