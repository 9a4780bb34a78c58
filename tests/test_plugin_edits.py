"""A plug-in edited in any of its modules takes effect on the next run.

With the numba step's on-disk cache, an edit to a module the plug-in's law imported (not the module of
the law itself) was silently ignored: the next run used the cached compilation of the old code (a peak
d_pivot of 0.319 mm, stale, for 24.5 mm). Here a plug-in package in two modules, its law in
``editplug/law.py`` scaling its command by ``GAIN`` from ``editplug/constants.py``, is run by
``rcmbench run`` in a fresh process, edited, and run again: the first step's joint velocities (same
state, same problem) are the new gain's over the old one's times the first run's.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

import rcmbench
from tests.fake_dist import write_dist_info

LAW = '''"""A plain-numpy law: the stacked pseudoinverse of [J_t; J_rcm], scaled by constants.GAIN."""
import numpy as np

from rcmbench.control.base import Controller

from editplug import constants


def scaled_law(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref, rcm_ineq):
    u = np.linalg.pinv(np.vstack((J_t, J_rcm))) @ np.concatenate((sdot, v_rcm))
    return SCALE * constants.GAIN * u, 0, -1, 0


class Scaled(Controller):
    label = "scaled pseudoinverse (test plug-in)"
    law = staticmethod(scaled_law)
'''


def _write_law(pkg: Path, scale: str) -> None:
    (pkg / "law.py").write_text(LAW.replace("SCALE", scale))


def _run(tmp_path: Path, scenario: Path, name: str) -> tuple[np.ndarray, dict]:
    """``rcmbench run`` in a fresh process: (the trace's joint velocities, the summary's metrics)."""
    src = Path(rcmbench.__file__).parents[1]
    path = [str(tmp_path), str(src)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    # no .pyc beside the edited files: Python's own check of a .pyc (the source's mtime in seconds and its
    # size) could miss an edit made within the same second, which is not what this test is about
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(path), "PYTHONDONTWRITEBYTECODE": "1"}
    out = tmp_path / name
    r = subprocess.run([sys.executable, "-m", "rcmbench.cli", "run", str(scenario), "--out", str(out), "--json"],
                       capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    tr = pd.read_parquet(out / "trace.parquet")
    return tr.filter(regex=r"^dq\d+$").to_numpy(), summary["metrics"]


def test_an_edit_to_any_module_of_a_plugin_takes_effect_on_the_next_run(tmp_path):
    pkg = tmp_path / "editplug"
    pkg.mkdir()
    (pkg / "__init__.py").write_text('"""A plug-in in two modules (tests/test_plugin_edits.py)."""\n')
    (pkg / "constants.py").write_text("GAIN = 1.0\n")
    _write_law(pkg, "1.0")
    write_dist_info(tmp_path, "editplug", {"rcmbench.controllers": ["scaled = editplug.law:Scaled"]})
    scenario = tmp_path / "scaled.toml"
    text = (Path(rcmbench.__file__).parent / "data" / "scenarios" / "line_qp1_rcm2.toml").read_text()
    scenario.write_text(text.replace('name = "qp1"', 'name = "scaled"').replace("T = 10.0", "T = 1.0"))

    dq1, m1 = _run(tmp_path, scenario, "first")
    (pkg / "constants.py").write_text("GAIN = 0.25\n")  # the second module
    dq2, m2 = _run(tmp_path, scenario, "second")
    _write_law(pkg, "2.0")  # the law's own module
    dq3, m3 = _run(tmp_path, scenario, "third")

    assert np.abs(dq1[0]).max() > 1e-3  # a command to scale [rad/s]
    # the first step: the same state and problem, the command scaled (by powers of 2: exactly)
    np.testing.assert_array_equal(dq2[0], 0.25 * dq1[0])
    np.testing.assert_array_equal(dq3[0], 0.5 * dq1[0])
    # and the runs after it differ: another gain is another closed loop
    assert not np.allclose(dq2[1:], dq1[1:]) and not np.allclose(dq3[1:], dq2[1:])
    assert m1["peak_d_pivot_mm"] != m2["peak_d_pivot_mm"] != m3["peak_d_pivot_mm"]
