//! Simulation: the single PMA joint plant, the motor joint plant, the decoupled arm plant and
//! the decentralized loop of any joint count.

use numpy::IntoPyArray;
use numpy::PyReadonlyArray1;
use numpy::PyReadonlyArray2;
use numpy::PyReadonlyArray3;
use numpy::PyReadwriteArray1;
use pneumarm_core::MAX_JOINTS;
use pneumarm_core::actuation::encoder::EncoderParams;
use pneumarm_core::actuation::joint::JointLoad;
use pneumarm_core::actuation::joint::JointState;
use pneumarm_core::actuation::motor::MotorJointParams;
use pneumarm_core::control::controller::Controller;
use pneumarm_core::control::controller::Reference;
use pneumarm_core::control::joint_controller::JointController as CoreController;
use pneumarm_core::control::joint_controller::JointControllerState;
use pneumarm_core::safety::supervisor::{SupervisorParams, SupervisorState, Transition};
use pneumarm_core::sim::arm::ArmPlant as CoreArmPlant;
use pneumarm_core::sim::arm::ArmSample;
use pneumarm_core::sim::arm::ArmState;
use pneumarm_core::sim::arm::Dynamics;
use pneumarm_core::sim::arm::JointPlant;
use pneumarm_core::sim::fault::FaultInjector;
use pneumarm_core::sim::plant::MotorJointPlant as CoreMotorPlant;
use pneumarm_core::sim::plant::PmaJointPlant as CorePlant;
use pneumarm_core::sim::plant::Sample;
use pneumarm_core::sim::plant::run_closed_loop;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::actuation::{AntagonisticJoint, Valve};
use crate::control::JointController;
use crate::err;
use crate::finite;
use crate::padded;
use crate::faults::{self, Fault};
use crate::safety::{transition_dict, Supervisor};
use crate::pressure::{PressureCheck, PressureLoop, PressureSensor};

/// A geared DC motor joint with its encoder, stepped at `period` with `substeps`.
#[pyclass(frozen, module = "pneumarm._core")]
pub(crate) struct MotorJointPlant(pub(crate) CoreMotorPlant);

#[pymethods]
impl MotorJointPlant {
    #[new]
    #[pyo3(signature = (inertia, gear_ratio, torque_constant, resistance, rotor_inertia, voltage_limit, counts_per_revolution, noise_std, period, substeps, gravity_torque=0.0, gravity_angle=0.0, coulomb_friction=0.0, viscous_friction=0.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        inertia: f64,
        gear_ratio: f64,
        torque_constant: f64,
        resistance: f64,
        rotor_inertia: f64,
        voltage_limit: f64,
        counts_per_revolution: u32,
        noise_std: f64,
        period: f64,
        substeps: u32,
        gravity_torque: f64,
        gravity_angle: f64,
        coulomb_friction: f64,
        viscous_friction: f64,
    ) -> PyResult<Self> {
        let load = JointLoad::new(inertia, gravity_torque, gravity_angle, coulomb_friction, viscous_friction).map_err(err)?;
        let motor = MotorJointParams::new(load, gear_ratio, torque_constant, resistance, rotor_inertia, voltage_limit).map_err(err)?;
        let encoder = EncoderParams::new(counts_per_revolution, noise_std).map_err(err)?;
        CoreMotorPlant::new(motor, encoder, period, substeps).map(MotorJointPlant).map_err(err)
    }

    /// True input gain N k_t / (R J) with the rotor reflected, rad/s² per V.
    #[getter]
    fn input_gain(&self) -> f64 {
        self.0.motor_params().input_gain()
    }

    /// Rotor inertia seen at the joint N² J_m, kg m² (MuJoCo's `armature`).
    #[getter]
    fn reflected_inertia(&self) -> f64 {
        self.0.motor_params().reflected_inertia()
    }

    /// Largest armature voltage, V.
    #[getter]
    fn voltage_limit(&self) -> f64 {
        self.0.motor_params().voltage_limit()
    }

    /// Motor torque (N m) at armature `voltage` (saturated) and joint `velocity` (rad/s).
    fn torque(&self, voltage: f64, velocity: f64) -> f64 {
        self.0.motor_params().torque(voltage, velocity)
    }
}

/// The arm's joint plants in joint order: a list of 1 to 7 `MotorJointPlant` / `PmaJointPlant`.
#[pyclass(frozen, module = "pneumarm._core")]
pub(crate) struct ArmPlant(CoreArmPlant);

#[pymethods]
impl ArmPlant {
    /// `pressure_loops`: None, or one entry per joint, None or a (left, right) pair of
    /// `PressureLoop` for a pair with pressure gauges (its valves then follow the loops);
    /// `pressure_checks` likewise, None or a `PressureCheck` per joint.
    #[new]
    #[pyo3(signature = (joints, pressure_loops=None, pressure_checks=None))]
    #[allow(clippy::type_complexity)]
    fn new(
        joints: Vec<Bound<'_, PyAny>>,
        pressure_loops: Option<Vec<Option<(PyRef<'_, PressureLoop>, PyRef<'_, PressureLoop>)>>>,
        pressure_checks: Option<Vec<Option<PyRef<'_, PressureCheck>>>>,
    ) -> PyResult<Self> {
        let mut out = Vec::with_capacity(joints.len());
        for (i, j) in joints.iter().enumerate() {
            if let Ok(p) = j.extract::<PyRef<'_, PmaJointPlant>>() {
                out.push(JointPlant::Pma(p.0));
            } else if let Ok(m) = j.extract::<PyRef<'_, MotorJointPlant>>() {
                out.push(JointPlant::Motor(m.0));
            } else {
                return Err(PyValueError::new_err(format!("joints[{i}]: expected a MotorJointPlant or PmaJointPlant")));
            }
        }
        let mut arm = CoreArmPlant::new(&out).map_err(err)?;
        if let Some(loops) = pressure_loops {
            if loops.len() != out.len() {
                return Err(PyValueError::new_err(format!("pressure_loops: expected {} (one per joint), got {}", out.len(), loops.len())));
            }
            for (i, l) in loops.into_iter().enumerate() {
                if let Some((left, right)) = l {
                    arm = arm.with_pressure_loop(i, [left.0, right.0]).map_err(|_| PyValueError::new_err(format!("pressure_loops[{i}]: joint {i} is not a pair with pressure sensors")))?;
                }
            }
        }
        if let Some(checks) = pressure_checks {
            if checks.len() != out.len() {
                return Err(PyValueError::new_err(format!("pressure_checks: expected {} (one per joint), got {}", out.len(), checks.len())));
            }
            for (i, c) in checks.into_iter().enumerate() {
                if let Some(c) = c {
                    arm = arm.with_pressure_check(i, c.0).map_err(|_| PyValueError::new_err(format!("pressure_checks[{i}]: joint {i} is not a pair with pressure sensors")))?;
                }
            }
        }
        Ok(ArmPlant(arm))
    }

    /// Controller period T, s.
    #[getter]
    fn period(&self) -> f64 {
        self.0.period()
    }

    /// Number of joints.
    #[getter]
    fn joints(&self) -> usize {
        self.0.joints()
    }
}

/// Decentralized control of the arm (Fig. 10) along a precomputed reference.
///
/// Every joint's `Supervisor` stands between its controller and its actuator (see
/// `docs/safety.md`); its mode is logged every period and its transitions kept.
/// `reference` is (N, n, 3) of (θ_d, θ̇_d, θ̈_d) per period and joint (n joints). Either call
/// `step_external` once per period from a multibody simulator, `run_mujoco` for the whole run
/// on MuJoCo in one native call, or `run_decoupled` for the whole run on the decoupled plant. `results()` gives every logged period.
#[pyclass(module = "pneumarm._core")]
pub(crate) struct ArmLoop {
    plant: CoreArmPlant,
    state: ArmState,
    controllers: [CoreController; MAX_JOINTS],
    controller_states: [JointControllerState; MAX_JOINTS],
    supervisors: [SupervisorParams; MAX_JOINTS],
    supervisor_states: [SupervisorState; MAX_JOINTS],
    /// (joint, period, transition) in the order they happened.
    transitions: Vec<(usize, usize, Transition)>,
    reference: Vec<[Reference; MAX_JOINTS]>,
    log: Vec<ArmSample>,
    abort_error: f64,
    stopped: Option<String>,
    /// Joint names for the messages of `stopped`.
    names: Vec<String>,
    /// The fault injected, if any (`faults.rs`).
    fault: Option<FaultInjector>,
    /// Samples of reference preview per joint (a controller's valve compensation).
    preview: [usize; MAX_JOINTS],
}

impl ArmLoop {
    /// Logs `s` and decides whether the run goes on: not once the state stops being finite
    /// or a joint's error passes `abort_error` (the run has gone unstable).
    fn record(&mut self, s: ArmSample) -> bool {
        let k = self.log.len();
        for i in 0..self.plant.joints() {
            if let Some(t) = s.transition[i] {
                self.transitions.push((i, k, t));
            }
        }
        for i in 0..self.plant.joints() {
            let (q, v) = (s.joint[i].angle, s.joint[i].velocity);
            let error = (q - s.reference[i].position).abs();
            let name = &self.names[i];
            if !q.is_finite() || !v.is_finite() {
                self.stopped = Some(format!("joint {name} state not finite at period {k}"));
            } else if error > self.abort_error {
                self.stopped = Some(format!(
                    "joint {name} error {:.1} deg passed abort_error {:.1} deg at period {k}",
                    error.to_degrees(), self.abort_error.to_degrees()
                ));
            }
            if self.stopped.is_some() {
                break;
            }
        }
        self.log.push(s);
        self.stopped.is_none()
    }

    /// The references the controllers get at period `k`: each joint's `preview` samples
    /// ahead, held at the last sample (the errors stay measured against `reference[k]`).
    fn controller_reference(&self, k: usize) -> [Reference; MAX_JOINTS] {
        let last = self.reference.len() - 1;
        core::array::from_fn(|i| self.reference[(k + self.preview[i]).min(last)][i])
    }

    /// Period `k` of the loop under `dynamics`, through the fault injector if there is one
    /// (set to the period's time first); the sample with the reference of period `k`.
    #[inline]
    fn period_at(&mut self, k: usize, dynamics: &Dynamics) -> ArmSample {
        let t = k as f64 * self.plant.period();
        let r = self.controller_reference(k);
        let mut s = match &mut self.fault {
            Some(f) => {
                f.at(t);
                self.plant.period_step_with(&mut self.state, &self.controllers, &mut self.controller_states, &self.supervisors, &mut self.supervisor_states, &r, dynamics, t, f)
            }
            None => self.plant.period_step(&mut self.state, &self.controllers, &mut self.controller_states, &self.supervisors, &mut self.supervisor_states, &r, dynamics, t),
        };
        s.reference = self.reference[k];
        s
    }
}

const ARM_COLUMNS: [&str; 21] = [
    "reference", "reference_velocity", "reference_acceleration", "measured", "angle", "velocity",
    "command", "voltage_left", "voltage_right", "pressure_left", "pressure_right", "torque",
    "disturbance", "proxy", "sliding", "velocity_estimate", "coupling", "safety_mode",
    "gauge_left", "gauge_right", "seen_reference",
];

fn column(s: &ArmSample, c: usize, i: usize) -> f64 {
    let o = |v: Option<f64>| v.unwrap_or(f64::NAN);
    let t = &s.terms[i];
    match c {
        0 => s.reference[i].position,
        1 => s.reference[i].velocity,
        2 => s.reference[i].acceleration,
        3 => s.measured[i],
        4 => s.joint[i].angle,
        5 => s.joint[i].velocity,
        6 => s.command[i],
        7 => s.actuation[i].voltages[0],
        8 => s.actuation[i].voltages[1],
        9 => s.actuation[i].pressures[0],
        10 => s.actuation[i].pressures[1],
        11 => s.torque[i],
        12 => o(t.disturbance),
        13 => o(t.proxy),
        14 => o(t.sliding),
        15 => o(t.velocity_estimate),
        16 => o(t.coupling),
        17 => s.mode[i].code() as f64,
        18 => s.gauges[i][0],
        19 => s.gauges[i][1],
        _ => s.seen[i],
    }
}


/// The simulator's `n` joint states from `qpos`, `qvel` (None if any is not finite), and the
/// `n`-entry torque output; errors when any of the three is shorter than `n`.
fn external_io<'a>(q: &[f64], v: &[f64], out: &'a mut [f64], n: usize) -> PyResult<(Option<[JointState; MAX_JOINTS]>, &'a mut [f64])> {
    if q.len() < n || v.len() < n || out.len() < n {
        return Err(PyValueError::new_err(format!("qpos, qvel and torque need {n} entries each")));
    }
    Ok((joint_states(q, v, n), &mut out[..n]))
}

/// The first `n` joint states of `qpos`, `qvel` (at least `n` entries each), or None if any is
/// not finite.
pub(crate) fn joint_states(q: &[f64], v: &[f64], n: usize) -> Option<[JointState; MAX_JOINTS]> {
    let finite = q[..n].iter().chain(&v[..n]).all(|x| x.is_finite());
    finite.then(|| core::array::from_fn(|i| if i < n { JointState { angle: q[i], velocity: v[i] } } else { JointState::default() }))
}

impl ArmLoop {
    /// Number of joints.
    pub(crate) fn joints(&self) -> usize {
        self.plant.joints()
    }

    /// Controller period T, s.
    pub(crate) fn period(&self) -> f64 {
        self.plant.period()
    }

    /// One period at the simulator's joint `states` (None: not finite), the torques into
    /// `out` (one per joint); what `step_external` does after reading its arrays.
    pub(crate) fn external_period(&mut self, states: Option<[JointState; MAX_JOINTS]>, out: &mut [f64]) -> bool {
        let k = self.log.len();
        if states.is_none() && self.stopped.is_none() {
            self.stopped = Some(format!("simulator state not finite at period {k}"));
        }
        let running = k < self.reference.len() && self.stopped.is_none();
        let Some(states) = states.filter(|_| running) else {
            out.fill(0.0);
            return false;
        };
        let s = self.period_at(k, &Dynamics::External(states));
        out.copy_from_slice(&s.torque[..out.len()]);
        if !self.record(s) {
            out.fill(0.0);
        }
        true
    }

    /// One further sub-step at the simulator's joint `states`, the torques into `out`; what
    /// `substep_external` does after reading its arrays.
    pub(crate) fn external_substep_at(&mut self, states: Option<[JointState; MAX_JOINTS]>, out: &mut [f64]) {
        match (states, &self.stopped) {
            (Some(states), None) => {
                let t = match &mut self.fault {
                    Some(f) => self.plant.external_substep_with(&mut self.state, &states, f),
                    None => self.plant.external_substep(&mut self.state, &states),
                };
                out.copy_from_slice(&t[..out.len()])
            }
            _ => out.fill(0.0),
        }
    }
}

#[pymethods]
impl ArmLoop {
    #[new]
    #[pyo3(signature = (plant, controllers, supervisors, reference, initial_angles, seed=0, abort_error=f64::INFINITY, names=None, fault=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        plant: &ArmPlant,
        controllers: Vec<PyRef<'_, JointController>>,
        supervisors: Vec<PyRef<'_, Supervisor>>,
        reference: PyReadonlyArray3<'_, f64>,
        initial_angles: Vec<f64>,
        seed: u64,
        abort_error: f64,
        names: Option<Vec<String>>,
        fault: Option<PyRef<'_, Fault>>,
    ) -> PyResult<Self> {
        let fault = fault.map(|f| faults::injector(&f, &plant.0)).transpose()?;
        if abort_error.is_nan() || abort_error <= 0.0 {
            return Err(PyValueError::new_err(format!("abort_error = {abort_error}: must be > 0 rad (inf to never abort)")));
        }
        let n = plant.0.joints();
        if controllers.len() != n {
            return Err(PyValueError::new_err(format!("controllers: expected {n} (one per joint), got {}", controllers.len())));
        }
        if supervisors.len() != n {
            return Err(PyValueError::new_err(format!("supervisors: expected {n} (one per joint), got {}", supervisors.len())));
        }
        let sups: [SupervisorParams; MAX_JOINTS] = core::array::from_fn(|i| supervisors[if i < n { i } else { 0 }].0);
        if let Err(e) = plant.0.check_supervisors(&sups) {
            return Err(PyValueError::new_err(format!("supervisors[{}]: a pair's supervisor for a pair, a motor's for a motor ({})", e.value, e.name)));
        }
        let r = reference.as_array();
        if r.shape()[1] != n || r.shape()[2] != 3 {
            return Err(PyValueError::new_err(format!("reference: expected (N, {n}, 3), got {:?}", r.shape())));
        }
        if let Some(v) = r.iter().find(|v| !v.is_finite()) {
            return Err(PyValueError::new_err(format!("reference must be finite; found {v}")));
        }
        let names = names.unwrap_or_else(|| (1..=n).map(|i| i.to_string()).collect());
        if names.len() != n {
            return Err(PyValueError::new_err(format!("names: expected {n} (one per joint), got {}", names.len())));
        }
        let q0 = padded("initial_angles", &initial_angles, n)?;
        let reference: Vec<[Reference; MAX_JOINTS]> = (0..r.shape()[0])
            .map(|k| core::array::from_fn(|i| if i < n { Reference { position: r[[k, i, 0]], velocity: r[[k, i, 1]], acceleration: r[[k, i, 2]] } } else { Reference::hold(0.0) }))
            .collect();
        // Unused slots repeat the first controller; the plant never steps them.
        let ctrls: [CoreController; MAX_JOINTS] = core::array::from_fn(|i| controllers[if i < n { i } else { 0 }].params);
        let state = plant.0.initial_state(&q0, seed);
        Ok(ArmLoop {
            plant: plant.0,
            supervisor_states: plant.0.supervisor_states(&state, &sups),
            supervisors: sups,
            transitions: Vec::new(),
            state,
            controller_states: core::array::from_fn(|i| ctrls[i].initial_state(q0[i])),
            controllers: ctrls,
            log: Vec::with_capacity(reference.len()),
            reference,
            abort_error,
            stopped: None,
            names,
            fault,
            preview: core::array::from_fn(|i| if i < n { ctrls[i].preview_samples() } else { 0 }),
        })
    }

    /// Why the run stopped early (non-finite state, or a joint's error past `abort_error`),
    /// or None while it has not.
    #[getter]
    fn stopped(&self) -> Option<String> {
        self.stopped.clone()
    }

    /// Periods run so far.
    #[getter]
    fn steps(&self) -> usize {
        self.log.len()
    }

    /// Each joint's model-consistency record (`safety/consistency.rs`): the largest |residual|
    /// over its limit once the supervisor's observer had settled (a trip needs 1 for the
    /// persistence), 0 before, NaN for a joint without a monitor.
    fn consistency_peaks(&self) -> Vec<f64> {
        (0..self.joints())
            .map(|i| if self.supervisors[i].consistency_monitor().is_some() { self.supervisor_states[i].consistency.peak } else { f64::NAN })
            .collect()
    }

    /// Every supervisor transition so far, in order: dicts of joint (name), period, time (s),
    /// from, to and reason.
    fn transitions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for (i, k, t) in &self.transitions {
            let d = transition_dict(py, t)?;
            d.set_item("joint", &self.names[*i])?;
            d.set_item("period", *k)?;
            list.append(d)?;
        }
        Ok(list)
    }

    /// One period against an external simulator: reads the joint angles `qpos` and
    /// velocities `qvel` (one per joint), writes the actuator torques (N m) into `torque`. Returns
    /// False, writing zero torque, once the reference is used up, the state is not finite or
    /// the run has been stopped (see `stopped`).
    fn step_external(&mut self, qpos: PyReadonlyArray1<'_, f64>, qvel: PyReadonlyArray1<'_, f64>, mut torque: PyReadwriteArray1<'_, f64>) -> PyResult<bool> {
        let (states, out) = external_io(qpos.as_slice()?, qvel.as_slice()?, torque.as_slice_mut()?, self.plant.joints())?;
        Ok(self.external_period(states, out))
    }

    /// One further sub-step of the current period against the external simulator (call it
    /// `substeps - 1` times after `step_external`, each followed by a simulator step of
    /// `period / substeps`): writes the actuator torques at `qpos`, `qvel` into `torque`.
    fn substep_external(&mut self, qpos: PyReadonlyArray1<'_, f64>, qvel: PyReadonlyArray1<'_, f64>, mut torque: PyReadwriteArray1<'_, f64>) -> PyResult<()> {
        let (states, out) = external_io(qpos.as_slice()?, qvel.as_slice()?, torque.as_slice_mut()?, self.plant.joints())?;
        self.external_substep_at(states, out);
        Ok(())
    }

    /// Up to `periods` periods on MuJoCo's `model`, `data` (`mujoco.MjModel`, `mujoco.MjData`,
    /// timestep T / `substeps`) in Rust with the GIL released, calling the `mj_step` at address
    /// `mj_step` (the wheel's own `libmujoco`, see `pneumarm.plants.mj_step_address`): per period
    /// `step_external` and a step, then `substeps - 1` times `substep_external` and a step.
    /// Stops when the loop does; between chunks of 1000 periods checks for Ctrl-C and calls
    /// `progress(periods_done)`. Returns the periods run in all. `mj_step` must be that
    /// function's address (a wrong one crashes the interpreter).
    #[pyo3(signature = (model, data, periods, substeps, mj_step, progress=None))]
    #[allow(clippy::too_many_arguments)]
    fn run_mujoco(&mut self, py: Python<'_>, model: &Bound<'_, PyAny>, data: &Bound<'_, PyAny>, periods: usize, substeps: usize, mj_step: usize, progress: Option<&Bound<'_, PyAny>>) -> PyResult<usize> {
        crate::mujoco::run(self, py, model, data, periods, substeps, mj_step, progress)?;
        Ok(self.log.len())
    }

    /// The remaining periods on the decoupled plant with `disturbance` (N, n) torques (N m)
    /// acting on the joints. Returns the periods run in all; stops early as `stopped` says.
    /// Releases the GIL.
    fn run_decoupled(&mut self, py: Python<'_>, disturbance: PyReadonlyArray2<'_, f64>) -> PyResult<usize> {
        let d = disturbance.as_array();
        let n = self.plant.joints();
        if d.shape() != [self.reference.len(), n] {
            return Err(PyValueError::new_err(format!("disturbance: expected ({}, {n}), got {:?}", self.reference.len(), d.shape())));
        }
        if let Some(v) = d.iter().find(|v| !v.is_finite()) {
            return Err(PyValueError::new_err(format!("disturbance must be finite; found {v}")));
        }
        if self.fault.is_some_and(|f| f.fault().acts_on_actuator()) {
            return Err(PyValueError::new_err("a valve, supply, muscle or hold fault needs the external (MuJoCo) dynamics: the decoupled plant advances valves and joint in one call"));
        }
        let d: Vec<[f64; MAX_JOINTS]> = d.rows().into_iter().map(|r| core::array::from_fn(|i| if i < n { r[i] } else { 0.0 })).collect();
        py.detach(|| {
            // `d` has one row per period of the reference (checked above).
            for (k, disturbance) in d.iter().enumerate().skip(self.log.len()) {
                if self.stopped.is_some() {
                    break;
                }
                let s = self.period_at(k, &Dynamics::Decoupled(*disturbance));
                self.record(s);
            }
        });
        Ok(self.log.len())
    }

    /// Every logged period as a dict of (K, n) arrays: reference (θ_d, θ̇_d, θ̈_d), measured,
    /// true angle and velocity, command, valve voltages and pressures (motor: voltage, 0),
    /// torque (actuator torque, or the disturbance on the decoupled plant), the
    /// controller terms (NaN where a controller has none) and `safety_mode`, each supervisor's
    /// mode code (0 starting, 1 running, 2 holding, 3 safe_stop), and `gauge_left`,
    /// `gauge_right`: the pressure gauges' readings (Pa; NaN without gauges), and
    /// `seen_reference`: the reference position each controller saw (rad; the reference's
    /// unless a contact reaction yields).
    fn results<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let (periods, n) = (self.log.len(), self.plant.joints());
        for (c, name) in ARM_COLUMNS.iter().enumerate() {
            let mut a = numpy::ndarray::Array2::<f64>::zeros((periods, n));
            for (k, s) in self.log.iter().enumerate() {
                for i in 0..n {
                    a[[k, i]] = column(s, c, i);
                }
            }
            d.set_item(*name, a.into_pyarray(py))?;
        }
        Ok(d)
    }
}


/// A single PMA joint with a valve per muscle and an encoder, stepped at `period` with
/// `substeps`.
#[pyclass(frozen, module = "pneumarm._core")]
pub(crate) struct PmaJointPlant(pub(crate) CorePlant);

const COLUMNS: [&str; 18] = [
    "time", "reference", "reference_velocity", "reference_acceleration", "measured", "angle",
    "velocity", "command", "voltage_left", "voltage_right", "pressure_left", "pressure_right",
    "proxy", "disturbance", "velocity_estimate", "sliding", "coupling", "external_torque",
];

fn row(s: &Sample, load: f64) -> [f64; 18] {
    let o = |v: Option<f64>| v.unwrap_or(f64::NAN);
    [
        s.time, s.reference.position, s.reference.velocity, s.reference.acceleration, s.measured,
        s.joint.angle, s.joint.velocity, s.command, s.actuation.voltages[0], s.actuation.voltages[1],
        s.actuation.pressures[0], s.actuation.pressures[1], o(s.terms.proxy), o(s.terms.disturbance),
        o(s.terms.velocity_estimate), o(s.terms.sliding), o(s.terms.coupling), load,
    ]
}

#[pymethods]
impl PmaJointPlant {
    #[new]
    #[pyo3(signature = (joint, left_valve, right_valve, counts_per_revolution, noise_std, period, substeps, pressure_sensors=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        joint: &AntagonisticJoint,
        left_valve: &Valve,
        right_valve: &Valve,
        counts_per_revolution: u32,
        noise_std: f64,
        period: f64,
        substeps: u32,
        pressure_sensors: Option<(PyRef<'_, PressureSensor>, PyRef<'_, PressureSensor>)>,
    ) -> PyResult<Self> {
        let encoder = EncoderParams::new(counts_per_revolution, noise_std).map_err(err)?;
        let plant = CorePlant::with_valves(joint.0, left_valve.0, right_valve.0, encoder, period, substeps).map_err(err)?;
        match pressure_sensors {
            Some((l, r)) => plant.with_pressure_sensors(l.0, r.0).map(PmaJointPlant).map_err(err),
            None => Ok(PmaJointPlant(plant)),
        }
    }

    /// Whether the plant has pressure gauges on its muscles.
    #[getter]
    fn has_pressure_sensors(&self) -> bool {
        self.0.pressure_sensors().is_some()
    }

    /// Valve voltages (V_L, V_R) for a pressure difference (Pa).
    fn voltages(&self, pressure_difference: f64) -> (f64, f64) {
        let v = self.0.voltages(pressure_difference);
        (v[0], v[1])
    }

    /// Closed loop: `reference` is (N, 3) of (θ_d, θ̇_d, θ̈_d), `external_torque` (N,) in N m.
    /// The controller starts at rest at the first encoder reading of a joint at
    /// `initial_angle`. Returns a dict of equal-length arrays (columns of the run) and
    /// `completed` (periods run before any instability). Releases the GIL.
    #[pyo3(signature = (controller, reference, external_torque, seed=0, initial_angle=0.0))]
    fn simulate<'py>(
        &self,
        py: Python<'py>,
        controller: &JointController,
        reference: PyReadonlyArray2<'py, f64>,
        external_torque: PyReadonlyArray1<'py, f64>,
        seed: u64,
        initial_angle: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let r = reference.as_array();
        let load = external_torque.as_slice()?;
        if r.ncols() != 3 || r.nrows() != load.len() {
            return Err(PyValueError::new_err(format!(
                "reference must be (N, 3) and external_torque (N,); got {:?} and ({},)",
                r.shape(),
                load.len()
            )));
        }
        if let Some(v) = r.iter().chain(load).find(|v| !v.is_finite()) {
            return Err(PyValueError::new_err(format!("reference and external_torque must be finite; found {v}")));
        }
        let refs: Vec<Reference> = r
            .rows()
            .into_iter()
            .map(|row| Reference { position: row[0], velocity: row[1], acceleration: row[2] })
            .collect();
        let plant = self.0;
        let angle = finite("initial_angle", initial_angle)?;
        let c = controller.params;
        let (data, completed) = py.detach(|| {
            let mut ps = plant.initial_state(angle, seed);
            let mut cs = c.initial_state(angle);
            let mut data: Vec<[f64; 18]> = Vec::with_capacity(refs.len());
            let completed = run_closed_loop(&plant, &mut ps, &c, &mut cs, refs.len(), |k| refs[k], |k| load[k], |x| {
                let k = data.len();
                data.push(row(x, load[k]))
            });
            (data, completed)
        });
        let d = PyDict::new(py);
        for (j, name) in COLUMNS.iter().enumerate() {
            let col: Vec<f64> = data.iter().map(|r| r[j]).collect();
            d.set_item(*name, col.into_pyarray(py))?;
        }
        d.set_item("completed", completed)?;
        Ok(d)
    }
}
