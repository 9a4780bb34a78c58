"""A run's parts as the engine's parts: the bundled ones by name, a Python one as a subclass of the
engine's interface (``rcmbench._engine.RcmModel``, ``Law``, ``FeatureSet``: nanobind trampolines), so
the one C++ step (:class:`rcmbench._engine.Stepper`) calls it as it calls its own.

A Python part is its class's function in the calling convention of its interface
(:class:`~rcmbench.rcm.base.RcmModel`'s ``terms``, :class:`~rcmbench.control.base.Controller`'s
``law``, :class:`~rcmbench.vision.features.FeatureSet`'s ``features``). Each adapter takes the
engine's record's fields (``RcmInput``, ``Problem``, ``FeatureInput``: its arrays as views of one new
float64 array per call, ``packed()``, laid out by ``layout()``; its numbers as attributes) in the
interface's order and units, calls the function,
and returns the engine's record (``RcmTerms``, ``LawResult``,
``FeatureValues``). A plug-in's function is checked at every call against its
:class:`~rcmbench.sim.plugin_guard.Contract`: one that raises, returns the wrong count, type or shape,
or non-finite numbers raises :class:`~rcmbench.sim.plugin_guard.PluginFault` out of the engine's
step, and the simulator ends the run as ``plugin_error`` with the part named.
"""

from __future__ import annotations

import numpy as np

from rcmbench import _engine as E
from rcmbench.control.base import SolveStatus
from rcmbench.control.rows import form_for
from rcmbench.sim.plugin_guard import FLOAT, INT, Contract, PluginFault, one_line
from rcmbench.scene.state import KinematicState

ENGINE_RCM = frozenset(E.rcm_model_names())
ENGINE_LAWS = frozenset(E.law_names())
ENGINE_FEATURES = frozenset(E.feature_set_names())
ENGINE_STATUS = {SolveStatus.OK: E.SolveStatus.ok, SolveStatus.FALLBACK: E.SolveStatus.fallback,
                 SolveStatus.FAILED: E.SolveStatus.failed}


def checked(fn, contract: Contract):
    """``fn`` whose every call is checked against ``contract``."""

    def call(*args):
        try:
            out = fn(*args)
        except PluginFault:
            raise
        except Exception as e:
            raise PluginFault(f"{contract.owner} {contract.role} raised {one_line(e)}") from None
        return contract.check(out)

    return call


class Unpacked:
    """A record's arrays as new writeable C-ordered float64 arrays: views of its ``packed()`` array (new at
    every call: a part that keeps or changes an argument touches only its own step's copy), by the
    record's ``layout()``, read again whenever the packed size changes."""

    __slots__ = ("size", "views")

    def __init__(self):
        self.size, self.views = -1, ()

    def __call__(self, record) -> list[np.ndarray]:
        flat = record.packed()
        if flat.size != self.size:  # (slice, shape) per field; no shape for a vector, its slice is its view
            self.views = tuple((slice(at, at + int(np.prod(shape))), shape if len(shape) > 1 else None)
                               for at, shape in record.layout())
            self.size = flat.size
        return [flat[at] if shape is None else flat[at].reshape(shape) for at, shape in self.views]


def owner(kind: str, name: str, part) -> str:
    """How a fault names a part: ``controller 'dls' (module.Class)``."""
    cls = type(part)
    return f"{kind} '{name}' ({cls.__module__}.{cls.__qualname__})"


class PythonRcmModel(E.RcmModel):
    """An RCM model's ``terms(p_b, p_e, R, bJ_b, eJ_e, L_rod, lambda_3, p_tro, params) -> (J_rcm,
    v_rcm,des, p_rcm, lambda)`` (SI) as the engine's ``RcmModel``."""

    def __init__(self, model, fn, n_rows: int):
        super().__init__()
        self.model, self.fn, self.n_rows = model, fn, int(n_rows)
        self.n_extra, self.is_inequality = int(model.extra_variables), bool(model.inequality)
        self.params = np.asarray(model.parameters(), dtype=float)
        self.unpack = Unpacked()
        # the step's corrections (RcmModel.margins, rcmbench.sim.corrections): for a model with margins only
        self.n_corrections = int(getattr(model, "corrections", 0) or 0) if model.inequality else 0

    def terms(self, inp):
        p_b, p_e, R, bJ, eJ, p_tro = self.unpack(inp)
        J, v, p_rcm, lam = self.fn(p_b, p_e, R, bJ, eJ, inp.scope.L_rod, inp.lambda3, p_tro, self.params)
        return E.RcmTerms(J, v, p_rcm, lam)

    def rows(self):
        return self.n_rows

    def extra_variables(self):
        return self.n_extra

    def inequality(self):
        return self.is_inequality

    def corrections(self):
        return self.n_corrections

    def margins(self, inp):
        """The model's ``margins(kin)`` [m] at the engine's state (one per row, finite), else a PluginFault."""
        p_b, p_e, R, bJ, eJ, _ = self.unpack(inp)
        kin = KinematicState(None, p_b, p_e, R, bJ, eJ, None, inp.scope.L_rod, p_e, R)
        name = type(self.model).__name__
        try:
            m = self.model.margins(kin)
        except Exception as e:  # a plug-in's error ends the run, naming it
            raise PluginFault(f"RCM model {name}.margins raised {one_line(e)}") from e
        m = np.asarray(m if m is not None else np.zeros(0), dtype=float)
        if m.shape != (self.n_rows,) or not np.all(np.isfinite(m)):
            raise PluginFault(f"RCM model {name}.margins returned {m.shape} {'non-finite ' if m.size and not np.all(np.isfinite(m)) else ''}"
                              f"values; expected ({self.n_rows},) finite margins [m] (or corrections = 0)")
        return m


class PythonFeatureSet(E.FeatureSet):
    """A feature set's ``features(Xc, uv, s_prev, params, cJ_c[, options]) -> (s, J_s, J_t)`` as the
    engine's ``FeatureSet``."""

    def __init__(self, features, fn):
        super().__init__()
        self.fn, self.n = fn, int(features.n)
        self.params = np.asarray(features.parameters(), dtype=float)
        self.options = features.feature_options()  # (options,) for a set that reads options
        self.unpack = Unpacked()

    def features(self, inp):
        Xc, uv, s_prev, cJ = self.unpack(inp)
        s, J_s, J_t = self.fn(Xc, uv, s_prev, self.params, cJ, *self.options)
        return E.FeatureValues(s, J_s, J_t)

    def size(self):
        return self.n


class PythonLaw(E.Law):
    """A controller's ``law(J_t, J_rcm, s_dot_des, v_rcm,des, lb, ub, W_u, W_s, W_rcm, J_s, bJ_b, L_rod,
    lambda, u_pref, rcm_inequality[, options]) -> (u_dot, exitflag, fallback code, fallback flag)``,
    its codes read by the controller's ``result``, as the engine's ``Law``."""

    def __init__(self, controller, fn, name: str):
        """``name``: how a fault names the controller."""
        super().__init__()
        self.controller, self.fn, self.name = controller, fn, name
        self.options = controller.law_options()  # (options,) for a controller that reads options
        self.unpack = Unpacked()

    def solve(self, p):
        J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ, u_pref = self.unpack(p)
        out = self.fn(J_t, J_rcm, sdot, v_rcm, lb, ub, W_u, W_s, W_rcm, J_s, bJ, p.L_rod, p.lam, u_pref,
                      p.rcm_inequality, *self.options)
        try:
            res = self.controller.result(*out)
            return E.LawResult(res.u_dot, ENGINE_STATUS[res.status], str(res.note))
        except Exception as e:
            raise PluginFault(f"{self.name} result raised {one_line(e)}") from None


def contracts(sim, plugins: set[str]) -> dict[str, Contract]:
    """The contracts of ``sim``'s parts in ``plugins`` (roles: terms, law, features): what each must
    return, with this run's shapes."""
    sc = sim.scenario
    nq, nb, nx, nf = sim.robot.nq, sim.nb, sim.rcm.extra_variables, sim.features.n
    n_rcm, n_active = sim.W_rcm.size, int(np.count_nonzero(sim.active))
    outputs = {
        "terms": (("J_rcm", (n_rcm, nq + nx)), ("v_rcm,des", (n_rcm,)), ("p_rcm", (3,)), ("lambda", FLOAT)),
        "law": (("u_dot", (n_active,)), ("exitflag", INT), ("fallback code", INT), ("fallback flag", INT)),
        "features": (("s", (nf,)), ("J_s", (nf, 6)), ("J_t", (nf, nq + nb))),
    }
    owners = {"terms": owner("RCM model", sc.rcm.model, sim.rcm), "law": owner("controller", sc.controller.name,
                                                                                sim.controller),
              "features": owner("feature set", sc.features.set, sim.features)}
    labels = {"features": (("s", tuple(sim.features.names)),)}
    return {role: Contract(role, owners[role], outputs[role], labels.get(role, ())) for role in plugins}


def engine_parts(sim, rcm_options, feature_options) -> tuple:
    """``(rcm, features, law)``: ``sim``'s three parts as the engine's, the bundled ones by name
    (``rcm_options``, ``feature_options``: their engine options), a plug-in's (or a bundled name's
    subclass) through its adapter, checked at every call against its contract."""
    sc = sim.scenario
    python = set()
    if not (sc.rcm.model in ENGINE_RCM and _bundled(sim.rcm)):
        python.add("terms")
    if not (sc.controller.name in ENGINE_LAWS and _bundled(sim.controller)):
        python.add("law")
    if not (sc.features.set in ENGINE_FEATURES and _bundled(sim.features)):
        python.add("features")
    found = contracts(sim, python)
    rcm = (PythonRcmModel(sim.rcm, checked(type(sim.rcm).terms, found["terms"]), sim.W_rcm.size) if "terms" in python
           else E.rcm_model(sc.rcm.model, rcm_options))
    features = (PythonFeatureSet(sim.features, checked(type(sim.features).features, found["features"]))
                if "features" in python else E.feature_set(sc.features.set, feature_options))
    if "law" in python:
        fn = form_for(type(sim.controller).law, bool(sim.rcm.inequality))
        law = PythonLaw(sim.controller, checked(fn, found["law"]), found["law"].owner)
    else:
        law = E.law(sc.controller.name)
    return rcm, features, law


def _bundled(part) -> bool:
    """Whether ``part``'s class is rcmbench's own (a plug-in may subclass a bundled class)."""
    return type(part).__module__.split(".")[0] == "rcmbench"
