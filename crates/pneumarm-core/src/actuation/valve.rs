//! Proportional pressure regulator: command voltage to muscle pressure.
//!
//! The regulator maps `[0, max_voltage]` linearly onto `[0, full_scale_pressure]`, the muscle
//! pressure follows that set-point with a first-order lag, and the command reaches the valve
//! after a transport delay. [`DiscreteValve`] fixes the sampling (the controller period for
//! the delay line, a sub-step for the lag) so that stepping allocates nothing.
//!
//! ```
//! use pneumarm_core::actuation::valve::{ValveParams, DiscreteValve, ValveState};
//! let p = ValveParams::new(6.0e5, 10.0, 0.03, 0.005).unwrap();
//! let v = DiscreteValve::new(p, 1e-3, 10).unwrap();
//! let mut s = ValveState::at_pressure(0.0);
//! for _ in 0..500 {
//!     v.latch(&mut s, 5.0);
//!     for _ in 0..10 { v.advance(&mut s); }
//! }
//! assert!((s.pressure - 3.0e5).abs() < 1.0); // 5 V is half of 6 bar
//! ```

use crate::error::{check, positive, ParamError};
use crate::actuation::muscle::PRESSURE_BOUND;
use libm::{exp, round};

/// Longest transport delay in controller periods that the delay line holds.
pub const MAX_DELAY_SAMPLES: usize = 64;

/// Longest time constant or transport delay, s: a regulator slower than this is not one.
pub const TIME_BOUND: f64 = 10.0;

/// Highest command voltage, V (industrial regulators take 0-10 V or 0-24 V).
pub const VOLTAGE_BOUND: f64 = 1.0e3;

/// Physical valve parameters (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValveParams {
    full_scale_pressure: f64,
    max_voltage: f64,
    time_constant: f64,
    transport_delay: f64,
}

impl ValveParams {
    /// `full_scale_pressure` (Pa, in `(0, PRESSURE_BOUND]`) at `max_voltage` (V, in
    /// `(0, VOLTAGE_BOUND]`); `time_constant` (s, in `(0, TIME_BOUND]`) of the pressure lag;
    /// `transport_delay` (s, in `[0, TIME_BOUND]`).
    pub fn new(
        full_scale_pressure: f64,
        max_voltage: f64,
        time_constant: f64,
        transport_delay: f64,
    ) -> Result<Self, ParamError> {
        Ok(ValveParams {
            full_scale_pressure: check("full_scale_pressure", full_scale_pressure, 0.0, PRESSURE_BOUND, true, false)?,
            max_voltage: check("max_voltage", max_voltage, 0.0, VOLTAGE_BOUND, true, false)?,
            time_constant: check("time_constant", time_constant, 0.0, TIME_BOUND, true, false)?,
            transport_delay: check("transport_delay", transport_delay, 0.0, TIME_BOUND, false, false)?,
        })
    }

    /// Highest command voltage, V.
    pub fn max_voltage(&self) -> f64 {
        self.max_voltage
    }

    /// Pressure at `max_voltage`, Pa.
    pub fn full_scale_pressure(&self) -> f64 {
        self.full_scale_pressure
    }

    /// Pressure lag time constant, s.
    pub fn time_constant(&self) -> f64 {
        self.time_constant
    }

    /// Transport delay, s.
    pub fn transport_delay(&self) -> f64 {
        self.transport_delay
    }

    /// Voltage (V) that asks for `pressure` (Pa), saturated to `[0, max_voltage]`; NaN maps
    /// to 0 V (vented), so no NaN ever reaches the valve.
    #[inline]
    pub fn voltage_for(&self, pressure: f64) -> f64 {
        let v = pressure / self.full_scale_pressure * self.max_voltage;
        if v.is_nan() {
            0.0
        } else {
            v.clamp(0.0, self.max_voltage)
        }
    }

    /// Pressure set-point (Pa) for a command `voltage`, saturated like the hardware.
    #[inline]
    pub fn pressure_for(&self, voltage: f64) -> f64 {
        let v = if voltage.is_nan() { 0.0 } else { voltage.clamp(0.0, self.max_voltage) };
        v / self.max_voltage * self.full_scale_pressure
    }
}

/// The valve's data: current pressure and the delay line of past commands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValveState {
    /// Muscle gauge pressure, Pa.
    pub pressure: f64,
    /// Set-point currently acting on the lag (after the delay), Pa.
    pub setpoint: f64,
    line: [f64; MAX_DELAY_SAMPLES],
    head: usize,
}

impl ValveState {
    /// A valve settled at `pressure`, with every delayed command asking for it too.
    pub fn at_pressure(pressure: f64) -> Self {
        ValveState { pressure, setpoint: pressure, line: [pressure; MAX_DELAY_SAMPLES], head: 0 }
    }
}

/// A valve sampled at a fixed controller period with a fixed number of lag sub-steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscreteValve {
    params: ValveParams,
    delay_samples: usize,
    lag_factor: f64,
}

impl DiscreteValve {
    /// `period` (s) > 0 is how often [`latch`](Self::latch) is called; `substeps` >= 1 how often
    /// [`advance`](Self::advance) is called per period. The delay is rounded to whole periods
    /// and must fit [`MAX_DELAY_SAMPLES`].
    pub fn new(params: ValveParams, period: f64, substeps: u32) -> Result<Self, ParamError> {
        let period = positive("period", period)?;
        check("substeps", substeps as f64, 1.0, 1.0e6, false, false)?;
        let samples = round(params.transport_delay / period);
        check(
            "transport_delay",
            params.transport_delay,
            0.0,
            (MAX_DELAY_SAMPLES as f64 - 0.5) * period,
            false,
            true,
        )?;
        let h = period / substeps as f64;
        Ok(DiscreteValve {
            params,
            delay_samples: samples as usize,
            lag_factor: 1.0 - exp(-h / params.time_constant),
        })
    }

    /// The physical parameters.
    pub fn params(&self) -> &ValveParams {
        &self.params
    }

    /// Transport delay in whole controller periods.
    pub fn delay_samples(&self) -> usize {
        self.delay_samples
    }

    /// Feeds one controller period's command `voltage` into the delay line and takes the
    /// set-point that leaves it.
    #[inline]
    pub fn latch(&self, state: &mut ValveState, voltage: f64) {
        let target = self.params.pressure_for(voltage);
        if self.delay_samples == 0 {
            state.setpoint = target;
            return;
        }
        state.setpoint = state.line[state.head];
        state.line[state.head] = target;
        state.head = if state.head + 1 == self.delay_samples { 0 } else { state.head + 1 };
    }

    /// One lag sub-step: exact first-order response to the held set-point.
    #[inline]
    pub fn advance(&self, state: &mut ValveState) {
        state.pressure += (state.setpoint - state.pressure) * self.lag_factor;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delay_is_whole_periods_then_first_order() {
        let p = ValveParams::new(6.0e5, 10.0, 0.03, 0.005).unwrap();
        let v = DiscreteValve::new(p, 1e-3, 1).unwrap();
        assert_eq!(v.delay_samples(), 5);
        let mut s = ValveState::at_pressure(0.0);
        let mut first = None;
        for k in 0..200 {
            v.latch(&mut s, 10.0);
            v.advance(&mut s);
            if first.is_none() && s.pressure > 0.0 {
                first = Some(k);
            }
            if k == 5 + 29 {
                // 30 steps of lag after the delay: 1 - e^-1 of full scale.
                let expect = 6.0e5 * (1.0 - libm::exp(-30.0e-3 / 0.03));
                assert!((s.pressure - expect).abs() < 1e-6);
            }
        }
        assert_eq!(first, Some(5));
    }

    #[test]
    fn commands_saturate() {
        let p = ValveParams::new(6.0e5, 10.0, 0.03, 0.0).unwrap();
        assert_eq!(p.pressure_for(12.0), 6.0e5);
        assert_eq!(p.pressure_for(-1.0), 0.0);
        assert_eq!(p.voltage_for(f64::NAN), 0.0);
        assert_eq!(p.voltage_for(f64::INFINITY), 10.0);
        assert!(DiscreteValve::new(p, 0.0, 1).is_err());
        let slow = ValveParams::new(6.0e5, 10.0, 0.03, 0.1).unwrap();
        assert_eq!(DiscreteValve::new(slow, 1e-3, 1).unwrap_err().name, "transport_delay");
    }

    #[test]
    fn refuses_absurd_scales() {
        for (name, max, e) in [
            ("full_scale_pressure", 1e8, ValveParams::new(1e12, 10.0, 0.03, 0.0)),
            ("max_voltage", 1e3, ValveParams::new(6e5, 1e12, 0.03, 0.0)),
            ("time_constant", 10.0, ValveParams::new(6e5, 10.0, 1e12, 0.0)),
            ("transport_delay", 10.0, ValveParams::new(6e5, 10.0, 0.03, 1e12)),
        ] {
            let e = e.unwrap_err();
            assert_eq!((e.name, e.max), (name, max));
        }
    }

    /// The settings come back as given.
    #[test]
    fn the_settings_are_kept() {
        let v = ValveParams::new(6e5, 10.0, 0.03, 0.002).unwrap();
        assert_eq!((v.full_scale_pressure(), v.time_constant(), v.transport_delay()), (6e5, 0.03, 0.002));
    }
}
