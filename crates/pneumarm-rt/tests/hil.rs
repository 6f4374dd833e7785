//! The runtime against the HIL server over loopback UDP (the server in a thread of this
//! process; `tests/test_runtime.py` runs them as two processes): tracking as close to the
//! in-process simulation as the link allows, a lossy link counted and survived, a cut link
//! ending in a safe stop on both sides, and a server of another protocol version refused.

mod common;

use pneumarm_rt::hal::{Hardware, SimIo};
use pneumarm_rt::protocol::{self, Header, Measurement, MAX_MESSAGE};
use pneumarm_core::safety::supervisor::Mode as SupervisorMode;
use pneumarm_rt::rt::{self, Mode, Options, Outcome};
use pneumarm_rt::spec::PlantSpec;
use pneumarm_rt::udp::{serve, Lossy, ServerOptions, ServerStats, UdpIo};
use std::net::UdpSocket;
use std::sync::{mpsc, Mutex};

/// One real-time run at a time: on a shared two-core machine parallel runs would measure
/// each other.
static SERIAL: Mutex<()> = Mutex::new(());

/// Starts the server for `arm` in a thread; its address and the handle for its stats.
fn server(arm: &pneumarm_rt::spec::Arm, lossy: Lossy, duration: f64) -> (String, std::thread::JoinHandle<ServerStats>) {
    server_in(arm, lossy, duration, false)
}

fn server_in(arm: &pneumarm_rt::spec::Arm, lossy: Lossy, duration: f64, lockstep: bool) -> (String, std::thread::JoinHandle<ServerStats>) {
    let io = SimIo::new(arm.plant, &arm.initial_angles, arm.seed);
    let opts = ServerOptions {
        bind: "127.0.0.1:0".into(),
        period: arm.period,
        watchdog: arm.runtime.watchdog,
        ramp_time: arm.runtime.stop_ramp_time,
        lossy,
        seed: 3,
        duration,
        exit_on_stop: true,
        lockstep,
    };
    let (tx, rx) = mpsc::channel();
    let h = std::thread::spawn(move || serve(io, &opts, |a| tx.send(a).unwrap()).unwrap());
    (rx.recv().unwrap().to_string(), h)
}

fn run_udp(arm: &pneumarm_rt::spec::Arm, lossy: Lossy, duration: f64) -> (rt::Summary, Vec<rt::Record>, Vec<String>, ServerStats) {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (addr, h) = server(arm, lossy, duration);
    let mut io = UdpIo::new(&addr, arm.n).unwrap();
    let (tx, logger) = common::collector();
    let s = rt::run(arm, &mut io, &Options { io: "udp".into(), ..Options::default() }, Some(tx)).unwrap();
    let (records, events) = logger.join().unwrap();
    (s, records, events, h.join().unwrap())
}

/// A noise-free arm: its readings are a function of its state alone, so two runs that drive
/// it alike read alike, whatever order they draw noise in.
fn noiseless(periods: usize) -> pneumarm_rt::spec::Arm {
    common::arm_with(periods, |s| {
        for p in &mut s.plant {
            match p {
                PlantSpec::Pma { noise_std, .. } | PlantSpec::Motor { noise_std, .. } => *noise_std = 0.0,
            }
        }
    })
}

fn run_sim(arm: &pneumarm_rt::spec::Arm) -> Vec<rt::Record> {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let mut io = SimIo::new(arm.plant, &arm.initial_angles, arm.seed);
    let (tx, logger) = common::collector();
    let s = rt::run(arm, &mut io, &Options::default(), Some(tx)).unwrap();
    assert_eq!(s.outcome, Outcome::Completed);
    logger.join().unwrap().0
}

/// Over the link each joint's RMS error stays within 1° and its worst error within 2.5° of
/// the in-process run's. The link adds about a period of delay and, on a shared machine that
/// is no real-time kernel, late wake-ups, skipped deadlines and held cycles: measured here
/// at a load average of ~15 on two cores, the shoulder's RMS error 0.4-0.6° against 0.09°
/// in-process and its worst 1.0-1.5° against 0.17°; the other joints within 0.2°. A wrong
/// count or voltage map, or a lost reference, costs tens of degrees.
#[test]
fn udp_tracks_like_the_in_process_simulation() {
    let arm = common::arm(2000);
    let sim_records = run_sim(&arm);
    let sim = common::max_errors(&sim_records, arm.n);
    let (s, records, _, stats) = run_udp(&arm, Lossy::default(), 10.0);
    assert_eq!(s.outcome, Outcome::Completed);
    assert_eq!(records.len(), 2000);
    let udp = common::max_errors(&records, arm.n);
    let (sim_rms, udp_rms) = (common::rms_errors(&sim_records, arm.n), common::rms_errors(&records, arm.n));
    for i in 0..arm.n {
        assert!(udp[i] <= sim[i] + 2.5f64.to_radians(), "joint {i}: udp {} vs sim {} rad", udp[i], sim[i]);
        assert!(udp_rms[i] <= sim_rms[i] + 1f64.to_radians(), "joint {i}: RMS udp {} vs sim {} rad", udp_rms[i], sim_rms[i]);
        assert!(sim[i] < 2f64.to_radians(), "joint {i} tracks in-process: {} rad", sim[i]);
    }
    assert_eq!((s.link.corrupt, s.link.duplicate, stats.link.corrupt), (0, 0, 0));
    assert!(s.link.round_trips > 1000, "round trips measured: {}", s.link.round_trips);
    assert_eq!(stats.stops, 1, "the runtime's stop reached the server");
}

/// 5 % of datagrams dropped, 5 % corrupted, 5 % duplicated, 5 % delayed 3 periods: every
/// kind is counted on the runtime's side, the run completes, and every joint's worst error
/// stays within 3° of the in-process run's. In lockstep, the runtime waiting 5 ms for each
/// reply: a lost one then costs a held command for one period while the arm waits too, so
/// the losses are the seed's alone; free-running, this machine's stalls added their own
/// (a fresh-clone run at a load average of 11 had the shoulder 3.4° off).
#[test]
fn a_lossy_link_is_counted_and_completes() {
    let arm = common::arm(1500);
    let sim = common::max_errors(&run_sim(&arm), arm.n);
    let lossy = Lossy { drop: 0.05, delay: 0.05, duplicate: 0.05, corrupt: 0.05, delay_periods: 3, cut_after: 0.0 };
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (addr, h) = server_in(&arm, lossy, 30.0, true);
    let mut io = UdpIo::new(&addr, arm.n).unwrap().in_lockstep(5_000_000);
    let (tx, logger) = common::collector();
    let s = rt::run(&arm, &mut io, &Options { io: "udp".into(), ..Options::default() }, Some(tx)).unwrap();
    let (records, _) = logger.join().unwrap();
    let stats = h.join().unwrap();
    assert_eq!(s.outcome, Outcome::Completed, "{:?}", s.link);
    assert!(stats.injected_drop > 0 && stats.injected_corrupt > 0 && stats.injected_duplicate > 0 && stats.injected_delay > 0);
    let l = s.link;
    assert!(l.corrupt > 0 && l.duplicate > 0 && l.late > 0 && l.lost > 0 && l.stale_cycles > 0, "{l:?}");
    assert!(s.holding_cycles > 0);
    assert!(records.iter().any(|r| r.mode == Mode::Holding));
    for (i, e) in common::max_errors(&records, arm.n).iter().enumerate() {
        assert!(*e < sim[i] + 3f64.to_radians(), "joint {i}: {e} rad, in-process {} rad", sim[i]);
    }
}

/// The server stops answering 0.5 s in: the runtime holds the last command for exactly
/// `hold_cycles` stale cycles, then asks every joint's supervisor to stop; they vent (each
/// pair's pressures fall, never faster than `vent_rate`, never rising; the motor's voltage
/// ramps to 0 V at its slew limit) until nothing changes, and the server's watchdog trips on
/// its own. (`vent_rate` raised to 10 bar/s to keep the test short.)
#[test]
fn a_cut_link_ends_in_a_safe_stop_on_both_sides() {
    let arm = common::arm_with(3000, |s| s.safety.vent_rate = 1.0e6);
    let hold = arm.runtime.hold_cycles as usize;
    let lossy = Lossy { cut_after: 0.5, ..Lossy::default() };
    let (s, records, events, stats) = run_udp(&arm, lossy, 1.5);
    let Outcome::SafeStop(reason) = &s.outcome else { panic!("{:?}", s.outcome) };
    assert!(reason.contains("link lost"), "{reason}");
    assert!(events.iter().any(|e| e.starts_with("safe stop: no fresh measurement")), "{events:?}");
    let stop = s.safe_stop_cycle.unwrap() as usize;
    // The cut is 0.5 s of wall time in: ~500 cycles, fewer where a loaded machine made the
    // runtime skip deadlines (376 seen at a load average of 18).
    assert!((250..1500).contains(&stop), "safe stop at cycle {stop}");
    // The hold: `hold` stale cycles in holding mode, the next stale one starts the stop.
    assert!(records[stop - hold..stop].iter().all(|r| !r.fresh && r.mode == Mode::Holding));
    assert!(records[stop - hold - 1].fresh);
    let held = records[stop - 1].output;
    assert!(records[stop - hold..stop].iter().all(|r| r.output == held), "the last command held");
    let vent = arm.supervisors[1].config().vent_rate * arm.period;
    let slew = arm.supervisors[0].config().voltage_slew_rate * arm.period;
    for w in records[stop - 1..].windows(2) {
        for i in 0..arm.n {
            let (a, b) = (w[0].output[i], w[1].output[i]);
            if i == 0 {
                assert!((b[0] - a[0]).abs() <= slew * (1.0 + 1e-9), "the motor voltage ramps");
            } else {
                for side in 0..2 {
                    assert!(b[side] <= a[side] && a[side] - b[side] <= vent * (1.0 + 1e-9), "joint {i} side {side}: {a:?} to {b:?}");
                }
            }
        }
    }
    let last = records.last().unwrap();
    assert!(last.supervisor[..arm.n].iter().all(|m| *m == SupervisorMode::SafeStop));
    assert_eq!(last.output[0][0], 0.0, "the motor braked");
    assert!(records.len() > stop + 10, "the vent took time");
    assert_eq!(stats.watchdog_trips, 1, "the server went safe on its own");
    assert!(stats.safe_periods > 0);
}

/// A server answering in protocol version 2 is refused at connection with a message naming
/// both versions.
#[test]
fn another_protocol_version_is_refused() {
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = sock.local_addr().unwrap().to_string();
    let h = std::thread::spawn(move || {
        let mut buf = [0u8; 256];
        let (_, from) = sock.recv_from(&mut buf).unwrap();
        let m = Measurement { header: Header { joints: 6, sequence: 1, ..Header::default() }, ..Measurement::default() };
        let mut out = [0u8; MAX_MESSAGE];
        let len = protocol::encode_measurement(&m, &mut out);
        out[4] = 2;
        let crc = crc32fast::hash(&out[..len - 4]);
        out[len - 4..len].copy_from_slice(&crc.to_le_bytes());
        sock.send_to(&out[..len], from).unwrap();
    });
    let mut io = UdpIo::new(&addr, 6).unwrap();
    io.configure().unwrap();
    let e = io.activate().unwrap_err();
    assert!(e.0.contains("protocol version 2") && e.0.contains("version 1"), "{e}");
    h.join().unwrap();
}

/// In lockstep the arm's time moves one period per command, so the run over UDP is the
/// in-process run: every cycle's reading, command and voltages equal, bit for bit, even
/// with the runtime's cycle stalled 15 ms every 300 cycles (a stall a free-running server
/// would have run 15 periods of the arm through, under a held command; well within the
/// 25 ms the runtime waits for a reply, half the 50 ms watchdog, which a stall past it trips
/// as it should). An off-by-one in either side's stepping
/// (a period run twice, or a reply before the period) changes every reading after it.
#[test]
fn in_lockstep_udp_is_the_in_process_simulation() {
    let arm = noiseless(1500);
    let sim = run_sim(&arm);
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let (addr, h) = server_in(&arm, Lossy::default(), 30.0, true);
    let mut io = UdpIo::new(&addr, arm.n).unwrap().in_lockstep(pneumarm_rt::link::lockstep_wait_ns(arm.runtime.watchdog));
    let (tx, logger) = common::collector();
    let s = rt::run(&arm, &mut StallingIo { io: &mut io, cycle: 0 }, &Options { io: "udp".into(), ..Options::default() }, Some(tx)).unwrap();
    let (records, _) = logger.join().unwrap();
    let stats = h.join().unwrap();
    assert_eq!(s.outcome, Outcome::Completed);
    assert_eq!(records.len(), sim.len());
    assert!(s.timing.overruns >= 5, "the stalls happened: {} overruns", s.timing.overruns);
    for (k, (a, b)) in records.iter().zip(&sim).enumerate() {
        assert!(a.fresh, "cycle {k}: a fresh reading");
        assert_eq!(a.measured, b.measured, "cycle {k}: reading");
        assert_eq!(a.voltages, b.voltages, "cycle {k}: voltages");
    }
    // (The server's own overruns, before the first command and in the stop's ramp, where it
    // runs on its clock, are the machine's load and not compared.)
    assert_eq!((stats.watchdog_trips, stats.stops), (0, 1));
}

/// A backend that stalls its own cycle: 15 ms every 300 cycles from cycle 150, in `write`
/// (after the command is computed, before it goes out); none in the last cycle, whose
/// overrun the runtime does not count because the run ends there.
struct StallingIo<'a> {
    io: &'a mut UdpIo,
    cycle: u64,
}

impl Hardware for StallingIo<'_> {
    fn configure(&mut self) -> Result<(), pneumarm_rt::hal::HwError> {
        self.io.configure()
    }
    fn activate(&mut self) -> Result<(), pneumarm_rt::hal::HwError> {
        self.io.activate()
    }
    fn read(&mut self, now_ns: u64, inputs: &mut pneumarm_rt::hal::Inputs) -> Result<(), pneumarm_rt::hal::HwError> {
        self.io.read(now_ns, inputs)
    }
    fn write(&mut self, now_ns: u64, outputs: &pneumarm_rt::hal::Outputs) -> Result<(), pneumarm_rt::hal::HwError> {
        self.cycle += 1;
        if self.cycle % 300 == 150 {
            std::thread::sleep(std::time::Duration::from_millis(15));
        }
        self.io.write(now_ns, outputs)
    }
    fn deactivate(&mut self) -> Result<(), pneumarm_rt::hal::HwError> {
        self.io.deactivate()
    }
    fn link(&self) -> pneumarm_rt::hal::LinkStats {
        self.io.link()
    }
}
