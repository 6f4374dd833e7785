//! The supervisor's pressure-plausibility check: with gauges on a pair's muscles, each gauge
//! is compared with what the valve model predicts from the voltages sent.
//!
//! The predictor is the model's two valves ([`DiscreteValve`]: transport delay and lag, the
//! muscle's cap `min(supply, rated)`) driven by the voltages the pair actually received, so it
//! holds with the open-loop valves and with the inner pressure loop alike. A gauge further than
//! `tolerance` (Pa) from its prediction, or not finite, for `persistence` periods in a row is a
//! fault: a fallen supply (the gauges stay below what the valves are asked for), a valve stuck
//! open or closed (one gauge away from its prediction), a burst muscle (its gauge at zero).
//! [`crate::sim::arm::ArmPlant::period_step`] reports it to the joint's supervisor
//! ([`SupervisorParams::report_fault`](crate::safety::supervisor::SupervisorParams::report_fault)),
//! which enters SafeStop in the same period ([`Reason::Pressure`](crate::safety::supervisor::Reason::Pressure)).
//! A slow fault whose gauges stay within the band (a valve stuck closed while its command
//! hardly moves) goes undetected, and is also no hazard while it does. Beyond the paper.

use crate::actuation::valve::{DiscreteValve, ValveState};
use crate::error::{check, ParamError};
use crate::sim::plant::{Plant, PmaJointPlant};

/// One pair's check: the model's valves and the band (immutable).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PressureCheckParams {
    valves: [DiscreteValve; 2],
    caps: [f64; 2],
    tolerance: f64,
    persistence: u32,
    substeps: u32,
}

/// The check's data: the predicted valves and the mismatches in a row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PressureCheckState {
    /// The model's valves (left, right) as the voltages sent so far drive them.
    pub predicted: [ValveState; 2],
    /// Consecutive periods with a gauge outside the band.
    pub outside: u32,
    /// The largest |gauge - prediction| of the last period, Pa (infinite for a bad gauge).
    pub deviation: f64,
}

impl PressureCheckState {
    /// An idle check (no joint, or nothing sent yet), predicting 0 Pa.
    pub fn idle() -> Self {
        PressureCheckState { predicted: [ValveState::at_pressure(0.0); 2], outside: 0, deviation: 0.0 }
    }
}

impl PressureCheckParams {
    /// `valves` (left, right) as the model has them, stepped with `substeps` per period (the
    /// [`DiscreteValve`]s' own); `caps` (Pa) the most each muscle sees; `tolerance` (Pa, in
    /// `(0, 1e8]`); `persistence` periods in `[1, 1e6]`.
    pub fn new(valves: [DiscreteValve; 2], substeps: u32, caps: [f64; 2], tolerance: f64, persistence: u32) -> Result<Self, ParamError> {
        check("substeps", substeps as f64, 1.0, 1.0e6, false, false)?;
        check("pressure_tolerance", tolerance, 0.0, 1.0e8, true, false)?;
        check("pressure_persistence (periods)", persistence as f64, 1.0, 1.0e6, false, false)?;
        Ok(PressureCheckParams { valves, caps, tolerance, persistence, substeps })
    }

    /// The check of `plant`'s pair (its valves, sub-steps and muscle caps: build it from the
    /// model's plant, what the software believes), `tolerance` (Pa), `persistence` (s, at
    /// least one period; rounded up to whole periods).
    pub fn for_pair(plant: &PmaJointPlant, tolerance: f64, persistence: f64) -> Result<Self, ParamError> {
        let periods = check("pressure_persistence", persistence, plant.period(), 3600.0, false, false)? / plant.period();
        let (cl, cr) = plant.joint_params().pressure_caps();
        let [l, r] = plant.valves();
        Self::new([*l, *r], plant.substeps(), [cl, cr], tolerance, libm::ceil(periods - 1e-9) as u32)
    }

    /// The valves settled at `pressures` (Pa).
    pub fn initial_state(&self, pressures: [f64; 2]) -> PressureCheckState {
        PressureCheckState { predicted: pressures.map(ValveState::at_pressure), outside: 0, deviation: 0.0 }
    }

    /// Compares the period's `gauges` (Pa) with the prediction; whether the mismatch has now
    /// persisted long enough to be a fault.
    #[inline]
    pub fn check(&self, s: &mut PressureCheckState, gauges: [f64; 2]) -> bool {
        let mut worst: f64 = 0.0;
        for i in 0..2 {
            let d = (gauges[i] - s.predicted[i].pressure.min(self.caps[i])).abs();
            worst = if d.is_nan() { f64::INFINITY } else { worst.max(d) };
        }
        s.deviation = worst;
        s.outside = if worst > self.tolerance { s.outside.saturating_add(1) } else { 0 };
        s.outside >= self.persistence
    }

    /// Advances the prediction by the period under the `voltages` (V) the valves received.
    #[inline]
    pub fn predict(&self, s: &mut PressureCheckState, voltages: [f64; 2]) {
        for i in 0..2 {
            self.valves[i].latch(&mut s.predicted[i], voltages[i]);
            for _ in 0..self.substeps {
                self.valves[i].advance(&mut s.predicted[i]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actuation::valve::ValveParams;
    use crate::test_inputs::hostile_reading;
    use proptest::prelude::*;

    fn params(tolerance: f64, persistence: u32) -> PressureCheckParams {
        let v = DiscreteValve::new(ValveParams::new(6e5, 10.0, 0.03, 0.002).unwrap(), 1e-3, 4).unwrap();
        PressureCheckParams::new([v, v], 4, [6e5, 6e5], tolerance, persistence).unwrap()
    }

    /// The same valve driven by the same voltages is never outside the band; a gauge held at
    /// 3 bar while the valve is asked for 4 bar leaves it once the prediction is 0.3 bar
    /// away (2 periods of delay, then the 30 ms lag: `1 - e^{-k/30} > 0.3` from k = 11
    /// periods of lag), and faults `persistence` (5) periods later.
    #[test]
    fn a_gauge_that_does_not_follow_its_valve_is_a_fault() {
        let p = params(0.3e5, 5);
        let truth = DiscreteValve::new(ValveParams::new(6e5, 10.0, 0.03, 0.002).unwrap(), 1e-3, 4).unwrap();
        let (mut s, mut v) = (p.initial_state([3e5; 2]), ValveState::at_pressure(3e5));
        for k in 0..300 {
            let u = 5.0 + 2.0 * libm::sin(k as f64 * 0.05);
            assert!(!p.check(&mut s, [v.pressure, v.pressure]), "period {k}");
            truth.latch(&mut v, u);
            for _ in 0..4 {
                truth.advance(&mut v);
            }
            p.predict(&mut s, [u, u]);
        }
        let mut s = p.initial_state([3e5; 2]);
        let mut fault_at = None;
        for k in 0..40 {
            if p.check(&mut s, [3e5, 3e5]) && fault_at.is_none() {
                fault_at = Some(k);
            }
            p.predict(&mut s, [20.0 / 3.0, 5.0]);
        }
        // Period k checks the prediction after k periods: 2 of delay, then k - 2 of lag.
        let first_out = (3..40).find(|&k: &usize| 1e5 * (1.0 - libm::exp(-((k - 2) as f64) / 30.0)) > 0.3e5).unwrap();
        assert_eq!(first_out, 13);
        assert_eq!(fault_at, Some(first_out + 4));
    }

    /// A NaN gauge counts as outside; one good period resets the count.
    #[test]
    fn bad_gauges_count_and_good_ones_reset() {
        let p = params(0.3e5, 3);
        let mut s = p.initial_state([3e5; 2]);
        assert!(!p.check(&mut s, [f64::NAN, 3e5]));
        assert!(!p.check(&mut s, [3e5, f64::INFINITY]));
        assert!(!p.check(&mut s, [3e5, 3e5]));
        assert_eq!(s.outside, 0);
        assert!(!p.check(&mut s, [f64::NAN, 3e5]));
        assert!(!p.check(&mut s, [0.0, 3e5]));
        assert!(p.check(&mut s, [3e5, 9e5]));
        assert_eq!(s.deviation, 6e5);
        let v = DiscreteValve::new(ValveParams::new(6e5, 10.0, 0.03, 0.0).unwrap(), 1e-3, 4).unwrap();
        assert_eq!(PressureCheckParams::new([v, v], 4, [6e5; 2], 0.0, 5).unwrap_err().name, "pressure_tolerance");
        assert_eq!(PressureCheckParams::new([v, v], 4, [6e5; 2], 1e4, 0).unwrap_err().name, "pressure_persistence (periods)");
    }

    fn gauge() -> impl Strategy<Value = f64> {
        hostile_reading(2.5e5f64..3.5e5, 3e5)
    }

    proptest! {
        /// Any gauge sequence (NaN, infinities, huge jumps, stuck values) with the valves
        /// held at 3 bar: the check reports a fault exactly in the periods that end a run of
        /// `persistence` (3) readings each not within 0.3 bar of 3 bar, one side or the other.
        #[test]
        fn faults_are_exactly_the_persistent_mismatches(gs in prop::collection::vec((gauge(), gauge()), 1..200)) {
            let p = params(0.3e5, 3);
            let mut s = p.initial_state([3e5; 2]);
            let mut run = 0;
            for (l, r) in gs {
                let inside = |g: f64| (g - 3e5).abs() <= 0.3e5;
                run = if inside(l) && inside(r) { 0 } else { run + 1 };
                prop_assert_eq!(p.check(&mut s, [l, r]), run >= 3);
                prop_assert!(!s.deviation.is_nan());
                p.predict(&mut s, [5.0, 5.0]);
            }
        }
    }
}
