"""The checks of the exercises of the mesh lessons: the topology update and the intrinsic descriptor.

Each is an :func:`nmr_lite.lessons.exercises.exercise`, compared with :mod:`nmr_lite.nmr.connectivity`,
:mod:`nmr_lite.nmr.topology` and :mod:`nmr_lite.nmr.descriptor`.
"""

import numpy as np
import torch

from nmr_lite.nmr.connectivity import edge_topology, one_ring_explicit, opposite_vertex_dict
from nmr_lite.nmr.descriptor import TIE_TOLERANCE, intrinsic_descriptor, local_frames, uniform_laplacian
from nmr_lite.lessons.exercises import compare, exercise, expect
from nmr_lite.mesh.checks import boundary_loops
from nmr_lite.nmr.topology import midpoint_subdivide


# --- notebook 01: the topology update ----------------------------------------------------------------


def _valences(F):
    """The number of neighbours of every vertex: how often it is an end of an edge."""
    return np.bincount(edge_topology(F)[0].ravel())


@exercise(1)
def check_valences(valence_from_faces, meshes):
    """The topology lesson's exercise 1: ``valence_from_faces(F)`` on ``meshes`` (name -> (V, F, genus)).

    Examples
    --------
    >>> tetrahedron = {"tetrahedron": (np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]]), 0)}
    >>> check_valences(lambda F: np.full(4, 3), tetrahedron)
    exercise 1: correct
    >>> check_valences(lambda F: np.bincount(F.ravel()) - 1, tetrahedron)
    Traceback (most recent call last):
    nmr_lite.lessons.exercises.ExerciseError: exercise 1, tetrahedron, vertex 0: expected 3, got 2 (4 of 4 differ)
    >>> def valence_from_faces(F):
    ...     raise NotImplementedError("exercise 1: your code here")
    >>> check_valences(valence_from_faces, tetrahedron)
    exercise 1: not attempted yet (`valence_from_faces` is still the stub)
    """
    for name, (V, F, _) in meshes.items():
        mine = valence_from_faces(F)
        compare(name, _valences(F), mine, ("vertex",))


@exercise(2)
def check_edge_counts(edge_count, counts_after, meshes):
    """The topology lesson's exercise 2: Euler's formula, and the counts after 1 and 2 midpoint steps.

    Examples
    --------
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> check_edge_counts(lambda n_vertices, n_faces, genus: n_faces, None, {"tetrahedron": (V, F, 0)})
    Traceback (most recent call last):
    nmr_lite.lessons.exercises.ExerciseError: exercise 2, tetrahedron: edge_count(4, 4, 0): expected 6, got 4
    """
    for name, (V, F, genus) in meshes.items():
        mine = edge_count(len(V), len(F), genus)
        expect(f"{name}: edge_count({len(V)}, {len(F)}, {genus})", len(edge_topology(F)[0]), mine)
        V_l, F_l = V, F
        for levels in (1, 2):
            mine = tuple(int(c) for c in counts_after(len(V), len(F), genus, levels))
            V_l, F_l, _ = midpoint_subdivide(V_l, F_l)
            expect(f"{name}: counts_after({len(V)}, {len(F)}, {genus}, {levels})",
                    (len(V_l), len(edge_topology(F_l)[0]), len(F_l)), mine)


@exercise(3)
def check_one_ring(one_ring, meshes):
    """The topology lesson's exercise 3: ``one_ring(F, v)`` against ``one_ring_explicit``, ~40 vertices a mesh.

    Examples
    --------
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> check_one_ring(lambda F, v: [u for u in range(4) if u != v], {"tetrahedron": (V, F, 0)})
    Traceback (most recent call last):
    nmr_lite.lessons.exercises.ExerciseError: exercise 3, tetrahedron, vertex 1: the ring counter-clockwise from 0: expected [0, 3, 2], got [0, 2, 3]
    """
    for name, (V, F, _) in meshes.items():
        opposite, E = opposite_vertex_dict(F), edge_topology(F)[0]
        for v in range(0, len(V), max(1, len(V) // 40)):
            ring = [int(x) for x in one_ring(F, v)]
            neighbours = sorted(E[(E == v).any(axis=1)].sum(axis=1) - v)
            expect(f"{name}, vertex {v}: the neighbours (sorted)", neighbours, sorted(ring))
            expect(f"{name}, vertex {v}: the ring counter-clockwise from {ring[0]}",
                    one_ring_explicit(opposite, v, ring[0]), ring)


@exercise(4)
def check_boundary_counts(boundary_edge_count, new_vertex_valences, closed, open_meshes):
    """The topology lesson's exercise 4: boundary edges by counting, and the valences of the new vertices.

    Examples
    --------
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> check_boundary_counts(lambda n_edges, n_faces: 2 * n_edges - 3 * n_faces, lambda F: np.full(6, 6),
    ...                       {"tetrahedron": (V, F, 0)}, {"tetrahedron, one face off": (V, F[1:])})
    Traceback (most recent call last):
    nmr_lite.lessons.exercises.ExerciseError: exercise 4, tetrahedron, one face off: new_vertex_valences, edge 0: expected 4, got 6 (3 of 6 differ)
    """
    meshes = {**{name: (V, F) for name, (V, F, _) in closed.items()}, **open_meshes}
    for name, (V, F) in meshes.items():
        E, _ = edge_topology(F)
        mine = int(boundary_edge_count(len(E), len(F)))
        expect(f"{name}: boundary_edge_count({len(E)}, {len(F)})", sum(len(loop) for loop in boundary_loops(F)), mine)
        mine = new_vertex_valences(F)
        after = _valences(midpoint_subdivide(V, F)[1])[len(V):]  # the neighbours of new vertex nV + e
        compare(f"{name}: new_vertex_valences", after, mine, ("edge",))


# --- notebook 02: the intrinsic descriptor -----------------------------------------------------------


@exercise(1)
def check_laplacian_at(laplacian_at, V, F):
    """The descriptor lesson's exercise 1: ``laplacian_at(V, F, v)`` against ``uniform_laplacian``, every 40th vertex.

    Examples
    --------
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> check_laplacian_at(lambda V, F, v: V[v] - V.mean(axis=0), V, F)
    Traceback (most recent call last):
    nmr_lite.lessons.exercises.ExerciseError: exercise 1, vertex 0: expected [ 1. , -0.333333, -0.333333], got [ 0.75, -0.25, -0.25]
    """
    for v in [*range(0, len(V), 40), len(V) - 1]:
        mine = np.asarray(laplacian_at(V, F, v), dtype=float)
        compare(f"vertex {v}", uniform_laplacian(torch.as_tensor(V), F).numpy()[v], mine, (), atol=1e-12)


@exercise(2)
def check_descriptor_without_scale(descriptor_without_scale, P, F, flaps, tie, a=3.7):
    """The descriptor lesson's exercise 2: the descriptor times ``s``, and how it moves when the mesh is scaled.

    Examples
    --------
    >>> def descriptor_without_scale(P, F, flaps):
    ...     raise NotImplementedError("exercise 2: your code here")
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> check_descriptor_without_scale(descriptor_without_scale, torch.as_tensor(V), F, None, None)
    exercise 2: not attempted yet (`descriptor_without_scale` is still the stub)
    """
    mine = torch.as_tensor(descriptor_without_scale(P, F, flaps))
    X, _, s = intrinsic_descriptor(P, F, flaps)
    compare("divided by s", X, mine / s[:, None, None], ("new vertex", "half-flap"), atol=1e-12)
    moved = torch.as_tensor(descriptor_without_scale(a * P, F, flaps))
    change = (moved - mine)[~tie].abs().amax(dim=(1, 2))
    print(f"scaling the mesh by {a} moves your features by up to {change.max():.3f} "
          f"(section 4 asserts < 1e-5: `assert change[~tie].max() < 1e-5` fails)")
    compare(f"the mesh scaled by {a}", a * mine[~tie], moved[~tie], ("untied new vertex", "half-flap"), atol=1e-12)


@exercise(3)
def check_frame_of_half_edge(frame_of_half_edge, V, flaps, tie):
    """The descriptor lesson's exercise 3: the frame of the longest half-edge, and of the other half at a tie.

    Examples
    --------
    >>> from nmr_lite.nmr.topology import subdivision_levels
    >>> V, F = np.eye(4, 3), np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])  # a tetrahedron
    >>> flaps = subdivision_levels(F, 1)[0].flaps
    >>> check_frame_of_half_edge(lambda V, six, t: (np.eye(3), 1.0), midpoint_subdivide(V, F)[0], flaps, None)
    ... # doctest: +ELLIPSIS
    Traceback (most recent call last):
    nmr_lite.lessons.exercises.ExerciseError: exercise 3, new vertex 0, R of half-flap 0: expected [[ 0.707107, ...]], got [[1., 0., 0.], [0., 1., 0.], [0., 0., 1.]]
    """
    P = torch.as_tensor(V)
    R, s = local_frames(P, flaps)
    lengths = torch.linalg.vector_norm(P[flaps[:, :, 1]] - P[flaps[:, :, 0]], dim=-1)
    longest = (lengths >= lengths.max(dim=1, keepdim=True).values * (1 - TIE_TOLERANCE)).int().argmax(dim=1)
    for m in range(len(flaps)):
        R_m, s_m = frame_of_half_edge(V, flaps[m], int(longest[m]))
        compare(f"new vertex {m}, R of half-flap {int(longest[m])}", R[m], R_m, (), atol=1e-12)
        compare(f"new vertex {m}, s of half-flap {int(longest[m])}", s[m], s_m, (), rtol=1e-9)
    tied = torch.nonzero(tie).ravel().tolist()
    for m in tied:
        other = {0: 3, 3: 0}[int(longest[m])]
        R_other, _ = frame_of_half_edge(V, flaps[m], other)
        compare(f"tied new vertex {m}, R of half-flap {other} (the half-turn)",
                 np.diag([-1.0, -1.0, 1.0]) @ R[m].numpy(), R_other, (), atol=1e-9)
    print(f"{len(tied)} tied vertices: the frame of the other half of the split edge is the half-turn of R")
