//! The typed status of a control cycle: reachability of the target and validity of the
//! inputs. Every variant carries finite diagnostics only, never NaN.

use crate::geometry::KinematicsError;

/// A joint / valve channel. Channels are indexed boom = 0, arm = 1, tilt = 2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Joint {
    /// Boom (φ1), channel 0.
    Boom,
    /// Arm (φ2), channel 1.
    Arm,
    /// Piler tilt (φ3), channel 2.
    Tilt,
}

impl Joint {
    /// All joints in channel order.
    pub const ALL: [Self; 3] = [Self::Boom, Self::Arm, Self::Tilt];

    /// The channel index (boom 0, arm 1, tilt 2).
    ///
    /// ```
    /// use sheetpiler_core::reach::Joint;
    /// assert_eq!(Joint::Tilt.index(), 2);
    /// ```
    #[must_use]
    pub fn index(self) -> usize {
        match self {
            Self::Boom => 0,
            Self::Arm => 1,
            Self::Tilt => 2,
        }
    }
}

/// A measured signal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Sensor {
    /// Boom inclinometer (φ1).
    BoomAngle,
    /// Arm inclinometer (φ1 + φ2).
    ArmAngle,
    /// Piler inclinometer (θ).
    PilerAngle,
    /// A cylinder stroke sensor, or a length outside the joint's geometric domain.
    CylinderLength(Joint),
}

/// A commanded value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Command {
    /// The cycle time dt: not finite, not positive or above `max_dt_s`.
    Dt,
    /// θd: not finite or above `feed.theta_d_max_deg`.
    ThetaD,
    /// ḋ: not finite (treated as 0).
    FeedRate,
    /// The boom lever: not finite (treated as 0).
    BoomLever,
}

/// Why a target cannot be reached.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UnreachableReason {
    /// |P_d| outside [|l1 − l2|, l1 + l2].
    OutsideAnnulus {
        /// |P_d|, m.
        distance_m: f64,
        /// |l1 − l2|, m.
        min_m: f64,
        /// l1 + l2, m.
        max_m: f64,
    },
    /// Reachable, but the arm is within `reach.stretch_margin` of fully stretched or folded.
    StretchMargin {
        /// |arccos argument of eq 11| (1 = stretched).
        stretch: f64,
    },
    /// Eq 7: for the measured boom angle the arm cannot reach the line.
    ArmMissesLine {
        /// Normal offset the arm would have to cover, m.
        offset_m: f64,
        /// Arm length, m.
        l2_m: f64,
    },
    /// The kinematics are singular or not evaluable here.
    Singular,
}

impl UnreachableReason {
    /// Maps a kinematics error to a reason (all fields finite; non-finite becomes `Singular`).
    ///
    /// ```
    /// use sheetpiler_core::{geometry::KinematicsError, reach::UnreachableReason};
    /// let r = UnreachableReason::from_kinematics(KinematicsError::NonFinite);
    /// assert_eq!(r, UnreachableReason::Singular);
    /// ```
    #[must_use]
    pub fn from_kinematics(e: KinematicsError) -> Self {
        match e {
            KinematicsError::OutsideAnnulus {
                distance_m,
                min_m,
                max_m,
            } if distance_m.is_finite() => Self::OutsideAnnulus {
                distance_m,
                min_m,
                max_m,
            },
            KinematicsError::ArmMissesLine { offset_m, l2_m } if offset_m.is_finite() => {
                Self::ArmMissesLine { offset_m, l2_m }
            }
            _ => Self::Singular,
        }
    }
}

/// The status of one cycle. `Ok` or a single finding, the most severe first:
/// invalid input, unreachable, outside working range, near end stop, branch point ahead.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Reachability {
    /// Target reachable with all margins.
    #[default]
    Ok,
    /// A sensor value needed by the running mode is NaN/inf or out of its domain; the valve
    /// currents are zero this cycle.
    InvalidMeasurement {
        /// Which signal.
        which: Sensor,
    },
    /// A command is invalid. dt and θd give zero currents; ḋ and the lever are taken as 0.
    InvalidCommand {
        /// Which command.
        which: Command,
    },
    /// The target leaves the reachable set (with margin).
    Unreachable {
        /// Why.
        reason: UnreachableReason,
    },
    /// A joint setpoint would leave its configured working range.
    OutsideWorkingRange {
        /// Which joint.
        joint: Joint,
        /// The joint angle asked for, rad.
        phi_rad: f64,
    },
    /// A cylinder length setpoint lies within the end-stop margin.
    NearEndStop {
        /// Which joint.
        joint: Joint,
        /// The length asked for, m.
        length_m: f64,
        /// The end stop it is near, m.
        stop_m: f64,
    },
    /// The arm is near (or, within the look-ahead, crosses) the arm-perpendicular branch
    /// point where it is parallel to the line normal. The corrected angular-space law passes
    /// it; the eq 7 follower of the actuator-space law cannot.
    BranchPointAhead {
        /// The arm's component along E_d at the current target, m (0 at the branch point).
        arm_along_line_m: f64,
    },
}

impl Reachability {
    /// True for `Ok`.
    ///
    /// ```
    /// use sheetpiler_core::reach::Reachability;
    /// assert!(Reachability::Ok.is_ok());
    /// ```
    #[must_use]
    pub fn is_ok(&self) -> bool {
        matches!(self, Self::Ok)
    }

    /// True when the feed must not advance into this state: invalid inputs, unreachable,
    /// working range and end-stop findings. The branch point alone does not block the
    /// angular-space law.
    ///
    /// ```
    /// use sheetpiler_core::reach::{Joint, Reachability};
    /// let r = Reachability::NearEndStop { joint: Joint::Arm, length_m: 1.86, stop_m: 1.85 };
    /// assert!(r.blocks_feed());
    /// assert!(!Reachability::BranchPointAhead { arm_along_line_m: 0.01 }.blocks_feed());
    /// ```
    #[must_use]
    pub fn blocks_feed(&self) -> bool {
        !matches!(self, Self::Ok | Self::BranchPointAhead { .. })
    }

    /// The more severe of two findings (the earlier variant in declaration order).
    ///
    /// ```
    /// use sheetpiler_core::reach::{Command, Reachability};
    /// let a = Reachability::BranchPointAhead { arm_along_line_m: 0.0 };
    /// let b = Reachability::InvalidCommand { which: Command::FeedRate };
    /// assert_eq!(a.worst(b), b);
    /// ```
    #[must_use]
    pub fn worst(self, other: Self) -> Self {
        if other.rank() < self.rank() {
            other
        } else {
            self
        }
    }

    fn rank(&self) -> u8 {
        match self {
            Self::InvalidMeasurement { .. } => 0,
            Self::InvalidCommand { .. } => 1,
            Self::Unreachable { .. } => 2,
            Self::OutsideWorkingRange { .. } => 3,
            Self::NearEndStop { .. } => 4,
            Self::BranchPointAhead { .. } => 5,
            Self::Ok => 6,
        }
    }
}
