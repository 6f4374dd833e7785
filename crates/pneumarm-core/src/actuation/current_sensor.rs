//! Armature current sensor of a motor joint: the period's mean current, white noise,
//! quantisation and range.
//!
//! With the current logged beside the voltage, identification fits the torque constant `k_t`
//! and the resistance `R` (docs/identification.md) instead of taking them from the datasheet.
//! The reading of a period's mean armature current `i` (A) is
//! `clamp(round((i + n) / q) q, -range, range)`, with `n` Gaussian noise of standard deviation
//! σ and `q` the converter's resolution (0: none): a converter sampling in step with the
//! drive, as PWM-centred sampling does, so a reading is the mean over the period just ended.
//! The same model as `pneumarm.plants.motor_current` (Python). Beyond the paper.
//!
//! ```
//! use pneumarm_core::actuation::current_sensor::CurrentSensorParams;
//! use pneumarm_core::actuation::encoder::SensorRng;
//! use rand_core::SeedableRng;
//! let s = CurrentSensorParams::new(20.0, 0.0, 0.01).unwrap();
//! let mut rng = SensorRng::seed_from_u64(1);
//! assert!((s.read(1.2345, &mut rng) - 1.23).abs() < 1e-12); // to the nearest 10 mA
//! assert_eq!(s.read(-35.0, &mut rng), -20.0);                // clamped to the range
//! ```

use crate::actuation::encoder::{analog_reading, SensorRng};
use crate::error::{check, ParamError};

/// Largest range a current sensor may have, A (far past any joint motor's current).
pub const CURRENT_BOUND: f64 = 1.0e4;

/// A current sensor's range, noise and resolution (A).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurrentSensorParams {
    range: f64,
    noise_std: f64,
    resolution: f64,
}

impl CurrentSensorParams {
    /// `range` (A, in `(0, CURRENT_BOUND]`): the largest reading magnitude, every reading
    /// clamped to `[-range, range]`; `noise_std` (A, in `[0, range]`) of white Gaussian noise;
    /// `resolution` (A, in `[0, range]`, 0: continuous) of the converter.
    pub fn new(range: f64, noise_std: f64, resolution: f64) -> Result<Self, ParamError> {
        let range = check("range", range, 0.0, CURRENT_BOUND, true, false)?;
        Ok(CurrentSensorParams {
            range,
            noise_std: check("noise_std", noise_std, 0.0, range, false, false)?,
            resolution: check("resolution", resolution, 0.0, range, false, false)?,
        })
    }

    /// Largest reading magnitude, A.
    pub fn range(&self) -> f64 {
        self.range
    }

    /// Noise standard deviation σ, A.
    pub fn noise_std(&self) -> f64 {
        self.noise_std
    }

    /// Converter step q, A (0: continuous).
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// The reading of the period's mean current `current` (A): noise, quantisation, range.
    /// A non-finite current reads NaN (nothing to measure: no sensor can say more).
    #[inline]
    pub fn read(&self, current: f64, rng: &mut SensorRng) -> f64 {
        if !current.is_finite() {
            return f64::NAN;
        }
        analog_reading(current, self.noise_std, self.resolution, -self.range, self.range, rng)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_core::SeedableRng;

    /// Noiseless: readings round to the nearest step and clamp to ±range; NaN reads NaN.
    #[test]
    fn quantised_and_clamped() {
        let s = CurrentSensorParams::new(5.0, 0.0, 0.1).unwrap();
        let mut rng = SensorRng::seed_from_u64(1);
        for (i, r) in [(0.149, 0.1), (0.151, 0.2), (-0.151, -0.2), (7.0, 5.0), (-9.0, -5.0)] {
            assert!((s.read(i, &mut rng) - r).abs() < 1e-12, "{i} read {}", s.read(i, &mut rng));
        }
        assert!(s.read(f64::NAN, &mut rng).is_nan());
    }

    /// The noise has the standard deviation asked for (20 000 readings: within 3 %) and no bias.
    #[test]
    fn noise_has_its_standard_deviation() {
        let s = CurrentSensorParams::new(20.0, 0.05, 0.0).unwrap();
        let mut rng = SensorRng::seed_from_u64(7);
        let r: [f64; 20_000] = core::array::from_fn(|_| s.read(1.0, &mut rng) - 1.0);
        let mean = r.iter().sum::<f64>() / r.len() as f64;
        let std = libm::sqrt(r.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (r.len() - 1) as f64);
        assert!(mean.abs() < 3.0 * 0.05 / libm::sqrt(20_000.0), "mean {mean}");
        assert!((std / 0.05 - 1.0).abs() < 0.03, "std {std}");
    }

    /// Out-of-range parameters name themselves.
    #[test]
    fn bad_parameters_named() {
        assert_eq!(CurrentSensorParams::new(0.0, 0.0, 0.0).unwrap_err().name, "range");
        assert_eq!(CurrentSensorParams::new(f64::NAN, 0.0, 0.0).unwrap_err().name, "range");
        assert_eq!(CurrentSensorParams::new(1.0, 2.0, 0.0).unwrap_err().name, "noise_std");
        assert_eq!(CurrentSensorParams::new(1.0, 0.0, -1.0).unwrap_err().name, "resolution");
    }
}
