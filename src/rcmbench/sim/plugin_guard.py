"""A plug-in part's contract: what it must return, checked where the engine calls it, so a broken one
ends its run, never the process.

A plug-in's part (an RCM model's ``terms``, a controller's ``law``, a feature set's ``features``,
from an entry point or a class registered from a module) is code rcmbench cannot vouch for. The
engine calls it through its adapter (:mod:`rcmbench.sim.engine_parts`), which checks every output
against the part's :class:`Contract` (how many outputs, each an array of the exact shape or an
integer / a float, every number finite). A part that raises, returns the wrong count, type or
shape, or non-finite numbers ends its run with reason :data:`PLUGIN_ERROR` and a detail naming the
part and what it should have returned; the bundled parts are the engine's own (their tests check
them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PLUGIN_ERROR = "plugin_error"  # a run's termination reason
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
            if type(x) is np.ndarray and x.dtype == np.float64 and x.shape == kind:  # the usual case, fast
                r = x.ravel()
                total = r.dot(r)  # finite unless an entry is not (or squares overflow: then the full check)
                if total - total == 0.0 or np.isfinite(x).all():
                    checked.append(x)
                    continue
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


__all__ = ["Contract", "FLOAT", "INT", "PLUGIN_ERROR", "PluginFault", "one_line"]
