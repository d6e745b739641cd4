//! Feasibility of the piling task on the default machine (issue 4): feeding 2 m straight
//! down at 3 m/min in medium sand with the vibrator on is physically possible with realistic
//! valve currents. A minimal test-local servo (inverse kinematics to cylinder setpoints,
//! proportional control with speed feed-forward and dead-band compensation, on the true
//! state) stands in for the controller.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use nalgebra::Vector2;
use sheetpiler::plant::Plant;
use sheetpiler::plant::driver::ValveCommand;
use sheetpiler::plant::geometry::{CylinderPins, boom_arm_inverse};
use sheetpiler::plant::params::PlantParams;

const DT: f64 = 0.01;

/// Piston setpoints for boom end `p` and pile normal `theta`.
fn setpoints(par: &PlantParams, pins: &[CylinderPins; 3], p: Vector2<f64>, theta: f64) -> [f64; 3] {
    let (phi1, phi2) = boom_arm_inverse(&par.geometry, p).unwrap();
    let phi = [phi1, phi2, theta - phi1 - phi2];
    let retracted = [
        par.cylinders.boom.retracted_length_m,
        par.cylinders.arm.retracted_length_m,
        par.cylinders.tilt.retracted_length_m,
    ];
    [0, 1, 2].map(|j| pins[j].kinematics(phi[j]).length_m - retracted[j])
}

/// Aligns the pile from `theta0_deg` to vertical, then feeds `stroke` metres at 3 m/min from boom end height
/// `p0_y` and checks depth, verticality, straightness, currents and soil resistance.
fn feed(p0_y: f64, theta0_deg: f64, stroke: f64) {
    let mut par = PlantParams::default();
    par.initial.boom_end_m[1] = p0_y;
    par.initial.theta_deg = theta0_deg;
    assert!(par.initial.vibrator_on);
    let mut plant = Plant::new(par.clone()).unwrap();
    let pins = [
        CylinderPins::from_params(&par.cylinders.boom),
        CylinderPins::from_params(&par.cylinders.arm),
        CylinderPins::from_params(&par.cylinders.tilt),
    ];
    let p0 = Vector2::new(par.initial.boom_end_m[0], par.initial.boom_end_m[1]);
    let theta0 = par.initial.theta_deg.to_radians();
    let depth0 = plant.truth().depth_m;
    // Piston speed at full spool for ≈ 10 MPa drop, to scale the speed command.
    let c = par.valves.nominal_flow_m3_per_s / par.valves.nominal_pressure_drop_pa.sqrt();
    let cap = |d: f64| std::f64::consts::PI / 4.0 * d * d;
    let v_full = [
        c * 10.0e6_f64.sqrt() / (2.0 * cap(par.cylinders.boom.bore_m)),
        c * 10.0e6_f64.sqrt() / cap(par.cylinders.arm.bore_m),
        c * 10.0e6_f64.sqrt() / cap(par.cylinders.tilt.bore_m),
    ];
    let (t_align, t_feed, feed_rate) = (2.0, 3.0, 0.05);
    let n = ((t_feed + stroke / feed_rate + 2.0) / DT).round();
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let n = n as usize;
    let mut last_sp = setpoints(&par, &pins, p0, theta0);
    let mut max_current: f64 = 0.0;
    let mut max_axial: f64 = 0.0;
    let mut tip_x_after_align = None;
    let mut max_tip_dev: f64 = 0.0;
    for k in 0..n {
        #[allow(clippy::cast_precision_loss)]
        let t = k as f64 * DT;
        let theta_d = theta0 * (1.0 - (t / t_align).min(1.0));
        let d = (feed_rate * (t - t_feed)).clamp(0.0, stroke);
        let sp = setpoints(&par, &pins, p0 + Vector2::new(0.0, -d), theta_d);
        let truth = plant.truth();
        let mut cmd = [0.0; 3];
        for j in 0..3 {
            let v = (sp[j] - last_sp[j]) / DT + 3.0 * (sp[j] - truth.cylinder_m.into_array()[j]);
            let u = (v / v_full[j]).clamp(-1.0, 1.0);
            cmd[j] = if u.abs() < 2e-3 {
                0.0
            } else {
                u.signum() * 400.0 + 800.0 * u
            };
            max_current = max_current.max(cmd[j].abs());
        }
        last_sp = sp;
        assert!(plant.command_valves(&ValveCommand::valid(cmd)));
        plant.step(DT).unwrap();
        max_axial = max_axial.max(plant.soil_forces_n().0);
        let tr = plant.truth();
        if t >= t_feed {
            let x0 = *tip_x_after_align.get_or_insert(tr.tip_m[0]);
            max_tip_dev = max_tip_dev.max((tr.tip_m[0] - x0).abs());
        }
    }
    let tr = plant.truth();
    println!(
        "depth {:.3} -> {:.3} m, θ {:.3}°, tip deviation {:.1} mm, max current {max_current:.0} mA, max axial soil force {:.1} kN",
        depth0,
        tr.depth_m,
        tr.theta_rad.to_degrees(),
        max_tip_dev * 1e3,
        max_axial / 1e3
    );
    assert!(
        (tr.depth_m - depth0 - stroke).abs() < 0.05,
        "reached depth {}",
        tr.depth_m
    );
    assert!(tr.theta_rad.to_degrees().abs() < 0.3);
    assert!(max_tip_dev < 0.05);
    assert!(max_current <= par.valves.full_flow_ma);
    // The soil did resist: shaft + toe with the vibrator on, at least 10 kN.
    assert!(max_axial > 10.0e3);
}

/// The full task: from the default posture (toe 0.3 m in) 2 m down to 2.3 m embedment.
/// About 47 s of simulated time: slow in a debug build, so run it with
/// `cargo test --release --test plant_feed -- --ignored`.
#[test]
#[ignore = "47 s simulated; run in release with --ignored"]
fn two_metre_feed_at_3_m_per_min_in_medium_sand_with_vibrator() {
    let ini = PlantParams::default().initial;
    feed(ini.boom_end_m[1], ini.theta_deg, 2.0);
}

/// The hardest part of the task in a debug-friendly time: the last 0.5 m of the 2 m stroke
/// (start with the toe 1.8 m in, end at 2.3 m where the resistance is largest). The pile
/// starts vertical: a pile 1.8 m deep cannot be re-aligned, the soil holds it.
#[test]
fn last_half_metre_of_the_feed_at_3_m_per_min() {
    feed(1.0, 0.0, 0.5);
}
