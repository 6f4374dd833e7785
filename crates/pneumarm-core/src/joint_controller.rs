//! Any of the four joint controllers behind one type, so an arm can mix them per joint and a
//! runtime can choose them from a configuration file without generics or heap allocation.
//!
//! ```
//! use pneumarm_core::controller::{Controller, OutputLimits, Reference};
//! use pneumarm_core::joint_controller::JointController;
//! use pneumarm_core::pid::PidParams;
//! let pid = PidParams::new(2.0, 0.0, 0.0, 1e-3, 1e-3, OutputLimits::symmetric(1.0).unwrap()).unwrap();
//! let c = JointController::Pid(pid);
//! let mut s = c.initial_state(0.0);
//! assert_eq!(c.step(&mut s, &Reference::hold(0.25), 0.0), 0.5);
//! assert_eq!(c.name(), "pid");
//! ```

use crate::adrc::{AdrcParams, AdrcState};
use crate::controller::{Controller, OutputLimits, Reference, Terms};
use crate::npsmc::{NpsmcParams, NpsmcState};
use crate::pid::{PidParams, PidState};
use crate::psmc::{PsmcParams, PsmcState};

/// Parameters of one of the joint controllers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointController {
    /// PID with filtered derivative.
    Pid(PidParams),
    /// Kikuuwe's proxy-based sliding mode control.
    Psmc(PsmcParams),
    /// The paper's LESO-NPSMC (Eqs. 21-29).
    Npsmc(NpsmcParams),
    /// Linear ADRC.
    Adrc(AdrcParams),
}

/// State matching a [`JointController`] variant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointControllerState {
    /// PID state.
    Pid(PidState),
    /// PSMC state.
    Psmc(PsmcState),
    /// NPSMC state.
    Npsmc(NpsmcState),
    /// ADRC state.
    Adrc(AdrcState),
}

impl JointController {
    /// "pid", "psmc", "npsmc" or "adrc".
    pub fn name(&self) -> &'static str {
        match self {
            JointController::Pid(_) => "pid",
            JointController::Psmc(_) => "psmc",
            JointController::Npsmc(_) => "npsmc",
            JointController::Adrc(_) => "adrc",
        }
    }
}

impl Controller for JointController {
    type State = JointControllerState;

    fn initial_state(&self, measurement: f64) -> JointControllerState {
        match self {
            JointController::Pid(c) => JointControllerState::Pid(c.initial_state(measurement)),
            JointController::Psmc(c) => JointControllerState::Psmc(c.initial_state(measurement)),
            JointController::Npsmc(c) => JointControllerState::Npsmc(c.initial_state(measurement)),
            JointController::Adrc(c) => JointControllerState::Adrc(c.initial_state(measurement)),
        }
    }

    /// A state of another variant than `self` (a caller's mix-up) gives the neutral command.
    #[inline]
    fn step(&self, state: &mut JointControllerState, reference: &Reference, measurement: f64) -> f64 {
        match (self, state) {
            (JointController::Pid(c), JointControllerState::Pid(s)) => c.step(s, reference, measurement),
            (JointController::Psmc(c), JointControllerState::Psmc(s)) => c.step(s, reference, measurement),
            (JointController::Npsmc(c), JointControllerState::Npsmc(s)) => c.step(s, reference, measurement),
            (JointController::Adrc(c), JointControllerState::Adrc(s)) => c.step(s, reference, measurement),
            _ => self.limits().neutral(),
        }
    }

    fn terms(&self, state: &JointControllerState) -> Terms {
        match (self, state) {
            (JointController::Pid(c), JointControllerState::Pid(s)) => c.terms(s),
            (JointController::Psmc(c), JointControllerState::Psmc(s)) => c.terms(s),
            (JointController::Npsmc(c), JointControllerState::Npsmc(s)) => c.terms(s),
            (JointController::Adrc(c), JointControllerState::Adrc(s)) => c.terms(s),
            _ => Terms::default(),
        }
    }

    fn limits(&self) -> &OutputLimits {
        match self {
            JointController::Pid(c) => c.limits(),
            JointController::Psmc(c) => c.limits(),
            JointController::Npsmc(c) => c.limits(),
            JointController::Adrc(c) => c.limits(),
        }
    }
}
