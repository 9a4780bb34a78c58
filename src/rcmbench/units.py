"""Unit conversions between the paper's user-facing units and SI used inside.

Scenario files, traces and reports use the paper's units: mm, px, degrees, seconds.
Everything inside the simulator is SI: m, rad, s.
"""

from __future__ import annotations

import numpy as np

MM = 1e-3  # [m] / [mm]
DEG = np.pi / 180.0  # [rad] / [deg]


def mm_to_m(x):
    """[mm] -> [m]."""
    return np.asarray(x, dtype=float) * MM


def m_to_mm(x):
    """[m] -> [mm]."""
    return np.asarray(x, dtype=float) / MM


def deg_to_rad(x):
    """[deg] -> [rad]."""
    return np.asarray(x, dtype=float) * DEG


def rad_to_deg(x):
    """[rad] -> [deg]."""
    return np.asarray(x, dtype=float) / DEG
