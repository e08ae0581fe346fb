"""Intrinsic structure descriptor (paper Sec. 4.2, eqs. 1-4).

For every new vertex ``i`` of a midpoint-subdivided mesh: the features
``f = (p, l1, l2)`` of the four vertices of each of its six half-flaps, expressed
in a local frame built from its longest outgoing half-edge and divided by that
edge's length ``s``. The result is invariant to rotation, translation and
uniform scale of the mesh.

The vectorized functions work on ``torch`` tensors (so gradients flow through
the geometry during training, on any device); their ``*_explicit`` twins work on
numpy arrays one vertex at a time and read like the paper.
"""

import numpy as np
import torch

from nmr_lite.nmr.connectivity import laplacian_neighbours

FEATURES = {"p": 1, "p+l1": 2, "p+l1+l2": 3, "meshcnn": 1}
"""Input features (Table 5 ablation) and how many 3-vectors of vertex features each reads.

``"meshcnn"`` reads positions only and describes each half-flap by MeshCNN's
five edge features (:func:`meshcnn_features`) instead of the vertex features.
"""

MESHCNN_DIM = 5
"""Dihedral angle, two inner angles, two height / base ratios (Hanocka et al. 2019)."""


def feature_dim(features):
    """Length of one half-flap input: four vertex features minus the centre position.

    :class:`nmr_lite.nmr.model.NMR` sizes its first MLP with it.

    Parameters
    ----------
    features : {"p", "p+l1", "p+l1+l2", "meshcnn"}

    Returns
    -------
    int
        9, 21 or 33; 5 for ``"meshcnn"``.

    Raises
    ------
    ValueError
        For unknown ``features``.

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
    """Uniform Laplacian coordinates of order ``order`` (eq. 1).

    ``l^(n+1)_i = l^(n)_i - mean_{j in N(i)} l^(n)_j`` with ``l^(0) = p``;
    on a boundary, ``N(i)`` is the two neighbours along it (the
    boundary-curve Laplacian; :func:`nmr_lite.nmr.connectivity.laplacian_neighbours`
    says why).

    Parameters
    ----------
    P : (nV, 3) float tensor
    F : (nF, 3) int array
        Edge-manifold, consistently oriented; boundaries allowed.
    order : int

    Returns
    -------
    (nV, 3) float tensor, dtype and device of ``P``

    Examples
    --------
    >>> P = torch.tensor([[1.0, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=torch.float64)
    >>> F = [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]]  # a regular tetrahedron about 0
    >>> uniform_laplacian(P, F)[0].tolist(), uniform_laplacian(P, F, order=2)[0].tolist()  # 4/3 p, (4/3)^2 p
    ([1.3333333333333333, 1.3333333333333333, 1.3333333333333333], [1.7777777777777777, 1.7777777777777777, 1.7777777777777777])
    """
    src, dst, degree = (torch.as_tensor(x, device=P.device) for x in laplacian_neighbours(F, len(P)))
    degree = degree.to(P.dtype)[:, None]
    L = P
    for _ in range(order):
        L = L - torch.zeros_like(L).index_add_(0, src, L[dst]) / degree
    return L


def uniform_laplacian_explicit(P, F, order=1):
    """Explicit-loop twin of :func:`uniform_laplacian` on numpy arrays.

    Returns
    -------
    (nV, 3) float64 array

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
"""Half-edges within this fraction of the longest count as equally long; the first in ring order wins.

Midpoint subdivision makes exact ties (the two halves of a split edge), which
float rounding would otherwise break one way or the other depending on where
the mesh sits. The authors' code breaks them by rounding (tolerance 0), which
:func:`nmr_lite.checkpoints.format.load_checkpoint` keeps for their checkpoints
(``docs/reference.md``, "Tie-breaking")."""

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
    """Local frame and scale of every new vertex, from its longest half-edge.

    x runs along the longest outgoing half-edge ``i -> j`` (lengths within
    ``tie_tolerance`` of the longest tie, and the first of them in ring order
    wins), z is the normalised sum of the unit normals of the two faces beside
    it, ``y = z x x``.

    The frame stays defined where the paper's is not, by a fixed fallback:

    * a flap folded onto itself (the two normals cancel, ``|n_ijk + n_jil| <``
      :data:`FOLD_TOLERANCE`) or with one zero-area face: z is the unit normal
      of face ``(i, j, k)``, else of ``(j, i, l)``;
    * both faces of zero area: z is the coordinate axis least aligned with x,
      made perpendicular to it;
    * all neighbours on the centre (``s = 0``): x is the first coordinate axis.

    Only complete half-flaps compete for the longest: on a boundary edge,
    the two half-flaps along the boundary (a corner ``-1``) never give the
    frame, so no corner is invented (a new vertex there has two complete ones).

    Every fallback but the last two keeps the frame rotation-equivariant; those
    two apply only to flaps with no area, where no direction is defined.

    Parameters
    ----------
    P : (nV, 3) float tensor
        Positions of the subdivided mesh.
    flaps : (n, 6, 4) int array
        Outgoing half-flaps, from :func:`nmr_lite.nmr.topology.new_vertex_half_flaps`,
        ``-1`` for a missing corner (``(n, 1, 4)`` gives the frame of each single half-flap, as neural
        subdivision uses).
    tie_tolerance : float
        See :data:`TIE_TOLERANCE`; 0 breaks ties by float rounding, as the authors' code.

    Returns
    -------
    R : (n, 3, 3) float tensor
        Rows are the unit x, y, z axes (the paper's ``R^i``); always finite.
    s : (n,) float tensor
        Length of the chosen half-edge (the paper's ``s^i``).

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
    # the paper's z, then the fallbacks in order (see local_frames)
    z = torch.where((torch.linalg.vector_norm(both, dim=-1) >= FOLD_TOLERANCE)[:, None], _unit(both),
                    torch.where((n_ijk != 0).any(dim=-1, keepdim=True), n_ijk,
                                torch.where((n_jil != 0).any(dim=-1, keepdim=True), n_jil, _perpendicular(x))))
    y = torch.linalg.cross(z, x)
    return torch.stack([x, y, z], dim=1), s


def complete_half_flaps(used):
    """Which half-flaps have both faces: ring slots ``t - 1, t, t + 1`` used, (n, 6) bool -> (n, 6) bool.

    ``used`` as :func:`nmr_lite.nmr.topology.new_vertex_rings` gives it. :func:`ring_input` picks frames
    among them, NMR flags the others.

    Examples
    --------
    >>> complete_half_flaps(torch.tensor([[True, False, False, True, True, True]])).tolist()  # on a boundary edge
    [[False, False, False, False, True, True]]
    """
    return used & used.roll(1, 1) & used.roll(-1, 1)


def ring_frames(ring, tie_tolerance=TIE_TOLERANCE, complete=None):
    """:func:`local_frames` of new vertices from their one-rings, relative to the centre.

    The same frames, from the six neighbours ``v_t - v_i`` in ring order
    (half-flap ``t`` is ``(v_i, v_t, v_{t+1}, v_{t-1})``); the chosen half-flap
    is picked by a one-hot product, whose backward pass is as cheap as its
    forward. :func:`ring_input` calls it.

    Parameters
    ----------
    ring : (n, 6, 3) float tensor
    tie_tolerance : float
    complete : (n, 6) bool tensor, optional
        :func:`complete_half_flaps`; only these may give the frame (all if omitted).

    Returns
    -------
    R : (n, 3, 3) float tensor
    s : (n,) float tensor

    Examples
    --------
    >>> ring = torch.tensor([[[2.0, 0, 0], [1, 1, 0], [-1, 1, 0], [-1, 0, 0], [-1, -1, 0], [1, -1, 0]]])
    >>> R, s = ring_frames(ring)
    >>> R[0].tolist(), s.tolist()  # x along the longest, z up: the ring is counter-clockwise
    ([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [2.0])
    """
    lengths = torch.linalg.vector_norm(ring, dim=-1)
    candidates = lengths if complete is None else torch.where(complete, lengths, -1.0)
    pick = torch.nn.functional.one_hot(_first_longest(candidates, tie_tolerance), 6).to(ring.dtype)[:, :, None]
    j, k, l = ((ring * pick.roll(shift, 1)).sum(dim=1) for shift in (0, 1, -1))
    return _frame(j, k, l, (lengths * pick[:, :, 0]).sum(dim=1))


def local_frames_explicit(P, flaps, tie_tolerance=TIE_TOLERANCE):
    """Explicit-loop twin of :func:`local_frames` on numpy arrays, fallbacks written out.

    Returns
    -------
    R : (n, 3, 3) float64 array
    s : (n,) float64 array

    Examples
    --------
    >>> P = np.array([[0.0, 0, 0], [2, 0, 0], [0, 1, 0], [0, -1, 0]])
    >>> R, s = local_frames_explicit(P, [[[0, 1, 2, 3]]])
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
    """Per-vertex features ``f = (p, l1, l2)`` (or a prefix of them).

    :func:`intrinsic_descriptor`, NMR and neural subdivision call it.

    Parameters
    ----------
    P : (nV, 3) float tensor
    F : (nF, 3) int array
    features : {"p", "p+l1", "p+l1+l2", "meshcnn"}

    Returns
    -------
    (nV, 3 * k) float tensor
        ``k = 1, 2, 3`` blocks of three: position, then Laplacians of order 1, 2
        (``"meshcnn"``: the position alone).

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
    """Normalise the features of the half-flaps of some new vertices (eqs. 2-5).

    :func:`intrinsic_descriptor` calls it; NMR computes the same through
    :func:`ring_input`.

    Parameters
    ----------
    f : (nV, 3 k) float tensor
        Vertex features of the subdivided mesh from :func:`vertex_features`
        (positions first).
    flaps : (n, 6, 4) int array or tensor
        Outgoing half-flaps of the new vertices to describe (any subset), in
        one-ring order as :func:`nmr_lite.nmr.topology.new_vertex_half_flaps` gives them
        (boundaries allowed: see :func:`ring_input`).
    tie_tolerance : float
        Passed to :func:`local_frames`.

    Returns
    -------
    X : (n, 6, 12 k - 3) float tensor
        Per half-flap ``(v_i, v_j, v_k, v_l)``: the normalised features of the
        four vertices concatenated, without the centre's position (always 0).
        For ``k = 3``: columns 0-2 are the centre's ``l1``, 3-5 its ``l2``, then
        ``(p, l1, l2)`` of ``v_j`` (6-14), ``v_k`` (15-23) and ``v_l`` (24-32).
    R : (n, 3, 3) float tensor
        As :func:`local_frames`.
    s : (n,) float tensor

    Raises
    ------
    ValueError
        If ``flaps`` are not in one-ring order.

    Examples
    --------
    >>> from nmr_lite.nmr.topology import midpoint_subdivide, subdivision_levels
    >>> V = np.array([[1.0, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]])
    >>> F = [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]]
    >>> V1, F1, _ = midpoint_subdivide(V, F)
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
    """Eqs. 2-5 from the features of each new vertex and of its one-ring, (n, 7, 3 k) -> X, R, s.

    Half-flap ``t`` of a ring-ordered vertex is ``(v_i, ring[t], ring[t+1],
    ring[t-1])``, so the centre and its six neighbours are normalised once and
    each half-flap's input is the centre's features beside the ring's, rolled.
    :func:`half_flap_input` and :meth:`nmr_lite.nmr.model.NMR.refine_level` call it.

    Parameters
    ----------
    g : (n, 7, 3 k) float tensor
        Vertex features (positions first) of each new vertex (row 0) and its
        six neighbours in ring order.
    tie_tolerance : float
        Passed to :func:`ring_frames`.
    used : (n, 6) bool tensor, optional
        Ring slots holding a neighbour (None: all, a closed mesh). The frame
        comes from a :func:`complete_half_flaps` one; an empty slot's features
        read as 0 in the half-flaps that name it (a boundary half-flap's missing
        corner), and an empty slot's own half-flap input is all 0.

    Returns
    -------
    X, R, s
        As :func:`half_flap_input`.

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


def _angle(a, b):
    """Angle between vectors (..., 3) -> (...), as atan2: accurate and differentiable at 0 and pi."""
    return torch.atan2(torch.linalg.vector_norm(torch.linalg.cross(a, b), dim=-1), (a * b).sum(dim=-1))


def meshcnn_features(P, flaps):
    """MeshCNN's five features of the edge ``(i, j)`` of every half-flap (Table 5 ablation).

    Hanocka et al. 2019 describe an edge by the dihedral angle between its two
    faces (pi where flat), the two inner angles opposite it, and the two ratios
    height / base of its faces (their code divides the height over the edge by
    the edge length); each pair is sorted, as MeshCNN does, so an edge and its
    twin give the same features. All five are invariant to rotation,
    translation and uniform scale.

    :func:`intrinsic_descriptor` with ``features="meshcnn"`` calls it, for
    :mod:`nmr_lite.training.ablations`' Table 5.

    Parameters
    ----------
    P : (nV, 3) float tensor
    flaps : (..., 4) int array or tensor
        Half-flaps ``(i, j, k, l)``: ``k`` opposite ``i -> j`` in face ``(i, j, k)``,
        ``l`` opposite ``j -> i`` in face ``(j, i, l)``.

    Returns
    -------
    (..., 5) float tensor, dtype and device of ``P``
        Dihedral angle, smaller and larger inner angle, smaller and larger ratio.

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
    """Explicit-loop twin of :func:`meshcnn_features` on numpy arrays, written as MeshCNN defines them.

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


def intrinsic_descriptor(P, F, flaps, features="p+l1+l2", tie_tolerance=TIE_TOLERANCE):
    """The normalised half-flap input of every new vertex of a subdivided mesh.

    ``tie_tolerance`` as in :func:`local_frames` (an NMR network passes its
    own, 0 for the authors' checkpoints).

    Parameters
    ----------
    P : (nV, 3) float tensor
        Positions of the subdivided mesh (new vertices at their current place).
    F : (nF, 3) int array
        Faces of the subdivided mesh.
    flaps : (n, 6, 4) int array
        Outgoing half-flaps of the new vertices.
    features : {"p", "p+l1", "p+l1+l2", "meshcnn"}
    tie_tolerance : float
        See :data:`TIE_TOLERANCE`.

    Returns
    -------
    X, R, s
        As :func:`half_flap_input`; for ``"meshcnn"``, ``X`` is
        :func:`meshcnn_features` (n, 6, 5) and ``R, s`` still come from
        :func:`local_frames` (eq. 10 needs them).

    Examples
    --------
    >>> from nmr_lite.nmr.topology import midpoint_subdivide, subdivision_levels
    >>> V = np.array([[1.0, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]])
    >>> F = [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]]
    >>> V1, F1, _ = midpoint_subdivide(V, F)
    >>> flaps = subdivision_levels(F, 1)[0].flaps  # (6, 6, 4)
    >>> [tuple(intrinsic_descriptor(torch.as_tensor(V1), F1, flaps, f)[0].shape) for f in ("p+l1+l2", "p", "meshcnn")]
    [(6, 6, 33), (6, 6, 9), (6, 6, 5)]
    """
    feature_dim(features)
    if features == "meshcnn":
        return (meshcnn_features(P, flaps), *local_frames(P, flaps, tie_tolerance))
    return half_flap_input(vertex_features(P, F, features), flaps, tie_tolerance)


def intrinsic_descriptor_explicit(P, F, flaps, features="p+l1+l2", tie_tolerance=TIE_TOLERANCE):
    """Explicit-loop twin of :func:`intrinsic_descriptor` on numpy arrays.

    Returns
    -------
    X : (n, 6, 12 k - 3) float64 array (``"meshcnn"``: (n, 6, 5))
    R : (n, 3, 3) float64 array
    s : (n,) float64 array

    Examples
    --------
    >>> from nmr_lite.nmr.topology import midpoint_subdivide, subdivision_levels
    >>> V = np.array([[1.0, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]])
    >>> F = [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]]
    >>> V1, F1, _ = midpoint_subdivide(V, F)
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
