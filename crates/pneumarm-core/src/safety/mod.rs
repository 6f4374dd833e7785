//! Safety: what stands between every controller and its actuator.

#[cfg(test)]
mod tests_mutants;
pub mod supervisor;
pub mod pressure_check;
pub mod contact;
pub mod consistency;
