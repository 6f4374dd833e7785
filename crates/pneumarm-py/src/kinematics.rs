//! Kinematics: the paper's 6R arm (closed-form IK), DH conversions and poses.

use core::f64::consts::PI;
use numpy::PyArrayMethods;
use numpy::PyUntypedArrayMethods;
use numpy::PyReadonlyArray2;
use numpy::ndarray::{ArrayView2, ArrayView3};
use pneumarm_core::MAX_JOINTS;
use pneumarm_core::kinematics::closed_form::Arm as CoreArm;
use pneumarm_core::kinematics::closed_form::IkResult;
use pneumarm_core::kinematics::closed_form::JOINTS;
use pneumarm_core::kinematics::closed_form::Pose;
use pneumarm_core::kinematics::dh::DhRow;
use pneumarm_core::kinematics::dh::StandardDhRow;
use pneumarm_core::kinematics::dh;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use rayon::prelude::*;

use crate::err;
use crate::finite;
use crate::PARALLEL_BATCH;

/// Poses per parallel task of [`Arm::forward_batch`].
const FK_TASK: usize = 4096;

/// `arm.forward_batch` compiled for the widest vectors this CPU has (AVX-512F, AVX2, or the
/// build's baseline): the core's batch kernel is always inlined, so each wrapper below is
/// the same arithmetic vectorised for its width, with the same results bit for bit (no FMA
/// contraction: Rust never fuses `a * b + c`).
fn forward_batch_widest(arm: &CoreArm, q: &[[f64; JOINTS]], out: &mut [[f64; 16]]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F, checked on the line above.
            return unsafe { forward_batch_avx512(arm, q, out) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked on the line above.
            return unsafe { forward_batch_avx2(arm, q, out) };
        }
    }
    arm.forward_batch(q, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn forward_batch_avx512(arm: &CoreArm, q: &[[f64; JOINTS]], out: &mut [[f64; 16]]) {
    arm.forward_batch(q, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn forward_batch_avx2(arm: &CoreArm, q: &[[f64; JOINTS]], out: &mut [[f64; 16]]) {
    arm.forward_batch(q, out)
}

/// The 6-DOF arm's modified-DH chain (Table 1 with the offsets that match Eq. 6).
#[pyclass(frozen, module = "pneumarm._core")]
pub(crate) struct Arm(CoreArm);


fn angles(q: Vec<f64>) -> PyResult<[f64; JOINTS]> {
    let q: [f64; JOINTS] = q
        .try_into()
        .map_err(|v: Vec<f64>| PyValueError::new_err(format!("expected {JOINTS} joint angles, got {}", v.len())))?;
    for (i, v) in q.iter().enumerate() {
        finite(&format!("angle[{i}]"), *v)?;
    }
    Ok(q)
}

/// An (N, n) batch of joint angles (rad) checked: `n` columns, every angle finite.
pub(crate) fn check_angle_batch(q: &ArrayView2<'_, f64>, n: usize) -> PyResult<()> {
    if q.ncols() != n {
        return Err(PyValueError::new_err(format!("expected an (N, {n}) array, got {:?}", q.shape())));
    }
    if let Some(v) = q.iter().find(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!("joint angles must be finite; found {v}")));
    }
    Ok(())
}

/// An (N, 4, 4) batch of poses checked: that shape, every entry finite.
pub(crate) fn check_pose_batch(p: &ArrayView3<'_, f64>) -> PyResult<()> {
    if p.shape()[1..] != [4, 4] {
        return Err(PyValueError::new_err(format!("expected an (N, 4, 4) array of poses, got {:?}", p.shape())));
    }
    if let Some(v) = p.iter().find(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!("poses must be finite; found {v}")));
    }
    Ok(())
}

pub(crate) fn matrix(p: &Pose) -> [[f64; 4]; 4] {
    let r = &p.r;
    [[r[0][0], r[0][1], r[0][2], p.p[0]], [r[1][0], r[1][1], r[1][2], p.p[1]], [r[2][0], r[2][1], r[2][2], p.p[2]], [0.0, 0.0, 0.0, 1.0]]
}

fn pose_of(pose: [[f64; 4]; 4]) -> PyResult<Pose> {
    for v in pose.iter().flatten() {
        finite("pose", *v)?;
    }
    Ok(Pose {
        r: [[pose[0][0], pose[0][1], pose[0][2]], [pose[1][0], pose[1][1], pose[1][2]], [pose[2][0], pose[2][1], pose[2][2]]],
        p: [pose[0][3], pose[1][3], pose[2][3]],
    })
}

fn ik_dict<'py>(py: Python<'py>, result: IkResult) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    match result {
        IkResult::Unreachable { distance } => {
            d.set_item("reachable", false)?;
            d.set_item("distance", distance)?;
            d.set_item("solutions", Vec::<f64>::new())?;
        }
        IkResult::Solutions { solutions, count } => {
            d.set_item("reachable", true)?;
            d.set_item("distance", 0.0)?;
            let list = pyo3::types::PyList::empty(py);
            for s in &solutions[..count] {
                let e = PyDict::new(py);
                e.set_item("angles", s.angles.to_vec())?;
                e.set_item("within_limits", s.within_limits)?;
                e.set_item("wrist_singular", s.wrist_singular)?;
                list.append(e)?;
            }
            d.set_item("solutions", list)?;
        }
    }
    Ok(d)
}

#[pymethods]
impl Arm {
    /// Table 1 with link dimensions `d2`, `a2`, `d4` (m); `limits` is six (min, max) joint
    /// limits (rad), ±π each if omitted; `tool` an optional 4×4 pose after frame 6, to which
    /// `forward`, the Jacobians and `inverse` then refer.
    #[new]
    #[pyo3(signature = (d2, a2, d4, limits=None, tool=None))]
    fn new(d2: f64, a2: f64, d4: f64, limits: Option<Vec<(f64, f64)>>, tool: Option<[[f64; 4]; 4]>) -> PyResult<Self> {
        let mut arm = CoreArm::paper(d2, a2, d4).map_err(err)?;
        if let Some(l) = limits {
            let l: [(f64, f64); JOINTS] = l
                .try_into()
                .map_err(|v: Vec<(f64, f64)>| PyValueError::new_err(format!("limits: expected {JOINTS} (min, max) pairs, got {}", v.len())))?;
            arm = arm.with_limits(l).map_err(err)?;
        }
        if tool.is_some() {
            arm = arm.with_tool(crate::chain::tool_pose(tool)?).map_err(err)?;
        }
        Ok(Arm(arm))
    }

    /// Joint limits as six (min, max), rad.
    #[getter]
    fn limits(&self) -> Vec<(f64, f64)> {
        self.0.rows().iter().map(|r| (r.min, r.max)).collect()
    }

    /// Time derivative of the Jacobian at joint angles `q` and rates `qd` (analytic).
    fn jacobian_derivative(&self, q: Vec<f64>, qd: Vec<f64>) -> PyResult<[[f64; 6]; 6]> {
        Ok(self.0.jacobian_derivative(&angles(q)?, &angles(qd)?))
    }

    /// The within-limits IK branch for the 4×4 `pose` nearest to `seed` (angles wrapped),
    /// or None when the pose is unreachable or no branch is within the limits.
    fn nearest(&self, pose: [[f64; 4]; 4], seed: Vec<f64>) -> PyResult<Option<Vec<f64>>> {
        let seed = angles(seed)?;
        Ok(self.0.inverse(&pose_of(pose)?).nearest(&seed).map(|s| s.angles.to_vec()))
    }

    /// The within-limits position-IK branch (θ4..θ6 = 0) for wrist-centre `target` (m)
    /// nearest to `seed`, or None when unreachable or no branch is within the limits.
    fn nearest_position(&self, target: [f64; 3], seed: Vec<f64>) -> PyResult<Option<Vec<f64>>> {
        let seed = angles(seed)?;
        for v in target {
            finite("target", v)?;
        }
        Ok(self.0.inverse_position(target).nearest(&seed).map(|s| s.angles.to_vec()))
    }

    /// The chain as rows (alpha_{i-1}, a_{i-1}, d_i, offset, min, max), rad and m.
    fn dh_table(&self) -> Vec<[f64; 6]> {
        self.0.rows().iter().map(|r| [r.alpha, r.a, r.d, r.offset, r.min, r.max]).collect()
    }

    /// Tool pose 0T6 as a 4×4 nested list, for 6 joint angles (rad).
    fn forward(&self, q: Vec<f64>) -> PyResult<[[f64; 4]; 4]> {
        Ok(matrix(&self.0.forward(&angles(q)?)))
    }

    /// Every link frame 0T1 … 0T6.
    fn frames(&self, q: Vec<f64>) -> PyResult<Vec<[[f64; 4]; 4]>> {
        Ok(self.0.frames(&angles(q)?).iter().map(matrix).collect())
    }

    /// Tool poses for an (N, 6) array of angles, as an (N, 4, 4) array numpy allocated and
    /// owns (written in place: no Rust buffer that pays a page fault per 4 kB), or into
    /// `out`, a C-contiguous float64 (N, 4, 4) array that is then returned (no allocation:
    /// for repeated batches). The core's vectorised plane-rotation kernel, widest vectors of
    /// this CPU; equal bit for bit to `forward`. Releases the GIL and spreads large batches
    /// over all cores.
    #[pyo3(signature = (q, out=None))]
    fn forward_batch<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray2<'py, f64>,
        out: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
        let q = q.as_array();
        check_angle_batch(&q, JOINTS)?;
        let q = q.as_standard_layout();
        let (rows, _) = q.as_slice().expect("standard layout").as_chunks::<JOINTS>();
        let array = match out {
            Some(a) => {
                let wrong = |got: String| PyValueError::new_err(format!("out: expected a C-contiguous ({}, 4, 4) float64 array, got {got}", rows.len()));
                let a = a.cast_into::<numpy::PyArray3<f64>>().map_err(|e| {
                    let o = e.into_inner();
                    wrong(o.getattr("dtype").map(|d| format!("dtype {d}")).unwrap_or_else(|_| o.get_type().to_string()))
                })?;
                if a.shape() != [rows.len(), 4, 4] || !a.is_c_contiguous() {
                    return Err(wrong(format!("shape {:?}{}", a.shape(), if a.is_c_contiguous() { "" } else { ", not C-contiguous" })));
                }
                a
            }
            None => numpy::PyArray3::<f64>::zeros(py, [rows.len(), 4, 4], false),
        };
        let mut view = array.try_readwrite().map_err(|e| PyValueError::new_err(format!("out: {e}")))?;
        let out = view.as_slice_mut().expect("checked C-contiguous");
        let (out, _) = out.as_chunks_mut::<16>();
        let arm = self.0;
        py.detach(|| {
            if rows.len() >= PARALLEL_BATCH {
                out.par_chunks_mut(FK_TASK).zip(rows.par_chunks(FK_TASK)).for_each(|(o, q)| forward_batch_widest(&arm, q, o));
            } else {
                forward_batch_widest(&arm, rows, out);
            }
        });
        drop(view);
        Ok(array)
    }

    /// Geometric Jacobian 6×6 at the tool point (linear rows first).
    fn jacobian(&self, q: Vec<f64>) -> PyResult<[[f64; 6]; 6]> {
        Ok(self.0.jacobian(&angles(q)?))
    }

    /// Manipulability sqrt(det(J Jᵀ)) at `q`.
    fn manipulability(&self, q: Vec<f64>) -> PyResult<f64> {
        Ok(self.0.manipulability(&angles(q)?))
    }

    /// Whether `q` is singular: manipulability at most `tolerance`.
    #[pyo3(signature = (q, tolerance=1e-9))]
    fn is_singular(&self, q: Vec<f64>, tolerance: f64) -> PyResult<bool> {
        Ok(self.0.is_singular(&angles(q)?, finite("tolerance", tolerance)?))
    }

    /// All IK branches for a 4×4 target pose: a dict with `reachable`, `distance` (m outside
    /// the workspace, 0 if reachable) and `solutions` (angles, within_limits, wrist_singular).
    fn inverse<'py>(&self, py: Python<'py>, pose: [[f64; 4]; 4]) -> PyResult<Bound<'py, PyDict>> {
        ik_dict(py, self.0.inverse(&pose_of(pose)?))
    }

    /// Full IK of an (N, 4, 4) array of poses, GIL released, over all cores for large N,
    /// written straight into arrays numpy allocated and owns. Returns `angles` (N, 8, 6; zero past `count`), `count` (N,), `within_limits` and
    /// `wrist_singular` (N, 8) and `distance` (N,; > 0 where unreachable, then `count` = 0).
    fn inverse_batch<'py>(&self, py: Python<'py>, poses: numpy::PyReadonlyArray3<'py, f64>) -> PyResult<Bound<'py, PyDict>> {
        let p = poses.as_array();
        check_pose_batch(&p)?;
        let p = p.as_standard_layout();
        let (targets, _) = p.as_slice().expect("standard layout").as_chunks::<16>();
        let n = targets.len();
        let angles = numpy::PyArray3::<f64>::zeros(py, [n, 8, JOINTS], false);
        let count = numpy::PyArray1::<usize>::zeros(py, n, false);
        let within = numpy::PyArray2::<bool>::zeros(py, [n, 8], false);
        let singular = numpy::PyArray2::<bool>::zeros(py, [n, 8], false);
        let distance = numpy::PyArray1::<f64>::zeros(py, n, false);
        // SAFETY: the arrays were just created here; nothing else can view or borrow them yet.
        let (a, c, w, s, dist) = unsafe {
            let contiguous = "a new array is contiguous";
            (angles.as_slice_mut().expect(contiguous), count.as_slice_mut().expect(contiguous), within.as_slice_mut().expect(contiguous),
             singular.as_slice_mut().expect(contiguous), distance.as_slice_mut().expect(contiguous))
        };
        let arm = self.0;
        let solve = |m: &[f64; 16], a: &mut [f64], c: &mut usize, w: &mut [bool], s: &mut [bool], dist: &mut f64| {
            let target = Pose { r: core::array::from_fn(|i| core::array::from_fn(|j| m[4 * i + j])), p: [m[3], m[7], m[11]] };
            match arm.inverse(&target) {
                IkResult::Unreachable { distance } => *dist = distance,
                IkResult::Solutions { solutions, count } => {
                    for (k, sol) in solutions[..count].iter().enumerate() {
                        a[k * JOINTS..(k + 1) * JOINTS].copy_from_slice(&sol.angles);
                        w[k] = sol.within_limits;
                        s[k] = sol.wrist_singular;
                    }
                    *c = count;
                }
            }
        };
        py.detach(|| {
            if n >= PARALLEL_BATCH {
                targets.par_iter().zip(a.par_chunks_mut(8 * JOINTS)).zip(c.par_iter_mut()).zip(w.par_chunks_mut(8)).zip(s.par_chunks_mut(8)).zip(dist.par_iter_mut())
                    .for_each(|(((((m, a), c), w), s), d)| solve(m, a, c, w, s, d));
            } else {
                targets.iter().zip(a.chunks_mut(8 * JOINTS)).zip(c.iter_mut()).zip(w.chunks_mut(8)).zip(s.chunks_mut(8)).zip(dist.iter_mut())
                    .for_each(|(((((m, a), c), w), s), d)| solve(m, a, c, w, s, d));
            }
        });
        let d = PyDict::new(py);
        d.set_item("angles", angles)?;
        d.set_item("count", count)?;
        d.set_item("within_limits", within)?;
        d.set_item("wrist_singular", singular)?;
        d.set_item("distance", distance)?;
        Ok(d)
    }

    /// Position-only IK (θ1..θ3; θ4..θ6 = 0) for a wrist-centre `target` (m).
    fn inverse_position<'py>(&self, py: Python<'py>, target: [f64; 3]) -> PyResult<Bound<'py, PyDict>> {
        for v in target {
            finite("target", v)?;
        }
        ik_dict(py, self.0.inverse_position(target))
    }
}

type Row4 = [f64; 4];

/// 1 to `MAX_JOINTS` finite DH rows.
fn dh_rows(rows: Vec<Row4>, convention: &str) -> PyResult<Vec<Row4>> {
    if rows.is_empty() || rows.len() > MAX_JOINTS {
        return Err(PyValueError::new_err(format!("expected 1 to {MAX_JOINTS} {convention} DH rows, got {}", rows.len())));
    }
    for (i, r) in rows.iter().enumerate() {
        for v in r {
            finite(&format!("{convention} DH row {}", i + 1), *v)?;
        }
    }
    Ok(rows)
}

/// The 4×4 pose at `position` (m) with `R = Rz(yaw) Ry(pitch) Rx(roll)` (rad).
#[pyfunction]
pub(crate) fn pose_from_rpy(position: [f64; 3], roll: f64, pitch: f64, yaw: f64) -> PyResult<[[f64; 4]; 4]> {
    for (name, v) in [("x", position[0]), ("y", position[1]), ("z", position[2]), ("roll", roll), ("pitch", pitch), ("yaw", yaw)] {
        finite(name, v)?;
    }
    Ok(matrix(&Pose::from_rpy(position, roll, pitch, yaw)))
}

/// Modified-DH rows (alpha_{i-1}, a_{i-1}, d_i, offset) → (base 4×4, standard rows
/// (d_i, offset, a_i, alpha_i)) with `base · standard chain` = the modified chain.
#[pyfunction]
pub(crate) fn dh_to_standard(rows: Vec<Row4>) -> PyResult<([[f64; 4]; 4], Vec<Row4>)> {
    let rows: Vec<DhRow> = dh_rows(rows, "modified")?.into_iter().map(|[alpha, a, d, offset]| DhRow { alpha, a, d, offset, min: -PI, max: PI }).collect();
    let (base, standard) = dh::to_standard(&rows);
    Ok((matrix(&base), standard[..rows.len()].iter().map(|r| [r.d, r.offset, r.a, r.alpha]).collect()))
}

/// Standard-DH rows (d_i, offset, a_i, alpha_i) → (modified rows (alpha_{i-1}, a_{i-1}, d_i,
/// offset), tool 4×4) with `modified chain · tool` = the standard chain.
#[pyfunction]
pub(crate) fn dh_to_modified(rows: Vec<Row4>) -> PyResult<(Vec<Row4>, [[f64; 4]; 4])> {
    let rows: Vec<StandardDhRow> = dh_rows(rows, "standard")?.into_iter().map(|[d, offset, a, alpha]| StandardDhRow { d, offset, a, alpha, min: -PI, max: PI }).collect();
    let (modified, tool) = dh::to_modified(&rows);
    Ok((modified[..rows.len()].iter().map(|r| [r.alpha, r.a, r.d, r.offset]).collect(), matrix(&tool)))
}

