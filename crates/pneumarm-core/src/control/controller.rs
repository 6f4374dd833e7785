//! What every joint controller shares: the reference, output limits and the step contract.
//!
//! A controller's parameters are immutable and validated; its state is a plain struct the
//! caller owns (the model/data split), so one parameter set can drive many joints or runs.
//! [`Controller::step`] never returns NaN or infinity and never leaves the output limits.
//! A *bad sample* yields the neutral command (0, limited) and leaves the state untouched, so
//! it leaves no trace: the next good sample gets exactly the command it would have got had
//! the bad one never arrived. A sample is bad when
//! - a reference value or the measurement is not finite or exceeds [`INPUT_BOUND`] in
//!   magnitude (a finite but absurd reading, e.g. 1e300, would otherwise fill a filter or
//!   observer with a value that takes thousands of steps to decay, latching the output), or
//! - the step's arithmetic overflows: any new state value or the command is not finite.

use crate::error::{finite, ParamError};

/// Desired angle, velocity and acceleration of one joint at one sample.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Reference {
    /// θ_d, rad.
    pub position: f64,
    /// θ̇_d, rad/s.
    pub velocity: f64,
    /// θ̈_d, rad/s².
    pub acceleration: f64,
}

impl Reference {
    /// A set-point: the position with zero velocity and acceleration.
    pub fn hold(position: f64) -> Self {
        Reference { position, velocity: 0.0, acceleration: 0.0 }
    }

    /// Validates all three values as finite.
    pub fn new(position: f64, velocity: f64, acceleration: f64) -> Result<Self, ParamError> {
        Ok(Reference {
            position: finite("reference.position", position)?,
            velocity: finite("reference.velocity", velocity)?,
            acceleration: finite("reference.acceleration", acceleration)?,
        })
    }

    fn is_plausible(&self) -> bool {
        plausible(self.position) && plausible(self.velocity) && plausible(self.acceleration)
    }
}

/// The range the actuator accepts, `min < max`, both finite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutputLimits {
    min: f64,
    max: f64,
}

impl OutputLimits {
    /// Validates `min < max`, both finite.
    pub fn new(min: f64, max: f64) -> Result<Self, ParamError> {
        finite("output_min", min)?;
        finite("output_max", max)?;
        crate::error::check("output_max", max, min, f64::INFINITY, true, true)?;
        Ok(OutputLimits { min, max })
    }

    /// `[-limit, limit]`, `limit > 0`.
    pub fn symmetric(limit: f64) -> Result<Self, ParamError> {
        let l = crate::error::positive("output_limit", limit)?;
        Ok(OutputLimits { min: -l, max: l })
    }

    /// Lower limit.
    pub fn min(&self) -> f64 {
        self.min
    }

    /// Upper limit.
    pub fn max(&self) -> f64 {
        self.max
    }

    /// The neutral command: zero, moved into the range if zero is outside it.
    pub fn neutral(&self) -> f64 {
        0.0f64.clamp(self.min, self.max)
    }

    /// Clamps `u` into the range; NaN becomes [`neutral`](Self::neutral).
    #[inline]
    pub fn saturate(&self, u: f64) -> f64 {
        if u.is_nan() {
            self.neutral()
        } else {
            u.clamp(self.min, self.max)
        }
    }
}

/// The internal terms of a controller, for logging. `None` where a controller has no such term.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Terms {
    /// Proxy angle θ_p (PSMC, NPSMC), rad.
    pub proxy: Option<f64>,
    /// Estimated total disturbance F̂ (LESO-based controllers), rad/s².
    pub disturbance: Option<f64>,
    /// Estimated velocity x̂2 (LESO-based controllers), rad/s.
    pub velocity_estimate: Option<f64>,
    /// Sliding variable: σ (PSMC) or s_p (NPSMC, Eq. 21).
    pub sliding: Option<f64>,
    /// Force-like term before output saturation: coupling (PSMC/NPSMC) or PID sum.
    pub coupling: Option<f64>,
}

/// A single-joint feedback controller with explicit state.
pub trait Controller {
    /// The controller's data.
    type State: Copy + core::fmt::Debug;

    /// A state at rest at `measurement`, as after switching on at that angle.
    fn initial_state(&self, measurement: f64) -> Self::State;

    /// One sample: the command for `reference` given the encoder `measurement`.
    fn step(&self, state: &mut Self::State, reference: &Reference, measurement: f64) -> f64;

    /// The internal terms of the last step.
    fn terms(&self, state: &Self::State) -> Terms;

    /// Tells the controller the command that reached the actuator after its last
    /// [`step`](Self::step), once a supervisor's slew limit and each muscle's cap have had
    /// their say (anti-windup, `docs/safety.md`): the LESO-based controllers feed the applied
    /// command, not their wish, to the observer next step; PID and PSMC take back the last
    /// step's integration when the applied command fell short of the wish in the direction the
    /// error asked for (conditional integration). A non-finite `command` is ignored. The
    /// default does nothing, for a controller without such state.
    #[inline]
    fn applied(&self, _state: &mut Self::State, _command: f64) {}

    /// The output limits.
    fn limits(&self) -> &OutputLimits;
}

/// Largest magnitude of a reference value or measurement a controller acts on (rad, rad/s,
/// rad/s²): 160 000 turns, or a rate no joint reaches. Beyond it the sample is a fault.
pub const INPUT_BOUND: f64 = 1.0e6;

/// Finite and within [`INPUT_BOUND`]; NaN fails the comparison.
#[inline]
fn plausible(x: f64) -> bool {
    x.abs() <= INPUT_BOUND
}

/// Whether a step may run; otherwise the caller returns the neutral command.
#[inline]
pub(crate) fn inputs_ok(reference: &Reference, measurement: f64) -> bool {
    reference.is_plausible() && plausible(measurement)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_limits_report_their_range() {
        let l = OutputLimits::new(-2.0, 3.0).unwrap();
        assert_eq!((l.min(), l.max()), (-2.0, 3.0));
        let s = OutputLimits::symmetric(4.0).unwrap();
        assert_eq!((s.min(), s.max()), (-4.0, 4.0));
    }

    /// Kills `<=` → `<` in `plausible` and any dropped term of `inputs_ok`: the bound itself
    /// is accepted, the next float past it, NaN and infinities in any slot are not.
    #[test]
    fn inputs_are_plausible_up_to_the_bound() {
        let ok = Reference::new(INPUT_BOUND, -INPUT_BOUND, 0.0).unwrap();
        assert!(inputs_ok(&ok, -INPUT_BOUND));
        let past = INPUT_BOUND * (1.0 + f64::EPSILON);
        for bad in [past, -past, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300] {
            assert!(!inputs_ok(&ok, bad));
            for slot in 0..3 {
                let mut v = [0.0; 3];
                v[slot] = bad;
                let r = Reference { position: v[0], velocity: v[1], acceleration: v[2] };
                assert!(!inputs_ok(&r, 0.0), "slot {slot} value {bad}");
            }
        }
    }

    /// The neutral command is 0 moved into the range: `[0.5, 2]` gives 0.5, `[-3, -1]` -1.
    #[test]
    fn neutral_and_saturate() {
        let l = OutputLimits::new(0.5, 2.0).unwrap();
        assert_eq!((l.neutral(), l.saturate(f64::NAN), l.saturate(3.0), l.saturate(1.0)), (0.5, 0.5, 2.0, 1.0));
        let l = OutputLimits::new(-3.0, -1.0).unwrap();
        assert_eq!((l.neutral(), l.saturate(f64::NEG_INFINITY)), (-1.0, -3.0));
        assert!(OutputLimits::new(1.0, 1.0).is_err());
    }
}
