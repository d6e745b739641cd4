//! Sensors against the truth and run-time fault injection through the plant (issue 4).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use sheetpiler::plant::Plant;
use sheetpiler::plant::driver::ValveCommand;
use sheetpiler::plant::faults::FaultCommand;
use sheetpiler::plant::params::PlantParams;
use sheetpiler::plant::sensors::{SensorId, SensorReading, SensorSample};

const DT: f64 = 0.01;

fn fault(text: &str) -> FaultCommand {
    text.parse().unwrap()
}

fn pitch(s: &[SensorSample], id: SensorId) -> Option<f64> {
    s.iter().find(|x| x.sensor == id).map(|x| match x.reading {
        SensorReading::Inclinometer { pitch_deg, .. } => pitch_deg,
        SensorReading::Stroke { position_m, .. } => position_m,
    })
}

#[test]
fn sensors_report_the_true_posture_within_their_accuracy() {
    let mut plant = Plant::new(PlantParams::default()).unwrap();
    for _ in 0..50 {
        let r = plant.step(DT).unwrap();
        assert_eq!(r.samples.len(), 6);
        let truth = plant.sensor_truth();
        for s in &r.samples {
            let i = s.sensor.index();
            match s.reading {
                SensorReading::Inclinometer {
                    pitch_deg,
                    figure_of_merit,
                    ..
                } => {
                    assert_eq!(figure_of_merit, 0);
                    // 5 σ of 0.015° noise plus half a 0.01° step.
                    assert!(
                        (pitch_deg - truth.pitch_deg.into_array()[i]).abs() < 0.08,
                        "{:?}",
                        s.sensor
                    );
                }
                SensorReading::Stroke { position_m, .. } => {
                    assert!((position_m - truth.stroke_m.into_array()[i - 3]).abs() < 6e-5);
                }
            }
        }
    }
    // Absolute pitch conventions: boom φ1, arm φ1+φ2, piler θ.
    let t = plant.truth();
    let s = plant.sensor_truth();
    assert!((s.pitch_deg.boom - t.phi_rad.boom.to_degrees()).abs() < 1e-9);
    assert!((s.pitch_deg.arm - (t.phi_rad.boom + t.phi_rad.arm).to_degrees()).abs() < 1e-9);
    assert!((s.pitch_deg.piler - t.theta_rad.to_degrees()).abs() < 1e-9);
}

#[test]
fn run_time_sensor_faults_act_and_clear() {
    let mut plant = Plant::new(PlantParams::default()).unwrap();
    plant.step(DT).unwrap();
    plant.apply_fault(&fault("bias piler-incl 0.5"));
    plant.apply_fault(&fault("drop arm-stroke"));
    plant.apply_fault(&fault("corrupt-checksum boom-incl"));
    let mut mean = 0.0;
    for _ in 0..100 {
        let r = plant.step(DT).unwrap();
        assert!(pitch(&r.samples, SensorId::ArmStroke).is_none());
        assert!(
            !r.samples
                .iter()
                .find(|s| s.sensor == SensorId::BoomIncl)
                .unwrap()
                .checksum_ok
        );
        mean +=
            pitch(&r.samples, SensorId::PilerIncl).unwrap() - plant.sensor_truth().pitch_deg.piler;
    }
    mean /= 100.0;
    assert!((mean - 0.5).abs() < 0.01, "bias seen as {mean}");
    plant.apply_fault(&fault("clear"));
    let r = plant.step(DT).unwrap();
    assert_eq!(r.samples.len(), 6);
    assert!(r.samples.iter().all(|s| s.checksum_ok));
}

#[test]
fn frozen_sensor_keeps_its_value_while_the_machine_moves() {
    let mut plant = Plant::new(PlantParams::default()).unwrap();
    let r = plant.step(DT).unwrap();
    let before = pitch(&r.samples, SensorId::BoomIncl).unwrap();
    plant.apply_fault(&fault("freeze boom-incl counter-running"));
    let mut counters = Vec::new();
    for _ in 0..100 {
        plant.command_valves(&ValveCommand::valid([900.0, 0.0, 0.0]));
        let r = plant.step(DT).unwrap();
        let s = r
            .samples
            .iter()
            .find(|s| s.sensor == SensorId::BoomIncl)
            .unwrap();
        counters.push(s.counter);
        assert_eq!(
            pitch(&r.samples, SensorId::BoomIncl).unwrap().to_bits(),
            before.to_bits()
        );
    }
    // The boom really moved, and the counter kept running.
    assert!(plant.sensor_truth().pitch_deg.boom - before > 0.5);
    assert!(counters.windows(2).all(|w| w[1] == (w[0] + 1) % 16));
}

#[test]
fn boulder_raises_the_soil_resistance_suddenly() {
    let mut p = PlantParams::default();
    p.initial.vibrator_on = false;
    let mut plant = Plant::new(p).unwrap();
    // Press the pile down with the boom until it moves steadily, then hit a boulder.
    let push = ValveCommand::valid([-700.0, 0.0, 0.0]);
    for _ in 0..50 {
        plant.command_valves(&push);
        plant.step(DT).unwrap();
    }
    let before = plant.soil_forces_n().0;
    let depth_before = plant.truth().depth_m;
    plant.apply_fault(&fault("boulder 5"));
    let jump = plant.soil_forces_n().0;
    for _ in 0..50 {
        plant.command_valves(&push);
        plant.step(DT).unwrap();
    }
    let depth_after = plant.truth().depth_m;
    println!(
        "axial resistance {:.1} kN -> {:.1} kN; depth {depth_before:.4} -> {depth_after:.4}",
        before / 1e3,
        jump / 1e3
    );
    assert!(before > 0.0);
    assert!(jump > 3.0 * before, "resistance {before} -> {jump}");
    plant.apply_fault(&fault("clear soil"));
    assert!(plant.soil_forces_n().0 < jump);
}
