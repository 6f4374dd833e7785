//! What every entry point shares: the message buffer, the panic guard, reading arguments
//! and checking handles. Nothing here allocates.

use crate::{
    PaStatus, PA_ERR_INVALID_INPUT, PA_ERR_INVALID_PARAMETER, PA_ERR_NOT_INITIALISED,
    PA_ERR_NULL_POINTER, PA_OK,
};
use core::ffi::c_char;
use core::fmt::{self, Write};
use core::mem::{align_of, size_of};
use pneumarm_core::ParamError;
#[cfg(feature = "std")]
use crate::PA_ERR_INTERNAL;
#[cfg(feature = "std")]
use std::panic::{catch_unwind, AssertUnwindSafe};

/// Why a call failed, before it is turned into a status and a message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Fail {
    /// This pointer argument was NULL.
    Null(&'static str),
    /// A constructor refused a parameter.
    Param(ParamError),
    /// A sample or argument was refused.
    Input(ParamError),
    /// The named handle was not initialised by one of the named functions.
    NotInitialised(&'static str, &'static str),
}

impl fmt::Display for Fail {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Fail::Null(name) => write!(f, "{name} is a null pointer"),
            Fail::Param(e) | Fail::Input(e) => write!(f, "{e}"),
            Fail::NotInitialised(what, init) => write!(f, "{what} is not initialised (fill it with {init} first)"),
        }
    }
}

impl Fail {
    fn status(&self) -> PaStatus {
        match self {
            Fail::Null(_) => PA_ERR_NULL_POINTER,
            Fail::Param(_) => PA_ERR_INVALID_PARAMETER,
            Fail::Input(_) => PA_ERR_INVALID_INPUT,
            Fail::NotInitialised(..) => PA_ERR_NOT_INITIALISED,
        }
    }
}

impl From<ParamError> for Fail {
    fn from(e: ParamError) -> Self {
        Fail::Param(e)
    }
}

/// Formats into a caller's byte buffer, keeping the bytes that fit and a final NUL.
struct Cursor<'a> {
    buf: &'a mut [u8],
    len: usize,
}

impl Write for Cursor<'_> {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        let room = self.buf.len() - 1 - self.len;
        let mut take = s.len().min(room);
        // Cut on a character boundary so the message stays valid UTF-8.
        while !s.is_char_boundary(take) {
            take -= 1;
        }
        self.buf[self.len..self.len + take].copy_from_slice(&s.as_bytes()[..take]);
        self.len += take;
        Ok(())
    }
}

/// Writes `args` into `msg` (`msg_len` bytes) as a NUL-terminated, possibly truncated line;
/// nothing when `msg` is NULL or `msg_len` is 0.
///
/// # Safety
/// `msg` is NULL or points to `msg_len` writable bytes.
pub(crate) unsafe fn write_message(msg: *mut c_char, msg_len: usize, args: fmt::Arguments<'_>) {
    if msg.is_null() || msg_len == 0 {
        return;
    }
    let buf = core::slice::from_raw_parts_mut(msg.cast::<u8>(), msg_len);
    let mut cursor = Cursor { buf, len: 0 };
    let _ = cursor.write_fmt(args);
    let end = cursor.len;
    cursor.buf[end] = 0;
}

/// Runs an entry point's `body`: its error becomes a status and a message prefixed with
/// `function`, and a panic is caught here, at the boundary, as [`PA_ERR_INTERNAL`].
///
/// # Safety
/// `msg` is NULL or points to `msg_len` writable bytes.
#[cfg(feature = "std")]
pub(crate) unsafe fn run(
    function: &'static str,
    msg: *mut c_char,
    msg_len: usize,
    body: impl FnOnce() -> Result<(), Fail>,
) -> PaStatus {
    match catch_unwind(AssertUnwindSafe(body)) {
        Ok(Ok(())) => PA_OK,
        Ok(Err(fail)) => {
            write_message(msg, msg_len, format_args!("{function}: {fail}"));
            fail.status()
        }
        Err(payload) => {
            let text = payload
                .downcast_ref::<&str>()
                .copied()
                .or_else(|| payload.downcast_ref::<String>().map(String::as_str))
                .unwrap_or("a panic without a message");
            write_message(msg, msg_len, format_args!("{function}: internal error, a bug in pneumarm: {text}"));
            PA_ERR_INTERNAL
        }
    }
}

/// Without `std` (the firmware library) there is no unwinding to catch: a panic goes to the
/// panic handler (see `lib.rs`), so this only turns the error into a status and a message.
///
/// # Safety
/// `msg` is NULL or points to `msg_len` writable bytes.
#[cfg(not(feature = "std"))]
pub(crate) unsafe fn run(
    function: &'static str,
    msg: *mut c_char,
    msg_len: usize,
    body: impl FnOnce() -> Result<(), Fail>,
) -> PaStatus {
    match body() {
        Ok(()) => PA_OK,
        Err(fail) => {
            write_message(msg, msg_len, format_args!("{function}: {fail}"));
            fail.status()
        }
    }
}

/// The plain parameter struct behind `p`, read unaligned so a packed caller struct works.
///
/// # Safety
/// `p` is NULL or points to a readable `T`.
pub(crate) unsafe fn read_arg<T: Copy>(p: *const T, name: &'static str) -> Result<T, Fail> {
    if p.is_null() {
        Err(Fail::Null(name))
    } else {
        Ok(p.read_unaligned())
    }
}

/// Fails with [`Fail::Null`] if `p` is NULL.
pub(crate) fn non_null<T>(p: *mut T, name: &'static str) -> Result<*mut T, Fail> {
    if p.is_null() {
        Err(Fail::Null(name))
    } else {
        Ok(p)
    }
}

/// Writes `value` to an output the caller owns, if it is not NULL (checked beforehand).
///
/// # Safety
/// `p` is NULL or points to a writable `T`.
pub(crate) unsafe fn put<T>(p: *mut T, value: T) {
    if !p.is_null() {
        p.write_unaligned(value);
    }
}

/// `value` as an input named `name`, finite and within `[-bound, bound]`.
pub(crate) fn input(name: &'static str, value: f64, min: f64, max: f64) -> Result<f64, Fail> {
    if value >= min && value <= max {
        Ok(value)
    } else {
        Err(Fail::Input(ParamError { name, value, min, max, min_open: false, max_open: false }))
    }
}

/// `value` as a finite input named `name`.
pub(crate) fn finite_input(name: &'static str, value: f64) -> Result<f64, Fail> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Fail::Input(ParamError {
            name,
            value,
            min: f64::NEG_INFINITY,
            max: f64::INFINITY,
            min_open: true,
            max_open: true,
        }))
    }
}

/// What lives inside a caller's handle storage: a `#[repr(C)]` struct whose first field is
/// a `u64` tag, [`MAGIC`](Self::MAGIC), written by its `pa_*_init` and checked by every call.
pub(crate) trait Slot: Copy {
    /// Tag of an initialised slot of this kind.
    const MAGIC: u64;
    /// What the handle is called in messages.
    const WHAT: &'static str;
    /// The functions that initialise it, for the message.
    const INIT: &'static str;
}

/// The slot in a caller's storage `p` (of `Storage`), if its tag says it was initialised as `S`.
///
/// # Safety
/// `p` is NULL or points to a readable and writable `Storage`, which is at least as large
/// and as aligned as `S` (each handle module asserts this at compile time).
pub(crate) unsafe fn slot<'a, S: Slot, Storage>(p: *mut Storage, name: &'static str) -> Result<&'a mut S, Fail> {
    debug_assert!(size_of::<S>() <= size_of::<Storage>());
    let p = non_null(p, name)?;
    if (p as usize) & (align_of::<S>() - 1) != 0 || p.cast::<u64>().read() != S::MAGIC {
        return Err(Fail::NotInitialised(S::WHAT, S::INIT));
    }
    Ok(&mut *p.cast::<S>())
}

/// Writes an initialised slot into a caller's storage `p` (checked non-NULL and aligned).
///
/// # Safety
/// As [`slot`].
pub(crate) unsafe fn install<S: Slot, Storage>(p: *mut Storage, name: &'static str, value: S) -> Result<(), Fail> {
    let p = non_null(p, name)?;
    if (p as usize) & (align_of::<S>() - 1) != 0 {
        return Err(Fail::NotInitialised(S::WHAT, "storage aligned to 8 bytes"));
    }
    p.cast::<S>().write(value);
    Ok(())
}

/// Zeroed (so uninitialised: its tag is 0) heap storage for a handle; NULL when memory is
/// exhausted.
#[cfg(feature = "std")]
pub(crate) fn alloc_zeroed<T>() -> *mut T {
    // SAFETY: every handle storage type has a non-zero size.
    unsafe { std::alloc::alloc_zeroed(std::alloc::Layout::new::<T>()).cast() }
}

/// Releases storage from [`alloc_zeroed`]; NULL is ignored.
///
/// # Safety
/// `p` is NULL or came from `alloc_zeroed::<T>` and was not freed before.
#[cfg(feature = "std")]
pub(crate) unsafe fn free<T>(p: *mut T) {
    if !p.is_null() {
        std::alloc::dealloc(p.cast(), std::alloc::Layout::new::<T>());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A panic inside a body is caught: status PA_ERR_INTERNAL and a message with the
    /// function's name and the panic's text, not an unwind into the caller.
    #[test]
    fn a_panic_is_caught_at_the_boundary() {
        let mut buf = [0 as c_char; 96];
        let status = unsafe { run("pa_test", buf.as_mut_ptr(), buf.len(), || panic!("boom {}", 7)) };
        assert_eq!(status, PA_ERR_INTERNAL);
        let text = unsafe { core::ffi::CStr::from_ptr(buf.as_ptr()) }.to_str().unwrap();
        assert_eq!(text, "pa_test: internal error, a bug in pneumarm: boom 7");
    }

    /// Truncation keeps `len - 1` bytes and the NUL, never cuts a character in half, and a
    /// one-byte buffer gets only the NUL.
    #[test]
    fn messages_are_truncated_on_character_boundaries() {
        let mut buf = [1 as c_char; 5];
        unsafe { write_message(buf.as_mut_ptr(), 5, format_args!("ab\u{e9}cd")) };
        assert_eq!(buf.map(|c| c as u8), [b'a', b'b', 0xc3, 0xa9, 0]);
        let mut buf = [1 as c_char; 4];
        unsafe { write_message(buf.as_mut_ptr(), 4, format_args!("ab\u{e9}cd")) };
        assert_eq!(buf.map(|c| c as u8), [b'a', b'b', 0, 1]);
        let mut one = [1 as c_char; 1];
        unsafe { write_message(one.as_mut_ptr(), 1, format_args!("anything")) };
        assert_eq!(one[0], 0);
    }
}
