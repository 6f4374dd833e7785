//! An arm of up to [`MAX_JOINTS`] joints under decentralized control (paper Fig. 10).
//!
//! Each joint is a geared DC motor or an antagonistic PMA pair, in any order (the paper's
//! arm: joint 1 a motor, joints 2-6 pairs); each joint has its own controller that sees only
//! its own encoder. Arrays have [`MAX_JOINTS`] entries of which the first
//! [`ArmPlant::joints`] are used, so nothing allocates. One control period ([`ArmPlant::period`]):
//! read every encoder, step every joint's safety supervisor with its controller
//! ([`crate::safety::supervisor`]: the controller commands only while the supervisor runs),
//! drive every actuator with what the supervisor lets through. When one joint is stopped,
//! every joint stops from the next period on. The dynamics
//! are either the paper's decoupled per-joint model (Eq. 2, coupling entering as the
//! caller's disturbance torques: [`Dynamics::Decoupled`]) or those of a multibody
//! simulator that hands in the joint states and takes back actuator torques
//! ([`Dynamics::External`]), as the MuJoCo plant of the Python package does.

use crate::control::controller::{Controller, Reference, Terms};
use crate::actuation::joint::JointState;
use crate::control::joint_controller::{JointController, JointControllerState};
use crate::control::pressure_loop::{PressureLoopParams, PressureLoopState};
use crate::safety::pressure_check::{PressureCheckParams, PressureCheckState};
use crate::safety::supervisor::{ActuatorCommand, Mode, Reason, SafetyConfig, SupervisorParams, SupervisorState, Transition};
use crate::sim::fault::LoopHooks;
use crate::sim::plant::{Actuation, MotorJointPlant, MotorJointPlantState, Plant, PmaJointPlant, PmaJointPlantState};
use crate::MAX_JOINTS;

/// One joint's plant: a motor or a PMA pair.
// The pair is the larger variant; boxing it would need the heap this crate does without.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointPlant {
    /// Geared DC motor; command in V.
    Motor(MotorJointPlant),
    /// Antagonistic PMA pair; command ΔP in Pa.
    Pma(PmaJointPlant),
}

/// Data of a [`JointPlant`].
#[allow(clippy::large_enum_variant)] // as JointPlant: no heap
#[derive(Debug, Clone, PartialEq)]
pub enum JointPlantState {
    /// Motor joint data.
    Motor(MotorJointPlantState),
    /// PMA joint data.
    Pma(PmaJointPlantState),
}

macro_rules! dispatch {
    ($plant:expr, $state:expr, |$p:ident, $s:ident| $body:expr, $mismatch:expr) => {
        match ($plant, $state) {
            (JointPlant::Motor($p), JointPlantState::Motor($s)) => $body,
            (JointPlant::Pma($p), JointPlantState::Pma($s)) => $body,
            _ => $mismatch,
        }
    };
}

impl JointPlant {
    /// At rest at `angle`, sensor noise seeded by `seed`.
    pub fn initial_state(&self, angle: f64, seed: u64) -> JointPlantState {
        match self {
            JointPlant::Motor(p) => JointPlantState::Motor(p.initial_state(angle, seed)),
            JointPlant::Pma(p) => JointPlantState::Pma(p.initial_state(angle, seed)),
        }
    }

    /// Controller period T, s.
    pub fn period(&self) -> f64 {
        match self {
            JointPlant::Motor(p) => p.period(),
            JointPlant::Pma(p) => p.period(),
        }
    }

    /// The safety supervisor of this joint: `config` with the joint's `angle_limits` (rad),
    /// its actuator's ranges and its period; validated as [`SupervisorParams::pma`].
    pub fn supervisor(&self, config: &SafetyConfig, angle_limits: (f64, f64)) -> Result<SupervisorParams, crate::ParamError> {
        match self {
            JointPlant::Motor(p) => SupervisorParams::motor(config, p.motor_params(), angle_limits, p.period()),
            JointPlant::Pma(p) => SupervisorParams::pma(config, p.joint_params(), angle_limits, p.period()),
        }
    }
}

/// How the joints move during a period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Dynamics {
    /// Each joint integrates its own Eq. 2 under these external torques (N m), e.g.
    /// coupling and contact as disturbances.
    Decoupled([f64; MAX_JOINTS]),
    /// Another simulator integrates; these are the joint states at the sampling instant.
    External([JointState; MAX_JOINTS]),
}

/// One logged period of the arm.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ArmSample {
    /// References used.
    pub reference: [Reference; MAX_JOINTS],
    /// Encoder readings the controllers got, rad.
    pub measured: [f64; MAX_JOINTS],
    /// True joint states at the sampling instant.
    pub joint: [JointState; MAX_JOINTS],
    /// Commands the supervisors let through (V for the motor, ΔP in Pa for PMA joints): while
    /// running the controller's after the supervisor's limits (so the controller's own
    /// command unless the slew limit binds), otherwise `(P_L - P_R) / 2`.
    pub command: [f64; MAX_JOINTS],
    /// Each supervisor's mode after the period's step.
    pub mode: [Mode; MAX_JOINTS],
    /// The reference position each controller saw, rad: the reference's, unless the joint's
    /// contact reaction yields (`safety::contact`), then the rejoining one.
    pub seen: [f64; MAX_JOINTS],
    /// The transition each supervisor made in this period, if any.
    pub transition: [Option<Transition>; MAX_JOINTS],
    /// What reached each actuator.
    pub actuation: [Actuation; MAX_JOINTS],
    /// The pressure gauges' readings (left, right) at the sampling instant, Pa; NaN for a
    /// joint without gauges (and a motor).
    pub gauges: [[f64; 2]; MAX_JOINTS],
    /// Actuator torque of the period's first sub-step for [`Dynamics::External`] (N m); the
    /// external torque for [`Dynamics::Decoupled`].
    pub torque: [f64; MAX_JOINTS],
    /// Controller terms.
    pub terms: [Terms; MAX_JOINTS],
}

/// The arm's joint plants (all with the same period), in joint order, and each pair's inner
/// pressure loop where one is set ([`with_pressure_loop`](Self::with_pressure_loop)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmPlant {
    joints: [JointPlant; MAX_JOINTS],
    n: usize,
    loops: [Option<[PressureLoopParams; 2]>; MAX_JOINTS],
    checks: [Option<PressureCheckParams>; MAX_JOINTS],
}

/// Data of an [`ArmPlant`].
#[derive(Debug, Clone, PartialEq)]
pub struct ArmState {
    /// Per-joint data; the first [`ArmPlant::joints`] entries are used.
    pub joints: [JointPlantState; MAX_JOINTS],
    /// Each pair's pressure loops (left, right), used where the plant has them.
    pub loops: [[PressureLoopState; 2]; MAX_JOINTS],
    /// Each pair's pressure-plausibility check, used where the plant has one.
    pub checks: [PressureCheckState; MAX_JOINTS],
}

impl ArmPlant {
    /// One to [`MAX_JOINTS`] joint plants; they must share one controller period.
    pub fn new(joints: &[JointPlant]) -> Result<Self, crate::ParamError> {
        let n = joints.len();
        if n == 0 || n > MAX_JOINTS {
            return Err(crate::ParamError { name: "joints (count)", value: n as f64, min: 1.0, max: MAX_JOINTS as f64, min_open: false, max_open: false });
        }
        let t = joints[0].period();
        for j in joints {
            let p = j.period();
            if p != t {
                return Err(crate::ParamError { name: "period (every joint's)", value: p, min: t, max: t, min_open: false, max_open: false });
            }
        }
        // Unused entries repeat the first joint; they are never stepped.
        Ok(ArmPlant { joints: core::array::from_fn(|i| joints[if i < n { i } else { 0 }]), n, loops: [None; MAX_JOINTS], checks: [None; MAX_JOINTS] })
    }

    /// This arm with joint `joint`'s valves driven by the inner pressure loops `loops` (left,
    /// right: [`crate::control::pressure_loop`], part of the control software, so designed
    /// from the model) on the joint's gauges: the supervisor's pressures become the loops'
    /// set-points instead of going to the valves open loop. Refused (`ParamError` naming
    /// `pressure_loop (joint without pressure sensors)` and the joint's index) for a motor or
    /// a pair without gauges.
    pub fn with_pressure_loop(self, joint: usize, loops: [PressureLoopParams; 2]) -> Result<Self, crate::ParamError> {
        let has = joint < self.n && matches!(&self.joints[joint], JointPlant::Pma(p) if p.pressure_sensors().is_some());
        if !has {
            return Err(crate::ParamError { name: "pressure_loop (joint without pressure sensors)", value: joint as f64, min: 0.0, max: -1.0, min_open: false, max_open: false });
        }
        let mut out = self;
        out.loops[joint] = Some(loops);
        Ok(out)
    }

    /// This arm with joint `joint`'s gauges checked against `check`'s valve model
    /// ([`crate::safety::pressure_check`]; from the model): a persistent mismatch stops the
    /// joint's supervisor with [`Reason::Pressure`] in the period it is found. Refused as
    /// [`with_pressure_loop`](Self::with_pressure_loop) is, for a joint without gauges.
    pub fn with_pressure_check(self, joint: usize, check: PressureCheckParams) -> Result<Self, crate::ParamError> {
        let has = joint < self.n && matches!(&self.joints[joint], JointPlant::Pma(p) if p.pressure_sensors().is_some());
        if !has {
            return Err(crate::ParamError { name: "pressure_check (joint without pressure sensors)", value: joint as f64, min: 0.0, max: -1.0, min_open: false, max_open: false });
        }
        let mut out = self;
        out.checks[joint] = Some(check);
        Ok(out)
    }

    /// Joint `i`'s pressure loops, if it has them.
    pub fn pressure_loop(&self, i: usize) -> Option<&[PressureLoopParams; 2]> {
        self.loops.get(i).and_then(|l| l.as_ref())
    }

    /// Number of joints.
    pub fn joints(&self) -> usize {
        self.n
    }

    /// Joint `i`'s plant.
    pub fn joint(&self, i: usize) -> &JointPlant {
        &self.joints[i]
    }

    /// Controller period T, s.
    pub fn period(&self) -> f64 {
        self.joints[0].period()
    }

    /// At rest at `angles` (the first [`joints`](Self::joints) are used); joint `i`'s sensor
    /// noise is seeded by `seed + i`.
    pub fn initial_state(&self, angles: &[f64; MAX_JOINTS], seed: u64) -> ArmState {
        let joints: [JointPlantState; MAX_JOINTS] = core::array::from_fn(|i| self.joints[i].initial_state(angles[i], seed.wrapping_add(i as u64)));
        let loops = core::array::from_fn(|i| match (&self.loops[i], &joints[i]) {
            (Some(l), JointPlantState::Pma(s)) => [l[0].initial_state(s.left.pressure), l[1].initial_state(s.right.pressure)],
            _ => [PressureLoopState::default(); 2],
        });
        let checks = core::array::from_fn(|i| match (&self.checks[i], &joints[i]) {
            (Some(c), JointPlantState::Pma(s)) => c.initial_state([s.left.pressure, s.right.pressure]),
            _ => PressureCheckState::idle(),
        });
        ArmState { joints, loops, checks }
    }

    /// True joint states.
    pub fn joint_states(&self, s: &ArmState) -> [JointState; MAX_JOINTS] {
        core::array::from_fn(|i| {
            if i >= self.n {
                return JointState::default();
            }
            dispatch!(&self.joints[i], &s.joints[i], |p, st| *p.joint(st), JointState::default())
        })
    }

    /// Latches what an I/O board receives for the coming period under
    /// [`Dynamics::External`], without stepping any controller: per joint `(V_L, V_R)` for a
    /// pair (each saturated by its valve, NaN to 0 V, as
    /// [`PmaJointPlant::command_voltages`]) or `(V, ignored)` for a motor (saturated to its
    /// limit, NaN to 0 V). A period is then `substeps` times
    /// [`external_substep`](Self::external_substep) and one simulator step: the
    /// hardware-in-the-loop server's MuJoCo plant (`pneumarm-rt`'s `ExternalIo`).
    pub fn external_latch(&self, s: &mut ArmState, voltages: &[[f64; 2]; MAX_JOINTS]) -> [Actuation; MAX_JOINTS] {
        core::array::from_fn(|i| {
            if i >= self.n {
                return Actuation::default();
            }
            match (&self.joints[i], &mut s.joints[i]) {
                (JointPlant::Pma(p), JointPlantState::Pma(st)) => p.command_voltages(st, voltages[i]),
                (JointPlant::Motor(p), JointPlantState::Motor(st)) => p.command_actuator(st, voltages[i][0]),
                _ => Actuation::default(),
            }
        })
    }

    /// The actuator torques (N m) of one further sub-step of the period under
    /// [`Dynamics::External`], at the simulator's joint states `q`. A period is
    /// [`period_step`](Self::period_step) (its first sub-step) and then this, `substeps - 1`
    /// times, each followed by one simulator step of `period / substeps`: the muscles' springs
    /// then act on the sub-step's angle, not one held for the whole period.
    pub fn external_substep(&self, s: &mut ArmState, q: &[JointState; MAX_JOINTS]) -> [f64; MAX_JOINTS] {
        self.external_substep_with(s, q, &mut ())
    }

    /// [`external_substep`](Self::external_substep) with `hooks` (a
    /// [`FaultInjector`](crate::sim::fault::FaultInjector)) changing each joint's torque.
    pub fn external_substep_with<H: LoopHooks>(&self, s: &mut ArmState, q: &[JointState; MAX_JOINTS], hooks: &mut H) -> [f64; MAX_JOINTS] {
        core::array::from_fn(|i| {
            if i >= self.n {
                return 0.0;
            }
            let (p, st) = (&self.joints[i], &mut s.joints[i]);
            let tau = dispatch!(p, &mut *st, |p, st| {
                *p.joint_mut(st) = q[i];
                p.actuator_substep(st)
            }, 0.0);
            hooks.torque(i, p, st, tau)
        })
    }

    /// Whether each of `supervisors` (one per joint, at least) fits its joint: a pair's for a
    /// pair, a motor's for a motor; else the first joint that does not, as the error.
    pub fn check_supervisors(&self, supervisors: &[SupervisorParams]) -> Result<(), crate::ParamError> {
        if supervisors.len() < self.n {
            return Err(crate::ParamError { name: "supervisors (count)", value: supervisors.len() as f64, min: self.n as f64, max: MAX_JOINTS as f64, min_open: false, max_open: false });
        }
        for i in 0..self.n {
            if supervisors[i].is_pma() != matches!(self.joints[i], JointPlant::Pma(_)) {
                return Err(crate::ParamError { name: "supervisors (actuator of joint)", value: i as f64, min: 0.0, max: -1.0, min_open: false, max_open: false });
            }
        }
        Ok(())
    }

    /// Supervisor states in Starting at the actuators' current pressures (a pair's valves; a
    /// motor at 0 V).
    pub fn supervisor_states(&self, s: &ArmState, supervisors: &[SupervisorParams]) -> [SupervisorState; MAX_JOINTS] {
        core::array::from_fn(|i| {
            let k = if i < self.n { i } else { 0 };
            let p = match &s.joints[k] {
                JointPlantState::Pma(st) => [st.left.pressure, st.right.pressure],
                JointPlantState::Motor(_) => [0.0; 2],
            };
            supervisors[k].initial_state(p)
        })
    }

    /// One control period of decentralized control at `time` (s): every joint reads its
    /// encoder, its supervisor steps its controller, its actuator acts under `dynamics` with
    /// what the supervisor lets through. `controllers`, `controller_states`, `supervisors`
    /// (checked with [`check_supervisors`](Self::check_supervisors)) and `supervisor_states`
    /// hold (at least) one entry per joint. A supervisor of the wrong actuator gets the
    /// neutral actuator: a motor at 0 V, a pair at P0.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn period_step(
        &self,
        s: &mut ArmState,
        controllers: &[JointController],
        controller_states: &mut [JointControllerState],
        supervisors: &[SupervisorParams],
        supervisor_states: &mut [SupervisorState],
        reference: &[Reference; MAX_JOINTS],
        dynamics: &Dynamics,
        time: f64,
    ) -> ArmSample {
        self.period_step_with(s, controllers, controller_states, supervisors, supervisor_states, reference, dynamics, time, &mut ())
    }

    /// [`period_step`](Self::period_step) with `hooks` (a
    /// [`FaultInjector`](crate::sim::fault::FaultInjector)) changing what each supervisor and
    /// controller read and, under [`Dynamics::External`], the latched valve set-points and
    /// the torque (the decoupled plant latches and integrates in one call: only the reading
    /// changes there), and the clock each supervisor judges (a stalled period, whose clock
    /// reads nothing, steps no supervisor and leaves every actuator its last command).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn period_step_with<H: LoopHooks>(
        &self,
        s: &mut ArmState,
        controllers: &[JointController],
        controller_states: &mut [JointControllerState],
        supervisors: &[SupervisorParams],
        supervisor_states: &mut [SupervisorState],
        reference: &[Reference; MAX_JOINTS],
        dynamics: &Dynamics,
        time: f64,
        hooks: &mut H,
    ) -> ArmSample {
        let mut out = ArmSample { reference: *reference, ..ArmSample::default() };
        let arm_stop = supervisor_states[..self.n].iter().any(|x| x.mode == Mode::SafeStop);
        // A stalled period (no clock reading) steps no supervisor: the last commands stay.
        let clock = hooks.clock(time);
        for i in 0..self.n {
            let (c, cs, sup, ss) = (&controllers[i], &mut controller_states[i], &supervisors[i], &mut supervisor_states[i]);
            let before = ss.transitions;
            let mut gauges = [f64::NAN; 2];
            let (joint, measured, actuation, torque) = match (&self.joints[i], &mut s.joints[i]) {
                (JointPlant::Motor(p), JointPlantState::Motor(st)) => {
                    if let Dynamics::External(q) = dynamics {
                        st.joint = q[i];
                    }
                    let joint = st.joint;
                    let y = hooks.reading(i, p.measure(st));
                    let v = match match clock {
                        Some(t) => sup.step(ss, c, cs, &reference[i], y, t, arm_stop),
                        None => sup.last_command(ss),
                    } {
                        ActuatorCommand::Voltage(v) => v,
                        ActuatorCommand::Pressures(_) => 0.0,
                    };
                    let (a, tau) = match dynamics {
                        Dynamics::Decoupled(ext) => (p.actuate(st, v, ext[i]), ext[i]),
                        Dynamics::External(_) => (p.command_actuator(st, v), 0.0),
                    };
                    (joint, y, a, tau)
                }
                (JointPlant::Pma(p), JointPlantState::Pma(st)) => {
                    if let Dynamics::External(q) = dynamics {
                        st.joint = q[i];
                    }
                    let joint = st.joint;
                    let y = hooks.reading(i, p.measure(st));
                    gauges = p.measure_pressures(st);
                    if let Some(check) = &self.checks[i] {
                        if check.check(&mut s.checks[i], gauges) {
                            sup.report_fault(ss, Reason::Pressure);
                        }
                    }
                    let bias = p.joint_params().bias_pressure();
                    let pressures = match match clock {
                        Some(t) => sup.step(ss, c, cs, &reference[i], y, t, arm_stop),
                        None => sup.last_command(ss),
                    } {
                        ActuatorCommand::Pressures(v) => v,
                        ActuatorCommand::Voltage(_) => [bias; 2],
                    };
                    // Open loop, the valve's own map (the paper); or each valve's pressure loop.
                    let voltages = match &self.loops[i] {
                        Some(l) => {
                            let ls = &mut s.loops[i];
                            [l[0].step(&mut ls[0], pressures[0], gauges[0]), l[1].step(&mut ls[1], pressures[1], gauges[1])]
                        }
                        None => p.pressure_voltages(pressures),
                    };
                    let (a, tau) = match dynamics {
                        Dynamics::Decoupled(ext) => (p.actuate_voltages(st, voltages, ext[i]), ext[i]),
                        Dynamics::External(_) => (p.command_voltages(st, voltages), 0.0),
                    };
                    if let Some(check) = &self.checks[i] {
                        check.predict(&mut s.checks[i], a.voltages);
                    }
                    (joint, y, a, tau)
                }
                _ => (JointState::default(), 0.0, Actuation::default(), 0.0),
            };
            // Under external dynamics the first sub-step follows the latch, through the hooks.
            let torque = match dynamics {
                Dynamics::Decoupled(_) => torque,
                Dynamics::External(_) => {
                    let (p, st) = (&self.joints[i], &mut s.joints[i]);
                    hooks.latched(i, p, st);
                    let tau = dispatch!(p, &mut *st, |p, st| p.actuator_substep(st), 0.0);
                    hooks.torque(i, p, st, tau)
                }
            };
            out.joint[i] = joint;
            out.measured[i] = measured;
            out.command[i] = ss.command;
            out.actuation[i] = actuation;
            out.gauges[i] = gauges;
            out.torque[i] = torque;
            out.terms[i] = c.terms(cs);
            out.mode[i] = ss.mode;
            out.seen[i] = if ss.contact.yielding { ss.contact.seen } else { reference[i].position };
            out.transition[i] = if ss.transitions != before { ss.last_transition } else { None };
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::controller::OutputLimits;
    use crate::actuation::encoder::EncoderParams;
    use crate::actuation::joint::{AntagonisticJointParams, JointLoad};
    use crate::actuation::motor::MotorJointParams;
    use crate::actuation::muscle::MuscleParams;
    use crate::control::pid::PidParams;
    use crate::sim::plant::run_closed_loop;
    use crate::actuation::valve::ValveParams;

    /// Six joints as the paper's arm (a motor, then five pairs); unused controller slots repeat
    /// the last one.
    fn arm() -> (ArmPlant, [JointController; MAX_JOINTS]) {
        let enc = EncoderParams::new(10_000, 1e-5).unwrap();
        let load = JointLoad::new(0.05, 1.0, 0.0, 0.3, 0.05).unwrap();
        let motor = MotorJointParams::new(load, 50.0, 0.03, 2.0, 1e-6, 24.0).unwrap();
        let m = MotorJointPlant::new(motor, enc, 1e-3, 4).unwrap();
        let pj = AntagonisticJointParams::new(MuscleParams::festo_mas20(0.3).unwrap(), 0.03, 0.125, 3e5, 6e5, load).unwrap();
        let p = PmaJointPlant::new(pj, ValveParams::new(6e5, 10.0, 0.03, 0.005).unwrap(), enc, 1e-3, 4).unwrap();
        let mut joints = [JointPlant::Pma(p); 6];
        joints[0] = JointPlant::Motor(m);
        let pid = |kp: f64, lim: f64| JointController::Pid(PidParams::new(kp, kp * 10.0, kp * 0.1, 2e-3, 1e-3, OutputLimits::symmetric(lim).unwrap()).unwrap());
        let mut ctrls = [pid(1.0e5, 3e5); MAX_JOINTS];
        ctrls[0] = pid(200.0, 24.0);
        (ArmPlant::new(&joints).unwrap(), ctrls)
    }

    /// The default supervisors, limits ±1.2 rad (pairs) and ±3 rad (the motor).
    fn supervisors(arm: &ArmPlant) -> [SupervisorParams; MAX_JOINTS] {
        let cfg = SafetyConfig::default();
        core::array::from_fn(|i| {
            let j = arm.joint(if i < arm.joints() { i } else { 0 });
            let lim = if matches!(j, JointPlant::Motor(_)) { 3.0 } else { 1.2 };
            j.supervisor(&cfg, (-lim, lim)).unwrap()
        })
    }

    #[test]
    fn decoupled_arm_equals_six_single_joint_loops() {
        let (arm, ctrls) = arm();
        let q0 = [0.1, -0.1, 0.2, 0.0, 0.05, -0.05, 0.0];
        let mut s = arm.initial_state(&q0, 3);
        let sups = supervisors(&arm);
        let mut ss = arm.supervisor_states(&s, &sups);
        let mut cs: [JointControllerState; MAX_JOINTS] = core::array::from_fn(|i| ctrls[i].initial_state(q0[i]));
        let refs = |k: usize| [Reference::hold(0.3 * (k as f64 * 1e-3).min(1.0)); MAX_JOINTS];
        let mut last = ArmSample::default();
        for k in 0..3000 {
            last = arm.period_step(&mut s, &ctrls, &mut cs, &sups, &mut ss, &refs(k), &Dynamics::Decoupled([0.1; MAX_JOINTS]), k as f64 * 1e-3);
            // The valves start at P0: the controllers run from the first period on.
            assert_eq!(last.mode[..arm.joints()], [Mode::Running; 6]);
        }
        for i in 0..arm.joints() {
            let mut single = Vec::new();
            let mut c = ctrls[i].initial_state(q0[i]);
            match arm.joint(i) {
                JointPlant::Motor(p) => {
                    let mut ps = p.initial_state(q0[i], 3 + i as u64);
                    run_closed_loop(p, &mut ps, &ctrls[i], &mut c, 3000, |k| refs(k)[i], |_| 0.1, |x| single.push(*x));
                }
                JointPlant::Pma(p) => {
                    let mut ps = p.initial_state(q0[i], 3 + i as u64);
                    run_closed_loop(p, &mut ps, &ctrls[i], &mut c, 3000, |k| refs(k)[i], |_| 0.1, |x| single.push(*x));
                }
            }
            let x = single.last().unwrap();
            assert_eq!((x.joint, x.command, x.measured), (last.joint[i], last.command[i], last.measured[i]));
            assert!((x.joint.angle - 0.3).abs() < 0.05, "joint {i} tracks: {}", x.joint.angle);
        }
    }

    #[test]
    fn external_dynamics_take_the_given_state_and_return_torque() {
        let (arm, ctrls) = arm();
        let q = [0.0; MAX_JOINTS];
        let mut s = arm.initial_state(&q, 0);
        let sups = supervisors(&arm);
        let mut ss = arm.supervisor_states(&s, &sups);
        let mut cs: [JointControllerState; MAX_JOINTS] = core::array::from_fn(|i| ctrls[i].initial_state(0.0));
        let mut given = [JointState::default(); MAX_JOINTS];
        given[1] = JointState { angle: 0.2, velocity: 0.0 };
        let out = arm.period_step(&mut s, &ctrls, &mut cs, &sups, &mut ss, &[Reference::hold(0.0); MAX_JOINTS], &Dynamics::External(given), 0.0);
        assert_eq!(arm.joint_states(&s), given, "the plant does not integrate");
        // Joint 2 is displaced: its muscles (a spring) and its controller both push back.
        assert!(out.torque[1] < 0.0 && out.command[1] < 0.0);
        assert_eq!(out.torque[2], 0.0);
    }

    /// Periods under external dynamics, each `period_step` and three `external_substep`s (the
    /// plants have 4 sub-steps), leave the valves exactly where the decoupled plant's periods
    /// leave them for the same commands (the joints held still in both).
    #[test]
    fn external_substeps_advance_the_valves_like_a_decoupled_period() {
        let (arm, ctrls) = arm();
        let q = [0.1; MAX_JOINTS];
        let mut ext = arm.initial_state(&q, 3);
        let mut dec = arm.initial_state(&q, 3);
        let mut ce: [JointControllerState; MAX_JOINTS] = core::array::from_fn(|i| ctrls[i].initial_state(0.1));
        let mut cd = ce;
        let sups = supervisors(&arm);
        let (mut se, mut sd) = (arm.supervisor_states(&ext, &sups), arm.supervisor_states(&dec, &sups));
        let r = [Reference::hold(0.3); MAX_JOINTS];
        let states = arm.joint_states(&ext);
        for k in 0..20 {
            let t = k as f64 * 1e-3;
            let a = arm.period_step(&mut ext, &ctrls, &mut ce, &sups, &mut se, &r, &Dynamics::External(states), t);
            for _ in 0..3 {
                arm.external_substep(&mut ext, &states);
            }
            let b = arm.period_step(&mut dec, &ctrls, &mut cd, &sups, &mut sd, &r, &Dynamics::Decoupled([0.0; MAX_JOINTS]), t);
            assert_eq!(a.command, b.command);
            for (i, j) in dec.joints.iter_mut().enumerate().take(arm.joints()) {
                let JointPlantState::Pma(d) = j else { continue };
                d.joint = states[i];
            }
            let JointPlantState::Motor(m) = &mut dec.joints[0] else { panic!() };
            m.joint = states[0];
        }
        for i in 1..arm.joints() {
            let (JointPlantState::Pma(e), JointPlantState::Pma(d)) = (&ext.joints[i], &dec.joints[i]) else { panic!() };
            assert_eq!((e.left.pressure, e.right.pressure), (d.left.pressure, d.right.pressure));
            assert!(e.left.pressure != 3e5, "the valves moved");
        }
    }

    #[test]
    fn any_joint_count_from_one_to_max_in_any_order() {
        let (six, ctrls) = arm();
        let (motor, pma) = (*six.joint(0), *six.joint(1));
        // Pairs first, the motor last: only the first n entries step, each its own controller.
        let two = ArmPlant::new(&[pma, motor]).unwrap();
        assert_eq!(two.joints(), 2);
        let mut order = ctrls;
        order.swap(0, 1);
        let mut s = two.initial_state(&[0.0; MAX_JOINTS], 0);
        let sups = supervisors(&two);
        let mut ss = two.supervisor_states(&s, &sups);
        let mut cs: [JointControllerState; MAX_JOINTS] = core::array::from_fn(|i| order[i].initial_state(0.0));
        let mut last = ArmSample::default();
        for k in 0..2000 {
            last = two.period_step(&mut s, &order, &mut cs, &sups, &mut ss, &[Reference::hold(0.2); MAX_JOINTS], &Dynamics::Decoupled([0.0; MAX_JOINTS]), k as f64 * 1e-3);
        }
        assert!((last.joint[0].angle - 0.2).abs() < 0.05 && (last.joint[1].angle - 0.2).abs() < 0.05);
        assert_eq!((last.command[2], last.joint[2]), (0.0, JointState::default()), "unused slots stay idle");
        assert_eq!(ArmPlant::new(&[pma; MAX_JOINTS]).unwrap().joints(), MAX_JOINTS);
        assert_eq!(ArmPlant::new(&[]).unwrap_err().name, "joints (count)");
        assert_eq!(ArmPlant::new(&[pma; MAX_JOINTS + 1]).unwrap_err().value, (MAX_JOINTS + 1) as f64);
    }

    /// One joint's fault stops the arm: the elbow's encoder reads NaN from period 2 on, so it
    /// holds, stops after hold_periods (5) more (period 7), and every other joint stops in the
    /// next period (arm_stop); the commands stay finite throughout.
    #[test]
    fn one_joints_fault_stops_every_joint() {
        let (arm, ctrls) = arm();
        let mut s = arm.initial_state(&[0.0; MAX_JOINTS], 1);
        let sups = supervisors(&arm);
        let mut ss = arm.supervisor_states(&s, &sups);
        let mut cs: [JointControllerState; MAX_JOINTS] = core::array::from_fn(|i| ctrls[i].initial_state(0.0));
        let mut modes = [[Mode::Starting; 6]; 12];
        for k in 0..400 {
            if k >= 2 {
                let JointPlantState::Pma(e) = &mut s.joints[2] else { panic!() };
                e.joint.angle = f64::NAN;
            }
            let out = arm.period_step(&mut s, &ctrls, &mut cs, &sups, &mut ss, &[Reference::hold(0.1); MAX_JOINTS], &Dynamics::Decoupled([0.0; MAX_JOINTS]), k as f64 * 1e-3);
            if k < 12 {
                modes[k].copy_from_slice(&out.mode[..6]);
            }
            assert!(out.command[..6].iter().all(|c| c.is_finite()));
            if k == 8 {
                assert_eq!(out.transition[0].unwrap().reason, crate::safety::supervisor::Reason::ArmStop);
            }
        }
        assert_eq!(modes[2][2], Mode::Holding);
        assert_eq!((modes[6][2], modes[6][1]), (Mode::Holding, Mode::Running));
        assert_eq!(modes[7][2], Mode::SafeStop);
        assert!(modes[7].iter().enumerate().all(|(i, m)| (i == 2) == (*m == Mode::SafeStop)));
        assert_eq!(modes[8], [Mode::SafeStop; 6]);
    }

    /// The arm of [`arm`] with gauges (1000 Pa noise, 244 Pa steps, 1 ms lag) on every pair.
    fn gauged() -> (ArmPlant, [JointController; MAX_JOINTS]) {
        use crate::actuation::pressure_sensor::PressureSensorParams;
        let (plain, ctrls) = arm();
        let g = PressureSensorParams::new(1e6, 1000.0, 244.0, 1e-3).unwrap();
        let joints: [JointPlant; 6] = core::array::from_fn(|i| match plain.joint(i) {
            JointPlant::Pma(p) => JointPlant::Pma(p.with_pressure_sensors(g, g).unwrap()),
            m => *m,
        });
        (ArmPlant::new(&joints).unwrap(), ctrls)
    }

    /// The arm's bookkeeping, each against what it is built from: its period is its joints'
    /// (1 ms here, 2 ms for an arm of 2 ms joints); an inner loop starts at the open-loop
    /// voltage of its valve's pressure (P0), not at rest; the supervisors must be one per joint
    /// (fewer refused with the count, exactly six accepted) and each for its joint's actuator
    /// (a pair's on the motor refused with the joint's index); the sample carries the
    /// reference it was stepped with; a motor's joint state is its own through the trait.
    #[test]
    fn the_arm_checks_and_reports_what_it_is_built_from() {
        let (plain, ctrls) = arm();
        assert_eq!(plain.period(), 1e-3);
        let JointPlant::Pma(p) = plain.joint(1) else { panic!() };
        let enc = EncoderParams::new(10_000, 0.0).unwrap();
        let slow = PmaJointPlant::new(*p.joint_params(), ValveParams::new(6e5, 10.0, 0.03, 0.0).unwrap(), enc, 2e-3, 1).unwrap();
        assert_eq!(ArmPlant::new(&[JointPlant::Pma(slow); 2]).unwrap().period(), 2e-3);

        let (gauged, _) = gauged();
        let JointPlant::Pma(g) = gauged.joint(3) else { panic!() };
        let [lv, rv] = g.valves();
        let loops = [PressureLoopParams::design(lv.params(), 0.015, 1e-3).unwrap(), PressureLoopParams::design(rv.params(), 0.015, 1e-3).unwrap()];
        let with = gauged.with_pressure_loop(3, loops).unwrap();
        let s = with.initial_state(&[0.0; MAX_JOINTS], 1);
        assert_eq!(s.loops[3], [loops[0].initial_state(3e5), loops[1].initial_state(3e5)]);
        assert!(s.loops[3][0].integral > 0.0, "{:?}", s.loops[3]);
        assert_eq!(s.loops[2], [PressureLoopState::default(); 2], "no loop on joint 2");

        let sups = supervisors(&plain);
        let n = plain.joints();
        assert_eq!(plain.check_supervisors(&sups[..n]), Ok(()));
        assert_eq!(plain.check_supervisors(&sups), Ok(()));
        let few = plain.check_supervisors(&sups[..n - 1]).unwrap_err();
        assert_eq!((few.name, few.value, few.min, few.max), ("supervisors (count)", 5.0, 6.0, MAX_JOINTS as f64));
        let mut wrong = sups;
        wrong[0] = sups[1];
        let e = plain.check_supervisors(&wrong).unwrap_err();
        assert_eq!(e, crate::ParamError { name: "supervisors (actuator of joint)", value: 0.0, min: 0.0, max: -1.0, min_open: false, max_open: false });

        // One supervisor per joint and not one more is enough for the states and the step.
        let mut st = plain.initial_state(&[0.0; MAX_JOINTS], 2);
        let mut ss = plain.supervisor_states(&st, &sups[..n]);
        let mut cs: [JointControllerState; MAX_JOINTS] = core::array::from_fn(|i| ctrls[i].initial_state(0.0));
        let r: [Reference; MAX_JOINTS] = core::array::from_fn(|i| Reference { position: 0.01 * i as f64, velocity: 0.02, acceleration: -0.03 });
        let sample = plain.period_step(&mut st, &ctrls, &mut cs, &sups[..n], &mut ss[..n], &r, &Dynamics::Decoupled([0.0; MAX_JOINTS]), 0.0);
        assert_eq!(sample.reference, r);

        let JointPlant::Motor(m) = plain.joint(0) else { panic!() };
        let mut ms = m.initial_state(0.4, 1);
        Plant::joint_mut(m, &mut ms).velocity = -0.7;
        assert_eq!((Plant::joint(m, &ms).angle, ms.joint.velocity), (0.4, -0.7));
    }

    /// A joint plant gives its own period and the supervisor built for its actuator: the
    /// pair's from its muscles, the motor's from its voltage range (each as built directly).
    #[test]
    fn joint_plants_give_their_period_and_supervisor() {
        let (arm, _) = arm();
        let cfg = SafetyConfig::default();
        for i in 0..arm.joints() {
            assert_eq!(arm.joint(i).period(), 1e-3);
            let direct = match arm.joint(i) {
                JointPlant::Motor(p) => SupervisorParams::motor(&cfg, p.motor_params(), (-3.0, 3.0), 1e-3).unwrap(),
                JointPlant::Pma(p) => SupervisorParams::pma(&cfg, p.joint_params(), (-3.0, 3.0), 1e-3).unwrap(),
            };
            assert_eq!(arm.joint(i).supervisor(&cfg, (-3.0, 3.0)).unwrap(), direct, "joint {i}");
        }
        let enc = EncoderParams::new(10_000, 0.0).unwrap();
        let JointPlant::Pma(p) = arm.joint(1) else { panic!() };
        let slow = PmaJointPlant::new(*p.joint_params(), ValveParams::new(6e5, 10.0, 0.03, 0.0).unwrap(), enc, 2e-3, 1).unwrap();
        assert_eq!(JointPlant::Pma(slow).period(), 2e-3);
    }

    /// An inner loop or a pressure check on a joint the arm does not have, or on one without
    /// gauges, is refused with the joint's index and an empty valid range; on a gauged pair
    /// it is kept for that joint only.
    #[test]
    fn pressure_loops_and_checks_are_refused_where_there_are_no_gauges() {
        let (gauged, _) = gauged();
        let JointPlant::Pma(p) = gauged.joint(2) else { panic!() };
        let [lv, rv] = p.valves();
        let design = |v: &crate::actuation::valve::DiscreteValve| PressureLoopParams::design(v.params(), 0.015, 1e-3).unwrap();
        let loops = [design(lv), design(rv)];
        let check = PressureCheckParams::for_pair(p, 0.3e5, 0.005).unwrap();
        for (joint, why) in [(0, "a motor"), (6, "past the last joint"), (7, "past the last joint")] {
            let e = gauged.with_pressure_loop(joint, loops).unwrap_err();
            let expect = |name| crate::ParamError { name, value: joint as f64, min: 0.0, max: -1.0, min_open: false, max_open: false };
            assert_eq!(e, expect("pressure_loop (joint without pressure sensors)"), "{why}");
            assert_eq!(gauged.with_pressure_check(joint, check).unwrap_err(), expect("pressure_check (joint without pressure sensors)"), "{why}");
        }
        // Two gauged pairs: the unused entries past them repeat the first, a gauged pair, and
        // still are no joint of the arm.
        let two = ArmPlant::new(&[*gauged.joint(2); 2]).unwrap();
        assert!(two.with_pressure_loop(1, loops).is_ok() && two.with_pressure_check(1, check).is_ok());
        assert_eq!(two.with_pressure_loop(2, loops).unwrap_err().value, 2.0);
        assert_eq!(two.with_pressure_check(2, check).unwrap_err().value, 2.0);
        let with = gauged.with_pressure_loop(5, loops).unwrap().with_pressure_check(5, check).unwrap();
        assert!(with.pressure_loop(5).is_some() && with.pressure_loop(4).is_none());
        assert!(with.with_pressure_check(5, check).is_ok(), "the last joint is a joint");
    }

    /// With the inner loops on (τ_c = 15 ms, designed from the same valves) the decoupled arm
    /// still tracks (within 0.05 rad of 0.3 rad after 3 s, as without), the gauges are logged
    /// near the valves' pressures, and the loops are refused on a joint without gauges (the
    /// motor) with their name.
    #[test]
    fn pressure_loops_drive_the_valves_on_the_gauges() {
        let (plain, ctrls) = arm();
        let (gauged, _) = gauged();
        let JointPlant::Pma(p) = gauged.joint(1) else { panic!() };
        let [lv, rv] = p.valves();
        let design = |v: &crate::actuation::valve::DiscreteValve| PressureLoopParams::design(v.params(), 0.015, 1e-3).unwrap();
        let loops = [design(lv), design(rv)];
        assert_eq!(plain.with_pressure_loop(1, loops).unwrap_err().name, "pressure_loop (joint without pressure sensors)");
        assert!(gauged.with_pressure_loop(0, loops).is_err(), "the motor has no gauges");
        let mut arm = gauged;
        for i in 1..6 {
            arm = arm.with_pressure_loop(i, loops).unwrap();
        }
        let mut s = arm.initial_state(&[0.0; MAX_JOINTS], 2);
        let sups = supervisors(&arm);
        let mut ss = arm.supervisor_states(&s, &sups);
        let mut cs: [JointControllerState; MAX_JOINTS] = core::array::from_fn(|i| ctrls[i].initial_state(0.0));
        let mut last = ArmSample::default();
        for k in 0..3000 {
            let r = [Reference::hold(0.3 * (k as f64 * 1e-3).min(1.0)); MAX_JOINTS];
            last = arm.period_step(&mut s, &ctrls, &mut cs, &sups, &mut ss, &r, &Dynamics::Decoupled([0.1; MAX_JOINTS]), k as f64 * 1e-3);
            assert!(last.mode[..6].iter().all(|m| *m == Mode::Running), "period {k}");
        }
        for i in 1..6 {
            assert!((last.joint[i].angle - 0.3).abs() < 0.05, "joint {i}: {}", last.joint[i].angle);
            for side in 0..2 {
                assert!((last.gauges[i][side] - last.actuation[i].pressures[side]).abs() < 1e4, "joint {i}: {:?} {:?}", last.gauges[i], last.actuation[i].pressures);
            }
        }
        assert!(last.gauges[0][0].is_nan(), "a motor has no gauges");
    }

    /// The pressure check on the external-dynamics arm (joints held still): a nominal second
    /// never trips it (gauge noise 1 kPa against a 0.3 bar band); the supply lost at 0.5 s
    /// empties the muscles, the gauges leave the band and, 5 periods (the persistence) later,
    /// the joint's supervisor enters SafeStop with reason `pressure` in that same period (the
    /// check reports before the supervisor steps), and every other joint the period after.
    #[test]
    fn the_pressure_check_stops_on_a_lost_supply() {
        use crate::sim::fault::{Fault, FaultInjector, FaultKind};
        let (gauged, ctrls) = gauged();
        let mut arm = gauged;
        for i in 1..6 {
            let JointPlant::Pma(p) = arm.joint(i) else { panic!() };
            let c = PressureCheckParams::for_pair(p, 0.3e5, 0.005).unwrap();
            arm = arm.with_pressure_check(i, c).unwrap();
        }
        let mut s = arm.initial_state(&[0.1; MAX_JOINTS], 5);
        let sups = supervisors(&arm);
        let mut ss = arm.supervisor_states(&s, &sups);
        let mut cs: [JointControllerState; MAX_JOINTS] = core::array::from_fn(|i| ctrls[i].initial_state(0.1));
        let q = arm.joint_states(&s);
        let mut f = FaultInjector::new(Fault::new(FaultKind::Supply { fraction: 0.0 }, 2, 1.0, f64::INFINITY).unwrap());
        let r = [Reference::hold(0.1); MAX_JOINTS];
        let mut stop = None;
        let mut first_outside = None;
        for k in 0..1300 {
            let t = k as f64 * 1e-3;
            f.at(t);
            let out = arm.period_step_with(&mut s, &ctrls, &mut cs, &sups, &mut ss, &r, &Dynamics::External(q), t, &mut f);
            for _ in 0..3 {
                arm.external_substep_with(&mut s, &q, &mut f);
            }
            if first_outside.is_none() && s.checks[2].outside == 1 {
                first_outside = Some(k);
            }
            match (stop, out.transition[2]) {
                (None, Some(tr)) if tr.to == Mode::SafeStop => stop = Some((k, tr.reason, out.mode)),
                _ => {}
            }
            if k < 1000 {
                assert_eq!(out.mode[..6], [Mode::Running; 6], "no false stop at period {k}");
            }
        }
        let (k, reason, modes) = stop.expect("a stop");
        assert!(first_outside.unwrap() >= 1000);
        assert_eq!((k, reason), (first_outside.unwrap() + 4, Reason::Pressure));
        assert_eq!(modes[2], Mode::SafeStop);
        assert!(k - 1000 <= 20, "detected {} ms after the supply went", k - 1000);
    }

    /// `external_latch` and `substeps` external sub-steps with the joints held leave each
    /// pair's valves where the decoupled plant's `actuate_voltages` period leaves them (the
    /// same discrete valve, Eq. 4), and a motor's torque is that of its saturated voltage:
    /// 24 V for 1e9 V, 0 V for NaN (k_t N V / R at rest, written out: 0.03 × 50 × 24 / 2).
    #[test]
    fn external_latch_drives_valves_and_motor_as_a_board() {
        let (arm, _) = arm();
        let q = [0.1; MAX_JOINTS];
        let mut ext = arm.initial_state(&q, 3);
        let mut dec = arm.initial_state(&q, 3);
        let states = arm.joint_states(&ext);
        let mut v = [[7.0, 2.5]; MAX_JOINTS];
        v[0] = [1e9, 0.0];
        v[2] = [f64::NAN, 11.0];
        let a = arm.external_latch(&mut ext, &v);
        assert_eq!(a[0].voltages, [24.0, 0.0]);
        assert_eq!(a[2].voltages, [0.0, 10.0], "NaN vents, past full scale saturates");
        let mut torque = [0.0; MAX_JOINTS];
        for _ in 0..4 {
            torque = arm.external_substep(&mut ext, &states);
        }
        assert!((torque[0] - 0.03 * 50.0 * 24.0 / 2.0).abs() < 1e-9 * 18.0, "motor torque {}", torque[0]);
        for i in 1..arm.joints() {
            let (JointPlant::Pma(p), JointPlantState::Pma(d)) = (arm.joint(i), &mut dec.joints[i]) else { panic!() };
            p.actuate_voltages(d, v[i], 0.0);
            let JointPlantState::Pma(e) = &ext.joints[i] else { panic!() };
            assert_eq!((e.left.pressure, e.right.pressure), (d.left.pressure, d.right.pressure));
        }
        v[0] = [f64::NAN, 0.0];
        arm.external_latch(&mut ext, &v);
        assert_eq!(arm.external_substep(&mut ext, &states)[0], 0.0);
    }
}
