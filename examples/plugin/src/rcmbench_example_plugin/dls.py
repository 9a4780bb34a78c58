"""Damped least squares with the RCM first (a controller for rcmbench, in plain numpy).

``u_rcm = J_rcm^+_mu v_rcm,des``, then the task in the RCM's null space ``N = I - J_rcm^+ J_rcm``:
``u_dot = u_rcm + (J_t N)^+_mu (s_dot_des - J_t u_rcm)``, with the damped pseudoinverse
``A^+_mu = A' (A A' + mu^2 I)^-1`` (mu: the option ``damping``, default :data:`DAMPING`, in the rows'
units; ``[controller] options = {damping = 0.05}`` sets it). Unbounded, like the paper's PI 1 and
PI 2; equality RCM rows only.
"""

from __future__ import annotations

import numpy as np

from rcmbench.control.base import Controller

DAMPING = 1e-2


def damped_pinv(A: np.ndarray, mu: float) -> np.ndarray:
    """``A' (A A' + mu^2 I)^-1``."""
    return A.T @ np.linalg.inv(A @ A.T + mu * mu * np.eye(A.shape[0]))


def dls_law(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod, lam, u_pref, rcm_ineq, options):
    """The law (module docstring): ``(u_dot, 0, -1, 0)``."""
    n, mu = W_u.size, options["damping"]
    if J_rcm.shape[0]:
        u_rcm = damped_pinv(J_rcm, mu) @ v_rcm
        N = np.eye(n) - np.linalg.pinv(J_rcm) @ J_rcm
    else:
        u_rcm, N = np.zeros(n), np.eye(n)
    JN = J_t @ N
    u = u_rcm + N @ (damped_pinv(JN, mu) @ (sdot - J_t @ u_rcm))
    return u, 0, -1, 0


class DampedLeastSquares(Controller):
    label = "DLS (plug-in)"
    law = staticmethod(dls_law)
    option_defaults = {"damping": DAMPING}
