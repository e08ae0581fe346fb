"""The neural filter (paper Sec. 4.3, Fig. 6) and the NMR network.

``E`` (edge feature embedding, eq. 5) maps each half-flap to a C-dimensional
edge feature, ``G`` (graph attention aggregation, eqs. 6-9) pools the six edge
features of a new vertex, ``V`` (vertex repositioning, eq. 10) predicts a
residual in the local frame. Sizes follow Table 1: 25,827 parameters.
This is the network as published; the project's rules sit in a layer above it
(:mod:`nmr_lite.rules.layer`).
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
    meshcnn_features,
    ring_input,
)
from nmr_lite.nmr.operators import LevelOperators, level_operators
from nmr_lite.nmr.topology import iter_subdivision_levels

AGGREGATIONS = ("attention", "average", "max", "concat")
"""Feature aggregations of the Table 6 ablation."""

ATTENTION_INPUTS = ("v_j", "centre_l2")
"""What the attention MLP sees beside the edge features (eq. 7).

``"v_j"``: the normalised position of each edge's far vertex, as the paper
writes it (the default for models trained here). ``"centre_l2"``: columns 3-5
of the half-flap input, the centre's second-order Laplacian, the same for all
six edges; this is what the authors' released code feeds, so their
checkpoints need it (``docs/reference.md``).
"""


class MLP(nn.Module):
    """A plain MLP: ``layer_in``, ``hidden`` layers, ``layer_out``, no activation at the end.

    Parameters
    ----------
    sizes : sequence of int
        Widths, input first: ``(33, 64, 64, 64)`` is three linear layers.
    activation : nn.Module
        Applied after every layer but the last.

    ``E``, ``G`` and ``V`` each hold one of these as ``mlp`` (``G.mlp`` is
    eq. 7's).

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
    """``E``: half-flap input to latent edge feature, eq. 5 (MLP 33-64-64-64, ReLU).

    An :class:`NMR` holds it as ``edge_feature_embedding``.

    Parameters
    ----------
    in_dim : int
        Length of one half-flap input (33 for ``p+l1+l2``;
        :func:`nmr_lite.nmr.descriptor.feature_dim`).
    channels : int
        C, the edge feature width.

    Examples
    --------
    >>> E = EdgeFeatureEmbedding()
    >>> E(torch.zeros(2, 6, 33)).shape  # (new vertices, six half-flaps, C)
    torch.Size([2, 6, 64])
    """

    def __init__(self, in_dim=33, channels=64):
        super().__init__()
        self.mlp = MLP((in_dim, channels, channels, channels), nn.ReLU())

    def forward(self, X):
        """(n, 6, in_dim) -> (n, 6, C)."""
        return self.mlp(X)


def channel_normalize(f, eps=1e-10, used=None):
    """Eq. 6: normalise each channel over the six edges of a vertex.

    Uses the unbiased variance plus ``eps`` inside the square root, as the
    authors' code does.

    Parameters
    ----------
    f : (n, 6, C) tensor
    eps : float
        Added to the variance under the square root.
    used : (n, 6) bool tensor, optional
        Normalise over these edges only (a new vertex on a boundary edge has
        four); unused ones come out 0. None (all six) keeps the unmasked
        arithmetic of a closed mesh, bit for bit.

    Returns
    -------
    (n, 6, C) tensor

    Why the unbiased variance:
    ``docs/reference.md``, "The authors' released code and where it departs
    from the paper".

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
    # unbiased variance over the six edges, written out: torch.var over a middle
    # dimension of size 6 is several times slower; one small reciprocal, then a
    # product (cheaper to differentiate than a division of the large tensor)
    var = (centred * centred).sum(dim=1, keepdim=True) / (count - 1)
    return centred * torch.rsqrt(var + eps)


class GraphAttentionAggregation(nn.Module):
    """``G``: pool six edge features into one vertex feature.

    Parameters
    ----------
    channels : int
        C, the edge feature width.
    aggregation : {"attention", "average", "max", "concat"}
        ``"attention"`` is eqs. 6-9 (MLP 67-64-64-64, LeakyReLU 0.2, softmax over
        the six edges per channel); the others are the Table 6 ablation:
        mean, channel-wise max, and the six features concatenated through an
        MLP (6C-C-C, ReLU).

    Each takes an optional ``used`` (n, 6) bool mask of the edges that exist
    (four of six on a boundary edge): a masked softmax (-inf on unused edges
    before it, so their weights are exactly 0), mean and max over the used
    edges, zeros for the unused ones in ``"concat"``. Without it (a closed
    mesh) the arithmetic is the unmasked one, bit for bit.

    An :class:`NMR` holds it as ``graph_attention_aggregation``.

    Examples
    --------
    >>> _ = torch.manual_seed(0)
    >>> G = GraphAttentionAggregation()
    >>> f, spatial = torch.randn(2, 6, 64), torch.randn(2, 6, 3)
    >>> G(f, spatial).shape
    torch.Size([2, 64])
    >>> w = G.attention_weights(f, spatial)  # (2, 6, 64), a softmax over the six edges
    >>> bool(torch.allclose(w.sum(dim=1), torch.ones(2, 64)))
    True
    >>> GraphAttentionAggregation(aggregation="max")(f, spatial).shape
    torch.Size([2, 64])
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
        """Eqs. 6-8: the softmax weights ``a~`` of every edge and channel.

        Parameters
        ----------
        f : (n, 6, C) tensor
            Edge features from ``E``.
        spatial : (n, 6, 3) tensor
            The spatial vectors of eq. 7.
        used : (n, 6) bool tensor, optional
            The edges that exist; all six if omitted.

        Returns
        -------
        (n, 6, C) tensor, summing to 1 over the used edges, exactly 0 on the others.
        """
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
    """``V``: vertex feature to residual in the local frame (MLP 64-32-16-3, ReLU).

    An :class:`NMR` holds it as ``vertex_reposition``.

    Parameters
    ----------
    channels : int
        C, the vertex feature width.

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
    """What the two refining networks share: refine level by level, yielding each level.

    A subclass says how a level is made, :meth:`refine_level`, and what it
    carries from one level to the next (NMR: positions; neural subdivision:
    positions and latent features; the rules layer: positions and what its
    rules follow),
    through :meth:`initial_state` and :meth:`positions`. ``iter_levels`` and
    ``forward`` are written once, here.

    The base class of :class:`NMR` and of
    :class:`nmr_lite.baselines.neural_subdivision.NeuralSubdivision`.

    Examples
    --------
    >>> V = torch.tensor([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]])
    >>> model = NMR()
    >>> isinstance(model, RefinementNetwork)
    True
    >>> with torch.no_grad():
    ...     print([(tuple(P.shape), len(faces)) for P, faces in model.iter_levels(V, F, levels=2)])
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
        """Refine ``levels`` times, yielding the positions and faces of every level as it is made.

        Parameters
        ----------
        V : (nV, 3) float tensor
        F : (nF, 3) int array
        levels : int
        topology : iterable of Level, optional
            ``subdivision_levels(F, levels)``, to reuse across calls (a list),
            or any iterable of levels; computed level by level if omitted.
        chunk_size : int, optional
            New vertices (or half-flaps) per network call; bounds memory when
            no gradient is needed.

        Yields
        ------
        (tensor, (nF_l, 3) int64 array)
            Positions and faces of levels 1..levels.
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
    """The neural mesh refinement network: midpoint subdivision + neural filter, per level.

    Parameters
    ----------
    features : {"p", "p+l1", "p+l1+l2", "meshcnn"}
        Input features of ``E`` (Table 5 ablation): vertex features of the
        descriptor, or MeshCNN's five edge features of each half-flap's edge
        (then eq. 7's spatial vector is still ``v_j``'s position in the local
        frame, divided by ``s``, though ``E`` never sees it).
    aggregation : {"attention", "average", "max", "concat"}
        How ``G`` pools edge features (Table 6 ablation).
    attention_input : {"v_j", "centre_l2"}
        See :data:`ATTENTION_INPUTS`; ``"centre_l2"`` needs ``features="p+l1+l2"``.
    channels : int
        Edge / vertex feature width C (64 in Table 1).
    boundary : bool
        Accept meshes with boundary: ``E`` reads one more input per half-flap,
        a flag that is 1 on a half-flap with a missing face (the two along the
        boundary of a new vertex on a boundary edge) and 0 elsewhere (C more
        parameters, 25,891 in all), and ``G`` pools the used edges only. Without
        it (the default, and every checkpoint without the setting) an open mesh is
        refused and nothing changes on a closed one. Not with ``"meshcnn"``.

    Examples
    --------
    >>> V = torch.tensor([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]])
    >>> model = NMR()
    >>> count_parameters(model), model.attention_input
    (25827, 'v_j')
    >>> with torch.no_grad():
    ...     levels = model(V, F, levels=2)  # positions of levels 1 and 2
    >>> [tuple(P.shape) for P in levels]
    [(10, 3), (34, 3)]
    >>> bool(torch.equal(levels[0][:4], V))  # old vertices do not move
    True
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
        """The spatial input of eq. 7, taken from :func:`nmr_lite.nmr.descriptor.ring_input`'s ``X`` (n, 6, D)."""
        if self.attention_input == "centre_l2":
            return X[:, :, 3:6]
        start = 3 * FEATURES[self.features] - 3  # v_j's position follows the centre's features
        return X[:, :, start:start + 3]

    def filter(self, X, spatial=None, used=None):
        """``V(G(E(X)))``: the residual of every new vertex in its local frame, (n, 6, D) -> (n, 3).

        ``spatial`` (n, 6, 3) is eq. 7's input; by default read from ``X``,
        which ``features="meshcnn"`` cannot do (its ``X`` holds no position).
        ``used`` (n, 6) bool: the half-flaps that exist, for ``G`` (all if omitted).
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
        """The network's input at one level, chunk by chunk: midpoints, descriptor, frames.

        Parameters
        ----------
        P : (nV, 3) float tensor
            Coarse positions.
        ops : nmr_lite.nmr.operators.LevelOperators
        chunk_size : int, optional
            New vertices per chunk (all at once when gradients are needed).

        Yields
        ------
        g : (m, 7, 3 k) float tensor
            Features of each new vertex (row 0, at its midpoint) and of its ring.
        X : (m, 6, D + e) float tensor
            The filter's input (eq. 5's; MeshCNN's features for ``"meshcnn"``;
            with the boundary flag last if the network has one).
        R, s : (m, 3, 3), (m,) float tensors
            Frames and scales (eqs. 2-4).
        spatial : (m, 6, 3) float tensor
            Eq. 7's input.
        used : (m, 6) bool tensor or None
            The half-flaps that exist (None: a closed mesh).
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
        """A level's sparse operators for positions ``P``; refuses an open mesh without ``boundary``.

        Parameters
        ----------
        level : nmr_lite.nmr.topology.Level or nmr_lite.nmr.operators.LevelOperators
            A bare ``Level`` is turned into its operators here (transposes only
            where gradients flow); training passes them built once per pair.
        P : (nV, 3) float tensor

        Returns
        -------
        nmr_lite.nmr.operators.LevelOperators

        Raises
        ------
        ValueError
            For a mesh with boundary, unless the network was built with ``boundary=True``.

        Examples
        --------
        >>> F = np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]])
        >>> level = next(iter_subdivision_levels(F, 1))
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
        """Every new vertex's midpoint and its offset by eq. 10, ``s R^T r``.

        Parameters
        ----------
        P : (nV, 3) float tensor
            Coarse positions.
        ops : nmr_lite.nmr.operators.LevelOperators
        chunk_size : int, optional
            New vertices per network call (bounds memory when no gradient is needed).
        residual : callable, optional
            ``residual(X, spatial, used) -> (n, 3)`` in place of :meth:`filter`:
            the hook through which a layer above the network changes the residual.

        Returns
        -------
        midpoints, offsets : (nE, 3) float tensors
            Empty for a level that splits no edge.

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
        """One level: subdivide ``P`` with ``level``'s topology and move the new vertices (eq. 10).

        Positions may be float64 while the network is float32: the geometry
        (descriptor, frames, eq. 10) is then computed in float64, and only the
        MLPs run in float32 (:func:`nmr_lite.refine` does this).

        Parameters
        ----------
        P : (nV, 3) float tensor
            Coarse positions.
        coarse_faces : (nF, 3) int array
            Unused: NMR reads the coarse mesh through ``level``.
        level : nmr_lite.nmr.topology.Level or nmr_lite.nmr.operators.LevelOperators
        chunk_size : int, optional
            New vertices per network call.

        Returns
        -------
        (nV + nE, 3) float tensor
            Old vertices unchanged, new vertex ``nV + e`` at its midpoint plus its offset.

        Raises
        ------
        ValueError
            For a mesh with boundary, unless the network was built with ``boundary=True``.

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
    """Number of trainable parameters of a module.

    25,827 for the paper's NMR (Table 1).

    Parameters
    ----------
    model : torch.nn.Module

    Returns
    -------
    int

    Examples
    --------
    >>> count_parameters(nn.Linear(3, 2)), count_parameters(NMR(aggregation="average"))
    (8, 13155)
    """
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
