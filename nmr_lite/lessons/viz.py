"""Looking at meshes: every viewer and figure, in one namespace.

* Static matplotlib figures, which show in exported HTML and in print
  (:mod:`nmr_lite.lessons.figures`): :func:`render`, :func:`render_compare`,
  :func:`save_figure`, :func:`plot_history`, :func:`view_direction`;
  :func:`map_colors`, which maps the colour argument of every viewer and
  figure, and :data:`CLASS_COLORS`, the palette of discrete classes.
* One mesh at a time, interactive (:mod:`nmr_lite.lessons.viewers`): :func:`plot`,
  :func:`plot_levels` with a level slider, :func:`compare`; drawn by meshplot
  where it is installed, else by pythreejs.
* Several methods level by level in linked views (:mod:`nmr_lite.lessons.explorer`):
  :func:`explore`, which returns an :class:`Explorer`.
"""

from nmr_lite.lessons.explorer import Explorer, explore
from nmr_lite.lessons.figures import (BASE_COLOR, CLASS_COLORS, map_colors, plot_history, render, render_compare, save_figure,
                              view_direction)
from nmr_lite.lessons.viewers import compare, default_backend, plot, plot_levels

__all__ = ["BASE_COLOR", "CLASS_COLORS", "Explorer", "compare", "default_backend", "explore", "map_colors", "plot",
           "plot_history", "plot_levels", "render", "render_compare", "save_figure", "view_direction"]
