//! What every joint controller shares: the reference, output limits and the step contract.
//!
//! A controller's parameters are immutable and validated; its state is a plain struct the
//! caller owns (the model/data split), so one parameter set can drive many joints or runs.
//! [`Controller::step`] never returns NaN or infinity and never leaves the output limits:
//! a non-finite reference or measurement yields the neutral command (0, limited) and leaves
//! the state untouched.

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

    fn is_finite(&self) -> bool {
        self.position.is_finite() && self.velocity.is_finite() && self.acceleration.is_finite()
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

    /// The output limits.
    fn limits(&self) -> &OutputLimits;
}

/// Whether a step may run; otherwise the caller returns the neutral command.
#[inline]
pub(crate) fn inputs_ok(reference: &Reference, measurement: f64) -> bool {
    reference.is_finite() && measurement.is_finite()
}
