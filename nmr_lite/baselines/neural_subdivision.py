"""Neural subdivision (Liu, Kim, Chaudhuri, Aigerman, Jacobson, SIGGRAPH 2020), the baseline NMR compares with.

Per-vertex features ``h = (position, latent)``; an initialization step, then per level a vertex step and an edge
step, each a half-flap MLP averaged onto vertices or edges, with half-flaps rotated into their own frame but not
scaled (``docs/reference.md``, "Neural subdivision as implemented here"). Its rule lives in
:mod:`nmr_lite.rules.flat_half_flaps`.
"""

import torch
from torch import nn

from nmr_lite.nmr.connectivity import edge_topology, half_flaps
from nmr_lite.nmr.descriptor import local_frames, vertex_features
from nmr_lite.nmr.model import MLP, RefinementNetwork


def rigid_half_flap_input(h, flaps, rotate_features=False):
    """Half-flaps ``flaps`` ((m, 4) long, ``(i, j, k, l)``) of features ``h`` ((nV, D) float) in their own frames.

    Translated to ``v_i`` and rotated, not scaled (unlike :func:`nmr_lite.nmr.descriptor.half_flap_input`);
    ``rotate_features`` rotates columns 3-5 too (a vector feature such as ``l1``: D = 6), never latents.

    Returns
    -------
    X : (m, 4 D - 3) float tensor
        The four vertices' features concatenated, without ``v_i``'s position (always 0).
    R : (m, 3, 3) float tensor
        Rows: the frame's x (along ``i -> j``), y and z axes.

    Examples
    --------
    >>> h = torch.tensor([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> flaps = torch.as_tensor(half_flaps([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]))  # (12, 4)
    >>> X, R = rigid_half_flap_input(h, flaps)  # below: v_j of 0 -> 2 one unit along x; twice the mesh, twice X
    >>> tuple(X.shape), X[0, :3].tolist(), bool(torch.allclose(rigid_half_flap_input(2 * h, flaps)[0], 2 * X))
    ((12, 9), [1.0, 0.0, 0.0], True)
    """
    R, _ = local_frames(h[:, :3], flaps[:, None])  # one half-flap: its own edge is the "longest"; length unused
    g = h[flaps]  # (m, 4, D)
    p = torch.einsum("mab,mvb->mva", R, g[..., :3] - g[:, :1, :3])
    rest = torch.einsum("mab,mvb->mva", R, g[..., 3:]) if rotate_features else g[..., 3:]
    return torch.cat([p, rest], dim=2).reshape(len(flaps), -1)[:, 3:], R


def mean_pool(values, index, n):
    """The (n, D) means of the rows of ``values`` ((m, D) float) that share ``index`` ((m,) long); NaN for none.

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

    Parameters
    ----------
    hidden : int
        Hidden width H of the three MLPs (Liu et al.: 32).
    latent : int
        Width D of ``h``: 3 position + D - 3 latent.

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
        """``mlp`` on every half-flap ``flaps`` of ``h``: (m, D_out), the displacement rotated to world coordinates.

        ``rotate_features`` as :func:`rigid_half_flap_input`; ``chunk_size``: half-flaps per MLP call (bounds
        memory); ``hook(mlp, X, y, D, rotate_features) -> y`` on every chunk: how a layer above reads or changes it.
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
        """The initialization step: the first ``h`` ((nV, D): moved positions, latent) from ``(p, l1)`` of the input."""
        flaps = torch.as_tensor(half_flaps(F), device=V.device)
        f = vertex_features(V, F, "p+l1")
        y = mean_pool(self.half_flap_step(self.initialization, f, flaps, True, chunk_size, hook), flaps[:, 0], len(V))
        return torch.cat([V + y[:, :3], y[:, 3:]], dim=1)

    def refine_level(self, h, F, level=None, chunk_size=None, hook=None):
        """One level: ``h`` ((nV, D)) of coarse faces ``F`` to (nV + nE, D), new vertex ``nV + e`` on edge ``e``.

        The vertex step on the coarse mesh, then the edge step on the moved one; ``level`` is unused (the edges of
        :func:`nmr_lite.nmr.connectivity.edge_topology` of ``F``); ``chunk_size``, ``hook`` as :meth:`half_flap_step`.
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
        """Columns 0-2 of ``h``, the per-level state (not positions alone: a level needs the last one's latents)."""
        return state[:, :3]
