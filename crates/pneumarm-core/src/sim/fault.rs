//! Fault injection for the arm's loop: what goes wrong with one joint's sensor or actuator,
//! from a start time to an end time, so that safety scenarios can show what the controllers
//! (and a supervisor) make of it.
//!
//! A [`FaultInjector`] is handed to [`ArmPlant::period_step_with`] and
//! [`ArmPlant::external_substep_with`]; it can change three things, each through a
//! [`LoopHooks`] method: the encoder reading a controller gets (frozen, dropped, spiking,
//! drifting), a pair's valve set-points after the command is latched (supply pressure
//! fallen, a valve stuck open or closed), and the torque handed to the simulator (one muscle
//! of a pair losing its force, an external hold). Rigid-body events (payload, contact) belong
//! to the multibody simulator and are not here. Nothing allocates.
//!
//! The actuator and torque faults act where a multibody simulator integrates
//! ([`Dynamics::External`]): the decoupled plant advances its valves and joint inside one call
//! and has no place for them; [`Fault::acts_on_actuator`] says which faults need it.
//!
//! [`ArmPlant::period_step_with`]: crate::sim::arm::ArmPlant::period_step_with
//! [`ArmPlant::external_substep_with`]: crate::sim::arm::ArmPlant::external_substep_with
//! [`Dynamics::External`]: crate::sim::arm::Dynamics::External

use crate::actuation::joint::JointState;
use crate::control::controller::INPUT_BOUND;
use crate::error::{check, ParamError};
use crate::sim::arm::{JointPlant, JointPlantState};
use crate::sim::plant::PmaJointPlantState;
use crate::MAX_JOINTS;

/// One muscle (and its valve) of an antagonistic pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// The muscle that contracts with positive θ (`P0 + ΔP`).
    Left,
    /// The muscle that stretches with positive θ (`P0 - ΔP`).
    Right,
}

/// What goes wrong.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultKind {
    /// The encoder keeps returning the reading it gave in the fault's first period.
    EncoderFrozen,
    /// No reading arrives: the controller gets NaN (a lost frame, a cut wire) every period.
    EncoderDropped,
    /// The reading jumps by `amplitude` (rad) for one period, every `every` periods from the
    /// start (electrical noise, a miscounted index pulse).
    EncoderSpike {
        /// Size of each jump, rad.
        amplitude: f64,
        /// Periods from one jump to the next, ≥ 1.
        every: u32,
    },
    /// The reading drifts away from the truth at `rate` (rad/s) from the start (a slipping
    /// coupling, a potentiometer's wiper).
    EncoderDrift {
        /// Drift rate, rad/s.
        rate: f64,
    },
    /// One muscle of the pair exerts no force, its pressure intact: a broken wire rope (its
    /// gauge reads what the valve delivers, so a pressure check cannot see it).
    MuscleLost(Side),
    /// One muscle bursts: it exerts no force and its air escapes, so its pressure is 0 Pa
    /// from the fault on whatever its valve is sent (a gauge on it reads 0, which the
    /// pressure check sees).
    MuscleBurst(Side),
    /// The supply falls to `fraction` of its nominal pressure: every valve's set-point is
    /// capped there, so a muscle above it empties back towards it at the valve's lag (a
    /// proportional regulator has no check valve). One supply line feeds every pair, so this
    /// acts on all of them; the fault's joint only names where it was reported.
    Supply {
        /// Remaining supply over the nominal one, in [0, 1].
        fraction: f64,
    },
    /// One valve sticks fully open: its muscle fills towards the supply at the valve's lag.
    ValveStuckOpen(Side),
    /// One valve sticks closed: its muscle neither fills nor vents, its pressure is constant.
    ValveStuckClosed(Side),
    /// The control computer stalls (a task overran, a bus hung): from the start to the end
    /// no control period runs, so no supervisor or controller steps and every actuator keeps
    /// the command it was sent last; the first period after the stall reads its true time,
    /// `end - start` plus T after the last one, which a supervisor's watchdog sees. It acts on
    /// the whole loop; the fault's joint only names where it was reported. Infinite `end`: the
    /// loop never comes back (what only a hardware watchdog can catch).
    Stall,
    /// The control period jitters: each period's clock reads its nominal time plus an offset
    /// in `[-amplitude, amplitude]` (s), pseudo-random but the same in every run (a hash of the
    /// period's count), so two periods may lie up to `T + 2 amplitude` apart. The plant still
    /// advances T per period (the simulation has no late sample instant); only the time the
    /// supervisors judge moves. The whole loop, as `Stall`.
    Jitter {
        /// Largest offset of a period's clock, s.
        amplitude: f64,
    },
    /// A spring-damper (a hand, a fixture) holds the joint at `angle`: an external torque
    /// `-stiffness (θ - angle) - damping θ̇`, evaluated every sub-step.
    Hold {
        /// Angle held, rad.
        angle: f64,
        /// N m/rad.
        stiffness: f64,
        /// N m s/rad.
        damping: f64,
    },
}

/// A fault of one joint, active for `start ≤ t < end`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    kind: FaultKind,
    joint: usize,
    start: f64,
    end: f64,
}

/// Longest time a fault may start at or last until, s (a day; `end` may also be infinite).
pub const TIME_LIMIT: f64 = 86_400.0;

impl Fault {
    /// `kind` on joint `joint` (an index below [`MAX_JOINTS`]; the arm checks its own count)
    /// from `start` (s, in `[0, TIME_LIMIT]`) until `end` (s, in `(start, TIME_LIMIT]` or
    /// infinite). A spike's `amplitude` and a hold's `angle` are within ±1e3 rad, `every` in
    /// `[1, 1e9]`; a drift's `rate` within ±1e3 rad/s; `fraction` in `[0, 1]`; a jitter's
    /// `amplitude` in `[0, 1]` s; a hold's
    /// `stiffness` and `damping` in `[0, 1e9]`.
    pub fn new(kind: FaultKind, joint: usize, start: f64, end: f64) -> Result<Self, ParamError> {
        check("joint", joint as f64, 0.0, MAX_JOINTS as f64, false, true)?;
        let start = check("start", start, 0.0, TIME_LIMIT, false, false)?;
        if end != f64::INFINITY {
            check("end", end, start, TIME_LIMIT, true, false)?;
        }
        match kind {
            FaultKind::EncoderSpike { amplitude, every } => {
                check("amplitude", amplitude, -1.0e3, 1.0e3, false, false)?;
                check("every", every as f64, 1.0, 1.0e9, false, false)?;
            }
            FaultKind::EncoderDrift { rate } => {
                check("rate", rate, -1.0e3, 1.0e3, false, false)?;
            }
            FaultKind::Supply { fraction } => {
                check("fraction", fraction, 0.0, 1.0, false, false)?;
            }
            FaultKind::Jitter { amplitude } => {
                check("amplitude", amplitude, 0.0, 1.0, false, false)?;
            }
            FaultKind::Hold { angle, stiffness, damping } => {
                check("angle", angle, -1.0e3, 1.0e3, false, false)?;
                check("stiffness", stiffness, 0.0, 1.0e9, false, false)?;
                check("damping", damping, 0.0, 1.0e9, false, false)?;
            }
            _ => {}
        }
        Ok(Fault { kind, joint, start, end })
    }

    /// What goes wrong.
    pub fn kind(&self) -> FaultKind {
        self.kind
    }

    /// The joint's index.
    pub fn joint(&self) -> usize {
        self.joint
    }

    /// Start time, s.
    pub fn start(&self) -> f64 {
        self.start
    }

    /// End time, s (infinite: never ends).
    pub fn end(&self) -> f64 {
        self.end
    }

    /// Whether the fault changes a valve or a torque, which needs a simulator that integrates
    /// sub-step by sub-step ([`Dynamics::External`](crate::sim::arm::Dynamics::External)).
    pub fn acts_on_actuator(&self) -> bool {
        !matches!(
            self.kind,
            FaultKind::EncoderFrozen
                | FaultKind::EncoderDropped
                | FaultKind::EncoderSpike { .. }
                | FaultKind::EncoderDrift { .. }
                | FaultKind::Stall
                | FaultKind::Jitter { .. }
        )
    }

    /// Whether the fault is active at `time` (s).
    pub fn active(&self, time: f64) -> bool {
        self.start <= time && time < self.end
    }
}

/// What a period of the arm's loop lets an injector change, joint by joint. Every method's
/// default changes nothing; `()` is the loop without faults.
pub trait LoopHooks {
    /// The time (s) the control computer's clock reads in the period that starts at the
    /// loop's `time`, or `None` if no control period runs then (a stall: every actuator keeps
    /// its last command). Called once per period, before any joint.
    #[inline]
    fn clock(&mut self, time: f64) -> Option<f64> {
        Some(time)
    }
    /// The encoder reading joint `joint`'s controller gets, given the true reading `y`.
    #[inline]
    fn reading(&mut self, _joint: usize, y: f64) -> f64 {
        y
    }
    /// Called once the period's command is latched into joint `joint`'s actuator.
    #[inline]
    fn latched(&mut self, _joint: usize, _plant: &JointPlant, _state: &mut JointPlantState) {}
    /// The torque handed to the simulator for joint `joint` given the actuator's `torque`
    /// (N m), at the joint state in `state`.
    #[inline]
    fn torque(&mut self, _joint: usize, _plant: &JointPlant, _state: &JointPlantState, torque: f64) -> f64 {
        torque
    }
}

impl LoopHooks for () {}

/// A [`Fault`] with what it remembers (the frozen reading) and the loop's time, which the
/// caller sets with [`at`](Self::at) before each period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultInjector {
    fault: Fault,
    time: f64,
    /// The reading the frozen encoder repeats, once it has frozen.
    frozen: Option<f64>,
    /// Readings the fault has changed or passed so far (its active periods).
    periods: u64,
    /// Clock readings a jitter has offset so far.
    ticks: u64,
}

impl FaultInjector {
    /// `fault`, not yet started.
    pub fn new(fault: Fault) -> Self {
        FaultInjector { fault, time: 0.0, frozen: None, periods: 0, ticks: 0 }
    }

    /// The fault.
    pub fn fault(&self) -> &Fault {
        &self.fault
    }

    /// Sets the loop's time (s) of the coming period.
    pub fn at(&mut self, time: f64) {
        self.time = time;
    }

    fn on(&self, joint: usize) -> bool {
        let everywhere = matches!(self.fault.kind, FaultKind::Supply { .. });
        (everywhere || joint == self.fault.joint) && self.fault.active(self.time)
    }

    fn side_torque(plant: &JointPlant, state: &JointPlantState, side: Side) -> f64 {
        let (JointPlant::Pma(p), JointPlantState::Pma(s)) = (plant, state) else { return 0.0 };
        side_torque(p, s, side)
    }
}

/// The torque (N m, signed as it acts on θ) that one muscle of the pair adds at the state's
/// angle and pressure: `F r` for the left muscle, `-F r` for the right, hysteresis included
/// (its elements are already at this angle, so moving a copy there changes nothing).
fn side_torque(p: &crate::sim::plant::PmaJointPlant, s: &PmaJointPlantState, side: Side) -> f64 {
    let j = p.joint_params();
    let (el, er) = j.contractions(s.joint.angle);
    let (ll, lr) = j.lengths(s.joint.angle);
    let (cl, cr) = j.pressure_caps();
    match side {
        Side::Left => {
            let pressure = s.left.pressure.min(cl);
            let mut h = s.hysteresis.left;
            let f = j.left().muscle().force(el, pressure) + j.left().hysteresis().force(&mut h, ll, pressure);
            f * j.left().pulley_radius()
        }
        Side::Right => {
            let pressure = s.right.pressure.min(cr);
            let mut h = s.hysteresis.right;
            let f = j.right().muscle().force(er, pressure) + j.right().hysteresis().force(&mut h, lr, pressure);
            -f * j.right().pulley_radius()
        }
    }
}

/// A number in `[-1, 1]` from `k` (SplitMix64's finaliser): the same `k` gives the same value.
fn unit_noise(k: u64) -> f64 {
    let mut z = k.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

impl LoopHooks for FaultInjector {
    fn clock(&mut self, time: f64) -> Option<f64> {
        if !self.fault.active(self.time) {
            return Some(time);
        }
        match self.fault.kind {
            FaultKind::Stall => None,
            FaultKind::Jitter { amplitude } => {
                self.ticks += 1;
                Some(time + amplitude * unit_noise(self.ticks))
            }
            _ => Some(time),
        }
    }

    fn reading(&mut self, joint: usize, y: f64) -> f64 {
        if !self.on(joint) {
            return y;
        }
        let k = self.periods;
        self.periods += 1;
        match self.fault.kind {
            FaultKind::EncoderFrozen => *self.frozen.get_or_insert(y),
            FaultKind::EncoderDropped => f64::NAN,
            FaultKind::EncoderSpike { amplitude, every } => {
                if k.is_multiple_of(every as u64) {
                    (y + amplitude).clamp(-INPUT_BOUND, INPUT_BOUND)
                } else {
                    y
                }
            }
            FaultKind::EncoderDrift { rate } => y + rate * (self.time - self.fault.start),
            _ => y,
        }
    }

    fn latched(&mut self, joint: usize, plant: &JointPlant, state: &mut JointPlantState) {
        if !self.on(joint) {
            return;
        }
        let (JointPlant::Pma(p), JointPlantState::Pma(s)) = (plant, state) else { return };
        let supply = p.joint_params().supply_pressure();
        match self.fault.kind {
            FaultKind::Supply { fraction } => {
                s.left.setpoint = s.left.setpoint.min(fraction * supply);
                s.right.setpoint = s.right.setpoint.min(fraction * supply);
            }
            FaultKind::ValveStuckOpen(Side::Left) => s.left.setpoint = supply,
            FaultKind::ValveStuckOpen(Side::Right) => s.right.setpoint = supply,
            FaultKind::ValveStuckClosed(Side::Left) => s.left.setpoint = s.left.pressure,
            FaultKind::ValveStuckClosed(Side::Right) => s.right.setpoint = s.right.pressure,
            FaultKind::MuscleBurst(Side::Left) => (s.left.setpoint, s.left.pressure) = (0.0, 0.0),
            FaultKind::MuscleBurst(Side::Right) => (s.right.setpoint, s.right.pressure) = (0.0, 0.0),
            _ => {}
        }
    }

    fn torque(&mut self, joint: usize, plant: &JointPlant, state: &JointPlantState, torque: f64) -> f64 {
        if !self.on(joint) {
            return torque;
        }
        match self.fault.kind {
            FaultKind::MuscleLost(side) | FaultKind::MuscleBurst(side) => torque - Self::side_torque(plant, state, side),
            FaultKind::Hold { angle, stiffness, damping } => {
                let q: JointState = match state {
                    JointPlantState::Pma(s) => s.joint,
                    JointPlantState::Motor(s) => s.joint,
                };
                torque - stiffness * (q.angle - angle) - damping * q.velocity
            }
            _ => torque,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actuation::encoder::EncoderParams;
    use crate::actuation::joint::{AntagonisticJointParams, JointLoad};
    use crate::actuation::muscle::MuscleParams;
    use crate::actuation::valve::ValveParams;
    use crate::control::controller::{Controller, OutputLimits, Reference};
    use crate::control::joint_controller::{JointController, JointControllerState};
    use crate::control::pid::PidParams;
    use crate::safety::supervisor::{Mode, Reason, SafetyConfig, SupervisorParams, SupervisorState};
    use crate::sim::arm::{ArmPlant, ArmSample, Dynamics};
    use crate::sim::plant::PmaJointPlant;

    const TAU: f64 = 0.03;

    /// Default supervisors, limits ±1.2 rad; the pairs start at P0, so they run at once.
    fn supervisors(arm: &ArmPlant) -> [SupervisorParams; MAX_JOINTS] {
        core::array::from_fn(|i| arm.joint(i.min(arm.joints() - 1)).supervisor(&SafetyConfig::default(), (-1.2, 1.2)).unwrap())
    }

    /// Two equal pairs (no hysteresis, no noise), valves with a 30 ms lag and no delay, 4
    /// sub-steps of 0.25 ms; PID controllers.
    fn arm() -> (ArmPlant, [JointController; MAX_JOINTS]) {
        let enc = EncoderParams::new(1 << 20, 0.0).unwrap();
        let load = JointLoad::new(0.05, 0.0, 0.0, 0.0, 0.05).unwrap();
        let pj = AntagonisticJointParams::new(MuscleParams::festo_mas20(0.3).unwrap(), 0.03, 0.125, 3e5, 6e5, load).unwrap();
        let p = PmaJointPlant::new(pj, ValveParams::new(6e5, 10.0, TAU, 0.0).unwrap(), enc, 1e-3, 4).unwrap();
        let pid = JointController::Pid(PidParams::new(1.0e5, 1.0e5, 1.0e3, 2e-3, 1e-3, OutputLimits::symmetric(3e5).unwrap()).unwrap());
        (ArmPlant::new(&[JointPlant::Pma(p); 2]).unwrap(), [pid; MAX_JOINTS])
    }

    /// Runs `periods` periods of the arm held still at `q` (external dynamics, 4 sub-steps),
    /// the reference at 0.1 rad, with `fault`; returns every period's sample, the pressures
    /// after each sub-step of joint `fault.joint()`, and the torques of every sub-step.
    fn run(fault: Fault, periods: usize, q: f64) -> (std::vec::Vec<ArmSample>, std::vec::Vec<(f64, f64)>, std::vec::Vec<[f64; 2]>) {
        let (arm, ctrls) = arm();
        let mut s = arm.initial_state(&[q; MAX_JOINTS], 1);
        let mut cs: [JointControllerState; MAX_JOINTS] = core::array::from_fn(|i| ctrls[i].initial_state(q));
        let mut q7 = [JointState::default(); MAX_JOINTS];
        q7[0] = JointState { angle: q, velocity: 0.2 };
        q7[1] = q7[0];
        let mut inj = FaultInjector::new(fault);
        let sups = supervisors(&arm);
        let mut ss = arm.supervisor_states(&s, &sups);
        let (mut samples, mut pressures, mut torques) = (std::vec::Vec::new(), std::vec::Vec::new(), std::vec::Vec::new());
        let j = fault.joint();
        let pressure = |s: &crate::sim::arm::ArmState| match &s.joints[j] {
            JointPlantState::Pma(p) => (p.left.pressure, p.right.pressure),
            _ => unreachable!(),
        };
        for k in 0..periods {
            inj.at(k as f64 * 1e-3);
            let t = k as f64 * 1e-3;
            let out = arm.period_step_with(&mut s, &ctrls, &mut cs, &sups, &mut ss, &[Reference::hold(0.1); MAX_JOINTS], &Dynamics::External(q7), t, &mut inj);
            pressures.push(pressure(&s));
            torques.push([out.torque[0], out.torque[1]]);
            for _ in 0..3 {
                let t = arm.external_substep_with(&mut s, &q7, &mut inj);
                pressures.push(pressure(&s));
                torques.push([t[0], t[1]]);
            }
            samples.push(out);
        }
        (samples, pressures, torques)
    }

    #[test]
    fn encoder_faults_change_only_the_faulty_joints_reading_in_the_window() {
        let q = 0.05;
        // Readings of the healthy run: the truth, quantised (2^20 counts).
        let (healthy, _, _) = run(Fault::new(FaultKind::EncoderDropped, 1, 100.0, f64::INFINITY).unwrap(), 30, q);
        let y = healthy[0].measured[1];
        assert!((y - q).abs() < 1e-5);
        let window = |kind| run(Fault::new(kind, 1, 0.0095, 0.0195).unwrap(), 30, q).0;
        // Periods 10..19 (t = k ms) are in the window.
        let inside = |k: usize| (10..20).contains(&k);
        for (k, s) in window(FaultKind::EncoderDropped).iter().enumerate() {
            assert_eq!(s.measured[1].is_nan(), inside(k), "period {k}");
            assert_eq!(s.measured[0], y);
            assert!(s.command[1].is_finite());
        }
        for (k, s) in window(FaultKind::EncoderDrift { rate: 2.0 }).iter().enumerate() {
            let drift = if inside(k) { 2.0 * (k as f64 * 1e-3 - 0.0095) } else { 0.0 };
            assert!((s.measured[1] - (y + drift)).abs() < 1e-12, "period {k}");
        }
        for (k, s) in window(FaultKind::EncoderSpike { amplitude: 0.5, every: 4 }).iter().enumerate() {
            // Jumps at the window's 1st, 5th and 9th period: 10, 14, 18.
            let jump = if [10, 14, 18].contains(&k) { 0.5 } else { 0.0 };
            assert_eq!(s.measured[1], y + jump, "period {k}");
        }
        // Frozen: the joint is held still, so give it a moving truth instead.
        let (arm, ctrls) = arm();
        let mut s = arm.initial_state(&[0.0; MAX_JOINTS], 1);
        let mut cs: [JointControllerState; MAX_JOINTS] = core::array::from_fn(|i| ctrls[i].initial_state(0.0));
        let mut inj = FaultInjector::new(Fault::new(FaultKind::EncoderFrozen, 0, 0.0045, 0.0085).unwrap());
        let sups = supervisors(&arm);
        let mut ss = arm.supervisor_states(&s, &sups);
        for k in 0..12 {
            let mut q7 = [JointState::default(); MAX_JOINTS];
            q7[0].angle = 0.01 * k as f64;
            inj.at(k as f64 * 1e-3);
            let out = arm.period_step_with(&mut s, &ctrls, &mut cs, &sups, &mut ss, &[Reference::hold(0.0); MAX_JOINTS], &Dynamics::External(q7), k as f64 * 1e-3, &mut inj);
            let truth = 0.01 * if (5..9).contains(&k) { 5.0 } else { k as f64 };
            assert!((out.measured[0] - truth).abs() < 1e-5, "period {k}: {}", out.measured[0]);
        }
    }

    /// A valve stuck closed keeps its muscle's pressure exactly constant while its partner
    /// still follows the controller; once it frees, the pressure moves again.
    /// A stall over periods 10-12 (t = 10, 11, 12 ms in [9.5, 12.5) ms): those periods step
    /// no supervisor or controller (modes, commands and controller terms stay as period 9 left
    /// them, the valves keep their set-points), and period 13 reads its true time, 4 ms after
    /// the last step at 9 ms, past the 1.5 ms watchdog: both joints go Running → SafeStop
    /// (watchdog) at 13 ms, and the vent starts (the command never jumps: it falls by at most
    /// the vent step, 100 Pa a period). Without the fault no joint ever stops.
    #[test]
    fn a_stall_fires_the_watchdog_when_the_loop_comes_back() {
        let (samples, _, _) = run(Fault::new(FaultKind::Stall, 0, 0.0095, 0.0125).unwrap(), 30, 0.05);
        for k in 10..13 {
            assert_eq!(samples[k].command, samples[9].command, "period {k}");
            assert_eq!(samples[k].terms, samples[9].terms);
            assert_eq!(samples[k].mode[..2], [Mode::Running; 2]);
            assert!(samples[k].transition.iter().all(|t| t.is_none()));
        }
        for j in 0..2 {
            let t = samples[13].transition[j].unwrap();
            assert_eq!((t.from, t.to, t.reason, t.time), (Mode::Running, Mode::SafeStop, Reason::Watchdog, 13.0 * 1e-3));
            for k in 14..30 {
                assert_eq!(samples[k].mode[j], Mode::SafeStop);
                assert!(samples[k].transition[j].is_none());
                assert!((samples[k].command[j] - samples[k - 1].command[j]).abs() <= 100.0 + 1e-9);
            }
        }
        let (healthy, _, _) = run(Fault::new(FaultKind::Stall, 0, 1.0, 2.0).unwrap(), 30, 0.05);
        assert!(healthy.iter().all(|s| s.mode[..2] == [Mode::Running; 2]));
    }

    /// A stall during the soft start (both pairs from 0 Pa: 2000 periods of ramp) stops them
    /// from Starting: Starting → SafeStop (watchdog), and a deliberate reset goes back to
    /// Starting (reset) and the ramp, which the next periods continue from where it stood.
    #[test]
    fn a_stall_in_the_soft_start_stops_it_and_a_reset_restarts_it() {
        let (arm, ctrls) = arm();
        let mut s = arm.initial_state(&[0.0; MAX_JOINTS], 1);
        for st in s.joints.iter_mut() {
            if let JointPlantState::Pma(p) = st {
                (p.left.pressure, p.right.pressure) = (0.0, 0.0);
            }
        }
        let mut cs: [JointControllerState; MAX_JOINTS] = core::array::from_fn(|i| ctrls[i].initial_state(0.0));
        let sups = supervisors(&arm);
        let mut ss = arm.supervisor_states(&s, &sups);
        let mut inj = FaultInjector::new(Fault::new(FaultKind::Stall, 1, 0.0045, 0.0065).unwrap());
        let q = [JointState::default(); MAX_JOINTS];
        let mut step = |k: usize, s: &mut crate::sim::arm::ArmState, ss: &mut [SupervisorState; MAX_JOINTS], cs: &mut [JointControllerState; MAX_JOINTS]| {
            inj.at(k as f64 * 1e-3);
            arm.period_step_with(s, &ctrls, cs, &sups, ss, &[Reference::hold(0.0); MAX_JOINTS], &Dynamics::External(q), k as f64 * 1e-3, &mut inj)
        };
        for k in 0..7 {
            let out = step(k, &mut s, &mut ss, &mut cs);
            assert_eq!(out.mode[..2], [Mode::Starting; 2], "period {k}");
        }
        let out = step(7, &mut s, &mut ss, &mut cs);
        let t = out.transition[0].unwrap();
        assert_eq!((t.from, t.to, t.reason), (Mode::Starting, Mode::SafeStop, Reason::Watchdog));
        let ramped = ss[0].output;
        assert!(ramped[0] > 0.0 && ramped[0] < 3e5);
        for j in 0..2 {
            sups[j].reset(&mut ss[j], 0.008);
            let t = ss[j].last_transition.unwrap();
            assert_eq!((t.from, t.to, t.reason), (Mode::SafeStop, Mode::Starting, Reason::Reset));
        }
        let out = step(8, &mut s, &mut ss, &mut cs);
        assert_eq!(out.mode[..2], [Mode::Starting; 2]);
        assert!(ss[0].output[0] > ramped[0], "the ramp goes on from where it stood");
    }

    /// Jitter: two clock readings lie `T + a (n_k - n_{k-1})` apart, at most `T + 2a`. With
    /// a = 0.2 ms that is at most 1.4 ms, inside the 1.5 ms watchdog: 2000 periods run. With
    /// a = 0.45 ms (up to 1.9 ms) the joints stop on the watchdog in the first period whose
    /// gap from the one before exceeds 1.5 ms (or is not positive), found from the clock
    /// readings a fresh injector gives.
    #[test]
    fn jitter_fires_the_watchdog_only_past_its_timeout() {
        let calm = run(Fault::new(FaultKind::Jitter { amplitude: 2e-4 }, 0, 0.0, f64::INFINITY).unwrap(), 2000, 0.05).0;
        assert!(calm.iter().all(|s| s.mode[..2] == [Mode::Running; 2]));
        let fault = Fault::new(FaultKind::Jitter { amplitude: 4.5e-4 }, 0, 0.0, f64::INFINITY).unwrap();
        let mut clock = FaultInjector::new(fault);
        let mut last = f64::NAN;
        let mut first = None;
        for k in 0..2000 {
            clock.at(k as f64 * 1e-3);
            let t = clock.clock(k as f64 * 1e-3).unwrap();
            assert!((t - k as f64 * 1e-3).abs() <= 4.5e-4);
            if k > 0 && first.is_none() && !(t > last && t - last <= 1.5e-3) {
                first = Some(k);
            }
            last = t;
        }
        let first = first.expect("a 0.45 ms jitter exceeds the timeout within 2 s");
        let shaky = run(fault, first + 2, 0.05).0;
        assert!(shaky[..first].iter().all(|s| s.mode[..2] == [Mode::Running; 2]));
        for j in 0..2 {
            assert_eq!(shaky[first].transition[j].unwrap().reason, Reason::Watchdog, "joint {j}");
        }
        assert!(Fault::new(FaultKind::Jitter { amplitude: -1e-3 }, 0, 0.0, 1.0).is_err());
        assert!(Fault::new(FaultKind::Jitter { amplitude: 2.0 }, 0, 0.0, 1.0).is_err());
        assert!(!fault.acts_on_actuator() && !Fault::new(FaultKind::Stall, 0, 0.0, 1.0).unwrap().acts_on_actuator());
    }

    #[test]
    fn stuck_closed_valve_holds_its_pressure() {
        let (_, p, _) = run(Fault::new(FaultKind::ValveStuckClosed(Side::Left), 0, 0.0195, 0.0595).unwrap(), 80, 0.0);
        // Sub-step index 4k is the end of period k's first sub-step.
        let held = p[4 * 20 - 1].0;
        assert!((held - 3e5).abs() > 1e3, "the pressure moved before the fault");
        for i in 4 * 20..4 * 60 {
            assert_eq!(p[i].0, held, "sub-step {i}");
        }
        assert!(p[4 * 20 + 10].1 != p[4 * 20].1, "the right valve still acts");
        assert!(p[4 * 79].0 != held);
    }

    /// Stuck open: set-point at the supply from the fault's first period on, so the
    /// pressure is `S - (S - p₀) e^{-t/τ}` sub-step by sub-step (exact for the discrete lag).
    #[test]
    fn stuck_open_valve_fills_to_the_supply_at_the_valve_lag() {
        let (_, p, _) = run(Fault::new(FaultKind::ValveStuckOpen(Side::Right), 0, 0.0, f64::INFINITY).unwrap(), 200, 0.0);
        let h = 0.25e-3;
        for (i, (_, pr)) in p.iter().enumerate() {
            let expect = 6e5 - 3e5 * libm::exp(-((i + 1) as f64) * h / TAU);
            assert!((pr - expect).abs() < 1e-6, "sub-step {i}: {pr} vs {expect}");
        }
    }

    /// No supply: both muscles of every pair empty as `p₀ e^{-t/τ}`, whatever the controller
    /// asks; half the supply caps both set-points at 3 bar, so no muscle gets above it.
    #[test]
    fn supply_loss_empties_the_muscles_at_the_valve_lag() {
        let (_, _, faulty) = run(Fault::new(FaultKind::Supply { fraction: 0.0 }, 1, 0.0, f64::INFINITY).unwrap(), 50, 0.02);
        let (_, _, healthy) = run(Fault::new(FaultKind::Supply { fraction: 0.0 }, 1, 100.0, f64::INFINITY).unwrap(), 50, 0.02);
        // One supply line: joint 0 loses it as joint 1 does (the same torque), unlike in health.
        assert!(faulty.iter().all(|t| t[0] == t[1]));
        assert!((faulty[199][0] - healthy[199][0]).abs() > 0.1);
        let (_, p, _) = run(Fault::new(FaultKind::Supply { fraction: 0.0 }, 1, 0.0, f64::INFINITY).unwrap(), 200, 0.0);
        let h = 0.25e-3;
        for (i, (pl, pr)) in p.iter().enumerate() {
            let expect = 3e5 * libm::exp(-((i + 1) as f64) * h / TAU);
            assert!((pl - expect).abs() < 1e-6 && (pr - expect).abs() < 1e-6, "sub-step {i}");
        }
        let (_, p, _) = run(Fault::new(FaultKind::Supply { fraction: 0.5 }, 1, 0.0, f64::INFINITY).unwrap(), 200, -0.05);
        assert!(p.iter().all(|&(l, r)| l <= 3e5 + 1e-9 && r <= 3e5 + 1e-9));
        assert!(p.iter().any(|&(_, r)| r < 2.9e5), "the controller still lowers one side");
    }

    /// A lost left muscle leaves only the right one's pull: `-F_R(ε_R, P_R) r` (no
    /// hysteresis here), from Eq. 1 with the pressure the right valve reached; the healthy
    /// joint 1, with the same pressures, gets `F_L r - F_R r`.
    #[test]
    fn a_lost_muscle_leaves_only_its_partners_torque() {
        let q = 0.03;
        let (_, p, t) = run(Fault::new(FaultKind::MuscleLost(Side::Left), 0, 0.0, f64::INFINITY).unwrap(), 20, q);
        let m = MuscleParams::festo_mas20(0.3).unwrap();
        let er = 0.125 - 0.03 * q / 0.3;
        for (i, (tau, (pl, pr))) in t.iter().zip(&p).enumerate() {
            let right = -m.force(er, *pr) * 0.03;
            assert!((tau[0] - right).abs() < 1e-9, "sub-step {i}: {} vs {right}", tau[0]);
            // Joint 1 sees the same readings and commands, so the same pressures: both pull.
            let el = 0.125 + 0.03 * q / 0.3;
            assert!((tau[1] - (m.force(el, *pl) * 0.03 + right)).abs() < 1e-9, "joint 1 keeps both muscles");
        }
    }

    /// A burst left muscle is empty from the fault's first period (0 Pa at every sub-step,
    /// whatever its valve is sent) and pulls nothing, so the torque is the right one's alone,
    /// `-F_R(ε_R, P_R) r`; before the fault (t < 5 ms) the pressure is the valve's.
    #[test]
    fn a_burst_muscle_is_empty_and_leaves_only_its_partners_torque() {
        let q = 0.03;
        let (_, p, t) = run(Fault::new(FaultKind::MuscleBurst(Side::Left), 0, 0.0045, f64::INFINITY).unwrap(), 20, q);
        let m = MuscleParams::festo_mas20(0.3).unwrap();
        let er = 0.125 - 0.03 * q / 0.3;
        assert!(p[..20].iter().all(|&(l, _)| l > 2.9e5), "before the burst the muscle holds about P0");
        for (i, (tau, (pl, pr))) in t.iter().zip(&p).enumerate().skip(20) {
            assert_eq!(*pl, 0.0, "sub-step {i}");
            let right = -m.force(er, *pr) * 0.03;
            assert!((tau[0] - right).abs() < 1e-9, "sub-step {i}: {} vs {right}", tau[0]);
        }
    }

    /// The hold adds `-k (θ - θ_h) - c θ̇` to the actuator torque while it lasts.
    #[test]
    fn hold_adds_a_spring_damper_torque() {
        let hold = FaultKind::Hold { angle: 0.01, stiffness: 100.0, damping: 2.0 };
        let (_, _, plain) = run(Fault::new(hold, 1, 100.0, f64::INFINITY).unwrap(), 20, 0.05);
        let (_, _, held) = run(Fault::new(hold, 1, 0.0, 0.0095).unwrap(), 20, 0.05);
        for (i, (a, b)) in plain.iter().zip(&held).enumerate() {
            let expect = if i < 40 { -100.0 * 0.04 - 2.0 * 0.2 } else { 0.0 };
            assert!((b[1] - a[1] - expect).abs() < 1e-9, "sub-step {i}");
            assert_eq!(a[0], b[0]);
        }
    }

    #[test]
    fn parameters_are_validated() {
        let e = |k, j, a, b| Fault::new(k, j, a, b).unwrap_err().name;
        assert_eq!(e(FaultKind::EncoderFrozen, MAX_JOINTS, 0.0, 1.0), "joint");
        assert_eq!(e(FaultKind::EncoderFrozen, 0, -1.0, 1.0), "start");
        assert_eq!(e(FaultKind::EncoderFrozen, 0, f64::NAN, 1.0), "start");
        assert_eq!(e(FaultKind::EncoderFrozen, 0, 1.0, 1.0), "end");
        assert_eq!(e(FaultKind::EncoderFrozen, 0, 1.0, f64::NAN), "end");
        assert_eq!(e(FaultKind::EncoderSpike { amplitude: 0.1, every: 0 }, 0, 0.0, 1.0), "every");
        assert_eq!(e(FaultKind::EncoderSpike { amplitude: f64::INFINITY, every: 1 }, 0, 0.0, 1.0), "amplitude");
        assert_eq!(e(FaultKind::EncoderDrift { rate: 2e3 }, 0, 0.0, 1.0), "rate");
        assert_eq!(e(FaultKind::Supply { fraction: 1.5 }, 0, 0.0, 1.0), "fraction");
        assert_eq!(e(FaultKind::Hold { angle: 0.0, stiffness: -1.0, damping: 0.0 }, 0, 0.0, 1.0), "stiffness");
        assert_eq!(e(FaultKind::Hold { angle: 0.0, stiffness: 1.0, damping: f64::NAN }, 0, 0.0, 1.0), "damping");
        let f = Fault::new(FaultKind::Supply { fraction: 0.5 }, 2, 1.0, f64::INFINITY).unwrap();
        assert!(f.acts_on_actuator() && f.active(1.0) && !f.active(0.999) && f.active(1e9));
        assert!(!Fault::new(FaultKind::EncoderDropped, 0, 0.0, 1.0).unwrap().acts_on_actuator());
    }

    /// A lost right muscle leaves only the left one's pull, `F_L(ε_L, P_L) r` (Eq. 1), the
    /// mirror of the case above.
    #[test]
    fn a_lost_right_muscle_leaves_only_the_left_ones_torque() {
        let q = -0.02;
        let (_, p, t) = run(Fault::new(FaultKind::MuscleLost(Side::Right), 0, 0.0, f64::INFINITY).unwrap(), 20, q);
        let m = MuscleParams::festo_mas20(0.3).unwrap();
        let el = 0.125 + 0.03 * q / 0.3;
        for (i, (tau, (pl, _))) in t.iter().zip(&p).enumerate() {
            let left = m.force(el, *pl) * 0.03;
            assert!((tau[0] - left).abs() < 1e-9, "sub-step {i}: {} vs {left}", tau[0]);
        }
    }

    /// The torque of one side includes its muscle's hysteresis: with every Maxwell-slip
    /// element at its break deflection the loop adds its half-width scaled by the pressure
    /// over the reference 6 bar, +20 N · 6/6 on the left (elements at +x_i), -20 N · 3/6 on
    /// the right (at -x_i), so the sides give `(F_L + 20 N) r` and `-(F_R - 10 N) r`.
    #[test]
    fn a_sides_torque_includes_its_hysteresis() {
        use crate::actuation::hysteresis::MaxwellSlipParams;
        let load = JointLoad::new(0.05, 0.0, 0.0, 0.0, 0.05).unwrap();
        let m = MuscleParams::festo_mas20(0.3).unwrap();
        let pj = AntagonisticJointParams::new(m, 0.03, 0.125, 3e5, 6e5, load).unwrap().with_hysteresis(MaxwellSlipParams::new(20.0, 0.004, 6e5).unwrap());
        let enc = EncoderParams::new(1 << 20, 0.0).unwrap();
        let plant = PmaJointPlant::new(pj, ValveParams::new(6e5, 10.0, TAU, 0.0).unwrap(), enc, 1e-3, 4).unwrap();
        let q = 0.04;
        let mut s = plant.initial_state(q, 1);
        (s.left.pressure, s.right.pressure) = (6e5, 3e5);
        s.hysteresis.left.deflection = [1.0; 4];
        s.hysteresis.right.deflection = [-1.0; 4];
        let (el, er) = (0.125 + 0.03 * q / 0.3, 0.125 - 0.03 * q / 0.3);
        let left = (m.force(el, 6e5) + 20.0) * 0.03;
        let right = -(m.force(er, 3e5) - 10.0) * 0.03;
        assert!((side_torque(&plant, &s, Side::Left) - left).abs() < 1e-9);
        assert!((side_torque(&plant, &s, Side::Right) - right).abs() < 1e-9);
        // The copy moved, not the state: the elements stay where they were.
        assert_eq!(s.hysteresis.left.deflection, [1.0; 4]);
    }

    /// Half the supply caps both set-points at 3 bar: the side the controller raises stays
    /// at the cap (its valve's set-point 3 bar, not far below).
    #[test]
    fn half_the_supply_holds_the_raised_side_at_half_the_supply() {
        let (_, p, _) = run(Fault::new(FaultKind::Supply { fraction: 0.5 }, 1, 0.0, f64::INFINITY).unwrap(), 100, -0.05);
        assert!(p.iter().all(|&(l, _)| (l - 3e5).abs() < 1e-6), "{:?}", p.iter().map(|x| x.0).fold(f64::INFINITY, f64::min));
    }

    /// A fault is active from its start (included) to its end (excluded), and gives back what
    /// it was made from; the loop without faults (`()`) changes no reading and no torque.
    #[test]
    fn the_window_is_half_open_and_the_accessors_return_the_fault() {
        let kind = FaultKind::EncoderDrift { rate: 0.5 };
        let f = Fault::new(kind, 3, 0.5, 2.0).unwrap();
        assert_eq!((f.kind(), f.joint(), f.start(), f.end()), (kind, 3, 0.5, 2.0));
        assert!(!f.active(0.499) && f.active(0.5) && f.active(1.999) && !f.active(2.0));
        assert_eq!(FaultInjector::new(f).fault(), &f);
        let (arm, _) = arm();
        let s = arm.initial_state(&[0.0; MAX_JOINTS], 1);
        assert_eq!(().reading(1, 0.3), 0.3);
        assert_eq!(().torque(0, arm.joint(0), &s.joints[0], -2.5), -2.5);
    }

    /// The left valve stuck open fills its muscle as the right one does above, `S - (S - p₀)
    /// e^{-t/τ}`; the right valve stuck closed keeps its pressure exactly (P0: the joint held at
    /// 0 rad, the fault from the start).
    #[test]
    fn the_left_valve_sticks_open_and_the_right_one_closed() {
        let (_, p, _) = run(Fault::new(FaultKind::ValveStuckOpen(Side::Left), 0, 0.0, f64::INFINITY).unwrap(), 200, 0.0);
        let h = 0.25e-3;
        for (i, (pl, _)) in p.iter().enumerate() {
            let expect = 6e5 - 3e5 * libm::exp(-((i + 1) as f64) * h / TAU);
            assert!((pl - expect).abs() < 1e-6, "sub-step {i}: {pl} vs {expect}");
        }
        let (_, p, _) = run(Fault::new(FaultKind::ValveStuckClosed(Side::Right), 0, 0.0, f64::INFINITY).unwrap(), 100, 0.0);
        assert!(p.iter().all(|&(_, pr)| pr == 3e5));
        assert!(p.iter().any(|&(pl, _)| (pl - 3e5).abs() > 1e3), "the left valve still acts");
    }

    /// Half the supply caps only what lies above it: the lowered side's set-points (below
    /// 3 bar) are the healthy run's, so its pressures are too.
    #[test]
    fn half_the_supply_leaves_the_lowered_side_as_in_health() {
        let (_, faulty, _) = run(Fault::new(FaultKind::Supply { fraction: 0.5 }, 1, 0.0, f64::INFINITY).unwrap(), 100, -0.05);
        let (_, healthy, _) = run(Fault::new(FaultKind::Supply { fraction: 0.5 }, 1, 100.0, f64::INFINITY).unwrap(), 100, -0.05);
        assert!(healthy.iter().any(|&(_, r)| r < 2.9e5));
        for (i, (f, h)) in faulty.iter().zip(&healthy).enumerate() {
            assert!((f.1 - h.1).abs() < 1e-6, "sub-step {i}: {} vs {}", f.1, h.1);
        }
    }
}
