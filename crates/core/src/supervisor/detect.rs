//! Per-cycle detectors the state machine composes: timeouts, debounce, leaky buckets,
//! rolling-counter freeze tracking and the lever's dead zone.

use crate::fault::{Fault, FaultSet};

use super::io::{BucketState, StrokeInput};

/// (timeout, error) faults of the inclinometers in joint order.
pub(super) const INCLINOMETER_FAULTS: [(Fault, Fault); 3] = [
    (Fault::BoomInclinometerTimeout, Fault::BoomInclinometerError),
    (Fault::ArmInclinometerTimeout, Fault::ArmInclinometerError),
    (
        Fault::PilerInclinometerTimeout,
        Fault::PilerInclinometerError,
    ),
];

/// (timeout, error, frozen) faults of the stroke sensors in joint order.
pub(super) const STROKE_FAULTS: [(Fault, Fault, Fault); 3] = [
    (
        Fault::BoomStrokeTimeout,
        Fault::BoomStrokeError,
        Fault::BoomStrokeFrozen,
    ),
    (
        Fault::ArmStrokeTimeout,
        Fault::ArmStrokeError,
        Fault::ArmStrokeFrozen,
    ),
    (
        Fault::TiltStrokeTimeout,
        Fault::TiltStrokeError,
        Fault::TiltStrokeFrozen,
    ),
];

/// Plausibility faults in joint order.
pub(super) const PLAUSIBILITY_FAULTS: [Fault; 3] = [
    Fault::BoomPlausibility,
    Fault::ArmPlausibility,
    Fault::PilerPlausibility,
];

/// The supervisor's verdict on inclinometer `joint` (0 boom, 1 arm, 2 piler) in `faults`:
/// usable unless its timeout or error fault stands. Commissioning reads the sensors through
/// this, so freshness has one judge (the supervisor's timeouts), not two.
#[must_use]
pub fn inclinometer_usable(faults: FaultSet, joint: usize) -> bool {
    INCLINOMETER_FAULTS
        .get(joint)
        .is_some_and(|&(timeout, error)| !faults.contains(timeout) && !faults.contains(error))
}

/// The supervisor's verdict on stroke sensor `joint` (0 boom, 1 arm, 2 tilt) in `faults`:
/// usable unless its timeout, error or frozen fault stands.
#[must_use]
pub fn stroke_usable(faults: FaultSet, joint: usize) -> bool {
    STROKE_FAULTS
        .get(joint)
        .is_some_and(|&(timeout, error, frozen)| {
            !faults.contains(timeout) && !faults.contains(error) && !faults.contains(frozen)
        })
}

/// Timeout in µs: more than `periods` periods of `period_ms` without a frame.
pub fn timeout_us(period_ms: u32, periods: u32) -> u64 {
    u64::from(period_ms) * u64::from(periods) * 1000
}

/// Raise after N consecutive bad cycles, clear after N consecutive good ones.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Debounce {
    active: bool,
    run: u32,
}

impl Debounce {
    pub(super) fn update(&mut self, bad: bool, n: u32) -> bool {
        if bad == self.active {
            self.run = 0;
        } else {
            self.run = self.run.saturating_add(1);
            if self.run >= n {
                self.active = bad;
                self.run = 0;
            }
        }
        self.active
    }
}

/// Leaky bucket over a cumulative event counter: each new event adds 1, the level drains at
/// `rate_per_s`; the condition holds while the level exceeds `burst`.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct LeakyBucket {
    level: f64,
    last_total: u64,
    /// Seconds since the last new event (0 in the cycle of an event).
    since_event_s: f64,
    /// The last update's result, for [`LeakyBucket::state`].
    state: BucketState,
}

impl LeakyBucket {
    pub(super) fn update(&mut self, total: u64, dt_s: f64, rate_per_s: f64, burst: f64) -> bool {
        // A counter that went backwards (daemon restarted it) adds nothing.
        let new = total.saturating_sub(self.last_total);
        self.last_total = total;
        // u64 → f64 rounds above 2^53 events; irrelevant for a rate check.
        self.level = (self.level - rate_per_s * dt_s).max(0.0) + new as f64;
        self.since_event_s = if new > 0 {
            0.0
        } else {
            self.since_event_s + dt_s
        };
        let holding = self.level > burst;
        let clear_in_s = if !holding {
            0.0
        } else if rate_per_s > 0.0 {
            (self.level - burst) / rate_per_s
        } else {
            f64::INFINITY
        };
        self.state = BucketState {
            level: self.level,
            holding,
            clear_in_s,
            held_past_cause: holding && self.since_event_s >= cause_quiet_s(rate_per_s),
        };
        holding
    }

    pub(super) const fn state(&self) -> BucketState {
        self.state
    }
}

/// How long a rate fault's events must have stopped before its cause counts as ended: twice
/// the gap the sustained rate allows between two events, at least 1 s.
#[must_use]
pub fn cause_quiet_s(rate_per_s: f64) -> f64 {
    if rate_per_s > 0.0 {
        (2.0 / rate_per_s).max(1.0)
    } else {
        1.0
    }
}

/// Rolling-counter freeze detection of one stroke sensor (or pressure frame).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct FreezeTracker {
    last_rx_us: Option<u64>,
    stale_frames: u32,
}

impl FreezeTracker {
    pub(super) fn update(&mut self, input: &StrokeInput, limit: u32) -> bool {
        let rx = input.sensor.last_rx_us;
        // The very first frame has no predecessor to compare its counter with.
        if self.last_rx_us.is_some() && rx != self.last_rx_us {
            if input.counter_advanced {
                self.stale_frames = 0;
            } else {
                self.stale_frames = self.stale_frames.saturating_add(1);
            }
        }
        self.last_rx_us = rx;
        self.stale_frames >= limit
    }
}

/// Maps a lever position to −1..1 with the dead zone removed (continuous at its edge).
pub(super) fn lever_unit(position: f64, dead_zone: f64) -> f64 {
    if !position.is_finite() {
        return 0.0;
    }
    let p = position.clamp(-1.0, 1.0);
    let mag = p.abs();
    if mag <= dead_zone {
        return 0.0;
    }
    let span = 1.0 - dead_zone;
    (p.signum() * (mag - dead_zone) / span).clamp(-1.0, 1.0)
}

/// Relative joint angle from the inclinometers − from the stroke sensor per joint, rad
/// (signed, wrapped), for [`super::SupervisorInput::plausibility_rad`]; NaN when either side
/// is unusable (the
/// supervisor treats NaN as a fault). `joint(j)` is the controller's angle ↔ length
/// transform of joint `j`; before every sensor has reported once (`all_reported` false) there
/// is nothing to compare (a sensor that never reports is a timeout, not an implausible value).
pub fn plausibility_rad<'a>(
    joint: impl Fn(crate::Joint) -> &'a crate::joint::JointTransform,
    m: &crate::Measurement,
    all_reported: bool,
) -> super::PerJoint<f64> {
    use crate::Joint;
    if !all_reported {
        return super::PerJoint::splat(0.0);
    }
    let from_stroke = |j: Joint, z: f64| joint(j).angle_rad(z).unwrap_or(f64::NAN);
    let phi1_incl = m.boom_angle_rad;
    let phi2_incl = m.arm_angle_rad - m.boom_angle_rad;
    let phi3_incl = m.piler_angle_rad - m.arm_angle_rad;
    let diff = |a: f64, b: f64| crate::geometry::wrap_angle_rad(a - b);
    let [z1, z2, z3] = m.cylinder_length_m.into_array();
    super::PerJoint {
        boom: diff(phi1_incl, from_stroke(Joint::Boom, z1)),
        arm: diff(phi2_incl, from_stroke(Joint::Arm, z2)),
        piler: diff(phi3_incl, from_stroke(Joint::Tilt, z3)),
    }
}

/// Whether every measurement lies in its physical range: each relative joint angle from the
/// inclinometers within the joint's working range widened by `margin_rad`, each cylinder
/// length within retracted..retracted+stroke widened by `margin_m`. NaN is out of range. A
/// finite but impossible value (a wrapped ±1e300, a negative length) never reaches the law.
#[must_use]
pub fn measurement_in_range(
    cfg: &crate::ControllerConfig,
    m: &crate::Measurement,
    margin_rad: f64,
    margin_m: f64,
) -> bool {
    let j = &cfg.joints;
    let joints = [&j.boom, &j.arm, &j.tilt];
    let relative = [
        m.boom_angle_rad,
        m.arm_angle_rad - m.boom_angle_rad,
        m.piler_angle_rad - m.arm_angle_rad,
    ];
    joints
        .iter()
        .zip(relative)
        .zip(m.cylinder_length_m)
        .all(|((joint, phi_rad), z_m)| {
            // Relative angles compare modulo a turn: the working range is given in one turn.
            let phi = crate::geometry::wrap_angle_rad(phi_rad);
            let lo = joint.phi_min_deg.to_radians() - margin_rad;
            let hi = joint.phi_max_deg.to_radians() + margin_rad;
            let c = &joint.cylinder;
            let angle_ok = phi_rad.abs() < 100.0 && (lo..=hi).contains(&phi);
            let length_ok =
                (c.retracted_m - margin_m..=c.retracted_m + c.stroke_m + margin_m).contains(&z_m);
            angle_ok && length_ok
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::supervisor::SensorInput;
    use crate::{Controller, Joint};

    #[test]
    fn a_sensor_is_usable_until_one_of_its_faults_stands() {
        let mut f = FaultSet::default();
        assert!((0..3).all(|j| inclinometer_usable(f, j) && stroke_usable(f, j)));
        f.insert(Fault::ArmInclinometerTimeout);
        f.insert(Fault::TiltStrokeFrozen);
        assert!(inclinometer_usable(f, 0) && !inclinometer_usable(f, 1));
        assert!(stroke_usable(f, 1) && !stroke_usable(f, 2));
        assert!(!inclinometer_usable(f, 3) && !stroke_usable(f, 3));
    }

    #[test]
    fn debounce_needs_n_consecutive_cycles_each_way() {
        let mut d = Debounce::default();
        assert!(!d.update(true, 3));
        assert!(!d.update(true, 3));
        assert!(!d.update(false, 3), "a good cycle restarts the count");
        assert!(!d.update(true, 3));
        assert!(!d.update(true, 3));
        assert!(d.update(true, 3));
        assert!(d.update(false, 3));
        assert!(d.update(false, 3));
        assert!(d.update(true, 3), "a bad cycle restarts the clearing count");
        assert!(d.update(false, 3));
        assert!(d.update(false, 3));
        assert!(!d.update(false, 3));
        // n = 1 follows the input directly.
        assert!(d.update(true, 1));
        assert!(!d.update(false, 1));
    }

    #[test]
    fn leaky_bucket_drains_at_its_rate() {
        let mut b = LeakyBucket::default();
        assert!(
            !b.update(4, 0.0, 2.0, 4.0),
            "4 at once is within a burst of 4"
        );
        assert!(b.update(5, 0.0, 2.0, 4.0));
        // 1 s drains 2: level 3.
        assert!(!b.update(5, 1.0, 2.0, 4.0));
        assert!((b.level - 3.0).abs() < 1e-12);
        // Long silence empties it, never below zero.
        assert!(!b.update(5, 100.0, 2.0, 4.0));
        assert!(b.level.abs() < 1e-12);
        // A counter reset adds nothing.
        assert!(!b.update(0, 0.0, 2.0, 4.0));
        assert!(b.level.abs() < 1e-12);
    }

    #[test]
    fn leaky_bucket_says_when_it_holds_past_its_cause() {
        // Rate 5/s, burst 10: 30 events at once hold the fault for (30 − 10)/5 = 4 s.
        let mut b = LeakyBucket::default();
        assert!(b.update(30, 0.0, 5.0, 10.0));
        let s = b.state();
        assert!(s.holding && !s.held_past_cause);
        assert!((s.clear_in_s - 4.0).abs() < 1e-9);
        // Quiet for less than cause_quiet_s(5) = 1 s: not yet "past the cause".
        for _ in 0..9 {
            b.update(30, 0.1, 5.0, 10.0);
        }
        assert!(!b.state().held_past_cause);
        b.update(30, 0.2, 5.0, 10.0);
        let s = b.state();
        assert!(s.holding && s.held_past_cause, "{s:?}");
        assert!((s.clear_in_s - 2.9).abs() < 1e-6, "{s:?}");
        // A new event: the cause is back.
        b.update(31, 0.1, 5.0, 10.0);
        assert!(!b.state().held_past_cause);
        // Drained: neither holding nor held.
        b.update(31, 10.0, 5.0, 10.0);
        assert!(b.state().clear_in_s.abs() < 1e-12);
        assert!(!b.state().holding && !b.state().held_past_cause);
    }

    #[test]
    fn freeze_tracker_counts_new_frames_without_counter_advance() {
        let frame = |t: u64, advanced: bool| StrokeInput {
            sensor: SensorInput {
                last_rx_us: Some(t),
                status_ok: true,
                value: 1.0,
            },
            counter_advanced: advanced,
        };
        let mut tr = FreezeTracker::default();
        assert!(
            !tr.update(&frame(0, false), 2),
            "first frame has no predecessor"
        );
        assert!(!tr.update(&frame(10, false), 2));
        assert!(!tr.update(&frame(10, false), 2), "same frame again");
        assert!(tr.update(&frame(20, false), 2));
        assert!(!tr.update(&frame(30, true), 2));
    }

    #[test]
    #[allow(clippy::float_cmp)] // exact zeros and clamped ends by construction
    fn lever_unit_removes_the_dead_zone_continuously() {
        assert_eq!(lever_unit(0.05, 0.05), 0.0);
        assert!(lever_unit(0.050_001, 0.05) > 0.0 && lever_unit(0.050_001, 0.05) < 1e-5);
        assert_eq!(lever_unit(1.0, 0.05), 1.0);
        assert_eq!(lever_unit(-7.0, 0.05), -1.0);
        assert!((lever_unit(0.525, 0.05) - 0.5).abs() < 1e-12);
        assert_eq!(lever_unit(f64::NAN, 0.05), 0.0);
        assert_eq!(lever_unit(f64::INFINITY, 0.05), 0.0);
        assert_eq!(lever_unit(0.3, 0.0), 0.3);
    }

    #[test]
    fn timeouts_are_periods_times_count() {
        assert_eq!(timeout_us(10, 3), 30_000);
        assert_eq!(timeout_us(20, 3), 60_000);
        assert_eq!(timeout_us(10_000, 100), 1_000_000_000);
    }

    #[test]
    fn impossible_measurements_are_out_of_range() {
        let cfg = crate::ControllerConfig::default();
        let c = Controller::new(cfg.clone()).unwrap();
        let phi: [f64; 3] = [35f64.to_radians(), -100f64.to_radians(), 66f64.to_radians()];
        let z = [Joint::Boom, Joint::Arm, Joint::Tilt]
            .map(|j| c.joint(j).length_m(phi[j.index()]).unwrap());
        let good = crate::Measurement {
            boom_angle_rad: phi[0],
            arm_angle_rad: phi[0] + phi[1],
            piler_angle_rad: phi[0] + phi[1] + phi[2],
            cylinder_length_m: z.into(),
            load_pressure_pa: [f64::NAN; 3].into(),
        };
        assert!(measurement_in_range(&cfg, &good, 0.175, 0.05));
        let mut huge = good;
        huge.boom_angle_rad = 1e300;
        assert!(!measurement_in_range(&cfg, &huge, 0.175, 0.05));
        let mut negative = good;
        negative.cylinder_length_m.arm = -0.5;
        assert!(!measurement_in_range(&cfg, &negative, 0.175, 0.05));
        let mut nan = good;
        nan.piler_angle_rad = f64::NAN;
        assert!(!measurement_in_range(&cfg, &nan, 0.175, 0.05));
    }
}
