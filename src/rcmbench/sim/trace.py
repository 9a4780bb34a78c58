"""The trace format (SPEC section 9): one row per step, these exact columns.

Positions and errors in mm in {s} (``ercm_r*`` in {rcm}), joint angles in rad, joint velocities
in rad/s, features in (px, px, mm, deg), ``solve_us`` in microseconds.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from rcmbench.control.linalg import all_finite, singular_values
from rcmbench.rcm.base import segment_distance, shaft_lambda

XYZ = ("x", "y", "z")
M_TO_MM = 1e3
# the first column of each block :func:`record_pose` and :func:`record_command` write, in order
POSE_SLOTS = ("k", "t", "q1", "lam", "sd1", "pb_x", "pe_x", "pc_x", "Rc_11", "ptro_x", "prcm_x", "ercm_x",
              "ercm_rx", "d_pivot", "ptar_x", "v1_x")
COMMAND_SLOTS = ("dq1", "dlam", "s1", "img1_u", "visible", "solver_ok", "solve_us", "sigma_min")


def trace_columns(n_joints: int, n_features: int) -> list[str]:
    cols = ["k", "t"]
    cols += [f"q{i}" for i in range(1, n_joints + 1)]
    cols += [f"dq{i}" for i in range(1, n_joints + 1)]
    cols += ["lam", "dlam"]
    cols += [f"s{i}" for i in range(1, n_features + 1)]
    cols += [f"sd{i}" for i in range(1, n_features + 1)]
    for p in ("pb", "pe", "pc"):
        cols += [f"{p}_{a}" for a in XYZ]
    cols += [f"Rc_{i}{j}" for i in range(1, 4) for j in range(1, 4)]
    for p in ("ptro", "prcm", "ercm"):
        cols += [f"{p}_{a}" for a in XYZ]
    cols += ["ercm_rx", "ercm_ry", "ercm_rz", "d_pivot"]
    cols += [f"ptar_{a}" for a in XYZ]
    cols += [f"v{n}_{a}" for n in range(1, 5) for a in XYZ]
    cols += [f"img{n}_{c}" for n in range(1, 5) for c in ("u", "v")]
    cols += ["visible", "solver_ok", "solve_us", "sigma_min"]
    return cols


class TraceBuffer:
    """Preallocated float rows, filled in place each step; a DataFrame at the end."""

    INT_COLUMNS = ("k",)
    BOOL_COLUMNS = ("visible", "solver_ok")

    def __init__(self, n_steps: int, n_joints: int, n_features: int):
        self.columns = trace_columns(n_joints, n_features)
        self.index = {c: i for i, c in enumerate(self.columns)}
        self.data = np.full((n_steps, len(self.columns)), np.nan)
        self.rows = 0
        self.nq, self.nf = n_joints, n_features

    def slot(self, name: str, width: int = 1) -> slice:
        i = self.index[name]
        return slice(i, i + width)

    def offsets(self, names) -> np.ndarray:
        """Column indices of ``names``: where the compiled recorders write each block."""
        return np.array([self.index[n] for n in names], dtype=np.int64)

    def frame(self) -> pd.DataFrame:
        df = pd.DataFrame(self.data[: self.rows], columns=self.columns)
        for c in self.INT_COLUMNS:
            df[c] = df[c].astype(np.int64)
        for c in self.BOOL_COLUMNS:
            df[c] = df[c].astype(bool)
        return df


def put(row, at, a):
    """``row[at : at + a.size] = a`` in C order, by an element loop: numba's slice assignment costs
    ~20x per call, and its shape check compiles an error message (~8 s of a first run)."""
    for j, v in enumerate(a.flat):
        row[at + j] = v


def record_pose(row, at, k, t, q, lam, s_des, p_b, p_e, p_c, R_c, p_tro, p_rcm, R, p_tar, verts):
    """Write the state part of a trace row (:data:`POSE_SLOTS`): positions in mm, the RCM error
    ``p_tro - p_rcm`` in {s} and in {rcm} (``R' e``), and the pivot distance to the shaft segment.
    Returns lambda_geo, where the trocar projects on the shaft (:func:`~rcmbench.rcm.base.shaft_lambda`)."""
    row[at[0]] = k
    row[at[1]] = t
    put(row, at[2], q)
    row[at[3]] = lam
    put(row, at[4], s_des)
    e = p_tro - p_rcm
    for j, v in enumerate((p_b * M_TO_MM, p_e * M_TO_MM, p_c * M_TO_MM)):
        put(row, at[5 + j], v)
    put(row, at[8], R_c)
    put(row, at[9], p_tro * M_TO_MM)
    put(row, at[10], p_rcm * M_TO_MM)
    put(row, at[11], e * M_TO_MM)
    put(row, at[12], np.dot(R.T, e) * M_TO_MM)
    lam_geo = shaft_lambda(p_tro, p_b, p_e)
    row[at[13]] = segment_distance(p_tro, p_b, p_e, lam_geo) * M_TO_MM
    put(row, at[14], p_tar * M_TO_MM)
    put(row, at[15], verts * M_TO_MM)
    return lam_geo


def record_command(row, at, udot, nq, s, uv, visible, ok, solve_us, J_t, J_rcm):
    """Write the command part of a trace row (:data:`COMMAND_SLOTS`) with ``sigma_min`` of
    ``[J_t; J_rcm]``; returns ``(sigma_max, every command and feature finite)``."""
    put(row, at[0], udot[:nq])
    if udot.size > nq:
        row[at[1]] = udot[nq]
    put(row, at[2], s)
    put(row, at[3], uv)
    row[at[4]] = 1.0 if visible else 0.0
    row[at[5]] = 1.0 if ok else 0.0
    row[at[6]] = solve_us
    sv = singular_values(np.concatenate((J_t, J_rcm)))
    row[at[7]] = sv[-1]
    return sv[0], all_finite(udot) and all_finite(s)
