//! Scripted operator: a timed list of lever and button states (plain values, serde), so tests
//! and the simulation mode can drive the assisted controller like a person in the cab; and
//! [`StrokeOperator`], who holds the lever until the pile has gone the stroke's length (the
//! robustness matrix), with an overall time limit. [`Operator`] is either.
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
    /// 3 m/min (52.5 %) for 44 s (2.2 m, less what the daemon withholds while θ settles:
    /// about 2 s on the twin, so about 2.1 m), stop the lever, release enable at 53 s.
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
                step(52.0, 0.0, true),
                step(53.0, 0.0, false),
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
    fn default_script_asks_for_two_point_two_metres_at_three_m_per_min() {
        let s = OperatorScript::default();
        s.validate().unwrap();
        assert!(!s.at(0.5).enable && s.at(0.5).feed_neutral);
        assert!(s.at(2.0).enable && s.at(2.0).feed_neutral);
        // Integrate ḋ over the script with the daemon's lever mapping.
        let mut d = 0.0;
        let dt = 0.001;
        for k in 0..60_000 {
            let i = s.at(f64::from(k) * dt);
            d += default_feed_rate_m_per_s(i.feed_axis_pct) * dt;
        }
        assert!((d - 2.2).abs() < 1e-6, "{d}");
        assert!((default_feed_rate_m_per_s(s.at(10.0).feed_axis_pct) * 60.0 - 3.0).abs() < 1e-12);
        assert!(s.at(52.5).enable && s.at(52.5).feed_neutral);
        assert!(!s.at(54.0).enable);
    }

    #[test]
    fn stroke_operator_holds_the_lever_until_the_stroke_is_done() {
        let mut op = StrokeOperator::new(2.0, 0.0, 52.5, 0.0, 100.0);
        op.validate().unwrap();
        assert!(!op.at(0.5).enable);
        assert!(op.at(2.0).enable && op.at(2.0).feed_neutral);
        // Pile goes down 1 cm per observed period from the push on.
        let mut t = 8.0;
        let mut y = 0.0;
        while op.lever_off_s().is_none() && t < 100.0 {
            op.observe(t, [0.0, y]);
            assert!(op.lever_off_s().is_some() || !op.at(t).feed_neutral);
            t += 0.01;
            y -= 0.01;
        }
        let off = op.lever_off_s().unwrap();
        assert!((off - 8.0 - 2.0).abs() < 0.02, "{off}");
        assert!(op.at(off).feed_neutral && op.at(off + 0.5).enable);
        assert!(!op.at(off + 1.0).enable);
        assert!(!op.finished(off + 1.5) && op.finished(off + 2.0));
        // A pile that never moves: the operator gives up at the time limit.
        let mut stuck = StrokeOperator::new(2.0, 0.0, 52.5, 0.0, 30.0);
        let mut t = 8.0;
        while t < 31.0 {
            stuck.observe(t, [0.0, 0.0]);
            t += 0.01;
        }
        assert!((stuck.lever_off_s().unwrap() - 30.0).abs() < 0.011);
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

/// An operator who presses enable, pushes a lever at a set time and holds it until the grip
/// point has moved `stroke_m` along the line (watching the pile, not the clock) or the time
/// limit comes, then centres the lever and releases enable.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StrokeOperator {
    /// Half-width of the joysticks' neutral band.
    pub neutral_band_pct: f64,
    /// Enable pressed at this time.
    pub engage_at_s: f64,
    /// Lever pushed at this time (the daemon feeds once aligned).
    pub push_at_s: f64,
    /// Feed axis held during the stroke, %.
    pub feed_axis_pct: f64,
    /// Boom axis held during the stroke, % (semi-automatic mode).
    pub boom_axis_pct: f64,
    /// Length to feed, m along the line.
    pub stroke_m: f64,
    /// Line angle θd, rad: the feed direction is E_d = (sin θd, −cos θd).
    pub theta_d_rad: f64,
    /// The operator gives up (centres the lever) at this simulated time.
    pub time_limit_s: f64,
    /// Enable is released this long after the lever, and the script ends as long again later.
    pub linger_s: f64,
    /// Grip point when the lever was pushed (state).
    #[serde(skip)]
    start_grip_m: Option<[f64; 2]>,
    /// When the lever was centred (state).
    #[serde(skip)]
    lever_off_s: Option<f64>,
}

impl StrokeOperator {
    /// An operator for a stroke of `stroke_m` along θd with the given lever deflections;
    /// engage at 1 s, push at 8 s, give up at `time_limit_s`, linger 1 s.
    #[must_use]
    pub fn new(
        stroke_m: f64,
        theta_d_rad: f64,
        feed_axis_pct: f64,
        boom_axis_pct: f64,
        time_limit_s: f64,
    ) -> Self {
        Self {
            neutral_band_pct: 2.0,
            engage_at_s: 1.0,
            push_at_s: 8.0,
            feed_axis_pct,
            boom_axis_pct,
            stroke_m,
            theta_d_rad,
            time_limit_s,
            linger_s: 1.0,
            start_grip_m: None,
            lever_off_s: None,
        }
    }

    /// Checks times and axis ranges.
    pub fn validate(&self) -> Result<(), ScriptError> {
        if !(0.0..=100.0).contains(&self.neutral_band_pct) {
            return Err(ScriptError::BadNeutralBand(self.neutral_band_pct));
        }
        let times = [
            self.engage_at_s,
            self.push_at_s,
            self.time_limit_s,
            self.time_limit_s + self.linger_s,
        ];
        for (index, w) in times.windows(2).enumerate() {
            if let [a, b] = w
                && (!a.is_finite() || !b.is_finite() || b < a)
            {
                return Err(ScriptError::BadTime {
                    index: index + 1,
                    at_s: *b,
                });
            }
        }
        for value in [self.feed_axis_pct, self.boom_axis_pct] {
            if !(-100.0..=100.0).contains(&value) {
                return Err(ScriptError::BadAxis { index: 1, value });
            }
        }
        if !self.stroke_m.is_finite() || !self.theta_d_rad.is_finite() {
            return Err(ScriptError::BadAxis {
                index: 1,
                value: self.stroke_m,
            });
        }
        Ok(())
    }

    /// Watches the pile after a period: records the grip point at the push and centres the
    /// lever once the stroke is done or time is up.
    pub fn observe(&mut self, t_s: f64, grip_m: [f64; 2]) {
        if t_s < self.push_at_s || self.lever_off_s.is_some() {
            return;
        }
        let g0 = *self.start_grip_m.get_or_insert(grip_m);
        let e_d = [self.theta_d_rad.sin(), -self.theta_d_rad.cos()];
        let fed = (grip_m[0] - g0[0]) * e_d[0] + (grip_m[1] - g0[1]) * e_d[1];
        if fed >= self.stroke_m || t_s >= self.time_limit_s {
            self.lever_off_s = Some(t_s);
        }
    }

    /// The cab display shows a fault: the operator gives up on the stroke (centres the lever
    /// now, releases enable a linger later).
    pub fn notice_fault(&mut self, t_s: f64) {
        if t_s >= self.push_at_s && self.lever_off_s.is_none() {
            self.lever_off_s = Some(t_s);
        }
    }

    /// When the lever was centred (stroke done, time up or a fault), if it was.
    pub fn lever_off_s(&self) -> Option<f64> {
        self.lever_off_s
    }

    /// Input at time `t_s`.
    pub fn at(&self, t_s: f64) -> OperatorInput {
        let off = self.lever_off_s.unwrap_or(f64::INFINITY);
        let pushing = t_s >= self.push_at_s && t_s < off;
        let enable = t_s >= self.engage_at_s && t_s < off + self.linger_s;
        let (feed, boom) = if pushing {
            (self.feed_axis_pct, self.boom_axis_pct)
        } else {
            (0.0, 0.0)
        };
        OperatorInput {
            feed_axis_pct: feed,
            boom_axis_pct: boom,
            enable,
            feed_neutral: feed.abs() <= self.neutral_band_pct,
            boom_neutral: boom.abs() <= self.neutral_band_pct,
        }
    }

    /// Whether the operator is done (lever centred, enable released and a linger later).
    pub fn finished(&self, t_s: f64) -> bool {
        self.lever_off_s
            .is_some_and(|off| t_s >= off + 2.0 * self.linger_s)
    }
}

/// Who works the levers: a timed script or a stroke operator.
#[derive(Debug, Clone, PartialEq)]
pub enum Operator {
    /// A timed script (the default stroke, the vcan scenarios).
    Script(OperatorScript),
    /// Holds the lever until the stroke is done.
    Stroke(StrokeOperator),
}

impl Operator {
    /// Checks the script.
    pub fn validate(&self) -> Result<(), ScriptError> {
        match self {
            Self::Script(s) => s.validate(),
            Self::Stroke(s) => s.validate(),
        }
    }

    /// Input at time `t_s`.
    pub fn at(&self, t_s: f64) -> OperatorInput {
        match self {
            Self::Script(s) => s.at(t_s),
            Self::Stroke(s) => s.at(t_s),
        }
    }

    /// Lets the operator see the pile after a period (only the stroke operator looks).
    pub fn observe(&mut self, t_s: f64, grip_m: [f64; 2]) {
        if let Self::Stroke(s) = self {
            s.observe(t_s, grip_m);
        }
    }

    /// The daemon reports a fault (the stroke operator gives up; a script plays on).
    pub fn notice_fault(&mut self, t_s: f64) {
        if let Self::Stroke(s) = self {
            s.notice_fault(t_s);
        }
    }

    /// Whether the operator has nothing more to do (a timed script never says so: it runs
    /// for the caller's duration).
    pub fn finished(&self, t_s: f64) -> bool {
        match self {
            Self::Script(_) => false,
            Self::Stroke(s) => s.finished(t_s),
        }
    }
}
