"""The shape of a scenario's equality system ``[J_t; J_rcm] u_dot = [s_dot_des; v_rcm,des]``: rows against variables.

rows = M features + N_rcm RCM rows (none for an inequality model such as the VFI); variables = the arm's
joints + the bending angles + the model's extra variables (RCM 3's lambda_3, unless it is held constant).

- **square** (rows = variables): one solution. PI 1, PI 2 and QP 1 give the same joint velocity while
  no bound is active (QP 1 then differs only where it clips to the joint or velocity limits).
- **redundant** (rows < variables): PI 1, PI 2 and QP 1 (isotropic W_u) all take the minimum-norm
  solution while the tasks are compatible and no bound is active; a posture task or W_u tell them apart.
- **over-determined** (rows > variables): the task and the RCM conflict, and each controller settles it
  its own way (PI 1 least squares over both, PI 2 the RCM first, QP 1 its fallback, QP 2/QP 3 the task
  as a cost).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class TaskShape:
    feature_rows: int
    rcm_rows: int
    variables: int

    @property
    def rows(self) -> int:
        return self.feature_rows + self.rcm_rows

    @property
    def kind(self) -> str:
        return "square" if self.rows == self.variables else ("redundant" if self.rows < self.variables else
                                                              "over-determined")

    def text(self) -> str:
        """``square: 4 + 2 rows, 6 variables``."""
        return f"{self.kind}: {self.feature_rows} + {self.rcm_rows} rows, {self.variables} variables"

    def consequence(self) -> str:
        """What the shape means for comparing the controllers on it (one line)."""
        return {
            "square": "PI 1, PI 2 and QP 1 coincide while no bound is active",
            "redundant": "PI 1, PI 2 and QP 1 take the same minimum-norm velocity while no bound is active",
            "over-determined": "the controllers settle the task-RCM conflict differently",
        }[self.kind]


def task_shape(sc) -> TaskShape:
    """The :class:`TaskShape` of a validated scenario (:class:`rcmbench.config.ScenarioConfig`)."""
    from rcmbench.registry import RCM_MODELS

    model = RCM_MODELS[sc.rcm.model]
    rcm_rows = 0 if model.inequality else model.rows(sc.rcm)
    extra = model.extra_variables - (1 if model.extra_variables and getattr(sc.rcm, "const_lambda", False) else 0)
    bending = 0 if sc.scene.scope.bending_locked else sc.scene.scope.n_bend  # locked: held at zero
    variables = sc.scene.robot.n_joints + bending + extra
    return TaskShape(sc.features.n_features, rcm_rows, variables)
