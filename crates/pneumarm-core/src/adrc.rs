//! Linear ADRC: the LESO plus a PD law on the estimates (Gao's bandwidth parameterisation).
//!
//! `u = (θ̈_d + K_d (θ̇_d - x̂2) + K_p (θ_d - x̂1) - x̂3) / b0` with `K_p = ω_c²`, `K_d = 2 ω_c`:
//! a critically damped closed loop of bandwidth ω_c once `x̂3` cancels the disturbance.
//!
//! ```
//! use pneumarm_core::adrc::AdrcParams;
//! use pneumarm_core::controller::{Controller, OutputLimits, Reference};
//! use pneumarm_core::observer::LesoParams;
//! let c = AdrcParams::new(10.0, LesoParams::new(50.0, 1.0, 1e-3).unwrap(),
//!                         OutputLimits::symmetric(1e3).unwrap()).unwrap();
//! let mut s = c.initial_state(0.0);
//! assert!((c.step(&mut s, &Reference::hold(0.1), 0.0) - 10.0).abs() < 1e-9); // ω_c² · 0.1 / b0
//! ```

use crate::controller::{inputs_ok, Controller, OutputLimits, Reference, Terms};
use crate::error::{positive, ParamError};
use crate::observer::{LesoParams, LesoState};

/// Linear ADRC: closed-loop bandwidth and observer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdrcParams {
    closed_loop_bandwidth: f64,
    leso: LesoParams,
    limits: OutputLimits,
}

/// ADRC data.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AdrcState {
    /// LESO estimates.
    pub leso: LesoState,
    /// Last command, the LESO's next input.
    pub command: f64,
}

impl AdrcParams {
    /// `closed_loop_bandwidth` ω_c > 0 (rad/s).
    pub fn new(closed_loop_bandwidth: f64, leso: LesoParams, limits: OutputLimits) -> Result<Self, ParamError> {
        Ok(AdrcParams {
            closed_loop_bandwidth: positive("closed_loop_bandwidth", closed_loop_bandwidth)?,
            leso,
            limits,
        })
    }
}

impl Controller for AdrcParams {
    type State = AdrcState;

    fn initial_state(&self, measurement: f64) -> AdrcState {
        AdrcState { leso: LesoState::at(measurement), command: 0.0 }
    }

    #[inline]
    fn step(&self, s: &mut AdrcState, r: &Reference, measurement: f64) -> f64 {
        if !inputs_ok(r, measurement) {
            return self.limits.neutral();
        }
        let mut leso = s.leso;
        self.leso.update(&mut leso, measurement, s.command);
        let w = self.closed_loop_bandwidth;
        let u = (r.acceleration + 2.0 * w * (r.velocity - leso.velocity)
            + w * w * (r.position - leso.position)
            - leso.disturbance)
            / self.leso.input_gain()
            + self.leso.spring_command(&leso);
        if !(u.is_finite() && leso.disturbance.is_finite()) {
            return self.limits.neutral();
        }
        s.leso = leso;
        s.command = self.limits.saturate(u);
        s.command
    }

    fn terms(&self, s: &AdrcState) -> Terms {
        Terms {
            disturbance: Some(s.leso.disturbance),
            velocity_estimate: Some(s.leso.velocity),
            ..Terms::default()
        }
    }

    fn limits(&self) -> &OutputLimits {
        &self.limits
    }
}
