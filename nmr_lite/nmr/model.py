"""The neural filter (paper Sec. 4.3, Fig. 6, Table 1) and the NMR network, as published.

``E`` (eq. 5) embeds each half-flap, ``G`` (eqs. 6-9) pools a new vertex's six edge features, ``V`` (eq. 10)
predicts its residual in the local frame. The project's rules sit a layer above (:mod:`nmr_lite.rules.layer`).
"""

import itertools

import numpy as np
import torch
from torch import nn

from nmr_lite.nmr.descriptor import (
    FEATURES,
    TIE_TOLERANCE,
    complete_half_flaps,
    feature_dim,
    ring_input,
)
from nmr_lite.nmr.meshcnn_features import meshcnn_features
from nmr_lite.nmr.operators import LevelOperators, level_operators
from nmr_lite.nmr.topology import iter_subdivision_levels

AGGREGATIONS = ("attention", "average", "max", "concat")
"""Feature aggregations of the Table 6 ablation."""

ATTENTION_INPUTS = ("v_j", "centre_l2")
"""Eq. 7's spatial input: ``"v_j"`` as the paper, ``"centre_l2"`` as the authors' code (``docs/reference.md``)."""


class MLP(nn.Module):
    """Linear layers of widths ``sizes`` (input first), ``activation`` after every one but the last.

    Examples
    --------
    >>> mlp = MLP((33, 64, 64, 64), nn.ReLU())  # E's sizes (Table 1)
    >>> mlp(torch.zeros(5, 33)).shape, count_parameters(mlp)
    (torch.Size([5, 64]), 10496)
    """

    def __init__(self, sizes, activation):
        super().__init__()
        self.layer_in = nn.Linear(sizes[0], sizes[1])
        self.hidden = nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes[1:-2], sizes[2:-1]))
        self.layer_out = nn.Linear(sizes[-2], sizes[-1])
        self.activation = activation

    def forward(self, x):
        x = self.activation(self.layer_in(x))
        for layer in self.hidden:
            x = self.activation(layer(x))
        return self.layer_out(x)


class EdgeFeatureEmbedding(nn.Module):
    """``E`` (eq. 5): half-flap input (n, 6, ``in_dim``) -> edge features (n, 6, ``channels``), MLP, ReLU.

    ``in_dim``: :func:`nmr_lite.nmr.descriptor.feature_dim`.

    Examples
    --------
    >>> EdgeFeatureEmbedding()(torch.zeros(2, 6, 33)).shape  # (new vertices, six half-flaps, C)
    torch.Size([2, 6, 64])
    """

    def __init__(self, in_dim=33, channels=64):
        super().__init__()
        self.mlp = MLP((in_dim, channels, channels, channels), nn.ReLU())

    def forward(self, X):
        """(n, 6, in_dim) -> (n, 6, C)."""
        return self.mlp(X)


def channel_normalize(f, eps=1e-10, used=None):
    """Eq. 6: normalise ``f`` (n, 6, C) per channel over the six edges of each vertex, -> (n, 6, C).

    ``used`` (n, 6) bool tensor: normalise over these edges only, the others come out 0 (None: all six, the
    unmasked arithmetic of a closed mesh, bit for bit).

    Examples
    --------
    >>> f = torch.arange(6.0).reshape(1, 6, 1)  # one vertex, one channel: mean 2.5, unbiased var 3.5
    >>> [round(x, 4) for x in channel_normalize(f).flatten().tolist()]
    [-1.3363, -0.8018, -0.2673, 0.2673, 0.8018, 1.3363]
    """
    if used is None:
        centred = f - f.mean(dim=1, keepdim=True)
        count = f.shape[1]
    else:
        keep = used[:, :, None]
        count = keep.sum(dim=1, keepdim=True).to(f.dtype)
        centred = torch.where(keep, f - torch.where(keep, f, 0).sum(dim=1, keepdim=True) / count, 0)
    # Eq. (6) with the authors' unbiased variance (docs/reference.md), written out: torch.var over a middle
    # dimension of size 6 is several times slower; one small reciprocal, then a
    # product (cheaper to differentiate than a division of the large tensor)
    var = (centred * centred).sum(dim=1, keepdim=True) / (count - 1)
    return centred * torch.rsqrt(var + eps)


class GraphAttentionAggregation(nn.Module):
    """``G``: pool six edge features (n, 6, C) into one vertex feature (n, C).

    ``aggregation`` (:data:`AGGREGATIONS`): ``"attention"`` is eqs. 6-9; ``"average"``, ``"max"`` and
    ``"concat"`` (an MLP on the six, concatenated) are Table 6's ablation. An optional ``used`` (n, 6) bool mask
    of the edges that exist restricts each to them (``docs/reference.md``, "Meshes with boundary"). Raises
    ValueError for an unknown ``aggregation``.

    Examples
    --------
    >>> _ = torch.manual_seed(0)
    >>> f, spatial = torch.randn(2, 6, 64), torch.randn(2, 6, 3)
    >>> GraphAttentionAggregation()(f, spatial).shape, GraphAttentionAggregation(aggregation="max")(f, spatial).shape
    (torch.Size([2, 64]), torch.Size([2, 64]))
    """

    def __init__(self, channels=64, aggregation="attention"):
        super().__init__()
        if aggregation not in AGGREGATIONS:
            raise ValueError(f"unknown aggregation {aggregation!r}; choose one of {AGGREGATIONS}")
        self.aggregation = aggregation
        if aggregation == "attention":
            self.mlp = MLP((3 + channels, channels, channels, channels), nn.LeakyReLU(0.2))
        elif aggregation == "concat":
            self.mlp = MLP((6 * channels, channels, channels), nn.ReLU())

    def attention_weights(self, f, spatial, used=None):
        """Eqs. 6-8: the weights (n, 6, C) of ``f`` (n, 6, C) given ``spatial`` (n, 6, 3), 0 where not ``used``."""
        a = self.mlp(torch.cat([spatial, channel_normalize(f, used=used)], dim=2))  # eq. 7
        if used is not None:  # eq. 8 over the used edges only
            a = a.masked_fill(~used[:, :, None], float("-inf"))
        return torch.softmax(a, dim=1)  # eq. 8

    def forward(self, f, spatial, used=None):
        """(n, 6, C), (n, 6, 3), optional (n, 6) bool -> (n, C)."""
        if self.aggregation == "attention":
            return (self.attention_weights(f, spatial, used) * f).sum(dim=1)  # eq. 9, un-normalised f
        keep = None if used is None else used[:, :, None]
        if self.aggregation == "average":
            return f.mean(dim=1) if keep is None else torch.where(keep, f, 0).sum(dim=1) / keep.sum(dim=1)
        if self.aggregation == "max":
            return f.amax(dim=1) if keep is None else f.masked_fill(~keep, float("-inf")).amax(dim=1)
        return self.mlp((f if keep is None else torch.where(keep, f, 0)).reshape(len(f), -1))


class VertexRepositioning(nn.Module):
    """``V``: vertex feature (n, ``channels``) -> residual (n, 3) in the local frame, MLP, ReLU.

    Examples
    --------
    >>> VertexRepositioning()(torch.zeros(4, 64)).shape  # one residual r per new vertex
    torch.Size([4, 3])
    """

    def __init__(self, channels=64):
        super().__init__()
        self.mlp = MLP((channels, 32, 16, 3), nn.ReLU())

    def forward(self, f):
        """(n, C) -> (n, 3)."""
        return self.mlp(f)


class RefinementNetwork(nn.Module):
    """Base of the refining networks: :meth:`iter_levels` and ``forward`` on a subclass's :meth:`refine_level`.

    A subclass also says, by :meth:`initial_state` and :meth:`positions`, what it carries from level to level.

    Examples
    --------
    >>> V = torch.tensor([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]])
    >>> with torch.no_grad():
    ...     print([(tuple(P.shape), len(faces)) for P, faces in NMR().iter_levels(V, F, levels=2)])
    [((10, 3), 16), ((34, 3), 64)]
    """

    def initial_state(self, V, F, chunk_size=None):
        """What level 1 starts from; the coarse positions ``V`` unless a subclass needs more."""
        return V

    def positions(self, state):
        """The vertex positions held in a state."""
        return state

    def refine_level(self, state, coarse_faces, level, chunk_size=None):
        """One level: the state of the subdivided mesh from the coarse one (subclasses implement this)."""
        raise NotImplementedError

    def iter_levels(self, V, F, levels=3, topology=None, chunk_size=None):
        """Refine ``V`` (nV, 3) float tensor, ``F`` (nF, 3) int ``levels`` times; yield each level's positions, faces.

        ``topology``: an iterable of :class:`nmr_lite.nmr.topology.Level` to reuse (computed if None);
        ``chunk_size``: new vertices per network call, bounding memory when no gradient is needed.
        """
        faces = np.asarray(F)
        topology = iter_subdivision_levels(faces, levels) if topology is None else topology
        state = self.initial_state(V, faces, chunk_size)
        for level in itertools.islice(topology, levels):
            state = self.refine_level(state, faces, level, chunk_size)
            faces = level.faces
            yield self.positions(state), faces

    def forward(self, V, F, levels=3, topology=None, chunk_size=None):
        """The positions of every level of :meth:`iter_levels`, in a list."""
        return [P for P, _ in self.iter_levels(V, F, levels, topology, chunk_size)]


class NMR(RefinementNetwork):
    """The neural mesh refinement network: midpoint subdivision and the neural filter, level by level.

    Parameters
    ----------
    features : {"p", "p+l1", "p+l1+l2", "meshcnn"}
        ``E``'s input (Table 5 ablation): :func:`nmr_lite.nmr.descriptor.vertex_features`, or
        :func:`nmr_lite.nmr.meshcnn_features.meshcnn_features` (eq. 7 still reads ``v_j``).
    aggregation : {"attention", "average", "max", "concat"}
        :class:`GraphAttentionAggregation`'s (Table 6 ablation).
    attention_input : {"v_j", "centre_l2"}
        :data:`ATTENTION_INPUTS`; ``"centre_l2"`` needs ``features="p+l1+l2"``.
    channels : int
        C (64 in Table 1).
    boundary : bool
        Accept meshes with boundary: ``E`` reads a flag per half-flap, 1 where a face is missing (C more
        parameters), and ``G`` pools the used edges only. Not with ``"meshcnn"``.

    Raises
    ------
    ValueError
        For an unknown ``features``, ``aggregation`` or ``attention_input``, or a combination refused above.

    Examples
    --------
    >>> V = torch.tensor([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]])
    >>> with torch.no_grad():
    ...     levels = NMR()(V, F, levels=2)  # positions of levels 1 and 2
    >>> count_parameters(NMR()), [tuple(P.shape) for P in levels], bool(torch.equal(levels[0][:4], V))
    (25827, [(10, 3), (34, 3)], True)
    >>> with torch.no_grad():  # an open mesh: the tetrahedron less a face
    ...     (P,) = NMR(boundary=True)(V, F[:3], levels=1)
    >>> count_parameters(NMR(boundary=True)), tuple(P.shape), bool(torch.isfinite(P).all())
    (25891, (10, 3), True)
    """

    def __init__(self, features="p+l1+l2", aggregation="attention", attention_input="v_j", channels=64,
                 boundary=False):
        super().__init__()
        if attention_input not in ATTENTION_INPUTS:
            raise ValueError(f"unknown attention_input {attention_input!r}; choose one of {ATTENTION_INPUTS}")
        if attention_input == "centre_l2" and features != "p+l1+l2":
            raise ValueError("attention_input='centre_l2' reads the centre's l2 and needs features='p+l1+l2'")
        if boundary and features == "meshcnn":
            raise ValueError("boundary=True needs vertex features: MeshCNN's edge features need both faces of an edge")
        # boundary is saved only when set: the config of a closed network reads as the paper's settings
        self.config = dict(features=features, aggregation=aggregation, attention_input=attention_input, channels=channels,
                           **({"boundary": True} if boundary else {}))
        self.features = features
        self.attention_input = attention_input
        self.boundary = boundary
        self.edge_feature_embedding = EdgeFeatureEmbedding(feature_dim(features) + boundary, channels)
        self.graph_attention_aggregation = GraphAttentionAggregation(channels, aggregation)
        self.vertex_reposition = VertexRepositioning(channels)
        self.tie_tolerance = TIE_TOLERANCE  # 0 for the authors' checkpoints, as their code (docs/reference.md)

    def spatial_vectors(self, X):
        """Eq. 7's spatial input (n, 6, 3), read from :func:`nmr_lite.nmr.descriptor.ring_input`'s ``X`` (n, 6, D)."""
        if self.attention_input == "centre_l2":
            return X[:, :, 3:6]
        start = 3 * FEATURES[self.features] - 3  # v_j's position follows the centre's features
        return X[:, :, start:start + 3]

    def filter(self, X, spatial=None, used=None):
        """``V(G(E(X)))``: the residual (n, 3) of every new vertex in its local frame, from ``X`` (n, 6, D).

        ``spatial`` (n, 6, 3): eq. 7's input, read from ``X`` if None (which ``"meshcnn"`` refuses with ValueError);
        ``used`` (n, 6) bool: the half-flaps that exist (all if None).
        """
        if spatial is None:
            if self.features == "meshcnn":
                raise ValueError("features='meshcnn': X holds no position, pass spatial (v_j in the local frame)")
            spatial = self.spatial_vectors(X)
        dtype = self.edge_feature_embedding.mlp.layer_in.weight.dtype  # float64 geometry meets float32 weights
        f = self.edge_feature_embedding(X.to(dtype))
        masked = () if used is None else (used,)  # a closed mesh: G's two-argument call, as a custom G defines it
        return self.vertex_reposition(self.graph_attention_aggregation(f, spatial.to(dtype), *masked)).to(X.dtype)

    def level_inputs(self, P, ops, chunk_size=None):
        """The network's input at one level, chunk by chunk, from coarse positions ``P`` and ``ops``.

        ``ops``: :class:`nmr_lite.nmr.operators.LevelOperators`. Yields ``g`` (m, 7, 3 k): the features of each new
        vertex (row 0, at its midpoint) and its ring; ``X`` (m, 6, D + boundary): ``E``'s input; ``R, s``: frames and
        scales; ``spatial`` (m, 6, 3): eq. 7's input; ``used`` (m, 6) bool or None (a closed mesh).
        """
        P1 = ops.subdivide @ P  # midpoint subdivision
        f = [P1]
        for _ in range(FEATURES[self.features] - 1):  # eq. 1: l1 = L p, l2 = L l1
            f.append(ops.laplacian @ f[-1])
        f = torch.cat(f, dim=1)
        n = len(ops.ring)
        step = n if chunk_size is None or torch.is_grad_enabled() else chunk_size
        for start in range(0, n, step):
            ring = ops.ring[start:start + step]
            # the centre and one-ring of every new vertex: a sparse product when gradients flow (no scatter back)
            g = (ops.gather @ f).reshape(n, 7, -1) if ops.gather is not None and step == n else f[ring]
            used = None if ops.used is None else ops.used[start:start + step]  # None: a closed mesh
            X, R, s = ring_input(g, self.tie_tolerance, used)
            spatial = self.spatial_vectors(X)
            if self.features == "meshcnn":  # Table 5: MeshCNN's edge features replace the descriptor as E's input
                X = meshcnn_features(P1, ops.level.flaps[start:start + step])
            if self.boundary:  # the boundary flag: 1 on a half-flap with a missing face, 0 elsewhere
                flag = X.new_zeros(X.shape[:2]) if used is None else (used & ~complete_half_flaps(used)).to(X.dtype)
                X = torch.cat([X, flag[:, :, None]], dim=2)
            yield g, X, R, s, spatial, used

    def operators(self, level, P):
        """``level``'s :class:`nmr_lite.nmr.operators.LevelOperators` for positions ``P`` (built if a bare ``Level``).

        Raises
        ------
        ValueError
            For a mesh with boundary, unless the network was built with ``boundary=True``.

        Examples
        --------
        >>> level = next(iter_subdivision_levels(np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]]), 1))
        >>> len(NMR().operators(level, torch.zeros(4, 3)).ring)  # one ring per new vertex
        6
        """
        ops = level
        if not isinstance(level, LevelOperators):
            ops = level_operators(level, P.dtype, P.device, gradients=torch.is_grad_enabled())
        if ops.used is not None and not self.boundary:
            raise ValueError("the mesh has a boundary: this network refines closed meshes only (build NMR(boundary=True))")
        return ops

    def new_vertices(self, P, ops, chunk_size=None, residual=None):
        """Every new vertex's midpoint and its offset ``s R^T r`` (eq. 10), two (nE, 3) tensors.

        ``P``, ``ops`` and ``chunk_size`` as :meth:`level_inputs`; ``residual(X, spatial, used) -> (n, 3)`` replaces
        :meth:`filter`: the hook through which a layer above the network changes the residual.

        Examples
        --------
        >>> V = torch.tensor([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
        >>> level = next(iter_subdivision_levels(np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]]), 1))
        >>> model = NMR()
        >>> with torch.no_grad():
        ...     midpoints, offsets = model.new_vertices(V, model.operators(level, V))
        >>> tuple(midpoints.shape), tuple(offsets.shape)
        ((6, 3), (6, 3))
        """
        residual = self.filter if residual is None else residual
        midpoints, offsets = [P.new_zeros(0, 3)], [P.new_zeros(0, 3)]
        for g, X, R, s, spatial, used in self.level_inputs(P, ops, chunk_size):
            r = residual(X, spatial, used)
            # eq. 10: back to world coordinates, p + s R^T r
            midpoints.append(g[:, 0, :3])
            offsets.append(s[:, None] * torch.einsum("nab,na->nb", R, r))
        return torch.cat(midpoints), torch.cat(offsets)

    def refine_level(self, P, coarse_faces, level, chunk_size=None):
        """One level: the (nV + nE, 3) positions of ``level``'s subdivided mesh, old vertices unchanged.

        ``P`` (nV, 3): coarse positions, float64 or the network's dtype (the geometry runs in ``P``'s, the MLPs in the
        network's); ``coarse_faces`` is unused; ``level`` as :meth:`operators`, whose ValueError it raises.

        Examples
        --------
        >>> V = torch.tensor([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
        >>> F = np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]])
        >>> with torch.no_grad():
        ...     P = NMR().refine_level(V, F, next(iter_subdivision_levels(F, 1)))
        >>> tuple(P.shape), bool(torch.equal(P[:4], V))
        ((10, 3), True)
        """
        midpoints, offsets = self.new_vertices(P, self.operators(level, P), chunk_size)
        return torch.cat([P, midpoints + offsets]) if len(offsets) else P.clone()


def count_parameters(model):
    """Number of trainable parameters of a ``torch.nn.Module``.

    Examples
    --------
    >>> count_parameters(nn.Linear(3, 2)), count_parameters(NMR()), count_parameters(NMR(aggregation="average"))
    (8, 25827, 13155)
    """
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
