//! `sheetpilerd monitor` black-box, in tmux: a log of an in-process simulation in which the
//! operator presses enable with the feed lever deflected (the daemon faults with
//! `not_neutral_at_engagement`) is played back; the captured pane shows the mode, the fault by
//! name with its DM1 SPN/FMI, the valve currents and the per-message rates. Skipped, saying
//! so, where tmux is not installed (scripts/test-all.sh installs it as root).
#![cfg(all(feature = "sim", feature = "monitor"))]
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use std::process::Command;
use std::time::Duration;

use sheetpiler::daemon::config::DaemonConfig;
use sheetpiler::daemon::simulate;
use sheetpiler::plant::operator::OperatorStep;
use sheetpiler::plant::{OperatorScript, PlantParams};

fn tmux(args: &[&str]) -> std::process::Output {
    Command::new("tmux").args(args).output().unwrap()
}

#[test]
fn the_monitor_shows_mode_fault_valves_and_rates_of_a_log() {
    if Command::new("tmux").arg("-V").output().is_err() {
        eprintln!("SKIPPED: tmux is not installed (scripts/test-all.sh installs it as root)");
        return;
    }
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("monitor-tmux");
    let _ = std::fs::remove_dir_all(&dir);
    let script = OperatorScript {
        steps: vec![OperatorStep {
            at_s: 1.0,
            feed_axis_pct: 50.0,
            boom_axis_pct: 0.0,
            enable: true,
        }],
        ..OperatorScript::default()
    };
    let result = simulate::run_lockstep(
        DaemonConfig::embedded_default().unwrap(),
        PlantParams::default(),
        script,
        4.0,
    )
    .unwrap();
    simulate::write_outputs(&dir, &result).unwrap();
    let log = dir.join("frames.log");

    let session = format!("sheetpiler-monitor-{}", std::process::id());
    let command = format!(
        "{} monitor --log {} --speed 8",
        env!("CARGO_BIN_EXE_sheetpilerd"),
        log.display()
    );
    let out = tmux(&[
        "new-session",
        "-d",
        "-s",
        &session,
        "-x",
        "160",
        "-y",
        "45",
        &command,
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // 4 s of log at 8x: done after 0.5 s; wait for the end of the log.
    let mut pane = String::new();
    for _ in 0..100 {
        std::thread::sleep(Duration::from_millis(100));
        pane = String::from_utf8_lossy(&tmux(&["capture-pane", "-p", "-t", &session]).stdout)
            .into_owned();
        if pane.contains("(end of log)") {
            break;
        }
    }
    let overview = pane.clone();
    // The messages panel.
    tmux(&["send-keys", "-t", &session, "Tab"]);
    std::thread::sleep(Duration::from_millis(400));
    let messages =
        String::from_utf8_lossy(&tmux(&["capture-pane", "-p", "-t", &session]).stdout).into_owned();
    tmux(&["send-keys", "-t", &session, "q"]);
    std::thread::sleep(Duration::from_millis(300));
    let _ = tmux(&["kill-session", "-t", &session]);

    assert!(overview.contains("(end of log)"), "{overview}");
    assert!(overview.contains("mode: Fault"), "{overview}");
    assert!(
        overview.contains("not_neutral_at_engagement (code 34, SPN 520226, FMI 14)"),
        "{overview}"
    );
    assert!(overview.contains("DM1: SPN 520226 FMI 14"), "{overview}");
    assert!(
        overview.contains("feed withheld: fault active"),
        "{overview}"
    );
    assert!(overview.contains("boom:      0.0 mA off"), "{overview}");
    assert!(overview.contains("Standby → Fault"), "{overview}");
    assert!(
        overview.contains("t=3.99 s") || overview.contains("t=4.00 s"),
        "{overview}"
    );
    // Rates over the last second (window edges: ±2 frames): sensors at their DBC's 100 /s,
    // the joystick at 50 /s; ages within one period (10 ms, 20 ms).
    let fields = |name: &str| -> Vec<f64> {
        let line = messages
            .lines()
            .find(|l| l.trim_start_matches('│').starts_with(&format!("{name} ")))
            .unwrap_or_else(|| panic!("no {name} line in\n{messages}"));
        line.trim_matches(|c: char| c == '│' || c.is_whitespace())
            .split_whitespace()
            .skip(1)
            .filter_map(|v| v.parse().ok())
            .collect()
    };
    for (name, rate, max_age_ms) in [
        ("BoomIncl", 100.0, 10.0),
        ("TiltStroke", 100.0, 10.0),
        ("ValveCmd", 100.0, 10.0),
        ("Joystick", 50.0, 20.0),
    ] {
        let f = fields(name);
        assert!((f[1] - rate).abs() <= 2.0, "{name}: {f:?}\n{messages}");
        assert!(f[2] <= max_age_ms, "{name}: {f:?}\n{messages}");
    }
    assert!(messages.contains("bus load"), "{messages}");
}
