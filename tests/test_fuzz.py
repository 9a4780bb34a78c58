"""Fuzzing the input files: mutated scenarios, scenes and sweeps never give a traceback or a hang.

Each example is a bundled file mutated by hypothesis (a value of the wrong type, NaN, infinities,
huge numbers, a deleted or an unknown key, deep nesting, random or damaged bytes), handed to the
CLI. Allowed outcomes: exit 2 with an error message and nothing written, or a run (exit 0 or 1)
whose run.json records how it ended.
"""

import json
import math
import time
import tomllib
from pathlib import Path

import pytest

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from rcmbench.cli import app
from rcmbench.config import bundled_dir

runner = CliRunner()
SCENARIO = tomllib.loads((bundled_dir("scenarios") / "line_qp1_rcm2.toml").read_text())
SCENE = tomllib.loads((bundled_dir("scenes") / "default.toml").read_text())
SWEEP = {"name": "fuzz", "seed": 1, "repetitions": 1, "motions": ["static_2dof"],
         "pairs": [{"rcm": "RCM 2", "controller": "qp1"}], "grid": {"image_noise_px": [0.0, 1.0]}, "overrides": {"T": 0.5}}
SECONDS = 240  # a bound on one example, far above any accepted run: a hang, not a speed figure


def to_toml(d: dict) -> str:
    """A mapping as TOML, every table inline (enough for any value the fuzzer makes)."""

    def value(v) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, int):
            return str(v)
        if isinstance(v, float):
            return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{json.dumps(k)} = {value(x)}" for k, x in v.items()) + " }"
        raise TypeError(type(v))

    return "".join(f"{json.dumps(k)} = {value(v)}\n" for k, v in d.items())


def paths(d, prefix=()):
    for k, v in (d.items() if isinstance(d, dict) else enumerate(d)):
        yield prefix + (k,)
        if isinstance(v, (dict, list)):
            yield from paths(v, prefix + (k,))


SCALARS = st.one_of(
    st.booleans(), st.integers(-(10**20), 10**20), st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1.5, 1e-300, 1e300, float("nan"), float("inf"), 10**7, "10", "yes", "", "rcm9"]),
    st.text(max_size=12),
)
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(st.text(max_size=6), inner, max_size=3)), max_leaves=8)


@st.composite
def mutated(draw, base: dict) -> bytes:
    """``base`` (a mapping) mutated a few times, as TOML bytes; or damaged or random bytes."""
    kind = draw(st.sampled_from(["tree"] * 6 + ["bytes", "damaged"]))
    if kind == "bytes":
        return draw(st.binary(max_size=2048))
    doc = json.loads(json.dumps(base))
    for _ in range(draw(st.integers(1, 3))):
        where = draw(st.sampled_from(list(paths(doc))))
        parent = doc
        for k in where[:-1]:
            parent = parent[k]
        op = draw(st.sampled_from(["replace", "replace", "delete", "insert", "nest"]))
        if op == "replace":
            parent[where[-1]] = draw(VALUES)
        elif op == "delete":
            del parent[where[-1]]
        elif op == "insert" and isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=8))] = draw(VALUES)
        elif op == "nest":
            v = parent[where[-1]]
            for _ in range(draw(st.integers(1, 60))):
                v = [v] if draw(st.booleans()) else {"a": v}
            parent[where[-1]] = v
        if not doc:
            break
    text = to_toml(doc).encode("utf-8", errors="surrogatepass")
    if kind == "damaged" and text:
        cut = draw(st.integers(0, len(text)))
        text = text[:cut] + draw(st.binary(max_size=8)) + text[cut:]
    return text


def check(tmp_path, command: str, data: bytes, *extra: str) -> None:
    f = tmp_path / "input.toml"
    f.write_bytes(data)
    out = tmp_path / "out"
    t0 = time.perf_counter()
    res = runner.invoke(app, [command, str(f), "--out", str(out), *extra])
    assert time.perf_counter() - t0 < SECONDS
    assert res.exception is None or isinstance(res.exception, SystemExit), (repr(res.exception), data[:300])
    assert "Traceback" not in res.output
    if res.exit_code == 2:
        assert "error:" in res.output, res.output
        assert not out.exists(), "a refused file left output behind"
        return
    assert res.exit_code in (0, 1), res.output
    record = out / "run.json" if command == "run" else out / "sweep.json"
    assert record.is_file(), res.output
    if command == "run":
        assert json.loads(record.read_text())["termination"]["reason"]


FUZZ = settings(max_examples=60, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow, HealthCheck.data_too_large])


@FUZZ
@given(data=mutated(SCENARIO))
def test_mutated_scenario_files(tmp_path_factory, data):
    check(tmp_path_factory.mktemp("scenario"), "run", data)


@FUZZ
@given(data=mutated(SCENE))
def test_mutated_scene_files(tmp_path_factory, data):
    d = tmp_path_factory.mktemp("scene")
    (d / "scene.toml").write_bytes(data)
    scenario = dict(SCENARIO, scene="scene.toml")
    check(d, "run", to_toml(scenario).encode())


@settings(FUZZ, max_examples=30)
@given(data=mutated(SWEEP))
def test_mutated_sweep_files(tmp_path_factory, data):
    check(tmp_path_factory.mktemp("sweep"), "sweep", data, "--workers", "1")


HOSTILE_TOML = {  # what each file is, and a word of its refusal
    "a dotted key of 100 000 parts (200 kB)": (".".join(["a"] * 100_000) + " = 1\n", "dotted key"),
    "a dotted key of quoted parts": (".".join(['"a"'] * 50_000) + " = 1\n", "dotted key"),
    "a table header of 17 parts": ("[" + ".".join("abcdefghijklmnopq") + "]\nx = 1\n", "dotted key"),
    "arrays nested 300 000 deep": ("x = " + "[" * 300_000 + "]" * 300_000 + "\n", "nested deeper"),
    "inline tables nested 100 000 deep": ("x = " + "{a = " * 100_000 + "1" + "}" * 100_000 + "\n", "nested deeper"),
    "20 000 keys": ("".join(f"k{i} = 1\n" for i in range(20_000)), "key/value pairs"),
}


@pytest.mark.parametrize("what", HOSTILE_TOML)
@pytest.mark.parametrize("command", ["run", "sweep"])
def test_a_hostile_toml_file_is_refused_before_it_is_parsed(tmp_path, what, command):
    """Refused within a second (a bound on the parse, which took > 100 s and 6 GB for a 200 kB
    dotted key), with one line naming why, and nothing written."""
    text, word = HOSTILE_TOML[what]
    f = tmp_path / "input.toml"
    f.write_text(text)
    t0 = time.perf_counter()
    res = runner.invoke(app, [command, str(f), "--out", str(tmp_path / "out")])
    assert time.perf_counter() - t0 < 1.0
    assert res.exit_code == 2 and "Traceback" not in res.output, res.output
    assert res.output.startswith("error:") and word in res.output, res.output
    assert not (tmp_path / "out").exists()


def test_strings_and_comments_do_not_count_as_keys_or_nesting():
    from rcmbench.config import MAX_DEPTH, MAX_KEYS
    from rcmbench.toml_scan import scan

    deep = ".".join(["a"] * 40)
    text = (f'x = "{deep} = [[[[[[[[[[[[[[[[[[[[" # {deep} {{{{{{{{{{{{{{{{{{{{{{\n'
            f"y = '{deep}'\nz = \"\"\"\n{deep} = 1\n\\\"\"\" {deep}\n\"\"\"\nw = '''{deep}'''\n"
            "[a.b.c]\nd.e = 1.5\nt = 1979-05-27T07:32:00.999\n")
    assert scan(text, MAX_DEPTH, MAX_KEYS) is None and tomllib.loads(text)["z"].count(deep) == 2
    assert "line 3" in scan("a = 1\n\nb." + deep + " = 2\n", MAX_DEPTH, MAX_KEYS)


def _urdf_scene(tmp_path, change) -> Path:
    """A scene on the UR5's URDF read as a user's (``model = "urdf"``), its XML changed by ``change``."""
    import xml.etree.ElementTree as ET

    from rcmbench.robot_files import urdf_path

    tree = ET.parse(urdf_path("ur5"))
    change(tree.getroot())
    tree.write(tmp_path / "arm.urdf")
    scene = json.loads(json.dumps(SCENE))
    scene["robot"].update(model="urdf", urdf=str(tmp_path / "arm.urdf"), flange="tool0")
    (tmp_path / "scene.toml").write_text(to_toml(scene))
    f = tmp_path / "scenario.toml"
    f.write_text(to_toml(dict(SCENARIO, scene="scene.toml")))
    return f


def _set(tag: str, name: str, child: str | None, attr: str, value: str):
    def change(root):
        elem = next(e for e in root.findall(tag) if e.get("name") == name)
        target = elem.find(child) if child else elem
        if target is None:
            target = elem.makeelement(child, {})
            elem.append(target)
        target.set(attr, value)
    return change


def _drop(tag: str, name: str):
    def change(root):
        root.remove(next(e for e in root.findall(tag) if e.get("name") == name))
    return change


HOSTILE_URDF = {
    "an infinite axis": (_set("joint", "shoulder_pan_joint", "axis", "xyz", "inf 0 1"), "joint 'shoulder_pan_joint' axis xyz"),
    "a zero axis": (_set("joint", "elbow_joint", "axis", "xyz", "0 0 0"), "joint 'elbow_joint' axis xyz"),
    "an axis of two numbers": (_set("joint", "elbow_joint", "axis", "xyz", "0 1"), "joint 'elbow_joint' axis xyz"),
    "a NaN origin": (_set("joint", "elbow_joint", "origin", "xyz", "nan 0 0.425"), "joint 'elbow_joint' origin xyz"),
    "a word in an origin": (_set("joint", "elbow_joint", "origin", "rpy", "0 half 0"), "joint 'elbow_joint' origin rpy"),
    "a NaN limit": (_set("joint", "wrist_1_joint", "limit", "lower", "nan"), "joint 'wrist_1_joint' limit lower"),
    "an infinite inertia": (_set("link", "forearm_link", "inertial/inertia", "ixx", "inf"),
                            "link 'forearm_link' inertial inertia ixx"),
    "a missing parent link": (_set("joint", "elbow_joint", "parent", "link", "no_such_link"),
                              "joint 'elbow_joint' parent link 'no_such_link'"),
    "a missing child link": (_drop("link", "forearm_link"), "child link 'forearm_link'"),
    "a link with two parents": (_set("joint", "elbow_joint", "child", "link", "shoulder_link"), "already the child"),
    "a cycle": (_set("joint", "shoulder_pan_joint", "parent", "link", "forearm_link"), "cycle"),
}


@pytest.mark.parametrize("what", HOSTILE_URDF)
def test_a_hostile_urdf_is_refused_naming_its_element(tmp_path, what):
    change, word = HOSTILE_URDF[what]
    f = _urdf_scene(tmp_path, change)
    res = runner.invoke(app, ["run", str(f), "--out", str(tmp_path / "out")])
    assert res.exit_code == 2 and "Traceback" not in res.output, res.output
    assert res.output.startswith("error:") and word in res.output, res.output
    assert not (tmp_path / "out").exists()


def test_the_unchanged_urdf_read_as_a_users_is_accepted(tmp_path):
    from rcmbench.config import load_scenario

    assert load_scenario(_urdf_scene(tmp_path, lambda root: None)).scene.robot.model == "urdf"
