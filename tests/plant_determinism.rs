//! Lock-step determinism (issue 4): the same parameters, seed and command sequence give
//! bit-identical truth, sensor samples and driver status.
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
use sheetpiler::plant::sensors::SensorReading;
use sheetpiler::plant::trace::TraceWriter;

/// One run: a command sequence with faults injected at run time; returns the CSV trace and a
/// flat list of every sensor value bit pattern.
fn run(seed: u64) -> (String, Vec<u64>) {
    let p = PlantParams {
        seed,
        ..PlantParams::default()
    };
    let mut plant = Plant::new(p).unwrap();
    let mut trace = TraceWriter::new(Vec::new()).unwrap();
    let mut bits = Vec::new();
    for k in 0..200 {
        let t = f64::from(k) * 0.01;
        let cmd = [
            -600.0 - 300.0 * (3.0 * t).sin(),
            500.0 * (2.0 * t).cos(),
            700.0 * (5.0 * t).sin(),
        ];
        plant.command_valves(&ValveCommand::valid(cmd));
        if k == 100 {
            plant.apply_fault(&"boulder 5".parse::<FaultCommand>().unwrap());
            plant.apply_fault(&"noise piler-incl 0.2".parse::<FaultCommand>().unwrap());
        }
        let r = plant.step(0.01).unwrap();
        trace.write(&plant.truth()).unwrap();
        for s in r.samples {
            bits.push(u64::from(s.counter));
            match s.reading {
                SensorReading::Inclinometer { pitch_deg, .. } => bits.push(pitch_deg.to_bits()),
                SensorReading::Stroke {
                    position_m,
                    speed_m_per_s,
                } => {
                    bits.push(position_m.to_bits());
                    bits.push(speed_m_per_s.to_bits());
                }
            }
        }
        if let Some(s) = r.driver_status {
            bits.extend(s.measured_ma.map(f64::to_bits));
        }
    }
    (
        String::from_utf8(trace.into_inner().unwrap()).unwrap(),
        bits,
    )
}

#[test]
fn repeated_runs_are_bit_identical() {
    let (a_trace, a_bits) = run(11);
    let (b_trace, b_bits) = run(11);
    assert_eq!(a_trace.lines().count(), 201);
    assert!(a_trace == b_trace, "truth traces differ");
    assert_eq!(a_bits, b_bits);
    // A different seed changes the sensor noise but not the physics.
    let (c_trace, c_bits) = run(12);
    assert!(a_trace == c_trace);
    assert_ne!(a_bits, c_bits);
}
