//! Commissioning's sensor zeroing (issue 11's `sensors` step): each sensor's offset from one
//! still reference posture whose true angles and lengths the technician has measured (a
//! total station, a spirit level on the pile, a tape between the cylinder pins).
//!
//! Why: an inclinometer is mounted a fraction of a degree off its link's pin line, and a stroke
//! sensor's zero is wherever its magnet sat when it was fitted; the daemon adds a configured
//! offset to each (`calibration.<sensor>.offset`). 0.1° on the piler inclinometer is the
//! whole orientation budget of a stroke, so the offsets are measured, not guessed.
//!
//! The procedure ([`Zeroing`]) is pure and moves nothing: with the posture set and measured,
//! the technician presses and holds enable; each sensor's reading (its configured sign
//! applied, no offset) is averaged over the window; the offset is the reference minus that
//! mean. A reading that drifts more than the stillness limit over the window (the line
//! fitted through it rises or falls by more: the machine moved) is refused and says by how
//! much; so is a sensor that did not report throughout. The noise alone does not refuse a
//! sensor: averaged, it is what the standard error reports. Enable released before the window is full starts it again on the
//! next press; a fault aborts it.

/// The sensors zeroed, in this order: boom, arm and piler inclinometers (degrees), boom, arm
/// and tilt stroke sensors (mm).
pub const SENSOR_NAMES: [&str; 6] = [
    "boom_incl",
    "arm_incl",
    "piler_incl",
    "boom_stroke",
    "arm_stroke",
    "tilt_stroke",
];

/// Whether sensor `i` is an inclinometer (degrees), else a stroke sensor (mm).
#[must_use]
pub const fn is_inclinometer(i: usize) -> bool {
    i < 3
}

/// Settings of one zeroing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZeroConfig {
    /// Averaging window, s.
    pub window_s: f64,
    /// Largest drift of an inclinometer over the window (the fitted line's rise), degrees.
    pub max_drift_deg: f64,
    /// Largest drift of a stroke sensor over the window, mm.
    pub max_drift_mm: f64,
}

impl Default for ZeroConfig {
    /// 1 s; 0.05° and 1 mm of drift over it (a machine that settles on its oil columns
    /// drifts a few hundredths of a degree per second; half the drift is what the window's
    /// mean and an instant's reference can differ by).
    fn default() -> Self {
        Self {
            window_s: 1.0,
            max_drift_deg: 0.05,
            max_drift_mm: 1.0,
        }
    }
}

/// One sensor's offset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZeroFit {
    /// Reference minus the mean reading: the configured `offset` (degrees or mm).
    pub offset: f64,
    /// Standard error of the mean reading (degrees or mm): what the averaging leaves, not
    /// the reference's own accuracy.
    pub std_error: f64,
    /// Max − min of the readings over the window.
    pub spread: f64,
    /// The rise of the line fitted through the readings over the window (signed).
    pub drift: f64,
    /// Readings averaged.
    pub samples: u32,
}

/// Why a sensor got no offset.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ZeroError {
    /// The readings drifted too much: the machine moved.
    #[error(
        "the readings drifted {drift:.3} over the window, more than {limit:.3}: hold the machine still (vibrator off) and run again"
    )]
    NotStill {
        /// The drift seen.
        drift: f64,
        /// The limit.
        limit: f64,
    },
    /// The sensor did not report (fresh and finite) throughout the window.
    #[error("the sensor did not report throughout the window")]
    Missing,
    /// No reference was given for it (not zeroed).
    #[error("no reference given")]
    NoReference,
    /// The sequence was aborted.
    #[error("not measured: aborted")]
    Aborted,
}

/// One cycle's inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZeroInput {
    /// Enable: `Some(true)` held, `Some(false)` released, `None` not known.
    pub enable: Option<bool>,
    /// A supervisor fault (its name).
    pub fault: Option<&'static str>,
    /// Each sensor's reading (its configured sign applied, no offset): degrees or mm;
    /// `None` when missing, stale or not finite.
    pub readings: [Option<f64>; 6],
    /// Time since the previous cycle, s.
    pub dt_s: f64,
}

/// What happened in a cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ZeroEvent {
    /// Waiting for a press (after a release, if `release_first`).
    Waiting {
        /// Enable must be released first.
        release_first: bool,
    },
    /// The window started.
    Started,
    /// Enable released before the window was full: it starts again on the next press.
    Released,
    /// Every sensor has its result.
    Finished,
    /// A fault stopped it.
    Aborted(&'static str),
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    WaitRelease,
    WaitPress,
    Averaging,
    Over,
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Stats {
    n: u32,
    sum: f64,
    sum_sq: f64,
    /// Σ k·v over the sample index k (0, 1, …): the fitted line's slope.
    sum_kv: f64,
    min: f64,
    max: f64,
    missed: bool,
}

impl Stats {
    fn push(&mut self, value: Option<f64>) {
        let Some(v) = value.filter(|v| v.is_finite()) else {
            self.missed = true;
            return;
        };
        if self.n == 0 {
            self.min = v;
            self.max = v;
        }
        self.sum_kv += f64::from(self.n) * v;
        self.n += 1;
        self.sum += v;
        self.sum_sq += v * v;
        self.min = self.min.min(v);
        self.max = self.max.max(v);
    }
}

/// One zeroing of the six sensors against their references.
#[derive(Debug, Clone, PartialEq)]
pub struct Zeroing {
    cfg: ZeroConfig,
    references: [Option<f64>; 6],
    phase: Phase,
    announced: bool,
    elapsed_s: f64,
    stats: [Stats; 6],
    results: [Result<ZeroFit, ZeroError>; 6],
    aborted: Option<&'static str>,
}

impl Zeroing {
    /// A zeroing against `references` (the true value of each sensor's quantity in the
    /// posture: degrees, or mm of stroke; `None`: that sensor is not zeroed).
    #[must_use]
    pub fn new(cfg: ZeroConfig, references: [Option<f64>; 6]) -> Self {
        Self {
            cfg,
            references,
            phase: Phase::WaitRelease,
            announced: false,
            elapsed_s: 0.0,
            stats: [Stats::default(); 6],
            results: [Err(ZeroError::Aborted); 6],
            aborted: None,
        }
    }

    /// The references.
    #[must_use]
    pub const fn references(&self) -> &[Option<f64>; 6] {
        &self.references
    }

    /// Each sensor's result (`Aborted` until the window is over).
    pub const fn results(&self) -> &[Result<ZeroFit, ZeroError>; 6] {
        &self.results
    }

    /// The fault that aborted it, if one did.
    #[must_use]
    pub const fn aborted(&self) -> Option<&'static str> {
        self.aborted
    }

    /// Finished or aborted.
    #[must_use]
    pub fn is_over(&self) -> bool {
        self.phase == Phase::Over
    }

    /// The window's length, s.
    #[must_use]
    pub const fn window_s(&self) -> f64 {
        self.cfg.window_s
    }

    /// One cycle; returns what happened. Nothing is ever commanded.
    pub fn step(&mut self, input: &ZeroInput) -> Option<ZeroEvent> {
        if self.phase == Phase::Over {
            return None;
        }
        if let Some(name) = input.fault
            && self.phase == Phase::Averaging
        {
            self.aborted = Some(name);
            self.phase = Phase::Over;
            return Some(ZeroEvent::Aborted(name));
        }
        match self.phase {
            Phase::WaitRelease => match input.enable {
                Some(false) => {
                    self.phase = Phase::WaitPress;
                    self.announced = true;
                    Some(ZeroEvent::Waiting {
                        release_first: false,
                    })
                }
                Some(true) if !self.announced => {
                    self.announced = true;
                    Some(ZeroEvent::Waiting {
                        release_first: true,
                    })
                }
                _ => None,
            },
            Phase::WaitPress => {
                if input.enable != Some(true) || input.fault.is_some() {
                    return None;
                }
                self.phase = Phase::Averaging;
                self.elapsed_s = 0.0;
                self.stats = [Stats::default(); 6];
                Some(ZeroEvent::Started)
            }
            Phase::Averaging => {
                if input.enable != Some(true) {
                    self.phase = if input.enable == Some(false) {
                        Phase::WaitPress
                    } else {
                        self.announced = false;
                        Phase::WaitRelease
                    };
                    return Some(ZeroEvent::Released);
                }
                for (s, r) in self.stats.iter_mut().zip(input.readings) {
                    s.push(r);
                }
                self.elapsed_s += input.dt_s;
                if self.elapsed_s + 1e-9 < self.cfg.window_s {
                    return None;
                }
                for (i, result) in self.results.iter_mut().enumerate() {
                    let (Some(stats), Some(reference)) = (
                        self.stats.get(i).copied(),
                        self.references.get(i).copied().flatten(),
                    ) else {
                        *result = Err(ZeroError::NoReference);
                        continue;
                    };
                    let limit = if is_inclinometer(i) {
                        self.cfg.max_drift_deg
                    } else {
                        self.cfg.max_drift_mm
                    };
                    *result = fit(stats, reference, limit);
                }
                self.phase = Phase::Over;
                Some(ZeroEvent::Finished)
            }
            Phase::Over => None,
        }
    }
}

fn fit(stats: Stats, reference: f64, limit: f64) -> Result<ZeroFit, ZeroError> {
    if stats.missed || stats.n < 2 {
        return Err(ZeroError::Missing);
    }
    let n = f64::from(stats.n);
    let mean = stats.sum / n;
    // Least squares over k = 0 … n−1: slope = Σ(k − k̄)(v − v̄) / Σ(k − k̄)².
    let k_mean = (n - 1.0) / 2.0;
    let skk = n * (n * n - 1.0) / 12.0;
    let slope = (stats.sum_kv - k_mean * stats.sum) / skk;
    let drift = slope * (n - 1.0);
    // A NaN drift (it cannot be with finite readings) refuses too.
    let still = drift.abs() <= limit;
    if !still {
        return Err(ZeroError::NotStill { drift, limit });
    }
    let spread = stats.max - stats.min;
    let var = ((stats.sum_sq - n * mean * mean) / (n - 1.0)).max(0.0);
    let offset = reference - mean;
    if !offset.is_finite() {
        return Err(ZeroError::Missing);
    }
    Ok(ZeroFit {
        offset,
        std_error: (var / n).sqrt(),
        spread,
        drift,
        samples: stats.n,
    })
}

#[cfg(test)]
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    fn input(enable: bool, readings: [Option<f64>; 6]) -> ZeroInput {
        ZeroInput {
            enable: Some(enable),
            fault: None,
            readings,
            dt_s: 0.01,
        }
    }

    const REFS: [Option<f64>; 6] = [
        Some(30.0),
        Some(-40.0),
        Some(-90.0),
        Some(500.0),
        Some(600.0),
        None,
    ];

    /// Readings off by known offsets, with a ±0.02 alternating noise.
    fn reading(k: usize) -> [Option<f64>; 6] {
        let n = if k.is_multiple_of(2) { 0.02 } else { -0.02 };
        [
            Some(30.3 + n),
            Some(-40.1 + n),
            Some(-89.75 + n),
            Some(512.0 + n),
            Some(598.0 + n),
            Some(10.0),
        ]
    }

    #[test]
    fn offsets_are_the_reference_minus_the_still_mean_after_a_fresh_press() {
        let mut z = Zeroing::new(ZeroConfig::default(), REFS);
        // Held from the start: nothing until a release and a press.
        assert_eq!(
            z.step(&input(true, reading(0))),
            Some(ZeroEvent::Waiting {
                release_first: true
            })
        );
        assert_eq!(z.step(&input(true, reading(0))), None);
        z.step(&input(false, reading(0)));
        assert_eq!(z.step(&input(true, reading(0))), Some(ZeroEvent::Started));
        let mut k = 0;
        while !z.is_over() {
            z.step(&input(true, reading(k)));
            k += 1;
        }
        assert_eq!(k, 100, "1 s of 10 ms cycles");
        let expected = [-0.3, 0.1, -0.25, -12.0, 2.0];
        for (i, e) in expected.into_iter().enumerate() {
            let Ok(f) = z.results()[i] else {
                panic!("{i}: {:?}", z.results()[i])
            };
            assert!((f.offset - e).abs() < 1e-9, "{i}: {f:?}");
            assert!(
                f.std_error < 0.003 && (f.spread - 0.04).abs() < 1e-9,
                "{f:?}"
            );
            // ±0.02 alternating over 100 readings: the fitted line falls 0.0012 (the last
            // reading is a low one), nothing like a moving machine.
            assert!(f.drift.abs() < 2e-3, "{f:?}");
        }
        assert_eq!(z.results()[5], Err(ZeroError::NoReference));
    }

    #[test]
    fn a_moving_or_silent_sensor_is_refused_and_a_release_restarts_the_window() {
        let mut z = Zeroing::new(ZeroConfig::default(), REFS);
        z.step(&input(false, reading(0)));
        z.step(&input(true, reading(0)));
        for k in 0..50 {
            z.step(&input(true, reading(k)));
        }
        assert_eq!(z.step(&input(false, reading(0))), Some(ZeroEvent::Released));
        assert_eq!(z.step(&input(true, reading(0))), Some(ZeroEvent::Started));
        let mut k = 0;
        while !z.is_over() {
            let mut r = reading(k);
            // The boom moves 0.1° over the window; the arm's sensor misses one frame.
            r[0] = r[0].map(|v| v + 0.001 * f64::from(u32::try_from(k).unwrap_or(0)));
            if k == 50 {
                r[1] = None;
            }
            z.step(&input(true, r));
            k += 1;
        }
        assert_eq!(k, 100, "a full window after the new press");
        let Err(ZeroError::NotStill { drift, .. }) = z.results()[0] else {
            panic!("{:?}", z.results()[0])
        };
        assert!((drift - 0.099).abs() < 0.002, "{drift}");
        assert_eq!(z.results()[1], Err(ZeroError::Missing));
        assert!(z.results()[2].is_ok());
    }

    #[test]
    fn a_fault_during_the_window_aborts_and_one_before_it_only_waits() {
        let mut z = Zeroing::new(ZeroConfig::default(), REFS);
        z.step(&input(false, reading(0)));
        let mut faulted = input(true, reading(0));
        faulted.fault = Some("boom_incl_timeout");
        assert_eq!(
            z.step(&faulted),
            None,
            "a press with a fault does not start it"
        );
        assert_eq!(z.step(&input(true, reading(0))), Some(ZeroEvent::Started));
        z.step(&input(true, reading(1)));
        assert_eq!(
            z.step(&faulted),
            Some(ZeroEvent::Aborted("boom_incl_timeout"))
        );
        assert!(z.is_over());
        assert_eq!(z.aborted(), Some("boom_incl_timeout"));
        assert!(z.results().iter().all(|r| *r == Err(ZeroError::Aborted)));
    }
}
