//! sheetpilerd: configuration, the control cycle and its service integration.
//!
//! - [`calibrate`]: `calibrate valves`, `sensors` and `linkage` on the live bus (the node in
//!   commissioning, hold-to-run) and what they share with the plant's: settings, postures,
//!   guards, the overlay written.
//! - [`candump`]: the `candump -L` log format (read and written).
//! - [`commission`] (feature `sim`): commissioning run on the plant model: the valve
//!   identification on its frames, the linkage sweep through the live node.
//! - [`fit_report`] (feature `sim`): the linkage fit's report, `linkage.svg`.
//! - [`config`]: the TOML configuration and its validation (exit status 78 on a bad file).
//! - [`dtc`]: the DTC book (J1939-73): active and previously active faults, occurrence
//!   counts, DM1/DM2 payloads with any number of DTCs.
//! - [`linkwatch`]: the thread that reads the CAN interface's state over netlink for the loop.
//! - [`metrics_cmd`]: `sheetpilerd metrics`, the tracking figures of a recorded stroke (a
//!   candump log and the plant's trace) by `sheetpiler_core::metrics`.
//! - [`monitor`]: `sheetpilerd monitor`'s state and view model (sans-I/O); [`monitor_ui`]
//!   (feature `monitor`) its ratatui terminal, receive-only.
//! - [`mode`]: the one mapping of the supervisor's mode to the bus's DaemonMode, and
//!   whether a reported mode feeds.
//! - [`overlay`]: the calibration overlay (what commissioning measured on this machine), read
//!   on top of the configuration and refused on another machine.
//! - [`node`]: the daemon as a sans-I/O state machine (frames in, frames out), a J1939
//!   node: address claim, requests, BAM.
//! - [`pilelog`]: the pile log (as-built record per stroke): the sans-I/O recorder, the
//!   durable writer, `sheetpilerd piles`.
//! - [`replay`]: `sheetpilerd replay`, the node run on a recorded log, its valve commands
//!   compared with the logged ones.
//! - [`runtime`]: the async loop around the node: bus, cycle clock, shutdown, systemd.
//! - [`service`]: logging set-up and the systemd notification protocol.
//! - [`plot`] (feature `sim`): the tracking plot `tracking.svg`.
//! - [`simulate`] (feature `sim`): the simulation mode: the daemon against the in-process
//!   plant.
//! - [`matrix`] (feature `sim`): the robustness matrix: the daemon and the baselines on many
//!   seeded plant variants, with percentiles, pass rates, a CSV and CDF plots.

pub mod calibrate;
pub mod candump;
#[cfg(feature = "sim")]
pub mod commission;
pub mod config;
pub mod dtc;
#[cfg(feature = "sim")]
pub mod fit_report;
pub mod linkwatch;
#[cfg(feature = "sim")]
pub mod matrix;
pub mod metrics_cmd;
pub mod mode;
pub mod monitor;
#[cfg(feature = "monitor")]
pub mod monitor_ui;
pub mod node;
pub mod overlay;
pub mod pilelog;
#[cfg(feature = "sim")]
pub mod plot;
pub mod replay;
pub mod runtime;
pub mod service;
#[cfg(feature = "sim")]
pub mod simulate;

use std::path::Path;

use config::DaemonConfig;
use node::DaemonNode;
use runtime::RunOptions;

/// Exit statuses of the binaries (sysexits.h where one fits), distinct per cause so that
/// systemd and scripts can tell them apart.
pub mod exit {
    /// Clean shutdown.
    pub const OK: u8 = 0;
    /// A scenario or simulation check failed (simulate only).
    pub const CHECK_FAILED: u8 = 1;
    /// Bad command line (EX_USAGE).
    pub const USAGE: u8 = 64;
    /// The CAN interface could not be opened (EX_UNAVAILABLE).
    pub const UNAVAILABLE: u8 = 69;
    /// An input file is missing or unreadable (EX_NOINPUT).
    pub const NO_INPUT: u8 = 66;
    /// Internal error (EX_SOFTWARE).
    pub const SOFTWARE: u8 = 70;
    /// An output file could not be written (EX_CANTCREAT).
    pub const CANT_CREATE: u8 = 73;
    /// Bad configuration (EX_CONFIG); systemd's RestartPreventExitStatus=78 stops the loop.
    pub const CONFIG: u8 = 78;
}

/// Why the daemon stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// The configuration was refused.
    #[error(transparent)]
    Config(#[from] config::ConfigError),
    /// The bus could not be opened or failed for good.
    #[error(transparent)]
    Bus(#[from] crate::bus::BusError),
    /// The runtime could not be built or a thread could not be started.
    #[error("runtime: {0}")]
    Runtime(#[from] std::io::Error),
    /// A simulation output could not be written.
    #[error("cannot write {path}: {message}")]
    Output {
        /// The file.
        path: String,
        /// What failed.
        message: String,
    },
    /// An input file could not be read or parsed.
    #[error("cannot read {path}: {message}")]
    Input {
        /// The file.
        path: String,
        /// What failed.
        message: String,
    },
    /// The simulation's tracking check failed.
    #[error("simulation check failed: {0}")]
    Check(String),
}

impl DaemonError {
    /// The process exit status for this error.
    #[must_use]
    pub fn exit_code(&self) -> u8 {
        match self {
            Self::Config(_) => exit::CONFIG,
            Self::Bus(_) => exit::UNAVAILABLE,
            Self::Runtime(_) => exit::SOFTWARE,
            Self::Output { .. } => exit::CANT_CREATE,
            Self::Input { .. } => exit::NO_INPUT,
            Self::Check(_) => exit::CHECK_FAILED,
        }
    }
}

/// Loads the configuration from `path`, or the embedded default when `path` is `None`, with
/// the calibration overlay applied on top when there is one ([`overlay`]).
///
/// # Errors
/// [`config::ConfigError`] naming the key (of the overlay too).
pub fn load_config(path: Option<&Path>) -> Result<DaemonConfig, config::ConfigError> {
    load_config_and_overlay(path).map(|(config, _)| config)
}

/// As [`load_config`], also saying what the overlay changed (`None`: no overlay). Both are
/// logged.
///
/// # Errors
/// [`config::ConfigError`] naming the key (of the overlay too).
pub fn load_config_and_overlay(
    path: Option<&Path>,
) -> Result<(DaemonConfig, Option<overlay::Applied>), config::ConfigError> {
    let mut config = match path {
        Some(path) => DaemonConfig::load(path),
        None => DaemonConfig::embedded_default(),
    }?;
    let applied = overlay::load_and_apply(&mut config)?;
    if let Some(applied) = &applied {
        tracing::info!(
            path = %applied.path.display(),
            measured = %applied.created,
            changes = %applied.summary(),
            "calibration overlay applied"
        );
    }
    Ok((config, applied))
}

/// Runs the daemon on a SocketCAN interface until SIGTERM/SIGINT (`sheetpilerd run`).
///
/// The control loop runs on a current-thread tokio runtime in a thread of its own, raised to
/// SCHED_FIFO when `cycle.rt_priority` is set (the unit grants LimitRTPRIO for that; no
/// capability is needed).
///
/// # Errors
/// [`DaemonError`]; its [`DaemonError::exit_code`] is the process status.
pub fn run_socketcan(config: DaemonConfig, options: RunOptions) -> Result<(), DaemonError> {
    let node = DaemonNode::new(config)?;
    let rt_priority = node.config().cycle.rt_priority;
    let handle = std::thread::Builder::new()
        .name("sheetpiler-cycle".into())
        .spawn(move || -> Result<(), DaemonError> {
            if rt_priority > 0 {
                raise_to_realtime(rt_priority);
            }
            let runtime = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()?;
            runtime.block_on(run_socketcan_loop(node, options))
        })?;
    handle.join().unwrap_or_else(|_| {
        Err(DaemonError::Runtime(std::io::Error::other(
            "control thread panicked",
        )))
    })
}

async fn run_socketcan_loop(mut node: DaemonNode, options: RunOptions) -> Result<(), DaemonError> {
    let interface = node.config().bus.interface.clone();
    let mut bus = crate::bus::socketcan::SocketCanBus::open(
        &interface,
        &node.accept_filters(),
        node.config().bus.rx_buffer_bytes,
    )?;
    tracing::info!(%interface, trigger = ?node.config().cycle.trigger, "CAN interface open");
    // Said once at the start: with a gain on, a silent pressure module stops the machine
    // (pressure_invalid), so the technician must see which setting is running.
    let pf = &node.config().controller.pressure_feedback;
    if pf.is_on() {
        tracing::info!(
            boom_per_100bar = pf.boom_per_100bar,
            arm_per_100bar = pf.arm_per_100bar,
            highpass_s = pf.highpass_s,
            source_address = format_args!("{:#04X}", node.config().addresses.pressure_io),
            "pressure feedback on: CylinderPressures is required (late, bad or frozen is pressure_invalid)"
        );
    } else {
        tracing::info!("pressure feedback off: CylinderPressures is not used");
    }
    let mut notifier = service::Notifier::from_env();
    let (reason, stats) = runtime::run(
        &mut bus,
        &mut node,
        &mut notifier,
        options,
        shutdown_signal(),
    )
    .await?;
    let rx = node.rx_stats();
    tracing::info!(
        ?reason,
        cycles = stats.cycles,
        overruns = stats.overruns,
        missed_ticks = stats.missed_ticks,
        max_jitter_us = stats.max_jitter_us,
        bus_errors = stats.bus_errors,
        frames_accepted = rx.accepted,
        decode_errors = rx.decode_errors,
        counter_errors = rx.counter_errors,
        counter_repeats = rx.counter_repeats,
        counter_gaps = rx.counter_gaps,
        error_frames = rx.error_frames.total,
        bus_off = rx.error_frames.bus_off,
        error_passive = rx.error_frames.error_passive,
        can_state = rx.can_state.name(),
        "stopped; valves commanded to zero"
    );
    Ok(())
}

/// Resolves on SIGTERM or SIGINT (Ctrl-C).
pub(crate) async fn shutdown_signal() {
    use tokio::signal::unix::{SignalKind, signal};
    let mut term = match signal(SignalKind::terminate()) {
        Ok(s) => s,
        Err(error) => {
            tracing::error!(%error, "cannot install the SIGTERM handler; stopping");
            return;
        }
    };
    tokio::select! {
        _ = term.recv() => tracing::info!("SIGTERM"),
        _ = tokio::signal::ctrl_c() => tracing::info!("SIGINT"),
    }
}

/// Puts the calling thread back to normal scheduling (SCHED_OTHER). A thread spawned by the
/// real-time control thread inherits SCHED_FIFO; helpers such as the pile-log writer (disk
/// I/O) call this first so that only the control thread runs real-time.
pub fn leave_realtime(thread: &str) {
    use thread_priority::{
        NormalThreadSchedulePolicy, ThreadPriority, ThreadSchedulePolicy,
        set_thread_priority_and_policy, thread_native_id, thread_schedule_policy,
    };
    if !matches!(
        thread_schedule_policy(),
        Ok(ThreadSchedulePolicy::Realtime(_))
    ) {
        return;
    }
    match set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Min,
        ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Other),
    ) {
        Ok(()) => tracing::debug!(thread, "left the inherited SCHED_FIFO"),
        Err(error) => {
            tracing::warn!(thread, error = ?error, "cannot leave the inherited SCHED_FIFO; this thread runs real-time");
        }
    }
}

fn raise_to_realtime(priority: u8) {
    use thread_priority::{
        RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
        set_thread_priority_and_policy, thread_native_id,
    };
    let result = ThreadPriorityValue::try_from(priority)
        .map_err(|e| e.to_string())
        .and_then(|value| {
            set_thread_priority_and_policy(
                thread_native_id(),
                ThreadPriority::Crossplatform(value),
                ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
            )
            .map_err(|e| format!("{e:?}"))
        });
    match result {
        Ok(()) => tracing::info!(priority, "control thread runs SCHED_FIFO"),
        Err(error) => {
            tracing::warn!(priority, %error, "cannot raise the control thread to SCHED_FIFO (LimitRTPRIO?); running with normal scheduling")
        }
    }
}

#[cfg(test)]
mod tests {
    use thread_priority::{
        NormalThreadSchedulePolicy, RealtimeThreadSchedulePolicy, ThreadPriority,
        ThreadPriorityValue, ThreadSchedulePolicy, set_thread_priority_and_policy,
        thread_native_id, thread_schedule_policy,
    };

    #[test]
    fn a_helper_spawned_by_the_realtime_thread_runs_normal_scheduling() {
        // The control thread raises itself to SCHED_FIFO; a thread it spawns inherits that.
        let outcome = std::thread::spawn(|| {
            let raised = set_thread_priority_and_policy(
                thread_native_id(),
                ThreadPriority::Crossplatform(ThreadPriorityValue::try_from(10u8).unwrap()),
                ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
            );
            if raised.is_err() {
                return None;
            }
            let child = std::thread::spawn(|| {
                let inherited = thread_schedule_policy().unwrap();
                super::leave_realtime("test");
                (inherited, thread_schedule_policy().unwrap())
            });
            Some(child.join().unwrap())
        })
        .join()
        .unwrap();
        match outcome {
            None => eprintln!("skipped: this process may not use SCHED_FIFO (RLIMIT_RTPRIO)"),
            Some((inherited, after)) => {
                assert_eq!(
                    inherited,
                    ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo)
                );
                assert_eq!(
                    after,
                    ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Other)
                );
            }
        }
    }
}
