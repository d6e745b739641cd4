//! Speed of the plant model: one 10 ms control period (50 sub-steps) and a whole 60 s run of
//! the piling task's valve activity. The goal is that 60 s of simulated time take
//! well under 60 s on one core; criterion reports the time of a 60 s run directly.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use criterion::{Criterion, criterion_group, criterion_main};
use sheetpiler::plant::Plant;
use sheetpiler::plant::driver::ValveCommand;
use sheetpiler::plant::params::PlantParams;
use std::hint::black_box;

/// A moving command (boom down and arm/tilt corrections) so soil and valves are active.
fn command(k: u32) -> ValveCommand {
    let t = f64::from(k) * 0.01;
    ValveCommand::valid([
        -450.0,
        430.0 + 20.0 * (0.5 * t).sin(),
        420.0 * (0.3 * t).cos(),
    ])
}

fn bench(c: &mut Criterion) {
    c.bench_function("plant_step_10ms", |b| {
        let mut plant = Plant::new(PlantParams::default()).unwrap();
        let mut k = 0;
        b.iter(|| {
            plant.command_valves(&command(k));
            k += 1;
            black_box(plant.step(0.01).unwrap());
        });
    });
    let mut g = c.benchmark_group("plant_run");
    g.sample_size(10);
    g.bench_function("simulate_60s", |b| {
        b.iter(|| {
            let mut plant = Plant::new(PlantParams::default()).unwrap();
            for k in 0..6000 {
                plant.command_valves(&command(k));
                black_box(plant.step(0.01).unwrap());
            }
            black_box(plant.truth())
        });
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
