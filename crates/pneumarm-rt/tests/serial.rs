//! The serial line: COBS framing against the published examples (Cheshire & Baker's paper,
//! as Wikipedia lists them) and a bytewise encoder written here, a hand-built protocol
//! message through a real pseudo-terminal, resynchronisation after torn and corrupted
//! frames, a million random byte streams through the deframer, and the runtime tracking the
//! HIL server over a pseudo-terminal pair as it does in-process, through a lossy and a cut
//! line.

mod common;

use common::wire::{command_bytes, Rng};
use pneumarm_core::safety::supervisor::Mode as SupervisorMode;
use pneumarm_rt::hal::{Hardware, SimIo};
use pneumarm_rt::link::Transport;
use pneumarm_rt::protocol::{self, Header, MAX_MESSAGE};
use pneumarm_rt::rt::{self, Options, Outcome};
use pneumarm_rt::serial::{self, encode_frame, Deframer, SerialIo, SerialLink, MAX_ENCODED, MAX_FRAME};
use pneumarm_rt::udp::{Lossy, ServerOptions, ServerStats};
use std::io::{Read, Write};
use std::sync::{mpsc, Mutex};

/// One real-time run at a time (the machine is shared).
static SERIAL_RUNS: Mutex<()> = Mutex::new(());

/// COBS by its definition, byte by byte: each zero-free run of up to 254 bytes is preceded
/// by its length + 1; a zero ends a run (and is dropped), a full run of 254 does not, and a
/// full run at the very end needs no code after it.
fn cobs_reference(data: &[u8]) -> Vec<u8> {
    let mut out = vec![0u8];
    let mut code_at = 0;
    let mut open = true;
    for (k, &b) in data.iter().enumerate() {
        if b == 0 {
            out[code_at] = (out.len() - code_at) as u8;
            code_at = out.len();
            out.push(0);
        } else {
            out.push(b);
            if out.len() - code_at == 255 {
                out[code_at] = 255;
                if k + 1 < data.len() {
                    code_at = out.len();
                    out.push(0);
                } else {
                    open = false;
                }
            }
        }
    }
    if open {
        out[code_at] = (out.len() - code_at) as u8;
    }
    out.push(0);
    out
}

/// The examples every COBS description gives, frames with their terminating zero.
fn published_examples() -> Vec<(Vec<u8>, Vec<u8>)> {
    let run254: Vec<u8> = (1..=254).collect();
    let mut run254_enc = vec![0xFF];
    run254_enc.extend_from_slice(&run254);
    run254_enc.push(0);
    let run255: Vec<u8> = (1..=255).collect();
    let mut run255_enc = vec![0xFF];
    run255_enc.extend(1..=254u8);
    run255_enc.extend_from_slice(&[0x02, 0xFF, 0x00]);
    let from0: Vec<u8> = (0..=254).collect();
    let mut from0_enc = vec![0x01, 0xFF];
    from0_enc.extend(1..=254u8);
    from0_enc.push(0);
    vec![
        (vec![0x00], vec![0x01, 0x01, 0x00]),
        (vec![0x00, 0x00], vec![0x01, 0x01, 0x01, 0x00]),
        (vec![0x00, 0x11, 0x00], vec![0x01, 0x02, 0x11, 0x01, 0x00]),
        (vec![0x11, 0x22, 0x00, 0x33], vec![0x03, 0x11, 0x22, 0x02, 0x33, 0x00]),
        (vec![0x11, 0x22, 0x33, 0x44], vec![0x05, 0x11, 0x22, 0x33, 0x44, 0x00]),
        (vec![0x11, 0x00, 0x00, 0x00], vec![0x02, 0x11, 0x01, 0x01, 0x01, 0x00]),
        (run254, run254_enc),
        (from0, from0_enc),
        (run255, run255_enc),
    ]
}

/// The same command as it goes on the wire, COBS written out by hand: every zero of the
/// message replaced by the distance to the next one, then the frame's zero.
fn command_frame() -> Vec<u8> {
    let crc = crc32fast::hash(&command_bytes()[..40]).to_le_bytes();
    assert!(crc.iter().all(|b| *b != 0), "the hand encoding below assumes a CRC without zeros");
    let mut f = vec![0x08, b'P', b'N', b'A', b'R', 1, 1, 1]; // code 8: seven bytes, then a zero (flags)
    f.extend_from_slice(&[0x02, 7, 0x01, 0x01, 0x02, 5, 0x01, 0x01]); // zero, 7, 0, 0, 0, 5, 0, 0
    f.extend_from_slice(&[0x01, 0x04, 0xE1, 0xF5, 0x05, 0x01, 0x01, 0x01]); // zero, E1 F5 05, 0, 0, 0
    f.extend_from_slice(&[0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x03, 0x14, 0x40]); // 5.0: six zeros, 0x14 0x40, a zero
    f.extend_from_slice(&[0x01, 0x01, 0x01, 0x01, 0x01]); // 2.5: five more zeros
    f.extend_from_slice(&[0x07, 0x04, 0x40]); // 0x04 0x40 and the CRC: a zero-free run of six to the end
    f.extend_from_slice(&crc);
    f.push(0);
    f
}

fn deframe_all(stream: &[u8]) -> Vec<Vec<u8>> {
    let mut d = Deframer::default();
    let mut out = [0u8; MAX_ENCODED];
    let mut frames = Vec::new();
    for &b in stream {
        if let Some(n) = d.push(b, &mut out) {
            frames.push(out[..n].to_vec());
        }
    }
    frames
}

#[test]
fn the_reference_encoder_gives_the_published_examples() {
    for (data, frame) in published_examples() {
        assert_eq!(cobs_reference(&data), frame, "{data:02x?}");
    }
}

#[test]
fn frames_are_the_published_encodings_and_decode_back() {
    for (data, frame) in published_examples() {
        let mut out = [0u8; 400];
        let n = encode_frame(&data, &mut out);
        assert_eq!(&out[..n], &frame[..], "{data:02x?}");
        if data.len() <= MAX_MESSAGE {
            assert_eq!(deframe_all(&frame), vec![data]);
        }
    }
}

/// Random messages of every length up to the longest, zeros frequent: the framer's output is
/// the reference encoding, and decodes back.
#[test]
fn frames_match_the_reference_encoder() {
    let mut rng = Rng(42);
    for len in 0..=MAX_MESSAGE {
        for _ in 0..20 {
            let data: Vec<u8> = (0..len).map(|_| { let r = rng.next(); if r % 4 == 0 { 0 } else { (r >> 8) as u8 } }).collect();
            let mut out = [0u8; MAX_FRAME];
            let n = encode_frame(&data, &mut out);
            assert_eq!(&out[..n], &cobs_reference(&data)[..], "{data:02x?}");
            if len > 0 {
                assert_eq!(deframe_all(&out[..n]), vec![data]);
            }
        }
    }
}

#[test]
fn a_command_frame_is_the_hand_encoded_bytes() {
    let mut out = [0u8; MAX_FRAME];
    let n = encode_frame(&command_bytes(), &mut out);
    assert_eq!(&out[..n], &command_frame()[..]);
    assert_eq!(deframe_all(&command_frame()), vec![command_bytes()]);
    assert!(out[..n - 1].iter().all(|b| *b != 0), "a frame's only zero is its last byte");
}

/// Joining mid-stream, a torn frame, a frame with a byte flipped, leading zeros: at most one
/// refused message for each, and the next whole frame decodes.
#[test]
fn the_deframer_resynchronises_at_the_next_zero() {
    let frame = command_frame();
    let mut stream = frame[17..].to_vec(); // joined mid-frame
    stream.extend_from_slice(&frame[..20]); // torn: the sender lost the rest
    stream.push(0); // its resynchronising zero
    stream.extend_from_slice(&frame);
    let mut flipped = frame.clone();
    flipped[30] ^= 0x10;
    stream.extend_from_slice(&flipped);
    stream.extend_from_slice(&[0, 0, 0]);
    stream.extend_from_slice(&frame);
    let frames = deframe_all(&stream);
    assert_eq!(frames.len(), 5, "{frames:02x?}");
    let ok: Vec<bool> = frames.iter().map(|f| protocol::decode_command(f, 1).is_ok()).collect();
    assert_eq!(ok, [false, false, true, false, true]);
    assert_eq!(frames[2], command_bytes());
    // A frame longer than any message is refused whole, and the next one is read.
    let mut long = vec![1u8; 3 * MAX_ENCODED];
    long.push(0);
    long.extend_from_slice(&frame);
    assert_eq!(deframe_all(&long), vec![vec![], command_bytes()]);
}

/// A million random byte streams (zeros frequent, a valid frame mixed in every fourth) fed
/// through one deframer: no panic, no message longer than the longest encoding, and every
/// valid frame that follows a zero comes out whole.
#[test]
fn a_million_random_streams_never_panic_and_valid_frames_survive() {
    let mut rng = Rng(0x5EED_0F_C0B5);
    let mut d = Deframer::default();
    let mut out = [0u8; MAX_ENCODED];
    let frame = command_frame();
    let (mut planted, mut recovered) = (0u64, 0u64);
    for i in 0..1_000_000u32 {
        let len = (rng.next() % 48) as usize;
        for _ in 0..len {
            let r = rng.next();
            let b = if r % 5 == 0 { 0 } else { (r >> 8) as u8 };
            if let Some(n) = d.push(b, &mut out) {
                assert!(n <= MAX_ENCODED);
                let _ = protocol::decode_command(&out[..n], 1);
                let _ = protocol::decode_measurement(&out[..n], 1);
            }
        }
        if i % 4 == 0 {
            d.push(0, &mut out);
            planted += 1;
            for &b in &frame {
                if let Some(n) = d.push(b, &mut out) {
                    recovered += u64::from(out[..n] == command_bytes()[..]);
                }
            }
        }
    }
    assert_eq!(recovered, planted);
}

/// The hand-built frame written into a real pseudo-terminal comes out of the link as the
/// message, and a message sent on the link arrives as its frame: the tty is raw (no echo, no
/// CR/LF translation of the 0x0A/0x0D bytes a message may hold).
#[test]
fn a_pty_carries_frames_byte_exact() {
    let (mut master, path) = SerialLink::pty().unwrap();
    let mut slave = std::fs::OpenOptions::new().read(true).write(true).open(&path).unwrap();
    // Through the tty's line discipline, as a board's bytes come.
    let mut msg = command_bytes();
    msg[16] = 0x0A; // a newline and a carriage return in the timestamp
    msg[17] = 0x0D;
    let crc = crc32fast::hash(&msg[..40]);
    msg[40..].copy_from_slice(&crc.to_le_bytes());
    let mut frame = [0u8; MAX_FRAME];
    let n = encode_frame(&msg, &mut frame);
    slave.write_all(&frame[..n]).unwrap();
    let mut buf = [0u8; MAX_MESSAGE + 64];
    let mut got = None;
    for _ in 0..100 {
        if let Some(len) = master.recv(&mut buf) {
            got = Some(buf[..len].to_vec());
            break;
        }
        master.wait(10_000_000);
    }
    assert_eq!(got.as_deref(), Some(&msg[..]));
    assert!(master.send(&msg));
    let mut back = vec![0u8; n];
    slave.read_exact(&mut back).unwrap();
    assert_eq!(&back[..], &frame[..n]);
}

#[test]
fn an_unopenable_or_unknown_device_is_one_clear_error() {
    let e = SerialIo::open("/nonexistent/ttyX", 115_200, 1).err().unwrap();
    assert!(e.0.contains("serial:///nonexistent/ttyX") && e.0.contains("cannot open"), "{e}");
    let e = SerialIo::open("/dev/null", 115_200, 1).err().unwrap();
    assert!(e.0.contains("not a serial device"), "{e}");
    let e = SerialIo::open("/dev/null", 12345, 1).err().unwrap();
    assert!(e.0.contains("baud 12345") && e.0.contains("115200"), "{e}");
}

fn serve_pty(arm: &pneumarm_rt::spec::Arm, lossy: Lossy, duration: f64, lockstep: bool) -> (String, std::thread::JoinHandle<ServerStats>) {
    let io = SimIo::new(arm.plant, &arm.initial_angles, arm.seed);
    let opts = ServerOptions {
        bind: String::new(),
        period: arm.period,
        watchdog: arm.runtime.watchdog,
        ramp_time: arm.runtime.stop_ramp_time,
        lossy,
        seed: 5,
        duration,
        exit_on_stop: true,
        lockstep,
    };
    let (tx, rx) = mpsc::channel();
    let h = std::thread::spawn(move || serial::serve(io, &opts, "pty", serial::DEFAULT_BAUD, |p| tx.send(p.to_string()).unwrap()).unwrap());
    (rx.recv().unwrap(), h)
}

fn run_serial(arm: &pneumarm_rt::spec::Arm, lossy: Lossy, duration: f64) -> (rt::Summary, Vec<rt::Record>, ServerStats) {
    run_serial_in(arm, lossy, duration, false)
}

/// [`run_serial`], the server and the runtime in lockstep if `lockstep` (the runtime waiting
/// up to the watchdog for each reply).
fn run_serial_in(arm: &pneumarm_rt::spec::Arm, lossy: Lossy, duration: f64, lockstep: bool) -> (rt::Summary, Vec<rt::Record>, ServerStats) {
    let _one = SERIAL_RUNS.lock().unwrap_or_else(|e| e.into_inner());
    let (path, h) = serve_pty(arm, lossy, duration, lockstep);
    let io = SerialIo::open(&path, serial::DEFAULT_BAUD, arm.n).unwrap();
    let mut io = if lockstep { io.in_lockstep(pneumarm_rt::link::lockstep_wait_ns(arm.runtime.watchdog)) } else { io };
    let (tx, logger) = common::collector();
    let s = rt::run(arm, &mut io, &Options { io: "serial".into(), ..Options::default() }, Some(tx)).unwrap();
    let (records, _) = logger.join().unwrap();
    (s, records, h.join().unwrap())
}

/// Cycles the tracking tests hold a command: a pseudo-terminal delivers bytes through a
/// kernel worker (the tty flip buffer, as a USB serial adapter does), and on this shared
/// machine at a load average of ~15 that worker ran up to 20 ms late (measured: median
/// 0.1 ms, p99 4.5 ms); UDP on loopback is delivered within `sendto`. The default 20 cycles
/// would turn the machine's scheduling into link losses; the cut-line test keeps 20.
const PTY_HOLD: u32 = 100;

/// The server's watchdog (s) of the lockstep tracking test: the pty's worker, late by up to
/// 50 ms at a load average of 13, must not trip it, since what the test checks is the line's
/// data path (a safe-state ramp running free would move the arm under the runtime). The
/// watchdog itself is the cut-line test's.
const PTY_WATCHDOG: f64 = 0.25;

/// Over the pseudo-terminal pair, in lockstep, each joint's worst error stays within 5° and
/// its RMS error within 2° of the in-process run's, nothing is corrupt on a clean line, and
/// the runtime's stop reaches the server. In lockstep because a pty delivers bytes through a
/// kernel worker (the tty flip buffer, as a USB serial adapter does), which on this loaded
/// machine ran up to 20 ms late: free-running, the arm then moved under a held command (at a
/// load average of 11-16 the shoulder's worst error 1.4-3.6° against 0.17° in-process) and
/// one run in several ended in a safe stop (a measurement jump after a long gap, refused by
/// the supervisor; a fresh-clone run at cycle 945). In lockstep the arm waits for the line,
/// so what is left is the encoder noise's realisation (the server reads its encoders while
/// it waits for the first command). A wrong count or voltage map, or a lost reference,
/// costs tens of degrees. The free-running line is the lossy and cut-line tests'.
#[test]
fn serial_tracks_like_the_in_process_simulation() {
    let arm = common::arm_with(2000, |s| {
        s.runtime.hold_cycles = PTY_HOLD;
        s.runtime.watchdog = PTY_WATCHDOG;
    });
    let sim_records = {
        let _one = SERIAL_RUNS.lock().unwrap_or_else(|e| e.into_inner());
        let mut io = SimIo::new(arm.plant, &arm.initial_angles, arm.seed);
        let (tx, logger) = common::collector();
        rt::run(&arm, &mut io, &Options::default(), Some(tx)).unwrap();
        logger.join().unwrap().0
    };
    let (s, records, stats) = run_serial_in(&arm, Lossy::default(), 30.0, true);
    let tracked = match &s.outcome {
        Outcome::Completed => {
            assert_eq!(records.len(), 2000);
            assert!(s.link.accepted > 1000, "{:?}", s.link);
            2000
        }
        Outcome::SafeStop(reason) => {
            let last = records.last().unwrap();
            assert!(last.supervisor[..arm.n].iter().all(|m| *m == SupervisorMode::SafeStop), "{reason}");
            s.safe_stop_cycle.unwrap() as usize
        }
    };
    assert!(tracked >= 1000, "{:?} at cycle {tracked}", s.outcome);
    let (sim, ser) = (common::max_errors(&sim_records[..tracked], arm.n), common::max_errors(&records[..tracked], arm.n));
    let (sim_rms, ser_rms) = (common::rms_errors(&sim_records[..tracked], arm.n), common::rms_errors(&records[..tracked], arm.n));
    for i in 0..arm.n {
        assert!(ser[i] <= sim[i] + 5f64.to_radians(), "joint {i}: serial {} vs sim {} rad", ser[i], sim[i]);
        assert!(ser_rms[i] <= sim_rms[i] + 2f64.to_radians(), "joint {i}: RMS serial {} vs sim {} rad", ser_rms[i], sim_rms[i]);
    }
    assert_eq!((s.link.corrupt, s.link.malformed, stats.link.corrupt), (0, 0, 0));
    assert!(s.link.round_trips > 500, "{:?}", s.link);
    assert_eq!(stats.stops, 1, "the runtime's stop reached the server");
}

/// 5 % of the server's messages dropped, corrupted, duplicated and delayed: every kind
/// counted on the runtime's side (corrupted ones by the CRC inside the frame), and the run
/// ends safely: completed, or (when the pty's delays on this loaded machine stack on the
/// losses into a jump the supervisor refuses) stopped with every joint's supervisor in its
/// safe stop. Over UDP the same run completes (tests/hil.rs).
#[test]
fn a_lossy_line_is_counted_and_ends_safely() {
    let arm = common::arm_with(1500, |s| s.runtime.hold_cycles = PTY_HOLD);
    let lossy = Lossy { drop: 0.05, delay: 0.05, duplicate: 0.05, corrupt: 0.05, delay_periods: 3, cut_after: 0.0 };
    let (s, records, stats) = run_serial(&arm, lossy, 10.0);
    let l = s.link;
    assert!(l.corrupt > 0 && l.duplicate > 0 && l.late > 0 && l.lost > 0 && l.stale_cycles > 0, "{l:?}");
    assert!(stats.injected_corrupt > 0 && s.holding_cycles > 0);
    match &s.outcome {
        Outcome::Completed => assert_eq!(records.len(), 1500),
        Outcome::SafeStop(_) => {
            let last = records.last().unwrap();
            assert!(last.supervisor[..arm.n].iter().all(|m| *m == SupervisorMode::SafeStop), "{:?}", s.outcome);
        }
    }
}

/// The server goes silent 0.5 s in: the runtime holds `hold_cycles` stale cycles, then stops
/// every joint through its supervisor; the server's watchdog trips on its own.
#[test]
fn a_cut_line_ends_in_a_safe_stop_on_both_sides() {
    let arm = common::arm_with(3000, |s| s.safety.vent_rate = 1.0e6);
    let hold = arm.runtime.hold_cycles as usize;
    let (s, records, stats) = run_serial(&arm, Lossy { cut_after: 0.5, ..Lossy::default() }, 1.5);
    let Outcome::SafeStop(reason) = &s.outcome else { panic!("{:?}", s.outcome) };
    assert!(reason.contains("link lost"), "{reason}");
    let stop = s.safe_stop_cycle.unwrap() as usize;
    assert!(records[stop - hold..stop].iter().all(|r| !r.fresh));
    assert!(records[stop - hold - 1].fresh);
    assert_eq!(stats.watchdog_trips, 1);
}

/// The runtime's board side sees the protocol's header fields it sent: a command on the line
/// decodes with the runtime's sequence numbers counting up from 1.
#[test]
fn the_runtime_speaks_framed_commands_on_the_line() {
    let (mut board, path) = SerialLink::pty().unwrap();
    let mut io = SerialIo::open(&path, serial::DEFAULT_BAUD, 2).unwrap();
    io.configure().unwrap();
    let out = pneumarm_rt::hal::Outputs { voltages: [[1.5, -2.0]; 7], stop: false };
    io.write(0, &out).unwrap();
    io.write(1, &out).unwrap();
    let mut buf = [0u8; MAX_MESSAGE + 64];
    let mut got = Vec::new();
    for _ in 0..100 {
        while let Some(n) = board.recv(&mut buf) {
            got.push(protocol::decode_command(&buf[..n], 2).unwrap());
        }
        if got.len() == 2 {
            break;
        }
        board.wait(10_000_000);
    }
    assert_eq!(got.len(), 2);
    assert_eq!(got[0].header, Header { joints: 2, flags: 0, sequence: 1, echo: 0, timestamp_ns: 0 });
    assert_eq!(got[1].header.sequence, 2);
    assert_eq!(got[1].voltages[..2], [[1.5, -2.0]; 2]);
}
