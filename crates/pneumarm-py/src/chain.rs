//! `Chain`: a general serial chain of revolute joints with numerical IK, with the method names
//! and return shapes of `Arm` so that either can drive the same Python code.

use core::f64::consts::PI;
use numpy::IntoPyArray;
use numpy::PyReadonlyArray2;
use numpy::PyReadonlyArray3;
use pneumarm_core::MAX_JOINTS;
use pneumarm_core::kinematics::chain::Chain as CoreChain;
use pneumarm_core::kinematics::chain::ChainIk;
use pneumarm_core::kinematics::chain::IkOptions;
use pneumarm_core::kinematics::closed_form::Pose;
use pneumarm_core::kinematics::dh::DhRow;
use pneumarm_core::kinematics::dh::StandardDhRow;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use pyo3::types::PyList;

use crate::err;
use crate::finite;
use crate::kinematics::{check_angle_batch, check_pose_batch, matrix};
use crate::map_rows;
use crate::map_rows_to_poses;
use crate::padded;

type Matrix = [[f64; 4]; 4];

/// A 4×4 list as a pose, leaving finiteness and orthonormality to the core (which names the
/// parameter); only the bottom row is checked here.
fn pose(name: &str, m: Matrix) -> PyResult<Pose> {
    if m[3] != [0.0, 0.0, 0.0, 1.0] {
        return Err(PyValueError::new_err(format!("invalid {name}: bottom row {:?} must be [0, 0, 0, 1]", m[3])));
    }
    Ok(Pose { r: core::array::from_fn(|i| core::array::from_fn(|j| m[i][j])), p: core::array::from_fn(|i| m[i][3]) })
}

/// The optional 4×4 `tool`, the identity if omitted.
pub(crate) fn tool_pose(tool: Option<Matrix>) -> PyResult<Pose> {
    tool.map_or(Ok(Pose::IDENTITY), |t| pose("tool", t))
}

/// `limits`, or ±π per joint; the count must match the rows.
fn limits_for(limits: Option<Vec<(f64, f64)>>, n: usize) -> PyResult<Vec<(f64, f64)>> {
    let limits = limits.unwrap_or_else(|| vec![(-PI, PI); n]);
    if limits.len() != n {
        return Err(PyValueError::new_err(format!("invalid limits: expected {n} (min, max) pairs, one per row, got {}", limits.len())));
    }
    Ok(limits)
}

/// A serial chain of 1 to 7 revolute joints: per joint a fixed parent-to-joint pose, then a
/// rotation about its z axis by `q + offset`; a fixed tool pose after the last joint. FK,
/// Jacobians and IK refer to the tool point. IK is numerical (damped least squares within
/// the limits, restarts): full pose for 6 or more joints, position for fewer.
#[pyclass(frozen, module = "pneumarm._core")]
pub(crate) struct Chain {
    chain: CoreChain,
    options: IkOptions,
}

impl Chain {
    fn of(chain: CoreChain) -> Self {
        Chain { chain, options: IkOptions::default() }
    }

    fn n(&self) -> usize {
        self.chain.joints()
    }

    fn angles(&self, name: &str, q: &[f64]) -> PyResult<[f64; MAX_JOINTS]> {
        padded(name, q, self.n())
    }

    /// `seed`, or the middle of every joint's range.
    fn seed(&self, seed: Option<Vec<f64>>) -> PyResult<[f64; MAX_JOINTS]> {
        match seed {
            Some(s) => self.angles("seed", &s),
            None => Ok(self.middle()),
        }
    }

    fn middle(&self) -> [f64; MAX_JOINTS] {
        let mut q = [0.0; MAX_JOINTS];
        for (v, (lo, hi)) in q.iter_mut().zip(self.chain.limits()) {
            *v = (lo + hi) / 2.0;
        }
        q
    }

    fn target(m: Matrix) -> PyResult<Pose> {
        for v in m.iter().flatten() {
            finite("pose", *v)?;
        }
        pose("pose", m)
    }

    fn point(target: [f64; 3]) -> PyResult<[f64; 3]> {
        for v in target {
            finite("target", v)?;
        }
        Ok(target)
    }

    fn rows(&self, m: [[f64; MAX_JOINTS]; 6]) -> Vec<Vec<f64>> {
        m.iter().map(|r| r[..self.n()].to_vec()).collect()
    }

    fn ik_dict<'py>(&self, py: Python<'py>, result: ChainIk) -> PyResult<Bound<'py, PyDict>> {
        let n = self.n();
        let d = PyDict::new(py);
        let solutions = PyList::empty(py);
        match result {
            ChainIk::Solved { angles, residual, iterations, restarts } => {
                let e = PyDict::new(py);
                e.set_item("angles", angles[..n].to_vec())?;
                e.set_item("within_limits", true)?;
                e.set_item("wrist_singular", false)?;
                solutions.append(e)?;
                d.set_item("reachable", true)?;
                d.set_item("distance", 0.0)?;
                d.set_item("residual", residual)?;
                d.set_item("iterations", iterations)?;
                d.set_item("restarts", restarts)?;
            }
            ChainIk::Unreachable { angles, residual, restarts } => {
                d.set_item("reachable", false)?;
                d.set_item("distance", residual)?;
                d.set_item("residual", residual)?;
                d.set_item("best_angles", angles[..n].to_vec())?;
                d.set_item("restarts", restarts)?;
            }
        }
        d.set_item("solutions", solutions)?;
        Ok(d)
    }
}

#[pymethods]
impl Chain {
    /// A chain from per-joint parent-to-joint 4×4 poses `fixed`, angle `offsets` (rad),
    /// `limits` [(min, max)] (rad) and an optional 4×4 `tool` pose after the last joint.
    #[new]
    #[pyo3(signature = (fixed, offsets, limits, tool=None))]
    fn new(fixed: Vec<Matrix>, offsets: Vec<f64>, limits: Vec<(f64, f64)>, tool: Option<Matrix>) -> PyResult<Self> {
        let fixed = fixed.into_iter().enumerate().map(|(i, m)| pose(&format!("fixed[{i}]"), m)).collect::<PyResult<Vec<_>>>()?;
        CoreChain::new(&fixed, &offsets, &limits, tool_pose(tool)?).map(Chain::of).map_err(err)
    }

    /// Modified-DH rows (alpha_{i-1}, a_{i-1}, d_i, offset) (rad, m), joint `limits`
    /// [(min, max)] (±π if omitted) and an optional 4×4 `tool`.
    #[staticmethod]
    #[pyo3(signature = (rows, limits=None, tool=None))]
    fn from_modified_dh(rows: Vec<[f64; 4]>, limits: Option<Vec<(f64, f64)>>, tool: Option<Matrix>) -> PyResult<Self> {
        let limits = limits_for(limits, rows.len())?;
        let rows: Vec<DhRow> = rows.iter().zip(&limits).map(|([alpha, a, d, offset], (min, max))| DhRow { alpha: *alpha, a: *a, d: *d, offset: *offset, min: *min, max: *max }).collect();
        CoreChain::from_modified_dh(&rows, tool_pose(tool)?).map(Chain::of).map_err(err)
    }

    /// Standard-DH rows (d_i, offset, a_i, alpha_i) (m, rad), joint `limits` [(min, max)]
    /// (±π if omitted) and an optional 4×4 `tool`.
    #[staticmethod]
    #[pyo3(signature = (rows, limits=None, tool=None))]
    fn from_standard_dh(rows: Vec<[f64; 4]>, limits: Option<Vec<(f64, f64)>>, tool: Option<Matrix>) -> PyResult<Self> {
        let limits = limits_for(limits, rows.len())?;
        let rows: Vec<StandardDhRow> = rows.iter().zip(&limits).map(|([d, offset, a, alpha], (min, max))| StandardDhRow { d: *d, offset: *offset, a: *a, alpha: *alpha, min: *min, max: *max }).collect();
        CoreChain::from_standard_dh(&rows, tool_pose(tool)?).map(Chain::of).map_err(err)
    }

    /// The same chain with other IK settings: tolerances (m, rad), steps per start, restarts
    /// after the seed, initial damping.
    #[pyo3(signature = (position_tolerance=1e-9, orientation_tolerance=1e-9, max_iterations=100, restarts=100, damping=1.0))]
    fn with_ik_options(&self, position_tolerance: f64, orientation_tolerance: f64, max_iterations: usize, restarts: usize, damping: f64) -> PyResult<Self> {
        let options = IkOptions::new(position_tolerance, orientation_tolerance, max_iterations, restarts, damping).map_err(err)?;
        Ok(Chain { chain: self.chain, options })
    }

    /// The IK settings as a dict.
    #[getter]
    fn ik_options<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let o = &self.options;
        let d = PyDict::new(py);
        d.set_item("position_tolerance", o.position_tolerance())?;
        d.set_item("orientation_tolerance", o.orientation_tolerance())?;
        d.set_item("max_iterations", o.max_iterations())?;
        d.set_item("restarts", o.restarts())?;
        d.set_item("damping", o.damping())?;
        Ok(d)
    }

    /// Number of joints.
    #[getter]
    fn joints(&self) -> usize {
        self.n()
    }

    /// Joint limits as (min, max) per joint, rad.
    #[getter]
    fn limits(&self) -> Vec<(f64, f64)> {
        self.chain.limits().to_vec()
    }

    /// Angle offsets, rad.
    #[getter]
    fn offsets(&self) -> Vec<f64> {
        self.chain.offsets().to_vec()
    }

    /// The fixed parent-to-joint poses, 4×4 each.
    #[getter]
    fn fixed(&self) -> Vec<Matrix> {
        self.chain.fixed().iter().map(matrix).collect()
    }

    /// The tool pose in the last joint's frame, 4×4.
    #[getter]
    fn tool(&self) -> Matrix {
        matrix(&self.chain.tool())
    }

    /// Tool pose as a 4×4 nested list, for the joint angles `q` (rad).
    fn forward(&self, q: Vec<f64>) -> PyResult<Matrix> {
        Ok(matrix(&self.chain.forward(&self.angles("q", &q)?)))
    }

    /// Every joint frame 0T1 … 0Tn (without the tool).
    fn frames(&self, q: Vec<f64>) -> PyResult<Vec<Matrix>> {
        Ok(self.chain.frames(&self.angles("q", &q)?)[..self.n()].iter().map(matrix).collect())
    }

    /// Tool poses for an (N, n) array of angles, as an (N, 4, 4) array. Releases the GIL and
    /// spreads large batches over all cores.
    fn forward_batch<'py>(&self, py: Python<'py>, q: PyReadonlyArray2<'py, f64>) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
        let q = q.as_array();
        let n = self.n();
        check_angle_batch(&q, n)?;
        let q = q.as_standard_layout();
        let rows: Vec<&[f64]> = q.as_slice().expect("standard layout").chunks(n).collect();
        let chain = self.chain;
        map_rows_to_poses(py, &rows, |r, chunk| chunk.copy_from_slice(matrix(&chain.forward(r)).as_flattened()))
    }

    /// Geometric Jacobian 6×n at the tool point (linear rows first).
    fn jacobian(&self, q: Vec<f64>) -> PyResult<Vec<Vec<f64>>> {
        Ok(self.rows(self.chain.jacobian(&self.angles("q", &q)?)))
    }

    /// Time derivative of the Jacobian at angles `q` and rates `qd` (analytic), 6×n.
    fn jacobian_derivative(&self, q: Vec<f64>, qd: Vec<f64>) -> PyResult<Vec<Vec<f64>>> {
        Ok(self.rows(self.chain.jacobian_derivative(&self.angles("q", &q)?, &self.angles("qd", &qd)?)))
    }

    /// Manipulability: sqrt(det(J Jᵀ)) for n ≥ 6; for fewer joints that of the linear part
    /// (sqrt(det(Jv Jvᵀ)) for n ≥ 3, sqrt(det(Jvᵀ Jv)) below).
    fn manipulability(&self, q: Vec<f64>) -> PyResult<f64> {
        Ok(self.chain.manipulability(&self.angles("q", &q)?))
    }

    /// Whether `q` is singular: manipulability at most `tolerance`.
    #[pyo3(signature = (q, tolerance=1e-9))]
    fn is_singular(&self, q: Vec<f64>, tolerance: f64) -> PyResult<bool> {
        Ok(self.chain.is_singular(&self.angles("q", &q)?, finite("tolerance", tolerance)?))
    }

    /// Numerical IK of a 4×4 target pose (position only for fewer than 6 joints) from `seed`
    /// (the middle of the limits if omitted), then deterministic restarts. A dict like
    /// `Arm.inverse`: `reachable`, `solutions` (one: angles, within_limits, wrist_singular),
    /// `distance` (the best residual when no solution was found, else 0), and `residual`,
    /// `iterations`, `restarts`; `best_angles` when unreachable. Unreachable means no
    /// solution found within the restarts, not a proven distance to the workspace.
    #[pyo3(signature = (pose, seed=None))]
    fn inverse<'py>(&self, py: Python<'py>, pose: Matrix, seed: Option<Vec<f64>>) -> PyResult<Bound<'py, PyDict>> {
        let target = Self::target(pose)?;
        let seed = self.seed(seed)?;
        let result = py.detach(|| self.chain.inverse(&target, &seed, &self.options));
        self.ik_dict(py, result)
    }

    /// Numerical IK of the tool position alone to `target` (m); the dict of `inverse`.
    #[pyo3(signature = (target, seed=None))]
    fn inverse_position<'py>(&self, py: Python<'py>, target: [f64; 3], seed: Option<Vec<f64>>) -> PyResult<Bound<'py, PyDict>> {
        let target = Self::point(target)?;
        let seed = self.seed(seed)?;
        let result = py.detach(|| self.chain.inverse_position(target, &seed, &self.options));
        self.ik_dict(py, result)
    }

    /// The IK solution for the 4×4 `pose` reached from `seed` alone, without restarts (for
    /// following a path sample by sample: it never jumps to another solution), or None.
    fn nearest(&self, py: Python<'_>, pose: Matrix, seed: Vec<f64>) -> PyResult<Option<Vec<f64>>> {
        let target = Self::target(pose)?;
        let seed = self.angles("seed", &seed)?;
        let (n, options) = (self.n(), self.options.from_seed_only());
        Ok(py.detach(|| self.chain.inverse(&target, &seed, &options)).solved().map(|q| q[..n].to_vec()))
    }

    /// The position-IK solution for `target` (m) reached from `seed` alone, or None.
    fn nearest_position(&self, py: Python<'_>, target: [f64; 3], seed: Vec<f64>) -> PyResult<Option<Vec<f64>>> {
        let target = Self::point(target)?;
        let seed = self.angles("seed", &seed)?;
        let (n, options) = (self.n(), self.options.from_seed_only());
        Ok(py.detach(|| self.chain.inverse_position(target, &seed, &options)).solved().map(|q| q[..n].to_vec()))
    }

    /// IK of an (N, 4, 4) array of poses from `seeds` (N, n) (the middle of the limits if
    /// omitted), GIL released, over all cores for large N. Shapes as `Arm.inverse_batch` with
    /// one branch: `angles` (N, 1, n; the best found where unsolved), `count` (N,; 1 solved,
    /// 0 not), `within_limits` and `wrist_singular` (N, 1), `distance` (N,; the best residual
    /// where unsolved), plus `residual`, `iterations` and `restarts` (N,).
    #[pyo3(signature = (poses, seeds=None))]
    fn inverse_batch<'py>(&self, py: Python<'py>, poses: PyReadonlyArray3<'py, f64>, seeds: Option<PyReadonlyArray2<'py, f64>>) -> PyResult<Bound<'py, PyDict>> {
        let p = poses.as_array();
        check_pose_batch(&p)?;
        let count = p.shape()[0];
        let n = self.n();
        let seeds: Vec<[f64; MAX_JOINTS]> = match seeds {
            None => vec![self.middle(); count],
            Some(s) => {
                let s = s.as_array();
                if s.shape() != [count, n] {
                    return Err(PyValueError::new_err(format!("invalid seeds: expected shape ({count}, {n}), got {:?}", s.shape())));
                }
                s.outer_iter().map(|r| self.angles("seeds", &r.to_vec())).collect::<PyResult<_>>()?
            }
        };
        let jobs: Vec<(Pose, [f64; MAX_JOINTS])> = p
            .outer_iter()
            .zip(seeds)
            .map(|(m, s)| (Pose { r: core::array::from_fn(|i| core::array::from_fn(|j| m[[i, j]])), p: core::array::from_fn(|i| m[[i, 3]]) }, s))
            .collect();
        let (chain, options) = (self.chain, self.options);
        let width = n + 4;
        let out = map_rows(py, &jobs, width, |(target, seed), c| {
            let (angles, solved, residual, iterations, restarts) = match chain.inverse(target, seed, &options) {
                ChainIk::Solved { angles, residual, iterations, restarts } => (angles, 1.0, residual, iterations, restarts),
                ChainIk::Unreachable { angles, residual, restarts } => (angles, 0.0, residual, 0, restarts),
            };
            c[..n].copy_from_slice(&angles[..n]);
            c[n..].copy_from_slice(&[solved, residual, iterations as f64, restarts as f64]);
        });
        let column = |k: usize| -> Vec<f64> { out.chunks(width).map(|c| c[k]).collect() };
        let solved: Vec<bool> = column(n).iter().map(|v| *v != 0.0).collect();
        let residual = column(n + 1);
        let d = PyDict::new(py);
        let angles: Vec<f64> = out.chunks(width).flat_map(|c| c[..n].iter().copied()).collect();
        d.set_item("angles", numpy::ndarray::Array3::from_shape_vec((count, 1, n), angles).expect("shape").into_pyarray(py))?;
        d.set_item("count", solved.iter().map(|s| *s as usize).collect::<Vec<_>>().into_pyarray(py))?;
        d.set_item("within_limits", numpy::ndarray::Array2::from_shape_vec((count, 1), solved.clone()).expect("shape").into_pyarray(py))?;
        d.set_item("wrist_singular", numpy::ndarray::Array2::from_elem((count, 1), false).into_pyarray(py))?;
        d.set_item("distance", residual.iter().zip(&solved).map(|(r, s)| if *s { 0.0 } else { *r }).collect::<Vec<_>>().into_pyarray(py))?;
        d.set_item("residual", residual.into_pyarray(py))?;
        d.set_item("iterations", column(n + 2).iter().map(|v| *v as usize).collect::<Vec<_>>().into_pyarray(py))?;
        d.set_item("restarts", column(n + 3).iter().map(|v| *v as usize).collect::<Vec<_>>().into_pyarray(py))?;
        Ok(d)
    }
}
