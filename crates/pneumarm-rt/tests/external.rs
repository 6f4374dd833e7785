//! `ExternalIo`, the HIL server's arm under another simulator's rigid-body dynamics, on a
//! rigid body written out here: each joint a free inertia J (no gravity, no friction),
//! integrated semi-implicitly, `v' = v + h τ / J`, `θ' = θ + h v'`. That is the decoupled
//! plant's Eq. 2 for a load of inertia J alone, so the external path (latch, then per
//! sub-step the actuator torque and one body step) must give the decoupled `SimIo`'s
//! readings bit for bit under the same voltages; and a body gone non-finite gets no torque.

use pneumarm_core::actuation::encoder::EncoderParams;
use pneumarm_core::actuation::joint::{AntagonisticJointParams, JointLoad, JointState};
use pneumarm_core::actuation::motor::MotorJointParams;
use pneumarm_core::actuation::muscle::MuscleParams;
use pneumarm_core::actuation::valve::ValveParams;
use pneumarm_core::sim::arm::{ArmPlant, JointPlant};
use pneumarm_core::sim::plant::{MotorJointPlant, PmaJointPlant};
use pneumarm_core::MAX_JOINTS;
use pneumarm_rt::external::{ExternalIo, Multibody};
use pneumarm_rt::hal::{Inputs, ServedArm, SimIo};

const J: f64 = 0.05;
const SUBSTEPS: u32 = 4;
const H: f64 = 1e-3 / SUBSTEPS as f64;

/// Free inertias J; counts the steps and the torques it was given.
struct Inertias {
    q: [JointState; MAX_JOINTS],
    steps: usize,
    last: [f64; MAX_JOINTS],
}

impl Multibody for Inertias {
    fn joints(&self, n: usize, out: &mut [JointState; MAX_JOINTS]) -> bool {
        *out = self.q;
        self.q[..n].iter().all(|j| j.angle.is_finite() && j.velocity.is_finite())
    }

    fn step(&mut self, n: usize, torques: &[f64; MAX_JOINTS]) {
        for (q, tau) in self.q.iter_mut().zip(torques).take(n) {
            q.velocity += H * tau / J;
            q.angle += H * q.velocity;
        }
        self.steps += 1;
        self.last = *torques;
    }
}

/// A motor and two pairs, free inertias J (the motor's rotor too small to matter is still
/// reflected by its own plant, so the motor is compared by torque, not by angle).
fn arm() -> ArmPlant {
    let enc = EncoderParams::new(10_000, 1e-5).unwrap();
    let load = JointLoad::new(J, 0.0, 0.0, 0.0, 0.0).unwrap();
    let pair = AntagonisticJointParams::new(MuscleParams::festo_mas20(0.3).unwrap(), 0.03, 0.125, 3e5, 6e5, load).unwrap();
    let valve = ValveParams::new(6e5, 10.0, 0.03, 0.002).unwrap();
    let p = PmaJointPlant::new(pair, valve, enc, 1e-3, SUBSTEPS).unwrap();
    let motor = MotorJointParams::new(load, 50.0, 0.03, 2.0, 1e-6, 24.0).unwrap();
    let m = MotorJointPlant::new(motor, enc, 1e-3, SUBSTEPS).unwrap();
    ArmPlant::new(&[JointPlant::Pma(p), JointPlant::Motor(m), JointPlant::Pma(p)]).unwrap()
}

#[test]
fn external_io_on_free_inertias_reads_as_the_decoupled_plant() {
    let plant = arm();
    let q0 = [0.05, 0.0, -0.1, 0.0, 0.0, 0.0, 0.0];
    let body = Inertias { q: core::array::from_fn(|i| JointState { angle: q0[i], velocity: 0.0 }), steps: 0, last: [0.0; MAX_JOINTS] };
    let mut ext = ExternalIo::new(plant, &q0, 7, body, SUBSTEPS);
    let mut sim = SimIo::new(plant, &q0, 7);
    let (mut a, mut b) = (Inputs::default(), Inputs::default());
    let mut moved = false;
    for k in 0..400 {
        // Left valve up, right down, then reversed: the pairs swing one way and back, short
        // of the decoupled plant's angle limits (MuJoCo has its own stops).
        let s = if k < 200 { 1.0 } else { -1.0 };
        let v = [[5.0 + 0.3 * s, 5.0 - 0.3 * s], [0.0, 0.0], [5.0 - 0.2 * s, 5.0 + 0.2 * s], [0.0; 2], [0.0; 2], [0.0; 2], [0.0; 2]];
        ServedArm::drive(&mut ext, &v);
        ServedArm::drive(&mut sim, &v);
        ServedArm::sense(&mut ext, &mut a);
        ServedArm::sense(&mut sim, &mut b);
        for i in [0, 2] {
            assert_eq!(a.counts[i], b.counts[i], "joint {i} at period {k}");
            assert_eq!(a.pressures[i], b.pressures[i], "joint {i} at period {k}");
        }
        // Away from the start (80 counts) by more than 0.1 rad, within the stops (±1.2 rad).
        moved |= (a.counts[0] - 80).abs() > 160;
        assert!(a.counts[0].abs() < 1900, "{} counts: the stops would clip the decoupled plant", a.counts[0]);
    }
    assert!(moved, "the pair moved away from its start");
    assert_eq!(ext.body().steps, 400 * SUBSTEPS as usize, "one body step per sub-step");
    assert_eq!(ext.non_finite, 0);
}

#[test]
fn external_io_saturates_the_motor_and_stops_torque_on_a_non_finite_body() {
    let plant = arm();
    let q0 = [0.0; MAX_JOINTS];
    let body = Inertias { q: [JointState::default(); MAX_JOINTS], steps: 0, last: [0.0; MAX_JOINTS] };
    let mut ext = ExternalIo::new(plant, &q0, 0, body, SUBSTEPS);
    let mut v = [[5.0, 5.0]; MAX_JOINTS];
    v[1] = [1e6, 0.0];
    ServedArm::drive(&mut ext, &v);
    // At rest after one step: N k_t V / R at the 24 V limit, less the back-EMF of the
    // speed the first sub-steps gave it; the first sub-step's is exactly 0.03 × 50 × 24 / 2.
    let last = ext.body().last[1];
    assert!(last > 0.0 && last <= 18.0 + 1e-12, "{last}");
    let mut bad = Inertias { q: [JointState::default(); MAX_JOINTS], steps: 0, last: [1.0; MAX_JOINTS] };
    bad.q[2].angle = f64::NAN;
    let mut ext = ExternalIo::new(plant, &q0, 0, bad, SUBSTEPS);
    ServedArm::drive(&mut ext, &v);
    assert_eq!(ext.body().last, [0.0; MAX_JOINTS]);
    assert_eq!(ext.non_finite, 1);
}
