//! Scripted operator: a timed list of lever and button states (plain values, serde), so tests
//! and the simulation mode can drive the assisted controller like a person in the cab.
//!
//! The daemon maps the feed axis (−100…100 %) outside its dead zone continuously to ḋ:
//! ḋ = (|a| − dz)/(1 − dz)·ḋ_max (sign of a). With the defaults ḋ_max =
//! [`DEFAULT_D_DOT_MAX_M_PER_S`] and dz = [`DEFAULT_LEVER_DEAD_ZONE`], 3 m/min is 52.5 %.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Feed rate at 100 % feed axis assumed by the default script (the daemon's default).
pub const DEFAULT_D_DOT_MAX_M_PER_S: f64 = 0.1;

/// The daemon's default lever dead zone (fraction of full deflection), assumed by the
/// default script.
pub const DEFAULT_LEVER_DEAD_ZONE: f64 = 0.05;

/// Feed rate the daemon derives from a feed axis value with the default mapping, m/s.
#[must_use]
pub fn default_feed_rate_m_per_s(feed_axis_pct: f64) -> f64 {
    let a = (feed_axis_pct / 100.0).clamp(-1.0, 1.0);
    let u = ((a.abs() - DEFAULT_LEVER_DEAD_ZONE) / (1.0 - DEFAULT_LEVER_DEAD_ZONE)).max(0.0);
    a.signum() * u * DEFAULT_D_DOT_MAX_M_PER_S
}
/// Lever and button state from `at_s` until the next step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperatorStep {
    /// Start time of this state.
    pub at_s: f64,
    /// Feed axis (ḋ lever), −100…100 %.
    pub feed_axis_pct: f64,
    /// Boom manual axis, −100…100 % (any deflection cancels the assistance).
    pub boom_axis_pct: f64,
    /// Hold-to-run enable button.
    pub enable: bool,
}

/// The operator's input at one instant, as the joystick would report it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatorInput {
    /// Feed axis, −100…100 %.
    pub feed_axis_pct: f64,
    /// Boom manual axis, −100…100 %.
    pub boom_axis_pct: f64,
    /// Enable button pressed.
    pub enable: bool,
    /// Feed axis in its neutral band.
    pub feed_neutral: bool,
    /// Boom axis in its neutral band.
    pub boom_neutral: bool,
}

/// A timed operator script.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperatorScript {
    /// Half-width of the joysticks' neutral band.
    pub neutral_band_pct: f64,
    /// Steps in increasing time; before the first, everything is neutral and released.
    pub steps: Vec<OperatorStep>,
}

/// Error of [`OperatorScript::validate`].
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ScriptError {
    /// A time is not finite or decreases.
    #[error("operator step {index}: time {at_s} is not finite or earlier than the step before")]
    BadTime {
        /// Step index.
        index: usize,
        /// Its time.
        at_s: f64,
    },
    /// An axis value is outside −100…100 % or not finite.
    #[error("operator step {index}: axis value {value} outside -100..100 %")]
    BadAxis {
        /// Step index.
        index: usize,
        /// The value.
        value: f64,
    },
    /// The neutral band is not in 0…100 %.
    #[error("operator neutral_band_pct {0} outside 0..100")]
    BadNeutralBand(f64),
}

impl Default for OperatorScript {
    /// Idle 1 s (enable released, sticks neutral), press enable (alignment), at 8 s feed at
    /// 3 m/min (52.5 %) for 40 s = 2 m, stop the lever, release enable at 49 s.
    fn default() -> Self {
        let u = 0.05 / DEFAULT_D_DOT_MAX_M_PER_S;
        let feed = (DEFAULT_LEVER_DEAD_ZONE + (1.0 - DEFAULT_LEVER_DEAD_ZONE) * u) * 100.0;
        let step = |at_s, feed_axis_pct, enable| OperatorStep {
            at_s,
            feed_axis_pct,
            boom_axis_pct: 0.0,
            enable,
        };
        Self {
            neutral_band_pct: 2.0,
            steps: vec![
                step(0.0, 0.0, false),
                step(1.0, 0.0, true),
                step(8.0, feed, true),
                step(48.0, 0.0, true),
                step(49.0, 0.0, false),
            ],
        }
    }
}

impl OperatorScript {
    /// Time of the last step (0 for an empty script): the script has nothing to say after it.
    pub fn end_s(&self) -> f64 {
        self.steps.last().map_or(0.0, |s| s.at_s)
    }

    /// Checks times (finite, non-decreasing) and axis ranges.
    pub fn validate(&self) -> Result<(), ScriptError> {
        if !(0.0..=100.0).contains(&self.neutral_band_pct) {
            return Err(ScriptError::BadNeutralBand(self.neutral_band_pct));
        }
        let mut last = f64::NEG_INFINITY;
        for (index, s) in self.steps.iter().enumerate() {
            if !s.at_s.is_finite() || s.at_s < last {
                return Err(ScriptError::BadTime {
                    index,
                    at_s: s.at_s,
                });
            }
            last = s.at_s;
            for value in [s.feed_axis_pct, s.boom_axis_pct] {
                if !(-100.0..=100.0).contains(&value) {
                    return Err(ScriptError::BadAxis { index, value });
                }
            }
        }
        Ok(())
    }

    /// Input at time `t_s` (the last step with `at_s ≤ t_s`; neutral before the first).
    pub fn at(&self, t_s: f64) -> OperatorInput {
        let s = self
            .steps
            .iter()
            .take_while(|s| s.at_s <= t_s)
            .last()
            .copied()
            .unwrap_or(OperatorStep {
                at_s: 0.0,
                feed_axis_pct: 0.0,
                boom_axis_pct: 0.0,
                enable: false,
            });
        let clamp = |v: f64| {
            if v.is_finite() {
                v.clamp(-100.0, 100.0)
            } else {
                0.0
            }
        };
        let (feed, boom) = (clamp(s.feed_axis_pct), clamp(s.boom_axis_pct));
        OperatorInput {
            feed_axis_pct: feed,
            boom_axis_pct: boom,
            enable: s.enable,
            feed_neutral: feed.abs() <= self.neutral_band_pct,
            boom_neutral: boom.abs() <= self.neutral_band_pct,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_script_feeds_two_metres_at_three_m_per_min() {
        let s = OperatorScript::default();
        s.validate().unwrap();
        assert!(!s.at(0.5).enable && s.at(0.5).feed_neutral);
        assert!(s.at(2.0).enable && s.at(2.0).feed_neutral);
        // Integrate ḋ over the script with the daemon's lever mapping.
        let mut d = 0.0;
        let dt = 0.001;
        for k in 0..55_000 {
            let i = s.at(f64::from(k) * dt);
            d += default_feed_rate_m_per_s(i.feed_axis_pct) * dt;
        }
        assert!((d - 2.0).abs() < 1e-6, "{d}");
        assert!((default_feed_rate_m_per_s(s.at(10.0).feed_axis_pct) * 60.0 - 3.0).abs() < 1e-12);
        assert!(!s.at(50.0).enable);
    }

    #[test]
    fn scripts_are_data() {
        let text = "neutral_band_pct = 5.0\n[[steps]]\nat_s = 0.0\nfeed_axis_pct = 0.0\nboom_axis_pct = 30.0\nenable = true\n";
        let s: OperatorScript = toml::from_str(text).unwrap();
        s.validate().unwrap();
        assert!(!s.at(1.0).boom_neutral);
        let bad = OperatorScript {
            neutral_band_pct: 2.0,
            steps: vec![
                OperatorStep {
                    at_s: 1.0,
                    feed_axis_pct: 0.0,
                    boom_axis_pct: 0.0,
                    enable: true,
                },
                OperatorStep {
                    at_s: 0.5,
                    feed_axis_pct: 0.0,
                    boom_axis_pct: 0.0,
                    enable: true,
                },
            ],
        };
        assert!(matches!(
            bad.validate(),
            Err(ScriptError::BadTime { index: 1, .. })
        ));
    }
}
