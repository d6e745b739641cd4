//! The plant's clock loops around [`PlantNode`] on any [`Bus`].
//!
//! - [`Clock::LockStep`]: each cycle the plant sends its frames (SimSync last), waits for the
//!   daemon's valve command of that cycle (at most `command_timeout` of wall-clock time),
//!   then advances simulated time by exactly one period. The result depends only on the
//!   inputs, never on how fast the machine is: identical inputs give bit-identical traces
//!   and frames. A dead daemon only slows the loop down: the valve driver still times out
//!   after 50 ms of *simulated* time and zeroes its currents.
//! - [`Clock::RealTime`]: a tokio interval of one period; each tick advances one period and
//!   sends the frames due; frames are received between ticks. For a daemon on its own timer
//!   (the machine's situation, with its jitter).
//!
//! Received frames are handed to the node in arrival order. Neither loop spins: they wait on
//! the bus, the timer or the timeout.

use std::future::Future;
use std::pin::pin;
use std::time::Duration;

use serde::{Deserialize, Serialize};
use tokio::time::{Instant, MissedTickBehavior};

use super::PlantError;
use super::node::{PlantFrameEvent, PlantNode};
use super::trace::TraceRecord;
use sheetpiler_bus::{Bus, BusError};
use sheetpiler_can::Frame;

/// How simulated time advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
pub enum Clock {
    /// One period per period of wall-clock time.
    RealTime,
    /// One period per answered (or timed-out) cycle.
    LockStep {
        /// Longest wall-clock wait for the daemon's valve command of a cycle.
        command_timeout: Duration,
    },
}

/// Options of [`run`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantRunOptions {
    /// The clock.
    pub clock: Clock,
    /// Stop after this much simulated time (`None`: run until shutdown).
    pub duration_s: Option<f64>,
}

/// Why the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlantStopReason {
    /// `duration_s` of simulated time elapsed, or the operator finished.
    Duration,
    /// The shutdown future resolved (signal, or the caller ended the run).
    Shutdown,
}

/// What a run did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantRunSummary {
    /// Why it ended.
    pub stop: PlantStopReason,
    /// Periods advanced (= trace rows).
    pub cycles: u64,
    /// Simulated time at the end.
    pub sim_time_s: f64,
    /// Frames sent.
    pub frames_sent: u64,
    /// Valve commands the driver obeyed.
    pub commands_accepted: u64,
    /// Valve commands the driver refused (bad checksum or counter, driver stopped).
    pub commands_refused: u64,
    /// Lock-step cycles that advanced without a valve command (the wait timed out) after the
    /// daemon was first heard.
    pub command_timeouts: u64,
    /// Lock-step cycles that advanced without a valve command before the daemon was heard at
    /// all (no address claim, no command yet): a daemon still starting, counted apart so that
    /// a slow start is not mistaken for a missed cycle.
    pub cycles_before_daemon: u64,
    /// Starts of the daemon seen: its address claim after a silence (the lock-step clock
    /// does not wait for commands in the 250 ms that follow).
    pub daemon_claims: u64,
    /// SimFaultCmd frames applied.
    pub faults_applied: u64,
    /// ValveCmd/SimFaultCmd frames rejected as malformed or not applicable.
    pub frames_rejected: u64,
    /// Bus errors survived (link down).
    pub bus_errors: u64,
    /// Real-time ticks that came more than one period late.
    pub late_ticks: u64,
}

impl PlantRunSummary {
    fn new() -> Self {
        Self {
            stop: PlantStopReason::Shutdown,
            cycles: 0,
            sim_time_s: 0.0,
            frames_sent: 0,
            commands_accepted: 0,
            commands_refused: 0,
            command_timeouts: 0,
            cycles_before_daemon: 0,
            daemon_claims: 0,
            faults_applied: 0,
            frames_rejected: 0,
            bus_errors: 0,
            late_ticks: 0,
        }
    }

    /// Counts one received frame's effect; returns whether it was a valve command the driver
    /// obeyed.
    fn count(&mut self, event: &PlantFrameEvent) -> bool {
        match event {
            PlantFrameEvent::ValveCommand { accepted: true } => self.commands_accepted += 1,
            PlantFrameEvent::ValveCommand { accepted: false } => self.commands_refused += 1,
            PlantFrameEvent::Fault(_) => self.faults_applied += 1,
            PlantFrameEvent::Rejected(reason) => {
                tracing::warn!(%reason, "frame rejected");
                self.frames_rejected += 1;
            }
            PlantFrameEvent::Ignored | PlantFrameEvent::ValveCommandPart { .. } => {}
            PlantFrameEvent::DaemonClaim => self.daemon_claims += 1,
        }
        matches!(
            event,
            PlantFrameEvent::ValveCommand { accepted: true } | PlantFrameEvent::DaemonClaim
        )
    }
}

/// Why the loop failed.
#[derive(Debug, thiserror::Error)]
pub enum PlantRunError {
    /// The bus failed in a way that is not a link going down.
    #[error("plant bus: {0}")]
    Bus(#[from] BusError),
    /// The plant model failed (diverged).
    #[error("plant model: {0}")]
    Plant(#[from] PlantError),
    /// Writing the trace failed.
    #[error("writing the plant trace failed: {0}")]
    Trace(#[source] std::io::Error),
    /// The options are unusable.
    #[error("plant run options: {0}")]
    Options(&'static str),
}

/// Runs the plant on `bus` until `duration_s` of simulated time, the operator is finished or
/// `shutdown`, collecting the true state after every period into `trace` if given.
///
/// # Errors
/// See [`PlantRunError`]; a link that goes down is survived and counted.
pub async fn run<B: Bus>(
    bus: &mut B,
    node: &mut PlantNode,
    options: &PlantRunOptions,
    trace: Option<&mut Vec<TraceRecord>>,
    shutdown: impl Future<Output = ()>,
) -> Result<PlantRunSummary, PlantRunError> {
    match trace {
        Some(rows) => {
            run_streaming(
                bus,
                node,
                options,
                |r| {
                    rows.push(*r);
                    Ok(())
                },
                shutdown,
            )
            .await
        }
        None => run_streaming(bus, node, options, |_| Ok(()), shutdown).await,
    }
}

/// As [`run`], handing every trace row to `on_record` as it is produced (the binary streams
/// them to CSV).
///
/// # Errors
/// See [`PlantRunError`]; an error of `on_record` ends the run as [`PlantRunError::Trace`].
pub async fn run_streaming<B: Bus>(
    bus: &mut B,
    node: &mut PlantNode,
    options: &PlantRunOptions,
    mut on_record: impl FnMut(&TraceRecord) -> std::io::Result<()>,
    shutdown: impl Future<Output = ()>,
) -> Result<PlantRunSummary, PlantRunError> {
    if options
        .duration_s
        .is_some_and(|d| !d.is_finite() || d < 0.0)
    {
        return Err(PlantRunError::Options("duration_s must be finite and ≥ 0"));
    }
    let mut summary = PlantRunSummary::new();
    let mut shutdown = pin!(shutdown);
    let half_period_s = node.period_s() / 2.0;
    let done = |node: &PlantNode| {
        node.operator_finished()
            || options
                .duration_s
                .is_some_and(|d| node.time_s() + half_period_s > d)
    };
    let period = Duration::from_secs_f64(node.period_s());
    summary.stop = match options.clock {
        Clock::LockStep { command_timeout } => loop {
            if done(node) {
                break PlantStopReason::Duration;
            }
            send_all(bus, &node.emit(), &mut summary).await?;
            let deadline = Instant::now() + command_timeout;
            // Within the daemon's address claim (J1939-81) there is no command to wait for.
            let mut answered = node.daemon_claiming();
            while !answered {
                tokio::select! {
                    biased;
                    () = &mut shutdown => {
                        summary.sim_time_s = node.time_s();
                        return Ok(PlantRunSummary { stop: PlantStopReason::Shutdown, ..summary });
                    }
                    received = tokio::time::timeout_at(deadline, bus.recv()) => match received {
                        Err(_elapsed) => break,
                        // The cycle is answered by a command the driver obeyed. A refused one
                        // (bad checksum, replayed counter: a spoofed frame) is not the
                        // daemon's answer; while the driver is stopped nothing can be obeyed,
                        // so any command answers.
                        Ok(Ok(frame)) => {
                            let event = node.on_frame(&frame);
                            let obeyed = summary.count(&event);
                            answered = obeyed
                                || (matches!(event, PlantFrameEvent::ValveCommand { .. })
                                    && node.plant().driver().is_stopped());
                        }
                        Ok(Err(error)) => {
                            survive(error, &mut summary)?;
                            // Nothing to read until the link returns: wait out the cycle.
                            tokio::time::sleep_until(deadline).await;
                            break;
                        }
                    },
                }
            }
            if !answered {
                if node.daemon_heard() {
                    summary.command_timeouts += 1;
                } else {
                    summary.cycles_before_daemon += 1;
                }
            }
            let record = node.advance()?;
            summary.cycles += 1;
            on_record(&record).map_err(PlantRunError::Trace)?;
        },
        Clock::RealTime => {
            let mut interval = tokio::time::interval(period);
            interval.set_missed_tick_behavior(MissedTickBehavior::Delay);
            // The first tick is immediate: the frames of t = 0.
            interval.tick().await;
            if done(node) {
                PlantStopReason::Duration
            } else {
                send_all(bus, &node.emit(), &mut summary).await?;
                let mut receiving = true;
                loop {
                    tokio::select! {
                        biased;
                        () = &mut shutdown => break PlantStopReason::Shutdown,
                        scheduled = interval.tick() => {
                            if Instant::now().saturating_duration_since(scheduled) > period {
                                summary.late_ticks += 1;
                            }
                            receiving = true;
                            let record = node.advance()?;
                            summary.cycles += 1;
                            on_record(&record).map_err(PlantRunError::Trace)?;
                            if done(node) {
                                break PlantStopReason::Duration;
                            }
                            send_all(bus, &node.emit(), &mut summary).await?;
                        }
                        received = bus.recv(), if receiving => match received {
                            Ok(frame) => {
                                summary.count(&node.on_frame(&frame));
                            }
                            Err(error) => {
                                survive(error, &mut summary)?;
                                // Retry at the next tick, not in a tight loop.
                                receiving = false;
                            }
                        },
                    }
                }
            }
        }
    };
    summary.sim_time_s = node.time_s();
    Ok(summary)
}

/// Sends a cycle's frames in order; a link that is down costs the rest of this cycle's frames.
async fn send_all<B: Bus>(
    bus: &mut B,
    frames: &[Frame],
    summary: &mut PlantRunSummary,
) -> Result<(), PlantRunError> {
    for frame in frames {
        if let Err(error) = bus.send(frame).await {
            survive(error, summary)?;
            return Ok(());
        }
        summary.frames_sent += 1;
    }
    Ok(())
}

/// Counts a link-down error (the plant keeps simulating, like a machine whose bus is
/// unplugged); any other bus error ends the run.
fn survive(error: BusError, summary: &mut PlantRunSummary) -> Result<(), PlantRunError> {
    if !error.is_link_down() {
        return Err(PlantRunError::Bus(error));
    }
    if summary.bus_errors == 0 {
        tracing::warn!(%error, "CAN link down; the plant keeps running");
    }
    summary.bus_errors += 1;
    Ok(())
}
