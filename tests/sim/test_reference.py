"""Results unchanged: today's traces agree with the stored pre-optimisation reference to 1e-9."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tests.data.make_reference import RUNS, reference_frame

REFERENCE = Path(__file__).parents[1] / "data" / "reference_traces.parquet"


@pytest.fixture(scope="module")
def frames():
    return pd.read_parquet(REFERENCE), reference_frame()


@pytest.mark.parametrize("run", [f"{c}/{n}" for c, n in RUNS])
def test_trace_matches_the_reference(frames, run):
    ref, now = (f[f["run"] == run].drop(columns="run").reset_index(drop=True) for f in frames)
    assert list(ref.columns) == list(now.columns) and len(ref) == len(now)
    a, b = ref.to_numpy(dtype=float), now.to_numpy(dtype=float)
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
    a, b = np.nan_to_num(a), np.nan_to_num(b)  # NaN positions are equal (checked above)
    scale = np.maximum(1.0, np.abs(a).max(axis=0))
    assert (np.abs(a - b) / scale).max() <= 1e-9
