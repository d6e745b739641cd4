//! The calibration overlay end to end, through the binary: `sheetpilerd calibrate valves
//! --plant` identifies a plant variant whose valves differ from the configuration (it does
//! not see their true start currents) and writes the overlay; `check-config` loads it on top
//! of the configuration, from `[commissioning] overlay` or from `$STATE_DIRECTORY`, and
//! refuses another machine's overlay or a configured one that is missing (exit 78).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use sheetpiler::daemon::commission::toe_embed_m;
use sheetpiler::daemon::config::DEFAULT_CONFIG_TOML;
use sheetpiler::daemon::overlay::{CalibrationOverlay, DirectionFit};
use sheetpiler::plant::variants::Variant;

fn sheetpilerd(args: &[&str], state_dir: Option<&Path>) -> Output {
    let mut command = Command::new(env!("CARGO_BIN_EXE_sheetpilerd"));
    command.args(args).env_remove("STATE_DIRECTORY");
    if let Some(dir) = state_dir {
        command.env("STATE_DIRECTORY", dir);
    }
    command.output().unwrap()
}

fn temp_dir(test: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("sheetpiler-overlay-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// The shipped configuration with `[commissioning] overlay` set and `unit_number` replaced.
fn config_file(dir: &Path, overlay: &Path, unit_number: &str) -> PathBuf {
    let shipped = DEFAULT_CONFIG_TOML;
    assert!(shipped.contains("unit_number = \"unset\""));
    let body = shipped.replace(
        "unit_number = \"unset\"",
        &format!("unit_number = \"{unit_number}\""),
    );
    let commented = "# overlay = \"/var/lib/sheetpiler/calibration.toml\"";
    assert!(body.contains(commented));
    let body = body.replace(commented, &format!("overlay = \"{}\"", overlay.display()));
    let path = dir.join(format!("sheetpilerd-{unit_number}.toml"));
    std::fs::write(&path, body).unwrap();
    path
}

#[test]
fn a_commissioned_variant_gets_its_own_start_currents_and_only_its_machine_takes_them() {
    let dir = temp_dir("variant");
    let seed = 4_u64;
    let overlay_path = dir.join("calibration.toml");
    let unit = "EX-0017";
    let config = config_file(&dir, &overlay_path, unit);
    let run = sheetpilerd(
        &[
            "calibrate",
            "valves",
            "--plant",
            "--variant-seed",
            &seed.to_string(),
            "--config",
            config.to_str().unwrap(),
            "--out",
            overlay_path.to_str().unwrap(),
        ],
        None,
    );
    assert!(
        run.status.success(),
        "calibrate failed: {}",
        text(&run.stderr)
    );
    let report = text(&run.stdout);
    assert!(report.contains("boom extend  start current"), "{report}");

    // Every direction identified and within 10 mA of the variant's truth (unseen by it).
    let overlay =
        CalibrationOverlay::from_toml(&std::fs::read_to_string(&overlay_path).unwrap()).unwrap();
    assert_eq!(overlay.machine.unit_number, unit);
    let variant = Variant::generate(seed);
    let valves = [
        &overlay.valves.boom,
        &overlay.valves.arm,
        &overlay.valves.tilt,
    ];
    let mut found = Vec::new();
    for (k, valve) in valves.into_iter().enumerate() {
        let mut v = variant.clone();
        v.point.toe_embed_m = toe_embed_m(k);
        let params = v.plant_params(1).unwrap();
        let scale = params.valve_trim[k].deadband_scale;
        let fits: [&Option<DirectionFit>; 2] = [&valve.extend, &valve.retract];
        for (fit, scale) in fits.into_iter().zip(scale) {
            let truth = params.valves.deadband_ma * scale;
            let fit = fit
                .as_ref()
                .unwrap_or_else(|| panic!("valve {k}: a direction is missing"));
            assert!(
                (fit.start_current_ma - truth).abs() <= 10.0,
                "valve {k}: {:.1} mA identified against {truth:.1} mA true",
                fit.start_current_ma
            );
            assert!(fit.uncertainty_ma > 0.0 && fit.uncertainty_ma <= 10.0);
        }
        found.push(valve.start_currents_ma().map(Option::unwrap));
    }
    // The variant's valves really differ from the data sheet: the overlay changes something.
    assert!(
        found.iter().flatten().any(|m| (m - 400.0).abs() > 5.0),
        "{found:?}"
    );

    // The daemon takes them, on this machine.
    let check = sheetpilerd(
        &["check-config", "--config", config.to_str().unwrap()],
        None,
    );
    assert!(check.status.success(), "{}", text(&check.stderr));
    let said = text(&check.stdout);
    assert!(said.contains("configuration OK"), "{said}");
    assert!(
        said.contains(&format!(
            "boom 400.0/400.0 → {:.1}/{:.1} mA",
            found[0][0], found[0][1]
        )),
        "{said}"
    );

    // Another machine (another unit_number in [j1939]) refuses it, naming both.
    let other = config_file(&dir, &overlay_path, "EX-0099");
    let refused = sheetpilerd(&["check-config", "--config", other.to_str().unwrap()], None);
    assert_eq!(refused.status.code(), Some(78), "{}", text(&refused.stdout));
    let why = text(&refused.stderr);
    assert!(
        why.contains("EX-0017") && why.contains("EX-0099") && why.contains("calibration.toml"),
        "{why}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_state_directory_overlay_is_found_and_a_configured_one_must_exist() {
    let dir = temp_dir("state");
    // The twin plant, written where the service finds it: $STATE_DIRECTORY/calibration.toml.
    let run = sheetpilerd(&["calibrate", "valves", "--plant"], Some(&dir));
    assert!(
        run.status.success(),
        "calibrate failed: {}",
        text(&run.stderr)
    );
    assert!(dir.join("calibration.toml").is_file());
    let check = sheetpilerd(&["check-config"], Some(&dir));
    assert!(check.status.success(), "{}", text(&check.stderr));
    assert!(
        text(&check.stdout).contains("calibration overlay"),
        "{}",
        text(&check.stdout)
    );
    // No overlay in the state directory: the data sheet, and no error.
    let empty = temp_dir("state-empty");
    let check = sheetpilerd(&["check-config"], Some(&empty));
    assert!(check.status.success(), "{}", text(&check.stderr));
    assert!(!text(&check.stdout).contains("calibration overlay"));
    // A configured overlay that is not there is a configuration error.
    let missing = dir.join("nowhere.toml");
    let config = config_file(&dir, &missing, "unset");
    let refused = sheetpilerd(
        &["check-config", "--config", config.to_str().unwrap()],
        None,
    );
    assert_eq!(refused.status.code(), Some(78));
    assert!(text(&refused.stderr).contains("nowhere.toml"));
    // `calibrate` without --plant is the live procedure: on an interface that is not there it
    // says which (exit 69) and writes nothing; --variant-seed is for the plant only.
    let out = dir.join("live.toml");
    let live = sheetpilerd(
        &[
            "calibrate",
            "valves",
            "--interface",
            "sheetpiler-none0",
            "--out",
            out.to_str().unwrap(),
        ],
        None,
    );
    assert_eq!(live.status.code(), Some(69), "{}", text(&live.stderr));
    assert!(text(&live.stderr).contains("sheetpiler-none0"));
    assert!(!out.exists());
    let usage = sheetpilerd(&["calibrate", "valves", "--variant-seed", "3"], None);
    assert_eq!(usage.status.code(), Some(64), "{}", text(&usage.stderr));
    // `calibrate sensors` without a reference has nothing to zero, and says what to give.
    let none = sheetpilerd(&["calibrate", "sensors"], None);
    assert_eq!(none.status.code(), Some(1), "{}", text(&none.stderr));
    assert!(
        text(&none.stderr).contains("--piler-deg"),
        "{}",
        text(&none.stderr)
    );
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&empty);
}
