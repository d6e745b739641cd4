//! `calibrate sensors` on the live path: the daemon's node zeroing the sensors
//! (`sheetpiler::daemon::calibrate`) against the plant over the in-memory bus, in lock-step,
//! on plant variants whose inclinometers and stroke sensors carry offsets the configuration
//! does not know (bias faults from the start). The reference posture is the plant's true one,
//! as a total station and a tape measure it.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

mod commissioning_common;

use commissioning_common::{config, script};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sheetpiler::daemon::calibrate::{self, Reference};
use sheetpiler::daemon::config::DaemonConfig;
use sheetpiler::daemon::simulate::run_node_lockstep;
use sheetpiler::plant::faults::FaultCommand;
use sheetpiler::plant::variants::Variant;
use sheetpiler::plant::{OperatorScript, PlantParams};

/// Enable released at first, pressed at 1 s and held.
fn held_from_1_s() -> OperatorScript {
    script(&[(0.0, false), (1.0, true)])
}

const SENSORS: [&str; 6] = [
    "boom-incl",
    "arm-incl",
    "piler-incl",
    "boom-stroke",
    "arm-stroke",
    "tilt-stroke",
];

/// The plant of variant `seed`, parked: the pile's toe 0.3 m in the ground, the vibrator off.
fn parked(seed: u64) -> PlantParams {
    let mut v = Variant::generate(seed);
    v.point.toe_embed_m = 0.3;
    let mut params = v.plant_params(seed).unwrap();
    params.initial.vibrator_on = false;
    params
}

/// Zeroes all six sensors of variant `seed` with `biases` (degrees, mm) the configuration
/// does not know. Returns each sensor's error: the offset found plus the bias (what remains
/// of the sensor's error once the offset is applied), degrees or mm, and the node.
fn zero(seed: u64, biases: [f64; 6]) -> ([f64; 6], sheetpiler::daemon::node::DaemonNode) {
    let params = parked(seed);
    let faults: Vec<(f64, FaultCommand)> = SENSORS
        .iter()
        .zip(biases)
        .map(|(name, b)| (0.0, format!("bias {name} {b}").parse().unwrap()))
        .collect();
    // A first run measures the reference posture the way a total station would: the true
    // angles and lengths over the same window, from the plant's state.
    let config = config();
    let retracted = [
        params.cylinders.boom.retracted_length_m,
        params.cylinders.arm.retracted_length_m,
        params.cylinders.tilt.retracted_length_m,
    ];
    let placeholder = Reference {
        angle_deg: [Some(0.0); 3],
        length_m: [Some(2.0); 3],
    };
    let node = calibrate::zeroing_node(config.clone(), &placeholder).unwrap();
    let (result, node) =
        run_node_lockstep(node, params.clone(), held_from_1_s(), &faults, 10.0).unwrap();
    let (start_us, end_us) = node.zeroing_window_us().unwrap();
    let window: Vec<_> = result
        .trace
        .iter()
        .filter(|r| {
            let t_us = (r.time_s * 1e6).round();
            t_us > start_us as f64 && t_us <= end_us as f64
        })
        .collect();
    assert!(
        window.len() >= 90,
        "{} trace rows in the window",
        window.len()
    );
    let n = window.len() as f64;
    let mean = |f: &dyn Fn(&sheetpiler::plant::TraceRecord) -> f64| {
        window.iter().map(|r| f(r)).sum::<f64>() / n
    };
    let reference = Reference {
        angle_deg: [
            Some(mean(&|r| r.phi_rad.boom.to_degrees())),
            Some(mean(&|r| (r.phi_rad.boom + r.phi_rad.arm).to_degrees())),
            Some(mean(&|r| {
                (r.phi_rad.boom + r.phi_rad.arm + r.phi_rad.piler).to_degrees()
            })),
        ],
        length_m: [
            Some(retracted[0] + mean(&|r| r.cylinder_m.boom)),
            Some(retracted[1] + mean(&|r| r.cylinder_m.arm)),
            Some(retracted[2] + mean(&|r| r.cylinder_m.piler)),
        ],
    };
    // The same run with the references given (lock-step: the same window, the same
    // readings).
    let node = calibrate::zeroing_node(config.clone(), &reference).unwrap();
    let (_, node) = run_node_lockstep(node, params, held_from_1_s(), &faults, 10.0).unwrap();
    assert_eq!(node.zeroing_window_us(), Some((start_us, end_us)));
    let z = node.zeroing().unwrap();
    assert!(z.is_over() && z.aborted().is_none());
    let mut errors = [0.0; 6];
    for (i, r) in z.results().iter().enumerate() {
        let f = r.unwrap_or_else(|e| panic!("seed {seed} {}: {e}", SENSORS[i]));
        // Configured: retracted length as the data sheet says; the plant's may differ, and
        // the offset takes that up too (it is what the tape measured).
        let expected = if i < 3 {
            -biases[i]
        } else {
            let j = i - 3;
            let configured = [
                config.controller.joints.boom.cylinder.retracted_m,
                config.controller.joints.arm.cylinder.retracted_m,
                config.controller.joints.tilt.cylinder.retracted_m,
            ][j];
            (retracted[j] - configured) * 1000.0 - biases[i]
        };
        errors[i] = f.offset - expected;
    }
    (errors, node)
}

#[test]
fn offsets_within_0_02_deg_and_0_5_mm_on_20_plant_variants_with_unknown_biases() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (mut incl, mut stroke) = (Vec::new(), Vec::new());
    for seed in 1..=20_u64 {
        let biases = std::array::from_fn(|i| {
            if i < 3 {
                rng.random_range(-1.0..1.0)
            } else {
                rng.random_range(-5.0..5.0)
            }
        });
        let (errors, _) = zero(seed, biases);
        for (i, e) in errors.iter().enumerate() {
            let (list, bound) = if i < 3 {
                (&mut incl, 0.02)
            } else {
                (&mut stroke, 0.5)
            };
            assert!(
                e.abs() <= bound,
                "seed {seed} {}: offset off by {e:.4} (bias {:.3})",
                SENSORS[i],
                biases[i]
            );
            list.push(e.abs());
        }
    }
    for (name, list, unit) in [
        ("inclinometers", &mut incl, "°"),
        ("strokes", &mut stroke, " mm"),
    ] {
        list.sort_by(f64::total_cmp);
        eprintln!(
            "{name}: offset error over {} sensors: median {:.4}{unit}, p90 {:.4}{unit}, worst {:.4}{unit}",
            list.len(),
            list[list.len() / 2],
            list[list.len() * 9 / 10],
            list[list.len() - 1]
        );
    }
}

#[test]
fn the_overlay_keeps_the_valve_section_and_the_daemon_applies_the_offsets() {
    let biases = [0.4, -0.3, 0.25, 3.0, -2.0, 1.0];
    let (_, node) = zero(3, biases);
    let dir = std::env::temp_dir().join(format!("sheetpiler-zero-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("calibration.toml");
    // A valve section from an earlier `calibrate valves --plant` of the same machine.
    let valves = sheetpiler::daemon::commission::calibrate_on_plant(
        &sheetpiler::daemon::commission::CalibrateOptions {
            config: None,
            variant_seed: Some(3),
            noise_seed: 1,
            out: Some(out.clone()),
            report: Some(dir.join("report")),
        },
    );
    assert!(valves.is_ok(), "{valves:?}");
    // Its report: every identified direction's moving steps, and the plot.
    let steps = std::fs::read_to_string(dir.join("report/valves-steps.csv")).unwrap();
    for valve in ["boom", "arm", "tilt"] {
        for direction in ["extend", "retract"] {
            let rows = steps
                .lines()
                .filter(|l| l.starts_with(&format!("{valve},{direction},")))
                .count();
            assert!(rows >= 2, "{valve} {direction}: {rows} steps in the report");
        }
    }
    // The flow balance: boom and arm have their gain, the tilt (no transmitters) says why not.
    let flow = std::fs::read_to_string(dir.join("report/valves-flow.csv")).unwrap();
    for valve in ["boom", "arm"] {
        for direction in ["extend", "retract"] {
            let row = flow
                .lines()
                .find(|l| l.starts_with(&format!("{valve},{direction},")))
                .unwrap_or_else(|| panic!("{valve} {direction} missing:\n{flow}"));
            let gain: f64 = row.split(',').nth(2).unwrap().parse().unwrap();
            assert!((0.05..0.2).contains(&gain), "{row}");
        }
    }
    assert!(
        flow.lines()
            .any(|l| l.starts_with("tilt,extend,") && l.contains("no chamber pressures")),
        "{flow}"
    );
    let svg = std::fs::read_to_string(dir.join("report/valves.svg")).unwrap();
    assert!(svg.contains("speed beyond the drift (mm/s)") && svg.contains("tilt retract: start"));
    calibrate::finish_zeroing(&node, "test".into(), Some(out.clone())).unwrap();
    let text = std::fs::read_to_string(&out).unwrap();
    let overlay = sheetpiler::daemon::overlay::CalibrationOverlay::from_toml(&text).unwrap();
    assert!(
        overlay.valves.boom.extend.is_some(),
        "the valve section is kept:\n{text}"
    );
    let mut config = DaemonConfig::embedded_default().unwrap();
    let applied = overlay.apply(&out, &mut config).unwrap();
    let got = config.calibration.boom_incl.offset;
    assert!((got + 0.4).abs() < 0.02, "{got}");
    assert!(
        applied.summary().contains("boom_incl offset 0.000 → "),
        "{}",
        applied.summary()
    );
    assert!(config.controller.valves.boom.deadband_retract_ma.is_some());
    let _ = std::fs::remove_dir_all(&dir);
}
