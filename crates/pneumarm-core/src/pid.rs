//! PID with a filtered derivative and anti-windup, the paper's baseline.
//!
//! `u = kp e + ki ∫e + kd ė_f` with `e = θ_d - y`; the integral is backward Euler, the
//! derivative a backward difference through a first-order filter of time constant
//! `derivative_filter` (0 = unfiltered). Anti-windup by conditional integration: the
//! integral does not grow while the output is saturated in the direction of the error.
//!
//! ```
//! use pneumarm_core::controller::{Controller, OutputLimits, Reference};
//! use pneumarm_core::pid::PidParams;
//! let pid = PidParams::new(2.0, 0.0, 0.0, 0.0, 1e-3, OutputLimits::symmetric(1.0).unwrap()).unwrap();
//! let mut s = pid.initial_state(0.0);
//! assert_eq!(pid.step(&mut s, &Reference::hold(0.25), 0.0), 0.5);
//! assert_eq!(pid.step(&mut s, &Reference::hold(5.0), 0.0), 1.0); // saturated
//! ```

use crate::controller::{inputs_ok, Controller, OutputLimits, Reference, Terms};
use crate::error::{non_negative, positive, ParamError};

/// PID gains (command units per rad, per rad s, per rad/s), filter and sampling period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidParams {
    kp: f64,
    ki: f64,
    kd: f64,
    derivative_filter: f64,
    period: f64,
    limits: OutputLimits,
}

/// PID data; the three terms of the last step are kept for logging.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PidState {
    /// Integral term (already multiplied by ki).
    pub integral: f64,
    /// Filtered error derivative, rad/s.
    pub derivative: f64,
    /// Error of the last step, rad.
    pub previous_error: f64,
    /// Whether a previous error exists (no derivative kick on the first step).
    pub primed: bool,
    /// Last unsaturated sum.
    pub unsaturated: f64,
    /// Last command.
    pub command: f64,
}

impl PidParams {
    /// `kp`, `ki`, `kd`, `derivative_filter` (s) >= 0; `period` (s) > 0.
    pub fn new(
        kp: f64,
        ki: f64,
        kd: f64,
        derivative_filter: f64,
        period: f64,
        limits: OutputLimits,
    ) -> Result<Self, ParamError> {
        Ok(PidParams {
            kp: non_negative("kp", kp)?,
            ki: non_negative("ki", ki)?,
            kd: non_negative("kd", kd)?,
            derivative_filter: non_negative("derivative_filter", derivative_filter)?,
            period: positive("period", period)?,
            limits,
        })
    }
}

impl Controller for PidParams {
    type State = PidState;

    fn initial_state(&self, _measurement: f64) -> PidState {
        PidState::default()
    }

    #[inline]
    fn step(&self, s: &mut PidState, reference: &Reference, measurement: f64) -> f64 {
        if !inputs_ok(reference, measurement) {
            return self.limits.neutral();
        }
        let t = self.period;
        let e = reference.position - measurement;
        if s.primed {
            let tf = self.derivative_filter;
            s.derivative = (tf * s.derivative + (e - s.previous_error)) / (tf + t);
        }
        s.previous_error = e;
        s.primed = true;
        let candidate = s.integral + self.ki * t * e;
        let u = self.kp * e + candidate + self.kd * s.derivative;
        let winding = (u > self.limits.max() && e > 0.0) || (u < self.limits.min() && e < 0.0);
        if !winding && candidate.is_finite() {
            s.integral = candidate;
        }
        s.unsaturated = self.kp * e + s.integral + self.kd * s.derivative;
        s.command = self.limits.saturate(s.unsaturated);
        s.command
    }

    fn terms(&self, s: &PidState) -> Terms {
        Terms { coupling: Some(s.unsaturated), ..Terms::default() }
    }

    fn limits(&self) -> &OutputLimits {
        &self.limits
    }
}
