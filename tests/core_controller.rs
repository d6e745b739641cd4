//! Black-box tests of the controller: closed loop against a kinematic test plant (valve
//! current → flow → cylinder speed → joint rate), alignment, reachability, the actuator-space
//! law, and NaN/limit safety of every output under arbitrary inputs.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic,
    clippy::float_cmp,
    clippy::needless_range_loop
)]

use nalgebra::Vector2;
use proptest::prelude::*;
use sheetpiler::core::config::{ControllerConfig, GainPoint};
use sheetpiler::core::controller::{
    ControlInput, ControlOutput, Controller, Measurement, Mode, Setpoints,
};
use sheetpiler::core::geometry::{AbsAngles, LineFrame, Linkage};
use sheetpiler::core::joint::JointTransform;
use sheetpiler::core::per_joint::PerJoint;
use sheetpiler::core::reach::{Command, Joint, Reachability, Sensor};

const DT: f64 = 0.01;

/// A kinematic plant: each valve meters flow proportional to its spool (zero inside the
/// coil's dead band), the cylinder moves at flow/area, the joint at ż/(∂z/∂φ). Built from
/// the configuration's raw numbers, not from the controller's internals.
struct Plant {
    phi: [f64; 3],
    joints: [JointTransform; 3],
    cap_m2: [f64; 3],
    ann_m2: [f64; 3],
    q_nom_m3_per_s: [f64; 3],
    deadband_ma: [f64; 3],
    full_ma: [f64; 3],
    polarity: [f64; 3],
}

impl Plant {
    fn new(cfg: &ControllerConfig, phi: [f64; 3]) -> Self {
        let c = Controller::new(cfg.clone()).unwrap();
        let jc = [&cfg.joints.boom, &cfg.joints.arm, &cfg.joints.tilt];
        let vc = [&cfg.valves.boom, &cfg.valves.arm, &cfg.valves.tilt];
        let area = |d_mm: f64| std::f64::consts::PI / 4.0 * (d_mm * 1e-3).powi(2);
        Self {
            phi,
            joints: [
                *c.joint(Joint::Boom),
                *c.joint(Joint::Arm),
                *c.joint(Joint::Tilt),
            ],
            cap_m2: jc.map(|j| f64::from(j.cylinder.count) * area(j.cylinder.bore_mm)),
            ann_m2: jc.map(|j| {
                f64::from(j.cylinder.count) * (area(j.cylinder.bore_mm) - area(j.cylinder.rod_mm))
            }),
            q_nom_m3_per_s: vc.map(|v| v.q_nom_l_per_min / 60_000.0),
            deadband_ma: vc.map(|v| v.deadband_ma),
            full_ma: vc.map(|v| v.full_flow_ma),
            polarity: vc.map(|v| f64::from(v.polarity)),
        }
    }

    fn step(&mut self, valve_ma: [f64; 3], dt: f64) {
        for k in 0..3 {
            let i = valve_ma[k];
            let spool = if i.abs() > self.deadband_ma[k] {
                i.signum()
                    * ((i.abs() - self.deadband_ma[k]) / (self.full_ma[k] - self.deadband_ma[k]))
                        .min(1.0)
            } else {
                0.0
            };
            // Positive current extends the cylinder when polarity matches −σ (default).
            let extend = spool * self.polarity[k] * self.joints[k].extend_sign();
            let q = extend.abs() * self.q_nom_m3_per_s[k];
            let z_dot = if extend >= 0.0 {
                q / self.cap_m2[k]
            } else {
                -q / self.ann_m2[k]
            };
            let dz = self.joints[k].dz_dphi_m_per_rad(self.phi[k]);
            self.phi[k] += z_dot / dz * dt;
        }
    }

    fn measurement(&self) -> Measurement {
        let [p1, p2, p3] = self.phi;
        Measurement {
            boom_angle_rad: p1,
            arm_angle_rad: p1 + p2,
            piler_angle_rad: p1 + p2 + p3,
            cylinder_length_m: [0, 1, 2]
                .map(|k| self.joints[k].length_m(self.phi[k]).unwrap())
                .into(),
            load_pressure_pa: PerJoint::splat(f64::NAN),
        }
    }

    fn p_m(&self) -> Vector2<f64> {
        Linkage::new(5.70, 2.90)
            .unwrap()
            .boom_end_m(self.phi[0], self.phi[1])
    }
}

/// Relative angles that put P at `p` with the piler at θd.
fn posture(p: [f64; 2], theta_d: f64) -> [f64; 3] {
    let k = Linkage::new(5.70, 2.90).unwrap();
    let a = k.inverse_m(Vector2::new(p[0], p[1])).unwrap();
    let (p1, p2) = a.to_relative();
    [p1, p2, theta_d - p1 - p2]
}

fn input(mode: Mode, theta_d: f64, d_dot: f64, m: Measurement) -> ControlInput {
    ControlInput {
        mode,
        theta_d_rad: theta_d,
        d_dot_m_per_s: d_dot,
        boom_lever: 0.0,
        dt_s: DT,
        measurement: m,
        pile_depth_m: None,
    }
}

struct Run {
    outs: Vec<ControlOutput>,
    /// |P − P_d| of the plant against the target each cycle, m.
    track_m: Vec<f64>,
    plant: Plant,
    ctrl: Controller,
}

/// Runs `align_steps` of Align then `feed_steps` of Feed from `start` at θd.
fn run_feed(
    cfg: &ControllerConfig,
    start: [f64; 2],
    theta_d: f64,
    tilt_offset_rad: f64,
    d_dot: f64,
    feed_steps: usize,
) -> Run {
    let mut c = Controller::new(cfg.clone()).unwrap();
    let mut phi = posture(start, theta_d);
    phi[2] += tilt_offset_rad;
    let mut plant = Plant::new(cfg, phi);
    let line = LineFrame::new(theta_d);
    let mut outs = Vec::new();
    let mut track_m = Vec::new();
    for _ in 0..feed_steps {
        let out = c.step(&input(Mode::Feed, theta_d, d_dot, plant.measurement()));
        plant.step(out.valve_ma.into(), DT);
        let target = line.point_m(out.s_i_m, out.d_m);
        track_m.push((plant.p_m() - target).norm());
        outs.push(out);
    }
    Run {
        outs,
        track_m,
        plant,
        ctrl: c,
    }
}

#[test]
fn a_feed_forward_scale_of_zero_is_the_pid_only_law_and_one_the_full_law() {
    let mut cfg = ControllerConfig::default();
    cfg.alignment.settle_s = 0.0;
    let full = run_feed(&cfg, [5.5, 2.5], 0.0, 0.0, 0.05, 300);
    let mut zero = cfg.clone();
    zero.feed_forward.scale = [0.0; 3];
    let zero = run_feed(&zero, [5.5, 2.5], 0.0, 0.0, 0.05, 300);
    let mut off = cfg.clone();
    off.feed_forward.enabled = false;
    let off = run_feed(&off, [5.5, 2.5], 0.0, 0.0, 0.05, 300);
    let mut half = cfg.clone();
    half.feed_forward.scale = [0.5, 0.5, 1.0];
    let half = run_feed(&half, [5.5, 2.5], 0.0, 0.0, 0.05, 300);
    let currents = |r: &Run| r.outs.iter().map(|o| o.valve_ma).collect::<Vec<_>>();
    assert_eq!(currents(&zero), currents(&off));
    assert_ne!(currents(&half), currents(&full));
    assert_ne!(currents(&half), currents(&off));
}

#[test]
fn feed_tracks_stroke_a_and_feed_forward_helps() {
    // Aligned from the first cycle (no settling time), so the feed runs the whole 25 s.
    let mut cfg = ControllerConfig::default();
    cfg.alignment.settle_s = 0.0;
    let on = run_feed(&cfg, [5.5, 2.5], 0.0, 0.0, 0.05, 2500);
    let mut off_cfg = cfg.clone();
    off_cfg.feed_forward.enabled = false;
    let off = run_feed(&off_cfg, [5.5, 2.5], 0.0, 0.0, 0.05, 2500);

    let last = on.outs.last().unwrap();
    // 25 s at 5 cm/s, clipped by the 1.5 m stroke.
    assert!(
        (last.d_m - last.d_i_m - 1.25).abs() < 1e-9,
        "{}",
        last.d_m - last.d_i_m
    );
    assert!(
        on.outs.iter().all(|o| o.reach.is_ok()),
        "{:?}",
        on.outs.last().unwrap().reach
    );
    let max_lateral = on
        .outs
        .iter()
        .map(|o| o.lateral_m.abs())
        .fold(0.0, f64::max);
    assert!(max_lateral < 0.005, "lateral {max_lateral}");
    assert!(
        on.outs
            .iter()
            .all(|o| o.errors.piler.abs() < 0.2f64.to_radians())
    );
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    let (r_on, r_off) = (rms(&on.track_m), rms(&off.track_m));
    assert!(r_on < 0.5 * r_off, "with ff {r_on} m, without {r_off} m");
    assert!(
        off.outs
            .iter()
            .all(|o| o.feed_forward == PerJoint::splat(0.0))
    );
    // The machine really moved down the line.
    let p = on.plant.p_m();
    assert!(
        (p.x - 5.5).abs() < 0.005 && (p.y - (2.5 - 1.25)).abs() < 0.02,
        "{p:?}"
    );
}

#[test]
fn feed_passes_the_branch_point_on_stroke_b() {
    let cfg = ControllerConfig::default();
    let run = run_feed(&cfg, [6.5, 5.0], 0.0, 0.0, 0.05, 2000);
    let saw_branch = run
        .outs
        .iter()
        .any(|o| matches!(o.reach, Reachability::BranchPointAhead { .. }));
    assert!(saw_branch);
    let last = run.outs.last().unwrap();
    assert!(last.d_m - last.d_i_m > 0.9, "{}", last.d_m - last.d_i_m);
    let max_lateral = run
        .outs
        .iter()
        .map(|o| o.lateral_m.abs())
        .fold(0.0, f64::max);
    assert!(max_lateral < 0.01, "lateral {max_lateral}");
}

#[test]
fn feed_waits_for_alignment_while_p_holds_still() {
    let cfg = ControllerConfig::default();
    let start = [5.8, 2.0];
    let theta_d = 6f64.to_radians();
    let run = run_feed(&cfg, start, theta_d, 3f64.to_radians(), 0.05, 1500);
    let first_aligned = run.outs.iter().position(|o| o.aligned).unwrap();
    assert!(first_aligned > 10, "aligned too early: {first_aligned}");
    for o in &run.outs[..first_aligned] {
        assert_eq!(o.d_m, o.d_i_m);
        assert_eq!(o.d_dot_m_per_s, 0.0);
    }
    let last = run.outs.last().unwrap();
    assert!(last.d_m > last.d_i_m + 0.1);
    assert!(last.errors.piler.abs() < 0.5f64.to_radians());
}

#[test]
fn align_holds_p_and_brings_theta_to_theta_d() {
    let cfg = ControllerConfig::default();
    let theta_d = -10f64.to_radians();
    let mut phi = posture([5.2, 2.8], theta_d);
    phi[2] -= 4f64.to_radians();
    let mut plant = Plant::new(&cfg, phi);
    let p0 = plant.p_m();
    let mut c = Controller::new(cfg).unwrap();
    let mut worst_drift: f64 = 0.0;
    let mut out = ControlOutput::default();
    for _ in 0..1500 {
        out = c.step(&input(Mode::Align, theta_d, 0.0, plant.measurement()));
        plant.step(out.valve_ma.into(), DT);
        worst_drift = worst_drift.max((plant.p_m() - p0).norm());
    }
    assert!(out.aligned);
    assert!(out.errors.piler.abs() < 0.2f64.to_radians());
    assert!(worst_drift < 0.002, "P drifted {worst_drift} m");
}

#[test]
fn engagement_captures_the_posture_bumplessly() {
    let cfg = ControllerConfig::default();
    let phi = posture([5.5, 2.5], 0.0);
    let plant = Plant::new(&cfg, phi);
    let mut c = Controller::new(cfg).unwrap();
    let out = c.step(&input(Mode::Feed, 0.0, 0.0, plant.measurement()));
    let line = LineFrame::new(0.0);
    assert!((out.s_i_m - line.s_m(plant.p_m())).abs() < 1e-12);
    assert!((out.d_i_m - line.d_m(plant.p_m())).abs() < 1e-12);
    assert!(
        out.valve_ma.iter().all(|i| i.abs() < 1e-3),
        "{:?}",
        out.valve_ma
    );
    assert!(c.is_engaged());
    // Hold: zero current, disengaged, but the pile line is kept (a requested change: Hold
    // used to drop it); Standby drops it.
    let out = c.step(&input(Mode::Hold, 0.0, 0.0, plant.measurement()));
    assert_eq!(out.valve_ma, PerJoint::splat(0.0));
    assert!(!c.is_engaged());
    let kept = c.held_line().expect("Hold keeps the line");
    assert!((kept.s_i_m - line.s_m(plant.p_m())).abs() < 1e-12);
    assert!((kept.d_i_m - line.d_m(plant.p_m())).abs() < 1e-12);
    let out = c.step(&input(Mode::Standby, 0.0, 0.0, plant.measurement()));
    assert_eq!(out.valve_ma, PerJoint::splat(0.0));
    assert!(c.held_line().is_none());
}

#[test]
fn a_stroke_held_half_way_resumes_on_the_same_line_after_a_re_alignment() {
    let mut cfg = ControllerConfig::default();
    cfg.alignment.settle_s = 0.0;
    let theta_d = 6f64.to_radians();
    let mut run = run_feed(&cfg, [5.8, 2.0], theta_d, 0.0, 0.05, 1000);
    let last = *run.outs.last().unwrap();
    assert!(last.d_m - last.d_i_m > 0.4, "{}", last.d_m - last.d_i_m);
    let (c, plant) = (&mut run.ctrl, &mut run.plant);
    c.step(&input(Mode::Hold, theta_d, 0.0, plant.measurement()));
    let kept = c.held_line().unwrap();
    assert_eq!(
        (kept.s_i_m, kept.d_i_m, kept.d_m),
        (last.s_i_m, last.d_i_m, last.d_m)
    );
    // Drift while held at zero current: the arm sags 0.3°, the piler 0.5°.
    plant.phi[1] -= 0.3f64.to_radians();
    plant.phi[2] += 0.5f64.to_radians();
    let line = LineFrame::new(theta_d);
    let drifted = (line.s_m(plant.p_m()) - last.s_i_m).abs();
    assert!(drifted > 0.005, "{drifted}");
    // Re-alignment: P back onto the kept point, θ to θd, on the same line.
    let mut out = ControlOutput::default();
    for _ in 0..400 {
        out = c.step(&input(Mode::Align, theta_d, 0.0, plant.measurement()));
        assert!(out.engagement_refused.is_none());
        assert_eq!(
            (out.s_i_m, out.d_i_m, out.d_m),
            (last.s_i_m, last.d_i_m, last.d_m)
        );
        plant.step(out.valve_ma.into(), DT);
    }
    assert!(out.aligned);
    let target = line.point_m(last.s_i_m, last.d_m);
    assert!(
        (plant.p_m() - target).norm() < 0.003,
        "{}",
        (plant.p_m() - target).norm()
    );
    // Feed goes on from d along the same line, the stroke still counted from d_i.
    let mut worst: f64 = 0.0;
    for _ in 0..1000 {
        out = c.step(&input(Mode::Feed, theta_d, 0.05, plant.measurement()));
        assert_eq!((out.s_i_m, out.d_i_m), (last.s_i_m, last.d_i_m));
        plant.step(out.valve_ma.into(), DT);
        worst = worst.max((line.s_m(plant.p_m()) - last.s_i_m).abs());
    }
    assert!(out.d_m > last.d_m + 0.4, "{} → {}", last.d_m, out.d_m);
    assert!(worst < 0.005, "lateral {worst}");
    // A different θd is a new line.
    c.step(&input(Mode::Hold, theta_d, 0.0, plant.measurement()));
    let out = c.step(&input(Mode::Align, 0.0, 0.0, plant.measurement()));
    assert!(out.d_i_m != last.d_i_m);
    // A drift beyond the bound refuses the resume.
    c.step(&input(Mode::Hold, 0.0, 0.0, plant.measurement()));
    plant.phi[0] += 3f64.to_radians();
    let out = c.step(&input(Mode::Align, 0.0, 0.0, plant.measurement()));
    assert_eq!(out.engagement_refused.map(|r| r.joint), Some(Joint::Boom));
    assert_eq!(out.valve_ma, PerJoint::splat(0.0));
}

#[test]
fn feed_stops_at_the_edge_of_reach() {
    let mut cfg = ControllerConfig::default();
    cfg.feed.max_stroke_m = 20.0;
    cfg.feed.d_dot_max_m_per_s = 0.2;
    let run = run_feed(&cfg, [5.5, 2.5], 0.0, 0.0, 0.2, 6000);
    let last = run.outs.last().unwrap();
    assert!(last.reach.blocks_feed(), "{:?}", last.reach);
    assert!(last.d_m - last.d_i_m < 11.0, "{}", last.d_m - last.d_i_m);
    assert_eq!(last.d_dot_m_per_s, 0.0);
    // The last accepted target is still a valid solution inside every limit.
    let k = Linkage::new(5.70, 2.90).unwrap();
    let line = LineFrame::new(0.0);
    assert!(k.line_target(&line, last.s_i_m, last.d_m).is_ok());
    // Reversing out of the blocked region is allowed; forward stays blocked.
    let (mut c, mut plant) = (run.ctrl, run.plant);
    let fwd = c.step(&input(Mode::Feed, 0.0, 0.2, plant.measurement()));
    assert!(fwd.reach.blocks_feed());
    assert_eq!(fwd.d_m, last.d_m);
    plant.step(fwd.valve_ma.into(), DT);
    let back = c.step(&input(Mode::Feed, 0.0, -0.05, plant.measurement()));
    assert!((back.d_dot_m_per_s + 0.05).abs() < 1e-9);
    assert!(back.d_m < last.d_m);
}

/// Runs SemiAuto with a constant boom lever from stroke A; returns the worst lateral
/// deviation (m), the distance P moved along the line (m), the last output and the plant.
fn run_semi_auto(
    cfg: &ControllerConfig,
    lever: f64,
    steps: usize,
) -> (f64, f64, ControlOutput, Plant) {
    let theta_d = 0.0;
    let mut plant = Plant::new(cfg, posture([5.5, 2.5], theta_d));
    let mut c = Controller::new(cfg.clone()).unwrap();
    let line = LineFrame::new(theta_d);
    let s0 = line.s_m(plant.p_m());
    let d0 = line.d_m(plant.p_m());
    let mut worst: f64 = 0.0;
    let mut out = ControlOutput::default();
    for _ in 0..steps {
        let mut inp = input(Mode::SemiAuto, theta_d, 0.0, plant.measurement());
        inp.boom_lever = lever;
        out = c.step(&inp);
        plant.step(out.valve_ma.into(), DT);
        worst = worst.max((line.s_m(plant.p_m()) - s0).abs());
    }
    let moved = line.d_m(plant.p_m()) - d0;
    (worst, moved, out, plant)
}

#[test]
fn semi_auto_followers_keep_p_on_the_line() {
    let cfg = ControllerConfig::default();
    let (worst, moved, out, plant) = run_semi_auto(&cfg, -0.4, 1500);
    assert!(out.valve_ma.boom < 0.0);
    assert!(moved > 0.2, "P moved {moved}");
    // EN 12063 allows 75 mm of position error; the followers hold a fraction of that.
    assert!(worst < 0.01, "lateral {worst}");
    assert!(
        out.errors.arm.abs() < 0.005 && out.errors.piler.abs() < 0.005,
        "{:?}",
        out.errors
    );
    let theta = plant.phi.iter().sum::<f64>();
    assert!(theta.abs() < 0.5f64.to_radians());
    // The paper's PID-only followers lag visibly more.
    let mut off = cfg.clone();
    off.feed_forward.enabled = false;
    let (worst_off, _, out_off, _) = run_semi_auto(&off, -0.4, 1500);
    assert!(
        worst < 0.5 * worst_off,
        "with ff {worst}, without {worst_off}"
    );
    assert_eq!(out_off.feed_forward, PerJoint::splat(0.0));
}

#[test]
fn invalid_inputs_give_zero_current_and_a_typed_finding() {
    let cfg = ControllerConfig::default();
    let plant = Plant::new(&cfg, posture([5.5, 2.5], 0.0));
    let mut c = Controller::new(cfg).unwrap();
    let good = plant.measurement();

    let mut inp = input(Mode::Feed, 0.0, 0.05, good);
    inp.dt_s = 0.0;
    let out = c.step(&inp);
    assert_eq!(out.valve_ma, PerJoint::splat(0.0));
    assert_eq!(
        out.reach,
        Reachability::InvalidCommand { which: Command::Dt }
    );

    let out = c.step(&input(Mode::Feed, 1.0, 0.05, good));
    assert_eq!(
        out.reach,
        Reachability::InvalidCommand {
            which: Command::ThetaD
        }
    );
    assert_eq!(out.valve_ma, PerJoint::splat(0.0));

    let mut m = good;
    m.piler_angle_rad = f64::NAN;
    let out = c.step(&input(Mode::Feed, 0.0, 0.05, m));
    assert_eq!(
        out.reach,
        Reachability::InvalidMeasurement {
            which: Sensor::PilerAngle
        }
    );
    assert_eq!(out.valve_ma, PerJoint::splat(0.0));

    let mut m = good;
    m.cylinder_length_m.arm = 9.0;
    let out = c.step(&input(Mode::SemiAuto, 0.0, 0.0, m));
    assert_eq!(
        out.reach,
        Reachability::InvalidMeasurement {
            which: Sensor::CylinderLength(Joint::Arm)
        }
    );

    let out = c.step(&input(Mode::Feed, 0.0, f64::NAN, good));
    assert_eq!(
        out.reach,
        Reachability::InvalidCommand {
            which: Command::FeedRate
        }
    );
    assert_eq!(out.d_dot_m_per_s, 0.0);
}

#[test]
fn depth_schedule_raises_the_gains() {
    let mut cfg = ControllerConfig::default();
    cfg.pid.depth_schedule = vec![
        GainPoint {
            depth_m: 0.0,
            scale: 1.0,
        },
        GainPoint {
            depth_m: 4.0,
            scale: 2.0,
        },
    ];
    let mut phi = posture([5.5, 2.5], 0.0);
    phi[2] += 1f64.to_radians();
    let plant = Plant::new(&cfg, phi);
    let tilt_ma = |depth: f64| {
        let mut c = Controller::new(cfg.clone()).unwrap();
        let mut inp = input(Mode::Align, 0.0, 0.0, plant.measurement());
        inp.pile_depth_m = Some(depth);
        c.step(&inp).valve_ma.piler
    };
    let (shallow, deep) = (tilt_ma(0.0), tilt_ma(4.0));
    assert!(
        deep.abs() > shallow.abs() && shallow.abs() > 0.0,
        "{shallow} {deep}"
    );
}

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(0.0),
        Just(f64::MAX),
        Just(-f64::MIN_POSITIVE),
        -10.0f64..10.0,
        -1e9f64..1e9,
    ]
}

fn any_mode() -> impl Strategy<Value = Mode> {
    prop_oneof![
        Just(Mode::Standby),
        Just(Mode::Hold),
        Just(Mode::Align),
        Just(Mode::Feed),
        Just(Mode::SemiAuto),
    ]
}

prop_compose! {
    fn any_input()(mode in any_mode(), theta_d in any_f64(), d_dot in any_f64(), lever in any_f64(),
        dt in prop_oneof![Just(0.01), any_f64()], a in any_f64(), b in any_f64(), t in any_f64(),
        z in prop::array::uniform3(prop_oneof![1.5f64..3.5, any_f64()]),
        p in prop::array::uniform3(prop_oneof![0.0f64..4e7, any_f64()]),
        depth in prop::option::of(any_f64())) -> ControlInput {
        ControlInput {
            mode, theta_d_rad: theta_d, d_dot_m_per_s: d_dot, boom_lever: lever, dt_s: dt,
            measurement: Measurement { boom_angle_rad: a, arm_angle_rad: b, piler_angle_rad: t,
                cylinder_length_m: z.into(), load_pressure_pa: p.into() },
            pile_depth_m: depth,
        }
    }
}

fn assert_sane(out: &ControlOutput, limit_ma: f64) {
    for i in out.valve_ma {
        assert!(i.is_finite() && i.abs() <= limit_ma, "{i}");
    }
    for x in [
        out.d_m,
        out.d_dot_m_per_s,
        out.s_i_m,
        out.d_i_m,
        out.lateral_m,
    ]
    .into_iter()
    .chain(out.errors)
    .chain(out.feed_forward)
    {
        assert!(x.is_finite());
    }
    let dbg = format!("{:?}", out);
    assert!(!dbg.contains("NaN") && !dbg.contains("inf"), "{dbg}");
    if matches!(out.mode, Mode::Standby | Mode::Hold) {
        assert_eq!(out.valve_ma, PerJoint::splat(0.0));
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn outputs_are_always_finite_and_limited(inputs in prop::collection::vec(any_input(), 1..40)) {
        // With the pressure feedback on, so its arbitrary readings are in the test too.
        let mut cfg = ControllerConfig::default();
        cfg.pressure_feedback.boom_per_100bar = 0.5;
        cfg.pressure_feedback.arm_per_100bar = 0.5;
        let mut c = Controller::new(cfg).unwrap();
        for inp in &inputs {
            let out = c.step(inp);
            assert_sane(&out, 1200.0);
        }
    }

    #[test]
    fn outputs_stay_sane_around_a_valid_posture(
        seq in prop::collection::vec((any_mode(), -0.3f64..0.3, -0.5f64..0.5, -1.5f64..1.5,
            -0.5f64..0.5, any_f64()), 1..60),
    ) {
        // Mostly valid inputs with occasional garbage, so the laws themselves run.
        let cfg = ControllerConfig::default();
        let mut c = Controller::new(cfg.clone()).unwrap();
        let mut plant = Plant::new(&cfg, posture([5.5, 2.5], 0.0));
        for (mode, theta_d, d_dot, lever, jitter, garbage) in seq {
            let mut m = plant.measurement();
            m.piler_angle_rad += jitter;
            if garbage.is_nan() { m.boom_angle_rad = garbage; }
            let mut inp = input(mode, theta_d, d_dot, m);
            inp.boom_lever = lever;
            let out = c.step(&inp);
            assert_sane(&out, 1200.0);
            plant.step(out.valve_ma.into(), DT);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn feed_setpoints_put_p_on_the_line_and_move_smoothly(
        x in 4.0f64..7.5, y in -1.5f64..5.0, theta_d_deg in -15.0f64..15.0,
        d_dot in 0.01f64..0.1,
    ) {
        // Random reachable starts in the piling workspace, including high ones where the arm
        // points up the line (stroke B type). The machine is held at the start posture; only
        // the law's setpoints are checked.
        let cfg = ControllerConfig::default();
        let theta_d = theta_d_deg.to_radians();
        let k = Linkage::new(5.70, 2.90).unwrap();
        let Ok(a) = k.inverse_m(Vector2::new(x, y)) else { return Ok(()) };
        let (p1, p2) = a.to_relative();
        let plant = Plant::new(&cfg, [p1, p2, theta_d - p1 - p2]);
        let mut c = Controller::new(cfg).unwrap();
        let line = LineFrame::new(theta_d);
        let mut prev: Option<(f64, f64)> = None;
        for _ in 0..300 {
            let out = c.step(&input(Mode::Feed, theta_d, d_dot, plant.measurement()));
            assert_sane(&out, 1200.0);
            let Setpoints::Angular { theta1_rad, theta2_rad, theta_rad } = out.setpoints else {
                // Start posture outside a working range or margin: no feed, still sane.
                prop_assert!(!out.reach.is_ok());
                return Ok(());
            };
            prop_assert!((theta_rad - theta_d).abs() < 1e-12);
            let p = k.boom_end_abs_m(AbsAngles { theta1_rad, theta2_rad });
            prop_assert!((p - line.point_m(out.s_i_m, out.d_m)).norm() < 1e-9);
            if let Some((t1, t2)) = prev {
                prop_assert!((theta1_rad - t1).abs() < 0.1f64.to_radians());
                prop_assert!((theta2_rad - t2).abs() < 0.1f64.to_radians());
            }
            prev = Some((theta1_rad, theta2_rad));
        }
    }
}

/// Stroke B of the kinematics notes: P at (6.5, 5.0), vertical pile; the arm points *up*
/// the line (eq 7's "+" branch).
const STROKE_B: [f64; 2] = [6.5, 5.0];

#[test]
fn semi_auto_engages_bumplessly_with_the_arm_pointing_up_the_line() {
    let cfg = ControllerConfig::default();
    let plant = Plant::new(&cfg, posture(STROKE_B, 0.0));
    // The posture really is the "+" branch: the arm's component along E_d is negative.
    let phi = plant.phi;
    let arm_dir = phi[0] + phi[1];
    let e_d = LineFrame::new(0.0).e_d();
    assert!(2.90 * (arm_dir.cos() * e_d.x + arm_dir.sin() * e_d.y) < -0.1);
    let mut c = Controller::new(cfg).unwrap();
    let out = c.step(&input(Mode::SemiAuto, 0.0, 0.0, plant.measurement()));
    let Setpoints::Actuator { phi_rad, z_m } = out.setpoints else {
        panic!("{:?}", out.setpoints)
    };
    assert!(
        (phi_rad.arm - phi[1]).abs() < 1e-9,
        "φ2^d {} against measured {}",
        phi_rad.arm,
        phi[1]
    );
    let z = plant.measurement().cylinder_length_m;
    assert!((z_m.arm - z.arm).abs() < 1e-9, "{z_m:?} vs {z:?}");
    assert!(out.reach.is_ok(), "{:?}", out.reach);
    assert!(
        out.valve_ma.iter().all(|i| i.abs() < 1e-3),
        "{:?}",
        out.valve_ma
    );
}

#[test]
fn semi_auto_on_stroke_b_follows_the_up_branch_to_the_branch_point_without_a_jump() {
    // The operator lowers P down the line from stroke B with the boom lever. The follower
    // stays on the "+" branch it engaged on, keeps P on the line up to the branch point,
    // reports the branch point before the arm can no longer reach the line, and never steps
    // its setpoint (no jump to the "−" branch).
    let cfg = ControllerConfig::default();
    let line = LineFrame::new(0.0);
    let start = posture(STROKE_B, 0.0);
    let d0 = line.d_m(Plant::new(&cfg, start).p_m());
    // Which lever sign moves P down the line.
    let probe = |lever: f64| {
        let mut plant = Plant::new(&cfg, start);
        let mut c = Controller::new(cfg.clone()).unwrap();
        for _ in 0..50 {
            let mut inp = input(Mode::SemiAuto, 0.0, 0.0, plant.measurement());
            inp.boom_lever = lever;
            let o = c.step(&inp);
            plant.step(o.valve_ma.into(), DT);
        }
        line.d_m(plant.p_m()) - d0
    };
    let lever = if probe(0.3) > 0.0 { 0.3 } else { -0.3 };
    let mut plant = Plant::new(&cfg, start);
    let mut c = Controller::new(cfg.clone()).unwrap();
    let s0 = line.s_m(plant.p_m());
    let mut last_phi2_d: Option<f64> = None;
    let (mut worst_step, mut worst_lateral): (f64, f64) = (0.0, 0.0);
    let mut first_branch = None;
    let mut first_blocking = None;
    for k in 0..1500 {
        let mut inp = input(Mode::SemiAuto, 0.0, 0.0, plant.measurement());
        inp.boom_lever = lever;
        let out = c.step(&inp);
        if let Setpoints::Actuator { phi_rad, .. } = out.setpoints {
            if let Some(prev) = last_phi2_d {
                worst_step = worst_step.max((phi_rad.arm - prev).abs());
            }
            last_phi2_d = Some(phi_rad.arm);
        }
        match out.reach {
            Reachability::Ok => {}
            Reachability::BranchPointAhead { arm_along_line_m } => {
                // Reported on the "+" side: the arm still points up the line.
                assert!(arm_along_line_m < 0.0, "{arm_along_line_m}");
                first_branch.get_or_insert(k);
            }
            other => {
                first_blocking.get_or_insert((k, other));
            }
        }
        plant.step(out.valve_ma.into(), DT);
        if first_blocking.is_none() {
            worst_lateral = worst_lateral.max((line.s_m(plant.p_m()) - s0).abs());
        }
    }
    let first_branch = first_branch.expect("branch point reported");
    if let Some((k, finding)) = first_blocking {
        assert!(
            first_branch < k,
            "{finding:?} at {k} before the branch point"
        );
    }
    assert!(worst_step < 1f64.to_radians(), "φ2^d step {worst_step} rad");
    assert!(worst_lateral < 0.01, "lateral {worst_lateral} m");
}

#[test]
fn angular_engagement_has_no_branch_to_choose_on_either_side_of_the_line_normal() {
    // Align/Feed solve eq 11 (elbow up, the only solution inside the arm's working range)
    // and the corrected eq 13 (σ from the feed coordinate, not a choice): engaging with the
    // arm pointing up the line (stroke B) or down it (stroke A) starts at the posture.
    let cfg = ControllerConfig::default();
    for (start, theta_d) in [
        (STROKE_B, 0.0),
        ([5.5, 2.5], 0.0),
        ([5.8, 2.0], 6f64.to_radians()),
    ] {
        for mode in [Mode::Align, Mode::Feed] {
            let plant = Plant::new(&cfg, posture(start, theta_d));
            let mut c = Controller::new(cfg.clone()).unwrap();
            let out = c.step(&input(mode, theta_d, 0.0, plant.measurement()));
            assert!(
                out.errors.iter().all(|e| e.abs() < 1e-9),
                "{start:?} {mode:?}: {:?}",
                out.errors
            );
        }
    }
}

#[test]
fn a_far_first_setpoint_refuses_the_engagement_in_every_mode() {
    let cfg = ControllerConfig::default();
    // Piler 12° off θd: beyond the 10° tilt bound, in Align, Feed and SemiAuto.
    for mode in [Mode::Align, Mode::Feed, Mode::SemiAuto] {
        let mut phi = posture([5.5, 2.5], 0.0);
        phi[2] += 12f64.to_radians();
        let plant = Plant::new(&cfg, phi);
        let mut c = Controller::new(cfg.clone()).unwrap();
        let out = c.step(&input(mode, 0.0, 0.05, plant.measurement()));
        assert_eq!(out.valve_ma, PerJoint::splat(0.0), "{mode:?}");
        let r = out.engagement_refused.expect("refused");
        assert_eq!(r.joint, Joint::Tilt, "{mode:?}");
        assert!((r.step_rad - 12f64.to_radians()).abs() < 1e-6, "{r:?}");
        // It stays refused, whatever the posture does, until Standby/Hold.
        let aligned = Plant::new(&cfg, posture([5.5, 2.5], 0.0));
        let out = c.step(&input(mode, 0.0, 0.05, aligned.measurement()));
        assert_eq!(out.valve_ma, PerJoint::splat(0.0));
        assert!(out.engagement_refused.is_some());
        assert!(!c.is_engaged());
        c.step(&input(Mode::Standby, 0.0, 0.0, aligned.measurement()));
        let out = c.step(&input(mode, 0.0, 0.0, aligned.measurement()));
        assert!(out.engagement_refused.is_none(), "{mode:?}");
        assert!(c.is_engaged());
    }
    // An elbow-down posture (arm angle positive, outside its working range): the angular law
    // solves elbow up, far from the posture on the boom: refused, not driven there.
    let k = Linkage::new(5.70, 2.90).unwrap();
    let up = k.inverse_m(Vector2::new(5.5, 2.5)).unwrap();
    let (p1, p2) = up.to_relative();
    // Mirror the elbow about O→P: φ1' = φ1 + 2·(angle between boom and O→P), φ2' = −φ2.
    let to_p = 2.5f64.atan2(5.5);
    let down = [to_p - (p1 - to_p), -p2, -(to_p - (p1 - to_p)) + p2];
    assert!((k.boom_end_m(down[0], down[1]) - Vector2::new(5.5, 2.5)).norm() < 1e-9);
    let m = Measurement {
        boom_angle_rad: down[0],
        arm_angle_rad: down[0] + down[1],
        piler_angle_rad: 0.0,
        cylinder_length_m: PerJoint::splat(f64::NAN),
        load_pressure_pa: PerJoint::splat(f64::NAN),
    };
    let mut c = Controller::new(cfg).unwrap();
    let out = c.step(&input(Mode::Align, 0.0, 0.0, m));
    assert_eq!(out.valve_ma, PerJoint::splat(0.0));
    assert_eq!(out.engagement_refused.map(|r| r.joint), Some(Joint::Boom));
}

/// Each valve's dither (`dither_fraction`) moves its command by ± that spool fraction, two
/// cycles up, two down, and does nothing else: the loops see the same errors, so against
/// the same controller without dither every current differs by exactly the dither through
/// the valve map (the dither's spool step × the span from the start current to full flow ×
/// the polarity), in phase on all three valves.
#[test]
fn the_dither_is_a_square_wave_of_each_valves_amplitude_on_its_command() {
    let amplitudes = [0.01, 0.02, 0.005];
    let mut dithered_cfg = ControllerConfig::default();
    for (v, a) in [
        &mut dithered_cfg.valves.boom,
        &mut dithered_cfg.valves.arm,
        &mut dithered_cfg.valves.tilt,
    ]
    .into_iter()
    .zip(amplitudes)
    {
        v.dither_fraction = a;
    }
    dithered_cfg.validate().unwrap();
    let mut plain = Controller::new(ControllerConfig::default()).unwrap();
    let mut dithered = Controller::new(dithered_cfg.clone()).unwrap();
    // Engaged at one posture, then held 1° off it on the boom and the piler: every loop's
    // command is then well beyond the dead band's ramp.
    let mut plant = Plant::new(&ControllerConfig::default(), posture([5.8, 2.0], 0.0));
    let engaged = plant.measurement();
    plain.step(&input(Mode::Align, 0.0, 0.0, engaged));
    dithered.step(&input(Mode::Align, 0.0, 0.0, engaged));
    plant.phi[0] += 1f64.to_radians();
    plant.phi[2] += 1f64.to_radians();
    let m = plant.measurement();
    let valves = [
        &dithered_cfg.valves.boom,
        &dithered_cfg.valves.arm,
        &dithered_cfg.valves.tilt,
    ];
    // The phase after the engaging cycle (its first half-period's first cycle).
    let phase = [1.0, -1.0, -1.0, 1.0];
    for (cycle, expected) in phase.iter().cycle().take(12).enumerate() {
        let a = plain
            .step(&input(Mode::Align, 0.0, 0.0, m))
            .valve_ma
            .into_array();
        let b = dithered
            .step(&input(Mode::Align, 0.0, 0.0, m))
            .valve_ma
            .into_array();
        for (k, v) in valves.iter().enumerate() {
            let span = v.full_flow_ma - v.deadband_ma;
            assert!(
                a[k].abs() > v.deadband_ma + 2.0 * v.ramp_fraction * span,
                "valve {k} at {} mA: inside the ramp, the check says nothing",
                a[k]
            );
            let step = expected * amplitudes[k] * span * f64::from(v.polarity);
            assert!(
                (b[k] - a[k] - step).abs() < 1e-9,
                "cycle {cycle} valve {k}: {} against {} mA, expected a step of {step} mA",
                b[k],
                a[k]
            );
        }
    }
}

/// The dither is off while the pressure feedback is on (the two together fail the nominal
/// stroke): with both configured the currents are those of the same controller without the
/// dither.
#[test]
fn the_dither_is_off_while_the_pressure_feedback_is_on() {
    let with_feedback = ControllerConfig {
        pressure_feedback: sheetpiler::core::config::PressureFeedbackConfig::measured(),
        ..ControllerConfig::default()
    };
    let mut dithered = with_feedback.clone();
    for v in [
        &mut dithered.valves.boom,
        &mut dithered.valves.arm,
        &mut dithered.valves.tilt,
    ] {
        v.dither_fraction = 0.01;
    }
    let mut a = Controller::new(with_feedback.clone()).unwrap();
    let mut b = Controller::new(dithered).unwrap();
    let mut plant = Plant::new(&with_feedback, posture([5.8, 2.0], 0.0));
    let engaged = plant.measurement();
    a.step(&input(Mode::Align, 0.0, 0.0, engaged));
    b.step(&input(Mode::Align, 0.0, 0.0, engaged));
    plant.phi[0] += 1f64.to_radians();
    plant.phi[2] += 1f64.to_radians();
    let mut m = plant.measurement();
    m.load_pressure_pa = PerJoint::from([1.0e7, 5.0e6, f64::NAN]);
    for cycle in 0..8 {
        let ia = a.step(&input(Mode::Align, 0.0, 0.0, m)).valve_ma;
        let ib = b.step(&input(Mode::Align, 0.0, 0.0, m)).valve_ma;
        assert_eq!(ia, ib, "cycle {cycle}");
        assert!(ia.into_array().iter().all(|i| i.abs() > 400.0), "{ia:?}");
    }
}
