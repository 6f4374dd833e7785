//! Single-joint plants and the closed loop that runs a controller on them at period T.
//!
//! A plant advances one controller period at a time, integrating its physics in sub-steps
//! under a zero-order-hold command, and reports what the encoder reads. The controller sees
//! only that reading; the true state stays in the plant's data.

use crate::controller::{Controller, OutputLimits, Reference, Terms};
use crate::encoder::{EncoderParams, SensorRng};
use crate::error::{check, positive, ParamError};
use crate::joint::{AntagonisticJointParams, JointState, PairHysteresis};
use crate::motor::MotorJointParams;
use crate::valve::{DiscreteValve, ValveParams, ValveState};
use rand_core::SeedableRng;

/// What the actuator received during one period.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Actuation {
    /// Command voltages (left, right valve; or armature and 0 for a motor), V.
    pub voltages: [f64; 2],
    /// Muscle gauge pressures at the end of the period (0 for a motor), Pa.
    pub pressures: [f64; 2],
}

/// A joint plant stepped once per controller period.
pub trait Plant {
    /// The plant's data.
    type State;
    /// Controller period T, s.
    fn period(&self) -> f64;
    /// The range of commands the actuator accepts.
    fn command_limits(&self) -> OutputLimits;
    /// The encoder reading of the current state.
    fn measure(&self, state: &mut Self::State) -> f64;
    /// Applies `command` (saturated) for one period with an external torque (N m).
    fn actuate(&self, state: &mut Self::State, command: f64, external_torque: f64) -> Actuation;
    /// The true joint state.
    fn joint<'a>(&self, state: &'a Self::State) -> &'a JointState;
    /// The true joint state, to set it where another simulator integrates the dynamics.
    fn joint_mut<'a>(&self, state: &'a mut Self::State) -> &'a mut JointState;
    /// Latches `command` (saturated) for the coming period without integrating the joint,
    /// for a multibody simulator that adds gravity, friction and coupling itself; then call
    /// [`actuator_substep`](Self::actuator_substep) once per sub-step of the period.
    fn command_actuator(&self, state: &mut Self::State, command: f64) -> Actuation;
    /// Advances the actuator (valves) by one sub-step (`period / substeps`) and returns its
    /// torque (N m) at the state's joint angle and velocity, which the simulator sets first.
    fn actuator_substep(&self, state: &mut Self::State) -> f64;
}

/// An antagonistic PMA joint with its two valves and encoder; the command is ΔP (Pa).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PmaJointPlant {
    joint: AntagonisticJointParams,
    left: DiscreteValve,
    right: DiscreteValve,
    encoder: EncoderParams,
    period: f64,
    substeps: u32,
    limits: OutputLimits,
}

/// Data of a [`PmaJointPlant`].
#[derive(Debug, Clone, PartialEq)]
pub struct PmaJointPlantState {
    /// True angle and velocity.
    pub joint: JointState,
    /// Left valve (`P0 + ΔP`).
    pub left: ValveState,
    /// Right valve (`P0 - ΔP`).
    pub right: ValveState,
    /// Muscle force hysteresis.
    pub hysteresis: PairHysteresis,
    /// Sensor noise source.
    pub rng: SensorRng,
}

fn check_timing(period: f64, substeps: u32) -> Result<(), ParamError> {
    positive("period", period)?;
    check("substeps", substeps as f64, 1.0, 1.0e4, false, false)?;
    Ok(())
}

impl PmaJointPlant {
    /// Both valves share `valve`; `period` T (s) > 0, `substeps` in [1, 10⁴].
    pub fn new(
        joint: AntagonisticJointParams,
        valve: ValveParams,
        encoder: EncoderParams,
        period: f64,
        substeps: u32,
    ) -> Result<Self, ParamError> {
        check_timing(period, substeps)?;
        let v = DiscreteValve::new(valve, period, substeps)?;
        Ok(PmaJointPlant {
            joint,
            left: v,
            right: v,
            encoder,
            period,
            substeps,
            limits: OutputLimits::symmetric(joint.max_pressure_difference())?,
        })
    }

    /// The joint's parameters.
    pub fn joint_params(&self) -> &AntagonisticJointParams {
        &self.joint
    }

    /// A plant at rest at `angle` with both muscles at P0, noise seeded by `seed`.
    pub fn initial_state(&self, angle: f64, seed: u64) -> PmaJointPlantState {
        let p0 = self.joint.bias_pressure();
        PmaJointPlantState {
            joint: JointState { angle, velocity: 0.0 },
            left: ValveState::at_pressure(p0),
            right: ValveState::at_pressure(p0),
            hysteresis: self.joint.initial_hysteresis(angle),
            rng: SensorRng::seed_from_u64(seed),
        }
    }

    /// Valve voltages `(V_L, V_R)` for a pressure difference ΔP, saturated to the valves.
    #[inline]
    pub fn voltages(&self, pressure_difference: f64) -> [f64; 2] {
        let dp = self.limits.saturate(pressure_difference);
        let p0 = self.joint.bias_pressure();
        [self.left.params().voltage_for(p0 + dp), self.right.params().voltage_for(p0 - dp)]
    }

    /// Advances both valves one sub-step; the muscle pressures (capped at supply), Pa.
    #[inline]
    fn advance_valves(&self, s: &mut PmaJointPlantState) -> (f64, f64) {
        self.left.advance(&mut s.left);
        self.right.advance(&mut s.right);
        let supply = self.joint.supply_pressure();
        (s.left.pressure.min(supply), s.right.pressure.min(supply))
    }
}

impl Plant for PmaJointPlant {
    type State = PmaJointPlantState;

    fn period(&self) -> f64 {
        self.period
    }

    fn command_limits(&self) -> OutputLimits {
        self.limits
    }

    #[inline]
    fn measure(&self, s: &mut PmaJointPlantState) -> f64 {
        self.encoder.read(s.joint.angle, &mut s.rng)
    }

    #[inline]
    fn actuate(&self, s: &mut PmaJointPlantState, command: f64, external_torque: f64) -> Actuation {
        let voltages = self.command_actuator(s, command).voltages;
        let h = self.period / self.substeps as f64;
        for _ in 0..self.substeps {
            let (pl, pr) = self.advance_valves(s);
            self.joint.step(&mut s.joint, &mut s.hysteresis, pl, pr, external_torque, h);
        }
        Actuation { voltages, pressures: [s.left.pressure, s.right.pressure] }
    }

    fn joint<'a>(&self, s: &'a PmaJointPlantState) -> &'a JointState {
        &s.joint
    }

    fn joint_mut<'a>(&self, s: &'a mut PmaJointPlantState) -> &'a mut JointState {
        &mut s.joint
    }

    #[inline]
    fn command_actuator(&self, s: &mut PmaJointPlantState, command: f64) -> Actuation {
        let voltages = self.voltages(command);
        self.left.latch(&mut s.left, voltages[0]);
        self.right.latch(&mut s.right, voltages[1]);
        Actuation { voltages, pressures: [s.left.pressure, s.right.pressure] }
    }

    fn actuator_substep(&self, s: &mut PmaJointPlantState) -> f64 {
        let (pl, pr) = self.advance_valves(s);
        self.joint.pair_torque(&mut s.hysteresis, s.joint.angle, pl, pr)
    }
}

/// A geared DC motor joint with its encoder; the command is the armature voltage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorJointPlant {
    motor: MotorJointParams,
    encoder: EncoderParams,
    period: f64,
    substeps: u32,
    limits: OutputLimits,
}

/// Data of a [`MotorJointPlant`].
#[derive(Debug, Clone, PartialEq)]
pub struct MotorJointPlantState {
    /// True angle and velocity.
    pub joint: JointState,
    /// Armature voltage latched by the last external-dynamics command, V.
    pub voltage: f64,
    /// Sensor noise source.
    pub rng: SensorRng,
}

impl MotorJointPlant {
    /// `period` T (s) > 0, `substeps` in [1, 10⁴].
    pub fn new(motor: MotorJointParams, encoder: EncoderParams, period: f64, substeps: u32) -> Result<Self, ParamError> {
        check_timing(period, substeps)?;
        let limits = OutputLimits::symmetric(motor.voltage_limit())?;
        Ok(MotorJointPlant { motor, encoder, period, substeps, limits })
    }

    /// The motor's parameters.
    pub fn motor_params(&self) -> &MotorJointParams {
        &self.motor
    }

    /// A motor joint at rest at `angle`, noise seeded by `seed`.
    pub fn initial_state(&self, angle: f64, seed: u64) -> MotorJointPlantState {
        MotorJointPlantState { joint: JointState { angle, velocity: 0.0 }, voltage: 0.0, rng: SensorRng::seed_from_u64(seed) }
    }
}

impl Plant for MotorJointPlant {
    type State = MotorJointPlantState;

    fn period(&self) -> f64 {
        self.period
    }

    fn command_limits(&self) -> OutputLimits {
        self.limits
    }

    fn measure(&self, s: &mut MotorJointPlantState) -> f64 {
        self.encoder.read(s.joint.angle, &mut s.rng)
    }

    fn actuate(&self, s: &mut MotorJointPlantState, command: f64, external_torque: f64) -> Actuation {
        let v = self.limits.saturate(command);
        let h = self.period / self.substeps as f64;
        for _ in 0..self.substeps {
            self.motor.step(&mut s.joint, v, external_torque, h);
        }
        Actuation { voltages: [v, 0.0], pressures: [0.0, 0.0] }
    }

    fn joint<'a>(&self, s: &'a MotorJointPlantState) -> &'a JointState {
        &s.joint
    }

    fn joint_mut<'a>(&self, s: &'a mut MotorJointPlantState) -> &'a mut JointState {
        &mut s.joint
    }

    fn command_actuator(&self, s: &mut MotorJointPlantState, command: f64) -> Actuation {
        s.voltage = self.limits.saturate(command);
        Actuation { voltages: [s.voltage, 0.0], pressures: [0.0, 0.0] }
    }

    fn actuator_substep(&self, s: &mut MotorJointPlantState) -> f64 {
        self.motor.torque(s.voltage, s.joint.velocity)
    }
}

/// One logged sample of a closed-loop run.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Sample {
    /// Time at the start of the period, s.
    pub time: f64,
    /// The reference used.
    pub reference: Reference,
    /// Encoder reading the controller got, rad.
    pub measured: f64,
    /// True angle and velocity at the sampling instant.
    pub joint: JointState,
    /// The controller's command (ΔP in Pa, or V).
    pub command: f64,
    /// What reached the actuator during the period.
    pub actuation: Actuation,
    /// The controller's internal terms after its step.
    pub terms: Terms,
}

/// Runs `steps` periods: read the encoder, step the controller, actuate with the load.
///
/// `reference(k)` and `load(k)` give the reference and external torque of period `k`; `log`
/// gets every sample. Stops early, returning the number of periods run, if the true state
/// stops being finite (an unstable run keeps its data up to there).
pub fn run_closed_loop<P: Plant, C: Controller>(
    plant: &P,
    plant_state: &mut P::State,
    controller: &C,
    controller_state: &mut C::State,
    steps: usize,
    mut reference: impl FnMut(usize) -> Reference,
    mut load: impl FnMut(usize) -> f64,
    mut log: impl FnMut(&Sample),
) -> usize {
    let t = plant.period();
    for k in 0..steps {
        let r = reference(k);
        let joint = *plant.joint(plant_state);
        if !(joint.angle.is_finite() && joint.velocity.is_finite()) {
            return k;
        }
        let y = plant.measure(plant_state);
        let u = controller.step(controller_state, &r, y);
        let actuation = plant.actuate(plant_state, u, load(k));
        log(&Sample {
            time: k as f64 * t,
            reference: r,
            measured: y,
            joint,
            command: u,
            actuation,
            terms: controller.terms(controller_state),
        });
    }
    steps
}
