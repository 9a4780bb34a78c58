"""The engine's Jacobians against central differences of the engine's own step.

Everything here goes through ``sim.control_step`` only: the Jacobians the engine returns at a state
``u`` against central differences of what the engine returns at ``u +- h e_i`` (tests/sim/test_step.py
compares the engine's step with the Python forms of its parts; tests/rcm/test_rcm_models.py checks the
Python forms against finite differences).

- ``bJ_b``, ``eJ_e``, ``cJ_c``: body Jacobians, twist ``[omega; v]`` in the moving frame (pinocchio's
  LOCAL frame, scene/state.py). Column i is ``[vee(R' dR/du_i); R' dp/du_i]`` with ``(p, R)`` the
  frame's pose: ``(p_b, R)``, ``(p_e, R)``, ``(p_c, R_c)``; ``cJ_c`` over the arm's joints and the
  bending angles of a flexible scope (which move {c} only: ``bJ_b`` and ``eJ_e`` have no columns for
  them, and their finite differences there must be zero).
- ``J_rcm``: the RCM model's rows are the rate of its Python form's ``row_function`` (rcm/base.py;
  what the model holds fixed over a step, such as lambda or {rcm}, frozen at the state), evaluated on
  the engine's kinematics at the perturbed states.
- ``J_t = d s / d u``: the engine's features at the same time t (the target where it was), no pixel
  noise; with the true depths only (depth "desired" and "s3" put approximate depths in ``J_s``:
  vision/features.py), which the last test shows the comparison tells apart.
"""

import numpy as np
import pytest

from rcmbench.config import ConfigError, load_scene, resolve_scene_path, validate_scenario
from rcmbench.registry import CONTROLLERS
from rcmbench.sim.simulator import Simulation
from rcmbench.variants import RCM_VARIANTS
from tests.conftest import LINE, STATIC_2DOF, scenario_dict

H = 1e-6  # the step of the central differences [rad; fraction of L_rod for lambda_3]
# Tolerances from the measured error of the central differences at H (h = 1e-5 and 1e-7 measured too:
# round-off ~ eps |f| / h dominates from 1e-6 down, truncation ~ h^2 |f'''| above). The worst error
# at H over the scenes and models below, at 11 states each (4 here):
# - kinematics (positions ~1 m, entries <= 1 m/rad): 2.2e-10 -> KIN_ATOL 5e-9 [rad/rad, m/rad];
# - J_rcm: 2e-10 on the equality rows (entries <= 0.6 m/rad); 5.6e-9 on the VFI's row D/(2 r_max),
#   whose round-off grows with the trocar's offset from the shaft over r_max, as its entries do (up
#   to ~10): 4.2e-10 of max(1, the row's largest entry) -> RCM_RTOL 1e-8 of that;
# - J_t (features ~200 px, 150 mm, 60 deg; a row's entries up to ~800 per rad): 1.4e-9 of the row's
#   largest entry (s3 and alpha; u, v 3e-10) -> J_T_RTOL 2e-8 of the row's largest entry.
# A wrong sign, frame, lever arm or column is O(1e-3 .. 1) of an entry, far above these.
KIN_ATOL = 5e-9
RCM_RTOL = 1e-8
J_T_RTOL = 2e-8
T = 0.3  # [s] the time of every step (the target on LINE, in front of the camera)
SCENES = ["default", "paper_panda", "paper_flexible"]  # the UR5, the Panda, the flexible scope (bending free)
BUNDLED = sorted(CONTROLLERS.bundled)


def _scene(name: str) -> dict:
    s = load_scene(resolve_scene_path(name, None)).model_dump(mode="json")
    if s["scope"]["kind"] == "flexible":
        s["scope"]["bending_locked"] = False
    return s


def _sim(scene: str, **over) -> Simulation:
    """A simulation on ``scene`` (target on LINE unless ``over`` says otherwise) with the first bundled
    controller that accepts the scenario (the VFI's rows need a QP, the IK a rigid scope)."""
    over = {"trajectory": LINE, "T": 2.0} | over
    for name in BUNDLED:
        try:
            return Simulation(validate_scenario(scenario_dict(scene=_scene(scene), controller=name, **over)))
        except ConfigError:
            continue
    raise AssertionError(f"no bundled controller accepts {over} on {scene}")


def _states(sim: Simulation, n: int = 3, seed: int = 5) -> list[np.ndarray]:
    """u0 and ``n`` states around it: joints +-0.05 rad, bending angles +-0.2 rad, lambda_3 + 0.01."""
    rng = np.random.default_rng(seed)
    nq, nb = sim.robot.nq, sim.nb
    out = [sim.u0.copy()]
    for _ in range(n):
        u = sim.u0.copy()
        u[:nq] += rng.uniform(-0.05, 0.05, nq)
        u[nq : nq + nb] = rng.uniform(-0.2, 0.2, nb)
        u[nq + nb :] += 0.01
        out.append(u)
    return out


def _central(f, u: np.ndarray) -> np.ndarray:
    """d f / d u by central differences of step H, one column per entry of u."""
    cols = []
    for i in range(u.size):
        d = np.zeros_like(u)
        d[i] = H
        cols.append((np.asarray(f(u + d), dtype=float) - np.asarray(f(u - d), dtype=float)) / (2 * H))
    return np.column_stack(cols)


def _vee(W: np.ndarray) -> np.ndarray:
    """The vector of the skew-symmetric part of W."""
    A = 0.5 * (W - W.T)
    return np.array([A[2, 1], A[0, 2], A[1, 0]])


FRAMES = {"b": ("p_b", "R", "bJ_b"), "e": ("p_e", "R", "eJ_e"), "c": ("p_c", "R_c", "cJ_c")}


def body_jacobian_fd(sim: Simulation, u: np.ndarray, frame: str) -> np.ndarray:
    """6 x (nq + nb): the frame's body twist ``[vee(R' dR/du_i); R' dp/du_i]`` per joint and bending angle,
    from the engine's poses at ``u +- H e_i``."""
    p, R, _ = FRAMES[frame]
    n = sim.robot.nq + sim.nb
    R0 = getattr(sim.control_step(u, T, None).kin, R)

    def pose(x):
        k = sim.control_step(np.concatenate((x, u[n:])), T, None).kin
        return np.concatenate((getattr(k, R).ravel(), getattr(k, p)))

    D = _central(pose, u[:n])
    dR, dp = D[:9].reshape(3, 3, n), D[9:]
    return np.vstack([np.column_stack([_vee(R0.T @ dR[:, :, i]) for i in range(n)]), R0.T @ dp])


@pytest.mark.parametrize("frame", sorted(FRAMES))
@pytest.mark.parametrize("scene", SCENES)
def test_the_engines_body_jacobians_are_the_rates_of_its_frames_poses(scene, frame):
    sim = _sim(scene)
    n = sim.robot.nq + sim.nb
    for u in _states(sim):
        J = np.asarray(getattr(sim.control_step(u, T, None).kin, FRAMES[frame][2]), dtype=float)
        assert J.shape == (6, n if frame == "c" else sim.robot.nq)
        J = np.hstack((J, np.zeros((6, n - J.shape[1]))))  # the bending angles do not move {b} or {e}
        np.testing.assert_allclose(J, body_jacobian_fd(sim, u, frame), rtol=0, atol=KIN_ATOL,
                                   err_msg=f"{frame}J_{frame} at u = {u}")


def _assert_rows_close(J, J_fd, rtol, what, floor=0.0):
    """|J - J_fd| <= rtol x max(floor, the row's largest |entry|), entry by entry."""
    scale = np.maximum(np.abs(J).max(axis=1, keepdims=True, initial=0.0), floor)
    err = np.abs(J - J_fd)
    assert np.all(err <= rtol * scale), f"{what}: error / (row's scale) = {(err / scale).max(axis=1)} > {rtol}"


def rcm_rows_fd(sim: Simulation, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(the engine's J_rcm at u, the central differences of the model's row function over u, on the
    engine's kinematics at ``u +- H e_i`` and the extra variables there)."""
    n = sim.robot.nq + sim.nb
    st = sim.control_step(u, T, None)
    f = sim.rcm.row_function(st.kin, st.terms)
    return np.asarray(st.terms.J, dtype=float), _central(lambda x: f(sim.control_step(x, T, None).kin, x[n:]), u)


@pytest.mark.parametrize("scene", SCENES)
@pytest.mark.parametrize("label", sorted(RCM_VARIANTS))
def test_the_engines_rcm_rows_are_the_rates_of_the_models_row_function(label, scene):
    sim = _sim(scene, rcm=RCM_VARIANTS[label])
    for u in _states(sim):
        J, J_fd = rcm_rows_fd(sim, u)
        assert J.shape == (sim.rcm.rows(sim.rcm.cfg), sim.n_u)
        _assert_rows_close(J, J_fd, RCM_RTOL, f"J_rcm of {label} at u = {u}", floor=1.0)


def task_jacobian_fd(sim: Simulation, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(the engine's J_t at u, the central differences of its features over u at the same time). The
    perturbed steps unwrap alpha against the features at u."""
    st = sim.control_step(u, T, None)
    assert not st.behind  # (in view or not: the features are the same smooth function of the vertices)
    s0 = np.asarray(st.s, dtype=float)
    return np.asarray(st.problem.J_t, dtype=float), _central(lambda x: sim.control_step(x, T, s0).s, u)


@pytest.mark.parametrize("features", ["4dof", "2dof"])
@pytest.mark.parametrize("scene", SCENES)
def test_the_engines_task_jacobian_is_the_rate_of_its_features(scene, features):
    two = {"trajectory": STATIC_2DOF} if features == "2dof" else {}  # its own target (conftest.STATIC_2DOF)
    sim = _sim(scene, features={"set": features, "depth": "true"}, **two)
    for u in _states(sim):
        J, J_fd = task_jacobian_fd(sim, u)
        assert J.shape == (sim.features.n, sim.n_u)
        _assert_rows_close(J, J_fd, J_T_RTOL, f"J_t at u = {u}")


@pytest.mark.parametrize("depth", ["desired", "s3"])
def test_an_approximate_depths_task_jacobian_is_told_apart(depth):
    """With the depths of J_s approximated (Z*, or s3's estimate) J_t is not ds/du: the comparison above
    sees it, by far more than its tolerance."""
    sim = _sim("default", features={"set": "4dof", "depth": depth})
    J, J_fd = task_jacobian_fd(sim, _states(sim)[1])  # (at u0, s3's estimate is the true depth)
    with pytest.raises(AssertionError, match="error / "):
        _assert_rows_close(J, J_fd, 1e3 * J_T_RTOL, "J_t")
