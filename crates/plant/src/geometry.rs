//! Machine geometry: forward kinematics of boom, arm and piler, cylinder lengths and moment
//! arms from pin positions, and point Jacobians.
//!
//! Conventions (kinematics notes §a): world frame at the boom foot pin, x forward, y up,
//! angles CCW. φ1 is the boom axis from +x, φ2 the arm relative to the boom, φ3 the piler
//! relative to the arm; θ = φ1+φ2+φ3 is the pile normal and the pile axis into the ground
//! is E(θ) = (sin θ, −cos θ). The plant computes all of this itself (it is the physical
//! truth and must not share code with the controller it tests).

use nalgebra::{Matrix2x3, Vector2, Vector3};

use super::params::{CylinderParams, GeometryParams, PileParams};

/// Unit vector at angle `a_rad` from +x.
pub fn unit(a_rad: f64) -> Vector2<f64> {
    Vector2::new(a_rad.cos(), a_rad.sin())
}

/// `v` turned by +90°.
pub fn perp(v: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-v.y, v.x)
}

/// `v` turned by `a_rad`.
pub fn rotate(v: Vector2<f64>, a_rad: f64) -> Vector2<f64> {
    let (s, c) = a_rad.sin_cos();
    Vector2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

/// Pile axis direction into the ground for pile normal θ: E(θ) = (sin θ, −cos θ).
pub fn pile_axis(theta_rad: f64) -> Vector2<f64> {
    Vector2::new(theta_rad.sin(), -theta_rad.cos())
}

/// Positions of the joints and absolute link angles for one posture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Posture {
    /// Relative joint angles φ1, φ2, φ3.
    pub phi_rad: Vector3<f64>,
    /// Absolute angles of boom (φ1), arm (φ1+φ2) and piler normal (θ).
    pub abs_rad: Vector3<f64>,
    /// Boom/arm pin.
    pub elbow_m: Vector2<f64>,
    /// Boom end P (arm/piler pin).
    pub p_m: Vector2<f64>,
}

impl Posture {
    /// Forward kinematics of the boom and arm chain.
    pub fn new(geo: &GeometryParams, phi_rad: Vector3<f64>) -> Self {
        let a1 = phi_rad.x;
        let a2 = a1 + phi_rad.y;
        let a3 = a2 + phi_rad.z;
        let elbow_m = geo.boom_length_m * unit(a1);
        let p_m = elbow_m + geo.arm_length_m * unit(a2);
        Self {
            phi_rad,
            abs_rad: Vector3::new(a1, a2, a3),
            elbow_m,
            p_m,
        }
    }

    /// Pile normal angle θ.
    pub fn theta_rad(&self) -> f64 {
        self.abs_rad.z
    }

    /// Origin of body `i` (0 boom foot, 1 elbow, 2 P).
    fn origin(&self, body: Body) -> Vector2<f64> {
        match body {
            Body::Boom => Vector2::zeros(),
            Body::Arm => self.elbow_m,
            Body::Piler => self.p_m,
        }
    }

    /// Absolute angle of body `i`'s reference axis.
    fn angle(&self, body: Body) -> f64 {
        match body {
            Body::Boom => self.abs_rad.x,
            Body::Arm => self.abs_rad.y,
            Body::Piler => self.abs_rad.z,
        }
    }

    /// World position of a point given in the frame of `body`.
    pub fn point(&self, body: Body, local_m: Vector2<f64>) -> Vector2<f64> {
        self.origin(body) + rotate(local_m, self.angle(body))
    }

    /// Jacobian ∂p/∂φ of a world point `p_m` fixed to `body` (columns for φ1, φ2, φ3).
    pub fn jacobian(&self, body: Body, p_m: Vector2<f64>) -> Matrix2x3<f64> {
        let c1 = perp(p_m);
        let c2 = if body == Body::Boom {
            Vector2::zeros()
        } else {
            perp(p_m - self.elbow_m)
        };
        let c3 = if body == Body::Piler {
            perp(p_m - self.p_m)
        } else {
            Vector2::zeros()
        };
        Matrix2x3::from_columns(&[c1, c2, c3])
    }

    /// Centripetal acceleration of a world point fixed to `body` (the part of p̈ that does not
    /// depend on φ̈): −Σ α̇_k²·segment_k along the chain from the boom foot.
    pub fn bias_acceleration(
        &self,
        body: Body,
        p_m: Vector2<f64>,
        phi_dot: &Vector3<f64>,
    ) -> Vector2<f64> {
        let w1 = phi_dot.x;
        let w2 = w1 + phi_dot.y;
        let w3 = w2 + phi_dot.z;
        match body {
            Body::Boom => -w1 * w1 * p_m,
            Body::Arm => -w1 * w1 * self.elbow_m - w2 * w2 * (p_m - self.elbow_m),
            Body::Piler => {
                -w1 * w1 * self.elbow_m
                    - w2 * w2 * (self.p_m - self.elbow_m)
                    - w3 * w3 * (p_m - self.p_m)
            }
        }
    }
}

/// The three moving bodies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Body {
    /// Boom (joint 1 to the turret).
    Boom,
    /// Arm (joint 2 to the boom).
    Arm,
    /// Piler with the gripped pile (joint 3 to the arm).
    Piler,
}

/// Length and moment arm of a cylinder at one joint angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CylinderKinematics {
    /// Pin-to-pin length z.
    pub length_m: f64,
    /// dz/dφ of the joint: the cylinder force times this is the joint torque.
    pub moment_arm_m: f64,
}

/// Cylinder pin geometry of one joint (pin A on the proximal, pin B on the distal element).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CylinderPins {
    /// Pin A in the proximal frame, from the joint.
    pub a_m: Vector2<f64>,
    /// Pin B in the distal frame, from the joint.
    pub b_m: Vector2<f64>,
}

impl CylinderPins {
    /// Pins from the cylinder's parameter table.
    pub fn from_params(c: &CylinderParams) -> Self {
        Self {
            a_m: Vector2::new(c.pin_a_m[0], c.pin_a_m[1]),
            b_m: Vector2::new(c.pin_b_m[0], c.pin_b_m[1]),
        }
    }

    /// Length and moment arm at relative joint angle `phi_rad` (eq 9, computed directly from
    /// the pins: the distal frame is the proximal one turned by φ).
    pub fn kinematics(&self, phi_rad: f64) -> CylinderKinematics {
        let b = rotate(self.b_m, phi_rad);
        let w = b - self.a_m;
        let length_m = w.norm();
        let moment_arm_m = if length_m > 0.0 {
            w.dot(&perp(b)) / length_m
        } else {
            0.0
        };
        CylinderKinematics {
            length_m,
            moment_arm_m,
        }
    }
}

/// Pile points in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PilePoints {
    /// Clamp point on the pile axis.
    pub clamp_m: Vector2<f64>,
    /// Pile tip (toe).
    pub tip_m: Vector2<f64>,
    /// Pile axis into the ground E(θ).
    pub axis: Vector2<f64>,
}

/// Clamp and tip of the pile for a posture.
pub fn pile_points(pile: &PileParams, posture: &Posture) -> PilePoints {
    let clamp_m = posture.point(
        Body::Piler,
        Vector2::new(pile.clamp_offset_m[0], pile.clamp_offset_m[1]),
    );
    let axis = pile_axis(posture.theta_rad());
    let tip_m = clamp_m + (pile.length_m - pile.above_clamp_m) * axis;
    PilePoints {
        clamp_m,
        tip_m,
        axis,
    }
}

/// Elbow-up inverse kinematics of boom and arm for boom end `p_m`; `None` if out of reach.
/// Returns (φ1, φ2).
pub fn boom_arm_inverse(geo: &GeometryParams, p_m: Vector2<f64>) -> Option<(f64, f64)> {
    let rho = p_m.norm();
    let (l1, l2) = (geo.boom_length_m, geo.arm_length_m);
    if rho <= 0.0 {
        return None;
    }
    let cos_kappa = (rho * rho + l1 * l1 - l2 * l2) / (2.0 * l1 * rho);
    if !cos_kappa.is_finite() || cos_kappa.abs() > 1.0 {
        return None;
    }
    // Elbow up: the boom lies κ CCW of the direction to P.
    let phi1 = p_m.y.atan2(p_m.x) + cos_kappa.acos();
    let elbow = l1 * unit(phi1);
    let arm = p_m - elbow;
    let phi2 = wrap(arm.y.atan2(arm.x) - phi1);
    Some((phi1, phi2))
}

/// Wraps an angle to [−π, π].
pub fn wrap(a_rad: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let r = (a_rad + std::f64::consts::PI).rem_euclid(two_pi) - std::f64::consts::PI;
    if r.is_finite() { r } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::PlantParams;

    #[test]
    fn notes_cylinder_ranges_match() {
        // Kinematics notes §a: boom z 1.967…3.465 m over φ1 −25…60°, arm 1.890…3.324 over
        // φ2 −160…−30°, tilt 1.533…2.529 over φ3 −20…150° (ordered extremes over the range).
        let p = PlantParams::default();
        let cases = [
            (&p.cylinders.boom, -25.0_f64, 60.0_f64, 1.967, 3.465),
            (&p.cylinders.arm, -160.0, -30.0, 1.890, 3.324),
            (&p.cylinders.tilt, -20.0, 150.0, 1.533, 2.529),
        ];
        for (c, lo, hi, zmin, zmax) in cases {
            let pins = CylinderPins::from_params(c);
            let mut mn = f64::MAX;
            let mut mx = f64::MIN;
            for k in 0..=1000 {
                let phi = (lo + (hi - lo) * f64::from(k) / 1000.0).to_radians();
                let z = pins.kinematics(phi).length_m;
                mn = mn.min(z);
                mx = mx.max(z);
            }
            assert!((mn - zmin).abs() < 2e-3, "zmin {mn} vs {zmin}");
            assert!((mx - zmax).abs() < 2e-3, "zmax {mx} vs {zmax}");
        }
    }

    #[test]
    fn moment_arm_is_derivative_of_length() {
        let p = PlantParams::default();
        for c in [&p.cylinders.boom, &p.cylinders.arm, &p.cylinders.tilt] {
            let pins = CylinderPins::from_params(c);
            for k in -10..10 {
                let phi = f64::from(k) * 0.15;
                let h = 1e-6;
                let num = (pins.kinematics(phi + h).length_m - pins.kinematics(phi - h).length_m)
                    / (2.0 * h);
                assert!((num - pins.kinematics(phi).moment_arm_m).abs() < 1e-7);
            }
        }
    }

    #[test]
    fn inverse_round_trip_and_elbow_up() {
        let p = PlantParams::default();
        let target = Vector2::new(5.5, 2.5);
        let (phi1, phi2) = boom_arm_inverse(&p.geometry, target).unwrap();
        let post = Posture::new(&p.geometry, Vector3::new(phi1, phi2, 0.0));
        assert!((post.p_m - target).norm() < 1e-12);
        // Elbow above P and φ2 in the piling range of the notes (−95…−117°, loosely).
        assert!(post.elbow_m.y > target.y);
        assert!(
            (-120.0..-90.0).contains(&phi2.to_degrees()),
            "{}",
            phi2.to_degrees()
        );
        assert!(boom_arm_inverse(&p.geometry, Vector2::new(9.0, 0.0)).is_none());
    }

    #[test]
    fn jacobian_matches_finite_difference() {
        let p = PlantParams::default();
        let q = Vector3::new(0.9, -1.7, 0.8);
        let local = Vector2::new(0.3, -2.0);
        let post = Posture::new(&p.geometry, q);
        let j = post.jacobian(Body::Piler, post.point(Body::Piler, local));
        for col in 0..3 {
            let mut dq = Vector3::zeros();
            dq[col] = 1e-6;
            let a = Posture::new(&p.geometry, q + dq).point(Body::Piler, local);
            let b = Posture::new(&p.geometry, q - dq).point(Body::Piler, local);
            let num = (a - b) / 2e-6;
            assert!((num - j.column(col)).norm() < 1e-6);
        }
    }
}
