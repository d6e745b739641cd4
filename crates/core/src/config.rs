//! Configuration of the control core: the machine geometry (described once), the hydraulics,
//! the servo loops and the feed, reachability and alignment limits.
//!
//! The types derive serde with `deny_unknown_fields` so the daemon's TOML embeds them
//! directly. Angles are given in degrees (`_deg`), lengths in m, bores in mm, flows in L/min,
//! pressures in bar and currents in mA, as a machine maker writes them; the core converts to SI
//! once, at construction. [`ControllerConfig::default`] is the test geometry of the kinematics
//! notes (§a), not a real machine.

use serde::{Deserialize, Serialize};

use crate::joint::{CylinderJoint, JointTransform, PinSide};

pub use crate::validate::ConfigError;

/// The whole core configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerConfig {
    /// Link lengths.
    pub linkage: LinkageConfig,
    /// Cylinder joints: boom (0), arm (1), piler tilt (2).
    pub joints: JointsConfig,
    /// Proportional valve data per channel, same indexing.
    pub valves: ValvesConfig,
    /// Servo loop gains.
    pub pid: PidSetConfig,
    /// Velocity feed-forward switch.
    pub feed_forward: FeedForwardConfig,
    /// Feed-rate and stroke limits of the angular-space law.
    pub feed: FeedConfig,
    /// The actuator-space (semi-automatic) mode's boom lever mapping (optional section).
    #[serde(default)]
    pub semi_auto: SemiAutoConfig,
    /// Margins of the reachability report (optional section).
    #[serde(default)]
    pub reach: ReachConfig,
    /// Alignment phase tolerances (optional section).
    #[serde(default)]
    pub alignment: AlignmentConfig,
    /// Load-pressure feedback that damps the oil-column mode (optional section; off by
    /// default: a machine without chamber pressure transmitters).
    #[serde(default)]
    pub pressure_feedback: PressureFeedbackConfig,
    /// How far the first setpoint after an engagement may lie from the measured posture
    /// (required: a safety bound).
    pub engagement: EngagementConfig,
    /// Longest accepted cycle time, s; a larger or non-positive dt is an invalid command.
    /// Optional, default 0.1 s.
    #[serde(default = "default_max_dt_s")]
    pub max_dt_s: f64,
}

/// Link lengths, pin centre to pin centre.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkageConfig {
    /// Boom length l1 (foot pin → boom/arm pin), m.
    pub l1_m: f64,
    /// Arm length l2 (boom/arm pin → boom end P), m.
    pub l2_m: f64,
}

/// The three cylinder joints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointsConfig {
    /// Boom joint (φ1, turret → boom).
    pub boom: JointConfig,
    /// Arm joint (φ2, boom → arm).
    pub arm: JointConfig,
    /// Piler tilt joint (φ3, arm → piler); a direct cylinder for now.
    pub tilt: JointConfig,
}

/// One joint's pins, working range and cylinder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointConfig {
    /// Pin A on the proximal element, in the proximal frame, from the joint axis, m.
    pub pin_a_m: [f64; 2],
    /// Pin B on the distal element, in the distal frame, from the joint axis, m.
    pub pin_b_m: [f64; 2],
    /// σ = +1 or −1 (orientation of the pin triangle); absent = chosen from the geometry.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma: Option<i8>,
    /// Lower end of the working range of the relative joint angle, degrees.
    pub phi_min_deg: f64,
    /// Upper end of the working range, degrees.
    pub phi_max_deg: f64,
    /// The cylinder acting on this joint.
    pub cylinder: CylinderConfig,
}

/// Cylinder stroke, end stops and areas.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CylinderConfig {
    /// Pin-to-pin length when fully retracted, m.
    pub retracted_m: f64,
    /// Stroke, m (fully extended = retracted + stroke).
    pub stroke_m: f64,
    /// Distance from each end stop inside which the reach report warns and the feed stops, m.
    pub end_margin_m: f64,
    /// Piston bore, mm.
    pub bore_mm: f64,
    /// Rod diameter, mm.
    pub rod_mm: f64,
    /// Number of identical cylinders in parallel (the boom has 2).
    pub count: u32,
}

/// Valve data for the three channels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ValvesConfig {
    /// Boom valve (channel 0).
    pub boom: ValveConfig,
    /// Arm valve (channel 1).
    pub arm: ValveConfig,
    /// Piler tilt valve (channel 2).
    pub tilt: ValveConfig,
}

/// One proportional valve: flow law data (eqs 3, 4) and the coil's current characteristic.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ValveConfig {
    /// Nominal flow per metering edge at full spool and `dp_nom_bar`, L/min: for both
    /// directions, or for a positive current (extend) when `q_nom_retract_l_per_min` is set.
    pub q_nom_l_per_min: f64,
    /// Nominal flow of a negative current (the cylinder retracts), L/min, when the two
    /// directions differ (commissioning measures each from the chamber pressures); absent =
    /// `q_nom_l_per_min`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub q_nom_retract_l_per_min: Option<f64>,
    /// Pressure drop per edge at which `q_nom_l_per_min` is rated, bar.
    pub dp_nom_bar: f64,
    /// Pressure drop per edge assumed by the feed-forward when it inverts the flow law, bar;
    /// absent = `dp_nom_bar`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dp_ff_bar: Option<f64>,
    /// Coil current at which flow starts (dead band edge), mA: for both directions, or for a
    /// positive current (extend) when `deadband_retract_ma` is set.
    pub deadband_ma: f64,
    /// Start current for a negative coil current (the cylinder retracts), mA, when the two
    /// directions differ (commissioning measures each); absent = `deadband_ma`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deadband_retract_ma: Option<f64>,
    /// Coil current for full flow, mA.
    pub full_flow_ma: f64,
    /// Hard limit on the commanded current magnitude, mA.
    pub limit_ma: f64,
    /// Sign of the current (+1/−1) that increases the joint angle. With the bus convention
    /// "positive current extends the cylinder" it equals the sign of ∂z/∂φ (−σ).
    pub polarity: i8,
    /// Below this spool fraction the dead-band jump is replaced by a linear ramp from 0, so a
    /// small command gives a small current instead of chattering across the dead band (0..0.2).
    /// Optional, default 0.02.
    #[serde(default = "default_ramp_fraction")]
    pub ramp_fraction: f64,
    /// Amplitude of a square-wave dither added to the angular law's spool command, a spool
    /// fraction (0..=0.05; optional, default 0: none). Two control cycles up, two down
    /// ([`crate::controller::DITHER_PERIOD_CYCLES`]): a command inside the ramp's dead zone
    /// then meters a flow on average that grows with it, instead of none (docs/robustness.md,
    /// "Dither").
    #[serde(default)]
    pub dither_fraction: f64,
}

/// PID gains of all loops, with an optional depth schedule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidSetConfig {
    /// Angular-space loops; errors in rad, output a spool fraction (gains per rad).
    pub angular: AngularLoopsConfig,
    /// Actuator-space loops (stroke sensors); errors in m, output a spool fraction (per m).
    pub actuator: ActuatorLoopsConfig,
    /// Gain scale over pile depth, piecewise linear, held constant outside; empty = no
    /// scheduling. Depths strictly increasing.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub depth_schedule: Vec<GainPoint>,
}

/// Loops of the angular-space law.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AngularLoopsConfig {
    /// When the tilt loop's integral accumulates (the boom and arm loops' always do).
    pub tilt_integrate: IntegrateWhen,
    /// The tilt loop's integral gain while a stroke runs, 1/s; `None`: `tilt.ki_per_s`
    /// throughout. Alignment keeps `tilt.ki_per_s` (a larger one makes it hunt through the
    /// dead bands); during the stroke the valve's needed spool ramps with the load, and a PI
    /// loop trails a ramp by rate / ki (docs/robustness.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tilt_ki_feeding_per_s: Option<f64>,
    /// θ1 loop (boom valve).
    pub boom: PidConfig,
    /// θ2 loop (arm valve).
    pub arm: PidConfig,
    /// θ loop (tilt valve).
    pub tilt: PidConfig,
}

/// When an angular loop's integral term accumulates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IntegrateWhen {
    /// In Align and Feed alike.
    Always,
    /// Only while a stroke runs (Feed, from the first advance of a line, or a resumed line):
    /// in Align the integral of a slow swing through the dead bands winds up the next one,
    /// which allows a larger gain during the stroke (docs/robustness.md).
    Feeding,
}

/// Loops of the actuator-space law (the boom is the operator's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorLoopsConfig {
    /// Arm cylinder length loop.
    pub arm: PidConfig,
    /// Tilt cylinder length loop.
    pub tilt: PidConfig,
}

/// Gains of one discrete PID (eq 2). The output is a valve spool fraction (−1..1, positive
/// increases the loop's variable); gains are per unit of the loop's error (rad or m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidConfig {
    /// Proportional gain, per error unit.
    pub kp: f64,
    /// Integral gain, per error unit and second.
    pub ki_per_s: f64,
    /// Derivative gain, s per error unit.
    pub kd_s: f64,
    /// Time constant of the first-order derivative filter, s (> 0).
    pub tf_s: f64,
    /// Output saturation (spool fraction, 0 < u_max ≤ 1), including the feed-forward share.
    pub u_max: f64,
}

/// One point of the depth gain schedule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainPoint {
    /// Pile depth, m.
    pub depth_m: f64,
    /// Factor applied to all gains at that depth (K̃ = c·K).
    pub scale: f64,
}

/// Velocity feed-forward switch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeedForwardConfig {
    /// On: ḋ·E_d is mapped to valve commands and added to the PID outputs. Off: the paper's
    /// PID-only law.
    pub enabled: bool,
    /// Factor on each joint's feed-forward (boom, arm, tilt), 0..=2 (optional, default 1):
    /// the feed-forward comes from the data-sheet valve law at the nominal pressure drop, and
    /// where a machine's valves differ the integrals fight it.
    #[serde(default = "unit_scale")]
    pub scale: [f64; 3],
}

/// The feed-forward's default factors: as computed.
const fn unit_scale() -> [f64; 3] {
    [1.0; 3]
}

/// Limits of the feed of the angular-space law.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeedConfig {
    /// Most negative feed rate (withdrawal), m/s (≤ 0).
    pub d_dot_min_m_per_s: f64,
    /// Largest feed rate (into the ground), m/s (> 0).
    pub d_dot_max_m_per_s: f64,
    /// Feed range from the captured start d_i: d − d_i ∈ [0, max_stroke_m], m.
    pub max_stroke_m: f64,
    /// Largest accepted |θd|, degrees.
    pub theta_d_max_deg: f64,
    /// Largest change of the applied feed rate, m/s² (None: a step to the commanded rate).
    /// A stroke starting at the full rate in one cycle kicks every valve out of its dead
    /// band at once; the ramp lets the loops follow.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accel_m_per_s2: Option<f64>,
    /// Where a stroke's first start begins that ramp, as a fraction of the commanded rate,
    /// 0..=1 (None: from rest; restarts within the stroke ramp from rest). From rest the
    /// valves linger at their dead bands, where a plant whose valve starts below the data
    /// sheet hunts and the feed stalls; a start at a fraction jumps past that.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ramp_start_fraction: Option<f64>,
    /// When a stroke counts as refused (the pile no longer follows the feed: a boulder, a
    /// layer the machine cannot push through), so the feed stops pushing instead of bending
    /// the pile against it (None: never; the stroke then ends on its orientation or its
    /// withheld time).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refusal: Option<RefusalConfig>,
}

/// The refusal criterion of a running stroke: the feed setpoint leads the pile along the
/// line by more than `lead_m` while the pile advances at less than `speed_fraction` of the
/// applied rate, for `time_s`. Both at once: in stiff soil the pile lags the setpoint but
/// follows it; against a boulder it stands while the setpoint runs on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RefusalConfig {
    /// Lead of the feed setpoint over the pile along the line, m (> 0).
    pub lead_m: f64,
    /// The pile's speed along the line (low-passed) as a fraction of the applied feed rate
    /// below which it counts as not following, 0..1.
    pub speed_fraction: f64,
    /// How long both must hold, s (> 0).
    pub time_s: f64,
}

/// Boom lever mapping of the actuator-space (semi-automatic) mode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SemiAutoConfig {
    /// Boom spool fraction at full lever (lever +1 raises the boom), 0..1.
    pub boom_lever_gain: f64,
}

/// Margins of the reachability report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReachConfig {
    /// Minimum 1 − |arccos argument of eq 11|: how far from fully stretched or folded the arm
    /// must stay (0..0.5).
    pub stretch_margin: f64,
    /// The arm's component along the line, as a fraction of l2, below which the
    /// arm-perpendicular branch point is reported (0..0.5).
    pub branch_margin: f64,
    /// How far ahead along the feed the branch point is looked for, m.
    pub branch_lookahead_m: f64,
}

/// Alignment phase tolerances.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AlignmentConfig {
    /// |θd − θ| below which the piler counts as aligned, degrees.
    pub tol_deg: f64,
    /// Once aligned, |θd − θ| above which it no longer is (hysteresis, ≥ tol_deg), degrees.
    pub hold_tol_deg: f64,
    /// θ must stay within `tol_deg` this long before it counts as aligned (an overshooting
    /// tilt has not arrived yet), s. Optional, default 0.5.
    #[serde(default = "default_settle_s")]
    pub settle_s: f64,
    /// The tilt valve's start current adapts online while the feed waits: in Align, and in
    /// Feed while the feed does not advance (lever neutral or withheld); a feed that advances
    /// uses the estimate, frozen (the semi-automatic law adapts throughout). Optional,
    /// default false: the configured start current throughout.
    #[serde(default)]
    pub adapt_tilt_start_current: bool,
}

/// Dynamic pressure feedback in the angular-space law (Align and Feed): the boom's and arm's
/// spool commands are reduced by `gain × HP(p_L) / 100 bar`, p_L the cylinder's load
/// pressure (cap force − rod force over the cap area, + extends) high-passed with
/// `highpass_s`. It acts like a valve's flow–pressure coefficient, which damps the mode of
/// boom, arm and piler riding on their oil columns (a pile hanging free has almost no other
/// damping, docs/robustness.md); the high-pass leaves the static load, and so the stiffness,
/// alone. A non-zero gain needs the pressure module's frames: the supervisor faults them
/// (`pressure_invalid`) when late, bad or frozen. The tilt has no transmitters (its feedback
/// did not help on the matrix).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PressureFeedbackConfig {
    /// Spool fraction per 100 bar of high-passed load pressure, boom (0 = off, 0..=5).
    pub boom_per_100bar: f64,
    /// Same, arm.
    pub arm_per_100bar: f64,
    /// Time constant of the high-pass, s (0.01..=10).
    pub highpass_s: f64,
}

impl Default for PressureFeedbackConfig {
    fn default() -> Self {
        Self {
            boom_per_100bar: 0.0,
            arm_per_100bar: 0.0,
            highpass_s: 0.3,
        }
    }
}

impl PressureFeedbackConfig {
    /// The setting measured on the robustness matrix (docs/robustness.md, "Pressure
    /// feedback"): boom 0.3 and arm 0.5 per 100 bar, high-pass 0.3 s.
    #[must_use]
    pub fn measured() -> Self {
        Self {
            boom_per_100bar: 0.3,
            arm_per_100bar: 0.5,
            highpass_s: 0.3,
        }
    }

    /// The gains per joint (boom, arm, tilt: none), spool fraction per 100 bar.
    #[must_use]
    pub fn gains_per_100bar(&self) -> [f64; 3] {
        [self.boom_per_100bar, self.arm_per_100bar, 0.0]
    }

    /// Whether any gain is on (the pressure frames are then needed).
    #[must_use]
    pub fn is_on(&self) -> bool {
        self.boom_per_100bar != 0.0 || self.arm_per_100bar != 0.0
    }
}

/// The far-setpoint bound of an engagement: if the first setpoint after an engagement (Align,
/// Feed, SemiAuto; a resumed stroke's re-alignment too) lies farther than this from the
/// measured posture on any joint, the engagement is refused (zero current, fault
/// `engagement_setpoint_jump`). Measured per joint in the joint angle its loop runs on, in
/// degrees: θ1 = φ1 (boom), the arm angle (θ2 in Align/Feed, φ2 in SemiAuto) and the pile
/// orientation θ (tilt: |θd − θ|, so the tilt bound is also the largest misalignment an
/// engagement starts from).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EngagementConfig {
    /// Boom: largest |θ1^d − θ1| of the first setpoint, degrees (0 < x ≤ 30).
    pub boom_max_step_deg: f64,
    /// Arm: largest |θ2^d − θ2| (or |φ2^d − φ2|) of the first setpoint, degrees (0 < x ≤ 30).
    pub arm_max_step_deg: f64,
    /// Tilt: largest |θd − θ| of the first setpoint, degrees (0 < x ≤ 45).
    pub tilt_max_step_deg: f64,
}

impl Default for EngagementConfig {
    fn default() -> Self {
        // The captured posture gives a zero step on boom and arm; 1° (≈ 0.1 m at P) leaves
        // room for sensor noise and for drift while a resumed stroke was held. The plant
        // starts within 2° of θd; 10° bounds the alignment an engagement may start with.
        Self {
            boom_max_step_deg: 1.0,
            arm_max_step_deg: 1.0,
            tilt_max_step_deg: 10.0,
        }
    }
}

fn default_settle_s() -> f64 {
    0.5
}

impl Default for ControllerConfig {
    fn default() -> Self {
        let polar = |r: f64, deg: f64| [r * deg.to_radians().cos(), r * deg.to_radians().sin()];
        let valve = |polarity| ValveConfig {
            q_nom_l_per_min: 90.0,
            q_nom_retract_l_per_min: None,
            dp_nom_bar: 35.0,
            dp_ff_bar: None,
            deadband_ma: 400.0,
            deadband_retract_ma: None,
            full_flow_ma: 1200.0,
            limit_ma: 1200.0,
            polarity,
            ramp_fraction: default_ramp_fraction(),
            dither_fraction: 0.0,
        };
        let pid = |kp: f64, ki_per_s: f64| PidConfig {
            kp,
            ki_per_s,
            kd_s: 0.0,
            tf_s: 0.05,
            u_max: 1.0,
        };
        Self {
            linkage: LinkageConfig {
                l1_m: 5.70,
                l2_m: 2.90,
            },
            joints: JointsConfig {
                boom: JointConfig {
                    pin_a_m: [0.40, -1.05],
                    pin_b_m: [2.70, -0.25],
                    sigma: None,
                    phi_min_deg: -25.0,
                    phi_max_deg: 60.0,
                    cylinder: CylinderConfig {
                        retracted_m: 1.93,
                        stroke_m: 1.58,
                        end_margin_m: 0.02,
                        bore_mm: 120.0,
                        rod_mm: 85.0,
                        count: 2,
                    },
                },
                arm: JointConfig {
                    pin_a_m: [-2.45, 0.80],
                    pin_b_m: polar(0.80, 166.0),
                    sigma: None,
                    phi_min_deg: -160.0,
                    phi_max_deg: -30.0,
                    cylinder: CylinderConfig {
                        retracted_m: 1.85,
                        stroke_m: 1.52,
                        end_margin_m: 0.02,
                        bore_mm: 135.0,
                        rod_mm: 95.0,
                        count: 1,
                    },
                },
                tilt: JointConfig {
                    pin_a_m: [-2.00, 0.35],
                    pin_b_m: polar(0.50, 15.0),
                    sigma: None,
                    phi_min_deg: -20.0,
                    phi_max_deg: 150.0,
                    cylinder: CylinderConfig {
                        retracted_m: 1.50,
                        stroke_m: 1.07,
                        end_margin_m: 0.02,
                        bore_mm: 115.0,
                        rod_mm: 80.0,
                        count: 1,
                    },
                },
            },
            valves: ValvesConfig {
                boom: valve(1),
                arm: valve(-1),
                tilt: valve(-1),
            },
            pid: PidSetConfig {
                angular: AngularLoopsConfig {
                    tilt_integrate: IntegrateWhen::Always,
                    tilt_ki_feeding_per_s: None,
                    boom: pid(20.0, 4.0),
                    arm: pid(10.0, 2.0),
                    tilt: pid(5.0, 1.0),
                },
                actuator: ActuatorLoopsConfig {
                    arm: pid(20.0, 4.0),
                    tilt: pid(15.0, 3.0),
                },
                depth_schedule: Vec::new(),
            },
            feed_forward: FeedForwardConfig {
                enabled: true,
                scale: unit_scale(),
            },
            feed: FeedConfig {
                d_dot_min_m_per_s: -0.1,
                d_dot_max_m_per_s: 0.1,
                max_stroke_m: 1.5,
                accel_m_per_s2: None,
                ramp_start_fraction: None,
                refusal: None,
                theta_d_max_deg: 20.0,
            },
            semi_auto: SemiAutoConfig::default(),
            reach: ReachConfig::default(),
            alignment: AlignmentConfig::default(),
            pressure_feedback: PressureFeedbackConfig::default(),
            engagement: EngagementConfig::default(),
            max_dt_s: default_max_dt_s(),
        }
    }
}

fn default_max_dt_s() -> f64 {
    0.1
}

fn default_ramp_fraction() -> f64 {
    0.02
}

impl Default for SemiAutoConfig {
    fn default() -> Self {
        Self {
            boom_lever_gain: 0.5,
        }
    }
}

impl Default for ReachConfig {
    fn default() -> Self {
        Self {
            stretch_margin: 0.01,
            branch_margin: 0.05,
            branch_lookahead_m: 0.1,
        }
    }
}

impl Default for AlignmentConfig {
    fn default() -> Self {
        Self {
            tol_deg: 0.2,
            hold_tol_deg: 0.5,
            settle_s: default_settle_s(),
            adapt_tilt_start_current: false,
        }
    }
}

use crate::validate::check_f64 as check;

impl JointConfig {
    /// Builds the joint transform; `key` is the config path of this joint.
    pub(crate) fn transform(&self, key: &str) -> Result<JointTransform, ConfigError> {
        let side = match self.sigma {
            None => None,
            Some(1) => Some(PinSide::Positive),
            Some(-1) => Some(PinSide::Negative),
            Some(other) => {
                return Err(ConfigError::OutOfRange {
                    key: format!("{key}.sigma"),
                    value: f64::from(other),
                    allowed: "+1 or -1 (or absent for automatic)".to_owned(),
                });
            }
        };
        CylinderJoint::from_pins_m(
            self.pin_a_m,
            self.pin_b_m,
            side,
            self.phi_min_deg.to_radians(),
            self.phi_max_deg.to_radians(),
        )
        .map(JointTransform::Direct)
        .map_err(|e| ConfigError::Inconsistent {
            key: key.to_owned(),
            reason: e.to_string(),
        })
    }

    fn validate(&self, key: &str) -> Result<(), ConfigError> {
        for (i, v) in self.pin_a_m.iter().chain(self.pin_b_m.iter()).enumerate() {
            let name = if i < 2 { "pin_a_m" } else { "pin_b_m" };
            check(&format!("{key}.{name}"), *v, -20.0, 20.0, false)?;
        }
        check(
            &format!("{key}.phi_min_deg"),
            self.phi_min_deg,
            -360.0,
            360.0,
            false,
        )?;
        check(
            &format!("{key}.phi_max_deg"),
            self.phi_max_deg,
            self.phi_min_deg,
            self.phi_min_deg + 180.0,
            true,
        )?;
        let c = &self.cylinder;
        let ck = format!("{key}.cylinder");
        check(&format!("{ck}.retracted_m"), c.retracted_m, 0.0, 20.0, true)?;
        check(&format!("{ck}.stroke_m"), c.stroke_m, 0.0, 20.0, true)?;
        check(
            &format!("{ck}.end_margin_m"),
            c.end_margin_m,
            0.0,
            0.25 * c.stroke_m,
            false,
        )?;
        check(&format!("{ck}.bore_mm"), c.bore_mm, 0.0, 1000.0, true)?;
        check(&format!("{ck}.rod_mm"), c.rod_mm, 0.0, c.bore_mm, false)?;
        if c.rod_mm >= c.bore_mm {
            return Err(ConfigError::OutOfRange {
                key: format!("{ck}.rod_mm"),
                value: c.rod_mm,
                allowed: format!("[0, {}) (less than the bore)", c.bore_mm),
            });
        }
        check(&format!("{ck}.count"), f64::from(c.count), 1.0, 8.0, false)?;
        let t = self.transform(key)?;
        // The working range must fit inside the cylinder's physical stroke.
        let (lo, hi) = t.range_rad();
        let (za, zb) = match (t.length_m(lo), t.length_m(hi)) {
            (Ok(a), Ok(b)) => (a.min(b), a.max(b)),
            _ => {
                return Err(ConfigError::Inconsistent {
                    key: key.to_owned(),
                    reason: "cylinder length not computable over the working range".to_owned(),
                });
            }
        };
        let z_max = c.retracted_m + c.stroke_m;
        if za < c.retracted_m || zb > z_max {
            return Err(ConfigError::Inconsistent {
                key: ck,
                reason: format!(
                    "working range needs z = {za:.4}..{zb:.4} m but the cylinder spans {:.4}..{z_max:.4} m",
                    c.retracted_m
                ),
            });
        }
        Ok(())
    }
}

impl ValveConfig {
    /// The mean of the two directions' start currents, mA (what an online estimate of one
    /// start current per valve starts from).
    #[must_use]
    pub fn mean_deadband_ma(&self) -> f64 {
        let [extend, retract] = self.deadbands_ma();
        0.5 * (extend + retract)
    }

    /// The start currents `[extend, retract]` (a positive, a negative coil current), mA.
    ///
    /// ```
    /// # use sheetpiler_core::config::ControllerConfig;
    /// let mut v = ControllerConfig::default().valves.arm;
    /// assert_eq!(v.deadbands_ma(), [400.0, 400.0]);
    /// v.deadband_retract_ma = Some(430.0);
    /// assert_eq!(v.deadbands_ma(), [400.0, 430.0]);
    /// ```
    #[must_use]
    pub fn deadbands_ma(&self) -> [f64; 2] {
        [
            self.deadband_ma,
            self.deadband_retract_ma.unwrap_or(self.deadband_ma),
        ]
    }

    /// The rated flows per edge `[extend, retract]` at full spool and `dp_nom_bar`, L/min.
    ///
    /// ```
    /// # use sheetpiler_core::config::ControllerConfig;
    /// let mut v = ControllerConfig::default().valves.boom;
    /// assert_eq!(v.rated_flows_l_per_min(), [90.0, 90.0]);
    /// v.q_nom_retract_l_per_min = Some(80.0);
    /// assert_eq!(v.rated_flows_l_per_min(), [90.0, 80.0]);
    /// ```
    #[must_use]
    pub fn rated_flows_l_per_min(&self) -> [f64; 2] {
        [
            self.q_nom_l_per_min,
            self.q_nom_retract_l_per_min.unwrap_or(self.q_nom_l_per_min),
        ]
    }

    fn validate(&self, key: &str) -> Result<(), ConfigError> {
        check(
            &format!("{key}.q_nom_l_per_min"),
            self.q_nom_l_per_min,
            0.0,
            2000.0,
            true,
        )?;
        if let Some(q) = self.q_nom_retract_l_per_min {
            check(
                &format!("{key}.q_nom_retract_l_per_min"),
                q,
                0.0,
                2000.0,
                true,
            )?;
        }
        check(
            &format!("{key}.dp_nom_bar"),
            self.dp_nom_bar,
            0.0,
            500.0,
            true,
        )?;
        if let Some(dp) = self.dp_ff_bar {
            check(&format!("{key}.dp_ff_bar"), dp, 0.0, 500.0, true)?;
        }
        check(
            &format!("{key}.full_flow_ma"),
            self.full_flow_ma,
            0.0,
            5000.0,
            true,
        )?;
        check(
            &format!("{key}.deadband_ma"),
            self.deadband_ma,
            0.0,
            self.full_flow_ma,
            false,
        )?;
        if self.deadband_ma >= self.full_flow_ma {
            return Err(ConfigError::OutOfRange {
                key: format!("{key}.deadband_ma"),
                value: self.deadband_ma,
                allowed: format!("[0, {}) (below full_flow_ma)", self.full_flow_ma),
            });
        }
        if let Some(retract) = self.deadband_retract_ma
            && !(retract.is_finite() && retract >= 0.0 && retract < self.full_flow_ma)
        {
            return Err(ConfigError::OutOfRange {
                key: format!("{key}.deadband_retract_ma"),
                value: retract,
                allowed: format!("[0, {}) (below full_flow_ma)", self.full_flow_ma),
            });
        }
        check(
            &format!("{key}.limit_ma"),
            self.limit_ma,
            self.deadband_ma
                .max(self.deadband_retract_ma.unwrap_or(0.0)),
            5000.0,
            true,
        )?;
        if self.polarity != 1 && self.polarity != -1 {
            return Err(ConfigError::OutOfRange {
                key: format!("{key}.polarity"),
                value: f64::from(self.polarity),
                allowed: "+1 or -1".to_owned(),
            });
        }
        check(
            &format!("{key}.ramp_fraction"),
            self.ramp_fraction,
            0.0,
            0.2,
            false,
        )?;
        check(
            &format!("{key}.dither_fraction"),
            self.dither_fraction,
            0.0,
            0.05,
            false,
        )
    }
}

impl PidConfig {
    fn validate(&self, key: &str) -> Result<(), ConfigError> {
        check(&format!("{key}.kp"), self.kp, 0.0, 1e4, false)?;
        check(&format!("{key}.ki_per_s"), self.ki_per_s, 0.0, 1e4, false)?;
        check(&format!("{key}.kd_s"), self.kd_s, 0.0, 1e4, false)?;
        check(&format!("{key}.tf_s"), self.tf_s, 0.0, 10.0, true)?;
        check(&format!("{key}.u_max"), self.u_max, 0.0, 1.0, true)
    }
}

impl ControllerConfig {
    /// Checks every value and the geometry (pin angles in (0, π) over each working range,
    /// working ranges inside the cylinder strokes). The error names the key path and the
    /// allowed range.
    ///
    /// ```
    /// use sheetpiler_core::config::ControllerConfig;
    /// let mut cfg = ControllerConfig::default();
    /// assert!(cfg.validate().is_ok());
    /// cfg.joints.boom.phi_max_deg = 170.0;
    /// let msg = cfg.validate().unwrap_err().to_string();
    /// assert!(msg.contains("joints.boom"));
    /// ```
    pub fn validate(&self) -> Result<(), ConfigError> {
        check("linkage.l1_m", self.linkage.l1_m, 0.0, 50.0, true)?;
        check("linkage.l2_m", self.linkage.l2_m, 0.0, 50.0, true)?;
        self.joints.boom.validate("joints.boom")?;
        self.joints.arm.validate("joints.arm")?;
        self.joints.tilt.validate("joints.tilt")?;
        self.valves.boom.validate("valves.boom")?;
        self.valves.arm.validate("valves.arm")?;
        self.valves.tilt.validate("valves.tilt")?;
        self.pid.angular.boom.validate("pid.angular.boom")?;
        self.pid.angular.arm.validate("pid.angular.arm")?;
        self.pid.angular.tilt.validate("pid.angular.tilt")?;
        if let Some(ki) = self.pid.angular.tilt_ki_feeding_per_s {
            check("pid.angular.tilt_ki_feeding_per_s", ki, 0.0, 1e4, false)?;
        }
        self.pid.actuator.arm.validate("pid.actuator.arm")?;
        self.pid.actuator.tilt.validate("pid.actuator.tilt")?;
        let mut prev_depth = f64::NEG_INFINITY;
        for (i, p) in self.pid.depth_schedule.iter().enumerate() {
            let key = format!("pid.depth_schedule[{i}]");
            check(&format!("{key}.depth_m"), p.depth_m, 0.0, 100.0, false)?;
            if p.depth_m <= prev_depth {
                return Err(ConfigError::Inconsistent {
                    key: format!("{key}.depth_m"),
                    reason: "depths must be strictly increasing".to_owned(),
                });
            }
            prev_depth = p.depth_m;
            check(&format!("{key}.scale"), p.scale, 0.0, 10.0, true)?;
        }
        let f = &self.feed;
        check(
            "feed.d_dot_max_m_per_s",
            f.d_dot_max_m_per_s,
            0.0,
            1.0,
            true,
        )?;
        check(
            "feed.d_dot_min_m_per_s",
            f.d_dot_min_m_per_s,
            -1.0,
            0.0,
            false,
        )?;
        check("feed.max_stroke_m", f.max_stroke_m, 0.0, 20.0, true)?;
        check("feed.theta_d_max_deg", f.theta_d_max_deg, 0.0, 45.0, false)?;
        if let Some(a) = f.accel_m_per_s2 {
            check("feed.accel_m_per_s2", a, 0.0, 100.0, true)?;
        }
        if let Some(f0) = f.ramp_start_fraction {
            check("feed.ramp_start_fraction", f0, 0.0, 1.0, false)?;
        }
        if let Some(r) = f.refusal {
            check("feed.refusal.lead_m", r.lead_m, 0.0, 2.0, true)?;
            check(
                "feed.refusal.speed_fraction",
                r.speed_fraction,
                0.0,
                1.0,
                true,
            )?;
            check("feed.refusal.time_s", r.time_s, 0.0, 60.0, true)?;
        }
        for (name, &k) in ["boom", "arm", "tilt"].iter().zip(&self.feed_forward.scale) {
            check(&format!("feed_forward.scale.{name}"), k, 0.0, 2.0, false)?;
        }
        check(
            "semi_auto.boom_lever_gain",
            self.semi_auto.boom_lever_gain,
            0.0,
            1.0,
            false,
        )?;
        let r = &self.reach;
        check("reach.stretch_margin", r.stretch_margin, 0.0, 0.5, false)?;
        check("reach.branch_margin", r.branch_margin, 0.0, 0.5, false)?;
        check(
            "reach.branch_lookahead_m",
            r.branch_lookahead_m,
            0.0,
            5.0,
            false,
        )?;
        let a = &self.alignment;
        check("alignment.tol_deg", a.tol_deg, 0.0, 10.0, true)?;
        check(
            "alignment.hold_tol_deg",
            a.hold_tol_deg,
            a.tol_deg,
            20.0,
            false,
        )?;
        check("alignment.settle_s", a.settle_s, 0.0, 30.0, false)?;
        let pf = &self.pressure_feedback;
        for (key, gain) in [
            ("boom_per_100bar", pf.boom_per_100bar),
            ("arm_per_100bar", pf.arm_per_100bar),
        ] {
            check(&format!("pressure_feedback.{key}"), gain, 0.0, 5.0, false)?;
        }
        check(
            "pressure_feedback.highpass_s",
            pf.highpass_s,
            0.01,
            10.0,
            false,
        )?;
        let e = &self.engagement;
        check(
            "engagement.boom_max_step_deg",
            e.boom_max_step_deg,
            0.0,
            30.0,
            true,
        )?;
        check(
            "engagement.arm_max_step_deg",
            e.arm_max_step_deg,
            0.0,
            30.0,
            true,
        )?;
        check(
            "engagement.tilt_max_step_deg",
            e.tilt_max_step_deg,
            0.0,
            45.0,
            true,
        )?;
        check("max_dt_s", self.max_dt_s, 0.0, 1.0, true)
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact limits and zeros are the point of these checks
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_round_trips_through_toml() {
        let cfg = ControllerConfig::default();
        cfg.validate().unwrap();
        let text = toml::to_string(&cfg).unwrap();
        let back: ControllerConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, cfg);
    }

    #[test]
    fn tuning_sections_are_optional_geometry_is_not() {
        let full = toml::to_string(&ControllerConfig::default()).unwrap();
        let mut v: toml::Table = toml::from_str(&full).unwrap();
        for key in ["reach", "alignment", "semi_auto", "max_dt_s"] {
            v.remove(key);
        }
        let back: ControllerConfig = toml::from_str(&toml::to_string(&v).unwrap()).unwrap();
        assert_eq!(back, ControllerConfig::default());
        v.remove("joints");
        assert!(toml::from_str::<ControllerConfig>(&toml::to_string(&v).unwrap()).is_err());
    }

    #[test]
    fn the_engagement_bound_is_required_and_range_checked() {
        let full = toml::to_string(&ControllerConfig::default()).unwrap();
        let mut v: toml::Table = toml::from_str(&full).unwrap();
        v.remove("engagement");
        assert!(toml::from_str::<ControllerConfig>(&toml::to_string(&v).unwrap()).is_err());
        type Breaker = fn(&mut EngagementConfig);
        let bad: [(&str, Breaker); 4] = [
            ("engagement.boom_max_step_deg", |e| {
                e.boom_max_step_deg = 0.0
            }),
            ("engagement.arm_max_step_deg", |e| e.arm_max_step_deg = 31.0),
            ("engagement.tilt_max_step_deg", |e| {
                e.tilt_max_step_deg = f64::NAN;
            }),
            ("engagement.tilt_max_step_deg", |e| {
                e.tilt_max_step_deg = 46.0
            }),
        ];
        for (key, f) in bad {
            let mut cfg = ControllerConfig::default();
            f(&mut cfg.engagement);
            let e = cfg.validate().unwrap_err().to_string();
            assert!(e.contains(key), "{e}");
        }
    }

    #[test]
    fn unknown_keys_are_rejected() {
        let mut text = toml::to_string(&ControllerConfig::default()).unwrap();
        text.push_str("\n[extra]\nx = 1\n");
        assert!(toml::from_str::<ControllerConfig>(&text).is_err());
    }

    #[test]
    fn errors_name_the_key_path_and_range() {
        let mut cfg = ControllerConfig::default();
        cfg.valves.arm.polarity = 0;
        let e = cfg.validate().unwrap_err().to_string();
        assert!(
            e.contains("valves.arm.polarity") && e.contains("+1 or -1"),
            "{e}"
        );

        let mut cfg = ControllerConfig::default();
        cfg.pid.angular.tilt.tf_s = f64::NAN;
        let e = cfg.validate().unwrap_err().to_string();
        assert!(e.contains("pid.angular.tilt.tf_s"), "{e}");

        let mut cfg = ControllerConfig::default();
        cfg.pid.angular.tilt_ki_feeding_per_s = Some(-1.0);
        let e = cfg.validate().unwrap_err().to_string();
        assert!(e.contains("pid.angular.tilt_ki_feeding_per_s"), "{e}");

        for bad in [-0.1, 1.5, f64::NAN] {
            let mut cfg = ControllerConfig::default();
            cfg.feed.ramp_start_fraction = Some(bad);
            let e = cfg.validate().unwrap_err().to_string();
            assert!(e.contains("feed.ramp_start_fraction"), "{e}");
        }

        // The refusal criterion, key by key: each bad value names its key.
        let good = RefusalConfig {
            lead_m: 0.06,
            speed_fraction: 0.25,
            time_s: 0.5,
        };
        let bad_ones = [
            (
                "feed.refusal.lead_m",
                RefusalConfig {
                    lead_m: 0.0,
                    ..good
                },
            ),
            (
                "feed.refusal.lead_m",
                RefusalConfig {
                    lead_m: f64::NAN,
                    ..good
                },
            ),
            (
                "feed.refusal.speed_fraction",
                RefusalConfig {
                    speed_fraction: 1.5,
                    ..good
                },
            ),
            (
                "feed.refusal.speed_fraction",
                RefusalConfig {
                    speed_fraction: 0.0,
                    ..good
                },
            ),
            (
                "feed.refusal.time_s",
                RefusalConfig {
                    time_s: -1.0,
                    ..good
                },
            ),
            (
                "feed.refusal.time_s",
                RefusalConfig {
                    time_s: f64::INFINITY,
                    ..good
                },
            ),
        ];
        for (key, bad) in bad_ones {
            let mut cfg = ControllerConfig::default();
            cfg.feed.refusal = Some(bad);
            let e = cfg.validate().unwrap_err().to_string();
            assert!(e.contains(key), "{key}: {e}");
        }
        let mut cfg = ControllerConfig::default();
        cfg.feed.refusal = Some(good);
        assert!(cfg.validate().is_ok());

        // The boom range through the pins' dead centre (φ − γ = π at about 116°).
        let mut cfg = ControllerConfig::default();
        cfg.joints.boom.phi_max_deg = 120.0;
        let e = cfg.validate().unwrap_err().to_string();
        assert!(e.contains("joints.boom") && e.contains("pin angle"), "{e}");

        // A stroke too short for the working range.
        let mut cfg = ControllerConfig::default();
        cfg.joints.arm.cylinder.stroke_m = 1.0;
        let e = cfg.validate().unwrap_err().to_string();
        assert!(e.contains("joints.arm.cylinder"), "{e}");

        let mut cfg = ControllerConfig::default();
        cfg.joints.tilt.sigma = Some(2);
        let e = cfg.validate().unwrap_err().to_string();
        assert!(e.contains("joints.tilt.sigma"), "{e}");
    }

    #[test]
    fn the_feed_forward_scale_defaults_to_one_and_is_bounded_per_joint() {
        let cfg: FeedForwardConfig = toml::from_str("enabled = true").unwrap();
        assert_eq!(cfg.scale, [1.0; 3]);
        for bad in [-0.1, 2.5, f64::NAN] {
            let mut cfg = ControllerConfig::default();
            cfg.feed_forward.scale[1] = bad;
            let e = cfg.validate().unwrap_err().to_string();
            assert!(e.contains("feed_forward.scale.arm"), "{bad}: {e}");
        }
    }
}
