"""Recorded runs in viser: the same scene as the playground, a timeline (play, pause, step, scrub,
speed), several runs overlaid in their own colours with a legend, the camera image, and time-series
plots that follow the timeline.

:class:`Replay` drives a live :class:`viser.ViserServer` (``rcmbench view``); :func:`export_html`
records the timeline into viser's standalone page (one HTML file with its client and the scene
inside: it opens from the file system with nothing fetched).
"""

from __future__ import annotations

import functools
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from rcmbench.config import validate_scene
from rcmbench.markup import markdown_text
from rcmbench.outputs import write_file
from rcmbench.results import read_run
from rcmbench.scene.robot import LaparoscopeRobot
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


class Replay:
    """Runs on a live viser server with a timeline, opened at ``at`` [s]; ``seek``/``toggle`` drive it
    from Python too."""

    def __init__(self, server, run_dirs: list[Path], stride: int = 1, at: float = 0.0):
        self.server = server
        configure(server)
        self.runs = [RecordedRun.load(Path(d), stride) for d in run_dirs]
        self.scenes = run_scenes(server, self.runs)
        place_camera(server.initial_camera, run_placement(self.runs[0]))
        self.T = max(float(r.t[-1]) for r in self.runs)
        self.dt = min(float(np.median(np.diff(r.t))) if len(r.t) > 1 else 0.1 for r in self.runs)
        self.playing = False
        self._lock = threading.Lock()
        gui = server.gui
        gui.add_markdown("**Runs** (" + ", ".join(f"<span style='color:rgb{PALETTE[i % len(PALETTE)]}'>&#9632;</span> "
                                                     + markdown_text(f"{r.name}: {r.info['rcm'].get('label', r.info['rcm'].get('model', ''))} / "
                                                                     f"{r.info['controller']['name']}, {r.info['termination']['reason']}")
                                                     for i, r in enumerate(self.runs)) + ")")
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
        self.time.on_update(lambda _: self.seek(self.time.value, from_slider=True))
        self.play_button.on_click(lambda _: self.toggle())
        self.step_back.on_click(lambda _: self.seek(self.t - self.dt))
        self.step_fwd.on_click(lambda _: self.seek(self.t + self.dt))
        self.selected = gui.add_dropdown("camera and plots of", [r.name for r in self.runs], initial_value=self.runs[0].name)
        self.selected.on_update(lambda _: self._draw_plots(force=True))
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

    # -- timeline -------------------------------------------------------------------------------
    def seek(self, t: float, from_slider: bool = False) -> None:
        """Show every run at time ``t`` [s] (clipped to the timeline)."""
        if from_slider and self._moving_slider:
            return  # the slider moved because seek set it
        t = float(np.clip(t, 0.0, self.T))
        with self._lock:
            with self.server.atomic():
                for i, (run, scene) in enumerate(zip(self.runs, self.scenes)):
                    k = run.index_at(t)
                    self.k[i] = k
                    v = run.view(k)
                    scene.show(v, None if run.bend is None else run.bend[k])
                    if run.name == self.selected.value:
                        self.image.image = v.image
            self.t = t
        if not from_slider:
            self._moving_slider = True
            try:
                self.time.value = round(t / self.dt) * self.dt
            finally:
                self._moving_slider = False
        self._draw_plots(force=not self.playing)

    def toggle(self) -> None:
        self.playing = not self.playing
        self.play_button.label = "Pause" if self.playing else "Play"
        if self.playing and self.t >= self.T:
            self.seek(0.0)

    def _loop(self) -> None:
        last = time.perf_counter()
        while not self._stop.wait(1 / 30):
            now = time.perf_counter()
            if self.playing:
                t = self.t + (now - last) * float(self.speed.value.rstrip("x"))
                if t >= self.T:
                    t = self.T
                    self.toggle()
                self.seek(t)
            last = now

    def _set_visible(self, i: int, on: bool) -> None:
        self.scenes[i].set_visible(on)

    def _draw_plots(self, force: bool = False) -> None:
        now = time.perf_counter()
        if not force and now - self._last_plot < 0.25:  # 4 plot refreshes per second while playing
            return
        self._last_plot = now
        i = [r.name for r in self.runs].index(self.selected.value)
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
