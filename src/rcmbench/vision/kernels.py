"""Every bundled feature set's function by name, for the step (composed per run's parts).

Like :mod:`rcmbench.rcm.kernels` and :mod:`rcmbench.control.laws`: the names the composed step's
cache is kept under. A plug-in's compiled function is named by its module and a digest of its
source (:func:`rcmbench.sim.step.pair_step`).
"""

from __future__ import annotations

from rcmbench.vision.features import polygon_feature_set

FEATURES = {f.__name__: f for f in (polygon_feature_set,)}
