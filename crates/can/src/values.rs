//! Plain values carried by the messages, with units in their names.
//!
//! The enums mirror the DBC value tables; their raw values are written here once and a test
//! (`enums_match_dbc_value_tables`) checks each against the table in the generated spec.

use serde::{Deserialize, Serialize};

/// Declares a fieldless enum mirroring a DBC value table, with raw conversions.
macro_rules! raw_enum {
    ($(#[$m:meta])* $name:ident { $($(#[$vm:meta])* $variant:ident = $raw:literal),+ $(,)? }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
        pub enum $name {
            $($(#[$vm])* $variant),+
        }
        impl $name {
            /// Every variant.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];
            /// The raw value on the bus.
            pub const fn raw(self) -> u8 {
                match self { $($name::$variant => $raw),+ }
            }
            /// The variant for `raw`, `None` if the DBC value table has no entry.
            pub const fn from_raw(raw: u8) -> Option<$name> {
                match raw { $($raw => Some($name::$variant),)+ _ => None }
            }
            /// The entry's name in the DBC value table.
            pub const fn name(self) -> &'static str {
                match self { $($name::$variant => stringify!($variant)),+ }
            }
        }
    };
}

/// The three links carrying an inclinometer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Link {
    /// Boom (pitch = boom axis angle).
    Boom,
    /// Arm (pitch = arm axis angle).
    Arm,
    /// Piler head (pitch = pile normal angle).
    Piler,
}

/// The three hydraulic cylinders with a stroke sensor and a valve channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Cylinder {
    /// Boom cylinder.
    Boom,
    /// Arm cylinder.
    Arm,
    /// Piler tilt cylinder.
    Tilt,
}

impl Link {
    /// All links in bus order.
    pub const ALL: [Link; 3] = [Link::Boom, Link::Arm, Link::Piler];
}

impl Cylinder {
    /// All cylinders in valve-channel order (index of `ValveCommand::current_ma`).
    pub const ALL: [Cylinder; 3] = [Cylinder::Boom, Cylinder::Arm, Cylinder::Tilt];

    /// Index into per-channel arrays (`current_ma`, `enabled`, `measured_ma`).
    pub const fn index(self) -> usize {
        match self {
            Cylinder::Boom => 0,
            Cylinder::Arm => 1,
            Cylinder::Tilt => 2,
        }
    }
}

raw_enum! {
    /// SSI2 figure of merit of one angle.
    FigureOfMerit {
        /// Sensor fully functional.
        FullyFunctional = 0,
        /// Degraded (e.g. vibration beyond spec).
        Degraded = 1,
        /// Sensor error: do not use the angle.
        Error = 2,
        /// Not available.
        NotAvailable = 3,
    }
}

raw_enum! {
    /// Stroke sensor status.
    StrokeStatus {
        /// Measuring.
        Ok = 0,
        /// Position magnet not found.
        NoMagnet = 1,
        /// Magnet outside the measuring range.
        OutOfRange = 2,
        /// Supply voltage fault.
        SupplyFault = 3,
        /// Internal error.
        InternalError = 4,
        /// Status not available.
        NotAvailable = 15,
    }
}

raw_enum! {
    /// Pressure input module status (the worst of its four transmitters).
    PressureStatus {
        /// Measuring.
        Ok = 0,
        /// A transmitter's loop is open (below 4 mA).
        OpenCircuit = 1,
        /// A transmitter reads beyond its range (above 20 mA).
        OutOfRange = 2,
        /// Transmitter supply fault.
        SupplyFault = 3,
        /// Internal error of the module.
        InternalError = 4,
        /// Status not available.
        NotAvailable = 15,
    }
}

raw_enum! {
    /// A BJM1 two-bit button state.
    Button {
        /// Not pressed.
        Released = 0,
        /// Pressed.
        Pressed = 1,
        /// The joystick reports an error for the button.
        Error = 2,
        /// Not available.
        NotAvailable = 3,
    }
}

raw_enum! {
    /// Valve driver state.
    DriverState {
        /// Outputs off, waiting for valid commands.
        Standby = 0,
        /// Driving the commanded currents.
        Active = 1,
        /// Command timeout: all outputs zeroed.
        Timeout = 2,
        /// Fault: all outputs zeroed.
        Fault = 3,
        /// Not available.
        NotAvailable = 15,
    }
}

raw_enum! {
    /// Why the valve driver is not (fully) obeying.
    ReasonCode {
        /// No reason: obeying.
        None = 0,
        /// No valid command within the timeout.
        CommandTimeout = 1,
        /// Command frames with a bad checksum.
        ChecksumFault = 2,
        /// Command frames whose counter did not advance.
        CounterFault = 3,
        /// A coil is open-circuit.
        CoilOpen = 4,
        /// A coil is short-circuited.
        CoilShort = 5,
        /// Driver stopped (e.g. by fault injection or an e-stop input).
        DriverStopped = 6,
    }
}

raw_enum! {
    /// Operating mode reported by the daemon.
    DaemonMode {
        /// Assistance off, valves disabled.
        Standby = 0,
        /// Aligning the piler with the pile line.
        Align = 1,
        /// Feeding along the line at the operator's rate.
        Feed = 2,
        /// Holding position (enable held, stick neutral).
        Hold = 3,
        /// Fault: valves disabled until cleared.
        Fault = 4,
        /// Semi-automatic: operator moves the boom, the daemon coordinates the rest.
        SemiAuto = 5,
        /// Commissioning (`sheetpilerd calibrate valves`): one valve stepped at a time while
        /// enable is held; the control law is off.
        Commissioning = 6,
    }
}

raw_enum! {
    /// Reachability of the line ahead, reported by the daemon.
    ReachStatus {
        /// Reachable.
        Ok = 0,
        /// The setpoint is outside the workspace.
        Unreachable = 1,
        /// An inverse-kinematics branch point is ahead.
        BranchPointAhead = 2,
        /// A cylinder is near its end stop.
        NearEndStop = 3,
        /// Measurements are invalid: nothing computed.
        InvalidMeasurement = 4,
        /// Not available.
        NotAvailable = 15,
    }
}

raw_enum! {
    /// J1939 DM1 lamp status (two bits).
    LampStatus {
        /// Lamp off.
        Off = 0,
        /// Lamp on.
        On = 1,
        /// Reserved code.
        Reserved = 2,
        /// Not available.
        NotAvailable = 3,
    }
}

raw_enum! {
    /// Kind of simulator fault to inject.
    FaultKind {
        /// Clear every injected fault.
        ClearAll = 0,
        /// Stop sending the target's frames.
        Drop = 1,
        /// Keep sending with a frozen counter, the value still moving.
        FreezeCounterRunning = 2,
        /// Keep sending the same frame (counter and value frozen).
        FreezeCounterStopped = 3,
        /// Add a bias (`value` in deg or mm).
        Bias = 4,
        /// Add Gaussian noise (`value` = sigma in deg or mm).
        Noise = 5,
        /// Corrupt the checksum of the target's frames.
        CorruptChecksum = 6,
        /// Stop the valve driver.
        StopValveDriver = 7,
        /// Multiply the soil stiffness by `value`.
        SoilStiffnessStep = 8,
        /// Clear the faults of the target only.
        Clear = 9,
    }
}

raw_enum! {
    /// What a simulator fault applies to.
    FaultTarget {
        /// Boom inclinometer.
        BoomIncl = 0,
        /// Arm inclinometer.
        ArmIncl = 1,
        /// Piler inclinometer.
        PilerIncl = 2,
        /// Boom stroke sensor.
        BoomStroke = 3,
        /// Arm stroke sensor.
        ArmStroke = 4,
        /// Tilt stroke sensor.
        TiltStroke = 5,
        /// Joystick.
        Joystick = 6,
        /// Valve driver.
        ValveDriver = 7,
        /// Soil model.
        Soil = 8,
        /// Every target.
        All = 255,
    }
}

/// One SSI2 frame: absolute angles of a link.
///
/// An angle or the latency the sensor reports as J1939 "not available" or "error" is `None`
/// rather than a rejected frame: single-axis sensors send roll 0xFFFFFF and many never fill the
/// latency, and a frame must be judged only by the signals its receiver uses
/// ([`Self::angle`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inclination {
    /// Pitch angle in degrees (−250 ..= 252); `None`: not available or error.
    pub pitch_deg: Option<f64>,
    /// Roll angle in degrees (−250 ..= 252); `None`: not available or error.
    pub roll_deg: Option<f64>,
    /// Compensation raw code (0 off, 1 on, 2 error, 3 not available); the same code is
    /// sent for roll and decoded from pitch.
    pub pitch_compensation: u8,
    /// Quality of the pitch angle.
    pub pitch_fom: FigureOfMerit,
    /// Quality of the roll angle.
    pub roll_fom: FigureOfMerit,
    /// Age of the measurement when sent, ms (0 ..= 125, 0.5 ms steps); `None`: not
    /// available or error.
    pub latency_ms: Option<f64>,
}

/// Which SSI2 angle of an inclinometer carries the quantity wanted (how it is mounted).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InclinationAxis {
    /// The pitch angle (bytes 0-2) and its figure of merit.
    Pitch,
    /// The roll angle (bytes 3-5) and its figure of merit.
    Roll,
}

impl Inclination {
    /// The angle of `axis`, in degrees, when the sensor reports it and judges it fully
    /// functional; `None` when it is not available, in error, or its figure of merit says
    /// degraded, error or not available (do not use it).
    #[must_use]
    pub fn angle(&self, axis: InclinationAxis) -> Option<f64> {
        let (value, fom) = match axis {
            InclinationAxis::Pitch => (self.pitch_deg, self.pitch_fom),
            InclinationAxis::Roll => (self.roll_deg, self.roll_fom),
        };
        value.filter(|_| fom == FigureOfMerit::FullyFunctional)
    }
}

/// One stroke sensor frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stroke {
    /// Position from fully retracted, mm (0 ..= 2000, 0.01 mm steps).
    pub position_mm: f64,
    /// Extension speed, mm/s (±3000, 0.1 mm/s steps).
    pub speed_mm_per_s: f64,
    /// Sensor status.
    pub status: StrokeStatus,
    /// Vendor error code (0 = none).
    pub error_code: u8,
    /// 4-bit rolling counter.
    pub counter: u8,
}

/// The boom and arm cylinders' chamber pressures from the pressure input module.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CylinderPressures {
    /// Boom cylinder cap (piston) side, bar (0 ..= 655.32, 0.04 bar steps).
    pub boom_cap_bar: f64,
    /// Boom cylinder rod side, bar.
    pub boom_rod_bar: f64,
    /// Arm cylinder cap side, bar.
    pub arm_cap_bar: f64,
    /// Arm cylinder rod side, bar.
    pub arm_rod_bar: f64,
    /// Module status (any of the four transmitters).
    pub status: PressureStatus,
    /// 4-bit rolling counter.
    pub counter: u8,
}

/// The operator joystick (BJM1) as the daemon uses it.
///
/// On the bus each axis is a magnitude (0..100 %) plus neutral / negative / positive status
/// bits. Decoding rejects ([`DecodeError::Inconsistent`](crate::DecodeError)) both
/// directions set, the neutral switch set with more than [`JOYSTICK_NEUTRAL_TOLERANCE`]
/// deflection, and a deflection beyond that tolerance without a direction; inside the
/// tolerance without a direction the axis reads 0. A status of 2 (error) or 3 (not available)
/// on an axis is an error, on the enable button it is the [`Button`] value. Buttons 2–4 and
/// the detent bits are sent as 3 and ignored on receipt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JoystickState {
    /// Y axis, −1 ..= 1: forward (positive status bit) is +, drives the pile in.
    pub feed_axis: f64,
    /// X axis, −1 ..= 1: right (positive status bit) is +; manual boom in semi-automatic.
    pub boom_axis: f64,
    /// Y axis neutral switch.
    pub feed_neutral: bool,
    /// X axis neutral switch.
    pub boom_neutral: bool,
    /// Button 1: hold-to-run enable.
    pub enable: Button,
    /// The X (boom) axis is not there: all its status bits and its position say "not
    /// available" (a one-axis joystick). Then `boom_axis` is 0 and `boom_neutral` true; the
    /// daemon needs the axis only in semi-automatic mode, where its absence is a fault.
    pub boom_not_available: bool,
}

/// Largest deflection (fraction of full scale) accepted together with a set neutral switch;
/// beyond it the frame is inconsistent and rejected.
pub const JOYSTICK_NEUTRAL_TOLERANCE: f64 = 0.02;

/// The daemon's valve current command (one frame, all three channels).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValveCommand {
    /// Coil current per channel [boom, arm, tilt], mA (±1500, positive extends); rounded to
    /// the nearest mA on the bus.
    pub current_ma: [f64; 3],
    /// Channel enable per channel [boom, arm, tilt].
    pub enabled: [bool; 3],
    /// 4-bit rolling counter (the checksum is computed by the encoder).
    pub counter: u8,
}

/// One hydraulic section's command in the `axiomatic-propb` profile (AxValveCmd*): the two
/// coils' unsigned setpoints; the status byte enables both outputs or turns them off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PropBCommand {
    /// AXIO_STATUS_BYTE 0x01: the outputs follow the setpoints; `false` (0x00): both off.
    pub enabled: bool,
    /// Extend coil setpoint, mA (0..=1500); rounded to the nearest mA on the bus.
    pub extend_ma: f64,
    /// Retract coil setpoint, mA (0..=1500). The encoder refuses both non-zero.
    pub retract_ma: f64,
}

impl PropBCommand {
    /// The frame of a signed section current (positive extends), as the daemon commands it;
    /// a disabled section sends zero on both coils with the outputs off.
    pub fn from_signed(current_ma: f64, enabled: bool) -> Self {
        if !enabled {
            return Self {
                enabled: false,
                extend_ma: 0.0,
                retract_ma: 0.0,
            };
        }
        Self {
            enabled: true,
            extend_ma: crate::CoilSide::Extend.current_ma(current_ma),
            retract_ma: crate::CoilSide::Retract.current_ma(current_ma),
        }
    }

    /// The signed section current this frame makes flow: zero when disabled; extend minus
    /// retract otherwise (the daemon never sends both).
    pub fn signed_ma(&self) -> f64 {
        if self.enabled {
            self.extend_ma - self.retract_ma
        } else {
            0.0
        }
    }
}

/// One output's feedback in the `axiomatic-propb` profile (AxValveFb*): its setpoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PropBFeedback {
    /// AXIO_STATUS_BYTE: the product always reports 0x01 for an output; 0x00 is read as a
    /// driver that has turned it off.
    pub enabled: bool,
    /// The output's setpoint, mA.
    pub setpoint_ma: f64,
}

/// The valve driver's status frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValveStatus {
    /// Measured coil current per channel [boom, arm, tilt], mA.
    pub measured_ma: [f64; 3],
    /// Driver state.
    pub state: DriverState,
    /// Why the driver is not obeying (or `None`).
    pub reason: ReasonCode,
    /// 4-bit rolling counter.
    pub counter: u8,
}

/// The daemon's status frame (diagnostics).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DaemonStatus {
    /// Operating mode.
    pub mode: DaemonMode,
    /// 4-bit rolling counter.
    pub counter: u8,
    /// Code of the active fault, 0 = none.
    pub active_fault: u8,
    /// Feed coordinate d along the pile line, mm (±800 000, 0.1 mm).
    pub feed_coordinate_mm: f64,
    /// Feed rate in use, mm/s (±327.67, 0.01 mm/s).
    pub feed_rate_mm_per_s: f64,
    /// Reachability of the line ahead.
    pub reach_status: ReachStatus,
    /// The operator holds the enable button.
    pub enable_held: bool,
    /// The joystick is in neutral.
    pub joystick_neutral: bool,
    /// The piler is aligned with the line.
    pub aligned: bool,
    /// The valve channels are enabled.
    pub valves_enabled: bool,
}

raw_enum! {
    /// The CAN controller's fault-confinement state as DaemonDiag reports it.
    CanControllerState {
        /// Error-active: normal operation.
        ErrorActive = 0,
        /// An error counter reached the warning level (96).
        Warning = 1,
        /// An error counter reached error-passive (128).
        ErrorPassive = 2,
        /// Bus-off: the controller has left the bus.
        BusOff = 3,
    }
}

raw_enum! {
    /// Why Feed does not apply the operator's feed command (the controller's
    /// `FeedWithheld`, 0 = not withheld).
    FeedWithheldReason {
        /// The feed is not withheld.
        None = 0,
        /// θ has not (or no longer) counted as aligned.
        NotAligned = 1,
        /// Aligned, but a stopped stroke restarts only within the alignment tolerance.
        Settling = 2,
        /// The next step would enter a blocking reachability finding.
        Reach = 3,
        /// The feed rate command is not finite.
        InvalidCommand = 4,
        /// The stroke has reached its configured length.
        StrokeComplete = 5,
        /// The pile stopped following the feed (a boulder, a layer too hard to push
        /// through); withheld until the lever is released.
        Refusal = 6,
    }
}

/// The daemon's bus diagnostics (DaemonDiag).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DaemonDiag {
    /// CAN controller state.
    pub can_state: CanControllerState,
    /// The CAN interface is up.
    pub link_up: bool,
    /// The controller's TX and RX error counters, when the kernel has reported them.
    pub error_counters: Option<(u8, u8)>,
    /// `decode_error_rate` held by its bucket after decode errors stopped.
    pub decode_rate_held_past_cause: bool,
    /// `bus_error_rate` held by its bucket after error frames stopped.
    pub bus_error_rate_held_past_cause: bool,
    /// `cycle_overrun` held by its bucket after overruns stopped.
    pub overrun_rate_held_past_cause: bool,
    /// The daemon reads the interface's state over netlink (false: in-memory bus, or netlink
    /// unavailable, which the log names).
    pub link_watched: bool,
    /// Why the feed is withheld.
    pub feed_withheld: FeedWithheldReason,
    /// 4-bit rolling counter.
    pub counter: u8,
    /// Decode-error bucket level, events (0..127.5, 0.5 steps).
    pub decode_bucket_level: f64,
    /// Seconds until the last held rate fault is let go (0..127.5, 0.5 s steps).
    pub rate_fault_clear_s: f64,
    /// Decode and counter errors since start (saturating).
    pub decode_errors: u8,
    /// Link-down events since start (saturating).
    pub bus_down_events: u8,
}

/// CAN error frames per class since start, each saturating at 255 (DaemonErrorCounts).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DaemonErrorCounts {
    /// Bus-off reports.
    pub bus_off: u8,
    /// Error-passive reports.
    pub error_passive: u8,
    /// Warning-level reports.
    pub warning: u8,
    /// Protocol violations and bus errors.
    pub protocol: u8,
    /// Missing acknowledgements.
    pub ack: u8,
    /// Lost arbitrations.
    pub lost_arbitration: u8,
    /// Controller RX/TX overflows.
    pub overflow: u8,
    /// Controller restarts.
    pub restarted: u8,
}

/// The daemon's tracking errors (diagnostics).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DaemonTracking {
    /// Deviation of the boom end from the line, mm (±327.67, 0.01 mm).
    pub lateral_deviation_mm: f64,
    /// Piler orientation error, deg (±32.767, 0.001°).
    pub orientation_error_deg: f64,
    /// Boom angle loop error, deg (±32.767, 0.001°).
    pub boom_error_deg: f64,
    /// Arm angle loop error, deg (±32.767, 0.001°).
    pub arm_error_deg: f64,
}

/// The daemon's setpoints (diagnostics).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DaemonSetpoints {
    /// Boom angle setpoint θ1 (CCW), deg (±327.67, 0.01°).
    pub boom_angle_deg: f64,
    /// Arm angle setpoint θ2 (clockwise depression), deg (±327.67, 0.01°).
    pub arm_angle_deg: f64,
    /// Line angle θd, deg (±327.67, 0.01°).
    pub line_angle_deg: f64,
    /// Line normal distance s_i, mm (0 ..= 13 000, 0.2 mm).
    pub line_normal_distance_mm: f64,
}

/// The four DM1 lamps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Dm1Lamps {
    /// Protect lamp.
    pub protect: LampStatus,
    /// Amber warning lamp.
    pub amber_warning: LampStatus,
    /// Red stop lamp.
    pub red_stop: LampStatus,
    /// Malfunction indicator lamp.
    pub malfunction: LampStatus,
}

impl Dm1Lamps {
    /// Every lamp off (the DM1 of a healthy node).
    pub const OFF: Dm1Lamps = Dm1Lamps {
        protect: LampStatus::Off,
        amber_warning: LampStatus::Off,
        red_stop: LampStatus::Off,
        malfunction: LampStatus::Off,
    };
}

/// J1939 DM1 with one diagnostic trouble code (the most severe active fault).
///
/// All zero (lamps off, SPN 0, FMI 0, count 0) when no fault is active. The flash fields
/// are sent as 3 ("do not flash") and the SPN conversion method bit as 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dm1 {
    /// Lamp states.
    pub lamps: Dm1Lamps,
    /// Suspect parameter number, 19 bits.
    pub spn: u32,
    /// Failure mode identifier, 0 ..= 31.
    pub fmi: u8,
    /// Occurrence count, 0 ..= 126.
    pub occurrence_count: u8,
}

/// The lock-step simulation clock (bench only).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SimSync {
    /// Index of the control cycle this frame starts.
    pub cycle_index: u32,
    /// Simulated time, ms.
    pub sim_time_ms: u32,
}

/// A simulator fault-injection command (bench only).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimFaultCmd {
    /// What to inject.
    pub kind: FaultKind,
    /// Where.
    pub target: FaultTarget,
    /// Parameter (bias in deg or mm, noise sigma, stiffness factor), 0.001 steps.
    pub value: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::{self, SignalSpec};

    /// The enum's (raw, name) pairs equal the DBC value table, entry for entry.
    fn assert_matches_table(sig: &SignalSpec, all: &[(u8, &'static str)]) {
        let mut ours: Vec<(i64, &str)> = all.iter().map(|&(r, n)| (i64::from(r), n)).collect();
        let mut dbc: Vec<(i64, &str)> = sig.values.to_vec();
        ours.sort_unstable();
        dbc.sort_unstable();
        assert_eq!(ours, dbc, "{}.{}", sig.message, sig.name);
    }

    macro_rules! pairs {
        ($e:ident) => {
            $e::ALL
                .iter()
                .map(|v| (v.raw(), v.name()))
                .collect::<Vec<_>>()
        };
    }

    #[test]
    fn enums_match_dbc_value_tables() {
        for m in [
            spec::boom_incl::MESSAGE,
            spec::arm_incl::MESSAGE,
            spec::piler_incl::MESSAGE,
        ] {
            for name in ["PitchFigureOfMerit", "RollFigureOfMerit"] {
                assert_matches_table(m.signal(name).unwrap(), &pairs!(FigureOfMerit));
            }
        }
        for m in [
            spec::boom_stroke::MESSAGE,
            spec::arm_stroke::MESSAGE,
            spec::tilt_stroke::MESSAGE,
        ] {
            assert_matches_table(m.signal("Status").unwrap(), &pairs!(StrokeStatus));
        }
        assert_matches_table(&spec::cylinder_pressures::STATUS, &pairs!(PressureStatus));
        assert_matches_table(&spec::joystick::BUTTON1, &pairs!(Button));
        assert_matches_table(&spec::valve_status::DRIVER_STATE, &pairs!(DriverState));
        assert_matches_table(&spec::valve_status::REASON_CODE, &pairs!(ReasonCode));
        assert_matches_table(&spec::daemon_status::MODE, &pairs!(DaemonMode));
        assert_matches_table(&spec::daemon_status::REACH_STATUS, &pairs!(ReachStatus));
        assert_matches_table(&spec::daemon_diag::CAN_STATE, &pairs!(CanControllerState));
        assert_matches_table(
            &spec::daemon_diag::FEED_WITHHELD_REASON,
            &pairs!(FeedWithheldReason),
        );
        for sig in [
            spec::dm1::PROTECT_LAMP_STATUS,
            spec::dm1::AMBER_WARNING_LAMP_STATUS,
            spec::dm1::RED_STOP_LAMP_STATUS,
            spec::dm1::MALFUNCTION_INDICATOR_LAMP_STATUS,
        ] {
            assert_matches_table(&sig, &pairs!(LampStatus));
        }
        assert_matches_table(&spec::sim_fault_cmd::FAULT_KIND, &pairs!(FaultKind));
        assert_matches_table(&spec::sim_fault_cmd::TARGET, &pairs!(FaultTarget));
    }

    #[test]
    fn from_raw_inverts_raw() {
        for v in FaultTarget::ALL {
            assert_eq!(FaultTarget::from_raw(v.raw()), Some(*v));
        }
        assert_eq!(StrokeStatus::from_raw(7), None);
        assert_eq!(ReasonCode::from_raw(200), None);
    }

    #[test]
    fn cylinder_index_follows_valve_channel_order() {
        let idx: Vec<usize> = Cylinder::ALL.iter().map(|c| c.index()).collect();
        assert_eq!(idx, vec![0, 1, 2]);
    }
}

/// A J1939-81 NAME: the 64-bit identity a node claims its address with. The lower the
/// number ([`J1939Name::value`]), the higher the priority in an address contention.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct J1939Name {
    /// Identity number, 21 bits: unique per manufacturer (a serial number).
    pub identity_number: u32,
    /// SAE-assigned manufacturer code, 11 bits.
    pub manufacturer_code: u16,
    /// ECU instance, 3 bits.
    pub ecu_instance: u8,
    /// Function instance, 5 bits.
    pub function_instance: u8,
    /// Function (J1939 table B11), 8 bits.
    pub function: u8,
    /// Vehicle system (per industry group), 7 bits.
    pub vehicle_system: u8,
    /// Vehicle system instance, 4 bits.
    pub vehicle_system_instance: u8,
    /// Industry group, 3 bits (J1939 table B1: 3 construction equipment, 4 marine).
    pub industry_group: u8,
    /// Whether the node could take another address on losing a contention.
    pub arbitrary_address_capable: bool,
}

/// Who sent an Address Claimed: a node with its address, or a node that lost its address
/// (Cannot Claim, from the null address 0xFE).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AddressClaim {
    /// The claimed source address (0xFE: Cannot Claim).
    pub source_address: u8,
    /// The claimant's NAME.
    pub name: J1939Name,
}

/// A J1939-21 Request (PGN 59904): "send me this PGN".
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Request {
    /// The requester's source address.
    pub source_address: u8,
    /// The destination: the daemon's address or global (0xFF).
    pub destination: u8,
    /// The PGN requested.
    pub pgn: u32,
}

/// The control byte of a J1939-21 Acknowledgment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AckControl {
    /// 0: positive acknowledgment.
    Ack,
    /// 1: negative acknowledgment (not supported).
    Nack,
    /// 2: access denied (supported, not now).
    AccessDenied,
    /// 3: cannot respond (busy).
    CannotRespond,
}

impl AckControl {
    /// The raw control byte.
    #[must_use]
    pub const fn raw(self) -> u8 {
        match self {
            Self::Ack => 0,
            Self::Nack => 1,
            Self::AccessDenied => 2,
            Self::CannotRespond => 3,
        }
    }

    /// The control from its raw byte.
    #[must_use]
    pub const fn from_raw(raw: u8) -> Option<Self> {
        match raw {
            0 => Some(Self::Ack),
            1 => Some(Self::Nack),
            2 => Some(Self::AccessDenied),
            3 => Some(Self::CannotRespond),
            _ => None,
        }
    }
}

/// A J1939-21 Acknowledgment (PGN 59392), sent to global.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Acknowledgment {
    /// ACK, NACK, access denied or cannot respond.
    pub control: AckControl,
    /// Group function value (0xFF when not applicable).
    pub group_function: u8,
    /// The address of the node whose request this answers.
    pub address: u8,
    /// The PGN requested.
    pub pgn: u32,
}

/// A J1939-21 transport-protocol broadcast announcement (TP.CM BAM): `total_size` bytes of
/// PGN `pgn` follow in `packets` TP.DT frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TpCmBam {
    /// Message size, bytes (9 ..= 1785).
    pub total_size: u16,
    /// Number of TP.DT packets.
    pub packets: u8,
    /// The PGN of the message carried.
    pub pgn: u32,
}

/// A J1939-21 transport-protocol data packet (TP.DT).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TpDt {
    /// Sequence number, 1 ..= 255.
    pub sequence: u8,
    /// Seven bytes of the message (the last packet padded with 0xFF).
    pub data: [u8; 7],
}
