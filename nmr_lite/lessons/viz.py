"""Looking at meshes: every viewer and figure in one namespace.

Static matplotlib figures (:mod:`nmr_lite.lessons.figures`), interactive viewers of one mesh
(:mod:`nmr_lite.lessons.viewers`), and linked views of several methods level by level
(:mod:`nmr_lite.lessons.explorer`).
"""

from nmr_lite.lessons.explorer import Explorer, explore
from nmr_lite.lessons.figures import (BASE_COLOR, CLASS_COLORS, map_colors, plot_history, render, render_compare, save_figure,
                              view_direction)
from nmr_lite.lessons.viewers import compare, default_backend, plot, plot_levels

__all__ = ["BASE_COLOR", "CLASS_COLORS", "Explorer", "compare", "default_backend", "explore", "map_colors", "plot",
           "plot_history", "plot_levels", "render", "render_compare", "save_figure", "view_direction"]
