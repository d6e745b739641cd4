//! Sensors as data sheets describe them: inclinometers on boom, arm and piler (absolute pitch
//! of the link axis, first-order filter, white noise, quantisation, figure of merit) and
//! magnetostrictive stroke sensors on the three cylinders (position from retracted and
//! speed, quantised), each at its own rate, with a rolling counter and the injected faults.
//!
//! Every sensor draws from its own seeded ChaCha stream, and it draws the same numbers
//! whether or not a fault is active, so a fault on one sensor never changes another's noise.

use std::collections::VecDeque;
use std::fmt;
use std::str::FromStr;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use sheetpiler_core::per_joint::PerJoint;

use super::faults::{CounterMode, FaultSet};
use super::params::SensorParams;

/// The six sensors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SensorId {
    /// Inclinometer on the boom: φ1.
    BoomIncl,
    /// Inclinometer on the arm: φ1+φ2.
    ArmIncl,
    /// Inclinometer on the piler: θ.
    PilerIncl,
    /// Boom cylinder stroke.
    BoomStroke,
    /// Arm cylinder stroke.
    ArmStroke,
    /// Tilt cylinder stroke.
    TiltStroke,
}

impl SensorId {
    /// All sensors in the order of per-sensor arrays.
    pub const ALL: [SensorId; 6] = [
        SensorId::BoomIncl,
        SensorId::ArmIncl,
        SensorId::PilerIncl,
        SensorId::BoomStroke,
        SensorId::ArmStroke,
        SensorId::TiltStroke,
    ];

    /// Position in per-sensor arrays.
    pub fn index(self) -> usize {
        match self {
            SensorId::BoomIncl => 0,
            SensorId::ArmIncl => 1,
            SensorId::PilerIncl => 2,
            SensorId::BoomStroke => 3,
            SensorId::ArmStroke => 4,
            SensorId::TiltStroke => 5,
        }
    }

    /// Name used in fault commands.
    pub fn name(self) -> &'static str {
        match self {
            SensorId::BoomIncl => "boom-incl",
            SensorId::ArmIncl => "arm-incl",
            SensorId::PilerIncl => "piler-incl",
            SensorId::BoomStroke => "boom-stroke",
            SensorId::ArmStroke => "arm-stroke",
            SensorId::TiltStroke => "tilt-stroke",
        }
    }

    /// Whether this is an inclinometer (else a stroke sensor).
    pub fn is_inclinometer(self) -> bool {
        matches!(
            self,
            SensorId::BoomIncl | SensorId::ArmIncl | SensorId::PilerIncl
        )
    }
}

impl fmt::Display for SensorId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Error of parsing a sensor name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown sensor `{0}`")]
pub struct UnknownSensor(pub String);

impl FromStr for SensorId {
    type Err = UnknownSensor;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        SensorId::ALL
            .into_iter()
            .find(|id| id.name() == s)
            .ok_or_else(|| UnknownSensor(s.to_string()))
    }
}

/// What a sensor reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SensorReading {
    /// Inclinometer (SSI2-like).
    Inclinometer {
        /// Absolute pitch of the link axis, CCW from horizontal.
        pitch_deg: f64,
        /// Figure of merit: 0 fully functional, 1 degraded, 2 error, 3 not available.
        figure_of_merit: u8,
        /// Latency of the measurement (filter delay).
        latency_ms: f64,
    },
    /// Stroke sensor.
    Stroke {
        /// Piston position from fully retracted.
        position_m: f64,
        /// Piston speed (extending positive).
        speed_m_per_s: f64,
    },
}

/// One sensor output, ready for the frame layer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorSample {
    /// Which sensor.
    pub sensor: SensorId,
    /// Simulated time of the sample.
    pub time_s: f64,
    /// 4-bit rolling counter (0–15).
    pub counter: u8,
    /// `false` when the frame must carry a corrupted checksum.
    pub checksum_ok: bool,
    /// The measurement.
    pub reading: SensorReading,
}

/// True values the sensors measure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorTruth {
    /// Absolute pitch of boom, arm, piler axis.
    pub pitch_deg: PerJoint<f64>,
    /// Piston positions of boom, arm, tilt cylinder.
    pub stroke_m: PerJoint<f64>,
    /// Piston speeds.
    pub speed_m_per_s: PerJoint<f64>,
}

impl SensorTruth {
    /// The true (value, speed) a sensor sees; speed is 0 for inclinometers.
    fn get(&self, id: SensorId) -> (f64, f64) {
        let i = id.index();
        if id.is_inclinometer() {
            (
                self.pitch_deg.into_array().get(i).copied().unwrap_or(0.0),
                0.0,
            )
        } else {
            let j = i.saturating_sub(3);
            (
                self.stroke_m.into_array().get(j).copied().unwrap_or(0.0),
                self.speed_m_per_s
                    .into_array()
                    .get(j)
                    .copied()
                    .unwrap_or(0.0),
            )
        }
    }
}

/// State of one sensor.
#[derive(Debug, Clone, PartialEq)]
struct Channel {
    id: SensorId,
    rng: ChaCha8Rng,
    value: f64,
    speed: f64,
    next_due_s: f64,
    counter: u8,
    last: Option<SensorReading>,
    frozen: Option<SensorReading>,
    /// The true (value, speed) of the last periods, newest first (transport delay).
    history: VecDeque<(f64, f64)>,
}

/// The machine's sensors.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorBank {
    params: SensorParams,
    channels: Vec<Channel>,
}

/// Records `now` in `history` (newest first) and returns the value `delay_s` ago, linearly
/// interpolated between the recorded periods of `dt_s` (the oldest one before the record
/// begins).
fn delayed(
    history: &mut VecDeque<(f64, f64)>,
    now: (f64, f64),
    delay_s: f64,
    dt_s: f64,
) -> (f64, f64) {
    history.push_front(now);
    let steps = if dt_s > 0.0 && delay_s > 0.0 {
        (delay_s / dt_s).clamp(0.0, 1000.0)
    } else {
        0.0
    };
    let whole = steps.floor();
    let frac = steps - whole;
    // steps ≤ 1000, so the cast is exact.
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let i = whole as usize;
    history.truncate(i + 2);
    let at = |k: usize| history.get(k).or(history.back()).copied().unwrap_or(now);
    let (a, b) = (at(i), at(i + 1));
    (a.0 + (b.0 - a.0) * frac, a.1 + (b.1 - a.1) * frac)
}

fn quantise(v: f64, step: f64) -> f64 {
    let q = (v / step).round() * step;
    if q.is_finite() { q } else { 0.0 }
}

impl SensorBank {
    /// Sensors with filters settled at `truth`, noise streams derived from `seed`.
    pub fn new(params: &SensorParams, seed: u64, truth: &SensorTruth) -> Self {
        let channels = SensorId::ALL
            .into_iter()
            .map(|id| {
                let (value, speed) = truth.get(id);
                let period = if id.is_inclinometer() {
                    params.inclinometer.period_s
                } else {
                    params.stroke.period_s
                };
                #[allow(clippy::cast_possible_truncation)]
                let stream = id.index() as u64;
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                rng.set_stream(stream + 1);
                Channel {
                    id,
                    rng,
                    value,
                    speed,
                    next_due_s: period,
                    counter: 0,
                    last: None,
                    frozen: None,
                    history: VecDeque::from([(value, speed)]),
                }
            })
            .collect();
        Self {
            params: params.clone(),
            channels,
        }
    }

    /// Advances the sensors' internal filters by `dt_s` towards `truth`.
    /// A transport delay (`delay_s`) is applied first, interpolated between periods.
    pub fn advance(&mut self, dt_s: f64, truth: &SensorTruth) {
        let ai = 1.0 - (-dt_s / self.params.inclinometer.filter_time_constant_s).exp();
        let asp = 1.0 - (-dt_s / self.params.stroke.speed_filter_time_constant_s).exp();
        for ch in &mut self.channels {
            let delay_s = if ch.id.is_inclinometer() {
                self.params.inclinometer.delay_s
            } else {
                self.params.stroke.delay_s
            };
            let (v, s) = delayed(&mut ch.history, truth.get(ch.id), delay_s, dt_s);
            if ch.id.is_inclinometer() {
                ch.value += (v - ch.value) * ai;
            } else {
                // Magnetostrictive position is read directly (µs latency); speed is filtered.
                ch.value = v;
                ch.speed += (s - ch.speed) * asp;
            }
        }
    }

    /// Samples every sensor whose period has elapsed at `now_s`, applying `faults`.
    pub fn sample_due(&mut self, now_s: f64, faults: &FaultSet) -> Vec<SensorSample> {
        let mut out = Vec::new();
        let p = &self.params;
        for ch in &mut self.channels {
            let period = if ch.id.is_inclinometer() {
                p.inclinometer.period_s
            } else {
                p.stroke.period_s
            };
            if now_s + 1e-9 < ch.next_due_s {
                continue;
            }
            ch.next_due_s += period;
            if ch.next_due_s <= now_s {
                ch.next_due_s = now_s + period;
            }
            let f = faults.sensor(ch.id);
            // Draw the same random numbers in every case (see module docs).
            let n1: f64 = StandardNormal.sample(&mut ch.rng);
            let n2: f64 = StandardNormal.sample(&mut ch.rng);
            let reading = if ch.id.is_inclinometer() {
                let v = ch.value + p.inclinometer.noise_deg * n1 + f.extra_noise * n2 + f.bias;
                SensorReading::Inclinometer {
                    pitch_deg: quantise(v, p.inclinometer.resolution_deg),
                    figure_of_merit: 0,
                    latency_ms: (p.inclinometer.filter_time_constant_s + p.inclinometer.delay_s)
                        * 1e3,
                }
            } else {
                let v = ch.value + p.stroke.noise_m * n1 + f.extra_noise * n2 + f.bias;
                SensorReading::Stroke {
                    position_m: quantise(v, p.stroke.resolution_m),
                    speed_m_per_s: quantise(ch.speed, p.stroke.speed_resolution_m_per_s),
                }
            };
            let counter_runs = f.freeze != Some(CounterMode::Stopped);
            if counter_runs {
                ch.counter = (ch.counter + 1) % 16;
            }
            let reading = match f.freeze {
                Some(_) => *ch.frozen.get_or_insert(ch.last.unwrap_or(reading)),
                None => {
                    ch.frozen = None;
                    reading
                }
            };
            ch.last = Some(reading);
            if f.dropped {
                continue;
            }
            out.push(SensorSample {
                sensor: ch.id,
                time_s: now_s,
                counter: ch.counter,
                checksum_ok: !f.corrupt_checksum,
                reading,
            });
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::faults::FaultCommand;

    fn truth(pitch: f64) -> SensorTruth {
        SensorTruth {
            pitch_deg: [pitch, -40.0, 1.5].into(),
            stroke_m: [1.0, 0.5, 0.25].into(),
            speed_m_per_s: PerJoint::splat(0.0),
        }
    }

    #[test]
    fn quantised_noisy_and_rated() {
        let p = SensorParams::default();
        let mut b = SensorBank::new(&p, 3, &truth(50.0));
        let f = FaultSet::default();
        let mut vals = Vec::new();
        for k in 1..=2000 {
            b.advance(0.01, &truth(50.0));
            let s = b.sample_due(f64::from(k) * 0.01, &f);
            assert_eq!(s.len(), 6);
            if let SensorReading::Inclinometer { pitch_deg, .. } = s[0].reading {
                let steps = pitch_deg / 0.01;
                assert!((steps - steps.round()).abs() < 1e-6);
                vals.push(pitch_deg);
            }
            if let SensorReading::Stroke { position_m, .. } = s[3].reading {
                assert!((position_m - 1.0).abs() < 1e-4);
            }
        }
        let n = vals.len() as f64;
        let mean = vals.iter().sum::<f64>() / n;
        let sd = (vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
        assert!((mean - 50.0).abs() < 0.003, "{mean}");
        // σ of noise plus uniform quantisation (0.01²/12).
        let expect = (0.015_f64.powi(2) + 0.01_f64.powi(2) / 12.0).sqrt();
        assert!((sd / expect - 1.0).abs() < 0.1, "{sd} vs {expect}");
    }

    #[test]
    fn filter_lags_a_step() {
        let p = SensorParams::default();
        let mut b = SensorBank::new(&p, 3, &truth(0.0));
        b.advance(p.inclinometer.filter_time_constant_s, &truth(10.0));
        let ch = &b.channels[0];
        assert!((ch.value - 10.0 * (1.0 - (-1.0_f64).exp())).abs() < 1e-9);
    }

    #[test]
    fn transport_delay_shifts_the_truth() {
        let mut p = SensorParams::default();
        p.stroke.delay_s = 0.015;
        let mut b = SensorBank::new(&p, 3, &truth(0.0));
        // A ramp of the boom stroke, 1 mm per period: 15 ms late is 1.5 mm behind.
        for k in 1..=10 {
            let mut t = truth(0.0);
            t.stroke_m.boom = 1.0 + f64::from(k) * 1e-3;
            b.advance(0.01, &t);
        }
        assert!(
            (b.channels[3].value - (1.0 + 8.5e-3)).abs() < 1e-12,
            "{}",
            b.channels[3].value
        );
        // The arm stroke without a ramp is unchanged.
        assert!((b.channels[4].value - 0.5).abs() < 1e-12);
    }

    #[test]
    fn freeze_drop_and_checksum_faults() {
        let p = SensorParams::default();
        let mut b = SensorBank::new(&p, 3, &truth(10.0));
        let mut f = FaultSet::default();
        b.advance(0.01, &truth(10.0));
        let s0 = b.sample_due(0.01, &f);
        f.apply(
            &"freeze boom-incl counter-stopped"
                .parse::<FaultCommand>()
                .unwrap(),
        );
        f.apply(
            &"freeze arm-incl counter-running"
                .parse::<FaultCommand>()
                .unwrap(),
        );
        f.apply(&"drop tilt-stroke".parse::<FaultCommand>().unwrap());
        f.apply(
            &"corrupt-checksum boom-stroke"
                .parse::<FaultCommand>()
                .unwrap(),
        );
        for k in 2..10 {
            b.advance(0.01, &truth(20.0));
            let s = b.sample_due(f64::from(k) * 0.01, &f);
            assert_eq!(s.len(), 5);
            assert_eq!(s[0].reading, s0[0].reading);
            assert_eq!(s[0].counter, s0[0].counter);
            assert_eq!(s[1].reading, s0[1].reading);
            assert_eq!(
                s[1].counter,
                (s0[1].counter + u8::try_from(k - 1).unwrap()) % 16
            );
            assert!(!s[3].checksum_ok);
            assert!(s.iter().all(|x| x.sensor != SensorId::TiltStroke));
        }
        f.apply(&FaultCommand::ClearAll);
        b.advance(0.01, &truth(20.0));
        let s = b.sample_due(0.10, &f);
        assert_ne!(s[0].reading, s0[0].reading);
    }

    #[test]
    fn slower_rate_samples_less_often() {
        let mut p = SensorParams::default();
        p.stroke.period_s = 0.02;
        let mut b = SensorBank::new(&p, 3, &truth(10.0));
        let f = FaultSet::default();
        let mut strokes = 0;
        for k in 1..=100 {
            b.advance(0.01, &truth(10.0));
            strokes += b
                .sample_due(f64::from(k) * 0.01, &f)
                .iter()
                .filter(|s| !s.sensor.is_inclinometer())
                .count();
        }
        assert_eq!(strokes, 150);
    }
}
