//! The closed loop after commissioning (issue 11's last check): on machines that differ from
//! the configuration (valves per direction, flow, spool lag, masses, friction, sensor noise
//! and lag, initial tilt, and the pins), at the README's operating point (A, 3 m/min, θd = 0,
//! a 2 m stroke in the variant's soil), commissioned in the README's order through the
//! daemon's node (`calibrate linkage`, then `calibrate valves` with the fitted pins), the
//! README's stroke four ways: with the data sheet and the drawing; with the fitted pins; with
//! the pins and the identified start currents; and with the flow gains from the chamber
//! pressures too (through the overlay, as the daemon loads it). Each stroke runs in the
//! variant's own ground and in the nominal ground (the machine alone differs: what
//! commissioning measures). Prints each run's figures and the pass counts.
//!
//! 2026-12-25, own ground: 0, 1, 3, 3 of 8; nominal ground: 1, 2, 4, 4 (README).
//!
//! Measured when written (variants 1–8): 0, 0 and 3 of 8 within the bounds (re-measured
//! 2026-12-24: 0, 1 and 3; variant 5 with the fitted pins only at the orientation bound,
//! 0.150°; 2026-12-25 with the flow gains: 0, 1, 3 and 3, no pass changed by them). Uncommissioned
//! 4 never feed (a start current the data sheet has wrong withholds the feed, or the
//! drawing's pins trip the plausibility check) and 2 feed the whole stroke; with pins and
//! valves, 5 feed it whole. The pins alone rescue none (each of those also has a wrong start
//! current), but two (variants 1 and 5) need them: with the drawing's pins the valves cannot
//! even be identified. The rest miss on the orientation maximum or stall in their soils: the
//! control law's share, issue 10. Asserted: commissioning never makes a machine worse off
//! (every variant that passes uncommissioned passes commissioned), and at least the 3
//! measured pass commissioned in their own ground and the 4 in the nominal ground (regression
//! guards; the target, every variant within the bounds, is not met).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing)]

mod commissioning_common;

use commissioning_common::config;
use sheetpiler::core::commission::TaskError;
use sheetpiler::core::linkage::FitLimits;
use sheetpiler::core::per_joint::PerJoint;
use sheetpiler::core::valve_id::ValveFit;
use sheetpiler::daemon::calibrate;
use sheetpiler::daemon::commission::{identify_machine, linkage_plant, sweep_on_plant};
use sheetpiler::daemon::config::DaemonConfig;
use sheetpiler::daemon::overlay::{CalibrationOverlay, MachineIdentity, OverlayLinkage};
use sheetpiler::daemon::simulate::{
    LATERAL_MAX_M, LATERAL_RMS_M, ORIENTATION_MAX_RAD, ORIENTATION_RMS_RAD, TrackingSummary,
    run_lockstep,
};
use sheetpiler::plant::OperatorScript;
use sheetpiler::plant::variants::{OperatingPoint, SoilPreset, Variant};
use std::path::Path;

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

/// Variant `seed` commissioned in the README's order, and its four strokes: uncommissioned,
/// pins fitted, pins and start currents, pins, start currents and flow gains; each in the
/// variant's own ground (its soil, layers and boulder) and in the nominal ground (the
/// machine alone differs).
fn commission_and_run(seed: u64) -> [[TrackingSummary; 4]; 2] {
    let script = OperatorScript::default();
    let duration_s = script.end_s() + 2.0;
    let stroke = |cfg: DaemonConfig, v: &Variant| {
        let params = v.plant_params(seed).unwrap();
        run_lockstep(cfg, params, script.clone(), duration_s)
            .unwrap()
            .summary
    };
    let identity = || MachineIdentity::of(&config());
    let none = PerJoint::splat([Err::<ValveFit, _>(TaskError::NotRun); 2]);
    let mut v = Variant::generate(seed).with_moved_pins();
    v.point = OperatingPoint::default();
    // In the order of the README: the pins first (the sweep needs no start current: it
    // ramps), then the valves, measured with the fitted pins (with the drawing's, the
    // supervisor's plausibility check stops a machine whose pins moved).
    let node = sweep_on_plant(config(), &[0, 1, 2], linkage_plant(&v, seed).unwrap()).unwrap();
    let mut overlay =
        CalibrationOverlay::from_fits(identity(), String::new(), String::new(), &none);
    overlay.linkage =
        OverlayLinkage::from_fits(&calibrate::linkage_fits(&node, &FitLimits::default()));
    let mut pins = config();
    overlay.apply(Path::new("(linkage)"), &mut pins).unwrap();
    let fits = identify_machine(&pins, &v, seed).unwrap();
    overlay.valves =
        CalibrationOverlay::from_fits(identity(), String::new(), String::new(), &fits).valves;
    let mut commissioned = config();
    overlay
        .apply(Path::new("(commissioned)"), &mut commissioned)
        .unwrap();
    // The boom and arm must have had their flow gains (the embedded configuration sets the
    // supply pressure), else the last two runs are the same run.
    let flows = [&overlay.valves.boom, &overlay.valves.arm]
        .iter()
        .flat_map(|d| [&d.extend, &d.retract])
        .filter(|d| {
            d.as_ref()
                .is_some_and(|d| d.flow_gain_l_per_min_per_ma.is_some())
        })
        .count();
    assert!(flows > 0, "variant {seed}: no flow gain identified");
    let mut starts_only = overlay.clone();
    for d in [&mut starts_only.valves.boom, &mut starts_only.valves.arm]
        .into_iter()
        .flat_map(|d| [&mut d.extend, &mut d.retract])
        .flatten()
    {
        d.flow_gain_l_per_min_per_ma = None;
    }
    let mut start_currents = config();
    starts_only
        .apply(Path::new("(start currents)"), &mut start_currents)
        .unwrap();
    let nominal_ground = Variant {
        soil: SoilPreset::Nominal,
        boulder: None,
        ..v.clone()
    };
    [&v, &nominal_ground].map(|ground| {
        [
            stroke(config(), ground),
            stroke(pins.clone(), ground),
            stroke(start_currents.clone(), ground),
            stroke(commissioned.clone(), ground),
        ]
    })
}

#[test]
fn commissioning_does_not_make_a_machine_worse_and_passes_at_least_as_many() {
    // One thread per variant: each is a long lock-step run of its own.
    let all: Vec<[[TrackingSummary; 4]; 2]> = std::thread::scope(|scope| {
        let handles: Vec<_> = (1..=N)
            .map(|seed| scope.spawn(move || commission_and_run(seed)))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let mut counts = [[0_usize; 4]; 2];
    let mut worse = Vec::new();
    for (seed, grounds) in (1..=N).zip(&all) {
        for ((ground, runs), counts) in ["its own ground", "the nominal ground"]
            .iter()
            .zip(grounds)
            .zip(counts.iter_mut())
        {
            for (count, s) in counts.iter_mut().zip(runs) {
                *count += usize::from(passes(s));
            }
            if passes(&runs[0]) && !passes(&runs[3]) {
                worse.push((seed, *ground));
            }
            println!(
                "variant {seed} in {ground}: data sheet and drawing: {}; pins fitted: {}; pins and start currents: {}; pins, start currents and flow gains: {}",
                line(&runs[0]),
                line(&runs[1]),
                line(&runs[2]),
                line(&runs[3])
            );
        }
    }
    for (ground, c) in ["their own ground", "the nominal ground"]
        .iter()
        .zip(counts)
    {
        println!(
            "passes of {N} in {ground}: data sheet and drawing {}, pins fitted {}, pins and start currents {}, and flow gains {}",
            c[0], c[1], c[2], c[3]
        );
    }
    assert!(
        worse.is_empty(),
        "worse off commissioned: variants {worse:?}"
    );
    for c in counts {
        assert!(c[3] >= c[0], "{counts:?}");
    }
    assert!(
        counts[0][3] >= 3,
        "commissioned passes {} of {N} in their own ground (3 measured)",
        counts[0][3]
    );
    assert!(
        counts[1][3] >= 4,
        "commissioned passes {} of {N} in the nominal ground (4 measured)",
        counts[1][3]
    );
}
