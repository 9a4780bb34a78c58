"""Results unchanged: today's traces agree with the stored reference within stated physical tolerances.

The reference (``tests/data/reference_traces.parquet``) was made before the performance work; every
refactor since is checked against it column by column, in each column's own unit. Round-off of a
different (but equivalent) order of operations is ~1e-12 in these units; a real change of the
model, the controller or the scene is many orders above the tolerances (the last test shows one).
"""

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import rcmbench
from tests.data.make_reference import RUNS, reference_frame, scenario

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


def tolerance(column: str) -> float:
    for pattern, tol in TOLERANCE:
        if re.fullmatch(pattern, column):
            return tol
    raise KeyError(f"no tolerance stated for column {column}")


def violations(ref: pd.DataFrame, now: pd.DataFrame) -> dict[str, float]:
    """Per column, how far past its tolerance the worst step is (ratio > 1 fails); NaN placement must match."""
    out = {}
    for c in ref.columns:
        if c in ("run", "k", "t"):
            continue
        a, b = ref[c].to_numpy(float), now[c].to_numpy(float)
        if not np.array_equal(np.isnan(a), np.isnan(b)):
            out[c] = np.inf
            continue
        a, b = np.nan_to_num(a), np.nan_to_num(b)
        tol = SIGMA_RTOL * max(1.0, np.abs(a).max()) if c == "sigma_min" else tolerance(c)
        out[c] = float(np.abs(a - b).max() / tol)
    return out


@pytest.fixture(scope="module")
def frames():
    return pd.read_parquet(REFERENCE), reference_frame()


@pytest.mark.parametrize("run", [f"{c}/{n}" for c, n in RUNS])
def test_trace_matches_the_reference(frames, run):
    ref, now = (f[f["run"] == run].drop(columns="run").reset_index(drop=True) for f in frames)
    assert list(ref.columns) == list(now.columns) and len(ref) == len(now)
    np.testing.assert_array_equal(ref[["k", "t"]].to_numpy(), now[["k", "t"]].to_numpy())
    bad = {c: v for c, v in violations(ref, now).items() if v > 1.0}
    assert not bad, f"columns past their tolerance (multiples of it): {bad}"


def test_a_real_change_is_far_outside_the_tolerances(frames):
    ref = frames[0]
    ref = ref[ref["run"] == "case4a/qp2"].drop(columns="run").reset_index(drop=True)
    d = scenario("case4a", "qp2")
    d["controller"]["gains"]["K_s"] = d["controller"]["gains"]["K_s"] * (1 + 1e-6)  # one part in a million
    tr = rcmbench.run(d).trace[list(ref.columns)]
    assert max(violations(ref, tr).values()) > 100.0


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
    step path gives the same traces, every column within its tolerance."""
    ref, now = (f[f["run"] == run].drop(columns="run").reset_index(drop=True) for f in path_frames)
    assert list(ref.columns) == list(now.columns) and len(ref) == len(now)
    bad = {}
    for c in ref.columns:
        if c in ("k", "t"):
            np.testing.assert_array_equal(ref[c].to_numpy(), now[c].to_numpy())
            continue
        a, b = ref[c].to_numpy(float), now[c].to_numpy(float)
        if not np.array_equal(np.isnan(a), np.isnan(b)):
            bad[c] = "NaN placement"
            continue
        a, b = np.nan_to_num(a), np.nan_to_num(b)
        tol = SIGMA_RTOL * max(1.0, np.abs(a).max()) if c == "sigma_min" else full_tolerance(c)
        if np.abs(a - b).max() > tol:
            bad[c] = float(np.abs(a - b).max())
    assert not bad, f"columns past their tolerance: {bad}"
