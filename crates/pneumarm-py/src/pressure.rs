//! Pressure gauges and the inner pressure loop (core `actuation::pressure_sensor`,
//! `control::pressure_loop`): `PressureSensor` goes to `PmaJointPlant(...,
//! pressure_sensors=(left, right))`, `PressureLoop` pairs to `ArmPlant(..., pressure_loops=...)`,
//! `PressureCheck` (core `safety::pressure_check`) to `ArmPlant(..., pressure_checks=...)`.

use crate::actuation::Valve;
use crate::err;
use pneumarm_core::actuation::pressure_sensor::PressureSensorParams;
use pneumarm_core::control::pressure_loop::PressureLoopParams;
use pneumarm_core::safety::pressure_check::PressureCheckParams;
use pyo3::prelude::*;

/// A muscle's pressure gauge: `range` (Pa, readings clamped to [0, range]), white noise
/// `noise_std` (Pa), converter `resolution` (Pa, 0: continuous), first-order lag
/// `time_constant` (s, 0: none).
#[pyclass(frozen, module = "pneumarm._core")]
#[derive(Clone)]
pub(crate) struct PressureSensor(pub(crate) PressureSensorParams);

#[pymethods]
impl PressureSensor {
    #[new]
    #[pyo3(signature = (range, noise_std, resolution, time_constant))]
    fn new(range: f64, noise_std: f64, resolution: f64, time_constant: f64) -> PyResult<Self> {
        PressureSensorParams::new(range, noise_std, resolution, time_constant).map(PressureSensor).map_err(err)
    }

    /// Highest reading, Pa.
    #[getter]
    fn range(&self) -> f64 {
        self.0.range()
    }

    /// Noise standard deviation, Pa.
    #[getter]
    fn noise_std(&self) -> f64 {
        self.0.noise_std()
    }

    /// Converter step, Pa.
    #[getter]
    fn resolution(&self) -> f64 {
        self.0.resolution()
    }

    /// Lag time constant, s.
    #[getter]
    fn time_constant(&self) -> f64 {
        self.0.time_constant()
    }
}

/// One valve's inner PI pressure loop, designed by `PressureLoop(valve, time_constant,
/// period)`: the valve's pole cancelled, so the closed loop is first order with
/// `time_constant` (s) when the valve has no delay (see the core's `pressure_loop`).
#[pyclass(frozen, module = "pneumarm._core")]
#[derive(Clone)]
pub(crate) struct PressureLoop(pub(crate) PressureLoopParams);

#[pymethods]
impl PressureLoop {
    #[new]
    #[pyo3(signature = (valve, time_constant, period))]
    fn new(valve: &Valve, time_constant: f64, period: f64) -> PyResult<Self> {
        PressureLoopParams::design(&valve.0, time_constant, period).map(PressureLoop).map_err(err)
    }

    /// Proportional gain, V/Pa.
    #[getter]
    fn kp(&self) -> f64 {
        self.0.kp()
    }

    /// Integral gain per period, V/Pa.
    #[getter]
    fn integral_step(&self) -> f64 {
        self.0.integral_step()
    }

    /// The valve voltages (V) of one period per entry of `setpoints` and `readings` (Pa, the
    /// gauge; any value, NaN and infinities included), from a loop settled at `initial` (Pa).
    fn run(&self, setpoints: Vec<f64>, readings: Vec<f64>, initial: f64) -> PyResult<Vec<f64>> {
        if setpoints.len() != readings.len() {
            return Err(pyo3::exceptions::PyValueError::new_err("setpoints and readings need the same length"));
        }
        let mut s = self.0.initial_state(initial);
        Ok(setpoints.iter().zip(&readings).map(|(r, y)| self.0.step(&mut s, *r, *y)).collect())
    }
}

/// The supervisor's pressure-plausibility check of one pair: `PressureCheck(plant, tolerance,
/// persistence)` compares each gauge with what `plant`'s valves (the model's plant) predict
/// from the voltages sent; `tolerance` (Pa) away for `persistence` (s) stops the joint
/// (reason "pressure").
#[pyclass(frozen, module = "pneumarm._core")]
pub(crate) struct PressureCheck(pub(crate) PressureCheckParams);

#[pymethods]
impl PressureCheck {
    #[new]
    #[pyo3(signature = (plant, tolerance, persistence))]
    fn new(plant: &crate::sim::PmaJointPlant, tolerance: f64, persistence: f64) -> PyResult<Self> {
        PressureCheckParams::for_pair(&plant.0, tolerance, persistence).map(PressureCheck).map_err(err)
    }
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PressureSensor>()?;
    m.add_class::<PressureLoop>()?;
    m.add_class::<PressureCheck>()?;
    Ok(())
}
