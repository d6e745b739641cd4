//! The closed loop after commissioning (issue 11's last check): on machines that differ from
//! the configuration (valves per direction, flow, spool lag, masses, friction, sensor noise
//! and lag, initial tilt, and the pins), at the README's operating point (A, 3 m/min, θd = 0,
//! a 2 m stroke in the variant's soil), the README's stroke three ways: with the data sheet
//! and the drawing; with the start currents `calibrate valves` identifies on that machine;
//! and with those and the pins `calibrate linkage` fits on it (both through the overlay, as
//! the daemon loads it). Prints each run's figures and the pass counts.
//!
//! Measured when written (variants 1–8): data sheet and drawing 0 of 8 pass (4 never feed:
//! the feed withheld on a wrong start current, or a plausibility fault through the drawing's
//! pins); valves identified 2 of 8; valves and pins 3 of 8 (variants 1 and 5 feed only with
//! the fitted pins). The rest miss on the orientation maximum or stall (boulders, soil):
//! the control law's share, issue 10. Asserted: commissioning never makes a machine worse
//! off (every variant that passes uncommissioned passes commissioned), and at least the 3
//! measured pass commissioned (a regression guard; the target, every variant within
//! the bounds, is not met).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing)]

mod commissioning_common;

use commissioning_common::config;
use sheetpiler::core::linkage::FitLimits;
use sheetpiler::daemon::calibrate;
use sheetpiler::daemon::commission::{identify_machine, linkage_plant, sweep_on_plant};
use sheetpiler::daemon::config::DaemonConfig;
use sheetpiler::daemon::overlay::{CalibrationOverlay, MachineIdentity, OverlayLinkage};
use sheetpiler::daemon::simulate::{
    LATERAL_MAX_M, LATERAL_RMS_M, ORIENTATION_MAX_RAD, ORIENTATION_RMS_RAD, TrackingSummary,
    run_lockstep,
};
use sheetpiler::plant::OperatorScript;
use sheetpiler::plant::variants::{OperatingPoint, Variant};

/// Variants 1..=N.
const N: u64 = 8;

fn passes(s: &TrackingSummary) -> bool {
    s.fed_m > 1.9
        && s.lateral_max_m <= LATERAL_MAX_M
        && s.lateral_rms_m <= LATERAL_RMS_M
        && s.orientation_max_rad <= ORIENTATION_MAX_RAD
        && s.orientation_rms_rad <= ORIENTATION_RMS_RAD
}

fn line(s: &TrackingSummary) -> String {
    format!(
        "fed {:.2} m, lateral {:.1}/{:.1} mm, orientation {:.3}/{:.3} deg{}",
        s.fed_m,
        s.lateral_max_m * 1e3,
        s.lateral_rms_m * 1e3,
        s.orientation_max_rad.to_degrees(),
        s.orientation_rms_rad.to_degrees(),
        if passes(s) { " PASS" } else { "" }
    )
}

#[test]
fn commissioning_does_not_make_a_machine_worse_and_passes_at_least_as_many() {
    let script = OperatorScript::default();
    let duration_s = script.end_s() + 2.0;
    let stroke = |cfg: DaemonConfig, v: &Variant, seed: u64| {
        let params = v.plant_params(seed).unwrap();
        run_lockstep(cfg, params, script.clone(), duration_s)
            .unwrap()
            .summary
    };
    let mut counts = [0_usize; 3];
    let mut worse = Vec::new();
    for seed in 1..=N {
        let mut v = Variant::generate(seed).with_moved_pins();
        v.point = OperatingPoint::default();
        let fits = identify_machine(&v, seed).unwrap();
        let valves_only = {
            let overlay = CalibrationOverlay::from_fits(
                MachineIdentity::of(&config()),
                String::new(),
                String::new(),
                &fits,
            );
            let mut cfg = config();
            overlay
                .apply(std::path::Path::new("(identified)"), &mut cfg)
                .unwrap();
            cfg
        };
        let node = sweep_on_plant(config(), &[0, 1, 2], linkage_plant(&v, seed).unwrap()).unwrap();
        let linkage =
            OverlayLinkage::from_fits(&calibrate::linkage_fits(&node, &FitLimits::default()));
        let mut full = CalibrationOverlay::from_fits(
            MachineIdentity::of(&config()),
            String::new(),
            String::new(),
            &fits,
        );
        full.linkage = linkage;
        let mut commissioned = config();
        full.apply(std::path::Path::new("(commissioned)"), &mut commissioned)
            .unwrap();
        let runs = [
            stroke(config(), &v, seed),
            stroke(valves_only, &v, seed),
            stroke(commissioned, &v, seed),
        ];
        for (count, s) in counts.iter_mut().zip(&runs) {
            *count += usize::from(passes(s));
        }
        if passes(&runs[0]) && !passes(&runs[2]) {
            worse.push(seed);
        }
        println!(
            "variant {seed}: data sheet: {}; valves identified: {}; valves and pins: {}",
            line(&runs[0]),
            line(&runs[1]),
            line(&runs[2])
        );
    }
    println!(
        "passes of {N}: data sheet {}, valves identified {}, valves and pins {}",
        counts[0], counts[1], counts[2]
    );
    assert!(
        worse.is_empty(),
        "worse off commissioned: variants {worse:?}"
    );
    assert!(counts[2] >= counts[0], "{counts:?}");
    assert!(
        counts[2] >= 3,
        "commissioned passes {} of {N} (3 measured)",
        counts[2]
    );
}
