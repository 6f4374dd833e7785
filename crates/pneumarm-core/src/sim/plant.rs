//! Single-joint plants and the closed loop that runs a controller on them at period T.
//!
//! A plant advances one controller period at a time, integrating its physics in sub-steps
//! under a zero-order-hold command, and reports what the encoder reads. The controller sees
//! only that reading; the true state stays in the plant's data.

use crate::control::controller::{Controller, OutputLimits, Reference, Terms};
use crate::actuation::current_sensor::CurrentSensorParams;
use crate::actuation::encoder::{EncoderParams, SensorRng};
use crate::error::{check, positive, ParamError};
use crate::actuation::joint::{AntagonisticJointParams, JointState, PairHysteresis};
use crate::actuation::motor::MotorJointParams;
use crate::actuation::pressure_sensor::{DiscretePressureSensor, PressureSensorParams, PressureSensorState};
use crate::actuation::valve::{DiscreteValve, ValveParams, ValveState};
use rand_core::SeedableRng;

/// Added to a plant's seed for its pressure gauges' noise, so that adding gauges leaves the
/// encoder's noise sequence as it was.
const GAUGE_SEED: u64 = 0x9e37_79b9_7f4a_7c15;
/// Added to a motor plant's seed for its current sensor's noise (the encoder's sequence
/// stays as it was without the sensor and with it).
const CURRENT_SEED: u64 = 0xc2b2_ae3d_27d4_eb4f;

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
    gauges: Option<[DiscretePressureSensor; 2]>,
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
    /// The pressure gauges' lag (left, right), when the plant has gauges.
    pub gauges: [PressureSensorState; 2],
    /// The gauges' noise source (apart from the encoder's).
    pub gauge_rng: SensorRng,
}

fn check_timing(period: f64, substeps: u32) -> Result<(), ParamError> {
    positive("period", period)?;
    check("substeps", substeps as f64, 1.0, 1.0e4, false, false)?;
    Ok(())
}

impl PmaJointPlant {
    /// Each muscle on its own valve: `left` drives `P0 + ΔP`, `right` `P0 - ΔP`; `period` T
    /// (s) > 0, `substeps` in [1, 10⁴].
    pub fn with_valves(
        joint: AntagonisticJointParams,
        left: ValveParams,
        right: ValveParams,
        encoder: EncoderParams,
        period: f64,
        substeps: u32,
    ) -> Result<Self, ParamError> {
        check_timing(period, substeps)?;
        Ok(PmaJointPlant {
            joint,
            left: DiscreteValve::new(left, period, substeps)?,
            right: DiscreteValve::new(right, period, substeps)?,
            encoder,
            period,
            substeps,
            limits: {
                let (lo, hi) = joint.pressure_difference_range();
                OutputLimits::new(lo, hi)?
            },
            gauges: None,
        })
    }

    /// This plant with a pressure gauge on each muscle (`left`, `right`), read once per
    /// period ([`measure_pressures`](Self::measure_pressures)).
    pub fn with_pressure_sensors(self, left: PressureSensorParams, right: PressureSensorParams) -> Result<Self, ParamError> {
        let gauges = [DiscretePressureSensor::new(left, self.period)?, DiscretePressureSensor::new(right, self.period)?];
        Ok(PmaJointPlant { gauges: Some(gauges), ..self })
    }

    /// The gauges (left, right), if the plant has them.
    pub fn pressure_sensors(&self) -> Option<&[DiscretePressureSensor; 2]> {
        self.gauges.as_ref()
    }

    /// The valves (left, right).
    pub fn valves(&self) -> [&DiscreteValve; 2] {
        [&self.left, &self.right]
    }

    /// Integration sub-steps per period.
    pub fn substeps(&self) -> u32 {
        self.substeps
    }

    /// What the gauges read of the muscle pressures (each capped at what its muscle can
    /// see, as the muscle feels them), Pa, advancing their lag and noise by one period;
    /// NaN for a plant without gauges.
    #[inline]
    pub fn measure_pressures(&self, s: &mut PmaJointPlantState) -> [f64; 2] {
        let Some(g) = &self.gauges else { return [f64::NAN; 2] };
        let (cl, cr) = self.joint.pressure_caps();
        let l = g[0].read(&mut s.gauges[0], s.left.pressure.min(cl), &mut s.gauge_rng);
        let r = g[1].read(&mut s.gauges[1], s.right.pressure.min(cr), &mut s.gauge_rng);
        [l, r]
    }

    /// Both valves alike, as in the paper's arm.
    pub fn new(
        joint: AntagonisticJointParams,
        valve: ValveParams,
        encoder: EncoderParams,
        period: f64,
        substeps: u32,
    ) -> Result<Self, ParamError> {
        Self::with_valves(joint, valve, valve, encoder, period, substeps)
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
            gauges: [PressureSensorState { lagged: p0.min(self.joint.pressure_caps().0) }, PressureSensorState { lagged: p0.min(self.joint.pressure_caps().1) }],
            gauge_rng: SensorRng::seed_from_u64(seed.wrapping_add(GAUGE_SEED)),
        }
    }

    /// Valve voltages `(V_L, V_R)` for a pressure difference ΔP (saturated to the pair's
    /// range) around P0: the pressures `(P0 + ΔP, P0 - ΔP)` of [`pressure_voltages`](Self::pressure_voltages).
    #[inline]
    pub fn voltages(&self, pressure_difference: f64) -> [f64; 2] {
        let dp = self.limits.saturate(pressure_difference);
        let p0 = self.joint.bias_pressure();
        self.pressure_voltages([p0 + dp, p0 - dp])
    }

    /// Valve voltages `(V_L, V_R)` for the muscle pressures `(P_L, P_R)` (Pa), each
    /// saturated to its valve (NaN: 0 V, vented). Beyond the paper, whose valves only take
    /// ΔP around P0: the common mode too, for a soft start and a vent
    /// ([`crate::safety::supervisor`]). Each muscle still sees at most its cap.
    #[inline]
    pub fn pressure_voltages(&self, pressures: [f64; 2]) -> [f64; 2] {
        [self.left.params().voltage_for(pressures[0]), self.right.params().voltage_for(pressures[1])]
    }

    /// Latches the valve voltages for the coming period.
    #[inline]
    fn latch(&self, s: &mut PmaJointPlantState, voltages: [f64; 2]) -> Actuation {
        self.left.latch(&mut s.left, voltages[0]);
        self.right.latch(&mut s.right, voltages[1]);
        Actuation { voltages, pressures: [s.left.pressure, s.right.pressure] }
    }

    /// Integrates one period under the latched voltages with an external torque (N m).
    #[inline]
    fn integrate_period(&self, s: &mut PmaJointPlantState, voltages: [f64; 2], external_torque: f64) -> Actuation {
        let h = self.period / self.substeps as f64;
        for _ in 0..self.substeps {
            let (pl, pr) = self.advance_valves(s);
            self.joint.step(&mut s.joint, &mut s.hysteresis, pl, pr, external_torque, h);
        }
        Actuation { voltages, pressures: [s.left.pressure, s.right.pressure] }
    }

    /// As [`Plant::command_actuator`] with the muscle pressures `(P_L, P_R)` (Pa) as the command.
    #[inline]
    pub fn command_pressures(&self, s: &mut PmaJointPlantState, pressures: [f64; 2]) -> Actuation {
        self.latch(s, self.pressure_voltages(pressures))
    }

    /// As [`Plant::actuate`] with the muscle pressures `(P_L, P_R)` (Pa) as the command.
    #[inline]
    pub fn actuate_pressures(&self, s: &mut PmaJointPlantState, pressures: [f64; 2], external_torque: f64) -> Actuation {
        let voltages = self.command_pressures(s, pressures).voltages;
        self.integrate_period(s, voltages, external_torque)
    }

    /// One period driven by valve voltages `(V_L, V_R)` as an I/O board receives them, not
    /// by ΔP: each voltage saturated by its valve (NaN to 0 V, vented), latched, then the
    /// sub-steps under `external_torque` (N m). The hardware-in-the-loop server's entry point;
    /// [`Plant::actuate`] is this with [`voltages`](Self::voltages) of its ΔP.
    #[inline]
    pub fn actuate_voltages(&self, s: &mut PmaJointPlantState, voltages: [f64; 2], external_torque: f64) -> Actuation {
        let voltages = self.command_voltages(s, voltages).voltages;
        self.integrate_period(s, voltages, external_torque)
    }

    /// As [`Plant::command_actuator`] with the valve voltages `(V_L, V_R)` as the command, each
    /// saturated by its valve (NaN to 0 V): an inner pressure loop's output.
    #[inline]
    pub fn command_voltages(&self, s: &mut PmaJointPlantState, voltages: [f64; 2]) -> Actuation {
        let sat = |v: f64, max: f64| if v.is_nan() { 0.0 } else { v.clamp(0.0, max) };
        self.latch(s, [sat(voltages[0], self.left.params().max_voltage()), sat(voltages[1], self.right.params().max_voltage())])
    }

    /// The encoder's parameters.
    pub fn encoder(&self) -> &EncoderParams {
        &self.encoder
    }

    /// Advances both valves one sub-step; the muscle pressures, each capped at what its
    /// muscle can see (`min(supply, max_pressure)`), Pa.
    #[inline]
    fn advance_valves(&self, s: &mut PmaJointPlantState) -> (f64, f64) {
        self.left.advance(&mut s.left);
        self.right.advance(&mut s.right);
        let (cl, cr) = self.joint.pressure_caps();
        (s.left.pressure.min(cl), s.right.pressure.min(cr))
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
        self.integrate_period(s, voltages, external_torque)
    }

    fn joint<'a>(&self, s: &'a PmaJointPlantState) -> &'a JointState {
        &s.joint
    }

    fn joint_mut<'a>(&self, s: &'a mut PmaJointPlantState) -> &'a mut JointState {
        &mut s.joint
    }

    #[inline]
    fn command_actuator(&self, s: &mut PmaJointPlantState, command: f64) -> Actuation {
        self.latch(s, self.voltages(command))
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
    current_sensor: Option<CurrentSensorParams>,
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
    /// Mean armature current over the last period the plant integrated ([`Plant::actuate`]),
    /// A: 0 at rest before the first; NaN after a period under external dynamics (the plant
    /// did not integrate the motor, so it does not know the angle's increment).
    pub current: f64,
    /// The current sensor's noise source.
    pub current_rng: SensorRng,
}

impl MotorJointPlant {
    /// `period` T (s) > 0, `substeps` in [1, 10⁴].
    pub fn new(motor: MotorJointParams, encoder: EncoderParams, period: f64, substeps: u32) -> Result<Self, ParamError> {
        check_timing(period, substeps)?;
        let limits = OutputLimits::symmetric(motor.voltage_limit())?;
        Ok(MotorJointPlant { motor, encoder, period, substeps, limits, current_sensor: None })
    }

    /// The plant with an armature current sensor (`[current_sensor]`): [`Self::measure_current`]
    /// reads it.
    pub fn with_current_sensor(self, sensor: CurrentSensorParams) -> Self {
        MotorJointPlant { current_sensor: Some(sensor), ..self }
    }

    /// The current sensor, if the plant has one.
    pub fn current_sensor(&self) -> Option<&CurrentSensorParams> {
        self.current_sensor.as_ref()
    }

    /// The current sensor's reading of the last period's mean armature current
    /// ([`MotorJointPlantState::current`]), A; NaN without a sensor.
    pub fn measure_current(&self, s: &mut MotorJointPlantState) -> f64 {
        match &self.current_sensor {
            Some(sensor) => sensor.read(s.current, &mut s.current_rng),
            None => f64::NAN,
        }
    }

    /// The motor's parameters.
    pub fn motor_params(&self) -> &MotorJointParams {
        &self.motor
    }

    /// The encoder's parameters.
    pub fn encoder(&self) -> &EncoderParams {
        &self.encoder
    }

    /// A motor joint at rest at `angle`, noise seeded by `seed`.
    pub fn initial_state(&self, angle: f64, seed: u64) -> MotorJointPlantState {
        MotorJointPlantState {
            joint: JointState { angle, velocity: 0.0 },
            voltage: 0.0,
            rng: SensorRng::seed_from_u64(seed),
            current: 0.0,
            current_rng: SensorRng::seed_from_u64(seed.wrapping_add(CURRENT_SEED)),
        }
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
        let start = s.joint.angle;
        for _ in 0..self.substeps {
            self.motor.step(&mut s.joint, v, external_torque, h);
        }
        s.current = self.motor.armature_current(v, (s.joint.angle - start) / self.period);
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
        s.current = f64::NAN;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actuation::joint::{JointLoad, PairSide};
    use crate::actuation::muscle::{MuscleCoefficients, MuscleParams};

    /// The paper's elbow pair, its left muscle rated `left_rating` (Pa).
    fn joint(left_rating: f64) -> AntagonisticJointParams {
        let load = JointLoad::new(0.05, 0.0, 0.0, 0.3, 0.05).unwrap();
        let m = MuscleParams::new(MuscleCoefficients::festo_20mm(), 0.3, 0.25, left_rating).unwrap();
        let left = PairSide::new(m, 0.03, 0.125).unwrap();
        let right = PairSide::new(MuscleParams::festo_mas20(0.3).unwrap(), 0.03, 0.125).unwrap();
        AntagonisticJointParams::pair(left, right, 3e5, 6e5, load).unwrap()
    }

    /// Through the `Plant` trait (what the generic closed loop calls) a pair reads its own
    /// encoder, exposes its own joint state, and a commanded ΔP reaches its valves: after one
    /// 1 ms period with a 30 ms lag the left muscle has risen above P0 = 3 bar and the right
    /// fallen below it, by at most 1 - exp(-1/30) of the 1 bar step, and the joint moves.
    #[test]
    fn the_plant_trait_measures_and_moves_the_pairs_own_state() {
        let enc = EncoderParams::new(10_000, 0.0).unwrap();
        let plant = PmaJointPlant::new(joint(6e5), ValveParams::new(6e5, 10.0, 0.03, 0.0).unwrap(), enc, 1e-3, 4).unwrap();
        let mut s = plant.initial_state(0.25, 1);
        let reading = Plant::measure(&plant, &mut s);
        assert!((reading - 0.25).abs() <= core::f64::consts::TAU / 10_000.0, "{reading}");
        assert_eq!(Plant::joint(&plant, &s).angle, 0.25);
        Plant::joint_mut(&plant, &mut s).velocity = 0.5;
        assert_eq!(s.joint.velocity, 0.5);
        s.joint.velocity = 0.0;
        let a = Plant::actuate(&plant, &mut s, 1e5, 0.0);
        assert_eq!(a.voltages, plant.voltages(1e5));
        let most = 1e5 * (1.0 - libm::exp(-1.0 / 30.0)) + 1.0;
        assert!(a.pressures[0] > 3e5 && a.pressures[0] < 3e5 + most, "{:?}", a.pressures);
        assert!(a.pressures[1] < 3e5 && a.pressures[1] > 3e5 - most, "{:?}", a.pressures);
        assert!(s.joint.velocity != 0.0);
    }

    #[test]
    fn each_valve_moves_its_pressure_at_its_own_rate() {
        let (tl, tr, t) = (0.02, 0.08, 1e-3);
        let left = ValveParams::new(6e5, 10.0, tl, 0.0).unwrap();
        let right = ValveParams::new(6e5, 10.0, tr, 0.003).unwrap();
        let enc = EncoderParams::new(10_000, 0.0).unwrap();
        let plant = PmaJointPlant::with_valves(joint(6e5), left, right, enc, t, 5).unwrap();
        assert_eq!(plant.substeps(), 5); // what the pressure check models the plant with
        let mut s = plant.initial_state(0.0, 1);
        let dp = 1e5;
        for k in 1..=200 {
            let a = plant.actuate(&mut s, dp, 0.0);
            // First-order step from P0 towards P0 ± ΔP: P0 ± ΔP (1 - e^{-t/τ}); the right
            // valve's command arrives 3 periods late.
            let t_left = k as f64 * t;
            let t_right = (k as f64 - 3.0).max(0.0) * t;
            let pl = 3e5 + dp * (1.0 - libm::exp(-t_left / tl));
            let pr = 3e5 - dp * (1.0 - libm::exp(-t_right / tr));
            assert!((a.pressures[0] - pl).abs() < 1e-6, "left at {k}: {} vs {pl}", a.pressures[0]);
            assert!((a.pressures[1] - pr).abs() < 1e-6, "right at {k}: {} vs {pr}", a.pressures[1]);
        }
    }

    #[test]
    fn shorthand_is_two_equal_valves_and_pressures_cap_per_muscle() {
        let v = ValveParams::new(6e5, 10.0, 0.03, 0.005).unwrap();
        let enc = EncoderParams::new(10_000, 0.0).unwrap();
        let j = joint(4e5);
        let plant = PmaJointPlant::new(j, v, enc, 1e-3, 4).unwrap();
        assert_eq!(plant, PmaJointPlant::with_valves(j, v, v, enc, 1e-3, 4).unwrap());
        // The left muscle is rated 4 bar: ΔP ≤ min(3, 4 - 3, 6 - 3) bar, and a valve above the
        // rating acts on the muscle at the rating.
        assert_eq!(plant.command_limits().max(), 1e5);
        let mut s = plant.initial_state(0.0, 1);
        s.left = ValveState::at_pressure(6e5);
        s.right = ValveState::at_pressure(6e5);
        let tau = plant.actuator_substep(&mut s);
        assert_eq!(tau, j.muscle_torque(0.0, 4e5, 6e5));
    }

    /// ΔP maps to `V = (P0 ± ΔP) / P_fs · V_max` on each valve: 3 ± 1 bar of 6 bar at 10 V is
    /// 20/3 and 10/3 V; ΔP past the range saturates to its end, ±3 bar (10 V and 0 V).
    #[test]
    fn pressure_difference_to_valve_voltages() {
        let v = ValveParams::new(6e5, 10.0, 0.03, 0.0).unwrap();
        let plant = PmaJointPlant::new(joint(6e5), v, EncoderParams::new(10_000, 0.0).unwrap(), 1e-3, 1).unwrap();
        let [l, r] = plant.voltages(1e5);
        assert!((l - 20.0 / 3.0).abs() < 1e-12 && (r - 10.0 / 3.0).abs() < 1e-12);
        assert_eq!(plant.voltages(1e9), [10.0, 0.0]);
        assert_eq!(plant.voltages(-1e9), [0.0, 10.0]);
        assert_eq!(plant.voltages(f64::NAN), [5.0, 5.0]);
        // Pressures (left, right) directly: 4 and 1 bar of 6 at 10 V are 20/3 and 5/3 V; the
        // common mode is free (ΔP would tie them to 3 ± ΔP), each saturated to its valve.
        let [l, r] = plant.pressure_voltages([4e5, 1e5]);
        assert!((l - 20.0 / 3.0).abs() < 1e-12 && (r - 10.0 / 6.0).abs() < 1e-12);
        assert_eq!(plant.pressure_voltages([7e5, f64::NAN]), [10.0, 0.0]);
    }

    /// A period commanded as pressures `(P0 + ΔP, P0 - ΔP)` is bit for bit the period
    /// commanded as ΔP, for the decoupled and the external path.
    #[test]
    fn pressures_around_p0_are_the_delta_p_path() {
        let v = ValveParams::new(6e5, 10.0, 0.03, 0.002).unwrap();
        let plant = PmaJointPlant::new(joint(6e5), v, EncoderParams::new(10_000, 0.0).unwrap(), 1e-3, 4).unwrap();
        let (mut a, mut b) = (plant.initial_state(0.1, 1), plant.initial_state(0.1, 1));
        for k in 0..300 {
            let dp = 2.5e5 * libm::sin(k as f64 * 0.05);
            let x = plant.actuate(&mut a, dp, 0.3);
            let y = plant.actuate_pressures(&mut b, [3e5 + dp, 3e5 - dp], 0.3);
            assert_eq!((x, &a), (y, &b));
            assert_eq!(plant.command_actuator(&mut a, dp), plant.command_pressures(&mut b, [3e5 + dp, 3e5 - dp]));
        }
    }

    /// The motor plant saturates the command to ±V_limit and integrates `substeps` backward
    /// Euler sub-steps of `J v' = N k_t V / R - (N² k_t² / R) v` per period (no friction):
    /// `v ← (v + h τ_s / J) / (1 + h k_b / J)`, written out with τ_s = 18 N m (24 V),
    /// k_b = 1.125, J = 0.0525.
    #[test]
    fn motor_plant_saturates_and_substeps() {
        let load = JointLoad::new(0.05, 0.0, 0.0, 0.0, 0.0).unwrap();
        let m = MotorJointParams::new(load, 50.0, 0.03, 2.0, 1e-6, 24.0).unwrap();
        let plant = MotorJointPlant::new(m, EncoderParams::new(10_000, 0.0).unwrap(), 1e-3, 4).unwrap();
        assert_eq!(plant.command_limits(), OutputLimits::symmetric(24.0).unwrap());
        let mut s = plant.initial_state(0.0, 1);
        let a = plant.actuate(&mut s, 100.0, 0.0);
        assert_eq!(a, Actuation { voltages: [24.0, 0.0], pressures: [0.0, 0.0] });
        let (h, j) = (0.25e-3, 0.0525);
        let (mut v, mut q) = (0.0, 0.0);
        for _ in 0..4 {
            v = (v + h * 18.0 / j) / (1.0 + h * 1.125 / j);
            q += h * v;
        }
        assert!((s.joint.velocity - v).abs() < 1e-12 && (s.joint.angle - q).abs() < 1e-15);
        // External dynamics: the latched voltage drives `torque(V, v)`.
        assert_eq!(plant.command_actuator(&mut s, -30.0).voltages, [-24.0, 0.0]);
        assert!((plant.actuator_substep(&mut s) - (-18.0 - 1.125 * v)).abs() < 1e-12);
    }

    /// The motor's mean armature current over a period, `(V - N k_t Δθ / T) / R` (N k_t =
    /// 1.5, R = 2 Ω): the first period at 24 V from rest, with the angle integrated by hand as
    /// above; at the steady speed against a 0.1 N m s/rad viscous friction, where
    /// `N k_t (24 - N k_t v) / R = 0.1 v` gives v = 18 / 1.225 rad/s, the current holding the
    /// friction, 0.1 v / (N k_t). A noiseless 10 mA sensor reads it to the step; no sensor
    /// reads NaN, and neither changes the encoder's noise; under external dynamics NaN.
    #[test]
    fn motor_plant_mean_current() {
        let enc = EncoderParams::new(10_000, 1e-4).unwrap();
        let free = MotorJointParams::new(JointLoad::new(0.05, 0.0, 0.0, 0.0, 0.0).unwrap(), 50.0, 0.03, 2.0, 1e-6, 24.0).unwrap();
        let plant = MotorJointPlant::new(free, enc, 1e-3, 4).unwrap();
        let mut s = plant.initial_state(0.0, 1);
        assert_eq!(s.current, 0.0);
        plant.actuate(&mut s, 24.0, 0.0);
        let (h, j) = (0.25e-3, 0.0525);
        let (mut v, mut q) = (0.0, 0.0);
        for _ in 0..4 {
            v = (v + h * 18.0 / j) / (1.0 + h * 1.125 / j);
            q += h * v;
        }
        assert!((s.current - (24.0 - 1.5 * q / 1e-3) / 2.0).abs() < 1e-9, "{}", s.current);
        assert!(plant.measure_current(&mut s).is_nan() && plant.current_sensor().is_none());

        let load = JointLoad::new(0.05, 0.0, 0.0, 0.0, 0.1).unwrap();
        let m = MotorJointParams::new(load, 50.0, 0.03, 2.0, 1e-6, 24.0).unwrap();
        let bare = MotorJointPlant::new(m, enc, 1e-3, 4).unwrap();
        let sensed = bare.with_current_sensor(CurrentSensorParams::new(20.0, 0.0, 0.01).unwrap());
        let (mut a, mut b) = (bare.initial_state(0.0, 3), sensed.initial_state(0.0, 3));
        for _ in 0..1000 {
            bare.actuate(&mut a, 24.0, 0.0);
            sensed.actuate(&mut b, 24.0, 0.0);
            assert_eq!(bare.measure(&mut a), sensed.measure(&mut b));
            sensed.measure_current(&mut b);
        }
        let steady = 0.1 * (18.0 / 1.225) / 1.5;
        assert!((b.current - steady).abs() < 1e-6, "{} vs {steady}", b.current);
        assert!((sensed.measure_current(&mut b) - libm::round(steady / 0.01) * 0.01).abs() < 1e-12);
        sensed.command_actuator(&mut b, 12.0);
        assert!(b.current.is_nan() && sensed.measure_current(&mut b).is_nan());
    }

    /// Period and sub-step count are validated by both plants (the motor plant has no valve
    /// to check them).
    #[test]
    fn timing_is_validated() {
        let load = JointLoad::new(0.05, 0.0, 0.0, 0.0, 0.0).unwrap();
        let m = MotorJointParams::new(load, 50.0, 0.03, 2.0, 1e-6, 24.0).unwrap();
        let enc = EncoderParams::new(10_000, 0.0).unwrap();
        assert_eq!(MotorJointPlant::new(m, enc, 0.0, 1).unwrap_err().name, "period");
        assert_eq!(MotorJointPlant::new(m, enc, 1e-3, 0).unwrap_err().name, "substeps");
        assert_eq!(MotorJointPlant::new(m, enc, 1e-3, 20_000).unwrap_err().name, "substeps");
        let v = ValveParams::new(6e5, 10.0, 0.03, 0.0).unwrap();
        assert_eq!(PmaJointPlant::new(joint(6e5), v, enc, 1e-3, 20_000).unwrap_err().name, "substeps");
    }

    /// A plant whose angle doubles every period: from 1 rad it reaches 2^1023 after 1023
    /// periods and overflows to infinity in the 1024th, so the loop runs and logs exactly
    /// 1024 periods (k = 0..1023, time k T) and returns 1024; a 10-step run returns 10.
    #[test]
    fn closed_loop_counts_until_the_state_is_not_finite() {
        struct Doubling;
        impl Plant for Doubling {
            type State = JointState;
            fn period(&self) -> f64 {
                0.5
            }
            fn command_limits(&self) -> OutputLimits {
                OutputLimits::symmetric(1.0).unwrap()
            }
            fn measure(&self, s: &mut JointState) -> f64 {
                s.angle
            }
            fn actuate(&self, s: &mut JointState, command: f64, _: f64) -> Actuation {
                s.angle *= 2.0;
                Actuation { voltages: [command, 0.0], pressures: [0.0; 2] }
            }
            fn joint<'a>(&self, s: &'a JointState) -> &'a JointState {
                s
            }
            fn joint_mut<'a>(&self, s: &'a mut JointState) -> &'a mut JointState {
                s
            }
            fn command_actuator(&self, _: &mut JointState, command: f64) -> Actuation {
                Actuation { voltages: [command, 0.0], pressures: [0.0; 2] }
            }
            fn actuator_substep(&self, _: &mut JointState) -> f64 {
                0.0
            }
        }
        let pid = crate::control::pid::PidParams::new(1.0, 0.0, 0.0, 0.0, 0.5, OutputLimits::symmetric(1.0).unwrap()).unwrap();
        let run = |steps| {
            let mut state = JointState { angle: 1.0, velocity: 0.0 };
            let mut cs = pid.initial_state(1.0);
            let mut logged = 0usize;
            let ran = run_closed_loop(&Doubling, &mut state, &pid, &mut cs, steps, |_| Reference::hold(1.5), |_| 0.0, |sample| {
                assert_eq!(sample.time, 0.5 * logged as f64);
                assert_eq!(sample.measured, libm::pow(2.0, logged as f64));
                assert_eq!(sample.joint.angle, sample.measured);
                assert_eq!(sample.actuation.voltages[0], sample.command);
                logged += 1;
            });
            (ran, logged)
        };
        assert_eq!(run(2000), (1024, 1024));
        assert_eq!(run(10), (10, 10));
    }
}
