"""The names users type (``rcm2``, ``qp3``, ``4dof``) and the classes behind them.

Each entry is ``"module:Class"``, imported the first time its class is asked for: the config layer
checks names and options through the registry without loading anything it does not use (and the
model modules load light). Adding an RCM
model, a controller or a feature set is one new module plus one line here, or, from another
installed package, an entry point in the group ``rcmbench.rcm_models``, ``rcmbench.controllers`` or
``rcmbench.features`` (name = what users type, value = ``"module:Class"``). Validation, the CLI's
``list``, the simulator, the matrix and the registry-parametrised tests pick it up. A class is
checked when it is loaded (:func:`check_class`): one that misses a required part of its interface,
or has one of the wrong type, is refused with a message naming it. A plug-in's module is imported
in a child process first, with a deadline (:mod:`rcmbench.plugin_probe`), so one that raises, does
not parse, exits or hangs at import is a :class:`PluginError` too, never the command's end. An
unknown name raises ``KeyError`` naming what is allowed.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import MutableMapping
from importlib import import_module
from importlib.metadata import PackageNotFoundError, entry_points, packages_distributions, version

from rcmbench.plugin_probe import probe, resolve

GROUPS = {"RCM model": "rcmbench.rcm_models", "controller": "rcmbench.controllers", "feature set": "rcmbench.features"}
# what a class of each kind must define (non-empty), besides deriving from its base class
REQUIRED = {
    "RCM model": ("rcmbench.rcm.base:RcmModel", ("label", "terms", "row_function")),
    "controller": ("rcmbench.control.base:Controller", ("label", "law")),
    "feature set": ("rcmbench.vision.features:FeatureSet", ("names", "units", "defaults", "features")),
}


_REGISTRIES: list["Registry"] = []
_PROBED: dict[str, str | None] = {}  # a plug-in path -> None (imports within its deadline) or why not


def _probe_pending(paths: list[str]) -> dict[str, str | None]:
    """Each path's probe verdict, probing (in one child process) those not probed in this process yet."""
    todo = [p for p in dict.fromkeys(paths) if p not in _PROBED]
    if todo:
        _PROBED.update(probe(todo))
    return {p: _PROBED[p] for p in paths}


class PluginError(ValueError, TypeError):
    """A registered class cannot be loaded or does not implement its interface (a ValueError, so a
    scenario naming it is refused like any other bad input)."""


def check_class(kind: str, name: str, cls) -> type:
    """``cls`` if it implements the interface of ``kind``; else PluginError saying what is missing
    or of the wrong type (:func:`interface_problems`)."""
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
    where = f"{kind} '{name}' ({cls.__module__}.{cls.__qualname__})"
    if missing:
        raise PluginError(f"{where} does not define: {', '.join(missing)} (see {base.__module__}.{base.__name__})")
    wrong = interface_problems(kind, cls)
    if wrong:
        raise PluginError(f"{where} has {'; '.join(wrong)} (see {base.__module__}.{base.__name__})")
    return cls


def _strings(v) -> bool:
    return isinstance(v, (tuple, list)) and all(isinstance(x, str) and x for x in v)


def _numbers(v) -> bool:
    return isinstance(v, (tuple, list)) and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)


def _is(what: str, test) -> tuple:
    return test, what


# the options a part reads, with their defaults: {name: number}, names as a scenario's keys
_OPTIONS = _is("a dict of option names to numbers", lambda v: isinstance(v, dict) and all(
    isinstance(k, str) and k.isidentifier() and isinstance(x, (int, float)) and not isinstance(x, bool)
    for k, x in v.items()))

# attribute -> (test, what it must be), per kind; the attributes every class has (from its base)
_TYPES = {
    "RCM model": {
        "label": _is("a non-empty string", lambda v: isinstance(v, str) and v.strip()),
        "terms": _is("a function", callable),
        "row_function": _is("a method", callable),
        "inequality": _is("True or False", lambda v: isinstance(v, bool)),
        "extra_variables": _is("an integer >= 0", lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 0),
        "controllers": _is("None or a set of controller names",
                           lambda v: v is None or (isinstance(v, (set, frozenset, tuple, list)) and _strings(tuple(v)))),
        "option_fields": _is("a set of field names", lambda v: isinstance(v, (set, frozenset, tuple, list))
                             and all(isinstance(x, str) for x in v)),
        "example_options": _is("a dict", lambda v: isinstance(v, dict)),
        "option_defaults": _OPTIONS,
    },
    "controller": {
        "label": _is("a non-empty string", lambda v: isinstance(v, str) and v.strip()),
        "law": _is("a function", callable),
        "bounded": _is("True or False", lambda v: isinstance(v, bool)),
        "accepts_inequalities": _is("True or False", lambda v: isinstance(v, bool)),
        "serves_posture": _is("True or False", lambda v: isinstance(v, bool)),
        "enforces": _is('a tuple of "rcm" and "task"', lambda v: isinstance(v, (tuple, list))
                        and all(x in ("rcm", "task") for x in v)),
        "option_defaults": _OPTIONS,
    },
    "feature set": {
        "names": _is("a tuple of non-empty strings", _strings),
        "units": _is("a tuple of non-empty strings", _strings),
        "defaults": _is("a tuple of numbers", _numbers),
        "features": _is("a function", callable),
        "metric_names": _is("None or a tuple of non-empty strings", lambda v: v is None or _strings(v)),
        "labels": _is("None or a tuple of non-empty strings", lambda v: v is None or _strings(v)),
        "moving_band": _is("None or a tuple of numbers", lambda v: v is None or _numbers(v)),
        "static_band": _is("None or a tuple of numbers", lambda v: v is None or _numbers(v)),
        "option_defaults": _OPTIONS,
    },
}


def interface_problems(kind: str, cls) -> list[str]:
    """What is of the wrong type in ``cls`` as a ``kind`` (``names = 3``, ``bounded = "yes"``, a
    ``law`` that is not a function, lengths of a feature set's tuples that differ), one phrase each."""
    out = []
    for attr, (test, what) in _TYPES[kind].items():
        value = getattr(cls, attr, None)
        try:
            ok = bool(test(value))
        except Exception:  # noqa: BLE001 - a value whose own methods fail is of the wrong type
            ok = False
        if not ok:
            out.append(f"{attr} = {_short(value)}, not {what}")
    if kind == "feature set" and not out:
        n = len(cls.names)
        lengths = [a for a in ("units", "defaults", "metric_names", "labels", "moving_band", "static_band")
                   if getattr(cls, a) is not None and len(getattr(cls, a)) != n]
        if lengths:
            out.append(f"{', '.join(lengths)} not of the length of names ({n})")
    return out


def _short(value) -> str:
    try:
        text = repr(value)
    except Exception:  # noqa: BLE001
        text = f"<{type(value).__name__}>"
    return text if len(text) <= 60 else text[:57] + "..."


@functools.cache
def _distribution_of(module: str) -> str | None:
    """The installed distribution whose files hold ``module``'s top-level package (None: no one's);
    once per module and process (``packages_distributions`` reads every installed distribution's
    file list, and every run.json asks)."""
    names = packages_distributions().get(module.partition(".")[0], [])
    return names[0] if names else None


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
        self._failed: dict[str, str] = {}  # a plug-in name -> why it cannot be used
        self._load_entry_points()
        _REGISTRIES.append(self)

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
        if name in self._failed:
            raise PluginError(self._failed[name])
        if name not in self._loaded:
            if name in self.bundled:
                self._loaded[name] = check_class(self.kind, name, resolve(self._paths[name]))
            else:
                try:
                    self._loaded[name] = check_class(self.kind, name, self._load_plugin(name))
                except PluginError as e:
                    self._failed[name] = str(e)  # not imported again: a slow import costs its deadline once
                    raise
        return self._loaded[name]

    def _load_plugin(self, name: str):
        """A plug-in's class: probed in a child process first (:mod:`rcmbench.plugin_probe`), then
        imported here; any failure, or an import that overran or ended the child, is a PluginError."""
        path = self._paths[name]
        why = None if path.partition(":")[0] in sys.modules else _probe_pending([path])[path]
        if why is None:
            try:
                return resolve(path)
            except (Exception, SystemExit) as e:  # someone else's import: whatever it raises, it is unusable
                why = f"{type(e).__name__}: {e}"
        raise PluginError(f"{self.kind} '{name}' (from {self.plugins.get(name, 'a registration')}): cannot load "
                          f"{path}: {why}")

    def pending_paths(self) -> list[str]:
        """The plug-in paths not loaded, not refused and whose module is not imported yet."""
        return [p for n, p in self._paths.items() if isinstance(p, str) and n not in self.bundled
                and n not in self._loaded and n not in self._failed and p.partition(":")[0] not in sys.modules]

    def broken(self) -> dict[str, str]:
        """The registered names whose class cannot be used (it does not load, fails, overruns its import
        deadline, or misses or mistypes a part of its interface), with why: what ``rcmbench list``
        shows and a matrix over every method leaves out. The pending plug-ins of every registry are
        probed in one child process."""
        _probe_pending([p for reg in _REGISTRIES for p in reg.pending_paths()])
        out = {}
        for name in list(self._paths):
            try:
                self[name]
            except PluginError as e:
                out[name] = str(e)
        return out

    def provenance(self, name: str) -> dict:
        """Where the class behind ``name`` comes from, for run.json: its ``module:Class``, and the
        distribution that ships it with its version (``rcmbench`` for a bundled one; by entry point,
        else by the module's top-level package; None for a module no distribution ships)."""
        cls = self[name]
        if name in self.bundled:
            dist = "rcmbench"
        else:
            dist = self.plugins.get(name) or _distribution_of(cls.__module__)
        try:
            ver = version(dist) if dist else None
        except PackageNotFoundError:
            ver = None
        return {"name": name, "class": f"{cls.__module__}:{cls.__qualname__}", "distribution": dist, "version": ver}

    def __setitem__(self, name: str, target) -> None:
        if not isinstance(target, str):
            check_class(self.kind, name, target)
        self._paths[name] = target if isinstance(target, str) else f"{target.__module__}:{target.__qualname__}"
        self._loaded.pop(name, None)
        if not isinstance(target, str):
            self._loaded[name] = target
        self._failed.pop(name, None)

    def __delitem__(self, name: str) -> None:
        del self._paths[name]
        self._loaded.pop(name, None)
        self._failed.pop(name, None)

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
