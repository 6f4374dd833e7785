//! Kikuuwe's proxy-based sliding mode control (IEEE T-RO 26(4), 2010), discrete closed form.
//!
//! A massless proxy `q` slides toward the desired `p_d` on `σ = (p_d - q) + H (ṗ_d - q̇)`
//! with force `F sgn(σ)`, and a PID-type coupling `f = K (q - p) + B (q̇ - ṗ) + L ∫(q - p)`
//! pulls the joint `p` toward it. Backward Euler in both makes the update implicit in one
//! unknown with a single saturation:
//!
//! `f = sat_F( T α / (H + T) · σ* )`, `α = K + B/T + L T`,
//!
//! where `σ*` is the sliding variable the proxy would have if the coupling force were zero.
//! While `|f| < F` the proxy stays on `σ = 0`; started on the reference, it then *is* the
//! reference and `f` equals a PID with gains `(K, L, B)` on the error: the controller is PID
//! until saturation, and recovers from large errors slowly and without overshoot after it.
//!
//! ```
//! use pneumarm_core::control::controller::{Controller, OutputLimits, Reference};
//! use pneumarm_core::control::psmc::PsmcParams;
//! let c = PsmcParams::new(50.0, 10.0, 2.0, 0.1, 1.0, 1e-3, OutputLimits::symmetric(1.0).unwrap()).unwrap();
//! let mut s = c.initial_state(0.0);
//! let u = c.step(&mut s, &Reference::hold(1.0), 0.0);
//! assert_eq!(u, 1.0); // large error: the coupling saturates at F
//! assert!(s.proxy < 1.0); // and the proxy lags the reference
//! ```

use crate::control::controller::{inputs_ok, Controller, OutputLimits, Reference, Terms};
use crate::error::{non_negative, positive, ParamError};

/// PSMC parameters: coupling gains, sliding time constant H, force limit F, period T.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PsmcParams {
    kp: f64,
    ki: f64,
    kd: f64,
    sliding_time_constant: f64,
    force_limit: f64,
    period: f64,
    limits: OutputLimits,
    /// `α = K + B/T + L T`: coupling force per unit deflection under backward Euler.
    alpha: f64,
}

/// PSMC data.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PsmcState {
    /// Proxy position q, rad.
    pub proxy: f64,
    /// Coupling deflection `q - p` of the last step, rad.
    pub deflection: f64,
    /// `∫(q - p) dt`, rad s.
    pub integral: f64,
    /// Sliding variable σ after the step.
    pub sliding: f64,
    /// Coupling force f before output limits.
    pub coupling: f64,
    /// Last command (after [`Controller::applied`]: the applied one).
    pub command: f64,
    /// What the last step added to the integral, taken back by [`Controller::applied`] when
    /// the actuator got less than the wish in the deflection's direction.
    pub integrated: f64,
}

impl PsmcParams {
    /// `kp` K and `kd` B > 0, `ki` L >= 0 (command units per rad, per rad/s, per rad s);
    /// `sliding_time_constant` H (s), `force_limit` F and `period` T (s) > 0.
    pub fn new(
        kp: f64,
        ki: f64,
        kd: f64,
        sliding_time_constant: f64,
        force_limit: f64,
        period: f64,
        limits: OutputLimits,
    ) -> Result<Self, ParamError> {
        let (kp, ki, kd) = (positive("kp", kp)?, non_negative("ki", ki)?, positive("kd", kd)?);
        let period = positive("period", period)?;
        Ok(PsmcParams {
            kp,
            ki,
            kd,
            sliding_time_constant: positive("sliding_time_constant", sliding_time_constant)?,
            force_limit: positive("force_limit", force_limit)?,
            period,
            limits,
            alpha: kp + kd / period + ki * period,
        })
    }
}

impl Controller for PsmcParams {
    type State = PsmcState;

    fn initial_state(&self, measurement: f64) -> PsmcState {
        PsmcState { proxy: measurement, ..PsmcState::default() }
    }

    #[inline]
    fn step(&self, s: &mut PsmcState, reference: &Reference, measurement: f64) -> f64 {
        if !inputs_ok(reference, measurement) {
            return self.limits.neutral();
        }
        let (t, h) = (self.period, self.sliding_time_constant);
        let memory = self.kd * s.deflection / t - self.ki * s.integral;
        let free_proxy = measurement + memory / self.alpha;
        let sigma_free = reference.position + h * reference.velocity + h * s.proxy / t
            - (1.0 + h / t) * free_proxy;
        let f = (t * self.alpha / (h + t) * sigma_free).clamp(-self.force_limit, self.force_limit);
        let deflection = (f + memory) / self.alpha;
        let proxy = measurement + deflection;
        let integral = s.integral + t * deflection;
        // Finite only if the deflection, and so the proxy, is.
        if !integral.is_finite() {
            return self.limits.neutral();
        }
        s.sliding = reference.position - proxy + h * (reference.velocity - (proxy - s.proxy) / t);
        s.proxy = proxy;
        s.deflection = deflection;
        s.integrated = integral - s.integral;
        s.integral = integral;
        s.coupling = f;
        s.command = self.limits.saturate(f);
        s.command
    }

    /// Conditional integration on the applied command: a command a supervisor cut short
    /// (below the wish with the proxy ahead of the joint, above it with the proxy behind) takes
    /// back the last step's `T (q - p)` from `∫(q - p)`. The coupling's own saturation at F
    /// needs no such rule: with `f` at F the proxy slides so that the integral stays within
    /// `F / L` (Kikuuwe).
    #[inline]
    fn applied(&self, s: &mut PsmcState, command: f64) {
        if !command.is_finite() {
            return;
        }
        let d = s.deflection;
        if (command < s.command && d > 0.0) || (command > s.command && d < 0.0) {
            s.integral -= s.integrated;
            s.integrated = 0.0;
        }
        s.command = command;
    }

    fn terms(&self, s: &PsmcState) -> Terms {
        Terms {
            proxy: Some(s.proxy),
            sliding: Some(s.sliding),
            coupling: Some(s.coupling),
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

    const T: f64 = 1e-3;

    fn psmc(kp: f64, ki: f64, kd: f64, h: f64, force: f64) -> PsmcParams {
        PsmcParams::new(kp, ki, kd, h, force, T, OutputLimits::symmetric(1e6).unwrap()).unwrap()
    }

    /// Unsaturated, the proxy stays on `σ = (p_d - q) - H q̇ = 0` (hold reference), backward
    /// Euler: `q_k = (H q_{k-1} + T p_d) / (H + T)`, and the command is the PID coupling on
    /// the deflection `a = q - p`: `f_k = K a_k + B (a_k - a_{k-1}) / T + L T Σ a`. Two steps
    /// written out, the joint moving in the second. Kills mutants of α, σ*, the memory term
    /// and the integral.
    #[test]
    fn unsaturated_proxy_slides_and_coupling_is_pid() {
        let (k, l, b, h) = (50.0, 10.0, 2.0, 0.1);
        let c = psmc(k, l, b, h, 1e6);
        let mut s = c.initial_state(0.0);
        let pd = 0.01;
        let u1 = c.step(&mut s, &Reference::hold(pd), 0.0);
        let q1 = T * pd / (h + T);
        let a1 = q1;
        let f1 = k * a1 + b * a1 / T + l * T * a1;
        assert!((s.proxy - q1).abs() < 1e-16 && (u1 - f1).abs() < 1e-12 * f1, "{} {u1} vs {q1} {f1}", s.proxy);
        assert!(s.sliding.abs() < 1e-15);
        let y = 1e-5;
        let u2 = c.step(&mut s, &Reference::hold(pd), y);
        let q2 = (h * q1 + T * pd) / (h + T);
        let a2 = q2 - y;
        let f2 = k * a2 + b * (a2 - a1) / T + l * T * (a1 + a2);
        assert!((s.proxy - q2).abs() < 1e-16 && (u2 - f2).abs() < 1e-12 * f2.abs(), "{} {u2} vs {q2} {f2}", s.proxy);
        assert_eq!(c.terms(&s).coupling, Some(u2));
    }

    /// Switched on at 0.3 rad, the proxy starts there, so holding 0.3 commands nothing (a
    /// proxy at 0 would pull the joint towards 0); the logged terms are the state's.
    #[test]
    fn starts_at_the_measurement() {
        let c = psmc(50.0, 10.0, 2.0, 0.1, 1e6);
        let mut s = c.initial_state(0.3);
        assert_eq!(s.proxy, 0.3);
        assert!(c.step(&mut s, &Reference::hold(0.3), 0.3).abs() < 1e-9);
        let t = c.terms(&s);
        assert_eq!((t.proxy, t.sliding, t.coupling), (Some(s.proxy), Some(s.sliding), Some(s.coupling)));
    }

    /// Saturated, the coupling is exactly F and the massless proxy moves as the coupling's
    /// impedance lets it: the joint held at 0 and L = 0, `K a_k + B (a_k - a_{k-1}) / T = F`,
    /// so `a_k = (F / K) (1 - r^k)`, `r = B / (T α)`, `α = K + B/T`.
    #[test]
    fn saturated_coupling_is_the_limit_and_the_proxy_follows_the_coupling() {
        let (k, b, force) = (50.0, 2.0, 10.0);
        let c = psmc(k, 0.0, b, 0.1, force);
        let mut s = c.initial_state(0.0);
        let r = b / (T * (k + b / T));
        for n in 1..=200 {
            assert_eq!(c.step(&mut s, &Reference::hold(1.0), 0.0), force);
            let a = force / k * (1.0 - libm::pow(r, n as f64));
            assert!((s.proxy - a).abs() < 1e-12, "step {n}: {} vs {a}", s.proxy);
            assert!(s.sliding > 0.0);
        }
        // Mirrored target: -F.
        let mut s = c.initial_state(0.0);
        assert_eq!(c.step(&mut s, &Reference::hold(-1.0), 0.0), -force);
    }

    /// ±1e300 references, a 1e308 reading and an integral past f64 (T = 1e303 and a 1e6 rad
    /// step: deflection ≈ 1e6, `T · 1e6 = 1e309`) give the neutral command and leave the
    /// state untouched. Kills dropping the finiteness check.
    #[test]
    fn absurd_samples_leave_no_trace() {
        let c = psmc(50.0, 10.0, 2.0, 0.1, 1.0);
        let mut s = c.initial_state(0.0);
        c.step(&mut s, &Reference::hold(0.3), 0.01);
        let before = s;
        for (r, y) in [(1e300, 0.0), (-1e300, 0.0), (0.3, 1e308)] {
            assert_eq!(c.step(&mut s, &Reference::hold(r), y), 0.0);
            assert_eq!(s, before);
        }
        let huge = PsmcParams::new(1.0, 0.0, 1.0, 0.1, 1e10, 1e303, OutputLimits::symmetric(1.0).unwrap()).unwrap();
        let mut s = huge.initial_state(0.0);
        assert_eq!(huge.step(&mut s, &Reference::hold(1e6), 0.0), 0.0);
        assert_eq!(s, huge.initial_state(0.0));
    }

    /// Conditional integration on the applied command. A step of e = ±0.01 rad from rest, f
    /// unsaturated: the proxy moves towards the reference, so the deflection `q - p` has e's
    /// sign and `∫ = T (q - p)` after one step. A supervisor letting more than the wish through
    /// keeps it; less (0, the wish cut short in the deflection's direction) takes it back.
    #[test]
    fn a_command_cut_short_takes_the_increment_back() {
        let c = psmc(50.0, 10.0, 2.0, 0.1, 1e3);
        for e in [0.01, -0.01] {
            let mut s = c.initial_state(0.0);
            let u = c.step(&mut s, &Reference::hold(e), 0.0);
            let d = s.deflection;
            assert!(d * e > 0.0 && s.integral == T * d, "{s:?}");
            c.applied(&mut s, u + e);
            assert_eq!(s.integral, T * d);
            c.applied(&mut s, 0.0);
            assert_eq!(s.integral, 0.0);
            assert_eq!(s.command, 0.0);
        }
    }
}
