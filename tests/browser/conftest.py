"""Fixtures of the ``browser`` tests: skip without Chromium or playwright; one headless Chromium per module.

Setup and use: see lab.py.
"""

from pathlib import Path

import pytest

from tests.browser.lab import CHROMIUM, CHROMIUM_ARGS


@pytest.fixture(scope="session", autouse=True)
def _needs_chromium_and_playwright():
    if not Path(CHROMIUM).exists():
        pytest.skip(f"no Chromium at {CHROMIUM}: apt-get update && apt-get install -y chromium")
    pytest.importorskip("playwright", reason="pip install playwright (not `playwright install`)")


@pytest.fixture(scope="module")
def browser():
    """A headless Chromium (software WebGL), driven by playwright."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        chromium = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield chromium
        chromium.close()
