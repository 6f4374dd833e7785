//! Incremental encoder: quantisation to whole counts plus white measurement noise.
//!
//! ```
//! use pneumarm_core::actuation::encoder::EncoderParams;
//! use rand_core::SeedableRng;
//! let e = EncoderParams::new(10_000, 0.0).unwrap();
//! let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
//! let step = e.resolution();
//! assert_eq!(e.read(3.4 * step, &mut rng), 3.0 * step);
//! ```

use crate::error::{check, ParamError};
use core::f64::consts::TAU;
use libm::round;
use rand_distr::{Distribution, StandardNormal};

/// The random source the simulated sensors use (seedable, no_std, fast).
pub type SensorRng = rand_xoshiro::Xoshiro256PlusPlus;

/// An analog channel's reading of `value`: white Gaussian noise of standard deviation
/// `noise_std` (0: none), then the converter's step `resolution` (0: continuous), then clamped
/// to `[lo, hi]`; noise comes before quantisation, as in a converter sampling a noisy signal.
/// The pressure gauge and the current sensor read this way.
#[inline]
pub fn analog_reading(value: f64, noise_std: f64, resolution: f64, lo: f64, hi: f64, rng: &mut SensorRng) -> f64 {
    let noisy = if noise_std > 0.0 {
        let n: f64 = StandardNormal.sample(rng);
        value + noise_std * n
    } else {
        value
    };
    let q = if resolution > 0.0 { round(noisy / resolution) * resolution } else { noisy };
    q.clamp(lo, hi)
}

/// Most counts per revolution an encoder may have, 2³¹.
pub const COUNTS_BOUND: f64 = 2_147_483_648.0;

/// Encoder resolution and noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncoderParams {
    resolution: f64,
    noise_std: f64,
}

impl EncoderParams {
    /// `counts_per_revolution` in `[1, 2³¹]` (the widest counters built); `noise_std` (rad, in
    /// `[0, 1]`; noise beyond a radian is no encoder) of Gaussian noise after quantising.
    pub fn new(counts_per_revolution: u32, noise_std: f64) -> Result<Self, ParamError> {
        check("counts_per_revolution", counts_per_revolution as f64, 1.0, COUNTS_BOUND, false, false)?;
        Ok(EncoderParams {
            resolution: TAU / counts_per_revolution as f64,
            noise_std: check("noise_std", noise_std, 0.0, 1.0, false, false)?,
        })
    }

    /// One count, rad.
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// Noise standard deviation, rad.
    pub fn noise_std(&self) -> f64 {
        self.noise_std
    }

    /// What the controller reads for a true `angle`.
    #[inline]
    pub fn read(&self, angle: f64, rng: &mut SensorRng) -> f64 {
        let counts = round(angle / self.resolution);
        let noise = if self.noise_std > 0.0 {
            let n: f64 = StandardNormal.sample(rng);
            self.noise_std * n
        } else {
            0.0
        };
        counts * self.resolution + noise
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_core::SeedableRng;

    /// Noiseless readings are `round(θ / q) q`, q = 2π / counts: 0.6 q reads q, 0.4 q reads
    /// 0, and negative angles mirror them (so floor, ceil or truncation all fail somewhere).
    #[test]
    fn readings_round_to_the_nearest_count() {
        let e = EncoderParams::new(1000, 0.0).unwrap();
        let q = TAU / 1000.0;
        assert_eq!(e.resolution(), q);
        let mut rng = SensorRng::seed_from_u64(7);
        for (angle, counts) in [(0.6, 1.0), (0.4, 0.0), (-0.6, -1.0), (-0.4, 0.0), (2.5001, 3.0), (-7.2, -7.0)] {
            assert_eq!(e.read(angle * q, &mut rng), counts * q, "{angle} counts");
        }
    }

    /// Noise is added after quantising with the given standard deviation: on a grid point
    /// the readings' mean is the point and their spread σ (10⁵ samples: both within 1 %).
    #[test]
    fn noise_has_the_given_spread() {
        let sigma = 1e-3;
        let e = EncoderParams::new(1000, sigma).unwrap();
        let mut rng = SensorRng::seed_from_u64(3);
        let angle = 5.0 * e.resolution();
        let n = 100_000;
        let (mut sum, mut sq) = (0.0, 0.0);
        for _ in 0..n {
            let d = e.read(angle + 0.1 * e.resolution(), &mut rng) - angle;
            sum += d;
            sq += d * d;
        }
        assert_eq!(e.noise_std(), sigma);
        let mean = sum / n as f64;
        let sd = libm::sqrt(sq / n as f64 - mean * mean);
        assert!(mean.abs() < 0.01 * sigma && (sd / sigma - 1.0).abs() < 0.01, "{mean} {sd}");
        // Exactly: the quantised angle plus σ times the generator's next standard normal
        // (drawn here from an identically seeded generator), not minus it.
        let (mut a, mut b) = (SensorRng::seed_from_u64(11), SensorRng::seed_from_u64(11));
        let n: f64 = StandardNormal.sample(&mut b);
        assert_eq!(e.read(angle, &mut a), angle + sigma * n);
    }

    #[test]
    fn refuses_zero_counts_and_absurd_scales() {
        assert_eq!(EncoderParams::new(0, 0.0).unwrap_err().name, "counts_per_revolution");
        let e = EncoderParams::new(u32::MAX, 0.0).unwrap_err();
        assert_eq!((e.name, e.max), ("counts_per_revolution", 2_147_483_648.0));
        assert!(EncoderParams::new(1 << 31, 0.0).is_ok());
        let e = EncoderParams::new(10_000, 1e12).unwrap_err();
        assert_eq!((e.name, e.max), ("noise_std", 1.0));
    }
}
