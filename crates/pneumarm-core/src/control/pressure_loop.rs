//! Inner pressure loop: a PI controller per valve that tracks a muscle's pressure set-point
//! on its gauge ([`crate::actuation::pressure_sensor`]). Beyond the paper, whose valves run
//! open loop (the regulator's own map from voltage to pressure).
//!
//! With the loop, the joint controller's ΔP (around P0, through the supervisor) becomes each
//! muscle's pressure set-point `r`, and the valve voltage is
//! `v[k] = sat(K_c e[k] + I[k])` (saturated to `[0, V_max]`), `e = r - p_meas`, with the
//! integral in its automatic-reset form `I[k+1] = a I[k] + (1 - a) v[k]`: while `v` is not
//! saturated this is the PI's `I[k+1] = I[k] + K_c (1 - a) e[k]`; while it is, `I` follows the
//! saturated voltage through the valve's own lag (it is the model's valve pressure in volts),
//! so it stays within `[0, V_max]` and a set-point the muscle cannot reach (a fallen supply,
//! a full-scale ask) does not wind it up: once the ask is reachable again the loop resumes the
//! first-order response from where the pressure is.
//!
//! **Design** ([`PressureLoopParams::design`]): the valve sampled at T is
//! `p[k+1] = a p[k] + (1 - a) K v[k]`, `a = e^{-T/τ_v}`, `K = P_fs / V_max` (Pa/V). The PI
//! `C(z) = K_c (z - a) / (z - 1)` cancels the valve's pole, so without transport delay the
//! closed loop is exactly first order, `p[k+1] = p[k] + g (r - p[k])`, reaching the set-point
//! with no steady-state error at the chosen time constant τ_c: `g = 1 - e^{-T/τ_c}`,
//! `K_c = g / ((1 - a) K)`. A transport delay of d periods keeps the integral (zero
//! steady-state error) and makes the loop `g z^{-d} / (z - 1)`; τ_c a few times the delay keeps
//! it well damped. The integral starts at the voltage of the measured pressure, so switching
//! the loop on does not bump the valve.
//!
//! ```
//! use pneumarm_core::actuation::valve::{ValveParams, DiscreteValve, ValveState};
//! use pneumarm_core::control::pressure_loop::PressureLoopParams;
//! let valve = ValveParams::new(6.0e5, 10.0, 0.03, 0.0).unwrap();
//! let plant = DiscreteValve::new(valve, 1e-3, 4).unwrap();
//! let pi = PressureLoopParams::design(&valve, 0.01, 1e-3).unwrap();
//! let mut v = ValveState::at_pressure(3.0e5);
//! let mut c = pi.initial_state(3.0e5);
//! for _ in 0..10 {
//!     let u = pi.step(&mut c, 4.0e5, v.pressure);
//!     plant.latch(&mut v, u);
//!     for _ in 0..4 { plant.advance(&mut v); }
//! }
//! // Ten periods of a 10 ms first-order response: 1 - e^-1 of the 1 bar step.
//! assert!((v.pressure - (3.0e5 + 1.0e5 * (1.0 - (-1.0f64).exp()))).abs() < 1e-6);
//! ```

use crate::actuation::valve::{ValveParams, TIME_BOUND};
use crate::error::{check, positive, ParamError};
use libm::exp;

/// Largest proportional gain, V/Pa (a volt per millipascal is no regulator).
pub const GAIN_BOUND: f64 = 1.0e3;

/// One valve's pressure loop: gains, output range and the valve's static map (immutable).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PressureLoopParams {
    proportional: f64,
    reset: f64,
    max_voltage: f64,
    volts_per_pascal: f64,
}

/// The loop's integral I (V), the caller's.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PressureLoopState {
    /// Integral part of the voltage, V, within `[0, V_max]`.
    pub integral: f64,
}

impl PressureLoopParams {
    /// The loop on `valve` with gains `kp` (V/Pa, in `(0, GAIN_BOUND]`) and `ki` (V/(Pa s), in
    /// `[0, kp / period]`: the reset factor `ki T / kp` is the `1 - a` of the module doc, at
    /// most 1) sampled at `period` (s) > 0; the output saturates to the valve's
    /// `[0, max_voltage]`.
    pub fn new(valve: &ValveParams, kp: f64, ki: f64, period: f64) -> Result<Self, ParamError> {
        let period = positive("period", period)?;
        let kp = check("kp", kp, 0.0, GAIN_BOUND, true, false)?;
        let ki = check("ki", ki, 0.0, kp / period, false, false)?;
        Ok(PressureLoopParams {
            proportional: kp,
            reset: ki * period / kp,
            max_voltage: valve.max_voltage(),
            volts_per_pascal: valve.max_voltage() / valve.full_scale_pressure(),
        })
    }

    /// The pole-cancelling design of the module doc for `valve` (its lag τ_v and voltage
    /// map, the model's values) and a closed-loop `time_constant` τ_c (s, in
    /// `[period, TIME_BOUND]`): `K_c = (1 - e^{-T/τ_c}) / ((1 - e^{-T/τ_v}) K)`,
    /// `k_i = K_c (1 - e^{-T/τ_v}) / T`.
    pub fn design(valve: &ValveParams, time_constant: f64, period: f64) -> Result<Self, ParamError> {
        let period = positive("period", period)?;
        let tc = check("time_constant", time_constant, period, TIME_BOUND, false, false)?;
        let one_minus_a = 1.0 - exp(-period / valve.time_constant());
        let g = 1.0 - exp(-period / tc);
        let kc = g / (one_minus_a * valve.full_scale_pressure() / valve.max_voltage());
        Self::new(valve, kc, kc * one_minus_a / period, period)
    }

    /// Proportional gain K_c, V/Pa.
    pub fn kp(&self) -> f64 {
        self.proportional
    }

    /// Integral gain per period K_c (1 - a), V/Pa.
    pub fn integral_step(&self) -> f64 {
        self.proportional * self.reset
    }

    /// The valve's own voltage for `pressure` (Pa), saturated: the open-loop command.
    #[inline]
    fn open_loop(&self, pressure: f64) -> f64 {
        (pressure * self.volts_per_pascal).clamp(0.0, self.max_voltage)
    }

    /// A loop settled at the measured `pressure` (Pa): the integral holds its voltage.
    pub fn initial_state(&self, pressure: f64) -> PressureLoopState {
        PressureLoopState { integral: if pressure.is_finite() { self.open_loop(pressure) } else { 0.0 } }
    }

    /// One period: the valve voltage (V, in `[0, V_max]`) that drives the gauge reading
    /// `measured` (Pa) towards `setpoint` (Pa). A non-finite set-point or reading gives the
    /// valve's open-loop voltage for the set-point (0 V for a NaN set-point) and leaves the
    /// state untouched, so a bad sample neither reaches the valve nor latches in the integral.
    #[inline]
    pub fn step(&self, state: &mut PressureLoopState, setpoint: f64, measured: f64) -> f64 {
        if !(setpoint.is_finite() && measured.is_finite()) {
            return if setpoint.is_nan() { 0.0 } else { self.open_loop(setpoint) };
        }
        let v = (self.proportional * (setpoint - measured) + state.integral).clamp(0.0, self.max_voltage);
        state.integral += (v - state.integral) * self.reset;
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actuation::valve::{DiscreteValve, ValveState};
    use crate::test_inputs::hostile_reading;
    use proptest::prelude::*;

    const T: f64 = 1e-3;

    /// `periods` of the loop on `plant` (4 sub-steps) from `p0` towards `setpoint(k)`, the
    /// gauge reading the valve's pressure; the pressures after each period.
    fn run(pi: &PressureLoopParams, plant: &DiscreteValve, p0: f64, periods: usize, setpoint: impl Fn(usize) -> f64) -> ([f64; 400], [f64; 400]) {
        let mut v = ValveState::at_pressure(p0);
        let mut c = pi.initial_state(p0);
        let (mut p, mut u) = ([0.0; 400], [0.0; 400]);
        for k in 0..periods {
            u[k] = pi.step(&mut c, setpoint(k), v.pressure);
            plant.latch(&mut v, u[k]);
            for _ in 0..4 {
                plant.advance(&mut v);
            }
            p[k] = v.pressure;
        }
        (p, u)
    }

    /// On its own valve (no delay) the designed loop is exactly first order while the voltage
    /// stays within its range: a 0.2 bar step from 3 bar reaches `3.2 - 0.2 e^{-kT/τ_c}` bar
    /// after k periods (τ_c = 5, 10, 20 ms, valve 30 ms), and the error at 0.3 s is below
    /// 1e-6 Pa: no steady-state error.
    #[test]
    fn designed_loop_is_first_order_with_zero_steady_state_error() {
        let valve = ValveParams::new(6e5, 10.0, 0.03, 0.0).unwrap();
        let plant = DiscreteValve::new(valve, T, 4).unwrap();
        for tc in [0.005, 0.01, 0.02] {
            let pi = PressureLoopParams::design(&valve, tc, T).unwrap();
            let (p, u) = run(&pi, &plant, 3e5, 300, |_| 3.2e5);
            assert!(u[0] < 10.0, "unsaturated");
            for (k, pk) in p.iter().enumerate().take(300) {
                let expect = 3.2e5 - 0.2e5 * libm::exp(-((k + 1) as f64) * T / tc);
                assert!((pk - expect).abs() < 1e-6, "tc {tc}, period {k}: {pk} vs {expect}");
            }
            assert!((p[299] - 3.2e5).abs() < 0.01);
        }
    }

    /// A valve twice as slow as designed for, with a 5 ms delay: still no steady-state error
    /// (the integral), and faster than the open-loop valve (63 % of the step within 30 ms
    /// where the open-loop 60 ms valve needs 65 ms).
    #[test]
    fn slower_delayed_valve_still_reaches_the_setpoint() {
        let model = ValveParams::new(6e5, 10.0, 0.03, 0.005).unwrap();
        let slow = ValveParams::new(6e5, 10.0, 0.06, 0.005).unwrap();
        let plant = DiscreteValve::new(slow, T, 4).unwrap();
        let pi = PressureLoopParams::design(&model, 0.015, T).unwrap();
        let (p, _) = run(&pi, &plant, 3e5, 400, |_| 4e5);
        assert!((p[399] - 4e5).abs() < 10.0, "{}", p[399]);
        let rise = p.iter().position(|&x| x >= 3e5 + 0.632e5).unwrap();
        assert!(rise < 30, "63 % after {rise} periods");
        assert!(p.iter().all(|&x| x < 4.3e5), "overshoot below 30 %");
    }

    /// Anti-windup: a set-point above what the valve can give (7 bar on a 6 bar valve) holds
    /// the output at 10 V with the integral within [0, 10] V; when the set-point comes back
    /// to 3 bar the voltage drops to 0 V in the very next period, and the pressure comes down
    /// to 3 bar without undershooting it (a wound-up integral would hold the valve open past
    /// 3 bar, then drive it below) and settles there.
    #[test]
    fn saturation_does_not_wind_up() {
        let valve = ValveParams::new(6e5, 10.0, 0.03, 0.0).unwrap();
        let plant = DiscreteValve::new(valve, T, 4).unwrap();
        let pi = PressureLoopParams::design(&valve, 0.01, T).unwrap();
        let (p, u) = run(&pi, &plant, 3e5, 400, |k| if k < 200 { 7e5 } else { 3e5 });
        assert!(u[50..200].iter().all(|&v| v == 10.0));
        assert_eq!(u[200], 0.0);
        assert!(p[200..400].iter().all(|&x| x >= 3e5 - 1e-6), "no undershoot");
        assert!((p[399] - 3e5).abs() < 1.0, "{}", p[399]);
    }

    /// Bad samples reach the valve as the open-loop voltage of the set-point, or 0 V, and
    /// leave the integral as it was; every output is within [0, V_max].
    #[test]
    fn bad_samples_do_not_latch() {
        let valve = ValveParams::new(6e5, 10.0, 0.03, 0.0).unwrap();
        let pi = PressureLoopParams::design(&valve, 0.01, T).unwrap();
        let mut c = pi.initial_state(3e5);
        assert_eq!(c.integral, 5.0);
        let before = c;
        assert_eq!(pi.step(&mut c, 4.2e5, f64::NAN), 7.0);
        assert_eq!(pi.step(&mut c, f64::NAN, 3e5), 0.0);
        assert_eq!(pi.step(&mut c, f64::INFINITY, 3e5), 10.0);
        assert_eq!(c, before);
        for (r, m) in [(1e300, -1e300), (-1e300, 1e300), (6e5, 0.0), (0.0, 6e5)] {
            let v = pi.step(&mut c, r, m);
            assert!((0.0..=10.0).contains(&v), "{v}");
            assert!((0.0..=10.0).contains(&c.integral));
        }
    }

    #[test]
    fn parameters_are_validated_with_their_names() {
        let valve = ValveParams::new(6e5, 10.0, 0.03, 0.0).unwrap();
        assert_eq!(PressureLoopParams::design(&valve, 0.5e-3, T).unwrap_err().name, "time_constant");
        assert_eq!(PressureLoopParams::design(&valve, 0.01, 0.0).unwrap_err().name, "period");
        assert_eq!(PressureLoopParams::new(&valve, 0.0, 0.0, T).unwrap_err().name, "kp");
        assert_eq!(PressureLoopParams::new(&valve, 1.0, 1001.0, T).unwrap_err().name, "ki");
        // The design's gains by hand: g = 1 - e^-0.1, 1 - a = 1 - e^(-1/30), K = 6e4 Pa/V.
        let pi = PressureLoopParams::design(&valve, 0.01, T).unwrap();
        let (g, b) = (1.0 - libm::exp(-0.1), 1.0 - libm::exp(-1.0 / 30.0));
        assert!((pi.kp() - g / (b * 6e4)).abs() < 1e-15);
        assert!((pi.integral_step() - g / 6e4).abs() < 1e-15);
    }

    fn reading() -> impl Strategy<Value = f64> {
        hostile_reading(0.0f64..6e5, 3e5)
    }

    proptest! {
        /// Any readings and set-points (NaN, infinities, huge jumps, stuck values): every
        /// voltage is finite and within [0, 10] V, and the integral stays there too.
        #[test]
        fn voltages_stay_finite_and_in_range(xs in prop::collection::vec((reading(), reading()), 1..300)) {
            let valve = ValveParams::new(6e5, 10.0, 0.03, 0.005).unwrap();
            let pi = PressureLoopParams::design(&valve, 0.015, T).unwrap();
            let mut c = pi.initial_state(3e5);
            for (r, y) in xs {
                let v = pi.step(&mut c, r, y);
                prop_assert!(v.is_finite() && (0.0..=10.0).contains(&v), "{} from {} {}", v, r, y);
                prop_assert!((0.0..=10.0).contains(&c.integral));
            }
        }
    }
}
