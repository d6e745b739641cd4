//! [`SupervisorConfig`]: the `[supervisor]` section of the daemon config and its checks.

use serde::{Deserialize, Serialize};

use super::io::EngageMode;
use crate::validate::{ConfigError, check_f64, check_u32};

/// Supervisor configuration (`[supervisor]` in the daemon config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
/// Every key is required: a file that omits a safety key is refused, never given a default.
#[serde(deny_unknown_fields)]
pub struct SupervisorConfig {
    /// Nominal transmit period of each inclinometer, ms.
    pub inclinometer_period_ms: u32,
    /// Nominal transmit period of each stroke sensor, ms.
    pub stroke_period_ms: u32,
    /// Nominal transmit period of the cylinder pressure frame, ms (judged only when the
    /// pressure feedback is on).
    pub pressure_period_ms: u32,
    /// Nominal transmit period of the joystick, ms.
    pub joystick_period_ms: u32,
    /// Nominal transmit period of the valve driver status, ms.
    pub valve_status_period_ms: u32,
    /// A sensor (inclinometer, stroke, pressure, valve status) is timed out when silent for more than
    /// this many of its periods.
    pub sensor_timeout_periods: u32,
    /// The joystick is timed out when silent for more than this many of its periods.
    pub joystick_timeout_periods: u32,
    /// A stroke sensor (or the cylinder pressure frame) is frozen after this many
    /// consecutive cycles in which a new frame arrived without its rolling counter advancing.
    pub stroke_freeze_cycles: u32,
    /// Largest allowed angle-against-stroke disagreement per joint, rad.
    pub plausibility_tolerance_rad: f64,
    /// Consecutive cycles beyond (to raise) or within (to clear) the tolerance.
    pub plausibility_persistence_cycles: u32,
    /// Margin around each joint's working range (`controller.joints.*.phi_*_deg`) outside
    /// which an angle measurement is physically impossible: `invalid_measurement` at once, rad.
    pub range_margin_rad: f64,
    /// Margin around each cylinder's retracted..extended length outside which a stroke
    /// measurement is physically impossible: `invalid_measurement` at once, m.
    pub range_margin_m: f64,
    /// Largest allowed joint-angle loop error in assisted mode, rad.
    pub joint_error_max_rad: f64,
    /// Largest allowed cylinder-length loop error in semi-auto mode, m.
    pub cylinder_error_max_m: f64,
    /// Largest allowed pile orientation error once aligned, rad.
    pub orientation_error_max_rad: f64,
    /// Longest allowed alignment, s.
    pub align_timeout_s: f64,
    /// Half-width of the band around zero orientation error through which a reversal of the
    /// swing counts while aligning, rad.
    pub align_swing_band_rad: f64,
    /// Reversals through the band within `align_swing_window_s` that make `align_swing`
    /// (2..=16).
    pub align_swing_reversals: u32,
    /// The time the reversals must fall within, s.
    pub align_swing_window_s: f64,
    /// How long Hold keeps the pile line: an enable press within this time resumes the
    /// stroke on the kept line (after a re-alignment); after it Hold becomes Standby and the
    /// next engagement captures a new line, s.
    pub resume_window_s: f64,
    /// Longest a feed the operator asks for may stay withheld in Feed, s, net of half the
    /// time it fed since: a stroke paused more than a third of its time reaches it too.
    pub feed_withheld_timeout_s: f64,
    /// Feed rate at full forward lever, m/s (> 0). Linear in the travel beyond the dead zone:
    /// half the rate at `lever_dead_zone + (1 − lever_dead_zone) / 2` deflection.
    pub feed_rate_max_m_per_s: f64,
    /// Feed rate at full backward lever, m/s (≤ 0; 0 forbids backing out).
    pub feed_rate_min_m_per_s: f64,
    /// Lever dead zone around neutral, fraction of full travel.
    pub lever_dead_zone: f64,
    /// Mode used when the input carries no mode request.
    pub default_mode: EngageMode,
    /// Sustained CAN error-frame rate allowed, 1/s.
    pub bus_errors_max_per_s: f64,
    /// Burst of CAN error frames allowed above the sustained rate.
    pub bus_errors_burst: f64,
    /// Sustained decode-error rate allowed, 1/s.
    pub decode_errors_max_per_s: f64,
    /// Burst of decode errors allowed above the sustained rate.
    pub decode_errors_burst: f64,
    /// Sustained cycle-overrun rate allowed, 1/s.
    pub cycle_overruns_max_per_s: f64,
    /// Burst of cycle overruns allowed above the sustained rate.
    pub cycle_overruns_burst: f64,
}

impl Default for SupervisorConfig {
    fn default() -> Self {
        Self {
            inclinometer_period_ms: 10,
            stroke_period_ms: 10,
            pressure_period_ms: 20,
            joystick_period_ms: 20,
            valve_status_period_ms: 10,
            sensor_timeout_periods: 3,
            joystick_timeout_periods: 3,
            stroke_freeze_cycles: 3,
            // Dynamic inclinometer accuracy is ±0.3–1°; 2° leaves room for it and for the
            // stroke-to-angle transform.
            plausibility_tolerance_rad: 0.035,
            plausibility_persistence_cycles: 5,
            // 10° and 5 cm: beyond sensor noise and a plant that differs from the config, far
            // inside what a wrapped or corrupt reading gives.
            range_margin_rad: 0.175,
            range_margin_m: 0.05,
            joint_error_max_rad: 0.05,
            cylinder_error_max_m: 0.03,
            // A little above the 1 % verticality tolerance of EN 12063 (0.01 rad).
            orientation_error_max_rad: 0.02,
            align_timeout_s: 15.0,
            // ±0.29°, the controller's hold tolerance: a pile that settles crosses it once or
            // twice (its overshoot); a hanging pile the loop drives swings through it 4 times
            // a second (docs/robustness.md, "A swinging alignment stops").
            align_swing_band_rad: 0.005,
            align_swing_reversals: 6,
            align_swing_window_s: 4.0,
            resume_window_s: 30.0,
            feed_withheld_timeout_s: 5.0,
            // Penetration is ≈ 3 m/min in sand: 0.1 m/s (6 m/min) bounds the operator.
            feed_rate_max_m_per_s: 0.1,
            feed_rate_min_m_per_s: -0.05,
            lever_dead_zone: 0.05,
            default_mode: EngageMode::Assisted,
            bus_errors_max_per_s: 5.0,
            bus_errors_burst: 10.0,
            decode_errors_max_per_s: 5.0,
            decode_errors_burst: 10.0,
            cycle_overruns_max_per_s: 1.0,
            cycle_overruns_burst: 3.0,
        }
    }
}

impl SupervisorConfig {
    /// Checks every value against its allowed range; the error names the key.
    ///
    /// # Errors
    /// [`ConfigError`] naming the key (relative to `[supervisor]`).
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_u32(
            "inclinometer_period_ms",
            self.inclinometer_period_ms,
            1,
            10_000,
        )?;
        check_u32("stroke_period_ms", self.stroke_period_ms, 1, 10_000)?;
        check_u32("pressure_period_ms", self.pressure_period_ms, 1, 10_000)?;
        check_u32("joystick_period_ms", self.joystick_period_ms, 1, 10_000)?;
        check_u32(
            "valve_status_period_ms",
            self.valve_status_period_ms,
            1,
            10_000,
        )?;
        check_u32(
            "sensor_timeout_periods",
            self.sensor_timeout_periods,
            1,
            100,
        )?;
        check_u32(
            "joystick_timeout_periods",
            self.joystick_timeout_periods,
            1,
            100,
        )?;
        check_u32("stroke_freeze_cycles", self.stroke_freeze_cycles, 1, 1000)?;
        check_u32(
            "plausibility_persistence_cycles",
            self.plausibility_persistence_cycles,
            1,
            1000,
        )?;
        check_f64(
            "plausibility_tolerance_rad",
            self.plausibility_tolerance_rad,
            0.0,
            0.5,
            true,
        )?;
        check_f64("range_margin_rad", self.range_margin_rad, 0.0, 0.5, false)?;
        check_f64("range_margin_m", self.range_margin_m, 0.0, 0.5, false)?;
        check_f64(
            "joint_error_max_rad",
            self.joint_error_max_rad,
            0.0,
            0.5,
            true,
        )?;
        check_f64(
            "orientation_error_max_rad",
            self.orientation_error_max_rad,
            0.0,
            0.5,
            true,
        )?;
        check_f64(
            "cylinder_error_max_m",
            self.cylinder_error_max_m,
            0.0,
            0.5,
            true,
        )?;
        check_f64("align_timeout_s", self.align_timeout_s, 0.0, 600.0, true)?;
        check_f64(
            "align_swing_band_rad",
            self.align_swing_band_rad,
            0.0,
            0.1,
            true,
        )?;
        check_u32(
            "align_swing_reversals",
            self.align_swing_reversals,
            2,
            super::machine::MAX_SWING_REVERSALS_U32,
        )?;
        check_f64(
            "align_swing_window_s",
            self.align_swing_window_s,
            0.0,
            60.0,
            true,
        )?;
        check_f64("resume_window_s", self.resume_window_s, 0.0, 3600.0, false)?;
        check_f64(
            "feed_withheld_timeout_s",
            self.feed_withheld_timeout_s,
            0.0,
            600.0,
            true,
        )?;
        check_f64(
            "feed_rate_max_m_per_s",
            self.feed_rate_max_m_per_s,
            0.0,
            1.0,
            true,
        )?;
        check_f64(
            "feed_rate_min_m_per_s",
            self.feed_rate_min_m_per_s,
            -1.0,
            0.0,
            false,
        )?;
        check_f64("lever_dead_zone", self.lever_dead_zone, 0.0, 0.5, false)?;
        check_f64(
            "bus_errors_max_per_s",
            self.bus_errors_max_per_s,
            0.0,
            1e4,
            false,
        )?;
        check_f64("bus_errors_burst", self.bus_errors_burst, 0.0, 1e6, false)?;
        check_f64(
            "decode_errors_max_per_s",
            self.decode_errors_max_per_s,
            0.0,
            1e4,
            false,
        )?;
        check_f64(
            "decode_errors_burst",
            self.decode_errors_burst,
            0.0,
            1e6,
            false,
        )?;
        check_f64(
            "cycle_overruns_max_per_s",
            self.cycle_overruns_max_per_s,
            0.0,
            1e4,
            false,
        )?;
        check_f64(
            "cycle_overruns_burst",
            self.cycle_overruns_burst,
            0.0,
            1e6,
            false,
        )?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_config_is_valid_and_every_bound_is_checked() {
        SupervisorConfig::default().validate().unwrap();
        type Breaker = fn(&mut SupervisorConfig);
        let bad: [(&str, Breaker); 15] = [
            ("pressure_period_ms", |c| c.pressure_period_ms = 0),
            ("align_swing_band_rad", |c| c.align_swing_band_rad = 0.0),
            ("align_swing_reversals", |c| c.align_swing_reversals = 17),
            ("align_swing_window_s", |c| {
                c.align_swing_window_s = f64::NAN
            }),
            ("resume_window_s", |c| c.resume_window_s = -1.0),
            ("resume_window_s", |c| c.resume_window_s = f64::NAN),
            ("inclinometer_period_ms", |c| c.inclinometer_period_ms = 0),
            ("valve_status_period_ms", |c| {
                c.valve_status_period_ms = 10_001
            }),
            ("joystick_timeout_periods", |c| {
                c.joystick_timeout_periods = 0
            }),
            ("stroke_freeze_cycles", |c| c.stroke_freeze_cycles = 0),
            ("joint_error_max_rad", |c| c.joint_error_max_rad = 0.0),
            ("align_timeout_s", |c| c.align_timeout_s = f64::INFINITY),
            ("feed_withheld_timeout_s", |c| {
                c.feed_withheld_timeout_s = 0.0
            }),
            ("feed_rate_max_m_per_s", |c| c.feed_rate_max_m_per_s = 0.0),
            ("lever_dead_zone", |c| c.lever_dead_zone = -0.1),
        ];
        for (key, f) in bad {
            let mut c = SupervisorConfig::default();
            f(&mut c);
            let e = c.validate().unwrap_err();
            assert_eq!(e.key(), key);
            assert!(e.to_string().starts_with(&format!("{key} = ")));
        }
    }
}
