//! The hydraulic circuit: cylinders of boom, arm and tilt, pump, supply, tank, reliefs and fluid.

use serde::{Deserialize, Serialize};
use sheetpiler_core::validate::{ConfigError, check_f64, check_finite, check_positive, check_u32};

/// The default velocity scale of the cylinders' smoothed dry friction, m/s (the soil's
/// friction uses the same 2 mm/s by default).
pub const DEFAULT_COULOMB_VELOCITY_M_PER_S: f64 = 0.002;

/// Serde default of [`CylinderParams::coulomb_velocity_m_per_s`].
const fn default_coulomb_velocity() -> f64 {
    DEFAULT_COULOMB_VELOCITY_M_PER_S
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
    /// Coulomb (dry) seal friction per cylinder, N, smoothed as F·tanh(v / v0) (optional, 0 by
    /// default: the twin has none). A sensitivity of the model, not a measured figure: with
    /// viscous friction alone a hanging pile's swing barely decays (docs/robustness.md).
    #[serde(default)]
    pub coulomb_friction_n: f64,
    /// The velocity scale v0 of that smoothing, m/s (optional, default
    /// [`DEFAULT_COULOMB_VELOCITY_M_PER_S`]): below it the dry friction acts as a steep
    /// viscous one, which keeps the semi-implicit step smooth through rest.
    #[serde(default = "default_coulomb_velocity")]
    pub coulomb_velocity_m_per_s: f64,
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

impl CylinderParams {
    /// Checks one cylinder table; keys relative to it.
    fn validate(&self) -> Result<(), ConfigError> {
        check_u32("count", self.count, 1, 8)?;
        check_positive("bore_m", self.bore_m)?;
        check_positive("rod_m", self.rod_m)?;
        if self.rod_m >= self.bore_m {
            return Err(ConfigError::Inconsistent {
                key: "rod_m".to_owned(),
                reason: "the rod must be thinner than the bore".to_owned(),
            });
        }
        check_positive("retracted_length_m", self.retracted_length_m)?;
        check_positive("stroke_m", self.stroke_m)?;
        check_f64("dead_volume_m3", self.dead_volume_m3, 0.0, 1.0, false)?;
        check_f64(
            "internal_leakage_m3_per_s_pa",
            self.internal_leakage_m3_per_s_pa,
            0.0,
            1e-9,
            false,
        )?;
        check_f64(
            "friction_n_s_per_m",
            self.friction_n_s_per_m,
            0.0,
            1e8,
            false,
        )?;
        check_f64(
            "coulomb_friction_n",
            self.coulomb_friction_n,
            0.0,
            1e6,
            false,
        )?;
        check_f64(
            "coulomb_velocity_m_per_s",
            self.coulomb_velocity_m_per_s,
            0.0,
            0.1,
            true,
        )?;
        check_finite("pin_a_m", &self.pin_a_m)?;
        check_finite("pin_b_m", &self.pin_b_m)
    }
}

impl CylinderSet {
    /// Checks the section; keys relative to `[cylinders]`.
    pub(super) fn validate(&self) -> Result<(), ConfigError> {
        for (name, c) in [
            ("boom", &self.boom),
            ("arm", &self.arm),
            ("tilt", &self.tilt),
        ] {
            c.validate().map_err(|e| e.within(name))?;
        }
        Ok(())
    }
}

impl HydraulicParams {
    /// Checks the section; keys relative to `[hydraulics]`.
    pub(super) fn validate(&self) -> Result<(), ConfigError> {
        let inconsistent = |key: &str, reason: &str| ConfigError::Inconsistent {
            key: key.to_owned(),
            reason: reason.to_owned(),
        };
        check_positive("bulk_modulus_pa", self.bulk_modulus_pa)?;
        check_f64("tank_pa", self.tank_pa, 0.0, 5e6, false)?;
        check_positive("pump_flow_m3_per_s", self.pump_flow_m3_per_s)?;
        check_positive("pump_compensator_pa", self.pump_compensator_pa)?;
        check_positive("pump_regulation_band_pa", self.pump_regulation_band_pa)?;
        if self.pump_compensator_pa - self.pump_regulation_band_pa <= self.tank_pa {
            return Err(inconsistent(
                "pump_compensator_pa",
                "the regulation band reaches below tank pressure",
            ));
        }
        check_positive("supply_volume_m3", self.supply_volume_m3)?;
        check_positive("main_relief_pa", self.main_relief_pa)?;
        check_positive("port_relief_pa", self.port_relief_pa)?;
        if self.main_relief_pa <= self.tank_pa || self.port_relief_pa <= self.tank_pa {
            return Err(inconsistent(
                "main_relief_pa",
                "relief pressures must lie above tank pressure",
            ));
        }
        check_positive("relief_override_pa", self.relief_override_pa)?;
        check_positive(
            "relief_rated_flow_m3_per_s",
            self.relief_rated_flow_m3_per_s,
        )?;
        check_positive("relief_smoothing_pa", self.relief_smoothing_pa)?;
        check_positive("min_chamber_volume_m3", self.min_chamber_volume_m3)?;
        check_f64(
            "cavitation_pa",
            self.cavitation_pa,
            -0.1e6,
            self.tank_pa,
            false,
        )?;
        check_positive(
            "end_stop_stiffness_n_per_m",
            self.end_stop_stiffness_n_per_m,
        )?;
        check_f64(
            "end_stop_damping_n_s_per_m",
            self.end_stop_damping_n_s_per_m,
            0.0,
            1e9,
            false,
        )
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
                coulomb_friction_n: 0.0,
                coulomb_velocity_m_per_s: DEFAULT_COULOMB_VELOCITY_M_PER_S,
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
                coulomb_friction_n: 0.0,
                coulomb_velocity_m_per_s: DEFAULT_COULOMB_VELOCITY_M_PER_S,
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
                coulomb_friction_n: 0.0,
                coulomb_velocity_m_per_s: DEFAULT_COULOMB_VELOCITY_M_PER_S,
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
