//! Commissioning's linkage fit (issue 11's `calibrate linkage`): each cylinder joint's pin
//! triangle from a slow sweep of the joint, recorded as joint angle (inclinometers) against
//! pin-to-pin length (stroke sensor), fitted by Levenberg–Marquardt.
//!
//! What the sensors can tell: the length law z² = s1² + r2² − 2·s1·r2·cos(γ − φ) (eq 9)
//! depends on the two pin radii s1, r2 and the pin angle γ only. Turning both pins about the
//! joint axis by one angle changes nothing either sensor or the law sees, so the fit reports
//! the pins of its triangle nearest the drawing's ([`equivalent_pins_m`]): of all the pin
//! pairs that behave alike, the one that moved least.
//!
//! Why refuse: a sweep over a few degrees fits the points it has and says little about the
//! rest of the range (s1, r2 and γ trade off against each other). The fit's standard errors,
//! from the residual and the Jacobian, say how far each pin can be off; beyond the limit the
//! fit is refused and the message names the part of the working range to add.
//!
//! [`Sweep`] is the pure motion that records the samples on the machine: one cylinder at a
//! slow, speed-controlled pace over a set travel, one direction at a time, run under
//! [`crate::commission::Sequencer`]'s hold-to-run rules.

use crate::config::JointConfig;
use crate::joint::{CylinderJoint, JointError, PinSide};
use crate::valve_id::Direction;
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{Dyn, Matrix3, OMatrix, Owned, U3, Vector3};

/// One sample of a sweep: the relative joint angle and the cylinder's pin-to-pin length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkageSample {
    /// Relative joint angle from the inclinometers, rad.
    pub phi_rad: f64,
    /// Pin-to-pin length from the stroke sensor, m.
    pub z_m: f64,
}

/// When a fit is good enough to write.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitLimits {
    /// Fewest samples fitted.
    pub min_samples: usize,
    /// Largest RMS length residual, m (sensor noise and lag are a fraction of a millimetre).
    pub max_rms_residual_m: f64,
    /// Largest standard error of either pin's position, m (three of them stay within the
    /// 5 mm the law can live with).
    pub max_pin_std_error_m: f64,
}

impl Default for FitLimits {
    fn default() -> Self {
        Self {
            min_samples: 50,
            max_rms_residual_m: 1.0e-3,
            max_pin_std_error_m: 1.5e-3,
        }
    }
}

/// A joint's fitted pin triangle, with its uncertainty and residuals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkageFit {
    /// Pin A on the proximal element (proximal frame, from the joint axis), m.
    pub pin_a_m: [f64; 2],
    /// Pin B on the distal element (distal frame), m (with A, the pins of the fitted
    /// triangle nearest the drawing's, [`equivalent_pins_m`]).
    pub pin_b_m: [f64; 2],
    /// Pin A's radius s1, m.
    pub s1_m: f64,
    /// Pin B's radius r2, m.
    pub r2_m: f64,
    /// The pin angle γ = ∠A − ∠B, rad.
    pub gamma_rad: f64,
    /// Standard error of pin A's position (the fit's covariance carried through to the
    /// pins), m.
    pub pin_a_std_error_m: f64,
    /// Standard error of pin B's position (its radius), m.
    pub pin_b_std_error_m: f64,
    /// RMS length residual, m.
    pub rms_residual_m: f64,
    /// Largest length residual (magnitude), m.
    pub max_residual_m: f64,
    /// Condition number of the column-scaled normal matrix (1 is ideal).
    pub condition: f64,
    /// Samples fitted.
    pub samples: usize,
    /// The joint angles swept (lowest, highest), rad.
    pub swept_rad: (f64, f64),
    /// How far each pin moved from the drawing, m.
    pub moved_m: [f64; 2],
}

impl LinkageFit {
    /// The fitted length law at `phi_rad` (eq 9 with the fitted triangle), m.
    #[must_use]
    pub fn length_m(&self, phi_rad: f64) -> f64 {
        model(&Vector3::new(self.s1_m, self.r2_m, self.gamma_rad), phi_rad).0
    }

    /// A sample's residual: its length less the fitted law's, m.
    #[must_use]
    pub fn residual_m(&self, sample: &LinkageSample) -> f64 {
        sample.z_m - self.length_m(sample.phi_rad)
    }
}

/// Why a fit was refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum LinkageError {
    /// Too few samples.
    #[error("{samples} samples, {needed} needed: sweep the joint (hold enable until it stops)")]
    TooFewSamples {
        /// Samples recorded.
        samples: usize,
        /// The least accepted.
        needed: usize,
    },
    /// A sample is not finite.
    #[error("a sample is not finite")]
    NonFinite,
    /// The drawing's geometry is not a valid joint (the starting point of the fit).
    #[error("the configured joint is not valid: {0}")]
    Drawing(JointError),
    /// The solver did not converge.
    #[error("the least-squares fit did not converge ({0})")]
    NotConverged(&'static str),
    /// The samples do not lie on any pin triangle near the drawing.
    #[error(
        "RMS residual {rms_mm:.2} mm, limit {limit_mm:.2} mm: sweep slower, and check the pins for play and the sensors' zero (calibrate sensors)"
    )]
    Residual {
        /// RMS residual, mm.
        rms_mm: f64,
        /// The limit, mm.
        limit_mm: f64,
    },
    /// The sweep does not pin the geometry down.
    #[error(
        "pins uncertain by {std_error_mm:.1} mm (limit {limit_mm:.1} mm) from a sweep over {swept_from_deg:.1}..{swept_to_deg:.1} deg: add postures from {add_from_deg:.1} to {add_to_deg:.1} deg"
    )]
    PoorlyConditioned {
        /// The larger pin standard error, mm.
        std_error_mm: f64,
        /// The limit, mm.
        limit_mm: f64,
        /// Swept from, degrees.
        swept_from_deg: f64,
        /// Swept to, degrees.
        swept_to_deg: f64,
        /// The larger unswept part of the working range, from, degrees.
        add_from_deg: f64,
        /// To, degrees.
        add_to_deg: f64,
    },
}

/// The pins of the triangle (s1, r2, γ) nearest `drawing` (A, B): A = s1·e^{i(α+γ)},
/// B = r2·e^{iα} with α minimising |A − A_d|² + |B − B_d|² (closed form: α = −arg c,
/// c = s1·e^{iγ}·conj(A_d) + r2·conj(B_d)).
#[must_use]
pub fn equivalent_pins_m(
    s1_m: f64,
    r2_m: f64,
    gamma_rad: f64,
    drawing: ([f64; 2], [f64; 2]),
) -> ([f64; 2], [f64; 2]) {
    let ([ax, ay], [bx, by]) = drawing;
    let (sg, cg) = gamma_rad.sin_cos();
    // c = s1·(cos γ + i sin γ)·(ax − i ay) + r2·(bx − i by)
    let re = s1_m * (cg * ax + sg * ay) + r2_m * bx;
    let im = s1_m * (sg * ax - cg * ay) - r2_m * by;
    let alpha = -im.atan2(re);
    let a = alpha + gamma_rad;
    (
        [s1_m * a.cos(), s1_m * a.sin()],
        [r2_m * alpha.cos(), r2_m * alpha.sin()],
    )
}

/// Length law and its Jacobian columns (∂z/∂s1, ∂z/∂r2, ∂z/∂γ) at `phi_rad`.
fn model(x: &Vector3<f64>, phi_rad: f64) -> (f64, [f64; 3]) {
    let (s1, r2, gamma) = (x.x, x.y, x.z);
    let c = (gamma - phi_rad).cos();
    let s = (gamma - phi_rad).sin();
    let z = (s1 * s1 + r2 * r2 - 2.0 * s1 * r2 * c).max(1e-12).sqrt();
    (z, [(s1 - r2 * c) / z, (r2 - s1 * c) / z, s1 * r2 * s / z])
}

struct Problem<'a> {
    samples: &'a [LinkageSample],
    x: Vector3<f64>,
}

impl LeastSquaresProblem<f64, Dyn, U3> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, U3>;
    type ParameterStorage = Owned<f64, U3>;

    fn set_params(&mut self, x: &Vector3<f64>) {
        self.x = *x;
    }

    fn params(&self) -> Vector3<f64> {
        self.x
    }

    fn residuals(&self) -> Option<OMatrix<f64, Dyn, nalgebra::U1>> {
        let r = self
            .samples
            .iter()
            .map(|s| model(&self.x, s.phi_rad).0 - s.z_m);
        Some(OMatrix::<f64, Dyn, nalgebra::U1>::from_iterator(
            self.samples.len(),
            r,
        ))
    }

    fn jacobian(&self) -> Option<OMatrix<f64, Dyn, U3>> {
        let mut j = OMatrix::<f64, Dyn, U3>::zeros(self.samples.len());
        for (mut row, s) in j.row_iter_mut().zip(self.samples) {
            let (_, d) = model(&self.x, s.phi_rad);
            row.copy_from_slice(&d);
        }
        Some(j)
    }
}

/// Fits the pin triangle of a joint drawn as `drawing` to `samples` (any order, both sweep
/// directions pooled), starting from the drawing.
///
/// # Errors
/// [`LinkageError`]: too few or non-finite samples, no convergence, a residual or a pin
/// uncertainty beyond `limits` (naming the part of the range to add).
pub fn fit(
    drawing: &JointConfig,
    samples: &[LinkageSample],
    limits: &FitLimits,
) -> Result<LinkageFit, LinkageError> {
    if samples.len() < limits.min_samples.max(4) {
        return Err(LinkageError::TooFewSamples {
            samples: samples.len(),
            needed: limits.min_samples.max(4),
        });
    }
    if samples
        .iter()
        .any(|s| !(s.phi_rad.is_finite() && s.z_m.is_finite()))
    {
        return Err(LinkageError::NonFinite);
    }
    let side = drawing.sigma.map(|s| {
        if s < 0 {
            PinSide::Negative
        } else {
            PinSide::Positive
        }
    });
    let (phi_min_rad, phi_max_rad) = (
        drawing.phi_min_deg.to_radians(),
        drawing.phi_max_deg.to_radians(),
    );
    let joint = CylinderJoint::from_pins_m(
        drawing.pin_a_m,
        drawing.pin_b_m,
        side,
        phi_min_rad,
        phi_max_rad,
    )
    .map_err(LinkageError::Drawing)?;
    let [ax, ay] = drawing.pin_a_m;
    let [bx, by] = drawing.pin_b_m;
    let x0 = Vector3::new(ax.hypot(ay), bx.hypot(by), ay.atan2(ax) - by.atan2(bx));
    let (problem, report) = LevenbergMarquardt::new().minimize(Problem { samples, x: x0 });
    if !report.termination.was_successful() {
        return Err(LinkageError::NotConverged(termination_name(
            &report.termination,
        )));
    }
    let x = problem.x;
    let n = samples.len();
    let residuals: Vec<f64> = samples
        .iter()
        .map(|s| model(&x, s.phi_rad).0 - s.z_m)
        .collect();
    let ssr: f64 = residuals.iter().map(|r| r * r).sum();
    #[allow(clippy::cast_precision_loss)]
    let rms_residual_m = (ssr / n as f64).sqrt();
    let max_residual_m = residuals.iter().fold(0.0_f64, |m, r| m.max(r.abs()));
    // The covariance σ²·(JᵀJ)⁻¹, σ² from the residual (n − 3 degrees of freedom).
    let mut jtj = Matrix3::<f64>::zeros();
    for s in samples {
        let (_, d) = model(&x, s.phi_rad);
        let d = Vector3::from(d);
        jtj += d * d.transpose();
    }
    #[allow(clippy::cast_precision_loss)]
    let sigma2 = ssr / (n.saturating_sub(3).max(1)) as f64;
    let unscale = Matrix3::from_diagonal(&jtj.diagonal().map(|d| 1.0 / d.sqrt().max(1e-300)));
    let scaled = unscale * jtj * unscale;
    let eig = scaled.symmetric_eigenvalues();
    let (lo, hi) = (eig.min(), eig.max());
    let condition = if lo > 0.0 { hi / lo } else { f64::INFINITY };
    let cov = jtj.try_inverse().map(|inv| inv * sigma2);
    let (s1_m, r2_m, gamma_rad) = (x.x, x.y, x.z);
    let pins_of = |x: &Vector3<f64>| {
        let (a, b) = equivalent_pins_m(x.x, x.y, x.z, (drawing.pin_a_m, drawing.pin_b_m));
        nalgebra::Vector4::new(a[0], a[1], b[0], b[1])
    };
    // The pins' covariance through the map (s1, r2, γ) → pins (central differences).
    let mut dpins = nalgebra::Matrix4x3::<f64>::zeros();
    for (k, mut column) in dpins.column_iter_mut().enumerate() {
        let mut step = Vector3::zeros();
        if let Some(h) = step.get_mut(k) {
            *h = 1e-6;
        }
        column.copy_from(&((pins_of(&(x + step)) - pins_of(&(x - step))) / 2e-6));
    }
    let (pin_a_std_error_m, pin_b_std_error_m) = cov.map_or((f64::INFINITY, f64::INFINITY), |c| {
        let p = dpins * c * dpins.transpose();
        (
            (p.m11 + p.m22).max(0.0).sqrt(),
            (p.m33 + p.m44).max(0.0).sqrt(),
        )
    });
    let (pin_a_m, pin_b_m) =
        equivalent_pins_m(s1_m, r2_m, gamma_rad, (drawing.pin_a_m, drawing.pin_b_m));
    let lo_phi = samples
        .iter()
        .map(|s| s.phi_rad)
        .fold(f64::INFINITY, f64::min);
    let hi_phi = samples
        .iter()
        .map(|s| s.phi_rad)
        .fold(f64::NEG_INFINITY, f64::max);
    let out = LinkageFit {
        pin_a_m,
        pin_b_m,
        s1_m,
        r2_m,
        gamma_rad,
        pin_a_std_error_m,
        pin_b_std_error_m,
        rms_residual_m,
        max_residual_m,
        condition,
        samples: n,
        swept_rad: (lo_phi, hi_phi),
        moved_m: [
            (pin_a_m[0] - ax).hypot(pin_a_m[1] - ay),
            (pin_b_m[0] - bx).hypot(pin_b_m[1] - by),
        ],
    };
    // (NaN is beyond any limit)
    let residual_within = rms_residual_m <= limits.max_rms_residual_m;
    if !residual_within {
        return Err(LinkageError::Residual {
            rms_mm: rms_residual_m * 1e3,
            limit_mm: limits.max_rms_residual_m * 1e3,
        });
    }
    let std_error_m = pin_a_std_error_m.max(pin_b_std_error_m);
    // A fit whose pins leave the joint invalid over its range is no better than a wide one.
    let valid = CylinderJoint::from_pins_m(pin_a_m, pin_b_m, side, phi_min_rad, phi_max_rad)
        .is_ok_and(|j| (j.sigma() - joint.sigma()).abs() < 0.5);
    let pinned = std_error_m <= limits.max_pin_std_error_m;
    if !(pinned && condition.is_finite() && valid) {
        let below = (lo_phi - phi_min_rad).max(0.0);
        let above = (phi_max_rad - hi_phi).max(0.0);
        let (from, to) = if below >= above {
            (phi_min_rad, lo_phi.min(phi_max_rad))
        } else {
            (hi_phi.max(phi_min_rad), phi_max_rad)
        };
        return Err(LinkageError::PoorlyConditioned {
            std_error_mm: std_error_m * 1e3,
            limit_mm: limits.max_pin_std_error_m * 1e3,
            swept_from_deg: lo_phi.to_degrees(),
            swept_to_deg: hi_phi.to_degrees(),
            add_from_deg: from.to_degrees(),
            add_to_deg: to.to_degrees(),
        });
    }
    Ok(out)
}

fn termination_name(t: &levenberg_marquardt::TerminationReason) -> &'static str {
    use levenberg_marquardt::TerminationReason as T;
    match t {
        T::User(_) => "stopped",
        T::Numerical(_) => "a numerical failure",
        T::ResidualsZero | T::Converged { .. } | T::Orthogonal | T::NoImprovementPossible(_) => {
            "converged"
        }
        T::LostPatience => "too many iterations",
        T::NoParameters | T::NoResiduals | T::WrongDimensions(_) => "a malformed problem",
    }
}

/// The settings of one sweep direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepConfig {
    /// Cylinder speed held, m/s (slow: the inclinometers and the stroke sensor lag
    /// differently, and a fast sweep shows the lag as a length offset).
    pub speed_m_per_s: f64,
    /// Travel of the direction, m: the most it moves (less when the end stop is nearer, down
    /// to `min_travel_m`: [`crate::commission::Sequencer`] clips it at the start).
    pub travel_m: f64,
    /// Least travel worth sweeping, m (nearer the end stop the direction is not run).
    pub min_travel_m: f64,
    /// Go back to where the joint's first sweep started instead of `travel_m` (the last
    /// direction: every stretch is then swept once each way, whatever an end stop cut off,
    /// so that the sensors' different lags cancel in the fit).
    pub to_start: bool,
    /// Start current of the direction's valve (dead band edge), mA: the speed loop starts
    /// at 80 % of it (a valve whose true dead band is lower does not jump) and ramps up.
    pub start_ma: f64,
    /// Largest current magnitude, mA.
    pub max_ma: f64,
    /// Integral gain of the speed loop, mA per (m/s · s).
    pub ki_ma_per_m: f64,
    /// Time constant of the low-pass on the speed the loop sees, s: slow against the boom,
    /// arm and pile swinging on their oil columns (some 2 Hz, hardly damped), which the
    /// loop would otherwise feed.
    pub speed_filter_s: f64,
    /// The travel must be covered within this time, s.
    pub timeout_s: f64,
    /// Samples of the first this-many seconds are not recorded (the motion starting), s.
    pub settle_s: f64,
    /// The joint angles the sweep stays within, rad (the working range less a margin): the
    /// direction ends where the joint would leave them (its end stop is there).
    pub phi_limits_rad: (f64, f64),
}

impl SweepConfig {
    /// A sweep of `travel_m` at 20 mm/s from a start current of `start_ma`.
    #[must_use]
    pub fn around(start_ma: f64, travel_m: f64) -> Self {
        let speed_m_per_s = 0.02;
        Self {
            speed_m_per_s,
            travel_m,
            min_travel_m: 0.05_f64.min(travel_m),
            to_start: false,
            start_ma,
            max_ma: start_ma * 2.0,
            ki_ma_per_m: 1500.0,
            speed_filter_s: 0.5,
            timeout_s: 20.0 + 3.0 * travel_m / speed_m_per_s,
            settle_s: 0.5,
            phi_limits_rad: (f64::NEG_INFINITY, f64::INFINITY),
        }
    }
}

/// Why a sweep direction ended without its travel.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum SweepError {
    /// The travel was not covered in time.
    #[error(
        "moved {moved_mm:.0} of {travel_mm:.0} mm in {timeout_s:.0} s (at up to {current_ma:.0} mA): check the valve and its start current (calibrate valves)"
    )]
    Stalled {
        /// Travel covered, mm.
        moved_mm: f64,
        /// Travel asked for, mm.
        travel_mm: f64,
        /// The time limit, s.
        timeout_s: f64,
        /// The last current, mA.
        current_ma: f64,
    },
    /// A sample was not finite, or the time step was not positive.
    #[error("invalid input (a non-finite sample or time step)")]
    InvalidInput,
}

/// One direction of one joint's sweep. Feed it every cycle; it returns the current.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    cfg: SweepConfig,
    direction: Direction,
    extra_ma: f64,
    speed_m_per_s: Option<f64>,
    elapsed_s: f64,
    start_m: Option<f64>,
    last_phi_rad: Option<f64>,
    samples: Vec<LinkageSample>,
    done: Option<Result<(), SweepError>>,
}

impl Sweep {
    /// A new sweep direction (starts at the start current).
    #[must_use]
    pub fn new(cfg: SweepConfig, direction: Direction) -> Self {
        Self {
            cfg,
            direction,
            extra_ma: -0.2 * cfg.start_ma,
            speed_m_per_s: None,
            elapsed_s: 0.0,
            start_m: None,
            last_phi_rad: None,
            samples: Vec::new(),
            done: None,
        }
    }

    /// The result, once finished.
    #[must_use]
    pub fn result(&self) -> Option<Result<(), SweepError>> {
        self.done
    }

    /// The samples recorded so far.
    #[must_use]
    pub fn samples(&self) -> &[LinkageSample] {
        &self.samples
    }

    /// Takes the samples recorded.
    pub fn take_samples(&mut self) -> Vec<LinkageSample> {
        std::mem::take(&mut self.samples)
    }

    /// One cycle: the cylinder's speed (m/s, + extends) and length (m), the joint angle
    /// (rad; `None` when an inclinometer is stale: the cycle is not recorded) and the time
    /// since the previous cycle. Returns the coil current (mA, signed: + extends); 0 once
    /// finished or on invalid input.
    pub fn step(
        &mut self,
        speed_m_per_s: f64,
        length_m: f64,
        phi_rad: Option<f64>,
        dt_s: f64,
    ) -> f64 {
        if self.done.is_some() {
            return 0.0;
        }
        if !(speed_m_per_s.is_finite() && length_m.is_finite() && dt_s.is_finite() && dt_s > 0.0) {
            self.done = Some(Err(SweepError::InvalidInput));
            return 0.0;
        }
        let start = *self.start_m.get_or_insert(length_m);
        self.elapsed_s += dt_s;
        if self.elapsed_s > self.cfg.settle_s
            && let Some(phi_rad) = phi_rad.filter(|p| p.is_finite())
        {
            self.samples.push(LinkageSample {
                phi_rad,
                z_m: length_m,
            });
        }
        let phi = phi_rad.filter(|p| p.is_finite());
        let (lo, hi) = self.cfg.phi_limits_rad;
        let leaving = match (phi, self.last_phi_rad) {
            (Some(now), Some(before)) => (now > hi && now > before) || (now < lo && now < before),
            _ => false,
        };
        if phi.is_some() {
            self.last_phi_rad = phi;
        }
        let moved_m = (length_m - start) * self.direction.sign();
        // (Leaving counts once the cylinder has moved the commanded way: a joint that ended
        // the previous direction at a limit coasts on past it for a moment.)
        if moved_m >= self.cfg.travel_m || (leaving && moved_m > 0.01) {
            self.done = Some(Ok(()));
            return 0.0;
        }
        let current_ma = self.cfg.start_ma + self.extra_ma;
        if self.elapsed_s > self.cfg.timeout_s {
            self.done = Some(Err(SweepError::Stalled {
                moved_mm: moved_m * 1e3,
                travel_mm: self.cfg.travel_m * 1e3,
                timeout_s: self.cfg.timeout_s,
                current_ma,
            }));
            return 0.0;
        }
        // Integral speed loop from the start current: a wrong start current costs a ramp.
        let a = (dt_s / self.cfg.speed_filter_s.max(dt_s)).min(1.0);
        let filtered = self
            .speed_m_per_s
            .map_or(speed_m_per_s, |v| v + a * (speed_m_per_s - v));
        self.speed_m_per_s = Some(filtered);
        let error = self.cfg.speed_m_per_s - filtered * self.direction.sign();
        self.extra_ma = (self.extra_ma + self.cfg.ki_ma_per_m * error * dt_s).clamp(
            -0.3 * self.cfg.start_ma,
            (self.cfg.max_ma - self.cfg.start_ma).max(0.0),
        );
        current_ma.clamp(0.0, self.cfg.max_ma) * self.direction.sign()
    }
}

#[cfg(test)]
// Zero current is exactly zero: the comparisons are meant to be exact.
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;
    use crate::ControllerConfig;

    fn drawing() -> JointConfig {
        ControllerConfig::default().joints.boom
    }

    /// A machine whose pins moved from the drawing by `da`, `db`.
    fn moved(da: [f64; 2], db: [f64; 2]) -> JointConfig {
        let mut j = drawing();
        j.pin_a_m = [j.pin_a_m[0] + da[0], j.pin_a_m[1] + da[1]];
        j.pin_b_m = [j.pin_b_m[0] + db[0], j.pin_b_m[1] + db[1]];
        j
    }

    /// Samples of `truth` over `from_deg..to_deg`, with a deterministic ± `noise_m` on z.
    fn sweep(truth: &JointConfig, from_deg: f64, to_deg: f64, noise_m: f64) -> Vec<LinkageSample> {
        let j = CylinderJoint::from_pins_m(
            truth.pin_a_m,
            truth.pin_b_m,
            None,
            truth.phi_min_deg.to_radians(),
            truth.phi_max_deg.to_radians(),
        )
        .unwrap();
        (0..400)
            .map(|k| {
                let phi_rad = (from_deg + (to_deg - from_deg) * f64::from(k) / 399.0).to_radians();
                let wobble = (f64::from(k) * 2.399).sin() * noise_m;
                LinkageSample {
                    phi_rad,
                    z_m: j.length_m(phi_rad).unwrap() + wobble,
                }
            })
            .collect()
    }

    /// The fitted pins against the true ones in what the sensors can see: the truth's
    /// triangle, turned as the fit's is (nearest the drawing).
    fn pin_errors_m(fit: &LinkageFit, truth: &JointConfig) -> [f64; 2] {
        let d = drawing();
        let [ax, ay] = truth.pin_a_m;
        let [bx, by] = truth.pin_b_m;
        let (a, b) = equivalent_pins_m(
            ax.hypot(ay),
            bx.hypot(by),
            ay.atan2(ax) - by.atan2(bx),
            (d.pin_a_m, d.pin_b_m),
        );
        [
            (fit.pin_a_m[0] - a[0]).hypot(fit.pin_a_m[1] - a[1]),
            (fit.pin_b_m[0] - b[0]).hypot(fit.pin_b_m[1] - b[1]),
        ]
    }

    #[test]
    fn a_wide_sweep_finds_moved_pins_within_a_millimetre() {
        let truth = moved([0.012, -0.009], [-0.014, 0.011]);
        let samples = sweep(&truth, -15.0, 45.0, 3e-4);
        let fit = fit(&drawing(), &samples, &FitLimits::default()).unwrap();
        let [ea, eb] = pin_errors_m(&fit, &truth);
        assert!(ea < 1e-3 && eb < 1e-3, "pin errors {ea} {eb} m: {fit:?}");
        assert!(fit.rms_residual_m < 3.5e-4, "{fit:?}");
        assert!(fit.moved_m[0] > 0.005, "the fit saw the pins move: {fit:?}");
        assert!(fit.pin_a_std_error_m < 1e-3 && fit.condition.is_finite());
        let worst = samples
            .iter()
            .map(|s| fit.residual_m(s).abs())
            .fold(0.0, f64::max);
        assert!((worst - fit.max_residual_m).abs() < 1e-12);
    }

    #[test]
    fn the_equivalent_pins_nearest_the_drawing_are_the_drawing_itself_and_move_least() {
        let d = drawing();
        let [ax, ay] = d.pin_a_m;
        let [bx, by] = d.pin_b_m;
        let (s1, r2, g) = (ax.hypot(ay), bx.hypot(by), ay.atan2(ax) - by.atan2(bx));
        let (a, b) = equivalent_pins_m(s1, r2, g, (d.pin_a_m, d.pin_b_m));
        assert!(
            (a[0] - ax).abs() < 1e-12 && (a[1] - ay).abs() < 1e-12 && (b[0] - bx).abs() < 1e-12
        );
        // Any other turn of a moved triangle moves the pins more.
        let (a, b) = equivalent_pins_m(s1 + 0.01, r2 - 0.01, g + 0.005, (d.pin_a_m, d.pin_b_m));
        let cost = |a: [f64; 2], b: [f64; 2]| {
            (a[0] - ax).powi(2) + (a[1] - ay).powi(2) + (b[0] - bx).powi(2) + (b[1] - by).powi(2)
        };
        let best = cost(a, b);
        for k in -20..=20 {
            let t = f64::from(k) * 1e-3;
            let (s, c) = t.sin_cos();
            let turn = |p: [f64; 2]| [c * p[0] - s * p[1], s * p[0] + c * p[1]];
            assert!(cost(turn(a), turn(b)) >= best - 1e-15, "turn {t}");
        }
    }

    #[test]
    fn the_drawing_itself_fits_exactly() {
        let samples = sweep(&drawing(), -20.0, 50.0, 0.0);
        let fit = fit(&drawing(), &samples, &FitLimits::default()).unwrap();
        assert!(fit.moved_m[0] < 1e-9 && fit.moved_m[1] < 1e-9, "{fit:?}");
        assert!(fit.rms_residual_m < 1e-9);
    }

    #[test]
    fn a_narrow_sweep_is_refused_and_names_the_range_to_add() {
        let truth = moved([0.012, -0.009], [-0.014, 0.011]);
        let samples = sweep(&truth, 10.0, 13.0, 3e-4);
        let err = fit(&drawing(), &samples, &FitLimits::default()).unwrap_err();
        let LinkageError::PoorlyConditioned {
            add_from_deg,
            add_to_deg,
            ..
        } = err
        else {
            panic!("{err:?}");
        };
        // The drawing's range is −25..60°: the larger unswept part is above the sweep.
        assert!((add_from_deg - 13.0).abs() < 0.1 && (add_to_deg - 60.0).abs() < 0.1);
        assert!(
            err.to_string()
                .contains("add postures from 13.0 to 60.0 deg"),
            "{err}"
        );
    }

    #[test]
    fn samples_off_any_triangle_are_refused_by_their_residual() {
        let truth = drawing();
        let mut samples = sweep(&truth, -15.0, 45.0, 0.0);
        // Pin play: the length jumps by ±3 mm with the direction of motion.
        for (k, s) in samples.iter_mut().enumerate() {
            s.z_m += if (k / 40) % 2 == 0 { 3e-3 } else { -3e-3 };
        }
        let err = fit(&drawing(), &samples, &FitLimits::default()).unwrap_err();
        assert!(matches!(err, LinkageError::Residual { .. }), "{err:?}");
    }

    #[test]
    fn too_few_or_non_finite_samples_are_refused() {
        let samples = sweep(&drawing(), -15.0, 45.0, 0.0);
        assert!(matches!(
            fit(&drawing(), &samples[..10], &FitLimits::default()),
            Err(LinkageError::TooFewSamples { samples: 10, .. })
        ));
        let mut bad = samples;
        bad[7].z_m = f64::NAN;
        assert_eq!(
            fit(&drawing(), &bad, &FitLimits::default()),
            Err(LinkageError::NonFinite)
        );
    }

    /// A cylinder moving at `gain` m/s per mA beyond `start_ma`.
    fn run_sweep(start_configured_ma: f64, start_true_ma: f64, direction: Direction) -> Sweep {
        let mut sweep = Sweep::new(SweepConfig::around(start_configured_ma, 0.2), direction);
        let (mut z, mut v, dt) = (2.3, 0.0, 0.01);
        for _ in 0..10_000 {
            let i = sweep.step(v, z, Some(z - 2.0), dt);
            if sweep.result().is_some() {
                break;
            }
            v = i.signum() * (i.abs() - start_true_ma).max(0.0) * 4e-4;
            z += v * dt;
            assert!(v.abs() < 0.05, "the speed loop overshoots: {v} m/s");
        }
        sweep
    }

    #[test]
    fn the_sweep_covers_its_travel_with_a_wrong_start_current_both_ways() {
        for direction in [Direction::Extend, Direction::Retract] {
            for true_ma in [340.0, 400.0, 460.0] {
                let s = run_sweep(400.0, true_ma, direction);
                assert_eq!(s.result(), Some(Ok(())), "{direction:?} {true_ma}");
                let z: Vec<f64> = s.samples().iter().map(|x| x.z_m).collect();
                let span = z.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b))
                    - z.iter().fold(f64::INFINITY, |a, &b| a.min(b));
                assert!(span > 0.15, "{direction:?} {true_ma}: span {span}");
            }
        }
    }

    #[test]
    fn the_sweep_ends_where_the_joint_would_leave_its_range() {
        let mut cfg = SweepConfig::around(400.0, 0.2);
        // The test cylinder's angle is its length − 2 m: a limit 50 mm out.
        cfg.phi_limits_rad = (0.0, 0.35);
        let mut sweep = Sweep::new(cfg, Direction::Extend);
        let (mut z, mut v) = (2.3, 0.0);
        for _ in 0..10_000 {
            let i = sweep.step(v, z, Some(z - 2.0), 0.01);
            if sweep.result().is_some() {
                break;
            }
            v = (i.abs() - 400.0).max(0.0) * 4e-4 * i.signum();
            z += v * 0.01;
        }
        assert_eq!(sweep.result(), Some(Ok(())));
        assert!((z - 2.35).abs() < 0.005, "ended at {z}");
    }

    #[test]
    fn a_valve_that_cannot_move_the_cylinder_ends_the_sweep_stalled() {
        let s = run_sweep(400.0, 1000.0, Direction::Extend);
        assert!(matches!(s.result(), Some(Err(SweepError::Stalled { .. }))));
    }

    #[test]
    fn a_nan_sample_ends_the_sweep_at_zero_current() {
        let mut s = Sweep::new(SweepConfig::around(400.0, 0.2), Direction::Extend);
        assert_eq!(s.step(f64::NAN, 2.0, Some(0.1), 0.01), 0.0);
        assert_eq!(s.result(), Some(Err(SweepError::InvalidInput)));
        assert_eq!(s.step(0.0, 2.0, Some(0.1), 0.01), 0.0);
    }
}
