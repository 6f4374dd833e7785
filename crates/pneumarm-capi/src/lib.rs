//! # pneumarm-capi
//!
//! The C interface to [`pneumarm_core`]: the four joint controllers (PID, PSMC, the paper's
//! LESO-NPSMC, ADRC), the safety supervisor of a muscle pair, the antagonistic pair's model
//! (Eqs. 1-3) and the valve's voltage conversion, for a lab's C/C++ firmware, a ros2_control
//! plugin, LabVIEW or MATLAB. The header `include/pneumarm.h` is generated from this crate by
//! cbindgen; `docs/c-api.md` is the guide.
//!
//! The rules every function follows, so a caller can rely on them without reading each one:
//! - **Status codes.** Every fallible function returns a [`PaStatus`]: [`PA_OK`] or one of the
//!   `PA_ERR_*` codes. Its last two arguments are a message buffer `msg` and its size
//!   `msg_len` in bytes; on an error the buffer receives one NUL-terminated line naming the
//!   argument or parameter, its value and the valid range (truncated to fit; `NULL`/0 for no
//!   message). On success the buffer is left alone.
//! - **Caller-owned memory.** A handle (`PaController`, `PaSupervisor`, `PaJoint`,
//!   `PaValve`) is a plain struct of a size fixed in the header, so firmware can place it on
//!   the stack or in a static; `pa_*_init` fills it, nothing is allocated, and nothing needs freeing. The
//!   `pa_*_alloc`/`pa_*_free` pairs exist for hosts that cannot declare C structs (ctypes,
//!   MATLAB, LabVIEW). A handle holds no pointers: copying it copies the controller.
//! - **Never undefined behaviour on a caller's slip.** A null pointer is
//!   [`PA_ERR_NULL_POINTER`]; a handle that `pa_*_init` did not fill (zeroed, garbage, the
//!   wrong kind) is [`PA_ERR_NOT_INITIALISED`]; a panic inside is caught and returned as
//!   [`PA_ERR_INTERNAL`], never unwound into C.
//! - **No trace of a bad input.** NaN, infinity or an out-of-range value is
//!   [`PA_ERR_INVALID_INPUT`] and changes no state: the next good sample gets the command it
//!   would have got had the bad one never arrived. Outputs that drive an actuator are still
//!   written on that error with their safe value (the controller's neutral command, 0 V), so
//!   a caller that ignores the status sends nothing dangerous. (Behind the supervisor a bad
//!   *measurement* is not refused but judged: that is the supervisor's job.)
//! - **SI units** throughout (rad, Pa, N, N m, s, V).

#![deny(missing_docs)]
#![cfg_attr(not(feature = "std"), no_std)]

pub mod controller;
pub mod joint;
pub mod supervisor;
pub mod valve;

mod ffi;
#[cfg(feature = "size-symbols")]
pub mod sizes;

/// The firmware library's panic handler (`--no-default-features` on a bare-metal target):
/// nothing in the library panics on any input (docs/c-api.md), so reaching it is a bug; it
/// parks the core in a loop, where the board's hardware watchdog resets it and the valves
/// fall to their unpowered, vented state. A firmware with its own handler links the rlib.
#[cfg(all(not(feature = "std"), target_os = "none"))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {
        core::hint::spin_loop();
    }
}

use core::ffi::c_char;

/// What every fallible function returns: [`PA_OK`] or a `PA_ERR_*` code.
pub type PaStatus = i32;

/// Success.
pub const PA_OK: PaStatus = 0;
/// A pointer argument was `NULL`; the message names it.
pub const PA_ERR_NULL_POINTER: PaStatus = 1;
/// A parameter of a `pa_*_init` call is outside its valid range; the message names it, its
/// value and the range, and the handle is left as it was.
pub const PA_ERR_INVALID_PARAMETER: PaStatus = 2;
/// A sample or argument (NaN, infinity, out of range) was refused; no state changed.
pub const PA_ERR_INVALID_INPUT: PaStatus = 3;
/// The handle was not filled by its `pa_*_init` (zeroed, garbage, misaligned, another kind).
pub const PA_ERR_NOT_INITIALISED: PaStatus = 4;
/// A bug in pneumarm: a panic was caught at the boundary. The message says where.
pub const PA_ERR_INTERNAL: PaStatus = 5;

/// The library's version, `"MAJOR.MINOR.PATCH"`, a static NUL-terminated string.
#[no_mangle]
pub extern "C" fn pa_version() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}

/// A short, static, NUL-terminated name for a status code (`"PA_OK"`, `"PA_ERR_NULL_POINTER"`,
/// ...; `"unknown status"` for any other value).
#[no_mangle]
pub extern "C" fn pa_status_name(status: PaStatus) -> *const c_char {
    let name: &'static str = match status {
        PA_OK => "PA_OK\0",
        PA_ERR_NULL_POINTER => "PA_ERR_NULL_POINTER\0",
        PA_ERR_INVALID_PARAMETER => "PA_ERR_INVALID_PARAMETER\0",
        PA_ERR_INVALID_INPUT => "PA_ERR_INVALID_INPUT\0",
        PA_ERR_NOT_INITIALISED => "PA_ERR_NOT_INITIALISED\0",
        PA_ERR_INTERNAL => "PA_ERR_INTERNAL\0",
        _ => "unknown status\0",
    };
    name.as_ptr().cast()
}
