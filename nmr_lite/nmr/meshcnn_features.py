"""MeshCNN's edge features (Hanocka et al. 2019), the input of the paper's Table 5 ablation ``features="meshcnn"``.

Not the paper's descriptor (:mod:`nmr_lite.nmr.descriptor`): five numbers per half-flap edge, invariant to
similarity transforms, that replace eq. 1's input when an NMR is built with ``features="meshcnn"``.
"""

import numpy as np
import torch

MESHCNN_DIM = 5
"""Length of :func:`meshcnn_features`: dihedral angle, two inner angles, two height / base ratios."""


def _angle(a, b):
    """Angle between vectors (..., 3) -> (...), as atan2: accurate and differentiable at 0 and pi."""
    return torch.atan2(torch.linalg.vector_norm(torch.linalg.cross(a, b), dim=-1), (a * b).sum(dim=-1))


def meshcnn_features(P, flaps):
    """MeshCNN's five features (:data:`MESHCNN_DIM`) of the edge ``i -> j`` of every half-flap (Table 5 ablation).

    Takes ``P`` (nV, 3) float tensor and ``flaps`` (..., 4) int half-flaps ``(i, j, k, l)``; returns (..., 5),
    dtype and device of ``P``: the dihedral angle, the smaller and larger inner angle opposite the edge, the
    smaller and larger height / base ratio (``docs/reference.md``, "Baselines").

    Examples
    --------
    >>> P = torch.tensor([[0.0, 0, 0], [2, 0, 0], [0, 1, 0], [0, -1, 0]])
    >>> [round(x, 4) for x in meshcnn_features(P, [[0, 1, 2, 3]])[0].tolist()]  # a flat flap: dihedral pi
    [3.1416, 1.1071, 1.1071, 0.5, 0.5]
    """
    flaps = torch.as_tensor(flaps, dtype=torch.long, device=P.device)
    p_i, p_j, p_k, p_l = (P[flaps[..., c]] for c in range(4))
    e = p_j - p_i
    n_ijk = torch.linalg.cross(e, p_k - p_i)  # normal of face (i, j, k), length 2 area
    n_jil = torch.linalg.cross(p_l - p_i, e)  # normal of face (j, i, l)
    dihedral = torch.pi - _angle(n_ijk, n_jil)
    inner = torch.stack([_angle(p_i - p_k, p_j - p_k), _angle(p_i - p_l, p_j - p_l)], dim=-1)
    base2 = (e * e).sum(dim=-1, keepdim=True)
    ratios = torch.stack([n_ijk, n_jil], dim=-2).norm(dim=-1) / base2  # height / base = 2 area / base^2
    return torch.cat([dihedral[..., None], inner.sort(dim=-1).values, ratios.sort(dim=-1).values], dim=-1)


def meshcnn_features_explicit(P, flaps):
    """Explicit-loop twin of :func:`meshcnn_features` on numpy arrays, as MeshCNN defines them.

    Examples
    --------
    >>> P = np.array([[0.0, 0, 0], [2, 0, 0], [0, 1, 0], [0, -1, 0]])
    >>> np.round(meshcnn_features_explicit(P, [[0, 1, 2, 3]]), 4).tolist()
    [[3.1416, 1.1071, 1.1071, 0.5, 0.5]]
    """
    P = np.asarray(P)
    flaps = np.asarray(flaps)

    def unit(v):
        return v / np.linalg.norm(v)

    def angle(a, b):
        return np.arccos(np.clip(unit(a) @ unit(b), -1.0, 1.0))

    out = []
    for i, j, k, l in flaps.reshape(-1, 4).tolist():
        dihedral = np.pi - angle(np.cross(P[j] - P[i], P[k] - P[i]), np.cross(P[i] - P[j], P[l] - P[j]))
        inner = sorted([angle(P[i] - P[k], P[j] - P[k]), angle(P[i] - P[l], P[j] - P[l])])
        base = np.linalg.norm(P[j] - P[i])
        ratios = []
        for o in (k, l):  # height: distance from the opposite vertex to its foot on the edge
            foot = P[i] + (P[o] - P[i]) @ unit(P[j] - P[i]) * unit(P[j] - P[i])
            ratios.append(np.linalg.norm(P[o] - foot) / base)
        out.append([dihedral, *inner, *sorted(ratios)])
    return np.asarray(out).reshape(*flaps.shape[:-1], MESHCNN_DIM)
