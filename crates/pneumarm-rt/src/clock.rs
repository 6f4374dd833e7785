//! The monotonic clock, sleeping to absolute deadlines, real-time priority and memory locking.

/// Nanoseconds on `CLOCK_MONOTONIC`.
#[inline]
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid out-pointer; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleeps until `deadline_ns` on `CLOCK_MONOTONIC` (`clock_nanosleep` with `TIMER_ABSTIME`:
/// an absolute deadline, so a late wake-up does not push the next one back); returns at once
/// if it has passed. Restarts after a signal.
#[inline]
pub fn sleep_until(deadline_ns: u64) {
    let ts = libc::timespec { tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t, tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long };
    loop {
        // SAFETY: `ts` is valid; a null remainder is allowed with TIMER_ABSTIME.
        let r = unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, core::ptr::null_mut()) };
        if r != libc::EINTR {
            return;
        }
    }
}

/// What the process got of real-time scheduling.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Realtime {
    /// SCHED_FIFO at this priority, if granted.
    pub fifo_priority: Option<i32>,
    /// Whether `mlockall(MCL_CURRENT | MCL_FUTURE)` succeeded.
    pub memory_locked: bool,
    /// One line per refusal, for the operator.
    pub warnings: Vec<String>,
}

/// Asks for SCHED_FIFO at `priority` (1-99) for the calling thread and locks all memory;
/// where the system refuses (no CAP_SYS_NICE / RLIMIT_RTPRIO, RLIMIT_MEMLOCK) says so in
/// `warnings` and goes on. `priority` 0 asks for neither.
pub fn request_realtime(priority: i32) -> Realtime {
    let mut out = Realtime::default();
    if priority == 0 {
        return out;
    }
    let param = libc::sched_param { sched_priority: priority };
    // SAFETY: plain syscalls on the calling thread with a valid parameter struct.
    let fifo = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if fifo == 0 {
        out.fifo_priority = Some(priority);
    } else {
        out.warnings.push(format!("warning: SCHED_FIFO priority {priority} refused ({}); running at normal priority", std::io::Error::from_raw_os_error(fifo)));
    }
    // SAFETY: as above.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
        out.memory_locked = true;
    } else {
        out.warnings.push(format!("warning: mlockall refused ({}); pages may fault during the cycle", std::io::Error::last_os_error()));
    }
    out
}

static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, std::sync::atomic::Ordering::SeqCst);
}

/// Installs SIGINT and SIGTERM handlers that only raise the stop flag (async-signal-safe).
pub fn install_stop_handlers() {
    // SAFETY: the handler only stores to an atomic.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
}

/// Runs `f` with [`install_stop_handlers`]'s handlers, the stop flag cleared first, and puts
/// back the SIGINT and SIGTERM handlers that were there: for a server run inside a host
/// process (`pneumarm-py`'s MuJoCo HIL server inside Python), whose own handlers must work
/// again afterwards. A stop that came during `f` ends `f` and is not passed on.
pub fn with_stop_handlers<R>(f: impl FnOnce() -> R) -> R {
    // SAFETY: `sigaction` with valid out-pointers; zeroed `sigaction` structs are valid.
    let mut old: [libc::sigaction; 2] = unsafe { core::mem::zeroed() };
    for (sig, o) in [libc::SIGINT, libc::SIGTERM].into_iter().zip(old.iter_mut()) {
        // SAFETY: a null new action only reads the current one.
        unsafe { libc::sigaction(sig, core::ptr::null(), o) };
    }
    STOP.store(false, std::sync::atomic::Ordering::SeqCst);
    install_stop_handlers();
    let out = f();
    for (sig, o) in [libc::SIGINT, libc::SIGTERM].into_iter().zip(old.iter()) {
        // SAFETY: restores an action read above.
        unsafe { libc::sigaction(sig, o, core::ptr::null_mut()) };
    }
    STOP.store(false, std::sync::atomic::Ordering::SeqCst);
    out
}

/// Whether SIGINT or SIGTERM has arrived.
#[inline]
pub fn stop_requested() -> bool {
    STOP.load(std::sync::atomic::Ordering::Relaxed)
}
