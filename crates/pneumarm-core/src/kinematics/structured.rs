//! Forward kinematics that exploits the modified-DH structure (Eq. 4), one pose or a batch.
//!
//! Link `i` is `RotX(α_{i-1}) TransX(a_{i-1}) RotZ(θ_i) TransZ(d_i)`, so appending it to a
//! pose `(R, p)` needs no generic 4×4 product: `p += a R e_x`; `RotX` turns columns `y, z`
//! of `R` in their plane by `α`; `RotZ` turns columns `x, y` by `θ`; `p += d R e_z`. That is
//! at most 30 multiplications per link against 36 for a rotation product plus the link's
//! own construction, and terms with `a = 0`, `d = 0` or `α = 0` are skipped (skipping them
//! changes no bit: they add exact zeros). The first link from the identity is the link
//! transform itself.
//!
//! Table 1's twists are quarter and half turns. When an arm's twists are exactly those
//! doubles ([`Arm::paper`] and every arm from Python), `RotX(α)` only renames and negates the
//! columns `y, z`, and links 1-2 are written out from the identity with their zeros, so per
//! link only `RotZ(θ)` multiplies (12 multiplications); the plane rotation by the cached
//! `(sin α, cos α)` would add products with `cos(±π/2) ≈ 6e-17` and `sin π ≈ 1.2e-16`, so
//! the two differ by round-off only. Twists that [`Arm::new`] accepts within 1e-12 of Table 1
//! but that are not its doubles take the general plane rotations.
//!
//! The batch lays poses out as structure-of-arrays blocks of [`LANES`], so every line below
//! is a loop over lanes that the compiler vectorises, with the branch-free polynomial
//! [`sincos`](crate::kinematics::sincos) (libm's cannot be vectorised). Single poses use the
//! same code with one lane set per joint angle, so a batch and one pose agree bit for bit.
//! The functions are `#[inline(always)]`: a caller compiled for wider vectors (for example a
//! `#[target_feature(enable = "avx2")]` wrapper) gets them vectorised for its width.

use crate::kinematics::closed_form::{Arm, Pose, JOINTS};
use crate::kinematics::sincos::sincos_lanes;

/// Poses per structure-of-arrays block (8: one AVX-512 vector, two AVX2, four SSE2).
pub const LANES: usize = 8;

/// Rotations (`r[i][j][lane]`, row-major) and translations (`p[i][lane]`) of a block.
struct Block<const L: usize> {
    r: [[[f64; L]; 3]; 3],
    p: [[f64; L]; 3],
}

impl<const L: usize> Block<L> {
    /// The first link `RotX(α) TransX(a) RotZ(θ) TransZ(d)` from `(sin, cos)` of its twist and
    /// of its angles (the same entries as `DhRow::transform_of`).
    #[inline(always)]
    fn first(sa: f64, ca: f64, a: f64, d: f64, st: &[f64; L], ct: &[f64; L]) -> Self {
        let mut b = Block { r: [[[0.0; L]; 3]; 3], p: [[a; L], [-sa * d; L], [ca * d; L]] };
        for l in 0..L {
            b.r[0][0][l] = ct[l];
            b.r[0][1][l] = -st[l];
            b.r[1][0][l] = st[l] * ca;
            b.r[1][1][l] = ct[l] * ca;
            b.r[1][2][l] = -sa;
            b.r[2][0][l] = st[l] * sa;
            b.r[2][1][l] = ct[l] * sa;
            b.r[2][2][l] = ca;
        }
        b
    }

    /// Appends one link: two plane rotations and up to two translations per row.
    #[inline(always)]
    fn append(&mut self, sa: f64, ca: f64, a: f64, d: f64, st: &[f64; L], ct: &[f64; L]) {
        for i in 0..3 {
            let (p, row) = (&mut self.p[i], &mut self.r[i]);
            if a != 0.0 {
                for l in 0..L {
                    p[l] += a * row[0][l];
                }
            }
            if sa != 0.0 || ca != 1.0 {
                for l in 0..L {
                    let (y, z) = (row[1][l], row[2][l]);
                    row[1][l] = ca * y + sa * z;
                    row[2][l] = ca * z - sa * y;
                }
            }
            for l in 0..L {
                let (x, y) = (row[0][l], row[1][l]);
                row[0][l] = ct[l] * x + st[l] * y;
                row[1][l] = ct[l] * y - st[l] * x;
            }
            if d != 0.0 {
                for l in 0..L {
                    p[l] += d * row[2][l];
                }
            }
        }
    }

    /// `self · tool` for every lane.
    #[inline(always)]
    fn then(&mut self, tool: &Pose) {
        for i in 0..3 {
            let row = self.r[i];
            for l in 0..L {
                self.p[i][l] += row[0][l] * tool.p[0] + row[1][l] * tool.p[1] + row[2][l] * tool.p[2];
            }
            for j in 0..3 {
                for l in 0..L {
                    self.r[i][j][l] = row[0][l] * tool.r[0][j] + row[1][l] * tool.r[1][j] + row[2][l] * tool.r[2][j];
                }
            }
        }
    }

    /// Links 1 and 2 of Table 1 from the identity (`α_0 = a_0 = d_1 = 0`, `α_1 = -π/2`,
    /// `a_1 = 0`): `RotZ(θ1) RotX(-π/2) RotZ(θ2) TransZ(d2)` written out, with its zeros.
    #[inline(always)]
    fn table1_first(d2: f64, s: &[[f64; L]; JOINTS], c: &[[f64; L]; JOINTS]) -> Self {
        let mut b = Block { r: [[[0.0; L]; 3]; 3], p: [[0.0; L]; 3] };
        for l in 0..L {
            let (s1, c1, s2, c2) = (s[0][l], c[0][l], s[1][l], c[1][l]);
            b.r[0][0][l] = c1 * c2;
            b.r[0][1][l] = -(s2 * c1);
            b.r[0][2][l] = -s1;
            b.r[1][0][l] = s1 * c2;
            b.r[1][1][l] = -(s2 * s1);
            b.r[1][2][l] = c1;
            b.r[2][0][l] = -s2;
            b.r[2][1][l] = -c2;
            b.p[0][l] = -(d2 * s1);
            b.p[1][l] = d2 * c1;
        }
        b
    }

    /// Appends `RotX(α) RotZ(θ)` for an exact quarter or half turn `α`, in each row `(x, y, z)`:
    /// the twist only renames and negates columns (`-π/2`: `(y, z) → (-z, y)`; `π/2`:
    /// `(z, -y)`; `π`: `(-y, -z)`), so only `θ`'s rotation multiplies.
    #[inline(always)]
    fn turn(&mut self, twist: Twist, st: &[f64; L], ct: &[f64; L]) {
        for row in &mut self.r {
            for l in 0..L {
                let (x, y, z) = (row[0][l], row[1][l], row[2][l]);
                let (y, z) = match twist {
                    Twist::MinusHalf => (-z, y),
                    Twist::Half => (z, -y),
                    Twist::Full => (-y, -z),
                };
                row[0][l] = ct[l] * x + st[l] * y;
                row[1][l] = ct[l] * y - st[l] * x;
                row[2][l] = z;
            }
        }
    }

    /// `p += k R e_axis` (`axis` 0 for `TransX` before the link's rotation, 2 for `TransZ`
    /// after it).
    #[inline(always)]
    fn translate(&mut self, axis: usize, k: f64) {
        for i in 0..3 {
            for l in 0..L {
                self.p[i][l] += k * self.r[i][axis][l];
            }
        }
    }

    fn pose(&self, l: usize) -> Pose {
        Pose { r: core::array::from_fn(|i| core::array::from_fn(|j| self.r[i][j][l])), p: core::array::from_fn(|i| self.p[i][l]) }
    }
}

/// `(sin, cos)` of `θ_j + offset_j` for joint `j` and lane `l`, as `[j][l]`.
#[inline(always)]
fn joint_sincos<const L: usize>(arm: &Arm, q: &[[f64; JOINTS]; L]) -> ([[f64; L]; JOINTS], [[f64; L]; JOINTS]) {
    let mut s = [[0.0; L]; JOINTS];
    let mut c = [[0.0; L]; JOINTS];
    if L == 1 {
        // One pose: the six angles are the lanes.
        let angle: [f64; JOINTS] = core::array::from_fn(|j| q[0][j] + arm.rows()[j].offset);
        let (mut s6, mut c6) = ([0.0; JOINTS], [0.0; JOINTS]);
        sincos_lanes(&angle, &mut s6, &mut c6);
        for j in 0..JOINTS {
            (s[j][0], c[j][0]) = (s6[j], c6[j]);
        }
        return (s, c);
    }
    for (j, row) in arm.rows().iter().enumerate() {
        let angle: [f64; L] = core::array::from_fn(|l| q[l][j] + row.offset);
        sincos_lanes(&angle, &mut s[j], &mut c[j]);
    }
    (s, c)
}

/// An exact quarter or half turn about x: a twist of Table 1 after the first link.
#[derive(Clone, Copy)]
enum Twist {
    /// `α = -π/2`.
    MinusHalf,
    /// `α = π/2`.
    Half,
    /// `α = π`.
    Full,
}

/// Table 1's chain (the structure [`Arm::new`] enforces, with twists equal to Table 1's
/// doubles): links 1-2 written out from the identity, then `TransX(a2)` and the exact turns.
/// Against the general plane rotation by the cached `(sin α, cos α)` this drops the terms
/// in `cos(±π/2) ≈ 6e-17` and `sin π ≈ 1.2e-16`, so entries differ by rounding only.
#[inline(always)]
fn table1_chain<const L: usize>(arm: &Arm, s: &[[f64; L]; JOINTS], c: &[[f64; L]; JOINTS],
                                visit: &mut impl FnMut(usize, &Block<L>)) -> Block<L> {
    let rows = arm.rows();
    visit(0, &Block::first(0.0, 1.0, 0.0, 0.0, &s[0], &c[0]));
    let mut b = Block::table1_first(rows[1].d, s, c);
    visit(1, &b);
    b.translate(0, rows[2].a);
    b.turn(Twist::Full, &s[2], &c[2]);
    visit(2, &b);
    b.turn(Twist::MinusHalf, &s[3], &c[3]);
    b.translate(2, rows[3].d);
    visit(3, &b);
    b.turn(Twist::Half, &s[4], &c[4]);
    visit(4, &b);
    b.turn(Twist::MinusHalf, &s[5], &c[5]);
    visit(5, &b);
    b
}

/// Frames `0T1 … 0Tn` of the lanes, through `visit(link, block)` after each link: Table 1's
/// exact turns when the arm has them, the general plane rotations otherwise.
#[inline(always)]
fn chain<const L: usize>(arm: &Arm, q: &[[f64; JOINTS]; L], mut visit: impl FnMut(usize, &Block<L>)) -> Block<L> {
    let (s, c) = joint_sincos(arm, q);
    if arm.exact_twists() {
        return table1_chain(arm, &s, &c, &mut visit);
    }
    let (rows, twists) = (arm.rows(), arm.twists());
    let mut b = Block::first(twists[0].0, twists[0].1, rows[0].a, rows[0].d, &s[0], &c[0]);
    visit(0, &b);
    for j in 1..JOINTS {
        b.append(twists[j].0, twists[j].1, rows[j].a, rows[j].d, &s[j], &c[j]);
        visit(j, &b);
    }
    b
}

/// Link frames `0T1 … 0T6` of one pose (Eq. 5), by plane rotations.
pub(crate) fn frames(arm: &Arm, q: &[f64; JOINTS]) -> [Pose; JOINTS] {
    let mut out = [Pose::IDENTITY; JOINTS];
    chain::<1>(arm, &[*q], |j, b| out[j] = b.pose(0));
    out
}

/// Tool pose `0T6 · tool` of one pose, by plane rotations.
#[inline]
pub(crate) fn forward(arm: &Arm, q: &[f64; JOINTS]) -> Pose {
    let mut b = chain::<1>(arm, &[*q], |_, _| ());
    if let Some(t) = arm.tool_if_set() {
        b.then(t);
    }
    b.pose(0)
}

/// Tool poses of `L` configurations as row-major 4×4 matrices (last row `0 0 0 1`).
#[inline(always)]
fn forward_lanes<const L: usize>(arm: &Arm, q: &[[f64; JOINTS]; L], out: &mut [[f64; 16]]) {
    let mut b = chain(arm, q, |_, _| ());
    if let Some(t) = arm.tool_if_set() {
        b.then(t);
    }
    for (l, m) in out.iter_mut().enumerate().take(L) {
        *m = [
            b.r[0][0][l], b.r[0][1][l], b.r[0][2][l], b.p[0][l],
            b.r[1][0][l], b.r[1][1][l], b.r[1][2][l], b.p[1][l],
            b.r[2][0][l], b.r[2][1][l], b.r[2][2][l], b.p[2][l],
            0.0, 0.0, 0.0, 1.0,
        ];
    }
}

impl Arm {
    /// Tool poses of every configuration in `q` (rad) into `out` as row-major 4×4 matrices
    /// (the first `min(q.len(), out.len())` of each), [`LANES`] at a time, vectorised; equal
    /// bit for bit to [`forward`](Arm::forward) of each. Always inlined so that a caller's
    /// target features apply.
    #[inline(always)]
    pub fn forward_batch(&self, q: &[[f64; JOINTS]], out: &mut [[f64; 16]]) {
        let n = q.len().min(out.len());
        let (q, out) = (&q[..n], &mut out[..n]);
        let mut blocks = q.chunks_exact(LANES);
        let mut outs = out.chunks_exact_mut(LANES);
        for (qb, ob) in (&mut blocks).zip(&mut outs) {
            forward_lanes::<LANES>(self, qb.try_into().expect("a whole block"), ob);
        }
        let (rest, rest_out) = (blocks.remainder(), outs.into_remainder());
        if !rest.is_empty() {
            let mut padded = [[0.0; JOINTS]; LANES];
            padded[..rest.len()].copy_from_slice(rest);
            forward_lanes::<LANES>(self, &padded, rest_out);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::dh::modified_forward;

    fn sample(k: usize) -> [f64; JOINTS] {
        core::array::from_fn(|i| ((k * 7 + i * 13) as f64 * 0.6180339887).fract() * 7.0 - 3.5)
    }

    fn max_difference(a: &Pose, b: &Pose) -> f64 {
        (0..3).flat_map(|i| (0..4).map(move |j| (i, j)))
            .map(|(i, j)| if j == 3 { (a.p[i] - b.p[i]).abs() } else { (a.r[i][j] - b.r[i][j]).abs() })
            .fold(0.0, f64::max)
    }

    fn tool() -> Pose {
        Pose::from_rpy([0.01, -0.02, 0.12], 0.3, -0.2, 1.1)
    }

    /// Against the generic product of 4×4 link transforms with libm's sincos
    /// (`dh::modified_forward`, which knows nothing of the structure): within 1e-14 for
    /// two arms, with and without a tool, frame by frame.
    #[test]
    fn matches_the_generic_product_of_link_transforms() {
        for arm in [Arm::paper(0.06, 0.3, 0.25).unwrap(), Arm::paper(0.0, 0.41, 0.17).unwrap()] {
            let with_tool = arm.with_tool(tool()).unwrap();
            for k in 0..2000 {
                let q = sample(k);
                let f = arm.frames(&q);
                for j in 0..JOINTS {
                    let e = modified_forward(&arm.rows()[..=j], &q[..=j]);
                    assert!(max_difference(&f[j], &e) < 1e-14, "k {k} frame {j}");
                }
                let e = modified_forward(arm.rows(), &q).compose(&tool());
                assert!(max_difference(&with_tool.forward(&q), &e) < 1e-14, "k {k} with tool");
            }
        }
    }

    /// `RotX(α) TransX(a) RotZ(θ) TransZ(d)` of Eq. 4 as the product of its four elementary
    /// 4×4 homogeneous matrices (std's `sin`/`cos`), written here independently of `dh.rs`.
    fn elementary_link(alpha: f64, a: f64, theta: f64, d: f64) -> [[f64; 4]; 4] {
        let (sa, ca, st, ct) = (alpha.sin(), alpha.cos(), theta.sin(), theta.cos());
        let rot_x = [[1.0, 0.0, 0.0, 0.0], [0.0, ca, -sa, 0.0], [0.0, sa, ca, 0.0], [0.0, 0.0, 0.0, 1.0]];
        let trans_x = [[1.0, 0.0, 0.0, a], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]];
        let rot_z = [[ct, -st, 0.0, 0.0], [st, ct, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]];
        let trans_z = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, d], [0.0, 0.0, 0.0, 1.0]];
        product(&product(&product(&rot_x, &trans_x), &rot_z), &trans_z)
    }

    fn product(a: &[[f64; 4]; 4], b: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
        core::array::from_fn(|i| core::array::from_fn(|j| (0..4).map(|k| a[i][k] * b[k][j]).sum()))
    }

    fn deviation(pose: &Pose, m: &[[f64; 4]; 4]) -> f64 {
        let rows = (0..3).flat_map(|i| (0..3).map(move |j| (i, j)));
        let r = rows.map(|(i, j)| (pose.r[i][j] - m[i][j]).abs()).fold(0.0, f64::max);
        (0..3).map(|i| (pose.p[i] - m[i][3]).abs()).fold(r, f64::max)
    }

    /// Table 1's exact turns (and, for an arm whose twist is 1e-13 off Table 1's double, the
    /// general plane rotations) against the general product of 4×4 homogeneous transforms:
    /// every frame, the tool pose and the batch within 1e-12 over 5000 random configurations
    /// in ±2π per arm (two link sets, with and without a tool).
    #[test]
    fn exact_turns_equal_the_general_product_over_random_angles() {
        let mut seed = 11u64;
        let mut uniform = move || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut off = *Arm::paper(0.06, 0.3, 0.25).unwrap().rows();
        off[3].alpha += 1e-13;
        let arms = [Arm::paper(0.06, 0.3, 0.25).unwrap(), Arm::paper(0.0, 0.41, 0.17).unwrap(), Arm::new(off).unwrap()];
        assert_eq!(arms.map(|a| a.exact_twists()), [true, true, false]);
        let tool_matrix = {
            let t = tool();
            core::array::from_fn(|i| if i == 3 { [0.0, 0.0, 0.0, 1.0] } else { [t.r[i][0], t.r[i][1], t.r[i][2], t.p[i]] })
        };
        for arm in arms {
            let with_tool = arm.with_tool(tool()).unwrap();
            let q: Vec<[f64; JOINTS]> = (0..5000).map(|_| core::array::from_fn(|_| (uniform() * 2.0 - 1.0) * 2.0 * core::f64::consts::PI)).collect();
            let mut batch = vec![[0.0; 16]; q.len()];
            with_tool.forward_batch(&q, &mut batch);
            for (k, q) in q.iter().enumerate() {
                let mut m = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]];
                let frames = arm.frames(q);
                for (j, row) in arm.rows().iter().enumerate() {
                    m = product(&m, &elementary_link(row.alpha, row.a, q[j] + row.offset, row.d));
                    assert!(deviation(&frames[j], &m) < 1e-12, "k {k} frame {j}");
                }
                assert!(deviation(&arm.forward(q), &m) < 1e-12, "k {k}");
                let m = product(&m, &tool_matrix);
                assert!(deviation(&with_tool.forward(q), &m) < 1e-12, "k {k} with tool");
                assert!(batch[k].iter().enumerate().all(|(e, v)| (v - m[e / 4][e % 4]).abs() < 1e-12), "k {k} batch");
            }
        }
    }

    /// The batch equals the single-pose path bit for bit, for whole blocks and a remainder,
    /// with and without a tool; entries past `q.len()` are left alone.
    #[test]
    fn batch_equals_single_poses_bit_for_bit() {
        for arm in [Arm::paper(0.06, 0.3, 0.25).unwrap(), Arm::paper(0.06, 0.3, 0.25).unwrap().with_tool(tool()).unwrap()] {
            let q: Vec<[f64; JOINTS]> = (0..3 * LANES + 5).map(sample).collect();
            let mut out = vec![[f64::NAN; 16]; q.len() + 2];
            arm.forward_batch(&q, &mut out);
            for (k, (q, m)) in q.iter().zip(&out).enumerate() {
                let p = arm.forward(q);
                let want = [p.r[0][0], p.r[0][1], p.r[0][2], p.p[0], p.r[1][0], p.r[1][1], p.r[1][2], p.p[1],
                            p.r[2][0], p.r[2][1], p.r[2][2], p.p[2], 0.0, 0.0, 0.0, 1.0];
                assert!(m.iter().zip(&want).all(|(a, b)| a.to_bits() == b.to_bits()), "pose {k}");
            }
            assert!(out[q.len()..].iter().flatten().all(|v| v.is_nan()));
        }
    }

    /// Huge angles take libm's exact reduction lane by lane: the pose at `θ + 2π·10⁸` is the
    /// pose at `θ` to the precision of the argument itself.
    #[test]
    fn huge_angles_in_a_batch() {
        let arm = Arm::paper(0.06, 0.3, 0.25).unwrap();
        let base = sample(3);
        let turns = 2.0 * core::f64::consts::PI * 1e8;
        let q: Vec<[f64; JOINTS]> = (0..LANES).map(|l| if l % 3 == 0 { base.map(|v| v + turns) } else { base }).collect();
        let mut out = vec![[0.0; 16]; LANES];
        arm.forward_batch(&q, &mut out);
        for (l, m) in out.iter().enumerate() {
            let want = arm.forward(&base);
            assert!((0..3).all(|i| (m[4 * i + 3] - want.p[i]).abs() < 1e-6), "lane {l}");
        }
    }
}
