//! Linear extended state observer, LESO (paper Eqs. 13-16).
//!
//! Each joint is modelled as `θ'' = f + b0 u` with the lumped disturbance `f` as a third
//! state. In discrete time the observer is the zero-order-hold *current* observer of
//! Miklosovic, Radke and Gao (ACC 2006): predict with the exact ZOH model, then correct with
//! the current measurement, `x̂[k] = x̄[k] + L (y[k] - x̄1[k])`. The gains place all three
//! poles of `Φ - L H Φ` at `z = exp(-ω_o T)`, the discrete image of the bandwidth
//! parameterisation `β = (3ω_o, 3ω_o², ω_o³)` of the continuous Eq. 14.
//!
//! ```
//! use pneumarm_core::observer::{LesoParams, LesoState};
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

use crate::error::{positive, ParamError};
use libm::exp;

/// Observer design: bandwidth ω_o, the input gain guess b0 and the sampling period T.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LesoParams {
    bandwidth: f64,
    input_gain: f64,
    period: f64,
    gains: [f64; 3],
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
}

impl LesoState {
    /// An observer at rest at `position`.
    pub fn at(position: f64) -> Self {
        LesoState { position, velocity: 0.0, disturbance: 0.0 }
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
        Ok(LesoParams { bandwidth: w, input_gain: b0, period: t, gains })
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
        let t = self.period;
        let bu = self.input_gain * previous_input;
        let half_t2 = 0.5 * t * t;
        let x1 = state.position + t * state.velocity + half_t2 * (state.disturbance + bu);
        let x2 = state.velocity + t * (state.disturbance + bu);
        let x3 = state.disturbance;
        let innovation = measurement - x1;
        state.position = x1 + self.gains[0] * innovation;
        state.velocity = x2 + self.gains[1] * innovation;
        state.disturbance = x3 + self.gains[2] * innovation;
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
}
