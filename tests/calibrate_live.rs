//! `calibrate valves` on the live path: the daemon's node in commissioning
//! (`sheetpiler::daemon::calibrate`) and its async loop against the plant model over the
//! in-memory bus, in lock-step, with a scripted technician on the enable button. The same
//! node and loop run on SocketCAN (`sheetpilerd calibrate valves`; the vcan scenario 15).
//!
//! Checked: the start currents of boom and arm, both directions, on plant variants whose true
//! dead bands (per valve and direction, ±15 %) the configuration does not know, within
//! 10 mA; releasing enable mid step zeroes the current in the next cycle and the direction
//! starts again from its drift; a fault mid step aborts with zero current and writes no
//! overlay; nothing moves while enable is held from the start without a fresh press.
//!
//! And `calibrate swing` on the same path: on plant variants, the swing's period and damping
//! ratio through the sensors against the same fit of the plant's true θ in the same run;
//! releasing enable during the pulse zeroes the current in the next cycle and the test
//! starts again.
// Zero current is exactly zero on the bus: the comparisons below are meant to be exact.
#![allow(
    clippy::float_cmp,
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

mod commissioning_common;

use commissioning_common::{config, script};
use sheetpiler::can::{self, DaemonMode, Message};
use sheetpiler::core::commission::Outcome;
use sheetpiler::core::commission::{Abort, TaskError};
use sheetpiler::core::swing_id;
use sheetpiler::daemon::calibrate;
use sheetpiler::daemon::commission::{swing_on_plant, swing_plant, toe_embed_m};
use sheetpiler::daemon::node::DaemonNode;
use sheetpiler::daemon::simulate::{SimulationResult, run_node_lockstep};
use sheetpiler::plant::PlantParams;
use sheetpiler::plant::faults::FaultCommand;
use sheetpiler::plant::variants::Variant;

/// The plant of variant `seed` (`None`: the twin) in valve `valve`'s commissioning posture.
fn plant(seed: Option<u64>, valve: usize) -> PlantParams {
    let mut v = seed.map_or_else(Variant::nominal, Variant::generate);
    v.point.toe_embed_m = toe_embed_m(valve);
    v.plant_params(seed.unwrap_or(1)).unwrap()
}

fn commission(
    valves: &[usize],
    params: PlantParams,
    enable: &[(f64, bool)],
    faults: &[(f64, FaultCommand)],
    duration_s: f64,
) -> (SimulationResult, DaemonNode) {
    let node = calibrate::commissioning_node(config(), valves).unwrap();
    run_node_lockstep(node, params, script(enable), faults, duration_s).unwrap()
}

/// (simulated time µs, value) per frame.
type Timeline<T> = Vec<(u64, T)>;

/// The signed boom, arm and tilt currents of each ValveCmd, with the simulated time, and the
/// enable state of each Joystick frame.
fn commands_and_enable(result: &SimulationResult) -> (Timeline<[f64; 3]>, Timeline<bool>) {
    let addrs = can::Addresses::default();
    let (mut cmds, mut enable) = (Vec::new(), Vec::new());
    for (t, frame) in &result.frames {
        match can::decode(frame, &addrs) {
            Ok(Message::ValveCommand(c)) => {
                let mut i = c.current_ma;
                for (i, on) in i.iter_mut().zip(c.enabled) {
                    if !on {
                        *i = 0.0;
                    }
                }
                cmds.push((*t, i));
            }
            Ok(Message::Joystick(j)) => enable.push((*t, j.enable == can::Button::Pressed)),
            _ => {}
        }
    }
    (cmds, enable)
}

#[test]
fn boom_and_arm_start_currents_within_10_ma_on_plant_variants_through_the_live_node() {
    let mut errors = Vec::new();
    for seed in 1_u64..=8 {
        let params = plant(Some(seed), 0);
        let truth: Vec<[f64; 2]> = (0..2)
            .map(|k| {
                params.valve_trim[k]
                    .deadband_scale
                    .map(|s| s * params.valves.deadband_ma)
            })
            .collect();
        // Released at first, pressed at 1 s and held: four directions in one press.
        let (result, node) = commission(&[0, 1], params, &[(0.0, false), (1.0, true)], &[], 400.0);
        let seq = node.commissioning().unwrap();
        assert!(seq.is_over(), "seed {seed}: {:?}", seq.results());
        assert_eq!(seq.aborted(), None, "seed {seed}");
        let fits = calibrate::fits_by_valve(seq);
        for (k, pair) in [&fits.boom, &fits.arm].into_iter().enumerate() {
            for (d, fit) in pair.iter().enumerate() {
                let fit = fit
                    .as_ref()
                    .unwrap_or_else(|e| panic!("seed {seed} valve {k} dir {d}: {e}"));
                let err = fit.start_current_ma - truth[k][d];
                assert!(
                    err.abs() <= 10.0,
                    "seed {seed} valve {k} dir {d}: {:.1} mA against {:.1}",
                    fit.start_current_ma,
                    truth[k][d]
                );
                errors.push(err.abs());
            }
        }
        // The tilt was never driven, and the bus said Commissioning throughout.
        let (cmds, _) = commands_and_enable(&result);
        assert!(cmds.iter().all(|(_, i)| i[2] == 0.0), "seed {seed}");
        let addrs = can::Addresses::default();
        assert!(result.frames.iter().any(|(_, f)| matches!(
            can::decode(f, &addrs),
            Ok(Message::DaemonStatus(s)) if s.mode == DaemonMode::Commissioning
        )));
        assert!(!result.frames.iter().any(|(_, f)| matches!(
            can::decode(f, &addrs),
            Ok(Message::DaemonStatus(s)) if s.mode != DaemonMode::Commissioning
        )));
    }
    errors.sort_by(f64::total_cmp);
    eprintln!(
        "live node, boom and arm on 8 variants: start current error median {:.2} mA, worst {:.2} over {} sections",
        errors[errors.len() / 2],
        errors[errors.len() - 1],
        errors.len()
    );
}

#[test]
fn releasing_enable_mid_step_zeroes_the_current_in_the_next_cycle_and_the_direction_restarts() {
    // Pressed at 1 s; released at 30 s (boom extend is stepping: 1.6 s of drift, then 1 s a
    // step from 280 mA), pressed again at 32 s.
    let (result, node) = commission(
        &[0],
        plant(None, 0),
        &[(0.0, false), (1.0, true), (30.0, false), (32.0, true)],
        &[],
        300.0,
    );
    let (cmds, enable) = commands_and_enable(&result);
    let released_at = enable
        .iter()
        .find(|&&(t, on)| t > 29_000_000 && !on)
        .map(|&(t, _)| t)
        .unwrap();
    let before: Vec<_> = cmds.iter().filter(|(t, _)| *t < released_at).collect();
    let (_, last) = before.last().unwrap();
    assert!(
        last[0] > 250.0,
        "a step was held before the release: {last:?}"
    );
    // The ValveCmd of the cycle after the release frame, and every one until the new press.
    let after: Vec<_> = cmds
        .iter()
        .filter(|(t, _)| *t > released_at && *t < 32_000_000)
        .collect();
    assert!(!after.is_empty());
    assert!(
        after.iter().all(|(_, i)| *i == [0.0; 3]),
        "zero current from the cycle after the release: {:?}",
        after.first()
    );
    // After the new press the drift comes first (zero for 1.6 s), then the steps again from
    // the first one, and the direction is identified.
    let drift: Vec<_> = cmds
        .iter()
        .filter(|(t, _)| *t > 32_000_000 && *t < 33_400_000)
        .collect();
    assert!(drift.iter().all(|(_, i)| *i == [0.0; 3]));
    let restart = cmds
        .iter()
        .find(|(t, i)| *t > 32_000_000 && i[0] > 0.0)
        .unwrap();
    assert!((restart.1[0] - 280.0).abs() < 0.5, "{restart:?}");
    let seq = node.commissioning().unwrap();
    assert!(
        seq.is_over() && seq.aborted().is_none(),
        "{:?}",
        seq.results()
    );
    assert!(
        seq.results().iter().all(Result::is_ok),
        "{:?}",
        seq.results()
    );
}

#[test]
fn a_held_enable_without_a_fresh_press_moves_nothing() {
    let (result, node) = commission(&[0], plant(None, 0), &[(0.0, true)], &[], 20.0);
    let (cmds, _) = commands_and_enable(&result);
    assert!(cmds.len() > 1000);
    assert!(cmds.iter().all(|(_, i)| *i == [0.0; 3]));
    let seq = node.commissioning().unwrap();
    assert!(!seq.is_over());
    assert_eq!(seq.results(), &[Err(TaskError::NotRun); 2]);
}

#[test]
fn a_stroke_sensor_lost_mid_step_aborts_with_zero_current_and_nothing_is_written() {
    // The boom stroke sensor falls silent at 20 s, while boom extend is stepping.
    let drop: FaultCommand = "drop boom-stroke".parse().unwrap();
    let (result, node) = commission(
        &[0],
        plant(None, 0),
        &[(0.0, false), (1.0, true)],
        &[(20.0, drop)],
        200.0,
    );
    let seq = node.commissioning().unwrap();
    assert!(
        matches!(
            seq.aborted(),
            Some(Abort::Fault(_) | Abort::StrokeInvalid { valve: 0 })
        ),
        "{:?}",
        seq.aborted()
    );
    let (cmds, _) = commands_and_enable(&result);
    assert!(cmds.iter().any(|(t, i)| *t < 20_000_000 && i[0] > 250.0));
    // Zero within the stroke message's timeout after the last frame, and ever after.
    let timeout_us = u64::try_from(
        can::codec::stroke_spec(can::Cylinder::Boom)
            .timeout()
            .unwrap()
            .as_micros(),
    )
    .unwrap();
    assert!(
        cmds.iter()
            .filter(|(t, _)| *t > 20_000_000 + timeout_us + 20_000)
            .all(|(_, i)| *i == [0.0; 3])
    );
    // The loop stopped when the sequence was aborted, long before the 200 s.
    assert!(result.frames.last().unwrap().0 < 30_000_000);
    let dir = std::env::temp_dir().join(format!("sheetpiler-calibrate-{}", std::process::id()));
    let out = dir.join("calibration.toml");
    let err = calibrate::finish(&node, "test".into(), Some(out.clone()), None).unwrap_err();
    assert!(err.to_string().contains("aborted"), "{err}");
    assert!(!out.exists());
}

/// The swing test on `params` with enable per `enable`; the run and the node.
fn swing(params: PlantParams, enable: &[(f64, bool)]) -> (SimulationResult, DaemonNode) {
    let node = calibrate::swing_node(config()).unwrap();
    run_node_lockstep(node, params, script(enable), &[], 90.0).unwrap()
}

#[test]
fn the_swing_through_the_sensors_matches_the_true_swing_on_plant_variants() {
    let (mut period_err, mut zeta_err) = (Vec::new(), Vec::new());
    for seed in 0_u64..=12 {
        let variant = if seed == 0 {
            Variant::nominal()
        } else {
            Variant::generate(seed)
        };
        let params = swing_plant(&variant, seed.max(1)).unwrap();
        let (result, node) = swing_on_plant(config(), params).unwrap();
        let seq = node.commissioning().unwrap();
        assert!(
            seq.is_over() && seq.aborted().is_none(),
            "seed {seed}: {:?}",
            seq.results()
        );
        let fit = match seq.results().first() {
            Some(Ok(Outcome::Swing(f))) => *f,
            other => panic!("seed {seed}: {other:?}"),
        };
        // Only the tilt moved, once: one run of cycles with current, then zero.
        let on: Vec<&sheetpiler::plant::trace::TraceRecord> = result
            .trace
            .iter()
            .filter(|r| r.valve_current_ma.piler != 0.0)
            .collect();
        assert!(!on.is_empty(), "seed {seed}");
        assert!(
            result
                .trace
                .iter()
                .all(|r| r.valve_current_ma.boom == 0.0 && r.valve_current_ma.arm == 0.0)
        );
        let pulse_end_s = on.last().unwrap().time_s;
        // The same fit of the plant's true θ over the same 10 s after the pulse.
        let truth: Vec<(f64, f64)> = result
            .trace
            .iter()
            .filter(|r| r.time_s > pulse_end_s && r.time_s <= pulse_end_s + 10.0)
            .map(|r| (r.time_s - pulse_end_s, r.theta_rad))
            .collect();
        let band_rad = swing_id::SwingConfig::around(400.0).band_rad;
        let true_fit = swing_id::fit(&truth, band_rad).unwrap();
        let dp = (fit.period_s - true_fit.period_s) / true_fit.period_s;
        let dz = (fit.damping_ratio - true_fit.damping_ratio) / true_fit.damping_ratio;
        eprintln!(
            "seed {seed}: period {:.4} s against {:.4} ({:+.2} %), damping ratio {:.4} against {:.4} ({:+.1} %), {} periods, limit {:.2} rad/s",
            fit.period_s,
            true_fit.period_s,
            dp * 100.0,
            fit.damping_ratio,
            true_fit.damping_ratio,
            dz * 100.0,
            fit.cycles,
            fit.loop_gain_limit_per_s()
        );
        assert!(
            dp.abs() <= 0.005,
            "seed {seed}: period {fit:?} against {true_fit:?}"
        );
        assert!(
            dz.abs() <= 0.25,
            "seed {seed}: damping {fit:?} against {true_fit:?}"
        );
        period_err.push(dp.abs());
        zeta_err.push(dz.abs());
        // The report's summary names the limit against the shipped tilt loop; the report
        // files are written, and the fit printed is the sequence's.
        let summary = calibrate::swing_summary(&fit, 8.0);
        assert!(
            summary.contains("against the tilt loop's 8.4 rad/s"),
            "{summary}"
        );
        assert!(summary.contains("set the toe on the ground"), "{summary}");
        assert!(calibrate::swing_summary(&fit, 0.1).contains("can then align"));
        if seed == 0 {
            let dir = std::env::temp_dir().join(format!("sheetpiler-swing-{}", std::process::id()));
            let printed = calibrate::finish_swing(&node, Some(&dir)).unwrap();
            assert_eq!(printed, fit);
            for file in ["swing.csv", "swing.txt", "swing.svg"] {
                assert!(dir.join(file).is_file(), "{file}");
            }
            let csv = std::fs::read_to_string(dir.join("swing.csv")).unwrap();
            assert_eq!(csv.lines().count(), seq.swing_samples().len() + 1);
            let _ = std::fs::remove_dir_all(&dir);
        }
    }
    for v in [&mut period_err, &mut zeta_err] {
        v.sort_by(f64::total_cmp);
    }
    eprintln!(
        "swing test on 13 machines: period error median {:.2} %, worst {:.2} %; damping ratio error median {:.1} %, worst {:.1} %",
        period_err[6] * 100.0,
        period_err[12] * 100.0,
        zeta_err[6] * 100.0,
        zeta_err[12] * 100.0
    );
}

#[test]
fn releasing_enable_during_the_swing_pulse_zeroes_the_current_in_the_next_cycle() {
    let params = swing_plant(&Variant::nominal(), 1).unwrap();
    // A first run to find when the current is on.
    let (first, _) = swing(params.clone(), &[(0.0, false), (1.0, true)]);
    let (cmds, _) = commands_and_enable(&first);
    let on_at = cmds.iter().find(|(_, i)| i[2] != 0.0).unwrap().0;
    #[allow(clippy::cast_precision_loss)]
    let release_s = on_at as f64 * 1e-6 + 0.1;
    let (result, node) = swing(
        params,
        &[
            (0.0, false),
            (1.0, true),
            (release_s, false),
            (release_s + 2.0, true),
        ],
    );
    let (cmds, enable) = commands_and_enable(&result);
    let released_at = enable
        .iter()
        .find(|&&(t, on)| t > on_at && !on)
        .map(|&(t, _)| t)
        .unwrap();
    assert!(
        cmds.iter()
            .any(|(t, i)| *t < released_at && *t > on_at && i[2] != 0.0),
        "the tilt was driven before the release"
    );
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let pressed_again = ((release_s + 2.0) * 1e6) as u64;
    let after: Vec<_> = cmds
        .iter()
        .filter(|(t, _)| *t > released_at && *t < pressed_again)
        .collect();
    assert!(!after.is_empty());
    assert!(
        after.iter().all(|(_, i)| *i == [0.0; 3]),
        "zero current from the cycle after the release: {:?}",
        after.first()
    );
    // After the new press the test starts again from the still pile and finishes.
    let seq = node.commissioning().unwrap();
    assert!(
        seq.is_over() && seq.aborted().is_none(),
        "{:?}",
        seq.results()
    );
    assert!(
        matches!(seq.results().first(), Some(Ok(Outcome::Swing(_)))),
        "{:?}",
        seq.results()
    );
    assert!(cmds.iter().any(|(t, i)| *t > pressed_again && i[2] != 0.0));
}
