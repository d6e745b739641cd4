//! Round trips of every message over the full signal ranges of the DBC, and rounding to the
//! nearest raw value (not truncation), through the public codec API.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use proptest::prelude::*;
use sheetpiler::can::scale::{to_physical, to_raw};
use sheetpiler::can::spec::{self, SignalSpec};
use sheetpiler::can::{
    Addresses, Button, Cylinder, CylinderPressures, DaemonMode, DaemonSetpoints, DaemonStatus,
    DaemonTracking, Dm1, Dm1Lamps, DriverState, FaultKind, FaultTarget, FigureOfMerit, Inclination,
    IntegrityProfile, JOYSTICK_NEUTRAL_TOLERANCE, JoystickState, LampStatus, Link, Message,
    PressureStatus, ReachStatus, ReasonCode, SimFaultCmd, SimSync, Stroke, StrokeStatus,
    ValveCommand, ValveStatus, decode, decode_with, encode, encode_with,
};

/// A physical value anywhere in the signal's DBC range, its ends included.
fn in_range(sig: SignalSpec) -> impl Strategy<Value = f64> {
    prop_oneof![
        1 => Just(sig.min),
        1 => Just(sig.max),
        8 => sig.min..=sig.max,
    ]
}

/// Decoding must give the value back within half a raw step (rounding to nearest); the
/// 1e-9 relative slack only absorbs the f64 representation of the factor.
fn assert_close(sig: &SignalSpec, sent: f64, got: f64) {
    let tol = sig.factor / 2.0 + 1e-9 * sent.abs().max(1.0);
    assert!(
        (sent - got).abs() <= tol,
        "{}.{}: sent {sent}, got {got}, more than half a step ({}) apart",
        sig.message,
        sig.name,
        sig.factor
    );
}

fn round_trip(msg: &Message) -> Message {
    let addrs = Addresses::default();
    let frame = encode(msg, &addrs).unwrap_or_else(|e| panic!("encode {msg:?}: {e}"));
    assert_eq!(frame.len, 8);
    decode(&frame, &addrs).unwrap_or_else(|e| panic!("decode {msg:?} from {frame:?}: {e}"))
}

fn any_of<T: Copy + std::fmt::Debug + 'static>(all: &'static [T]) -> impl Strategy<Value = T> {
    proptest::sample::select(all)
}

fn link() -> impl Strategy<Value = Link> {
    any_of(&Link::ALL)
}

fn cylinder() -> impl Strategy<Value = Cylinder> {
    any_of(&Cylinder::ALL)
}

/// A joystick axis with its neutral switch: set only within the neutral tolerance.
fn axis(sig: SignalSpec) -> impl Strategy<Value = (f64, bool)> {
    // The axis range is the position range (%) scaled to a fraction, both signs.
    let full = sig.max / 100.0;
    prop_oneof![
        (-full..=full).prop_map(|a| (a, false)),
        (-JOYSTICK_NEUTRAL_TOLERANCE..=JOYSTICK_NEUTRAL_TOLERANCE).prop_map(|a| (a, true)),
        Just((full, false)),
        Just((-full, false)),
        Just((0.0, true)),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn inclination(
        link in link(),
        pitch in in_range(spec::boom_incl::PITCH_ANGLE),
        roll in in_range(spec::boom_incl::ROLL_ANGLE),
        comp in 0u8..=3,
        pitch_fom in any_of(FigureOfMerit::ALL),
        roll_fom in any_of(FigureOfMerit::ALL),
        latency in in_range(spec::boom_incl::MEASUREMENT_LATENCY),
    ) {
        let v = Inclination {
            pitch_deg: Some(pitch),
            roll_deg: Some(roll),
            pitch_compensation: comp,
            pitch_fom,
            roll_fom,
            latency_ms: Some(latency),
        };
        let Message::Inclination(l, back) = round_trip(&Message::Inclination(link, v)) else {
            panic!("not an inclination");
        };
        prop_assert_eq!(l, link);
        assert_close(&spec::boom_incl::PITCH_ANGLE, pitch, back.pitch_deg.unwrap());
        assert_close(&spec::boom_incl::ROLL_ANGLE, roll, back.roll_deg.unwrap());
        assert_close(&spec::boom_incl::MEASUREMENT_LATENCY, latency, back.latency_ms.unwrap());
        prop_assert_eq!(back.pitch_compensation, comp);
        prop_assert_eq!(back.pitch_fom, pitch_fom);
        prop_assert_eq!(back.roll_fom, roll_fom);
    }

    #[test]
    fn stroke(
        cyl in cylinder(),
        position in in_range(spec::boom_stroke::POSITION),
        speed in in_range(spec::boom_stroke::SPEED),
        status in any_of(StrokeStatus::ALL),
        error_code in any::<u8>(),
        counter in 0u8..16,
    ) {
        let v = Stroke { position_mm: position, speed_mm_per_s: speed, status, error_code, counter };
        let Message::Stroke(c, back) = round_trip(&Message::Stroke(cyl, v)) else {
            panic!("not a stroke");
        };
        prop_assert_eq!(c, cyl);
        assert_close(&spec::boom_stroke::POSITION, position, back.position_mm);
        assert_close(&spec::boom_stroke::SPEED, speed, back.speed_mm_per_s);
        prop_assert_eq!((back.status, back.error_code, back.counter), (status, error_code, counter));
    }

    #[test]
    fn cylinder_pressures(
        p in prop::array::uniform4(in_range(spec::cylinder_pressures::BOOM_CAP_PRESSURE)),
        status in any_of(PressureStatus::ALL),
        counter in 0u8..16,
    ) {
        let v = CylinderPressures {
            boom_cap_bar: p[0], boom_rod_bar: p[1], arm_cap_bar: p[2], arm_rod_bar: p[3],
            status, counter,
        };
        let Message::CylinderPressures(back) = round_trip(&Message::CylinderPressures(v)) else {
            panic!("not a pressure frame");
        };
        let sig = &spec::cylinder_pressures::BOOM_CAP_PRESSURE;
        assert_close(sig, p[0], back.boom_cap_bar);
        assert_close(sig, p[1], back.boom_rod_bar);
        assert_close(sig, p[2], back.arm_cap_bar);
        assert_close(sig, p[3], back.arm_rod_bar);
        prop_assert_eq!((back.status, back.counter), (status, counter));
    }

    #[test]
    fn joystick(
        (feed, feed_neutral) in axis(spec::joystick::Y_AXIS_POSITION),
        (boom, boom_neutral) in axis(spec::joystick::X_AXIS_POSITION),
        enable in any_of(Button::ALL),
    ) {
        let v = JoystickState { feed_axis: feed, boom_axis: boom, feed_neutral, boom_neutral, enable, boom_not_available: false };
        let Message::Joystick(back) = round_trip(&Message::Joystick(v)) else {
            panic!("not a joystick");
        };
        // One raw step of the axis is the position step in % as a fraction.
        let step = SignalSpec { factor: spec::joystick::Y_AXIS_POSITION.factor / 100.0, ..spec::joystick::Y_AXIS_POSITION };
        assert_close(&step, feed, back.feed_axis);
        assert_close(&step, boom, back.boom_axis);
        prop_assert!(back.feed_axis * feed >= 0.0, "feed sign flipped: {} -> {}", feed, back.feed_axis);
        prop_assert!(back.boom_axis * boom >= 0.0, "boom sign flipped: {} -> {}", boom, back.boom_axis);
        prop_assert_eq!((back.feed_neutral, back.boom_neutral, back.enable), (feed_neutral, boom_neutral, enable));
    }

    #[test]
    fn valve_command(
        currents in [in_range(spec::valve_cmd::BOOM_CURRENT), in_range(spec::valve_cmd::ARM_CURRENT), in_range(spec::valve_cmd::TILT_CURRENT)],
        enabled in any::<[bool; 3]>(),
        counter in 0u8..16,
        profile in any_of(&IntegrityProfile::ALL),
    ) {
        // Every integrity profile, with a counter in its range (0..=7 for SPN 4206).
        let counter = counter % profile.counter_modulus();
        let v = ValveCommand { current_ma: currents, enabled, counter };
        let addrs = Addresses::default();
        let frame = encode_with(&Message::ValveCommand(v), &addrs, profile).unwrap();
        let Ok(Message::ValveCommand(back)) = decode_with(&frame, &addrs, profile) else {
            panic!("{profile}: {frame:?} does not decode");
        };
        for (i, sig) in [spec::valve_cmd::BOOM_CURRENT, spec::valve_cmd::ARM_CURRENT, spec::valve_cmd::TILT_CURRENT].iter().enumerate() {
            assert_close(sig, currents[i], back.current_ma[i]);
        }
        prop_assert_eq!((back.enabled, back.counter), (enabled, counter));
    }

    #[test]
    fn ax_valve_command(
        section in cylinder(),
        current in -1500.0f64..=1500.0,
        enabled in any::<bool>(),
    ) {
        let v = sheetpiler::can::PropBCommand::from_signed(current, enabled);
        let Message::AxValveCommand(s, back) = round_trip(&Message::AxValveCommand(section, v)) else {
            panic!("not an Axiomatic command");
        };
        prop_assert_eq!((s, back.enabled), (section, enabled));
        let sig = spec::ax_valve_cmd_boom::EXTEND_CURRENT;
        assert_close(&sig, v.extend_ma, back.extend_ma);
        assert_close(&sig, v.retract_ma, back.retract_ma);
        // The signed current survives to the bus's 1 mA, and never on both coils.
        prop_assert!(back.extend_ma.abs() < f64::EPSILON || back.retract_ma.abs() < f64::EPSILON);
        if enabled {
            prop_assert!((back.signed_ma() - current).abs() <= 0.5 + 1e-9);
        } else {
            prop_assert!(back.signed_ma().abs() < f64::EPSILON);
        }
    }

    #[test]
    fn ax_valve_feedback(
        section in cylinder(),
        extend in any::<bool>(),
        setpoint in in_range(spec::ax_valve_fb_boom_extend::OUTPUT_SETPOINT),
        enabled in any::<bool>(),
    ) {
        let side = if extend { sheetpiler::can::CoilSide::Extend } else { sheetpiler::can::CoilSide::Retract };
        let v = sheetpiler::can::PropBFeedback { enabled, setpoint_ma: setpoint };
        let Message::AxValveFeedback(s, d, back) = round_trip(&Message::AxValveFeedback(section, side, v)) else {
            panic!("not an Axiomatic feedback");
        };
        prop_assert_eq!((s, d, back.enabled), (section, side, enabled));
        assert_close(&spec::ax_valve_fb_boom_extend::OUTPUT_SETPOINT, setpoint, back.setpoint_ma);
    }

    #[test]
    fn valve_status(
        measured in [in_range(spec::valve_status::BOOM_CURRENT_MEASURED), in_range(spec::valve_status::ARM_CURRENT_MEASURED), in_range(spec::valve_status::TILT_CURRENT_MEASURED)],
        state in any_of(DriverState::ALL),
        reason in any_of(ReasonCode::ALL),
        counter in 0u8..16,
    ) {
        let v = ValveStatus { measured_ma: measured, state, reason, counter };
        let Message::ValveStatus(back) = round_trip(&Message::ValveStatus(v)) else {
            panic!("not a valve status");
        };
        for (i, sig) in [spec::valve_status::BOOM_CURRENT_MEASURED, spec::valve_status::ARM_CURRENT_MEASURED, spec::valve_status::TILT_CURRENT_MEASURED].iter().enumerate() {
            assert_close(sig, measured[i], back.measured_ma[i]);
        }
        prop_assert_eq!((back.state, back.reason, back.counter), (state, reason, counter));
    }

    #[test]
    fn daemon_status(
        mode in any_of(DaemonMode::ALL),
        counter in 0u8..16,
        active_fault in any::<u8>(),
        coord in in_range(spec::daemon_status::FEED_COORDINATE),
        rate in in_range(spec::daemon_status::FEED_RATE),
        reach in any_of(ReachStatus::ALL),
        flags in any::<[bool; 4]>(),
    ) {
        let v = DaemonStatus {
            mode, counter, active_fault,
            feed_coordinate_mm: coord,
            feed_rate_mm_per_s: rate,
            reach_status: reach,
            enable_held: flags[0], joystick_neutral: flags[1], aligned: flags[2], valves_enabled: flags[3],
        };
        let Message::DaemonStatus(back) = round_trip(&Message::DaemonStatus(v)) else {
            panic!("not a daemon status");
        };
        assert_close(&spec::daemon_status::FEED_COORDINATE, coord, back.feed_coordinate_mm);
        assert_close(&spec::daemon_status::FEED_RATE, rate, back.feed_rate_mm_per_s);
        prop_assert_eq!((back.mode, back.counter, back.active_fault, back.reach_status), (mode, counter, active_fault, reach));
        prop_assert_eq!([back.enable_held, back.joystick_neutral, back.aligned, back.valves_enabled], flags);
    }

    #[test]
    fn daemon_tracking(
        lat in in_range(spec::daemon_tracking::LATERAL_DEVIATION),
        ori in in_range(spec::daemon_tracking::ORIENTATION_ERROR),
        boom in in_range(spec::daemon_tracking::BOOM_ERROR),
        arm in in_range(spec::daemon_tracking::ARM_ERROR),
    ) {
        let v = DaemonTracking { lateral_deviation_mm: lat, orientation_error_deg: ori, boom_error_deg: boom, arm_error_deg: arm };
        let Message::DaemonTracking(back) = round_trip(&Message::DaemonTracking(v)) else {
            panic!("not daemon tracking");
        };
        assert_close(&spec::daemon_tracking::LATERAL_DEVIATION, lat, back.lateral_deviation_mm);
        assert_close(&spec::daemon_tracking::ORIENTATION_ERROR, ori, back.orientation_error_deg);
        assert_close(&spec::daemon_tracking::BOOM_ERROR, boom, back.boom_error_deg);
        assert_close(&spec::daemon_tracking::ARM_ERROR, arm, back.arm_error_deg);
    }

    #[test]
    fn daemon_setpoints(
        boom in in_range(spec::daemon_setpoints::BOOM_ANGLE_SETPOINT),
        arm in in_range(spec::daemon_setpoints::ARM_ANGLE_SETPOINT),
        line in in_range(spec::daemon_setpoints::LINE_ANGLE),
        dist in in_range(spec::daemon_setpoints::LINE_NORMAL_DISTANCE),
    ) {
        let v = DaemonSetpoints { boom_angle_deg: boom, arm_angle_deg: arm, line_angle_deg: line, line_normal_distance_mm: dist };
        let Message::DaemonSetpoints(back) = round_trip(&Message::DaemonSetpoints(v)) else {
            panic!("not daemon setpoints");
        };
        assert_close(&spec::daemon_setpoints::BOOM_ANGLE_SETPOINT, boom, back.boom_angle_deg);
        assert_close(&spec::daemon_setpoints::ARM_ANGLE_SETPOINT, arm, back.arm_angle_deg);
        assert_close(&spec::daemon_setpoints::LINE_ANGLE, line, back.line_angle_deg);
        assert_close(&spec::daemon_setpoints::LINE_NORMAL_DISTANCE, dist, back.line_normal_distance_mm);
    }

    #[test]
    fn dm1(
        lamps in [any_of(LampStatus::ALL), any_of(LampStatus::ALL), any_of(LampStatus::ALL), any_of(LampStatus::ALL)],
        spn in 0u32..(1 << 19),
        fmi in 0u8..=31,
        occurrence_count in 0u8..=126,
    ) {
        let v = Dm1 {
            lamps: Dm1Lamps { protect: lamps[0], amber_warning: lamps[1], red_stop: lamps[2], malfunction: lamps[3] },
            spn, fmi, occurrence_count,
        };
        prop_assert_eq!(round_trip(&Message::Dm1(v)), Message::Dm1(v));
    }

    #[test]
    fn sim_sync(cycle_index in any::<u32>(), sim_time_ms in any::<u32>()) {
        let v = SimSync { cycle_index, sim_time_ms };
        prop_assert_eq!(round_trip(&Message::SimSync(v)), Message::SimSync(v));
    }

    #[test]
    fn sim_fault_cmd(
        kind in any_of(FaultKind::ALL),
        target in any_of(FaultTarget::ALL),
        value in in_range(spec::sim_fault_cmd::VALUE),
    ) {
        let v = SimFaultCmd { kind, target, value };
        let Message::SimFaultCmd(back) = round_trip(&Message::SimFaultCmd(v)) else {
            panic!("not a fault command");
        };
        assert_close(&spec::sim_fault_cmd::VALUE, value, back.value);
        prop_assert_eq!((back.kind, back.target), (kind, target));
    }

    /// For every scaled signal of the DBC: 0.4 raw steps above a raw value encodes to that
    /// raw value, 0.6 steps above to the next one (rounding, not truncation).
    #[test]
    fn every_signal_rounds_to_nearest(pick in any::<proptest::sample::Index>(), at in any::<proptest::sample::Index>()) {
        let signals: Vec<&SignalSpec> = spec::ALL.iter().flat_map(|m| m.signals.iter()).collect();
        let sig = signals[pick.index(signals.len())];
        prop_assume!(sig.raw_max > sig.raw_min);
        let span = usize::try_from(sig.raw_max - sig.raw_min).unwrap();
        let raw = sig.raw_min + i64::try_from(at.index(span)).unwrap();
        let base = to_physical(sig, raw);
        prop_assert_eq!(to_raw(sig, base).unwrap(), raw);
        prop_assert_eq!(to_raw(sig, base + 0.4 * sig.factor).unwrap(), raw, "{}.{} +0.4", sig.message, sig.name);
        prop_assert_eq!(to_raw(sig, base + 0.6 * sig.factor).unwrap(), raw + 1, "{}.{} +0.6", sig.message, sig.name);
    }
}

/// The same property through `encode`/`decode` for concrete values of the 24-bit and the
/// 16-bit signals, including negative values where truncation toward zero would differ.
#[test]
fn encode_rounds_physical_values_to_nearest_raw() {
    let addrs = Addresses::default();
    let pos = spec::boom_stroke::POSITION.factor;
    let speed = spec::boom_stroke::SPEED.factor;
    for (k, expect_next) in [(0.4, false), (0.6, true)] {
        let s = Stroke {
            position_mm: 1000.0 * pos + k * pos,
            speed_mm_per_s: -(50.0 * speed + k * speed),
            status: StrokeStatus::Ok,
            error_code: 0,
            counter: 0,
        };
        let f = encode(&Message::Stroke(Cylinder::Arm, s), &addrs).unwrap();
        let Message::Stroke(_, back) = decode(&f, &addrs).unwrap() else {
            panic!("not a stroke");
        };
        let raw_pos = (back.position_mm / pos).round();
        let raw_speed = (back.speed_mm_per_s / speed).round();
        let step = if expect_next { 1.0 } else { 0.0 };
        assert!(
            (raw_pos - (1000.0 + step)).abs() < 1e-9,
            "position {k}: raw {raw_pos}"
        );
        assert!(
            (raw_speed + (50.0 + step)).abs() < 1e-9,
            "speed {k}: raw {raw_speed}"
        );
    }
    let pitch = spec::boom_incl::PITCH_ANGLE;
    for (k, expected_raw) in [(0.4, 8_200_000), (0.6, 8_200_001)] {
        let v = Inclination {
            pitch_deg: Some(to_physical(&pitch, 8_200_000) + k * pitch.factor),
            roll_deg: Some(0.0),
            pitch_compensation: 1,
            pitch_fom: FigureOfMerit::FullyFunctional,
            roll_fom: FigureOfMerit::FullyFunctional,
            latency_ms: Some(0.0),
        };
        let f = encode(&Message::Inclination(Link::Piler, v), &addrs).unwrap();
        let raw = u32::from_le_bytes([f.data[0], f.data[1], f.data[2], 0]);
        assert_eq!(raw, expected_raw, "pitch +{k} step");
    }
}

#[test]
fn every_message_of_the_dbc_is_covered() {
    // One value per message, checked against the DBC's list, so a new DBC message without
    // a codec shows up here.
    let addrs = Addresses::default();
    let zero_incl = Inclination {
        pitch_deg: Some(0.0),
        roll_deg: Some(0.0),
        pitch_compensation: 0,
        pitch_fom: FigureOfMerit::FullyFunctional,
        roll_fom: FigureOfMerit::FullyFunctional,
        latency_ms: Some(0.0),
    };
    let zero_stroke = Stroke {
        position_mm: 0.0,
        speed_mm_per_s: 0.0,
        status: StrokeStatus::Ok,
        error_code: 0,
        counter: 0,
    };
    let mut msgs: Vec<Message> = Link::ALL
        .iter()
        .map(|l| Message::Inclination(*l, zero_incl))
        .chain(
            Cylinder::ALL
                .iter()
                .map(|c| Message::Stroke(*c, zero_stroke)),
        )
        .chain(std::iter::once(Message::CylinderPressures(
            CylinderPressures {
                boom_cap_bar: 0.0,
                boom_rod_bar: 0.0,
                arm_cap_bar: 0.0,
                arm_rod_bar: 0.0,
                status: PressureStatus::Ok,
                counter: 0,
            },
        )))
        .collect();
    msgs.extend([
        Message::Joystick(JoystickState {
            feed_axis: 0.0,
            boom_axis: 0.0,
            feed_neutral: true,
            boom_neutral: true,
            enable: Button::Released,
            boom_not_available: false,
        }),
        Message::ValveCommand(ValveCommand {
            current_ma: [0.0; 3],
            enabled: [false; 3],
            counter: 0,
        }),
        Message::ValveStatus(ValveStatus {
            measured_ma: [0.0; 3],
            state: DriverState::Standby,
            reason: ReasonCode::None,
            counter: 0,
        }),
        Message::DaemonStatus(DaemonStatus {
            mode: DaemonMode::Standby,
            counter: 0,
            active_fault: 0,
            feed_coordinate_mm: 0.0,
            feed_rate_mm_per_s: 0.0,
            reach_status: ReachStatus::Ok,
            enable_held: false,
            joystick_neutral: true,
            aligned: false,
            valves_enabled: false,
        }),
        Message::DaemonTracking(DaemonTracking {
            lateral_deviation_mm: 0.0,
            orientation_error_deg: 0.0,
            boom_error_deg: 0.0,
            arm_error_deg: 0.0,
        }),
        Message::DaemonSetpoints(DaemonSetpoints {
            boom_angle_deg: 0.0,
            arm_angle_deg: 0.0,
            line_angle_deg: 0.0,
            line_normal_distance_mm: 0.0,
        }),
        Message::DaemonDiag(sheetpiler::can::DaemonDiag {
            can_state: sheetpiler::can::CanControllerState::BusOff,
            link_up: false,
            error_counters: Some((255, 3)),
            decode_rate_held_past_cause: true,
            bus_error_rate_held_past_cause: false,
            overrun_rate_held_past_cause: true,
            link_watched: true,
            feed_withheld: sheetpiler::can::FeedWithheldReason::Reach,
            counter: 7,
            decode_bucket_level: 12.5,
            rate_fault_clear_s: 127.5,
            decode_errors: 9,
            bus_down_events: 2,
        }),
        Message::DaemonErrorCounts(sheetpiler::can::DaemonErrorCounts {
            bus_off: 1,
            protocol: 255,
            ..sheetpiler::can::DaemonErrorCounts::default()
        }),
        Message::Dm1(Dm1 {
            lamps: Dm1Lamps::OFF,
            spn: 0,
            fmi: 0,
            occurrence_count: 0,
        }),
        Message::SimSync(SimSync {
            cycle_index: 0,
            sim_time_ms: 0,
        }),
        Message::SimFaultCmd(SimFaultCmd {
            kind: FaultKind::ClearAll,
            target: FaultTarget::All,
            value: 0.0,
        }),
        Message::Dm2(Dm1 {
            lamps: Dm1Lamps::OFF,
            spn: 520_192 + 46,
            fmi: 31,
            occurrence_count: 2,
        }),
        Message::AddressClaimed(sheetpiler::can::AddressClaim {
            source_address: 0xA0,
            name: sheetpiler::can::J1939Name {
                identity_number: 0x1F_FFFF,
                industry_group: 4,
                arbitrary_address_capable: true,
                ..sheetpiler::can::J1939Name::default()
            },
        }),
        Message::AddressClaimed(sheetpiler::can::AddressClaim {
            source_address: 0xFE,
            name: sheetpiler::can::J1939Name::default(),
        }),
        Message::Request(sheetpiler::can::Request {
            source_address: 0xF9,
            destination: 0xA0,
            pgn: 65242,
        }),
        Message::Acknowledgment(sheetpiler::can::Acknowledgment {
            control: sheetpiler::can::AckControl::Nack,
            group_function: 0xFF,
            address: 0xF9,
            pgn: 65000,
        }),
        Message::TpCm(sheetpiler::can::TpCmBam {
            total_size: 30,
            packets: 5,
            pgn: 65226,
        }),
        Message::TpDt(sheetpiler::can::TpDt {
            sequence: 1,
            data: [1, 2, 3, 4, 5, 6, 0xFF],
        }),
    ]);
    for section in Cylinder::ALL {
        msgs.push(Message::AxValveCommand(
            section,
            sheetpiler::can::PropBCommand::from_signed(-250.0, true),
        ));
        for side in sheetpiler::can::CoilSide::ALL {
            msgs.push(Message::AxValveFeedback(
                section,
                side,
                sheetpiler::can::PropBFeedback {
                    enabled: true,
                    setpoint_ma: 250.0,
                },
            ));
        }
    }
    let mut names: Vec<&str> = msgs.iter().map(|m| m.spec().name).collect();
    let mut dbc: Vec<&str> = spec::ALL.iter().map(|m| m.name).collect();
    names.sort_unstable();
    dbc.sort_unstable();
    assert_eq!(names, dbc);
    for m in &msgs {
        let f = encode(m, &addrs).unwrap();
        assert_eq!(f.id, m.spec().id, "{}", m.spec().name);
        assert_eq!(decode(&f, &addrs).unwrap(), *m);
    }
}
