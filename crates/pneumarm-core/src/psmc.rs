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
//! use pneumarm_core::controller::{Controller, OutputLimits, Reference};
//! use pneumarm_core::psmc::PsmcParams;
//! let c = PsmcParams::new(50.0, 10.0, 2.0, 0.1, 1.0, 1e-3, OutputLimits::symmetric(1.0).unwrap()).unwrap();
//! let mut s = c.initial_state(0.0);
//! let u = c.step(&mut s, &Reference::hold(1.0), 0.0);
//! assert_eq!(u, 1.0); // large error: the coupling saturates at F
//! assert!(s.proxy < 1.0); // and the proxy lags the reference
//! ```

use crate::controller::{inputs_ok, Controller, OutputLimits, Reference, Terms};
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
    /// Last command.
    pub command: f64,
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
        if !(proxy.is_finite() && f.is_finite()) {
            return self.limits.neutral();
        }
        s.sliding = reference.position - proxy + h * (reference.velocity - (proxy - s.proxy) / t);
        s.proxy = proxy;
        s.deflection = deflection;
        s.integral += t * deflection;
        s.coupling = f;
        s.command = self.limits.saturate(f);
        s.command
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
