//! The daemon's configuration (`config/sheetpilerd.toml`), validated at start.
//!
//! The file is TOML; every section maps to one type, and the control core's and the
//! supervisor's sections are those modules' own config types, so the machine is described
//! once. A bad file is refused with a message naming the key and the allowed range, and the
//! daemon exits with status 78 (`EX_CONFIG`) before it opens the bus.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::can::{Addresses, InclinationAxis, IntegrityProfile, J1939Name, ValveDriverProfile};
use crate::core::ControllerConfig;
use crate::core::supervisor::SupervisorConfig;

/// The default configuration, embedded so that `sheetpilerd simulate` runs with no files.
pub const DEFAULT_CONFIG_TOML: &str = include_str!("../../config/sheetpilerd.toml");

/// Why a configuration was refused.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config file {path}: {source}")]
    Read {
        /// The path given.
        path: String,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The file is not valid TOML for this schema (unknown key, wrong type, missing key).
    #[error("config: {0}")]
    Parse(#[from] toml::de::Error),
    /// A value is outside its allowed range (the core's one validation error, naming the
    /// key path, the value found and what is allowed).
    #[error("config: {0}")]
    Invalid(#[from] crate::core::validate::ConfigError),
    /// The calibration overlay could not be applied: missing where configured, unreadable,
    /// malformed, another machine's, or a value out of range.
    #[error("calibration overlay {path}: {message}")]
    Overlay {
        /// The overlay file.
        path: String,
        /// What is wrong, naming the key.
        message: String,
    },
}

/// The whole daemon configuration.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DaemonConfig {
    /// CAN interface and socket options.
    pub bus: BusConfig,
    /// J1939 source addresses of every node.
    pub addresses: Addresses,
    /// Control cycle timing.
    pub cycle: CycleConfig,
    /// The pile line.
    pub operator: OperatorConfig,
    /// Sensor sign and zero calibration.
    pub calibration: CalibrationConfig,
    /// Geometry, servo loops, valves, feed limits (the control core's own config).
    pub controller: ControllerConfig,
    /// Timeouts and fault bounds (the supervisor's own config).
    pub supervisor: SupervisorConfig,
    /// The pile log (as-built record, one JSON line per stroke). Optional section.
    #[serde(default)]
    pub pile_log: PileLogConfig,
    /// The daemon as a J1939 node: its NAME and identification. Optional section.
    #[serde(default)]
    pub j1939: J1939Config,
    /// Where commissioning's calibration overlay is read from. Optional section.
    #[serde(default)]
    pub commissioning: CommissioningConfig,
}

/// Commissioning (`[commissioning]`, optional).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CommissioningConfig {
    /// The calibration overlay (`sheetpilerd calibrate valves` writes it); when absent,
    /// `calibration.toml` in `$STATE_DIRECTORY` if it exists. A configured file must exist.
    pub overlay: Option<std::path::PathBuf>,
    /// The supply pressure at the valve block (the pump's compensator setting, read at its
    /// test port), bar: with it `calibrate valves` listens to the boom's and arm's chamber
    /// pressures (CylinderPressures) and fits their flow gain. `None`: speed gains only.
    pub supply_bar: Option<f64>,
    /// The return line pressure, bar (with `supply_bar`; default 3 bar).
    pub tank_bar: Option<f64>,
    /// The oil between the valve and each cylinder chamber of the boom and the arm (hoses,
    /// pipes, dead volume), L (default 1: some 4 m of 3/4-inch hose).
    pub hose_volume_l: Option<f64>,
}

impl CommissioningConfig {
    /// Supply and tank pressures for the flow gain, Pa, when the supply is configured.
    #[must_use]
    pub fn pressures_pa(&self) -> Option<(f64, f64)> {
        self.supply_bar
            .map(|s| (s * 1e5, self.tank_bar.unwrap_or(DEFAULT_TANK_BAR) * 1e5))
    }

    /// The oil volume between the valve and each chamber, L.
    #[must_use]
    pub fn hose_volume_l(&self) -> f64 {
        self.hose_volume_l.unwrap_or(DEFAULT_HOSE_VOLUME_L)
    }
}

/// The return line pressure assumed when `[commissioning] tank_bar` is not set, bar.
pub const DEFAULT_TANK_BAR: f64 = 3.0;

/// The hose volume assumed when `[commissioning] hose_volume_l` is not set, L.
pub const DEFAULT_HOSE_VOLUME_L: f64 = 1.0;

/// The daemon as a J1939 node (`[j1939]`, optional): the NAME it claims its address with
/// (J1939-81) and what it answers to identification requests (J1939-71, -73).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct J1939Config {
    /// The 64-bit NAME, field by field. Set `identity_number` to the unit's serial number
    /// and `manufacturer_code` to the machine maker's SAE code: two nodes with one NAME on
    /// a bus break the address claim.
    pub name: J1939Name,
    /// Component identification (PGN 65259): make.
    pub make: String,
    /// Component identification: model.
    pub model: String,
    /// Component identification: serial number.
    pub serial_number: String,
    /// Component identification: unit number.
    pub unit_number: String,
    /// ECU identification (PGN 64965): part number.
    pub ecu_part_number: String,
    /// ECU identification: location on the machine.
    pub ecu_location: String,
    /// ECU identification: type.
    pub ecu_type: String,
    /// ECU identification: manufacturer name.
    pub ecu_manufacturer: String,
    /// Peers followed by their NAME (`[j1939.peers.<role>]`, optional): a peer listed here
    /// is heard at whatever source address it claims (J1939-81, an arbitrary-address-capable
    /// ECU), not only at its `[addresses]` one.
    pub peers: PeerNames,
}

/// The NAMEs of the peers the daemon follows to their claimed address; `None` = the peer
/// is heard at its configured `[addresses]` entry only.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PeerNames {
    /// Boom inclinometer.
    pub boom_incl: Option<J1939Name>,
    /// Arm inclinometer.
    pub arm_incl: Option<J1939Name>,
    /// Piler inclinometer.
    pub piler_incl: Option<J1939Name>,
    /// Boom stroke sensor.
    pub boom_stroke: Option<J1939Name>,
    /// Arm stroke sensor.
    pub arm_stroke: Option<J1939Name>,
    /// Tilt stroke sensor.
    pub tilt_stroke: Option<J1939Name>,
    /// Operator joystick.
    pub joystick: Option<J1939Name>,
    /// Valve driver.
    pub valve_driver: Option<J1939Name>,
    /// Cylinder pressure input module (heard only where the pressure feedback is on).
    pub pressure_io: Option<J1939Name>,
}

impl Default for J1939Config {
    fn default() -> Self {
        Self {
            name: J1939Name {
                identity_number: 1,
                manufacturer_code: 0,
                ecu_instance: 0,
                function_instance: 0,
                // 128..=253: industry-group specific functions; 130 is this project's choice
                // for "operator-assist controller" in the construction group.
                function: 130,
                vehicle_system: 0,
                vehicle_system_instance: 0,
                // J1939 table B1: 3 = construction equipment (4 is marine).
                industry_group: 3,
                arbitrary_address_capable: false,
            },
            make: "sheetpiler".to_owned(),
            model: "sheetpilerd".to_owned(),
            serial_number: "unset".to_owned(),
            unit_number: "unset".to_owned(),
            ecu_part_number: "sheetpilerd".to_owned(),
            ecu_location: "cab".to_owned(),
            ecu_type: "cab computer".to_owned(),
            ecu_manufacturer: "sheetpiler".to_owned(),
            peers: PeerNames::default(),
        }
    }
}

impl J1939Config {
    /// The Component Identification fields (PGN 65259), in their J1939 order.
    #[must_use]
    pub fn component_id(&self) -> [&str; 4] {
        [
            &self.make,
            &self.model,
            &self.serial_number,
            &self.unit_number,
        ]
    }

    /// The ECU Identification fields (PGN 64965), in their J1939 order (the ECU serial
    /// number is the component's).
    #[must_use]
    pub fn ecu_id(&self) -> [&str; 5] {
        [
            &self.ecu_part_number,
            &self.serial_number,
            &self.ecu_location,
            &self.ecu_type,
            &self.ecu_manufacturer,
        ]
    }

    fn validate(&self) -> Result<(), crate::core::validate::ConfigError> {
        use crate::core::validate::ConfigError as Refused;
        if let Err(e) = self.name.value() {
            return Err(Refused::NotAllowed {
                key: "j1939.name".to_owned(),
                value: format!("{:?}", self.name),
                allowed: format!("fields within their J1939-81 widths ({e})"),
            });
        }
        let p = &self.peers;
        let mut seen: Vec<u64> = Vec::new();
        for (role, name) in [
            ("boom_incl", p.boom_incl),
            ("arm_incl", p.arm_incl),
            ("piler_incl", p.piler_incl),
            ("boom_stroke", p.boom_stroke),
            ("arm_stroke", p.arm_stroke),
            ("tilt_stroke", p.tilt_stroke),
            ("joystick", p.joystick),
            ("valve_driver", p.valve_driver),
            ("pressure_io", p.pressure_io),
        ] {
            let Some(name) = name else { continue };
            let value = name.value().map_err(|e| Refused::NotAllowed {
                key: format!("j1939.peers.{role}"),
                value: format!("{name:?}"),
                allowed: format!("fields within their J1939-81 widths ({e})"),
            })?;
            // One NAME per node on a bus (J1939-81): two roles with one NAME, or a peer
            // with the daemon's own, cannot be told apart.
            if seen.contains(&value) || self.name.value().is_ok_and(|own| own == value) {
                return Err(Refused::Inconsistent {
                    key: format!("j1939.peers.{role}"),
                    reason: "the NAME of another peer or of the daemon itself".to_owned(),
                });
            }
            seen.push(value);
        }
        let fields = [
            ("make", &self.make),
            ("model", &self.model),
            ("serial_number", &self.serial_number),
            ("unit_number", &self.unit_number),
            ("ecu_part_number", &self.ecu_part_number),
            ("ecu_location", &self.ecu_location),
            ("ecu_type", &self.ecu_type),
            ("ecu_manufacturer", &self.ecu_manufacturer),
        ];
        for (key, value) in fields {
            if value.is_empty()
                || value.len() > 64
                || !value
                    .bytes()
                    .all(|b| (0x20..0x7F).contains(&b) && b != b'*')
            {
                return Err(Refused::NotAllowed {
                    key: format!("j1939.{key}"),
                    value: format!("`{value}`"),
                    allowed: "1..=64 printable ASCII characters without '*' (the field delimiter)"
                        .to_owned(),
                });
            }
        }
        Ok(())
    }
}

/// Where and how the pile log is written (`[pile_log]`, optional).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PileLogConfig {
    /// Directory of `piles.jsonl`; when absent, `$STATE_DIRECTORY` (systemd's
    /// `StateDirectory=`); with neither, no pile log is written (and the log says so).
    pub dir: Option<std::path::PathBuf>,
    /// Rotate `piles.jsonl` to `piles.1.jsonl` (and so on) before it would exceed this size.
    pub max_bytes: u64,
    /// Rotated files kept (1..=100).
    pub keep: u32,
}

impl Default for PileLogConfig {
    fn default() -> Self {
        Self {
            dir: None,
            max_bytes: 4 * 1024 * 1024,
            keep: 4,
        }
    }
}

/// CAN interface settings.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BusConfig {
    /// SocketCAN interface name, e.g. `can0`.
    pub interface: String,
    /// The bus bitrate in bit/s. Informational: the interface is configured by
    /// systemd-networkd; the daemon checks only that it is the project's 500 kbit/s.
    pub bitrate_bit_per_s: u32,
    /// Requested socket receive buffer (SO_RCVBUF) in bytes.
    pub rx_buffer_bytes: usize,
    /// The ValveCmd integrity profile (`crc8`, `xbr`, `spn4206-4207`): the valve driver must
    /// be set up for the same one, or it refuses every command.
    pub valve_integrity: IntegrityProfile,
    /// The valve driver's protocol: `valvecmd` (ValveCmd/ValveStatus, checked by
    /// `valve_integrity`) or `axiomatic-propb` (an Axiomatic current driver's Proprietary B
    /// frames, which carry no counter or check: `valve_integrity` is then unused).
    pub valve_driver_profile: ValveDriverProfile,
}

/// What starts a control cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CycleTrigger {
    /// A periodic timer (the machine).
    Timer,
    /// The plant model's SimSync frame (lock-step simulation on vcan).
    SimSync,
}

/// Control cycle timing.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CycleConfig {
    /// Cycle period in milliseconds (the control core's dt).
    pub period_ms: u32,
    /// Timer or lock-step trigger frame.
    pub trigger: CycleTrigger,
    /// A cycle that starts later than this after its due time counts as an overrun, and the
    /// watchdog is not fed for it.
    pub overrun_threshold_ms: u32,
    /// SCHED_FIFO priority of the control thread (1..=99), 0 = normal scheduling.
    pub rt_priority: u8,
}

/// The pile line the operator works on. (The joystick's full-scale feed rate is the
/// supervisor's `feed_rate_max_m_per_s`.)
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperatorConfig {
    /// Desired pile line angle θd in degrees (0 = vertical, positive tilts the tip forward).
    pub line_angle_deg: f64,
}

/// Sign and zero of one sensor: calibrated = sign · raw + offset.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorCal {
    /// +1 or −1.
    pub sign: f64,
    /// Offset in the sensor's unit (degrees for inclinometers, millimetres for strokes).
    pub offset: f64,
}

/// One inclinometer: which SSI2 angle carries the link's angle, and its sign and zero.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InclCal {
    /// `pitch` or `roll`: the angle (and figure of merit) the daemon uses; the other may be
    /// "not available" (a single-axis sensor) without the frame being rejected.
    pub axis: InclinationAxis,
    /// +1 or −1.
    pub sign: f64,
    /// Offset, degrees.
    pub offset: f64,
}

impl InclCal {
    /// The sign and zero alone.
    #[must_use]
    pub const fn sensor_cal(&self) -> SensorCal {
        SensorCal {
            sign: self.sign,
            offset: self.offset,
        }
    }
}

/// Calibration of every sensor.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationConfig {
    /// Boom inclinometer, degrees.
    pub boom_incl: InclCal,
    /// Arm inclinometer, degrees.
    pub arm_incl: InclCal,
    /// Piler inclinometer, degrees.
    pub piler_incl: InclCal,
    /// Boom stroke sensor, millimetres.
    pub boom_stroke: SensorCal,
    /// Arm stroke sensor, millimetres.
    pub arm_stroke: SensorCal,
    /// Tilt stroke sensor, millimetres.
    pub tilt_stroke: SensorCal,
}

impl DaemonConfig {
    /// Parses and validates a TOML text.
    ///
    /// # Errors
    /// [`ConfigError::Parse`] for syntax/schema errors, [`ConfigError::Invalid`] naming the
    /// key for a value out of range.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let config: Self = toml::from_str(text)?;
        config.validate()?;
        Ok(config)
    }

    /// Reads, parses and validates a file.
    ///
    /// # Errors
    /// As [`DaemonConfig::from_toml`], plus [`ConfigError::Read`].
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml(&text)
    }

    /// The embedded default (the same text as `config/sheetpilerd.toml`).
    ///
    /// # Errors
    /// Only if the shipped default were invalid, which a test rules out.
    pub fn embedded_default() -> Result<Self, ConfigError> {
        Self::from_toml(DEFAULT_CONFIG_TOML)
    }

    /// Checks every value's range; the first violation is returned, naming its key.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`].
    pub fn validate(&self) -> Result<(), ConfigError> {
        use crate::core::validate::{ConfigError as Refused, check_f64, check_u32};
        let not_allowed = |key: &str, value: String, allowed: &str| Refused::NotAllowed {
            key: key.to_owned(),
            value,
            allowed: allowed.to_owned(),
        };
        let b = &self.bus;
        if b.interface.is_empty() || b.interface.len() > 15 || b.interface.contains(['/', ' ']) {
            return Err(not_allowed(
                "bus.interface",
                format!("`{}`", b.interface),
                "an interface name (1..=15 characters, no '/' or spaces)",
            )
            .into());
        }
        if b.bitrate_bit_per_s != 500_000 {
            return Err(not_allowed(
                "bus.bitrate_bit_per_s",
                b.bitrate_bit_per_s.to_string(),
                "the bus contract's 500000 bit/s",
            )
            .into());
        }
        if !(65_536..=64 * 1024 * 1024).contains(&b.rx_buffer_bytes) {
            return Err(not_allowed(
                "bus.rx_buffer_bytes",
                b.rx_buffer_bytes.to_string(),
                "65536..=67108864",
            )
            .into());
        }
        self.addresses.validate().map_err(|e| {
            let node = match e {
                crate::can::AddressError::Duplicate { second, .. } => second,
                crate::can::AddressError::Reserved { node, .. } => node,
            };
            Refused::Inconsistent {
                key: format!("addresses.{node}"),
                reason: e.to_string(),
            }
        })?;
        let p = &self.pile_log;
        if !(4096..=1024 * 1024 * 1024).contains(&p.max_bytes) {
            return Err(not_allowed(
                "pile_log.max_bytes",
                p.max_bytes.to_string(),
                "4096..=1073741824",
            )
            .into());
        }
        check_u32("pile_log.keep", p.keep, 1, 100)?;
        if let Some(supply) = self.commissioning.supply_bar {
            check_f64("commissioning.supply_bar", supply, 50.0, 500.0, false)?;
        }
        if let Some(tank) = self.commissioning.tank_bar {
            let supply = self.commissioning.supply_bar.unwrap_or(500.0);
            check_f64(
                "commissioning.tank_bar",
                tank,
                0.0,
                (0.2 * supply).min(30.0),
                false,
            )?;
        }
        if let Some(v) = self.commissioning.hose_volume_l {
            check_f64("commissioning.hose_volume_l", v, 0.0, 50.0, false)?;
        }
        let c = &self.cycle;
        check_u32("cycle.period_ms", c.period_ms, 2, 100)?;
        check_u32(
            "cycle.overrun_threshold_ms",
            c.overrun_threshold_ms,
            1,
            c.period_ms,
        )?;
        check_u32("cycle.rt_priority", u32::from(c.rt_priority), 0, 99)?;
        check_f64(
            "operator.line_angle_deg",
            self.operator.line_angle_deg,
            -30.0,
            30.0,
            false,
        )?;
        let cal = &self.calibration;
        for (key, s) in [
            ("calibration.boom_incl", cal.boom_incl.sensor_cal()),
            ("calibration.arm_incl", cal.arm_incl.sensor_cal()),
            ("calibration.piler_incl", cal.piler_incl.sensor_cal()),
            ("calibration.boom_stroke", cal.boom_stroke),
            ("calibration.arm_stroke", cal.arm_stroke),
            ("calibration.tilt_stroke", cal.tilt_stroke),
        ] {
            #[allow(clippy::float_cmp)] // exact ±1 is what is required
            if s.sign != 1.0 && s.sign != -1.0 {
                return Err(Refused::OutOfRange {
                    key: format!("{key}.sign"),
                    value: s.sign,
                    allowed: "1 or -1".to_owned(),
                }
                .into());
            }
            check_f64(&format!("{key}.offset"), s.offset, -360.0, 360.0, false)?;
        }
        self.controller
            .validate()
            .map_err(|e| e.within("controller"))?;
        // The valve command frame carries at most the DBC's signal range.
        let bus_max_ma = crate::can::spec::valve_cmd::BOOM_CURRENT.max;
        let v = &self.controller.valves;
        for (key, valve) in [("boom", &v.boom), ("arm", &v.arm), ("tilt", &v.tilt)] {
            if valve.limit_ma > bus_max_ma {
                return Err(Refused::OutOfRange {
                    key: format!("controller.valves.{key}.limit_ma"),
                    value: valve.limit_ma,
                    allowed: format!(
                        "at most the valve command's range of ±{bus_max_ma} mA (dbc/sheetpiler.dbc)"
                    ),
                }
                .into());
            }
        }
        self.supervisor
            .validate()
            .map_err(|e| e.within("supervisor"))?;
        self.check_timing_against_the_dbc()?;
        self.j1939.validate()?;
        Ok(())
    }

    /// The DBC's `GenMsgCycleTime` and `SpRxTimeoutMs` are the one source of timing: each
    /// input's configured period must be its DBC cycle time, and period × timeout periods
    /// may only tighten the DBC's receive timeout.
    fn check_timing_against_the_dbc(&self) -> Result<(), ConfigError> {
        use crate::can::{self as c, spec};
        use crate::core::validate::{ConfigError as Refused, check_u32};
        let s = &self.supervisor;
        for (key, period_ms, periods, msg) in [
            (
                "inclinometer_period_ms",
                s.inclinometer_period_ms,
                s.sensor_timeout_periods,
                c::codec::incl_spec(c::Link::Boom),
            ),
            (
                "stroke_period_ms",
                s.stroke_period_ms,
                s.sensor_timeout_periods,
                c::codec::stroke_spec(c::Cylinder::Boom),
            ),
            (
                "pressure_period_ms",
                s.pressure_period_ms,
                s.sensor_timeout_periods,
                &spec::cylinder_pressures::MESSAGE,
            ),
            (
                "joystick_period_ms",
                s.joystick_period_ms,
                s.joystick_timeout_periods,
                &spec::joystick::MESSAGE,
            ),
            (
                "valve_status_period_ms",
                s.valve_status_period_ms,
                s.sensor_timeout_periods,
                match self.bus.valve_driver_profile {
                    ValveDriverProfile::ValveCmd => &spec::valve_status::MESSAGE,
                    // The six feedbacks share one period and timeout (a test checks it).
                    ValveDriverProfile::AxiomaticPropB => {
                        c::codec::ax_fb_spec(c::Cylinder::Boom, c::CoilSide::Extend)
                    }
                },
            ),
        ] {
            let key = format!("supervisor.{key}");
            // The DBC's period, or a product's slower one up to SpCycleTimeMaxMs; its timeout
            // may then grow with it, up to SpRxTimeoutMaxMs, and never beyond.
            check_u32(&key, period_ms, msg.cycle_time_ms, msg.cycle_time_max_ms)?;
            let bound_ms = if period_ms > msg.cycle_time_ms {
                msg.timeout_max_ms
            } else {
                msg.timeout_ms
            };
            if bound_ms > 0 && period_ms.saturating_mul(periods) > bound_ms {
                let which = if period_ms > msg.cycle_time_ms {
                    "SpRxTimeoutMaxMs"
                } else {
                    "SpRxTimeoutMs"
                };
                return Err(Refused::Inconsistent {
                    key,
                    reason: format!(
                        "{period_ms} ms × {periods} timeout periods exceeds {}'s {which} of {bound_ms} ms (dbc/sheetpiler.dbc); the config may only tighten it",
                        msg.name
                    ),
                }
                .into());
            }
        }
        Ok(())
    }
}
