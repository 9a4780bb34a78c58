"""Every bundled pair's control step compiled ahead of its first run, in parallel processes.

A run compiles the step of its (RCM model, controller) pair on first use and numba keeps it in its
cache (:mod:`rcmbench.jit`). A batch that meets many pairs for the first time (a new install's
test suite, ``rcmbench matrix``) compiles them one after another, or the same pair in two processes
at once. :func:`compile_pairs` compiles the first pair here (with it the parts every pair shares:
the scope's frames, the camera, the features, the trace rows), then the others in ``jobs``
processes, each pair once; later runs in any process load them. The kernels do not depend on the
arm (its joint count is a run-time size), so the UR5's pairs serve every arm.
"""

from __future__ import annotations

import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor, as_completed


def compiled_pairs() -> list[tuple[str, dict]]:
    """(names, scenario) of each distinct compiled step among the valid (RCM variant, controller)
    pairs: variants of one model share its terms kernel, hence the step (``names`` lists them); a
    pair with a part in plain numpy (a plug-in's) runs by Python and has nothing to compile."""
    from rcmbench.bench import line_scenario, pair_scenarios
    from rcmbench.config import ConfigError, validate_scenario
    from rcmbench.registry import CONTROLLERS, FEATURE_SETS, RCM_MODELS
    from rcmbench.sim.step import step_keys, step_parts

    candidates = pair_scenarios()
    base = line_scenario()
    for model in RCM_MODELS:  # models no paper variant names (``none``, plug-ins), in their default settings
        for name in CONTROLLERS:
            d = dict(base, rcm={"model": model}, controller=dict(base["controller"], name=name), name=f"{model} / {name}")
            try:
                candidates.append((model, name, validate_scenario(d).model_dump()))
            except ConfigError:
                continue
    steps: dict[tuple, tuple[list[str], dict]] = {}
    for label, name, d in candidates:
        keys = step_keys(step_parts(RCM_MODELS[d["rcm"]["model"]], CONTROLLERS[name], FEATURE_SETS[d["features"]["set"]]))
        if None not in keys:  # the step is one compiled kernel, named by its parts' keys
            steps.setdefault(keys, ([], d))[0].append(f"{label} / {name}")
    return [(", ".join(names), d) for names, d in steps.values()]


def compile_one(scenario: dict, fallbacks: bool = False) -> float:
    """Compile (or load from the cache) one scenario's control step by taking one step; with
    ``fallbacks``, also the step with its QP law's fallback, which a run switches to at its first
    infeasible QP (:mod:`rcmbench.control.fallback`). Seconds it took."""
    from rcmbench.config import validate_scenario
    from rcmbench.sim.simulator import Simulation

    t0 = time.perf_counter()
    sim = Simulation(validate_scenario(scenario))
    sim.control_step(sim.u0.copy(), 0.0, None)
    if fallbacks and sim.plan.defers:
        sim.plan.switch_to_fallback()
        sim.plan.step(sim.u0.copy(), 0.0, None)
    return time.perf_counter() - t0


def compile_pairs(jobs: int = 1, progress=None, fallbacks: bool = False) -> list[tuple[str, float]]:
    """Compile every pair of :func:`compiled_pairs`: the first here, the rest in ``jobs`` new
    processes (``jobs = 1``: here too); ``fallbacks``: each QP law's step with its fallback too
    (:func:`compile_one`). Returns (pair, seconds) in the pairs' order; ``progress(done, total)``
    after each."""
    pairs = compiled_pairs()
    if not pairs:
        return []
    seconds = {0: compile_one(pairs[0][1], fallbacks)}
    if progress:
        progress(1, len(pairs))
    rest = range(1, len(pairs))
    if jobs <= 1:
        for i in rest:
            seconds[i] = compile_one(pairs[i][1], fallbacks)
            if progress:
                progress(len(seconds), len(pairs))
    else:
        with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = {pool.submit(compile_one, pairs[i][1], fallbacks): i for i in rest}
            for f in as_completed(futures):
                seconds[futures[f]] = f.result()
                if progress:
                    progress(len(seconds), len(pairs))
    return [(pairs[i][0], seconds[i]) for i in range(len(pairs))]
