"""JupyterLab in headless Chromium: the helpers of the ``browser`` tests (fixtures in conftest.py).

They need, besides requirements.txt (which has the ``playwright`` package):

    apt-get update && apt-get install -y chromium  # Debian's browser, driven at /usr/bin/chromium

never ``playwright install`` (it downloads browsers). Run them with

    NMR_LITE_QUICK=1 python -m pytest -m browser tests/browser -s

:func:`jupyterlab` starts a JupyterLab server on a free localhost port (no token,
no browser, its own settings: no news, no autosave, every cell rendered, widget
state saved with the notebook); :func:`browser` is a headless Chromium whose
WebGL is SwiftShader's (software). The helpers open a notebook, run all its cells
through JupyterLab's own command and read the result back from the page.
"""

import io
import json
import os
import socket
import subprocess
import sys
import time
import urllib.request
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
SETTINGS = {  # JupyterLab user settings of the test server
    "@jupyterlab/apputils-extension/notification": {"fetchNews": "false", "checkForUpdates": False},
    "@jupyterlab/docmanager-extension/plugin": {"autosave": False},
    "@jupyterlab/notebook-extension/tracker": {"windowingMode": "none"},  # every cell in the page, not only visible ones
    "@jupyter-widgets/jupyterlab-manager/plugin": {"saveState": True},  # a saved notebook keeps its widgets
}
KERNEL = "window.jupyterapp.shell.currentWidget.sessionContext.session.kernel"


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def jupyterlab(root, env=None):
    """URL of a JupyterLab serving ``root``, running kernels with ``env`` added to this process's environment."""
    root = Path(root)
    state = root.parent / f"{root.name}_jupyter"
    for plugin, values in SETTINGS.items():
        path = state / "settings" / f"{plugin}.jupyterlab-settings"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(values))
    port = _free_port()
    server_env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}  # kernels draw inline, as for a student
    server_env.update({"JUPYTER_RUNTIME_DIR": str(state / "runtime"), **(env or {})})
    log = open(state / "server.log", "w")
    server = subprocess.Popen(
        [sys.executable, "-m", "jupyterlab", "--no-browser", f"--port={port}", "--ip=127.0.0.1", "--allow-root",
         "--IdentityProvider.token=", "--ServerApp.disable_check_xsrf=True", "--LabApp.expose_app_in_browser=True",
         f"--ServerApp.root_dir={root}", f"--LabApp.user_settings_dir={state / 'settings'}",
         f"--LabApp.workspaces_dir={state / 'workspaces'}"],
        cwd=root, env=server_env, stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        for _ in range(240):
            try:
                urllib.request.urlopen(f"{url}/api/status", timeout=1)
                break
            except OSError:
                if server.poll() is not None:
                    pytest.fail(f"JupyterLab exited: {(state / 'server.log').read_text()[-2000:]}")
                time.sleep(0.5)
        else:
            pytest.fail(f"JupyterLab did not answer on {url} within 120 s")
        yield url
    finally:
        server.terminate()
        server.wait(timeout=30)
        log.close()


def open_notebook(browser, url, path, console):
    """A new page showing the notebook at ``path`` (relative to the server's root), its kernel connected."""
    page = browser.new_page(viewport={"width": 1600, "height": 1000})
    page.on("console", lambda msg: console.append(f"{msg.type}: {msg.text}"))
    page.goto(f"{url}/lab/tree/{path}?reset")  # a fresh workspace: no tab of an earlier notebook comes back
    page.wait_for_selector(".jp-Notebook .jp-Cell", timeout=120_000)
    page.wait_for_function(f"window.jupyterapp && window.jupyterapp.shell.currentWidget"
                           f" && window.jupyterapp.shell.currentWidget.sessionContext"
                           f" && window.jupyterapp.shell.currentWidget.sessionContext.session"
                           f" && {KERNEL} && {KERNEL}.connectionStatus === 'connected'", timeout=120_000)
    return page


def run_all(page, timeout):
    """Run every cell (JupyterLab's "Run All"); wait until all ran or one failed. Returns the seconds taken."""
    start = time.perf_counter()
    page.evaluate("window.jupyterapp.commands.execute('notebook:run-all-cells')")
    idle_with_error = 0
    while time.perf_counter() - start < timeout:
        page.wait_for_timeout(2000)
        state = page.evaluate(f"""() => {{
            const cells = Array.from(window.jupyterapp.shell.currentWidget.content.model.cells);
            const code = cells.filter(c => c.type === 'code');
            return {{pending: code.filter(c => c.executionCount === null).length,
                     errors: code.filter(c => c.outputs.toJSON().some(o => o.output_type === 'error')).length,
                     status: {KERNEL}.status}};
        }}""")
        if state["pending"] == 0 and state["status"] == "idle":
            return time.perf_counter() - start
        idle_with_error = idle_with_error + 1 if state["errors"] and state["status"] == "idle" else 0
        if idle_with_error >= 2:  # Run All stops at the failing cell
            return time.perf_counter() - start
    pytest.fail(f"the notebook did not finish within {timeout} s")


def cell_errors(page):
    """``(cell index, 'Name: message')`` of every error output of the open notebook."""
    return page.evaluate("""() => Array.from(window.jupyterapp.shell.currentWidget.content.model.cells).flatMap(
        (c, i) => c.type !== 'code' ? [] : c.outputs.toJSON().filter(o => o.output_type === 'error')
                                                          .map(o => [i, o.ename + ': ' + o.evalue]))""")


def pixels(png):
    """(h, w, 3) float array of a PNG screenshot."""
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)


def drawn_fraction(image):
    """Share of pixels that differ from the corner's (background) colour."""
    return float((np.abs(image - image[0, 0]).sum(axis=2) > 30).mean())


def changed_fraction(a, b):
    """Share of pixels that differ between two screenshots of the same element."""
    if a.shape != b.shape:
        return 1.0
    return float((np.abs(a - b).sum(axis=2) > 30).mean())
