"""Static figures of meshes: matplotlib renders that show in exported HTML and in print.

Faces are Lambert-shaded by a light near the camera and depth-sorted by matplotlib's
``Poly3DCollection``. :func:`map_colors` and :data:`CLASS_COLORS` are shared with the
interactive viewers, so that they look like these figures.
"""

import json
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from nmr_lite.mesh.checks import check_arrays

BASE_COLOR = (0.62, 0.74, 0.90)
"""RGB of a mesh drawn without colours (a light blue, as in the paper's figures)."""

CLASS_COLORS = ("crimson", "gold", "tab:green", "tab:purple", "tab:orange", "tab:cyan")
"""Colours of discrete classes (e.g. vertex valences), in order: the same in a viewer's legend and a static figure."""


def map_colors(c, n_vertices, n_faces, cmap="viridis", vmin=None, vmax=None):
    """Turn the colour argument of the viewers and figures into RGB per vertex or per face.

    Parameters
    ----------
    c : None, str, (3,) RGB, (n,) scalars or (n, 3) RGB in [0, 1]
        ``n`` is the vertex count (wins when ``nV == nF``) or the face count. Scalars go through
        ``cmap``, scaled to ``[vmin, vmax]`` (default: their range); ``None`` is :data:`BASE_COLOR`;
        a string is a matplotlib colour name.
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
        If the length matches neither count, or values are not finite or RGB outside [0, 1].

    Examples
    --------
    >>> colors, per = map_colors(np.array([0.0, 1.0, 2.0, 3.0]), 4, 4)  # 4 scalars: per vertex
    >>> colors.shape, colors.dtype, per, map_colors(np.ones(6), 4, 6)[1]
    ((4, 3), dtype('float32'), 'vertex', 'face')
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


_UP = {"y": np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]), "z": np.eye(3)}  # to matplotlib's z-up axes


def view_direction(elev, azim, up="z"):
    """Unit vector (3,) towards a camera at ``(elev, azim)`` degrees (as ``Axes3D.view_init``), in the mesh's axes.

    ``up`` (``"z"`` or ``"y"``) is the mesh axis that points up on the page, as in :func:`render`.

    Examples
    --------
    >>> view_direction(90, 0).round(12).tolist(), view_direction(90, 0, up="y").round(12).tolist()
    ([0.0, 0.0, 1.0], [0.0, 1.0, 0.0])
    """
    if up not in _UP:
        raise ValueError(f"up must be 'y' or 'z', got {up!r}")
    elev, azim = np.radians(elev), np.radians(azim)
    return _UP[up].T @ np.array([np.cos(elev) * np.cos(azim), np.cos(elev) * np.sin(azim), np.sin(elev)])


def render(V, F, c=None, ax=None, view=(20, -60), up="y", *, cmap="viridis", wireframe=False, cull=True,
           ambient=0.35, title=None, vmin=None, vmax=None):
    """Static, Lambert-shaded matplotlib picture of a mesh; returns the Figure.

    Parameters
    ----------
    V, F : (nV, 3) float array, (nF, 3) int array
    c : colours, optional
        :func:`map_colors`; per-vertex colours are averaged per face.
    ax : mpl_toolkits.mplot3d.Axes3D, optional
        Default: a new 4 x 4 inch figure.
    view : (elev, azim) in degrees
    up : {"y", "z"}
        The mesh axis that points up on the page (OBJ files are usually y-up).
    cmap, vmin, vmax, title
    wireframe : bool
        Draw the edges in thin black lines.
    cull : bool
        Drop faces turned away from the camera (for closed, outward-oriented meshes).
    ambient : float in [0, 1]
        Light that reaches faces turned away from the light.

    Examples
    --------
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> fig = render(V, [[0, 2, 1], [0, 3, 2], [0, 1, 3], [1, 2, 3]], c=V[:, 0], up="z", title="tetrahedron")
    >>> len(fig.axes)
    1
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
    facing = normals @ view_direction(*view)  # positive where the camera sees the face's front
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


def render_compare(meshes, titles=None, c=None, view=(20, -60), up="y", cmap="viridis", *, wireframe=False,
                   size=3.0, vmin=None, vmax=None):
    """A row of :func:`render` pictures of ``meshes`` (a list of ``(V, F)``) in one Figure.

    ``titles`` and ``c`` hold one entry per mesh; ``size`` is inches per panel; ``vmin`` and
    ``vmax`` give all panels one colour scale. Refuses (``ValueError``) no meshes, or lists of
    other lengths.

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
        render(V, F, ci, fig.add_subplot(1, n, i + 1, projection="3d"), view, up, cmap=cmap, wireframe=wireframe,
               title=t, vmin=vmin, vmax=vmax)
    return fig


def save_figure(fig, path, dpi=150):
    """Save a Figure to ``path`` at ``dpi``, creating its folder; returns the ``Path``.

    Examples
    --------
    >>> import tempfile
    >>> fig, _ = plt.subplots()
    >>> save_figure(fig, Path(tempfile.mkdtemp()) / "figures" / "empty.png", dpi=20).is_file()
    True
    >>> plt.close(fig)
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    return path


def plot_history(history, ax=None, title=None):
    """Plot the loss per level, training (solid) and validation (dashed), on a log scale; returns the Axes.

    ``history`` is :func:`nmr_lite.training.train.train`'s (a list of dicts), a run folder or its
    ``history.json``.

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
