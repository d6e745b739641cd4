//! One full control cycle of each law: the angular-space Feed step (line target, reach
//! checks, look-ahead, feed-forward, three PIDs, current map) and the actuator-space SemiAuto
//! step (three eq 10 inversions, eq 7 follower, eq 9, follower feed-forward, two PIDs).
//! Each iteration starts from the same engaged controller (cloned outside the timing), primed
//! through Align into Feed; before timing, the bench asserts that it feeds with feed-forward.

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use sheetpiler::core::config::ControllerConfig;
use sheetpiler::core::controller::{ControlInput, Controller, Measurement, Mode};
use sheetpiler::core::geometry::Linkage;
use sheetpiler::core::reach::Joint;
use std::hint::black_box;

/// Sensor values of the posture with P at (5.5, 2.5) m and a vertical pile (stroke A).
fn measurement(c: &Controller) -> Option<Measurement> {
    let k = Linkage::new(5.70, 2.90).ok()?;
    let a = k.inverse_m(nalgebra::Vector2::new(5.5, 2.5)).ok()?;
    let (p1, p2) = a.to_relative();
    let p3 = -p1 - p2;
    Some(Measurement {
        boom_angle_rad: p1,
        arm_angle_rad: p1 + p2,
        piler_angle_rad: 0.0,
        cylinder_length_m: [
            c.joint(Joint::Boom).length_m(p1).ok()?,
            c.joint(Joint::Arm).length_m(p2).ok()?,
            c.joint(Joint::Tilt).length_m(p3).ok()?,
        ]
        .into(),
        load_pressure_pa: [f64::NAN; 3].into(),
    })
}

fn bench(cr: &mut Criterion) {
    let Ok(mut engaged) = Controller::new(ControllerConfig::default()) else {
        return;
    };
    let Some(m) = measurement(&engaged) else {
        return;
    };
    let base = ControlInput {
        mode: Mode::Feed,
        theta_d_rad: 0.0,
        d_dot_m_per_s: 0.05,
        boom_lever: -0.4,
        dt_s: 0.01,
        measurement: m,
        pile_depth_m: Some(1.0),
    };
    let mut semi = engaged.clone();
    // Engage in Align until θ counts as aligned (the settling time), then into Feed: the
    // timed cycle is a feeding one, with the feed-forward running.
    let align = ControlInput {
        mode: Mode::Align,
        ..base
    };
    let mut aligned = false;
    for _ in 0..200 {
        aligned = engaged.step(&align).aligned;
        if aligned {
            break;
        }
    }
    assert!(aligned, "the bench posture never counted as aligned");
    for _ in 0..10 {
        engaged.step(&base);
        semi.step(&ControlInput {
            mode: Mode::SemiAuto,
            ..base
        });
    }
    // Checked outside the timing: the timed controller is feeding, with feed-forward.
    let probe = engaged.clone().step(&base);
    assert!(
        probe.mode == Mode::Feed && probe.d_dot_m_per_s > 0.0,
        "not feeding: {probe:?}"
    );
    assert!(
        probe.feed_forward.iter().any(|u| u.abs() > 1e-6),
        "feed-forward not running: {probe:?}"
    );
    let probe = semi.clone().step(&ControlInput {
        mode: Mode::SemiAuto,
        ..base
    });
    assert!(
        probe.feed_forward.iter().any(|u| u.abs() > 1e-6),
        "follower feed-forward not running: {probe:?}"
    );
    cr.bench_function("step_feed_angular_space", |b| {
        b.iter_batched(
            || engaged.clone(),
            |mut c| black_box(c.step(black_box(&base))),
            BatchSize::SmallInput,
        );
    });
    let semi_input = ControlInput {
        mode: Mode::SemiAuto,
        ..base
    };
    cr.bench_function("step_semi_auto_actuator_space", |b| {
        b.iter_batched(
            || semi.clone(),
            |mut c| black_box(c.step(black_box(&semi_input))),
            BatchSize::SmallInput,
        );
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
