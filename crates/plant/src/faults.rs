//! Fault injection: a set of active faults, changed at start or at run time by
//! [`FaultCommand`]s, with a small text syntax for the command line, a control socket or a
//! CAN command frame:
//!
//! ```text
//! drop <sensor>                               no more frames from the sensor
//! freeze <sensor> [counter-running|counter-stopped]   repeat the last value (default: running counter)
//! bias <sensor> <value>                       add a bias: degrees (inclinometer) or mm (stroke)
//! noise <sensor> <sigma>                      add white noise: degrees or mm
//! corrupt-checksum <sensor>                   frames carry a wrong checksum
//! stop-driver                                 the valve driver stops: silent, outputs off
//! coil-open <boom|arm|tilt>                   open coil on a valve channel
//! coil-short <boom|arm|tilt>                  shorted coil on a valve channel
//! coil-ok <boom|arm|tilt>                     heal the coil of a valve channel
//! boulder <factor>                            soil stiffness and resistance × factor (1 = nominal)
//! pressure <silent|frozen|open-circuit|ok>    the pressure input module: no frames, frames
//!                                             repeated (values and counter), status "open
//!                                             circuit", or healed
//! clear [<sensor>|driver|soil]                remove all faults, or those of one target
//! ```
//!
//! Sensors: `boom-incl`, `arm-incl`, `piler-incl`, `boom-stroke`, `arm-stroke`, `tilt-stroke`.
//!
//! # At run time over CAN: the SimFaultCmd frame
//!
//! `sheetpiler-plant` also takes faults from the DBC's SimFaultCmd (PGN 0xFF40, from the
//! service tool, SA 0xF9; byte 0 FaultKind, byte 1 Target, bytes 2–5 Value as a signed
//! little-endian count of 0.001, bytes 6–7 reserved 0xFF). Values are degrees for
//! inclinometers, millimetres for stroke sensors, a factor for the soil; target 0xFF (all)
//! applies a sensor fault to all six sensors. One `cansend` line per fault kind (vcan0 with
//! the default addresses):
//!
//! ```text
//! cansend vcan0 18FF40F9#010400000000FFFF   drop arm-stroke          (kind 1, target 4)
//! cansend vcan0 18FF40F9#010600000000FFFF   drop the joystick        (kind 1, target 6)
//! cansend vcan0 18FF40F9#020000000000FFFF   freeze boom-incl counter-running (kind 2)
//! cansend vcan0 18FF40F9#030300000000FFFF   freeze boom-stroke counter-stopped (kind 3)
//! cansend vcan0 18FF40F9#0402F4010000FFFF   bias piler-incl 0.5 (deg; 500 = 0x01F4)
//! cansend vcan0 18FF40F9#050164000000FFFF   noise arm-incl 0.1 (deg σ; 100 = 0x64)
//! cansend vcan0 18FF40F9#060500000000FFFF   corrupt-checksum tilt-stroke (kind 6)
//! cansend vcan0 18FF40F9#070700000000FFFF   stop-driver              (kind 7, target 7)
//! cansend vcan0 18FF40F9#080888130000FFFF   boulder 5 (soil × 5; 5000 = 0x1388)
//! cansend vcan0 18FF40F9#090400000000FFFF   clear arm-stroke         (kind 9)
//! cansend vcan0 18FF40F9#00FF00000000FFFF   clear (everything)       (kind 0)
//! ```
//!
//! Stroke and inclinometer frames carry no checksum in the DBC: "corrupt-checksum" on a
//! sensor sends its frame one byte short, which receivers reject as a wrong length. Coil
//! faults and the pressure module's have no FaultKind and are set from the command line only.

use std::fmt;
use std::str::FromStr;

use thiserror::Error;

use super::driver::{Channel, CoilFault};
use super::sensors::SensorId;

/// Whether a frozen sensor's rolling counter keeps advancing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CounterMode {
    /// Value frozen, counter still advancing (a stuck measurement).
    Running,
    /// Value and counter frozen (stale repeated frames).
    Stopped,
}

/// One injectable fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fault {
    /// The sensor sends nothing.
    Drop(SensorId),
    /// The sensor repeats its last value.
    Freeze(SensorId, CounterMode),
    /// Additive bias in the sensor's unit: degrees (inclinometers) or metres (stroke).
    Bias(SensorId, f64),
    /// Additional white noise σ in the sensor's unit: degrees or metres.
    Noise(SensorId, f64),
    /// The sensor's frames carry a wrong checksum.
    CorruptChecksum(SensorId),
    /// The valve driver stops.
    StopDriver,
    /// A coil fault on one valve channel.
    Coil(Channel, CoilFault),
    /// Soil stiffness and resistance multiplied by this factor (a boulder).
    Boulder(f64),
    /// A fault of the pressure input module (`None` heals it).
    Pressure(Option<PressureFault>),
}

/// What a faulty pressure input module does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PressureFault {
    /// It sends nothing.
    Silent,
    /// It repeats its last frame, counter included.
    Frozen,
    /// Its frames say "open circuit" (a transmitter's wire cut).
    OpenCircuit,
}

impl PressureFault {
    const NAMES: [(PressureFault, &'static str); 3] = [
        (PressureFault::Silent, "silent"),
        (PressureFault::Frozen, "frozen"),
        (PressureFault::OpenCircuit, "open-circuit"),
    ];

    fn name(self) -> &'static str {
        Self::NAMES
            .iter()
            .find(|(f, _)| *f == self)
            .map_or("?", |(_, n)| n)
    }
}

/// A change to the fault set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultCommand {
    /// Activate a fault.
    Set(Fault),
    /// Remove every fault.
    ClearAll,
    /// Remove the faults of one sensor.
    ClearSensor(SensorId),
    /// Restart the valve driver and heal its coils.
    ClearDriver,
    /// Restore nominal soil.
    ClearSoil,
}

/// Faults active on one sensor.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorFaults {
    /// No frames.
    pub dropped: bool,
    /// Repeat the last value, with the given counter behaviour.
    pub freeze: Option<CounterMode>,
    /// Additive bias (degrees or metres).
    pub bias: f64,
    /// Additional noise σ (degrees or metres).
    pub extra_noise: f64,
    /// Wrong checksums.
    pub corrupt_checksum: bool,
}

/// All active faults.
#[derive(Debug, Clone, PartialEq)]
pub struct FaultSet {
    sensors: [SensorFaults; 6],
    /// The valve driver is stopped.
    pub driver_stopped: bool,
    /// Coil faults per valve channel.
    pub coils: [CoilFault; 3],
    /// Soil stiffness/resistance multiplier.
    pub soil_factor: f64,
    /// The pressure input module's fault.
    pub pressure: Option<PressureFault>,
}

impl Default for FaultSet {
    fn default() -> Self {
        Self {
            sensors: [SensorFaults::default(); 6],
            driver_stopped: false,
            coils: [CoilFault::None; 3],
            soil_factor: 1.0,
            pressure: None,
        }
    }
}

impl FaultSet {
    /// Faults of one sensor.
    pub fn sensor(&self, id: SensorId) -> SensorFaults {
        self.sensors.get(id.index()).copied().unwrap_or_default()
    }

    /// Applies a command.
    pub fn apply(&mut self, cmd: &FaultCommand) {
        match *cmd {
            FaultCommand::Set(fault) => self.set(fault),
            FaultCommand::ClearAll => *self = Self::default(),
            FaultCommand::ClearSensor(id) => {
                if let Some(s) = self.sensors.get_mut(id.index()) {
                    *s = SensorFaults::default();
                }
            }
            FaultCommand::ClearDriver => {
                self.driver_stopped = false;
                self.coils = [CoilFault::None; 3];
            }
            FaultCommand::ClearSoil => self.soil_factor = 1.0,
        }
    }

    fn set(&mut self, fault: Fault) {
        let mut sensor = |id: SensorId, f: &mut dyn FnMut(&mut SensorFaults)| {
            if let Some(s) = self.sensors.get_mut(id.index()) {
                f(s);
            }
        };
        match fault {
            Fault::Drop(id) => sensor(id, &mut |s| s.dropped = true),
            Fault::Freeze(id, mode) => sensor(id, &mut |s| s.freeze = Some(mode)),
            // Non-finite values (only possible from code, the parser rejects them) are ignored.
            Fault::Bias(id, b) if b.is_finite() => sensor(id, &mut |s| s.bias = b),
            Fault::Noise(id, n) if n.is_finite() => sensor(id, &mut |s| s.extra_noise = n.abs()),
            Fault::Bias(..) | Fault::Noise(..) => {}
            Fault::CorruptChecksum(id) => sensor(id, &mut |s| s.corrupt_checksum = true),
            Fault::StopDriver => self.driver_stopped = true,
            Fault::Coil(ch, f) => {
                if let Some(c) = self.coils.get_mut(ch.index()) {
                    *c = f;
                }
            }
            Fault::Boulder(f) if f.is_finite() && f > 0.0 => self.soil_factor = f,
            Fault::Boulder(_) => {}
            Fault::Pressure(f) => self.pressure = f,
        }
    }
}

/// Error parsing a fault command; the message says what was expected.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum FaultParseError {
    /// Empty text.
    #[error("empty fault command")]
    Empty,
    /// Unknown verb.
    #[error(
        "unknown fault command `{0}` (expected drop, freeze, bias, noise, corrupt-checksum, stop-driver, coil-open, coil-short, coil-ok, boulder, pressure or clear)"
    )]
    UnknownCommand(String),
    /// Unknown sensor name.
    #[error(
        "unknown sensor `{0}` (expected boom-incl, arm-incl, piler-incl, boom-stroke, arm-stroke or tilt-stroke)"
    )]
    UnknownSensor(String),
    /// Unknown valve channel.
    #[error("unknown valve channel `{0}` (expected boom, arm or tilt)")]
    UnknownChannel(String),
    /// A required argument is missing.
    #[error("`{command}` needs {what}")]
    Missing {
        /// The verb.
        command: &'static str,
        /// What is missing.
        what: &'static str,
    },
    /// A number could not be parsed or is out of range.
    #[error("`{command}`: bad value `{value}` ({why})")]
    BadValue {
        /// The verb.
        command: &'static str,
        /// The text given.
        value: String,
        /// What is wrong.
        why: &'static str,
    },
    /// Extra words after a complete command.
    #[error("`{command}`: unexpected `{extra}`")]
    Trailing {
        /// The verb.
        command: &'static str,
        /// The first extra word.
        extra: String,
    },
    /// Bad freeze mode.
    #[error("freeze mode `{0}` (expected counter-running or counter-stopped)")]
    BadFreezeMode(String),
    /// Bad pressure module fault.
    #[error("pressure fault `{0}` (expected silent, frozen, open-circuit or ok)")]
    BadPressureFault(String),
}

fn parse_sensor(cmd: &'static str, w: Option<&str>) -> Result<SensorId, FaultParseError> {
    let w = w.ok_or(FaultParseError::Missing {
        command: cmd,
        what: "a sensor name",
    })?;
    w.parse()
        .map_err(|_| FaultParseError::UnknownSensor(w.to_string()))
}

fn parse_channel(cmd: &'static str, w: Option<&str>) -> Result<Channel, FaultParseError> {
    let w = w.ok_or(FaultParseError::Missing {
        command: cmd,
        what: "a valve channel",
    })?;
    Channel::ALL
        .into_iter()
        .find(|c| c.name() == w)
        .ok_or_else(|| FaultParseError::UnknownChannel(w.to_string()))
}

fn parse_number(cmd: &'static str, w: Option<&str>) -> Result<f64, FaultParseError> {
    let w = w.ok_or(FaultParseError::Missing {
        command: cmd,
        what: "a number",
    })?;
    let v: f64 = w.parse().map_err(|_| FaultParseError::BadValue {
        command: cmd,
        value: w.to_string(),
        why: "not a number",
    })?;
    if !v.is_finite() {
        return Err(FaultParseError::BadValue {
            command: cmd,
            value: w.to_string(),
            why: "not finite",
        });
    }
    Ok(v)
}

/// Converts a text value (degrees or millimetres) to the sensor's unit (degrees or metres).
fn text_to_unit(id: SensorId, v: f64) -> f64 {
    if id.is_inclinometer() { v } else { v * 1e-3 }
}

impl FromStr for FaultCommand {
    type Err = FaultParseError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let mut words = s.split_whitespace();
        let verb = words.next().ok_or(FaultParseError::Empty)?;
        let (name, cmd): (&'static str, FaultCommand) = match verb {
            "drop" => {
                let id = parse_sensor("drop", words.next())?;
                ("drop", FaultCommand::Set(Fault::Drop(id)))
            }
            "freeze" => {
                let id = parse_sensor("freeze", words.next())?;
                let mode = match words.next() {
                    None | Some("counter-running") => CounterMode::Running,
                    Some("counter-stopped") => CounterMode::Stopped,
                    Some(other) => return Err(FaultParseError::BadFreezeMode(other.to_string())),
                };
                ("freeze", FaultCommand::Set(Fault::Freeze(id, mode)))
            }
            "bias" => {
                let id = parse_sensor("bias", words.next())?;
                let v = parse_number("bias", words.next())?;
                (
                    "bias",
                    FaultCommand::Set(Fault::Bias(id, text_to_unit(id, v))),
                )
            }
            "noise" => {
                let id = parse_sensor("noise", words.next())?;
                let v = parse_number("noise", words.next())?;
                if v < 0.0 {
                    return Err(FaultParseError::BadValue {
                        command: "noise",
                        value: v.to_string(),
                        why: "sigma must be ≥ 0",
                    });
                }
                (
                    "noise",
                    FaultCommand::Set(Fault::Noise(id, text_to_unit(id, v))),
                )
            }
            "corrupt-checksum" => {
                let id = parse_sensor("corrupt-checksum", words.next())?;
                (
                    "corrupt-checksum",
                    FaultCommand::Set(Fault::CorruptChecksum(id)),
                )
            }
            "stop-driver" => ("stop-driver", FaultCommand::Set(Fault::StopDriver)),
            "coil-open" => {
                let ch = parse_channel("coil-open", words.next())?;
                (
                    "coil-open",
                    FaultCommand::Set(Fault::Coil(ch, CoilFault::Open)),
                )
            }
            "coil-short" => {
                let ch = parse_channel("coil-short", words.next())?;
                (
                    "coil-short",
                    FaultCommand::Set(Fault::Coil(ch, CoilFault::Short)),
                )
            }
            "coil-ok" => {
                let ch = parse_channel("coil-ok", words.next())?;
                (
                    "coil-ok",
                    FaultCommand::Set(Fault::Coil(ch, CoilFault::None)),
                )
            }
            "boulder" => {
                let v = parse_number("boulder", words.next())?;
                if v <= 0.0 {
                    return Err(FaultParseError::BadValue {
                        command: "boulder",
                        value: v.to_string(),
                        why: "the factor must be > 0",
                    });
                }
                ("boulder", FaultCommand::Set(Fault::Boulder(v)))
            }
            "pressure" => {
                let w = words.next().ok_or(FaultParseError::Missing {
                    command: "pressure",
                    what: "silent, frozen, open-circuit or ok",
                })?;
                let fault = match w {
                    "ok" => None,
                    _ => Some(
                        PressureFault::NAMES
                            .iter()
                            .find(|(_, n)| *n == w)
                            .map(|(f, _)| *f)
                            .ok_or_else(|| FaultParseError::BadPressureFault(w.to_string()))?,
                    ),
                };
                ("pressure", FaultCommand::Set(Fault::Pressure(fault)))
            }
            "clear" => match words.next() {
                None => ("clear", FaultCommand::ClearAll),
                Some("driver") => ("clear", FaultCommand::ClearDriver),
                Some("soil") => ("clear", FaultCommand::ClearSoil),
                Some(w) => (
                    "clear",
                    FaultCommand::ClearSensor(
                        w.parse()
                            .map_err(|_| FaultParseError::UnknownSensor(w.to_string()))?,
                    ),
                ),
            },
            other => return Err(FaultParseError::UnknownCommand(other.to_string())),
        };
        if let Some(extra) = words.next() {
            return Err(FaultParseError::Trailing {
                command: name,
                extra: extra.to_string(),
            });
        }
        Ok(cmd)
    }
}

impl fmt::Display for FaultCommand {
    /// Writes the command in the text syntax (parses back to the same command).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let unit = |id: SensorId, v: f64| if id.is_inclinometer() { v } else { v * 1e3 };
        match self {
            FaultCommand::Set(Fault::Drop(id)) => write!(f, "drop {id}"),
            FaultCommand::Set(Fault::Freeze(id, CounterMode::Running)) => {
                write!(f, "freeze {id} counter-running")
            }
            FaultCommand::Set(Fault::Freeze(id, CounterMode::Stopped)) => {
                write!(f, "freeze {id} counter-stopped")
            }
            FaultCommand::Set(Fault::Bias(id, v)) => write!(f, "bias {id} {}", unit(*id, *v)),
            FaultCommand::Set(Fault::Noise(id, v)) => write!(f, "noise {id} {}", unit(*id, *v)),
            FaultCommand::Set(Fault::CorruptChecksum(id)) => write!(f, "corrupt-checksum {id}"),
            FaultCommand::Set(Fault::StopDriver) => write!(f, "stop-driver"),
            FaultCommand::Set(Fault::Coil(ch, CoilFault::Short)) => write!(f, "coil-short {ch}"),
            FaultCommand::Set(Fault::Coil(ch, CoilFault::Open)) => write!(f, "coil-open {ch}"),
            FaultCommand::Set(Fault::Coil(ch, CoilFault::None)) => write!(f, "coil-ok {ch}"),
            FaultCommand::Set(Fault::Boulder(v)) => write!(f, "boulder {v}"),
            FaultCommand::Set(Fault::Pressure(None)) => write!(f, "pressure ok"),
            FaultCommand::Set(Fault::Pressure(Some(p))) => write!(f, "pressure {}", p.name()),
            FaultCommand::ClearAll => write!(f, "clear"),
            FaultCommand::ClearSensor(id) => write!(f, "clear {id}"),
            FaultCommand::ClearDriver => write!(f, "clear driver"),
            FaultCommand::ClearSoil => write!(f, "clear soil"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_documented_examples() {
        assert_eq!(
            "freeze boom-incl counter-running".parse(),
            Ok(FaultCommand::Set(Fault::Freeze(
                SensorId::BoomIncl,
                CounterMode::Running
            )))
        );
        assert_eq!(
            "drop arm-stroke".parse(),
            Ok(FaultCommand::Set(Fault::Drop(SensorId::ArmStroke)))
        );
        assert_eq!(
            "bias piler-incl 0.5".parse(),
            Ok(FaultCommand::Set(Fault::Bias(SensorId::PilerIncl, 0.5)))
        );
        assert_eq!(
            "boulder 5".parse(),
            Ok(FaultCommand::Set(Fault::Boulder(5.0)))
        );
        assert_eq!("clear".parse(), Ok(FaultCommand::ClearAll));
        // Stroke values are given in mm and stored in m.
        assert_eq!(
            "  bias   tilt-stroke 2 ".parse(),
            Ok(FaultCommand::Set(Fault::Bias(SensorId::TiltStroke, 0.002)))
        );
    }

    #[test]
    fn errors_say_what_is_wrong() {
        let e = "drop elbow".parse::<FaultCommand>().unwrap_err();
        assert!(e.to_string().contains("elbow"));
        let e = "bias boom-incl".parse::<FaultCommand>().unwrap_err();
        assert!(e.to_string().contains("needs a number"), "{e}");
        let e = "bias boom-incl x1".parse::<FaultCommand>().unwrap_err();
        assert!(e.to_string().contains("x1"));
        assert!("boulder 0".parse::<FaultCommand>().is_err());
        assert!("boulder inf".parse::<FaultCommand>().is_err());
        assert!("drop boom-incl now".parse::<FaultCommand>().is_err());
        assert!("explode".parse::<FaultCommand>().is_err());
        assert_eq!("".parse::<FaultCommand>(), Err(FaultParseError::Empty));
        assert!("freeze arm-incl sometimes".parse::<FaultCommand>().is_err());
        let e = "pressure leaking".parse::<FaultCommand>().unwrap_err();
        assert!(e.to_string().contains("leaking"), "{e}");
        assert!("pressure".parse::<FaultCommand>().is_err());
        assert!("pressure silent now".parse::<FaultCommand>().is_err());
    }

    #[test]
    fn the_pressure_module_fault_is_set_healed_and_cleared() {
        let mut f = FaultSet::default();
        f.apply(&"pressure frozen".parse().unwrap());
        assert_eq!(f.pressure, Some(PressureFault::Frozen));
        f.apply(&"pressure ok".parse().unwrap());
        assert_eq!(f.pressure, None);
        f.apply(&"pressure silent".parse().unwrap());
        f.apply(&FaultCommand::ClearAll);
        assert_eq!(f.pressure, None);
    }

    #[test]
    fn display_round_trips() {
        for text in [
            "drop boom-incl",
            "freeze arm-incl counter-stopped",
            "bias piler-incl 0.5",
            "noise boom-stroke 0.25",
            "corrupt-checksum tilt-stroke",
            "stop-driver",
            "coil-open arm",
            "coil-short tilt",
            "coil-ok boom",
            "boulder 5",
            "clear",
            "clear driver",
            "clear soil",
            "clear arm-stroke",
            "pressure silent",
            "pressure frozen",
            "pressure open-circuit",
            "pressure ok",
        ] {
            let c: FaultCommand = text.parse().unwrap();
            let back: FaultCommand = c.to_string().parse().unwrap();
            assert_eq!(c, back, "{text}");
        }
    }

    #[test]
    fn apply_and_clear() {
        let mut f = FaultSet::default();
        f.apply(&"drop boom-incl".parse().unwrap());
        f.apply(&"bias boom-incl 1".parse().unwrap());
        f.apply(&"stop-driver".parse().unwrap());
        assert!(f.sensor(SensorId::BoomIncl).dropped);
        assert!(f.driver_stopped);
        f.apply(&FaultCommand::ClearSensor(SensorId::BoomIncl));
        assert_eq!(f.sensor(SensorId::BoomIncl), SensorFaults::default());
        assert!(f.driver_stopped);
        f.apply(&FaultCommand::ClearAll);
        assert_eq!(f, FaultSet::default());
    }
}
