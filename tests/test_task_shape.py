"""What `rcmbench list` says of a scenario's equality system holds: on a square system PI 1, PI 2 and QP 1
coincide while no bound is active, and the bundled line examples, whose velocity bound is active, differ."""

import numpy as np
import pytest

import rcmbench
from rcmbench.api import as_scenario
from rcmbench.config import bundled_names, load_scenario
from rcmbench.task_shape import task_shape

JOINTS = [f"q{i}" for i in range(1, 7)]
RATES = [f"dq{i}" for i in range(1, 7)]


def test_every_bundled_scenario_has_a_shape():
    for n in bundled_names("scenarios"):
        s = task_shape(load_scenario(n))
        assert s.kind in ("square", "redundant", "over-determined") and s.consequence()
    assert task_shape(load_scenario("line_qp1_rcm2")).kind == "square"
    assert task_shape(load_scenario("line_qp1_rcm2_panda")).kind == "redundant"


def _run(name: str, controller: str, joint_velocity: float | None = None):
    d = load_scenario(name).model_dump()
    d["controller"]["name"] = controller
    if joint_velocity is not None:
        d["limits"]["joint_velocity"] = joint_velocity
    return rcmbench.run(d).trace


def test_on_a_square_system_pi1_pi2_and_qp1_coincide_while_no_bound_is_active():
    runs = {c: _run("line_qp1_rcm2", c, joint_velocity=180.0) for c in ("pi1", "pi2", "qp1")}
    q = {c: tr[JOINTS].to_numpy() for c, tr in runs.items()}
    assert np.abs(q["pi1"] - q["qp1"]).max() < 1e-9 and np.abs(q["pi2"] - q["qp1"]).max() < 1e-9


@pytest.mark.parametrize("controller", ["pi1", "pi2"])
def test_an_over_determined_system_tells_the_controllers_apart(controller):
    d = load_scenario("line_qp1_rcm2").model_dump()
    d["rcm"]["n_rcm"] = 3  # 4 + 3 rows on the 6 joints
    sc = as_scenario(d)
    assert task_shape(sc).kind == "over-determined"
    other = dict(d, controller={**d["controller"], "name": controller})
    a, b = rcmbench.run(d).trace, rcmbench.run(other).trace
    n = min(len(a), len(b))  # PI 2, the RCM first, loses the target on the way (target_lost)
    assert np.abs(a[JOINTS].to_numpy()[:n] - b[JOINTS].to_numpy()[:n]).max() > 1e-4


def test_the_bundled_line_examples_differ_where_the_velocity_bound_is_active():
    pi2, qp1 = (rcmbench.run(n).trace for n in ("line_pi2_rcm2", "line_qp1_rcm2"))
    bound = np.radians(10.0)  # both files' joint_velocity [deg/s]
    assert np.abs(qp1[RATES].to_numpy()).max() <= bound * (1 + 1e-9)
    assert np.abs(pi2[RATES].to_numpy()).max() > 1.5 * bound
    assert np.degrees(np.abs(pi2[JOINTS].to_numpy() - qp1[JOINTS].to_numpy()).max()) > 0.5
