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
    (legend,) = [ax.get_legend() for ax in fig.axes if ax.get_legend()]
    assert [t.get_text() for t in legend.get_texts()] == [case.run_spec(n).label for n in names]  # every run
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


# ---------------------------------------------------------------------------------------------------
# Desired values inside the limits; text at least FONT_PT, in every figure `rcmbench reproduce` draws.

import pytest  # noqa: E402

from rcmbench.cases import bundled_cases  # noqa: E402
from rcmbench.report import figures as F  # noqa: E402
from tests.report.figure_checks import catch, drawn_text, small_texts, texts_showing  # noqa: E402

CASES = {c.id: c for c in bundled_cases()}


def _far_from_desired(case, offset: float) -> dict[str, pd.DataFrame]:
    """Traces of every run of ``case`` whose features settle ``offset`` units off the desired values
    (the steady-state offset the features figure exists to show) and move by a fifth of it."""
    sc = next(iter(case.scenarios.values()))
    desired = sc.features.desired_values()
    t = np.linspace(0.0, 10.0, 101)
    out = {}
    for k, name in enumerate(case.scenarios):
        cols = {"t": t}
        for i, d in enumerate(desired, start=1):
            cols[f"s{i}"] = d + offset * (1.0 + 0.2 * np.exp(-t)) + 0.01 * k
            cols[f"sd{i}"] = np.full_like(t, d)
        out[name] = pd.DataFrame(cols)
    return out


@pytest.mark.parametrize("case_id", sorted(CASES))
@pytest.mark.parametrize("offset", [40.0, -25.0])
def test_desired_values_lie_inside_every_features_panel(tmp_path, monkeypatch, case_id, offset):
    case = CASES[case_id]
    traces = _far_from_desired(case, offset)
    figs = catch(monkeypatch, "rcmbench.report.figures")
    F.features_figure(case, traces, tmp_path / "f", next(iter(case.scenarios.values())).features.set)
    (fig,) = figs.values()
    first = next(iter(traces.values()))
    panels = [ax for ax in fig.axes if ax.get_ylabel()]
    assert len(panels) == len([c for c in first if c.startswith("sd")])
    for i, ax in enumerate(panels, start=1):
        lo, hi = ax.get_ylim()
        d = first[f"sd{i}"]
        assert lo < d.min() and d.max() < hi, (ax.get_ylabel(), (lo, hi), d.min())
        desired_line = [ln for ln in ax.get_lines() if ln.get_label() == "desired"]
        assert desired_line and np.allclose(desired_line[0].get_ydata(), d)
        s = np.concatenate([tr[f"s{i}"].to_numpy() for tr in traces.values()])
        assert lo < np.percentile(s, 1) and np.percentile(s, 99) < hi  # the runs stay in view too
    plt.close(fig)


@pytest.fixture(scope="module")
def real_trace():
    """One run of Case 1 (RCM 1 in the s-plane, QP 1): every column the figures read."""
    import rcmbench

    return rcmbench.run(CASES["case1"].scenarios["rcm1_s_plane"]).trace


def _every_reproduce_figure(trace: pd.DataFrame, tmp_path):
    """Each figure function of :mod:`rcmbench.report.figures` as ``reproduce`` calls it, on copies of one trace."""
    def traces(case):
        return {n: trace.copy() for n in case.scenarios}

    c1, c4b, c5 = CASES["case1"], CASES["case4b"], CASES["case5"]
    L_rod = c4b.scenarios["qp1"].scene.scope.L_rod * 1e-3
    runs5 = tuple(n for n in ("rcm2_n2", "rcm2_n3") if n in c5.scenarios)
    yield "rcm error", lambda: F.rcm_error_figure(c1, traces(c1), tmp_path / "a")
    yield "rcm error with zoom", lambda: F.rcm_error_figure(c4b, traces(c4b), tmp_path / "b", zoom=(4.0, 6.0),
                                                            zoom_runs=tuple(c4b.scenarios)[:2])
    yield "features 4-DoF", lambda: F.features_figure(c1, traces(c1), tmp_path / "c", "4dof")
    yield "features 2-DoF", lambda: F.features_figure(c5, traces(c5), tmp_path / "d", "2dof")
    yield "lambda", lambda: F.lambda_figure(c5, traces(c5), tmp_path / "e")
    yield "joint changes", lambda: F.joint_change_figure(c5, traces(c5), tmp_path / "f", runs5)
    yield "singularity", lambda: F.singularity_figure(c4b, traces(c4b), tmp_path / "g", L_rod, "qp1")
    yield "snapshot 4-DoF", lambda: F.snapshot_figure(c1, "rcm1_s_plane", trace, 5.0, tmp_path / "h")
    yield "snapshot 2-DoF", lambda: F.snapshot_figure(c5, "rcm2_n2", trace, 5.0, tmp_path / "i")


def test_every_reproduce_figure_writes_no_text_below_the_minimum_size(tmp_path, monkeypatch, real_trace):
    figs = catch(monkeypatch, "rcmbench.report.figures")
    for what, draw in _every_reproduce_figure(real_trace, tmp_path):
        figs.clear()
        draw()
        (fig,) = figs.values()
        assert not small_texts(fig), (what, small_texts(fig)[:5])
        for ax in fig.axes:  # and every axis says its unit
            if ax.get_ylabel() and ax.name != "3d" and not getattr(ax, "_colorbar", None):
                assert "[" in ax.get_ylabel(), (what, ax.get_ylabel())
            if ax.get_xlabel():
                assert "[" in ax.get_xlabel(), (what, ax.get_xlabel())
        plt.close(fig)


def test_the_snapshot_marks_the_desired_centroid_of_its_time(tmp_path, monkeypatch, real_trace):
    """The white cross is the desired centroid at t (sd1, sd2), not the image centre hard-coded."""
    tr = real_trace.copy()
    tr["sd1"], tr["sd2"] = 40.0, 200.0
    figs = catch(monkeypatch, "rcmbench.report.figures")
    F.snapshot_figure(CASES["case1"], "rcm1_s_plane", tr, 5.0, tmp_path / "s")
    (fig,) = figs.values()
    image = fig.axes[1]
    (cross,) = [ln for ln in image.get_lines() if ln.get_label() == "desired centroid"]
    assert (cross.get_xdata()[0], cross.get_ydata()[0]) == (40.0, 200.0)
    plt.close(fig)


HOSTILE = r"cost $x$ or $\frac{$"  # four $: matplotlib would parse it as mathtext, and \frac{ does not parse


def test_the_hostile_label_is_mathtext_that_does_not_parse_unless_escaped():
    from rcmbench.markup import mpl_text

    for text, raises in ((HOSTILE, True), (mpl_text(HOSTILE), False)):
        fig, ax = plt.subplots()
        ax.set_title(text)
        if raises:
            with pytest.raises(ValueError):
                fig.canvas.draw()
        else:
            assert texts_showing(fig, HOSTILE)
        plt.close(fig)


def _hostile(case):
    """``case`` with its title and every run label made of :data:`HOSTILE`."""
    from rcmbench.cases import Case

    runs = [r.model_copy(update={"label": f"{HOSTILE} {i}"}) for i, r in enumerate(case.spec.runs)]
    return Case(case.spec.model_copy(update={"title": HOSTILE, "runs": runs}), case.scenarios, case.source)


def test_every_reproduce_figure_shows_case_titles_and_run_labels_as_typed(tmp_path, monkeypatch, real_trace):
    """A case file's title and run labels with ``$`` in them: every figure saves (PNG and PDF), and
    draws them character for character (the title, or a legend entry, shows the ``$``)."""
    for cid in ("case1", "case4b", "case5"):
        monkeypatch.setitem(CASES, cid, _hostile(CASES[cid]))
    real_save, drawn = F.save, []

    def keep(fig, path):
        drawn.append((path.name, texts_showing(fig, HOSTILE)))
        return real_save(fig, path)

    monkeypatch.setattr(F, "save", keep)
    for what, draw in _every_reproduce_figure(real_trace, tmp_path):
        drawn.clear()
        paths = draw()
        ((name, showing),) = drawn
        assert [p.suffix for p in paths] == [".png", ".pdf"] and all(p.stat().st_size for p in paths), what
        assert showing, (what, "no text draws the case's title or a run label as typed")


def test_a_plugin_feature_sets_labels_are_drawn_as_typed(tmp_path, monkeypatch):
    """A plug-in feature set's axis labels are its own strings: drawn as typed, where a bundled set's
    labels stay mathtext."""
    from rcmbench.registry import FEATURE_SETS
    from rcmbench.vision.features import Features2Dof

    class Hostile(Features2Dof):
        labels = (HOSTILE, "$v$ [px]")

    monkeypatch.setitem(FEATURE_SETS, "hostile2", Hostile)
    case = CASES["case5"]
    real_save, drawn = F.save, {}
    monkeypatch.setattr(F, "save", lambda fig, path: drawn.setdefault(path.name, fig) and real_save(fig, path))
    assert F.features_figure(case, _far_from_desired(case, 10.0), tmp_path / "plug", "hostile2")
    assert F.features_figure(case, _far_from_desired(case, 10.0), tmp_path / "own", "2dof")
    plug = [ax.yaxis.label for ax in drawn["plug"].axes if ax.get_ylabel()]
    own = [ax.yaxis.label for ax in drawn["own"].axes if ax.get_ylabel()]
    assert [t in texts_showing(drawn["plug"], HOSTILE) for t in plug] == [True, False]
    assert "$v$[px]" in drawn_text(plug[1])
    assert [drawn_text(t) for t in own] == ["uc[px]", "vc[px]"]  # u with a subscript c: mathtext
