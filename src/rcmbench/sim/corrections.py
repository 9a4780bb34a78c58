"""The step's corrections for an inequality model with margins, in Python (the engine's is
``Stepper::correct`` in cpp/src/step.cpp; tests/sim/test_step.py checks one against the other).

The rows ``J u_dot <= v`` bound the margins ``m(u) >= 0`` [m] to first order. One step of dt moves the arm
by ``dt u_dot``, and the margins one step on, ``m(u + dt u_dot)`` from the kinematics, miss the linear
prediction ``m(u) - dt J u_dot`` by ``e`` (second order in the motion). Where a margin falls below the floor
``min(0, m(u) - dt v)`` (what the rows promise, never outside), the law solves again with
``v' = (m(u) - floor + 1.01 min(e, 0)) / dt``, ``e`` measured at the last command: sequential
linearisation of the one-step constraint ``m(u + dt u_dot) >= floor`` (as real-time iteration schemes
do, Diehl et al. 2005), aimed 1 % of ``e`` inside. The command kept is the one whose worst margin
against the floor is largest, after at most ``model.corrections`` passes; a pass whose law fails ends them.
If it still falls short, it is scaled back by halving (at most 10 times) until the margins one step on hold:
``alpha u_dot`` keeps the box and the rows, and the motion's second order shrinks as ``alpha^2``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from rcmbench import _engine as E
from rcmbench.control.base import SolveStatus

MARGIN = E.CORRECTION_MARGIN  # the passes aim this fraction of the linearisation's error inside the floor
BACKTRACKS = E.CORRECTION_BACKTRACKS  # halvings of the command at most, when the passes fall short


def corrected(sim, u: np.ndarray, problem, result, solve):
    """``(result, passes)``: the command after the step's corrections at state ``u`` (the arm's joints, then
    bending and extra variables, as the run's), for ``problem`` (the law's, rows over the active variables)
    and the law's first ``result``; ``solve(problem)`` is the law."""
    rcm, dt, nq, nb = sim.rcm, sim.scenario.dt, sim.robot.nq, sim.nb
    if not getattr(rcm, "corrections", 0):
        return result, 0
    a = np.flatnonzero(sim.active)
    kinematics = lambda x: sim.robot.kinematics(x[:nq], x[nq : nq + nb] if nb else None)  # noqa: E731
    m_now = rcm.margins(kinematics(u))
    if m_now is None or not np.all(np.isfinite(result.u_dot)):
        return result, 0
    v0 = np.asarray(problem.v_rcm_des, dtype=float)
    floor = np.minimum(m_now - dt * v0, 0.0)

    def after(u_dot_active):
        step = np.zeros(len(u))
        step[a] = u_dot_active
        return rcm.margins(kinematics(u + dt * step))

    best, u_dot = result, np.asarray(result.u_dot, dtype=float)
    m_next = after(u_dot)
    worst, passes = float(np.min(m_next - floor)), 0
    if worst >= 0.0:
        return best, 0
    for _ in range(rcm.corrections):
        e = m_next - (m_now - dt * (problem.J_rcm @ u_dot))
        again = solve(dataclasses.replace(problem, v_rcm_des=(m_now - floor + (1.0 + MARGIN) * np.minimum(e, 0.0)) / dt))
        if again.status == SolveStatus.FAILED or not np.all(np.isfinite(again.u_dot)):
            break
        u_dot = np.asarray(again.u_dot, dtype=float)
        m_next = after(u_dot)
        passes += 1
        w = float(np.min(m_next - floor))
        if w > worst:
            best, worst = again, w
        if worst >= 0.0:
            break
    if worst < 0.0:  # still short: the best command scaled back by halving (alpha u_dot keeps the box and rows)
        for j in range(1, BACKTRACKS + 1):
            alpha = 2.0 ** -j
            if float(np.min(after(alpha * np.asarray(best.u_dot, dtype=float)) - floor)) >= 0.0:
                best = dataclasses.replace(best, u_dot=alpha * np.asarray(best.u_dot, dtype=float))
                break
    return best, passes
