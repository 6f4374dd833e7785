//! PID with a filtered derivative and anti-windup, the paper's baseline.
//!
//! `u = kp e + ki ∫e + kd ė_f` with `e = θ_d - y`; the integral is backward Euler, the
//! derivative a backward difference through a first-order filter of time constant
//! `derivative_filter` (0 = unfiltered). Anti-windup by conditional integration: the
//! integral does not grow while the output is saturated in the direction of the error; it is
//! also clamped to the output range (widened to include 0). The same holds for a command a
//! supervisor cut short after the step ([`Controller::applied`]): that step's increment is
//! taken back.
//!
//! ```
//! use pneumarm_core::control::controller::{Controller, OutputLimits, Reference};
//! use pneumarm_core::control::pid::PidParams;
//! let pid = PidParams::new(2.0, 0.0, 0.0, 0.0, 1e-3, OutputLimits::symmetric(1.0).unwrap()).unwrap();
//! let mut s = pid.initial_state(0.0);
//! assert_eq!(pid.step(&mut s, &Reference::hold(0.25), 0.0), 0.5);
//! assert_eq!(pid.step(&mut s, &Reference::hold(5.0), 0.0), 1.0); // saturated
//! ```

use crate::control::controller::{inputs_ok, Controller, OutputLimits, Reference, Terms};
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
    /// Last command (after [`Controller::applied`]: the applied one).
    pub command: f64,
    /// What the last step added to the integral, taken back by [`Controller::applied`] when
    /// the actuator got less than the wish in the error's direction.
    pub integrated: f64,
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
        let derivative = if s.primed {
            let tf = self.derivative_filter;
            (tf * s.derivative + (e - s.previous_error)) / (tf + t)
        } else {
            s.derivative
        };
        let candidate = s.integral + self.ki * t * e;
        let u = self.kp * e + candidate + self.kd * derivative;
        let winding = (u > self.limits.max() && e > 0.0) || (u < self.limits.min() && e < 0.0);
        // The integral alone never needs more than the output range (and 0, where it starts):
        // clamped, no history of errors can park the output at a limit for long.
        let (lo, hi) = (self.limits.min().min(0.0), self.limits.max().max(0.0));
        let integral = if winding { s.integral } else { candidate.clamp(lo, hi) };
        let unsaturated = self.kp * e + integral + self.kd * derivative;
        if !(derivative.is_finite() && candidate.is_finite() && unsaturated.is_finite()) {
            return self.limits.neutral();
        }
        s.derivative = derivative;
        s.previous_error = e;
        s.primed = true;
        s.integrated = integral - s.integral;
        s.integral = integral;
        s.unsaturated = unsaturated;
        s.command = self.limits.saturate(unsaturated);
        s.command
    }

    /// Conditional integration on the applied command: a command cut short (below the wish
    /// with a positive error, above it with a negative one) takes back the last increment.
    #[inline]
    fn applied(&self, s: &mut PidState, command: f64) {
        if !command.is_finite() {
            return;
        }
        let e = s.previous_error;
        if (command < s.command && e > 0.0) || (command > s.command && e < 0.0) {
            s.integral -= s.integrated;
            s.integrated = 0.0;
        }
        s.command = command;
    }

    fn terms(&self, s: &PidState) -> Terms {
        Terms { coupling: Some(s.unsaturated), ..Terms::default() }
    }

    fn limits(&self) -> &OutputLimits {
        &self.limits
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pid(kp: f64, ki: f64, kd: f64, tf: f64, t: f64, limit: f64) -> PidParams {
        PidParams::new(kp, ki, kd, tf, t, OutputLimits::symmetric(limit).unwrap()).unwrap()
    }

    /// Steps `(reference, measurement)` pairs and returns the commands.
    fn run<const N: usize>(c: &PidParams, s: &mut PidState, inputs: [(f64, f64); N]) -> [f64; N] {
        inputs.map(|(r, y)| c.step(s, &Reference::hold(r), y))
    }

    fn close(a: &[f64], b: &[f64]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-12 * (1.0 + y.abs()))
    }

    /// `u = kp e`, `e = r - y`: kills a flipped error sign and any change to the P term.
    #[test]
    fn proportional_term() {
        let c = pid(2.0, 0.0, 0.0, 0.0, 1e-3, 10.0);
        let u = run(&c, &mut c.initial_state(0.0), [(1.0, 0.75), (0.0, 1.5), (2.0, -1.0)]);
        assert_eq!(u, [0.5, -3.0, 6.0]);
    }

    /// Backward-Euler integral `I_k = I_{k-1} + ki T e_k` (the current error included):
    /// ki T = 0.1, so e = 0.5 three times gives 0.05, 0.10, 0.15, then e = -0.2 gives 0.13.
    /// Kills `ki * t * e` arithmetic mutants and an integral that lags one sample.
    #[test]
    fn integral_term() {
        let c = pid(0.0, 10.0, 0.0, 0.0, 0.01, 10.0);
        let u = run(&c, &mut c.initial_state(0.0), [(0.5, 0.0), (0.5, 0.0), (1.0, 0.5), (0.0, 0.2)]);
        assert!(close(&u, &[0.05, 0.10, 0.15, 0.13]), "{u:?}");
    }

    /// Unfiltered backward difference `kd (e_k - e_{k-1}) / T`, no kick on the first step:
    /// e = 0.1, 0.3, 0.3 with kd/T = 50 gives 0, 10, 0.
    #[test]
    fn derivative_term_unfiltered() {
        let c = pid(0.0, 0.0, 0.5, 0.0, 0.01, 100.0);
        let u = run(&c, &mut c.initial_state(0.0), [(0.1, 0.0), (0.3, 0.0), (0.3, 0.0)]);
        assert!(close(&u, &[0.0, 10.0, 0.0]), "{u:?}");
    }

    /// `T_f ḋ + d = ė` by backward Euler, `d_k = (T_f d_{k-1} + Δe) / (T_f + T)`: a unit error
    /// step with T_f = 0.03, T = 0.01 gives `d_k = 25 · 0.75^{k-1}`, whose area `Σ T d_k` is
    /// the step, 1. Kills mutants of the filter's numerator and denominator.
    #[test]
    fn derivative_filter_is_first_order() {
        let c = pid(0.0, 0.0, 1.0, 0.03, 0.01, 1e3);
        let mut s = c.initial_state(0.0);
        c.step(&mut s, &Reference::hold(0.0), 0.0);
        let mut area = 0.0;
        for k in 1..=300 {
            let u = c.step(&mut s, &Reference::hold(1.0), 0.0);
            let d = 25.0 * libm::pow(0.75, (k - 1) as f64);
            assert!((u - d).abs() < 1e-12, "step {k}: {u} vs {d}");
            area += 0.01 * u;
        }
        assert!((area - 1.0).abs() < 1e-12);
    }

    /// Conditional integration: kp = 1, ki T = 0.01, limit 1, e = ±2 for 1000 steps keeps the
    /// output saturated from the first step, so the integral stays 0 (what the limit needs:
    /// nothing, kp e alone exceeds it). When e reverses to ∓0.5 the first command is
    /// `kp e + ki T e = ∓0.505`: out of saturation at once. Without anti-windup the integral
    /// would reach `ki T · 2 · 1000 = 20` (clamped: 1), and leaving saturation would take
    /// `(20 - 1.5) / (ki T · 0.5) = 3700` steps (clamped: a command of ±0.495). Kills removing
    /// either half of `winding`.
    #[test]
    fn anti_windup_stops_the_integral_while_saturated() {
        let c = pid(1.0, 10.0, 0.0, 0.0, 1e-3, 1.0);
        for sign in [1.0, -1.0] {
            let mut s = c.initial_state(0.0);
            for _ in 0..1000 {
                assert_eq!(c.step(&mut s, &Reference::hold(2.0 * sign), 0.0), sign);
                assert_eq!(s.integral, 0.0);
            }
            let u = c.step(&mut s, &Reference::hold(-0.5 * sign), 0.0);
            assert!((u + 0.505 * sign).abs() < 1e-15, "sign {sign}: {u}");
        }
    }

    /// Reaching the limit exactly is not winding: ki T = 0.5, e = 1, limit 1 gives I = 0.5,
    /// then 1.0 (u = max, integrated), where `>=` would hold I at 0.5 and command 0.5.
    /// Mirrored for the lower limit. Kills `>` → `>=` and `<` → `<=` on `u`.
    #[test]
    fn reaching_the_limit_exactly_still_integrates() {
        let c = pid(0.0, 500.0, 0.0, 0.0, 1e-3, 1.0);
        for sign in [1.0, -1.0] {
            let u = run(&c, &mut c.initial_state(0.0), [(sign, 0.0), (sign, 0.0)]);
            assert_eq!(u, [0.5 * sign, sign]);
        }
    }

    /// Saturated against the error (a derivative kick, e < 0 but u > max) the integral does
    /// integrate, and the clamp keeps it within the output range: kp = 0, ki T = 1, kd/T = 2,
    /// e = -20 then -10 (kick +20, u = -10 + 20 > 1) leaves I = -1, not -10; mirrored, +1.
    /// Kills dropping `e > 0.0`/`e < 0.0` from `winding` and the clamp or either of its ends.
    #[test]
    fn integral_is_clamped_to_the_output_range() {
        let c = pid(0.0, 1000.0, 2e-3, 0.0, 1e-3, 1.0);
        for sign in [1.0, -1.0] {
            let mut s = c.initial_state(0.0);
            run(&c, &mut s, [(0.0, 20.0 * sign), (0.0, 10.0 * sign)]);
            assert_eq!(s.integral, -sign);
        }
        // Limits [0.5, 2]: the clamp range is widened to 0, so I = ki T e = 0.1 after one step
        // (a range of [0.5, 2] would put it at 0.5) and 0.6 is the command after six.
        let c = PidParams::new(0.0, 100.0, 0.0, 0.0, 1e-3, OutputLimits::new(0.5, 2.0).unwrap()).unwrap();
        let mut s = c.initial_state(0.0);
        assert_eq!(c.step(&mut s, &Reference::hold(1.0), 0.0), 0.5);
        assert!((s.integral - 0.1).abs() < 1e-15);
        let u = run(&c, &mut s, [(1.0, 0.0); 5]);
        assert!((u[4] - 0.6).abs() < 1e-12, "{u:?}");
    }

    /// The reported latch: `step(0.1, 1e308)` used to drive the filtered derivative to -inf
    /// and pin the output at its limit until `reset`. Now that sample, and ±1e300 references,
    /// give the neutral command and leave the state as it was, so the controller goes on
    /// exactly as a fresh one fed only the ordinary samples.
    #[test]
    fn absurd_samples_leave_no_trace() {
        let c = pid(50.0, 20.0, 2.0, 2e-3, 1e-3, 5.0);
        let ordinary = [(0.1, 0.0), (0.1, 0.02), (0.1, 0.05), (0.2, 0.08), (0.2, 0.1)];
        let fresh = run(&c, &mut c.initial_state(0.0), ordinary);
        let mut s = c.initial_state(0.0);
        for (k, &(r, y)) in ordinary.iter().enumerate() {
            let before = s;
            for bad in [Reference::hold(1e300), Reference::hold(-1e300), Reference::new(0.1, 1e300, 0.0).unwrap()] {
                assert_eq!(c.step(&mut s, &bad, y), 0.0);
            }
            assert_eq!(c.step(&mut s, &Reference::hold(r), 1e308), 0.0);
            assert_eq!(s, before);
            assert_eq!(c.step(&mut s, &Reference::hold(r), y), fresh[k]);
        }
    }

    /// A jump to the input bound is a real sample; it passes through the derivative filter
    /// and decays with it. kd = 1, T_f = 2T: the spike's derivative, `-1e6 / 3T`, then
    /// `(2/3) d + 1e6 / 3T` when the reading returns, decays by 2/3 a step, below 1e-9 after
    /// `2 + ln(1.1e17) / ln 1.5 ≈ 99` steps, when the command equals a fresh controller's.
    #[test]
    fn a_jump_to_the_bound_decays_like_the_filter() {
        let c = pid(1.0, 0.0, 1.0, 2e-3, 1e-3, 1e9);
        let (mut s, mut fresh) = (c.initial_state(0.0), c.initial_state(0.0));
        c.step(&mut s, &Reference::hold(0.1), 0.0);
        c.step(&mut fresh, &Reference::hold(0.1), 0.0);
        assert!(c.step(&mut s, &Reference::hold(0.1), crate::control::controller::INPUT_BOUND) < -1e8);
        let mut gap = f64::INFINITY;
        for k in 0..99 {
            let y = 1e-3 * k as f64;
            gap = (c.step(&mut s, &Reference::hold(0.1), y) - c.step(&mut fresh, &Reference::hold(0.1), y)).abs();
        }
        assert!(gap < 1e-9 && gap > 0.0, "{gap}");
    }

    /// Overflow inside the step is a bad sample too: a derivative `Δe / T` past f64 (T =
    /// 1e-305), an integral increment `ki T e` past it (ki = 1e308, T = 1) and a P term
    /// (kp = 1e305, e = 1e6) each give the neutral command and leave the state untouched.
    /// Kills dropping any of the three finiteness checks.
    #[test]
    fn overflowing_arithmetic_is_rejected() {
        for c in [pid(0.0, 0.0, 1.0, 0.0, 1e-305, 1.0), pid(0.0, 1e308, 0.0, 0.0, 1.0, 1.0), pid(1e305, 0.0, 0.0, 0.0, 1e-3, 1.0)] {
            let mut s = c.initial_state(0.0);
            c.step(&mut s, &Reference::hold(0.0), 0.0);
            let before = s;
            assert_eq!(c.step(&mut s, &Reference::hold(1e6), -1e5), 0.0, "{c:?}");
            assert_eq!(s, before);
        }
    }

    /// Conditional integration on the applied command: ki T = 0.1, e = 1 integrates 0.1 per
    /// step. A supervisor that lets 0.05 through (short of the wish, the error positive) takes
    /// the step's 0.1 back; one that let more through (0.3), or exactly the wish, does not;
    /// with a negative error, a command above the wish takes it back. NaN is ignored.
    #[test]
    fn a_command_cut_short_takes_the_increment_back() {
        let c = pid(0.0, 100.0, 0.0, 0.0, 1e-3, 10.0);
        let mut s = c.initial_state(0.0);
        assert!((c.step(&mut s, &Reference::hold(1.0), 0.0) - 0.1).abs() < 1e-15);
        c.applied(&mut s, 0.05);
        assert_eq!((s.integral, s.command), (0.0, 0.05));
        c.applied(&mut s, 0.0);
        assert_eq!(s.integral, 0.0, "a second cut takes nothing more back");
        let u = c.step(&mut s, &Reference::hold(1.0), 0.0);
        assert!((u - 0.1).abs() < 1e-15);
        c.applied(&mut s, 0.3);
        c.applied(&mut s, f64::NAN);
        assert!((s.integral - 0.1).abs() < 1e-15 && s.command == 0.3);
        let u = c.step(&mut s, &Reference::hold(1.0), 0.0);
        c.applied(&mut s, u);
        assert!((s.integral - 0.2).abs() < 1e-15);
        let mut s = c.initial_state(0.0);
        c.step(&mut s, &Reference::hold(-1.0), 0.0);
        c.applied(&mut s, -0.2);
        assert!((s.integral + 0.1).abs() < 1e-15);
        c.applied(&mut s, 0.0);
        assert_eq!(s.integral, 0.0);
    }
}
