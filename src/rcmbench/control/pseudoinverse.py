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
from rcmbench.control.linalg import pinv
from rcmbench.jit import kernel


@kernel
def stacked_pseudoinverse(J_t, J_rcm, sdot, v_rcm):
    """PI 1: ``[J_t; J_rcm]^+ [s_dot_des; v_rcm,des]``."""
    return np.dot(pinv(np.concatenate((J_t, J_rcm))), np.concatenate((sdot, v_rcm)))


@kernel
def null_space_pseudoinverse(J_t, J_rcm, sdot, v_rcm):
    """PI 2: ``u_rcm = J_rcm^+ v``, ``N = I - J_rcm^+ J_rcm``, ``u_rcm + N (J_t N)^+ (s_dot - J_t u_rcm)``."""
    if J_rcm.shape[0] == 0:
        return np.dot(pinv(J_t), sdot)
    Jr_pinv = pinv(J_rcm)
    u_rcm = np.dot(Jr_pinv, v_rcm)
    N = np.eye(J_t.shape[1]) - np.dot(Jr_pinv, J_rcm)
    u_t = np.dot(pinv(np.dot(J_t, N)), sdot - np.dot(J_t, u_rcm))
    return u_rcm + np.dot(N, u_t)


@kernel
def pi1_law(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam):
    return stacked_pseudoinverse(J_t, J_rcm, sdot, v_rcm), 1, -1, 1


@kernel
def pi2_law(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam):
    return null_space_pseudoinverse(J_t, J_rcm, sdot, v_rcm), 1, -1, 1


class StackedPseudoinverse(Controller):
    label = "PI 1"
    law = staticmethod(pi1_law)


class NullSpacePseudoinverse(Controller):
    label = "PI 2"
    law = staticmethod(pi2_law)
