//! The safety supervisor of one joint (`pneumarm-core`'s `safety::supervisor`).

use crate::control::JointController;
use crate::sim::{MotorJointPlant, PmaJointPlant};
use crate::err;
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2};
use pneumarm_core::control::controller::{Controller, Reference};
use pneumarm_core::safety::consistency::ConsistencyConfig;
use pneumarm_core::safety::contact::ContactConfig;
use pneumarm_core::safety::supervisor::{ActuatorCommand, SafeAction, SafetyConfig, SupervisorParams, Transition};
use pneumarm_core::sim::arm::JointPlant;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

/// A transition as a dict: from, to, reason (names), time (s).
pub(crate) fn transition_dict<'py>(py: Python<'py>, t: &Transition) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("from", t.from.name())?;
    d.set_item("to", t.to.name())?;
    d.set_item("reason", t.reason.name())?;
    d.set_item("time", t.time)?;
    Ok(d)
}

/// The joint plant of a `PmaJointPlant` or `MotorJointPlant`.
pub(crate) fn joint_plant(joint: &Bound<'_, PyAny>) -> PyResult<JointPlant> {
    if let Ok(p) = joint.extract::<PyRef<'_, PmaJointPlant>>() {
        Ok(JointPlant::Pma(p.0))
    } else if let Ok(m) = joint.extract::<PyRef<'_, MotorJointPlant>>() {
        Ok(JointPlant::Motor(m.0))
    } else {
        Err(PyValueError::new_err("joint: expected a MotorJointPlant or PmaJointPlant"))
    }
}

/// The safety supervisor of `joint` (a `PmaJointPlant` or `MotorJointPlant`) with its
/// `angle_limits` (rad) and the arm's settings (SI units; `action` "hold" or "vent"); see
/// `docs/safety.md`. `valve_lag` (s, the valves' time constant): a stop starts from the
/// pressures the valves have reached by that lag, not from the last command. `contact`: the
/// contact reaction's (error_threshold rad, persistence s, still_band rad, lead rad,
/// rejoin_rate rad/s, release_time s), see `safety/contact.rs`; None: no reaction.
/// `consistency`: the model-consistency monitor's (input_gain b rad/s² per Pa or V, threshold
/// (fraction of b U), persistence s, time_constant s, the supervisor's observer's bandwidth
/// rad/s, the model's valve lag s and delay s, its stiffness rad/s² per rad and damping 1/s), see `safety/consistency.rs`; None: no
/// monitor. `controlled_stop` (s): the stop's controlled phase (0: none). Give it to
/// `ArmLoop`, or `run` it against a controller.
#[pyclass(frozen, module = "pneumarm._core")]
pub(crate) struct Supervisor(pub(crate) SupervisorParams);

#[pymethods]
impl Supervisor {
    #[new]
    #[pyo3(signature = (joint, angle_limits, *, velocity_limit, angle_margin, pressure_slew_rate, voltage_slew_rate, watchdog_timeout, action, vent_rate, safe_pressure, soft_start_time, jump_limit, frozen_periods, frozen_velocity, hold_periods, encoder_range, valve_lag=None, contact=None, consistency=None, controlled_stop=0.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        joint: &Bound<'_, PyAny>,
        angle_limits: (f64, f64),
        velocity_limit: f64,
        angle_margin: f64,
        pressure_slew_rate: f64,
        voltage_slew_rate: f64,
        watchdog_timeout: f64,
        action: &str,
        vent_rate: f64,
        safe_pressure: f64,
        soft_start_time: f64,
        jump_limit: f64,
        frozen_periods: u32,
        frozen_velocity: f64,
        hold_periods: u32,
        encoder_range: (f64, f64),
        valve_lag: Option<f64>,
        contact: Option<(f64, f64, f64, f64, f64, f64)>,
        consistency: Option<(f64, f64, f64, f64, f64, f64, f64, f64, f64)>,
        controlled_stop: f64,
    ) -> PyResult<Self> {
        let action = match action {
            "hold" => SafeAction::Hold,
            "vent" => SafeAction::Vent,
            other => return Err(PyValueError::new_err(format!("invalid action = {other:?}: valid are \"hold\", \"vent\""))),
        };
        let config = SafetyConfig {
            velocity_limit,
            angle_margin,
            pressure_slew_rate,
            voltage_slew_rate,
            watchdog_timeout,
            action,
            vent_rate,
            safe_pressure,
            soft_start_time,
            jump_limit,
            frozen_periods,
            frozen_velocity,
            hold_periods,
            encoder_range,
        };
        let sup = joint_plant(joint)?.supervisor(&config, angle_limits).map_err(err)?;
        let sup = match valve_lag {
            Some(tau) => sup.with_valve_lag(tau).map_err(err)?,
            None => sup,
        };
        let sup = match contact {
            Some((error_threshold, persistence, still_band, lead, rejoin_rate, release_time)) => {
                let c = ContactConfig { error_threshold, persistence, still_band, lead, rejoin_rate, release_time };
                sup.with_contact_reaction(&c).map_err(err)?
            }
            None => sup,
        };
        let sup = match consistency {
            Some((input_gain, threshold, persistence, time_constant, bandwidth, input_lag, input_delay, stiffness, damping)) => {
                let c = ConsistencyConfig { input_gain, threshold, persistence, time_constant, bandwidth, input_lag, input_delay, stiffness, damping };
                sup.with_consistency_monitor(&c).map_err(err)?
            }
            None => sup,
        };
        sup.with_controlled_stop(controlled_stop).map(Supervisor).map_err(err)
    }

    /// Whether this supervises a muscle pair (else a motor).
    #[getter]
    fn is_pma(&self) -> bool {
        self.0.is_pma()
    }

    /// Periods the soft start takes from the muscle `pressures` (Pa) to P0 (0 for a motor).
    fn ramp_periods(&self, pressures: [f64; 2]) -> u32 {
        self.0.ramp_periods(pressures)
    }

    /// Runs the supervisor with a copy of `controller` (started at `initial_measurement`)
    /// over `reference` (N, 3) of (θ_d, θ̇_d, θ̈_d), `measurements` (N,) and `times` (N,) (any
    /// values, NaN and infinities included: they are what it checks), from the actuator at
    /// `initial_pressures` (Pa). `stop_at` / `reset_at`: periods at which a stop is asked
    /// for / a reset made. Returns `output` (N, 2) (pressures, or [V, 0]), `command` (N,),
    /// `mode` (N,) codes (0 starting, 1 running, 2 holding, 3 safe_stop), `seen_reference` (N,)
    /// (the reference position the controller saw, rad) and `transitions`
    /// (dicts with `period`). Releases the GIL.
    #[pyo3(signature = (controller, reference, measurements, times, initial_measurement=0.0, initial_pressures=(0.0, 0.0), stop_at=None, reset_at=None))]
    #[allow(clippy::too_many_arguments)]
    fn run<'py>(
        &self,
        py: Python<'py>,
        controller: &JointController,
        reference: PyReadonlyArray2<'py, f64>,
        measurements: PyReadonlyArray1<'py, f64>,
        times: PyReadonlyArray1<'py, f64>,
        initial_measurement: f64,
        initial_pressures: (f64, f64),
        stop_at: Option<usize>,
        reset_at: Option<usize>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let r = reference.as_array();
        let (y, t) = (measurements.as_slice()?, times.as_slice()?);
        let n = y.len();
        if r.shape() != [n, 3] || t.len() != n {
            return Err(PyValueError::new_err(format!("reference (N, 3), measurements (N,) and times (N,) must agree; got {:?}, {n}, {}", r.shape(), t.len())));
        }
        let refs: Vec<Reference> = (0..n).map(|k| Reference { position: r[[k, 0]], velocity: r[[k, 1]], acceleration: r[[k, 2]] }).collect();
        let c = controller.params;
        let p = self.0;
        let (output, command, mode, log, seen) = py.detach(|| {
            let mut cs = c.initial_state(initial_measurement);
            let mut s = p.initial_state([initial_pressures.0, initial_pressures.1]);
            let (mut output, mut command, mut mode, mut log) = (Vec::with_capacity(2 * n), Vec::with_capacity(n), Vec::with_capacity(n), Vec::new());
            let mut seen = Vec::with_capacity(n);
            for k in 0..n {
                if reset_at == Some(k) {
                    p.reset(&mut s, t[k]);
                    log.push((k, s.last_transition));
                }
                if stop_at == Some(k) {
                    p.request_stop(&mut s);
                }
                let before = s.transitions;
                let v = match p.step(&mut s, &c, &mut cs, &refs[k], y[k], t[k], false) {
                    ActuatorCommand::Pressures(v) => v,
                    ActuatorCommand::Voltage(u) => [u, 0.0],
                };
                if s.transitions != before {
                    log.push((k, s.last_transition));
                }
                output.extend_from_slice(&v);
                command.push(s.command);
                mode.push(s.mode.code() as i64);
                seen.push(if s.contact.yielding { s.contact.seen } else { refs[k].position });
            }
            (output, command, mode, log, seen)
        });
        let d = PyDict::new(py);
        d.set_item("output", numpy::ndarray::Array2::from_shape_vec((n, 2), output).map_err(|e| PyValueError::new_err(e.to_string()))?.into_pyarray(py))?;
        d.set_item("command", command.into_pyarray(py))?;
        d.set_item("mode", mode.into_pyarray(py))?;
        d.set_item("seen_reference", seen.into_pyarray(py))?;
        let list = PyList::empty(py);
        for (k, t) in log.iter().filter_map(|(k, t)| t.map(|t| (*k, t))) {
            let e = transition_dict(py, &t)?;
            e.set_item("period", k)?;
            list.append(e)?;
        }
        d.set_item("transitions", list)?;
        Ok(d)
    }
}
