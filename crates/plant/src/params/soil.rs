//! The ground: vertical resistance, lateral Winkler springs and layered bands of other soil.

use serde::{Deserialize, Serialize};
use sheetpiler_core::validate::{ConfigError, check_f64, check_positive, check_u32};

/// A depth band of the ground whose stiffness and resistance differ by `factor` (layered
/// soil; a boulder is a short band with a large factor). Depths below the ground surface.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SoilLayer {
    /// Top of the band, m below the surface.
    pub from_depth_m: f64,
    /// Bottom of the band, m below the surface.
    pub to_depth_m: f64,
    /// Multiplier of shaft friction, toe resistance and lateral stiffness/ultimate within it.
    pub factor: f64,
}

/// Ground model (modelling notes): vertical resistance and lateral Winkler springs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SoilParams {
    /// Ground surface height in the world frame (boom foot pin is y = 0).
    pub ground_y_m: f64,
    /// Static unit shaft friction along the embedded perimeter.
    pub shaft_friction_pa: f64,
    /// Static toe (tip) resistance pressure on the steel toe area.
    pub toe_resistance_pa: f64,
    /// Fraction r of the vertical resistance removed while the vibrator runs.
    pub vibration_reduction: f64,
    /// Viscous axial damping.
    pub axial_damping_n_s_per_m: f64,
    /// Velocity scale of the smoothed Coulomb friction (tanh).
    pub friction_velocity_m_per_s: f64,
    /// Lateral subgrade modulus k: spring per metre of pile is k·z (z depth).
    pub lateral_modulus_n_per_m3: f64,
    /// Ultimate lateral resistance per metre of pile grows as this times depth.
    pub lateral_ultimate_n_per_m2: f64,
    /// Factor A of the p-y curve p = A·p_u·tanh(k·z·y / (A·p_u)).
    pub lateral_curve_factor: f64,
    /// Lateral (radiation) damping per metre of embedded pile.
    pub lateral_damping_n_s_per_m2: f64,
    /// Number of lateral spring segments along the embedded length.
    pub lateral_segments: u32,
    /// Bands of different soil (non-overlapping; empty = homogeneous ground).
    pub layers: Vec<SoilLayer>,
}

impl SoilParams {
    /// Checks the section; keys relative to `[soil]`.
    pub(super) fn validate(&self) -> Result<(), ConfigError> {
        check_f64("ground_y_m", self.ground_y_m, -100.0, 100.0, false)?;
        check_f64("shaft_friction_pa", self.shaft_friction_pa, 0.0, 1e7, false)?;
        check_f64("toe_resistance_pa", self.toe_resistance_pa, 0.0, 1e9, false)?;
        check_f64(
            "vibration_reduction",
            self.vibration_reduction,
            0.0,
            1.0,
            false,
        )?;
        check_f64(
            "axial_damping_n_s_per_m",
            self.axial_damping_n_s_per_m,
            0.0,
            1e9,
            false,
        )?;
        check_positive("friction_velocity_m_per_s", self.friction_velocity_m_per_s)?;
        check_positive("lateral_modulus_n_per_m3", self.lateral_modulus_n_per_m3)?;
        check_positive("lateral_ultimate_n_per_m2", self.lateral_ultimate_n_per_m2)?;
        check_positive("lateral_curve_factor", self.lateral_curve_factor)?;
        check_f64(
            "lateral_damping_n_s_per_m2",
            self.lateral_damping_n_s_per_m2,
            0.0,
            1e10,
            false,
        )?;
        for (i, l) in self.layers.iter().enumerate() {
            let key = format!("layers[{i}]");
            check_f64(
                &format!("{key}.from_depth_m"),
                l.from_depth_m,
                0.0,
                1e3,
                false,
            )?;
            check_f64(&format!("{key}.to_depth_m"), l.to_depth_m, 0.0, 1e3, false)?;
            check_f64(&format!("{key}.factor"), l.factor, 1e-3, 1e3, false)?;
            if l.to_depth_m <= l.from_depth_m {
                return Err(ConfigError::Inconsistent {
                    key: format!("{key}.to_depth_m"),
                    reason: "each layer must end below its top".to_owned(),
                });
            }
        }
        let mut layers: Vec<&SoilLayer> = self.layers.iter().collect();
        layers.sort_by(|a, b| a.from_depth_m.total_cmp(&b.from_depth_m));
        if layers
            .windows(2)
            .any(|w| matches!(w, [a, b] if b.from_depth_m < a.to_depth_m))
        {
            return Err(ConfigError::Inconsistent {
                key: "layers".to_owned(),
                reason: "layers must not overlap".to_owned(),
            });
        }
        check_u32("lateral_segments", self.lateral_segments, 1, 200)
    }
}

impl Default for SoilParams {
    fn default() -> Self {
        Self {
            ground_y_m: -2.0,
            shaft_friction_pa: 20.0e3,
            toe_resistance_pa: 10.0e6,
            vibration_reduction: 0.8,
            axial_damping_n_s_per_m: 1.0e5,
            friction_velocity_m_per_s: 0.002,
            lateral_modulus_n_per_m3: 24.0e6,
            lateral_ultimate_n_per_m2: 50.0e3,
            lateral_curve_factor: 0.9,
            lateral_damping_n_s_per_m2: 8.6e5,
            lateral_segments: 10,
            layers: Vec::new(),
        }
    }
}
