"""Compiled kernels: compiled on first use, cached, and dropped only when a module with compiled code changes."""

import os
import subprocess
import sys

import pytest

from rcmbench.jit import PACKAGE, Kernel, compiled_sources, drop_stale_caches, kernel, specialize


def _package(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub" / "__pycache__").mkdir(parents=True)
    (pkg / "a.py").write_text("x = 1\n")  # no compiled code
    (pkg / "sub" / "b.py").write_text("from rcmbench.jit import kernel\n\n@kernel\ndef f(x):\n    return x\n")
    cache = [pkg / "sub" / "__pycache__" / "b.f-1.py311.nbi", pkg / "sub" / "__pycache__" / "b.f-1.py311.1.nbc"]
    for c in cache:
        c.write_bytes(b"compiled")
    return pkg, pkg / "__pycache__" / "stamp", cache


def _touch(f, text):
    f.write_text(text)
    os.utime(f, ns=(f.stat().st_atime_ns, f.stat().st_mtime_ns + 10**9))


def test_caches_survive_while_the_sources_are_unchanged(tmp_path):
    pkg, stamp, cache = _package(tmp_path)
    assert drop_stale_caches(pkg, stamp)  # no stamp yet: unknown provenance, dropped
    for c in cache:
        c.write_bytes(b"compiled")
    assert not drop_stale_caches(pkg, stamp)
    assert all(c.exists() for c in cache)


def test_editing_a_module_without_compiled_code_recompiles_nothing(tmp_path):
    pkg, stamp, cache = _package(tmp_path)
    drop_stale_caches(pkg, stamp)
    for c in cache:
        c.write_bytes(b"compiled")
    _touch(pkg / "a.py", "x = 3  # a comment\n")
    assert not drop_stale_caches(pkg, stamp)
    assert all(c.exists() for c in cache)


def test_changing_a_module_with_compiled_code_drops_every_cache(tmp_path):
    pkg, stamp, cache = _package(tmp_path)
    drop_stale_caches(pkg, stamp)
    for c in cache:
        c.write_bytes(b"compiled")
    _touch(pkg / "sub" / "b.py", (pkg / "sub" / "b.py").read_text() + "# changed\n")
    assert drop_stale_caches(pkg, stamp)
    assert not any(c.exists() for c in cache)
    assert (pkg / "sub" / "b.py").exists()  # sources untouched


def test_every_module_that_makes_kernels_counts_as_one_with_compiled_code():
    """A module whose kernels the fingerprint missed would keep stale callers' caches after an edit."""
    import importlib

    def module_name(f):
        return f.relative_to(PACKAGE.parent).with_suffix("").as_posix().replace("/", ".").removesuffix(".__init__")

    listed = {module_name(f) for f in compiled_sources()}
    makers = set()  # the modules whose code the package's kernels compile
    for f in sorted(PACKAGE.rglob("*.py")):
        module = importlib.import_module(module_name(f))
        makers |= {v.py_func.__module__ for v in vars(module).values() if isinstance(v, Kernel)}
    assert "rcmbench.control.rows" in makers  # the QPs' joined laws: made by specialize, not by a decorator
    assert makers <= listed, makers - listed


def test_a_kernel_compiles_on_first_call_and_binds_its_callees():
    @kernel
    def double(x):
        return 2.0 * x

    assert isinstance(double, Kernel) and double._dispatcher is None
    assert double(1.5) == 3.0
    assert double._dispatcher is not None


def test_a_specialized_function_is_named_by_its_suffix_or_its_name_exactly_one():
    def scaled(x):
        return factor * x  # noqa: F821 - a placeholder, bound by specialize

    by_suffix = specialize(scaled, "three", compiled=False, factor=3.0)
    by_name = specialize(scaled, name="four_times", compiled=False, factor=4.0)
    assert (by_suffix.__name__, by_suffix(2.0)) == ("scaled__three", 6.0)
    assert (by_name.__name__, by_name(2.0)) == ("four_times", 8.0)
    for args, kw in (((), {}), (("three",), {"name": "four_times"})):
        with pytest.raises(TypeError, match="a suffix or a name, exactly one"):
            specialize(scaled, *args, compiled=False, factor=1.0, **kw)


def test_a_specialized_kernel_with_a_plugin_part_is_named_by_that_parts_source(tmp_path, monkeypatch):
    import importlib

    from rcmbench.control import rows

    monkeypatch.syspath_prepend(str(tmp_path))
    names = []
    for body in ("return u", "return 2.0 * u", "return u"):
        (tmp_path / "my_forms.py").write_text(f"from rcmbench.jit import kernel\n\n@kernel\ndef form(u):\n    {body}\n")
        sys.modules.pop("my_forms", None)
        mod = importlib.import_module("my_forms")
        law = specialize(rows.either_rows, "my_law", equality_form=mod.form, inequality_form=mod.form)
        outer = specialize(rows.either_rows, "outer", equality_form=law, inequality_form=rows.either_rows)
        names.append((law.py_func.__name__, outer.py_func.__qualname__))
    sys.modules.pop("my_forms", None)
    assert names[0] == names[2] and names[0] != names[1]  # the plug-in's source, not the time it was loaded
    assert all(n.startswith("either_rows__my_law__") and o.startswith("either_rows__outer__") for n, o in names)
    assert {o.rsplit("__", 1)[1] for _, o in names[:2]} == {n.rsplit("__", 1)[1] for n, _ in names[:2]}
    bundled = specialize(rows.either_rows, "mine", equality_form=rows.either_rows, inequality_form=rows.either_rows)
    assert bundled.py_func.__name__ == "either_rows__mine"  # the package's own parts: its caches are dropped on change


def test_an_edit_of_rcmbench_reaches_a_plugins_kernel_that_calls_it_in_the_next_process(tmp_path):
    """A plug-in's kernel links the rcmbench kernels it calls: after an edit of one of those (here in
    a copy of the package), the next process computes with the edited code, not a stale cache."""
    import shutil

    site, plug = tmp_path / "site", tmp_path / "plug"
    shutil.copytree(PACKAGE, site / "rcmbench", ignore=shutil.ignore_patterns("__pycache__"))
    plug.mkdir()
    (plug / "my_plugin.py").write_text(
        "import numpy as np\nfrom rcmbench.jit import kernel\nfrom rcmbench.control.linalg import minus_weighted\n\n\n"
        "@kernel\ndef effort(x):\n    return minus_weighted(np.zeros(1), x, x)\n")
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "NUMBA_DISABLE_JIT")}
    # the copy first, then this interpreter's path without the source tree; -S: no .pth files run, so the
    # editable install's import hook (scikit-build-core's, which maps rcmbench to the source tree) stays out
    source = str(PACKAGE.parent)
    env["PYTHONPATH"] = os.pathsep.join([str(site), str(plug)] + [p for p in sys.path if p and p != source])
    code = "import numpy as np, my_plugin; print(my_plugin.effort(np.ones(1))[0])"

    def run() -> str:
        return subprocess.run([sys.executable, "-S", "-c", code], env=env, capture_output=True, text=True,
                              check=True).stdout.strip()

    assert run() == "-2.0"  # f - 2 w u
    linalg = site / "rcmbench" / "control" / "linalg.py"
    linalg.write_text(linalg.read_text().replace("f[i] -= 2.0 * w[i] * u[i]", "f[i] -= 3.0 * w[i] * u[i]"))
    assert run() == "-3.0"


def test_importing_the_models_and_validating_loads_no_compiler_kinematics_or_solver():
    code = (
        "import sys\n"
        "from rcmbench.config import load_scenario\n"
        "from rcmbench.registry import CONTROLLERS, FEATURE_SETS, RCM_MODELS\n"
        "load_scenario('line_qp1_rcm2')\n"
        "[RCM_MODELS[k] for k in RCM_MODELS]; [CONTROLLERS[k] for k in CONTROLLERS]; [FEATURE_SETS[k] for k in FEATURE_SETS]\n"
        "print(sorted(m for m in ('numba', 'llvmlite', 'pinocchio', 'daqp') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_numba_disabled_gives_the_compiled_traces_to_round_off(tmp_path):
    """The documented debugging mode (NUMBA_DISABLE_JIT=1: every kernel as plain Python) computes the same runs."""
    import pandas as pd

    import rcmbench
    from rcmbench.cases import bundled_cases
    from tests.sim.test_reference import violations

    runs = [("case4a", "qp1"), ("case4a", "qp3"), ("case4a", "pi2"), ("case4a", "ik"), ("case5", "rcm3_free")]
    code = (
        "import sys, rcmbench\n"
        "from rcmbench.cases import bundled_cases\n"
        "cases = {c.id: c for c in bundled_cases()}\n"
        f"for cid, name in {runs!r}:\n"
        "    d = cases[cid].scenarios[name].model_dump(); d['T'] = 1.0\n"
        f"    rcmbench.run(d).trace.to_parquet({str(tmp_path)!r} + f'/{{cid}}_{{name}}.parquet')\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, env=dict(os.environ, NUMBA_DISABLE_JIT="1"), timeout=600)
    cases = {c.id: c for c in bundled_cases()}
    cols = ["ercm_x", "ercm_y", "ercm_z", "ercm_rx", "ercm_ry", "ercm_rz", "d_pivot", "lam", "dlam", "sigma_min"]
    for cid, name in runs:
        d = cases[cid].scenarios[name].model_dump()
        d["T"] = 1.0
        compiled = rcmbench.run(d).trace
        interpreted = pd.read_parquet(tmp_path / f"{cid}_{name}.parquet")
        use = [c for c in compiled.columns if c in cols or (c[0] in "qs" and c[1:].isdigit()) or c.startswith("dq")]
        worst = violations(compiled[use], interpreted[use])
        assert max(worst.values()) <= 1.0, (cid, name, {k: v for k, v in worst.items() if v > 1.0})


@pytest.mark.parametrize("command, text", [
    ("sweep", 'name = "s"\nmotions = ["line"]\n[[pairs]]\nrcm = "RCM 9"\ncontroller = "qp1"\n'),
    ("run", 'name = "s"\nT = -1.0\n'),
])
def test_a_refused_input_file_loads_no_compiler_kinematics_or_solver(tmp_path, command, text):
    """Bad input is refused (exit 2) before the simulation's modules are imported: at once."""
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    code = (
        "import sys\n"
        "from rcmbench.cli import app\n"
        "try:\n"
        f"    app([{command!r}, {str(bad)!r}, '--out', {str(tmp_path / 'o')!r}], prog_name='rcmbench')\n"
        "except SystemExit as e:\n"
        "    print(e.code, sorted(m for m in ('numba', 'llvmlite', 'pinocchio', 'daqp') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.stdout.strip().splitlines()[-1] == "2 []", out.stdout + out.stderr
