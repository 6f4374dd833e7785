//! Valve compensation: preview by the transport delay and a lead that inverts the lag.
//!
//! Beyond the paper. The proportional regulator ([`crate::actuation::valve`]) delays a command
//! by `T_d` and then follows it with a first-order lag `τ`. Two remedies, both from the
//! model's valve values:
//! - **Preview.** The loop has the whole reference, so the controller can be given the
//!   reference `n = round(T_d / T)` samples ahead ([`ValveCompensation::preview_samples`]):
//!   what it commands now acts when the reference gets there. The loop (the simulator's
//!   `ArmLoop`) does the shift, clamped at the reference's last sample; the errors are still
//!   measured against the reference of the present sample.
//! - **Lag inversion.** The command passes through the lead `(1 + τ s) / (1 + τ_f s)`, whose
//!   pole `τ_f = τ / ratio` is the documented roll-off: the valve then acts as `1 / (1 + τ_f s)`,
//!   `ratio` times faster, while the lead's gain at high frequency stays `ratio` (measurement
//!   noise and chattering are amplified by at most that). Discretised as
//!   `u_c = ratio u + (1 - ratio) x`, `x[k] = x[k-1] + a (u[k] - x[k-1])`, `a = 1 - e^{-T/τ_f}`
//!   (the low-pass `x` exact for a held input), so that a constant command passes unchanged.
//!   The output is still saturated by the controller.
//!
//! ```
//! use pneumarm_core::control::valve_compensation::ValveCompensation;
//! let v = ValveCompensation::new(0.03, 0.005, 3.0, 1e-3).unwrap();
//! assert_eq!(v.preview_samples(), 5);
//! let mut x = 0.0;
//! assert_eq!(v.lead(&mut x, 0.0), 0.0);
//! assert!(v.lead(&mut x, 1.0) > 2.5); // a step is first amplified by about `ratio`
//! ```

use crate::actuation::valve::{MAX_DELAY_SAMPLES, TIME_BOUND};
use crate::error::{check, positive, ParamError};
use libm::{exp, round};

/// Largest lead ratio `τ / τ_f`.
pub const MAX_LEAD_RATIO: f64 = 20.0;

/// Preview and lag inversion for one valve type, at one controller period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValveCompensation {
    preview: usize,
    ratio: f64,
    factor: f64,
}

impl ValveCompensation {
    /// The model valve's `time_constant` τ (s, in `(0, TIME_BOUND]`) and `transport_delay`
    /// (s, in `[0, (MAX_DELAY_SAMPLES - 0.5) T)`), the lead's `ratio` τ / τ_f (in
    /// `[1, MAX_LEAD_RATIO]`; 1 = no lag inversion) and the controller `period` T (s, > 0).
    pub fn new(time_constant: f64, transport_delay: f64, ratio: f64, period: f64) -> Result<Self, ParamError> {
        let t = positive("period", period)?;
        let tau = check("time_constant", time_constant, 0.0, TIME_BOUND, true, false)?;
        let delay = check("transport_delay", transport_delay, 0.0, (MAX_DELAY_SAMPLES as f64 - 0.5) * t, false, true)?;
        let ratio = check("lead_ratio", ratio, 1.0, MAX_LEAD_RATIO, false, false)?;
        Ok(ValveCompensation { preview: round(delay / t) as usize, ratio, factor: 1.0 - exp(-t * ratio / tau) })
    }

    /// How many samples ahead the controller sees the reference.
    pub fn preview_samples(&self) -> usize {
        self.preview
    }

    /// The lead ratio τ / τ_f.
    pub fn ratio(&self) -> f64 {
        self.ratio
    }

    /// One lead step: the compensated command for `u`, updating its low-pass `state`.
    #[inline]
    pub fn lead(&self, state: &mut f64, u: f64) -> f64 {
        *state += (u - *state) * self.factor;
        self.ratio * u + (1.0 - self.ratio) * *state
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actuation::valve::{DiscreteValve, ValveParams, ValveState};

    /// The intended pressure steps by A = 0.5 bar above P0 = 3 bar at t0. Through the valve
    /// (τ = 30 ms, T_d = 5 ms) the uncompensated command lags it by the delay and the lag: the
    /// integrated error is `A (T_d + τ)` = 0.5 bar × 35 ms. Previewed by T_d and lead-filtered
    /// (ratio 3, τ_f = 10 ms), the valve acts as `1 / (1 + τ_f s)` on time: `A τ_f` = 0.5 bar ×
    /// 10 ms, 3.5 times less. The lead's peak, `ratio A` = 1.5 bar above P0, is within the
    /// valve's 6 bar, so nothing saturates. (Both up to the sampling's half period.)
    #[test]
    fn lead_and_preview_track_the_intended_pressure_better_by_hand_checked_amounts() {
        let (tau, delay, t, ratio, a, p0) = (0.03, 0.005, 1e-3, 3.0, 0.5e5, 3e5);
        let p = ValveParams::new(6e5, 10.0, tau, delay).unwrap();
        let valve = DiscreteValve::new(p, t, 10).unwrap();
        let comp = ValveCompensation::new(tau, delay, ratio, t).unwrap();
        let n = comp.preview_samples();
        let (k0, steps) = (100usize, 600usize);
        let intended = |k: usize| if k >= k0 { p0 + a } else { p0 };
        let run = |compensate: bool| {
            let mut s = ValveState::at_pressure(p0);
            let mut x = p0;
            let mut iae = 0.0;
            let mut peak: f64 = 0.0;
            for k in 0..steps {
                let cmd = if compensate { comp.lead(&mut x, intended(k + n)) } else { intended(k) };
                peak = peak.max(cmd);
                valve.latch(&mut s, p.voltage_for(cmd));
                for _ in 0..10 {
                    valve.advance(&mut s);
                    iae += (s.pressure - intended(k)).abs() * t / 10.0;
                }
            }
            (iae, peak)
        };
        let (plain, _) = run(false);
        let (compensated, peak) = run(true);
        assert!((plain / (a * (delay + tau)) - 1.0).abs() < 0.03, "plain {plain}");
        assert!((compensated / (a * tau / ratio) - 1.0).abs() < 0.1, "compensated {compensated}");
        assert!(plain / compensated > 3.0);
        assert!(peak < p0 + ratio * a + 1.0 && peak > p0 + 0.9 * ratio * a, "{peak}");
    }

    #[test]
    fn constant_commands_pass_and_bad_settings_are_named() {
        let v = ValveCompensation::new(0.03, 0.0, 4.0, 1e-3).unwrap();
        let mut x = 2.0;
        for _ in 0..3 {
            assert_eq!(v.lead(&mut x, 2.0), 2.0);
        }
        assert_eq!(ValveCompensation::new(0.03, 0.0, 0.5, 1e-3).unwrap_err().name, "lead_ratio");
        assert_eq!(ValveCompensation::new(0.03, 0.1, 2.0, 1e-3).unwrap_err().name, "transport_delay");
        assert_eq!(ValveCompensation::new(0.0, 0.0, 2.0, 1e-3).unwrap_err().name, "time_constant");
        let none = ValveCompensation::new(0.03, 0.0, 1.0, 1e-3).unwrap();
        let mut x = 0.0;
        assert_eq!(none.lead(&mut x, 1.0), 1.0);
    }

    /// The lead ratio comes back as given.
    #[test]
    fn the_ratio_is_kept() {
        assert_eq!(ValveCompensation::new(0.03, 0.005, 3.0, 1e-3).unwrap().ratio(), 3.0);
    }
}
