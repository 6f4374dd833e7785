"""The robot description: parsed and checked once into typed objects every module receives.

A description is TOML in SI units, in layers, each merged key by key over the one before:

1. ``data/defaults.toml`` (control period, pneumatics, valves, encoder, friction,
   controllers, experiments: what every arm shares);
2. the arm: the shipped ``data/reference_arm.toml``, unless the first ``--config`` file
   describes an arm of its own (it has both ``[kinematics]`` and ``[joints.*]``), in which
   case that file is the arm; a file with only some of the arm's tables adjusts the reference;
3. each further ``--config`` file, then every ``--set table.key=value`` (a TOML literal).

It holds two arms. The **model** (every table but ``[plant]``) is what the controllers are
designed from: datasheet or identified values. The **plant** is the simulated truth: the model
with the overrides of ``[plant]`` (``[plant.valve] transport_delay = 0.010``, or
``--set plant.valve.transport_delay=0.010``), so ``--set valve.transport_delay=...`` changes
both (the hardware changed and the controllers know it) while the plant table changes only
the truth. Both are resolved into a *canonical* form in which every joint side names its
muscle, pulley, pre-contraction and valve and every joint its own friction: perturbations
(:func:`perturbed`) scale its keys, and ``pneumarm describe`` prints both and their
differences.

Every error names the file (or ``--set``), the table and the key, the value and what is
valid, as one line; :class:`DescriptionError` is a ``ValueError``. Value ranges of physical
parameters are those of the Rust constructors, which :func:`load` runs once on both arms
(``pneumarm.models.check``) and whose errors it locates in the same way.

>>> d = load()
>>> d.model.pneumatics.bias_pressure
300000.0
>>> [j.name for j in d.model.joints]
['base', 'shoulder', 'elbow', 'forearm', 'wrist', 'hand']
>>> d2 = apply_overrides(d, ["plant.valve.transport_delay=0.01"])
>>> d2.model.joint("elbow").left.valve.transport_delay, d2.plant.joint("elbow").left.valve.transport_delay
(0.005, 0.01)
"""

from __future__ import annotations

import copy
import fnmatch
import json
import math
import tomllib
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any

from pneumarm._core import MAX_JOINTS

#: Shipped configs that ``--config NAME`` finds by name.
PRESETS = {"accurate": "data/gains_accurate.toml", "hardware": "data/safety_hardware.toml",
           "battery": "data/gains_battery.toml", "robust": "data/gains_robust.toml"}

CONTROLLERS = ("npsmc", "pid", "psmc", "adrc")
ACTUATORS = ("pma", "motor")
LINK_SHAPES = ("segment", "axis", "sphere")
CONVENTIONS = ("modified", "standard", "urdf")
PATHS = ("circle", "lemniscate", "waypoints")
TRACKED_POINTS = ("tool", "last_frame")

#: Tables of the physical arm: what the plant layer may override.
PHYSICAL_TABLES = ("pneumatics", "valve", "valves", "encoder", "friction", "dynamics", "tool",
                   "payload", "kinematics", "muscles", "joints", "pressure_sensor", "current_sensor")
#: Tables a description may have at its top level.
TABLES = ("control", *PHYSICAL_TABLES, "controllers", "safety", "experiments", "runtime", "plant")
SAFE_ACTIONS = ("hold", "vent")

_MAX_DEPTH = 8


class _Missing:
    def __repr__(self) -> str:
        return "(missing)"


_MISSING = _Missing()


class DescriptionError(ValueError):
    """A description error, one line: where (file, table, key), the value, what is valid."""


# ---------------------------------------------------------------------------------------------
# Typed objects (immutable). Units: SI.


@dataclass(frozen=True)
class MuscleType:
    """A muscle type: Eq. 1's force law (``sarosi``: the published bar/percent form, or
    ``coefficients``: Eq. 1's SI k's), geometry, pressure range and hysteresis."""

    name: str
    nominal_length: float
    max_contraction: float
    max_pressure: float
    force_scale: float
    hysteresis_half_width: float
    hysteresis_stroke: float
    sarosi: tuple[float, ...] | None
    coefficients: tuple[float, ...] | None
    source: str


@dataclass(frozen=True)
class ValveType:
    """A proportional pressure regulator: voltage range, first-order lag and transport delay."""

    name: str
    full_scale_pressure: float
    max_voltage: float
    time_constant: float
    transport_delay: float


@dataclass(frozen=True)
class PairSide:
    """One side of an antagonistic pair: its muscle, pulley, pre-contraction at θ = 0, valve."""

    muscle: MuscleType
    pulley_radius: float
    pre_contraction: float
    valve: ValveType


@dataclass(frozen=True)
class Link:
    """The body a joint moves, for the dynamics: a cylinder to the next joint (``segment``),
    one along the joint axis (``axis``, ``length``) or a sphere at the joint (``sphere``)."""

    shape: str
    mass: float
    radius: float
    length: float


@dataclass(frozen=True)
class PmaJoint:
    """A joint driven by an antagonistic muscle pair (command ΔP, Pa)."""

    name: str
    left: PairSide
    right: PairSide
    coulomb_friction: float
    viscous_friction: float
    limits: tuple[float, float] | None
    link: Link
    where: str
    is_motor = False


@dataclass(frozen=True)
class MotorJoint:
    """A joint driven by a geared DC motor (command: armature voltage, V)."""

    name: str
    gear_ratio: float
    torque_constant: float
    resistance: float
    rotor_inertia: float
    voltage_limit: float
    limits: tuple[float, float]
    coulomb_friction: float
    viscous_friction: float
    link: Link
    where: str
    is_motor = True


Joint = PmaJoint | MotorJoint


@dataclass(frozen=True)
class Kinematics:
    """The chain: DH rows (``modified``: (α_{i-1}, a_{i-1}, d_i, offset_i); ``standard``:
    (d_i, offset_i, a_i, α_i)) or a URDF file."""

    convention: str
    dh: tuple[tuple[float, float, float, float], ...]
    urdf: Path | None
    urdf_limits: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class Pneumatics:
    """``[pneumatics]``: supply pressure and the bias pressure P0 of every pair at rest (Pa)."""

    supply_pressure: float
    bias_pressure: float


@dataclass(frozen=True)
class Encoder:
    """``[encoder]``: counts per revolution and the white angle noise on top of quantisation (rad)."""

    counts_per_revolution: int
    noise_std: float


@dataclass(frozen=True)
class PressureSensor:
    """``[pressure_sensor]``: the gauge on every muscle of every pair (the paper's analog
    inputs): readings clamped to ``[0, range]`` (Pa), white noise ``noise_std`` (Pa), converter
    ``resolution`` (Pa, 0: continuous), first-order lag ``time_constant`` (s, 0: none)."""

    range: float
    noise_std: float
    resolution: float
    time_constant: float


@dataclass(frozen=True)
class CurrentSensor:
    """``[current_sensor]``: the armature current sensor on every motor joint: each period's
    reading is the mean armature current over that period (a converter sampling in step with
    the drive, as PWM-centred sampling does), clamped to ``[-range, range]`` (A), with white
    noise ``noise_std`` (A) and converter ``resolution`` (A, 0: continuous)."""

    range: float
    noise_std: float
    resolution: float


@dataclass(frozen=True)
class Tool:
    """The tool point's pose in the last joint frame."""

    position: tuple[float, float, float]
    rpy: tuple[float, float, float]


@dataclass(frozen=True)
class Payload:
    """``[payload]``: a sphere at the tool point carried by the last link, its mass (kg) and radius (m)."""

    mass: float
    radius: float


@dataclass(frozen=True)
class PhysicalArm:
    """An arm as built: the model the controllers believe, or the plant that is true.
    ``canonical`` is its resolved dict (every key explicit), which :func:`perturbed` scales."""

    joints: tuple[Joint, ...]
    kinematics: Kinematics
    pneumatics: Pneumatics
    encoder: Encoder
    gravity: float
    operating_angles: tuple[float, ...]
    tool: Tool
    payload: Payload
    canonical: dict = field(compare=False, repr=False)
    pressure_sensor: PressureSensor | None = None   # None: the pairs have no pressure gauges
    current_sensor: CurrentSensor | None = None     # None: the motors have no current sensors

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    def joint(self, name: str) -> Joint:
        """The joint called ``name``."""
        for j in self.joints:
            if j.name == name:
                return j
        raise DescriptionError(f"unknown joint {name!r}: the arm has {', '.join(self.names)}")


@dataclass(frozen=True)
class Control:
    """``[control]``: the controller sampling period T (s) and the plant sub-steps per period."""

    period: float
    substeps: int


@dataclass(frozen=True)
class NpsmcGains:
    """K_p (1/s²), K_d (1/s), λ_H (1/s), γ_N (rad/s²), ω_o (rad/s) of Eqs. 21-29."""

    kp: float
    kd: float
    lambda_h: float
    coupling_limit: float
    observer_bandwidth: float


@dataclass(frozen=True)
class PidGains:
    """Normalised gains: pressure gains kp / b, kd / b, ki = ki_over_kp kp / b."""

    kp: float
    kd: float
    ki_over_kp: float


@dataclass(frozen=True)
class PsmcGains:
    """As PID, plus Kikuuwe's sliding time constant H (s)."""

    kp: float
    kd: float
    ki_over_kp: float
    sliding_time_constant: float


@dataclass(frozen=True)
class AdrcGains:
    """Closed-loop bandwidth ω_c and observer bandwidth ω_o (rad/s)."""

    closed_loop_bandwidth: float
    observer_bandwidth: float


GAINS = {"npsmc": NpsmcGains, "pid": PidGains, "psmc": PsmcGains, "adrc": AdrcGains}


@dataclass(frozen=True)
class PressureLoop:
    """``[controllers.pressure_loop]``: each valve of a pair tracks its muscle's pressure
    set-point on its gauge with a PI loop (core ``control::pressure_loop``) designed from the
    model's valve for a closed-loop ``time_constant`` (s); needs ``[pressure_sensor]``."""

    enabled: bool
    time_constant: float


@dataclass(frozen=True)
class SetpointFilter:
    """``[controllers.setpoint_filter]``: joint set-points (the scorecard's steps) reach the
    controller through a rate- (rad/s) and acceleration- (rad/s²) limited follower
    (:mod:`pneumarm.setpoint_filter`; docs/design.md deviation 16); off: the raw step."""

    enabled: bool = False
    rate: float = 1.0
    acceleration: float = 5.0


@dataclass(frozen=True)
class ControllerOptions:
    """``[controllers.options]``: the options beyond the paper for the LESO-based controllers
    (NPSMC, ADRC; docs/options.md), each off by default. ``feedforward``: the static muscle
    model's ΔP for the reference's torque; ``b0_schedule``: b0 from the model's ∂τ/∂ΔP at
    the angle and pressures; ``valve_preview``: the reference previewed by the model valve's
    delay and its lag inverted by a lead of ``lead_ratio`` τ/τ_f (1: preview only);
    ``friction_velocity`` (rad/s) smooths Coulomb friction in the feed-forward."""

    feedforward: bool = False
    b0_schedule: bool = False
    valve_preview: bool = False
    lead_ratio: float = 1.0
    friction_velocity: float = 0.01

    @property
    def any(self) -> bool:
        """Whether any option is on."""
        return self.feedforward or self.b0_schedule or self.valve_preview


@dataclass(frozen=True)
class Controllers:
    """Controller design settings and every joint's gains (``gains[kind][joint]``)."""

    observer_input_model: bool
    spring_compensation: bool
    motor_input_gain_scale: float
    npsmc_input_gain_scale: float
    adrc_input_gain_scale: float
    pid_derivative_filter: float
    gains: dict[str, dict[str, Any]] = field(compare=False)
    where: dict[str, str] = field(compare=False, repr=False)
    observer_anti_windup: bool = False   # the LESO's conditional integration (observer.rs)
    pressure_loop: PressureLoop = PressureLoop(False, 0.03)
    options: ControllerOptions = ControllerOptions()
    setpoint_filter: SetpointFilter = SetpointFilter()
    #: The fraction of the model pair's stiffness the spring compensation cancels (models.py):
    #: below 1 a margin for a plant pair softer than the model's at its rest, which full
    #: compensation turns into a negative stiffness faster than the valves (docs/tuning.md).
    spring_compensation_scale: float = 1.0

    def input_gain_scale(self, kind: str, motor: bool) -> float:
        """b0 / nominal input gain of a LESO-based controller ``kind``."""
        if motor:
            return self.motor_input_gain_scale
        return self.npsmc_input_gain_scale if kind == "npsmc" else self.adrc_input_gain_scale


@dataclass(frozen=True)
class SetpointExperiment:
    """``[experiments.setpoint]`` (Eq. 38, Fig. 11): the joint, the high and low set-points (rad),
    switch and end times (s), and the external load torque (N m) with the windows it acts in."""

    joint: str | None     # None: the arm has no antagonistic joint to test
    high: float
    low: float
    large_high: float     # the larger step `reproduce` runs beside ``high`` (issue 10: PID's hard stop)
    switch_time: float
    duration: float
    load_torque: float
    load_windows: tuple[tuple[float, float], ...]
    seed: int


@dataclass(frozen=True)
class TrackingExperiment:
    """``[experiments.tracking]`` (Figs. 12-17, Table 2): the path, the point tracked on it, the
    start pose and the path's size, orientation and timing."""

    path: str
    tracked_point: str
    start_angles: tuple[float, ...]
    radius: float
    tilt: float
    yaw: float
    laps: int
    lap_time: float
    approach_time: float
    settle_time: float
    waypoints: Path | None
    speed: float
    abort_error: float
    seed: int


@dataclass(frozen=True)
class RobustnessExperiment:
    """``[experiments.robustness]``: how many perturbed plants, their relative spread, the first seed."""

    samples: int
    spread: float
    seed: int


@dataclass(frozen=True)
class WorkspaceExperiment:
    """``[experiments.workspace]`` (Fig. 7): the sampled configurations, the voxel size (m), the seed."""

    samples: int
    voxel: float
    seed: int


@dataclass(frozen=True)
class SafetyExperiment:
    """The safety scenarios' settings (``[experiments.safety]``, docs/safety.md), SI units."""

    joint: str | None     # None: the arm has no antagonistic joint
    settle_time: float
    pose: float
    move_time: float
    event_time: float
    duration: float
    step: float
    side: str
    hold_stiffness: float
    hold_damping: float
    spike_amplitude: float
    spike_every: int
    drift_rate: float
    contact_angle: float
    payload_factor: float
    person_region: str
    person_stiffness: float
    person_damping: float
    person_mass: float
    person_quasi_static_force: float
    person_transient_force: float
    max_overshoot: float
    recovery_band: float
    max_recovery_time: float
    max_deviation: float
    max_stop_delay: float
    max_tool_speed: float
    limit_margin: float
    seed: int
    stall_time: float = 0.01          # s the control loop stalls in control-stall
    jitter_amplitude: float = 4e-4    # s, the largest clock offset in control-jitter


@dataclass(frozen=True)
class Safety:
    """The safety supervisor's settings, one set for every joint of the arm (SI units; see
    docs/safety.md): the measured speed limit, the margin past each joint's angle limits,
    the command slew rates, the watchdog (a period longer than ``watchdog_factor`` T is
    late), the safe-stop ``action`` (hold | vent) with the vent's rate and safe pressure,
    the soft-start time (0 to P0), the plausibility thresholds, and whether a stop starts from
    the valve model's pressures instead of the last command (``stop_from_valve_model``), and the
    contact reaction (``contact_*``: a joint held back yields and rejoins its reference at a
    bounded rate)."""

    velocity_limit: float
    angle_margin: float
    pressure_slew_rate: float
    voltage_slew_rate: float
    watchdog_factor: float
    action: str
    vent_rate: float
    safe_pressure: float
    soft_start_time: float
    jump_limit: float
    frozen_periods: int
    frozen_velocity: float
    hold_periods: int
    encoder_range: tuple[float, float]
    pressure_tolerance: float = 3.0e4     # Pa: a gauge this far from the valve model's prediction...
    pressure_persistence: float = 0.01    # s: ...for this long stops the joint (only with [pressure_sensor])
    stop_from_valve_model: bool = False   # a stop starts from the valve model's pressures, not the last command
    contact_reaction: bool = False        # a held-back joint yields and rejoins (safety/contact.rs)
    contact_error_threshold: float = 0.1  # rad: an error beyond this...
    contact_persistence: float = 0.1      # s: ...for this long...
    contact_still_band: float = 0.02      # rad: ...while the joint stays within this: a contact
    contact_lead: float = 0.02            # rad: ...and its lead over the measured angle is at most this
    contact_rejoin_rate: float = 0.5      # rad/s: the reference the controller sees rejoins at this
    contact_release_time: float = 0.2     # s: the wound-up command is released over this
    consistency_monitor: bool = False     # the supervisor's own observer's F̂ against its baseline stops the joint (safety/consistency.rs)
    consistency_threshold: float = 0.5    # fraction of the model's authority b U: a residual beyond this...
    consistency_persistence: float = 0.06  # s: ...for this long is inconsistent
    consistency_time_constant: float = 3.0  # s: the baseline's low-pass
    consistency_bandwidth: float = 50.0  # rad/s: the supervisor's own observer of F̂
    controlled_stop_time: float = 0.0     # s: a stop first holds its angle with the joint's loop (0: none)


@dataclass(frozen=True)
class Experiments:
    """``[experiments]``: the settings of each experiment."""

    setpoint: SetpointExperiment
    tracking: TrackingExperiment
    robustness: RobustnessExperiment
    workspace: WorkspaceExperiment
    safety: SafetyExperiment


@dataclass(frozen=True)
class Runtime:
    """The real-time runtime's link and stop settings (``[runtime]``, docs/runtime.md):
    ``hold_cycles`` periods without a fresh measurement during which the last safe command
    is held, then safe stop; ``stop_ramp_time`` (s) over which safe stop ramps every command
    to neutral (never a jump); ``watchdog`` (s) after which the I/O server without a valid
    command goes to its safe state; ``abort_error`` (rad) a joint error that is a fault."""

    hold_cycles: int
    stop_ramp_time: float
    watchdog: float
    abort_error: float


@dataclass(frozen=True)
class Description:
    """The whole description: the model, the plant, control, controllers and experiments."""

    model: PhysicalArm
    plant: PhysicalArm
    control: Control
    controllers: Controllers
    experiments: Experiments
    safety: Safety
    runtime: Runtime
    layers: "_Layers" = field(compare=False, repr=False)

    @property
    def names(self) -> tuple[str, ...]:
        return self.model.names

    def as_dict(self) -> dict:
        """The description as plain data: model and plant (canonical), their differences,
        control, controllers and experiments (``pneumarm describe``, reports)."""
        from dataclasses import asdict
        return {"model": self.model.canonical, "plant": self.plant.canonical,
                "plant_differs_from_model": differences(self),
                "control": asdict(self.control),
                "controllers": {**{k: v for k, v in asdict(self.controllers).items() if k not in ("gains", "where")},
                                "gains": {kind: {n: asdict(g) for n, g in js.items()}
                                          for kind, js in self.controllers.gains.items()}},
                "safety": _plain(asdict(self.safety)),
                "experiments": _plain(asdict(self.experiments)),
                "runtime": asdict(self.runtime)}


def _plain(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return str(v) if isinstance(v, Path) else v


# ---------------------------------------------------------------------------------------------
# Layers with provenance.


@dataclass
class _Layers:
    """The merged raw tables and, for every dotted key, where its value came from."""

    data: dict
    sources: dict[str, str]

    def source(self, key: str) -> str:
        """The file (or ``--set``) that gave ``key``, or the nearest table's."""
        while key:
            if key in self.sources:
                return self.sources[key]
            key = key.rpartition(".")[0]
        return "description"


def _fmt(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)   # quoted, with newlines and control characters escaped
    if isinstance(value, int) and abs(value) > 10**15:
        return f"{'-' if value < 0 else ''}(an integer of {len(str(abs(value)))} digits)"
    if isinstance(value, (dict, list)):
        text = repr(value)
        return text if len(text) < 80 else text[:77] + "..."
    return repr(value)


def _finite(x: Any) -> float | None:
    """``x`` as a finite float, or None (booleans, non-numbers, huge integers, NaN, inf)."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return None
    try:
        v = float(x)
    except OverflowError:
        return None
    return v if math.isfinite(v) else None


def _error(layers: _Layers, key: str, value: Any, why: str) -> DescriptionError:
    table, _, leaf = key.rpartition(".")
    where = f"[{table}] {leaf}" if table else leaf
    text = f"{layers.source(key)}: {where} = {_fmt(value)}: {why}"
    return DescriptionError(text if len(text) < 400 else text[:397] + "...")


def _exists(path: Path) -> bool:
    """Whether ``path`` exists; a name the OS refuses (too long, bad bytes) does not."""
    try:
        return path.exists()
    except (OSError, ValueError):
        return False


def _read_toml(path: Path, label: str) -> dict:
    try:
        if not path.is_file():
            raise DescriptionError(f"config file {str(path)!r} does not exist or is not a file "
                                   f"(presets: {', '.join(PRESETS)})")
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise DescriptionError(f"{label}: cannot be read: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise DescriptionError(f"{label}: not a UTF-8 text file") from None
    except tomllib.TOMLDecodeError as exc:
        raise DescriptionError(f"{label}: not valid TOML: {exc}") from None
    except RecursionError:
        raise DescriptionError(f"{label}: tables or arrays nested too deeply") from None


def _data_file(name: str) -> tuple[dict, str]:
    path = resources.files("pneumarm").joinpath(name)
    return tomllib.loads(path.read_text()), name.rpartition("/")[2]


def _merge(layers: _Layers, extra: dict, label: str, prefix: str = "", depth: int = 0) -> None:
    """Merges ``extra`` into ``layers.data`` at ``prefix``, noting ``label`` as every key's source."""
    node = layers.data
    for part in prefix.split(".") if prefix else []:
        node = node[part]
    for key, value in extra.items():
        where = f"{prefix}.{key}" if prefix else key
        if not isinstance(key, str) or not key or "." in key:
            raise DescriptionError(f"{label}: key {key!r} in [{prefix}]: keys are plain names")
        if isinstance(value, dict):
            if depth >= _MAX_DEPTH:
                raise DescriptionError(f"{label}: [{where}] is nested too deeply")
            if key in node and not isinstance(node[key], dict):
                layers.sources[where] = label
                raise _error(layers, where, value, "must be a value, not a table")
            node.setdefault(key, {})
            layers.sources.setdefault(where, label)
            _merge(layers, value, label, where, depth + 1)
        else:
            if isinstance(node.get(key), dict) and node[key]:
                layers.sources[where] = label
                raise _error(layers, where, value, "must be a table")
            node[key] = copy.deepcopy(value)
            layers.sources[where] = label


def _override(layers: _Layers, item: str) -> None:
    """One ``--set key=value``."""
    key, sep, text = item.partition("=")
    key = key.strip()
    if not sep or not key or any(not p.strip() for p in key.split(".")):
        raise DescriptionError(f"--set {item!r}: must look like table.key=value")
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        # A bare word is a string (--set experiments.setpoint.joint=elbow).
        if not text.strip() or not text.strip().replace("_", "").replace("-", "").isalnum():
            raise DescriptionError(f"--set {key}: {text!r} is not a TOML value (strings in quotes, "
                                   f"true/false, numbers, [lists])") from None
        value = text.strip()
    except RecursionError:
        raise DescriptionError(f"--set {key}: value nested too deeply") from None
    nested: Any = value
    for part in reversed(key.split(".")):
        nested = {part: nested}
    _merge(layers, nested, "--set")


def layered(configs: list[str | Path] | None = None, overrides: list[str] | None = None) -> _Layers:
    """Defaults, the arm (the reference unless the first config describes an arm of its own),
    each config, each override, merged with the source of every key."""
    defaults, label = _data_file("data/defaults.toml")
    layers = _Layers({}, {})
    _merge(layers, defaults, label)
    files = []
    for config in configs or []:
        path = Path(config)
        if str(config) in PRESETS and not _exists(path):
            path = Path(str(resources.files("pneumarm").joinpath(PRESETS[str(config)])))
        files.append((path, _read_toml(path, str(config))))
    if not files or not {"joints", "kinematics"} <= set(files[0][1]):
        reference, label = _data_file("data/reference_arm.toml")
        _merge(layers, reference, label)
    for path, data in files:
        _merge(layers, data, str(path))
    for item in overrides or []:
        _override(layers, item)
    return layers


# ---------------------------------------------------------------------------------------------
# Checking values (types; ranges where no Rust constructor checks them).


class _Table:
    """Typed access to one raw table, every read checked and located."""

    def __init__(self, layers: _Layers, key: str, data: dict, allowed: tuple[str, ...]):
        self.layers, self.key, self.data = layers, key, data
        if not isinstance(data, dict):
            raise _error(layers, key, data, "must be a table")
        for k in data:
            if k not in allowed:
                raise _error(layers, f"{key}.{k}", data[k],
                             f"unknown key (valid in [{key}]: {', '.join(allowed)})")

    def _at(self, name: str) -> str:
        return f"{self.key}.{name}"

    def has(self, name: str) -> bool:
        return name in self.data

    def error(self, name: str, why: str) -> DescriptionError:
        return _error(self.layers, self._at(name), self.data.get(name), why)

    def raw(self, name: str, default: Any = None) -> Any:
        return self.data.get(name, default)

    def number(self, name: str, default: float | None = None, lo: float = -math.inf,
               hi: float = math.inf, lo_open: bool = False, hi_open: bool = False) -> float:
        v = self.data.get(name, default)
        if v is None:
            raise _error(self.layers, self._at(name), _MISSING, "required, a number")
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.error(name, "must be a number")
        v = _finite(v)
        ok = v is not None and (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
        if not ok:
            rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
            raise self.error(name, f"must be finite, in {rng}")
        return v

    def integer(self, name: str, default: int | None = None, lo: int = 0, hi: int = 2**63 - 1) -> int:
        v = self.data.get(name, default)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(name, f"must be an integer in [{lo}, {hi}]")
        if not lo <= v <= hi:
            raise self.error(name, f"must be an integer in [{lo}, {hi}]")
        return v

    def boolean(self, name: str, default: bool | None = None) -> bool:
        v = self.data.get(name, default)
        if not isinstance(v, bool):
            raise self.error(name, "must be true or false")
        return v

    def string(self, name: str, default: str | None = None, choices: tuple[str, ...] | None = None) -> str:
        v = self.data.get(name, default)
        if not isinstance(v, str):
            raise self.error(name, "must be a string" + (f": one of {', '.join(choices)}" if choices else ""))
        if choices is not None and v not in choices:
            raise self.error(name, f"must be one of {', '.join(choices)}")
        return v

    def numbers(self, name: str, length: int | None = None, default: list | None = None,
                lo: float = -math.inf, hi: float = math.inf) -> tuple[float, ...]:
        v = self.data.get(name, default)
        size = f"{length} " if length is not None else ""
        if not isinstance(v, list) or (length is not None and len(v) != length):
            raise self.error(name, f"must be a list of {size}numbers")
        out = []
        for x in v:
            f = _finite(x)
            if f is None or not lo <= f <= hi:
                raise self.error(name, f"must be a list of {size}finite numbers in [{lo:g}, {hi:g}]")
            out.append(f)
        return tuple(out)

    def table(self, name: str, allowed: tuple[str, ...]) -> "_Table":
        return _Table(self.layers, self._at(name), self.data.get(name, {}), allowed)

    def path(self, name: str) -> Path | None:
        """A file named relative to the description file that set it (None if empty)."""
        text = self.string(name, "")
        if not text:
            return None
        p = Path(text)
        source = self.layers.source(self._at(name))
        if not p.is_absolute() and source not in ("--set", "defaults.toml", "reference_arm.toml"):
            p = Path(source).parent / p
        return p


# ---------------------------------------------------------------------------------------------
# Resolving an arm into its canonical form.

_MUSCLE_KEYS = ("preset", "source", "sarosi", "coefficients", "nominal_length", "max_contraction",
                "max_pressure", "force_scale", "hysteresis_half_width", "hysteresis_stroke")
_SAROSI = ("a", "b", "c", "d", "e", "f")
_EQ1 = ("k11", "k21", "k31", "mu", "k12", "k22", "k32")
_VALVE_KEYS = ("full_scale_pressure", "max_voltage", "time_constant", "transport_delay")
_SIDE_KEYS = ("muscle", "pulley_radius", "pre_contraction", "valve")
_PMA_KEYS = ("actuator", *_SIDE_KEYS, "left", "right", "coulomb_friction", "viscous_friction", "limits", "link")
_MOTOR_KEYS = ("actuator", "gear_ratio", "torque_constant", "resistance", "rotor_inertia", "voltage_limit",
               "limits", "coulomb_friction", "viscous_friction", "link")
_LINK_KEYS = ("shape", "mass", "radius", "length")
DEFAULT_VALVE = "default"


def _muscle_presets() -> dict:
    return _data_file("data/muscles.toml")[0]


def _resolve_muscle(layers: _Layers, name: str, raw: dict) -> dict:
    t = _Table(layers, f"muscles.{name}", raw, _MUSCLE_KEYS)
    presets = _muscle_presets()
    base: dict = {}
    if t.has("preset"):
        preset = t.string("preset")
        if preset not in presets:
            raise t.error("preset", f"unknown muscle preset (shipped: {', '.join(presets)})")
        base = copy.deepcopy(presets[preset])
    own_forms = [k for k in ("sarosi", "coefficients") if t.has(k)]
    if len(own_forms) == 2:
        raise t.error("coefficients", "give either sarosi or coefficients, not both")
    own = {k: v for k, v in raw.items() if k != "preset"}
    if own_forms:   # the type's own force law replaces the preset's other form, merges into its own
        form = own_forms[0]
        other = "coefficients" if form == "sarosi" else "sarosi"
        base.pop(other, None)
        if isinstance(base.get(form), dict) and isinstance(own[form], dict):
            own[form] = {**base[form], **own[form]}
        base["source"] = f"user-defined {form}" + (f" (over preset {t.string('preset')!r})" if t.has("preset") else "")
    merged = {**base, **own}
    m = _Table(layers, f"muscles.{name}", merged, _MUSCLE_KEYS)
    out = {"source": m.string("source", "user-defined")}
    if m.has("sarosi"):
        s = m.table("sarosi", _SAROSI)
        out["sarosi"] = {k: s.number(k) for k in _SAROSI}
    elif m.has("coefficients"):
        c = m.table("coefficients", _EQ1)
        out["coefficients"] = {k: c.number(k) for k in _EQ1}
    else:
        raise _error(layers, f"muscles.{name}.sarosi", _MISSING,
                     f"a muscle needs a force law: preset (one of {', '.join(presets)}), sarosi or coefficients")
    out["nominal_length"] = m.number("nominal_length")
    out["max_contraction"] = m.number("max_contraction")
    out["max_pressure"] = m.number("max_pressure")
    out["force_scale"] = m.number("force_scale", 1.0, 0.0, 10.0, lo_open=True)
    out["hysteresis_half_width"] = m.number("hysteresis_half_width", 0.0, lo=0.0, hi=1e6)
    out["hysteresis_stroke"] = m.number("hysteresis_stroke", 0.004, lo=0.0, hi=1.0, lo_open=True)
    return out


def _resolve_arm(layers: _Layers, data: dict) -> dict:
    """The canonical physical arm of the raw tables ``data``."""
    pn = _Table(layers, "pneumatics", data.get("pneumatics", {}), ("supply_pressure", "bias_pressure", "pre_contraction"))
    valve = _Table(layers, "valve", data.get("valve", {}), _VALVE_KEYS)
    enc = _Table(layers, "encoder", data.get("encoder", {}), ("counts_per_revolution", "noise_std"))
    fr = _Table(layers, "friction", data.get("friction", {}), ("coulomb", "viscous"))
    dyn = _Table(layers, "dynamics", data.get("dynamics", {}), ("gravity", "operating_angles"))
    tool = _Table(layers, "tool", data.get("tool", {}), ("position", "rpy"))
    payload = _Table(layers, "payload", data.get("payload", {}), ("mass", "radius"))
    kin = _Table(layers, "kinematics", data.get("kinematics", {}), ("convention", "dh", "urdf"))
    out: dict = {
        "pneumatics": {"supply_pressure": pn.number("supply_pressure"), "bias_pressure": pn.number("bias_pressure")},
        "encoder": {"counts_per_revolution": enc.integer("counts_per_revolution", lo=1, hi=2**31),
                    "noise_std": enc.number("noise_std")},
        "dynamics": {"gravity": dyn.number("gravity", lo=0.0, hi=100.0)},
        "tool": {"position": list(tool.numbers("position", 3, lo=-10, hi=10)),
                 "rpy": list(tool.numbers("rpy", 3, lo=-10, hi=10))},
        "payload": {"mass": payload.number("mass", lo=0.0, hi=1e4), "radius": payload.number("radius", lo=0.0, hi=10.0, lo_open=True)},
    }
    valves_raw = data.get("valves", {})
    if not isinstance(valves_raw, dict):
        raise _error(layers, "valves", valves_raw, "must be a table of valve types")
    defaults = {k: valve.number(k) for k in _VALVE_KEYS}
    valves = {DEFAULT_VALVE: defaults}
    for name, raw in valves_raw.items():
        if name == DEFAULT_VALVE:
            raise _error(layers, f"valves.{name}", raw, f"{DEFAULT_VALVE!r} is the [valve] table itself; pick another name")
        t = _Table(layers, f"valves.{name}", raw, _VALVE_KEYS)
        valves[name] = {k: t.number(k, defaults[k]) for k in _VALVE_KEYS}
    muscles_raw = data.get("muscles", {})
    if not isinstance(muscles_raw, dict):
        raise _error(layers, "muscles", muscles_raw, "must be a table of muscle types")
    joints_raw = data.get("joints", {})
    if not isinstance(joints_raw, dict) or not joints_raw:
        raise _error(layers, "joints", joints_raw, "the arm needs [joints.<name>] tables, one per joint")
    if len(joints_raw) > MAX_JOINTS:
        raise _error(layers, "joints", list(joints_raw), f"an arm has 1 to {MAX_JOINTS} joints, got {len(joints_raw)}")
    joints = {}
    for name, raw in joints_raw.items():
        key = f"joints.{name}"
        if not isinstance(raw, dict):
            raise _error(layers, key, raw, "must be a table")
        actuator = _Table(layers, key, raw, tuple(dict.fromkeys(_PMA_KEYS + _MOTOR_KEYS))).string("actuator", "pma", ACTUATORS)
        t = _Table(layers, key, raw, _MOTOR_KEYS if actuator == "motor" else _PMA_KEYS)
        link = t.table("link", _LINK_KEYS)
        j: dict = {"actuator": actuator,
                   "coulomb_friction": (t.number("coulomb_friction", lo=0.0, hi=1e6) if t.has("coulomb_friction")
                                        else fr.number("coulomb", lo=0.0, hi=1e6)),
                   "viscous_friction": (t.number("viscous_friction", lo=0.0, hi=1e6) if t.has("viscous_friction")
                                        else fr.number("viscous", lo=0.0, hi=1e6))}
        if actuator == "motor":
            for k in ("gear_ratio", "torque_constant", "resistance", "rotor_inertia", "voltage_limit"):
                j[k] = t.number(k)
            j["limits"] = list(t.numbers("limits", 2, [-math.pi, math.pi], lo=-100, hi=100))
            if j["limits"][0] >= j["limits"][1]:
                raise t.error("limits", "must be [min, max] with min < max (rad)")
        else:
            for side in ("left", "right"):
                s = t.table(side, _SIDE_KEYS)
                # Each key from the side's own table, else the joint's (else the default).
                where = {k: s if s.has(k) else t for k in _SIDE_KEYS}
                muscle = where["muscle"].raw("muscle")
                if not isinstance(muscle, str):
                    raise where["muscle"].error("muscle", "a PMA joint names its muscle type (muscle = \"<type>\")")
                if muscle not in muscles_raw:
                    defined = ", ".join(muscles_raw) or "none"
                    raise where["muscle"].error("muscle", f"no such muscle type in [muscles] (defined: {defined})")
                valve_name = where["valve"].raw("valve", DEFAULT_VALVE)
                if not isinstance(valve_name, str) or valve_name not in valves:
                    raise where["valve"].error("valve", f"no such valve type (defined: {', '.join(valves)})")
                pre = (where["pre_contraction"].number("pre_contraction") if where["pre_contraction"].has("pre_contraction")
                       else pn.number("pre_contraction"))
                j[side] = {"muscle": muscle, "pulley_radius": where["pulley_radius"].number("pulley_radius"),
                           "pre_contraction": pre, "valve": valve_name}
            j["limits"] = list(t.numbers("limits", 2, lo=-100, hi=100)) if t.has("limits") else []
        shape = link.string("shape", "segment", LINK_SHAPES)
        j["link"] = {"shape": shape, "mass": link.number("mass", lo=1e-6, hi=1e4),
                     "radius": link.number("radius", 0.025, lo=1e-4, hi=10.0),
                     "length": link.number("length", 0.05, lo=1e-4, hi=100.0)}
        lim = j["limits"]
        if lim and lim[0] > lim[1]:
            raise t.error("limits", "must be [min, max] with min <= max (rad)")
        joints[name] = j
    out["valves"] = valves
    out["muscles"] = {n: _resolve_muscle(layers, n, raw) for n, raw in muscles_raw.items()}
    convention = kin.string("convention", "modified", CONVENTIONS)
    n = len(joints)
    if convention == "urdf":
        path = kin.path("urdf")
        if path is None or not path.is_file():
            raise kin.error("urdf", "convention = \"urdf\" needs the URDF file (relative to the description file)")
        from pneumarm.urdf import chain_from_urdf
        try:
            _, names, limits = chain_from_urdf(str(path))
        except ValueError as exc:
            raise kin.error("urdf", str(exc)) from None
        if len(names) != n:
            raise kin.error("urdf", f"has {len(names)} moving joints ({', '.join(names)}); "
                                    f"the description has {n} ({', '.join(joints)})")
        out["kinematics"] = {"convention": convention, "urdf": str(path), "dh": [],
                             "urdf_limits": [list(lim) for lim in limits]}
    else:
        rows = kin.raw("dh")
        if not isinstance(rows, list) or len(rows) != n:
            raise kin.error("dh", f"must be a list of {n} rows, one per joint ({', '.join(joints)}); "
                                  f"got {len(rows) if isinstance(rows, list) else 'no list'}")
        for i, row in enumerate(rows):
            if (not isinstance(row, list) or len(row) != 4
                    or any(_finite(x) is None or abs(_finite(x)) > 100 for x in row)):
                order = "[alpha, a, d, offset]" if convention == "modified" else "[d, offset, a, alpha]"
                raise _error(layers, "kinematics.dh", row, f"row {i + 1} must be {order}: 4 finite numbers (rad, m)")
        out["kinematics"] = {"convention": convention, "dh": [[float(x) for x in r] for r in rows], "urdf": ""}
    ops = dyn.numbers("operating_angles", lo=-100, hi=100)
    if ops and len(ops) != n:
        raise dyn.error("operating_angles", f"must be empty or have one angle per joint ({n})")
    out["dynamics"]["operating_angles"] = list(ops)
    out["joints"] = joints
    gauge = _Table(layers, "pressure_sensor", data.get("pressure_sensor", {}),
                   ("present", "range", "noise_std", "resolution", "time_constant"))
    if gauge.boolean("present", False):
        rng = gauge.number("range", lo=0.0, hi=1e8, lo_open=True)
        out["pressure_sensor"] = {"range": rng, "noise_std": gauge.number("noise_std", lo=0.0, hi=rng),
                                  "resolution": gauge.number("resolution", lo=0.0, hi=rng),
                                  "time_constant": gauge.number("time_constant", lo=0.0, hi=10.0)}
    amps = _Table(layers, "current_sensor", data.get("current_sensor", {}), ("present", "range", "noise_std",
                                                                              "resolution"))
    if amps.boolean("present", False):
        rng = amps.number("range", lo=0.0, hi=1e4, lo_open=True)
        out["current_sensor"] = {"range": rng, "noise_std": amps.number("noise_std", lo=0.0, hi=rng),
                                 "resolution": amps.number("resolution", lo=0.0, hi=rng)}
    return out


def _arm(canonical: dict) -> PhysicalArm:
    """Typed objects of a canonical arm."""
    c = canonical
    valves = {n: ValveType(n, **v) for n, v in c["valves"].items()}
    muscles = {}
    for n, m in c["muscles"].items():
        muscles[n] = MuscleType(
            n, m["nominal_length"], m["max_contraction"], m["max_pressure"], m["force_scale"],
            m["hysteresis_half_width"], m["hysteresis_stroke"],
            tuple(m["sarosi"][k] for k in _SAROSI) if "sarosi" in m else None,
            tuple(m["coefficients"][k] for k in _EQ1) if "coefficients" in m else None, m["source"])
    joints: list[Joint] = []
    for name, j in c["joints"].items():
        link = Link(**j["link"])
        where = f"joints.{name}"
        if j["actuator"] == "motor":
            joints.append(MotorJoint(name, j["gear_ratio"], j["torque_constant"], j["resistance"],
                                     j["rotor_inertia"], j["voltage_limit"], tuple(j["limits"]),
                                     j["coulomb_friction"], j["viscous_friction"], link, where))
        else:
            sides = [PairSide(muscles[s["muscle"]], s["pulley_radius"], s["pre_contraction"], valves[s["valve"]])
                     for s in (j["left"], j["right"])]
            joints.append(PmaJoint(name, *sides, j["coulomb_friction"], j["viscous_friction"],
                                   tuple(j["limits"]) or None, link, where))
    k = c["kinematics"]
    return PhysicalArm(
        tuple(joints),
        Kinematics(k["convention"], tuple(tuple(r) for r in k["dh"]), Path(k["urdf"]) if k["urdf"] else None,
                   tuple(tuple(lim) for lim in k.get("urdf_limits", []))),
        Pneumatics(**c["pneumatics"]), Encoder(**c["encoder"]), c["dynamics"]["gravity"],
        tuple(c["dynamics"]["operating_angles"]), Tool(tuple(c["tool"]["position"]), tuple(c["tool"]["rpy"])),
        Payload(**c["payload"]), canonical,
        PressureSensor(**c["pressure_sensor"]) if "pressure_sensor" in c else None,
        CurrentSensor(**c["current_sensor"]) if "current_sensor" in c else None)


# ---------------------------------------------------------------------------------------------
# Control, controllers, experiments.


def _controllers(layers: _Layers, data: dict, model: PhysicalArm, plant: PhysicalArm) -> Controllers:
    t = _Table(layers, "controllers", data, ("observer_input_model", "spring_compensation", "spring_compensation_scale",
                                             "observer_anti_windup", "motor",
                                             "options", *CONTROLLERS, "pressure_loop",
                                             "setpoint_filter"))
    motor = t.table("motor", ("input_gain_scale",))
    tables = {kind: t.table(kind, ("input_gain_scale", "derivative_filter", "defaults", "gains")) for kind in CONTROLLERS}
    gains: dict[str, dict[str, Any]] = {}
    where: dict[str, str] = {}
    for kind, kt in tables.items():
        cls = GAINS[kind]
        keys = tuple(cls.__dataclass_fields__)
        defaults = kt.table("defaults", ACTUATORS)
        own = kt.table("gains", model.names)
        gains[kind] = {}
        for j in model.joints:
            actuator = "motor" if j.is_motor else "pma"
            src = own if own.has(j.name) else defaults
            entry = j.name if own.has(j.name) else actuator
            g = src.table(entry, keys)
            missing = [k for k in keys if not g.has(k)]
            if missing:
                raise _error(layers, f"{g.key}.{missing[0]}", _MISSING,
                             f"gains of {kind} for joint {j.name!r} need {', '.join(keys)}")
            gains[kind][j.name] = cls(**{k: g.number(k, lo=0.0, hi=1e9) for k in keys})
            where[f"{kind}.{j.name}"] = g.key
        for actuator in ACTUATORS:   # defaults no joint uses are checked too
            if defaults.has(actuator):
                g = defaults.table(actuator, keys)
                for k in keys:
                    g.number(k, lo=0.0, hi=1e9)
    return Controllers(
        t.boolean("observer_input_model"), t.boolean("spring_compensation"),
        motor.number("input_gain_scale", lo=0.0, hi=100.0, lo_open=True),
        tables["npsmc"].number("input_gain_scale", lo=0.0, hi=100.0, lo_open=True),
        tables["adrc"].number("input_gain_scale", lo=0.0, hi=100.0, lo_open=True),
        tables["pid"].number("derivative_filter", lo=0.0, hi=10.0), gains, where,
        observer_anti_windup=t.boolean("observer_anti_windup"),
        pressure_loop=_pressure_loop(t.table("pressure_loop", ("enabled", "time_constant")), model, plant),
        options=_controller_options(t), setpoint_filter=_setpoint_filter(t),
        spring_compensation_scale=t.number("spring_compensation_scale", lo=0.0, hi=1.5))


def _setpoint_filter(t: _Table) -> SetpointFilter:
    f = t.table("setpoint_filter", ("enabled", "rate", "acceleration"))
    return SetpointFilter(f.boolean("enabled"), f.number("rate", lo=0.0, hi=100.0, lo_open=True),
                          f.number("acceleration", lo=0.0, hi=1e4, lo_open=True))


def _pressure_loop(t: _Table, model: PhysicalArm, plant: PhysicalArm) -> PressureLoop:
    """``[controllers.pressure_loop]``, refused when the model or the plant lacks gauges."""
    loop = PressureLoop(t.boolean("enabled"), t.number("time_constant", lo=1e-4, hi=10.0))
    if loop.enabled and (model.pressure_sensor is None or plant.pressure_sensor is None):
        raise t.error("enabled", "the pressure loop needs pressure sensors: set pressure_sensor.present = true "
                                 "(the model and the plant)")
    return loop


def _controller_options(t: _Table) -> ControllerOptions:
    o = t.table("options", ("feedforward", "b0_schedule", "valve_preview", "lead_ratio", "friction_velocity"))
    return ControllerOptions(o.boolean("feedforward"), o.boolean("b0_schedule"), o.boolean("valve_preview"),
                             o.number("lead_ratio", lo=1.0, hi=20.0), o.number("friction_velocity", lo=0.0, hi=10.0, lo_open=True))


def _experiments(layers: _Layers, data: dict, model: PhysicalArm, control: Control) -> Experiments:
    t = _Table(layers, "experiments", data, ("setpoint", "tracking", "robustness", "workspace", "safety"))
    sp = t.table("setpoint", ("joint", "high", "low", "large_high", "switch_time", "duration", "load_torque", "load_windows", "seed"))
    pma = [j.name for j in model.joints if not j.is_motor]
    joint = sp.string("joint") or (pma[0] if pma else None)
    if joint is not None and joint not in pma:
        raise sp.error("joint", f"must be an antagonistic joint of the arm: one of {', '.join(pma) or 'none'}")
    duration = sp.number("duration", lo=10 * control.period, hi=3600.0)
    switch = sp.number("switch_time", lo=0.0, hi=duration, lo_open=True, hi_open=True)
    windows = sp.raw("load_windows")
    if not isinstance(windows, list):
        raise sp.error("load_windows", "must be a list of [start, end] pairs (s)")
    pairs = []
    for w in windows:
        if (not isinstance(w, list) or len(w) != 2
                or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in w)
                or not 0.0 <= w[0] < w[1] <= duration):
            raise sp.error("load_windows", f"each window must be [start, end] with 0 <= start < end <= duration ({duration:g} s)")
        pairs.append((float(w[0]), float(w[1])))
    setpoint = SetpointExperiment(joint, sp.number("high", lo=-100, hi=100), sp.number("low", lo=-100, hi=100),
                                  sp.number("large_high", lo=-100, hi=100), switch, duration,
                                  sp.number("load_torque", lo=-1e4, hi=1e4), tuple(pairs), sp.integer("seed"))
    tr = t.table("tracking", ("path", "tracked_point", "start_angles", "radius", "tilt", "yaw", "laps", "lap_time",
                              "approach_time", "settle_time", "waypoints", "speed", "abort_error", "seed"))
    n = len(model.joints)
    start = tr.numbers("start_angles", lo=-100, hi=100) or (0.0,) * n
    if len(start) != n:
        raise tr.error("start_angles", f"must be empty (all zero) or have one angle per joint ({n})")
    path = tr.string("path", choices=PATHS)
    waypoints = tr.path("waypoints")
    if path == "waypoints" and waypoints is None:
        raise tr.error("waypoints", "path = \"waypoints\" needs a CSV file of x,y,z rows")
    total = tr.integer("laps", lo=1, hi=1000) * tr.number("lap_time", lo=10 * control.period, hi=3600.0)
    if path != "waypoints" and total + tr.number("settle_time", lo=0.0, hi=3600.0) > 3600.0:
        raise tr.error("laps", f"laps x lap_time + settle_time = {total:g} s: a path lasts at most 3600 s")
    if path == "waypoints" and (waypoints is None or not _exists(waypoints)):
        raise tr.error("waypoints", "the CSV file of x,y,z rows does not exist")
    tracking = TrackingExperiment(
        path, tr.string("tracked_point", choices=TRACKED_POINTS), start,
        tr.number("radius", lo=0.0, hi=10.0, lo_open=True), tr.number("tilt", lo=-10, hi=10),
        tr.number("yaw", lo=-10, hi=10),
        tr.integer("laps", lo=1, hi=1000), tr.number("lap_time", lo=10 * control.period, hi=3600.0),
        tr.number("approach_time", lo=10 * control.period, hi=3600.0), tr.number("settle_time", lo=0.0, hi=3600.0),
        waypoints, tr.number("speed", lo=0.0, hi=10.0, lo_open=True),
        tr.number("abort_error", lo=0.0, hi=2 * math.pi, lo_open=True), tr.integer("seed"))
    rb = t.table("robustness", ("samples", "spread", "seed"))
    ws = t.table("workspace", ("samples", "voxel", "seed"))
    return Experiments(
        setpoint, tracking,
        RobustnessExperiment(rb.integer("samples", lo=1, hi=10**6), rb.number("spread", lo=0.0, hi=1.0, hi_open=True),
                             rb.integer("seed")),
        WorkspaceExperiment(ws.integer("samples", lo=1, hi=10**7), ws.number("voxel", lo=1e-4, hi=10.0),
                            ws.integer("seed")),
        _safety_experiment(t, pma, joint, model, control))


def _safety_experiment(t: _Table, pma: list[str], setpoint_joint: str | None, model: PhysicalArm,
            control: Control) -> SafetyExperiment:
    """``[experiments.safety]``: every time inside the run, in order; angles within the joint's
    reach (checked against its limits in ``models.check``)."""
    sf = t.table("safety", tuple(f.name for f in fields(SafetyExperiment)))
    joint = sf.string("joint") or setpoint_joint
    if joint is not None and joint not in pma:
        raise sf.error("joint", f"must be an antagonistic joint of the arm: one of {', '.join(pma) or 'none'}")
    duration = sf.number("duration", lo=10 * control.period, hi=600.0)
    settle = sf.number("settle_time", lo=0.0, hi=600.0)
    move = sf.number("move_time", lo=10 * control.period, hi=duration, hi_open=True)
    event = sf.number("event_time", lo=move, hi=duration, hi_open=True)
    pose = sf.number("pose", lo=0.0, hi=2 * math.pi, lo_open=True)
    contact = sf.number("contact_angle", lo=0.0, hi=pose, lo_open=True, hi_open=True)
    quasi = sf.number("person_quasi_static_force", lo=0.0, hi=1e5, lo_open=True)
    return SafetyExperiment(
        joint, settle, pose, move, event, duration,
        sf.number("step", lo=0.0, hi=2 * math.pi, lo_open=True), sf.string("side", choices=("left", "right")),
        sf.number("hold_stiffness", lo=0.0, hi=1e6, lo_open=True), sf.number("hold_damping", lo=0.0, hi=1e4),
        sf.number("spike_amplitude", lo=-10.0, hi=10.0), sf.integer("spike_every", lo=1, hi=10**6),
        sf.number("drift_rate", lo=-100.0, hi=100.0), contact,
        sf.number("payload_factor", lo=0.0, hi=100.0), sf.string("person_region"),
        sf.number("person_stiffness", lo=0.0, hi=1e8, lo_open=True), sf.number("person_damping", lo=0.0, hi=1e5),
        sf.number("person_mass", lo=0.0, hi=1e3, lo_open=True), quasi,
        sf.number("person_transient_force", lo=quasi, hi=1e5),
        sf.number("max_overshoot", lo=0.0, hi=math.pi, lo_open=True),
        sf.number("recovery_band", lo=0.0, hi=math.pi, lo_open=True),
        sf.number("max_recovery_time", lo=0.0, hi=600.0, lo_open=True),
        sf.number("max_deviation", lo=0.0, hi=2 * math.pi, lo_open=True),
        sf.number("max_stop_delay", lo=0.0, hi=10.0), sf.number("max_tool_speed", lo=0.0, hi=100.0, lo_open=True),
        sf.number("limit_margin", lo=0.0, hi=math.pi), sf.integer("seed"),
        stall_time=sf.number("stall_time", lo=0.0, hi=duration - event, lo_open=True, hi_open=True),
        jitter_amplitude=sf.number("jitter_amplitude", lo=0.0, hi=1.0))


def _safety(layers: _Layers, data: dict, model: PhysicalArm, control: Control) -> Safety:
    t = _Table(layers, "safety", data, tuple(Safety.__dataclass_fields__))
    p0 = model.pneumatics.bias_pressure
    slew = t.number("pressure_slew_rate", lo=0.0, hi=1e10, lo_open=True)
    rng = t.numbers("encoder_range", length=2, lo=-1e6, hi=1e6)
    if not rng[0] < rng[1]:
        raise t.error("encoder_range", "must be [min, max] with min < max (rad)")
    return Safety(
        t.number("velocity_limit", lo=0.0, hi=1e4, lo_open=True),
        t.number("angle_margin", lo=0.0, hi=math.pi),
        slew,
        t.number("voltage_slew_rate", lo=0.0, hi=1e7, lo_open=True),
        t.number("watchdog_factor", lo=1.0, hi=min(1000.0, 10.0 / control.period), lo_open=True),
        t.string("action", choices=SAFE_ACTIONS),
        t.number("vent_rate", lo=0.0, hi=slew, lo_open=True),
        t.number("safe_pressure", lo=0.0, hi=p0),
        t.number("soft_start_time", lo=p0 / slew, hi=3600.0),
        t.number("jump_limit", lo=0.0, hi=2 * math.pi, lo_open=True),
        t.integer("frozen_periods", lo=1, hi=10**6),
        t.number("frozen_velocity", lo=0.0, hi=1e4, lo_open=True),
        t.integer("hold_periods", lo=0, hi=10**6),
        (rng[0], rng[1]),
        pressure_tolerance=t.number("pressure_tolerance", lo=0.0, hi=1e8, lo_open=True),
        pressure_persistence=t.number("pressure_persistence", lo=control.period, hi=3600.0),
        stop_from_valve_model=t.boolean("stop_from_valve_model"),
        contact_reaction=t.boolean("contact_reaction"),
        contact_error_threshold=t.number("contact_error_threshold", lo=0.0, hi=math.pi, lo_open=True),
        contact_persistence=t.number("contact_persistence", lo=control.period, hi=60.0),
        contact_still_band=t.number("contact_still_band", lo=0.0, hi=math.pi, lo_open=True),
        contact_lead=t.number("contact_lead", lo=0.0, hi=math.pi, lo_open=True),
        contact_rejoin_rate=t.number("contact_rejoin_rate", lo=0.0, hi=100.0, lo_open=True),
        contact_release_time=t.number("contact_release_time", lo=0.0, hi=60.0, lo_open=True),
        consistency_monitor=t.boolean("consistency_monitor"),
        consistency_threshold=t.number("consistency_threshold", lo=0.0, hi=100.0, lo_open=True),
        consistency_persistence=t.number("consistency_persistence", lo=control.period, hi=60.0),
        consistency_time_constant=t.number("consistency_time_constant", lo=control.period, hi=3600.0),
        consistency_bandwidth=t.number("consistency_bandwidth", lo=0.0, hi=2.0 / control.period, lo_open=True, hi_open=True),
        controlled_stop_time=t.number("controlled_stop_time", lo=0.0, hi=3600.0))


def _plant_data(layers: _Layers) -> dict:
    """The plant's raw tables: the model's physical tables with ``[plant]`` merged over them.
    The plant may change any value the model has, never add a joint, muscle or valve type."""
    raw = layers.data.get("plant", {})
    if not isinstance(raw, dict):
        raise _error(layers, "plant", raw, "must be a table of overrides of the model's tables")
    model = layers.data
    for table, over in raw.items():
        if table not in PHYSICAL_TABLES:
            raise _error(layers, f"plant.{table}", over,
                         f"the plant overrides physical tables only ({', '.join(PHYSICAL_TABLES)})")
        if table in ("joints", "muscles", "valves") and isinstance(over, dict):
            for name, v in over.items():
                if name not in model.get(table, {}):
                    raise _error(layers, f"plant.{table}.{name}", v,
                                 f"the model has no such {table[:-1]}: the plant can only change what the model has")
    plant = {k: copy.deepcopy(model[k]) for k in PHYSICAL_TABLES if k in model}
    return _deep_update(plant, raw)


def _deep_update(base: dict, extra: dict) -> dict:
    for k, v in extra.items():
        if isinstance(v, dict) and isinstance(base.get(k), dict):
            _deep_update(base[k], v)
        else:
            base[k] = copy.deepcopy(v)
    return base


def _relabel(layers: _Layers) -> _Layers:
    """The plant's layers: ``plant.X`` sources become ``X``'s, so errors name the plant table."""
    sources = dict(layers.sources)
    for key, label in layers.sources.items():
        if key.startswith("plant."):
            sources[key[6:]] = f"{label}: [plant]"
    return _Layers(layers.data, sources)


def build(layers: _Layers) -> Description:
    """The typed description of ``layers``; checks everything but the Rust constructors."""
    for key in layers.data:
        if key not in TABLES:
            raise DescriptionError(f"{layers.source(key)}: [{key}]: unknown table (valid: {', '.join(TABLES)})")
    ct = _Table(layers, "control", layers.data.get("control", {}), ("period", "substeps"))
    control = Control(ct.number("period", lo=1e-5, hi=1.0), ct.integer("substeps", lo=1, hi=1000))
    model = _arm(_resolve_arm(layers, layers.data))
    plant = _arm(_resolve_arm(_relabel(layers), _plant_data(layers)))
    controllers = _controllers(layers, layers.data.get("controllers", {}), model, plant)
    experiments = _experiments(layers, layers.data.get("experiments", {}), model, control)
    safety = _safety(layers, layers.data.get("safety", {}), model, control)
    rt = _Table(layers, "runtime", layers.data.get("runtime", {}),
                ("hold_cycles", "stop_ramp_time", "watchdog", "abort_error"))
    runtime = Runtime(rt.integer("hold_cycles", lo=0, hi=100_000),
                      rt.number("stop_ramp_time", lo=control.period, hi=60.0),
                      rt.number("watchdog", lo=control.period, hi=60.0),
                      rt.number("abort_error", lo=0.0, hi=2 * math.pi, lo_open=True))
    return Description(model, plant, control, controllers, experiments, safety, runtime, layers)


def load(config: str | Path | list[str | Path] | None = None, overrides: list[str] | None = None) -> Description:
    """The description of ``config`` (one file or preset name, or a list, applied in order)
    and ``overrides``, checked once: types and names here, physical ranges by building every
    Rust model of both arms (:func:`pneumarm.models.check`)."""
    configs = [] if config is None else [config] if isinstance(config, (str, Path)) else list(config)
    desc = build(layered(configs, overrides))
    from pneumarm import models
    models.check(desc)
    return desc


def apply_overrides(desc: Description, overrides: list[str]) -> Description:
    """``desc`` with each ``table.key=value`` of ``overrides`` applied (and checked)."""
    layers = _Layers(copy.deepcopy(desc.layers.data), dict(desc.layers.sources))
    for item in overrides:
        _override(layers, item)
    out = build(layers)
    from pneumarm import models
    models.check(out)
    return out


# ---------------------------------------------------------------------------------------------
# The plant's canonical keys: differences, perturbations.


def leaves(canonical: dict, prefix: str = "") -> dict[str, Any]:
    """Every leaf of a canonical arm by dotted key (``joints.elbow.left.pulley_radius``)."""
    out = {}
    for k, v in canonical.items():
        key = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict):
            out.update(leaves(v, key))
        else:
            out[key] = v
    return out


def differences(desc: Description) -> dict[str, dict[str, Any]]:
    """Where the plant differs from the model: ``{key: {"model": m, "plant": p}}``."""
    m, p = leaves(desc.model.canonical), leaves(desc.plant.canonical)
    return {k: {"model": m.get(k), "plant": p.get(k)} for k in sorted(set(m) | set(p)) if m.get(k) != p.get(k)}


#: The plant parameters a perturbation scales, as patterns over canonical keys (``*`` any
#: name). The kinematics, pressures and valve ranges stay: the controllers' references and
#: the hardware's limits come from them.
PHYSICAL = (
    "valves.*.time_constant", "valves.*.transport_delay",
    "joints.*.coulomb_friction", "joints.*.viscous_friction",
    "joints.*.link.mass", "joints.*.link.radius",
    "joints.*.left.pulley_radius", "joints.*.right.pulley_radius",
    "joints.*.left.pre_contraction", "joints.*.right.pre_contraction",
    "joints.*.torque_constant", "joints.*.resistance", "joints.*.rotor_inertia",
    "muscles.*.force_scale", "muscles.*.hysteresis_half_width", "muscles.*.hysteresis_stroke",
    "payload.mass", "encoder.noise_std",
)


def physical_parameters(desc: Description) -> list[str]:
    """The plant's canonical keys that :data:`PHYSICAL` names, in order."""
    keys = leaves(desc.plant.canonical)
    return [k for pattern in PHYSICAL for k in keys if fnmatch.fnmatchcase(k, pattern)
            and isinstance(keys[k], float)]


def perturbed(desc: Description, factors: dict[str, float]) -> Description:
    """``desc`` with its *plant* scaled: each canonical key (or ``*`` pattern, which must
    match) multiplied by its factor (finite, > 0). The model, and so every controller, stays.
    A perturbation is the last step: its layers stay the unperturbed description's, so apply
    any overrides first (``apply_overrides`` of the result starts again from those layers)."""
    plant = copy.deepcopy(desc.plant.canonical)
    keys = leaves(plant)
    for pattern, factor in factors.items():
        if isinstance(factor, bool) or not isinstance(factor, (int, float)) or not math.isfinite(factor) or factor <= 0:
            raise DescriptionError(f"perturbation factor for {pattern!r} = {factor}: must be finite and > 0")
        hits = [k for k in keys if fnmatch.fnmatchcase(k, pattern)]
        if not hits:
            raise DescriptionError(f"perturbation of unknown plant parameter {pattern!r}")
        for key in hits:
            value = keys[key]
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise DescriptionError(f"perturbation of {key!r}: not a number ({_fmt(value)})")
            *parents, leaf = key.split(".")
            node = plant
            for p in parents:
                node = node[p]
            node[leaf] = float(value) * factor
    out = Description(desc.model, _arm(plant), desc.control, desc.controllers, desc.experiments, desc.safety, desc.runtime,
                      desc.layers)
    from pneumarm import models
    models.check_arm(out, out.plant, "perturbed plant")
    return out
