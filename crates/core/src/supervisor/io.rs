//! The supervisor's inputs and outputs for one cycle: plain values, no behaviour beyond
//! small accessors.

use serde::{Deserialize, Serialize};

use crate::fault::{Fault, FaultSet};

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
    /// Paused after a release of enable or an operator override: zero current, pile line kept
    /// for `resume_window_s` (an enable press within it resumes the stroke on that line).
    Hold,
    /// A fault was detected: zero current, latched until enable is released and faults clear.
    Fault,
}

impl Mode {
    /// Every mode, once (for parsers of mode names and for tests of mappings).
    pub const ALL: [Self; 6] = [
        Self::Standby,
        Self::Align,
        Self::Feed,
        Self::SemiAuto,
        Self::Hold,
        Self::Fault,
    ];

    /// Whether the control law drives the valves in this mode.
    #[must_use]
    pub const fn valves_enabled(self) -> bool {
        matches!(self, Self::Align | Self::Feed | Self::SemiAuto)
    }

    /// The mode the control law runs in for this supervisor mode: the one mapping between
    /// the supervisor's and the controller's modes (Fault runs the law's Hold, at zero
    /// current). The daemon's DBC `DaemonMode` is the supervisor's mode one to one.
    /// Hold keeps the pile line (the law's Hold); Standby and Fault drop it (the law's
    /// Standby), so after a fault the next engagement captures a new line.
    #[must_use]
    pub const fn control_mode(self) -> crate::controller::Mode {
        use crate::controller::Mode as Law;
        match self {
            Self::Hold => Law::Hold,
            Self::Standby | Self::Fault => Law::Standby,
            Self::Align => Law::Align,
            Self::Feed => Law::Feed,
            Self::SemiAuto => Law::SemiAuto,
        }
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
    /// The joystick has no boom lever (it reports the axis "not available"): fine in the
    /// assisted mode (the lever counts as neutral), `joystick_invalid` in semi-auto.
    pub boom_not_available: bool,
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

/// A sensor frame with a rolling counter (a cylinder stroke sensor, a cylinder's chamber
/// pressures): a [`SensorInput`] plus its rolling-counter check.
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
    /// The controller computed a non-finite value (replaced by zero in its output): counts
    /// as `invalid_measurement` when the previous cycle let the controller drive.
    pub non_finite: bool,
    /// The controller withholds a feed the operator asks for (a stall, not a completed
    /// stroke); beyond `feed_withheld_timeout_s` in Feed it is the `feed_withheld` fault.
    pub feed_withheld: bool,
    /// Feed time the controller took back this cycle, s (a paused stroke's setpoint pulled
    /// back to the pile): added to the withheld time, since that feed did not happen.
    pub feed_taken_back_s: f64,
    /// The controller refused the engagement (first setpoint too far from the posture):
    /// `engagement_setpoint_jump` when the previous cycle let the controller drive. The
    /// daemon raises it in the cycle itself with [`super::Supervisor::raise_now`].
    pub engagement_refused: bool,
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
    /// The CAN controller's error frames last reported bus-off.
    pub bus_off: bool,
    /// The CAN controller's error frames last reported error-passive.
    pub error_passive: bool,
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
    /// The pressure input module's frame (the boom's and arm's chamber pressures; value:
    /// the sum of their load pressures, Pa, NaN if either is) where the pressure feedback
    /// uses it; `None` where it does not (nothing is judged then).
    pub pressures: Option<StrokeInput>,
    /// Valve driver status.
    pub valve_driver: ValveDriverInput,
    /// Angle from the inclinometers − angle from the stroke per joint, rad, signed (computed
    /// by the daemon; the sign lets one inclinometer's error be told from two joints').
    pub plausibility_rad: PerJoint<f64>,
    /// The inclinometer-against-stroke check is off this cycle: sensor zeroing and the
    /// linkage sweep correct what it compares, so a disagreement is why they run. Its faults
    /// are not raised and their debounce starts again; a NaN is still an invalid measurement.
    pub plausibility_masked: bool,
    /// The controller's report of the previous cycle.
    pub controller: ControllerReport,
    /// Bus health.
    pub bus: BusInput,
    /// Control-cycle deadline overruns since start.
    pub cycle_overruns_total: u64,
    /// A measurement is finite but outside its physical range (see
    /// [`super::detect::measurement_in_range`]): `invalid_measurement` in this cycle.
    pub measurement_out_of_range: bool,
    /// The previous cycle's valve command could not be encoded.
    pub valve_command_not_encoded: bool,
}

/// Why the mode changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Cause {
    /// Enable pressed with levers neutral and no fault.
    Engaged,
    /// Enable pressed again in Hold within `resume_window_s`: the stroke resumes on the kept
    /// pile line after a re-alignment.
    Resumed,
    /// Hold lasted longer than `resume_window_s`: the kept pile line is dropped.
    LineExpired,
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
            Self::Resumed => "resuming stroke on the kept line",
            Self::LineExpired => "line expired",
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
    /// The leaky buckets of the rate faults, for diagnostics (DaemonDiag, the log).
    pub rate_buckets: RateBuckets,
}

/// The state of one rate fault's leaky bucket after this cycle's update.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BucketState {
    /// Level, events (drains at the configured rate).
    pub level: f64,
    /// The level exceeds the burst: the bucket holds its fault.
    pub holding: bool,
    /// Seconds until the level drains to the burst and the bucket lets its fault go, if no
    /// new event arrives (0 when not holding; infinite with a zero drain rate).
    pub clear_in_s: f64,
    /// The bucket holds its fault although its events have stopped (none for
    /// [`super::detect::cause_quiet_s`]): the recovery outlasts the cause.
    pub held_past_cause: bool,
}

/// The three rate faults' buckets.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RateBuckets {
    /// `decode_error_rate`.
    pub decode_errors: BucketState,
    /// `bus_error_rate`.
    pub bus_errors: BucketState,
    /// `cycle_overrun`.
    pub overruns: BucketState,
}

impl RateBuckets {
    /// Seconds until the last holding bucket lets its fault go (0 when none holds).
    #[must_use]
    pub fn clear_in_s(&self) -> f64 {
        [self.decode_errors, self.bus_errors, self.overruns]
            .iter()
            .map(|b| b.clear_in_s)
            .fold(0.0, f64::max)
    }
}
