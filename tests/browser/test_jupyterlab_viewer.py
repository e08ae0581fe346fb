"""Real-browser check: ``nmr_lite.lessons.viz.plot`` draws a 3D view in JupyterLab (marker ``browser``; see conftest.py).

JupyterLab serves a temporary folder holding a one-cell notebook that plots an
icosphere; headless Chromium runs all cells, waits for the pythreejs canvas and
checks that its screenshot is not blank and that the wireframe checkbox changes
it. Set ``NMR_LITE_SCREENSHOT`` to a file name to keep the screenshot.
"""

import os
import shutil
from pathlib import Path

import nbformat
import pytest

from tests.browser.lab import changed_fraction, drawn_fraction, jupyterlab, open_notebook, pixels, run_all

pytestmark = pytest.mark.browser

CELL = """\
import trimesh
from nmr_lite.lessons import viz
sphere = trimesh.creation.icosphere(2)
viz.plot(sphere.vertices, sphere.faces, c=sphere.vertices[:, 1], wireframe=True, backend="pythreejs")"""


def test_plot_draws_a_nonblank_canvas_in_jupyterlab(browser, tmp_path):
    root = tmp_path / "root"
    root.mkdir()
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(CELL)])
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nbformat.write(nb, root / "viewer.ipynb")
    console = []
    with jupyterlab(root) as url:
        page = open_notebook(browser, url, "viewer.ipynb", console)
        run_all(page, timeout=120)
        canvas = page.wait_for_selector(".jp-OutputArea-output canvas", state="visible", timeout=90_000)
        page.wait_for_timeout(3000)  # let the renderer draw a few frames
        shot = canvas.screenshot()
        page.screenshot(path=str(tmp_path / "page.png"))
        page.click(".jp-OutputArea-output input[type=checkbox]")  # wireframe off
        page.wait_for_timeout(2000)
        shot_without_wireframe = canvas.screenshot()
        outputs = page.inner_text(".jp-OutputArea")
        page.close()

    keep = os.environ.get("NMR_LITE_SCREENSHOT")
    if keep:
        Path(keep).write_bytes(shot)
        shutil.copy(tmp_path / "page.png", Path(keep).with_name(Path(keep).stem + "_page.png"))
        print(f"canvas screenshot saved to {keep}")
    assert "Error" not in outputs, f"the output area shows an error: {outputs[:500]}\n" + "\n".join(console[-20:])
    image, plain = pixels(shot), pixels(shot_without_wireframe)
    assert image.shape[0] > 100 and image.shape[1] > 100, f"canvas only {image.shape[:2]} pixels"
    print(f"canvas {image.shape[1]}x{image.shape[0]}, pixel std {image.std():.1f}, "
          f"{100 * drawn_fraction(image):.1f}% of pixels differ from the background")
    assert image.std() > 10 and drawn_fraction(image) > 0.05, "the 3D canvas is blank:\n" + "\n".join(console[-20:])
    changed = changed_fraction(image, plain)
    print(f"unticking the wireframe box changed {100 * changed:.1f}% of the canvas")
    assert changed > 0.005, "the wireframe checkbox did not change the picture"
