//! Joint-space reference generators with analytic derivatives.
//!
//! ```
//! use pneumarm_core::trajectory::Quintic;
//! let q = Quintic::new(0.0, 1.0, 2.0).unwrap();
//! let mid = q.sample(1.0);
//! assert!((mid.position - 0.5).abs() < 1e-12);
//! assert_eq!(q.sample(2.0).velocity, 0.0); // rest-to-rest
//! ```

use crate::controller::Reference;
use crate::error::{finite, positive, ParamError};

/// Rest-to-rest quintic move from `start` to `end` in `duration` seconds: zero velocity and
/// acceleration at both ends, held outside `[0, duration]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quintic {
    start: f64,
    end: f64,
    duration: f64,
}

impl Quintic {
    /// `start`, `end` finite (rad), `duration` (s) > 0.
    pub fn new(start: f64, end: f64, duration: f64) -> Result<Self, ParamError> {
        Ok(Quintic {
            start: finite("start", start)?,
            end: finite("end", end)?,
            duration: positive("duration", duration)?,
        })
    }

    /// Position, velocity and acceleration at time `t` (s).
    pub fn sample(&self, t: f64) -> Reference {
        let d = self.end - self.start;
        let tau = (t / self.duration).clamp(0.0, 1.0);
        let (t2, t3) = (tau * tau, tau * tau * tau);
        let s = t3 * (10.0 - 15.0 * tau + 6.0 * t2);
        let ds = 30.0 * t2 * (1.0 - tau) * (1.0 - tau) / self.duration;
        let dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (self.duration * self.duration);
        Reference { position: self.start + d * s, velocity: d * ds, acceleration: d * dds }
    }
}
