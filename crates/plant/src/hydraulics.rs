//! Hydraulic circuit: double-acting cylinders with two chamber pressures, relief valves,
//! a pressure-compensated pump feeding a supply node, and the stiff-stable pressure update.
//!
//! Chamber pressure obeys ṗ = β/V·(q − V̇) (mass conservation with constant effective bulk
//! modulus). Because the orifice, relief and leakage conductances make this ODE stiff at small
//! volumes, every pressure is advanced linearly implicitly with its own diagonal conductance:
//! p⁺ = p + h·(β/V)·(q − V̇) / (1 + h·(β/V)·G), which is unconditionally stable and exact
//! for a linear leak. Several functions share the supply node; each is coupled explicitly
//! through the node pressure of the previous sub-step.

use super::params::{CylinderParams, HydraulicParams};

/// Smooth relief characteristic: flow to tank for pressure `p_pa` above cracking `crack_pa`,
/// reaching `rated` flow at `crack + override`; a softplus of width `smooth_pa` rounds the
/// corner. Returns flow and its derivative.
pub fn relief_flow(
    p_pa: f64,
    crack_pa: f64,
    override_pa: f64,
    rated: f64,
    smooth_pa: f64,
) -> (f64, f64) {
    let g = rated / override_pa;
    let x = (p_pa - crack_pa) / smooth_pa;
    // softplus(x) = ln(1 + e^x), computed without overflow.
    let softplus = if x > 30.0 {
        x
    } else if x < -30.0 {
        x.exp()
    } else {
        x.exp().ln_1p()
    };
    let sigmoid = if x >= 0.0 {
        1.0 / (1.0 + (-x).exp())
    } else {
        let e = x.exp();
        e / (1.0 + e)
    };
    (g * smooth_pa * softplus, g * sigmoid)
}

/// Pressure-compensated pump: full flow up to the regulation band, then linearly less, zero
/// at the compensator pressure. Returns flow and −∂q/∂p (≥ 0).
pub fn pump_flow(h: &HydraulicParams, ps_pa: f64) -> (f64, f64) {
    let start = h.pump_compensator_pa - h.pump_regulation_band_pa;
    if ps_pa <= start {
        (h.pump_flow_m3_per_s, 0.0)
    } else if ps_pa >= h.pump_compensator_pa {
        (0.0, 0.0)
    } else {
        let g = h.pump_flow_m3_per_s / h.pump_regulation_band_pa;
        (g * (h.pump_compensator_pa - ps_pa), g)
    }
}

/// One hydraulic function's cylinder(s), lumped: `count` identical cylinders in parallel act as
/// one with `count` times the areas, dead volumes and leakage.
#[derive(Debug, Clone, PartialEq)]
pub struct Cylinder {
    /// Cap (piston) side area.
    pub area_a_m2: f64,
    /// Rod (annulus) side area.
    pub area_b_m2: f64,
    /// Retracted pin-to-pin length.
    pub retracted_m: f64,
    /// Stroke.
    pub stroke_m: f64,
    dead_m3: f64,
    leak_internal: f64,
    /// Viscous seal friction (all cylinders of the function).
    pub friction_n_s_per_m: f64,
    /// Coulomb seal friction (all cylinders of the function), N.
    pub coulomb_friction_n: f64,
    /// Its smoothing velocity scale, m/s.
    pub coulomb_velocity_m_per_s: f64,
    /// Cap side pressure.
    pub p_a_pa: f64,
    /// Rod side pressure.
    pub p_b_pa: f64,
}

impl Cylinder {
    /// Lumped cylinder from its parameter table, with both chambers at `p0_pa`.
    pub fn new(c: &CylinderParams, p0_pa: f64) -> Self {
        let n = f64::from(c.count);
        let bore = std::f64::consts::PI / 4.0 * c.bore_m * c.bore_m;
        let rod = std::f64::consts::PI / 4.0 * c.rod_m * c.rod_m;
        Self {
            area_a_m2: n * bore,
            area_b_m2: n * (bore - rod),
            retracted_m: c.retracted_length_m,
            stroke_m: c.stroke_m,
            dead_m3: n * c.dead_volume_m3,
            leak_internal: n * c.internal_leakage_m3_per_s_pa,
            friction_n_s_per_m: n * c.friction_n_s_per_m,
            coulomb_friction_n: n * c.coulomb_friction_n,
            coulomb_velocity_m_per_s: c.coulomb_velocity_m_per_s,
            p_a_pa: p0_pa,
            p_b_pa: p0_pa,
        }
    }

    /// Piston position from retracted for pin-to-pin length `z_m` (not clamped).
    pub fn position_m(&self, z_m: f64) -> f64 {
        z_m - self.retracted_m
    }

    /// Chamber volumes (cap, rod) at piston position `x_m`, floored at `min_m3`.
    pub fn volumes_m3(&self, x_m: f64, min_m3: f64) -> (f64, f64) {
        let va = self.dead_m3 + self.area_a_m2 * x_m;
        let vb = self.dead_m3 + self.area_b_m2 * (self.stroke_m - x_m);
        (va.max(min_m3), vb.max(min_m3))
    }

    /// Hydraulic force on the rod (extending positive).
    pub fn pressure_force_n(&self) -> f64 {
        self.p_a_pa * self.area_a_m2 - self.p_b_pa * self.area_b_m2
    }

    /// End-stop force (extending positive) and its damping coefficient at position `x_m`,
    /// speed `v_m_per_s`: a stiff spring-damper beyond either end of the stroke that only
    /// pushes (never pulls the piston back into contact).
    pub fn end_stop(&self, h: &HydraulicParams, x_m: f64, v_m_per_s: f64) -> (f64, f64) {
        let (k, c) = (h.end_stop_stiffness_n_per_m, h.end_stop_damping_n_s_per_m);
        if x_m < 0.0 {
            let f = (-k * x_m - c * v_m_per_s).max(0.0);
            (f, if f > 0.0 { c } else { 0.0 })
        } else if x_m > self.stroke_m {
            let f = (-k * (x_m - self.stroke_m) - c * v_m_per_s).min(0.0);
            (f, if f < 0.0 { c } else { 0.0 })
        } else {
            (0.0, 0.0)
        }
    }

    /// Advances both chamber pressures by `h_s` for piston position `x_m`, speed `v_m_per_s`
    /// and valve flows into the chambers (`q_a`, `q_b` with conductances `g_a`, `g_b`).
    #[allow(clippy::too_many_arguments)]
    pub fn update_pressures(
        &mut self,
        hp: &HydraulicParams,
        h_s: f64,
        x_m: f64,
        v_m_per_s: f64,
        q_a: f64,
        g_a: f64,
        q_b: f64,
        g_b: f64,
    ) {
        let (va, vb) = self.volumes_m3(x_m, hp.min_chamber_volume_m3);
        let beta = hp.bulk_modulus_pa;
        let leak = self.leak_internal * (self.p_b_pa - self.p_a_pa);
        let relief = |p: f64| {
            relief_flow(
                p,
                hp.port_relief_pa,
                hp.relief_override_pa,
                hp.relief_rated_flow_m3_per_s,
                hp.relief_smoothing_pa,
            )
        };
        let (ra, dra) = relief(self.p_a_pa);
        let (rb, drb) = relief(self.p_b_pa);
        let net_a = q_a + leak - ra - self.area_a_m2 * v_m_per_s;
        let net_b = q_b - leak - rb + self.area_b_m2 * v_m_per_s;
        let ga = g_a + self.leak_internal + dra;
        let gb = g_b + self.leak_internal + drb;
        self.p_a_pa = implicit_step(self.p_a_pa, h_s * beta / va, net_a, ga, hp.cavitation_pa);
        self.p_b_pa = implicit_step(self.p_b_pa, h_s * beta / vb, net_b, gb, hp.cavitation_pa);
    }

    /// Stored compression energy of both chambers at position `x_m` (see [`chamber_energy_j`]).
    pub fn energy_j(&self, hp: &HydraulicParams, x_m: f64) -> f64 {
        let (va, vb) = self.volumes_m3(x_m, hp.min_chamber_volume_m3);
        chamber_energy_j(va, self.p_a_pa, hp.bulk_modulus_pa)
            + chamber_energy_j(vb, self.p_b_pa, hp.bulk_modulus_pa)
    }
}

/// Linearly implicit pressure step: `gain` = h·β/V, `net` the net inflow, `g` the
/// conductance −∂net/∂p; the result is floored at `floor_pa`.
pub fn implicit_step(p_pa: f64, gain: f64, net: f64, g: f64, floor_pa: f64) -> f64 {
    let next = p_pa + gain * net / (1.0 + gain * g.max(0.0));
    if next.is_finite() {
        next.max(floor_pa)
    } else {
        floor_pa
    }
}

/// Compression energy stored in a chamber of volume `v_m3` at pressure `p_pa` for constant
/// bulk modulus β: V·(β·(e^{p/β} − 1) − p) ≈ V·p²/(2β). With ρ ∝ e^{p/β} this is the exact
/// storage function of ṗ = β/V·(q − V̇): it changes by −p·V̇ when closed and decreases when
/// oil flows from high to low pressure.
pub fn chamber_energy_j(v_m3: f64, p_pa: f64, beta_pa: f64) -> f64 {
    v_m3 * (beta_pa * (p_pa / beta_pa).exp_m1() - p_pa)
}

#[cfg(test)]
// The pump law is piecewise; its end values are exact by construction.
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    #[test]
    fn relief_opens_at_cracking_and_passes_rated_flow() {
        let h = HydraulicParams::default();
        let f = |p| {
            relief_flow(
                p,
                h.main_relief_pa,
                h.relief_override_pa,
                h.relief_rated_flow_m3_per_s,
                h.relief_smoothing_pa,
            )
            .0
        };
        assert!(f(h.main_relief_pa - 2.0e6) < 1e-9);
        let rated = f(h.main_relief_pa + h.relief_override_pa);
        assert!((rated / h.relief_rated_flow_m3_per_s - 1.0).abs() < 1e-3);
    }

    #[test]
    fn closed_chamber_implicit_leak_is_stable_at_huge_steps() {
        // h·β/V·G = 1000: explicit Euler would explode; the implicit
        // step must approach the equilibrium monotonically.
        let mut p = 30.0e6;
        for _ in 0..100 {
            let net = 1e-6 * (0.0 - p);
            p = implicit_step(p, 1e9, net, 1e-6, 0.0);
            assert!((0.0..=30.0e6).contains(&p));
        }
        assert!(p < 1.0);
    }

    #[test]
    fn pump_regulates() {
        let h = HydraulicParams::default();
        assert_eq!(pump_flow(&h, 0.0).0, h.pump_flow_m3_per_s);
        assert_eq!(pump_flow(&h, h.pump_compensator_pa).0, 0.0);
        let mid = h.pump_compensator_pa - 0.5 * h.pump_regulation_band_pa;
        assert!((pump_flow(&h, mid).0 - 0.5 * h.pump_flow_m3_per_s).abs() < 1e-12);
    }

    #[test]
    fn energy_is_quadratic_for_small_pressure() {
        let e = chamber_energy_j(0.01, 1e6, 0.8e9);
        let q = 0.01 * 1e12 / (2.0 * 0.8e9);
        assert!((e / q - 1.0).abs() < 1e-3);
    }
}
