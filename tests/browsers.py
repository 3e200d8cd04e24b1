"""Headless Chromium for the page tests: Debian's chromium on PATH driven by playwright (no browser download).
`browser_test` skips a test when either is missing; `launch(driver)` starts the browser."""

from __future__ import annotations

import shutil

import pytest

try:
    import playwright.sync_api as playwright_api
except ImportError:
    playwright_api = None
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
browser_test = pytest.mark.skipif(playwright_api is None or CHROMIUM is None,
                                  reason="needs playwright and chromium on PATH (Debian: apt-get install chromium)")


def launch(driver):
    """A headless Chromium of a `sync_playwright()` driver."""
    return driver.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--no-sandbox"])
