//! Property tests of the supervisor over random input sequences (fixed seed).
//!
//! The checks are written against the rules, not against the implementation: a reference
//! tracks enable presses, lever neutrality and fault injections and asserts what the
//! supervisor must never do.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic,
    clippy::float_cmp // the supervisor outputs exact zeros by construction
)]

mod supervisor_common;

use proptest::prelude::*;
use proptest::test_runner::RngSeed;
use sheetpiler::core::supervisor::{
    ButtonState, Cause, EngageMode, LeverInput, LoopErrors, Mode, PerJoint, SupervisorConfig,
    SupervisorInput, SupervisorOutput,
};
use supervisor_common::Rig;

/// Immediate-acting fault injections (with the test config below, each raises its fault in
/// the cycle it is applied).
#[derive(Debug, Clone, Copy)]
enum Inject {
    Silence(u8),
    BadStatus(u8),
    NotFinite(u8),
    ValveFault,
    BusDown,
    BusBlip,
    DecodeBurst,
    ErrorFrameBurst,
    OverrunBurst,
    Implausible(u8),
    StaleStroke(u8),
}

/// Controller-report faults: count only when the previous cycle let the controller drive.
#[derive(Debug, Clone, Copy)]
enum Report {
    Unreachable,
    BranchAhead,
    NearEndStop,
    Tracking,
    Orientation,
}

#[derive(Debug, Clone, Copy)]
struct Action {
    repeat: u8,
    dt_us: u64,
    enable: ButtonState,
    feed: LeverInput,
    boom: LeverInput,
    request: Option<EngageMode>,
    aligned: bool,
    inject: Option<Inject>,
    report: Option<Report>,
}

fn config() -> SupervisorConfig {
    SupervisorConfig {
        plausibility_persistence_cycles: 1,
        stroke_freeze_cycles: 1,
        ..SupervisorConfig::default()
    }
}

fn lever() -> impl Strategy<Value = LeverInput> {
    prop_oneof![
        6 => Just(LeverInput { position: 0.0, neutral: true }),
        2 => (-1.0..1.0f64).prop_map(|p| LeverInput { position: p, neutral: p.abs() < 0.05 }),
        1 => (-1.0..1.0f64, any::<bool>()).prop_map(|(p, n)| LeverInput { position: p, neutral: n }),
        1 => (-0.04..0.04f64).prop_map(|p| LeverInput { position: p, neutral: true }),
    ]
}

fn enable() -> impl Strategy<Value = ButtonState> {
    prop_oneof![
        10 => Just(ButtonState::Released),
        12 => Just(ButtonState::Pressed),
        1 => Just(ButtonState::Error),
        1 => Just(ButtonState::NotAvailable),
    ]
}

fn inject() -> impl Strategy<Value = Option<Inject>> {
    prop_oneof![
        30 => Just(None),
        1 => (0u8..8).prop_map(|k| Some(Inject::Silence(k))),
        1 => (0u8..6).prop_map(|k| Some(Inject::BadStatus(k))),
        1 => (0u8..10).prop_map(|k| Some(Inject::NotFinite(k))),
        1 => Just(Some(Inject::ValveFault)),
        1 => Just(Some(Inject::BusDown)),
        1 => Just(Some(Inject::BusBlip)),
        1 => Just(Some(Inject::DecodeBurst)),
        1 => Just(Some(Inject::ErrorFrameBurst)),
        1 => Just(Some(Inject::OverrunBurst)),
        1 => (0u8..3).prop_map(|k| Some(Inject::Implausible(k))),
        1 => (0u8..3).prop_map(|k| Some(Inject::StaleStroke(k))),
    ]
}

fn report() -> impl Strategy<Value = Option<Report>> {
    prop_oneof![
        30 => Just(None),
        1 => Just(Some(Report::Unreachable)),
        1 => Just(Some(Report::BranchAhead)),
        1 => Just(Some(Report::NearEndStop)),
        1 => Just(Some(Report::Tracking)),
        1 => Just(Some(Report::Orientation)),
    ]
}

fn action() -> impl Strategy<Value = Action> {
    (
        1u8..25,
        5_000u64..15_000,
        enable(),
        lever(),
        lever(),
        prop_oneof![8 => Just(None), 1 => Just(Some(EngageMode::SemiAuto)), 1 => Just(Some(EngageMode::Assisted))],
        any::<bool>(),
        inject(),
        report(),
    )
        .prop_map(
            |(repeat, dt_us, enable, feed, boom, request, aligned, inject, report)| Action {
                repeat,
                dt_us,
                enable,
                feed,
                boom,
                request,
                aligned,
                inject,
                report,
            },
        )
}

/// Applies an injection to this cycle's input. Cumulative counters persist in `totals`.
fn apply(inject: Inject, i: &mut SupervisorInput, totals: &mut [u64; 4]) {
    let cfg = config();
    let old = |period_ms: u32, periods: u32| {
        Some(i.now_us - u64::from(period_ms) * u64::from(periods) * 1000 - 1)
    };
    match inject {
        Inject::Silence(k) => {
            let s = cfg.sensor_timeout_periods;
            match k {
                0 => i.inclinometers.boom.last_rx_us = old(cfg.inclinometer_period_ms, s),
                1 => i.inclinometers.arm.last_rx_us = old(cfg.inclinometer_period_ms, s),
                2 => i.inclinometers.piler.last_rx_us = old(cfg.inclinometer_period_ms, s),
                3 => i.strokes.boom.sensor.last_rx_us = old(cfg.stroke_period_ms, s),
                4 => i.strokes.arm.sensor.last_rx_us = old(cfg.stroke_period_ms, s),
                5 => i.strokes.piler.sensor.last_rx_us = old(cfg.stroke_period_ms, s),
                6 => {
                    i.joystick.last_rx_us =
                        old(cfg.joystick_period_ms, cfg.joystick_timeout_periods);
                }
                _ => i.valve_driver.last_rx_us = old(cfg.valve_status_period_ms, s),
            }
        }
        Inject::BadStatus(k) => match k {
            0 => i.inclinometers.boom.status_ok = false,
            1 => i.inclinometers.arm.status_ok = false,
            2 => i.inclinometers.piler.status_ok = false,
            3 => i.strokes.boom.sensor.status_ok = false,
            4 => i.strokes.arm.sensor.status_ok = false,
            _ => i.strokes.piler.sensor.status_ok = false,
        },
        Inject::NotFinite(k) => match k {
            0 => i.inclinometers.boom.value = f64::NAN,
            1 => i.inclinometers.arm.value = f64::INFINITY,
            2 => i.strokes.piler.sensor.value = f64::NAN,
            3 => i.joystick.feed.position = f64::NAN,
            4 => i.joystick.boom.position = f64::NEG_INFINITY,
            5 => i.plausibility_rad.boom = f64::NAN,
            6 => i.controller.orientation_error_rad = f64::NAN,
            7 => i.controller.loop_errors = LoopErrors::AngularRad(PerJoint::splat(f64::NAN)),
            8 => i.strokes.boom.sensor.value = f64::NEG_INFINITY,
            _ => i.inclinometers.piler.value = f64::NAN,
        },
        Inject::ValveFault => {
            i.valve_driver.faulted = true;
            i.valve_driver.reason_code = 9;
        }
        Inject::BusDown => i.bus.up = false,
        Inject::BusBlip => totals[0] += 1,
        Inject::DecodeBurst => totals[1] += 11,
        Inject::ErrorFrameBurst => totals[2] += 11,
        Inject::OverrunBurst => totals[3] += 4,
        Inject::Implausible(k) => match k {
            0 => i.plausibility_rad.boom = 0.2,
            1 => i.plausibility_rad.arm = -0.2,
            _ => i.plausibility_rad.piler = 0.2,
        },
        Inject::StaleStroke(k) => match k {
            0 => i.strokes.boom.counter_advanced = false,
            1 => i.strokes.arm.counter_advanced = false,
            _ => i.strokes.piler.counter_advanced = false,
        },
    }
}

fn apply_report(report: Report, i: &mut SupervisorInput) {
    match report {
        Report::Unreachable => i.controller.unreachable = true,
        Report::BranchAhead => i.controller.branch_ahead = true,
        Report::NearEndStop => i.controller.near_end_stop = true,
        Report::Tracking => {
            i.controller.loop_errors = LoopErrors::AngularRad(PerJoint::splat(0.2));
        }
        Report::Orientation => i.controller.orientation_error_rad = 0.2,
    }
}

/// One simulated cycle as the reference sees it.
#[derive(Debug, Clone, Copy)]
struct Seen {
    enable: ButtonState,
    joystick_fresh: bool,
    levers_neutral: bool,
    immediate_fault: bool,
    report: Option<Report>,
    out: SupervisorOutput,
}

fn run(actions: &[Action]) -> Vec<Seen> {
    let cfg = config();
    let dz = cfg.lever_dead_zone;
    let mut rig = Rig::with_config(cfg);
    let mut totals = [0u64; 4];
    let mut seen = Vec::new();
    for a in actions {
        // Time jitter: cycles come dt apart instead of the nominal period.
        rig.period_us = a.dt_us;
        for _ in 0..a.repeat {
            rig.base.joystick.enable = a.enable;
            rig.base.joystick.feed = a.feed;
            rig.base.joystick.boom = a.boom;
            rig.base.mode_request = a.request;
            rig.base.controller.aligned = a.aligned;
            // The first cycle has no earlier stroke frame to compare counters with.
            let inject = a
                .inject
                .filter(|k| !(matches!(k, Inject::StaleStroke(_)) && seen.is_empty()));
            let out = rig.step_with(|i| {
                if let Some(k) = inject {
                    apply(k, i, &mut totals);
                }
                if let Some(r) = a.report {
                    apply_report(r, i);
                }
                i.bus.down_events_total = totals[0];
                i.bus.decode_errors_total = totals[1];
                i.bus.error_frames_total = totals[2];
                i.cycle_overruns_total = totals[3];
            });
            let neutral = |l: &LeverInput| l.neutral && l.position.abs() <= dz;
            seen.push(Seen {
                enable: a.enable,
                joystick_fresh: !matches!(inject, Some(Inject::Silence(6))),
                levers_neutral: neutral(&a.feed) && neutral(&a.boom),
                immediate_fault: inject.is_some(),
                report: a.report,
                out,
            });
        }
    }
    seen
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 400,
        rng_seed: RngSeed::Fixed(0x5eed_5afe),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn valves_only_after_neutral_engagement_and_never_with_a_fault(
        actions in prop::collection::vec(action(), 1..40)
    ) {
        let seen = run(&actions);
        let cfg = config();
        for (k, s) in seen.iter().enumerate() {
            let o = &s.out;
            // Valves follow the mode; outputs stay finite and in their limits.
            prop_assert_eq!(o.valves_enabled, matches!(o.mode, Mode::Align | Mode::Feed | Mode::SemiAuto));
            prop_assert!(o.feed_rate_m_per_s.is_finite());
            prop_assert!(o.feed_rate_m_per_s >= cfg.feed_rate_min_m_per_s);
            prop_assert!(o.feed_rate_m_per_s <= cfg.feed_rate_max_m_per_s);
            if o.mode != Mode::Feed {
                prop_assert_eq!(o.feed_rate_m_per_s, 0.0);
            }
            prop_assert!(o.boom_command.is_finite() && o.boom_command.abs() <= 1.0);
            if o.mode != Mode::SemiAuto {
                prop_assert_eq!(o.boom_command, 0.0);
            }
            prop_assert_eq!(o.dm1, o.faults.most_severe());
            if !o.faults.is_empty() {
                prop_assert_eq!(o.mode, Mode::Fault);
            }

            // Hold-to-run and faults: no current without enable held, none with a fault.
            if s.immediate_fault || s.enable != ButtonState::Pressed {
                prop_assert!(!o.valves_enabled, "cycle {}: {:?}", k, s);
            }
            if let (Some(r), Some(prev)) = (s.report, k.checked_sub(1).map(|p| &seen[p].out)) {
                let counts = match r {
                    Report::Tracking | Report::Orientation => {
                        matches!(prev.mode, Mode::Feed | Mode::SemiAuto)
                    }
                    _ => prev.valves_enabled,
                };
                if counts {
                    prop_assert!(!o.valves_enabled, "cycle {}: {:?}", k, s);
                }
            }

            // Transitions: reported exactly when the mode changes, from the previous mode.
            let prev_mode = k.checked_sub(1).map_or(Mode::Standby, |p| seen[p].out.mode);
            match o.mode_change {
                Some(mc) => {
                    prop_assert_eq!(mc.from, prev_mode);
                    prop_assert_eq!(mc.to, o.mode);
                    prop_assert_ne!(mc.from, mc.to);
                }
                None => prop_assert_eq!(o.mode, prev_mode),
            }
            let prev_faults = k.checked_sub(1).map_or(Default::default(), |p| seen[p].out.faults);
            prop_assert_eq!(o.faults_raised, o.faults.difference(prev_faults));
            prop_assert_eq!(o.faults_cleared, prev_faults.difference(o.faults));

            // Engagement: valves on at k ⇒ the current run of held enable started at some j
            // with a valid release just before it, and within the run an engagement at some
            // e ≤ k (→ Align, levers neutral, joystick fresh) since which the valves are on.
            if o.valves_enabled {
                let mut j = k;
                while j > 0 && seen[j - 1].enable == ButtonState::Pressed {
                    j -= 1;
                }
                prop_assert!(j > 0, "valves on at {} without any release before", k);
                let before = &seen[j - 1];
                prop_assert_eq!(before.enable, ButtonState::Released);
                prop_assert!(before.joystick_fresh);
                let mut e = k;
                while e > j && seen[e - 1].out.valves_enabled {
                    e -= 1;
                }
                let engaged = &seen[e];
                // An engagement from Standby, or a resumption from Hold (the kept line).
                let change = engaged.out.mode_change.map(|m| (m.from, m.to, m.cause));
                prop_assert!(
                    matches!(
                        change,
                        Some((Mode::Standby, Mode::Align, Cause::Engaged)
                            | (Mode::Hold, Mode::Align, Cause::Resumed))
                    ),
                    "cycle {}: valves on since {} without an engagement: {:?}", k, e, change
                );
                prop_assert!(engaged.levers_neutral, "cycle {}: engaged at {} off neutral", k, e);
                prop_assert!(engaged.joystick_fresh);
            }
        }
    }
}

#[test]
fn random_sequences_reach_every_mode() {
    // Guards the property test against a generator that never engages: replay a long run
    // with the same strategies and check that the interesting modes occur.
    use proptest::strategy::ValueTree;
    use proptest::test_runner::{Config, TestRunner};
    let mut runner = TestRunner::new_with_rng(
        Config::default(),
        proptest::test_runner::TestRng::deterministic_rng(
            proptest::test_runner::RngAlgorithm::ChaCha,
        ),
    );
    let mut modes = std::collections::HashSet::new();
    for _ in 0..200 {
        let actions = prop::collection::vec(action(), 1..40)
            .new_tree(&mut runner)
            .unwrap()
            .current();
        for s in run(&actions) {
            modes.insert(format!("{:?}", s.out.mode));
        }
    }
    for m in ["Standby", "Align", "Feed", "SemiAuto", "Hold", "Fault"] {
        assert!(modes.contains(m), "{m} never reached: {modes:?}");
    }
}
