//! Actuation: what turns a command into a joint torque and what measures the angle.

pub mod muscle;
pub mod hysteresis;
pub mod valve;
pub mod joint;
pub mod motor;
pub mod encoder;
pub mod pressure_sensor;
pub mod current_sensor;
