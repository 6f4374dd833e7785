//! The safety supervisor: one per joint, between its controller and its actuator.
//!
//! Every control period the supervisor checks the joint's measurement and the period's
//! timing, decides whether the controller may command the actuator, and limits what reaches
//! it. It has four modes ([`Mode`]):
//!
//! - **Starting**: the soft start. A pair's two pressures ramp together from where they are
//!   to the bias pressure P0, at `P0 / soft_start_time`; the controller does not run. A motor
//!   has nothing to ramp. The ramp done, the controller takes over (Running); if the ramp
//!   took any period, the controller starts afresh at the measured angle.
//! - **Running**: the controller's command (ΔP around P0, or the armature voltage),
//!   saturated to the actuator's range and slew-rate limited, reaches the actuator, and the
//!   controller is told what did ([`Controller::applied`]: anti-windup). With the contact
//!   reaction ([`crate::safety::contact`]) a joint held back yields: its controller starts
//!   afresh and sees a reference that rejoins the true one at a bounded rate.
//! - **Holding**: an implausible measurement (not finite, outside the encoder's range, or
//!   a jump no joint makes in one period) is not given to the controller; the actuator keeps
//!   its last command. A plausible measurement within `hold_periods` returns to Running
//!   (a single spike is ridden through); more bad ones stop the joint.
//! - **SafeStop**: a limit was reached (the angle within `angle_margin` of the joint's
//!   limits, so before a hard stop; the velocity), the encoder froze while the joint was
//!   commanded to move, the control period ran late (watchdog), the measurement stayed
//!   implausible, another joint of the arm stopped, a stop was asked for, or (options) a
//!   pressure gauge or the model-consistency monitor ([`crate::safety::consistency`]) found a
//!   fault. The safe action ([`SafeAction`]) runs until a deliberate
//!   [`reset`](SupervisorParams::reset), which soft-starts again; with a controlled stop
//!   ([`with_controlled_stop`](SupervisorParams::with_controlled_stop)) the joint's own loop
//!   first holds the stop's angle for a time.
//!
//! Every change of mode is a [`Transition`] with its [`Reason`] and time. At most one
//! happens per [`step`](SupervisorParams::step), so a per-period log of the mode and the last
//! transition is complete.
//!
//! The safe action never jumps the command (ISO 4414: a loss of power or pressure must not
//! create a hazard; see `docs/safety.md`): *hold* blocks both muscles of each pair at their
//! commanded pressures; *vent* lets the pressures leave last-in first-out: first the pressure
//! difference (the last in: the higher muscle falls to the lower one), then the common mode
//! (the first in: both fall together to `safe_pressure`), at `vent_rate`, never rising, so
//! the joint sags slowly instead of dropping. A motor's voltage ramps to 0 V at the slew rate
//! in both cases: the shorted armature brakes the joint by its back-EMF damping.
//!
//! Beyond the paper: the paper has no supervisor.
//!
//! ```
//! use pneumarm_core::actuation::joint::{AntagonisticJointParams, JointLoad};
//! use pneumarm_core::actuation::muscle::MuscleParams;
//! use pneumarm_core::control::controller::{OutputLimits, Reference};
//! use pneumarm_core::control::pid::PidParams;
//! use pneumarm_core::safety::supervisor::{ActuatorCommand, Mode, SafetyConfig, SupervisorParams};
//! let load = JointLoad::new(0.05, 0.0, 0.0, 0.0, 0.0).unwrap();
//! let pair = AntagonisticJointParams::new(MuscleParams::festo_mas20(0.3).unwrap(), 0.03, 0.125, 3e5, 6e5, load).unwrap();
//! let sup = SupervisorParams::pma(&SafetyConfig::default(), &pair, (-1.0, 1.0), 1e-3).unwrap();
//! let pid = PidParams::new(1e5, 0.0, 0.0, 1e-3, 1e-3, OutputLimits::symmetric(3e5).unwrap()).unwrap();
//! let mut s = sup.initial_state([3e5, 3e5]);
//! let mut c = pneumarm_core::control::controller::Controller::initial_state(&pid, 0.0);
//! // Already at P0: the controller runs from the first period (ΔP = 1e5 · 0.1 = 1e4 Pa).
//! let u = sup.step(&mut s, &pid, &mut c, &Reference::hold(0.1), 0.0, 0.0, false);
//! assert_eq!((s.mode, u), (Mode::Running, ActuatorCommand::Pressures([3.1e5, 2.9e5])));
//! // A NaN reading: the pressures hold.
//! let u = sup.step(&mut s, &pid, &mut c, &Reference::hold(0.1), f64::NAN, 1e-3, false);
//! assert_eq!((s.mode, u), (Mode::Holding, ActuatorCommand::Pressures([3.1e5, 2.9e5])));
//! ```

use crate::actuation::joint::AntagonisticJointParams;
use crate::actuation::motor::MotorJointParams;
use crate::control::controller::{Controller, OutputLimits, Reference};
use crate::error::{check, finite, ParamError};
use crate::safety::consistency::{ConsistencyConfig, ConsistencyParams, ConsistencyState};
use crate::safety::contact::{ContactConfig, ContactParams, ContactState};

/// What a stopped joint does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SafeAction {
    /// Both muscles of each pair blocked at their pressures; a motor brakes (0 V).
    Hold,
    /// Each pair equalised down to `safe_pressure` at `vent_rate`; a motor brakes (0 V).
    Vent,
}

/// The supervisor's mode.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Mode {
    /// Soft start: pressures ramp to P0; the controller waits.
    #[default]
    Starting,
    /// The controller commands the actuator, limited.
    Running,
    /// An implausible measurement: the last command holds, the controller waits.
    Holding,
    /// The safe action runs until a reset.
    SafeStop,
}

impl Mode {
    /// 0 to 3 in the order of the declaration, for logs.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// "starting", "running", "holding" or "safe_stop".
    pub fn name(self) -> &'static str {
        match self {
            Mode::Starting => "starting",
            Mode::Running => "running",
            Mode::Holding => "holding",
            Mode::SafeStop => "safe_stop",
        }
    }
}

/// Why the supervisor changed mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reason {
    /// The soft start reached P0 (Starting → Running).
    RampDone,
    /// A plausible measurement again (Holding → Running).
    Recovered,
    /// A deliberate reset (any → Starting).
    Reset,
    /// A stop was asked for ([`SupervisorParams::request_stop`]).
    Commanded,
    /// Another joint of the arm stopped.
    ArmStop,
    /// The measurement was NaN or infinite.
    NonFinite,
    /// The measurement was outside the encoder's range.
    OutOfRange,
    /// The measurement jumped further in one period than `jump_limit`.
    Jump,
    /// The measurement stayed exactly the same for `frozen_periods` while the reference moved.
    Frozen,
    /// The measured angle came within `angle_margin` of the joint's limits.
    AngleLimit,
    /// The measured velocity passed `velocity_limit`.
    VelocityLimit,
    /// The control period ran late (or the time did not advance).
    Watchdog,
    /// A pressure gauge stayed outside its band around the valve model's prediction
    /// ([`crate::safety::pressure_check`]: a fallen supply, a stuck valve, a burst muscle).
    Pressure,
    /// The joint did not do what the applied command should make it do: the supervisor's
    /// observer's disturbance estimate left its baseline by more than the model explains
    /// ([`crate::safety::consistency`]: a burst muscle, a broken rope, a stuck valve, a held
    /// joint).
    Consistency,
}

impl Reason {
    /// 0 to 13 in the order of the declaration, for logs.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The reason in snake case, e.g. "velocity_limit".
    pub fn name(self) -> &'static str {
        match self {
            Reason::RampDone => "ramp_done",
            Reason::Recovered => "recovered",
            Reason::Reset => "reset",
            Reason::Commanded => "commanded",
            Reason::ArmStop => "arm_stop",
            Reason::NonFinite => "non_finite",
            Reason::OutOfRange => "out_of_range",
            Reason::Jump => "jump",
            Reason::Frozen => "frozen",
            Reason::AngleLimit => "angle_limit",
            Reason::VelocityLimit => "velocity_limit",
            Reason::Watchdog => "watchdog",
            Reason::Pressure => "pressure",
            Reason::Consistency => "consistency",
        }
    }
}

/// One change of mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    /// Mode before.
    pub from: Mode,
    /// Mode after.
    pub to: Mode,
    /// Why.
    pub reason: Reason,
    /// The time of the step (or reset) that made it, s.
    pub time: f64,
}

/// What reaches the actuator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ActuatorCommand {
    /// A pair's (left, right) muscle pressures, Pa.
    Pressures([f64; 2]),
    /// A motor's armature voltage, V.
    Voltage(f64),
}

/// The arm-wide safety settings as given (the `[safety]` table), before validation;
/// [`SupervisorParams::pma`] and [`SupervisorParams::motor`] check them for one joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyConfig {
    /// Largest measured joint speed, rad/s, in (0, 10⁴].
    pub velocity_limit: f64,
    /// How far inside the joint's angle limits (its hard stops, or narrower) a reading stops
    /// the joint, so that it stops before it strikes them, rad, in [0, half the range).
    pub angle_margin: f64,
    /// Fastest change of a muscle pressure command, Pa/s, in (0, 10¹⁰].
    pub pressure_slew_rate: f64,
    /// Fastest change of a motor voltage command, V/s, in (0, 10⁷].
    pub voltage_slew_rate: f64,
    /// Longest time between two steps, s, in (period, 10].
    pub watchdog_timeout: f64,
    /// What a stopped joint does.
    pub action: SafeAction,
    /// Rate at which vent lowers a pressure, Pa/s, in (0, pressure_slew_rate].
    pub vent_rate: f64,
    /// Pressure vent lowers a pair to, Pa, in [0, P0].
    pub safe_pressure: f64,
    /// Time to ramp a pair from 0 to P0, s, in [P0 / pressure_slew_rate, 3600].
    pub soft_start_time: f64,
    /// Largest plausible change of the measurement in one period, rad, in (0, 2π].
    pub jump_limit: f64,
    /// Periods of an unchanged measurement while the reference moves that mean a frozen
    /// encoder, in [1, 10⁶].
    pub frozen_periods: u32,
    /// Reference speed above which the joint counts as commanded to move, rad/s, in (0, 10⁴].
    pub frozen_velocity: f64,
    /// Consecutive implausible measurements ridden through before a stop, in [0, 10⁶].
    pub hold_periods: u32,
    /// The range the encoder can read, rad: (lo, hi), finite, lo < hi.
    pub encoder_range: (f64, f64),
}

impl Default for SafetyConfig {
    /// The values of `data/defaults.toml`'s `[safety]` table at T = 1 ms (see
    /// `docs/safety.md` for why).
    fn default() -> Self {
        SafetyConfig {
            velocity_limit: 25.0,
            angle_margin: 0.02,
            pressure_slew_rate: 5.0e8,
            voltage_slew_rate: 1.0e5,
            watchdog_timeout: 0.0015,
            action: SafeAction::Vent,
            vent_rate: 1.0e5,
            safe_pressure: 1.0e5,
            soft_start_time: 2.0,
            jump_limit: 0.05,
            frozen_periods: 200,
            frozen_velocity: 0.05,
            hold_periods: 5,
            encoder_range: (-core::f64::consts::PI, core::f64::consts::PI),
        }
    }
}

/// The actuator a supervisor limits.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Output {
    Pma { bias: f64, caps: [f64; 2], range: OutputLimits },
    Motor { range: OutputLimits },
}

/// One joint's validated supervisor: its limits and the safe action (immutable).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupervisorParams {
    config: SafetyConfig,
    output: Output,
    angle_limits: (f64, f64),
    /// The readings that stop the joint: below `lo + margin`, above `hi - margin`, rad.
    stop_band: (f64, f64),
    /// Largest plausible change of the reading per period at the velocity limit, rad.
    velocity_step: f64,
    /// Largest command change per period (Pa or V).
    slew_step: f64,
    /// Pressure drop per period while venting, Pa.
    vent_step: f64,
    /// Pressure change per period of the soft start, Pa.
    ramp_step: f64,
    /// Control period T, s.
    period: f64,
    /// The valves' lag per period, `1 - e^{-T/τ}` ([`with_valve_lag`](Self::with_valve_lag));
    /// 0: no model, the safe action starts from the last command.
    lag: f64,
    /// The contact reaction ([`with_contact_reaction`](Self::with_contact_reaction)), if any.
    contact: Option<ContactParams>,
    /// The model-consistency monitor ([`with_consistency_monitor`](Self::with_consistency_monitor)), if any.
    consistency: Option<ConsistencyParams>,
    /// Periods of the controlled stop ([`with_controlled_stop`](Self::with_controlled_stop)); 0: none.
    controlled_stop: u32,
}

/// One joint's supervisor data (the caller owns it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupervisorState {
    /// Current mode.
    pub mode: Mode,
    /// The last command sent: pressures (left, right) for a pair, `[V, 0]` for a motor.
    pub output: [f64; 2],
    /// The command as ΔP (Pa, Running and Holding: the controller's after the limits; else
    /// `(left - right) / 2`) or V.
    pub command: f64,
    /// The most recent transition, if any.
    pub last_transition: Option<Transition>,
    /// Transitions so far.
    pub transitions: u32,
    /// The pressures (left, right, Pa) the muscles are believed to have reached: the
    /// outputs sent through the valves' first-order lag with a lag model
    /// ([`SupervisorParams::with_valve_lag`]), the pressures at the start without one.
    pub estimate: [f64; 2],
    /// The contact reaction's state (untouched without one).
    pub contact: ContactState,
    /// The model-consistency monitor's state (untouched without one).
    pub consistency: ConsistencyState,
    /// Periods of the controlled stop still to run (the loop holding `stop_angle`).
    pub stopping: u32,
    /// The angle a controlled stop holds, rad: the last good reading at the stop.
    pub stop_angle: f64,
    inconsistent: bool,
    acting: bool,
    last_good: f64,
    has_good: bool,
    periods_since_good: u32,
    bad: u32,
    frozen: u32,
    last_time: f64,
    has_time: bool,
    restart_controller: bool,
    stop_requested: bool,
    reported: Option<Reason>,
}

/// A measurement's fault, if any.
#[inline]
fn implausible(config: &SafetyConfig, s: &SupervisorState, y: f64) -> Option<Reason> {
    if !y.is_finite() {
        return Some(Reason::NonFinite);
    }
    let (lo, hi) = config.encoder_range;
    if y < lo || y > hi {
        return Some(Reason::OutOfRange);
    }
    if s.has_good && (y - s.last_good).abs() > config.jump_limit * s.periods_since_good as f64 {
        return Some(Reason::Jump);
    }
    None
}

/// `x` moved towards `target` by at most `step`; exactly `target` once within reach.
#[inline]
fn approach(x: f64, target: f64, step: f64) -> f64 {
    if (target - x).abs() <= step {
        target
    } else if target > x {
        x + step
    } else {
        x - step
    }
}

impl SupervisorParams {
    fn validate(config: &SafetyConfig, angle_limits: (f64, f64), period: f64, output: Output) -> Result<Self, ParamError> {
        let c = config;
        check("velocity_limit", c.velocity_limit, 0.0, 1e4, true, false)?;
        finite("angle_limits.min", angle_limits.0)?;
        check("angle_limits.max", angle_limits.1, angle_limits.0, f64::INFINITY, true, true)?;
        check("angle_margin", c.angle_margin, 0.0, (angle_limits.1 - angle_limits.0) / 2.0, false, true)?;
        check("pressure_slew_rate", c.pressure_slew_rate, 0.0, 1e10, true, false)?;
        check("voltage_slew_rate", c.voltage_slew_rate, 0.0, 1e7, true, false)?;
        check("period", period, 0.0, 1.0, true, false)?;
        check("watchdog_timeout", c.watchdog_timeout, period, 10.0, true, false)?;
        check("vent_rate", c.vent_rate, 0.0, c.pressure_slew_rate, true, false)?;
        let bias = match output {
            Output::Pma { bias, .. } => {
                check("safe_pressure", c.safe_pressure, 0.0, bias, false, false)?;
                check("soft_start_time", c.soft_start_time, bias / c.pressure_slew_rate, 3600.0, false, false)?;
                bias
            }
            Output::Motor { .. } => 0.0,
        };
        check("jump_limit", c.jump_limit, 0.0, core::f64::consts::TAU, true, false)?;
        check("frozen_periods", c.frozen_periods as f64, 1.0, 1e6, false, false)?;
        check("frozen_velocity", c.frozen_velocity, 0.0, 1e4, true, false)?;
        check("hold_periods", c.hold_periods as f64, 0.0, 1e6, false, false)?;
        let (elo, ehi) = c.encoder_range;
        finite("encoder_range.min", elo)?;
        check("encoder_range.max", ehi, elo, f64::INFINITY, true, true)?;
        let slew = match output {
            Output::Pma { .. } => c.pressure_slew_rate,
            Output::Motor { .. } => c.voltage_slew_rate,
        };
        Ok(SupervisorParams {
            config: *c,
            output,
            angle_limits,
            stop_band: (angle_limits.0 + c.angle_margin, angle_limits.1 - c.angle_margin),
            velocity_step: c.velocity_limit * period,
            slew_step: slew * period,
            vent_step: c.vent_rate * period,
            ramp_step: bias / c.soft_start_time * period,
            period,
            lag: 0.0,
            contact: None,
            consistency: None,
            controlled_stop: 0,
        })
    }

    /// This supervisor with a model of its pair's valves: a first-order lag of
    /// `time_constant` τ (s, in (0, 10]; the valve's, Eq. of `actuation::valve` without its
    /// transport delay) from each output to the muscle's pressure. A stop then starts its safe
    /// action from the modelled pressures, not from the last command: a command the valves
    /// had not yet reached (a controller swinging ΔP across its range in a few periods, as
    /// when a fault shakes the arm) is not completed by the stop, which would move the joint
    /// the way the controller was only beginning to push it. The step to the model's
    /// pressures is slew-limited as every command. A motor has no valves: refused. Beyond
    /// the paper, and an option (`[safety] stop_from_valve_model`).
    pub fn with_valve_lag(self, time_constant: f64) -> Result<Self, ParamError> {
        if !self.is_pma() {
            return Err(ParamError { name: "valve time_constant (a motor joint has no valves)", value: time_constant, min: 0.0, max: -1.0, min_open: false, max_open: false });
        }
        let tau = check("valve time_constant", time_constant, 0.0, 10.0, true, false)?;
        Ok(SupervisorParams { lag: 1.0 - libm::exp(-self.period / tau), ..self })
    }

    /// This supervisor with the contact reaction of `config` ([`crate::safety::contact`]):
    /// while running, a joint held back (a large error that persists while the joint stays
    /// still) has its controller restarted at the measured angle and rejoins its reference at
    /// a bounded rate, the command released from its wound-up value without a jump. Beyond the
    /// paper, and an option (`[safety] contact_reaction`).
    pub fn with_contact_reaction(self, config: &ContactConfig) -> Result<Self, ParamError> {
        Ok(SupervisorParams { contact: Some(ContactParams::new(config, self.period)?), ..self })
    }

    /// The contact reaction, if any.
    pub fn contact_reaction(&self) -> Option<&ContactParams> {
        self.contact.as_ref()
    }

    /// This supervisor with the model-consistency monitor of `config`
    /// ([`crate::safety::consistency`]), U the actuator's largest command (|ΔP| or |V|): while
    /// running, the supervisor's own observer (the model's b and valves, the readings and the
    /// commands it let through) estimates the disturbance F̂, and one that leaves its slow
    /// baseline by more than `threshold · b · U` for the persistence stops the joint (reason
    /// [`Reason::Consistency`], the period after), whatever the controller. Beyond the paper,
    /// and an option (`[safety] consistency_monitor`).
    pub fn with_consistency_monitor(self, config: &ConsistencyConfig) -> Result<Self, ParamError> {
        let range = match self.output {
            Output::Pma { range, .. } | Output::Motor { range } => range,
        };
        let most = (-range.min()).max(range.max());
        Ok(SupervisorParams { consistency: Some(ConsistencyParams::new(config, most, self.period)?), ..self })
    }

    /// The model-consistency monitor, if any.
    pub fn consistency_monitor(&self) -> Option<&ConsistencyParams> {
        self.consistency.as_ref()
    }

    /// This supervisor with a controlled stop of `duration` (s, in [0, 3600]; 0: none, the
    /// default): a stop whose fault leaves the encoder and the loop's timing trustworthy (the
    /// consistency monitor, the pressure check, a commanded stop, another joint's stop) first
    /// runs the joint's own controller for `duration` on a frozen reference, the last good
    /// angle (IEC 60204-1 stop category 1: stop with power, then remove it), its command
    /// limited as while running; then the safe action from there. A joint whose fault leaves
    /// one side pulling (a stuck-open valve, a burst muscle) is thus held by its loop instead
    /// of being vented into its hard stop; a `duration` as long as the hour holds it until a
    /// reset (category 2). A bad reading during the controlled stop ends it at once. Beyond
    /// the paper, and an option (`[safety] controlled_stop_time`).
    pub fn with_controlled_stop(self, duration: f64) -> Result<Self, ParamError> {
        let d = check("controlled_stop_time", duration, 0.0, 3600.0, false, false)?;
        Ok(SupervisorParams { controlled_stop: libm::round(d / self.period) as u32, ..self })
    }

    /// Periods of the controlled stop (0: none).
    pub fn controlled_stop_periods(&self) -> u32 {
        self.controlled_stop
    }

    /// The supervisor of an antagonistic pair: pressures within `[0, cap]` of each muscle
    /// ([`AntagonisticJointParams::pressure_caps`]), ΔP within
    /// [`pressure_difference_range`](AntagonisticJointParams::pressure_difference_range),
    /// the soft start towards its P0; `angle_limits` (rad) of the joint (its hard stops or
    /// narrower), `period` T (s) in (0, 1]. Each setting is checked against the range its
    /// [`SafetyConfig`] field states.
    pub fn pma(config: &SafetyConfig, joint: &AntagonisticJointParams, angle_limits: (f64, f64), period: f64) -> Result<Self, ParamError> {
        let (lo, hi) = joint.pressure_difference_range();
        let (cl, cr) = joint.pressure_caps();
        let bias = joint.bias_pressure();
        Self::validate(config, angle_limits, period, Output::Pma { bias, caps: [cl, cr], range: OutputLimits::new(lo, hi)? })
    }

    /// The supervisor of a motor joint: voltage within `±voltage_limit`; `angle_limits` and
    /// `period` as [`pma`](Self::pma). `safe_pressure` and `soft_start_time` do not apply.
    pub fn motor(config: &SafetyConfig, motor: &MotorJointParams, angle_limits: (f64, f64), period: f64) -> Result<Self, ParamError> {
        Self::motor_voltage(config, motor.voltage_limit(), angle_limits, period)
    }

    /// [`motor`](Self::motor) from the motor's `voltage_limit` (V, > 0) alone, all the
    /// supervisor needs of it (for a caller without the motor's model, as the C API).
    pub fn motor_voltage(config: &SafetyConfig, voltage_limit: f64, angle_limits: (f64, f64), period: f64) -> Result<Self, ParamError> {
        let range = OutputLimits::symmetric(voltage_limit).map_err(|e| ParamError { name: "voltage_limit", ..e })?;
        Self::validate(config, angle_limits, period, Output::Motor { range })
    }

    /// The settings.
    pub fn config(&self) -> &SafetyConfig {
        &self.config
    }

    /// The joint's angle limits, rad.
    pub fn angle_limits(&self) -> (f64, f64) {
        self.angle_limits
    }

    /// Whether this supervises a pair (else a motor).
    pub fn is_pma(&self) -> bool {
        matches!(self.output, Output::Pma { .. })
    }

    /// Periods the soft start takes from `pressures` (Pa) to P0 (0 for a motor).
    pub fn ramp_periods(&self, pressures: [f64; 2]) -> u32 {
        match self.output {
            Output::Pma { bias, .. } => {
                let far = (pressures[0] - bias).abs().max((pressures[1] - bias).abs());
                libm::ceil(far / self.ramp_step) as u32
            }
            Output::Motor { .. } => 0,
        }
    }

    /// A supervisor in Starting with the actuator at `pressures` (Pa; the valves' current
    /// pressures, clamped into `[0, cap]`; NaN counts as vented, 0 Pa); a motor at 0 V.
    pub fn initial_state(&self, pressures: [f64; 2]) -> SupervisorState {
        let output = match self.output {
            Output::Pma { caps, .. } => core::array::from_fn(|i| if pressures[i].is_nan() { 0.0 } else { pressures[i].clamp(0.0, caps[i]) }),
            Output::Motor { .. } => [0.0; 2],
        };
        SupervisorState {
            mode: Mode::Starting,
            output,
            command: self.command_of(&output),
            last_transition: None,
            transitions: 0,
            estimate: output,
            contact: ContactState::default(),
            consistency: ConsistencyState::default(),
            stopping: 0,
            stop_angle: 0.0,
            inconsistent: false,
            acting: false,
            last_good: 0.0,
            has_good: false,
            periods_since_good: 0,
            bad: 0,
            frozen: 0,
            last_time: 0.0,
            has_time: false,
            restart_controller: false,
            stop_requested: false,
            reported: None,
        }
    }

    fn command_of(&self, output: &[f64; 2]) -> f64 {
        match self.output {
            Output::Pma { .. } => (output[0] - output[1]) / 2.0,
            Output::Motor { .. } => output[0],
        }
    }

    /// What the actuator was sent last (the command a stalled loop leaves latched).
    pub fn last_command(&self, s: &SupervisorState) -> ActuatorCommand {
        self.actuator(s)
    }

    fn actuator(&self, s: &SupervisorState) -> ActuatorCommand {
        match self.output {
            Output::Pma { .. } => ActuatorCommand::Pressures(s.output),
            Output::Motor { .. } => ActuatorCommand::Voltage(s.output[0]),
        }
    }

    fn enter(&self, s: &mut SupervisorState, to: Mode, reason: Reason, time: f64) {
        s.last_transition = Some(Transition { from: s.mode, to, reason, time });
        if to == Mode::SafeStop {
            s.acting = false;
            s.stopping = 0;
        }
        s.transitions = s.transitions.wrapping_add(1);
        s.mode = to;
    }

    /// Asks for a stop: the next [`step`](Self::step) enters SafeStop (reason
    /// [`Reason::Commanded`]).
    pub fn request_stop(&self, s: &mut SupervisorState) {
        s.stop_requested = true;
    }

    /// A fault found outside the supervisor (the pressure check): the next
    /// [`step`](Self::step) enters SafeStop with `reason`.
    pub fn report_fault(&self, s: &mut SupervisorState, reason: Reason) {
        s.reported = Some(reason);
    }

    /// A deliberate reset at `time` (s): from any mode to Starting (reason
    /// [`Reason::Reset`]); the fault counters and the measurement history are cleared, the
    /// soft start ramps from the pressures last sent, and the controller starts afresh when it
    /// takes over.
    pub fn reset(&self, s: &mut SupervisorState, time: f64) {
        self.enter(s, Mode::Starting, Reason::Reset, time);
        s.has_good = false;
        s.bad = 0;
        s.frozen = 0;
        s.has_time = false;
        s.restart_controller = true;
        s.stop_requested = false;
        s.reported = None;
        s.contact.clear();
        s.consistency.clear();
        s.inconsistent = false;
        s.stopping = 0;
    }

    /// The fault of this step that stops the joint, if any (plausibility of `y` aside).
    #[inline]
    fn stop_reason(&self, s: &SupervisorState, reference: &Reference, y: f64, plausible: bool, time: f64, arm_stop: bool) -> Option<Reason> {
        let c = &self.config;
        if s.stop_requested {
            return Some(Reason::Commanded);
        }
        if let Some(reason) = s.reported {
            return Some(reason);
        }
        if s.inconsistent {
            return Some(Reason::Consistency);
        }
        if arm_stop {
            return Some(Reason::ArmStop);
        }
        if !time.is_finite() || (s.has_time && !(time > s.last_time && time - s.last_time <= c.watchdog_timeout)) {
            return Some(Reason::Watchdog);
        }
        if !plausible {
            return None;
        }
        if y < self.stop_band.0 || y > self.stop_band.1 {
            return Some(Reason::AngleLimit);
        }
        if s.has_good && (y - s.last_good).abs() > self.velocity_step * s.periods_since_good as f64 {
            return Some(Reason::VelocityLimit);
        }
        let frozen = s.mode == Mode::Running && s.has_good && y == s.last_good && reference.velocity.abs() >= c.frozen_velocity;
        if frozen && s.frozen + 1 >= c.frozen_periods {
            return Some(Reason::Frozen);
        }
        None
    }

    /// The safe action's next output.
    #[inline]
    fn safe_output(&self, s: &SupervisorState) -> [f64; 2] {
        match self.output {
            Output::Motor { .. } => [approach(s.output[0], 0.0, self.slew_step), 0.0],
            Output::Pma { .. } if self.config.action == SafeAction::Hold => s.output,
            Output::Pma { .. } => {
                let [l, r] = s.output;
                let (safe, d) = (self.config.safe_pressure, self.vent_step);
                let fall = |p: f64, to: f64| if p > to { (p - d).max(to) } else { p };
                if l != r && l.max(r) > safe {
                    // The difference leaves first: the higher muscle falls to the lower one.
                    let floor = l.min(r).max(safe);
                    if l > r { [fall(l, floor), r] } else { [l, fall(r, floor)] }
                } else {
                    [fall(l, safe), fall(r, safe)]
                }
            }
        }
    }

    /// The controller's command `u` plus `offset` (the contact reaction's), saturated to the
    /// actuator's range and slew-limited, sent; the controller told what was applied
    /// (anti-windup: a muscle's cap may have cut one side of the pair).
    #[inline]
    fn apply<C: Controller>(&self, s: &mut SupervisorState, controller: &C, controller_state: &mut C::State, u: f64, offset: f64) {
        let (range, bias, caps) = match self.output {
            Output::Pma { bias, caps, range } => (range, bias, caps),
            Output::Motor { range } => (range, 0.0, [0.0; 2]),
        };
        let u = approach(s.command, range.saturate(if offset != 0.0 { u + offset } else { u }), self.slew_step);
        s.command = u;
        s.output = match self.output {
            Output::Pma { .. } => [(bias + u).clamp(0.0, caps[0]), (bias - u).clamp(0.0, caps[1])],
            Output::Motor { .. } => [u, 0.0],
        };
        let capped = matches!(self.output, Output::Pma { .. }) && s.output != [bias + u, bias - u];
        let applied = if capped { self.command_of(&s.output) } else { u };
        controller.applied(controller_state, if offset != 0.0 { applied - offset } else { applied });
    }

    /// One control period at `time` (s): checks `measurement` (rad) and the timing, steps
    /// `controller` if the mode lets it, and returns what reaches the actuator: always finite,
    /// within the actuator's range, and never more than the slew rate times T from the last
    /// command (the soft start and vent are slower still). `arm_stop`: another joint of the
    /// arm is stopped, so this one stops too.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn step<C: Controller>(
        &self,
        s: &mut SupervisorState,
        controller: &C,
        controller_state: &mut C::State,
        reference: &Reference,
        measurement: f64,
        time: f64,
        arm_stop: bool,
    ) -> ActuatorCommand {
        let y = measurement;
        let fault = implausible(&self.config, s, y);
        if s.mode != Mode::SafeStop {
            if let Some(reason) = self.stop_reason(s, reference, y, fault.is_none(), time, arm_stop) {
                // A controlled stop needs a loop it can trust: a good reading, on time, from
                // a controller that was running.
                let trusted = matches!(reason, Reason::Consistency | Reason::Pressure | Reason::Commanded | Reason::ArmStop);
                let stopping = if trusted && fault.is_none() && s.mode == Mode::Running { self.controlled_stop } else { 0 };
                self.enter(s, Mode::SafeStop, reason, time);
                s.stopping = stopping;
                s.stop_angle = y;
            } else if let Some(reason) = fault {
                if s.bad >= self.config.hold_periods {
                    self.enter(s, Mode::SafeStop, reason, time);
                } else if s.mode == Mode::Running {
                    self.enter(s, Mode::Holding, reason, time);
                }
            } else if s.mode == Mode::Holding {
                self.enter(s, Mode::Running, Reason::Recovered, time);
            } else if s.mode == Mode::Starting && self.ramp_periods(s.output) == 0 {
                self.enter(s, Mode::Running, Reason::RampDone, time);
                if s.restart_controller {
                    *controller_state = controller.initial_state(y);
                    s.restart_controller = false;
                    s.consistency.clear();
                }
            }
        }
        // The history: good samples, bad ones in a row, unchanged ones while moving.
        if fault.is_none() {
            s.frozen = if s.has_good && y == s.last_good && reference.velocity.abs() >= self.config.frozen_velocity { s.frozen + 1 } else { 0 };
            s.last_good = y;
            s.has_good = true;
            s.periods_since_good = 1;
            s.bad = 0;
        } else {
            s.bad = s.bad.saturating_add(1);
            s.periods_since_good = s.periods_since_good.saturating_add(1);
        }
        if time.is_finite() {
            s.last_time = time;
            s.has_time = true;
        }
        match s.mode {
            Mode::Running => {
                // The contact reaction: the reference the controller sees, a restart on a trip,
                // and the offset that releases the wound-up command without a jump.
                let (u, offset) = match &self.contact {
                    None => (controller.step(controller_state, reference, y), 0.0),
                    Some(c) => {
                        let seen = c.step(&mut s.contact, reference, y, s.command);
                        if seen.trip {
                            *controller_state = controller.initial_state(y);
                        }
                        let u = controller.step(controller_state, &seen.reference, y);
                        if seen.trip {
                            c.tripped(&mut s.contact, s.command, u);
                        }
                        (u, s.contact.offset)
                    }
                };
                self.apply(s, controller, controller_state, u, offset);
                if let Some(m) = &self.consistency {
                    s.inconsistent |= m.observe(&mut s.consistency, y, s.command);
                }
            }
            Mode::Holding => {}
            Mode::Starting => {
                s.restart_controller |= self.ramp_periods(s.output) > 0;
                if let Output::Pma { bias, .. } = self.output {
                    s.output = s.output.map(|p| approach(p, bias, self.ramp_step));
                }
                s.command = self.command_of(&s.output);
            }
            Mode::SafeStop if s.stopping > 0 && fault.is_none() => {
                // The controlled stop: the joint's own loop holds the angle of the stop.
                s.stopping -= 1;
                let u = controller.step(controller_state, &Reference::hold(s.stop_angle), y);
                self.apply(s, controller, controller_state, u, 0.0);
            }
            Mode::SafeStop => {
                s.stopping = 0;
                if !s.acting && self.lag > 0.0 {
                    // The stop starts where the muscles are, not where they were sent.
                    if let Output::Pma { caps, .. } = self.output {
                        s.output = core::array::from_fn(|i| approach(s.output[i], s.estimate[i].clamp(0.0, caps[i]), self.slew_step));
                    }
                }
                s.acting = true;
                s.output = self.safe_output(s);
                s.command = self.command_of(&s.output);
            }
        }
        if self.lag > 0.0 {
            s.estimate = core::array::from_fn(|i| s.estimate[i] + self.lag * (s.output[i] - s.estimate[i]));
        }
        self.actuator(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actuation::joint::JointLoad;
    use crate::actuation::muscle::MuscleParams;
    use crate::control::controller::Terms;
    use crate::test_inputs::hostile_reading;
    use proptest::prelude::*;

    /// A controller that returns `gain · (reference - measurement)` and counts its steps, so
    /// a test sees when it ran and with what.
    #[derive(Debug, Clone, Copy)]
    struct Probe {
        gain: f64,
        limits: OutputLimits,
    }

    #[derive(Debug, Clone, Copy, PartialEq)]
    struct ProbeState {
        steps: u32,
        start: f64,
    }

    impl Controller for Probe {
        type State = ProbeState;
        fn initial_state(&self, measurement: f64) -> ProbeState {
            ProbeState { steps: 0, start: measurement }
        }
        fn step(&self, s: &mut ProbeState, r: &Reference, y: f64) -> f64 {
            s.steps += 1;
            self.limits.saturate(self.gain * (r.position - y))
        }
        fn terms(&self, _: &ProbeState) -> Terms {
            Terms::default()
        }
        fn limits(&self) -> &OutputLimits {
            &self.limits
        }
    }

    const T: f64 = 1e-3;

    fn pair() -> AntagonisticJointParams {
        let load = JointLoad::new(0.05, 0.0, 0.0, 0.0, 0.0).unwrap();
        AntagonisticJointParams::new(MuscleParams::festo_mas20(0.3).unwrap(), 0.03, 0.125, 3e5, 6e5, load).unwrap()
    }

    fn motor() -> MotorJointParams {
        let load = JointLoad::new(0.05, 0.0, 0.0, 0.0, 0.0).unwrap();
        MotorJointParams::new(load, 50.0, 0.03, 2.0, 1e-6, 24.0).unwrap()
    }

    fn probe(gain: f64, limit: f64) -> Probe {
        Probe { gain, limits: OutputLimits::symmetric(limit).unwrap() }
    }

    /// The defaults with a 6 rad/s speed limit and a 1e9 Pa/s slew rate (10⁶ Pa per period:
    /// never binding), the values the cases below are worked out for.
    fn config() -> SafetyConfig {
        SafetyConfig { velocity_limit: 6.0, pressure_slew_rate: 1e9, ..SafetyConfig::default() }
    }

    fn sup(c: &SafetyConfig) -> SupervisorParams {
        SupervisorParams::pma(c, &pair(), (-1.0, 1.0), T).unwrap()
    }

    /// Steps `n` periods from time `t0` at period T with the measurement `y(k)`.
    #[allow(clippy::too_many_arguments)]
    fn run(p: &SupervisorParams, s: &mut SupervisorState, c: &Probe, cs: &mut ProbeState, r: &Reference, n: usize, t0: f64, y: impl Fn(usize) -> f64) -> ActuatorCommand {
        let mut out = ActuatorCommand::Voltage(0.0);
        for k in 0..n {
            out = p.step(s, c, cs, r, y(k), t0 + k as f64 * T, false);
        }
        out
    }

    fn running(p: &SupervisorParams) -> (SupervisorState, ProbeState) {
        let mut s = p.initial_state([3e5, 3e5]);
        let mut cs = probe(0.0, 3e5).initial_state(0.0);
        p.step(&mut s, &probe(0.0, 3e5), &mut cs, &Reference::hold(0.0), 0.0, 0.0, false);
        assert_eq!(s.mode, Mode::Running);
        (s, cs)
    }

    fn last(s: &SupervisorState) -> (Mode, Mode, Reason) {
        let t = s.last_transition.unwrap();
        (t.from, t.to, t.reason)
    }

    /// Starting → Running: from vented muscles (0 Pa) the soft start at P0 / 2 s = 1.5e5 Pa/s
    /// is 150 Pa per period, so P0 = 3e5 Pa takes exactly 2000 periods; the controller does
    /// not run during them, takes over in period 2001 and starts afresh at the angle measured
    /// then (0.3 rad, not the 0.0 it was made at).
    #[test]
    fn soft_start_ramps_to_p0_in_the_soft_start_time() {
        let p = sup(&config());
        let c = probe(1e4, 3e5);
        let mut s = p.initial_state([0.0, 0.0]);
        assert_eq!(p.ramp_periods(s.output), 2000);
        let mut cs = c.initial_state(0.0);
        let r = Reference::hold(0.5);
        for k in 0..2000 {
            let out = p.step(&mut s, &c, &mut cs, &r, 0.3, k as f64 * T, false);
            let expect = 150.0 * (k + 1) as f64;
            let ActuatorCommand::Pressures([l, rr]) = out else { panic!() };
            assert!((l - expect).abs() < 1e-6 && l == rr, "period {k}: {l}");
            assert_eq!(s.mode, Mode::Starting);
        }
        assert_eq!(s.output, [3e5, 3e5]);
        assert_eq!(cs.steps, 0);
        let out = p.step(&mut s, &c, &mut cs, &r, 0.3, 2.0, false);
        assert_eq!(last(&s), (Mode::Starting, Mode::Running, Reason::RampDone));
        assert_eq!(s.last_transition.unwrap().time, 2.0);
        assert_eq!((cs.steps, cs.start), (1, 0.3));
        // ΔP = 1e4 (0.5 - 0.3) = 2000 Pa around P0.
        assert_eq!(out, ActuatorCommand::Pressures([3.02e5, 2.98e5]));
        // From above P0 (5 bar on one side) the ramp comes down: 2e5 / 150 = 1333.3 → 1334.
        assert_eq!(p.ramp_periods([5e5, 3e5]), 1334);
    }

    /// Already at P0, the controller runs in the first period with the state it was made
    /// with (no restart), and the command is its own: nothing of the supervisor in between.
    #[test]
    fn at_p0_the_controller_runs_at_once_unchanged() {
        let p = sup(&config());
        let c = probe(1e5, 3e5);
        let mut s = p.initial_state([3e5, 3e5]);
        let mut cs = c.initial_state(0.25);
        let out = p.step(&mut s, &c, &mut cs, &Reference::hold(0.2), 0.1, 0.0, false);
        assert_eq!((cs.steps, cs.start), (1, 0.25));
        assert_eq!(out, ActuatorCommand::Pressures([3e5 + 1e4, 3e5 - 1e4]));
        assert_eq!(s.command, 1e5 * (0.2 - 0.1));
    }

    /// Anti-windup through the supervisor: with the slew limit at 1e4 Pa per period, a PID
    /// (kp = 0, ki T e = 1e8 · 1e-3 · 0.5 = 5e4 Pa of integral per period) wishes 5e4 Pa; the
    /// supervisor lets 1e4, 2e4, ... through, each short of the wish, so each increment is taken
    /// back and the integral stays 0 until period 5, when the command reaches the wish and the
    /// integral keeps its 5e4; from then the wish is 1e5 and the command, cut short again,
    /// leaves it at 5e4. Without the rule it would be 5e4 (k + 1), 3e5 (clamped) by period 8.
    /// An NPSMC's LESO is fed exactly what the supervisor sent.
    #[test]
    fn the_controller_learns_the_applied_command() {
        use crate::control::npsmc::NpsmcParams;
        use crate::control::observer::LesoParams;
        use crate::control::pid::PidParams;
        let cfg = SafetyConfig { pressure_slew_rate: 1e7, ..config() };
        let p = sup(&cfg);
        let (mut s, _) = running(&p);
        let pid = PidParams::new(0.0, 1e8, 0.0, 0.0, T, OutputLimits::symmetric(3e5).unwrap()).unwrap();
        let mut ps = Controller::initial_state(&pid, 0.0);
        for k in 0..8 {
            p.step(&mut s, &pid, &mut ps, &Reference::hold(0.5), 0.0, (k + 1) as f64 * T, false);
            assert!((s.command - 1e4 * (k + 1) as f64).abs() < 1e-6, "period {k}: {}", s.command);
            assert_eq!(ps.command, s.command);
            let integral = if k < 4 { 0.0 } else { 5e4 };
            assert!((ps.integral - integral).abs() < 1e-6, "period {k}: {}", ps.integral);
        }
        let leso = LesoParams::new(100.0, 50.0, T).unwrap();
        let npsmc = NpsmcParams::new(100.0, 20.0, 5.0, 1e3, leso, OutputLimits::symmetric(3e5).unwrap()).unwrap();
        let (mut s, _) = running(&p);
        let mut ns = Controller::initial_state(&npsmc, 0.0);
        for k in 0..20 {
            p.step(&mut s, &npsmc, &mut ns, &Reference::hold(0.5), 0.0, (k + 1) as f64 * T, false);
            assert_eq!(ns.command, s.command, "period {k}");
        }
    }

    /// The slew limit, by hand: 1e7 Pa/s at T = 1 ms is 1e4 Pa per period, so a step demand
    /// of 2.5e4 Pa arrives as 1e4, 2e4, 2.5e4; a motor's 1e4 V/s is 10 V per period, so
    /// 24 V arrives as 10, 20, 24.
    #[test]
    fn slew_limit_by_hand() {
        let cfg = SafetyConfig { pressure_slew_rate: 1e7, voltage_slew_rate: 1e4, ..config() };
        let p = sup(&cfg);
        let (mut s, _) = running(&p);
        let c = probe(2.5e5, 3e5);
        let mut cs = c.initial_state(0.0);
        let mut got = [0.0; 3];
        for (k, g) in got.iter_mut().enumerate() {
            p.step(&mut s, &c, &mut cs, &Reference::hold(0.1), 0.0, (k + 1) as f64 * T, false);
            *g = s.command;
        }
        assert_eq!(got, [1e4, 2e4, 2.5e4]);
        let m = SupervisorParams::motor(&cfg, &motor(), (-3.0, 3.0), T).unwrap();
        let mut s = m.initial_state([0.0; 2]);
        let c = probe(1e3, 24.0);
        let mut cs = c.initial_state(0.0);
        let mut volts = [0.0; 3];
        for (k, v) in volts.iter_mut().enumerate() {
            let ActuatorCommand::Voltage(u) = m.step(&mut s, &c, &mut cs, &Reference::hold(1.0), 0.0, k as f64 * T, false) else { panic!() };
            *v = u;
        }
        assert_eq!(volts, [10.0, 20.0, 24.0]);
    }

    /// Running → Holding → Running: one NaN is ridden through (the pressures hold, the
    /// controller does not see it), the next good sample recovers.
    #[test]
    fn a_single_bad_sample_is_held_and_recovered() {
        let p = sup(&config());
        let (mut s, _) = running(&p);
        let c = probe(1e5, 3e5);
        let mut cs = c.initial_state(0.0);
        let r = Reference::hold(0.1);
        let before = p.step(&mut s, &c, &mut cs, &r, 0.0, T, false);
        for (bad, reason) in [(f64::NAN, Reason::NonFinite), (f64::INFINITY, Reason::NonFinite), (4.0, Reason::OutOfRange), (0.04 + 0.051, Reason::Jump)] {
            let steps = cs.steps;
            let held = p.step(&mut s, &c, &mut cs, &r, bad, 2.0 * T, false);
            assert_eq!((held, cs.steps), (before, steps), "{bad}");
            assert_eq!(last(&s), (Mode::Running, Mode::Holding, reason));
            p.step(&mut s, &c, &mut cs, &r, 0.0, 3.0 * T, false);
            assert_eq!(last(&s), (Mode::Holding, Mode::Running, Reason::Recovered));
            assert_eq!(cs.steps, steps + 1);
            s.has_time = false;
        }
    }

    /// Holding → SafeStop: with hold_periods = 5 the sixth bad sample in a row stops; a jump
    /// compares with the last good sample over the periods since it (0.05 rad per period), so
    /// a reading 0.2 rad away after four bad periods (limit 0.25) is good again.
    #[test]
    fn persistent_bad_samples_stop_and_jumps_scale_with_the_gap() {
        let p = sup(&config());
        let (mut s, mut cs) = running(&p);
        let c = probe(0.0, 3e5);
        let r = Reference::hold(0.0);
        for k in 1..=5 {
            p.step(&mut s, &c, &mut cs, &r, f64::NAN, k as f64 * T, false);
            assert_eq!(s.mode, Mode::Holding, "bad sample {k}");
        }
        p.step(&mut s, &c, &mut cs, &r, f64::NAN, 6.0 * T, false);
        assert_eq!(last(&s), (Mode::Holding, Mode::SafeStop, Reason::NonFinite));
        let (mut s, mut cs) = running(&p);
        for k in 1..=4 {
            p.step(&mut s, &c, &mut cs, &r, f64::NAN, k as f64 * T, false);
        }
        p.step(&mut s, &c, &mut cs, &r, 0.2, 5.0 * T, false);
        // 0.2 rad in 5 periods is 40 rad/s: plausible, but past the velocity limit.
        assert_eq!(last(&s), (Mode::Holding, Mode::SafeStop, Reason::VelocityLimit));
    }

    /// Starting → SafeStop on persistent bad samples, and Running → SafeStop on each limit:
    /// the angle (1 rad less the 0.02 margin), the velocity (6 rad/s: 6.5 mrad in one period), the
    /// frozen encoder (the 200th unchanged reading while the reference moves at 0.05 rad/s; a
    /// still reference never trips), the watchdog (a step 1.6 ms late against 1.5 ms, and a
    /// time that does not advance), a requested stop and another joint's.
    #[test]
    fn every_limit_stops() {
        let p = sup(&config());
        let c = probe(0.0, 3e5);
        let r = Reference::hold(0.0);
        let mut s = p.initial_state([0.0, 0.0]);
        let mut cs = c.initial_state(0.0);
        run(&p, &mut s, &c, &mut cs, &r, 6, 0.0, |_| f64::NAN);
        assert_eq!(last(&s), (Mode::Starting, Mode::SafeStop, Reason::NonFinite));

        let stop = |y: &dyn Fn(usize) -> f64, reference: Reference, times: &dyn Fn(usize) -> f64, n: usize| {
            let (mut s, mut cs) = running(&p);
            for k in 0..n {
                p.step(&mut s, &c, &mut cs, &reference, y(k), times(k), false);
                if s.mode == Mode::SafeStop {
                    return Some((k, last(&s).2));
                }
            }
            None
        };
        let t = |k: usize| (k + 1) as f64 * T;
        // 4.5 mrad per period (4.5 rad/s, below the velocity limit) passes 0.98 rad at k = 218.
        assert_eq!(stop(&|k| 0.0045 * k as f64, r, &t, 400), Some((218, Reason::AngleLimit)));
        assert_eq!(stop(&|k| -0.0036 * k as f64, r, &t, 400), Some((273, Reason::AngleLimit)));
        assert_eq!(stop(&|_| 0.0065, r, &t, 10), Some((0, Reason::VelocityLimit)));
        assert_eq!(stop(&|_| 0.0055, r, &t, 10), None);
        let moving = Reference { position: 0.0, velocity: 0.05, acceleration: 0.0 };
        assert_eq!(stop(&|_| 0.0, moving, &t, 500), Some((199, Reason::Frozen)));
        let slow = Reference { velocity: 0.049, ..moving };
        assert_eq!(stop(&|_| 0.0, slow, &t, 500), None);
        assert_eq!(stop(&|_| 0.0, r, &|k| if k < 5 { t(k) } else { t(k) + 0.6e-3 }, 10), Some((5, Reason::Watchdog)));
        assert_eq!(stop(&|_| 0.0, r, &|k| if k < 5 { t(k) } else { t(k) + 0.4e-3 }, 10), None);
        assert_eq!(stop(&|_| 0.0, r, &|_| T, 10), Some((1, Reason::Watchdog)));
        assert_eq!(stop(&|_| 0.0, r, &|_| f64::NAN, 10), Some((0, Reason::Watchdog)));
        let (mut s, mut cs) = running(&p);
        p.request_stop(&mut s);
        p.step(&mut s, &c, &mut cs, &r, 0.0, T, false);
        assert_eq!(last(&s), (Mode::Running, Mode::SafeStop, Reason::Commanded));
        let (mut s, mut cs) = running(&p);
        p.step(&mut s, &c, &mut cs, &r, 0.0, T, true);
        assert_eq!(last(&s), (Mode::Running, Mode::SafeStop, Reason::ArmStop));
    }

    /// Holding → SafeStop on a limit while holding (another joint's stop), and SafeStop →
    /// Starting → Running through a reset: the soft start ramps from the vented pressures
    /// and the controller restarts at the measured angle. SafeStop is left only by a reset.
    #[test]
    fn holding_stops_and_reset_restarts() {
        let p = sup(&SafetyConfig { action: SafeAction::Vent, ..config() });
        let (mut s, mut cs) = running(&p);
        let c = probe(0.0, 3e5);
        let r = Reference::hold(0.0);
        p.step(&mut s, &c, &mut cs, &r, f64::NAN, T, false);
        assert_eq!(s.mode, Mode::Holding);
        p.step(&mut s, &c, &mut cs, &r, 0.0, 2.0 * T, true);
        assert_eq!(last(&s), (Mode::Holding, Mode::SafeStop, Reason::ArmStop));
        run(&p, &mut s, &c, &mut cs, &r, 3000, 3.0 * T, |_| 0.0);
        assert_eq!((s.mode, s.output), (Mode::SafeStop, [1e5, 1e5]));
        p.reset(&mut s, 4.0);
        assert_eq!(last(&s), (Mode::SafeStop, Mode::Starting, Reason::Reset));
        assert_eq!(s.last_transition.unwrap().time, 4.0);
        // 2e5 Pa at 150 Pa per period: 1334 periods (the last a part step).
        assert_eq!(p.ramp_periods(s.output), 1334);
        let c = probe(1e5, 3e5);
        let mut cs = c.initial_state(0.0);
        run(&p, &mut s, &c, &mut cs, &r, 1334, 4.0, |_| 0.01);
        assert_eq!((s.mode, s.output, cs.steps), (Mode::Starting, [3e5, 3e5], 0));
        p.step(&mut s, &c, &mut cs, &r, 0.01, 4.0 + 1334.0 * T, false);
        assert_eq!(last(&s), (Mode::Starting, Mode::Running, Reason::RampDone));
        assert_eq!((cs.steps, cs.start), (1, 0.01));
        assert_eq!(s.transitions, 5);
    }

    /// A reset is allowed from every mode and always lands in Starting with its reason and
    /// time; from P0 the next step takes over again (the controller restarted at the reading).
    #[test]
    fn reset_from_every_mode() {
        let p = sup(&config());
        let c = probe(1e5, 3e5);
        let r = Reference::hold(0.0);
        for mode in [Mode::Starting, Mode::Running, Mode::Holding, Mode::SafeStop] {
            let mut s = p.initial_state([3e5, 3e5]);
            let mut cs = c.initial_state(0.0);
            s.mode = mode;
            p.reset(&mut s, 0.5);
            assert_eq!(s.last_transition, Some(Transition { from: mode, to: Mode::Starting, reason: Reason::Reset, time: 0.5 }));
            p.step(&mut s, &c, &mut cs, &r, 0.02, 0.5, false);
            assert_eq!((last(&s), cs.start), ((Mode::Starting, Mode::Running, Reason::RampDone), 0.02), "from {mode:?}");
        }
    }

    /// Vent by hand: from (4.5, 2.0) bar at 1 bar/s (100 Pa per period) to 1 bar, the
    /// difference leaves first (2.5 bar: 2500 periods, the low side unchanged), then both
    /// fall together (1 bar: 1000 periods); no pressure ever rises. Hold keeps them.
    #[test]
    fn vent_is_last_in_first_out_at_the_vent_rate_and_hold_blocks() {
        let p = sup(&config());
        let c = probe(0.0, 3e5);
        let r = Reference::hold(0.0);
        let mut s = p.initial_state([3e5, 3e5]);
        s.mode = Mode::SafeStop;
        s.output = [4.5e5, 2.0e5];
        let mut cs = c.initial_state(0.0);
        let mut prev = s.output;
        for k in 0..3600 {
            p.step(&mut s, &c, &mut cs, &r, 0.0, k as f64 * T, false);
            assert!(s.output[0] <= prev[0] && s.output[1] <= prev[1]);
            assert!(prev[0] - s.output[0] <= 100.0 + 1e-9 && prev[1] - s.output[1] <= 100.0 + 1e-9);
            prev = s.output;
            if k == 2499 {
                assert!((s.output[0] - 2e5).abs() < 1e-6 && s.output[1] == 2e5, "{:?}", s.output);
            }
            if k < 2499 {
                assert_eq!(s.output[1], 2e5);
            }
            if k == 3499 {
                assert!((s.output[0] - 1e5).abs() < 1e-6 && (s.output[1] - 1e5).abs() < 1e-6, "{:?}", s.output);
            }
        }
        assert_eq!(s.output, [1e5, 1e5]);
        let h = sup(&SafetyConfig { action: SafeAction::Hold, ..config() });
        let (mut s, mut cs) = running(&h);
        s.output = [4.5e5, 2.0e5];
        h.request_stop(&mut s);
        run(&h, &mut s, &c, &mut cs, &r, 100, T, |_| 0.0);
        assert_eq!((s.mode, s.output), (Mode::SafeStop, [4.5e5, 2.0e5]));
        // A motor brakes: 24 V down at 4e3 V/s (4 V per period) is 0 V after six periods.
        let m = SupervisorParams::motor(&SafetyConfig { voltage_slew_rate: 4e3, ..config() }, &motor(), (-3.0, 3.0), T).unwrap();
        let mut s = m.initial_state([0.0; 2]);
        s.mode = Mode::SafeStop;
        s.output = [24.0, 0.0];
        let volts: [f64; 7] = core::array::from_fn(|k| {
            let ActuatorCommand::Voltage(v) = m.step(&mut s, &c, &mut cs, &r, 0.0, k as f64 * T, false) else { panic!() };
            v
        });
        assert_eq!(volts, [20.0, 16.0, 12.0, 8.0, 4.0, 0.0, 0.0]);
    }

    /// With a 30 ms valve lag (α = 1 - e^{-1/30} per period) a controller that steps ΔP from
    /// 0 to 1e5 Pa (4 and 2 bar) is stopped 10 periods later: the muscles are then at
    /// P0 ± 1e5 (1 - (1 - α)^10) by the model, and hold blocks them there, where vent starts
    /// its last-in first-out descent (the higher muscle falling 100 Pa per period). Without
    /// the model, hold keeps the command, 4 and 2 bar. A motor has no valves.
    #[test]
    fn with_a_valve_lag_the_stop_starts_from_the_modelled_pressures() {
        let alpha = 1.0 - libm::exp(-T / 0.03);
        let reached = 1e5 * (1.0 - libm::pow(1.0 - alpha, 10.0));
        let c = probe(1e6, 3e5);
        let r = Reference::hold(0.1);
        for (action, lagged) in [(SafeAction::Hold, true), (SafeAction::Hold, false), (SafeAction::Vent, true)] {
            let p = sup(&SafetyConfig { action, ..config() });
            let p = if lagged { p.with_valve_lag(0.03).unwrap() } else { p };
            let (mut s, mut cs) = running(&p);
            run(&p, &mut s, &c, &mut cs, &r, 10, T, |_| 0.0);
            assert_eq!(s.output, [4e5, 2e5]);
            if lagged {
                assert!((s.estimate[0] - 3e5 - reached).abs() < 1e-6 && (3e5 - s.estimate[1] - reached).abs() < 1e-6, "{:?}", s.estimate);
            }
            p.request_stop(&mut s);
            run(&p, &mut s, &c, &mut cs, &r, 1, 11.0 * T, |_| 0.0);
            let expect = match (action, lagged) {
                (SafeAction::Hold, true) => [3e5 + reached, 3e5 - reached],
                (SafeAction::Hold, false) => [4e5, 2e5],
                (SafeAction::Vent, _) => [3e5 + reached - 100.0, 3e5 - reached],
            };
            assert_eq!(s.mode, Mode::SafeStop);
            assert!((s.output[0] - expect[0]).abs() < 1e-6 && (s.output[1] - expect[1]).abs() < 1e-6, "{action:?} {lagged}: {:?}", s.output);
        }
        assert!((reached - 1e5 * (1.0 - libm::exp(-10.0 / 30.0))).abs() < 1e-6, "(1 - α)^k = e^{{-kT/τ}}");
        assert_eq!(sup(&config()).with_valve_lag(0.0).unwrap_err().name, "valve time_constant");
        assert_eq!(sup(&config()).with_valve_lag(f64::NAN).unwrap_err().name, "valve time_constant");
        let m = SupervisorParams::motor(&config(), &motor(), (-3.0, 3.0), T).unwrap();
        assert!(m.with_valve_lag(0.03).is_err());
    }

    #[test]
    fn settings_are_validated_with_their_names() {
        let j = pair();
        for (name, cfg) in [
            ("velocity_limit", SafetyConfig { velocity_limit: 0.0, ..config() }),
            ("angle_margin", SafetyConfig { angle_margin: -1.0, ..config() }),
            ("angle_margin", SafetyConfig { angle_margin: 1.0, ..config() }),
            ("pressure_slew_rate", SafetyConfig { pressure_slew_rate: f64::NAN, ..config() }),
            ("voltage_slew_rate", SafetyConfig { voltage_slew_rate: 0.0, ..config() }),
            ("watchdog_timeout", SafetyConfig { watchdog_timeout: T, ..config() }),
            ("vent_rate", SafetyConfig { vent_rate: 2e9, ..config() }),
            ("safe_pressure", SafetyConfig { safe_pressure: 3.5e5, ..config() }),
            ("soft_start_time", SafetyConfig { pressure_slew_rate: 1e5, vent_rate: 1e5, soft_start_time: 2.0, ..config() }),
            ("jump_limit", SafetyConfig { jump_limit: 0.0, ..config() }),
            ("frozen_periods", SafetyConfig { frozen_periods: 0, ..config() }),
            ("frozen_velocity", SafetyConfig { frozen_velocity: f64::INFINITY, ..config() }),
            ("encoder_range.max", SafetyConfig { encoder_range: (1.0, 1.0), ..config() }),
            ("encoder_range.min", SafetyConfig { encoder_range: (f64::NAN, 1.0), ..config() }),
        ] {
            assert_eq!(SupervisorParams::pma(&cfg, &j, (-1.0, 1.0), T).unwrap_err().name, name);
        }
        let e = SupervisorParams::pma(&config(), &j, (1.0, -1.0), T).unwrap_err();
        assert_eq!(e.name, "angle_limits.max");
        // soft_start_time at least P0 / slew: 3e5 / 1e5 = 3 s.
        let e = SupervisorParams::pma(&SafetyConfig { pressure_slew_rate: 1e5, vent_rate: 1e5, ..config() }, &j, (-1.0, 1.0), T).unwrap_err();
        assert_eq!((e.name, e.min), ("soft_start_time", 3.0));
        assert!(SupervisorParams::motor(&config(), &motor(), (-3.0, 3.0), T).is_ok());
        assert_eq!(Mode::SafeStop.name(), "safe_stop");
        assert_eq!((Mode::Holding.code(), Reason::Watchdog.code(), Reason::VelocityLimit.name()), (2, 11, "velocity_limit"));
        assert_eq!((Reason::Pressure.code(), Reason::Pressure.name()), (12, "pressure"));
    }

    fn measurement() -> impl Strategy<Value = f64> {
        hostile_reading(-1.2f64..1.2, 0.5)
    }

    proptest! {
        /// Any measurement sequence (NaN, infinities, huge jumps, stuck values) and any
        /// controller gain, pair or motor, hold or vent, a pair with a valve model or without,
        /// with the contact reaction or without:
        /// every command is finite, within the actuator's range, never more than the slew
        /// step from the last one, and the mode is one of the four (SafeStop once entered
        /// stays).
        #[test]
        fn commands_stay_finite_bounded_and_slew_limited(
            ys in prop::collection::vec(measurement(), 1..300),
            gain in prop_oneof![Just(0.0), -1e9f64..1e9, Just(1e300)],
            vent in any::<bool>(),
            start in prop::array::uniform2(-1e6f64..1e7),
            is_motor in any::<bool>(),
            lag in prop_oneof![Just(None), (1e-4f64..1.0).prop_map(Some)],
            contact in any::<bool>(),
        ) {
            let cfg = SafetyConfig { pressure_slew_rate: 1e8, action: if vent { SafeAction::Vent } else { SafeAction::Hold }, ..config() };
            let (p, limit, caps) = if is_motor {
                (SupervisorParams::motor(&cfg, &motor(), (-1.0, 1.0), T).unwrap(), 24.0, [24.0, 0.0])
            } else {
                // With or without the valve model the stop starts from.
                let p = sup(&cfg);
                (lag.map_or(p, |tau| p.with_valve_lag(tau).unwrap()), 3e5, [6e5, 6e5])
            };
            // With the contact reaction (a short persistence, so that it trips and rejoins).
            let p = if contact { p.with_contact_reaction(&ContactConfig { persistence: 5.0 * T, ..ContactConfig::default() }).unwrap() } else { p };
            let c = Probe { gain, limits: OutputLimits::symmetric(limit).unwrap() };
            let mut s = p.initial_state(start);
            let mut cs = c.initial_state(0.0);
            let step = if is_motor { cfg.voltage_slew_rate * T } else { cfg.pressure_slew_rate * T };
            let mut prev = s.output;
            let mut stopped = false;
            for (k, y) in ys.iter().enumerate() {
                let out = p.step(&mut s, &c, &mut cs, &Reference::hold(0.3), *y, k as f64 * T, false);
                let v = match out { ActuatorCommand::Pressures(v) => v, ActuatorCommand::Voltage(u) => [u, 0.0] };
                prop_assert_eq!(v, s.output);
                for i in 0..2 {
                    prop_assert!(v[i].is_finite());
                    if is_motor {
                        prop_assert!(v[0].abs() <= 24.0);
                    } else {
                        prop_assert!(v[i] >= 0.0 && v[i] <= caps[i]);
                    }
                    prop_assert!((v[i] - prev[i]).abs() <= step * (1.0 + 1e-12), "period {}: {:?} after {:?}", k, v, prev);
                }
                prop_assert!(s.command.is_finite());
                prop_assert!(!(stopped && s.mode != Mode::SafeStop));
                stopped |= s.mode == Mode::SafeStop;
                prev = v;
            }
        }

        /// Anti-windup through the supervisor, any readings and slew rate: whenever an NPSMC
        /// ran, its LESO's next input (its state's command) is the ΔP the supervisor sent, and
        /// a PID's integral never leaves its clamp (the output range, widened to 0).
        #[test]
        fn the_controller_always_holds_the_applied_command(
            ys in prop::collection::vec(measurement(), 1..200),
            // From P0 / soft_start_time = 1.5e5 Pa/s: a slower slew is refused (sup() would panic).
            slew in 1.5e5f64..1e9,
            r in -0.5f64..0.5,
        ) {
            use crate::control::npsmc::NpsmcParams;
            use crate::control::observer::LesoParams;
            use crate::control::pid::PidParams;
            let cfg = SafetyConfig { pressure_slew_rate: slew, ..config() };
            let p = sup(&cfg);
            let limits = OutputLimits::symmetric(3e5).unwrap();
            let npsmc = NpsmcParams::new(900.0, 60.0, 20.0, 20.0, LesoParams::new(300.0, 30.0, T).unwrap(), limits).unwrap();
            let pid = PidParams::new(1e5, 1e6, 1e3, 2e-3, T, limits).unwrap();
            let (mut sn, mut sp) = (p.initial_state([3e5, 3e5]), p.initial_state([3e5, 3e5]));
            let (mut cn, mut cp) = (Controller::initial_state(&npsmc, 0.0), Controller::initial_state(&pid, 0.0));
            for (k, y) in ys.iter().enumerate() {
                let t = k as f64 * T;
                p.step(&mut sn, &npsmc, &mut cn, &Reference::hold(r), *y, t, false);
                if sn.mode == Mode::Running {
                    prop_assert_eq!(cn.command, sn.command);
                }
                p.step(&mut sp, &pid, &mut cp, &Reference::hold(r), *y, t, false);
                prop_assert!(cp.integral.abs() <= 3e5);
            }
        }
    }

    /// The encoder's range is closed: with a range of ±0.5 rad (inside the ±0.98 rad stop
    /// band; jump and speed limits out of the way) readings of exactly -0.5 and 0.5 rad run
    /// on, and a nanoradian beyond either end is out of range (held).
    #[test]
    fn the_encoder_range_is_closed_at_both_ends() {
        let p = sup(&SafetyConfig { encoder_range: (-0.5, 0.5), jump_limit: 6.0, velocity_limit: 1e4, ..config() });
        let (mut s, mut cs) = running(&p);
        let c = probe(0.0, 3e5);
        let cases = [(-0.5, Mode::Running), (-0.5 - 1e-9, Mode::Holding), (0.5, Mode::Running), (0.5 + 1e-9, Mode::Holding), (0.0, Mode::Running)];
        for (k, (y, mode)) in cases.into_iter().enumerate() {
            p.step(&mut s, &c, &mut cs, &Reference::hold(0.0), y, (k + 1) as f64 * T, false);
            assert_eq!(s.mode, mode, "reading {y}");
            if mode == Mode::Holding {
                assert_eq!(last(&s).2, Reason::OutOfRange);
            }
        }
    }

    /// A jump is implausible only beyond `jump_limit` per period since the last good
    /// reading: with 0.25 rad (speed limit out of the way) a step of exactly 0.25 rad runs on,
    /// 0.25 rad and a nanoradian is held, and after that one bad period exactly 0.5 rad from
    /// the last good reading recovers.
    #[test]
    fn a_jump_of_exactly_the_limit_is_plausible() {
        let p = sup(&SafetyConfig { jump_limit: 0.25, velocity_limit: 1e4, ..config() });
        let (mut s, mut cs) = running(&p);
        let c = probe(0.0, 3e5);
        let cases = [(0.25, Mode::Running), (0.5 + 1e-9, Mode::Holding), (0.75, Mode::Running)];
        for (k, (y, mode)) in cases.into_iter().enumerate() {
            p.step(&mut s, &c, &mut cs, &Reference::hold(0.0), y, (k + 1) as f64 * T, false);
            assert_eq!(s.mode, mode, "reading {y}");
        }
        assert_eq!(last(&s), (Mode::Holding, Mode::Running, Reason::Recovered));
        assert_eq!(s.transitions, 3);
    }

    /// The accessors give back what the supervisor was made from.
    #[test]
    fn accessors_return_the_settings() {
        let cfg = SafetyConfig { velocity_limit: 7.5, hold_periods: 3, ..config() };
        let p = SupervisorParams::pma(&cfg, &pair(), (-0.8, 0.9), T).unwrap();
        assert_eq!((p.config(), p.angle_limits(), p.is_pma()), (&cfg, (-0.8, 0.9), true));
        let m = SupervisorParams::motor(&cfg, &motor(), (-2.5, 3.0), T).unwrap();
        assert_eq!((m.angle_limits(), m.is_pma()), ((-2.5, 3.0), false));
    }

    /// While starting and stopped the command field is the pair's ΔP, (left - right) / 2: from
    /// (4, 2) bar it is 1 bar; the soft start moves both 150 Pa per period towards P0 (ΔP
    /// 99 850 Pa), the vent takes 100 Pa off the higher side only (ΔP 99 950 Pa).
    #[test]
    fn the_command_is_half_the_pressure_difference_while_starting_and_stopped() {
        let p = sup(&config());
        let c = probe(0.0, 3e5);
        let mut cs = c.initial_state(0.0);
        let mut s = p.initial_state([4e5, 2e5]);
        assert_eq!(s.command, 1e5);
        p.step(&mut s, &c, &mut cs, &Reference::hold(0.0), 0.0, 0.0, false);
        assert_eq!((s.mode, s.output, s.command), (Mode::Starting, [399_850.0, 200_150.0], 99_850.0));
        let mut s = p.initial_state([4e5, 2e5]);
        s.mode = Mode::SafeStop;
        p.step(&mut s, &c, &mut cs, &Reference::hold(0.0), 0.0, 0.0, false);
        assert_eq!((s.output, s.command), ([399_900.0, 2e5], 99_950.0));
    }

    /// The stop band is open: with the speed and jump limits out of the way, a reading of
    /// exactly `lo + margin` or `hi - margin` (±0.98 rad) runs on; a nanoradian further stops.
    #[test]
    fn the_stop_band_ends_just_past_the_margin() {
        let p = sup(&SafetyConfig { jump_limit: 6.0, velocity_limit: 1e4, ..config() });
        let c = probe(0.0, 3e5);
        for edge in [-1.0 + 0.02, 1.0 - 0.02] {
            let (mut s, mut cs) = running(&p);
            p.step(&mut s, &c, &mut cs, &Reference::hold(0.0), edge, T, false);
            assert_eq!(s.mode, Mode::Running, "{edge}");
            p.step(&mut s, &c, &mut cs, &Reference::hold(0.0), edge + edge.signum() * 1e-9, 2.0 * T, false);
            assert_eq!(last(&s), (Mode::Running, Mode::SafeStop, Reason::AngleLimit), "{edge}");
        }
    }

    /// The speed limit is reached, not passed, by a change of exactly `velocity_limit · T`
    /// per period since the last good reading. At T = 2⁻¹⁰ s and 8 rad/s that is 2⁻⁷ rad
    /// (exact in binary): one step of 2⁻⁷ runs on, after one bad period 2 · 2⁻⁷ recovers, and
    /// 2⁻⁷ and a nanoradian in one period stops.
    #[test]
    fn a_change_of_exactly_the_speed_limit_runs_on() {
        let t = 1.0 / 1024.0;
        let p = SupervisorParams::pma(&SafetyConfig { velocity_limit: 8.0, ..config() }, &pair(), (-1.0, 1.0), t).unwrap();
        let (mut s, mut cs) = running(&p);
        let c = probe(0.0, 3e5);
        let r = Reference::hold(0.0);
        let d = 1.0 / 128.0;
        p.step(&mut s, &c, &mut cs, &r, d, t, false);
        assert_eq!(s.mode, Mode::Running);
        p.step(&mut s, &c, &mut cs, &r, f64::NAN, 2.0 * t, false);
        p.step(&mut s, &c, &mut cs, &r, 3.0 * d, 3.0 * t, false);
        assert_eq!(last(&s), (Mode::Holding, Mode::Running, Reason::Recovered));
        p.step(&mut s, &c, &mut cs, &r, 4.0 * d + 1e-9, 4.0 * t, false);
        assert_eq!(last(&s), (Mode::Running, Mode::SafeStop, Reason::VelocityLimit));
    }

    /// The frozen count needs every reading unchanged: 199 unchanged readings while the
    /// reference moves, then one that changed, runs on (the count starts again); and it is
    /// judged only while running: the 200th unchanged reading after a NaN (held) recovers,
    /// the 201st stops.
    #[test]
    fn a_frozen_encoder_is_judged_on_unchanged_readings_while_running() {
        let p = sup(&config());
        let c = probe(0.0, 3e5);
        let moving = Reference { position: 0.0, velocity: 0.05, acceleration: 0.0 };
        let (mut s, mut cs) = running(&p);
        run(&p, &mut s, &c, &mut cs, &moving, 199, T, |_| 0.0);
        p.step(&mut s, &c, &mut cs, &moving, 0.001, 200.0 * T, false);
        run(&p, &mut s, &c, &mut cs, &moving, 150, 201.0 * T, |_| 0.001);
        assert_eq!(s.mode, Mode::Running);
        let (mut s, mut cs) = running(&p);
        run(&p, &mut s, &c, &mut cs, &moving, 199, T, |_| 0.0);
        p.step(&mut s, &c, &mut cs, &moving, f64::NAN, 200.0 * T, false);
        p.step(&mut s, &c, &mut cs, &moving, 0.0, 201.0 * T, false);
        assert_eq!(last(&s), (Mode::Holding, Mode::Running, Reason::Recovered));
        p.step(&mut s, &c, &mut cs, &moving, 0.0, 202.0 * T, false);
        assert_eq!(last(&s), (Mode::Running, Mode::SafeStop, Reason::Frozen));
    }

    /// Only unchanged readings count towards a frozen encoder: 300 readings that move with
    /// the reference (0.05 rad/s, 50 µrad per period) and then one unchanged run on.
    #[test]
    fn moving_readings_do_not_count_as_frozen() {
        let p = sup(&config());
        let c = probe(0.0, 3e5);
        let moving = Reference { position: 0.0, velocity: 0.05, acceleration: 0.0 };
        let (mut s, mut cs) = running(&p);
        run(&p, &mut s, &c, &mut cs, &moving, 300, T, |k| 5e-5 * (k + 1) as f64);
        p.step(&mut s, &c, &mut cs, &moving, 5e-5 * 300.0, 301.0 * T, false);
        assert_eq!((s.mode, s.transitions), (Mode::Running, 1));
    }

    /// Already at P0 the controller takes over in the first period with the state it was
    /// given: it is restarted only after a soft start that took periods.
    #[test]
    fn a_soft_start_of_no_period_keeps_the_controller_state() {
        let p = sup(&config());
        let c = probe(1e5, 3e5);
        let mut cs = c.initial_state(0.25);
        let mut s = p.initial_state([3e5, 3e5]);
        p.step(&mut s, &c, &mut cs, &Reference::hold(0.0), 0.0, 0.0, false);
        assert_eq!((s.mode, cs), (Mode::Running, ProbeState { steps: 1, start: 0.25 }));
    }

    /// The contact reaction through the supervisor, by hand: a probe (gain 1e6 Pa/rad) held
    /// at 0 against a reference of 0.3 rad wants ΔP = 3e5 from the first period. The
    /// reaction (persistence 0.1 s: 100 periods) trips in the 100th running period: the probe
    /// is restarted (its step count starts again at 1) and sees a hold at the reading, so it
    /// wants 0, and the command stays 3e5 (the offset), falling by 3e5 / 200 = 1500 Pa a
    /// period over the release time of 0.2 s while the seen reference moves on (the probe
    /// wants 1e6 · 5e-4 k). Without the reaction the command stays at 3e5.
    #[test]
    fn a_held_joint_yields_through_the_supervisor_without_a_jump() {
        let base = sup(&config());
        let p = base.with_contact_reaction(&ContactConfig::default()).unwrap();
        assert_eq!(p.contact_reaction().unwrap().periods(), 100);
        assert!(base.contact_reaction().is_none());
        let c = probe(1e6, 3e5);
        let (mut s, mut cs) = running(&p);
        let r = Reference::hold(0.3);
        run(&p, &mut s, &c, &mut cs, &r, 99, T, |_| 0.0);
        assert_eq!((s.command, s.contact.count, cs.steps), (3e5, 99, 100));
        p.step(&mut s, &c, &mut cs, &r, 0.0, 100.0 * T, false);
        assert_eq!((s.command, s.contact.trips, s.contact.yielding, cs.steps), (3e5, 1, true, 1));
        assert_eq!(s.contact.offset, 3e5);
        let mut last = s.command;
        for k in 1..=10 {
            p.step(&mut s, &c, &mut cs, &r, 0.0, (100 + k) as f64 * T, false);
            let expected = 3e5 - 1500.0 * k as f64 + 1e6 * 5e-4 * k as f64;
            assert!((s.command - expected).abs() < 1e-6, "period {k}: {}", s.command);
            assert!((s.command - last).abs() <= 1500.0);
            last = s.command;
        }
        assert_eq!(s.mode, Mode::Running);
        let (mut s, mut cs) = running(&base);
        run(&base, &mut s, &c, &mut cs, &r, 300, T, |_| 0.0);
        assert_eq!((s.command, s.contact), (3e5, ContactState::default()));
    }

    /// Nor does a period held back by a bad reading at P0 count as a ramp: after a NaN the
    /// controller takes over with the state it was given.
    #[test]
    fn a_bad_reading_at_p0_is_no_ramp_period() {
        let p = sup(&config());
        let c = probe(1e5, 3e5);
        let mut cs = c.initial_state(0.25);
        let mut s = p.initial_state([3e5, 3e5]);
        p.step(&mut s, &c, &mut cs, &Reference::hold(0.0), f64::NAN, 0.0, false);
        assert_eq!((s.mode, cs.steps), (Mode::Starting, 0));
        p.step(&mut s, &c, &mut cs, &Reference::hold(0.0), 0.1, T, false);
        assert_eq!((s.mode, cs), (Mode::Running, ProbeState { steps: 1, start: 0.25 }));
    }

    /// A controller returning `bias + gain · (reference - measurement)`; it counts its steps
    /// and keeps the last reference it saw.
    #[derive(Debug, Clone, Copy)]
    struct Observed {
        gain: f64,
        bias: f64,
        limits: OutputLimits,
    }

    #[derive(Debug, Clone, Copy, PartialEq)]
    struct ObservedState {
        steps: u32,
        seen: f64,
    }

    impl Controller for Observed {
        type State = ObservedState;
        fn initial_state(&self, _: f64) -> ObservedState {
            ObservedState { steps: 0, seen: f64::NAN }
        }
        fn step(&self, s: &mut ObservedState, r: &Reference, y: f64) -> f64 {
            s.steps += 1;
            s.seen = r.position;
            self.limits.saturate(self.bias + self.gain * (r.position - y))
        }
        fn terms(&self, _: &ObservedState) -> Terms {
            Terms::default()
        }
        fn limits(&self) -> &OutputLimits {
            &self.limits
        }
    }

    /// b = 0.005 rad/s² per Pa, U = 3e5 Pa (b U = 1500 rad/s²), threshold 0.02: the limit is
    /// 30 rad/s²; persistence 30 ms, 30 periods; baseline τ = 1 s; the supervisor's observer
    /// at ω_o = 50 rad/s (settled after 200 periods), no valves.
    fn monitor() -> ConsistencyConfig {
        ConsistencyConfig { input_gain: 0.005, threshold: 0.02, persistence: 0.03, time_constant: 1.0, bandwidth: 50.0, input_lag: 0.0, input_delay: 0.0, stiffness: 0.0, damping: 0.0 }
    }

    /// The monitored supervisor on a joint that is its model: `θ'' = b u + F`, at rest at
    /// 0.5 rad, gravity F = -60 rad/s² balanced by the controller's constant 1.2e4 Pa
    /// (b u = 60). From period 300 the muscle gives `share` of what it is sent (0: a burst
    /// muscle); `n` periods in all, `each` sees every period's state. Returns the supervisor
    /// and its state.
    fn with_a_fault(share: f64, n: usize, mut each: impl FnMut(usize, &SupervisorState)) -> (SupervisorParams, SupervisorState) {
        let p = sup(&config()).with_consistency_monitor(&monitor()).unwrap();
        let c = Observed { gain: 0.0, bias: 1.2e4, limits: OutputLimits::symmetric(3e5).unwrap() };
        let mut s = p.initial_state([3e5, 3e5]);
        let mut cs = c.initial_state(0.5);
        let (mut angle, mut speed) = (0.5, 0.0);
        for k in 0..n {
            p.step(&mut s, &c, &mut cs, &Reference::hold(0.5), angle, k as f64 * T, false);
            let a = -60.0 + 0.005 * s.command * if k >= 300 { share } else { 1.0 };
            angle += T * speed + 0.5 * T * T * a;
            speed += T * a;
            each(k, &s);
        }
        (p, s)
    }

    /// A burst muscle, whatever the controller (this one has no observer of its own): the
    /// residual steps to -60 rad/s², twice the limit. The supervisor's observer passes half
    /// of a step 2.674 / (ω_o T) = 53.5 periods after it (`consistency.rs`, by hand); the first
    /// reading that shows it is period 301, a period after the step, so the residual passes
    /// the limit at 301 + 52.5 and the check's 30th period beyond it is 301 + 81.5: the
    /// supervisor enters SafeStop (reason consistency) the period after, at 301 + 82.5 (± 1
    /// for the discrete pole), the monitor's count then exactly the persistence; a reset
    /// forgets it.
    #[test]
    fn an_inconsistent_joint_stops_after_the_observer_and_the_persistence() {
        let mut stopped = None;
        let (p, mut s) = with_a_fault(0.0, 500, |k, s| {
            if s.mode == Mode::SafeStop && stopped.is_none() {
                stopped = Some(k);
            }
        });
        let k = stopped.expect("stopped");
        assert!((301 + 82..=301 + 83).contains(&k), "stopped at {k}");
        assert_eq!(s.consistency.outside, 30);
        let t = s.last_transition.unwrap();
        assert_eq!((t.from, t.to, t.reason, t.time), (Mode::Running, Mode::SafeStop, Reason::Consistency, k as f64 * T));
        assert_eq!(Reason::Consistency.name(), "consistency");
        assert_eq!(Reason::Consistency.code(), 13);
        p.reset(&mut s, 0.6);
        assert_eq!(s.consistency, ConsistencyState::default());
    }

    /// A muscle that gives 60 % of what it is sent leaves a residual of 24 rad/s², 0.8 of
    /// the 30 limit: in the 150 periods after it (the joint 0.27 rad further, still inside its
    /// limits) never stopped, and the monitor's record says how near it came: below 0.8 (the
    /// observer's step response does not overshoot) and above 0.8 (0.99 - 0.09) = 0.72 (at
    /// x = 7.5 the response is at 1 - e^{-7.5}(1 + 7.5 + 28.1) = 0.98, and the baseline with
    /// τ = 1 s has followed by less than 0.15 s / 1 s of the step). The healthy joint's record
    /// is what the observer had left to settle: 0.28 % of |F| = 60 over the limit, 0.006.
    #[test]
    fn a_fault_below_the_limit_or_a_healthy_joint_runs_on() {
        let (_, s) = with_a_fault(0.6, 450, |_, s| assert_eq!(s.mode, Mode::Running));
        assert!(s.consistency.peak > 0.72 && s.consistency.peak < 0.8, "{}", s.consistency.peak);
        let (_, s) = with_a_fault(1.0, 2000, |_, s| assert_eq!(s.mode, Mode::Running));
        assert!(s.consistency.peak < 0.006, "{}", s.consistency.peak);
    }

    /// A controlled stop of 10 ms after an inconsistency: for 10 periods the controller runs
    /// on the stop's angle (0.1 rad: the probe's command `1e5 · (0.1 - y)` reaches the pair,
    /// here with y = 0.05: ΔP = 5e3 Pa), never on the true reference (0.3 rad); then the vent
    /// (a ΔP of 5e3 Pa leaves at 100 Pa a period), the controller no longer stepped.
    #[test]
    fn a_controlled_stop_holds_the_angle_with_the_loop_then_vents() {
        let p = sup(&config()).with_consistency_monitor(&monitor()).unwrap().with_controlled_stop(0.01).unwrap();
        assert_eq!(p.controlled_stop_periods(), 10);
        let c = Observed { gain: 1e5, bias: 0.0, limits: OutputLimits::symmetric(3e5).unwrap() };
        let mut s = p.initial_state([3e5, 3e5]);
        let mut cs = c.initial_state(0.0);
        let r = Reference::hold(0.3);
        // At rest at 0.1 rad on its reference for 300 periods (the observer settled), then
        // held there against the command 2e4 Pa for the reference 0.3 (b u = 100 rad/s² that
        // does not move it: more than three times the limit): stopped within the observer's
        // and the persistence's 120 periods.
        let mut k = 0;
        while s.mode != Mode::SafeStop && k < 1000 {
            let r = if k < 300 { Reference::hold(0.1) } else { r };
            p.step(&mut s, &c, &mut cs, &r, 0.1, k as f64 * T, false);
            k += 1;
        }
        assert!(k > 300 + 30 && k < 300 + 120, "stopped at {k}");
        assert_eq!((s.mode, s.last_transition.unwrap().reason), (Mode::SafeStop, Reason::Consistency));
        assert_eq!((s.stop_angle, cs.seen, s.command), (0.1, 0.1, 0.0));
        let steps = cs.steps;
        for j in k..k + 9 {
            p.step(&mut s, &c, &mut cs, &r, 0.05, j as f64 * T, false);
            assert_eq!((cs.seen, s.output), (0.1, [3.05e5, 2.95e5]), "period {j}");
        }
        assert_eq!(cs.steps, steps + 9);
        p.step(&mut s, &c, &mut cs, &r, 0.05, (k + 9) as f64 * T, false);
        assert_eq!((cs.steps, s.output), (steps + 9, [3.049e5, 2.95e5]));
        assert_eq!(s.mode, Mode::SafeStop);
    }

    /// A bad reading during the controlled stop ends it at once (the vent starts in that
    /// period), and a stop the loop cannot be trusted for (the watchdog, the encoder) has no
    /// controlled stop.
    #[test]
    fn a_controlled_stop_needs_a_trustworthy_loop() {
        let p = sup(&config()).with_consistency_monitor(&monitor()).unwrap().with_controlled_stop(0.05).unwrap();
        let c = Observed { gain: 1e5, bias: 0.0, limits: OutputLimits::symmetric(3e5).unwrap() };
        let r = Reference::hold(0.3);
        // Commanded at 0.1 rad: controlled (ΔP = 1e5 · (0.1 - 0.05)), then a NaN: vent.
        let mut s = p.initial_state([3e5, 3e5]);
        let mut cs = c.initial_state(0.0);
        p.step(&mut s, &c, &mut cs, &r, 0.1, 0.0, false);
        p.request_stop(&mut s);
        p.step(&mut s, &c, &mut cs, &r, 0.1, T, false);
        assert_eq!((s.mode, s.stopping), (Mode::SafeStop, 49));
        p.step(&mut s, &c, &mut cs, &r, 0.05, 2.0 * T, false);
        assert_eq!(s.output, [3.05e5, 2.95e5]);
        p.step(&mut s, &c, &mut cs, &r, f64::NAN, 3.0 * T, false);
        assert_eq!((s.stopping, s.output), (0, [3.049e5, 2.95e5]));
        // A late period: the vent at once, the controller not stepped.
        let mut s = p.initial_state([3e5, 3e5]);
        let mut cs = c.initial_state(0.0);
        p.step(&mut s, &c, &mut cs, &r, 0.25, 0.0, false);
        p.step(&mut s, &c, &mut cs, &r, 0.25, 0.1, false);
        assert_eq!((s.mode, s.last_transition.unwrap().reason, s.stopping, cs.steps), (Mode::SafeStop, Reason::Watchdog, 0, 1));
        assert_eq!(s.output, [3.049e5, 2.95e5]);
        // Settings: a negative or over-long duration is refused with its name.
        assert_eq!(sup(&config()).with_controlled_stop(-1.0).unwrap_err().name, "controlled_stop_time");
        assert_eq!(sup(&config()).with_controlled_stop(3601.0).unwrap_err().name, "controlled_stop_time");
        assert_eq!(sup(&config()).with_consistency_monitor(&ConsistencyConfig { threshold: 0.0, ..monitor() }).unwrap_err().name, "consistency_threshold");
    }

    proptest! {
        /// Any readings with an NPSMC, the supervisor's own observer on them with a monitor
        /// tight enough to trip (ω_o up to the aliasing limit) and any controlled stop: every command stays finite, within the
        /// pair's range and slew-limited, and SafeStop once entered stays.
        #[test]
        fn with_the_monitor_and_a_controlled_stop_commands_stay_bounded(
            ys in prop::collection::vec(measurement(), 1..300),
            stop in 0.0f64..0.2,
            threshold in 1e-3f64..1.0,
            vent in any::<bool>(),
            bandwidth in 1.0f64..1999.0,
        ) {
            use crate::control::npsmc::NpsmcParams;
            use crate::control::observer::LesoParams;
            let cfg = SafetyConfig { pressure_slew_rate: 1e8, action: if vent { SafeAction::Vent } else { SafeAction::Hold }, ..config() };
            let m = ConsistencyConfig { threshold, persistence: 3.0 * T, bandwidth, input_lag: 0.03, input_delay: 0.002, ..monitor() };
            let p = sup(&cfg).with_consistency_monitor(&m).unwrap().with_controlled_stop(stop).unwrap();
            let limits = OutputLimits::symmetric(3e5).unwrap();
            let npsmc = NpsmcParams::new(900.0, 60.0, 20.0, 20.0, LesoParams::new(300.0, 30.0, T).unwrap(), limits).unwrap();
            let mut s = p.initial_state([3e5, 3e5]);
            let mut cs = Controller::initial_state(&npsmc, 0.0);
            let mut prev = s.output;
            let mut stopped = false;
            for (k, y) in ys.iter().enumerate() {
                let out = p.step(&mut s, &npsmc, &mut cs, &Reference::hold(0.3), *y, k as f64 * T, false);
                let ActuatorCommand::Pressures(v) = out else { panic!("a pair") };
                for i in 0..2 {
                    prop_assert!(v[i].is_finite() && v[i] >= 0.0 && v[i] <= 6e5);
                    prop_assert!((v[i] - prev[i]).abs() <= 1e8 * T * (1.0 + 1e-12), "period {}: {:?} after {:?}", k, v, prev);
                }
                prop_assert!(!(stopped && s.mode != Mode::SafeStop));
                stopped |= s.mode == Mode::SafeStop;
                prev = v;
            }
        }
    }
}
