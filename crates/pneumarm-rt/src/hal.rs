//! The hardware abstraction, in the style of ros2_control's `SystemInterface`: lifecycle
//! `configure -> activate -> (read -> update -> write)* -> deactivate`, where `update` is the
//! runtime's and the backend only moves numbers between the arm and [`Inputs`] / [`Outputs`].
//!
//! A backend speaks the hardware's units: encoder counts, valve and motor voltages, gauge
//! pressures. Converting counts to radians and ΔP to valve voltages is the runtime's (from the
//! model), as on a real board. Backends here: [`SimIo`] (the core's simulated arm in-process)
//! and [`crate::udp::UdpIo`] (an I/O server over UDP). How to write one for a new DAQ is in
//! docs/runtime.md and the example `examples/custom_daq.rs`.

use pneumarm_core::actuation::encoder::EncoderParams;
use pneumarm_core::sim::arm::{ArmPlant, ArmState, JointPlant, JointPlantState};
use pneumarm_core::sim::plant::Plant;
use pneumarm_core::MAX_JOINTS;

/// What the backend read this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inputs {
    /// Encoder counts per joint.
    pub counts: [i64; MAX_JOINTS],
    /// Muscle gauge pressures (left, right) per joint, Pa; NaN where there is no sensor.
    pub pressures: [[f64; 2]; MAX_JOINTS],
    /// Armature current per motor joint, A: the current sensor's reading of the mean over
    /// the period just ended (the last `write`'s); NaN where there is no sensor (a pair, a
    /// motor without `[current_sensor]`, a backend whose link does not carry it).
    pub currents: [f64; MAX_JOINTS],
    /// Whether this is a new reading (false: the link brought nothing new; the values are
    /// the last good ones).
    pub fresh: bool,
    /// Whether the I/O side reports it is in its own safe state.
    pub io_safe: bool,
}

impl Default for Inputs {
    fn default() -> Self {
        Inputs { counts: [0; MAX_JOINTS], pressures: [[f64::NAN; 2]; MAX_JOINTS], currents: [f64::NAN; MAX_JOINTS], fresh: false, io_safe: false }
    }
}

/// What the backend writes this cycle.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Outputs {
    /// (V_L, V_R) per PMA joint, (V, 0) per motor joint.
    pub voltages: [[f64; 2]; MAX_JOINTS],
    /// The runtime is stopping: the I/O side should go to its safe state.
    pub stop: bool,
}

/// Counters of a lossy link (all zero for a backend without one).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct LinkStats {
    /// Datagrams received.
    pub received: u64,
    /// Accepted as the newest measurement.
    pub accepted: u64,
    /// Failed length, magic or CRC-32.
    pub corrupt: u64,
    /// Another protocol version.
    pub version_mismatch: u64,
    /// Wrong kind or joint count.
    pub malformed: u64,
    /// Same sequence as one already taken.
    pub duplicate: u64,
    /// Older than one already taken (late, reordered).
    pub late: u64,
    /// Sequence numbers never seen (gaps).
    pub lost: u64,
    /// Cycles without a fresh measurement.
    pub stale_cycles: u64,
    /// Datagrams sent.
    pub sent: u64,
    /// Round trips measured (a measurement echoing a command of ours).
    pub round_trips: u64,
}

/// A hardware error: the backend could not do its part; the runtime stops.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HwError(pub String);

impl core::fmt::Display for HwError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.0)
    }
}

/// An arm's I/O. Calls come in the lifecycle order; `read` and `write` once per cycle each,
/// neither may allocate, block past the cycle or panic on what the arm sends.
pub trait Hardware {
    /// Open ports, check the peer (version), allocate buffers. Not real-time.
    fn configure(&mut self) -> Result<(), HwError>;
    /// Make the first reading available and put the outputs at their neutral values.
    fn activate(&mut self) -> Result<(), HwError>;
    /// Latest sensor values into `inputs`; `now_ns` is the runtime's clock.
    fn read(&mut self, now_ns: u64, inputs: &mut Inputs) -> Result<(), HwError>;
    /// Send `outputs` to the actuators.
    fn write(&mut self, now_ns: u64, outputs: &Outputs) -> Result<(), HwError>;
    /// Leave the actuators in their safe state.
    fn deactivate(&mut self) -> Result<(), HwError>;
    /// Round-trip latencies measured so far, ns, in `out` (returns how many written).
    fn round_trips(&self, out: &mut [u64]) -> usize {
        let _ = out;
        0
    }
    /// Link counters.
    fn link(&self) -> LinkStats {
        LinkStats::default()
    }
}

/// Encoder counts of a simulated reading `angle` (rad): noise included, so the counts
/// jitter as a real encoder's do near a transition.
#[inline]
pub fn counts_of(encoder: &EncoderParams, angle: f64) -> i64 {
    let c = (angle / encoder.resolution()).round();
    if c.is_finite() {
        c as i64
    } else {
        i64::MAX
    }
}

/// What a board reads of the simulated arm `plant` in `state`: every encoder (advancing its
/// noise), every pair's pressure gauges (the plant's where it has them: lag, noise,
/// resolution, range; else ideal ones, its valves' pressures; NaN for a motor) and every
/// motor's current sensor (the last period's mean current; NaN without one, and for a pair).
pub fn sense_arm(plant: &ArmPlant, state: &mut ArmState, inputs: &mut Inputs) {
    for i in 0..plant.joints() {
        match (plant.joint(i), &mut state.joints[i]) {
            (JointPlant::Pma(p), JointPlantState::Pma(s)) => {
                inputs.counts[i] = counts_of(p.encoder(), p.measure(s));
                inputs.pressures[i] = if p.pressure_sensors().is_some() { p.measure_pressures(s) } else { [s.left.pressure, s.right.pressure] };
                inputs.currents[i] = f64::NAN;
            }
            (JointPlant::Motor(p), JointPlantState::Motor(s)) => {
                inputs.counts[i] = counts_of(p.encoder(), p.measure(s));
                inputs.pressures[i] = [f64::NAN; 2];
                inputs.currents[i] = p.measure_current(s);
            }
            _ => {}
        }
    }
    inputs.fresh = true;
}

/// A simulated arm the HIL server ([`crate::link::serve_link`]) puts behind the protocol:
/// the decoupled [`SimIo`], or [`crate::external::ExternalIo`] under another simulator's
/// rigid-body dynamics (MuJoCo).
pub trait ServedArm {
    /// The joint plants (valves, muscles, motors, encoders).
    fn plant(&self) -> &ArmPlant;
    /// One period under the board's voltages (per joint `(V_L, V_R)`, a motor `(V, 0)`).
    fn drive(&mut self, voltages: &[[f64; 2]; MAX_JOINTS]);
    /// What the board reads now ([`sense_arm`]).
    fn sense(&mut self, inputs: &mut Inputs);
}

/// A borrowed arm serves as the arm, so the caller can read it after the server is done.
impl<A: ServedArm> ServedArm for &mut A {
    fn plant(&self) -> &ArmPlant {
        (**self).plant()
    }

    fn drive(&mut self, voltages: &[[f64; 2]; MAX_JOINTS]) {
        (**self).drive(voltages);
    }

    fn sense(&mut self, inputs: &mut Inputs) {
        (**self).sense(inputs);
    }
}

impl ServedArm for SimIo {
    fn plant(&self) -> &ArmPlant {
        &self.plant
    }

    fn drive(&mut self, voltages: &[[f64; 2]; MAX_JOINTS]) {
        SimIo::drive(self, voltages);
    }

    fn sense(&mut self, inputs: &mut Inputs) {
        SimIo::sense(self, inputs);
    }
}

/// The simulated arm in this process: the core's decoupled per-joint plants (Eq. 2), one
/// period per `write`. The default backend, and the plant the HIL server serves.
#[derive(Debug, Clone)]
pub struct SimIo {
    plant: ArmPlant,
    state: ArmState,
    initial: ArmState,
    /// Whether the plant has been stepped since activation.
    started: bool,
}

impl SimIo {
    /// `plant` at rest at `angles`, encoder noise seeded by `seed`.
    pub fn new(plant: ArmPlant, angles: &[f64; MAX_JOINTS], seed: u64) -> Self {
        let state = plant.initial_state(angles, seed);
        SimIo { plant, initial: state.clone(), state, started: false }
    }

    /// The plant.
    pub fn plant(&self) -> &ArmPlant {
        &self.plant
    }

    /// The true joint angles (rad), for tests and logs; not something hardware offers.
    pub fn true_angles(&self) -> [f64; MAX_JOINTS] {
        self.plant.joint_states(&self.state).map(|s| s.angle)
    }

    /// Reads every encoder (advancing its noise) and every pair's pressure gauges.
    pub fn sense(&mut self, inputs: &mut Inputs) {
        sense_arm(&self.plant, &mut self.state, inputs);
    }

    /// One period of every joint under the voltages (no external torque).
    pub fn drive(&mut self, voltages: &[[f64; 2]; MAX_JOINTS]) {
        self.started = true;
        for i in 0..self.plant.joints() {
            match (self.plant.joint(i), &mut self.state.joints[i]) {
                (JointPlant::Pma(p), JointPlantState::Pma(s)) => {
                    p.actuate_voltages(s, voltages[i], 0.0);
                }
                (JointPlant::Motor(p), JointPlantState::Motor(s)) => {
                    p.actuate(s, voltages[i][0], 0.0);
                }
                _ => {}
            }
        }
    }
}

impl Hardware for SimIo {
    fn configure(&mut self) -> Result<(), HwError> {
        Ok(())
    }

    fn activate(&mut self) -> Result<(), HwError> {
        if self.started {
            self.state = self.initial.clone();
            self.started = false;
        }
        Ok(())
    }

    fn read(&mut self, _now_ns: u64, inputs: &mut Inputs) -> Result<(), HwError> {
        self.sense(inputs);
        Ok(())
    }

    fn write(&mut self, _now_ns: u64, outputs: &Outputs) -> Result<(), HwError> {
        self.drive(&outputs.voltages);
        Ok(())
    }

    fn deactivate(&mut self) -> Result<(), HwError> {
        Ok(())
    }
}


#[cfg(test)]
mod tests {
    use super::*;
    use pneumarm_core::actuation::joint::{AntagonisticJointParams, JointLoad};
    use pneumarm_core::actuation::muscle::MuscleParams;
    use pneumarm_core::actuation::pressure_sensor::PressureSensorParams;
    use pneumarm_core::actuation::valve::ValveParams;
    use pneumarm_core::sim::plant::PmaJointPlant;

    fn pair() -> PmaJointPlant {
        let load = JointLoad::new(0.05, 0.0, 0.0, 0.0, 0.0).unwrap();
        let j = AntagonisticJointParams::new(MuscleParams::festo_mas20(0.3).unwrap(), 0.03, 0.125, 3e5, 6e5, load).unwrap();
        PmaJointPlant::new(j, ValveParams::new(6e5, 10.0, 0.03, 0.0).unwrap(), EncoderParams::new(10_000, 0.0).unwrap(), 1e-3, 4).unwrap()
    }

    /// With gauges the backend reports their readings: a 5000 Pa converter step rounds the
    /// valves' pressures (the left valve driven to 4 bar at 1 - e^{-1/30} of the step per
    /// period); without, the valves' exact pressures.
    #[test]
    fn sim_backend_reads_the_gauges() {
        let gauge = PressureSensorParams::new(1e6, 0.0, 5000.0, 0.0).unwrap();
        let with = pair().with_pressure_sensors(gauge, gauge).unwrap();
        for (plant, step) in [(with, 5000.0), (pair(), 0.0)] {
            let arm = ArmPlant::new(&[JointPlant::Pma(plant)]).unwrap();
            let mut io = SimIo::new(arm, &[0.0; MAX_JOINTS], 1);
            let mut inputs = Inputs::default();
            let mut out = Outputs::default();
            out.voltages[0] = [20.0 / 3.0, 5.0];
            for _ in 0..10 {
                io.write(0, &out).unwrap();
            }
            io.read(0, &mut inputs).unwrap();
            let truth = 3e5 + 1e5 * (1.0 - (-10.0f64 * 1e-3 / 0.03).exp());
            let expect = if step > 0.0 { (truth / step).round() * step } else { truth };
            assert!((inputs.pressures[0][0] - expect).abs() < 1e-6, "{:?} vs {expect}", inputs.pressures[0]);
            assert!((inputs.pressures[0][1] - 3e5).abs() < 1e-6);
        }
    }
}
