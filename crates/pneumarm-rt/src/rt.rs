//! The real-time loop: every joint's controller at a fixed period on absolute deadlines,
//! `read -> update -> write` on a [`Hardware`] backend, timing statistics, and the stop logic
//! for a bad link (hold, then safe stop).
//!
//! Nothing in the cycle allocates: the reference, timing buffers and log channel are made
//! before the first deadline (`tests/no_alloc.rs` counts the cycle thread's allocations).
//!
//! Safety: every command goes through the core's supervisor (`pneumarm_core::safety`, one
//! per joint, `[safety]` of the description): soft start, plausibility of every reading,
//! angle and velocity limits, slew limits, and the safe action (hold or vent, never a jump).
//! The runtime adds what only it sees: a link without fresh readings (the last command held
//! for `hold_cycles`, then a stop asked of every supervisor), SIGINT/SIGTERM, and a joint
//! error beyond `abort_error`; a joint that stops stops the arm. The supervisors are stepped
//! on their own nominal time (one period per step; a held cycle does not step them): their
//! period watchdog is for a real-time target, and on a kernel without real-time scheduling
//! late cycles are counted in the timing instead.

use crate::clock::{now_ns, sleep_until, stop_requested};
use crate::hal::{Hardware, HwError, Inputs, LinkStats, Outputs};
use crate::spec::Arm;
use pneumarm_core::control::controller::{Controller, Reference, Terms};
use pneumarm_core::control::joint_controller::JointControllerState;
use pneumarm_core::safety::supervisor::{ActuatorCommand, Mode as SupervisorMode, SupervisorState};
use pneumarm_core::sim::arm::JointPlant;
use pneumarm_core::MAX_JOINTS;
use std::f64::consts::TAU;
use std::sync::mpsc::SyncSender;

/// Where the runtime is (each joint's supervisor has its own mode besides).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// The supervisors act on fresh readings.
    Running,
    /// No fresh reading: the last command is held (at most `hold_cycles`).
    Holding,
    /// Every supervisor in its safe action.
    SafeStop,
}

/// Why the run ended.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// The reference was used up.
    Completed,
    /// Safe stop reached (ramp done), with the reason it began.
    SafeStop(String),
}

/// Why the arm stops (kept small and `Copy` for the cycle).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fault {
    /// A joint's supervisor went to safe stop on its own.
    Supervisor {
        /// Joint index.
        joint: usize,
        /// Its reason.
        reason: pneumarm_core::safety::supervisor::Reason,
    },
    /// Tracking error past `abort_error`.
    Error {
        /// Joint index.
        joint: usize,
        /// Error, rad.
        error: f64,
    },
    /// No fresh reading for more than `hold_cycles`.
    LinkLost {
        /// Cycles without one.
        cycles: u32,
    },
    /// SIGINT or SIGTERM.
    Signal,
}

impl Fault {
    /// One line for the log and the operator.
    pub fn describe(&self, names: &[String]) -> String {
        let name = |j: usize| names.get(j).cloned().unwrap_or_else(|| j.to_string());
        match *self {
            Fault::Supervisor { joint, reason } => format!("supervisor of joint {}: {}", name(joint), reason.name()),
            Fault::Error { joint, error } => format!("joint {} error {:.1} deg past abort_error", name(joint), error.to_degrees()),
            Fault::LinkLost { cycles } => format!("no fresh measurement for {cycles} cycles (link lost)"),
            Fault::Signal => "stop requested (SIGINT/SIGTERM)".to_string(),
        }
    }
}

/// One cycle, as logged.
#[derive(Debug, Clone, Copy)]
pub struct Record {
    /// Cycle index.
    pub k: u64,
    /// Wake-up time since the first deadline, ns.
    pub t_ns: u64,
    /// Wake-up time on `CLOCK_MONOTONIC`, ns (the MCAP log time).
    pub wake_ns: u64,
    /// Mode during the cycle.
    pub mode: Mode,
    /// References.
    pub reference: [Reference; MAX_JOINTS],
    /// Measured angles, rad.
    pub measured: [f64; MAX_JOINTS],
    /// Measured pressures, Pa (NaN without sensors).
    pub pressures: [[f64; 2]; MAX_JOINTS],
    /// Measured armature currents, A: the mean over the previous period (NaN without sensors).
    pub currents: [f64; MAX_JOINTS],
    /// Supervised commands (ΔP in Pa, or V).
    pub command: [f64; MAX_JOINTS],
    /// What the supervisors sent: muscle pressures (left, right), Pa, or (V, 0).
    pub output: [[f64; 2]; MAX_JOINTS],
    /// Each joint's supervisor mode.
    pub supervisor: [SupervisorMode; MAX_JOINTS],
    /// Voltages written.
    pub voltages: [[f64; 2]; MAX_JOINTS],
    /// Controller terms.
    pub terms: [Terms; MAX_JOINTS],
    /// Whether the reading was fresh.
    pub fresh: bool,
    /// Wake-up minus deadline, ns.
    pub wake_error_ns: i64,
    /// Read, update and write, ns.
    pub compute_ns: u64,
    /// Link counters so far.
    pub link: LinkStats,
}

/// A state change for the event log.
#[derive(Debug, Clone)]
pub struct Event {
    /// Cycle.
    pub k: u64,
    /// Time since the first deadline, ns.
    pub t_ns: u64,
    /// `CLOCK_MONOTONIC`, ns.
    pub wake_ns: u64,
    /// What happened.
    pub text: String,
}

/// What goes to the logger thread.
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)]
pub enum LogItem {
    /// A cycle (by value: the bounded channel's slots are allocated once, up front).
    Cycle(Record),
    /// A state change (not in the steady cycle, so it may allocate).
    Event(Event),
}

/// Timing of the run, ns.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TimingStats {
    /// Cycles run.
    pub cycles: u64,
    /// Period, ns.
    pub period_ns: u64,
    /// Cycles that ended at or past the next deadline.
    pub overruns: u64,
    /// Deadlines skipped after an overrun.
    pub skipped: u64,
    /// Wake-up minus deadline: median, 99th, 99.9th percentile, worst, ns.
    pub period_error_ns: Percentiles,
    /// Histogram of the period error: `period_error_histogram[b]` cycles in
    /// `[b, b+1) * histogram_bin_ns`; the last bin holds everything beyond.
    pub period_error_histogram: Vec<u64>,
    /// Bin width of the histogram, ns.
    pub histogram_bin_ns: u64,
    /// Time from wake-up to the end of `write`: percentiles, ns.
    pub compute_ns: Percentiles,
    /// Round trip (command out to the measurement that echoes it), ns; none in-process.
    pub round_trip_ns: Option<Percentiles>,
}

/// Median, p99, p99.9 and maximum of a sample, ns.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct Percentiles {
    /// 50th percentile.
    pub median: i64,
    /// 99th percentile.
    pub p99: i64,
    /// 99.9th percentile.
    pub p999: i64,
    /// Largest.
    pub max: i64,
}

impl Percentiles {
    /// Of `v` (sorted here); zeros when empty.
    pub fn of(v: &mut [i64]) -> Self {
        if v.is_empty() {
            return Percentiles::default();
        }
        v.sort_unstable();
        let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
        Percentiles { median: q(0.5), p99: q(0.99), p999: q(0.999), max: v[v.len() - 1] }
    }
}

/// The result of a run.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Summary {
    /// How it ended.
    pub outcome: Outcome,
    /// Backend name.
    pub io: String,
    /// Timing.
    pub timing: TimingStats,
    /// Link counters.
    pub link: LinkStats,
    /// Cycles spent holding the last command.
    pub holding_cycles: u64,
    /// Cycle at which safe stop began, if it did.
    pub safe_stop_cycle: Option<u64>,
    /// Log records the logger could not take in time (0 when it keeps up).
    pub log_dropped: u64,
    /// Real-time scheduling obtained.
    pub realtime: crate::clock::Realtime,
}

/// Run settings beyond the spec.
#[derive(Debug, Clone)]
pub struct Options {
    /// Name of the backend, for the summary.
    pub io: String,
    /// SCHED_FIFO priority (0: do not ask).
    pub priority: i32,
    /// Histogram bin, ns.
    pub histogram_bin_ns: u64,
    /// Histogram bins.
    pub histogram_bins: usize,
}

impl Default for Options {
    fn default() -> Self {
        Options { io: "sim".into(), priority: 0, histogram_bin_ns: 10_000, histogram_bins: 101 }
    }
}

/// Valve voltages (or the motor's) for what a supervisor sends, through the model's valves.
#[inline]
fn voltages(model: &JointPlant, command: ActuatorCommand) -> [f64; 2] {
    match (model, command) {
        (JointPlant::Pma(p), ActuatorCommand::Pressures(ps)) => p.pressure_voltages(ps),
        (JointPlant::Motor(p), ActuatorCommand::Voltage(v)) => {
            let l = p.motor_params().voltage_limit();
            [if v.is_nan() { 0.0 } else { v.clamp(-l, l) }, 0.0]
        }
        _ => [0.0; 2],
    }
}

/// Runs the arm on `hw` until the reference ends or every joint's safe action is done.
/// `log` receives every cycle (a full channel drops the record and counts it, so the
/// logger never stalls the cycle).
pub fn run(arm: &Arm, hw: &mut dyn Hardware, opts: &Options, log: Option<SyncSender<LogItem>>) -> Result<Summary, HwError> {
    let realtime = crate::clock::request_realtime(opts.priority);
    for w in &realtime.warnings {
        eprintln!("{w}");
    }
    let n = arm.n;
    let period_ns = (arm.period * 1e9).round() as u64;
    let resolution: [f64; MAX_JOINTS] = core::array::from_fn(|i| arm.joints.get(i).map_or(1.0, |j| TAU / j.counts_per_revolution as f64));
    let names = arm.names.clone();
    let event = |k: u64, t: u64, text: String| {
        if let Some(l) = &log {
            let _ = l.try_send(LogItem::Event(Event { k, t_ns: t, wake_ns: now_ns(), text }));
        }
    };

    hw.configure()?;
    hw.activate()?;
    let mut inputs = Inputs::default();
    hw.read(now_ns(), &mut inputs)?;
    let measure = |inp: &Inputs| -> [f64; MAX_JOINTS] { core::array::from_fn(|i| inp.counts[i] as f64 * resolution[i]) };
    let y0 = measure(&inputs);
    let mut states: [JointControllerState; MAX_JOINTS] = core::array::from_fn(|i| arm.controllers[i].initial_state(y0[i]));
    // The supervisors start from the pressures the arm reports (no sensor: from 0, a full soft start).
    let mut sup: [SupervisorState; MAX_JOINTS] = core::array::from_fn(|i| arm.supervisors[i].initial_state(inputs.pressures[i]));

    // Room for a safe stop past the reference's end (a vent takes seconds).
    let capacity = arm.reference.len() + 60_000;
    let mut wake_errors: Vec<i64> = Vec::with_capacity(capacity);
    let mut computes: Vec<i64> = Vec::with_capacity(capacity);
    let mut histogram = vec![0u64; opts.histogram_bins.max(2)];
    let mut mode = Mode::Running;
    let mut out = Outputs::default();
    for i in 0..n {
        let cmd = if arm.supervisors[i].is_pma() { ActuatorCommand::Pressures(sup[i].output) } else { ActuatorCommand::Voltage(0.0) };
        out.voltages[i] = voltages(&arm.model[i], cmd);
    }
    let mut stale = 0u32;
    let mut steps = 0u64;
    let mut holding_cycles = 0u64;
    let mut safe_stop_cycle = None;
    let mut reason = String::new();
    let (mut overruns, mut skipped, mut log_dropped) = (0u64, 0u64, 0u64);
    let t0 = now_ns() + period_ns;
    let mut deadline = t0;
    event(0, 0, format!("running: {n} joints at {} s", arm.period));
    let outcome;
    let mut k: u64 = 0;
    loop {
        sleep_until(deadline);
        let wake = now_ns();
        hw.read(wake, &mut inputs)?;
        let y = measure(&inputs);
        let kr = (k as usize).min(arm.reference.len() - 1);
        let reference = &arm.reference[kr];
        let mut fault = None;
        if mode != Mode::SafeStop {
            if stop_requested() {
                fault = Some(Fault::Signal);
            } else if !inputs.fresh {
                stale += 1;
                if stale > arm.runtime.hold_cycles {
                    fault = Some(Fault::LinkLost { cycles: stale });
                } else {
                    mode = Mode::Holding;
                }
            } else {
                stale = 0;
                mode = Mode::Running;
                for i in 0..n {
                    let e = y[i] - reference[i].position;
                    if sup[i].mode == SupervisorMode::Running && e.abs() > arm.runtime.abort_error {
                        fault = Some(Fault::Error { joint: i, error: e });
                        break;
                    }
                }
            }
        }
        if let Some(f) = fault {
            mode = Mode::SafeStop;
            for i in 0..n {
                arm.supervisors[i].request_stop(&mut sup[i]);
            }
            safe_stop_cycle = Some(k);
            reason = f.describe(&names);
            event(k, wake.saturating_sub(t0), format!("safe stop: {reason}"));
        }
        if mode == Mode::Holding {
            holding_cycles += 1;
        } else {
            // A joint its supervisor stopped stops the arm.
            let arm_stop = (0..n).any(|i| sup[i].mode == SupervisorMode::SafeStop);
            let time = steps as f64 * arm.period;
            steps += 1;
            let mut changed = false;
            for i in 0..n {
                let before = sup[i].output;
                let cmd = arm.supervisors[i].step(&mut sup[i], &arm.controllers[i], &mut states[i], &reference[i], y[i], time, arm_stop);
                out.voltages[i] = voltages(&arm.model[i], cmd);
                changed |= sup[i].output != before;
            }
            if mode == Mode::Running {
                if let Some(i) = (0..n).find(|&i| sup[i].mode == SupervisorMode::SafeStop) {
                    let r = sup[i].last_transition.map_or(pneumarm_core::safety::supervisor::Reason::Commanded, |t| t.reason);
                    mode = Mode::SafeStop;
                    safe_stop_cycle = Some(k);
                    reason = Fault::Supervisor { joint: i, reason: r }.describe(&names);
                    event(k, wake.saturating_sub(t0), format!("safe stop: {reason}"));
                }
            }
            out.stop = mode == Mode::SafeStop && !changed;
        }
        hw.write(now_ns(), &out)?;
        let done = now_ns();
        let wake_error = wake as i64 - deadline as i64;
        let compute = (done - wake) as i64;
        if wake_errors.len() < wake_errors.capacity() {
            wake_errors.push(wake_error);
            computes.push(compute);
        }
        let bin = ((wake_error.max(0) as u64) / opts.histogram_bin_ns.max(1)) as usize;
        let last_bin = histogram.len() - 1;
        histogram[bin.min(last_bin)] += 1;
        if let Some(l) = &log {
            let r = Record {
                k, t_ns: wake.saturating_sub(t0), wake_ns: wake, mode, reference: *reference, measured: y, pressures: inputs.pressures, currents: inputs.currents,
                command: core::array::from_fn(|i| sup[i].command), output: core::array::from_fn(|i| sup[i].output),
                supervisor: core::array::from_fn(|i| sup[i].mode), voltages: out.voltages,
                terms: core::array::from_fn(|i| arm.controllers[i].terms(&states[i])), fresh: inputs.fresh,
                wake_error_ns: wake_error, compute_ns: compute as u64, link: hw.link(),
            };
            if l.try_send(LogItem::Cycle(r)).is_err() {
                log_dropped += 1;
            }
        }
        k += 1;
        if out.stop {
            outcome = Outcome::SafeStop(reason.clone());
            break;
        }
        if k as usize >= arm.reference.len() && mode != Mode::SafeStop {
            outcome = Outcome::Completed;
            break;
        }
        deadline += period_ns;
        let after = now_ns();
        if after >= deadline {
            overruns += 1;
            while deadline + period_ns <= after {
                deadline += period_ns;
                skipped += 1;
            }
        }
    }
    hw.deactivate()?;
    event(k, now_ns().saturating_sub(t0), match &outcome {
        Outcome::Completed => "completed: reference used up".to_string(),
        Outcome::SafeStop(r) => format!("safe stop reached: {r}"),
    });
    let mut rtt = vec![0u64; 1 << 17];
    let got = hw.round_trips(&mut rtt);
    let mut rtt: Vec<i64> = rtt[..got].iter().map(|&v| v as i64).collect();
    Ok(Summary {
        outcome,
        io: opts.io.clone(),
        timing: TimingStats {
            cycles: k,
            period_ns,
            overruns,
            skipped,
            period_error_ns: Percentiles::of(&mut wake_errors),
            period_error_histogram: histogram,
            histogram_bin_ns: opts.histogram_bin_ns,
            compute_ns: Percentiles::of(&mut computes),
            round_trip_ns: (got > 0).then(|| Percentiles::of(&mut rtt)),
        },
        link: hw.link(),
        holding_cycles,
        safe_stop_cycle,
        log_dropped,
        realtime,
    })
}
