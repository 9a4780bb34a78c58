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

from rcmbench.control.base import Controller
from rcmbench.control.linalg import any_nonzero, pinv


def constrained_twist_basis(L_in):
    """M (6x4): cV_c = M [omega_z, v_x, v_y, v_z] with the RCM held at depth L_in [m]."""
    M = np.zeros((6, 4))
    M[2, 0] = 1.0  # omega_z
    M[1, 1], M[3, 1] = 1.0 / L_in, 1.0  # v_x -> omega_y = v_x / L_in
    M[0, 2], M[4, 2] = -1.0 / L_in, 1.0  # v_y -> omega_x = -v_y / L_in
    M[5, 3] = 1.0  # v_z
    return M


def camera_to_connector(L_rod):
    """6x6 map bV_b = A cV_c for a rigid scope of length L_rod [m] (twists [omega; v]):
    ``A = [[I, 0], [[b_p_c]x, I]]``, ``b_p_c = [0, 0, L_rod]``."""
    A = np.eye(6)
    A[3, 1] = -L_rod
    A[4, 0] = L_rod
    return A


def rcm_inverse_kinematics(J_s, bJ_b, sdot, lam, L_rod, u_pref):
    """Steps 1-3 of the module docstring: ``Theta_dot`` [rad/s]; a redundant arm adds ``u_pref`` in
    the null space of its body Jacobian (a posture task)."""
    M = constrained_twist_basis((1.0 - lam) * L_rod)
    xi = np.dot(pinv(np.dot(J_s, M)), sdot)
    V_b = np.dot(camera_to_connector(L_rod), np.dot(M, xi))
    Jp = pinv(bJ_b)
    u = np.dot(Jp, V_b)
    if any_nonzero(u_pref):
        u += u_pref - np.dot(Jp, np.dot(bJ_b, u_pref))
    return u


def ik_law(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref, rcm_ineq):
    return rcm_inverse_kinematics(J_s, bJ_b, sdot, lam, L_rod, u_pref), 1, -1, 1


class RcmInverseKinematics(Controller):
    label = "IK"
    enforces = ("rcm", "task")
    serves_posture = True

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

    law = staticmethod(ik_law)
