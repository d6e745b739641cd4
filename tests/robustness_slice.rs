//! The fast slice of the robustness matrix: 20 fixed plant variants and operating points that
//! span the generator's ranges (one or two things changed at a time, at the edge of their
//! range), each run through the daemon's real loop and judged on the plant's true state
//! against the README's bounds (20 mm / RMS 5 mm, 0.15° / RMS 0.05°, the whole stroke fed).
//!
//! Not every variant meets the bounds with today's controller (issue 10). The test says
//! honestly which do: every variant in `KNOWN_PASS` must keep passing and the number of
//! passing variants must not fall below it (a regression fails CI); a variant that starts
//! passing is printed, so an improvement shows (then add it to `KNOWN_PASS`). A silent stall
//! (the feed stopped and nothing on the bus said why) fails it.
//! The full matrix is `sheetpilerd matrix` (see docs/robustness.md).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use sheetpiler::daemon::config::DaemonConfig;
use sheetpiler::daemon::matrix::{self, Case, Law};
use sheetpiler::daemon::simulate;
use sheetpiler::plant::params::{SoilLayer, ValveTrim};
use sheetpiler::plant::variants::{
    Boulder, MachineVariant, OperatingPoint, SoilPreset, StrokeStart, Variant,
};

/// Variants that meet every bound today (by name); measured with the controller of this
/// commit (13 of 20). The tilt integral at 3/s while a stroke runs (0.5/s before,
/// `tilt_ki_feeding_per_s`) added four to the four of the boom and tilt integrals and the
/// settled stroke start (docs/robustness.md, "The tilt integral while feeding"); the tilt
/// start current learnt while the feed waits added the dead band +15 % (its tilt had stood
/// 0.14° off in its dead band until the alignment timed out). The feed's soft start (0.02
/// m/s² from 0.3 of the rate, shipped for its +10 of 500 on the matrix) traded "flow gain
/// −20 %, spool 50 ms" (orientation maximum 0.148° → 0.167°) for "initial tilt -2 deg"
/// (0.151° → within): docs/robustness.md, "The feed's soft start". The valves' dither
/// (`dither_fraction` 0.0075, docs/robustness.md, "Dither") took it from 9 to 13: it added
/// the asymmetric valves, the flow gain +20 %, the heavier masses, the stiff soil and A'' at
/// −10°, and lost the dead band +15 % (orientation maximum 0.128° → 0.158°).
const KNOWN_PASS: &[&str] = &[
    "twin",
    "dead band and flow asymmetric per direction",
    "flow gain +20 %, spool 10 ms",
    "sensor noise x2, latency 20 ms",
    "soft soil x0.5",
    "stiff soil x2",
    "A' at theta_d +6 deg",
    "A'' at theta_d -10 deg",
    "initial tilt -2 deg",
    "bulk modulus 1.2 GPa, friction x0.5",
    "masses +10 %, pile x1.5",
    "layered soil",
    "feed 1 m/min, 1 m stroke",
];

fn trim(db: [f64; 2], flow: [f64; 2], tau_s: f64) -> ValveTrim {
    ValveTrim {
        deadband_scale: db,
        flow_scale: flow,
        spool_time_constant_s: Some(tau_s),
    }
}

fn variant(
    machine: MachineVariant,
    point: OperatingPoint,
    soil: SoilPreset,
    boulder: Option<Boulder>,
) -> Variant {
    Variant {
        machine: Some(machine),
        point,
        soil,
        boulder,
        ..Variant::nominal()
    }
}

/// The slice: (name, variant).
fn slice() -> Vec<(&'static str, Variant)> {
    let m = MachineVariant::default;
    let p = OperatingPoint::default;
    let n = SoilPreset::Nominal;
    vec![
        ("twin", variant(m(), p(), n, None)),
        (
            "dead band -15 % all valves",
            variant(
                MachineVariant {
                    valve_trim: [(); 3].map(|()| trim([0.85; 2], [1.0; 2], 0.02)),
                    ..m()
                },
                p(),
                n,
                None,
            ),
        ),
        (
            "dead band +15 % all valves",
            variant(
                MachineVariant {
                    valve_trim: [(); 3].map(|()| trim([1.15; 2], [1.0; 2], 0.02)),
                    ..m()
                },
                p(),
                n,
                None,
            ),
        ),
        (
            "dead band and flow asymmetric per direction",
            variant(
                MachineVariant {
                    valve_trim: [
                        trim([0.85, 1.15], [1.2, 0.8], 0.02),
                        trim([1.15, 0.85], [0.8, 1.2], 0.02),
                        trim([0.9, 1.1], [1.1, 0.9], 0.02),
                    ],
                    ..m()
                },
                p(),
                n,
                None,
            ),
        ),
        (
            "flow gain -20 %, spool 50 ms",
            variant(
                MachineVariant {
                    valve_trim: [(); 3].map(|()| trim([1.0; 2], [0.8; 2], 0.05)),
                    ..m()
                },
                p(),
                n,
                None,
            ),
        ),
        (
            "flow gain +20 %, spool 10 ms",
            variant(
                MachineVariant {
                    valve_trim: [(); 3].map(|()| trim([1.0; 2], [1.2; 2], 0.01)),
                    ..m()
                },
                p(),
                n,
                None,
            ),
        ),
        (
            "bulk modulus 0.5 GPa, friction x2",
            variant(
                MachineVariant {
                    bulk_modulus_pa: 0.5e9,
                    friction_scale: [2.0; 3],
                    ..m()
                },
                p(),
                n,
                None,
            ),
        ),
        (
            "bulk modulus 1.2 GPa, friction x0.5",
            variant(
                MachineVariant {
                    bulk_modulus_pa: 1.2e9,
                    friction_scale: [0.5; 3],
                    ..m()
                },
                p(),
                n,
                None,
            ),
        ),
        (
            "masses +10 %, pile x1.5",
            variant(
                MachineVariant {
                    body_mass_scale: [1.1; 3],
                    pile_mass_scale: 1.5,
                    ..m()
                },
                p(),
                n,
                None,
            ),
        ),
        (
            "sensor noise x2, latency 20 ms",
            variant(
                MachineVariant {
                    noise_scale: [2.0; 3],
                    sensor_delay_s: [0.02; 2],
                    ..m()
                },
                p(),
                n,
                None,
            ),
        ),
        (
            "initial tilt -2 deg",
            variant(
                MachineVariant {
                    initial_tilt_deg: -2.0,
                    ..m()
                },
                p(),
                n,
                None,
            ),
        ),
        ("soft soil x0.5", variant(m(), p(), SoilPreset::Soft, None)),
        ("stiff soil x2", variant(m(), p(), SoilPreset::Stiff, None)),
        (
            "layered soil",
            variant(m(), p(), SoilPreset::Variant, None).with_layers(vec![SoilLayer {
                from_depth_m: 0.8,
                to_depth_m: 1.6,
                factor: 2.0,
            }]),
        ),
        (
            "boulder x7.5 at 1.2 m",
            variant(
                m(),
                p(),
                n,
                Some(Boulder {
                    depth_m: 1.2,
                    factor: 7.5,
                }),
            ),
        ),
        (
            "feed 6 m/min",
            variant(
                m(),
                OperatingPoint {
                    feed_rate_m_per_min: 6.0,
                    ..p()
                },
                n,
                None,
            ),
        ),
        (
            "feed 1 m/min, 1 m stroke",
            variant(
                m(),
                OperatingPoint {
                    feed_rate_m_per_min: 1.0,
                    stroke_m: 1.0,
                    ..p()
                },
                n,
                None,
            ),
        ),
        (
            "A' at theta_d +6 deg",
            variant(
                MachineVariant {
                    initial_tilt_deg: 1.0,
                    ..m()
                },
                OperatingPoint {
                    theta_d_deg: 6.0,
                    start: StrokeStart::A1,
                    ..p()
                },
                n,
                None,
            ),
        ),
        (
            "A'' at theta_d -10 deg",
            variant(
                MachineVariant {
                    initial_tilt_deg: 1.0,
                    ..m()
                },
                OperatingPoint {
                    theta_d_deg: -10.0,
                    start: StrokeStart::A2,
                    ..p()
                },
                n,
                None,
            ),
        ),
        (
            "B, toe 0.5 m above the ground, 4 m",
            variant(
                m(),
                OperatingPoint {
                    start: StrokeStart::B,
                    stroke_m: 4.0,
                    toe_embed_m: -0.5,
                    feed_rate_m_per_min: 6.0,
                    ..p()
                },
                n,
                None,
            ),
        ),
    ]
}

trait WithLayers {
    fn with_layers(self, layers: Vec<SoilLayer>) -> Self;
}

impl WithLayers for Variant {
    fn with_layers(mut self, layers: Vec<SoilLayer>) -> Self {
        self.ground.layers = layers;
        self
    }
}

#[test]
fn the_robustness_slice_holds_what_it_held() {
    let base = DaemonConfig::embedded_default().unwrap();
    let slice = slice();
    assert!(slice.len() >= 16);
    let cases: Vec<Case> = slice
        .iter()
        .map(|(_, v)| Case {
            variant: v.clone(),
            law: Law::Ours,
            noise_seed: 1,
        })
        .collect();
    let results = matrix::run_cases(&cases, &base, 1, false);
    assert_eq!(results.len(), slice.len());
    let mut passing = Vec::new();
    let mut silent = 0;
    for ((name, _), r) in slice.iter().zip(&results) {
        let m = r.metrics.as_ref().unwrap_or_else(|e| panic!("{name}: {e}"));
        println!(
            "{:<4} {name:<44} {}",
            if m.pass() { "pass" } else { "miss" },
            m.line()
        );
        println!("     rerun: sheetpilerd simulate {}", r.case.flags());
        if m.pass() {
            passing.push(*name);
        }
        silent += usize::from(m.silent);
    }
    for name in KNOWN_PASS {
        assert!(
            passing.contains(name),
            "regression: `{name}` no longer meets the bounds"
        );
    }
    let new: Vec<_> = passing.iter().filter(|n| !KNOWN_PASS.contains(n)).collect();
    if !new.is_empty() {
        println!("improvement: now passing and not yet in KNOWN_PASS: {new:?}");
    }
    println!(
        "{} of {} variants meet the bounds (floor {}); {silent} silent stalls (none allowed)",
        passing.len(),
        slice.len(),
        KNOWN_PASS.len()
    );
    assert!(passing.len() >= KNOWN_PASS.len());
    // Every withheld feed has its reason in DaemonDiag and ends in `feed_withheld` (there
    // were 4 silent stalls here before that fault): none may come back.
    assert_eq!(silent, 0, "{silent} silent stalls");
}

/// Valve `k`'s true start currents `[extend, retract]`, worked out here from the plant's trim
/// (independently of the plant's own helper the law uses).
fn true_deadbands_ma(p: &sheetpiler::plant::PlantParams, k: usize) -> [f64; 2] {
    p.valve_trim[k]
        .deadband_scale
        .map(|s| p.valves.deadband_ma * s)
}

/// The start currents `[extend, retract]` the daemon's config gives valve `k`.
fn configured_deadbands_ma(c: &DaemonConfig, k: usize) -> [f64; 2] {
    let v = &c.controller.valves;
    [&v.boom, &v.arm, &v.tilt][k].deadbands_ma()
}

#[test]
fn the_true_deadband_law_configures_each_valves_true_start_current() {
    // A machine whose dead bands differ per valve and direction from the configuration's.
    let base = DaemonConfig::embedded_default().unwrap();
    let variant = Variant::generate(7);
    let prepare = |law| {
        matrix::prepare(
            &Case {
                variant: variant.clone(),
                law,
                noise_seed: 1,
            },
            &base,
        )
        .unwrap()
    };
    let ours = prepare(Law::Ours);
    let oracle = prepare(Law::OursTrueDeadband);
    let p = &oracle.params;
    for k in 0..3 {
        let configured = configured_deadbands_ma(&oracle.config, k);
        let truth = true_deadbands_ma(p, k);
        for d in 0..2 {
            assert!(
                (configured[d] - truth[d]).abs() < 1e-9,
                "valve {k} direction {d}: {configured:?} vs {truth:?}"
            );
        }
        assert!(
            truth.iter().any(|t| (t - 400.0).abs() > 1.0),
            "valve {k}: the variant differs from the data sheet"
        );
    }
    // Everything else is ours.
    let mut same = oracle.config.controller.clone();
    same.valves = ours.config.controller.valves.clone();
    assert_eq!(same, ours.config.controller);
    assert_eq!(oracle.params, ours.params);
}

#[test]
fn the_identified_law_configures_start_currents_and_flows_near_the_true_ones() {
    // The valve identification runs on the variant before the stroke; each valve's configured
    // start currents are the two directions it found.
    let base = DaemonConfig::embedded_default().unwrap();
    let variant = Variant::generate(7);
    let prepared = matrix::prepare(
        &Case {
            variant,
            law: Law::OursIdentified,
            noise_seed: 1,
        },
        &base,
    )
    .unwrap();
    let p = &prepared.params;
    for k in 0..3 {
        let configured = configured_deadbands_ma(&prepared.config, k);
        let truth = true_deadbands_ma(p, k);
        for d in 0..2 {
            assert!(
                (configured[d] - truth[d]).abs() <= 10.0,
                "valve {k} direction {d}: configured {configured:?} mA, true {truth:?}"
            );
        }
    }
    // The boom's and arm's rated flows from their chamber pressures' flow gains, within the
    // identification's bounds (boom 3 %, arm 3.5 %, tests/valve_identification.rs, plus the
    // start current's share of the span); the tilt, without transmitters, keeps the data
    // sheet's.
    for (k, bound) in [(0, 0.04), (1, 0.045)] {
        let configured = configured_rated_flows_l_per_min(&prepared.config, k);
        let truth = true_rated_flows_l_per_min(p, k);
        assert!(
            truth.iter().any(|q| (q / 90.0 - 1.0).abs() > bound),
            "valve {k}: the data sheet's 90 L/min would pass this check too"
        );
        for d in 0..2 {
            let rel = configured[d] / truth[d] - 1.0;
            eprintln!(
                "valve {k} direction {d}: rated flow {:+.2} % off the truth",
                100.0 * rel
            );
            assert!(
                rel.abs() <= bound,
                "valve {k} direction {d}: configured {configured:?} L/min, true {truth:?}"
            );
        }
    }
    let tilt = &prepared.config.controller.valves.tilt;
    assert_eq!(
        (tilt.q_nom_l_per_min, tilt.q_nom_retract_l_per_min),
        (base.controller.valves.tilt.q_nom_l_per_min, None)
    );
}

/// Valve `k`'s true rated flows `[extend, retract]`, L/min, worked out here from the plant's
/// nominal flow and trim.
fn true_rated_flows_l_per_min(p: &sheetpiler::plant::PlantParams, k: usize) -> [f64; 2] {
    p.valve_trim[k]
        .flow_scale
        .map(|s| p.valves.nominal_flow_m3_per_s * 60_000.0 * s)
}

/// The rated flows `[extend, retract]` the daemon's config gives valve `k`, L/min.
fn configured_rated_flows_l_per_min(c: &DaemonConfig, k: usize) -> [f64; 2] {
    let v = &c.controller.valves;
    [&v.boom, &v.arm, &v.tilt][k].rated_flows_l_per_min()
}

#[test]
fn the_true_valves_law_configures_each_valves_true_flows_and_start_currents() {
    let base = DaemonConfig::embedded_default().unwrap();
    let prepared = matrix::prepare(
        &Case {
            variant: Variant::generate(7),
            law: Law::OursTrueValves,
            noise_seed: 1,
        },
        &base,
    )
    .unwrap();
    let p = &prepared.params;
    for k in 0..3 {
        let (flows, true_flows) = (
            configured_rated_flows_l_per_min(&prepared.config, k),
            true_rated_flows_l_per_min(p, k),
        );
        let (starts, true_starts) = (
            configured_deadbands_ma(&prepared.config, k),
            true_deadbands_ma(p, k),
        );
        for d in 0..2 {
            assert!(
                (flows[d] - true_flows[d]).abs() < 1e-9,
                "valve {k} direction {d}: {flows:?} vs {true_flows:?}"
            );
            assert!((starts[d] - true_starts[d]).abs() < 1e-9);
        }
        assert!(
            true_flows.iter().any(|q| (q - 90.0).abs() > 1.0),
            "valve {k}: the variant's flows differ from the data sheet"
        );
    }
}

#[test]
fn a_hanging_pile_aligns_and_is_fed_whole_with_the_pressure_feedback_and_swings_without() {
    // The twin with the toe 0.5 and 1.0 m above the ground (its mode on the oil columns has
    // a damping ratio near 0.01, docs/robustness.md): without the pressure feedback the
    // alignment swings and is stopped before any feed; with it the pile aligns, descends
    // through the air into the soil and the whole stroke is fed near the lever's rate.
    let base = DaemonConfig::embedded_default().unwrap();
    assert!(!base.controller.pressure_feedback.is_on());
    let hanging = |toe_m: f64| Variant {
        point: OperatingPoint {
            toe_embed_m: -toe_m,
            ..OperatingPoint::default()
        },
        ..Variant::nominal()
    };
    let cases: Vec<Case> = [0.5, 1.0]
        .into_iter()
        .flat_map(|toe| {
            [Law::Ours, Law::OursPressure].map(|law| Case {
                variant: hanging(toe),
                law,
                noise_seed: 1,
            })
        })
        .collect();
    let results = matrix::run_cases(&cases, &base, 1, false);
    for r in &results {
        let m = r.metrics.as_ref().unwrap();
        println!("{:<14} {}", r.case.law.name(), m.line());
        if r.case.law == Law::Ours {
            assert!(m.fed_m < 0.01, "{}", m.line());
            assert!(m.stall_reason.contains("align_swing"), "{}", m.line());
        } else {
            assert!(m.completed, "{}", m.line());
            assert!(m.rate_ratio > 0.9, "{}", m.line());
            assert!(
                m.lateral_max_m <= simulate::LATERAL_MAX_M
                    && m.lateral_rms_m <= simulate::LATERAL_RMS_M,
                "{}",
                m.line()
            );
            assert!(!m.silent);
        }
    }
}

/// The slice's boulder (×7.5 over 0.3 m from 1.2 m: the toe, 0.3 m in the ground at the
/// start, reaches it 0.9 m into the stroke) stops the pile: the boom pushes at the pump's
/// limit there (the plant's truth). The stroke must end there refused, with the
/// reason on the bus, and stop pushing before the pile is bent off the line: within the
/// lateral bound up to the refusal, and no further off than without the refusal criterion.
#[test]
fn the_slice_boulder_is_refused_at_the_booms_limit_with_its_reason() {
    let base = DaemonConfig::embedded_default().unwrap();
    let (_, boulder) = slice()
        .into_iter()
        .find(|(name, _)| name.starts_with("boulder"))
        .unwrap();
    let case = Case {
        variant: boulder,
        law: Law::Ours,
        noise_seed: 1,
    };
    let mut never = base.clone();
    never.controller.feed.refusal = None;
    let run = |config: &DaemonConfig| {
        matrix::run_cases(std::slice::from_ref(&case), config, 1, false)
            .remove(0)
            .metrics
            .unwrap()
    };
    let (refused, pushed) = (run(&base), run(&never));
    println!("refused: {}", refused.line());
    println!("without the criterion: {}", pushed.line());
    assert!(
        refused.stall_reason.contains("Refusal") && !refused.silent,
        "{}",
        refused.line()
    );
    assert_eq!(refused.boulder_thrust_limited, Some(true));
    assert!((0.85..=1.0).contains(&refused.fed_m), "{}", refused.line());
    assert!(refused.lateral_max_m <= 0.020, "{}", refused.line());
    assert!(
        refused.lateral_max_m <= pushed.lateral_max_m,
        "{} against {}",
        refused.line(),
        pushed.line()
    );
}
