//! Any of the four joint controllers behind one type, so an arm can mix them per joint and a
//! runtime can choose them from a configuration file without generics or heap allocation.
//!
//! ```
//! use pneumarm_core::control::controller::{Controller, OutputLimits, Reference};
//! use pneumarm_core::control::joint_controller::JointController;
//! use pneumarm_core::control::pid::PidParams;
//! let pid = PidParams::new(2.0, 0.0, 0.0, 1e-3, 1e-3, OutputLimits::symmetric(1.0).unwrap()).unwrap();
//! let c = JointController::Pid(pid);
//! let mut s = c.initial_state(0.0);
//! assert_eq!(c.step(&mut s, &Reference::hold(0.25), 0.0), 0.5);
//! assert_eq!(c.name(), "pid");
//! ```

use crate::control::adrc::{AdrcParams, AdrcState};
use crate::control::controller::{Controller, OutputLimits, Reference, Terms};
use crate::control::npsmc::{NpsmcParams, NpsmcState};
use crate::control::pid::{PidParams, PidState};
use crate::control::psmc::{PsmcParams, PsmcState};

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

    /// Samples of reference preview the loop should give this controller (valve compensation
    /// of NPSMC or ADRC, options.rs); 0 for the others.
    pub fn preview_samples(&self) -> usize {
        match self {
            JointController::Npsmc(c) => c.options().preview_samples(),
            JointController::Adrc(c) => c.options().preview_samples(),
            _ => 0,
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

    #[inline]
    fn applied(&self, state: &mut JointControllerState, command: f64) {
        match (self, state) {
            (JointController::Pid(c), JointControllerState::Pid(s)) => c.applied(s, command),
            (JointController::Psmc(c), JointControllerState::Psmc(s)) => c.applied(s, command),
            (JointController::Npsmc(c), JointControllerState::Npsmc(s)) => c.applied(s, command),
            (JointController::Adrc(c), JointControllerState::Adrc(s)) => c.applied(s, command),
            _ => {}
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::observer::LesoParams;

    fn all() -> [JointController; 4] {
        let l = OutputLimits::symmetric(10.0).unwrap();
        let leso = LesoParams::new(60.0, 2.0, 1e-3).unwrap();
        [
            JointController::Pid(PidParams::new(50.0, 20.0, 2.0, 2e-3, 1e-3, l).unwrap()),
            JointController::Psmc(PsmcParams::new(50.0, 10.0, 2.0, 0.1, 5.0, 1e-3, l).unwrap()),
            JointController::Npsmc(NpsmcParams::new(100.0, 20.0, 5.0, 10.0, leso, l).unwrap()),
            JointController::Adrc(AdrcParams::new(10.0, leso, l).unwrap()),
        ]
    }

    /// Through the enum, a 1e308 reading and ±1e300 references are rejected (neutral, state
    /// untouched) and the commands go on exactly as a fresh controller's; a state of another
    /// variant gives the neutral command and default terms. Kills a dispatch to the wrong arm.
    #[test]
    fn delegates_and_leaves_no_trace() {
        let controllers = all();
        for c in controllers {
            let (mut s, mut fresh) = (c.initial_state(0.0), c.initial_state(0.0));
            for k in 0..20 {
                let (r, y) = (Reference::hold(0.2), 0.01 * k as f64);
                let before = s;
                for (bad_r, bad_y) in [(1e300, y), (-1e300, y), (0.2, 1e308)] {
                    assert_eq!(c.step(&mut s, &Reference::hold(bad_r), bad_y), 0.0);
                }
                assert_eq!(s, before);
                assert_eq!(c.step(&mut s, &r, y), c.step(&mut fresh, &r, y), "{} step {k}", c.name());
            }
            assert_eq!(c.limits(), &OutputLimits::symmetric(10.0).unwrap());
            assert!(c.terms(&s) != Terms::default());
        }
        let mut wrong = controllers[1].initial_state(0.0);
        assert_eq!(controllers[0].step(&mut wrong, &Reference::hold(1.0), 0.0), 0.0);
        assert_eq!(controllers[0].terms(&wrong), Terms::default());
        let names = controllers.map(|c| c.name());
        assert_eq!(names, ["pid", "psmc", "npsmc", "adrc"]);
    }

    /// Through the enum each variant commands what its own controller commands, step for
    /// step (20 steps towards 0.2 rad from 0, readings creeping up), and not the neutral 0 a
    /// missing dispatch would give: each command is non-zero at a 0.2 rad error.
    #[test]
    fn each_variant_commands_as_its_own_controller() {
        fn same<C: Controller>(inner: &C, outer: &JointController) {
            let (mut si, mut so) = (inner.initial_state(0.0), outer.initial_state(0.0));
            for k in 0..20 {
                let (r, y) = (Reference::hold(0.2), 0.005 * k as f64);
                let u = inner.step(&mut si, &r, y);
                assert!(u != 0.0, "{} step {k}", outer.name());
                assert_eq!(outer.step(&mut so, &r, y), u, "{} step {k}", outer.name());
            }
        }
        for c in all() {
            match &c {
                JointController::Pid(p) => same(p, &c),
                JointController::Psmc(p) => same(p, &c),
                JointController::Npsmc(p) => same(p, &c),
                JointController::Adrc(p) => same(p, &c),
            }
        }
    }
}
