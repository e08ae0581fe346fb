"""Viewers: colour mapping, the pythreejs widget, the meshplot adapter, static renders, linked views."""

import sys
import types

import ipywidgets as widgets
import matplotlib
import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from nmr_lite.lessons import explorer, viewers, viz
from nmr_lite.nmr.connectivity import edge_topology
from nmr_lite.evaluation.metrics import vertex_distances
from nmr_lite.baselines.subdivision import subdivide
from nmr_lite.nmr.topology import midpoint_subdivide

matplotlib.use("Agg")


@pytest.fixture
def ico():
    m = trimesh.creation.icosphere(1)
    return np.asarray(m.vertices), np.asarray(m.faces, dtype=np.int64)


def _geometry(widget):
    """The mesh and wireframe attributes drawn by a pythreejs plot widget."""
    view = widget.view
    return {k: np.asarray(a.array) for k, a in view.mesh.geometry.attributes.items()}, view


def test_map_colors_vertex_scalars_follow_the_colormap(ico):
    V, F = ico
    colors, per = viz.map_colors(np.arange(len(V)), len(V), len(F), cmap="viridis")
    assert per == "vertex" and colors.shape == (len(V), 3) and colors.dtype == np.float32
    cmap = matplotlib.colormaps["viridis"]
    np.testing.assert_allclose(colors[0], cmap(0.0)[:3], atol=1e-6)
    np.testing.assert_allclose(colors[-1], cmap(1.0)[:3], atol=1e-6)


def test_map_colors_face_scalars_with_fixed_range(ico):
    V, F = ico
    colors, per = viz.map_colors(np.full(len(F), 5.0), len(V), len(F), cmap="gray", vmin=0, vmax=10)
    assert per == "face" and colors.shape == (len(F), 3)
    np.testing.assert_allclose(colors, 0.5, atol=0.01)  # the middle of a gray ramp


def test_map_colors_rgb_name_and_default(ico):
    V, F = ico
    rgb = np.random.default_rng(0).random((len(F), 3))
    colors, per = viz.map_colors(rgb, len(V), len(F))
    assert per == "face"
    np.testing.assert_allclose(colors, rgb, atol=1e-6)
    red, per = viz.map_colors("red", len(V), len(F))
    assert per == "vertex" and np.all(red == np.float32([1, 0, 0]))
    base, _ = viz.map_colors(None, len(V), len(F))
    np.testing.assert_allclose(base[0], viz.BASE_COLOR, atol=1e-6)


@pytest.mark.parametrize("c, message", [
    (np.zeros(7), "7 colours, but the mesh has 42 vertices and 80 faces"),
    (np.full(42, np.nan), "finite"),
    (np.full((80, 3), 2.0), r"\[0, 1\]"),
    (np.zeros((42, 4)), "shape"),
])
def test_map_colors_rejects_bad_colours(ico, c, message):
    V, F = ico
    with pytest.raises(ValueError, match=message):
        viz.map_colors(c, len(V), len(F))


@pytest.mark.parametrize("V, F, message", [
    (np.zeros((4, 2)), [[0, 1, 2]], r"vertices must be an \(nV, 3\) array"),
    (np.zeros((4, 3)), [[0, 1, 2, 3]], r"non-triangle faces \(face array of shape \(1, 4\)\)"),
    (np.zeros((4, 3)), [[0, 1, 4]], r"face 0 has vertex index out of range 0..3"),
    (np.zeros((4, 3)), [[0.0, 1.0, 2.0]], "integer"),
    (np.full((4, 3), np.inf), [[0, 1, 2]], "NaN or infinite"),
])
def test_bad_meshes_give_a_clear_value_error(V, F, message):
    for draw in (viz.plot, viz.render):
        with pytest.raises(ValueError, match=message):
            draw(V, F)


def test_pythreejs_plot_vertex_colours(ico):
    V, F = ico
    widget = viz.plot(V, F, c=V[:, 2], backend="pythreejs")
    assert isinstance(widget, widgets.VBox)
    attributes, view = _geometry(widget)
    assert attributes["position"].shape == (len(V), 3)
    assert attributes["index"].shape == (3 * len(F),)
    np.testing.assert_array_equal(attributes["index"].reshape(-1, 3), F)
    np.testing.assert_allclose(attributes["color"], viz.map_colors(V[:, 2], len(V), len(F))[0])
    assert view.mesh.material.vertexColors == "VertexColors"
    assert view.mesh in view.scene.children and view.wire in view.scene.children


def test_pythreejs_plot_face_colours_unindex_the_mesh(ico):
    V, F = ico
    c = np.arange(len(F), dtype=float)
    attributes, _ = _geometry(viz.plot(V, F, c=c, backend="pythreejs"))
    assert "index" not in attributes
    assert attributes["position"].shape == (3 * len(F), 3)
    np.testing.assert_allclose(attributes["position"], V[F].reshape(-1, 3), atol=1e-6)
    face_rgb = viz.map_colors(c, len(V), len(F))[0]
    np.testing.assert_allclose(attributes["color"][1::3], face_rgb)  # every corner carries its face's colour


def test_wireframe_checkbox_toggles_the_edges(ico):
    V, F = ico
    widget = viz.plot(V, F, backend="pythreejs")
    box = next(w for w in widget.children[0].children if isinstance(w, widgets.Checkbox))
    view = widget.view
    edges = np.asarray(view.wire.geometry.attributes["index"].array).reshape(-1, 2)
    np.testing.assert_array_equal(edges, edge_topology(F)[0])  # one line per edge, over the mesh's own positions
    assert view.wire.geometry.attributes["position"] is view.mesh.geometry.attributes["position"]
    assert not view.wire.visible
    box.value = True
    assert view.wire.visible


def test_plot_levels_slider_switches_the_mesh(ico):
    V, F = ico
    V1, F1, _ = midpoint_subdivide(V, F)
    widget = viz.plot_levels([(V, F), (V1, F1)], backend="pythreejs")
    slider = next(w for w in widget.children[0].children if isinstance(w, widgets.IntSlider))
    assert (slider.min, slider.max) == (0, 1)
    assert _geometry(widget)[0]["position"].shape == (len(V), 3)
    slider.value = 1
    attributes, view = _geometry(widget)
    assert attributes["position"].shape == (len(V1), 3)
    assert view.mesh in view.scene.children


def test_plot_levels_opens_at_renders_view_framed_on_the_mesh(ico):
    V, F = ico
    V = 3 * V + [10.0, 0, 0]  # off the origin: the view is centred on the mesh, not on 0
    for view, up in (((20, -60), "y"), ((25, -60), "z")):
        viewer = viz.plot_levels([(V, F)], view=view, up=up, backend="pythreejs").view
        camera = viewer.camera
        np.testing.assert_allclose(viewer.mesh.position, [-10.0, 0, 0], atol=1e-12)  # drawn about the orbit's centre
        position = np.asarray(camera.position)
        direction = position / np.linalg.norm(position)
        # the direction of render's camera, mapped back from matplotlib's z-up axes to the mesh's
        assert np.allclose(direction, viz.view_direction(*view, up))
        assert abs(direction @ np.eye(3)).max() < 0.9  # a three-quarter view, not down an axis
        up_axis = [0.0, 1.0, 0.0] if up == "y" else [0.0, 0.0, 1.0]
        assert np.allclose(camera.up, up_axis)  # the mesh's up axis is up on the screen
        assert Rotation.from_quat(camera.quaternion).apply([0.0, 1.0, 0.0]) @ up_axis > 0
        np.testing.assert_allclose(Rotation.from_quat(camera.quaternion).apply([0.0, 0.0, -1.0]), -direction, atol=1e-9)
        # framed: the bounding sphere (radius 3) just fits in the vertical field of view
        half_angle = np.degrees(np.arcsin(3 / np.linalg.norm(position)))
        assert 0.8 * camera.fov / 2 < half_angle < camera.fov / 2


def test_plot_levels_legend_shows_its_colours(ico):
    V, F = ico
    widget = viz.plot_levels([(V, F)], c=[np.tile(matplotlib.colors.to_rgb(viz.CLASS_COLORS[0]), (len(V), 1))],
                             legend={"class 0": viz.CLASS_COLORS[0], "class 1": viz.CLASS_COLORS[1]},
                             backend="pythreejs")
    legend = widget.children[1].value
    assert "class 0" in legend and "class 1" in legend
    assert matplotlib.colors.to_hex(viz.CLASS_COLORS[0]) in legend and matplotlib.colors.to_hex(viz.CLASS_COLORS[1]) in legend


def test_compare_builds_one_view_per_mesh(ico):
    V, F = ico
    widget = viz.compare([(V, F), (V * 2, F)], titles=["a", "b"], c=[None, V[:, 0]], backend="pythreejs")
    assert len(widget.children) == 2
    with pytest.raises(ValueError, match="2 meshes but 1 titles"):
        viz.compare([(V, F), (V, F)], titles=["a"])


def test_backend_choice(monkeypatch):
    monkeypatch.setattr(viewers.importlib.util, "find_spec", lambda name: None)
    assert viz.default_backend() == "pythreejs"
    monkeypatch.setattr(viewers.importlib.util, "find_spec", lambda name: object())
    assert viz.default_backend() == "meshplot"
    with pytest.raises(ValueError, match="unknown viewer backend"):
        viz.plot(np.eye(3), [[0, 1, 2]], backend="vtk")


def test_meshplot_adapter_uses_meshplots_viewer(monkeypatch, ico):
    """With meshplot importable, plot() hands mapped RGB colours to meshplot.Viewer.add_mesh."""
    calls = []

    class Viewer:
        def __init__(self, settings):
            calls.append(("init", settings))
            self._renderer = widgets.HTML("3d view")

        def reset(self):
            calls.append(("reset",))

        def add_mesh(self, v, f, c, shading):
            calls.append(("add_mesh", v, f, c, shading))

    monkeypatch.setitem(sys.modules, "meshplot", types.SimpleNamespace(Viewer=Viewer))
    V, F = ico
    widget = viz.plot(V, F, c=V[:, 0], backend="meshplot", width=300, height=200)
    assert widget.children[1] is widget.view.widget
    assert calls[0] == ("init", {"width": 300, "height": 200})
    _, v, f, c, shading = calls[-1]
    assert v.shape == V.shape and f.shape == F.shape and shading["wireframe"] is False
    np.testing.assert_allclose(c, viz.map_colors(V[:, 0], len(V), len(F))[0])
    widget.children[0].children[0].value = True  # the wireframe checkbox redraws through meshplot
    assert calls[-1][0] == "add_mesh" and calls[-1][4]["wireframe"] is True


def _pixels(fig):
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(float)


def test_render_draws_a_shaded_mesh(ico):
    V, F = ico
    fig = viz.render(V, F, c=V[:, 1])
    pixels = _pixels(fig)
    assert pixels.std() > 20, "the picture is blank"
    assert (pixels.sum(axis=2) < 3 * 250).mean() > 0.1, "the mesh covers less than a tenth of the picture"
    assert len(fig.axes[0].collections) == 1
    n_drawn = len(fig.axes[0].collections[0].get_paths())
    assert 0.3 * len(F) < n_drawn < 0.7 * len(F)  # back faces of the closed sphere culled
    matplotlib.pyplot.close(fig)


def test_render_without_culling_draws_every_face(ico):
    V, F = ico
    fig = viz.render(V, F, cull=False, wireframe=True)
    assert _pixels(fig).std() > 20
    assert len(fig.axes[0].collections[0].get_paths()) == len(F)
    matplotlib.pyplot.close(fig)


def test_render_compare_and_save_figure(ico, tmp_path):
    V, F = ico
    fig = viz.render_compare([(V, F), (V, F)], titles=["coarse", "fine"], c=[None, np.arange(len(F))])
    assert len(fig.axes) == 2 and fig.axes[1].get_title() == "fine"
    path = viz.save_figure(fig, tmp_path / "docs" / "figures" / "pair.png")
    assert path.is_file() and path.stat().st_size > 1000
    matplotlib.pyplot.close(fig)


# --- explore: linked views of several methods -------------------------------------------------------

SCHEMES = ["midpoint", "loop", "butterfly", "modified-butterfly", "loop-again"]


@pytest.fixture
def methods(ico):
    """Five methods, three levels each (0-2) of the icosphere; 'loop-again' is Loop once more, scaled."""
    V, F = ico
    levels = {s: [(V, F), *subdivide(V, F, 2, s)] for s in SCHEMES[:4]}
    levels["loop-again"] = [(1.01 * Vl, Fl) for Vl, Fl in levels["loop"]]
    return levels


@pytest.fixture
def sphere():
    fine = trimesh.creation.icosphere(4)
    return np.asarray(fine.vertices), np.asarray(fine.faces)


def _array(view, name, obj="mesh"):
    return np.asarray(getattr(view, obj).geometry.attributes[name].array)


def test_explore_builds_linked_views_around_one_camera(methods):
    viewer = viz.explore(methods)
    assert viewer.shown == SCHEMES[:4] and len(viewer.views) == 4
    assert viewer.widget.children[1] is viewer.controls and viewer.widget.children[3] is viewer.colorbar
    renderers = [box.children[-1] for box in viewer.widget.children[2].children]
    assert renderers == [view.widget for view in viewer.views]
    assert all(r.camera is viewer.camera for r in renderers)  # one camera object: orbiting one turns all
    controls = [r.controls[0] for r in renderers]
    assert len({id(c) for c in controls}) == 4, "each canvas needs its own orbit controls"
    assert all(c.controlling is viewer.camera and not c.enablePan for c in controls)
    for view in viewer.views:  # a light at the camera in every scene, kept there in the browser
        assert view.headlight.source == (viewer.camera, "position") and view.headlight.target == (view.light, "position")
        assert view.light in view.scene.children and viewer.camera not in view.scene.children
    assert [p.options for p in viewer.method_pickers] == [tuple(SCHEMES)] * 4  # five methods, four views
    assert viewer.case_picker is None and (viewer.level_slider.min, viewer.level_slider.max) == (0, 2)


def test_explore_opens_at_a_three_quarter_view_framing_the_mesh(methods):
    viewer = viz.explore(methods, view=(20, -60), up="y")
    position = np.array(viewer.camera.position)
    direction = viz.view_direction(20, -60, "y")
    np.testing.assert_allclose(position / np.linalg.norm(position), direction, atol=1e-9)
    looking = Rotation.from_quat(viewer.camera.quaternion).apply([0.0, 0.0, -1.0])  # three.js cameras look down -z
    np.testing.assert_allclose(looking, -direction, atol=1e-9)
    assert Rotation.from_quat(viewer.camera.quaternion).apply([0.0, 1.0, 0.0])[1] > 0  # the y axis points up
    V = methods["midpoint"][0][0]
    centre = (V.min(axis=0) + V.max(axis=0)) / 2
    radius = np.linalg.norm(V - centre, axis=1).max()
    assert radius / np.sin(np.radians(viewer.camera.fov / 2)) <= np.linalg.norm(position) < 2 * radius / np.sin(
        np.radians(viewer.camera.fov / 2))  # the whole mesh in view, and not lost in the distance
    for view in viewer.views:  # the meshes are drawn centred on the point the camera orbits
        np.testing.assert_allclose(view.mesh.position, -centre, atol=1e-12)


def test_a_level_change_rewrites_the_buffers_in_place(methods):
    viewer = viz.explore(methods, color="class", level=1)
    view = viewer.views[1]
    objects = [view.mesh, view.wire, *view.scene.children]
    attributes = {k: view.mesh.geometry.attributes[k] for k in ("position", "color", "index")}
    wire_index = view.wire.geometry.attributes["index"]
    viewer.level_slider.value = 2
    V, F = methods["loop"][2]
    assert [view.mesh, view.wire, *view.scene.children] == objects  # the same scene, mesh and lines
    assert all(view.mesh.geometry.attributes[k] is a for k, a in attributes.items())
    assert view.wire.geometry.attributes["index"] is wire_index
    np.testing.assert_allclose(_array(view, "position"), V, atol=1e-6)  # ... holding level 2 now
    np.testing.assert_array_equal(_array(view, "index").reshape(-1, 3), F)
    np.testing.assert_array_equal(_array(view, "index", "wire").reshape(-1, 2), edge_topology(F)[0])
    assert view.wire.geometry.attributes["position"] is view.mesh.geometry.attributes["position"]
    assert view.rim is None  # a closed mesh has no rim
    assert "level 2 · 1,280 faces" in viewer.headers[1].value


def test_error_colours_use_one_scale_for_every_view_and_level(methods, sphere):
    viewer = viz.explore(methods, color="error", gt=sphere)
    distances = {(m, l): vertex_distances(methods[m][l][0], *sphere) for m in SCHEMES for l in range(3)}
    vmax = np.percentile(np.concatenate(list(distances.values())), 99)
    lo, hi, columns = viewer.scale()
    assert (lo, columns) == (0.0, 1) and np.isclose(hi, vmax)
    cmap = matplotlib.colormaps["inferno"]
    for view, label in zip(viewer.views, viewer.shown):
        expected = cmap(np.clip(distances[label, 2] / vmax, 0, 1))[:, :3]
        np.testing.assert_allclose(_array(view, "color"), expected, atol=1e-6)
        np.testing.assert_allclose(viewer.values("error", label, 2), distances[label, 2])
    assert f"{vmax:.3g}" in viewer.colorbar.value and "distance to the true surface" in viewer.colorbar.value
    assert "mean error" in viewer.headers[0].value
    viewer.level_slider.value = 0  # the scale stays: colours compare across levels too
    assert viewer.scale()[1] == hi
    np.testing.assert_allclose(_array(viewer.views[0], "color"), cmap(np.clip(distances["midpoint", 0] / vmax, 0, 1))[:, :3],
                               atol=1e-6)
    fixed = viz.explore(methods, color="error", gt=sphere, vmax=0.5)
    assert fixed.scale()[1] == 0.5


def test_a_method_picker_changes_its_own_view_only(methods):
    viewer = viz.explore(methods, views=2)
    before = _array(viewer.views[0], "position").copy()
    viewer.method_pickers[1].value = "loop-again"
    assert viewer.shown == ["midpoint", "loop-again"]
    np.testing.assert_allclose(_array(viewer.views[1], "position"), methods["loop-again"][2][0], atol=1e-6)
    np.testing.assert_array_equal(_array(viewer.views[0], "position"), before)


def test_vertex_classes_old_and_new(methods):
    viewer = viz.explore(methods, color="class", level=1)
    old, new = (matplotlib.colors.to_rgb(explorer.CLASSES[c]) for c in ("old", "new"))
    assert explorer.CLASSES == {"old": viz.CLASS_COLORS[0], "new": viz.CLASS_COLORS[1]}  # plot_levels' palette
    n_old = len(methods["midpoint"][0][0])
    colors = _array(viewer.views[0], "color")
    np.testing.assert_allclose(colors[:n_old], np.tile(old, (n_old, 1)), atol=1e-6)
    np.testing.assert_allclose(colors[n_old:], np.tile(new, (len(colors) - n_old, 1)), atol=1e-6)
    viewer.level_slider.value = 0  # the coarse mesh: every vertex is old
    np.testing.assert_allclose(_array(viewer.views[0], "color"), np.tile(old, (n_old, 1)), atol=1e-6)
    assert "old vertices" in viewer.colorbar.value


def test_values_with_columns_get_a_column_slider(methods):
    rng = np.random.default_rng(0)
    weights = {}
    for label, levels in methods.items():  # attention-like: six columns for the new vertices, NaN for the old
        weights[label] = [None]
        for (V_prev, _), (V, _) in zip(levels, levels[1:]):
            w = rng.random((len(V), 6))
            w[:len(V_prev)] = np.nan
            weights[label].append(w)
    viewer = viz.explore(methods, color="attention", values={"attention": weights})
    assert viewer.color_picker.options == ("attention", "class", "none")
    assert viewer.column_slider.max == 5 and viewer.column_slider.layout.display is None
    lo, hi, columns = viewer.scale()
    assert columns == 6 and lo == 0 and np.isclose(hi, np.nanmax([np.nanmax(w) for ws in weights.values() for w in ws[1:]]))
    n_old = len(methods["midpoint"][1][0])
    colors = _array(viewer.views[0], "color").copy()
    np.testing.assert_allclose(colors[:n_old], np.float32(explorer.MISSING_COLOR)[None].repeat(n_old, 0))
    viewer.column_slider.value = 3
    changed = _array(viewer.views[0], "color")
    assert not np.allclose(changed[n_old:], colors[n_old:])
    cmap = matplotlib.colormaps["viridis"]
    np.testing.assert_allclose(changed[n_old:], cmap((weights["midpoint"][2][n_old:, 3] - lo) / (hi - lo))[:, :3], atol=1e-6)
    viewer.level_slider.value = 0  # no weights at level 0: grey
    np.testing.assert_allclose(_array(viewer.views[0], "color"), np.float32(explorer.MISSING_COLOR)[None].repeat(42, 0))
    viewer.color_picker.value = "none"
    assert viewer.column_slider.layout.display == "none" and viewer.colorbar.value == ""
    calls = []

    def weight_of(case, label, level):
        calls.append((case, label, level))
        return weights[label][level]

    lazy = viz.explore(methods, color="attention", values={"attention": weight_of})
    assert (None, "loop", 2) in calls
    np.testing.assert_allclose(_array(lazy.views[1], "color"), _array(viz.explore(
        methods, color="attention", values={"attention": weights}).views[1], "color"))


def test_shapes_get_a_picker_and_their_own_ground_truth(methods, sphere, ico):
    V, F = ico
    box = trimesh.creation.box()
    cube = [(np.asarray(box.vertices) * 3 + 5, np.asarray(box.faces))]
    cube += [(Vl * 3 + 5, Fl) for Vl, Fl in subdivide(np.asarray(box.vertices), np.asarray(box.faces), 2, "midpoint")]
    shapes = {"sphere": {m: methods[m] for m in SCHEMES[:2]}, "cube": {m: cube for m in SCHEMES[:2]}}
    viewer = viz.explore(shapes, color="error", gt={"sphere": sphere})
    assert viewer.case == "sphere" and viewer.case_picker.options == ("sphere", "cube")
    position = viewer.camera.position
    viewer.case_picker.value = "cube"
    np.testing.assert_allclose(_array(viewer.views[0], "position"), cube[2][0], atol=1e-5)
    np.testing.assert_allclose(viewer.views[0].mesh.position, (-5, -5, -5), atol=1e-9)  # framed on the cube
    assert viewer.camera.position != position
    np.testing.assert_allclose(_array(viewer.views[0], "color"), np.float32(explorer.MISSING_COLOR)[None].repeat(len(cube[2][0]), 0))
    assert "cube" in viewer.widget.children[0].value


def test_open_meshes_show_their_rim(ico):
    V, F = ico
    F_open = F[np.all(F != 0, axis=1)]
    levels = {"midpoint": [(V, F_open), *subdivide(V, F_open, 1, "midpoint")]}
    viewer = viz.explore(levels, level=0)
    rim = _array(viewer.views[0], "index", "rim").reshape(-1, 2)
    assert len(rim) == 5 and viewer.views[0].rim.visible  # the pentagon around vertex 0
    fig = viewer.figure()
    fig.canvas.draw()
    n_drawn = len(fig.axes[0].collections[0].get_paths())
    assert n_drawn == len(F_open)  # an open mesh is drawn without back-face culling


def test_wireframe_box_toggles_every_view(methods):
    viewer = viz.explore(methods)
    assert not any(view.wire.visible for view in viewer.views)
    viewer.wireframe_box.value = True
    assert all(view.wire.visible for view in viewer.views)
    viewer.level_slider.value = 1
    assert all(view.wire.visible for view in viewer.views)


def test_a_linked_plot_is_redrawn_with_the_level(methods):
    calls = []

    def plot(ax, case, level):
        calls.append((case, level))
        ax.plot([0, 1, 2], [1, 2, 3])
        ax.axvline(level)

    viewer = viz.explore(methods, plot=plot, views=2)
    first = viewer.plot_image.value
    assert calls == [(None, 2)] and first[:4] == b"\x89PNG"
    viewer.level_slider.value = 1
    assert calls[-1] == (None, 1) and viewer.plot_image.value != first
    fig = viewer.figure()
    assert len(fig.axes) == 3 and fig.axes[2].name == "rectilinear"  # two views and the plot


def test_the_static_render_has_the_layout_of_the_views(methods, sphere):
    viewer = viz.explore(methods, color="error", gt=sphere, title="a sphere")
    viewer.level_slider.value = 1
    fig = viewer.figure()
    views = [ax for ax in fig.axes if ax.name == "3d"]
    assert len(views) == 4 and [ax.get_title().split("\n")[0] for ax in views] == viewer.shown
    assert all("level 1" in ax.get_title() for ax in views) and fig._suptitle.get_text() == "a sphere"
    colorbar = [ax for ax in fig.axes if ax.name != "3d"]
    assert len(colorbar) == 1 and "distance" in colorbar[0].get_xlabel()
    assert _pixels(fig).std() > 10
    bundle = viewer._repr_mimebundle_()
    assert {"image/png", "application/vnd.jupyter.widget-view+json", "text/plain"} <= set(bundle)
    assert bundle["application/vnd.jupyter.widget-view+json"]["model_id"] == viewer.widget.model_id
    assert "level 1" in bundle["text/plain"]


def test_without_widgets_the_static_render_still_shows(methods, monkeypatch, capsys):
    def missing():
        raise ImportError("no ipywidgets here")

    monkeypatch.setattr(explorer, "_widgets", missing)
    viewer = viz.explore(methods, color="class")
    assert viewer.widget is None and viewer.views == []
    assert "interactive viewer unavailable (no ipywidgets here): showing a static render" in capsys.readouterr().out
    bundle = viewer._repr_mimebundle_()
    assert set(bundle) == {"image/png", "text/plain"} and len(bundle["image/png"]) > 1000
    assert len([ax for ax in viewer.figure().axes if ax.name == "3d"]) == 4


def test_update_replaces_the_meshes_and_keeps_the_scale(methods):
    values = {m: [np.linalg.norm(V, axis=1) for V, _ in levels] for m, levels in methods.items()}
    viewer = viz.explore(methods, color="size", values={"size": values})
    scale = viewer.scale()
    positions = viewer.views[0].mesh.geometry.attributes["position"]
    moved = {m: [(2 * V, F) for V, F in levels] for m, levels in methods.items()}
    viewer.update(moved, values={"size": {m: [2 * v for v in vs] for m, vs in values.items()}})
    assert viewer.views[0].mesh.geometry.attributes["position"] is positions
    np.testing.assert_allclose(_array(viewer.views[0], "position"), moved["midpoint"][2][0], atol=1e-6)
    assert viewer.scale() == scale
    assert not np.allclose(_array(viewer.views[0], "color"), viz.explore(methods, color="size", values={
        "size": values}).colors("midpoint"))
    with pytest.raises(ValueError, match="same shapes and methods"):
        viewer.update({"midpoint": methods["midpoint"]})


@pytest.mark.parametrize("args, message", [
    (dict(levels_by_method={}), "non-empty dict"),
    (dict(levels_by_method={"a": [(np.eye(3), [[0, 1, 2]])], "b": [(np.eye(3), [[0, 1, 2]])] * 2}),
     r"same number of levels .* \[1, 2\]"),
    (dict(levels_by_method={"a": [(np.eye(3), [[0, 1, 5]])]}), "a, level 0: face 0 has vertex index out of range"),
    (dict(levels_by_method={"a": [(np.eye(3), [[0, 1, 2]])]}, color="error"), r"give gt=\(V_gt, F_gt\)"),
    (dict(levels_by_method={"a": [(np.eye(3), [[0, 1, 2]])]}, color="attention"), "unknown colour mode 'attention'"),
    (dict(levels_by_method={"a": [(np.eye(3), [[0, 1, 2]])]}, views=2), "views must be 1 to 1"),
    (dict(levels_by_method={"a": [(np.eye(3), [[0, 1, 2]])]}, level=3), "level 3 is not among levels 0..0"),
    (dict(levels_by_method={"a": [(np.eye(3), [[0, 1, 2]])]}, values={"class": {}}), "cannot be called"),
    (dict(levels_by_method={"s": {"a": [(np.eye(3), [[0, 1, 2]])]}, "t": {"b": [(np.eye(3), [[0, 1, 2]])]}}),
     "same methods"),
])
def test_explore_refuses_bad_input(args, message):
    with pytest.raises(ValueError, match=message):
        viz.explore(**args)


def test_values_of_the_wrong_length_are_refused(methods):
    with pytest.raises(ValueError, match=r"values 'w', midpoint, level 2: shape \(7,\), but the mesh has 642 vertices"):
        viz.explore(methods, color="w", values={"w": lambda case, label, level: np.zeros(7)})
