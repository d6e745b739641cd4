//! Cross-check with cantools (PyPI), the reference DBC tool: it must load the DBC with
//! `strict=True` and no warning, and decode frames written by the Rust encoder to the
//! physical values the encoder was given, within half a raw step.
//!
//! Needs `python3` with `pip install cantools==45.1.0`; without them the test fails and says
//! so (it is not skipped).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::PathBuf;
use std::process::Command;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sheetpiler::can::spec::{self, MessageSpec, SignalSpec};
use sheetpiler::can::{
    AckControl, Acknowledgment, AddressClaim, CoilSide, J1939Name, PropBCommand, PropBFeedback,
    Request, TpCmBam, TpDt,
};
use sheetpiler::can::{
    Addresses, Button, CanControllerState, Cylinder, CylinderPressures, DaemonDiag,
    DaemonErrorCounts, DaemonMode, DaemonSetpoints, DaemonStatus, DaemonTracking, Dm1, Dm1Lamps,
    DriverState, FaultKind, FaultTarget, FeedWithheldReason, FigureOfMerit, Inclination,
    JOYSTICK_NEUTRAL_TOLERANCE, JoystickState, LampStatus, Link, Message, PressureStatus,
    ReachStatus, ReasonCode, SimFaultCmd, SimSync, Stroke, StrokeStatus, ValveCommand, ValveStatus,
    encode_with, integrity::IntegrityProfile,
};

const INSTALL_HINT: &str = "pip install cantools==45.1.0";
/// Frames per message.
const SAMPLES: usize = 40;

fn uniform(rng: &mut ChaCha8Rng, sig: &SignalSpec) -> f64 {
    rng.random_range(sig.min..=sig.max)
}

fn pick<T: Copy>(rng: &mut ChaCha8Rng, all: &[T]) -> T {
    all[rng.random_range(0..all.len())]
}

fn b(v: bool) -> f64 {
    f64::from(u8::from(v))
}

/// A random value of every message, with what each DBC signal must decode to, and the
/// integrity profile a ValveCmd is sent in (every profile in turn).
fn sample(
    rng: &mut ChaCha8Rng,
    which: usize,
) -> (Message, Vec<(&'static str, f64)>, IntegrityProfile) {
    let mut s = Vec::new();
    let mut profile = IntegrityProfile::default();
    let msg = match which {
        0..=2 => {
            let link = Link::ALL[which];
            let v = Inclination {
                pitch_deg: Some(uniform(rng, &spec::boom_incl::PITCH_ANGLE)),
                roll_deg: Some(uniform(rng, &spec::boom_incl::ROLL_ANGLE)),
                pitch_compensation: rng.random_range(0..=3),
                pitch_fom: pick(rng, FigureOfMerit::ALL),
                roll_fom: pick(rng, FigureOfMerit::ALL),
                latency_ms: Some(uniform(rng, &spec::boom_incl::MEASUREMENT_LATENCY)),
            };
            s.extend([
                ("PitchAngle", v.pitch_deg.unwrap()),
                ("RollAngle", v.roll_deg.unwrap()),
                ("PitchCompensation", f64::from(v.pitch_compensation)),
                ("RollCompensation", f64::from(v.pitch_compensation)),
                ("PitchFigureOfMerit", f64::from(v.pitch_fom.raw())),
                ("RollFigureOfMerit", f64::from(v.roll_fom.raw())),
                ("MeasurementLatency", v.latency_ms.unwrap()),
            ]);
            Message::Inclination(link, v)
        }
        3..=5 => {
            let cyl = Cylinder::ALL[which - 3];
            let v = Stroke {
                position_mm: uniform(rng, &spec::boom_stroke::POSITION),
                speed_mm_per_s: uniform(rng, &spec::boom_stroke::SPEED),
                status: pick(rng, StrokeStatus::ALL),
                error_code: rng.random(),
                counter: rng.random_range(0..16),
            };
            s.extend([
                ("Position", v.position_mm),
                ("Speed", v.speed_mm_per_s),
                ("Status", f64::from(v.status.raw())),
                ("MessageCounter", f64::from(v.counter)),
                ("ErrorCode", f64::from(v.error_code)),
            ]);
            Message::Stroke(cyl, v)
        }
        6 => {
            let neutral: bool = rng.random_bool(0.3);
            let feed = if neutral {
                rng.random_range(-JOYSTICK_NEUTRAL_TOLERANCE..=JOYSTICK_NEUTRAL_TOLERANCE)
            } else {
                rng.random_range(-1.0..=1.0)
            };
            let boom: f64 = rng.random_range(-1.0..=1.0);
            let v = JoystickState {
                feed_axis: feed,
                boom_axis: boom,
                feed_neutral: neutral,
                boom_neutral: false,
                enable: pick(rng, Button::ALL),
                boom_not_available: false,
            };
            s.extend([
                ("YAxisNeutralStatus", b(neutral)),
                ("YAxisBackNegativeStatus", b(feed < 0.0)),
                ("YAxisForwardPositiveStatus", b(feed > 0.0)),
                ("YAxisPosition", feed.abs() * 100.0),
                ("XAxisNeutralStatus", 0.0),
                ("XAxisLeftNegativeStatus", b(boom < 0.0)),
                ("XAxisRightPositiveStatus", b(boom > 0.0)),
                ("XAxisPosition", boom.abs() * 100.0),
                ("Button1", f64::from(v.enable.raw())),
                // Unused by the daemon: sent as "not available".
                ("Button2", 3.0),
                ("Button3", 3.0),
                ("Button4", 3.0),
                ("XAxisDetentStatus", 3.0),
                ("YAxisDetentStatus", 3.0),
            ]);
            Message::Joystick(v)
        }
        7 => {
            profile = pick(rng, &IntegrityProfile::ALL);
            let v = ValveCommand {
                current_ma: [
                    uniform(rng, &spec::valve_cmd::BOOM_CURRENT),
                    uniform(rng, &spec::valve_cmd::ARM_CURRENT),
                    uniform(rng, &spec::valve_cmd::TILT_CURRENT),
                ],
                enabled: [rng.random(), rng.random(), rng.random()],
                counter: rng.random_range(0..profile.counter_modulus()),
            };
            s.extend([
                ("BoomCurrent", v.current_ma[0]),
                ("ArmCurrent", v.current_ma[1]),
                ("TiltCurrent", v.current_ma[2]),
                ("IntegrityLayout", f64::from(profile.layout_bit())),
            ]);
            if profile == IntegrityProfile::Crc8 {
                s.extend([
                    ("BoomEnableFlag", b(v.enabled[0])),
                    ("ArmEnableFlag", b(v.enabled[1])),
                    ("TiltEnableFlag", b(v.enabled[2])),
                    ("E2eCounter", f64::from(v.counter)),
                ]);
            } else {
                s.extend([
                    ("BoomEnable", b(v.enabled[0])),
                    ("ArmEnable", b(v.enabled[1])),
                    ("TiltEnable", b(v.enabled[2])),
                    ("MessageCounter", f64::from(v.counter)),
                ]);
            }
            // E2eCrc / MessageChecksum are checked separately (they are not inputs).
            Message::ValveCommand(v)
        }
        8 => {
            let v = ValveStatus {
                measured_ma: [
                    uniform(rng, &spec::valve_status::BOOM_CURRENT_MEASURED),
                    uniform(rng, &spec::valve_status::ARM_CURRENT_MEASURED),
                    uniform(rng, &spec::valve_status::TILT_CURRENT_MEASURED),
                ],
                state: pick(rng, DriverState::ALL),
                reason: pick(rng, ReasonCode::ALL),
                counter: rng.random_range(0..16),
            };
            s.extend([
                ("BoomCurrentMeasured", v.measured_ma[0]),
                ("ArmCurrentMeasured", v.measured_ma[1]),
                ("TiltCurrentMeasured", v.measured_ma[2]),
                ("DriverState", f64::from(v.state.raw())),
                ("MessageCounter", f64::from(v.counter)),
                ("ReasonCode", f64::from(v.reason.raw())),
            ]);
            Message::ValveStatus(v)
        }
        9 => {
            let v = DaemonStatus {
                mode: pick(rng, DaemonMode::ALL),
                counter: rng.random_range(0..16),
                active_fault: rng.random(),
                feed_coordinate_mm: uniform(rng, &spec::daemon_status::FEED_COORDINATE),
                feed_rate_mm_per_s: uniform(rng, &spec::daemon_status::FEED_RATE),
                reach_status: pick(rng, ReachStatus::ALL),
                enable_held: rng.random(),
                joystick_neutral: rng.random(),
                aligned: rng.random(),
                valves_enabled: rng.random(),
            };
            s.extend([
                ("Mode", f64::from(v.mode.raw())),
                ("MessageCounter", f64::from(v.counter)),
                ("ActiveFault", f64::from(v.active_fault)),
                ("FeedCoordinate", v.feed_coordinate_mm),
                ("FeedRate", v.feed_rate_mm_per_s),
                ("ReachStatus", f64::from(v.reach_status.raw())),
                ("EnableHeld", b(v.enable_held)),
                ("JoystickNeutral", b(v.joystick_neutral)),
                ("Aligned", b(v.aligned)),
                ("ValvesEnabled", b(v.valves_enabled)),
            ]);
            Message::DaemonStatus(v)
        }
        10 => {
            let v = DaemonTracking {
                lateral_deviation_mm: uniform(rng, &spec::daemon_tracking::LATERAL_DEVIATION),
                orientation_error_deg: uniform(rng, &spec::daemon_tracking::ORIENTATION_ERROR),
                boom_error_deg: uniform(rng, &spec::daemon_tracking::BOOM_ERROR),
                arm_error_deg: uniform(rng, &spec::daemon_tracking::ARM_ERROR),
            };
            s.extend([
                ("LateralDeviation", v.lateral_deviation_mm),
                ("OrientationError", v.orientation_error_deg),
                ("BoomError", v.boom_error_deg),
                ("ArmError", v.arm_error_deg),
            ]);
            Message::DaemonTracking(v)
        }
        11 => {
            let v = DaemonSetpoints {
                boom_angle_deg: uniform(rng, &spec::daemon_setpoints::BOOM_ANGLE_SETPOINT),
                arm_angle_deg: uniform(rng, &spec::daemon_setpoints::ARM_ANGLE_SETPOINT),
                line_angle_deg: uniform(rng, &spec::daemon_setpoints::LINE_ANGLE),
                line_normal_distance_mm: uniform(
                    rng,
                    &spec::daemon_setpoints::LINE_NORMAL_DISTANCE,
                ),
            };
            s.extend([
                ("BoomAngleSetpoint", v.boom_angle_deg),
                ("ArmAngleSetpoint", v.arm_angle_deg),
                ("LineAngle", v.line_angle_deg),
                ("LineNormalDistance", v.line_normal_distance_mm),
            ]);
            Message::DaemonSetpoints(v)
        }
        12 | 16 => {
            let v = Dm1 {
                lamps: Dm1Lamps {
                    protect: pick(rng, LampStatus::ALL),
                    amber_warning: pick(rng, LampStatus::ALL),
                    red_stop: pick(rng, LampStatus::ALL),
                    malfunction: pick(rng, LampStatus::ALL),
                },
                spn: rng.random_range(0..(1 << 19)),
                fmi: rng.random_range(0..=31),
                occurrence_count: rng.random_range(0..=126),
            };
            s.extend([
                ("ProtectLampStatus", f64::from(v.lamps.protect.raw())),
                (
                    "AmberWarningLampStatus",
                    f64::from(v.lamps.amber_warning.raw()),
                ),
                ("RedStopLampStatus", f64::from(v.lamps.red_stop.raw())),
                (
                    "MalfunctionIndicatorLampStatus",
                    f64::from(v.lamps.malfunction.raw()),
                ),
                ("FlashProtectLamp", 3.0),
                ("FlashAmberWarningLamp", 3.0),
                ("FlashRedStopLamp", 3.0),
                ("FlashMalfunctionIndicatorLamp", 3.0),
                // The DBC comment: SPN = Dtc1SpnLow + 65536 * Dtc1SpnHigh.
                ("Dtc1SpnLow", f64::from(v.spn % 65536)),
                ("Dtc1SpnHigh", f64::from(v.spn / 65536)),
                ("Dtc1Fmi", f64::from(v.fmi)),
                ("Dtc1OccurrenceCount", f64::from(v.occurrence_count)),
                ("Dtc1SpnConversionMethod", 0.0),
            ]);
            if which == 12 {
                Message::Dm1(v)
            } else {
                Message::Dm2(v)
            }
        }
        13 => {
            let v = SimSync {
                cycle_index: rng.random(),
                sim_time_ms: rng.random(),
            };
            s.extend([
                ("CycleIndex", f64::from(v.cycle_index)),
                ("SimTime", f64::from(v.sim_time_ms)),
            ]);
            Message::SimSync(v)
        }
        14 => {
            let counters_valid: bool = rng.random();
            let v = DaemonDiag {
                can_state: pick(rng, CanControllerState::ALL),
                link_up: rng.random(),
                error_counters: counters_valid.then(|| (rng.random(), rng.random())),
                decode_rate_held_past_cause: rng.random(),
                bus_error_rate_held_past_cause: rng.random(),
                overrun_rate_held_past_cause: rng.random(),
                link_watched: rng.random(),
                feed_withheld: pick(rng, FeedWithheldReason::ALL),
                counter: rng.random_range(0..16),
                decode_bucket_level: uniform(rng, &spec::daemon_diag::DECODE_BUCKET_LEVEL),
                rate_fault_clear_s: uniform(rng, &spec::daemon_diag::RATE_FAULT_CLEAR_TIME),
                decode_errors: rng.random(),
                bus_down_events: rng.random(),
            };
            let (tx, rx) = v.error_counters.unwrap_or((0, 0));
            s.extend([
                ("CanState", f64::from(v.can_state.raw())),
                ("LinkUp", b(v.link_up)),
                ("ErrorCountersValid", b(counters_valid)),
                ("TxErrorCounter", f64::from(tx)),
                ("RxErrorCounter", f64::from(rx)),
                ("DecodeRateHeldPastCause", b(v.decode_rate_held_past_cause)),
                (
                    "BusErrorRateHeldPastCause",
                    b(v.bus_error_rate_held_past_cause),
                ),
                ("LinkWatched", b(v.link_watched)),
                (
                    "OverrunRateHeldPastCause",
                    b(v.overrun_rate_held_past_cause),
                ),
                ("FeedWithheldReason", f64::from(v.feed_withheld.raw())),
                ("MessageCounter", f64::from(v.counter)),
                ("DecodeBucketLevel", v.decode_bucket_level),
                ("RateFaultClearTime", v.rate_fault_clear_s),
                ("DecodeErrors", f64::from(v.decode_errors)),
                ("BusDownEvents", f64::from(v.bus_down_events)),
            ]);
            Message::DaemonDiag(v)
        }
        15 => {
            let v = DaemonErrorCounts {
                bus_off: rng.random(),
                error_passive: rng.random(),
                warning: rng.random(),
                protocol: rng.random(),
                ack: rng.random(),
                lost_arbitration: rng.random(),
                overflow: rng.random(),
                restarted: rng.random(),
            };
            s.extend([
                ("BusOffCount", f64::from(v.bus_off)),
                ("ErrorPassiveCount", f64::from(v.error_passive)),
                ("WarningCount", f64::from(v.warning)),
                ("ProtocolCount", f64::from(v.protocol)),
                ("AckCount", f64::from(v.ack)),
                ("LostArbitrationCount", f64::from(v.lost_arbitration)),
                ("OverflowCount", f64::from(v.overflow)),
                ("RestartedCount", f64::from(v.restarted)),
            ]);
            Message::DaemonErrorCounts(v)
        }
        17 | 18 => {
            let name = J1939Name {
                identity_number: rng.random_range(0..(1 << 21)),
                manufacturer_code: rng.random_range(0..(1 << 11)),
                ecu_instance: rng.random_range(0..8),
                function_instance: rng.random_range(0..32),
                function: rng.random(),
                vehicle_system: rng.random_range(0..128),
                vehicle_system_instance: rng.random_range(0..16),
                industry_group: rng.random_range(0..8),
                arbitrary_address_capable: rng.random(),
            };
            s.extend([
                ("IdentityNumber", f64::from(name.identity_number)),
                ("ManufacturerCode", f64::from(name.manufacturer_code)),
                ("EcuInstance", f64::from(name.ecu_instance)),
                ("FunctionInstance", f64::from(name.function_instance)),
                ("Function", f64::from(name.function)),
                ("NameReserved", 0.0),
                ("VehicleSystem", f64::from(name.vehicle_system)),
                (
                    "VehicleSystemInstance",
                    f64::from(name.vehicle_system_instance),
                ),
                ("IndustryGroup", f64::from(name.industry_group)),
                ("ArbitraryAddressCapable", b(name.arbitrary_address_capable)),
            ]);
            let source_address = if which == 17 { 0xA0 } else { 0xFE };
            Message::AddressClaimed(AddressClaim {
                source_address,
                name,
            })
        }
        19 => {
            let pgn = rng.random_range(0..(1 << 18));
            s.push(("RequestedPgn", f64::from(pgn)));
            Message::Request(Request {
                source_address: 0xF9,
                destination: 0xA0,
                pgn,
            })
        }
        20 => {
            let v = Acknowledgment {
                control: pick(
                    rng,
                    &[
                        AckControl::Ack,
                        AckControl::Nack,
                        AckControl::AccessDenied,
                        AckControl::CannotRespond,
                    ],
                ),
                group_function: rng.random(),
                address: rng.random_range(0..=253),
                pgn: rng.random_range(0..(1 << 18)),
            };
            s.extend([
                ("ControlByte", f64::from(v.control.raw())),
                ("GroupFunction", f64::from(v.group_function)),
                ("AckAddress", f64::from(v.address)),
                ("AckPgn", f64::from(v.pgn)),
            ]);
            Message::Acknowledgment(v)
        }
        21 => {
            let v = TpCmBam {
                total_size: rng.random_range(9..=1785),
                packets: rng.random_range(2..=255),
                pgn: rng.random_range(0..(1 << 18)),
            };
            s.extend([
                ("ControlByte", 32.0),
                ("TotalSize", f64::from(v.total_size)),
                ("PacketCount", f64::from(v.packets)),
                ("TransferPgn", f64::from(v.pgn)),
            ]);
            Message::TpCm(v)
        }
        22 => {
            let v = TpDt {
                sequence: rng.random_range(1..=255),
                data: rng.random(),
            };
            s.push(("SequenceNumber", f64::from(v.sequence)));
            for (k, byte) in v.data.iter().enumerate() {
                let name: &'static str = [
                    "PacketByte1",
                    "PacketByte2",
                    "PacketByte3",
                    "PacketByte4",
                    "PacketByte5",
                    "PacketByte6",
                    "PacketByte7",
                ][k];
                s.push((name, f64::from(*byte)));
            }
            Message::TpDt(v)
        }
        23..=25 => {
            // One coil per section at a time, or both zero; enabled or off.
            let section = Cylinder::ALL[which - 23];
            let current = uniform(rng, &spec::ax_valve_cmd_boom::EXTEND_CURRENT);
            let v = match rng.random_range(0..3) {
                0 => PropBCommand {
                    enabled: true,
                    extend_ma: current,
                    retract_ma: 0.0,
                },
                1 => PropBCommand {
                    enabled: true,
                    extend_ma: 0.0,
                    retract_ma: current,
                },
                _ => PropBCommand {
                    enabled: false,
                    extend_ma: 0.0,
                    retract_ma: 0.0,
                },
            };
            s.extend([
                ("MsgIdentifier", 12.0),
                ("OutputStatus", b(v.enabled)),
                ("ExtendCurrent", v.extend_ma),
                ("RetractCurrent", v.retract_ma),
            ]);
            Message::AxValveCommand(section, v)
        }
        26..=31 => {
            let k = which - 26;
            let section = Cylinder::ALL[k / 2];
            let side = CoilSide::ALL[k % 2];
            let v = PropBFeedback {
                enabled: rng.random(),
                setpoint_ma: uniform(rng, &spec::ax_valve_fb_boom_extend::OUTPUT_SETPOINT),
            };
            s.extend([
                ("MsgIdentifier", 15.0),
                ("OutputStatus", b(v.enabled)),
                ("OutputSetpoint", v.setpoint_ma),
            ]);
            Message::AxValveFeedback(section, side, v)
        }
        32 => {
            let p =
                |rng: &mut ChaCha8Rng| uniform(rng, &spec::cylinder_pressures::BOOM_CAP_PRESSURE);
            let v = CylinderPressures {
                boom_cap_bar: p(rng),
                boom_rod_bar: p(rng),
                arm_cap_bar: p(rng),
                arm_rod_bar: p(rng),
                status: pick(rng, PressureStatus::ALL),
                counter: rng.random_range(0..16),
            };
            s.extend([
                ("BoomCapPressure", v.boom_cap_bar),
                ("BoomRodPressure", v.boom_rod_bar),
                ("ArmCapPressure", v.arm_cap_bar),
                ("ArmRodPressure", v.arm_rod_bar),
                ("Status", f64::from(v.status.raw())),
                ("MessageCounter", f64::from(v.counter)),
            ]);
            Message::CylinderPressures(v)
        }
        _ => {
            let v = SimFaultCmd {
                kind: pick(rng, FaultKind::ALL),
                target: pick(rng, FaultTarget::ALL),
                value: uniform(rng, &spec::sim_fault_cmd::VALUE),
            };
            s.extend([
                ("FaultKind", f64::from(v.kind.raw())),
                ("Target", f64::from(v.target.raw())),
                ("Value", v.value),
            ]);
            Message::SimFaultCmd(v)
        }
    };
    (msg, s, profile)
}

fn run_cantools(frames_path: &PathBuf) -> serde_json::Value {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let output = Command::new("python3")
        .arg(root.join("tests/cantools_check.py"))
        .arg(root.join("dbc/sheetpiler.dbc"))
        .arg(frames_path)
        .output()
        .unwrap_or_else(|e| {
            panic!("cannot run python3 ({e}); install Python 3 and {INSTALL_HINT}")
        });
    let stderr = String::from_utf8_lossy(&output.stderr);
    match output.status.code() {
        Some(0) => {}
        Some(3) => panic!("cantools missing: {INSTALL_HINT}\n{stderr}"),
        _ => panic!("cantools_check.py failed ({}):\n{stderr}", output.status),
    }
    serde_json::from_slice(&output.stdout).expect("cantools_check.py printed no JSON")
}

#[test]
fn cantools_decodes_rust_frames_to_the_same_physical_values() {
    let addrs = Addresses::default();
    let mut rng = ChaCha8Rng::seed_from_u64(0x5EE7_F11E);
    let mut cases = Vec::new();
    for which in 0..spec::ALL.len() {
        for _ in 0..SAMPLES {
            let (msg, expected, profile) = sample(&mut rng, which);
            let frame = encode_with(&msg, &addrs, profile)
                .unwrap_or_else(|e| panic!("encode {msg:?}: {e}"));
            cases.push((msg, expected, frame, profile));
        }
    }

    let path = std::env::temp_dir().join(format!("sheetpiler-cantools-{}.txt", std::process::id()));
    {
        let mut f = std::fs::File::create(&path).unwrap();
        for (_, _, frame, _) in &cases {
            let hex: String = frame.payload().iter().map(|b| format!("{b:02X}")).collect();
            writeln!(f, "{:08X} {hex}", frame.id).unwrap();
        }
    }
    let json = run_cantools(&path);
    let _ = std::fs::remove_file(&path);
    println!("cantools {}", json["cantools_version"]);

    let decoded = json["frames"].as_array().expect("frames array");
    assert_eq!(decoded.len(), cases.len());
    let mut seen: BTreeMap<&str, usize> = BTreeMap::new();
    let mut profiles_seen = Vec::new();
    for ((msg, expected, frame, profile), got) in cases.iter().zip(decoded) {
        let spec: &MessageSpec = msg.spec();
        assert_eq!(got["name"], spec.name, "frame {frame:?}");
        let signals = got["signals"].as_object().expect("signals object");
        // Every DBC signal of the frame's layout is compared, except the check (compared
        // with Python's own computation below).
        let mut names: Vec<&str> = expected.iter().map(|(n, _)| *n).collect();
        let layout = u64::from(profile.layout_bit());
        if spec.name == "ValveCmd" {
            names.push(if layout == 0 {
                "E2eCrc"
            } else {
                "MessageChecksum"
            });
        }
        names.sort_unstable();
        let mut dbc_names: Vec<&str> = spec
            .signals
            .iter()
            .filter(|s| s.layout.is_none_or(|l| l == layout))
            .map(|s| s.name)
            .collect();
        dbc_names.sort_unstable();
        assert_eq!(
            names, dbc_names,
            "{}: test must cover every signal",
            spec.name
        );
        for (name, want) in expected {
            let sig = spec.signal(name).unwrap();
            let have = signals[*name]
                .as_f64()
                .unwrap_or_else(|| panic!("{}.{name} not numeric: {}", spec.name, signals[*name]));
            let tol = sig.factor / 2.0 + 1e-9 * want.abs().max(1.0);
            assert!(
                (have - want).abs() <= tol,
                "{}.{name}: Rust sent {want}, cantools decoded {have} (step {})",
                spec.name,
                sig.factor
            );
        }
        if spec.name == "ValveCmd" {
            // The check Rust sent is the one Python computes from the DBC's definition.
            let checks = &got["checks"];
            let (carried, python) = match profile {
                IntegrityProfile::Crc8 => (signals["E2eCrc"].as_f64(), checks["crc8"].as_f64()),
                IntegrityProfile::Xbr => {
                    (signals["MessageChecksum"].as_f64(), checks["xbr"].as_f64())
                }
                IntegrityProfile::Spn4206_4207 => (
                    signals["MessageChecksum"].as_f64(),
                    checks["spn4207"].as_f64(),
                ),
            };
            assert_eq!(carried, python, "{profile}: {frame:?}");
            profiles_seen.push(*profile);
        }
        *seen.entry(spec.name).or_default() += 1;
    }
    assert_eq!(
        seen.len(),
        spec::ALL.len(),
        "every message was checked: {seen:?}"
    );
    for p in IntegrityProfile::ALL {
        assert!(profiles_seen.contains(&p), "no ValveCmd in profile {p}");
    }
}
