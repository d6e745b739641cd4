//! The whole loop in-process: the daemon (supervisor, control core, codec) against the plant
//! model in lock-step on the in-memory bus, with sensor noise, judged on the plant's true
//! state (issue: a 2 m vertical stroke in medium sand keeps the grip point within 20 mm of
//! the line, RMS under 5 mm, and the orientation within 0.15°, RMS under 0.05°).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::float_cmp,
    clippy::panic
)]

use sheetpiler::can::{self, DaemonMode, Message};
use sheetpiler::daemon::config::DaemonConfig;
use sheetpiler::daemon::matrix::{self, Law};
use sheetpiler::daemon::simulate::{self, SimulationResult};
use sheetpiler::plant::{OperatorScript, PlantParams};

/// The nominal stroke with ours (`ours`) or the paper's PID-only law.
fn nominal(seed: u64, ours: bool) -> SimulationResult {
    let mut config = DaemonConfig::embedded_default().unwrap();
    if !ours {
        matrix::apply_law(&mut config, Law::Pid);
    }
    run(config, seed)
}

fn run(config: DaemonConfig, seed: u64) -> SimulationResult {
    let params = PlantParams {
        seed,
        ..PlantParams::default()
    };
    let script = OperatorScript::default();
    let duration_s = script.end_s() + 2.0;
    simulate::run_lockstep(config, params, script, duration_s).unwrap()
}

#[test]
fn a_two_metre_stroke_in_medium_sand_tracks_the_line_within_the_bounds_on_eight_seeds() {
    // Eight noise seeds, not the one the README quotes: each gives other sensor noise and so
    // other commands, and every one must meet the bounds (issue 12). Seeds 1-8 are the first
    // eight, not a pick: `sheetpilerd matrix --nominal --variants 40` measures 1-40.
    for seed in 1..=8 {
        let result = nominal(seed, true);
        let s = result.summary;
        println!("seed {seed}: {s:?}");
        let violations = s.violations(1.9);
        assert!(violations.is_empty(), "seed {seed}: {violations:?}");
        // The stroke really happened: the pile went about 2 m deeper.
        assert!(
            s.final_depth_m > 2.0,
            "seed {seed}: final depth {}",
            s.final_depth_m
        );
        // The sequence an operator sees: standby, align, feed, hold after the release.
        let mut seen = Vec::new();
        for (_, mode, _) in &result.modes {
            if seen.last() != Some(mode) {
                seen.push(*mode);
            }
        }
        assert_eq!(
            seen,
            [
                DaemonMode::Standby,
                DaemonMode::Align,
                DaemonMode::Feed,
                DaemonMode::Hold
            ],
            "seed {seed}"
        );
    }
}

#[test]
fn lock_step_runs_are_bit_identical() {
    let a = nominal(7, true);
    let b = nominal(7, true);
    assert_eq!(a.valve_commands(), b.valve_commands());
    assert_eq!(a.trace.len(), b.trace.len());
    for (x, y) in a.trace.iter().zip(&b.trace) {
        assert_eq!(x, y);
    }
    // And the seed matters: another seed gives other sensor noise, other commands.
    let c = nominal(8, true);
    assert_ne!(a.valve_commands(), c.valve_commands());
}

#[test]
fn every_frame_of_the_run_is_in_the_contract_and_currents_are_zero_outside_the_drive() {
    let result = nominal(2, true);
    let addrs = can::Addresses::default();
    for (_, frame) in &result.frames {
        can::decode(frame, &addrs).unwrap_or_else(|e| panic!("{frame:?}: {e}"));
    }
    assert!(result.summary.current_outside_drive_ma.abs() < f64::EPSILON);
    // The daemon's first frame is its address claim (J1939-81), and it sends nothing else
    // for the 250 ms a contender has to answer.
    let (claim_us, first) = result
        .frames
        .iter()
        .find(|(_, f)| can::j1939::source_address(f.id) == addrs.daemon)
        .unwrap();
    assert!(
        matches!(can::decode(first, &addrs), Ok(Message::AddressClaimed(a)) if a.source_address == addrs.daemon),
        "first frame of the daemon: {first:?}"
    );
    let ready_us = claim_us + can::nm::CLAIM_WAIT_US;
    assert!(
        result
            .frames
            .iter()
            .filter(|(t, f)| *t < ready_us && can::j1939::source_address(f.id) == addrs.daemon)
            .count()
            == 1
    );
    // From then on one valve command per lock-step cycle, plus the safe-state command the
    // daemon writes when it stops: zero current, channels disabled.
    let syncs = result
        .frames
        .iter()
        .filter(|(t, f)| {
            *t >= ready_us && matches!(can::decode(f, &addrs), Ok(Message::SimSync(_)))
        })
        .count();
    let commands = result.valve_commands();
    assert_eq!(commands.len(), syncs + 1);
    match can::decode(commands.last().unwrap(), &addrs).unwrap() {
        Message::ValveCommand(c) => {
            assert!(c.current_ma == [0.0; 3] && c.enabled == [false; 3], "{c:?}")
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn ours_improves_on_the_papers_pid_only_law_in_orientation_and_the_feed_forward_shares_it() {
    // With the boom integral the PID-only law tracks the line sideways as well as ours
    // (docs/robustness.md), so what ours buys is the orientation: without the feed-forward
    // the tilt lags the boom and arm all stroke long, and with one integral gain throughout
    // it trails the ramp of the spool the tilt needs.
    let ours = nominal(3, true).summary;
    let pid = nominal(3, false).summary;
    // Ours without the feed-forward: the tilt's feeding integral gain alone.
    let mut config = DaemonConfig::embedded_default().unwrap();
    config.controller.feed_forward.enabled = false;
    let integral_only = run(config, 3).summary;
    println!("ours: {ours:?}\nPID only: {pid:?}\nno feed-forward: {integral_only:?}");
    assert!(
        ours.orientation_rms_rad < 0.5 * pid.orientation_rms_rad,
        "orientation RMS {} vs {}",
        ours.orientation_rms_rad,
        pid.orientation_rms_rad
    );
    // Measured at the change to the feeding gain: 0.36 against 0.68 mrad (0.53).
    assert!(
        ours.orientation_rms_rad < 0.7 * integral_only.orientation_rms_rad,
        "orientation RMS {} vs {} without the feed-forward",
        ours.orientation_rms_rad,
        integral_only.orientation_rms_rad
    );
}

#[test]
fn the_papers_pid_only_law_misses_the_bounds_on_every_one_of_eight_seeds() {
    // README: "`--no-feed-forward` runs the paper's PID-only law as a baseline ... it misses
    // the bounds". Asserted where it says so, over 8 noise seeds, on the orientation and
    // lateral RMS bounds it misses.
    for seed in 1..=8 {
        let s = nominal(seed, false).summary;
        let v = s.violations(1.9);
        assert!(
            v.iter().any(|m| m.contains("RMS")),
            "seed {seed}: the PID-only baseline met the RMS bounds: {s:?}"
        );
    }
}
