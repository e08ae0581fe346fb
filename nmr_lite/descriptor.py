"""Intrinsic structure descriptor (paper Sec. 4.2, eqs. 1-4).

For every new vertex ``i`` of a midpoint-subdivided mesh: the features
``f = (p, l1, l2)`` of the four vertices of each of its six half-flaps, expressed
in a local frame built from its longest outgoing half-edge and divided by that
edge's length ``s``. The result is invariant to rotation, translation and
uniform scale of the mesh.

The vectorized functions work on ``torch`` tensors (so gradients flow through
the geometry during training, on any device); their ``*_loop`` twins work on
numpy arrays one vertex at a time and read like the paper.
"""

import numpy as np
import torch

FEATURES = {"p": 1, "p+l1": 2, "p+l1+l2": 3}
"""Vertex features (Table 5 ablation) and how many 3-vectors each holds."""


def feature_dim(features):
    """Length of one half-flap input: four vertex features minus the centre position.

    Parameters
    ----------
    features : {"p", "p+l1", "p+l1+l2"}

    Returns
    -------
    int
        9, 21 or 33.
    """
    if features not in FEATURES:
        raise ValueError(f"unknown features {features!r}; choose one of {sorted(FEATURES)}")
    return 4 * 3 * FEATURES[features] - 3


def _directed_edges(F):
    F = torch.as_tensor(np.asarray(F), dtype=torch.long)
    return F.reshape(-1), F[:, [1, 2, 0]].reshape(-1)


def uniform_laplacian(P, F, order=1):
    """Uniform Laplacian coordinates of order ``order`` (eq. 1).

    ``l^(n+1)_i = l^(n)_i - mean_{j in N(i)} l^(n)_j`` with ``l^(0) = p``.

    Parameters
    ----------
    P : (nV, 3) float tensor
    F : (nF, 3) int array
        A closed mesh: every undirected edge appears as two half-edges, so the
        targets of a vertex's outgoing half-edges are its neighbours, once each.
    order : int

    Returns
    -------
    (nV, 3) float tensor, dtype and device of ``P``
    """
    src, dst = _directed_edges(F)
    src, dst = src.to(P.device), dst.to(P.device)
    degree = torch.bincount(src, minlength=len(P)).to(P.dtype)[:, None]
    L = P
    for _ in range(order):
        L = L - torch.zeros_like(L).index_add_(0, src, L[dst]) / degree
    return L


def uniform_laplacian_loop(P, F, order=1):
    """Explicit-loop twin of :func:`uniform_laplacian` on numpy arrays."""
    neighbours = [set() for _ in range(len(P))]
    for a, b, c in np.asarray(F).tolist():
        for i, j in ((a, b), (b, c), (c, a)):
            neighbours[i].add(j)
            neighbours[j].add(i)
    L = np.asarray(P)
    for _ in range(order):
        L = np.array([L[i] - np.mean([L[j] for j in sorted(neighbours[i])], axis=0) for i in range(len(L))])
    return L


def _normalize(x):
    return x / torch.linalg.vector_norm(x, dim=-1, keepdim=True)


def local_frames(P, flaps):
    """Local frame and scale of every new vertex, from its longest half-edge.

    x runs along the longest outgoing half-edge ``i -> j`` (the first of equal
    lengths wins), z is the normalised sum of the unit normals of the two faces
    beside it, ``y = z x x``.

    Parameters
    ----------
    P : (nV, 3) float tensor
        Positions of the subdivided mesh.
    flaps : (n, 6, 4) int array
        Outgoing half-flaps, from :func:`nmr_lite.topology.new_vertex_half_flaps`.

    Returns
    -------
    R : (n, 3, 3) float tensor
        Rows are the unit x, y, z axes (the paper's ``R^i``).
    s : (n,) float tensor
        Length of the longest outgoing half-edge (the paper's ``s^i``).
    """
    flaps = torch.as_tensor(np.asarray(flaps), dtype=torch.long, device=P.device)
    p_i = P[flaps[:, 0, 0]]
    lengths = torch.linalg.vector_norm(P[flaps[:, :, 1]] - p_i[:, None], dim=-1)
    longest = torch.argmax(lengths, dim=1)  # the first of equal lengths wins
    rows = torch.arange(len(flaps), device=P.device)
    s = lengths[rows, longest]
    j, k, l = (flaps[rows, longest, c] for c in (1, 2, 3))
    p_j, p_k, p_l = P[j], P[k], P[l]
    x = (p_j - p_i) / s[:, None]
    n_ijk = _normalize(torch.linalg.cross(p_j - p_i, p_k - p_i))
    n_jil = _normalize(torch.linalg.cross(p_i - p_j, p_l - p_j))
    z = _normalize(n_ijk + n_jil)
    y = torch.linalg.cross(z, x)
    return torch.stack([x, y, z], dim=1), s


def local_frames_loop(P, flaps):
    """Explicit-loop twin of :func:`local_frames` on numpy arrays."""
    P = np.asarray(P)
    R, s = [], []
    for six in np.asarray(flaps).tolist():
        lengths = [np.linalg.norm(P[j] - P[i]) for i, j, _, _ in six]
        i, j, k, l = six[int(np.argmax(lengths))]  # np.argmax: the first of equal values
        x = (P[j] - P[i]) / lengths[int(np.argmax(lengths))]
        n1 = np.cross(P[j] - P[i], P[k] - P[i])
        n2 = np.cross(P[i] - P[j], P[l] - P[j])
        z = n1 / np.linalg.norm(n1) + n2 / np.linalg.norm(n2)
        z = z / np.linalg.norm(z)
        R.append(np.stack([x, np.cross(z, x), z]))
        s.append(max(lengths))
    return np.asarray(R), np.asarray(s)


def vertex_features(P, F, features="p+l1+l2"):
    """Per-vertex features ``f = (p, l1, l2)`` (or a prefix of them).

    Parameters
    ----------
    P : (nV, 3) float tensor
    F : (nF, 3) int array
    features : {"p", "p+l1", "p+l1+l2"}

    Returns
    -------
    (nV, 3 * k) float tensor
        ``k = 1, 2, 3`` blocks of three: position, then Laplacians of order 1, 2.
    """
    blocks = [P]
    if FEATURES[features] >= 2:
        l1 = uniform_laplacian(P, F, 1)
        blocks.append(l1)
        if FEATURES[features] == 3:
            blocks.append(uniform_laplacian(l1, F, 1))
    return torch.cat(blocks, dim=1)


def half_flap_input(P, f, flaps):
    """Normalise the features of the half-flaps of some new vertices (eqs. 2-5).

    Parameters
    ----------
    P : (nV, 3) float tensor
        Positions of the subdivided mesh.
    f : (nV, 3 k) float tensor
        Vertex features from :func:`vertex_features`.
    flaps : (n, 6, 4) int array or tensor
        Outgoing half-flaps of the new vertices to describe (any subset).

    Returns
    -------
    X : (n, 6, 12 k - 3) float tensor
        Per half-flap ``(v_i, v_j, v_k, v_l)``: the normalised features of the
        four vertices concatenated, without the centre's position (always 0).
        For ``k = 3``: columns 0-2 are the centre's ``l1``, 3-5 its ``l2``, 6-8
        the position of ``v_j``.
    R : (n, 3, 3) float tensor
    s : (n,) float tensor
    """
    flaps = torch.as_tensor(np.asarray(flaps), dtype=torch.long, device=P.device)
    R, s = local_frames(P, flaps)
    n, k = len(flaps), f.shape[1] // 3
    g = f[flaps].reshape(n, 6, 4, k, 3)  # (n, 6 flaps, 4 vertices, k blocks, xyz)
    g[..., 0, :] = g[..., 0, :] - P[flaps[:, 0, 0]][:, None, None]  # eq. 2: positions relative to v_i
    g = torch.einsum("nab,nfvkb->nfvka", R, g) / s[:, None, None, None, None]  # eqs. 2-4
    g = g.reshape(n, 6, 4, 3 * k)
    return torch.cat([g[:, :, 0, 3:], g[:, :, 1:].reshape(n, 6, 9 * k)], dim=2), R, s


def intrinsic_descriptor(P, F, flaps, features="p+l1+l2"):
    """The normalised half-flap input of every new vertex of a subdivided mesh.

    Parameters
    ----------
    P : (nV, 3) float tensor
        Positions of the subdivided mesh (new vertices at their current place).
    F : (nF, 3) int array
        Faces of the subdivided mesh.
    flaps : (n, 6, 4) int array
        Outgoing half-flaps of the new vertices.
    features : {"p", "p+l1", "p+l1+l2"}

    Returns
    -------
    X, R, s
        As :func:`half_flap_input`.
    """
    feature_dim(features)
    return half_flap_input(P, vertex_features(P, F, features), flaps)


def intrinsic_descriptor_loop(P, F, flaps, features="p+l1+l2"):
    """Explicit-loop twin of :func:`intrinsic_descriptor` on numpy arrays."""
    P = np.asarray(P)
    k = FEATURES[features]
    blocks = [P]
    if k >= 2:
        blocks.append(uniform_laplacian_loop(P, F, 1))
    if k == 3:
        blocks.append(uniform_laplacian_loop(blocks[1], F, 1))
    R, s = local_frames_loop(P, flaps)
    X = []
    for n, six in enumerate(np.asarray(flaps).tolist()):
        rows = []
        for flap in six:
            row = []
            for t, v in enumerate(flap):
                for b, block in enumerate(blocks):
                    vec = block[v] - P[flap[0]] if b == 0 else block[v]  # eq. 2 (position) or eqs. 3-4
                    if t == 0 and b == 0:
                        continue  # the centre's own position is always zero
                    row.extend(R[n] @ vec / s[n])
            rows.append(row)
        X.append(rows)
    return np.asarray(X), R, s
