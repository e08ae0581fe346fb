"""Looking at meshes: interactive viewers for notebooks and static figures.

Interactive (a widget, returned so that a notebook cell displays it):

* :func:`plot` one mesh, :func:`compare` several side by side, :func:`plot_levels`
  the levels of a refinement with a level slider. All have a wireframe checkbox.
* The 3D view is drawn by meshplot when it is importable (the conda environment,
  ``environment.yml``) and otherwise by a small pythreejs viewer of our own (the
  pip install; meshplot is not on PyPI). Both take the same arguments; colours
  are mapped here, by :func:`map_colors`, so they look the same in both.

Static (a matplotlib Figure, so a figure also shows in exported HTML and on a
code-hosting site): :func:`render`, :func:`render_compare`, :func:`save_figure`.
Faces are Lambert-shaded by a light at the camera and depth-sorted by
matplotlib's ``Poly3DCollection``; faces turned away from the camera are culled
first (closed, outward-oriented meshes), which halves the work. Training
curves: :func:`plot_history`.
"""

import importlib
import importlib.util
import json
from pathlib import Path

import igl
import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from nmr_lite.mesh import check_arrays
from nmr_lite.topology import edge_topology

BASE_COLOR = (0.62, 0.74, 0.90)
"""RGB of a mesh drawn without colours (a light blue, as in the paper's figures)."""

CLASS_COLORS = ("crimson", "gold", "tab:green", "tab:purple", "tab:orange", "tab:cyan")
"""Colours of discrete classes (e.g. vertex valences), in order: the same in a viewer's legend and a static figure."""


def _widgets():
    """ipywidgets, imported when a viewer is built: ``import nmr_lite`` works without the notebook extras."""
    try:
        return importlib.import_module("ipywidgets")
    except ImportError as exc:
        raise ImportError("the interactive viewers need ipywidgets and pythreejs: "
                          "pip install 'nmr_lite[notebooks]'") from exc


def default_backend():
    """``"meshplot"`` when meshplot is importable, else ``"pythreejs"``.

    The viewers (:func:`plot`, :func:`plot_levels`) pick their backend with it.

    Returns
    -------
    str

    Examples
    --------
    >>> default_backend() in ("meshplot", "pythreejs")
    True
    """
    return "meshplot" if importlib.util.find_spec("meshplot") is not None else "pythreejs"


def map_colors(c, n_vertices, n_faces, cmap="viridis", vmin=None, vmax=None):
    """Turn the colour argument of the viewers into RGB per vertex or per face.

    Parameters
    ----------
    c : None, str, (3,) RGB, (n,) scalars or (n, 3) RGB in [0, 1]
        ``n`` is the vertex count (per-vertex colours; wins when ``nV == nF``) or
        the face count (per-face colours). Scalars go through ``cmap``, scaled to
        ``[vmin, vmax]`` (default: their range). ``None`` is :data:`BASE_COLOR`;
        a string is any matplotlib colour name.
    n_vertices, n_faces : int
    cmap : str or matplotlib Colormap
    vmin, vmax : float, optional

    Returns
    -------
    colors : (n_vertices, 3) or (n_faces, 3) float32 array in [0, 1]
    per : {"vertex", "face"}

    Raises
    ------
    ValueError
        If the length matches neither count, values are not finite, or RGB values
        lie outside [0, 1].

    Every viewer and render maps its ``c`` argument with it.

    Examples
    --------
    >>> colors, per = map_colors(np.array([0.0, 1.0, 2.0, 3.0]), 4, 4)  # 4 scalars: per vertex
    >>> colors.shape, colors.dtype, per
    ((4, 3), dtype('float32'), 'vertex')
    >>> colors, per = map_colors("red", 4, 4)
    >>> colors[0].tolist(), per
    ([1.0, 0.0, 0.0], 'vertex')
    >>> map_colors(np.ones(6), 4, 6)[1]  # 6 values on a mesh of 4 vertices and 6 faces: per face
    'face'
    """
    one_rgb = np.ndim(c) == 1 and np.size(c) == 3 and 3 not in (n_vertices, n_faces)
    if c is None or isinstance(c, str) or one_rgb:
        rgb = matplotlib.colors.to_rgb(BASE_COLOR if c is None else c)
        return np.tile(np.asarray(rgb, dtype=np.float32), (n_vertices, 1)), "vertex"
    c = np.asarray(c, dtype=np.float64)
    if c.ndim not in (1, 2) or (c.ndim == 2 and c.shape[1] != 3):
        raise ValueError(f"colours must be scalars (n,) or RGB (n, 3), got shape {c.shape}")
    if len(c) == n_vertices:
        per = "vertex"
    elif len(c) == n_faces:
        per = "face"
    else:
        raise ValueError(f"{len(c)} colours, but the mesh has {n_vertices} vertices and {n_faces} faces")
    if not np.isfinite(c).all():
        raise ValueError("colours must be finite (got NaN or inf)")
    if c.ndim == 2:
        if c.min() < 0 or c.max() > 1:
            raise ValueError(f"RGB colours must lie in [0, 1], got range [{c.min():g}, {c.max():g}]")
        return c.astype(np.float32), per
    norm = matplotlib.colors.Normalize(c.min() if vmin is None else vmin, c.max() if vmax is None else vmax)
    cmap = matplotlib.colormaps[cmap] if isinstance(cmap, str) else cmap
    return cmap(norm(c))[:, :3].astype(np.float32), per


# --- interactive viewers -------------------------------------------------------------------


class _ThreeView:
    """A pythreejs scene showing one mesh (and its wireframe) at a time."""

    def __init__(self, width, height, shading):
        import pythreejs as p3s

        self.p3s = p3s
        self.shading = {"flat": True, "wire_color": "black", "background": "#ffffff", **(shading or {})}
        self.camera = p3s.PerspectiveCamera(fov=30, aspect=width / height,
                                            children=[p3s.DirectionalLight(color="white", intensity=0.6,
                                                                           position=[0, 0, 1])])
        self.ambient = p3s.AmbientLight(intensity=0.5)
        self.scene = p3s.Scene(children=[self.camera, self.ambient], background=self.shading["background"])
        self.controls = p3s.OrbitControls(controlling=self.camera)
        self.widget = p3s.Renderer(camera=self.camera, scene=self.scene, controls=[self.controls],
                                   width=width, height=height, antialias=True)
        self.mesh = self.wire = None

    def fit_camera(self, V, view, up):
        # the direction of render's camera, in mesh coordinates; far enough back that the mesh fills the view
        to_mesh = _UP[up].T
        centre = (V.min(axis=0) + V.max(axis=0)) / 2
        radius = float(np.linalg.norm(V - centre, axis=1).max()) or 1.0
        distance = 1.1 * radius / np.sin(np.radians(self.camera.fov / 2))
        self.camera.up = tuple(to_mesh[:, 2])
        self.camera.position = tuple(centre + distance * (to_mesh @ view_direction(*view)))
        self.controls.target = tuple(centre)
        self.camera.lookAt(tuple(centre))

    def show(self, V, F, colors, per, wireframe):
        p3s = self.p3s
        if per == "face":  # un-indexed geometry: three corners per face, each with the face's colour
            positions = V[F].reshape(-1, 3)
            normals = np.repeat(igl.per_face_normals(V, F, np.ones(3) / np.sqrt(3)), 3, axis=0)
            attributes = {"color": np.repeat(colors, 3, axis=0)}
        else:
            positions, normals = V, igl.per_vertex_normals(V, F)
            attributes = {"color": colors, "index": F.astype(np.uint32).ravel()}
        attributes.update(position=positions, normal=normals)
        geometry = p3s.BufferGeometry(attributes={
            k: p3s.BufferAttribute(np.ascontiguousarray(a, dtype=np.uint32 if k == "index" else np.float32),
                                   normalized=False)
            for k, a in attributes.items()})
        material = p3s.MeshPhongMaterial(vertexColors="VertexColors", flatShading=self.shading["flat"],
                                         side="DoubleSide", polygonOffset=True, polygonOffsetFactor=1,
                                         polygonOffsetUnits=1)
        self.mesh = p3s.Mesh(geometry=geometry, material=material)
        E, _ = edge_topology(F)
        self.wire = p3s.LineSegments(
            p3s.BufferGeometry(attributes={"position": p3s.BufferAttribute(
                V[E].reshape(-1, 3).astype(np.float32), normalized=False)}),
            p3s.LineBasicMaterial(color=self.shading["wire_color"]), visible=wireframe)
        self.scene.children = [self.camera, self.ambient, self.mesh, self.wire]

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

    def fit_camera(self, V, view, up):
        pass  # meshplot fits its camera in add_mesh

    def show(self, V, F, colors, per, wireframe):
        self.current = (V, F, colors, per)
        if per == "vertex" and len(V) == len(F):  # meshplot would read these as face colours
            colors = colors[F].mean(axis=1)
        self.viewer.reset()
        self.viewer.add_mesh(V, F, colors, shading={**self.shading, "wireframe": wireframe})

    def set_wireframe(self, on):
        self.show(*self.current, on)


def _view(backend, width, height, shading):
    backend = backend or default_backend()
    if backend not in ("meshplot", "pythreejs"):
        raise ValueError(f"unknown viewer backend {backend!r}; choose 'meshplot' or 'pythreejs'")
    return (_MeshplotView if backend == "meshplot" else _ThreeView)(width, height, shading)


def plot_levels(meshes, c=None, wireframe=False, shading=None, cmap="viridis", backend=None,
                width=600, height=400, title=None, view=(20, -60), up="y", legend=None):
    """Interactive viewer with a level slider for the meshes of a refinement.

    Parameters
    ----------
    meshes : list of (V (nV, 3) float array, F (nF, 3) int array)
        One mesh per level, coarsest first.
    c : list, optional
        One colour argument per level (see :func:`map_colors`).
    wireframe : bool
        Initial state of the wireframe checkbox.
    shading : dict, optional
        meshplot-style options; the pythreejs viewer reads ``"flat"`` (True),
        ``"wire_color"`` ("black") and ``"background"`` ("#ffffff"); meshplot gets
        all of them.
    cmap : str
        Colormap for scalar colours.
    backend : {"meshplot", "pythreejs"}, optional
        Default :func:`default_backend`.
    width, height : int
        Canvas size in pixels.
    title : str, optional
    view : (elev, azim) in degrees
        Where the camera starts, as in :func:`render` (default its
        three-quarter view); it is framed on the first mesh. The pythreejs
        viewer only: meshplot places its own camera.
    up : {"y", "z"}
        Which mesh axis points up, as in :func:`render`.
    legend : dict of {str: colour}, optional
        Labels and matplotlib colours shown in a row above the view, e.g. of
        classes coloured with :data:`CLASS_COLORS`.

    Returns
    -------
    ipywidgets.VBox
        Controls (wireframe checkbox, level slider when there are several
        levels) and the legend above the 3D view. Attribute ``view`` is the
        viewer object.

    Examples
    --------
    >>> from nmr_lite.topology import midpoint_subdivide
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]])
    >>> V1, F1, _ = midpoint_subdivide(V, F)
    >>> viewer = plot_levels([(V, F), (V1, F1)], wireframe=True, backend="pythreejs")
    >>> type(viewer).__name__, [type(w).__name__ for w in viewer.children[0].children]
    ('VBox', ['Checkbox', 'IntSlider'])
    >>> viewer = plot_levels([(V, F)], c=["crimson"], legend={"all vertices": "crimson"}, backend="pythreejs")
    >>> [type(w).__name__ for w in viewer.children]
    ['HBox', 'HTML', 'Renderer']
    """
    widgets = _widgets()
    if up not in _UP:
        raise ValueError(f"up must be 'y' or 'z', got {up!r}")
    meshes = [check_arrays(V, F, f"meshes[{i}]") for i, (V, F) in enumerate(meshes)]
    if not meshes:
        raise ValueError("meshes is empty: give at least one (V, F)")
    c = [None] * len(meshes) if c is None else list(c)
    if len(c) != len(meshes):
        raise ValueError(f"{len(c)} colour arguments for {len(meshes)} meshes")
    colors = [map_colors(ci, len(V), len(F), cmap) for ci, (V, F) in zip(c, meshes)]
    viewer = _view(backend, width, height, shading)
    viewer.fit_camera(meshes[0][0], view, up)
    viewer.show(*meshes[0], *colors[0], wireframe)

    box = widgets.Checkbox(value=wireframe, description="wireframe", indent=False)
    box.observe(lambda change: viewer.set_wireframe(change["new"]), names="value")
    controls = [widgets.HTML(f"<b>{title}</b>")] if title else []
    controls.append(box)
    if len(meshes) > 1:
        slider = widgets.IntSlider(value=0, min=0, max=len(meshes) - 1, description="level")
        slider.observe(lambda change: viewer.show(*meshes[change["new"]], *colors[change["new"]], box.value),
                       names="value")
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


def plot(V, F, c=None, wireframe=False, shading=None, cmap="viridis", backend=None, width=600, height=400,
         title=None):
    """Interactive 3D view of one mesh (meshplot, else pythreejs).

    Parameters
    ----------
    V : (nV, 3) float array
    F : (nF, 3) int array
    c : colours, optional
        See :func:`map_colors`: per-vertex or per-face scalars (through ``cmap``)
        or RGB.
    wireframe, shading, cmap, backend, width, height, title
        As :func:`plot_levels`.

    Returns
    -------
    ipywidgets.VBox
        Wireframe checkbox above the 3D view; display it (last line of a cell).

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]])
    >>> viewer = plot(V, F, c=V[:, 2], backend="pythreejs")  # coloured by height
    >>> type(viewer).__name__, type(viewer.view).__name__
    ('VBox', '_ThreeView')
    """
    return plot_levels([(V, F)], None if c is None else [c], wireframe, shading, cmap, backend, width, height,
                       title)


def compare(meshes, titles=None, c=None, wireframe=False, shading=None, cmap="viridis", backend=None,
            width=320, height=320):
    """Several meshes side by side, each in its own interactive view.

    Parameters
    ----------
    meshes : list of (V, F)
    titles : list of str, optional
    c : list of colour arguments, optional
        One per mesh (see :func:`map_colors`).
    wireframe, shading, cmap, backend, width, height
        As :func:`plot_levels`; ``width`` and ``height`` are per view.

    Returns
    -------
    ipywidgets.HBox
        Of one :func:`plot` widget per mesh.

    :func:`render_compare` is its static counterpart.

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
    return widgets.HBox([plot(V, F, ci, wireframe, shading, cmap, backend, width, height, t)
                         for (V, F), t, ci in zip(meshes, titles, c)])


# --- static figures ---------------------------------------------------------------------------

_UP = {"y": np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]), "z": np.eye(3)}  # to matplotlib's z-up axes


def view_direction(elev, azim):
    """Unit vector towards a camera at (elev, azim) degrees, as Axes3D.view_init.

    Its dot product with a face normal is positive where the camera sees the
    face's front (how :func:`render` culls).

    Parameters
    ----------
    elev, azim : float
        Degrees.

    Returns
    -------
    (3,) float64 array

    Examples
    --------
    >>> view_direction(0, 0).round(12).tolist(), view_direction(90, 0).round(12).tolist()
    ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    """
    elev, azim = np.radians(elev), np.radians(azim)
    return np.array([np.cos(elev) * np.cos(azim), np.cos(elev) * np.sin(azim), np.sin(elev)])


def render(V, F, c=None, ax=None, view=(20, -60), up="y", cmap="viridis", wireframe=False, cull=True,
           ambient=0.35, title=None, vmin=None, vmax=None):
    """Static, Lambert-shaded matplotlib picture of a mesh.

    Parameters
    ----------
    V : (nV, 3) float array
    F : (nF, 3) int array
    c : colours, optional
        See :func:`map_colors`; per-vertex colours are averaged per face.
    ax : mpl_toolkits.mplot3d.Axes3D, optional
        Draw here; default a new 4 x 4 inch figure.
    view : (elev, azim) in degrees
        Camera direction, as ``Axes3D.view_init``.
    up : {"y", "z"}
        Which mesh axis points up on the page (OBJ files are usually y-up).
    cmap : str
    wireframe : bool
        Draw the edges in thin black lines.
    cull : bool
        Drop faces turned away from the camera (right for closed meshes with
        outward normals; turn off for open or inward-oriented meshes).
    ambient : float in [0, 1]
        Light that reaches faces turned away from the light.
    title : str, optional
    vmin, vmax : float, optional
        Colour scale of scalar colours.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]])
    >>> fig = render(V, F, c=V[:, 0], wireframe=True, up="z", title="tetrahedron")
    >>> type(fig).__name__, len(fig.axes)
    ('Figure', 1)
    >>> plt.close(fig)
    """
    V, F = check_arrays(V, F, "mesh")
    if up not in _UP:
        raise ValueError(f"up must be 'y' or 'z', got {up!r}")
    colors, per = map_colors(c, len(V), len(F), cmap, vmin, vmax)
    if per == "vertex":
        colors = colors[F].mean(axis=1)
    P = V @ _UP[up].T
    if ax is None:
        fig = plt.figure(figsize=(4, 4))
        ax = fig.add_subplot(projection="3d")
    normals = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    facing = normals @ view_direction(*view)
    keep = facing > 0 if cull else np.ones(len(F), dtype=bool)
    # Lambert: a light above and to the left of the camera; both sides lit when not culling
    lit = normals[keep] @ view_direction(view[0] + 30, view[1] - 30)
    shade = ambient + (1 - ambient) * np.clip(lit if cull else np.abs(lit), 0, 1)
    rgb = colors[keep] * shade[:, None]
    # edges in the face colour (thin) hide the anti-aliasing seams between faces
    faces = Poly3DCollection(P[F[keep]], facecolors=rgb, edgecolors="k" if wireframe else rgb,
                             linewidths=0.2 if wireframe else 0.3)
    ax.add_collection3d(faces)
    lo, hi = P.min(axis=0), P.max(axis=0)
    ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), zlim=(lo[2], hi[2]))
    ax.set_box_aspect(np.maximum(hi - lo, 1e-9 * (hi - lo).max()))
    ax.view_init(*view)
    ax.set_axis_off()
    if title:
        ax.set_title(title)
    return ax.figure


def render_compare(meshes, titles=None, c=None, view=(20, -60), up="y", cmap="viridis", wireframe=False,
                   size=3.0, vmin=None, vmax=None):
    """A row of :func:`render` pictures in one Figure.

    Parameters
    ----------
    meshes : list of (V, F)
    titles : list of str, optional
    c : list of colour arguments, optional
    view, up, cmap, wireframe
        As :func:`render`.
    size : float
        Inches per panel.
    vmin, vmax : float, optional
        One colour scale for all panels (default: each panel its own range).

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]])
    >>> fig = render_compare([(V, F), (V, F[:, ::-1])], titles=["outward", "inward"], up="z")
    >>> len(fig.axes)
    2
    >>> plt.close(fig)
    """
    n = len(meshes)
    titles = [None] * n if titles is None else list(titles)
    c = [None] * n if c is None else list(c)
    if n == 0 or len(titles) != n or len(c) != n:
        raise ValueError(f"{n} meshes but {len(titles)} titles and {len(c)} colour arguments")
    fig = plt.figure(figsize=(size * n, size))
    for i, ((V, F), t, ci) in enumerate(zip(meshes, titles, c)):
        render(V, F, ci, fig.add_subplot(1, n, i + 1, projection="3d"), view, up, cmap, wireframe, title=t,
               vmin=vmin, vmax=vmax)
    return fig


def save_figure(fig, path, dpi=150):
    """Save a Figure, creating its folder (e.g. ``docs/figures/``) if needed.

    The notebooks call it only when their ``WRITE_FIGURES`` flag is on, so that
    running them leaves the committed figures alone.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or Path
    dpi : int

    Returns
    -------
    Path
        Where the figure was written.

    Examples
    --------
    >>> import tempfile
    >>> fig, _ = plt.subplots()
    >>> path = save_figure(fig, Path(tempfile.mkdtemp()) / "figures" / "empty.png", dpi=20)
    >>> path.name, path.is_file()
    ('empty.png', True)
    >>> plt.close(fig)
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    return path


def plot_history(history, ax=None, title=None):
    """Plot the loss per level, training (solid) and validation (dashed), on a log scale.

    Parameters
    ----------
    history : list of dict or str or Path
        What :func:`nmr_lite.train.train` returns as ``history``, or a run
        folder / its ``history.json``.
    ax : matplotlib Axes, optional
    title : str, optional

    Returns
    -------
    matplotlib Axes

    Examples
    --------
    >>> ax = plot_history([{"epoch": 1, "train_L1": 1.0}, {"epoch": 2, "train_L1": 0.5}])
    >>> len(ax.get_lines())
    1
    >>> plt.close(ax.figure)
    """
    if not isinstance(history, list):
        path = Path(history)
        history = json.loads((path / "history.json" if path.is_dir() else path).read_text())
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4))
    epochs = [row["epoch"] for row in history]
    for key in history[0]:
        if key.startswith(("train_L", "val_L")):
            split, level = key.split("_L")
            ax.plot(epochs, [row[key] for row in history], "-" if split == "train" else "--",
                    label=f"{split}, level {level}")
    ax.set(xlabel="epoch", ylabel="loss per vertex", yscale="log", title=title)
    ax.legend()
    return ax
