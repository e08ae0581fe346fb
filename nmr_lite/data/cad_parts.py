"""Mechanical parts made by CSG (manifold3d, the ``[data]`` extra) and tessellated as CAD exporters do.

No vertex lies inside a flat face (each is triangulated from its outline), and every cylinder,
hole or cone is a prism of a fixed number of segments to a full circle: :data:`COARSE_SEGMENTS`
for the input to refine, :data:`FINE_SEGMENTS` for its ground truth (:func:`cad_pair`).
"""

import importlib

import numpy as np
import scipy.spatial

from nmr_lite.arguments import ArgumentError
from nmr_lite.mesh.checks import normalize_unit_cube, validate_mesh

COARSE_SEGMENTS = 14
"""Segments of a full circle in a coarse CAD input."""

FINE_SEGMENTS = 256
"""Segments of a full circle in a CAD ground truth."""


def _manifold():
    """The manifold3d module (the ``[data]`` extra), or an ImportError that says how to install it."""
    try:
        return importlib.import_module("manifold3d")
    except ImportError as exc:
        raise ImportError("making the CAD parts needs manifold3d: pip install 'nmr_lite[data]'") from exc


def arc_segments(segments, angle):
    """How many segments an arc of ``angle`` radians gets when a full circle has ``segments``: at least 1.

    Examples
    --------
    >>> arc_segments(14, np.pi / 2), arc_segments(256, np.pi / 2), arc_segments(14, 0.1)
    (4, 64, 1)
    """
    return max(1, int(np.ceil(segments * angle / (2 * np.pi) - 1e-9)))


def _cylinder(radius, height, segments, at=(0.0, 0.0, 0.0), axis=2, top=None):
    """A cylinder (a cone frustum if ``top`` is a radius) of ``segments``, from ``at`` along axis 0, 1 or 2."""
    solid = _manifold().Manifold.cylinder(height, radius, radius if top is None else top, segments)
    if axis == 0:
        solid = solid.rotate([0.0, 90.0, 0.0])
    elif axis == 1:
        solid = solid.rotate([-90.0, 0.0, 0.0])
    return solid.translate(list(at))


def _box(low, high):
    """An axis-aligned box from corner ``low`` to corner ``high``."""
    low = np.asarray(low, dtype=np.float64)
    return _manifold().Manifold.cube(list(np.asarray(high, dtype=np.float64) - low)).translate(list(low))


def _revolve(profile, segments):
    """The solid of revolution about z of a polygon ``[(r, z), ...]`` (counter-clockwise, r >= 0)."""
    m = _manifold()
    return m.Manifold.revolve(m.CrossSection([[(float(r), float(z)) for r, z in profile]]), segments)


def plate(segments):
    """A 4 x 2.5 x 0.4 plate with four holes of radius 0.25 and a bore of radius 0.6, as a ``manifold3d.Manifold``.

    Every builder of :data:`CAD_PARTS` takes the segments of a full circle and returns a solid.

    Examples
    --------
    >>> round(plate(256).volume(), 4), round(4 * 2.5 * 0.4 - 0.4 * np.pi * (4 * 0.25 ** 2 + 0.6 ** 2), 4)
    (3.2335, 3.2335)
    """
    solid = _box((-2.0, -1.25, 0.0), (2.0, 1.25, 0.4))
    for x, y in ((-1.5, -0.8), (1.5, -0.8), (-1.5, 0.8), (1.5, 0.8)):
        solid = solid - _cylinder(0.25, 0.6, segments, (x, y, -0.1))
    return solid - _cylinder(0.6, 0.6, segments, (0.0, 0.0, -0.1))


def flange(segments):
    """A disc of radius 2 and height 0.3 with a hub (radius 0.9, height 0.8), a bore and four bolt holes.

    Examples
    --------
    >>> flange(14).genus()  # the bore and four bolt holes
    5
    """
    solid = _cylinder(2.0, 0.3, segments) + _cylinder(0.9, 0.8, segments)
    solid = solid - _cylinder(0.5, 1.0, segments, (0.0, 0.0, -0.1))
    for k in range(4):
        angle = np.pi / 4 + k * np.pi / 2
        solid = solid - _cylinder(0.18, 0.5, segments, (1.45 * np.cos(angle), 1.45 * np.sin(angle), -0.1))
    return solid


def pipe_tee(segments):
    """Two tubes of outer radius 0.5 and inner 0.38: one along x of length 3, a branch along y of length 1.5.

    Examples
    --------
    >>> pipe_tee(14).genus()  # three open ends of one hollow
    2
    """
    outer = _cylinder(0.5, 3.0, segments, (-1.5, 0.0, 0.0), axis=0) + _cylinder(0.5, 1.5, segments, axis=1)
    inner = _cylinder(0.38, 3.2, segments, (-1.6, 0.0, 0.0), axis=0) + _cylinder(0.38, 1.6, segments, axis=1)
    return outer - inner


def nut(segments):
    """A hexagon nut: across corners 2, height 0.8, chamfered at 30 degrees on both sides, bore of radius 0.5.

    Examples
    --------
    >>> nut(14).genus()
    1
    """
    hexagon = _cylinder(1.0, 0.8, 6)  # six flat faces at any segments; the chamfer cones cut them along curves
    taper = 0.25 / np.tan(np.radians(30.0))  # the cone's radius grows by this over a height of 0.25
    chamfer = (_cylinder(0.92, 0.25, segments, top=0.92 + taper)
               + _cylinder(0.92 + taper, 0.3, segments, (0.0, 0.0, 0.25))
               + _cylinder(0.92 + taper, 0.25, segments, (0.0, 0.0, 0.55), top=0.92))
    return (hexagon ^ chamfer) - _cylinder(0.5, 1.0, segments, (0.0, 0.0, -0.1))


def knob(segments):
    """A knob: a hub of radius 1 and five lobes of radius 0.35, height 0.6, a stem and a blind bore from below.

    Examples
    --------
    >>> knob(14).genus()  # the bore (radius 0.2) ends inside the stem
    0
    """
    section = _manifold().CrossSection.circle(1.0, segments)
    for k in range(5):  # the outline in the plane, so that no lobe leaves a vertex inside the top or bottom face
        angle = 2 * np.pi * k / 5
        section = section + _manifold().CrossSection.circle(0.35, segments).translate([np.cos(angle), np.sin(angle)])
    solid = section.extrude(0.6) + _cylinder(0.45, 0.5, segments, (0.0, 0.0, 0.5))
    return solid - _cylinder(0.2, 0.9, segments, (0.0, 0.0, -0.1))


def l_bracket(segments):
    """Two legs 2 x 1.6 x 0.3 at a right angle, a fillet of radius 0.3 inside the corner and a hole in each leg.

    Examples
    --------
    >>> l_bracket(14).genus()
    2
    """
    solid = _box((0.0, 0.0, 0.0), (2.0, 1.6, 0.3)) + _box((0.0, 0.0, 0.0), (0.3, 1.6, 2.0))
    corner = _box((0.3, 0.0, 0.3), (0.6, 1.6, 0.6)) - _cylinder(0.3, 1.8, segments, (0.6, -0.1, 0.6), axis=1)
    solid = solid + corner
    solid = solid - _cylinder(0.3, 0.5, segments, (1.3, 0.8, -0.1))
    return solid - _cylinder(0.3, 0.5, segments, (-0.1, 0.8, 1.3), axis=0)


def pulley(segments):
    """A V-belt pulley of radius 1.5 and width 0.8: a groove 0.4 deep, a bore of radius 0.35 and a keyway.

    Examples
    --------
    >>> pulley(14).genus()
    1
    """
    profile = [(0.0, 0.0), (1.5, 0.0), (1.5, 0.15), (1.1, 0.35), (1.1, 0.45), (1.5, 0.65), (1.5, 0.8), (0.0, 0.8)]
    solid = _revolve(profile, segments) - _cylinder(0.35, 1.0, segments, (0.0, 0.0, -0.1))
    return solid - _box((-0.1, 0.25, -0.1), (0.1, 0.45, 0.9))


def shaft(segments):
    """A shaft along x of three steps (radii 0.3, 0.45, 0.35), chamfered ends and a keyway in the middle step.

    Examples
    --------
    >>> shaft(14).genus()
    0
    """
    solid = (_cylinder(0.25, 0.05, segments, (0.0, 0.0, 0.0), axis=0, top=0.3)
             + _cylinder(0.3, 1.15, segments, (0.05, 0.0, 0.0), axis=0)
             + _cylinder(0.45, 1.4, segments, (1.2, 0.0, 0.0), axis=0)
             + _cylinder(0.35, 0.95, segments, (2.6, 0.0, 0.0), axis=0)
             + _cylinder(0.35, 0.05, segments, (3.55, 0.0, 0.0), axis=0, top=0.3))
    return solid - _box((1.5, -0.08, 0.33), (2.3, 0.08, 0.5))


CAD_PARTS = {"plate": plate, "flange": flange, "pipe_tee": pipe_tee, "nut": nut, "knob": knob,
             "l_bracket": l_bracket, "pulley": pulley, "shaft": shaft}
"""The CAD test parts: name -> builder ``(segments) -> manifold3d.Manifold``."""


def part_mesh(name, segments):
    """The mesh of CAD part ``name`` (a key of :data:`CAD_PARTS`) with ``segments`` to a circle, as :func:`solid_mesh`.

    Refuses (``ValueError``) an unknown name.

    Examples
    --------
    >>> V, F = part_mesh("plate", 14)
    >>> V.dtype, F.dtype, len(F)
    (dtype('float64'), dtype('int64'), 312)
    """
    if name not in CAD_PARTS:
        raise ArgumentError(f"unknown CAD part {name!r}; choose from {', '.join(CAD_PARTS)}")
    return solid_mesh(CAD_PARTS[name](segments), f"CAD part {name} of {segments} segments")


def solid_mesh(solid, label):
    """The triangle mesh of a manifold3d solid, checked: closed, manifold, one piece, outward oriented.

    Returns ``V`` (nV, 3) float64 and ``F`` (nF, 3) int64; a ``ValueError`` (or
    :class:`nmr_lite.mesh.checks.MeshError`) naming ``label`` for a solid that is not one valid piece.

    Examples
    --------
    >>> V, F = solid_mesh(_box((0, 0, 0), (1, 2, 3)), "a box")
    >>> V.shape, F.shape
    ((8, 3), (12, 3))
    """
    mesh = solid.to_mesh64()
    V = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    F = np.asarray(mesh.tri_verts, dtype=np.int64)
    validate_mesh(V, F, label)
    if len(solid.decompose()) != 1:
        raise ValueError(f"{label}: the part is not one piece")
    return V, F


TRAINING_SEGMENTS = (10, 24)
"""The fewest and most segments to a circle of a CAD training part's coarse mesh."""


def _features(rng, width, depth, height, count):
    """``count`` random features on the top face ``[0, width] x [0, depth]`` at ``height`` of a base."""
    features = []
    for _ in range(count):
        kind = rng.choice(["hole", "boss", "pocket", "groove", "cone"])
        size = min(width, depth)
        r = rng.uniform(0.08, 0.22) * size
        x, y = rng.uniform(r + 0.05 * size, width - r - 0.05 * size), rng.uniform(r + 0.05 * size, depth - r - 0.05 * size)
        features.append((kind, x, y, r, rng.uniform(0.3, 0.8) * height, int(rng.integers(2))))
    return features


def _apply(solid, features, height, width, depth, segments):
    """The base ``solid`` with the ``features`` of :func:`_features` cut or added."""
    for kind, x, y, r, h, axis in features:
        if kind == "hole":
            solid = solid - _cylinder(r, height + 0.2, segments, (x, y, -0.1))
        elif kind == "boss":
            solid = solid + _cylinder(r * 1.4, h, segments, (x, y, height - 1e-3)) \
                - _cylinder(r * 0.6, height + h + 0.2, segments, (x, y, -0.1))
        elif kind == "pocket":
            solid = solid - _box((x - r, y - 0.7 * r, height - 0.5 * h), (x + r, y + 0.7 * r, height + 0.1))
        elif kind == "groove":
            length = width if axis == 0 else depth
            at = (-0.1, y, height) if axis == 0 else (x, -0.1, height)
            solid = solid - _cylinder(0.6 * r, length + 0.2, segments, at, axis=axis)
        else:
            solid = solid + _cylinder(r * 1.5, h, segments, (x, y, height - 1e-3), top=r * 0.7)
    return solid


def training_part(seed):
    """A random CAD training part's builder ``(segments) -> manifold3d.Manifold``, drawn from ``seed`` once.

    A block, a disc or a turned base with 2-4 holes, bosses, pockets, grooves or cones; none of
    :data:`CAD_PARTS`. Designs that make no valid piece are drawn again (``ValueError`` after 50).

    Examples
    --------
    >>> build = training_part(3)
    >>> V, F = solid_mesh(build(12), "part 3")
    >>> bool(len(F) > 12), build(12).genus() == build(256).genus()
    (True, True)
    """
    rng = np.random.default_rng(seed)
    for _ in range(50):
        kind = rng.choice(["block", "disc", "turned"], p=[0.45, 0.3, 0.25])
        width, depth, height = rng.uniform(1.5, 4.0), rng.uniform(1.0, 3.0), rng.uniform(0.25, 1.2)
        features = _features(rng, width, depth, height, int(rng.integers(2, 5)))
        steps = np.sort(rng.uniform(0.3, 1.0, 3))[::-1] * depth / 2
        lengths = rng.uniform(0.2, 0.8, 3) * height

        def build(segments, *, kind=kind, width=width, depth=depth, height=height, features=features, steps=steps,
                  lengths=lengths):  # the defaults keep this draw's design
            if kind == "block":
                base = _box((0.0, 0.0, 0.0), (width, depth, height))
            elif kind == "disc":
                base = _cylinder(depth / 2, height, segments, (depth / 2, depth / 2, 0.0))
                width = depth
            else:
                z = np.concatenate([[0.0], np.cumsum(lengths)])
                profile = [(0.0, 0.0)] + [(r, z[i + k]) for i, r in enumerate(steps) for k in (0, 1)] + [(0.0, z[-1])]
                return _revolve(profile, segments) - _cylinder(steps[-1] * 0.4, z[-1] + 0.2, segments, (0, 0, -0.1))
            return _apply(base, [f for f in features if f[1] < width and f[2] < depth], height, width, depth, segments)

        try:
            for segments in (TRAINING_SEGMENTS[0], FINE_SEGMENTS):
                solid_mesh(build(segments), f"CAD training part {seed}")
        except ValueError:
            continue
        return build
    raise ValueError(f"no valid CAD training part drawn from seed {seed}")


def cad_pair(name, coarse=COARSE_SEGMENTS, fine=FINE_SEGMENTS):
    """A CAD test pair ``(Vc, Fc, Vg, Fg)``: part ``name`` at ``coarse`` and at ``fine`` segments (:func:`solid_pair`).

    Examples
    --------
    >>> Vc, Fc, Vg, Fg = cad_pair("nut")
    >>> float(np.ptp(Vg, axis=0).max()), len(Fc) < len(Fg)
    (1.0, True)
    """
    if name not in CAD_PARTS:
        raise ArgumentError(f"unknown CAD part {name!r}; choose from {', '.join(CAD_PARTS)}")
    return solid_pair(CAD_PARTS[name], f"CAD part {name}", coarse, fine)


def solid_pair(build, label, coarse, fine=FINE_SEGMENTS):
    """``build(segments)`` at ``coarse`` and ``fine`` segments, float64, in the fine mesh's unit cube.

    Returns ``(Vc, Fc, Vg, Fg)``: the input to refine and its ground truth; ``label`` names the part in errors.

    Examples
    --------
    >>> Vc, Fc, Vg, Fg = solid_pair(training_part(3), "part 3", 12)
    >>> float(Vg.min()), float(np.ptp(Vg, axis=0).max()), len(Fc) < len(Fg)
    (0.0, 1.0, True)
    """
    Vc, Fc = solid_mesh(build(coarse), f"{label} of {coarse} segments")
    Vg, Fg = solid_mesh(build(fine), f"{label} of {fine} segments")
    Vg, offset, scale = normalize_unit_cube(Vg)
    return (Vc - offset) / scale, Fc, Vg, Fg


def remeshed_part(seed, segments=FINE_SEGMENTS, edge=0.8):
    """The training part of ``seed`` as a scan or a remesher samples it: evenly, its creases kept.

    ``training_part(seed)`` at ``segments`` segments, remeshed by PyMeshLab's isotropic explicit
    remeshing (6 iterations, target edge ``edge`` % of the bounding-box diagonal, edges sharper than
    30 degrees kept; the ``data`` extra, else ``ImportError``). Returns ``V`` (nV, 3) float64 and
    ``F`` (nF, 3) int64 in the part's own frame; a :class:`nmr_lite.mesh.checks.MeshError` naming the
    seed for a remeshing that is not a closed, manifold, oriented mesh.

    Examples
    --------
    >>> V, F = remeshed_part(3, segments=32, edge=4)
    >>> V.dtype, F.dtype, F.shape[1]
    (dtype('float64'), dtype('int64'), 3)
    """
    import pymeshlab  # the data extra: imported only where it is used
    V, F = solid_mesh(training_part(seed)(segments), f"part {seed}")
    meshes = pymeshlab.MeshSet()
    meshes.add_mesh(pymeshlab.Mesh(V, F))
    meshes.meshing_isotropic_explicit_remeshing(iterations=6, targetlen=pymeshlab.PercentageValue(edge), featuredeg=30)
    V, F = meshes.current_mesh().vertex_matrix(), meshes.current_mesh().face_matrix().astype(np.int64)
    validate_mesh(V, F, f"remeshed part {seed}")
    return V, F


def aspect_ratios(V, F):
    """Each face's longest edge over its height on that edge, (nF,) float64: 2/sqrt(3) for an equilateral face.

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0.5, 0.001, 0]])
    >>> aspect_ratios(V, [[0, 1, 2]]).round(6).tolist()  # a sliver 1,000 times longer than high
    [1000.0]
    """
    P = np.asarray(V, dtype=np.float64)[np.asarray(F)]
    longest = np.linalg.norm(P[:, [1, 2, 0]] - P, axis=2).max(axis=1)
    double_area = np.linalg.norm(np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), axis=1)
    return longest ** 2 / double_area


def face_planes(V, F):
    """The plane of each face: unit normals (nF, 3) and offsets (nF,), float64, with ``normal @ x == offset`` on it.

    Examples
    --------
    >>> normals, offsets = face_planes(np.array([[0.0, 0, 2], [1, 0, 2], [0, 1, 2]]), [[0, 1, 2]])
    >>> normals.tolist(), offsets.tolist()
    ([[0.0, 0.0, 1.0]], [2.0])
    """
    P = np.asarray(V, dtype=np.float64)[np.asarray(F)]
    normals = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return normals, np.einsum("ij,ij->i", normals, P.mean(axis=1))


def flat_faces(Vc, Fc, Vg, Fg, tolerance=1e-9):
    """Which faces of a CAD input (an (nFc,) bool array) lie in the plane of some ground-truth face.

    ``(Vc, Fc)`` and ``(Vg, Fg)`` in one frame; planes match when their unit normals and offsets
    differ by at most ``tolerance``. A facet of a coarse cylinder is planar, but in none of the
    fine mesh's planes.

    Examples
    --------
    >>> Vc, Fc, Vg, Fg = cad_pair("shaft")
    >>> int(flat_faces(Vc, Fc, Vg, Fg).sum()), len(Fc)  # the shaft's ends, steps and keyway; not its facets
    (92, 240)
    """
    coarse, fine = (np.column_stack(face_planes(V, F)) for V, F in ((Vc, Fc), (Vg, Fg)))
    distance, _ = scipy.spatial.cKDTree(fine).query(coarse, p=np.inf)
    return distance <= tolerance


def plane_distances(Vc, Fc, V, F):
    """The largest distance of each face of ``(V, F)`` from the plane of the face of ``(Vc, Fc)`` it refines.

    ``F`` holds ``4^l nFc`` faces of ``l`` levels, in the order of
    :func:`nmr_lite.nmr.topology.midpoint_faces` (face ``i`` lies in coarse face ``i % nFc``);
    other counts are a ``ValueError``. Returns a float64 array, one per face.

    Examples
    --------
    >>> from nmr_lite.nmr.topology import midpoint_subdivide
    >>> Vc, Fc, _, _ = cad_pair("plate")
    >>> V, F, _ = midpoint_subdivide(Vc, Fc)
    >>> bool(plane_distances(Vc, Fc, V, F).max() < 1e-15)  # midpoint keeps every face in its plane
    True
    """
    n, m = len(Fc), len(F)
    if m % n or (m // n) & (m // n - 1) or int(np.log2(m // n)) % 2:
        raise ValueError(f"a refinement of {n} faces has 4^l times as many, got {m}")
    normals, offsets = face_planes(Vc, Fc)
    parent = np.arange(m) % n
    corners = np.asarray(V, dtype=np.float64)[np.asarray(F)]
    return np.abs(np.einsum("fj,fkj->fk", normals[parent], corners) - offsets[parent, None]).max(axis=1)
