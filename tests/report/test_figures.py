"""Figures that read right: coinciding curves are found and noted, markers follow the runs, 3-D ticks stay few."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from rcmbench.report.figures import AXES, coinciding_runs, rcm_error_figure, scene_axes  # noqa: E402


def _trace(y):
    return pd.DataFrame({"t": np.linspace(0, 1, len(y)), "ercm_rx": y})


def test_coinciding_curves_are_found_and_distinct_ones_are_not():
    y = np.sin(np.linspace(0, 3, 50))
    traces = {"a": _trace(y), "b": _trace(y + 1e-4), "c": _trace(y + 0.1)}
    assert coinciding_runs(traces, ["ercm_rx"]) == [("a", "b")]  # 1e-4 of a range of ~1.1 is below 0.5 %


def test_scene_axes_keep_at_most_five_ticks_per_axis():
    fig = plt.figure()
    ax = fig.add_subplot(projection="3d")
    scene_axes(ax, np.array([[-400.0, 400.0, 0.0], [200.0, 1000.0, 600.0]]), margin=30.0)
    fig.canvas.draw()
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        lo, hi = axis.get_view_interval()
        assert len([t for t in axis.get_majorticklocs() if lo <= t <= hi]) <= 5
    plt.close(fig)


def test_a_zoom_showing_some_runs_marks_each_run_as_the_legend_does(tmp_path, monkeypatch):
    from rcmbench.cases import bundled_cases

    case = next(c for c in bundled_cases() if c.id == "case4b")
    names = [r.name for r in case.spec.runs]
    t = np.linspace(0, 60, 601)
    traces = {n: pd.DataFrame({"t": t, **{col: np.sin(t + k) for col, _ in AXES}}) for k, n in enumerate(names)}
    figs = []
    monkeypatch.setattr("rcmbench.report.figures.save", lambda fig, path: figs.append(fig) or [])
    rcm_error_figure(case, traces, tmp_path / "e", zoom=(40.0, 60.0), zoom_runs=tuple(names[1:]))
    (fig,) = figs
    full, zoom = fig.axes[0], fig.axes[1]
    marks = {line.get_label(): line.get_marker() for line in full.get_lines()}
    assert len(set(marks.values())) == len(names)
    assert len(zoom.get_lines()) == len(names) - 1
    for line in zoom.get_lines():
        assert line.get_marker() == marks[line.get_label()]
    plt.close(fig)
