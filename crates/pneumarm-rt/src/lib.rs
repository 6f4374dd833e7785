//! # pneumarm-rt
//!
//! The real-time runtime of pneumarm (docs/runtime.md): the core's joint controllers at a
//! fixed period on absolute deadlines over a hardware abstraction in ros2_control's style,
//! a UDP protocol and hardware-in-the-loop server, and a crash-safe MCAP log. `std` is fine
//! here; the core it runs stays `no_std`.
//!
//! | module | what |
//! |---|---|
//! | [`spec`] | the resolved arm (JSON written by the Python side) into core objects |
//! | [`hal`] | the [`Hardware`](hal::Hardware) trait and the in-process simulated arm |
//! | [`protocol`] | the versioned, CRC-32-checked UDP messages |
//! | [`external`] | the simulated arm under another simulator's rigid-body dynamics (MuJoCo) |
//! | [`link`] | the protocol over any message link: backend, HIL server, watchdog, lossy mode |
//! | [`udp`] | that link over UDP datagrams |
//! | [`serial`] | that link over a serial line (COBS frames), and pseudo-terminals for tests |
//! | [`rt`] | the cycle, the command guard, timing statistics |
//! | [`log`] | the MCAP log |
//! | [`clock`] | monotonic clock, absolute sleeps, SCHED_FIFO, mlockall, signals |

#![deny(missing_docs)]
#![allow(clippy::needless_range_loop)] // per-joint index loops over fixed arrays

pub mod clock;
pub mod external;
pub mod hal;
pub mod link;
pub mod log;
pub mod protocol;
pub mod rt;
pub mod serial;
pub mod spec;
pub mod udp;
