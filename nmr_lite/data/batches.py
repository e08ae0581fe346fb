"""Training pairs ready for the network: samples in their unit cube, and batches of several.

:func:`~nmr_lite.data.batches.load_samples` reads pairs and builds their levels' operators once;
:func:`~nmr_lite.data.batches.adaptive_sample` gives a sample red-green levels; :func:`~nmr_lite.data.batches.collate`
joins samples into one disjoint union, the network's batch.
"""

from typing import NamedTuple

import numpy as np
import torch

from nmr_lite.arguments import ArgumentError
from nmr_lite.adaptive.policy import dihedral_indicator
from nmr_lite.adaptive.red_green import red_green
from nmr_lite.nmr.connectivity import edge_rows
from nmr_lite.data.pairs import load_pair, pair_files
from nmr_lite.mesh.checks import MeshError, normalize_unit_cube
from nmr_lite.nmr.operators import join_levels, level_operators
from nmr_lite.nmr.topology import subdivision_levels

class Sample(NamedTuple):
    """One training pair ready for the network, in its coarse mesh's unit cube (``load_samples``).

    Attributes
    ----------
    name : str
    V, F : (nV0, 3) float32 tensor, (nF0, 3) int64 array
    gt : (nV_L, 3) float32 tensor
        Ground truth of level L (earlier levels are its first rows).
    topology : list of LevelOperators
        Its L levels and their sparse maps (:func:`~nmr_lite.nmr.operators.level_operators`), uniform or red-green.
    known : (nV_L,) bool tensor or None
        The vertices with a ground truth (None: all); the others get no weight in the loss.

    Examples
    --------
    >>> V, F = torch.eye(4, 3), np.array([[3, 1, 0], [3, 0, 2], [3, 2, 1], [0, 1, 2]])  # a tetrahedron
    >>> tet = Sample("tet", V, F, torch.zeros(10, 3), [level_operators(lv) for lv in subdivision_levels(F, 1)])
    >>> len(tet.gt) == len(tet.V) + len(tet.topology[0].level.edges)  # level 1: one new vertex per edge
    True
    """

    name: str
    V: torch.Tensor
    F: np.ndarray
    gt: torch.Tensor
    topology: list
    known: torch.Tensor = None


ADAPTIVE_MARKS = ("random", "curvature")
"""How :func:`~nmr_lite.data.batches.adaptive_sample` marks a level's faces: at random, or those of highest
:func:`~nmr_lite.adaptive.policy.dihedral_indicator` (on the ground truth), a fraction drawn per level."""


def adaptive_sample(sample, marks, seed):
    """A :class:`~nmr_lite.data.batches.Sample` refined adaptively: red-green levels, the uniform ones' ground truth.

    Level ``l`` marks a fraction ``U(0.2, 0.8)`` of its faces (``marks``: of ``ADAPTIVE_MARKS``; ``seed``: int) for
    :func:`~nmr_lite.adaptive.red_green.red_green`. A new vertex, an edge's midpoint in the uniform hierarchy, gets
    the uniform vertex's ground truth there; one on an edge no uniform level splits is unknown (``known``).
    Returns a Sample named ``"<name>~<marks><seed>"``; raises ValueError for unknown ``marks``.

    Examples
    --------
    >>> import trimesh; ico = trimesh.creation.icosphere(1)
    >>> V, F = torch.as_tensor(ico.vertices, dtype=torch.float32), ico.faces
    >>> levels = subdivision_levels(F, 2)
    >>> uniform = Sample("ico", V, F, torch.zeros(levels[1].n_coarse + len(levels[1].edges), 3),
    ...                  [level_operators(lv) for lv in levels])
    >>> a = adaptive_sample(uniform, "random", 0)
    >>> a.name, len(a.topology), len(a.gt) == len(a.known) == a.topology[-1].subdivide.shape[0] < len(uniform.gt)
    ('ico~random0', 2, True)
    """
    if marks not in ADAPTIVE_MARKS:
        raise ArgumentError(f"marks must be one of {ADAPTIVE_MARKS}, got {marks!r}")
    rng = np.random.default_rng(seed)
    device = sample.V.device
    uniform = [ops.level for ops in sample.topology]
    gt = sample.gt.cpu().numpy().astype(np.float64)
    ids = np.arange(len(sample.V))  # vertex of the adaptive mesh -> its uniform vertex (-1: none)
    P = gt[: len(ids)].copy()  # positions to mark by: the ground truth, midpoints where there is none
    F, green, topology = np.asarray(sample.F), None, []
    for _ in sample.topology:
        fraction = rng.uniform(0.2, 0.8)
        if marks == "random":
            marked = rng.random(len(F)) < fraction
        else:
            indicator = dihedral_indicator(P, F)
            marked = indicator >= np.quantile(indicator, 1 - fraction)
        level = red_green(F, marked, green)
        a, b = ids[level.edges].T
        new = np.full(len(a), -1, dtype=np.int64)  # the uniform vertex on each split edge, if any level made one
        for u in uniform:
            rows = edge_rows(u.edges, len(gt), a, b)
            hit = (a >= 0) & (b >= 0) & (rows >= 0)
            new[hit] = u.n_coarse + rows[hit]
        P = np.concatenate([P, np.where((new >= 0)[:, None], gt[np.maximum(new, 0)], P[level.edges].mean(axis=1))])
        ids = np.concatenate([ids, new])
        topology.append(level_operators(level, torch.float32, device))
        F, green = level.faces, level.green
    known = ids >= 0
    return Sample(f"{sample.name}~{marks}{seed}", sample.V, sample.F,
                  torch.as_tensor(np.where(known[:, None], gt[np.maximum(ids, 0)], 0.0), dtype=torch.float32, device=device),
                  topology, torch.as_tensor(known, device=device))


def load_samples(folder, levels, device="cpu", adaptive=0):
    """Read training pairs into their coarse meshes' unit cubes, with their levels' operators built on ``device``.

    Each pair is normalized as :func:`~nmr_lite.api.refine` normalizes its input (float64, stored float32). Returns a
    list of Sample in ``pair_files`` order, then the adaptive copies, pair by pair.

    Parameters
    ----------
    folder : str, Path, or list of them
        Folders and pair files (:func:`~nmr_lite.data.pairs.pair_files`).
    levels : int
        L; every pair must hold ground truth for at least that many levels.
    device : str or torch.device
    adaptive : int
        Adaptive copies of every pair (``adaptive_sample``), marks alternating through ``ADAPTIVE_MARKS``; copy
        ``k`` of pair ``i`` is seeded ``i * adaptive + k``.

    Raises
    ------
    MeshError
        For a folder without pairs, an invalid pair, or one with fewer levels.

    Examples
    --------
    >>> import tempfile, trimesh; from nmr_lite.data.pairs import make_training_set
    >>> ico, folder = trimesh.creation.icosphere(1), tempfile.mkdtemp()  # 80 faces, decimated to about 40
    >>> _ = make_training_set((ico.vertices, ico.faces), folder, n_pairs=1, n_faces=40, levels=1, progress=False)
    >>> [s] = load_samples(folder, 1)
    >>> s.name, s.V.dtype, len(s.topology), len(s.gt) == len(s.V) + len(s.topology[0].level.edges)
    ('mesh_000', torch.float32, 1, True)
    """
    samples = []
    for path in pair_files(folder):
        pair = load_pair(path)
        if pair.levels < levels:
            raise MeshError(f"{path}: ground truth for {pair.levels} levels, "
                            f"training asks for {levels}")
        V, offset, scale = normalize_unit_cube(pair.V)  # float64, as refine does, then float32
        gt = (pair.gt_level(levels) - offset) / scale
        topology = [level_operators(level, torch.float32, device) for level in subdivision_levels(pair.F, levels)]
        samples.append(Sample(pair.name, torch.as_tensor(V, dtype=torch.float32, device=device), pair.F,
                              torch.as_tensor(gt, dtype=torch.float32, device=device), topology))
    return samples + [adaptive_sample(s, ADAPTIVE_MARKS[k % len(ADAPTIVE_MARKS)], i * adaptive + k)
                      for i, s in enumerate(samples) for k in range(adaptive)]


class Batch(NamedTuple):
    """K meshes as one disjoint union, weighted so that every mesh counts once (``collate`` makes it).

    Attributes
    ----------
    V, F : (sum nV0, 3) float tensor, (sum nF0, 3) int64 array
    gt : (sum nV_L, 3) float tensor
        Ground truth in the union's vertex order.
    topology : list of LevelOperators
        The union's levels and sparse maps.
    weights : list of (sum nV_l,) float tensors
        ``1 / (K nV_l(k))`` for the vertices of mesh k: eq. 11's mean over the batch.
    size : int
        K.

    Examples
    --------
    >>> V, F = torch.eye(4, 3), np.array([[3, 1, 0], [3, 0, 2], [3, 2, 1], [0, 1, 2]])  # a tetrahedron
    >>> tet = Sample("tet", V, F, torch.zeros(10, 3), [level_operators(lv) for lv in subdivision_levels(F, 1)])
    >>> batch = collate([tet, tet])
    >>> batch.size, round(float(batch.weights[0][0]), 6)  # 1 / (K nV_1) with K = 2 meshes of 10 vertices
    (2, 0.05)
    """

    V: torch.Tensor
    F: np.ndarray
    gt: torch.Tensor
    topology: list
    weights: list
    size: int


def _mesh_weights(sample, n, K):
    """Eq. 11's weights of one mesh's first ``n`` vertices in a batch of ``K``: ``1 / (K n_known)`` where known."""
    device = sample.V.device
    if sample.known is None:
        return torch.full((n,), 1.0 / (K * n), device=device)
    known = sample.known[:n]
    return known.to(torch.float32) / (K * max(int(known.sum()), 1))


def collate(samples):
    """The :class:`~nmr_lite.data.batches.Batch` of ``samples`` (a list of Sample, one level count, one device).

    One sample is a batch as it is; several are joined by :func:`~nmr_lite.nmr.operators.join_levels`, maps anew.

    Examples
    --------
    >>> V, F = torch.eye(4, 3), np.array([[3, 1, 0], [3, 0, 2], [3, 2, 1], [0, 1, 2]])  # a tetrahedron
    >>> tet = Sample("tet", V, F, torch.zeros(10, 3), [level_operators(lv) for lv in subdivision_levels(F, 1)])
    >>> batch = collate([tet, tet])
    >>> tuple(batch.V.shape), batch.F.shape, tuple(batch.gt.shape), batch.size, round(float(batch.weights[0].sum()), 6)
    ((8, 3), (8, 3), (20, 3), 2, 1.0)
    """
    K, device = len(samples), samples[0].V.device
    if K == 1:
        s = samples[0]
        sizes = [ops.subdivide.shape[0] for ops in s.topology]  # vertices of every level
        return Batch(s.V, s.F, s.gt, s.topology, [_mesh_weights(s, n, 1) for n in sizes], 1)
    F, levels, maps = join_levels([(len(s.V), s.F, [lv.level for lv in s.topology]) for s in samples])
    weights = []
    for l, level in enumerate(levels):
        w = np.empty(level.n_coarse + len(level.edges), dtype=np.float32)
        for m, s in zip(maps, samples):
            n_l = s.topology[l].subdivide.shape[0]
            w[m[:n_l]] = _mesh_weights(s, n_l, K).cpu().numpy()
        weights.append(torch.as_tensor(w, device=device))
    gt = torch.empty((len(weights[-1]), 3), dtype=torch.float32, device=device)
    for m, s in zip(maps, samples):
        gt[torch.as_tensor(m, device=device)] = s.gt
    topology = [level_operators(level, torch.float32, device) for level in levels]
    return Batch(torch.cat([s.V for s in samples]), F, gt, topology, weights, K)
