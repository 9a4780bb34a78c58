"""Methods from another installed package (examples/plugin, installed by `make test`): found by entry
point, listed, run, in the matrix; gone when the package is uninstalled."""

import os
import subprocess
import sys
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path

import pytest

import rcmbench
from rcmbench.registry import CONTROLLERS, FEATURE_SETS
from tests.conftest import STATIC_4DOF, scenario_dict
from tests.fake_dist import write_dist_info

PLUGIN = Path(__file__).parents[1] / "examples" / "plugin"
DIST = "rcmbench-example-plugin"


def _installed() -> bool:
    try:
        distribution(DIST)
        return True
    except PackageNotFoundError:
        return False


needs_plugin = pytest.mark.skipif(not _installed(), reason="examples/plugin is not installed (make test installs it)")


def _list() -> str:
    cli = Path(sys.executable).with_name("rcmbench")
    return subprocess.run([str(cli), "list"], capture_output=True, text=True, check=True,
                          env={**os.environ, "COLUMNS": "250"}).stdout


@needs_plugin
def test_the_plugin_methods_are_registered_from_their_entry_points():
    assert CONTROLLERS.plugins["dls"] == DIST and FEATURE_SETS.plugins["3dof"] == DIST
    assert CONTROLLERS["dls"].label == "DLS (plug-in)" and FEATURE_SETS["3dof"].names == ("u_c", "v_c", "s3")


@needs_plugin
def test_a_scenario_naming_the_plugin_methods_runs():
    r = rcmbench.run(scenario_dict(controller="dls", features="3dof", trajectory=STATIC_4DOF, T=5.0))
    assert r.termination.reason == "completed" and list(r.trace.filter(regex=r"^s\d$").columns) == ["s1", "s2", "s3"]
    m = r.metrics
    assert m["features_converged"] and m["final_abs_feature_error_s3_mm"] <= 1.0 and m["peak_d_pivot_mm"] < 1.0


@needs_plugin
def test_the_matrix_includes_the_plugin_controller():
    from rcmbench.sweep.pipeline import matrix_config

    cfg = matrix_config(["line"], controllers=["dls"])
    assert cfg.pairs and {p.controller for p in cfg.pairs} == {"dls"}
    assert "dls" in {p.controller for p in matrix_config(["line"]).pairs}


@needs_plugin
def test_listing_shows_the_plugin_and_uninstalling_removes_it():
    out = _list()
    assert "dls" in out and "3dof" in out and DIST in out
    pip = [sys.executable, "-m", "pip", "--quiet", "--disable-pip-version-check"]
    try:
        subprocess.run(pip + ["uninstall", "-y", DIST], check=True)
        out = _list()
        assert "dls" not in out and "3dof" not in out
    finally:
        subprocess.run(pip + ["install", "--no-deps", "-e", str(PLUGIN)], check=True)
    assert "dls" in _list()


def test_a_broken_or_misnamed_plugin_is_listed_with_why_and_refused_in_a_scenario(tmp_path):
    """A plug-in whose class misses a part, or whose path does not load, is listed with the reason
    while everything else is listed; a scenario naming it is refused as bad input (exit 2); a plug-in
    under a bundled name is ignored, and the list says so."""
    (tmp_path / "brokenplug.py").write_text(
        "from rcmbench.control.base import Controller\n\n\n"
        "class Unlabelled(Controller):\n    law = staticmethod(lambda *a: None)\n\n\n"
        "class Impostor(Controller):\n    label = 'impostor'\n    law = staticmethod(lambda *a: None)\n")
    write_dist_info(tmp_path, "brokenplug", {"rcmbench.controllers": [
        "unlabelled = brokenplug:Unlabelled", "nowhere = brokenplug:Nowhere", "pi1 = brokenplug:Impostor"]})
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "COLUMNS": "250"}
    listed = subprocess.run([sys.executable, "-m", "rcmbench.cli", "list"], capture_output=True, text=True, env=env)
    assert listed.returncode == 0, listed.stderr
    out = " ".join(listed.stdout.split())
    assert "qp3" in out and "4dof" in out and "Traceback" not in listed.stderr
    assert "controller 'unlabelled'" in out and "does not define: label" in out
    assert "controller 'nowhere'" in out and "cannot load brokenplug:Nowhere" in out
    assert "ignored: the plug-in controller 'pi1' from brokenplug" in out
    scenario = tmp_path / "uses_it.toml"
    text = (Path(rcmbench.__file__).parent / "data" / "scenarios" / "line_qp1_rcm2.toml").read_text()
    scenario.write_text(text.replace('name = "qp1"', 'name = "unlabelled"'))
    run = subprocess.run([sys.executable, "-m", "rcmbench.cli", "run", str(scenario), "--out", str(tmp_path / "run")],
                         capture_output=True, text=True, env=env)
    assert run.returncode == 2 and "Traceback" not in run.stderr, run.stderr
    assert run.stderr.startswith("error:") and "does not define: label" in run.stderr, run.stderr
    assert not (tmp_path / "run").exists()
    matrix = subprocess.run([sys.executable, "-c", "from rcmbench.sweep.pipeline import matrix_config\n"
                             "print(sorted({p.controller for p in matrix_config(['line']).pairs}))\n"
                             "matrix_config(['line'], controllers=['unlabelled'])"], capture_output=True, text=True, env=env)
    assert "'qp1'" in matrix.stdout and "unlabelled" not in matrix.stdout  # left out of a matrix over every method
    assert "ConfigError" in matrix.stderr and "does not define: label" in matrix.stderr  # refused when named
