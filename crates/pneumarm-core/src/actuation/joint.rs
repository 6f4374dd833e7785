//! Antagonistic muscle-pair joint (paper Eqs. 2-3).
//!
//! Two muscles pull a wire rope over pulleys on the joint shaft. The paper's pair is
//! symmetric; a lab's arm need not be, so each side ([`PairSide`]) has its own muscle,
//! pulley radius `r`, pre-contraction `ε0` and hysteresis. Turning by `θ` contracts the left
//! muscle and stretches the right one:
//!
//! `ε_L = ε0_L + r_L θ / L0_L`, `ε_R = ε0_R - r_R θ / L0_R`.
//!
//! The valves set `P_L = P0 + ΔP`, `P_R = P0 - ΔP`, so
//!
//! `J θ'' = F_L r_L - F_R r_R - G sin(θ + φ) - τ_friction + τ_ext`     (Eq. 2)
//!
//! with `G = (M + m/2) g L_α` the gravity torque amplitude. Linearised in `ΔP` this is
//! Eq. 3 with the input gain `b = (m_L(ε_L) r_L + m_R(ε_R) r_R) / J`
//! ([`AntagonisticJointParams::input_gain`]). With equal sides all of this is the paper's.
//!
//! Deviation from the paper: Eq. 3 prints the bias term as `C3 = M_S P0 + H_S` with sums
//! `M_S = m(ε_L) + m(ε_R)`, `H_S = h(ε_L) + h(ε_R)`. Expanding `F_L - F_R` gives
//! differences there, `(m(ε_L) - m(ε_R)) P0 + h(ε_L) - h(ε_R)`; only the `ΔP` gain carries the
//! sum. This module integrates Eq. 2 itself, so no such term is needed.
//!
//! Beyond the paper: each muscle may carry a Maxwell-slip force hysteresis
//! ([`crate::actuation::hysteresis`]) driven by its own length, `F = F_Eq1(ε, P) + F_h(ℓ, P)`; its state
//! lives in [`PairHysteresis`] beside the [`JointState`].
//!
//! ```
//! use pneumarm_core::actuation::joint::{AntagonisticJointParams, JointLoad, PairSide};
//! use pneumarm_core::actuation::muscle::MuscleParams;
//! let load = JointLoad::new(0.05, 0.0, 0.0, 0.0, 0.0).unwrap();
//! let left = PairSide::new(MuscleParams::festo_mas20(0.3).unwrap(), 0.03, 0.10).unwrap();
//! let right = PairSide::new(MuscleParams::festo_mas20(0.2).unwrap(), 0.02, 0.12).unwrap();
//! let j = AntagonisticJointParams::pair(left, right, 3.0e5, 6.0e5, load).unwrap();
//! // Below: the left goes slack at -ε0_L L0_L / r_L = -1 rad before the right reaches its
//! // stroke at -(0.25 - ε0_R) L0_R / r_R = -1.3 rad. Above: the right goes slack at
//! // ε0_R L0_R / r_R = 1.2 rad before the left reaches its stroke at 1.5 rad.
//! let (lo, hi) = j.angle_limits();
//! assert!((lo + 1.0).abs() < 1e-12 && (hi - 1.2).abs() < 1e-12);
//! ```

use crate::error::{check, finite, ParamError};
use crate::actuation::hysteresis::{MaxwellSlipParams, MaxwellSlipState};
use crate::actuation::muscle::{MuscleParams, PRESSURE_BOUND};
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

/// Largest joint inertia, kg m²: a tonne at a metre is already far past any arm's joint.
pub const INERTIA_BOUND: f64 = 1.0e4;

/// Largest gravity torque amplitude and Coulomb friction (N m) and viscous friction
/// (N m s/rad) of a joint; the bound only keeps the torques finite.
pub const TORQUE_BOUND: f64 = 1.0e6;

/// Largest pulley radius, m.
pub const PULLEY_RADIUS_BOUND: f64 = 1.0;

fn check_inertia(value: f64) -> Result<f64, ParamError> {
    check("inertia", value, 0.0, INERTIA_BOUND, true, false)
}

impl JointLoad {
    /// `inertia` J (kg m², in `(0, INERTIA_BOUND]`) about the joint; `gravity_torque` G (N m)
    /// so that gravity is `-G sin(θ + gravity_angle)`; Coulomb (N m) and viscous
    /// (N m s/rad) friction; G and the frictions in `[0, TORQUE_BOUND]`.
    pub fn new(
        inertia: f64,
        gravity_torque: f64,
        gravity_angle: f64,
        coulomb_friction: f64,
        viscous_friction: f64,
    ) -> Result<Self, ParamError> {
        let torque = |name, v| check(name, v, 0.0, TORQUE_BOUND, false, false);
        Ok(JointLoad {
            inertia: check_inertia(inertia)?,
            gravity_torque: torque("gravity_torque", gravity_torque)?,
            gravity_angle: finite("gravity_angle", gravity_angle)?,
            coulomb_friction: torque("coulomb_friction", coulomb_friction)?,
            viscous_friction: torque("viscous_friction", viscous_friction)?,
        })
    }

    /// The same load with another `inertia` (kg m², in `(0, INERTIA_BOUND]`), e.g. with a
    /// reflected rotor added.
    pub fn with_inertia(&self, inertia: f64) -> Result<Self, ParamError> {
        Ok(JointLoad { inertia: check_inertia(inertia)?, ..*self })
    }

    /// Moment of inertia J, kg m².
    pub fn inertia(&self) -> f64 {
        self.inertia
    }

    /// Gravity torque amplitude G, N m.
    pub fn gravity_torque(&self) -> f64 {
        self.gravity_torque
    }

    /// Coulomb friction torque τ_c, N m.
    pub fn coulomb_friction(&self) -> f64 {
        self.coulomb_friction
    }

    /// Viscous friction b, N m s/rad.
    pub fn viscous_friction(&self) -> f64 {
        self.viscous_friction
    }

    /// Gravity angle φ of `-G sin(θ + φ)`, rad.
    pub fn gravity_angle(&self) -> f64 {
        self.gravity_angle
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

/// One side of an antagonistic pair: its muscle, the pulley it pulls on, how far it is
/// contracted at `θ = 0`, and its force hysteresis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairSide {
    muscle: MuscleParams,
    pulley_radius: f64,
    pre_contraction: f64,
    hysteresis: MaxwellSlipParams,
}

impl PairSide {
    /// `pulley_radius` (m) in `(0, PULLEY_RADIUS_BOUND]`; `pre_contraction` in
    /// `[0, muscle.max_contraction())`. No hysteresis.
    pub fn new(muscle: MuscleParams, pulley_radius: f64, pre_contraction: f64) -> Result<Self, ParamError> {
        Ok(PairSide {
            muscle,
            pulley_radius: check("pulley_radius", pulley_radius, 0.0, PULLEY_RADIUS_BOUND, true, false)?,
            pre_contraction: check("pre_contraction", pre_contraction, 0.0, muscle.max_contraction(), false, true)?,
            hysteresis: MaxwellSlipParams::NONE,
        })
    }

    /// The same side with Maxwell-slip force hysteresis. Reference it to the muscle's
    /// `max_pressure` (the Python binding does) so that the loop is the muscle's, whatever
    /// the supply.
    pub fn with_hysteresis(&self, hysteresis: MaxwellSlipParams) -> Self {
        PairSide { hysteresis, ..*self }
    }

    /// The muscle.
    pub fn muscle(&self) -> &MuscleParams {
        &self.muscle
    }

    /// Radius of the pulley this muscle's rope runs on, m.
    pub fn pulley_radius(&self) -> f64 {
        self.pulley_radius
    }

    /// Contraction at `θ = 0`.
    pub fn pre_contraction(&self) -> f64 {
        self.pre_contraction
    }

    /// The muscle's force hysteresis.
    pub fn hysteresis(&self) -> &MaxwellSlipParams {
        &self.hysteresis
    }

    /// Joint turn (rad) that changes the contraction by `contraction`: `ε L0 / r`.
    fn turn(&self, contraction: f64) -> f64 {
        contraction * self.muscle.nominal_length() / self.pulley_radius
    }

    /// Contraction change of a joint turn by `angle` (rad): `r θ / L0`.
    fn contraction_of(&self, angle: f64) -> f64 {
        self.pulley_radius * angle / self.muscle.nominal_length()
    }

    /// Muscle length `L0 (1 - ε)` at `contraction`, m.
    fn length(&self, contraction: f64) -> f64 {
        self.muscle.nominal_length() * (1.0 - contraction)
    }
}

/// An antagonistic muscle pair on a pulley, with its load.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AntagonisticJointParams {
    left: PairSide,
    right: PairSide,
    bias_pressure: f64,
    supply_pressure: f64,
    pressure_caps: (f64, f64),
    load: JointLoad,
    angle_limits: (f64, f64),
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
    /// A pair of possibly different sides. `left` contracts with positive θ. `bias_pressure`
    /// P0 (Pa) in `(0, PRESSURE_BOUND]` and below each side's `max_pressure`;
    /// `supply_pressure` (Pa) in `(P0, PRESSURE_BOUND]`. Each muscle sees at most
    /// `min(supply, its max_pressure)`, so both can be driven above and below P0.
    pub fn pair(
        left: PairSide,
        right: PairSide,
        bias_pressure: f64,
        supply_pressure: f64,
        load: JointLoad,
    ) -> Result<Self, ParamError> {
        let p0 = check("bias_pressure", bias_pressure, 0.0, PRESSURE_BOUND, true, false)?;
        let supply = check("supply_pressure", supply_pressure, p0, PRESSURE_BOUND, true, false)?;
        for side in [&left, &right] {
            check("bias_pressure", p0, 0.0, side.muscle.max_pressure(), true, true)?;
        }
        let cap = |s: &PairSide| supply.min(s.muscle.max_pressure());
        // ε_L = ε0_L + r_L θ / L0_L and ε_R = ε0_R - r_R θ / L0_R, each within [0, ε_max]:
        // below, the left goes slack or the right reaches its stroke; above, the reverse.
        let lo = (-left.turn(left.pre_contraction))
            .max(-right.turn(right.muscle.max_contraction() - right.pre_contraction));
        let hi = left
            .turn(left.muscle.max_contraction() - left.pre_contraction)
            .min(right.turn(right.pre_contraction));
        Ok(AntagonisticJointParams {
            left,
            right,
            bias_pressure: p0,
            supply_pressure: supply,
            pressure_caps: (cap(&left), cap(&right)),
            load,
            angle_limits: (lo, hi),
        })
    }

    /// The paper's symmetric pair: two equal `muscle`s on one `pulley_radius` (m), both at
    /// `pre_contraction`. Validated as [`PairSide::new`] and [`pair`](Self::pair).
    pub fn new(
        muscle: MuscleParams,
        pulley_radius: f64,
        pre_contraction: f64,
        bias_pressure: f64,
        supply_pressure: f64,
        load: JointLoad,
    ) -> Result<Self, ParamError> {
        let side = PairSide::new(muscle, pulley_radius, pre_contraction)?;
        Self::pair(side, side, bias_pressure, supply_pressure, load)
    }

    /// The same joint with the same Maxwell-slip force hysteresis in both muscles.
    pub fn with_hysteresis(&self, hysteresis: MaxwellSlipParams) -> Self {
        AntagonisticJointParams {
            left: self.left.with_hysteresis(hysteresis),
            right: self.right.with_hysteresis(hysteresis),
            ..*self
        }
    }

    /// Relaxed hysteresis elements of both muscles at `angle`.
    pub fn initial_hysteresis(&self, angle: f64) -> PairHysteresis {
        let (ll, lr) = self.lengths(angle);
        PairHysteresis {
            left: self.left.hysteresis.initial_state(ll),
            right: self.right.hysteresis.initial_state(lr),
        }
    }

    /// Muscle lengths `(ℓ_L, ℓ_R) = (L0_L (1 - ε_L), L0_R (1 - ε_R))` at `angle`, m.
    #[inline]
    pub fn lengths(&self, angle: f64) -> (f64, f64) {
        let (el, er) = self.contractions(angle);
        (self.left.length(el), self.right.length(er))
    }

    /// The side that contracts with positive θ.
    pub fn left(&self) -> &PairSide {
        &self.left
    }

    /// The side that stretches with positive θ.
    pub fn right(&self) -> &PairSide {
        &self.right
    }

    /// Bias pressure P0, Pa.
    pub fn bias_pressure(&self) -> f64 {
        self.bias_pressure
    }

    /// Supply pressure, Pa.
    pub fn supply_pressure(&self) -> f64 {
        self.supply_pressure
    }

    /// Highest pressure each muscle can see, `min(supply, max_pressure)` (left, right), Pa.
    pub fn pressure_caps(&self) -> (f64, f64) {
        self.pressure_caps
    }

    /// Inertia, gravity and friction.
    pub fn load(&self) -> &JointLoad {
        &self.load
    }

    /// The range `(lo, hi)` of ΔP (Pa) that keeps each pressure in `[0, its cap]`:
    /// `lo = -min(P0, cap_R - P0)` (the right muscle rises), `hi = min(P0, cap_L - P0)` (the
    /// left one does). A weaker muscle on one side limits only its own direction.
    pub fn pressure_difference_range(&self) -> (f64, f64) {
        let (cl, cr) = self.pressure_caps;
        let p0 = self.bias_pressure;
        (-p0.min(cr - p0), p0.min(cl - p0))
    }

    /// Joint range `(lo, hi)` (rad) over which each muscle's contraction stays within
    /// `[0, its max_contraction]`; `lo <= 0 <= hi`.
    pub fn angle_limits(&self) -> (f64, f64) {
        self.angle_limits
    }

    /// Contractions `(ε_L, ε_R)` at `angle`.
    #[inline]
    pub fn contractions(&self, angle: f64) -> (f64, f64) {
        (
            self.left.pre_contraction + self.left.contraction_of(angle),
            self.right.pre_contraction - self.right.contraction_of(angle),
        )
    }

    /// Muscle pressures `(P0 + ΔP, P0 - ΔP)`, each limited to `[0, its cap]`.
    pub fn pressures(&self, pressure_difference: f64) -> (f64, f64) {
        let p0 = self.bias_pressure;
        let (cl, cr) = self.pressure_caps;
        ((p0 + pressure_difference).clamp(0.0, cl), (p0 - pressure_difference).clamp(0.0, cr))
    }

    /// Torque `F_L r_L - F_R r_R` of the pair at `angle` with gauge pressures `left`,
    /// `right` (Pa), N m.
    #[inline]
    pub fn muscle_torque(&self, angle: f64, left: f64, right: f64) -> f64 {
        let (el, er) = self.contractions(angle);
        self.left.muscle.force(el, left) * self.left.pulley_radius
            - self.right.muscle.force(er, right) * self.right.pulley_radius
    }

    /// Torque of the pair including hysteresis, moving `hysteresis` to `angle`, N m.
    #[inline]
    pub fn pair_torque(&self, hysteresis: &mut PairHysteresis, angle: f64, left: f64, right: f64) -> f64 {
        let (ll, lr) = self.lengths(angle);
        let fl = self.left.hysteresis.force(&mut hysteresis.left, ll, left);
        let fr = self.right.hysteresis.force(&mut hysteresis.right, lr, right);
        self.muscle_torque(angle, left, right) + fl * self.left.pulley_radius - fr * self.right.pulley_radius
    }

    /// Input gain `b = (m_L(ε_L) r_L + m_R(ε_R) r_R) / J` of Eq. 3 at `angle`, rad/s² per
    /// Pa: the true value of the `b0` a LESO assumes.
    pub fn input_gain(&self, angle: f64) -> f64 {
        let (el, er) = self.contractions(angle);
        (self.left.muscle.pressure_gain(el) * self.left.pulley_radius
            + self.right.muscle.pressure_gain(er) * self.right.pulley_radius)
            / self.load.inertia
    }

    /// Advances the joint by `dt` with muscle pressures `left`, `right` (Pa) and an external
    /// torque (N m). The joint stops hard at [`angle_limits`](Self::angle_limits).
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
        let (lo, hi) = self.angle_limits;
        if state.angle < lo || state.angle > hi {
            state.angle = state.angle.clamp(lo, hi);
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

    /// Gravity is `-G sin(θ + φ)`, written out: at φ = 0 it pulls a raised load back down
    /// (negative at θ = +0.1), at φ = π/2 it is `-G cos θ`. Kills a flipped sign and
    /// `θ + φ` → `θ - φ`.
    #[test]
    fn gravity_restores_towards_hanging() {
        let g = 2.0;
        let hanging = JointLoad::new(0.05, g, 0.0, 0.0, 0.0).unwrap();
        assert_eq!(hanging.gravity_torque(), g);
        assert!((hanging.gravity(0.1) + g * libm::sin(0.1)).abs() < 1e-15);
        assert!(hanging.gravity(0.1) < 0.0 && hanging.gravity(-0.1) > 0.0);
        let level = JointLoad::new(0.05, g, core::f64::consts::FRAC_PI_2, 0.0, 0.0).unwrap();
        for angle in [0.0, 0.3, -1.0] {
            assert!((level.gravity(angle) + g * libm::cos(angle)).abs() < 1e-15);
        }
    }

    /// The pair's step adds gravity with its sign: frictionless, from rest at 0.1 rad with
    /// both muscles at P0, the first velocity is `dt (τ_pair(0.1) - G sin 0.1) / J`.
    #[test]
    fn pair_step_includes_gravity() {
        let load = JointLoad::new(0.05, 2.0, 0.0, 0.0, 0.0).unwrap();
        let j = AntagonisticJointParams::new(MuscleParams::festo_mas20(0.3).unwrap(), 0.03, 0.125, 3e5, 6e5, load).unwrap();
        let mut s = JointState { angle: 0.1, velocity: 0.0 };
        let mut h = j.initial_hysteresis(0.1);
        j.step(&mut s, &mut h, 3e5, 3e5, 0.0, 1e-3);
        let v = 1e-3 * (j.muscle_torque(0.1, 3e5, 3e5) - 2.0 * libm::sin(0.1)) / 0.05;
        assert!((s.velocity - v).abs() < 1e-12, "{} vs {v}", s.velocity);
    }

    /// A damped pendulum hanging at φ = 0 (G = 2 N m, J = 0.05 kg m², b = 0.05 N m s/rad,
    /// ω_n² = G/J = 40 s⁻², decay rate α = b/2J = 0.5 s⁻¹) released from 0.2 rad: the
    /// linear solution `θ0 e^{-αt} (cos ω_d t + (α/ω_d) sin ω_d t)`, ω_d² = ω_n² - α², first
    /// crosses 0 at `(π/2 + atan(α/ω_d)) / ω_d ≈ 0.2617 s` (the 0.2 rad amplitude lengthens
    /// it by θ0²/16 ≈ 0.25 %), and after 20 s (10 decay times) it is within 0.2 e^{-10} ≈ 1e-5
    /// rad of rest. With gravity's sign flipped θ = 0 is the unstable top and it falls away.
    #[test]
    fn pendulum_settles_hanging() {
        let load = JointLoad::new(0.05, 2.0, 0.0, 0.0, 0.05).unwrap();
        let mut s = JointState { angle: 0.2, velocity: 0.0 };
        let dt = 1e-4;
        let mut crossing = None;
        for k in 1..=200_000 {
            let torque = load.gravity(s.angle);
            load.integrate(&mut s, torque, 0.0, dt);
            if crossing.is_none() && s.angle < 0.0 {
                crossing = Some(k as f64 * dt);
            }
        }
        let (alpha, wd) = (0.5, libm::sqrt(40.0 - 0.25));
        let zero = (core::f64::consts::FRAC_PI_2 + libm::atan(alpha / wd)) / wd;
        let t = crossing.unwrap();
        assert!((t - zero).abs() < 1.5e-3, "first crossing at {t}, linear theory {zero}");
        assert!(s.angle.abs() < 2e-5 && s.velocity.abs() < 2e-4, "{s:?}");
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

    /// Sárosi's published form, `F = (a p + b) exp(c κ) + d p κ + e p + f` (p bar, κ %),
    /// clamped at 0, and its slope in pressure per pascal: an evaluation of Eq. 1 independent
    /// of the SI conversion under test.
    struct Sarosi([f64; 6]);

    impl Sarosi {
        fn force(&self, contraction: f64, pressure: f64) -> f64 {
            let [a, b, c, d, e, f] = self.0;
            let (p, k) = (pressure / 1e5, contraction * 100.0);
            ((a * p + b) * libm::exp(c * k) + d * p * k + e * p + f).max(0.0)
        }

        fn gain(&self, contraction: f64) -> f64 {
            let [a, _, c, d, e, _] = self.0;
            let k = contraction * 100.0;
            (a * libm::exp(c * k) + d * k + e) / 1e5
        }

        fn muscle(&self, length: f64, max_contraction: f64, max_pressure: f64) -> MuscleParams {
            let [a, b, c, d, e, f] = self.0;
            let k = crate::actuation::muscle::MuscleCoefficients::from_bar_percent(a, b, c, d, e, f);
            MuscleParams::new(k, length, max_contraction, max_pressure).unwrap()
        }
    }

    const DMSP20: Sarosi = Sarosi([-4.00180705, 292.4620246, -0.32930845, -9.33564098, 294.0538256, -280.498151]);
    /// A smaller, made-up muscle: a different type on the other side.
    const SMALL: Sarosi = Sarosi([-2.0, 150.0, -0.25, -5.0, 150.0, -140.0]);

    /// Left: DMSP-20, L0 0.3 m, r 0.03 m, ε0 0.12, 25 % stroke, 6 bar. Right: the small muscle,
    /// L0 0.2 m, r 0.02 m, ε0 0.05, 20 % stroke, 8 bar. Supply 7 bar, P0 3.5 bar.
    fn unequal() -> AntagonisticJointParams {
        let load = JointLoad::new(0.04, 0.0, 0.0, 0.0, 0.0).unwrap();
        let left = PairSide::new(DMSP20.muscle(0.3, 0.25, 6e5), 0.03, 0.12).unwrap();
        let right = PairSide::new(SMALL.muscle(0.2, 0.20, 8e5), 0.02, 0.05).unwrap();
        AntagonisticJointParams::pair(left, right, 3.5e5, 7e5, load).unwrap()
    }

    #[test]
    fn unequal_pair_torque_and_gain_follow_eq1_per_side() {
        let j = unequal();
        for angle in [-1.1, -0.5, 0.0, 0.3, 0.45] {
            let el = 0.12 + 0.03 * angle / 0.3;
            let er = 0.05 - 0.02 * angle / 0.2;
            let (cl, cr) = j.contractions(angle);
            assert!((cl - el).abs() < 1e-15 && (cr - er).abs() < 1e-15);
            for (pl, pr) in [(3.5e5, 3.5e5), (5.0e5, 2.0e5), (1.0e5, 6.0e5)] {
                let tau = DMSP20.force(el, pl) * 0.03 - SMALL.force(er, pr) * 0.02;
                assert!((j.muscle_torque(angle, pl, pr) - tau).abs() < 1e-9 * (1.0 + tau.abs()));
            }
            let b = (DMSP20.gain(el) * 0.03 + SMALL.gain(er) * 0.02) / 0.04;
            assert!((j.input_gain(angle) / b - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn unequal_pair_limits_and_pressure_range() {
        let j = unequal();
        // Left within [0, 0.25]: θ in [-0.12 · 10, 0.13 · 10] = [-1.2, 1.3] (L0 / r = 10).
        // Right within [0, 0.20]: θ in [-0.15 · 10, 0.05 · 10] = [-1.5, 0.5].
        // So the low end is the left muscle's (slack), the high end the right's (slack).
        let (lo, hi) = j.angle_limits();
        assert!((lo + 1.2).abs() < 1e-12 && (hi - 0.5).abs() < 1e-12);
        // Caps: left min(7, 6) = 6 bar, right min(7, 8) = 7 bar; P0 = 3.5 bar, so ΔP up to
        // min(3.5, 6 - 3.5) = 2.5 bar and down to -min(3.5, 7 - 3.5) = -3.5 bar.
        assert_eq!(j.pressure_caps(), (6e5, 7e5));
        assert_eq!(j.pressure_difference_range(), (-3.5e5, 2.5e5));
        assert_eq!(j.pressures(4e5), (6e5, 0.0));
        assert_eq!(j.pressures(-4e5), (0.0, 7e5));
        // The hard stop holds at each end.
        for (push, end) in [(1e3, hi), (-1e3, lo)] {
            let mut s = JointState::default();
            let mut h = j.initial_hysteresis(0.0);
            for _ in 0..2000 {
                j.step(&mut s, &mut h, 3.5e5, 3.5e5, push, 1e-3);
            }
            assert_eq!(s, JointState { angle: end, velocity: 0.0 });
        }
    }

    #[test]
    fn each_side_has_its_own_hysteresis() {
        let (hl, hr) = (12.0, 5.0);
        let j = unequal();
        let left = j.left().with_hysteresis(MaxwellSlipParams::new(hl, 0.004, 6e5).unwrap());
        let right = j.right().with_hysteresis(MaxwellSlipParams::new(hr, 0.004, 8e5).unwrap());
        let j = AntagonisticJointParams::pair(left, right, 3.5e5, 7e5, *j.load()).unwrap();
        let (pl, pr) = (4e5, 3e5);
        let mut h = j.initial_hysteresis(-0.5);
        let mut tau = 0.0;
        // Turning up by 0.8 rad shortens the left muscle by 24 mm and stretches the right by
        // 16 mm, both past the 4 mm saturation stroke: the left element force is
        // -hl P_L / 6 bar, the right +hr P_R / 8 bar.
        for k in 0..=80 {
            tau = j.pair_torque(&mut h, -0.5 + 0.01 * k as f64, pl, pr);
        }
        let expected = -hl * pl / 6e5 * 0.03 - hr * pr / 8e5 * 0.02;
        assert!((tau - j.muscle_torque(0.3, pl, pr) - expected).abs() < 1e-9);
    }

    #[test]
    fn symmetric_shorthand_is_the_pair_of_equal_sides() {
        let m = MuscleParams::festo_mas20(0.3).unwrap();
        let load = JointLoad::new(0.05, 2.0, 0.0, 0.3, 0.05).unwrap();
        let side = PairSide::new(m, 0.03, 0.125).unwrap();
        let h = MaxwellSlipParams::new(15.0, 0.004, 6e5).unwrap();
        let pair = AntagonisticJointParams::pair(side.with_hysteresis(h), side.with_hysteresis(h), 3e5, 6e5, load).unwrap();
        assert_eq!(elbow().with_hysteresis(h), pair);
        // ±ε0 L0 / r = ±1.25 rad, as the paper's symmetric pair.
        let (lo, hi) = elbow().angle_limits();
        assert!((lo + 1.25).abs() < 1e-12 && (hi - 1.25).abs() < 1e-12);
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
        // P0 must stay below each muscle's rating, so both sides can go above it.
        let e = AntagonisticJointParams::new(m, 0.03, 0.125, 6e5, 7e5, load).unwrap_err();
        assert_eq!((e.name, e.max), ("bias_pressure", 6e5));
        assert_eq!(PairSide::new(m, 0.03, -0.01).unwrap_err().name, "pre_contraction");
    }

    #[test]
    fn refuses_absurd_scales() {
        let m = MuscleParams::festo_mas20(0.3).unwrap();
        let load = JointLoad::new(0.05, 2.0, 0.0, 0.3, 0.05).unwrap();
        let e = PairSide::new(m, 1e12, 0.1).unwrap_err();
        assert_eq!((e.name, e.max), ("pulley_radius", 1.0));
        let side = PairSide::new(m, 0.03, 0.1).unwrap();
        let e = AntagonisticJointParams::pair(side, side, 3e5, 1e12, load).unwrap_err();
        assert_eq!((e.name, e.max), ("supply_pressure", 1e8));
        let e = AntagonisticJointParams::pair(side, side, 1e12, 1e12, load).unwrap_err();
        assert_eq!((e.name, e.max), ("bias_pressure", 1e8));
        for (i, name, max) in [(0, "inertia", 1e4), (1, "gravity_torque", 1e6), (3, "coulomb_friction", 1e6), (4, "viscous_friction", 1e6)] {
            let mut a = [0.05, 0.0, 0.0, 0.0, 0.0];
            a[i] = 1e12;
            let e = JointLoad::new(a[0], a[1], a[2], a[3], a[4]).unwrap_err();
            assert_eq!((e.name, e.max), (name, max));
        }
        assert_eq!(load.with_inertia(1e12).unwrap_err().name, "inertia");
    }

    /// A load's settings come back as given.
    #[test]
    fn a_loads_settings_are_kept() {
        let l = JointLoad::new(0.05, 2.0, 0.3, 0.4, 0.06).unwrap();
        assert_eq!((l.inertia(), l.gravity_torque(), l.gravity_angle(), l.coulomb_friction(), l.viscous_friction()), (0.05, 2.0, 0.3, 0.4, 0.06));
    }
}
