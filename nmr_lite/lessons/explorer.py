"""Linked 3D views of several methods, level by level: :func:`explore` and its :class:`Explorer`.

2-4 pythreejs views share one camera, with pickers for the level, the methods, the shape, the
colour mode and the wireframe; a change writes new arrays into the views' buffers. Displayed,
an :class:`Explorer` also carries a PNG of what it shows, for front ends without widgets.
"""

import base64
import importlib
import io

import matplotlib
import matplotlib.figure
import matplotlib.patches
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg

from nmr_lite.nmr.connectivity import edge_topology
from nmr_lite.lessons.figures import CLASS_COLORS, map_colors, render, view_direction
from nmr_lite.mesh.checks import check_arrays
from nmr_lite.evaluation.metrics import vertex_distances
from nmr_lite.lessons.viewers import _frame, _ThreeView, _widgets  # never meshplot: it owns its camera, rebuilds its scene

CLASSES = {"old": CLASS_COLORS[0], "new": CLASS_COLORS[1]}
"""Vertex classes of :func:`explore`: the vertices a level keeps from the level before, and those it adds."""
MISSING_COLOR = (0.8, 0.8, 0.8)
CMAPS = {"error": "inferno", "values": "viridis"}  # as the static error heat maps; any other values


def _cases(levels_by_method):
    """``{case: {label: [(V, F) per level]}}`` from :func:`explore`'s first argument (case None when flat)."""
    if not isinstance(levels_by_method, dict) or not levels_by_method:
        raise ValueError("levels_by_method must be a non-empty dict {method: [(V, F) per level]}, "
                         "or {shape: {method: [(V, F) per level]}}")
    nested = all(isinstance(methods, dict) for methods in levels_by_method.values())
    cases = {}
    for case, methods in (levels_by_method if nested else {None: levels_by_method}).items():
        if not methods:
            raise ValueError(f"{case}: no methods")
        cases[case] = {}
        for label, levels in methods.items():
            if not isinstance(label, str):
                raise ValueError(f"method labels must be strings, got {label!r}")
            where = label if case is None else f"{case}, {label}"
            cases[case][label] = [check_arrays(V, F, f"{where}, level {i}") for i, (V, F) in enumerate(levels)]
    labels = list(next(iter(cases.values())))
    if any(list(methods) != labels for methods in cases.values()):
        raise ValueError(f"every shape needs the same methods in the same order, {labels}; got "
                         + "; ".join(f"{case}: {list(methods)}" for case, methods in cases.items()))
    counts = sorted({len(levels) for methods in cases.values() for levels in methods.values()})
    if counts[0] == 0 or len(counts) != 1:
        raise ValueError(f"every method needs the same number of levels (at least one), got {counts}")
    return cases


def _png(fig, dpi=80):
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi, bbox_inches="tight")
    return buffer.getvalue()


class Explorer:
    """The levels of several methods in linked 3D views, with a static render: what :func:`explore` returns.

    Where ipywidgets or pythreejs are missing, only the PNG is shown.

    Attributes
    ----------
    widget : ipywidgets.VBox or None
        The title, ``controls``, the views with their headers, the colour bar and the linked plot.
    views : list of _ThreeView
        ``views[k].mesh.geometry.attributes`` holds what view k draws.
    camera : pythreejs.PerspectiveCamera
        The one camera of every view.
    controls : ipywidgets.HBox
    case_picker, level_slider, column_slider, color_picker, wireframe_box : widgets or None
    method_pickers : list of ipywidgets.Dropdown
        One per view when there are more methods than views.
    case, level, color, column, shown, wireframe
        What is shown: the shape, the level, the colour mode, the values' column, each view's method.

    Examples
    --------
    >>> from nmr_lite.baselines.subdivision import subdivide
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = np.array([[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]])
    >>> levels = {s: [(V, F), *subdivide(V, F, 2, s)] for s in ("midpoint", "loop", "butterfly")}
    >>> viewer = explore(levels, color="class", views=2)
    >>> viewer.shown, viewer.level, viewer.views[0].camera is viewer.views[1].camera
    (['midpoint', 'loop'], 2, True)
    >>> viewer.level_slider.value = 1  # both views now draw level 1, in the same buffers
    >>> np.asarray(viewer.views[1].mesh.geometry.attributes["position"].array).shape
    (10, 3)
    """

    def __init__(self, cases, color, gt, values, n_views, level, *, first_level, plot, vmax, view, up, width,
                 height, title):
        self._cases, self._gt, self._sets = cases, gt, dict(values)
        self.labels = list(next(iter(cases.values())))
        self.first_level = first_level
        self.n_levels = len(next(iter(next(iter(cases.values())).values())))
        self.case, self.level, self.color, self.column = next(iter(cases)), level, color, 0
        self.shown, self.wireframe = self.labels[:n_views], False
        self.plot, self.vmax, self.view, self.up, self.title = plot, vmax, view, up, title
        self._cache, self._stats = {}, {}
        self.widget = self.camera = self.controls = self.case_picker = self.level_slider = None
        self.column_slider = self.color_picker = self.wireframe_box = None
        self.views, self.method_pickers = [], []
        try:
            widgets = _widgets()
            importlib.import_module("pythreejs")
        except ImportError as exc:
            print(f"interactive viewer unavailable ({exc}): showing a static render")
            return
        self._build(widgets, width, height)

    # what is shown -----------------------------------------------------------------------------

    def modes(self):
        """The colour modes available: ``"error"`` (with a ground truth), the value sets, ``"class"``, ``"none"``."""
        return [*(["error"] if self._gt else []), *self._sets, "class", "none"]

    def _mesh(self, case, label, level):
        return self._cases[case][label][level - self.first_level]

    def _geometry(self, case, label, level):
        """(V float32, F uint32, edges, rim edges) of one level, cached: what a view's buffers hold."""
        key = ("geometry", case, label, level)
        if key not in self._cache:
            V, F = self._mesh(case, label, level)
            E, FE = edge_topology(F)
            rim = E[np.bincount(FE.ravel(), minlength=len(E)) == 1]  # edges of one face: the boundary
            self._cache[key] = (V.astype(np.float32), F.astype(np.uint32), E.astype(np.uint32), rim.astype(np.uint32))
        return self._cache[key]

    def values(self, mode, label, level, case=None):
        """Per-vertex values of a colour mode for one method and level: an (nV,) or (nV, k) float64 array, or None.

        ``"error"``: :func:`nmr_lite.evaluation.metrics.vertex_distances` (None without a ground
        truth); a value set's array (None where it gives none); ``"class"``: 1 for the vertices new
        at this level, 0 for the others; ``"none"``: None.
        """
        case = self.case if case is None else case
        key = (mode, case, label, level)
        if key in self._cache:
            return self._cache[key]
        V, F = self._mesh(case, label, level)
        where = f"{label}, level {level}" + ("" if case is None else f" of {case}")
        if mode == "error":
            out = None if self._gt.get(case) is None else vertex_distances(V, *self._gt[case])
        elif mode == "class":
            previous = len(self._mesh(case, label, level - 1)[0]) if level > self.first_level else len(V)
            out = (np.arange(len(V)) >= previous).astype(float)
        elif mode in self._sets:
            source = self._sets[mode]
            if callable(source):
                out = source(case, label, level)
            else:
                per_case = source if case is None else source.get(case, {})
                out = per_case.get(label, [None] * self.n_levels)[level - self.first_level]
            if out is not None:
                out = np.asarray(out, dtype=np.float64)
                if out.ndim not in (1, 2) or len(out) != len(V):
                    raise ValueError(f"values {mode!r}, {where}: shape {out.shape}, but the mesh has {len(V)} vertices"
                                     " (give (nV,) or (nV, k) arrays)")
        elif mode == "none":
            out = None
        else:
            raise ValueError(f"unknown colour mode {mode!r}; choose from {self.modes()}")
        self._cache[key] = out
        return out

    def scale(self, mode=None, case=None):
        """``(vmin, vmax, k)`` of a scalar mode over every method and level of a shape: one scale for all views.

        ``vmax`` is :func:`explore`'s when given, else the distances' 99th percentile or a set's
        largest value; ``vmin`` is 0 or a set's smallest negative value; ``k`` is the set's columns.
        """
        mode, case = self.color if mode is None else mode, self.case if case is None else case
        if (mode, case) not in self._stats:
            arrays = [a for label in self.labels for level in range(self.first_level, self.first_level + self.n_levels)
                      if (a := self.values(mode, label, level, case)) is not None]
            finite = np.concatenate([a.ravel() for a in arrays] or [np.zeros(1)])
            finite = finite[np.isfinite(finite)] if np.isfinite(finite).any() else np.zeros(1)
            if mode == "error":
                lo, hi = 0.0, float(np.percentile(finite, 99))
            else:
                lo, hi = min(0.0, float(finite.min())), float(finite.max())
            columns = {a.shape[1] for a in arrays if a.ndim == 2}
            if len(columns) > 1:
                raise ValueError(f"values {mode!r}: arrays with different column counts {sorted(columns)}")
            hi = hi if self.vmax is None else float(self.vmax)
            self._stats[mode, case] = (lo, hi if hi > lo else lo + 1.0, columns.pop() if columns else 1)
        return self._stats[mode, case]

    def colors(self, label, level=None, case=None):
        """(nV, 3) float32 RGB of one method's vertices, as its view draws them."""
        level, case = self.level if level is None else level, self.case if case is None else case
        n = len(self._mesh(case, label, level)[0])
        if self.color == "none":
            return map_colors(None, n, 0)[0]
        values = self.values(self.color, label, level, case)
        if self.color == "class":
            return np.float32([matplotlib.colors.to_rgb(CLASSES["new" if v else "old"]) for v in (0, 1)])[
                values.astype(int)]
        if values is None:
            return np.tile(np.float32(MISSING_COLOR), (n, 1))
        if values.ndim == 2:
            values = values[:, min(self.column, values.shape[1] - 1)]
        lo, hi, _ = self.scale(self.color, case)
        cmap = matplotlib.colormaps[CMAPS["error" if self.color == "error" else "values"]]
        rgb = cmap(np.clip((np.nan_to_num(values, nan=lo) - lo) / (hi - lo), 0, 1))[:, :3].astype(np.float32)
        rgb[np.isnan(values)] = MISSING_COLOR
        return rgb

    def _heading(self, label):
        """What a view's header says: level, faces and, colouring by error, the mean error."""
        F = self._mesh(self.case, label, self.level)[1]
        text = f"level {self.level} · {len(F):,} faces"
        if self.color == "error" and (d := self.values("error", label, self.level)) is not None:
            text += f" · mean error {1e3 * d.mean():.2f}e-3"
        return text

    def _title(self):
        parts = [self.title, None if self.case is None else str(self.case)]
        return " · ".join(p for p in parts if p)

    # the static render ---------------------------------------------------------------------------

    def figure(self):
        """A static matplotlib Figure of what the views show, in the same layout (:func:`render` per view)."""
        n, extra = len(self.shown), self.plot is not None
        fig = matplotlib.figure.Figure(figsize=(3.0 * n + 4.0 * extra, 3.8))
        FigureCanvasAgg(fig)  # drawn off pyplot: a notebook shows it once, where it is displayed
        axes = []
        for k, label in enumerate(self.shown):
            V, F = self._mesh(self.case, label, self.level)
            closed = len(self._geometry(self.case, label, self.level)[3]) == 0
            ax = fig.add_subplot(1, n + extra, k + 1, projection="3d")
            render(V, F, c=self.colors(label), ax=ax, view=self.view, up=self.up, wireframe=self.wireframe,
                   cull=closed, title=f"{label}\n" + self._heading(label).replace(" · mean", "\nmean"))
            ax.title.set_fontsize(8)
            axes.append(ax)
        if extra:
            self.plot(fig.add_subplot(1, n + 1, n + 1), self.case, self.level)
        if self.color == "class":
            fig.legend(handles=[matplotlib.patches.Patch(color=CLASSES[c], label=f"{c} vertices")
                                for c in ("old", "new")], loc="lower center", ncols=2, fontsize=8)
        elif self.color != "none":
            lo, hi, _ = self.scale()
            cmap = CMAPS["error" if self.color == "error" else "values"]
            fig.colorbar(matplotlib.cm.ScalarMappable(matplotlib.colors.Normalize(lo, hi), cmap), ax=axes,
                         orientation="horizontal", shrink=0.5, pad=0.04, label=self._scale_label())
        if self._title():
            fig.suptitle(self._title())
        return fig

    def _scale_label(self):
        if self.color == "error":
            return "distance to the true surface (unit cube)"
        return self.color + (f", column {self.column}" if self.scale()[2] > 1 else "")

    def _repr_mimebundle_(self, include=None, exclude=None):
        bundle = {} if self.widget is None else dict(self.widget._repr_mimebundle_() or {})
        bundle.update({"text/plain": repr(self), "image/png": base64.b64encode(_png(self.figure())).decode()})
        return bundle

    def __repr__(self):
        where = "" if self.case is None else f" of {self.case}"
        return f"<Explorer: {', '.join(self.shown)}, level {self.level}{where}, colour {self.color}>"

    # the interactive views -----------------------------------------------------------------------

    def _build(self, widgets, width, height):
        self.views = [_ThreeView(width, height, None, camera=None)]
        self.camera = self.views[0].camera
        self.views += [_ThreeView(width, height, None, camera=self.camera) for _ in self.shown[1:]]
        self.headers = [widgets.HTML(layout={"width": f"{width}px"}) for _ in self.shown]
        if len(self.labels) > len(self.shown):
            self.method_pickers = [widgets.Dropdown(options=self.labels, value=label, layout={"width": f"{width}px"})
                                   for label in self.shown]
            for k, picker in enumerate(self.method_pickers):
                picker.observe(lambda change, k=k: self._pick(k, change["new"]), names="value")
        names = self.method_pickers or [widgets.HTML(f"<b>{label}</b>") for label in self.shown]
        row = widgets.HBox([widgets.VBox([names[k], self.headers[k], view.widget]) for k, view in enumerate(self.views)],
                           layout={"flex_flow": "row wrap"})  # a narrow page puts views below each other
        controls = []
        if len(self._cases) > 1:
            self.case_picker = widgets.Dropdown(options=list(self._cases), value=self.case, description="shape")
            self.case_picker.observe(lambda change: self._pick_case(change["new"]), names="value")
            controls.append(self.case_picker)
        if self.n_levels > 1:
            self.level_slider = widgets.IntSlider(value=self.level, min=self.first_level, continuous_update=False,
                                                  max=self.first_level + self.n_levels - 1, description="level")
            self.level_slider.observe(lambda change: self._pick_level(change["new"]), names="value")
            controls.append(self.level_slider)
        self.column_slider = widgets.IntSlider(value=0, min=0, max=1, description="column")
        self.column_slider.observe(lambda change: self._pick_column(change["new"]), names="value")
        self.color_picker = widgets.Dropdown(options=self.modes(), value=self.color, description="colour")
        self.color_picker.observe(lambda change: self._pick_color(change["new"]), names="value")
        self.wireframe_box = widgets.Checkbox(value=False, description="wireframe", indent=False)
        self.wireframe_box.observe(lambda change: self._pick_wireframe(change["new"]), names="value")
        self.controls = widgets.HBox([*controls, self.column_slider, self.color_picker, self.wireframe_box])
        self.colorbar = widgets.HTML()
        # at its own size: a VBox stretches its children across, which would blow the plot up past the screen
        self.plot_image = (widgets.Image(format="png", layout={"align_self": "flex-start"})
                           if self.plot is not None else None)
        self.widget = widgets.VBox([widgets.HTML(f"<b>{self._title()}</b>"), self.controls, row, self.colorbar,
                                    *([self.plot_image] if self.plot_image is not None else [])])
        self.widget.add_class("nmr-explorer")  # what tests/browser looks for in the page
        self._aim()
        self._redraw()
        self._recolor()

    def _aim(self):
        centre, radius = _frame([self._mesh(self.case, label, self.first_level) for label in self.shown])
        up = (0.0, 1.0, 0.0) if self.up == "y" else (0.0, 0.0, 1.0)
        for view in self.views:
            view.aim(centre, radius, view_direction(*self.view, self.up), up)
        self.widget.children[0].value = f"<b>{self._title()}</b>"

    def _redraw(self, indices=None):
        """Put the current level of the shown methods into the views' buffers (in place)."""
        for k in range(len(self.views)) if indices is None else indices:
            label = self.shown[k]
            V, F, edges, rim = self._geometry(self.case, label, self.level)
            self.views[k].show(V, F, self.colors(label), "vertex", edges, rim, wireframe=self.wireframe)
            self.headers[k].value = self._heading(label)
        self._refresh_side()

    def _recolor(self):
        """Recolour every view (colour mode or column changed): only the colour buffers change."""
        lo, hi, columns = (0.0, 1.0, 1) if self.color in ("class", "none") else self.scale()
        self.column_slider.max = max(columns - 1, 1)
        self.column_slider.layout.display = None if columns > 1 else "none"
        for view, header, label in zip(self.views, self.headers, self.shown):
            view.set_colors(self.colors(label))
            header.value = self._heading(label)
        if self.color == "class":
            self.colorbar.value = " ".join(f'<span style="background:{matplotlib.colors.to_hex(CLASSES[c])};'
                                           f'padding:0 8px">&nbsp;</span> {c} vertices' for c in ("old", "new"))
        elif self.color == "none":
            self.colorbar.value = ""
        else:
            cmap = matplotlib.colormaps[CMAPS["error" if self.color == "error" else "values"]]
            stops = ", ".join(f"{matplotlib.colors.to_hex(cmap(t))} {100 * t:.0f}%" for t in np.linspace(0, 1, 11))
            self.colorbar.value = (f'<div style="display:flex;align-items:center;gap:6px">{lo:.3g}<div style="width:'
                                   f'320px;height:12px;background:linear-gradient(to right, {stops})"></div>{hi:.3g}'
                                   f" &nbsp; {self._scale_label()}</div>")

    def _refresh_side(self):
        if self.plot_image is not None:
            fig = matplotlib.figure.Figure(figsize=(5.0, 3.2))
            self.plot(fig.add_subplot(), self.case, self.level)
            self.plot_image.value = _png(fig)

    def _pick(self, k, label):
        self.shown[k] = label
        self._redraw([k])

    def _pick_case(self, case):
        self.case = case
        self._aim()
        self._redraw()
        self._recolor()

    def _pick_level(self, level):
        self.level = level
        self._redraw()

    def _pick_color(self, mode):
        self.color, self.column = mode, 0
        self.column_slider.value = 0
        self._recolor()

    def _pick_column(self, column):
        if column != self.column:
            self.column = column
            self._recolor()

    def _pick_wireframe(self, on):
        self.wireframe = on
        for view in self.views:
            view.set_wireframe(on)

    def update(self, levels_by_method, values=None):
        """Show other meshes (and value sets) with the same shapes, methods and levels, keeping camera and scale.

        ``levels_by_method`` and ``values`` are as :func:`explore`'s; refuses (``ValueError``) other
        shapes, methods or level counts.
        """
        cases = _cases(levels_by_method)
        if {case: list(methods) for case, methods in cases.items()} != {c: list(m) for c, m in self._cases.items()}:
            raise ValueError("update needs the same shapes and methods as the viewer shows")
        if len(next(iter(next(iter(cases.values())).values()))) != self.n_levels:
            raise ValueError(f"update needs {self.n_levels} levels per method")
        self._cases = cases
        self._sets.update(values or {})
        self._cache = {}
        if self.views:
            self._redraw()


def explore(levels_by_method, color=None, gt=None, values=None, views=None, level=None, *, first_level=0, plot=None,
            vmax=None, view=(20, -60), up="y", width=280, height=280, title=None):
    """Compare methods level by level in 1-4 linked 3D views, coloured so that the colours compare.

    Parameters
    ----------
    levels_by_method : dict
        ``{method: [(V, F) per level]}``, coarsest first (``levels[0]`` is level ``first_level``),
        every method with as many levels; or ``{shape: {method: [...]}}`` for a shape picker.
    color : {"error", "class", None} or str
        The colour mode at first: ``"error"``, the distance to ``gt``
        (:func:`nmr_lite.evaluation.metrics.vertex_distances`; one scale, the 99th percentile of
        a shape's distances); the name of a set of ``values``; ``"class"``, each level's old and
        new vertices (:data:`CLASSES`); None, plain.
    gt : (V_gt, F_gt) or dict, optional
        The ground truth, or ``{shape: (V_gt, F_gt)}``.
    values : dict, optional
        Named per-vertex value sets, each ``{method: [array or None per level]}`` (nested by
        shape as ``levels_by_method``) or ``f(shape, method, level)``; arrays ``(nV,)`` or
        ``(nV, k)`` (a slider picks the column); NaN and None are drawn grey.
    views : int, optional
        1 to 4 (``min(4, methods)`` by default); with more methods, each view has a picker.
    level : int, optional
        The level shown first (the last by default).
    plot : callable, optional
        ``plot(ax, shape, level)`` draws a 2D plot beside the views, redrawn on every change.
    vmax : float, optional
        Upper end of the colour scale.
    view, up
        Where the camera starts, as :func:`render`.
    width, height : int
        Pixels per view.
    first_level, title

    Returns
    -------
    Explorer

    Raises
    ------
    ValueError
        For bad meshes (naming method and level), methods with other level counts, shapes with
        other methods, an unknown colour mode, ``"error"`` without ``gt``, or a view count outside 1-4.

    Examples
    --------
    >>> import trimesh
    >>> from nmr_lite.baselines.subdivision import subdivide
    >>> coarse, fine = trimesh.creation.icosphere(1), trimesh.creation.icosphere(4)
    >>> V, F = np.asarray(coarse.vertices), np.asarray(coarse.faces)
    >>> levels = {s: [(V, F), *subdivide(V, F, 2, s)] for s in ("midpoint", "loop")}
    >>> viewer = explore(levels, color="error", gt=(fine.vertices, fine.faces))
    >>> viewer.n_levels, viewer.level, viewer.shown, viewer.scale()[0]
    (3, 2, ['midpoint', 'loop'], 0.0)
    """
    cases = _cases(levels_by_method)
    labels = list(next(iter(cases.values())))
    n_levels = len(next(iter(next(iter(cases.values())).values())))
    n_views = min(4, len(labels)) if views is None else views
    if not 1 <= n_views <= min(4, len(labels)):
        raise ValueError(f"views must be 1 to {min(4, len(labels))} ({len(labels)} methods), got {views}")
    if gt is not None and not isinstance(gt, dict):
        if len(cases) > 1:
            raise ValueError("with several shapes, give gt as {shape: (V_gt, F_gt)}")
        gt = {None: gt}
    values = dict(values or {})
    reserved = {"error", "class", "none"} & set(values)
    if reserved:
        raise ValueError(f"value sets cannot be called {sorted(reserved)}: those are colour modes")
    color = "none" if color is None else color
    modes = [*(["error"] if gt else []), *values, "class", "none"]
    if color not in modes:
        hint = " (give gt=(V_gt, F_gt) to colour by error)" if color == "error" else ""
        raise ValueError(f"unknown colour mode {color!r}{hint}; choose from {modes}")
    level = first_level + n_levels - 1 if level is None else level
    if not first_level <= level < first_level + n_levels:
        raise ValueError(f"level {level} is not among levels {first_level}..{first_level + n_levels - 1}")
    if up not in ("y", "z"):
        raise ValueError(f"up must be 'y' or 'z', got {up!r}")
    return Explorer(cases, color, gt or {}, values, n_views, level, first_level=first_level, plot=plot, vmax=vmax,
                    view=tuple(view), up=up, width=width, height=height, title=title)
