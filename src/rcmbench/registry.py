"""The names users type (``rcm2``, ``qp3``, ``4dof``) and the classes behind them.

Each entry is ``"module:Class"``, imported the first time its class is asked for: the config layer
checks names and options through the registry without loading anything it does not use (and the
model modules load light: their kernels compile on first call, :mod:`rcmbench.jit`). Adding an RCM
model, a controller or a feature set is one new module plus one line here, or, from another
installed package, an entry point in the group ``rcmbench.rcm_models``, ``rcmbench.controllers`` or
``rcmbench.features`` (name = what users type, value = ``"module:Class"``). Validation, the CLI's
``list``, the simulator, the matrix and the registry-parametrised tests pick it up. A class is
checked when it is loaded (:func:`check_class`): one that misses a required part of its interface
is refused with a message naming it. An unknown name raises ``KeyError`` naming what is allowed.
"""

from __future__ import annotations

from collections.abc import MutableMapping
from importlib import import_module
from importlib.metadata import entry_points

GROUPS = {"RCM model": "rcmbench.rcm_models", "controller": "rcmbench.controllers", "feature set": "rcmbench.features"}
# what a class of each kind must define (non-empty), besides deriving from its base class
REQUIRED = {
    "RCM model": ("rcmbench.rcm.base:RcmModel", ("label", "terms", "row_function")),
    "controller": ("rcmbench.control.base:Controller", ("label", "law")),
    "feature set": ("rcmbench.vision.features:FeatureSet", ("names", "units", "defaults", "features")),
}


class PluginError(ValueError, TypeError):
    """A registered class cannot be loaded or does not implement its interface (a ValueError, so a
    scenario naming it is refused like any other bad input)."""


def check_class(kind: str, name: str, cls) -> type:
    """``cls`` if it implements the interface of ``kind``; else PluginError saying what is missing."""
    base_path, required = REQUIRED[kind]
    module, _, attr = base_path.partition(":")
    base = getattr(import_module(module), attr)
    if not (isinstance(cls, type) and issubclass(cls, base)):
        raise PluginError(f"{kind} '{name}': {cls!r} is not a subclass of {base.__module__}.{base.__name__}")
    missing = []
    for a in required:
        value = getattr(cls, a, None)
        if a == "row_function" and value is base.row_function:
            value = None
        if value is None or (isinstance(value, (str, tuple)) and not value):
            missing.append(a)
    if kind == "feature set" and not missing and not len(cls.names) == len(cls.units) == len(cls.defaults):
        missing.append("names, units and defaults of one length")
    if missing:
        raise PluginError(f"{kind} '{name}' ({cls.__module__}.{cls.__qualname__}) does not define: "
                          f"{', '.join(missing)} (see {base.__module__}.{base.__name__})")
    return cls


class Registry(MutableMapping):
    """Names -> classes, each imported from its ``"module:Class"`` path when first looked up.

    ``registry[name] = cls`` registers a class (or a ``"module:Class"`` path) under a new name."""

    def __init__(self, kind: str, entries: dict[str, str]):
        self.kind = kind
        self._paths = dict(entries)
        self._loaded: dict[str, type] = {}
        self.bundled = frozenset(entries)
        self.plugins: dict[str, str] = {}  # name -> the distribution that registered it
        self.refused: dict[str, str] = {}  # a bundled name a plug-in asked for -> that distribution
        self._load_entry_points()

    def _load_entry_points(self) -> None:
        """Add the entry points of this kind's group (their names and paths only: nothing imported)."""
        for ep in entry_points(group=GROUPS[self.kind]):
            dist = ep.dist.name if ep.dist is not None else "?"
            if ep.name in self.bundled:
                self.refused[ep.name] = dist  # a plug-in cannot replace a bundled method under its name
                continue
            self._paths[ep.name] = ep.value
            self.plugins[ep.name] = dist

    def __getitem__(self, name: str) -> type:
        if name not in self._paths:
            raise KeyError(f"unknown {self.kind} '{name}'; allowed: {', '.join(sorted(self._paths))}")
        if name not in self._loaded:
            path = self._paths[name]
            module, _, attr = path.partition(":")
            try:
                obj = import_module(module)
                for part in attr.split("."):
                    obj = getattr(obj, part)
            except (ImportError, AttributeError) as e:
                if name in self.bundled:
                    raise
                raise PluginError(f"{self.kind} '{name}' (from {self.plugins.get(name, 'a registration')}): cannot load "
                                  f"{path}: {type(e).__name__}: {e}") from e
            self._loaded[name] = check_class(self.kind, name, obj)
        return self._loaded[name]

    def broken(self) -> dict[str, str]:
        """The registered names whose class cannot be used (it does not load or misses a part of its
        interface), with why: what ``rcmbench list`` shows and a matrix over every method leaves out."""
        out = {}
        for name in list(self._paths):
            try:
                self[name]
            except PluginError as e:
                out[name] = str(e)
        return out

    def __setitem__(self, name: str, target) -> None:
        if not isinstance(target, str):
            check_class(self.kind, name, target)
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
    "vfi": "rcmbench.rcm.vfi:VectorFieldInequality",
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
