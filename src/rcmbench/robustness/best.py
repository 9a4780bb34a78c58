"""`rcmbench best-setup`: the set-up of the declared space that reproduces the most claims with
the widest margins, searched with Optuna's TPE sampler.

Score of a trial (a sample of the space, calibrated and run as in :mod:`rcmbench.robustness.sample`):

    score = n_pass + 0.49 * mean_c clip(margin_c, -1, 1)

``n_pass`` is the number of claims that hold and ``margin_c`` each claim's margin
(:mod:`rcmbench.report.claims`, relative to its threshold), so the count comes first and, between
equal counts, wider margins and nearer misses win. A trial that cannot be calibrated scores -1.

Trials run in batches of ``batch`` on the sweep machinery (a local pool kept between batches, or
Dask); the points of batch b are asked from a TPE sampler seeded by (seed, b) and told the scores
of every trial before the batch, so they depend only on the seed, the batch size and the scores:
a resumed search, a longer one (``--trials`` raised) and one on any number of workers ask the same
trials. The first trials may be the best samples of an ``rcmbench robustness`` folder (warm start).
A trial whose worker died has no score: it runs again within its batch (:data:`RETRIES` times), and
if it is still lost the search stops there rather than ask the next batch without its score (a
resume runs it again and goes on), so the asked trials never depend on a worker's death.
"""

from __future__ import annotations

import hashlib
import json
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from rcmbench.outputs import write_file, write_marker, write_with
from rcmbench.report.claims import CLAIM_IDS
from rcmbench.robustness.pipeline import ALL_CASES, design_name
from rcmbench.robustness.sample import calibrated, run_sample, sample_id, sample_spec
from rcmbench.robustness.space import INTEGER, PARAMETERS, Space, load_space, space_text
from rcmbench.robustness.summary import parameter_columns, samples_table
from rcmbench.sweep.execute import RETRY_STATUSES, done_ids, execute, load_records, open_runner
from rcmbench.sweep.pipeline import enter_folder, prepare_folder, sweep_lock

MARGIN_WEIGHT = 0.49  # below 1/2: a wider mean margin never outweighs one more claim
UNSCORED = -1.0
STARTUP = 16  # TPE's random start-up trials (after any warm start)
RETRIES = 2  # a batch's trials whose worker died run again this many times before the search stops


def score_of(claims: dict) -> float:
    """The search's objective for one scored trial's claims ({id: {"pass", "margin"}})."""
    if not claims:
        return UNSCORED
    n = sum(bool(c["pass"]) for c in claims.values())
    margins = np.clip([float(c.get("margin", 1.0 if c["pass"] else -1.0)) for c in claims.values()], -1.0, 1.0)
    return float(n + MARGIN_WEIGHT * np.mean(np.nan_to_num(margins, nan=-1.0)))


def table_claims(row: pd.Series) -> dict:
    """A samples-table row's scored claims as :func:`score_of` reads them (a margin where the table has one)."""
    def margin(c):
        m = row.get(f"{c} margin", np.nan)
        return {} if pd.isna(m) else {"margin": float(m)}

    return {c: {"pass": bool(row[f"{c} pass"]), **margin(c)} for c in CLAIM_IDS
            if f"{c} pass" in row.index and pd.notna(row[f"{c} pass"])}


def record_score(rec: dict) -> float:
    return score_of(rec.get("claims") or {}) if rec.get("status") == "scored" else UNSCORED


def _distributions(space):
    from optuna.distributions import FloatDistribution, IntDistribution

    return {k: IntDistribution(int(lo), int(hi)) if k in INTEGER else FloatDistribution(lo, hi)
            for k, (lo, hi) in space.parameters.items()}


def _point(space, params: dict) -> dict:
    return {k: int(params[k]) if k in INTEGER else float(params[k]) for k in space.parameters}


def ask_batch(space, seed: int, b: int, history: list[dict], batch: int) -> list[dict]:
    """The ``batch`` points of batch ``b``, from a TPE sampler told every record of ``history``."""
    import optuna
    from optuna.trial import create_trial

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    dists = _distributions(space)
    state = int(np.random.SeedSequence([seed, b]).generate_state(1)[0])
    with warnings.catch_warnings():  # multivariate TPE and the constant liar are marked experimental
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        sampler = optuna.samplers.TPESampler(seed=state, multivariate=True, constant_liar=True,
                                             n_startup_trials=STARTUP)
        study = optuna.create_study(direction="maximize", sampler=sampler)
        for rec in history:
            study.add_trial(create_trial(params={k: rec["point"][k] for k in dists}, distributions=dists,
                                         value=record_score(rec)))
        return [_point(space, study.ask(dists).params) for _ in range(batch)]


def start_points(folder: Path | None, space, n: int) -> list[dict]:
    """The ``n`` best scored samples of an ``rcmbench robustness`` folder by the search's score (a table
    without margins ranks by claims passed so), inside ``space``; none without a folder."""
    if folder is None or n <= 0 or not (Path(folder) / "samples.parquet").is_file():
        return []
    df = pd.read_parquet(Path(folder) / "samples.parquet")
    df = df[df["status"] == "scored"].copy()
    df["_score"] = [score_of(table_claims(row)) for _, row in df.iterrows()]
    cols = {k: f"{k} [{PARAMETERS[k]}]" for k in space.parameters}
    if not set(cols.values()) <= set(df.columns):
        return []
    inside = np.all([df[c].between(*space.parameters[k]) for k, c in cols.items()], axis=0)
    top = df[inside].sort_values(["_score", "sample"], ascending=[False, True]).head(n)
    return [_point(space, {k: row[c] for k, c in cols.items()}) for _, row in top.iterrows()]


def trials_done(out: Path, trials: int) -> int:
    """How many of the first ``trials`` trials ``out`` holds already."""
    wanted = {sample_id(i) for i in range(trials)}
    return len(wanted & set(done_ids(Path(out)))) if Path(out).is_dir() else 0


def _digest(meta: dict) -> str:
    return hashlib.sha256(json.dumps(meta, sort_keys=True).encode()).hexdigest()[:16]


def run_search(out: Path, trials: int = 200, seed: int = 0, batch: int = 8, space_path=None, robot: str = "ur5",
               cases=ALL_CASES, start_from: Path | None = None, n_start: int = 16, workers: int | None = None,
               scheduler=None, progress=None, restart: bool = False, command: str = "", run_fn=run_sample) -> dict:
    """Run (or resume, or extend) the search into ``out``; write its tables, best set-up and figure.

    Writes ``runs/<trial>/run.json``, ``trials.parquet`` (the robustness sample table plus score and
    claims passed), ``best.json``, ``best_scene.toml`` (the best trial's calibrated scene),
    ``conflicts.csv`` and ``figures/search_progress.png``."""
    out = Path(out)
    space = load_space(space_path)
    name = design_name(space, robot)
    starts = start_points(start_from, space, n_start)
    ident = {"search": "tpe", "seed": seed, "batch": batch, "robot": robot, "cases": list(cases), "design": name,
             "space": space.model_dump(mode="json"), "start": starts}
    digest = _digest(ident)
    prepare_folder(out, [], restart, digest)
    with sweep_lock(out):
        enter_folder(out, [], restart, digest)
        write_file(out / "sweep.json", json.dumps({"hash": digest, "runs": trials, "best_setup": {
            **{k: v for k, v in ident.items() if k != "space"}, "trials": trials, "space": str(space_path or "paper_space (bundled)"),
            "space_ranges": space_text(space),
            "start_from": str(start_from) if starts else None, "command": command}}, indent=2) + "\n")
        write_marker(out, "best-setup")
        counts = {"total": trials, "skipped": 0, "finished": 0}
        lost: list[str] = []
        with open_runner(workers, scheduler) as runner:
            for b in range((trials + batch - 1) // batch):
                first = b * batch
                done = {r["run_id"]: r for r in load_records(out)}
                history = [done[sample_id(i)] for i in range(first) if sample_id(i) in done]
                queued = starts[first:first + batch]
                points = queued + (ask_batch(space, seed, b, history, batch - len(queued)) if len(queued) < batch else [])
                specs = [sample_spec(first + j, p, seed, name, tuple(cases)) for j, p in enumerate(points)
                         if first + j < trials]
                lost = run_batch(specs, out, runner, run_fn, counts, progress)
                if lost:  # the next batch would be asked without these trials' scores
                    break
        design = start_from if start_from is not None and (Path(start_from) / "samples.parquet").is_file() else None
        return summarize(out, trials, name, ident, command, counts, design, lost)


def run_batch(specs, out: Path, runner, run_fn, counts: dict, progress=None) -> list[str]:
    """Run a batch's trials, those whose worker died again (up to :data:`RETRIES` times); adds the
    trials skipped and run to ``counts`` (a trial run again counts once) and returns the ids still
    without a result. ``progress`` sees each trial once: its result, or its last loss."""
    for attempt in range(1 + RETRIES):
        died: set[str] = set()  # the trials of this attempt whose worker died (the others are done)

        def take(rec: dict, last=attempt == RETRIES, died=died) -> None:
            if rec["status"] in RETRY_STATUSES:
                died.add(rec["run_id"])
            if progress and (last or rec["status"] not in RETRY_STATUSES):
                progress(rec)

        c = execute(specs, out, progress=take, run_fn=run_fn, runner=runner)
        if attempt == 0:
            counts["skipped"] += c["skipped"]
            counts["finished"] += c["finished"]
        if not died:
            break
    return sorted(died)


def summarize(out: Path, trials: int, name: str, ident: dict, command: str, counts: dict, design: Path | None,
              lost=()) -> dict:
    """The tables, best set-up, conflicts (over the trials and the robustness ``design``'s samples) and figure;
    ``lost``: the trials the search stopped at (their workers kept dying)."""
    records = load_records(out, [sample_id(i) for i in range(trials)])
    df = samples_table(records)
    scores = {r["run_id"]: record_score(r) for r in records}
    df.insert(2, "score", df["sample"].map(scores))
    df.insert(3, "claims passed", df[[f"{c} pass" for c in CLAIM_IDS]].sum(axis=1, min_count=1))
    write_with(out / "trials.parquet", lambda p: df.to_parquet(p, index=False))
    best = min(records, key=lambda r: (-record_score(r), r["run_id"]), default=None)  # ties: the earliest
    info = {"command": command, "trials": trials, "seed": ident["seed"], "batch": ident["batch"], "robot": ident["robot"],
            "cases": ident["cases"],
            "complete": len(records) == trials and not any(r["status"] in RETRY_STATUSES for r in records),
            "statuses": {k: int(v) for k, v in df["status"].value_counts().sort_index().items()},
            "stopped_at": list(lost),
            # the space the trials (and so the best set-up and the conflicts) were drawn from, with its ranges
            "space_ranges": space_text(Space.model_validate(ident["space"]))}
    if best is not None and best["status"] == "scored":
        info["best"] = {"trial": best["run_id"], "score": record_score(best), "parameters": best["point"],
                        "claims_passed": sum(bool(c["pass"]) for c in best["claims"].values()),
                        "claims": best["claims"], "failing": [k for k, c in best["claims"].items() if not c["pass"]]}
        _, scene, overrides, _ = calibrated(name, best["point"])
        info["best"]["overrides"] = overrides
        write_file(out / "best_scene.toml", _scene_text(scene, info, overrides))
    both = df if design is None else pd.concat([df, pd.read_parquet(Path(design) / "samples.parquet")], ignore_index=True)
    info["conflicts"] = conflicts(both, info.get("best", {}).get("failing", [])).assign(
        space=info["space_ranges"]).to_dict("records")
    info["conflicts_over"] = int((both["status"] == "scored").sum())
    write_file(out / "conflicts.csv", pd.DataFrame(info["conflicts"], columns=CONFLICT_COLUMNS).to_csv(index=False))
    write_file(out / "best.json", json.dumps(info, indent=2, default=float) + "\n")
    info["figures"] = progress_figure(df, out / "figures")
    info["table"] = df
    info["counts"] = counts
    return info


def _scene_text(scene, info: dict, overrides: dict) -> str:
    from rcmbench.calibrate import scene_toml

    b = info["best"]
    lines = [f"The best set-up of `{info['command'] or 'rcmbench best-setup'}` (trial {b['trial']}: {b['claims_passed']} "
             f"claims, score {b['score']:.3f}); calibrated as `rcmbench calibrate` does.",
             "Parameters: " + ", ".join(f"{k} = {v:g}" for k, v in b["parameters"].items()),
             "Its scenarios also set: " + (json.dumps(overrides) if overrides else "nothing")]
    return scene_toml(scene, "\n".join(lines))


CONFLICT_COLUMNS = ["claim", "other", "claim_holds", "other_holds", "both_hold", "together_fraction", "parameter",
                    "claim_mean", "other_mean", "separation_d", "space"]  # space: the ranges the trials were drawn from


def conflicts(df: pd.DataFrame, failing: list[str]) -> pd.DataFrame:
    """For each claim the best set-up fails, the three claims it holds with least often over the scored
    samples of ``df``, and the parameter that separates them most: the standardised difference of the
    parameter's mean where each holds, d = (mean_a - mean_b) / std."""
    scored = df[df["status"] == "scored"]
    params = parameter_columns(scored)
    rows = []
    for a in failing:
        ya = scored[f"{a} pass"] == 1.0
        for b in CLAIM_IDS:
            if b == a or f"{b} pass" not in scored:
                continue
            yb = scored[f"{b} pass"] == 1.0
            na, nb, both = int(ya.sum()), int(yb.sum()), int((ya & yb).sum())
            if min(na, nb) == 0:
                continue
            d = {p: (scored.loc[ya, p].mean() - scored.loc[yb, p].mean()) / (scored[p].std() or 1.0) for p in params}
            p = max(d, key=lambda k: abs(d[k]))
            rows.append({"claim": a, "other": b, "claim_holds": na, "other_holds": nb, "both_hold": both,
                         "together_fraction": both / min(na, nb), "parameter": p, "claim_mean": scored.loc[ya, p].mean(),
                         "other_mean": scored.loc[yb, p].mean(), "separation_d": d[p]})
    res = pd.DataFrame(rows, columns=CONFLICT_COLUMNS[:-1])
    return res.sort_values(["claim", "together_fraction", "other"]).groupby("claim").head(3).reset_index(drop=True)


def progress_figure(df: pd.DataFrame, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rcmbench.report.figures import save

    fig, ax = plt.subplots(figsize=(7.0, 3.0))
    x = np.arange(len(df))
    ax.plot(x, df["score"], ".", color="#999999", ms=3, label="trial")
    ax.plot(x, df["score"].cummax(), color="#c44e52", label="best so far")
    ax.set_xlabel("trial [-]")
    ax.set_ylabel("claims passed + 0.49 x mean margin [-]")
    ax.set_title("Best set-up search (TPE): score per trial", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save(fig, out / "search_progress")


__all__ = ["ask_batch", "conflicts", "record_score", "run_search", "score_of", "start_points"]
