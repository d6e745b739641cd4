//! The flow gain of a valve section from its cylinder's chamber pressures (issue 11's
//! `valves` step, boom and arm: the tilt has no pressure transmitters).
//!
//! Why: the speed a valve gives per mA depends on the load (the pressure drops across its
//! metering edges), so a speed gain measured in one posture is not the valve's. The flow
//! through an edge is k·√Δp with k = g·(I − I₀) growing with the current above the start
//! current I₀, and g·√Δp_nom is the data sheet's flow per mA at its nominal drop.
//!
//! But the chambers are not in steady state on a step: the load changes as the cylinder
//! moves (the pile's toe in the soil), so the pressures ramp and part of each edge's flow
//! compresses the oil instead of moving the piston, and the closed spool and the piston leak.
//! Each chamber's flow balance, on every held step (moving or still), is
//!
//! ```text
//! k·√Δp − s·(V/β)·ṗ + s·l·(p_s + p_t − 2p) = A·u
//! ```
//!
//! with s = +1 for the chamber the valve feeds and −1 for the one it drains, V the chamber's
//! oil volume (from the cylinder's length, plus the hoses'), β the oil's effective bulk
//! modulus (unknown: air, hoses), l the spool's leakage per edge, A the chamber's area and u
//! the cylinder's speed along the direction (k = 0 on a still step). Linear in
//! (g, −g·I₀, 1/β, l): one least-squares fit per direction over both chambers' rows
//! ([`fit`]), compensated for the transmitters' noise in the pressure slopes. One β for both
//! chambers ties the cap side's compressibility, which its small slopes leave loose, to the
//! rod side's; a free capacitance per chamber read the arm's gain 8 % low on average. The
//! piston's leakage is left out: 0.06 L/min at 100 bar, it only loosened the fit. The supply
//! pressure p_s is the pump's setting and p_t the return line's (the configuration's: the
//! machine has no transmitters there).

use nalgebra::{DMatrix, DVector};

use crate::valve_id::Direction;

/// What the flow balance needs to know of the machine: the cylinder's areas (all cylinders
/// of the channel together) and the supply and tank pressures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowModel {
    /// Cap side (piston) area, m².
    pub cap_area_m2: f64,
    /// Rod side (annulus) area, m².
    pub rod_area_m2: f64,
    /// Supply pressure at the valve (the pump's compensator setting), Pa.
    pub supply_pa: f64,
    /// Return line pressure, Pa.
    pub tank_pa: f64,
    /// The data sheet's nominal pressure drop per edge, Pa: the gain is stated at it.
    pub nominal_drop_pa: f64,
    /// The cylinder's fully retracted length and its stroke, m: each chamber's oil volume
    /// from the cylinder's length.
    pub retracted_m: f64,
    /// See `retracted_m`.
    pub stroke_m: f64,
    /// Oil between the valve and each chamber (hoses, pipes, the cylinder's dead volume), m³.
    pub hose_volume_m3: f64,
}

impl FlowModel {
    /// The cap and rod chambers' oil volumes at cylinder length `length_m`, m³.
    #[must_use]
    pub fn volumes_m3(&self, length_m: f64) -> (f64, f64) {
        let out_m = (length_m - self.retracted_m).clamp(0.0, self.stroke_m);
        (
            self.cap_area_m2 * out_m + self.hose_volume_m3,
            self.rod_area_m2 * (self.stroke_m - out_m) + self.hose_volume_m3,
        )
    }
}

/// The two chamber pressures of one sample, Pa.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChamberPressures {
    /// Cap side, Pa.
    pub cap_pa: f64,
    /// Rod side, Pa.
    pub rod_pa: f64,
}

/// Least-squares line of one pressure over time, from running sums about the first sample
/// (the pressures are ~10⁷ Pa, their changes over a dwell ~10⁵).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Line {
    origin_pa: Option<f64>,
    last: (f64, f64),
    sy: f64,
    sty: f64,
    /// Σ Δp², Σ Δp·Δt and Σ Δt² between successive samples.
    sdd: f64,
    sdt: f64,
    stt: f64,
}

impl Line {
    fn add(&mut self, t_s: f64, p_pa: f64) {
        let first = self.origin_pa.is_none();
        let y = p_pa - *self.origin_pa.get_or_insert(p_pa);
        if !first {
            let (dt, dy) = (t_s - self.last.0, y - self.last.1);
            self.sdd += dy * dy;
            self.sdt += dy * dt;
            self.stt += dt * dt;
        }
        self.last = (t_s, y);
        self.sy += y;
        self.sty += t_s * y;
    }

    /// (value at `at_s`, slope, the slope's variance), given the time sums `n`, Σt and
    /// Σ(t − t̄)². The transmitter's noise variance comes from the successive differences
    /// less the line's own rise between them (σ² ≈ Σ(Δp − ṗ·Δt)²/(2(n − 1))), which a
    /// pressure curving over the dwell does not inflate as the scatter about the line would.
    fn fit(&self, n: f64, st: f64, sxx: f64, at_s: f64) -> (f64, f64, f64) {
        let t_mean = st / n;
        let y_mean = self.sy / n;
        let sxy = self.sty - st * y_mean;
        let slope = sxy / sxx;
        let noise = (self.sdd - 2.0 * slope * self.sdt + slope * slope * self.stt).max(0.0);
        let variance = noise / (2.0 * (n - 1.0)) / sxx;
        let origin = self.origin_pa.unwrap_or(0.0);
        (origin + y_mean + slope * (at_s - t_mean), slope, variance)
    }
}

/// Time sums of the samples of one line: n, Σt, Σt².
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Times {
    n: f64,
    st: f64,
    stt: f64,
}

impl Times {
    fn add(&mut self, t_s: f64) {
        self.n += 1.0;
        self.st += t_s;
        self.stt += t_s * t_s;
    }

    /// Σ(t − t̄)², when there are enough samples for a slope and its noise.
    fn sxx(&self) -> Option<f64> {
        let sxx = self.stt - self.st * self.st / self.n;
        (self.n >= 4.0 && sxx > 0.0).then_some(sxx)
    }
}

/// Running sums of one dwell (the samples of a held step after its settling time): the
/// pressures' lines over time, by least squares, one sample per received frame, and the
/// cylinder position's line (its slope is the speed: the stroke sensor's position resolves
/// 0.01 mm, its speed signal only 0.1 mm/s, as coarse as the first moving steps' speed).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Dwell {
    times: Times,
    cap: Line,
    rod: Line,
    last: Option<ChamberPressures>,
    position_times: Times,
    position: Line,
    /// A sample without pressures was seen: the row is not usable.
    missing: bool,
}

impl Dwell {
    /// Adds a sample at time `t_s` (any origin, the same for the whole dwell). A sample
    /// equal to the previous one is the same frame held over a cycle (the transmitters'
    /// noise makes two frames alike only by chance) and counts once: the slopes' variances
    /// assume independent samples.
    pub fn add(&mut self, t_s: f64, p: Option<ChamberPressures>) {
        let Some(p) = p.filter(|p| p.cap_pa.is_finite() && p.rod_pa.is_finite()) else {
            self.missing = true;
            return;
        };
        if self.last == Some(p) {
            return;
        }
        self.last = Some(p);
        self.times.add(t_s);
        self.cap.add(t_s, p.cap_pa);
        self.rod.add(t_s, p.rod_pa);
    }

    /// Adds a cylinder length sample (m) at time `t_s`.
    pub fn add_position(&mut self, t_s: f64, length_m: f64) {
        if length_m.is_finite() {
            self.position_times.add(t_s);
            self.position.add(t_s, length_m);
        }
    }

    /// The dwell's row at `current_ma` for a direction of sign `sign` (+1 extend): the speed
    /// along it from the position's slope, the pressures taken on their lines at the
    /// window's middle. `None` when a sample lacked pressures or the dwell is too short.
    #[must_use]
    pub fn row(&self, current_ma: f64, sign: f64) -> Option<FlowRow> {
        let t = self.position_times;
        let (Some(sxx), Some(sxx_x)) = (self.times.sxx(), t.sxx()) else {
            return None;
        };
        if self.missing {
            return None;
        }
        let at_s = t.st / t.n;
        let (position_m, speed, _) = self.position.fit(t.n, t.st, sxx_x, at_s);
        let speed_m_per_s = sign * speed;
        let (n, st) = (self.times.n, self.times.st);
        let (cap_pa, cap_pa_per_s, cap_var) = self.cap.fit(n, st, sxx, at_s);
        let (rod_pa, rod_pa_per_s, rod_var) = self.rod.fit(n, st, sxx, at_s);
        let row = FlowRow {
            current_ma,
            speed_m_per_s,
            position_m,
            cap_pa,
            rod_pa,
            cap_pa_per_s,
            rod_pa_per_s,
            slope_variance: (cap_var, rod_var),
        };
        row.is_finite().then_some(row)
    }
}

/// One held step as the flow balance sees it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FlowRow {
    /// The step's current (magnitude), mA.
    pub current_ma: f64,
    /// Cylinder speed along the direction over the dwell (its position's slope), m/s.
    pub speed_m_per_s: f64,
    /// Mean cylinder length, m.
    pub position_m: f64,
    /// Mean cap and rod pressures, Pa.
    pub cap_pa: f64,
    /// See `cap_pa`.
    pub rod_pa: f64,
    /// Their slopes over the dwell, Pa/s.
    pub cap_pa_per_s: f64,
    /// See `cap_pa_per_s`.
    pub rod_pa_per_s: f64,
    /// The variances of the two slopes from the transmitters' scatter, (Pa/s)²: their noise
    /// would bias the capacitances towards zero, and the gain with them (see [`fit`]).
    pub slope_variance: (f64, f64),
}

impl FlowRow {
    fn is_finite(&self) -> bool {
        [
            self.current_ma,
            self.speed_m_per_s,
            self.position_m,
            self.cap_pa,
            self.rod_pa,
            self.cap_pa_per_s,
            self.rod_pa_per_s,
            self.slope_variance.0,
            self.slope_variance.1,
        ]
        .iter()
        .all(|v| v.is_finite())
    }
}

/// The identified flow gain of one section in one direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowFit {
    /// Flow per edge at the nominal pressure drop per mA above the start current, L/min/mA.
    pub gain_l_per_min_per_ma: f64,
    /// Where the fitted opening k = g·(I − I₀) starts, mA (a check on the speed bracket).
    pub start_ma: f64,
    /// RMS residual of the balance over the moving steps' rows relative to their RMS
    /// chamber flow (0..1).
    pub relative_residual: f64,
    /// The effective bulk modulus the balance found with the configured hose volume, Pa: it
    /// takes up what that volume misses (a check for the technician, not a fluid property).
    pub bulk_modulus_pa: f64,
    /// Moving steps and still steps fitted.
    pub steps: (usize, usize),
}

/// Why no flow gain was identified (the speed gain and the start current stand).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FlowFitError {
    /// The identification has no flow model (no pressures configured for this channel).
    #[error("no chamber pressures for this valve: flow gain not identified")]
    NotConfigured,
    /// A held step lacked chamber pressures (the frame late, bad or not sent).
    #[error("chamber pressures missing on {steps} of the held steps: flow gain not identified")]
    PressuresMissing {
        /// Steps without a usable row.
        steps: usize,
    },
    /// Fewer than three moving steps with pressures.
    #[error("too few moving steps with pressures ({moving}) for the flow balance")]
    TooFewSteps {
        /// Moving steps with a row.
        moving: usize,
    },
    /// The least-squares problem had no solution, or the gain came out not positive.
    #[error("the flow balance has no positive gain: the steps do not pin it down")]
    Singular,
    /// The balance does not describe the steps.
    #[error("the flow balance's residual is {percent} % of the flow (limit {limit_percent} %)")]
    PoorFit {
        /// Relative residual, % (rounded).
        percent: u32,
        /// The limit, % (rounded).
        limit_percent: u32,
    },
}

/// Largest relative residual of a flow fit that counts.
pub const MAX_FLOW_RESIDUAL: f64 = 0.1;

/// The unknowns: g, −g·I₀, 1/β, l.
const UNKNOWNS: usize = 4;

/// Fits the flow balance over the moving steps `open` (k = g·(I − I₀)) and the still steps
/// `still` (k = 0) of one direction.
///
/// # Errors
/// Too few moving steps, a singular problem or a residual beyond [`MAX_FLOW_RESIDUAL`].
pub fn fit(
    model: &FlowModel,
    direction: Direction,
    open: &[FlowRow],
    still: &[FlowRow],
) -> Result<FlowFit, FlowFitError> {
    if open.len() < 3 {
        return Err(FlowFitError::TooFewSteps { moving: open.len() });
    }
    let m = model;
    let mut rows: Vec<[f64; UNKNOWNS]> = Vec::with_capacity(2 * (open.len() + still.len()));
    let mut rhs = Vec::with_capacity(rows.capacity());
    // The slopes' noise in the compressibility column: Σ var(ṗ)·V².
    let mut noise = 0.0;
    let fed = |chamber_is_cap: bool| match direction {
        Direction::Extend => chamber_is_cap,
        Direction::Retract => !chamber_is_cap,
    };
    for (r, is_open) in open
        .iter()
        .map(|r| (r, true))
        .chain(still.iter().map(|r| (r, false)))
    {
        let (v_cap, v_rod) = m.volumes_m3(r.position_m);
        for (is_cap, area, p, slope, variance, volume) in [
            (
                true,
                m.cap_area_m2,
                r.cap_pa,
                r.cap_pa_per_s,
                r.slope_variance.0,
                v_cap,
            ),
            (
                false,
                m.rod_area_m2,
                r.rod_pa,
                r.rod_pa_per_s,
                r.slope_variance.1,
                v_rod,
            ),
        ] {
            let (s, drop) = if fed(is_cap) {
                (1.0, m.supply_pa - p)
            } else {
                (-1.0, p - m.tank_pa)
            };
            let root = if is_open { drop.max(0.0).sqrt() } else { 0.0 };
            noise += variance * volume * volume;
            rows.push([
                r.current_ma * root,
                root,
                -s * slope * volume,
                s * (m.supply_pa + m.tank_pa - 2.0 * p),
            ]);
            rhs.push(area * r.speed_m_per_s);
        }
    }
    let mut scales = [0.0; UNKNOWNS];
    for row in &rows {
        for (s, v) in scales.iter_mut().zip(row) {
            *s += v * v;
        }
    }
    let scales = scales.map(|s| if s > 0.0 { s.sqrt() } else { 1.0 });
    let a = DMatrix::from_fn(rows.len(), UNKNOWNS, |i, j| {
        rows.get(i)
            .and_then(|r| r.get(j))
            .zip(scales.get(j))
            .map_or(0.0, |(v, s)| v / s)
    });
    let y = DVector::from_column_slice(&rhs);
    // Bias-compensated least squares: the slopes' noise adds Σ var(ṗ)·V² to the normal
    // matrix's compressibility diagonal (errors in the regressors), which would shrink the
    // compressibility and, through it, the gain; it is taken back out.
    let mut normal = a.transpose() * &a;
    if let (Some(d), Some(s)) = (normal.get_mut((2, 2)), scales.get(2)) {
        *d -= noise / (s * s);
    }
    let x = normal
        .cholesky()
        .map(|c| c.solve(&(a.transpose() * &y)))
        .ok_or(FlowFitError::Singular)?;
    let residual = &a * &x - &y;
    let unknown = |j: usize| x.get(j).zip(scales.get(j)).map_or(f64::NAN, |(v, s)| v / s);
    let (g, b) = (unknown(0), unknown(1));
    if !(g > 0.0 && g.is_finite() && b.is_finite()) {
        return Err(FlowFitError::Singular);
    }
    // The moving steps' rows come first.
    let moving = 2 * open.len();
    let rms = |v: &mut dyn Iterator<Item = f64>| {
        let (s, n) = v.fold((0.0, 0.0), |(s, n), e| (s + e * e, n + 1.0));
        (s / n).sqrt()
    };
    let relative = rms(&mut residual.iter().take(moving).copied())
        / rms(&mut rhs.iter().take(moving).copied());
    // A NaN residual fails too.
    if relative.is_nan() || relative > MAX_FLOW_RESIDUAL {
        return Err(FlowFitError::PoorFit {
            percent: percent(relative),
            limit_percent: percent(MAX_FLOW_RESIDUAL),
        });
    }
    Ok(FlowFit {
        gain_l_per_min_per_ma: g * m.nominal_drop_pa.sqrt() * 60.0e3,
        start_ma: -b / g,
        relative_residual: relative,
        bulk_modulus_pa: 1.0 / unknown(2),
        steps: (open.len(), still.len()),
    })
}

/// A fraction as a whole percentage, for messages (saturating; NaN is 0).
fn percent(fraction: f64) -> u32 {
    let p = (fraction * 100.0).round().clamp(0.0, f64::from(u32::MAX));
    // In range by the clamp.
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let p = p as u32;
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> FlowModel {
        FlowModel {
            cap_area_m2: 0.02,
            rod_area_m2: 0.009,
            supply_pa: 32e6,
            tank_pa: 0.3e6,
            nominal_drop_pa: 3.5e6,
            retracted_m: 1.5,
            stroke_m: 1.2,
            hose_volume_m3: 1e-3,
        }
    }

    /// Rows whose chambers obey the balance exactly (gain `g`, start `i0`, bulk modulus
    /// `beta`, spool leakage `l`), with slope noise variance `variance`.
    fn rows(g: f64, i0: f64, beta: f64, l: f64, variance: f64) -> (Vec<FlowRow>, Vec<FlowRow>) {
        let m = model();
        let (mut open, mut still) = (Vec::new(), Vec::new());
        for (j, i) in [
            300.0, 320.0, 340.0, 360.0, 384.0, 388.0, 392.0, 396.0, 420.0, 460.0,
        ]
        .into_iter()
        .enumerate()
        {
            let jf = f64::from(u8::try_from(j).unwrap_or(0));
            let x = 2.0 + 0.004 * jf;
            let (vc, vr) = m.volumes_m3(x);
            let (pc, pr, dpc) = (12e6 + 1e5 * jf, 4e6 - 5e4 * jf, 3e5 - 2e4 * jf);
            let k = if i > i0 { g * (i - i0) } else { 0.0 };
            // cap (fed): k√(ps−pc) − (Vc/β)ṗc + l(ps+pt−2pc) = Ac·u
            let u = (k * (32e6 - pc).sqrt() - vc / beta * dpc + l * (32.3e6 - 2.0 * pc)) / 0.02;
            // rod (drained): k√(pr−pt) + (Vr/β)ṗr − l(ps+pt−2pr) = Ar·u
            let dpr = (0.009 * u - k * (pr - 0.3e6).sqrt() + l * (32.3e6 - 2.0 * pr)) * beta / vr;
            let row = FlowRow {
                current_ma: i,
                speed_m_per_s: u,
                position_m: x,
                cap_pa: pc,
                rod_pa: pr,
                cap_pa_per_s: dpc,
                rod_pa_per_s: dpr,
                slope_variance: (variance, variance),
            };
            if i > i0 {
                open.push(row)
            } else {
                still.push(row)
            }
        }
        (open, still)
    }

    /// A cylinder whose chambers obey the balance exactly: the fit recovers the gain, the
    /// start and the bulk modulus.
    #[test]
    fn recovers_a_synthetic_balance() {
        let (g, i0, beta) = (4.0e-12, 380.0, 0.8e9);
        let (open, still) = rows(g, i0, beta, 1e-13, 0.0);
        let f = fit(&model(), Direction::Extend, &open, &still).unwrap_or_else(|e| panic!("{e}"));
        let truth = g * 3.5e6_f64.sqrt() * 60e3;
        assert!(
            (f.gain_l_per_min_per_ma / truth - 1.0).abs() < 1e-6,
            "{f:?}"
        );
        assert!((f.start_ma - i0).abs() < 1e-6, "{f:?}");
        assert!((f.bulk_modulus_pa / beta - 1.0).abs() < 1e-6, "{f:?}");
        assert!(f.relative_residual < 1e-9);
        // Two moving steps are not enough.
        assert_eq!(
            fit(
                &model(),
                Direction::Extend,
                open.get(..2).unwrap_or(&[]),
                &still
            ),
            Err(FlowFitError::TooFewSteps { moving: 2 })
        );
    }

    /// Noise on the slopes that the rows report is compensated: the same rows with a
    /// declared variance but exact slopes read the compressibility higher, so the declared
    /// noise does enter the solve.
    #[test]
    fn the_declared_slope_noise_enters_the_solve() {
        let (open, still) = rows(4.0e-12, 380.0, 0.8e9, 1e-13, 0.0);
        let exact =
            fit(&model(), Direction::Extend, &open, &still).unwrap_or_else(|e| panic!("{e}"));
        let (open, still) = rows(4.0e-12, 380.0, 0.8e9, 1e-13, 1e8);
        let c = fit(&model(), Direction::Extend, &open, &still).unwrap_or_else(|e| panic!("{e}"));
        assert!(c.bulk_modulus_pa < exact.bulk_modulus_pa, "{c:?} {exact:?}");
    }

    #[test]
    fn a_dwell_without_pressures_gives_no_row() {
        let mut d = Dwell::default();
        for t in 0..=10 {
            let t = f64::from(t) * 0.01;
            d.add(
                t,
                Some(ChamberPressures {
                    cap_pa: 1e6 + 1e6 * t,
                    rod_pa: 2e6,
                }),
            );
            d.add_position(t, 2.0 - 1e-3 * t);
        }
        // Retracting at 1 mm/s: +1 mm/s along the direction, at the window's middle.
        let row = d.row(400.0, -1.0).unwrap_or_default();
        assert!((row.cap_pa_per_s - 1e6).abs() < 1e-3, "{row:?}");
        assert!((row.cap_pa - 1.05e6).abs() < 1e-3, "{row:?}");
        assert!((row.speed_m_per_s - 1e-3).abs() < 1e-12, "{row:?}");
        assert!((row.position_m - (2.0 - 5e-5)).abs() < 1e-12, "{row:?}");
        assert!(row.rod_pa_per_s.abs() < 1e-3);
        d.add(0.1, None);
        assert_eq!(d.row(400.0, -1.0), None);
    }
}
