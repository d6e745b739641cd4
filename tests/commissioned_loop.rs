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
//! 2026-12-25, with the valves' dither (`dither_fraction` 0.0075): own ground 1, 1, 3, 3 of
//! 8; nominal ground 3, 3, 5, 5 (README); without it 0, 1, 3, 3 and 1, 2, 4, 4.
//!
//! A second test draws the machines as issue 11's check describes them: 20 that differ from
//! the configuration only in what commissioning measures (start currents and flows per
//! valve and direction, the pins), in the README's ground. Commissioned, 17 of 20 pass (8
//! uncommissioned, 16 with the valves as the plant truly has them; without the dither 12, 6
//! and 14); see its docs.
//!
//! Measured when written (variants 1–8): 0, 0 and 3 of 8 within the bounds (re-measured
//! 2026-12-24: 0, 1 and 3; variant 5 with the fitted pins only at the orientation bound,
//! 0.150°; 2026-12-25 with the flow gains: 0, 1, 3 and 3, no pass changed by them). Uncommissioned
//! 4 never feed (a start current the data sheet has wrong withholds the feed, or the
//! drawing's pins trip the plausibility check) and 2 feed the whole stroke; with pins and
//! valves, 5 feed it whole. The pins alone rescue none (each of those also has a wrong start
//! current), but two (variants 1 and 5) need them: with the drawing's pins the valves cannot
//! even be identified. The rest miss on the orientation maximum or stall in their soils: the
//! control law's share, issue 10. Asserted: commissioning makes at most one stroke worse off
//! (measured with the dither: variant 7 in the nominal ground, 0.147° of orientation
//! maximum on the data sheet and 0.172° commissioned; without the dither none, and that
//! stroke missed uncommissioned too), at least as many pass commissioned as uncommissioned,
//! and at least the 3 measured pass commissioned in their own ground and the 5 in the
//! nominal ground (regression guards; the target, every variant within the bounds,
//! is not met).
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
use sheetpiler::daemon::matrix;
use sheetpiler::daemon::overlay::{CalibrationOverlay, MachineIdentity, OverlayLinkage};
use sheetpiler::daemon::simulate::{
    LATERAL_MAX_M, LATERAL_RMS_M, ORIENTATION_MAX_RAD, ORIENTATION_RMS_RAD, TrackingSummary,
    run_lockstep,
};
use sheetpiler::plant::OperatorScript;
use sheetpiler::plant::params::valves::ValveTrim;
use sheetpiler::plant::variants::{MachineVariant, OperatingPoint, SoilPreset, Variant};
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

/// Machine `v` (drawn from `seed`) commissioned in the README's order through the daemon's
/// node: the configurations of its four strokes, uncommissioned, pins fitted, pins and start
/// currents, pins, start currents and flow gains.
fn commission(v: &Variant, seed: u64) -> [DaemonConfig; 4] {
    let identity = || MachineIdentity::of(&config());
    let none = PerJoint::splat([Err::<ValveFit, _>(TaskError::NotRun); 2]);
    // In the order of the README: the pins first (the sweep needs no start current: it
    // ramps), then the valves, measured with the fitted pins (with the drawing's, the
    // supervisor's plausibility check stops a machine whose pins moved).
    let node = sweep_on_plant(config(), &[0, 1, 2], linkage_plant(v, seed).unwrap()).unwrap();
    let mut overlay =
        CalibrationOverlay::from_fits(identity(), String::new(), String::new(), &none);
    overlay.linkage =
        OverlayLinkage::from_fits(&calibrate::linkage_fits(&node, &FitLimits::default()));
    let mut pins = config();
    overlay.apply(Path::new("(linkage)"), &mut pins).unwrap();
    let fits = identify_machine(&pins, v, seed).unwrap();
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
    [config(), pins, start_currents, commissioned]
}

/// The README's stroke with configuration `cfg` on machine `v` (noise seed `seed`).
fn stroke(cfg: DaemonConfig, v: &Variant, seed: u64) -> TrackingSummary {
    let script = OperatorScript::default();
    let duration_s = script.end_s() + 2.0;
    let params = v.plant_params(seed).unwrap();
    run_lockstep(cfg, params, script, duration_s)
        .unwrap()
        .summary
}

/// Variant `seed` commissioned in the README's order, and its four strokes: uncommissioned,
/// pins fitted, pins and start currents, pins, start currents and flow gains; each in the
/// variant's own ground (its soil, layers and boulder) and in the nominal ground (the
/// machine alone differs).
fn commission_and_run(seed: u64) -> [[TrackingSummary; 4]; 2] {
    let mut v = Variant::generate(seed).with_moved_pins();
    v.point = OperatingPoint::default();
    let configs = commission(&v, seed);
    let nominal_ground = Variant {
        soil: SoilPreset::Nominal,
        boulder: None,
        ..v.clone()
    };
    [&v, &nominal_ground].map(|ground| configs.clone().map(|cfg| stroke(cfg, ground, seed)))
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
        worse.len() <= 1,
        "worse off commissioned: variants {worse:?} (variant 7 in the nominal ground measured)"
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
        counts[1][3] >= 5,
        "commissioned passes {} of {N} in the nominal ground (5 measured)",
        counts[1][3]
    );
}

/// Machine `seed` as issue 11's check describes its variants: it differs from the
/// configuration in what commissioning measures, each valve's start current and flow per
/// direction (drawn as the matrix draws them) and every cylinder's pins
/// ([`Variant::with_moved_pins`]), and is the configuration's twin in everything else (spool
/// lag, oil, friction, masses, sensors, the README's ground and operating point).
fn measured_only(seed: u64) -> Variant {
    let drawn = Variant::generate(seed).with_moved_pins();
    let drawn_machine = drawn.machine.unwrap_or_default();
    Variant {
        seed,
        machine: Some(MachineVariant {
            valve_trim: drawn_machine.valve_trim.map(|t| ValveTrim {
                spool_time_constant_s: None,
                ..t
            }),
            pins_moved_m: drawn_machine.pins_moved_m,
            ..MachineVariant::default()
        }),
        ..Variant::nominal()
    }
}

/// `cfg` with each valve's true start currents and rated flows per direction, as the plant
/// `v` has them: a perfect valve identification (an upper bound for it).
fn with_true_valves(mut cfg: DaemonConfig, v: &Variant, seed: u64) -> DaemonConfig {
    matrix::configure_true_valves(&mut cfg, &v.plant_params(seed).unwrap(), true);
    cfg
}

/// Issue 11's closed-loop check as its text draws the machines: 20 that differ from the
/// configuration in what commissioning measures and in nothing else ([`measured_only`]),
/// commissioned in the README's order, then the README's stroke. A fifth stroke has the
/// fitted pins and each valve as the plant truly has it (tilt flow included, which
/// commissioning does not identify): what a perfect valve identification would give.
///
/// Measured 2026-12-25 (`cargo test --release --test commissioned_loop machines_that --
/// --nocapture`), with the valves' dither (`dither_fraction` 0.0075, docs/robustness.md,
/// "Dither"): within the bounds 8 of 20 with the data sheet and the drawing (6 never feed or
/// stop at once: a start current the data sheet has wrong), 10 with the fitted pins, 16 with
/// the pins and start currents, 17 commissioned (the flow gains too), 16 with the true
/// valves. Every commissioned stroke feeds the whole 2 m within the lateral bounds (at most
/// 8.0 mm, RMS 2.3 mm); the commissioned orientation maxima are 0.064–0.149° where they pass,
/// and machines 7, 15 and 20 miss at 0.167°, 0.179° and 0.160° (machine 7 passes on the data
/// sheet at 0.139°: the one machine worse off).
///
/// Without the dither: 6, 6, 12, 12 and 14. The 8 misses were then all the orientation
/// maximum (0.151–0.260°). With the toe 0.3 m in the soil the alignment swings slowly
/// through the tolerance (machine 5: 1.5° → −0.55° → +0.18° → −0.2° over 8 s, the pile going
/// 50 mm up and down in the soil), and the stroke starts during that swing. Below the
/// valves' ramp the loops had a dead zone, which the dither closes.
///
/// Asserted, as regression guards at the measured figures: at least 17 pass commissioned, no
/// fewer than uncommissioned, and at most the one machine worse off. The target,
/// every machine within the bounds, is missed by three.
#[test]
fn machines_that_differ_in_what_commissioning_measures_commissioned() {
    const SEEDS: u64 = 20;
    let seeds: Vec<u64> = (1..=SEEDS).collect();
    // Two threads (the CI machine's cores), each a share of the machines.
    let all: Vec<[TrackingSummary; 5]> = std::thread::scope(|scope| {
        let handles: Vec<_> = seeds
            .chunks(seeds.len().div_ceil(2))
            .map(|chunk| {
                scope.spawn(move || {
                    chunk
                        .iter()
                        .map(|&seed| {
                            let v = measured_only(seed);
                            let [sheet, pins, starts, commissioned] = commission(&v, seed);
                            let perfect = with_true_valves(pins.clone(), &v, seed);
                            [sheet, pins, starts, commissioned, perfect]
                                .map(|cfg| stroke(cfg, &v, seed))
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    let mut counts = [0_usize; 5];
    let mut worse = Vec::new();
    for (seed, runs) in seeds.iter().zip(&all) {
        for (count, s) in counts.iter_mut().zip(runs) {
            *count += usize::from(passes(s));
        }
        if passes(&runs[0]) && !passes(&runs[3]) {
            worse.push(*seed);
        }
        println!(
            "machine {seed}: data sheet and drawing: {}; pins fitted: {}; pins and start currents: {}; commissioned: {}; pins fitted, true valves: {}",
            line(&runs[0]),
            line(&runs[1]),
            line(&runs[2]),
            line(&runs[3]),
            line(&runs[4])
        );
    }
    println!(
        "passes of {SEEDS}: data sheet and drawing {}, pins fitted {}, pins and start currents {}, commissioned {}, pins fitted and true valves {}",
        counts[0], counts[1], counts[2], counts[3], counts[4]
    );
    assert!(
        worse.len() <= 1,
        "worse off commissioned: machines {worse:?} (7 measured)"
    );
    assert!(counts[3] >= counts[0], "{counts:?}");
    assert!(
        counts[3] >= 17,
        "commissioned passes {} of {SEEDS} (17 measured)",
        counts[3]
    );
}
