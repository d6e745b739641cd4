//! Ground reaction on the pile (modelling notes): axial resistance from shaft friction and
//! toe resistance (reduced while the vibrator runs) and lateral Winkler springs whose
//! stiffness grows with depth (k·z, p-y curve saturating at p_u) with radiation dampers.
//!
//! The lateral springs act on the horizontal offset of the pile from the *hole*: the track the
//! toe has cut (recorded every [`HOLE_STEP_M`] of depth as the toe goes deeper). Pushing the
//! embedded pile sideways or twisting it therefore meets a reaction that grows with the square
//! of the embedded length. The 40 Hz vibration itself is averaged out (only its reduction of
//! the axial resistance is modelled). Forces act at points on the pile and enter the dynamics
//! through the point Jacobians, so they reduce to a force and moment at the grip exactly.

use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

use super::geometry::{Body, PilePoints, Posture};
use super::params::{PileParams, SoilParams};

/// Depth resolution of the recorded hole.
pub const HOLE_STEP_M: f64 = 0.01;

/// Generalised soil forces and their velocity derivative for the implicit update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoilLoad {
    /// Generalised force on φ1, φ2, φ3.
    pub force: Vector3<f64>,
    /// −∂force/∂φ̇ (symmetric, positive semi-definite).
    pub damping: Matrix3<f64>,
    /// Axial resistance force magnitude (positive resisting penetration).
    pub axial_n: f64,
    /// Net horizontal soil force on the pile.
    pub lateral_n: f64,
}

/// Soil state: parameters, the hole cut by the toe, vibrator and stiffness factor.
#[derive(Debug, Clone, PartialEq)]
pub struct Soil {
    params: SoilParams,
    perimeter_m: f64,
    toe_area_m2: f64,
    max_embed_m: f64,
    /// Horizontal hole position at depth k·HOLE_STEP_M.
    hole_x_m: Vec<f64>,
    /// Multiplier of stiffness and resistance (1 = nominal; a boulder raises it).
    stiffness_factor: f64,
    vibrator_on: bool,
}

impl Soil {
    /// Soil with the hole initialised along the pile's initial embedded part (so the pile
    /// starts unloaded laterally).
    pub fn new(
        params: &SoilParams,
        pile: &PileParams,
        pts: &PilePoints,
        vibrator_on: bool,
    ) -> Self {
        let mut soil = Self {
            params: params.clone(),
            perimeter_m: pile.perimeter_m,
            toe_area_m2: pile.toe_area_m2,
            max_embed_m: pile.length_m,
            hole_x_m: Vec::new(),
            stiffness_factor: 1.0,
            vibrator_on,
        };
        let depth = soil.depth_m(pts);
        let cos_t = (-pts.axis.y).max(0.1);
        let mut k = 0_u32;
        loop {
            let z = f64::from(k) * HOLE_STEP_M;
            if z > depth + HOLE_STEP_M {
                break;
            }
            // Point of the pile axis at depth z.
            let s = (depth - z) / cos_t;
            soil.hole_x_m.push(pts.tip_m.x - s * pts.axis.x);
            k += 1;
        }
        soil
    }

    /// Toe depth below the ground surface (negative above ground).
    pub fn depth_m(&self, pts: &PilePoints) -> f64 {
        self.params.ground_y_m - pts.tip_m.y
    }

    /// Vibrator on or off.
    pub fn set_vibrator(&mut self, on: bool) {
        self.vibrator_on = on;
    }

    /// Whether the vibrator runs.
    pub fn vibrator_on(&self) -> bool {
        self.vibrator_on
    }

    /// Sets the stiffness/resistance multiplier (boulder); non-finite or ≤ 0 is ignored.
    pub fn set_stiffness_factor(&mut self, factor: f64) {
        if factor.is_finite() && factor > 0.0 {
            self.stiffness_factor = factor;
        }
    }

    /// Current stiffness/resistance multiplier.
    pub fn stiffness_factor(&self) -> f64 {
        self.stiffness_factor
    }

    /// Multiplier of the layer at depth `z_m` (1 outside every layer).
    pub fn layer_factor(&self, z_m: f64) -> f64 {
        self.params
            .layers
            .iter()
            .find(|l| (l.from_depth_m..l.to_depth_m).contains(&z_m))
            .map_or(1.0, |l| l.factor)
    }

    /// Mean layer multiplier over depths 0…`depth_m` (1 for homogeneous ground).
    pub fn mean_layer_factor(&self, depth_m: f64) -> f64 {
        if depth_m <= 0.0 {
            return 1.0;
        }
        let extra: f64 = self
            .params
            .layers
            .iter()
            .map(|l| {
                let overlap = (l.to_depth_m.min(depth_m) - l.from_depth_m.max(0.0)).max(0.0);
                (l.factor - 1.0) * overlap
            })
            .sum();
        (depth_m + extra) / depth_m
    }

    /// Hole position at depth `z_m` (linear interpolation; beyond the recorded depth the
    /// deepest entry, which the toe is about to extend).
    fn hole_x(&self, z_m: f64, tip_x_m: f64) -> f64 {
        let pos = (z_m / HOLE_STEP_M).max(0.0);
        let i = pos.floor();
        let frac = pos - i;
        // Truncation is intended: i is a non-negative integer-valued float.
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let i = i as usize;
        match (self.hole_x_m.get(i), self.hole_x_m.get(i + 1)) {
            (Some(a), Some(b)) => a + (b - a) * frac,
            (Some(a), None) => *a,
            _ => self.hole_x_m.last().copied().unwrap_or(tip_x_m),
        }
    }

    /// Extends the hole when the toe has gone deeper than the recorded track.
    pub fn update_hole(&mut self, pts: &PilePoints) {
        let depth = self.depth_m(pts);
        let limit = (self.max_embed_m / HOLE_STEP_M).ceil() + 2.0;
        #[allow(clippy::cast_precision_loss)]
        while (self.hole_x_m.len() as f64) < limit
            && (self.hole_x_m.len() as f64) * HOLE_STEP_M <= depth
        {
            self.hole_x_m.push(pts.tip_m.x);
        }
    }

    /// Embedded length along the pile axis, the lateral spring points and their depths.
    fn lateral_points(&self, pts: &PilePoints) -> Option<(f64, f64, f64)> {
        let depth = self.depth_m(pts);
        if depth <= 0.0 {
            return None;
        }
        let cos_t = (-pts.axis.y).max(0.1);
        let embed = (depth / cos_t).min(self.max_embed_m);
        Some((depth, cos_t, embed))
    }

    /// Soil load for the posture and joint rates.
    pub fn load(&self, posture: &Posture, pts: &PilePoints, phi_dot: &Vector3<f64>) -> SoilLoad {
        let mut out = SoilLoad {
            force: Vector3::zeros(),
            damping: Matrix3::zeros(),
            axial_n: 0.0,
            lateral_n: 0.0,
        };
        let Some((depth, cos_t, embed)) = self.lateral_points(pts) else {
            return out;
        };
        let sp = &self.params;
        let f = self.stiffness_factor;
        let r = if self.vibrator_on {
            sp.vibration_reduction
        } else {
            0.0
        };

        // Axial resistance at the toe (on the axis, so it creates no moment about the axis).
        let jt = posture.jacobian(Body::Piler, pts.tip_m);
        let v_ax = (jt * phi_dot).dot(&pts.axis);
        let shaft = (1.0 - r)
            * f
            * self.mean_layer_factor(depth)
            * sp.shaft_friction_pa
            * self.perimeter_m
            * embed;
        let toe =
            (1.0 - r) * f * self.layer_factor(depth) * sp.toe_resistance_pa * self.toe_area_m2;
        let eps = sp.friction_velocity_m_per_s;
        let t = (v_ax / eps).tanh();
        let sech2 = 1.0 - t * t;
        let toe_active = t > 0.0;
        let resist =
            shaft * t + if toe_active { toe * t } else { 0.0 } + sp.axial_damping_n_s_per_m * v_ax;
        let c_ax =
            (shaft + if toe_active { toe } else { 0.0 }) / eps * sech2 + sp.axial_damping_n_s_per_m;
        out.force += jt.transpose() * (-resist * pts.axis);
        out.damping += jt.transpose() * (c_ax * pts.axis * pts.axis.transpose()) * jt;
        out.axial_n = resist;

        // Lateral Winkler springs along the embedded length.
        let n = sp.lateral_segments.max(1);
        let dz = depth / f64::from(n);
        let ex = Vector2::new(1.0, 0.0);
        let ex_outer: Matrix2<f64> = ex * ex.transpose();
        for k in 0..n {
            let s = (f64::from(k) + 0.5) / f64::from(n) * embed;
            let point = pts.tip_m - s * pts.axis;
            let z = (depth - s * cos_t).max(0.0);
            let y = point.x - self.hole_x(z, pts.tip_m.x);
            let jp = posture.jacobian(Body::Piler, point);
            let xdot = (jp * phi_dot).x;
            let p = lateral_pressure(sp, f * self.layer_factor(z), z, y)
                + sp.lateral_damping_n_s_per_m2 * xdot;
            let force = -p * dz;
            out.force += jp.transpose() * (force * ex);
            out.damping += jp.transpose() * (sp.lateral_damping_n_s_per_m2 * dz * ex_outer) * jp;
            out.lateral_n += force;
        }
        out
    }

    /// Elastic energy stored in the lateral springs (for energy audits).
    pub fn elastic_energy_j(&self, pts: &PilePoints) -> f64 {
        let Some((depth, cos_t, embed)) = self.lateral_points(pts) else {
            return 0.0;
        };
        let sp = &self.params;
        let n = sp.lateral_segments.max(1);
        let dz = depth / f64::from(n);
        let mut e = 0.0;
        for k in 0..n {
            let s = (f64::from(k) + 0.5) / f64::from(n) * embed;
            let point = pts.tip_m - s * pts.axis;
            let z = (depth - s * cos_t).max(0.0);
            let y = point.x - self.hole_x(z, pts.tip_m.x);
            let f = self.stiffness_factor * self.layer_factor(z);
            let pu = sp.lateral_curve_factor * sp.lateral_ultimate_n_per_m2 * f * z;
            let kz = sp.lateral_modulus_n_per_m3 * f * z;
            if pu > 0.0 && kz > 0.0 {
                // ∫ pu·tanh(kz·y/pu) dy = pu²/kz · ln cosh(kz·y/pu)
                e += dz * pu * pu / kz * ln_cosh(kz * y / pu);
            }
        }
        e
    }
}

/// p-y curve per metre of pile at depth `z_m` for lateral offset `y_m`:
/// A·p_u·tanh(k·z·y/(A·p_u)) with p_u growing linearly with depth.
pub fn lateral_pressure(sp: &SoilParams, factor: f64, z_m: f64, y_m: f64) -> f64 {
    let pu = sp.lateral_curve_factor * sp.lateral_ultimate_n_per_m2 * factor * z_m;
    let kz = sp.lateral_modulus_n_per_m3 * factor * z_m;
    if pu <= 0.0 || kz <= 0.0 {
        return 0.0;
    }
    pu * (kz * y_m / pu).tanh()
}

/// ln cosh x without overflow.
fn ln_cosh(x: f64) -> f64 {
    let a = x.abs();
    a + (-2.0 * a).exp().ln_1p() - std::f64::consts::LN_2
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lateral_stiffness_grows_with_square_of_embedment() {
        // Small uniform offset y: total reaction ≈ ∫ k·z·y dz = k·y·L²/2.
        let sp = SoilParams::default();
        let y = 1e-5;
        let total = |l: f64| {
            let n = 1000;
            (0..n)
                .map(|i| {
                    let z = (f64::from(i) + 0.5) / f64::from(n) * l;
                    lateral_pressure(&sp, 1.0, z, y) * l / f64::from(n)
                })
                .sum::<f64>()
        };
        let r1 = total(1.0);
        let r2 = total(2.0);
        assert!((r2 / r1 - 4.0).abs() < 1e-3, "{}", r2 / r1);
        assert!((r1 - sp.lateral_modulus_n_per_m3 * y / 2.0).abs() / r1 < 1e-3);
    }

    /// Through the discretised soil: the same small sideways shift of a vertical pile meets
    /// four times the reaction at twice the embedded length, and the reaction is k·δ·L²/2.
    #[test]
    fn soil_reaction_on_a_shifted_pile_grows_with_embedment_squared() {
        use crate::geometry::{Posture, pile_points};
        use crate::params::PlantParams;
        let p = PlantParams::default();
        let posture = Posture::new(&p.geometry, Vector3::new(0.92, -1.70, 0.78));
        let base = pile_points(&p.pile, &posture);
        let vertical = PilePoints {
            axis: Vector2::new(0.0, -1.0),
            ..base
        };
        let reaction = |embed: f64| {
            let mut sp = p.soil.clone();
            sp.ground_y_m = vertical.tip_m.y + embed;
            let soil = Soil::new(&sp, &p.pile, &vertical, false);
            let delta = 1e-5;
            let shifted = PilePoints {
                clamp_m: vertical.clamp_m + Vector2::new(delta, 0.0),
                tip_m: vertical.tip_m + Vector2::new(delta, 0.0),
                ..vertical
            };
            let load = soil.load(&posture, &shifted, &Vector3::zeros());
            -load.lateral_n / delta
        };
        let (k1, k2) = (reaction(1.0), reaction(2.0));
        assert!((k2 / k1 - 4.0).abs() < 1e-3, "{}", k2 / k1);
        let expect = SoilParams::default().lateral_modulus_n_per_m3 * 2.0 * 2.0 / 2.0;
        assert!((k2 / expect - 1.0).abs() < 1e-3, "{k2} vs {expect}");
    }

    #[allow(clippy::float_cmp)] // factors outside and inside a band are exact
    /// A boulder band multiplies the toe resistance while the toe is inside it, the shaft
    /// friction by its share of the embedded depth, and the lateral springs within it.
    #[test]
    fn layers_scale_resistance_where_they_are() {
        use crate::params::SoilLayer;
        let sp = SoilParams {
            layers: vec![SoilLayer {
                from_depth_m: 1.0,
                to_depth_m: 1.3,
                factor: 8.0,
            }],
            ..SoilParams::default()
        };
        let p = crate::params::PlantParams::default();
        let posture = Posture::new(&p.geometry, Vector3::new(0.92, -1.70, 0.78));
        let pts = crate::geometry::pile_points(&p.pile, &posture);
        let soil = Soil::new(&sp, &p.pile, &pts, false);
        assert_eq!(soil.layer_factor(0.5), 1.0);
        assert_eq!(soil.layer_factor(1.1), 8.0);
        assert_eq!(soil.layer_factor(1.3), 1.0);
        assert!((soil.mean_layer_factor(2.0) - (2.0 + 7.0 * 0.3) / 2.0).abs() < 1e-12);
        assert!((soil.mean_layer_factor(1.15) - (1.15 + 7.0 * 0.15) / 1.15).abs() < 1e-12);
        assert_eq!(soil.mean_layer_factor(0.9), 1.0);
        // Axial resistance at a pushing speed: toe inside the band vs just above it.
        let axial = |toe_depth: f64| {
            let mut sp2 = sp.clone();
            sp2.ground_y_m = pts.tip_m.y + toe_depth;
            let s2 = Soil::new(&sp2, &p.pile, &pts, false);
            let mut sp3 = sp2.clone();
            sp3.layers.clear();
            let s3 = Soil::new(&sp3, &p.pile, &pts, false);
            let jt = posture.jacobian(Body::Piler, pts.tip_m);
            // Joint rates that push the toe along the axis (least squares).
            let j = jt.transpose() * pts.axis;
            let w = j / j.norm_squared() * 0.05;
            (
                s2.load(&posture, &pts, &w).axial_n,
                s3.load(&posture, &pts, &w).axial_n,
            )
        };
        let (inside, plain) = axial(1.1);
        assert!(inside > 4.0 * plain, "{inside} vs {plain}");
        let (above, plain) = axial(0.9);
        assert!((above - plain).abs() < 1e-9 * plain, "{above} vs {plain}");
    }

    #[test]
    fn lateral_pressure_saturates() {
        let sp = SoilParams::default();
        let z = 2.0;
        let pu = sp.lateral_curve_factor * sp.lateral_ultimate_n_per_m2 * z;
        assert!((lateral_pressure(&sp, 1.0, z, 1.0) - pu).abs() < 1e-6 * pu);
        assert!((lateral_pressure(&sp, 1.0, z, -1.0) + pu).abs() < 1e-6 * pu);
    }

    #[test]
    fn ln_cosh_matches() {
        for x in [-50.0_f64, -3.0, -0.1, 0.0, 0.2, 4.0, 800.0] {
            let direct = if x.abs() < 20.0 {
                x.cosh().ln()
            } else {
                x.abs() - std::f64::consts::LN_2
            };
            assert!((ln_cosh(x) - direct).abs() < 1e-12);
        }
    }
}
