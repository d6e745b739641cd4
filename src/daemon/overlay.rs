//! The calibration overlay: what commissioning measured on this machine (each valve's start
//! current per direction, its speed gain, their uncertainties), written as TOML by
//! `sheetpilerd calibrate valves` and loaded by the daemon on top of its configuration.
//!
//! Why a file of its own: the configuration says what the machine is meant to be (the data
//! sheet: 400 mA for every valve), the overlay what this machine measured. A start current a
//! few percent off stalls the feed (issue 10), and the figures belong to one machine: the
//! overlay names the machine (`[j1939]` `unit_number` and `serial_number` of the config it
//! was measured with) and the daemon refuses it on any other (exit 78, both values named).
//!
//! Where it is: `[commissioning] overlay` in the configuration, else `calibration.toml` in
//! `$STATE_DIRECTORY` (systemd's `StateDirectory=`, where the pile log goes). A configured
//! path that does not exist is an error (a typo must not silently drop the calibration); the
//! default path may be absent (an uncommissioned machine runs on the data sheet, and the log
//! says so).
//!
//! What it changes: each measured direction's start current, `controller.valves.<valve>.
//! deadband_ma` (extend, a positive coil current) and `deadband_retract_ma` (retract); a
//! direction it has no fit for keeps the configured figure; and each zeroed sensor's offset,
//! `calibration.<sensor>.offset` (`calibrate sensors`); and each fitted joint's pins,
//! `controller.joints.<joint>.pin_a_m` and `pin_b_m` (`calibrate linkage`, refused more than
//! 50 mm from the configured pins); and each direction's flow gain from the chamber pressures
//! as that direction's rated flow, `q_nom_l_per_min` (extend) and `q_nom_retract_l_per_min`:
//! the gain times the span from the direction's start current to full flow (refused outside
//! 0.5–2 × the configured rating). The speed gains are reported for the technician, not
//! applied (they depend on the load). Each `calibrate` step replaces its own section
//! of an existing overlay of the same machine and keeps the others.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::config::{ConfigError, DaemonConfig};
use crate::core::linkage::LinkageFit;
use crate::core::per_joint::PerJoint;
use crate::core::sensor_zero::{SENSOR_NAMES, ZeroFit, is_inclinometer};
use crate::core::validate::{ConfigError as Refused, check_f64};
use crate::core::valve_id::ValveFit;

/// The overlay's file name in the state directory.
pub const FILE_NAME: &str = "calibration.toml";

/// The layout version this daemon reads.
pub const FORMAT: u32 = 1;

/// The least and the most a measured flow gain may rate a valve edge at, relative to the
/// configured rated flow: beyond, the gain says more about the supply pressure or a
/// transmitter than about the valve (the plant's variants span 0.8–1.2).
pub const MIN_FLOW_RATIO: f64 = 0.5;
/// See [`MIN_FLOW_RATIO`].
pub const MAX_FLOW_RATIO: f64 = 2.0;

/// The rated flow (at full current and the nominal drop, L/min) a flow gain per mA gives a
/// valve edge whose flow starts at `start_ma` and is full at `full_flow_ma`.
#[must_use]
pub fn rated_flow_l_per_min(gain_l_per_min_per_ma: f64, start_ma: f64, full_flow_ma: f64) -> f64 {
    gain_l_per_min_per_ma * (full_flow_ma - start_ma)
}

/// The machine an overlay was measured on, as its configuration names it (`[j1939]`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MachineIdentity {
    /// `[j1939] unit_number`: the machine.
    pub unit_number: String,
    /// `[j1939] serial_number`: this controller unit.
    pub serial_number: String,
}

impl MachineIdentity {
    /// The identity the configuration gives.
    #[must_use]
    pub fn of(config: &DaemonConfig) -> Self {
        Self {
            unit_number: config.j1939.unit_number.clone(),
            serial_number: config.j1939.serial_number.clone(),
        }
    }
}

/// One valve section in one direction, as identified.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DirectionFit {
    /// Coil current where flow starts, mA (magnitude).
    pub start_current_ma: f64,
    /// Half the bracket between the last still step and the first moving one, mA: the start
    /// current lies within ± this (plus what leakage hides).
    pub uncertainty_ma: f64,
    /// Cylinder speed per mA above the start current, mm/s per mA; absent when the moving
    /// steps did not lie on a rising line.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_gain_mm_per_s_per_ma: Option<f64>,
    /// RMS residual of the gain's fit, mm/s.
    pub residual_mm_per_s: f64,
    /// Moving steps fitted.
    pub points: u32,
    /// Flow per edge at the nominal pressure drop per mA above the start current, from the
    /// chamber pressures' flow balance, L/min per mA; absent without pressures (the tilt, or
    /// no `[commissioning] supply_bar`) or when the balance did not fit. The daemon rates
    /// the direction's edge with it (`q_nom_l_per_min` or `q_nom_retract_l_per_min`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flow_gain_l_per_min_per_ma: Option<f64>,
    /// The flow balance's residual relative to the flow (0..1), with the gain.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flow_residual: Option<f64>,
}

impl DirectionFit {
    /// The overlay's record of one identification.
    #[must_use]
    pub fn from_fit(fit: &ValveFit) -> Self {
        Self {
            start_current_ma: fit.start_current_ma,
            uncertainty_ma: 0.5 * (fit.bracket_ma.1 - fit.bracket_ma.0).abs(),
            speed_gain_mm_per_s_per_ma: fit.gain_m_per_s_per_ma.map(|g| g * 1e3),
            residual_mm_per_s: fit.residual_m_per_s * 1e3,
            points: u32::try_from(fit.points).unwrap_or(u32::MAX),
            flow_gain_l_per_min_per_ma: fit.flow.ok().map(|f| f.gain_l_per_min_per_ma),
            flow_residual: fit.flow.ok().map(|f| f.relative_residual),
        }
    }
}

/// Both directions of one valve; a direction whose identification failed is absent.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ValveDirections {
    /// Positive current: the cylinder extends.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub extend: Option<DirectionFit>,
    /// Negative current: the cylinder retracts.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub retract: Option<DirectionFit>,
}

impl ValveDirections {
    /// The measured start currents, `[extend, retract]`, mA (`None`: not identified).
    #[must_use]
    pub fn start_currents_ma(&self) -> [Option<f64>; 2] {
        [&self.extend, &self.retract].map(|d| d.as_ref().map(|d| d.start_current_ma))
    }
}

/// The three valves.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OverlayValves {
    /// Boom valve.
    #[serde(default)]
    pub boom: ValveDirections,
    /// Arm valve.
    #[serde(default)]
    pub arm: ValveDirections,
    /// Piler tilt valve.
    #[serde(default)]
    pub tilt: ValveDirections,
}

/// One sensor's offset, as zeroed (`calibrate sensors`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorOffset {
    /// The offset the daemon adds (`calibration.<sensor>.offset`): degrees for an
    /// inclinometer, mm for a stroke sensor.
    pub offset: f64,
    /// Standard error of the averaged reading (same unit): what the averaging leaves, not the
    /// reference's own accuracy.
    pub std_error: f64,
    /// Max − min of the readings over the window (same unit).
    pub spread: f64,
    /// The rise of the line fitted through the readings over the window (same unit).
    pub drift: f64,
    /// Readings averaged.
    pub samples: u32,
}

impl SensorOffset {
    /// The overlay's record of one zeroing.
    #[must_use]
    pub const fn from_fit(fit: &ZeroFit) -> Self {
        Self {
            offset: fit.offset,
            std_error: fit.std_error,
            spread: fit.spread,
            drift: fit.drift,
            samples: fit.samples,
        }
    }
}

/// The six sensors' offsets; a sensor not zeroed is absent (its configured offset stays).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OverlaySensors {
    /// Boom inclinometer, degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub boom_incl: Option<SensorOffset>,
    /// Arm inclinometer, degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arm_incl: Option<SensorOffset>,
    /// Piler inclinometer, degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub piler_incl: Option<SensorOffset>,
    /// Boom stroke sensor, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub boom_stroke: Option<SensorOffset>,
    /// Arm stroke sensor, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arm_stroke: Option<SensorOffset>,
    /// Tilt stroke sensor, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tilt_stroke: Option<SensorOffset>,
}

impl OverlaySensors {
    /// The six, in [`crate::core::sensor_zero::SENSOR_NAMES`] order.
    #[must_use]
    pub const fn as_array(&self) -> [&Option<SensorOffset>; 6] {
        [
            &self.boom_incl,
            &self.arm_incl,
            &self.piler_incl,
            &self.boom_stroke,
            &self.arm_stroke,
            &self.tilt_stroke,
        ]
    }

    /// From a zeroing's results (a sensor without a fit is absent).
    #[must_use]
    pub fn from_results<E>(results: &[Result<ZeroFit, E>; 6]) -> Self {
        let f = |i: usize| {
            results
                .get(i)
                .and_then(|r| r.as_ref().ok())
                .map(SensorOffset::from_fit)
        };
        Self {
            boom_incl: f(0),
            arm_incl: f(1),
            piler_incl: f(2),
            boom_stroke: f(3),
            arm_stroke: f(4),
            tilt_stroke: f(5),
        }
    }
}

/// One joint's pins as fitted (`calibrate linkage`): they replace `joints.<joint>.pin_a_m`
/// and `pin_b_m`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointPins {
    /// Pin A on the proximal element (proximal frame, from the joint axis), m.
    pub pin_a_m: [f64; 2],
    /// Pin B on the distal element (distal frame), m.
    pub pin_b_m: [f64; 2],
    /// Standard error of pin A's position, mm.
    pub pin_a_std_error_mm: f64,
    /// Standard error of pin B's position, mm.
    pub pin_b_std_error_mm: f64,
    /// RMS length residual of the fit, mm.
    pub rms_residual_mm: f64,
    /// Largest length residual, mm.
    pub max_residual_mm: f64,
    /// The joint angles swept, degrees (lowest, highest).
    pub swept_deg: [f64; 2],
    /// Samples fitted.
    pub samples: usize,
}

impl JointPins {
    /// The overlay's record of one fit.
    #[must_use]
    pub fn from_fit(fit: &LinkageFit) -> Self {
        Self {
            pin_a_m: fit.pin_a_m,
            pin_b_m: fit.pin_b_m,
            pin_a_std_error_mm: fit.pin_a_std_error_m * 1e3,
            pin_b_std_error_mm: fit.pin_b_std_error_m * 1e3,
            rms_residual_mm: fit.rms_residual_m * 1e3,
            max_residual_mm: fit.max_residual_m * 1e3,
            swept_deg: [fit.swept_rad.0.to_degrees(), fit.swept_rad.1.to_degrees()],
            samples: fit.samples,
        }
    }
}

/// The joints' fitted pins; a joint not fitted is absent (its configured pins stay).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OverlayLinkage {
    /// Boom joint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub boom: Option<JointPins>,
    /// Arm joint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arm: Option<JointPins>,
    /// Piler tilt joint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tilt: Option<JointPins>,
}

/// Largest distance a fitted pin may lie from the configured one, m: beyond it the drawing,
/// the sweep or a sensor is wrong, not the brackets' tolerance.
pub const MAX_PIN_MOVE_M: f64 = 0.05;

impl OverlayLinkage {
    /// From each joint's fit (boom, arm, tilt; a joint without a fit is absent).
    #[must_use]
    pub fn from_fits<E>(fits: &[Option<Result<LinkageFit, E>>; 3]) -> Self {
        let f = |i: usize| {
            fits.get(i)
                .and_then(Option::as_ref)
                .and_then(|r| r.as_ref().ok())
                .map(JointPins::from_fit)
        };
        Self {
            boom: f(0),
            arm: f(1),
            tilt: f(2),
        }
    }

    /// The three, boom, arm, tilt.
    #[must_use]
    pub const fn as_array(&self) -> [&Option<JointPins>; 3] {
        [&self.boom, &self.arm, &self.tilt]
    }
}

/// The whole overlay file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationOverlay {
    /// Layout version ([`FORMAT`]).
    pub format: u32,
    /// When it was measured, UTC (RFC 3339).
    pub created: String,
    /// What measured it (the command, the bus or the plant model).
    pub source: String,
    /// The machine it belongs to.
    pub machine: MachineIdentity,
    /// What was identified, per valve and direction.
    #[serde(default)]
    pub valves: OverlayValves,
    /// The sensors' offsets (`calibrate sensors`).
    #[serde(default)]
    pub sensors: OverlaySensors,
    /// The joints' fitted pins (`calibrate linkage`).
    #[serde(default)]
    pub linkage: OverlayLinkage,
}

/// One valve's start currents on loading an overlay: its name, the configured `[extend,
/// retract]` and the measured ones that replaced them (`None`: not measured, kept), mA.
pub type ValveChange = (&'static str, [f64; 2], [Option<f64>; 2]);

/// What loading an overlay did, for the log.
#[derive(Debug, Clone, PartialEq)]
pub struct Applied {
    /// The file.
    pub path: PathBuf,
    /// When it was measured.
    pub created: String,
    /// Per valve (boom, arm, tilt): the name, the configured start currents `[extend,
    /// retract]` and the measured ones that replaced them (`None`: not measured, kept), mA.
    pub deadband_ma: [ValveChange; 3],
    /// Per valve: the name, the configured rated flows `[extend, retract]` and the ones the
    /// measured flow gains gave (`None`: no flow gain, kept), L/min.
    pub rated_flow_l_per_min: [ValveChange; 3],
    /// Per sensor (in [`crate::core::sensor_zero::SENSOR_NAMES`] order): the configured
    /// offset and the zeroed one that replaced it (`None`: not zeroed, kept).
    pub offsets: [(f64, Option<f64>); 6],
    /// Per joint (boom, arm, tilt): how far the fitted pins A and B lie from the configured
    /// ones, mm (`None`: not fitted, kept).
    pub pins_moved_mm: [Option<[f64; 2]>; 3],
}

impl Applied {
    /// One line for the log and `check-config`: each valve's start currents and rated flows before
    /// and after, the zeroed sensors and the fitted pins.
    #[must_use]
    pub fn summary(&self) -> String {
        let mut parts = self.valve_parts();
        for (i, (name, (before, after))) in SENSOR_NAMES.iter().zip(self.offsets).enumerate() {
            if let Some(after) = after {
                let unit = if is_inclinometer(i) { "°" } else { " mm" };
                parts.push(format!("{name} offset {before:.3} → {after:.3}{unit}"));
            }
        }
        for (name, moved) in ["boom", "arm", "tilt"].iter().zip(self.pins_moved_mm) {
            if let Some([a, b]) = moved {
                parts.push(format!(
                    "{name} pins fitted (A moved {a:.1} mm, B {b:.1} mm)"
                ));
            }
        }
        parts.join(", ")
    }

    /// The valves' share of [`Applied::summary`]: what `calibrate valves` changes.
    #[must_use]
    pub fn valve_summary(&self) -> String {
        self.valve_parts().join(", ")
    }

    fn valve_parts(&self) -> Vec<String> {
        let mut parts: Vec<String> = self
            .deadband_ma
            .iter()
            .map(|(name, [be, br], after)| match after {
                [None, None] => format!("{name} {be:.1}/{br:.1} mA (not measured)"),
                [ae, ar] => format!(
                    "{name} {be:.1}/{br:.1} → {:.1}/{:.1} mA",
                    ae.unwrap_or(*be),
                    ar.unwrap_or(*br)
                ),
            })
            .collect();
        parts.push("(start currents extend/retract)".into());
        for (name, [be, br], after) in &self.rated_flow_l_per_min {
            if let [Some(_), _] | [_, Some(_)] = after {
                parts.push(format!(
                    "{name} rated flow {be:.1}/{br:.1} → {:.1}/{:.1} L/min",
                    after[0].unwrap_or(*be),
                    after[1].unwrap_or(*br)
                ));
            }
        }
        parts
    }
}

impl CalibrationOverlay {
    /// An overlay of identification results (`fits` per valve, extend then retract; a failed
    /// direction is left out).
    #[must_use]
    pub fn from_fits<E>(
        machine: MachineIdentity,
        source: String,
        created: String,
        fits: &PerJoint<[Result<ValveFit, E>; 2]>,
    ) -> Self {
        let directions = |[extend, retract]: &[Result<ValveFit, E>; 2]| ValveDirections {
            extend: extend.as_ref().ok().map(DirectionFit::from_fit),
            retract: retract.as_ref().ok().map(DirectionFit::from_fit),
        };
        Self {
            format: FORMAT,
            created,
            source,
            machine,
            valves: OverlayValves {
                boom: directions(&fits.boom),
                arm: directions(&fits.arm),
                tilt: directions(&fits.piler),
            },
            sensors: OverlaySensors::default(),
            linkage: OverlayLinkage::default(),
        }
    }

    /// The file's text: a comment saying what it is, then the TOML.
    ///
    /// # Errors
    /// Only if serialisation failed (it cannot for these types).
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        Ok(format!(
            "# sheetpiler calibration overlay: measured on the machine below, loaded by sheetpilerd\n\
             # on top of its configuration (controller.valves.<valve>.deadband_ma = extend's\n\
             # start_current_ma, deadband_retract_ma = retract's; q_nom_l_per_min and q_nom_retract_l_per_min =\n\
             # flow_gain_l_per_min_per_ma × (full_flow_ma − start_current_ma); calibration.<sensor>.offset = [sensors]'s offset;\n\
             # controller.joints.<joint>.pin_a_m, pin_b_m = [linkage]'s).\n\
             # Refused on a machine with another unit_number or serial_number in [j1939].\n\
             # Written by `sheetpilerd calibrate valves`, `calibrate sensors` and `calibrate linkage`.\n{}",
            toml::to_string(self)?
        ))
    }

    /// Parses an overlay's text (not yet checked against a configuration).
    ///
    /// # Errors
    /// The TOML error (syntax, unknown or missing key).
    pub fn from_toml(text: &str) -> Result<Self, toml::de::Error> {
        toml::from_str(text)
    }

    /// Checks the overlay against the configuration it is to be applied to: the layout
    /// version, the machine, and every value's range (a start current inside (0,
    /// `full_flow_ma`) of its valve, finite non-negative uncertainties and residuals).
    ///
    /// # Errors
    /// The core's [`Refused`], its key path inside the overlay.
    pub fn check(&self, config: &DaemonConfig) -> Result<(), Refused> {
        if self.format != FORMAT {
            return Err(Refused::NotAllowed {
                key: "format".into(),
                value: self.format.to_string(),
                allowed: format!("{FORMAT} (the layout this daemon reads)"),
            });
        }
        let here = MachineIdentity::of(config);
        if self.machine != here {
            return Err(Refused::Inconsistent {
                key: "machine".into(),
                reason: format!(
                    "measured on unit_number `{}`, serial_number `{}`; this configuration is unit_number `{}`, serial_number `{}` ([j1939]): a calibration belongs to one machine",
                    self.machine.unit_number,
                    self.machine.serial_number,
                    here.unit_number,
                    here.serial_number
                ),
            });
        }
        let cv = &config.controller.valves;
        for (name, valve, configured) in [
            ("boom", &self.valves.boom, &cv.boom),
            ("arm", &self.valves.arm, &cv.arm),
            ("tilt", &self.valves.tilt, &cv.tilt),
        ] {
            let full_flow_ma = configured.full_flow_ma;
            for (direction, fit) in [("extend", &valve.extend), ("retract", &valve.retract)] {
                let Some(fit) = fit else { continue };
                let key = |field: &str| format!("valves.{name}.{direction}.{field}");
                check_f64(
                    &key("start_current_ma"),
                    fit.start_current_ma,
                    0.0,
                    full_flow_ma,
                    true,
                )?;
                check_f64(
                    &key("uncertainty_ma"),
                    fit.uncertainty_ma,
                    0.0,
                    200.0,
                    false,
                )?;
                check_f64(
                    &key("residual_mm_per_s"),
                    fit.residual_mm_per_s,
                    0.0,
                    f64::INFINITY,
                    false,
                )?;
                if let Some(gain) = fit.speed_gain_mm_per_s_per_ma {
                    check_f64(
                        &key("speed_gain_mm_per_s_per_ma"),
                        gain,
                        0.0,
                        f64::INFINITY,
                        true,
                    )?;
                }
                if let Some(residual) = fit.flow_residual {
                    check_f64(&key("flow_residual"), residual, 0.0, 1.0, false)?;
                }
                if let Some(gain) = fit.flow_gain_l_per_min_per_ma {
                    check_f64(
                        &key("flow_gain_l_per_min_per_ma"),
                        gain,
                        0.0,
                        f64::INFINITY,
                        true,
                    )?;
                    let [extend_l_per_min, retract_l_per_min] = configured.rated_flows_l_per_min();
                    let data_sheet = if direction == "extend" {
                        extend_l_per_min
                    } else {
                        retract_l_per_min
                    };
                    let rated = rated_flow_l_per_min(gain, fit.start_current_ma, full_flow_ma);
                    let ratio = rated / data_sheet;
                    if !(MIN_FLOW_RATIO..=MAX_FLOW_RATIO).contains(&ratio) {
                        return Err(Refused::Inconsistent {
                            key: key("flow_gain_l_per_min_per_ma"),
                            reason: format!(
                                "{gain:.4} L/min per mA rates the edge at {rated:.1} L/min, {ratio:.2} × the configured {data_sheet:.1} (allowed {MIN_FLOW_RATIO}–{MAX_FLOW_RATIO}): a wrong [commissioning] supply_bar, pressure transmitter or valve"
                            ),
                        });
                    }
                }
            }
        }
        for (i, (name, fit)) in SENSOR_NAMES.iter().zip(self.sensors.as_array()).enumerate() {
            let Some(fit) = fit else { continue };
            let key = |field: &str| format!("sensors.{name}.{field}");
            // 45° off a pin line is a wrong sensor or posture, not a mounting; 360 mm is the
            // configuration's own bound on an offset.
            let bound = if is_inclinometer(i) { 45.0 } else { 360.0 };
            check_f64(&key("offset"), fit.offset, -bound, bound, true)?;
            check_f64(&key("std_error"), fit.std_error, 0.0, bound, true)?;
            check_f64(&key("spread"), fit.spread, 0.0, bound, true)?;
            check_f64(&key("drift"), fit.drift, -bound, bound, true)?;
        }
        let j = &config.controller.joints;
        for ((name, pins), configured) in ["boom", "arm", "tilt"]
            .iter()
            .zip(self.linkage.as_array())
            .zip([&j.boom, &j.arm, &j.tilt])
        {
            let Some(pins) = pins else { continue };
            let key = |field: &str| format!("linkage.{name}.{field}");
            for (field, fitted, drawn) in [
                ("pin_a_m", pins.pin_a_m, configured.pin_a_m),
                ("pin_b_m", pins.pin_b_m, configured.pin_b_m),
            ] {
                let moved_m = (fitted[0] - drawn[0]).hypot(fitted[1] - drawn[1]);
                check_f64(&key(field), moved_m, 0.0, MAX_PIN_MOVE_M, false).map_err(|_| {
                    Refused::Inconsistent {
                        key: key(field),
                        reason: format!(
                            "[{:.4}, {:.4}] lies {:.0} mm from the configured [{:.4}, {:.4}] (at most {:.0} mm): a wrong drawing, sweep or sensor",
                            fitted[0],
                            fitted[1],
                            moved_m * 1e3,
                            drawn[0],
                            drawn[1],
                            MAX_PIN_MOVE_M * 1e3
                        ),
                    }
                })?;
            }
            for (field, v) in [
                ("pin_a_std_error_mm", pins.pin_a_std_error_mm),
                ("pin_b_std_error_mm", pins.pin_b_std_error_mm),
                ("rms_residual_mm", pins.rms_residual_mm),
                ("max_residual_mm", pins.max_residual_mm),
            ] {
                check_f64(&key(field), v, 0.0, 100.0, false)?;
            }
        }
        Ok(())
    }

    /// Puts the measured start currents into `config` (checked first) and says what changed.
    /// The result is validated as a whole configuration again.
    ///
    /// # Errors
    /// [`ConfigError::Overlay`] naming the file and the key.
    pub fn apply(&self, path: &Path, config: &mut DaemonConfig) -> Result<Applied, ConfigError> {
        let refused = |error: Refused| ConfigError::Overlay {
            path: path.display().to_string(),
            message: error.to_string(),
        };
        self.check(config).map_err(refused)?;
        let cv = &mut config.controller.valves;
        let unchanged = |name| (name, [0.0; 2], [None; 2]);
        let mut deadband_ma = ["boom", "arm", "tilt"].map(unchanged);
        let mut rated_flows = ["boom", "arm", "tilt"].map(unchanged);
        for (((slot, flow_slot), valve), found) in deadband_ma
            .iter_mut()
            .zip(rated_flows.iter_mut())
            .zip([&mut cv.boom, &mut cv.arm, &mut cv.tilt])
            .zip([&self.valves.boom, &self.valves.arm, &self.valves.tilt])
        {
            let before = valve.deadbands_ma();
            let measured = found.start_currents_ma();
            if let [Some(_), _] | [_, Some(_)] = measured {
                valve.deadband_ma = measured[0].unwrap_or(before[0]);
                valve.deadband_retract_ma = Some(measured[1].unwrap_or(before[1]));
            }
            *slot = (slot.0, before, measured);
            // Each direction's rated flow from its flow gain over the span from its start
            // current (as applied) to full flow: what the valve law inverts.
            let flow_before = valve.rated_flows_l_per_min();
            let full_flow_ma = valve.full_flow_ma;
            let [extend_ma, retract_ma] = valve.deadbands_ma();
            let rate = |fit: &Option<DirectionFit>, start_ma: f64| {
                fit.as_ref()
                    .and_then(|f| f.flow_gain_l_per_min_per_ma)
                    .map(|g| rated_flow_l_per_min(g, start_ma, full_flow_ma))
            };
            let rated = [
                rate(&found.extend, extend_ma),
                rate(&found.retract, retract_ma),
            ];
            if let [Some(_), _] | [_, Some(_)] = rated {
                valve.q_nom_l_per_min = rated[0].unwrap_or(flow_before[0]);
                valve.q_nom_retract_l_per_min = Some(rated[1].unwrap_or(flow_before[1]));
            }
            *flow_slot = (flow_slot.0, flow_before, rated);
        }
        let cal = &mut config.calibration;
        let mut configured = [
            &mut cal.boom_incl.offset,
            &mut cal.arm_incl.offset,
            &mut cal.piler_incl.offset,
            &mut cal.boom_stroke.offset,
            &mut cal.arm_stroke.offset,
            &mut cal.tilt_stroke.offset,
        ];
        let mut offsets = [(0.0, None); 6];
        for ((slot, configured), found) in offsets
            .iter_mut()
            .zip(configured.iter_mut())
            .zip(self.sensors.as_array())
        {
            *slot = (**configured, found.map(|f| f.offset));
            if let Some(f) = found {
                **configured = f.offset;
            }
        }
        let joints = &mut config.controller.joints;
        let mut pins_moved_mm = [None; 3];
        for ((slot, joint), found) in pins_moved_mm
            .iter_mut()
            .zip([&mut joints.boom, &mut joints.arm, &mut joints.tilt])
            .zip(self.linkage.as_array())
        {
            if let Some(p) = found {
                let moved = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]) * 1e3;
                *slot = Some([
                    moved(p.pin_a_m, joint.pin_a_m),
                    moved(p.pin_b_m, joint.pin_b_m),
                ]);
                joint.pin_a_m = p.pin_a_m;
                joint.pin_b_m = p.pin_b_m;
            }
        }
        config.validate().map_err(|e| ConfigError::Overlay {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Ok(Applied {
            path: path.to_owned(),
            created: self.created.clone(),
            deadband_ma,
            rated_flow_l_per_min: rated_flows,
            offsets,
            pins_moved_mm,
        })
    }
}

/// Where the overlay is looked for, and whether it must exist there: the configured path
/// (must exist), else `calibration.toml` in `$STATE_DIRECTORY` (may be absent), else none.
#[must_use]
pub fn location(config: &DaemonConfig) -> Option<(PathBuf, bool)> {
    if let Some(path) = &config.commissioning.overlay {
        return Some((path.clone(), true));
    }
    super::pilelog::state_directory().map(|state| (state.join(FILE_NAME), false))
}

/// Loads the overlay for `config` (see [`location`]) and applies it; `Ok(None)` when there is
/// none to load.
///
/// # Errors
/// [`ConfigError::Overlay`]: a configured overlay missing, an unreadable or malformed file,
/// another machine's overlay, a value out of range.
pub fn load_and_apply(config: &mut DaemonConfig) -> Result<Option<Applied>, ConfigError> {
    match load(config)? {
        Some((path, overlay)) => overlay.apply(&path, config).map(Some),
        None => Ok(None),
    }
}

/// Reads the overlay for `config` from [`location`] (not yet checked or applied): `None` when
/// there is none to read (the log says so).
///
/// # Errors
/// [`ConfigError::Overlay`]: a configured file that is missing, unreadable or not an overlay.
pub fn load(config: &DaemonConfig) -> Result<Option<(PathBuf, CalibrationOverlay)>, ConfigError> {
    let Some((path, required)) = location(config) else {
        return Ok(None);
    };
    let overlay_error = |message: String| ConfigError::Overlay {
        path: path.display().to_string(),
        message,
    };
    let text = match std::fs::read_to_string(&path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound && !required => {
            tracing::info!(path = %path.display(), "no calibration overlay: the valves' configured (data-sheet) start currents");
            return Ok(None);
        }
        Err(e) => return Err(overlay_error(e.to_string())),
    };
    let overlay = CalibrationOverlay::from_toml(&text).map_err(|e| overlay_error(e.to_string()))?;
    Ok(Some((path, overlay)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fit(start_current_ma: f64) -> ValveFit {
        ValveFit {
            start_current_ma,
            gain_m_per_s_per_ma: Some(1.5e-4),
            residual_m_per_s: 2e-5,
            points: 4,
            secant: false,
            drift_m_per_s: 0.0,
            bracket_ma: (start_current_ma - 2.0, start_current_ma + 2.0),
            steps: [(0.0, 0.0); crate::core::valve_id::MAX_POINTS],
            line: (1.5e-4, -0.06),
            flow: Err(crate::core::flow_id::FlowFitError::NotConfigured),
        }
    }

    fn config() -> DaemonConfig {
        DaemonConfig::embedded_default().unwrap_or_else(|e| panic!("{e}"))
    }

    /// A fit whose chamber pressures also gave a flow gain, L/min per mA.
    fn flow_fit(start_current_ma: f64, gain_l_per_min_per_ma: f64) -> ValveFit {
        ValveFit {
            flow: Ok(crate::core::flow_id::FlowFit {
                gain_l_per_min_per_ma,
                start_ma: start_current_ma + 1.0,
                relative_residual: 0.02,
                bulk_modulus_pa: 0.8e9,
                steps: (4, 5),
            }),
            ..fit(start_current_ma)
        }
    }

    fn overlay(config: &DaemonConfig) -> CalibrationOverlay {
        let fits: PerJoint<[Result<ValveFit, String>; 2]> = PerJoint {
            boom: [Ok(flow_fit(410.0, 0.125)), Ok(fit(420.0))],
            arm: [Ok(fit(380.0)), Err("no motion".into())],
            piler: [Err("inverted".into()), Err("no motion".into())],
        };
        CalibrationOverlay::from_fits(
            MachineIdentity::of(config),
            "test".into(),
            "2026-12-21T18:00:00Z".into(),
            &fits,
        )
    }

    #[test]
    fn the_file_reads_back_as_written() {
        let c = config();
        let o = overlay(&c);
        let text = o.to_toml().unwrap_or_else(|e| panic!("{e}"));
        assert!(text.starts_with("# sheetpiler calibration overlay"));
        assert_eq!(CalibrationOverlay::from_toml(&text).ok(), Some(o));
    }

    #[test]
    fn applying_sets_each_measured_direction_and_leaves_the_rest() {
        let mut c = config();
        let before_tilt = c.controller.valves.tilt.clone();
        let before_arm = c.controller.valves.arm.deadband_ma;
        let applied = overlay(&c)
            .apply(Path::new("x.toml"), &mut c)
            .unwrap_or_else(|e| panic!("{e}"));
        let v = &c.controller.valves;
        assert_eq!(
            (v.boom.deadband_ma, v.boom.deadband_retract_ma),
            (410.0, Some(420.0))
        );
        // Arm: extend measured, retract keeps the configured figure.
        assert_eq!(
            (v.arm.deadband_ma, v.arm.deadband_retract_ma),
            (380.0, Some(before_arm))
        );
        assert_eq!(v.tilt, before_tilt);
        // Boom extend: 0.125 L/min per mA over 1200 − 410 mA rates its edge at 98.75 L/min;
        // retract had no flow gain and keeps the configured 90; the arm had none at all.
        assert!((v.boom.q_nom_l_per_min - 98.75).abs() < 1e-9);
        assert_eq!(v.boom.q_nom_retract_l_per_min, Some(90.0));
        assert_eq!(
            (v.arm.q_nom_l_per_min, v.arm.q_nom_retract_l_per_min),
            (90.0, None)
        );
        assert_eq!(applied.rated_flow_l_per_min[1].2, [None, None]);
        assert_eq!(applied.deadband_ma[0].2, [Some(410.0), Some(420.0)]);
        assert_eq!(applied.deadband_ma[2].2, [None, None]);
        assert!(
            applied
                .summary()
                .contains("boom 400.0/400.0 → 410.0/420.0 mA"),
            "{}",
            applied.summary()
        );
        assert!(
            applied
                .summary()
                .contains("tilt 400.0/400.0 mA (not measured)")
        );
        assert!(
            applied
                .summary()
                .contains("boom rated flow 90.0/90.0 → 98.8/90.0 L/min"),
            "{}",
            applied.summary()
        );
        assert!(!applied.summary().contains("arm rated flow"));
        // The valves' share is the summary without the sensors and pins (none here).
        assert_eq!(applied.valve_summary(), applied.summary());
    }

    #[test]
    fn the_valve_summary_leaves_out_the_sensors_and_pins() {
        let mut c = config();
        let mut o = overlay(&c);
        o.sensors.boom_incl = Some(SensorOffset {
            offset: -0.4,
            std_error: 0.001,
            spread: 0.01,
            drift: 0.0,
            samples: 100,
        });
        let applied = o
            .apply(Path::new("x.toml"), &mut c)
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(
            applied
                .summary()
                .contains("boom_incl offset 0.000 → -0.400°")
        );
        assert!(!applied.valve_summary().contains("offset"));
        assert!(applied.valve_summary().contains("boom rated flow"));
    }

    #[test]
    fn another_machine_is_refused_naming_both() {
        let mut c = config();
        let mut o = overlay(&c);
        o.machine.unit_number = "EX-0042".into();
        let before = c.controller.valves.boom.deadband_ma;
        let e = o
            .apply(Path::new("cal.toml"), &mut c)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("cal.toml") && e.contains("EX-0042"), "{e}");
        assert!(e.contains(&c.j1939.unit_number), "{e}");
        assert!((c.controller.valves.boom.deadband_ma - before).abs() < 1e-12);
    }

    #[test]
    fn out_of_range_values_are_refused_by_key() {
        let c = config();
        for (mutate, key) in [
            (
                (|o: &mut CalibrationOverlay| {
                    if let Some(f) = o.valves.boom.extend.as_mut() {
                        f.start_current_ma = f64::NAN;
                    }
                }) as fn(&mut CalibrationOverlay),
                "valves.boom.extend.start_current_ma",
            ),
            (
                |o| {
                    if let Some(f) = o.valves.arm.extend.as_mut() {
                        f.start_current_ma = 5000.0;
                    }
                },
                "valves.arm.extend.start_current_ma",
            ),
            (
                |o| {
                    if let Some(f) = o.valves.boom.retract.as_mut() {
                        f.uncertainty_ma = -1.0;
                    }
                },
                "valves.boom.retract.uncertainty_ma",
            ),
            (
                |o| {
                    // 0.25 L/min per mA over 790 mA: 198 L/min, 2.2 × the data sheet's 90.
                    if let Some(f) = o.valves.boom.extend.as_mut() {
                        f.flow_gain_l_per_min_per_ma = Some(0.25);
                    }
                },
                "valves.boom.extend.flow_gain_l_per_min_per_ma",
            ),
            (
                |o| {
                    if let Some(f) = o.valves.boom.extend.as_mut() {
                        f.flow_residual = Some(f64::NAN);
                    }
                },
                "valves.boom.extend.flow_residual",
            ),
            (|o| o.format = 2, "format"),
        ] {
            let mut o = overlay(&c);
            mutate(&mut o);
            let e = o.check(&c).err().map(|e| e.key().to_owned());
            assert_eq!(e.as_deref(), Some(key));
        }
    }

    #[test]
    fn a_configured_overlay_must_exist_the_default_may_not() {
        let mut c = config();
        c.commissioning.overlay = Some(PathBuf::from("/nonexistent/sheetpiler/calibration.toml"));
        let e = load_and_apply(&mut c)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            e.contains("/nonexistent/sheetpiler/calibration.toml"),
            "{e}"
        );
    }
}
