//! Kinematics: DH rows, the paper's closed-form 6R, general chains and joint references.

pub mod dh;
pub mod closed_form;
pub mod chain;
pub mod trajectory;
pub mod sincos;
pub mod structured;
