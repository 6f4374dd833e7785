//! Muscle pressure gauge: first-order lag, white noise, quantisation and range.
//!
//! The paper's controller reads analog inputs as well as the encoders (Sec. 2) but uses only
//! the angle; a gauge per muscle lets an inner loop track each muscle's pressure
//! ([`crate::control::pressure_loop`]) and the supervisor check it. The reading of a true
//! gauge pressure `p` (Pa) sampled once per controller period T is
//! `clamp(round((g + n) / q) q, 0, range)`, with `g` the gauge's first-order lag of `p`
//! (time constant τ_s, exact for `p` held over the period: `g ← g + (p - g)(1 - e^{-T/τ_s})`),
//! `n` Gaussian noise of standard deviation σ and `q` the resolution (0: none). Beyond the paper.
//!
//! ```
//! use pneumarm_core::actuation::pressure_sensor::{PressureSensorParams, DiscretePressureSensor};
//! use pneumarm_core::actuation::encoder::SensorRng;
//! use rand_core::SeedableRng;
//! let p = PressureSensorParams::new(1.0e6, 0.0, 100.0, 0.0).unwrap();
//! let s = DiscretePressureSensor::new(p, 1e-3).unwrap();
//! let mut rng = SensorRng::seed_from_u64(1);
//! let mut g = s.initial_state(3.0e5);
//! assert_eq!(s.read(&mut g, 3.00049e5, &mut rng), 3.0e5); // to the nearest 100 Pa
//! ```

use crate::actuation::encoder::{analog_reading, SensorRng};
use crate::actuation::muscle::PRESSURE_BOUND;
use crate::actuation::valve::TIME_BOUND;
use crate::error::{check, positive, ParamError};
use libm::exp;

/// A gauge's range, noise, resolution and lag (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PressureSensorParams {
    range: f64,
    noise_std: f64,
    resolution: f64,
    time_constant: f64,
}

impl PressureSensorParams {
    /// `range` (Pa, in `(0, PRESSURE_BOUND]`): the highest reading, every reading clamped to
    /// `[0, range]`; `noise_std` (Pa, in `[0, range]`) of white Gaussian noise; `resolution`
    /// (Pa, in `[0, range]`, 0: continuous) of the converter; `time_constant` (s, in
    /// `[0, TIME_BOUND]`, 0: none) of the gauge's first-order lag.
    pub fn new(range: f64, noise_std: f64, resolution: f64, time_constant: f64) -> Result<Self, ParamError> {
        let range = check("range", range, 0.0, PRESSURE_BOUND, true, false)?;
        Ok(PressureSensorParams {
            range,
            noise_std: check("noise_std", noise_std, 0.0, range, false, false)?,
            resolution: check("resolution", resolution, 0.0, range, false, false)?,
            time_constant: check("time_constant", time_constant, 0.0, TIME_BOUND, false, false)?,
        })
    }

    /// Highest reading, Pa.
    pub fn range(&self) -> f64 {
        self.range
    }

    /// Noise standard deviation σ, Pa.
    pub fn noise_std(&self) -> f64 {
        self.noise_std
    }

    /// Converter step q, Pa (0: continuous).
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// Lag time constant τ_s, s (0: none).
    pub fn time_constant(&self) -> f64 {
        self.time_constant
    }
}

/// A gauge sampled once per controller period (the lag's factor fixed, so reading allocates
/// and divides nothing).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscretePressureSensor {
    params: PressureSensorParams,
    lag_factor: f64,
}

/// The gauge's lagged pressure `g`, Pa (the caller owns it).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PressureSensorState {
    /// The gauge element's pressure before noise and quantisation, Pa.
    pub lagged: f64,
}

impl DiscretePressureSensor {
    /// `params` read every `period` (s) > 0.
    pub fn new(params: PressureSensorParams, period: f64) -> Result<Self, ParamError> {
        let period = positive("period", period)?;
        let lag_factor = if params.time_constant > 0.0 { 1.0 - exp(-period / params.time_constant) } else { 1.0 };
        Ok(DiscretePressureSensor { params, lag_factor })
    }

    /// The parameters.
    pub fn params(&self) -> &PressureSensorParams {
        &self.params
    }

    /// A gauge settled at `pressure` (Pa).
    pub fn initial_state(&self, pressure: f64) -> PressureSensorState {
        PressureSensorState { lagged: pressure }
    }

    /// One period's reading of the true gauge pressure `pressure` (Pa): the lag advanced by
    /// a period, then noise, quantisation and the range. A non-finite true pressure reads NaN
    /// (a broken gauge), and the lag forgets it at the next finite one.
    #[inline]
    pub fn read(&self, state: &mut PressureSensorState, pressure: f64, rng: &mut SensorRng) -> f64 {
        if !pressure.is_finite() {
            state.lagged = pressure;
            return f64::NAN;
        }
        state.lagged = if state.lagged.is_finite() { state.lagged + (pressure - state.lagged) * self.lag_factor } else { pressure };
        let p = &self.params;
        analog_reading(state.lagged, p.noise_std, p.resolution, 0.0, p.range, rng)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_core::SeedableRng;

    /// Noiseless, no lag: readings round to the nearest step and clamp to [0, range].
    #[test]
    fn quantised_and_clamped() {
        let s = DiscretePressureSensor::new(PressureSensorParams::new(6e5, 0.0, 1000.0, 0.0).unwrap(), 1e-3).unwrap();
        let mut rng = SensorRng::seed_from_u64(1);
        let mut g = s.initial_state(0.0);
        for (p, r) in [(1499.0, 1000.0), (1501.0, 2000.0), (-3000.0, 0.0), (7e5, 6e5), (3.2e5, 3.2e5)] {
            assert_eq!(s.read(&mut g, p, &mut rng), r, "{p}");
        }
        assert!(s.read(&mut g, f64::NAN, &mut rng).is_nan());
        assert_eq!(s.read(&mut g, 2e5, &mut rng), 2e5, "the lag forgets a NaN");
    }

    /// A step of 1 bar through a 5 ms lag read at 1 ms: `1 - e^{-kT/τ}` of the step after k
    /// periods, exactly (the discretisation is exact for a held input).
    #[test]
    fn lag_is_first_order() {
        let s = DiscretePressureSensor::new(PressureSensorParams::new(6e5, 0.0, 0.0, 5e-3).unwrap(), 1e-3).unwrap();
        let mut rng = SensorRng::seed_from_u64(1);
        let mut g = s.initial_state(2e5);
        for k in 1..=30 {
            let r = s.read(&mut g, 3e5, &mut rng);
            let expect = 2e5 + 1e5 * (1.0 - libm::exp(-(k as f64) * 1e-3 / 5e-3));
            assert!((r - expect).abs() < 1e-6, "period {k}: {r} vs {expect}");
        }
    }

    /// The noise has the standard deviation asked for and zero mean (20 000 readings of a
    /// constant 3 bar: the sample σ within 2 % of 500 Pa, the mean within 4 standard errors).
    #[test]
    fn noise_has_its_standard_deviation() {
        let s = DiscretePressureSensor::new(PressureSensorParams::new(6e5, 500.0, 0.0, 0.0).unwrap(), 1e-3).unwrap();
        let mut rng = SensorRng::seed_from_u64(3);
        let mut g = s.initial_state(3e5);
        let n = 20_000;
        let xs: [f64; 20_000] = core::array::from_fn(|_| s.read(&mut g, 3e5, &mut rng) - 3e5);
        let mean = xs.iter().sum::<f64>() / n as f64;
        let sd = libm::sqrt(xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64);
        assert!((sd - 500.0).abs() < 10.0, "{sd}");
        assert!(mean.abs() < 4.0 * 500.0 / libm::sqrt(n as f64), "{mean}");
    }

    #[test]
    fn parameters_are_validated_with_their_names() {
        for (name, e) in [
            ("range", PressureSensorParams::new(0.0, 0.0, 0.0, 0.0)),
            ("range", PressureSensorParams::new(1e12, 0.0, 0.0, 0.0)),
            ("noise_std", PressureSensorParams::new(6e5, -1.0, 0.0, 0.0)),
            ("noise_std", PressureSensorParams::new(6e5, 7e5, 0.0, 0.0)),
            ("resolution", PressureSensorParams::new(6e5, 0.0, f64::NAN, 0.0)),
            ("time_constant", PressureSensorParams::new(6e5, 0.0, 0.0, 11.0)),
        ] {
            assert_eq!(e.unwrap_err().name, name);
        }
        let p = PressureSensorParams::new(6e5, 0.0, 0.0, 0.0).unwrap();
        assert_eq!(DiscretePressureSensor::new(p, 0.0).unwrap_err().name, "period");
    }
}
