//! Online estimation of each valve's start current (the dead band the coil must overcome
//! before flow starts), from the stroke sensors' speed.
//!
//! Why: the configured dead band is a catalogue figure; a real valve differs by ±15 % and
//! drifts with temperature. A dead band compensated too little leaves a dead zone (the loop
//! stalls with an error it cannot correct: the orientation bias); compensated too much, the
//! first milliampere above zero already gives flow (a relay: the loop limit-cycles and θ never
//! settles within the alignment tolerance). The estimate adapts only on evidence a servo
//! loop gives every cycle: the spool command asks for flow (current clearly above the
//! estimate) and the cylinder does not move in that direction for a persistence time → the
//! start current is higher; the cylinder moves in the commanded direction while the current
//! is still below the estimate → it is lower. Bounded to a configured band around the
//! configured figure, frozen when the stroke sensor is not finite. The valve's own
//! compensation map ([`crate::hydraulics::Valve::current_for_deadband_ma`]) then uses the
//! estimate.

/// Tuning of the estimator (shared by the three channels).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadbandTuning {
    /// Cylinder speed below which the piston counts as standing, m/s.
    pub still_m_per_s: f64,
    /// Time the piston must stand while flow is commanded before the estimate rises, s.
    pub stuck_s: f64,
    /// Current margin above the estimate that counts as "flow commanded", mA.
    pub margin_ma: f64,
    /// Adaptation rate, mA/s.
    pub rate_ma_per_s: f64,
    /// Largest relative deviation of the estimate from the configured dead band.
    pub band: f64,
    /// Time constant of the speed filter, s.
    pub speed_tau_s: f64,
}

impl Default for DeadbandTuning {
    fn default() -> Self {
        Self {
            still_m_per_s: 1.0e-3,
            stuck_s: 0.15,
            // The loop's ask near alignment is small: the tilt's kp over the 0.12–0.3°
            // between the alignment and hold tolerances is 17–42 mA above the start
            // current, so a 40 mA margin saw a stuck tilt only beyond the hold tolerance
            // (in-ground alignment timeouts 14 → 6 of 112, docs/robustness.md).
            margin_ma: 10.0,
            rate_ma_per_s: 80.0,
            band: 0.3,
            speed_tau_s: 0.04,
        }
    }
}

/// One valve's estimator state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadbandEstimator {
    configured_ma: f64,
    estimate_ma: f64,
    z_prev_m: Option<f64>,
    speed_m_per_s: f64,
    stuck_s: f64,
    early_s: f64,
}

impl DeadbandEstimator {
    /// Starts at the configured dead band (mA).
    #[must_use]
    pub fn new(configured_ma: f64) -> Self {
        Self {
            configured_ma,
            estimate_ma: configured_ma,
            z_prev_m: None,
            speed_m_per_s: 0.0,
            stuck_s: 0.0,
            early_s: 0.0,
        }
    }

    /// The current estimate of the start current, mA.
    #[must_use]
    pub fn estimate_ma(&self) -> f64 {
        self.estimate_ma
    }

    /// The filtered cylinder speed, m/s (+ extends).
    #[must_use]
    pub fn speed_m_per_s(&self) -> f64 {
        self.speed_m_per_s
    }

    /// Forgets the speed history (the next sample restarts the filter); keeps the estimate,
    /// which is a property of the valve, not of the engagement.
    pub fn restart(&mut self) {
        self.z_prev_m = None;
        self.speed_m_per_s = 0.0;
        self.stuck_s = 0.0;
        self.early_s = 0.0;
    }

    /// Feeds one cycle: the measured cylinder length z (m), the coil current magnitude the
    /// previous cycle commanded (mA, ≥ 0) with the cylinder direction it asked for (+1
    /// extend, −1 retract, 0 none), and dt (s).
    pub fn update(&mut self, t: &DeadbandTuning, z_m: f64, i_prev_ma: f64, dir: f64, dt_s: f64) {
        if !(z_m.is_finite() && i_prev_ma.is_finite() && dt_s.is_finite() && dt_s > 0.0) {
            self.restart();
            return;
        }
        let Some(z_prev) = self.z_prev_m.replace(z_m) else {
            return;
        };
        let raw = (z_m - z_prev) / dt_s;
        let a = dt_s / (t.speed_tau_s + dt_s);
        self.speed_m_per_s += a * (raw - self.speed_m_per_s);
        let along = self.speed_m_per_s * dir;
        if dir != 0.0 && i_prev_ma > self.estimate_ma + t.margin_ma && along < t.still_m_per_s {
            self.stuck_s += dt_s;
            if self.stuck_s >= t.stuck_s {
                self.estimate_ma += t.rate_ma_per_s * dt_s;
            }
        } else {
            self.stuck_s = 0.0;
        }
        // Flow clearly below the estimate, persistently (not the spool's lag or the oil's
        // spring after a larger command): the start current is lower.
        if dir != 0.0 && i_prev_ma < self.estimate_ma - t.margin_ma && along > 3.0 * t.still_m_per_s
        {
            self.early_s += dt_s;
            if self.early_s >= t.stuck_s {
                self.estimate_ma -= t.rate_ma_per_s * dt_s;
            }
        } else {
            self.early_s = 0.0;
        }
        let lo = self.configured_ma * (1.0 - t.band);
        let hi = self.configured_ma * (1.0 + t.band);
        self.estimate_ma = self.estimate_ma.clamp(lo, hi);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_standing_cylinder_under_commanded_flow_raises_the_estimate() {
        let t = DeadbandTuning::default();
        let mut e = DeadbandEstimator::new(400.0);
        for _ in 0..200 {
            e.update(&t, 2.0, 460.0, 1.0, 0.01);
        }
        assert!(e.estimate_ma() > 420.0, "{}", e.estimate_ma());
        assert!(e.estimate_ma() <= 520.0 + 1e-9);
    }

    #[test]
    fn a_small_ask_near_alignment_counts_as_flow_commanded() {
        // 20 mA above the estimate: what the tilt loop asks with θ between the alignment and
        // hold tolerances. A valve whose start current is higher stands, and that is seen.
        let t = DeadbandTuning::default();
        let mut e = DeadbandEstimator::new(400.0);
        for _ in 0..100 {
            e.update(&t, 2.0, 420.0, -1.0, 0.01);
        }
        assert!(e.estimate_ma() > 405.0, "{}", e.estimate_ma());
    }

    #[test]
    fn motion_below_the_estimate_lowers_it_and_noise_does_not() {
        let t = DeadbandTuning::default();
        let mut e = DeadbandEstimator::new(400.0);
        let mut z = 2.0;
        for _ in 0..100 {
            z += 0.01 * 0.01; // 10 mm/s extending at 380 mA
            e.update(&t, z, 340.0, 1.0, 0.01);
        }
        assert!(e.estimate_ma() < 390.0, "{}", e.estimate_ma());
        // Standing still with no flow asked: unchanged.
        let mut f = DeadbandEstimator::new(400.0);
        for k in 0..500 {
            let noise = if k % 2 == 0 { 1e-5 } else { -1e-5 };
            f.update(&t, 2.0 + noise, 0.0, 0.0, 0.01);
        }
        assert!((f.estimate_ma() - 400.0).abs() < 1e-12);
    }

    #[test]
    fn non_finite_lengths_freeze_it() {
        let t = DeadbandTuning::default();
        let mut e = DeadbandEstimator::new(400.0);
        for _ in 0..100 {
            e.update(&t, f64::NAN, 800.0, 1.0, 0.01);
        }
        assert!((e.estimate_ma() - 400.0).abs() < 1e-12);
    }
}
