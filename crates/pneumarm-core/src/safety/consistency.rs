//! The model-consistency monitor: does the joint do what the applied command should make it
//! do?
//!
//! **The residual.** The supervisor models its joint as the LESO-based controllers do,
//! `θ'' = F + b u` (Eq. 13), and runs its *own* extended state observer (Eq. 14-16,
//! [`LesoParams`]) on the measured angle and the command it let through, with the model's
//! input gain b (`input_gain`) and the model's valves as the input model (`input_lag`,
//! `input_delay`: the command as the muscles receive it). Its estimate `F̂`, less the model's
//! own spring and damping (`stiffness · θ̂ + damping · θ̂'` added back), is the part of the
//! joint's acceleration the applied command and the model do not explain: gravity, friction,
//! the arm's coupling, the error of b, and a fault. Gravity and the load change slowly with the pose; a
//! burst muscle, a broken rope, a valve stuck open or a lost supply change `F̂` within the
//! valves' lag, by a good part of what the whole actuator can give. So the residual is `F̂`
//! against its own slow baseline `F̄` (a first-order low-pass of `F̂` with `time_constant`):
//! `r = F̂ - F̄`. It trips when `|r|` exceeds `threshold` times the model's authority `b U`
//! (the joint's acceleration under the full command `U`, the actuator's largest |ΔP| or |V|)
//! for `persistence` in a row, as [`crate::safety::pressure_check`] does with its gauges.
//! The rule for every joint is that one fraction of its own authority: the thresholds come
//! from the model, none is set per joint.
//!
//! Why its own observer and not the controller's: the residual is then the same function of
//! the plant's answer under PID, PSMC, NPSMC and ADRC (a controller's observer has that
//! controller's bandwidth, and ADRC's fast one passes the valves' lag into `F̂` on every
//! fast move), and a controller without an observer is monitored too. Why an observer and not
//! a one-step prediction of the angle: the prediction differentiates the quantised encoder
//! twice; the observer is that prediction's error filtered at `bandwidth`. The observer
//! starts at 0 while the joint's true `F` is gravity's, so for `settle` periods
//! (`round(10 / (ω_o T))`, when the step response of its triple pole,
//! `1 - e^{-x}(1 + x + x²/2)` with `x = ω_o t`, is within 0.3 % of the truth) the baseline
//! follows `F̂` and nothing is counted. A held joint (a hand, an obstacle) is, to the model, a
//! fault like any other: a force it does not have.
//!
//! Beyond the paper; an option, `[safety] consistency_monitor` (off by default,
//! `docs/safety.md`).

use crate::control::observer::{LesoParams, LesoState};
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
    /// The supervisor's observer's bandwidth ω_o, rad/s, in (0, 2/T).
    pub bandwidth: f64,
    /// The model's valve lag the observer puts the applied command through, s, in [0, 3600]
    /// (0: none, a motor).
    pub input_lag: f64,
    /// The model's valve transport delay, s, in [0, 31.5 T].
    pub input_delay: f64,
    /// The model's spring: the angular acceleration per rad of the pair's own stiffness at
    /// P0, rad/s² per rad, in [0, 10⁹] (0 for a motor); taken out of `F̂` with the observer's
    /// angle (not modelled inside the observer as the controllers' spring compensation is:
    /// without a command that cancels it, a spring far stiffer than ω_o², the hand's, makes
    /// that observer ring).
    pub stiffness: f64,
    /// The model's damping: the deceleration per rad/s (a motor's back-EMF and viscous
    /// friction over the inertia), 1/s, in [0, 10⁶]; taken out of `F̂` with the observer's
    /// velocity.
    pub damping: f64,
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
    /// The supervisor's own observer (model b, the model's valves as its input model).
    observer: LesoParams,
    /// Periods after a (re)start in which the baseline follows `F̂` and nothing is counted.
    settle: u32,
    /// The model's spring, rad/s² per rad.
    stiffness: f64,
    /// The model's damping, 1/s.
    damping: f64,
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
    /// The supervisor's observer (started at the first reading it is given).
    pub observer: LesoState,
    /// The command applied in the last observed period (Pa of ΔP or V).
    pub last_input: f64,
    /// Periods observed since the (re)start, up to the settling time.
    pub observed: u32,
    /// The largest `|r|` after the settling time, as a fraction of the limit (a record of
    /// how near the monitor came to tripping; no decision reads it).
    pub peak: f64,
}

impl ConsistencyState {
    /// Forgets the observer and the baseline (a restart: the next reading starts them again).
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
        check("consistency_bandwidth", c.bandwidth, 0.0, 2.0 / period, true, true)?;
        check("consistency input_lag", c.input_lag, 0.0, 3600.0, false, false)?;
        check("consistency input_delay", c.input_delay, 0.0, 31.5 * period, false, false)?;
        check("consistency stiffness", c.stiffness, 0.0, 1e9, false, false)?;
        check("consistency damping", c.damping, 0.0, 1e6, false, false)?;
        let observer = LesoParams::new(c.bandwidth, c.input_gain, period)?.with_input_model(c.input_lag, c.input_delay)?;
        Ok(ConsistencyParams {
            limit: c.threshold * c.input_gain * output_limit,
            periods: (libm::round(c.persistence / period) as u32).max(1),
            alpha: 1.0 - libm::exp(-period / c.time_constant),
            observer,
            settle: libm::round(10.0 / (c.bandwidth * period)) as u32,
            stiffness: c.stiffness,
            damping: c.damping,
        })
    }

    /// Periods after a (re)start before the residual counts, `round(10 / (ω_o T))`.
    pub fn settle_periods(&self) -> u32 {
        self.settle
    }

    /// The supervisor's observer.
    pub fn observer(&self) -> &LesoParams {
        &self.observer
    }

    /// One running period: the observer takes the reading `measurement` (rad, plausible) with
    /// the command applied in the last observed period, then remembers `applied` (this
    /// period's, Pa of ΔP or V) for the next; then [`check`](Self::check) on its `F̂` less the
    /// model's spring and damping (`F̂ + stiffness · θ̂ + damping · θ̂'`: the constant part
    /// of the spring is the baseline's), except in the settling periods, where the
    /// baseline follows it. Whether the joint is now inconsistent.
    #[inline]
    pub fn observe(&self, s: &mut ConsistencyState, measurement: f64, applied: f64) -> bool {
        if s.observed == 0 {
            s.observer = LesoState::at(measurement);
        } else {
            self.observer.update(&mut s.observer, measurement, s.last_input);
        }
        s.last_input = applied;
        let o = &s.observer;
        let unexplained = o.disturbance + self.stiffness * o.position + self.damping * o.velocity;
        if s.observed < self.settle {
            s.observed += 1;
            s.baseline = unexplained;
            s.started = true;
            return false;
        }
        let inconsistent = self.check(s, unexplained);
        s.peak = s.peak.max(s.residual.abs() / self.limit);
        inconsistent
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
        let c = ConsistencyConfig { input_gain: 0.005, threshold: 0.2, persistence, time_constant, ..config() };
        ConsistencyParams::new(&c, 3e5, T).unwrap()
    }

    /// ω_o = 50 rad/s, no valves: settles in round(10 / 0.05) = 200 periods.
    fn config() -> ConsistencyConfig {
        ConsistencyConfig { input_gain: 0.005, threshold: 0.2, persistence: 0.03, time_constant: 1.0, bandwidth: 50.0, input_lag: 0.0, input_delay: 0.0, stiffness: 0.0, damping: 0.0 }
    }

    /// A double integrator `θ'' = F + b u` advanced exactly over one period of constant `u`
    /// and `F` (the model the observer assumes, so its residual is the disturbance's change).
    fn advance(x: &mut (f64, f64), f: f64, u: f64) {
        let a = f + 0.005 * u;
        x.0 += T * x.1 + 0.5 * T * T * a;
        x.1 += T * a;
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

    /// The supervisor's observer on a joint that is its model, held by gravity (F = -200
    /// rad/s²) against a command of 4e4 Pa (b u = 200): the observer starts at F̂ = 0, and
    /// after the 200 settling periods (x = ω_o t = 10) has e^{-10}(1 + 10 + 50) = 0.28 % of
    /// the 200 left, 0.55 rad/s², which the baseline then follows: the residual stays below
    /// 1 rad/s², 1/300 of the limit. A step of F by 2 × the 300 rad/s² limit (a burst muscle)
    /// makes `F̂` follow as the triple pole's step response `1 - e^{-x}(1 + x + x²/2)`, which
    /// passes one half (the limit) at x = 2.674 (solved by hand: e^{-x}(1 + x + x²/2) = 1/2),
    /// 53.5 periods at ω_o T = 0.05. The first reading that shows the step is the second
    /// after it (k = 1), so the residual passes the limit at k = 53.5 and the check's 30th
    /// period beyond it is k = 82.5 (the discrete pole is the continuous one's image: within
    /// a period of it), and never before.
    #[test]
    fn a_disturbance_step_is_found_after_the_observer_and_the_persistence() {
        let p = ConsistencyParams::new(&config(), 3e5, T).unwrap();
        assert_eq!(p.settle_periods(), 200);
        let mut s = ConsistencyState::default();
        let mut x = (0.3, 0.0);
        for _ in 0..1000 {
            assert!(!p.observe(&mut s, x.0, 4e4));
            advance(&mut x, -200.0, 4e4);
        }
        assert!(s.residual.abs() < 1.0 && s.peak < 1.0 / 300.0, "{} {}", s.residual, s.peak);
        assert!((s.observer.disturbance + 200.0).abs() < 0.55);
        let mut tripped = None;
        for k in 0..200 {
            if p.observe(&mut s, x.0, 4e4) && tripped.is_none() {
                tripped = Some(k);
            }
            advance(&mut x, -800.0, 4e4);
        }
        let k = tripped.expect("a step of twice the limit trips");
        assert!((82..=83).contains(&k), "tripped {k} periods after the step");
        // Twice the limit, less what the baseline (τ = 1 s) follows over those 0.2 s.
        assert!(s.peak > 2.0 * 0.8 && s.peak < 2.0, "{}", s.peak);
    }

    /// A command the observer knows (a swing of ΔP across the range on the model) leaves the
    /// residual at round-off: the monitor does not trip on a controller's fast moves, whatever
    /// the controller, as long as the joint answers as the model says. Through a valve lag of
    /// 30 ms the same, when the plant's input has that lag too.
    #[test]
    fn a_joint_that_answers_as_the_model_never_trips() {
        for lag in [0.0, 0.03] {
            let p = ConsistencyParams::new(&ConsistencyConfig { input_lag: lag, ..config() }, 3e5, T).unwrap();
            let a = if lag > 0.0 { 1.0 - libm::exp(-T / lag) } else { 1.0 };
            let mut s = ConsistencyState::default();
            let (mut x, mut felt) = ((0.0, 0.0), 0.0);
            for k in 0..3000 {
                let u = if (k / 50) % 2 == 0 { 3e5 } else { -3e5 };
                assert!(!p.observe(&mut s, x.0, u), "period {k}");
                felt += a * (u - felt);
                advance(&mut x, -50.0, felt);
            }
            assert!(s.peak < 0.05, "lag {lag}: {}", s.peak);
        }
    }

    /// Swings of ±2e4 Pa (b u = ±100 rad/s²) on a joint with the model's spring (400 rad/s²
    /// per rad: a pair's own stiffness) and damping (4 /s: a motor's back-EMF), integrated in
    /// 100 sub-steps: the residual takes both out with the observer's angle and velocity
    /// (F̂ lags the true force by about 3 / ω_o, what stays of it is under half the limit), so the record stays below the
    /// limit; without them
    /// in the monitor's model the same joint trips (the spring's 400 rad/s² per rad over the
    /// swing's 0.25 rad is a third of the limit, and it moves at the swing's pace).
    #[test]
    fn the_models_spring_and_damping_are_not_a_fault() {
        let run = |stiffness: f64, damping: f64| {
            let p = ConsistencyParams::new(&ConsistencyConfig { stiffness, damping, ..config() }, 3e5, T).unwrap();
            let mut s = ConsistencyState::default();
            let mut x = (0.0f64, 0.0f64);
            let mut tripped = false;
            for k in 0..3000 {
                let u = if (k / 300) % 2 == 0 { 2e4 } else { -2e4 };
                tripped |= p.observe(&mut s, x.0, u);
                for _ in 0..100 {
                    x.1 += 1e-5 * (0.005 * u - 400.0 * x.0 - 4.0 * x.1);
                    x.0 += 1e-5 * x.1;
                }
            }
            (tripped, s.peak)
        };
        let (tripped, peak) = run(400.0, 4.0);
        assert!(!tripped && peak < 0.5, "{peak}");
        assert!(run(0.0, 0.0).1 > 1.0);
    }

    #[test]
    fn settings_are_validated_with_their_names() {
        let ok = config();
        let bad = |c: ConsistencyConfig, u: f64| ConsistencyParams::new(&c, u, T).unwrap_err().name;
        assert_eq!(bad(ConsistencyConfig { input_gain: 0.0, ..ok }, 1.0), "consistency input_gain");
        assert_eq!(bad(ConsistencyConfig { threshold: f64::NAN, ..ok }, 1.0), "consistency_threshold");
        assert_eq!(bad(ConsistencyConfig { threshold: 101.0, ..ok }, 1.0), "consistency_threshold");
        assert_eq!(bad(ConsistencyConfig { persistence: 0.5 * T, ..ok }, 1.0), "consistency_persistence");
        assert_eq!(bad(ConsistencyConfig { time_constant: 4000.0, ..ok }, 1.0), "consistency_time_constant");
        assert_eq!(bad(ok, 0.0), "output limit");
        assert_eq!(bad(ConsistencyConfig { bandwidth: 0.0, ..ok }, 1.0), "consistency_bandwidth");
        assert_eq!(bad(ConsistencyConfig { bandwidth: 2500.0, ..ok }, 1.0), "consistency_bandwidth");
        assert_eq!(bad(ConsistencyConfig { input_lag: -1.0, ..ok }, 1.0), "consistency input_lag");
        assert_eq!(bad(ConsistencyConfig { input_delay: 0.04, ..ok }, 1.0), "consistency input_delay");
        assert_eq!(bad(ConsistencyConfig { stiffness: -1.0, ..ok }, 1.0), "consistency stiffness");
        assert_eq!(bad(ConsistencyConfig { damping: f64::NAN, ..ok }, 1.0), "consistency damping");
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
