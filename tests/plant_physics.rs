//! Physics tests of the plant model (issue 4): hold within leakage drift, valve step speed
//! against the orifice law, hydraulic natural frequency of the loaded boom, passivity,
//! relief valves.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use nalgebra::Vector3;
use sheetpiler::plant::Plant;
use sheetpiler::plant::driver::ValveCommand;
use sheetpiler::plant::geometry::{CylinderPins, Posture};
use sheetpiler::plant::mechanics::MassModel;
use sheetpiler::plant::params::PlantParams;

const DT: f64 = 0.01;

/// Default machine with the pile lifted clear of the ground (ground far below the tip).
fn in_air() -> PlantParams {
    let mut p = PlantParams::default();
    p.soil.ground_y_m = -10.0;
    p
}

fn area(d: f64) -> f64 {
    std::f64::consts::PI / 4.0 * d * d
}

/// Number of periods in `seconds`.
fn periods(seconds: f64) -> usize {
    let n = (seconds / DT).round();
    assert!((0.0..1e7).contains(&n));
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let n = n as usize;
    n
}

/// Runs `seconds` of simulated time, commanding `current` every period.
fn run(plant: &mut Plant, seconds: f64, current: Option<[f64; 3]>) {
    let n = periods(seconds);
    for _ in 0..n {
        if let Some(c) = current {
            assert!(plant.command_valves(&ValveCommand::valid(c)));
        }
        plant.step(DT).unwrap();
    }
}

#[test]
fn closed_valves_hold_the_loaded_boom_within_leakage_drift() {
    let p = in_air();
    let mut plant = Plant::new(p.clone()).unwrap();
    run(&mut plant, 0.5, None);
    // Quasi-static leakage drift of the boom: the load is carried, so
    // A·ṗ_a = a·ṗ_b with ṗ = β/V·(q_leak ∓ A·v) gives
    // v = (A·q_a/V_a − a·q_b/V_b) / (A²/V_a + a²/V_b).
    let c = &p.cylinders.boom;
    let n = f64::from(c.count);
    let (aa, ab) = (n * area(c.bore_m), n * (area(c.bore_m) - area(c.rod_m)));
    let g = p.valves.leakage_m3_per_s_pa;
    let gi = n * c.internal_leakage_m3_per_s_pa;
    let pt = p.hydraulics.tank_pa;
    let x0 = plant.truth().cylinder_m.boom;
    let mut predicted = 0.0;
    for _ in 0..400 {
        let t = plant.truth();
        let (pa, pb, ps, x) = (
            t.p_cap_pa.boom,
            t.p_rod_pa.boom,
            t.p_supply_pa,
            t.cylinder_m.boom,
        );
        let va = n * c.dead_volume_m3 + aa * x;
        let vb = n * c.dead_volume_m3 + ab * (c.stroke_m - x);
        let qa = g * (ps - pa) + g * (pt - pa) + gi * (pb - pa);
        let qb = g * (ps - pb) + g * (pt - pb) + gi * (pa - pb);
        let v = (aa * qa / va - ab * qb / vb) / (aa * aa / va + ab * ab / vb);
        predicted += v * DT;
        plant.step(DT).unwrap();
    }
    let drift = plant.truth().cylinder_m.boom - x0;
    println!(
        "boom drift over 4 s: {:.4} mm, leakage prediction {:.4} mm",
        drift * 1e3,
        predicted * 1e3
    );
    assert!(
        predicted.abs() > 1e-5,
        "leakage must cause a measurable drift"
    );
    assert!(
        (drift - predicted).abs() < 0.2 * predicted.abs() + 2e-5,
        "drift {drift} vs leakage prediction {predicted}"
    );

    // Without any leakage the boom does not move at all (beyond numerical noise).
    let mut tight = in_air();
    tight.valves.leakage_m3_per_s_pa = 0.0;
    for c in [
        &mut tight.cylinders.boom,
        &mut tight.cylinders.arm,
        &mut tight.cylinders.tilt,
    ] {
        c.internal_leakage_m3_per_s_pa = 0.0;
    }
    let mut plant = Plant::new(tight).unwrap();
    let x0 = plant.truth().cylinder_m;
    run(&mut plant, 3.0, None);
    for (a, b) in plant.truth().cylinder_m.iter().zip(x0) {
        assert!((a - b).abs() < 1e-5, "tight cylinder moved {} m", a - b);
    }
}

/// Mean piston speed and mean pressures of function `j` over `seconds`.
fn measure(plant: &mut Plant, j: usize, seconds: f64, current: [f64; 3]) -> (f64, f64, f64, f64) {
    let n = periods(seconds);
    let x0 = plant.truth().cylinder_m.into_array()[j];
    let (mut pa, mut pb, mut ps) = (0.0, 0.0, 0.0);
    for _ in 0..n {
        plant.command_valves(&ValveCommand::valid(current));
        plant.step(DT).unwrap();
        let t = plant.truth();
        pa += t.p_cap_pa.into_array()[j];
        pb += t.p_rod_pa.into_array()[j];
        ps += t.p_supply_pa;
    }
    let k = n as f64;
    let v = (plant.truth().cylinder_m.into_array()[j] - x0) / seconds;
    (v, pa / k, pb / k, ps / k)
}

#[test]
fn valve_step_gives_q_over_a_at_the_pressure_drop() {
    let p = in_air();
    let c_full = p.valves.nominal_flow_m3_per_s / p.valves.nominal_pressure_drop_pa.sqrt();
    // 800 mA: half way between dead band (400) and full flow (1200) → spool 0.5.
    let x_spool = (800.0 - p.valves.deadband_ma) / (p.valves.full_flow_ma - p.valves.deadband_ma);
    let pt = p.hydraulics.tank_pa;

    // Boom down (negative current): supply → rod side, cap side → tank.
    let mut plant = Plant::new(p.clone()).unwrap();
    run(&mut plant, 0.6, Some([-800.0, 0.0, 0.0]));
    let (v, pa, pb, ps) = measure(&mut plant, 0, 0.3, [-800.0, 0.0, 0.0]);
    let c = &p.cylinders.boom;
    let n = f64::from(c.count);
    let (aa, ab) = (n * area(c.bore_m), n * (area(c.bore_m) - area(c.rod_m)));
    let q_in = c_full * x_spool * (ps - pb).sqrt();
    let q_out = c_full * x_spool * (pa - pt).sqrt();
    println!(
        "boom down: v {v:.4} m/s, q_in/a {:.4}, q_out/A {:.4}",
        q_in / ab,
        q_out / aa
    );
    assert!(v < -0.01);
    assert!((v.abs() / (q_in / ab) - 1.0).abs() < 0.10);
    assert!((v.abs() / (q_out / aa) - 1.0).abs() < 0.10);

    // Tilt out (positive current): supply → cap side, rod side → tank.
    let mut plant = Plant::new(p.clone()).unwrap();
    run(&mut plant, 0.4, Some([0.0, 0.0, 800.0]));
    let (v, pa, pb, ps) = measure(&mut plant, 2, 0.3, [0.0, 0.0, 800.0]);
    let c = &p.cylinders.tilt;
    let (aa, ab) = (area(c.bore_m), area(c.bore_m) - area(c.rod_m));
    let q_in = c_full * x_spool * (ps - pa).sqrt();
    let q_out = c_full * x_spool * (pb - pt).sqrt();
    println!(
        "tilt out: v {v:.4} m/s, q_in/A {:.4}, q_out/a {:.4}",
        q_in / aa,
        q_out / ab
    );
    assert!(v > 0.01);
    assert!((v / (q_in / aa) - 1.0).abs() < 0.10);
    assert!((v / (q_out / ab) - 1.0).abs() < 0.10);
}

#[test]
fn loaded_boom_hydraulic_natural_frequency_is_1_to_4_hz() {
    let p = in_air();
    let mut plant = Plant::new(p.clone()).unwrap();
    run(&mut plant, 0.2, None);
    // Impulse: a 40 ms full-flow pulse on the boom valve, then closed valves.
    run(&mut plant, 0.04, Some([1200.0, 0.0, 0.0]));
    run(&mut plant, 0.3, Some([0.0, 0.0, 0.0]));
    let dt = 0.002;
    let mut samples = Vec::new();
    for _ in 0..1500 {
        plant.command_valves(&ValveCommand::valid([0.0; 3]));
        plant.step(dt).unwrap();
        samples.push(plant.truth().p_cap_pa.boom);
    }
    // Remove the slow leakage trend with a linear fit, then count zero crossings.
    let n = samples.len() as f64;
    let tm: Vec<f64> = (0..samples.len()).map(|i| i as f64 * dt).collect();
    let (mt, my) = (tm.iter().sum::<f64>() / n, samples.iter().sum::<f64>() / n);
    let slope = tm
        .iter()
        .zip(&samples)
        .map(|(t, y)| (t - mt) * (y - my))
        .sum::<f64>()
        / tm.iter().map(|t| (t - mt).powi(2)).sum::<f64>();
    let resid: Vec<f64> = tm
        .iter()
        .zip(&samples)
        .map(|(t, y)| y - my - slope * (t - mt))
        .collect();
    let amp = resid.iter().fold(0.0_f64, |a, r| a.max(r.abs()));
    assert!(amp > 1e4, "the pulse must excite an oscillation ({amp} Pa)");
    let mut crossings = Vec::new();
    for i in 1..resid.len() {
        if resid[i - 1] < 0.0 && resid[i] >= 0.0 {
            crossings.push(tm[i]);
        }
    }
    assert!(crossings.len() >= 3, "{} crossings", crossings.len());
    let f = (crossings.len() - 1) as f64 / (crossings[crossings.len() - 1] - crossings[0]);

    // Independent single-mode estimate with arm and piler locked: joint stiffness
    // β·(A²/V_A + a²/V_B)·(dz/dφ1)² over the chain's inertia about the boom foot M₁₁.
    let t = plant.truth();
    let c = &p.cylinders.boom;
    let nc = f64::from(c.count);
    let (aa, ab) = (nc * area(c.bore_m), nc * (area(c.bore_m) - area(c.rod_m)));
    let x = t.cylinder_m.boom;
    let va = nc * c.dead_volume_m3 + aa * x;
    let vb = nc * c.dead_volume_m3 + ab * (c.stroke_m - x);
    let arm = CylinderPins::from_params(c)
        .kinematics(t.phi_rad.boom)
        .moment_arm_m;
    let k_phi = p.hydraulics.bulk_modulus_pa * (aa * aa / va + ab * ab / vb) * arm * arm;
    let posture = Posture::new(&p.geometry, Vector3::from(t.phi_rad.into_array()));
    let j11 = MassModel::new(&p).mass_matrix(&posture)[(0, 0)];
    let f_est = (k_phi / j11).sqrt() / std::f64::consts::TAU;
    println!(
        "loaded boom natural frequency: {f:.2} Hz from the response, {f_est:.2} Hz single-mode estimate"
    );
    assert!((1.0..=4.0).contains(&f), "natural frequency {f} Hz");
    // The coupled machine (arm and tilt also compliant) rings a little lower than the estimate.
    assert!(
        f <= f_est * 1.05 && f >= f_est * 0.7,
        "{f} Hz vs estimate {f_est} Hz"
    );
}

/// Energy of a run that is passive after a short valve pulse: no leakage from the supply,
/// zero tank pressure (so no reservoir does work) and every valve closed.
fn passive_energy_trace(mut p: PlantParams) -> Vec<f64> {
    p.valves.leakage_m3_per_s_pa = 0.0;
    p.hydraulics.tank_pa = 0.0;
    p.valves.spool_time_constant_s = 0.002;
    let mut plant = Plant::new(p).unwrap();
    run(&mut plant, 0.08, Some([1200.0, -1200.0, 1200.0]));
    run(&mut plant, 0.1, Some([0.0; 3]));
    let mut e = Vec::new();
    for _ in 0..300 {
        plant.command_valves(&ValveCommand::valid([0.0; 3]));
        plant.step(DT).unwrap();
        e.push(plant.energy().total_j());
    }
    e
}

fn assert_no_energy_growth(e: &[f64]) {
    let e0 = e[0];
    let max_rise = e.windows(2).map(|w| w[1] - w[0]).fold(f64::MIN, f64::max);
    let peak = e.iter().fold(f64::MIN, |a, b| a.max(*b));
    println!(
        "energy {e0:.3} J -> {:.3} J, largest rise per step {max_rise:.3e} J",
        e[e.len() - 1]
    );
    assert!(e[e.len() - 1] < e0, "energy must decay");
    assert!(
        peak <= e0 + 1e-6 * e0.abs(),
        "energy grew to {peak} from {e0}"
    );
    assert!(max_rise < 0.05, "energy rose by {max_rise} J in one step");
}

#[test]
fn energy_does_not_grow_in_a_passive_run_in_air() {
    assert_no_energy_growth(&passive_energy_trace(in_air()));
}

#[test]
fn energy_does_not_grow_in_a_passive_run_in_soil() {
    let mut p = PlantParams::default();
    p.initial.vibrator_on = false;
    assert_no_energy_growth(&passive_energy_trace(p));
}

#[test]
fn main_relief_bounds_the_supply_and_chamber_pressure() {
    let mut p = in_air();
    // Compensator above the relief: only the main relief limits the supply.
    p.hydraulics.pump_compensator_pa = 40.0e6;
    let limit = p.hydraulics.main_relief_pa + p.hydraulics.relief_override_pa;
    let mut plant = Plant::new(p.clone()).unwrap();
    let mut peak: f64 = 0.0;
    // Boom fully up into its end stop and hold the lever.
    for _ in 0..300 {
        plant.command_valves(&ValveCommand::valid([1200.0, 0.0, 0.0]));
        plant.step(DT).unwrap();
        let t = plant.truth();
        peak = peak.max(t.p_supply_pa).max(t.p_cap_pa.boom);
    }
    let t = plant.truth();
    let top = p.bodies.joint_max_deg[0].to_radians();
    assert!(t.phi_rad.boom > top - 0.01, "boom at its end stop");
    assert!(
        t.p_cap_pa.boom > p.hydraulics.main_relief_pa - 1.0e6,
        "pressure reached the relief"
    );
    assert!(peak <= limit, "peak {peak} above {limit}");
}

#[test]
fn port_relief_bounds_a_chamber_fed_above_its_setting() {
    let mut p = PlantParams::default();
    p.hydraulics.port_relief_pa = 20.0e6;
    p.initial.vibrator_on = false;
    let limit = p.hydraulics.port_relief_pa + p.hydraulics.relief_override_pa;
    let mut plant = Plant::new(p.clone()).unwrap();
    let mut peak: f64 = 0.0;
    // Boom down with full flow into the ground: the rod side would reach the 32 MPa supply.
    for _ in 0..300 {
        plant.command_valves(&ValveCommand::valid([-1200.0, 0.0, 0.0]));
        plant.step(DT).unwrap();
        let t = plant.truth();
        peak = peak.max(t.p_rod_pa.boom).max(t.p_cap_pa.boom);
    }
    assert!(plant.truth().p_supply_pa > 25.0e6);
    assert!(peak > 19.0e6, "the chamber reached the relief ({peak})");
    assert!(peak <= limit, "peak {peak} above {limit}");
}
