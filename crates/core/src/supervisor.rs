//! Safety supervisor: a pure state machine that decides the control mode and owns the safe
//! state.
//!
//! The daemon calls [`Supervisor::step`] once per control cycle (read → **supervise** →
//! compute → write) with a [`SupervisorInput`] of plain values: the time, the operator's
//! joystick, the freshness and status of every sensor, the valve driver status, the
//! angle-against-stroke disagreement, the controller's report of the previous cycle and the
//! bus health. It returns a [`SupervisorOutput`]: the [`Mode`] the control law runs in,
//! whether valve currents may be non-zero, the allowed feed rate, the active faults with the
//! one DM1 reports, and the transitions of this cycle so that each change is logged once.
//!
//! # Rules
//! - Hold-to-run: valves are enabled only in [`Mode::Align`], [`Mode::Feed`] and
//!   [`Mode::SemiAuto`], and only while the enable button is held. Releasing it drops to
//!   [`Mode::Hold`] in the same cycle.
//! - Engagement ([`Mode::Standby`] or [`Mode::Hold`] → [`Mode::Align`]) needs an enable *press*
//!   (enable seen released since the last engagement or since start), both levers neutral and
//!   no active fault. A press with a lever out of neutral raises
//!   [`Fault::NotNeutralAtEngagement`].
//! - Align → Feed (assisted) or SemiAuto once the controller reports `aligned`.
//! - Any fault → [`Mode::Fault`] in the cycle it is detected. Fault is left for Standby only
//!   when enable is released and no fault is active; latching faults
//!   ([`crate::fault::FaultInfo::latching`]) clear only once enable is released.
//! - Any manual input on the lever the running mode does not use (boom lever in assisted
//!   mode, feed lever in semi-auto) cancels the assistance: Hold. So does a change of the
//!   mode request.
//!
//! Time is the daemon's monotonic clock in microseconds, passed in; the supervisor never
//! reads a clock. Nothing here allocates.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::fault::{Fault, FaultSet};

/// The mode the control law runs in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Mode {
    /// Idle, zero current; waiting for an engagement.
    Standby,
    /// The controller brings the pile orientation θ to θd while the grip point P holds still.
    Align,
    /// Assisted piling: the operator's feed lever sets the feed rate ḋ along the pile line.
    Feed,
    /// Semi-automatic: the operator drives the boom by hand, the servos drive arm and piler
    /// (the paper's actuator-space mode).
    SemiAuto,
    /// Paused after a release of enable or an operator override: zero current, pile line kept.
    Hold,
    /// A fault was detected: zero current, latched until enable is released and faults clear.
    Fault,
}

impl Mode {
    /// Whether the control law drives the valves in this mode.
    #[must_use]
    pub const fn valves_enabled(self) -> bool {
        matches!(self, Self::Align | Self::Feed | Self::SemiAuto)
    }

    /// Short name for logs and systemd `STATUS=`.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Standby => "standby",
            Self::Align => "align",
            Self::Feed => "feed",
            Self::SemiAuto => "semi-auto",
            Self::Hold => "hold",
            Self::Fault => "fault",
        }
    }
}

impl core::fmt::Display for Mode {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// Which operating mode an engagement leads to after alignment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EngageMode {
    /// Assisted: the operator sets only the feed rate ([`Mode::Feed`]).
    #[default]
    Assisted,
    /// Semi-automatic: the operator drives the boom ([`Mode::SemiAuto`]).
    SemiAuto,
}

/// A J1939 two-bit discrete parameter as the joystick reports a button.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum ButtonState {
    /// Not pressed (0b00).
    #[default]
    Released,
    /// Pressed (0b01).
    Pressed,
    /// Error indicator (0b10).
    Error,
    /// Not available (0b11).
    NotAvailable,
}

/// One joystick axis as decoded from the joystick frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LeverInput {
    /// Position normalised to −1..1 (values outside are clamped).
    pub position: f64,
    /// The joystick's own neutral-position status bit. The supervisor counts a lever as
    /// neutral only when this bit is set *and* |position| is within the dead zone.
    pub neutral: bool,
}

/// The operator joystick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JoystickInput {
    /// Receive time of the latest joystick frame (µs, daemon monotonic clock); `None` before
    /// the first frame.
    pub last_rx_us: Option<u64>,
    /// The hold-to-run enable button.
    pub enable: ButtonState,
    /// The feed lever (assisted mode: ḋ).
    pub feed: LeverInput,
    /// The boom lever (semi-auto: manual boom command; assisted: an override).
    pub boom: LeverInput,
}

/// A sensor's freshness, status and value.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorInput {
    /// Receive time of the latest frame (µs, daemon monotonic clock); `None` before the first.
    pub last_rx_us: Option<u64>,
    /// The latest frame's own status is good: no error code, figure of merit usable.
    pub status_ok: bool,
    /// The decoded value of the latest frame (rad or m); checked for NaN/inf once a frame has
    /// been received.
    pub value: f64,
}

/// A cylinder stroke sensor: a [`SensorInput`] plus its rolling-counter check.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StrokeInput {
    /// Freshness, status and value.
    pub sensor: SensorInput,
    /// The latest frame's rolling counter differs from the frame before it. Evaluated only
    /// when `sensor.last_rx_us` changed since the previous cycle (a new frame arrived).
    pub counter_advanced: bool,
}

pub use crate::per_joint::PerJoint;

/// The valve driver's status frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ValveDriverInput {
    /// Receive time of the latest status frame (µs); `None` before the first.
    pub last_rx_us: Option<u64>,
    /// The driver reports a fault state.
    pub faulted: bool,
    /// The driver's exit/reason code (AVnC style: 1 operator presence, 3 override, 5 command
    /// timeout, 7 not calibrated, 9 function fault). Carried for logs; `faulted` decides.
    pub reason_code: u8,
}

/// Servo-loop tracking errors |e| as the control law measures them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LoopErrors {
    /// Joint-angle loops (assisted mode), rad.
    AngularRad(PerJoint<f64>),
    /// Cylinder-length loops (actuator space, semi-auto), m.
    ActuatorM(PerJoint<f64>),
}

impl Default for LoopErrors {
    fn default() -> Self {
        Self::AngularRad(PerJoint::splat(0.0))
    }
}

/// What the controller reported in the previous cycle. The reach flags count only when the
/// supervisor's previous output let the controller drive (Align, Feed, SemiAuto: the report
/// then describes commanded motion); the tracking and orientation bounds only in Feed and
/// SemiAuto, since removing the orientation error is what Align is for. Non-finite numbers
/// are a fault in every mode.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControllerReport {
    /// θ reached θd within the controller's alignment tolerance.
    pub aligned: bool,
    /// The target is outside the reachable workspace.
    pub unreachable: bool,
    /// A branch point of the inverse kinematics is ahead.
    pub branch_ahead: bool,
    /// A cylinder is near its end stop.
    pub near_end_stop: bool,
    /// Tracking errors of the servo loops.
    pub loop_errors: LoopErrors,
    /// Pile orientation error θd − θ, rad.
    pub orientation_error_rad: f64,
    /// The controller withholds a feed the operator asks for (a stall, not a completed
    /// stroke); beyond `feed_withheld_timeout_s` in Feed it is the `feed_withheld` fault.
    pub feed_withheld: bool,
}

/// CAN interface health, as counted by the daemon's bus adapter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct BusInput {
    /// The interface is up (not down, not bus-off).
    pub up: bool,
    /// Number of down (or bus-off) events since the daemon started; an increase between two
    /// cycles catches a down-and-back-up the cycle did not see.
    pub down_events_total: u64,
    /// CAN error frames received since start.
    pub error_frames_total: u64,
    /// Received frames that failed decoding (length, checksum, range) since start.
    pub decode_errors_total: u64,
}

/// Everything the supervisor looks at in one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SupervisorInput {
    /// The cycle's time, µs on the daemon's monotonic clock.
    pub now_us: u64,
    /// The operator joystick.
    pub joystick: JoystickInput,
    /// Mode requested by the operator panel; `None` uses the configured default.
    pub mode_request: Option<EngageMode>,
    /// Joint inclinometers (boom, arm, piler).
    pub inclinometers: PerJoint<SensorInput>,
    /// Cylinder stroke sensors (boom, arm, tilt).
    pub strokes: PerJoint<StrokeInput>,
    /// Valve driver status.
    pub valve_driver: ValveDriverInput,
    /// |angle from inclinometer − angle from stroke| per joint, rad (computed by the daemon).
    pub plausibility_rad: PerJoint<f64>,
    /// The controller's report of the previous cycle.
    pub controller: ControllerReport,
    /// Bus health.
    pub bus: BusInput,
    /// Control-cycle deadline overruns since start.
    pub cycle_overruns_total: u64,
}

/// Why the mode changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Cause {
    /// Enable pressed with levers neutral and no fault.
    Engaged,
    /// The controller reported θ aligned.
    Aligned,
    /// Enable released (or no longer valid).
    EnableReleased,
    /// A lever the running mode does not use moved out of neutral.
    ManualOverride,
    /// The mode request changed.
    ModeRequestChanged,
    /// A fault became active; the most severe of those raised this cycle.
    FaultDetected(Fault),
    /// Enable released and no fault active any more.
    FaultsCleared,
}

impl Cause {
    /// Short description for logs.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::Engaged => "engaged",
            Self::Aligned => "aligned",
            Self::EnableReleased => "enable released",
            Self::ManualOverride => "manual override",
            Self::ModeRequestChanged => "mode request changed",
            Self::FaultDetected(f) => f.name(),
            Self::FaultsCleared => "faults cleared",
        }
    }
}

/// A mode transition, reported in the one cycle it happens.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ModeChange {
    /// Mode before.
    pub from: Mode,
    /// Mode after.
    pub to: Mode,
    /// Why.
    pub cause: Cause,
}

/// The supervisor's decision for one cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupervisorOutput {
    /// Mode for the control law.
    pub mode: Mode,
    /// The mode the current or next engagement leads to after alignment.
    pub target: EngageMode,
    /// `false` ⇒ the daemon must write zero currents this cycle.
    pub valves_enabled: bool,
    /// Allowed feed rate ḋ, m/s, within the configured limits; 0 unless in [`Mode::Feed`].
    pub feed_rate_m_per_s: f64,
    /// Allowed manual boom command, −1..1 after the dead zone; 0 unless in
    /// [`Mode::SemiAuto`].
    pub boom_command: f64,
    /// An enable press would be accepted as an engagement (enable seen released since the
    /// last engagement). For the operator status line.
    pub armed: bool,
    /// Active faults.
    pub faults: FaultSet,
    /// The most severe active fault: the DTC DM1 reports.
    pub dm1: Option<Fault>,
    /// The mode change of this cycle, if any.
    pub mode_change: Option<ModeChange>,
    /// Faults that became active this cycle.
    pub faults_raised: FaultSet,
    /// Faults that stopped being active this cycle.
    pub faults_cleared: FaultSet,
}

/// Supervisor configuration (`[supervisor]` in the daemon config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SupervisorConfig {
    /// Nominal transmit period of each inclinometer, ms.
    pub inclinometer_period_ms: u32,
    /// Nominal transmit period of each stroke sensor, ms.
    pub stroke_period_ms: u32,
    /// Nominal transmit period of the joystick, ms.
    pub joystick_period_ms: u32,
    /// Nominal transmit period of the valve driver status, ms.
    pub valve_status_period_ms: u32,
    /// A sensor (inclinometer, stroke, valve status) is timed out when silent for more than
    /// this many of its periods.
    pub sensor_timeout_periods: u32,
    /// The joystick is timed out when silent for more than this many of its periods.
    pub joystick_timeout_periods: u32,
    /// A stroke sensor is frozen after this many consecutive cycles in which a new frame
    /// arrived without its rolling counter advancing.
    pub stroke_freeze_cycles: u32,
    /// Largest allowed angle-against-stroke disagreement per joint, rad.
    pub plausibility_tolerance_rad: f64,
    /// Consecutive cycles beyond (to raise) or within (to clear) the tolerance.
    pub plausibility_persistence_cycles: u32,
    /// Largest allowed joint-angle loop error in assisted mode, rad.
    pub joint_error_max_rad: f64,
    /// Largest allowed cylinder-length loop error in semi-auto mode, m.
    pub cylinder_error_max_m: f64,
    /// Largest allowed pile orientation error once aligned, rad.
    pub orientation_error_max_rad: f64,
    /// Longest allowed alignment, s.
    pub align_timeout_s: f64,
    /// Longest a feed the operator asks for may stay withheld in Feed, s.
    pub feed_withheld_timeout_s: f64,
    /// Feed rate at full forward lever, m/s (> 0).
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
            joystick_period_ms: 20,
            valve_status_period_ms: 100,
            sensor_timeout_periods: 3,
            joystick_timeout_periods: 3,
            stroke_freeze_cycles: 3,
            // Dynamic inclinometer accuracy is ±0.3–1°; 2° leaves room for it and for the
            // stroke-to-angle transform.
            plausibility_tolerance_rad: 0.035,
            plausibility_persistence_cycles: 5,
            joint_error_max_rad: 0.05,
            cylinder_error_max_m: 0.03,
            // A little above the 1 % verticality tolerance of EN 12063 (0.01 rad).
            orientation_error_max_rad: 0.02,
            align_timeout_s: 15.0,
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

/// A configuration value outside its allowed range.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("supervisor.{key} = {value} is out of range (allowed: {allowed})")]
pub struct SupervisorConfigError {
    /// The config key.
    pub key: &'static str,
    /// The offending value.
    pub value: f64,
    /// The allowed range, human readable.
    pub allowed: &'static str,
}

fn check_u32(
    key: &'static str,
    value: u32,
    min: u32,
    max: u32,
    allowed: &'static str,
) -> Result<(), SupervisorConfigError> {
    if (min..=max).contains(&value) {
        Ok(())
    } else {
        Err(SupervisorConfigError {
            key,
            value: f64::from(value),
            allowed,
        })
    }
}

/// `value` finite and `lo < value <= hi` (`open_lo`) or `lo <= value <= hi`.
fn check_f64(
    key: &'static str,
    value: f64,
    lo: f64,
    hi: f64,
    open_lo: bool,
    allowed: &'static str,
) -> Result<(), SupervisorConfigError> {
    let lo_ok = if open_lo { value > lo } else { value >= lo };
    if value.is_finite() && lo_ok && value <= hi {
        Ok(())
    } else {
        Err(SupervisorConfigError {
            key,
            value,
            allowed,
        })
    }
}

impl SupervisorConfig {
    /// Checks every value against its allowed range; the error names the key.
    pub fn validate(&self) -> Result<(), SupervisorConfigError> {
        let period = "1..=10000 ms";
        check_u32(
            "inclinometer_period_ms",
            self.inclinometer_period_ms,
            1,
            10_000,
            period,
        )?;
        check_u32("stroke_period_ms", self.stroke_period_ms, 1, 10_000, period)?;
        check_u32(
            "joystick_period_ms",
            self.joystick_period_ms,
            1,
            10_000,
            period,
        )?;
        check_u32(
            "valve_status_period_ms",
            self.valve_status_period_ms,
            1,
            10_000,
            period,
        )?;
        let periods = "1..=100 periods";
        check_u32(
            "sensor_timeout_periods",
            self.sensor_timeout_periods,
            1,
            100,
            periods,
        )?;
        check_u32(
            "joystick_timeout_periods",
            self.joystick_timeout_periods,
            1,
            100,
            periods,
        )?;
        let cycles = "1..=1000 cycles";
        check_u32(
            "stroke_freeze_cycles",
            self.stroke_freeze_cycles,
            1,
            1000,
            cycles,
        )?;
        check_u32(
            "plausibility_persistence_cycles",
            self.plausibility_persistence_cycles,
            1,
            1000,
            cycles,
        )?;
        let angle = "0 < x <= 0.5 rad";
        check_f64(
            "plausibility_tolerance_rad",
            self.plausibility_tolerance_rad,
            0.0,
            0.5,
            true,
            angle,
        )?;
        check_f64(
            "joint_error_max_rad",
            self.joint_error_max_rad,
            0.0,
            0.5,
            true,
            angle,
        )?;
        check_f64(
            "orientation_error_max_rad",
            self.orientation_error_max_rad,
            0.0,
            0.5,
            true,
            angle,
        )?;
        check_f64(
            "cylinder_error_max_m",
            self.cylinder_error_max_m,
            0.0,
            0.5,
            true,
            "0 < x <= 0.5 m",
        )?;
        check_f64(
            "align_timeout_s",
            self.align_timeout_s,
            0.0,
            600.0,
            true,
            "0 < x <= 600 s",
        )?;
        check_f64(
            "feed_withheld_timeout_s",
            self.feed_withheld_timeout_s,
            0.0,
            600.0,
            true,
            "0 < x <= 600 s",
        )?;
        check_f64(
            "feed_rate_max_m_per_s",
            self.feed_rate_max_m_per_s,
            0.0,
            1.0,
            true,
            "0 < x <= 1 m/s",
        )?;
        check_f64(
            "feed_rate_min_m_per_s",
            self.feed_rate_min_m_per_s,
            -1.0,
            0.0,
            false,
            "-1 <= x <= 0 m/s",
        )?;
        check_f64(
            "lever_dead_zone",
            self.lever_dead_zone,
            0.0,
            0.5,
            false,
            "0 <= x <= 0.5",
        )?;
        let rate = "0 <= x <= 10000 per s";
        let burst = "0 <= x <= 1000000";
        check_f64(
            "bus_errors_max_per_s",
            self.bus_errors_max_per_s,
            0.0,
            1e4,
            false,
            rate,
        )?;
        check_f64(
            "bus_errors_burst",
            self.bus_errors_burst,
            0.0,
            1e6,
            false,
            burst,
        )?;
        check_f64(
            "decode_errors_max_per_s",
            self.decode_errors_max_per_s,
            0.0,
            1e4,
            false,
            rate,
        )?;
        check_f64(
            "decode_errors_burst",
            self.decode_errors_burst,
            0.0,
            1e6,
            false,
            burst,
        )?;
        check_f64(
            "cycle_overruns_max_per_s",
            self.cycle_overruns_max_per_s,
            0.0,
            1e4,
            false,
            rate,
        )?;
        check_f64(
            "cycle_overruns_burst",
            self.cycle_overruns_burst,
            0.0,
            1e6,
            false,
            burst,
        )?;
        Ok(())
    }
}

/// (timeout, error) faults of the inclinometers in joint order.
const INCLINOMETER_FAULTS: [(Fault, Fault); 3] = [
    (Fault::BoomInclinometerTimeout, Fault::BoomInclinometerError),
    (Fault::ArmInclinometerTimeout, Fault::ArmInclinometerError),
    (
        Fault::PilerInclinometerTimeout,
        Fault::PilerInclinometerError,
    ),
];

/// (timeout, error, frozen) faults of the stroke sensors in joint order.
const STROKE_FAULTS: [(Fault, Fault, Fault); 3] = [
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
const PLAUSIBILITY_FAULTS: [Fault; 3] = [
    Fault::BoomPlausibility,
    Fault::ArmPlausibility,
    Fault::PilerPlausibility,
];

/// Timeout in µs: more than `periods` periods of `period_ms` without a frame.
fn timeout_us(period_ms: u32, periods: u32) -> u64 {
    u64::from(period_ms) * u64::from(periods) * 1000
}

/// Raise after N consecutive bad cycles, clear after N consecutive good ones.
#[derive(Debug, Clone, Copy, Default)]
struct Debounce {
    active: bool,
    run: u32,
}

impl Debounce {
    fn update(&mut self, bad: bool, n: u32) -> bool {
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
struct LeakyBucket {
    level: f64,
    last_total: u64,
}

impl LeakyBucket {
    fn update(&mut self, total: u64, dt_s: f64, rate_per_s: f64, burst: f64) -> bool {
        // A counter that went backwards (daemon restarted it) adds nothing.
        let new = total.saturating_sub(self.last_total);
        self.last_total = total;
        // u64 → f64 rounds above 2^53 events; irrelevant for a rate check.
        self.level = (self.level - rate_per_s * dt_s).max(0.0) + new as f64;
        self.level > burst
    }
}

/// Rolling-counter freeze detection of one stroke sensor.
#[derive(Debug, Clone, Copy, Default)]
struct FreezeTracker {
    last_rx_us: Option<u64>,
    stale_frames: u32,
}

impl FreezeTracker {
    fn update(&mut self, input: &StrokeInput, limit: u32) -> bool {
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
fn lever_unit(position: f64, dead_zone: f64) -> f64 {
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

/// The safety supervisor. Create with [`Supervisor::new`], call [`Supervisor::step`] once per
/// cycle.
#[derive(Debug, Clone)]
pub struct Supervisor {
    config: SupervisorConfig,
    mode: Mode,
    target: EngageMode,
    armed: bool,
    start_us: Option<u64>,
    last_now_us: Option<u64>,
    active: FaultSet,
    latched: FaultSet,
    align_start_us: u64,
    feed_withheld_since_us: Option<u64>,
    freeze: PerJoint<FreezeTracker>,
    plausibility: PerJoint<Debounce>,
    bus_down_events: u64,
    bus_errors: LeakyBucket,
    decode_errors: LeakyBucket,
    overruns: LeakyBucket,
}

impl Supervisor {
    /// A supervisor in [`Mode::Standby`], not armed (enable must be seen released first).
    pub fn new(config: SupervisorConfig) -> Result<Self, SupervisorConfigError> {
        config.validate()?;
        Ok(Self {
            target: config.default_mode,
            config,
            mode: Mode::Standby,
            armed: false,
            start_us: None,
            last_now_us: None,
            active: FaultSet::EMPTY,
            latched: FaultSet::EMPTY,
            align_start_us: 0,
            feed_withheld_since_us: None,
            freeze: PerJoint::default(),
            plausibility: PerJoint::default(),
            bus_down_events: 0,
            bus_errors: LeakyBucket::default(),
            decode_errors: LeakyBucket::default(),
            overruns: LeakyBucket::default(),
        })
    }

    /// The current mode (the last output's).
    #[must_use]
    pub const fn mode(&self) -> Mode {
        self.mode
    }

    /// The configuration in use.
    #[must_use]
    pub const fn config(&self) -> &SupervisorConfig {
        &self.config
    }

    /// Conditions present in this cycle's input (everything but the engagement check).
    fn detect(&mut self, input: &SupervisorInput) -> FaultSet {
        let c = &self.config;
        let now = input.now_us;
        let dt_s = self
            .last_now_us
            .map_or(0.0, |t| now.saturating_sub(t) as f64 * 1e-6);
        let mut f = FaultSet::EMPTY;
        let mut invalid = false;

        // Sensors. Before its first frame a sensor counts as last heard at the supervisor's
        // start, so it has one timeout to appear.
        let start_us = self.start_us;
        let age_us = move |rx: Option<u64>| now.saturating_sub(rx.or(start_us).unwrap_or(now));
        let incl_to = timeout_us(c.inclinometer_period_ms, c.sensor_timeout_periods);
        for (s, (timeout, error)) in input
            .inclinometers
            .as_array()
            .into_iter()
            .zip(INCLINOMETER_FAULTS)
        {
            f.set_if(timeout, age_us(s.last_rx_us) > incl_to);
            if s.last_rx_us.is_some() {
                f.set_if(error, !s.status_ok);
                invalid |= !s.value.is_finite();
            }
        }
        let stroke_to = timeout_us(c.stroke_period_ms, c.sensor_timeout_periods);
        for ((s, tracker), (timeout, error, frozen)) in input
            .strokes
            .as_array()
            .into_iter()
            .zip(self.freeze.each_mut())
            .zip(STROKE_FAULTS)
        {
            f.set_if(timeout, age_us(s.sensor.last_rx_us) > stroke_to);
            f.set_if(frozen, tracker.update(s, c.stroke_freeze_cycles));
            if s.sensor.last_rx_us.is_some() {
                f.set_if(error, !s.sensor.status_ok);
                invalid |= !s.sensor.value.is_finite();
            }
        }

        // Joystick.
        let js = &input.joystick;
        let js_to = timeout_us(c.joystick_period_ms, c.joystick_timeout_periods);
        f.set_if(Fault::JoystickTimeout, age_us(js.last_rx_us) > js_to);
        if js.last_rx_us.is_some() {
            f.set_if(
                Fault::JoystickInvalid,
                matches!(js.enable, ButtonState::Error | ButtonState::NotAvailable),
            );
            invalid |= !js.feed.position.is_finite() || !js.boom.position.is_finite();
        }

        // Valve driver.
        let vd = &input.valve_driver;
        let vd_to = timeout_us(c.valve_status_period_ms, c.sensor_timeout_periods);
        f.set_if(Fault::ValveDriverTimeout, age_us(vd.last_rx_us) > vd_to);
        if vd.last_rx_us.is_some() {
            f.set_if(Fault::ValveDriverFault, vd.faulted);
        }

        // Plausibility, debounced both ways; NaN is invalid at once.
        let tol = c.plausibility_tolerance_rad;
        let n = c.plausibility_persistence_cycles;
        for ((d, deb), fault) in input
            .plausibility_rad
            .as_array()
            .into_iter()
            .zip(self.plausibility.each_mut())
            .zip(PLAUSIBILITY_FAULTS)
        {
            invalid |= !d.is_finite();
            // A NaN counts as beyond tolerance so the debounce never reads it as good.
            let bad = d.is_nan() || d.abs() > tol;
            f.set_if(fault, deb.update(bad, n));
        }

        // Controller report: NaN is always invalid; the flags count only when the previous
        // cycle let the controller drive, the tracking bounds only once aligned.
        let r = &input.controller;
        let (loop_errs, loop_max) = match r.loop_errors {
            LoopErrors::AngularRad(e) => (e, c.joint_error_max_rad),
            LoopErrors::ActuatorM(e) => (e, c.cylinder_error_max_m),
        };
        let loops = loop_errs.as_array();
        invalid |= !r.orientation_error_rad.is_finite() || loops.iter().any(|e| !e.is_finite());
        if self.mode.valves_enabled() {
            f.set_if(Fault::TargetUnreachable, r.unreachable);
            f.set_if(Fault::BranchPointAhead, r.branch_ahead);
            f.set_if(Fault::NearEndStop, r.near_end_stop);
        }
        if matches!(self.mode, Mode::Feed | Mode::SemiAuto) {
            f.set_if(
                Fault::TrackingError,
                loops.iter().any(|e| e.abs() > loop_max),
            );
            f.set_if(
                Fault::OrientationError,
                r.orientation_error_rad.abs() > c.orientation_error_max_rad,
            );
        }
        // A feed asked for and withheld in Feed (not aligned, settling, blocked by reach):
        // the controller's reason is in the log and on the bus; beyond its time a fault.
        if self.mode == Mode::Feed && r.feed_withheld {
            let since = *self.feed_withheld_since_us.get_or_insert(now);
            let withheld_s = now.saturating_sub(since) as f64 * 1e-6;
            f.set_if(Fault::FeedWithheld, withheld_s > c.feed_withheld_timeout_s);
        } else {
            self.feed_withheld_since_us = None;
        }
        if self.mode == Mode::Align {
            let align_us = now.saturating_sub(self.align_start_us) as f64 * 1e-6;
            f.set_if(Fault::AlignTimeout, align_us > c.align_timeout_s);
        }

        // Bus and cycle health.
        let b = &input.bus;
        let went_down = b.down_events_total > self.bus_down_events;
        self.bus_down_events = b.down_events_total;
        f.set_if(Fault::BusDown, !b.up || went_down);
        let bus_err = self.bus_errors.update(
            b.error_frames_total,
            dt_s,
            c.bus_errors_max_per_s,
            c.bus_errors_burst,
        );
        f.set_if(Fault::BusErrorRate, bus_err);
        let dec_err = self.decode_errors.update(
            b.decode_errors_total,
            dt_s,
            c.decode_errors_max_per_s,
            c.decode_errors_burst,
        );
        f.set_if(Fault::DecodeErrorRate, dec_err);
        let overrun = self.overruns.update(
            input.cycle_overruns_total,
            dt_s,
            c.cycle_overruns_max_per_s,
            c.cycle_overruns_burst,
        );
        f.set_if(Fault::CycleOverrun, overrun);

        f.set_if(Fault::InvalidMeasurement, invalid);
        f
    }

    /// Runs one supervision cycle. Call once per control cycle, before the control law.
    pub fn step(&mut self, input: &SupervisorInput) -> SupervisorOutput {
        if self.start_us.is_none() {
            self.start_us = Some(input.now_us);
        }
        let mut present = self.detect(input);
        self.last_now_us = Some(input.now_us);

        let c = &self.config;
        let js = &input.joystick;
        let js_fresh = !present.contains(Fault::JoystickTimeout) && js.last_rx_us.is_some();
        let pressed = js_fresh && js.enable == ButtonState::Pressed;
        let released = js_fresh && js.enable == ButtonState::Released;
        let dz = c.lever_dead_zone;
        let is_neutral = |l: &LeverInput| l.neutral && l.position.abs() <= dz;
        let feed_neutral = is_neutral(&js.feed);
        let boom_neutral = is_neutral(&js.boom);
        let request = input.mode_request.unwrap_or(c.default_mode);

        // Engagement check: a press with a lever out of neutral is a (latching) fault.
        let idle = matches!(self.mode, Mode::Standby | Mode::Hold);
        let press_edge = pressed && self.armed;
        if idle && press_edge && !(feed_neutral && boom_neutral) {
            present.insert(Fault::NotNeutralAtEngagement);
            self.armed = false;
        }

        // Latching faults stay until their condition is gone and enable is released.
        self.latched = self
            .latched
            .union(present.intersection(FaultSet::latching()));
        if released {
            self.latched = self.latched.intersection(present);
        }
        let prev_active = self.active;
        self.active = present.union(self.latched);
        let raised = self.active.difference(prev_active);
        let cleared = prev_active.difference(self.active);

        if released {
            self.armed = true;
        }

        // The lever the running mode does not use.
        let foreign_lever_neutral = match self.target {
            EngageMode::Assisted => boom_neutral,
            EngageMode::SemiAuto => feed_neutral,
        };

        let from = self.mode;
        let next: Option<(Mode, Cause)> = if let Some(worst) = self.active.most_severe() {
            let cause = Cause::FaultDetected(raised.most_severe().unwrap_or(worst));
            (from != Mode::Fault).then_some((Mode::Fault, cause))
        } else {
            match from {
                Mode::Fault => released.then_some((Mode::Standby, Cause::FaultsCleared)),
                // A different mode is a fresh start, not a resumption of the held pile line.
                Mode::Hold if request != self.target => {
                    Some((Mode::Standby, Cause::ModeRequestChanged))
                }
                // Levers are neutral here: otherwise a fault was raised above.
                Mode::Standby | Mode::Hold => {
                    (self.armed && pressed).then_some((Mode::Align, Cause::Engaged))
                }
                Mode::Align | Mode::Feed | Mode::SemiAuto => {
                    if !pressed {
                        Some((Mode::Hold, Cause::EnableReleased))
                    } else if request != self.target {
                        Some((Mode::Hold, Cause::ModeRequestChanged))
                    } else if !foreign_lever_neutral {
                        Some((Mode::Hold, Cause::ManualOverride))
                    } else if from == Mode::Align && input.controller.aligned {
                        let to = match self.target {
                            EngageMode::Assisted => Mode::Feed,
                            EngageMode::SemiAuto => Mode::SemiAuto,
                        };
                        Some((to, Cause::Aligned))
                    } else {
                        None
                    }
                }
            }
        };

        let mut mode_change = None;
        if let Some((to, cause)) = next {
            if to == Mode::Align {
                self.armed = false;
                self.align_start_us = input.now_us;
                self.target = request;
            }
            self.mode = to;
            mode_change = Some(ModeChange { from, to, cause });
        }
        if matches!(self.mode, Mode::Standby | Mode::Fault) {
            // Idle: the next engagement takes whatever is requested then.
            self.target = request;
        }

        let c = &self.config;
        let feed_rate_m_per_s = if self.mode == Mode::Feed {
            let u = lever_unit(js.feed.position, c.lever_dead_zone);
            let v = if u >= 0.0 {
                u * c.feed_rate_max_m_per_s
            } else {
                -u * c.feed_rate_min_m_per_s
            };
            v.clamp(c.feed_rate_min_m_per_s, c.feed_rate_max_m_per_s)
        } else {
            0.0
        };
        let boom_command = if self.mode == Mode::SemiAuto {
            lever_unit(js.boom.position, c.lever_dead_zone)
        } else {
            0.0
        };

        SupervisorOutput {
            mode: self.mode,
            target: self.target,
            valves_enabled: self.mode.valves_enabled(),
            feed_rate_m_per_s,
            boom_command,
            armed: self.armed,
            faults: self.active,
            dm1: self.active.most_severe(),
            mode_change,
            faults_raised: raised,
            faults_cleared: cleared,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn default_config_is_valid_and_every_bound_is_checked() {
        SupervisorConfig::default().validate().unwrap();
        type Breaker = fn(&mut SupervisorConfig);
        let bad: [(&str, Breaker); 9] = [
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
            assert_eq!(e.key, key);
            assert!(e.to_string().starts_with(&format!("supervisor.{key} = ")));
        }
    }
}
