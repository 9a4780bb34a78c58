"""Recorded runs in viser: the same scene as the playground, a timeline (play, pause, step, scrub,
speed), several runs overlaid in their own colours with a legend, the camera image, and time-series
plots that follow the timeline.

:class:`Replay` drives a live :class:`viser.ViserServer` (``rcmbench view``); :func:`export_html`
records the timeline into viser's standalone page (one HTML file with its client and the scene
inside: it opens from the file system with nothing fetched).

Every string from a run folder reaches the page through :func:`rcmbench.markup.markdown_text`
(a shared run.json is anyone's). A value the page sends is checked
(:mod:`rcmbench.viewer.page_values`): a non-finite time, an unknown speed or run is refused with a
message and the control put back; an exception in the timeline's thread stops the playback with
its reason in the banner, and the thread goes on.
"""

from __future__ import annotations

import functools
import math
import threading
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from rcmbench.config import validate_scene
from rcmbench.markup import markdown_text
from rcmbench.outputs import write_file
from rcmbench.results import read_run
from rcmbench.scene.robot import LaparoscopeRobot
from rcmbench.viewer import page_values
from rcmbench.viewer.scene import BEND_SEGMENTS, PALETTE, RunScene, configure, desired_polygon_of, view_of
from rcmbench.viewer.server import start_server, stop_server

SPEEDS = ("0.25x", "0.5x", "1x", "2x", "4x", "10x")


def load_run(run_dir: Path) -> tuple[pd.DataFrame, dict]:
    """The trace and run.json of a run folder, checked (:func:`rcmbench.results.read_run`)."""
    run = read_run(run_dir)
    return run.trace, run.info


def bent_section(robot: LaparoscopeRobot, tr: pd.DataFrame, n: int = BEND_SEGMENTS) -> np.ndarray | None:
    """(K, n + 1, 3) points [mm] in {s} of a flexible scope's bending section per step (None if rigid)."""
    if robot.bending is None:
        return None
    q = tr[[f"q{i}" for i in range(1, robot.nq + robot.n_bend + 1)]].to_numpy(dtype=float)
    out = np.empty((len(q), n + 1, 3))
    for k, x in enumerate(q):
        kin = robot.kinematics(x[: robot.nq], x[robot.nq :])
        out[k] = (kin.p_e + robot.bending.arc(x[robot.nq :], n) @ kin.R.T) * 1e3
    return out


@dataclass
class RecordedRun:
    """A run folder loaded for display."""

    name: str
    trace: pd.DataFrame
    info: dict
    robot: LaparoscopeRobot
    desired_poly: np.ndarray | None
    bend: np.ndarray | None

    @classmethod
    def load(cls, run_dir: Path, stride: int = 1) -> "RecordedRun":
        tr, info = load_run(Path(run_dir))
        tr = tr.iloc[::stride].reset_index(drop=True)
        robot = LaparoscopeRobot(validate_scene(info["scene"]))
        name = f"{info.get('case') or ''}/{info.get('run') or Path(run_dir).name}".strip("/")
        return cls(name, tr, info, robot, desired_polygon_of(info, tr), bent_section(robot, tr))

    @functools.cached_property
    def t(self) -> np.ndarray:
        """The trace's times [s] (read once: every seek and export frame looks them up)."""
        return self.trace["t"].to_numpy(dtype=float)

    def index_at(self, t: float) -> int:
        """The last row at or before ``t`` [s] (the first row before the start)."""
        return int(max(np.searchsorted(self.t, t + 1e-9, side="right") - 1, 0))

    @functools.cached_property
    def rows(self) -> list[dict]:
        """The trace's rows as mappings of column to value, made once (a pandas row per frame costs
        more than the frame's drawing)."""
        return self.trace.to_dict("records")

    def view(self, k: int):
        return view_of(self.rows[k], self.robot, self.info["camera"], self.desired_poly)

    @functools.cached_property
    def plots(self):
        """:func:`plot_columns` of the whole trace, computed once."""
        return plot_columns(self.trace, self.info.get("units") or {})


def run_scenes(server, runs: list[RecordedRun]) -> list[RunScene]:
    """One :class:`RunScene` per run, each in its colour (arms tinted when there are several)."""
    return [RunScene(server.scene, r.robot, r.info["camera"], prefix=f"/run{i}", color=PALETTE[i % len(PALETTE)],
                     tint_arm=len(runs) > 1) for i, r in enumerate(runs)]


def camera_placement(base: np.ndarray, ptro: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(position, look-at point) [m] for an arm based at ``base`` with its trocar at ``ptro`` [m]:
    between the two, seen from the side far enough to hold both."""
    base, ptro = np.asarray(base, dtype=float), np.asarray(ptro, dtype=float)
    mid = 0.5 * (ptro + base) + np.array([0.0, 0.0, 0.15])
    reach = max(float(np.linalg.norm(ptro - base)), 0.4)
    side = np.array([1.0, -1.0, 0.6]) / np.linalg.norm([1.0, -1.0, 0.6])
    return mid + (2.2 * reach + 0.4) * side, mid


def run_placement(run: RecordedRun) -> tuple[np.ndarray, np.ndarray]:
    """:func:`camera_placement` for a recorded run (its base and its first trocar position)."""
    r = run.trace.iloc[0]
    return camera_placement(run.robot.base.translation, np.array([r["ptro_x"], r["ptro_y"], r["ptro_z"]]) * 1e-3)


def place_camera(camera, placement: tuple[np.ndarray, np.ndarray]) -> None:
    """Point viser's camera (a client's, or the initial camera) from ``placement`` (position, look-at) [m]."""
    position, look = placement
    camera.position = tuple(position)
    camera.look_at = tuple(look)
    camera.up_direction = (0.0, 0.0, 1.0)


PLOTS = (  # (title, columns, labels, y unit)
    ("feature error", None, None, "px, mm, deg"),
    ("RCM error in {rcm}", ("ercm_rx", "ercm_ry", "ercm_rz"), ("e_x", "e_y", "e_z"), "mm"),
    ("pivot distance d_pivot", ("d_pivot",), ("d_pivot",), "mm"),
    ("lambda = L_out / L_rod", ("lam",), ("lambda",), "-"),
)
SERIES_COLOURS = ("#4c72b0", "#dd8452", "#55a868", "#c44e52")


def plot_columns(trace: pd.DataFrame, units: dict) -> list[tuple[str, np.ndarray, list[str], list[np.ndarray]]]:
    """Each plot's title (with unit), x = t [s], series labels and y arrays, for one trace
    (``units``: run.json's, naming each feature's unit)."""
    n = len([c for c in trace.columns if c.startswith("sd")])
    names = [u.strip() for u in str(units.get("features", "")).split(",")]
    t = trace["t"].to_numpy(dtype=float)
    out = []
    for title, cols, labels, unit in PLOTS:
        if cols is None:  # feature errors s_i - s_i*
            labels = [f"s{i} - s{i}* [{names[i - 1]}]" if i <= len(names) and names[i - 1] else f"s{i} - s{i}*"
                      for i in range(1, n + 1)]
            ys = [trace[f"s{i}"].to_numpy(dtype=float) - trace[f"sd{i}"].to_numpy(dtype=float) for i in range(1, n + 1)]
        else:
            labels = [f"{lab} [{unit}]" for lab in labels]
            ys = [trace[c].to_numpy(dtype=float) for c in cols]
        out.append((f"{title} [{unit}]", t, labels, ys))
    return out


def add_plots(gui, trace: pd.DataFrame, units: dict, x_range: tuple[float, float] | None = None, markers: bool = False) -> list:
    """One uPlot per quantity of :data:`PLOTS` (``markers``: a last series of points, for events)."""
    import viser.uplot as uplot

    plots = []
    for title, x, labels, ys in plot_columns(trace.iloc[:1], units):
        series = (uplot.Series(label="t [s]"),) + tuple(
            uplot.Series(label=lab, stroke=SERIES_COLOURS[j % 4], width=1.5) for j, lab in enumerate(labels))
        data = (x, *ys)
        if markers:
            series += (uplot.Series(label="events", stroke="#222222", width=0, points={"show": True, "size": 7}),)
            data += (np.full_like(x, np.nan),)
        scales = {"x": {"time": False, **({"range": x_range} if x_range else {})}}
        plots.append(gui.add_uplot(data, series, title=title, aspect=2.0, scales=scales))
    return plots


def red_line(text: str) -> str:
    """``text`` (escaped) as a red line of viser Markdown. A ``<span>`` shown as a block, not a
    ``<div>``: Markdown that starts with a ``<div>`` is an HTML block, where the backslashes of
    :func:`markdown_text` are not undone (the page showed ``t \\[s\\]``)."""
    return f"<span style='display:block;background:#c62828;color:white;padding:6px'>{markdown_text(text)}</span>"


def run_label(info: dict) -> str:
    """A run's line in the legend: its RCM model, controller and how it ended (text, not markup)."""
    rcm, controller = info.get("rcm") or {}, info.get("controller") or {}
    return (f"{rcm.get('label', rcm.get('model', ''))} / {controller.get('name', '')}, "
            f"{(info.get('termination') or {}).get('reason', '')}")


def _seconds(t) -> str:
    return f"{t:.2f}" if isinstance(t, (int, float)) and math.isfinite(t) else "?"


MAX_EVENTS_SHOWN = 30


def run_details(info: dict) -> str:
    """Markdown for one run: how it ended (reason, time, detail) and its events (a playground
    recording's), every string from run.json escaped."""
    term = info.get("termination") or {}
    lines = [f"**ended:** {markdown_text(term.get('reason', ''))} at t = {_seconds(term.get('t'))} s"
             + (f": {markdown_text(term['detail'])}" if term.get("detail") else "")]
    events = [e for e in info.get("events") or [] if isinstance(e, dict)] if isinstance(info.get("events"), list) else []
    if events:
        shown = "; ".join(f"{_seconds(e.get('t'))} {markdown_text(e.get('kind', ''))}: {markdown_text(e.get('detail', ''))}"
                          for e in events[:MAX_EVENTS_SHOWN])
        more = f"; and {len(events) - MAX_EVENTS_SHOWN} more" if len(events) > MAX_EVENTS_SHOWN else ""
        lines.append(f"**events** \\(t \\[s\\]\\): {shown}{more}")
    return "<br>".join(lines)


class Replay:
    """Runs on a live viser server with a timeline, opened at ``at`` [s]; ``seek``/``toggle`` drive it
    from Python too."""

    def __init__(self, server, run_dirs: list[Path], stride: int = 1, at: float = 0.0):
        self.server = server
        configure(server)
        self.runs = [RecordedRun.load(Path(d), stride) for d in run_dirs]
        seen = set()
        for i, r in enumerate(self.runs):  # the dropdown tells runs apart by name
            if r.name in seen:
                r.name = f"{r.name} ({i + 1})"
            seen.add(r.name)
        self.scenes = run_scenes(server, self.runs)
        place_camera(server.initial_camera, run_placement(self.runs[0]))
        self.T = max(float(r.t[-1]) for r in self.runs)
        self.dt = min(float(np.median(np.diff(r.t))) if len(r.t) > 1 else 0.1 for r in self.runs)
        self.playing = False
        self._lock = threading.Lock()
        gui = server.gui
        gui.add_markdown("**Runs** \\(" + ", ".join(f"<span style='color:rgb{PALETTE[i % len(PALETTE)]}'>&#9632;</span> "
                                                        + markdown_text(f"{r.name}: {run_label(r.info)}")
                                                        for i, r in enumerate(self.runs)) + "\\)")
        self.status = gui.add_markdown("")
        self._speed_x, self._selected = 1.0, 0
        self.visible = []
        for i, r in enumerate(self.runs):
            box = gui.add_checkbox(f"show {r.name}", initial_value=True)
            box.on_update(lambda e, i=i: self._set_visible(i, e.target.value))
            self.visible.append(box)
        with gui.add_folder("Timeline"):
            self.time = gui.add_slider("t [s]", min=0.0, max=self.T, step=self.dt, initial_value=0.0)
            self.play_button = gui.add_button("Play")
            self.step_back = gui.add_button("Step back")
            self.step_fwd = gui.add_button("Step forward")
            self.speed = gui.add_dropdown("speed", SPEEDS, initial_value="1x")
        self.time.on_update(self._safely(lambda _: self._page_time()))
        self.play_button.on_click(self._safely(lambda _: self.toggle()))
        self.step_back.on_click(self._safely(lambda _: self.seek(self.t - self.dt)))
        self.step_fwd.on_click(self._safely(lambda _: self.seek(self.t + self.dt)))
        self.speed.on_update(self._safely(lambda _: self._page_speed()))
        self.selected = gui.add_dropdown("camera and plots of", [r.name for r in self.runs], initial_value=self.runs[0].name)
        self.details = gui.add_markdown(run_details(self.runs[0].info))
        self.selected.on_update(self._safely(lambda _: self._page_selected()))
        self.image = gui.add_image(self.runs[0].view(0).image, label="camera image [px]", format="jpeg")
        self.plots = add_plots(gui, self.runs[0].trace, self.runs[0].info.get("units") or {}, (0.0, self.T))
        self._last_plot = 0.0
        self._moving_slider = False
        self.t = 0.0
        self.k = [0] * len(self.runs)
        self.seek(at)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Stop the timeline's thread (the server is the caller's to stop)."""
        self._stop.set()
        self._thread.join(timeout=5.0)

    # -- what the page sends ------------------------------------------------------------------
    def say(self, text: str) -> None:
        """The banner: red, for a value refused or a failure ("" clears it)."""
        self.status.content = red_line(text) if text else ""

    def _safely(self, fn):
        """``fn`` as a callback: an exception is shown in the banner (its traceback printed)."""
        def call(*args):
            try:
                return fn(*args)
            except Exception as e:  # noqa: BLE001 - shown; the replay goes on
                traceback.print_exc()
                self.say(f"failed: {type(e).__name__}: {e}")
                return None
        return call

    def _page_time(self) -> None:
        if self._moving_slider:
            return  # the slider moved because seek set it
        try:
            t = page_values.number("t [s]", self.time.value, 0.0, self.T)
        except ValueError as e:
            self.say(f"not applied: {e}")
            self._set_slider(self.t)
            return
        self.seek(t, from_slider=True)

    def _page_speed(self) -> None:
        try:
            self._speed_x = page_values.speed("speed", self.speed.value, SPEEDS)
        except ValueError as e:
            self.say(f"not applied: {e}")
            self.speed.value = f"{self._speed_x:g}x"

    def _page_selected(self) -> None:
        names = [r.name for r in self.runs]
        try:
            self._selected = names.index(page_values.choice("camera and plots of", self.selected.value, names))
        except ValueError as e:
            self.say(f"not applied: {e}")
            self.selected.value = names[self._selected]
            return
        self.details.content = run_details(self.runs[self._selected].info)
        self.seek(self.t)

    def _set_slider(self, t: float) -> None:
        self._moving_slider = True
        try:
            self.time.value = round(t / self.dt) * self.dt
        finally:
            self._moving_slider = False

    # -- timeline -------------------------------------------------------------------------------
    def seek(self, t: float, from_slider: bool = False) -> None:
        """Show every run at time ``t`` [s] (clipped to the timeline; ValueError if not a finite number)."""
        if from_slider and self._moving_slider:
            return  # the slider moved because seek set it
        t = float(np.clip(page_values.number("t [s]", t), 0.0, self.T))
        with self._lock:
            with self.server.atomic():
                for i, (run, scene) in enumerate(zip(self.runs, self.scenes)):
                    k = run.index_at(t)
                    self.k[i] = k
                    v = run.view(k)
                    scene.show(v, None if run.bend is None else run.bend[k])
                    if i == self._selected:
                        self.image.image = v.image
            self.t = t
        if not from_slider:
            self._set_slider(t)
        self._draw_plots(force=not self.playing)

    def toggle(self) -> None:
        self.playing = not self.playing
        self.play_button.label = "Pause" if self.playing else "Play"
        if self.playing and self.t >= self.T:
            self.seek(0.0)

    def _loop(self) -> None:
        """The timeline's thread: 30 frames a second while playing. An exception stops the playback
        with its reason in the banner; the thread goes on (Play starts again)."""
        last = time.perf_counter()
        while not self._stop.wait(1 / 30):
            now = time.perf_counter()
            try:
                if self.playing:
                    t = self.t + (now - last) * self._speed_x
                    if t >= self.T:
                        t = self.T
                        self.toggle()
                    self.seek(t)
            except Exception as e:  # noqa: BLE001 - the playback stops with its reason; the thread lives on
                traceback.print_exception(e)
                self.playing = False
                self.play_button.label = "Play"
                self.say(f"playback stopped: {type(e).__name__}: {e}")
            last = now

    def _set_visible(self, i: int, on: bool) -> None:
        self.scenes[i].set_visible(on)

    def _draw_plots(self, force: bool = False) -> None:
        now = time.perf_counter()
        if not force and now - self._last_plot < 0.25:  # 4 plot refreshes per second while playing
            return
        self._last_plot = now
        i = self._selected
        k = self.k[i] + 1
        for plot, (_, x, _, ys) in zip(self.plots, self.runs[i].plots):
            plot.data = (x[:k], *[y[:k] for y in ys])


def export_html(run_dirs: list[Path], out: Path, stride: int = 1, progress=None) -> Path:
    """Write the runs' replay to ``out`` (atomically): viser's standalone page with the timeline
    recorded frame by frame (its own play, pause, scrub and speed controls)."""
    runs = [RecordedRun.load(Path(d), stride) for d in run_dirs]
    server = start_server()
    try:
        configure(server)
        scenes = run_scenes(server, runs)
        place_camera(server.initial_camera, run_placement(runs[0]))
        rec = server.get_scene_serializer()
        times = np.unique(np.concatenate([r.t for r in runs]))
        last = 0.0
        for n, t in enumerate(times):
            rec.insert_sleep(float(t) - last)
            last = float(t)
            for run, scene in zip(runs, scenes):
                k = run.index_at(t)
                if n == 0 or run.t[k] == t:  # a run that ended stays where it stopped
                    scene.show(run.view(k), None if run.bend is None else run.bend[k])
            if progress:
                progress(n + 1, len(times))
        page = rec.as_html()
    finally:
        stop_server(server)
    return write_file(Path(out), page)
