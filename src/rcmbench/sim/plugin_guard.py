"""Plug-in parts checked where rcmbench calls them: a broken one ends its run, never the process.

A plug-in's part (an RCM model's ``terms``, a controller's ``law``, a feature set's ``features``,
from an entry point or a class registered from a module) is code rcmbench cannot vouch for. What
it returns is checked against its interface (:class:`Contract`: how many outputs, each an array of
the exact shape or an integer / a float, every number finite):

- a part in plain Python runs in the step run by Python, wrapped by :meth:`PluginGuard.wrap`:
  every call is checked;
- a compiled part (a plug-in ``@kernel``) runs inside the compiled step. Its Python form is called
  once first, checked, on the run's first step (:meth:`PluginGuard.probe`); then the compiled step
  checks the shapes of each part's outputs before it writes them anywhere and returns a fault code
  (:data:`FAULT_TERMS`, :data:`FAULT_FEATURES`, :data:`FAULT_LAW`): a wrong shape there wrote out of
  bounds and aborted the process (SIGABRT). A non-finite output of a compiled part ends its run as
  ``non_finite``, as any non-finite command does.

A part that raises, returns the wrong count, type or shape, or non-finite numbers ends its run
with reason :data:`PLUGIN_ERROR` and a detail naming the part and what it should have returned;
the bundled parts are not checked (their tests do that).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rcmbench.jit import Kernel, is_ours

PLUGIN_ERROR = "plugin_error"  # a run's termination reason
NO_FAULT, FAULT_TERMS, FAULT_FEATURES, FAULT_LAW = range(4)  # the compiled step's last output
ROLES = {FAULT_TERMS: "terms", FAULT_FEATURES: "features", FAULT_LAW: "law"}
FLOAT, INT = "a float", "an integer"  # a scalar output's kind (else its output is an array of a shape)


class PluginFault(Exception):
    """A plug-in part broke its interface; the message is the run's termination detail."""


def one_line(e: BaseException) -> str:
    """``Type: the message's first line``."""
    lines = [ln for ln in str(e).strip().splitlines() if ln.strip()]
    return f"{type(e).__name__}: {lines[0].strip()}" if lines else type(e).__name__


def _describe(x) -> str:
    """What a part returned, in a few words."""
    if x is None:
        return "None"
    if isinstance(x, np.ndarray):
        return f"an array of shape {x.shape} ({x.dtype})"
    if isinstance(x, (tuple, list)):
        return f"a {type(x).__name__} of {len(x)}"
    return f"{type(x).__name__} {x!r}"[:80]


@dataclass(frozen=True)
class Contract:
    """What one part must return: ``outputs`` = (name, shape tuple or :data:`FLOAT` / :data:`INT`)."""

    role: str  # terms | features | law
    owner: str  # e.g. "controller 'dls' (rcmbench_example_plugin.dls.DampedLeastSquares)"
    outputs: tuple
    labels: tuple = ()  # (output name, its entries' names): how a non-finite entry is named

    def expected(self) -> str:
        def one(name, kind):
            if isinstance(kind, str):
                return f"{name}: {kind}"
            return f"{name}: {kind[0]} finite floats" if len(kind) == 1 else \
                f"{name}: {' x '.join(map(str, kind))} finite floats"

        return f"a tuple ({', '.join(one(n, k) for n, k in self.outputs)})"

    def fault(self, what: str) -> PluginFault:
        return PluginFault(f"{self.owner} {self.role} {what}; expected {self.expected()}")

    def _entries(self, name: str, a: np.ndarray) -> str:
        """The non-finite entries of output ``name``, by name (a feature's) or index."""
        bad = np.argwhere(~np.isfinite(a))
        names = dict(self.labels).get(name)
        if names is not None and a.ndim == 1:
            return ", ".join(names[i] for i in bad[:, 0])
        shown = ", ".join(f"{name}[{', '.join(map(str, ix))}]" for ix in bad[:4])
        return shown + (f" and {len(bad) - 4} more" if len(bad) > 4 else "") if a.ndim else name

    def check(self, out) -> tuple:
        """``out`` as the step takes it (float arrays, Python numbers), or PluginFault saying what is wrong."""
        if not isinstance(out, (tuple, list)) or len(out) != len(self.outputs):
            raise self.fault(f"returned {_describe(out)}")
        checked = []
        for (name, kind), x in zip(self.outputs, out):
            if kind == INT:
                if isinstance(x, (bool, int, np.integer, np.bool_)) or (isinstance(x, (float, np.floating))
                                                                         and float(x).is_integer()):
                    checked.append(int(x))
                    continue
                raise self.fault(f"returned {_describe(x)} as {name}")
            try:
                a = np.asarray(x) if isinstance(x, (np.ndarray, list, tuple, float, int, np.number)) else None
            except ValueError:  # a ragged list
                a = None
            if a is None or a.dtype.kind not in "biuf" or (kind == FLOAT and a.ndim != 0) or \
                    (kind != FLOAT and a.shape != kind):
                raise self.fault(f"returned {_describe(x)} as {name}")
            a = a.astype(float)
            if not np.isfinite(a).all():
                raise self.fault(f"returned non-finite {name}: {self._entries(name, a)}")
            checked.append(float(a) if kind == FLOAT else np.ascontiguousarray(a))
        return tuple(checked)


def _checked(fn, contract: Contract):
    """``fn`` whose every call is checked against ``contract`` (an exception it raises included)."""

    def call(*args):
        try:
            out = fn(*args)
        except Exception as e:
            raise PluginFault(f"{contract.owner} {contract.role} raised {one_line(e)}") from None
        return contract.check(out)

    call.__name__ = f"checked_{getattr(fn, '__name__', 'part')}"
    return call


def _module(part) -> str:
    fn = part.py_func if isinstance(part, Kernel) else part
    return getattr(fn, "__module__", "") or ""


class PluginGuard:
    """The contracts of a run's plug-in parts (none when every part is bundled)."""

    def __init__(self, sim, parts: tuple):
        """``sim`` a :class:`~rcmbench.sim.simulator.Simulation` being built; ``parts`` its step's
        (terms, law, features) functions (:func:`rcmbench.sim.step.composed_parts`)."""
        sc = sim.scenario
        nq, nb, nx, nf = sim.robot.nq, sim.nb, sim.rcm.extra_variables, sim.features.n
        n_rcm, n_active = sim.W_rcm.size, int(np.count_nonzero(sim.active))
        outputs = {
            "terms": (("J_rcm", (n_rcm, nq + nx)), ("v_rcm,des", (n_rcm,)), ("p_rcm", (3,)), ("lambda", FLOAT)),
            "law": (("u_dot", (n_active,)), ("exitflag", INT), ("fallback code", INT), ("fallback flag", INT)),
            "features": (("s", (nf,)), ("J_s", (nf, 6)), ("J_t", (nf, nq + nb))),
        }
        owners = {"terms": ("RCM model", sc.rcm.model, sim.rcm), "law": ("controller", sc.controller.name, sim.controller),
                  "features": ("feature set", sc.features.set, sim.features)}
        self.contracts: dict[str, Contract] = {}
        for role, part in zip(("terms", "law", "features"), parts):
            if is_ours(_module(part)):
                continue
            kind, name, obj = owners[role]
            cls = type(obj)
            labels = (("s", tuple(sim.features.names)),) if role == "features" else ()
            self.contracts[role] = Contract(role, f"{kind} '{name}' ({cls.__module__}.{cls.__qualname__})", outputs[role],
                                            labels)

    def __bool__(self) -> bool:
        return bool(self.contracts)

    def wrap(self, parts: tuple, python_forms: bool = False) -> tuple:
        """``parts`` with each plug-in part checked at every call (``python_forms``: a compiled
        part's Python form, called by Python)."""
        out = []
        for role, part in zip(("terms", "law", "features"), parts):
            if role in self.contracts:
                fn = part.py_func if python_forms and isinstance(part, Kernel) else part
                part = _checked(fn, self.contracts[role])
            out.append(part)
        return tuple(out)

    def fault(self, code: int) -> str:
        """The detail of a compiled step's fault code."""
        role = ROLES[code]
        contract = self.contracts.get(role)
        if contract is None:
            return f"the bundled {role} returned arrays of the wrong shape"
        return f"{contract.owner} {role} returned arrays of the wrong shape; expected {contract.expected()}"

    def crashed(self, e: Exception) -> str:
        """The detail of an exception out of a compiled step composed with plug-in parts."""
        owners = "; ".join(f"{c.owner} {c.role}" for c in self.contracts.values())
        return f"the step composed with {owners} raised {one_line(e)}"


__all__ = ["Contract", "PLUGIN_ERROR", "PluginFault", "PluginGuard"]
