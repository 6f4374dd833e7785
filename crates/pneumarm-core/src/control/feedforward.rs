//! Model-based feed-forward and b0 scheduling from the static muscle model (Eqs. 1-3).
//!
//! Beyond the paper, which leaves the whole joint torque to the LESO: the controller knows the
//! model of its muscle pair ([`AntagonisticJointParams`], Eqs. 1-2) and so can
//! - **invert it** ([`PairModel::pressure_difference`]): the ΔP at which the pair's static
//!   torque `F_L(ε_L, P0 + ΔP) r_L - F_R(ε_R, P0 - ΔP) r_R` equals a wanted torque at a given
//!   angle; applied to the reference's torque ([`PairModel::reference_torque`]: inertia ×
//!   θ̈_d, the model's gravity and friction at θ_d, θ̇_d) this is the feed-forward, and the
//!   LESO only has to estimate what the model misses;
//! - **differentiate it** ([`PairModel::torque_gain`]): `∂τ/∂ΔP = m_L(ε_L) r_L + m_R(ε_R) r_R`
//!   where both muscles pull (Eq. 3's `b J`), less a side that is slack or at a pressure
//!   limit; over its value at θ = 0, ΔP = 0 ([`PairModel::input_gain_ratio`]) it schedules
//!   `b0` with the angle and pressures instead of one constant per joint.
//!
//! Eq. 1's force is affine in pressure, `m(ε) P + h(ε)`, limited to `>= 0` (a muscle cannot
//! push). Within the ΔP range that keeps both pressures in `[0, cap]`, the pair's torque is so
//! piecewise linear and non-decreasing in ΔP wherever `m > 0` on both sides: the inversion is
//! exact (no iteration) in each of its three pieces (both pull, left slack, right slack).
//! Beyond the range's torques it saturates at the range's end.
//!
//! The model's `exp(μ ε)` and `sin(θ_d + φ)` are the polynomial kernels of
//! [`crate::control::exp`] and [`crate::kinematics::sincos`] (within 1e-15 of libm's, at a
//! fraction of the cost); the reciprocal of the nominal torque gain is computed once, and the
//! inversion tries the both-pull piece first (its quotient as a product with a reciprocal that
//! needs only the `exp`, so it runs beside the reference torque's `sin`).
//!
//! Coulomb friction in the reference torque is smoothed, `τ_c clamp(θ̇_d / v_s, -1, 1)`, so
//! that a reference passing through rest does not flip the feed-forward by `2 τ_c` in one
//! sample (`v_s` = `friction_velocity`).
//!
//! Not done here: the co-contraction. Our actuator command is ΔP alone (the pair's sum is
//! `2 P0`, fixed by the supervisor and the plant), so there is no sum to feed forward.
//!
//! ```
//! use pneumarm_core::actuation::joint::{AntagonisticJointParams, JointLoad};
//! use pneumarm_core::actuation::muscle::MuscleParams;
//! use pneumarm_core::control::feedforward::PairModel;
//! let load = JointLoad::new(0.05, 2.0, 0.0, 0.3, 0.05).unwrap();
//! let j = AntagonisticJointParams::new(MuscleParams::festo_mas20(0.3).unwrap(), 0.03, 0.125, 3e5, 6e5, load).unwrap();
//! let m = PairModel::new(j, 0.01).unwrap();
//! let dp = m.pressure_difference(0.2, 1.5); // 1.5 N m at 0.2 rad
//! let (pl, pr) = j.pressures(dp);
//! assert!((j.muscle_torque(0.2, pl, pr) - 1.5).abs() < 1e-9);
//! ```

use crate::actuation::joint::{AntagonisticJointParams, PairSide};
use crate::control::controller::Reference;
use crate::error::{check, ParamError};
use crate::control::exp::exp_pair;
use crate::kinematics::sincos::sincos;

/// Smallest and largest scheduled b0 over the nominal one: a slack side halves the gain, a
/// muscle at its stroke end can lose almost all of it; the bounds keep `1 / b0` finite and
/// the loop gain within a range the nominal tuning tolerates.
pub const INPUT_GAIN_RATIO_RANGE: (f64, f64) = (0.25, 4.0);

/// The controller's model of its muscle pair: the joint of Eq. 2 with its load, validated once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairModel {
    joint: AntagonisticJointParams,
    /// `1 / v_s` (`friction_velocity`), computed once (the feed-forward's friction multiplies by it every step).
    inverse_friction_velocity: f64,
    /// `1 / torque_gain(0, 0)`, computed once (b0 scheduling multiplies by it every step).
    inverse_nominal_gain: f64,
    /// `κ = ±r / L0` of each side (left, right): the contraction is `ε0 + κ θ`, the quotient
    /// taken once (the joint's `r θ / L0` divides every call). Kept this small: the C API
    /// embeds the controller in a fixed-size slot.
    contraction_per_rad: [f64; 2],
}

/// `(m(ε), h(ε))` of Eq. 1 for one side at contraction `e` (limited to `>= 0` by the caller,
/// as in [`crate::actuation::muscle::MuscleParams::force`]) with `x = exp(μ e)`.
#[inline(always)]
fn side_law(side: &PairSide, e: f64, x: f64) -> (f64, f64) {
    let c = side.muscle().coefficients();
    (c.k11 - c.k21 * e + c.k31 * x, c.k12 - c.k22 * e + c.k32 * x)
}

/// Eq. 1 at this angle for both sides: `(m_L, h_L, m_R, h_R)` and the pulley radii.
#[derive(Clone, Copy)]
struct Laws {
    ml: f64,
    hl: f64,
    mr: f64,
    hr: f64,
    rl: f64,
    rr: f64,
    p0: f64,
}

impl Laws {
    #[inline]
    fn left(&self, dp: f64) -> f64 {
        self.ml * (self.p0 + dp) + self.hl
    }

    #[inline]
    fn right(&self, dp: f64) -> f64 {
        self.mr * (self.p0 - dp) + self.hr
    }

    /// The pair's torque at ΔP where both muscles pull, N m.
    #[inline]
    fn torque_both(&self, dp: f64) -> f64 {
        self.rl * self.left(dp) - self.rr * self.right(dp)
    }

    /// `1 / (∂τ/∂ΔP)` where both pull: `1 / (r_L m_L + r_R m_R)`.
    #[inline]
    fn inverse_slope(&self) -> f64 {
        1.0 / (self.rl * self.ml + self.rr * self.mr)
    }

    /// The pair's torque at ΔP (pressures inside their caps), N m.
    #[inline]
    fn torque(&self, dp: f64) -> f64 {
        self.rl * self.left(dp).max(0.0) - self.rr * self.right(dp).max(0.0)
    }
}

impl PairModel {
    /// The model `joint` (its muscles, pulleys, P0, supply and load) and `friction_velocity`
    /// v_s (rad/s, in `(0, 10]`) of the smoothed Coulomb friction. The pair must gain torque
    /// with ΔP at θ = 0 (`∂τ/∂ΔP > 0` there), as every valid pair does.
    pub fn new(joint: AntagonisticJointParams, friction_velocity: f64) -> Result<Self, ParamError> {
        let friction_velocity = check("friction_velocity", friction_velocity, 0.0, 10.0, true, false)?;
        let slope = |side: &PairSide| side.pulley_radius() / side.muscle().nominal_length();
        let mut m = PairModel {
            joint,
            inverse_friction_velocity: 1.0 / friction_velocity,
            inverse_nominal_gain: 1.0,
            contraction_per_rad: [slope(joint.left()), -slope(joint.right())],
        };
        let g = m.torque_gain(0.0, 0.0);
        m.inverse_nominal_gain = 1.0 / check("nominal_torque_gain", g, 0.0, f64::INFINITY, true, true)?;
        Ok(m)
    }

    /// The joint model.
    pub fn joint(&self) -> &AntagonisticJointParams {
        &self.joint
    }

    #[inline(always)]
    fn laws(&self, angle: f64) -> Laws {
        let (l, r) = (self.joint.left(), self.joint.right());
        let el = (l.pre_contraction() + self.contraction_per_rad[0] * angle).max(0.0);
        let er = (r.pre_contraction() + self.contraction_per_rad[1] * angle).max(0.0);
        let [xl, xr] = exp_pair([l.muscle().coefficients().mu * el, r.muscle().coefficients().mu * er]);
        let (ml, hl) = side_law(l, el, xl);
        let (mr, hr) = side_law(r, er, xr);
        Laws { ml, hl, mr, hr, rl: l.pulley_radius(), rr: r.pulley_radius(), p0: self.joint.bias_pressure() }
    }

    /// The torque (N m) the muscles must give for the reference: `J θ̈_d` against the model's
    /// gravity `-G sin(θ_d + φ)` and friction `b θ̇_d + τ_c clamp(θ̇_d / v_s, -1, 1)` (Eq. 2
    /// solved for the pair's torque).
    #[inline]
    pub fn reference_torque(&self, r: &Reference) -> f64 {
        let load = self.joint.load();
        let gravity = -load.gravity_torque() * sincos(r.position + load.gravity_angle()).0;
        load.inertia() * r.acceleration - gravity
            + load.viscous_friction() * r.velocity
            + load.coulomb_friction() * (r.velocity * self.inverse_friction_velocity).clamp(-1.0, 1.0)
    }

    /// The ΔP (Pa) at which the pair's static torque at `angle` (rad) is `torque` (N m): the
    /// inverse of `muscle_torque(angle, pressures(ΔP))`, exact in each linear piece;
    /// saturated to [`AntagonisticJointParams::pressure_difference_range`] when the torque is
    /// beyond what the range gives. Where a side's `m(ε) <= 0` (far past its stroke) the
    /// torque is not monotone in ΔP and the range's end nearer the wanted torque is returned.
    #[inline]
    pub fn pressure_difference(&self, angle: f64, torque: f64) -> f64 {
        let w = self.laws(angle);
        let (lo, hi) = self.joint.pressure_difference_range();
        // Both pull: τ = r_L (m_L (P0 + ΔP) + h_L) - r_R (m_R (P0 - ΔP) + h_R), solved as
        // `(τ - τ(0)) · (1 / slope)`: the quotient waits only for the model's exp, so it runs
        // beside the wanted torque's chain (the reference's sin) instead of after it. The
        // common case first: where both pull at that solution, strictly inside the range, the
        // (non-decreasing) torque is `torque` there, so the range's torques bound it and the
        // case analysis below would return it too.
        let both = (torque - w.torque_both(0.0)) * w.inverse_slope();
        if w.ml > 0.0 && w.mr > 0.0 && both > lo && both < hi && w.left(both) >= 0.0 && w.right(both) >= 0.0 {
            return both;
        }
        let (t_lo, t_hi) = (w.torque(lo), w.torque(hi));
        if !(w.ml > 0.0 && w.mr > 0.0) {
            return if (torque - t_lo).abs() <= (torque - t_hi).abs() { lo } else { hi };
        }
        if !(torque > t_lo) {
            return lo;
        }
        if !(torque < t_hi) {
            return hi;
        }
        let dp = if w.left(both) >= 0.0 && w.right(both) >= 0.0 {
            both
        } else if w.left(both) < 0.0 {
            // Left slack: τ = -r_R (m_R (P0 - ΔP) + h_R).
            w.p0 + (torque / w.rr + w.hr) / w.mr
        } else {
            // Right slack: τ = r_L (m_L (P0 + ΔP) + h_L).
            (torque / w.rl - w.hl) / w.ml - w.p0
        };
        dp.clamp(lo, hi)
    }

    /// The feed-forward ΔP (Pa) of the reference: [`pressure_difference`](Self::pressure_difference)
    /// of [`reference_torque`](Self::reference_torque) at θ_d.
    #[inline]
    pub fn feedforward(&self, r: &Reference) -> f64 {
        self.pressure_difference(r.position, self.reference_torque(r))
    }

    /// `∂τ/∂ΔP` (N m per Pa) of the pair at `angle` (rad) and `pressure_difference` ΔP (Pa):
    /// `m_L r_L` while the left muscle pulls and its pressure `P0 + ΔP` is inside `(0, cap_L)`,
    /// plus `m_R r_R` on the same terms for the right (`P0 - ΔP`).
    #[inline]
    pub fn torque_gain(&self, angle: f64, pressure_difference: f64) -> f64 {
        let w = self.laws(angle);
        let (cl, cr) = self.joint.pressure_caps();
        let (pl, pr) = (w.p0 + pressure_difference, w.p0 - pressure_difference);
        let left = if pl > 0.0 && pl < cl && w.left(pressure_difference) > 0.0 { w.ml * w.rl } else { 0.0 };
        let right = if pr > 0.0 && pr < cr && w.right(pressure_difference) > 0.0 { w.mr * w.rr } else { 0.0 };
        left + right
    }

    /// The scheduled b0 over the nominal one: `torque_gain(angle, ΔP) / torque_gain(0, 0)`,
    /// limited to [`INPUT_GAIN_RATIO_RANGE`]. The nominal b0 already carries the inertia (own
    /// or apparent) and the design's `input_gain_scale`; the ratio changes only the muscles' part.
    #[inline]
    pub fn input_gain_ratio(&self, angle: f64, pressure_difference: f64) -> f64 {
        let (lo, hi) = INPUT_GAIN_RATIO_RANGE;
        (self.torque_gain(angle, pressure_difference) * self.inverse_nominal_gain).clamp(lo, hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actuation::joint::JointLoad;
    use crate::actuation::muscle::{MuscleCoefficients, MuscleParams};

    fn elbow() -> AntagonisticJointParams {
        let load = JointLoad::new(0.05, 2.0, 0.3, 0.3, 0.05).unwrap();
        AntagonisticJointParams::new(MuscleParams::festo_mas20(0.3).unwrap(), 0.03, 0.125, 3e5, 6e5, load).unwrap()
    }

    /// Hand-derived: a muscle with `F = 1e-3 P` (N, P in Pa: m = 1e-3 N/Pa, h = 0), r = 0.02 m
    /// on both sides, P0 = 3 bar: τ = 0.02 · 1e-3 · 2ΔP = 4e-5 ΔP, so 2 N m needs ΔP = 0.5 bar.
    /// With `h = -100 N` (k12) each side pulls `200 ± 1e-3 ΔP` N: still 4e-5 ΔP while both
    /// pull, but past ΔP = 2 bar the right one is slack, so 9 N m (2.25 bar if both pulled)
    /// needs `0.02 (200 + 1e-3 ΔP) = 9`, ΔP = 2.5 bar; the range's end, 3 bar, gives 10 N m.
    #[test]
    fn inverts_a_hand_derived_pair() {
        let load = JointLoad::new(0.05, 0.0, 0.0, 0.0, 0.0).unwrap();
        let lin = MuscleCoefficients { k11: 1e-3, k21: 0.0, k31: 0.0, mu: 0.0, k12: 0.0, k22: 0.0, k32: 0.0 };
        let m = MuscleParams::new(lin, 0.3, 0.25, 6e5).unwrap();
        let j = AntagonisticJointParams::new(m, 0.02, 0.1, 3e5, 6e5, load).unwrap();
        let model = PairModel::new(j, 0.01).unwrap();
        assert!((model.pressure_difference(0.1, 2.0) - 0.5e5).abs() < 1e-6);
        assert!((model.torque_gain(0.1, 0.0) - 4e-5).abs() < 1e-15);
        let slack = MuscleCoefficients { k12: -100.0, ..lin };
        let m = MuscleParams::new(slack, 0.3, 0.25, 6e5).unwrap();
        let j = AntagonisticJointParams::new(m, 0.02, 0.1, 3e5, 6e5, load).unwrap();
        let model = PairModel::new(j, 0.01).unwrap();
        assert!((model.pressure_difference(0.0, 2.0) - 0.5e5).abs() < 1e-6);
        assert!((model.pressure_difference(0.0, 9.0) - 2.5e5).abs() < 1e-6, "{}", model.pressure_difference(0.0, 9.0));
        // Past the range's torque (at 3 bar: 0.02 (1e-3 · 6e5 - 100) = 10 N m) it saturates.
        assert_eq!(model.pressure_difference(0.0, 11.0), 3e5);
        assert_eq!(model.pressure_difference(0.0, -11.0), -3e5);
        // The right side slack past 2 bar: only the left's 0.02 · 1e-3 remains.
        assert!((model.torque_gain(0.0, 2.5e5) - 2e-5).abs() < 1e-15);
    }

    /// Past a side's stroke the torque is not monotone in ΔP and the inverse returns the
    /// range's end whose torque is nearer. Linear muscles `m = 1e-3 - 8e-3 ε` N/Pa (h = 0),
    /// pre-contracted 0.1 (m = 2e-4 at θ = 0), r = 0.02 m, L0 = 0.3 m: at θ = 1.5 rad one side
    /// is contracted 0.1 + 0.02 · 1.5 / 0.3 = 0.2 (m = -6e-4: it pushes nothing, its force
    /// clamped at 0) and the other 0 (m = 1e-3), so the torque runs from ∓0.02 · 1e-3 · 6e5 =
    /// ∓12 N m at one end of ΔP = ±3 bar to 0 at the other; -5 or 5 N m is nearer the 0 end,
    /// -10 or 10 N m the 12 N m one.
    #[test]
    fn past_the_stroke_the_nearer_end_is_returned() {
        let load = JointLoad::new(0.05, 0.0, 0.0, 0.0, 0.0).unwrap();
        let c = MuscleCoefficients { k11: 1e-3, k21: 8e-3, k31: 0.0, mu: 0.0, k12: 0.0, k22: 0.0, k32: 0.0 };
        let m = MuscleParams::new(c, 0.3, 0.25, 6e5).unwrap();
        let model = PairModel::new(AntagonisticJointParams::new(m, 0.02, 0.1, 3e5, 6e5, load).unwrap(), 0.01).unwrap();
        for angle in [1.5, -1.5] {
            let t = [model.joint().muscle_torque(angle, 0.0, 6e5), model.joint().muscle_torque(angle, 6e5, 0.0)];
            // Which end gives the 12 N m: the hand values above, whichever side is the slack one.
            let (far, far_end, near_end) = if t[0].abs() > t[1].abs() { (t[0], -3e5, 3e5) } else { (t[1], 3e5, -3e5) };
            assert!((far.abs() - 12.0).abs() < 1e-9, "{angle}: {t:?}");
            let s = far.signum();
            assert_eq!(model.pressure_difference(angle, 5.0 * s), near_end, "{angle}");
            assert_eq!(model.pressure_difference(angle, 10.0 * s), far_end, "{angle}");
        }
    }

    /// Property: over angles across the stroke and torques across (and beyond) what the
    /// pressure range reaches, the forward model of `joint.rs` at the inverted ΔP gives the
    /// torque back, or, beyond reach, the inverse sits at the range's end nearer it.
    #[test]
    fn forward_of_inverse_is_identity_within_saturation() {
        let j = elbow();
        let model = PairModel::new(j, 0.01).unwrap();
        let (lo, hi) = j.pressure_difference_range();
        let (alo, ahi) = j.angle_limits();
        let forward = |a: f64, dp: f64| {
            let (pl, pr) = j.pressures(dp);
            j.muscle_torque(a, pl, pr)
        };
        let mut inside = 0;
        for ia in 0..=40 {
            let a = alo + (ahi - alo) * ia as f64 / 40.0;
            let (t_lo, t_hi) = (forward(a, lo), forward(a, hi));
            for it in 0..=60 {
                let tau = -60.0 + 2.0 * it as f64;
                let dp = model.pressure_difference(a, tau);
                assert!((lo..=hi).contains(&dp));
                if tau > t_lo && tau < t_hi {
                    inside += 1;
                    assert!((forward(a, dp) - tau).abs() < 1e-9 * (1.0 + tau.abs()), "a {a} tau {tau}: {}", forward(a, dp));
                } else {
                    assert_eq!(dp, if tau <= t_lo { lo } else { hi }, "a {a} tau {tau}");
                }
            }
        }
        assert!(inside > 500, "{inside}");
    }

    /// The torque gain is the central finite difference of the forward model in ΔP (also where
    /// a side is slack, at ±1 rad), its ratio at (0, 0) is 1, and it is Eq. 3's `b J` where
    /// both muscles pull.
    #[test]
    fn torque_gain_matches_finite_difference_of_the_joint() {
        let j = elbow();
        let model = PairModel::new(j, 0.01).unwrap();
        let h = 1.0;
        for a in [-1.0, -0.5, 0.0, 0.4, 1.1] {
            for dp in [-2.5e5, -1e5, 0.0, 0.7e5, 2.9e5] {
                let (p1, p2) = (j.pressures(dp + h), j.pressures(dp - h));
                let fd = (j.muscle_torque(a, p1.0, p1.1) - j.muscle_torque(a, p2.0, p2.1)) / (2.0 * h);
                let g = model.torque_gain(a, dp);
                assert!((g - fd).abs() < 1e-6 * fd.abs().max(1e-6), "a {a} dp {dp}: {g} vs {fd}");
            }
            let (pl, pr) = j.pressures(0.0);
            let (el, er) = j.contractions(a);
            let pull = j.left().muscle().force(el, pl) > 0.0 && j.right().muscle().force(er, pr) > 0.0;
            if pull {
                assert!((model.torque_gain(a, 0.0) / (j.input_gain(a) * j.load().inertia()) - 1.0).abs() < 1e-12);
            }
        }
        assert_eq!(model.input_gain_ratio(0.0, 0.0), 1.0);
        assert!(model.input_gain_ratio(1.2, 2.9e5) >= INPUT_GAIN_RATIO_RANGE.0);
    }

    /// The model's Eq. 1 laws (polynomial `exp`) against the muscle's own (`muscle.rs`, libm's
    /// `exp`): the torque gain `m_L r_L + m_R r_R` where both pull, within 1e-13 relative,
    /// over the whole stroke and beyond it (a slack side's contraction limited to 0).
    #[test]
    fn torque_gain_matches_the_muscles_pressure_gain() {
        let j = elbow();
        let model = PairModel::new(j, 0.01).unwrap();
        let (alo, ahi) = j.angle_limits();
        for i in 0..=400 {
            let a = alo - 0.3 + (ahi - alo + 0.6) * i as f64 / 400.0;
            let (el, er) = j.contractions(a);
            let (l, r) = (j.left(), j.right());
            let (pl, pr) = j.pressures(0.0);
            let pulls = |s: &PairSide, e: f64, p: f64| s.muscle().force(e, p) > 0.0;
            let want = if pulls(l, el, pl) { l.muscle().pressure_gain(el) * l.pulley_radius() } else { 0.0 }
                + if pulls(r, er, pr) { r.muscle().pressure_gain(er) * r.pulley_radius() } else { 0.0 };
            let got = model.torque_gain(a, 0.0);
            assert!((got - want).abs() <= 1e-13 * want.abs().max(1e-12), "a {a}: {got} vs {want}");
        }
    }

    /// The reference torque is Eq. 2 solved for the muscles' torque: J θ̈ + G sin(θ + φ) +
    /// b θ̇ + τ_c sat(θ̇ / v_s), written out for J = 0.05, G = 2, φ = 0.3, τ_c = 0.3, b = 0.05.
    #[test]
    fn reference_torque_is_eq2_solved() {
        let model = PairModel::new(elbow(), 0.01).unwrap();
        let r = Reference { position: 0.4, velocity: 0.005, acceleration: 3.0 };
        let expect = 0.05 * 3.0 + 2.0 * libm::sin(0.7) + 0.05 * 0.005 + 0.3 * 0.5;
        assert!((model.reference_torque(&r) - expect).abs() < 1e-12);
        let fast = Reference { velocity: -2.0, ..r };
        let expect = 0.05 * 3.0 + 2.0 * libm::sin(0.7) - 0.1 - 0.3;
        assert!((model.reference_torque(&fast) - expect).abs() < 1e-12);
        assert_eq!(PairModel::new(elbow(), 0.0).unwrap_err().name, "friction_velocity");
    }
}
