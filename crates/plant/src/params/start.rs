//! Where a run starts (posture, vibrator, chamber pressures) and how it is integrated (sub-step).

use serde::{Deserialize, Serialize};
use sheetpiler_core::validate::{ConfigError, check_f64, check_finite};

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

impl InitialParams {
    /// Checks the section against the machine it starts on (the boom and arm lengths, the
    /// port relief pressure); keys relative to `[initial]`.
    pub(super) fn validate(
        &self,
        boom_length_m: f64,
        arm_length_m: f64,
        port_relief_pa: f64,
    ) -> Result<(), ConfigError> {
        check_finite("boom_end_m", &self.boom_end_m)?;
        check_f64("theta_deg", self.theta_deg, -45.0, 45.0, false)?;
        check_f64(
            "hold_pressure_pa",
            self.hold_pressure_pa,
            0.0,
            port_relief_pa,
            false,
        )?;
        let reach = self.boom_end_m[0].hypot(self.boom_end_m[1]);
        if reach >= boom_length_m + arm_length_m || reach <= (boom_length_m - arm_length_m).abs() {
            return Err(ConfigError::Inconsistent {
                key: "boom_end_m".to_owned(),
                reason: "the boom end lies outside the reach of boom and arm".to_owned(),
            });
        }
        Ok(())
    }
}

impl IntegrationParams {
    /// Checks the section; keys relative to `[integration]`.
    pub(super) fn validate(&self) -> Result<(), ConfigError> {
        check_f64("substep_s", self.substep_s, 1e-6, 1e-3, false)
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
