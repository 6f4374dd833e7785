//! Control: the joint controllers, their observer and the contract they share.

pub mod controller;
pub mod observer;
pub mod lyapunov;
pub mod pid;
pub mod psmc;
pub mod npsmc;
pub mod adrc;
pub mod joint_controller;
pub mod pressure_loop;
pub mod feedforward;
pub mod valve_compensation;
pub mod options;
pub mod exp;
