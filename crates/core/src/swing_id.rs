//! Commissioning's swing test (`calibrate swing`): with the pile hanging free, one short tilt
//! pulse, then zero current while the pile swings on the oil columns of boom, arm and tilt;
//! the period and damping ratio of that swing, fitted from the pile's inclinometer angle θ.
//!
//! Why: that mode decides whether a hanging pile can be aligned at all. A position loop
//! through a flow valve (an integrator) in front of a mode of natural frequency ω_n and
//! damping ratio ζ is stable only below a loop gain of 2·ζ·ω_n (rad/s per rad); on the plant
//! model ζ is about 0.01 and that limit some 0.3 rad/s, far below the loops the stroke needs
//! (docs/robustness.md, "Why the hanging pile does not align"). How much damping a real
//! machine has (pins, seals, hoses, the valves' flow-pressure gain) is the one figure the
//! model cannot give; this test measures it on the machine.
//!
//! The test, one cycle at a time ([`SwingTest::step`]):
//! - **still**: zero current until θ has stayed within [`SwingConfig::still_rad`] for
//!   [`SwingConfig::still_s`] (the pile at rest), for at most [`SwingConfig::max_wait_s`];
//! - **ramp**: the tilt current ramped from [`SwingConfig::ramp_from_ma`] until the cylinder
//!   moves at [`SwingConfig::pulse_speed_m_per_s`] (whatever the valve's true start
//!   current), at most up to [`SwingConfig::max_ma`]; moving that fast the other way (an
//!   inverted polarity) ends the test at zero current;
//! - **pulse**: that current held for [`SwingConfig::pulse_s`];
//! - **observe**: zero current for [`SwingConfig::observe_s`], θ recorded every cycle;
//! - then [`fit`]: the slow drift (leakage) removed, the swing's frequency the peak of the
//!   spectrum, its decay from the envelope at that frequency (a lock-in: θ demodulated and
//!   averaged over a period, so that the other, smaller modes and the noise average out),
//!   ζ from ln(envelope) against time, least squares, where it stands above the noise.

use std::f64::consts::PI;

use crate::valve_id::Direction;

/// Settings of one swing test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwingConfig {
    /// Where the ramp starts, mA (magnitude; the task's direction gives the sign).
    pub ramp_from_ma: f64,
    /// How fast the ramp rises, mA/s.
    pub ramp_ma_per_s: f64,
    /// The ramp's ceiling, mA: reached without the pulse's speed, the test fails.
    pub max_ma: f64,
    /// Cylinder speed that ends the ramp and starts the pulse, m/s (magnitude).
    pub pulse_speed_m_per_s: f64,
    /// How long the pulse holds the current the ramp ended at, s.
    pub pulse_s: f64,
    /// How still θ must stay before the pulse: its range over [`Self::still_s`], rad.
    pub still_rad: f64,
    /// How long θ must stay still before the pulse, s.
    pub still_s: f64,
    /// Longest wait for the pile to come to rest, s (then the test fails, saying so).
    pub max_wait_s: f64,
    /// Observation at zero current after the pulse, s.
    pub observe_s: f64,
    /// The swing's envelope counts while above this, rad: above the inclinometer's noise.
    pub band_rad: f64,
    /// Most the tilt cylinder may travel in the test, m (the room it needs).
    pub max_travel_m: f64,
}

impl SwingConfig {
    /// The test around the tilt's start current `start_ma`:
    /// - the ramp from 80 % of it at 200 mA/s up to 30 mm/s of cylinder, at most 250 mA above
    ///   it and no higher than the 1.5 × start current `calibrate valves` steps up to;
    /// - held 0.2 s: a swing of some tenths of a degree, within commissioning's speed bound
    ///   with the swing's own speed on top;
    /// - before it, the pile within 0.15° for 1 s, waiting up to a minute (the boom's leakage
    ///   sag and the inclinometer's noise move θ by some 0.05° in a second; a small swing of
    ///   the same mode left over only adds to the one the pulse sets, with the same period and
    ///   decay);
    /// - 10 s observed, the envelope fitted down to 0.02°.
    #[must_use]
    pub fn around(start_ma: f64) -> Self {
        Self {
            ramp_from_ma: 0.8 * start_ma,
            ramp_ma_per_s: 200.0,
            max_ma: (start_ma + 250.0).min(1.5 * start_ma),
            pulse_speed_m_per_s: 0.03,
            pulse_s: 0.2,
            still_rad: 0.15_f64.to_radians(),
            still_s: 1.0,
            max_wait_s: 60.0,
            observe_s: 10.0,
            band_rad: 0.02_f64.to_radians(),
            max_travel_m: 0.05,
        }
    }
}

/// The fitted swing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwingFit {
    /// Period of the swing, s.
    pub period_s: f64,
    /// Damping ratio ζ (dimensionless).
    pub damping_ratio: f64,
    /// Swing periods the envelope fit spans.
    pub cycles: usize,
    /// The envelope (the swing's amplitude) where the fit starts, rad.
    pub first_peak_rad: f64,
    /// The envelope where the fit ends, rad.
    pub last_peak_rad: f64,
    /// Where the envelope fit starts and ends, s after the pulse.
    pub fit_span_s: (f64, f64),
}

impl SwingFit {
    /// Natural frequency ω_n, rad/s.
    #[must_use]
    pub fn natural_rad_per_s(&self) -> f64 {
        2.0 * PI / self.period_s / (1.0 - self.damping_ratio.powi(2)).max(1e-9).sqrt()
    }

    /// The fitted envelope (the swing's amplitude) at `t_s` after the pulse, rad.
    #[must_use]
    pub fn envelope_rad(&self, t_s: f64) -> f64 {
        let sigma = self.damping_ratio * self.natural_rad_per_s();
        self.first_peak_rad * (-sigma * (t_s - self.fit_span_s.0)).exp()
    }

    /// The loop-gain limit 2·ζ·ω_n a position loop through a flow valve must stay below with
    /// the pile hanging, rad/s per rad.
    #[must_use]
    pub fn loop_gain_limit_per_s(&self) -> f64 {
        2.0 * self.damping_ratio * self.natural_rad_per_s()
    }
}

/// Why a swing test gave no fit.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum SwingError {
    /// The pile did not come to rest before the pulse.
    #[error(
        "the pile did not come to rest within {waited_s:.0} s (θ moved over {range_deg:.2}°): steady it, let it hang still, and run again"
    )]
    NotStill {
        /// How long the test waited, s.
        waited_s: f64,
        /// θ's range over the last still window, degrees.
        range_deg: f64,
    },
    /// The ramp reached its ceiling without moving the cylinder.
    #[error(
        "the tilt cylinder did not move at {current_ma:.0} mA: check the valve, its wiring and the start current in the configuration"
    )]
    NoMotion {
        /// The ramp's ceiling, mA.
        current_ma: f64,
    },
    /// The pile's inclinometer angle was missing during the observation.
    #[error("the pile's angle was not heard throughout the observation: check the inclinometers")]
    AngleMissing,
    /// The cylinder moved against the current's direction during the ramp.
    #[error(
        "the tilt cylinder moved the wrong way ({speed_mm_per_s:.0} mm/s against the current): an inverted polarity; check the valve's wiring and `polarity` (calibrate valves finds it)"
    )]
    WrongDirection {
        /// The speed seen, mm/s, in the current's sense.
        speed_mm_per_s: f64,
    },
    /// Too few swing periods above the noise to fit.
    #[error(
        "the swing stood above {band_deg:.2}° for only {cycles} period(s): it died out at once (the toe in the ground, or a damping ratio well above 0.1), or the pulse did not move the tilt"
    )]
    NoSwing {
        /// Periods the envelope stood above the band.
        cycles: usize,
        /// The band, degrees.
        band_deg: f64,
    },
}

#[derive(Debug, Clone, PartialEq)]
enum Phase {
    Still {
        waited_s: f64,
        window_s: f64,
        lo: f64,
        hi: f64,
    },
    Ramp {
        current_ma: f64,
    },
    Pulse {
        current_ma: f64,
        elapsed_s: f64,
    },
    Observe {
        elapsed_s: f64,
    },
    Done(Result<SwingFit, SwingError>),
}

/// One swing test, stepped once per cycle; see the module documentation.
#[derive(Debug, Clone, PartialEq)]
pub struct SwingTest {
    cfg: SwingConfig,
    sign: f64,
    phase: Phase,
    samples: Vec<(f64, f64)>,
}

impl SwingTest {
    /// A test pulsing in `direction` (extend: a positive coil current).
    #[must_use]
    pub fn new(cfg: SwingConfig, direction: Direction) -> Self {
        Self {
            cfg,
            sign: direction.sign(),
            phase: Self::still(0.0),
            samples: Vec::new(),
        }
    }

    const fn still(waited_s: f64) -> Phase {
        Phase::Still {
            waited_s,
            window_s: 0.0,
            lo: f64::INFINITY,
            hi: f64::NEG_INFINITY,
        }
    }

    /// One cycle with the pile's angle θ (rad; `None` when not heard) and the tilt
    /// cylinder's speed (m/s, + extends); returns the coil current to command, mA (signed),
    /// zero but during the ramp and the pulse.
    pub fn step(&mut self, theta_rad: Option<f64>, speed_m_per_s: f64, dt_s: f64) -> f64 {
        let theta = theta_rad.filter(|t| t.is_finite());
        let dt_s = if dt_s.is_finite() { dt_s.max(0.0) } else { 0.0 };
        match &mut self.phase {
            Phase::Still {
                waited_s,
                window_s,
                lo,
                hi,
            } => {
                *waited_s += dt_s;
                let Some(t) = theta else {
                    // Not heard: the still window starts again.
                    self.phase = Self::still(*waited_s);
                    return 0.0;
                };
                *lo = lo.min(t);
                *hi = hi.max(t);
                *window_s += dt_s;
                let range = *hi - *lo;
                if range > self.cfg.still_rad {
                    if *waited_s >= self.cfg.max_wait_s {
                        self.phase = Phase::Done(Err(SwingError::NotStill {
                            waited_s: *waited_s,
                            range_deg: range.to_degrees(),
                        }));
                    } else {
                        // This sample opens the next window.
                        self.phase = Phase::Still {
                            waited_s: *waited_s,
                            window_s: 0.0,
                            lo: t,
                            hi: t,
                        };
                    }
                    0.0
                } else if *window_s >= self.cfg.still_s {
                    self.phase = Phase::Ramp {
                        current_ma: self.cfg.ramp_from_ma,
                    };
                    self.sign * self.cfg.ramp_from_ma
                } else {
                    0.0
                }
            }
            Phase::Ramp { current_ma } => {
                // A NaN speed never reaches the pulse speed: the ramp runs to its ceiling.
                let along = speed_m_per_s * self.sign;
                if along <= -self.cfg.pulse_speed_m_per_s {
                    self.phase = Phase::Done(Err(SwingError::WrongDirection {
                        speed_mm_per_s: along * 1e3,
                    }));
                    return 0.0;
                }
                if along >= self.cfg.pulse_speed_m_per_s {
                    let held = *current_ma;
                    self.phase = Phase::Pulse {
                        current_ma: held,
                        elapsed_s: 0.0,
                    };
                    return self.sign * held;
                }
                *current_ma += self.cfg.ramp_ma_per_s * dt_s;
                if *current_ma > self.cfg.max_ma {
                    self.phase = Phase::Done(Err(SwingError::NoMotion {
                        current_ma: self.cfg.max_ma,
                    }));
                    return 0.0;
                }
                self.sign * *current_ma
            }
            Phase::Pulse {
                current_ma,
                elapsed_s,
            } => {
                *elapsed_s += dt_s;
                if *elapsed_s >= self.cfg.pulse_s {
                    self.phase = Phase::Observe { elapsed_s: 0.0 };
                    0.0
                } else {
                    self.sign * *current_ma
                }
            }
            Phase::Observe { elapsed_s } => {
                *elapsed_s += dt_s;
                let Some(t) = theta else {
                    self.phase = Phase::Done(Err(SwingError::AngleMissing));
                    return 0.0;
                };
                self.samples.push((*elapsed_s, t));
                if *elapsed_s >= self.cfg.observe_s {
                    self.phase = Phase::Done(fit(&self.samples, self.cfg.band_rad));
                }
                0.0
            }
            Phase::Done(_) => 0.0,
        }
    }

    /// The ramp or the pulse is on (the only times the test commands a current).
    #[must_use]
    pub fn pulsing(&self) -> bool {
        matches!(self.phase, Phase::Ramp { .. } | Phase::Pulse { .. })
    }

    /// The current the pulse holds, mA (magnitude), while it does.
    #[must_use]
    pub fn held_ma(&self) -> Option<f64> {
        match self.phase {
            Phase::Pulse { current_ma, .. } => Some(current_ma),
            _ => None,
        }
    }

    /// The result once the test is over.
    #[must_use]
    pub fn result(&self) -> Option<Result<SwingFit, SwingError>> {
        match &self.phase {
            Phase::Done(r) => Some(*r),
            _ => None,
        }
    }

    /// θ after the pulse: (time since the pulse ended, s; θ, rad).
    #[must_use]
    pub fn samples(&self) -> &[(f64, f64)] {
        &self.samples
    }
}

/// Lowest and highest swing frequency looked for, Hz (periods 0.17–2.5 s).
pub const FREQUENCY_RANGE_HZ: (f64, f64) = (0.4, 6.0);

/// Fits the swing in `samples` ((time s, θ rad), evenly spaced, from the end of the pulse):
/// the drift removed by a straight line through the samples (least squares), the swing's
/// frequency the peak of the spectrum within [`FREQUENCY_RANGE_HZ`], its decay from the
/// envelope at that frequency (θ demodulated and averaged over one period, like a lock-in
/// amplifier: other modes and the noise average out), ln(envelope) against time fitted by
/// least squares over where it stands above `band_rad` (the noise).
///
/// # Errors
/// [`SwingError::NoSwing`] with less than three periods of envelope above the band.
pub fn fit(samples: &[(f64, f64)], band_rad: f64) -> Result<SwingFit, SwingError> {
    let no_swing = |cycles| SwingError::NoSwing {
        cycles,
        band_deg: band_rad.to_degrees(),
    };
    let n = samples.len();
    let (Some(first), Some(last)) = (samples.first(), samples.last()) else {
        return Err(no_swing(0));
    };
    let span_s = last.0 - first.0;
    if n < 16
        || span_s.is_nan()
        || span_s <= 0.0
        || samples
            .iter()
            .any(|(t, v)| !(t.is_finite() && v.is_finite()))
    {
        return Err(no_swing(0));
    }
    #[allow(clippy::cast_precision_loss)]
    let dt_s = span_s / (n - 1) as f64;
    let x = detrended(samples);
    // The spectrum's peak, on a 0.005 Hz grid.
    let power = |f_hz: f64| {
        let w = 2.0 * PI * f_hz;
        let (re, im) = x.iter().fold((0.0, 0.0), |(re, im), (t, v)| {
            (re + v * (w * t).cos(), im - v * (w * t).sin())
        });
        re * re + im * im
    };
    let (lo, hi) = FREQUENCY_RANGE_HZ;
    let mut best = (lo, f64::NEG_INFINITY);
    let mut f = lo;
    while f <= hi {
        let p = power(f);
        if p > best.1 {
            best = (f, p);
        }
        f += 0.005;
    }
    // Refined by a parabola through the peak and its neighbours.
    let (f0, p0) = best;
    let (pm, pp) = (power(f0 - 0.005), power(f0 + 0.005));
    let denom = pm - 2.0 * p0 + pp;
    let f_hz = if denom < 0.0 {
        f0 + 0.005 * 0.5 * (pm - pp) / denom
    } else {
        f0
    };
    let wd = 2.0 * PI * f_hz;
    let period_s = 1.0 / f_hz;
    // The envelope: θ·e^(−iωt) averaged over one period (a running sum), times 2.
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let window = ((period_s / dt_s).round() as usize).clamp(2, n);
    let demod: Vec<(f64, f64)> = x
        .iter()
        .map(|(t, v)| (v * (wd * t).cos(), -v * (wd * t).sin()))
        .collect();
    let mut env: Vec<(f64, f64)> = Vec::new();
    let (mut re, mut im) = (0.0, 0.0);
    for (k, d) in demod.iter().enumerate() {
        re += d.0;
        im += d.1;
        if let Some(old) = k.checked_sub(window).and_then(|j| demod.get(j)) {
            re -= old.0;
            im -= old.1;
        }
        if k + 1 >= window
            && let Some(mid) = x.get(k + 1 - window / 2 - 1)
        {
            #[allow(clippy::cast_precision_loss)]
            let a = 2.0 * (re * re + im * im).sqrt() / window as f64;
            env.push((mid.0, a));
        }
    }
    // ln(envelope) against time where it stands above the band: up to the first sample
    // below it (the decay then is lost in the noise).
    let used: Vec<(f64, f64)> = env
        .iter()
        .take_while(|(_, a)| *a > band_rad)
        .map(|(t, a)| (*t, a.ln()))
        .collect();
    let used_s = match (used.first(), used.last()) {
        (Some(a), Some(b)) => b.0 - a.0,
        _ => 0.0,
    };
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let cycles = (used_s / period_s).floor().max(0.0) as usize;
    if cycles < 3 {
        return Err(no_swing(cycles));
    }
    let sigma = -line(&used).0;
    let wn = (wd * wd + sigma * sigma).sqrt();
    let zeta = (sigma / wn).max(0.0);
    if !(period_s.is_finite() && zeta.is_finite()) {
        return Err(no_swing(cycles));
    }
    Ok(SwingFit {
        period_s,
        damping_ratio: zeta,
        cycles,
        first_peak_rad: used.first().map_or(f64::NAN, |(_, l)| l.exp()),
        last_peak_rad: used.last().map_or(f64::NAN, |(_, l)| l.exp()),
        fit_span_s: (
            used.first().map_or(f64::NAN, |p| p.0),
            used.last().map_or(f64::NAN, |p| p.0),
        ),
    })
}

/// `samples` ((time, value)) less their least-squares line: the swing without the drift
/// (the fit's first step, and what the report plots).
#[must_use]
pub fn detrended(samples: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let (drift, (t_mean, v_mean)) = line(samples);
    let drift = if drift.is_finite() { drift } else { 0.0 };
    samples
        .iter()
        .map(|(t, v)| (*t, v - v_mean - drift * (t - t_mean)))
        .collect()
}

/// The least-squares line through `points`: its slope and the centroid it passes through
/// (a NaN slope for fewer than two distinct x).
fn line(points: &[(f64, f64)]) -> (f64, (f64, f64)) {
    #[allow(clippy::cast_precision_loss)]
    let n = points.len().max(1) as f64;
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    let (mx, my) = (sx / n, sy / n);
    let (sxy, sxx) = points.iter().fold((0.0, 0.0), |(sxy, sxx), (x, y)| {
        (sxy + (x - mx) * (y - my), sxx + (x - mx) * (x - mx))
    });
    (sxy / sxx, (mx, my))
}

#[cfg(test)]
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    const DT_S: f64 = 0.01;

    /// A damped swing of `period_s` and `zeta` from 1°, a drift of `drift_deg_per_s` and a
    /// deterministic pseudo-noise of ±`noise_deg`, sampled for `span_s`.
    fn swing(
        period_s: f64,
        zeta: f64,
        drift_deg_per_s: f64,
        noise_deg: f64,
        span_s: f64,
    ) -> Vec<(f64, f64)> {
        let wd = 2.0 * PI / period_s;
        let wn = wd / (1.0 - zeta * zeta).sqrt();
        let mut x: u64 = 12345;
        (0..)
            .map(|k| f64::from(k) * DT_S)
            .take_while(|t| *t <= span_s)
            .map(|t| {
                x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
                #[allow(clippy::cast_precision_loss)]
                let r = (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
                let deg =
                    (-zeta * wn * t).exp() * (wd * t).cos() + drift_deg_per_s * t + noise_deg * r;
                (t, deg.to_radians())
            })
            .collect()
    }

    #[test]
    fn fits_the_period_and_damping_of_a_noisy_drifting_swing() {
        for (period_s, zeta) in [(0.42, 0.008), (0.35, 0.02), (1.16, 0.01), (0.5, 0.06)] {
            let s = swing(period_s, zeta, 0.03, 0.01, 10.0);
            let f = fit(&s, 0.02_f64.to_radians()).unwrap();
            assert!(
                (f.period_s - period_s).abs() < 0.01 * period_s,
                "{period_s} {zeta}: {f:?}"
            );
            assert!(
                (f.damping_ratio - zeta).abs() < 0.15 * zeta + 0.001,
                "{period_s} {zeta}: {f:?}"
            );
            assert!(f.cycles >= 3);
            let limit = 2.0 * zeta * 2.0 * PI / period_s;
            assert!(
                (f.loop_gain_limit_per_s() - limit).abs() < 0.2 * limit,
                "{f:?}"
            );
        }
    }

    #[test]
    fn a_second_smaller_mode_does_not_move_the_fit() {
        let main = swing(0.45, 0.01, 0.05, 0.01, 10.0);
        let other = swing(0.26, 0.02, 0.0, 0.0, 10.0);
        let s: Vec<(f64, f64)> = main
            .iter()
            .zip(&other)
            .map(|((t, a), (_, b))| (*t, a + 0.4 * b))
            .collect();
        let f = fit(&s, 0.02_f64.to_radians()).unwrap();
        assert!((f.period_s - 0.45).abs() < 0.01 * 0.45, "{f:?}");
        assert!((f.damping_ratio - 0.01).abs() < 0.0025, "{f:?}");
    }

    #[test]
    fn a_swing_that_dies_at_once_or_noise_alone_is_no_fit() {
        // ζ 0.5: gone within a cycle.
        let s = swing(0.42, 0.5, 0.0, 0.005, 10.0);
        assert!(matches!(
            fit(&s, 0.02_f64.to_radians()),
            Err(SwingError::NoSwing { .. })
        ));
        let s = swing(0.42, 0.0, 0.0, 0.0, 10.0)
            .into_iter()
            .map(|(t, _)| (t, 0.0))
            .collect::<Vec<_>>();
        assert!(matches!(
            fit(&s, 0.02_f64.to_radians()),
            Err(SwingError::NoSwing { cycles: 0, .. })
        ));
        assert!(matches!(
            fit(&[], 0.01),
            Err(SwingError::NoSwing { cycles: 0, .. })
        ));
    }

    /// Steps `test` for up to `seconds` with θ from `theta` and a cylinder that moves at
    /// 1 mm/s per mA beyond 400 mA; returns the currents.
    fn run(test: &mut SwingTest, theta: impl Fn(f64) -> Option<f64>, seconds: f64) -> Vec<f64> {
        let mut out = Vec::new();
        let mut t = 0.0;
        let mut current_ma: f64 = 0.0;
        while t < seconds && test.result().is_none() {
            let speed = current_ma.signum() * (current_ma.abs() - 400.0).max(0.0) * 1e-3;
            current_ma = test.step(theta(t), speed, DT_S);
            out.push(current_ma);
            t += DT_S;
        }
        out
    }

    #[test]
    fn ramps_until_the_cylinder_moves_pulses_once_then_observes_at_zero_current() {
        let cfg = SwingConfig::around(400.0);
        let mut test = SwingTest::new(cfg, Direction::Retract);
        let mut currents = Vec::new();
        let mut t = 0.0;
        let mut current_ma: f64 = 0.0;
        let mut pulse_end_s = f64::INFINITY;
        while t < 40.0 && test.result().is_none() {
            // Still until the pulse has ended; then a swing of 0.42 s, ζ 0.01.
            let s = t - pulse_end_s;
            let theta = if s < 0.0 {
                0.0
            } else {
                (0.3 * (-0.01 * 15.0 * s).exp() * (2.0 * PI / 0.42 * s).sin()).to_radians()
            };
            let speed = current_ma.signum() * (current_ma.abs() - 400.0).max(0.0) * 1e-3;
            let was_on = current_ma != 0.0;
            current_ma = test.step(Some(theta), speed, DT_S);
            if was_on && current_ma == 0.0 {
                pulse_end_s = t;
            }
            currents.push(current_ma);
            t += DT_S;
        }
        let on: Vec<(usize, f64)> = currents
            .iter()
            .copied()
            .enumerate()
            .filter(|(_, i)| *i != 0.0)
            .collect();
        // One run of cycles, retracting: the ramp from 320 mA at 2 mA per cycle up to the
        // first current that moves the cylinder at 30 mm/s (430 mA), held for 0.2 s.
        assert!(
            on.windows(2)
                .all(|w| w.get(1).zip(w.first()).is_some_and(|(b, a)| b.0 - a.0 == 1))
        );
        assert!(on.iter().all(|(_, i)| *i < 0.0));
        assert_eq!(on.first().map(|o| o.1), Some(-320.0));
        let held: Vec<f64> = on
            .iter()
            .map(|o| o.1)
            .filter(|i| (*i + 430.0).abs() < 1.0)
            .collect();
        #[allow(clippy::cast_precision_loss)]
        let held_s = held.len() as f64 * DT_S;
        assert!(
            (held_s - cfg.pulse_s).abs() <= 2.0 * DT_S + 1e-9,
            "{held_s} {on:?}"
        );
        assert!(on.iter().all(|(_, i)| *i >= -431.0), "{on:?}");
        let f = test.result().unwrap().unwrap();
        assert!((f.period_s - 0.42).abs() < 0.01, "{f:?}");
        assert!((f.damping_ratio - 0.01).abs() < 0.003, "{f:?}");
        assert_eq!(test.step(Some(0.0), 0.0, DT_S), 0.0);
    }

    #[test]
    fn a_cylinder_that_does_not_move_stops_the_ramp_at_its_ceiling() {
        let cfg = SwingConfig::around(400.0);
        let mut test = SwingTest::new(cfg, Direction::Extend);
        let mut peak: f64 = 0.0;
        let mut k = 0;
        while test.result().is_none() && k < 10_000 {
            peak = peak.max(test.step(Some(0.0), 0.0, DT_S));
            k += 1;
        }
        assert!(peak <= cfg.max_ma && peak > cfg.max_ma - 3.0, "{peak}");
        // Moving the wrong way ends the ramp at once, at zero current.
        let mut wrong = SwingTest::new(cfg, Direction::Extend);
        let mut current: f64 = 0.0;
        let mut k = 0;
        while wrong.result().is_none() && k < 10_000 {
            let speed = -(current.abs() - 400.0).max(0.0) * 1e-3;
            current = wrong.step(Some(0.0), speed, DT_S);
            k += 1;
        }
        assert_eq!(current, 0.0);
        assert!(matches!(
            wrong.result(),
            Some(Err(SwingError::WrongDirection { .. }))
        ));
        assert_eq!(
            test.result(),
            Some(Err(SwingError::NoMotion {
                current_ma: cfg.max_ma
            }))
        );
        assert_eq!(test.step(Some(0.0), 0.0, DT_S), 0.0);
    }

    #[test]
    fn a_pile_that_never_comes_to_rest_fails_without_a_pulse() {
        let cfg = SwingConfig::around(400.0);
        let mut test = SwingTest::new(cfg, Direction::Extend);
        let currents = run(
            &mut test,
            |t| Some((0.5 * (2.0 * PI / 0.42 * t).sin()).to_radians()),
            2.0 * cfg.max_wait_s,
        );
        assert!(currents.iter().all(|i| *i == 0.0));
        assert!(matches!(
            test.result(),
            Some(Err(SwingError::NotStill { .. }))
        ));
    }

    #[test]
    fn an_angle_lost_while_observing_ends_the_test_at_zero_current() {
        let cfg = SwingConfig::around(400.0);
        let mut test = SwingTest::new(cfg, Direction::Extend);
        // Lost 5 s in: the ramp (at most 1.6 s) and the pulse are over by then.
        let lost_s = cfg.still_s + 5.0;
        let currents = run(&mut test, |t| (t < lost_s).then_some(0.0), 60.0);
        assert_eq!(currents.last(), Some(&0.0));
        assert_eq!(test.result(), Some(Err(SwingError::AngleMissing)));
        // Not heard while waiting for rest only restarts the wait: no pulse, no error.
        let mut test = SwingTest::new(cfg, Direction::Extend);
        let currents = run(&mut test, |_| None, 5.0);
        assert!(currents.iter().all(|i| *i == 0.0));
        assert!(test.result().is_none());
    }
}
