//! Supervisor mode sequence: engagement, hold-to-run, alignment, feed, semi-auto, overrides.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic,
    clippy::float_cmp // the supervisor outputs exact zeros by construction
)]

mod supervisor_common;

use sheetpiler::core::fault::Fault;
use sheetpiler::core::supervisor::{
    ButtonState, Cause, ControllerReport, EngageMode, LeverInput, Mode, ModeChange, Supervisor,
    SupervisorConfig,
};
use supervisor_common::{PERIOD_US, Rig};

#[test]
fn starts_in_standby_with_valves_off() {
    let mut rig = Rig::new();
    let out = rig.step();
    assert_eq!(out.mode, Mode::Standby);
    assert!(!out.valves_enabled);
    assert!(out.faults.is_empty(), "{:?}", out.faults);
    assert_eq!(out.dm1, None);
    assert_eq!(out.mode_change, None);
    assert!(out.armed, "enable released at start arms");
}

#[test]
fn enable_held_since_start_does_not_engage() {
    let mut rig = Rig::new();
    rig.set_enable(ButtonState::Pressed);
    for _ in 0..50 {
        let out = rig.step();
        assert_eq!(out.mode, Mode::Standby);
        assert!(!out.valves_enabled);
        assert!(!out.armed);
    }
    // Only a release followed by a press engages.
    let out = rig.engage();
    assert_eq!(out.mode, Mode::Align);
    assert!(out.valves_enabled);
}

#[test]
fn assisted_sequence_standby_align_feed_hold() {
    let mut rig = Rig::new();
    rig.step();
    rig.set_enable(ButtonState::Pressed);
    let out = rig.step();
    assert_eq!(out.mode, Mode::Align);
    assert!(out.valves_enabled);
    assert_eq!(
        out.mode_change,
        Some(ModeChange {
            from: Mode::Standby,
            to: Mode::Align,
            cause: Cause::Engaged
        })
    );

    // During Align the feed lever is ignored: no feed, no fault, P holds still.
    rig.set_feed_lever(0.8);
    for _ in 0..20 {
        let out = rig.step();
        assert_eq!(out.mode, Mode::Align);
        assert_eq!(out.feed_rate_m_per_s, 0.0);
        assert_eq!(out.mode_change, None);
    }

    rig.base.controller.aligned = true;
    let out = rig.step();
    assert_eq!(out.mode, Mode::Feed);
    assert_eq!(out.mode_change.unwrap().cause, Cause::Aligned);
    assert!(out.feed_rate_m_per_s > 0.0);

    rig.set_enable(ButtonState::Released);
    let out = rig.step();
    assert_eq!(out.mode, Mode::Hold);
    assert!(!out.valves_enabled, "release zeroes in the same cycle");
    assert_eq!(out.feed_rate_m_per_s, 0.0);
    assert_eq!(out.mode_change.unwrap().cause, Cause::EnableReleased);
}

#[test]
fn feed_rate_follows_lever_with_dead_zone_and_limits() {
    let cfg = SupervisorConfig::default();
    let (dz, vmax, vmin) = (
        cfg.lever_dead_zone,
        cfg.feed_rate_max_m_per_s,
        cfg.feed_rate_min_m_per_s,
    );
    let mut rig = Rig::new();
    rig.enter_running();
    let cases = [
        (1.0, vmax),
        (-1.0, vmin),
        (2.0, vmax), // out-of-range lever is clamped
        (-3.0, vmin),
        (dz, 0.0),
        (-dz, 0.0),
        (0.5, (0.5 - dz) / (1.0 - dz) * vmax),
        (-0.5, (0.5 - dz) / (1.0 - dz) * vmin),
    ];
    for (lever, expected) in cases {
        rig.set_feed_lever(lever);
        let out = rig.step();
        assert_eq!(out.mode, Mode::Feed);
        assert!(
            (out.feed_rate_m_per_s - expected).abs() < 1e-12,
            "lever {lever}: {} vs {expected}",
            out.feed_rate_m_per_s
        );
        assert_eq!(out.boom_command, 0.0);
    }
}

#[test]
fn hold_needs_release_neutral_and_new_press() {
    let mut rig = Rig::new();
    rig.enter_running();
    rig.set_feed_lever(0.5);
    rig.set_enable(ButtonState::Released);
    assert_eq!(rig.step().mode, Mode::Hold);
    // Pressing again with the lever still pushed is refused.
    rig.set_enable(ButtonState::Pressed);
    let out = rig.step();
    assert_eq!(out.mode, Mode::Fault);
    assert!(!out.valves_enabled);
    assert!(out.faults.contains(Fault::NotNeutralAtEngagement));
    // Centring the lever while still holding enable does not help.
    rig.set_feed_lever(0.0);
    for _ in 0..10 {
        let out = rig.step();
        assert_eq!(out.mode, Mode::Fault);
        assert!(!out.valves_enabled);
    }
    // Release: the latching refusal clears, back to Standby; then a new press engages.
    rig.set_enable(ButtonState::Released);
    let out = rig.step();
    assert_eq!(out.mode, Mode::Standby);
    assert!(out.faults_cleared.contains(Fault::NotNeutralAtEngagement));
    rig.set_enable(ButtonState::Pressed);
    assert_eq!(rig.step().mode, Mode::Align);
}

#[test]
fn hold_reengages_with_neutral_lever() {
    let mut rig = Rig::new();
    rig.enter_running();
    rig.set_enable(ButtonState::Released);
    assert_eq!(rig.step().mode, Mode::Hold);
    for _ in 0..10 {
        assert_eq!(rig.step().mode, Mode::Hold);
    }
    rig.base.controller.aligned = false;
    rig.set_enable(ButtonState::Pressed);
    let out = rig.step();
    assert_eq!(out.mode, Mode::Align, "re-engagement re-aligns first");
    assert_eq!(
        out.mode_change,
        Some(ModeChange {
            from: Mode::Hold,
            to: Mode::Align,
            cause: Cause::Resumed
        })
    );
}

#[test]
fn hold_keeps_the_line_for_the_resume_window_then_expires() {
    let cfg = SupervisorConfig::default();
    let mut rig = Rig::new();
    rig.enter_running();
    rig.set_enable(ButtonState::Released);
    assert_eq!(rig.step().mode, Mode::Hold);
    // The law keeps the pile line in Hold; Standby and Fault drop it.
    use sheetpiler::core::controller::Mode as Law;
    assert_eq!(Mode::Hold.control_mode(), Law::Hold);
    assert_eq!(Mode::Fault.control_mode(), Law::Standby);
    assert_eq!(Mode::Standby.control_mode(), Law::Standby);
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let window_cycles = (cfg.resume_window_s * 1e6 / PERIOD_US as f64).round() as u64;
    for _ in 1..window_cycles {
        assert_eq!(rig.step().mode, Mode::Hold);
    }
    let mut expired = None;
    for _ in 0..3 {
        let out = rig.step();
        if let Some(mc) = out.mode_change {
            expired = Some(mc);
            break;
        }
    }
    assert_eq!(
        expired,
        Some(ModeChange {
            from: Mode::Hold,
            to: Mode::Standby,
            cause: Cause::LineExpired
        })
    );
    // A press now is a new engagement, not a resumption.
    rig.base.controller.aligned = false;
    rig.set_enable(ButtonState::Pressed);
    assert_eq!(rig.step().mode_change.unwrap().cause, Cause::Engaged);
}

#[test]
fn engagement_needs_neutral_bit_and_position() {
    // Neutral bit set but position outside the dead zone: not neutral.
    let mut rig = Rig::new();
    rig.step();
    rig.base.joystick.feed = LeverInput {
        position: 0.2,
        neutral: true,
    };
    rig.set_enable(ButtonState::Pressed);
    let out = rig.step();
    assert_eq!(out.mode, Mode::Fault);
    assert!(out.faults.contains(Fault::NotNeutralAtEngagement));

    // Position centred but the joystick does not report neutral: not neutral either.
    let mut rig = Rig::new();
    rig.step();
    rig.base.joystick.feed = LeverInput {
        position: 0.0,
        neutral: false,
    };
    rig.set_enable(ButtonState::Pressed);
    assert_eq!(rig.step().mode, Mode::Fault);

    // The boom lever counts too.
    let mut rig = Rig::new();
    rig.step();
    rig.set_boom_lever(-0.4);
    rig.set_enable(ButtonState::Pressed);
    let out = rig.step();
    assert_eq!(out.mode, Mode::Fault);
    assert_eq!(out.dm1, Some(Fault::NotNeutralAtEngagement));
}

#[test]
fn boom_lever_in_assisted_mode_is_an_override() {
    let mut rig = Rig::new();
    rig.enter_running();
    rig.set_boom_lever(0.3);
    let out = rig.step();
    assert_eq!(out.mode, Mode::Hold);
    assert!(!out.valves_enabled);
    assert_eq!(out.mode_change.unwrap().cause, Cause::ManualOverride);
    // Enable is still held: no re-engagement until it is released and pressed again.
    rig.set_boom_lever(0.0);
    for _ in 0..10 {
        assert_eq!(rig.step().mode, Mode::Hold);
    }
    assert_eq!(rig.engage().mode, Mode::Align);
}

#[test]
fn semi_auto_passes_the_boom_lever() {
    let mut rig = Rig::new();
    rig.base.mode_request = Some(EngageMode::SemiAuto);
    let out = rig.enter_running();
    assert_eq!(out.mode, Mode::SemiAuto);
    assert_eq!(out.target, EngageMode::SemiAuto);
    assert!(out.valves_enabled);
    rig.set_boom_lever(-1.0);
    let out = rig.step();
    assert_eq!(out.mode, Mode::SemiAuto);
    assert_eq!(out.boom_command, -1.0);
    assert_eq!(out.feed_rate_m_per_s, 0.0);
    rig.set_boom_lever(0.02);
    assert_eq!(rig.step().boom_command, 0.0, "inside the dead zone");
    // The feed lever has no function here: moving it cancels the assistance.
    rig.set_feed_lever(0.5);
    let out = rig.step();
    assert_eq!(out.mode, Mode::Hold);
    assert_eq!(out.mode_change.unwrap().cause, Cause::ManualOverride);
    assert_eq!(out.boom_command, 0.0);
}

#[test]
fn semi_auto_by_config_default() {
    let cfg = SupervisorConfig {
        default_mode: EngageMode::SemiAuto,
        ..SupervisorConfig::default()
    };
    let mut rig = Rig::with_config(cfg);
    assert_eq!(rig.enter_running().mode, Mode::SemiAuto);
}

#[test]
fn mode_request_change_holds_then_restarts_from_standby() {
    let mut rig = Rig::new();
    rig.enter_running();
    rig.base.mode_request = Some(EngageMode::SemiAuto);
    let out = rig.step();
    assert_eq!(out.mode, Mode::Hold);
    assert_eq!(out.mode_change.unwrap().cause, Cause::ModeRequestChanged);
    let out = rig.step();
    assert_eq!(out.mode, Mode::Standby);
    assert_eq!(out.mode_change.unwrap().cause, Cause::ModeRequestChanged);
    assert_eq!(out.target, EngageMode::SemiAuto);
    // Enable is still held from before: a new engagement needs release + press.
    assert_eq!(rig.step().mode, Mode::Standby);
    rig.base.controller.aligned = false;
    assert_eq!(rig.engage().mode, Mode::Align);
    rig.base.controller.aligned = true;
    assert_eq!(rig.step().mode, Mode::SemiAuto);
}

#[test]
fn align_timeout_faults() {
    let cfg = SupervisorConfig::default();
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let limit_cycles = (cfg.align_timeout_s * 1e6 / PERIOD_US as f64).round() as u64;
    let mut rig = Rig::new();
    rig.engage();
    // Align ran for `limit_cycles` periods exactly: still allowed.
    for _ in 0..limit_cycles {
        assert_eq!(rig.step().mode, Mode::Align);
    }
    let out = rig.step();
    assert_eq!(out.mode, Mode::Fault);
    assert_eq!(out.dm1, Some(Fault::AlignTimeout));
}

/// Engages and feeds the orientation error `error(k)` in cycle k for up to `cycles` cycles;
/// returns the cycle that raised `align_swing` (checking that it sent zero current), or
/// `None` when every cycle stayed in Align.
fn align_with_error(cycles: usize, error: impl Fn(usize) -> f64) -> Option<usize> {
    let mut rig = Rig::new();
    rig.engage();
    for k in 0..cycles {
        rig.base.controller.orientation_error_rad = error(k);
        let out = rig.step();
        if out.dm1 == Some(Fault::AlignSwing) {
            assert_eq!(out.mode, Mode::Fault);
            assert!(!out.valves_enabled);
            return Some(k);
        }
        assert_eq!(out.mode, Mode::Align, "cycle {k}: {:?}", out.dm1);
    }
    None
}

/// ±1° (0.0175 rad), reversing every `half_period` cycles.
fn swinging(k: usize, half_period: usize) -> f64 {
    if (k / half_period).is_multiple_of(2) {
        0.0175
    } else {
        -0.0175
    }
}

#[test]
fn a_swinging_alignment_faults_and_a_settling_one_does_not() {
    let cfg = SupervisorConfig::default();
    // Settling: from 2° off, one overshoot to −0.5° and back inside the band, held there.
    let settling = |k| match k {
        0..50 => 0.035,
        50..100 => -0.009,
        _ => 0.001,
    };
    assert_eq!(align_with_error(1000, settling), None);
    // Swinging with a period of 0.5 s: its sixth reversal (1.5 s after the first excursion)
    // is the fault, with zero current in that cycle.
    let reversals = usize::try_from(cfg.align_swing_reversals).unwrap();
    assert_eq!(
        align_with_error(1000, |k| swinging(k, 25)),
        Some(reversals * 25)
    );
    // The same reversals 1 s apart: six take 5 s, beyond the 4 s window, so no fault (the
    // alignment timeout is 15 s).
    assert_eq!(align_with_error(1400, |k| swinging(k, 100)), None);
}

/// In Feed with the lever pushed, the controller's report set by `report(k, ..)` in cycle k
/// (from a quiet report) for up to `cycles` cycles; returns the cycle that raised
/// `feed_withheld` (checking that it sent zero current), or `None`.
fn feed_with_report(cycles: usize, report: impl Fn(usize, &mut ControllerReport)) -> Option<usize> {
    let mut rig = Rig::new();
    rig.enter_running();
    rig.set_feed_lever(0.5);
    let quiet = rig.base.controller;
    for k in 0..cycles {
        rig.base.controller = quiet;
        report(k, &mut rig.base.controller);
        let out = rig.step();
        if out.dm1 == Some(Fault::FeedWithheld) {
            assert_eq!(out.mode, Mode::Fault);
            assert!(!out.valves_enabled);
            return Some(k);
        }
        assert_eq!(out.mode, Mode::Feed, "cycle {k}: {:?}", out.dm1);
    }
    None
}

/// [`feed_with_report`] with the feed withheld in the cycles `withheld(k)` says.
fn feed_with_withheld(cycles: usize, withheld: impl Fn(usize) -> bool) -> Option<usize> {
    feed_with_report(cycles, |k, r| r.feed_withheld = withheld(k))
}

#[test]
fn a_feed_withheld_beyond_its_time_faults_net_of_the_time_it_fed() {
    // 5 s withheld without a break: the fault once strictly more than 5 s have passed since
    // the first withheld cycle (the supervisor judges the previous cycle's report).
    assert_eq!(feed_with_withheld(1000, |_| true), Some(501));
    // 4 s withheld, 2 s fed, withheld again. Each pause's first cycle counts nothing and
    // a second fed takes half a second off: the first pause counts 3.99 s, 2.99 s are left
    // after the feed, and the second pause faults once more than 2.01 s of it have counted
    // (its 203rd cycle). Before the net count neither pause reached 5 s.
    assert_eq!(
        feed_with_withheld(2000, |k| !(400..600).contains(&k)),
        Some(600 + 202)
    );
    // Paused a third of the time (1 s paused, 2 s fed): the net time never passes 1 s.
    assert_eq!(feed_with_withheld(3000, |k| k % 300 < 100), None);
    // Paused half the time (2 s each): each period leaves 0.99 s more, and the fifth pause
    // faults, 1.04 s into it (3.96 s were left from the four before).
    assert_eq!(
        feed_with_withheld(3000, |k| (k / 200) % 2 == 0),
        Some(4 * 400 + 105)
    );
}

#[test]
fn feed_time_taken_back_counts_as_withheld() {
    // A stroke that runs 1 s ahead of a pile that does not follow, pauses 0.5 s and has its
    // 1 s of feed taken back, again and again. By its time alone it pauses a third of the
    // time and never faults; with the taken-back second counted each period leaves
    // 1 + 0.49 − 0.5 = 0.99 s, 3.96 s after four, and the fifth pause faults in its sixth
    // cycle (4.96 s with its taken-back second, then 10 ms a cycle past 5 s).
    let run = |taken_back_s: f64| {
        feed_with_report(3000, |k, r| {
            r.feed_withheld = k % 150 >= 100;
            if k % 150 == 100 {
                r.feed_taken_back_s = taken_back_s;
            }
        })
    };
    assert_eq!(run(1.0), Some(4 * 150 + 100 + 5));
    assert_eq!(run(0.0), None);
    // A report that is not finite or not positive adds nothing.
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -1.0] {
        assert_eq!(run(bad), None, "{bad}");
    }
}

#[test]
fn transitions_are_emitted_once() {
    let mut rig = Rig::new();
    let mut outs = vec![rig.step()];
    type Action = Box<dyn Fn(&mut Rig)>;
    let mut script: Vec<Action> = vec![
        Box::new(|r| r.set_enable(ButtonState::Pressed)),
        Box::new(|r| r.base.controller.aligned = true),
        Box::new(|r| r.set_feed_lever(0.7)),
        Box::new(|r| r.set_enable(ButtonState::Released)),
        Box::new(|r| r.set_feed_lever(0.0)),
        Box::new(|r| r.set_enable(ButtonState::Pressed)),
        Box::new(|r| r.base.plausibility_rad.arm = 0.5),
        Box::new(|r| r.base.plausibility_rad.arm = 0.0),
        Box::new(|r| r.set_enable(ButtonState::Released)),
    ];
    for action in script.drain(..) {
        action(&mut rig);
        for _ in 0..12 {
            outs.push(rig.step());
        }
    }
    let mut changes = 0;
    for pair in outs.windows(2) {
        let (a, b) = (&pair[0], &pair[1]);
        match b.mode_change {
            Some(mc) => {
                changes += 1;
                assert_eq!(mc.from, a.mode);
                assert_eq!(mc.to, b.mode);
                assert_ne!(mc.from, mc.to);
            }
            None => assert_eq!(a.mode, b.mode),
        }
        assert_eq!(b.faults_raised, b.faults.difference(a.faults));
        assert_eq!(b.faults_cleared, a.faults.difference(b.faults));
    }
    // Standby→Align→Feed→Hold→Align→Feed→Fault→Standby.
    let modes: Vec<Mode> = outs
        .iter()
        .filter_map(|o| o.mode_change.map(|m| m.to))
        .collect();
    assert_eq!(
        modes,
        vec![
            Mode::Align,
            Mode::Feed,
            Mode::Hold,
            Mode::Align,
            Mode::Feed,
            Mode::Fault,
            Mode::Standby
        ]
    );
    assert_eq!(changes, 7);
    let raised: usize = outs.iter().map(|o| o.faults_raised.len()).sum();
    let cleared: usize = outs.iter().map(|o| o.faults_cleared.len()).sum();
    assert_eq!((raised, cleared), (1, 1));
}

#[test]
fn invalid_config_is_refused_with_its_key() {
    let cfg = SupervisorConfig {
        feed_rate_min_m_per_s: 0.1,
        ..SupervisorConfig::default()
    };
    let err = Supervisor::new(cfg).unwrap_err();
    assert_eq!(err.key(), "feed_rate_min_m_per_s");
    assert!(err.to_string().contains("feed_rate_min_m_per_s"));
    let cfg = SupervisorConfig {
        plausibility_tolerance_rad: f64::NAN,
        ..SupervisorConfig::default()
    };
    assert_eq!(
        Supervisor::new(cfg).unwrap_err().key(),
        "plausibility_tolerance_rad"
    );
    let cfg = SupervisorConfig {
        sensor_timeout_periods: 0,
        ..SupervisorConfig::default()
    };
    assert_eq!(
        Supervisor::new(cfg).unwrap_err().key(),
        "sensor_timeout_periods"
    );
}

#[test]
fn config_round_trips_through_toml_and_rejects_unknown_and_missing_keys() {
    let cfg = SupervisorConfig::default();
    cfg.validate().unwrap();
    let text = toml::to_string(&cfg).unwrap();
    let back: SupervisorConfig = toml::from_str(&text).unwrap();
    assert_eq!(back, cfg);
    // Every safety key is required: a file that omits one is refused, naming it.
    let partial = toml::from_str::<SupervisorConfig>("joystick_period_ms = 50").unwrap_err();
    assert!(partial.to_string().contains("missing field"), "{partial}");
    for line in text.lines() {
        let key = line.split(" =").next().unwrap();
        let without: String = text
            .lines()
            .filter(|l| !l.starts_with(&format!("{key} =")))
            .collect::<Vec<_>>()
            .join("\n");
        let e = toml::from_str::<SupervisorConfig>(&without).unwrap_err();
        assert!(e.to_string().contains(key), "omitting {key}: {e}");
    }
    assert!(
        toml::from_str::<SupervisorConfig>(
            &text.replace("joystick_period_ms", "joystick_perod_ms")
        )
        .is_err()
    );
    let mode: SupervisorConfig = toml::from_str(&text.replace(
        "default_mode = \"assisted\"",
        "default_mode = \"semi_auto\"",
    ))
    .unwrap();
    assert_eq!(mode.default_mode, EngageMode::SemiAuto);
}
