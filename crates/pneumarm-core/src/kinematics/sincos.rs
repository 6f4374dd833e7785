//! A branch-free `sin`/`cos` pair that the compiler can vectorise, for batch kinematics.
//!
//! libm's `sincos` branches on the size of its argument and cannot be vectorised, and in a
//! batch of poses it costs more than the kinematics. Here, for `|x| <=` [`POLY_LIMIT`]:
//! - range reduction `x = k π/2 + r`, `|r| <= π/4`, with `k` rounded by adding `1.5·2⁵²`
//!   (its low mantissa bits are then `k mod 4`) and `π/2 = P1 + P2 + P3` split Cody-Waite
//!   style: `P1`, `P2` carry 32 significant bits each, so `k P1` and `k P2` are exact for
//!   `|k| < 2²¹`, and `x - k P1` is exact by Sterbenz's lemma;
//! - the Taylor polynomials of `sin r` to `r¹⁵` and `cos r` to `r¹⁶` (Estrin's scheme in `r²`,
//!   for a short dependency chain: a single pose or one feed-forward waits on it): on
//!   `|r| <= π/4` the truncation errors are below `(π/4)¹⁷/17! < 5e-17` and
//!   `(π/4)¹⁸/18! < 3e-18`, so rounding dominates; the absolute error against the exact value
//!   is below 1e-15 (the unit tests check it against libm);
//! - the quadrant `k mod 4` swaps the pair and flips signs by bit operations, no branch.
//!
//! Outside `±POLY_LIMIT` (and for NaN and infinities) [`sincos`] falls back to libm's
//! `sincos`, which reduces huge arguments exactly; the lane version checks a whole block
//! once and redoes only the lanes that need it.

/// The largest `|x|` the polynomial path takes (`k = x 2/π` stays far below `2²¹`).
pub const POLY_LIMIT: f64 = 1.0e5;

/// `π/2` to 32 significant bits.
const P1: f64 = 1.5707963267341256;
/// The next 32 significant bits of `π/2`.
const P2: f64 = 6.077100506303966e-11;
/// The rest of `π/2` rounded to a double (`P1 + P2 + P3` is `π/2` to ~1e-37).
const P3: f64 = 2.0222662487959506e-21;
/// `1.5·2⁵²`: adding it rounds to an integer held in the low mantissa bits.
const ROUNDER: f64 = 6755399441055744.0;

/// `1/n!` with alternating signs, for `sin`: `-1/3!, 1/5!, …, -1/15!`.
const SIN: [f64; 7] = [
    -1.0 / 6.0,
    1.0 / 120.0,
    -1.0 / 5040.0,
    1.0 / 362880.0,
    -1.0 / 39916800.0,
    1.0 / 6227020800.0,
    -1.0 / 1307674368000.0,
];
/// For `cos`: `1/4!, -1/6!, …, 1/16!`.
const COS: [f64; 7] = [
    1.0 / 24.0,
    -1.0 / 720.0,
    1.0 / 40320.0,
    -1.0 / 3628800.0,
    1.0 / 479001600.0,
    -1.0 / 87178291200.0,
    1.0 / 20922789888000.0,
];

/// `(sin x, cos x)` by the polynomial path, for `|x| <= POLY_LIMIT` (garbage beyond: callers
/// check). Always inlined, so that loops over lanes of it vectorise.
#[inline(always)]
pub fn sincos_poly(x: f64) -> (f64, f64) {
    let shifted = x * core::f64::consts::FRAC_2_PI + ROUNDER;
    let quadrant = shifted.to_bits();
    let k = shifted - ROUNDER;
    let r = ((x - k * P1) - k * P2) - k * P3;
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    // Estrin's scheme in r²: three levels of products instead of Horner's chain of seven.
    let estrin = |k: &[f64; 7]| ((k[0] + r2 * k[1]) + r4 * (k[2] + r2 * k[3])) + r8 * ((k[4] + r2 * k[5]) + r4 * k[6]);
    let (ps, pc) = (estrin(&SIN), estrin(&COS));
    // `r (1 + …)` rather than `r + r (…)`: keeps the sign of -0.
    let s = r * (1.0 + r2 * ps);
    let c = (1.0 - 0.5 * r2) + r4 * pc;
    // Quadrant n: sin x = (s, c, -s, -c)[n], cos x = (c, -s, -c, s)[n].
    let swap = quadrant & 1 == 1;
    let (a, b) = (if swap { c } else { s }, if swap { s } else { c });
    let sin_sign = (quadrant & 2) << 62;
    let cos_sign = (quadrant.wrapping_add(1) & 2) << 62;
    (f64::from_bits(a.to_bits() ^ sin_sign), f64::from_bits(b.to_bits() ^ cos_sign))
}

/// `(sin x, cos x)` for any `x`: the polynomial within `±POLY_LIMIT`, libm beyond (NaN for
/// NaN and infinities, as libm).
#[inline(always)]
pub fn sincos(x: f64) -> (f64, f64) {
    if x.abs() <= POLY_LIMIT {
        sincos_poly(x)
    } else {
        libm::sincos(x)
    }
}

/// [`sincos`] of every lane of `x` into `s` and `c`: the polynomial over all lanes (a loop
/// the compiler vectorises), then libm for the lanes outside `±POLY_LIMIT`, if any.
#[inline(always)]
pub fn sincos_lanes<const L: usize>(x: &[f64; L], s: &mut [f64; L], c: &mut [f64; L]) {
    let mut outside = false;
    for l in 0..L {
        (s[l], c[l]) = sincos_poly(x[l]);
        outside |= !(x[l].abs() <= POLY_LIMIT);
    }
    if outside {
        for l in 0..L {
            if !(x[l].abs() <= POLY_LIMIT) {
                (s[l], c[l]) = libm::sincos(x[l]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::{FRAC_PI_2, PI};

    fn uniform(seed: &mut u64) -> f64 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (*seed >> 11) as f64 / (1u64 << 53) as f64
    }

    fn max_error(xs: impl Iterator<Item = f64>) -> f64 {
        xs.map(|x| {
            let ((s, c), (ls, lc)) = (sincos(x), libm::sincos(x));
            (s - ls).abs().max((c - lc).abs())
        })
        .fold(0.0, f64::max)
    }

    /// The split carries π/2: `P1`, `P2` have at most 32 significant bits (so `k P1`, `k P2`
    /// are exact) and the three add up to libm's π/2.
    #[test]
    fn the_split_of_half_pi_is_exact() {
        for p in [P1, P2] {
            assert_eq!(p.to_bits() & ((1 << 21) - 1), 0, "{p:e} has more than 32 significant bits");
        }
        assert_eq!(P1 + (P2 + P3), FRAC_PI_2);
        assert!(P2 < 2f64.powi(-33) && P3 < 2f64.powi(-65));
    }

    /// Against libm over a million uniform arguments in ±4π (joint angles plus offsets) and
    /// 200 000 in ±POLY_LIMIT: within 1e-15 (libm is within 1 ulp of the exact value).
    #[test]
    fn matches_libm_over_a_large_random_sample() {
        let mut seed = 7;
        let near = max_error((0..1_000_000).map(|_| (uniform(&mut seed) * 2.0 - 1.0) * 4.0 * PI));
        assert!(near < 1e-15, "±4π: max error {near:e}");
        let wide = max_error((0..200_000).map(|_| (uniform(&mut seed) * 2.0 - 1.0) * POLY_LIMIT));
        assert!(wide < 1e-15, "±POLY_LIMIT: max error {wide:e}");
    }

    /// Edge cases: ±0 keep their sign and give cos = 1 exactly; multiples of π/2 (where the
    /// quadrant changes, the reduced argument is ~1e-16 and the sign logic matters) and the
    /// quadrant boundaries ±π/4 + kπ/2 on both sides; the polynomial limit on both sides,
    /// huge arguments (libm's exact reduction), NaN and infinities.
    #[test]
    fn edge_cases_match_libm() {
        assert_eq!(sincos(0.0), (0.0, 1.0));
        let (s, c) = sincos(-0.0);
        assert!(s == 0.0 && s.is_sign_negative() && c == 1.0);
        let mut cases = Vec::new();
        for k in -16i32..=16 {
            let m = k as f64 * FRAC_PI_2;
            let q = m + core::f64::consts::FRAC_PI_4;
            for x in [m, q, f64::from_bits(q.to_bits() + 1), f64::from_bits(q.to_bits() - 1)] {
                cases.push(x);
            }
        }
        cases.extend([PI, -PI, 2.0 * PI, POLY_LIMIT, -POLY_LIMIT, f64::from_bits(POLY_LIMIT.to_bits() + 1)]);
        cases.extend([1e6, -1e6, 1e22, -1e22, 1e300, f64::MAX, f64::MIN_POSITIVE, 5e-324]);
        for x in cases {
            let ((s, c), (ls, lc)) = (sincos(x), libm::sincos(x));
            assert!((s - ls).abs() < 1e-15 && (c - lc).abs() < 1e-15, "x = {x:e}: ({s:e}, {c:e}) vs ({ls:e}, {lc:e})");
        }
        let (s, c) = sincos(PI);
        assert!((s - libm::sin(PI)).abs() < 1e-30 && c == -1.0, "sin π = {s:e}, the double π's offset from π");
        for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let (s, c) = sincos(x);
            assert!(s.is_nan() && c.is_nan());
        }
    }

    /// The lane version equals the scalar one lane by lane, including lanes that need libm
    /// beside lanes that do not.
    #[test]
    fn lanes_equal_the_scalar_path() {
        let x = [0.3, -2.9, 1e7, 3.0, f64::NAN, -1e-300, 7.5, -POLY_LIMIT];
        let (mut s, mut c) = ([0.0; 8], [0.0; 8]);
        sincos_lanes(&x, &mut s, &mut c);
        for l in 0..8 {
            let (es, ec) = sincos(x[l]);
            assert!(s[l].to_bits() == es.to_bits() && c[l].to_bits() == ec.to_bits(), "lane {l}");
        }
    }
}
