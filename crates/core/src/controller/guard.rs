//! The output guard: every output finite, every current within its valve's limit.

use crate::reach::{Reachability, UnreachableReason};

use super::{ControlOutput, Controller, Setpoints};

/// NaN/inf → 0.0, so no non-finite value leaves the core.
pub(super) fn finite(x: f64) -> f64 {
    if x.is_finite() { x } else { 0.0 }
}

impl Controller {
    /// Makes every output finite and every current within its limit.
    pub(super) fn sanitize(&self, out: &mut ControlOutput) {
        // A non-finite value is not hidden: `non_finite` says one was replaced, so the
        // daemon sends zero current and the supervisor faults.
        let setpoints = match out.setpoints {
            Setpoints::None => [0.0; 3],
            Setpoints::Angular {
                theta1_rad,
                theta2_rad,
                theta_rad,
            } => [theta1_rad, theta2_rad, theta_rad],
            Setpoints::Actuator { z_m, .. } => z_m.into_array(),
        };
        out.non_finite = !out
            .valve_ma
            .iter()
            .chain(&out.errors)
            .chain(&out.feed_forward)
            .chain(&setpoints)
            .chain(&[
                out.d_m,
                out.d_dot_m_per_s,
                out.s_i_m,
                out.d_i_m,
                out.lateral_m,
            ])
            .all(|x| x.is_finite());
        for (ma, valve) in out.valve_ma.iter_mut().zip(self.valves.iter()) {
            *ma = finite(*ma).clamp(-valve.limit_ma(), valve.limit_ma());
        }
        for x in [
            &mut out.d_m,
            &mut out.d_dot_m_per_s,
            &mut out.s_i_m,
            &mut out.d_i_m,
            &mut out.lateral_m,
        ] {
            *x = finite(*x);
        }
        out.errors = out.errors.map(finite);
        out.feed_forward = out.feed_forward.map(finite);
        out.setpoints = match out.setpoints {
            Setpoints::None => Setpoints::None,
            Setpoints::Angular {
                theta1_rad,
                theta2_rad,
                theta_rad,
            } => Setpoints::Angular {
                theta1_rad: finite(theta1_rad),
                theta2_rad: finite(theta2_rad),
                theta_rad: finite(theta_rad),
            },
            Setpoints::Actuator { z_m, phi_rad } => Setpoints::Actuator {
                z_m: z_m.map(finite),
                phi_rad: phi_rad.map(finite),
            },
        };
        out.reach = sanitize_reach(out.reach);
        if let Some(r) = &mut out.engagement_refused {
            r.step_rad = finite(r.step_rad);
        }
    }
}

/// Replaces any non-finite diagnostic inside a finding by 0.0.
pub(super) fn sanitize_reach(r: Reachability) -> Reachability {
    match r {
        Reachability::Unreachable { reason } => Reachability::Unreachable {
            reason: match reason {
                UnreachableReason::OutsideAnnulus {
                    distance_m,
                    min_m,
                    max_m,
                } => UnreachableReason::OutsideAnnulus {
                    distance_m: finite(distance_m),
                    min_m: finite(min_m),
                    max_m: finite(max_m),
                },
                UnreachableReason::StretchMargin { stretch } => UnreachableReason::StretchMargin {
                    stretch: finite(stretch),
                },
                UnreachableReason::ArmMissesLine { offset_m, l2_m } => {
                    UnreachableReason::ArmMissesLine {
                        offset_m: finite(offset_m),
                        l2_m: finite(l2_m),
                    }
                }
                UnreachableReason::Singular => UnreachableReason::Singular,
            },
        },
        Reachability::OutsideWorkingRange { joint, phi_rad } => Reachability::OutsideWorkingRange {
            joint,
            phi_rad: finite(phi_rad),
        },
        Reachability::NearEndStop {
            joint,
            length_m,
            stop_m,
        } => Reachability::NearEndStop {
            joint,
            length_m: finite(length_m),
            stop_m: finite(stop_m),
        },
        Reachability::BranchPointAhead { arm_along_line_m } => Reachability::BranchPointAhead {
            arm_along_line_m: finite(arm_along_line_m),
        },
        other => other,
    }
}
