//! Plant parameters: geometry, masses, hydraulics, valves, soil, sensors, valve driver,
//! initial posture and integration settings.
//!
//! Every number that describes the machine lives here (never in code), with SI units in the
//! field names. `Default` is the documented test machine (a 20–25 t excavator with a
//! side-grip vibratory piler, see `config/plant.toml` for the commented values and the
//! reasoning behind each estimate). [`PlantParams::validate`] rejects non-physical values and
//! names the offending key.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Error of [`PlantParams::validate`]: which key is wrong and why.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ParamError {
    /// The value is NaN or infinite.
    #[error("plant parameter `{key}` is not finite")]
    NotFinite {
        /// Dotted key, e.g. `hydraulics.bulk_modulus_pa`.
        key: &'static str,
    },
    /// The value must be strictly positive.
    #[error("plant parameter `{key}` must be > 0 (got {value})")]
    NotPositive {
        /// Dotted key.
        key: &'static str,
        /// Offending value.
        value: f64,
    },
    /// The value lies outside its allowed range.
    #[error("plant parameter `{key}` = {value} is outside [{min}, {max}]")]
    OutOfRange {
        /// Dotted key.
        key: &'static str,
        /// Offending value.
        value: f64,
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
    /// The value contradicts another parameter.
    #[error("plant parameter `{key}` is inconsistent: {reason}")]
    Inconsistent {
        /// Dotted key.
        key: &'static str,
        /// What it contradicts.
        reason: &'static str,
    },
}

/// Error of [`PlantParams::load`]: the file, and which key is wrong and why.
#[derive(Debug, Error)]
pub enum PlantConfigError {
    /// The file cannot be read.
    #[error("cannot read plant config {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The file is not valid TOML for [`PlantParams`] (unknown key, wrong type); the parser's
    /// message names the key and line.
    #[error("plant config {path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message.
        message: String,
    },
    /// A value is out of range or inconsistent.
    #[error("plant config {path}: {source}")]
    Invalid {
        /// The file.
        path: String,
        /// Which key and why.
        source: ParamError,
    },
}

/// All plant parameters (the TOML file `config/plant.toml` maps onto this one to one).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantParams {
    /// Seed of the deterministic noise generators (ChaCha).
    pub seed: u64,
    /// Link lengths and gravity.
    pub geometry: GeometryParams,
    /// Mass properties of boom, arm and piler.
    pub bodies: BodyParams,
    /// The gripped sheet pile.
    pub pile: PileParams,
    /// The three hydraulic functions' cylinders.
    pub cylinders: CylinderSet,
    /// Pump, supply, tank, relief valves, fluid.
    pub hydraulics: HydraulicParams,
    /// Proportional valve data (one per function, identical).
    pub valves: ValveParams,
    /// Per-valve, per-direction deviations from `valves` (boom, arm, tilt): how one real
    /// valve section differs from its data sheet. Identity by default.
    pub valve_trim: [ValveTrim; 3],
    /// Ground model.
    pub soil: SoilParams,
    /// Sensor data-sheet figures.
    pub sensors: SensorParams,
    /// Valve driver behaviour.
    pub driver: DriverParams,
    /// Initial posture and state.
    pub initial: InitialParams,
    /// Numerical integration.
    pub integration: IntegrationParams,
}

/// Link lengths (notes §a test geometry) and gravity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GeometryParams {
    /// Boom foot pin to boom/arm pin, l1.
    pub boom_length_m: f64,
    /// Boom/arm pin to boom end P (arm/piler pin), l2.
    pub arm_length_m: f64,
    /// Gravitational acceleration.
    pub gravity_m_per_s2: f64,
}

/// Mass, centre of mass (in the body's own frame) and inertia about the centre of mass.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyMass {
    /// Mass.
    pub mass_kg: f64,
    /// Centre of mass in the body frame (x along the body's reference axis, y 90° CCW).
    pub com_m: [f64; 2],
    /// Moment of inertia about the centre of mass.
    pub inertia_kg_m2: f64,
}

/// Mass properties of the three moving bodies and the joint pin friction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BodyParams {
    /// Boom, frame at the boom foot pin, x towards the boom/arm pin.
    pub boom: BodyMass,
    /// Arm, frame at the boom/arm pin, x towards P.
    pub arm: BodyMass,
    /// Piler unit (gripper and vibrator, without the pile), frame at P, x along the pile normal.
    pub piler: BodyMass,
    /// Viscous pin friction of joints 1, 2, 3.
    pub joint_damping_n_m_s_per_rad: [f64; 3],
    /// Lower mechanical joint limits of φ1, φ2, φ3.
    pub joint_min_deg: [f64; 3],
    /// Upper mechanical joint limits of φ1, φ2, φ3.
    pub joint_max_deg: [f64; 3],
    /// Stiffness of the joint end stops.
    pub joint_stop_stiffness_n_m_per_rad: f64,
    /// Damping of the joint end stops (acts only while in contact).
    pub joint_stop_damping_n_m_s_per_rad: f64,
}

/// The gripped sheet pile: a slender steel rod on the piler's axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PileParams {
    /// Mass per metre of pile (AU16: 86 kg/m).
    pub mass_per_length_kg_per_m: f64,
    /// Total pile length.
    pub length_m: f64,
    /// Clamp point in the piler frame, from P (the pile axis passes through it).
    pub clamp_offset_m: [f64; 2],
    /// Length of pile above the clamp (the rest hangs below, towards the tip).
    pub above_clamp_m: f64,
    /// Soil-contact perimeter for shaft friction.
    pub perimeter_m: f64,
    /// Steel cross-section at the toe for toe resistance.
    pub toe_area_m2: f64,
}

/// One hydraulic function's cylinder(s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CylinderParams {
    /// Identical cylinders acting in parallel (2 for the boom).
    pub count: u32,
    /// Bore diameter.
    pub bore_m: f64,
    /// Rod diameter.
    pub rod_m: f64,
    /// Pin-to-pin length fully retracted.
    pub retracted_length_m: f64,
    /// Stroke (extended length = retracted + stroke).
    pub stroke_m: f64,
    /// Hose/valve dead volume per chamber and cylinder.
    pub dead_volume_m3: f64,
    /// Internal (cross-piston) leakage coefficient per cylinder.
    pub internal_leakage_m3_per_s_pa: f64,
    /// Viscous seal friction per cylinder.
    pub friction_n_s_per_m: f64,
    /// Pin A in the proximal frame, measured from the joint.
    pub pin_a_m: [f64; 2],
    /// Pin B in the distal frame, measured from the joint.
    pub pin_b_m: [f64; 2],
}

/// Cylinders of boom, arm and tilt.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CylinderSet {
    /// Boom cylinders (joint 1: turret → boom).
    pub boom: CylinderParams,
    /// Arm cylinder (joint 2: boom → arm).
    pub arm: CylinderParams,
    /// Piler tilt cylinder (joint 3: arm → piler).
    pub tilt: CylinderParams,
}

/// Pump, supply node, tank, relief valves, fluid and end stops.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HydraulicParams {
    /// Effective bulk modulus (oil, hoses, entrained air).
    pub bulk_modulus_pa: f64,
    /// Tank (return line) pressure.
    pub tank_pa: f64,
    /// Maximum pump flow (both pumps together).
    pub pump_flow_m3_per_s: f64,
    /// Pressure at which the pump compensator has cut the flow to zero.
    pub pump_compensator_pa: f64,
    /// Width of the compensator's regulation band below `pump_compensator_pa`.
    pub pump_regulation_band_pa: f64,
    /// Volume of the supply node (pump line, manifold).
    pub supply_volume_m3: f64,
    /// Main relief valve cracking pressure (supply node → tank).
    pub main_relief_pa: f64,
    /// Port relief cracking pressure (each chamber → tank).
    pub port_relief_pa: f64,
    /// Pressure rise above cracking at which a relief passes its rated flow.
    pub relief_override_pa: f64,
    /// Rated flow of each relief valve.
    pub relief_rated_flow_m3_per_s: f64,
    /// Smoothing width of the relief characteristic around cracking.
    pub relief_smoothing_pa: f64,
    /// Minimum oil volume of a chamber (keeps the pressure ODE bounded at the end of stroke).
    pub min_chamber_volume_m3: f64,
    /// Lowest pressure a chamber can reach (cavitation).
    pub cavitation_pa: f64,
    /// End-stop stiffness of each cylinder at either end of its stroke.
    pub end_stop_stiffness_n_per_m: f64,
    /// End-stop damping of each cylinder (acts only while in contact).
    pub end_stop_damping_n_s_per_m: f64,
}

/// Proportional valve (four-edge, paper eqs 3a–4b) with spool lag and coil dead band.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ValveParams {
    /// Flow per metering edge at full spool and `nominal_pressure_drop_pa`.
    pub nominal_flow_m3_per_s: f64,
    /// Pressure drop per edge at which `nominal_flow_m3_per_s` is quoted.
    pub nominal_pressure_drop_pa: f64,
    /// Below about this pressure drop the orifice turns laminar (keeps the law smooth at 0).
    pub laminar_pressure_pa: f64,
    /// First-order spool time constant.
    pub spool_time_constant_s: f64,
    /// Coil current below which the spool does not open.
    pub deadband_ma: f64,
    /// Coil current at full spool opening (saturates above).
    pub full_flow_ma: f64,
    /// Leakage coefficient of each metering edge (closed-centre spool).
    pub leakage_m3_per_s_pa: f64,
}

/// How one valve section deviates from [`ValveParams`], per direction of spool travel
/// (index 0: positive current, the cylinder extends; index 1: negative current, it retracts).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ValveTrim {
    /// Dead band of this direction as a multiple of `valves.deadband_ma`.
    pub deadband_scale: [f64; 2],
    /// Flow gain (orifice coefficient) of this direction as a multiple of the nominal one.
    pub flow_scale: [f64; 2],
    /// Spool time constant of this valve; `valves.spool_time_constant_s` when absent.
    pub spool_time_constant_s: Option<f64>,
}

impl Default for ValveTrim {
    fn default() -> Self {
        Self {
            deadband_scale: [1.0, 1.0],
            flow_scale: [1.0, 1.0],
            spool_time_constant_s: None,
        }
    }
}

/// A depth band of the ground whose stiffness and resistance differ by `factor` (layered
/// soil; a boulder is a short band with a large factor). Depths below the ground surface.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SoilLayer {
    /// Top of the band, m below the surface.
    pub from_depth_m: f64,
    /// Bottom of the band, m below the surface.
    pub to_depth_m: f64,
    /// Multiplier of shaft friction, toe resistance and lateral stiffness/ultimate within it.
    pub factor: f64,
}

/// Ground model (modelling notes): vertical resistance and lateral Winkler springs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SoilParams {
    /// Ground surface height in the world frame (boom foot pin is y = 0).
    pub ground_y_m: f64,
    /// Static unit shaft friction along the embedded perimeter.
    pub shaft_friction_pa: f64,
    /// Static toe (tip) resistance pressure on the steel toe area.
    pub toe_resistance_pa: f64,
    /// Fraction r of the vertical resistance removed while the vibrator runs.
    pub vibration_reduction: f64,
    /// Viscous axial damping.
    pub axial_damping_n_s_per_m: f64,
    /// Velocity scale of the smoothed Coulomb friction (tanh).
    pub friction_velocity_m_per_s: f64,
    /// Lateral subgrade modulus k: spring per metre of pile is k·z (z depth).
    pub lateral_modulus_n_per_m3: f64,
    /// Ultimate lateral resistance per metre of pile grows as this times depth.
    pub lateral_ultimate_n_per_m2: f64,
    /// Factor A of the p-y curve p = A·p_u·tanh(k·z·y / (A·p_u)).
    pub lateral_curve_factor: f64,
    /// Lateral (radiation) damping per metre of embedded pile.
    pub lateral_damping_n_s_per_m2: f64,
    /// Number of lateral spring segments along the embedded length.
    pub lateral_segments: u32,
    /// Bands of different soil (non-overlapping; empty = homogeneous ground).
    pub layers: Vec<SoilLayer>,
}

/// Inclinometer data-sheet values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InclinometerParams {
    /// Output period.
    pub period_s: f64,
    /// Output resolution (quantisation step).
    pub resolution_deg: f64,
    /// Standard deviation of white output noise.
    pub noise_deg: f64,
    /// Time constant of the internal first-order filter (its latency).
    pub filter_time_constant_s: f64,
    /// Transport delay before the filter (processing, bus queueing); 0 when absent.
    #[serde(default)]
    pub delay_s: f64,
}

/// Stroke (magnetostrictive position) sensor data-sheet values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StrokeSensorParams {
    /// Output period.
    pub period_s: f64,
    /// Position resolution.
    pub resolution_m: f64,
    /// Standard deviation of position noise.
    pub noise_m: f64,
    /// Speed resolution.
    pub speed_resolution_m_per_s: f64,
    /// Time constant of the speed filter.
    pub speed_filter_time_constant_s: f64,
    /// Transport delay of position and speed (processing, bus queueing); 0 when absent.
    #[serde(default)]
    pub delay_s: f64,
}

/// Sensors of the machine.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorParams {
    /// Boom, arm and piler inclinometers.
    pub inclinometer: InclinometerParams,
    /// Boom, arm and tilt stroke sensors.
    pub stroke: StrokeSensorParams,
}

/// Valve driver behaviour.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DriverParams {
    /// No valid command for longer than this zeros every channel.
    pub command_timeout_s: f64,
    /// Period of the status report.
    pub status_period_s: f64,
    /// Largest coil current the driver outputs (commands are clamped to ±this).
    pub max_current_ma: f64,
}

/// Initial posture and state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitialParams {
    /// Boom end P in the world frame; the arm starts elbow-up.
    pub boom_end_m: [f64; 2],
    /// Pile normal angle θ (0 = vertical pile; positive tilts the tip forward).
    pub theta_deg: f64,
    /// Whether the vibrator runs at start.
    pub vibrator_on: bool,
    /// Pressure of the less loaded chamber of each cylinder at start (the other one holds
    /// the static load).
    pub hold_pressure_pa: f64,
}

/// Numerical integration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IntegrationParams {
    /// Largest internal sub-step (pressures and mechanics); `Plant::step` splits its period.
    pub substep_s: f64,
}

impl Default for PlantParams {
    fn default() -> Self {
        Self {
            seed: 1,
            geometry: GeometryParams::default(),
            bodies: BodyParams::default(),
            pile: PileParams::default(),
            cylinders: CylinderSet::default(),
            hydraulics: HydraulicParams::default(),
            valves: ValveParams::default(),
            valve_trim: [
                ValveTrim::default(),
                ValveTrim::default(),
                ValveTrim::default(),
            ],
            soil: SoilParams::default(),
            sensors: SensorParams::default(),
            driver: DriverParams::default(),
            initial: InitialParams::default(),
            integration: IntegrationParams::default(),
        }
    }
}

impl Default for GeometryParams {
    fn default() -> Self {
        Self {
            boom_length_m: 5.70,
            arm_length_m: 2.90,
            gravity_m_per_s2: 9.81,
        }
    }
}

impl Default for BodyParams {
    fn default() -> Self {
        Self {
            boom: BodyMass {
                mass_kg: 1670.0,
                com_m: [2.60, 0.30],
                inertia_kg_m2: 4500.0,
            },
            arm: BodyMass {
                mass_kg: 1044.0,
                com_m: [1.00, 0.10],
                inertia_kg_m2: 1200.0,
            },
            piler: BodyMass {
                mass_kg: 2500.0,
                com_m: [-0.25, -0.60],
                inertia_kg_m2: 750.0,
            },
            joint_damping_n_m_s_per_rad: [2000.0, 1000.0, 500.0],
            joint_min_deg: [-25.0, -160.0, -20.0],
            joint_max_deg: [60.0, -30.0, 150.0],
            joint_stop_stiffness_n_m_per_rad: 1.0e8,
            joint_stop_damping_n_m_s_per_rad: 1.0e6,
        }
    }
}

impl Default for PileParams {
    fn default() -> Self {
        Self {
            mass_per_length_kg_per_m: 86.0,
            length_m: 5.0,
            clamp_offset_m: [0.0, -0.80],
            above_clamp_m: 1.0,
            perimeter_m: 1.5,
            toe_area_m2: 0.011,
        }
    }
}

impl Default for CylinderSet {
    fn default() -> Self {
        Self {
            boom: CylinderParams {
                count: 2,
                bore_m: 0.120,
                rod_m: 0.085,
                retracted_length_m: 1.93,
                stroke_m: 1.58,
                dead_volume_m3: 1.5e-3,
                internal_leakage_m3_per_s_pa: 1e-13,
                friction_n_s_per_m: 1.0e4,
                pin_a_m: [0.40, -1.05],
                pin_b_m: [2.70, -0.25],
            },
            arm: CylinderParams {
                count: 1,
                bore_m: 0.135,
                rod_m: 0.095,
                retracted_length_m: 1.85,
                stroke_m: 1.52,
                dead_volume_m3: 1.5e-3,
                internal_leakage_m3_per_s_pa: 1e-13,
                friction_n_s_per_m: 1.0e4,
                pin_a_m: [-2.45, 0.80],
                // 0.80 m at 166° in the arm frame (arm tail behind the pivot).
                pin_b_m: [-0.776_237, 0.193_538],
            },
            tilt: CylinderParams {
                count: 1,
                bore_m: 0.115,
                rod_m: 0.080,
                retracted_length_m: 1.50,
                stroke_m: 1.07,
                dead_volume_m3: 1.5e-3,
                internal_leakage_m3_per_s_pa: 1e-13,
                friction_n_s_per_m: 1.0e4,
                pin_a_m: [-2.00, 0.35],
                // 0.50 m at 15° in the piler frame.
                pin_b_m: [0.482_963, 0.129_410],
            },
        }
    }
}

impl Default for HydraulicParams {
    fn default() -> Self {
        let pump_flow_m3_per_s = 2.0 * 215.0 / 60_000.0;
        Self {
            bulk_modulus_pa: 0.8e9,
            tank_pa: 0.3e6,
            pump_flow_m3_per_s,
            pump_compensator_pa: 32.0e6,
            pump_regulation_band_pa: 1.0e6,
            supply_volume_m3: 5.0e-3,
            main_relief_pa: 34.3e6,
            port_relief_pa: 34.3e6,
            relief_override_pa: 1.0e6,
            relief_rated_flow_m3_per_s: pump_flow_m3_per_s,
            relief_smoothing_pa: 0.1e6,
            min_chamber_volume_m3: 0.5e-3,
            cavitation_pa: 0.0,
            end_stop_stiffness_n_per_m: 5.0e7,
            end_stop_damping_n_s_per_m: 5.0e5,
        }
    }
}

impl Default for ValveParams {
    fn default() -> Self {
        Self {
            nominal_flow_m3_per_s: 90.0 / 60_000.0,
            nominal_pressure_drop_pa: 3.5e6,
            laminar_pressure_pa: 0.2e6,
            spool_time_constant_s: 0.020,
            deadband_ma: 400.0,
            full_flow_ma: 1200.0,
            leakage_m3_per_s_pa: 2.7e-13,
        }
    }
}

impl Default for SoilParams {
    fn default() -> Self {
        Self {
            ground_y_m: -2.0,
            shaft_friction_pa: 20.0e3,
            toe_resistance_pa: 10.0e6,
            vibration_reduction: 0.8,
            axial_damping_n_s_per_m: 1.0e5,
            friction_velocity_m_per_s: 0.002,
            lateral_modulus_n_per_m3: 24.0e6,
            lateral_ultimate_n_per_m2: 50.0e3,
            lateral_curve_factor: 0.9,
            lateral_damping_n_s_per_m2: 8.6e5,
            lateral_segments: 10,
            layers: Vec::new(),
        }
    }
}

impl Default for SensorParams {
    fn default() -> Self {
        Self {
            inclinometer: InclinometerParams {
                period_s: 0.010,
                resolution_deg: 0.01,
                noise_deg: 0.015,
                filter_time_constant_s: 0.010,
                delay_s: 0.0,
            },
            stroke: StrokeSensorParams {
                period_s: 0.010,
                resolution_m: 1.0e-5,
                noise_m: 1.0e-5,
                speed_resolution_m_per_s: 1.0e-4,
                speed_filter_time_constant_s: 0.005,
                delay_s: 0.0,
            },
        }
    }
}

impl Default for DriverParams {
    fn default() -> Self {
        Self {
            command_timeout_s: 0.050,
            status_period_s: 0.010,
            max_current_ma: 1500.0,
        }
    }
}

impl Default for InitialParams {
    fn default() -> Self {
        Self {
            boom_end_m: [5.5, 2.5],
            theta_deg: 1.5,
            vibrator_on: true,
            hold_pressure_pa: 2.0e6,
        }
    }
}

impl Default for IntegrationParams {
    fn default() -> Self {
        Self { substep_s: 2.0e-4 }
    }
}

/// Dotted keys of one cylinder table, so errors name the exact field.
struct CylinderKeys {
    count: &'static str,
    bore: &'static str,
    rod: &'static str,
    retracted: &'static str,
    stroke: &'static str,
    dead: &'static str,
    leak: &'static str,
    friction: &'static str,
    pin_a: &'static str,
    pin_b: &'static str,
}

/// Builds the [`CylinderKeys`] of table `cylinders.<name>` at compile time.
macro_rules! cylinder_keys {
    ($name:literal) => {
        CylinderKeys {
            count: concat!("cylinders.", $name, ".count"),
            bore: concat!("cylinders.", $name, ".bore_m"),
            rod: concat!("cylinders.", $name, ".rod_m"),
            retracted: concat!("cylinders.", $name, ".retracted_length_m"),
            stroke: concat!("cylinders.", $name, ".stroke_m"),
            dead: concat!("cylinders.", $name, ".dead_volume_m3"),
            leak: concat!("cylinders.", $name, ".internal_leakage_m3_per_s_pa"),
            friction: concat!("cylinders.", $name, ".friction_n_s_per_m"),
            pin_a: concat!("cylinders.", $name, ".pin_a_m"),
            pin_b: concat!("cylinders.", $name, ".pin_b_m"),
        }
    };
}

/// Checks one value: finite and strictly positive.
fn positive(key: &'static str, value: f64) -> Result<(), ParamError> {
    if !value.is_finite() {
        return Err(ParamError::NotFinite { key });
    }
    if value <= 0.0 {
        return Err(ParamError::NotPositive { key, value });
    }
    Ok(())
}

/// Checks one value: finite and within `[min, max]`.
fn in_range(key: &'static str, value: f64, min: f64, max: f64) -> Result<(), ParamError> {
    if !value.is_finite() {
        return Err(ParamError::NotFinite { key });
    }
    if value < min || value > max {
        return Err(ParamError::OutOfRange {
            key,
            value,
            min,
            max,
        });
    }
    Ok(())
}

/// Checks a 2-vector: both components finite.
fn finite2(key: &'static str, v: [f64; 2]) -> Result<(), ParamError> {
    if v.iter().all(|c| c.is_finite()) {
        Ok(())
    } else {
        Err(ParamError::NotFinite { key })
    }
}

impl PlantParams {
    /// Reads, parses and validates a plant config file (the layout of `config/plant.toml`;
    /// missing keys take their defaults, unknown keys are errors).
    pub fn load(path: &std::path::Path) -> Result<PlantParams, PlantConfigError> {
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| PlantConfigError::Read {
            path: shown.clone(),
            source,
        })?;
        let params: PlantParams = toml::from_str(&text).map_err(|e| PlantConfigError::Parse {
            path: shown.clone(),
            message: e.to_string(),
        })?;
        params
            .validate()
            .map_err(|source| PlantConfigError::Invalid {
                path: shown,
                source,
            })?;
        Ok(params)
    }

    /// Checks every value for finiteness, sign and mutual consistency; the error names the key.
    pub fn validate(&self) -> Result<(), ParamError> {
        let g = &self.geometry;
        positive("geometry.boom_length_m", g.boom_length_m)?;
        positive("geometry.arm_length_m", g.arm_length_m)?;
        in_range("geometry.gravity_m_per_s2", g.gravity_m_per_s2, 0.0, 100.0)?;

        let b = &self.bodies;
        for (key_m, key_c, key_i, body) in [
            (
                "bodies.boom.mass_kg",
                "bodies.boom.com_m",
                "bodies.boom.inertia_kg_m2",
                &b.boom,
            ),
            (
                "bodies.arm.mass_kg",
                "bodies.arm.com_m",
                "bodies.arm.inertia_kg_m2",
                &b.arm,
            ),
            (
                "bodies.piler.mass_kg",
                "bodies.piler.com_m",
                "bodies.piler.inertia_kg_m2",
                &b.piler,
            ),
        ] {
            positive(key_m, body.mass_kg)?;
            finite2(key_c, body.com_m)?;
            positive(key_i, body.inertia_kg_m2)?;
        }
        for d in b.joint_damping_n_m_s_per_rad {
            in_range("bodies.joint_damping_n_m_s_per_rad", d, 0.0, 1e9)?;
        }
        for (lo, hi) in b.joint_min_deg.into_iter().zip(b.joint_max_deg) {
            in_range("bodies.joint_min_deg", lo, -360.0, 360.0)?;
            in_range("bodies.joint_max_deg", hi, -360.0, 360.0)?;
            if lo >= hi {
                return Err(ParamError::Inconsistent {
                    key: "bodies.joint_max_deg",
                    reason: "each upper joint limit must exceed the lower one",
                });
            }
        }
        positive(
            "bodies.joint_stop_stiffness_n_m_per_rad",
            b.joint_stop_stiffness_n_m_per_rad,
        )?;
        in_range(
            "bodies.joint_stop_damping_n_m_s_per_rad",
            b.joint_stop_damping_n_m_s_per_rad,
            0.0,
            1e10,
        )?;

        let p = &self.pile;
        in_range(
            "pile.mass_per_length_kg_per_m",
            p.mass_per_length_kg_per_m,
            0.0,
            1e4,
        )?;
        positive("pile.length_m", p.length_m)?;
        finite2("pile.clamp_offset_m", p.clamp_offset_m)?;
        in_range("pile.above_clamp_m", p.above_clamp_m, 0.0, p.length_m)?;
        if p.length_m - p.above_clamp_m <= 0.0 {
            return Err(ParamError::Inconsistent {
                key: "pile.above_clamp_m",
                reason: "no pile length is left below the clamp",
            });
        }
        positive("pile.perimeter_m", p.perimeter_m)?;
        positive("pile.toe_area_m2", p.toe_area_m2)?;

        validate_cylinder(&cylinder_keys!("boom"), &self.cylinders.boom)?;
        validate_cylinder(&cylinder_keys!("arm"), &self.cylinders.arm)?;
        validate_cylinder(&cylinder_keys!("tilt"), &self.cylinders.tilt)?;

        let h = &self.hydraulics;
        positive("hydraulics.bulk_modulus_pa", h.bulk_modulus_pa)?;
        in_range("hydraulics.tank_pa", h.tank_pa, 0.0, 5e6)?;
        positive("hydraulics.pump_flow_m3_per_s", h.pump_flow_m3_per_s)?;
        positive("hydraulics.pump_compensator_pa", h.pump_compensator_pa)?;
        positive(
            "hydraulics.pump_regulation_band_pa",
            h.pump_regulation_band_pa,
        )?;
        if h.pump_compensator_pa - h.pump_regulation_band_pa <= h.tank_pa {
            return Err(ParamError::Inconsistent {
                key: "hydraulics.pump_compensator_pa",
                reason: "the regulation band reaches below tank pressure",
            });
        }
        positive("hydraulics.supply_volume_m3", h.supply_volume_m3)?;
        positive("hydraulics.main_relief_pa", h.main_relief_pa)?;
        positive("hydraulics.port_relief_pa", h.port_relief_pa)?;
        if h.main_relief_pa <= h.tank_pa || h.port_relief_pa <= h.tank_pa {
            return Err(ParamError::Inconsistent {
                key: "hydraulics.main_relief_pa",
                reason: "relief pressures must lie above tank pressure",
            });
        }
        positive("hydraulics.relief_override_pa", h.relief_override_pa)?;
        positive(
            "hydraulics.relief_rated_flow_m3_per_s",
            h.relief_rated_flow_m3_per_s,
        )?;
        positive("hydraulics.relief_smoothing_pa", h.relief_smoothing_pa)?;
        positive("hydraulics.min_chamber_volume_m3", h.min_chamber_volume_m3)?;
        in_range(
            "hydraulics.cavitation_pa",
            h.cavitation_pa,
            -0.1e6,
            h.tank_pa,
        )?;
        positive(
            "hydraulics.end_stop_stiffness_n_per_m",
            h.end_stop_stiffness_n_per_m,
        )?;
        in_range(
            "hydraulics.end_stop_damping_n_s_per_m",
            h.end_stop_damping_n_s_per_m,
            0.0,
            1e9,
        )?;

        let v = &self.valves;
        positive("valves.nominal_flow_m3_per_s", v.nominal_flow_m3_per_s)?;
        positive(
            "valves.nominal_pressure_drop_pa",
            v.nominal_pressure_drop_pa,
        )?;
        positive("valves.laminar_pressure_pa", v.laminar_pressure_pa)?;
        positive("valves.spool_time_constant_s", v.spool_time_constant_s)?;
        in_range("valves.deadband_ma", v.deadband_ma, 0.0, 1e4)?;
        positive("valves.full_flow_ma", v.full_flow_ma)?;
        if v.full_flow_ma <= v.deadband_ma {
            return Err(ParamError::Inconsistent {
                key: "valves.full_flow_ma",
                reason: "must exceed valves.deadband_ma",
            });
        }
        in_range(
            "valves.leakage_m3_per_s_pa",
            v.leakage_m3_per_s_pa,
            0.0,
            1e-9,
        )?;
        for t in &self.valve_trim {
            for scale in t.deadband_scale {
                in_range("valve_trim.deadband_scale", scale, 0.0, 10.0)?;
                if scale * v.deadband_ma >= v.full_flow_ma {
                    return Err(ParamError::Inconsistent {
                        key: "valve_trim.deadband_scale",
                        reason: "the trimmed dead band must stay below valves.full_flow_ma",
                    });
                }
            }
            for scale in t.flow_scale {
                in_range("valve_trim.flow_scale", scale, 1e-3, 10.0)?;
            }
            if let Some(tau) = t.spool_time_constant_s {
                positive("valve_trim.spool_time_constant_s", tau)?;
            }
        }

        let s = &self.soil;
        in_range("soil.ground_y_m", s.ground_y_m, -100.0, 100.0)?;
        in_range("soil.shaft_friction_pa", s.shaft_friction_pa, 0.0, 1e7)?;
        in_range("soil.toe_resistance_pa", s.toe_resistance_pa, 0.0, 1e9)?;
        in_range("soil.vibration_reduction", s.vibration_reduction, 0.0, 1.0)?;
        in_range(
            "soil.axial_damping_n_s_per_m",
            s.axial_damping_n_s_per_m,
            0.0,
            1e9,
        )?;
        positive(
            "soil.friction_velocity_m_per_s",
            s.friction_velocity_m_per_s,
        )?;
        positive("soil.lateral_modulus_n_per_m3", s.lateral_modulus_n_per_m3)?;
        positive(
            "soil.lateral_ultimate_n_per_m2",
            s.lateral_ultimate_n_per_m2,
        )?;
        positive("soil.lateral_curve_factor", s.lateral_curve_factor)?;
        in_range(
            "soil.lateral_damping_n_s_per_m2",
            s.lateral_damping_n_s_per_m2,
            0.0,
            1e10,
        )?;
        let mut layers: Vec<&SoilLayer> = s.layers.iter().collect();
        for l in &layers {
            in_range("soil.layers.from_depth_m", l.from_depth_m, 0.0, 1e3)?;
            in_range("soil.layers.to_depth_m", l.to_depth_m, 0.0, 1e3)?;
            in_range("soil.layers.factor", l.factor, 1e-3, 1e3)?;
            if l.to_depth_m <= l.from_depth_m {
                return Err(ParamError::Inconsistent {
                    key: "soil.layers.to_depth_m",
                    reason: "each layer must end below its top",
                });
            }
        }
        layers.sort_by(|a, b| a.from_depth_m.total_cmp(&b.from_depth_m));
        if layers
            .windows(2)
            .any(|w| matches!(w, [a, b] if b.from_depth_m < a.to_depth_m))
        {
            return Err(ParamError::Inconsistent {
                key: "soil.layers",
                reason: "layers must not overlap",
            });
        }
        if s.lateral_segments == 0 || s.lateral_segments > 200 {
            return Err(ParamError::OutOfRange {
                key: "soil.lateral_segments",
                value: f64::from(s.lateral_segments),
                min: 1.0,
                max: 200.0,
            });
        }

        let i = &self.sensors.inclinometer;
        in_range("sensors.inclinometer.period_s", i.period_s, 1e-3, 10.0)?;
        positive("sensors.inclinometer.resolution_deg", i.resolution_deg)?;
        in_range("sensors.inclinometer.noise_deg", i.noise_deg, 0.0, 10.0)?;
        positive(
            "sensors.inclinometer.filter_time_constant_s",
            i.filter_time_constant_s,
        )?;
        in_range("sensors.inclinometer.delay_s", i.delay_s, 0.0, 1.0)?;
        let st = &self.sensors.stroke;
        in_range("sensors.stroke.period_s", st.period_s, 1e-3, 10.0)?;
        positive("sensors.stroke.resolution_m", st.resolution_m)?;
        in_range("sensors.stroke.noise_m", st.noise_m, 0.0, 0.1)?;
        positive(
            "sensors.stroke.speed_resolution_m_per_s",
            st.speed_resolution_m_per_s,
        )?;
        positive(
            "sensors.stroke.speed_filter_time_constant_s",
            st.speed_filter_time_constant_s,
        )?;
        in_range("sensors.stroke.delay_s", st.delay_s, 0.0, 1.0)?;

        let d = &self.driver;
        in_range("driver.command_timeout_s", d.command_timeout_s, 1e-3, 10.0)?;
        in_range("driver.status_period_s", d.status_period_s, 1e-3, 10.0)?;
        positive("driver.max_current_ma", d.max_current_ma)?;

        let ini = &self.initial;
        finite2("initial.boom_end_m", ini.boom_end_m)?;
        in_range("initial.theta_deg", ini.theta_deg, -45.0, 45.0)?;
        in_range(
            "initial.hold_pressure_pa",
            ini.hold_pressure_pa,
            0.0,
            h.port_relief_pa,
        )?;
        let reach = ini.boom_end_m[0].hypot(ini.boom_end_m[1]);
        if reach >= g.boom_length_m + g.arm_length_m
            || reach <= (g.boom_length_m - g.arm_length_m).abs()
        {
            return Err(ParamError::Inconsistent {
                key: "initial.boom_end_m",
                reason: "the boom end lies outside the reach of boom and arm",
            });
        }

        in_range(
            "integration.substep_s",
            self.integration.substep_s,
            1e-6,
            1e-3,
        )?;
        Ok(())
    }
}

/// Validates one cylinder table.
fn validate_cylinder(k: &CylinderKeys, c: &CylinderParams) -> Result<(), ParamError> {
    if c.count == 0 || c.count > 8 {
        return Err(ParamError::OutOfRange {
            key: k.count,
            value: f64::from(c.count),
            min: 1.0,
            max: 8.0,
        });
    }
    positive(k.bore, c.bore_m)?;
    positive(k.rod, c.rod_m)?;
    if c.rod_m >= c.bore_m {
        return Err(ParamError::Inconsistent {
            key: k.rod,
            reason: "the rod must be thinner than the bore",
        });
    }
    positive(k.retracted, c.retracted_length_m)?;
    positive(k.stroke, c.stroke_m)?;
    in_range(k.dead, c.dead_volume_m3, 0.0, 1.0)?;
    in_range(k.leak, c.internal_leakage_m3_per_s_pa, 0.0, 1e-9)?;
    in_range(k.friction, c.friction_n_s_per_m, 0.0, 1e8)?;
    finite2(k.pin_a, c.pin_a_m)?;
    finite2(k.pin_b, c.pin_b_m)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid() {
        assert_eq!(PlantParams::default().validate(), Ok(()));
    }

    #[test]
    fn errors_name_the_key() {
        let mut p = PlantParams::default();
        p.hydraulics.bulk_modulus_pa = -1.0;
        let e = p.validate().unwrap_err();
        assert!(e.to_string().contains("hydraulics.bulk_modulus_pa"), "{e}");

        let mut p = PlantParams::default();
        p.cylinders.arm.rod_m = 0.2;
        let e = p.validate().unwrap_err();
        assert!(e.to_string().contains("cylinders.arm.rod_m"), "{e}");

        let mut p = PlantParams::default();
        p.valves.full_flow_ma = 300.0;
        assert!(
            p.validate()
                .unwrap_err()
                .to_string()
                .contains("valves.full_flow_ma")
        );

        let mut p = PlantParams::default();
        p.initial.boom_end_m = [20.0, 0.0];
        assert!(
            p.validate()
                .unwrap_err()
                .to_string()
                .contains("initial.boom_end_m")
        );

        let mut p = PlantParams::default();
        p.soil.shaft_friction_pa = f64::NAN;
        assert!(matches!(
            p.validate(),
            Err(ParamError::NotFinite {
                key: "soil.shaft_friction_pa"
            })
        ));
    }

    #[test]
    fn trims_and_layers_are_checked() {
        let mut p = PlantParams::default();
        p.valve_trim[1].deadband_scale[0] = 3.5;
        assert!(p.validate().unwrap_err().to_string().contains("valve_trim"));
        let mut p = PlantParams::default();
        p.soil.layers = vec![
            SoilLayer {
                from_depth_m: 1.0,
                to_depth_m: 2.0,
                factor: 2.0,
            },
            SoilLayer {
                from_depth_m: 1.5,
                to_depth_m: 1.8,
                factor: 8.0,
            },
        ];
        assert!(
            p.validate()
                .unwrap_err()
                .to_string()
                .contains("soil.layers")
        );
        p.soil.layers[1].from_depth_m = 2.0;
        assert!(p.validate().unwrap_err().to_string().contains("end below"));
        p.soil.layers[1].to_depth_m = 2.3;
        assert_eq!(p.validate(), Ok(()));
        let ok: PlantParams = toml::from_str(
            "[[soil.layers]]\nfrom_depth_m = 0.5\nto_depth_m = 0.8\nfactor = 7.0\n[[valve_trim]]\ndeadband_scale = [0.9, 1.1]\n[[valve_trim]]\n[[valve_trim]]\nspool_time_constant_s = 0.04\n",
        )
        .unwrap();
        assert_eq!(ok.validate(), Ok(()));
        assert_eq!(ok.valve_trim[2].spool_time_constant_s, Some(0.04));
    }

    #[test]
    fn unknown_keys_are_rejected() {
        let r: Result<PlantParams, _> = toml::from_str("[soil]\nfoo = 1.0\n");
        assert!(r.is_err());
        let ok: PlantParams = toml::from_str("seed = 7\n[soil]\nground_y_m = -3.0\n").unwrap();
        assert_eq!(ok.seed, 7);
        assert!((ok.soil.ground_y_m + 3.0).abs() < 1e-12);
        assert_eq!(ok.valves, ValveParams::default());
    }
}
