"""``rcmbench play``: a live simulation steered from the browser (viser).

The scene is the replay's (:mod:`rcmbench.viewer.scene`); the engine is :class:`rcmbench.sim.live.LiveRun`.
A thread advances the simulation at the chosen speed (real time by default: ``speed x`` wall-clock
seconds per simulated second) and redraws the scene at up to 30 frames per second. The panel:

- method: the RCM variant, the controller and the feature set, switched mid-run (the new pair takes
  over from the current state); controllers the chosen model refuses are listed with the reason;
- gains and limits: K_s, K_rcm, the joint velocity limit, the VFI's r_max and eta;
- target: a transform gizmo to drag it, or a motion to play (static, line, helix, figure eight, waypoints);
- perturb: the trocar's registration error, the real trocar moved, image noise, latency;
- run: pause, step, reset, speed; record, and save the recording as a run folder;
- live plots of the feature errors, the RCM error in {rcm}, d_pivot and lambda over the last seconds,
  events marked as points.

A run that ends (solver failure, rcm_lost, target lost) shows a red banner and waits for a reset;
an invalid change shows its reason; neither stops the server.
"""

from __future__ import annotations

import html
import threading
import time
from pathlib import Path

import numpy as np

from rcmbench.config import ConfigError, ScenarioConfig
from rcmbench.registry import CONTROLLERS, FEATURE_SETS
from rcmbench.sim.live import LiveRun
from rcmbench.variants import all_variants
from rcmbench.viewer.replay import add_plots, camera_placement, place_camera, plot_columns
from rcmbench.viewer.scene import RunScene, configure, view_of

SPEEDS = ("0.1x", "0.25x", "0.5x", "1x", "2x", "5x", "10x")
FRAME_S = 1.0 / 30.0  # [s] between redraws
MAX_STEPS_PER_FRAME = 400
PLOT_EVERY_S = 0.25  # [s] between plot refreshes
MOTION_NAMES = ("static", "line", "helix", "figure8", "waypoints")


def motion_table(name: str, at_mm: np.ndarray) -> tuple[dict, float]:
    """A scenario ``trajectory`` table [mm] for a motion starting near ``at_mm``, and its duration [s]."""
    c = np.asarray(at_mm, dtype=float)
    if name == "static":
        return {"kind": "static", "position": c.tolist()}, 1.0
    if name == "line":
        return {"kind": "line", "start": c.tolist(), "end": (c + [100.0, 0.0, 0.0]).tolist()}, 10.0
    if name == "helix":
        return {"kind": "helix", "center": (c - [100.0, 0.0, 0.0]).tolist(), "radius": 100.0, "rise": 100.0}, 60.0
    if name == "figure8":
        return {"kind": "figure8", "center": c.tolist(), "a": 40.0, "b": 40.0}, 20.0
    if name == "waypoints":
        square = [c, c + [40.0, 0.0, 0.0], c + [40.0, 40.0, 0.0], c + [0.0, 40.0, 0.0], c]
        return {"kind": "waypoints", "points": [p.tolist() for p in square], "times": [0.0, 4.0, 8.0, 12.0, 16.0]}, 16.0
    raise ValueError(f"unknown motion '{name}'; allowed: {', '.join(MOTION_NAMES)}")


def variant_of(rcm: dict) -> str:
    """The label of :data:`rcmbench.variants.RCM_VARIANTS` whose options match ``rcm`` (its model otherwise)."""
    for label, v in all_variants().items():
        if all(rcm.get(k) == val for k, val in v.items()):
            return label
    return str(rcm.get("model"))


def refusals(model: str) -> dict[str, str]:
    """Controllers the RCM model refuses, with the reason (the registry's own check)."""
    from rcmbench.config import _check_pair

    out = {}
    for name in CONTROLLERS:
        try:
            _check_pair(model, name)
        except ValueError as e:
            out[name] = str(e)
    return out


class Playground:
    """The live session's GUI and scene on ``server``; ``out`` is where recordings are saved."""

    def __init__(self, server, scenario: ScenarioConfig, out: Path = Path("playground")):
        self.server, self.out = server, Path(out)
        self.live = LiveRun(scenario)
        self.lock = threading.RLock()
        self.paused = False
        self.saved: list[Path] = []
        self.message = ""
        self._syncing = False
        configure(server)
        sim = self.live.sim
        self.camera = sim.camera.intrinsics()
        self.scene = RunScene(server.scene, sim.robot, self.camera)
        self._build_gui()
        place_camera(server.initial_camera, camera_placement(sim.robot.base.translation, sim.p_tro))
        self.live.step(1)
        self.redraw(force=True)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._loop, daemon=True)
        self.thread.start()

    # -- GUI ----------------------------------------------------------------------------------
    def _build_gui(self) -> None:
        gui, sc = self.server.gui, self.live.scenario
        self.status = gui.add_markdown("")
        with gui.add_folder("Run"):
            self.pause_button = gui.add_button("Pause")
            self.step_button = gui.add_button("Step")
            self.reset_button = gui.add_button("Reset")
            self.speed = gui.add_dropdown("speed", SPEEDS, initial_value="1x")
            self.record_button = gui.add_button("Record")
            self.save_button = gui.add_button("Save recording")
        self.pause_button.on_click(lambda _: self.toggle_pause())
        self.step_button.on_click(lambda _: self.step_once())
        self.reset_button.on_click(lambda _: self.reset())
        self.record_button.on_click(lambda _: self.toggle_record())
        self.save_button.on_click(lambda _: self.save())
        with gui.add_folder("Method"):
            variants = list(all_variants())
            self.rcm = gui.add_dropdown("RCM model", variants, initial_value=variant_of(sc.rcm.model_dump(mode="json")))
            self.controller = gui.add_dropdown("controller", list(CONTROLLERS), initial_value=sc.controller.name)
            self.features = gui.add_dropdown("feature set", list(FEATURE_SETS), initial_value=sc.features.set)
            self.refused = gui.add_markdown("")
        self.rcm.on_update(lambda _: self.switch())
        self.controller.on_update(lambda _: self.switch())
        self.features.on_update(lambda _: self.switch())
        with gui.add_folder("Gains and limits"):
            g = sc.controller.gains
            self.K_s = gui.add_slider("K_s [1/s]", min=0.1, max=10.0, step=0.1, initial_value=float(np.mean(g.K_s)))
            self.K_rcm = gui.add_slider("K_rcm [1/s]", min=0.1, max=20.0, step=0.1, initial_value=float(g.K_rcm))
            vmax = sc.limits.joint_velocity
            self.v_max = gui.add_slider("joint velocity limit [deg/s]", min=1.0, max=180.0, step=1.0,
                                        initial_value=float(vmax if vmax is not None else 180.0))
            self.r_max = gui.add_slider("VFI r_max [mm]", min=0.1, max=10.0, step=0.1, initial_value=float(sc.rcm.r_max or 1.0))
            self.eta = gui.add_slider("VFI eta [1/s]", min=0.1, max=10.0, step=0.1, initial_value=float(sc.rcm.eta or 1.0))
            w = sc.controller.weights
            self.weights = {name: gui.add_slider(f"log10 {name} [{unit}]", min=lo, max=hi, step=0.1,
                                                 initial_value=round(float(np.log10(np.mean(getattr(w, name)))), 1))
                            for name, unit, lo, hi in (("W_u", "-", -6.0, 0.0), ("W_s", "-", -3.0, 3.0), ("W_rcm", "-", 0.0, 8.0))}
        for h in self.weights.values():
            h.on_update(lambda _: self.apply("gains", {"controller": {"weights": {
                name: float(10.0 ** h.value) for name, h in self.weights.items()}}}))
        for h in (self.K_s, self.K_rcm):
            h.on_update(lambda _: self.apply("gains", {"controller": {"gains": {"K_s": self.K_s.value, "K_rcm": self.K_rcm.value}}}))
        self.v_max.on_update(lambda _: self.apply("limits", {"limits": {"joint_velocity": self.v_max.value}}))
        for h in (self.r_max, self.eta):
            h.on_update(lambda _: self._vfi_options())
        with gui.add_folder("Target"):
            self.motion = gui.add_dropdown("motion", MOTION_NAMES, initial_value="line")
            self.play_motion_button = gui.add_button("Play motion")
            gui.add_markdown("Drag the gizmo on the target to hold it elsewhere.")
        self.play_motion_button.on_click(lambda _: self.play_motion(self.motion.value))
        with gui.add_folder("Perturb"):
            self.registration = [gui.add_slider(f"trocar registration error {a} [mm]", min=-10.0, max=10.0, step=0.5,
                                                initial_value=0.0) for a in "xyz"]
            self.move_trocar = [gui.add_slider(f"move trocar {a} [mm]", min=-20.0, max=20.0, step=0.5, initial_value=0.0)
                                for a in "xyz"]
            self.noise = gui.add_slider("image noise [px]", min=0.0, max=5.0, step=0.1, initial_value=0.0)
            self.latency = gui.add_slider("latency [steps]", min=0, max=10, step=1, initial_value=0)
        for h in self.registration:
            h.on_update(lambda _: self.apply("perturbation", {"perturbation": {
                "trocar_offset_mm": [s.value for s in self.registration], "trocar_error_mm": 0.0}}, "trocar registration error "
                + str([s.value for s in self.registration]) + " mm"))
        self.trocar0 = np.asarray(self.live.sim.p_tro, dtype=float) * 1e3  # [mm]
        for h in self.move_trocar:
            h.on_update(lambda _: self.apply("trocar", {"scene": {"trocar": {
                "position": (self.trocar0 + [s.value for s in self.move_trocar]).tolist(), "lambda0": None}}},
                "trocar moved by " + str([s.value for s in self.move_trocar]) + " mm"))
        self.noise.on_update(lambda _: self.apply("perturbation", {"perturbation": {"image_noise_px": self.noise.value}}))
        self.latency.on_update(lambda _: self.apply("perturbation", {"perturbation": {"latency_steps": int(self.latency.value)}}))
        self.image = gui.add_image(np.zeros((int(self.camera["height"]), int(self.camera["width"]), 3), np.uint8),
                                   label="camera image [px]", format="jpeg")
        self.window = gui.add_slider("plot window [s]", min=5.0, max=60.0, step=5.0, initial_value=20.0)
        self._make_plots()
        self.event_list = gui.add_markdown("")
        p = self.live.path.position(0.0)
        self.gizmo = self.server.scene.add_transform_controls("/target_gizmo", scale=0.08, position=tuple(p),
                                                             disable_rotations=True)
        self.gizmo.on_update(lambda _: self.drag_target(np.asarray(self.gizmo.position) * 1e3))
        self._show_refusals()

    def _make_plots(self) -> None:
        self.plots = add_plots(self.server.gui, self.live.trace(), self._units(), markers=True)
        self._plot_features = self.live.scenario.features.set
        self._last_plot = 0.0

    def _units(self) -> dict:
        return {"features": ", ".join(FEATURE_SETS[self.live.scenario.features.set].units)}

    def _show_refusals(self) -> None:
        model = all_variants()[self.rcm.value]["model"] if self.rcm.value in all_variants() else self.rcm.value
        by_reason: dict[str, list[str]] = {}
        for name, why in refusals(model).items():
            by_reason.setdefault(why, []).append(name)
        self.refused.content = "" if not by_reason else "<span style='color:#888'>" + "<br>".join(
            f"{html.escape(', '.join(names))}: refused ({html.escape(why)})" for why, names in by_reason.items()) + "</span>"

    # -- actions (each under the lock; an invalid change is shown, never raised) ---------------
    def _vfi_options(self) -> None:
        if self.live.scenario.rcm.model == "vfi":
            self.apply("gains", {"rcm": {"r_max": self.r_max.value, "eta": self.eta.value}})

    def apply(self, kind: str, changes: dict, detail: str | None = None, replace: tuple[str, ...] = ()) -> bool:
        if self._syncing:
            return False  # a control moved by the playground itself
        with self.lock:
            try:
                self.live.change(kind, changes, detail, replace)
            except (ConfigError, ValueError) as e:
                self.say(f"not applied: {e}", error=True)
                return False
            self.say(f"{kind}: {self.live.events[-1].detail}")
            return True

    def switch(self) -> None:
        """The chosen RCM variant, controller and feature set take over from the current state; a
        refused pair leaves the running one (and the dropdowns show it again)."""
        if self._syncing:
            return
        self._show_refusals()
        variant = dict(all_variants().get(self.rcm.value, {"model": self.rcm.value}))
        if variant.get("model") == "vfi":
            variant.update(r_max=self.r_max.value, eta=self.eta.value)
        changes = {"rcm": variant, "controller": {"name": self.controller.value}}
        sc = self.live.scenario
        if (variant_of(sc.rcm.model_dump(mode="json")), sc.controller.name, sc.features.set) == \
                (self.rcm.value, self.controller.value, self.features.value):
            return  # already running
        if self.features.value != self.live.scenario.features.set:
            changes["features"] = {"set": self.features.value, "desired": None, "step": None}
        self.say(f"switching to {self.rcm.value} / {self.controller.value} / {self.features.value} "
                 "(a pair's first use compiles its step, once) ...")
        if self.apply("switch", changes, f"{self.rcm.value} / {self.controller.value} / {self.features.value}", replace=("rcm",)):
            if self.live.scenario.features.set != self._plot_features:
                for plot in self.plots:
                    plot.remove()
                self._make_plots()
        else:
            self._sync_method()

    def _sync_method(self) -> None:
        """The dropdowns back to the running pair."""
        sc = self.live.scenario
        self._syncing = True
        try:
            self.rcm.value = variant_of(sc.rcm.model_dump(mode="json"))
            self.controller.value = sc.controller.name
            self.features.value = sc.features.set
        finally:
            self._syncing = False

    def drag_target(self, p_mm: np.ndarray) -> None:
        with self.lock:
            self.live.drag_target(p_mm)

    def play_motion(self, name: str) -> None:
        with self.lock:
            table, duration = motion_table(name, self.live.path.position(self.live.t) * 1e3)
            try:
                self.live.play_motion(name, table, duration)
            except ConfigError as e:
                self.say(f"not applied: {e}", error=True)
                return
        self.say(f"playing {name} for {duration:g} s")

    def toggle_pause(self) -> None:
        self.paused = not self.paused
        self.pause_button.label = "Resume" if self.paused else "Pause"

    def step_once(self) -> None:
        with self.lock:
            self.live.step(1)
        self.redraw(force=True)

    def reset(self) -> None:
        with self.lock:
            self.live.reset()
            self.live.step(1)
            self._syncing = True
            try:  # the perturbation controls back to the start, as the run is
                for h in (*self.registration, *self.move_trocar, self.noise):
                    h.value = 0.0
                self.latency.value = 0
            finally:
                self._syncing = False
            p = self.live.path.position(self.live.t)
            self.gizmo.position = tuple(p)
        self.say("reset")
        self.redraw(force=True)

    def toggle_record(self) -> None:
        with self.lock:
            if self.live.recording:
                self.live.recording = False
                self.record_button.label = "Record"
                self.say("recording stopped (Save writes it)")
            else:
                self.live.start_recording()
                self.record_button.label = "Stop recording"
                self.say("recording")

    def save(self) -> Path | None:
        with self.lock:
            folder = self.out / f"session{len(self.saved) + 1:03d}"
            try:
                path = self.live.write(folder, name=folder.name)
            except (ValueError, OSError) as e:
                self.say(f"not saved: {e}", error=True)
                return None
        self.saved.append(path)
        self.say(f"saved {path} (open it with rcmbench view or export)")
        return path

    def say(self, text: str, error: bool = False, notify: bool = False) -> None:
        """The status line (red for an error); ``notify``: also a banner in every open page."""
        self.message = text
        safe = html.escape(text)
        self.status.content = f"<div style='background:#c62828;color:white;padding:6px'>{safe}</div>" if error else safe
        if notify:
            for client in self.server.get_clients().values():
                client.add_notification("rcmbench", text, color="red", auto_close_seconds=15.0)

    # -- the loop -----------------------------------------------------------------------------
    def _loop(self) -> None:
        last, owed = time.perf_counter(), 0.0
        while not self._stop.is_set():
            time.sleep(FRAME_S)
            now = time.perf_counter()
            wall, last = now - last, now
            if self.paused or self.live.ended:
                owed = 0.0
                continue
            owed += wall * float(self.speed.value.rstrip("x")) / self.live.dt
            n = min(int(owed), MAX_STEPS_PER_FRAME)
            owed -= int(owed)
            if n:
                with self.lock:
                    ended_before = self.live.ended
                    self.live.step(n)
                    if self.live.ended and not ended_before:
                        term = self.live.termination
                        self.say(f"run ended: {term.reason} at t = {term.t:.2f} s ({term.detail}); Reset to go on",
                                 error=True, notify=True)
                self.redraw()

    def stop(self) -> None:
        """End the simulation thread (the server stays up)."""
        self._stop.set()
        self.thread.join(timeout=5.0)

    def redraw(self, force: bool = False) -> None:
        with self.lock:
            row = self.live.last_row()
            if row is None:
                return
            v = view_of(row, self.live.sim.robot, self.camera, None)
            with self.server.atomic():
                self.scene.show(v, image=False)
            self.image.image = v.image
            now = time.perf_counter()
            if force or now - self._last_plot >= PLOT_EVERY_S:
                self._last_plot = now
                self._draw_plots()

    def _draw_plots(self) -> None:
        tr = self.live.trace()
        tr = tr[tr["t"] >= tr["t"].iloc[-1] - self.window.value]
        events = [e.t for e in self.live.events if e.t >= tr["t"].iloc[0]]
        rows = np.searchsorted(tr["t"].to_numpy(), events) if events else []
        for plot, (_, x, _, ys) in zip(self.plots, plot_columns(tr, self._units())):
            marks = np.full_like(x, np.nan)
            for r in rows:
                if r < len(x):
                    marks[r] = ys[0][r]
            plot.data = (x, *ys, marks)
        self.event_list.content = "**events** (t [s]): " + "; ".join(
            f"{e.t:.1f} {e.kind}: {e.detail}" for e in self.live.events[-6:])
