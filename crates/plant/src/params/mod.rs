//! Plant parameters: every number that describes the machine lives here (never in code), with
//! SI units in the field names, one file per concept:
//!
//! - [`machine`]: link lengths and gravity, body masses and joint limits, the gripped pile;
//! - [`hydraulics`]: the cylinders, pump, supply, tank, reliefs and fluid;
//! - [`valves`]: the proportional valves, their per-section trim, the valve driver;
//! - [`soil`]: the ground model and its layers;
//! - [`sensors`]: inclinometer and stroke sensor data-sheet figures;
//! - [`start`]: the initial posture and the integration sub-step.
//!
//! `Default` is the documented test machine (a 20–25 t excavator with a side-grip vibratory
//! piler, see `config/plant.toml` for the commented values and the reasoning behind each
//! estimate). [`PlantParams::validate`] rejects non-physical values with the core's one
//! [`ConfigError`], naming the key path (e.g. `valves.deadband_ma`), the value and the allowed
//! range, as every other config of the project does.

pub mod hydraulics;
pub mod machine;
pub mod sensors;
pub mod soil;
pub mod start;
pub mod valves;

pub use hydraulics::{CylinderParams, CylinderSet, HydraulicParams};
pub use machine::{BodyMass, BodyParams, GeometryParams, PileParams};
pub use sensors::{InclinometerParams, SensorParams, StrokeSensorParams};
pub use soil::{SoilLayer, SoilParams};
pub use start::{InitialParams, IntegrationParams};
pub use valves::{DriverParams, ValveParams, ValveTrim};

use serde::{Deserialize, Serialize};
pub use sheetpiler_core::validate::ConfigError;
use thiserror::Error;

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
    /// A value is out of range or inconsistent (the core's one validation error).
    #[error("plant config {path}: {source}")]
    Invalid {
        /// The file.
        path: String,
        /// Which key, the value and what is allowed.
        source: ConfigError,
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

impl PlantParams {
    /// The true start currents of valve channel `valve` (0 boom, 1 arm, 2 tilt) per
    /// direction, mA: the data sheet's dead band times the section's trim, `[extend,
    /// retract]` (positive, negative coil current). `None` for another channel.
    #[must_use]
    pub fn deadbands_ma(&self, valve: usize) -> Option<[f64; 2]> {
        let s = self.valve_trim.get(valve)?.deadband_scale;
        Some(s.map(|scale| self.valves.deadband_ma * scale))
    }

    /// The true rated flow per edge at full spool and the nominal drop, `[extend, retract]`,
    /// of valve `valve` (0 boom, 1 arm, 2 tilt), L/min: what a perfect flow identification
    /// would configure. `None` for another index.
    #[must_use]
    pub fn rated_flows_l_per_min(&self, valve: usize) -> Option<[f64; 2]> {
        let s = self.valve_trim.get(valve)?.flow_scale;
        Some(s.map(|scale| self.valves.nominal_flow_m3_per_s * 60.0e3 * scale))
    }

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

    /// Checks every value for finiteness, range and mutual consistency, section by section;
    /// the first refusal is returned, naming its key path.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.geometry.validate().map_err(|e| e.within("geometry"))?;
        self.bodies.validate().map_err(|e| e.within("bodies"))?;
        self.pile.validate().map_err(|e| e.within("pile"))?;
        self.cylinders
            .validate()
            .map_err(|e| e.within("cylinders"))?;
        self.hydraulics
            .validate()
            .map_err(|e| e.within("hydraulics"))?;
        self.valves.validate().map_err(|e| e.within("valves"))?;
        for (i, trim) in self.valve_trim.iter().enumerate() {
            trim.validate(&self.valves)
                .map_err(|e| e.within(&format!("valve_trim[{i}]")))?;
        }
        self.soil.validate().map_err(|e| e.within("soil"))?;
        self.sensors.validate().map_err(|e| e.within("sensors"))?;
        self.driver.validate().map_err(|e| e.within("driver"))?;
        self.initial
            .validate(
                self.geometry.boom_length_m,
                self.geometry.arm_length_m,
                self.hydraulics.port_relief_pa,
            )
            .map_err(|e| e.within("initial"))?;
        self.integration
            .validate()
            .map_err(|e| e.within("integration"))
    }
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
        let e = p.validate().unwrap_err();
        assert!(matches!(e, ConfigError::OutOfRange { .. }), "{e}");
        assert_eq!(e.key(), "soil.shaft_friction_pa");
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
