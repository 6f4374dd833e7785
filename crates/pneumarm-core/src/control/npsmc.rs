//! The paper's novel proxy-based sliding mode controller with LESO (Eqs. 21-29).
//!
//! A massless proxy `θ_p` slides toward `θ_d` on `s_p = θ̇_d - θ̇_p + λ_H (θ_d - θ_p)` (Eq. 21)
//! with force `γ_N sgn(s_p)`, and a PD coupling `K_p (θ_p - θ̂_q) + K_d (θ̇_p - θ̂̇_q)` to the
//! LESO's estimate `θ̂_q` balances it (Eq. 25 with `J_p = 0`). The command, Eqs. 28-29, is
//!
//! `u = (θ̈_d + λ_H (θ̇_d - θ̂̇_q) - F̂ + f) / b0`, `f = γ_N sat((K_d s_q - (K_d λ_H - K_p) a) / γ_N)`,
//!
//! with `a = θ_p - θ̂_q` and `s_q` of Eq. 22. Where this module departs from the print:
//! - Eq. 26 drops `-θ̇_p` from the argument of `sgn`; the closed form Eq. 27 (and Eq. 28) only
//!   follows with it, `sgn(θ̇_d + λ_H (θ_d - θ_p) - θ̇_p)`, which is Eq. 21's `s_p`. We use that.
//! - The proxy is advanced by backward Euler (as Kikuuwe does for PSMC) rather than by the
//!   continuous Eq. 27, which makes the saturation argument
//!   `((K_p T + K_d)/(1 + λ_H T)) s_p* + K_p (θ_p[k-1] - θ̂_q) - K_d θ̂̇_q`; it tends to
//!   Eq. 28's argument as `T → 0` and keeps the proxy chatter-free at any `T`.
//! - The observer is fed the command after output saturation, so `F̂` does not absorb the
//!   saturation itself.
//!
//! While `|f| < γ_N` the proxy follows `θ_d` (exponentially at rate λ_H after a jump), the
//! joint follows the proxy as a PD loop with `ë + (λ_H + K_d) ė + K_p e = 0`, and `F̂`
//! cancels gravity, friction and load. Past saturation the joint is pulled toward the proxy
//! with bounded effort while the proxy returns to `θ_d` at rate λ_H: overdamped recovery.
//!
//! ```
//! use pneumarm_core::control::controller::{Controller, OutputLimits, Reference};
//! use pneumarm_core::control::npsmc::NpsmcParams;
//! use pneumarm_core::control::observer::LesoParams;
//! let leso = LesoParams::new(60.0, 2.0, 1e-3).unwrap();
//! let c = NpsmcParams::new(100.0, 20.0, 5.0, 10.0, leso, OutputLimits::symmetric(50.0).unwrap()).unwrap();
//! let mut s = c.initial_state(0.0);
//! let u = c.step(&mut s, &Reference::hold(0.5), 0.0);
//! assert!(u > 0.0 && u <= 50.0);
//! assert_eq!(s.coupling, 10.0); // a 0.5 rad jump saturates the coupling at γ_N
//! ```

use crate::control::controller::{inputs_ok, Controller, OutputLimits, Reference, Terms};
use crate::error::{non_negative, positive, ParamError};
use crate::control::observer::{LesoParams, LesoState, LesoStep};
use crate::control::options::{ControlOptions, OptionsState};

/// NPSMC gains and its observer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NpsmcParams {
    kp: f64,
    kd: f64,
    lambda: f64,
    coupling_limit: f64,
    leso: LesoParams,
    limits: OutputLimits,
    /// `K_p T + K_d`: the coupling force per unit proxy velocity under backward Euler.
    stiffness: f64,
    /// `stiffness / (1 + λ_H T)`: the coupling force per unit free sliding variable.
    sliding_gain: f64,
    /// `1 / stiffness` and `1 / b0`, computed once: the step multiplies (a division's latency
    /// sits on the loop's critical path twice per step). Round-off differs from dividing.
    inverse_stiffness: f64,
    inverse_input_gain: f64,
    /// `T / stiffness`: the proxy's step per unit of `f - free coupling`.
    period_over_stiffness: f64,
    /// Feed-forward, b0 scheduling and valve compensation (options.rs); none: the paper's.
    options: ControlOptions,
}

/// NPSMC data: the observer, the proxy and the terms of the last step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct NpsmcState {
    /// LESO estimates (x̂1, x̂2, x̂3).
    pub leso: LesoState,
    /// Proxy angle θ_p, rad.
    pub proxy: f64,
    /// Proxy velocity θ̇_p, rad/s.
    pub proxy_velocity: f64,
    /// Sliding variable s_p of Eq. 21 after the step.
    pub sliding_proxy: f64,
    /// Sliding variable s_q of Eq. 22.
    pub sliding_joint: f64,
    /// Saturated coupling acceleration f, rad/s².
    pub coupling: f64,
    /// Last command (after output limits), also the input the LESO sees next step.
    pub command: f64,
    /// The options' data (options.rs).
    pub options: OptionsState,
}

impl NpsmcParams {
    /// `kp` K_p >= 0 (1/s²), `kd` K_d > 0 (1/s), `lambda` λ_H > 0 (1/s),
    /// `coupling_limit` γ_N > 0 (rad/s²), the LESO (its `b0` and period are the controller's)
    /// and the output limits (command units, e.g. Pa of ΔP).
    pub fn new(
        kp: f64,
        kd: f64,
        lambda: f64,
        coupling_limit: f64,
        leso: LesoParams,
        limits: OutputLimits,
    ) -> Result<Self, ParamError> {
        let (kp, kd) = (non_negative("kp", kp)?, positive("kd", kd)?);
        let lambda = positive("lambda", lambda)?;
        let stiffness = kp * leso.period() + kd;
        Ok(NpsmcParams {
            kp,
            kd,
            lambda,
            coupling_limit: positive("coupling_limit", coupling_limit)?,
            leso,
            limits,
            stiffness,
            sliding_gain: stiffness / (1.0 + lambda * leso.period()),
            inverse_stiffness: 1.0 / stiffness,
            inverse_input_gain: 1.0 / leso.input_gain(),
            period_over_stiffness: leso.period() / stiffness,
            options: ControlOptions::NONE,
        })
    }

    /// The same controller with `options` (options.rs).
    pub fn with_options(self, options: ControlOptions) -> Self {
        NpsmcParams { options, ..self }
    }

    /// The options it carries.
    pub fn options(&self) -> &ControlOptions {
        &self.options
    }

    /// The observer design.
    pub fn leso(&self) -> &LesoParams {
        &self.leso
    }

    /// The step with control options on (options.rs), kept out of line so that the paper's
    /// step (no options) is compiled without their registers and branches.
    #[inline(never)]
    fn step_with_options(&self, s: &mut NpsmcState, r: &Reference, measurement: f64) -> f64 {
        // The options' model first: it needs no estimate, so its chain runs beside the LESO's.
        let b0 = self.leso.input_gain();
        let sh = self.options.shape(r, measurement, &s.options, b0, self.leso.spring_compensation());
        let leso = self.leso.propose_limited(&s.leso, measurement, self.options.observer_input(&s.options, s.command),
                                             s.command, &self.limits);
        let (x1, x2, x3) = (leso.position, leso.velocity, leso.disturbance);
        let free_coupling = self.kp * (s.proxy - x1) - self.kd * x2;
        let free_sliding = r.velocity + self.lambda * (r.position - s.proxy);
        let f = symmetric_clamp(self.sliding_gain * free_sliding + free_coupling, self.coupling_limit);
        let proxy_velocity = (f - free_coupling) * self.inverse_stiffness;
        let proxy = s.proxy + (f - free_coupling) * self.period_over_stiffness;
        let spring = leso.spring_command(&self.leso);
        // As the plain step (bit for bit when the options pass the command through), with the
        // scheduled b0's reciprocal when there is one.
        let inverse = if sh.input_gain == b0 { self.inverse_input_gain } else { 1.0 / sh.input_gain };
        let u = (((sh.acceleration + self.lambda * (r.velocity - x2) - x3) * inverse + spring) + f * inverse)
            + sh.feedforward;
        let (command, options) = self.options.finish(&s.options, u, &sh, spring, b0, &self.limits);
        if !(u.is_finite() && proxy.is_finite() && x3.is_finite() && options.is_finite()) {
            return self.limits.neutral();
        }
        self.commit(s, r, &leso, proxy, proxy_velocity, f, command);
        s.options = options;
        s.command
    }

    /// Writes an accepted step into the state.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn commit(&self, s: &mut NpsmcState, r: &Reference, leso: &LesoStep, proxy: f64, proxy_velocity: f64, f: f64,
              command: f64) {
        self.leso.commit(&mut s.leso, leso);
        s.proxy = proxy;
        s.proxy_velocity = proxy_velocity;
        s.sliding_proxy = r.velocity - proxy_velocity + self.lambda * (r.position - proxy);
        s.sliding_joint = r.velocity - leso.velocity + self.lambda * (r.position - leso.position);
        s.coupling = f;
        s.command = command;
    }
}

/// `x` limited to `[-limit, limit]` (`limit > 0`, validated): `f64::clamp` without its check
/// that the bounds are ordered (a branch on every step); NaN stays NaN, as with `clamp`.
#[inline(always)]
fn symmetric_clamp(x: f64, limit: f64) -> f64 {
    let mut y = x;
    if y < -limit {
        y = -limit;
    }
    if y > limit {
        y = limit;
    }
    y
}

/// `x` limited to `limits` for a finite `x`: [`OutputLimits::saturate`] without its NaN test
/// (the step has checked) and `clamp`'s ordering check (validated once).
#[inline(always)]
fn finite_saturate(x: f64, limits: &OutputLimits) -> f64 {
    let mut y = x;
    if y < limits.min() {
        y = limits.min();
    }
    if y > limits.max() {
        y = limits.max();
    }
    y
}

impl Controller for NpsmcParams {
    type State = NpsmcState;

    fn initial_state(&self, measurement: f64) -> NpsmcState {
        NpsmcState { leso: LesoState::at(measurement), proxy: measurement, options: self.options.initial_state(), ..NpsmcState::default() }
    }

    #[inline]
    fn step(&self, s: &mut NpsmcState, r: &Reference, measurement: f64) -> f64 {
        if !inputs_ok(r, measurement) {
            return self.limits.neutral();
        }
        if self.options.is_active() {
            return self.step_with_options(s, r, measurement);
        }
        let leso = self.leso.propose_limited(&s.leso, measurement, s.command, s.command, &self.limits);
        let (x1, x2, x3) = (leso.position, leso.velocity, leso.disturbance);
        let free_coupling = self.kp * (s.proxy - x1) - self.kd * x2;
        let free_sliding = r.velocity + self.lambda * (r.position - s.proxy);
        let f = symmetric_clamp(self.sliding_gain * free_sliding + free_coupling, self.coupling_limit);
        let proxy_velocity = (f - free_coupling) * self.inverse_stiffness;
        let proxy = s.proxy + (f - free_coupling) * self.period_over_stiffness;
        // `(θ̈_d + λ_H (θ̇_d - x̂2) - x̂3 + f) / b0 + g_s x̂1` with f, the step's last value, added last.
        let u = ((r.acceleration + self.lambda * (r.velocity - x2) - x3) * self.inverse_input_gain
            + leso.spring_command(&self.leso)) + f * self.inverse_input_gain;
        if !(u.is_finite() && proxy.is_finite() && x3.is_finite()) {
            return self.limits.neutral();
        }
        self.commit(s, r, &leso, proxy, proxy_velocity, f, finite_saturate(u, &self.limits));
        s.command
    }

    /// The applied command is the LESO's next input (so `F̂` sees what the plant got).
    #[inline]
    fn applied(&self, s: &mut NpsmcState, command: f64) {
        if command.is_finite() {
            s.command = command;
        }
    }

    fn terms(&self, s: &NpsmcState) -> Terms {
        Terms {
            proxy: Some(s.proxy),
            disturbance: Some(s.leso.disturbance),
            velocity_estimate: Some(s.leso.velocity),
            sliding: Some(s.sliding_proxy),
            coupling: Some(s.coupling),
        }
    }

    fn limits(&self) -> &OutputLimits {
        &self.limits
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: f64 = 1e-3;
    const B0: f64 = 2.0;
    const KP: f64 = 100.0;
    const KD: f64 = 20.0;
    const LAMBDA: f64 = 5.0;
    const GAMMA: f64 = 10.0;

    fn npsmc(spring: f64) -> NpsmcParams {
        let leso = LesoParams::new(60.0, B0, T).unwrap().with_spring_compensation(spring).unwrap();
        NpsmcParams::new(KP, KD, LAMBDA, GAMMA, leso, OutputLimits::symmetric(1e6).unwrap()).unwrap()
    }

    /// Unsaturated from rest (observer at 0, reading 0), the proxy slides on `s_p = 0`:
    /// `θ̇_p = λ (θ_d - θ_p)` by backward Euler, `θ_p = (θ_p' + λ T θ_d) / (1 + λ T)`; the
    /// coupling is `f = K_p (θ_p - x̂1) + K_d (θ̇_p - x̂2)` and `u = (λ (θ̇_d - x̂2) - x̂3 + f) / b0`.
    /// The second step feeds the reading the observer predicts from the first command
    /// (`x̂ = (T²/2, T, 0) b0 u1`), so its estimates are known exactly.
    #[test]
    fn unsaturated_proxy_slides_at_rate_lambda() {
        let c = npsmc(0.0);
        let mut s = c.initial_state(0.0);
        let target = 0.01;
        let u1 = c.step(&mut s, &Reference::hold(target), 0.0);
        let p1 = LAMBDA * T * target / (1.0 + LAMBDA * T);
        let f1 = KP * p1 + KD * p1 / T;
        assert!(f1 < GAMMA);
        assert!((s.proxy - p1).abs() < 1e-15 && (s.coupling - f1).abs() < 1e-12 && (u1 - f1 / B0).abs() < 1e-12);
        assert!(s.sliding_proxy.abs() < 1e-12);
        let (x1, x2) = (0.5 * T * T * B0 * u1, T * B0 * u1);
        let u2 = c.step(&mut s, &Reference::hold(target), x1);
        let p2 = (p1 + LAMBDA * T * target) / (1.0 + LAMBDA * T);
        let f2 = KP * (p2 - x1) + KD * ((p2 - p1) / T - x2);
        assert!((s.leso.velocity - x2).abs() < 1e-15);
        assert!((s.proxy - p2).abs() < 1e-15 && (u2 - (f2 - LAMBDA * x2) / B0).abs() < 1e-11, "{u2}");
    }

    /// With the proxy on θ_d and an observer whose prediction the reading confirms
    /// (innovation 0), NPSMC is the PD law it reduces to plus feed-forward and cancellation:
    /// `u = (θ̈_d + K_p (θ_d - x̂1) - (K_d + λ) x̂2 - x̂3) / b0 + g_s x̂1`, i.e. PD gains
    /// `K_p / b0` and `(K_d + λ) / b0`. The observer starts at (p0, v0, d) with the last
    /// command `g_s p0` (the spring part, which it removes), so it predicts
    /// `x̂1 = p0 + T v0 + T² d / 2`, `x̂2 = v0 + T d`, `x̂3 = d`.
    #[test]
    fn on_the_reference_it_is_the_pd_law() {
        let g = 3.0;
        let c = npsmc(g);
        let (p0, v0, d, target, accel) = (0.2, -0.4, 1.5, 0.21, 0.7);
        let mut s = c.initial_state(p0);
        s.leso.velocity = v0;
        s.leso.disturbance = d;
        s.command = g * p0;
        s.proxy = target;
        let (x1, x2) = (p0 + T * v0 + 0.5 * T * T * d, v0 + T * d);
        let u = c.step(&mut s, &Reference { position: target, velocity: 0.0, acceleration: accel }, x1);
        let pd = (accel + KP * (target - x1) - (KD + LAMBDA) * x2 - d) / B0 + g * x1;
        assert!((u - pd).abs() < 1e-12, "{u} vs {pd}");
        assert!((s.proxy - target).abs() < 1e-15 && s.proxy_velocity.abs() < 1e-12);
        assert!((s.sliding_joint - (-x2 + LAMBDA * (target - x1))).abs() < 1e-12);
    }

    /// A large jump saturates the coupling at exactly ±γ_N; the massless proxy then moves
    /// as the coupling lets it, `K_p θ_p + K_d θ̇_p = γ_N` with `θ_p = T θ̇_p`:
    /// `θ̇_p = γ_N / (K_p T + K_d)`; the command is `γ_N / b0`.
    #[test]
    fn saturated_coupling_is_the_limit() {
        let c = npsmc(0.0);
        for sign in [1.0, -1.0] {
            let mut s = c.initial_state(0.0);
            let u = c.step(&mut s, &Reference::hold(0.5 * sign), 0.0);
            let v = sign * GAMMA / (KP * T + KD);
            assert_eq!(s.coupling, sign * GAMMA);
            assert!((s.proxy_velocity - v).abs() < 1e-12 && (s.proxy - T * v).abs() < 1e-15);
            assert!((u - sign * GAMMA / B0).abs() < 1e-12);
            assert!(sign * s.sliding_proxy > 0.0);
        }
    }

    /// With control options on (b0 scheduled: the step with options) the proxy moves as in
    /// the plain step, the options changing only the command. From rest with the proxy 0.02 rad
    /// towards a jump of 0.5 rad the coupling saturates at ±γ_N, and the massless proxy,
    /// `K_p (θ_p - x̂1) + K_d (θ̇_p - x̂2) = γ_N` with `θ_p = θ_p' + T θ̇_p` and `x̂ = 0`, moves at
    /// `θ̇_p = (γ_N - K_p θ_p') / (K_p T + K_d)`.
    #[test]
    fn with_options_the_saturated_proxy_is_the_same() {
        use crate::actuation::joint::{AntagonisticJointParams, JointLoad};
        use crate::actuation::muscle::MuscleParams;
        use crate::control::feedforward::PairModel;
        let load = JointLoad::new(0.05, 2.0, 0.3, 0.3, 0.05).unwrap();
        let joint = AntagonisticJointParams::new(MuscleParams::festo_mas20(0.3).unwrap(), 0.03, 0.125, 3e5, 6e5, load).unwrap();
        let options = ControlOptions::new(Some(PairModel::new(joint, 0.01).unwrap()), false, true, None, 0.03, T).unwrap();
        let c = npsmc(0.0).with_options(options);
        for sign in [1.0, -1.0] {
            let mut s = c.initial_state(0.0);
            s.proxy = 0.02 * sign;
            c.step(&mut s, &Reference::hold(0.5 * sign), 0.0);
            let v = sign * (GAMMA - KP * 0.02) / (KP * T + KD);
            assert_eq!(s.coupling, sign * GAMMA);
            assert!((s.proxy_velocity - v).abs() < 1e-12 && (s.proxy - (0.02 * sign + T * v)).abs() < 1e-15, "{} {}", s.proxy_velocity, s.proxy);
        }
    }

    /// Switched on at 0.3 rad, observer and proxy start there: holding 0.3 commands nothing.
    #[test]
    fn starts_at_the_measurement() {
        let c = npsmc(0.0);
        let mut s = c.initial_state(0.3);
        assert_eq!((s.proxy, s.leso.position), (0.3, 0.3));
        assert_eq!(c.step(&mut s, &Reference::hold(0.3), 0.3), 0.0);
    }

    /// An overflowing command with finite estimates and proxy (b0 = 1e-320, so `f / b0` is
    /// infinite) is rejected, state untouched. Kills weakening the finiteness check.
    #[test]
    fn overflowing_command_is_rejected() {
        let leso = LesoParams::new(60.0, 1e-320, T).unwrap();
        let c = NpsmcParams::new(KP, KD, LAMBDA, GAMMA, leso, OutputLimits::symmetric(1.0).unwrap()).unwrap();
        let mut s = c.initial_state(0.0);
        assert_eq!(c.step(&mut s, &Reference::hold(0.5), 0.0), 0.0);
        assert_eq!(s, c.initial_state(0.0));
    }

    /// ±1e300 references, a reading of 1e300 (finite estimates of ~1e302 that the observer
    /// would need ~10⁴ steps to forget) and 1e308 give the neutral command, state untouched.
    #[test]
    fn absurd_samples_leave_no_trace() {
        let c = npsmc(0.0);
        let mut s = c.initial_state(0.0);
        c.step(&mut s, &Reference::hold(0.3), 0.01);
        let before = s;
        for (r, y) in [(1e300, 0.0), (-1e300, 0.0), (0.3, 1e300), (0.3, 1e308)] {
            assert_eq!(c.step(&mut s, &Reference::hold(r), y), 0.0);
            assert_eq!(s, before);
        }
    }

    /// The paper's law written out by hand, as the two tests below check the step against
    /// it: Eqs. 13-16 as the ZOH current observer with gains from `z = exp(-ω_o T)`, its
    /// input the command sent two periods before (the 2 ms delay at T = 1 ms) through the
    /// first-order `lag`, less the spring part `g x̂1`; Eqs. 21-29 with the backward-Euler
    /// proxy, dividing by `K_p T + K_d` and by b0 as printed, the command within ±40.
    struct WrittenOutLaw {
        spring: f64,
        /// Observer gains `l1, l2, l3`.
        l: [f64; 3],
        /// The lag's factor `1 - exp(-T / lag)`.
        a: f64,
        /// Estimates `x̂1, x̂2, x̂3`.
        x: [f64; 3],
        /// The two periods of delay, a ring indexed by the step count.
        line: [f64; 2],
        /// The lagged input.
        m: f64,
        proxy: f64,
        /// The command the plant got last.
        last: f64,
        k: usize,
    }

    impl WrittenOutLaw {
        fn new(w: f64, lag: f64, spring: f64) -> Self {
            let z = (-w * T).exp();
            let l = [1.0 - z * z * z, 1.5 / T * (1.0 - z) * (1.0 - z) * (1.0 + z), (1.0 - z).powi(3) / (T * T)];
            Self { spring, l, a: 1.0 - (-T / lag).exp(), x: [0.0; 3], line: [0.0; 2], m: 0.0, proxy: 0.0, last: 0.0, k: 0 }
        }

        /// One step on the reading `y`: the command and the coupling force f (after its
        /// ±γ_N limit). The command the plant got is the command unless [`Self::sent`] says.
        fn step(&mut self, r: &Reference, y: f64) -> (f64, f64) {
            let (l, x) = (self.l, self.x);
            // Observer: the delayed, lagged input without the spring part, then predict-correct.
            let delayed = self.line[self.k % 2];
            self.line[self.k % 2] = self.last - self.spring * x[0];
            self.m += (delayed - self.m) * self.a;
            let m = self.m;
            let p = [x[0] + T * x[1] + 0.5 * T * T * (x[2] + B0 * m), x[1] + T * (x[2] + B0 * m), x[2]];
            let e = y - p[0];
            let x = [p[0] + l[0] * e, p[1] + l[1] * e, p[2] + l[2] * e];
            self.x = x;
            // Proxy and coupling.
            let free_coupling = KP * (self.proxy - x[0]) - KD * x[1];
            let stiffness = KP * T + KD;
            let free = r.velocity + LAMBDA * (r.position - self.proxy);
            let f = (stiffness / (1.0 + LAMBDA * T) * free + free_coupling).clamp(-GAMMA, GAMMA);
            self.proxy += T * (f - free_coupling) / stiffness;
            let u = ((r.acceleration + LAMBDA * (r.velocity - x[1]) - x[2] + f) / B0 + self.spring * x[0]).clamp(-40.0, 40.0);
            self.last = u;
            self.k += 1;
            (u, f)
        }

        /// The plant got `command` instead (a supervisor's).
        fn sent(&mut self, command: f64) {
            self.last = command;
        }
    }

    /// The step against [`WrittenOutLaw`] over 3000 steps of a double integrator with a
    /// disturbance, through saturated and unsaturated episodes, with an input model (lag +
    /// 2-period delay) and spring compensation: every command within 1e-12 relative (the
    /// step may order its operations differently: round-off only).
    #[test]
    fn matches_the_written_out_law_over_a_long_run() {
        let (w, lag, delay, g) = (60.0, 0.004, 0.002, 0.5);
        let leso = LesoParams::new(w, B0, T).unwrap().with_input_model(lag, delay).unwrap().with_spring_compensation(g).unwrap();
        let c = NpsmcParams::new(KP, KD, LAMBDA, GAMMA, leso, OutputLimits::symmetric(40.0).unwrap()).unwrap();
        let mut s = c.initial_state(0.0);
        let mut law = WrittenOutLaw::new(w, lag, g);
        let (mut angle, mut speed) = (0.0f64, 0.0f64);
        let mut saturated = 0;
        for k in 0..3000 {
            let target = if (k / 500) % 2 == 0 { 0.4 } else { -0.1 } + 0.05 * (k as f64 * 0.01).sin();
            let r = Reference::hold(target);
            let got = c.step(&mut s, &r, angle);
            let (u, f) = law.step(&r, angle);
            saturated += (f.abs() == GAMMA) as usize;
            assert!((got - u).abs() <= 1e-12 * u.abs().max(1.0), "step {k}: {got} vs {u}");
            law.sent(got);
            // The joint: a double integrator under B0 u less a spring and a load.
            let acc = B0 * (got - g * angle) - 3.0 - 0.5 * speed;
            angle += T * speed + 0.5 * T * T * acc;
            speed += T * acc;
        }
        assert!(saturated > 10 && saturated < 2900, "both regimes visited ({saturated} saturated)");
    }

    proptest::proptest! {
        /// Random sequences (references that jump and move, readings anywhere in ±1 rad, and
        /// now and then an applied command other than the one computed, as a supervisor's)
        /// against [`WrittenOutLaw`] (as in the long run above, with the plain divisions by
        /// `K_p T + K_d` and b0 of the print): every command within 1e-12 relative. The step
        /// multiplies by reciprocals computed once, so the two differ by round-off only; a
        /// wrong term, sign or gain shows up at 1e-3 or more.
        #[test]
        fn random_sequences_match_the_written_out_law(
            steps in proptest::collection::vec(
                (-1.0f64..1.0, -2.0f64..2.0, -20.0f64..20.0, -1.0f64..1.0, proptest::option::weighted(0.1, -40.0f64..40.0)),
                1..400),
            spring in proptest::prop_oneof![proptest::strategy::Just(0.0), 0.0f64..2.0],
        ) {
            let (w, lag, delay) = (60.0, 0.004, 0.002);
            let leso = LesoParams::new(w, B0, T).unwrap().with_input_model(lag, delay).unwrap()
                .with_spring_compensation(spring).unwrap();
            let c = NpsmcParams::new(KP, KD, LAMBDA, GAMMA, leso, OutputLimits::symmetric(40.0).unwrap()).unwrap();
            let mut s = c.initial_state(0.0);
            let mut law = WrittenOutLaw::new(w, lag, spring);
            for (k, (position, velocity, acceleration, y, applied)) in steps.into_iter().enumerate() {
                let r = Reference { position, velocity, acceleration };
                let got = c.step(&mut s, &r, y);
                let (u, _) = law.step(&r, y);
                proptest::prop_assert!((got - u).abs() <= 1e-12 * u.abs().max(1.0), "step {}: {} vs {}", k, got, u);
                proptest::prop_assert!((s.proxy - law.proxy).abs() <= 1e-12 * law.proxy.abs().max(1.0));
                law.sent(got);
                if let Some(v) = applied {
                    c.applied(&mut s, v);
                    law.sent(v);
                }
            }
        }
    }
}
