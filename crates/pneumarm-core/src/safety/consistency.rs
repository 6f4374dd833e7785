//! The model-consistency monitor: does the joint do what the applied command should make it
//! do?
//!
//! **The residual.** A LESO-based controller (NPSMC, ADRC) models its joint as
//! `θ'' = F + b0 u` (Eq. 13) and estimates the total disturbance `F̂` (Eq. 14-20) from the
//! measured angle and the command that reached the actuator ([`Controller::applied`]). `F̂`
//! is the part of the joint's acceleration the applied command does not explain: gravity,
//! friction, the arm's coupling, the error of b0, and a fault. Gravity and the load change
//! slowly with the pose; a burst muscle, a broken rope, a valve stuck open or a lost supply
//! change `F̂` within the valves' lag, by a good part of what the whole actuator can give. So
//! the residual is `F̂` against its own slow baseline `F̄` (a first-order low-pass of
//! `F̂` with `time_constant`): `r = F̂ - F̄`. It trips when `|r|` exceeds `threshold` times
//! the model's authority `b U` (the joint's acceleration under the full command `U`, the
//! controller's output limit, by the model's input gain `b`, `input_gain`) for
//! `persistence` in a row, as [`crate::safety::pressure_check`] does with its gauges.
//!
//! Why this residual and not a one-step prediction of the measured angle: the prediction
//! needs the arm's coupled dynamics at every pose, which the single-joint supervisor does not
//! have, and it would differentiate the quantised encoder twice; `F̂` is that prediction's
//! error already filtered by the controller's observer (its bandwidth ω_o), and costs nothing
//! to read. The price: only a controller with an observer has it (PID and PSMC do not:
//! the monitor does not run for them), and a held joint (a hand, an obstacle) is, to the
//! observer, a fault like any other: a force the model does not have.
//!
//! [`Controller::applied`]: crate::control::controller::Controller::applied
//!
//! Beyond the paper; an option, `[safety] consistency_monitor` (off by default,
//! `docs/safety.md`).

use crate::error::{check, ParamError};

/// The monitor's settings as given (the `[safety] consistency_*` keys and the joint's
/// model), before validation by [`ConsistencyParams::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConsistencyConfig {
    /// The model's input gain b of the joint (rad/s² per command unit: per Pa of ΔP, per V),
    /// in (0, 10⁶].
    pub input_gain: f64,
    /// `|F̂ - F̄|` beyond this fraction of `b U` is inconsistent, in (0, 100].
    pub threshold: f64,
    /// How long the residual must stay beyond the threshold, s, in [T, 60].
    pub persistence: f64,
    /// The baseline's time constant, s, in [T, 3600].
    pub time_constant: f64,
}

/// The validated monitor of one joint at period T (immutable).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConsistencyParams {
    /// `threshold · b · U`, rad/s².
    limit: f64,
    /// Periods of persistence: `round(persistence / T)`, at least 1.
    periods: u32,
    /// The baseline's gain per period, `1 - e^{-T/τ}`.
    alpha: f64,
}

/// The monitor's part of a supervisor's state.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ConsistencyState {
    /// The baseline F̄, rad/s².
    pub baseline: f64,
    /// The last residual `F̂ - F̄`, rad/s² (infinite for a non-finite `F̂`).
    pub residual: f64,
    /// Consecutive periods beyond the threshold.
    pub outside: u32,
    /// Whether the baseline has its first sample.
    pub started: bool,
}

impl ConsistencyState {
    /// Forgets the baseline (the controller started afresh: its `F̂` starts again at 0).
    pub fn clear(&mut self) {
        *self = ConsistencyState::default();
    }
}

impl ConsistencyParams {
    /// Checks each setting against the range its [`ConsistencyConfig`] field states, for a
    /// controller whose output limit (largest |u|) is `output_limit` (> 0) at control period
    /// `period` (s, > 0).
    pub fn new(config: &ConsistencyConfig, output_limit: f64, period: f64) -> Result<Self, ParamError> {
        let c = config;
        check("consistency input_gain", c.input_gain, 0.0, 1e6, true, false)?;
        check("consistency_threshold", c.threshold, 0.0, 100.0, true, false)?;
        check("consistency_persistence", c.persistence, period, 60.0, false, false)?;
        check("consistency_time_constant", c.time_constant, period, 3600.0, false, false)?;
        check("output limit", output_limit, 0.0, f64::INFINITY, true, true)?;
        Ok(ConsistencyParams {
            limit: c.threshold * c.input_gain * output_limit,
            periods: (libm::round(c.persistence / period) as u32).max(1),
            alpha: 1.0 - libm::exp(-period / c.time_constant),
        })
    }

    /// The residual's limit `threshold · b · U`, rad/s².
    pub fn limit(&self) -> f64 {
        self.limit
    }

    /// Periods the residual must stay beyond the limit.
    pub fn periods(&self) -> u32 {
        self.periods
    }

    /// One period's `disturbance` F̂ (rad/s², the controller's after its step): updates the
    /// residual and the baseline; whether the residual has now been beyond the limit for the
    /// persistence. The first sample sets the baseline (residual 0); a non-finite F̂ counts as
    /// beyond the limit and leaves the baseline as it was.
    #[inline]
    pub fn check(&self, s: &mut ConsistencyState, disturbance: f64) -> bool {
        if !disturbance.is_finite() {
            s.residual = f64::INFINITY;
            s.outside = s.outside.saturating_add(1);
            return s.outside >= self.periods;
        }
        if !s.started {
            s.baseline = disturbance;
            s.started = true;
        }
        s.residual = disturbance - s.baseline;
        s.baseline += self.alpha * s.residual;
        s.outside = if s.residual.abs() > self.limit { s.outside.saturating_add(1) } else { 0 };
        s.outside >= self.periods
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const T: f64 = 1e-3;

    /// b = 0.005 rad/s² per Pa, U = 3e5 Pa: b U = 1500 rad/s²; threshold 0.2: 300 rad/s².
    fn params(persistence: f64, time_constant: f64) -> ConsistencyParams {
        let c = ConsistencyConfig { input_gain: 0.005, threshold: 0.2, persistence, time_constant };
        ConsistencyParams::new(&c, 3e5, T).unwrap()
    }

    #[test]
    fn the_limit_and_periods_by_hand() {
        let p = params(0.03, 1.0);
        assert!((p.limit() - 300.0).abs() < 1e-9);
        assert_eq!(p.periods(), 30);
    }

    /// A baseline at -200 rad/s² (gravity held) and a step of F̂ to -800 (a residual of 600,
    /// twice the 300 limit): with τ = 1 s the residual after k periods is `600 (1-α)^k`,
    /// α = 1 - e^{-0.001}, still 600 e^{-0.029} = 583 > 300 at the 30th period: the check
    /// trips at exactly the 30th period of the step, not the 29th.
    #[test]
    fn a_step_of_twice_the_limit_trips_after_exactly_the_persistence() {
        let p = params(0.03, 1.0);
        let mut s = ConsistencyState::default();
        for _ in 0..500 {
            assert!(!p.check(&mut s, -200.0));
        }
        assert_eq!(s.residual, 0.0);
        for k in 1..=30 {
            let tripped = p.check(&mut s, -800.0);
            assert_eq!(tripped, k == 30, "period {k}");
            assert_eq!(s.outside, k);
        }
        let expected = -600.0 * libm::exp(-29.0 * T / 1.0);
        assert!((s.residual - expected).abs() < 1e-6, "{} against {expected}", s.residual);
    }

    /// A step of 1.1 × the limit (330) with τ = 0.1 s decays below 300 after
    /// `ln(1.1) / (T / τ) = 9.5` periods: the residual is beyond the limit for 10 periods
    /// (k = 0..9), then back: a persistence of 10 periods trips, one of 11 never does.
    #[test]
    fn a_decaying_residual_trips_only_while_it_lasts() {
        let run = |persistence: f64| {
            let p = params(persistence, 0.1);
            let mut s = ConsistencyState::default();
            p.check(&mut s, 0.0);
            (0..200).any(|_| p.check(&mut s, 330.0))
        };
        assert!(run(0.010));
        assert!(!run(0.011));
    }

    /// A slow change (a ramp of F̂ by 100 rad/s² per second, gravity as the pose changes)
    /// leaves the residual at about `100 τ` = 100 rad/s² with τ = 1 s: never a trip.
    #[test]
    fn a_slow_change_is_followed_by_the_baseline() {
        let p = params(0.03, 1.0);
        let mut s = ConsistencyState::default();
        for k in 0..20_000 {
            assert!(!p.check(&mut s, -200.0 + 100.0 * k as f64 * T));
        }
        assert!((s.residual - 100.0).abs() < 1.0, "{}", s.residual);
    }

    #[test]
    fn a_non_finite_estimate_counts_as_outside_and_keeps_the_baseline() {
        let p = params(0.003, 1.0);
        let mut s = ConsistencyState::default();
        p.check(&mut s, 50.0);
        assert!(!p.check(&mut s, f64::NAN));
        assert!(!p.check(&mut s, f64::INFINITY));
        assert!(p.check(&mut s, f64::NAN));
        assert_eq!(s.baseline, 50.0);
        s.clear();
        assert_eq!(s, ConsistencyState::default());
    }

    #[test]
    fn settings_are_validated_with_their_names() {
        let ok = ConsistencyConfig { input_gain: 0.005, threshold: 0.2, persistence: 0.03, time_constant: 1.0 };
        let bad = |c: ConsistencyConfig, u: f64| ConsistencyParams::new(&c, u, T).unwrap_err().name;
        assert_eq!(bad(ConsistencyConfig { input_gain: 0.0, ..ok }, 1.0), "consistency input_gain");
        assert_eq!(bad(ConsistencyConfig { threshold: f64::NAN, ..ok }, 1.0), "consistency_threshold");
        assert_eq!(bad(ConsistencyConfig { threshold: 101.0, ..ok }, 1.0), "consistency_threshold");
        assert_eq!(bad(ConsistencyConfig { persistence: 0.5 * T, ..ok }, 1.0), "consistency_persistence");
        assert_eq!(bad(ConsistencyConfig { time_constant: 4000.0, ..ok }, 1.0), "consistency_time_constant");
        assert_eq!(bad(ok, 0.0), "output limit");
    }

    proptest! {
        /// Any estimates: the residual is finite or infinite (never NaN), the baseline stays
        /// finite, and a trip needs `periods` outside in a row.
        #[test]
        fn any_estimates_keep_the_state_sane(xs in proptest::collection::vec(prop_oneof![
            -1e4f64..1e4, Just(f64::NAN), Just(f64::INFINITY), Just(-1e300)], 1..300)) {
            let p = params(0.005, 0.2);
            let mut s = ConsistencyState::default();
            for x in xs {
                let tripped = p.check(&mut s, x);
                prop_assert!(!s.residual.is_nan());
                prop_assert!(s.baseline.is_finite());
                prop_assert_eq!(tripped, s.outside >= 5);
            }
        }
    }
}
