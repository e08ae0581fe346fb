"""A refinement level's linear maps (midpoint subdivision, eq. 1's Laplacian, the one-ring gather) as sparse tensors.

Why products with stored transposes: ``docs/reference.md``, "What a training step costs".
"""

import warnings
from typing import NamedTuple

import numpy as np
import scipy.sparse
import torch

from nmr_lite.nmr.connectivity import laplacian_neighbours
from nmr_lite.nmr.topology import Level, subdivision_operator


def _torch_csr(M, dtype, device):
    M = scipy.sparse.csr_matrix(M)
    M.sort_indices()
    with warnings.catch_warnings():  # torch calls its CSR support "beta"; products with a dense tensor are stable
        warnings.filterwarnings("ignore", "Sparse CSR tensor support is in beta")
        return torch.sparse_csr_tensor(torch.as_tensor(M.indptr, dtype=torch.int64),
                                       torch.as_tensor(M.indices, dtype=torch.int64),
                                       torch.as_tensor(M.data, dtype=dtype), M.shape, device=device,
                                       check_invariants=False)  # scipy made them canonical


class _Product(torch.autograd.Function):
    """``A @ x`` for a sparse ``A``; the gradient with respect to ``x`` is ``A^T @ grad``, with ``A^T`` stored."""

    @staticmethod
    def forward(ctx, x, A, AT):
        ctx.AT = AT
        return A @ x

    @staticmethod
    def backward(ctx, grad):
        return ctx.AT @ grad, None, None


class SparseMatrix(NamedTuple):
    """A sparse matrix ``A`` and its transpose ``AT`` (CSR tensors); ``A @ x`` for a dense (n, k) tensor ``x``.

    The product keeps ``x``'s dtype, also under ``torch.autocast``. Raises RuntimeError if ``x`` needs a
    gradient and ``AT`` is None (built with ``gradients=False``).

    Examples
    --------
    >>> M = sparse_matrix([[0.5, 0.5, 0.0], [0.0, 0.0, 1.0]])
    >>> x = torch.tensor([[1.0], [3.0], [5.0]], requires_grad=True)
    >>> y = M @ x
    >>> y.tolist(), M.shape
    ([[2.0], [5.0]], (2, 3))
    >>> y.sum().backward(); x.grad.flatten().tolist()  # M^T @ 1
    [0.5, 0.5, 1.0]
    """

    A: torch.Tensor
    AT: torch.Tensor | None

    @property
    def shape(self):
        return tuple(self.A.shape)

    def __matmul__(self, x):
        with torch.autocast(x.device.type, enabled=False):  # sparse products stay in x's dtype under mixed precision
            if self.AT is None:
                if x.requires_grad:
                    raise RuntimeError("this sparse matrix was built without its transpose (gradients=False)")
                return self.A @ x
            return _Product.apply(x, self.A, self.AT)


def sparse_matrix(M, dtype=torch.float32, device="cpu", gradients=True):
    """A :class:`SparseMatrix` of ``dtype`` on ``device`` from anything ``scipy.sparse.csr_matrix`` takes.

    ``gradients``: also store the transpose, for the backward pass.

    Examples
    --------
    >>> sparse_matrix(np.eye(2), torch.float64).A.to_dense().tolist()
    [[1.0, 0.0], [0.0, 1.0]]
    """
    M = scipy.sparse.csr_matrix(M)
    return SparseMatrix(_torch_csr(M, dtype, device), _torch_csr(M.T, dtype, device) if gradients else None)


def laplacian_operator(F, n_vertices):
    """Eq. 1's uniform Laplacian ``L = I - D^-1 A`` over :func:`nmr_lite.nmr.connectivity.laplacian_neighbours`.

    Takes ``F`` (nF, 3) int and ``n_vertices``; returns an (nV, nV) float64 ``scipy.sparse.csr_matrix``.

    Examples
    --------
    >>> laplacian_operator([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]], 4).toarray()[0].round(3).tolist()
    [1.0, -0.333, -0.333, -0.333]
    """
    src, dst, degree = laplacian_neighbours(F, n_vertices)
    A = scipy.sparse.csr_matrix((1.0 / degree.astype(np.float64)[src], (src, dst)), shape=(n_vertices, n_vertices))
    return (scipy.sparse.identity(n_vertices, format="csr") - A).tocsr()


class LevelOperators(NamedTuple):
    """One refinement level as tensors: the :class:`nmr_lite.nmr.topology.Level` and its sparse maps.

    Attributes
    ----------
    level : Level
    subdivide : SparseMatrix
        ``S``, (nV + nE, nV): ``P1 = S @ P``.
    laplacian : SparseMatrix
        ``L``, (nV + nE, nV + nE): eq. 1 on the subdivided mesh.
    ring : (nE, 7) int64 tensor
        New vertex ``nV + e``, then its one-ring in ring order; an empty slot repeats the centre.
    gather : SparseMatrix or None
        ``ring`` as a 0/1 (7 nE, nV + nE) matrix, ``(gather @ f)[7 e + t] = f[ring[e, t]]``; None without gradients.
    used : (nE, 6) bool tensor or None
        Which ring slots hold a neighbour; None on a closed mesh.

    Examples
    --------
    >>> from nmr_lite.nmr.topology import subdivision_levels
    >>> ops = level_operators(subdivision_levels([[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]], 1)[0])
    >>> ops.subdivide.shape, ops.laplacian.shape, tuple(ops.ring.shape), ops.gather.shape, len(ops.faces)
    ((10, 4), (10, 10), (6, 7), (42, 10), 16)
    """

    level: Level
    subdivide: SparseMatrix
    laplacian: SparseMatrix
    ring: torch.Tensor
    gather: SparseMatrix
    used: torch.Tensor | None = None

    @property
    def faces(self):
        return self.level.faces


def level_operators(level, dtype=torch.float32, device="cpu", gradients=True):
    """The :class:`LevelOperators` of a :class:`nmr_lite.nmr.topology.Level`, for positions of ``dtype`` on ``device``.

    ``gradients``: build what the backward pass needs (the transposes and ``gather``).

    Examples
    --------
    >>> from nmr_lite.nmr.topology import midpoint_subdivide, subdivision_levels
    >>> V, F = np.eye(4)[:, :3], [[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]]
    >>> ops = level_operators(subdivision_levels(F, 1)[0], torch.float64)
    >>> bool(torch.equal(ops.subdivide @ torch.as_tensor(V), torch.as_tensor(midpoint_subdivide(V, F)[0])))
    True
    """
    n_fine = level.n_coarse + len(level.edges)
    ring = np.concatenate([level.flaps[:, :1, 0], level.flaps[:, :, 1]], axis=1)  # (nE, 7)
    used = ring[:, 1:] >= 0
    ring[:, 1:] = np.where(used, ring[:, 1:], ring[:, :1])
    gather = None
    if gradients:
        gather = sparse_matrix(scipy.sparse.csr_matrix((np.ones(ring.size), (np.arange(ring.size), ring.ravel())),
                                                       shape=(ring.size, n_fine)), dtype, device)
    return LevelOperators(level,
                          sparse_matrix(subdivision_operator(level.edges, level.n_coarse), dtype, device, gradients),
                          sparse_matrix(laplacian_operator(level.faces, n_fine), dtype, device, gradients),
                          torch.as_tensor(ring, device=device), gather,
                          None if used.all() else torch.as_tensor(used, device=device))


def join_levels(meshes):
    """Join several meshes and their levels into one disjoint union, by index offsetting alone.

    Parameters
    ----------
    meshes : list of (n_vertices, F, levels)
        Each mesh's vertex count, faces and ``subdivision_levels(F, L)``, one ``L`` for all.

    Returns
    -------
    F : (sum nF, 3) int64 array
        The union's coarse faces.
    levels : list of Level
        :func:`nmr_lite.nmr.topology.subdivision_levels` of ``F`` (faces possibly in another order).
    maps : list of int64 arrays
        ``maps[k]``: mesh ``k``'s vertex indices at the finest level -> union indices (first ``n_l`` for level ``l``).

    Examples
    --------
    >>> from nmr_lite.nmr.topology import subdivision_levels
    >>> tet = [[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]]
    >>> F, levels, maps = join_levels([(4, tet, subdivision_levels(tet, 1))] * 2)
    >>> len(F), len(levels[0].edges), maps[1][:4].tolist()
    (8, 12, [4, 5, 6, 7])
    """
    starts = np.cumsum([0] + [n for n, _, _ in meshes])
    maps = [np.arange(a, a + n) for a, (n, _, _) in zip(starts, meshes)]  # local -> union index
    F = np.concatenate([m[np.asarray(f)] for m, (_, f, _) in zip(maps, meshes)])
    n, out = int(starts[-1]), []
    for l in range(len(meshes[0][2])):
        levels = [lv[l] for _, _, lv in meshes]
        edges = np.concatenate([m[lv.edges] for m, lv in zip(maps, levels)])  # a < b kept: maps are increasing
        order = np.lexsort((edges[:, 1], edges[:, 0]))  # lexicographic, as edge_topology sorts them
        rank = np.empty_like(order)
        rank[order] = np.arange(len(order))
        first = np.cumsum([0] + [len(lv.edges) for lv in levels])
        maps = [np.concatenate([m, n + rank[a:b]]) for m, a, b in zip(maps, first, first[1:])]
        faces = np.concatenate([m[lv.faces] for m, lv in zip(maps, levels)])
        flaps = np.concatenate([np.where(lv.flaps < 0, -1, m[lv.flaps]) for m, lv in zip(maps, levels)])[order]
        out.append(Level(edges[order], faces, flaps, n))
        n += len(edges)
    return F, out, maps
