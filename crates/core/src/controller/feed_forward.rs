//! Velocity feed-forward (beyond the paper): the feed velocity through the inverse Jacobian,
//! ∂z/∂φ (eq 9), the cylinder areas and the inverted valve law (eqs 3, 4), for both laws.

use nalgebra::Vector2;

use crate::geometry::LineSolution;
use crate::hydraulics::{Cylinder, Valve};
use crate::joint::JointTransform;

use super::Controller;
use super::guard::finite;

impl Controller {
    /// Feed-forward spool fractions (joint sense) for a target velocity along the line.
    pub(super) fn feed_forward(
        &self,
        sol: &LineSolution,
        theta_d_rad: f64,
        v_m_per_s: Vector2<f64>,
    ) -> [f64; 3] {
        let Ok((w1, w2)) = self.linkage.abs_rates_rad_per_s(sol.angles, v_m_per_s) else {
            return [0.0; 3];
        };
        // θ1 = φ1, θ2 = −(φ1 + φ2), θ = φ1 + φ2 + φ3 held constant.
        let phi_dot = [w1, -w2 - w1, w2];
        let phi = Self::relative_setpoints(sol.angles, theta_d_rad);
        let mut ff = [0.0; 3];
        for (k, slot) in ff.iter_mut().enumerate() {
            if let (Some(t), Some(c), Some(v), Some(&w), Some(&p)) = (
                self.joints.get(k),
                self.cylinders.get(k),
                self.valves.get(k),
                phi_dot.get(k),
                phi.get(k),
            ) {
                let z_dot = t.dz_dphi_m_per_rad(p) * w;
                let q = c.meter_in_flow_m3_per_s(z_dot);
                *slot = finite(w.signum() * v.fraction_for_flow(q, z_dot > 0.0));
            }
        }
        ff
    }

    /// Feed-forward of the actuator-space followers: the boom rate the operator's spool
    /// command gives (valve flow law at the nominal drop, cylinder area, ∂z/∂φ1), carried to
    /// the arm by dφ2^d/dφ1 (eq 7 differentiated) and to the tilt by eq 8 (θ constant), then
    /// to cylinder speeds and spool fractions. Returns the arm and tilt shares in cylinder
    /// (extend-positive) sense.
    pub(super) fn follower_feed_forward(
        &self,
        u_boom: f64,
        phi1_rad: f64,
        dphi2_dphi1: f64,
        phi_d_rad: [f64; 2],
    ) -> [f64; 2] {
        let [j1, j2, j3] = &self.joints;
        let [c1, c2, c3] = &self.cylinders;
        let [v1, v2, v3] = &self.valves;
        let extend = u_boom * j1.extend_sign() > 0.0;
        let z1_dot =
            c1.speed_for_flow_m_per_s(v1.flow_for_fraction_m3_per_s(u_boom, extend), extend);
        let dz1 = j1.dz_dphi_m_per_rad(phi1_rad);
        if dz1.abs() < f64::EPSILON {
            return [0.0; 2];
        }
        let phi1_dot = z1_dot / dz1;
        let phi2_dot = dphi2_dphi1 * phi1_dot;
        let phi3_dot = -phi1_dot - phi2_dot;
        let [phi2_d, phi3_d] = phi_d_rad;
        let share = |t: &JointTransform, c: &Cylinder, v: &Valve, phi: f64, w: f64| {
            let z_dot = t.dz_dphi_m_per_rad(phi) * w;
            let q = c.meter_in_flow_m3_per_s(z_dot);
            finite(z_dot.signum() * v.fraction_for_flow(q, z_dot > 0.0))
        };
        [
            share(j2, c2, v2, phi2_d, phi2_dot),
            share(j3, c3, v3, phi3_d, phi3_dot),
        ]
    }
}
