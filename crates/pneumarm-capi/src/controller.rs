//! Joint controllers: create one of the four from its parameters in caller-owned storage,
//! step it once per control period, reset it, read its internal terms.
//!
//! The laws are the core's ([`pneumarm_core::control`]): PID, Kikuuwe's PSMC, the paper's
//! LESO-NPSMC (Eqs. 13-16 and 21-29) and linear ADRC, each with the core's bad-sample rule.
//! The C interface adds one check before the core sees a sample: a reference value or a
//! measurement that is not finite or exceeds `PA_INPUT_BOUND` is refused with
//! [`PA_ERR_INVALID_INPUT`](crate::PA_ERR_INVALID_INPUT) (the core would return the same
//! neutral command silently), so the caller learns of it.

use crate::ffi::{self, input, put, read_arg, Fail, Slot};
use crate::PaStatus;
use core::ffi::c_char;
use core::mem::{align_of, size_of};
use pneumarm_core::control::adrc::AdrcParams;
use pneumarm_core::control::controller::{Controller, OutputLimits, Reference, INPUT_BOUND};
use pneumarm_core::control::joint_controller::{JointController, JointControllerState};
use pneumarm_core::control::npsmc::NpsmcParams;
use pneumarm_core::control::observer::LesoParams;
use pneumarm_core::control::pid::PidParams;
use pneumarm_core::control::psmc::PsmcParams;

/// Largest magnitude of a reference value or measurement a controller accepts (rad, rad/s,
/// rad/s²), the core's `INPUT_BOUND`.
pub const PA_INPUT_BOUND: f64 = 1.0e6;

/// Size of [`PaController`] in 64-bit words. Part of the ABI: it changes only with the
/// library's major version.
pub const PA_CONTROLLER_WORDS: usize = 160;

/// [`pa_controller_kind`]: PID.
pub const PA_CONTROLLER_PID: u32 = 0;
/// [`pa_controller_kind`]: Kikuuwe's proxy-based sliding mode control.
pub const PA_CONTROLLER_PSMC: u32 = 1;
/// [`pa_controller_kind`]: the paper's LESO-NPSMC.
pub const PA_CONTROLLER_NPSMC: u32 = 2;
/// [`pa_controller_kind`]: linear ADRC.
pub const PA_CONTROLLER_ADRC: u32 = 3;

/// [`PaTerms::present`] bit: `proxy` is set (PSMC, NPSMC).
pub const PA_TERM_PROXY: u32 = 1;
/// [`PaTerms::present`] bit: `disturbance` is set (NPSMC, ADRC).
pub const PA_TERM_DISTURBANCE: u32 = 2;
/// [`PaTerms::present`] bit: `velocity_estimate` is set (NPSMC, ADRC).
pub const PA_TERM_VELOCITY_ESTIMATE: u32 = 4;
/// [`PaTerms::present`] bit: `sliding` is set (PSMC, NPSMC).
pub const PA_TERM_SLIDING: u32 = 8;
/// [`PaTerms::present`] bit: `coupling` is set (PID, PSMC, NPSMC).
pub const PA_TERM_COUPLING: u32 = 16;

/// Storage for one joint controller, owned by the caller (stack, static or heap). Its
/// contents are private; fill it with `pa_pid_init`, `pa_psmc_init`, `pa_npsmc_init` or
/// `pa_adrc_init`. It holds no pointers, so a copy is an independent controller.
#[repr(C)]
pub struct PaController {
    opaque: [u64; PA_CONTROLLER_WORDS],
}

/// PID gains (command units per rad, per rad s, per rad/s), derivative filter time
/// constant (s, 0 = unfiltered), sampling period (s) and output range.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct PaPidParams {
    /// Proportional gain, >= 0.
    pub kp: f64,
    /// Integral gain, >= 0.
    pub ki: f64,
    /// Derivative gain, >= 0.
    pub kd: f64,
    /// Derivative filter time constant, s, >= 0.
    pub derivative_filter: f64,
    /// Sampling period T, s, > 0.
    pub period: f64,
    /// Lowest command, finite.
    pub output_min: f64,
    /// Highest command, finite, > `output_min`.
    pub output_max: f64,
}

/// PSMC parameters (Kikuuwe 2010): coupling gains K > 0, L >= 0, B > 0, sliding time
/// constant H (s) > 0, force limit F > 0, period T (s) > 0 and the output range.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct PaPsmcParams {
    /// Coupling stiffness K, > 0.
    pub kp: f64,
    /// Coupling integral gain L, >= 0.
    pub ki: f64,
    /// Coupling damping B, > 0.
    pub kd: f64,
    /// Sliding time constant H, s, > 0.
    pub sliding_time_constant: f64,
    /// Force limit F, > 0.
    pub force_limit: f64,
    /// Sampling period T, s, > 0.
    pub period: f64,
    /// Lowest command, finite.
    pub output_min: f64,
    /// Highest command, finite, > `output_min`.
    pub output_max: f64,
}

/// The LESO of Eqs. 13-16 with the core's optional input model and spring compensation
/// (both 0 for the paper's observer).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct PaLesoParams {
    /// Observer bandwidth ω_o, rad/s, in `(0, 2 / period)`.
    pub observer_bandwidth: f64,
    /// Assumed input gain b0, rad/s² per command unit, > 0.
    pub input_gain: f64,
    /// Sampling period T, s, > 0.
    pub period: f64,
    /// Input model: first-order lag of the actuator, s, >= 0 (0 = none).
    pub input_lag: f64,
    /// Input model: transport delay, s, >= 0, rounded to whole periods, at most 31.5 periods.
    pub input_delay: f64,
    /// Spring compensation g_s, command units per rad, >= 0 (0 = none).
    pub spring_compensation: f64,
}

/// NPSMC parameters (Eqs. 21-29): K_p >= 0 (1/s²), K_d > 0 (1/s), λ_H > 0 (1/s), γ_N > 0
/// (rad/s²), its LESO and the output range (e.g. Pa of ΔP).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct PaNpsmcParams {
    /// K_p, 1/s², >= 0.
    pub kp: f64,
    /// K_d, 1/s, > 0.
    pub kd: f64,
    /// λ_H, 1/s, > 0.
    pub lambda: f64,
    /// Coupling limit γ_N, rad/s², > 0.
    pub coupling_limit: f64,
    /// The observer; its `period` is the controller's.
    pub leso: PaLesoParams,
    /// Lowest command, finite.
    pub output_min: f64,
    /// Highest command, finite, > `output_min`.
    pub output_max: f64,
}

/// Linear ADRC: closed-loop bandwidth ω_c > 0 (rad/s), its LESO and the output range.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct PaAdrcParams {
    /// ω_c, rad/s, > 0.
    pub closed_loop_bandwidth: f64,
    /// The observer; its `period` is the controller's.
    pub leso: PaLesoParams,
    /// Lowest command, finite.
    pub output_min: f64,
    /// Highest command, finite, > `output_min`.
    pub output_max: f64,
}

/// A controller's internal terms after its last step, for logging. A field is meaningful
/// only if its `PA_TERM_*` bit is set in `present`; otherwise it is 0.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PaTerms {
    /// `PA_TERM_*` bits of the fields this controller has.
    pub present: u32,
    /// Proxy angle θ_p, rad.
    pub proxy: f64,
    /// Estimated total disturbance F̂ (x̂3), rad/s².
    pub disturbance: f64,
    /// Estimated velocity x̂2, rad/s.
    pub velocity_estimate: f64,
    /// Sliding variable: σ (PSMC) or s_p of Eq. 21 (NPSMC).
    pub sliding: f64,
    /// Coupling (PSMC, NPSMC) or unsaturated PID sum, before output limits.
    pub coupling: f64,
    /// The command of the last accepted step (the neutral command before the first).
    pub command: f64,
}

/// What a [`PaController`] holds once initialised.
#[repr(C)]
#[derive(Clone, Copy)]
pub(crate) struct ControllerSlot {
    magic: u64,
    pub(crate) controller: JointController,
    pub(crate) state: JointControllerState,
    /// The command of the last accepted step, for [`PaTerms::command`].
    pub(crate) command: f64,
}

impl Slot for ControllerSlot {
    const MAGIC: u64 = 0x5041_4354_524c_0001; // "PACTRL" and layout 1
    const WHAT: &'static str = "controller";
    const INIT: &'static str = "pa_pid_init, pa_psmc_init, pa_npsmc_init or pa_adrc_init";
}

const _: () = assert!(size_of::<ControllerSlot>() <= size_of::<PaController>());
const _: () = assert!(align_of::<ControllerSlot>() <= align_of::<PaController>());
const _: () = assert!(PA_INPUT_BOUND == INPUT_BOUND);

fn limits(min: f64, max: f64) -> Result<OutputLimits, Fail> {
    Ok(OutputLimits::new(min, max)?)
}

fn leso(p: &PaLesoParams) -> Result<LesoParams, Fail> {
    Ok(LesoParams::new(p.observer_bandwidth, p.input_gain, p.period)?
        .with_input_model(p.input_lag, p.input_delay)?
        .with_spring_compensation(p.spring_compensation)?)
}

/// Builds the controller, then installs it at rest at `initial_measurement`; on any error
/// the storage is left as it was.
unsafe fn init(
    out: *mut PaController,
    initial_measurement: f64,
    build: impl FnOnce() -> Result<JointController, Fail>,
) -> Result<(), Fail> {
    ffi::non_null(out, "controller")?;
    let controller = build()?;
    let y = input("initial_measurement", initial_measurement, -INPUT_BOUND, INPUT_BOUND)?;
    let slot = ControllerSlot {
        magic: ControllerSlot::MAGIC,
        controller,
        state: controller.initial_state(y),
        command: controller.limits().neutral(),
    };
    ffi::install(out, "controller", slot)
}

/// Fills `controller` with a PID at rest at `initial_measurement` (rad).
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_pid_init(
    controller: *mut PaController,
    params: *const PaPidParams,
    initial_measurement: f64,
    msg: *mut c_char,
    msg_len: usize,
) -> PaStatus {
    ffi::run("pa_pid_init", msg, msg_len, || {
        let p = read_arg(params, "params")?;
        init(controller, initial_measurement, || {
            let l = limits(p.output_min, p.output_max)?;
            Ok(JointController::Pid(PidParams::new(p.kp, p.ki, p.kd, p.derivative_filter, p.period, l)?))
        })
    })
}

/// Fills `controller` with a PSMC at rest at `initial_measurement` (rad).
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_psmc_init(
    controller: *mut PaController,
    params: *const PaPsmcParams,
    initial_measurement: f64,
    msg: *mut c_char,
    msg_len: usize,
) -> PaStatus {
    ffi::run("pa_psmc_init", msg, msg_len, || {
        let p = read_arg(params, "params")?;
        init(controller, initial_measurement, || {
            let l = limits(p.output_min, p.output_max)?;
            Ok(JointController::Psmc(PsmcParams::new(
                p.kp,
                p.ki,
                p.kd,
                p.sliding_time_constant,
                p.force_limit,
                p.period,
                l,
            )?))
        })
    })
}

/// Fills `controller` with the paper's LESO-NPSMC at rest at `initial_measurement` (rad).
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_npsmc_init(
    controller: *mut PaController,
    params: *const PaNpsmcParams,
    initial_measurement: f64,
    msg: *mut c_char,
    msg_len: usize,
) -> PaStatus {
    ffi::run("pa_npsmc_init", msg, msg_len, || {
        let p = read_arg(params, "params")?;
        init(controller, initial_measurement, || {
            let l = limits(p.output_min, p.output_max)?;
            Ok(JointController::Npsmc(NpsmcParams::new(p.kp, p.kd, p.lambda, p.coupling_limit, leso(&p.leso)?, l)?))
        })
    })
}

/// Fills `controller` with a linear ADRC at rest at `initial_measurement` (rad).
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_adrc_init(
    controller: *mut PaController,
    params: *const PaAdrcParams,
    initial_measurement: f64,
    msg: *mut c_char,
    msg_len: usize,
) -> PaStatus {
    ffi::run("pa_adrc_init", msg, msg_len, || {
        let p = read_arg(params, "params")?;
        init(controller, initial_measurement, || {
            let l = limits(p.output_min, p.output_max)?;
            Ok(JointController::Adrc(AdrcParams::new(p.closed_loop_bandwidth, leso(&p.leso)?, l)?))
        })
    })
}

/// One control period: the command (within the output range) for the reference
/// `position` (rad), `velocity` (rad/s), `acceleration` (rad/s²) given the encoder
/// `measurement` (rad), written to `*command`.
///
/// A value that is not finite or exceeds `PA_INPUT_BOUND` is `PA_ERR_INVALID_INPUT`: the
/// state is untouched and `*command` receives the neutral command (0 moved into the output
/// range). The command is never NaN or infinite.
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_controller_step(
    controller: *mut PaController,
    position: f64,
    velocity: f64,
    acceleration: f64,
    measurement: f64,
    command: *mut f64,
    msg: *mut c_char,
    msg_len: usize,
) -> PaStatus {
    ffi::run("pa_controller_step", msg, msg_len, || {
        let s: &mut ControllerSlot = ffi::slot(controller, "controller")?;
        let command = ffi::non_null(command, "command")?;
        let sample = || -> Result<(Reference, f64), Fail> {
            let b = INPUT_BOUND;
            Ok((
                Reference {
                    position: input("position", position, -b, b)?,
                    velocity: input("velocity", velocity, -b, b)?,
                    acceleration: input("acceleration", acceleration, -b, b)?,
                },
                input("measurement", measurement, -b, b)?,
            ))
        };
        match sample() {
            Ok((r, y)) => {
                s.command = s.controller.step(&mut s.state, &r, y);
                put(command, s.command);
                Ok(())
            }
            Err(fail) => {
                put(command, s.controller.limits().neutral());
                Err(fail)
            }
        }
    })
}

/// Puts the controller back at rest at `measurement` (rad), as after its init: integrals,
/// observer and proxy start afresh there. Refused (state untouched) for a measurement that
/// is not finite or exceeds `PA_INPUT_BOUND`.
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_controller_reset(
    controller: *mut PaController,
    measurement: f64,
    msg: *mut c_char,
    msg_len: usize,
) -> PaStatus {
    ffi::run("pa_controller_reset", msg, msg_len, || {
        let s: &mut ControllerSlot = ffi::slot(controller, "controller")?;
        let y = input("measurement", measurement, -INPUT_BOUND, INPUT_BOUND)?;
        s.state = s.controller.initial_state(y);
        s.command = s.controller.limits().neutral();
        Ok(())
    })
}

/// The controller's internal terms after its last step, into `*terms`.
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_controller_terms(
    controller: *const PaController,
    terms: *mut PaTerms,
    msg: *mut c_char,
    msg_len: usize,
) -> PaStatus {
    ffi::run("pa_controller_terms", msg, msg_len, || {
        let s: &mut ControllerSlot = ffi::slot(controller.cast_mut(), "controller")?;
        let out = ffi::non_null(terms, "terms")?;
        let t = s.controller.terms(&s.state);
        let mut r = PaTerms { command: s.command, ..PaTerms::default() };
        for (value, bit, field) in [
            (t.proxy, PA_TERM_PROXY, &mut r.proxy),
            (t.disturbance, PA_TERM_DISTURBANCE, &mut r.disturbance),
            (t.velocity_estimate, PA_TERM_VELOCITY_ESTIMATE, &mut r.velocity_estimate),
            (t.sliding, PA_TERM_SLIDING, &mut r.sliding),
            (t.coupling, PA_TERM_COUPLING, &mut r.coupling),
        ] {
            if let Some(v) = value {
                *field = v;
                r.present |= bit;
            }
        }
        put(out, r);
        Ok(())
    })
}

/// Which controller this is, a `PA_CONTROLLER_*` value, into `*kind`.
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_controller_kind(
    controller: *const PaController,
    kind: *mut u32,
    msg: *mut c_char,
    msg_len: usize,
) -> PaStatus {
    ffi::run("pa_controller_kind", msg, msg_len, || {
        let s: &mut ControllerSlot = ffi::slot(controller.cast_mut(), "controller")?;
        let out = ffi::non_null(kind, "kind")?;
        put(
            out,
            match s.controller {
                JointController::Pid(_) => PA_CONTROLLER_PID,
                JointController::Psmc(_) => PA_CONTROLLER_PSMC,
                JointController::Npsmc(_) => PA_CONTROLLER_NPSMC,
                JointController::Adrc(_) => PA_CONTROLLER_ADRC,
            },
        );
        Ok(())
    })
}

/// The output range `[*min, *max]` and the neutral command `*neutral` (0 moved into the
/// range); any of the three outputs may be NULL when not wanted.
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_controller_limits(
    controller: *const PaController,
    min: *mut f64,
    max: *mut f64,
    neutral: *mut f64,
    msg: *mut c_char,
    msg_len: usize,
) -> PaStatus {
    ffi::run("pa_controller_limits", msg, msg_len, || {
        let s: &mut ControllerSlot = ffi::slot(controller.cast_mut(), "controller")?;
        let l = s.controller.limits();
        put(min, l.min());
        put(max, l.max());
        put(neutral, l.neutral());
        Ok(())
    })
}

/// A heap-allocated, uninitialised [`PaController`] for hosts that cannot declare C structs
/// (ctypes, MATLAB, LabVIEW); NULL if memory is exhausted. Fill it with a `pa_*_init`,
/// release it with [`pa_controller_free`]. Firmware should declare a `PaController` instead.
#[cfg(feature = "std")]
#[no_mangle]
pub extern "C" fn pa_controller_alloc() -> *mut PaController {
    ffi::alloc_zeroed()
}

/// Releases a controller from [`pa_controller_alloc`]; NULL is ignored.
///
/// # Safety
/// `controller` is NULL or came from `pa_controller_alloc` and was not freed before.
#[cfg(feature = "std")]
#[no_mangle]
pub unsafe extern "C" fn pa_controller_free(controller: *mut PaController) {
    ffi::free(controller)
}
