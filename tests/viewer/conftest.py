"""The browser tests' browser: Debian's chromium and chromium-driver (`make test` installs them)."""

import os
import subprocess
from pathlib import Path

import pytest

from rcmbench.viewer.browser import BrowserMissing, find_browser


INSTALL = Path(__file__).parents[2] / ".ci" / "install-browser"


@pytest.fixture(scope="session")
def have_browser():
    """Debian's chromium and chromium-driver, installed here when missing (as root, with apt)."""
    try:
        find_browser()
        return
    except BrowserMissing:
        subprocess.run([str(INSTALL)], check=False, timeout=900)
    try:
        find_browser()
    except BrowserMissing as e:
        if os.environ.get("RCMBENCH_REQUIRE_BROWSER"):
            pytest.fail(f"no browser for the browser tests: {e}")
        pytest.skip(str(e))
