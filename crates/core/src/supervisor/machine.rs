//! The [`Supervisor`] state machine: detection of this cycle's conditions, latching,
//! and the mode transitions of the module's rules.

use crate::fault::{Fault, FaultSet};

use super::config::SupervisorConfig;
use super::detect::{
    Debounce, FreezeTracker, INCLINOMETER_FAULTS, LeakyBucket, PLAUSIBILITY_FAULTS, STROKE_FAULTS,
    lever_unit, timeout_us,
};
use super::io::*;
use crate::validate::ConfigError;

/// The safety supervisor. Create with [`Supervisor::new`], call [`Supervisor::step`] once per
/// cycle.
#[derive(Debug, Clone)]
pub struct Supervisor {
    config: SupervisorConfig,
    mode: Mode,
    target: EngageMode,
    armed: bool,
    start_us: Option<u64>,
    last_now_us: Option<u64>,
    active: FaultSet,
    latched: FaultSet,
    align_start_us: u64,
    hold_start_us: u64,
    /// Time the feed has been withheld in Feed, net of half the time it fed since, µs.
    feed_withheld_us: u64,
    /// The feed was withheld in the previous cycle.
    feed_was_withheld: bool,
    swing: SwingDetector,
    freeze: PerJoint<FreezeTracker>,
    pressure_freeze: FreezeTracker,
    plausibility: PerJoint<Debounce>,
    bus_down_events: u64,
    bus_errors: LeakyBucket,
    decode_errors: LeakyBucket,
    overruns: LeakyBucket,
}

/// Each µs fed takes 1/this µs off the withheld time (see `detect`): 2, so a stroke paused
/// more than a third of its time reaches `feed_withheld_timeout_s`. Measured on the matrix
/// (`sheetpilerd matrix --variants 500 --seed 1`): with 1 (pauses as long as the feed) the
/// slice's boulder variant crept through at 17 % of the rate without a fault; with 2 and 4
/// it faults; 2 costs 2 of 68 strokes fed whole (variants 12 and 461, both outside the
/// bounds), 4 costs 3.
const FED_TIME_CREDIT_DIVISOR: u64 = 2;

/// Feed time taken back (s, from the controller's report) in µs: 0 unless finite and
/// positive, at most 600 s (the longest `feed_withheld_timeout_s`).
fn taken_back_us(s: f64) -> u64 {
    if s.is_finite() && s > 0.0 {
        // In 0..=6e8 after the clamp: the cast is exact to the µs.
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let us = (s.min(600.0) * 1e6).round() as u64;
        us
    } else {
        0
    }
}

/// Most reversals [`SwingDetector`] keeps (the largest `align_swing_reversals`).
pub const MAX_SWING_REVERSALS_U32: u32 = 16;
/// [`MAX_SWING_REVERSALS_U32`] as the ring's length (u32 → usize is lossless here).
pub const MAX_SWING_REVERSALS: usize = MAX_SWING_REVERSALS_U32 as usize;

/// Reversals of the orientation error through a band around zero while aligning: a pile
/// that swings through the alignment (hanging free, its swing driven by the loop) rather
/// than settling onto it. Its error leaves the band on one side, then on the other, again
/// and again; a settling pile crosses once or twice (its overshoot).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct SwingDetector {
    /// The side the error was last beyond the band (+1, −1), 0 before it first left it.
    side: i8,
    /// Times of the latest reversals, µs, a ring of [`MAX_SWING_REVERSALS`].
    at_us: [u64; MAX_SWING_REVERSALS],
    /// Reversals seen.
    count: usize,
}

impl SwingDetector {
    /// Feeds one sample of the error; true when the last `reversals` reversals fell within
    /// `window_s`. A NaN sample changes nothing (it is `invalid_measurement` elsewhere).
    fn update(
        &mut self,
        error_rad: f64,
        band_rad: f64,
        now_us: u64,
        reversals: usize,
        window_s: f64,
    ) -> bool {
        let side = if error_rad > band_rad {
            1
        } else if error_rad < -band_rad {
            -1
        } else {
            0
        };
        if side == 0 || side == self.side {
            return false;
        }
        let reversed = self.side != 0;
        self.side = side;
        if !reversed {
            return false;
        }
        if let Some(slot) = self.at_us.get_mut(self.count % MAX_SWING_REVERSALS) {
            *slot = now_us;
        }
        self.count += 1;
        let n = reversals.clamp(2, MAX_SWING_REVERSALS);
        self.count >= n
            && self
                .at_us
                .get((self.count - n) % MAX_SWING_REVERSALS)
                .is_some_and(|&first| now_s_since(now_us, first) <= window_s)
    }
}

/// Seconds from `since_us` to `now_us` (0 if the clock went backwards).
fn now_s_since(now_us: u64, since_us: u64) -> f64 {
    now_us.saturating_sub(since_us) as f64 * 1e-6
}

impl Supervisor {
    /// A supervisor in [`Mode::Standby`], not armed (enable must be seen released first).
    pub fn new(config: SupervisorConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(Self {
            target: config.default_mode,
            config,
            mode: Mode::Standby,
            armed: false,
            start_us: None,
            last_now_us: None,
            active: FaultSet::EMPTY,
            latched: FaultSet::EMPTY,
            align_start_us: 0,
            hold_start_us: 0,
            feed_withheld_us: 0,
            feed_was_withheld: false,
            swing: SwingDetector::default(),
            freeze: PerJoint::default(),
            pressure_freeze: FreezeTracker::default(),
            plausibility: PerJoint::default(),
            bus_down_events: 0,
            bus_errors: LeakyBucket::default(),
            decode_errors: LeakyBucket::default(),
            overruns: LeakyBucket::default(),
        })
    }

    /// The current mode (the last output's).
    #[must_use]
    pub const fn mode(&self) -> Mode {
        self.mode
    }

    /// The configuration in use.
    #[must_use]
    pub const fn config(&self) -> &SupervisorConfig {
        &self.config
    }

    /// Conditions present in this cycle's input (everything but the engagement check).
    fn detect(&mut self, input: &SupervisorInput) -> FaultSet {
        let c = &self.config;
        let now = input.now_us;
        let dt_s = self
            .last_now_us
            .map_or(0.0, |t| now.saturating_sub(t) as f64 * 1e-6);
        let mut f = FaultSet::EMPTY;
        let mut invalid = false;

        // Sensors. Before its first frame a sensor counts as last heard at the supervisor's
        // start, so it has one timeout to appear.
        let start_us = self.start_us;
        let age_us = move |rx: Option<u64>| now.saturating_sub(rx.or(start_us).unwrap_or(now));
        let incl_to = timeout_us(c.inclinometer_period_ms, c.sensor_timeout_periods);
        for (s, (timeout, error)) in input
            .inclinometers
            .as_array()
            .into_iter()
            .zip(INCLINOMETER_FAULTS)
        {
            f.set_if(timeout, age_us(s.last_rx_us) > incl_to);
            if s.last_rx_us.is_some() {
                f.set_if(error, !s.status_ok);
                invalid |= !s.value.is_finite();
            }
        }
        let stroke_to = timeout_us(c.stroke_period_ms, c.sensor_timeout_periods);
        for ((s, tracker), (timeout, error, frozen)) in input
            .strokes
            .as_array()
            .into_iter()
            .zip(self.freeze.each_mut())
            .zip(STROKE_FAULTS)
        {
            f.set_if(timeout, age_us(s.sensor.last_rx_us) > stroke_to);
            f.set_if(frozen, tracker.update(s, c.stroke_freeze_cycles));
            if s.sensor.last_rx_us.is_some() {
                f.set_if(error, !s.sensor.status_ok);
                invalid |= !s.sensor.value.is_finite();
            }
        }
        // The chamber pressures, only where the pressure feedback uses them: late, reported
        // bad or frozen is one fault (the feedback must not act on a stale force).
        if let Some(p) = input.pressures {
            let pressure_to = timeout_us(c.pressure_period_ms, c.sensor_timeout_periods);
            let frozen = self.pressure_freeze.update(&p, c.stroke_freeze_cycles);
            let heard = p.sensor.last_rx_us.is_some();
            f.set_if(
                Fault::PressureInvalid,
                age_us(p.sensor.last_rx_us) > pressure_to
                    || frozen
                    || (heard && !p.sensor.status_ok),
            );
            if heard {
                invalid |= !p.sensor.value.is_finite();
            }
        } else {
            self.pressure_freeze = FreezeTracker::default();
        }

        // Joystick.
        let js = &input.joystick;
        let js_to = timeout_us(c.joystick_period_ms, c.joystick_timeout_periods);
        f.set_if(Fault::JoystickTimeout, age_us(js.last_rx_us) > js_to);
        if js.last_rx_us.is_some() {
            // The boom lever is the semi-automatic mode's input: a joystick without it (a
            // one-axis joystick reporting the axis "not available") cannot drive that mode.
            let semi_auto = input.mode_request.unwrap_or(c.default_mode) == EngageMode::SemiAuto;
            f.set_if(
                Fault::JoystickInvalid,
                matches!(js.enable, ButtonState::Error | ButtonState::NotAvailable)
                    || (semi_auto && js.boom_not_available),
            );
            invalid |= !js.feed.position.is_finite() || !js.boom.position.is_finite();
        }

        // Valve driver.
        let vd = &input.valve_driver;
        let vd_to = timeout_us(c.valve_status_period_ms, c.sensor_timeout_periods);
        f.set_if(Fault::ValveDriverTimeout, age_us(vd.last_rx_us) > vd_to);
        if vd.last_rx_us.is_some() {
            f.set_if(Fault::ValveDriverFault, vd.faulted);
        }

        // Plausibility, debounced both ways; NaN is invalid at once.
        let tol = c.plausibility_tolerance_rad;
        let n = c.plausibility_persistence_cycles;
        let r = input.plausibility_rad.as_array();
        // A NaN counts as beyond tolerance so the debounce never reads it as good.
        let masked = input.plausibility_masked;
        let mut bad = r.map(|d| !masked && (d.is_nan() || d.abs() > tol));
        // The arm's relative angle from the inclinometers is arm − boom, the tilt's piler −
        // arm: an error δ of the boom inclinometer reads +δ on the boom and −δ on the arm, one
        // of the arm inclinometer +δ on the arm and −δ on the tilt. Two neighbouring joints
        // off by opposite amounts that cancel are the lower one's inclinometer, and only its
        // fault is raised (DM1 names the sensor to check, not a second, healthy one).
        for j in 0..2 {
            if let (Some(&lo), Some(&hi)) = (r.get(j), r.get(j + 1))
                && bad.get(j) == Some(&true)
                && bad.get(j + 1) == Some(&true)
                && (lo + hi).abs() <= tol
                && let Some(upper) = bad.get_mut(j + 1)
            {
                *upper = false;
            }
        }
        for (((d, is_bad), deb), fault) in r
            .into_iter()
            .zip(bad)
            .zip(self.plausibility.each_mut())
            .zip(PLAUSIBILITY_FAULTS)
        {
            invalid |= !d.is_finite();
            f.set_if(fault, deb.update(is_bad, n));
        }

        // Controller report: NaN is always invalid; the flags count only when the previous
        // cycle let the controller drive, the tracking bounds only once aligned.
        let r = &input.controller;
        let (loop_errs, loop_max) = match r.loop_errors {
            LoopErrors::AngularRad(e) => (e, c.joint_error_max_rad),
            LoopErrors::ActuatorM(e) => (e, c.cylinder_error_max_m),
        };
        let loops = loop_errs.as_array();
        invalid |= !r.orientation_error_rad.is_finite() || loops.iter().any(|e| !e.is_finite());
        if self.mode.valves_enabled() {
            invalid |= r.non_finite;
            f.set_if(Fault::TargetUnreachable, r.unreachable);
            f.set_if(Fault::BranchPointAhead, r.branch_ahead);
            f.set_if(Fault::NearEndStop, r.near_end_stop);
            f.set_if(Fault::EngagementSetpointJump, r.engagement_refused);
        }
        if matches!(self.mode, Mode::Feed | Mode::SemiAuto) {
            f.set_if(
                Fault::TrackingError,
                loops.iter().any(|e| e.abs() > loop_max),
            );
            f.set_if(
                Fault::OrientationError,
                r.orientation_error_rad.abs() > c.orientation_error_max_rad,
            );
        }
        // A feed asked for and withheld in Feed (not aligned, settling, blocked by reach):
        // the controller's reason is in the log; beyond its time a fault. The time counts
        // net of half the time fed since: a stroke that pauses more than a third of its time
        // (θ lost against a boulder, realigned, lost again) reaches it too instead of creeping
        // on. (A withheld period's first cycle counts nothing, as when the time ran from it.)
        // Feed the controller took back (a paused stroke's setpoint pulled back to a pile
        // that did not follow) counts as withheld: a stroke that runs ahead of a refusing
        // pile, pauses and is taken back again and again has not fed.
        if self.mode == Mode::Feed {
            let dt_us = self.last_now_us.map_or(0, |t| now.saturating_sub(t));
            self.feed_withheld_us = match (r.feed_withheld, self.feed_was_withheld) {
                (true, true) => self.feed_withheld_us.saturating_add(dt_us),
                (true, false) => self.feed_withheld_us,
                (false, _) => self
                    .feed_withheld_us
                    .saturating_sub(dt_us / FED_TIME_CREDIT_DIVISOR),
            }
            .saturating_add(taken_back_us(r.feed_taken_back_s));
            self.feed_was_withheld = r.feed_withheld;
            f.set_if(
                Fault::FeedWithheld,
                self.feed_withheld_us as f64 * 1e-6 > c.feed_withheld_timeout_s,
            );
        } else {
            self.feed_withheld_us = 0;
            self.feed_was_withheld = false;
        }
        if self.mode == Mode::Align {
            let align_us = now.saturating_sub(self.align_start_us) as f64 * 1e-6;
            f.set_if(Fault::AlignTimeout, align_us > c.align_timeout_s);
            // A pile swinging through the alignment: stop driving the swing now, not at the
            // timeout (the operator lowers the toe onto the ground or steadies it).
            let swinging = self.swing.update(
                r.orientation_error_rad,
                c.align_swing_band_rad,
                now,
                usize::try_from(c.align_swing_reversals).unwrap_or(MAX_SWING_REVERSALS),
                c.align_swing_window_s,
            );
            f.set_if(Fault::AlignSwing, swinging);
        }

        // Bus and cycle health.
        let b = &input.bus;
        let went_down = b.down_events_total > self.bus_down_events;
        self.bus_down_events = b.down_events_total;
        f.set_if(Fault::BusDown, !b.up || went_down);
        f.set_if(Fault::BusOff, b.bus_off);
        f.set_if(Fault::BusErrorPassive, b.error_passive);
        // Error counters, each through its leaky bucket (allowed rate, burst).
        for (fault, bucket, total, rate_per_s, burst) in [
            (
                Fault::BusErrorRate,
                &mut self.bus_errors,
                b.error_frames_total,
                c.bus_errors_max_per_s,
                c.bus_errors_burst,
            ),
            (
                Fault::DecodeErrorRate,
                &mut self.decode_errors,
                b.decode_errors_total,
                c.decode_errors_max_per_s,
                c.decode_errors_burst,
            ),
            (
                Fault::CycleOverrun,
                &mut self.overruns,
                input.cycle_overruns_total,
                c.cycle_overruns_max_per_s,
                c.cycle_overruns_burst,
            ),
        ] {
            f.set_if(fault, bucket.update(total, dt_s, rate_per_s, burst));
        }

        invalid |= input.measurement_out_of_range;
        f.set_if(Fault::InvalidMeasurement, invalid);
        f.set_if(
            Fault::ValveCommandNotEncoded,
            input.valve_command_not_encoded,
        );
        f
    }

    /// Raises `fault` after this cycle's [`Supervisor::step`], for a condition only the
    /// control law sees in the cycle it sees it (a refused engagement): the fault becomes
    /// active (latched if it latches), the mode Fault, and `out` is rewritten so that this
    /// very cycle sends zero current and DM1 names the fault.
    pub fn raise_now(&mut self, fault: Fault, out: &mut SupervisorOutput) {
        if self.active.contains(fault) {
            return;
        }
        self.active.insert(fault);
        if fault.is_latching() {
            self.latched.insert(fault);
        }
        out.faults = self.active;
        out.faults_raised.insert(fault);
        out.faults_cleared.remove(fault);
        out.dm1 = self.active.most_severe();
        if self.mode != Mode::Fault {
            let from = out.mode_change.map_or(self.mode, |c| c.from);
            self.mode = Mode::Fault;
            out.mode_change = Some(ModeChange {
                from,
                to: Mode::Fault,
                cause: Cause::FaultDetected(fault),
            });
        }
        out.mode = Mode::Fault;
        out.valves_enabled = false;
        out.feed_rate_m_per_s = 0.0;
        out.boom_command = 0.0;
    }

    /// Runs one supervision cycle. Call once per control cycle, before the control law.
    pub fn step(&mut self, input: &SupervisorInput) -> SupervisorOutput {
        if self.start_us.is_none() {
            self.start_us = Some(input.now_us);
        }
        let mut present = self.detect(input);
        self.last_now_us = Some(input.now_us);

        let c = &self.config;
        let js = &input.joystick;
        let js_fresh = !present.contains(Fault::JoystickTimeout) && js.last_rx_us.is_some();
        let pressed = js_fresh && js.enable == ButtonState::Pressed;
        let released = js_fresh && js.enable == ButtonState::Released;
        let dz = c.lever_dead_zone;
        let is_neutral = |l: &LeverInput| l.neutral && l.position.abs() <= dz;
        let feed_neutral = is_neutral(&js.feed);
        let boom_neutral = is_neutral(&js.boom);
        let request = input.mode_request.unwrap_or(c.default_mode);

        // Engagement check: a press with a lever out of neutral is a (latching) fault.
        let idle = matches!(self.mode, Mode::Standby | Mode::Hold);
        let press_edge = pressed && self.armed;
        if idle && press_edge && !(feed_neutral && boom_neutral) {
            present.insert(Fault::NotNeutralAtEngagement);
            self.armed = false;
        }

        // Latching faults stay until their condition is gone and enable is released.
        self.latched = self
            .latched
            .union(present.intersection(FaultSet::latching()));
        if released {
            self.latched = self.latched.intersection(present);
        }
        let prev_active = self.active;
        self.active = present.union(self.latched);
        let raised = self.active.difference(prev_active);
        let cleared = prev_active.difference(self.active);

        if released {
            self.armed = true;
        }

        // The lever the running mode does not use.
        let foreign_lever_neutral = match self.target {
            EngageMode::Assisted => boom_neutral,
            EngageMode::SemiAuto => feed_neutral,
        };

        let from = self.mode;
        let next: Option<(Mode, Cause)> = if let Some(worst) = self.active.most_severe() {
            let cause = Cause::FaultDetected(raised.most_severe().unwrap_or(worst));
            (from != Mode::Fault).then_some((Mode::Fault, cause))
        } else {
            match from {
                Mode::Fault => released.then_some((Mode::Standby, Cause::FaultsCleared)),
                // A different mode is a fresh start, not a resumption of the held pile line.
                Mode::Hold if request != self.target => {
                    Some((Mode::Standby, Cause::ModeRequestChanged))
                }
                // Hold keeps the pile line for the resume window; then it is Standby.
                Mode::Hold if now_s_since(input.now_us, self.hold_start_us) > c.resume_window_s => {
                    Some((Mode::Standby, Cause::LineExpired))
                }
                // Levers are neutral here: otherwise a fault was raised above. From Hold the
                // stroke resumes on the kept line.
                Mode::Standby | Mode::Hold => (self.armed && pressed).then_some((
                    Mode::Align,
                    if from == Mode::Hold {
                        Cause::Resumed
                    } else {
                        Cause::Engaged
                    },
                )),
                Mode::Align | Mode::Feed | Mode::SemiAuto => {
                    if !pressed {
                        Some((Mode::Hold, Cause::EnableReleased))
                    } else if request != self.target {
                        Some((Mode::Hold, Cause::ModeRequestChanged))
                    } else if !foreign_lever_neutral {
                        Some((Mode::Hold, Cause::ManualOverride))
                    } else if from == Mode::Align && input.controller.aligned {
                        let to = match self.target {
                            EngageMode::Assisted => Mode::Feed,
                            EngageMode::SemiAuto => Mode::SemiAuto,
                        };
                        Some((to, Cause::Aligned))
                    } else {
                        None
                    }
                }
            }
        };

        let mut mode_change = None;
        if let Some((to, cause)) = next {
            if to == Mode::Hold {
                self.hold_start_us = input.now_us;
            }
            if to == Mode::Align {
                self.armed = false;
                self.align_start_us = input.now_us;
                self.swing = SwingDetector::default();
                self.target = request;
            }
            self.mode = to;
            mode_change = Some(ModeChange { from, to, cause });
        }
        if matches!(self.mode, Mode::Standby | Mode::Fault) {
            // Idle: the next engagement takes whatever is requested then.
            self.target = request;
        }

        let c = &self.config;
        let feed_rate_m_per_s = if self.mode == Mode::Feed {
            let u = lever_unit(js.feed.position, c.lever_dead_zone);
            let v = if u >= 0.0 {
                u * c.feed_rate_max_m_per_s
            } else {
                -u * c.feed_rate_min_m_per_s
            };
            v.clamp(c.feed_rate_min_m_per_s, c.feed_rate_max_m_per_s)
        } else {
            0.0
        };
        let boom_command = if self.mode == Mode::SemiAuto {
            lever_unit(js.boom.position, c.lever_dead_zone)
        } else {
            0.0
        };

        SupervisorOutput {
            mode: self.mode,
            target: self.target,
            valves_enabled: self.mode.valves_enabled(),
            feed_rate_m_per_s,
            boom_command,
            armed: self.armed,
            faults: self.active,
            dm1: self.active.most_severe(),
            mode_change,
            faults_raised: raised,
            faults_cleared: cleared,
            rate_buckets: RateBuckets {
                decode_errors: self.decode_errors.state(),
                bus_errors: self.bus_errors.state(),
                overruns: self.overruns.state(),
            },
        }
    }
}
