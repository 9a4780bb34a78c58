"""The same traces from an engine built with other optimisation flags.

The engine is built a second time at ``-O0`` (CMAKE_BUILD_TYPE None, no -g: compile time; daqp keeps
its own flags, cmake/daqp.cmake) into build/engine-O0, kept between runs (tests/engine_build.py). A
child process loads that module as ``rcmbench._engine`` before anything imports the installed one, runs
the reference scenarios (tests/data/make_reference.py and make_path_reference.py) and writes their
traces; this process runs the same scenarios with the installed (optimised) build. Every column agrees
within the floors of tests/sim/test_reference.py (round-off of another order of operations: the
compiler may order, inline and keep in registers otherwise, but without -ffast-math or -march it may
not change a result's value), sigma_min relative to its largest value; measured with GCC 12: every
column bitwise equal. An optimisation that changed the engine's arithmetic, or undefined behaviour
(an uninitialised value, an out-of-bounds read) that the optimiser turns into another result, shows.

Cold (the first build in a checkout) the build takes minutes on 2 cores; up to date, about a second.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tests.engine_build import ROOT, CannotBuildHere, build_engine
from tests.sim.test_reference import SIGMA_RTOL, full_tolerance, tolerance, violations

FOLDER = ROOT / "build" / "engine-O0"
FLAGS = {"CMAKE_BUILD_TYPE": "None", "CMAKE_CXX_FLAGS": "-O0", "CMAKE_C_FLAGS": "-O0"}

CHILD = """
import json, sys
from pathlib import Path
sys.path.insert(0, {root!r})
from tests.engine_build import load_engine

engine = load_engine(sys.argv[1])  # first: before anything imports the installed build
import rcmbench._engine
from tests.data import make_path_reference, make_reference

out = Path(sys.argv[2])
make_reference.reference_frame().to_parquet(out / "cases.parquet")
make_path_reference.reference_frame().to_parquet(out / "paths.parquet")
(out / "engine.json").write_text(json.dumps({{"file": rcmbench._engine.__file__, "same": rcmbench._engine is engine,
                                             "build_info": dict(engine.build_info)}}))
"""


@pytest.fixture(scope="module")
def o0_traces(tmp_path_factory):
    """(what the child says of its engine, its traces of the paper's cases, of the path reference's runs)."""
    try:
        so = build_engine(FLAGS, FOLDER)
    except CannotBuildHere as e:
        pytest.skip(str(e))
    out = tmp_path_factory.mktemp("engine-O0")
    r = subprocess.run([sys.executable, "-c", CHILD.format(root=str(ROOT)), str(so), str(out)], capture_output=True,
                       text=True, cwd=ROOT, env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1"})
    assert r.returncode == 0, r.stderr[-4000:]
    info = json.loads((out / "engine.json").read_text())
    assert Path(info["file"]) == so and info["same"], info
    return info["build_info"], pd.read_parquet(out / "cases.parquet"), pd.read_parquet(out / "paths.parquet")


@pytest.fixture(scope="module")
def optimised_traces():
    from tests.data import make_path_reference, make_reference

    return make_reference.reference_frame(), make_path_reference.reference_frame()


def test_the_child_ran_the_O0_build_and_this_process_the_optimised_one(o0_traces):
    from rcmbench import _engine

    info = o0_traces[0]
    assert "-O0" in info["cxx_flags"].split() and info["build_type"] == "None", info
    assert "-O0" not in _engine.build_info["cxx_flags"].split(), _engine.build_info
    assert {k: v for k, v in info.items() if k not in ("build_type", "cxx_flags")} == \
        {k: v for k, v in _engine.build_info.items() if k not in ("build_type", "cxx_flags")}


def _assert_same_traces(ref: pd.DataFrame, now: pd.DataFrame, floor) -> None:
    assert list(ref.columns) == list(now.columns) and len(ref) == len(now)
    np.testing.assert_array_equal(ref[["run", "k", "t"]].to_numpy(), now[["run", "k", "t"]].to_numpy())
    for run in ref["run"].unique():
        a, b = (f[f["run"] == run].drop(columns="run").reset_index(drop=True) for f in (ref, now))
        tol = {c: floor(c) for c in a.columns if c not in ("k", "t", "sigma_min")}
        bad = {c: v for c, v in violations(a, b, tol).items() if v > 1.0}
        assert not bad, f"{run}: columns past their tolerance (multiples of it; sigma_min: {SIGMA_RTOL} " \
                        f"relative): {bad}"


def test_the_O0_build_gives_the_paper_cases_traces(o0_traces, optimised_traces):
    _assert_same_traces(optimised_traces[0], o0_traces[1], tolerance)


def test_the_O0_build_gives_the_flexible_scope_and_latency_traces(o0_traces, optimised_traces):
    _assert_same_traces(optimised_traces[1], o0_traces[2], full_tolerance)
