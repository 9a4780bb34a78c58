"""The C++ step engine's tables (cpp/include/rcmbench/registry.hpp, trace.hpp) against Python's: the
same trace columns, every bundled part and no other, an unknown part refused by name. (Its steps
against the Python forms of the parts: tests/sim/test_step.py; its traces against the references:
tests/sim/test_reference.py.)"""

import pytest

from rcmbench.registry import CONTROLLERS
from rcmbench.sim.engine_parts import ENGINE_FEATURES, ENGINE_LAWS, ENGINE_RCM
from rcmbench.sim.trace import trace_columns


def test_the_engines_trace_columns_are_the_trace_format():
    from rcmbench import _engine

    for nt, nf in ((6, 4), (7, 2), (9, 3)):
        assert _engine.trace_columns(nt, nf) == trace_columns(nt, nf)


def test_the_engine_has_every_bundled_part_and_no_other():
    from rcmbench.registry import FEATURE_SETS, RCM_MODELS

    assert ENGINE_RCM == set(RCM_MODELS.bundled)
    assert ENGINE_LAWS == set(CONTROLLERS.bundled)
    assert ENGINE_FEATURES == set(FEATURE_SETS.bundled)


@pytest.mark.parametrize("what, name", [("rcm_model", "rcm9"), ("law", "qp9"), ("feature_set", "5dof")])
def test_an_unknown_part_is_refused_by_name(what, name):
    from rcmbench import _engine

    args = {"rcm_model": (name, _engine.RcmOptions()), "law": (name,), "feature_set": (name, _engine.PolygonOptions())}
    bundled = ", ".join(getattr(_engine, f"{what}_names")())
    with pytest.raises(ValueError, match=f"unknown .*'{name}'; bundled: {bundled}$"):
        getattr(_engine, what)(*args[what])
