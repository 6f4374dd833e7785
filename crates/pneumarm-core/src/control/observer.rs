//! Linear extended state observer, LESO (paper Eqs. 13-16).
//!
//! Each joint is modelled as `θ'' = f + b0 u` with the lumped disturbance `f` as a third
//! state. In discrete time the observer is the zero-order-hold *current* observer of
//! Miklosovic, Radke and Gao (ACC 2006): predict with the exact ZOH model, then correct with
//! the current measurement, `x̂[k] = x̄[k] + L (y[k] - x̄1[k])`. The gains place all three
//! poles of `Φ - L H Φ` at `z = exp(-ω_o T)`, the discrete image of the bandwidth
//! parameterisation `β = (3ω_o, 3ω_o², ω_o³)` of the continuous Eq. 14.
//!
//! Extension beyond the paper: an optional *input model*. Eq. 13 assumes the command acts at
//! once, but a valve's lag and transport delay put `b (lag(u) - u)` into the "disturbance";
//! cancelling that estimate then tries to invert the lag and, with a springy muscle pair,
//! destabilises the loop at any useful bandwidth. [`LesoParams::with_input_model`] passes
//! the applied command through a first-order lag and whole-period delay before the observer
//! uses it, so `F̂` holds only the physical disturbance. Without it the observer is exactly
//! the paper's (and `pyadrc`'s) discrete LESO.
//!
//! Second extension: *spring compensation*. A light joint on a stiff muscle pair (the hand:
//! `k/J ≈ 1e5 s⁻²`, a natural frequency of 300 rad/s) puts a spring far faster than any
//! usable ω_o into `f`, and the LESO cannot cancel it in time. With
//! [`LesoParams::with_spring_compensation`] `g_s` (command per rad, the pair's stiffness
//! over its torque gain) the controllers add `g_s x̂1` to their command and the observer
//! takes it back out of the input it models, so it sees a joint that is again close to the
//! double integrator of Eq. 13 and `F̂` holds only the residual.
//!
//! Third extension: *anti-windup* ([`LesoParams::with_anti_windup`], off by default: the
//! paper's observer). The observer is always fed the command that reached the actuator (after
//! saturation and the supervisor), so `F̂` holds what the plant really did. But a joint held
//! back by a force the saturated actuator cannot overcome (a hand, an obstacle) makes that true
//! disturbance as large as the whole actuator, and once the force goes the estimate needs
//! several `1/ω_o` to come back while the saturated command throws the joint. With anti-windup
//! on, [`LesoParams::update_limited`] is a conditional integration of `F̂`: while the applied
//! command sits at a limit, the correction of `F̂` that would ask for more of the same
//! saturation is skipped (`x̂1`, `x̂2` are still corrected), so `F̂` keeps the value it had when
//! the command saturated.
//!
//! ```
//! use pneumarm_core::control::observer::{LesoParams, LesoState};
//! let leso = LesoParams::new(60.0, 2.0, 1e-3).unwrap();
//! let mut s = LesoState::at(0.0);
//! // A constant disturbance of 5 rad/s² with no input: the estimate converges to it.
//! let (mut angle, mut speed) = (0.0, 0.0);
//! for _ in 0..2000 {
//!     angle += 1e-3 * speed + 0.5e-6 * 5.0;
//!     speed += 1e-3 * 5.0;
//!     leso.update(&mut s, angle, 0.0);
//! }
//! assert!((s.disturbance - 5.0).abs() < 1e-6);
//! ```

use crate::control::controller::OutputLimits;
use crate::error::{check, non_negative, positive, ParamError};
use libm::{exp, round};

/// Longest input-model delay in periods.
pub const MAX_INPUT_DELAY: usize = 32;

/// Observer design: bandwidth ω_o, the input gain guess b0 and the sampling period T.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LesoParams {
    bandwidth: f64,
    input_gain: f64,
    period: f64,
    gains: [f64; 3],
    input_lag_factor: f64,
    input_delay: usize,
    spring_compensation: f64,
    anti_windup: bool,
    /// `T²/2`, computed once.
    half_period_squared: f64,
    /// `1 - input_lag_factor`: the input model's weight on its last output.
    input_hold: f64,
    /// What one unit of modelled input adds to each corrected estimate, `(I - L H) Γ`
    /// (with `Γ = b0 (T²/2, T, 0)`); see [`LesoParams::propose`].
    input_response: [f64; 3],
    /// `input_response · input_lag_factor`: what one unit of the newest input adds.
    source_response: [f64; 3],
}

/// Estimates `(θ̂, θ̂', f̂)` = `(x̂1, x̂2, x̂3)` of Eq. 14.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LesoState {
    /// x̂1, estimated angle, rad.
    pub position: f64,
    /// x̂2, estimated angular velocity, rad/s.
    pub velocity: f64,
    /// x̂3, estimated total disturbance F̂, rad/s².
    pub disturbance: f64,
    /// The input model's output: the command as the observer believes it acts now.
    pub modelled_input: f64,
    delay_line: [f64; MAX_INPUT_DELAY],
    head: usize,
}

impl LesoState {
    /// An observer at rest at `position`.
    pub fn at(position: f64) -> Self {
        LesoState { position, ..LesoState::default() }
    }
}

impl LesoParams {
    /// `observer_bandwidth` ω_o (rad/s), `input_gain` b0 (rad/s² per command unit) and
    /// `period` T (s), all > 0, with `ω_o T < 2` (beyond that the poles alias).
    pub fn new(observer_bandwidth: f64, input_gain: f64, period: f64) -> Result<Self, ParamError> {
        let t = positive("period", period)?;
        let w = crate::error::check("observer_bandwidth", observer_bandwidth, 0.0, 2.0 / t, true, true)?;
        let b0 = positive("input_gain", input_gain)?;
        let z = exp(-w * t);
        let gains = [
            1.0 - z * z * z,
            1.5 / t * (1.0 - z) * (1.0 - z) * (1.0 + z),
            (1.0 - z) * (1.0 - z) * (1.0 - z) / (t * t),
        ];
        let (h, tb) = (0.5 * t * t * b0, t * b0);
        let input_response = [(1.0 - gains[0]) * h, tb - gains[1] * h, -gains[2] * h];
        Ok(LesoParams { bandwidth: w, input_gain: b0, period: t, gains, input_lag_factor: 1.0, input_delay: 0, spring_compensation: 0.0, anti_windup: false, half_period_squared: 0.5 * t * t, input_hold: 0.0, input_response, source_response: input_response })
    }

    /// The same observer with an input model: first-order `lag` (s, >= 0; 0 = none) after a
    /// transport `delay` (s, >= 0, rounded to whole periods, at most [`MAX_INPUT_DELAY`]).
    pub fn with_input_model(self, lag: f64, delay: f64) -> Result<Self, ParamError> {
        let lag = non_negative("input_lag", lag)?;
        let delay = check("input_delay", delay, 0.0, (MAX_INPUT_DELAY as f64 - 0.5) * self.period, false, true)?;
        let input_lag_factor = if lag > 0.0 { 1.0 - exp(-self.period / lag) } else { 1.0 };
        Ok(LesoParams {
            input_lag_factor,
            input_hold: 1.0 - input_lag_factor,
            source_response: self.input_response.map(|k| k * input_lag_factor),
            input_delay: round(delay / self.period) as usize,
            ..self
        })
    }

    /// The same observer with spring compensation `g_s` (command units per rad, >= 0; 0 = the
    /// paper's LESO): the controllers' command carries `g_s x̂1` on top of their law, which
    /// the observer removes from the input it models.
    pub fn with_spring_compensation(self, spring_compensation: f64) -> Result<Self, ParamError> {
        Ok(LesoParams { spring_compensation: non_negative("spring_compensation", spring_compensation)?, ..self })
    }

    /// The same observer with (`true`) or without (`false`, the paper's) the conditional
    /// integration of `F̂` in [`update_limited`](Self::update_limited).
    pub fn with_anti_windup(self, anti_windup: bool) -> Self {
        LesoParams { anti_windup, ..self }
    }

    /// Whether [`update_limited`](Self::update_limited) integrates `F̂` conditionally.
    pub fn anti_windup(&self) -> bool {
        self.anti_windup
    }

    /// The command that holds the estimated angle against the compensated spring, `g_s x̂1`;
    /// controllers add it to their law.
    #[inline]
    pub fn spring_command(&self, state: &LesoState) -> f64 {
        self.spring_compensation * state.position
    }

    /// Spring compensation `g_s`, command units per rad (0: none).
    pub fn spring_compensation(&self) -> f64 {
        self.spring_compensation
    }

    /// Input-model delay in whole periods.
    pub fn input_delay(&self) -> usize {
        self.input_delay
    }

    /// Observer bandwidth ω_o, rad/s.
    pub fn bandwidth(&self) -> f64 {
        self.bandwidth
    }

    /// Assumed input gain b0.
    pub fn input_gain(&self) -> f64 {
        self.input_gain
    }

    /// Sampling period T, s.
    pub fn period(&self) -> f64 {
        self.period
    }

    /// Discrete correction gains `L = (l1, l2, l3)`.
    pub fn gains(&self) -> [f64; 3] {
        self.gains
    }

    /// Continuous-time gains `β = (3ω_o, 3ω_o², ω_o³)` of Eq. 14, for the Eq. 17 check.
    pub fn continuous_gains(&self) -> [f64; 3] {
        let w = self.bandwidth;
        [3.0 * w, 3.0 * w * w, w * w * w]
    }

    /// One observer step with measurement `y[k]` and the input `u[k-1]` that was applied
    /// during the last period (after saturation: the observer must see what the plant got).
    #[inline]
    pub fn update(&self, state: &mut LesoState, measurement: f64, previous_input: f64) {
        let step = self.propose(state, measurement, previous_input);
        self.commit(state, &step);
    }

    /// What [`update`](Self::update) would write, without writing it: a controller that may
    /// still reject the sample reads the estimates from here and commits them only if it
    /// accepts, instead of copying the whole state (with its delay line) to keep it intact.
    ///
    /// Predict-correct, `x̂ = x̄ + L (y - x̄1)` with `x̄ = Φ x̂[k-1] + Γ u`, evaluated as
    /// `x̂ = (x̄⁰ + L (y - x̄⁰1)) + (I - L H) Γ u` where `x̄⁰ = Φ x̂[k-1]` is the prediction
    /// without the input: the same sum in another order (round-off only), in which the input,
    /// the value a controller computed last and so the one its next step waits for, enters
    /// through one product and one sum instead of six operations in a row. For the same
    /// reason the input model `m = (1 - a) m[k-1] + a (source + offset)` (source: the input, or
    /// the delay line's oldest entry; offset: the spring part `-g_s x̂1[k-1]` when there is no
    /// delay line) enters as `(I - L H) Γ ((1 - a) m[k-1] + a offset) + (I - L H) Γ a source`.
    #[inline]
    pub fn propose(&self, state: &LesoState, measurement: f64, previous_input: f64) -> LesoStep {
        let t = self.period;
        let spring = self.spring_command(state);
        let input = previous_input - spring;
        let (source, offset) =
            if self.input_delay == 0 { (previous_input, -spring) } else { (state.delay_line[state.head], 0.0) };
        let carried = self.input_hold * state.modelled_input + self.input_lag_factor * offset;
        let d = state.disturbance;
        let free_position = state.position + t * state.velocity + self.half_period_squared * d;
        let free_innovation = measurement - free_position;
        let [l1, l2, l3] = self.gains;
        let [k1, k2, k3] = self.input_response;
        let [s1, s2, s3] = self.source_response;
        LesoStep {
            position: ((free_position + l1 * free_innovation) + k1 * carried) + s1 * source,
            velocity: (((state.velocity + t * d) + l2 * free_innovation) + k2 * carried) + s2 * source,
            disturbance: ((d + l3 * free_innovation) + k3 * carried) + s3 * source,
            modelled_input: carried + self.input_lag_factor * source,
            input,
        }
    }

    /// [`propose`](Self::propose) with `input` for a controller whose law is
    /// `u = (… - F̂) / b0` and whose last applied command `previous_command` could not leave
    /// `limits` (`input` is that command, or what the control options make of it): with
    /// anti-windup on and the command at its upper limit, `F̂` does not fall (a lower `F̂`
    /// would ask for a larger `u`), at the lower limit it does not rise; otherwise exactly
    /// [`propose`](Self::propose).
    #[inline]
    pub fn propose_limited(&self, state: &LesoState, measurement: f64, input: f64, previous_command: f64,
                           limits: &OutputLimits) -> LesoStep {
        let mut step = self.propose(state, measurement, input);
        let before = state.disturbance;
        if self.anti_windup
            && ((previous_command >= limits.max() && step.disturbance < before)
                || (previous_command <= limits.min() && step.disturbance > before))
        {
            step.disturbance = before;
        }
        step
    }

    /// [`propose_limited`](Self::propose_limited), committed.
    #[inline]
    pub fn update_limited(&self, state: &mut LesoState, measurement: f64, input: f64, previous_command: f64,
                          limits: &OutputLimits) {
        let step = self.propose_limited(state, measurement, input, previous_command, limits);
        self.commit(state, &step);
    }

    /// Writes a [`propose`](Self::propose)d step into `state` (estimates, input model, and the
    /// delay line when there is one).
    #[inline]
    pub fn commit(&self, state: &mut LesoState, step: &LesoStep) {
        if self.input_delay != 0 {
            state.delay_line[state.head] = step.input;
            state.head = if state.head + 1 == self.input_delay { 0 } else { state.head + 1 };
        }
        state.modelled_input = step.modelled_input;
        state.position = step.position;
        state.velocity = step.velocity;
        state.disturbance = step.disturbance;
    }
}

/// One proposed observer step (see [`LesoParams::propose`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LesoStep {
    /// x̂1 after the step, rad.
    pub position: f64,
    /// x̂2 after the step, rad/s.
    pub velocity: f64,
    /// x̂3 after the step, rad/s².
    pub disturbance: f64,
    /// The input model's output after the step.
    pub modelled_input: f64,
    /// The input entering the delay line (the command less the spring part).
    input: f64,
}

impl LesoStep {
    /// The spring part of the command for these estimates, `g_s x̂1`.
    #[inline]
    pub fn spring_command(&self, leso: &LesoParams) -> f64 {
        leso.spring_compensation * self.position
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_aliasing_bandwidth() {
        let e = LesoParams::new(3000.0, 1.0, 1e-3).unwrap_err();
        assert_eq!(e.name, "observer_bandwidth");
        assert_eq!(LesoParams::new(10.0, 0.0, 1e-3).unwrap_err().name, "input_gain");
    }

    /// The delay line holds `MAX_INPUT_DELAY` periods: a delay that rounds to the last slot
    /// is kept, one of `MAX_INPUT_DELAY - 1/2` periods or more is refused with that bound.
    #[test]
    fn input_delay_is_bounded_by_the_delay_line() {
        let p = LesoParams::new(50.0, 1.0, 1e-3).unwrap();
        let top = (MAX_INPUT_DELAY as f64 - 0.5) * 1e-3;
        assert_eq!(p.with_input_model(0.0, top * (1.0 - 1e-9)).unwrap().input_delay(), MAX_INPUT_DELAY - 1);
        let e = p.with_input_model(0.0, top).unwrap_err();
        assert_eq!((e.name, e.max), ("input_delay", top));
    }

    /// What the observer was built with, read back; Eq. 14's continuous gains by hand for
    /// ω_o = 50 rad/s: (3·50, 3·50², 50³).
    #[test]
    fn the_observer_reports_its_bandwidth_gains_and_spring_compensation() {
        let p = LesoParams::new(50.0, 2.0, 1e-3).unwrap().with_spring_compensation(2.5).unwrap();
        assert_eq!((p.bandwidth(), p.input_gain(), p.period(), p.spring_compensation()), (50.0, 2.0, 1e-3, 2.5));
        assert_eq!(p.continuous_gains(), [150.0, 7500.0, 125_000.0]);
        assert_eq!(LesoParams::new(50.0, 2.0, 1e-3).unwrap().spring_compensation(), 0.0);
    }

    #[test]
    fn input_model_delays_then_lags() {
        let p = LesoParams::new(50.0, 1.0, 1e-3).unwrap().with_input_model(0.02, 0.003).unwrap();
        assert_eq!(p.input_delay(), 3);
        let mut s = LesoState::at(0.0);
        let mut seen = [0.0; 6];
        for v in seen.iter_mut() {
            p.update(&mut s, 0.0, 1.0);
            *v = s.modelled_input;
        }
        assert_eq!(&seen[..3], &[0.0, 0.0, 0.0]);
        let f = 1.0 - libm::exp(-1e-3 / 0.02);
        assert!((seen[3] - f).abs() < 1e-15 && seen[4] > seen[3]);
    }

    /// A damped spring-mass `θ'' = -ω_s² θ + b u` held at 0.5 rad by an ADRC-type law. The
    /// plain observer's `F̂` holds the whole spring, `-ω_s² θ`; with `g_s = ω_s²/b` and the
    /// law's command carrying `g_s x̂1`, `F̂` settles near 0 (only the x̂1-vs-θ residual).
    #[test]
    fn spring_compensation_removes_the_spring_from_the_estimate() {
        let (ws2, b, t) = (1.0e4, 2.0, 1e-3);
        let run = |g_s: f64| {
            let p = LesoParams::new(200.0, b, t).unwrap().with_spring_compensation(g_s).unwrap();
            let mut s = LesoState::at(0.0);
            let (mut q, mut v, mut u) = (0.0, 0.0, 0.0);
            for _ in 0..5000 {
                p.update(&mut s, q, u);
                u = (400.0 * (0.5 - s.position) - 40.0 * s.velocity - s.disturbance) / b + p.spring_command(&s);
                for _ in 0..10 {
                    let a = -ws2 * q + b * u - 40.0 * v;
                    v += a * t / 10.0;
                    q += v * t / 10.0;
                }
            }
            (q, s.disturbance)
        };
        let (q_plain, f_plain) = run(0.0);
        assert!((q_plain - 0.5).abs() < 1e-3 && (f_plain + ws2 * q_plain).abs() < 1e-3 * ws2, "plain: {q_plain} {f_plain}");
        let (q_comp, f_comp) = run(ws2 / b);
        assert!((q_comp - 0.5).abs() < 1e-3 && f_comp.abs() < 1e-3 * ws2 * q_comp, "compensated: {q_comp} {f_comp}");
        assert!(LesoParams::new(50.0, 1.0, 1e-3).unwrap().with_spring_compensation(-1.0).is_err());
    }

    #[test]
    fn error_dynamics_has_triple_pole() {
        // Characteristic polynomial of Φ - L H Φ is (z - e^{-ωT})³.
        let p = LesoParams::new(80.0, 1.0, 1e-3).unwrap();
        let [l1, l2, l3] = p.gains();
        let t = 1e-3;
        // Error map: e' = (I - L H) Φ e; H Φ = [1, t, t²/2].
        let hphi = [1.0, t, 0.5 * t * t];
        let phi = [[1.0, t, 0.5 * t * t], [0.0, 1.0, t], [0.0, 0.0, 1.0]];
        let l = [l1, l2, l3];
        let mut m = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] = phi[i][j] - l[i] * hphi[j];
            }
        }
        let tr = m[0][0] + m[1][1] + m[2][2];
        let minors = m[0][0] * m[1][1] - m[0][1] * m[1][0] + m[0][0] * m[2][2]
            - m[0][2] * m[2][0]
            + m[1][1] * m[2][2]
            - m[1][2] * m[2][1];
        let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
        let z = libm::exp(-80.0 * t);
        assert!((tr - 3.0 * z).abs() < 1e-12);
        assert!((minors - 3.0 * z * z).abs() < 1e-12);
        assert!((det - z * z * z).abs() < 1e-12);
    }

    /// A joint blocked at 0 (y = 0 every period: `θ'' = 0 = F + b0 u`) driven by a constant
    /// applied command u has the true disturbance `F = -b0 u`; the observer's steady state is
    /// `x̂ = (0, 0, -b0 u)` (innovation 0 there). Fed the command the actuator got (a supervisor
    /// let 0.25 through of a saturated wish of 1), `F̂` settles at `-b0 · 0.25`; fed the wish,
    /// at `-b0`, four times the disturbance there is.
    #[test]
    fn fed_the_applied_command_the_estimate_is_the_true_disturbance() {
        let b0 = 3.0;
        let p = LesoParams::new(100.0, b0, 1e-3).unwrap();
        for (fed, expected) in [(0.25, -0.75), (1.0, -3.0)] {
            let mut s = LesoState::at(0.0);
            for _ in 0..5000 {
                p.update(&mut s, 0.0, fed);
            }
            assert!((s.disturbance - expected).abs() < 1e-9 && s.velocity.abs() < 1e-9, "{fed}: {s:?}");
        }
    }

    /// Anti-windup on, the same blocked joint at a saturated command of 1 (the limit): the
    /// first update (input 0, nothing predicted, innovation 0) leaves `F̂ = 0`; every later one
    /// predicts `b0 T² / 2` of motion that does not come, which would lower `F̂` (ask for more
    /// u): held at exactly 0, while x̂1 and x̂2 are corrected as by `update`. At the lower limit
    /// the mirror image. Off, `update_limited` is `update` bit for bit, and `F̂` winds to `-b0`.
    #[test]
    fn anti_windup_holds_the_estimate_at_a_limit() {
        let limits = OutputLimits::symmetric(1.0).unwrap();
        let plain = LesoParams::new(100.0, 3.0, 1e-3).unwrap();
        let aw = plain.with_anti_windup(true);
        assert!(aw.anti_windup() && !plain.anti_windup());
        for u in [1.0, -1.0] {
            let (mut a, mut b, mut c) = (LesoState::at(0.0), LesoState::at(0.0), LesoState::at(0.0));
            let mut input = 0.0;
            for _ in 0..5000 {
                let mut d = a;
                aw.update_limited(&mut a, 0.0, input, input, &limits);
                plain.update(&mut d, 0.0, input);
                assert_eq!((a.position, a.velocity, a.disturbance), (d.position, d.velocity, 0.0));
                plain.update_limited(&mut b, 0.0, input, input, &limits);
                plain.update(&mut c, 0.0, input);
                assert_eq!(b, c);
                input = u;
            }
            assert!((b.disturbance + 3.0 * u).abs() < 1e-9);
        }
        // Below the limit, or with F̂ moving the other way, the correction is kept.
        let mut a = LesoState::at(0.0);
        aw.update_limited(&mut a, 1e-3, 0.5, 0.5, &limits);
        let mut c = LesoState::at(0.0);
        plain.update(&mut c, 1e-3, 0.5);
        assert_eq!(a, c);
        let (mut a, mut c) = (LesoState::at(0.0), LesoState::at(0.0));
        aw.update_limited(&mut a, 1e-3, 1.0, 1.0, &limits);
        plain.update(&mut c, 1e-3, 1.0);
        assert!(c.disturbance > 0.0 && a == c, "a reading ahead of the prediction raises F̂ even at the upper limit");
    }

    proptest::proptest! {
        /// Any readings and applied inputs (within or at the limits ±1): off, `update_limited`
        /// is `update` bit for bit; on, x̂1, x̂2 and the input model are `update`'s from the same
        /// state, and `F̂` is `update`'s or, with the input at a limit, kept where it was, never
        /// moved further into that limit (not below at +1, not above at -1).
        #[test]
        fn anti_windup_only_ever_keeps_the_estimate(
            steps in proptest::collection::vec((-1.0f64..1.0, proptest::prop_oneof![-1.0f64..1.0, proptest::strategy::Just(1.0), proptest::strategy::Just(-1.0)]), 1..200),
        ) {
            let limits = OutputLimits::symmetric(1.0).unwrap();
            let plain = LesoParams::new(150.0, 4.0, 1e-3).unwrap().with_input_model(0.02, 0.002).unwrap();
            let aw = plain.with_anti_windup(true);
            let (mut off, mut on) = (LesoState::at(0.0), LesoState::at(0.0));
            for (y, u) in steps {
                let mut reference = off;
                plain.update(&mut reference, y, u);
                plain.update_limited(&mut off, y, u, u, &limits);
                proptest::prop_assert_eq!(off, reference);
                let (before, mut free) = (on.disturbance, on);
                plain.update(&mut free, y, u);
                aw.update_limited(&mut on, y, u, u, &limits);
                proptest::prop_assert_eq!((on.position, on.velocity, on.modelled_input), (free.position, free.velocity, free.modelled_input));
                let kept = on.disturbance == before;
                proptest::prop_assert!(on.disturbance == free.disturbance || kept);
                if u >= 1.0 {
                    proptest::prop_assert!(on.disturbance >= before);
                } else if u <= -1.0 {
                    proptest::prop_assert!(on.disturbance <= before);
                } else {
                    proptest::prop_assert_eq!(on.disturbance, free.disturbance);
                }
            }
        }
    }
}
