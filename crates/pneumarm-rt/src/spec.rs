//! The resolved arm the runtime runs: a JSON file the Python side writes (`pneumarm run`,
//! `pneumarm hil-server`, `pneumarm.runtime.write_spec`).
//!
//! Why JSON from Python rather than parsing `defaults.toml` here: the description's layering,
//! range checks and `DescriptionError` messages live in `description.py`, and the joint loads
//! (inertia, gravity) come from MuJoCo's model of the chain. Parsing the same TOML in Rust
//! would duplicate all of it and could drift; the spec instead holds exactly the arguments of
//! the core's constructors, which validate them again here (a bad value names its field).

use pneumarm_core::actuation::current_sensor::CurrentSensorParams;
use pneumarm_core::actuation::encoder::EncoderParams;
use pneumarm_core::actuation::hysteresis::MaxwellSlipParams;
use pneumarm_core::actuation::joint::{AntagonisticJointParams, JointLoad, PairSide};
use pneumarm_core::actuation::motor::MotorJointParams;
use pneumarm_core::actuation::muscle::{MuscleCoefficients, MuscleParams};
use pneumarm_core::actuation::valve::ValveParams;
use pneumarm_core::control::adrc::AdrcParams;
use pneumarm_core::control::controller::{OutputLimits, Reference};
use pneumarm_core::control::joint_controller::JointController;
use pneumarm_core::control::npsmc::NpsmcParams;
use pneumarm_core::control::observer::LesoParams;
use pneumarm_core::control::pid::PidParams;
use pneumarm_core::control::psmc::PsmcParams;
use pneumarm_core::sim::arm::{ArmPlant, JointPlant};
use pneumarm_core::sim::plant::{MotorJointPlant, PmaJointPlant};
use pneumarm_core::safety::consistency::ConsistencyConfig;
use pneumarm_core::safety::contact::ContactConfig;
use pneumarm_core::safety::supervisor::{SafeAction, SafetyConfig, SupervisorParams};
use pneumarm_core::{ParamError, MAX_JOINTS};
use serde::Deserialize;

/// Spec format version this runtime reads.
pub const SPEC_VERSION: u32 = 1;

/// The whole file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spec {
    /// [`SPEC_VERSION`].
    pub version: u32,
    /// Control period T, s.
    pub period: f64,
    /// Plant integration sub-steps per period.
    pub substeps: u32,
    /// Seed of the simulated encoders' noise.
    pub seed: u64,
    /// Joint names, in order.
    pub names: Vec<String>,
    /// What the runtime knows of each joint (the model): sensor, actuator map, controller.
    pub joints: Vec<JointSpec>,
    /// The simulated truth of each joint (the plant), for the in-process backend and the
    /// HIL server.
    pub plant: Vec<PlantSpec>,
    /// Angles the simulated arm starts at, rad.
    pub initial_angles: Vec<f64>,
    /// (θ_d, θ̇_d, θ̈_d) per period and joint, flattened period-major (rad, rad/s, rad/s²).
    pub reference: Vec<f64>,
    /// Link-loss and stop behaviour.
    pub runtime: RuntimeSpec,
    /// The supervisors' settings.
    pub safety: SafetySpec,
    /// First period of the path after the approach move (for the metrics read from the log).
    #[serde(default)]
    pub path_start: usize,
}

/// How the runtime reacts to a bad link and stops.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RuntimeSpec {
    /// Cycles without a fresh measurement during which the last safe command is held;
    /// one more and the runtime goes to safe stop.
    pub hold_cycles: u32,
    /// Time over which the I/O server's watchdog ramps the valves to its safe state, s.
    pub stop_ramp_time: f64,
    /// The I/O server's watchdog: without a valid command for this long it goes to its
    /// safe state, s.
    pub watchdog: f64,
    /// A joint error beyond this (rad) is a fault: safe stop.
    pub abort_error: f64,
}

/// The model's view of one joint.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointSpec {
    /// Encoder counts per revolution.
    pub counts_per_revolution: u32,
    /// Joint angle limits (min, max), rad (the supervisor stops the joint before them).
    pub limits: [f64; 2],
    /// The joint as the controllers believe it (muscles, valves, P0, or the motor): the
    /// supervisor's limits and the map from muscle pressures to valve voltages.
    pub model: PlantSpec,
    /// The joint's controller.
    pub controller: ControllerSpec,
}

/// The arm's `[safety]` settings (`pneumarm_core::safety::supervisor::SafetyConfig`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct SafetySpec {
    pub velocity_limit: f64,
    pub angle_margin: f64,
    pub pressure_slew_rate: f64,
    pub voltage_slew_rate: f64,
    pub watchdog_timeout: f64,
    /// "hold" or "vent".
    pub action: String,
    pub vent_rate: f64,
    pub safe_pressure: f64,
    pub soft_start_time: f64,
    pub jump_limit: f64,
    pub frozen_periods: u32,
    pub frozen_velocity: f64,
    pub hold_periods: u32,
    pub encoder_range: [f64; 2],
    /// The contact reaction (`[safety] contact_*`), absent when off.
    #[serde(default)]
    pub contact: Option<ContactSpec>,
    /// The model-consistency monitor (`[safety] consistency_*`), absent when off.
    #[serde(default)]
    pub consistency: Option<ConsistencySpec>,
    /// The stop's controlled phase, s (`[safety] controlled_stop_time`; 0, the default: none).
    #[serde(default)]
    pub controlled_stop_time: f64,
}

/// The supervisor's model-consistency monitor (`pneumarm_core::safety::consistency::ConsistencyConfig`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct ConsistencySpec {
    pub threshold: f64,
    pub persistence: f64,
    pub time_constant: f64,
    /// The supervisor's observer's bandwidth, rad/s.
    pub bandwidth: f64,
    /// Each joint's model input gain b (rad/s² per Pa or V), in joint order.
    pub input_gains: Vec<f64>,
    /// Each joint's model valve lag and transport delay (s; 0 for a motor), in joint order.
    pub input_lags: Vec<f64>,
    pub input_delays: Vec<f64>,
    /// Each joint's model stiffness (rad/s² per rad) and damping (1/s), in joint order.
    pub stiffnesses: Vec<f64>,
    pub dampings: Vec<f64>,
}

/// The supervisor's contact reaction (`pneumarm_core::safety::contact::ContactConfig`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct ContactSpec {
    pub error_threshold: f64,
    pub persistence: f64,
    pub still_band: f64,
    pub lead: f64,
    pub rejoin_rate: f64,
    pub release_time: f64,
}

impl SafetySpec {
    fn config(&self) -> Result<SafetyConfig, SpecError> {
        let action = match self.action.as_str() {
            "hold" => SafeAction::Hold,
            "vent" => SafeAction::Vent,
            a => return Err(SpecError(format!("safety.action = {a:?}: expected \"hold\" or \"vent\""))),
        };
        Ok(SafetyConfig {
            velocity_limit: self.velocity_limit,
            angle_margin: self.angle_margin,
            pressure_slew_rate: self.pressure_slew_rate,
            voltage_slew_rate: self.voltage_slew_rate,
            watchdog_timeout: self.watchdog_timeout,
            action,
            vent_rate: self.vent_rate,
            safe_pressure: self.safe_pressure,
            soft_start_time: self.soft_start_time,
            jump_limit: self.jump_limit,
            frozen_periods: self.frozen_periods,
            frozen_velocity: self.frozen_velocity,
            hold_periods: self.hold_periods,
            encoder_range: (self.encoder_range[0], self.encoder_range[1]),
        })
    }
}

/// A proportional pressure valve.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ValveSpec {
    /// Pressure at full voltage, Pa.
    pub full_scale_pressure: f64,
    /// Full-scale voltage, V.
    pub max_voltage: f64,
    /// First-order lag, s.
    pub time_constant: f64,
    /// Transport delay, s.
    pub transport_delay: f64,
}

/// A controller's constructor arguments (as `pneumarm._core.JointController`'s).
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
#[allow(missing_docs)]
pub enum ControllerSpec {
    /// PID.
    Pid { kp: f64, ki: f64, kd: f64, derivative_filter: f64, period: f64, output_min: f64, output_max: f64 },
    /// Kikuuwe's PSMC.
    Psmc { kp: f64, ki: f64, kd: f64, sliding_time_constant: f64, force_limit: f64, period: f64, output_min: f64, output_max: f64 },
    /// The paper's LESO-NPSMC.
    Npsmc {
        kp: f64, kd: f64, lambda_h: f64, coupling_limit: f64, observer_bandwidth: f64, input_gain: f64, period: f64,
        output_min: f64, output_max: f64, input_lag: f64, input_delay: f64, spring_compensation: f64,
    },
    /// Linear ADRC.
    Adrc {
        closed_loop_bandwidth: f64, observer_bandwidth: f64, input_gain: f64, period: f64, output_min: f64,
        output_max: f64, input_lag: f64, input_delay: f64, spring_compensation: f64,
    },
}

/// A joint's load.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct LoadSpec {
    pub inertia: f64,
    pub gravity_torque: f64,
    pub gravity_angle: f64,
    pub coulomb_friction: f64,
    pub viscous_friction: f64,
}

/// Eq. 1's SI coefficients and the muscle's geometry.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct MuscleSpec {
    pub k11: f64, pub k21: f64, pub k31: f64, pub mu: f64, pub k12: f64, pub k22: f64, pub k32: f64,
    pub nominal_length: f64, pub max_contraction: f64, pub max_pressure: f64,
}

/// One side of a pair.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct SideSpec {
    pub muscle: MuscleSpec,
    pub pulley_radius: f64,
    pub pre_contraction: f64,
    pub hysteresis_half_width: f64,
    pub hysteresis_stroke: f64,
}

/// The simulated truth of one joint.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
#[allow(missing_docs, clippy::large_enum_variant)] // parsed once, before the cycle
pub enum PlantSpec {
    /// A PMA pair with its valves and encoder.
    Pma {
        left: SideSpec, right: SideSpec, bias_pressure: f64, supply_pressure: f64, load: LoadSpec,
        valves: [ValveSpec; 2], counts_per_revolution: u32, noise_std: f64,
    },
    /// A geared DC motor with its encoder.
    Motor {
        load: LoadSpec, gear_ratio: f64, torque_constant: f64, resistance: f64, rotor_inertia: f64,
        voltage_limit: f64, counts_per_revolution: u32, noise_std: f64,
        /// The armature current sensor (`[current_sensor]`), absent when there is none.
        #[serde(default)]
        current_sensor: Option<CurrentSensorSpec>,
    },
}

/// `[current_sensor]`: a motor's armature current sensor (`CurrentSensorParams`), A.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct CurrentSensorSpec {
    pub range: f64,
    pub noise_std: f64,
    pub resolution: f64,
}

/// A spec that failed: where (a JSON path) and why.
#[derive(Debug, Clone)]
pub struct SpecError(pub String);

impl core::fmt::Display for SpecError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.0)
    }
}

fn at(path: String) -> impl Fn(ParamError) -> SpecError {
    move |e| SpecError(format!("{path}: {e}"))
}

impl ValveSpec {
    /// The core's valve.
    pub fn build(&self) -> Result<ValveParams, ParamError> {
        ValveParams::new(self.full_scale_pressure, self.max_voltage, self.time_constant, self.transport_delay)
    }
}

impl LoadSpec {
    fn build(&self) -> Result<JointLoad, ParamError> {
        JointLoad::new(self.inertia, self.gravity_torque, self.gravity_angle, self.coulomb_friction, self.viscous_friction)
    }
}

impl SideSpec {
    fn build(&self) -> Result<PairSide, ParamError> {
        let m = &self.muscle;
        let c = MuscleCoefficients { k11: m.k11, k21: m.k21, k31: m.k31, mu: m.mu, k12: m.k12, k22: m.k22, k32: m.k32 };
        let muscle = MuscleParams::new(c, m.nominal_length, m.max_contraction, m.max_pressure)?;
        let h = MaxwellSlipParams::new(self.hysteresis_half_width, self.hysteresis_stroke, m.max_pressure)?;
        Ok(PairSide::new(muscle, self.pulley_radius, self.pre_contraction)?.with_hysteresis(h))
    }
}

impl ControllerSpec {
    /// The core's controller.
    pub fn build(&self) -> Result<JointController, ParamError> {
        let leso = |w: f64, b: f64, t: f64, lag: f64, delay: f64, gs: f64| {
            LesoParams::new(w, b, t)?.with_input_model(lag, delay)?.with_spring_compensation(gs)
        };
        Ok(match *self {
            ControllerSpec::Pid { kp, ki, kd, derivative_filter, period, output_min, output_max } => {
                JointController::Pid(PidParams::new(kp, ki, kd, derivative_filter, period, OutputLimits::new(output_min, output_max)?)?)
            }
            ControllerSpec::Psmc { kp, ki, kd, sliding_time_constant, force_limit, period, output_min, output_max } => JointController::Psmc(
                PsmcParams::new(kp, ki, kd, sliding_time_constant, force_limit, period, OutputLimits::new(output_min, output_max)?)?,
            ),
            ControllerSpec::Npsmc {
                kp, kd, lambda_h, coupling_limit, observer_bandwidth, input_gain, period, output_min, output_max, input_lag,
                input_delay, spring_compensation,
            } => {
                let l = leso(observer_bandwidth, input_gain, period, input_lag, input_delay, spring_compensation)?;
                JointController::Npsmc(NpsmcParams::new(kp, kd, lambda_h, coupling_limit, l, OutputLimits::new(output_min, output_max)?)?)
            }
            ControllerSpec::Adrc {
                closed_loop_bandwidth, observer_bandwidth, input_gain, period, output_min, output_max, input_lag, input_delay,
                spring_compensation,
            } => {
                let l = leso(observer_bandwidth, input_gain, period, input_lag, input_delay, spring_compensation)?;
                JointController::Adrc(AdrcParams::new(closed_loop_bandwidth, l, OutputLimits::new(output_min, output_max)?)?)
            }
        })
    }
}

impl PlantSpec {
    /// The core's joint plant at `period` with `substeps`.
    pub fn build(&self, period: f64, substeps: u32) -> Result<JointPlant, ParamError> {
        Ok(match self {
            PlantSpec::Pma { left, right, bias_pressure, supply_pressure, load, valves, counts_per_revolution, noise_std } => {
                let pair = AntagonisticJointParams::pair(left.build()?, right.build()?, *bias_pressure, *supply_pressure, load.build()?)?;
                let enc = EncoderParams::new(*counts_per_revolution, *noise_std)?;
                JointPlant::Pma(PmaJointPlant::with_valves(pair, valves[0].build()?, valves[1].build()?, enc, period, substeps)?)
            }
            PlantSpec::Motor {
                load, gear_ratio, torque_constant, resistance, rotor_inertia, voltage_limit, counts_per_revolution, noise_std, current_sensor,
            } => {
                let m = MotorJointParams::new(load.build()?, *gear_ratio, *torque_constant, *resistance, *rotor_inertia, *voltage_limit)?;
                let plant = MotorJointPlant::new(m, EncoderParams::new(*counts_per_revolution, *noise_std)?, period, substeps)?;
                JointPlant::Motor(match current_sensor {
                    Some(c) => plant.with_current_sensor(CurrentSensorParams::new(c.range, c.noise_std, c.resolution)?),
                    None => plant,
                })
            }
        })
    }
}

/// Everything the runtime needs, validated and built: no further checks in the cycle.
#[derive(Debug, Clone)]
pub struct Arm {
    /// Joint count.
    pub n: usize,
    /// Joint names.
    pub names: Vec<String>,
    /// Control period, s.
    pub period: f64,
    /// One controller per joint (unused slots repeat the first).
    pub controllers: [JointController; MAX_JOINTS],
    /// The model's joints (sensor, limits).
    pub joints: Vec<JointSpec>,
    /// The model's joint plants: the pressure-to-voltage map of each pair.
    pub model: [JointPlant; MAX_JOINTS],
    /// One supervisor per joint (unused slots repeat the first).
    pub supervisors: [SupervisorParams; MAX_JOINTS],
    /// The simulated plant.
    pub plant: ArmPlant,
    /// Where the plant starts, rad.
    pub initial_angles: [f64; MAX_JOINTS],
    /// Plant noise seed.
    pub seed: u64,
    /// Per-period references.
    pub reference: Vec<[Reference; MAX_JOINTS]>,
    /// Link and stop settings.
    pub runtime: RuntimeSpec,
}

fn positive(path: &str, v: f64) -> Result<f64, SpecError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(SpecError(format!("{path} = {v}: must be a finite number > 0")))
    }
}

impl Spec {
    /// Parses `text` (the file's content).
    pub fn parse(text: &str) -> Result<Spec, SpecError> {
        serde_json::from_str(text).map_err(|e| SpecError(format!("not a valid runtime spec: {e}")))
    }

    /// Validates every value and builds the core's objects.
    pub fn build(&self) -> Result<Arm, SpecError> {
        if self.version != SPEC_VERSION {
            return Err(SpecError(format!("version = {}: this runtime reads spec version {SPEC_VERSION}", self.version)));
        }
        let n = self.joints.len();
        if n == 0 || n > MAX_JOINTS || self.plant.len() != n || self.names.len() != n || self.initial_angles.len() != n {
            return Err(SpecError(format!(
                "joints: {n} given (plant {}, names {}, initial_angles {}): need 1 to {MAX_JOINTS}, the same count in each",
                self.plant.len(), self.names.len(), self.initial_angles.len()
            )));
        }
        let period = positive("period", self.period)?;
        let rt = self.runtime;
        positive("runtime.stop_ramp_time", rt.stop_ramp_time)?;
        positive("runtime.watchdog", rt.watchdog)?;
        positive("runtime.abort_error", rt.abort_error)?;
        let mut ctrls = Vec::with_capacity(n);
        let mut model = Vec::with_capacity(n);
        let mut sups = Vec::with_capacity(n);
        let safety = self.safety.config()?;
        for (i, j) in self.joints.iter().enumerate() {
            ctrls.push(j.controller.build().map_err(at(format!("joints[{i}].controller")))?);
            EncoderParams::new(j.counts_per_revolution, 0.0).map_err(at(format!("joints[{i}]")))?;
            let [lo, hi] = j.limits;
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(SpecError(format!("joints[{i}].limits = [{lo}, {hi}]: need finite min < max (rad)")));
            }
            let m = j.model.build(period, self.substeps).map_err(at(format!("joints[{i}].model")))?;
            let sup = match &m {
                JointPlant::Pma(p) => SupervisorParams::pma(&safety, p.joint_params(), (lo, hi), period),
                JointPlant::Motor(p) => SupervisorParams::motor(&safety, p.motor_params(), (lo, hi), period),
            };
            let sup = match &self.safety.contact {
                Some(c) => sup.and_then(|p| {
                    p.with_contact_reaction(&ContactConfig {
                        error_threshold: c.error_threshold,
                        persistence: c.persistence,
                        still_band: c.still_band,
                        lead: c.lead,
                        rejoin_rate: c.rejoin_rate,
                        release_time: c.release_time,
                    })
                }),
                None => sup,
            };
            let sup = match &self.safety.consistency {
                Some(c) => {
                    let per_joint = |name: &str, v: &[f64]| v.get(i).copied().ok_or_else(|| SpecError(format!("safety.consistency.{name}: {} values for {n} joints", v.len())));
                    let input_gain = per_joint("input_gains", &c.input_gains)?;
                    let input_lag = per_joint("input_lags", &c.input_lags)?;
                    let input_delay = per_joint("input_delays", &c.input_delays)?;
                    let stiffness = per_joint("stiffnesses", &c.stiffnesses)?;
                    let damping = per_joint("dampings", &c.dampings)?;
                    let config = ConsistencyConfig { input_gain, threshold: c.threshold, persistence: c.persistence, time_constant: c.time_constant,
                                                     bandwidth: c.bandwidth, input_lag, input_delay, stiffness, damping };
                    sup.and_then(|p| p.with_consistency_monitor(&config))
                }
                None => sup,
            };
            let sup = sup.and_then(|p| p.with_controlled_stop(self.safety.controlled_stop_time));
            sups.push(sup.map_err(at(format!("safety (joint {i})")))?);
            model.push(m);
        }
        let plants = self
            .plant
            .iter()
            .enumerate()
            .map(|(i, p)| p.build(period, self.substeps).map_err(at(format!("plant[{i}]"))))
            .collect::<Result<Vec<_>, _>>()?;
        let plant = ArmPlant::new(&plants).map_err(at("plant".into()))?;
        #[allow(clippy::manual_is_multiple_of)] // rust-version 1.80
        let whole = self.reference.len() % (3 * n) == 0;
        if self.reference.is_empty() || !whole {
            return Err(SpecError(format!("reference: {} values, need a positive multiple of 3 × {n}", self.reference.len())));
        }
        if let Some(v) = self.reference.iter().chain(&self.initial_angles).find(|v| !v.is_finite()) {
            return Err(SpecError(format!("reference and initial_angles must be finite; found {v}")));
        }
        let reference = self
            .reference
            .chunks(3 * n)
            .map(|r| core::array::from_fn(|i| if i < n { Reference { position: r[3 * i], velocity: r[3 * i + 1], acceleration: r[3 * i + 2] } } else { Reference::hold(0.0) }))
            .collect();
        Ok(Arm {
            n,
            names: self.names.clone(),
            period,
            controllers: core::array::from_fn(|i| ctrls[if i < n { i } else { 0 }]),
            joints: self.joints.clone(),
            model: core::array::from_fn(|i| model[if i < n { i } else { 0 }]),
            supervisors: core::array::from_fn(|i| sups[if i < n { i } else { 0 }]),
            plant,
            initial_angles: core::array::from_fn(|i| if i < n { self.initial_angles[i] } else { 0.0 }),
            seed: self.seed,
            reference,
            runtime: rt,
        })
    }
}

/// Reads and builds the spec at `path`; errors name the file.
pub fn load(path: &str) -> Result<Arm, SpecError> {
    let text = std::fs::read_to_string(path).map_err(|e| SpecError(format!("--spec {path}: {e}")))?;
    Spec::parse(&text).and_then(|s| s.build()).map_err(|e| SpecError(format!("--spec {path}: {e}")))
}
