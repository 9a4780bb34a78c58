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


def test_a_saved_figure_is_cropped_to_its_ink_in_both_files(tmp_path):
    """PNG and PDF share one tight box: every label inside, a margin of savefig.pad_inches around it."""
    from PIL import Image

    from rcmbench.report.figures import PNG_DPI, save

    fig, ax = plt.subplots(figsize=(8.0, 6.0))  # far larger than its ink: the crop must take most of it away
    ax.plot([0, 1], [0, 1])
    ax.set_ylabel("a long label on the left [mm]")
    ax.set_title("a title wider than the axes above them")
    fig.tight_layout()  # leaves a placeholder layout engine, which must not lay the figure out again
    ax.set_position([0.4, 0.4, 0.2, 0.2])
    png, pdf = save(fig, tmp_path / "f")
    img = np.asarray(Image.open(png).convert("L"))
    ink = np.argwhere(img < 250)
    pad = matplotlib.rcParams["savefig.pad_inches"] * PNG_DPI
    h, w = img.shape
    assert w < 0.8 * 8.0 * PNG_DPI and h < 0.8 * 6.0 * PNG_DPI
    margins = (ink[:, 0].min(), h - 1 - ink[:, 0].max(), ink[:, 1].min(), w - 1 - ink[:, 1].max())
    assert all(pad - 3 <= m <= pad + 3 for m in margins), (margins, pad)  # nothing cut, nothing left over
    box = [float(v) for v in pdf.read_bytes().split(b"/MediaBox [")[1].split(b"]")[0].split()]
    np.testing.assert_allclose([box[2] / 72.0, box[3] / 72.0], [w / PNG_DPI, h / PNG_DPI], atol=0.02)  # one box [in]


def test_a_figure_interrupted_while_it_is_written_leaves_the_old_file(tmp_path, monkeypatch):
    """Each file of :func:`save` is written atomically: a write that fails (or is interrupted) midway
    leaves the earlier complete file, and no partial one."""
    from pathlib import Path

    import pytest
    from matplotlib.figure import Figure

    from rcmbench.report.figures import save

    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    old = save(fig, tmp_path / "f")[0].read_bytes()

    def broken(self, fname, **kw):
        Path(fname).write_bytes(b"\x89PNG half")  # a partial file, then the interruption
        raise KeyboardInterrupt

    monkeypatch.setattr(Figure, "savefig", broken)
    fig, ax = plt.subplots()
    with pytest.raises(KeyboardInterrupt):
        save(fig, tmp_path / "f")
    assert (tmp_path / "f.png").read_bytes() == old and sorted(p.name for p in tmp_path.iterdir()) == ["f.pdf", "f.png"]
