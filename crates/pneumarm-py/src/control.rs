//! Control: the LESO, its Lyapunov certificate and the joint controllers.

use numpy::PyArrayMethods;
use numpy::PyReadonlyArray1;
use pneumarm_core::control::adrc::AdrcParams;
use pneumarm_core::control::controller::Controller;
use pneumarm_core::control::controller::OutputLimits;
use pneumarm_core::control::controller::Reference;
use pneumarm_core::control::controller::Terms;
use pneumarm_core::control::joint_controller::JointController as CoreController;
use pneumarm_core::control::joint_controller::JointControllerState;
use pneumarm_core::control::lyapunov::leso_certificate;
use pneumarm_core::control::npsmc::NpsmcParams;
use pneumarm_core::control::observer::LesoParams;
use pneumarm_core::control::observer::LesoState;
use pneumarm_core::control::pid::PidParams;
use pneumarm_core::control::psmc::PsmcParams;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::actuation::AntagonisticJoint;
use crate::err;
use crate::finite;
use pneumarm_core::control::feedforward::PairModel;
use pneumarm_core::control::options::ControlOptions;
use pneumarm_core::control::valve_compensation::ValveCompensation;

/// Discrete LESO (ZOH current observer) with its state.
#[pyclass(module = "pneumarm._core")]
pub(crate) struct Leso {
    params: LesoParams,
    state: LesoState,
}

#[pymethods]
impl Leso {
    #[new]
    #[pyo3(signature = (observer_bandwidth, input_gain, period, initial_position=0.0, input_lag=0.0, input_delay=0.0))]
    fn new(observer_bandwidth: f64, input_gain: f64, period: f64, initial_position: f64, input_lag: f64, input_delay: f64) -> PyResult<Self> {
        let params = leso(observer_bandwidth, input_gain, period, input_lag, input_delay, 0.0)?;
        Ok(Leso { params, state: LesoState::at(finite("initial_position", initial_position)?) })
    }

    /// Discrete gains (l1, l2, l3).
    #[getter]
    fn gains(&self) -> (f64, f64, f64) {
        let g = self.params.gains();
        (g[0], g[1], g[2])
    }

    /// Continuous gains β of Eq. 14.
    #[getter]
    fn continuous_gains(&self) -> (f64, f64, f64) {
        let g = self.params.continuous_gains();
        (g[0], g[1], g[2])
    }

    /// One update with `measurement` y[k] and `previous_input` u[k-1]; returns (x̂1, x̂2, x̂3).
    fn update(&mut self, measurement: f64, previous_input: f64) -> PyResult<(f64, f64, f64)> {
        finite("measurement", measurement)?;
        finite("previous_input", previous_input)?;
        self.params.update(&mut self.state, measurement, previous_input);
        Ok((self.state.position, self.state.velocity, self.state.disturbance))
    }

    /// Runs over arrays `measurements[k]`, `previous_inputs[k]` (u[k-1]); returns an (N, 3)
    /// array of estimates. Releases the GIL.
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        measurements: PyReadonlyArray1<'py, f64>,
        previous_inputs: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let y = measurements.as_slice()?;
        let u = previous_inputs.as_slice()?;
        if y.len() != u.len() {
            return Err(PyValueError::new_err(format!(
                "measurements has {} samples but previous_inputs has {}",
                y.len(),
                u.len()
            )));
        }
        if let Some(i) = y.iter().chain(u).position(|v| !v.is_finite()) {
            return Err(PyValueError::new_err(format!("non-finite input at flat index {i}")));
        }
        let (params, mut state) = (self.params, self.state);
        // Written straight into numpy's memory (see `map_rows_to_poses`).
        let array = numpy::PyArray2::<f64>::zeros(py, [y.len(), 3], false);
        // SAFETY: the array was just created here; nothing else can view or borrow it yet.
        let out = unsafe { array.as_slice_mut() }.expect("a new array is contiguous");
        py.detach(|| {
            for ((&yk, &uk), row) in y.iter().zip(u).zip(out.chunks_exact_mut(3)) {
                params.update(&mut state, yk, uk);
                row.copy_from_slice(&[state.position, state.velocity, state.disturbance]);
            }
        });
        self.state = state;
        Ok(array)
    }
}

fn leso(observer_bandwidth: f64, input_gain: f64, period: f64, input_lag: f64, input_delay: f64, spring_compensation: f64) -> PyResult<LesoParams> {
    LesoParams::new(observer_bandwidth, input_gain, period)
        .and_then(|p| p.with_input_model(input_lag, input_delay))
        .and_then(|p| p.with_spring_compensation(spring_compensation))
        .map_err(err)
}

/// A controller's observer with its anti-windup (`observer_anti_windup`) on or off.
fn leso_aw(observer_bandwidth: f64, input_gain: f64, period: f64, input_lag: f64, input_delay: f64, spring_compensation: f64, anti_windup: bool) -> PyResult<LesoParams> {
    Ok(leso(observer_bandwidth, input_gain, period, input_lag, input_delay, spring_compensation)?.with_anti_windup(anti_windup))
}

/// Solves Eq. 17 for continuous LESO gains `beta` and symmetric `q`; Eq. 20's decay rate for
/// the disturbance-rate bound `h`.
#[pyfunction]
#[pyo3(signature = (beta, q, h=0.0))]
pub(crate) fn leso_lyapunov<'py>(py: Python<'py>, beta: [f64; 3], q: [[f64; 3]; 3], h: f64) -> PyResult<Bound<'py, PyDict>> {
    let c = leso_certificate(beta, &q, h).map_err(err)?;
    let d = PyDict::new(py);
    d.set_item("p", c.p.to_vec())?;
    d.set_item("positive_definite", c.positive_definite)?;
    d.set_item("lambda_min_q", c.lambda_min_q)?;
    d.set_item("lambda_max_p", c.lambda_max_p)?;
    d.set_item("decay_rate", c.decay_rate)?;
    Ok(d)
}

/// A joint controller (PID, PSMC, NPSMC or linear ADRC) with its state. Build with the
/// static constructors; `step` returns the saturated command.
#[pyclass(module = "pneumarm._core")]
#[derive(Clone)]
pub(crate) struct JointController {
    pub(crate) params: CoreController,
    state: JointControllerState,
}

impl JointController {
    fn of(params: CoreController) -> Self {
        JointController { params, state: params.initial_state(0.0) }
    }
}

fn limits(output_min: f64, output_max: f64) -> PyResult<OutputLimits> {
    OutputLimits::new(output_min, output_max).map_err(err)
}

fn terms_dict<'py>(py: Python<'py>, t: &Terms) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("proxy", t.proxy)?;
    d.set_item("disturbance", t.disturbance)?;
    d.set_item("velocity_estimate", t.velocity_estimate)?;
    d.set_item("sliding", t.sliding)?;
    d.set_item("coupling", t.coupling)?;
    Ok(d)
}

#[pymethods]
impl JointController {
    /// PID; gains in command units per rad, per rad·s and per rad/s.
    #[staticmethod]
    #[pyo3(signature = (kp, ki, kd, derivative_filter, period, output_min, output_max))]
    fn pid(kp: f64, ki: f64, kd: f64, derivative_filter: f64, period: f64, output_min: f64, output_max: f64) -> PyResult<Self> {
        let p = PidParams::new(kp, ki, kd, derivative_filter, period, limits(output_min, output_max)?).map_err(err)?;
        Ok(JointController::of(CoreController::Pid(p)))
    }

    /// Kikuuwe's PSMC.
    #[staticmethod]
    #[pyo3(signature = (kp, ki, kd, sliding_time_constant, force_limit, period, output_min, output_max))]
    #[allow(clippy::too_many_arguments)]
    fn psmc(kp: f64, ki: f64, kd: f64, sliding_time_constant: f64, force_limit: f64, period: f64, output_min: f64, output_max: f64) -> PyResult<Self> {
        let p = PsmcParams::new(kp, ki, kd, sliding_time_constant, force_limit, period, limits(output_min, output_max)?).map_err(err)?;
        Ok(JointController::of(CoreController::Psmc(p)))
    }

    /// The paper's LESO-NPSMC (Eqs. 21-29); `spring_compensation` g_s (command per rad) as
    /// in the core's `LesoParams::with_spring_compensation` (0: the paper's);
    /// `observer_anti_windup` as `LesoParams::with_anti_windup` (false: the paper's).
    #[staticmethod]
    #[pyo3(signature = (kp, kd, lambda_h, coupling_limit, observer_bandwidth, input_gain, period, output_min, output_max, input_lag=0.0, input_delay=0.0, spring_compensation=0.0, observer_anti_windup=false))]
    #[allow(clippy::too_many_arguments)]
    fn npsmc(kp: f64, kd: f64, lambda_h: f64, coupling_limit: f64, observer_bandwidth: f64, input_gain: f64, period: f64, output_min: f64, output_max: f64, input_lag: f64, input_delay: f64, spring_compensation: f64, observer_anti_windup: bool) -> PyResult<Self> {
        let leso = leso_aw(observer_bandwidth, input_gain, period, input_lag, input_delay, spring_compensation, observer_anti_windup)?;
        let p = NpsmcParams::new(kp, kd, lambda_h, coupling_limit, leso, limits(output_min, output_max)?).map_err(err)?;
        Ok(JointController::of(CoreController::Npsmc(p)))
    }

    /// Linear ADRC (LESO + PD at `closed_loop_bandwidth`); `spring_compensation` and
    /// `observer_anti_windup` as for `npsmc`.
    #[staticmethod]
    #[pyo3(signature = (closed_loop_bandwidth, observer_bandwidth, input_gain, period, output_min, output_max, input_lag=0.0, input_delay=0.0, spring_compensation=0.0, observer_anti_windup=false))]
    #[allow(clippy::too_many_arguments)]
    fn adrc(closed_loop_bandwidth: f64, observer_bandwidth: f64, input_gain: f64, period: f64, output_min: f64, output_max: f64, input_lag: f64, input_delay: f64, spring_compensation: f64, observer_anti_windup: bool) -> PyResult<Self> {
        let leso = leso_aw(observer_bandwidth, input_gain, period, input_lag, input_delay, spring_compensation, observer_anti_windup)?;
        let p = AdrcParams::new(closed_loop_bandwidth, leso, limits(output_min, output_max)?).map_err(err)?;
        Ok(JointController::of(CoreController::Adrc(p)))
    }

    /// The same NPSMC or ADRC with the options beyond the paper (core `control/options.rs`):
    /// `feedforward` and `b0_schedule` from `model` (the model's muscle pair and load, with
    /// `friction_velocity` v_s, rad/s), valve compensation when `valve_time_constant` (s) is
    /// given: preview by `valve_transport_delay` (s) and a lead of `lead_ratio` τ / τ_f;
    /// `valve_lag` (s), the model valve's time constant, for b0 scheduling's pressure estimate.
    #[pyo3(signature = (model=None, feedforward=false, b0_schedule=false, friction_velocity=0.01, valve_time_constant=None, valve_transport_delay=0.0, lead_ratio=1.0, valve_lag=0.03))]
    #[allow(clippy::too_many_arguments)]
    fn with_options(&self, model: Option<PyRef<'_, AntagonisticJoint>>, feedforward: bool, b0_schedule: bool, friction_velocity: f64,
                    valve_time_constant: Option<f64>, valve_transport_delay: f64, lead_ratio: f64, valve_lag: f64) -> PyResult<Self> {
        let model = model.map(|m| PairModel::new(m.0, friction_velocity)).transpose().map_err(err)?;
        let period = match &self.params {
            CoreController::Npsmc(c) => c.leso().period(),
            CoreController::Adrc(c) => c.leso().period(),
            other => return Err(PyValueError::new_err(format!("{}: the control options need a LESO-based controller (npsmc, adrc)", other.name()))),
        };
        let valve = valve_time_constant
            .map(|tau| ValveCompensation::new(tau, valve_transport_delay, lead_ratio, period))
            .transpose()
            .map_err(err)?;
        let options = ControlOptions::new(model, feedforward, b0_schedule, valve, valve_lag, period).map_err(err)?;
        let params = match self.params {
            CoreController::Npsmc(c) => CoreController::Npsmc(c.with_options(options)),
            CoreController::Adrc(c) => CoreController::Adrc(c.with_options(options)),
            other => other,
        };
        Ok(JointController::of(params))
    }

    /// Samples of reference preview the loop gives this controller (valve compensation).
    #[getter]
    fn preview_samples(&self) -> usize {
        self.params.preview_samples()
    }

    /// The controller's name: "pid", "psmc", "npsmc" or "adrc".
    #[getter]
    fn name(&self) -> &'static str {
        self.params.name()
    }

    /// Restarts at rest at `measurement`.
    fn reset(&mut self, measurement: f64) -> PyResult<()> {
        let m = finite("measurement", measurement)?;
        self.state = self.params.initial_state(m);
        Ok(())
    }

    /// One step: command for the reference (rad, rad/s, rad/s²) given the encoder angle.
    #[pyo3(signature = (position, measurement, velocity=0.0, acceleration=0.0))]
    fn step(&mut self, position: f64, measurement: f64, velocity: f64, acceleration: f64) -> PyResult<f64> {
        let r = Reference::new(position, velocity, acceleration).map_err(err)?;
        let y = finite("measurement", measurement)?;
        Ok(self.params.step(&mut self.state, &r, y))
    }

    /// Internal terms of the last step (None where the controller has no such term).
    fn terms<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t = self.params.terms(&self.state);
        terms_dict(py, &t)
    }

    /// Output limits (min, max).
    #[getter]
    fn output_limits(&self) -> (f64, f64) {
        let l = self.params.limits();
        (l.min(), l.max())
    }
}
