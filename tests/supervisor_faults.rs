//! Supervisor faults: detection cycle, zero current, latching and clearing, timeouts, freeze,
//! plausibility persistence, rates, bus loss, DM1 selection.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic,
    clippy::float_cmp // the supervisor outputs exact zeros by construction
)]

mod supervisor_common;

use sheetpiler::core::fault::{Fault, FaultSet};
use sheetpiler::core::supervisor::{
    ButtonState, Cause, LoopErrors, Mode, PerJoint, Supervisor, SupervisorConfig, SupervisorInput,
};
use supervisor_common::{PERIOD_US, Rig, T0_US, healthy};

type Inject = fn(&mut SupervisorInput);

/// Default timeouts, µs, as the config documents them (period × periods).
const SENSOR_TIMEOUT_US: u64 = 3 * 10_000;
const JOYSTICK_TIMEOUT_US: u64 = 3 * 20_000;
const VALVE_TIMEOUT_US: u64 = 3 * 10_000;

fn ago(i: &SupervisorInput, us: u64) -> Option<u64> {
    Some(i.now_us - us)
}

/// One-cycle injections and the fault each must raise at once.
fn injections() -> Vec<(Fault, Inject)> {
    vec![
        (Fault::BoomInclinometerTimeout, |i| {
            i.inclinometers.boom.last_rx_us = ago(i, SENSOR_TIMEOUT_US + 1);
        }),
        (Fault::ArmInclinometerTimeout, |i| {
            i.inclinometers.arm.last_rx_us = ago(i, SENSOR_TIMEOUT_US + 1);
        }),
        (Fault::PilerInclinometerTimeout, |i| {
            i.inclinometers.piler.last_rx_us = ago(i, SENSOR_TIMEOUT_US + 1);
        }),
        (Fault::BoomStrokeTimeout, |i| {
            i.strokes.boom.sensor.last_rx_us = ago(i, SENSOR_TIMEOUT_US + 1);
        }),
        (Fault::ArmStrokeTimeout, |i| {
            i.strokes.arm.sensor.last_rx_us = ago(i, SENSOR_TIMEOUT_US + 1);
        }),
        (Fault::TiltStrokeTimeout, |i| {
            i.strokes.piler.sensor.last_rx_us = ago(i, SENSOR_TIMEOUT_US + 1);
        }),
        (Fault::JoystickTimeout, |i| {
            i.joystick.last_rx_us = ago(i, JOYSTICK_TIMEOUT_US + 1);
        }),
        (Fault::PressureInvalid, |i| {
            let t = ago(i, SENSOR_TIMEOUT_US * 2 + 1);
            if let Some(p) = i.pressures.as_mut() {
                p.sensor.last_rx_us = t;
            }
        }),
        (Fault::PressureInvalid, |i| {
            if let Some(p) = i.pressures.as_mut() {
                p.sensor.status_ok = false;
            }
        }),
        (Fault::InvalidMeasurement, |i| {
            if let Some(p) = i.pressures.as_mut() {
                p.sensor.value = f64::NAN;
            }
        }),
        (Fault::ValveDriverTimeout, |i| {
            i.valve_driver.last_rx_us = ago(i, VALVE_TIMEOUT_US + 1);
        }),
        (Fault::BoomInclinometerError, |i| {
            i.inclinometers.boom.status_ok = false;
        }),
        (Fault::ArmInclinometerError, |i| {
            i.inclinometers.arm.status_ok = false;
        }),
        (Fault::PilerInclinometerError, |i| {
            i.inclinometers.piler.status_ok = false;
        }),
        (Fault::BoomStrokeError, |i| {
            i.strokes.boom.sensor.status_ok = false;
        }),
        (Fault::ArmStrokeError, |i| {
            i.strokes.arm.sensor.status_ok = false
        }),
        (Fault::TiltStrokeError, |i| {
            i.strokes.piler.sensor.status_ok = false;
        }),
        (Fault::ValveDriverFault, |i| {
            i.valve_driver.faulted = true;
            i.valve_driver.reason_code = 9;
        }),
        (Fault::JoystickInvalid, |i| {
            i.joystick.enable = ButtonState::Error;
        }),
        (Fault::JoystickInvalid, |i| {
            i.joystick.enable = ButtonState::NotAvailable;
        }),
        (Fault::TrackingError, |i| {
            i.controller.loop_errors = LoopErrors::AngularRad(PerJoint {
                boom: 0.0,
                arm: -0.06,
                piler: 0.0,
            });
        }),
        (Fault::OrientationError, |i| {
            i.controller.orientation_error_rad = -0.021;
        }),
        (Fault::TargetUnreachable, |i| {
            i.controller.unreachable = true
        }),
        (Fault::BranchPointAhead, |i| {
            i.controller.branch_ahead = true
        }),
        (Fault::NearEndStop, |i| i.controller.near_end_stop = true),
        (Fault::EngagementSetpointJump, |i| {
            i.controller.engagement_refused = true;
        }),
        (Fault::BusDown, |i| i.bus.up = false),
        (Fault::BusDown, |i| i.bus.down_events_total = 1),
        (Fault::BusErrorRate, |i| i.bus.error_frames_total = 11),
        (Fault::BusOff, |i| i.bus.bus_off = true),
        (Fault::BusErrorPassive, |i| i.bus.error_passive = true),
        (Fault::ValveCommandNotEncoded, |i| {
            i.valve_command_not_encoded = true;
        }),
        (Fault::InvalidMeasurement, |i| {
            i.measurement_out_of_range = true
        }),
        (Fault::InvalidMeasurement, |i| {
            i.controller.non_finite = true
        }),
        (Fault::DecodeErrorRate, |i| i.bus.decode_errors_total = 11),
        (Fault::CycleOverrun, |i| i.cycle_overruns_total = 4),
        (Fault::InvalidMeasurement, |i| {
            i.inclinometers.boom.value = f64::NAN;
        }),
        (Fault::InvalidMeasurement, |i| {
            i.inclinometers.piler.value = f64::INFINITY;
        }),
        (Fault::InvalidMeasurement, |i| {
            i.strokes.arm.sensor.value = f64::NEG_INFINITY;
        }),
        (Fault::InvalidMeasurement, |i| {
            i.joystick.feed.position = f64::NAN;
        }),
        (Fault::InvalidMeasurement, |i| {
            i.joystick.boom.position = f64::NAN;
        }),
        (Fault::InvalidMeasurement, |i| {
            i.plausibility_rad.arm = f64::NAN;
        }),
        (Fault::InvalidMeasurement, |i| {
            i.controller.orientation_error_rad = f64::NAN;
        }),
        (Fault::InvalidMeasurement, |i| {
            i.controller.loop_errors = LoopErrors::ActuatorM(PerJoint {
                boom: 0.0,
                arm: 0.0,
                piler: f64::NAN,
            });
        }),
    ]
}

#[test]
fn every_fault_zeroes_current_in_its_detection_cycle_and_latches() {
    for (k, (fault, inject)) in injections().into_iter().enumerate() {
        let mut rig = Rig::new();
        rig.set_feed_lever(0.0);
        rig.enter_running();
        rig.set_feed_lever(0.6);
        let before = rig.step();
        assert!(before.valves_enabled && before.feed_rate_m_per_s > 0.0);

        let out = rig.step_with(inject);
        assert_eq!(out.mode, Mode::Fault, "#{k} {fault:?}");
        assert!(!out.valves_enabled, "#{k} {fault:?}");
        assert_eq!(out.feed_rate_m_per_s, 0.0);
        assert!(
            out.faults.contains(fault),
            "#{k} {fault:?}: {:?}",
            out.faults
        );
        assert!(out.faults_raised.contains(fault));
        let mc = out.mode_change.unwrap();
        assert_eq!((mc.from, mc.to), (Mode::Feed, Mode::Fault));
        assert_eq!(
            mc.cause,
            Cause::FaultDetected(out.faults_raised.most_severe().unwrap())
        );

        // Condition gone, enable still held: Fault stays latched, valves stay off. 1.5 s lets
        // the rate buckets drain well below their bursts.
        for _ in 0..150 {
            let out = rig.step();
            assert_eq!(out.mode, Mode::Fault, "#{k} {fault:?}");
            assert!(!out.valves_enabled);
            assert_eq!(out.mode_change, None);
        }
        let held = rig.last.unwrap();
        assert_eq!(
            held.faults.contains(fault),
            fault.is_latching(),
            "#{k} {fault:?}: only latching faults outlive their condition"
        );

        // Release: everything clears and Standby is reached in that cycle.
        rig.set_enable(ButtonState::Released);
        let out = rig.step();
        assert_eq!(out.mode, Mode::Standby, "#{k} {fault:?}: {:?}", out.faults);
        assert!(out.faults.is_empty());
        assert_eq!(out.mode_change.unwrap().cause, Cause::FaultsCleared);
        // And a new engagement works.
        rig.set_feed_lever(0.0);
        rig.base.controller.aligned = false;
        rig.set_enable(ButtonState::Pressed);
        assert_eq!(rig.step().mode, Mode::Align, "#{k} {fault:?}");
    }
}

#[test]
fn fault_stays_while_condition_persists_after_release() {
    let mut rig = Rig::new();
    rig.enter_running();
    rig.base.inclinometers.arm.status_ok = false;
    assert_eq!(rig.step().mode, Mode::Fault);
    rig.set_enable(ButtonState::Released);
    for _ in 0..20 {
        let out = rig.step();
        assert_eq!(out.mode, Mode::Fault);
        assert_eq!(out.dm1, Some(Fault::ArmInclinometerError));
    }
    rig.base.inclinometers.arm.status_ok = true;
    let out = rig.step();
    assert_eq!(out.mode, Mode::Standby);
    assert_eq!(
        out.faults_cleared,
        FaultSet::only(Fault::ArmInclinometerError)
    );
    // Enable was released, so the next press engages.
    rig.set_enable(ButtonState::Pressed);
    assert_eq!(rig.step().mode, Mode::Align);
}

#[test]
fn faults_also_stop_standby_and_hold() {
    for mode in [Mode::Standby, Mode::Hold] {
        let mut rig = Rig::new();
        if mode == Mode::Hold {
            rig.enter_running();
            rig.set_enable(ButtonState::Released);
        }
        assert_eq!(rig.step().mode, mode);
        let out = rig.step_with(|i| i.strokes.boom.sensor.value = f64::NAN);
        assert_eq!(out.mode, Mode::Fault);
        assert_eq!(out.dm1, Some(Fault::InvalidMeasurement));
    }
}

/// A Supervisor stepped at hand-picked times: `f` shapes each input.
fn run_at(sup: &mut Supervisor, now_us: u64, f: impl FnOnce(&mut SupervisorInput)) -> FaultSet {
    let mut input = healthy(now_us);
    f(&mut input);
    sup.step(&input).faults
}

#[test]
fn sensor_timeout_exactly_after_n_periods() {
    type SetRx = fn(&mut SupervisorInput, Option<u64>);
    let cases: [(Fault, u64, SetRx); 8] = [
        (Fault::BoomInclinometerTimeout, SENSOR_TIMEOUT_US, |i, t| {
            i.inclinometers.boom.last_rx_us = t;
        }),
        (Fault::ArmInclinometerTimeout, SENSOR_TIMEOUT_US, |i, t| {
            i.inclinometers.arm.last_rx_us = t;
        }),
        (
            Fault::PilerInclinometerTimeout,
            SENSOR_TIMEOUT_US,
            |i, t| {
                i.inclinometers.piler.last_rx_us = t;
            },
        ),
        (Fault::BoomStrokeTimeout, SENSOR_TIMEOUT_US, |i, t| {
            i.strokes.boom.sensor.last_rx_us = t;
        }),
        (Fault::ArmStrokeTimeout, SENSOR_TIMEOUT_US, |i, t| {
            i.strokes.arm.sensor.last_rx_us = t;
        }),
        (Fault::TiltStrokeTimeout, SENSOR_TIMEOUT_US, |i, t| {
            i.strokes.piler.sensor.last_rx_us = t;
        }),
        (Fault::JoystickTimeout, JOYSTICK_TIMEOUT_US, |i, t| {
            i.joystick.last_rx_us = t;
        }),
        (Fault::ValveDriverTimeout, VALVE_TIMEOUT_US, |i, t| {
            i.valve_driver.last_rx_us = t;
        }),
    ];
    for (fault, timeout_us, set_rx) in cases {
        let mut sup = Supervisor::new(SupervisorConfig::default()).unwrap();
        let last = T0_US;
        assert!(run_at(&mut sup, last, |_| {}).is_empty());
        // Cycles at 10 ms while the sensor stays silent: fault only once the age passes
        // the timeout.
        let mut t = last + PERIOD_US;
        while t - last <= timeout_us {
            let f = run_at(&mut sup, t, |i| set_rx(i, Some(last)));
            assert!(f.is_empty(), "{fault:?} at age {} µs", t - last);
            t += PERIOD_US;
        }
        assert_eq!(t - last, timeout_us + PERIOD_US);
        // To the microsecond: at the timeout no fault, one microsecond later the fault.
        let mut sup = Supervisor::new(SupervisorConfig::default()).unwrap();
        run_at(&mut sup, last, |_| {});
        let at = run_at(&mut sup, last + timeout_us, |i| set_rx(i, Some(last)));
        assert!(at.is_empty(), "{fault:?}");
        let after = run_at(&mut sup, last + timeout_us + 1, |i| set_rx(i, Some(last)));
        assert_eq!(after, FaultSet::only(fault));

        // A sensor never heard from gets one timeout from the supervisor's start.
        let mut sup = Supervisor::new(SupervisorConfig::default()).unwrap();
        assert!(run_at(&mut sup, T0_US, |i| set_rx(i, None)).is_empty());
        let at = run_at(&mut sup, T0_US + timeout_us, |i| set_rx(i, None));
        assert!(at.is_empty(), "{fault:?}");
        let after = run_at(&mut sup, T0_US + timeout_us + 1, |i| set_rx(i, None));
        assert_eq!(after, FaultSet::only(fault));
    }
}

#[test]
fn timeouts_follow_the_configured_periods() {
    let cfg = SupervisorConfig {
        joystick_period_ms: 50,
        joystick_timeout_periods: 2,
        ..SupervisorConfig::default()
    };
    let mut sup = Supervisor::new(cfg).unwrap();
    run_at(&mut sup, T0_US, |_| {});
    let f = run_at(&mut sup, T0_US + 100_000, |i| {
        i.joystick.last_rx_us = Some(T0_US)
    });
    assert!(f.is_empty());
    let f = run_at(&mut sup, T0_US + 100_001, |i| {
        i.joystick.last_rx_us = Some(T0_US)
    });
    assert_eq!(f, FaultSet::only(Fault::JoystickTimeout));
}

#[test]
fn frozen_stroke_counter_detected_after_configured_cycles() {
    let freeze = SupervisorConfig::default().stroke_freeze_cycles;
    assert_eq!(freeze, 3);
    let mut rig = Rig::new();
    rig.enter_running();
    // New frames keep arriving (fresh receive time) but the counter repeats.
    rig.base.strokes.arm.counter_advanced = false;
    for n in 1..freeze {
        let out = rig.step();
        assert_eq!(out.mode, Mode::Feed, "stale frame {n} of {freeze}");
        assert!(out.valves_enabled);
    }
    let out = rig.step();
    assert_eq!(out.mode, Mode::Fault);
    assert!(!out.valves_enabled);
    assert_eq!(out.faults, FaultSet::only(Fault::ArmStrokeFrozen));
    // A frame with an advancing counter clears the condition (the mode stays latched).
    rig.base.strokes.arm.counter_advanced = true;
    let out = rig.step();
    assert_eq!(out.faults_cleared, FaultSet::only(Fault::ArmStrokeFrozen));
    assert_eq!(out.mode, Mode::Fault);
}

#[test]
fn the_pressures_are_judged_only_where_the_pressure_feedback_uses_them() {
    let freeze = SupervisorConfig::default().stroke_freeze_cycles;
    // In use: a frozen counter is the pressure fault after the freeze cycles.
    let mut rig = Rig::new();
    rig.enter_running();
    if let Some(p) = rig.base.pressures.as_mut() {
        p.counter_advanced = false;
    }
    for n in 1..freeze {
        assert_eq!(rig.step().mode, Mode::Feed, "stale frame {n} of {freeze}");
    }
    let out = rig.step();
    assert_eq!(out.mode, Mode::Fault);
    assert!(!out.valves_enabled);
    assert_eq!(out.faults, FaultSet::only(Fault::PressureInvalid));
    // Not in use (the feedback off: the node passes None): nothing is judged.
    let mut rig = Rig::new();
    rig.base.pressures = None;
    rig.enter_running();
    for _ in 0..50 {
        let out = rig.step();
        assert_eq!(out.mode, Mode::Feed);
        assert!(out.faults.is_empty(), "{:?}", out.faults);
    }
    // Before the first frame the pressures have one timeout (3 × 20 ms) to appear.
    let timeout_us = 3 * u64::from(SupervisorConfig::default().pressure_period_ms) * 1000;
    assert_eq!(timeout_us, 60_000);
    let mut sup = Supervisor::new(SupervisorConfig::default()).unwrap();
    let silent = |i: &mut SupervisorInput| {
        if let Some(p) = i.pressures.as_mut() {
            p.sensor.last_rx_us = None;
        }
    };
    assert!(run_at(&mut sup, T0_US, silent).is_empty());
    assert!(run_at(&mut sup, T0_US + timeout_us, silent).is_empty());
    assert_eq!(
        run_at(&mut sup, T0_US + timeout_us + 1, silent),
        FaultSet::only(Fault::PressureInvalid)
    );
}

#[test]
fn freeze_counts_new_frames_only() {
    let mut sup = Supervisor::new(SupervisorConfig::default()).unwrap();
    run_at(&mut sup, T0_US, |_| {});
    // The same frame seen again (receive time unchanged) is not a repetition of the counter;
    // it only ages toward the timeout.
    for k in 1..=3 {
        let f = run_at(&mut sup, T0_US + k * 5_000, |i| {
            i.strokes.boom.sensor.last_rx_us = Some(T0_US);
            i.strokes.boom.counter_advanced = false;
        });
        assert!(f.is_empty(), "{f:?}");
    }
    // Three new frames without counter advance: frozen.
    let mut last = FaultSet::EMPTY;
    for k in 1..=3 {
        last = run_at(&mut sup, T0_US + 15_000 + k * 10_000, |i| {
            i.strokes.boom.counter_advanced = false;
        });
    }
    assert_eq!(last, FaultSet::only(Fault::BoomStrokeFrozen));
}

#[test]
fn plausibility_needs_persistence_both_ways() {
    let cfg = SupervisorConfig::default();
    let n = cfg.plausibility_persistence_cycles;
    let over = cfg.plausibility_tolerance_rad * 1.5;
    let mut rig = Rig::new();
    rig.enter_running();
    // Noise that crosses the tolerance every other cycle never raises the fault.
    for k in 0..50 {
        rig.base.plausibility_rad.piler = if k % 2 == 0 { over } else { 0.0 };
        assert_eq!(rig.step().mode, Mode::Feed);
    }
    // A signed disagreement counts by its magnitude.
    rig.base.plausibility_rad.piler = -over;
    for _ in 1..n {
        assert_eq!(rig.step().mode, Mode::Feed);
    }
    let out = rig.step();
    assert_eq!(out.mode, Mode::Fault);
    assert_eq!(out.faults, FaultSet::only(Fault::PilerPlausibility));
    // Exactly at the tolerance is within it; it clears after n good cycles.
    rig.base.plausibility_rad.piler = cfg.plausibility_tolerance_rad;
    for _ in 1..n {
        assert!(rig.step().faults.contains(Fault::PilerPlausibility));
    }
    assert!(rig.step().faults.is_empty());
}

#[test]
fn masked_plausibility_raises_nothing_and_starts_its_debounce_again_but_nan_stays_invalid() {
    let cfg = SupervisorConfig::default();
    let n = cfg.plausibility_persistence_cycles;
    let over = cfg.plausibility_tolerance_rad * 3.0;
    let mut rig = Rig::new();
    rig.enter_running();
    // Masked (sensor zeroing, linkage sweep): a standing disagreement is no fault.
    rig.base.plausibility_masked = true;
    rig.base.plausibility_rad.boom = over;
    for _ in 0..3 * n {
        let out = rig.step();
        assert_eq!(out.mode, Mode::Feed);
        assert!(out.faults.is_empty(), "{:?}", out.faults);
    }
    // Unmasked again: the debounce counts from zero, as for a disagreement just begun.
    rig.base.plausibility_masked = false;
    for _ in 1..n {
        assert!(rig.step().faults.is_empty());
    }
    assert_eq!(rig.step().faults, FaultSet::only(Fault::BoomPlausibility));
    // A NaN is an invalid measurement whether masked or not.
    let mut rig = Rig::new();
    rig.enter_running();
    rig.base.plausibility_masked = true;
    rig.base.plausibility_rad.arm = f64::NAN;
    let out = rig.step();
    assert_eq!(out.mode, Mode::Fault);
    assert!(
        out.faults.contains(Fault::InvalidMeasurement),
        "{:?}",
        out.faults
    );
}

#[test]
fn one_inclinometers_error_names_that_inclinometer_not_the_joint_above_it() {
    // The arm's relative angle from the inclinometers is arm − boom, so a boom inclinometer
    // off by δ reads +δ on the boom and −δ on the arm (vcan 03: a frozen boom inclinometer
    // raised arm_plausibility first on some runs); likewise the arm's on arm and tilt.
    let cfg = SupervisorConfig::default();
    let n = cfg.plausibility_persistence_cycles;
    let d = cfg.plausibility_tolerance_rad * 2.0;
    let cases = [
        ([d, -d, 0.0], FaultSet::only(Fault::BoomPlausibility)),
        ([0.0, d, -d], FaultSet::only(Fault::ArmPlausibility)),
        // Two disagreements that do not cancel are two faults.
        ([d, d, 0.0], {
            let mut both = FaultSet::only(Fault::BoomPlausibility);
            both.insert(Fault::ArmPlausibility);
            both
        }),
        ([0.0, 0.0, -d], FaultSet::only(Fault::PilerPlausibility)),
    ];
    for ([b, a, p], expected) in cases {
        let mut rig = Rig::new();
        rig.enter_running();
        rig.base.plausibility_rad.boom = b;
        rig.base.plausibility_rad.arm = a;
        rig.base.plausibility_rad.piler = p;
        let mut out = rig.step();
        for _ in 1..n {
            out = rig.step();
        }
        assert_eq!(out.mode, Mode::Fault, "{b} {a} {p}");
        assert_eq!(out.faults, expected, "{b} {a} {p}");
    }
}

#[test]
fn controller_flags_count_only_while_the_controller_drives() {
    // In Standby the report describes no commanded motion: ignored.
    let mut rig = Rig::new();
    rig.base.controller.unreachable = true;
    rig.base.controller.near_end_stop = true;
    rig.base.controller.orientation_error_rad = 0.3;
    for _ in 0..5 {
        assert!(rig.step().faults.is_empty());
    }
    // Once the controller drives (Align), reach flags count; the tracking bounds do not,
    // since aligning is what removes the orientation error.
    let out = rig.engage();
    assert_eq!(out.mode, Mode::Align);
    rig.base.controller.unreachable = false;
    rig.base.controller.near_end_stop = false;
    rig.base.controller.loop_errors = LoopErrors::AngularRad(PerJoint::splat(0.2));
    for _ in 0..5 {
        assert_eq!(rig.step().mode, Mode::Align);
    }
    rig.base.controller.near_end_stop = true;
    let out = rig.step();
    assert_eq!(out.mode, Mode::Fault);
    assert_eq!(out.faults, FaultSet::only(Fault::NearEndStop));
}

#[test]
fn semi_auto_tracking_bound_is_in_metres() {
    let cfg = SupervisorConfig::default();
    let mut rig = Rig::new();
    rig.base.mode_request = Some(sheetpiler::core::supervisor::EngageMode::SemiAuto);
    rig.enter_running();
    rig.base.controller.loop_errors =
        LoopErrors::ActuatorM(PerJoint::splat(cfg.cylinder_error_max_m));
    assert_eq!(rig.step().mode, Mode::SemiAuto, "at the bound is allowed");
    rig.base.controller.loop_errors = LoopErrors::ActuatorM(PerJoint {
        boom: 0.0,
        arm: 0.0,
        piler: cfg.cylinder_error_max_m * 1.01,
    });
    let out = rig.step();
    assert_eq!(out.mode, Mode::Fault);
    assert_eq!(out.dm1, Some(Fault::TrackingError));
}

#[test]
fn bus_down_and_back_needs_new_engagement() {
    let mut rig = Rig::new();
    rig.enter_running();
    // The interface goes down; frames stop too.
    let down_at = rig.now_us;
    let out = rig.step_with(|i| i.bus.up = false);
    assert_eq!(out.mode, Mode::Fault);
    assert!(!out.valves_enabled);
    assert_eq!(out.dm1, Some(Fault::BusDown));
    for _ in 0..10 {
        let out = rig.step_with(|i| {
            i.bus.up = false;
            i.bus.down_events_total = 1;
            i.joystick.last_rx_us = Some(down_at);
            i.inclinometers.boom.last_rx_us = Some(down_at);
        });
        assert_eq!(out.dm1, Some(Fault::BusDown), "most severe of the lot");
    }
    let silent = rig.last.unwrap().faults;
    assert!(
        silent.contains(Fault::JoystickTimeout) && silent.contains(Fault::BoomInclinometerTimeout)
    );
    // It comes back with the operator still holding enable: reported, still Fault.
    rig.base.bus.down_events_total = 1;
    for _ in 0..10 {
        let out = rig.step();
        assert_eq!(out.mode, Mode::Fault);
        assert!(!out.valves_enabled);
        assert_eq!(out.faults, FaultSet::only(Fault::BusDown));
    }
    rig.set_enable(ButtonState::Released);
    let out = rig.step();
    assert_eq!(out.mode, Mode::Standby);
    assert!(out.faults_cleared.contains(Fault::BusDown));
    // No automatic resumption: only a new press engages.
    for _ in 0..10 {
        assert_eq!(rig.step().mode, Mode::Standby);
    }
    rig.base.controller.aligned = false;
    rig.set_enable(ButtonState::Pressed);
    assert_eq!(rig.step().mode, Mode::Align);
}

#[test]
fn bus_blip_between_cycles_is_caught_by_the_event_counter() {
    let mut rig = Rig::new();
    rig.enter_running();
    // The cycle never sees `up == false`, but the adapter counted a down event.
    rig.base.bus.down_events_total = 1;
    let out = rig.step();
    assert_eq!(out.mode, Mode::Fault);
    assert_eq!(out.faults, FaultSet::only(Fault::BusDown));
}

#[test]
fn decode_error_rate_uses_a_leaky_bucket() {
    let cfg = SupervisorConfig::default();
    assert_eq!(
        (cfg.decode_errors_max_per_s, cfg.decode_errors_burst),
        (5.0, 10.0)
    );
    // 4 errors/s (one every 25 cycles) is below the sustained rate: never a fault.
    let mut rig = Rig::new();
    rig.enter_running();
    for k in 0..1000u64 {
        if k % 25 == 0 {
            rig.base.bus.decode_errors_total += 1;
        }
        assert_eq!(rig.step().mode, Mode::Feed, "cycle {k}");
    }
    // One error every 7 cycles (≈ 14.3/s): the level grows and passes the burst of 10.
    let mut rig = Rig::new();
    rig.enter_running();
    let mut faulted_at = None;
    for k in 0..1000u64 {
        if k % 7 == 0 {
            rig.base.bus.decode_errors_total += 1;
        }
        if rig.step().mode == Mode::Fault {
            faulted_at = Some(k);
            break;
        }
    }
    let k = faulted_at.expect("a sustained rate above the limit must fault");
    // Level right after the n-th error, 0.07 s apart, draining at 5/s: n − 0.35·(n − 1).
    // n = 14 gives 9.45 (tolerated), n = 15 gives 10.1 > 10: the 15th error, cycle 98.
    assert_eq!(k, 98);
    assert_eq!(rig.last.unwrap().dm1, Some(Fault::DecodeErrorRate));
}

#[test]
fn a_burst_within_the_limit_is_tolerated() {
    let mut rig = Rig::new();
    rig.enter_running();
    let out = rig.step_with(|i| i.bus.error_frames_total = 10);
    assert_eq!(out.mode, Mode::Feed);
    let out = rig.step_with(|i| i.cycle_overruns_total = 3);
    assert_eq!(out.mode, Mode::Feed);
}

#[test]
fn dm1_reports_the_most_severe_active_fault() {
    let combos: [(&[Inject], Fault); 4] = [
        (
            &[
                |i| i.controller.near_end_stop = true,
                |i| i.inclinometers.arm.status_ok = false,
            ],
            Fault::ArmInclinometerError,
        ),
        (
            &[
                |i| i.inclinometers.arm.status_ok = false,
                |i| i.joystick.last_rx_us = Some(i.now_us - JOYSTICK_TIMEOUT_US - 1),
                |i| i.valve_driver.faulted = true,
            ],
            Fault::ValveDriverFault,
        ),
        (
            &[|i| i.valve_driver.faulted = true, |i| i.bus.up = false],
            Fault::BusDown,
        ),
        (
            &[
                |i| i.bus.up = false,
                |i| i.strokes.arm.sensor.value = f64::NAN,
            ],
            Fault::InvalidMeasurement,
        ),
    ];
    for (injects, expected) in combos {
        let mut rig = Rig::new();
        rig.enter_running();
        let out = rig.step_with(|i| injects.iter().for_each(|f| f(i)));
        assert_eq!(out.faults.len(), injects.len(), "{:?}", out.faults);
        assert_eq!(out.dm1, Some(expected));
        assert_eq!(out.dm1, out.faults.most_severe());
        assert_eq!(
            out.mode_change.unwrap().cause,
            Cause::FaultDetected(expected)
        );
        let d = out.dm1.unwrap();
        assert!((520_192..=524_287).contains(&d.spn()));
    }
}

#[test]
fn each_fault_is_raised_and_cleared_once() {
    let mut rig = Rig::new();
    rig.enter_running();
    rig.base.strokes.piler.sensor.status_ok = false;
    let mut raised = 0;
    let mut cleared = 0;
    for _ in 0..30 {
        let out = rig.step();
        raised += usize::from(out.faults_raised.contains(Fault::TiltStrokeError));
        assert!(out.faults_cleared.is_empty());
    }
    rig.base.strokes.piler.sensor.status_ok = true;
    for _ in 0..30 {
        let out = rig.step();
        cleared += usize::from(out.faults_cleared.contains(Fault::TiltStrokeError));
        assert!(out.faults_raised.is_empty());
    }
    assert_eq!((raised, cleared), (1, 1));
}
