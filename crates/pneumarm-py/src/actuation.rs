//! Actuation: muscles, antagonistic pairs and valves.

use pneumarm_core::actuation::hysteresis::MaxwellSlipParams;
use pneumarm_core::actuation::joint::AntagonisticJointParams;
use pneumarm_core::actuation::joint::JointLoad;
use pneumarm_core::actuation::joint::PairSide as CorePairSide;
use pneumarm_core::actuation::muscle::MuscleCoefficients;
use pneumarm_core::actuation::muscle::MuscleParams;
use pneumarm_core::actuation::valve::ValveParams;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::err;

/// A pneumatic artificial muscle, Eq. 1 (SI units: contraction as a fraction, Pa, N), with
/// its rated `max_pressure` (Pa).
#[pyclass(frozen, module = "pneumarm._core")]
#[derive(Clone)]
pub(crate) struct Muscle(MuscleParams);

#[pymethods]
impl Muscle {
    #[new]
    #[pyo3(signature = (k11, k21, k31, mu, k12, k22, k32, nominal_length, max_contraction, max_pressure))]
    #[allow(clippy::too_many_arguments)]
    fn new(k11: f64, k21: f64, k31: f64, mu: f64, k12: f64, k22: f64, k32: f64, nominal_length: f64, max_contraction: f64, max_pressure: f64) -> PyResult<Self> {
        let c = MuscleCoefficients { k11, k21, k31, mu, k12, k22, k32 };
        MuscleParams::new(c, nominal_length, max_contraction, max_pressure).map(Muscle).map_err(err)
    }

    /// From a fit published as `F = (a p + b) exp(c κ) + d p κ + e p + f` with `p` in bar and
    /// `κ` in percent (Sárosi's form); geometry and `max_pressure` in SI (m, fraction, Pa).
    #[staticmethod]
    #[pyo3(signature = (a, b, c, d, e, f, nominal_length, max_contraction, max_pressure))]
    #[allow(clippy::too_many_arguments)]
    fn from_sarosi(a: f64, b: f64, c: f64, d: f64, e: f64, f: f64, nominal_length: f64, max_contraction: f64, max_pressure: f64) -> PyResult<Self> {
        let k = MuscleCoefficients::from_bar_percent(a, b, c, d, e, f);
        MuscleParams::new(k, nominal_length, max_contraction, max_pressure).map(Muscle).map_err(err)
    }

    /// Force (N) at `contraction` and gauge `pressure` (Pa).
    fn force(&self, contraction: f64, pressure: f64) -> f64 {
        self.0.force(contraction, pressure)
    }

    /// m(ε) of Eq. 1, N/Pa.
    fn pressure_gain(&self, contraction: f64) -> f64 {
        self.0.pressure_gain(contraction)
    }

    /// Contraction of a muscle of `length` (m).
    fn contraction(&self, length: f64) -> f64 {
        self.0.contraction(length)
    }

    /// Nominal (uncontracted) length L0, m.
    #[getter]
    fn nominal_length(&self) -> f64 {
        self.0.nominal_length()
    }

    /// Largest contraction ε_max (fraction of L0) the force law is valid to.
    #[getter]
    fn max_contraction(&self) -> f64 {
        self.0.max_contraction()
    }

    /// Rated gauge pressure, Pa.
    #[getter]
    fn max_pressure(&self) -> f64 {
        self.0.max_pressure()
    }

    /// The seven coefficients (SI) as a dict.
    #[getter]
    fn coefficients<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = self.0.coefficients();
        let d = PyDict::new(py);
        for (k, v) in [("k11", c.k11), ("k21", c.k21), ("k31", c.k31), ("mu", c.mu), ("k12", c.k12), ("k22", c.k22), ("k32", c.k32)] {
            d.set_item(k, v)?;
        }
        Ok(d)
    }
}

/// One side of an antagonistic pair: its muscle, pulley radius (m), contraction at θ = 0 and
/// Maxwell-slip hysteresis (loop half-width in N at the muscle's `max_pressure`, saturating
/// after `hysteresis_stroke` m).
#[pyclass(frozen, module = "pneumarm._core")]
#[derive(Clone)]
pub(crate) struct PairSide(CorePairSide);

#[pymethods]
impl PairSide {
    #[new]
    #[pyo3(signature = (muscle, pulley_radius, pre_contraction, hysteresis_half_width=0.0, hysteresis_stroke=0.004))]
    fn new(muscle: &Muscle, pulley_radius: f64, pre_contraction: f64, hysteresis_half_width: f64, hysteresis_stroke: f64) -> PyResult<Self> {
        let side = CorePairSide::new(muscle.0, pulley_radius, pre_contraction).map_err(err)?;
        let h = MaxwellSlipParams::new(hysteresis_half_width, hysteresis_stroke, muscle.0.max_pressure()).map_err(err)?;
        Ok(PairSide(side.with_hysteresis(h)))
    }

    /// The muscle on this side.
    #[getter]
    fn muscle(&self) -> Muscle {
        Muscle(*self.0.muscle())
    }

    /// Pulley radius r the muscle pulls on, m.
    #[getter]
    fn pulley_radius(&self) -> f64 {
        self.0.pulley_radius()
    }

    /// This muscle's contraction ε0 at θ = 0.
    #[getter]
    fn pre_contraction(&self) -> f64 {
        self.0.pre_contraction()
    }
}

/// An antagonistic muscle pair with its load, Eqs. 2-3. `left` contracts with positive θ
/// and gets `P0 + ΔP`; `right` gets `P0 - ΔP`.
#[pyclass(frozen, module = "pneumarm._core")]
#[derive(Clone)]
pub(crate) struct AntagonisticJoint(pub(crate) AntagonisticJointParams);

#[pymethods]
impl AntagonisticJoint {
    #[new]
    #[pyo3(signature = (left, right, bias_pressure, supply_pressure, inertia, gravity_torque=0.0, gravity_angle=0.0, coulomb_friction=0.0, viscous_friction=0.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        left: &PairSide,
        right: &PairSide,
        bias_pressure: f64,
        supply_pressure: f64,
        inertia: f64,
        gravity_torque: f64,
        gravity_angle: f64,
        coulomb_friction: f64,
        viscous_friction: f64,
    ) -> PyResult<Self> {
        let load = JointLoad::new(inertia, gravity_torque, gravity_angle, coulomb_friction, viscous_friction).map_err(err)?;
        AntagonisticJointParams::pair(left.0, right.0, bias_pressure, supply_pressure, load).map(AntagonisticJoint).map_err(err)
    }

    /// Pair torque with hysteresis along a path of `angles` (rad) at constant pressures:
    /// the Maxwell-slip elements start relaxed at the first angle.
    fn torque_along(&self, angles: Vec<f64>, left: f64, right: f64) -> Vec<f64> {
        let mut h = self.0.initial_hysteresis(angles.first().copied().unwrap_or(0.0));
        angles.iter().map(|a| self.0.pair_torque(&mut h, *a, left, right)).collect()
    }

    /// Pair torque with hysteresis along a logged run (N m per sample): `angles` (rad) with
    /// each sample's gauge pressures `left`, `right` (Pa), the Maxwell-slip elements relaxed
    /// at the first angle. The joint fit's muscle torque and its hysteresis regressor.
    fn torque_log<'py>(
        &self,
        py: Python<'py>,
        angles: PyReadonlyArray1<'py, f64>,
        left: PyReadonlyArray1<'py, f64>,
        right: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (a, l, r) = (angles.as_slice()?, left.as_slice()?, right.as_slice()?);
        if l.len() != a.len() || r.len() != a.len() {
            return Err(PyValueError::new_err(format!(
                "torque_log: {} angles, {} left and {} right pressures: must be equal", a.len(), l.len(), r.len())));
        }
        let mut h = self.0.initial_hysteresis(a.first().copied().unwrap_or(0.0));
        let out: Vec<f64> = (0..a.len()).map(|k| self.0.pair_torque(&mut h, a[k], l[k], r[k])).collect();
        Ok(out.into_pyarray(py))
    }

    /// Pair torque F_L r_L - F_R r_R (N m) at `angle` with gauge pressures `left`, `right` (Pa).
    fn muscle_torque(&self, angle: f64, left: f64, right: f64) -> f64 {
        self.0.muscle_torque(angle, left, right)
    }

    /// True input gain b of Eq. 3 at `angle`, rad/s² per Pa.
    fn input_gain(&self, angle: f64) -> f64 {
        self.0.input_gain(angle)
    }

    /// Contractions (ε_L, ε_R) at `angle`.
    fn contractions(&self, angle: f64) -> (f64, f64) {
        self.0.contractions(angle)
    }

    /// Gravity torque at `angle`, N m.
    fn gravity(&self, angle: f64) -> f64 {
        self.0.load().gravity(angle)
    }

    /// The left side: its muscle, pulley and pre-contraction.
    #[getter]
    fn left(&self) -> PairSide {
        PairSide(*self.0.left())
    }

    /// The right side: its muscle, pulley and pre-contraction.
    #[getter]
    fn right(&self) -> PairSide {
        PairSide(*self.0.right())
    }

    /// Joint range (lo, hi), rad, over which both contractions stay within their strokes.
    #[getter]
    fn angle_limits(&self) -> (f64, f64) {
        self.0.angle_limits()
    }

    /// Highest pressure each muscle sees, min(supply, max_pressure) (left, right), Pa.
    #[getter]
    fn pressure_caps(&self) -> (f64, f64) {
        self.0.pressure_caps()
    }

    /// Range (lo, hi) of the command ΔP, Pa, that keeps both muscles within [0, their pressure cap] about P0.
    #[getter]
    fn pressure_difference_range(&self) -> (f64, f64) {
        self.0.pressure_difference_range()
    }

    /// Bias pressure P0 of both muscles at rest, Pa.
    #[getter]
    fn bias_pressure(&self) -> f64 {
        self.0.bias_pressure()
    }

    /// Supply pressure, Pa.
    #[getter]
    fn supply_pressure(&self) -> f64 {
        self.0.supply_pressure()
    }

    /// Joint inertia J of Eq. 2, kg m².
    #[getter]
    fn inertia(&self) -> f64 {
        self.0.load().inertia()
    }
}

/// A proportional pressure regulator: `full_scale_pressure` (Pa) at `max_voltage` (V), a
/// first-order lag of `time_constant` (s) and a `transport_delay` (s).
#[pyclass(frozen, module = "pneumarm._core")]
#[derive(Clone)]
pub(crate) struct Valve(pub(crate) ValveParams);

#[pymethods]
impl Valve {
    #[new]
    #[pyo3(signature = (full_scale_pressure, max_voltage, time_constant, transport_delay))]
    fn new(full_scale_pressure: f64, max_voltage: f64, time_constant: f64, transport_delay: f64) -> PyResult<Self> {
        ValveParams::new(full_scale_pressure, max_voltage, time_constant, transport_delay).map(Valve).map_err(err)
    }

    /// Pressure at the largest command voltage, Pa.
    #[getter]
    fn full_scale_pressure(&self) -> f64 {
        self.0.full_scale_pressure()
    }

    /// Largest command voltage, V.
    #[getter]
    fn max_voltage(&self) -> f64 {
        self.0.max_voltage()
    }

    /// First-order lag τ, s.
    #[getter]
    fn time_constant(&self) -> f64 {
        self.0.time_constant()
    }

    /// Transport delay, s.
    #[getter]
    fn transport_delay(&self) -> f64 {
        self.0.transport_delay()
    }
}
