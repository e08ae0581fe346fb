"""Real-browser check: ``nmr_lite.viz.plot`` draws a 3D view in JupyterLab.

Not part of the default run (marker ``browser``). It needs, besides requirements.txt:

    pip install playwright                        # the Python package only; never `playwright install`
    apt-get update && apt-get install -y chromium  # Debian's browser, driven at /usr/bin/chromium

and runs with

    python -m pytest -m browser tests/browser -s

It starts JupyterLab on a free localhost port (no token, no browser) in a temporary
folder holding a one-cell notebook that plots an icosphere, opens it in headless
Chromium (WebGL through SwiftShader, software), runs all cells, waits for the
pythreejs canvas and checks that the screenshot of that canvas is not blank.
Set ``NMR_LITE_SCREENSHOT`` to a file name to keep the screenshot.
"""

import io
import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import nbformat
import numpy as np
import pytest

pytestmark = pytest.mark.browser

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
CELL = """\
import trimesh
from nmr_lite import viz
sphere = trimesh.creation.icosphere(2)
viz.plot(sphere.vertices, sphere.faces, c=sphere.vertices[:, 1], wireframe=True, backend="pythreejs")"""


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def jupyterlab(tmp_path):
    """URL of a JupyterLab serving a copy of the one-cell viewer notebook."""
    if not Path(CHROMIUM).exists():
        pytest.skip(f"no Chromium at {CHROMIUM}: apt-get update && apt-get install -y chromium")
    pytest.importorskip("playwright", reason="pip install playwright (not `playwright install`)")
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(CELL)])
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nbformat.write(nb, tmp_path / "viewer.ipynb")
    port = _free_port()
    log = open(tmp_path / "server.log", "w")
    server = subprocess.Popen(
        [sys.executable, "-m", "jupyterlab", "--no-browser", f"--port={port}", "--ip=127.0.0.1",
         "--allow-root", "--IdentityProvider.token=", "--ServerApp.disable_check_xsrf=True",
         "--LabApp.expose_app_in_browser=True", f"--ServerApp.root_dir={tmp_path}"],
        cwd=tmp_path, env={**os.environ, "JUPYTER_RUNTIME_DIR": str(tmp_path / "runtime")},
        stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        for _ in range(120):
            try:
                urllib.request.urlopen(f"{url}/api/status", timeout=1)
                break
            except OSError:
                if server.poll() is not None:
                    pytest.fail(f"JupyterLab exited: {(tmp_path / 'server.log').read_text()[-2000:]}")
                time.sleep(0.5)
        else:
            pytest.fail(f"JupyterLab did not answer on {url} within 60 s")
        yield url
    finally:
        server.terminate()
        server.wait(timeout=30)
        log.close()


def test_plot_draws_a_nonblank_canvas_in_jupyterlab(jupyterlab, tmp_path):
    from PIL import Image
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 1280, "height": 900})
        console = []
        page.on("console", lambda msg: console.append(f"{msg.type}: {msg.text}"))
        page.goto(f"{jupyterlab}/lab/tree/viewer.ipynb")
        page.wait_for_selector(".jp-Notebook .jp-Cell", timeout=60_000)
        # wait for the kernel, then Run All through JupyterLab's own command
        page.wait_for_function("window.jupyterapp && window.jupyterapp.shell.currentWidget"
                               " && window.jupyterapp.shell.currentWidget.sessionContext"
                               " && window.jupyterapp.shell.currentWidget.sessionContext.session"
                               " && window.jupyterapp.shell.currentWidget.sessionContext.session.kernel"
                               " && window.jupyterapp.shell.currentWidget.sessionContext.session.kernel"
                               ".connectionStatus === 'connected'", timeout=60_000)
        page.evaluate("window.jupyterapp.commands.execute('notebook:run-all-cells')")
        canvas = page.wait_for_selector(".jp-OutputArea-output canvas", state="visible", timeout=90_000)
        page.wait_for_timeout(3000)  # let the renderer draw a few frames
        shot = canvas.screenshot()
        page.screenshot(path=str(tmp_path / "page.png"))
        page.click(".jp-OutputArea-output input[type=checkbox]")  # wireframe off
        page.wait_for_timeout(2000)
        shot_without_wireframe = canvas.screenshot()
        outputs = page.inner_text(".jp-OutputArea")
        browser.close()

    keep = os.environ.get("NMR_LITE_SCREENSHOT")
    if keep:
        Path(keep).write_bytes(shot)
        shutil.copy(tmp_path / "page.png", Path(keep).with_name(Path(keep).stem + "_page.png"))
        print(f"canvas screenshot saved to {keep}")
    assert "Error" not in outputs, f"the output area shows an error: {outputs[:500]}\n" + "\n".join(console[-20:])
    pixels, plain = (np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)
                     for png in (shot, shot_without_wireframe))
    assert pixels.shape[0] > 100 and pixels.shape[1] > 100, f"canvas only {pixels.shape[:2]} pixels"
    coloured = (np.abs(pixels - pixels[0, 0]).sum(axis=2) > 30).mean()
    print(f"canvas {pixels.shape[1]}x{pixels.shape[0]}, pixel std {pixels.std():.1f}, "
          f"{100 * coloured:.1f}% of pixels differ from the background")
    assert pixels.std() > 10 and coloured > 0.05, "the 3D canvas is blank:\n" + "\n".join(console[-20:])
    changed = (np.abs(pixels - plain).sum(axis=2) > 30).mean()
    print(f"unticking the wireframe box changed {100 * changed:.1f}% of the canvas")
    assert changed > 0.005, "the wireframe checkbox did not change the picture"
