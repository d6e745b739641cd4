//! Discrete PID (eq 2) with a filtered derivative, output saturation, conditional-integration
//! anti-windup and bumpless engagement, plus the depth gain schedule.
//!
//! Discretisation: trapezoidal integral; the derivative of the error (as in eq 2, so a
//! setpoint step gives a kick) through a first-order filter with time constant T_f,
//! discretised by backward Euler: D_k = (T_f·D_{k−1} + e_k − e_{k−1})/(T_f + dt). The integral
//! is stored as its contribution to the output (K_I·∫e), so a gain change does not bump the
//! output. A feed-forward term is added before saturation so anti-windup sees the real total.

use crate::config::{GainPoint, PidConfig};

/// Largest error magnitude (rad or m) fed into the loop state.
const ERROR_CLAMP: f64 = 1e3;

/// State and gains of one loop. Output: a spool fraction in [−u_max, u_max].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pid {
    kp: f64,
    ki_per_s: f64,
    kd_s: f64,
    tf_s: f64,
    u_max: f64,
    integral: f64,
    deriv: f64,
    e_prev: f64,
    primed: bool,
    /// The integral term accumulates (false: held where it is, see [`Pid::set_integrating`]).
    integrating: bool,
}

impl Pid {
    /// A loop with the given (validated) gains, not yet engaged.
    ///
    /// ```
    /// use sheetpiler_core::{config::PidConfig, pid::Pid};
    /// let pid = Pid::new(&PidConfig { kp: 2.0, ki_per_s: 0.0, kd_s: 0.0, tf_s: 0.05, u_max: 1.0 });
    /// assert_eq!(pid.integral(), 0.0);
    /// ```
    #[must_use]
    pub fn new(cfg: &PidConfig) -> Self {
        Self {
            kp: cfg.kp,
            ki_per_s: cfg.ki_per_s,
            kd_s: cfg.kd_s,
            tf_s: cfg.tf_s,
            u_max: cfg.u_max,
            integral: 0.0,
            deriv: 0.0,
            e_prev: 0.0,
            primed: false,
            integrating: true,
        }
    }

    /// Lets the integral term accumulate (the default) or holds it where it is: the angular
    /// law integrates only while the stroke runs, since during alignment the integral of a
    /// slow swing through the dead bands winds up the next swing (a limit cycle).
    ///
    /// ```
    /// # use sheetpiler_core::{config::PidConfig, pid::Pid};
    /// let mut pid = Pid::new(&PidConfig { kp: 1.0, ki_per_s: 1.0, kd_s: 0.0, tf_s: 0.05, u_max: 1.0 });
    /// pid.update(0.1, 0.01, 1.0, 0.0);
    /// pid.update(0.1, 0.01, 1.0, 0.0);
    /// let held = pid.integral();
    /// pid.set_integrating(false);
    /// let u = pid.update(0.1, 0.01, 1.0, 0.0);
    /// assert_eq!(pid.integral(), held);
    /// assert!((u - (0.1 + held)).abs() < 1e-12); // P acts, the integral is held
    /// ```
    pub fn set_integrating(&mut self, on: bool) {
        self.integrating = on;
    }

    /// Sets the integral gain, 1/s (finite, ≥ 0; anything else is ignored). Bumpless: the
    /// integral is stored as its contribution to the output, so only its growth changes.
    ///
    /// ```
    /// # use sheetpiler_core::{config::PidConfig, pid::Pid};
    /// let mut pid = Pid::new(&PidConfig { kp: 0.0, ki_per_s: 1.0, kd_s: 0.0, tf_s: 0.05, u_max: 1.0 });
    /// pid.update(0.1, 0.01, 1.0, 0.0);
    /// pid.update(0.1, 0.01, 1.0, 0.0);
    /// let before = pid.integral();
    /// pid.set_ki_per_s(3.0);
    /// pid.update(0.1, 0.01, 1.0, 0.0);
    /// assert!((pid.integral() - before - 3.0 * 0.1 * 0.01).abs() < 1e-15);
    /// ```
    pub fn set_ki_per_s(&mut self, ki_per_s: f64) {
        if ki_per_s.is_finite() && ki_per_s >= 0.0 {
            self.ki_per_s = ki_per_s;
        }
    }

    /// Clears the integrator and derivative memory (Standby/Hold).
    ///
    /// ```
    /// # use sheetpiler_core::{config::PidConfig, pid::Pid};
    /// let mut pid = Pid::new(&PidConfig { kp: 0.0, ki_per_s: 1.0, kd_s: 0.0, tf_s: 0.05, u_max: 1.0 });
    /// pid.update(0.1, 0.01, 1.0, 0.0);
    /// pid.reset();
    /// assert_eq!(pid.integral(), 0.0);
    /// ```
    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.deriv = 0.0;
        self.e_prev = 0.0;
        self.primed = false;
    }

    /// The integral term's current contribution to the output (spool fraction).
    ///
    /// ```
    /// # use sheetpiler_core::{config::PidConfig, pid::Pid};
    /// let mut pid = Pid::new(&PidConfig { kp: 0.0, ki_per_s: 1.0, kd_s: 0.0, tf_s: 0.05, u_max: 1.0 });
    /// pid.update(0.1, 0.01, 1.0, 0.0);
    /// pid.update(0.1, 0.01, 1.0, 0.0);
    /// assert!((pid.integral() - 0.002).abs() < 1e-15); // two trapezoid steps of 0.1·0.01
    /// ```
    #[must_use]
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// One sample: error e (rad or m), dt in s, gain scale c (K̃ = c·K) and a feed-forward
    /// term u_ff (spool fraction). Returns u_ff + PID, saturated to ±u_max. The first sample
    /// after [`Pid::reset`] primes the derivative with e (no kick) and starts the integral at
    /// zero: bumpless engagement. Non-finite inputs leave the state unchanged and give the
    /// saturated feed-forward only (0 if it is not finite either).
    ///
    /// ```
    /// # use sheetpiler_core::{config::PidConfig, pid::Pid};
    /// let mut pid = Pid::new(&PidConfig { kp: 2.0, ki_per_s: 0.0, kd_s: 1.0, tf_s: 0.05, u_max: 1.0 });
    /// assert!((pid.update(0.1, 0.01, 1.0, 0.0) - 0.2).abs() < 1e-12); // no derivative kick
    /// assert_eq!(pid.update(10.0, 0.01, 1.0, 0.0), 1.0); // saturated
    /// ```
    pub fn update(&mut self, e: f64, dt_s: f64, scale: f64, u_ff: f64) -> f64 {
        let ff = if u_ff.is_finite() {
            u_ff.clamp(-self.u_max, self.u_max)
        } else {
            0.0
        };
        if !(e.is_finite() && dt_s.is_finite() && dt_s > 0.0 && scale.is_finite()) {
            return ff;
        }
        // No physical loop error comes near this; clamping keeps every state finite.
        let e = e.clamp(-ERROR_CLAMP, ERROR_CLAMP);
        if !self.primed {
            self.e_prev = e;
            self.deriv = 0.0;
            self.integral = 0.0;
            self.primed = true;
        }
        let deriv = (self.tf_s * self.deriv + (e - self.e_prev)) / (self.tf_s + dt_s);
        let p = scale * self.kp * e;
        let d = scale * self.kd_s * deriv;
        let step = if self.integrating {
            scale * self.ki_per_s * 0.5 * (e + self.e_prev) * dt_s
        } else {
            0.0
        };
        let base = ff + p + d;
        if !(base.is_finite() && step.is_finite()) {
            return ff;
        }
        // Conditional integration: do not integrate further into a saturated output.
        let candidate = self.integral + step;
        let unsat = base + candidate;
        let winding = unsat.abs() > self.u_max && unsat.signum() == step.signum();
        if !winding {
            self.integral = candidate.clamp(-self.u_max, self.u_max);
        }
        self.deriv = deriv;
        self.e_prev = e;
        (base + self.integral).clamp(-self.u_max, self.u_max)
    }
}

/// Piecewise-linear gain scale over pile depth (the paper: larger penetration allows higher
/// gains). Held constant outside the table; 1.0 with an empty table or unknown depth.
///
/// ```
/// use sheetpiler_core::{config::GainPoint, pid::depth_gain_scale};
/// let table = [GainPoint { depth_m: 0.0, scale: 1.0 }, GainPoint { depth_m: 2.0, scale: 2.0 }];
/// assert_eq!(depth_gain_scale(&table, Some(1.0)), 1.5);
/// assert_eq!(depth_gain_scale(&table, Some(5.0)), 2.0);
/// assert_eq!(depth_gain_scale(&table, None), 1.0);
/// ```
#[must_use]
pub fn depth_gain_scale(table: &[GainPoint], depth_m: Option<f64>) -> f64 {
    let Some(depth) = depth_m.filter(|d| d.is_finite()) else {
        return 1.0;
    };
    let (Some(first), Some(last)) = (table.first(), table.last()) else {
        return 1.0;
    };
    if depth <= first.depth_m {
        return first.scale;
    }
    if depth >= last.depth_m {
        return last.scale;
    }
    for w in table.windows(2) {
        if let [a, b] = w
            && depth <= b.depth_m
        {
            let t = (depth - a.depth_m) / (b.depth_m - a.depth_m);
            return a.scale + t * (b.scale - a.scale);
        }
    }
    last.scale
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact limits and zeros are the point of these checks
mod tests {
    use super::*;

    fn cfg(kp: f64, ki: f64, kd: f64) -> PidConfig {
        PidConfig {
            kp,
            ki_per_s: ki,
            kd_s: kd,
            tf_s: 0.01,
            u_max: 1.0,
        }
    }

    #[test]
    fn tracks_the_continuous_law_for_a_sine() {
        // Notes §b.2: the discrete PID tracks u = Kd·ė + Kp·e + Ki·∫e for e = sin t.
        let (kp, ki, kd) = (0.3, 0.2, 0.1);
        let mut pid = Pid::new(&PidConfig {
            kp,
            ki_per_s: ki,
            kd_s: kd,
            tf_s: 1e-4,
            u_max: 1.0,
        });
        let dt = 1e-4;
        let mut worst: f64 = 0.0;
        for k in 0..=40_000 {
            let t = f64::from(k) * dt;
            let u = pid.update(t.sin(), dt, 1.0, 0.0);
            let exact = kd * t.cos() + kp * t.sin() + ki * (1.0 - t.cos());
            if t > 0.05 {
                worst = worst.max((u - exact).abs());
            }
        }
        // Filter lag T_f·K_d·ë plus discretisation: well below 1e-4 here.
        assert!(worst < 1e-4, "worst {worst}");
    }

    #[test]
    fn anti_windup_stops_integrating_in_saturation() {
        let mut pid = Pid::new(&cfg(10.0, 5.0, 0.0));
        for _ in 0..1000 {
            assert_eq!(pid.update(1.0, 0.01, 1.0, 0.0), 1.0);
        }
        assert!(pid.integral().abs() < 1e-12);
        // Without saturation the integral grows.
        let mut pid = Pid::new(&cfg(0.0, 1.0, 0.0));
        for _ in 0..10 {
            pid.update(0.1, 0.01, 1.0, 0.0);
        }
        assert!(pid.integral() > 0.0);
    }

    #[test]
    fn non_finite_inputs_are_safe() {
        let mut pid = Pid::new(&cfg(1.0, 1.0, 1.0));
        assert_eq!(pid.update(f64::NAN, 0.01, 1.0, 0.0), 0.0);
        assert_eq!(pid.update(0.1, f64::INFINITY, 1.0, 0.0), 0.0);
        // First valid sample: P = 0.1 and one trapezoid step of the integral, 0.001.
        assert!((pid.update(0.1, 0.01, 1.0, f64::NAN) - 0.101).abs() < 1e-12);
        assert_eq!(pid.update(f64::MAX, 0.01, 1.0, 0.0), 1.0);
    }

    #[test]
    fn gain_change_is_bumpless() {
        let mut pid = Pid::new(&cfg(0.0, 1.0, 0.0));
        for _ in 0..50 {
            pid.update(0.5, 0.01, 1.0, 0.0);
        }
        let before = pid.update(0.0, 0.01, 1.0, 0.0);
        let after = pid.update(0.0, 0.01, 3.0, 0.0);
        assert!((before - after).abs() < 1e-12);
    }
}
