//! Quick robustness sweep of the controller on plant variants the configuration never sees
//! (the full matrix is the `matrix` command; this is the control work's own yardstick).
//!
//! `cargo run --release --example variants -- KIND FIRST LAST [THREADS]` runs seeds
//! FIRST..=LAST of one variant kind and prints the distributions (median, p90, worst, pass
//! rate) of the tracking figures judged on the plant's true state. Kinds: `nominal` (only the
//! sensor noise seed), `deadband` (plant dead band ±12 %), `flow` (±15 %), `soil` (×0.5–2),
//! `tilt` (initial tilt ±2°), `theta5` / `theta-5` (θd = ±5°), `feed1` / `feed6` (1 and
//! 6 m/min), `mixed` (all of the tolerances at once, drawn from the seed).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic,
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss,
    clippy::cast_precision_loss
)]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sheetpiler::daemon::config::DaemonConfig;
use sheetpiler::daemon::simulate::{self, TrackingSummary};
use sheetpiler::plant::operator::{DEFAULT_D_DOT_MAX_M_PER_S, DEFAULT_LEVER_DEAD_ZONE};
use sheetpiler::plant::{OperatorScript, PlantParams};

/// One case: the daemon's configuration, the plant, the operator, the stroke to judge.
struct Case {
    config: DaemonConfig,
    params: PlantParams,
    script: OperatorScript,
    rate_m_per_s: f64,
}

fn script_for(rate_m_per_s: f64, stroke_m: f64) -> OperatorScript {
    let mut s = OperatorScript::default();
    let u = rate_m_per_s / DEFAULT_D_DOT_MAX_M_PER_S;
    let feed = (DEFAULT_LEVER_DEAD_ZONE + (1.0 - DEFAULT_LEVER_DEAD_ZONE) * u) * 100.0;
    // Hold the lever for the stroke at the commanded rate plus 30 % (a governor may slow it).
    let hold_s = stroke_m / rate_m_per_s * 1.3;
    s.steps[2].feed_axis_pct = feed;
    s.steps[3].at_s = 8.0 + hold_s;
    s.steps[4].at_s = 9.0 + hold_s;
    s
}

fn case(kind: &str, seed: u64) -> Case {
    let mut config = DaemonConfig::embedded_default().unwrap();
    let mut params = PlantParams {
        seed,
        ..PlantParams::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x005e_ed0f_c0de);
    let mut rate = 0.05;
    if let Ok(v) = std::env::var("KI_BOOM") {
        config.controller.pid.angular.boom.ki_per_s = v.parse().unwrap();
    }
    if let Ok(v) = std::env::var("KI_TILT") {
        config.controller.pid.angular.tilt.ki_per_s = v.parse().unwrap();
    }
    let sym = |rng: &mut ChaCha8Rng, r: f64| 1.0 + rng.random_range(-r..=r);
    let soil = |p: &mut PlantParams, k: f64| {
        p.soil.shaft_friction_pa *= k;
        p.soil.toe_resistance_pa *= k;
        p.soil.lateral_modulus_n_per_m3 *= k;
        p.soil.lateral_ultimate_n_per_m2 *= k;
    };
    match kind {
        "nominal" => {}
        "deadband" => params.valves.deadband_ma *= sym(&mut rng, 0.12),
        "flow" => params.valves.nominal_flow_m3_per_s *= sym(&mut rng, 0.15),
        "soil" => soil(&mut params, 2f64.powf(rng.random_range(-1.0..=1.0))),
        "tilt" => params.initial.theta_deg += rng.random_range(-2.0..=2.0),
        "theta5" => config.operator.line_angle_deg = 5.0,
        "theta-5" => config.operator.line_angle_deg = -5.0,
        "feed1" => rate = 1.0 / 60.0,
        "feed6" => rate = 0.1,
        "mixed" => {
            params.valves.deadband_ma *= sym(&mut rng, 0.12);
            params.valves.nominal_flow_m3_per_s *= sym(&mut rng, 0.15);
            soil(&mut params, 2f64.powf(rng.random_range(-1.0..=1.0)));
            params.initial.theta_deg += rng.random_range(-2.0..=2.0);
            config.operator.line_angle_deg = rng.random_range(-5.0..=5.0);
            rate = rng.random_range(1.0..=6.0) / 60.0;
        }
        other => panic!("unknown kind {other}"),
    }
    Case {
        config,
        params,
        script: script_for(rate, 2.0),
        rate_m_per_s: rate,
    }
}

fn pct(sorted: &[f64], p: f64) -> f64 {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let kind = args.get(1).cloned().unwrap_or_else(|| "nominal".into());
    let first: u64 = args.get(2).map_or(1, |a| a.parse().unwrap());
    let last: u64 = args.get(3).map_or(first, |a| a.parse().unwrap());
    let threads: u64 = args.get(4).map_or(2, |a| a.parse().unwrap());
    let seeds: Vec<u64> = (first..=last).collect();
    let results = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for t in 0..threads {
            let (seeds, results, kind) = (&seeds, &results, &kind);
            s.spawn(move || {
                for &seed in seeds.iter().skip(t as usize).step_by(threads as usize) {
                    let c = case(kind, seed);
                    let dur = c.script.end_s() + 2.0;
                    let r = simulate::run_lockstep(c.config, c.params, c.script, dur);
                    let row = match r {
                        Ok(r) => (seed, Some(r.summary), c.rate_m_per_s),
                        Err(e) => {
                            eprintln!("seed {seed}: {e}");
                            (seed, None, c.rate_m_per_s)
                        }
                    };
                    results.lock().unwrap().push(row);
                }
            });
        }
    });
    let mut rows = results.into_inner().unwrap();
    rows.sort_by_key(|r| r.0);
    let mut pass = 0;
    let mut cols: [Vec<f64>; 5] = Default::default();
    for (seed, s, rate) in &rows {
        let Some(s): &Option<TrackingSummary> = s else {
            println!("seed {seed}: error");
            continue;
        };
        let v = s.violations(1.9);
        let achieved = if s.feed_s > 0.0 {
            s.fed_m / s.feed_s / rate
        } else {
            0.0
        };
        if v.is_empty() {
            pass += 1;
        }
        println!(
            "seed {seed:3}: lat {:5.2}/{:5.2} mm  ori {:.3}/{:.3}°  fed {:.2} m  rate {:3.0} %  {}",
            s.lateral_max_m * 1e3,
            s.lateral_rms_m * 1e3,
            s.orientation_max_rad.to_degrees(),
            s.orientation_rms_rad.to_degrees(),
            s.fed_m,
            achieved * 100.0,
            v.join("; ")
        );
        for (c, x) in cols.iter_mut().zip([
            s.lateral_max_m * 1e3,
            s.lateral_rms_m * 1e3,
            s.orientation_max_rad.to_degrees(),
            s.orientation_rms_rad.to_degrees(),
            achieved * 100.0,
        ]) {
            c.push(x);
        }
    }
    for c in &mut cols {
        c.sort_by(f64::total_cmp);
    }
    println!("{kind} seeds {first}..={last}: pass {pass}/{}", rows.len());
    if cols[0].is_empty() {
        return;
    }
    for (name, c, worst_low) in [
        ("lateral max mm", &cols[0], false),
        ("lateral RMS mm", &cols[1], false),
        ("orientation max °", &cols[2], false),
        ("orientation RMS °", &cols[3], false),
        ("achieved rate %", &cols[4], true),
    ] {
        let worst = if worst_low { c[0] } else { c[c.len() - 1] };
        let p90 = if worst_low { pct(c, 0.1) } else { pct(c, 0.9) };
        println!(
            "  {name:18} median {:8.3}  p90 {:8.3}  worst {:8.3}",
            pct(c, 0.5),
            p90,
            worst
        );
    }
}
