//! Linear ADRC: the LESO plus a PD law on the estimates (Gao's bandwidth parameterisation).
//!
//! `u = (θ̈_d + K_d (θ̇_d - x̂2) + K_p (θ_d - x̂1) - x̂3) / b0` with `K_p = ω_c²`, `K_d = 2 ω_c`:
//! a critically damped closed loop of bandwidth ω_c once `x̂3` cancels the disturbance.
//!
//! ```
//! use pneumarm_core::control::adrc::AdrcParams;
//! use pneumarm_core::control::controller::{Controller, OutputLimits, Reference};
//! use pneumarm_core::control::observer::LesoParams;
//! let c = AdrcParams::new(10.0, LesoParams::new(50.0, 1.0, 1e-3).unwrap(),
//!                         OutputLimits::symmetric(1e3).unwrap()).unwrap();
//! let mut s = c.initial_state(0.0);
//! assert!((c.step(&mut s, &Reference::hold(0.1), 0.0) - 10.0).abs() < 1e-9); // ω_c² · 0.1 / b0
//! ```

use crate::control::controller::{inputs_ok, Controller, OutputLimits, Reference, Terms};
use crate::error::{positive, ParamError};
use crate::control::observer::{LesoParams, LesoState};
use crate::control::options::{ControlOptions, OptionsState};

/// Linear ADRC: closed-loop bandwidth and observer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdrcParams {
    closed_loop_bandwidth: f64,
    leso: LesoParams,
    limits: OutputLimits,
    /// Feed-forward, b0 scheduling and valve compensation (options.rs); none: the plain ADRC.
    options: ControlOptions,
}

/// ADRC data.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AdrcState {
    /// LESO estimates.
    pub leso: LesoState,
    /// Last command, the LESO's next input.
    pub command: f64,
    /// The options' data (options.rs).
    pub options: OptionsState,
}

impl AdrcParams {
    /// `closed_loop_bandwidth` ω_c > 0 (rad/s).
    pub fn new(closed_loop_bandwidth: f64, leso: LesoParams, limits: OutputLimits) -> Result<Self, ParamError> {
        Ok(AdrcParams {
            closed_loop_bandwidth: positive("closed_loop_bandwidth", closed_loop_bandwidth)?,
            leso,
            limits,
            options: ControlOptions::NONE,
        })
    }

    /// The same controller with `options` (options.rs).
    pub fn with_options(self, options: ControlOptions) -> Self {
        AdrcParams { options, ..self }
    }

    /// The options it carries.
    pub fn options(&self) -> &ControlOptions {
        &self.options
    }

    /// The observer design.
    pub fn leso(&self) -> &LesoParams {
        &self.leso
    }
}

impl Controller for AdrcParams {
    type State = AdrcState;

    fn initial_state(&self, measurement: f64) -> AdrcState {
        AdrcState { leso: LesoState::at(measurement), command: 0.0, options: self.options.initial_state() }
    }

    #[inline]
    fn step(&self, s: &mut AdrcState, r: &Reference, measurement: f64) -> f64 {
        if !inputs_ok(r, measurement) {
            return self.limits.neutral();
        }
        let leso = self.leso.propose_limited(&s.leso, measurement, self.options.observer_input(&s.options, s.command),
                                             s.command, &self.limits);
        let w = self.closed_loop_bandwidth;
        let (b0, spring) = (self.leso.input_gain(), leso.spring_command(&self.leso));
        let sh = self.options.shape(r, measurement, &s.options, b0, self.leso.spring_compensation());
        let u = (sh.acceleration + 2.0 * w * (r.velocity - leso.velocity)
            + w * w * (r.position - leso.position)
            - leso.disturbance)
            / sh.input_gain
            + spring
            + sh.feedforward;
        let (command, options) = self.options.finish(&s.options, u, &sh, spring, b0, &self.limits);
        if !(u.is_finite() && leso.disturbance.is_finite() && options.is_finite()) {
            return self.limits.neutral();
        }
        self.leso.commit(&mut s.leso, &leso);
        s.command = command;
        s.options = options;
        s.command
    }

    /// The applied command is the LESO's next input (so `F̂` sees what the plant got).
    #[inline]
    fn applied(&self, s: &mut AdrcState, command: f64) {
        if command.is_finite() {
            s.command = command;
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    const T: f64 = 1e-4;

    fn adrc(w: f64, b0: f64, spring: f64) -> AdrcParams {
        let leso = LesoParams::new(200.0, b0, T).unwrap().with_spring_compensation(spring).unwrap();
        AdrcParams::new(w, leso, OutputLimits::symmetric(1e6).unwrap()).unwrap()
    }

    /// With estimates the reading confirms (innovation 0: the observer starts at (p0, v0, d)
    /// and predicts `x̂1 = p0 + T v0 + T² d / 2`, `x̂2 = v0 + T d`), the law is written out:
    /// `u = (θ̈_d + 2ω_c (θ̇_d - x̂2) + ω_c² (θ_d - x̂1) - x̂3) / b0 + g_s x̂1`. Kills k_d = ω_c,
    /// k_p mutants and the feed-forward, cancellation and spring terms.
    #[test]
    fn law_is_bandwidth_parameterised_pd() {
        let (w, b0, g) = (12.0, 4.0, 2.5);
        let c = adrc(w, b0, g);
        let (p0, v0, d) = (0.1, 0.3, -2.0);
        let mut s = c.initial_state(p0);
        s.leso.velocity = v0;
        s.leso.disturbance = d;
        s.command = g * p0;
        let (x1, x2) = (p0 + T * v0 + 0.5 * T * T * d, v0 + T * d);
        let r = Reference { position: 0.25, velocity: -0.5, acceleration: 3.0 };
        let u = c.step(&mut s, &r, x1);
        let law = (3.0 + 2.0 * w * (-0.5 - x2) + w * w * (0.25 - x1) - d) / b0 + g * x1;
        assert!((u - law).abs() < 1e-12, "{u} vs {law}");
        assert_eq!((c.terms(&s).disturbance, c.terms(&s).velocity_estimate), (Some(d), Some(x2)));
    }

    /// On a pure double integrator `θ'' = b0 u` (exact ZOH, which is the observer's own
    /// model, so the estimates stay exact) the loop is `s² + 2ω_c s + ω_c²`: critically
    /// damped, a unit step follows `1 - (1 + ω_c t) e^{-ω_c t}` to within the sample-and-hold
    /// error (a lag of about T/2, so `≈ ω_c T / 2 · max|ẏ| ≈ 2e-4` here) and never overshoots.
    /// With k_d = ω_c (ζ = 0.5) the overshoot would be 16 %.
    #[test]
    fn step_response_is_critically_damped() {
        let (w, b0) = (10.0, 2.0);
        let c = adrc(w, b0, 0.0);
        let mut s = c.initial_state(0.0);
        let (mut y, mut v) = (0.0, 0.0);
        let mut worst: f64 = 0.0;
        for k in 0..20_000 {
            let u = c.step(&mut s, &Reference::hold(1.0), y);
            y += T * v + 0.5 * T * T * b0 * u;
            v += T * b0 * u;
            let t = (k + 1) as f64 * T;
            worst = worst.max((y - (1.0 - (1.0 + w * t) * libm::exp(-w * t))).abs());
            assert!(y <= 1.0 + 1e-9, "overshoot at {t}: {y}");
        }
        assert!(worst < 4e-4, "worst {worst}");
        assert!((y - 1.0).abs() < 1e-6);
    }

    /// ±1e300 references and readings of 1e300 and 1e308 give the neutral command and leave
    /// the state untouched.
    #[test]
    fn absurd_samples_leave_no_trace() {
        let c = adrc(10.0, 2.0, 0.0);
        let mut s = c.initial_state(0.0);
        c.step(&mut s, &Reference::hold(0.3), 0.01);
        let before = s;
        for (r, y) in [(1e300, 0.0), (-1e300, 0.0), (0.3, 1e300), (0.3, 1e308)] {
            assert_eq!(c.step(&mut s, &Reference::hold(r), y), 0.0);
            assert_eq!(s, before);
        }
        // An overflowing law with finite estimates (ω_c² = 1e320 = inf) is rejected too.
        let c = AdrcParams::new(1e160, LesoParams::new(200.0, 2.0, T).unwrap(), *c.limits()).unwrap();
        let mut s = c.initial_state(0.0);
        assert_eq!(c.step(&mut s, &Reference::hold(0.5), 0.0), 0.0);
        assert_eq!(s, c.initial_state(0.0));
    }
}
