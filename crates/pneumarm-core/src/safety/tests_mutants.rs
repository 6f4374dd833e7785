//! Unit tests of the safety layer written for the survivors of its mutation run
//! (`scripts/mutants_core.py --only safety`, `docs/testing.md`): each a case worked out by
//! hand through the public API (a transition at exactly its persistence, a limit at exactly
//! its value, a reason recorded), kept apart from the modules' own tests so that they stay
//! clear of the source they check.

use crate::actuation::encoder::EncoderParams;
use crate::actuation::joint::{AntagonisticJointParams, JointLoad};
use crate::actuation::muscle::MuscleParams;
use crate::actuation::valve::{DiscreteValve, ValveParams};
use crate::control::controller::{Controller, OutputLimits, Reference, Terms};
use crate::error::ParamError;
use crate::safety::contact::{ContactConfig, ContactParams, ContactState};
use crate::safety::pressure_check::PressureCheckParams;
use crate::safety::supervisor::{Mode, Reason, SafetyConfig, SupervisorParams, SupervisorState};
use crate::sim::plant::PmaJointPlant;

const T: f64 = 1e-3;

/// A controller that returns `gain · (reference - measurement)` and remembers what the
/// supervisor told it reached the actuator ([`Controller::applied`]).
#[derive(Debug, Clone, Copy)]
struct Recorder {
    gain: f64,
    limits: OutputLimits,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct RecorderState {
    steps: u32,
    applied: f64,
}

impl Controller for Recorder {
    type State = RecorderState;
    fn initial_state(&self, _: f64) -> RecorderState {
        RecorderState { steps: 0, applied: f64::NAN }
    }
    fn step(&self, s: &mut RecorderState, r: &Reference, y: f64) -> f64 {
        s.steps += 1;
        self.limits.saturate(self.gain * (r.position - y))
    }
    fn terms(&self, _: &RecorderState) -> Terms {
        Terms::default()
    }
    fn applied(&self, s: &mut RecorderState, command: f64) {
        s.applied = command;
    }
    fn limits(&self) -> &OutputLimits {
        &self.limits
    }
}

fn recorder(gain: f64) -> Recorder {
    Recorder { gain, limits: OutputLimits::symmetric(3e5).unwrap() }
}

/// The pair of the supervisor's own tests: P0 = 3 bar, caps 6 bar, ΔP within ±3 bar.
fn pair() -> AntagonisticJointParams {
    let load = JointLoad::new(0.05, 0.0, 0.0, 0.0, 0.0).unwrap();
    AntagonisticJointParams::new(MuscleParams::festo_mas20(0.3).unwrap(), 0.03, 0.125, 3e5, 6e5, load).unwrap()
}

/// The defaults with a slew rate that never binds (10⁶ Pa per period) and 6 rad/s.
fn config() -> SafetyConfig {
    SafetyConfig { velocity_limit: 6.0, pressure_slew_rate: 1e9, ..SafetyConfig::default() }
}

/// A pair's supervisor already at P0 and Running after one period at 0 rad.
fn running(p: &SupervisorParams, c: &Recorder) -> (SupervisorState, RecorderState) {
    let mut s = p.initial_state([3e5, 3e5]);
    let mut cs = c.initial_state(0.0);
    p.step(&mut s, c, &mut cs, &Reference::hold(0.0), 0.0, 0.0, false);
    assert_eq!(s.mode, Mode::Running);
    (s, cs)
}

/// The default contact reaction (threshold 0.1 rad, 100 periods, lead 0.02 rad, 0.5 mrad
/// of rejoin and 1/200 of the offset a period) and a fresh state.
fn contact() -> (ContactParams, ContactState) {
    (ContactParams::new(&ContactConfig::default(), T).unwrap(), ContactState::default())
}

/// The period (from 0) in which `readings` (rad, against `r`, with `command`) first trip.
fn first_trip(p: &ContactParams, s: &mut ContactState, r: f64, readings: impl Fn(usize) -> f64, command: f64) -> Option<usize> {
    (0..1000).find(|&k| p.step(s, &Reference::hold(r), readings(k), command).trip)
}

/// A fault reported from outside (the pressure check) is not acted on at once: the next step
/// enters SafeStop with that reason and at its time, in the same period as a limit would; a
/// requested stop in the same period wins (it is checked first), and a reset forgets the
/// report (the soft start from P0 runs again).
#[test]
fn a_reported_fault_stops_the_next_step_with_its_reason() {
    let p = SupervisorParams::pma(&config(), &pair(), (-1.0, 1.0), T).unwrap();
    let c = recorder(0.0);
    let r = Reference::hold(0.0);
    let (mut s, mut cs) = running(&p, &c);
    p.report_fault(&mut s, Reason::Pressure);
    assert_eq!((s.mode, s.transitions), (Mode::Running, 1));
    p.step(&mut s, &c, &mut cs, &r, 0.0, T, false);
    let t = s.last_transition.unwrap();
    assert_eq!((t.from, t.to, t.reason, t.time), (Mode::Running, Mode::SafeStop, Reason::Pressure, T));
    // The one period of vent took 100 Pa off each side (1 bar/s at T = 1 ms).
    assert_eq!(s.output, [299_900.0, 299_900.0]);
    p.reset(&mut s, 2.0 * T);
    // Back to P0 in one period of soft start (150 Pa), running the next: the report is gone.
    p.step(&mut s, &c, &mut cs, &r, 0.0, 3.0 * T, false);
    assert_eq!((s.mode, s.output), (Mode::Starting, [3e5, 3e5]));
    p.step(&mut s, &c, &mut cs, &r, 0.0, 4.0 * T, false);
    assert_eq!((s.mode, s.last_transition.unwrap().reason), (Mode::Running, Reason::RampDone));
    let (mut s, mut cs) = running(&p, &c);
    p.report_fault(&mut s, Reason::Pressure);
    p.request_stop(&mut s);
    p.step(&mut s, &c, &mut cs, &r, 0.0, T, false);
    assert_eq!(s.last_transition.unwrap().reason, Reason::Commanded);
}

/// With the contact reaction the controller is told its own share of what reached the
/// actuator, the command less the offset. The case of the supervisor's own test: a recorder
/// of gain 1e6 Pa/rad held at 0 against 0.3 rad wants 3e5 until the trip in the 100th running
/// period; restarted, it sees a hold at 0 and wants 0 while the offset (3e5) keeps the command,
/// so it is told 0; k periods on the seen reference is 0.5 mrad · k ahead, it wants 500 Pa · k,
/// the command is 3e5 - 1500 k + 500 k, and it is told 500 k again, not the whole command.
#[test]
fn with_the_contact_reaction_the_controller_is_told_its_own_share() {
    let p = SupervisorParams::pma(&config(), &pair(), (-1.0, 1.0), T).unwrap().with_contact_reaction(&ContactConfig::default()).unwrap();
    let c = recorder(1e6);
    let (mut s, mut cs) = running(&p, &c);
    let r = Reference::hold(0.3);
    for k in 1..100 {
        p.step(&mut s, &c, &mut cs, &r, 0.0, k as f64 * T, false);
        assert_eq!((s.command, cs.applied), (3e5, 3e5), "period {k}");
    }
    p.step(&mut s, &c, &mut cs, &r, 0.0, 100.0 * T, false);
    assert_eq!((s.contact.trips, cs.steps, s.command, cs.applied), (1, 1, 3e5, 0.0));
    for k in 1..=10 {
        p.step(&mut s, &c, &mut cs, &r, 0.0, (100 + k) as f64 * T, false);
        let own = 500.0 * k as f64;
        assert!((s.command - (3e5 - 1000.0 * k as f64)).abs() < 1e-6, "period {k}: {}", s.command);
        assert!((cs.applied - own).abs() < 1e-6, "period {k}: told {}", cs.applied);
    }
}

/// A motor has no valves: its valve model is refused with the time constant given and an
/// empty valid range (min 0 above max -1: no value is valid), not a range it would accept.
#[test]
fn a_motor_refuses_a_valve_model_with_an_empty_range() {
    let cfg = config();
    let m = SupervisorParams::motor_voltage(&cfg, 24.0, (-3.0, 3.0), T).unwrap();
    let e = m.with_valve_lag(0.03).unwrap_err();
    assert_eq!(e, ParamError { name: "valve time_constant (a motor joint has no valves)", value: 0.03, min: 0.0, max: -1.0, min_open: false, max_open: false });
    assert!(!(e.min <= e.max));
}

/// A motor's voltage limit out of range is refused under its own name, whatever the
/// output range calls it.
#[test]
fn a_bad_voltage_limit_is_refused_by_name() {
    for v in [0.0, -24.0, f64::NAN, f64::INFINITY] {
        let e = SupervisorParams::motor_voltage(&config(), v, (-3.0, 3.0), T).unwrap_err();
        assert_eq!(e.name, "voltage_limit", "{v}");
    }
}

/// The contact settings come back as given, not as the defaults.
#[test]
fn the_contact_settings_come_back_as_given() {
    let cfg = ContactConfig { error_threshold: 0.2, persistence: 0.05, still_band: 0.01, lead: 0.03, rejoin_rate: 1.0, release_time: 0.4 };
    let p = ContactParams::new(&cfg, T).unwrap();
    assert_eq!((p.config(), p.periods()), (&cfg, 50));
}

/// A reset forgets the contact (count, anchor, yielding, seen reference, offset and its
/// release, target, free command) and keeps the count of trips: a joint held at 0 against
/// 0.3 rad trips in its 100th period, is given an offset of 1000 to release over 200 periods
/// and counts 40 periods of a new contact at 0.05 rad; cleared, it is a fresh state but for
/// its one trip.
#[test]
fn clearing_a_contact_keeps_only_the_trips() {
    let (p, mut s) = contact();
    assert_eq!(first_trip(&p, &mut s, 0.3, |_| 0.0, 0.0), Some(99));
    p.tripped(&mut s, 1000.0, 0.0);
    s.free = 2.0;
    s.anchor = 0.05;
    s.count = 40;
    s.clear();
    let mut fresh = ContactState::default();
    fresh.trips = 1;
    assert_eq!(s, fresh);
}

/// The band is closed: a gauge exactly `tolerance` from its prediction (3.3 bar against 3 bar,
/// exact in binary) is inside, a pascal more is outside; with a persistence of one period
/// the latter is a fault at once.
#[test]
fn a_gauge_exactly_at_the_tolerance_is_inside() {
    let v = DiscreteValve::new(ValveParams::new(6e5, 10.0, 0.03, 0.002).unwrap(), T, 4).unwrap();
    let p = PressureCheckParams::new([v, v], 4, [6e5, 6e5], 0.3e5, 1).unwrap();
    let mut s = p.initial_state([3e5; 2]);
    for gauges in [[3.3e5, 3e5], [3e5, 2.7e5], [3.3e5, 2.7e5]] {
        assert!(!p.check(&mut s, gauges), "{gauges:?}");
        assert_eq!((s.outside, s.deviation), (0, 0.3e5));
    }
    assert!(p.check(&mut s, [3.3e5 + 1.0, 3e5]));
    assert_eq!((s.outside, s.deviation), (1, 0.3e5 + 1.0));
}

/// A pair's check takes its persistence in seconds, in whole periods rounded up: 10 ms at
/// T = 1 ms is 10 periods (the 10th mismatch in a row faults, not the 9th or 11th), 10.5 ms
/// is 11; less than a period is refused.
#[test]
fn a_pairs_check_counts_its_persistence_in_whole_periods() {
    let valve = ValveParams::new(6e5, 10.0, 0.03, 0.0).unwrap();
    let plant = PmaJointPlant::new(pair(), valve, EncoderParams::new(10_000, 0.0).unwrap(), T, 4).unwrap();
    for (persistence, periods) in [(0.01, 10), (0.0105, 11), (T, 1)] {
        let p = PressureCheckParams::for_pair(&plant, 0.3e5, persistence).unwrap();
        let mut s = p.initial_state([3e5; 2]);
        let faults: [bool; 12] = core::array::from_fn(|_| p.check(&mut s, [4e5, 3e5]));
        assert_eq!(faults.iter().position(|f| *f), Some(periods - 1), "{persistence} s");
    }
    assert_eq!(PressureCheckParams::for_pair(&plant, 0.3e5, 0.5 * T).unwrap_err().name, "pressure_persistence");
}

/// Without a cap in the way the controller is told exactly the command it got, not the
/// command sent through the pair's pressures and back: 1/3 Pa around P0 = 3 bar is
/// `((3e5 + 1/3) - (3e5 - 1/3)) / 2 = 0.33333333331...` that way, a rounding the
/// controller's integrator or observer would then carry.
#[test]
fn an_uncapped_command_is_told_back_exactly() {
    let p = SupervisorParams::pma(&config(), &pair(), (-1.0, 1.0), T).unwrap();
    let c = recorder(1.0);
    let (mut s, mut cs) = running(&p, &c);
    p.step(&mut s, &c, &mut cs, &Reference::hold(1.0 / 3.0), 0.0, T, false);
    assert_eq!((s.command, cs.applied), (1.0 / 3.0, 1.0 / 3.0));
    assert_ne!((s.output[0] - s.output[1]) / 2.0, 1.0 / 3.0);
}

/// The trip's offset goes to the command of the joint's last free period, not to 0: a
/// period tracking 0.01 rad off (within the 0.02 rad lead) with command 400 is free, one
/// 0.05 rad off with 999 is not. Held at 0 against 0.3 rad it trips in the 100th period;
/// an offset of 1401 then falls by (1401 - 400) / 200 = 5.005 a period to exactly 400 (in
/// period 200), stays there while the joint follows the seen reference (rejoined in period
/// 600), then falls by 400 / 200 = 2 a period to exactly 0 (period 800).
#[test]
fn the_offset_is_released_to_the_last_free_command() {
    let (p, mut s) = contact();
    let r = Reference::hold(0.3);
    p.step(&mut s, &r, 0.29, 400.0);
    p.step(&mut s, &r, 0.25, 999.0);
    assert_eq!(s.free, 400.0);
    assert_eq!(first_trip(&p, &mut s, 0.3, |_| 0.0, 999.0), Some(99));
    p.tripped(&mut s, 1401.0, 0.0);
    assert_eq!((s.offset, s.target), (1401.0, 400.0));
    let mut y = 0.0;
    for k in 1..=900 {
        let out = p.step(&mut s, &r, y, 0.0);
        y = out.reference.position;
        assert!(!out.trip, "period {k}");
        assert_eq!(s.yielding, k < 600, "period {k}");
        match k {
            1..=199 => assert!((s.offset - (1401.0 - 5.005 * k as f64)).abs() < 1e-9, "period {k}: {}", s.offset),
            200..=600 => assert_eq!(s.offset, 400.0, "period {k}"),
            601..=799 => assert!((s.offset - (400.0 - 2.0 * (k - 600) as f64)).abs() < 1e-9, "period {k}: {}", s.offset),
            _ => assert_eq!(s.offset, 0.0, "period {k}"),
        }
    }
}

/// The seen reference heads for the true one from wherever it is, even from the other
/// side of 0: tripped at 0 against 0.3 rad, a joint pushed to -0.5 drags the seen
/// reference to the lead above it (-0.48, held: velocity 0) and keeps it there while it is
/// held; when the joint comes up to -0.47 the seen reference moves up by one step (-0.4795)
/// at +0.5 rad/s.
#[test]
fn the_seen_reference_heads_up_from_below_zero() {
    let (p, mut s) = contact();
    let r = Reference::hold(0.3);
    assert_eq!(first_trip(&p, &mut s, 0.3, |_| 0.0, 0.0), Some(99));
    for _ in 0..2 {
        let out = p.step(&mut s, &r, -0.5, 0.0);
        assert_eq!((out.reference.position, out.reference.velocity), (-0.5 + 0.02, 0.0));
    }
    let out = p.step(&mut s, &r, -0.47, 0.0);
    assert!((out.reference.position - (-0.48 + 0.0005)).abs() < 1e-12, "{}", out.reference.position);
    assert_eq!(out.reference.velocity, 0.5);
}

/// A joint standing on its reference (0.3 rad, still for 1000 periods) has no error and
/// never trips.
#[test]
fn a_joint_on_its_reference_never_trips() {
    let (p, mut s) = contact();
    assert_eq!(first_trip(&p, &mut s, 0.3, |_| 0.3, 0.0), None);
    assert_eq!((s.count, s.trips), (0, 0));
}

/// The still band is closed: a held joint that moves exactly `still_band` (0.02 rad) from
/// where the error first passed the threshold is still held, so 50 periods at 0 and 50 at
/// 0.02 rad trip in the 100th.
#[test]
fn a_move_of_exactly_the_still_band_is_still() {
    let (p, mut s) = contact();
    assert_eq!(first_trip(&p, &mut s, 0.5, |k| if k < 50 { 0.0 } else { 0.02 }, 0.0), Some(99));
}

/// The valve model is a first-order lag, `1 - e^{-T/τ}` of the way per period (τ = 30 ms),
/// so it never overshoots: a command stepped from P0 ± 0 to P0 ± 1e5 Pa is believed reached
/// by 1e5 (1 - e^{-k/30}) after k periods, always between where the muscles were and the
/// command (after an even number of periods a factor of `1 + e^{-T/τ}` would agree).
#[test]
fn the_valve_model_approaches_the_command_without_overshoot() {
    let p = SupervisorParams::pma(&config(), &pair(), (-1.0, 1.0), T).unwrap().with_valve_lag(0.03).unwrap();
    let c = recorder(1e6);
    let (mut s, mut cs) = running(&p, &c);
    assert_eq!(s.estimate, [3e5, 3e5]);
    for k in 1..=9 {
        p.step(&mut s, &c, &mut cs, &Reference::hold(0.1), 0.0, k as f64 * T, false);
        assert_eq!(s.output, [4e5, 2e5]);
        let reached = 1e5 * (1.0 - libm::exp(-(k as f64) / 30.0));
        assert!((s.estimate[0] - (3e5 + reached)).abs() < 1e-6 && (s.estimate[1] - (3e5 - reached)).abs() < 1e-6, "period {k}: {:?}", s.estimate);
        assert!(s.estimate[0] < 4e5 && s.estimate[1] > 2e5, "period {k}: {:?}", s.estimate);
    }
}
