//! `sheetpilerd metrics`: on the outputs of the simulated stroke (its `frames.log` and the
//! plant's `trace.csv`) it gives the figures `simulate` reports, true and measured: one
//! implementation (`sheetpiler_core::metrics`), whichever way the stroke is read.
#![cfg(feature = "sim")]
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

mod common;

use std::process::Command;

#[test]
fn metrics_of_the_logged_stroke_equal_the_simulate_summary() {
    let (result, dir) = common::nominal_outputs("metrics-nominal");
    let out = Command::new(env!("CARGO_BIN_EXE_sheetpilerd"))
        .args(["metrics", "--json", "--log"])
        .arg(dir.join("frames.log"))
        .arg("--trace")
        .arg(dir.join("trace.csv"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    let report: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let s = result.summary;
    let truth = &report["truth"];
    let measured = &report["measured"];
    // trace.csv holds the state to its printed precision: the figures agree to that.
    let near = |v: &serde_json::Value, want: f64, tol: f64, what: &str| {
        let got = v.as_f64().unwrap();
        assert!(
            (got - want).abs() <= tol,
            "{what}: metrics {got} vs simulate {want}"
        );
    };
    near(
        &truth["lateral_max_m"],
        s.lateral_max_m,
        1e-6,
        "lateral max",
    );
    near(
        &truth["lateral_rms_m"],
        s.lateral_rms_m,
        1e-6,
        "lateral RMS",
    );
    near(
        &truth["orientation_max_rad"],
        s.orientation_max_rad,
        1e-7,
        "orientation max",
    );
    near(
        &truth["orientation_rms_rad"],
        s.orientation_rms_rad,
        1e-7,
        "orientation RMS",
    );
    near(&truth["fed_m"], s.fed_m, 1e-6, "fed");
    assert_eq!(truth["samples"].as_u64(), Some(s.measured.samples));
    // The measured figures come from the same DaemonTracking frames: identical.
    assert_eq!(measured["samples"].as_u64(), Some(s.measured.samples));
    near(
        &measured["lateral_max_m"],
        s.measured.lateral_max_m,
        1e-12,
        "measured lateral max",
    );
    near(
        &measured["lateral_rms_m"],
        s.measured.lateral_rms_m,
        1e-12,
        "measured lateral RMS",
    );
    near(
        &measured["orientation_max_rad"],
        s.measured.orientation_max_rad,
        1e-12,
        "measured orientation max",
    );
    let window = report["feed_window"].as_array().unwrap();
    let cycles = window[1].as_u64().unwrap() - window[0].as_u64().unwrap() + 1;
    assert_eq!(cycles, s.measured.samples);

    // The table names both sources.
    let out = Command::new(env!("CARGO_BIN_EXE_sheetpilerd"))
        .args(["metrics", "--log"])
        .arg(dir.join("frames.log"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    assert!(stdout.contains("feed window: cycles"), "{stdout}");
    assert!(stdout.contains("measured"), "{stdout}");
    assert!(!stdout.contains("true "), "no trace given: {stdout}");
}
