//! The options beyond the paper that a LESO-based controller (NPSMC, ADRC) can carry:
//! model feed-forward and b0 scheduling ([`crate::control::feedforward`]) and valve
//! compensation ([`crate::control::valve_compensation`]). All off ([`ControlOptions::NONE`])
//! the controllers are exactly the paper's (bit for bit: the hooks pass the command through).
//!
//! How they enter a law `u = (θ̈_d + v - x̂3) / b0 + g_s x̂1` (`v` the controller's own
//! feedback, `g_s` the spring compensation, observer.rs):
//! - **feed-forward**: `u = (v - x̂3) / b + g_s x̂1 + u_ff`, `u_ff = ΔP_model(θ_d, τ_ref) - g_s θ_d`
//!   (the spring compensation already gives `g_s θ_d` at the reference); the ff's torque makes
//!   θ̈_d on the model, so the law drops its own θ̈_d and the observer is told that the ff
//!   part of the command buys θ̈_d: it models `b u_fb + θ̈_d`, and `F̂` holds only the residual
//!   (the model's errors, coupling, load).
//! - **b0 scheduling**: `b = b0 ρ(θ, ΔP)` with ρ = [`PairModel::input_gain_ratio`] at the
//!   reading and the ΔP the valves hold (estimated: the commands through the model valve's
//!   lag); the observer models `b u_fb` the same way.
//! - **valve compensation**: the whole command passes the lead (the valve then acts on it
//!   `τ / τ_f` times faster) and the loop previews the reference
//!   ([`ControlOptions::preview_samples`]).
//!
//! The observer is fed what these imply (`w` below) instead of the command; it keeps its own
//! input model (the valve's delay and lag) and spring compensation:
//! `w = g_s x̂1 + ρ (sat(lead(u)) - g_s x̂1) - lead(ρ u_ff - θ̈_d / b0)`.
//!
//! ```
//! use pneumarm_core::control::options::ControlOptions;
//! assert!(!ControlOptions::NONE.is_active());
//! assert_eq!(ControlOptions::NONE.preview_samples(), 0);
//! ```

use crate::control::controller::{OutputLimits, Reference};
use crate::control::feedforward::PairModel;
use crate::control::valve_compensation::ValveCompensation;
use crate::error::ParamError;

/// Which options a controller carries, with the models they need.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOptions {
    model: Option<PairModel>,
    feedforward: bool,
    b0_schedule: bool,
    valve: Option<ValveCompensation>,
    /// `1 - e^{-T/τ}` of the model valve's lag: the pressure estimate's step.
    pressure_factor: f64,
}

/// The options' data: the observer's next input and the lead filters' low-passes.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct OptionsState {
    /// `w`: what the observer takes as the last input (module doc).
    pub observer_input: f64,
    /// Feed-forward ΔP of the last step, `u_ff` (command units).
    pub feedforward: f64,
    /// b0 ratio ρ of the last step.
    pub input_gain_ratio: f64,
    /// The ΔP the valves hold now, estimated: the commands through the model valve's lag.
    pub pressure_difference: f64,
    lead_command: f64,
    lead_known: f64,
}

/// What the options change in one step's law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shaping {
    /// θ̈_d, or 0 when the feed-forward supplies it.
    pub acceleration: f64,
    /// The b0 the law divides by.
    pub input_gain: f64,
    /// `u_ff`, added to the command.
    pub feedforward: f64,
    ratio: f64,
    known_acceleration: f64,
}

impl ControlOptions {
    /// No options: the paper's controller.
    pub const NONE: ControlOptions = ControlOptions { model: None, feedforward: false, b0_schedule: false, valve: None, pressure_factor: 1.0 };

    /// `model` of the muscle pair (needed by `feedforward` and `b0_schedule`; a motor joint
    /// has none), valve compensation, if any, and the model valve's `valve_lag` τ (s, in
    /// `(0, 10]`) with the controller `period` T (s, > 0), with which b0 scheduling estimates
    /// the pressures the valves hold (the commands through the lag: a chattering command does
    /// not make b0 chatter). A missing model is reported as the parameter `feedforward` or
    /// `b0_schedule` (value 1 = on, valid range `[0, 0]`).
    pub fn new(model: Option<PairModel>, feedforward: bool, b0_schedule: bool, valve: Option<ValveCompensation>,
               valve_lag: f64, period: f64) -> Result<Self, ParamError> {
        for (name, on) in [("feedforward", feedforward), ("b0_schedule", b0_schedule)] {
            if on && model.is_none() {
                return Err(ParamError { name, value: 1.0, min: 0.0, max: 0.0, min_open: false, max_open: false });
            }
        }
        let t = crate::error::positive("period", period)?;
        let lag = crate::error::check("valve_lag", valve_lag, 0.0, crate::actuation::valve::TIME_BOUND, true, false)?;
        Ok(ControlOptions { model, feedforward, b0_schedule, valve, pressure_factor: 1.0 - libm::exp(-t / lag) })
    }

    /// Whether any option is on.
    #[inline]
    pub fn is_active(&self) -> bool {
        self.feedforward || self.b0_schedule || self.valve.is_some()
    }

    /// Samples of reference preview the loop gives the controller (0 without valve compensation).
    pub fn preview_samples(&self) -> usize {
        self.valve.map_or(0, |v| v.preview_samples())
    }

    /// A fresh options state for a controller at rest (command 0).
    pub fn initial_state(&self) -> OptionsState {
        OptionsState { input_gain_ratio: 1.0, ..OptionsState::default() }
    }

    /// The input the observer takes this step: the last command, or `w` with options on.
    #[inline]
    pub fn observer_input(&self, s: &OptionsState, command: f64) -> f64 {
        if self.is_active() {
            s.observer_input
        } else {
            command
        }
    }

    /// The law's changes for reference `r`, reading `measurement`, the options' state `s`,
    /// nominal `b0` and spring compensation `g_s` (command per rad).
    #[inline]
    pub fn shape(&self, r: &Reference, measurement: f64, s: &OptionsState, b0: f64, spring: f64) -> Shaping {
        let mut out = Shaping { acceleration: r.acceleration, input_gain: b0, feedforward: 0.0, ratio: 1.0, known_acceleration: 0.0 };
        if let Some(m) = &self.model {
            if self.b0_schedule {
                out.ratio = m.input_gain_ratio(measurement, s.pressure_difference);
                out.input_gain = b0 * out.ratio;
            }
            if self.feedforward {
                out.feedforward = m.feedforward(r) - spring * r.position;
                out.known_acceleration = r.acceleration;
                out.acceleration = 0.0;
            }
        }
        out
    }

    /// The command for the law's `u` (lead-filtered, then saturated) and the next state, given
    /// the step's `shaping`, the spring command `g_s x̂1` and the nominal `b0`.
    #[inline]
    pub fn finish(&self, s: &OptionsState, u: f64, shaping: &Shaping, spring_command: f64, b0: f64, limits: &OutputLimits) -> (f64, OptionsState) {
        let mut next = *s;
        let known = shaping.ratio * shaping.feedforward - shaping.known_acceleration / b0;
        let (compensated, known) = match &self.valve {
            Some(v) => (v.lead(&mut next.lead_command, u), v.lead(&mut next.lead_known, known)),
            None => (u, known),
        };
        let command = limits.saturate(compensated);
        next.pressure_difference += (command - next.pressure_difference) * self.pressure_factor;
        next.observer_input = spring_command + shaping.ratio * (command - spring_command) - known;
        next.feedforward = shaping.feedforward;
        next.input_gain_ratio = shaping.ratio;
        (command, next)
    }
}

impl OptionsState {
    /// Whether every value is finite (a step with an overflow leaves no trace).
    #[inline]
    pub fn is_finite(&self) -> bool {
        self.observer_input.is_finite() && self.lead_command.is_finite() && self.lead_known.is_finite()
            && self.pressure_difference.is_finite()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actuation::joint::{AntagonisticJointParams, JointLoad, JointState};
    use crate::actuation::muscle::MuscleParams;
    use crate::control::adrc::AdrcParams;
    use crate::control::controller::Controller;
    use crate::control::npsmc::NpsmcParams;
    use crate::control::observer::LesoParams;

    const T: f64 = 1e-3;

    fn elbow() -> AntagonisticJointParams {
        let load = JointLoad::new(0.05, 2.0, 0.3, 0.3, 0.05).unwrap();
        AntagonisticJointParams::new(MuscleParams::festo_mas20(0.3).unwrap(), 0.03, 0.125, 3e5, 6e5, load).unwrap()
    }

    fn reference(t: f64) -> Reference {
        let w = 2.0;
        Reference { position: 0.3 * libm::sin(w * t), velocity: 0.3 * w * libm::cos(w * t), acceleration: -0.3 * w * w * libm::sin(w * t) }
    }

    /// Runs `c` on the model joint itself (Eq. 2, pressures `P0 ± ΔP` set directly: no valve)
    /// for 3 s along `reference`; returns the largest |error| and |F̂| over the last 2 s.
    fn run<C: Controller>(c: &C, disturbance: impl Fn(&C::State) -> f64) -> (f64, f64) {
        let j = elbow();
        let mut q = JointState { angle: 0.0, velocity: reference(0.0).velocity };
        let mut h = j.initial_hysteresis(0.0);
        let mut s = c.initial_state(0.0);
        let (mut err, mut dist): (f64, f64) = (0.0, 0.0);
        for k in 0..3000 {
            let t = k as f64 * T;
            let u = c.step(&mut s, &reference(t), q.angle);
            let (pl, pr) = j.pressures(u);
            for _ in 0..10 {
                j.step(&mut q, &mut h, pl, pr, 0.0, T / 10.0);
            }
            if t > 1.0 {
                err = err.max((q.angle - reference(t + T).position).abs());
                dist = dist.max(disturbance(&s).abs());
            }
        }
        (err, dist)
    }

    /// On a plant that is its model, the feed-forward leaves the LESO only the residual: F̂
    /// without it carries gravity, the pair's spring and the reference's own acceleration
    /// (tens of rad/s² here); with it, it stays within a few percent of that, and ADRC's
    /// and NPSMC's tracking errors drop with it.
    #[test]
    fn feedforward_leaves_the_observer_only_the_residual() {
        let j = elbow();
        let model = PairModel::new(j, 0.01).unwrap();
        let b0 = j.input_gain(0.0);
        let leso = LesoParams::new(150.0, b0, T).unwrap();
        let limits = OutputLimits::new(j.pressure_difference_range().0, j.pressure_difference_range().1).unwrap();
        let ff = ControlOptions::new(Some(model), true, false, None, 0.03, T).unwrap();
        let adrc = AdrcParams::new(15.0, leso, limits).unwrap();
        let (e_plain, d_plain) = run(&adrc, |s| s.leso.disturbance);
        let (e_ff, d_ff) = run(&adrc.with_options(ff), |s| s.leso.disturbance);
        assert!(d_plain > 20.0 && d_ff < 0.05 * d_plain, "F̂ {d_plain} -> {d_ff}");
        assert!(e_ff < 0.5 * e_plain, "error {e_plain} -> {e_ff}");
        let npsmc = NpsmcParams::new(200.0, 25.0, 10.0, 50.0, leso, limits).unwrap();
        let (e_plain, d_plain) = run(&npsmc, |s| s.leso.disturbance);
        let (e_ff, d_ff) = run(&npsmc.with_options(ff), |s| s.leso.disturbance);
        assert!(d_ff < 0.05 * d_plain && e_ff < 0.5 * e_plain, "npsmc F̂ {d_plain} -> {d_ff}, error {e_plain} -> {e_ff}");
    }

    /// b0 scheduling divides the law by `b0 ρ`: ADRC's first command from rest at θ = 0.4
    /// (estimates at the reading, no disturbance yet) is `ω_c² (θ_d - 0.4) / (b0 ρ(0.4, 0))`,
    /// ρ the ratio of the model's torque gains written out from `joint.rs` (Eq. 3).
    #[test]
    fn b0_schedule_scales_the_law_by_the_models_gain() {
        let j = elbow();
        let model = PairModel::new(j, 0.01).unwrap();
        let b0 = 2.0e-4;
        let leso = LesoParams::new(150.0, b0, T).unwrap();
        let c = AdrcParams::new(15.0, leso, OutputLimits::symmetric(3e5).unwrap()).unwrap()
            .with_options(ControlOptions::new(Some(model), false, true, None, 0.03, T).unwrap());
        let mut s = c.initial_state(0.4);
        let u = c.step(&mut s, &Reference::hold(0.5), 0.4);
        let rho = j.input_gain(0.4) / j.input_gain(0.0);
        assert!((u - 225.0 * 0.1 / (b0 * rho)).abs() < 1e-9 * u.abs(), "{u} rho {rho}");
        assert!((s.options.input_gain_ratio - rho).abs() < 1e-12);
    }

    /// Every option on: a bad sample still leaves no trace, the command stays within the
    /// limits, and options without a model are refused by name.
    #[test]
    fn with_every_option_bad_samples_leave_no_trace() {
        let j = elbow();
        let model = PairModel::new(j, 0.01).unwrap();
        let valve = ValveCompensation::new(0.03, 0.005, 3.0, T).unwrap();
        let all = ControlOptions::new(Some(model), true, true, Some(valve), 0.03, T).unwrap();
        assert_eq!(all.preview_samples(), 5);
        let leso = LesoParams::new(150.0, j.input_gain(0.0), T).unwrap();
        let c = NpsmcParams::new(200.0, 25.0, 10.0, 50.0, leso, OutputLimits::symmetric(3e5).unwrap()).unwrap().with_options(all);
        let (mut s, mut fresh) = (c.initial_state(0.0), c.initial_state(0.0));
        for k in 0..50 {
            let r = reference(k as f64 * T);
            let before = s;
            assert_eq!(c.step(&mut s, &Reference::hold(1e300), 0.0), 0.0);
            assert_eq!(s, before);
            let u = c.step(&mut s, &r, 0.001 * k as f64);
            assert_eq!(u, c.step(&mut fresh, &r, 0.001 * k as f64));
            assert!(u.abs() <= 3e5);
        }
        assert_eq!(ControlOptions::new(None, true, false, None, 0.03, T).unwrap_err().name, "feedforward");
        assert_eq!(ControlOptions::new(None, false, true, None, 0.03, T).unwrap_err().name, "b0_schedule");
        assert_eq!(ControlOptions::new(None, false, false, None, 0.0, T).unwrap_err().name, "valve_lag");
    }

    /// A controller just switched on, options or none, reports b0 unscheduled (ρ = 1: the
    /// nominal b0) and nothing else yet: no observer input, feed-forward or pressure.
    #[test]
    fn a_fresh_state_has_the_nominal_b0() {
        let model = PairModel::new(elbow(), 0.01).unwrap();
        for o in [ControlOptions::NONE, ControlOptions::new(Some(model), true, true, None, 0.03, T).unwrap()] {
            let s = o.initial_state();
            assert_eq!((s.input_gain_ratio, s.observer_input, s.feedforward, s.pressure_difference), (1.0, 0.0, 0.0, 0.0));
        }
    }
}
