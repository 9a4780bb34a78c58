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

from rcmbench.control.base import Controller
from rcmbench.control.linalg import any_nonzero, pinv


def stacked_pseudoinverse(J_t, J_rcm, sdot, v_rcm, u_pref):
    """PI 1: ``J^+ [s_dot_des; v_rcm,des] + (I - J^+ J) u_pref`` with ``J = [J_t; J_rcm]``
    (``u_pref``, the preferred velocity of a posture task, in the null space of both tasks)."""
    J = np.concatenate((J_t, J_rcm))
    Jp = pinv(J)
    u = np.dot(Jp, np.concatenate((sdot, v_rcm)))
    if any_nonzero(u_pref):
        u += u_pref - np.dot(Jp, np.dot(J, u_pref))
    return u


def null_space_pseudoinverse(J_t, J_rcm, sdot, v_rcm, u_pref):
    """PI 2: ``u_rcm = J_rcm^+ v``, ``N = I - J_rcm^+ J_rcm``, ``u_rcm + N (J_t N)^+ (s_dot - J_t u_rcm)``,
    plus ``u_pref`` projected into the null space of both tasks (a posture task, last)."""
    if J_rcm.shape[0] == 0:
        Jp = pinv(J_t)
        u = np.dot(Jp, sdot)
        if any_nonzero(u_pref):
            u += u_pref - np.dot(Jp, np.dot(J_t, u_pref))
        return u
    Jr_pinv = pinv(J_rcm)
    u_rcm = np.dot(Jr_pinv, v_rcm)
    N = np.eye(J_t.shape[1]) - np.dot(Jr_pinv, J_rcm)
    JN = np.dot(J_t, N)
    JN_pinv = pinv(JN)
    u_t = np.dot(JN_pinv, sdot - np.dot(J_t, u_rcm))
    u = u_rcm + np.dot(N, u_t)
    if any_nonzero(u_pref):  # N (I - (J_t N)^+ J_t N) u_pref: in the null space of the RCM and of the task
        u += np.dot(N, u_pref - np.dot(JN_pinv, np.dot(JN, u_pref)))
    return u


def pi1_law(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref, rcm_ineq):
    return stacked_pseudoinverse(J_t, J_rcm, sdot, v_rcm, u_pref), 1, -1, 1


def pi2_law(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref, rcm_ineq):
    return null_space_pseudoinverse(J_t, J_rcm, sdot, v_rcm, u_pref), 1, -1, 1


class StackedPseudoinverse(Controller):
    label = "PI 1"
    enforces = ("rcm", "task")
    serves_posture = True
    law = staticmethod(pi1_law)


class NullSpacePseudoinverse(Controller):
    label = "PI 2"
    enforces = ("rcm", "task")
    serves_posture = True
    law = staticmethod(pi2_law)
