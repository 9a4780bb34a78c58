"""Results unchanged: today's traces agree with the stored reference within tolerances set from each run's
measured sensitivity.

The reference (``tests/data/reference_traces.parquet``) was made before the performance work; every
refactor since is checked against it column by column, in each column's own unit. A column's
tolerance is the larger of its floor (:data:`TOLERANCE`: round-off of an equivalent order of
operations, ~1e-12 in these units, with margin) and :data:`SAFETY` times the run's *sensitivity*: how
far the column moves when the run's inputs move by 1e-12 relative (``tests/data/sensitivity.py``,
measured here, on the machine that runs the test). Another CPU gives the same operations other
round-off (OpenBLAS picks its kernels for the CPU at run time), which a sensitive run amplifies as
it amplifies those perturbations (docs/decisions.md, "Reference tolerances"). Every tolerance must
stay below :data:`PHYSICAL` (far below anything physical), and a real change of the model, the
controller or the scene is many orders above them (the test after the comparisons shows one).
"""

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import rcmbench
from tests.data.make_reference import RUNS, reference_frame, scenario
from tests.data.sensitivity import sensitivity

REFERENCE = Path(__file__).parents[1] / "data" / "reference_traces.parquet"
TOLERANCE = [  # (column pattern, absolute tolerance in the column's unit)
    (r"q\d+", 1e-9),  # rad
    (r"dq\d+", 1e-9),  # rad/s
    (r"lam", 1e-9),  # fraction of L_rod
    (r"dlam", 1e-8),  # 1/s (round-off of an exact zero on RCM 3's fallback steps reaches ~1e-9)
    (r"s[12]", 1e-6),  # px
    (r"s3", 1e-9),  # mm
    (r"s4", 1e-9),  # deg
    (r"ercm_r?[xyz]", 1e-9),  # mm
    (r"d_pivot", 1e-9),  # mm
]
SIGMA_RTOL = 1e-9  # sigma_min has mixed units (px/s, mm/s, deg/s and m/s rows): relative to its largest value
SAFETY = 10.0  # a tolerance is at least this many times the run's measured sensitivity
PHYSICAL = [  # (column pattern, bound in its unit) that no tolerance may reach: far below anything physical
    (r"d?q\d+", 1e-6),  # rad, rad/s (1 urad: 0.5 um at the end of a 500 mm lever)
    (r"d?lam", 1e-6),  # fraction of L_rod, 1/s (0.5 nm of a 450 mm shaft)
    (r"s[12]|sd[12]|img\d_[uv]", 1e-4),  # px
    (r"s3|sd3|ercm_r?[xyz]|d_pivot|(pb|pe|pc|ptro|prcm|ptar)_[xyz]|v\d_[xyz]", 1e-4),  # mm (0.1 um)
    (r"s4|sd4", 1e-5),  # deg
    (r"Rc_\d\d", 1e-6),  # rotation entries (1 urad)
    (r"visible|solver_ok|sigma_min", np.inf),  # exact flags; sigma_min relative (SIGMA_RTOL)
]


def tolerance(column: str) -> float:
    for pattern, tol in TOLERANCE:
        if re.fullmatch(pattern, column):
            return tol
    raise KeyError(f"no tolerance stated for column {column}")


def physical_bound(column: str) -> float:
    for pattern, bound in PHYSICAL:
        if re.fullmatch(pattern, column):
            return bound
    raise KeyError(f"no physical bound stated for column {column}")


def tolerances(floor, sens: dict[str, float], columns) -> dict[str, float]:
    """Each column's tolerance: max(its floor, SAFETY x the run's sensitivity, where the run has the column);
    refused above its physical bound."""
    tol = {c: max(floor(c), SAFETY * sens.get(c, 0.0)) for c in columns if c != "sigma_min"}
    too_sensitive = {c: t for c, t in tol.items() if t > physical_bound(c)}
    assert not too_sensitive, f"the run is too sensitive to serve as a reference in {too_sensitive}"
    return tol


def violations(ref: pd.DataFrame, now: pd.DataFrame, tol: dict[str, float] | None = None) -> dict[str, float]:
    """Per column, how far past its tolerance the worst step is (ratio > 1 fails); NaN placement must match.
    ``tol``: the tolerances by column (default: the floors)."""
    out = {}
    for c in ref.columns:
        if c in ("run", "k", "t"):
            continue
        a, b = ref[c].to_numpy(float), now[c].to_numpy(float)
        if not np.array_equal(np.isnan(a), np.isnan(b)):
            out[c] = np.inf
            continue
        a, b = np.nan_to_num(a), np.nan_to_num(b)
        if c == "sigma_min":
            t = SIGMA_RTOL * max(1.0, np.abs(a).max())
        else:
            t = tol[c] if tol is not None else tolerance(c)
        diff = float(np.abs(a - b).max()) if len(a) else 0.0
        out[c] = 0.0 if diff == 0.0 else (diff / t if t > 0 else np.inf)  # an exact column (t = 0) must match
    return out


@pytest.fixture(scope="module")
def frames():
    return pd.read_parquet(REFERENCE), reference_frame()


@pytest.mark.parametrize("run", [f"{c}/{n}" for c, n in RUNS])
def test_trace_matches_the_reference(frames, run):
    ref, now = (f[f["run"] == run].drop(columns="run").reset_index(drop=True) for f in frames)
    assert list(ref.columns) == list(now.columns) and len(ref) == len(now)
    np.testing.assert_array_equal(ref[["k", "t"]].to_numpy(), now[["k", "t"]].to_numpy())
    cols = [c for c in ref.columns if c not in ("k", "t")]
    tol = tolerances(tolerance, sensitivity(scenario(*run.split("/")), cols), cols)
    bad = {c: v for c, v in violations(ref, now, tol).items() if v > 1.0}
    assert not bad, f"columns past their tolerance (multiples of it): {bad}; tolerances: {tol}"


def test_the_sensitive_reference_runs_are_measured_sensitive():
    """The two runs whose traces differ between CPUs (case2/rcm3_n2's axial RCM error, ~5e-8 mm) are the
    ones that amplify round-off: a 1e-12 relative perturbation moves them over 10x more than it moves
    a run like case4a/qp2, whose moves stay at the direct effect of the perturbed positions (~1e-9 mm)."""
    cols = ["ercm_z", "ercm_rz"]
    sensitive = sensitivity(scenario("case2", "rcm3_n2"), cols)
    ordinary = sensitivity(scenario("case4a", "qp2"), cols)
    assert min(sensitive.values()) > 10 * max(ordinary.values()), (sensitive, ordinary)


def test_a_real_change_is_far_outside_the_tolerances(frames):
    ref = frames[0]
    ref = ref[ref["run"] == "case4a/qp2"].drop(columns="run").reset_index(drop=True)
    d = scenario("case4a", "qp2")
    d["controller"]["gains"]["K_s"] = d["controller"]["gains"]["K_s"] * (1 + 1e-6)  # one part in a million
    tr = rcmbench.run(d).trace[list(ref.columns)]
    cols = [c for c in ref.columns if c not in ("k", "t")]
    tol = tolerances(tolerance, sensitivity(scenario("case4a", "qp2"), cols), cols)
    assert max(violations(ref, tr, tol).values()) > 100.0


PATHS = Path(__file__).parents[1] / "data" / "reference_paths.parquet"
FULL_TOLERANCE = TOLERANCE + [  # the rest of the trace's columns, for the path reference
    (r"sd\d+", 1e-9),  # px, mm, deg (exact constants)
    (r"(pb|pe|pc|ptro|prcm|ptar)_[xyz]|v\d_[xyz]", 1e-9),  # mm
    (r"Rc_\d\d", 1e-12),  # rotation entries
    (r"img\d_[uv]", 1e-6),  # px
    (r"visible|solver_ok", 0.0),
]


def full_tolerance(column: str) -> float:
    for pattern, tol in FULL_TOLERANCE:
        if re.fullmatch(pattern, column):
            return tol
    raise KeyError(f"no tolerance stated for column {column}")


@pytest.fixture(scope="module")
def path_frames():
    from tests.data.make_path_reference import reference_frame as path_frame

    return pd.read_parquet(PATHS), path_frame()


@pytest.mark.parametrize("run", sorted(set(pd.read_parquet(PATHS, columns=["run"])["run"])))
def test_flexible_scope_and_latency_match_the_object_path_reference(path_frames, run):
    """Flexible scope, locked bending and latency, once run by a second step implementation: the one
    step path gives the same traces, every column within its tolerance (its floor, or SAFETY x the
    run's measured sensitivity)."""
    from tests.data.make_path_reference import scenarios

    ref, now = (f[f["run"] == run].drop(columns="run").reset_index(drop=True) for f in path_frames)
    assert list(ref.columns) == list(now.columns) and len(ref) == len(now)
    for c in ("k", "t"):
        np.testing.assert_array_equal(ref[c].to_numpy(), now[c].to_numpy())
    cols = [c for c in ref.columns if c not in ("k", "t")]
    tol = tolerances(full_tolerance, sensitivity(scenarios()[run], cols), cols)
    bad = {c: v for c, v in violations(ref, now, tol).items() if v > 1.0}
    assert not bad, f"columns past their tolerance (multiples of it): {bad}; tolerances: {tol}"
