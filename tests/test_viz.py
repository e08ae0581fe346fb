"""Viewer: colour mapping, the pythreejs widget, the meshplot adapter, static renders."""

import sys
import types

import ipywidgets as widgets
import matplotlib
import numpy as np
import pytest
import trimesh

from nmr_lite import viz
from nmr_lite.topology import edge_topology, midpoint_subdivide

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
    assert np.asarray(view.wire.geometry.attributes["position"].array).shape == (2 * len(edge_topology(F)[0]), 3)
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
    V = 3 * V + [10.0, 0, 0]  # off the origin: the camera looks at the mesh, not at 0
    for view, up in (((20, -60), "y"), ((25, -60), "z")):
        camera = viz.plot_levels([(V, F)], view=view, up=up, backend="pythreejs").view.camera
        position, centre = np.asarray(camera.position), np.array([10.0, 0, 0])
        direction = (position - centre) / np.linalg.norm(position - centre)
        # the direction of render's camera, mapped back from matplotlib's z-up axes to the mesh's
        assert np.allclose(direction, viz._UP[up].T @ viz.view_direction(*view))
        assert abs(direction @ np.eye(3)).max() < 0.9  # a three-quarter view, not down an axis
        assert np.allclose(camera.up, viz._UP[up].T[:, 2])  # the mesh's up axis is up on the screen
        # framed: the bounding sphere (radius 3) just fits in the vertical field of view
        half_angle = np.degrees(np.arcsin(3 / np.linalg.norm(position - centre)))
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
    monkeypatch.setattr(viz.importlib.util, "find_spec", lambda name: None)
    assert viz.default_backend() == "pythreejs"
    monkeypatch.setattr(viz.importlib.util, "find_spec", lambda name: object())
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
