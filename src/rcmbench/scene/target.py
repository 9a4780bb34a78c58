"""The tracked target: a planar rectangle (green) moving along a trajectory.

Positions are SI inside: :meth:`Target.position` returns p_tar(t) [m] in {s}, and
:meth:`Target.vertices` the rectangle's four corners [m] (counter-clockwise seen from +z).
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


class Trajectory:
    """p_tar(t) [m] in {s} for t [s]."""

    def position(self, t: float) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError


class StaticPath(Trajectory):
    def __init__(self, cfg: StaticTrajectory):
        self.p = mm_to_m(cfg.position)

    def position(self, t: float) -> np.ndarray:
        return self.p.copy()


class LinePath(Trajectory):
    """p(t) = p1 + (pK - p1) min(t, T)/T."""

    def __init__(self, cfg: LineTrajectory, T: float):
        self.p1, self.pK, self.T = mm_to_m(cfg.start), mm_to_m(cfg.end), T

    def position(self, t: float) -> np.ndarray:
        return self.p1 + (self.pK - self.p1) * (min(max(t, 0.0), self.T) / self.T)


class HelixPath(Trajectory):
    """p(t) = c + [r cos(2 pi n t/T + phi), r sin(2 pi n t/T + phi), rise t/T]."""

    def __init__(self, cfg: HelixTrajectory, T: float):
        self.c, self.r, self.rise = mm_to_m(cfg.center), float(mm_to_m(cfg.radius)), float(mm_to_m(cfg.rise))
        self.w = 2.0 * np.pi * cfg.turns / T
        self.phi = float(deg_to_rad(cfg.phase))
        self.T = T

    def position(self, t: float) -> np.ndarray:
        a = self.w * t + self.phi
        return self.c + np.array([self.r * np.cos(a), self.r * np.sin(a), self.rise * t / self.T])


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
    """p(t) = c + [a sin(w t), (b/2) sin(2 w t), 0], w = 2 pi n / T (a lemniscate of Gerono)."""

    def __init__(self, cfg: FigureEightTrajectory, T: float):
        self.c = mm_to_m(cfg.center)
        self.a, self.b = float(mm_to_m(cfg.a)), float(mm_to_m(cfg.b))
        self.w = 2.0 * np.pi * cfg.turns / T

    def position(self, t: float) -> np.ndarray:
        return self.c + np.array([self.a * np.sin(self.w * t), 0.5 * self.b * np.sin(2.0 * self.w * t), 0.0])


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
