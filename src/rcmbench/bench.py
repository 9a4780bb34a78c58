"""``rcmbench bench``: how long one control step takes, per controller and RCM variant.

A control step is everything between two commands: kinematics (pinocchio), the RCM terms, the
features and J_t, the controller's solve and the trace row, in the C++ engine. Each (RCM variant,
controller) pair is timed called from Python (``Stepper.step_into``, its trace row written) on the
configurations its own Case 4 (line) run visits, cycled for ``steps`` steps after a warm-up; median
and p99 come with the per-phase breakdown (the engine's ``steady_clock`` stamps). Beside the bundled
laws, a plug-in law in plain numpy is timed the same way: PI 1's Python form, run through the
engine's Python adapter (:mod:`rcmbench.sim.engine_parts`) as any plug-in's law is. In the same
process, a reference a user might otherwise build on is timed the same way: ``pink.solve_ik`` with
one frame task on the same arm and the same QP solver (daqp). Whole runs (the loop in the engine)
give the throughput. Times are wall-clock microseconds from ``perf_counter_ns``.

Pairs and pink are timed in interleaved rounds (``ROUNDS`` slices of ``steps / ROUNDS`` steps each,
in turn), so a burst of machine noise lands on every pair a little instead of on one pair whole.
Each slice starts with untimed steps of its own (``warmup`` before the first round, a tenth of
it before the others): a slice is timed in the steady state of its own code, not in the caches the
previous pair left (pink's larger Python path suffered most from that: 78-105 us instead of ~66).
"""

from __future__ import annotations

import os
import platform
import time
from dataclasses import asdict, dataclass

import numpy as np

from rcmbench.cases import bundled_cases
from rcmbench.config import ConfigError, validate_scenario
from rcmbench.registry import CONTROLLERS
from rcmbench.sim.simulator import Simulation
from rcmbench.variants import all_variants

PHASES = ("kinematics", "rcm", "features", "solve")
BENCH_ROBOTS = ("ur5", "panda")
QP1_RCM2_TARGET_US = 3.5  # on the UR5, called from Python with the trace row
FIRST_RUN_TARGET_S = 5.0  # a bundled scenario's first run in a new process after install
QP_RATIO_TARGET = 0.1
NUMPY_LAW_TARGET_US = 60.0  # a plug-in law in plain numpy, per step
CASE1_RUN_TARGET_MS = 20.0
THROUGHPUT_TARGET = 150000.0  # control steps / s / core, whole runs with the loop in the engine
NUMPY_LAW = "pi1_numpy"  # the bench's plug-in law: PI 1's Python form through the engine's adapter
ROUNDS = 10  # interleaved timing rounds


@dataclass
class StepTiming:
    pair: str
    rcm: str
    controller: str
    robot: str
    steps: int
    median_us: float
    p99_us: float
    kinematics_us: float
    rcm_us: float
    features_us: float
    solve_us: float
    ratio_to_pink: float | None = None


def line_scenario(robot: str = "ur5") -> dict:
    """Case 4 scenario 1 (the line) with QP 1 on that arm's paper scene, as a scenario mapping."""
    case = {c.id: c for c in bundled_cases()}["case4a"]
    d = case.scenarios["qp1"].model_dump()
    if robot != "ur5":
        from rcmbench.config import load_scene, resolve_scene_path

        d["scene"] = load_scene(resolve_scene_path(f"paper_{robot}", None)).model_dump()
    return d


def pair_scenarios(robot: str = "ur5") -> list[tuple[str, str, dict]]:
    """Every valid (RCM variant, controller) pair on Case 4 scenario 1 (the line), on that arm's paper scene."""
    base = line_scenario(robot)
    out = []
    for label, rcm in all_variants().items():
        for name in CONTROLLERS:
            d = dict(base)
            d["rcm"] = dict(rcm)
            d["controller"] = dict(base["controller"], name=name)
            d["name"] = f"{label} / {name}"
            try:
                out.append((label, name, validate_scenario(d).model_dump()))
            except ConfigError:
                continue
    return out


def visited_states(sim: Simulation) -> list[tuple]:
    """(u, t, s_prev, p_tar, noise) along the scenario's own run: the configurations the step is timed
    on, with the step's inputs made once (s_prev NaN before the first step)."""
    buf, _, _ = sim.run()
    tr = buf.frame()
    nq, nf = sim.robot.nq, sim.features.n
    q = np.array(tr[[f"q{i}" for i in range(1, nq + 1)]], dtype=float, order="C")
    lam = tr["lam"].to_numpy(dtype=float)
    s = np.array(tr[[f"s{i}" for i in range(1, nf + 1)]], dtype=float, order="C")
    states = []
    sim.reset()
    for k in range(len(tr)):
        u = np.concatenate((q[k], lam[k : k + 1])) if sim.n_u > nq else q[k].copy()
        t = float(tr["t"].iloc[k])
        p_tar, noise = sim.plan.inputs(t)
        states.append((u, t, s[k - 1] if k else np.full(nf, np.nan), p_tar, noise))
    return states


def time_steps(sim: Simulation, states, steps: int, warmup: int, start: int = 0) -> np.ndarray:
    """(steps, 5) stamps per step [ns]: 0, after each of the engine's phases, and the call's end
    (``perf_counter_ns`` around ``Stepper.step_into``, its trace row written), cycling through
    ``states`` from index ``start``."""
    out = np.empty((steps, 5), dtype=np.int64)
    stepper, now = sim.plan.stepper, time.perf_counter_ns
    row = np.full(stepper.row_width, np.nan)
    n = len(states)
    for i in range(warmup + steps):
        u, t, s_prev, p_tar, noise = states[(start + i) % n]
        t0 = now()
        stepper.step_into(u, t, p_tar, noise, s_prev, row, i + 1)
        t1 = now()
        if i >= warmup:
            a, b, c, d = stepper.phase_ns
            out[i - warmup] = (0, a, b, c, t1 - t0)
    return out


def round_sizes(steps: int, rounds: int = ROUNDS) -> list[int]:
    """``steps`` split into ``rounds`` near-equal slices (no empty slice)."""
    k = max(1, min(rounds, steps))
    return [steps // k + (1 if i < steps % k else 0) for i in range(k)]


def summarize(label: str, rcm: str, controller: str, stamps: np.ndarray, robot: str = "ur5") -> StepTiming:
    total = (stamps[:, -1] - stamps[:, 0]) / 1e3
    phases = np.diff(stamps, axis=1) / 1e3
    med = np.median(phases, axis=0)
    return StepTiming(label, rcm, controller, robot, len(total), float(np.median(total)), float(np.percentile(total, 99)),
                      *(float(x) for x in med))


def pink_stepper(q_states: list[np.ndarray], robot: str = "ur5"):
    """A function timing ``n`` pink steps [us] (``Configuration.update`` + ``pink.solve_ik`` with one
    FrameTask on the arm's flange, position and orientation, daqp, dt = 0.1 s), or None without pink."""
    try:
        import pink
        import pinocchio as pin
        from pink.tasks import FrameTask
    except ImportError:
        return None
    from rcmbench.robot_files import arm_spec
    from rcmbench.scene.robot import arm_model

    spec = arm_spec(robot)
    model = arm_model(spec)
    data = model.createData()
    cfg = pink.Configuration(model, data, q_states[0])
    task = FrameTask(spec.flange, position_cost=1.0, orientation_cost=1.0)
    task.set_target(cfg.get_transform_frame_to_world(spec.flange) * pin.SE3(np.eye(3), np.array([0.01, 0.0, 0.0])))
    counter = [0]

    def timed(n: int) -> np.ndarray:
        ts = np.empty(n)
        for i in range(n):
            t0 = time.perf_counter_ns()
            cfg.update(q_states[counter[0] % len(q_states)])
            pink.solve_ik(cfg, [task], dt=0.1, solver="daqp")
            ts[i] = (time.perf_counter_ns() - t0) / 1e3
            counter[0] += 1
        return ts

    timed.version = getattr(pink, "__version__", None)
    return timed


def _pink_summary(ts: np.ndarray, version) -> dict:
    return {"median_us": float(np.median(ts)), "p99_us": float(np.percentile(ts, 99)), "steps": len(ts),
            "pink_version": version}


def case1_run_ms(repeats: int = 20) -> float:
    """Median wall time [ms] of one whole Case 1 run (101 steps, tracing on), after set-up."""
    case = {c.id: c for c in bundled_cases()}["case1"]
    sim = Simulation(case.scenarios["rcm1_rcm_plane"])
    sim.run()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        sim.run()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts) * 1e3)


def _throughput_worker(seconds: float, robot: str = "ur5") -> tuple[int, float]:
    from rcmbench.cases import arm_cases

    case = {c.id: c for c in bundled_cases()}["case4a"]
    if robot != "ur5":
        case = arm_cases([case], robot)[0]
    sims = [Simulation(sc) for sc in case.scenarios.values()]
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for sim in sims:
            buf, _, _ = sim.run()
            steps += buf.rows
    return steps, time.perf_counter() - t0


def throughput(seconds: float = 2.0, robot: str = "ur5") -> float:
    """Control steps per second on one core, whole runs of Case 4 s1 (every controller) on that arm,
    tracing on. (Scaling over cores is ``rcmbench throughput``'s job.)"""
    steps, elapsed = _throughput_worker(seconds, robot)
    return steps / elapsed


def first_run_seconds(scenario: str = "line_qp1_rcm2") -> float:
    """Wall time [s] of ``rcmbench run SCENARIO`` in a new process (a fresh install's first run:
    imports, building the run, the run, writing it; nothing is compiled at run time)."""
    import subprocess
    import sys
    import tempfile

    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "rcmbench.cli", "run", scenario, "--out", f"{out}/run"], check=True,
                       capture_output=True)
        return time.perf_counter() - t0


class NumpyPi1:
    """The bench's plug-in law (:data:`NUMPY_LAW`): PI 1's Python form (plain numpy), registered for
    the bench's time as a plug-in controller, so the engine calls it through its Python adapter."""

    def __enter__(self):
        from rcmbench.control.pseudoinverse import StackedPseudoinverse

        self.added = NUMPY_LAW not in CONTROLLERS
        if self.added:
            CONTROLLERS[NUMPY_LAW] = type("NumpyPi1Law", (StackedPseudoinverse,), {"label": "PI 1 (numpy, plug-in)",
                                                                                  "__module__": "rcmbench_bench"})
        return self

    def __exit__(self, *exc):
        if self.added:
            del CONTROLLERS[NUMPY_LAW]


def run_bench(steps: int = 2000, warmup: int = 200, progress=None, throughput_seconds: float = 2.0,
              robots=BENCH_ROBOTS, first_run: bool = False) -> dict:
    """Every pair on every arm in ``robots``, and pink on each arm, in interleaved rounds."""
    with NumpyPi1():
        return _run_bench(steps, warmup, progress, throughput_seconds, robots, first_run)


def _run_bench(steps, warmup, progress, throughput_seconds, robots, first_run) -> dict:
    setups = []  # (robot, label, name, sim, states)
    pinks = {}
    for robot in robots:
        first = None
        for label, name, sc in pair_scenarios(robot):
            sim = Simulation(validate_scenario(sc))
            states = visited_states(sim)
            setups.append((robot, label, name, sim, states))
            first = first or (sim, states)
        timed = pink_stepper([state[0][: first[0].robot.nq] for state in first[1]], robot)
        if timed is not None:
            pinks[robot] = timed
    stamps: list[list[np.ndarray]] = [[] for _ in setups]
    pink_ts: dict[str, list[np.ndarray]] = {r: [] for r in pinks}
    sizes = round_sizes(steps)
    done = 0
    for r, n in enumerate(sizes):  # interleaved: every pair (and pink) gets a slice per round
        warm = warmup if r == 0 else warmup // ROUNDS  # each slice starts warm: its own code, not the last pair's
        for j, (robot, label, name, sim, states) in enumerate(setups):
            stamps[j].append(time_steps(sim, states, n, warm, start=done))
        for robot, timed in pinks.items():
            timed(warm)
            pink_ts[robot].append(timed(n))
        done += n
        if progress:
            progress(r + 1, len(sizes))
    timings = [summarize(f"{label} / {name}", label, name, np.concatenate(st), robot)
               for (robot, label, name, _, _), st in zip(setups, stamps)]
    pink = {robot: _pink_summary(np.concatenate(ts), pinks[robot].version) for robot, ts in pink_ts.items()}
    for t in timings:
        if t.robot in pink:
            t.ratio_to_pink = t.median_us / pink[t.robot]["median_us"]
    result = {
        "machine": {"python": platform.python_version(), "processor": platform.processor() or platform.machine(),
                    "cpu_count": os.cpu_count()},
        "steps_per_pair": steps,
        "warmup": warmup,
        "robots": list(robots),
        "pairs": [asdict(t) for t in timings],
        "pink": pink or None,
        "case1_run_ms": case1_run_ms(),
        "throughput_steps_per_s_per_core": {robot: throughput(throughput_seconds, robot) for robot in robots},
        "first_run_s": first_run_seconds() if first_run else None,
    }
    result["targets"] = check_targets(result)
    return result


def check_targets(r: dict) -> list[dict]:
    """The targets with the measured value and whether each is met (the bundled methods' pairs: a
    plug-in's figures are printed, not held to them)."""
    from rcmbench.variants import RCM_VARIANTS

    pairs = [p for p in r["pairs"] if p["controller"] in CONTROLLERS.bundled and p["rcm"] in RCM_VARIANTS]
    numpy_law = [p["median_us"] for p in r["pairs"] if p["controller"] == NUMPY_LAW]
    out = []
    ur5 = [p for p in pairs if p["robot"] == "ur5"]
    if ur5:
        qp1_rcm2 = next(p for p in ur5 if p["rcm"] == "RCM 2" and p["controller"] == "qp1")
        out.append({"target": f"QP 1 + closed-loop RCM 2 median <= {QP1_RCM2_TARGET_US:g} us (UR5)",
                    "measured": qp1_rcm2["median_us"], "met": qp1_rcm2["median_us"] <= QP1_RCM2_TARGET_US})
    pi1 = [p["median_us"] for p in pairs if p["controller"] == "pi1"]
    out += [
        {"target": "PI 1 median <= 40 us (slowest RCM variant, every arm)", "measured": max(pi1), "met": max(pi1) <= 40.0},
        {"target": "every controller median <= 100 us (every arm)", "measured": max(p["median_us"] for p in pairs),
         "met": max(p["median_us"] for p in pairs) <= 100.0},
    ]
    for robot in r["robots"]:
        if r["pink"] and robot in r["pink"]:
            worst = max(p["ratio_to_pink"] for p in pairs if p["robot"] == robot and CONTROLLERS[p["controller"]].bounded)
            out.append({"target": f"every QP controller's ratio to pink.solve_ik <= {QP_RATIO_TARGET:g} ({robot})",
                        "measured": worst, "met": worst <= QP_RATIO_TARGET})
    if numpy_law:
        out.append({"target": f"a plug-in law in plain numpy (PI 1's Python form) median <= {NUMPY_LAW_TARGET_US:g} us "
                              "(slowest RCM variant, every arm)", "measured": max(numpy_law),
                    "met": max(numpy_law) <= NUMPY_LAW_TARGET_US})
    out.append({"target": "Case 1 run (101 steps, tracing) <= 20 ms", "measured": r["case1_run_ms"], "met": r["case1_run_ms"] <= CASE1_RUN_TARGET_MS})
    for robot, tp in r["throughput_steps_per_s_per_core"].items():
        out.append({"target": f">= {THROUGHPUT_TARGET:.0f} control steps/s per core, the loop in the engine ({robot})",
                    "measured": tp, "met": tp >= THROUGHPUT_TARGET})
    if r.get("first_run_s") is not None:
        out.append({"target": f"first run of a bundled scenario in a new process <= {FIRST_RUN_TARGET_S:g} s",
                    "measured": r["first_run_s"], "met": r["first_run_s"] <= FIRST_RUN_TARGET_S})
    return out


def profile_pair(rcm_label: str, controller: str, steps: int = 3000, top: int = 20) -> str:
    """One pair's ``steps`` control steps: the engine's phases (median [us]), then a cProfile of the
    Python code the step calls (a plug-in's parts, their adapters), sorted by own time. (cProfile
    does not see inside the engine: its phases are its profile.)"""
    import cProfile
    import io
    import pstats

    match = [sc for lbl, name, sc in pair_scenarios() if lbl == rcm_label and name == controller]
    if not match:
        raise ValueError(f"no valid pair '{rcm_label}' / '{controller}'")
    sim = Simulation(validate_scenario(match[0]))
    states = visited_states(sim)
    prof = cProfile.Profile()
    prof.enable()
    stamps = time_steps(sim, states, steps, 0)
    prof.disable()
    t = summarize(f"{rcm_label} / {controller}", rcm_label, controller, stamps)
    buf = io.StringIO()
    buf.write(f"{t.pair}: median {t.median_us:.2f} us per step (p99 {t.p99_us:.2f}); engine phases [us]: "
              + ", ".join(f"{ph} {getattr(t, ph + '_us'):.2f}" for ph in PHASES) + "\n\n")
    pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(top)
    return buf.getvalue()
