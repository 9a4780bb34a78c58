"""The names users type (``rcm2``, ``qp3``, ``4dof``) and the classes behind them.

Adding an RCM model or a controller is one new module plus one line here; validation, the
CLI's ``list``, the simulator and the registry-parametrised tests pick it up.
"""

from __future__ import annotations

from rcmbench.control.hierarchical import HierarchicalQp
from rcmbench.control.ik import RcmInverseKinematics
from rcmbench.control.pseudoinverse import NullSpacePseudoinverse, StackedPseudoinverse
from rcmbench.control.qp import EqualityQp, TaskCostQp
from rcmbench.rcm.free_camera import FreeCamera
from rcmbench.rcm.shaft_projection import ShaftProjectionRcm
from rcmbench.rcm.tangent_plane import TangentPlaneRcm
from rcmbench.rcm.virtual_joint import VirtualJointRcm
from rcmbench.vision.features import Features2Dof, Features4Dof

RCM_MODELS = {
    "rcm1": TangentPlaneRcm,
    "rcm2": ShaftProjectionRcm,
    "rcm3": VirtualJointRcm,
    "none": FreeCamera,
}

CONTROLLERS = {
    "pi1": StackedPseudoinverse,
    "pi2": NullSpacePseudoinverse,
    "qp1": EqualityQp,
    "qp2": TaskCostQp,
    "qp3": HierarchicalQp,
    "ik": RcmInverseKinematics,
}

FEATURE_SETS = {
    "4dof": Features4Dof,
    "2dof": Features2Dof,
}
