"""The reproduction's figures, one per figure of the paper's results (PNG and PDF).

Every figure is drawn from traces; labels and line styles come from the case files (the paper's
legends where it gives them). Units on every axis. Every string from a case file, a scenario or a
plug-in reaches a figure through :func:`rcmbench.markup.mpl_text` (shown as typed: a ``$`` in a run
label neither starts mathtext nor breaks the figure); only this module's own labels are mathtext.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.layout_engine import PlaceHolderLayoutEngine  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from rcmbench.cases import Case  # noqa: E402
from rcmbench.config import ScenarioConfig  # noqa: E402
from rcmbench.markup import mpl_text  # noqa: E402
from rcmbench.outputs import write_with  # noqa: E402
from rcmbench.scene.robot import LaparoscopeRobot  # noqa: E402
from rcmbench.vision.camera import PinholeCamera  # noqa: E402
from rcmbench.vision.features import desired_image_polygon  # noqa: E402

AXES = (("ercm_rx", "$e_x$ [mm]"), ("ercm_ry", "$e_y$ [mm]"), ("ercm_rz", "$e_z$ [mm]"))
UR5_A2, UR5_A3, UR5_D5 = -0.425, -0.39225, 0.09465  # [m] UR5 DH constants


PNG_DPI = 110
FONT_PT = 8  # [pt] the smallest text of any figure (ticks, legends, notes, cell labels)
LEGEND_IN = 1.7  # [in] added to a line plot's width for the legend beside its panels


def save(fig, path: Path) -> list[Path]:
    """``fig`` as ``path``.png (PNG_DPI) and .pdf, both cropped to one tight box [in], laid out once
    (``bbox_inches="tight"``, and the placeholder ``tight_layout`` leaves, lay it out again for each
    file), each file written atomically (an interrupted write leaves the old file or none); closes it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(fig.get_layout_engine(), PlaceHolderLayoutEngine):  # tight_layout() has placed the axes
        fig.set_layout_engine(None)
    fig.set_dpi(PNG_DPI)  # the box measured in the PNG's text metrics
    box = fig.get_tightbbox(fig.canvas.get_renderer()).padded(matplotlib.rcParams["savefig.pad_inches"])
    out = []
    for ext in ("png", "pdf"):
        p = path.with_suffix(f".{ext}")
        write_with(p, lambda tmp, ext=ext: fig.savefig(tmp, dpi=PNG_DPI if ext == "png" else None, bbox_inches=box,
                                                       metadata={"CreationDate": None} if ext == "pdf" else None))
        out.append(p)
    plt.close(fig)
    return out


MARKERS = ("o", "s", "^", "v", "D", "P", "X", "*")
N_MARKS = 8  # markers per curve


def _style(case: Case, run: str) -> dict:
    s = case.run_spec(run)
    return {"color": s.style.color, "linestyle": s.style.linestyle, "label": mpl_text(s.label), "linewidth": 1.4}


def _plot_runs(ax, case: Case, traces: dict[str, pd.DataFrame], col: str, rows=None) -> None:
    """One curve per run with its case style, and markers staggered along t (run i of the case's n
    starts at i/n of the marker spacing), so curves that coincide still show every run. A run's
    marker and offset follow its place in the case, so a panel showing some of the runs (a zoom)
    marks each as the legend does."""
    order = [r.name for r in case.spec.runs]
    n = len(order)
    for name, tr in traces.items():
        i = order.index(name)
        w = tr if rows is None else tr[rows(tr)]
        step = max(len(w) // N_MARKS, 1)
        ax.plot(w["t"], w[col], marker=MARKERS[i % len(MARKERS)], markersize=3.5, markerfacecolor="none",
                markevery=(i * step // n, step), **_style(case, name))


def coinciding_runs(traces: dict[str, pd.DataFrame], cols: list[str], rel: float = 0.005) -> list[tuple[str, str]]:
    """Pairs of runs whose curves are indistinguishable in every given column: the largest difference
    is below ``rel`` of that column's range over all runs."""
    names = list(traces)
    pairs = []
    for a in range(len(names)):
        for b in range(a + 1, len(names)):
            ta, tb = traces[names[a]], traces[names[b]]
            if len(ta) != len(tb):
                continue
            same = True
            for col in cols:
                span = max(np.nanmax(np.abs(tr[col].to_numpy())) for tr in traces.values()) or 1.0
                if np.nanmax(np.abs(ta[col].to_numpy() - tb[col].to_numpy())) > rel * span:
                    same = False
                    break
            if same:
                pairs.append((names[a], names[b]))
    return pairs


def _note_coinciding(fig, case: Case, traces: dict[str, pd.DataFrame], cols: list[str]) -> None:
    pairs = coinciding_runs(traces, cols)
    if pairs:
        text = "; ".join(f"{mpl_text(case.run_spec(a).label)} and {mpl_text(case.run_spec(b).label)}" for a, b in pairs)
        fig.text(0.01, 0.0, f"Coinciding curves (within 0.5 % of the range): {text}; the staggered markers show each.",
                 fontsize=FONT_PT, color="0.3", ha="left", va="top", wrap=True)


def rcm_error_figure(case: Case, traces: dict[str, pd.DataFrame], path: Path, zoom: tuple[float, float] | None = None,
                     zoom_runs: tuple[str, ...] = ()) -> list[Path]:
    """RCM error e = p_tro - p_rcm in {rcm} vs time, one panel per axis (zoom column optional)."""
    ncol = 2 if zoom else 1
    fig, axes = plt.subplots(3, ncol, figsize=(7.0 + LEGEND_IN if zoom else 5.2 + LEGEND_IN, 6.2), sharex="col", squeeze=False)
    for r, (col, ylabel) in enumerate(AXES):
        _plot_runs(axes[r, 0], case, traces, col)
        if zoom:
            _plot_runs(axes[r, 1], case, {n: tr for n, tr in traces.items() if n in zoom_runs}, col,
                       rows=lambda tr: (tr["t"] >= zoom[0]) & (tr["t"] <= zoom[1]))
        axes[r, 0].set_ylabel(ylabel)
        axes[r, 0].grid(alpha=0.3)
        _min_span(axes[r, 0])
        if zoom:
            _min_span(axes[r, 1])
            axes[r, 1].grid(alpha=0.3)
            axes[r, 1].set_title(f"zoom {zoom[0]:g}-{zoom[1]:g} s" if r == 0 else "", fontsize=9)
    for c in range(ncol):
        axes[-1, c].set_xlabel("t [s]")
    _legend_right(axes[0, -1], of=axes[0, 0])  # every run (a zoom shows some)
    fig.suptitle(f"{mpl_text(case.spec.title)}: RCM error in {{rcm}}", fontsize=10)
    fig.tight_layout()
    _note_coinciding(fig, case, traces, [c for c, _ in AXES])
    return save(fig, path)


def _legend_right(ax, of=None) -> None:
    """The legend of the curves of ``of`` (default ``ax``) beside ``ax``, outside its data (inside, it
    hid the start of the curves)."""
    handles, labels = (of or ax).get_legend_handles_labels()
    ax.legend(handles, labels, fontsize=FONT_PT, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)


def _min_span(ax, span: float = 0.1) -> None:
    """Keep at least ``span`` [mm] of y range so round-off (1e-13 mm) is not magnified into noise."""
    lo, hi = ax.get_ylim()
    if hi - lo < span:
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - span / 2, mid + span / 2)


def features_figure(case: Case, traces: dict[str, pd.DataFrame], path: Path, feature_set: str) -> list[Path]:
    """Features vs time with the desired values (black dotted); each panel's y range spans the 1-99th
    percentiles of the runs and every desired value, padded by 15 % (at least 0.15 of its unit)."""
    labels = feature_axis_labels(feature_set)
    fig, axes = plt.subplots(len(labels), 1, figsize=(5.2 + LEGEND_IN, 1.55 * len(labels) + 0.8), sharex=True)
    for i, ylabel in enumerate(labels, start=1):
        ax = axes[i - 1]
        _plot_runs(ax, case, traces, f"s{i}")
        first = next(iter(traces.values()))
        ax.plot(first["t"], first[f"sd{i}"], color="black", linestyle=":", linewidth=1.0, label="desired")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        lo, hi = np.nanpercentile(np.concatenate([tr[f"s{i}"].to_numpy() for tr in traces.values()]), [1, 99])
        desired = first[f"sd{i}"].to_numpy()
        lo, hi = min(lo, np.nanmin(desired)), max(hi, np.nanmax(desired))  # the offset from desired must show
        pad = 0.15 * max(hi - lo, 1.0)
        ax.set_ylim(lo - pad, hi + pad)
    axes[-1].set_xlabel("t [s]")
    _legend_right(axes[0])
    fig.suptitle(f"{mpl_text(case.spec.title)}: visual features", fontsize=10)
    fig.tight_layout()
    _note_coinciding(fig, case, traces, [f"s{i}" for i in range(1, len(labels) + 1)])
    return save(fig, path)


def feature_axis_labels(feature_set: str) -> tuple[str, ...]:
    """The feature set's axis labels: a bundled set's as mathtext (``$u_c$ [px]``), a plug-in's as
    text (its names, units and labels are someone else's strings)."""
    from rcmbench.registry import FEATURE_SETS

    labels = FEATURE_SETS[feature_set].axis_labels()
    return labels if feature_set in FEATURE_SETS.bundled else tuple(mpl_text(x) for x in labels)


def lambda_figure(case: Case, traces: dict[str, pd.DataFrame], path: Path) -> list[Path]:
    fig, ax = plt.subplots(figsize=(5.2 + LEGEND_IN, 2.8))
    _plot_runs(ax, case, traces, "lam")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$\lambda = L_{out}/L_{rod}$ [-]")
    ax.grid(alpha=0.3)
    _legend_right(ax)
    ax.set_title(f"{mpl_text(case.spec.title)}: $\\lambda$ vs time", fontsize=10)
    fig.tight_layout()
    _note_coinciding(fig, case, traces, ["lam"])
    return save(fig, path)


def joint_change_figure(case: Case, traces: dict[str, pd.DataFrame], path: Path, runs: tuple[str, ...]) -> list[Path]:
    """Joint-angle changes Theta(t) - Theta(0) [deg], one panel per run."""
    fig, axes = plt.subplots(1, len(runs), figsize=(4.2 * len(runs), 3.0), sharey=True, squeeze=False)
    for ax, name in zip(axes[0], runs):
        tr = traces[name]
        n = case.scenarios[name].scene.robot.n_joints
        for j in range(1, n + 1):
            ax.plot(tr["t"], np.degrees(tr[f"q{j}"] - tr[f"q{j}"].iloc[0]), label=f"$\\Delta\\theta_{j}$")
        q = tr[[f"q{j}" for j in range(1, n + 1)]].to_numpy()
        d = q[-1] - q[0]
        ax.set_title(f"{mpl_text(case.run_spec(name).label)}: $\\Delta\\Theta^T\\Delta\\Theta$ = {d @ d:.3f} rad$^2$", fontsize=9)
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("joint change [deg]")
    axes[0, -1].legend(fontsize=FONT_PT, ncol=2)
    fig.tight_layout()
    return save(fig, path)


def singularity_factors(trace: pd.DataFrame, L_rod_m: float) -> pd.DataFrame:
    """Which part of the arm is singular: det(bJ_b) = -a2 a3 sin(q3) sin(q5) (a2 c2 + a3 c23 + d5 s234).

    elbow = |sin q3|, wrist = |sin q5|, shoulder = |a2 cos q2 + a3 cos(q2+q3) + d5 sin(q2+q3+q4)| [mm],
    and the insertion L_in = (1 - lambda) L_rod [mm] (the IK law divides by it).
    """
    q2, q3, q4, q5 = (trace[f"q{i}"].to_numpy() for i in (2, 3, 4, 5))
    return pd.DataFrame({
        "t": trace["t"],
        "elbow": np.abs(np.sin(q3)),
        "wrist": np.abs(np.sin(q5)),
        "shoulder_mm": 1e3 * np.abs(UR5_A2 * np.cos(q2) + UR5_A3 * np.cos(q2 + q3) + UR5_D5 * np.sin(q2 + q3 + q4)),
        "L_in_mm": 1e3 * (1.0 - trace["lam"].to_numpy()) * L_rod_m,
    })


def singularity_figure(case: Case, traces: dict[str, pd.DataFrame], path: Path, L_rod_m: float, ref: str) -> list[Path]:
    """sigma_min of [J_t; J_rcm] for every run, and the singular factors along the reference run."""
    fig, axes = plt.subplots(3, 1, figsize=(6.0, 6.6), sharex=True)
    for name, tr in traces.items():
        axes[0].semilogy(tr["t"], tr["sigma_min"], **_style(case, name))
    axes[0].set_ylabel(r"$\sigma_{min}([J_t; J_{rcm}])$ [SI]")
    axes[0].legend(fontsize=FONT_PT)
    f = singularity_factors(traces[ref], L_rod_m)
    axes[1].plot(f["t"], f["elbow"], label=r"elbow $|\sin q_3|$")
    axes[1].plot(f["t"], f["wrist"], label=r"wrist $|\sin q_5|$")
    axes[1].plot(f["t"], f["shoulder_mm"] / f["shoulder_mm"].max(), label="shoulder term / its max")
    axes[1].set_ylabel(f"factors of det($^bJ_b$) [-]\nalong {mpl_text(case.run_spec(ref).label)}")
    axes[1].legend(fontsize=FONT_PT)
    axes[2].plot(f["t"], f["L_in_mm"], color="black")
    axes[2].set_ylabel("$L_{in}$ [mm]")
    axes[2].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(f"{mpl_text(case.spec.title)}: conditioning", fontsize=10)
    fig.tight_layout()
    return save(fig, path)


def scene_axes(ax, points_mm: np.ndarray, margin: float) -> None:
    """Equal, cube-shaped 3-D limits around the points [mm], never below the table, with units."""
    mid = points_mm.mean(axis=0)
    span = (points_mm.max(axis=0) - points_mm.min(axis=0)).max() / 2 + margin
    ax.set_xlim(mid[0] - span, mid[0] + span)
    ax.set_ylim(mid[1] - span, mid[1] + span)
    ax.set_zlim(max(0.0, mid[2] - span), mid[2] + span)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):  # few ticks, small: 3-D tick labels crowd at an angle
        axis.set_major_locator(MaxNLocator(4))
    ax.tick_params(labelsize=FONT_PT)
    ax.set_xlabel("x [mm]", labelpad=2)
    ax.set_ylabel("y [mm]", labelpad=2)
    ax.set_zlabel("z [mm]", labelpad=2)


def _row_at(trace: pd.DataFrame, t: float) -> pd.Series:
    return trace.iloc[int(np.argmin(np.abs(trace["t"].to_numpy() - t)))]


def desired_polygon(scenario: ScenarioConfig, camera: PinholeCamera) -> np.ndarray | None:
    """Image polygon of the target at the desired features (4-DoF), parallel to the image."""
    if scenario.features.set != "4dof":
        return None
    t = scenario.scene.target
    return desired_image_polygon(scenario.features.desired_values(), t.width, t.height, camera.fx)


def snapshot_figure(case: Case, run: str, trace: pd.DataFrame, t: float, path: Path) -> list[Path]:
    """3-D view (links, shaft, trocar, RCM point, target) beside the camera image at time t."""
    sc = case.scenarios[run]
    robot = LaparoscopeRobot(sc.scene)
    camera = PinholeCamera(sc.scene.camera)
    row = _row_at(trace, t)
    q = np.array([row[f"q{i}"] for i in range(1, robot.nq + 1)])
    links = robot.joint_positions(q) * 1e3
    pb = np.array([row[f"pb_{a}"] for a in "xyz"])
    pe = np.array([row[f"pe_{a}"] for a in "xyz"])
    ptro = np.array([row[f"ptro_{a}"] for a in "xyz"])
    prcm = np.array([row[f"prcm_{a}"] for a in "xyz"])
    verts = np.array([[row[f"v{n}_{a}"] for a in "xyz"] for n in range(1, 5)])
    fig = plt.figure(figsize=(9.0, 4.2))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.plot(*links.T, color="0.35", linewidth=3, marker="o", markersize=3, label=f"{mpl_text(sc.scene.robot.model)} links")
    ax.plot(*np.vstack((links[-1], pb)).T, color="0.35", linewidth=2)
    ax.plot(*np.vstack((pb, pe)).T, color="black", linewidth=2, label="shaft")
    ax.scatter(*ptro, color="red", s=40, label="trocar")
    ax.scatter(*prcm, color="blue", s=14, label="RCM point")
    ax.add_collection3d(Poly3DCollection([verts], facecolor="green", edgecolor="darkgreen", alpha=0.8))
    scene_axes(ax, np.vstack((links, pb, pe, verts)), margin=20.0)
    ax.legend(fontsize=FONT_PT, loc="upper left")
    ax.set_title(f"t = {row['t']:.1f} s, d_pivot = {row['d_pivot']:.2f} mm", fontsize=9)
    im = fig.add_subplot(1, 2, 2)
    im.set_xlim(0, camera.width)
    im.set_ylim(camera.height, 0)
    im.set_aspect("equal")
    im.set_facecolor("0.12")
    uv = np.array([[row[f"img{n}_u"], row[f"img{n}_v"]] for n in range(1, 5)])
    if np.all(np.isfinite(uv)):
        im.fill(uv[:, 0], uv[:, 1], color="green", alpha=0.85, label="target")
        im.plot(*uv.mean(axis=0), marker="+", color="yellow", markersize=10, label="centroid")
    des = desired_polygon(sc, camera)
    if des is not None:
        d = np.vstack((des, des[:1]))
        im.plot(d[:, 0], d[:, 1], color="white", linestyle="--", linewidth=1, label="desired")
    from rcmbench.registry import FEATURE_SETS

    if tuple(FEATURE_SETS[sc.features.set].names[:2]) == ("u_c", "v_c"):  # the desired centroid at t [px]
        im.plot(row["sd1"], row["sd2"], marker="x", color="white", markersize=6, linestyle="none",
                label="desired centroid")
    im.set_xlabel("u [px]")
    im.set_ylabel("v [px]")
    im.legend(fontsize=FONT_PT, loc="lower right")
    im.set_title(f"camera image ({'visible' if row['visible'] else 'target out of view'})", fontsize=9)
    fig.suptitle(f"{mpl_text(case.spec.title)}: {mpl_text(case.run_spec(run).label)}", fontsize=10)
    fig.tight_layout()
    return save(fig, path)
