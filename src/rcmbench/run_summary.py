"""A run's result as the terminal and scripts see it: named feature errors, a table that fits, compact lines.

Units are the paper's: RCM errors and d_pivot in mm, in {rcm} (x, y lateral, z axial); each feature
error in its feature's unit (px, mm, deg), named by its feature (``u 10.2 px, v 0.50 px, s3 6.98 mm,
alpha 2.45 deg``).
"""

from __future__ import annotations

from rich.table import Table

from rcmbench.bounds import exceeded_text
from rcmbench.metrics import feature_error_text, final_feature_errors

AXES = ("x", "y", "z")
TITLE = "Summary (RCM errors in {rcm}: x, y lateral, z axial)"


def rcm_text(metrics: dict, when: str) -> str:
    """``x 0.0123, y 0.0456, z 0.0000``: the peak or final |RCM error| per axis of {rcm} [mm]."""
    return ", ".join(f"{a} {metrics[f'{when}_abs_ercm_r{a}_mm']:.4f}" for a in AXES)


def termination_text(result) -> str:
    """``completed at 10.0 s``, and ``, past rcm.r_max`` for each declared bound the run went past."""
    past = "".join(f", past {b['bound']}" for b in result.bound_exceeded)
    return f"{result.termination.reason} at {result.termination.t:.1f} s{past}"


def summary_lines(result) -> list[str]:
    """A run's summary in short labelled lines (each under 80 characters for a run name of up to 30)."""
    m = result.metrics
    return [
        f"{result.scenario.case}/{result.scenario.name}: {termination_text(result)}",
        f"  peak RCM error [mm]:  {rcm_text(m, 'peak')}; peak d_pivot {m['peak_d_pivot_mm']:.4f}",
        f"  final RCM error [mm]: {rcm_text(m, 'final')}",
        f"  final feature error:  {feature_error_text(m)}",
    ] + [f"  bound exceeded:       {exceeded_text([b])}" for b in result.bound_exceeded]


TABLE_COLUMNS = [  # (header, metric key or None for a text cell)
    ("case", None),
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


def summary_table(results, title: str = TITLE) -> Table:
    """Every run a row, every RCM error a column [mm], the named feature errors and how the run ended."""
    table = Table(title=title, show_lines=False)
    for name, key in TABLE_COLUMNS:
        table.add_column(name, justify="right" if key else "left", no_wrap=True)
    for r in results:
        m = r.metrics
        cells = [r.scenario.case, r.scenario.name]
        cells += [f"{m[key]:.4f}" for _, key in TABLE_COLUMNS if key]
        cells += [feature_error_text(m), termination_text(r)]
        table.add_row(*cells)
    return table


def summary_record(result, folder=None) -> dict:
    """The summary as plain data (``rcmbench run --json``): metrics with their units in the keys."""
    from rcmbench.api import json_safe

    rec = {
        "case": result.scenario.case,
        "run": result.scenario.name,
        "termination": {"reason": result.termination.reason, "t_s": result.termination.t,
                        "detail": result.termination.detail},
        "bound_exceeded": result.bound_exceeded,
        "final_feature_error": [{"feature": n, "value": v, "unit": u} for n, v, u in final_feature_errors(result.metrics)],
        "metrics": result.metrics,
    }
    if folder is not None:
        rec["folder"] = str(folder)
    return json_safe(rec)
