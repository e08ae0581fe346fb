"""Intrinsic structure descriptor (paper Sec. 4.2, eqs. 1-4): the normalised half-flap input of the new vertices.

The vectorized functions take ``torch`` tensors (gradients flow, any device); their ``*_explicit`` twins take
numpy arrays and loop over vertices. Ties and degenerate frames: ``docs/reference.md``, "Tie-breaking".
"""

import numpy as np
import torch

from nmr_lite.nmr.connectivity import laplacian_neighbours
from nmr_lite.nmr.meshcnn_features import MESHCNN_DIM, meshcnn_features, meshcnn_features_explicit

FEATURES = {"p": 1, "p+l1": 2, "p+l1+l2": 3, "meshcnn": 1}
"""Input features (Table 5 ablation) -> how many 3-vectors of vertex features each reads."""

def feature_dim(features):
    """Length of one half-flap input for ``features`` (a key of :data:`FEATURES`), without the centre's position.

    Raises ValueError for unknown ``features``.

    Examples
    --------
    >>> [feature_dim(f) for f in FEATURES]
    [9, 21, 33, 5]
    """
    if features not in FEATURES:
        raise ValueError(f"unknown features {features!r}; choose one of {sorted(FEATURES)}")
    if features == "meshcnn":
        return MESHCNN_DIM
    return 4 * 3 * FEATURES[features] - 3


def uniform_laplacian(P, F, order=1):
    """Eq. 1's uniform Laplacian of order ``order``: ``l_i <- l_i - mean_{j in N(i)} l_j``, from ``l = P``.

    Takes ``P`` (nV, 3) float tensor and ``F`` (nF, 3) int (``N(i)``:
    :func:`nmr_lite.nmr.connectivity.laplacian_neighbours`); returns (nV, 3), dtype and device of ``P``.

    Examples
    --------
    >>> P = torch.tensor([[1.0, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=torch.float64)
    >>> F = [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]]  # a regular tetrahedron about 0
    >>> uniform_laplacian(P, F)[0].tolist()  # p + p / 3
    [1.3333333333333333, 1.3333333333333333, 1.3333333333333333]
    """
    src, dst, degree = (torch.as_tensor(x, device=P.device) for x in laplacian_neighbours(F, len(P)))
    degree = degree.to(P.dtype)[:, None]
    L = P
    for _ in range(order):
        L = L - torch.zeros_like(L).index_add_(0, src, L[dst]) / degree
    return L


def uniform_laplacian_explicit(P, F, order=1):
    """Explicit-loop twin of :func:`uniform_laplacian` on numpy arrays, (nV, 3) float64.

    Examples
    --------
    >>> V = np.array([[1.0, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]])
    >>> F = [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]]
    >>> bool(np.allclose(uniform_laplacian_explicit(V, F, 2), uniform_laplacian(torch.as_tensor(V), F, 2)))
    True
    """
    neighbours, directed = [set() for _ in range(len(P))], set()
    for a, b, c in np.asarray(F).tolist():
        for i, j in ((a, b), (b, c), (c, a)):
            neighbours[i].add(j)
            neighbours[j].add(i)
            directed.add((i, j))
    rim = [(i, j) for i, j in directed if (j, i) not in directed]  # boundary edges: eq. 1 along the curve
    for i in {v for edge in rim for v in edge}:
        neighbours[i] = {j for edge in rim if i in edge for j in edge if j != i}
    L = np.asarray(P)
    for _ in range(order):
        L = np.array([L[i] - np.mean([L[j] for j in sorted(neighbours[i])], axis=0) for i in range(len(L))])
    return L


TIE_TOLERANCE = 1e-3
"""Half-edges within this fraction of the longest tie, the first in ring order wins (0: float rounding decides)."""

FOLD_TOLERANCE = 1e-3
"""Below this length the sum of the two unit face normals counts as vanished (a flap folded onto itself)."""


def _unit(x):
    """``x / |x|`` along the last axis; the zero vector where ``|x| = 0`` (never NaN)."""
    norm = torch.linalg.vector_norm(x, dim=-1, keepdim=True)
    return x / torch.where(norm > 0, norm, torch.ones_like(norm))


def _perpendicular(x):
    """A unit vector perpendicular to each unit ``x``: the coordinate axis least aligned with it, orthogonalised."""
    axis = torch.nn.functional.one_hot(x.abs().argmin(dim=-1), 3).to(x.dtype)
    return _unit(axis - (axis * x).sum(dim=-1, keepdim=True) * x)


def local_frames(P, flaps, tie_tolerance=TIE_TOLERANCE):
    """The frame ``R^i`` and scale ``s^i`` of every new vertex, from its longest complete half-flap (eqs. 2-4).

    x runs along the longest half-edge ``i -> j`` (ties: :data:`TIE_TOLERANCE`), z is the normalised sum of the
    unit normals of its two faces, ``y = z x x``; where the paper's frame is undefined, the fallbacks of
    ``docs/reference.md``, "Tie-breaking". A half-flap with a ``-1`` corner never gives the frame.

    Parameters
    ----------
    P : (nV, 3) float tensor
        Positions of the subdivided mesh.
    flaps : (n, 6, 4) int array
        :func:`nmr_lite.nmr.topology.new_vertex_half_flaps`; ``(n, 1, 4)`` gives each half-flap's own frame.
    tie_tolerance : float

    Returns
    -------
    R : (n, 3, 3) float tensor
        Rows: the unit x, y, z axes; always finite.
    s : (n,) float tensor
        Length of the chosen half-edge.

    Examples
    --------
    >>> P = torch.tensor([[0.0, 0, 0], [2, 0, 0], [0, 1, 0], [0, -1, 0]])
    >>> R, s = local_frames(P, [[[0, 1, 2, 3]]])
    >>> R[0].tolist(), s.tolist()  # x along 0 -> 1, z the normal of the flat flap
    ([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [2.0])
    """
    flaps = torch.as_tensor(flaps, dtype=torch.long, device=P.device)
    p_i = P[flaps[:, 0, 0]]
    lengths = torch.linalg.vector_norm(P[flaps[:, :, 1]] - p_i[:, None], dim=-1)
    longest = _first_longest(torch.where((flaps >= 0).all(dim=2), lengths, -1.0), tie_tolerance)
    rows = torch.arange(len(flaps), device=P.device)
    j, k, l = (P[flaps[rows, longest, c]] - p_i for c in (1, 2, 3))
    return _frame(j, k, l, lengths[rows, longest])


def _first_longest(lengths, tie_tolerance):
    """Index of the first half-edge in ring order within ``tie_tolerance`` of the longest, (n, m) -> (n,)."""
    near = lengths >= lengths.max(dim=1, keepdim=True).values * (1 - tie_tolerance)
    return torch.argmax(near.to(torch.uint8), dim=1)


def _frame(j, k, l, s):
    """The frame of :func:`local_frames` from ``v_j, v_k, v_l`` relative to ``v_i`` (n, 3) and ``s = |v_j|``."""
    x = j / torch.where(s > 0, s, torch.ones_like(s))[:, None]
    x = torch.where((s > 0)[:, None], x, torch.eye(3, dtype=j.dtype, device=j.device)[0])
    n_ijk = _unit(torch.linalg.cross(j, k))
    n_jil = _unit(torch.linalg.cross(-j, l - j))
    both = n_ijk + n_jil
    # the paper's z (eqs. 2-4), then the fallbacks: one face's normal (a folded flap), an axis (no area)
    z = torch.where((torch.linalg.vector_norm(both, dim=-1) >= FOLD_TOLERANCE)[:, None], _unit(both),
                    torch.where((n_ijk != 0).any(dim=-1, keepdim=True), n_ijk,
                                torch.where((n_jil != 0).any(dim=-1, keepdim=True), n_jil, _perpendicular(x))))
    y = torch.linalg.cross(z, x)
    return torch.stack([x, y, z], dim=1), s


def complete_half_flaps(used):
    """Which half-flaps have both faces (ring slots ``t - 1, t, t + 1`` used), (n, 6) bool -> (n, 6) bool.

    ``used`` as :func:`nmr_lite.nmr.topology.new_vertex_rings` gives it.

    Examples
    --------
    >>> complete_half_flaps(torch.tensor([[True, False, False, True, True, True]])).tolist()  # on a boundary edge
    [[False, False, False, False, True, True]]
    """
    return used & used.roll(1, 1) & used.roll(-1, 1)


def ring_frames(ring, tie_tolerance=TIE_TOLERANCE, complete=None):
    """:func:`local_frames` from the six neighbours ``ring`` (n, 6, 3) float tensor, in ring order, minus the centre.

    ``complete`` (n, 6) bool tensor (:func:`complete_half_flaps`): the half-flaps that may give the frame (all if
    None). Returns ``R, s`` as :func:`local_frames`.

    Examples
    --------
    >>> ring = torch.tensor([[[2.0, 0, 0], [1, 1, 0], [-1, 1, 0], [-1, 0, 0], [-1, -1, 0], [1, -1, 0]]])
    >>> R, s = ring_frames(ring)
    >>> R[0].tolist(), s.tolist()  # x along the longest, z up: the ring is counter-clockwise
    ([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [2.0])
    """
    lengths = torch.linalg.vector_norm(ring, dim=-1)
    candidates = lengths if complete is None else torch.where(complete, lengths, -1.0)
    # the chosen half-flap by a one-hot product, whose backward pass is as cheap as its forward
    pick = torch.nn.functional.one_hot(_first_longest(candidates, tie_tolerance), 6).to(ring.dtype)[:, :, None]
    j, k, l = ((ring * pick.roll(shift, 1)).sum(dim=1) for shift in (0, 1, -1))
    return _frame(j, k, l, (lengths * pick[:, :, 0]).sum(dim=1))


def local_frames_explicit(P, flaps, tie_tolerance=TIE_TOLERANCE):
    """Explicit-loop twin of :func:`local_frames` on numpy arrays: ``R`` (n, 3, 3), ``s`` (n,) float64.

    Examples
    --------
    >>> R, s = local_frames_explicit(np.array([[0.0, 0, 0], [2, 0, 0], [0, 1, 0], [0, -1, 0]]), [[[0, 1, 2, 3]]])
    >>> R[0].tolist(), s.tolist()
    ([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [2.0])
    """
    P = np.asarray(P)

    def unit(v):
        norm = np.linalg.norm(v)
        return v / norm if norm > 0 else np.zeros(3)

    R, s = [], []
    for six in np.asarray(flaps).tolist():
        lengths = [np.linalg.norm(P[j] - P[i]) for i, j, _, _ in six]
        candidates = [length if min(flap) >= 0 else -1.0 for length, flap in zip(lengths, six)]  # complete only
        t = next(t for t, length in enumerate(candidates) if length >= max(candidates) * (1 - tie_tolerance))
        i, j, k, l = six[t]
        x = (P[j] - P[i]) / lengths[t] if lengths[t] > 0 else np.eye(3)[0]
        n1 = unit(np.cross(P[j] - P[i], P[k] - P[i]))
        n2 = unit(np.cross(P[i] - P[j], P[l] - P[j]))
        if np.linalg.norm(n1 + n2) >= FOLD_TOLERANCE:
            z = unit(n1 + n2)
        elif np.any(n1 != 0):
            z = n1  # a folded flap, or (j, i, l) has no area
        elif np.any(n2 != 0):
            z = n2
        else:
            axis = np.eye(3)[int(np.argmin(np.abs(x)))]
            z = unit(axis - (axis @ x) * x)
        R.append(np.stack([x, np.cross(z, x), z]))
        s.append(lengths[t])
    return np.asarray(R), np.asarray(s)


def vertex_features(P, F, features="p+l1+l2"):
    """Per-vertex features of the mesh ``P`` (nV, 3) float tensor, ``F`` (nF, 3) int: (nV, 3 k) float tensor.

    Blocks of three, ``p``, then ``l1`` and ``l2`` (:func:`uniform_laplacian`), the first
    ``k = FEATURES[features]`` of them. Raises ValueError for unknown ``features``.

    Examples
    --------
    >>> P = torch.tensor([[1.0, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]])
    >>> F = [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]]
    >>> [tuple(vertex_features(P, F, f).shape) for f in ("p", "p+l1", "p+l1+l2")]
    [(4, 3), (4, 6), (4, 9)]
    """
    feature_dim(features)  # a ValueError naming the choices for an unknown name
    blocks = [P]
    if FEATURES[features] >= 2:
        l1 = uniform_laplacian(P, F, 1)
        blocks.append(l1)
        if FEATURES[features] == 3:
            blocks.append(uniform_laplacian(l1, F, 1))
    return torch.cat(blocks, dim=1)


def half_flap_input(f, flaps, tie_tolerance=TIE_TOLERANCE):
    """Eqs. 2-5: the normalised half-flap input of some new vertices, through :func:`ring_input`.

    Parameters
    ----------
    f : (nV, 3 k) float tensor
        :func:`vertex_features` of the subdivided mesh.
    flaps : (n, 6, 4) int array or tensor
        Half-flaps of any new vertices, in ring order (:func:`nmr_lite.nmr.topology.new_vertex_half_flaps`).
    tie_tolerance : float

    Returns
    -------
    X : (n, 6, 12 k - 3) float tensor
        Per half-flap ``(v_i, v_j, v_k, v_l)``, the normalised features of the four without ``v_i``'s position
        (always 0); for ``k = 3``: ``l1, l2`` of ``v_i`` (columns 0-5), ``(p, l1, l2)`` of ``v_j`` (6-14),
        ``v_k`` (15-23), ``v_l`` (24-32).
    R, s : (n, 3, 3), (n,) float tensors
        :func:`local_frames`.

    Raises
    ------
    ValueError
        If ``flaps`` are not in ring order.

    Examples
    --------
    >>> from nmr_lite.nmr.topology import midpoint_subdivide, subdivision_levels
    >>> F = [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]]
    >>> V1, F1, _ = midpoint_subdivide(np.array([[1.0, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]), F)
    >>> X, R, s = half_flap_input(vertex_features(torch.as_tensor(V1), F1), subdivision_levels(F, 1)[0].flaps)
    >>> tuple(X.shape), tuple(R.shape), tuple(s.shape)  # the tetrahedron's 6 new vertices
    ((6, 6, 33), (6, 3, 3), (6,))
    """
    flaps = torch.as_tensor(flaps, dtype=torch.long, device=f.device)
    centre, ring = flaps[:, :1, 0], flaps[:, :, 1]
    used = ring >= 0
    ordered = (flaps[:, :, 2] == ring.roll(-1, 1)) & (flaps[:, :, 3] == ring.roll(1, 1))
    if not (ordered | ~used).all():
        raise ValueError("flaps must be in one-ring order, as nmr_lite.nmr.topology.new_vertex_half_flaps returns them")
    g = f[torch.cat([centre, torch.where(used, ring, centre)], dim=1)]
    return ring_input(g, tie_tolerance, None if used.all() else used)


def ring_input(g, tie_tolerance=TIE_TOLERANCE, used=None):
    """Eqs. 2-5 from the features ``g`` (n, 7, 3 k) float tensor of each new vertex (row 0) and its ring.

    Returns ``X, R, s`` as :func:`half_flap_input`. ``used`` (n, 6) bool tensor: the ring slots holding a
    neighbour (None: all, a closed mesh); the frame comes from a :func:`complete_half_flaps` one, an empty
    slot reads as 0, and its own half-flap's input is 0.

    Examples
    --------
    >>> ring = torch.tensor([[2.0, 0, 0], [1, 1, 0], [-1, 1, 0], [-1, 0, 0], [-1, -1, 0], [1, -1, 0]])
    >>> X, R, s = ring_input(torch.cat([torch.zeros(1, 3), ring])[None] + 5.0)  # positions only, k = 1
    >>> tuple(X.shape), X[0, 0].tolist()  # half-flap 0: v_j = (1, 0, 0) after dividing by s = 2
    ((1, 6, 9), [1.0, 0.0, 0.0, 0.5, 0.5, 0.0, 0.5, -0.5, 0.0])
    """
    n, k = len(g), g.shape[2] // 3
    p = g[:, :, :3] - g[:, :1, :3]  # eq. 2: positions relative to v_i
    R, s = ring_frames(p[:, 1:], tie_tolerance, None if used is None else complete_half_flaps(used))
    scale = torch.where(s > 0, s, torch.ones_like(s))  # s = 0: every neighbour on the centre, nothing to scale
    # eqs. 2-4: every 3-vector of every vertex times R^i / s^i, one batched matrix product per vertex
    g = torch.cat([p, g[:, :, 3:]], dim=2).reshape(n, 7 * k, 3)
    g = torch.bmm(g, (R / scale[:, None, None]).transpose(1, 2)).reshape(n, 7, 3 * k)
    centre, ring = g[:, :1, 3:].expand(n, 6, 3 * k - 3), g[:, 1:]
    if used is not None:
        ring = torch.where(used[:, :, None], ring, 0)
    X = torch.cat([centre, ring, ring.roll(-1, 1), ring.roll(1, 1)], dim=2)
    return (X if used is None else torch.where(used[:, :, None], X, 0)), R, s


def intrinsic_descriptor(P, F, flaps, features="p+l1+l2", tie_tolerance=TIE_TOLERANCE):
    """The normalised half-flap input of the new vertices ``flaps`` (n, 6, 4) int of the subdivided mesh.

    Takes its positions ``P`` (nV, 3) float tensor and faces ``F`` (nF, 3) int, ``features`` (a key of
    :data:`FEATURES`) and ``tie_tolerance`` (:data:`TIE_TOLERANCE`). Returns ``X, R, s`` as
    :func:`half_flap_input`; for ``"meshcnn"``, ``X`` is :func:`meshcnn_features` (n, 6, 5) and ``R, s`` are
    :func:`local_frames`' (eq. 10 needs them). Raises ValueError for unknown ``features``.

    Examples
    --------
    >>> from nmr_lite.nmr.topology import midpoint_subdivide, subdivision_levels
    >>> F = [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]]
    >>> V1, F1, _ = midpoint_subdivide(np.array([[1.0, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]), F)
    >>> flaps = subdivision_levels(F, 1)[0].flaps  # (6, 6, 4)
    >>> [tuple(intrinsic_descriptor(torch.as_tensor(V1), F1, flaps, f)[0].shape) for f in ("p+l1+l2", "meshcnn")]
    [(6, 6, 33), (6, 6, 5)]
    """
    feature_dim(features)
    if features == "meshcnn":
        return (meshcnn_features(P, flaps), *local_frames(P, flaps, tie_tolerance))
    return half_flap_input(vertex_features(P, F, features), flaps, tie_tolerance)


def intrinsic_descriptor_explicit(P, F, flaps, features="p+l1+l2", tie_tolerance=TIE_TOLERANCE):
    """Explicit-loop twin of :func:`intrinsic_descriptor` on numpy arrays (float64).

    Examples
    --------
    >>> from nmr_lite.nmr.topology import midpoint_subdivide, subdivision_levels
    >>> F = [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]]
    >>> V1, F1, _ = midpoint_subdivide(np.array([[1.0, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]), F)
    >>> flaps = subdivision_levels(F, 1)[0].flaps
    >>> X, R, s = intrinsic_descriptor_explicit(V1, F1, flaps)
    >>> X.shape, bool(np.allclose(X, intrinsic_descriptor(torch.as_tensor(V1), F1, flaps)[0]))
    ((6, 6, 33), True)
    """
    P = np.asarray(P)
    if features == "meshcnn":
        return (meshcnn_features_explicit(P, flaps), *local_frames_explicit(P, flaps, tie_tolerance))
    k = FEATURES[features]
    blocks = [P]
    if k >= 2:
        blocks.append(uniform_laplacian_explicit(P, F, 1))
    if k == 3:
        blocks.append(uniform_laplacian_explicit(blocks[1], F, 1))
    R, s = local_frames_explicit(P, flaps, tie_tolerance)
    X = []
    for n, six in enumerate(np.asarray(flaps).tolist()):
        scale = s[n] if s[n] > 0 else 1.0  # s = 0: every neighbour on the centre, nothing to scale
        rows = []
        for flap in six:
            row = []
            for t, v in enumerate(flap):
                for b, block in enumerate(blocks):
                    if t == 0 and b == 0:
                        continue  # the centre's own position is always zero
                    if min(flap[1], v) < 0:  # an empty slot's half-flap, or a missing corner: zeros
                        row.extend(np.zeros(3))
                        continue
                    vec = block[v] - P[flap[0]] if b == 0 else block[v]  # eq. 2 (position) or eqs. 3-4
                    row.extend(R[n] @ vec / scale)
            rows.append(row)
        X.append(rows)
    return np.asarray(X), R, s
