//! # pneumarm-core
//!
//! Models and controllers for robot arms driven by pneumatic artificial muscles (PMAs) and
//! motors, after Lee et al., "Design and Control of 6-DOF Robotic Manipulator Driven by
//! Pneumatic Muscles and Motor". `no_std`, `libm` for maths, and no heap allocation: the
//! same code runs in a microcontroller's 1 kHz loop and in simulation.
//!
//! Every model follows a model/data split: `*Params` are validated and immutable
//! (constructors return [`ParamError`] naming the parameter, its value and the valid range),
//! `*State` is a plain struct the caller owns. All APIs use SI units (rad, m, Pa, N, s).
//!
//! | layer | module | concept | paper |
//! |---|---|---|---|
//! | [`actuation`] | [`muscle`](actuation::muscle) | PMA static force | Eq. 1 |
//! | | [`hysteresis`](actuation::hysteresis) | Maxwell-slip muscle force hysteresis | (beyond the paper) |
//! | | [`joint`](actuation::joint) | antagonistic muscle pair, joint load and friction | Eqs. 2-3 |
//! | | [`valve`](actuation::valve) | proportional pressure regulator: voltage, lag, delay | Sec. 2 |
//! | | [`motor`](actuation::motor) | geared DC motor joint | Sec. 2 |
//! | | [`encoder`](actuation::encoder) | quantised, noisy angle sensor | Sec. 2 |
//! | [`control`] | [`controller`](control::controller) | reference, limits and the step contract | |
//! | | [`observer`](control::observer) | discrete LESO | Eqs. 13-16 |
//! | | [`lyapunov`](control::lyapunov) | LESO Lyapunov certificate | Eqs. 17-20 |
//! | | [`pid`](control::pid), [`psmc`](control::psmc), [`npsmc`](control::npsmc), [`adrc`](control::adrc) | joint controllers | Eqs. 21-29 (NPSMC) |
//! | | [`joint_controller`](control::joint_controller) | any of the four behind one type | |
//! | [`kinematics`] | [`dh`](kinematics::dh) | standard and modified DH rows, conversion | Eq. 4 |
//! | | [`closed_form`](kinematics::closed_form) | the paper's 6R: modified-DH FK, closed-form IK, Jacobian | Eqs. 4-12 |
//! | | [`chain`](kinematics::chain) | general serial chains (DH, URDF): FK, Jacobian, numerical IK | (beyond the paper) |
//! | | [`trajectory`](kinematics::trajectory) | joint references with analytic derivatives | |
//! | [`sim`] | [`plant`](sim::plant) | single-joint plants and the closed loop | Fig. 9 |
//! | | [`arm`](sim::arm) | 1 to [`MAX_JOINTS`] joints under decentralized control | Fig. 10 |
//! | [`safety`] | [`supervisor`](safety::supervisor) | limits, plausibility, watchdog, soft start, safe stop | (beyond the paper) |

#![cfg_attr(not(test), no_std)]
#![deny(missing_docs)]
#![allow(clippy::needless_range_loop)] // index loops read like the matrix algebra they implement

pub mod actuation;
pub mod control;
mod error;
pub mod kinematics;
pub mod safety;
pub mod sim;
#[cfg(test)]
mod test_inputs;

pub use error::ParamError;

/// The most joints an arm may have. Arms and chains store fixed-size arrays of this length
/// and use their first `n` entries, so nothing allocates and the same code runs on a
/// microcontroller; 7 covers every serial arm from a one-joint test bench to a redundant 7R.
pub const MAX_JOINTS: usize = 7;
