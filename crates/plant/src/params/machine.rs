//! The machine's rigid bodies: link lengths and gravity, masses and joint limits, the gripped pile.

use serde::{Deserialize, Serialize};
use sheetpiler_core::validate::{ConfigError, check_f64, check_finite, check_positive};

/// Link lengths (notes §a test geometry) and gravity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GeometryParams {
    /// Boom foot pin to boom/arm pin, l1.
    pub boom_length_m: f64,
    /// Boom/arm pin to boom end P (arm/piler pin), l2.
    pub arm_length_m: f64,
    /// Gravitational acceleration.
    pub gravity_m_per_s2: f64,
}

/// Mass, centre of mass (in the body's own frame) and inertia about the centre of mass.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyMass {
    /// Mass.
    pub mass_kg: f64,
    /// Centre of mass in the body frame (x along the body's reference axis, y 90° CCW).
    pub com_m: [f64; 2],
    /// Moment of inertia about the centre of mass.
    pub inertia_kg_m2: f64,
}

/// Mass properties of the three moving bodies and the joint pin friction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BodyParams {
    /// Boom, frame at the boom foot pin, x towards the boom/arm pin.
    pub boom: BodyMass,
    /// Arm, frame at the boom/arm pin, x towards P.
    pub arm: BodyMass,
    /// Piler unit (gripper and vibrator, without the pile), frame at P, x along the pile normal.
    pub piler: BodyMass,
    /// Viscous pin friction of joints 1, 2, 3.
    pub joint_damping_n_m_s_per_rad: [f64; 3],
    /// Lower mechanical joint limits of φ1, φ2, φ3.
    pub joint_min_deg: [f64; 3],
    /// Upper mechanical joint limits of φ1, φ2, φ3.
    pub joint_max_deg: [f64; 3],
    /// Stiffness of the joint end stops.
    pub joint_stop_stiffness_n_m_per_rad: f64,
    /// Damping of the joint end stops (acts only while in contact).
    pub joint_stop_damping_n_m_s_per_rad: f64,
}

/// The gripped sheet pile: a slender steel rod on the piler's axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PileParams {
    /// Mass per metre of pile (AU16: 86 kg/m).
    pub mass_per_length_kg_per_m: f64,
    /// Total pile length.
    pub length_m: f64,
    /// Clamp point in the piler frame, from P (the pile axis passes through it).
    pub clamp_offset_m: [f64; 2],
    /// Length of pile above the clamp (the rest hangs below, towards the tip).
    pub above_clamp_m: f64,
    /// Soil-contact perimeter for shaft friction.
    pub perimeter_m: f64,
    /// Steel cross-section at the toe for toe resistance.
    pub toe_area_m2: f64,
}

impl GeometryParams {
    /// Checks the section; keys relative to `[geometry]`.
    pub(super) fn validate(&self) -> Result<(), ConfigError> {
        check_positive("boom_length_m", self.boom_length_m)?;
        check_positive("arm_length_m", self.arm_length_m)?;
        check_f64("gravity_m_per_s2", self.gravity_m_per_s2, 0.0, 100.0, false)
    }
}

impl BodyMass {
    /// Checks one body; keys relative to its table.
    fn validate(&self) -> Result<(), ConfigError> {
        check_positive("mass_kg", self.mass_kg)?;
        check_finite("com_m", &self.com_m)?;
        check_positive("inertia_kg_m2", self.inertia_kg_m2)
    }
}

impl BodyParams {
    /// Checks the section; keys relative to `[bodies]`.
    pub(super) fn validate(&self) -> Result<(), ConfigError> {
        for (name, body) in [
            ("boom", &self.boom),
            ("arm", &self.arm),
            ("piler", &self.piler),
        ] {
            body.validate().map_err(|e| e.within(name))?;
        }
        for (i, d) in self.joint_damping_n_m_s_per_rad.into_iter().enumerate() {
            check_f64(
                &format!("joint_damping_n_m_s_per_rad[{i}]"),
                d,
                0.0,
                1e9,
                false,
            )?;
        }
        for (i, (lo, hi)) in self
            .joint_min_deg
            .into_iter()
            .zip(self.joint_max_deg)
            .enumerate()
        {
            check_f64(&format!("joint_min_deg[{i}]"), lo, -360.0, 360.0, false)?;
            check_f64(&format!("joint_max_deg[{i}]"), hi, -360.0, 360.0, false)?;
            if lo >= hi {
                return Err(ConfigError::Inconsistent {
                    key: format!("joint_max_deg[{i}]"),
                    reason: "each upper joint limit must exceed the lower one".to_owned(),
                });
            }
        }
        check_positive(
            "joint_stop_stiffness_n_m_per_rad",
            self.joint_stop_stiffness_n_m_per_rad,
        )?;
        check_f64(
            "joint_stop_damping_n_m_s_per_rad",
            self.joint_stop_damping_n_m_s_per_rad,
            0.0,
            1e10,
            false,
        )
    }
}

impl PileParams {
    /// Checks the section; keys relative to `[pile]`.
    pub(super) fn validate(&self) -> Result<(), ConfigError> {
        check_f64(
            "mass_per_length_kg_per_m",
            self.mass_per_length_kg_per_m,
            0.0,
            1e4,
            false,
        )?;
        check_positive("length_m", self.length_m)?;
        check_finite("clamp_offset_m", &self.clamp_offset_m)?;
        check_f64(
            "above_clamp_m",
            self.above_clamp_m,
            0.0,
            self.length_m,
            false,
        )?;
        if self.length_m - self.above_clamp_m <= 0.0 {
            return Err(ConfigError::Inconsistent {
                key: "above_clamp_m".to_owned(),
                reason: "no pile length is left below the clamp".to_owned(),
            });
        }
        check_positive("perimeter_m", self.perimeter_m)?;
        check_positive("toe_area_m2", self.toe_area_m2)
    }
}

impl Default for GeometryParams {
    fn default() -> Self {
        Self {
            boom_length_m: 5.70,
            arm_length_m: 2.90,
            gravity_m_per_s2: 9.81,
        }
    }
}

impl Default for BodyParams {
    fn default() -> Self {
        Self {
            boom: BodyMass {
                mass_kg: 1670.0,
                com_m: [2.60, 0.30],
                inertia_kg_m2: 4500.0,
            },
            arm: BodyMass {
                mass_kg: 1044.0,
                com_m: [1.00, 0.10],
                inertia_kg_m2: 1200.0,
            },
            piler: BodyMass {
                mass_kg: 2500.0,
                com_m: [-0.25, -0.60],
                inertia_kg_m2: 750.0,
            },
            joint_damping_n_m_s_per_rad: [2000.0, 1000.0, 500.0],
            joint_min_deg: [-25.0, -160.0, -20.0],
            joint_max_deg: [60.0, -30.0, 150.0],
            joint_stop_stiffness_n_m_per_rad: 1.0e8,
            joint_stop_damping_n_m_s_per_rad: 1.0e6,
        }
    }
}

impl Default for PileParams {
    fn default() -> Self {
        Self {
            mass_per_length_kg_per_m: 86.0,
            length_m: 5.0,
            clamp_offset_m: [0.0, -0.80],
            above_clamp_m: 1.0,
            perimeter_m: 1.5,
            toe_area_m2: 0.011,
        }
    }
}
