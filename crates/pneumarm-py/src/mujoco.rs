//! The MuJoCo closed loop in one native call: `ArmLoop.run_mujoco` steps the arm's loop and
//! MuJoCo's `mj_step` from Rust with the GIL released.
//!
//! MuJoCo is not linked at build time. Python hands over the address of `mj_step` in the
//! `libmujoco` the `mujoco` wheel has already loaded (found with `dlopen(RTLD_NOLOAD)`, so
//! never a second copy with its own globals), and this file reads the `mjModel*`/`mjData*`
//! addresses and the `qpos`, `qvel`, `qfrc_applied` arrays (numpy views into that `mjData`)
//! from the wheel's own objects. The only MuJoCo ABI relied on is `mj_step`'s signature,
//! `void mj_step(const mjModel*, mjData*)`, stable across MuJoCo releases; no struct layout is.
//! Why not a Rust binding crate of MuJoCo: it would link (or load) a second library, whose
//! `mjModel` need not match the one the wheel compiled.

use core::ffi::c_void;

use numpy::PyReadwriteArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::sim::{joint_states, ArmLoop};

/// Periods per native chunk: between chunks the call checks for Ctrl-C and reports progress
/// (about 10 ms of simulation on the 6-joint arm, so a Ctrl-C is seen at once).
const CHUNK: usize = 1000;

/// MuJoCo's `mj_step(const mjModel* m, mjData* d)`.
type MjStep = unsafe extern "C" fn(*const c_void, *mut c_void);

/// MuJoCo's `mj_step`, the `mjModel*`/`mjData*` addresses and the data's joint arrays, as
/// the native loops use them without the GIL: joint `i` is `qpos[i]`, `qvel[i]`, its torque
/// goes into `qfrc_applied[i]` (the chain the MJCF export writes: one hinge per joint, in
/// order). Built by [`MjHandles::new`] here and in `hil.rs`.
pub(crate) struct MjHandles {
    step: MjStep,
    model: *const c_void,
    data: *mut c_void,
    qpos: *const f64,
    qvel: *const f64,
    torque: *mut f64,
    /// Joints of the loop; each array has at least this many entries.
    joints: usize,
}

// SAFETY: the pointers are used by one thread at a time, while the caller keeps the Python
// objects that own the memory alive and their arrays borrowed ([`MjArrays`]).
unsafe impl Send for MjHandles {}

/// The data's `qpos`, `qvel`, `qfrc_applied`, borrowed writeable: kept by the caller for as
/// long as its [`MjHandles`] are used.
pub(crate) struct MjArrays<'py> {
    _qpos: PyReadwriteArray1<'py, f64>,
    _qvel: PyReadwriteArray1<'py, f64>,
    _torque: PyReadwriteArray1<'py, f64>,
}

impl MjHandles {
    /// Checks and takes `mj_step` (an address, nonzero), `model`'s and `data`'s addresses
    /// ([`address`]) and `data`'s joint arrays for `joints` joints ([`array`]), in that order.
    pub(crate) fn new<'py>(model: &Bound<'py, PyAny>, data: &Bound<'py, PyAny>, mj_step: usize, joints: usize)
                           -> PyResult<(Self, MjArrays<'py>)> {
        if mj_step == 0 {
            return Err(PyValueError::new_err("mj_step = 0: expected the address of MuJoCo's mj_step"));
        }
        let (model_at, data_at) = (address(model, "model")?, address(data, "data")?);
        let (mut qpos, mut qvel, mut torque) =
            (array(data, "qpos", joints)?, array(data, "qvel", joints)?, array(data, "qfrc_applied", joints)?);
        let handles = Self {
            // SAFETY: the caller vouches that `mj_step` is the address of MuJoCo's `mj_step`.
            step: unsafe { core::mem::transmute::<usize, MjStep>(mj_step) },
            model: model_at as *const c_void,
            data: data_at as *mut c_void,
            qpos: qpos.as_slice_mut()?.as_ptr(),
            qvel: qvel.as_slice_mut()?.as_ptr(),
            torque: torque.as_slice_mut()?.as_mut_ptr(),
            joints,
        };
        Ok((handles, MjArrays { _qpos: qpos, _qvel: qvel, _torque: torque }))
    }

    /// The first `joints` angles and velocities, as views that the caller drops before the
    /// next [`MjHandles::mj_step`] writes the same memory.
    ///
    /// # Safety
    /// The model, data and their arrays must still be alive.
    pub(crate) unsafe fn states(&self) -> (&[f64], &[f64]) {
        let n = self.joints;
        // SAFETY: the arrays have at least `n` entries (checked by `array`) and stay alive.
        unsafe { (core::slice::from_raw_parts(self.qpos, n), core::slice::from_raw_parts(self.qvel, n)) }
    }

    /// [`MjHandles::states`] and the first `joints` torque entries, to write.
    ///
    /// # Safety
    /// As for [`MjHandles::states`].
    pub(crate) unsafe fn views(&mut self) -> (&[f64], &[f64], &mut [f64]) {
        // SAFETY: as in `states`; `qfrc_applied` is a third array, apart from `qpos` and `qvel`.
        let torque = unsafe { core::slice::from_raw_parts_mut(self.torque, self.joints) };
        let (q, v) = unsafe { self.states() };
        (q, v, torque)
    }

    /// One `mj_step` of the model and data.
    ///
    /// # Safety
    /// The model and data must still be alive, and no view of the data's arrays held.
    pub(crate) unsafe fn mj_step(&self) {
        // SAFETY: `model`/`data` are a live pair and `step` is their library's `mj_step`.
        unsafe { (self.step)(self.model, self.data) };
    }

    /// One period: the loop's controllers at the current state, then `substeps` MuJoCo steps
    /// with the actuator torques recomputed before every one after the first. False once the
    /// loop has stopped (no step taken), as `step_external` returns.
    ///
    /// # Safety
    /// The pointers must be those of a live `mjModel`/`mjData` pair and its arrays.
    unsafe fn period(&mut self, lp: &mut ArmLoop, substeps: usize) -> bool {
        let n = self.joints;
        // Views are rebuilt for every call and dropped before `mj_step` writes the same memory.
        let (q, v, out) = unsafe { self.views() };
        if !lp.external_period(joint_states(q, v, n), out) {
            return false;
        }
        unsafe { self.mj_step() };
        for _ in 1..substeps {
            let (q, v, out) = unsafe { self.views() };
            lp.external_substep_at(joint_states(q, v, n), out);
            unsafe { self.mj_step() };
        }
        true
    }
}

/// A contiguous, writeable float64 array attribute `name` of `data` with at least `n` entries.
fn array<'py>(data: &Bound<'py, PyAny>, name: &str, n: usize) -> PyResult<PyReadwriteArray1<'py, f64>> {
    let a: PyReadwriteArray1<'py, f64> = data.getattr(name)?.extract()
        .map_err(|e| PyValueError::new_err(format!("data.{name}: expected a writeable float64 array ({e})")))?;
    let len = a.as_slice().map_err(|_| PyValueError::new_err(format!("data.{name}: must be contiguous")))?.len();
    if len < n {
        return Err(PyValueError::new_err(format!("data.{name}: the loop has {n} joints, the model {len} entries")));
    }
    Ok(a)
}

/// A nonzero address attribute `_address` of `obj` (MuJoCo's Python wrappers have one).
fn address(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<usize> {
    let a: usize = obj.getattr("_address").and_then(|a| a.extract())
        .map_err(|_| PyValueError::new_err(format!("{what}: expected a mujoco.Mj{} (with an _address)", if what == "model" { "Model" } else { "Data" })))?;
    if a == 0 {
        return Err(PyValueError::new_err(format!("{what}._address = 0: not a live MuJoCo object")));
    }
    Ok(a)
}

/// `ArmLoop.run_mujoco`: up to `periods` periods of `lp` on `model`, `data`, stopping when the
/// loop does (see `MjHandles::period`), GIL released within chunks of [`CHUNK`] periods.
#[allow(clippy::too_many_arguments)]
pub(crate) fn run(lp: &mut ArmLoop, py: Python<'_>, model: &Bound<'_, PyAny>, data: &Bound<'_, PyAny>, periods: usize,
                  substeps: usize, mj_step: usize, progress: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
    let (mut sim, _arrays) = MjHandles::new(model, data, mj_step, lp.joints())?;
    let period = lp.period();
    let dt: f64 = model.getattr("opt")?.getattr("timestep")?.extract()?;
    if substeps == 0 || ((dt * substeps as f64) - period).abs() > 1e-12 * period {
        return Err(PyValueError::new_err(format!(
            "substeps = {substeps}: MuJoCo's timestep {dt} s times substeps must be the loop's period {period} s")));
    }
    let mut done = 0;
    while done < periods {
        let chunk = CHUNK.min(periods - done);
        // SAFETY: `model` and `data` are borrowed for the whole call and their arrays held.
        let (ran, running) = py.detach(|| {
            let sim = &mut sim;
            let mut k = 0;
            while k < chunk && unsafe { sim.period(lp, substeps) } {
                k += 1;
            }
            (k, k == chunk)
        });
        done += ran;
        if let Some(p) = progress {
            p.call1((ran,))?;
        }
        if !running {
            break;
        }
        py.check_signals()?;
    }
    Ok(())
}
