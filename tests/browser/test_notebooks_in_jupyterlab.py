"""Every lesson, run in JupyterLab in headless Chromium (quick mode): its figures draw and its viewers respond.

Marker ``browser`` (not in the default run; setup in lab.py). JupyterLab serves a
copy of ``notebooks/`` beside links to ``data_small``, ``docs`` and
``pyproject.toml``, with ``NMR_LITE_QUICK=1`` for the kernels. For each lesson
the test runs all cells through JupyterLab's "Run All" and checks that

* no cell output holds an error, and no widget failed to display;
* every 3D canvas (pythreejs) is drawn and not blank;
* in every linked viewer (``nmr_lite.lessons.viz.explore``, DOM class ``nmr-explorer``)
  orbiting the first view turns its neighbours, dragging a slider changes the
  canvases, and changing a dropdown (a view's method picker, else the colour
  picker) changes them; the time from releasing the level slider onto the
  largest level to the redrawn canvas is printed;
* once saved by JupyterLab (widget state kept), ``jupyter nbconvert --to html``
  keeps every viewer: its widget state is in the page, and the static render
  (PNG) of every linked viewer is there too, which is what the page shows once
  the widget state is stripped.

Screenshots (every canvas, every viewer before and after each interaction, the
exported page without widget state) go to ``NMR_LITE_SCREENSHOTS``, default
``out/browser-screenshots``.
"""

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import nbformat
import pytest

from tests.browser.lab import cell_errors, changed_fraction, drawn_fraction, jupyterlab, open_notebook, pixels, run_all

pytestmark = pytest.mark.browser

REPO = Path(__file__).resolve().parents[2]
LESSONS = sorted((REPO / "notebooks").glob("[0-9][0-9]_*.ipynb"))
SHOTS = Path(os.environ.get("NMR_LITE_SCREENSHOTS", REPO / "out" / "browser-screenshots"))
VIEW_MIME = "application/vnd.jupyter.widget-view+json"
STATE_MIME = "application/vnd.jupyter.widget-state+json"


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """(URL, root) of a JupyterLab serving a copy of the lessons, kernels in quick mode."""
    root = tmp_path_factory.mktemp("lab") / "repo"
    (root / "notebooks").mkdir(parents=True)
    for path in LESSONS:
        shutil.copy(path, root / "notebooks")
    for name in ("data_small", "docs", "pyproject.toml"):
        (root / name).symlink_to(REPO / name)
    SHOTS.mkdir(parents=True, exist_ok=True)
    for old in SHOTS.glob("*.png"):
        old.unlink()
    with jupyterlab(root, env={"NMR_LITE_QUICK": "1"}) as url:
        yield url, root


def _drag(page, box, dx, dy, steps=8):
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    for k in range(1, steps + 1):
        page.mouse.move(x + dx * k / steps, y + dy * k / steps)
    page.mouse.up()


def _shots(canvases):
    return [pixels(c.screenshot()) for c in canvases]


def _settle(page, canvases, before, seconds=20):
    """Screenshots of ``canvases`` once one differs from ``before`` (or after ``seconds``), and the time it took."""
    start = time.perf_counter()
    while True:
        now = _shots(canvases)
        if max(changed_fraction(b, a) for b, a in zip(before, now)) > 0.005 or time.perf_counter() - start > seconds:
            waited = time.perf_counter() - start
            page.wait_for_timeout(500)  # the other views draw on the same message
            return _shots(canvases), waited
        page.wait_for_timeout(100)


def _move_slider(page, slider, to_right):
    handle, track = slider.query_selector(".noUi-handle"), slider.query_selector(".noUi-target")
    handle.scroll_into_view_if_needed()  # a viewer taller than the window scrolls its controls out of reach
    h, t = handle.bounding_box(), track.bounding_box()
    target = t["x"] + t["width"] + 20 if to_right else t["x"] - 20
    _drag(page, h, target - (h["x"] + h["width"] / 2), 0)


def check_explorer(page, explorer, tag):
    """Orbit, slider and dropdown of one linked viewer change what it draws; returns a line for the report."""
    explorer.scroll_into_view_if_needed()
    canvases = explorer.query_selector_all(".jupyter-threejs")
    for canvas in canvases:  # wake renderers the pool froze into pictures
        canvas.hover()
    page.wait_for_timeout(1000)
    before = _shots(canvases)
    explorer.screenshot(path=str(SHOTS / f"{tag}.png"))
    _drag(page, canvases[0].bounding_box(), 70, 30)
    after, _ = _settle(page, canvases, before)
    explorer.screenshot(path=str(SHOTS / f"{tag}_orbited.png"))
    turned = [changed_fraction(b, a) for b, a in zip(before, after)]
    assert turned[0] > 0.01, f"{tag}: dragging on the first view did not turn it ({turned})"
    assert all(t > 0.005 for t in turned[1:]), f"{tag}: orbiting the first view did not turn its neighbours ({turned})"

    sliders = [s for s in explorer.query_selector_all(".widget-slider") if s.is_visible()]
    assert sliders, f"{tag}: no slider"
    slider = sliders[0]
    level = "level" in slider.inner_text()
    before = after
    _move_slider(page, slider, to_right=not level)  # a level slider opens at the last level: go to the first
    after, _ = _settle(page, canvases, before)
    explorer.screenshot(path=str(SHOTS / f"{tag}_slider.png"))
    moved = [changed_fraction(b, a) for b, a in zip(before, after)]
    assert max(moved) > 0.01, f"{tag}: dragging the slider {slider.inner_text()!r} changed nothing ({moved})"
    line = f"{tag}: orbit turned {', '.join(f'{t:.0%}' for t in turned)}; slider changed {max(moved):.0%}"
    if level:  # back to the largest level, timed
        before = after
        _move_slider(page, slider, to_right=True)
        after, seconds = _settle(page, canvases, before)
        faces = re.findall(r"level \d+ · ([\d,]+) faces", explorer.inner_text())
        line += f"; level change to {faces[0] if faces else '?'} faces a view: {seconds:.2f} s to the redrawn canvas"

    selects = [s for s in explorer.query_selector_all("select") if s.is_visible()]
    select = selects[-1]  # the last view's method picker, or else the colour picker
    options = select.eval_on_selector_all("option", "options => options.map(o => o.value)")
    current = select.input_value()
    before = after
    select.select_option(next(o for o in options if o != current))
    after, _ = _settle(page, canvases, before)
    explorer.screenshot(path=str(SHOTS / f"{tag}_dropdown.png"))
    picked = max(changed_fraction(b, a) for b, a in zip(before, after))
    assert picked > 0.01, f"{tag}: choosing {select.input_value()!r} in a dropdown changed nothing"
    return line + f"; dropdown changed {picked:.0%}"


def check_export(path, tag):
    """The saved notebook, exported to HTML, keeps its viewers (widget state) and their static renders."""
    nb = nbformat.read(path, as_version=4)
    state = nb.metadata.get("widgets", {}).get(STATE_MIME, {}).get("state", {})
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if VIEW_MIME in o.get("data", {})]
    explorers = [o for o in outputs if o["data"].get("text/plain", "").startswith("<Explorer")]
    missing = [o["data"][VIEW_MIME]["model_id"] for o in outputs if o["data"][VIEW_MIME]["model_id"] not in state]
    assert not missing, f"{tag}: the saved notebook lacks the widget state of {len(missing)} viewer(s)"
    assert all("image/png" in o["data"] for o in explorers), f"{tag}: a linked viewer without its static render"
    html = subprocess.run([sys.executable, "-m", "jupyter", "nbconvert", "--to", "html", "--stdout", str(path)],
                          capture_output=True, text=True, check=True).stdout
    for o in outputs:
        assert o["data"][VIEW_MIME]["model_id"] in html, f"{tag}: the exported page lost a viewer"
    assert STATE_MIME in html
    nb.metadata.pop("widgets")  # as JupyterLab saves by default: outputs without widget state
    stripped = path.with_name(path.stem + "_without_widget_state.ipynb")
    nbformat.write(nb, stripped)
    subprocess.run([sys.executable, "-m", "jupyter", "nbconvert", "--to", "html", str(stripped)], capture_output=True,
                   check=True)
    page_html = stripped.with_suffix(".html").read_text()
    n_png = page_html.count('src="data:image/png;base64')
    n_static = sum("image/png" in c.outputs[i].get("data", {}) for c in nb.cells if c.cell_type == "code"
                   for i in range(len(c.outputs)))
    assert n_png >= n_static >= len(explorers), f"{tag}: the exported page shows {n_png} of {n_static} pictures"
    return stripped.with_suffix(".html"), len(outputs), len(explorers)


@pytest.mark.parametrize("path", LESSONS, ids=[p.stem for p in LESSONS])
def test_lesson_runs_and_its_viewers_respond_in_jupyterlab(lab, browser, path):
    url, root = lab
    tag = path.stem[:2]
    console = []
    page = open_notebook(browser, url, f"notebooks/{path.name}", console)
    seconds = run_all(page, timeout=600)
    page.wait_for_timeout(2000)
    errors = cell_errors(page)
    assert not errors, f"{path.name}: cells failed: {errors}\n" + "\n".join(console[-20:])
    text = page.inner_text(".jp-Notebook")
    assert "Error displaying widget" not in text, f"{path.name}: a widget failed to display"
    report = [f"{path.name}: ran in {seconds:.0f} s"]
    views = [v for v in page.query_selector_all(".jp-OutputArea-output .jupyter-threejs") if v.is_visible()]
    assert views, f"{path.name}: no 3D view"
    for k, view in enumerate(views):
        view.scroll_into_view_if_needed()
        view.hover()
        page.wait_for_timeout(300)
        image = pixels(view.screenshot(path=str(SHOTS / f"{tag}_view{k}.png")))
        assert drawn_fraction(image) > 0.02 and image.std() > 5, f"{path.name}: 3D view {k} is blank"
    explorers = [e for e in page.query_selector_all(".nmr-explorer") if e.is_visible()]
    if tag != "01":
        assert explorers, f"{path.name}: no linked viewer (viz.explore)"
    for e, explorer in enumerate(explorers):
        report.append(check_explorer(page, explorer, f"{tag}_explorer{e}"))
    page.evaluate("window.jupyterapp.commands.execute('docmanager:save')")
    page.wait_for_timeout(3000)
    page.evaluate("window.jupyterapp.serviceManager.sessions.shutdownAll()")
    page.close()
    exported, n_viewers, n_explorers = check_export(root / "notebooks" / path.name, tag)
    export_page = browser.new_page(viewport={"width": 1600, "height": 1000})
    export_page.goto(exported.as_uri())
    images = export_page.query_selector_all("img")
    if n_explorers:
        images[-1].scroll_into_view_if_needed()
        images[-1].screenshot(path=str(SHOTS / f"{tag}_exported_static.png"))
    export_page.close()
    report.append(f"{len(views)} canvases drawn; exported with {n_viewers} viewer(s) in the widget state, "
                  f"{n_explorers} static render(s)")
    print("\n".join(report))
