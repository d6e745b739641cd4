//! Planar kinematics of the boom–arm–piler chain (eqs 5–8, 11–13 with the corrections of the
//! kinematics notes).
//!
//! Conventions (notes §a): world origin at the boom-foot pin, x forward, y up, angles CCW from
//! +x. Relative angles φ1 (boom from horizontal), φ2 (arm from boom), φ3 (piler from arm);
//! θ = φ1 + φ2 + φ3 is the pile normal. The angular-space law uses absolute angles
//! θ1 = φ1 (CCW) and θ2 = −(φ1 + φ2) (the arm's depression, **clockwise** from +x), so
//! P = l1(cos θ1, sin θ1) + l2(cos θ2, −sin θ2).
//!
//! The line frame of a desired pile direction θd: E_d = (sin θd, −cos θd) is the drive
//! direction, D_d = (cos θd, sin θd) the line normal; s = P·D_d, d = P·E_d.

use nalgebra::{Matrix2, Vector2};
use std::f64::consts::{PI, TAU};

/// Relative tolerance by which a rounding overshoot of an arccos argument is clamped to ±1.
const ACOS_CLAMP_TOL: f64 = 1e-12;

/// Wraps an angle to [−π, π]. Non-finite input is returned unchanged (callers check).
///
/// ```
/// use sheetpiler_core::geometry::wrap_angle_rad;
/// let a = wrap_angle_rad(3.0 * std::f64::consts::PI / 2.0);
/// assert!((a + std::f64::consts::FRAC_PI_2).abs() < 1e-12);
/// ```
#[must_use]
pub fn wrap_angle_rad(a_rad: f64) -> f64 {
    if (-PI..=PI).contains(&a_rad) {
        return a_rad;
    }
    let w = (a_rad + PI).rem_euclid(TAU) - PI;
    // rem_euclid can return TAU itself for tiny negative inputs through rounding.
    if w > PI { w - TAU } else { w }
}

/// Piler orientation θ = φ1 + φ2 + φ3 (eq 6), wrapped to [−π, π].
///
/// ```
/// use sheetpiler_core::geometry::piler_orientation_rad;
/// assert!((piler_orientation_rad(0.7, -1.9, 1.2)).abs() < 1e-12);
/// ```
#[must_use]
pub fn piler_orientation_rad(phi1_rad: f64, phi2_rad: f64, phi3_rad: f64) -> f64 {
    wrap_angle_rad(phi1_rad + phi2_rad + phi3_rad)
}

/// Why a kinematic problem has no solution. Every variant carries finite diagnostics.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum KinematicsError {
    /// An input angle, length or coordinate is NaN or infinite.
    #[error("kinematic input is not finite")]
    NonFinite,
    /// A link length is not a positive finite number.
    #[error("link length {length_m} m must be positive and finite")]
    BadLinkLength {
        /// The offending length, m.
        length_m: f64,
    },
    /// The target point lies outside the annulus |l1 − l2| ≤ |P| ≤ l1 + l2 (eq 11 arccos
    /// argument outside [−1, 1]).
    #[error("target at {distance_m} m from the boom foot is outside [{min_m}, {max_m}] m")]
    OutsideAnnulus {
        /// |P_d|, m.
        distance_m: f64,
        /// |l1 − l2|, m.
        min_m: f64,
        /// l1 + l2, m.
        max_m: f64,
    },
    /// Eq 7: with this boom angle the arm cannot reach the line (a² + b² < c²).
    #[error("arm cannot reach the line: offset {offset_m} m exceeds arm length {l2_m} m")]
    ArmMissesLine {
        /// c = s_i − l1·cos(θd − φ1), the normal offset the arm must cover, m.
        offset_m: f64,
        /// l2, m.
        l2_m: f64,
    },
    /// The Jacobian is singular (arm straight or folded on the boom).
    #[error("Jacobian is singular (arm in line with the boom)")]
    Singular,
}

/// The desired pile line's direction frame for θd (E_d drive direction, D_d line normal).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineFrame {
    theta_d_rad: f64,
    e_d: Vector2<f64>,
    d_d: Vector2<f64>,
}

impl LineFrame {
    /// Frame for a desired pile normal θd in rad (0 = vertical pile).
    ///
    /// ```
    /// use sheetpiler_core::geometry::LineFrame;
    /// let f = LineFrame::new(0.0);
    /// assert_eq!(f.e_d(), nalgebra::Vector2::new(0.0, -1.0));
    /// ```
    #[must_use]
    pub fn new(theta_d_rad: f64) -> Self {
        let (s, c) = theta_d_rad.sin_cos();
        Self {
            theta_d_rad,
            e_d: Vector2::new(s, -c),
            d_d: Vector2::new(c, s),
        }
    }

    /// θd in rad.
    ///
    /// ```
    /// # use sheetpiler_core::geometry::LineFrame;
    /// assert_eq!(LineFrame::new(0.1).theta_d_rad(), 0.1);
    /// ```
    #[must_use]
    pub fn theta_d_rad(&self) -> f64 {
        self.theta_d_rad
    }

    /// Drive direction E_d = (sin θd, −cos θd) (unitless).
    ///
    /// ```
    /// # use sheetpiler_core::geometry::LineFrame;
    /// assert!((LineFrame::new(0.3).e_d().norm() - 1.0).abs() < 1e-15);
    /// ```
    #[must_use]
    pub fn e_d(&self) -> Vector2<f64> {
        self.e_d
    }

    /// Line normal D_d = (cos θd, sin θd) (unitless).
    ///
    /// ```
    /// # use sheetpiler_core::geometry::LineFrame;
    /// let f = LineFrame::new(0.3);
    /// assert!(f.d_d().dot(&f.e_d()).abs() < 1e-15);
    /// ```
    #[must_use]
    pub fn d_d(&self) -> Vector2<f64> {
        self.d_d
    }

    /// Normal coordinate s = P·D_d in m of a point P in m.
    ///
    /// ```
    /// # use sheetpiler_core::geometry::LineFrame;
    /// assert_eq!(LineFrame::new(0.0).s_m(nalgebra::Vector2::new(5.5, 2.5)), 5.5);
    /// ```
    #[must_use]
    pub fn s_m(&self, p_m: Vector2<f64>) -> f64 {
        p_m.dot(&self.d_d)
    }

    /// Feed coordinate d = P·E_d in m of a point P in m.
    ///
    /// ```
    /// # use sheetpiler_core::geometry::LineFrame;
    /// assert_eq!(LineFrame::new(0.0).d_m(nalgebra::Vector2::new(5.5, 2.5)), -2.5);
    /// ```
    #[must_use]
    pub fn d_m(&self, p_m: Vector2<f64>) -> f64 {
        p_m.dot(&self.e_d)
    }

    /// The point s·D_d + d·E_d in m.
    ///
    /// ```
    /// # use sheetpiler_core::geometry::LineFrame;
    /// let f = LineFrame::new(0.2);
    /// let p = nalgebra::Vector2::new(5.8, 2.0);
    /// assert!((f.point_m(f.s_m(p), f.d_m(p)) - p).norm() < 1e-12);
    /// ```
    #[must_use]
    pub fn point_m(&self, s_m: f64, d_m: f64) -> Vector2<f64> {
        self.d_d * s_m + self.e_d * d_m
    }
}

/// Absolute link angles of the angular-space law: θ1 = φ1 (CCW), θ2 = −(φ1 + φ2) (clockwise).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AbsAngles {
    /// Boom angle θ1 = φ1, CCW from +x, rad.
    pub theta1_rad: f64,
    /// Arm depression θ2 = −(φ1 + φ2), clockwise from +x, rad.
    pub theta2_rad: f64,
}

impl AbsAngles {
    /// From the relative joint angles φ1, φ2 in rad.
    ///
    /// ```
    /// use sheetpiler_core::geometry::AbsAngles;
    /// let a = AbsAngles::from_relative(0.6, -1.8);
    /// assert!((a.theta2_rad - 1.2).abs() < 1e-12);
    /// ```
    #[must_use]
    pub fn from_relative(phi1_rad: f64, phi2_rad: f64) -> Self {
        Self {
            theta1_rad: phi1_rad,
            theta2_rad: wrap_angle_rad(-(phi1_rad + phi2_rad)),
        }
    }

    /// Back to the relative joint angles (φ1, φ2) in rad.
    ///
    /// ```
    /// use sheetpiler_core::geometry::AbsAngles;
    /// let (p1, p2) = AbsAngles::from_relative(0.6, -1.8).to_relative();
    /// assert!((p1 - 0.6).abs() < 1e-12 && (p2 + 1.8).abs() < 1e-12);
    /// ```
    #[must_use]
    pub fn to_relative(&self) -> (f64, f64) {
        (
            self.theta1_rad,
            wrap_angle_rad(-self.theta2_rad - self.theta1_rad),
        )
    }
}

/// Solution of the line-constrained inverse kinematics (eq 11 and corrected eq 13).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineSolution {
    /// Desired absolute angles θ1^d, θ2^d.
    pub angles: AbsAngles,
    /// The arm's component along E_d, l2·sin(θ2 + θd), m: zero at the arm-perpendicular
    /// branch point where σ of eq 13 flips.
    pub arm_along_line_m: f64,
    /// |arccos argument| of eq 11 (1 = arm fully stretched or folded), unitless.
    pub stretch: f64,
}

/// Solution of the eq 7 follower.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowerSolution {
    /// φ2^d, rad (physical "−" branch).
    pub phi2_rad: f64,
    /// √(a² + b² − c²) = the arm's component along E_d, m (zero at the branch point).
    pub arm_along_line_m: f64,
    /// dφ2^d/dφ1 along the line (implicit derivative of the constraint):
    /// −l1·sin(θd − φ1)/√(a² + b² − c²) − 1; `None` at the branch point, where it is unbounded.
    pub dphi2_dphi1: Option<f64>,
}

/// The two-link boom/arm chain with link lengths l1 (boom) and l2 (arm), pin to pin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Linkage {
    l1_m: f64,
    l2_m: f64,
}

impl Linkage {
    /// A chain with boom length l1 and arm length l2 in m (both positive, finite).
    ///
    /// ```
    /// use sheetpiler_core::geometry::Linkage;
    /// assert!(Linkage::new(5.70, 2.90).is_ok());
    /// assert!(Linkage::new(0.0, 2.90).is_err());
    /// ```
    pub fn new(l1_m: f64, l2_m: f64) -> Result<Self, KinematicsError> {
        for length_m in [l1_m, l2_m] {
            if !(length_m.is_finite() && length_m > 0.0) {
                return Err(KinematicsError::BadLinkLength { length_m });
            }
        }
        Ok(Self { l1_m, l2_m })
    }

    /// Boom length l1 in m.
    ///
    /// ```
    /// # use sheetpiler_core::geometry::Linkage;
    /// assert_eq!(Linkage::new(5.70, 2.90).unwrap().l1_m(), 5.70);
    /// ```
    #[must_use]
    pub fn l1_m(&self) -> f64 {
        self.l1_m
    }

    /// Arm length l2 in m.
    ///
    /// ```
    /// # use sheetpiler_core::geometry::Linkage;
    /// assert_eq!(Linkage::new(5.70, 2.90).unwrap().l2_m(), 2.90);
    /// ```
    #[must_use]
    pub fn l2_m(&self) -> f64 {
        self.l2_m
    }

    /// Boom end P in m from the relative angles φ1, φ2 in rad (eq 5).
    ///
    /// ```
    /// # use sheetpiler_core::geometry::Linkage;
    /// let k = Linkage::new(5.70, 2.90).unwrap();
    /// let p = k.boom_end_m(0.0, -std::f64::consts::FRAC_PI_2);
    /// assert!((p.x - 5.70).abs() < 1e-12 && (p.y + 2.90).abs() < 1e-12);
    /// ```
    #[must_use]
    pub fn boom_end_m(&self, phi1_rad: f64, phi2_rad: f64) -> Vector2<f64> {
        let (s1, c1) = phi1_rad.sin_cos();
        let (s12, c12) = (phi1_rad + phi2_rad).sin_cos();
        Vector2::new(
            self.l1_m * c1 + self.l2_m * c12,
            self.l1_m * s1 + self.l2_m * s12,
        )
    }

    /// Boom end P in m from the absolute angles (θ2 clockwise).
    ///
    /// ```
    /// # use sheetpiler_core::geometry::{AbsAngles, Linkage};
    /// let k = Linkage::new(5.70, 2.90).unwrap();
    /// let p = k.boom_end_abs_m(AbsAngles { theta1_rad: 0.0, theta2_rad: std::f64::consts::FRAC_PI_2 });
    /// assert!((p.y + 2.90).abs() < 1e-12);
    /// ```
    #[must_use]
    pub fn boom_end_abs_m(&self, a: AbsAngles) -> Vector2<f64> {
        let (s1, c1) = a.theta1_rad.sin_cos();
        let (s2, c2) = a.theta2_rad.sin_cos();
        Vector2::new(
            self.l1_m * c1 + self.l2_m * c2,
            self.l1_m * s1 - self.l2_m * s2,
        )
    }

    /// Line-constrained inverse kinematics: the absolute angles that put P at s·D_d + d·E_d
    /// (s, d in m). θ1^d is eq 11 (elbow up); θ2^d is the corrected eq 13 in its branch-free
    /// atan2 form, θ2^d = atan2(d + l1·sin(θ1 − θd), s − l1·cos(θ1 − θd)) − θd, which stays
    /// exact where the arm crosses the line normal (stroke B of the notes).
    ///
    /// ```
    /// # use sheetpiler_core::geometry::{LineFrame, Linkage};
    /// let k = Linkage::new(5.70, 2.90).unwrap();
    /// let line = LineFrame::new(0.0);
    /// let sol = k.line_target(&line, 5.5, -2.5 + 1.0).unwrap();
    /// let p = k.boom_end_abs_m(sol.angles);
    /// assert!((p.x - 5.5).abs() < 1e-9 && (p.y - 1.5).abs() < 1e-9);
    /// ```
    pub fn line_target(
        &self,
        line: &LineFrame,
        s_m: f64,
        d_m: f64,
    ) -> Result<LineSolution, KinematicsError> {
        let theta_d = line.theta_d_rad();
        if !(s_m.is_finite() && d_m.is_finite() && theta_d.is_finite()) {
            return Err(KinematicsError::NonFinite);
        }
        let (l1, l2) = (self.l1_m, self.l2_m);
        let rho = s_m.hypot(d_m);
        let outside = KinematicsError::OutsideAnnulus {
            distance_m: rho,
            min_m: (l1 - l2).abs(),
            max_m: l1 + l2,
        };
        if rho <= 0.0 {
            return Err(outside);
        }
        let arg = (rho * rho + l1 * l1 - l2 * l2) / (2.0 * l1 * rho);
        if !arg.is_finite() || arg.abs() > 1.0 + ACOS_CLAMP_TOL {
            return Err(outside);
        }
        let kappa = arg.clamp(-1.0, 1.0).acos();
        let theta1 = wrap_angle_rad(kappa - d_m.atan2(s_m) + theta_d);
        let (sb, cb) = (theta1 - theta_d).sin_cos();
        let along = d_m + l1 * sb;
        let normal = s_m - l1 * cb;
        let theta2 = wrap_angle_rad(along.atan2(normal) - theta_d);
        Ok(LineSolution {
            angles: AbsAngles {
                theta1_rad: theta1,
                theta2_rad: theta2,
            },
            arm_along_line_m: along,
            stretch: arg.abs().min(1.0),
        })
    }

    /// Elbow-up inverse kinematics of a point P in m (the line solution for θd = 0).
    ///
    /// ```
    /// # use sheetpiler_core::geometry::Linkage;
    /// let k = Linkage::new(5.70, 2.90).unwrap();
    /// let p = nalgebra::Vector2::new(6.5, 5.0);
    /// let a = k.inverse_m(p).unwrap();
    /// assert!((k.boom_end_abs_m(a) - p).norm() < 1e-9);
    /// ```
    pub fn inverse_m(&self, p_m: Vector2<f64>) -> Result<AbsAngles, KinematicsError> {
        let line = LineFrame::new(0.0);
        self.line_target(&line, line.s_m(p_m), line.d_m(p_m))
            .map(|s| s.angles)
    }

    /// Eq 7 follower: the arm angle φ2^d in rad that keeps P on the line s = s_i (m) for a
    /// measured boom angle φ1 in rad, on the physical "−" branch (arm with a non-negative
    /// component along E_d, elbow above P):
    /// φ2^d = atan2(b, a) − atan2(√(a² + b² − c²), c) − φ1.
    ///
    /// ```
    /// # use sheetpiler_core::geometry::{LineFrame, Linkage};
    /// let k = Linkage::new(5.70, 2.90).unwrap();
    /// let line = LineFrame::new(0.0);
    /// let f = k.follower_phi2_rad(0.5, &line, 5.5).unwrap();
    /// assert!((k.boom_end_m(0.5, f.phi2_rad).x - 5.5).abs() < 1e-9);
    /// ```
    pub fn follower_phi2_rad(
        &self,
        phi1_rad: f64,
        line: &LineFrame,
        s_i_m: f64,
    ) -> Result<FollowerSolution, KinematicsError> {
        let theta_d = line.theta_d_rad();
        if !(phi1_rad.is_finite() && s_i_m.is_finite() && theta_d.is_finite()) {
            return Err(KinematicsError::NonFinite);
        }
        let l2 = self.l2_m;
        let c = s_i_m - self.l1_m * (theta_d - phi1_rad).cos();
        let disc = l2 * l2 - c * c;
        if disc < -ACOS_CLAMP_TOL * l2 * l2 {
            return Err(KinematicsError::ArmMissesLine {
                offset_m: c,
                l2_m: l2,
            });
        }
        let root = disc.max(0.0).sqrt();
        // atan2(b, a) with a = l2 cos θd, b = l2 sin θd is θd itself.
        let phi2 = wrap_angle_rad(theta_d - root.atan2(c) - phi1_rad);
        let slope = -self.l1_m * (theta_d - phi1_rad).sin() / root - 1.0;
        Ok(FollowerSolution {
            phi2_rad: phi2,
            arm_along_line_m: root,
            dphi2_dphi1: slope.is_finite().then_some(slope),
        })
    }

    /// Absolute joint rates (θ̇1, θ̇2) in rad/s that move P with velocity v (m/s) at the given
    /// posture: the inverse of the Jacobian of P(θ1, θ2), det = l1·l2·sin(θ1 + θ2) = −l1·l2·sin φ2.
    ///
    /// ```
    /// # use sheetpiler_core::geometry::{AbsAngles, Linkage};
    /// let k = Linkage::new(5.70, 2.90).unwrap();
    /// let a = AbsAngles { theta1_rad: 0.5, theta2_rad: 1.2 };
    /// let v = nalgebra::Vector2::new(0.0, -0.1);
    /// let (w1, w2) = k.abs_rates_rad_per_s(a, v).unwrap();
    /// let h = 1e-6;
    /// let p0 = k.boom_end_abs_m(a);
    /// let p1 = k.boom_end_abs_m(AbsAngles { theta1_rad: 0.5 + w1 * h, theta2_rad: 1.2 + w2 * h });
    /// assert!(((p1 - p0) / h - v).norm() < 1e-6);
    /// ```
    pub fn abs_rates_rad_per_s(
        &self,
        a: AbsAngles,
        v_m_per_s: Vector2<f64>,
    ) -> Result<(f64, f64), KinematicsError> {
        if !(a.theta1_rad.is_finite()
            && a.theta2_rad.is_finite()
            && v_m_per_s.x.is_finite()
            && v_m_per_s.y.is_finite())
        {
            return Err(KinematicsError::NonFinite);
        }
        let (s1, c1) = a.theta1_rad.sin_cos();
        let (s2, c2) = a.theta2_rad.sin_cos();
        let (l1, l2) = (self.l1_m, self.l2_m);
        let jac = Matrix2::new(-l1 * s1, -l2 * s2, l1 * c1, -l2 * c2);
        let det = jac.determinant();
        if det.abs() <= 1e-9 * l1 * l2 {
            return Err(KinematicsError::Singular);
        }
        let inv = jac.try_inverse().ok_or(KinematicsError::Singular)?;
        let w = inv * v_m_per_s;
        if w.x.is_finite() && w.y.is_finite() {
            Ok((w.x, w.y))
        } else {
            Err(KinematicsError::Singular)
        }
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact limits and zeros are the point of these checks
mod tests {
    use super::*;

    fn k() -> Linkage {
        Linkage::new(5.70, 2.90).unwrap()
    }

    #[test]
    fn wrap_covers_edges() {
        assert_eq!(wrap_angle_rad(PI), PI);
        assert!((wrap_angle_rad(3.0 * PI).abs() - PI).abs() < 1e-12);
        assert!((wrap_angle_rad(-7.0) - (-7.0 + TAU)).abs() < 1e-12);
        assert!(wrap_angle_rad(f64::NAN).is_nan());
    }

    #[test]
    fn abs_and_relative_forward_kinematics_agree() {
        let (phi1, phi2) = (0.7, -1.9);
        let p_rel = k().boom_end_m(phi1, phi2);
        let p_abs = k().boom_end_abs_m(AbsAngles::from_relative(phi1, phi2));
        assert!((p_rel - p_abs).norm() < 1e-12);
    }

    #[test]
    fn line_target_is_elbow_up() {
        // Elbow up: the elbow lies CCW of O→P (notes §b.8).
        let p = Vector2::new(5.5, 2.5);
        let a = k().inverse_m(p).unwrap();
        let elbow = Vector2::new(a.theta1_rad.cos(), a.theta1_rad.sin()) * 5.70;
        assert!(p.x * elbow.y - p.y * elbow.x > 0.0);
    }

    #[test]
    fn unreachable_targets_are_typed() {
        let line = LineFrame::new(0.0);
        assert!(matches!(
            k().line_target(&line, 9.0, 0.0),
            Err(KinematicsError::OutsideAnnulus { .. })
        ));
        assert!(matches!(
            k().line_target(&line, 1.0, 0.0),
            Err(KinematicsError::OutsideAnnulus { .. })
        ));
        assert!(matches!(
            k().line_target(&line, 0.0, 0.0),
            Err(KinematicsError::OutsideAnnulus { .. })
        ));
        assert_eq!(
            k().line_target(&line, f64::NAN, 0.0),
            Err(KinematicsError::NonFinite)
        );
        assert!(matches!(
            k().follower_phi2_rad(0.0, &line, 12.0),
            Err(KinematicsError::ArmMissesLine { .. })
        ));
    }

    #[test]
    fn stroke_b_stays_on_the_line_through_the_branch_point() {
        // Notes stroke B: from (6.5, 5.0) straight down; the arm crosses the normal at 0.58 m.
        let line = LineFrame::new(0.0);
        let p0 = Vector2::new(6.5, 5.0);
        let (s_i, d_i) = (line.s_m(p0), line.d_m(p0));
        let mut signs = Vec::new();
        for i in 0..=150 {
            let d = d_i + f64::from(i) * 0.01;
            let sol = k().line_target(&line, s_i, d).unwrap();
            let p = k().boom_end_abs_m(sol.angles);
            assert!((p - line.point_m(s_i, d)).norm() < 1e-9);
            signs.push(sol.arm_along_line_m > 0.0);
        }
        let flip = signs.windows(2).position(|w| w[0] != w[1]).unwrap();
        assert!((f64::from(u32::try_from(flip).unwrap()) * 0.01 - 0.58).abs() < 0.015);
    }

    #[test]
    fn follower_slope_matches_finite_difference() {
        let line = LineFrame::new(0.1);
        let (phi1, h) = (0.5, 1e-6);
        let f = k().follower_phi2_rad(phi1, &line, 5.6).unwrap();
        let up = k()
            .follower_phi2_rad(phi1 + h, &line, 5.6)
            .unwrap()
            .phi2_rad;
        let down = k()
            .follower_phi2_rad(phi1 - h, &line, 5.6)
            .unwrap()
            .phi2_rad;
        let fd = (up - down) / (2.0 * h);
        assert!((f.dphi2_dphi1.unwrap() - fd).abs() < 1e-6);
    }

    #[test]
    fn jacobian_singular_when_arm_straight() {
        let a = AbsAngles::from_relative(0.3, 0.0);
        assert_eq!(
            k().abs_rates_rad_per_s(a, Vector2::new(0.0, -0.1)),
            Err(KinematicsError::Singular)
        );
    }
}
