//! Safety: what stands between every controller and its actuator.

pub mod supervisor;
pub mod pressure_check;
pub mod contact;
pub mod consistency;
