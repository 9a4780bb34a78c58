"""Every law the step composes, by name: the bundled controllers' laws, each QP's in its two forms.

The laws share one signature (:class:`rcmbench.control.base.Controller`). The simulator's compiled
step is specialised with the controller's law (:func:`rcmbench.jit.specialize`), in the form for its
model's kind of RCM rows (:func:`rcmbench.control.rows.form_for`): no dispatch, and only the kernels
a run uses compile (a QP's fallback once the run needs it: :mod:`rcmbench.control.fallback`). A
controller whose law is not listed here still runs: the same step, run by Python around it
(:func:`rcmbench.sim.step.pair_step`).
"""

from __future__ import annotations

from rcmbench.control.fallback import deferred_form
from rcmbench.control.hierarchical import qp3_law
from rcmbench.control.ik import ik_law
from rcmbench.control.pseudoinverse import pi1_law, pi2_law
from rcmbench.control.qp import qp1_law, qp2_law
from rcmbench.control.rows import form_for

LAWS = {f.__name__: f for law in (pi1_law, pi2_law, qp1_law, qp2_law, qp3_law, ik_law)
        for form in dict.fromkeys((form_for(law, False), form_for(law, True)))
        for f in dict.fromkeys((form, deferred_form(form)))}
