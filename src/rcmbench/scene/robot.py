"""Any serial arm (a URDF, through pinocchio) holding a laparoscope.

Frames (SPEC section 1): {b} the connector at the proximal end of the shaft, fixed to the arm's
flange frame (``tool0`` on the URs) by the scope mount; {e} the distal end, L_rod along z of {b};
the camera {c} coincides with {e} for a rigid scope. All of {b}, {e}, {c}, {rcm} share one
orientation. Joints the scene locks (the Panda's fingers) are removed with pinocchio's reduced
model, held at zero; N, the number of actuated joints, is whatever the arm has.

The robot base pose in {s} is folded into the model once (the placements of the joints attached
to the world), so pinocchio's world frame *is* {s}.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pinocchio as pin

from rcmbench.config import SceneConfig
from rcmbench.robot_files import ArmSpec
from rcmbench.scene.scope import BendingSection
from rcmbench.scene.state import KinematicState
from rcmbench.spatial import PAPER_ROWS, pose_matrix, skew
from rcmbench.units import deg_to_rad, mm_to_m


@lru_cache(maxsize=16)
def arm_model(spec: ArmSpec) -> pin.Model:
    """pinocchio's model of the arm (locked joints removed, held at zero); a copy is the caller's to change."""
    model = pin.buildModelFromUrdf(str(spec.urdf))
    if spec.locked:
        model = pin.buildReducedModel(model, [model.getJointId(j) for j in spec.locked], pin.neutral(model))
    names = [model.names[i] for i in range(1, model.njoints)]
    if model.nq != model.nv or names != [j.name for j in spec.joints]:
        raise ValueError(f"{spec.urdf.name}: pinocchio's joints {names} are not the URDF's revolute joints "
                         f"{[j.name for j in spec.joints]}")
    return model


def rigid_scope_terms(H, J_pin, L_rod, Ad_eb):
    """From pinocchio's pose ``H`` (4x4) and LOCAL Jacobian ``J_pin`` ([v; omega], 6xN) of {b}:
    ``R``, ``p_b``, ``p_e = p_b + L_rod z_b``, ``bJ_b`` ([omega; v]) and the distal body Jacobian
    ``eJ_e = Ad_eb bJ_b`` (``Ad_eb = [[I, 0], [-[p]x, I]]``, ``p = [0, 0, L_rod]``). SI units.

    Products go through BLAS (``np.dot``), as numpy's ``@`` does: results are bitwise numpy's."""
    R = np.empty((3, 3))
    p_b = np.empty(3)
    p_e = np.empty(3)
    for i in range(3):
        for j in range(3):
            R[i, j] = H[i, j]
        p_b[i] = H[i, 3]
        p_e[i] = p_b[i] + L_rod * R[i, 2]
    n = J_pin.shape[1]
    bJ = np.empty((6, n))
    for i in range(6):
        for j in range(n):
            bJ[i, j] = J_pin[PAPER_ROWS[i], j]
    return R, p_b, p_e, bJ, np.dot(Ad_eb, bJ)


def bent_camera(R, p_e, eJ_e, T_ec, J_bend):
    """The camera at the tip of a bending section whose pose in {e} is ``T_ec`` (4x4) and body
    Jacobian ``J_bend`` (6 x n_bend): ``(R_c = R eR_c, p_c = p_e + R ep_c, cJ_c = [Ad(T_ec^-1) eJ_e,
    J_bend])`` with ``Ad(T^-1) = [[R', 0], [-R'[p]x, R']]`` (twists ``[omega; v]``)."""
    Rt = np.ascontiguousarray(T_ec[:3, :3].T)
    p = T_ec[:3, 3]
    S = np.zeros((3, 3))  # [p]x
    S[0, 1], S[0, 2], S[1, 2] = -p[2], p[1], -p[0]
    S[1, 0], S[2, 0], S[2, 1] = p[2], -p[1], p[0]
    RtS = np.dot(Rt, S)
    Ad = np.zeros((6, 6))
    Ad[:3, :3] = Rt
    Ad[3:, 3:] = Rt
    Ad[3:, :3] = -RtS
    n, nb = eJ_e.shape[1], J_bend.shape[1]
    cJ = np.empty((6, n + nb))
    AdJ = np.dot(Ad, eJ_e)
    for i in range(6):
        for j in range(n):
            cJ[i, j] = AdJ[i, j]
        for j in range(nb):
            cJ[i, n + j] = J_bend[i, j]
    return np.dot(R, np.ascontiguousarray(T_ec[:3, :3])), p_e + np.dot(R, np.ascontiguousarray(p)), cJ



class LaparoscopeRobot:
    """An arm with a straight laparoscope; one forward-kinematics pass per :meth:`kinematics`."""

    def __init__(self, scene: SceneConfig):
        self.spec = scene.robot.arm()
        model = arm_model(self.spec).copy()
        base = pin.SE3(pose_matrix(mm_to_m(scene.robot.base.xyz), deg_to_rad(scene.robot.base.rpy)))
        for j in range(1, model.njoints):
            if model.parents[j] == 0:
                model.jointPlacements[j] = base * model.jointPlacements[j]

        flange = model.frames[model.getFrameId(self.spec.flange)]
        mount = pin.SE3(pose_matrix(mm_to_m(scene.scope.mount.xyz), deg_to_rad(scene.scope.mount.rpy)))
        self.L_rod = float(mm_to_m(scene.scope.L_rod))
        b_placement = flange.placement * mount
        e_placement = b_placement * pin.SE3(np.eye(3), np.array([0.0, 0.0, self.L_rod]))
        self.fid_b = model.addFrame(pin.Frame("scope_b", flange.parentJoint, b_placement, pin.FrameType.OP_FRAME))
        self.fid_e = model.addFrame(pin.Frame("scope_e", flange.parentJoint, e_placement, pin.FrameType.OP_FRAME))
        self.base = base  # pose of the robot base in {s}
        scope = scene.scope
        self.n_bend = scope.n_bend
        self.bending = BendingSection(float(mm_to_m(scope.L_bend))) if scope.kind == "flexible" else None
        self.bend_limit = float(deg_to_rad(scope.bend_limit))
        self.bend_velocity_limit = float(deg_to_rad(scope.bend_velocity_limit))
        self.bending_locked = scope.bending_locked
        self.base_position = base.translation.copy()
        self.model = model
        self.data = model.createData()
        self.nq = model.nq

        lo = np.array(model.lowerPositionLimit, dtype=float)
        hi = np.array(model.upperPositionLimit, dtype=float)
        if scene.robot.joint_lower is not None:
            lo = deg_to_rad(scene.robot.joint_lower)
        if scene.robot.joint_upper is not None:
            hi = deg_to_rad(scene.robot.joint_upper)
        self.q_lower, self.q_upper = lo, hi
        self.dq_max = np.full(self.nq, float(deg_to_rad(scene.robot.joint_velocity_limit)))
        self.q0 = deg_to_rad(scene.robot.q0)
        # Distal-end body Jacobian from the connector's: same orientation, offset L_rod along z.
        # [omega_e; v_e] = [[I, 0], [-[p]x, I]] [omega_b; v_b] with p = [0, 0, L_rod].
        self.Ad_eb = np.eye(6)  # eV_e = Ad_eb bV_b
        self.Ad_eb[3:, :3] = -skew(np.array([0.0, 0.0, self.L_rod]))

    def kinematics(self, q: np.ndarray, bend: np.ndarray | None = None) -> KinematicState:
        """Forward kinematics and Jacobians at joint angles ``q`` (and bending angles) [rad]."""
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        H = pin.updateFramePlacement(model, data, self.fid_b).homogeneous
        J_pin = pin.getFrameJacobian(model, data, self.fid_b, pin.ReferenceFrame.LOCAL)
        R, p_b, p_e, bJ_b, eJ_e = rigid_scope_terms(H, J_pin, self.L_rod, self.Ad_eb)
        if self.bending is None:
            p_c, R_c, cJ_c = p_e, R, eJ_e
        else:  # {c} = {e} * T_ec(bend): camera twist = Ad(T_ec^-1) eV_e + J_bend bend_dot
            R_c, p_c, cJ_c = bent_camera(R, p_e, eJ_e, *self.bending_terms(bend))
        return KinematicState(q, p_b, p_e, R, bJ_b, eJ_e, cJ_c, self.L_rod, p_c, R_c)

    def bending_terms(self, bend: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The bending section's pose in {e} as a 4x4 ``T_ec`` and its body Jacobian (6 x n_bend)."""
        R_ec, p_ec, J_bend = self.bending.jacobian(bend)
        T_ec = np.eye(4)
        T_ec[:3, :3], T_ec[:3, 3] = R_ec, p_ec
        return T_ec, J_bend

    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """Positions [m] in {s} of the base, every joint origin and the flange: a polyline of the arm."""
        pin.framesForwardKinematics(self.model, self.data, q)
        pts = [self.data.oMi[i].translation.copy() for i in range(1, self.model.njoints)]
        base = self.base_position
        flange = self.data.oMf[self.model.getFrameId(self.spec.flange)].translation.copy()
        return np.vstack([base] + pts + [flange])
