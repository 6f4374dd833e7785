//! The antagonistic muscle-pair joint (Eqs. 1-3): muscle forces and torque, the input gain
//! `b` a LESO's `b0` estimates, the pressures a ΔP command asks for, the joint's ranges, and
//! one integration step of Eq. 2 for a simulated plant.
//!
//! The C interface builds a pair without the core's Maxwell-slip hysteresis (beyond the
//! paper): forces and torques are Eq. 1's static ones.

use crate::ffi::{self, finite_input, input, put, read_arg, Fail, Slot};
use crate::PaStatus;
use core::ffi::c_char;
use core::mem::{align_of, size_of};
use pneumarm_core::actuation::joint::{AntagonisticJointParams, JointLoad, JointState, PairHysteresis, PairSide, TORQUE_BOUND};
use pneumarm_core::actuation::muscle::{MuscleCoefficients, MuscleParams, PRESSURE_BOUND};

/// Size of [`PaJoint`] in 64-bit words. Part of the ABI.
pub const PA_JOINT_WORDS: usize = 64;

/// Largest joint speed [`pa_joint_step`] accepts, rad/s (the controllers' input bound).
pub const PA_VELOCITY_BOUND: f64 = 1.0e6;

/// Largest integration step [`pa_joint_step`] accepts, s.
pub const PA_MAX_TIME_STEP: f64 = 1.0;

/// Storage for one antagonistic joint model, owned by the caller; contents private, filled
/// by [`pa_joint_init`]. It holds no pointers.
#[repr(C)]
pub struct PaJoint {
    opaque: [u64; PA_JOINT_WORDS],
}

/// A muscle (Eq. 1) in SI units: `F = m(ε) P + h(ε)`, `m(ε) = k11 - k21 ε + k31 exp(μ ε)`,
/// `h(ε) = k12 - k22 ε + k32 exp(μ ε)`, with ε the contraction as a fraction and P in Pa.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct PaMuscleParams {
    /// k11, N/Pa, |k11| <= 1.
    pub k11: f64,
    /// k21, N/Pa per unit contraction, |k21| <= 1.
    pub k21: f64,
    /// k31, N/Pa, |k31| <= 1.
    pub k31: f64,
    /// μ per unit contraction, |μ| <= 100.
    pub mu: f64,
    /// k12, N, |k12| <= 1e6.
    pub k12: f64,
    /// k22, N per unit contraction, |k22| <= 1e6.
    pub k22: f64,
    /// k32, N, |k32| <= 1e6.
    pub k32: f64,
    /// Nominal length L0, m, in (0, 10].
    pub nominal_length: f64,
    /// Stroke as a fraction of L0, in (0, 1).
    pub max_contraction: f64,
    /// Rated gauge pressure, Pa, in (0, 1e8].
    pub max_pressure: f64,
}

/// One side of the pair: its muscle, the pulley radius its rope runs on and its contraction
/// at θ = 0.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct PaPairSide {
    /// The muscle.
    pub muscle: PaMuscleParams,
    /// Pulley radius r, m, in (0, 1].
    pub pulley_radius: f64,
    /// Contraction ε0 at θ = 0, in [0, max_contraction).
    pub pre_contraction: f64,
}

/// An antagonistic pair and its load (Eq. 2). `left` contracts with positive θ.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct PaJointParams {
    /// The side that contracts with positive θ.
    pub left: PaPairSide,
    /// The side that stretches with positive θ.
    pub right: PaPairSide,
    /// Bias pressure P0, Pa, in (0, 1e8] and below each muscle's rated pressure.
    pub bias_pressure: f64,
    /// Supply pressure, Pa, in (P0, 1e8].
    pub supply_pressure: f64,
    /// Moment of inertia J about the joint, kg m², in (0, 1e4].
    pub inertia: f64,
    /// Gravity torque amplitude G, N m (gravity is -G sin(θ + gravity_angle)), in [0, 1e6].
    pub gravity_torque: f64,
    /// Gravity phase φ, rad, finite.
    pub gravity_angle: f64,
    /// Coulomb friction, N m, in [0, 1e6].
    pub coulomb_friction: f64,
    /// Viscous friction, N m s/rad, in [0, 1e6].
    pub viscous_friction: f64,
}

/// A joint's angle and velocity: the plain state [`pa_joint_step`] advances.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct PaJointState {
    /// θ, rad.
    pub angle: f64,
    /// θ̇, rad/s.
    pub velocity: f64,
}

#[repr(C)]
#[derive(Clone, Copy)]
pub(crate) struct JointSlot {
    magic: u64,
    pub(crate) params: AntagonisticJointParams,
}

impl Slot for JointSlot {
    const MAGIC: u64 = 0x5041_4a4f_494e_0001; // "PAJOIN" and layout 1
    const WHAT: &'static str = "joint";
    const INIT: &'static str = "pa_joint_init";
}

const _: () = assert!(size_of::<JointSlot>() <= size_of::<PaJoint>());
const _: () = assert!(align_of::<JointSlot>() <= align_of::<PaJoint>());

fn muscle(p: &PaMuscleParams) -> Result<MuscleParams, Fail> {
    let c = MuscleCoefficients { k11: p.k11, k21: p.k21, k31: p.k31, mu: p.mu, k12: p.k12, k22: p.k22, k32: p.k32 };
    Ok(MuscleParams::new(c, p.nominal_length, p.max_contraction, p.max_pressure)?)
}

fn side(p: &PaPairSide) -> Result<PairSide, Fail> {
    Ok(PairSide::new(muscle(&p.muscle)?, p.pulley_radius, p.pre_contraction)?)
}

/// An angle within the joint's range: beyond it a muscle would be past its stroke or slack,
/// where the hard stop keeps the joint, and Eq. 1's exponential leaves its fitted range.
fn within_range(joint: &AntagonisticJointParams, name: &'static str, value: f64) -> Result<f64, Fail> {
    let (lo, hi) = joint.angle_limits();
    input(name, value, lo, hi)
}

fn pressure(name: &'static str, value: f64) -> Result<f64, Fail> {
    input(name, value, 0.0, PRESSURE_BOUND)
}

/// A FESTO MAS-20 muscle of `nominal_length` (m): Sárosi's DMSP-20 fit, 25 % stroke, rated
/// 6 bar (the core's `MuscleParams::festo_mas20`), into `*muscle`.
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_muscle_festo_mas20(
    nominal_length: f64,
    muscle: *mut PaMuscleParams,
    msg: *mut c_char,
    msg_len: usize,
) -> PaStatus {
    ffi::run("pa_muscle_festo_mas20", msg, msg_len, || {
        let out = ffi::non_null(muscle, "muscle")?;
        let m = MuscleParams::festo_mas20(nominal_length)?;
        let c = m.coefficients();
        put(
            out,
            PaMuscleParams {
                k11: c.k11,
                k21: c.k21,
                k31: c.k31,
                mu: c.mu,
                k12: c.k12,
                k22: c.k22,
                k32: c.k32,
                nominal_length: m.nominal_length(),
                max_contraction: m.max_contraction(),
                max_pressure: m.max_pressure(),
            },
        );
        Ok(())
    })
}

/// Fills `joint` with the validated pair; on an error `joint` is left as it was.
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_joint_init(
    joint: *mut PaJoint,
    params: *const PaJointParams,
    msg: *mut c_char,
    msg_len: usize,
) -> PaStatus {
    ffi::run("pa_joint_init", msg, msg_len, || {
        ffi::non_null(joint, "joint")?;
        let p = read_arg(params, "params")?;
        let load = JointLoad::new(p.inertia, p.gravity_torque, p.gravity_angle, p.coulomb_friction, p.viscous_friction)?;
        let params =
            AntagonisticJointParams::pair(side(&p.left)?, side(&p.right)?, p.bias_pressure, p.supply_pressure, load)?;
        ffi::install(joint, "joint", JointSlot { magic: JointSlot::MAGIC, params })
    })
}

/// Muscle forces `F_L`, `F_R` (N, Eq. 1, each >= 0) at joint `angle` (rad, within the angle
/// limits) with gauge pressures `left`, `right` (Pa, in [0, 1e8]).
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_joint_muscle_forces(
    joint: *const PaJoint,
    angle: f64,
    left: f64,
    right: f64,
    force_left: *mut f64,
    force_right: *mut f64,
    msg: *mut c_char,
    msg_len: usize,
) -> PaStatus {
    ffi::run("pa_joint_muscle_forces", msg, msg_len, || {
        let s: &mut JointSlot = ffi::slot(joint.cast_mut(), "joint")?;
        let (fl_out, fr_out) = (ffi::non_null(force_left, "force_left")?, ffi::non_null(force_right, "force_right")?);
        let angle = within_range(&s.params, "angle", angle)?;
        let (pl, pr) = (pressure("left", left)?, pressure("right", right)?);
        let (el, er) = s.params.contractions(angle);
        let (fl, fr) = (s.params.left().muscle().force(el, pl), s.params.right().muscle().force(er, pr));
        put(fl_out, fl);
        put(fr_out, fr);
        Ok(())
    })
}

/// Torque of the pair `F_L r_L - F_R r_R` (N m, Eq. 2's muscle term) at `angle` (rad, within
/// the angle limits) with gauge pressures `left`, `right` (Pa, in [0, 1e8]).
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_joint_muscle_torque(
    joint: *const PaJoint,
    angle: f64,
    left: f64,
    right: f64,
    torque: *mut f64,
    msg: *mut c_char,
    msg_len: usize,
) -> PaStatus {
    ffi::run("pa_joint_muscle_torque", msg, msg_len, || {
        let s: &mut JointSlot = ffi::slot(joint.cast_mut(), "joint")?;
        let out = ffi::non_null(torque, "torque")?;
        let angle = within_range(&s.params, "angle", angle)?;
        put(out, s.params.muscle_torque(angle, pressure("left", left)?, pressure("right", right)?));
        Ok(())
    })
}

/// Input gain `b = (m_L(ε_L) r_L + m_R(ε_R) r_R) / J` of Eq. 3 at `angle` (rad, within the
/// angle limits), rad/s² per Pa of ΔP: the true value of the LESO's `b0`.
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_joint_input_gain(
    joint: *const PaJoint,
    angle: f64,
    gain: *mut f64,
    msg: *mut c_char,
    msg_len: usize,
) -> PaStatus {
    ffi::run("pa_joint_input_gain", msg, msg_len, || {
        let s: &mut JointSlot = ffi::slot(joint.cast_mut(), "joint")?;
        let out = ffi::non_null(gain, "gain")?;
        put(out, s.params.input_gain(within_range(&s.params, "angle", angle)?));
        Ok(())
    })
}

/// The muscle pressures `P0 + ΔP`, `P0 - ΔP` (Pa) a command `pressure_difference` ΔP asks
/// for, each limited to `[0, min(supply, its rated pressure)]`. A non-finite ΔP is
/// refused and both outputs receive the bias pressure P0 (the neutral ΔP = 0).
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_joint_pressures(
    joint: *const PaJoint,
    pressure_difference: f64,
    left: *mut f64,
    right: *mut f64,
    msg: *mut c_char,
    msg_len: usize,
) -> PaStatus {
    ffi::run("pa_joint_pressures", msg, msg_len, || {
        let s: &mut JointSlot = ffi::slot(joint.cast_mut(), "joint")?;
        let (l_out, r_out) = (ffi::non_null(left, "left")?, ffi::non_null(right, "right")?);
        let dp = finite_input("pressure_difference", pressure_difference);
        let (pl, pr) = s.params.pressures(*dp.as_ref().unwrap_or(&0.0));
        put(l_out, pl);
        put(r_out, pr);
        dp.map(|_| ())
    })
}

/// The range `[*lo, *hi]` of ΔP (Pa) that keeps each pressure within `[0, its cap]`: the
/// output range to give a controller that commands ΔP.
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_joint_pressure_difference_range(
    joint: *const PaJoint,
    lo: *mut f64,
    hi: *mut f64,
    msg: *mut c_char,
    msg_len: usize,
) -> PaStatus {
    range("pa_joint_pressure_difference_range", joint, lo, hi, msg, msg_len, AntagonisticJointParams::pressure_difference_range)
}

/// The joint range `[*lo, *hi]` (rad) over which both muscles stay within their stroke.
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_joint_angle_limits(
    joint: *const PaJoint,
    lo: *mut f64,
    hi: *mut f64,
    msg: *mut c_char,
    msg_len: usize,
) -> PaStatus {
    range("pa_joint_angle_limits", joint, lo, hi, msg, msg_len, AntagonisticJointParams::angle_limits)
}

/// Writes the range `get` reads from the joint's parameters to `*lo`, `*hi`: the body of
/// every range getter.
unsafe fn range(
    name: &'static str,
    joint: *const PaJoint,
    lo: *mut f64,
    hi: *mut f64,
    msg: *mut c_char,
    msg_len: usize,
    get: fn(&AntagonisticJointParams) -> (f64, f64),
) -> PaStatus {
    ffi::run(name, msg, msg_len, || {
        let s: &mut JointSlot = ffi::slot(joint.cast_mut(), "joint")?;
        let (lo_out, hi_out) = (ffi::non_null(lo, "lo")?, ffi::non_null(hi, "hi")?);
        let (a, b) = get(&s.params);
        put(lo_out, a);
        put(hi_out, b);
        Ok(())
    })
}

/// Advances `*state` by `dt` (s, in (0, 1]) under Eq. 2 with gauge pressures `left`,
/// `right` (Pa, in [0, 1e8]) and an `external_torque` (N m, |τ| <= 1e6): backward Euler
/// with exact Coulomb sticking, a hard stop at the angle limits. For a simulated plant.
/// `state.angle` must be within the angle limits and `|state.velocity|` at most
/// `PA_VELOCITY_BOUND`; a refused argument leaves `*state` untouched.
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_joint_step(
    joint: *const PaJoint,
    state: *mut PaJointState,
    left: f64,
    right: f64,
    external_torque: f64,
    dt: f64,
    msg: *mut c_char,
    msg_len: usize,
) -> PaStatus {
    ffi::run("pa_joint_step", msg, msg_len, || {
        let s: &mut JointSlot = ffi::slot(joint.cast_mut(), "joint")?;
        let st = read_arg(state.cast_const(), "state")?;
        let mut js = JointState {
            angle: within_range(&s.params, "state.angle", st.angle)?,
            velocity: input("state.velocity", st.velocity, -PA_VELOCITY_BOUND, PA_VELOCITY_BOUND)?,
        };
        let (pl, pr) = (pressure("left", left)?, pressure("right", right)?);
        let tau = input("external_torque", external_torque, -TORQUE_BOUND, TORQUE_BOUND)?;
        let dt = input("dt", dt, f64::MIN_POSITIVE, PA_MAX_TIME_STEP)?;
        // Without hysteresis the pair's Maxwell-slip elements carry no force, so a fresh
        // state each step is exact.
        let mut hysteresis = PairHysteresis::default();
        s.params.step(&mut js, &mut hysteresis, pl, pr, tau, dt);
        put(state, PaJointState { angle: js.angle, velocity: js.velocity });
        Ok(())
    })
}

/// A heap-allocated, uninitialised [`PaJoint`] for hosts that cannot declare C structs; NULL
/// if memory is exhausted. Release it with [`pa_joint_free`].
#[cfg(feature = "std")]
#[no_mangle]
pub extern "C" fn pa_joint_alloc() -> *mut PaJoint {
    ffi::alloc_zeroed()
}

/// Releases a joint from [`pa_joint_alloc`]; NULL is ignored.
///
/// # Safety
/// `joint` is NULL or came from `pa_joint_alloc` and was not freed before.
#[cfg(feature = "std")]
#[no_mangle]
pub unsafe extern "C" fn pa_joint_free(joint: *mut PaJoint) {
    ffi::free(joint)
}
