"""IK: the camera twist under a perfectly held RCM, mapped to the connector, then to joints.

Rigid scopes only, open loop (Zhou 2025). With ``L_in = (1 - lambda) L_rod``:

1. the camera twist ``cV_c = [omega; v]`` is restricted to ``omega_x = -v_y / L_in``,
   ``omega_y = v_x / L_in`` (so ``rcm_v_x = rcm_v_y = 0``); its free part
   ``xi = [omega_z, v_x, v_y, v_z]`` solves ``(J_s M) xi = s_dot_des`` (pseudoinverse);
2. ``bV_b = [[I, 0], [[b_p_c]x, I]] cV_c`` with ``b_p_c = [0, 0, L_rod]`` (paper Eq. vc2vb);
3. ``Theta_dot = bJ_b^+ bV_b`` (the arm's inverse differential kinematics, undamped).
"""

from __future__ import annotations

import numpy as np

from rcmbench.control.base import ControlProblem, ControlResult, Controller
from rcmbench.control.linalg import pinv
from rcmbench.spatial import skew


def constrained_twist_basis(L_in: float) -> np.ndarray:
    """M (6x4): cV_c = M [omega_z, v_x, v_y, v_z] with the RCM held at depth L_in [m]."""
    M = np.zeros((6, 4))
    M[2, 0] = 1.0  # omega_z
    M[1, 1], M[3, 1] = 1.0 / L_in, 1.0  # v_x -> omega_y = v_x / L_in
    M[0, 2], M[4, 2] = -1.0 / L_in, 1.0  # v_y -> omega_x = -v_y / L_in
    M[5, 3] = 1.0  # v_z
    return M


def camera_to_connector(L_rod: float) -> np.ndarray:
    """6x6 map bV_b = A cV_c for a rigid scope of length L_rod [m] (twists [omega; v])."""
    A = np.eye(6)
    A[3:, :3] = skew(np.array([0.0, 0.0, L_rod]))
    return A


class RcmInverseKinematics(Controller):
    label = "IK"

    @classmethod
    def check_scenario(cls, scenario) -> None:
        rcm = scenario.rcm
        if rcm.model != "rcm2" or rcm.closed_loop or rcm.n_rcm != 2:
            raise ValueError(
                "controller 'ik' enforces rcm_v_x = rcm_v_y = 0 in open loop: it needs "
                "rcm.model = 'rcm2', rcm.closed_loop = false, rcm.n_rcm = 2 "
                f"(got model '{rcm.model}', closed_loop {rcm.closed_loop}, n_rcm {rcm.n_rcm})"
            )
        if scenario.scene.scope.kind != "rigid":
            raise ValueError(
                "controller 'ik' assumes a rigid scope (camera = shaft end): scene.scope.kind must be 'rigid' "
                f"(got '{scenario.scene.scope.kind}'); use pi1, pi2, qp1, qp2 or qp3 with a flexible scope"
            )

    def solve(self, p: ControlProblem) -> ControlResult:
        L_in = (1.0 - p.lam) * p.L_rod
        M = constrained_twist_basis(L_in)
        xi = pinv(p.J_s @ M) @ p.sdot_des
        V_b = camera_to_connector(p.L_rod) @ (M @ xi)
        return ControlResult(pinv(p.bJ_b) @ V_b)
