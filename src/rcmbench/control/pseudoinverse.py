"""Pseudoinverse controllers (unbounded, as in the paper: PI laws cannot take joint limits).

PI 1 (Aghakhani 2013): ``u_dot = [J_t; J_rcm]^+ [s_dot_des; v_rcm,des]`` (both tasks equal).
PI 2 (RCM first by null-space projection): ``u_rcm = J_rcm^+ v_rcm,des``,
``N = I - J_rcm^+ J_rcm``, ``u_dot = u_rcm + N (J_t N)^+ (s_dot_des - J_t u_rcm)``.

The pseudoinverse is undamped: near a singular configuration its steps grow without bound,
which is exactly the failure the paper reports for PI 1. Singular values below
``rcmbench.control.linalg.PINV_RCOND`` times the largest are treated as exact zeros (numerical rank), so a product that
is rank-deficient by construction, such as ``J_t N`` when N_f + N_rcm > N_u, is not inverted
along its round-off directions; genuinely small singular values (1e-3, 1e-6) are still inverted.
"""

from __future__ import annotations

import numpy as np

from rcmbench.control.base import ControlProblem, ControlResult, Controller
from rcmbench.control.linalg import pinv


class StackedPseudoinverse(Controller):
    label = "PI 1"

    def solve(self, p: ControlProblem) -> ControlResult:
        A = np.vstack((p.J_t, p.J_rcm))
        b = np.concatenate((p.sdot_des, p.v_rcm_des))
        return ControlResult(pinv(A) @ b)


class NullSpacePseudoinverse(Controller):
    label = "PI 2"

    def solve(self, p: ControlProblem) -> ControlResult:
        if p.J_rcm.shape[0] == 0:
            return ControlResult(pinv(p.J_t) @ p.sdot_des)
        Jr_pinv = pinv(p.J_rcm)
        u_rcm = Jr_pinv @ p.v_rcm_des
        N = np.eye(p.n_u) - Jr_pinv @ p.J_rcm
        u_t = pinv(p.J_t @ N) @ (p.sdot_des - p.J_t @ u_rcm)
        return ControlResult(u_rcm + N @ u_t)
