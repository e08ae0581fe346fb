"""Interactive 3D views of one mesh at a time: :func:`plot`, :func:`plot_levels`, :func:`compare`.

Drawn by meshplot where it is importable (the conda environment), else by a small pythreejs
view of our own (``_ThreeView``, also the view of :mod:`nmr_lite.lessons.explorer`: it
updates its buffers in place and can share its camera). Colours are mapped by
:func:`nmr_lite.lessons.figures.map_colors`, so both look like the static figures.
"""

import importlib
import importlib.util

import igl
import matplotlib
import numpy as np
from scipy.spatial.transform import Rotation

from nmr_lite.nmr.connectivity import edge_topology
from nmr_lite.lessons.figures import map_colors, view_direction
from nmr_lite.mesh.checks import check_arrays

RIM_COLOR = "magenta"  # boundary edges of open meshes
FOV = 30  # degrees, vertical field of view of the 3D views


def _widgets():
    """ipywidgets, imported when a viewer is built: ``import nmr_lite`` works without the notebook extras."""
    try:
        return importlib.import_module("ipywidgets")
    except ImportError as exc:
        raise ImportError("the interactive viewers need ipywidgets and pythreejs: "
                          "pip install 'nmr_lite[notebooks]'") from exc


def default_backend():
    """``"meshplot"`` when meshplot is importable, else ``"pythreejs"``.

    Examples
    --------
    >>> default_backend() in ("meshplot", "pythreejs")
    True
    """
    return "meshplot" if importlib.util.find_spec("meshplot") is not None else "pythreejs"


def _frame(meshes):
    """Centre of the bounding box of (V, F) pairs and the radius of the sphere about it that holds them."""
    points = np.concatenate([np.asarray(V) for V, _ in meshes])
    centre = (points.min(axis=0) + points.max(axis=0)) / 2
    return centre, max(float(np.linalg.norm(points - centre, axis=1).max()), 1e-12)


class _ThreeView:
    """A pythreejs scene showing one mesh (its wireframe, its rim) at a time, updated in place.

    Views built with the same ``camera`` turn together: each has its own orbit
    controls (pythreejs binds a controls object to one canvas) acting on the
    shared camera, and a light kept at the camera (a ``jsdlink`` in the browser).
    The mesh is drawn shifted by ``-centre``, so that the camera orbits the origin.
    """

    def __init__(self, width, height, shading, camera=None):
        import pythreejs as p3s

        widgets = _widgets()
        self.p3s = p3s
        self.shading = {"flat": True, "wire_color": "black", "background": "#ffffff", **(shading or {})}
        self.camera = camera or p3s.PerspectiveCamera(fov=FOV, aspect=width / height)
        self.light = p3s.DirectionalLight(color="white", intensity=0.6, position=self.camera.position)
        self.headlight = widgets.jsdlink((self.camera, "position"), (self.light, "position"))
        self.scene = p3s.Scene(children=[self.light, p3s.AmbientLight(intensity=0.5)],
                               background=self.shading["background"])
        self.controls = p3s.OrbitControls(controlling=self.camera, enablePan=False)  # a pan moves one target only
        self.widget = p3s.Renderer(camera=self.camera, scene=self.scene, controls=[self.controls],
                                   width=width, height=height, antialias=True)
        self.mesh = self.wire = self.rim = None
        self.centre = np.zeros(3)
        self.per = None

    def aim(self, centre, radius, direction, up):
        """Put the camera on ``direction`` from the centre, far enough to see a sphere of ``radius``."""
        distance = 1.1 * radius / np.sin(np.radians(FOV / 2))
        z = np.asarray(direction, dtype=float) / np.linalg.norm(direction)  # the camera looks down -z
        x = np.cross(up, z)
        if np.linalg.norm(x) < 1e-9:  # looking along the up axis: any horizontal x will do
            x = np.cross([1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 0.0, 1.0], z)
        x /= np.linalg.norm(x)
        rotation = Rotation.from_matrix(np.stack([x, np.cross(z, x), z], axis=1))  # columns: the camera's axes
        position = tuple(float(p) for p in distance * z)
        self.camera.up = tuple(float(u) for u in up)
        self.camera.near, self.camera.far = distance / 100, distance * 100
        self.camera.position = position
        self.camera.quaternion = tuple(float(q) for q in rotation.as_quat())  # (x, y, z, w), as three.js
        self.light.position = position
        self.controls.target = (0.0, 0.0, 0.0)
        self.centre = np.asarray(centre, dtype=float)
        for obj in (self.mesh, self.wire, self.rim):
            if obj is not None:
                obj.position = tuple(float(c) for c in -self.centre)

    def _geometry(self, obj, arrays, shared=None):
        """``obj``'s geometry holding ``arrays`` (and the ``shared`` attributes), in place when the layout is the same."""
        shared = shared or {}
        if (obj is not None and set(obj.geometry.attributes) == set(arrays) | set(shared)
                and all(obj.geometry.attributes[k] is a for k, a in shared.items())):
            for name, array in arrays.items():
                obj.geometry.attributes[name].array = array
            return None
        attributes = {name: self.p3s.BufferAttribute(array, normalized=False) for name, array in arrays.items()}
        return self.p3s.BufferGeometry(attributes={**attributes, **shared})

    def show(self, V, F, colors, per, edges, rim=None, *, wireframe=False):
        """Draw (V, F) with ``colors`` per vertex or per face, its ``edges`` as the wireframe and its ``rim``."""
        p3s = self.p3s
        V = np.ascontiguousarray(V, dtype=np.float32)
        colors = np.ascontiguousarray(colors, dtype=np.float32)
        if per == "face":  # un-indexed geometry: three corners per face, each with the face's colour
            arrays = {"position": np.ascontiguousarray(V[F].reshape(-1, 3)), "color": np.repeat(colors, 3, axis=0)}
            if not self.shading["flat"]:
                arrays["normal"] = np.repeat(igl.per_face_normals(V, F, np.ones(3, np.float32) / np.sqrt(3)), 3, axis=0)
        else:
            arrays = {"position": V, "color": colors, "index": np.ascontiguousarray(F, dtype=np.uint32).ravel()}
            if not self.shading["flat"]:
                arrays["normal"] = igl.per_vertex_normals(V, F).astype(np.float32)
        self.per = per
        offset = tuple(float(c) for c in -self.centre)
        rebuilt = False
        geometry = self._geometry(self.mesh, arrays)
        if geometry is not None:
            material = p3s.MeshPhongMaterial(vertexColors="VertexColors", flatShading=self.shading["flat"],
                                             side="DoubleSide", polygonOffset=True, polygonOffsetFactor=1,
                                             polygonOffsetUnits=1)
            self.mesh, rebuilt = p3s.Mesh(geometry=geometry, material=material, position=offset), True
        # the lines index the mesh's own positions when it is indexed, else carry their own copy
        lines = {"position": self.mesh.geometry.attributes["position"]} if per == "vertex" else {}
        for name, pairs, color, visible in (("wire", edges, self.shading["wire_color"], wireframe),
                                            ("rim", rim, RIM_COLOR, True)):
            obj = getattr(self, name)
            if pairs is None or len(pairs) == 0:
                if obj is not None:
                    obj.visible = False
                continue
            arrays = {"index": np.ascontiguousarray(pairs, dtype=np.uint32).ravel(), **({} if lines else {"position": V})}
            geometry = self._geometry(obj, arrays, lines)
            if geometry is not None:
                obj, rebuilt = p3s.LineSegments(geometry, p3s.LineBasicMaterial(color=color), position=offset), True
                setattr(self, name, obj)
            obj.visible = visible
        if rebuilt:
            self.scene.children = [*self.scene.children[:2], *(o for o in (self.mesh, self.wire, self.rim) if o)]

    def set_colors(self, colors):
        """Recolour the mesh in place: (nV, 3) or (nF, 3) RGB in the layout it is drawn in."""
        colors = np.ascontiguousarray(colors, dtype=np.float32)
        self.mesh.geometry.attributes["color"].array = np.repeat(colors, 3, axis=0) if self.per == "face" else colors

    def set_wireframe(self, on):
        self.wire.visible = on


class _MeshplotView:
    """The same interface on top of meshplot's Viewer (public add_mesh/reset)."""

    def __init__(self, width, height, shading):
        import meshplot

        self.shading = dict(shading or {})
        self.viewer = meshplot.Viewer({"width": width, "height": height, **self.shading})
        self.widget = self.viewer._renderer  # meshplot's own subplot() displays this attribute too
        self.current = None

    def aim(self, centre, radius, direction, up):
        pass  # meshplot frames its camera in add_mesh

    def show(self, V, F, colors, per, edges, rim=None, *, wireframe=False):
        self.current = (V, F, colors, per, edges)
        if per == "vertex" and len(V) == len(F):  # meshplot would read these as face colours
            colors = colors[F].mean(axis=1)
        self.viewer.reset()
        self.viewer.add_mesh(V, F, colors, shading={**self.shading, "wireframe": wireframe})

    def set_wireframe(self, on):
        self.show(*self.current, wireframe=on)


def _view(backend, width, height, shading):
    backend = backend or default_backend()
    if backend not in ("meshplot", "pythreejs"):
        raise ValueError(f"unknown viewer backend {backend!r}; choose 'meshplot' or 'pythreejs'")
    return (_MeshplotView if backend == "meshplot" else _ThreeView)(width, height, shading)


def plot_levels(meshes, c=None, wireframe=False, shading=None, cmap="viridis", backend=None, *,
                width=600, height=400, title=None, view=(20, -60), up="y", legend=None):
    """Interactive viewer with a level slider for the meshes of a refinement.

    Parameters
    ----------
    meshes : list of (V (nV, 3) float array, F (nF, 3) int array)
        One per level, coarsest first.
    c : list, optional
        One colour argument per level (:func:`nmr_lite.lessons.figures.map_colors`), through ``cmap``.
    wireframe : bool
        Initial state of the wireframe checkbox.
    shading : dict, optional
        meshplot-style options; the pythreejs view reads ``"flat"``, ``"wire_color"`` and
        ``"background"``.
    backend : {"meshplot", "pythreejs"}, optional
        :func:`default_backend` by default.
    width, height : int
        Canvas size in pixels.
    view, up
        Where the pythreejs camera starts and which mesh axis points up, as in
        :func:`nmr_lite.lessons.figures.render`.
    legend : dict of {str: colour}, optional
        Labels and colours shown above the view.

    Returns
    -------
    ipywidgets.VBox
        The controls, the legend and the 3D view; its attribute ``view`` is the viewer. A
        level change writes into the view's buffers.

    Examples
    --------
    >>> from nmr_lite.nmr.topology import midpoint_subdivide
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]])
    >>> viewer = plot_levels([(V, F), midpoint_subdivide(V, F)[:2]], wireframe=True, backend="pythreejs")
    >>> type(viewer).__name__, [type(w).__name__ for w in viewer.children[0].children]
    ('VBox', ['Checkbox', 'IntSlider'])
    """
    widgets = _widgets()
    if up not in ("y", "z"):
        raise ValueError(f"up must be 'y' or 'z', got {up!r}")
    meshes = [check_arrays(V, F, f"meshes[{i}]") for i, (V, F) in enumerate(meshes)]
    if not meshes:
        raise ValueError("meshes is empty: give at least one (V, F)")
    c = [None] * len(meshes) if c is None else list(c)
    if len(c) != len(meshes):
        raise ValueError(f"{len(c)} colour arguments for {len(meshes)} meshes")
    colors = [map_colors(ci, len(V), len(F), cmap) for ci, (V, F) in zip(c, meshes)]
    viewer = _view(backend, width, height, shading)
    viewer.aim(*_frame(meshes[:1]), view_direction(*view, up), (0.0, 1.0, 0.0) if up == "y" else (0.0, 0.0, 1.0))
    box = widgets.Checkbox(value=wireframe, description="wireframe", indent=False)

    def show(level):
        V, F = meshes[level]
        viewer.show(V, F, *colors[level], edge_topology(F)[0], wireframe=box.value)

    show(0)
    box.observe(lambda change: viewer.set_wireframe(change["new"]), names="value")
    controls = [widgets.HTML(f"<b>{title}</b>")] if title else []
    controls.append(box)
    if len(meshes) > 1:
        slider = widgets.IntSlider(value=0, min=0, max=len(meshes) - 1, description="level")
        slider.observe(lambda change: show(change["new"]), names="value")
        controls.append(slider)
    rows = [widgets.HBox(controls)]
    if legend:  # a square of every colour, then its label
        rows.append(widgets.HTML(" &nbsp; ".join(
            f'<span style="display:inline-block;width:0.9em;height:0.9em;vertical-align:middle;'
            f'border:1px solid #444;background:{matplotlib.colors.to_hex(colour)}"></span> {label}'
            for label, colour in legend.items())))
    out = widgets.VBox([*rows, viewer.widget])
    out.view = viewer
    return out


def plot(V, F, c=None, wireframe=False, shading=None, cmap="viridis", *, backend=None, width=600, height=400,
         title=None):
    """Interactive 3D view of one mesh ``(V, F)``: :func:`plot_levels` of one level, ``c`` its colour argument.

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> viewer = plot(V, [[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]], c=V[:, 2], backend="pythreejs")  # by height
    >>> type(viewer).__name__, type(viewer.view).__name__
    ('VBox', '_ThreeView')
    """
    return plot_levels([(V, F)], None if c is None else [c], wireframe, shading, cmap, backend, width=width,
                       height=height, title=title)


def compare(meshes, titles=None, c=None, wireframe=False, shading=None, cmap="viridis", *, backend=None,
            width=320, height=320):
    """Several meshes side by side in an ``ipywidgets.HBox`` of :func:`plot` views, each with its own camera.

    ``titles`` and ``c`` hold one entry per mesh (else ``ValueError``); the other arguments are
    :func:`plot_levels`', ``width`` and ``height`` per view.

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]])
    >>> row = compare([(V, F), (2 * V, F)], titles=["tetrahedron", "twice as big"], backend="pythreejs")
    >>> type(row).__name__, len(row.children)
    ('HBox', 2)
    """
    widgets = _widgets()
    n = len(meshes)
    titles = [None] * n if titles is None else list(titles)
    c = [None] * n if c is None else list(c)
    if len(titles) != n or len(c) != n:
        raise ValueError(f"{n} meshes but {len(titles)} titles and {len(c)} colour arguments")
    return widgets.HBox([plot(V, F, ci, wireframe, shading, cmap, backend=backend, width=width, height=height,
                              title=t) for (V, F), t, ci in zip(meshes, titles, c)])

