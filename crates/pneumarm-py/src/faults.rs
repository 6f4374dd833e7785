//! Fault injection for `ArmLoop` (core `sim::fault`): a `Fault` names what goes wrong, on which
//! joint, from when to when; `ArmLoop(..., fault=Fault(...))` applies it.

use crate::err;
use pneumarm_core::sim::arm::{ArmPlant, JointPlant};
use pneumarm_core::sim::fault::{Fault as CoreFault, FaultInjector, FaultKind, Side};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// The fault kinds by name, as `Fault(kind, ...)` takes them.
const KINDS: [&str; 12] = [
    "encoder_frozen", "encoder_dropped", "encoder_spike", "encoder_drift", "muscle_lost", "muscle_burst", "supply",
    "valve_stuck_open", "valve_stuck_closed", "hold", "stall", "jitter",
];

/// One joint's fault, active for `start <= t < end` (s). `kind`: encoder_frozen,
/// encoder_dropped (NaN readings), encoder_spike (`amplitude` rad every `every` periods),
/// encoder_drift (`rate` rad/s), muscle_lost (`side`'s muscle exerts no force: a broken
/// rope), muscle_burst (no force and its pressure at 0 Pa: a burst muscle),
/// supply (`fraction` of the supply pressure left), valve_stuck_open / valve_stuck_closed
/// (`side`'s valve), hold (an external spring-damper `stiffness` N m/rad, `damping`
/// N m s/rad holding the joint at `angle` rad), stall (no control period runs: the whole
/// loop; the watchdog sees the gap after it), jitter (each period's clock off by up to
/// `amplitude` s: the whole loop). `side` is "left" (P0 + ΔP) or "right".
#[pyclass(frozen, module = "pneumarm._core")]
pub(crate) struct Fault(pub(crate) CoreFault);

#[pymethods]
impl Fault {
    #[new]
    #[pyo3(signature = (kind, joint, start, end=f64::INFINITY, *, side="left", amplitude=0.0, every=1, rate=0.0, fraction=0.0, angle=0.0, stiffness=0.0, damping=0.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(kind: &str, joint: usize, start: f64, end: f64, side: &str, amplitude: f64, every: u32, rate: f64, fraction: f64, angle: f64, stiffness: f64, damping: f64) -> PyResult<Self> {
        let side = match side {
            "left" => Side::Left,
            "right" => Side::Right,
            _ => return Err(PyValueError::new_err(format!("side = {side:?}: expected \"left\" or \"right\""))),
        };
        let kind = match kind {
            "encoder_frozen" => FaultKind::EncoderFrozen,
            "encoder_dropped" => FaultKind::EncoderDropped,
            "encoder_spike" => FaultKind::EncoderSpike { amplitude, every },
            "encoder_drift" => FaultKind::EncoderDrift { rate },
            "muscle_lost" => FaultKind::MuscleLost(side),
            "muscle_burst" => FaultKind::MuscleBurst(side),
            "supply" => FaultKind::Supply { fraction },
            "valve_stuck_open" => FaultKind::ValveStuckOpen(side),
            "valve_stuck_closed" => FaultKind::ValveStuckClosed(side),
            "hold" => FaultKind::Hold { angle, stiffness, damping },
            "stall" => FaultKind::Stall,
            "jitter" => FaultKind::Jitter { amplitude },
            _ => return Err(PyValueError::new_err(format!("kind = {kind:?}: expected one of {}", KINDS.join(", ")))),
        };
        CoreFault::new(kind, joint, start, end).map(Fault).map_err(err)
    }

    /// The fault kinds `Fault` takes.
    #[classattr]
    fn kinds() -> Vec<&'static str> {
        KINDS.to_vec()
    }

    /// The joint's index.
    #[getter]
    fn joint(&self) -> usize {
        self.0.joint()
    }

    /// Whether it changes a valve or a torque (needs the external, MuJoCo, dynamics).
    #[getter]
    fn acts_on_actuator(&self) -> bool {
        self.0.acts_on_actuator()
    }
}

/// The injector of `fault` for `plant`: its joint exists, and a valve, supply or muscle
/// fault is on an antagonistic pair.
pub(crate) fn injector(fault: &Fault, plant: &ArmPlant) -> PyResult<FaultInjector> {
    let (f, n) = (fault.0, plant.joints());
    if f.joint() >= n {
        return Err(PyValueError::new_err(format!("fault joint = {}: the arm has joints 0 to {}", f.joint(), n - 1)));
    }
    let pair_only = matches!(f.kind(), FaultKind::MuscleLost(_) | FaultKind::MuscleBurst(_) | FaultKind::Supply { .. } | FaultKind::ValveStuckOpen(_) | FaultKind::ValveStuckClosed(_));
    if pair_only && matches!(plant.joint(f.joint()), JointPlant::Motor(_)) {
        return Err(PyValueError::new_err(format!("fault joint = {}: a motor joint has no muscles or valves", f.joint())));
    }
    Ok(FaultInjector::new(f))
}

/// Registers `Fault` in the extension module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Fault>()
}
