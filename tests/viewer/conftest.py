"""The browser tests' browser: Debian's chromium and chromium-driver (`make test` installs them)."""

import os
import subprocess
from pathlib import Path

import pytest

import rcmbench
from rcmbench.variants import RCM_VARIANTS
from rcmbench.viewer.browser import BrowserMissing, find_browser
from tests.conftest import LINE, scenario_dict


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


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two 3 s runs of the line (RCM 1 in the s-plane and in the rcm-plane), written to folders."""
    out = tmp_path_factory.mktemp("runs")
    # (no lateral bound: the s-plane's drift, the replay's contrast, passes 10 mm at 1.6 s on this scene)
    a = rcmbench.run(scenario_dict(rcm=RCM_VARIANTS["RCM 1 (s-plane)"], trajectory=LINE, T=3.0, name="s_plane",
                                   termination={"max_pivot": "none"}))
    b = rcmbench.run(scenario_dict(rcm=RCM_VARIANTS["RCM 1 (rcm-plane)"], trajectory=LINE, T=3.0, name="rcm_plane"))
    return [a.write(out / "s_plane"), b.write(out / "rcm_plane")]
