"""`rcmbench compile`: every bundled pair's step compiled once, ahead of its first run."""

from typer.testing import CliRunner

from rcmbench import precompile
from rcmbench.cli import app
from rcmbench.config import validate_scenario
from rcmbench.jit import Kernel
from rcmbench.registry import CONTROLLERS, FEATURE_SETS, RCM_MODELS
from rcmbench.sim.simulator import Simulation


def _parts(d: dict) -> tuple:
    return (RCM_MODELS[d["rcm"]["model"]].terms, CONTROLLERS[d["controller"]["name"]].law,
            FEATURE_SETS[d["features"]["set"]].features)


def test_each_compiled_step_of_the_bundled_pairs_is_listed_once():
    pairs = precompile.compiled_pairs()
    parts = [_parts(d) for _, d in pairs]
    assert len(set(parts)) == len(parts)  # one entry per distinct step
    assert all(isinstance(p, Kernel) for ps in parts for p in ps)
    models = {d["rcm"]["model"] for _, d in pairs}
    assert models == {m for m in RCM_MODELS if isinstance(RCM_MODELS[m].terms, Kernel)}
    laws = {d["controller"]["name"] for _, d in pairs}
    assert laws == {c for c in CONTROLLERS if isinstance(CONTROLLERS[c].law, Kernel)}
    assert any("RCM 2 (0) / ik" in names for names, _ in pairs)  # IK's only valid variant is still there


def test_compiling_a_step_leaves_it_ready_for_the_next_run():
    _, d = precompile.compiled_pairs()[0]
    assert precompile.compile_one(d) > 0
    sim = Simulation(validate_scenario(d))
    assert sim.plan.kernel.signatures  # loaded from the cache (or compiled) by the step above


def test_fallbacks_compiles_a_qp_laws_step_with_its_fallback_too(monkeypatch):
    from rcmbench.sim.step import StepPlan

    d = next(d for names, d in precompile.compiled_pairs() if "RCM 2 / qp2" in names.split(", "))  # solves at t = 0
    switched = []
    original = StepPlan.switch_to_fallback

    def spy(plan):
        switched.append(plan.kernel)
        return original(plan)

    monkeypatch.setattr(StepPlan, "switch_to_fallback", spy)
    precompile.compile_one(d)
    assert switched == []  # a run starts with the deferred form: the fallback's step only when asked
    precompile.compile_one(d, fallbacks=True)
    assert len(switched) == 1 and switched[0].py_func.__name__.endswith("qp2_equality_law__deferred")
    sim = Simulation(validate_scenario(d))
    full = original(sim.plan)
    assert full.signatures and not full.py_func.__name__.endswith("__deferred")  # compiled, ready for a switch


def test_parallel_compile_reports_every_pair_in_order(monkeypatch):
    few = precompile.compiled_pairs()[:3]
    monkeypatch.setattr(precompile, "compiled_pairs", lambda: few)
    seen = []
    done = precompile.compile_pairs(jobs=2, progress=lambda k, n: seen.append((k, n)))
    assert [name for name, _ in done] == [name for name, _ in few]
    assert all(s > 0 for _, s in done)
    assert seen[-1] == (3, 3) and [k for k, _ in seen] == [1, 2, 3]


def test_compile_command_says_what_it_did(monkeypatch):
    few = precompile.compiled_pairs()[:2]
    monkeypatch.setattr(precompile, "compiled_pairs", lambda: few)
    res = CliRunner().invoke(app, ["compile", "--jobs", "1"])
    assert res.exit_code == 0, res.output
    assert "2 compiled steps ready in the kernel cache" in res.output
    assert CliRunner().invoke(app, ["compile", "--jobs", "0"]).exit_code == 2
