"""``rcmbench bench``: how long one control step takes, per controller and RCM variant.

A control step is everything between two commands: kinematics (pinocchio), the RCM terms, the
features and J_t, and the controller's solve. Each (RCM variant, controller) pair is timed on
the configurations its own Case 4 (line) run visits, cycled for ``steps`` steps after a warm-up;
median and p99 come with the per-phase breakdown. In the same process, a reference a user might
otherwise build on is timed the same way: ``pink.solve_ik`` with one frame task on the same UR5
and the same QP solver (daqp). Times are wall-clock microseconds from ``perf_counter_ns``.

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
from rcmbench.variants import RCM_VARIANTS

PHASES = ("kinematics", "rcm", "features", "solve")
TARGETS_US = {"qp1 + RCM 2": 50.0, "pi1": 40.0, "any": 100.0}
QP_RATIO_TARGET = 0.3
CASE1_RUN_TARGET_MS = 20.0
THROUGHPUT_TARGET = 15000.0  # control steps / s / core
ROUNDS = 10  # interleaved timing rounds


@dataclass
class StepTiming:
    pair: str
    rcm: str
    controller: str
    steps: int
    median_us: float
    p99_us: float
    kinematics_us: float
    rcm_us: float
    features_us: float
    solve_us: float
    ratio_to_pink: float | None = None


def _base_scenario():
    case = {c.id: c for c in bundled_cases()}["case4a"]
    return case.scenarios["qp1"].model_dump()


def pair_scenarios() -> list[tuple[str, str, dict]]:
    """Every valid (RCM variant, controller) pair on Case 4 scenario 1 (the line)."""
    base = _base_scenario()
    out = []
    for label, rcm in RCM_VARIANTS.items():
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


def visited_states(sim: Simulation) -> list[tuple[np.ndarray, float, np.ndarray | None]]:
    """(u, t, s_prev) along the scenario's own run: the configurations the step is timed on."""
    buf, _, _ = sim.run()
    tr = buf.frame()
    nq, nf = sim.robot.nq, sim.features.n
    q = tr[[f"q{i}" for i in range(1, nq + 1)]].to_numpy()
    lam = tr["lam"].to_numpy()
    s = tr[[f"s{i}" for i in range(1, nf + 1)]].to_numpy()
    states = []
    for k in range(len(tr)):
        u = np.concatenate((q[k], lam[k : k + 1])) if sim.n_u > nq else q[k].copy()
        states.append((u, float(tr["t"].iloc[k]), s[k - 1] if k else None))
    return states


def time_steps(sim: Simulation, states, steps: int, warmup: int, start: int = 0) -> np.ndarray:
    """(steps, 5) perf_counter_ns stamps per step (start, after each phase), cycling through
    ``states`` from index ``start``."""
    out = np.empty((steps, 5), dtype=np.int64)
    clock: list[int] = []
    n = len(states)
    for i in range(warmup + steps):
        u, t, s_prev = states[(start + i) % n]
        clock.clear()
        sim.control_step(u, t, s_prev, clock)
        if i >= warmup:
            out[i - warmup] = clock
    return out


def round_sizes(steps: int, rounds: int = ROUNDS) -> list[int]:
    """``steps`` split into ``rounds`` near-equal slices (no empty slice)."""
    k = max(1, min(rounds, steps))
    return [steps // k + (1 if i < steps % k else 0) for i in range(k)]


def summarize(label: str, rcm: str, controller: str, stamps: np.ndarray) -> StepTiming:
    total = (stamps[:, -1] - stamps[:, 0]) / 1e3
    phases = np.diff(stamps, axis=1) / 1e3
    med = np.median(phases, axis=0)
    return StepTiming(label, rcm, controller, len(total), float(np.median(total)), float(np.percentile(total, 99)),
                      *(float(x) for x in med))


def pink_stepper(q_states: list[np.ndarray]):
    """A function timing ``n`` pink steps [us] (``Configuration.update`` + ``pink.solve_ik`` with one
    FrameTask on tool0, position and orientation, daqp, dt = 0.1 s), or None without pink."""
    try:
        import pink
        import pinocchio as pin
        from pink.tasks import FrameTask
    except ImportError:
        return None
    from rcmbench.scene.robot import _ur5_model

    model = _ur5_model()
    data = model.createData()
    cfg = pink.Configuration(model, data, q_states[0])
    task = FrameTask("tool0", position_cost=1.0, orientation_cost=1.0)
    task.set_target(cfg.get_transform_frame_to_world("tool0") * pin.SE3(np.eye(3), np.array([0.01, 0.0, 0.0])))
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


def _throughput_worker(seconds: float) -> tuple[int, float]:
    case = {c.id: c for c in bundled_cases()}["case4a"]
    sims = [Simulation(sc) for sc in case.scenarios.values()]
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for sim in sims:
            buf, _, _ = sim.run()
            steps += buf.rows
    return steps, time.perf_counter() - t0


def throughput(seconds: float = 2.0) -> float:
    """Control steps per second on one core, whole runs of Case 4 s1 (every controller), tracing on.
    (Scaling over cores is ``rcmbench throughput``'s job.)"""
    steps, elapsed = _throughput_worker(seconds)
    return steps / elapsed


def run_bench(steps: int = 2000, warmup: int = 200, progress=None, throughput_seconds: float = 2.0) -> dict:
    pairs = pair_scenarios()
    setups = []
    for label, name, sc in pairs:
        sim = Simulation(validate_scenario(sc))
        setups.append((label, name, sim, visited_states(sim)))
    q_states = [u[: setups[0][2].robot.nq] for u, _, _ in setups[0][3]]
    pink_timed = pink_stepper(q_states)
    stamps: list[list[np.ndarray]] = [[] for _ in setups]
    pink_ts: list[np.ndarray] = []
    sizes = round_sizes(steps)
    done = 0
    for r, n in enumerate(sizes):  # interleaved: every pair (and pink) gets a slice per round
        warm = warmup if r == 0 else warmup // ROUNDS  # each slice starts warm: its own code, not the last pair's
        for j, (label, name, sim, states) in enumerate(setups):
            stamps[j].append(time_steps(sim, states, n, warm, start=done))
        if pink_timed is not None:
            pink_timed(warm)
            pink_ts.append(pink_timed(n))
        done += n
        if progress:
            progress(r + 1, len(sizes))
    timings = [summarize(f"{label} / {name}", label, name, np.concatenate(st))
               for (label, name, _, _), st in zip(setups, stamps)]
    pink = None if pink_timed is None else _pink_summary(np.concatenate(pink_ts), pink_timed.version)
    if pink:
        for t in timings:
            t.ratio_to_pink = t.median_us / pink["median_us"]
    result = {
        "machine": {"python": platform.python_version(), "processor": platform.processor() or platform.machine(),
                    "cpu_count": os.cpu_count()},
        "steps_per_pair": steps,
        "warmup": warmup,
        "pairs": [asdict(t) for t in timings],
        "pink": pink,
        "case1_run_ms": case1_run_ms(),
        "throughput_steps_per_s_per_core": throughput(throughput_seconds),
    }
    result["targets"] = check_targets(result)
    return result


def check_targets(r: dict) -> list[dict]:
    """The issue's targets with the measured value and whether each is met."""
    pairs = r["pairs"]
    qp1_rcm2 = next(p for p in pairs if p["rcm"] == "RCM 2" and p["controller"] == "qp1")
    pi1 = [p["median_us"] for p in pairs if p["controller"] == "pi1"]
    out = [
        {"target": "QP 1 + closed-loop RCM 2 median <= 50 us", "measured": qp1_rcm2["median_us"], "met": qp1_rcm2["median_us"] <= 50.0},
        {"target": "PI 1 median <= 40 us (slowest RCM variant)", "measured": max(pi1), "met": max(pi1) <= 40.0},
        {"target": "every controller median <= 100 us", "measured": max(p["median_us"] for p in pairs),
         "met": max(p["median_us"] for p in pairs) <= 100.0},
    ]
    if r["pink"]:
        worst = max(p["ratio_to_pink"] for p in pairs if CONTROLLERS[p["controller"]].bounded)
        out.append({"target": "every QP controller's ratio to pink.solve_ik <= 0.3", "measured": worst, "met": worst <= QP_RATIO_TARGET})
    out.append({"target": "Case 1 run (101 steps, tracing) <= 20 ms", "measured": r["case1_run_ms"], "met": r["case1_run_ms"] <= CASE1_RUN_TARGET_MS})
    out.append({"target": ">= 15000 control steps/s per core", "measured": r["throughput_steps_per_s_per_core"],
                "met": r["throughput_steps_per_s_per_core"] >= THROUGHPUT_TARGET})
    return out


def profile_pair(rcm_label: str, controller: str, steps: int = 3000, top: int = 20) -> str:
    """cProfile of ``steps`` control steps of one pair; the report sorted by own time."""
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
    time_steps(sim, states, steps, 0)
    prof.disable()
    buf = io.StringIO()
    pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(top)
    return buf.getvalue()
