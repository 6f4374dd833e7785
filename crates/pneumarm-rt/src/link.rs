//! The protocol over any message link: the runtime's backend [`LinkIo`] and the
//! hardware-in-the-loop I/O server [`serve_link`] (with its watchdog and lossy mode), both
//! generic over a [`Transport`] that moves whole messages. UDP ([`crate::udp`]) carries one
//! message per datagram, a serial line ([`crate::serial`]) one per COBS frame; what is
//! counted, held and stopped is the same on both.

use crate::clock::{now_ns, sleep_until, stop_requested};
use crate::hal::{Hardware, HwError, Inputs, LinkStats, Outputs, ServedArm};
use crate::protocol::{self, Command, DecodeError, Header, Measurement, FLAG_SAFE, FLAG_STOP, MAX_MESSAGE};
use pneumarm_core::sim::arm::{ArmPlant, JointPlant};
use pneumarm_core::MAX_JOINTS;
use std::time::Duration;

/// Send times of our recent commands by sequence, for round-trip latency.
const SENT_RING: usize = 1024;
/// Round-trip samples kept.
const RTT_KEEP: usize = 1 << 17;

/// Moves whole protocol messages between this side and its peer, without allocating or
/// blocking in `recv`/`send`.
pub trait Transport {
    /// Opens the link (not real-time); a second call is a no-op.
    fn open(&mut self) -> Result<(), HwError>;
    /// The next whole message received into `buf`, its length; `None` when nothing more
    /// has arrived. Something that cannot be a message (a broken frame) comes back as a
    /// length the decoder refuses (0), so it is counted as corrupt.
    fn recv(&mut self, buf: &mut [u8]) -> Option<usize>;
    /// Sends one message; false if the link refused it (counted as not sent, not an error).
    fn send(&mut self, msg: &[u8]) -> bool;
    /// Waits up to `ns` for something to read; whether something came.
    fn wait(&mut self, ns: u64) -> bool;
    /// Server side: the sender of the last message received becomes the one answered.
    fn answer_last_sender(&mut self) {}
    /// The link as the operator named it (`udp://127.0.0.1:47800`, `serial:///dev/ttyACM0`).
    fn name(&self) -> String;
}

/// Waits up to `ns` for `fd` to become readable (`ppoll`, no signal mask).
pub(crate) fn wait_readable(fd: std::os::fd::RawFd, ns: u64) -> bool {
    let mut p = libc::pollfd { fd, events: libc::POLLIN, revents: 0 };
    let ts = libc::timespec { tv_sec: (ns / 1_000_000_000) as libc::time_t, tv_nsec: (ns % 1_000_000_000) as libc::c_long };
    // SAFETY: one valid pollfd, a valid timeout, no signal mask.
    unsafe { libc::ppoll(&mut p, 1, &ts, core::ptr::null()) > 0 }
}

/// Counts one decode outcome into `stats`.
pub(crate) fn count_error(stats: &mut LinkStats, e: DecodeError) {
    match e {
        DecodeError::Length(_) | DecodeError::Magic | DecodeError::Checksum => stats.corrupt += 1,
        DecodeError::Version(_) => stats.version_mismatch += 1,
        DecodeError::Kind(_) | DecodeError::Joints(_) => stats.malformed += 1,
    }
}

/// Tracks a peer's sequence numbers: newest accepted, gaps counted as lost, older ones late.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Sequence {
    last: Option<u32>,
}

impl Sequence {
    /// Whether `seq` is newer than all before; counts duplicates, late ones and gaps.
    pub(crate) fn accept(&mut self, seq: u32, stats: &mut LinkStats) -> bool {
        match self.last {
            Some(l) if seq == l => {
                stats.duplicate += 1;
                false
            }
            Some(l) if seq < l => {
                stats.late += 1;
                // A late one fills a gap counted as lost.
                stats.lost = stats.lost.saturating_sub(1);
                false
            }
            Some(l) => {
                stats.lost += u64::from(seq - l - 1);
                self.last = Some(seq);
                true
            }
            None => {
                self.last = Some(seq);
                true
            }
        }
    }
}

/// The runtime's backend over a [`Transport`] to an I/O server (`pneumarm hil-server` or a
/// lab's board): one command per `write`, the newest valid measurement per `read`.
pub struct LinkIo<T: Transport> {
    link: T,
    joints: usize,
    buf: [u8; MAX_MESSAGE + 64],
    last: Inputs,
    seq: Sequence,
    sent_seq: u32,
    last_measurement_seq: u32,
    /// The command sequence the newest accepted measurement answers.
    last_echo: u32,
    sent_at: [u64; SENT_RING],
    rtt: Vec<u64>,
    stats: LinkStats,
    /// How long `activate` waits for the server's first measurement.
    pub connect_timeout: Duration,
    /// How long `read` waits for a measurement not yet there, ns (default 300 µs).
    pub read_wait_ns: u64,
    /// Lockstep with a server in lockstep ([`ServerOptions::lockstep`]): `read` waits up to
    /// `read_wait_ns` for the measurement that answers the last command.
    pub lockstep: bool,
}

/// How long a runtime in lockstep waits for the answer to its command (ns): half the server's
/// `watchdog` (s). A reply later than that costs one held cycle, and the next command still
/// reaches the server within its watchdog; a wait as long as the watchdog let one late reply
/// (a pseudo-terminal's kernel worker ran 50 ms late at a load average of 13) trip the server
/// into its safe state, whose free-running ramp then moved the arm under the runtime.
pub fn lockstep_wait_ns(watchdog: f64) -> u64 {
    (watchdog * 0.5e9) as u64
}

impl<T: Transport> LinkIo<T> {
    /// A backend for `joints` joints over `link`.
    pub fn over(link: T, joints: usize) -> Self {
        LinkIo {
            link,
            joints,
            buf: [0; MAX_MESSAGE + 64],
            last: Inputs::default(),
            seq: Sequence::default(),
            sent_seq: 0,
            last_measurement_seq: 0,
            last_echo: 0,
            sent_at: [0; SENT_RING],
            rtt: Vec::new(),
            stats: LinkStats::default(),
            connect_timeout: Duration::from_secs(3),
            read_wait_ns: 300_000,
            lockstep: false,
        }
    }

    /// In lockstep with the server ([`ServerOptions::lockstep`]): every `read` waits up to
    /// `wait_ns` ([`lockstep_wait_ns`] of the server's watchdog) for the measurement answering
    /// the last command, so the arm's time moves by one period per command whatever either
    /// process's scheduling.
    pub fn in_lockstep(mut self, wait_ns: u64) -> Self {
        self.lockstep = true;
        self.read_wait_ns = wait_ns;
        self
    }

    /// Whether the newest measurement answers the last command sent.
    fn answered(&self) -> bool {
        self.last_echo == self.sent_seq
    }

    fn send(&mut self, now: u64, voltages: &[[f64; 2]; MAX_JOINTS], flags: u8) {
        self.sent_seq = self.sent_seq.wrapping_add(1);
        let c = Command {
            header: Header { joints: self.joints as u8, flags, sequence: self.sent_seq, echo: self.last_measurement_seq, timestamp_ns: now },
            voltages: *voltages,
        };
        let mut out = [0u8; MAX_MESSAGE];
        let len = protocol::encode_command(&c, &mut out);
        self.sent_at[self.sent_seq as usize % SENT_RING] = now;
        // A full or refused link is a lost message to the protocol, not an error of the runtime.
        if self.link.send(&out[..len]) {
            self.stats.sent += 1;
        }
    }

    /// Drains the link; the newest valid measurement goes into `self.last`. Returns whether
    /// one came, or the version a peer spoke if it was not ours.
    fn drain(&mut self, now: u64) -> (bool, Option<u8>) {
        let mut fresh = false;
        let mut version = None;
        while let Some(len) = self.link.recv(&mut self.buf) {
            self.stats.received += 1;
            match protocol::decode_measurement(&self.buf[..len], self.joints) {
                Ok(m) => {
                    if !self.seq.accept(m.header.sequence, &mut self.stats) {
                        continue;
                    }
                    self.stats.accepted += 1;
                    self.last_measurement_seq = m.header.sequence;
                    self.last.counts = m.counts;
                    self.last.pressures = m.pressures;
                    self.last.io_safe = m.header.flags & FLAG_SAFE != 0;
                    fresh = true;
                    let echo = m.header.echo;
                    self.last_echo = echo;
                    let sent = self.sent_at[echo as usize % SENT_RING];
                    if echo != 0 && echo <= self.sent_seq && self.sent_seq - echo < SENT_RING as u32 && sent > 0 && self.rtt.len() < self.rtt.capacity() {
                        self.rtt.push(now.saturating_sub(sent));
                        self.stats.round_trips += 1;
                    }
                }
                Err(e) => {
                    if let DecodeError::Version(v) = e {
                        version = Some(v);
                    }
                    count_error(&mut self.stats, e);
                }
            }
        }
        (fresh, version)
    }
}

impl<T: Transport> Hardware for LinkIo<T> {
    fn configure(&mut self) -> Result<(), HwError> {
        self.link.open()?;
        self.rtt = Vec::with_capacity(RTT_KEEP);
        Ok(())
    }

    /// Sends stop-flagged neutral commands (the server stays safe) until the server's first
    /// measurement comes; refuses a server of another protocol version.
    fn activate(&mut self) -> Result<(), HwError> {
        let t0 = now_ns();
        let zero = [[0.0; 2]; MAX_JOINTS];
        loop {
            let now = now_ns();
            self.send(now, &zero, FLAG_STOP);
            std::thread::sleep(Duration::from_millis(2));
            let (fresh, version) = self.drain(now_ns());
            if let Some(v) = version {
                return Err(HwError(format!(
                    "{}: the I/O server speaks protocol version {v}, this runtime version {}: refused",
                    self.link.name(),
                    protocol::VERSION
                )));
            }
            if fresh {
                return Ok(());
            }
            if now - t0 > self.connect_timeout.as_nanos() as u64 {
                return Err(HwError(format!("{}: no measurement from the I/O server within {:?}", self.link.name(), self.connect_timeout)));
            }
            if stop_requested() {
                return Err(HwError("stopped before the I/O server answered".into()));
            }
        }
    }

    /// Waits up to [`read_wait_ns`](Self::read_wait_ns) for a measurement when none is
    /// there yet: the server's period runs on its own clock, so a reading due now may be a
    /// little late.
    fn read(&mut self, now_ns: u64, inputs: &mut Inputs) -> Result<(), HwError> {
        let (mut fresh, _) = self.drain(now_ns);
        if self.lockstep {
            let until = now_ns + self.read_wait_ns;
            fresh = self.answered();
            while !fresh {
                let t = crate::clock::now_ns();
                if t >= until {
                    break;
                }
                if self.link.wait(until - t) {
                    self.drain(crate::clock::now_ns());
                    fresh = self.answered();
                }
            }
        } else if !fresh && self.read_wait_ns > 0 && self.link.wait(self.read_wait_ns) {
            fresh = self.drain(crate::clock::now_ns()).0;
        }
        if !fresh {
            self.stats.stale_cycles += 1;
        }
        *inputs = Inputs { fresh, ..self.last };
        Ok(())
    }

    fn write(&mut self, now_ns: u64, outputs: &Outputs) -> Result<(), HwError> {
        self.send(now_ns, &outputs.voltages, if outputs.stop { FLAG_STOP } else { 0 });
        Ok(())
    }

    fn deactivate(&mut self) -> Result<(), HwError> {
        let zero = [[0.0; 2]; MAX_JOINTS];
        for _ in 0..3 {
            self.send(now_ns(), &zero, FLAG_STOP);
        }
        Ok(())
    }

    fn round_trips(&self, out: &mut [u64]) -> usize {
        let n = out.len().min(self.rtt.len());
        out[..n].copy_from_slice(&self.rtt[..n]);
        n
    }

    fn link(&self) -> LinkStats {
        self.stats
    }
}

/// Fault injection of the HIL server, each a probability per datagram in [0, 1].
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Lossy {
    /// Datagram dropped.
    pub drop: f64,
    /// Datagram held back `delay_periods` periods.
    pub delay: f64,
    /// Datagram sent twice.
    pub duplicate: f64,
    /// One byte of the datagram flipped.
    pub corrupt: f64,
    /// How long a delayed datagram is held, periods.
    pub delay_periods: u32,
    /// Stop answering altogether after this many seconds (link cut); 0 never.
    pub cut_after: f64,
}

/// xorshift64*: a small deterministic generator for fault injection.
#[derive(Debug, Clone, Copy)]
struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// What the server counted.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct ServerStats {
    /// Periods run.
    pub periods: u64,
    /// Periods at or past the next deadline when done.
    pub overruns: u64,
    /// Commands received and their faults.
    pub link: LinkStats,
    /// Datagrams the lossy mode dropped, delayed, duplicated, corrupted.
    pub injected_drop: u64,
    /// See `injected_drop`.
    pub injected_delay: u64,
    /// See `injected_drop`.
    pub injected_duplicate: u64,
    /// See `injected_drop`.
    pub injected_corrupt: u64,
    /// Times the watchdog sent the arm to its safe state.
    pub watchdog_trips: u64,
    /// Periods spent in the safe state after the arm had started.
    pub safe_periods: u64,
    /// Stop commands received.
    pub stops: u64,
}

/// The HIL server's settings.
#[derive(Debug, Clone)]
pub struct ServerOptions {
    /// Address to listen on (the UDP server, [`crate::udp::serve`]).
    pub bind: String,
    /// Period, s.
    pub period: f64,
    /// Watchdog: safe state after this long without a valid command, s.
    pub watchdog: f64,
    /// Ramp to the safe voltages over this long, s.
    pub ramp_time: f64,
    /// Fault injection.
    pub lossy: Lossy,
    /// Seed of the fault injection.
    pub seed: u64,
    /// Stop after this long, s (0: until SIGINT/SIGTERM).
    pub duration: f64,
    /// Stop once a runtime has sent its stop and the arm is safe.
    pub exit_on_stop: bool,
    /// Lockstep (as simulators' synchronous modes): while the arm runs, a period begins when
    /// the runtime's next command comes (or the watchdog ends), not on the server's clock,
    /// and ends with the measurement that answers it. The arm's time then moves exactly one
    /// period per command, as in the in-process simulation, however either process is
    /// scheduled; before the first command and in the safe state the server runs on its
    /// clock. For a deterministic run over a real link. With the lossy mode a lost reply
    /// holds the runtime for its wait ([`LinkIo::in_lockstep`]), so the command-line tools
    /// refuse the two together ([`Lossy::is_lossless`]); a test may give the runtime a short
    /// wait and have losses that are the seed's alone, not the machine's scheduling.
    pub lockstep: bool,
}

/// Voltages of each joint's safe state: both valves at the pressure P0 (ΔP = 0), motors 0 V.
pub fn safe_voltages(plant: &ArmPlant) -> [[f64; 2]; MAX_JOINTS] {
    core::array::from_fn(|i| {
        if i >= plant.joints() {
            return [0.0; 2];
        }
        match plant.joint(i) {
            JointPlant::Pma(p) => p.voltages(0.0),
            JointPlant::Motor(_) => [0.0; 2],
        }
    })
}

impl Lossy {
    /// No fault injected.
    pub fn is_lossless(&self) -> bool {
        self.drop == 0.0 && self.delay == 0.0 && self.duplicate == 0.0 && self.corrupt == 0.0 && self.cut_after == 0.0
    }
}

/// The line the command-line tools give for `--lockstep` with a lossy mode.
pub const LOCKSTEP_LOSSY: &str = "--lockstep serves a lossless link: no --drop, --delay, --duplicate, --corrupt or --cut-after with it";

/// A datagram held back by the lossy mode.
#[derive(Clone, Copy)]
struct Held {
    due: u64,
    len: usize,
    bytes: [u8; MAX_MESSAGE],
}

/// Runs the simulated arm `io` (the decoupled [`crate::hal::SimIo`] or MuJoCo's
/// [`crate::external::ExternalIo`]) behind the protocol on `link` at `opts.period` on absolute
/// deadlines until the duration ends, a signal arrives or (with `exit_on_stop`) the runtime
/// stops. Before the first command the arm is held still (as on its brakes); without a valid
/// command for `watchdog` it ramps to [`safe_voltages`]. Measurements go out only once a
/// command (or a message of another version, to be refused by its sender) has come in.
pub fn serve_link(mut io: impl ServedArm, link: &mut impl Transport, opts: &ServerOptions) -> Result<ServerStats, HwError> {
    link.open()?;
    let n = io.plant().joints();
    let period_ns = (opts.period * 1e9) as u64;
    let watchdog_ns = (opts.watchdog * 1e9) as u64;
    let ramp_step = 1.0 / (opts.ramp_time / opts.period).max(1.0);
    let safe = safe_voltages(io.plant());
    let mut stats = ServerStats::default();
    let mut rng = Rng(opts.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
    let mut buf = [0u8; MAX_MESSAGE + 64];
    let mut inputs = Inputs::default();
    let mut peer = false;
    let mut seq = Sequence::default();
    let mut command = safe;
    let mut applied = safe;
    let mut from = safe;
    let mut progress = 1.0;
    let mut last_valid = 0u64;
    let mut started = false;
    let mut safe_state = true;
    let mut stopped_by_peer = false;
    let mut out_seq = 0u32;
    let mut last_cmd_seq = 0u32;
    let mut held: Vec<Held> = Vec::with_capacity(64);
    let t0 = now_ns();
    let mut next = t0 + period_ns;
    let cut_ns = (opts.lossy.cut_after * 1e9) as u64;
    loop {
        let waiting = opts.lockstep && started && !safe_state;
        if waiting {
            let (t, until) = (now_ns(), last_valid + watchdog_ns);
            if t < until {
                link.wait(until - t);
            }
        } else {
            sleep_until(next);
        }
        let now = now_ns();
        let cut = cut_ns > 0 && started && now - t0 > cut_ns;
        // In lockstep one command per period: the next one waits in the link for its own.
        let mut took = false;
        while !(waiting && took) {
            let Some(len) = link.recv(&mut buf) else { break };
            if cut || rng.uniform() < opts.lossy.drop {
                stats.injected_drop += u64::from(!cut);
                continue;
            }
            stats.link.received += 1;
            match protocol::decode_command(&buf[..len], n) {
                Ok(c) => {
                    if !seq.accept(c.header.sequence, &mut stats.link) {
                        continue;
                    }
                    stats.link.accepted += 1;
                    took = true;
                    peer = true;
                    link.answer_last_sender();
                    last_cmd_seq = c.header.sequence;
                    last_valid = now;
                    if c.header.flags & FLAG_STOP != 0 {
                        if started && !safe_state {
                            stats.stops += 1;
                        }
                        stopped_by_peer = started;
                        safe_state = true;
                        command = safe;
                    } else if c.voltages[..n].iter().flatten().all(|v| v.is_finite()) {
                        started = true;
                        safe_state = false;
                        stopped_by_peer = false;
                        command = c.voltages;
                    } else {
                        stats.link.malformed += 1;
                    }
                }
                Err(DecodeError::Version(_)) => {
                    stats.link.version_mismatch += 1;
                    // Answer with our version so the runtime can refuse with a clear message.
                    peer = true;
                    link.answer_last_sender();
                }
                Err(e) => count_error(&mut stats.link, e),
            }
        }
        let ended = |now: u64| stop_requested() || (opts.duration > 0.0 && now - t0 >= (opts.duration * 1e9) as u64);
        if waiting && !took && now.saturating_sub(last_valid) <= watchdog_ns {
            if ended(now) {
                return Ok(stats);
            }
            continue;
        }
        if started && !safe_state && now.saturating_sub(last_valid) > watchdog_ns {
            safe_state = true;
            stats.watchdog_trips += 1;
        }
        if safe_state {
            // A linear ramp from where the trip found the voltages, never a jump.
            if progress == 0.0 {
                from = applied;
            }
            progress = (progress + ramp_step).min(1.0);
            for i in 0..n {
                for s in 0..2 {
                    applied[i][s] = from[i][s] + (safe[i][s] - from[i][s]) * progress;
                }
            }
            if started {
                stats.safe_periods += 1;
            }
        } else {
            progress = 0.0;
            applied = command;
        }
        if started {
            io.drive(&applied);
        }
        io.sense(&mut inputs);
        stats.periods += 1;
        if peer && !cut {
            out_seq = out_seq.wrapping_add(1);
            let m = Measurement {
                header: Header { joints: n as u8, flags: if safe_state { FLAG_SAFE } else { 0 }, sequence: out_seq, echo: last_cmd_seq, timestamp_ns: now },
                counts: inputs.counts,
                pressures: inputs.pressures,
            };
            let mut out = [0u8; MAX_MESSAGE];
            let len = protocol::encode_measurement(&m, &mut out);
            let l = &opts.lossy;
            if rng.uniform() < l.drop {
                stats.injected_drop += 1;
            } else {
                if rng.uniform() < l.corrupt {
                    let at = (rng.uniform() * len as f64) as usize % len;
                    out[at] ^= 1 << ((rng.uniform() * 8.0) as u32 % 8);
                    stats.injected_corrupt += 1;
                }
                if rng.uniform() < l.delay && held.len() < held.capacity() {
                    held.push(Held { due: now + u64::from(l.delay_periods.max(1)) * period_ns, len, bytes: out });
                    stats.injected_delay += 1;
                } else {
                    stats.link.sent += u64::from(link.send(&out[..len]));
                    if rng.uniform() < l.duplicate {
                        link.send(&out[..len]);
                        stats.injected_duplicate += 1;
                    }
                }
            }
            let mut k = 0;
            while k < held.len() {
                if held[k].due <= now {
                    let h = held.swap_remove(k);
                    stats.link.sent += u64::from(link.send(&h.bytes[..h.len]));
                } else {
                    k += 1;
                }
            }
        }
        let done_stop = opts.exit_on_stop && stopped_by_peer && progress >= 1.0;
        if done_stop || ended(now) {
            return Ok(stats);
        }
        let after = now_ns();
        if opts.lockstep && started && !safe_state {
            next = after + period_ns;
            continue;
        }
        next += period_ns;
        if after >= next {
            stats.overruns += 1;
            while next <= after {
                next += period_ns;
            }
        }
    }
}
