"""A simulation steered while it runs: the playground's engine, without its GUI.

:class:`LiveRun` advances one control step at a time with :meth:`Simulation.advance` (the loop's own
step and checks) and lets the scenario change under it: the RCM model, the controller, the feature
set, gains, weights, limits and the VFI's options, the trocar (a registration error or the real
trocar moved), image noise and latency. A change builds a new :class:`Simulation` from the changed
scenario and carries the state over: the joint angles (and bending angles) as they are, the RCM
model's extra variables from the current pose, the previous features when the feature set stays.
Every change is an event ``{t [s], kind, detail}``; a recorded session is written as an ordinary
run folder (SPEC section 9) with its events in ``run.json``.

The target follows :class:`LivePath`: held where it was dragged, or a motion played once from the
time it was chosen (then held at its end).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rcmbench.cases import deep_merge
from rcmbench.config import ConfigError, ScenarioConfig, validate_scenario
from rcmbench.control.base import SolveStatus
from rcmbench.scene.target import PYTHON_PATH, Trajectory, make_trajectory
from rcmbench.sim.simulator import Simulation, Termination
from rcmbench.sim.trace import TraceBuffer
from rcmbench.units import mm_to_m


class LivePath(Trajectory):
    """The target's path in a live run: a held point [m], or a motion started at ``t0`` [s]."""

    code = PYTHON_PATH

    def __init__(self, hold: np.ndarray):
        self.hold = np.asarray(hold, dtype=float).copy()
        self.motion: Trajectory | None = None
        self.t0 = 0.0
        self.duration = 0.0

    def position(self, t: float) -> np.ndarray:
        if self.motion is None:
            return self.hold.copy()
        return self.motion.position(min(max(t - self.t0, 0.0), self.duration))

    def play(self, motion: Trajectory, t0: float, duration: float) -> None:
        self.motion, self.t0, self.duration = motion, float(t0), float(duration)

    def hold_at(self, p: np.ndarray) -> None:
        self.hold = np.asarray(p, dtype=float).copy()
        self.motion = None


@dataclass
class Event:
    t: float  # [s]
    kind: str  # start | switch | gains | perturbation | target | motion | reset | ended
    detail: str

    def record(self) -> dict:
        return {"t": self.t, "kind": self.kind, "detail": self.detail}


@dataclass
class LiveRun:
    """One live session. ``step()`` advances it; ``change()`` alters its scenario mid-run."""

    scenario: ScenarioConfig
    window_s: float = 30.0  # [s] of history kept for plots when not recording
    events: list[Event] = field(default_factory=list)

    def __post_init__(self):
        self.initial = self.scenario
        self.path = LivePath(self._start_position())
        self._start(self.scenario)

    def _start_position(self) -> np.ndarray:
        """Where the initial scenario's target is at t = 0 [m]."""
        return make_trajectory(self.initial.trajectory, self.initial.T).position(0.0)

    # -- state --------------------------------------------------------------------------------
    def _start(self, sc: ScenarioConfig) -> None:
        self.scenario = sc
        self.sim = Simulation(sc, path=self.path)
        self.u = self.sim.u0.copy()
        self.t, self.k, self.lost, self.s_prev = 0.0, 0, 0, None
        self.termination: Termination | None = None
        self.recording = False
        self._new_buffer()
        self.events = [Event(0.0, "start", self.pair_label())]

    def _new_buffer(self) -> None:
        self.buf = TraceBuffer(1024, self.sim.n_trace_q, self.sim.features.n)
        self.extra = np.full((1024, 3), np.nan)  # per row: sigma_max, fallback (0/1), step [us]

    def pair_label(self) -> str:
        sc = self.scenario
        return f"{sc.rcm.model} / {sc.controller.name} / {sc.features.set}"

    @property
    def ended(self) -> bool:
        return self.termination is not None

    @property
    def dt(self) -> float:
        return self.scenario.dt

    # -- running ------------------------------------------------------------------------------
    def step(self, n: int = 1) -> int:
        """Advance up to ``n`` control steps (fewer if the run ends); returns the steps taken."""
        done = 0
        while done < n and self.termination is None:
            if self.buf.rows == len(self.buf.data):
                self._grow()
            i = self.buf.rows
            row = self.buf.data[i]
            row[:] = np.nan
            self.k += 1
            try:
                a = self.sim.advance(self.u, self.t, self.s_prev, row, self.k, self.lost)
            except Exception as e:  # noqa: BLE001 - a step that raises (a plug-in, a bad value) ends the run
                self.k -= 1  # the row it began is not kept
                self.fail(f"the control step raised {type(e).__name__}: {e}")
                break
            self.buf.rows += 1
            self.extra[i] = (a.sigma_max, float(a.status is SolveStatus.FALLBACK), a.step_us)
            done += 1
            if a.end is not None:
                self.termination = a.end
                self.events.append(Event(self.t, "ended", f"{a.end.reason}: {a.end.detail}"))
                break
            self.u, self.s_prev, self.lost = a.u, a.s, a.lost
            self.t = self.k * self.dt
        return done

    def fail(self, detail: str) -> None:
        """End the run with reason ``error`` (an exception in the step or in what drives it): the run
        waits for :meth:`reset`, as after any other end."""
        if self.termination is None:
            self.termination = Termination("error", self.t, detail)
            self.events.append(Event(self.t, "ended", f"error: {detail}"))

    def _grow(self) -> None:
        """Twice the rows while recording; else keep the last ``window_s`` of history."""
        data, extra = self.buf.data, self.extra
        if self.recording:
            self.buf.data = np.vstack((data, np.full_like(data, np.nan)))
            self.extra = np.vstack((extra, np.full_like(extra, np.nan)))
            return
        keep = min(max(int(self.window_s / self.dt), 1), len(data) - 1)
        self.buf.data = np.vstack((data[-keep:], np.full((len(data) - keep, data.shape[1]), np.nan)))
        self.extra = np.vstack((extra[-keep:], np.full((len(extra) - keep, 3), np.nan)))
        self.buf.rows = keep

    def trace(self):
        return self.buf.frame()

    def last_row(self):
        """The latest trace row as a mapping (column -> value), or None before the first step."""
        if self.buf.rows == 0:
            return None
        return dict(zip(self.buf.columns, self.buf.data[self.buf.rows - 1]))

    # -- changes ------------------------------------------------------------------------------
    def change(self, kind: str, changes: dict, detail: str | None = None, replace: tuple[str, ...] = ()) -> None:
        """Apply ``changes`` (a partial scenario mapping, paper units) from the current state on; the
        tables named in ``replace`` are replaced whole instead of merged. Invalid changes raise
        :class:`ConfigError` and leave the run as it was."""
        new = self._changed(changes, replace)
        self._carry(new)
        self.events.append(Event(self.t, kind, detail or _describe(changes)))

    def prepare(self, changes: dict, replace: tuple[str, ...] = ()) -> ScenarioConfig:
        """Check ``changes`` as :meth:`change` does and build the changed scenario's engine step, taking
        one step of a throw-away simulation (a part that cannot run fails here, not in the session);
        the run is left as it is. Call it outside the lock that guards :meth:`step`, then
        :meth:`change` runs the pair at once."""
        new = self._changed(changes, replace)
        sim = Simulation(new, path=self.path)
        sim.control_step(sim.u0.copy(), 0.0, None)
        return new

    def _changed(self, changes: dict, replace: tuple[str, ...]) -> ScenarioConfig:
        """The scenario with ``changes``, validated; ConfigError if invalid or not allowed now."""
        data = self.scenario.model_dump(mode="json")
        for key in replace:
            data.pop(key, None)
        new = validate_scenario(deep_merge(data, changes), source="playground")
        if new.features.set != self.scenario.features.set and self.recording:
            raise ConfigError("playground", [("features.set", "cannot change the feature set while recording (the "
                                                              "trace's columns would change); stop recording first")])
        return new

    def _carry(self, new: ScenarioConfig) -> None:
        old_sim, u_old = self.sim, self.u
        sim = Simulation(new, path=self.path)
        n_joint = old_sim.n_trace_q
        u = sim.u0.copy()
        u[:n_joint] = u_old[:n_joint]
        if sim.rcm.extra_variables:
            robot = sim.robot
            kin = robot.kinematics(u[: robot.nq], u[robot.nq : robot.nq + robot.n_bend] if robot.n_bend else None)
            u[n_joint:] = sim.rcm.initial_extra(kin)
        same_features = new.features.set == self.scenario.features.set
        self.scenario, self.sim, self.u = new, sim, u
        if not same_features:
            self.s_prev = None
            self._new_buffer()
        sim.reset()

    def drag_target(self, p_mm) -> None:
        """Hold the target at ``p_mm`` ({s}, mm)."""
        self.path.hold_at(mm_to_m(np.asarray(p_mm, dtype=float)))
        self.events.append(Event(self.t, "target", f"held at {np.round(np.asarray(p_mm, dtype=float), 1).tolist()} mm"))

    def play_motion(self, name: str, trajectory: dict, duration: float) -> None:
        """Play a motion (a scenario ``trajectory`` table, mm) once from now, then hold its end."""
        data = self.scenario.model_dump(mode="json") | {"trajectory": trajectory, "T": duration}
        cfg = validate_scenario(data, source="playground").trajectory
        self.path.play(make_trajectory(cfg, duration), self.t, duration)
        self.events.append(Event(self.t, "motion", f"{name} for {duration:g} s"))

    def reset(self) -> None:
        """Back to the start: the initial scene, target and perturbations, with the method now in use
        (RCM model, controller, feature set, gains, weights, limits)."""
        events = self.events
        kept = {k: getattr(self.scenario, k) for k in ("rcm", "controller", "features", "limits")}
        sc = self.initial.model_copy(update=kept)
        self.path.hold_at(self._start_position())
        self._start(sc)
        self.events = events + [Event(0.0, "reset", self.pair_label())]

    # -- recording ----------------------------------------------------------------------------
    def start_recording(self) -> None:
        """Record from now: the trace restarts at this step, every step kept."""
        self.recording = True
        self._new_buffer()
        self.record_from = len(self.events)
        self.events.append(Event(self.t, "record", "recording started"))

    def write(self, out: Path, name: str = "playground") -> Path:
        """Write what was recorded (or the history kept) as a run folder; the scenario is the one in
        force at the end, the events say what changed and when."""
        from rcmbench.api import Result, run_metrics
        from rcmbench.sim.simulator import RunStats

        trace = self.trace()
        if trace.empty:
            raise ValueError("nothing to write: no step recorded yet")
        sc = self.scenario.model_copy(update={"name": name, "case": "playground"})
        term = self.termination or Termination("stopped", float(trace["t"].iloc[-1]), "the session was stopped by the user")
        extra = self.extra[: self.buf.rows]
        stats = RunStats(int(np.nansum(extra[:, 1])), extra[:, 0], extra[:, 2])
        metrics = run_metrics(sc, trace, term, stats, self.sim.robot.nq)
        events = self.events[getattr(self, "record_from", 0):]
        result = Result(sc, trace, metrics, term, self.sim.camera.intrinsics(),
                        info={"trocar_mm": [float(x) * 1e3 for x in self.sim.p_tro], "events": [e.record() for e in events]})
        return result.write(out)


def _describe(changes: dict, prefix: str = "") -> str:
    parts = []
    for key, value in changes.items():
        if isinstance(value, dict):
            parts.append(_describe(value, f"{prefix}{key}."))
        else:
            parts.append(f"{prefix}{key} = {value}")
    return ", ".join(parts)
