//! The safety supervisor of a muscle pair ([`pneumarm_core::safety::supervisor`]): between a
//! controller and the pair's two valves, it checks every measurement and the period's
//! timing, soft-starts the pressures to P0, slew-limits the controller's ΔP and runs the safe
//! action (hold or vent) in SafeStop. Modes `starting -> running -> holding -> safe_stop`,
//! each change with its reason and time.
//!
//! Unlike a bare controller step, a NaN, infinite or implausible *measurement* is not an
//! error here: judging it is the supervisor's job (it holds, then stops), so it is passed
//! on and the call returns [`PA_OK`](crate::PA_OK). The *reference* is the caller's own
//! and is checked as in `pa_controller_step`.
//!
//! A motor joint has its own supervisor ([`pa_supervisor_init_motor`],
//! [`pa_supervisor_step_motor`]): the armature voltage within `±voltage_limit`, slew-limited,
//! ramped to 0 V in SafeStop (the shorted armature brakes the joint); no soft start. Stepping
//! a pair's supervisor as a motor's, or the other way round, is `PA_ERR_NOT_INITIALISED`.

use crate::controller::{ControllerSlot, PaController, PA_INPUT_BOUND};
use crate::ffi::{self, finite_input, input, put, read_arg, Fail, Slot};
use crate::joint::{JointSlot, PaJoint};
use crate::PaStatus;
use core::ffi::{c_char, c_int};
use core::mem::{align_of, size_of};
use pneumarm_core::control::controller::Reference;
use pneumarm_core::control::joint_controller::JointControllerState;
use pneumarm_core::safety::supervisor::{
    Mode, Reason, SafeAction, SafetyConfig, SupervisorParams, SupervisorState,
};

/// Size of [`PaSupervisor`] in 64-bit words. Part of the ABI.
pub const PA_SUPERVISOR_WORDS: usize = 160;

/// [`PaSafetyConfig::action`]: block both muscles at their pressures.
pub const PA_SAFE_ACTION_HOLD: u32 = 0;
/// [`PaSafetyConfig::action`]: equalise the pair down to `safe_pressure` at `vent_rate`.
pub const PA_SAFE_ACTION_VENT: u32 = 1;

/// Mode: soft start, the pressures ramp to P0 and the controller waits.
pub const PA_MODE_STARTING: u32 = 0;
/// Mode: the controller commands the valves, limited.
pub const PA_MODE_RUNNING: u32 = 1;
/// Mode: an implausible measurement, the last command holds.
pub const PA_MODE_HOLDING: u32 = 2;
/// Mode: the safe action runs until a reset.
pub const PA_MODE_SAFE_STOP: u32 = 3;

/// Reason: the soft start reached P0.
pub const PA_REASON_RAMP_DONE: u32 = 0;
/// Reason: a plausible measurement again.
pub const PA_REASON_RECOVERED: u32 = 1;
/// Reason: a deliberate reset.
pub const PA_REASON_RESET: u32 = 2;
/// Reason: a stop was asked for.
pub const PA_REASON_COMMANDED: u32 = 3;
/// Reason: another joint of the arm stopped.
pub const PA_REASON_ARM_STOP: u32 = 4;
/// Reason: the measurement was NaN or infinite.
pub const PA_REASON_NON_FINITE: u32 = 5;
/// Reason: the measurement was outside the encoder's range.
pub const PA_REASON_OUT_OF_RANGE: u32 = 6;
/// Reason: the measurement jumped further in one period than `jump_limit`.
pub const PA_REASON_JUMP: u32 = 7;
/// Reason: the measurement stayed the same for `frozen_periods` while the reference moved.
pub const PA_REASON_FROZEN: u32 = 8;
/// Reason: the measured angle came within `angle_margin` of the joint's limits.
pub const PA_REASON_ANGLE_LIMIT: u32 = 9;
/// Reason: the measured velocity passed `velocity_limit`.
pub const PA_REASON_VELOCITY_LIMIT: u32 = 10;
/// Reason: the control period ran late (or the time did not advance).
pub const PA_REASON_WATCHDOG: u32 = 11;
/// Reason: a pressure gauge stayed outside its band around the valve model's prediction (the
/// arm loop's pressure check; a C caller's supervisor has no gauges and never reports it).
pub const PA_REASON_PRESSURE: u32 = 12;
/// Reason: the joint did not do what the applied command should make it do (the model-
/// consistency monitor on the supervisor's own observer of the disturbance; not enabled through the C
/// API's settings, so a C caller's supervisor never reports it).
pub const PA_REASON_CONSISTENCY: u32 = 13;

const _: () = {
    assert!(Mode::Starting as u32 == PA_MODE_STARTING && Mode::Running as u32 == PA_MODE_RUNNING);
    assert!(Mode::Holding as u32 == PA_MODE_HOLDING && Mode::SafeStop as u32 == PA_MODE_SAFE_STOP);
    assert!(Reason::RampDone as u32 == PA_REASON_RAMP_DONE && Reason::Recovered as u32 == PA_REASON_RECOVERED);
    assert!(Reason::Reset as u32 == PA_REASON_RESET && Reason::Commanded as u32 == PA_REASON_COMMANDED);
    assert!(Reason::ArmStop as u32 == PA_REASON_ARM_STOP && Reason::NonFinite as u32 == PA_REASON_NON_FINITE);
    assert!(Reason::OutOfRange as u32 == PA_REASON_OUT_OF_RANGE && Reason::Jump as u32 == PA_REASON_JUMP);
    assert!(Reason::Frozen as u32 == PA_REASON_FROZEN && Reason::AngleLimit as u32 == PA_REASON_ANGLE_LIMIT);
    assert!(Reason::VelocityLimit as u32 == PA_REASON_VELOCITY_LIMIT && Reason::Watchdog as u32 == PA_REASON_WATCHDOG);
    assert!(Reason::Pressure as u32 == PA_REASON_PRESSURE && Reason::Consistency as u32 == PA_REASON_CONSISTENCY);
};

/// Storage for one joint's supervisor, owned by the caller; contents private, filled by
/// [`pa_supervisor_init_pma`]. It holds no pointers.
#[repr(C)]
pub struct PaSupervisor {
    opaque: [u64; PA_SUPERVISOR_WORDS],
}

/// The safety settings (the description's `[safety]` table) in SI units;
/// [`pa_safety_config_default`] gives the shipped defaults at T = 1 ms.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct PaSafetyConfig {
    /// Largest measured joint speed, rad/s, in (0, 1e4].
    pub velocity_limit: f64,
    /// How far inside the angle limits a reading stops the joint, rad, in [0, half the range).
    pub angle_margin: f64,
    /// Fastest change of a muscle pressure command, Pa/s, in (0, 1e10].
    pub pressure_slew_rate: f64,
    /// Fastest change of a motor voltage command, V/s, in (0, 1e7].
    pub voltage_slew_rate: f64,
    /// Longest time between two steps, s, in (period, 10].
    pub watchdog_timeout: f64,
    /// `PA_SAFE_ACTION_HOLD` or `PA_SAFE_ACTION_VENT`.
    pub action: u32,
    /// Rate at which vent lowers a pressure, Pa/s, in (0, pressure_slew_rate].
    pub vent_rate: f64,
    /// Pressure vent lowers a pair to, Pa, in [0, P0].
    pub safe_pressure: f64,
    /// Time to ramp a pair from 0 to P0, s, in [P0 / pressure_slew_rate, 3600].
    pub soft_start_time: f64,
    /// Largest plausible change of the measurement in one period, rad, in (0, 2π].
    pub jump_limit: f64,
    /// Unchanged measurements while the reference moves that mean a frozen encoder, in [1, 1e6].
    pub frozen_periods: u32,
    /// Reference speed above which the joint counts as commanded to move, rad/s, in (0, 1e4].
    pub frozen_velocity: f64,
    /// Consecutive implausible measurements ridden through before a stop, in [0, 1e6].
    pub hold_periods: u32,
    /// Lowest angle the encoder can read, rad, finite.
    pub encoder_min: f64,
    /// Highest angle the encoder can read, rad, finite, > `encoder_min`.
    pub encoder_max: f64,
}

/// A supervisor's mode, outputs and last transition, from [`pa_supervisor_status`].
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct PaSupervisorStatus {
    /// `PA_MODE_*`.
    pub mode: u32,
    /// Pressure last sent to the left muscle (contracts with positive θ), Pa (0: a motor).
    pub pressure_left: f64,
    /// Pressure last sent to the right muscle, Pa.
    pub pressure_right: f64,
    /// The command as ΔP, Pa (a motor: the voltage, V).
    pub command: f64,
    /// Transitions so far (wraps at 2³²).
    pub transitions: u32,
    /// Whether the `last_*` fields hold a transition (0: none yet).
    pub has_transition: u32,
    /// Mode before the last transition, `PA_MODE_*`.
    pub last_from: u32,
    /// Mode after it, `PA_MODE_*`.
    pub last_to: u32,
    /// Its reason, `PA_REASON_*`.
    pub last_reason: u32,
    /// The time of the step or reset that made it, s.
    pub last_time: f64,
    /// `PA_ACTUATOR_PAIR` or `PA_ACTUATOR_MOTOR`. For a motor, `command` is the armature
    /// voltage last sent (V) and both pressures are 0.
    pub actuator: u32,
}

/// [`PaSupervisorStatus::actuator`]: a muscle pair's supervisor.
pub const PA_ACTUATOR_PAIR: u32 = 0;
/// [`PaSupervisorStatus::actuator`]: a motor's supervisor.
pub const PA_ACTUATOR_MOTOR: u32 = 1;

#[repr(C)]
#[derive(Clone, Copy)]
struct SupervisorSlot {
    magic: u64,
    params: SupervisorParams,
    state: SupervisorState,
}

impl Slot for SupervisorSlot {
    const MAGIC: u64 = 0x5041_5355_5056_0004; // "PASUPV" and layout 4 (the monitor's own observer)
    const WHAT: &'static str = "supervisor";
    const INIT: &'static str = "pa_supervisor_init_pma or pa_supervisor_init_motor";
}

const _: () = assert!(size_of::<SupervisorSlot>() <= size_of::<PaSupervisor>());
const _: () = assert!(align_of::<SupervisorSlot>() <= align_of::<PaSupervisor>());

fn config_of(c: &PaSafetyConfig) -> Result<SafetyConfig, Fail> {
    let action = match c.action {
        PA_SAFE_ACTION_HOLD => SafeAction::Hold,
        PA_SAFE_ACTION_VENT => SafeAction::Vent,
        other => {
            return Err(Fail::Param(pneumarm_core::ParamError {
                name: "action",
                value: other as f64,
                min: 0.0,
                max: 1.0,
                min_open: false,
                max_open: false,
            }))
        }
    };
    Ok(SafetyConfig {
        velocity_limit: c.velocity_limit,
        angle_margin: c.angle_margin,
        pressure_slew_rate: c.pressure_slew_rate,
        voltage_slew_rate: c.voltage_slew_rate,
        watchdog_timeout: c.watchdog_timeout,
        action,
        vent_rate: c.vent_rate,
        safe_pressure: c.safe_pressure,
        soft_start_time: c.soft_start_time,
        jump_limit: c.jump_limit,
        frozen_periods: c.frozen_periods,
        frozen_velocity: c.frozen_velocity,
        hold_periods: c.hold_periods,
        encoder_range: (c.encoder_min, c.encoder_max),
    })
}

/// The shipped safety settings at T = 1 ms (the core's `SafetyConfig::default`, the values
/// of `defaults.toml`'s `[safety]` table), into `*config`.
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_safety_config_default(config: *mut PaSafetyConfig, msg: *mut c_char, msg_len: usize) -> PaStatus {
    ffi::run("pa_safety_config_default", msg, msg_len, || {
        let out = ffi::non_null(config, "config")?;
        let c = SafetyConfig::default();
        put(
            out,
            PaSafetyConfig {
                velocity_limit: c.velocity_limit,
                angle_margin: c.angle_margin,
                pressure_slew_rate: c.pressure_slew_rate,
                voltage_slew_rate: c.voltage_slew_rate,
                watchdog_timeout: c.watchdog_timeout,
                action: match c.action {
                    SafeAction::Hold => PA_SAFE_ACTION_HOLD,
                    SafeAction::Vent => PA_SAFE_ACTION_VENT,
                },
                vent_rate: c.vent_rate,
                safe_pressure: c.safe_pressure,
                soft_start_time: c.soft_start_time,
                jump_limit: c.jump_limit,
                frozen_periods: c.frozen_periods,
                frozen_velocity: c.frozen_velocity,
                hold_periods: c.hold_periods,
                encoder_min: c.encoder_range.0,
                encoder_max: c.encoder_range.1,
            },
        );
        Ok(())
    })
}

/// Fills `supervisor` for the muscle pair `joint` with the settings `config`, the joint's
/// angle limits `[angle_min, angle_max]` (rad: its hard stops from `pa_joint_angle_limits`,
/// or narrower), the control `period` (s, in (0, 1]) and the valves' current pressures
/// `pressure_left`, `pressure_right` (Pa; clamped into each muscle's range, NaN counts as
/// vented). It starts in Starting: the soft start ramps from there to P0. The controller it
/// will drive must command ΔP in Pa. On an error `supervisor` is left as it was.
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_supervisor_init_pma(
    supervisor: *mut PaSupervisor,
    config: *const PaSafetyConfig,
    joint: *const PaJoint,
    angle_min: f64,
    angle_max: f64,
    period: f64,
    pressure_left: f64,
    pressure_right: f64,
    msg: *mut c_char,
    msg_len: usize,
) -> PaStatus {
    ffi::run("pa_supervisor_init_pma", msg, msg_len, || {
        ffi::non_null(supervisor, "supervisor")?;
        let c = config_of(&read_arg(config, "config")?)?;
        let j: &mut JointSlot = ffi::slot(joint.cast_mut(), "joint")?;
        let params = SupervisorParams::pma(&c, &j.params, (angle_min, angle_max), period)?;
        let state = params.initial_state([pressure_left, pressure_right]);
        ffi::install(supervisor, "supervisor", SupervisorSlot { magic: SupervisorSlot::MAGIC, params, state })
    })
}

/// Fills `supervisor` for a motor joint whose driver accepts `±voltage_limit` (V, > 0), with
/// the settings `config` (`safe_pressure` and `soft_start_time` do not apply), the joint's
/// angle limits `[angle_min, angle_max]` (rad) and the control `period` (s, in (0, 1]). It
/// starts in Starting at 0 V and runs its controller from the first step (a motor has
/// nothing to ramp). The controller it drives must command volts. On an error `supervisor`
/// is left as it was.
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_supervisor_init_motor(
    supervisor: *mut PaSupervisor,
    config: *const PaSafetyConfig,
    voltage_limit: f64,
    angle_min: f64,
    angle_max: f64,
    period: f64,
    msg: *mut c_char,
    msg_len: usize,
) -> PaStatus {
    ffi::run("pa_supervisor_init_motor", msg, msg_len, || {
        ffi::non_null(supervisor, "supervisor")?;
        let c = config_of(&read_arg(config, "config")?)?;
        let params = SupervisorParams::motor_voltage(&c, voltage_limit, (angle_min, angle_max), period)?;
        let state = params.initial_state([0.0, 0.0]);
        ffi::install(supervisor, "supervisor", SupervisorSlot { magic: SupervisorSlot::MAGIC, params, state })
    })
}

/// The command a controller's state says it gave last.
fn last_command(state: &JointControllerState) -> f64 {
    match state {
        JointControllerState::Pid(s) => s.command,
        JointControllerState::Psmc(s) => s.command,
        JointControllerState::Npsmc(s) => s.command,
        JointControllerState::Adrc(s) => s.command,
    }
}

/// One control period at `time` (s): the supervisor checks `measurement` (rad) and the
/// timing, steps `controller` toward the reference `position` (rad), `velocity` (rad/s),
/// `acceleration` (rad/s²) if its mode lets it, and writes the muscle pressures to send,
/// `*pressure_left` and `*pressure_right` (Pa): always finite, within each muscle's range and
/// never changing faster than the slew rate. `arm_stop` non-zero: another joint of the arm
/// stopped, so this one stops too.
///
/// Any measurement and time are the supervisor's to judge (`PA_OK`; see the mode). A
/// reference value that is not finite or exceeds `PA_INPUT_BOUND` is `PA_ERR_INVALID_INPUT`:
/// nothing is stepped and the outputs receive the pressures last sent (a hold); if that
/// goes on past the watchdog timeout, the next step stops the joint.
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_supervisor_step(
    supervisor: *mut PaSupervisor,
    controller: *mut PaController,
    position: f64,
    velocity: f64,
    acceleration: f64,
    measurement: f64,
    time: f64,
    arm_stop: c_int,
    pressure_left: *mut f64,
    pressure_right: *mut f64,
    msg: *mut c_char,
    msg_len: usize,
) -> PaStatus {
    ffi::run("pa_supervisor_step", msg, msg_len, || {
        let s: &mut SupervisorSlot = ffi::slot(supervisor, "supervisor")?;
        if !s.params.is_pma() {
            return Err(Fail::NotInitialised("supervisor of a muscle pair (this is a motor's: pa_supervisor_step_motor)", "pa_supervisor_init_pma"));
        }
        let c: &mut ControllerSlot = ffi::slot(controller, "controller")?;
        let (l_out, r_out) = (ffi::non_null(pressure_left, "pressure_left")?, ffi::non_null(pressure_right, "pressure_right")?);
        let result = supervised_step(s, c, position, velocity, acceleration, measurement, time, arm_stop);
        put(l_out, s.state.output[0]);
        put(r_out, s.state.output[1]);
        result
    })
}

/// One supervised period on any actuator: the reference checked, then the supervisor steps
/// the controller (a bad reference steps nothing: the last command stays).
#[allow(clippy::too_many_arguments)]
fn supervised_step(s: &mut SupervisorSlot, c: &mut ControllerSlot, position: f64, velocity: f64, acceleration: f64, measurement: f64, time: f64, arm_stop: c_int) -> Result<(), Fail> {
    let b = PA_INPUT_BOUND;
    let reference = (|| {
        Ok::<_, Fail>(Reference {
            position: input("position", position, -b, b)?,
            velocity: input("velocity", velocity, -b, b)?,
            acceleration: input("acceleration", acceleration, -b, b)?,
        })
    })();
    if let Ok(r) = reference {
        // The supervisor returns its state's output, which the callers read.
        s.params.step(&mut s.state, &c.controller, &mut c.state, &r, measurement, time, arm_stop != 0);
        if s.state.mode == Mode::Running {
            c.command = last_command(&c.state);
        }
    }
    reference.map(|_| ())
}

/// [`pa_supervisor_step`] for a motor's supervisor ([`pa_supervisor_init_motor`]): writes the
/// armature voltage to send, `*voltage` (V): always finite, within `±voltage_limit` and never
/// changing faster than `voltage_slew_rate`. A bad reference is `PA_ERR_INVALID_INPUT`, and
/// `*voltage` receives the voltage last sent.
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_supervisor_step_motor(
    supervisor: *mut PaSupervisor,
    controller: *mut PaController,
    position: f64,
    velocity: f64,
    acceleration: f64,
    measurement: f64,
    time: f64,
    arm_stop: c_int,
    voltage: *mut f64,
    msg: *mut c_char,
    msg_len: usize,
) -> PaStatus {
    ffi::run("pa_supervisor_step_motor", msg, msg_len, || {
        let s: &mut SupervisorSlot = ffi::slot(supervisor, "supervisor")?;
        if s.params.is_pma() {
            return Err(Fail::NotInitialised("supervisor of a motor (this is a pair's: pa_supervisor_step)", "pa_supervisor_init_motor"));
        }
        let c: &mut ControllerSlot = ffi::slot(controller, "controller")?;
        let v_out = ffi::non_null(voltage, "voltage")?;
        let result = supervised_step(s, c, position, velocity, acceleration, measurement, time, arm_stop);
        put(v_out, s.state.output[0]);
        result
    })
}

/// Asks for a stop: the next [`pa_supervisor_step`] enters SafeStop (reason commanded).
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_supervisor_request_stop(supervisor: *mut PaSupervisor, msg: *mut c_char, msg_len: usize) -> PaStatus {
    ffi::run("pa_supervisor_request_stop", msg, msg_len, || {
        let s: &mut SupervisorSlot = ffi::slot(supervisor, "supervisor")?;
        s.params.request_stop(&mut s.state);
        Ok(())
    })
}

/// A deliberate reset at `time` (s, finite): from any mode to Starting (reason reset); the
/// soft start ramps from the pressures last sent and the controller starts afresh when it
/// takes over.
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_supervisor_reset(supervisor: *mut PaSupervisor, time: f64, msg: *mut c_char, msg_len: usize) -> PaStatus {
    ffi::run("pa_supervisor_reset", msg, msg_len, || {
        let s: &mut SupervisorSlot = ffi::slot(supervisor, "supervisor")?;
        let t = finite_input("time", time)?;
        s.params.reset(&mut s.state, t);
        Ok(())
    })
}

/// The supervisor's mode, last outputs and last transition, into `*status`.
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_supervisor_status(
    supervisor: *const PaSupervisor,
    status: *mut PaSupervisorStatus,
    msg: *mut c_char,
    msg_len: usize,
) -> PaStatus {
    ffi::run("pa_supervisor_status", msg, msg_len, || {
        let s: &mut SupervisorSlot = ffi::slot(supervisor.cast_mut(), "supervisor")?;
        let out = ffi::non_null(status, "status")?;
        let st = &s.state;
        let pma = s.params.is_pma();
        let mut r = PaSupervisorStatus {
            mode: st.mode as u32,
            pressure_left: if pma { st.output[0] } else { 0.0 },
            pressure_right: if pma { st.output[1] } else { 0.0 },
            command: st.command,
            transitions: st.transitions,
            actuator: if pma { PA_ACTUATOR_PAIR } else { PA_ACTUATOR_MOTOR },
            ..PaSupervisorStatus::default()
        };
        if let Some(t) = st.last_transition {
            r.has_transition = 1;
            r.last_from = t.from as u32;
            r.last_to = t.to as u32;
            r.last_reason = t.reason as u32;
            r.last_time = t.time;
        }
        put(out, r);
        Ok(())
    })
}

/// A static, NUL-terminated name for a `PA_MODE_*` value (`"starting"`, `"running"`,
/// `"holding"`, `"safe_stop"`; `"unknown"` otherwise).
#[no_mangle]
pub extern "C" fn pa_mode_name(mode: u32) -> *const c_char {
    let name = match mode {
        PA_MODE_STARTING => "starting\0",
        PA_MODE_RUNNING => "running\0",
        PA_MODE_HOLDING => "holding\0",
        PA_MODE_SAFE_STOP => "safe_stop\0",
        _ => "unknown\0",
    };
    name.as_ptr().cast()
}

/// A static, NUL-terminated name for a `PA_REASON_*` value (`"ramp_done"`, ...,
/// `"pressure"`, `"consistency"`, as the core's logs spell them; `"unknown"` otherwise).
#[no_mangle]
pub extern "C" fn pa_reason_name(reason: u32) -> *const c_char {
    let name = match reason {
        PA_REASON_RAMP_DONE => "ramp_done\0",
        PA_REASON_RECOVERED => "recovered\0",
        PA_REASON_RESET => "reset\0",
        PA_REASON_COMMANDED => "commanded\0",
        PA_REASON_ARM_STOP => "arm_stop\0",
        PA_REASON_NON_FINITE => "non_finite\0",
        PA_REASON_OUT_OF_RANGE => "out_of_range\0",
        PA_REASON_JUMP => "jump\0",
        PA_REASON_FROZEN => "frozen\0",
        PA_REASON_ANGLE_LIMIT => "angle_limit\0",
        PA_REASON_VELOCITY_LIMIT => "velocity_limit\0",
        PA_REASON_WATCHDOG => "watchdog\0",
        PA_REASON_PRESSURE => "pressure\0",
        PA_REASON_CONSISTENCY => "consistency\0",
        _ => "unknown\0",
    };
    name.as_ptr().cast()
}

/// A heap-allocated, uninitialised [`PaSupervisor`] for hosts that cannot declare C
/// structs; NULL if memory is exhausted. Release it with [`pa_supervisor_free`].
#[cfg(feature = "std")]
#[no_mangle]
pub extern "C" fn pa_supervisor_alloc() -> *mut PaSupervisor {
    ffi::alloc_zeroed()
}

/// Releases a supervisor from [`pa_supervisor_alloc`]; NULL is ignored.
///
/// # Safety
/// `supervisor` is NULL or came from `pa_supervisor_alloc` and was not freed before.
#[cfg(feature = "std")]
#[no_mangle]
pub unsafe extern "C" fn pa_supervisor_free(supervisor: *mut PaSupervisor) {
    ffi::free(supervisor)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The C names are the core's: a log written from C and one written from Rust agree.
    #[test]
    fn names_match_the_core() {
        let name = |p: *const c_char| unsafe { core::ffi::CStr::from_ptr(p) }.to_str().unwrap();
        for m in [Mode::Starting, Mode::Running, Mode::Holding, Mode::SafeStop] {
            assert_eq!(name(pa_mode_name(m as u32)), m.name());
        }
        let reasons = [
            Reason::RampDone,
            Reason::Recovered,
            Reason::Reset,
            Reason::Commanded,
            Reason::ArmStop,
            Reason::NonFinite,
            Reason::OutOfRange,
            Reason::Jump,
            Reason::Frozen,
            Reason::AngleLimit,
            Reason::VelocityLimit,
            Reason::Watchdog,
            Reason::Pressure,
            Reason::Consistency,
        ];
        for r in reasons {
            assert_eq!(name(pa_reason_name(r as u32)), r.name());
        }
        assert_eq!(name(pa_mode_name(4)), "unknown");
        assert_eq!(name(pa_reason_name(14)), "unknown");
    }
}
