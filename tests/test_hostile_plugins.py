"""Hostile plug-ins: a module that raises, does not parse, exits, ends the process or hangs at import,
and classes with parts of the wrong type. Each is listed as unusable with why, left out of a matrix
over every method, and refused (exit 2, naming it) where a scenario or an option names it; the
commands themselves keep working (``list``, ``matrix``, ``run``, ``play``, ``sweep``, the compile
and bench plans)."""

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rcmbench
from rcmbench.plugin_probe import ENV, resolve
from rcmbench.registry import _TYPES, PluginError, Registry, check_class
from tests.fake_dist import write_dist_info

DEADLINE = 2.0  # [s] the import deadline these tests set (RCMBENCH_PLUGIN_IMPORT_SECONDS)
HEADER = {
    "controller": "from rcmbench.control.base import Controller as Base\n",
    "feature set": "from rcmbench.vision.features import FeatureSet as Base\n",
    "RCM model": "from rcmbench.rcm.base import RcmModel as Base\n",
}
GOOD = {"controller": "    label = 'ok'\n    law = staticmethod(lambda *a: None)\n",
        "feature set": "    names = ('a',)\n    units = ('px',)\n    defaults = (1.0,)\n    features = staticmethod(lambda *a: None)\n",
        "RCM model": "    label = 'ok'\n    terms = staticmethod(lambda *a: None)\n    def row_function(self, k, t):\n"
                     "        return None\n"}
# name -> (kind, module source, what the reason says); each is its own module ``hostile_<name>``
IMPORTS = {
    "raises": ("controller", "raise RuntimeError('boom at import')\n", "RuntimeError: boom at import"),
    "syntax": ("controller", "def (:\n", "SyntaxError"),
    "exits": ("controller", "import sys\nsys.exit(3)\n", "sys.exit(3)"),
    "ends": ("controller", "import os\nos._exit(7)\n", "ended the process (exit code 7)"),
    "hangs": ("controller", "import time\ntime.sleep(600)\n", f"did not finish within {DEADLINE:g} s"),
    "spins": ("feature set", "while True:\n    pass\n", f"did not finish within {DEADLINE:g} s"),
    "missing": ("RCM model", "", "cannot load hostile_missing:C: AttributeError"),
}
ATTRIBUTES = {  # name -> (kind, the class body, what the reason says)
    "names3": ("feature set", GOOD["feature set"] + "    names = 3\n", "names = 3, not a tuple of non-empty strings"),
    "units_short": ("feature set", GOOD["feature set"] + "    units = ()\n", "does not define: units"),
    "units_len": ("feature set", GOOD["feature set"] + "    units = ('px', 'mm')\n", "units not of the length of names"),
    "label5": ("controller", GOOD["controller"] + "    label = 5\n", "label = 5, not a non-empty string"),
    "bounded_yes": ("controller", GOOD["controller"] + "    bounded = 'yes'\n", "bounded = 'yes', not True or False"),
    "law3": ("controller", GOOD["controller"] + "    law = 3\n", "law = 3, not a function"),
    "nolaw": ("controller", "    label = 'x'\n", "does not define: law"),
    "noterms": ("RCM model", "    label = 'x'\n", "does not define: terms"),
    "extra_half": ("RCM model", GOOD["RCM model"] + "    extra_variables = 0.5\n", "extra_variables = 0.5, not an integer"),
}
GROUP = {"controller": "rcmbench.controllers", "feature set": "rcmbench.features", "RCM model": "rcmbench.rcm_models"}


def module_source(name: str) -> str:
    if name in IMPORTS:
        kind, body, _ = IMPORTS[name]
        return body + HEADER[kind] + "\n\nclass D(Base):\n" + GOOD[kind]  # ``missing`` has D, not C
    kind, body, _ = ATTRIBUTES[name]
    return HEADER[kind] + "\n\nclass C(Base):\n" + body


def write_plugins(folder: Path) -> None:
    """Every hostile module, plus a good controller ``fine``, as one installed distribution."""
    groups: dict[str, list[str]] = {g: [] for g in GROUP.values()}
    for name, (kind, *_rest) in {**IMPORTS, **ATTRIBUTES}.items():
        (folder / f"hostile_{name}.py").write_text(module_source(name))
        groups[GROUP[kind]].append(f"{name} = hostile_{name}:C")
    (folder / "hostile_fine.py").write_text(HEADER["controller"] + "\n\nclass C(Base):\n" + GOOD["controller"])
    groups["rcmbench.controllers"].append("fine = hostile_fine:C")
    write_dist_info(folder, "hostileplug", groups)


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(folder, environment) with the hostile distribution on the path."""
    folder = tmp_path_factory.mktemp("hostile")
    write_plugins(folder)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(folder), *sys.path]), "COLUMNS": "400", ENV: str(DEADLINE)}
    return folder, env


def rcmbench_cli(env, *args, timeout=300):
    return subprocess.run([sys.executable, "-m", "rcmbench.cli", *args], capture_output=True, text=True, env=env,
                          timeout=timeout)


@pytest.fixture(scope="module")
def listed(installed):
    t0 = time.perf_counter()
    res = rcmbench_cli(installed[1], "list")
    return res, time.perf_counter() - t0


def test_list_works_and_is_not_held_up_by_a_hanging_import(listed):
    res, seconds = listed
    assert res.returncode == 0 and "Traceback" not in res.stderr, res.stderr
    out = " ".join(res.stdout.split())
    assert "qp3" in out and "4dof" in out and "rcm2" in out and "Bundled scenarios" in out
    assert "plug-in (hostileplug)" in out.split("Plug-ins that cannot be used")[0]  # ``fine``, listed as usable
    assert seconds < 120  # two imports that never end cost their deadline (2 s each), not forever


@pytest.mark.parametrize("name", sorted({**IMPORTS, **ATTRIBUTES}))
def test_list_shows_each_unusable_plugin_with_why(listed, name):
    kind, _, why = {**IMPORTS, **ATTRIBUTES}[name]
    unusable = " ".join(listed[0].stdout.split()).split("Plug-ins that cannot be used")[1]
    assert f"{kind} '{name}'" in unusable and why in unusable


@pytest.fixture(scope="module")
def matrix_refusals(installed):
    """matrix_config over every controller, and naming each hostile controller in turn."""
    names = sorted(n for n, v in {**IMPORTS, **ATTRIBUTES}.items() if v[0] == "controller")
    script = ("import sys\nfrom rcmbench.config import ConfigError\nfrom rcmbench.sweep.pipeline import matrix_config\n"
              "print('ALL', sorted({p.controller for p in matrix_config(['line']).pairs}))\n"
              f"for n in {names!r}:\n"
              "    try:\n        matrix_config(['line'], controllers=[n])\n        print('RAN', n)\n"
              "    except ConfigError as e:\n        print('REFUSED', n, ' '.join(m for _, m in e.problems))\n")
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=installed[1], timeout=300)
    assert res.returncode == 0, res.stderr
    return {line.split()[1]: line for line in res.stdout.splitlines() if line.startswith("REFUSED")}, res.stdout


@pytest.mark.parametrize("name", sorted(n for n, v in {**IMPORTS, **ATTRIBUTES}.items() if v[0] == "controller"))
def test_the_matrix_leaves_out_each_unusable_controller_and_refuses_it_by_name(matrix_refusals, name):
    refused, out = matrix_refusals
    every = next(line for line in out.splitlines() if line.startswith("ALL"))
    assert "'qp1'" in every and "'fine'" in every and f"'{name}'" not in every
    assert name in refused and IMPORTS.get(name, ATTRIBUTES.get(name))[2] in refused[name]


def test_the_matrix_command_refuses_an_unusable_controller_with_exit_2(installed, tmp_path):
    res = rcmbench_cli(installed[1], "matrix", "--controller", "hangs", "--out", str(tmp_path / "m"))
    assert res.returncode == 2 and "Traceback" not in res.stderr and res.stderr.startswith("error:"), res.stderr
    assert "controller 'hangs'" in res.stderr and not (tmp_path / "m").exists()


def scenario_naming(tmp_path: Path, kind: str, name: str) -> Path:
    text = (Path(rcmbench.__file__).parent / "data" / "scenarios" / "line_qp1_rcm2.toml").read_text()
    text = {"controller": lambda t: t.replace('name = "qp1"', f'name = "{name}"'),
            "RCM model": lambda t: t.replace('model = "rcm2"', f'model = "{name}"'),
            "feature set": lambda t: t.replace('set = "4dof"', f'set = "{name}"')}[kind](text)
    assert name in text
    f = tmp_path / f"uses_{name}.toml"
    f.write_text(text)
    return f


@pytest.mark.parametrize("command, name", [("play", "raises"), ("play", "names3"), ("play", "noterms"),
                                           ("run", "syntax"), ("run", "spins"), ("run", "extra_half")])
def test_a_scenario_naming_an_unusable_plugin_is_refused_with_exit_2(installed, tmp_path, command, name):
    kind, _, why = {**IMPORTS, **ATTRIBUTES}[name]
    f = scenario_naming(tmp_path, kind, name)
    extra = ["--no-browser", "--port", "0"] if command == "play" else []
    res = rcmbench_cli(installed[1], command, str(f), "--out", str(tmp_path / "out"), *extra)
    assert res.returncode == 2 and "Traceback" not in res.stderr and res.stderr.startswith("error:"), res.stderr
    assert f"{kind} '{name}'" in " ".join(res.stderr.split()) and why in " ".join(res.stderr.split())
    assert not (tmp_path / "out").exists()


def test_play_help_works_with_hostile_plugins_installed(installed):
    res = rcmbench_cli(installed[1], "play", "--help")
    assert res.returncode == 0 and "Drive a live simulation" in res.stdout, res.stderr


@pytest.mark.parametrize("name", sorted({**IMPORTS, **ATTRIBUTES}))
def test_the_registry_contains_each_failure_in_process(installed, monkeypatch, name):
    """A registry given the hostile path: ``broken()`` names it with why, a lookup raises PluginError
    (a ValueError: the config layer refuses it as bad input), and neither raises anything else."""
    folder, _ = installed
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.setenv(ENV, str(DEADLINE))
    kind, _, why = {**IMPORTS, **ATTRIBUTES}[name]
    reg = Registry(kind, {})
    reg[name] = f"hostile_{name}:C"
    t0 = time.perf_counter()
    assert why in reg.broken()[name]
    with pytest.raises(PluginError, match=f"{kind} '{name}'"):
        reg[name]
    assert time.perf_counter() - t0 < 60
    assert f"hostile_{name}" not in sys.modules or name in ATTRIBUTES  # a failed import is not left behind


def test_a_bad_import_deadline_setting_is_said_for_each_plugin(tmp_path, monkeypatch):
    (tmp_path / "hostile_fine_copy.py").write_text(HEADER["controller"] + "\n\nclass C(Base):\n" + GOOD["controller"])
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv(ENV, "soon")
    reg = Registry("controller", {})
    reg["fine_unprobed"] = "hostile_fine_copy:C"
    assert "RCMBENCH_PLUGIN_IMPORT_SECONDS='soon' is not a number of seconds > 0" in reg.broken()["fine_unprobed"]


class _Hostile:
    """A value whose every use raises."""

    def __bool__(self):
        raise RuntimeError("no bool")

    def __len__(self):
        raise RuntimeError("no len")

    def __iter__(self):
        raise RuntimeError("no iter")

    def __repr__(self):
        raise RuntimeError("no repr")


ODD = st.one_of(st.none(), st.booleans(), st.integers(-3, 3), st.floats(allow_nan=True), st.text(max_size=4),
                st.just(_Hostile()), st.just(len), st.just(staticmethod(lambda *a: None)),
                st.lists(st.one_of(st.text(max_size=3), st.floats(), st.integers(), st.none()), max_size=3).map(tuple),
                st.sets(st.text(max_size=3), max_size=2))


@settings(max_examples=150, deadline=None, derandomize=True, database=None)
@given(kind=st.sampled_from(sorted(_TYPES)), data=st.data())
def test_any_attribute_values_are_accepted_or_refused_with_a_plugin_error(kind, data):
    """Classes with random values for their interface's parts: ``check_class`` accepts them (and then
    what ``rcmbench list`` shows of them works) or raises PluginError, never anything else."""
    base = {"controller": "rcmbench.control.base:Controller", "feature set": "rcmbench.vision.features:FeatureSet",
            "RCM model": "rcmbench.rcm.base:RcmModel"}[kind]
    attrs = data.draw(st.dictionaries(st.sampled_from(sorted(_TYPES[kind])), ODD, min_size=1, max_size=4))
    cls = type("Fuzzed", (resolve(base),), dict(attrs))
    try:
        check_class(kind, "fuzzed", cls)
    except PluginError as e:
        assert "'fuzzed'" in str(e)
        return
    if kind == "feature set":
        assert ", ".join(f"{n} [{u}]" for n, u in zip(cls.names, cls.units)) and len(cls.bands(True)) == len(cls.names)
        assert len(cls.axis_labels()) == len(cls.names) == len(cls.defaults)
    else:
        assert isinstance(cls.label, str) and cls.label.strip()


def test_bench_and_the_playground_plan_around_unusable_plugins(installed):
    """``rcmbench bench`` enumerates every pair, the playground every controller it offers: the
    unusable plug-ins are left out or refused with why, the usable one (``fine``) kept."""
    script = ("from rcmbench.bench import pair_scenarios\n"
              "from rcmbench.viewer.playground import refusals\n"
              "print('BENCH', sorted({c for _, c, _ in pair_scenarios()}))\n"
              "for name, why in refusals('rcm2').items():\n    print('PLAY', name, ' '.join(why.split()))\n")
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=installed[1], timeout=300)
    assert res.returncode == 0 and "Traceback" not in res.stderr, res.stderr
    bench = next(line for line in res.stdout.splitlines() if line.startswith("BENCH"))
    assert "'fine'" in bench and "'qp3'" in bench
    broken = {n: v[2] for n, v in {**IMPORTS, **ATTRIBUTES}.items() if v[0] == "controller"}
    assert not [n for n in broken if f"'{n}'" in bench]
    refused = {line.split()[1]: line for line in res.stdout.splitlines() if line.startswith("PLAY")}
    assert "fine" not in refused and "qp1" not in refused
    assert all(n in refused and why in refused[n] for n, why in broken.items()), refused


def test_a_sweep_file_naming_an_unusable_controller_is_refused_with_exit_2(installed, tmp_path):
    f = tmp_path / "sweep.toml"
    f.write_text('name = "h"\nseed = 1\nrepetitions = 1\nmotions = ["static_2dof"]\n'
                 'pairs = [{rcm = "RCM 2", controller = "exits"}]\ngrid = {image_noise_px = [0.0]}\noverrides = {T = 0.5}\n')
    res = rcmbench_cli(installed[1], "sweep", str(f), "--out", str(tmp_path / "out"), "--workers", "1")
    assert res.returncode == 2 and "Traceback" not in res.stderr and res.stderr.startswith("error:"), res.stderr
    assert "controller 'exits'" in res.stderr and IMPORTS["exits"][2] in res.stderr
    assert not (tmp_path / "out").exists()


def test_an_equality_controller_with_the_vfi_is_refused_for_that_reason_beside_broken_plugins(installed, tmp_path):
    """With unusable controller plug-ins installed, pairing the VFI with PI 1 is refused for what it is (PI 1 takes
    equalities only; the list of those that accept inequalities leaves the unusable out), not with a plug-in's error."""
    text = (Path(rcmbench.__file__).parent / "data" / "scenarios" / "line_qp1_rcm2.toml").read_text()
    text = text.replace('name = "qp1"', 'name = "pi1"').replace('model = "rcm2"\nn_rcm = 2\nclosed_loop = true',
                                                                 'model = "vfi"\nr_max = 1.0\neta = 1.0')
    f = tmp_path / "vfi_pi1.toml"
    f.write_text(text)
    res = rcmbench_cli(installed[1], "run", str(f), "--out", str(tmp_path / "out"))
    err = " ".join(res.stderr.split())
    assert res.returncode == 2 and "controller 'pi1' takes equalities only" in err, err
    assert "controllers that accept inequalities: qp1, qp2, qp3" in err, err
