//! The simulated arm under another simulator's rigid-body dynamics, for the HIL server:
//! MuJoCo (through `pneumarm-py`, which steps the `mujoco` wheel's own `mj_step`) integrates
//! the multibody chain, the core integrates the valves, muscles and motors in between
//! ([`ArmPlant::external_latch`], [`ArmPlant::external_substep`]), exactly as the in-process
//! MuJoCo loop does. [`ExternalIo`] is a [`ServedArm`], so the protocol, the watchdog and the
//! lossy mode of [`crate::link::serve_link`] are the decoupled server's, unchanged.

use crate::hal::{sense_arm, Inputs, ServedArm};
use pneumarm_core::actuation::joint::JointState;
use pneumarm_core::sim::arm::{ArmPlant, ArmState, JointPlantState};
use pneumarm_core::MAX_JOINTS;

/// A rigid-body simulator of the arm's chain, one joint per plant joint in the same order.
pub trait Multibody {
    /// The first `n` joints' angle (rad) and velocity (rad/s) now into `out`; false if any
    /// is not finite.
    fn joints(&self, n: usize, out: &mut [JointState; MAX_JOINTS]) -> bool;
    /// Applies the actuator torques (N m, the first `n` entries) and advances one step of
    /// the simulator (its timestep: the period over the plant's sub-steps).
    fn step(&mut self, n: usize, torques: &[f64; MAX_JOINTS]);
}

/// The plant's actuators on a [`Multibody`]: one period is the latch of the board's
/// voltages, then per sub-step the actuator torques at the simulator's current joint states
/// and one simulator step. The encoders and gauges read the simulator's angles as
/// [`crate::hal::SimIo`] reads its own.
pub struct ExternalIo<M: Multibody> {
    plant: ArmPlant,
    state: ArmState,
    body: M,
    substeps: u32,
    /// Periods in which the simulator's state was not finite (no torque applied).
    pub non_finite: u64,
}

impl<M: Multibody> ExternalIo<M> {
    /// `plant` at rest at `angles` (the simulator's initial pose), encoder noise seeded by
    /// `seed` as [`crate::hal::SimIo::new`] seeds it; `substeps` simulator steps per period.
    pub fn new(plant: ArmPlant, angles: &[f64; MAX_JOINTS], seed: u64, body: M, substeps: u32) -> Self {
        ExternalIo { state: plant.initial_state(angles, seed), plant, body, substeps: substeps.max(1), non_finite: 0 }
    }

    /// The simulator.
    pub fn body(&self) -> &M {
        &self.body
    }

    /// The simulator's joint states into the plant's data (for the encoders); false if not
    /// finite (the plant keeps its last ones).
    fn follow(&mut self, q: &mut [JointState; MAX_JOINTS]) -> bool {
        let n = self.plant.joints();
        if !self.body.joints(n, q) {
            return false;
        }
        for i in 0..n {
            match &mut self.state.joints[i] {
                JointPlantState::Pma(s) => s.joint = q[i],
                JointPlantState::Motor(s) => s.joint = q[i],
            }
        }
        true
    }
}

impl<M: Multibody> ServedArm for ExternalIo<M> {
    fn plant(&self) -> &ArmPlant {
        &self.plant
    }

    /// One period: latch, then per sub-step the torques at the simulator's state and a step.
    /// A non-finite simulator state gets zero torque (counted in `non_finite`).
    fn drive(&mut self, voltages: &[[f64; 2]; MAX_JOINTS]) {
        let n = self.plant.joints();
        self.plant.external_latch(&mut self.state, voltages);
        let mut q = [JointState::default(); MAX_JOINTS];
        let mut bad = false;
        for _ in 0..self.substeps {
            let torque = if self.body.joints(n, &mut q) {
                self.plant.external_substep(&mut self.state, &q)
            } else {
                bad = true;
                [0.0; MAX_JOINTS]
            };
            self.body.step(n, &torque);
        }
        self.non_finite += u64::from(bad);
    }

    fn sense(&mut self, inputs: &mut Inputs) {
        let mut q = [JointState::default(); MAX_JOINTS];
        self.follow(&mut q);
        sense_arm(&self.plant, &mut self.state, inputs);
    }
}
