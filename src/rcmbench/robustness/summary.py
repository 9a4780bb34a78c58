"""What a robustness design says: per claim, the fraction of set-ups where it holds (with a 95 %
Wilson interval), which parameters decide it, and how.

The sensitivity of a claim to a parameter is its first-order index estimated from the design
itself (the correlation ratio): the variance over bins of the parameter (equal-count bins, 8 when
there are 160 samples or more, at least 20 samples per bin otherwise, never fewer than 2) of the
pass rate within the bin, over the variance of pass/fail, S_i = Var(E[Y | X_i]) / Var(Y), between
0 (nothing) and 1 (the parameter alone decides). With B bins and n samples, n S_i is Pearson's
chi-square statistic of the B x 2 table (bin x pass/fail), chi2(B - 1) when the parameter does
nothing: S_i reads about (B - 1) / n too high then, and below chi2_0.95(B - 1) / n 95 % of the time.

A parameter is *decisive* (:data:`DECISIVE_RULE`) when the claim was scored on at least
:data:`MIN_SCORED` samples, both held and failed, and the lower end of the parameter's 95 %
bootstrap interval of S_i (:data:`BOOT` resamples of the scored samples) exceeds
chi2_0.95(B - 1) / n, what a parameter without effect reaches; at most two are named, largest S_i
first. Below :data:`MIN_SCORED` the design is too small and none is named.
Partial dependence: the pass rate per bin of the claim's two parameters with the largest S_i.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from scipy.stats import chi2  # noqa: E402

from rcmbench.markup import mpl_text  # noqa: E402
from rcmbench.report.claims import CLAIM_IDS  # noqa: E402
from rcmbench.report.figures import FONT_PT, save  # noqa: E402
from rcmbench.robustness.space import PARAMETERS  # noqa: E402

BINS = 8
PER_BIN = 20  # samples per bin, at least (while there are fewer than BINS * PER_BIN)
MIN_SCORED = 2 * PER_BIN  # scored samples a claim needs before any parameter can be decisive (two full bins)
BOOT = 400  # bootstrap resamples of each claim's S_i
DECISIVE_RULE = (f"a parameter is decisive when the claim was scored on at least {MIN_SCORED} samples, held in some "
                 "and failed in others, and the lower end of the 95 % bootstrap interval of its first-order index S "
                 "(percentiles, shifted back by the bootstrap's bias) "
                 "exceeds chi2_0.95(B - 1) / n, what a parameter without effect reaches (B bins, n samples); at most "
                 "two are named, largest S first")


def _bins(x: pd.Series) -> pd.Series:
    """Equal-count bins of ``x`` (by rank): B = clip(n // PER_BIN, 2, BINS) of them; one bin for n < 2
    (a design with a single scored sample: qcut has no two edges to cut between)."""
    if len(x) < 2:
        return pd.Series(np.zeros(len(x), dtype=int), index=x.index)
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


def _index(codes: np.ndarray, y: np.ndarray) -> np.ndarray:
    """S of pass/fail ``y`` [rows x n] binned by ``codes`` [rows x n] (0 .. B - 1), one per row:
    sum_b n_b (mean_b - mean)^2 / sum (y - mean)^2, 0 where y does not vary."""
    rows, n = y.shape
    b = int(codes.max()) + 1
    flat = (codes + b * np.arange(rows)[:, None]).ravel()
    cnt = np.bincount(flat, minlength=rows * b).reshape(rows, b)
    tot = np.bincount(flat, weights=y.ravel(), minlength=rows * b).reshape(rows, b)
    mean = y.mean(axis=1, keepdims=True)
    between = (np.where(cnt > 0, tot / np.maximum(cnt, 1) - mean, 0.0) ** 2 * cnt).sum(axis=1)
    total = ((y - mean) ** 2).sum(axis=1)
    return np.divide(between, total, out=np.zeros(rows), where=total > 0)


def first_order(x: pd.Series, y: pd.Series) -> float:
    """S = Var(E[y | bin of x]) / Var(y) over the samples where y is defined."""
    ok = y.notna()
    x, y = x[ok], y[ok].astype(float)
    if len(y) < 2:
        return 0.0
    return float(_index(_bins(x).to_numpy()[None, :], y.to_numpy()[None, :])[0])


@dataclass
class Sensitivity:
    """One claim's first-order indices: per parameter S and its 95 % bootstrap interval, the level a
    parameter without effect stays below (chi2_0.95(B - 1) / n), and the decisive parameters."""
    S: dict[str, float]
    low: dict[str, float]
    high: dict[str, float]
    null95: float
    decisive: list[str]
    verdict: str  # why none is decisive, or "" when some are


def sensitivity(df: pd.DataFrame, y: pd.Series, params: list[str], seed: int = 0) -> Sensitivity:
    """:data:`DECISIVE_RULE` applied to claim ``y`` (1 pass, 0 fail, NaN not scored) over ``params``."""
    ok = y.notna().to_numpy()
    yv = y[ok].to_numpy(dtype=float)
    n = len(yv)
    b = max(2, min(BINS, n // PER_BIN))
    null95 = float(chi2.ppf(0.95, b - 1) / n) if n else float("nan")
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n, size=(BOOT, n)) if n else np.zeros((BOOT, 0), dtype=int)
    S, low, high = {}, {}, {}
    for p in params:
        codes = _bins(df.loc[ok, p]).to_numpy() if n >= 2 else np.zeros(n, dtype=int)
        S[p] = float(_index(codes[None, :], yv[None, :])[0]) if n >= 2 else 0.0
        boot = _index(codes[idx], yv[idx]) if n >= 2 else np.zeros(BOOT)
        # the binned S is biased upwards (about (B - 1) / n without effect) and a resample more so: the
        # percentile interval is shifted back by the bootstrap's own bias, so it brackets S
        shift = float(boot.mean()) - S[p]
        low[p], high[p] = (max(0.0, float(v) - shift) for v in np.percentile(boot, [2.5, 97.5]))
    if n < MIN_SCORED:
        verdict = too_small(n)
    elif yv.min() == yv.max():
        verdict = f"none: the claim {'held' if yv[0] == 1.0 else 'failed'} in every scored sample"
    else:
        verdict = ""
    decisive = [] if verdict else sorted((p for p in params if low[p] > null95), key=S.get, reverse=True)[:2]
    if not verdict and not decisive:
        verdict = f"none: every S's 95 % interval starts below {null95:.3f}, what a parameter without effect reaches"
    return Sensitivity(S, low, high, null95, decisive, verdict)


def decisive_text(s: Sensitivity) -> str:
    """The decisive parameters with S and its interval, or why there is none."""
    return s.verdict or "; ".join(f"{p} (S = {s.S[p]:.2f}, 95 % {s.low[p]:.2f}-{s.high[p]:.2f})" for p in s.decisive)


def claims_table(df: pd.DataFrame) -> pd.DataFrame:
    """Per claim: holds fraction, its 95 % interval, the samples it was scored on, its decisive
    parameters (:data:`DECISIVE_RULE`) and every parameter's S with its 95 % bootstrap interval."""
    params = parameter_columns(df)
    rows = []
    for cid in CLAIM_IDS:
        y = df[f"{cid} pass"]
        n, k = int(y.notna().sum()), int((y == 1.0).sum())
        if n == 0:
            continue
        lo, hi = wilson(k, n)
        s = sensitivity(df, y, params)
        rows.append({"claim": cid, "holds_fraction": k / n, "ci95_low": lo, "ci95_high": hi, "samples": n,
                     "decisive_parameters": decisive_text(s), "decisive": ";".join(s.decisive),
                     "S_no_effect_95": s.null95,
                     **{f"S {p}": s.S[p] for p in params},
                     **{f"S {p} ci95_low": s.low[p] for p in params},
                     **{f"S {p} ci95_high": s.high[p] for p in params}})
    return pd.DataFrame(rows)


def too_small(n: int) -> str:
    """What the table says in place of the decisive parameters of a claim scored on n < MIN_SCORED samples."""
    return f"none: design too small ({n} scored samples, at least {MIN_SCORED} needed)"


CLAIMS_HEADER = ["claim", "holds [%]", "95 % interval [%]", "samples", "decisive parameters"]


def claims_rows(claims: pd.DataFrame) -> list[list[str]]:
    """The rows of :data:`CLAIMS_HEADER` (the CLI's table and the report's): a claim scored on fewer
    than :data:`MIN_SCORED` samples names no decisive parameter, whatever an older table says."""
    return [[r.claim, f"{100 * r.holds_fraction:.1f}", f"{100 * r.ci95_low:.1f}-{100 * r.ci95_high:.1f}", str(r.samples),
             r.decisive_parameters if r.samples >= MIN_SCORED else too_small(int(r.samples))]
            for r in claims.itertuples()]


def too_small_note(claims: pd.DataFrame) -> str:
    """A sentence when some claim has fewer than :data:`MIN_SCORED` scored samples, else ""."""
    if claims.empty or int(claims["samples"].min()) >= MIN_SCORED:
        return ""
    return (f"The design is too small to name decisive parameters: {int(claims['samples'].min())} scored samples, "
            f"at least {MIN_SCORED} needed; the hold fractions' intervals say how little they pin down.")


def status_counts(df: pd.DataFrame) -> dict[str, int]:
    return {k: int(v) for k, v in df["status"].value_counts().sort_index().items()}


def figures(df: pd.DataFrame, claims: pd.DataFrame, out: Path) -> list[Path]:
    """Hold fractions with their intervals; the first-order indices (claims x parameters); the pass
    rate along the two parameters of each claim with the largest S (marked decisive or not). Claim
    and parameter names come from the results folder's tables: drawn as text (:func:`mpl_text`)."""
    if claims.empty:
        return []
    paths = []
    fig, ax = plt.subplots(figsize=(7.0, 3.2))
    x = np.arange(len(claims))
    f = claims["holds_fraction"].to_numpy()
    ax.bar(x, f, color="#4c72b0")
    ax.errorbar(x, f, yerr=[f - claims["ci95_low"], claims["ci95_high"] - f], fmt="none", color="black", capsize=3)
    ax.set_xticks(x, [mpl_text(c) for c in claims["claim"]], rotation=45, ha="right", fontsize=FONT_PT)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("holds in this fraction of set-ups [-]")
    ax.set_title(f"Claims over {int(claims['samples'].max())} scored set-ups (95 % Wilson intervals)", fontsize=10)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    paths += save(fig, out / "claims_hold_fraction")
    params = parameter_columns(df)
    decisive = [_decisive(c) for _, c in claims.iterrows()]
    S = claims[[f"S {p}" for p in params]].to_numpy()
    fig, ax = plt.subplots(figsize=(1.6 + 0.6 * len(params), 0.32 * len(claims) + 2.4))
    im = ax.imshow(S, cmap="viridis", vmin=0.0, vmax=1.0, aspect="auto")
    for i, names in enumerate(decisive):
        for p in names:
            j = params.index(p)
            ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, edgecolor="red", linewidth=2))
    ax.set_xticks(range(len(params)), [mpl_text(p) for p in params], rotation=45, ha="right", fontsize=FONT_PT)
    ax.set_yticks(range(len(claims)), [mpl_text(c) for c in claims["claim"]], fontsize=FONT_PT)
    fig.colorbar(im, ax=ax, label="first-order index S [-]\n(0: no effect, 1: decides alone)")
    small = too_small_note(claims)
    ax.set_title("Which unstated parameter decides each claim\n"
                 + ("design too small: no parameter is decisive" if small else "red box: decisive (S's 95 % interval "
                    "above no effect)"), fontsize=10)
    fig.tight_layout()
    paths += save(fig, out / "claims_sensitivity")
    fig, axes = plt.subplots(len(claims), 2, figsize=(7.0, 1.8 * len(claims) + 0.8), squeeze=False)
    for row, (_, c), names in zip(axes, claims.iterrows(), decisive):
        y = df[f"{c['claim']} pass"]
        for ax, p in zip(row, sorted(params, key=lambda q: c[f"S {q}"], reverse=True)[:2]):
            ok = y.notna()
            xs, ys = df.loc[ok, p], y[ok]
            g = pd.DataFrame({"x": xs, "y": ys, "b": _bins(xs)}).groupby("b")
            ax.plot(g["x"].mean(), g["y"].mean(), marker="o", color="#4c72b0" if p in names else "0.55")
            ax.set_ylim(-0.05, 1.05)
            ax.set_xlabel(f"{mpl_text(p)}: S = {c[f'S {p}']:.2f}, {'decisive' if p in names else 'not decisive'}", fontsize=FONT_PT)
            ax.set_ylabel(f"{mpl_text(c['claim'])} holds [-]", fontsize=FONT_PT)
            ax.tick_params(labelsize=FONT_PT)
            ax.grid(alpha=0.3)
    fig.suptitle("Pass rate along each claim's two parameters of largest S (binned)"
                 + ("\ndesign too small: no parameter is decisive" if too_small_note(claims) else ""), fontsize=10)
    fig.tight_layout()
    paths += save(fig, out / "claims_partial_dependence")
    return paths


def _decisive(claim: pd.Series) -> list[str]:
    """The decisive parameters of a row of :func:`claims_table`."""
    v = claim.get("decisive")
    return [p for p in str(v).split(";") if p] if isinstance(v, str) else []
