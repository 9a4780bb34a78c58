"""The trocar watch: a run whose shaft leaves the trocar ends there, whatever the RCM model.

lambda_geo = z_b^T (p_tro - p_b) / L_rod is where the trocar projects on the shaft b->e (SPEC
section 5). lambda_geo <= 0: the connector {b} has reached the trocar; lambda_geo >= 1: the tip
has come out of the body. Either ends the run with reason ``rcm_lost``, as do the optional limits
of ``[termination]``: the shaft outside the body ``lambda_geo L_rod`` below ``min_outside`` [mm],
inside it ``(1 - lambda_geo) L_rod`` below ``min_insertion`` [mm], or d_pivot above ``max_pivot`` [mm].
"""

from __future__ import annotations

import math

from rcmbench.config import TerminationConfig


class TrocarWatch:
    """``check(lambda_geo, d_pivot [mm])``: None while the shaft is safely in the trocar, else why not."""

    def __init__(self, term: TerminationConfig, L_rod_mm: float):
        self.L_rod = float(L_rod_mm)
        self.min_outside, self.min_insertion = term.min_outside, term.min_insertion
        self.lo = term.min_outside / self.L_rod  # lambda_geo must stay above this ...
        self.hi = 1.0 - term.min_insertion / self.L_rod  # ... and below this
        self.max_pivot = math.inf if term.max_pivot is None else term.max_pivot

    def check(self, lam_geo: float, d_pivot_mm: float) -> str | None:
        if not math.isfinite(lam_geo):
            return None  # a non-finite pose: the simulation's non_finite check ends the run
        if lam_geo <= 0.0:
            return f"the connector {{b}} reached the trocar: the shaft left it (lambda_geo = {lam_geo:.4f})"
        if lam_geo >= 1.0:
            return f"the tip came out of the body: the shaft left the trocar (lambda_geo = {lam_geo:.4f})"
        if lam_geo <= self.lo:
            return (f"shaft outside the body {lam_geo * self.L_rod:.1f} mm <= termination.min_outside "
                    f"{self.min_outside:g} mm (lambda_geo = {lam_geo:.4f})")
        if lam_geo >= self.hi:
            return (f"insertion {(1.0 - lam_geo) * self.L_rod:.1f} mm <= termination.min_insertion "
                    f"{self.min_insertion:g} mm (lambda_geo = {lam_geo:.4f})")
        if d_pivot_mm > self.max_pivot:
            return f"d_pivot {d_pivot_mm:.3f} mm > termination.max_pivot {self.max_pivot:g} mm"
        return None
