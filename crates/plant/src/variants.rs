//! Seeded plant variants for the robustness matrix: machines, ground and operating points
//! the controller's configuration never sees.
//!
//! A [`Variant`] is drawn from one `u64` seed ([`Variant::generate`]) and turned into plant
//! parameters ([`Variant::plant_params`]); the controller keeps its nominal configuration
//! (it only learns the operating point: θd, feed rate, stroke length, as an operator would
//! set them). The same seed always gives the same variant, so any case of the matrix can be
//! rerun from its seed. Ranges (uniform unless marked log-uniform, each drawn independently):
//!
//! | what | range |
//! | --- | --- |
//! | dead band, per valve and per direction | × 0.85 … 1.15 of `valves.deadband_ma` ([`DEADBAND_SCALE`]) |
//! | flow gain, per valve and per direction | × 0.8 … 1.2 ([`FLOW_SCALE`]) |
//! | spool time constant, per valve | 10 … 50 ms ([`SPOOL_TIME_CONSTANT_S`]) |
//! | effective bulk modulus | 0.5 … 1.2 GPa ([`BULK_MODULUS_PA`]) |
//! | cylinder friction, per cylinder | × 0.5 … 2, log-uniform ([`FRICTION_SCALE`]) |
//! | boom, arm, piler mass and inertia, per body | × 0.9 … 1.1 ([`BODY_MASS_SCALE`]) |
//! | pile mass per metre | × 1 … 1.5 ([`PILE_MASS_SCALE`]: a heavier section than the AU16) |
//! | shaft friction, toe resistance, lateral modulus, lateral ultimate, each | × 0.5 … 2, log-uniform ([`SOIL_SCALE`]) |
//! | layered soil (probability [`LAYERED_PROBABILITY`]) | 1–2 bands 0.3–1.5 m thick between 0 and 5 m, × 0.5 … 2 log-uniform |
//! | boulder (probability [`BOULDER_PROBABILITY`]) | stiffness and resistance × 5 … 10 ([`BOULDER_FACTOR`]) over [`BOULDER_THICKNESS_M`] at a random depth the toe passes in the stroke |
//! | sensor noise (inclinometers, stroke sensors, pressure transmitters), each | × 1 … 2 of the data sheet ([`NOISE_SCALE`]; the pressures' from a stream of their own, [`PRESSURE_NOISE_STREAM`]) |
//! | sensor transport delay (inclinometers, stroke sensors) | 0 … 20 ms ([`SENSOR_DELAY_S`]) |
//! | initial pile tilt | θd ± 2° ([`INITIAL_TILT_DEG`]) |
//!
//! The operating envelope: feed 1 … 6 m/min ([`FEED_RATE_M_PER_MIN`]); θd −10° … +10°
//! ([`THETA_D_DEG`]); the stroke starts at P of A, A′, A″ or B of the kinematics notes
//! ([`StrokeStart`]); 2 or 4 m long where reachable ([`stroke_reachable`]: every cylinder
//! 5 cm inside its stroke, every joint inside its range, P inside the annulus, the clamp
//! 0.3 m above the ground at the end; a 4 m stroke that is not reachable becomes 2 m, and a
//! θd for which 2 m is not either is drawn again); the pile toe from 0.3 m embedded to 1 m
//! above the ground ([`TOE_EMBED_M`]).

use nalgebra::{Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::geometry::{self, CylinderPins, Posture};
use super::params::{ConfigError, PlantParams, SoilLayer, ValveTrim};

/// Dead band multiplier range.
pub const DEADBAND_SCALE: (f64, f64) = (0.85, 1.15);
/// Flow gain multiplier range.
pub const FLOW_SCALE: (f64, f64) = (0.8, 1.2);
/// Spool time constant range, s.
pub const SPOOL_TIME_CONSTANT_S: (f64, f64) = (0.010, 0.050);
/// Effective bulk modulus range, Pa.
pub const BULK_MODULUS_PA: (f64, f64) = (0.5e9, 1.2e9);
/// Cylinder friction multiplier range (log-uniform).
pub const FRICTION_SCALE: (f64, f64) = (0.5, 2.0);
/// Body mass multiplier range.
pub const BODY_MASS_SCALE: (f64, f64) = (0.9, 1.1);
/// Pile mass multiplier range.
pub const PILE_MASS_SCALE: (f64, f64) = (1.0, 1.5);
/// Soil property multiplier range (log-uniform).
pub const SOIL_SCALE: (f64, f64) = (0.5, 2.0);
/// Probability of layered soil.
pub const LAYERED_PROBABILITY: f64 = 0.5;
/// Probability of a boulder in the stroke.
pub const BOULDER_PROBABILITY: f64 = 0.3;
/// Largest pin displacement from the drawing in each coordinate, m
/// ([`Variant::with_moved_pins`]).
pub const PIN_MOVE_M: f64 = 0.015;
/// Boulder stiffness/resistance multiplier range.
pub const BOULDER_FACTOR: (f64, f64) = (5.0, 10.0);
/// Boulder thickness, m.
pub const BOULDER_THICKNESS_M: f64 = 0.3;
/// Sensor noise multiplier range.
///
/// The pressure transmitters' multiplier comes from a stream of its own
/// ([`PRESSURE_NOISE_STREAM`]): they came after the matrix's other draws, and every earlier
/// seed keeps its variant.
pub const NOISE_SCALE: (f64, f64) = (1.0, 2.0);
/// Seed offset (`seed ^ this`) of the pressure transmitters' noise multiplier ("PRNS").
pub const PRESSURE_NOISE_STREAM: u64 = 0x5052_4E53;
/// Sensor transport delay range, s.
pub const SENSOR_DELAY_S: (f64, f64) = (0.0, 0.020);
/// Initial tilt of the pile from θd, degrees (±).
pub const INITIAL_TILT_DEG: f64 = 2.0;
/// Feed rate range, m/min.
pub const FEED_RATE_M_PER_MIN: (f64, f64) = (1.0, 6.0);
/// Line angle range, degrees.
pub const THETA_D_DEG: (f64, f64) = (-10.0, 10.0);
/// Toe embedment at the start, m (negative: above the ground).
pub const TOE_EMBED_M: (f64, f64) = (-1.0, 0.3);
/// Stroke lengths tried, m (the longer where reachable).
pub const STROKE_LENGTHS_M: [f64; 2] = [2.0, 4.0];

/// Where the stroke starts: P of the kinematics notes' test strokes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum StrokeStart {
    /// A: P = (5.5, 2.5).
    A,
    /// A′: P = (5.8, 2.0).
    A1,
    /// A″: P = (5.2, 2.8).
    A2,
    /// B: P = (6.5, 5.0) (the arm starts pointing up and crosses the line normal).
    B,
}

impl StrokeStart {
    /// All four.
    pub const ALL: [StrokeStart; 4] = [Self::A, Self::A1, Self::A2, Self::B];

    /// P at the start, m (boom foot frame).
    #[must_use]
    pub fn boom_end_m(self) -> [f64; 2] {
        match self {
            Self::A => [5.5, 2.5],
            Self::A1 => [5.8, 2.0],
            Self::A2 => [5.2, 2.8],
            Self::B => [6.5, 5.0],
        }
    }

    /// Name on the command line: `A`, `A1` (A′), `A2` (A″), `B`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::A => "A",
            Self::A1 => "A1",
            Self::A2 => "A2",
            Self::B => "B",
        }
    }
}

impl std::str::FromStr for StrokeStart {
    type Err = VariantError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|v| v.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| VariantError::Unknown(format!("stroke start `{s}` (A, A1, A2, B)")))
    }
}

/// The ground: a named preset or the variant's own draw.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum SoilPreset {
    /// The plant's default ground.
    Nominal,
    /// Every property × 0.5.
    Soft,
    /// Every property × 2.
    Stiff,
    /// Nominal above 1 m, × 2 from 1 to 2 m, × 0.5 from 2 to 3 m, × 1.5 below.
    Layered,
    /// Drawn from the variant seed (the matrix).
    Variant,
}

impl SoilPreset {
    /// All presets.
    pub const ALL: [SoilPreset; 5] = [
        Self::Nominal,
        Self::Soft,
        Self::Stiff,
        Self::Layered,
        Self::Variant,
    ];

    /// Name on the command line.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Nominal => "nominal",
            Self::Soft => "soft",
            Self::Stiff => "stiff",
            Self::Layered => "layered",
            Self::Variant => "variant",
        }
    }
}

impl std::str::FromStr for SoilPreset {
    type Err = VariantError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|v| v.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| {
                VariantError::Unknown(format!(
                    "soil preset `{s}` (nominal, soft, stiff, layered, variant)"
                ))
            })
    }
}

/// Errors of variants.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum VariantError {
    /// A name that is not one of the choices.
    #[error("unknown {0}")]
    Unknown(String),
    /// The operating point is outside what the plant can start from.
    #[error("operating point: {0}")]
    OperatingPoint(String),
    /// The resulting parameters are invalid.
    #[error("plant parameters: {0}")]
    Params(#[from] ConfigError),
}

/// The operating point: what the operator sets and where the stroke starts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OperatingPoint {
    /// Commanded feed rate, m/min.
    pub feed_rate_m_per_min: f64,
    /// Line angle θd, degrees.
    pub theta_d_deg: f64,
    /// Stroke start.
    pub start: StrokeStart,
    /// Stroke length, m.
    pub stroke_m: f64,
    /// Toe embedment at the start, m (negative above the ground).
    pub toe_embed_m: f64,
}

impl Default for OperatingPoint {
    /// The README's stroke: A, 3 m/min, θd = 0, 2 m, toe 0.3 m in the ground.
    fn default() -> Self {
        Self {
            feed_rate_m_per_min: 3.0,
            theta_d_deg: 0.0,
            start: StrokeStart::A,
            stroke_m: 2.0,
            toe_embed_m: 0.3,
        }
    }
}

/// How one machine differs from the configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MachineVariant {
    /// Per valve (boom, arm, tilt): dead band and flow per direction, spool lag.
    pub valve_trim: [ValveTrim; 3],
    /// Effective bulk modulus, Pa.
    pub bulk_modulus_pa: f64,
    /// Cylinder friction multipliers (boom, arm, tilt).
    pub friction_scale: [f64; 3],
    /// Mass and inertia multipliers (boom, arm, piler).
    pub body_mass_scale: [f64; 3],
    /// Pile mass multiplier.
    pub pile_mass_scale: f64,
    /// Sensor noise multipliers (inclinometers, stroke sensors, pressure transmitters).
    pub noise_scale: [f64; 3],
    /// Sensor transport delays (inclinometers, stroke sensors), s.
    pub sensor_delay_s: [f64; 2],
    /// Initial pile tilt from θd, degrees.
    pub initial_tilt_deg: f64,
    /// Per cylinder (boom, arm, tilt): how far its pins lie from the drawing's, m, as
    /// `[A x, A y, B x, B y]` (commissioning's variants, [`Variant::with_moved_pins`]; zero
    /// in the matrix).
    #[serde(default)]
    pub pins_moved_m: [[f64; 4]; 3],
}

impl Default for MachineVariant {
    /// The twin of the configuration (no deviation; the default plant's 1.5° initial tilt):
    /// a base to change one thing at a time.
    fn default() -> Self {
        Self {
            valve_trim: [
                ValveTrim::default(),
                ValveTrim::default(),
                ValveTrim::default(),
            ],
            bulk_modulus_pa: PlantParams::default().hydraulics.bulk_modulus_pa,
            friction_scale: [1.0; 3],
            body_mass_scale: [1.0; 3],
            pile_mass_scale: 1.0,
            noise_scale: [1.0; 3],
            sensor_delay_s: [0.0; 2],
            initial_tilt_deg: 1.5,
            pins_moved_m: [[0.0; 4]; 3],
        }
    }
}

/// The variant's own ground (used with [`SoilPreset::Variant`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroundVariant {
    /// Multipliers of shaft friction, toe resistance, lateral modulus, lateral ultimate.
    pub scale: [f64; 4],
    /// Bands of different soil.
    pub layers: Vec<SoilLayer>,
}

/// A boulder: a band of stiffer ground.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Boulder {
    /// Depth of its top below the surface, m.
    pub depth_m: f64,
    /// Stiffness and resistance multiplier.
    pub factor: f64,
}

/// One case of the matrix.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Variant {
    /// The seed it was drawn from (0 for the nominal case).
    pub seed: u64,
    /// Operating point.
    pub point: OperatingPoint,
    /// The machine; `None` is the twin of the configuration.
    pub machine: Option<MachineVariant>,
    /// Which ground.
    pub soil: SoilPreset,
    /// The variant's drawn ground (for [`SoilPreset::Variant`]).
    pub ground: GroundVariant,
    /// A boulder, if any.
    pub boulder: Option<Boulder>,
    /// Coulomb seal friction set on every cylinder, N (0: the configuration's, none). Not
    /// drawn: a sensitivity of the model that `sheetpilerd matrix --cylinder-coulomb-n` sets
    /// on every variant (docs/robustness.md, "The plant's damping").
    #[serde(default)]
    pub cylinder_coulomb_n: f64,
}

fn uniform(rng: &mut ChaCha8Rng, (lo, hi): (f64, f64)) -> f64 {
    if hi > lo {
        rng.random_range(lo..hi)
    } else {
        lo
    }
}

fn log_uniform(rng: &mut ChaCha8Rng, (lo, hi): (f64, f64)) -> f64 {
    uniform(rng, (lo.ln(), hi.ln())).exp()
}

impl Variant {
    /// The README's stroke on the twin plant.
    #[must_use]
    pub fn nominal() -> Self {
        Self {
            seed: 0,
            point: OperatingPoint::default(),
            machine: None,
            soil: SoilPreset::Nominal,
            ground: GroundVariant {
                scale: [1.0; 4],
                layers: Vec::new(),
            },
            boulder: None,
            cylinder_coulomb_n: 0.0,
        }
    }

    /// The same variant with every cylinder's pins moved from the drawing by up to
    /// ±[`PIN_MOVE_M`] in each coordinate (welded brackets as built, not as drawn), drawn from
    /// a stream of its own so that the rest of the variant stays as [`Variant::generate`]
    /// drew it.
    #[must_use]
    pub fn with_moved_pins(mut self) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ 0x70_1e5_u64);
        let mut machine = self.machine.take().unwrap_or_default();
        for pins in &mut machine.pins_moved_m {
            for d in pins.iter_mut() {
                *d = rng.random_range(-PIN_MOVE_M..=PIN_MOVE_M);
            }
        }
        self.machine = Some(machine);
        self
    }

    /// Draws a variant from `seed` (see the module docs for the ranges).
    #[must_use]
    pub fn generate(seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let base = PlantParams::default();
        // Operating point first, so the stroke's depth range is known for the boulder.
        let feed = uniform(&mut rng, FEED_RATE_M_PER_MIN);
        let start = StrokeStart::ALL
            .get(rng.random_range(0..StrokeStart::ALL.len()))
            .copied()
            .unwrap_or(StrokeStart::A);
        let want_long = rng.random_bool(0.5);
        let toe = uniform(&mut rng, TOE_EMBED_M);
        let mut theta = uniform(&mut rng, THETA_D_DEG);
        let mut stroke = STROKE_LENGTHS_M[0];
        for _ in 0..50 {
            let p = OperatingPoint {
                feed_rate_m_per_min: feed,
                theta_d_deg: theta,
                start,
                stroke_m: STROKE_LENGTHS_M[1],
                toe_embed_m: toe,
            };
            if want_long && stroke_reachable(&base, &p) {
                stroke = STROKE_LENGTHS_M[1];
                break;
            }
            if stroke_reachable(
                &base,
                &OperatingPoint {
                    stroke_m: STROKE_LENGTHS_M[0],
                    ..p
                },
            ) {
                break;
            }
            theta = uniform(&mut rng, THETA_D_DEG);
        }
        let point = OperatingPoint {
            feed_rate_m_per_min: feed,
            theta_d_deg: theta,
            start,
            stroke_m: stroke,
            toe_embed_m: toe,
        };

        let mut trim = || ValveTrim {
            deadband_scale: [
                uniform(&mut rng, DEADBAND_SCALE),
                uniform(&mut rng, DEADBAND_SCALE),
            ],
            flow_scale: [uniform(&mut rng, FLOW_SCALE), uniform(&mut rng, FLOW_SCALE)],
            spool_time_constant_s: Some(uniform(&mut rng, SPOOL_TIME_CONSTANT_S)),
        };
        let valve_trim = [trim(), trim(), trim()];
        let machine = MachineVariant {
            valve_trim,
            bulk_modulus_pa: uniform(&mut rng, BULK_MODULUS_PA),
            friction_scale: [(); 3].map(|()| log_uniform(&mut rng, FRICTION_SCALE)),
            body_mass_scale: [(); 3].map(|()| uniform(&mut rng, BODY_MASS_SCALE)),
            pile_mass_scale: uniform(&mut rng, PILE_MASS_SCALE),
            noise_scale: [
                uniform(&mut rng, NOISE_SCALE),
                uniform(&mut rng, NOISE_SCALE),
                uniform(
                    &mut ChaCha8Rng::seed_from_u64(seed ^ PRESSURE_NOISE_STREAM),
                    NOISE_SCALE,
                ),
            ],
            sensor_delay_s: [(); 2].map(|()| uniform(&mut rng, SENSOR_DELAY_S)),
            initial_tilt_deg: uniform(&mut rng, (-INITIAL_TILT_DEG, INITIAL_TILT_DEG)),
            pins_moved_m: [[0.0; 4]; 3],
        };
        let scale = [(); 4].map(|()| log_uniform(&mut rng, SOIL_SCALE));
        let mut layers = Vec::new();
        if rng.random_bool(LAYERED_PROBABILITY) {
            let n = rng.random_range(1..=2_u32);
            let mut top = 0.0;
            for _ in 0..n {
                let from = top + uniform(&mut rng, (0.0, 1.5));
                let to = from + uniform(&mut rng, (0.3, 1.5));
                layers.push(SoilLayer {
                    from_depth_m: from,
                    to_depth_m: to,
                    factor: log_uniform(&mut rng, SOIL_SCALE),
                });
                top = to;
            }
        }
        let boulder = if rng.random_bool(BOULDER_PROBABILITY) {
            let (d0, d1) = point.toe_depth_range_m();
            let lo = d0.max(0.05);
            let hi = (d1 - BOULDER_THICKNESS_M).max(lo);
            Some(Boulder {
                depth_m: uniform(&mut rng, (lo, hi)),
                factor: uniform(&mut rng, BOULDER_FACTOR),
            })
        } else {
            None
        };
        Self {
            seed,
            point,
            machine: Some(machine),
            soil: SoilPreset::Variant,
            ground: GroundVariant { scale, layers },
            boulder,
            cylinder_coulomb_n: 0.0,
        }
    }

    /// The plant parameters of this case (noise seed `noise_seed`).
    ///
    /// # Errors
    /// [`VariantError`] when the start posture is not reachable or a value is invalid.
    pub fn plant_params(&self, noise_seed: u64) -> Result<PlantParams, VariantError> {
        let mut p = PlantParams {
            seed: noise_seed,
            ..PlantParams::default()
        };
        let pt = &self.point;
        p.initial.boom_end_m = pt.start.boom_end_m();
        let tilt = self.machine.as_ref().map_or(1.5, |m| m.initial_tilt_deg);
        p.initial.theta_deg = pt.theta_d_deg + tilt;
        if let Some(m) = &self.machine {
            p.valve_trim = m.valve_trim.clone();
            p.hydraulics.bulk_modulus_pa = m.bulk_modulus_pa;
            for (c, f) in [
                &mut p.cylinders.boom,
                &mut p.cylinders.arm,
                &mut p.cylinders.tilt,
            ]
            .into_iter()
            .zip(m.friction_scale)
            {
                c.friction_n_s_per_m *= f;
            }
            for (b, f) in [&mut p.bodies.boom, &mut p.bodies.arm, &mut p.bodies.piler]
                .into_iter()
                .zip(m.body_mass_scale)
            {
                b.mass_kg *= f;
                b.inertia_kg_m2 *= f;
            }
            p.pile.mass_per_length_kg_per_m *= m.pile_mass_scale;
            p.sensors.inclinometer.noise_deg *= m.noise_scale[0];
            p.sensors.stroke.noise_m *= m.noise_scale[1];
            p.sensors.pressure.noise_bar *= m.noise_scale[2];
            p.sensors.inclinometer.delay_s = m.sensor_delay_s[0];
            p.sensors.stroke.delay_s = m.sensor_delay_s[1];
            for (c, d) in [
                &mut p.cylinders.boom,
                &mut p.cylinders.arm,
                &mut p.cylinders.tilt,
            ]
            .into_iter()
            .zip(m.pins_moved_m)
            {
                c.pin_a_m = [c.pin_a_m[0] + d[0], c.pin_a_m[1] + d[1]];
                c.pin_b_m = [c.pin_b_m[0] + d[2], c.pin_b_m[1] + d[3]];
            }
        }
        // Any value but 0 is set, and the plant's validation refuses a bad one by its key.
        if self.cylinder_coulomb_n != 0.0 {
            for c in [
                &mut p.cylinders.boom,
                &mut p.cylinders.arm,
                &mut p.cylinders.tilt,
            ] {
                c.coulomb_friction_n = self.cylinder_coulomb_n;
            }
        }
        let s = &mut p.soil;
        let (scale, mut layers) = match self.soil {
            SoilPreset::Nominal => ([1.0; 4], Vec::new()),
            SoilPreset::Soft => ([0.5; 4], Vec::new()),
            SoilPreset::Stiff => ([2.0; 4], Vec::new()),
            SoilPreset::Layered => (
                [1.0; 4],
                vec![
                    SoilLayer {
                        from_depth_m: 1.0,
                        to_depth_m: 2.0,
                        factor: 2.0,
                    },
                    SoilLayer {
                        from_depth_m: 2.0,
                        to_depth_m: 3.0,
                        factor: 0.5,
                    },
                    SoilLayer {
                        from_depth_m: 3.0,
                        to_depth_m: 100.0,
                        factor: 1.5,
                    },
                ],
            ),
            SoilPreset::Variant => (self.ground.scale, self.ground.layers.clone()),
        };
        s.shaft_friction_pa *= scale[0];
        s.toe_resistance_pa *= scale[1];
        s.lateral_modulus_n_per_m3 *= scale[2];
        s.lateral_ultimate_n_per_m2 *= scale[3];
        if let Some(b) = self.boulder {
            layers = with_band(
                &layers,
                SoilLayer {
                    from_depth_m: b.depth_m,
                    to_depth_m: b.depth_m + BOULDER_THICKNESS_M,
                    factor: b.factor,
                },
            );
        }
        s.layers = layers;
        // The ground where the toe is embedded by `toe_embed_m` at the start.
        let tip_y = initial_tip_y_m(&p)?;
        p.soil.ground_y_m = tip_y + pt.toe_embed_m;
        p.validate()?;
        Ok(p)
    }

    /// The command-line flags of `sheetpilerd simulate` that rerun this case. The numbers are
    /// written exactly (the shortest decimal that reads back as the same f64): rounded ones
    /// ran a neighbouring case, and a case near a threshold then ended differently from the
    /// one the matrix reported.
    #[must_use]
    pub fn flags(&self) -> String {
        let pt = &self.point;
        let mut f = format!(
            "--feed-rate-m-per-min {} --theta-d-deg={} --start {} --stroke-m {} --toe-embed-m={} --soil {}",
            pt.feed_rate_m_per_min,
            pt.theta_d_deg,
            pt.start.name(),
            pt.stroke_m,
            pt.toe_embed_m,
            self.soil.name()
        );
        if let Some(b) = self.boulder {
            f += &format!(
                " --boulder-depth-m {} --boulder-factor {}",
                b.depth_m, b.factor
            );
        }
        if self.cylinder_coulomb_n > 0.0 {
            f += &format!(" --cylinder-coulomb-n {}", self.cylinder_coulomb_n);
        }
        match (&self.machine, self.seed) {
            (Some(_), 0) => f += " (a hand-built machine: not a seed)",
            (Some(_), seed) => f += &format!(" --variant-seed {seed}"),
            (None, _) => {}
        }
        f
    }
}

impl OperatingPoint {
    /// Toe depths at the start and at the end of the stroke, m below the surface.
    #[must_use]
    pub fn toe_depth_range_m(&self) -> (f64, f64) {
        let c = self.theta_d_deg.to_radians().cos();
        (self.toe_embed_m, self.toe_embed_m + self.stroke_m * c)
    }
}

/// `layers` with `band` laid over them (overlapped parts of other layers are cut away).
fn with_band(layers: &[SoilLayer], band: SoilLayer) -> Vec<SoilLayer> {
    let mut out = Vec::new();
    for l in layers {
        if l.to_depth_m <= band.from_depth_m || l.from_depth_m >= band.to_depth_m {
            out.push(l.clone());
            continue;
        }
        if l.from_depth_m < band.from_depth_m {
            out.push(SoilLayer {
                to_depth_m: band.from_depth_m,
                ..l.clone()
            });
        }
        if l.to_depth_m > band.to_depth_m {
            out.push(SoilLayer {
                from_depth_m: band.to_depth_m,
                ..l.clone()
            });
        }
    }
    out.push(band);
    out.sort_by(|a, b| a.from_depth_m.total_cmp(&b.from_depth_m));
    out
}

/// The pile toe's height at the plant's initial posture.
fn initial_tip_y_m(p: &PlantParams) -> Result<f64, VariantError> {
    let ini = &p.initial;
    let (phi1, phi2) = geometry::boom_arm_inverse(
        &p.geometry,
        Vector2::new(ini.boom_end_m[0], ini.boom_end_m[1]),
    )
    .ok_or_else(|| VariantError::OperatingPoint("the stroke start is out of reach".into()))?;
    let theta = ini.theta_deg.to_radians();
    let posture = Posture::new(&p.geometry, Vector3::new(phi1, phi2, theta - phi1 - phi2));
    Ok(geometry::pile_points(&p.pile, &posture).tip_m.y)
}

/// At the start of `point`'s stroke on the machine `p`: the boom angle's and the boom
/// cylinder's rate of change per metre fed along the line, (dφ1/dd rad/m, dz1/dd m/m);
/// `None` out of reach. (What an operator driving the boom by hand has to know.)
#[must_use]
pub fn boom_rates_per_feed(p: &PlantParams, point: &OperatingPoint) -> Option<(f64, f64)> {
    let theta = point.theta_d_deg.to_radians();
    let e_d = Vector2::new(theta.sin(), -theta.cos());
    let p0 = Vector2::from(point.start.boom_end_m());
    let h = 1e-3;
    let (a, _) = geometry::boom_arm_inverse(&p.geometry, p0)?;
    let (b, _) = geometry::boom_arm_inverse(&p.geometry, p0 + e_d * h)?;
    let pins = CylinderPins::from_params(&p.cylinders.boom);
    let dz = pins.kinematics(b).length_m - pins.kinematics(a).length_m;
    Some(((b - a) / h, dz / h))
}

/// Margin every cylinder keeps from its end stops along a reachable stroke, m.
pub const REACH_CYLINDER_MARGIN_M: f64 = 0.05;
/// Height the clamp keeps above the ground at the end of a reachable stroke, m.
pub const REACH_CLAMP_CLEARANCE_M: f64 = 0.3;

/// Whether the plant `p` can drive the stroke of `point`: along the line from P every 5 cm,
/// P inside the annulus (1 % margin), every joint within its range and every cylinder
/// [`REACH_CYLINDER_MARGIN_M`] inside its stroke with θ = θd; at the end the clamp at least
/// [`REACH_CLAMP_CLEARANCE_M`] above the ground.
#[must_use]
pub fn stroke_reachable(p: &PlantParams, point: &OperatingPoint) -> bool {
    let g = &p.geometry;
    let theta = point.theta_d_deg.to_radians();
    let e_d = Vector2::new(theta.sin(), -theta.cos());
    let p0 = Vector2::from(point.start.boom_end_m());
    let pins = [
        (
            CylinderPins::from_params(&p.cylinders.boom),
            &p.cylinders.boom,
        ),
        (
            CylinderPins::from_params(&p.cylinders.arm),
            &p.cylinders.arm,
        ),
        (
            CylinderPins::from_params(&p.cylinders.tilt),
            &p.cylinders.tilt,
        ),
    ];
    let (outer, inner) = (
        g.boom_length_m + g.arm_length_m,
        (g.boom_length_m - g.arm_length_m).abs(),
    );
    let below_clamp = p.pile.length_m - p.pile.above_clamp_m;
    let (_, end_depth) = point.toe_depth_range_m();
    if end_depth > below_clamp * theta.cos() - REACH_CLAMP_CLEARANCE_M {
        return false;
    }
    let n = (point.stroke_m / 0.05).ceil().max(1.0);
    // n ≤ 4/0.05 for the matrix's strokes; bounded for any input.
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let steps = n.min(10_000.0) as u32;
    (0..=steps).all(|k| {
        let pt = p0 + e_d * (point.stroke_m * f64::from(k) / f64::from(steps));
        let r = pt.norm();
        if r >= outer * 0.99 || r <= inner * 1.01 {
            return false;
        }
        let Some((phi1, phi2)) = geometry::boom_arm_inverse(g, pt) else {
            return false;
        };
        let phi3 = geometry::wrap(theta - phi1 - phi2);
        let b = &p.bodies;
        [phi1, phi2, phi3]
            .into_iter()
            .zip(pins.iter())
            .zip(b.joint_min_deg.into_iter().zip(b.joint_max_deg))
            .all(|((phi, (pin, c)), (lo, hi))| {
                let x = pin.kinematics(phi).length_m - c.retracted_length_m;
                (lo.to_radians()..=hi.to_radians()).contains(&phi)
                    && x >= REACH_CYLINDER_MARGIN_M
                    && x <= c.stroke_m - REACH_CYLINDER_MARGIN_M
            })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::swing::Pulse;

    /// Peak-to-peak of θ (°) over 6–8 s after a 0.15 s tilt pulse, pile hanging 0.5 m above
    /// the ground, with `coulomb_n` of dry seal friction on every cylinder.
    fn hanging_swing_deg(coulomb_n: f64) -> f64 {
        let mut v = Variant::nominal();
        v.point.toe_embed_m = -0.5;
        v.cylinder_coulomb_n = coulomb_n;
        let theta =
            crate::swing::theta_after_pulse_deg(v.plant_params(1).unwrap(), Pulse::TILT, 8.0)
                .unwrap();
        let late = theta.iter().filter(|(t, _)| *t >= 6.0).map(|(_, th)| *th);
        late.clone().fold(f64::NEG_INFINITY, f64::max) - late.fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn dry_seal_friction_damps_the_hanging_swing_and_is_off_by_default() {
        assert!(
            PlantParams::default()
                .cylinders
                .tilt
                .coulomb_friction_n
                .abs()
                < f64::EPSILON
        );
        // Viscous friction alone (the configured plant): the swing is still there after 5 s
        // (damping ratio ≈ 0.01, docs/robustness.md); 2 kN of dry friction stops it.
        let viscous = hanging_swing_deg(0.0);
        let dry = hanging_swing_deg(2000.0);
        assert!(viscous > 0.1, "viscous-only swing {viscous:.3}°");
        assert!(
            dry < 0.25 * viscous,
            "dry {dry:.3}° against viscous {viscous:.3}°"
        );
        // A bad value is refused by its key, not run.
        let mut v = Variant::nominal();
        v.cylinder_coulomb_n = -1.0;
        let e = v.plant_params(1).unwrap_err().to_string();
        assert!(e.contains("coulomb_friction_n"), "{e}");
        let mut p = PlantParams::default();
        p.cylinders.arm.coulomb_velocity_m_per_s = 0.0;
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("coulomb_velocity_m_per_s"), "{e}");
    }

    #[test]
    fn the_same_seed_gives_the_same_variant_and_ranges_hold() {
        assert_eq!(Variant::generate(7), Variant::generate(7));
        assert_ne!(Variant::generate(7), Variant::generate(8));
        let base = PlantParams::default();
        let (mut long, mut boulders, mut layered) = (0, 0, 0);
        let mut starts = std::collections::HashSet::new();
        let mut pressure_noise = Vec::new();
        for seed in 1..=300 {
            let v = Variant::generate(seed);
            let pt = v.point;
            assert!((1.0..=6.0).contains(&pt.feed_rate_m_per_min));
            assert!((-10.0..=10.0).contains(&pt.theta_d_deg));
            assert!((-1.0..=0.3).contains(&pt.toe_embed_m));
            assert!(stroke_reachable(&base, &pt), "seed {seed}: {pt:?}");
            starts.insert(pt.start);
            long += usize::from(pt.stroke_m > 3.0);
            let m = v.machine.as_ref().unwrap();
            for t in &m.valve_trim {
                assert!(t.deadband_scale.iter().all(|s| (0.85..=1.15).contains(s)));
                assert!(t.flow_scale.iter().all(|s| (0.8..=1.2).contains(s)));
                let tau = t.spool_time_constant_s.unwrap();
                assert!((0.010..=0.050).contains(&tau));
            }
            assert!((0.5e9..=1.2e9).contains(&m.bulk_modulus_pa));
            assert!(m.friction_scale.iter().all(|s| (0.5..=2.0).contains(s)));
            assert!(m.initial_tilt_deg.abs() <= 2.0);
            assert!(m.sensor_delay_s.iter().all(|d| (0.0..=0.02).contains(d)));
            assert!(m.noise_scale.iter().all(|s| (1.0..=2.0).contains(s)));
            pressure_noise.push(m.noise_scale[2]);
            if let Some(b) = v.boulder {
                boulders += 1;
                assert!((5.0..=10.0).contains(&b.factor));
                let (d0, d1) = pt.toe_depth_range_m();
                assert!(
                    b.depth_m >= d0.max(0.0) && b.depth_m <= d1,
                    "{b:?} {d0} {d1}"
                );
            }
            layered += usize::from(!v.ground.layers.is_empty());
            let p = v.plant_params(seed).unwrap();
            let plant = crate::Plant::new(p.clone()).unwrap();
            let t = plant.truth();
            assert!(
                (t.depth_m - pt.toe_embed_m).abs() < 1e-9,
                "{} {}",
                t.depth_m,
                pt.toe_embed_m
            );
            assert!((t.p_m[0] - pt.start.boom_end_m()[0]).abs() < 1e-9);
        }
        assert_eq!(starts.len(), 4);
        assert!(long > 30, "{long} long strokes");
        assert!((50..=130).contains(&boulders), "{boulders}");
        assert!((100..=200).contains(&layered), "{layered}");
        // The pressures' multiplier spans its range (its own stream, not a copy of another).
        let (lo, hi) = pressure_noise
            .iter()
            .fold((f64::INFINITY, 0.0_f64), |(lo, hi), &s| {
                (lo.min(s), hi.max(s))
            });
        assert!(lo < 1.1 && hi > 1.9, "{lo} {hi}");
    }

    #[test]
    fn a_boulder_cuts_the_layers_it_lies_in() {
        let layers = vec![SoilLayer {
            from_depth_m: 1.0,
            to_depth_m: 2.0,
            factor: 2.0,
        }];
        let out = with_band(
            &layers,
            SoilLayer {
                from_depth_m: 1.5,
                to_depth_m: 1.8,
                factor: 8.0,
            },
        );
        let spans: Vec<_> = out
            .iter()
            .map(|l| (l.from_depth_m, l.to_depth_m, l.factor))
            .collect();
        assert_eq!(
            spans,
            vec![(1.0, 1.5, 2.0), (1.5, 1.8, 8.0), (1.8, 2.0, 2.0)]
        );
    }

    #[test]
    fn the_nominal_variant_is_the_default_plant() {
        let p = Variant::nominal().plant_params(1).unwrap();
        let d = PlantParams::default();
        assert_eq!(p.valve_trim, d.valve_trim);
        assert!((p.soil.ground_y_m - d.soil.ground_y_m).abs() < 0.01);
        assert!((p.initial.theta_deg - 1.5).abs() < 1e-12);
        assert!(stroke_reachable(&d, &OperatingPoint::default()));
        // A 4 m stroke from A with the toe 0.3 m in the ground buries the clamp.
        let long = OperatingPoint {
            stroke_m: 4.0,
            ..OperatingPoint::default()
        };
        assert!(!stroke_reachable(&d, &long));
        assert!(stroke_reachable(
            &d,
            &OperatingPoint {
                toe_embed_m: -0.8,
                ..long
            }
        ));
    }
}
