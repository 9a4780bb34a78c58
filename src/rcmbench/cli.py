"""The ``rcmbench`` command line: run, list, reproduce.

Exit codes: 0 success, 1 a run did not complete (``run`` only), 2 invalid input.
"""

from __future__ import annotations

import errno
import importlib.util
import os
import sys
import time
from pathlib import Path

import typer
from rich.console import Console
from rich.text import Text
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.measure import Measurement
from rich.table import Table

from rcmbench.config import ConfigError, bundled_names, load_scenario
from rcmbench.motions import MOTIONS

app = typer.Typer(add_completion=False, no_args_is_help=True, rich_markup_mode=None,
                  help="Benchmark for RCM-constrained visual servoing.")
# every text the CLI prints goes through these two consoles, which read no markup: square brackets
# ([mm], [rcm], rcmbench[bench]) print as they are; colour is given as a style, never inline
console = Console(markup=False, highlight=False)
if not console.is_terminal and "COLUMNS" not in os.environ:  # logs and CI: wide enough for the summary table
    console = Console(width=220, markup=False, highlight=False)
err_console = Console(stderr=True, width=None if Console(stderr=True).is_terminal else 180, markup=False, highlight=False)


def _count(n: int, noun: str) -> str:
    """``n`` and the noun, plural unless n is 1 (``1 motion``, ``3 pairs``)."""
    return f"{n} {noun}" + ("" if n == 1 else "s")


def _show(table: Table) -> None:
    """Print a table whole: as it is when it fits the terminal; else its columns wrap, and a table
    whose cells would still have to break inside words is stacked instead (one block per row, a
    line per column: nothing dropped, nothing truncated)."""
    for col in table.columns:
        col.no_wrap = False
        col.overflow = "fold"
    if _natural_width(table) <= console.width or not _too_narrow(table):
        console.print(table)
        return
    cells = [list(col.cells) for col in table.columns]
    for i in range(table.row_count):
        block = Table(title=table.title if i == 0 else None, show_header=False, box=None, padding=(0, 1))
        block.add_column(style="bold", overflow="fold")
        block.add_column(overflow="fold")
        for col, column_cells in zip(table.columns, cells):
            block.add_row(str(col.header), column_cells[i])
        console.print(block)
        console.print()


def _natural_width(table: Table) -> int:
    """The width ``table`` takes unwrapped [characters]."""
    return Measurement.get(console, console.options.update(max_width=100_000), table).maximum


def _too_narrow(table: Table) -> bool:
    """Whether wrapping ``table`` to the terminal leaves a column narrower than its longest word."""
    longest = max((len(w) for col in table.columns for w in str(col.header).split()), default=0)
    return len(table.columns) * (longest + 3) > console.width


def _fail_config(e: ConfigError) -> None:
    err_console.print(Text.assemble(("error:", "bold red"), f" {e.source}: invalid configuration"))
    for field, msg in e.problems:
        err_console.print(Text.assemble("  ", (field, "bold"), f": {msg}"))
    raise typer.Exit(code=2)


def _fail(message: str) -> None:
    """One line on stderr, exit code 2: input the command refuses before it runs."""
    err_console.print(Text.assemble(("error:", "bold red"), f" {message}"), soft_wrap=True)
    raise typer.Exit(code=2)


def _checked(check, *args, **kwargs):
    """``check(*args, **kwargs)``, with an OutputError (a sweep's too) or RunFolderError turned into :func:`_fail`."""
    from rcmbench.outputs import OutputError
    from rcmbench.results import RunFolderError

    try:
        return check(*args, **kwargs)
    except (OutputError, RunFolderError) as e:
        _fail(str(e))


def _progress(unit: str = "steps") -> Progress:
    """A bar counting ``unit`` (what it says it counts: steps of a run, runs, rounds)."""
    return Progress(
        TextColumn("{task.description}", markup=False), BarColumn(bar_width=12), MofNCompleteColumn(), TextColumn(unit),
        TimeElapsedColumn(), console=console, transient=False,
    )


def _run_with_progress(scenario, progress: Progress, label: str):
    from rcmbench.api import run

    # until the first step is done (building the run: the arm, the engine's parts)
    task = progress.add_task(f"{label}: starting", total=None)

    def tick(k: int, K: int) -> None:
        progress.update(task, completed=k, total=K, description=label)

    result = run(scenario, progress=tick)
    progress.update(task, completed=result.metrics["steps"])
    return result


def _show_summary(results, title: str | None = None) -> None:
    """The runs' summary: one table when it fits the terminal, else a few labelled lines per run."""
    from rcmbench.run_summary import TITLE, summary_lines, summary_table

    table = summary_table(results, title or TITLE)
    if _natural_width(table) <= console.width:
        console.print(table)
        return
    console.print(title or TITLE, style="italic")
    for r in results:
        for line in summary_lines(r):
            console.print(line, soft_wrap=False)


@app.command("run")
def run_cmd(
    scenario: Path = typer.Argument(..., metavar="SCENARIO", help="Scenario TOML file (or a bundled scenario name)."),
    out: Path = typer.Option(Path("runs"), "--out", help="Folder for trace.parquet and run.json."),
    force: bool = typer.Option(False, "--force", help="Replace an earlier run folder at --out."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="Print nothing but errors (the exit code says how the "
                                                            "run ended)."),
    json_summary: bool = typer.Option(False, "--json", help="Print the summary as one JSON object on stdout "
                                                            "(metrics, termination, folder), and nothing else."),
) -> None:
    """Run one scenario and write its trace.parquet and run.json."""
    try:
        sc = load_scenario(scenario)
    except ConfigError as e:
        _fail_config(e)
    from rcmbench.api import is_run_folder  # the simulation's modules: after the scenario is known to be valid
    from rcmbench.outputs import check_output_folder

    _checked(check_output_folder, out, "run", force=force, also_ours=is_run_folder)
    from rcmbench.sim.wall_clock import process_deadline

    with process_deadline(sc.termination.max_wall_s, f"the run of {sc.name!r}"):
        if quiet or json_summary:
            from rcmbench.api import run

            result = run(sc)
        else:
            with _progress() as progress:
                result = _run_with_progress(sc, progress, sc.name)
    result.write(out)
    completed = result.termination.reason == "completed"
    if json_summary:
        import json

        from rcmbench.run_summary import summary_record

        sys.stdout.write(json.dumps(summary_record(result, out)) + "\n")
    elif not quiet:
        _show_summary([result])
        console.print(f"wrote trace.parquet and run.json into {out}")
        if not completed:
            console.print(f"run stopped early: {result.termination.reason} ({result.termination.detail})", style="yellow")
    if not completed:
        raise typer.Exit(code=1)


@app.command("list")
def list_cmd() -> None:
    """List the registered RCM models, controllers, feature sets and bundled scenarios."""
    from rcmbench.registry import CONTROLLERS, FEATURE_SETS, RCM_MODELS
    from rcmbench.variants import all_variants

    source = lambda reg, k: f"plug-in ({reg.plugins[k]})" if k in reg.plugins else "rcmbench"  # noqa: E731
    registries = (RCM_MODELS, CONTROLLERS, FEATURE_SETS)
    unusable = {reg.kind: reg.broken() for reg in registries}  # listed with why, not fatal to the list

    def loaded(reg):
        return ((k, reg[k]) for k in reg if k not in unusable[reg.kind])
    t = Table(title="RCM models")
    t.add_column("name")
    t.add_column("model")
    t.add_column("rows")
    t.add_column("from")
    t.add_column("what")
    for k, cls in loaded(RCM_MODELS):
        t.add_row(k, cls.label, "J u_dot <= v" if cls.inequality else "J u_dot = v", source(RCM_MODELS, k),
                  (cls.__doc__ or sys.modules[cls.__module__].__doc__ or cls.__module__).strip().splitlines()[0]
                  .replace("``", ""))
    _show(t)
    t = Table(title="RCM variants (the paper's, the VFI, plug-ins)")
    t.add_column("label")
    t.add_column("[rcm] table")
    for k, v in all_variants().items():
        t.add_row(k, ", ".join(f"{a} = {b}" for a, b in v.items()))
    _show(t)
    t = Table(title="Controllers")
    t.add_column("name")
    t.add_column("label")
    t.add_column("honours bounds")
    t.add_column("inequality rows")
    t.add_column("from")
    for k, cls in loaded(CONTROLLERS):
        t.add_row(k, cls.label, "yes" if cls.bounded else "no", "yes" if cls.accepts_inequalities else "no",
                  source(CONTROLLERS, k))
    _show(t)
    t = Table(title="Feature sets")
    t.add_column("name")
    t.add_column("features (units)")
    t.add_column("from")
    for k, cls in loaded(FEATURE_SETS):
        t.add_row(k, ", ".join(f"{n} [{u}]" for n, u in zip(cls.names, cls.units)), source(FEATURE_SETS, k))
    _show(t)
    from rcmbench.robot_files import BUNDLED_ARMS, arm_spec

    t = Table(title="Bundled arms (robot.model; or model = \"urdf\" with urdf and flange)")
    for col in ("model", "arm", "joints", "flange", "locked joints", "paper scene"):
        t.add_column(col)
    for k, arm in BUNDLED_ARMS.items():
        spec = arm_spec(k)
        t.add_row(k, arm.label, str(spec.n_joints), spec.flange, ", ".join(spec.locked) or "none",
                  "paper" if k == "ur5" else f"paper_{k}")
    _show(t)
    from rcmbench.task_shape import task_shape

    t = Table(title="Bundled scenarios ([J_t; J_rcm] u_dot = v: rows, variables)")
    for col in ("scenario", "pair", "rows", "variables", "system"):
        t.add_column(col, no_wrap=col == "scenario")
    kinds = {}
    for n in bundled_names("scenarios"):
        sc = load_scenario(n)
        shape = task_shape(sc)
        kinds[shape.kind] = shape.consequence()
        t.add_row(n, f"{sc.rcm.model}/{sc.controller.name}", f"{shape.feature_rows} + {shape.rcm_rows}",
                  str(shape.variables), shape.kind)
    _show(t)
    for kind, meaning in kinds.items():
        console.print(f"{kind}: {meaning}")
    t = Table(title="Bundled scenes, cases and sweeps")
    t.add_column("kind")
    t.add_column("name")
    for n in bundled_names("scenes"):
        t.add_row("scene", n)
    for n in bundled_names("cases"):
        if n != "common":
            t.add_row("case", n)
    for n in bundled_names("sweeps"):
        t.add_row("sweep", n)
    _show(t)
    if any(unusable.values()):
        t = Table(title="Plug-ins that cannot be used (a scenario naming one is refused)")
        for col in ("kind", "name", "from", "why"):
            t.add_column(col)
        for reg in registries:
            for k, why in unusable[reg.kind].items():
                t.add_row(reg.kind, k, source(reg, k), why)
        _show(t)
    for reg in registries:
        for k, dist in reg.refused.items():
            console.print(f"ignored: the plug-in {reg.kind} '{k}' from {dist}: a plug-in cannot take a bundled "
                          "name (rename its entry point)")

    console.print("motions (matrix, sweeps): " + ", ".join(MOTIONS))


@app.command("reproduce")
def reproduce_cmd(
    out: Path = typer.Option(Path("results"), "--out", help="Folder for the runs, figures, claims and report."),
    replays: bool = typer.Option(True, "--replays/--no-replays", help="Write each run's replay.html (linked from the report)."),
    scope: str = typer.Option("rigid", help="rigid: the paper's cases; flexible: also every case on the flexible scope."),
    robot: str = typer.Option("ur5", "--robot", help="The arm (ur5, ur10, panda, xarm7), or all: every arm and a "
                                                     "cross-robot table of the claims."),
    robustness: Path = typer.Option(None, "--robustness", help="A folder of rcmbench robustness: its "
                                    "claims_robustness.csv becomes the report's robustness section (default: "
                                    "robustness, when it holds one; skipped with a line when it is damaged)."),
) -> None:
    """Re-run every case study of the paper; write runs, figures, claims.json and the report."""
    from rcmbench.cases import bundled_cases
    from rcmbench.outputs import check_output_folder
    from rcmbench.reproduce import is_reproduction, reproduce

    start = time.perf_counter()
    from rcmbench.robot_files import BUNDLED_ARMS

    if scope not in ("rigid", "flexible"):
        _fail(f"--scope: allowed: rigid, flexible (got '{scope}')")
    if robot != "all" and robot not in BUNDLED_ARMS:
        _fail(f"--robot: allowed: {', '.join(BUNDLED_ARMS)}, all (got '{robot}')")
    if scope == "flexible" and robot not in ("ur5", "all"):
        _fail(f"--scope flexible: the flexible scope's paper scene is the UR5's (paper_flexible); use --robot ur5 or all "
              f"(got '{robot}')")
    _checked(check_output_folder, out, "reproduce", refresh=True, also_ours=is_reproduction)
    from rcmbench.reproduce import RobustnessFolderError, read_robustness

    folder = robustness if robustness is not None else Path("robustness")
    try:  # checked before any run: a damaged table must not cost the runs (given: refused; the default: skipped)
        read_robustness(folder)
    except RobustnessFolderError as e:
        if robustness is not None:
            _fail(f"--robustness: {e}")
        console.print(f"skipped the robustness section: {e}", style="yellow")
        folder = None
    try:
        cases = bundled_cases()
    except ConfigError as e:
        _fail_config(e)
    arms = len(BUNDLED_ARMS) if robot == "all" else 1
    from rcmbench.vfi_study import study_size

    total = sum(len(c.scenarios) for c in cases) * (arms + (1 if scope == "flexible" else 0))
    total += study_size() if robot in ("ur5", "all") else 0
    with _progress("runs") as progress:
        task = progress.add_task("reproduce: starting", total=total)

        def tick(name: str) -> None:  # after each run, whatever its outcome
            progress.update(task, advance=1, description=f"reproduce ({name})")

        def stage(what: str) -> None:  # a stage after the runs begins (its runs still count on the bar)
            progress.update(task, description=f"reproduce: {what}")

        rep = reproduce(out, progress=tick, cases=cases, replays=replays, scope=scope, robot=robot, robustness=folder,
                        stage=stage)
    _show_summary(list(rep.results.values()), title="Runs (RCM errors in {rcm}: x, y lateral, z axial)")
    claims = Table(title="Claims against the paper")
    for col in ("id", "criterion", "measured", "margin [%]", "pass"):
        claims.add_column(col, overflow="fold")
    for c in rep.claims:
        claims.add_row(c.id, c.criterion, c.measured, f"{100 * c.margin:+.1f}",
                       Text("PASS", style="green") if c.passed else Text("FAIL", style="red"))
    _show(claims)
    for key, err in rep.errors.items():
        console.print(f"run {key[0]}/{key[1]} failed: {err}", style="red")
    n_pass = sum(c.passed for c in rep.claims)
    console.print(
        f"{n_pass}/{len(rep.claims)} claims reproduced; wrote {len(rep.results)} runs, {len(rep.figures)} figures, "
        f"{out / 'index.csv'}, {out / 'claims.json'}, {out / 'report.md'}, {out / 'report.html'}"
    )
    console.print(f"wall time {time.perf_counter() - start:.1f} s")


@app.command("calibrate")
def calibrate_cmd(
    design: Path = typer.Argument(None, metavar="DESIGN", help="Design scene TOML (default: the bundled paper_design, or paper_design_ROBOT)."),
    out: Path = typer.Option(None, "--out", help="Write the calibrated scene here (default: print only)."),
    robot: str = typer.Option("ur5", "--robot", help="ur5: fit q0, view angle and target yaw; another bundled arm "
                                                     "(ur10, panda, xarm7): fit its q0 to the UR5 paper scene's camera pose."),
) -> None:
    """Fit the paper scene so its stated initial conditions hold (on the UR5, or on another arm)."""
    from rcmbench.calibrate import calibrate, calibrate_arm, initial_conditions, plausible, residual_lines, scene_toml
    from rcmbench.config import load_scene, resolve_scene_path
    from rcmbench.outputs import check_output_file, write_file

    _check_arm(robot)
    default = "paper_design" if robot == "ur5" else f"paper_design_{robot}"
    try:
        design_cfg = load_scene(design if design is not None else resolve_scene_path(default, None))
        paper = None if robot == "ur5" else load_scene(resolve_scene_path("paper", None))
    except ConfigError as e:
        _fail_config(e)
    if design_cfg.robot.model != robot:
        _fail(f"--robot {robot}: the design scene's robot.model is '{design_cfg.robot.model}'")
    if out is not None:
        _checked(check_output_file, out)
    start = time.perf_counter()
    scene, info = calibrate(design_cfg) if paper is None else calibrate_arm(paper, design_cfg)
    ic = initial_conditions(scene)
    lines = residual_lines(ic)
    lines += [
        f"joint angles inside the limits: {ic['within_joint_limits']}; lowest joint {ic['lowest_joint_z_mm']:.1f} mm, "
        f"lowest scope point {ic['lowest_scope_z_mm']:.1f} mm above the table",
        f"L_rod {ic['L_rod_mm']:.1f} mm, insertion L_in0 {ic['L_in0_mm']:.1f} mm, optical axis "
        f"{ic['optical_axis_tilt_deg']:.3f} deg from vertical, camera at "
        + ", ".join(f"{x:.2f}" for x in ic["camera_position_mm"]) + " mm",
        f"optimiser: cost {info['cost']:.3g}, {info['nfev']} evaluations",
        "fitted q0 [deg]: [" + ", ".join(f"{q:.6f}" for q in scene.robot.q0) + "]",
    ]
    if robot == "ur5":
        lines.append(f"fitted camera view_angle {scene.camera.view_angle:.6f} deg, target yaw {scene.target.yaw:.6f} deg")
    for ln in lines:
        console.print(ln, highlight=False)
    console.print(f"calibrated in {time.perf_counter() - start:.1f} s")
    ok = all(c.ok for c in ic["checks"]) and plausible(ic)
    if out is not None:
        source = f"{default}.toml" if design is None else design.name
        extra = "" if paper is None else " (the UR5 paper scene's camera pose, scope, trocar, camera and target)"
        flag = "" if robot == "ur5" else f" --robot {robot}"
        header = (f"Calibrated by `rcmbench calibrate{flag}` from {source}{extra}; do not edit by hand.\n"
                  + "\n".join(lines))
        write_file(out, scene_toml(scene, header))
        console.print(f"wrote {out}")
        if paper is None:
            from rcmbench.calibrate import FLEXIBLE_L_BEND, flexible_variant

            flex = out.with_name(out.stem + "_flexible.toml")
            write_file(flex, scene_toml(flexible_variant(scene), (
                f"The flexible variant of {out.name}, written by `rcmbench calibrate`: the same robot pose, the rigid\n"
                f"shaft shortened by L_bend = {FLEXIBLE_L_BEND:g} mm and a straight bending section, so the camera and the trocar\n"
                "are where the rigid scene has them at t = 0.")))
            console.print(f"wrote {flex}")
    if not ok:
        console.print("calibration does not meet the stated initial conditions or is implausible", style="red")
        raise typer.Exit(code=1)


def _check_arm(robot: str) -> None:
    """--robot names a bundled arm, or the command stops with exit code 2."""
    from rcmbench.robot_files import BUNDLED_ARMS

    if robot not in BUNDLED_ARMS:
        _fail(f"--robot: unknown arm '{robot}'; allowed: {', '.join(BUNDLED_ARMS)}")


def _floats(text: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise typer.BadParameter(f"expected comma-separated numbers, got '{text}'") from None


@app.command("design-search")
def design_search_cmd(
    base_x: str = typer.Option("-300,-200,-100,0,100,200,300", help="Base x positions [mm], comma-separated."),
    base_y: str = typer.Option("0,150,300,450,600,750,900", help="Base y positions [mm], comma-separated."),
    l_rod: str = typer.Option("450,550,600", help="Scope lengths L_rod [mm], comma-separated."),
    out: Path = typer.Option(None, "--out", help="Write every candidate as JSON lines here."),
    top: int = typer.Option(15, help="How many of the best candidates to print."),
) -> None:
    """Score candidate base poses and scope lengths by how many paper claims they reproduce (slow).

    Each candidate runs every case (about 1.5 s); the default grid (7 x 7 x 3) is about 730 candidates, every
    straight-down IK branch of each.
    """
    import json

    from rcmbench.calibrate import design_search
    from rcmbench.config import load_scene, resolve_scene_path

    from rcmbench.outputs import check_output_file

    if out is not None:
        _checked(check_output_file, out)
    design = load_scene(resolve_scene_path("paper_design", None))
    fh = open(out, "w") if out else None

    def report(row):
        console.print(f"L_rod {row['L_rod_mm']:g} mm, base ({row['base_x_mm']:g}, {row['base_y_mm']:g}) mm, q0 {row['q0_deg']}: "
                      f"{row['passed']} claims, failing {', '.join(row['failed']) or 'none'}", highlight=False)
        if fh:
            fh.write(json.dumps(row) + "\n")
            fh.flush()

    rows = design_search(design, _floats(base_x), _floats(base_y), _floats(l_rod), progress=report)
    if fh:
        fh.close()
    t = Table(title="Best candidates")
    for col in ("L_rod [mm]", "base x [mm]", "base y [mm]", "q0 [deg]", "claims", "failing"):
        t.add_column(col)
    for r in rows[:top]:
        t.add_row(f"{r['L_rod_mm']:g}", f"{r['base_x_mm']:g}", f"{r['base_y_mm']:g}", str(r["q0_deg"]), str(r["passed"]), ", ".join(r["failed"]))
    _show(t)


@app.command("bench")
def bench_cmd(
    steps: int = typer.Option(2000, min=10, help="Timed control steps per pair, after the warm-up."),
    warmup: int = typer.Option(200, min=0, help="Untimed steps first."),
    json_out: Path = typer.Option(Path("bench.json"), "--json", help="Write the full results here."),
    throughput_seconds: float = typer.Option(2.0, min=0.1, help="How long to measure whole-run throughput [s], per arm."),
    profile: str = typer.Option(None, help="Profile one pair instead, e.g. 'RCM 2/qp1' (cProfile, by own time)."),
    robots: list[str] = typer.Option(["ur5", "panda"], "--robot", help="Arms to time (repeat the option): ur5, ur10, panda, xarm7."),
    first_run: bool = typer.Option(False, "--first-run", help="Also time a bundled scenario's first run in a new "
                                                              "process (a few seconds)."),
    show_all: bool = typer.Option(False, "--all", help="Print every (arm, RCM variant, controller) pair's timings, "
                                                       "not the summary per controller."),
) -> None:
    """Time one control step for every controller x RCM variant on each arm, beside pink.solve_ik."""
    import json

    from rcmbench.api import json_safe
    from rcmbench.bench import profile_pair, run_bench
    from rcmbench.outputs import check_output_file, write_file
    from rcmbench.robot_files import BUNDLED_ARMS

    _checked(check_output_file, json_out)
    bad = [r for r in robots if r not in BUNDLED_ARMS]
    if bad:
        _fail(f"--robot: unknown arm(s) {bad}; allowed: {', '.join(BUNDLED_ARMS)}")
    if profile:
        rcm_label, _, ctrl = profile.rpartition("/")
        try:
            console.print(profile_pair(rcm_label.strip(), ctrl.strip(), steps), markup=False, highlight=False)
        except ValueError as e:
            _fail(f"--profile: {e}")
        return

    with _progress("rounds") as progress:
        task = progress.add_task("bench", total=None)
        r = run_bench(steps, warmup, progress=lambda k, K: progress.update(task, completed=k, total=K),
                      throughput_seconds=throughput_seconds, robots=tuple(dict.fromkeys(robots)), first_run=first_run)
    if show_all:
        t = Table(title=f"One control step, {steps} steps per pair [us] (median unless marked)")
        for col in ("arm", "RCM variant", "controller", "median", "p99", "kinematics", "rcm", "features", "solve",
                    "ratio to pink"):
            t.add_column(col, justify="left" if col in ("arm", "RCM variant", "controller") else "right")
        for p in r["pairs"]:
            ratio = "" if p["ratio_to_pink"] is None else f"{p['ratio_to_pink']:.2f}"
            t.add_row(p["robot"], p["rcm"], p["controller"],
                      *(f"{p[k]:.1f}" for k in ("median_us", "p99_us", "kinematics_us", "rcm_us", "features_us", "solve_us")),
                      ratio)
    else:
        t = Table(title=f"One control step [us] per controller over its RCM variants ({steps} steps each): the "
                        "fastest and slowest median, the worst p99 and the worst ratio to pink (--all: every pair)")
        for col in ("arm", "law", "pairs", "fastest", "slowest", "p99", "x pink"):
            t.add_column(col, justify="left" if col in ("arm", "law") else "right")
        for (robot, ctrl), ps in _by_arm_and_controller(r["pairs"]).items():
            ratios = [p["ratio_to_pink"] for p in ps if p["ratio_to_pink"] is not None]
            t.add_row(robot, ctrl, str(len(ps)), f"{min(p['median_us'] for p in ps):.1f}",
                      f"{max(p['median_us'] for p in ps):.1f}", f"{max(p['p99_us'] for p in ps):.1f}",
                      f"{max(ratios):.2f}" if ratios else "")
    _show(t)
    for robot in r["robots"]:
        pk = (r["pink"] or {}).get(robot)
        if pk:
            console.print(f"pink.solve_ik on the {robot} (one frame task, daqp): median {pk['median_us']:.1f} us, "
                          f"p99 {pk['p99_us']:.1f} us")
        else:
            console.print("pink is not installed (pip install 'rcmbench[bench]'): no reference timing")
    console.print(f"Case 1 run (101 steps, tracing on): {r['case1_run_ms']:.2f} ms; throughput on one core: "
                  + ", ".join(f"{tp:.0f} control steps/s ({robot})" for robot, tp in r["throughput_steps_per_s_per_core"].items()))
    if r["first_run_s"] is not None:
        console.print(f"first run of line_qp1_rcm2 in a new process: {r['first_run_s']:.1f} s")
    for tg in r["targets"]:
        console.print(Text.assemble(("met" if tg["met"] else "not met", "green" if tg["met"] else "red"),
                                    f"  {tg['target']}: {tg['measured']:.2f}"))
    write_file(json_out, json.dumps(json_safe(r), indent=2) + "\n")
    console.print(f"wrote {json_out}")


def _by_arm_and_controller(pairs: list[dict]) -> dict[tuple[str, str], list[dict]]:
    """The bench's pairs grouped by (arm, controller), in the order they were timed."""
    out: dict[tuple[str, str], list[dict]] = {}
    for p in pairs:
        out.setdefault((p["robot"], p["controller"]), []).append(p)
    return out


def _sweep_progress(unit: str = "runs"):
    from rich.progress import TimeRemainingColumn

    return Progress(TextColumn("{task.description}", markup=False), BarColumn(bar_width=12), MofNCompleteColumn(),
                    TextColumn(unit), TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(), console=console)


def _run_sweep_with_progress(total_specs, fn, already_done: int = 0, label: str = "sweep", unit: str = "runs"):
    with _sweep_progress(unit) as progress:
        task = progress.add_task(label, total=total_specs, completed=already_done)
        failures = []

        def tick(rec):
            progress.advance(task)
            if _sweep_failures(rec):
                failures.append(rec)

        from rcmbench.outputs import OutputError
        from rcmbench.sweep.execute import SchedulerError

        try:
            res = fn(tick)
        except KeyboardInterrupt:
            console.print("interrupted: finished runs are saved; run the same command to resume", style="yellow")
            raise typer.Exit(code=130)
        except (OutputError, SchedulerError) as e:
            progress.stop()
            _fail(str(e))
    for rec in failures:
        console.print(f"run {rec['run_id']} {'raised' if rec['status'] == 'error' else 'lost'}: {rec['error']}",
                      style="red")
    return res


def _resume_survey(specs, out: Path) -> int:
    """How many of ``specs`` a resumed sweep in ``out`` finds done; says what it does about damaged runs
    (run again) and folders of no run of this sweep (ignored)."""
    from rcmbench.sweep.execute import pending
    from rcmbench.sweep.resume import survey

    found = survey(specs, out)
    for line in found.lines():
        console.print(line, style="yellow", soft_wrap=True)
    return len(specs) - len(pending(specs, out, found))


def _sweep_failures(rec) -> bool:
    return rec["status"] in ("error", "worker_died")


@app.command("sweep")
def sweep_cmd(
    sweep_file: Path = typer.Argument(..., metavar="SWEEP", help="Sweep TOML file, or a bundled sweep's name (rcmbench list)."),
    out: Path = typer.Option(Path("sweep"), "--out", help="Output folder (re-running resumes)."),
    workers: int = typer.Option(None, min=1, help="Local worker processes (default: all cores)."),
    scheduler: str = typer.Option(None, help="Dask scheduler address, e.g. tcp://HOST:8786."),
    rerun_id: str = typer.Option(None, "--rerun", help="Re-run one saved run alone and write it to OUT/rerun/RUN_ID."),
    restart: bool = typer.Option(False, "--restart", help="Discard the runs of a different (edited) sweep in OUT and start again."),
) -> None:
    """Monte Carlo over perturbations: pairs x motions x grid x repetitions."""
    from rcmbench.sweep.spec import expand, load_sweep

    try:
        cfg = load_sweep(sweep_file)
        specs = expand(cfg, source=str(sweep_file))
    except ConfigError as e:
        _fail_config(e)
    from rcmbench.sweep.pipeline import prepare_folder, rerun, run_sweep  # after the file is known to be valid

    if rerun_id:
        r = _checked(rerun, out, rerun_id, specs)
        _checked(r.write, out / "rerun" / rerun_id)
        _show_summary([r])
        return
    _checked(prepare_folder, out, specs, restart)
    console.print(f"{cfg.name}: {_count(len(specs), 'run')} ({_count(len(cfg.motions), 'motion')} x "
                  f"{_count(len(cfg.pairs), 'pair')} x {_count(cfg.grid_size(), 'grid point')} x "
                  f"{_count(cfg.repetitions, 'repetition')})")
    done = 0 if restart else _resume_survey(specs, out)
    res = _run_sweep_with_progress(len(specs), lambda tick: run_sweep(cfg, out, workers, scheduler, progress=tick, specs=specs,
                                                                      restart=restart), done)
    c = res["counts"]
    console.print(f"{c['finished']} runs done now, {c['skipped']} already done; wrote {out / 'metrics.parquet'}, "
                  f"{out / 'summary.parquet'} (+ .csv, .md){', plots in ' + str(out / 'plots') if cfg.grid else ''}")


@app.command("matrix")
def matrix_cmd(
    out: Path = typer.Option(Path("matrix"), "--out", help="Output folder (re-running resumes)."),
    motions: str = typer.Option(",".join(MOTIONS), help="Motions, comma-separated."),
    workers: int = typer.Option(None, min=1, help="Local worker processes (default: all cores)."),
    scheduler: str = typer.Option(None, help="Dask scheduler address, e.g. tcp://HOST:8786."),
    restart: bool = typer.Option(False, "--restart", help="Discard the runs of a different matrix in OUT and start again."),
    controller: list[str] = typer.Option(None, "--controller", help="Only these controllers (repeat the option)."),
    rcm: list[str] = typer.Option(None, "--rcm", help="Only these RCM variants, by label (repeat the option)."),
) -> None:
    """Every valid RCM variant x controller pair on each motion: a tidy table and heatmaps."""
    from rcmbench.sweep.pipeline import matrix_config, prepare_folder, run_matrix
    from rcmbench.sweep.spec import expand

    names = [m.strip() for m in motions.split(",") if m.strip()]
    try:
        config = matrix_config(names, controllers=controller or None, variants=rcm or None)
        specs = expand(config)
    except ConfigError as e:
        _fail_config(e)
    from rcmbench.registry import CONTROLLERS

    for why in CONTROLLERS.broken().values():
        console.print(f"left out (rcmbench list says why): {why}")
    _checked(prepare_folder, out, specs, restart)
    done = 0 if restart else _resume_survey(specs, out)
    res = _run_sweep_with_progress(len(specs), lambda tick: run_matrix(out, names, workers, scheduler, progress=tick,
                                                                       specs=specs, restart=restart, config=config),
                                   done, label="matrix")
    df = res["metrics"]
    console.print(f"{len(df)} runs, {int((df['status'] != 'completed').sum())} did not complete; wrote "
                  f"{out / 'metrics.parquet'} (+ .csv, .md) and {len(res['heatmaps']) // 2} heatmaps in {out / 'heatmaps'}")


@app.command("robustness")
def robustness_cmd(
    out: Path = typer.Option(Path("robustness"), "--out", help="Output folder (re-running resumes)."),
    samples: int = typer.Option(2000, "--samples", min=1, max=1_000_000, help="Set-ups in the Sobol design."),
    seed: int = typer.Option(0, min=0, help="Seed of the scrambled Sobol design."),
    robot: str = typer.Option("ur5", "--robot", help="The arm (ur5, ur10, panda, xarm7): its paper design scene."),
    space: Path = typer.Option(None, "--space", help="A space file (default: the bundled paper_space.toml)."),
    cases: list[str] = typer.Option(None, "--case", help="Run only these cases (repeat; default: all six)."),
    workers: int = typer.Option(None, min=1, help="Local worker processes (default: all cores)."),
    scheduler: str = typer.Option(None, help="Dask scheduler address, e.g. tcp://HOST:8786."),
    restart: bool = typer.Option(False, "--restart", help="Discard the samples of a different design in OUT."),
) -> None:
    """Which of the paper's claims hold over the space of its unstated parameters (a Sobol design)."""
    from rcmbench.robustness.pipeline import ALL_CASES, run_robustness, specs_for

    _check_arm(robot)
    chosen = tuple(cases) if cases else ALL_CASES
    unknown = [c for c in chosen if c not in ALL_CASES]
    if unknown:
        _fail(f"--case: unknown case {', '.join(unknown)}; allowed: {', '.join(ALL_CASES)}")
    try:
        specs = specs_for(samples, seed, space, robot, chosen)
    except ConfigError as e:
        _fail_config(e)
    except ValueError as e:  # a space file that does not validate
        _fail(f"{space}: {e}")
    done = 0 if restart else _resume_survey(specs, out)
    command = " ".join(["rcmbench robustness", f"--samples {samples}", f"--seed {seed}", f"--robot {robot}"]
                       + [f"--case {c}" for c in (cases or [])] + ([f"--space {space}"] if space else []))
    res = _run_sweep_with_progress(len(specs), lambda tick: run_robustness(
        out, samples, seed, space, robot, chosen, workers, scheduler, progress=tick, restart=restart, command=command),
        done, label="robustness", unit="samples")
    console.print(f"{res['counts']['finished']} samples done now, {res['counts']['skipped']} already done; by status: "
                  + ", ".join(f"{k} {v}" for k, v in res["statuses"].items()))
    from rcmbench.robustness.summary import CLAIMS_HEADER, DECISIVE_RULE, claims_rows, too_small_note

    table = Table(title="Claims over the design (95 % Wilson intervals)")
    for h in CLAIMS_HEADER:
        table.add_column(h)
    for row in claims_rows(res["claims"]):
        table.add_row(*row)
    _show(table)
    note = too_small_note(res["claims"])
    if note:
        console.print(note, style="red")
    console.print(f"Decisive parameters: {DECISIVE_RULE}.")
    console.print(f"wrote {out / 'claims_robustness.csv'}, {out / 'samples.parquet'}, {out / 'figures'}")


@app.command("best-setup")
def best_setup_cmd(
    out: Path = typer.Option(Path("robustness/best"), "--out", help="Output folder (re-running resumes or extends)."),
    trials: int = typer.Option(400, "--trials", min=1, max=100_000, help="Set-ups to try in all."),
    seed: int = typer.Option(0, min=0, help="Seed of the TPE sampler."),
    batch: int = typer.Option(8, "--batch", min=1, max=1000, help="Trials asked at once (they run in parallel)."),
    start_from: Path = typer.Option(Path("robustness"), "--from", help="A folder of rcmbench robustness: its best "
                                    "samples are the first trials (skipped when it has none)."),
    n_start: int = typer.Option(16, "--start", min=0, help="How many of those samples."),
    robot: str = typer.Option("ur5", "--robot", help="The arm (ur5, ur10, panda, xarm7): its paper design scene."),
    space: Path = typer.Option(None, "--space", help="A space file (default: the bundled paper_space.toml)."),
    workers: int = typer.Option(None, min=1, help="Local worker processes (default: all cores)."),
    scheduler: str = typer.Option(None, help="Dask scheduler address, e.g. tcp://HOST:8786."),
    restart: bool = typer.Option(False, "--restart", help="Discard the trials of a different search in OUT."),
) -> None:
    """Search the space of unstated parameters for the set-up with the most claims and the widest margins (TPE)."""
    from rcmbench.robustness.best import RETRIES, run_search, trials_done
    from rcmbench.robustness.space import load_space

    _check_arm(robot)
    if importlib.util.find_spec("optuna") is None:
        _fail("best-setup needs Optuna: pip install 'rcmbench[search]'")
    try:
        load_space(space)
    except ConfigError as e:
        _fail_config(e)
    except ValueError as e:  # a space file that does not validate
        _fail(f"{space}: {e}")
    command = " ".join(["rcmbench best-setup", f"--trials {trials}", f"--seed {seed}", f"--batch {batch}",
                        f"--from {start_from}", f"--start {n_start}", f"--robot {robot}"] + ([f"--space {space}"] if space else []))
    res = _run_sweep_with_progress(trials, lambda tick: run_search(
        out, trials, seed, batch, space, robot, start_from=start_from, n_start=n_start, workers=workers,
        scheduler=scheduler, progress=tick, restart=restart, command=command),
        0 if restart else trials_done(out, trials), label="best-setup", unit="trials")
    console.print(f"{res['counts']['finished']} trials done now; by status: "
                  + ", ".join(f"{k} {v}" for k, v in res["statuses"].items()))
    if res["stopped_at"]:
        console.print(f"the search stopped: the workers of trial(s) {', '.join(res['stopped_at'])} died "
                      f"{1 + RETRIES} times, and the next trials are asked from every earlier score; run the "
                      "same command to resume", style="red")
    best = res.get("best")
    if best is None:
        console.print("no trial could be calibrated and scored", style="red")
        raise typer.Exit(code=1)
    console.print(f"best: trial {best['trial']}, {best['claims_passed']} of {len(best['claims'])} claims, score "
                  f"{best['score']:.3f}; failing: {', '.join(best['failing']) or 'none'}")
    table = Table(title="The best set-up's claims")
    for h in ("claim", "pass", "margin [%]", "measured"):
        table.add_column(h, overflow="fold")
    for cid, c in best["claims"].items():
        table.add_row(cid, "PASS" if c["pass"] else "FAIL", f"{100 * c['margin']:+.1f}", c["measured"])
    _show(table)
    if res["conflicts"]:
        table = Table(title="Claims the best set-up fails, and the claims they rarely hold with")
        for h in ("claim", "with", "together [%]", "parameter", "where it holds", "where the other holds"):
            table.add_column(h, overflow="fold")
        for r in res["conflicts"]:
            table.add_row(r["claim"], r["other"], f"{100 * r['together_fraction']:.0f}", r["parameter"],
                          f"{r['claim_mean']:.4g}", f"{r['other_mean']:.4g}")
        _show(table)
    console.print(f"wrote {out / 'best.json'}, {out / 'best_scene.toml'}, {out / 'trials.parquet'}, "
                  f"{out / 'conflicts.csv'}, {out / 'figures'}")


@app.command("throughput")
def throughput_cmd(
    runs: int = typer.Option(46, min=1, help="How many runs (Case 4 s1 line, every pair) per measurement."),
) -> None:
    """Runs/s and control steps/s on one worker and on all cores."""
    from rcmbench.sweep.throughput import measure

    t = Table(title="Throughput (whole runs of the line, every RCM variant x controller, tracing on)")
    for col in ("workers", "runs", "wall [s]", "runs/s", "control steps/s", "steps/s per worker"):
        t.add_column(col, justify="right")
    for row in measure(runs):
        t.add_row(str(row["workers"]), str(row["runs"]), f"{row['wall_s']:.2f}", f"{row['runs_per_s']:.1f}",
                  f"{row['steps_per_s']:.0f}", f"{row['steps_per_s'] / row['workers']:.0f}")
    _show(t)
    console.print("These are whole sweep runs (validating the scenario, building the simulation, the loop, the "
                  "metrics and the record) per second of wall time; `rcmbench bench` reports control steps/s of the "
                  "loop alone, on simulations already built (trace in memory), hence its larger figure.")


@app.command("export")
def export_cmd(
    run_dirs: list[Path] = typer.Argument(..., metavar="RUN_DIR", help="Run folder(s) with trace.parquet and run.json (several: overlaid)."),
    html: Path = typer.Option(None, "--html", help="Write the replay as one HTML file that plays offline (viser's page with the scene inside)."),
    gif: Path = typer.Option(None, "--gif", help="Write a GIF of the replay's 3-D view beside the camera image (first run; needs the video extra)."),
    mp4: Path = typer.Option(None, "--mp4", help="Write an MP4 of the same (first run; needs the video extra)."),
    fps: float = typer.Option(10.0, min=0.1, help="Animation frames per simulated second (and per second of playback)."),
    stride: int = typer.Option(1, min=1, help="Use every n-th step."),
) -> None:
    """Export runs as an offline HTML replay and/or a GIF / MP4 rendered from the same scene."""
    from rcmbench.outputs import check_output_file
    from rcmbench.results import read_run
    from rcmbench.viewer.animate import ANIMATION_SUFFIXES

    if not (html or gif or mp4):
        _fail("give at least one of --html, --gif, --mp4")
    for d in run_dirs:
        _checked(read_run, d)
    for target, suffix in ((html, ".html"), (gif, ".gif"), (mp4, ".mp4")):
        if target is not None:
            _checked(check_output_file, target)
            if suffix != ".html" and target.suffix.lower() not in ANIMATION_SUFFIXES:
                _fail(f"{target}: an animation file ends in {' or '.join(ANIMATION_SUFFIXES)}")
    animations = [o for o in (gif, mp4) if o]
    if animations:
        from rcmbench.viewer.offscreen import RendererMissing, check_renderer

        try:
            check_renderer()
        except RendererMissing as e:
            _fail(str(e))
        if mp4:
            try:
                import imageio_ffmpeg  # noqa: F401
            except ImportError:
                _fail("MP4 needs the video extra: pip install 'rcmbench[video]'")
    from rcmbench.viewer.animate import write_animations
    from rcmbench.viewer.replay import export_html

    with _progress("frames") as progress:
        if html:
            task = progress.add_task(f"export {html.name}", total=None)
            p = export_html(run_dirs, html, stride=stride, progress=lambda n, N: progress.update(task, completed=n, total=N))
            progress.console.print(f"wrote {p} ({p.stat().st_size / 1e6:.2f} MB)")
        if animations:
            names = " + ".join(o.name for o in animations)
            task = progress.add_task(f"render {names}: loading the scene", total=None)
            n = write_animations(run_dirs[0], animations, fps=fps, stride=stride,
                                 progress=lambda n, N: progress.update(task, completed=n, total=N, description=f"render {names}"))
            for out in animations:
                progress.console.print(f"wrote {out} ({n} frames at {fps:g} fps)")


HOST_HELP = "Address to serve on: 127.0.0.1, or another of this machine's (with a warning)."
ISOLATION_HELP = ("Hide viser's internal port in a private network namespace (Linux user namespaces); "
                  "--no-isolation serves without it, with a warning.")


@app.command("view")
def view_cmd(
    run_dirs: list[Path] = typer.Argument(..., metavar="RUN_DIR", help="Run folder(s); several are overlaid in their own colours."),
    port: int = typer.Option(8765, min=0, max=65535, help="Port on --host (0: any free port)."),
    host: str = typer.Option("127.0.0.1", "--host", help=HOST_HELP),
    browser: bool = typer.Option(True, "--browser/--no-browser", help="Open the default browser."),
    stride: int = typer.Option(1, min=1, help="Use every n-th step."),
    at: float = typer.Option(0.0, "--at", min=0.0, help="Open the timeline at this time [s] (viser's page cannot "
                                                           "read a #t= from its URL)."),
    isolation: bool = typer.Option(True, "--isolation/--no-isolation", help=ISOLATION_HELP),
    inner_fds: str = typer.Option(None, "--inner-fds", hidden=True),
) -> None:
    """Replay recorded runs in the browser: timeline, overlaid runs, camera image and plots (viser)."""
    from rcmbench.results import read_run
    from rcmbench.viewer.replay import Replay
    from rcmbench.viewer.server import start_server, url_of

    for d in run_dirs:
        _checked(read_run, d)
    sock, link = _front_door(host, port, isolation, inner_fds, "replay", browser,
                             ["view", "--host", host, "--stride", str(stride), "--at", repr(at), "--", *map(str, run_dirs)])
    server = start_server(host=host, sock=sock)
    replay = Replay(server, run_dirs, stride=stride, at=at)
    try:
        _serve(server, f"serving {len(run_dirs)} run(s) at {url_of(server)}  (Ctrl-C to stop)", browser, link)
    finally:
        replay.close()


def _front_door(host: str, port: int, isolation: bool, inner_fds: str | None, what: str, browser: bool, argv: list[str]):
    """The guard's listening socket and the link to the parent process (None: not isolated).

    Run by the user: the socket on --host:--port (or one line and exit code 2); isolated (the default),
    the command runs ``argv`` in a private network namespace and exits with its code here. Run as that
    child (``--inner-fds``): the inherited socket and link."""
    from rcmbench.viewer.isolation import inherited, run_isolated
    from rcmbench.viewer.netns import isolation_problem

    if inner_fds is not None:
        try:
            return inherited(inner_fds)
        except ValueError as e:
            _fail(f"--inner-fds: {e}; it is for rcmbench's own isolated server only")
    sock = _listen(host, port)
    why = isolation_problem() if isolation else None
    if why:
        sock.close()
        _fail(f"--isolation: viser's internal port cannot be hidden in a private network namespace: {why}; "
              "allowed: fix that, or --no-isolation to serve without it (viser's port then answers any page on this machine)")
    if host != "127.0.0.1":
        _warn(f"--host {host}: anyone who can reach {host}:{sock.getsockname()[1]} and has the URL's token can drive the {what}")
    if not isolation:
        _warn("--no-isolation: viser's internal port on 127.0.0.1 answers any program or page on this machine, "
              "with no Host, Origin or token check")
        return sock, None
    raise typer.Exit(code=run_isolated(argv, sock, browser))


def _warn(message: str) -> None:
    err_console.print(Text.assemble(("warning:", "bold yellow"), f" {message}"), soft_wrap=True)


def _listen(host: str, port: int):
    """A socket listening on ``host:port``, or one line and exit code 2 naming --host or --port."""
    import ipaddress

    from rcmbench.viewer.server import listen_socket

    allowed = "allowed: an IP address of this machine, e.g. 127.0.0.1 (the default), ::1 or 0.0.0.0"
    try:
        ipaddress.ip_address(host)
    except ValueError:
        _fail(f"--host: {host!r} is not an IP address; {allowed}")
    try:
        return listen_socket(host, port)
    except OSError as e:
        if e.errno == errno.EADDRNOTAVAIL:
            _fail(f"--host: {host} is not an address of this machine; {allowed}")
        _fail(f"--port: {host}:{port} cannot be served ({e.strerror or e}); choose another --port, or 0 for any free one")


def _serve(server, line: str, browser: bool, link=None) -> None:
    """Print ``line``, open the page if asked (in the isolated child: send its URL to the parent, which
    opens it), and serve until Ctrl-C, SIGTERM or the parent's end."""
    import webbrowser

    from rcmbench.viewer.isolation import serve_until_stopped
    from rcmbench.viewer.server import stop_server, url_of

    console.print(line)
    if link is not None:
        link.sendall(url_of(server).encode() + b"\n")
    elif browser:
        webbrowser.open(url_of(server))
    serve_until_stopped(link, lambda: stop_server(server))


def _play_scenario(scenario: str | None, robot: str | None):
    """The playground's starting scenario: a file or bundled name, else the paper's line with RCM 2 and
    QP 1; ``robot`` puts it on that arm's calibrated paper scene."""
    from rcmbench.api import as_scenario
    from rcmbench.config import load_scene, resolve_scene_path, validate_scenario
    from rcmbench.motions import motion_scenario
    from rcmbench.robot_files import BUNDLED_ARMS
    from rcmbench.variants import RCM_VARIANTS

    if robot is not None and robot not in BUNDLED_ARMS:
        raise ConfigError("--robot", [("robot", f"unknown arm '{robot}'; allowed: {', '.join(BUNDLED_ARMS)}")])
    d = (as_scenario(scenario).model_dump(mode="json") if scenario
         else motion_scenario("line", RCM_VARIANTS["RCM 2"], "qp1", name="playground", case="playground"))
    if robot is not None and robot != "ur5":
        d["scene"] = load_scene(resolve_scene_path(f"paper_{robot}", None)).model_dump(mode="json")
    return validate_scenario(d, source=scenario or "playground")


@app.command("play")
def play_cmd(
    scenario: str = typer.Argument(None, metavar="SCENARIO", help="Scenario to start from (bundled name or TOML file); default: the "
                                              "paper's line, RCM 2 with QP 1, on the calibrated paper scene."),
    robot: str = typer.Option(None, "--robot", help="Start on this bundled arm's paper scene (ur5, ur10, panda, xarm7)."),
    port: int = typer.Option(8080, min=0, max=65535, help="Port on --host (0: any free port)."),
    host: str = typer.Option("127.0.0.1", "--host", help=HOST_HELP),
    browser: bool = typer.Option(True, "--browser/--no-browser", help="Open the default browser."),
    out: Path = typer.Option(Path("playground"), "--out", help="Folder for saved recordings (run folders "
                                                                  "session-<UTC date-time>-<n>, or a name typed in the page)."),
    isolation: bool = typer.Option(True, "--isolation/--no-isolation", help=ISOLATION_HELP),
    inner_fds: str = typer.Option(None, "--inner-fds", hidden=True),
) -> None:
    """Drive a live simulation in the browser: drag the target, switch methods, perturb, record."""
    from rcmbench.viewer.playground import Playground
    from rcmbench.viewer.server import start_server, url_of

    try:
        sc = _play_scenario(scenario, robot)
    except ConfigError as e:
        _fail_config(e)
    argv = (["play", "--host", host, "--out", str(out)] + (["--robot", robot] if robot is not None else [])
            + (["--", scenario] if scenario is not None else []))
    sock, link = _front_door(host, port, isolation, inner_fds, "simulation", browser, argv)
    console.print("starting the simulation ...")
    server = start_server(host=host, sock=sock)
    Playground(server, sc, out=out)
    _serve(server, f"playground at {url_of(server)}  (recordings go to {out}; Ctrl-C to stop)", browser, link)


STORAGE_ERRNOS = {errno.ENOSPC: "the disk is full", errno.EFBIG: "a file is larger than allowed",
                  errno.EDQUOT: "the disk quota is exceeded", errno.EROFS: "the file system is read-only"}


def main() -> None:  # pragma: no cover - console entry point (tested through a process in tests/test_inputs.py)
    """``rcmbench``: the commands, with an output that cannot be stored (disk full, a file too large, a quota,
    a read-only file system) reported in one line with exit code 2; what was being written is left out whole
    (outputs are written into temporary siblings first)."""
    try:
        app()
    except OSError as e:
        if e.errno not in STORAGE_ERRNOS:
            raise
        where = f" writing {e.filename}" if e.filename else ""
        err_console.print(Text.assemble(("error:", "bold red"), f" cannot store the output{where}: "
                                        f"{STORAGE_ERRNOS[e.errno]} ({e.strerror})"), soft_wrap=True)
        sys.exit(2)


if __name__ == "__main__":  # pragma: no cover
    main()
