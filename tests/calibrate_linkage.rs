//! `calibrate linkage` on the live path: the daemon's node sweeping each joint
//! (`sheetpiler::daemon::calibrate::linkage_node`) and its async loop against the plant model
//! over the in-memory bus, in lock-step, the technician holding enable; then each joint's pin
//! fit (`sheetpiler_core::linkage`).
//!
//! Checked on 20 plant variants whose pins lie up to ±15 mm from the drawing in each
//! coordinate (and whose valves, masses, friction and sensor noise differ from the
//! configuration): every joint fitted, every pin within 5 mm of the truth in what the sensors
//! can see (the truth's triangle turned as the fit's is); the overlay the fits give is taken
//! by the daemon and moves its pins; and a sweep released midway stops at once and goes on
//! from where it was on the next press.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic,
    clippy::float_cmp
)]

mod commissioning_common;

use commissioning_common::{config, script};
use sheetpiler::core::config::JointConfig;
use sheetpiler::core::linkage::{FitLimits, equivalent_pins_m};
use sheetpiler::daemon::calibrate;
use sheetpiler::daemon::commission::{LINKAGE_DURATION_S, linkage_plant, sweep_on_plant};
use sheetpiler::daemon::simulate::run_node_lockstep;
use sheetpiler::plant::variants::Variant;

/// The truth's pins (plant) as the fit reports them: the same triangle, turned nearest the
/// drawing.
fn seen_as(truth: ([f64; 2], [f64; 2]), drawing: &JointConfig) -> ([f64; 2], [f64; 2]) {
    let ([ax, ay], [bx, by]) = truth;
    equivalent_pins_m(
        ax.hypot(ay),
        bx.hypot(by),
        ay.atan2(ax) - by.atan2(bx),
        (drawing.pin_a_m, drawing.pin_b_m),
    )
}

fn distance_m(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// The value at fraction `num/den` of sorted values (nearest rank from below).
fn at(sorted: &[f64], num: usize, den: usize) -> f64 {
    sorted[sorted.len() * num / den]
}

#[test]
fn every_pin_within_5_mm_on_20_plant_variants_through_the_live_node() {
    let names = ["boom", "arm", "tilt"];
    let mut errors_mm = Vec::new();
    let mut refused = Vec::new();
    let mut moved_mm = Vec::new();
    // One thread per variant (each a long lock-step run), judged in seed order.
    let runs = std::thread::scope(|scope| {
        let handles: Vec<_> = (1_u64..=20)
            .map(|seed| {
                scope.spawn(move || {
                    let params = linkage_plant(&Variant::generate(seed), seed).unwrap();
                    let truth = [
                        (params.cylinders.boom.pin_a_m, params.cylinders.boom.pin_b_m),
                        (params.cylinders.arm.pin_a_m, params.cylinders.arm.pin_b_m),
                        (params.cylinders.tilt.pin_a_m, params.cylinders.tilt.pin_b_m),
                    ];
                    (
                        seed,
                        truth,
                        sweep_on_plant(config(), &[0, 1, 2], params).unwrap(),
                    )
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap())
            .collect::<Vec<_>>()
    });
    for (seed, truth, node) in runs {
        let seq = node.commissioning().unwrap();
        assert!(
            seq.is_over() && seq.aborted().is_none(),
            "seed {seed}: over {}, aborted {:?}, {:?}",
            seq.is_over(),
            seq.aborted(),
            seq.results()
        );
        let j = &node.config().controller.joints;
        let drawings = [&j.boom, &j.arm, &j.tilt];
        for (k, fit) in calibrate::linkage_fits(&node, &FitLimits::default())
            .into_iter()
            .enumerate()
        {
            match fit {
                Some(Ok(f)) => {
                    let (a, b) = seen_as(truth[k], drawings[k]);
                    let e = [distance_m(f.pin_a_m, a), distance_m(f.pin_b_m, b)];
                    moved_mm.push(1e3 * distance_m(a, drawings[k].pin_a_m));
                    println!(
                        "seed {seed:>2} {:<4} pin errors A {:.2} mm, B {:.2} mm (±{:.2}/±{:.2}); residual {:.3} mm; swept {:.1}..{:.1} deg",
                        names[k],
                        e[0] * 1e3,
                        e[1] * 1e3,
                        f.pin_a_std_error_m * 1e3,
                        f.pin_b_std_error_m * 1e3,
                        f.rms_residual_m * 1e3,
                        f.swept_rad.0.to_degrees(),
                        f.swept_rad.1.to_degrees()
                    );
                    errors_mm.extend(e.map(|x| x * 1e3));
                }
                Some(Err(e)) => refused.push(format!("seed {seed} {}: {e}", names[k])),
                None => refused.push(format!("seed {seed} {}: not swept", names[k])),
            }
        }
    }
    let mut sorted = errors_mm.clone();
    sorted.sort_by(f64::total_cmp);
    println!(
        "pin errors over {} pins: median {:.2} mm, p90 {:.2} mm, worst {:.2} mm; true pin A moves from the drawing: median {:.1} mm",
        sorted.len(),
        at(&sorted, 1, 2),
        at(&sorted, 9, 10),
        sorted.last().copied().unwrap_or(f64::NAN),
        {
            let mut m = moved_mm.clone();
            m.sort_by(f64::total_cmp);
            at(&m, 1, 2)
        }
    );
    assert!(refused.is_empty(), "not fitted: {refused:#?}");
    assert!(
        sorted.last().is_some_and(|&w| w <= 5.0),
        "worst pin error {:?} mm",
        sorted.last()
    );
}

#[test]
fn the_fitted_overlay_is_taken_by_the_daemon_and_moves_its_pins() {
    let params = linkage_plant(&Variant::generate(7), 7).unwrap();
    let true_boom_a = params.cylinders.boom.pin_a_m;
    let node = sweep_on_plant(config(), &[0], params).unwrap();
    let dir = std::env::temp_dir().join(format!("sheetpiler-linkage-{}", std::process::id()));
    let path = dir.join("calibration.toml");
    let report = dir.join("report");
    let written =
        calibrate::finish_linkage(&node, "test".into(), Some(path.clone()), Some(&report)).unwrap();
    // The report: every sample with its residual, and the plot.
    let csv = std::fs::read_to_string(report.join("linkage-samples.csv")).unwrap();
    assert!(csv.lines().count() > 1000 && csv.lines().skip(1).all(|l| l.starts_with("boom,")));
    let svg = std::fs::read_to_string(report.join("linkage.svg")).unwrap();
    assert!(svg.contains("length residual (mm)") && svg.contains("boom: pins A"));
    let text = std::fs::read_to_string(&written).unwrap();
    assert!(text.contains("[linkage.boom]"), "{text}");
    assert!(
        !text.contains("[linkage.arm]"),
        "only the boom was swept: {text}"
    );
    let mut cfg = config();
    cfg.commissioning.overlay = Some(path);
    let applied = sheetpiler::daemon::overlay::load_and_apply(&mut cfg)
        .unwrap()
        .unwrap();
    let [a_mm, _] = applied.pins_moved_mm[0].unwrap();
    assert!(a_mm > 1.0, "the boom's pin A moved {a_mm} mm");
    assert!(
        applied.summary().contains("boom pins fitted"),
        "{}",
        applied.summary()
    );
    // The daemon's boom pin A is now nearer the (equivalent) truth than the drawing was.
    let drawing = &config().controller.joints.boom;
    let (truth_a, _) = seen_as((true_boom_a, drawing.pin_b_m), drawing);
    let now = cfg.controller.joints.boom.pin_a_m;
    assert!(distance_m(now, truth_a) < distance_m(drawing.pin_a_m, truth_a));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_release_mid_sweep_zeroes_the_current_at_once_and_the_sweep_goes_on_on_the_next_press() {
    let params = linkage_plant(&Variant::generate(3), 3).unwrap();
    let node = calibrate::linkage_node(config(), &[1]).unwrap();
    // Pressed at 1 s, released at 6 s for 2 s, pressed again.
    let enable = [(0.0, false), (1.0, true), (6.0, false), (8.0, true)];
    let (result, node) =
        run_node_lockstep(node, params, script(&enable), &[], LINKAGE_DURATION_S).unwrap();
    let addrs = sheetpiler::can::Addresses::default();
    let arm_ma: Vec<(u64, f64)> = result
        .frames
        .iter()
        .filter_map(|(t, f)| match sheetpiler::can::decode(f, &addrs) {
            Ok(sheetpiler::can::Message::ValveCommand(c)) => {
                Some((*t, if c.enabled[1] { c.current_ma[1] } else { 0.0 }))
            }
            _ => None,
        })
        .collect();
    let driving_before = arm_ma
        .iter()
        .any(|&(t, i)| (5_000_000..6_000_000).contains(&t) && i != 0.0);
    assert!(driving_before, "the arm was swept before the release");
    // The first command after the release's joystick frame is zero, and all until the press.
    let released = arm_ma
        .iter()
        .filter(|&&(t, _)| (6_030_000..8_000_000).contains(&t));
    for &(t, i) in released {
        assert_eq!(i, 0.0, "current {i} mA at {t} µs while released");
    }
    let seq = node.commissioning().unwrap();
    assert!(seq.is_over() && seq.aborted().is_none());
    // What the first press recorded is kept, and the fit has both presses' samples.
    let fit = calibrate::linkage_fits(&node, &FitLimits::default())[1]
        .unwrap()
        .unwrap();
    assert!(fit.samples > 1000, "{fit:?}");
}

/// The twin plant with variant `seed`'s pins (every other figure the configuration's).
fn twin_with_moved_pins(seed: u64) -> sheetpiler::plant::PlantParams {
    let moved = Variant::generate(seed).with_moved_pins();
    let mut twin = Variant::nominal();
    twin.machine = Some(sheetpiler::plant::variants::MachineVariant {
        pins_moved_m: moved.machine.unwrap().pins_moved_m,
        ..Default::default()
    });
    twin.plant_params(seed).unwrap()
}

#[test]
fn the_closed_loop_with_the_fitted_pins_meets_the_nominal_bounds_on_8_pin_variants() {
    use sheetpiler::daemon::simulate::{
        LATERAL_MAX_M, LATERAL_RMS_M, ORIENTATION_MAX_RAD, ORIENTATION_RMS_RAD, run_lockstep,
    };
    use sheetpiler::plant::OperatorScript;
    let script = OperatorScript::default();
    let duration_s = script.end_s() + 2.0;
    for seed in 1_u64..=8 {
        // The sweep on the machine in the sweep's posture, then the stroke on the same
        // machine as the README's.
        let mut sweep_plant = twin_with_moved_pins(seed);
        let stroke_plant = sweep_plant.clone();
        let posture = linkage_plant(&Variant::nominal(), seed).unwrap();
        sweep_plant.initial = posture.initial;
        sweep_plant.soil = posture.soil;
        let node = sweep_on_plant(config(), &[0, 1, 2], sweep_plant).unwrap();
        let fits = calibrate::linkage_fits(&node, &FitLimits::default());
        let overlay = sheetpiler::daemon::overlay::CalibrationOverlay {
            linkage: sheetpiler::daemon::overlay::OverlayLinkage::from_fits(&fits),
            ..sheetpiler::daemon::overlay::CalibrationOverlay::from_fits(
                sheetpiler::daemon::overlay::MachineIdentity::of(&config()),
                String::new(),
                String::new(),
                &sheetpiler::core::per_joint::PerJoint::splat(
                    [Err::<sheetpiler::core::valve_id::ValveFit, _>(
                        sheetpiler::core::commission::TaskError::NotRun,
                    ); 2],
                ),
            )
        };
        let mut fitted = config();
        overlay
            .apply(std::path::Path::new("(fitted)"), &mut fitted)
            .unwrap();
        let s_fitted = run_lockstep(fitted, stroke_plant.clone(), script.clone(), duration_s)
            .unwrap()
            .summary;
        let drawn = run_lockstep(config(), stroke_plant, script.clone(), duration_s).unwrap();
        let drawn_faulted = drawn
            .modes
            .iter()
            .any(|(_, m, _)| *m == sheetpiler::can::DaemonMode::Fault);
        let s_drawn = drawn.summary;
        println!(
            "seed {seed}: fitted pins lateral max/RMS {:.2}/{:.2} mm, orientation {:.3}/{:.3} deg, fed {:.2} m; the drawing's {:.2}/{:.2} mm, {:.3}/{:.3} deg, fed {:.2} m{}",
            s_fitted.lateral_max_m * 1e3,
            s_fitted.lateral_rms_m * 1e3,
            s_fitted.orientation_max_rad.to_degrees(),
            s_fitted.orientation_rms_rad.to_degrees(),
            s_fitted.fed_m,
            s_drawn.lateral_max_m * 1e3,
            s_drawn.lateral_rms_m * 1e3,
            s_drawn.orientation_max_rad.to_degrees(),
            s_drawn.orientation_rms_rad.to_degrees(),
            s_drawn.fed_m,
            if drawn_faulted { " (fault)" } else { "" }
        );
        assert!(
            s_fitted.fed_m > 1.9,
            "seed {seed}: fed {} m",
            s_fitted.fed_m
        );
        assert!(
            s_fitted.lateral_max_m <= LATERAL_MAX_M
                && s_fitted.lateral_rms_m <= LATERAL_RMS_M
                && s_fitted.orientation_max_rad <= ORIENTATION_MAX_RAD
                && s_fitted.orientation_rms_rad <= ORIENTATION_RMS_RAD,
            "seed {seed}: {s_fitted:?}"
        );
    }
}
