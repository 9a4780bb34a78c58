"""Every bundled controller's law by name, for the step (composed per pair).

The laws share one signature (:class:`rcmbench.control.base.Controller`). The simulator's compiled
step is specialised with the controller's law (:func:`rcmbench.jit.specialize`): no dispatch, and
only the kernels a run uses compile. A controller whose law is not listed here still runs: the
same step, run by Python around it (:func:`rcmbench.sim.step.pair_step`).
"""

from __future__ import annotations

from rcmbench.control.hierarchical import qp3_law
from rcmbench.control.ik import ik_law
from rcmbench.control.pseudoinverse import pi1_law, pi2_law
from rcmbench.control.qp import qp1_law, qp2_law

LAWS = {f.__name__: f for f in (pi1_law, pi2_law, qp1_law, qp2_law, qp3_law, ik_law)}

