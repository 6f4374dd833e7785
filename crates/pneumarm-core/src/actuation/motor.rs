//! Geared DC motor joint (joint 1 of the paper's hybrid arm; any joint of an arm).
//!
//! Armature inductance is neglected (electrical time constant << 1 ms), so with gear ratio
//! `N`, torque constant `k_t` (= back-EMF constant in SI) and resistance `R`:
//!
//! `(J + N² J_m) θ'' = N k_t (V - N k_t θ') / R - τ_gravity - τ_friction + τ_ext`.
//!
//! The command is the armature voltage, saturated to `±voltage_limit`.
//!
//! ```
//! use pneumarm_core::actuation::joint::{JointLoad, JointState};
//! use pneumarm_core::actuation::motor::MotorJointParams;
//! let load = JointLoad::new(0.05, 0.0, 0.0, 0.0, 0.0).unwrap();
//! let m = MotorJointParams::new(load, 50.0, 0.03, 2.0, 1e-6, 24.0).unwrap();
//! let mut s = JointState::default();
//! for _ in 0..5000 { m.step(&mut s, 12.0, 0.0, 1e-3); }
//! // No-load speed V / (N k_t).
//! assert!((s.velocity - 12.0 / (50.0 * 0.03)).abs() < 1e-3);
//! ```

use crate::error::{check, ParamError};
use crate::actuation::valve::VOLTAGE_BOUND;
use crate::actuation::joint::{JointLoad, JointState};

/// A geared DC motor driving one joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorJointParams {
    load: JointLoad,
    gear_ratio: f64,
    torque_constant: f64,
    resistance: f64,
    voltage_limit: f64,
    back_emf_damping: f64,
    reflected_inertia: f64,
}

impl MotorJointParams {
    /// `load` is the link side; all > 0 and at most: `gear_ratio` 10⁴, `torque_constant`
    /// 100 N m/A, `resistance` 10⁴ Ω, `rotor_inertia` (motor side) 1 kg m², `voltage_limit`
    /// [`VOLTAGE_BOUND`]. The bounds are far past any joint motor and keep the torques finite;
    /// the reflected inertia must also pass the load's inertia bound.
    pub fn new(
        load: JointLoad,
        gear_ratio: f64,
        torque_constant: f64,
        resistance: f64,
        rotor_inertia: f64,
        voltage_limit: f64,
    ) -> Result<Self, ParamError> {
        let bounded = |name, v, max| check(name, v, 0.0, max, true, false);
        let n = bounded("gear_ratio", gear_ratio, 1.0e4)?;
        let kt = bounded("torque_constant", torque_constant, 100.0)?;
        let r = bounded("resistance", resistance, 1.0e4)?;
        let jm = bounded("rotor_inertia", rotor_inertia, 1.0)?;
        Ok(MotorJointParams {
            load: load.with_inertia(load.inertia() + n * n * jm)?,
            gear_ratio: n,
            torque_constant: kt,
            resistance: r,
            voltage_limit: bounded("voltage_limit", voltage_limit, VOLTAGE_BOUND)?,
            back_emf_damping: n * n * kt * kt / r,
            reflected_inertia: n * n * jm,
        })
    }

    /// The load with the reflected rotor inertia included.
    pub fn load(&self) -> &JointLoad {
        &self.load
    }

    /// Largest armature voltage magnitude, V.
    pub fn voltage_limit(&self) -> f64 {
        self.voltage_limit
    }

    /// Rotor inertia seen at the joint, `N² J_m` (kg m²; MuJoCo's joint `armature`).
    pub fn reflected_inertia(&self) -> f64 {
        self.reflected_inertia
    }

    /// Armature voltage saturated to `±voltage_limit`; NaN becomes 0.
    #[inline]
    pub fn saturate(&self, voltage: f64) -> f64 {
        if voltage.is_nan() {
            0.0
        } else {
            voltage.clamp(-self.voltage_limit, self.voltage_limit)
        }
    }

    /// Motor torque at the joint, `N k_t (V - N k_t θ') / R` (N m), for dynamics integrated
    /// elsewhere (the back-EMF term explicit in `velocity`).
    #[inline]
    pub fn torque(&self, voltage: f64, velocity: f64) -> f64 {
        self.drive(voltage) - self.back_emf_damping * velocity
    }

    /// Stalled motor torque `N k_t V / R` at `voltage` (saturated), N m.
    #[inline]
    fn drive(&self, voltage: f64) -> f64 {
        self.gear_ratio * self.torque_constant * self.saturate(voltage) / self.resistance
    }

    /// Armature current `(V - N k_t θ') / R` (A) at `voltage` (saturated) and joint
    /// `velocity` (rad/s), inductance neglected as in the module's model; with a period's mean
    /// velocity (its angle increment over T) and the voltage held over it, the period's mean current.
    #[inline]
    pub fn armature_current(&self, voltage: f64, velocity: f64) -> f64 {
        (self.saturate(voltage) - self.gear_ratio * self.torque_constant * velocity) / self.resistance
    }

    /// Input gain `N k_t / (R J)`, rad/s² per V: the true value of a LESO's `b0`.
    pub fn input_gain(&self) -> f64 {
        self.gear_ratio * self.torque_constant / (self.resistance * self.load.inertia())
    }

    /// Advances by `dt` with armature `voltage` (saturated) and an external torque, N m.
    #[inline]
    pub fn step(&self, state: &mut JointState, voltage: f64, external_torque: f64, dt: f64) {
        let torque = self.drive(voltage) + self.load.gravity(state.angle) + external_torque;
        self.load.integrate(state, torque, self.back_emf_damping, dt);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// N = 50, k_t = 0.03, R = 2 Ω, J_m = 1e-6 on a 0.05 kg m² link with τ_c = 0.05 N m and
    /// b = 0.01 N m s/rad: reflected inertia `N² J_m = 0.0025`, back-EMF damping
    /// `N² k_t² / R = 1.125`, stall torque `N k_t V / R = 9 N m` at 12 V (18 at the 24 V limit).
    fn motor() -> MotorJointParams {
        let load = JointLoad::new(0.05, 0.0, 0.0, 0.05, 0.01).unwrap();
        MotorJointParams::new(load, 50.0, 0.03, 2.0, 1e-6, 24.0).unwrap()
    }

    #[test]
    fn torque_gain_and_inertia_written_out() {
        let m = motor();
        assert!((m.reflected_inertia() - 0.0025).abs() < 1e-15 && (m.load().inertia() - 0.0525).abs() < 1e-15);
        assert!((m.torque(12.0, 0.0) - 9.0).abs() < 1e-12);
        assert!((m.torque(12.0, 2.0) - (9.0 - 1.125 * 2.0)).abs() < 1e-12);
        assert!((m.torque(100.0, 0.0) - 18.0).abs() < 1e-12 && (m.torque(-100.0, 0.0) + 18.0).abs() < 1e-12);
        assert_eq!((m.saturate(f64::NAN), m.voltage_limit()), (0.0, 24.0));
        assert!((m.input_gain() - 1.5 / (2.0 * 0.0525)).abs() < 1e-12);
    }

    /// The first backward-Euler step from rest, `v = dt (N k_t V / R - τ_c) / (J + dt (b + N² k_t² / R))`
    /// with the reflected inertia in J, then the steady speed where drive balances friction
    /// and back-EMF: `ω = (N k_t V / R - τ_c) / (N² k_t k_e / R + b)` (k_e = k_t), reached
    /// after 2 s = 43 mechanical time constants `J / 1.135`.
    #[test]
    fn first_step_and_steady_speed_under_constant_voltage() {
        let m = motor();
        let mut s = JointState::default();
        let dt = 1e-3;
        m.step(&mut s, 12.0, 0.0, dt);
        let v1 = dt * (9.0 - 0.05) / (0.0525 + dt * (0.01 + 1.125));
        assert!((s.velocity - v1).abs() < 1e-12 && (s.angle - dt * v1).abs() < 1e-15);
        for _ in 1..2000 {
            m.step(&mut s, 12.0, 0.0, dt);
        }
        let omega = (50.0 * 0.03 * 12.0 / 2.0 - 0.05) / (50.0 * 50.0 * 0.03 * 0.03 / 2.0 + 0.01);
        assert!((s.velocity - omega).abs() < 1e-9, "{} vs {omega}", s.velocity);
        // Gravity pulls a hanging motor joint back (G = 2 N m, φ = 0): from 0.1 rad with 0 V
        // the first step's velocity is `dt (-G sin 0.1) / (J + dt 1.125)` (Coulomb 0.05 N m
        // subtracted from its magnitude).
        let hanging = MotorJointParams::new(JointLoad::new(0.05, 2.0, 0.0, 0.05, 0.01).unwrap(), 50.0, 0.03, 2.0, 1e-6, 24.0).unwrap();
        let mut s = JointState { angle: 0.1, velocity: 0.0 };
        hanging.step(&mut s, 0.0, 0.0, dt);
        let v = -dt * (2.0 * libm::sin(0.1) - 0.05) / (0.0525 + dt * (0.01 + 1.125));
        assert!((s.velocity - v).abs() < 1e-12, "{} vs {v}", s.velocity);
        // An opposing external torque equal to the stall torque holds it at rest.
        let mut s = JointState::default();
        m.step(&mut s, 12.0, -9.0, dt);
        assert_eq!(s, JointState::default());
    }

    #[test]
    fn refuses_absurd_scales() {
        let load = JointLoad::new(0.05, 0.0, 0.0, 0.0, 0.0).unwrap();
        let ok = [50.0, 0.03, 2.0, 1e-6, 24.0];
        let names = ["gear_ratio", "torque_constant", "resistance", "rotor_inertia", "voltage_limit"];
        let maxima = [1e4, 100.0, 1e4, 1.0, 1e3];
        for i in 0..5 {
            for bad in [0.0, 1e12] {
                let mut a = ok;
                a[i] = bad;
                let e = MotorJointParams::new(load, a[0], a[1], a[2], a[3], a[4]).unwrap_err();
                assert_eq!((e.name, e.max), (names[i], maxima[i]));
            }
        }
        // Each within its own bound, together past the load's inertia bound: named "inertia".
        assert_eq!(MotorJointParams::new(load, 1e4, 0.03, 2.0, 1.0, 24.0).unwrap_err().name, "inertia");
    }
}
