//! Cylinder joints: the map between a joint's relative angle φ and the pin-to-pin length z of
//! the cylinder that drives it (eq 9, and the corrected eq 10 of the kinematics notes).
//!
//! Conventions (notes §a): the joint J is the origin; pin A is fixed on the proximal element,
//! pin B on the distal element, whose frame is the proximal frame turned by φ. With
//! γ = atan2(A) − atan2(B), the unsigned pin angle AJB equals σ·(γ − φ) and must stay inside
//! (0, π) over the working range; σ = −1 covers mirrored pins (the boom cylinder under the boom).
//!
//! The piler tilt joint is a direct-acting cylinder for now. [`JointTransform`] is the one type
//! the rest of the core uses, so a bucket four-bar linkage can be added as a further variant.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Relative tolerance by which a rounding overshoot of an arccos argument is clamped to ±1.
const ACOS_CLAMP_TOL: f64 = 1e-12;

/// Which way the pin triangle is oriented over the working range (σ of the notes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PinSide {
    /// σ = +1: the pin angle AJB is γ − φ (the paper's configuration).
    Positive,
    /// σ = −1: the pin angle AJB is φ − γ (mirrored pins).
    Negative,
}

impl PinSide {
    /// The sign σ as a float (+1.0 or −1.0).
    ///
    /// ```
    /// use sheetpiler_core::joint::PinSide;
    /// assert_eq!(PinSide::Negative.sigma(), -1.0);
    /// ```
    #[must_use]
    pub fn sigma(self) -> f64 {
        match self {
            Self::Positive => 1.0,
            Self::Negative => -1.0,
        }
    }
}

/// Why a joint could not be built or a transform could not be evaluated.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum JointError {
    /// A pin lies on the joint axis (|JA| or |JB| is zero) or is not finite.
    #[error("pin {pin} is degenerate (at the joint or not finite): |{pin}| = {radius_m} m")]
    DegeneratePin {
        /// `'A'` or `'B'`.
        pin: char,
        /// Distance of the pin from the joint, m.
        radius_m: f64,
    },
    /// The working range is empty, reversed or not finite.
    #[error("working range [{phi_min_rad}, {phi_max_rad}] rad is empty or not finite")]
    BadRange {
        /// Lower end, rad.
        phi_min_rad: f64,
        /// Upper end, rad.
        phi_max_rad: f64,
    },
    /// The pin angle AJB leaves (0, π) somewhere in the working range, so the cylinder would
    /// pass through a dead centre and z would not determine φ.
    #[error(
        "pin angle leaves (0, 180) deg in the working range: {pin_angle_min_deg:.3}..{pin_angle_max_deg:.3} deg"
    )]
    PinAngleOutOfRange {
        /// Smallest pin angle over the range, degrees.
        pin_angle_min_deg: f64,
        /// Largest pin angle over the range, degrees.
        pin_angle_max_deg: f64,
    },
    /// The input value is NaN or infinite.
    #[error("input is not finite")]
    NonFinite,
    /// The length cannot be produced by this pin geometry: z ∉ [|s1 − r2|, s1 + r2].
    #[error("cylinder length {z_m} m is outside the geometric domain [{min_m}, {max_m}] m")]
    LengthOutOfDomain {
        /// The length asked for, m.
        z_m: f64,
        /// Shortest possible pin distance, m.
        min_m: f64,
        /// Longest possible pin distance, m.
        max_m: f64,
    },
}

/// A revolute joint driven by a linear cylinder between pin A (proximal) and pin B (distal).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CylinderJoint {
    s1_m: f64,
    r2_m: f64,
    gamma_rad: f64,
    sigma: f64,
    phi_min_rad: f64,
    phi_max_rad: f64,
}

impl CylinderJoint {
    /// Builds the joint from pin A (proximal frame) and pin B (distal frame), both in metres
    /// relative to the joint axis, and the working range in radians. With `side = None`, σ is
    /// chosen from the middle of the range. Fails when the pin angle leaves (0, π) over the
    /// range.
    ///
    /// ```
    /// use sheetpiler_core::joint::CylinderJoint;
    /// // The notes' boom cylinder: mirrored pins, σ = −1 found automatically.
    /// let boom = CylinderJoint::from_pins_m(
    ///     [0.40, -1.05], [2.70, -0.25], None, (-25f64).to_radians(), 60f64.to_radians()).unwrap();
    /// assert_eq!(boom.sigma(), -1.0);
    /// ```
    pub fn from_pins_m(
        pin_a_m: [f64; 2],
        pin_b_m: [f64; 2],
        side: Option<PinSide>,
        phi_min_rad: f64,
        phi_max_rad: f64,
    ) -> Result<Self, JointError> {
        let [ax, ay] = pin_a_m;
        let [bx, by] = pin_b_m;
        let s1_m = ax.hypot(ay);
        let r2_m = bx.hypot(by);
        for (pin, radius_m) in [('A', s1_m), ('B', r2_m)] {
            if !radius_m.is_finite() || radius_m <= 0.0 {
                return Err(JointError::DegeneratePin { pin, radius_m });
            }
        }
        if !(phi_min_rad.is_finite() && phi_max_rad.is_finite() && phi_min_rad < phi_max_rad) {
            return Err(JointError::BadRange {
                phi_min_rad,
                phi_max_rad,
            });
        }
        let gamma_rad = ay.atan2(ax) - by.atan2(bx);
        let sigma = match side {
            Some(s) => s.sigma(),
            None => {
                let mid = 0.5 * (phi_min_rad + phi_max_rad);
                if (gamma_rad - mid).sin() >= 0.0 {
                    1.0
                } else {
                    -1.0
                }
            }
        };
        // The pin angle σ(γ − φ) is linear in φ, so checking the two ends covers the range;
        // wrap it once so that γ's 2π ambiguity does not matter.
        let at_min = crate::geometry::wrap_angle_rad(sigma * (gamma_rad - phi_min_rad));
        let at_max = at_min - sigma * (phi_max_rad - phi_min_rad);
        let (lo, hi) = if at_min < at_max {
            (at_min, at_max)
        } else {
            (at_max, at_min)
        };
        if !(lo > 0.0 && hi < PI) {
            return Err(JointError::PinAngleOutOfRange {
                pin_angle_min_deg: lo.to_degrees(),
                pin_angle_max_deg: hi.to_degrees(),
            });
        }
        // Store γ so that σ(γ − φ_min) is exactly the wrapped value checked above.
        let gamma_rad = phi_min_rad + sigma * at_min;
        Ok(Self {
            s1_m,
            r2_m,
            gamma_rad,
            sigma,
            phi_min_rad,
            phi_max_rad,
        })
    }

    /// Builds the joint from the paper's triangle sides (notes §b.7): triangle 1 (l1, s1, r1)
    /// on the proximal element with side l1 along the reference axis *behind* J, triangle 2
    /// (l2, r2, s2) on the distal element with side l2 along the distal axis *ahead* of J; each
    /// `*_up` flag says whether the pin lies on the CCW (+y) side of its axis. Lengths in m,
    /// range in rad.
    ///
    /// ```
    /// use sheetpiler_core::joint::CylinderJoint;
    /// // Pin A at (-3, 4) (5 m from J, 3 m behind it), pin B at (3, 4): a 3-4-5 layout.
    /// let j = CylinderJoint::from_triangle_sides_m(
    ///     [6.0, 5.0, 5.0], true, [6.0, 5.0, 5.0], true, None, -1.0, 0.5).unwrap();
    /// // At φ = 0 the pins are 6 m apart.
    /// assert!((j.length_m(0.0).unwrap() - 6.0).abs() < 1e-12);
    /// ```
    pub fn from_triangle_sides_m(
        proximal_l_s_r_m: [f64; 3],
        pin_a_up: bool,
        distal_l_r_s_m: [f64; 3],
        pin_b_up: bool,
        side: Option<PinSide>,
        phi_min_rad: f64,
        phi_max_rad: f64,
    ) -> Result<Self, JointError> {
        let [l1, s1, r1] = proximal_l_s_r_m;
        let [l2, r2, s2] = distal_l_r_s_m;
        // x: projection on the base from J; y: triangle height (corrected y_i = √(s² − x²)).
        let apex = |base: f64, from_j: f64, other: f64, pin: char| {
            let x = (from_j * from_j + base * base - other * other) / (2.0 * base);
            let h2 = from_j * from_j - x * x;
            if base.is_finite() && base > 0.0 && h2.is_finite() && h2 >= 0.0 {
                Ok((x, h2.sqrt()))
            } else {
                Err(JointError::DegeneratePin {
                    pin,
                    radius_m: from_j,
                })
            }
        };
        let (xa, ya) = apex(l1, s1, r1, 'A')?;
        let (xb, yb) = apex(l2, r2, s2, 'B')?;
        let pin_a = [-xa, if pin_a_up { ya } else { -ya }];
        let pin_b = [xb, if pin_b_up { yb } else { -yb }];
        Self::from_pins_m(pin_a, pin_b, side, phi_min_rad, phi_max_rad)
    }

    /// σ = ±1, the orientation of the pin triangle over the working range.
    ///
    /// ```
    /// # use sheetpiler_core::joint::CylinderJoint;
    /// let j = CylinderJoint::from_pins_m([-2.0, 0.35], [0.483, 0.129], None, -0.3, 2.6).unwrap();
    /// assert_eq!(j.sigma(), 1.0);
    /// ```
    #[must_use]
    pub fn sigma(&self) -> f64 {
        self.sigma
    }

    /// The working range (φ_min, φ_max) in radians.
    ///
    /// ```
    /// # use sheetpiler_core::joint::CylinderJoint;
    /// let j = CylinderJoint::from_pins_m([-2.0, 0.35], [0.483, 0.129], None, -0.3, 2.6).unwrap();
    /// assert_eq!(j.range_rad(), (-0.3, 2.6));
    /// ```
    #[must_use]
    pub fn range_rad(&self) -> (f64, f64) {
        (self.phi_min_rad, self.phi_max_rad)
    }

    /// Cylinder length for a joint angle (eq 9): z² = s1² + r2² − 2·s1·r2·cos(γ − φ). Valid
    /// for any finite φ; the working range is not enforced here.
    ///
    /// ```
    /// # use sheetpiler_core::joint::CylinderJoint;
    /// let boom = CylinderJoint::from_pins_m(
    ///     [0.40, -1.05], [2.70, -0.25], None, (-25f64).to_radians(), 60f64.to_radians()).unwrap();
    /// // Notes: z = 1.967 m at φ1 = −25°.
    /// let z_m = boom.length_m((-25f64).to_radians()).unwrap();
    /// assert!((z_m - 1.967).abs() < 5e-4);
    /// ```
    pub fn length_m(&self, phi_rad: f64) -> Result<f64, JointError> {
        if !phi_rad.is_finite() {
            return Err(JointError::NonFinite);
        }
        let (s1, r2) = (self.s1_m, self.r2_m);
        let z2 = s1 * s1 + r2 * r2 - 2.0 * s1 * r2 * (self.gamma_rad - phi_rad).cos();
        Ok(z2.max(0.0).sqrt())
    }

    /// Joint angle for a cylinder length (corrected eq 10):
    /// φ = γ − σ·arccos((s1² + r2² − z²)/(2·s1·r2)). Lengths outside the geometric domain
    /// are an error, not NaN.
    ///
    /// ```
    /// # use sheetpiler_core::joint::CylinderJoint;
    /// let boom = CylinderJoint::from_pins_m(
    ///     [0.40, -1.05], [2.70, -0.25], None, (-25f64).to_radians(), 60f64.to_radians()).unwrap();
    /// let phi_rad = 0.5;
    /// let back_rad = boom.angle_rad(boom.length_m(phi_rad).unwrap()).unwrap();
    /// assert!((back_rad - phi_rad).abs() < 1e-12);
    /// assert!(boom.angle_rad(10.0).is_err());
    /// ```
    pub fn angle_rad(&self, z_m: f64) -> Result<f64, JointError> {
        if !z_m.is_finite() {
            return Err(JointError::NonFinite);
        }
        let (s1, r2) = (self.s1_m, self.r2_m);
        let arg = (s1 * s1 + r2 * r2 - z_m * z_m) / (2.0 * s1 * r2);
        if arg.abs() > 1.0 + ACOS_CLAMP_TOL {
            return Err(JointError::LengthOutOfDomain {
                z_m,
                min_m: (s1 - r2).abs(),
                max_m: s1 + r2,
            });
        }
        Ok(self.gamma_rad - self.sigma * arg.clamp(-1.0, 1.0).acos())
    }

    /// ∂z/∂φ in m/rad at φ (derivative of eq 9): −s1·r2·sin(γ − φ)/z. Its sign is −σ over the
    /// working range. Returns 0.0 for a non-finite angle or a zero length.
    ///
    /// ```
    /// # use sheetpiler_core::joint::CylinderJoint;
    /// let arm = CylinderJoint::from_pins_m([-2.45, 0.80], [-0.776, 0.194], None,
    ///     (-160f64).to_radians(), (-30f64).to_radians()).unwrap();
    /// // Extending the arm cylinder brings the arm in (φ2 decreases).
    /// assert!(arm.dz_dphi_m_per_rad((-100f64).to_radians()) < 0.0);
    /// ```
    #[must_use]
    pub fn dz_dphi_m_per_rad(&self, phi_rad: f64) -> f64 {
        match self.length_m(phi_rad) {
            Ok(z) if z > 0.0 => -self.s1_m * self.r2_m * (self.gamma_rad - phi_rad).sin() / z,
            _ => 0.0,
        }
    }
}

/// The angle ↔ length transform of one joint. Only the direct cylinder exists today; a bucket
/// four-bar linkage for the piler tilt would be a further variant with the same methods.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointTransform {
    /// A cylinder acting directly between the two elements of the joint.
    Direct(CylinderJoint),
}

impl JointTransform {
    /// Cylinder length in m for a joint angle in rad (eq 9 for a direct cylinder).
    ///
    /// ```
    /// # use sheetpiler_core::joint::{CylinderJoint, JointTransform};
    /// let j = JointTransform::Direct(CylinderJoint::from_pins_m(
    ///     [-2.0, 0.35], [0.483, 0.129], None, -0.3, 2.6).unwrap());
    /// assert!(j.length_m(1.0).unwrap() > 1.5);
    /// ```
    pub fn length_m(&self, phi_rad: f64) -> Result<f64, JointError> {
        match self {
            Self::Direct(c) => c.length_m(phi_rad),
        }
    }

    /// Joint angle in rad for a cylinder length in m (corrected eq 10 for a direct cylinder).
    ///
    /// ```
    /// # use sheetpiler_core::joint::{CylinderJoint, JointTransform};
    /// let j = JointTransform::Direct(CylinderJoint::from_pins_m(
    ///     [-2.0, 0.35], [0.483, 0.129], None, -0.3, 2.6).unwrap());
    /// let z_m = j.length_m(1.0).unwrap();
    /// assert!((j.angle_rad(z_m).unwrap() - 1.0).abs() < 1e-12);
    /// ```
    pub fn angle_rad(&self, z_m: f64) -> Result<f64, JointError> {
        match self {
            Self::Direct(c) => c.angle_rad(z_m),
        }
    }

    /// ∂z/∂φ in m/rad at a joint angle in rad.
    ///
    /// ```
    /// # use sheetpiler_core::joint::{CylinderJoint, JointTransform};
    /// let j = JointTransform::Direct(CylinderJoint::from_pins_m(
    ///     [-2.0, 0.35], [0.483, 0.129], None, -0.3, 2.6).unwrap());
    /// assert!(j.dz_dphi_m_per_rad(1.0) < 0.0);
    /// ```
    #[must_use]
    pub fn dz_dphi_m_per_rad(&self, phi_rad: f64) -> f64 {
        match self {
            Self::Direct(c) => c.dz_dphi_m_per_rad(phi_rad),
        }
    }

    /// The working range (φ_min, φ_max) in rad.
    ///
    /// ```
    /// # use sheetpiler_core::joint::{CylinderJoint, JointTransform};
    /// let j = JointTransform::Direct(CylinderJoint::from_pins_m(
    ///     [-2.0, 0.35], [0.483, 0.129], None, -0.3, 2.6).unwrap());
    /// assert_eq!(j.range_rad().1, 2.6);
    /// ```
    #[must_use]
    pub fn range_rad(&self) -> (f64, f64) {
        match self {
            Self::Direct(c) => c.range_rad(),
        }
    }

    /// Sign of ∂z/∂φ over the working range (+1.0: extending the cylinder raises φ).
    ///
    /// ```
    /// # use sheetpiler_core::joint::{CylinderJoint, JointTransform};
    /// let boom = JointTransform::Direct(CylinderJoint::from_pins_m(
    ///     [0.40, -1.05], [2.70, -0.25], None, -0.4, 1.0).unwrap());
    /// assert_eq!(boom.extend_sign(), 1.0);
    /// ```
    #[must_use]
    pub fn extend_sign(&self) -> f64 {
        match self {
            Self::Direct(c) => -c.sigma(),
        }
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact limits and zeros are the point of these checks
mod tests {
    use super::*;

    fn deg(x: f64) -> f64 {
        x.to_radians()
    }

    fn arm() -> CylinderJoint {
        let b = [0.80 * deg(166.0).cos(), 0.80 * deg(166.0).sin()];
        CylinderJoint::from_pins_m([-2.45, 0.80], b, None, deg(-160.0), deg(-30.0)).unwrap()
    }

    /// Independent check of eq 9: the distance between A and B rotated by φ.
    fn pin_distance(a: [f64; 2], b: [f64; 2], phi: f64) -> f64 {
        let (s, c) = phi.sin_cos();
        let bx = c * b[0] - s * b[1];
        let by = s * b[0] + c * b[1];
        (bx - a[0]).hypot(by - a[1])
    }

    #[test]
    fn eq9_matches_pin_distance_and_notes_ranges() {
        let b = [0.80 * deg(166.0).cos(), 0.80 * deg(166.0).sin()];
        let j = arm();
        assert_eq!(j.sigma(), 1.0);
        for phi in [-160.0, -120.0, -30.0] {
            let z = j.length_m(deg(phi)).unwrap();
            assert!((z - pin_distance([-2.45, 0.80], b, deg(phi))).abs() < 1e-12);
        }
        // Notes: z = 1.890…3.324 m over the arm range (extending brings the arm in).
        assert!((j.length_m(deg(-30.0)).unwrap() - 1.890).abs() < 5e-4);
        assert!((j.length_m(deg(-160.0)).unwrap() - 3.324).abs() < 5e-4);
    }

    #[test]
    fn printed_eq10_would_be_wrong_but_corrected_round_trips() {
        let j = arm();
        let phi = deg(-100.0);
        let z = j.length_m(phi).unwrap();
        assert!((j.angle_rad(z).unwrap() - phi).abs() < 1e-12);
    }

    #[test]
    fn pin_angle_through_dead_centre_is_rejected() {
        // Range −60°…60° crosses γ − φ = 0 for pins on the x axis.
        let e = CylinderJoint::from_pins_m([1.0, 0.0], [1.0, 0.0], None, deg(-60.0), deg(60.0));
        assert!(matches!(e, Err(JointError::PinAngleOutOfRange { .. })));
        // Forcing the wrong σ is rejected too.
        let e = CylinderJoint::from_pins_m(
            [0.40, -1.05],
            [2.70, -0.25],
            Some(PinSide::Positive),
            deg(-25.0),
            deg(60.0),
        );
        assert!(matches!(e, Err(JointError::PinAngleOutOfRange { .. })));
    }

    #[test]
    fn degenerate_inputs_are_errors() {
        assert!(CylinderJoint::from_pins_m([0.0, 0.0], [1.0, 0.0], None, 0.1, 0.2).is_err());
        assert!(CylinderJoint::from_pins_m([1.0, f64::NAN], [1.0, 0.0], None, 0.1, 0.2).is_err());
        assert!(CylinderJoint::from_pins_m([1.0, 1.0], [1.0, 0.0], None, 0.2, 0.1).is_err());
        let j = arm();
        assert_eq!(j.length_m(f64::NAN), Err(JointError::NonFinite));
        assert_eq!(j.angle_rad(f64::INFINITY), Err(JointError::NonFinite));
        assert!(matches!(
            j.angle_rad(0.1),
            Err(JointError::LengthOutOfDomain { .. })
        ));
        assert_eq!(j.dz_dphi_m_per_rad(f64::NAN), 0.0);
    }

    #[test]
    fn triangle_sides_rebuild_the_pins() {
        // Pin A at (−0.8, 0.6) (behind J, up), pin B at (0.9, 1.2) (ahead, up).
        let a = [-0.8f64, 0.6];
        let b = [0.9f64, 1.2];
        let l1 = 2.0;
        let l2 = 1.5;
        let tri1 = [l1, a[0].hypot(a[1]), (a[0] + l1).hypot(a[1])];
        let tri2 = [l2, b[0].hypot(b[1]), (b[0] - l2).hypot(b[1])];
        let from_pins = CylinderJoint::from_pins_m(a, b, None, -0.5, 1.0).unwrap();
        let from_tri =
            CylinderJoint::from_triangle_sides_m(tri1, true, tri2, true, None, -0.5, 1.0).unwrap();
        for phi in [-0.5, 0.0, 0.7, 1.0] {
            let d = from_pins.length_m(phi).unwrap() - from_tri.length_m(phi).unwrap();
            assert!(d.abs() < 1e-12);
        }
    }

    #[test]
    fn dz_dphi_matches_finite_difference() {
        let j = arm();
        let phi = deg(-90.0);
        let h = 1e-6;
        let fd = (j.length_m(phi + h).unwrap() - j.length_m(phi - h).unwrap()) / (2.0 * h);
        assert!((fd - j.dz_dphi_m_per_rad(phi)).abs() < 1e-8);
    }
}
