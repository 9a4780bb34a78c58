"""The tracked target: a planar rectangle (green) moving along a trajectory.

Positions are SI inside: :meth:`Target.position` returns p_tar(t) [m] in {s}, and
:meth:`Target.vertices` the rectangle's four corners [m] (counter-clockwise seen from +z).

The analytic paths (static, line, helix, figure eight) evaluate in one function,
:func:`path_position`, from a code and a parameter vector; the engine evaluates the same paths from
the same code and parameters (cpp/src/path.cpp). Waypoint paths (scipy interpolants) stay in Python
(code :data:`PYTHON_PATH`): the run draws their positions before the engine's loop.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline, PchipInterpolator

from rcmbench.config import (
    FigureEightTrajectory,
    HelixTrajectory,
    LineTrajectory,
    StaticTrajectory,
    TargetConfig,
    WaypointTrajectory,
)
from rcmbench.units import deg_to_rad, mm_to_m

PYTHON_PATH, STATIC, LINE, HELIX, FIGURE_EIGHT = -1, 0, 1, 2, 3  # path codes


def path_position(code, params, t):
    """p_tar(t) [m] of an analytic path: ``code`` (STATIC, LINE, HELIX, FIGURE_EIGHT) and its
    ``params`` (see each class's ``params``) at t [s]."""
    c = params[0:3]
    if code == LINE:
        T = params[6]
        return c + (params[3:6] - c) * (min(max(t, 0.0), T) / T)
    if code == HELIX:
        r, w, phi, rise, T = params[3], params[4], params[5], params[6], params[7]
        a = w * t + phi
        return c + np.array([r * np.cos(a), r * np.sin(a), rise * t / T])
    if code == FIGURE_EIGHT:
        a, b, w = params[3], params[4], params[5]
        return c + np.array([a * np.sin(w * t), 0.5 * b * np.sin(2.0 * w * t), 0.0])
    if code == STATIC:
        return c.copy()
    raise ValueError("path_position: unknown path code")


class Trajectory:
    """p_tar(t) [m] in {s} for t [s]; analytic paths set ``code`` and ``params``."""

    code = PYTHON_PATH
    params = np.zeros(3)

    def position(self, t: float) -> np.ndarray:
        return path_position(self.code, self.params, float(t))


class StaticPath(Trajectory):
    """p(t) = p."""

    code = STATIC

    def __init__(self, cfg: StaticTrajectory):
        self.p = mm_to_m(cfg.position)
        self.params = np.asarray(self.p, dtype=float)


class LinePath(Trajectory):
    """p(t) = p1 + (pK - p1) min(max(t, 0), T)/T; params ``[p1, pK, T]``."""

    code = LINE

    def __init__(self, cfg: LineTrajectory, T: float):
        self.p1, self.pK, self.T = mm_to_m(cfg.start), mm_to_m(cfg.end), T
        self.params = np.concatenate((self.p1, self.pK, [float(T)]))


class HelixPath(Trajectory):
    """p(t) = c + [r cos(w t + phi), r sin(w t + phi), rise t/T], w = 2 pi n/T; params
    ``[c, r, w, phi, rise, T]``."""

    code = HELIX

    def __init__(self, cfg: HelixTrajectory, T: float):
        self.c, self.r, self.rise = mm_to_m(cfg.center), float(mm_to_m(cfg.radius)), float(mm_to_m(cfg.rise))
        self.w = 2.0 * np.pi * cfg.turns / T
        self.phi = float(deg_to_rad(cfg.phase))
        self.T = T
        self.params = np.concatenate((self.c, [self.r, self.w, self.phi, self.rise, float(T)]))


class WaypointPath(Trajectory):
    """Interpolated waypoints; held at the first/last waypoint outside their time span."""

    def __init__(self, cfg: WaypointTrajectory):
        self.t = np.asarray(cfg.times, dtype=float)
        P = mm_to_m(cfg.positions)
        if cfg.interpolation == "linear":
            self._f = None
            self.P = P
        elif cfg.interpolation == "pchip":
            self._f = PchipInterpolator(self.t, P, axis=0)
        else:
            self._f = CubicSpline(self.t, P, axis=0, bc_type="clamped")

    def position(self, t: float) -> np.ndarray:
        t = min(max(t, self.t[0]), self.t[-1])
        if self._f is None:
            return np.array([np.interp(t, self.t, self.P[:, i]) for i in range(3)])
        return np.asarray(self._f(t), dtype=float)


class FigureEightPath(Trajectory):
    """p(t) = c + [a sin(w t), (b/2) sin(2 w t), 0], w = 2 pi n / T (a lemniscate of Gerono);
    params ``[c, a, b, w]``."""

    code = FIGURE_EIGHT

    def __init__(self, cfg: FigureEightTrajectory, T: float):
        self.c = mm_to_m(cfg.center)
        self.a, self.b = float(mm_to_m(cfg.a)), float(mm_to_m(cfg.b))
        self.w = 2.0 * np.pi * cfg.turns / T
        self.params = np.concatenate((self.c, [self.a, self.b, self.w]))


def make_trajectory(cfg, T: float) -> Trajectory:
    if isinstance(cfg, StaticTrajectory):
        return StaticPath(cfg)
    if isinstance(cfg, LineTrajectory):
        return LinePath(cfg, T)
    if isinstance(cfg, HelixTrajectory):
        return HelixPath(cfg, T)
    if isinstance(cfg, WaypointTrajectory):
        return WaypointPath(cfg)
    if isinstance(cfg, FigureEightTrajectory):
        return FigureEightPath(cfg, T)
    raise TypeError(f"unknown trajectory {cfg!r}")


class Target:
    """A w x h rectangle, long side at ``yaw`` about z of {s}, centred on the trajectory."""

    def __init__(self, cfg: TargetConfig, trajectory: Trajectory):
        w, h = float(mm_to_m(cfg.width)), float(mm_to_m(cfg.height))
        c, s = np.cos(deg_to_rad(cfg.yaw)), np.sin(deg_to_rad(cfg.yaw))
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        local = np.array([[w / 2, -h / 2, 0.0], [w / 2, h / 2, 0.0], [-w / 2, h / 2, 0.0], [-w / 2, -h / 2, 0.0]])
        self.corners = local @ R.T  # (4, 3) offsets from the centre [m]
        self.width, self.height = w, h
        self.trajectory = trajectory

    def position(self, t: float) -> np.ndarray:
        return self.trajectory.position(t)

    def vertices(self, t: float) -> np.ndarray:
        """(4, 3) corners in {s} [m]."""
        return self.position(t) + self.corners
