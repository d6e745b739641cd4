//! Proportional valve: coil current → spool (dead band, saturation, first-order lag) and the
//! paper's four-edge orifice law (eqs 3a, 3b, 4a, 4b) with a laminar region near Δp = 0.
//!
//! Spool position is normalised to [−1, 1] (u/u_max of the paper). With
//! c = q_nom/(u_max·√ΔP_nom) every edge passes q_nom at full spool and ΔP_nom. For x > 0 the
//! supply feeds chamber p (cap side, the cylinder extends) and chamber m (rod side) drains to
//! tank; for x < 0 the other way round. Each edge also leaks laminarly (closed-centre spool).

use super::params::{ValveParams, ValveTrim};

/// Flow through one orifice with the smooth law q = k·Δp/(Δp² + Δp_l²)^¼: turbulent
/// (k·sgn(Δp)·√|Δp|) for |Δp| ≫ Δp_l, laminar and finite-slope near zero. Returns the flow and
/// its derivative with respect to Δp.
pub fn orifice(k: f64, dp_pa: f64, laminar_pa: f64) -> (f64, f64) {
    let a2 = laminar_pa * laminar_pa;
    let s = dp_pa * dp_pa + a2;
    let r = s.powf(0.25);
    let q = k * dp_pa / r;
    // d/dΔp [Δp·s^(−1/4)] = s^(−5/4)·(Δp²/2 + a²)
    let dq = k * (0.5 * dp_pa * dp_pa + a2) / (s * r);
    (q, dq)
}

/// Spool target for a coil current: 0 inside the dead band, linear up to full flow, saturating.
/// Positive current opens towards "extend".
pub fn spool_target(p: &ValveParams, current_ma: f64) -> f64 {
    spool_target_trimmed(p, &ValveTrim::default(), current_ma)
}

/// [`spool_target`] of one valve section whose dead band differs per direction by `trim`
/// (the full-flow current stays the data sheet's).
pub fn spool_target_trimmed(p: &ValveParams, trim: &ValveTrim, current_ma: f64) -> f64 {
    if !current_ma.is_finite() {
        return 0.0;
    }
    let scale = if current_ma >= 0.0 {
        trim.deadband_scale[0]
    } else {
        trim.deadband_scale[1]
    };
    let deadband = p.deadband_ma * scale;
    let mag = current_ma.abs();
    if mag <= deadband {
        return 0.0;
    }
    let x = ((mag - deadband) / (p.full_flow_ma - deadband)).min(1.0);
    x.copysign(current_ma)
}

/// Flows into the two chambers of one function (positive into the chamber), into the valve
/// from the supply, and the diagonal derivatives used by the implicit pressure update.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ValveFlows {
    /// Flow into chamber p (cap side).
    pub q_a_m3_per_s: f64,
    /// Flow into chamber m (rod side).
    pub q_b_m3_per_s: f64,
    /// Flow drawn from the supply node.
    pub q_supply_m3_per_s: f64,
    /// −∂q_a/∂p_a (≥ 0).
    pub g_a: f64,
    /// −∂q_b/∂p_b (≥ 0).
    pub g_b: f64,
    /// ∂q_supply/∂p_s (≥ 0).
    pub g_s: f64,
}

/// One proportional valve section: data plus the spool state.
#[derive(Debug, Clone, PartialEq)]
pub struct Valve {
    /// Orifice coefficient c·u_max (flow per √Pa at full spool) for x ≥ 0 and x < 0.
    c_full: [f64; 2],
    laminar_pa: f64,
    leak: f64,
    tau_s: f64,
    /// Normalised spool position in [−1, 1].
    spool: f64,
}

impl Valve {
    /// A closed valve with coefficient c = q_nom/(u_max·√ΔP_nom) (u_max = 1, normalised).
    pub fn new(p: &ValveParams) -> Self {
        Self::with_trim(p, &ValveTrim::default())
    }

    /// A closed valve section that deviates from the data sheet by `trim` (flow gain per
    /// direction, its own spool time constant).
    pub fn with_trim(p: &ValveParams, trim: &ValveTrim) -> Self {
        let c = p.nominal_flow_m3_per_s / p.nominal_pressure_drop_pa.sqrt();
        Self {
            c_full: trim.flow_scale.map(|f| c * f),
            laminar_pa: p.laminar_pressure_pa,
            leak: p.leakage_m3_per_s_pa,
            tau_s: trim
                .spool_time_constant_s
                .unwrap_or(p.spool_time_constant_s),
            spool: 0.0,
        }
    }

    /// Normalised spool position.
    pub fn spool(&self) -> f64 {
        self.spool
    }

    /// Moves the spool towards `target` by one first-order lag step of `dt_s` (exact).
    pub fn advance_spool(&mut self, target: f64, dt_s: f64) {
        let target = if target.is_finite() {
            target.clamp(-1.0, 1.0)
        } else {
            0.0
        };
        let alpha = 1.0 - (-dt_s / self.tau_s).exp();
        self.spool += (target - self.spool) * alpha;
    }

    /// Edge flows for supply `ps`, tank `pt` and chamber pressures `pa` (cap), `pb` (rod).
    pub fn flows(&self, ps: f64, pt: f64, pa: f64, pb: f64) -> ValveFlows {
        let x = self.spool;
        let k = if x >= 0.0 {
            self.c_full[0]
        } else {
            self.c_full[1]
        } * x.abs();
        let lam = self.laminar_pa;
        let mut f = ValveFlows::default();
        if x >= 0.0 {
            // eq 3a: P → A; eq 3b: B → T.
            let (q_in, d_in) = orifice(k, ps - pa, lam);
            let (q_out, d_out) = orifice(k, pb - pt, lam);
            f.q_a_m3_per_s = q_in;
            f.g_a = d_in;
            f.q_b_m3_per_s = -q_out;
            f.g_b = d_out;
            f.q_supply_m3_per_s = q_in;
            f.g_s = d_in;
        } else {
            // eq 4a: A → T; eq 4b: P → B.
            let (q_out, d_out) = orifice(k, pa - pt, lam);
            let (q_in, d_in) = orifice(k, ps - pb, lam);
            f.q_a_m3_per_s = -q_out;
            f.g_a = d_out;
            f.q_b_m3_per_s = q_in;
            f.g_b = d_in;
            f.q_supply_m3_per_s = q_in;
            f.g_s = d_in;
        }
        // Laminar leakage of all four edges of the closed-centre spool.
        let l = self.leak;
        f.q_a_m3_per_s += l * (ps - pa) + l * (pt - pa);
        f.q_b_m3_per_s += l * (ps - pb) + l * (pt - pb);
        f.q_supply_m3_per_s += l * (ps - pa) + l * (ps - pb);
        f.g_a += 2.0 * l;
        f.g_b += 2.0 * l;
        f.g_s += 2.0 * l;
        f
    }
}

#[cfg(test)]
// Dead band, saturation and the zero crossing are exact by construction.
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    #[test]
    fn nominal_flow_at_nominal_drop() {
        let p = ValveParams::default();
        let mut v = Valve::new(&p);
        v.spool = 1.0;
        let ps = 10.0e6 + p.nominal_pressure_drop_pa;
        let f = v.flows(ps, 0.0, 10.0e6, p.nominal_pressure_drop_pa);
        let leak = p.leakage_m3_per_s_pa * (ps - 10.0e6 - 10.0e6);
        let rel = (f.q_a_m3_per_s - leak - p.nominal_flow_m3_per_s) / p.nominal_flow_m3_per_s;
        // Laminar smoothing changes the turbulent law by (1 + (Δp_l/Δp)²)^(-1/4) ≈ 0.1 %.
        assert!(rel.abs() < 2e-3, "{rel}");
        assert!(f.q_b_m3_per_s < 0.0);
    }

    #[test]
    fn orifice_is_smooth_and_monotone() {
        let mut last = f64::MIN;
        for k in -2000..=2000 {
            let dp = f64::from(k) * 1e3;
            let (q, dq) = orifice(1e-6, dp, 0.2e6);
            assert!(q > last);
            assert!(dq > 0.0 && dq.is_finite());
            last = q;
        }
        assert_eq!(orifice(1e-6, 0.0, 0.2e6).0, 0.0);
    }

    #[test]
    fn deadband_and_saturation() {
        let p = ValveParams::default();
        assert_eq!(spool_target(&p, 399.0), 0.0);
        assert_eq!(spool_target(&p, -400.0), 0.0);
        assert!((spool_target(&p, 800.0) - 0.5).abs() < 1e-12);
        assert!((spool_target(&p, -800.0) + 0.5).abs() < 1e-12);
        assert_eq!(spool_target(&p, 5000.0), 1.0);
        assert_eq!(spool_target(&p, f64::NAN), 0.0);
    }

    #[test]
    fn trim_changes_dead_band_and_gain_per_direction() {
        let p = ValveParams::default();
        let trim = ValveTrim {
            deadband_scale: [0.85, 1.15],
            flow_scale: [1.2, 0.8],
            spool_time_constant_s: Some(0.05),
        };
        // 0.85 × 400 = 340 mA opens the extend side; 1.15 × 400 = 460 mA the retract side.
        assert!(spool_target_trimmed(&p, &trim, 350.0) > 0.0);
        assert_eq!(spool_target_trimmed(&p, &trim, -450.0), 0.0);
        assert!(spool_target_trimmed(&p, &trim, -470.0) < 0.0);
        assert_eq!(spool_target_trimmed(&p, &trim, 1200.0), 1.0);
        let mut v = Valve::with_trim(&p, &trim);
        let nominal = Valve::new(&p);
        v.spool = 0.5;
        let mut n = nominal.clone();
        n.spool = 0.5;
        let ratio = |a: &Valve, b: &Valve| {
            a.flows(20e6, 0.0, 10e6, 5e6).q_supply_m3_per_s
                / b.flows(20e6, 0.0, 10e6, 5e6).q_supply_m3_per_s
        };
        assert!((ratio(&v, &n) - 1.2).abs() < 3e-3, "{}", ratio(&v, &n));
        v.spool = -0.5;
        n.spool = -0.5;
        assert!((ratio(&v, &n) - 0.8).abs() < 3e-3, "{}", ratio(&v, &n));
        assert!((v.tau_s - 0.05).abs() < 1e-15);
    }

    #[test]
    fn spool_lag_reaches_63_percent_at_tau() {
        let p = ValveParams::default();
        let mut v = Valve::new(&p);
        for _ in 0..200 {
            v.advance_spool(1.0, p.spool_time_constant_s / 200.0);
        }
        assert!((v.spool() - (1.0 - (-1.0_f64).exp())).abs() < 1e-9);
    }
}
