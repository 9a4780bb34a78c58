"""The ``rcmbench`` command line: run, list, reproduce.

Exit codes: 0 success, 1 a run did not complete (``run`` only), 2 invalid input.
"""

from __future__ import annotations

import time
from pathlib import Path

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from rcmbench.config import ConfigError, bundled_dir, bundled_names, load_scenario

app = typer.Typer(add_completion=False, no_args_is_help=True, help="Benchmark for RCM-constrained visual servoing.")
console = Console()
if not console.is_terminal:  # logs and CI: wide enough for the summary table
    console = Console(width=180)
err_console = Console(stderr=True, width=None if Console(stderr=True).is_terminal else 180)


def _fail_config(e: ConfigError) -> None:
    err_console.print(f"[bold red]error:[/] {e.source}: invalid configuration")
    for field, msg in e.problems:
        err_console.print(f"  [bold]{field}[/]: {msg}", markup=True, highlight=False)
    raise typer.Exit(code=2)


def _progress() -> Progress:
    return Progress(
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TextColumn("steps"), TimeElapsedColumn(),
        console=console, transient=False,
    )


def _run_with_progress(scenario, progress: Progress, label: str):
    from rcmbench.api import run

    task = progress.add_task(label, total=None)

    def tick(k: int, K: int) -> None:
        progress.update(task, completed=k, total=K)

    result = run(scenario, progress=tick)
    progress.update(task, completed=result.metrics["steps"])
    return result


SUMMARY_COLUMNS = [
    ("run", None),
    ("peak |e_x| [mm]", "peak_abs_ercm_rx_mm"),
    ("peak |e_y| [mm]", "peak_abs_ercm_ry_mm"),
    ("peak |e_z| [mm]", "peak_abs_ercm_rz_mm"),
    ("final |e_x| [mm]", "final_abs_ercm_rx_mm"),
    ("final |e_y| [mm]", "final_abs_ercm_ry_mm"),
    ("final |e_z| [mm]", "final_abs_ercm_rz_mm"),
    ("peak d_pivot [mm]", "peak_d_pivot_mm"),
    ("final feature error", None),
    ("termination", None),
]


def summary_table(results, title: str = "Summary (RCM errors in {rcm}: x, y lateral, z axial)") -> Table:
    table = Table(title=title, show_lines=False)
    for name, _ in SUMMARY_COLUMNS:
        wide = name == "final feature error"
        table.add_column(escape(name), justify="left" if name in ("run", "termination") or wide else "right", no_wrap=not wide)
    for r in results:
        m = r.metrics
        feat = ", ".join(
            f"{v:.3g} {k.rsplit('_', 1)[1]}" for k, v in m.items() if k.startswith("final_abs_feature_error_")
        )
        cells = [r.scenario.name]
        cells += [f"{m[key]:.4f}" for _, key in SUMMARY_COLUMNS[1:8]]
        cells += [feat, f"{r.termination.reason} at {r.termination.t:.1f} s"]
        table.add_row(*cells)
    return table


@app.command("run")
def run_cmd(
    scenario: Path = typer.Argument(..., help="Scenario TOML file (or a bundled scenario name)."),
    out: Path = typer.Option(Path("runs"), "--out", help="Folder for trace.parquet and run.json."),
) -> None:
    """Run one scenario and write its trace.parquet and run.json."""
    try:
        sc = load_scenario(scenario)
    except ConfigError as e:
        _fail_config(e)
    with _progress() as progress:
        result = _run_with_progress(sc, progress, sc.name)
    result.write(out)
    console.print(summary_table([result]))
    console.print(f"wrote {out / 'trace.parquet'} and {out / 'run.json'}")
    if result.termination.reason != "completed":
        console.print(f"[yellow]run stopped early: {result.termination.reason} ({result.termination.detail})[/]")
        raise typer.Exit(code=1)


@app.command("list")
def list_cmd() -> None:
    """List the registered RCM models, controllers, feature sets and bundled scenarios."""
    from rcmbench.registry import CONTROLLERS, FEATURE_SETS, RCM_MODELS
    from rcmbench.variants import RCM_VARIANTS

    t = Table(title="RCM models")
    t.add_column("name")
    t.add_column("model")
    t.add_column("what")
    for k, cls in RCM_MODELS.items():
        t.add_row(k, cls.label, (cls.__doc__ or cls.__module__).strip().splitlines()[0])
    console.print(t)
    t = Table(title="RCM variants used by the paper")
    t.add_column("label")
    t.add_column("[rcm] table")
    for k, v in RCM_VARIANTS.items():
        t.add_row(k, ", ".join(f"{a} = {b}" for a, b in v.items()))
    console.print(t)
    t = Table(title="Controllers")
    t.add_column("name")
    t.add_column("label")
    t.add_column("honours bounds")
    for k, cls in CONTROLLERS.items():
        t.add_row(k, cls.label, "yes" if cls.bounded else "no")
    console.print(t)
    t = Table(title="Feature sets")
    t.add_column("name")
    t.add_column("features [units]")
    for k, cls in FEATURE_SETS.items():
        t.add_row(k, ", ".join(f"{n} [{u}]" for n, u in zip(cls.names, cls.units)))
    console.print(t)
    t = Table(title="Bundled scenes and scenarios")
    t.add_column("kind")
    t.add_column("name")
    for n in bundled_names("scenes"):
        t.add_row("scene", n)
    for n in bundled_names("scenarios"):
        t.add_row("scenario", n)
    console.print(t)


@app.command("reproduce")
def reproduce_cmd(
    out: Path = typer.Option(Path("results"), "--out", help="Folder for the run folders and index.csv."),
) -> None:
    """Run every bundled example scenario end to end and print a summary."""
    import pandas as pd

    start = time.perf_counter()
    results, rows = [], []
    paths = sorted(bundled_dir("scenarios").glob("*.toml"))
    with _progress() as progress:
        for p in paths:
            try:
                sc = load_scenario(p)
            except ConfigError as e:
                _fail_config(e)
            r = _run_with_progress(sc, progress, sc.name)
            run_dir = out / sc.case / sc.name
            r.write(run_dir)
            results.append(r)
            rows.append(
                {
                    "case": sc.case,
                    "run": sc.name,
                    "path": str(run_dir.relative_to(out)),
                    "rcm": sc.rcm.model,
                    "controller": sc.controller.name,
                    "status": r.termination.reason,
                }
            )
    out.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(out / "index.csv", index=False)
    console.print(summary_table(results))
    console.print(f"wrote {len(results)} runs and {out / 'index.csv'} in {time.perf_counter() - start:.1f} s")


def main() -> None:  # pragma: no cover - console entry point
    app()


if __name__ == "__main__":  # pragma: no cover
    main()
