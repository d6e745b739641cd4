//! The sensors' data-sheet figures: inclinometers and stroke sensors (period, resolution, noise, lag).

use serde::{Deserialize, Serialize};
use sheetpiler_core::validate::{ConfigError, check_f64, check_positive};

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

/// Chamber pressure transmitter values (a 0–600 bar, 4–20 mA transmitter read by a CAN
/// input module).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PressureSensorParams {
    /// Standard deviation of white output noise (electrical noise and the pump's ripple).
    pub noise_bar: f64,
}

impl PressureSensorParams {
    /// Checks the table; keys relative to it.
    fn validate(&self) -> Result<(), ConfigError> {
        check_f64("noise_bar", self.noise_bar, 0.0, 50.0, false)
    }
}

impl Default for PressureSensorParams {
    fn default() -> Self {
        // 0.1 % of the 600 bar span, typical of a transmitter's noise well inside its
        // 0.5 % accuracy class.
        Self { noise_bar: 0.6 }
    }
}

/// Sensors of the machine.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorParams {
    /// Boom, arm and piler inclinometers.
    pub inclinometer: InclinometerParams,
    /// Boom, arm and tilt stroke sensors.
    pub stroke: StrokeSensorParams,
    /// Cap and rod chamber pressure transmitters of the three cylinders.
    #[serde(default)]
    pub pressure: PressureSensorParams,
}

impl InclinometerParams {
    /// Checks the table; keys relative to it.
    fn validate(&self) -> Result<(), ConfigError> {
        check_f64("period_s", self.period_s, 1e-3, 10.0, false)?;
        check_positive("resolution_deg", self.resolution_deg)?;
        check_f64("noise_deg", self.noise_deg, 0.0, 10.0, false)?;
        check_positive("filter_time_constant_s", self.filter_time_constant_s)?;
        check_f64("delay_s", self.delay_s, 0.0, 1.0, false)
    }
}

impl StrokeSensorParams {
    /// Checks the table; keys relative to it.
    fn validate(&self) -> Result<(), ConfigError> {
        check_f64("period_s", self.period_s, 1e-3, 10.0, false)?;
        check_positive("resolution_m", self.resolution_m)?;
        check_f64("noise_m", self.noise_m, 0.0, 0.1, false)?;
        check_positive("speed_resolution_m_per_s", self.speed_resolution_m_per_s)?;
        check_positive(
            "speed_filter_time_constant_s",
            self.speed_filter_time_constant_s,
        )?;
        check_f64("delay_s", self.delay_s, 0.0, 1.0, false)
    }
}

impl SensorParams {
    /// Checks the section; keys relative to `[sensors]`.
    pub(super) fn validate(&self) -> Result<(), ConfigError> {
        self.inclinometer
            .validate()
            .map_err(|e| e.within("inclinometer"))?;
        self.stroke.validate().map_err(|e| e.within("stroke"))?;
        self.pressure.validate().map_err(|e| e.within("pressure"))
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
            pressure: PressureSensorParams::default(),
        }
    }
}
