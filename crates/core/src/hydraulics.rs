//! Hydraulic side of a channel: cylinder end stops and areas, and the proportional valve's
//! flow law (eqs 3, 4) inverted at a nominal pressure drop, with the coil's dead band and
//! saturation.
//!
//! Sign conventions: a spool fraction u ∈ [−1, 1] is positive when it *increases the joint
//! angle*; the valve's `polarity` turns it into a coil current whose sign the bus defines
//! (positive current supplies the cap-side chamber p, extending the cylinder).

use crate::config::{CylinderConfig, ValveConfig};

/// Litres per minute → m³/s.
const M3_PER_S_PER_L_PER_MIN: f64 = 1e-3 / 60.0;

/// A cylinder's length limits and effective areas (all cylinders of the channel together).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cylinder {
    z_min_m: f64,
    z_max_m: f64,
    margin_m: f64,
    cap_area_m2: f64,
    annulus_area_m2: f64,
}

impl Cylinder {
    /// From a (validated) cylinder configuration.
    ///
    /// ```
    /// use sheetpiler_core::{config::ControllerConfig, hydraulics::Cylinder};
    /// let c = Cylinder::from_config(&ControllerConfig::default().joints.boom.cylinder);
    /// assert!((c.z_max_m() - 3.51).abs() < 1e-12);
    /// ```
    #[must_use]
    pub fn from_config(c: &CylinderConfig) -> Self {
        let n = f64::from(c.count);
        let bore_m = c.bore_mm * 1e-3;
        let rod_m = c.rod_mm * 1e-3;
        let cap = std::f64::consts::FRAC_PI_4 * bore_m * bore_m;
        let rod = std::f64::consts::FRAC_PI_4 * rod_m * rod_m;
        Self {
            z_min_m: c.retracted_m,
            z_max_m: c.retracted_m + c.stroke_m,
            margin_m: c.end_margin_m,
            cap_area_m2: n * cap,
            annulus_area_m2: n * (cap - rod),
        }
    }

    /// Cap side (piston) area of all the channel's cylinders together, m².
    #[must_use]
    pub fn cap_area_m2(&self) -> f64 {
        self.cap_area_m2
    }

    /// Rod side (annulus) area of all the channel's cylinders together, m².
    #[must_use]
    pub fn annulus_area_m2(&self) -> f64 {
        self.annulus_area_m2
    }

    /// Fully retracted length, m.
    ///
    /// ```
    /// # use sheetpiler_core::{config::ControllerConfig, hydraulics::Cylinder};
    /// let c = Cylinder::from_config(&ControllerConfig::default().joints.arm.cylinder);
    /// assert_eq!(c.z_min_m(), 1.85);
    /// ```
    #[must_use]
    pub fn z_min_m(&self) -> f64 {
        self.z_min_m
    }

    /// Fully extended length, m.
    ///
    /// ```
    /// # use sheetpiler_core::{config::ControllerConfig, hydraulics::Cylinder};
    /// let c = Cylinder::from_config(&ControllerConfig::default().joints.arm.cylinder);
    /// assert!((c.z_max_m() - 3.37).abs() < 1e-12);
    /// ```
    #[must_use]
    pub fn z_max_m(&self) -> f64 {
        self.z_max_m
    }

    /// The end stop whose margin zone contains length z (m), as that stop's length (m);
    /// `None` when z is clear of both. A non-finite z reports the retracted stop (fail safe).
    ///
    /// ```
    /// # use sheetpiler_core::{config::ControllerConfig, hydraulics::Cylinder};
    /// let c = Cylinder::from_config(&ControllerConfig::default().joints.arm.cylinder);
    /// assert_eq!(c.end_stop_near_m(1.86), Some(1.85));
    /// assert_eq!(c.end_stop_near_m(2.5), None);
    /// ```
    #[must_use]
    pub fn end_stop_near_m(&self, z_m: f64) -> Option<f64> {
        if !z_m.is_finite() || z_m < self.z_min_m + self.margin_m {
            Some(self.z_min_m)
        } else if z_m > self.z_max_m - self.margin_m {
            Some(self.z_max_m)
        } else {
            None
        }
    }

    /// Clamps a length setpoint (m) into the usable range inside the end-stop margins.
    ///
    /// ```
    /// # use sheetpiler_core::{config::ControllerConfig, hydraulics::Cylinder};
    /// let c = Cylinder::from_config(&ControllerConfig::default().joints.arm.cylinder);
    /// assert!((c.clamp_m(9.0) - 3.35).abs() < 1e-12);
    /// ```
    #[must_use]
    pub fn clamp_m(&self, z_m: f64) -> f64 {
        let lo = self.z_min_m + self.margin_m;
        let hi = self.z_max_m - self.margin_m;
        if z_m.is_finite() {
            z_m.clamp(lo, hi)
        } else {
            lo
        }
    }

    /// Flow the valve must meter in (m³/s, magnitude) to move the piston at ż (m/s): into the
    /// cap side when extending, into the rod side when retracting.
    ///
    /// ```
    /// # use sheetpiler_core::{config::ControllerConfig, hydraulics::Cylinder};
    /// let c = Cylinder::from_config(&ControllerConfig::default().joints.boom.cylinder);
    /// assert!(c.meter_in_flow_m3_per_s(0.01) > c.meter_in_flow_m3_per_s(-0.01));
    /// ```
    #[must_use]
    pub fn meter_in_flow_m3_per_s(&self, z_dot_m_per_s: f64) -> f64 {
        if z_dot_m_per_s >= 0.0 {
            self.cap_area_m2 * z_dot_m_per_s
        } else {
            -self.annulus_area_m2 * z_dot_m_per_s
        }
    }
}

impl Cylinder {
    /// Load pressure (Pa, + extends) of chamber pressures `cap_pa` and `rod_pa`: the net
    /// force on the rod over the cap area, what the pressure feedback damps with.
    ///
    /// ```
    /// # use sheetpiler_core::{config::ControllerConfig, hydraulics::Cylinder};
    /// let c = Cylinder::from_config(&ControllerConfig::default().joints.boom.cylinder);
    /// assert_eq!(c.load_pressure_pa(100e5, 0.0), 100e5);
    /// assert!(c.load_pressure_pa(100e5, 100e5) > 0.0);
    /// ```
    #[must_use]
    pub fn load_pressure_pa(&self, cap_pa: f64, rod_pa: f64) -> f64 {
        cap_pa - rod_pa * self.annulus_area_m2 / self.cap_area_m2
    }

    /// Piston speed (m/s, signed, + extends) produced by a metered-in flow q (m³/s) fed to the
    /// cap side (`extend = true`) or the rod side: the inverse of
    /// [`Cylinder::meter_in_flow_m3_per_s`].
    ///
    /// ```
    /// # use sheetpiler_core::{config::ControllerConfig, hydraulics::Cylinder};
    /// let c = Cylinder::from_config(&ControllerConfig::default().joints.arm.cylinder);
    /// let v = c.speed_for_flow_m_per_s(1e-3, false);
    /// assert!((c.meter_in_flow_m3_per_s(v) - 1e-3).abs() < 1e-15);
    /// ```
    #[must_use]
    pub fn speed_for_flow_m_per_s(&self, q_m3_per_s: f64, extend: bool) -> f64 {
        if extend {
            q_m3_per_s / self.cap_area_m2
        } else {
            -q_m3_per_s / self.annulus_area_m2
        }
    }
}

/// A proportional valve channel: flow law inverse and coil current map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Valve {
    /// Flow at full spool and the feed-forward's drop, `[extend, retract]`, m³/s.
    q_ff_m3_per_s: [f64; 2],
    /// Start current of a positive coil current (extend), mA.
    deadband_ma: f64,
    /// Start current of a negative coil current (retract), mA.
    deadband_retract_ma: f64,
    full_flow_ma: f64,
    limit_ma: f64,
    polarity: f64,
    ramp_fraction: f64,
    dither_fraction: f64,
}

impl Valve {
    /// From a (validated) valve configuration.
    ///
    /// ```
    /// use sheetpiler_core::{config::ControllerConfig, hydraulics::Valve};
    /// let v = Valve::from_config(&ControllerConfig::default().valves.boom);
    /// assert_eq!(v.limit_ma(), 1200.0);
    /// ```
    #[must_use]
    pub fn from_config(v: &ValveConfig) -> Self {
        // Eqs 3, 4 with c = q_nom/(u_max·√Δp_nom): at full spool and a drop Δp per edge the
        // flow is q_nom·√(Δp/Δp_nom).
        let drop = (v.dp_ff_bar.unwrap_or(v.dp_nom_bar) / v.dp_nom_bar).sqrt();
        let [deadband_ma, deadband_retract_ma] = v.deadbands_ma();
        Self {
            q_ff_m3_per_s: v
                .rated_flows_l_per_min()
                .map(|q| q * M3_PER_S_PER_L_PER_MIN * drop),
            deadband_ma,
            deadband_retract_ma,
            full_flow_ma: v.full_flow_ma,
            limit_ma: v.limit_ma,
            polarity: f64::from(v.polarity),
            ramp_fraction: v.ramp_fraction,
            dither_fraction: v.dither_fraction,
        }
    }

    /// Amplitude of the dither the angular law adds to this valve's spool command (spool
    /// fraction; 0: none).
    #[must_use]
    pub fn dither_fraction(&self) -> f64 {
        self.dither_fraction
    }

    /// Current limit, mA.
    ///
    /// ```
    /// # use sheetpiler_core::{config::ControllerConfig, hydraulics::Valve};
    /// assert_eq!(Valve::from_config(&ControllerConfig::default().valves.arm).limit_ma(), 1200.0);
    /// ```
    #[must_use]
    pub fn limit_ma(&self) -> f64 {
        self.limit_ma
    }

    /// Spool fraction (magnitude, unclamped) that meters the flow q (m³/s) into a cylinder
    /// that extends (`extend`, a positive coil current) or retracts, at the feed-forward's
    /// assumed pressure drop: the inverse of eqs 3, 4 with that direction's rated flow.
    ///
    /// ```
    /// # use sheetpiler_core::{config::ControllerConfig, hydraulics::Valve};
    /// let mut cfg = ControllerConfig::default().valves.arm;
    /// cfg.q_nom_retract_l_per_min = Some(72.0);
    /// let v = Valve::from_config(&cfg);
    /// // 45 L/min is half of the rated 90 L/min at 35 bar, 5/8 of the retract edge's 72.
    /// assert!((v.fraction_for_flow(45e-3 / 60.0, true) - 0.5).abs() < 1e-12);
    /// assert!((v.fraction_for_flow(45e-3 / 60.0, false) - 0.625).abs() < 1e-12);
    /// ```
    #[must_use]
    pub fn fraction_for_flow(&self, q_m3_per_s: f64, extend: bool) -> f64 {
        q_m3_per_s / self.rated_flow_m3_per_s(extend)
    }

    /// Flow (m³/s, magnitude) metered at spool fraction u in one direction at the
    /// feed-forward's assumed pressure drop (eqs 3, 4 at that drop); the inverse of
    /// [`Valve::fraction_for_flow`].
    ///
    /// ```
    /// # use sheetpiler_core::{config::ControllerConfig, hydraulics::Valve};
    /// let v = Valve::from_config(&ControllerConfig::default().valves.boom);
    /// assert!((v.flow_for_fraction_m3_per_s(-0.5, false) - 0.75e-3).abs() < 1e-15);
    /// ```
    #[must_use]
    pub fn flow_for_fraction_m3_per_s(&self, u: f64, extend: bool) -> f64 {
        u.abs().min(1.0) * self.rated_flow_m3_per_s(extend)
    }

    /// Flow at full spool and the feed-forward's drop in one direction, m³/s.
    fn rated_flow_m3_per_s(&self, extend: bool) -> f64 {
        let [extend_m3_per_s, retract_m3_per_s] = self.q_ff_m3_per_s;
        if extend {
            extend_m3_per_s
        } else {
            retract_m3_per_s
        }
    }

    /// Coil current in mA for a spool fraction u (positive increases the joint angle): the
    /// dead band is compensated (flow starts at `deadband_ma`, or `deadband_retract_ma` for a
    /// negative coil current), full flow at `full_flow_ma`,
    /// a linear ramp from 0 below `ramp_fraction`, polarity applied, and the result limited to
    /// ±`limit_ma`. Non-finite u gives 0.
    ///
    /// ```
    /// # use sheetpiler_core::{config::ControllerConfig, hydraulics::Valve};
    /// let v = Valve::from_config(&ControllerConfig::default().valves.arm);
    /// assert_eq!(v.current_ma(0.0), 0.0);
    /// // Arm polarity −1: raising φ2 needs negative current.
    /// assert!((v.current_ma(0.5) + 800.0).abs() < 1e-9);
    /// assert_eq!(v.current_ma(f64::NAN), 0.0);
    /// ```
    #[must_use]
    pub fn current_ma(&self, u: f64) -> f64 {
        self.current_for_deadband_ma(u, self.deadband_ma())
    }

    /// [`Valve::current_ma`] with another start current (an online estimate, mA) in place of
    /// the configured dead band's mean ([`Valve::deadband_ma`]); each direction keeps its
    /// configured offset from that mean. A non-finite or non-positive estimate uses the
    /// configured figures.
    ///
    /// ```
    /// # use sheetpiler_core::{config::ControllerConfig, hydraulics::Valve};
    /// let v = Valve::from_config(&ControllerConfig::default().valves.boom);
    /// assert!((v.current_for_deadband_ma(0.5, 440.0) - 820.0).abs() < 1e-9);
    /// ```
    #[must_use]
    pub fn current_for_deadband_ma(&self, u: f64, deadband_ma: f64) -> f64 {
        if !u.is_finite() {
            return 0.0;
        }
        let u = u.clamp(-1.0, 1.0);
        // The coil current's sign decides the direction, hence the start current.
        let extend = u * self.polarity >= 0.0;
        let configured = if extend {
            self.deadband_ma
        } else {
            self.deadband_retract_ma
        };
        let db = if deadband_ma.is_finite() && deadband_ma > 0.0 {
            (deadband_ma + configured - self.deadband_ma()).clamp(0.0, self.full_flow_ma)
        } else {
            configured
        };
        let span = self.full_flow_ma - db;
        let mag = u.abs();
        let i = if mag >= self.ramp_fraction {
            db + mag * span
        } else {
            // ramp_fraction > 0 here since mag ≥ 0.
            mag / self.ramp_fraction * (db + self.ramp_fraction * span)
        };
        (u.signum() * self.polarity * i).clamp(-self.limit_ma, self.limit_ma)
    }

    /// The configured dead band (start current), mA: the mean of the two directions'.
    #[must_use]
    pub fn deadband_ma(&self) -> f64 {
        0.5 * (self.deadband_ma + self.deadband_retract_ma)
    }

    /// The valve's polarity (+1/−1): the sign of a current that raises the joint angle.
    #[must_use]
    pub fn polarity(&self) -> f64 {
        self.polarity
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // exact limits and zeros are the point of these checks
mod tests {
    use super::*;
    use crate::config::ControllerConfig;

    #[test]
    fn each_direction_starts_at_its_own_current_and_an_estimate_keeps_their_offset() {
        let mut cfg = ControllerConfig::default().valves.arm; // polarity −1
        cfg.deadband_ma = 360.0; // extend: a positive coil current
        cfg.deadband_retract_ma = Some(440.0);
        let v = Valve::from_config(&cfg);
        assert!((v.deadband_ma() - 400.0).abs() < 1e-12);
        let u = 0.25; // raises φ2: a negative current on this valve (retract)
        let span_retract = 1200.0 - 440.0;
        assert!((v.current_ma(u) + (440.0 + u * span_retract)).abs() < 1e-9);
        let span_extend = 1200.0 - 360.0;
        assert!((v.current_ma(-u) - (360.0 + u * span_extend)).abs() < 1e-9);
        // An online estimate 20 mA above the mean moves both directions by 20 mA.
        assert!(
            (v.current_for_deadband_ma(-u, 420.0) - (380.0 + u * (1200.0 - 380.0))).abs() < 1e-9
        );
        assert!(
            (v.current_for_deadband_ma(u, 420.0) + (460.0 + u * (1200.0 - 460.0))).abs() < 1e-9
        );
        // Without deadband_retract_ma both directions are symmetric.
        let sym = Valve::from_config(&ControllerConfig::default().valves.arm);
        assert!((sym.current_ma(u) + sym.current_ma(-u)).abs() < 1e-12);
    }

    #[test]
    fn current_map_is_odd_monotonic_and_limited() {
        let mut cfg = ControllerConfig::default().valves.boom;
        cfg.limit_ma = 1000.0;
        let v = Valve::from_config(&cfg);
        let mut prev = -f64::INFINITY;
        for i in -100..=100 {
            let u = f64::from(i) / 80.0;
            let c = v.current_ma(u);
            assert!(c >= prev);
            assert!(c.abs() <= 1000.0);
            assert!((c + v.current_ma(-u)).abs() < 1e-9);
            prev = c;
        }
        // Continuous at the ramp edge.
        let a = v.current_ma(0.02 - 1e-12);
        let b = v.current_ma(0.02);
        assert!((a - b).abs() < 1e-6);
        assert!((b - (400.0 + 0.02 * 800.0)).abs() < 1e-9);
    }

    #[test]
    fn feed_forward_pressure_drop_scales_flow() {
        let mut cfg = ControllerConfig::default().valves.boom;
        cfg.dp_ff_bar = Some(4.0 * cfg.dp_nom_bar);
        let v = Valve::from_config(&cfg);
        // Twice the flow per spool fraction at four times the drop (√ law).
        assert!((v.fraction_for_flow(90e-3 / 60.0, true) - 0.5).abs() < 1e-12);
        assert!((v.fraction_for_flow(90e-3 / 60.0, false) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn areas_follow_the_bores() {
        let c = Cylinder::from_config(&ControllerConfig::default().joints.boom.cylinder);
        let cap = 2.0 * std::f64::consts::FRAC_PI_4 * 0.12 * 0.12;
        assert!((c.meter_in_flow_m3_per_s(1.0) - cap).abs() < 1e-12);
        let ann = cap - 2.0 * std::f64::consts::FRAC_PI_4 * 0.085 * 0.085;
        assert!((c.meter_in_flow_m3_per_s(-1.0) - ann).abs() < 1e-12);
    }
}
