//! `serve_mujoco`: the hardware-in-the-loop server of `pneumarm-rt` (its protocol, watchdog,
//! lossy mode and pacing, `pneumarm_rt::link::serve_link`) with the arm's rigid bodies in
//! MuJoCo: the wheel's `mj_step` (found as `mujoco.rs` finds it) behind
//! `pneumarm_rt::external::ExternalIo`, which adds the core's valves, muscles and motors.
//! The whole server runs in Rust with the GIL released; `pneumarm hil-server --plant mujoco`
//! calls it (docs/runtime.md).

use pneumarm_core::actuation::joint::JointState;
use pneumarm_core::MAX_JOINTS;
use pneumarm_rt::clock::with_stop_handlers;
use pneumarm_rt::external::{ExternalIo, Multibody};
use pneumarm_rt::link::{Lossy, ServerOptions};
use pneumarm_rt::spec::Spec;
use pneumarm_rt::udp;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use crate::mujoco::MjHandles;

/// MuJoCo's model and data as a [`Multibody`] (the joints of [`MjHandles`]).
impl Multibody for MjHandles {
    fn joints(&self, n: usize, out: &mut [JointState; MAX_JOINTS]) -> bool {
        // SAFETY: `serve_mujoco` holds the Python objects and their arrays while it serves.
        let (q, v) = unsafe { self.states() };
        for i in 0..n {
            out[i] = JointState { angle: q[i], velocity: v[i] };
        }
        q[..n].iter().chain(&v[..n]).all(|x| x.is_finite())
    }

    fn step(&mut self, n: usize, torques: &[f64; MAX_JOINTS]) {
        // SAFETY: as in `joints`; the views are dropped before `mj_step` writes the same memory.
        unsafe { self.views() }.2[..n].copy_from_slice(&torques[..n]);
        // SAFETY: as in `joints`.
        unsafe { self.mj_step() };
    }
}

fn rate(name: &str, v: f64) -> PyResult<f64> {
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(PyValueError::new_err(format!("--{name} {v}: expected a number in [0, 1]")))
    }
}

/// Serves the arm of the runtime spec at `spec` (its plant joints, initial angles, noise seed,
/// period and `[runtime]` watchdog and ramp) on UDP at `bind` (in lockstep with the runtime
/// if `lockstep`: `pneumarm_rt::link::ServerOptions::lockstep`), the rigid bodies in MuJoCo's
/// `model`/`data` (timestep = period / the spec's substeps; `data.qpos` at the spec's initial
/// angles) stepped through `mj_step` (its address). `ready(address)` is called once bound.
/// Returns the server's statistics as JSON (`pneumarm-rt hil-server --stats`'s fields, plus
/// `non_finite`: periods MuJoCo's state was not finite). SIGINT/SIGTERM end it cleanly.
#[pyfunction]
#[pyo3(signature = (spec, model, data, mj_step, bind, ready, *, duration=0.0, exit_on_stop=false, seed=0, drop=0.0, delay=0.0, delay_periods=3, duplicate=0.0, corrupt=0.0, cut_after=0.0, lockstep=false))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn serve_mujoco(
    py: Python<'_>,
    spec: &str,
    model: &Bound<'_, PyAny>,
    data: &Bound<'_, PyAny>,
    mj_step: usize,
    bind: &str,
    ready: Py<PyAny>,
    duration: f64,
    exit_on_stop: bool,
    seed: u64,
    drop: f64,
    delay: f64,
    delay_periods: u32,
    duplicate: f64,
    corrupt: f64,
    cut_after: f64,
    lockstep: bool,
) -> PyResult<String> {
    let text = std::fs::read_to_string(spec).map_err(|e| PyValueError::new_err(format!("spec {spec}: {e}")))?;
    let parsed = Spec::parse(&text).map_err(|e| PyValueError::new_err(format!("spec {spec}: {e}")))?;
    let arm = parsed.build().map_err(|e| PyValueError::new_err(format!("spec {spec}: {e}")))?;
    let (body, arrays) = MjHandles::new(model, data, mj_step, arm.n)?;
    let dt: f64 = model.getattr("opt")?.getattr("timestep")?.extract()?;
    let substeps = parsed.substeps;
    if ((dt * f64::from(substeps)) - arm.period).abs() > 1e-12 * arm.period {
        return Err(PyValueError::new_err(format!(
            "MuJoCo's timestep {dt} s times the spec's substeps {substeps} must be its period {} s", arm.period)));
    }
    if bind.parse::<std::net::SocketAddr>().is_err() {
        return Err(PyValueError::new_err(format!("--bind {bind}: expected IP:PORT, e.g. 127.0.0.1:47800")));
    }
    if !(duration.is_finite() && duration >= 0.0 && cut_after.is_finite() && cut_after >= 0.0) || delay_periods == 0 {
        return Err(PyValueError::new_err(format!(
            "duration {duration}, cut_after {cut_after}: expected finite s >= 0; delay_periods {delay_periods}: >= 1")));
    }
    let opts = ServerOptions {
        bind: bind.to_string(),
        period: arm.period,
        watchdog: arm.runtime.watchdog,
        ramp_time: arm.runtime.stop_ramp_time,
        lossy: Lossy { drop: rate("drop", drop)?, delay: rate("delay", delay)?, duplicate: rate("duplicate", duplicate)?, corrupt: rate("corrupt", corrupt)?, delay_periods, cut_after },
        seed,
        duration,
        exit_on_stop,
        lockstep,
    };
    if lockstep && !opts.lossy.is_lossless() {
        return Err(PyValueError::new_err(pneumarm_rt::link::LOCKSTEP_LOSSY));
    }
    let mut io = ExternalIo::new(arm.plant, &arm.initial_angles, arm.seed, body, substeps);
    let mut called: PyResult<()> = Ok(());
    let served = py.detach(|| {
        with_stop_handlers(|| {
            udp::serve(&mut io, &opts, |addr| {
                called = Python::attach(|py| ready.call1(py, (addr.to_string(),)).map(|_| ()));
            })
        })
    });
    core::mem::drop(arrays);   // borrowed until the server is done with their memory
    called?;
    let stats = served.map_err(|e| PyRuntimeError::new_err(e.0))?;
    let mut json = serde_json::to_value(stats).expect("stats serialise");
    json["non_finite"] = io.non_finite.into();
    Ok(json.to_string())
}
