"""Summaries of a sweep: statistics per grid point, plots against perturbation size, matrix heatmaps."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from rcmbench.markup import mpl_text  # noqa: E402
from rcmbench.outputs import write_file, write_with  # noqa: E402
from rcmbench.report.figures import FONT_PT, save  # noqa: E402

# metric -> (label with unit, lower is better)
KEY_METRICS = {
    "peak_d_pivot_mm": "peak d_pivot [mm]",
    "final_d_pivot_mm": "final d_pivot [mm]",
    "peak_norm_ercm_mm": "peak |e| [mm]",
    "final_abs_feature_error_u_px": "final |e_u| [px]",
    "final_abs_feature_error_v_px": "final |e_v| [px]",
    "median_step_us": "median control step [us]",
}


GRID_LABELS = {
    "image_noise_px": "image noise std [px]",
    "depth_bias": "depth bias [factor]",
    "trocar_error_mm": "trocar registration error [mm]",
    "focal_error_pct": "focal-length error [%]",
    "latency_steps": "feature latency [steps]",
    "velocity_limit_scale": "velocity-limit scale [factor]",
    "dt": "control period dt [s]",
}


def failed(df: pd.DataFrame) -> pd.Series:
    return df["status"] != "completed"


def summarize(df: pd.DataFrame) -> pd.DataFrame:
    """Per (motion, pair, grid point): median, IQR, worst of each key metric, and the failure rate."""
    grid_cols = [c for c in df.columns if c.startswith("grid_")]
    keys = ["motion", "pair"] + grid_cols
    rows = []
    for key, g in df.groupby(keys, dropna=False, sort=True):
        row = dict(zip(keys, key if isinstance(key, tuple) else (key,)))
        row["runs"] = len(g)
        row["failure_rate"] = float(failed(g).mean())
        for m in KEY_METRICS:
            if m not in g:
                continue
            v = pd.to_numeric(g[m], errors="coerce").dropna()
            if v.empty:
                continue
            q1, q3 = np.percentile(v, [25, 75])
            row[f"{m}_median"] = float(v.median())
            row[f"{m}_q1"], row[f"{m}_q3"] = float(q1), float(q3)
            row[f"{m}_iqr"] = float(q3 - q1)
            row[f"{m}_worst"] = float(v.max())
        rows.append(row)
    return pd.DataFrame(rows)


def write_tables(df: pd.DataFrame, out: Path, stem: str) -> list[Path]:
    """Parquet + CSV + Markdown of one table."""
    paths = [out / f"{stem}.parquet", out / f"{stem}.csv", out / f"{stem}.md"]
    write_with(paths[0], lambda p: df.to_parquet(p, index=False))  # each file atomically
    write_file(paths[1], df.to_csv(index=False))
    write_file(paths[2], _markdown(df))
    return paths


def _markdown(df: pd.DataFrame) -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join(" --- " for _ in cols) + "|"]
    for _, r in df.iterrows():
        lines.append("| " + " | ".join(_cell(r[c]) for c in cols) + " |")
    return "\n".join(lines) + "\n"


def _cell(v) -> str:
    if isinstance(v, float):
        return "" if np.isnan(v) else f"{v:.4g}"
    return str(v).replace("|", "\\|")


def sweep_plots(summary: pd.DataFrame, out: Path) -> list[Path]:
    """Each key metric against each grid key: median with an IQR band, one line per pair, per motion."""
    grid_cols = [c for c in summary.columns if c.startswith("grid_")]
    paths = []
    for gcol in grid_cols:
        for m, label in KEY_METRICS.items():
            if f"{m}_median" not in summary:
                continue
            motions = sorted(summary["motion"].unique())
            fig, axes = plt.subplots(1, len(motions), figsize=(4.6 * len(motions), 3.4), squeeze=False)
            for ax, motion in zip(axes[0], motions):
                sub = summary[summary["motion"] == motion]
                for pair, g in sub.groupby("pair"):
                    others = [c for c in grid_cols if c != gcol]
                    if others:  # other grid keys at their first value
                        for c in others:
                            g = g[g[c] == g[c].min()]
                    g = g.sort_values(gcol)
                    x = g[gcol].to_numpy()
                    ax.plot(x, g[f"{m}_median"].to_numpy(), marker="o", label=mpl_text(pair))
                    ax.fill_between(x, g[f"{m}_q1"].to_numpy(), g[f"{m}_q3"].to_numpy(), alpha=0.2)
                key = gcol[len("grid_"):]
                ax.set_xlabel(mpl_text(GRID_LABELS.get(key, key)))
                ax.set_ylabel(label)
                ax.set_title(mpl_text(motion), fontsize=9)
                ax.grid(alpha=0.3)
            axes[0, -1].legend(fontsize=FONT_PT)
            key = gcol[len("grid_"):]
            fig.suptitle(f"{label} vs {mpl_text(GRID_LABELS.get(key, key))} (median, band = IQR)", fontsize=10)
            fig.tight_layout()
            paths += save(fig, out / f"{m}__{gcol[len('grid_'):]}")
    return paths


HEATMAPS = {  # metric -> (colour-bar label, units in words, colour map)
    "peak_d_pivot_mm": ("peak pivot distance d_pivot (millimetres, log scale)", "viridis"),
    "final_feature_error": ("final feature error (multiples of the convergence band; 1 = at the band)", "magma"),
    "failed": ("failed (1) or completed (0)", "Reds"),
    "median_step_us": ("median control step (microseconds)", "cividis"),
}


def heatmap_norm(metric: str, values: np.ndarray):
    """One colour scale for a metric over every panel: log for the pivot distance (which spans
    decades), 0-1 for failed (0 white), linear from 0 otherwise (so a few per cent of spread stays a
    few per cent of colour; the feature error's scale reaches at least 1, the band)."""
    from matplotlib.colors import LogNorm, Normalize

    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if metric == "failed":
        return Normalize(0.0, 1.0)
    if metric == "peak_d_pivot_mm":
        pos = v[v > 0]
        lo = max(float(pos.min()) if pos.size else 1e-3, 1e-3)
        return LogNorm(lo, max(float(pos.max()) if pos.size else 1.0, lo * 10))
    if not v.size:
        return Normalize(0.0, 1.0)
    hi = float(v.max())
    if metric == "final_feature_error":
        hi = max(hi, 1.0)
    return Normalize(0.0, hi if hi > 0 else 1.0)


def feature_error_score(df: pd.DataFrame) -> pd.Series:
    """Largest final feature error in units of the moving-target band (2 px, 2 px, 1 mm, 3 deg)."""
    parts = []
    for col, band in (("final_abs_feature_error_u_px", 2.0), ("final_abs_feature_error_v_px", 2.0),
                      ("final_abs_feature_error_s3_mm", 1.0), ("final_abs_feature_error_alpha_deg", 3.0)):
        if col in df:
            parts.append(pd.to_numeric(df[col], errors="coerce") / band)
    if not parts:  # no run produced features (every one raised): no score
        return pd.Series(np.nan, index=df.index)
    return pd.concat(parts, axis=1).max(axis=1)


def _short(v: float) -> str:
    return f"{v:.0f}" if abs(v) >= 10 else f"{v:.2g}"


LABEL_PT = FONT_PT  # cell label font size [pt]


def _labels_fit(ax, M: np.ndarray) -> bool:
    """Whether every cell of the panel is wide and tall enough for its value at LABEL_PT
    (a character is about 0.6 em wide, a line 1.2 em tall)."""
    box = ax.get_window_extent()
    dpi = ax.figure.dpi
    cell_w = box.width * 72.0 / dpi / M.shape[1]
    cell_h = box.height * 72.0 / dpi / M.shape[0]
    widest = max((len(_short(v)) for v in M[np.isfinite(M)]), default=0)
    return cell_w >= 0.6 * LABEL_PT * widest + 2.0 and cell_h >= 1.2 * LABEL_PT


def matrix_heatmaps(df: pd.DataFrame, out: Path, motions: list[str] | None = None) -> list[Path]:
    """Rows = RCM variants, columns = controllers, one panel per motion, one figure per metric."""
    df = df.copy()
    df["rcm_variant"] = df["pair"].str.rsplit(" / ", n=1).str[0]
    df["controller"] = df["pair"].str.rsplit(" / ", n=1).str[1]
    df["failed"] = failed(df).astype(float)
    df["final_feature_error"] = feature_error_score(df)
    rows = list(dict.fromkeys(df["rcm_variant"]))
    cols = list(dict.fromkeys(df["controller"]))
    motions = [m for m in (motions or dict.fromkeys(df["motion"])) if m in set(df["motion"])]
    paths = []
    for metric, (label, cmap) in HEATMAPS.items():
        if metric not in df:
            continue
        norm = heatmap_norm(metric, df.loc[df["motion"].isin(motions), metric].to_numpy(dtype=float))
        fig, axes = plt.subplots(1, len(motions), figsize=(3.2 * len(motions) + 1.5, 0.38 * len(rows) + 1.8), squeeze=False)
        im, panels = None, []
        for ax, motion in zip(axes[0], motions):
            sub = df[df["motion"] == motion]
            M = np.full((len(rows), len(cols)), np.nan)
            for _, r in sub.iterrows():
                M[rows.index(r["rcm_variant"]), cols.index(r["controller"])] = r[metric]
            shown = np.where(M > 0, M, np.nan) if metric == "peak_d_pivot_mm" else M
            im = ax.imshow(shown, cmap=cmap, norm=norm, aspect="auto")
            panels.append((ax, M))
            ax.set_xticks(range(len(cols)), [mpl_text(c.upper()) for c in cols], fontsize=FONT_PT, rotation=45, ha="right")
            ax.set_yticks(range(len(rows)), [mpl_text(r) for r in rows] if ax is axes[0, 0] else [""] * len(rows), fontsize=FONT_PT)
            ax.set_title(mpl_text(motion), fontsize=9)
        title = fig.suptitle(f"Which model with which controller: {label}", fontsize=10)
        fig.tight_layout(rect=(0, 0, 0.9, 1))
        labelled = all(_labels_fit(ax, M) for ax, M in panels)
        for ax, M in panels if labelled else ():
            for i, j in zip(*np.nonzero(np.isfinite(M))):
                light = norm(M[i, j]) > 0.6 if metric != "failed" else M[i, j] < 0.5
                ax.text(j, i, _short(M[i, j]), ha="center", va="center", fontsize=LABEL_PT,
                        color="black" if light else "white")
        if not labelled:
            title.set_text(title.get_text() + "\n(cells too small to label: the values are in summary.csv)")
        fig.colorbar(im, ax=list(axes[0]), fraction=0.03, pad=0.02, label=label)  # one scale for every panel
        paths += save(fig, out / f"heatmap_{metric}")
    return paths
