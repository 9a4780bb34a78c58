"""The browser tests' browser: Debian's chromium and chromium-driver (`make test` installs them)."""

import os

import pytest

from rcmbench.viewer.browser import BrowserMissing, find_browser


@pytest.fixture(scope="session")
def have_browser():
    try:
        find_browser()
    except BrowserMissing as e:
        if os.environ.get("RCMBENCH_REQUIRE_BROWSER"):
            pytest.fail(f"no browser for the browser tests: {e}")
        pytest.skip(str(e))
