//! The pile log: a simulated stroke yields one record whose figures equal the daemon-measured
//! figures `simulate` reports (from the DaemonTracking frames on the bus, so equal to their
//! resolution: 0.01 mm, 0.001°); kill -9 while records are being written leaves a log whose
//! every line parses.
#![cfg(feature = "sim")]
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use std::process::Command;
use std::time::Duration;

use sheetpiler::daemon::config::DaemonConfig;
use sheetpiler::daemon::pilelog::{self, PileRecord};
use sheetpiler::daemon::simulate;
use sheetpiler::plant::{OperatorScript, PlantParams};

fn fresh_dir(name: &str) -> std::path::PathBuf {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn a_simulated_stroke_yields_one_record_with_the_daemon_measured_figures() {
    let dir = fresh_dir("pilelog-sim");
    let mut config = DaemonConfig::embedded_default().unwrap();
    config.pile_log.dir = Some(dir.clone());
    // The hash is of the configuration the daemon ran (lock-step sets the SimSync trigger).
    config.cycle.trigger = sheetpiler::daemon::config::CycleTrigger::SimSync;
    let hash = pilelog::config_hash(&config);
    let script = OperatorScript::default();
    let duration_s = script.end_s() + 2.0;
    let result =
        simulate::run_lockstep(config, PlantParams::default(), script, duration_s).unwrap();
    let (records, bad) = pilelog::read_dir(&dir).unwrap();
    assert_eq!(bad, 0);
    assert_eq!(records.len(), 1, "{records:?}");
    let r: &PileRecord = &records[0];
    let m = result.summary.measured;
    assert!(m.samples > 3000, "{m:?}");
    assert_eq!(r.feed_cycles, m.samples);
    // The frames carry the lateral deviation at 0.01 mm and the orientation at 0.001°: the
    // record (unquantised) and the frames agree to half of that.
    let near = |a: f64, b: f64, tol: f64, what: &str| {
        assert!((a - b).abs() <= tol, "{what}: record {a} vs simulate {b}");
    };
    near(
        r.lateral_max_mm,
        m.lateral_max_m * 1e3,
        0.005,
        "lateral max",
    );
    near(
        r.lateral_rms_mm,
        m.lateral_rms_m * 1e3,
        0.005,
        "lateral RMS",
    );
    near(
        r.orientation_max_deg,
        m.orientation_max_rad.to_degrees(),
        0.0005,
        "orientation max",
    );
    near(
        r.orientation_rms_deg,
        m.orientation_rms_rad.to_degrees(),
        0.0005,
        "orientation RMS",
    );
    // The feed coordinate moved by the 2 m stroke (what simulate saw the grip point do on
    // the plant's side: within 2 cm of it).
    near(r.depth_driven_m, result.summary.fed_m, 0.02, "depth driven");
    assert_eq!(r.ended_by, "enable released");
    assert!(r.faults.is_empty(), "{:?}", r.faults);
    assert_eq!(r.config_hash, hash);
    assert!(r.end_unix_s - r.start_unix_s > 40.0, "{r:?}");

    // `sheetpilerd piles --csv` lists it.
    let out = Command::new(env!("CARGO_BIN_EXE_sheetpilerd"))
        .args(["piles", "--csv", "--dir"])
        .arg(&dir)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), 2, "{stdout}");
    assert!(lines[0].starts_with("start_utc,end_utc,theta_d_deg"));
    assert!(lines[1].contains(",enable released,,"), "{stdout}");
    let out = Command::new(env!("CARGO_BIN_EXE_sheetpilerd"))
        .args(["piles", "--since", "2999-01-01", "--dir"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stdout).contains("0 records"));
}

#[test]
fn kill_9_during_writes_leaves_a_log_whose_every_line_parses() {
    let dir = fresh_dir("pilelog-kill");
    let mut total_lines = 0;
    for (i, delay_ms) in [40u64, 90, 150, 230, 60, 310].iter().enumerate() {
        let mut child = Command::new(env!("CARGO_BIN_EXE_sheetpilerd"))
            .args(["piles", "--append-forever", "--dir"])
            .arg(&dir)
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(*delay_ms));
        child.kill().unwrap(); // SIGKILL
        let _ = child.wait();
        let mut lines = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            let text = std::fs::read_to_string(&path).unwrap();
            assert!(
                text.is_empty() || text.ends_with('\n'),
                "round {i}: {} ends in a torn line",
                path.display()
            );
            for line in text.lines() {
                serde_json::from_str::<PileRecord>(line)
                    .unwrap_or_else(|e| panic!("round {i}: {}: {e}: {line}", path.display()));
                lines += 1;
            }
        }
        assert!(lines > 0, "round {i}: nothing written");
        total_lines = lines;
    }
    // Rotation by size kept the files bounded (8 KiB each, three rotated files).
    assert!(total_lines < 200, "{total_lines}");
    assert!(dir.join("piles.1.jsonl").exists());
}
