"""Validated scene and scenario files (TOML in, pydantic models out).

Everything a user writes is in the paper's units: lengths in mm, angles in degrees, times in
seconds, joint velocities in deg/s. The models keep those units; the scene and simulator
convert to SI once, when they are built.

Bad input raises :class:`ConfigError` before anything runs. Its message names every offending
field (dotted path) and says what is allowed.
"""

from __future__ import annotations

import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, Strict, ValidationError, field_validator, model_validator

from rcmbench import registry as registry_module
from rcmbench.robot_files import ArmError, ArmSpec, arm_spec
from rcmbench.toml_scan import scan

# Every number a user writes is finite (the models refuse NaN and inf) and of its declared type:
# no string stands for a number or a boolean, no float for a count (pydantic strict scalars).
Float = Annotated[float, Strict()]  # an int is accepted where a float is meant (TOML writes 10 for 10.0)


def Num(**bounds):  # noqa: N802 - a type, spelt like one
    """A strict finite float with pydantic bounds (``gt``, ``ge``, ``lt``, ``le``)."""
    return Annotated[float, Strict(), Field(**bounds)]


Int = Annotated[int, Strict()]
Bool = Annotated[bool, Strict()]
Name = Annotated[str, Strict(), Field(min_length=1, max_length=200)]
Length = Num(ge=-1e4, le=1e4)  # a position coordinate [mm]: within 10 m
Angle = Num(ge=-720.0, le=720.0)  # [deg]
Vec3 = tuple[Length, Length, Length]
PositiveFloat = Num(gt=0.0)
Gain = Num(ge=0.0, le=1e4)  # [1/s]
WeightValue = Num(ge=1e-12, le=1e12)
JointSpeed = Num(ge=1e-3, le=1e5)  # [deg/s]
Feature = Num(ge=-1e5, le=1e5)  # a feature value (px, mm or deg)

DEFAULT_WALL_S = 600.0  # a run's wall-clock limit [s] (docs/decisions.md, "A run's wall-clock limit")
MAX_WALL_S = 7 * 86400.0  # the largest limit a file may set [s]: a week
MAX_STEPS = 100_000  # control steps per run (T / dt + 1): about 10 MB of trace per 10 000 steps
MAX_FILE_BYTES = 1 << 20  # a scene, scenario, case or sweep file: at most 1 MiB
MAX_DEPTH = 16  # tables and arrays nested at most this deep in a file
MAX_KEYS = 10_000  # key/value pairs in a file (the bundled ones hold at most 262)


class ConfigError(ValueError):
    """A scene or scenario file that cannot be run. ``problems`` lists ``(field, message)``."""

    def __init__(self, source: str, problems: list[tuple[str, str]]):
        self.source = source
        self.problems = problems
        lines = [f"{source}: invalid configuration"]
        lines += [f"  {field}: {msg}" for field, msg in problems]
        super().__init__("\n".join(lines))


class _Strict(BaseModel):
    """Base of every config table: unknown keys are errors, numbers finite, scalars of their declared type."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


# --------------------------------------------------------------------------------------------
# Scene
# --------------------------------------------------------------------------------------------
class Pose(_Strict):
    """A rigid transform: translation ``xyz`` [mm], roll-pitch-yaw ``rpy`` [deg] (URDF order)."""

    xyz: Vec3 = (0.0, 0.0, 0.0)  # [mm]
    rpy: tuple[Angle, Angle, Angle] = (0.0, 0.0, 0.0)  # [deg]


class RobotConfig(_Strict):
    """The arm holding the laparoscope: a bundled one (``ur5``, ``ur10``, ``panda``, ``xarm7``) or
    ``model = "urdf"`` with the ``urdf`` file's path and the ``flange`` frame {b} is mounted on.
    ``locked_joints`` are held at zero (a bundled arm's defaults: the Panda's fingers). ``q0`` has
    one angle per actuated joint, in URDF order, inside the joint limits."""

    model: Name = "ur5"
    urdf: Annotated[str, Strict(), Field(min_length=1, max_length=4096)] | None = None  # model = "urdf" only
    flange: Name | None = None  # default: the bundled arm's flange
    locked_joints: tuple[Name, ...] = Field(default=(), max_length=64)
    base: Pose = Pose()  # pose of the robot base in {s}
    q0: tuple[Angle, ...] = Field(min_length=1, max_length=64)  # initial joint angles [deg]
    joint_velocity_limit: JointSpeed = 180.0  # [deg/s], the same for every joint
    joint_lower: tuple[Angle, ...] | None = None  # [deg]; None: the URDF's limits
    joint_upper: tuple[Angle, ...] | None = None  # [deg]; None: the URDF's limits

    def arm(self) -> ArmSpec:
        """The arm this table names (:func:`rcmbench.robot_files.arm_spec`)."""
        return arm_spec(self.model, self.urdf, self.flange, self.locked_joints)

    def limits_deg(self, arm: ArmSpec | None = None) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """``(lower, upper)`` joint limits [deg]: this table's, else the URDF's."""
        arm = arm or self.arm()
        return (self.joint_lower or tuple(j.lower_deg for j in arm.joints),
                self.joint_upper or tuple(j.upper_deg for j in arm.joints))

    @model_validator(mode="after")
    def _limits(self):
        try:
            arm = self.arm()
        except ArmError as e:
            raise ValueError(str(e)) from None
        n = arm.n_joints
        for name in ("q0", "joint_lower", "joint_upper"):
            v = getattr(self, name)
            if v is not None and len(v) != n:
                raise ValueError(f"{name} needs {n} values [deg] ({arm.name} has {n} actuated joints: "
                                 f"{', '.join(j.name for j in arm.joints)}), got {len(v)}")
        lower, upper = self.limits_deg(arm)
        if any(lo >= hi for lo, hi in zip(lower, upper)):
            raise ValueError("joint_lower must be below joint_upper for every joint")
        outside = [f"q{i + 1} = {q:g} not in [{lo:g}, {hi:g}]" for i, (q, lo, hi) in enumerate(zip(self.q0, lower, upper))
                   if not lo <= q <= hi]
        if outside:
            raise ValueError("q0 must lie inside the joint limits [deg]: " + "; ".join(outside))
        return self

    @property
    def n_joints(self) -> int:
        return len(self.q0)


class ScopeConfig(_Strict):
    """The laparoscope: a straight rigid shaft from {b} to {e}, then the camera {c}.

    rigid: {c} = {e}. flexible: a constant-curvature bending section of length ``L_bend`` [mm]
    with two actuated bending angles (about x and y of {e}) between {e} and {c}, limited to
    +-``bend_limit`` [deg] and +-``bend_velocity_limit`` [deg/s]; ``bending_locked`` holds them
    at zero (a rigid scope of length L_rod + L_bend, solved with the flexible decision vector).
    """

    kind: Literal["rigid", "flexible"] = "rigid"
    L_rod: Num(gt=0.0, le=5000.0)  # shaft length |b->e| [mm]
    mount: Pose = Pose()  # pose of {b} relative to the flange frame tool0
    L_bend: Num(gt=0.0, le=1000.0) | None = None  # [mm], flexible only
    bend_limit: Float = Field(default=90.0, gt=0.0, le=180.0)  # [deg]
    bend_velocity_limit: JointSpeed = 90.0  # [deg/s]
    bending_locked: Bool = False

    @model_validator(mode="after")
    def _kind(self):
        if self.kind == "flexible" and self.L_bend is None:
            raise ValueError("a flexible scope needs L_bend [mm], the length of its bending section")
        if self.kind == "rigid" and (self.L_bend is not None or self.bending_locked):
            raise ValueError("L_bend and bending_locked apply to kind = 'flexible' only")
        return self

    @property
    def n_bend(self) -> int:
        return 2 if self.kind == "flexible" else 0


class TrocarConfig(_Strict):
    """The incision point p_tro: either given in {s} [mm], or placed on the shaft at q0.

    ``lambda0`` = L_out / L_rod at the initial configuration, in (0, 1).
    """

    position: Vec3 | None = None  # [mm] in {s}
    lambda0: Float | None = Field(default=None, gt=0.0, lt=1.0)

    @model_validator(mode="after")
    def _one_of(self):
        if (self.position is None) == (self.lambda0 is None):
            raise ValueError("give exactly one of 'position' [mm] or 'lambda0' in (0, 1)")
        return self


MAX_CAMERA_PX = 4096  # [px] a side of the camera image: a 4K sensor (an image of 4096 x 4096 x 3 bytes is 50 MB)


class CameraConfig(_Strict):
    """Pinhole camera at the scope tip: fx = fy = (max(width, height)/2) / tan(view_angle/2)."""

    width: Int = Field(default=256, gt=0, le=MAX_CAMERA_PX)  # [px]
    height: Int = Field(default=256, gt=0, le=MAX_CAMERA_PX)  # [px]
    view_angle: Float = Field(gt=0.0, lt=180.0)  # [deg], CoppeliaSim's perspective angle


class TargetConfig(_Strict):
    """The planar green rectangle, lying in a horizontal plane, facing +z of {s}."""

    width: Num(gt=0.0, le=1e4)  # long side [mm]
    height: Num(gt=0.0, le=1e4)  # short side [mm]
    yaw: Angle = 0.0  # angle of the long side about z of {s} [deg]

    @model_validator(mode="after")
    def _long_side(self):
        if self.width <= self.height:
            raise ValueError(
                f"width ({self.width} mm) must exceed height ({self.height} mm): the orientation feature "
                "alpha (long axis) is undefined for a square"
            )
        return self


class SceneConfig(_Strict):
    """Everything fixed about the world: robot, scope, trocar, camera, target geometry."""

    name: Name = "scene"
    robot: RobotConfig
    scope: ScopeConfig
    trocar: TrocarConfig
    camera: CameraConfig
    target: TargetConfig


# --------------------------------------------------------------------------------------------
# Target trajectories
# --------------------------------------------------------------------------------------------
class StaticTrajectory(_Strict):
    """p_tar(t) = position [mm]."""

    kind: Literal["static"]
    position: Vec3


class LineTrajectory(_Strict):
    """p_tar(t) = start + (end - start) * min(t, T)/T [mm] (the paper's Eq. for Cases 1-4)."""

    kind: Literal["line"]
    start: Vec3
    end: Vec3


class HelixTrajectory(_Strict):
    """p_tar(t) = center + [r cos(2 pi n t/T + phase), r sin(2 pi n t/T + phase), rise t/T] [mm]."""

    kind: Literal["helix"]
    center: Vec3
    radius: Num(gt=0.0, le=1e4)  # [mm]
    rise: Length  # total z travel over T [mm]
    turns: Num(gt=0.0, le=1e3) = 1.0
    phase: Angle = 0.0  # [deg]


class WaypointTrajectory(_Strict):
    """User waypoints at given times [s], positions [mm], interpolated linearly or by a C1 spline."""

    kind: Literal["waypoints"]
    times: tuple[Num(ge=0.0, le=1e6), ...] = Field(min_length=2, max_length=10_000)  # [s]
    positions: tuple[Vec3, ...] = Field(min_length=2, max_length=10_000)
    interpolation: Literal["linear", "pchip", "cubic"] = "linear"

    @model_validator(mode="after")
    def _consistent(self):
        if len(self.times) != len(self.positions):
            raise ValueError(
                f"times ({len(self.times)}) and positions ({len(self.positions)}) must have the same length"
            )
        if any(b <= a for a, b in zip(self.times, self.times[1:])):
            raise ValueError("times must be strictly increasing [s]")
        return self


class FigureEightTrajectory(_Strict):
    """A figure eight in the horizontal target plane [mm]:
    p_tar(t) = center + [a sin(w t), b sin(2 w t) / 2, 0], w = 2 pi n / T."""

    kind: Literal["figure8"]
    center: Vec3
    a: Num(gt=0.0, le=1e4) = 40.0  # half width along x [mm]
    b: Num(gt=0.0, le=1e4) = 40.0  # height of each lobe along y [mm]
    turns: Num(gt=0.0, le=1e3) = 1.0


Trajectory = Annotated[
    Union[StaticTrajectory, LineTrajectory, HelixTrajectory, WaypointTrajectory, FigureEightTrajectory],
    Field(discriminator="kind"),
]


# --------------------------------------------------------------------------------------------
# Task, RCM model, controller
# --------------------------------------------------------------------------------------------


class FeatureStep(_Strict):
    """A step change of the desired features at ``time`` [s] to ``desired`` (same units)."""

    time: Num(ge=0.0, le=1e6)  # [s]
    desired: tuple[Feature, ...] = Field(max_length=16)


class FeatureConfig(_Strict):
    """The visual task. ``desired`` in (px, px, mm, deg); ``depth`` selects the depths used in J_t.

    depth = "true": each vertex's true depth; "s3": every vertex at depth s3 (an estimate from
    the image); "desired": every vertex at Z* (a constant guess).
    """

    set: Name = "4dof"  # a feature set's name (rcmbench.registry.FEATURE_SETS)
    desired: tuple[Feature, ...] | None = Field(default=None, max_length=16)
    z_star: Num(gt=0.0, le=1e4) = 100.0  # desired depth Z* [mm]
    depth: Literal["true", "s3", "desired"] = "true"
    step: FeatureStep | None = None  # optional step change of the desired features
    options: dict[Name, Float] = Field(default_factory=dict, max_length=64)  # the set's own (its option_defaults)

    @field_validator("set")
    @classmethod
    def _known(cls, v: str) -> str:
        return _registered("FEATURE_SETS", "feature set", v)

    @model_validator(mode="after")
    def _own_options(self):
        check_part_options("features.options", "feature set", self.set, registry_module.FEATURE_SETS[self.set],
                           self.options)
        return self

    @model_validator(mode="after")
    def _desired(self):
        n = self.n_features
        if self.desired is not None and len(self.desired) != n:
            raise ValueError(f"desired needs {n} values for feature set '{self.set}', got {len(self.desired)}")
        if self.step is not None and len(self.step.desired) != n:
            raise ValueError(f"step.desired needs {n} values for feature set '{self.set}', got {len(self.step.desired)}")
        return self

    @property
    def n_features(self) -> int:
        return len(registry_module.FEATURE_SETS[self.set].names)

    def desired_values(self) -> tuple[float, ...]:
        return self.desired if self.desired is not None else tuple(registry_module.FEATURE_SETS[self.set].defaults)


def _check_pair(model_name: str, controller_name: str) -> None:
    """Refuse a controller the RCM model does not run with, saying why and which would."""
    models, controllers = registry_module.RCM_MODELS, registry_module.CONTROLLERS
    model, ctrl = models[model_name], controllers[controller_name]
    if model.inequality and not ctrl.accepts_inequalities:
        unusable = controllers.broken()  # a broken plug-in is left out of the list, not raised in its place
        able = [k for k in controllers if k not in unusable and controllers[k].accepts_inequalities]
        raise ValueError(f"rcm model '{model_name}' gives inequality rows (J_rcm u_dot <= v); controller "
                         f"'{controller_name}' takes equalities only; controllers that accept inequalities: "
                         f"{', '.join(able) or 'none'}")
    if model.controllers is not None and controller_name not in model.controllers:
        raise ValueError(f"rcm model '{model_name}' runs with controllers {', '.join(sorted(model.controllers))} only, "
                         f"not '{controller_name}'")


def _registered(registry: str, what: str, name: str) -> str:
    """``name`` if it is a key of ``rcmbench.registry.<registry>``, else a ValueError listing the keys."""
    keys = getattr(registry_module, registry)
    if name not in keys:
        raise ValueError(f"unknown {what} '{name}'; allowed: {', '.join(sorted(keys))}")
    return name


class RcmConfig(_Strict):
    """Which RCM formulation (SPEC section 5) and its options."""

    model: Name
    plane: Literal["s", "rcm"] | None = None  # RCM 1 only: tangent-plane normal
    n_rcm: Int = Field(default=2, ge=2, le=3)  # 2 (lateral rows) or 3 (and the axial row)
    closed_loop: Bool = False
    const_lambda: Bool = False  # RCM 3 only: hold lambda_3 at its initial value
    # the VFI (``vfi``): safe radius about the trocar [mm], approach gain eta [1/s], insertion bounds on lambda_geo
    r_max: Num(gt=0.0, le=1e3) | None = None
    eta: Num(gt=0.0, le=1e3) | None = None
    lambda_min: Num(ge=0.0, le=1.0) | None = None
    lambda_max: Num(ge=0.0, le=1.0) | None = None
    form: Literal["polygon", "squared"] | None = None  # the VFI's rows (rcm/vfi.py; default polygon)
    sides: Int | None = Field(default=None, ge=3, le=32)  # the VFI polygon's sides (default 16)
    options: dict[Name, Float] = Field(default_factory=dict, max_length=64)  # a plug-in model's own numbers

    @field_validator("model")
    @classmethod
    def _known(cls, v: str) -> str:
        return _registered("RCM_MODELS", "RCM model", v)

    @model_validator(mode="after")
    def _options(self):
        model = registry_module.RCM_MODELS[self.model]
        for name in OPTIONAL_RCM_FIELDS:
            value = getattr(self, name)
            if value not in (None, {}) and name not in model.option_fields:
                allowed = ", ".join(sorted(model.option_fields)) or "none of them"
                raise ValueError(f"rcm.{name} does not apply to rcm model '{self.model}' (its options: {allowed})")
        if self.options:
            check_part_options("rcm.options", "rcm model", self.model, model, self.options)
        model.check_options(self)
        return self


def check_part_options(field: str, kind: str, name: str, cls, options: dict) -> None:
    """Refuse an option ``cls`` does not read (its ``option_defaults``' keys), naming it and the allowed ones."""
    allowed = getattr(cls, "option_defaults", {}) or {}
    unknown = [k for k in options if k not in allowed]
    if unknown:
        raise ValueError(f"{field}.{unknown[0]} is not an option of {kind} '{name}' (its options: "
                         f"{', '.join(sorted(allowed)) or 'none'})")


OPTIONAL_RCM_FIELDS = ("r_max", "eta", "lambda_min", "lambda_max", "form", "sides", "options")  # read only by the models naming them


Weight = Union[WeightValue, Annotated[tuple[WeightValue, ...], Field(min_length=1, max_length=64)]]


class Gains(_Strict):
    """K_s: feature gain [1/s] (scalar or one per feature); K_rcm: RCM error gain [1/s]."""

    K_s: Union[Gain, Annotated[tuple[Gain, ...], Field(min_length=1, max_length=16)]] = 1.0
    K_rcm: Gain = 5.0


class Weights(_Strict):
    """Positive diagonal weights (scalar, or one value per row/variable).

    W_u on the decision vector, W_s on the feature residual [1/(px, px, mm, deg)^2],
    W_rcm on the RCM residual [1/(m/s)^2].
    """

    W_u: Weight = 1e-3
    W_s: Weight = 1.0
    W_rcm: Weight = 1e4


class ControllerConfig(_Strict):
    """The velocity-level controller (SPEC section 6) with its gains and weights.

    ``posture_gain`` K_p [1/s] > 0 adds a joint-centring posture task, served last: the preferred
    velocity ``u_pref = K_p (q_mid - q)`` (q_mid the middle of each joint's limits) in the null space
    of the tasks (PI 1, PI 2, IK) or as the target of the effort term ``(u_dot - u_pref)' W_u
    (u_dot - u_pref)`` (QP 1-3). 0 (default): none, the minimum-norm (W_u-weighted) solution. It
    matters on redundant arms (7 DoF), whose RCM and 4-DoF task leave a null space."""

    name: Name
    gains: Gains = Gains()
    weights: Weights = Weights()
    posture_gain: Gain = 0.0  # [1/s]
    options: dict[Name, Float] = Field(default_factory=dict, max_length=64)  # the controller's own (its option_defaults)

    @field_validator("name")
    @classmethod
    def _known(cls, v: str) -> str:
        return _registered("CONTROLLERS", "controller", v)

    @model_validator(mode="after")
    def _own_options(self):
        check_part_options("controller.options", "controller", self.name, registry_module.CONTROLLERS[self.name],
                           self.options)
        return self


class LimitsConfig(_Strict):
    """Bounds the QP controllers honour (PI and IK ignore them, as in the paper)."""

    joint_velocity: JointSpeed | None = None  # [deg/s]; None: the scene's limit
    joint_position: Bool = True  # honour the joint position limits through dt
    lambda_margin: Float = Field(default=1e-3, gt=0.0, lt=0.5)  # lambda_3 in [m, 1 - m]


class PerturbationConfig(_Strict):
    """What the controller gets wrong about the world (robustness dimensions; defaults: none).

    - ``image_noise_px``: zero-mean Gaussian noise, this standard deviation [px], added to every
      vertex pixel the controller measures (the true projection decides visibility).
    - ``depth_bias``: the depths used in J_t are multiplied by this factor.
    - ``trocar_error_mm``: the controller believes the trocar at p_tro + delta, |delta| this [mm],
      in a direction drawn uniformly on the sphere from the run's seed (or ``trocar_offset_mm``,
      an explicit delta); the patient's pivot stays at p_tro and d_pivot is measured against it.
    - ``focal_error_pct``: the controller's fx, fy are (1 + e/100) times the true ones (in the
      interaction matrices and in the desired area a*).
    - ``latency_steps``: the controller acts on the features measured this many steps earlier.
    - ``velocity_limit_scale``: the joint velocity limits of the QP controllers are scaled.
    """

    image_noise_px: Num(ge=0.0, le=1e3) = 0.0
    depth_bias: Num(ge=1e-3, le=1e3) = 1.0
    trocar_error_mm: Num(ge=0.0, le=1e3) = 0.0
    trocar_offset_mm: Vec3 | None = None
    focal_error_pct: Float = Field(default=0.0, gt=-90.0, lt=900.0)
    latency_steps: Int = Field(default=0, ge=0, le=1000)
    velocity_limit_scale: Num(ge=1e-3, le=1e3) = 1.0

    @model_validator(mode="after")
    def _one_trocar_error(self):
        if self.trocar_offset_mm is not None and self.trocar_error_mm:
            raise ValueError("give trocar_error_mm (random direction) or trocar_offset_mm (explicit), not both")
        return self


DEFAULT_MAX_PIVOT_MM = 10.0  # [mm] a trocar port's scale (SPEC section 5; docs/decisions.md)


def _none_word(v, allowed: str):
    """TOML has no null: the word ``"none"`` stands for None; any other string is refused with ``allowed``."""
    if isinstance(v, str):
        if v == "none":
            return None
        raise ValueError(allowed)
    return v


class TerminationConfig(_Strict):
    """When a run stops early, besides the shaft leaving the trocar (always ``rcm_lost``).

    ``max_pivot``: d_pivot above this [mm] ends the run (``rcm_lost``); by default a trocar port's scale
    (:data:`DEFAULT_MAX_PIVOT_MM`, docs/decisions.md), ``"none"`` (a file) or None: no bound. ``min_insertion`` /
    ``min_outside``: the shaft inside / outside the body, ``(1 - lambda_geo) L_rod`` /
    ``lambda_geo L_rod``, below this [mm] ends it too (both 0: only the shaft's ends count).
    ``max_wall_s``: the run's wall-clock time above this [s] ends it (``wall_time_exceeded``,
    :mod:`rcmbench.sim.wall_clock`); ``"none"`` (a file) or None (Python, JSON): no limit.
    """

    max_lost_steps: Int = Field(default=10, ge=1, le=MAX_STEPS)  # consecutive steps with the target out of view
    max_pivot: Num(gt=0.0, le=1e4) | None = DEFAULT_MAX_PIVOT_MM  # [mm]; "none" (a file) or None: no bound
    min_insertion: Num(ge=0.0, le=5000.0) = 0.0  # [mm]
    min_outside: Num(ge=0.0, le=5000.0) = 0.0  # [mm]
    max_wall_s: Num(gt=0.0, le=MAX_WALL_S) | None = DEFAULT_WALL_S  # [s]

    @field_validator("max_wall_s", mode="before")
    @classmethod
    def _no_wall_limit(cls, v):
        """TOML has no null: the word ``"none"`` stands for no limit (any other string is refused)."""
        return _none_word(v, f'a number of seconds > 0 and <= {MAX_WALL_S:g}, or "none" for no limit')

    @field_validator("max_pivot", mode="before")
    @classmethod
    def _no_pivot_bound(cls, v):
        return _none_word(v, 'a distance in mm > 0 and <= 10000, or "none" for no bound')


class ScenarioConfig(_Strict):
    """One run: a scene, a target motion, a task, an RCM model and a controller."""

    name: Name
    case: Name = "custom"
    scene: SceneConfig  # in a file: a bundled scene name, a path relative to the file, or a table
    T: PositiveFloat  # total time [s]; at most MAX_STEPS steps of dt
    dt: PositiveFloat = 0.1  # control period [s]
    seed: Int = Field(default=0, ge=0, lt=2**63)
    trajectory: Trajectory
    features: FeatureConfig = FeatureConfig()
    rcm: RcmConfig
    controller: ControllerConfig
    limits: LimitsConfig = LimitsConfig()
    perturbation: PerturbationConfig = PerturbationConfig()
    termination: TerminationConfig = TerminationConfig()

    @model_validator(mode="after")
    def _cross(self):
        if self.dt > self.T:
            raise ValueError(f"dt ({self.dt} s) must not exceed T ({self.T} s)")
        steps = self.T / self.dt + 1.0
        if not steps <= MAX_STEPS:
            raise ValueError(f"T / dt + 1 = {steps:.4g} control steps; at most {MAX_STEPS} are allowed per run "
                             f"(T = {self.T} s, dt = {self.dt} s)")
        if not math.isclose(round(self.T / self.dt) * self.dt, self.T, rel_tol=0, abs_tol=1e-9):
            raise ValueError(f"T ({self.T} s) must be a whole number of steps dt ({self.dt} s)")
        RCM_MODELS, CONTROLLERS = registry_module.RCM_MODELS, registry_module.CONTROLLERS
        n_f = self.features.n_features
        n_rcm = RCM_MODELS[self.rcm.model].rows(self.rcm)
        RCM_MODELS[self.rcm.model].check_period(self.rcm, self.dt)
        n_u = self.scene.robot.n_joints + self.scene.scope.n_bend + RCM_MODELS[self.rcm.model].extra_variables
        g, w = self.controller.gains, self.controller.weights
        _check_len("controller.gains.K_s", g.K_s, n_f)
        _check_len("controller.weights.W_u", w.W_u, n_u)
        _check_len("controller.weights.W_s", w.W_s, n_f)
        _check_len("controller.weights.W_rcm", w.W_rcm, n_rcm)
        CONTROLLERS[self.controller.name].check_scenario(self)
        _check_pair(self.rcm.model, self.controller.name)
        if self.controller.posture_gain and not CONTROLLERS[self.controller.name].serves_posture:
            raise ValueError(f"controller.posture_gain: controller '{self.controller.name}' does not serve a posture "
                             "task; leave it at 0")
        term = self.termination
        if term.min_insertion + term.min_outside >= self.scene.scope.L_rod:
            raise ValueError(f"termination.min_insertion + termination.min_outside ({term.min_insertion + term.min_outside:g} mm) "
                             f"must be below the shaft length L_rod ({self.scene.scope.L_rod:g} mm)")
        return self


def _check_len(field: str, value, n: int) -> None:
    if isinstance(value, tuple) and len(value) != n:
        raise ValueError(f"{field} needs a scalar or {n} values, got {len(value)}")


# --------------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------------
def bundled_dir(kind: Literal["scenes", "scenarios", "cases", "sweeps"]) -> Path:
    """Folder of the bundled scene or scenario files."""
    return Path(str(resources.files("rcmbench") / "data" / kind))


def bundled_names(kind: Literal["scenes", "scenarios", "cases", "sweeps"]) -> list[str]:
    return sorted(p.stem for p in bundled_dir(kind).glob("*.toml"))


def _union_branch(part) -> bool:
    """A union member's label in an error's location (``constrained-float``, ``tuple[...]``), not a key."""
    return isinstance(part, str) and not part.isidentifier()


def _relevant(errors: list[dict]) -> list[dict]:
    """Of the errors of a field typed "a number or a tuple of numbers", those of the member the input
    meant (a scalar given: not "should be a valid tuple"; a tuple given: not "should be a number")."""

    def branch_at(loc) -> int:  # where a union member's label is in loc (-1: none)
        for i in (len(loc) - 1, len(loc) - 2):
            if i >= 0 and _union_branch(loc[i]):
                return i
        return -1

    sequence_given: dict[tuple, bool] = {}  # field -> whether its value is a sequence
    for e in errors:
        at = branch_at(e["loc"])
        if at == len(e["loc"]) - 1:  # an error on the field's whole value
            key = e["loc"][:at]
            sequence_given[key] = sequence_given.get(key, False) or isinstance(e.get("input"), (list, tuple))
    out = []
    for e in errors:
        at = branch_at(e["loc"])
        key = e["loc"][:at] if at >= 0 else None
        if key in sequence_given and sequence_given[key] != ("[" in e["loc"][at]):
            continue  # the member the input was not meant for
        out.append(e)
    return out or errors


def _format_errors(err: ValidationError, model: type[BaseModel]) -> list[tuple[str, str]]:
    problems = []
    for e in _relevant(err.errors()):
        loc = ".".join(str(p) for p in e["loc"] if not (isinstance(p, str) and (p in _DISCRIMINATED or _union_branch(p))))
        msg = e["msg"]
        if e["type"] in ("union_tag_invalid", "union_tag_not_found"):  # the tag's own key: trajectory.kind
            loc = ".".join(x for x in (loc, str(e.get("ctx", {}).get("discriminator", "")).strip("'")) if x)
        if e["type"] == "extra_forbidden":
            allowed = _allowed_keys(model, e["loc"][:-1])
            msg = "unknown key" + (f"; allowed: {', '.join(allowed)}" if allowed else "")
        elif msg.startswith("Value error, "):
            msg = msg[len("Value error, ") :]
        if e["type"] not in ("extra_forbidden", "missing") and "input" in e and not isinstance(e["input"], dict):
            msg += f" (got {e['input']!r})"
        problems.append((loc or "(top level)", msg))
    return problems


_DISCRIMINATED = {"static", "line", "helix", "waypoints", "figure8"}


def _allowed_keys(model: type[BaseModel], loc: tuple) -> list[str]:
    """Walk the model along ``loc`` to list the keys the offending table accepts."""
    current: Any = model
    for part in loc:
        if isinstance(part, int):
            continue
        if isinstance(part, str) and part in _DISCRIMINATED:
            current = {
                "static": StaticTrajectory,
                "line": LineTrajectory,
                "helix": HelixTrajectory,
                "waypoints": WaypointTrajectory,
                "figure8": FigureEightTrajectory,
            }[part]
            continue
        fields = getattr(current, "model_fields", None)
        if not fields or part not in fields:
            return []
        current = _model_of(fields[part].annotation)
        if current is None:
            return []
    fields = getattr(current, "model_fields", None)
    return sorted(fields) if fields else []


def _model_of(annotation) -> type[BaseModel] | None:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in getattr(annotation, "__args__", ()) or ():
        m = _model_of(arg)
        if m is not None:
            return m
    return None


def _read_toml(path: Path) -> dict:
    """A TOML file as a mapping: at most MAX_FILE_BYTES of UTF-8, nested at most MAX_DEPTH deep, at
    most MAX_KEYS key/value pairs; depth and pairs are counted on the text before it is parsed
    (:func:`rcmbench.toml_scan.scan`: a long dotted key costs the parser quadratic time and memory).

    Anything else (no file, a folder, unreadable, binary, bad syntax) is a ConfigError naming the file."""
    path = Path(path)

    def refuse(msg: str) -> ConfigError:
        return ConfigError(str(path), [("(file)", msg)])

    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise refuse("no such file") from None
    except IsADirectoryError:
        raise refuse("is a folder, not a TOML file") from None
    except OSError as e:
        raise refuse(f"cannot be read ({e.strerror or e})") from None
    if len(raw) > MAX_FILE_BYTES:
        raise refuse(f"larger than {MAX_FILE_BYTES} bytes; a scene, scenario, case or sweep file is far smaller")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise refuse(f"not UTF-8 text (byte {e.start}); TOML files are UTF-8") from None
    hostile = scan(text, MAX_DEPTH, MAX_KEYS)
    if hostile is not None:
        raise refuse(hostile)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(str(path), [("(syntax)", str(e))]) from None
    except RecursionError:
        raise refuse(f"nested deeper than {MAX_DEPTH} levels") from None
    where = _too_deep(data, MAX_DEPTH)
    if where is not None:
        raise ConfigError(str(path), [(where or "(top level)", f"nested deeper than {MAX_DEPTH} levels")])
    return data


def _too_deep(value, budget: int, path: str = "") -> str | None:
    """The dotted path where ``value`` nests deeper than ``budget`` tables/arrays, else None."""
    if not isinstance(value, (dict, list)):
        return None
    if budget <= 0:
        return path
    items = value.items() if isinstance(value, dict) else enumerate(value)
    for k, v in items:
        hit = _too_deep(v, budget - 1, f"{path}.{k}" if path else str(k))
        if hit is not None:
            return hit
    return None


def resolve_scene_path(ref: str, base_dir: Path | None) -> Path:
    """A scene reference is a bundled name (``default``) or a ``.toml`` path (relative to base_dir)."""
    if ref.endswith(".toml"):
        p = Path(ref)
        if not p.is_absolute() and base_dir is not None:
            p = base_dir / p
        return p
    p = bundled_dir("scenes") / f"{ref}.toml"
    if not p.exists():
        raise ConfigError(
            "scenario", [("scene", f"unknown bundled scene '{ref}'; allowed: {', '.join(bundled_names('scenes'))} or a path to a .toml file")]
        )
    return p


def load_scene(path: str | Path) -> SceneConfig:
    path = Path(path)
    return validate_scene(_read_toml(path), source=str(path))


def validate_scene(data: dict, source: str = "scene") -> SceneConfig:
    try:
        return SceneConfig.model_validate(data)
    except ValidationError as e:
        raise ConfigError(source, _format_errors(e, SceneConfig)) from None


def validate_scenario(data: dict, source: str = "scenario", base_dir: Path | None = None) -> ScenarioConfig:
    """Validate a scenario mapping; a scene given by name or path is loaded and inlined."""
    data = dict(data)
    scene = data.get("scene")
    if isinstance(scene, str):
        try:
            scene_path = resolve_scene_path(scene, base_dir)
        except ConfigError as e:
            raise ConfigError(source, e.problems) from None
        try:
            data["scene"] = _read_toml(scene_path)
        except ConfigError as e:
            raise ConfigError(source, [("scene", f"{scene_path}: {m}") for _, m in e.problems]) from None
        try:
            SceneConfig.model_validate(data["scene"])
        except ValidationError as e:
            raise ConfigError(str(scene_path), _format_errors(e, SceneConfig)) from None
    try:
        return ScenarioConfig.model_validate(data)
    except ValidationError as e:
        raise ConfigError(source, _format_errors(e, ScenarioConfig)) from None


def file_or_bundled(path: str | Path, kind: Literal["scenarios", "sweeps"]) -> Path:
    """``path``, or the bundled file of ``kind`` so named when ``path`` has no suffix and is no file;
    a name that is neither: ConfigError listing the bundled names."""
    p = Path(path)
    if not p.suffix and not p.exists():
        candidate = bundled_dir(kind) / f"{p}.toml"
        if candidate.exists():
            return candidate
        raise ConfigError(str(p), [("(file)", f"no such file, and no bundled {kind[:-1]} so named; bundled: "
                                             f"{', '.join(bundled_names(kind))}")])
    return p


def load_scenario(path: str | Path) -> ScenarioConfig:
    """Read and validate a scenario TOML file (or a bundled scenario name)."""
    p = file_or_bundled(path, "scenarios")
    return validate_scenario(_read_toml(p), source=str(p), base_dir=p.parent)
