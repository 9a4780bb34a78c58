"""The names users type (``rcm2``, ``qp3``, ``4dof``) and the classes behind them.

Each entry is ``"module:Class"``, imported the first time its class is asked for: the config layer
checks names and options through the registry without loading anything it does not use (and the
model modules load light: their kernels compile on first call, :mod:`rcmbench.jit`). Adding an RCM
model or a controller is one new module plus one line here; validation, the CLI's ``list``, the
simulator and the registry-parametrised tests pick it up. An unknown name raises ``KeyError``
naming what is allowed.
"""

from __future__ import annotations

from collections.abc import MutableMapping
from importlib import import_module


class Registry(MutableMapping):
    """Names -> classes, each imported from its ``"module:Class"`` path when first looked up.

    ``registry[name] = cls`` registers a class (or a ``"module:Class"`` path) under a new name."""

    def __init__(self, kind: str, entries: dict[str, str]):
        self.kind = kind
        self._paths = dict(entries)
        self._loaded: dict[str, type] = {}

    def __getitem__(self, name: str) -> type:
        if name not in self._paths:
            raise KeyError(f"unknown {self.kind} '{name}'; allowed: {', '.join(sorted(self._paths))}")
        if name not in self._loaded:
            module, _, attr = self._paths[name].partition(":")
            self._loaded[name] = getattr(import_module(module), attr)
        return self._loaded[name]

    def __setitem__(self, name: str, target) -> None:
        self._paths[name] = target if isinstance(target, str) else f"{target.__module__}:{target.__qualname__}"
        self._loaded.pop(name, None)
        if not isinstance(target, str):
            self._loaded[name] = target

    def __delitem__(self, name: str) -> None:
        del self._paths[name]
        self._loaded.pop(name, None)

    def __contains__(self, name) -> bool:  # a name check loads nothing
        return name in self._paths

    def __iter__(self):
        return iter(self._paths)

    def __len__(self) -> int:
        return len(self._paths)


RCM_MODELS = Registry("RCM model", {
    "rcm1": "rcmbench.rcm.tangent_plane:TangentPlaneRcm",
    "rcm2": "rcmbench.rcm.shaft_projection:ShaftProjectionRcm",
    "rcm3": "rcmbench.rcm.virtual_joint:VirtualJointRcm",
    "none": "rcmbench.rcm.free_camera:FreeCamera",
})

CONTROLLERS = Registry("controller", {
    "pi1": "rcmbench.control.pseudoinverse:StackedPseudoinverse",
    "pi2": "rcmbench.control.pseudoinverse:NullSpacePseudoinverse",
    "qp1": "rcmbench.control.qp:EqualityQp",
    "qp2": "rcmbench.control.qp:TaskCostQp",
    "qp3": "rcmbench.control.hierarchical:HierarchicalQp",
    "ik": "rcmbench.control.ik:RcmInverseKinematics",
})

FEATURE_SETS = Registry("feature set", {
    "4dof": "rcmbench.vision.features:Features4Dof",
    "2dof": "rcmbench.vision.features:Features2Dof",
})
