//! Antagonistic muscle-pair joint (paper Eqs. 2-3).
//!
//! Two equal muscles pull a wire rope over a pulley of radius `r`. At `θ = 0` both are
//! contracted by `pre_contraction`; turning by `θ` contracts the left one by `rθ/L0` more
//! and the right one by as much less. The valves set `P_L = P0 + ΔP`, `P_R = P0 - ΔP`, so
//!
//! `J θ'' = (F_L - F_R) r - G sin(θ + φ) - τ_friction + τ_ext`     (Eq. 2)
//!
//! with `G = (M + m/2) g L_α` the gravity torque amplitude. Linearised in `ΔP` this is
//! Eq. 3 with the input gain `b = (m(ε_L) + m(ε_R)) r / J` ([`AntagonisticJointParams::input_gain`]).
//!
//! Deviation from the paper: Eq. 3 prints the bias term as `C3 = M_S P0 + H_S` with sums
//! `M_S = m(ε_L) + m(ε_R)`, `H_S = h(ε_L) + h(ε_R)`. Expanding `F_L - F_R` gives
//! differences there, `(m(ε_L) - m(ε_R)) P0 + h(ε_L) - h(ε_R)`; only the `ΔP` gain carries the
//! sum. This module integrates Eq. 2 itself, so no such term is needed.
//!
//! Beyond the paper: each muscle may carry a Maxwell-slip force hysteresis
//! ([`crate::hysteresis`]) driven by its own length, `F = F_Eq1(ε, P) + F_h(ℓ, P)`; its state
//! lives in [`PairHysteresis`] beside the [`JointState`].

use crate::error::{check, finite, non_negative, positive, ParamError};
use crate::hysteresis::{MaxwellSlipParams, MaxwellSlipState};
use crate::muscle::MuscleParams;
use libm::sin;

/// Position and velocity of one joint (the data half of the model/data split).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct JointState {
    /// Joint angle θ, rad.
    pub angle: f64,
    /// Angular velocity, rad/s.
    pub velocity: f64,
}

/// Rigid-body load and friction seen by one joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLoad {
    inertia: f64,
    gravity_torque: f64,
    gravity_angle: f64,
    coulomb_friction: f64,
    viscous_friction: f64,
}

impl JointLoad {
    /// `inertia` J (kg m², > 0) about the joint; `gravity_torque` G (N m, >= 0) so that gravity
    /// is `-G sin(θ + gravity_angle)`; Coulomb (N m) and viscous (N m s/rad) friction >= 0.
    pub fn new(
        inertia: f64,
        gravity_torque: f64,
        gravity_angle: f64,
        coulomb_friction: f64,
        viscous_friction: f64,
    ) -> Result<Self, ParamError> {
        Ok(JointLoad {
            inertia: positive("inertia", inertia)?,
            gravity_torque: non_negative("gravity_torque", gravity_torque)?,
            gravity_angle: finite("gravity_angle", gravity_angle)?,
            coulomb_friction: non_negative("coulomb_friction", coulomb_friction)?,
            viscous_friction: non_negative("viscous_friction", viscous_friction)?,
        })
    }

    /// The same load with another `inertia` (kg m², > 0), e.g. with a reflected rotor added.
    pub fn with_inertia(&self, inertia: f64) -> Result<Self, ParamError> {
        Ok(JointLoad { inertia: positive("inertia", inertia)?, ..*self })
    }

    /// Moment of inertia J, kg m².
    pub fn inertia(&self) -> f64 {
        self.inertia
    }

    /// Gravity torque amplitude G, N m.
    pub fn gravity_torque(&self) -> f64 {
        self.gravity_torque
    }

    /// Gravity torque `-G sin(θ + φ)` at `angle`, N m.
    #[inline]
    pub fn gravity(&self, angle: f64) -> f64 {
        -self.gravity_torque * sin(angle + self.gravity_angle)
    }

    /// Advances `state` by `dt` under `torque` (everything but friction), N m.
    ///
    /// Backward Euler in velocity with set-valued Coulomb friction, solved in closed form:
    /// `J (v' - v) / dt = τ - b v' - τ_c Sgn(v')`, so the joint sticks exactly (no chatter)
    /// whenever the applied torque is below the Coulomb level. Then `θ' = θ + dt v'`.
    #[inline]
    pub fn integrate(&self, state: &mut JointState, torque: f64, extra_damping: f64, dt: f64) {
        let z = state.velocity + dt * torque / self.inertia;
        let slip = dt * self.coulomb_friction / self.inertia;
        let damping = 1.0 + dt * (self.viscous_friction + extra_damping) / self.inertia;
        let speed = (z.abs() - slip).max(0.0) / damping;
        state.velocity = if z >= 0.0 { speed } else { -speed };
        state.angle += dt * state.velocity;
    }
}

/// An antagonistic pair of equal muscles on a pulley, with its load.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AntagonisticJointParams {
    muscle: MuscleParams,
    pulley_radius: f64,
    pre_contraction: f64,
    bias_pressure: f64,
    supply_pressure: f64,
    load: JointLoad,
    angle_limit: f64,
    hysteresis: MaxwellSlipParams,
}

/// Hysteresis state of both muscles of a pair.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PairHysteresis {
    /// Left muscle (contracts with positive θ).
    pub left: MaxwellSlipState,
    /// Right muscle.
    pub right: MaxwellSlipState,
}

impl AntagonisticJointParams {
    /// Validates the joint. `pulley_radius` (m) > 0; `pre_contraction` in
    /// `[0, max_contraction)`; `bias_pressure` P0 (Pa) > 0; `supply_pressure` (Pa) >= P0.
    pub fn new(
        muscle: MuscleParams,
        pulley_radius: f64,
        pre_contraction: f64,
        bias_pressure: f64,
        supply_pressure: f64,
        load: JointLoad,
    ) -> Result<Self, ParamError> {
        let bias_pressure = positive("bias_pressure", bias_pressure)?;
        let pulley_radius = positive("pulley_radius", pulley_radius)?;
        let e0 = pre_contraction;
        let angle_limit =
            e0.min(muscle.max_contraction() - e0) * muscle.nominal_length() / pulley_radius;
        Ok(AntagonisticJointParams {
            muscle,
            pulley_radius,
            pre_contraction: check(
                "pre_contraction",
                pre_contraction,
                0.0,
                muscle.max_contraction(),
                false,
                true,
            )?,
            bias_pressure,
            supply_pressure: check(
                "supply_pressure",
                supply_pressure,
                bias_pressure,
                f64::INFINITY,
                false,
                true,
            )?,
            load,
            angle_limit,
            hysteresis: MaxwellSlipParams::NONE,
        })
    }

    /// The same joint with Maxwell-slip force hysteresis in each muscle.
    pub fn with_hysteresis(&self, hysteresis: MaxwellSlipParams) -> Self {
        AntagonisticJointParams { hysteresis, ..*self }
    }

    /// Relaxed hysteresis elements of both muscles at `angle`.
    pub fn initial_hysteresis(&self, angle: f64) -> PairHysteresis {
        let (ll, lr) = self.lengths(angle);
        PairHysteresis { left: self.hysteresis.initial_state(ll), right: self.hysteresis.initial_state(lr) }
    }

    /// Muscle lengths `(ℓ_L, ℓ_R) = L0 (1 - ε)` at `angle`, m.
    #[inline]
    pub fn lengths(&self, angle: f64) -> (f64, f64) {
        let (el, er) = self.contractions(angle);
        let l0 = self.muscle.nominal_length();
        (l0 * (1.0 - el), l0 * (1.0 - er))
    }

    /// The muscle model used on both sides.
    pub fn muscle(&self) -> &MuscleParams {
        &self.muscle
    }

    /// Pulley radius r, m.
    pub fn pulley_radius(&self) -> f64 {
        self.pulley_radius
    }

    /// Bias pressure P0, Pa.
    pub fn bias_pressure(&self) -> f64 {
        self.bias_pressure
    }

    /// Supply pressure, Pa: the highest pressure either muscle can see.
    pub fn supply_pressure(&self) -> f64 {
        self.supply_pressure
    }

    /// Inertia, gravity and friction.
    pub fn load(&self) -> &JointLoad {
        &self.load
    }

    /// Largest `|ΔP|` (Pa) that keeps both pressures in `[0, supply]`.
    pub fn max_pressure_difference(&self) -> f64 {
        self.bias_pressure.min(self.supply_pressure - self.bias_pressure)
    }

    /// Largest `|θ|` (rad) that keeps both contractions in `[0, max_contraction]`.
    pub fn angle_limit(&self) -> f64 {
        self.angle_limit
    }

    /// Contractions `(ε_L, ε_R)` at `angle`.
    #[inline]
    pub fn contractions(&self, angle: f64) -> (f64, f64) {
        let d = self.pulley_radius * angle / self.muscle.nominal_length();
        (self.pre_contraction + d, self.pre_contraction - d)
    }

    /// Muscle pressures `(P0 + ΔP, P0 - ΔP)`, each limited to `[0, supply]`.
    pub fn pressures(&self, pressure_difference: f64) -> (f64, f64) {
        let p0 = self.bias_pressure;
        let s = self.supply_pressure;
        ((p0 + pressure_difference).clamp(0.0, s), (p0 - pressure_difference).clamp(0.0, s))
    }

    /// Torque `(F_L - F_R) r` of the pair at `angle` with gauge pressures `left`, `right`, N m.
    #[inline]
    pub fn muscle_torque(&self, angle: f64, left: f64, right: f64) -> f64 {
        let (el, er) = self.contractions(angle);
        (self.muscle.force(el, left) - self.muscle.force(er, right)) * self.pulley_radius
    }

    /// Torque of the pair including hysteresis, moving `hysteresis` to `angle`, N m.
    #[inline]
    pub fn pair_torque(&self, hysteresis: &mut PairHysteresis, angle: f64, left: f64, right: f64) -> f64 {
        let (ll, lr) = self.lengths(angle);
        let fl = self.hysteresis.force(&mut hysteresis.left, ll, left);
        let fr = self.hysteresis.force(&mut hysteresis.right, lr, right);
        self.muscle_torque(angle, left, right) + (fl - fr) * self.pulley_radius
    }

    /// Input gain `b = (m(ε_L) + m(ε_R)) r / J` of Eq. 3 at `angle`, rad/s² per Pa: the true
    /// value of the `b0` a LESO assumes.
    pub fn input_gain(&self, angle: f64) -> f64 {
        let (el, er) = self.contractions(angle);
        (self.muscle.pressure_gain(el) + self.muscle.pressure_gain(er)) * self.pulley_radius
            / self.load.inertia
    }

    /// Advances the joint by `dt` with muscle pressures `left`, `right` (Pa) and an external
    /// torque (N m). The joint stops hard at `±angle_limit()`.
    #[inline]
    pub fn step(
        &self,
        state: &mut JointState,
        hysteresis: &mut PairHysteresis,
        left: f64,
        right: f64,
        external_torque: f64,
        dt: f64,
    ) {
        let torque = self.pair_torque(hysteresis, state.angle, left, right)
            + self.load.gravity(state.angle)
            + external_torque;
        self.load.integrate(state, torque, 0.0, dt);
        if state.angle.abs() > self.angle_limit {
            state.angle = state.angle.clamp(-self.angle_limit, self.angle_limit);
            state.velocity = 0.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn elbow() -> AntagonisticJointParams {
        let load = JointLoad::new(0.05, 2.0, 0.0, 0.3, 0.05).unwrap();
        AntagonisticJointParams::new(
            MuscleParams::festo_mas20(0.3).unwrap(),
            0.03,
            0.125,
            3.0e5,
            6.0e5,
            load,
        )
        .unwrap()
    }

    #[test]
    fn symmetric_at_zero_and_restoring() {
        let j = elbow();
        assert_eq!(j.muscle_torque(0.0, 3.0e5, 3.0e5), 0.0);
        // Equal pressures: the stretched side pulls harder, so the pair is a spring.
        assert!(j.muscle_torque(0.2, 3.0e5, 3.0e5) < 0.0);
        assert!(j.muscle_torque(0.0, 3.5e5, 2.5e5) > 0.0);
    }

    #[test]
    fn input_gain_matches_finite_difference() {
        let j = elbow();
        let h = 1.0;
        let dtau = j.muscle_torque(0.1, 3.0e5 + h, 3.0e5 - h) - j.muscle_torque(0.1, 3.0e5 - h, 3.0e5 + h);
        let b = dtau / (2.0 * h) / j.load().inertia();
        assert!((b / j.input_gain(0.1) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn friction_holds_below_coulomb_level() {
        let load = JointLoad::new(0.1, 0.0, 0.0, 0.3, 0.05).unwrap();
        let mut s = JointState::default();
        for _ in 0..1000 {
            load.integrate(&mut s, 0.29, 0.0, 1e-3);
        }
        assert_eq!(s, JointState::default());
        for _ in 0..1000 {
            load.integrate(&mut s, 0.4, 0.0, 1e-3);
        }
        // Terminal speed (0.4 - 0.3) / 0.05 = 2 rad/s approached from below.
        assert!(s.velocity > 0.0 && s.velocity < 2.0);
    }

    #[test]
    fn validation_names_parameter() {
        let m = MuscleParams::festo_mas20(0.3).unwrap();
        let load = JointLoad::new(0.05, 2.0, 0.0, 0.3, 0.05).unwrap();
        let e = AntagonisticJointParams::new(m, 0.03, 0.125, 3.0e5, 2.0e5, load).unwrap_err();
        assert_eq!((e.name, e.min), ("supply_pressure", 3.0e5));
        let e = AntagonisticJointParams::new(m, 0.03, 0.3, 3.0e5, 6.0e5, load).unwrap_err();
        assert_eq!(e.name, "pre_contraction");
        assert_eq!(JointLoad::new(-1.0, 0.0, 0.0, 0.0, 0.0).unwrap_err().name, "inertia");
    }
}
