"""Time of a level change in ``nmr_lite.lessons.viz.explore``'s linked views, on this machine.

    python benchmarks/bench_viewer.py             # 4 views of the gear, level 2 -> 3 (32,000 faces)
    python benchmarks/bench_viewer.py --repeat 5

Four methods (midpoint, Loop, modified butterfly, nmr-fish) refine
``data_small/test/gear_coarse.ply`` (500 faces) to level 3 (32,000 faces each),
in four linked views coloured by the distance to the ground truth. A level change
is a change of the level slider: every view writes the level's positions, faces,
edges and colours into its existing pythreejs buffers and the widgets serialise
them for the browser. Printed: wall and CPU seconds of the first change to each
level (which also computes the edges and colours of that level) and the median of
the later ones, and the bytes of buffer data one change sends. Outside a kernel
there is no front end to send to, so the socket write and the browser's upload
are not in these figures; ``tests/browser`` times the change in JupyterLab, from
the slider to the redrawn canvas.
"""

import argparse
import time
from pathlib import Path

import numpy as np

from nmr_lite.lessons import viz
from nmr_lite.evaluation.benchmark import refine_timed, resolve_methods
from nmr_lite.mesh.io import load_mesh

DATA = Path(__file__).resolve().parents[1] / "data_small" / "test"


def timed(fn):
    wall, cpu = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - wall, time.process_time() - cpu


def buffer_bytes(viewer):
    """Bytes of the arrays the views draw: what one level change sends to the browser."""
    total = 0
    for view in viewer.views:
        attributes = {id(a): a for obj in (view.mesh, view.wire, view.rim) if obj is not None
                      for a in obj.geometry.attributes.values()}
        total += sum(np.asarray(a.array).nbytes for a in attributes.values())
    return total


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=5, help="changes back and forth after the first ones")
    args = parser.parse_args()
    coarse = load_mesh(DATA / "gear_coarse.ply")
    gt = load_mesh(DATA / "gear_gt.ply", validate=False)
    methods = resolve_methods(["midpoint", "loop", "modified-butterfly", "nmr-fish"])
    levels = {m.label: [coarse, *(step[:2] for step in refine_timed(*coarse, m, 3))] for m in methods}
    wall, cpu = timed(lambda: viz.explore(levels, color="error", gt=gt, level=2))
    viewer = viz.explore(levels, color="error", gt=gt, level=2)
    print(f"gear, 4 views: level 3 has {len(levels['loop'][3][1]):,} faces a view; "
          f"building the viewer (distances of all levels, level 2 drawn): wall {wall:.3f} s, CPU {cpu:.3f} s")
    slider = viewer.level_slider
    rows = []
    for target in (3, 2):
        wall, cpu = timed(lambda: setattr(slider, "value", target))
        rows.append((f"first change to level {target}", wall, cpu))
    warm = {3: [], 2: []}
    for _ in range(args.repeat):
        for target in (3, 2):
            warm[target].append(timed(lambda: setattr(slider, "value", target)))
    for target in (3, 2):
        wall, cpu = np.median(np.array(warm[target]), axis=0)
        rows.append((f"later changes to level {target} (median of {args.repeat})", wall, cpu))
    slider.value = 3
    print(f"{'':44s} {'wall (s)':>9s} {'CPU (s)':>8s}")
    for name, wall, cpu in rows:
        print(f"{name:44s} {wall:9.3f} {cpu:8.3f}")
    print(f"buffer data of level 3 in the four views: {buffer_bytes(viewer) / 1e6:.1f} MB")


if __name__ == "__main__":
    main()
