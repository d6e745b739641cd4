//! Hold-to-run supervision of commissioning motions on the live machine (issue 11's
//! `calibrate valves` and `calibrate linkage`, and `calibrate swing`): the sequence of valve
//! sections and directions to identify, sweep or pulse, run one [`ValveIdentification`],
//! [`Sweep`] or [`SwingTest`] at a time while the technician holds enable.
//!
//! Why here, pure: every rule that keeps the machine safe while a valve is stepped open is a
//! rule about plain values (enable, a fault, the cylinder's speed and length), and each one
//! must be testable without a bus or a clock. The daemon's node feeds [`Sequencer::step`] once
//! per cycle and sends what it returns.
//!
//! The rules, in the order they are checked each cycle:
//! - a fault (any supervisor fault, an invalid stroke sample) while a valve is stepped stops
//!   everything: zero current, the sequence is aborted and says why; a fault before or
//!   between directions (sensors not yet heard, say) only keeps the next one from starting;
//! - enable released: zero current in this cycle; the running direction is abandoned (its
//!   steps need an unbroken run) and starts again from its drift measurement on the next
//!   press;
//! - a cylinder faster than the speed limit (far beyond what a step near the dead band can
//!   give: a wrong valve, a wrong wire) aborts the sequence (in the swing test, while its
//!   pulse is on: after it, at zero current, the speed is the pile's free swing);
//! - a cylinder that comes within its end margin of an end stop stops that direction (failed,
//!   the next one follows), and a direction does not start without room for its whole travel;
//! - a task that needs a new posture (the tilt, with the pile hanging) waits for enable to be
//!   released and pressed again, so the technician has set the posture the prompt asked for.
//!
//! The first motion needs a fresh press: enable held when the sequence starts does nothing
//! until it has been released once; so does a direction stopped by a joystick that fell
//! silent.

use crate::flow_id::ChamberPressures;
use crate::linkage::{LinkageSample, Sweep, SweepConfig, SweepError};
use crate::swing_id::{SwingConfig, SwingError, SwingFit, SwingTest};
use crate::valve_id::{Direction, ValveFit, ValveIdConfig, ValveIdError, ValveIdentification};

/// What a task does with its valve section.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TaskKind {
    /// Identify the start current and gain (`calibrate valves`).
    Valve(ValveIdConfig),
    /// Sweep the joint slowly, recording angle against length (`calibrate linkage`).
    Sweep(SweepConfig),
    /// Pulse the valve once with the pile hanging and fit its swing (`calibrate swing`).
    Swing(SwingConfig),
}

impl TaskKind {
    /// The most the cylinder travels in the task, m (the room it needs, with the margin).
    #[must_use]
    pub fn travel_m(&self) -> f64 {
        match self {
            Self::Valve(c) => c.max_travel_m,
            Self::Sweep(c) => c.travel_m,
            Self::Swing(c) => c.max_travel_m,
        }
    }
}

/// What a finished task gives.
#[derive(Debug, Clone, Copy, PartialEq)]
// A valve fit carries its steps for the report (a few hundred bytes, made once per task).
#[allow(clippy::large_enum_variant)]
pub enum Outcome {
    /// A valve direction's fit.
    Valve(ValveFit),
    /// A sweep direction covered its travel, with this many samples
    /// ([`Sequencer::sweep_samples`] holds them).
    Swept {
        /// Samples recorded in the direction.
        samples: usize,
    },
    /// The swing test's fit ([`Sequencer::swing_samples`] holds θ after the pulse).
    Swing(SwingFit),
}

impl Outcome {
    /// The valve fit, for a valve task.
    #[must_use]
    pub fn valve_fit(&self) -> Option<ValveFit> {
        match self {
            Self::Valve(f) => Some(*f),
            Self::Swept { .. } | Self::Swing(_) => None,
        }
    }

    /// The swing fit, for a swing task.
    #[must_use]
    pub fn swing_fit(&self) -> Option<SwingFit> {
        match self {
            Self::Swing(f) => Some(*f),
            Self::Valve(_) | Self::Swept { .. } => None,
        }
    }
}

/// The motion a running task is in (boxed in the phase, so its size does not matter).
#[derive(Debug, Clone, PartialEq)]
#[allow(clippy::large_enum_variant)]
enum Procedure {
    Valve(ValveIdentification),
    Sweep(Sweep),
    Swing(SwingTest),
}

/// One valve section in one direction, with the identification's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Task {
    /// Valve channel: 0 boom, 1 arm, 2 tilt.
    pub valve: usize,
    /// Direction identified or swept.
    pub direction: Direction,
    /// What the task does, with its settings.
    pub kind: TaskKind,
    /// The task needs another posture than the one before (the technician is prompted and
    /// must release and press enable again).
    pub new_posture: bool,
}

/// Where each cylinder's end stops are, and the motion bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Guards {
    /// Per valve channel: (fully retracted, fully extended) pin-to-pin length, m.
    pub range_m: [(f64, f64); 3],
    /// Per valve channel: distance from an end stop never entered, m.
    pub end_margin_m: [f64; 3],
    /// Largest cylinder speed while a valve is identified, m/s (magnitude).
    pub max_speed_m_per_s: f64,
}

/// One cycle's inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Input {
    /// The hold-to-run enable button: `Some(true)` held, `Some(false)` released, `None` not
    /// known (no fresh joystick frame, the address not ours): never a press, never a
    /// release, and a running direction stops as on a release.
    pub enable: Option<bool>,
    /// The supervisor reports a fault (by name, for the abort message).
    pub fault: Option<&'static str>,
    /// Per valve channel: the cylinder's speed (m/s, + extends) and length (m), `None` when
    /// the stroke sample is missing, stale or not finite.
    pub strokes: [Option<(f64, f64)>; 3],
    /// Per joint (boom, arm, tilt): the relative joint angle from the inclinometers, rad,
    /// `None` when one of them is missing, stale or not finite (a sweep records nothing).
    pub angles_rad: [Option<f64>; 3],
    /// Per valve channel: the cylinder's chamber pressures, `None` when the channel has no
    /// transmitters or the sample is missing, stale or bad (the flow gain then is not
    /// identified; the start current is).
    pub pressures: [Option<ChamberPressures>; 3],
    /// Time since the previous cycle, s.
    pub dt_s: f64,
}

/// Why a direction was not identified or swept.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum TaskError {
    /// The identification itself stopped without a fit.
    #[error("{0}")]
    Identification(ValveIdError),
    /// The sweep stopped without its travel.
    #[error("{0}")]
    Sweep(SweepError),
    /// The swing test gave no fit.
    #[error("{0}")]
    Swing(SwingError),
    /// The cylinder was too near the end stop it would move towards.
    #[error(
        "{room_mm:.0} mm from the end stop, {needed_mm:.0} mm needed: move the cylinder away from it and run again"
    )]
    NoRoom {
        /// Room left, mm.
        room_mm: f64,
        /// Travel plus end margin, mm.
        needed_mm: f64,
    },
    /// The cylinder came within the end margin during the steps.
    #[error("stopped {margin_mm:.0} mm before the end stop")]
    EndStop {
        /// The end margin, mm.
        margin_mm: f64,
    },
    /// Not run: not asked for, or the sequence stopped before it.
    #[error("not run (not asked for, or the sequence stopped before it)")]
    NotRun,
}

/// Why the whole sequence stopped early.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum Abort {
    /// A supervisor fault.
    #[error("fault {0}")]
    Fault(&'static str),
    /// The stroke sensor of the cylinder moved is missing, stale or not finite.
    #[error("the stroke sensor of valve {valve} is missing, stale or not finite")]
    StrokeInvalid {
        /// Valve channel.
        valve: usize,
    },
    /// A cylinder moved faster than the limit.
    #[error(
        "cylinder of valve {valve} moved at {speed_mm_per_s:.0} mm/s, beyond the {limit_mm_per_s:.0} mm/s limit: check the valve's wiring and polarity"
    )]
    Overspeed {
        /// Valve channel.
        valve: usize,
        /// Speed seen, mm/s.
        speed_mm_per_s: f64,
        /// The limit, mm/s.
        limit_mm_per_s: f64,
    },
}

/// What happened in a cycle, for the terminal and the log (at most one per cycle).
#[derive(Debug, Clone, Copy, PartialEq)]
// The finished task's fit rides along (a few hundred bytes, at most one event per cycle).
#[allow(clippy::large_enum_variant)]
pub enum Event {
    /// Task `index` waits for enable (released first if `release_first`).
    Waiting {
        /// Task index.
        index: usize,
        /// Enable must be released before the press counts.
        release_first: bool,
    },
    /// Task `index` started (its drift measurement).
    Started {
        /// Task index.
        index: usize,
    },
    /// Task `index` holds a new step, mA (magnitude).
    Step {
        /// Task index.
        index: usize,
        /// The step, mA.
        current_ma: f64,
    },
    /// Enable was released during task `index`: zero current; it starts again on a press.
    Released {
        /// Task index.
        index: usize,
    },
    /// Task `index` finished, with its fit or why not.
    Finished {
        /// Task index.
        index: usize,
        /// The fit, or why not.
        result: Result<Outcome, TaskError>,
    },
    /// A fault keeps the next direction from starting (`None`: it has cleared).
    Blocked(Option<&'static str>),
    /// The sequence stopped early.
    Aborted(Abort),
    /// Every task has its result.
    Done,
}

/// One cycle's output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Output {
    /// Coil current per valve channel, mA (signed, + extends); zero but for the valve under
    /// identification.
    pub current_ma: [f64; 3],
    /// What happened in this cycle.
    pub event: Option<Event>,
}

#[derive(Debug, Clone, PartialEq)]
enum Phase {
    /// Waiting for enable to be released (a fresh press starts the task).
    WaitRelease,
    /// Waiting for a press.
    WaitPress,
    /// Identifying task `index`.
    Running(Box<Procedure>, Option<f64>),
    /// Finished or aborted.
    Over,
}

/// The whole `calibrate valves` sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct Sequencer {
    tasks: Vec<Task>,
    guards: Guards,
    index: usize,
    phase: Phase,
    results: Vec<Result<Outcome, TaskError>>,
    swept: [Vec<LinkageSample>; 3],
    /// θ after the pulse of the last swing test that finished: (s since the pulse, rad).
    swung: Vec<(f64, f64)>,
    /// Per valve channel: the cylinder length its first sweep started at, m.
    sweep_start_m: [Option<f64>; 3],
    abort: Option<Abort>,
    announced: bool,
    blocked: Option<&'static str>,
}

impl Sequencer {
    /// A sequence of `tasks` under `guards`; nothing moves until enable is pressed afresh.
    #[must_use]
    pub fn new(tasks: Vec<Task>, guards: Guards) -> Self {
        let results = vec![Err(TaskError::NotRun); tasks.len()];
        Self {
            tasks,
            guards,
            index: 0,
            phase: Phase::WaitRelease,
            results,
            swept: [Vec::new(), Vec::new(), Vec::new()],
            swung: Vec::new(),
            sweep_start_m: [None; 3],
            abort: None,
            announced: false,
            blocked: None,
        }
    }

    /// The tasks, in order.
    #[must_use]
    pub fn tasks(&self) -> &[Task] {
        &self.tasks
    }

    /// Each task's result so far (`NotRun` for those not reached).
    pub fn results(&self) -> &[Result<Outcome, TaskError>] {
        &self.results
    }

    /// The samples the sweeps of valve channel `valve` recorded, both directions, every
    /// press (a sweep released midway keeps what it recorded).
    #[must_use]
    pub fn sweep_samples(&self, valve: usize) -> &[LinkageSample] {
        self.swept.get(valve).map_or(&[], Vec::as_slice)
    }

    /// θ after the pulse of the last swing test that finished (time since the pulse, s;
    /// θ, rad): the record its fit was made from.
    #[must_use]
    pub fn swing_samples(&self) -> &[(f64, f64)] {
        &self.swung
    }

    /// Why the sequence stopped early, if it did.
    #[must_use]
    pub fn aborted(&self) -> Option<Abort> {
        self.abort
    }

    /// Every task has its result, or the sequence was aborted.
    #[must_use]
    pub fn is_over(&self) -> bool {
        self.phase == Phase::Over
    }

    /// Stops the sequence from outside (the daemon's shutdown): zero current from now on.
    pub fn abort(&mut self, why: Abort) {
        if self.phase != Phase::Over {
            self.abort = Some(why);
            self.phase = Phase::Over;
        }
    }

    /// One cycle. Returns the currents to command (all zero unless a step is held with
    /// enable pressed and nothing wrong) and what happened.
    pub fn step(&mut self, input: &Input) -> Output {
        let zero = |event| Output {
            current_ma: [0.0; 3],
            event,
        };
        if self.phase == Phase::Over {
            return zero(None);
        }
        let running = matches!(self.phase, Phase::Running(..));
        match input.fault {
            Some(name) if running => return zero(Some(self.stop(Abort::Fault(name)))),
            Some(name) => {
                // Nothing moves: the next direction waits for the fault to clear.
                let changed = self.blocked != Some(name);
                self.blocked = Some(name);
                return zero(changed.then_some(Event::Blocked(Some(name))));
            }
            None if self.blocked.take().is_some() => return zero(Some(Event::Blocked(None))),
            None => {}
        }
        let Some(task) = self.tasks.get(self.index).copied() else {
            self.phase = Phase::Over;
            return zero(Some(Event::Done));
        };
        let index = self.index;
        match self.phase {
            Phase::WaitRelease => match input.enable {
                Some(false) => {
                    self.phase = Phase::WaitPress;
                    self.announced = true;
                    zero(Some(Event::Waiting {
                        index,
                        release_first: false,
                    }))
                }
                Some(true) if !self.announced => {
                    self.announced = true;
                    zero(Some(Event::Waiting {
                        index,
                        release_first: true,
                    }))
                }
                // Held and said so, or not known yet (no joystick frame): wait.
                _ => zero(None),
            },
            Phase::WaitPress => {
                if input.enable != Some(true) {
                    return zero(None);
                }
                let Some((_, length_m)) = input.strokes.get(task.valve).copied().flatten() else {
                    return zero(Some(self.stop(Abort::StrokeInvalid { valve: task.valve })));
                };
                let room_m = self.room_m(task, length_m);
                let margin_m = self.margin_m(task.valve);
                let kind = match task.kind {
                    // A sweep goes as far as it may, up to its travel, and stops a margin's
                    // width short of the end margin (its speed loop may overshoot a little).
                    TaskKind::Sweep(mut c) => {
                        let first = self.sweep_start_m.get_mut(task.valve);
                        let start_m = first.map(|s| *s.get_or_insert(length_m));
                        if c.to_start
                            && let Some(start_m) = start_m
                        {
                            c.travel_m = (start_m - length_m) * task.direction.sign();
                        }
                        c.travel_m = c.travel_m.min(room_m - 2.0 * margin_m).max(c.min_travel_m);
                        TaskKind::Sweep(c)
                    }
                    other @ (TaskKind::Valve(_) | TaskKind::Swing(_)) => other,
                };
                let needed_m = kind.travel_m() + margin_m;
                if room_m < needed_m {
                    return zero(Some(self.finish(
                        index,
                        Err(TaskError::NoRoom {
                            room_mm: room_m * 1e3,
                            needed_mm: needed_m * 1e3,
                        }),
                    )));
                }
                let procedure = match kind {
                    TaskKind::Valve(cfg) => {
                        Procedure::Valve(ValveIdentification::new(cfg, task.direction))
                    }
                    TaskKind::Sweep(cfg) => Procedure::Sweep(Sweep::new(cfg, task.direction)),
                    TaskKind::Swing(cfg) => Procedure::Swing(SwingTest::new(cfg, task.direction)),
                };
                self.phase = Phase::Running(Box::new(procedure), None);
                zero(Some(Event::Started { index }))
            }
            Phase::Running(..) => self.run_step(index, task, input),
            Phase::Over => zero(None),
        }
    }

    /// One cycle of a running identification, after the checks that stop it.
    fn run_step(&mut self, index: usize, task: Task, input: &Input) -> Output {
        let zero = |event| Output {
            current_ma: [0.0; 3],
            event,
        };
        match input.enable {
            Some(true) => {}
            Some(false) => {
                self.keep_samples();
                self.phase = Phase::WaitPress;
                return zero(Some(Event::Released { index }));
            }
            None => {
                self.keep_samples();
                self.phase = Phase::WaitRelease;
                self.announced = false;
                return zero(Some(Event::Released { index }));
            }
        }
        let Some((speed_m_per_s, length_m)) = input.strokes.get(task.valve).copied().flatten()
        else {
            return zero(Some(self.stop(Abort::StrokeInvalid { valve: task.valve })));
        };
        // A NaN speed never gets here (the node passes finite samples only); a NaN limit
        // would stop everything. The swing test is bounded while its pulse is on: at zero
        // current after it the cylinder's speed is the pile's own swing, which the bound
        // is not for (nothing commanded moves it).
        let swinging_free = matches!(&self.phase, Phase::Running(p, _)
            if matches!(p.as_ref(), Procedure::Swing(t) if !t.pulsing()));
        let within = swinging_free || speed_m_per_s.abs() <= self.guards.max_speed_m_per_s;
        if !within {
            return zero(Some(self.stop(Abort::Overspeed {
                valve: task.valve,
                speed_mm_per_s: speed_m_per_s * 1e3,
                limit_mm_per_s: self.guards.max_speed_m_per_s * 1e3,
            })));
        }
        let margin_m = self.margin_m(task.valve);
        if self.room_m(task, length_m) < margin_m {
            return zero(Some(self.finish(
                index,
                Err(TaskError::EndStop {
                    margin_mm: margin_m * 1e3,
                }),
            )));
        }
        let Phase::Running(procedure, last_step) = &mut self.phase else {
            return zero(None);
        };
        let (current_ma, step, result) = match procedure.as_mut() {
            Procedure::Valve(id) => {
                let pressures = input.pressures.get(task.valve).copied().flatten();
                let current_ma = id.step(speed_m_per_s, length_m, pressures, input.dt_s);
                let result = id
                    .result()
                    .map(|r| r.map(Outcome::Valve).map_err(TaskError::Identification));
                (current_ma, id.step_ma(), result)
            }
            Procedure::Sweep(sweep) => {
                let phi_rad = input.angles_rad.get(task.valve).copied().flatten();
                let current_ma = sweep.step(speed_m_per_s, length_m, phi_rad, input.dt_s);
                let samples = sweep.samples().len();
                let result = sweep.result().map(|r| {
                    r.map(|()| Outcome::Swept { samples })
                        .map_err(TaskError::Sweep)
                });
                // The sweep's current moves with its speed loop: no steps to announce.
                (current_ma, None, result)
            }
            Procedure::Swing(test) => {
                // θ is the sum of the relative angles (boom, arm, tilt): the pile's own
                // inclinometer, heard only with the ones it is taken relative to.
                let theta_rad = input
                    .angles_rad
                    .iter()
                    .try_fold(0.0, |sum, a| a.map(|a| sum + a));
                let current_ma = test.step(theta_rad, speed_m_per_s, input.dt_s);
                let result = test
                    .result()
                    .map(|r| r.map(Outcome::Swing).map_err(TaskError::Swing));
                // The pulse is announced as a step (the ramp before it is not).
                let step = test.held_ma();
                (current_ma, step, result)
            }
        };
        let event = (step != *last_step)
            .then_some(step)
            .flatten()
            .map(|current_ma| Event::Step { index, current_ma });
        *last_step = step;
        if let Some(result) = result {
            return zero(Some(self.finish(index, result)));
        }
        let mut out = [0.0; 3];
        if let Some(slot) = out.get_mut(task.valve)
            && current_ma.is_finite()
        {
            *slot = current_ma;
        }
        Output {
            current_ma: out,
            event,
        }
    }

    /// Moves a running sweep's samples to its valve's record (on a finish or a release).
    fn keep_samples(&mut self) {
        let valve = self.tasks.get(self.index).map(|t| t.valve);
        if let (Phase::Running(procedure, _), Some(valve)) = (&mut self.phase, valve)
            && let Procedure::Sweep(sweep) = procedure.as_mut()
            && let Some(record) = self.swept.get_mut(valve)
        {
            record.extend(sweep.take_samples());
        }
    }

    /// Room from the cylinder's length to the end stop the task moves towards, m.
    fn room_m(&self, task: Task, length_m: f64) -> f64 {
        let (lo, hi) = self
            .guards
            .range_m
            .get(task.valve)
            .copied()
            .unwrap_or((f64::NAN, f64::NAN));
        let room = match task.direction {
            Direction::Extend => hi - length_m,
            Direction::Retract => length_m - lo,
        };
        // A NaN length or range leaves no room.
        if room.is_finite() {
            room
        } else {
            f64::NEG_INFINITY
        }
    }

    fn margin_m(&self, valve: usize) -> f64 {
        self.guards.end_margin_m.get(valve).copied().unwrap_or(0.0)
    }

    fn finish(&mut self, index: usize, result: Result<Outcome, TaskError>) -> Event {
        self.keep_samples();
        if let Phase::Running(procedure, _) = &self.phase
            && let Procedure::Swing(test) = procedure.as_ref()
        {
            self.swung = test.samples().to_vec();
        }
        if let Some(slot) = self.results.get_mut(index) {
            *slot = result;
        }
        self.index += 1;
        match self.tasks.get(self.index) {
            None => self.phase = Phase::Over,
            Some(next) if next.new_posture => {
                self.phase = Phase::WaitRelease;
                self.announced = false;
            }
            // Same posture: the next direction starts while enable stays held (its drift
            // measurement at zero current comes first).
            Some(_) => self.phase = Phase::WaitPress,
        }
        Event::Finished { index, result }
    }

    fn stop(&mut self, why: Abort) -> Event {
        self.abort = Some(why);
        self.phase = Phase::Over;
        Event::Aborted(why)
    }
}

#[cfg(test)]
// Zero current is exactly zero: the comparisons are meant to be exact.
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    /// A cylinder that moves at `gain` per mA beyond `start_ma` (signed current, integrating
    /// its length).
    struct Cylinder {
        length_m: f64,
        speed_m_per_s: f64,
        start_ma: f64,
        gain: f64,
    }

    impl Cylinder {
        fn new(length_m: f64) -> Self {
            Self {
                length_m,
                speed_m_per_s: 0.0,
                start_ma: 400.0,
                gain: 1e-4,
            }
        }
        fn advance(&mut self, current_ma: f64, dt_s: f64) {
            let beyond = (current_ma.abs() - self.start_ma).max(0.0);
            self.speed_m_per_s = current_ma.signum() * beyond * self.gain;
            self.length_m += self.speed_m_per_s * dt_s;
        }
    }

    fn guards() -> Guards {
        Guards {
            range_m: [(1.0, 2.6); 3],
            end_margin_m: [0.05; 3],
            max_speed_m_per_s: 0.05,
        }
    }

    fn task(valve: usize, direction: Direction, new_posture: bool) -> Task {
        Task {
            valve,
            direction,
            kind: TaskKind::Valve(ValveIdConfig::around(400.0)),
            new_posture,
        }
    }

    fn input(enable: bool, cyl: &Cylinder) -> Input {
        let s = Some((cyl.speed_m_per_s, cyl.length_m));
        Input {
            enable: Some(enable),
            fault: None,
            strokes: [s, s, s],
            angles_rad: [Some(cyl.length_m - 2.0); 3],
            pressures: [None; 3],
            dt_s: 0.01,
        }
    }

    /// Runs `seq` on one cylinder with enable from `enable(cycle)`, returns the outputs.
    fn run(
        seq: &mut Sequencer,
        cyl: &mut Cylinder,
        cycles: usize,
        enable: impl Fn(usize) -> bool,
    ) -> Vec<Output> {
        (0..cycles)
            .map(|k| {
                let out = seq.step(&input(enable(k), cyl));
                cyl.advance(out.current_ma.iter().sum(), 0.01);
                out
            })
            .collect()
    }

    #[test]
    fn a_held_enable_at_start_moves_nothing_until_it_is_pressed_afresh() {
        let mut seq = Sequencer::new(vec![task(0, Direction::Extend, false)], guards());
        let mut cyl = Cylinder::new(1.8);
        let outs = run(&mut seq, &mut cyl, 500, |_| true);
        assert!(outs.iter().all(|o| o.current_ma == [0.0; 3]));
        assert_eq!(
            outs.first().and_then(|o| o.event),
            Some(Event::Waiting {
                index: 0,
                release_first: true
            })
        );
        // Released, then pressed: it runs and identifies the start current.
        let outs = run(&mut seq, &mut cyl, 20_000, |k| k > 0);
        assert!(outs.iter().any(|o| o.current_ma[0] > 0.0));
        assert!(seq.is_over());
        let fit = seq
            .results()
            .first()
            .copied()
            .map(|r| r.map(|o| o.valve_fit().map(|f| f.start_current_ma)));
        let Some(Ok(Some(start))) = fit else {
            panic!("no fit: {fit:?}");
        };
        assert!((start - 400.0).abs() < 4.0, "start current {start}");
    }

    #[test]
    fn releasing_enable_mid_step_zeroes_the_current_in_that_cycle_and_restarts_the_direction() {
        let mut seq = Sequencer::new(vec![task(1, Direction::Retract, false)], guards());
        let mut cyl = Cylinder::new(1.8);
        // Released at first, pressed from cycle 1; the steps start after the 1.6 s drift.
        let outs = run(&mut seq, &mut cyl, 300, |k| k > 0);
        let Some(last) = outs.last() else {
            panic!("no output")
        };
        assert!(last.current_ma[1] < -200.0, "a step is held: {last:?}");
        let out = seq.step(&input(false, &cyl));
        assert_eq!(out.current_ma, [0.0; 3]);
        assert_eq!(out.event, Some(Event::Released { index: 0 }));
        // Pressed again: the drift measurement first (zero current), then steps again.
        let outs = run(&mut seq, &mut cyl, 150, |_| true);
        assert_eq!(
            outs.first().and_then(|o| o.event),
            Some(Event::Started { index: 0 })
        );
        assert!(outs.iter().all(|o| o.current_ma == [0.0; 3]));
    }

    #[test]
    fn a_fault_before_the_first_press_only_blocks_the_start() {
        let mut seq = Sequencer::new(vec![task(0, Direction::Extend, false)], guards());
        let mut cyl = Cylinder::new(1.8);
        let mut i = input(true, &cyl);
        i.fault = Some("boom_stroke_timeout");
        assert_eq!(
            seq.step(&i).event,
            Some(Event::Blocked(Some("boom_stroke_timeout")))
        );
        i.enable = Some(false);
        assert_eq!(seq.step(&i).event, None, "said once");
        // A press while the fault stands does not start it.
        i.enable = Some(true);
        assert_eq!(seq.step(&i).current_ma, [0.0; 3]);
        assert!(!seq.is_over());
        assert_eq!(
            seq.step(&input(false, &cyl)).event,
            Some(Event::Blocked(None))
        );
        run(&mut seq, &mut cyl, 20_000, |k| k > 0);
        assert!(matches!(seq.results().first(), Some(Ok(_))));
    }

    #[test]
    fn an_unknown_enable_is_never_a_press_and_stops_a_direction_until_a_fresh_press() {
        let mut seq = Sequencer::new(vec![task(0, Direction::Extend, false)], guards());
        let mut cyl = Cylinder::new(1.8);
        let mut i = input(true, &cyl);
        // Unknown, then held: no release was ever seen, so nothing starts.
        i.enable = None;
        seq.step(&i);
        for _ in 0..300 {
            assert_eq!(seq.step(&input(true, &cyl)).current_ma, [0.0; 3]);
        }
        // Released, pressed, stepping; the joystick falls silent: zero, and held again
        // afterwards starts nothing without a release first.
        run(&mut seq, &mut cyl, 300, |k| k > 0);
        i = input(true, &cyl);
        i.enable = None;
        let out = seq.step(&i);
        assert_eq!(out.current_ma, [0.0; 3]);
        assert_eq!(out.event, Some(Event::Released { index: 0 }));
        let outs = run(&mut seq, &mut cyl, 300, |_| true);
        assert!(outs.iter().all(|o| o.current_ma == [0.0; 3]));
    }

    #[test]
    fn a_fault_aborts_with_zero_current_and_names_it() {
        let mut seq = Sequencer::new(
            vec![
                task(0, Direction::Extend, false),
                task(1, Direction::Extend, false),
            ],
            guards(),
        );
        let mut cyl = Cylinder::new(1.8);
        run(&mut seq, &mut cyl, 300, |k| k > 0);
        let mut i = input(true, &cyl);
        i.fault = Some("boom_stroke_timeout");
        let out = seq.step(&i);
        assert_eq!(out.current_ma, [0.0; 3]);
        assert_eq!(
            out.event,
            Some(Event::Aborted(Abort::Fault("boom_stroke_timeout")))
        );
        assert!(seq.is_over());
        assert_eq!(seq.results(), &[Err(TaskError::NotRun); 2]);
        // Nothing moves again, whatever enable does.
        let outs = run(&mut seq, &mut cyl, 300, |k| k % 2 == 0);
        assert!(outs.iter().all(|o| o.current_ma == [0.0; 3]));
    }

    #[test]
    fn a_missing_stroke_sample_or_an_overspeed_aborts() {
        let mut seq = Sequencer::new(vec![task(0, Direction::Extend, false)], guards());
        let mut cyl = Cylinder::new(1.8);
        run(&mut seq, &mut cyl, 300, |k| k > 0);
        let mut i = input(true, &cyl);
        i.strokes[0] = None;
        assert_eq!(
            seq.step(&i).event,
            Some(Event::Aborted(Abort::StrokeInvalid { valve: 0 }))
        );

        let mut seq = Sequencer::new(vec![task(0, Direction::Extend, false)], guards());
        let mut cyl = Cylinder::new(1.8);
        // A valve far more open than the data sheet says: it starts below the first step and
        // gives 2 mm/s per mA beyond its start.
        cyl.start_ma = 250.0;
        cyl.gain = 2e-3;
        let outs = run(&mut seq, &mut cyl, 3000, |k| k > 0);
        let aborted = outs.iter().find_map(|o| match o.event {
            Some(Event::Aborted(a)) => Some(a),
            _ => None,
        });
        assert!(
            matches!(aborted, Some(Abort::Overspeed { valve: 0, .. })),
            "{aborted:?}"
        );
        assert!(
            outs.iter()
                .skip_while(|o| o.event.is_none_or(|e| !matches!(e, Event::Aborted(_))))
                .all(|o| o.current_ma == [0.0; 3])
        );
    }

    #[test]
    fn a_direction_without_room_for_its_travel_does_not_start_and_the_next_one_follows() {
        let mut seq = Sequencer::new(
            vec![
                task(0, Direction::Extend, false),
                task(0, Direction::Retract, false),
            ],
            guards(),
        );
        // 60 mm from the extended end stop: 40 mm travel + 50 mm margin do not fit.
        let mut cyl = Cylinder::new(2.54);
        let outs = run(&mut seq, &mut cyl, 20_000, |k| k > 0);
        assert!(
            outs.iter().all(|o| o.current_ma[0] <= 0.0),
            "never extended"
        );
        assert!(matches!(
            seq.results().first(),
            Some(Err(TaskError::NoRoom { .. }))
        ));
        assert!(
            matches!(seq.results().get(1), Some(Ok(_))),
            "{:?}",
            seq.results()
        );
    }

    #[test]
    fn a_new_posture_waits_for_a_fresh_press() {
        let mut seq = Sequencer::new(
            vec![
                task(0, Direction::Extend, false),
                task(2, Direction::Extend, true),
            ],
            guards(),
        );
        let mut cyl = Cylinder::new(1.8);
        // Held throughout after the first press: the first task finishes, the second waits.
        let outs = run(&mut seq, &mut cyl, 20_000, |k| k > 0);
        assert!(matches!(seq.results().first(), Some(Ok(_))));
        assert!(outs.iter().all(|o| o.current_ma[2] == 0.0));
        assert!(outs.iter().any(|o| o.event
            == Some(Event::Waiting {
                index: 1,
                release_first: true
            })));
        assert!(!seq.is_over());
        // Released and pressed again: the tilt is identified.
        run(&mut seq, &mut cyl, 20_000, |k| k > 0);
        assert!(
            matches!(seq.results().get(1), Some(Ok(_))),
            "{:?}",
            seq.results()
        );
        assert!(seq.is_over());
    }

    #[test]
    fn a_sweep_records_both_directions_and_keeps_what_a_release_interrupted() {
        let sweep = |direction| Task {
            valve: 0,
            direction,
            kind: TaskKind::Sweep(SweepConfig::around(400.0, 0.1)),
            new_posture: false,
        };
        let mut seq = Sequencer::new(
            vec![sweep(Direction::Extend), sweep(Direction::Retract)],
            guards(),
        );
        let mut cyl = Cylinder::new(2.3);
        seq.step(&input(false, &cyl));
        let mut released_at = None;
        for k in 0..6000 {
            // A release for 0.5 s, 3 s into the first direction.
            let enable = !(300..350).contains(&k);
            let out = seq.step(&input(enable, &cyl));
            if !enable {
                assert_eq!(out.current_ma, [0.0; 3], "released: zero at once");
                released_at.get_or_insert(seq.sweep_samples(0).len());
            }
            cyl.advance(out.current_ma[0], 0.01);
            if seq.is_over() {
                break;
            }
        }
        assert!(seq.is_over() && seq.aborted().is_none());
        assert!(
            seq.results()
                .iter()
                .all(|r| matches!(r, Ok(Outcome::Swept { samples }) if *samples > 100)),
            "{:?}",
            seq.results()
        );
        // What the interrupted press recorded stays, and the lengths span both directions.
        assert!(released_at.is_some_and(|n| n > 100), "{released_at:?}");
        let z: Vec<f64> = seq.sweep_samples(0).iter().map(|x| x.z_m).collect();
        let hi = z.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b));
        assert!(
            hi > 2.39 && (cyl.length_m - 2.3).abs() < 0.05,
            "{hi} {}",
            cyl.length_m
        );
        assert!(seq.sweep_samples(1).is_empty());
    }

    /// One swing task on the tilt, and inputs with θ from `theta_rad` and the tilt's speed.
    fn swing_input(enable: bool, speed_m_per_s: f64, theta_rad: f64) -> Input {
        let s = Some((speed_m_per_s, 1.8));
        Input {
            enable: Some(enable),
            fault: None,
            strokes: [s, s, s],
            angles_rad: [Some(0.0), Some(0.0), Some(theta_rad)],
            pressures: [None; 3],
            dt_s: 0.01,
        }
    }

    #[test]
    fn the_swing_test_is_speed_bounded_while_its_current_is_on_and_not_in_the_free_swing() {
        let swing_task = Task {
            valve: 2,
            direction: Direction::Extend,
            kind: TaskKind::Swing(SwingConfig::around(400.0)),
            new_posture: false,
        };
        // A cylinder that runs away as soon as the ramp starts: aborted, zero current.
        let mut seq = Sequencer::new(vec![swing_task], guards());
        seq.step(&swing_input(false, 0.0, 0.0));
        let mut speed = 0.0;
        let mut aborted = None;
        for _ in 0..500 {
            let out = seq.step(&swing_input(true, speed, 0.0));
            if out.current_ma[2] != 0.0 {
                speed = 0.08;
            }
            if let Some(Event::Aborted(why)) = out.event {
                assert_eq!(out.current_ma, [0.0; 3]);
                aborted = Some(why);
                break;
            }
        }
        assert!(
            matches!(aborted, Some(Abort::Overspeed { valve: 2, .. })),
            "{aborted:?}"
        );
        // A pulse within the bound, then a free swing faster than it: the test finishes.
        let mut seq = Sequencer::new(vec![swing_task], guards());
        seq.step(&swing_input(false, 0.0, 0.0));
        let (mut current, mut pulse_end) = (0.0_f64, None::<usize>);
        for k in 0..3000 {
            let (speed, theta) = match pulse_end {
                None => ((current.abs() - 400.0).max(0.0) * 1e-3, 0.0),
                Some(end) => {
                    #[allow(clippy::cast_precision_loss)]
                    let t = (k - end) as f64 * 0.01;
                    let w = 2.0 * std::f64::consts::PI / 0.42;
                    // ±0.3° at 2.4 Hz: the cylinder swings at some 80 mm/s.
                    (
                        0.08 * (w * t).cos(),
                        0.3_f64.to_radians() * (-0.15 * t).exp() * (w * t).sin(),
                    )
                }
            };
            let out = seq.step(&swing_input(true, speed, theta));
            if current != 0.0 && out.current_ma[2] == 0.0 && pulse_end.is_none() {
                pulse_end = Some(k);
            }
            current = out.current_ma[2];
            if seq.is_over() {
                break;
            }
        }
        assert_eq!(seq.aborted(), None);
        let fit = seq
            .results()
            .first()
            .and_then(|r| r.as_ref().ok())
            .and_then(Outcome::swing_fit);
        assert!(
            fit.is_some_and(|f| (f.period_s - 0.42).abs() < 0.01),
            "{:?}",
            seq.results()
        );
        assert!(!seq.swing_samples().is_empty());
    }
}
