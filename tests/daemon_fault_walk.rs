//! Every fault of `Fault::ALL`, provoked at the daemon level (frames, error frames, bus
//! errors and overruns into the sans-I/O node; ValveCmd frames out): each case raises its
//! fault within its detection bound, and the cycle that raises it commands zero current with
//! every channel disabled. A fault without a case fails the walk, so a new fault needs one.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic,
    clippy::float_cmp
)]

mod daemon_common;

use daemon_common::{PERIOD_US, Rig, valve_command};
use sheetpiler::bus::BusError;
use sheetpiler::bus::error_frame::*;
use sheetpiler::can::{Button, DriverState, FigureOfMerit, Frame, PressureStatus, StrokeStatus};
use sheetpiler::core::fault::Fault;
use sheetpiler::core::supervisor::detect::measurement_in_range;
use sheetpiler::core::supervisor::{EngageMode, Mode};
use sheetpiler::core::{
    ControlInput, Controller, Joint, Measurement, Mode as ControlMode, Reachability,
};
use sheetpiler::daemon::config::DaemonConfig;
use sheetpiler::daemon::node::CycleReport;

/// The machine's posture in the default rig: boom 35°, arm −100°, piler 1° off vertical.
const POSE: [f64; 3] = [35.0, -100.0, 66.0];
/// The same with the pile vertical (θd = 0): alignment settles and Feed follows.
const VERTICAL: [f64; 3] = [35.0, -100.0, 65.0];

fn config() -> DaemonConfig {
    DaemonConfig::embedded_default().unwrap()
}

/// Engaged, aligning, valves driving.
fn driving(config: DaemonConfig, pose: [f64; 3]) -> Rig {
    let mut rig = Rig::with_config(config.clone());
    rig.machine.pose(&config, pose);
    rig.engage();
    let r = rig.steps(3);
    assert!(r.supervisor.valves_enabled);
    rig
}

/// Engaged on a vertical pile, in Feed with the feed lever pushed half way.
fn feeding() -> Rig {
    let mut rig = driving(config(), VERTICAL);
    for _ in 0..200 {
        if rig.step().supervisor.mode == Mode::Feed {
            rig.machine.joystick.feed_axis = 0.5;
            rig.machine.joystick.feed_neutral = false;
            let r = rig.step();
            assert!(r.supervisor.valves_enabled && r.control.d_dot_m_per_s > 0.0);
            return rig;
        }
    }
    panic!("no Feed");
}

/// Steps with `each` applied before every cycle until `fault` is raised; returns that
/// cycle's report and how many cycles it took.
fn until(
    rig: &mut Rig,
    fault: Fault,
    max: usize,
    mut each: impl FnMut(&mut Rig),
) -> (CycleReport, usize) {
    let mut last = None;
    for i in 1..=max {
        each(rig);
        let r = rig.step();
        if r.supervisor.faults.contains(fault) {
            return (r, i);
        }
        last = Some(r);
    }
    let last = last.unwrap();
    panic!(
        "{} not raised within {max} cycles (mode {:?}, faults {:?}, reach {:?})",
        fault.name(),
        last.supervisor.mode,
        last.supervisor.faults,
        last.control.reach
    );
}

/// A posture (joint angles, degrees) whose engagement in `mode` (Align, or SemiAuto) the
/// controller reports as `want`, found on a grid of boom and arm angles with the pile
/// vertical.
fn posture_with(
    config: &DaemonConfig,
    mode: ControlMode,
    want: fn(&Reachability) -> bool,
) -> [f64; 3] {
    let controller = Controller::new(config.controller.clone()).unwrap();
    for boom in (-20..=80).map(f64::from) {
        for arm2 in (-340..=-20).map(f64::from) {
            let arm = arm2 / 2.0;
            let phi = [boom, arm, -(boom + arm)];
            let mut lengths = [0.0; 3];
            let mut ok = true;
            for j in [Joint::Boom, Joint::Arm, Joint::Tilt] {
                match controller.joint(j).length_m(phi[j.index()].to_radians()) {
                    Ok(l) => lengths[j.index()] = l,
                    Err(_) => ok = false,
                }
            }
            if !ok {
                continue;
            }
            let measurement = Measurement {
                boom_angle_rad: phi[0].to_radians(),
                arm_angle_rad: (phi[0] + phi[1]).to_radians(),
                piler_angle_rad: 0.0,
                cylinder_length_m: lengths.into(),
                load_pressure_pa: [f64::NAN; 3].into(),
            };
            // Inside the working ranges: the supervisor's range check passes.
            if !measurement_in_range(&config.controller, &measurement, 0.0, 0.0) {
                continue;
            }
            let mut c = Controller::new(config.controller.clone()).unwrap();
            let out = c.step(&ControlInput {
                mode,
                theta_d_rad: 0.0,
                d_dot_m_per_s: 0.0,
                boom_lever: 0.0,
                dt_s: 0.01,
                measurement,
                pile_depth_m: None,
            });
            if want(&out.reach) {
                return phi;
            }
        }
    }
    panic!("no posture on the grid gives the reach finding");
}

/// Provokes `fault`; `None` when no case exists (the walk fails).
fn provoke(fault: Fault) -> Option<(CycleReport, usize, usize)> {
    let timeout_cycles = 3 + 1; // sensor_timeout_periods × 10 ms, detected the cycle after
    let silent = |i: usize, bound: usize| {
        let mut rig = driving(config(), POSE);
        rig.machine.silent = Some(i);
        let (r, n) = until(&mut rig, fault, 20, |_| {});
        (r, n, bound)
    };
    let frozen = |i: usize| {
        let mut rig = driving(config(), POSE);
        // frames() advances the counter: take it back each cycle, the counter repeats.
        let (r, n) = until(&mut rig, fault, 20, move |rig| {
            rig.machine.counters[i] = (rig.machine.counters[i] + 15) % 16;
        });
        (r, n, 3 + 1)
    };
    let incl_error = |i: usize| {
        let mut rig = driving(config(), POSE);
        rig.machine.incl_fom[i] = FigureOfMerit::Error;
        let (r, n) = until(&mut rig, fault, 5, |_| {});
        (r, n, 1)
    };
    let stroke_error = |i: usize| {
        let mut rig = driving(config(), POSE);
        rig.machine.stroke_status[i] = StrokeStatus::NoMagnet;
        let (r, n) = until(&mut rig, fault, 5, |_| {});
        (r, n, 1)
    };
    // A stroke sensor 80 mm off: its joint angle disagrees with the inclinometers by more
    // than the tolerance (0.035 rad) for the persistence (5 cycles).
    let implausible = |i: usize| {
        let mut rig = driving(config(), POSE);
        rig.machine.stroke_bias_mm[i] = 80.0;
        let (r, n) = until(&mut rig, fault, 10, |_| {});
        (r, n, 5)
    };
    let reach = |c: DaemonConfig, want: fn(&Reachability) -> bool| {
        let pose = posture_with(&c, ControlMode::Align, want);
        // The machine stands in the found posture; the operator engages.
        let mut rig = Rig::with_config(c.clone());
        rig.machine.pose(&c, pose);
        rig.steps(20);
        rig.machine.joystick.enable = Button::Pressed;
        let (r, n) = until(&mut rig, fault, 10, |_| {});
        (r, n, 3)
    };
    Some(match fault {
        Fault::BusDown => {
            let mut rig = driving(config(), POSE);
            let down = BusError::Io {
                interface: "can0".into(),
                source: std::io::Error::from_raw_os_error(100),
            };
            rig.node.on_bus_error(&down);
            let (r, n) = until(&mut rig, fault, 2, |_| {});
            (r, n, 1)
        }
        Fault::BusErrorRate => {
            let mut rig = driving(config(), POSE);
            let prot = ErrorFrame::from_kernel(CAN_ERR_FLAG | CAN_ERR_PROT, &[0; 8]).unwrap();
            // Burst 10: the eleventh error frame.
            let (r, n) = until(&mut rig, fault, 20, move |rig| {
                rig.node.on_error_frame(&prot)
            });
            (r, n, 11)
        }
        Fault::DecodeErrorRate => {
            let mut rig = driving(config(), POSE);
            let real = rig.machine.frames()[0];
            let short = Frame::new(real.id, &real.data[..5]).unwrap();
            let (r, n) = until(&mut rig, fault, 20, move |rig| {
                let t = rig.now_us + PERIOD_US / 2;
                rig.node.on_frame(&short, t);
            });
            (r, n, 11)
        }
        Fault::CycleOverrun => {
            let mut rig = driving(config(), POSE);
            // Burst 3: the fourth overrun.
            let (r, n) = until(&mut rig, fault, 10, |rig| rig.overruns_total += 1);
            (r, n, 4)
        }
        Fault::ValveDriverFault => {
            let mut rig = driving(config(), POSE);
            rig.machine.valve_state = DriverState::Fault;
            let (r, n) = until(&mut rig, fault, 5, |_| {});
            (r, n, 1)
        }
        Fault::ValveDriverTimeout => silent(7, timeout_cycles),
        Fault::InvalidMeasurement => {
            let mut rig = driving(config(), POSE);
            // The boom inclinometer reads 200°: inside the DBC's range, outside any posture.
            rig.machine.incl_bias_deg[0] = 165.0;
            let (r, n) = until(&mut rig, fault, 5, |_| {});
            (r, n, 1)
        }
        Fault::BoomInclinometerTimeout => silent(0, timeout_cycles),
        Fault::ArmInclinometerTimeout => silent(1, timeout_cycles),
        Fault::PilerInclinometerTimeout => silent(2, timeout_cycles),
        Fault::BoomStrokeTimeout => silent(3, timeout_cycles),
        Fault::ArmStrokeTimeout => silent(4, timeout_cycles),
        Fault::TiltStrokeTimeout => silent(5, timeout_cycles),
        Fault::JoystickTimeout => silent(6, 6 + 1),
        Fault::BoomStrokeFrozen => frozen(0),
        Fault::ArmStrokeFrozen => frozen(1),
        Fault::TiltStrokeFrozen => frozen(2),
        Fault::BoomInclinometerError => incl_error(0),
        Fault::ArmInclinometerError => incl_error(1),
        Fault::PilerInclinometerError => incl_error(2),
        Fault::BoomStrokeError => stroke_error(0),
        Fault::ArmStrokeError => stroke_error(1),
        Fault::TiltStrokeError => stroke_error(2),
        Fault::JoystickInvalid => {
            let mut rig = driving(config(), POSE);
            rig.machine.joystick.enable = Button::Error;
            let (r, n) = until(&mut rig, fault, 5, |_| {});
            (r, n, 1)
        }
        Fault::BoomPlausibility => implausible(0),
        Fault::ArmPlausibility => implausible(1),
        Fault::PilerPlausibility => implausible(2),
        Fault::TrackingError => {
            // The boom drops 5° (sensors consistent) while feeding: 0.087 rad > 0.05.
            let mut rig = feeding();
            let c = config();
            rig.machine
                .pose(&c, [VERTICAL[0] - 5.0, VERTICAL[1], VERTICAL[2] + 5.0]);
            let (r, n) = until(&mut rig, fault, 5, |_| {});
            // The supervisor judges the controller's report of the previous cycle.
            (r, n, 2)
        }
        Fault::OrientationError => {
            // The piler tilts 2° while feeding: 0.035 rad > 0.02.
            let mut rig = feeding();
            let c = config();
            rig.machine
                .pose(&c, [VERTICAL[0], VERTICAL[1], VERTICAL[2] + 2.0]);
            let (r, n) = until(&mut rig, fault, 5, |_| {});
            (r, n, 2)
        }
        Fault::TargetUnreachable => reach(config(), |r| {
            matches!(
                r,
                Reachability::Unreachable { .. } | Reachability::OutsideWorkingRange { .. }
            )
        }),
        // A fault of the actuator-space follower only: the angular law passes the branch
        // point (eq 13 in atan2 form), reporting it as the reach status.
        // SemiAuto engages through Align (the pile is plumb already): the bound counts from
        // the first SemiAuto cycle.
        Fault::BranchPointAhead => {
            let mut c = config();
            c.supervisor.default_mode = EngageMode::SemiAuto;
            let pose = posture_with(&c, ControlMode::SemiAuto, |r| {
                matches!(r, Reachability::BranchPointAhead { .. })
            });
            let mut rig = Rig::with_config(c.clone());
            rig.machine.pose(&c, pose);
            rig.steps(20);
            rig.machine.joystick.enable = Button::Pressed;
            let in_semi_auto = (0..200).any(|_| {
                let r = rig.step();
                assert!(!r.supervisor.faults.contains(fault), "raised in Align");
                r.supervisor.mode == Mode::SemiAuto
            });
            assert!(in_semi_auto, "no SemiAuto");
            let (r, n) = until(&mut rig, fault, 10, |_| {});
            (r, n, 3)
        }
        Fault::NearEndStop => {
            // The default working ranges keep 2 cm from the end stops; with the arm
            // cylinder's end margin at its largest (a quarter of the stroke) a posture inside
            // the working range is near an end stop.
            let mut c = config();
            let arm = &mut c.controller.joints.arm.cylinder;
            arm.end_margin_m = 0.25 * arm.stroke_m;
            reach(c, |r| matches!(r, Reachability::NearEndStop { .. }))
        }
        Fault::AlignTimeout => {
            // 1° off and a machine that never moves: alignment cannot finish in 15 s.
            let mut rig = driving(config(), POSE);
            let (r, n) = until(&mut rig, fault, 1600, |_| {});
            (r, n, 1500 + 1)
        }
        Fault::AlignSwing => {
            // The pile swings ±1° about the line, reversing every 0.12 s while it aligns (a
            // hanging pile the loop drives): the sixth reversal through ±0.29° raises it, long
            // before the alignment timeout.
            let c = config();
            let mut rig = driving(c.clone(), POSE);
            let mut k = 0_u32;
            let (r, n) = until(&mut rig, fault, 400, |rig| {
                k += 1;
                let side = if (k / 12).is_multiple_of(2) {
                    1.0
                } else {
                    -1.0
                };
                rig.machine
                    .pose(&c, [VERTICAL[0], VERTICAL[1], VERTICAL[2] + side]);
            });
            (r, n, 7 * 12 + 3)
        }
        Fault::NotNeutralAtEngagement => {
            let mut rig = Rig::new();
            rig.steps(20);
            rig.machine.joystick.feed_axis = 0.5;
            rig.machine.joystick.feed_neutral = false;
            rig.machine.joystick.enable = Button::Pressed;
            let (r, n) = until(&mut rig, fault, 5, |_| {});
            (r, n, 1)
        }
        Fault::BusOff => {
            let mut rig = driving(config(), POSE);
            let e = ErrorFrame::from_kernel(CAN_ERR_FLAG | CAN_ERR_BUSOFF, &[0; 8]).unwrap();
            rig.node.on_error_frame(&e);
            let (r, n) = until(&mut rig, fault, 2, |_| {});
            (r, n, 1)
        }
        Fault::BusErrorPassive => {
            let mut rig = driving(config(), POSE);
            let e = ErrorFrame::from_kernel(
                CAN_ERR_FLAG | CAN_ERR_CRTL,
                &[0, CAN_ERR_CRTL_RX_PASSIVE, 0, 0, 0, 0, 0, 0],
            )
            .unwrap();
            rig.node.on_error_frame(&e);
            let (r, n) = until(&mut rig, fault, 2, |_| {});
            (r, n, 1)
        }
        Fault::ValveCommandNotEncoded => {
            // The configuration loader refuses a valve limit beyond the DBC's ±1500 mA; a
            // node built around that check must still never send what it cannot encode.
            let mut c = config();
            c.controller.valves.boom.limit_ma = 5000.0;
            c.controller.valves.boom.full_flow_ma = 4000.0;
            let mut rig = driving(c.clone(), POSE);
            rig.machine
                .pose(&c, [POSE[0] - 20.0, POSE[1], POSE[2] + 20.0]);
            let (r, n) = until(&mut rig, fault, 20, |_| {});
            (r, n, 2)
        }
        Fault::FeedWithheld => {
            // Feeding, the piler reads 0.5° off (beyond the hold tolerance, inside the
            // orientation and plausibility bounds): the feed is withheld; after 5 s a fault.
            let mut rig = feeding();
            rig.machine.incl_bias_deg[2] = 0.5;
            let (r, n) = until(&mut rig, fault, 600, |_| {});
            // Withheld from the first cycle, seen by the supervisor in the next (it judges
            // the previous cycle's report), a fault once strictly more than 5 s have passed.
            (r, n, 2 + 501)
        }
        Fault::EngagementSetpointJump => {
            // The piler stands 15° off the vertical line, beyond the 10° an engagement may
            // start from: the engaging cycle itself is refused.
            let c = config();
            let mut rig = Rig::with_config(c.clone());
            rig.machine
                .pose(&c, [VERTICAL[0], VERTICAL[1], VERTICAL[2] + 15.0]);
            rig.steps(20);
            rig.machine.joystick.enable = Button::Pressed;
            let (r, n) = until(&mut rig, fault, 5, |_| {});
            (r, n, 1)
        }
        // With the pressure feedback on (the embedded default has it off); the module's
        // frame comes every 20 ms.
        Fault::PressureInvalid => {
            let mut c = config();
            c.controller.pressure_feedback =
                sheetpiler::core::config::PressureFeedbackConfig::measured();
            let mut rig = driving(c, POSE);
            rig.machine.pressure_status = PressureStatus::OpenCircuit;
            let (r, n) = until(&mut rig, fault, 5, |_| {});
            (r, n, 2)
        }
        Fault::AddressClaimLost => {
            // Driving, another node claims the daemon's address with a NAME of higher
            // priority (numerically lower): the detecting cycle's frames are a zero valve
            // command and Cannot Claim.
            let mut rig = driving(config(), POSE);
            let addrs = rig.machine.addrs;
            let rival = sheetpiler::can::encode(
                &sheetpiler::can::Message::AddressClaimed(sheetpiler::can::AddressClaim {
                    source_address: addrs.daemon,
                    name: sheetpiler::can::J1939Name::default(),
                }),
                &addrs,
            )
            .unwrap();
            let mut sent = false;
            let (r, n) = until(&mut rig, fault, 2, |rig| {
                if !std::mem::replace(&mut sent, true) {
                    rig.node.on_frame(&rival, rig.now_us);
                }
            });
            (r, n, 1)
        }
        // Every fault has a case today; a fault added to the catalogue lands here and fails
        // the walk until it gets one.
        #[allow(unreachable_patterns)]
        _ => return None,
    })
}

#[test]
fn every_fault_zeroes_the_current_within_its_detection_bound() {
    let mut missing = Vec::new();
    for info in Fault::ALL {
        let fault = info.fault;
        let Some((r, cycles, bound)) = provoke(fault) else {
            missing.push(fault.name());
            continue;
        };
        let cmd = valve_command(&r);
        assert!(
            cmd.current_ma == [0.0; 3] && cmd.enabled == [false; 3],
            "{}: the detecting cycle commands {cmd:?}",
            fault.name()
        );
        assert!(!r.supervisor.valves_enabled, "{}", fault.name());
        assert!(
            cycles <= bound,
            "{}: raised after {cycles} cycles, bound {bound}",
            fault.name()
        );
    }
    assert!(missing.is_empty(), "faults without a case: {missing:?}");
}
