//! The proportional pressure regulator's conversion between command voltage and muscle
//! pressure (Sec. 2): `[0, max_voltage]` maps linearly onto `[0, full_scale_pressure]`,
//! saturated like the hardware. The lag and transport delay are the plant's, not the
//! conversion's; they are validated here so one parameter set describes the valve.

use crate::ffi::{self, finite_input, put, read_arg, Slot};
use crate::PaStatus;
use core::ffi::c_char;
use core::mem::{align_of, size_of};
use pneumarm_core::actuation::valve::ValveParams;

/// Size of [`PaValve`] in 64-bit words. Part of the ABI.
pub const PA_VALVE_WORDS: usize = 8;

/// Storage for one valve's conversion, owned by the caller; contents private, filled by
/// [`pa_valve_init`].
#[repr(C)]
pub struct PaValve {
    opaque: [u64; PA_VALVE_WORDS],
}

/// A proportional pressure regulator in SI units.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct PaValveParams {
    /// Pressure at `max_voltage`, Pa, in (0, 1e8].
    pub full_scale_pressure: f64,
    /// Highest command voltage, V, in (0, 1e3].
    pub max_voltage: f64,
    /// Pressure lag time constant, s, in (0, 10].
    pub time_constant: f64,
    /// Transport delay, s, in [0, 10].
    pub transport_delay: f64,
}

#[repr(C)]
#[derive(Clone, Copy)]
struct ValveSlot {
    magic: u64,
    params: ValveParams,
}

impl Slot for ValveSlot {
    const MAGIC: u64 = 0x5041_5641_4c56_0001; // "PAVALV" and layout 1
    const WHAT: &'static str = "valve";
    const INIT: &'static str = "pa_valve_init";
}

const _: () = assert!(size_of::<ValveSlot>() <= size_of::<PaValve>());
const _: () = assert!(align_of::<ValveSlot>() <= align_of::<PaValve>());

/// Fills `valve` with the validated parameters; on an error `valve` is left as it was.
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_valve_init(
    valve: *mut PaValve,
    params: *const PaValveParams,
    msg: *mut c_char,
    msg_len: usize,
) -> PaStatus {
    ffi::run("pa_valve_init", msg, msg_len, || {
        ffi::non_null(valve, "valve")?;
        let p = read_arg(params, "params")?;
        let params = ValveParams::new(p.full_scale_pressure, p.max_voltage, p.time_constant, p.transport_delay)?;
        ffi::install(valve, "valve", ValveSlot { magic: ValveSlot::MAGIC, params })
    })
}

/// The voltage (V, in `[0, max_voltage]`) that asks for `pressure` (Pa, finite; saturated
/// into the valve's range). A non-finite pressure is refused and `*voltage` receives 0 V
/// (vented), so no NaN ever reaches a valve.
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_valve_voltage_for(
    valve: *const PaValve,
    pressure: f64,
    voltage: *mut f64,
    msg: *mut c_char,
    msg_len: usize,
) -> PaStatus {
    ffi::run("pa_valve_voltage_for", msg, msg_len, || {
        let s: &mut ValveSlot = ffi::slot(valve.cast_mut(), "valve")?;
        let out = ffi::non_null(voltage, "voltage")?;
        let p = finite_input("pressure", pressure);
        put(out, p.map(|p| s.params.voltage_for(p)).unwrap_or(0.0));
        p.map(|_| ())
    })
}

/// The pressure set-point (Pa, in `[0, full_scale_pressure]`) a command `voltage` (V,
/// finite; saturated into `[0, max_voltage]`) asks for.
///
/// # Safety
/// Pointers are NULL or valid for their type; `msg` for `msg_len` bytes.
#[no_mangle]
pub unsafe extern "C" fn pa_valve_pressure_for(
    valve: *const PaValve,
    voltage: f64,
    pressure: *mut f64,
    msg: *mut c_char,
    msg_len: usize,
) -> PaStatus {
    ffi::run("pa_valve_pressure_for", msg, msg_len, || {
        let s: &mut ValveSlot = ffi::slot(valve.cast_mut(), "valve")?;
        let out = ffi::non_null(pressure, "pressure")?;
        put(out, s.params.pressure_for(finite_input("voltage", voltage)?));
        Ok(())
    })
}

/// A heap-allocated, uninitialised [`PaValve`] for hosts that cannot declare C structs; NULL
/// if memory is exhausted. Release it with [`pa_valve_free`].
#[cfg(feature = "std")]
#[no_mangle]
pub extern "C" fn pa_valve_alloc() -> *mut PaValve {
    ffi::alloc_zeroed()
}

/// Releases a valve from [`pa_valve_alloc`]; NULL is ignored.
///
/// # Safety
/// `valve` is NULL or came from `pa_valve_alloc` and was not freed before.
#[cfg(feature = "std")]
#[no_mangle]
pub unsafe extern "C" fn pa_valve_free(valve: *mut PaValve) {
    ffi::free(valve)
}
