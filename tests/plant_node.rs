//! Black-box tests of the plant on the bus (issue 4): the frames it sends decode with the
//! codec to what its sensors measure, faults shape those frames, the valve driver obeys only
//! valid commands and times out on simulated time, SimFaultCmd frames change the faults, and
//! the lock-step loop is deterministic.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic,
    // Zeroed currents and cleared biases are exact zeros, not results of arithmetic.
    clippy::float_cmp
)]

use std::time::Duration;

use sheetpiler::bus::Bus;
use sheetpiler::bus::memory::MemoryBus;
use sheetpiler::can::{
    self, Addresses, Cylinder, DriverState, FaultKind, FaultTarget, Frame, Link, Message,
    ReasonCode, SimFaultCmd, TxCounter, ValveCommand, ValveStatus, spec,
};
use sheetpiler::plant::node::PlantFrameEvent;
use sheetpiler::plant::runtime::{self, Clock, PlantRunOptions, PlantStopReason};
use sheetpiler::plant::sensors::SensorId;
use sheetpiler::plant::{OperatorScript, PlantNode, PlantParams, TraceRecord};

fn addrs() -> Addresses {
    Addresses::default()
}

fn node() -> PlantNode {
    PlantNode::new(PlantParams::default(), OperatorScript::default(), addrs()).unwrap()
}

fn decode_all(frames: &[Frame]) -> Vec<Message> {
    frames
        .iter()
        .map(|f| can::decode(f, &addrs()).unwrap())
        .collect()
}

/// One cycle without a daemon answer: advance, then the frames of the new time.
fn step(n: &mut PlantNode) -> Vec<Frame> {
    n.advance().unwrap();
    n.emit()
}

fn valve_cmd(current_ma: [f64; 3], counter: u8) -> Frame {
    can::encode(
        &Message::ValveCommand(ValveCommand {
            current_ma,
            enabled: [true; 3],
            counter,
        }),
        &addrs(),
    )
    .unwrap()
}

fn sim_fault(kind: FaultKind, target: FaultTarget, value: f64) -> Frame {
    can::encode(
        &Message::SimFaultCmd(SimFaultCmd {
            kind,
            target,
            value,
        }),
        &addrs(),
    )
    .unwrap()
}

fn status_of(frames: &[Frame]) -> Option<ValveStatus> {
    decode_all(frames).into_iter().find_map(|m| match m {
        Message::ValveStatus(s) => Some(s),
        _ => None,
    })
}

/// Runs cycles until a ValveStatus frame comes (the status period is a few cycles).
fn next_status(n: &mut PlantNode) -> ValveStatus {
    for _ in 0..10 {
        if let Some(s) = status_of(&step(n)) {
            return s;
        }
    }
    panic!("no ValveStatus within 10 cycles");
}

fn stroke_of(frames: &[Frame], cyl: Cylinder) -> Option<can::Stroke> {
    decode_all(frames).into_iter().find_map(|m| match m {
        Message::Stroke(c, s) if c == cyl => Some(s),
        _ => None,
    })
}

#[test]
fn frames_come_in_the_documented_order_and_decode_to_the_measured_values() {
    let mut n = node();
    n.emit();
    let frames = step(&mut n);
    let messages = decode_all(&frames);
    // 3 × SSI2, 3 × stroke, (joystick only every 20 ms: not at 10 ms), status?, SimSync.
    let names: Vec<&str> = messages.iter().map(|m| m.spec().name).collect();
    assert_eq!(
        &names[..6],
        &[
            "BoomIncl",
            "ArmIncl",
            "PilerIncl",
            "BoomStroke",
            "ArmStroke",
            "TiltStroke"
        ]
    );
    assert!(!names.contains(&"Joystick"));
    assert_eq!(*names.last().unwrap(), "SimSync");
    let Message::SimSync(sync) = messages.last().unwrap() else {
        panic!()
    };
    assert_eq!((sync.cycle_index, sync.sim_time_ms), (1, 10));

    // The values are what the sensors see of the true state: within noise (σ 0.015°,
    // 0.01 mm) and quantisation (0.01°, 0.01 mm) of the truth, far from each other.
    let truth = n.plant().sensor_truth();
    for m in &messages {
        match m {
            Message::Inclination(link, v) => {
                let i = Link::ALL.iter().position(|l| l == link).unwrap();
                let pitch = v.pitch_deg.unwrap();
                assert!(
                    (pitch - truth.pitch_deg.into_array()[i]).abs() < 0.1,
                    "{link:?}: {pitch} vs {}",
                    truth.pitch_deg.into_array()[i]
                );
                assert_eq!(v.pitch_fom, can::FigureOfMerit::FullyFunctional);
                // A single-axis sensor: roll not available, and said so.
                assert_eq!(
                    (v.roll_deg, v.roll_fom),
                    (None, can::FigureOfMerit::NotAvailable)
                );
            }
            Message::Stroke(cyl, v) => {
                let i = cyl.index();
                assert!(
                    (v.position_mm - truth.stroke_m.into_array()[i] * 1e3).abs() < 0.1,
                    "{cyl:?}: {} mm vs {} m",
                    v.position_mm,
                    truth.stroke_m.into_array()[i]
                );
                assert_eq!(v.status, can::StrokeStatus::Ok);
            }
            _ => {}
        }
    }

    // The next cycle (20 ms) carries the joystick: the default script is neutral, released.
    let frames = step(&mut n);
    let js = decode_all(&frames)
        .into_iter()
        .find_map(|m| match m {
            Message::Joystick(j) => Some(j),
            _ => None,
        })
        .expect("joystick at 20 ms");
    assert!(js.feed_neutral && js.enable == can::Button::Released);
}

#[test]
fn the_pressure_frame_carries_the_chamber_pressures_every_20_ms_with_an_advancing_counter() {
    let mut n = node();
    n.emit();
    let mut last_counter: Option<u8> = None;
    let mut errors_bar = Vec::new();
    let mut frames_seen = 0;
    for _ in 0..100 {
        let frames = step(&mut n);
        let truth = n.truth();
        let pressures: Vec<can::CylinderPressures> = decode_all(&frames)
            .into_iter()
            .filter_map(|m| match m {
                Message::CylinderPressures(p) => Some(p),
                _ => None,
            })
            .collect();
        // Every other 10 ms cycle: the DBC's 20 ms.
        let due = n.cycle_index().is_multiple_of(2);
        assert_eq!(
            pressures.len(),
            usize::from(due),
            "cycle {}",
            n.cycle_index()
        );
        let Some(p) = pressures.first() else { continue };
        frames_seen += 1;
        if let Some(prev) = last_counter {
            assert_eq!(p.counter, (prev + 1) % 16);
        }
        last_counter = Some(p.counter);
        assert_eq!(p.status, can::PressureStatus::Ok);
        let (cap, rod) = (truth.p_cap_pa.into_array(), truth.p_rod_pa.into_array());
        errors_bar.extend([
            p.boom_cap_bar - cap[0] * 1e-5,
            p.boom_rod_bar - rod[0] * 1e-5,
            p.arm_cap_bar - cap[1] * 1e-5,
            p.arm_rod_bar - rod[1] * 1e-5,
        ]);
    }
    assert_eq!(frames_seen, 50);
    // The truth with the transmitters' noise (σ 0.6 bar, quantised to 0.04 bar): no bias,
    // no reading farther than 5 σ, and noise there is (a reading is not the truth itself).
    let n_samples = errors_bar.len() as f64;
    let mean = errors_bar.iter().sum::<f64>() / n_samples;
    let sd = (errors_bar.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / n_samples).sqrt();
    assert!(mean.abs() < 0.15, "bias {mean} bar");
    assert!((0.45..0.75).contains(&sd), "noise {sd} bar");
    assert!(errors_bar.iter().all(|e| e.abs() < 3.0));
}

/// The pressure frames in `frames`.
fn pressures_of(frames: &[Frame]) -> Vec<can::CylinderPressures> {
    decode_all(frames)
        .into_iter()
        .filter_map(|m| match m {
            Message::CylinderPressures(p) => Some(p),
            _ => None,
        })
        .collect()
}

/// The pressure frames of the next `cycles` steps.
fn pressures_over(n: &mut PlantNode, cycles: usize) -> Vec<can::CylinderPressures> {
    (0..cycles).flat_map(|_| pressures_of(&step(n))).collect()
}

#[test]
fn the_pressure_module_falls_silent_freezes_reports_an_open_circuit_and_heals() {
    let mut n = node();
    n.emit();
    let before = pressures_over(&mut n, 10);
    assert_eq!(before.len(), 5);
    n.apply_fault(&"pressure silent".parse().unwrap());
    assert!(pressures_over(&mut n, 10).is_empty());
    n.apply_fault(&"pressure frozen".parse().unwrap());
    let frozen = pressures_over(&mut n, 10);
    assert_eq!(frozen.len(), 5);
    // The last frame repeated whole: values and counter.
    assert!(frozen.iter().all(|p| *p == frozen[0]), "{frozen:?}");
    n.apply_fault(&"pressure open-circuit".parse().unwrap());
    let open = pressures_over(&mut n, 10);
    assert_eq!(open.len(), 5);
    assert!(
        open.iter()
            .all(|p| p.status == can::PressureStatus::OpenCircuit)
    );
    assert!(
        open.windows(2)
            .all(|w| w[1].counter == (w[0].counter + 1) % 16)
    );
    n.apply_fault(&"pressure ok".parse().unwrap());
    let healed = pressures_over(&mut n, 10);
    assert_eq!(healed.len(), 5);
    assert!(healed.iter().all(|p| p.status == can::PressureStatus::Ok));
    assert_ne!(healed[0], healed[1]);
}

#[test]
fn stroke_counters_advance_by_one_and_freeze_with_counter_stopped() {
    let mut n = node();
    let c0 = stroke_of(&step(&mut n), Cylinder::Boom).unwrap().counter;
    let c1 = stroke_of(&step(&mut n), Cylinder::Boom).unwrap().counter;
    assert_eq!(c1, (c0 + 1) % 16);

    n.apply_fault(&"freeze boom-stroke counter-stopped".parse().unwrap());
    n.apply_fault(&"freeze arm-stroke counter-running".parse().unwrap());
    let first = step(&mut n);
    let (boom0, arm0) = (
        stroke_of(&first, Cylinder::Boom).unwrap(),
        stroke_of(&first, Cylinder::Arm).unwrap(),
    );
    for k in 1..6u8 {
        let frames = step(&mut n);
        let boom = stroke_of(&frames, Cylinder::Boom).unwrap();
        let arm = stroke_of(&frames, Cylinder::Arm).unwrap();
        assert_eq!(boom, boom0, "counter-stopped repeats the whole frame");
        assert_eq!(arm.counter, (arm0.counter + k) % 16, "counter-running");
        assert_eq!(arm.position_mm.to_bits(), arm0.position_mm.to_bits());
    }
}

#[test]
fn dropped_sensor_sends_nothing_and_corrupt_sensor_frames_are_rejected() {
    let mut n = node();
    n.apply_fault(&"drop arm-incl".parse().unwrap());
    n.apply_fault(&"corrupt-checksum tilt-stroke".parse().unwrap());
    let arm_id = can::j1939::id(
        spec::arm_incl::MESSAGE.priority,
        spec::arm_incl::MESSAGE.pgn,
        addrs().arm_incl,
    );
    let tilt_id = can::j1939::id(
        spec::tilt_stroke::MESSAGE.priority,
        spec::tilt_stroke::MESSAGE.pgn,
        addrs().tilt_stroke,
    );
    for _ in 0..5 {
        let frames = step(&mut n);
        assert!(frames.iter().all(|f| f.id != arm_id));
        let tilt = frames.iter().find(|f| f.id == tilt_id).expect("tilt sent");
        assert!(matches!(
            can::decode(tilt, &addrs()),
            Err(can::DecodeError::WrongLength { .. })
        ));
        // The other sensors are untouched.
        assert!(
            frames
                .iter()
                .filter(|f| f.id != tilt_id)
                .all(|f| can::decode(f, &addrs()).is_ok())
        );
    }
}

#[test]
fn valid_command_is_obeyed_and_reported() {
    let mut n = node();
    n.emit();
    assert_eq!(
        n.on_frame(&valve_cmd([300.0, -200.0, 0.0], 0)),
        PlantFrameEvent::ValveCommand { accepted: true }
    );
    let s = next_status(&mut n);
    assert_eq!((s.state, s.reason), (DriverState::Active, ReasonCode::None));
    assert_eq!(
        s.measured_ma.map(f64::to_bits),
        [300.0, -200.0, 0.0].map(f64::to_bits)
    );
}

#[test]
fn bad_checksum_is_not_obeyed_and_the_reason_says_so() {
    let mut n = node();
    n.emit();
    let mut bad = valve_cmd([500.0, 0.0, 0.0], 0);
    bad.data[7] ^= 0x10; // a bit of the CRC byte (crc8, the default profile)
    assert_eq!(
        n.on_frame(&bad),
        PlantFrameEvent::ValveCommand { accepted: false }
    );
    let s = next_status(&mut n);
    assert_eq!(s.reason, ReasonCode::ChecksumFault);
    assert_eq!(s.state, DriverState::Standby);
    assert_eq!(s.measured_ma, [0.0; 3]);
}

#[test]
fn repeated_counter_is_not_obeyed_and_the_reason_says_so() {
    let mut n = node();
    n.emit();
    assert_eq!(
        n.on_frame(&valve_cmd([300.0, 0.0, 0.0], 4)),
        PlantFrameEvent::ValveCommand { accepted: true }
    );
    n.advance().unwrap();
    n.emit();
    assert_eq!(
        n.on_frame(&valve_cmd([900.0, 0.0, 0.0], 4)),
        PlantFrameEvent::ValveCommand { accepted: false }
    );
    let s = next_status(&mut n);
    assert_eq!(s.reason, ReasonCode::CounterFault);
    // Still the last valid command (within its 50 ms).
    assert!(
        (s.measured_ma[0] - 300.0).abs() < 1e-9,
        "{:?}",
        s.measured_ma
    );
}

#[test]
fn no_command_for_50_ms_of_simulated_time_zeroes_the_currents() {
    let mut n = node();
    n.emit();
    assert_eq!(
        n.on_frame(&valve_cmd([400.0, 400.0, 400.0], 0)),
        PlantFrameEvent::ValveCommand { accepted: true }
    );
    let mut last = None;
    // Statuses up to 40 ms after the command still report it; from 50 ms on: timeout.
    for k in 1..=8u32 {
        let frames = step(&mut n);
        if let Some(s) = status_of(&frames) {
            let t_ms = k * 10;
            if t_ms < 50 {
                assert_eq!(s.state, DriverState::Active, "at {t_ms} ms");
                assert!((s.measured_ma[0] - 400.0).abs() < 1e-9);
            } else {
                assert_eq!(
                    (s.state, s.reason),
                    (DriverState::Timeout, ReasonCode::CommandTimeout),
                    "at {t_ms} ms"
                );
                assert_eq!(s.measured_ma, [0.0; 3]);
            }
            last = Some(s);
        }
    }
    assert_eq!(last.unwrap().reason, ReasonCode::CommandTimeout);
    assert_eq!(n.truth().valve_current_ma.into_array(), [0.0; 3]);
}

#[test]
fn sim_fault_frames_change_the_faults() {
    let mut n = node();
    let arm_stroke = |frames: &[Frame]| stroke_of(frames, Cylinder::Arm);
    assert!(arm_stroke(&step(&mut n)).is_some());

    let ev = n.on_frame(&sim_fault(FaultKind::Drop, FaultTarget::ArmStroke, 0.0));
    assert!(matches!(ev, PlantFrameEvent::Fault(_)), "{ev:?}");
    assert!(n.plant().faults().sensor(SensorId::ArmStroke).dropped);
    assert!(arm_stroke(&step(&mut n)).is_none());

    // Bias in mm on a stroke sensor, stored in m.
    n.on_frame(&sim_fault(FaultKind::Bias, FaultTarget::BoomStroke, 2.5));
    let bias = n.plant().faults().sensor(SensorId::BoomStroke).bias;
    assert!((bias - 0.0025).abs() < 1e-12, "{bias}");

    n.on_frame(&sim_fault(FaultKind::Clear, FaultTarget::ArmStroke, 0.0));
    assert!(arm_stroke(&step(&mut n)).is_some());

    // A stopped driver is silent and ignores commands.
    n.on_frame(&sim_fault(
        FaultKind::StopValveDriver,
        FaultTarget::ValveDriver,
        0.0,
    ));
    assert_eq!(
        n.on_frame(&valve_cmd([100.0; 3], 1)),
        PlantFrameEvent::ValveCommand { accepted: false }
    );
    for _ in 0..5 {
        assert!(status_of(&step(&mut n)).is_none());
    }
    n.on_frame(&sim_fault(FaultKind::ClearAll, FaultTarget::All, 0.0));
    assert!(!n.plant().faults().driver_stopped);
    assert_eq!(n.plant().faults().sensor(SensorId::BoomStroke).bias, 0.0);
    next_status(&mut n);

    // Not applicable: a bias on the soil.
    assert!(matches!(
        n.on_frame(&sim_fault(FaultKind::Bias, FaultTarget::Soil, 1.0)),
        PlantFrameEvent::Rejected(_)
    ));
}

#[test]
fn scheduled_fault_takes_effect_at_its_time() {
    let mut n = node();
    n.schedule_fault(0.05, "drop boom-stroke".parse().unwrap());
    for k in 1..=8u32 {
        let frames = step(&mut n);
        assert_eq!(
            stroke_of(&frames, Cylinder::Boom).is_some(),
            k * 10 < 50,
            "at {} ms",
            k * 10
        );
    }
}

/// The command a fake daemon sends in cycle `k`: a fixed, varying sequence.
fn scripted_current(k: u32) -> [f64; 3] {
    let x = f64::from(k % 40) * 20.0 - 400.0;
    [x, -x / 2.0, 100.0]
}

/// Runs the lock-step plant against a fake daemon that answers each SimSync with the
/// scripted ValveCmd; returns the trace and every frame seen on the bus.
async fn lockstep_run(cycles: u32) -> (Vec<TraceRecord>, Vec<Frame>, runtime::PlantRunSummary) {
    let bus = MemoryBus::new();
    let mut plant_ep = bus.endpoint();
    let mut daemon_ep = bus.endpoint();
    let mut tap = bus.endpoint();
    let mut n = node();
    let options = PlantRunOptions {
        clock: Clock::LockStep {
            command_timeout: Duration::from_secs(5),
        },
        duration_s: Some(f64::from(cycles) * 0.01),
    };
    let (done_tx, mut done_rx) = tokio::sync::oneshot::channel::<()>();
    let mut trace = Vec::new();
    let plant = async {
        let r = runtime::run(
            &mut plant_ep,
            &mut n,
            &options,
            Some(&mut trace),
            std::future::pending(),
        )
        .await;
        let _ = done_tx.send(());
        r
    };
    let daemon = async {
        let mut tx = TxCounter::new();
        loop {
            tokio::select! {
                _ = &mut done_rx => break,
                f = daemon_ep.recv() => {
                    if let Ok(Message::SimSync(s)) = can::decode(&f.unwrap(), &addrs()) {
                        let cmd = Message::ValveCommand(ValveCommand {
                            current_ma: scripted_current(s.cycle_index),
                            enabled: [true; 3],
                            counter: tx.next(),
                        });
                        daemon_ep.send(&can::encode(&cmd, &addrs()).unwrap()).await.unwrap();
                    }
                }
            }
        }
    };
    let (summary, ()) = tokio::join!(plant, daemon);
    let summary = summary.unwrap();
    let mut frames = Vec::new();
    while let Some(f) = tap.try_recv() {
        frames.push(f);
    }
    (trace, frames, summary)
}

#[tokio::test]
async fn lockstep_is_bit_identical_from_run_to_run() {
    let (t1, f1, s1) = lockstep_run(60).await;
    let (t2, f2, s2) = lockstep_run(60).await;
    assert_eq!(s1.stop, PlantStopReason::Duration);
    assert_eq!(
        (s1.cycles, s1.commands_accepted, s1.command_timeouts),
        (60, 60, 0)
    );
    assert_eq!(t1.len(), 60);
    let bits = |t: &[TraceRecord]| -> Vec<u64> {
        t.iter()
            .flat_map(|r| r.values())
            .map(f64::to_bits)
            .collect()
    };
    assert_eq!(bits(&t1), bits(&t2));
    assert_eq!(f1, f2);
    assert_eq!(s1, s2);
    // The commands were obeyed: the trace shows cycle k's current after the step of cycle k.
    for (k, row) in t1.iter().enumerate() {
        let want = scripted_current(u32::try_from(k).unwrap());
        // Whole mA pass the codec exactly (−0 arrives as 0, hence no bit comparison).
        for (got, want) in row.valve_current_ma.iter().zip(want) {
            assert!((got - want).abs() < 1e-9, "row {k}: {got} vs {want}");
        }
    }
    // Every frame on the bus decodes (the DBC describes all of them).
    assert!(f1.iter().all(|f| can::decode(f, &addrs()).is_ok()));
}

#[tokio::test]
async fn lockstep_keeps_going_without_a_daemon_and_the_driver_times_out() {
    let bus = MemoryBus::new();
    let mut plant_ep = bus.endpoint();
    let mut n = node();
    n.emit();
    n.on_frame(&valve_cmd([500.0; 3], 0));
    let options = PlantRunOptions {
        clock: Clock::LockStep {
            command_timeout: Duration::from_millis(1),
        },
        duration_s: Some(0.1),
    };
    let mut trace = Vec::new();
    let s = runtime::run(
        &mut plant_ep,
        &mut n,
        &options,
        Some(&mut trace),
        std::future::pending(),
    )
    .await
    .unwrap();
    assert_eq!((s.cycles, s.command_timeouts), (10, 10));
    // Driven for the first 50 ms of simulated time, zero after.
    assert!((trace[3].valve_current_ma.boom - 500.0).abs() < 1e-9);
    assert_eq!(trace[9].valve_current_ma.into_array(), [0.0; 3]);
}

#[tokio::test]
async fn lockstep_counts_cycles_before_any_daemon_apart_from_missed_commands() {
    // No daemon ever heard (a daemon still starting): the cycles advance, but none is a
    // command the daemon missed.
    let bus = MemoryBus::new();
    let mut plant_ep = bus.endpoint();
    let mut n = node();
    let options = PlantRunOptions {
        clock: Clock::LockStep {
            command_timeout: Duration::from_millis(1),
        },
        duration_s: Some(0.05),
    };
    let s = runtime::run(
        &mut plant_ep,
        &mut n,
        &options,
        None,
        std::future::pending(),
    )
    .await
    .unwrap();
    assert_eq!(
        (s.cycles, s.cycles_before_daemon, s.command_timeouts),
        (5, 5, 0)
    );
}

/// The `cansend` lines documented in `plant::faults` and `config/plant.toml` do what they say.
#[test]
fn documented_cansend_lines_inject_the_documented_faults() {
    let frame = |text: &str| {
        let (id, data) = text.split_once('#').unwrap();
        let bytes: Vec<u8> = (0..data.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&data[i..i + 2], 16).unwrap())
            .collect();
        Frame::new(u32::from_str_radix(id, 16).unwrap(), &bytes).unwrap()
    };
    let mut n = node();
    let mut apply = |text: &str| {
        let ev = n.on_frame(&frame(text));
        assert!(matches!(ev, PlantFrameEvent::Fault(_)), "{text}: {ev:?}");
    };
    apply("18FF40F9#010400000000FFFF");
    apply("18FF40F9#020000000000FFFF");
    apply("18FF40F9#030300000000FFFF");
    apply("18FF40F9#0402F4010000FFFF");
    apply("18FF40F9#050164000000FFFF");
    apply("18FF40F9#060500000000FFFF");
    apply("18FF40F9#070700000000FFFF");
    apply("18FF40F9#080888130000FFFF");
    apply("18FF40F9#010600000000FFFF");
    let f = n.plant().faults().clone();
    use sheetpiler::plant::faults::CounterMode;
    assert!(f.sensor(SensorId::ArmStroke).dropped);
    assert_eq!(
        f.sensor(SensorId::BoomIncl).freeze,
        Some(CounterMode::Running)
    );
    assert_eq!(
        f.sensor(SensorId::BoomStroke).freeze,
        Some(CounterMode::Stopped)
    );
    assert!((f.sensor(SensorId::PilerIncl).bias - 0.5).abs() < 1e-12);
    assert!((f.sensor(SensorId::ArmIncl).extra_noise - 0.1).abs() < 1e-12);
    assert!(f.sensor(SensorId::TiltStroke).corrupt_checksum);
    assert!(f.driver_stopped);
    assert!((f.soil_factor - 5.0).abs() < 1e-12);
    // The joystick is silent even at a 20 ms boundary.
    for _ in 0..2 {
        let frames = step(&mut n);
        assert!(
            decode_all_ok(&frames)
                .iter()
                .all(|m| !matches!(m, Message::Joystick(_)))
        );
    }
    n.on_frame(&frame("18FF40F9#090400000000FFFF"));
    assert!(!n.plant().faults().sensor(SensorId::ArmStroke).dropped);
    n.on_frame(&frame("18FF40F9#00FF00000000FFFF"));
    assert_eq!(
        *n.plant().faults(),
        sheetpiler::plant::faults::FaultSet::default()
    );
}

/// The frames that decode (a corrupt sensor's frame does not).
fn decode_all_ok(frames: &[Frame]) -> Vec<Message> {
    frames
        .iter()
        .filter_map(|f| can::decode(f, &addrs()).ok())
        .collect()
}

#[tokio::test]
async fn realtime_advances_one_period_per_tick_and_obeys_commands_between_ticks() {
    let bus = MemoryBus::new();
    let mut plant_ep = bus.endpoint();
    let daemon_ep = bus.endpoint();
    let mut n = node();
    // A command already queued is received between the first ticks.
    daemon_ep.send_now(&valve_cmd([250.0, 0.0, 0.0], 0));
    let options = PlantRunOptions {
        clock: Clock::RealTime,
        duration_s: Some(0.05),
    };
    let mut trace = Vec::new();
    let s = runtime::run(
        &mut plant_ep,
        &mut n,
        &options,
        Some(&mut trace),
        std::future::pending(),
    )
    .await
    .unwrap();
    assert_eq!(
        (s.stop, s.cycles, s.commands_accepted),
        (PlantStopReason::Duration, 5, 1)
    );
    assert_eq!(trace.len(), 5);
    // Obeyed, then zeroed 50 ms (simulated) after it arrived.
    assert!((trace[0].valve_current_ma.boom - 250.0).abs() < 1e-9);
    assert_eq!(trace[4].valve_current_ma.into_array(), [0.0; 3]);
}
