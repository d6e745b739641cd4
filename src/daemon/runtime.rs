//! The daemon's asynchronous shell around [`DaemonNode`]: it owns the bus, the cycle clock,
//! the signals and systemd; the node owns every decision.
//!
//! One task runs the loop `select { shutdown | frame | cycle tick }`. Frames are handed to the
//! node as they arrive (it keeps the latest value of each sensor with its receive time: the
//! kernel's timestamp mapped onto the monotonic clock, see [`crate::bus::Stamped`], never the
//! time the loop got round to reading it). Frames already received are read before a due
//! tick (at most [`MAX_FRAMES_BEFORE_TICK`] in a row, so a babbling node cannot starve the
//! cycle), so a cycle never judges a sensor by a table older than the socket's queue; on a
//! tick (a 10 ms timer on the machine, or the plant's SimSync frame in lock-step simulation)
//! the node runs read → supervise → compute and returns the frames to write. The loop is on a
//! current-thread runtime in a thread of its own, so nothing else competes with it.

use std::future::Future;
use std::pin::pin;
use std::time::Duration;

use tokio::time::{Instant, MissedTickBehavior};

use super::config::CycleTrigger;
use super::node::{DaemonNode, FrameEvent};
use super::service::Notifier;
use crate::bus::{Bus, BusError, Received};

/// Frames read in a row before a due timer tick gets its turn: the queue of a healthy bus
/// holds a few periods' frames (9 per period), a flood is cut off here.
pub const MAX_FRAMES_BEFORE_TICK: usize = 64;

/// Why the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// SIGTERM, SIGINT or the caller's shutdown future.
    Shutdown,
    /// The in-memory bus closed (the simulation ended).
    BusClosed,
    /// The caller's cycle limit was reached (simulation and tests).
    CycleLimit,
    /// Commissioning: the sequence finished or was aborted.
    CommissioningOver,
}

/// Counters of the loop's own timing, reported at exit and in logs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LoopStats {
    /// Cycles run.
    pub cycles: u64,
    /// Timer ticks that came later than the overrun threshold.
    pub overruns: u64,
    /// Timer ticks skipped entirely because the loop was late by more than a period.
    pub missed_ticks: u64,
    /// Largest lateness of a tick, microseconds.
    pub max_jitter_us: u64,
    /// Bus read/write errors (a link that went down counts once per failed operation).
    pub bus_errors: u64,
}

/// Options of one run.
#[derive(Debug, Clone, Copy)]
pub struct RunOptions {
    /// Stop after this many cycles (None = run until shutdown).
    pub max_cycles: Option<u64>,
    /// Test hook: stop feeding the watchdog and stall the cycle after this many cycles, to
    /// prove that a stalled cycle lets the systemd watchdog fire.
    pub stall_after_cycles: Option<u64>,
}

/// Runs the daemon loop on `bus` until `shutdown` resolves, the bus closes or the cycle limit
/// is reached. Before returning it writes a zero-current valve command (counter running), so
/// that the valve driver brings the machine to rest at once rather than after its timeout.
///
/// # Errors
/// Only errors that make the loop pointless are returned; a link that goes down is reported
/// to the supervisor (hold) and retried.
pub async fn run<B: Bus>(
    bus: &mut B,
    node: &mut DaemonNode,
    notifier: &mut Notifier,
    options: RunOptions,
    shutdown: impl Future<Output = ()>,
) -> Result<(StopReason, LoopStats), BusError> {
    let period = Duration::from_millis(u64::from(node.config().cycle.period_ms));
    let overrun_threshold =
        Duration::from_millis(u64::from(node.config().cycle.overrun_threshold_ms));
    let trigger = node.config().cycle.trigger;
    let start = Instant::now();
    let mut interval = tokio::time::interval(period);
    interval.set_missed_tick_behavior(MissedTickBehavior::Skip);
    // In lock-step the cycle waits for the plant's SimSync: a slow plant (a loaded bench, an
    // emulated VM) is not a hung daemon, so the watchdog is also fed while the loop waits for
    // it. A loop stuck in a cycle feeds nothing, and the stall hook stops this too.
    let mut liveness = tokio::time::interval(period);
    liveness.set_missed_tick_behavior(MissedTickBehavior::Skip);
    let mut stats = LoopStats::default();
    let mut shutdown = pin!(shutdown);
    let period_us = u64::try_from(period.as_micros()).unwrap_or(u64::MAX);
    let mut sim_now_us: Option<u64> = None;
    let mut frames_in_a_row = 0usize;
    let mut ready_sent = false;
    let mut last_status = String::new();
    let mut pile_log = super::pilelog::PileLog::start(node.config());
    // The link watch (netlink) beside the loop, for a bus on a kernel interface.
    let mut link_rx = bus.interface().and_then(|interface| {
        match super::linkwatch::spawn(interface.to_owned(), period * super::linkwatch::POLL_CYCLES)
        {
            Ok(rx) => Some(rx),
            Err(error) => {
                node.on_link_unwatched(&format!("cannot start the link-watch thread: {error}"));
                None
            }
        }
    });
    let mut link_open = link_rx.is_some();
    let reason = loop {
        let tick = tokio::select! {
            biased;
            () = &mut shutdown => break StopReason::Shutdown,
            received = bus.recv_stamped(),
                if trigger == CycleTrigger::SimSync || frames_in_a_row < MAX_FRAMES_BEFORE_TICK =>
            {
                frames_in_a_row += 1;
                match received {
                    Ok(stamped) => match stamped.received {
                        Received::Error(error) => {
                            node.on_error_frame(&error);
                            None
                        }
                        Received::Frame(frame) => {
                            // In lock-step the clock is the plant's: a frame belongs to the cycle
                            // the next SimSync closes, one period after the last one.
                            let stamp_us = match trigger {
                                CycleTrigger::Timer => micros_since(start, stamped.at),
                                CycleTrigger::SimSync => sim_now_us.map_or(0, |t| t + period_us),
                            };
                            match node.on_frame(&frame, stamp_us) {
                                FrameEvent::SimSync { sim_time_us }
                                    if trigger == CycleTrigger::SimSync =>
                                {
                                    sim_now_us = Some(sim_time_us);
                                    Some((Instant::now(), Duration::ZERO))
                                }
                                _ => None,
                            }
                        }
                    },
                    Err(BusError::Closed) => break StopReason::BusClosed,
                    Err(error) => {
                        stats.bus_errors += 1;
                        node.on_bus_error(&error);
                        // The link is down: keep cycling (the supervisor holds) and retry later.
                        tokio::time::sleep(period).await;
                        None
                    }
                }
            }
            report = next_link_report(link_rx.as_mut()), if link_open => {
                match report {
                    Some(super::linkwatch::LinkReport::Status(status)) => node.on_link_status(&status),
                    Some(super::linkwatch::LinkReport::Unwatched(why)) => node.on_link_unwatched(&why),
                    None => link_open = false,
                }
                None
            }
            _ = liveness.tick(), if trigger == CycleTrigger::SimSync => {
                if options.stall_after_cycles.is_none_or(|n| stats.cycles < n) {
                    notifier.watchdog(std::time::Instant::now());
                }
                None
            }
            scheduled = interval.tick(), if trigger == CycleTrigger::Timer => {
                frames_in_a_row = 0;
                let now = Instant::now();
                Some((now, now.saturating_duration_since(scheduled)))
            }
        };
        let Some(now) = tick else { continue };

        // Timing accounting: how late the tick is against its schedule (timer trigger only;
        // in lock-step the schedule is the plant's, and lateness means nothing).
        let (now, lateness) = now;
        let overrun = lateness > overrun_threshold;
        if overrun {
            stats.overruns += 1;
        }
        let period_us = period.as_micros().max(1);
        stats.missed_ticks += u64::try_from(lateness.as_micros() / period_us).unwrap_or(u64::MAX);
        stats.max_jitter_us = stats
            .max_jitter_us
            .max(u64::try_from(lateness.as_micros()).unwrap_or(u64::MAX));

        if options
            .stall_after_cycles
            .is_some_and(|n| stats.cycles >= n)
        {
            // Test hook: the cycle stops (no frames, no watchdog) while the process lives on.
            tokio::time::sleep(period).await;
            continue;
        }

        let now_us = match trigger {
            CycleTrigger::Timer => micros_since(start, now),
            CycleTrigger::SimSync => sim_now_us.unwrap_or(0),
        };
        let report = node.cycle(now_us, stats.overruns);
        stats.cycles += 1;
        for frame in &report.frames {
            if let Err(error) = bus.send(frame).await {
                stats.bus_errors += 1;
                node.on_bus_error(&error);
                break;
            }
        }
        pile_log.on_cycle(now_us, &report);
        if report.sensors_valid && !ready_sent {
            notifier.ready();
            ready_sent = true;
        }
        if report.status_line != last_status {
            notifier.status(&report.status_line);
            last_status.clone_from(&report.status_line);
        }
        if !overrun {
            notifier.watchdog(std::time::Instant::now());
        }
        if report.commissioning_over {
            break StopReason::CommissioningOver;
        }
        if options.max_cycles.is_some_and(|n| stats.cycles >= n) {
            break StopReason::CycleLimit;
        }
    };
    // Safe state before anything else: zero current, counter still running, whatever ended
    // the loop.
    for frame in node.safe_state_frames() {
        if bus.send(&frame).await.is_err() {
            stats.bus_errors += 1;
        }
    }
    notifier.stopping();
    pile_log.finish();
    Ok((reason, stats))
}

fn micros_since(start: Instant, now: Instant) -> u64 {
    u64::try_from(now.saturating_duration_since(start).as_micros()).unwrap_or(u64::MAX)
}

/// The link watch's next report (`None` once it has ended, or without a watch).
async fn next_link_report(
    rx: Option<&mut tokio::sync::mpsc::Receiver<super::linkwatch::LinkReport>>,
) -> Option<super::linkwatch::LinkReport> {
    match rx {
        Some(rx) => rx.recv().await,
        None => None,
    }
}
