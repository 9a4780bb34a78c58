"""A broken plug-in part ends its run, never the process: a controller law, an RCM model's terms or a
feature set's features (registered from a module) that raises, returns None, an int, the wrong count,
the wrong shape or NaN ends the run with ``plugin_error`` and a detail naming the plug-in and what it
should have returned. The engine calls each plug-in part through its adapter (a subclass of the
engine's interface, rcmbench.sim.engine_parts), which checks every call: a law of the wrong shape
(one that once ended the process with SIGABRT, compiled) ends its run too, at whichever step."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import rcmbench
from rcmbench.registry import CONTROLLERS, FEATURE_SETS, RCM_MODELS
from tests.conftest import STATIC_4DOF, scenario_dict
from tests.fake_dist import write_dist_info

ROOT = Path(__file__).resolve().parents[1]

PLUGIN = '''
import numpy as np

from rcmbench.control.base import Controller
from rcmbench.control.pseudoinverse import StackedPseudoinverse
from rcmbench.rcm.shaft_projection import ShaftProjectionRcm, shaft_projection_terms
from rcmbench.vision.features import Features4Dof, polygon_feature_set

FAULTS = {
    "raises": lambda out: 1 / 0,
    "none": lambda out: None,
    "int": lambda out: 3,
    "count": lambda out: out[:-1],
    "shape": lambda out: (np.zeros(out[0].shape[-1] + 1) if out[0].ndim == 1 else out[0][:, :-1],) + tuple(out[1:]),
    "nan": lambda out: (out[0] * np.nan,) + tuple(out[1:]),
    "ok": lambda out: out,
}
pi1_law = StackedPseudoinverse.law


def broken(fn, fault):
    def part(*args):
        return FAULTS[fault](fn(*args))
    return part


def make(fault):
    law = broken(pi1_law, fault)
    terms = broken(shaft_projection_terms, fault)
    features = broken(polygon_feature_set, fault)

    class Law(Controller):
        label = "broken law " + fault
    Law.law = staticmethod(law)

    class Model(ShaftProjectionRcm):
        label = "broken terms " + fault
    Model.terms = staticmethod(terms)

    class Features(Features4Dof):
        pass
    Features.features = staticmethod(features)
    for cls, stem in ((Law, "Law"), (Model, "Model"), (Features, "Features")):
        cls.__qualname__ = cls.__name__ = f"{stem}_{fault}"
    return Law, Model, Features


for _f in FAULTS:
    globals()["Law_" + _f], globals()["Model_" + _f], globals()["Features_" + _f] = make(_f)


STEPS = [0]


def wide_law(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref, rcm_ineq):
    """PI 1's command for 5 steps, then one of 100 entries too many (compiled, written past the
    workspace, this aborted the process)."""
    STEPS[0] += 1
    out = pi1_law(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref, rcm_ineq)
    return (np.zeros(W_u.size + 100),) + tuple(out[1:]) if STEPS[0] > 5 else out


class WideLaw(Controller):
    label = "wide after 5 steps"
    law = staticmethod(wide_law)


def late_nan_terms(p_b, p_e, R, bJ_b, eJ_e, L_rod, lam3, p_tro, params):
    """RCM 2's terms for 3 steps, then NaN rows."""
    STEPS[0] += 1
    J, v, p, lam = shaft_projection_terms(p_b, p_e, R, bJ_b, eJ_e, L_rod, lam3, p_tro, params)
    return (J * np.nan if STEPS[0] > 3 else J), v, p, lam


class LateNan(ShaftProjectionRcm):
    label = "NaN after 3 steps"
    terms = staticmethod(late_nan_terms)
'''

FAULTS = ("raises", "none", "int", "count", "shape", "nan")
WORDS = {"raises": "raised ZeroDivisionError", "none": "returned None", "int": "returned int 3",
         "count": "returned a tuple of", "shape": "returned an array of shape", "nan": "returned non-finite "}


@pytest.fixture(scope="module")
def plugin(tmp_path_factory):
    d = tmp_path_factory.mktemp("plugin")
    (d / "brokenparts.py").write_text(PLUGIN)
    sys.path.insert(0, str(d))
    names = []
    for f in FAULTS + ("ok",):
        for reg, cls in ((CONTROLLERS, "Law"), (RCM_MODELS, "Model"), (FEATURE_SETS, "Features")):
            reg[f"broken_{f}"] = f"brokenparts:{cls}_{f}"
            names.append((reg, f"broken_{f}"))
    yield d
    for reg, name in names:
        del reg[name]
    sys.path.remove(str(d))


def scenario(part: str, fault: str) -> dict:
    name = f"broken_{fault}"
    if part == "law":
        return scenario_dict(controller=name, T=1.0)
    if part == "terms":
        return scenario_dict(rcm={"model": name, "n_rcm": 2, "closed_loop": True}, T=1.0)
    return scenario_dict(features=name, trajectory=STATIC_4DOF, T=1.0)


OWNERS = {"law": "controller 'broken_{}' (brokenparts.Law_{})", "terms": "RCM model 'broken_{}' (brokenparts.Model_{})",
          "features": "feature set 'broken_{}' (brokenparts.Features_{})"}


@pytest.mark.parametrize("fault", FAULTS)
@pytest.mark.parametrize("part", ["law", "terms", "features"])
def test_a_broken_plugin_part_ends_its_run_naming_it(plugin, part, fault):
    r = rcmbench.run(scenario(part, fault))
    t = r.termination
    assert t.reason == "plugin_error" and t.t == 0.0, t
    assert t.detail.startswith(OWNERS[part].format(fault, fault) + f" {part} "), t.detail
    assert WORDS[fault] in t.detail, t.detail
    if fault != "raises":
        assert "expected a tuple (" in t.detail, t.detail
    assert len(r.trace) == 1 and not r.metrics["completed"] and r.metrics["termination_reason"] == "plugin_error"


@pytest.mark.parametrize("part", ["law", "terms", "features"])
def test_a_sound_plugin_part_runs_checked_as_the_bundled_one(plugin, part):
    """The checks change nothing of a sound part: the bundled one's Python form, wrapped in a
    plug-in's module, runs checked at every step, to the engine's own part's trace within round-off."""
    import numpy as np

    bundled = {"law": scenario_dict(controller="pi1", T=1.0), "terms": scenario_dict(T=1.0),
               "features": scenario_dict(T=1.0)}[part]
    if part == "law":
        checked = rcmbench.run(scenario_dict(controller="broken_ok", T=1.0))
    else:
        checked = rcmbench.run(scenario(part, "ok"))
    ref = rcmbench.run(bundled)
    assert checked.termination == ref.termination and ref.termination.reason == "completed"
    a, b = checked.trace.drop(columns=["solve_us"]), ref.trace.drop(columns=["solve_us"])
    np.testing.assert_allclose(a.to_numpy(float), b.to_numpy(float), rtol=1e-9, atol=1e-9)


def test_a_plugin_law_of_the_wrong_shape_mid_run_ends_its_run_not_the_process(plugin, tmp_path):
    """In a process of its own (an abort would end the test's): the sixth step's law returns 106
    entries; the run ends there, naming the plug-in and the shape it should have returned."""
    script = textwrap.dedent(f"""
        import sys
        sys.path[:0] = [{str(plugin)!r}, {str(ROOT)!r}]
        import rcmbench
        from rcmbench.registry import CONTROLLERS
        from tests.conftest import scenario_dict
        CONTROLLERS["wide"] = "brokenparts:WideLaw"
        t = rcmbench.run(scenario_dict(controller="wide", T=1.0)).termination
        print(t.reason, "|", t.t, "|", t.detail)
    """)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=600, env=env)
    assert p.returncode == 0, (p.returncode, p.stderr[-2000:])
    assert p.stdout.startswith("plugin_error | 0.5 | controller 'wide' (brokenparts.WideLaw) law returned "), p.stdout
    assert "u_dot: 6 finite floats" in p.stdout and "array of shape (106,)" in p.stdout, p.stdout


def test_a_plugin_part_that_turns_nan_mid_run_ends_as_a_plugin_error(plugin):
    """Every call is checked, not the first one only: NaN rows at the fourth step are the plug-in's fault."""
    import brokenparts

    brokenparts.STEPS[0] = 0
    RCM_MODELS["late_nan"] = "brokenparts:LateNan"
    try:
        t = rcmbench.run(scenario_dict(rcm={"model": "late_nan", "n_rcm": 2, "closed_loop": True}, T=1.0)).termination
    finally:
        del RCM_MODELS["late_nan"]
    assert t.reason == "plugin_error" and t.t == pytest.approx(0.3), t
    assert t.detail.startswith("RCM model 'late_nan' (brokenparts.LateNan) terms returned non-finite J_rcm"), t.detail


def test_the_cli_reports_a_broken_plugin_run_without_a_traceback(plugin, tmp_path):
    """A scenario file naming the broken law, through an entry point: exit 1 (stopped early), the reason printed."""
    write_dist_info(tmp_path, "brokenparts", {"rcmbench.controllers": ["broken_none = brokenparts:Law_none"]})
    text = (Path(rcmbench.__file__).parent / "data" / "scenarios" / "line_qp1_rcm2.toml").read_text()
    f = tmp_path / "uses_it.toml"
    f.write_text(text.replace('name = "qp1"', 'name = "broken_none"'))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(plugin)])}
    p = subprocess.run([sys.executable, "-m", "rcmbench.cli", "run", str(f), "--out", str(tmp_path / "run")],
                       capture_output=True, text=True, timeout=600, env=env)
    assert p.returncode == 1 and "Traceback" not in p.stderr, (p.stdout, p.stderr)
    assert "plugin_error" in p.stdout and "controller 'broken_none'" in " ".join(p.stdout.split()), p.stdout
    assert (tmp_path / "run" / "run.json").is_file()


def test_a_live_session_with_a_broken_plugin_part_ends_it(plugin):
    """The playground's session (one step at a time) ends as a run does."""
    from rcmbench.config import validate_scenario
    from rcmbench.sim.live import LiveRun

    live = LiveRun(validate_scenario(scenario("law", "shape")))
    assert live.step(5) == 1 and live.termination.reason == "plugin_error"
    assert "controller 'broken_shape'" in live.termination.detail and len(live.trace()) == 1
