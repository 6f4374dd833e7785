//! Modified-DH (Craig) kinematics of the 6-DOF arm (paper Eqs. 4-12, Table 1).
//!
//! Link `i` is `RotX(α_{i-1}) TransX(a_{i-1}) RotZ(θ_i + offset_i) TransZ(d_i)` (Eq. 4). The
//! default chain is Table 1 with `d2, a2, d4` and offsets `(0, +90°, -90°, 0, 0, 0)`: only with
//! those offsets does the product of Table 1 equal the closed form Eq. 6 (at `θ = 0` the table
//! as printed gives `p = (a2, d2, d4)`, Eq. 6 gives `(0, d2, -(a2 + d4))`, the arm hanging).
//! Joint angles in this API are the paper's `θ` (offsets are added inside).
//!
//! Inverse kinematics is closed form for this chain (wrist centre at the origin of frames
//! 4-6). Where the printed Eqs. 9-11 use half-angle forms with a `±` that loses quadrants,
//! we use the equivalent `atan2` forms derived from Eq. 6:
//! - Eq. 8: `r² = a2² + d2² + d4² + 2 a2 d4 cos θ3`, so `θ3 = ±acos(…)`;
//! - `(p_x, p_y) = ρ (c1, s1) + d2 (-s1, c1)` with `ρ = ±sqrt(p_x² + p_y² - d2²)` gives θ1;
//! - `ρ = -(a2 + d4 c3) s2 + d4 s3 c2`, `p_z = -(a2 + d4 c3) c2 - d4 s3 s2` is linear in
//!   `(s2, c2)` and gives θ2;
//! - the wrist (Eq. 12): `R_3^6 = R_y(θ4) R_z(θ5) R_y(θ6) R_x(-90°)`, a Y-Z-Y Euler set. At
//!   the singularities `θ5 = 0` and `180°` we set `θ4 = 0` as the paper does. The second
//!   wrist branch of each arm branch is the first with `θ5 → -θ5`, `θ4, θ6 → +π`.
//!
//!
//! An optional fixed tool pose follows frame 6 (identity by default): `forward`, the
//! Jacobians and the full IK then refer to the tool point, `frames` stays the joint frames and
//! position IK the wrist centre (the wrist angles it leaves at 0 fix no tool direction).
//!
//! ```
//! use pneumarm_core::kinematics::closed_form::Arm;
//! let arm = Arm::paper(0.06, 0.30, 0.25).unwrap();
//! let p = arm.forward(&[0.0; 6]).position();
//! assert!((p[2] + 0.55).abs() < 1e-12); // Eq. 6 at θ = 0: hanging straight down
//! ```

pub use crate::kinematics::dh::DhRow;
use crate::error::{check, finite, non_negative, ParamError};
use crate::MAX_JOINTS;
use core::f64::consts::{FRAC_PI_2, PI};
use libm::{acos, atan2, cos, sin, sqrt};

/// Number of joints.
pub const JOINTS: usize = 6;

/// A homogeneous transform: rotation `r` (row-major) and translation `p`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Rotation matrix, row-major.
    pub r: [[f64; 3]; 3],
    /// Translation, m.
    pub p: [f64; 3],
}

impl Pose {
    /// The identity.
    pub const IDENTITY: Pose = Pose { r: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], p: [0.0; 3] };

    /// Translation, m.
    pub fn position(&self) -> [f64; 3] {
        self.p
    }

    /// `self * other`.
    pub fn compose(&self, o: &Pose) -> Pose {
        let mut r = [[0.0; 3]; 3];
        let mut p = self.p;
        for i in 0..3 {
            for j in 0..3 {
                r[i][j] = self.r[i][0] * o.r[0][j] + self.r[i][1] * o.r[1][j] + self.r[i][2] * o.r[2][j];
            }
            p[i] += self.r[i][0] * o.p[0] + self.r[i][1] * o.p[1] + self.r[i][2] * o.p[2];
        }
        Pose { r, p }
    }

    /// The inverse rigid transform `(Rᵀ, -Rᵀ p)`.
    pub fn inverse(&self) -> Pose {
        let r: [[f64; 3]; 3] = core::array::from_fn(|i| core::array::from_fn(|j| self.r[j][i]));
        let p = core::array::from_fn(|i| -(r[i][0] * self.p[0] + r[i][1] * self.p[1] + r[i][2] * self.p[2]));
        Pose { r, p }
    }

    /// `self * p` for a point `p`.
    pub fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        core::array::from_fn(|i| self.p[i] + self.r[i][0] * p[0] + self.r[i][1] * p[1] + self.r[i][2] * p[2])
    }

    /// Rotation from roll, pitch, yaw (rad): `R = R_z(yaw) R_y(pitch) R_x(roll)`.
    pub fn from_rpy(position: [f64; 3], roll: f64, pitch: f64, yaw: f64) -> Pose {
        let (sr, cr, sp, cp, sy, cy) = (sin(roll), cos(roll), sin(pitch), cos(pitch), sin(yaw), cos(yaw));
        Pose {
            r: [
                [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                [-sp, cp * sr, cp * cr],
            ],
            p: position,
        }
    }
}

/// How far a rotation may be from orthonormal (max entry of `RᵀR - I`, and `|det R - 1|`).
pub const ORTHONORMAL_TOLERANCE: f64 = 1e-9;

/// Checks that `pose` is finite (`translation` names the parameter) and its rotation proper
/// and orthonormal to [`ORTHONORMAL_TOLERANCE`] (`rotation` names it, the value is the
/// deviation): fixed poses enter every product, so a sheared one would corrupt every frame.
pub(crate) fn check_pose(rotation: &'static str, translation: &'static str, pose: &Pose) -> Result<(), ParamError> {
    for v in pose.p {
        finite(translation, v)?;
    }
    for v in pose.r.iter().flatten() {
        finite(rotation, *v)?;
    }
    let r = &pose.r;
    let mut deviation: f64 = 0.0;
    for i in 0..3 {
        for j in 0..3 {
            let dot = r[0][i] * r[0][j] + r[1][i] * r[1][j] + r[2][i] * r[2][j];
            deviation = deviation.max((dot - if i == j { 1.0 } else { 0.0 }).abs());
        }
    }
    let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1]) - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
        + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
    check(rotation, deviation.max((det - 1.0).abs()), 0.0, ORTHONORMAL_TOLERANCE, false, false).map(|_| ())
}

/// The 6-DOF arm: a validated modified-DH chain of the Table 1 structure, and an optional
/// fixed tool pose after frame 6.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arm {
    rows: [DhRow; JOINTS],
    /// `(sin α, cos α)` of each row, cached: forward kinematics is on every hot path.
    twists: [(f64, f64); JOINTS],
    /// Whether every twist is exactly Table 1's double (`0`, `±π/2`, `π`): forward kinematics
    /// then turns by them as exact quarter and half turns (structured.rs); a twist within
    /// the accepted 1e-12 of Table 1 but not equal to it takes the general plane rotation.
    exact_twists: bool,
    d2: f64,
    a2: f64,
    d4: f64,
    /// `None` for the identity, so the default arm pays no extra product.
    tool: Option<Pose>,
}

/// One inverse-kinematics solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSolution {
    /// Joint angles, rad.
    pub angles: [f64; JOINTS],
    /// Whether every angle is within its limits.
    pub within_limits: bool,
    /// Whether the wrist is singular (θ5 = 0 or 180°) and θ4 was set to 0.
    pub wrist_singular: bool,
}

/// Inverse-kinematics outcome: up to 8 branches, or how far outside the workspace the
/// target lies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IkResult {
    /// `count` valid entries at the front of `solutions`.
    Solutions {
        /// Solutions (position IK fills the wrist angles with 0).
        solutions: [IkSolution; 8],
        /// How many are valid.
        count: usize,
    },
    /// The wrist centre is out of reach by `distance` metres.
    Unreachable {
        /// Distance from the target to the reachable set, m (lower bound, > 0).
        distance: f64,
    },
}

impl IkResult {
    /// The within-limits solution closest to `seed` (sum of absolute angle differences,
    /// each wrapped to ±π), for following a path branch by branch; `None` if none is.
    pub fn nearest(&self, seed: &[f64; JOINTS]) -> Option<IkSolution> {
        let IkResult::Solutions { solutions, count } = self else { return None };
        let distance = |s: &IkSolution| s.angles.iter().zip(seed).map(|(a, b)| wrap(a - b).abs()).sum::<f64>();
        solutions[..*count]
            .iter()
            .filter(|s| s.within_limits)
            .min_by(|a, b| distance(a).total_cmp(&distance(b)))
            .copied()
    }
}

const EMPTY: IkSolution = IkSolution { angles: [0.0; JOINTS], within_limits: false, wrist_singular: false };

impl Arm {
    /// Table 1 with the offsets that match Eq. 6 and limits of ±π.
    pub fn paper(d2: f64, a2: f64, d4: f64) -> Result<Self, ParamError> {
        let lim = |offset| DhRow { alpha: 0.0, a: 0.0, d: 0.0, offset, min: -PI, max: PI };
        let mut rows = [lim(0.0); JOINTS];
        rows[1] = DhRow { alpha: -FRAC_PI_2, d: d2, offset: FRAC_PI_2, ..lim(0.0) };
        rows[2] = DhRow { alpha: PI, a: a2, offset: -FRAC_PI_2, ..lim(0.0) };
        rows[3] = DhRow { alpha: -FRAC_PI_2, d: d4, ..lim(0.0) };
        rows[4] = DhRow { alpha: FRAC_PI_2, ..lim(0.0) };
        rows[5] = DhRow { alpha: -FRAC_PI_2, ..lim(0.0) };
        Self::new(rows)
    }

    /// A chain of the Table 1 structure with its own lengths, offsets and limits. Every
    /// entry must be finite, `min <= max`, `d2`, `a2`, `d4` >= 0 with `a2, d4 > 0`; the twists
    /// and zero entries must be those of Table 1 (the closed-form IK relies on them).
    pub fn new(rows: [DhRow; JOINTS]) -> Result<Self, ParamError> {
        let twist = [0.0, -FRAC_PI_2, PI, -FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2];
        for (i, r) in rows.iter().enumerate() {
            for (name, v) in [("alpha", r.alpha), ("a", r.a), ("d", r.d), ("offset", r.offset), ("min", r.min), ("max", r.max)] {
                finite(name, v)?;
            }
            check("max (joint limit)", r.max, r.min, f64::INFINITY, false, true)?;
            if (r.alpha - twist[i]).abs() > 1e-12 {
                return Err(ParamError { name: "alpha (Table 1 twist)", value: r.alpha, min: twist[i], max: twist[i], min_open: false, max_open: false });
            }
        }
        let d2 = non_negative("d2", rows[1].d)?;
        let a2 = crate::error::positive("a2", rows[2].a)?;
        let d4 = crate::error::positive("d4", rows[3].d)?;
        for (i, r) in rows.iter().enumerate() {
            let stray = if i == 2 { 0.0 } else { r.a };
            let stray = if i == 1 || i == 3 { stray } else { stray.abs() + r.d.abs() };
            if stray != 0.0 {
                return Err(ParamError { name: "a/d (Table 1 structure: only a2, d2, d4 may be non-zero)", value: stray, min: 0.0, max: 0.0, min_open: false, max_open: false });
            }
        }
        let exact_twists = rows.iter().zip(&twist).all(|(r, t)| r.alpha == *t);
        Ok(Arm { rows, twists: rows.map(|r| libm::sincos(r.alpha)), exact_twists, d2, a2, d4, tool: None })
    }

    /// The same chain with a fixed `tool` pose after frame 6 (proper orthonormal rotation,
    /// finite translation in m).
    pub fn with_tool(&self, tool: Pose) -> Result<Self, ParamError> {
        check_pose("tool.rotation", "tool.translation", &tool)?;
        Ok(Arm { tool: Some(tool), ..*self })
    }

    /// The tool pose in frame 6 (the identity unless set).
    pub fn tool(&self) -> Pose {
        self.tool.unwrap_or(Pose::IDENTITY)
    }

    /// The same chain with joint limits `(min, max)` per joint (rad, finite, min <= max).
    pub fn with_limits(&self, limits: [(f64, f64); JOINTS]) -> Result<Self, ParamError> {
        let mut rows = self.rows;
        for (r, (lo, hi)) in rows.iter_mut().zip(limits) {
            r.min = lo;
            r.max = hi;
        }
        Self::new(rows).map(|a| Arm { tool: self.tool, ..a })
    }

    /// The DH rows.
    pub fn rows(&self) -> &[DhRow; JOINTS] {
        &self.rows
    }

    /// Pose of every link frame `0T1 … 0T6` (Eq. 5), without the tool.
    /// By plane rotations, see [`structured`](crate::kinematics::structured).
    pub fn frames(&self, q: &[f64; JOINTS]) -> [Pose; JOINTS] {
        crate::kinematics::structured::frames(self, q)
    }

    /// Tool pose `0T6 · tool` (with the identity tool: the wrist centre with the wrist's
    /// orientation), by plane rotations and the polynomial sincos (see
    /// [`structured`](crate::kinematics::structured)).
    pub fn forward(&self, q: &[f64; JOINTS]) -> Pose {
        crate::kinematics::structured::forward(self, q)
    }

    /// `(sin α, cos α)` of every row.
    pub(crate) fn twists(&self) -> &[(f64, f64); JOINTS] {
        &self.twists
    }

    /// Whether the twists are exactly Table 1's (see the field).
    pub(crate) fn exact_twists(&self) -> bool {
        self.exact_twists
    }

    /// The tool, `None` for the identity.
    pub(crate) fn tool_if_set(&self) -> Option<&Pose> {
        self.tool.as_ref()
    }

    fn link(&self, i: usize, q: f64) -> Pose {
        self.rows[i].transform_of(self.twists[i], libm::sincos(q + self.rows[i].offset))
    }

    /// Geometric Jacobian (rows: linear velocity, then angular velocity) at the tool point.
    pub fn jacobian(&self, q: &[f64; JOINTS]) -> [[f64; JOINTS]; 6] {
        let f = self.frames(q);
        let tip = f[JOINTS - 1].apply(self.tool().p);
        first_columns(geometric_jacobian(&f, tip))
    }

    /// Time derivative `J̇(q, q̇)` of [`jacobian`](Self::jacobian), analytic (see
    /// `jacobian_rate`): gives the joint accelerations of a Cartesian path,
    /// `q̈ = J⁻¹ (ẍ - J̇ q̇)`, without finite differences.
    pub fn jacobian_derivative(&self, q: &[f64; JOINTS], qd: &[f64; JOINTS]) -> [[f64; JOINTS]; 6] {
        let f = self.frames(q);
        let tip = f[JOINTS - 1].apply(self.tool().p);
        first_columns(jacobian_rate(&f, tip, qd))
    }

    /// Yoshikawa's manipulability `sqrt(det(J Jᵀ))` = `|det J|` for this square Jacobian.
    pub fn manipulability(&self, q: &[f64; JOINTS]) -> f64 {
        let j = self.jacobian(q);
        determinant(core::array::from_fn(|r| core::array::from_fn(|c| if r < JOINTS && c < JOINTS { j[r][c] } else { 0.0 })), JOINTS).abs()
    }

    /// Whether `q` is within `tolerance` (manipulability) of a singular configuration.
    pub fn is_singular(&self, q: &[f64; JOINTS], tolerance: f64) -> bool {
        self.manipulability(q) <= tolerance
    }

    fn within(&self, q: &[f64; JOINTS]) -> bool {
        q.iter().zip(&self.rows).all(|(v, r)| *v >= r.min - 1e-12 && *v <= r.max + 1e-12)
    }

    /// Position IK: every (θ1, θ2, θ3) that puts the wrist centre (the origin of frame 6,
    /// whatever the tool) at `target` (up to 4), θ4..θ6 = 0.
    pub fn inverse_position(&self, target: [f64; 3]) -> IkResult {
        let mut solutions = [EMPTY; 8];
        let count = match self.position_branches(target) {
            Ok(branches) => {
                for (k, b) in branches.iter().enumerate() {
                    let q = [b[0], b[1], b[2], 0.0, 0.0, 0.0];
                    solutions[k] = IkSolution { angles: q, within_limits: self.within(&q), wrist_singular: false };
                }
                branches.len()
            }
            Err(distance) => return IkResult::Unreachable { distance },
        };
        IkResult::Solutions { solutions, count }
    }

    /// Full IK: up to 8 branches (2 shoulder × 2 elbow × 2 wrist) putting the tool at
    /// `target` (frame 6 at `target · tool⁻¹`).
    pub fn inverse(&self, target: &Pose) -> IkResult {
        let flange;
        let target = match &self.tool {
            Some(t) => {
                flange = target.compose(&t.inverse());
                &flange
            }
            None => target,
        };
        let branches = match self.position_branches(target.p) {
            Ok(b) => b,
            Err(distance) => return IkResult::Unreachable { distance },
        };
        let mut solutions = [EMPTY; 8];
        let mut count = 0;
        for b in branches.iter() {
            let r03 = self.link(0, b[0]).compose(&self.link(1, b[1])).compose(&self.link(2, b[2])).r;
            // R_3^6 = R_03ᵀ R; then undo the fixed R_x(-90°) on the right.
            let mut r36 = [[0.0; 3]; 3];
            for i in 0..3 {
                for j in 0..3 {
                    r36[i][j] = (0..3).map(|k| r03[k][i] * target.r[k][j]).sum();
                }
            }
            // M = R_3^6 R_x(+90°): columns (c0, c1, c2) -> (c0, c2, -c1).
            let m = [
                [r36[0][0], r36[0][2], -r36[0][1]],
                [r36[1][0], r36[1][2], -r36[1][1]],
                [r36[2][0], r36[2][2], -r36[2][1]],
            ];
            let s5 = sqrt(m[1][0] * m[1][0] + m[1][2] * m[1][2]);
            if s5 < 1e-10 {
                let q6 = if m[1][1] > 0.0 { atan2(m[0][2], m[0][0]) } else { atan2(-m[0][2], -m[0][0]) };
                let q5 = if m[1][1] > 0.0 { 0.0 } else { PI };
                let q = [b[0], b[1], b[2], 0.0, q5, q6];
                solutions[count] = IkSolution { angles: q, within_limits: self.within(&q), wrist_singular: true };
                count += 1;
                continue;
            }
            let q5 = atan2(s5, m[1][1]);
            let q4 = atan2(m[2][1], -m[0][1]);
            let q6 = atan2(m[1][2], m[1][0]);
            // The other wrist branch flips sin θ5: θ5 → -θ5, θ4 and θ6 → themselves + π.
            for q in [[b[0], b[1], b[2], q4, q5, q6], [b[0], b[1], b[2], opposite(q4), -q5, opposite(q6)]] {
                solutions[count] = IkSolution { angles: q, within_limits: self.within(&q), wrist_singular: false };
                count += 1;
            }
        }
        IkResult::Solutions { solutions, count }
    }

    /// The (θ1, θ2, θ3) branches for a wrist-centre target, or the distance to reach.
    fn position_branches(&self, p: [f64; 3]) -> Result<Branches, f64> {
        let (d2, a2, d4) = (self.d2, self.a2, self.d4);
        let planar2 = p[0] * p[0] + p[1] * p[1];
        let r2 = planar2 + p[2] * p[2];
        let r = sqrt(r2);
        let inner = sqrt(d2 * d2 + (a2 - d4) * (a2 - d4));
        let outer = sqrt(d2 * d2 + (a2 + d4) * (a2 + d4));
        let mut distance: f64 = 0.0;
        if r > outer {
            distance = distance.max(r - outer);
        }
        if r < inner {
            distance = distance.max(inner - r);
        }
        if planar2 < d2 * d2 {
            distance = distance.max(d2 - sqrt(planar2));
        }
        if distance > 1e-12 {
            return Err(distance);
        }
        let c3 = ((r2 - a2 * a2 - d2 * d2 - d4 * d4) / (2.0 * a2 * d4)).clamp(-1.0, 1.0);
        let rho_abs = sqrt((planar2 - d2 * d2).max(0.0));
        let mut out = Branches::default();
        for rho in dedup([rho_abs, -rho_abs]) {
            let q1 = atan2(p[1], p[0]) - atan2(d2, rho);
            for q3 in dedup([acos(c3), -acos(c3)]) {
                let (a, b) = (a2 + d4 * cos(q3), d4 * sin(q3));
                let den = a * a + b * b;
                let s2 = (-a * rho - b * p[2]) / den;
                let c2 = (b * rho - a * p[2]) / den;
                out.push([wrap(q1), atan2(s2, c2), q3]);
            }
        }
        Ok(out)
    }
}

/// The geometric Jacobian at point `tip` of the joints whose frames are `frames` (each
/// turning about its own z axis): column `i` is `(z_i × (tip - o_i), z_i)`; columns past
/// `frames.len()` are zero.
pub(crate) fn geometric_jacobian(frames: &[Pose], tip: [f64; 3]) -> [[f64; MAX_JOINTS]; 6] {
    let mut j = [[0.0; MAX_JOINTS]; 6];
    for (i, f) in frames.iter().enumerate() {
        let z = [f.r[0][2], f.r[1][2], f.r[2][2]];
        let lin = cross(z, sub(tip, f.p));
        for k in 0..3 {
            j[k][i] = lin[k];
            j[k + 3][i] = z[k];
        }
    }
    j
}

/// `J̇(q, q̇)` of [`geometric_jacobian`], analytic: with `ω_i` the angular velocity of frame
/// `i`, `ż_i = ω_i × z_i`, and the joint `i` column's linear part changes by
/// `ż_i × (p - o_i) + z_i × (ṗ - ȯ_i)`.
pub(crate) fn jacobian_rate(frames: &[Pose], tip: [f64; 3], qd: &[f64]) -> [[f64; MAX_JOINTS]; 6] {
    let n = frames.len();
    let mut z = [[0.0; 3]; MAX_JOINTS];
    for (i, f) in frames.iter().enumerate() {
        z[i] = [f.r[0][2], f.r[1][2], f.r[2][2]];
    }
    let velocity_of = |point: [f64; 3], upto: usize| {
        let mut v = [0.0; 3];
        for j in 0..upto {
            let c = cross(z[j], sub(point, frames[j].p));
            for k in 0..3 {
                v[k] += c[k] * qd[j];
            }
        }
        v
    };
    let tip_velocity = velocity_of(tip, n);
    let mut omega = [0.0; 3];
    let mut jd = [[0.0; MAX_JOINTS]; 6];
    for i in 0..n {
        for k in 0..3 {
            omega[k] += z[i][k] * qd[i];
        }
        let zd = cross(omega, z[i]);
        let a = cross(zd, sub(tip, frames[i].p));
        let b = cross(z[i], sub(tip_velocity, velocity_of(frames[i].p, i)));
        for k in 0..3 {
            jd[k][i] = a[k] + b[k];
            jd[k + 3][i] = zd[k];
        }
    }
    jd
}

fn first_columns(j: [[f64; MAX_JOINTS]; 6]) -> [[f64; JOINTS]; 6] {
    j.map(|row| core::array::from_fn(|c| row[c]))
}

pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Determinant of the leading `size × size` block, by Gaussian elimination with partial
/// pivoting.
pub(crate) fn determinant(mut m: [[f64; MAX_JOINTS]; MAX_JOINTS], size: usize) -> f64 {
    let mut det = 1.0;
    for c in 0..size {
        let pivot = (c..size).fold(c, |b, r| if m[r][c].abs() > m[b][c].abs() { r } else { b });
        if m[pivot][c] == 0.0 {
            return 0.0;
        }
        if pivot != c {
            m.swap(pivot, c);
            det = -det;
        }
        det *= m[c][c];
        for r in c + 1..size {
            let f = m[r][c] / m[c][c];
            for k in c..size {
                m[r][k] -= f * m[c][k];
            }
        }
    }
    det
}

fn dedup(v: [f64; 2]) -> impl Iterator<Item = f64> {
    let same = (v[0] - v[1]).abs() < 1e-12;
    v.into_iter().take(if same { 1 } else { 2 })
}

fn wrap(a: f64) -> f64 {
    atan2(sin(a), cos(a))
}

/// `wrap(a + π)` for `a` in (-π, π], without trigonometry.
fn opposite(a: f64) -> f64 {
    if a > 0.0 { a - PI } else { a + PI }
}

#[derive(Default)]
struct Branches {
    items: [[f64; 3]; 4],
    len: usize,
}

impl Branches {
    fn push(&mut self, b: [f64; 3]) {
        self.items[self.len] = b;
        self.len += 1;
    }
    fn len(&self) -> usize {
        self.len
    }
    fn iter(&self) -> core::slice::Iter<'_, [f64; 3]> {
        self.items[..self.len].iter()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pose_gives_its_translation_and_composes_translations() {
        let a = Pose { p: [0.1, -0.2, 0.3], ..Pose::IDENTITY };
        let b = Pose { p: [1.0, 2.0, -4.0], ..Pose::IDENTITY };
        assert_eq!(a.position(), [0.1, -0.2, 0.3]);
        assert_eq!(a.compose(&b).position(), [1.1, 1.8, -3.7]);
    }

    fn eq6(q: &[f64; 6], d2: f64, a2: f64, d4: f64) -> [f64; 3] {
        let (c1, s1, c2, s2, c3, s3) = (q[0].cos(), q[0].sin(), q[1].cos(), q[1].sin(), q[2].cos(), q[2].sin());
        [
            -a2 * c1 * s2 - d2 * s1 + d4 * (c1 * c2 * s3 - c1 * s2 * c3),
            d2 * c1 + d4 * (c2 * s1 * s3 - c3 * s1 * s2) - a2 * s1 * s2,
            -d4 * (c2 * c3 + s2 * s3) - a2 * c2,
        ]
    }

    fn sample(k: usize) -> [f64; 6] {
        let mut q = [0.0; 6];
        for (i, v) in q.iter_mut().enumerate() {
            *v = ((k * 7 + i * 13) as f64 * 0.6180339887).fract() * 6.0 - 3.0;
        }
        q
    }

    #[test]
    fn chain_matches_eq6_and_eq8() {
        let arm = Arm::paper(0.06, 0.3, 0.25).unwrap();
        for k in 0..500 {
            let q = sample(k);
            let p = arm.forward(&q).p;
            let e = eq6(&q, 0.06, 0.3, 0.25);
            for i in 0..3 {
                assert!((p[i] - e[i]).abs() < 1e-14);
            }
            let r2 = p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
            let eq8 = 0.09 + 2.0 * 0.3 * 0.25 * q[2].cos() + 0.0036 + 0.0625;
            assert!((r2 - eq8).abs() < 1e-13);
        }
    }

    #[test]
    fn every_branch_reproduces_the_pose() {
        let arm = Arm::paper(0.06, 0.3, 0.25).unwrap();
        for k in 0..500 {
            let q = sample(k);
            let target = arm.forward(&q);
            let IkResult::Solutions { solutions, count } = arm.inverse(&target) else { panic!("unreachable") };
            assert!(count >= 1);
            let mut found_original = false;
            for s in &solutions[..count] {
                let got = arm.forward(&s.angles);
                for i in 0..3 {
                    assert!((got.p[i] - target.p[i]).abs() < 1e-10);
                    for j in 0..3 {
                        assert!((got.r[i][j] - target.r[i][j]).abs() < 1e-9, "k {k}");
                    }
                }
                let d: f64 = s.angles.iter().zip(&q).map(|(a, b)| wrap(a - b).abs()).sum();
                found_original |= d < 1e-7;
            }
            assert!(found_original, "k {k}: the generating configuration is among the branches");
        }
    }

    #[test]
    fn jacobian_derivative_matches_central_difference() {
        let arm = Arm::paper(0.06, 0.3, 0.25).unwrap();
        for k in 0..50 {
            let q = sample(k);
            let qd = sample(k + 100);
            let h = 1e-6;
            let at = |t: f64| arm.jacobian(&core::array::from_fn(|i| q[i] + t * qd[i]));
            let (jp, jm, jd) = (at(h), at(-h), arm.jacobian_derivative(&q, &qd));
            for r in 0..6 {
                for c in 0..6 {
                    assert!(((jp[r][c] - jm[r][c]) / (2.0 * h) - jd[r][c]).abs() < 1e-6, "k {k} ({r},{c})");
                }
            }
        }
    }

    #[test]
    fn limits_filter_and_nearest_follows_the_seed() {
        let lim = [(-PI, PI), (-1.8, 1.8), (-1.2, 1.2), (-1.2, 1.2), (-1.8, 1.8), (-1.8, 1.8)];
        let arm = Arm::paper(0.06, 0.3, 0.25).unwrap().with_limits(lim).unwrap();
        let q = [0.3, -0.5, 0.9, 0.2, -0.6, 0.4];
        let r = arm.inverse(&arm.forward(&q));
        let best = r.nearest(&[0.25, -0.45, 0.85, 0.1, -0.5, 0.3]).unwrap();
        assert!(best.angles.iter().zip(&q).all(|(a, b)| (a - b).abs() < 1e-9));
        let IkResult::Solutions { solutions, count } = r else { panic!() };
        for s in &solutions[..count] {
            let inside = s.angles.iter().zip(&lim).all(|(a, (lo, hi))| a >= lo && a <= hi);
            assert_eq!(s.within_limits, inside);
        }
        assert!(count > solutions[..count].iter().filter(|s| s.within_limits).count());
        assert_eq!(arm.with_limits([(1.0, -1.0); 6]).unwrap_err().name, "max (joint limit)");
    }

    #[test]
    fn a_tool_moves_forward_jacobian_and_inverse_to_the_tool_point() {
        let (sx, cx) = (0.3f64.sin(), 0.3f64.cos());
        let tool = Pose { r: [[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]], p: [0.0, 0.0, 0.1] };
        let plain = Arm::paper(0.06, 0.3, 0.25).unwrap();
        let arm = plain.with_tool(tool).unwrap().with_limits([(-PI, PI); 6]).unwrap();
        assert_eq!(arm.tool(), tool, "with_limits keeps the tool");
        for k in 0..100 {
            let q = sample(k);
            let flange = plain.forward(&q);
            assert_eq!(arm.frames(&q)[5], flange);
            let tip = arm.forward(&q);
            for i in 0..3 {
                // 0.1 m along the flange's z axis, then the flange's x-axis turned by 0.3 rad.
                assert!((tip.p[i] - (flange.p[i] + 0.1 * flange.r[i][2])).abs() < 1e-14);
                assert!((tip.r[i][1] - (cx * flange.r[i][1] + sx * flange.r[i][2])).abs() < 1e-14);
            }
            let (h, j) = (1e-6, arm.jacobian(&q));
            for c in 0..6 {
                let at = |t: f64| arm.forward(&core::array::from_fn(|i| q[i] + if i == c { t } else { 0.0 })).p;
                let (pp, pm) = (at(h), at(-h));
                for r in 0..3 {
                    assert!(((pp[r] - pm[r]) / (2.0 * h) - j[r][c]).abs() < 1e-8);
                }
            }
            let IkResult::Solutions { solutions, count } = arm.inverse(&tip) else { panic!("unreachable") };
            assert!(count >= 1);
            for s in &solutions[..count] {
                let got = arm.forward(&s.angles);
                assert!((0..3).all(|i| (got.p[i] - tip.p[i]).abs() < 1e-10 && (0..3).all(|j| (got.r[i][j] - tip.r[i][j]).abs() < 1e-9)));
            }
        }
        let sheared = Pose { r: [[1.0, 0.1, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], p: [0.0; 3] };
        assert_eq!(plain.with_tool(sheared).unwrap_err().name, "tool.rotation");
    }

    #[test]
    fn unreachable_reports_distance() {
        let arm = Arm::paper(0.06, 0.3, 0.25).unwrap();
        let outer = (0.06f64 * 0.06 + 0.55 * 0.55).sqrt();
        match arm.inverse_position([outer + 0.1, 0.0, 0.0]) {
            IkResult::Unreachable { distance } => assert!((distance - 0.1).abs() < 1e-12),
            r => panic!("{r:?}"),
        }
    }
}
