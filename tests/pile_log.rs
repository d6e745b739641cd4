//! The pile log: a simulated stroke yields one record whose figures equal the daemon-measured
//! figures `simulate` reports (from the DaemonTracking frames on the bus, so equal to their
//! resolution: 0.01 mm, 0.001°) and whose trace, merged by `sheetpiler_core::metrics`, gives
//! the record's figures; `sheetpilerd plot --pile` renders it; kill -9 while records are being
//! written leaves a log whose every line parses and every named trace is whole.
#![cfg(feature = "sim")]
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

mod common;

use std::process::Command;
use std::time::Duration;

use common::fresh_dir;
use sheetpiler::core::metrics::TrackingMetrics;
use sheetpiler::daemon::config::DaemonConfig;
use sheetpiler::daemon::pilelog::{self, PileRecord};

#[test]
fn a_simulated_stroke_yields_one_record_with_the_daemon_measured_figures() {
    let dir = fresh_dir("pilelog-sim");
    let mut config = DaemonConfig::embedded_default().unwrap();
    config.pile_log.dir = Some(dir.clone());
    // The hash is of the configuration the daemon ran (lock-step sets the SimSync trigger).
    config.cycle.trigger = sheetpiler::daemon::config::CycleTrigger::SimSync;
    let hash = pilelog::config_hash(&config);
    let result = common::nominal_run(config);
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

    // Its trace, beside it: what the daemon saw at 10 Hz; its rows' feed cycles merged by
    // core::metrics are the record's figures (to rounding: the file holds RMS, not sums).
    assert_eq!(r.id, Some(1));
    assert_eq!(r.trace.as_deref(), Some("pile-1.csv"));
    let rows = pilelog::read_trace(&dir.join("pile-1.csv")).unwrap();
    let stroke_s = (r.end_cycle_us - r.start_cycle_us) as f64 / 1e6;
    assert!(rows.len() as f64 >= stroke_s * 10.0, "{} rows", rows.len());
    assert!(
        rows.len() as f64 <= stroke_s * 10.0 + 3.0,
        "{} rows",
        rows.len()
    );
    assert!(
        rows.windows(2)
            .all(|w| w[1].t_s > w[0].t_s && w[1].t_s - w[0].t_s <= 0.1 + 1e-9)
    );
    let f = pilelog::trace_figures(&rows);
    assert_eq!(f.samples, r.feed_cycles);
    let same = |a: f64, b: f64, what: &str| {
        assert!(
            (a - b).abs() <= 1e-9 * b.abs().max(1.0),
            "{what}: trace {a} vs record {b}"
        );
    };
    same(f.lateral_max_m * 1e3, r.lateral_max_mm, "lateral max");
    same(f.lateral_rms_m * 1e3, r.lateral_rms_mm, "lateral RMS");
    same(
        f.orientation_max_rad.to_degrees(),
        r.orientation_max_deg,
        "orientation max",
    );
    same(
        f.orientation_rms_rad.to_degrees(),
        r.orientation_rms_deg,
        "orientation RMS",
    );
    // The rows' own samples over the feed (one cycle in ten) are the same stroke: below the
    // record's maxima, their RMS near the record's.
    let mut sampled = TrackingMetrics::new();
    for row in rows.iter().filter(|row| row.feeding) {
        sampled.push(row.lateral_m, row.orientation_rad);
    }
    let s = sampled.figures();
    assert!(s.samples * 10 >= r.feed_cycles - 10, "{s:?}");
    assert!(s.lateral_max_m * 1e3 <= r.lateral_max_mm + 1e-9, "{s:?}");
    assert!(s.orientation_max_rad.to_degrees() <= r.orientation_max_deg + 1e-9);
    assert!(
        (s.lateral_rms_m * 1e3 / r.lateral_rms_mm - 1.0).abs() < 0.1,
        "{s:?} {r:?}"
    );
    assert!((s.orientation_rms_rad.to_degrees() / r.orientation_rms_deg - 1.0).abs() < 0.1);
    let depth = rows.iter().rev().find(|row| row.feeding).unwrap().d_m - r.start_d_m;
    assert!(
        (depth - r.depth_driven_m).abs() < 0.01,
        "{depth} vs {}",
        r.depth_driven_m
    );

    // `sheetpilerd plot --pile 1` draws it: phases shaded, bounds as bands, axes with units.
    let svg = dir.join("pile-1.svg");
    let out = Command::new(env!("CARGO_BIN_EXE_sheetpilerd"))
        .args(["plot", "--pile", "1", "--state-dir"])
        .arg(&dir)
        .arg("--out")
        .arg(&svg)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&svg).unwrap();
    for want in [
        "phase: align",
        "phase: feed",
        "RMS bound ±5 mm",
        "max bound ±20 mm",
        "bound ±0.15° (feed)",
        "lateral deviation (measured, mm)",
        "θd − θ (measured, deg)",
        "boom valve (mA)",
        "tilt valve (mA)",
        "d − d_i (m)",
        "time (s)",
        "lateral (mm)",
        "current (mA)",
        "depth (m)",
    ] {
        assert!(text.contains(want), "plot lacks {want:?}");
    }
    // The shading: the align and feed colours fill rectangles.
    for fill in ["#FFECB3", "#C8E6C9"] {
        assert!(
            text.contains(&format!("fill=\"{fill}\"")),
            "no {fill} shading"
        );
    }
    let out = Command::new(env!("CARGO_BIN_EXE_sheetpilerd"))
        .args(["plot", "--pile", "2", "--state-dir"])
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(66), "no pile 2");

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

/// Whether a pile log file in `dir` holds a whole line.
fn has_a_record(dir: &std::path::Path) -> bool {
    std::fs::read_dir(dir).is_ok_and(|entries| {
        entries.filter_map(Result::ok).any(|e| {
            let path = e.path();
            path.extension().is_some_and(|x| x == "jsonl")
                && std::fs::read_to_string(&path).is_ok_and(|t| t.contains('\n'))
        })
    })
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
        // The kill must land among the writes, not before the process has started (a debug
        // build on a loaded CI machine took longer than 40 ms to write its first record):
        // wait for the log to hold a record, then let it write on for the delay.
        let deadline = std::time::Instant::now() + Duration::from_secs(30);
        while !has_a_record(&dir) && std::time::Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(2));
        }
        std::thread::sleep(Duration::from_millis(*delay_ms));
        child.kill().unwrap(); // SIGKILL
        let _ = child.wait();
        let mut lines = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_none_or(|e| e != "jsonl") {
                continue;
            }
            let text = std::fs::read_to_string(&path).unwrap();
            assert!(
                text.is_empty() || text.ends_with('\n'),
                "round {i}: {} ends in a torn line",
                path.display()
            );
            for line in text.lines() {
                let record = serde_json::from_str::<PileRecord>(line)
                    .unwrap_or_else(|e| panic!("round {i}: {}: {e}: {line}", path.display()));
                // The trace it names is there and whole (written before the record).
                let trace = dir.join(record.trace.as_deref().unwrap());
                let rows = pilelog::read_trace(&trace)
                    .unwrap_or_else(|e| panic!("round {i}: {}: {e}", trace.display()));
                assert_eq!(rows.len(), 20, "round {i}: {}", trace.display());
                lines += 1;
            }
        }
        assert!(lines > 0, "round {i}: nothing written");
        total_lines = lines;
    }
    // Rotation by size kept the files bounded (8 KiB each, three rotated files).
    assert!(total_lines < 200, "{total_lines}");
    assert!(dir.join("piles.1.jsonl").exists());
    // The traces of the records rotated out went with them; a kill between the two leaves
    // traces no record names, and the next start (its first append) removes them: after it,
    // the traces are exactly those the records name.
    let mut writer = pilelog::PileLogWriter::new(dir.clone(), 8192, 3);
    writer
        .append_stroke(&pilelog::demo_stroke(1_000_000))
        .unwrap();
    let mut named = std::collections::BTreeSet::new();
    let mut traces = std::collections::BTreeSet::new();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if name.starts_with("pile-") && name.ends_with(".csv") {
            traces.insert(name);
        } else if name.ends_with(".jsonl") {
            for line in std::fs::read_to_string(&path).unwrap().lines() {
                let record: PileRecord = serde_json::from_str(line).unwrap();
                named.insert(record.trace.unwrap());
            }
        }
    }
    assert_eq!(
        traces, named,
        "after a start, no trace without a record and none missing"
    );
}

/// A stroke into a boulder the machine cannot push through (the soil ×7.5 over 0.3 m from
/// 1.2 m below the surface: the README stroke's toe reaches it 0.9 m into the stroke) is
/// recorded as refused where it was, and ended by the withheld feed's fault.
#[test]
fn a_refused_stroke_records_where_the_pile_met_refusal() {
    let dir = fresh_dir("pilelog-refusal");
    let mut config = DaemonConfig::embedded_default().unwrap();
    config.pile_log.dir = Some(dir.clone());
    let mut params = sheetpiler::plant::PlantParams::default();
    params.soil.layers = vec![sheetpiler::plant::params::SoilLayer {
        from_depth_m: 1.2,
        to_depth_m: 1.5,
        factor: 7.5,
    }];
    let script = sheetpiler::plant::OperatorScript::default();
    let duration_s = script.end_s() + 2.0;
    sheetpiler::daemon::simulate::run_lockstep(config, params, script, duration_s).unwrap();
    let (records, bad) = pilelog::read_dir(&dir).unwrap();
    assert_eq!(bad, 0);
    let r = records.first().unwrap();
    let at = r
        .refused_at_m
        .unwrap_or_else(|| panic!("no refusal recorded: {r:?}"));
    assert!((0.85..=0.95).contains(&at), "refused at {at} m");
    assert!(r.depth_driven_m >= at && r.depth_driven_m < 1.0, "{r:?}");
    assert_eq!(r.ended_by, "feed_withheld");
    assert!(
        r.faults.iter().any(|f| f.name == "feed_withheld"),
        "{:?}",
        r.faults
    );
    // The CSV view carries it in its last column.
    let row = pilelog::csv_row(r);
    assert!(row.ends_with(&format!(",{at:.3}")), "{row}");
    assert!(pilelog::CSV_HEADER.ends_with(",refused_at_m"));
}
