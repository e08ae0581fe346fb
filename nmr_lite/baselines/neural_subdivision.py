"""Neural subdivision (Liu, Kim, Chaudhuri, Aigerman, Jacobson, SIGGRAPH 2020), the baseline NMR compares with.

Every vertex carries a feature vector ``h = (position, latent)`` of width D.
One refinement level is two half-flap MLPs on the coarse mesh (Liu et al. Sec. 5):

* **vertex step**: every half-flap ``(i, j, k, l)`` of the coarse mesh is put
  in its own local frame (x along ``i -> j``, z the normalised sum of the two
  faces' unit normals), an MLP maps it to ``(displacement, latent)``, the displacement is
  rotated back to world coordinates, and the outputs of a vertex's outgoing
  half-flaps are averaged onto it: old vertices move and get new latents;
* **edge step**: the same on the moved mesh with a second MLP, averaged over
  the two half-flaps of each edge and added to the edge's midpoint: the new
  vertex ``nV + e`` of :func:`nmr_lite.nmr.topology.midpoint_faces`' topology.

Before the first level an **initialization step** (a third MLP, same scheme)
turns the input features ``(p, l1)`` into the first ``h`` and moves the input
vertices. Positions are translated to ``v_i`` and rotated into the frame but
*not* divided by any length: the network is rigid-motion equivariant and not
scale equivariant, which is NMR's point against it (paper Sec. 3).

What this module implements, exactly (NMR paper Sec. 5.1.3; ``docs/reference.md``, "Neural subdivision as
implemented here"):

* input features ``(p, l1)``: ``l1 = p_i - mean_{j in N(i)} p_j``, the uniform
  Laplacian of :func:`nmr_lite.nmr.descriptor.uniform_laplacian`. This *is* Liu et
  al.'s "differential coordinate" input (their code averages ``v_i - v_j``
  over the outgoing half-edges), computed on the input mesh and, as theirs,
  rotated into each half-flap's frame in the initialization step only;
* MLPs ``21 - H - H - D`` (initialization) and ``(4D - 3) - H - H - D``
  (vertex, edge), ReLU, with NMR's ``H = 64`` (Liu et al. used 32) and Liu et
  al.'s latent width ``D = 32``, of which the first three are the displacement;
* average pooling onto vertices and edges, as Liu et al.; trained with L2.

This is the method as Liu et al. publish it; the project's flat-half-flap
rule sits in the rules layer (:mod:`nmr_lite.rules.flat_half_flaps`).

Departures from Liu et al.: this package's vertex and face numbering (the
same 1-to-4 split as their Loop topology, numbered differently); the level-0 output of the initialization step is not returned, so a
loss over :meth:`NeuralSubdivision.forward`'s levels 1..L (NMR's eq. 11
pipeline) supervises it only through later levels. Its per-level state (the
base class :class:`nmr_lite.nmr.model.RefinementNetwork`) is ``h``, not positions
alone: a level needs the latent features of the previous one.
"""

import torch
from torch import nn

from nmr_lite.nmr.connectivity import edge_topology, half_flaps
from nmr_lite.nmr.descriptor import local_frames, vertex_features
from nmr_lite.nmr.model import MLP, RefinementNetwork


def rigid_half_flap_input(h, flaps, rotate_features=False):
    """Half-flap features in the half-flap's own frame, translated and rotated, not scaled.

    :meth:`NeuralSubdivision.half_flap_step` calls it. Unlike NMR's
    (:func:`nmr_lite.nmr.descriptor.half_flap_input`), these features keep the
    mesh's scale.

    Parameters
    ----------
    h : (nV, D) float tensor
        Per vertex: position (columns 0-2), then features.
    flaps : (m, 4) long tensor
        Half-flaps ``(i, j, k, l)``.
    rotate_features : bool
        Also rotate columns 3-5 into the frame (for vector features such as
        ``l1``; D must be 6). Latent features are left as they are.

    Returns
    -------
    X : (m, 4 D - 3) float tensor
        The four vertices' features concatenated, without ``v_i``'s position (always 0).
    R : (m, 3, 3) float tensor
        Rows are the frame's x, y, z axes: x along ``i -> j``.

    Examples
    --------
    >>> from nmr_lite.nmr.connectivity import half_flaps
    >>> h = torch.tensor([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> flaps = torch.as_tensor(half_flaps([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]))  # (12, 4)
    >>> X, R = rigid_half_flap_input(h, flaps)
    >>> tuple(X.shape), X[0, :3].tolist()  # v_j of half-edge 0 -> 2, one unit along x
    ((12, 9), [1.0, 0.0, 0.0])
    >>> bool(torch.allclose(rigid_half_flap_input(2 * h, flaps)[0], 2 * X))  # twice the mesh, twice the input
    True
    """
    R, _ = local_frames(h[:, :3], flaps[:, None])  # one half-flap: its own edge is the "longest"; length unused
    g = h[flaps]  # (m, 4, D)
    p = torch.einsum("mab,mvb->mva", R, g[..., :3] - g[:, :1, :3])
    rest = torch.einsum("mab,mvb->mva", R, g[..., 3:]) if rotate_features else g[..., 3:]
    return torch.cat([p, rest], dim=2).reshape(len(flaps), -1)[:, 3:], R


def mean_pool(values, index, n):
    """Average the rows of ``values`` (m, D) that share ``index`` (m,) into ``n`` rows.

    Every row of the result needs at least one row of ``values`` (an empty one
    is 0 / 0, NaN). :class:`NeuralSubdivision`'s steps call it.

    Returns
    -------
    (n, D) float tensor

    Examples
    --------
    >>> mean_pool(torch.tensor([[1.0], [3.0], [5.0]]), torch.tensor([0, 0, 1]), 2).tolist()
    [[2.0], [5.0]]
    """
    total = torch.zeros(n, values.shape[1], dtype=values.dtype, device=values.device).index_add_(0, index, values)
    count = torch.bincount(index, minlength=n).to(values.dtype)
    return total / count[:, None]


class NeuralSubdivision(RefinementNetwork):
    """Liu et al.'s subdivision network with the interface of :class:`nmr_lite.nmr.model.NMR`.

    The shipped ``ns-fish`` is one, trained on the fish's pairs as the
    baseline beside NMR.

    Parameters
    ----------
    hidden : int
        Hidden width H of the three MLPs (64, as NMR trains it; Liu et al. 32).
    latent : int
        Width D of the per-vertex feature: 3 position + D - 3 latent (32).

    Examples
    --------
    >>> V = torch.tensor([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]
    >>> [tuple(P.shape) for P in NeuralSubdivision()(V, F, levels=2)]  # positions of levels 1 and 2
    [(10, 3), (34, 3)]
    """

    def __init__(self, hidden=64, latent=32):
        super().__init__()
        self.config = dict(hidden=hidden, latent=latent)
        self.initialization = MLP((4 * 6 - 3, hidden, hidden, latent), nn.ReLU())
        self.vertex_step = MLP((4 * latent - 3, hidden, hidden, latent), nn.ReLU())
        self.edge_step = MLP((4 * latent - 3, hidden, hidden, latent), nn.ReLU())
        for layer in self.modules():
            if isinstance(layer, nn.Linear):
                nn.init.xavier_normal_(layer.weight)  # as Liu et al. initialise; biases keep PyTorch's default

    def half_flap_step(self, mlp, h, flaps, rotate_features=False, chunk_size=None, hook=None):
        """Run ``mlp`` on every half-flap; return ``(displacement in world coordinates, latent)``.

        Parameters
        ----------
        mlp : MLP
        h : (nV, D) float tensor
        flaps : (m, 4) long tensor
        rotate_features : bool
            See :func:`rigid_half_flap_input`.
        chunk_size : int, optional
            Half-flaps per MLP call (bounds memory when no gradient is needed).
        hook : callable, optional
            ``hook(mlp, X, y, D, rotate_features) -> y``, called on every chunk's
            inputs ``X`` and outputs ``y``: the way a layer above the network
            reads or changes what the MLP gives.

        Returns
        -------
        (m, D_out) float tensor
        """
        step = chunk_size or len(flaps)
        D = h.shape[1]
        out = []
        for start in range(0, len(flaps), step):
            X, R = rigid_half_flap_input(h, flaps[start:start + step], rotate_features)
            y = mlp(X.to(mlp.layer_in.weight.dtype)).to(X.dtype)  # float64 geometry, float32 weights
            if hook is not None:
                y = hook(mlp, X, y, D, rotate_features)
            out.append(torch.cat([torch.einsum("mab,ma->mb", R, y[:, :3]), y[:, 3:]], dim=1))  # frame -> world
        return torch.cat(out)

    def initial_state(self, V, F, chunk_size=None, hook=None):
        """Initialization step: input features ``(p, l1)`` to the first ``h``, input vertices moved.

        Parameters
        ----------
        V : (nV, 3) float tensor
        F : (nF, 3) int array
        chunk_size : int, optional
            Half-flaps per MLP call.
        hook : callable, optional
            As :meth:`half_flap_step`.

        Returns
        -------
        (nV, D) float tensor
            Moved positions, then latent features.
        """
        flaps = torch.as_tensor(half_flaps(F), device=V.device)
        f = vertex_features(V, F, "p+l1")
        y = mean_pool(self.half_flap_step(self.initialization, f, flaps, True, chunk_size, hook), flaps[:, 0], len(V))
        return torch.cat([V + y[:, :3], y[:, 3:]], dim=1)

    def refine_level(self, h, F, level=None, chunk_size=None, hook=None):
        """One level: vertex step on the coarse mesh, then edge step for the new vertices.

        Parameters
        ----------
        h : (nV, D) float tensor
            Features of the coarse mesh (from :meth:`initial_state` or the previous level).
        F : (nF, 3) int array
            Coarse faces.
        level : nmr_lite.nmr.topology.Level, optional
            Unused: the edges are recomputed from ``F`` (the same as ``level.edges``).
        chunk_size : int, optional
            Half-flaps per MLP call.
        hook : callable, optional
            As :meth:`half_flap_step`.

        Returns
        -------
        (nV + nE, D) float tensor
            Features of the midpoint-subdivided mesh: old vertices first, then
            new vertex ``nV + e`` of edge ``e`` of :func:`nmr_lite.nmr.connectivity.edge_topology`.
        """
        E, FE = edge_topology(F)
        flaps = torch.as_tensor(half_flaps(F), device=h.device)  # half-edge 3 f + c lies on edge FE[f, c]
        edge_of = torch.as_tensor(FE.ravel(), device=h.device)
        n = len(h)
        # vertex step: average the outgoing half-flaps onto each old vertex
        y = mean_pool(self.half_flap_step(self.vertex_step, h, flaps, chunk_size=chunk_size, hook=hook), flaps[:, 0], n)
        h = torch.cat([h[:, :3] + y[:, :3], y[:, 3:]], dim=1)
        # edge step, on the moved mesh: average the two half-flaps of each edge onto its midpoint
        y = mean_pool(self.half_flap_step(self.edge_step, h, flaps, chunk_size=chunk_size, hook=hook), edge_of, len(E))
        E = torch.as_tensor(E, device=h.device)
        midpoints = (h[E[:, 0], :3] + h[E[:, 1], :3]) * 0.5
        return torch.cat([h, torch.cat([midpoints + y[:, :3], y[:, 3:]], dim=1)])

    def positions(self, state):
        """Columns 0-2 of the per-vertex features ``h``."""
        return state[:, :3]
