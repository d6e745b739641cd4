//! Valve identification for commissioning (issue 11's `valves` step): the start current (dead
//! band) and the speed gain of one valve section in one direction, from current steps and the
//! cylinder's stroke-speed signal.
//!
//! Why: the control law compensates each valve's dead band and scales its feed-forward by the
//! flow gain. At 3 m/min the valves run 20–50 mA above a 400 mA start current, so a data-sheet
//! figure that is 15 % off (±60 mA) is larger than the command itself: the feed stalls or the
//! loop chatters. The start current has to be measured on the machine.
//!
//! The procedure ([`ValveIdentification`]), one valve and one direction at a time, is pure:
//! each cycle it takes the measured cylinder speed and position and returns the current to
//! command. It first holds zero current to measure the drift (leakage under load), then steps
//! the current up from below the expected dead band, holding each step for a settling time
//! and averaging the speed over a dwell. The start current lies between the last step that
//! did not move the cylinder (beyond the drift of the still steps) and the first that did,
//! confirmed by the next step moving faster still (a drift that wanders does not rise step
//! after step). A motion against the commanded direction that grows from one step to the
//! next is an inverted polarity:
//! the estimate is their midpoint, so the error is at most half a step plus what the leakage
//! hides (near the start the flow through the opening spool first has to exceed the leakage,
//! so the speed over current bends upwards: a line fitted there would cross zero too late).
//! The speed gain is the least-squares slope over the moving steps (reported only when the
//! speeds lie on a rising line), or, when the settings name two gain steps above the start
//! current found, the secant between their speeds: the steps just above the start current lie
//! on the bend of the flow there (the opening spool first has to exceed the leakage, and a
//! load held in soil first has to break free), which the secant leaves out. It stops as soon as
//! enough steps moved (so the travel stays short), on a motion against the commanded
//! direction (an inverted polarity, found on the first step that moves), on too much travel
//! or at the current limit. The caller supervises it (hold-to-run, faults, end stops) and
//! sends zero current whenever it stops it; the procedure itself commands zero in every
//! phase but its steps.

use crate::flow_id::{self, ChamberPressures, Dwell, FlowFit, FlowFitError, FlowModel, FlowRow};

/// The direction of motion identified.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Direction {
    /// Positive coil current: the cylinder extends.
    Extend,
    /// Negative coil current: the cylinder retracts.
    Retract,
}

impl Direction {
    /// +1 for extend, −1 for retract: the sign of the current and of the expected speed.
    #[must_use]
    pub const fn sign(self) -> f64 {
        match self {
            Self::Extend => 1.0,
            Self::Retract => -1.0,
        }
    }
}

/// Settings of one identification (currents as magnitudes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValveIdConfig {
    /// First step, mA: below the lowest start current the valve may have.
    pub start_ma: f64,
    /// Step size, mA.
    pub step_ma: f64,
    /// Highest step, mA: no motion up to here is a failed identification.
    pub max_ma: f64,
    /// Time after each step before the speed counts (spool, oil column), s.
    pub settle_s: f64,
    /// Time at zero current before the drift counts (the machine comes to rest), s.
    pub drift_settle_s: f64,
    /// Time the speed is averaged over on each step (and for the drift), s.
    pub dwell_s: f64,
    /// Speed beyond the drift that counts as moving, m/s.
    pub moving_m_per_s: f64,
    /// Moving steps to fit; the procedure stops when it has them (≥ 2).
    pub points: usize,
    /// Largest cylinder travel from the start position, m.
    pub max_travel_m: f64,
    /// Largest RMS residual of the gain's fit relative to the largest fitted speed (0..1):
    /// beyond it the gain is not identified.
    pub max_relative_residual: f64,
    /// Two currents above the start current found, mA (`None`: no gain steps): held after
    /// the start steps, each for the settling time and the dwell; the gain is then the
    /// secant between their speeds, identified when both move and the higher moves faster.
    pub gain_offsets_ma: Option<(f64, f64)>,
    /// With gain steps: the speed gain is their secant (`true`), or the slope over the start
    /// steps (`false`: the gain steps then serve the flow balance only).
    pub secant_gain: bool,
    /// The cylinder's areas and the supply and tank pressures (`None`: the channel has no
    /// pressure transmitters): with them every held step's chamber pressures are recorded
    /// and the flow gain is fitted ([`crate::flow_id`]).
    pub flow: Option<FlowModel>,
}

impl ValveIdConfig {
    /// Settings around a data-sheet start current `deadband_ma`: steps of 4 mA from 70 % of
    /// it to 150 % of it, 0.4 s settling (1 s before the drift), 0.6 s averaging, 0.15 mm/s
    /// beyond the drift for "moving" (the stroke speed's resolution is 0.1 mm/s), four moving
    /// steps, at most 40 mm of travel.
    #[must_use]
    pub fn around(deadband_ma: f64) -> Self {
        Self {
            start_ma: 0.7 * deadband_ma,
            step_ma: 4.0,
            max_ma: 1.5 * deadband_ma,
            settle_s: 0.4,
            drift_settle_s: 1.0,
            dwell_s: 0.6,
            moving_m_per_s: 1.5e-4,
            points: 4,
            max_travel_m: 0.04,
            max_relative_residual: 0.25,
            gain_offsets_ma: None,
            secant_gain: true,
            flow: None,
        }
    }
}

/// The identified section.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValveFit {
    /// Current where flow starts (the dead band), mA, magnitude.
    pub start_current_ma: f64,
    /// Cylinder speed per mA above the start current, m/s per mA (magnitude); `None` when the
    /// moving steps' speeds do not lie on a rising line (RMS residual beyond
    /// `max_relative_residual` of the top speed, e.g. a swinging load): the start current
    /// stands, the gain stays the data sheet's.
    pub gain_m_per_s_per_ma: Option<f64>,
    /// RMS residual of the least-squares line through the start steps, m/s.
    pub residual_m_per_s: f64,
    /// Moving steps recorded: the start steps, then the two gain steps when both were held.
    pub points: usize,
    /// The gain is the secant through the last two steps (the gain steps), not the
    /// least-squares slope.
    pub secant: bool,
    /// The drift of the still steps (along the direction), m/s.
    pub drift_m_per_s: f64,
    /// The last step that did not move and the first that did, mA: the start current is
    /// their midpoint.
    pub bracket_ma: (f64, f64),
    /// The moving steps fitted, (current mA, speed beyond the drift m/s); the first
    /// [`ValveFit::points`] are set (the report plots them).
    pub steps: [(f64, f64); MAX_POINTS],
    /// The line the gain is the slope of (least-squares through the start steps, or the
    /// secant through the gain steps): speed = slope·current + intercept, (m/s per mA, m/s).
    pub line: (f64, f64),
    /// The flow gain from the chamber pressures' flow balance, or why there is none.
    pub flow: Result<FlowFit, FlowFitError>,
}

/// Why an identification failed. The caller commands zero current.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ValveIdError {
    /// The cylinder moved against the commanded direction: the valve's polarity (or the
    /// sensor's sign) is inverted.
    #[error(
        "the cylinder moved against the commanded direction at {current_ma} mA: inverted polarity"
    )]
    InvertedPolarity {
        /// The step that showed it, mA.
        current_ma: f64,
    },
    /// No step up to the limit moved the cylinder enough.
    #[error("too few moving steps ({points}) up to {max_ma} mA: no start current found")]
    NoMotion {
        /// Moving steps seen.
        points: usize,
        /// The highest step, mA.
        max_ma: f64,
    },
    /// The cylinder travelled too far before enough steps were fitted.
    #[error("travel limit of {limit_m} m reached with {points} moving steps")]
    TravelExceeded {
        /// The limit, m.
        limit_m: f64,
        /// Moving steps seen.
        points: usize,
    },
    /// The first step already moved the cylinder: the start current lies below `start_ma`.
    #[error("the first step ({current_ma} mA) already moved the cylinder: start lower")]
    MovedAtFirstStep {
        /// The first step, mA.
        current_ma: f64,
    },
    /// A speed, position or dt was not finite.
    #[error("a measurement or the cycle time is not finite")]
    InvalidInput,
}

/// Where the procedure is.
#[derive(Debug, Clone, Copy, PartialEq)]
// The result's fit carries its steps (the procedure is boxed where it is kept).
#[allow(clippy::large_enum_variant)]
enum Phase {
    /// Zero current, measuring the drift.
    Drift,
    /// Holding step `k`.
    Step(u32),
    /// Holding gain step `j` (0, 1): the start current found plus its offset.
    Gain(u8),
    /// Finished.
    Done(Result<ValveFit, ValveIdError>),
}

/// Fitted steps kept (more than any configuration asks for).
pub const MAX_POINTS: usize = 16;

/// How much earlier than the speed the chamber pressures start to be recorded on a step, s:
/// their slope is what the flow balance is most sensitive to, and a longer window averages
/// the transmitters' noise down (the spool has settled within 0.15 s of a step).
fn pressure_lead_s(settle_s: f64) -> f64 {
    PRESSURE_LEAD_S.min(settle_s - SPOOL_SETTLED_S).max(0.0)
}

/// See [`pressure_lead_s`], s.
const PRESSURE_LEAD_S: f64 = 0.25;

/// Time after a step by which the spool has settled (3 × its slowest time constant), s.
const SPOOL_SETTLED_S: f64 = 0.15;

/// Still steps kept for the flow balance (the latest; the drift's counts as one).
const STILL_ROWS: usize = 12;

/// One identification of one valve section in one direction. Feed it every cycle with
/// [`ValveIdentification::step`]; it returns the signed current to command.
#[derive(Debug, Clone, PartialEq)]
pub struct ValveIdentification {
    cfg: ValveIdConfig,
    direction: Direction,
    phase: Phase,
    /// Time in the current phase, s.
    phase_s: f64,
    /// Speed sum and samples of the current dwell.
    sum_m_per_s: f64,
    samples: u32,
    drift_m_per_s: f64,
    /// Still steps seen (the zero-current phase counts as one); the drift averages the last
    /// three.
    still: u32,
    last_still_ma: Option<f64>,
    /// The previous step's speed beyond the drift, if it was against the direction.
    reverse_m_per_s: Option<f64>,
    start_position_m: Option<f64>,
    fitted: [(f64, f64); MAX_POINTS],
    n: usize,
    /// Both gain steps are recorded (the last two points).
    gain_steps_held: bool,
    /// The chamber pressures and cylinder positions of the current dwell.
    dwell: Dwell,
    /// The flow rows of the moving steps, by fitted point.
    open_rows: [Option<FlowRow>; MAX_POINTS],
    /// The flow rows of the latest still steps (a ring), and the next slot.
    still_rows: [Option<FlowRow>; STILL_ROWS],
    still_next: usize,
}

impl ValveIdentification {
    /// A new identification (starts with the drift measurement at zero current).
    #[must_use]
    pub fn new(cfg: ValveIdConfig, direction: Direction) -> Self {
        Self {
            cfg,
            direction,
            phase: Phase::Drift,
            phase_s: 0.0,
            sum_m_per_s: 0.0,
            samples: 0,
            drift_m_per_s: 0.0,
            still: 0,
            last_still_ma: None,
            reverse_m_per_s: None,
            start_position_m: None,
            fitted: [(0.0, 0.0); MAX_POINTS],
            n: 0,
            gain_steps_held: false,
            dwell: Dwell::default(),
            open_rows: [None; MAX_POINTS],
            still_rows: [None; STILL_ROWS],
            still_next: 0,
        }
    }

    /// The result, once finished.
    #[must_use]
    pub fn result(&self) -> Option<Result<ValveFit, ValveIdError>> {
        match self.phase {
            Phase::Done(r) => Some(r),
            _ => None,
        }
    }

    /// The step being held (mA, magnitude), or `None` (drift measurement or finished).
    #[must_use]
    pub fn step_ma(&self) -> Option<f64> {
        match self.phase {
            Phase::Step(k) => Some(self.cfg.start_ma + f64::from(k) * self.cfg.step_ma),
            Phase::Gain(j) => self.gain_current_ma(j),
            _ => None,
        }
    }

    /// One cycle: the measured cylinder speed (m/s, + extends) and position (m), the chamber
    /// pressures when fresh (`None`: missing, stale or not configured), and the time since
    /// the previous cycle. Returns the coil current to command this cycle (mA, signed:
    /// + extends); 0 once finished or on invalid input.
    pub fn step(
        &mut self,
        speed_m_per_s: f64,
        position_m: f64,
        pressures: Option<ChamberPressures>,
        dt_s: f64,
    ) -> f64 {
        if matches!(self.phase, Phase::Done(_)) {
            return 0.0;
        }
        if !(speed_m_per_s.is_finite() && position_m.is_finite() && dt_s.is_finite() && dt_s > 0.0)
        {
            self.phase = Phase::Done(Err(ValveIdError::InvalidInput));
            return 0.0;
        }
        let start = *self.start_position_m.get_or_insert(position_m);
        self.phase_s += dt_s;
        let settle_s = match self.phase {
            Phase::Drift => self.cfg.drift_settle_s,
            _ => self.cfg.settle_s,
        };
        if self.phase_s > settle_s {
            self.sum_m_per_s += speed_m_per_s * self.direction.sign();
            self.samples += 1;
        }
        if self.cfg.flow.is_some() && self.phase_s > settle_s - pressure_lead_s(settle_s) {
            self.dwell.add(self.phase_s, pressures);
            self.dwell.add_position(self.phase_s, position_m);
        }
        let travelled = (position_m - start).abs();
        if travelled > self.cfg.max_travel_m {
            let r = if self.n >= 2 {
                self.fit()
            } else {
                Err(ValveIdError::TravelExceeded {
                    limit_m: self.cfg.max_travel_m,
                    points: self.n,
                })
            };
            self.phase = Phase::Done(r);
            return 0.0;
        }
        if self.phase_s >= settle_s + self.cfg.dwell_s && self.samples > 0 {
            let mean = self.sum_m_per_s / f64::from(self.samples);
            self.next_phase(mean);
        }
        match self.phase {
            Phase::Step(_) | Phase::Gain(_) => {
                self.step_ma().map_or(0.0, |i| i * self.direction.sign())
            }
            Phase::Drift | Phase::Done(_) => 0.0,
        }
    }

    /// Closes the phase whose dwell has the mean speed `mean` (along the direction).
    fn next_phase(&mut self, mean: f64) {
        self.phase_s = 0.0;
        self.sum_m_per_s = 0.0;
        self.samples = 0;
        let held_ma = self.step_ma().unwrap_or(0.0);
        let row = std::mem::take(&mut self.dwell).row(held_ma, self.direction.sign());
        self.phase = match self.phase {
            Phase::Drift => {
                self.drift_m_per_s = mean;
                self.still = 1;
                self.push_still_row(row);
                Phase::Step(0)
            }
            Phase::Step(k) => {
                let current_ma = self.cfg.start_ma + f64::from(k) * self.cfg.step_ma;
                let moved = mean - self.drift_m_per_s;
                // Against the direction: an inverted valve moves faster the wrong way step
                // after step; a drift that wanders does not.
                let reversed = moved < -self.cfg.moving_m_per_s;
                let reverse_before = self.reverse_m_per_s.replace(moved).filter(|_| reversed);
                if !reversed {
                    self.reverse_m_per_s = None;
                }
                if let Some(before) = reverse_before
                    && moved < before - self.cfg.moving_m_per_s
                {
                    Phase::Done(Err(ValveIdError::InvertedPolarity { current_ma }))
                } else if reversed {
                    self.absorb_still(current_ma, mean, row);
                    self.after_step(k, current_ma)
                } else if self.n >= 2 {
                    // The opening is confirmed: every later step is a point of the fit.
                    self.record(current_ma, moved, row);
                    self.after_step(k, current_ma)
                } else if self.n == 1 {
                    // A tentative opening is confirmed by a speed that rises again by more
                    // than the threshold; otherwise it was the drift wandering (the pile
                    // settling, leakage), and this step is the new candidate or still.
                    let tentative = self.fitted.first().copied().unwrap_or((0.0, 0.0));
                    if moved > tentative.1 + self.cfg.moving_m_per_s {
                        if self.last_still_ma.is_none() {
                            // Confirmed from the very first step: the start lies below it.
                            Phase::Done(Err(ValveIdError::MovedAtFirstStep {
                                current_ma: tentative.0,
                            }))
                        } else {
                            self.record(current_ma, moved, row);
                            self.after_step(k, current_ma)
                        }
                    } else {
                        self.n = 0;
                        let tentative_row = self.open_rows.first_mut().and_then(Option::take);
                        self.absorb_still(
                            tentative.0,
                            tentative.1 + self.drift_m_per_s,
                            tentative_row,
                        );
                        let moved = mean - self.drift_m_per_s;
                        if moved > self.cfg.moving_m_per_s {
                            self.record(current_ma, moved, row);
                        } else {
                            self.absorb_still(current_ma, mean, row);
                        }
                        self.after_step(k, current_ma)
                    }
                } else if moved > self.cfg.moving_m_per_s {
                    self.record(current_ma, moved, row);
                    self.after_step(k, current_ma)
                } else {
                    // Still: part of the drift (leakage under load).
                    self.absorb_still(current_ma, mean, row);
                    self.after_step(k, current_ma)
                }
            }
            Phase::Gain(j) => {
                self.record(
                    self.gain_current_ma(j).unwrap_or(f64::NAN),
                    mean - self.drift_m_per_s,
                    row,
                );
                if j == 0 {
                    Phase::Gain(1)
                } else {
                    self.gain_steps_held = true;
                    Phase::Done(self.fit())
                }
            }
            Phase::Done(r) => Phase::Done(r),
        }
    }

    /// The start current from the bracket (its midpoint), mA, once the opening is found.
    fn start_found_ma(&self) -> Option<f64> {
        Some(0.5 * (self.last_still_ma? + self.fitted.first()?.0))
    }

    /// Gain step `j`'s current: the start current found plus its offset, mA.
    fn gain_current_ma(&self, j: u8) -> Option<f64> {
        let (a, b) = self.cfg.gain_offsets_ma?;
        Some(self.start_found_ma()? + if j == 0 { a } else { b })
    }

    /// A moving step: a point of the fit, with its flow row.
    fn record(&mut self, current_ma: f64, moved: f64, row: Option<FlowRow>) {
        if let Some(slot) = self.fitted.get_mut(self.n) {
            *slot = (current_ma, moved);
            if let Some(r) = self.open_rows.get_mut(self.n) {
                *r = row;
            }
            self.n += 1;
        }
    }

    /// A still step's flow row into the ring of the latest.
    fn push_still_row(&mut self, row: Option<FlowRow>) {
        if let Some(slot) = self.still_rows.get_mut(self.still_next % STILL_ROWS) {
            *slot = row;
        }
        self.still_next += 1;
    }

    /// A still step at `current_ma` with mean speed `mean`: into the drift (weighted to the
    /// recent steps: the drift wanders), and the lower end of the bracket.
    fn absorb_still(&mut self, current_ma: f64, mean: f64, row: Option<FlowRow>) {
        self.push_still_row(row);
        self.still += 1;
        self.drift_m_per_s += (mean - self.drift_m_per_s) / f64::from(self.still.min(3));
        self.last_still_ma = Some(current_ma);
    }

    /// The phase after step `k` at `current_ma`: the fit once enough steps moved, else the
    /// next step, or no motion at the limit.
    fn after_step(&self, k: u32, current_ma: f64) -> Phase {
        let next = current_ma + self.cfg.step_ma;
        if self.n >= self.cfg.points.clamp(2, MAX_POINTS) {
            if self.cfg.gain_offsets_ma.is_some()
                && self.start_found_ma().is_some()
                && self.n + 2 <= MAX_POINTS
            {
                Phase::Gain(0)
            } else {
                Phase::Done(self.fit())
            }
        } else if next > self.cfg.max_ma {
            Phase::Done(Err(ValveIdError::NoMotion {
                points: self.n,
                max_ma: current_ma,
            }))
        } else {
            Phase::Step(k + 1)
        }
    }

    /// The start current from the bracket, the gain as the least-squares slope of speed over
    /// current across the moving steps.
    fn fit(&self) -> Result<ValveFit, ValveIdError> {
        // Both gain steps held: the secant through them, unless the configuration keeps the
        // start steps' slope (a travel limit reached during them leaves the least-squares line
        // through what was recorded).
        let secant = self.gain_steps_held && self.cfg.secant_gain;
        let start_steps = if self.gain_steps_held {
            self.n.saturating_sub(2)
        } else {
            self.n
        };
        let pts = self.fitted.get(..start_steps).unwrap_or(&[]);
        let n = pts.len() as f64;
        let (sx, sy) = pts
            .iter()
            .fold((0.0, 0.0), |(sx, sy), (x, y)| (sx + x, sy + y));
        let (mx, my) = (sx / n, sy / n);
        let (sxx, sxy) = pts.iter().fold((0.0, 0.0), |(sxx, sxy), (x, y)| {
            (sxx + (x - mx).powi(2), sxy + (x - mx) * (y - my))
        });
        let a = sxy / sxx;
        let b = my - a * mx;
        let residual = (pts
            .iter()
            .map(|(x, y)| (y - (a * x + b)).powi(2))
            .sum::<f64>()
            / n)
            .sqrt();
        let top = pts.iter().map(|p| p.1).fold(0.0, f64::max);
        let (gain, line) = match self.fitted.get(start_steps..self.n) {
            Some(&[(x0, y0), (x1, y1)]) if secant => {
                let slope = (y1 - y0) / (x1 - x0);
                let rising = y0 > self.cfg.moving_m_per_s && y1 > y0;
                (
                    (rising && slope.is_finite()).then_some(slope),
                    (slope, y0 - slope * x0),
                )
            }
            _ => (
                (a > 0.0 && a.is_finite() && residual <= self.cfg.max_relative_residual * top)
                    .then_some(a),
                (a, b),
            ),
        };
        let first_moving = pts.first().map_or(f64::NAN, |p| p.0);
        let last_still = self.last_still_ma.unwrap_or(f64::NAN);
        let flow = self.flow_fit(last_still);
        Ok(ValveFit {
            start_current_ma: 0.5 * (last_still + first_moving),
            bracket_ma: (last_still, first_moving),
            gain_m_per_s_per_ma: gain,
            residual_m_per_s: residual,
            points: self.n,
            secant,
            drift_m_per_s: self.drift_m_per_s,
            steps: self.fitted,
            line,
            flow,
        })
    }

    /// The flow balance over every moving step and the still steps below the bracket (the
    /// last still step may already lie above the start current, its flow hidden by the
    /// leakage).
    fn flow_fit(&self, last_still_ma: f64) -> Result<FlowFit, FlowFitError> {
        let model = self.cfg.flow.ok_or(FlowFitError::NotConfigured)?;
        let moving = self.open_rows.get(..self.n).unwrap_or(&[]);
        let missing = moving.iter().filter(|r| r.is_none()).count();
        if missing > 0 {
            return Err(FlowFitError::PressuresMissing { steps: missing });
        }
        let open: Vec<FlowRow> = moving.iter().flatten().copied().collect();
        let filled = self.still_next.min(STILL_ROWS);
        let still: Vec<FlowRow> = self
            .still_rows
            .get(..filled)
            .unwrap_or(&[])
            .iter()
            .flatten()
            .filter(|r| r.current_ma < last_still_ma)
            .copied()
            .collect();
        flow_id::fit(&model, self.direction, &open, &still)
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // the commanded zero is exact
mod tests {
    use super::*;

    /// A first-order cylinder: speed = g·(|I| − I₀)·sign (0 inside the dead band) + drift,
    /// lagging by 30 ms, sampled every 10 ms.
    fn run(
        i0_ma: f64,
        g: f64,
        drift: f64,
        polarity: f64,
        dir: Direction,
    ) -> Result<ValveFit, ValveIdError> {
        let mut id = ValveIdentification::new(ValveIdConfig::around(400.0), dir);
        let (mut v, mut z, mut current) = (drift, 0.0, 0.0_f64);
        for _ in 0..100_000 {
            let target = polarity * current.signum() * g * (current.abs() - i0_ma).max(0.0) + drift;
            v += (target - v) * 0.01 / 0.03;
            z += v * 0.01;
            current = id.step(v, z, None, 0.01);
            if let Some(r) = id.result() {
                assert_eq!(current, 0.0, "zero once finished");
                return r;
            }
        }
        panic!("did not finish");
    }

    #[test]
    fn finds_start_current_and_gain_in_both_directions_with_drift() {
        for (i0, dir) in [(352.0, Direction::Extend), (447.0, Direction::Retract)] {
            let f = run(i0, 2.0e-4, -3.0e-4, 1.0, dir).unwrap();
            assert!(
                (f.start_current_ma - i0).abs() <= 2.0 + 1e-9,
                "{dir:?}: {f:?}"
            );
            let gain = f
                .gain_m_per_s_per_ma
                .expect("a linear valve's gain is identified");
            assert!((gain / 2.0e-4 - 1.0).abs() < 0.02, "{f:?}");
        }
    }

    /// A cylinder whose speed bends up over `bend_ma` above the start current `i0_ma` (the
    /// quadratic onset of a load breaking free) and is linear with gain `g` beyond, lagging
    /// 30 ms, sampled every 10 ms; identified with `cfg`.
    fn run_bent(cfg: ValveIdConfig, i0_ma: f64, bend_ma: f64, g: f64) -> ValveFit {
        let mut id = ValveIdentification::new(cfg, Direction::Extend);
        let (mut v, mut z, mut current) = (0.0, 0.0, 0.0_f64);
        for _ in 0..100_000 {
            let x = (current - i0_ma).max(0.0);
            let target = if x < bend_ma {
                g * x * x / (2.0 * bend_ma)
            } else {
                g * (x - 0.5 * bend_ma)
            };
            v += (target - v) * 0.01 / 0.03;
            z += v * 0.01;
            current = id.step(v, z, None, 0.01);
            if let Some(r) = id.result() {
                return r.unwrap();
            }
        }
        panic!("did not finish");
    }

    #[test]
    fn gain_steps_above_the_bend_give_the_gain_the_start_steps_misread() {
        let g = 2.0e-4;
        let slope = run_bent(ValveIdConfig::around(400.0), 402.0, 12.0, g);
        let gain = slope.gain_m_per_s_per_ma.unwrap();
        assert!(!slope.secant && slope.points == 4);
        assert!(
            (gain / g - 1.0).abs() > 0.1,
            "the bend misleads the slope: {gain}"
        );

        let cfg = ValveIdConfig {
            gain_offsets_ma: Some((40.0, 80.0)),
            ..ValveIdConfig::around(400.0)
        };
        let secant = run_bent(cfg, 402.0, 12.0, g);
        assert!(secant.secant && secant.points == 6, "{secant:?}");
        let gain = secant.gain_m_per_s_per_ma.unwrap();
        assert!((gain / g - 1.0).abs() < 0.01, "{gain}");
        // The start current is the start steps' bracket either way.
        assert_eq!(secant.start_current_ma, slope.start_current_ma);
        let (i1, _) = secant.steps[5];
        assert!((i1 - secant.start_current_ma - 80.0).abs() < 1e-9, "{i1}");

        // Gain steps held for the flow balance only: the gain is the start steps' slope.
        let kept = run_bent(
            ValveIdConfig {
                secant_gain: false,
                ..cfg
            },
            402.0,
            12.0,
            g,
        );
        assert!(!kept.secant && kept.points == 6, "{kept:?}");
        assert_eq!(kept.gain_m_per_s_per_ma, slope.gain_m_per_s_per_ma);
        assert_eq!(kept.start_current_ma, slope.start_current_ma);
    }

    #[test]
    fn an_inverted_polarity_stops_at_the_first_moving_step() {
        let e = run(400.0, 2.0e-4, 0.0, -1.0, Direction::Extend).unwrap_err();
        match e {
            ValveIdError::InvertedPolarity { current_ma } => {
                assert!((400.0..=410.0).contains(&current_ma), "{current_ma}");
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_valve_that_never_opens_is_no_motion_and_bad_input_stops() {
        assert!(matches!(
            run(900.0, 2.0e-4, 0.0, 1.0, Direction::Extend),
            Err(ValveIdError::NoMotion { points: 0, .. })
        ));
        let mut id = ValveIdentification::new(ValveIdConfig::around(400.0), Direction::Extend);
        assert_eq!(id.step(f64::NAN, 0.0, None, 0.01), 0.0);
        assert_eq!(id.result(), Some(Err(ValveIdError::InvalidInput)));
    }
}
