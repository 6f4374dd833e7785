//! `pneumarm._core`: thin Python bindings of `pneumarm-core`.
//!
//! Objects hold validated Rust parameters (and, for controllers and observers, their state);
//! every `ParamError` becomes a `ValueError` naming the parameter, value and valid range.
//! Batch entry points (`Leso.run`, `PmaJointPlant.simulate`) release the GIL. One file per
//! core layer: `actuation`, `control`, `kinematics` (with `chain`), `sim`.

use numpy::PyArrayMethods;
use pneumarm_core::MAX_JOINTS;
use pneumarm_core::ParamError;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use rayon::prelude::*;

mod actuation;
mod chain;
mod control;
mod kinematics;
mod faults;
mod pressure;
mod safety;
mod sim;
mod mujoco;
mod hil;

pub(crate) fn err(e: ParamError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

pub(crate) fn finite(name: &str, v: f64) -> PyResult<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(PyValueError::new_err(format!("invalid {name} = {v}: must be finite")))
    }
}

/// `n` finite values into the front of a zero-padded `MAX_JOINTS` array.
pub(crate) fn padded(name: &str, a: &[f64], n: usize) -> PyResult<[f64; MAX_JOINTS]> {
    if a.len() != n {
        return Err(PyValueError::new_err(format!("{name}: expected {n} values, got {}", a.len())));
    }
    let mut v = [0.0; MAX_JOINTS];
    for (i, x) in a.iter().enumerate() {
        v[i] = finite(&format!("{name}[{i}]"), *x)?;
    }
    Ok(v)
}

/// Batches at least this large are split over threads (below it, thread start-up costs more).
pub(crate) const PARALLEL_BATCH: usize = 8192;

/// `f(row, out_chunk)` over `rows` with `width` outputs each, GIL released, over all cores
/// for batches of at least [`PARALLEL_BATCH`].
pub(crate) fn map_rows<T: Sync>(py: Python<'_>, rows: &[T], width: usize, f: impl Fn(&T, &mut [f64]) + Sync) -> Vec<f64> {
    py.detach(|| {
        let mut out = vec![0.0; rows.len() * width];
        fill_rows(&mut out, rows, width, &f);
        out
    })
}

/// Writes `f(row, chunk)` into each `width`-long chunk of `out`, over all cores for large batches.
fn fill_rows<T: Sync>(out: &mut [f64], rows: &[T], width: usize, f: &(impl Fn(&T, &mut [f64]) + Sync)) {
    if rows.len() >= PARALLEL_BATCH {
        out.par_chunks_mut(width).zip(rows.par_iter()).for_each(|(c, r)| f(r, c));
    } else {
        out.chunks_mut(width).zip(rows.iter()).for_each(|(c, r)| f(r, c));
    }
}

/// [`map_rows`] into a new (N, 4, 4) numpy array: the rows are written straight into memory
/// numpy allocated (and, past 4 MiB, asked the kernel to back with huge pages), not into a
/// Rust `Vec` that numpy then adopts, whose every 4 kB page faults on first write.
pub(crate) fn map_rows_to_poses<'py, T: Sync>(
    py: Python<'py>,
    rows: &[T],
    f: impl Fn(&T, &mut [f64]) + Sync,
) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
    let array = numpy::PyArray3::<f64>::zeros(py, [rows.len(), 4, 4], false);
    // SAFETY: the array was just created here; nothing else can view or borrow it yet.
    let out = unsafe { array.as_slice_mut() }.expect("a new array is contiguous");
    py.detach(|| fill_rows(out, rows, 16, &f));
    Ok(array)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("MAX_JOINTS", MAX_JOINTS)?;
    m.add_class::<actuation::Muscle>()?;
    m.add_class::<actuation::PairSide>()?;
    m.add_class::<actuation::AntagonisticJoint>()?;
    m.add_class::<actuation::Valve>()?;
    m.add_class::<control::Leso>()?;
    m.add_class::<control::JointController>()?;
    m.add_class::<sim::PmaJointPlant>()?;
    m.add_class::<kinematics::Arm>()?;
    m.add_class::<chain::Chain>()?;
    m.add_class::<sim::MotorJointPlant>()?;
    m.add_class::<sim::ArmPlant>()?;
    m.add_class::<sim::ArmLoop>()?;
    faults::register(m)?;
    pressure::register(m)?;
    m.add_class::<safety::Supervisor>()?;
    m.add_function(wrap_pyfunction!(control::leso_lyapunov, m)?)?;
    m.add_function(wrap_pyfunction!(hil::serve_mujoco, m)?)?;
    m.add_function(wrap_pyfunction!(kinematics::dh_to_standard, m)?)?;
    m.add_function(wrap_pyfunction!(kinematics::pose_from_rpy, m)?)?;
    m.add_function(wrap_pyfunction!(kinematics::dh_to_modified, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}

