//! Planar rigid-body dynamics of the boom–arm–piler chain in relative joint coordinates.
//!
//! Equations of motion in Kane's form: M(φ)·φ̈ = Q − Σᵢ mᵢ·Jᵢᵀ·a_bias,i, with M = Σ mᵢJᵢᵀJᵢ +
//! Iᵢ·jωᵀjω, Jᵢ the Jacobian of body i's centre of mass, a_bias its centripetal acceleration
//! and Q the generalised forces (gravity, cylinders, pin friction, soil). The piler body
//! includes the gripped pile (a slender rod on the pile axis).

use nalgebra::{Matrix3, Vector2, Vector3};

use super::geometry::{Body, Posture};
use super::params::PlantParams;

/// Mass properties of one body in its own frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBody {
    /// Which body.
    pub body: Body,
    /// Mass.
    pub mass_kg: f64,
    /// Centre of mass in the body frame.
    pub com_m: Vector2<f64>,
    /// Inertia about the centre of mass.
    pub inertia_kg_m2: f64,
}

/// Combines two mass properties in the same frame (parallel-axis theorem).
fn combine(a: RigidBody, b_mass_kg: f64, b_com_m: Vector2<f64>, b_inertia_kg_m2: f64) -> RigidBody {
    let m = a.mass_kg + b_mass_kg;
    if m <= 0.0 {
        return a;
    }
    let com = (a.com_m * a.mass_kg + b_com_m * b_mass_kg) / m;
    let inertia = a.inertia_kg_m2
        + a.mass_kg * (a.com_m - com).norm_squared()
        + b_inertia_kg_m2
        + b_mass_kg * (b_com_m - com).norm_squared();
    RigidBody {
        body: a.body,
        mass_kg: m,
        com_m: com,
        inertia_kg_m2: inertia,
    }
}

/// Mass model of the three bodies (boom, arm, piler with pile) and gravity.
#[derive(Debug, Clone, PartialEq)]
pub struct MassModel {
    /// Boom, arm, piler+pile.
    pub bodies: [RigidBody; 3],
    /// Gravitational acceleration.
    pub gravity_m_per_s2: f64,
}

impl MassModel {
    /// Builds the model; the pile is merged into the piler body.
    pub fn new(p: &PlantParams) -> Self {
        let rb = |body, m: &super::params::BodyMass| RigidBody {
            body,
            mass_kg: m.mass_kg,
            com_m: Vector2::new(m.com_m[0], m.com_m[1]),
            inertia_kg_m2: m.inertia_kg_m2,
        };
        let pile = &p.pile;
        let pile_mass = pile.mass_per_length_kg_per_m * pile.length_m;
        // In the piler frame the pile axis into the ground is −y; the pile's middle lies
        // (length/2 − above_clamp) below the clamp.
        let clamp = Vector2::new(pile.clamp_offset_m[0], pile.clamp_offset_m[1]);
        let pile_com = clamp + Vector2::new(0.0, -(0.5 * pile.length_m - pile.above_clamp_m));
        let pile_inertia = pile_mass * pile.length_m * pile.length_m / 12.0;
        let piler = combine(
            rb(Body::Piler, &p.bodies.piler),
            pile_mass,
            pile_com,
            pile_inertia,
        );
        Self {
            bodies: [
                rb(Body::Boom, &p.bodies.boom),
                rb(Body::Arm, &p.bodies.arm),
                piler,
            ],
            gravity_m_per_s2: p.geometry.gravity_m_per_s2,
        }
    }

    /// Mass matrix M(φ).
    pub fn mass_matrix(&self, posture: &Posture) -> Matrix3<f64> {
        let mut m = Matrix3::zeros();
        for b in &self.bodies {
            let c = posture.point(b.body, b.com_m);
            let j = posture.jacobian(b.body, c);
            let jw = angular_jacobian(b.body);
            m += b.mass_kg * j.transpose() * j + b.inertia_kg_m2 * jw * jw.transpose();
        }
        m
    }

    /// Gravity minus the velocity-product (centripetal/Coriolis) terms, as generalised forces.
    pub fn gravity_and_bias(&self, posture: &Posture, phi_dot: &Vector3<f64>) -> Vector3<f64> {
        let mut q = Vector3::zeros();
        let g = Vector2::new(0.0, -self.gravity_m_per_s2);
        for b in &self.bodies {
            let c = posture.point(b.body, b.com_m);
            let j = posture.jacobian(b.body, c);
            let a = posture.bias_acceleration(b.body, c, phi_dot);
            q += j.transpose() * (b.mass_kg * (g - a));
        }
        q
    }

    /// Gravity alone as generalised forces (for the static initial state).
    pub fn gravity(&self, posture: &Posture) -> Vector3<f64> {
        self.gravity_and_bias(posture, &Vector3::zeros())
    }

    /// Kinetic energy ½·φ̇ᵀMφ̇.
    pub fn kinetic_energy_j(&self, posture: &Posture, phi_dot: &Vector3<f64>) -> f64 {
        0.5 * phi_dot.dot(&(self.mass_matrix(posture) * phi_dot))
    }

    /// Gravitational potential energy relative to y = 0.
    pub fn potential_energy_j(&self, posture: &Posture) -> f64 {
        self.bodies
            .iter()
            .map(|b| b.mass_kg * self.gravity_m_per_s2 * posture.point(b.body, b.com_m).y)
            .sum()
    }
}

/// ∂ω/∂φ of a body: the absolute rotation is the sum of the relative angles up to it.
pub fn angular_jacobian(body: Body) -> Vector3<f64> {
    match body {
        Body::Boom => Vector3::new(1.0, 0.0, 0.0),
        Body::Arm => Vector3::new(1.0, 1.0, 0.0),
        Body::Piler => Vector3::new(1.0, 1.0, 1.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::PlantParams;

    /// Lagrange check: with no forces except gravity, the computed φ̈ must conserve
    /// T + V along a short trajectory integrated finely (RK4).
    #[test]
    fn free_chain_conserves_energy() {
        let p = PlantParams::default();
        let m = MassModel::new(&p);
        let f = |q: &Vector3<f64>, qd: &Vector3<f64>| -> Vector3<f64> {
            let post = Posture::new(&p.geometry, *q);
            let mm = m.mass_matrix(&post);
            mm.try_inverse().unwrap() * m.gravity_and_bias(&post, qd)
        };
        let mut q = Vector3::new(0.9, -1.7, 0.8);
        let mut qd = Vector3::new(0.3, -0.5, 0.7);
        let energy = |q: &Vector3<f64>, qd: &Vector3<f64>| {
            let post = Posture::new(&p.geometry, *q);
            m.kinetic_energy_j(&post, qd) + m.potential_energy_j(&post)
        };
        let e0 = energy(&q, &qd);
        let h = 1e-4;
        for _ in 0..10_000 {
            let k1q = qd;
            let k1v = f(&q, &qd);
            let k2q = qd + 0.5 * h * k1v;
            let k2v = f(&(q + 0.5 * h * k1q), &k2q);
            let k3q = qd + 0.5 * h * k2v;
            let k3v = f(&(q + 0.5 * h * k2q), &k3q);
            let k4q = qd + h * k3v;
            let k4v = f(&(q + h * k3q), &k4q);
            q += h / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q);
            qd += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        }
        let e1 = energy(&q, &qd);
        assert!((e1 - e0).abs() < 1e-6 * e0.abs().max(1.0), "{e0} -> {e1}");
    }

    #[test]
    fn pile_merges_into_piler() {
        let p = PlantParams::default();
        let m = MassModel::new(&p);
        let total = p.bodies.piler.mass_kg + 86.0 * 5.0;
        assert!((m.bodies[2].mass_kg - total).abs() < 1e-9);
    }
}
