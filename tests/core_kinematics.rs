//! Black-box and property tests of the core's kinematics: cylinder transforms (eqs 9, 10),
//! forward/inverse kinematics, the corrected angular-space law (eqs 11, 13) and the eq 7
//! follower, on the test geometry of the kinematics notes.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use nalgebra::Vector2;
use proptest::prelude::*;
use sheetpiler::core::config::ControllerConfig;
use sheetpiler::core::controller::Controller;
use sheetpiler::core::geometry::{AbsAngles, KinematicsError, LineFrame, Linkage};
use sheetpiler::core::joint::{JointError, JointTransform};
use sheetpiler::core::reach::Joint;

fn linkage() -> Linkage {
    Linkage::new(5.70, 2.90).unwrap()
}

fn joints() -> [JointTransform; 3] {
    let c = Controller::new(ControllerConfig::default()).unwrap();
    [
        *c.joint(Joint::Boom),
        *c.joint(Joint::Arm),
        *c.joint(Joint::Tilt),
    ]
}

/// Independent eq 9: the distance between pin A and pin B rotated by φ.
fn pin_distance(a: [f64; 2], b: [f64; 2], phi: f64) -> f64 {
    let (s, c) = phi.sin_cos();
    (c * b[0] - s * b[1] - a[0]).hypot(s * b[0] + c * b[1] - a[1])
}

/// The notes' test strokes: start point, θd in degrees; each 1.5 m long.
const STROKES: [([f64; 2], f64); 4] = [
    ([5.5, 2.5], 0.0),
    ([5.8, 2.0], 6.0),
    ([5.2, 2.8], -10.0),
    ([6.5, 5.0], 0.0),
];

#[test]
fn eq9_reproduces_the_notes_length_ranges() {
    let cfg = ControllerConfig::default();
    let expected = [(1.967, 3.465), (1.890, 3.324), (1.533, 2.529)];
    let jc = [&cfg.joints.boom, &cfg.joints.arm, &cfg.joints.tilt];
    for ((t, j), (lo, hi)) in joints().iter().zip(jc).zip(expected) {
        let (a, b) = t.range_rad();
        let za = t.length_m(a).unwrap();
        let zb = t.length_m(b).unwrap();
        assert!((za.min(zb) - lo).abs() < 5e-4, "{za} {zb} vs {lo}");
        assert!((za.max(zb) - hi).abs() < 5e-4, "{za} {zb} vs {hi}");
        for k in 0..=20 {
            let phi = a + (b - a) * f64::from(k) / 20.0;
            let z = t.length_m(phi).unwrap();
            assert!((z - pin_distance(j.pin_a_m, j.pin_b_m, phi)).abs() < 1e-12);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn eq10_inverts_eq9_over_each_working_range(k in 0usize..3, t in 0.0f64..=1.0) {
        let j = joints()[k];
        let (a, b) = j.range_rad();
        let phi = a + (b - a) * t;
        let z = j.length_m(phi).unwrap();
        prop_assert!((j.angle_rad(z).unwrap() - phi).abs() < 1e-9);
        // And the other way round, over the lengths of the range.
        let (za, zb) = (j.length_m(a).unwrap(), j.length_m(b).unwrap());
        let z2 = za + (zb - za) * t;
        let phi2 = j.angle_rad(z2).unwrap();
        prop_assert!((j.length_m(phi2).unwrap() - z2).abs() < 1e-9);
    }

    #[test]
    fn lengths_outside_the_pin_domain_are_typed_errors(k in 0usize..3, z in prop_oneof![
        0.0f64..0.2, 10.0f64..1e6, Just(f64::NAN), Just(f64::INFINITY), Just(-1.0)]) {
        let j = joints()[k];
        match j.angle_rad(z) {
            Err(JointError::LengthOutOfDomain { .. } | JointError::NonFinite) => {}
            other => prop_assert!(false, "{other:?}"),
        }
    }

    #[test]
    fn forward_then_inverse_round_trips(phi1 in -1.0f64..1.5, phi2 in -3.0f64..-0.2) {
        // Elbow up is φ2 ∈ (−π, 0): the inverse must give back the same posture.
        let k = linkage();
        let p = k.boom_end_m(phi1, phi2);
        let a = k.inverse_m(p).unwrap();
        let (q1, q2) = a.to_relative();
        prop_assert!((q1 - phi1).abs() < 1e-9 && (q2 - phi2).abs() < 1e-9,
            "{phi1} {phi2} -> {q1} {q2}");
    }

    #[test]
    fn inverse_then_forward_round_trips(r in 2.9f64..8.5, ang in -3.1f64..3.1) {
        let k = linkage();
        let p = Vector2::new(r * ang.cos(), r * ang.sin());
        let a = k.inverse_m(p).unwrap();
        prop_assert!((k.boom_end_abs_m(a) - p).norm() < 1e-9);
    }

    #[test]
    fn law_puts_p_on_the_commanded_line(
        theta_d_deg in -15.0f64..15.0, r in 2.85f64..8.55, ang in -1.5f64..1.5,
    ) {
        // Random reachable targets over the whole annulus, both arm directions.
        let k = linkage();
        let line = LineFrame::new(theta_d_deg.to_radians());
        let target = Vector2::new(r * ang.cos(), r * ang.sin());
        let (s, d) = (line.s_m(target), line.d_m(target));
        let sol = k.line_target(&line, s, d).unwrap();
        let p = k.boom_end_abs_m(sol.angles);
        prop_assert!((p - line.point_m(s, d)).norm() < 1e-9);
        prop_assert!((line.s_m(p) - s).abs() < 1e-9 && (line.d_m(p) - d).abs() < 1e-9);
    }

    #[test]
    fn random_strokes_stay_on_the_line_and_continuous(
        x in 4.0f64..7.5, y in -1.5f64..5.0, theta_d_deg in -15.0f64..15.0,
    ) {
        let k = linkage();
        let line = LineFrame::new(theta_d_deg.to_radians());
        let p0 = Vector2::new(x, y);
        let (s_i, d_i) = (line.s_m(p0), line.d_m(p0));
        let mut prev: Option<AbsAngles> = None;
        for i in 0..=300 {
            let d = d_i + f64::from(i) * 0.005;
            let Ok(sol) = k.line_target(&line, s_i, d) else { break };
            let p = k.boom_end_abs_m(sol.angles);
            // P moves along E_d by exactly d − d_i and keeps s_i.
            prop_assert!((p - p0 - line.e_d() * (d - d_i)).norm() < 1e-9);
            if let Some(q) = prev {
                // Away from the annulus edge the setpoints move smoothly.
                if sol.stretch < 0.99 {
                    prop_assert!((sol.angles.theta1_rad - q.theta1_rad).abs() < 0.5f64.to_radians());
                    prop_assert!((sol.angles.theta2_rad - q.theta2_rad).abs() < 0.5f64.to_radians());
                }
            }
            prev = Some(sol.angles);
        }
    }

    #[test]
    fn unreachable_targets_are_typed(theta_d in -0.3f64..0.3, r in prop_oneof![8.61f64..100.0, 0.0f64..2.79],
        ang in -3.1f64..3.1) {
        let k = linkage();
        let line = LineFrame::new(theta_d);
        let p = Vector2::new(r * ang.cos(), r * ang.sin());
        let res = k.line_target(&line, line.s_m(p), line.d_m(p));
        prop_assert!(matches!(res, Err(KinematicsError::OutsideAnnulus { .. })), "{res:?}");
    }

    #[test]
    fn jacobian_rates_move_p_with_the_velocity(phi1 in -0.4f64..1.0, phi2 in -2.7f64..-0.6,
        vx in -0.2f64..0.2, vy in -0.2f64..0.2) {
        let k = linkage();
        let a = AbsAngles::from_relative(phi1, phi2);
        let v = Vector2::new(vx, vy);
        let (w1, w2) = k.abs_rates_rad_per_s(a, v).unwrap();
        let h = 1e-6;
        let plus = AbsAngles { theta1_rad: a.theta1_rad + w1 * h, theta2_rad: a.theta2_rad + w2 * h };
        let minus = AbsAngles { theta1_rad: a.theta1_rad - w1 * h, theta2_rad: a.theta2_rad - w2 * h };
        let fd = (k.boom_end_abs_m(plus) - k.boom_end_abs_m(minus)) / (2.0 * h);
        prop_assert!((fd - v).norm() < 1e-7);
    }
}

#[test]
fn notes_strokes_stay_on_line_and_setpoints_are_continuous() {
    let k = linkage();
    for (start, theta_d_deg) in STROKES {
        let line = LineFrame::new(theta_d_deg.to_radians());
        let p0 = Vector2::new(start[0], start[1]);
        let (s_i, d_i) = (line.s_m(p0), line.d_m(p0));
        let mut prev: Option<AbsAngles> = None;
        for i in 0..=300 {
            let d = d_i + f64::from(i) * 0.005;
            let sol = k.line_target(&line, s_i, d).unwrap();
            let p = k.boom_end_abs_m(sol.angles);
            assert!((p - p0 - line.e_d() * (d - d_i)).norm() < 1e-9);
            if let Some(q) = prev {
                // Notes: steps of at most 0.125° per 5 mm on these strokes.
                assert!((sol.angles.theta1_rad - q.theta1_rad).abs() < 0.13f64.to_radians());
                assert!((sol.angles.theta2_rad - q.theta2_rad).abs() < 0.13f64.to_radians());
            }
            prev = Some(sol.angles);
        }
    }
}

#[test]
fn printed_eq13_fails_on_stroke_b_where_the_corrected_form_holds() {
    // The printed eq 13 takes σ = +1 always. On stroke B (arm pointing up the line at the
    // start) it leaves the commanded feed; the corrected law does not.
    let k = linkage();
    let line = LineFrame::new(0.0);
    let p0 = Vector2::new(6.5, 5.0);
    let (s_i, d_i) = (line.s_m(p0), line.d_m(p0));
    let mut worst_printed: f64 = 0.0;
    let mut arm_up_seen = false;
    for i in 0..=150 {
        let d = d_i + f64::from(i) * 0.01;
        let sol = k.line_target(&line, s_i, d).unwrap();
        arm_up_seen |= sol.arm_along_line_m < 0.0;
        let t1 = sol.angles.theta1_rad;
        let printed_t2 = ((s_i - 5.70 * t1.cos()) / 2.90).clamp(-1.0, 1.0).acos();
        let p = k.boom_end_abs_m(AbsAngles {
            theta1_rad: t1,
            theta2_rad: printed_t2,
        });
        worst_printed = worst_printed.max((line.d_m(p) - d).abs());
        assert!((line.d_m(k.boom_end_abs_m(sol.angles)) - d).abs() < 1e-9);
    }
    assert!(arm_up_seen);
    // Notes: the printed law is up to 1.28 m off on this stroke.
    assert!(worst_printed > 1.0, "{worst_printed}");
}

#[test]
fn eq7_minus_branch_matches_the_inverse_kinematics_on_strokes_a() {
    let k = linkage();
    for (start, theta_d_deg) in STROKES.iter().take(3) {
        let line = LineFrame::new(theta_d_deg.to_radians());
        let p0 = Vector2::new(start[0], start[1]);
        let (s_i, d_i) = (line.s_m(p0), line.d_m(p0));
        for i in 0..=150 {
            let d = d_i + f64::from(i) * 0.01;
            let sol = k.line_target(&line, s_i, d).unwrap();
            let (phi1, phi2) = sol.angles.to_relative();
            let f = k.follower_phi2_rad(phi1, &line, s_i).unwrap();
            assert!((f.phi2_rad - phi2).abs() < 1e-9, "{} vs {phi2}", f.phi2_rad);
            // The eq 7 "−" branch keeps the normal distance.
            assert!((line.s_m(k.boom_end_m(phi1, f.phi2_rad)) - s_i).abs() < 1e-9);
        }
    }
}

#[test]
fn eq7_reports_the_line_out_of_reach() {
    let k = linkage();
    let line = LineFrame::new(0.0);
    // s_i = 10 m: no boom angle lets a 2.9 m arm reach it.
    assert!(matches!(
        k.follower_phi2_rad(0.3, &line, 10.0),
        Err(KinematicsError::ArmMissesLine { .. })
    ));
}
