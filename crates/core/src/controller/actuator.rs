//! The actuator-space law (SemiAuto): eq 10 for the posture, the eq 7 follower, eq 8 for the
//! tilt, eq 9 to cylinder lengths, two stroke PID loops.

use crate::geometry::{LineFrame, wrap_angle_rad};
use crate::pid::{Pid, depth_gain_scale};
use crate::reach::{Command, Joint, Reachability, Sensor, UnreachableReason};

use super::{ActuatorState, ControlInput, ControlOutput, Controller, Setpoints, State};

impl Controller {
    pub(super) fn step_actuator(&mut self, input: &ControlInput, out: &mut ControlOutput) {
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
                    return;
                }
            }
        }
        let [phi1, phi2, phi3] = phi;
        let p_meas = self.linkage.boom_end_m(phi1, phi2);
        let mut st = match self.state {
            State::Actuator(st) => st,
            State::Idle | State::Angular(_) => {
                self.angular.iter_mut().for_each(Pid::reset);
                self.actuator.iter_mut().for_each(Pid::reset);
                let frame = LineFrame::new(input.theta_d_rad);
                let d = frame.d_m(p_meas);
                ActuatorState {
                    frame,
                    s_i_m: frame.s_m(p_meas),
                    d_i_m: d,
                    d_prev_m: d,
                    phi2_d_rad: phi2,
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

        // Eq 7 follower on the measured boom angle; hold the last setpoint if it fails.
        let mut slope = None;
        match self.linkage.follower_phi2_rad(phi1, &st.frame, st.s_i_m) {
            Ok(f) => {
                st.phi2_d_rad = f.phi2_rad;
                slope = f
                    .dphi2_dphi1
                    .filter(|_| f.arm_along_line_m >= self.branch_margin_m);
                if f.arm_along_line_m < self.branch_margin_m {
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
                self.follower_feed_forward(u_boom, phi1, slope, [st.phi2_d_rad, phi3_d])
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
    }
}
