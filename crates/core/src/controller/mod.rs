//! The controller: one pure `step` per control cycle, from sensor values and the operator's
//! command to one current setpoint per valve channel plus diagnostics.
//!
//! # Modes
//! - **Standby / Hold**: all currents exactly 0, integrators reset, disengaged. Standby drops
//!   the references; Hold keeps the pile line (θd, s_i, d_i and the feed coordinate d where
//!   the stroke stopped; in SemiAuto the measured P's d; before the first Feed the held
//!   point) until Standby. The next engagement from Hold with the same θd resumes it: Align
//!   brings P back onto the kept point of the line and θ to θd, then Feed goes on along the
//!   same line from d (the stroke length still counted from d_i), or SemiAuto follows the
//!   same s_i. How long Hold may last is the supervisor's `resume_window_s`.
//! - **Align** (angular space): P holds still at the point captured on engagement (or where
//!   the feed stopped) while the tilt loop brings θ to θd; `aligned` reports |θd − θ| within
//!   tolerance (with hysteresis).
//! - **Feed** (angular space, the product's main mode): on the first Feed cycle the line is
//!   latched: θd, s_i = P·D_d, d_i = P·E_d from the held point (eqs 12, 13 initial values);
//!   when the feed first advances, a line not yet started is captured again through the
//!   measured P (where the pile is when the stroke starts, not where it was on engagement).
//!   A stroke starts only once θ has stayed within the alignment tolerance for the settling
//!   time without a break.
//!   Each cycle d integrates ḋ (eq 12, zero-order hold: d += ḋ·dt) within
//!   d − d_i ∈ [0, max_stroke], only while aligned and never forward into a blocking
//!   reachability finding; θ1^d from eq 11, θ2^d from the corrected eq 13 (atan2 form),
//!   e1, e2 (eq 14) and e3 = θd − θ (eq 15) as wrapped differences. θd is latched for the
//!   stroke: to change it, go back to Align. Leaving Feed for Align holds P where the feed
//!   stopped; the next Feed starts a new stroke from there. A forward step that would enter a
//!   blocking finding (unreachable, working range, end-stop margin) is refused and the
//!   finding reported; the branch point is reported (with a look-ahead) but passed, since
//!   the corrected eq 13 is exact through it.
//! - **SemiAuto** (actuator space, the paper's semi-automatic mode): the operator's lever
//!   drives the boom valve; on engagement θd and s_i are latched from the stroke sensors'
//!   posture; each cycle φ2^d follows from eq 7 on the branch continuous with the measured
//!   posture ("−" with the arm pointing down the line, "+" up it; chosen on engagement,
//!   switched only at the branch point, see `actuator`) and φ3^d = θd − φ1 − φ2 (eq 8 with
//!   the measured φ2), mapped to cylinder lengths by eq 9 for the stroke PID loops.
//!   This mode uses the cylinder lengths only (φ from the corrected eq 10).
//!
//! # Feed-forward (beyond the paper; `feed_forward.enabled`, off = the PID-only baseline)
//! Feed: ḋ·E_d through the inverse Jacobian at the setpoint posture to joint rates, through
//! ∂z/∂φ (eq 9) to cylinder speeds, through the cylinder areas and the valve flow law
//! (eqs 3, 4 inverted at the nominal drop) to spool fractions added to the PID outputs.
//! SemiAuto: the boom rate the operator's spool command gives, carried to the followers by
//! dφ2^d/dφ1 (eq 7 differentiated) and eq 8; off near the branch point.
//!
//! # Dither (beyond the paper; each valve's `dither_fraction`, 0 = none)
//! The angular law adds a square wave of ± `dither_fraction` of the spool, two cycles up
//! and two down ([`DITHER_PERIOD_CYCLES`]), to each joint's command before the valve map.
//! Below `ramp_fraction` the map gives a current under the start current, so no flow: a dead
//! zone of the loop (the tilt's is 0.14° wide). With the dither the flow averaged over a
//! period grows with the command from inside that zone. It is off while the pressure
//! feedback is on (`pressure_feedback`): the two together fail the nominal stroke.
//!
//! # Engagement
//! Engagement happens on a transition into Align/Feed/SemiAuto from Standby/Hold, and on a
//! switch between the angular (Align, Feed) and actuator (SemiAuto) families. It captures the
//! current posture as the reference, so the position errors start at zero, and restarts the
//! loops bumplessly (integral 0, derivative primed with the current error). Align ↔ Feed keeps
//! the loops running.
//!
//! The first setpoint after an engagement is checked against the measured posture: if it lies
//! farther than `engagement.*_max_step_deg` on any joint (the boom and arm loop angles, the
//! pile orientation |θd − θ|), the engagement is refused: zero current from that cycle on,
//! [`ControlOutput::engagement_refused`] names the joint, until the next Standby/Hold. The
//! daemon raises `engagement_setpoint_jump` (fault 38) in that cycle.
//!
//! # Signs
//! Loop outputs are spool fractions that increase the loop's variable. θ2 is clockwise, so
//! the arm valve gets the θ2 loop's output negated; stroke loops go through the sign of ∂z/∂φ.
//! Each valve's `polarity` then gives the coil current sign.
//!
//! `step` does not allocate; every output is finite and within the configured limits, and
//! invalid inputs give zero currents with a typed [`Reachability`] finding.

mod actuator;
mod angular;
pub mod deadband;
mod feed_forward;
mod guard;

use nalgebra::Vector2;

use crate::config::{ConfigError, ControllerConfig, GainPoint};
use crate::geometry::{
    AbsAngles, KinematicsError, LineFrame, LineSolution, Linkage, wrap_angle_rad,
};
use crate::hydraulics::{Cylinder, Valve};
use crate::joint::JointTransform;
use crate::per_joint::PerJoint;
use crate::pid::Pid;
use crate::reach::{Command, Joint, Reachability, UnreachableReason};

use deadband::{DeadbandEstimator, DeadbandTuning};

/// Pascal in 100 bar: the pressure feedback's gains are per 100 bar.
const PA_PER_100_BAR: f64 = 1e7;

/// What the controller is asked to do this cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Mode {
    /// Off: zero current, loops reset.
    #[default]
    Standby,
    /// Stopped by the supervisor: zero current, loops reset (same outputs as Standby); the
    /// pile line is kept for a resumed engagement.
    Hold,
    /// Angular space: hold P, bring θ to θd.
    Align,
    /// Angular space: feed along the line at ḋ.
    Feed,
    /// Actuator space: operator drives the boom, arm and tilt follow.
    SemiAuto,
}

/// Calibrated sensor values in the conventions of the kinematics notes. Any may be NaN/inf.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measurement {
    /// Boom inclinometer: absolute boom angle φ1, CCW from +x, rad.
    pub boom_angle_rad: f64,
    /// Arm inclinometer: absolute arm axis angle φ1 + φ2, CCW from +x, rad.
    pub arm_angle_rad: f64,
    /// Piler inclinometer: absolute pile-normal angle θ = φ1 + φ2 + φ3, CCW from +x, rad.
    pub piler_angle_rad: f64,
    /// Cylinder lengths pin to pin (boom, arm, tilt), m.
    pub cylinder_length_m: PerJoint<f64>,
    /// Load pressure of each cylinder, Pa: cap force − rod force over the cap area (+
    /// extends). Read only by the pressure feedback, where its gain is not zero; NaN (or
    /// anything) elsewhere.
    pub load_pressure_pa: PerJoint<f64>,
}

/// One cycle's input.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControlInput {
    /// The mode to run.
    pub mode: Mode,
    /// Desired pile-normal direction θd, rad (0 = vertical pile). Latched on Feed start and
    /// on SemiAuto engagement.
    pub theta_d_rad: f64,
    /// Feed rate command ḋ along E_d (Feed mode), m/s; clamped to the configured limits.
    pub d_dot_m_per_s: f64,
    /// Operator's boom lever (SemiAuto), −1..1, +1 raises the boom.
    pub boom_lever: f64,
    /// Time since the previous cycle, s.
    pub dt_s: f64,
    /// The sensor values.
    pub measurement: Measurement,
    /// Pile depth estimate for gain scheduling, m (None = no scheduling).
    pub pile_depth_m: Option<f64>,
}

/// The setpoints of the running law.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Setpoints {
    /// Standby/Hold, or no valid setpoint this cycle.
    #[default]
    None,
    /// Angular-space setpoints.
    Angular {
        /// θ1^d (= φ1^d), rad.
        theta1_rad: f64,
        /// θ2^d (clockwise arm depression), rad.
        theta2_rad: f64,
        /// θd the tilt loop tracks, rad.
        theta_rad: f64,
    },
    /// Actuator-space setpoints; the boom entries are the measured values (operator-driven).
    Actuator {
        /// Cylinder lengths (boom measured, arm and tilt desired), m.
        z_m: PerJoint<f64>,
        /// Relative joint angles (φ1 measured, φ2^d, φ3^d), rad.
        phi_rad: PerJoint<f64>,
    },
}

/// One cycle's output: the valve currents and what diagnostics need. All finite.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControlOutput {
    /// Current setpoint per valve channel (boom, arm, tilt), mA; within ±limit, exactly 0.0
    /// in Standby/Hold and on invalid inputs.
    pub valve_ma: PerJoint<f64>,
    /// The mode that ran.
    pub mode: Mode,
    /// Feed coordinate of the target (Feed/Align) or of the measured P (SemiAuto), m.
    pub d_m: f64,
    /// Feed rate applied this cycle (Feed) or measured (SemiAuto), m/s.
    pub d_dot_m_per_s: f64,
    /// Normal distance s_i of the line (or of the held point in Align), m.
    pub s_i_m: f64,
    /// Feed coordinate d_i at the start of the stroke, m.
    pub d_i_m: f64,
    /// Setpoints of the running law.
    pub setpoints: Setpoints,
    /// Loop errors e1, e2, e3: rad in Align/Feed (eqs 14, 15), m in SemiAuto (e1 = 0, the
    /// boom is the operator's).
    pub errors: PerJoint<f64>,
    /// Lateral deviation of the measured P from the line (along D_d), m.
    pub lateral_m: f64,
    /// |θd − θ| within the alignment tolerance (hysteresis).
    pub aligned: bool,
    /// Typed reachability / input status.
    pub reach: Reachability,
    /// Feed-forward share of each channel's command, spool fraction in joint sense.
    pub feed_forward: PerJoint<f64>,
    /// A computed value was NaN or infinite and was replaced by zero above: the cycle's
    /// output must not drive the valves, and the supervisor treats it as a fault.
    pub non_finite: bool,
    /// Feed mode with a non-zero feed command that this cycle did not apply, and why
    /// (`None` while feeding, or with no feed asked).
    pub feed_withheld: Option<FeedWithheld>,
    /// Feed time taken back this cycle, s: the distance a paused stroke's setpoint was
    /// pulled back to the pile, at the commanded rate (the supervisor counts it as withheld
    /// time: a stroke that runs ahead of a refusing pile and is taken back has not fed).
    pub feed_taken_back_s: f64,
    /// The engagement was refused because its first setpoint lay too far from the measured
    /// posture: every current is zero until the next Standby/Hold.
    pub engagement_refused: Option<EngagementRefused>,
}

/// Why an engagement was refused: the first joint (in channel order) whose first setpoint
/// lay beyond the configured bound from the measured posture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EngagementRefused {
    /// The joint.
    pub joint: Joint,
    /// |setpoint − measured| of its loop angle, rad.
    pub step_rad: f64,
    /// The configured bound, rad.
    pub bound_rad: f64,
}

/// Why the feed the operator asks for is not applied (the reason code on the bus and in the
/// log). The discriminant is the code; 0 on the bus means feeding or no feed asked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum FeedWithheld {
    /// θ has not (or no longer) counted as aligned: the alignment tolerance for the
    /// settling time, then the wider hold tolerance.
    NotAligned = 1,
    /// Aligned, but a stopped stroke restarts only within the (tighter) alignment tolerance.
    Settling = 2,
    /// The next step would enter a blocking reachability finding (unreachable, working
    /// range, end-stop margin); the reach status says which.
    Reach = 3,
    /// The feed rate command is not finite.
    InvalidCommand = 4,
    /// The stroke has reached its configured length (not a fault: release the lever).
    StrokeComplete = 5,
    /// Refusal: the pile stopped following the feed (a boulder, a layer the machine cannot
    /// push through); the feed stays stopped until the lever is released.
    Refusal = 6,
}

impl FeedWithheld {
    /// The reason code (1..).
    #[must_use]
    pub const fn code(self) -> u8 {
        self as u8
    }

    /// Short name for logs.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::NotAligned => "not_aligned",
            Self::Settling => "settling",
            Self::Reach => "reach",
            Self::InvalidCommand => "invalid_command",
            Self::StrokeComplete => "stroke_complete",
            Self::Refusal => "refusal",
        }
    }

    /// A withheld feed with this reason counts towards the `feed_withheld` fault (all but a
    /// completed stroke).
    #[must_use]
    pub const fn is_stall(self) -> bool {
        !matches!(self, Self::StrokeComplete)
    }
}

/// Fraction of the commanded feed rate the governor keeps at the hold tolerance.
const GOVERNOR_MIN: f64 = 0.4;

/// Period of the angular law's dither, control cycles: half of it at +`dither_fraction`,
/// half at −. Four cycles is 25 Hz at the 10 ms cycle, about ten times the hanging pile's
/// mode (2.4 Hz) and near the valves' spool bandwidth (time constants of 10–50 ms), so the
/// spool follows part of the dither (docs/robustness.md, "Dither").
pub const DITHER_PERIOD_CYCLES: u32 = 4;

/// How many settling times a held feed lever waits for θ to settle before the stroke starts
/// at the next cycle θ is merely within [`SETTLE_WAIT_TOL_FRACTION`] of the tolerance.
const SETTLE_WAIT_FACTOR: f64 = 3.0;

/// After that wait, the stroke starts at the next cycle |θd − θ| is within this fraction of
/// the alignment tolerance: nearer the middle of a hunting swing, not at its edge, where the
/// swing carries θ on past the bound in the first cycles of the stroke. Measured (nominal
/// seeds 1–40 / 41–80): 1.0 (before) 39 / 38 pass, 0.75 40 / 39, 0.5 40 / 38 with the
/// lateral RMS median 1.57 → 2.14 mm; the matrix unchanged (docs/robustness.md).
const SETTLE_WAIT_TOL_FRACTION: f64 = 0.75;

/// The line of a running stroke.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Line {
    frame: LineFrame,
    s_i_m: f64,
    d_i_m: f64,
    d_m: f64,
    /// The feed advanced in the previous cycle (the stroke is under way).
    moving: bool,
    /// The feed has advanced on this line at least once. A line not yet started is captured
    /// again where P is when the feed first advances (see `angular`).
    started: bool,
}

impl Line {
    /// The line at angle θd through the point `p_m`, the feed not yet started (d = d_i).
    fn through(theta_d_rad: f64, p_m: Vector2<f64>) -> Self {
        let frame = LineFrame::new(theta_d_rad);
        let d = frame.d_m(p_m);
        Self {
            frame,
            s_i_m: frame.s_m(p_m),
            d_i_m: d,
            d_m: d,
            moving: false,
            started: false,
        }
    }
}

/// The pile line Hold keeps for a resumed engagement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldLine {
    /// θd of the line, rad.
    pub theta_d_rad: f64,
    /// Normal distance s_i of the line, m.
    pub s_i_m: f64,
    /// Feed coordinate at the start of the stroke, m.
    pub d_i_m: f64,
    /// Feed coordinate where the stroke stopped (the point a resume re-aligns onto), m.
    pub d_m: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct AngularState {
    hold_p_m: Vector2<f64>,
    line: Option<Line>,
    /// The kept line of a resumed engagement, until Feed latches it.
    resume: Option<Line>,
    theta_d_rad: f64,
    aligned: bool,
    align_within_s: f64,
    /// How long the operator's feed has waited for θ to settle (see `angular`), s.
    settle_wait_s: f64,
    /// The feed rate applied in the previous cycle (the start of the acceleration ramp), m/s.
    d_dot_last_m_per_s: f64,
    /// P measured, low-passed (`angular::CAPTURE_FILTER_S`): the line is captured through
    /// it, not through one noisy sample (the inclinometers' noise moves P by millimetres).
    p_filtered_m: Vector2<f64>,
    /// The refusal watch of the running stroke.
    refusal: RefusalWatch,
}

/// What the refusal criterion (`config::RefusalConfig`) watches in a stroke.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct RefusalWatch {
    /// The filtered P's feed coordinate in the previous Feed cycle, m.
    d_pile_last_m: Option<f64>,
    /// The pile's speed along the line, low-passed over `angular::REFUSAL_SPEED_FILTER_S`, m/s.
    pile_speed_m_per_s: f64,
    /// How long the criterion has held, s.
    held_s: f64,
    /// Refused: the feed stays withheld until the lever is released.
    refused: bool,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct ActuatorState {
    frame: LineFrame,
    s_i_m: f64,
    d_i_m: f64,
    d_prev_m: f64,
    phi2_d_rad: f64,
    branch: actuator::Eq7Branch,
    aligned: bool,
    align_within_s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum State {
    Idle,
    Angular(AngularState),
    Actuator(ActuatorState),
    /// Hold: zero current, the pile line kept.
    Held(Line),
}

/// The control core. Build with [`Controller::new`], call [`Controller::step`] every cycle.
#[derive(Debug, Clone)]
pub struct Controller {
    linkage: Linkage,
    joints: [JointTransform; 3],
    cylinders: [Cylinder; 3],
    valves: [Valve; 3],
    angular: [Pid; 3],
    actuator: [Pid; 2],
    schedule: Vec<GainPoint>,
    ff_enabled: bool,
    /// Cycles of the angular law so far, modulo [`DITHER_PERIOD_CYCLES`]: the dither's phase.
    dither_phase: u32,
    /// Factor on each joint's feed-forward (boom, arm, tilt).
    ff_scale: [f64; 3],
    /// The tilt loop's integral accumulates only while a stroke runs.
    tilt_integrates_feeding_only: bool,
    /// The tilt loop's integral gain outside a stroke and while one runs, 1/s.
    tilt_ki_per_s: [f64; 2],
    d_dot_min_m_per_s: f64,
    d_dot_max_m_per_s: f64,
    max_stroke_m: f64,
    /// Largest change of the applied feed rate per second, m/s² (infinite: none).
    feed_accel_m_per_s2: f64,
    /// Fraction of the commanded rate a stroke's first start jumps to (0: from rest).
    feed_ramp_start_fraction: f64,
    /// When a stroke counts as refused (None: never).
    refusal: Option<crate::config::RefusalConfig>,
    theta_d_max_rad: f64,
    boom_lever_gain: f64,
    stretch_margin: f64,
    branch_margin_m: f64,
    branch_lookahead_m: f64,
    align_tol_rad: f64,
    align_hold_tol_rad: f64,
    align_settle_s: f64,
    /// The tilt start-current estimate adapts in Align and while the feed waits, and drives
    /// the tilt in Align/Feed.
    adapt_tilt_start_current: bool,
    max_dt_s: f64,
    deadband: PerJoint<DeadbandEstimator>,
    deadband_tuning: DeadbandTuning,
    last_ma: [f64; 3],
    state: State,
    engage_max_step_rad: [f64; 3],
    /// The first setpoint of the running engagement has been checked.
    first_checked: bool,
    /// The running engagement was refused (until Standby/Hold).
    refused: Option<EngagementRefused>,
    /// Pressure feedback gain per joint, spool fraction per Pa (0 = off).
    pressure_gain_per_pa: [f64; 3],
    /// Time constant of the pressure feedback's high-pass, s.
    pressure_highpass_s: f64,
    /// The high-pass's low-passed load pressure per joint, Pa (None: not started, or
    /// restarted by a non-finite reading).
    pressure_lp_pa: [Option<f64>; 3],
}

impl Controller {
    /// Validates the configuration and builds the controller (disengaged).
    ///
    /// ```
    /// use sheetpiler_core::{config::ControllerConfig, controller::Controller};
    /// assert!(Controller::new(ControllerConfig::default()).is_ok());
    /// let mut bad = ControllerConfig::default();
    /// bad.linkage.l1_m = -1.0;
    /// assert!(Controller::new(bad).is_err());
    /// ```
    pub fn new(cfg: ControllerConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        let linkage = Linkage::new(cfg.linkage.l1_m, cfg.linkage.l2_m).map_err(|e| {
            ConfigError::Inconsistent {
                key: "linkage".to_owned(),
                reason: e.to_string(),
            }
        })?;
        let j = &cfg.joints;
        let joints = [
            j.boom.transform("joints.boom")?,
            j.arm.transform("joints.arm")?,
            j.tilt.transform("joints.tilt")?,
        ];
        let cylinders = [
            Cylinder::from_config(&j.boom.cylinder),
            Cylinder::from_config(&j.arm.cylinder),
            Cylinder::from_config(&j.tilt.cylinder),
        ];
        // The dither is off while the pressure feedback is on: the ripple it makes in the
        // chamber pressures, sampled every 20 ms by the pressure frame, comes back through
        // the feedback (the nominal stroke with both: 1 of 40 within the bounds, against 40
        // with either alone; docs/robustness.md, "Dither").
        let mut v = cfg.valves.clone();
        if cfg.pressure_feedback.is_on() {
            for valve in [&mut v.boom, &mut v.arm, &mut v.tilt] {
                valve.dither_fraction = 0.0;
            }
        }
        let valves = [
            Valve::from_config(&v.boom),
            Valve::from_config(&v.arm),
            Valve::from_config(&v.tilt),
        ];
        let p = &cfg.pid;
        Ok(Self {
            linkage,
            joints,
            cylinders,
            valves,
            angular: [
                Pid::new(&p.angular.boom),
                Pid::new(&p.angular.arm),
                Pid::new(&p.angular.tilt),
            ],
            actuator: [Pid::new(&p.actuator.arm), Pid::new(&p.actuator.tilt)],
            schedule: p.depth_schedule.clone(),
            ff_enabled: cfg.feed_forward.enabled,
            dither_phase: 0,
            ff_scale: cfg.feed_forward.scale,
            tilt_integrates_feeding_only: cfg.pid.angular.tilt_integrate
                == crate::config::IntegrateWhen::Feeding,
            tilt_ki_per_s: [
                p.angular.tilt.ki_per_s,
                p.angular
                    .tilt_ki_feeding_per_s
                    .unwrap_or(p.angular.tilt.ki_per_s),
            ],
            d_dot_min_m_per_s: cfg.feed.d_dot_min_m_per_s,
            d_dot_max_m_per_s: cfg.feed.d_dot_max_m_per_s,
            max_stroke_m: cfg.feed.max_stroke_m,
            feed_accel_m_per_s2: cfg.feed.accel_m_per_s2.unwrap_or(f64::INFINITY),
            feed_ramp_start_fraction: cfg.feed.ramp_start_fraction.unwrap_or(0.0),
            refusal: cfg.feed.refusal,
            theta_d_max_rad: cfg.feed.theta_d_max_deg.to_radians(),
            boom_lever_gain: cfg.semi_auto.boom_lever_gain,
            stretch_margin: cfg.reach.stretch_margin,
            branch_margin_m: cfg.reach.branch_margin * cfg.linkage.l2_m,
            branch_lookahead_m: cfg.reach.branch_lookahead_m,
            align_tol_rad: cfg.alignment.tol_deg.to_radians(),
            align_hold_tol_rad: cfg.alignment.hold_tol_deg.to_radians(),
            align_settle_s: cfg.alignment.settle_s,
            adapt_tilt_start_current: cfg.alignment.adapt_tilt_start_current,
            max_dt_s: cfg.max_dt_s,
            deadband: PerJoint {
                boom: DeadbandEstimator::new(v.boom.mean_deadband_ma()),
                arm: DeadbandEstimator::new(v.arm.mean_deadband_ma()),
                piler: DeadbandEstimator::new(v.tilt.mean_deadband_ma()),
            },
            deadband_tuning: DeadbandTuning::default(),
            last_ma: [0.0; 3],
            state: State::Idle,
            engage_max_step_rad: [
                cfg.engagement.boom_max_step_deg.to_radians(),
                cfg.engagement.arm_max_step_deg.to_radians(),
                cfg.engagement.tilt_max_step_deg.to_radians(),
            ],
            first_checked: false,
            refused: None,
            pressure_gain_per_pa: cfg
                .pressure_feedback
                .gains_per_100bar()
                .map(|g| g / PA_PER_100_BAR),
            pressure_highpass_s: cfg.pressure_feedback.highpass_s,
            pressure_lp_pa: [None; 3],
        })
    }

    /// The linkage (link lengths) the controller was built with.
    ///
    /// ```
    /// # use sheetpiler_core::{config::ControllerConfig, controller::Controller};
    /// let c = Controller::new(ControllerConfig::default()).unwrap();
    /// assert_eq!(c.linkage().l1_m(), 5.70);
    /// ```
    #[must_use]
    pub fn linkage(&self) -> &Linkage {
        &self.linkage
    }

    /// The joint transform of a joint.
    ///
    /// ```
    /// # use sheetpiler_core::{config::ControllerConfig, controller::Controller, reach::Joint};
    /// let c = Controller::new(ControllerConfig::default()).unwrap();
    /// assert!(c.joint(Joint::Boom).length_m(0.0).is_ok());
    /// ```
    #[must_use]
    pub fn joint(&self, joint: Joint) -> &JointTransform {
        match joint {
            Joint::Boom => &self.joints[0],
            Joint::Arm => &self.joints[1],
            Joint::Tilt => &self.joints[2],
        }
    }

    /// The cylinder (stroke, end stops, areas) of a joint.
    ///
    /// ```
    /// # use sheetpiler_core::{config::ControllerConfig, controller::Controller, reach::Joint};
    /// let c = Controller::new(ControllerConfig::default()).unwrap();
    /// assert_eq!(c.cylinder(Joint::Arm).load_pressure_pa(50e5, 0.0), 50e5);
    /// ```
    #[must_use]
    pub fn cylinder(&self, joint: Joint) -> &Cylinder {
        match joint {
            Joint::Boom => &self.cylinders[0],
            Joint::Arm => &self.cylinders[1],
            Joint::Tilt => &self.cylinders[2],
        }
    }

    /// True while engaged (an active mode has run since the last Standby/Hold).
    ///
    /// ```
    /// # use sheetpiler_core::{config::ControllerConfig, controller::Controller};
    /// let c = Controller::new(ControllerConfig::default()).unwrap();
    /// assert!(!c.is_engaged());
    /// ```
    #[must_use]
    pub fn is_engaged(&self) -> bool {
        matches!(self.state, State::Angular(_) | State::Actuator(_))
    }

    /// The pile line Hold keeps (None while engaged, in Standby or after a refusal).
    ///
    /// ```
    /// # use sheetpiler_core::{config::ControllerConfig, controller::Controller};
    /// let c = Controller::new(ControllerConfig::default()).unwrap();
    /// assert!(c.held_line().is_none());
    /// ```
    #[must_use]
    pub fn held_line(&self) -> Option<HeldLine> {
        match self.state {
            State::Held(l) => Some(HeldLine {
                theta_d_rad: l.frame.theta_d_rad(),
                s_i_m: l.s_i_m,
                d_i_m: l.d_i_m,
                d_m: l.d_m,
            }),
            _ => None,
        }
    }

    /// One control cycle. Pure: the result depends only on the configuration, the state left
    /// by earlier calls and `input`.
    ///
    /// ```
    /// use sheetpiler_core::config::ControllerConfig;
    /// use sheetpiler_core::controller::{ControlInput, Controller, Measurement, Mode};
    /// let mut c = Controller::new(ControllerConfig::default()).unwrap();
    /// let (phi1, phi2) = (40f64.to_radians(), -110f64.to_radians());
    /// let input = ControlInput {
    ///     mode: Mode::Align,
    ///     theta_d_rad: 0.0,
    ///     dt_s: 0.01,
    ///     measurement: Measurement {
    ///         boom_angle_rad: phi1,
    ///         arm_angle_rad: phi1 + phi2,
    ///         piler_angle_rad: 0.0,
    ///         cylinder_length_m: [f64::NAN; 3].into(),
    ///         load_pressure_pa: [f64::NAN; 3].into(),
    ///     },
    ///     ..ControlInput::default()
    /// };
    /// let out = c.step(&input);
    /// assert!(out.reach.is_ok());
    /// assert!(out.valve_ma.iter().all(|i| i.abs() < 1e-6)); // captured posture: no error
    /// // θ = θd: aligned once it has stayed so for the settling time (0.5 s).
    /// assert!(!out.aligned);
    /// let out = (0..50).map(|_| c.step(&input)).last().unwrap();
    /// assert!(out.aligned);
    /// ```
    pub fn step(&mut self, input: &ControlInput) -> ControlOutput {
        let mut out = ControlOutput {
            mode: input.mode,
            ..ControlOutput::default()
        };
        match input.mode {
            Mode::Standby => self.disengage(),
            Mode::Hold => self.hold(),
            Mode::Align | Mode::Feed | Mode::SemiAuto => {
                let dt = input.dt_s;
                let family = self.family();
                if let Some(refused) = self.refused {
                    out.engagement_refused = Some(refused);
                } else if !(dt.is_finite() && dt > 0.0 && dt <= self.max_dt_s) {
                    out.reach = Reachability::InvalidCommand { which: Command::Dt };
                } else if !(input.theta_d_rad.is_finite()
                    && input.theta_d_rad.abs() <= self.theta_d_max_rad)
                {
                    out.reach = Reachability::InvalidCommand {
                        which: Command::ThetaD,
                    };
                } else {
                    let step_rad = if input.mode == Mode::SemiAuto {
                        self.step_actuator(input, &mut out)
                    } else {
                        self.step_angular(input, &mut out)
                    };
                    if self.family() != family {
                        // An engagement: its first setpoint is checked.
                        self.first_checked = false;
                    }
                    if let Some(step_rad) = step_rad
                        && !self.first_checked
                    {
                        self.first_checked = true;
                        self.check_first_step(step_rad, &mut out);
                    }
                }
            }
        }
        self.sanitize(&mut out);
        out
    }

    /// Which law family the state belongs to (0 idle, 1 angular, 2 actuator).
    fn family(&self) -> u8 {
        match self.state {
            State::Idle => 0,
            State::Angular(_) => 1,
            State::Actuator(_) => 2,
            State::Held(_) => 3,
        }
    }

    /// Hold: zero current, loops reset like [`Self::disengage`], the pile line kept.
    fn hold(&mut self) {
        let kept = match self.state {
            State::Angular(st) => Some(
                st.line
                    .or(st.resume)
                    .unwrap_or_else(|| Line::through(st.theta_d_rad, st.hold_p_m)),
            ),
            State::Actuator(st) => Some(Line {
                frame: st.frame,
                s_i_m: st.s_i_m,
                d_i_m: st.d_i_m,
                d_m: st.d_prev_m,
                moving: false,
                // The semi-automatic stroke was following this line: keep it as it is.
                started: true,
            }),
            State::Held(l) => Some(l),
            State::Idle => None,
        };
        self.disengage();
        if let Some(mut l) = kept {
            l.moving = false;
            self.state = State::Held(l);
        }
    }

    /// The kept line a new engagement at `theta_d_rad` resumes, if any (same θd only).
    fn kept_line(&self, theta_d_rad: f64) -> Option<Line> {
        match self.state {
            State::Held(l) if (l.frame.theta_d_rad() - theta_d_rad).abs() <= 1e-9 => Some(l),
            State::Angular(st) => st.resume,
            _ => None,
        }
    }

    /// Refuses the engagement if the first setpoint's step from the posture (per joint, rad)
    /// exceeds its bound: zero current now and until Standby/Hold.
    fn check_first_step(&mut self, step_rad: [f64; 3], out: &mut ControlOutput) {
        let beyond = Joint::ALL
            .into_iter()
            .zip(step_rad.into_iter().zip(self.engage_max_step_rad))
            .find(|(_, (step, bound))| step.is_nan() || step.abs() > *bound);
        if let Some((joint, (step, bound))) = beyond {
            let refused = EngagementRefused {
                joint,
                step_rad: step.abs(),
                bound_rad: bound,
            };
            self.disengage();
            self.refused = Some(refused);
            out.valve_ma = PerJoint::splat(0.0);
            out.feed_forward = PerJoint::splat(0.0);
            out.feed_withheld = None;
            out.engagement_refused = Some(refused);
        }
    }

    /// Back to Standby: loops reset, references dropped.
    fn disengage(&mut self) {
        self.state = State::Idle;
        self.refused = None;
        self.first_checked = false;
        self.pressure_lp_pa = [None; 3];
        self.last_ma = [0.0; 3];
        self.deadband
            .each_mut()
            .into_iter()
            .for_each(|e| e.restart());
        self.angular.iter_mut().for_each(Pid::reset);
        self.actuator.iter_mut().for_each(Pid::reset);
    }

    /// Relative setpoint angles (φ1^d, φ2^d, φ3^d) of an angular-space target.
    fn relative_setpoints(a: AbsAngles, theta_d_rad: f64) -> [f64; 3] {
        let (phi1, phi2) = a.to_relative();
        [phi1, phi2, wrap_angle_rad(theta_d_rad - phi1 - phi2)]
    }

    /// Reachability of a joint-angle target: working ranges, then end stops.
    fn check_joints(&self, phi_rad: [f64; 3]) -> Reachability {
        let mut worst = Reachability::Ok;
        for ((joint, phi), (transform, cylinder)) in Joint::ALL
            .iter()
            .zip(phi_rad)
            .zip(self.joints.iter().zip(self.cylinders.iter()))
        {
            let (lo, hi) = transform.range_rad();
            let finding = if !(lo..=hi).contains(&phi) {
                Reachability::OutsideWorkingRange {
                    joint: *joint,
                    phi_rad: phi,
                }
            } else {
                match transform.length_m(phi) {
                    Ok(z) => match cylinder.end_stop_near_m(z) {
                        Some(stop_m) => Reachability::NearEndStop {
                            joint: *joint,
                            length_m: z,
                            stop_m,
                        },
                        None => Reachability::Ok,
                    },
                    Err(_) => Reachability::Unreachable {
                        reason: UnreachableReason::Singular,
                    },
                }
            };
            worst = worst.worst(finding);
        }
        worst
    }

    /// Solves the line target at (s, d) and grades it.
    fn target(
        &self,
        frame: &LineFrame,
        s_m: f64,
        d_m: f64,
    ) -> Result<(LineSolution, Reachability), KinematicsError> {
        let sol = self.linkage.line_target(frame, s_m, d_m)?;
        let mut reach = if sol.stretch > 1.0 - self.stretch_margin {
            Reachability::Unreachable {
                reason: UnreachableReason::StretchMargin {
                    stretch: sol.stretch,
                },
            }
        } else {
            Reachability::Ok
        };
        reach = reach
            .worst(self.check_joints(Self::relative_setpoints(sol.angles, frame.theta_d_rad())));
        if sol.arm_along_line_m.abs() < self.branch_margin_m {
            reach = reach.worst(Reachability::BranchPointAhead {
                arm_along_line_m: sol.arm_along_line_m,
            });
        }
        Ok((sol, reach))
    }

    /// The pressure feedback's spool fraction per joint, in the cylinder's sense (+ extends):
    /// gain × the load pressure high-passed over `highpass_s`. A joint with no gain, or whose
    /// reading is not finite (the supervisor faults that), gives 0 and restarts its filter.
    fn pressure_feedback(&mut self, load_pa: &PerJoint<f64>, dt_s: f64) -> [f64; 3] {
        let a = (dt_s / self.pressure_highpass_s).clamp(0.0, 1.0);
        let mut out = [0.0; 3];
        for ((o, (lp, gain)), p) in out
            .iter_mut()
            .zip(
                self.pressure_lp_pa
                    .iter_mut()
                    .zip(self.pressure_gain_per_pa),
            )
            .zip(load_pa.into_array())
        {
            if gain == 0.0 || !p.is_finite() {
                *lp = None;
                continue;
            }
            // The filter starts at the first reading, so the static load gives no step.
            let low = lp.map_or(p, |l| l + a * (p - l));
            *lp = Some(low);
            *o = gain * (p - low);
        }
        out
    }

    /// The estimated start current of each valve (boom, arm, tilt), mA.
    #[must_use]
    pub fn deadband_estimate_ma(&self) -> PerJoint<f64> {
        self.deadband.map(|e| e.estimate_ma())
    }

    /// Coil currents for joint-sense spool fractions `u`, through each valve's dead-band
    /// compensation at its online estimate; the estimators first learn from the previous
    /// cycle's current and the measured cylinder lengths `z_m`.
    fn drive(&mut self, u: [f64; 3], z_m: [f64; 3], dt_s: f64) -> [f64; 3] {
        // Measured (per-tolerance sweeps on plant variants): adapting the boom and arm start
        // currents as well worsened the nominal lateral tracking; the tilt, whose dead zone is
        // the orientation bias, adapts.
        std::array::from_fn(|k| {
            let u_k = u.get(k).copied().unwrap_or(0.0);
            let z_k = z_m.get(k).copied().unwrap_or(f64::NAN);
            self.channel_current_ma(k, u_k, z_k, dt_s, k == 2)
        })
    }

    /// This cycle's dither sign (+1 for the first half of [`DITHER_PERIOD_CYCLES`], −1 for
    /// the second), advancing the phase.
    fn dither_sign(&mut self) -> f64 {
        let half = DITHER_PERIOD_CYCLES / 2;
        let sign = if self.dither_phase < half { 1.0 } else { -1.0 };
        self.dither_phase = (self.dither_phase + 1) % DITHER_PERIOD_CYCLES;
        sign
    }

    /// The tilt valve's current for joint-sense spool fraction `u` in the angular law, through
    /// its start-current estimate; the estimator learns from the previous cycle's current
    /// and the tilt cylinder's length `z_m` only when `adapt` (in Align: with the toe in the
    /// soil the cylinder also stands under commanded flow while feeding, which would read as
    /// a higher start current).
    pub(super) fn tilt_current_ma(&mut self, u: f64, z_m: f64, dt_s: f64, adapt: bool) -> f64 {
        self.channel_current_ma(2, u, z_m, dt_s, adapt)
    }

    /// Channel `k`'s coil current for spool fraction `u` at its start-current estimate (which
    /// first learns, when `adapt`, from the previous cycle's current and the cylinder length
    /// `z_m`); remembered as that channel's last current. 0.0 for a channel that is not there.
    fn channel_current_ma(&mut self, k: usize, u: f64, z_m: f64, dt_s: f64, adapt: bool) -> f64 {
        let (Some(est), Some(valve), Some(last)) = (
            self.deadband.each_mut().into_iter().nth(k),
            self.valves.get(k),
            self.last_ma.get_mut(k),
        ) else {
            return 0.0;
        };
        // Positive coil current extends the cylinder (the bus contract).
        if adapt {
            est.update(
                &self.deadband_tuning,
                z_m,
                last.abs(),
                if *last == 0.0 { 0.0 } else { last.signum() },
                dt_s,
            );
        }
        let i = valve
            .current_for_deadband_ma(u, est.estimate_ma())
            .clamp(-valve.limit_ma(), valve.limit_ma());
        *last = if i.is_finite() { i } else { 0.0 };
        i
    }

    /// The feed-rate governor (the paper's suggestion): full rate while |e3| is within the
    /// alignment tolerance, falling linearly to [`GOVERNOR_MIN`] of it at the hold tolerance
    /// (beyond which the stroke pauses until θ is aligned again, and then resumes).
    fn governor(&self, e3_rad: f64) -> f64 {
        let span = self.align_hold_tol_rad - self.align_tol_rad;
        if !(span > 0.0 && e3_rad.is_finite()) {
            return 1.0;
        }
        let x = ((e3_rad.abs() - self.align_tol_rad) / span).clamp(0.0, 1.0);
        1.0 - x * (1.0 - GOVERNOR_MIN)
    }

    /// Alignment with hysteresis and settling: θ must stay within the tolerance for
    /// `settle_s` before it counts as aligned (an overshooting tilt has not arrived), and
    /// stays aligned until it leaves the wider hold tolerance. Returns (aligned, time within):
    /// the time θ has stayed within the (narrow) tolerance without a break, which a stroke
    /// waits for before it starts.
    fn update_aligned(&self, aligned: bool, within_s: f64, e3_rad: f64, dt_s: f64) -> (bool, f64) {
        let within = if e3_rad.abs() <= self.align_tol_rad {
            within_s + dt_s
        } else {
            0.0
        };
        if aligned {
            (e3_rad.abs() <= self.align_hold_tol_rad, within)
        } else {
            (within >= self.align_settle_s, within)
        }
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact zeros are the point of these checks
mod tests {
    use super::guard::sanitize_reach;
    use super::*;

    fn controller() -> Controller {
        Controller::new(ControllerConfig::default()).unwrap()
    }

    #[test]
    fn feed_forward_meters_each_direction_with_its_own_rated_flow() {
        // The same stroke with every valve's retract edge rated at 60 instead of 90 L/min:
        // a retracting cylinder's share grows by 90/60, an extending one's stays.
        let frame = LineFrame::new(0.0);
        let p0 = Vector2::new(5.8, 2.0);
        let (s, d) = (frame.s_m(p0), frame.d_m(p0) + 0.3);
        let nominal = controller();
        let mut cfg = ControllerConfig::default();
        for v in [
            &mut cfg.valves.boom,
            &mut cfg.valves.arm,
            &mut cfg.valves.tilt,
        ] {
            v.q_nom_retract_l_per_min = Some(60.0);
        }
        let slow_retract = Controller::new(cfg).unwrap();
        let sol = nominal.linkage.line_target(&frame, s, d).unwrap();
        let v = frame.e_d() * 0.05;
        let a = nominal.feed_forward(&sol, 0.0, v);
        let b = slow_retract.feed_forward(&sol, 0.0, v);
        let phi = Controller::relative_setpoints(sol.angles, 0.0);
        let mut seen = [false; 2];
        for k in 0..3 {
            // The cylinder extends when ∂z/∂φ and the joint rate (the share's sign) agree.
            let extend = nominal.joints[k].dz_dphi_m_per_rad(phi[k]) * a[k] > 0.0;
            let ratio = if extend { 1.0 } else { 1.5 };
            assert!(a[k].abs() > 1e-4, "joint {k} should move");
            assert!(
                (b[k] - ratio * a[k]).abs() < 1e-9,
                "joint {k}: {} vs {}",
                b[k],
                a[k]
            );
            seen[usize::from(extend)] = true;
        }
        assert!(
            seen[0],
            "no cylinder retracts on this stroke: the check says nothing"
        );
    }

    #[test]
    fn feed_forward_matches_the_derivative_of_the_law() {
        // Independent check: joint rates from finite differences of the line target along d.
        let c = controller();
        let frame = LineFrame::new(6f64.to_radians());
        let p0 = Vector2::new(5.8, 2.0);
        let (s, d) = (frame.s_m(p0), frame.d_m(p0) + 0.3);
        let d_dot = 0.05;
        let sol = c.linkage.line_target(&frame, s, d).unwrap();
        let ff = c.feed_forward(&sol, frame.theta_d_rad(), frame.e_d() * d_dot);
        let h = 1e-6;
        let up = c.linkage.line_target(&frame, s, d + h).unwrap().angles;
        let dn = c.linkage.line_target(&frame, s, d - h).unwrap().angles;
        let rel = |a: AbsAngles| Controller::relative_setpoints(a, frame.theta_d_rad());
        let (ru, rd) = (rel(up), rel(dn));
        let phi = rel(sol.angles);
        for k in 0..3 {
            let w = (ru[k] - rd[k]) / (2.0 * h) * d_dot;
            let z_dot = c.joints[k].dz_dphi_m_per_rad(phi[k]) * w;
            let q = c.cylinders[k].meter_in_flow_m3_per_s(z_dot);
            let expected = w.signum() * c.valves[k].fraction_for_flow(q, z_dot > 0.0);
            assert!(
                (ff[k] - expected).abs() < 1e-6,
                "joint {k}: {} vs {expected}",
                ff[k]
            );
            assert!(ff[k].abs() > 1e-4, "joint {k} should move");
        }
    }

    #[test]
    fn follower_feed_forward_matches_the_derivative_of_eq7() {
        let c = controller();
        let frame = LineFrame::new(0.0);
        let (phi1, s_i) = (0.5, 5.5);
        let f = c.linkage.follower_phi2_rad(phi1, &frame, s_i).unwrap();
        let u_boom = -0.3;
        let phi3 = wrap_angle_rad(-phi1 - f.phi2_rad);
        let ff = c.follower_feed_forward(u_boom, phi1, f.dphi2_dphi1.unwrap(), [f.phi2_rad, phi3]);
        // Boom rate from the flow law by hand: retracting (σ = −1 boom: extend raises it).
        let q = 0.3 * 90e-3 / 60.0;
        let ann = 2.0 * std::f64::consts::FRAC_PI_4 * (0.12f64.powi(2) - 0.085f64.powi(2));
        let phi1_dot = -q / ann / c.joints[0].dz_dphi_m_per_rad(phi1);
        let h = 1e-6;
        let phi2_at = |p1: f64| {
            c.linkage
                .follower_phi2_rad(p1, &frame, s_i)
                .unwrap()
                .phi2_rad
        };
        let phi2_dot = (phi2_at(phi1 + h) - phi2_at(phi1 - h)) / (2.0 * h) * phi1_dot;
        let z2_dot = c.joints[1].dz_dphi_m_per_rad(f.phi2_rad) * phi2_dot;
        let expected = z2_dot.signum()
            * c.valves[1]
                .fraction_for_flow(c.cylinders[1].meter_in_flow_m3_per_s(z2_dot), z2_dot > 0.0);
        assert!((ff[0] - expected).abs() < 1e-6, "{} vs {expected}", ff[0]);
    }

    #[test]
    fn standby_is_exactly_zero_and_disengages() {
        let mut c = controller();
        let out = c.step(&ControlInput {
            mode: Mode::Standby,
            dt_s: f64::NAN,
            ..ControlInput::default()
        });
        assert_eq!(out.valve_ma, PerJoint::splat(0.0));
        assert!(out.reach.is_ok());
        assert!(!c.is_engaged());
    }

    #[test]
    fn sanitize_removes_non_finite_diagnostics() {
        let r = sanitize_reach(Reachability::NearEndStop {
            joint: Joint::Arm,
            length_m: f64::NAN,
            stop_m: f64::INFINITY,
        });
        assert_eq!(
            r,
            Reachability::NearEndStop {
                joint: Joint::Arm,
                length_m: 0.0,
                stop_m: 0.0
            }
        );
    }
}
