//! Fault catalogue of the safety supervisor: every fault with its J1939 DM1 code.
//!
//! Each [`Fault`] has a stable one-byte code (for the DBC value table and logs), a suspect
//! parameter number (SPN) in the J1939 proprietary range 520192–524287 (`SPN_BASE + code`), a
//! failure mode identifier (FMI) from J1939-73 that fits its meaning, a severity rank that picks
//! the one fault DM1 reports when several are active, and whether it latches until the operator
//! releases the enable button. [`FaultSet`] is a fixed-size bitset over the catalogue, so the
//! supervisor's cycle never allocates.

/// First SPN of the J1939 proprietary (manufacturer-assignable) range; a fault's SPN is this
/// plus its code.
pub const SPN_BASE: u32 = 520_192;

/// Last SPN of the J1939 proprietary range.
pub const SPN_LAST: u32 = 524_287;

/// J1939-73 failure mode identifiers used by the catalogue.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Fmi {
    /// FMI 2: data erratic, intermittent or incorrect.
    Erratic = 2,
    /// FMI 7: mechanical system not responding or out of adjustment.
    MechanicalNotResponding = 7,
    /// FMI 9: abnormal update rate.
    AbnormalUpdateRate = 9,
    /// FMI 12: bad intelligent device or component.
    BadDevice = 12,
    /// FMI 14: special instructions.
    SpecialInstructions = 14,
    /// FMI 16: data valid but above normal operating range, moderately severe level.
    AboveNormalModerate = 16,
    /// FMI 19: received network data in error.
    NetworkDataError = 19,
    /// FMI 31: condition exists.
    ConditionExists = 31,
}

impl Fmi {
    /// The FMI as the 5-bit number carried in a DM1 DTC.
    #[must_use]
    pub const fn code(self) -> u8 {
        self as u8
    }
}

/// A fault the supervisor detects. The discriminant is the fault's stable code; never reuse
/// or renumber one, the DBC value table and field logs depend on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum Fault {
    /// The CAN interface is down or went down since the previous cycle.
    BusDown = 1,
    /// CAN error frames arrive faster than the configured rate.
    BusErrorRate = 2,
    /// Received frames fail decoding (length, checksum, range) faster than the configured rate.
    DecodeErrorRate = 3,
    /// The control cycle overran its period more often than the configured rate.
    CycleOverrun = 4,
    /// The valve driver reports a fault or a command timeout (its reason code is in its
    /// status frame).
    ValveDriverFault = 5,
    /// No valve driver status within its timeout.
    ValveDriverTimeout = 6,
    /// A decoded input is NaN, infinite or outside its physical range (joint working range,
    /// cylinder length, plus the configured margins), or the controller computed a non-finite
    /// value.
    InvalidMeasurement = 7,
    /// No boom inclinometer frame within its timeout.
    BoomInclinometerTimeout = 8,
    /// No arm inclinometer frame within its timeout.
    ArmInclinometerTimeout = 9,
    /// No piler inclinometer frame within its timeout.
    PilerInclinometerTimeout = 10,
    /// No boom cylinder stroke frame within its timeout.
    BoomStrokeTimeout = 11,
    /// No arm cylinder stroke frame within its timeout.
    ArmStrokeTimeout = 12,
    /// No tilt cylinder stroke frame within its timeout.
    TiltStrokeTimeout = 13,
    /// No joystick frame within its timeout.
    JoystickTimeout = 14,
    /// Boom stroke frames keep arriving with a rolling counter that does not advance.
    BoomStrokeFrozen = 15,
    /// Arm stroke frames keep arriving with a rolling counter that does not advance.
    ArmStrokeFrozen = 16,
    /// Tilt stroke frames keep arriving with a rolling counter that does not advance.
    TiltStrokeFrozen = 17,
    /// The boom inclinometer reports an error or an unusable figure of merit.
    BoomInclinometerError = 18,
    /// The arm inclinometer reports an error or an unusable figure of merit.
    ArmInclinometerError = 19,
    /// The piler inclinometer reports an error or an unusable figure of merit.
    PilerInclinometerError = 20,
    /// The boom stroke sensor reports an error.
    BoomStrokeError = 21,
    /// The arm stroke sensor reports an error.
    ArmStrokeError = 22,
    /// The tilt stroke sensor reports an error.
    TiltStrokeError = 23,
    /// The joystick reports the enable button as error or not available, or has no boom
    /// axis (reports it not available) while the semi-automatic mode is selected.
    JoystickInvalid = 24,
    /// Boom angle from the inclinometer and from the stroke disagree beyond tolerance.
    BoomPlausibility = 25,
    /// Arm angle from the inclinometer and from the stroke disagree beyond tolerance.
    ArmPlausibility = 26,
    /// Piler angle from the inclinometer and from the stroke disagree beyond tolerance.
    PilerPlausibility = 27,
    /// A servo loop's tracking error exceeds its bound.
    TrackingError = 28,
    /// The pile orientation error exceeds its bound.
    OrientationError = 29,
    /// The commanded target is outside the reachable workspace.
    TargetUnreachable = 30,
    /// The semi-automatic (eq 7) follower approaches a branch point of the inverse kinematics;
    /// the angular law passes it and reports it as the reach status only.
    BranchPointAhead = 31,
    /// A cylinder is near its end stop.
    NearEndStop = 32,
    /// Alignment did not complete within its timeout.
    AlignTimeout = 33,
    /// Enable was pressed while a lever was out of neutral.
    NotNeutralAtEngagement = 34,
    /// The CAN controller reported bus-off (kernel error frame or CAN state).
    BusOff = 35,
    /// The CAN controller reported error-passive (kernel error frame or CAN state).
    BusErrorPassive = 36,
    /// The valve command could not be encoded; nothing or a zero command was sent.
    ValveCommandNotEncoded = 37,
    /// An engagement was refused: its first setpoint lay farther from the measured posture
    /// than the configured bound (`controller.engagement`).
    EngagementSetpointJump = 38,
    /// The operator asks for feed, the controller withholds it beyond the configured time.
    /// (Codes 35–44 are reserved for the safety work, 45–54 for the controller's.)
    FeedWithheld = 45,
    /// The boom and arm cylinders' chamber pressures, which the pressure feedback uses, are
    /// late, reported bad by the input module, or their counter froze.
    PressureInvalid = 39,
    /// Another node claimed the daemon's J1939 source address with a NAME of higher
    /// priority: the daemon sent Cannot Claim and sends nothing else until restarted.
    AddressClaimLost = 46,
    /// While aligning, the pile orientation error reversed through its band
    /// (`supervisor.align_swing_*`) too often: the pile swings (hanging free) instead of
    /// settling, and the loop would go on driving the swing until the alignment timeout.
    AlignSwing = 47,
}

/// One row of the fault catalogue.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FaultInfo {
    /// The fault.
    pub fault: Fault,
    /// Stable one-byte code (the enum discriminant).
    pub code: u8,
    /// J1939 suspect parameter number, `SPN_BASE + code`.
    pub spn: u32,
    /// J1939-73 failure mode identifier.
    pub fmi: Fmi,
    /// Severity rank: the active fault with the highest rank is the one DM1 reports. Unique.
    pub severity: u8,
    /// Latching faults stay active after their condition is gone until the operator releases
    /// enable: their condition is momentary or only observable while the controller drives.
    pub latching: bool,
    /// Short identifier (snake case) for logs and the DBC value table.
    pub name: &'static str,
    /// One-line description for operators and the README.
    pub description: &'static str,
}

impl Fault {
    /// Number of faults in the catalogue.
    pub const COUNT: usize = 42;

    /// The fault catalogue, in code order.
    pub const ALL: [FaultInfo; Self::COUNT] = [
        Self::BusDown.info(),
        Self::BusErrorRate.info(),
        Self::DecodeErrorRate.info(),
        Self::CycleOverrun.info(),
        Self::ValveDriverFault.info(),
        Self::ValveDriverTimeout.info(),
        Self::InvalidMeasurement.info(),
        Self::BoomInclinometerTimeout.info(),
        Self::ArmInclinometerTimeout.info(),
        Self::PilerInclinometerTimeout.info(),
        Self::BoomStrokeTimeout.info(),
        Self::ArmStrokeTimeout.info(),
        Self::TiltStrokeTimeout.info(),
        Self::JoystickTimeout.info(),
        Self::BoomStrokeFrozen.info(),
        Self::ArmStrokeFrozen.info(),
        Self::TiltStrokeFrozen.info(),
        Self::BoomInclinometerError.info(),
        Self::ArmInclinometerError.info(),
        Self::PilerInclinometerError.info(),
        Self::BoomStrokeError.info(),
        Self::ArmStrokeError.info(),
        Self::TiltStrokeError.info(),
        Self::JoystickInvalid.info(),
        Self::BoomPlausibility.info(),
        Self::ArmPlausibility.info(),
        Self::PilerPlausibility.info(),
        Self::TrackingError.info(),
        Self::OrientationError.info(),
        Self::TargetUnreachable.info(),
        Self::BranchPointAhead.info(),
        Self::NearEndStop.info(),
        Self::AlignTimeout.info(),
        Self::NotNeutralAtEngagement.info(),
        Self::BusOff.info(),
        Self::BusErrorPassive.info(),
        Self::ValveCommandNotEncoded.info(),
        Self::EngagementSetpointJump.info(),
        Self::PressureInvalid.info(),
        Self::FeedWithheld.info(),
        Self::AddressClaimLost.info(),
        Self::AlignSwing.info(),
    ];

    /// The fault's catalogue row.
    #[must_use]
    pub const fn info(self) -> FaultInfo {
        // (FMI, severity rank, latching, name, description). Severity: loss of the bus, of the
        // actuator or of trustworthy numbers first; then loss of a sensor; then sensors that
        // talk but cannot be trusted; then process conditions; operator handling last.
        let (fmi, severity, latching, name, description) = match self {
            Self::InvalidMeasurement => (
                Fmi::Erratic,
                38,
                false,
                "invalid_measurement",
                "an input is NaN, infinite or outside its physical range, or the controller computed a non-finite value",
            ),
            Self::BusDown => (
                Fmi::ConditionExists,
                37,
                true,
                "bus_down",
                "CAN interface down or went down and came back",
            ),
            Self::ValveDriverFault => (
                Fmi::BadDevice,
                36,
                false,
                "valve_driver_fault",
                "valve driver reports a fault or a command timeout (see its reason code)",
            ),
            Self::ValveDriverTimeout => (
                Fmi::AbnormalUpdateRate,
                35,
                false,
                "valve_driver_timeout",
                "no valve driver status within its timeout",
            ),
            Self::BusErrorRate => (
                Fmi::NetworkDataError,
                34,
                false,
                "bus_error_rate",
                "CAN error frames beyond the allowed rate",
            ),
            Self::CycleOverrun => (
                Fmi::AbnormalUpdateRate,
                33,
                false,
                "cycle_overrun",
                "control cycle overran its period beyond the allowed rate",
            ),
            Self::DecodeErrorRate => (
                Fmi::NetworkDataError,
                32,
                false,
                "decode_error_rate",
                "received frames failing decoding beyond the allowed rate",
            ),
            Self::JoystickTimeout => (
                Fmi::AbnormalUpdateRate,
                31,
                false,
                "joystick_timeout",
                "no joystick frame within its timeout",
            ),
            Self::JoystickInvalid => (
                Fmi::Erratic,
                30,
                false,
                "joystick_invalid",
                "joystick reports the enable button as error or not available, or has no boom axis in semi-automatic mode",
            ),
            Self::BoomInclinometerTimeout => (
                Fmi::AbnormalUpdateRate,
                29,
                false,
                "boom_inclinometer_timeout",
                "no boom inclinometer frame within its timeout",
            ),
            Self::ArmInclinometerTimeout => (
                Fmi::AbnormalUpdateRate,
                28,
                false,
                "arm_inclinometer_timeout",
                "no arm inclinometer frame within its timeout",
            ),
            Self::PilerInclinometerTimeout => (
                Fmi::AbnormalUpdateRate,
                27,
                false,
                "piler_inclinometer_timeout",
                "no piler inclinometer frame within its timeout",
            ),
            Self::BoomStrokeTimeout => (
                Fmi::AbnormalUpdateRate,
                26,
                false,
                "boom_stroke_timeout",
                "no boom stroke frame within its timeout",
            ),
            Self::ArmStrokeTimeout => (
                Fmi::AbnormalUpdateRate,
                25,
                false,
                "arm_stroke_timeout",
                "no arm stroke frame within its timeout",
            ),
            Self::TiltStrokeTimeout => (
                Fmi::AbnormalUpdateRate,
                24,
                false,
                "tilt_stroke_timeout",
                "no tilt stroke frame within its timeout",
            ),
            Self::BoomStrokeFrozen => (
                Fmi::NetworkDataError,
                23,
                false,
                "boom_stroke_frozen",
                "boom stroke frames repeat with a rolling counter that does not advance",
            ),
            Self::ArmStrokeFrozen => (
                Fmi::NetworkDataError,
                22,
                false,
                "arm_stroke_frozen",
                "arm stroke frames repeat with a rolling counter that does not advance",
            ),
            Self::TiltStrokeFrozen => (
                Fmi::NetworkDataError,
                21,
                false,
                "tilt_stroke_frozen",
                "tilt stroke frames repeat with a rolling counter that does not advance",
            ),
            Self::BoomInclinometerError => (
                Fmi::BadDevice,
                20,
                false,
                "boom_inclinometer_error",
                "boom inclinometer reports its angle (the configured axis) as error or not available, or with a figure of merit other than fully functional",
            ),
            Self::ArmInclinometerError => (
                Fmi::BadDevice,
                19,
                false,
                "arm_inclinometer_error",
                "arm inclinometer reports its angle (the configured axis) as error or not available, or with a figure of merit other than fully functional",
            ),
            Self::PilerInclinometerError => (
                Fmi::BadDevice,
                18,
                false,
                "piler_inclinometer_error",
                "piler inclinometer reports its angle (the configured axis) as error or not available, or with a figure of merit other than fully functional",
            ),
            Self::BoomStrokeError => (
                Fmi::BadDevice,
                17,
                false,
                "boom_stroke_error",
                "boom stroke sensor reports an error",
            ),
            Self::ArmStrokeError => (
                Fmi::BadDevice,
                16,
                false,
                "arm_stroke_error",
                "arm stroke sensor reports an error",
            ),
            Self::TiltStrokeError => (
                Fmi::BadDevice,
                15,
                false,
                "tilt_stroke_error",
                "tilt stroke sensor reports an error",
            ),
            Self::BoomPlausibility => (
                Fmi::Erratic,
                14,
                false,
                "boom_plausibility",
                "boom angle from inclinometer and from stroke disagree beyond tolerance",
            ),
            Self::ArmPlausibility => (
                Fmi::Erratic,
                13,
                false,
                "arm_plausibility",
                "arm angle from inclinometer and from stroke disagree beyond tolerance",
            ),
            Self::PilerPlausibility => (
                Fmi::Erratic,
                12,
                false,
                "piler_plausibility",
                "piler angle from inclinometer and from stroke disagree beyond tolerance",
            ),
            Self::PressureInvalid => (
                Fmi::Erratic,
                11,
                false,
                "pressure_invalid",
                "boom and arm cylinder pressures (used by the pressure feedback) late, reported bad or frozen",
            ),
            Self::NearEndStop => (
                Fmi::ConditionExists,
                10,
                true,
                "near_end_stop",
                "a cylinder is near its end stop",
            ),
            Self::EngagementSetpointJump => (
                Fmi::AboveNormalModerate,
                9,
                true,
                "engagement_setpoint_jump",
                "engagement refused: the first setpoint lies too far from the measured posture (release enable; see the log for the joint)",
            ),
            Self::TargetUnreachable => (
                Fmi::ConditionExists,
                8,
                true,
                "target_unreachable",
                "commanded target outside the reachable workspace",
            ),
            Self::BranchPointAhead => (
                Fmi::SpecialInstructions,
                7,
                true,
                "branch_point_ahead",
                "semi-auto follower approaches an inverse-kinematics branch point",
            ),
            Self::TrackingError => (
                Fmi::AboveNormalModerate,
                6,
                true,
                "tracking_error",
                "servo tracking error beyond its bound",
            ),
            Self::OrientationError => (
                Fmi::AboveNormalModerate,
                5,
                true,
                "orientation_error",
                "pile orientation error beyond its bound",
            ),
            Self::AlignTimeout => (
                Fmi::MechanicalNotResponding,
                3,
                true,
                "align_timeout",
                "alignment did not complete within its timeout",
            ),
            Self::AlignSwing => (
                Fmi::Erratic,
                4,
                true,
                "align_swing",
                "the pile swings through the alignment instead of settling (hanging free): zero current; lower its toe onto the ground or steady it, then engage again",
            ),
            Self::FeedWithheld => (
                Fmi::MechanicalNotResponding,
                2,
                true,
                "feed_withheld",
                "the operator asks for feed but the controller withholds it beyond its time (see the log for the reason)",
            ),
            Self::NotNeutralAtEngagement => (
                Fmi::SpecialInstructions,
                1,
                true,
                "not_neutral_at_engagement",
                "enable pressed with a lever out of neutral: release enable, centre the levers",
            ),
            Self::AddressClaimLost => (
                Fmi::ConditionExists,
                42,
                true,
                "address_claim_lost",
                "another node claimed the daemon's J1939 address with a higher-priority NAME: Cannot Claim sent, the daemon is silent until restarted (fix the addresses, then restart)",
            ),
            Self::BusOff => (
                Fmi::NetworkDataError,
                41,
                true,
                "bus_off",
                "the CAN controller went bus-off",
            ),
            Self::BusErrorPassive => (
                Fmi::NetworkDataError,
                40,
                true,
                "bus_error_passive",
                "the CAN controller went error-passive",
            ),
            Self::ValveCommandNotEncoded => (
                Fmi::Erratic,
                39,
                true,
                "valve_command_not_encoded",
                "the valve command could not be encoded; a zero command or none was sent",
            ),
        };
        let code = self as u8;
        FaultInfo {
            fault: self,
            code,
            spn: SPN_BASE + code as u32,
            fmi,
            severity,
            latching,
            name,
            description,
        }
    }

    /// Stable one-byte code.
    #[must_use]
    pub const fn code(self) -> u8 {
        self as u8
    }

    /// J1939 suspect parameter number for DM1.
    #[must_use]
    pub const fn spn(self) -> u32 {
        self.info().spn
    }

    /// J1939-73 failure mode identifier for DM1.
    #[must_use]
    pub const fn fmi(self) -> Fmi {
        self.info().fmi
    }

    /// Severity rank (higher is more severe).
    #[must_use]
    pub const fn severity(self) -> u8 {
        self.info().severity
    }

    /// Whether the fault stays active until enable is released (see [`FaultInfo::latching`]).
    #[must_use]
    pub const fn is_latching(self) -> bool {
        self.info().latching
    }

    /// Short snake-case name.
    #[must_use]
    pub const fn name(self) -> &'static str {
        self.info().name
    }

    /// One-line human description.
    #[must_use]
    pub const fn description(self) -> &'static str {
        self.info().description
    }

    /// The fault with this code, if any.
    #[must_use]
    pub fn from_code(code: u8) -> Option<Self> {
        Self::ALL.iter().find(|i| i.code == code).map(|i| i.fault)
    }

    /// Bit of this fault in a [`FaultSet`].
    const fn bit(self) -> u64 {
        1u64 << (self as u8)
    }
}

impl core::fmt::Display for Fault {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let i = self.info();
        write!(f, "{} (SPN {} FMI {})", i.name, i.spn, i.fmi.code())
    }
}

// Codes are 1..=COUNT and index the bits of a u64.
const _: () = assert!(Fault::COUNT < 64);

/// A set of faults as a bitset: `Copy`, fixed size, no allocation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct FaultSet(u64);

impl FaultSet {
    /// The empty set.
    pub const EMPTY: Self = Self(0);

    /// The set of one fault.
    #[must_use]
    pub const fn only(fault: Fault) -> Self {
        Self(fault.bit())
    }

    /// Adds a fault.
    pub fn insert(&mut self, fault: Fault) {
        self.0 |= fault.bit();
    }

    /// Adds `fault` when `condition` holds; convenient for detectors.
    pub fn set_if(&mut self, fault: Fault, condition: bool) {
        if condition {
            self.insert(fault);
        }
    }

    /// Removes a fault.
    pub fn remove(&mut self, fault: Fault) {
        self.0 &= !fault.bit();
    }

    /// Whether the fault is in the set.
    #[must_use]
    pub const fn contains(self, fault: Fault) -> bool {
        self.0 & fault.bit() != 0
    }

    /// Whether the set is empty.
    #[must_use]
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// Number of faults in the set.
    #[must_use]
    pub const fn len(self) -> usize {
        self.0.count_ones() as usize
    }

    /// Faults in either set.
    #[must_use]
    pub const fn union(self, other: Self) -> Self {
        Self(self.0 | other.0)
    }

    /// Faults in both sets.
    #[must_use]
    pub const fn intersection(self, other: Self) -> Self {
        Self(self.0 & other.0)
    }

    /// Faults in `self` but not in `other`.
    #[must_use]
    pub const fn difference(self, other: Self) -> Self {
        Self(self.0 & !other.0)
    }

    /// The faults of the set in code order.
    pub fn iter(self) -> impl Iterator<Item = Fault> {
        Fault::ALL
            .iter()
            .map(|i| i.fault)
            .filter(move |f| self.contains(*f))
    }

    /// The most severe fault of the set: the one DM1 reports.
    #[must_use]
    pub fn most_severe(self) -> Option<Fault> {
        self.iter().max_by_key(|f| f.severity())
    }

    /// All latching faults of the catalogue.
    #[must_use]
    pub fn latching() -> Self {
        Fault::ALL
            .iter()
            .filter(|i| i.latching)
            .map(|i| i.fault)
            .collect()
    }

    /// The raw bits (bit n is the fault with code n), e.g. for a status frame.
    #[must_use]
    pub const fn bits(self) -> u64 {
        self.0
    }
}

impl FromIterator<Fault> for FaultSet {
    fn from_iter<T: IntoIterator<Item = Fault>>(iter: T) -> Self {
        let mut set = Self::EMPTY;
        for f in iter {
            set.insert(f);
        }
        set
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn catalogue_is_in_code_order_and_complete() {
        // Codes strictly increasing from 1 (ranges are reserved per concern, so gaps are
        // allowed), each one round-trips, and nothing else decodes.
        let mut last = 0;
        for info in &Fault::ALL {
            assert!(info.code > last, "{}", info.name);
            last = info.code;
            assert_eq!(info.fault.code(), info.code);
            assert_eq!(Fault::from_code(info.code), Some(info.fault));
        }
        for code in 0..=u8::MAX {
            let listed = Fault::ALL.iter().any(|i| i.code == code);
            assert_eq!(Fault::from_code(code).is_some(), listed, "code {code}");
        }
    }

    #[test]
    fn spns_are_unique_and_proprietary() {
        for (i, a) in Fault::ALL.iter().enumerate() {
            assert!((SPN_BASE..=SPN_LAST).contains(&a.spn), "{}", a.name);
            for b in Fault::ALL.iter().skip(i + 1) {
                assert_ne!(a.spn, b.spn);
                assert_ne!(a.name, b.name);
            }
        }
    }

    #[test]
    fn severities_are_unique() {
        let mut seen = [false; Fault::COUNT + 1];
        for info in &Fault::ALL {
            let s = usize::from(info.severity);
            assert!((1..=Fault::COUNT).contains(&s));
            assert!(!seen[s], "duplicate severity {s}");
            seen[s] = true;
        }
    }

    #[test]
    fn fmis_fit_their_meaning() {
        // Every timeout is an abnormal update rate, every plausibility failure erratic data.
        for info in &Fault::ALL {
            if info.name.ends_with("_timeout") && info.fault != Fault::AlignTimeout {
                assert_eq!(info.fmi, Fmi::AbnormalUpdateRate, "{}", info.name);
            }
            if info.name.ends_with("_plausibility") {
                assert_eq!(info.fmi, Fmi::Erratic, "{}", info.name);
            }
            if info.name.ends_with("_frozen") {
                assert_eq!(info.fmi, Fmi::NetworkDataError, "{}", info.name);
            }
        }
    }

    #[test]
    fn set_operations() {
        let mut s = FaultSet::EMPTY;
        assert!(s.is_empty());
        assert_eq!(s.most_severe(), None);
        s.insert(Fault::TrackingError);
        s.insert(Fault::JoystickTimeout);
        s.insert(Fault::NotNeutralAtEngagement);
        assert_eq!(s.len(), 3);
        assert!(s.contains(Fault::JoystickTimeout));
        assert_eq!(s.most_severe(), Some(Fault::JoystickTimeout));
        let v: Vec<Fault> = s.iter().collect();
        assert_eq!(
            v,
            vec![
                Fault::JoystickTimeout,
                Fault::TrackingError,
                Fault::NotNeutralAtEngagement
            ]
        );
        s.remove(Fault::JoystickTimeout);
        assert_eq!(s.most_severe(), Some(Fault::TrackingError));
        let t = FaultSet::only(Fault::TrackingError);
        assert_eq!(
            s.difference(t),
            FaultSet::only(Fault::NotNeutralAtEngagement)
        );
        assert_eq!(s.intersection(t), t);
        assert_eq!(t.union(s), s);
        assert_eq!(
            FaultSet::only(Fault::BusDown).bits(),
            1 << Fault::BusDown.code()
        );
    }

    #[test]
    fn display_names_dm1_code() {
        assert_eq!(
            Fault::BusDown.to_string(),
            format!("bus_down (SPN {} FMI 31)", SPN_BASE + 1)
        );
    }
}
