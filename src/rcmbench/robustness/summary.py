"""What a robustness design says: per claim, the fraction of set-ups where it holds (with a 95 %
Wilson interval), which parameters decide it, and how.

The sensitivity of a claim to a parameter is its first-order index estimated from the design
itself (the correlation ratio): the variance over bins of the parameter (equal-count bins, 8 when
there are 160 samples or more, at least 20 samples per bin otherwise, never fewer than 2) of the pass rate within the bin, over the variance of pass/fail,
S_i = Var(E[Y | X_i]) / Var(Y), between 0 (nothing) and 1 (the parameter alone decides). With B
bins and n samples it reads about (B - 1) / n too high when nothing matters.
Partial dependence: the pass rate per bin of the claim's two most decisive parameters.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from rcmbench.report.claims import CLAIM_IDS  # noqa: E402
from rcmbench.report.figures import save  # noqa: E402
from rcmbench.robustness.space import PARAMETERS  # noqa: E402

BINS = 8
PER_BIN = 20  # samples per bin, at least (while there are fewer than BINS * PER_BIN)


def _bins(x: pd.Series) -> pd.Series:
    return pd.qcut(x.rank(method="first"), max(2, min(BINS, len(x) // PER_BIN)), labels=False)
Z95 = 1.959963984540054


def samples_table(records: list[dict]) -> pd.DataFrame:
    """One row per sample: id, status, parameters, calibration residuals, each claim's pass (NaN where
    not scored), measured text and margin (:mod:`rcmbench.report.claims`)."""
    rows = []
    for r in records:
        row = {"sample": r["run_id"], "status": r["status"], "error": r.get("error"), "wall_s": r.get("wall_s")}
        row.update({f"{k} [{PARAMETERS.get(k, '-')}]": v for k, v in r["point"].items()})
        row.update({f"residual {k}": v for k, v in (r.get("residuals") or {}).items()})
        for cid in CLAIM_IDS:
            c = (r.get("claims") or {}).get(cid)
            row[f"{cid} pass"] = np.nan if c is None else float(c["pass"])
            row[f"{cid} measured"] = None if c is None else c["measured"]
            row[f"{cid} margin"] = np.nan if c is None else float(c.get("margin", np.nan))
        rows.append(row)
    return pd.DataFrame(rows).sort_values("sample").reset_index(drop=True)


def wilson(k: int, n: int) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion k / n."""
    if n == 0:
        return (np.nan, np.nan)
    p = k / n
    den = 1 + Z95**2 / n
    mid = (p + Z95**2 / (2 * n)) / den
    half = Z95 * np.sqrt(p * (1 - p) / n + Z95**2 / (4 * n * n)) / den
    return (max(0.0, min(p, mid - half)), min(1.0, max(p, mid + half)))  # round-off must not put p outside


def parameter_columns(df: pd.DataFrame) -> list[str]:
    return [c for c in df.columns if any(c == f"{k} [{u}]" for k, u in PARAMETERS.items())]


def first_order(x: pd.Series, y: pd.Series) -> float:
    """S = Var(E[y | bin of x]) / Var(y) over the samples where y is defined."""
    ok = y.notna()
    x, y = x[ok], y[ok].astype(float)
    if len(y) < 2 or y.var(ddof=0) == 0.0:
        return 0.0
    means = y.groupby(_bins(x)).transform("mean")
    return float(means.var(ddof=0) / y.var(ddof=0))


def claims_table(df: pd.DataFrame) -> pd.DataFrame:
    """Per claim: holds fraction, its 95 % interval, the samples it was scored on, the two parameters
    with the largest first-order index."""
    params = parameter_columns(df)
    rows = []
    for cid in CLAIM_IDS:
        y = df[f"{cid} pass"]
        n, k = int(y.notna().sum()), int((y == 1.0).sum())
        if n == 0:
            continue
        lo, hi = wilson(k, n)
        s = {p: first_order(df[p], y) for p in params}
        top = sorted(s, key=s.get, reverse=True)[:2]
        rows.append({"claim": cid, "holds_fraction": k / n, "ci95_low": lo, "ci95_high": hi, "samples": n,
                     "decisive_parameters": "; ".join(f"{p} (S = {s[p]:.2f})" for p in top),
                     **{f"S {p}": s[p] for p in params}})
    return pd.DataFrame(rows)


def status_counts(df: pd.DataFrame) -> dict[str, int]:
    return {k: int(v) for k, v in df["status"].value_counts().sort_index().items()}


def figures(df: pd.DataFrame, claims: pd.DataFrame, out: Path) -> list[Path]:
    """Hold fractions with their intervals; the first-order indices (claims x parameters); the pass
    rate along the two most decisive parameters of each claim."""
    if claims.empty:
        return []
    paths = []
    fig, ax = plt.subplots(figsize=(7.0, 3.2))
    x = np.arange(len(claims))
    f = claims["holds_fraction"].to_numpy()
    ax.bar(x, f, color="#4c72b0")
    ax.errorbar(x, f, yerr=[f - claims["ci95_low"], claims["ci95_high"] - f], fmt="none", color="black", capsize=3)
    ax.set_xticks(x, claims["claim"], rotation=45, ha="right", fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("holds in this fraction of set-ups [-]")
    ax.set_title(f"Claims over {int(claims['samples'].max())} scored set-ups (95 % Wilson intervals)", fontsize=10)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    paths += save(fig, out / "claims_hold_fraction")
    params = parameter_columns(df)
    S = claims[[f"S {p}" for p in params]].to_numpy()
    fig, ax = plt.subplots(figsize=(1.0 + 0.55 * len(params), 0.35 * len(claims) + 1.8))
    im = ax.imshow(S, cmap="viridis", vmin=0.0, vmax=1.0, aspect="auto")
    ax.set_xticks(range(len(params)), params, rotation=45, ha="right", fontsize=7)
    ax.set_yticks(range(len(claims)), claims["claim"], fontsize=7)
    fig.colorbar(im, ax=ax, label="first-order index S (0: no effect, 1: decides alone)")
    ax.set_title("Which unstated parameter decides each claim", fontsize=10)
    fig.tight_layout()
    paths += save(fig, out / "claims_sensitivity")
    fig, axes = plt.subplots(len(claims), 2, figsize=(7.0, 1.6 * len(claims) + 0.6), squeeze=False)
    for row, (_, c) in zip(axes, claims.iterrows()):
        y = df[f"{c['claim']} pass"]
        for ax, p in zip(row, sorted(params, key=lambda q: c[f"S {q}"], reverse=True)[:2]):
            ok = y.notna()
            xs, ys = df.loc[ok, p], y[ok]
            g = pd.DataFrame({"x": xs, "y": ys, "b": _bins(xs)}).groupby("b")
            ax.plot(g["x"].mean(), g["y"].mean(), marker="o", color="#4c72b0")
            ax.set_ylim(-0.05, 1.05)
            ax.set_xlabel(p, fontsize=7)
            ax.set_ylabel(f"{c['claim']} holds [-]", fontsize=7)
            ax.tick_params(labelsize=6)
            ax.grid(alpha=0.3)
    fig.suptitle("Pass rate along each claim's two most decisive parameters (binned)", fontsize=10)
    fig.tight_layout()
    paths += save(fig, out / "claims_partial_dependence")
    return paths
