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

The running method has one owner, the live run's scenario: a method dropdown asks
:class:`rcmbench.viewer.switcher.PairSwitcher` for a pair (queued while another is being prepared,
the last request winning) and the panel is re-synced from the running pair after every transition,
so the dropdowns, the banner and a recording show what runs. The dropdowns, the sliders and the
banner are written on viser's event loop only, and the dropdowns' callbacks run there too, so a
re-sync never overwrites a choice before it is read. A slider's change is built from the sliders
inside the run's lock (the last change applied reads the last values); a change that fails puts
every slider back to what runs.

Nothing the page sends is trusted (:mod:`rcmbench.viewer.page_values`): a non-finite number or an
option a control does not offer is refused with a message and the control put back. The simulation
thread never dies: an exception in a step or a redraw ends the run with reason ``error`` (the
banner says why) and Reset goes on. Every text from the scenario, a plug-in or an exception goes
into the page through :func:`rcmbench.markup.markdown_text`. Recordings are saved as
``session-<UTC time>-<n>`` (the folder reserved when the name is chosen, so no session's recording
replaces another's), or under a name typed in the page; an existing folder is written over only by
its "Replace" button.
"""

from __future__ import annotations

import contextlib
import threading
import time
import traceback
from collections.abc import Callable
from pathlib import Path

import numpy as np

from rcmbench.config import ConfigError, ScenarioConfig
from rcmbench.markup import markdown_text
from rcmbench.registry import CONTROLLERS, FEATURE_SETS
from rcmbench.sim.live import LiveRun
from rcmbench.variants import all_variants
from rcmbench.viewer import page_values
from rcmbench.viewer.replay import add_plots, camera_placement, place_camera, plot_columns, red_line
from rcmbench.viewer.scene import RunScene, configure, view_of
from rcmbench.viewer.switcher import Pair, PairSwitcher, SwitchState, variant_of

SPEEDS = ("0.1x", "0.25x", "0.5x", "1x", "2x", "5x", "10x")
FRAME_S = 1.0 / 30.0  # [s] between redraws
MAX_STEPS_PER_FRAME = 400
PLOT_EVERY_S = 0.25  # [s] between plot refreshes
WINDOW_S = (5.0, 60.0)  # [s] the plot window's range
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


def utc_stamp() -> str:
    """The time now (UTC) as in a recording's name: ``YYYYMMDD-HHMMSS``."""
    return time.strftime("%Y%m%d-%H%M%S", time.gmtime())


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


class _Quiet(threading.local):
    """Set while this thread writes the controls itself: their callbacks then do nothing."""

    active = False


class Playground:
    """The live session's GUI and scene on ``server``; ``out`` is where recordings are saved."""

    def __init__(self, server, scenario: ScenarioConfig, out: Path = Path("playground")):
        self.server, self.out = server, Path(out)
        self.live = LiveRun(scenario)
        self.lock = threading.RLock()  # guards self.live
        self.loop = server.get_event_loop()  # viser's: the only thread that writes the GUI after it is built
        self.paused = False
        self.saved: list[Path] = []
        self._saves = 0  # recordings named in this session (the counter of their names)
        self._replace_name: str | None = None  # the folder the Replace button writes over
        self._said = ("", False)  # the status line's message, and whether it is an error
        self._quiet = _Quiet()
        self._accepted: dict[int, object] = {}  # id(handle) -> the control's last value accepted
        self._speed_x, self._window_s = 1.0, 20.0
        rcm0 = scenario.rcm.model_dump(mode="json")
        self._start_variant = {variant_of(rcm0): rcm0}  # the starting RCM table, if no variant names it
        self.switcher = PairSwitcher(self.live, self.lock, self._changes_of, self._on_switch)
        configure(server)
        sim = self.live.sim
        self.camera = sim.camera.intrinsics()
        self.scene = RunScene(server.scene, sim.robot, self.camera)
        self._build_gui()
        place_camera(server.initial_camera, camera_placement(sim.robot.base.translation, sim.p_tro))
        self.live.step(1)
        self.redraw(force=True)
        self._render_status()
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
            self.record_name = gui.add_text("save as", "", hint="A folder name under the recordings' folder; "
                                            "empty: a new name session-<UTC time>-<n>.")
            self.save_button = gui.add_button("Save recording")
            self.replace_button = gui.add_button("Replace", color="red", visible=False)
        self._on(self.speed, lambda x: setattr(self, "_speed_x", x), lambda v: page_values.speed("speed", v, SPEEDS))
        self.pause_button.on_click(self._safely(lambda _: self.toggle_pause()))
        self.step_button.on_click(self._safely(lambda _: self.step_once()))
        self.reset_button.on_click(self._safely(lambda _: self.reset()))
        self.record_button.on_click(self._safely(lambda _: self.toggle_record()))
        self.save_button.on_click(self._safely(lambda _: self.save()))
        self.replace_button.on_click(self._safely(lambda _: self.save(self._replace_name, replace=True)
                                                  if self._replace_name else None))
        with gui.add_folder("Method"):
            run = Pair.of(sc)
            variants = list(all_variants()) + [v for v in self._start_variant if v not in all_variants()]
            self.rcm = gui.add_dropdown("RCM model", variants, initial_value=run.rcm)
            self.controller = gui.add_dropdown("controller", list(CONTROLLERS), initial_value=run.controller)
            self.features = gui.add_dropdown("feature set", list(FEATURE_SETS), initial_value=run.features)
            self.refused = gui.add_markdown("")
        for handle, element in ((self.rcm, "rcm"), (self.controller, "controller"), (self.features, "features")):
            self._chosen(handle, element)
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
        v = self._value
        for h in self.weights.values():
            self._on(h, lambda _: self.apply("gains", lambda: {"controller": {"weights": {
                name: float(10.0 ** v(h)) for name, h in self.weights.items()}}}))
        for h in (self.K_s, self.K_rcm):
            self._on(h, lambda _: self.apply("gains", lambda: {"controller": {"gains": {
                "K_s": v(self.K_s), "K_rcm": v(self.K_rcm)}}}))
        self._on(self.v_max, lambda _: self.apply("limits", lambda: {"limits": {"joint_velocity": v(self.v_max)}}))
        for h in (self.r_max, self.eta):
            self._on(h, lambda _: self.apply("gains", lambda: {"rcm": {"r_max": v(self.r_max), "eta": v(self.eta)}}
                                             if self.live.scenario.rcm.model == "vfi" else None))
        with gui.add_folder("Target"):
            self.motion = gui.add_dropdown("motion", MOTION_NAMES, initial_value="line")
            self.play_motion_button = gui.add_button("Play motion")
            gui.add_markdown("Drag the gizmo on the target to hold it elsewhere.")
        self._on(self.motion, lambda _: None, lambda m: page_values.choice("motion", m, MOTION_NAMES))
        self.play_motion_button.on_click(self._safely(lambda _: self.play_motion(self._value(self.motion))))
        with gui.add_folder("Perturb"):
            self.registration = [gui.add_slider(f"trocar registration error {a} [mm]", min=-10.0, max=10.0, step=0.5,
                                                initial_value=0.0) for a in "xyz"]
            self.move_trocar = [gui.add_slider(f"move trocar {a} [mm]", min=-20.0, max=20.0, step=0.5, initial_value=0.0)
                                for a in "xyz"]
            self.noise = gui.add_slider("image noise [px]", min=0.0, max=5.0, step=0.1, initial_value=0.0)
            self.latency = gui.add_slider("latency [steps]", min=0, max=10, step=1, initial_value=0)
        for h in self.registration:
            self._on(h, lambda _: self.apply("perturbation", lambda: {"perturbation": {
                "trocar_offset_mm": [v(s) for s in self.registration], "trocar_error_mm": 0.0}},
                lambda: f"trocar registration error {[v(s) for s in self.registration]} mm"))
        self.trocar0 = np.asarray(self.live.sim.p_tro, dtype=float) * 1e3  # [mm]
        for h in self.move_trocar:
            self._on(h, lambda _: self.apply("trocar", lambda: {"scene": {"trocar": {
                "position": (self.trocar0 + [v(s) for s in self.move_trocar]).tolist(), "lambda0": None}}},
                lambda: f"trocar moved by {[v(s) for s in self.move_trocar]} mm"))
        self._on(self.noise, lambda _: self.apply("perturbation", lambda: {"perturbation": {"image_noise_px": v(self.noise)}}))
        self._on(self.latency, lambda _: self.apply("perturbation", lambda: {"perturbation": {
            "latency_steps": int(v(self.latency))}}))
        self.image = gui.add_image(np.zeros((int(self.camera["height"]), int(self.camera["width"]), 3), np.uint8),
                                   label="camera image [px]", format="jpeg")
        self.window = gui.add_slider("plot window [s]", min=WINDOW_S[0], max=WINDOW_S[1], step=5.0, initial_value=self._window_s)
        self._on(self.window, self._set_window, lambda w: page_values.number("plot window [s]", w, *WINDOW_S))
        self._make_plots()
        self.event_list = gui.add_markdown("")
        p = self.live.path.position(0.0)
        self.gizmo = self.server.scene.add_transform_controls("/target_gizmo", scale=0.08, position=tuple(p),
                                                             disable_rotations=True)
        self.gizmo.on_update(self._safely(lambda _: self._dragged(self.gizmo.position)))
        self._show_refusals(sc.rcm.model)

    def _make_plots(self) -> None:
        self.plots = add_plots(self.server.gui, self.live.trace(), self._units(), markers=True)
        self._plot_features = self.live.scenario.features.set
        self._last_plot = 0.0

    def _units(self) -> dict:
        return {"features": ", ".join(FEATURE_SETS[self.live.scenario.features.set].units)}

    def _show_refusals(self, model: str) -> None:
        """Under the dropdowns: the controllers the running RCM model refuses, and why."""
        by_reason: dict[str, list[str]] = {}
        for name, why in refusals(model).items():
            by_reason.setdefault(why, []).append(name)
        self.refused.content = "" if not by_reason else "<span style='color:#888'>" + "<br>".join(
            f"{markdown_text(', '.join(names))}: refused \\({markdown_text(why)}\\)" for why, names in by_reason.items()) + "</span>"

    # -- the GUI follows the run -------------------------------------------------------------
    def _on(self, handle, action: Callable[[object], object], check: Callable[[object], object] | None = None) -> None:
        """``action(check(value))`` when a page (or a script) moves ``handle``; nothing when the
        playground does. ``check`` (default: a slider's value must be a finite number, a dropdown's
        one of its options) raises ValueError for a value refused: the message is shown and the
        control put back (:meth:`_put_back`). The value accepted last is :meth:`_value`."""
        check = check or _default_check(handle)
        self._accepted[id(handle)] = handle.value

        def update(_) -> None:
            value = handle.value
            if self._quiet.active:  # written by the playground itself: accepted as it is
                self._accepted[id(handle)] = value
                return
            try:
                checked = check(value)
            except ValueError as e:
                self.say(f"not applied: {e}", error=True)
                self._later(self._put_back, handle)
                return
            self._accepted[id(handle)] = value
            action(checked)

        handle.on_update(self._safely(update))

    def _value(self, handle):
        """The value of ``handle`` accepted last (what a change reads: never a value being refused)."""
        return self._accepted.get(id(handle), handle.value)

    def _put_back(self, handle) -> None:
        """A refused value undone (on the event loop): the method and the sliders from what runs, any
        other control (speed, plot window, motion) to the value it had accepted."""
        if all(handle is not h for h in (self.speed, self.window, self.motion)):
            self._sync(sliders=True)
        with self._writing():
            if handle.value != self._value(handle):  # NaN differs from everything, itself too
                handle.value = self._value(handle)

    def _set_window(self, seconds: float) -> None:
        self._window_s = seconds
        self.redraw(force=True)

    def _safely(self, fn: Callable) -> Callable:
        """``fn`` as a callback: an exception is shown in the banner (and its traceback printed), never
        lost in viser's thread pool."""
        def call(*args):
            try:
                return fn(*args)
            except Exception as e:  # noqa: BLE001 - shown; the session goes on
                traceback.print_exc()
                self.say(f"failed: {type(e).__name__}: {e}", error=True)
                return None
        return call

    def _chosen(self, handle, element: str) -> None:
        """A method dropdown asks the switch for the pair with ``element`` changed, whoever chose it:
        a page (on viser's event loop, where every re-sync runs too, so the value read is the one
        the page sent) or a script writing ``handle.value`` (in its thread); never a re-sync."""
        def ask(value) -> None:
            if value not in handle.options:
                self.say(f"not applied: {handle.label}: unknown value {value!r}; allowed: {', '.join(handle.options)}",
                         error=True)
                self._later(self._sync)
            else:
                self.switcher.request(**{element: value})

        async def from_page(event) -> None:
            if event.client_id is not None:
                ask(event.target.value)

        def from_script(event) -> None:
            if event.client_id is None and not self._quiet.active:
                ask(event.target.value)

        handle.on_update(from_page)
        handle.on_update(from_script)

    def _later(self, fn: Callable, *args) -> None:
        """Run ``fn(*args)`` on viser's event loop (nothing once the server has stopped)."""
        with contextlib.suppress(RuntimeError):  # the loop is closed: no page to update
            self.loop.call_soon_threadsafe(fn, *args)

    def _changes_of(self, pair: Pair) -> dict:
        """The partial scenario that makes ``pair`` run (the VFI with the sliders' r_max and eta)."""
        variant = dict(all_variants().get(pair.rcm) or self._start_variant.get(pair.rcm) or {"model": pair.rcm})
        if variant.get("model") == "vfi":
            variant.update(r_max=self._value(self.r_max), eta=self._value(self.eta))
        changes = {"rcm": variant, "controller": {"name": pair.controller}}
        if pair.features != self.live.scenario.features.set:
            changes["features"] = {"set": pair.features, "desired": None, "step": None}
        return changes

    def _on_switch(self, state: SwitchState) -> None:
        """After each transition of the switch: the message, the panel re-synced, the plots redrawn."""
        self.say(state.message, error=state.error)
        self._later(self._sync)
        if state.last == "running":
            self._safely(self.redraw)(True)

    def _sync(self, sliders: bool = False) -> None:
        """The method dropdowns (``sliders``: every slider too) set to what runs (on the event loop)."""
        sc = self.live.scenario
        run = Pair.of(sc)
        with self._writing():
            self.rcm.value, self.controller.value, self.features.value = run.rcm, run.controller, run.features
            if sc.rcm.model == "vfi" and sc.rcm.r_max is not None and sc.rcm.eta is not None:
                self.r_max.value, self.eta.value = float(sc.rcm.r_max), float(sc.rcm.eta)
            if sliders:
                self._sync_sliders(sc)
        self._show_refusals(sc.rcm.model)
        self._render_status()

    def _sync_sliders(self, sc: ScenarioConfig) -> None:
        g, w, p = sc.controller.gains, sc.controller.weights, sc.perturbation
        self.K_s.value, self.K_rcm.value = float(np.mean(g.K_s)), float(g.K_rcm)
        vmax = sc.limits.joint_velocity
        self.v_max.value = float(vmax if vmax is not None else 180.0)
        for name, h in self.weights.items():
            h.value = round(float(np.log10(np.mean(getattr(w, name)))), 1)
        for h, x in zip(self.registration, p.trocar_offset_mm or (0.0, 0.0, 0.0)):
            h.value = float(x)
        pos = sc.scene.trocar.position
        moved = np.asarray(pos, dtype=float) - self.trocar0 if pos is not None else np.zeros(3)  # [mm]
        for h, x in zip(self.move_trocar, moved):
            h.value = round(float(x), 6)
        self.noise.value, self.latency.value = float(p.image_noise_px), int(p.latency_steps)

    @contextlib.contextmanager
    def _writing(self):
        self._quiet.active = True
        try:
            yield
        finally:
            self._quiet.active = False

    def settle(self, timeout: float = 60.0) -> bool:
        """Wait until no switch is pending and the panel shows the result (at most ``timeout`` [s] for
        each); True if so. For tests and scripts."""
        if not self.switcher.wait_idle(timeout):
            return False
        done = threading.Event()
        self._later(done.set)  # after every re-sync scheduled so far
        return done.wait(timeout)

    # -- actions (each under the lock; an invalid change is shown, never raised) ---------------
    def apply(self, kind: str, changes: dict | Callable[[], dict | None], detail: str | Callable[[], str] | None = None,
              replace: tuple[str, ...] = ()) -> bool:
        """Apply ``changes`` (or what ``changes()`` gives, read under the lock: the last change applied
        reads the controls' last values; None: nothing to apply). A change that fails is shown and
        every slider goes back to what runs."""
        with self.lock:
            data = changes() if callable(changes) else changes
            if data is None:
                return False
            try:
                self.live.change(kind, data, detail() if callable(detail) else detail, replace)
            except (ConfigError, ValueError) as e:
                failed = str(e)
            else:
                failed = None
                done = self.live.events[-1].detail
        if failed is not None:
            self.say(f"not applied: {failed}", error=True)
            self._later(self._sync, True)
            return False
        self.say(f"{kind}: {done}")
        return True

    def _dragged(self, position_m) -> None:
        """The gizmo moved (a page's value: three finite coordinates, else refused and put back)."""
        try:
            p = np.asarray(page_values.point("target gizmo", position_m)) * 1e3
        except ValueError as e:
            self.say(f"not applied: {e}", error=True)
            with self.lock:
                back = tuple(self.live.path.position(self.live.t))
            self._later(setattr, self.gizmo, "position", back)
            return
        self.drag_target(p)

    def drag_target(self, p_mm: np.ndarray) -> None:
        with self.lock:
            self.live.drag_target(p_mm)

    def play_motion(self, name: str) -> None:
        with self.lock:
            try:
                table, duration = motion_table(name, self.live.path.position(self.live.t) * 1e3)
            except ValueError as e:
                self.say(f"not applied: {e}", error=True)
                return
            try:
                self.live.play_motion(name, table, duration)
            except (ConfigError, ValueError) as e:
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
        """Back to the start (:meth:`LiveRun.reset`), whatever ended the run."""
        with self.lock:
            self.live.reset()
            self.live.step(1)
            p = self.live.path.position(self.live.t)
            self.gizmo.position = tuple(p)
        self._later(self._sync, True)  # the perturbation controls back to the start, as the run is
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

    def save(self, name: str | None = None, replace: bool = False) -> Path | None:
        """Write the recording to ``out / name`` (None: the name typed in the page; empty: a new
        :meth:`fresh_folder`). An existing folder is written over only with ``replace`` (the page's
        Replace button, shown when a save is refused for it); None if not saved (the banner says why)."""
        typed = self._value(self.record_name) if name is None else name
        with self.lock:
            reserved = None
            try:
                if str(typed).strip():
                    folder = self.out / page_values.folder_name("save as", typed)
                    if folder.exists() and not replace:
                        self._offer_replace(folder.name)
                        self.say(f"not saved: {folder} exists; click 'Replace {folder.name}' to write over it, "
                                 "or give another name", error=True)
                        return None
                else:
                    folder = reserved = self.fresh_folder()
                path = self.live.write(folder, name=folder.name)
            except (ValueError, OSError) as e:
                if reserved is not None:
                    with contextlib.suppress(OSError):
                        reserved.rmdir()  # the empty folder that reserved the name
                self.say(f"not saved: {e}", error=True)
                return None
        self._offer_replace(None)
        self.saved.append(path)
        self.say(f"saved {path} (open it with rcmbench view or export)")
        return path

    def fresh_folder(self) -> Path:
        """A new recording folder ``out/session-<UTC date-time>-<n>`` (n counts this session's
        recordings), created empty now so that no other session takes the name: a name in use is
        skipped (its folder is never written over)."""
        self.out.mkdir(parents=True, exist_ok=True)
        stamp = utc_stamp()
        while True:
            self._saves += 1
            folder = self.out / f"session-{stamp}-{self._saves:03d}"
            try:
                folder.mkdir()  # atomic: fails if the name is taken, by this or any other session
            except FileExistsError:
                continue
            return folder

    def _offer_replace(self, name: str | None) -> None:
        """Show the Replace button for folder ``name`` (None: hide it)."""
        self._replace_name = name
        self._later(self._show_replace, name)

    def _show_replace(self, name: str | None) -> None:
        self.replace_button.visible = name is not None
        if name is not None:
            self.replace_button.label = f"Replace {name}"

    @property
    def message(self) -> str:
        """The status line's last message."""
        return self._said[0]

    def say(self, text: str, error: bool = False, notify: bool = False) -> None:
        """The status line (red for an error); ``notify``: also a banner in every open page."""
        self._said = (text, error)
        self._later(self._render_status)
        if notify:
            for client in self.server.get_clients().values():
                client.add_notification("rcmbench", text, color="red", auto_close_seconds=15.0)

    def _render_status(self) -> None:
        """The banner (on the event loop): the pair running, the one being prepared and the one queued
        (read now, so the last rendering shows the last state), then the message."""
        sc, st = self.live.scenario, self.switcher.state
        run = Pair.of(sc)
        tuned = f" (r_max {sc.rcm.r_max:g} mm, eta {sc.rcm.eta:g} 1/s)" if sc.rcm.model == "vfi" and None not in (sc.rcm.r_max, sc.rcm.eta) else ""
        lines = [f"<b>running:</b> {markdown_text(str(run) + tuned)}"]
        if st.preparing is not None and st.preparing != run:
            lines.append(f"preparing: {markdown_text(str(st.preparing))}"
                         + (f"; queued: {markdown_text(str(st.queued))}" if st.queued is not None else ""))
        text, error = self._said
        ended = self._ended_text()
        for line, red in ((ended, True), (text, error)) if ended and ended != text else ((text, error),):
            if line:
                lines.append(red_line(line) if red else markdown_text(line))
        self.status.content = "<br>".join(lines)

    def _ended_text(self) -> str:
        """What the banner says while the run has ended ("" while it runs)."""
        term = self.live.termination
        if term is None:
            return ""
        return f"run ended: {term.reason} at t = {term.t:.2f} s ({term.detail}); Reset to go on"

    # -- the loop -----------------------------------------------------------------------------
    def _loop(self) -> None:
        """The simulation thread: steps owed at the chosen speed, then a redraw, 30 times a second. An
        exception ends the run (reason ``error``, in the banner); the thread goes on, and Reset too."""
        last, owed = time.perf_counter(), 0.0
        while not self._stop.is_set():
            time.sleep(FRAME_S)
            now = time.perf_counter()
            wall, last = now - last, now
            try:
                owed = self._frame(wall, owed)
            except Exception as e:  # noqa: BLE001 - the run ends with its reason; the thread lives on
                owed = 0.0
                self._end_run(e)

    def _frame(self, wall: float, owed: float) -> float:
        """Advance by ``wall`` [s] of wall-clock time (plus ``owed`` steps); returns the steps still owed."""
        if self.paused or self.live.ended:
            return 0.0
        owed += wall * self._speed_x / self.live.dt
        n = min(int(owed), MAX_STEPS_PER_FRAME)
        owed -= int(owed)
        if n:
            with self.lock:
                ended_before = self.live.ended
                self.live.step(n)
                if self.live.ended and not ended_before:
                    self.say(self._ended_text(), error=True, notify=True)
            self.redraw()
        return owed

    def _end_run(self, e: Exception) -> None:
        """End the run because ``e`` was raised while running it (its traceback goes to stderr)."""
        traceback.print_exception(e)
        try:
            with self.lock:
                self.live.fail(f"{type(e).__name__}: {e}")
            self.say(self._ended_text(), error=True, notify=True)
        except Exception:  # noqa: BLE001 - even the report failed: still never the thread's end
            traceback.print_exc()

    def stop(self) -> None:
        """End the simulation and switch threads (the server stays up)."""
        self._stop.set()
        self.switcher.close()
        self.thread.join(timeout=5.0)

    def redraw(self, force: bool = False) -> None:
        with self.lock:
            if self.live.scenario.features.set != self._plot_features:  # switched: the plots' columns change
                for plot in self.plots:
                    plot.remove()
                self._make_plots()
                force = True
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
        tr = tr[tr["t"] >= tr["t"].iloc[-1] - self._window_s]
        events = [e.t for e in self.live.events if e.t >= tr["t"].iloc[0]]
        rows = np.searchsorted(tr["t"].to_numpy(), events) if events else []
        for plot, (_, x, _, ys) in zip(self.plots, plot_columns(tr, self._units())):
            marks = np.full_like(x, np.nan)
            for r in rows:
                if r < len(x):
                    marks[r] = ys[0][r]
            plot.data = (x, *ys, marks)
        self.event_list.content = "**events** \\(t \\[s\\]\\): " + "; ".join(
            markdown_text(f"{e.t:.1f} {e.kind}: {e.detail}") for e in self.live.events[-6:])


def _default_check(handle) -> Callable[[object], object]:
    """A slider's value must be a finite number; a dropdown's one of its options; else as it is."""
    if hasattr(handle, "options"):
        return lambda v: page_values.choice(handle.label, v, handle.options)
    if hasattr(handle, "min") and hasattr(handle, "max"):
        return lambda v: page_values.number(handle.label, v)
    return lambda v: v
