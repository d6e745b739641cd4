//! The actuator-space law (SemiAuto): eq 10 for the posture, the eq 7 follower, eq 8 for the
//! tilt, eq 9 to cylinder lengths, two stroke PID loops.
//!
//! # Branches of eq 7
//! Eq 7 has two solutions for φ2 at a given φ1: "−" (the arm points down the line, the
//! excavator posture the paper assumes) and "+" (the arm points up the line, e.g. stroke B of
//! the kinematics notes, its mirror about the line normal through the elbow). On engagement
//! the follower takes the branch whose φ2^d is nearer the measured φ2, so the first setpoint
//! is the measured posture on either. It keeps that branch; it switches only inside the
//! branch-point margin (|arm along the line| < `reach.branch_margin`·l2, where the two
//! solutions meet and the finding `BranchPointAhead` is reported) and only to the solution
//! nearer the measured φ2, so a switch never moves the setpoint away from the posture.

use crate::geometry::{KinematicsError, LineFrame, wrap_angle_rad};
use crate::pid::{Pid, depth_gain_scale};
use crate::reach::{Command, Joint, Reachability, Sensor, UnreachableReason};

use super::{ActuatorState, ControlInput, ControlOutput, Controller, Setpoints, State};

/// Which solution of eq 7 the follower tracks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Eq7Branch {
    /// "−": the arm's component along E_d is ≥ 0 (arm pointing down the line).
    Minus,
    /// "+": the arm's component along E_d is ≤ 0 (arm pointing up the line).
    Plus,
}

impl Eq7Branch {
    const fn other(self) -> Self {
        match self {
            Self::Minus => Self::Plus,
            Self::Plus => Self::Minus,
        }
    }
}

/// One branch's follower setpoint.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Follow {
    phi2_rad: f64,
    /// The arm's component along E_d, m (signed: > 0 down the line).
    arm_along_line_m: f64,
    dphi2_dphi1: Option<f64>,
}

impl Controller {
    /// Eq 7 on the given branch. The "+" solution mirrors the "−" one about the line normal
    /// through the elbow: φ1 + φ2 − θd changes sign, so φ2⁺ = 2(θd − φ1) − φ2⁻ and
    /// dφ2⁺/dφ1 = −2 − dφ2⁻/dφ1.
    fn follow(
        &self,
        phi1_rad: f64,
        frame: &LineFrame,
        s_i_m: f64,
        branch: Eq7Branch,
    ) -> Result<Follow, KinematicsError> {
        let f = self.linkage.follower_phi2_rad(phi1_rad, frame, s_i_m)?;
        Ok(match branch {
            Eq7Branch::Minus => Follow {
                phi2_rad: f.phi2_rad,
                arm_along_line_m: f.arm_along_line_m,
                dphi2_dphi1: f.dphi2_dphi1,
            },
            Eq7Branch::Plus => Follow {
                phi2_rad: wrap_angle_rad(2.0 * (frame.theta_d_rad() - phi1_rad) - f.phi2_rad),
                arm_along_line_m: -f.arm_along_line_m,
                dphi2_dphi1: f.dphi2_dphi1.map(|s| -2.0 - s),
            },
        })
    }

    /// The branch whose φ2^d is nearer the measured φ2 (the "−" one on a tie or failure).
    fn nearest_branch(
        &self,
        phi1_rad: f64,
        phi2_rad: f64,
        frame: &LineFrame,
        s_i_m: f64,
    ) -> Eq7Branch {
        let dist = |b| {
            self.follow(phi1_rad, frame, s_i_m, b)
                .map_or(f64::INFINITY, |f| {
                    wrap_angle_rad(f.phi2_rad - phi2_rad).abs()
                })
        };
        if dist(Eq7Branch::Plus) < dist(Eq7Branch::Minus) {
            Eq7Branch::Plus
        } else {
            Eq7Branch::Minus
        }
    }

    /// Runs the actuator-space law; returns the step of this cycle's setpoint from the
    /// measured posture per joint (0 for the operator's boom, φ2, φ3), rad, or `None` when
    /// there is no setpoint.
    pub(super) fn step_actuator(
        &mut self,
        input: &ControlInput,
        out: &mut ControlOutput,
    ) -> Option<[f64; 3]> {
        let z = input.measurement.cylinder_length_m;
        let mut phi = [0.0; 3];
        for ((joint, slot), (transform, &z_j)) in Joint::ALL
            .iter()
            .zip(phi.iter_mut())
            .zip(self.joints.iter().zip(z.iter()))
        {
            match transform.angle_rad(z_j) {
                Ok(p) => *slot = p,
                Err(_) => {
                    out.reach = Reachability::InvalidMeasurement {
                        which: Sensor::CylinderLength(*joint),
                    };
                    return None;
                }
            }
        }
        let [phi1, phi2, phi3] = phi;
        let p_meas = self.linkage.boom_end_m(phi1, phi2);
        let mut st = match self.state {
            State::Actuator(st) => st,
            State::Idle | State::Angular(_) | State::Held(_) => {
                self.angular.iter_mut().for_each(Pid::reset);
                self.actuator.iter_mut().for_each(Pid::reset);
                // A resumed engagement follows the kept line; otherwise the line through P.
                let kept = self.kept_line(input.theta_d_rad);
                let frame = kept.map_or_else(|| LineFrame::new(input.theta_d_rad), |l| l.frame);
                let d = frame.d_m(p_meas);
                let s_i_m = kept.map_or_else(|| frame.s_m(p_meas), |l| l.s_i_m);
                ActuatorState {
                    frame,
                    s_i_m,
                    d_i_m: kept.map_or(d, |l| l.d_i_m),
                    d_prev_m: d,
                    phi2_d_rad: phi2,
                    branch: self.nearest_branch(phi1, phi2, &frame, s_i_m),
                    aligned: false,
                    align_within_s: 0.0,
                }
            }
        };
        let theta_d = st.frame.theta_d_rad();
        let mut reach = Reachability::Ok;
        let lever = if input.boom_lever.is_finite() {
            input.boom_lever.clamp(-1.0, 1.0)
        } else {
            reach = Reachability::InvalidCommand {
                which: Command::BoomLever,
            };
            0.0
        };

        // Eq 7 follower on the measured boom angle and the engaged branch; hold the last
        // setpoint if it fails. Inside the branch-point margin the other solution is taken
        // if it is nearer the measured φ2 (the two meet there, so this is no jump).
        let mut slope = None;
        let mut follow = self.follow(phi1, &st.frame, st.s_i_m, st.branch);
        if let Ok(f) = follow
            && f.arm_along_line_m.abs() < self.branch_margin_m
            && let Ok(o) = self.follow(phi1, &st.frame, st.s_i_m, st.branch.other())
            && wrap_angle_rad(o.phi2_rad - phi2).abs() < wrap_angle_rad(f.phi2_rad - phi2).abs()
        {
            st.branch = st.branch.other();
            follow = Ok(o);
        }
        match follow {
            Ok(f) => {
                st.phi2_d_rad = f.phi2_rad;
                slope = f
                    .dphi2_dphi1
                    .filter(|_| f.arm_along_line_m.abs() >= self.branch_margin_m);
                if f.arm_along_line_m.abs() < self.branch_margin_m {
                    reach = reach.worst(Reachability::BranchPointAhead {
                        arm_along_line_m: f.arm_along_line_m,
                    });
                }
            }
            Err(e) => {
                reach = reach.worst(Reachability::Unreachable {
                    reason: UnreachableReason::from_kinematics(e),
                });
            }
        }
        // Eq 8 with the measured φ2, so θ reaches θd even while the arm lags.
        let phi3_d = wrap_angle_rad(theta_d - phi1 - phi2);
        let phi_d = [phi1, st.phi2_d_rad, phi3_d];
        reach = reach.worst(self.check_joints(phi_d));

        let [_, j2, j3] = &self.joints;
        let [_, c2, c3] = &self.cylinders;
        let [z1, z2, z3] = z.into_array();
        // Setpoints clamped into the usable stroke; the finding above reports it.
        let z2_d = c2.clamp_m(j2.length_m(st.phi2_d_rad).unwrap_or(z2));
        let z3_d = c3.clamp_m(j3.length_m(phi3_d).unwrap_or(z3));
        let e2 = z2_d - z2;
        let e3 = z3_d - z3;
        let scale = depth_gain_scale(&self.schedule, input.pile_depth_m);
        let dt = input.dt_s;
        let u_boom = lever * self.boom_lever_gain;
        let ff = match slope {
            Some(slope) if self.ff_enabled => {
                let [a, t] =
                    self.follower_feed_forward(u_boom, phi1, slope, [st.phi2_d_rad, phi3_d]);
                let [_, ka, kt] = self.ff_scale;
                [a * ka, t * kt]
            }
            _ => [0.0; 2],
        };
        let [pid2, pid3] = &mut self.actuator;
        let u = [
            u_boom,
            j2.extend_sign() * pid2.update(e2, dt, scale, ff[0]),
            j3.extend_sign() * pid3.update(e3, dt, scale, ff[1]),
        ];
        let (sign2, sign3) = (j2.extend_sign(), j3.extend_sign());
        out.valve_ma = self
            .drive(u, input.measurement.cylinder_length_m.into_array(), dt)
            .into();

        let theta = wrap_angle_rad(phi1 + phi2 + phi3);
        (st.aligned, st.align_within_s) = self.update_aligned(
            st.aligned,
            st.align_within_s,
            wrap_angle_rad(theta_d - theta),
            dt,
        );
        let d = st.frame.d_m(p_meas);
        out.d_m = d;
        out.d_dot_m_per_s = (d - st.d_prev_m) / dt;
        out.s_i_m = st.s_i_m;
        out.d_i_m = st.d_i_m;
        out.setpoints = Setpoints::Actuator {
            z_m: [z1, z2_d, z3_d].into(),
            phi_rad: phi_d.into(),
        };
        out.errors = [0.0, e2, e3].into();
        out.feed_forward = [0.0, sign2 * ff[0], sign3 * ff[1]].into();
        out.lateral_m = st.frame.s_m(p_meas) - st.s_i_m;
        out.aligned = st.aligned;
        out.reach = reach;
        st.d_prev_m = d;
        self.state = State::Actuator(st);
        Some([
            0.0,
            wrap_angle_rad(st.phi2_d_rad - phi2),
            wrap_angle_rad(phi3_d - phi3),
        ])
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::indexing_slicing)]
mod tests {
    use super::*;
    use crate::config::ControllerConfig;
    use crate::controller::{ControlInput, Measurement, Mode};
    use nalgebra::Vector2;

    fn controller() -> Controller {
        Controller::new(ControllerConfig::default()).unwrap()
    }

    /// SemiAuto input at relative angles `phi`, θd = 0.
    fn at(c: &Controller, phi: [f64; 3]) -> ControlInput {
        let z = [0, 1, 2].map(|k| c.joints[k].length_m(phi[k]).unwrap());
        ControlInput {
            mode: Mode::SemiAuto,
            dt_s: 0.01,
            measurement: Measurement {
                boom_angle_rad: phi[0],
                arm_angle_rad: phi[0] + phi[1],
                piler_angle_rad: phi[0] + phi[1] + phi[2],
                cylinder_length_m: z.into(),
                load_pressure_pa: [f64::NAN; 3].into(),
            },
            ..ControlInput::default()
        }
    }

    fn branch(c: &Controller) -> Eq7Branch {
        match c.state {
            State::Actuator(st) => st.branch,
            _ => unreachable!("not in SemiAuto"),
        }
    }

    /// Relative angles with P at `p` and θ = 0.
    fn posture(c: &Controller, p: [f64; 2]) -> [f64; 3] {
        let (p1, p2) = c
            .linkage
            .inverse_m(Vector2::new(p[0], p[1]))
            .unwrap()
            .to_relative();
        [p1, p2, -p1 - p2]
    }

    #[test]
    fn both_branches_satisfy_eq7_and_meet_at_the_branch_point() {
        let c = controller();
        let frame = LineFrame::new(0.1);
        let (phi1, s_i) = (0.7, 5.6);
        for b in [Eq7Branch::Minus, Eq7Branch::Plus] {
            let f = c.follow(phi1, &frame, s_i, b).unwrap();
            let p = c.linkage.boom_end_m(phi1, f.phi2_rad);
            assert!((frame.s_m(p) - s_i).abs() < 1e-12, "{b:?}");
            // The signed along-line component is the arm's projection on E_d.
            let arm = f.arm_along_line_m;
            let dir = phi1 + f.phi2_rad;
            let along = 2.90 * (dir.cos() * frame.e_d().x + dir.sin() * frame.e_d().y);
            assert!((arm - along).abs() < 1e-9, "{b:?}: {arm} vs {along}");
            // Slope against a central difference.
            let h = 1e-6;
            let up = c.follow(phi1 + h, &frame, s_i, b).unwrap().phi2_rad;
            let dn = c.follow(phi1 - h, &frame, s_i, b).unwrap().phi2_rad;
            let fd = (up - dn) / (2.0 * h);
            assert!((f.dphi2_dphi1.unwrap() - fd).abs() < 1e-5, "{b:?}");
        }
    }

    #[test]
    fn the_branch_switches_only_inside_the_margin_towards_the_posture() {
        let c0 = controller();
        // Stroke B: engaged on "+".
        let phi = posture(&c0, [6.5, 5.0]);
        let mut c = c0.clone();
        c.step(&at(&c, phi));
        assert_eq!(branch(&c), Eq7Branch::Plus);
        // Far from the branch point, a posture nearer the "−" solution (the arm pushed well
        // down) does not switch the branch.
        let (frame, s_i) = (
            LineFrame::new(0.0),
            LineFrame::new(0.0).s_m(c.linkage.boom_end_m(phi[0], phi[1])),
        );
        let minus = c.follow(phi[0], &frame, s_i, Eq7Branch::Minus).unwrap();
        let plus = c.follow(phi[0], &frame, s_i, Eq7Branch::Plus).unwrap();
        assert!(plus.arm_along_line_m < -c.branch_margin_m);
        let pushed = [phi[0], minus.phi2_rad, phi[2]];
        let out = c.step(&at(&c, pushed));
        assert_eq!(branch(&c), Eq7Branch::Plus);
        let Setpoints::Actuator { phi_rad, .. } = out.setpoints else {
            unreachable!()
        };
        assert!((phi_rad.arm - plus.phi2_rad).abs() < 1e-9);

        // Near the branch point: find φ1 where |arm along| is inside the margin.
        let mut phi1 = phi[0];
        let mut near = plus;
        for _ in 0..100_000 {
            let Ok(f) = c.follow(phi1, &frame, s_i, Eq7Branch::Plus) else {
                break;
            };
            near = f;
            if f.arm_along_line_m.abs() < 0.5 * c.branch_margin_m {
                break;
            }
            phi1 += 1e-5
                * (if plus.dphi2_dphi1.unwrap() < -1.0 {
                    1.0
                } else {
                    -1.0
                });
        }
        assert!(
            near.arm_along_line_m.abs() < 0.5 * c.branch_margin_m,
            "{near:?}"
        );
        let minus = c.follow(phi1, &frame, s_i, Eq7Branch::Minus).unwrap();
        // With the arm on the "+" side of the two solutions: stays on "+", finding reported.
        let mut on_plus = c.clone();
        let out = on_plus.step(&at(&c, [phi1, near.phi2_rad + 1e-4, phi[2]]));
        assert_eq!(branch(&on_plus), Eq7Branch::Plus);
        assert!(matches!(out.reach, Reachability::BranchPointAhead { .. }));
        // With the arm nearer the "−" solution: switches, the setpoint moves towards it.
        let meas = minus.phi2_rad - 1e-4;
        let out = c.step(&at(&c, [phi1, meas, phi[2]]));
        assert_eq!(branch(&c), Eq7Branch::Minus);
        let Setpoints::Actuator { phi_rad, .. } = out.setpoints else {
            unreachable!()
        };
        assert!((phi_rad.arm - minus.phi2_rad).abs() < 1e-9);
        assert!((phi_rad.arm - meas).abs() < (near.phi2_rad - meas).abs());
        assert!(matches!(out.reach, Reachability::BranchPointAhead { .. }));
    }
}
