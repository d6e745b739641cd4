//! The simulation mode: the daemon against the in-process plant on the in-memory bus.
//!
//! `sheetpilerd simulate` needs no root, no CAN and no network. It runs the same daemon loop
//! ([`super::runtime::run`]) and the same plant loop ([`crate::plant::runtime::run`]) that run
//! on SocketCAN, joined by a [`MemoryBus`], with a scripted operator (engage, align, feed a
//! 2 m stroke at 3 m/min, release). In lock-step (the default) the plant sends the sensor
//! frames of a cycle and its SimSync frame, the daemon runs one cycle per SimSync and the plant
//! advances when the valve command has arrived: results are identical from run to run and do
//! not depend on the machine's speed. A third endpoint records every frame (`frames.log`, in
//! `candump -L` format) and the daemon's mode, and the tracking is judged on the plant's true
//! state, not on the sensors.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Duration;

use super::DaemonError;
use super::config::{CycleTrigger, DaemonConfig};
use super::mode::feeds_on_bus;
use super::node::DaemonNode;
use super::runtime::{self, RunOptions};
use super::service::Notifier;
use crate::bus::memory::MemoryBus;
use crate::can::{self, DaemonMode, Frame, Message};
use crate::plant::runtime::{Clock, PlantRunOptions};
use crate::plant::{Operator, OperatorScript, PlantNode, PlantParams, TraceRecord};

/// Options of `sheetpilerd simulate`.
#[derive(Debug, Clone)]
pub struct SimulateOptions {
    /// Daemon configuration file (the embedded default when `None`).
    pub config: Option<PathBuf>,
    /// Plant configuration file (the embedded default when `None`).
    pub plant_config: Option<PathBuf>,
    /// Output folder for `trace.csv`, `frames.log` and `tracking.svg`.
    pub out_dir: PathBuf,
    /// Seed of the sensor noise.
    pub seed: u64,
    /// Free-running real-time clocks instead of lock-step (the daemon on its timer).
    pub realtime: bool,
    /// Test hook: stall the daemon's cycle after this many seconds.
    pub stall_after_s: Option<f64>,
    /// Ours (false: the paper's PID-only law, [`super::matrix::Law::Pid`]: no feed-forward
    /// and fixed PID gains).
    pub feed_forward: bool,
    /// Print progress and the summary to stdout.
    pub progress: bool,
}

/// Tracking figures of one simulated stroke, judged on the plant's true state.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TrackingSummary {
    /// Time from engagement to the first feeding cycle, s.
    pub align_s: f64,
    /// Duration of the stroke (first to last cycle with ḋ ≠ 0), s.
    pub feed_s: f64,
    /// Distance the grip point moved along the line while feeding, m.
    pub fed_m: f64,
    /// Largest lateral deviation of the grip point from the line while feeding, m.
    pub lateral_max_m: f64,
    /// RMS lateral deviation while feeding, m.
    pub lateral_rms_m: f64,
    /// Largest |θ − θd| while feeding, rad.
    pub orientation_max_rad: f64,
    /// RMS of θ − θd while feeding, rad.
    pub orientation_rms_rad: f64,
    /// Pile depth at the end, m.
    pub final_depth_m: f64,
    /// Largest |valve current| commanded while the daemon was not driving (must be 0), mA.
    pub current_outside_drive_ma: f64,
    /// The same figures as the daemon measured them (its DaemonTracking frames over the same
    /// feed cycles): what its pile log records, to the frames' resolution.
    pub measured: crate::core::metrics::TrackingFigures,
}

/// Bounds of the nominal stroke (issue: 20 mm max / 5 mm RMS, 0.15° max / 0.05° RMS).
pub const LATERAL_MAX_M: f64 = 0.020;
/// RMS lateral bound.
pub const LATERAL_RMS_M: f64 = 0.005;
/// Orientation bound, rad.
pub const ORIENTATION_MAX_RAD: f64 = 0.15 * std::f64::consts::PI / 180.0;
/// RMS orientation bound, rad.
pub const ORIENTATION_RMS_RAD: f64 = 0.05 * std::f64::consts::PI / 180.0;

impl TrackingSummary {
    /// The bounds this summary misses, as readable lines (empty = pass).
    #[must_use]
    pub fn violations(&self, min_fed_m: f64) -> Vec<String> {
        let mut v = Vec::new();
        if self.fed_m < min_fed_m {
            v.push(format!("fed {:.3} m < {min_fed_m:.3} m", self.fed_m));
        }
        if self.lateral_max_m > LATERAL_MAX_M {
            v.push(format!(
                "lateral max {:.1} mm > {:.1} mm",
                self.lateral_max_m * 1e3,
                LATERAL_MAX_M * 1e3
            ));
        }
        if self.lateral_rms_m > LATERAL_RMS_M {
            v.push(format!(
                "lateral RMS {:.2} mm > {:.1} mm",
                self.lateral_rms_m * 1e3,
                LATERAL_RMS_M * 1e3
            ));
        }
        if self.orientation_max_rad > ORIENTATION_MAX_RAD {
            v.push(format!(
                "orientation max {:.3}° > 0.15°",
                self.orientation_max_rad.to_degrees()
            ));
        }
        if self.orientation_rms_rad > ORIENTATION_RMS_RAD {
            v.push(format!(
                "orientation RMS {:.3}° > 0.05°",
                self.orientation_rms_rad.to_degrees()
            ));
        }
        if self.current_outside_drive_ma > 0.0 {
            v.push(format!(
                "{:.0} mA commanded outside align/feed",
                self.current_outside_drive_ma
            ));
        }
        v
    }
}

/// Everything a simulated run produced.
#[derive(Debug, Clone, Default)]
pub struct SimulationResult {
    /// The plant's true state, one row per cycle.
    pub trace: Vec<TraceRecord>,
    /// Every frame on the bus with its simulated time (µs).
    pub frames: Vec<(u64, Frame)>,
    /// The daemon's mode and feed rate (mm/s) per status frame, with its simulated time (µs).
    pub modes: Vec<(u64, DaemonMode, f64)>,
    /// The tracking figures.
    pub summary: TrackingSummary,
}

impl SimulationResult {
    /// The payloads of every valve command frame, in order (for byte-identity checks).
    #[must_use]
    pub fn valve_commands(&self) -> Vec<Frame> {
        let id = can::spec::valve_cmd::MESSAGE.id;
        self.frames
            .iter()
            .filter(|(_, f)| f.id == id)
            .map(|(_, f)| *f)
            .collect()
    }
}

/// Runs a lock-step simulation in-process and returns its result (used by `simulate` and by
/// the closed-loop tests). `duration_s` of simulated time.
///
/// # Errors
/// Configuration errors, or a plant/bus failure.
pub fn run_lockstep(
    config: DaemonConfig,
    params: PlantParams,
    script: OperatorScript,
    duration_s: f64,
) -> Result<SimulationResult, DaemonError> {
    run_lockstep_with(config, params, Operator::Script(script), duration_s)
}

/// As [`run_lockstep`] with any [`Operator`]; the run ends after `duration_s` or when the
/// operator is finished, whichever comes first (the robustness matrix).
///
/// # Errors
/// Configuration errors, or a plant/bus failure.
pub fn run_lockstep_with(
    mut config: DaemonConfig,
    params: PlantParams,
    script: Operator,
    duration_s: f64,
) -> Result<SimulationResult, DaemonError> {
    config.cycle.trigger = CycleTrigger::SimSync;
    let node = DaemonNode::new(config)?;
    lockstep(node, params, script, &[], duration_s).map(|(result, _)| result)
}

/// Runs `node` as it is (commissioning, say: [`DaemonNode::start_commissioning`]) against
/// the plant in lock-step, as [`run_lockstep`] does; the run ends after `duration_s`, when
/// the operator is finished or when the node's loop stops (a commissioning sequence that is
/// over), with `faults` injected into the plant at their times (s). Returns the node too, for
/// what it holds (the sequence's results).
///
/// # Errors
/// A node whose cycle is not triggered by SimSync, or a plant/bus failure.
pub fn run_node_lockstep(
    node: DaemonNode,
    params: PlantParams,
    script: OperatorScript,
    faults: &[(f64, crate::plant::faults::FaultCommand)],
    duration_s: f64,
) -> Result<(SimulationResult, DaemonNode), DaemonError> {
    if node.config().cycle.trigger != CycleTrigger::SimSync {
        return Err(DaemonError::Check(
            "run_node_lockstep needs a node whose cycle.trigger is sim-sync".into(),
        ));
    }
    lockstep(node, params, Operator::Script(script), faults, duration_s)
}

/// [`run_in_process`] in lock-step (2 s command timeout, no cycle limit) on a runtime of its
/// own.
fn lockstep(
    node: DaemonNode,
    params: PlantParams,
    script: Operator,
    faults: &[(f64, crate::plant::faults::FaultCommand)],
    duration_s: f64,
) -> Result<(SimulationResult, DaemonNode), DaemonError> {
    run_on_own_runtime(
        node,
        params,
        script,
        faults,
        duration_s,
        Clock::LockStep {
            command_timeout: Duration::from_secs(2),
        },
        RunOptions {
            max_cycles: None,
            stall_after_cycles: None,
        },
    )
}

/// [`run_in_process`] on a current-thread tokio runtime of its own.
fn run_on_own_runtime(
    node: DaemonNode,
    params: PlantParams,
    script: Operator,
    faults: &[(f64, crate::plant::faults::FaultCommand)],
    duration_s: f64,
    clock: Clock,
    daemon_options: RunOptions,
) -> Result<(SimulationResult, DaemonNode), DaemonError> {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?
        .block_on(run_in_process(
            node,
            params,
            script,
            faults,
            duration_s,
            clock,
            daemon_options,
        ))
}

async fn run_in_process(
    mut node: DaemonNode,
    params: PlantParams,
    script: Operator,
    faults: &[(f64, crate::plant::faults::FaultCommand)],
    duration_s: f64,
    clock: Clock,
    daemon_options: RunOptions,
) -> Result<(SimulationResult, DaemonNode), DaemonError> {
    let addresses = node.config().addresses;
    let integrity = node.config().bus.valve_integrity;
    let bus = MemoryBus::new();
    let mut daemon_ep = bus.endpoint();
    let mut plant_ep = bus.endpoint();
    let mut tap = bus.endpoint();
    let mut plant = PlantNode::with_operator(params, script, addresses)
        .map_err(|e| DaemonError::Check(format!("plant: {e}")))?;
    for &(at_s, cmd) in faults {
        plant.schedule_fault(at_s, cmd);
    }
    let mut notifier = Notifier::from_env();
    let (plant_done_tx, plant_done_rx) = tokio::sync::oneshot::channel::<()>();
    // The daemon's loop may end first (a commissioning sequence that is over): the plant
    // then stops too rather than wait out a command timeout each cycle.
    let (daemon_done_tx, daemon_done_rx) = tokio::sync::oneshot::channel::<()>();

    let plant_options = PlantRunOptions {
        clock,
        duration_s: Some(duration_s),
    };
    let mut trace_rows: Vec<TraceRecord> = Vec::new();
    let plant_task = async {
        let result = crate::plant::runtime::run(
            &mut plant_ep,
            &mut plant,
            &plant_options,
            Some(&mut trace_rows),
            async {
                let _ = daemon_done_rx.await;
            },
        )
        .await;
        let _ = plant_done_tx.send(());
        result
    };
    let daemon_task = async {
        let result = runtime::run(
            &mut daemon_ep,
            &mut node,
            &mut notifier,
            daemon_options,
            async {
                let _ = plant_done_rx.await;
            },
        )
        .await;
        let _ = daemon_done_tx.send(());
        result
    };
    let (plant_result, daemon_result) = tokio::join!(plant_task, daemon_task);
    plant_result.map_err(|e| DaemonError::Check(format!("plant: {e}")))?;
    daemon_result?;

    // The tap saw every frame in bus order; stamp them with the simulated time of the cycle
    // they belong to (SimSync closes a cycle).
    let mut frames = Vec::new();
    let mut modes = Vec::new();
    let mut now_us = 0u64;
    let mut tracking: Vec<(bool, f64, f64)> = Vec::new();
    while let Some(frame) = tap.try_recv() {
        match can::decode_with(&frame, &addresses, integrity) {
            Ok(Message::SimSync(sync)) => now_us = u64::from(sync.sim_time_ms) * 1000,
            Ok(Message::DaemonStatus(status)) => {
                modes.push((now_us, status.mode, status.feed_rate_mm_per_s));
            }
            Ok(Message::DaemonTracking(t)) => {
                let feeding = modes.last().is_some_and(|m| feeds_on_bus(m.1, m.2));
                tracking.push((feeding, t.lateral_deviation_mm, t.orientation_error_deg));
            }
            _ => {}
        }
        frames.push((now_us, frame));
    }
    let mut summary = summarize(
        &trace_rows,
        &modes,
        &frames,
        &addresses,
        integrity,
        node.config().operator.line_angle_deg.to_radians(),
    );
    summary.measured = measured_figures(&tracking);
    Ok((
        SimulationResult {
            trace: trace_rows,
            frames,
            modes,
            summary,
        },
        node,
    ))
}

/// The daemon's measured figures from its (feeding, lateral mm, orientation °) per cycle,
/// over the cycles from the first to the last that feed.
fn measured_figures(tracking: &[(bool, f64, f64)]) -> crate::core::metrics::TrackingFigures {
    let mut metrics = crate::core::metrics::TrackingMetrics::new();
    let first = tracking.iter().position(|t| t.0);
    let last = tracking.iter().rposition(|t| t.0);
    if let (Some(a), Some(b)) = (first, last) {
        for t in tracking.get(a..=b).unwrap_or_default() {
            metrics.push(t.1 / 1e3, t.2.to_radians());
        }
    }
    metrics.figures()
}

/// Computes the tracking figures from the true trace and the daemon's modes.
fn summarize(
    trace: &[TraceRecord],
    modes: &[(u64, DaemonMode, f64)],
    frames: &[(u64, Frame)],
    addresses: &can::Addresses,
    integrity: can::IntegrityProfile,
    theta_d_rad: f64,
) -> TrackingSummary {
    let status_at = |t_us: u64| -> (DaemonMode, f64) {
        let i = match modes.binary_search_by_key(&t_us, |m| m.0) {
            Ok(i) => Some(i),
            Err(0) => None,
            Err(i) => Some(i - 1),
        };
        i.and_then(|i| modes.get(i))
            .map_or((DaemonMode::Standby, 0.0), |m| (m.1, m.2))
    };
    let mode_at = |t_us: u64| status_at(t_us).0;
    let t_us = |r: &TraceRecord| -> u64 {
        let us = (r.time_s * 1e6).round();
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        if us.is_finite() && us > 0.0 {
            us as u64
        } else {
            0
        }
    };
    let mut summary = TrackingSummary::default();
    let mut g0: Option<[f64; 2]> = None;
    let mut metrics = crate::core::metrics::TrackingMetrics::new();
    let mut first_engaged: Option<f64> = None;
    let mut feed_start: Option<f64> = None;
    let mut last_feed = 0.0;
    // The stroke: from the first cycle that feeds (Feed mode, ḋ ≠ 0) to the last one; the
    // tracking bounds are about the pile while it is being driven.
    let feeding = |t: u64| {
        let (mode, rate) = status_at(t);
        feeds_on_bus(mode, rate)
    };
    let stroke_start = trace.iter().map(t_us).find(|t| feeding(*t));
    let stroke_end = trace.iter().rev().map(t_us).find(|t| feeding(*t));
    for r in trace {
        let mode = mode_at(t_us(r));
        if first_engaged.is_none() && matches!(mode, DaemonMode::Align | DaemonMode::Feed) {
            first_engaged = Some(r.time_s);
        }
        let in_stroke =
            matches!((stroke_start, stroke_end), (Some(a), Some(b)) if (a..=b).contains(&t_us(r)));
        if in_stroke {
            let g_0 = *g0.get_or_insert(r.grip_m);
            feed_start.get_or_insert(r.time_s);
            last_feed = r.time_s;
            metrics.push_point(theta_d_rad, g_0, r.grip_m, r.theta_rad);
        }
        summary.final_depth_m = r.depth_m;
    }
    let figures = metrics.figures();
    summary.lateral_max_m = figures.lateral_max_m;
    summary.lateral_rms_m = figures.lateral_rms_m;
    summary.orientation_max_rad = figures.orientation_max_rad;
    summary.orientation_rms_rad = figures.orientation_rms_rad;
    summary.fed_m = figures.fed_m;
    if let (Some(e), Some(f)) = (first_engaged, feed_start) {
        summary.align_s = f - e;
        summary.feed_s = last_feed - f;
    }
    // Valve commands outside Align/Feed must be zero.
    for (t, frame) in frames {
        // Either profile's command frames: ValveCmd, or one AxValveCmd per section.
        let worst = match can::decode_with(frame, addresses, integrity) {
            Ok(Message::ValveCommand(cmd)) => {
                cmd.current_ma.iter().fold(0.0_f64, |a, c| a.max(c.abs()))
            }
            Ok(Message::AxValveCommand(_, cmd)) => cmd.extend_ma.max(cmd.retract_ma),
            _ => continue,
        };
        if !matches!(
            mode_at(*t),
            DaemonMode::Align | DaemonMode::Feed | DaemonMode::SemiAuto
        ) {
            summary.current_outside_drive_ma = summary.current_outside_drive_ma.max(worst);
        }
    }
    summary
}

/// `sheetpilerd simulate`: runs the scripted stroke, writes the outputs, prints a summary.
///
/// # Errors
/// Configuration errors (exit 78), output errors (73), a failed tracking check (1).
pub fn run(options: &SimulateOptions) -> Result<SimulationResult, DaemonError> {
    let mut config = super::load_config(options.config.as_deref())?;
    if options.feed_forward {
        config.controller.feed_forward.enabled = true;
    } else {
        super::matrix::apply_law(&mut config, super::matrix::Law::Pid);
    }
    let mut params = match &options.plant_config {
        Some(path) => PlantParams::load(path).map_err(|e| {
            DaemonError::Config(
                crate::core::validate::ConfigError::Inconsistent {
                    key: format!("plant config {}", path.display()),
                    reason: e.to_string(),
                }
                .into(),
            )
        })?,
        None => {
            // The built-in plant's valve driver speaks what the daemon's config says.
            let mut p = PlantParams::default();
            p.driver.profile = config.bus.valve_driver_profile;
            p.driver.integrity = config.bus.valve_integrity;
            p
        }
    };
    // A plant config whose driver speaks another protocol would refuse every command, and
    // the lock-step would wait out each cycle's command timeout: refuse it, naming both.
    if params.driver.profile != config.bus.valve_driver_profile
        || params.driver.integrity != config.bus.valve_integrity
    {
        return Err(DaemonError::Config(
            crate::core::validate::ConfigError::Inconsistent {
                key: "driver.profile / driver.integrity (plant config)".to_owned(),
                reason: format!(
                    "the plant's valve driver speaks {} / {:?}, the daemon's bus.valve_driver_profile / bus.valve_integrity say {} / {:?}",
                    params.driver.profile.name(),
                    params.driver.integrity,
                    config.bus.valve_driver_profile.name(),
                    config.bus.valve_integrity
                ),
            }
            .into(),
        ));
    }
    params.seed = options.seed;
    let script = OperatorScript::default();
    let duration_s = script.end_s() + 2.0;
    if options.progress {
        println!(
            "sheetpiler simulation: {} plant, operator script of {duration_s:.0} s (engage, align, feed 3 m/min for 44 s, release), feed-forward {}",
            if options.realtime {
                "real-time"
            } else {
                "lock-step"
            },
            if options.feed_forward {
                "on"
            } else {
                "off (PID-only baseline)"
            }
        );
    }
    let result = if options.realtime {
        config.cycle.trigger = CycleTrigger::Timer;
        let period_s = f64::from(config.cycle.period_ms) / 1000.0;
        let stall = options.stall_after_s.map(|s| {
            let n = (s / period_s).round().clamp(0.0, 8.64e6);
            #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            let cycles = n as u64;
            cycles
        });
        run_on_own_runtime(
            DaemonNode::new(config)?,
            params,
            Operator::Script(script),
            &[],
            duration_s,
            Clock::RealTime,
            RunOptions {
                max_cycles: None,
                stall_after_cycles: stall,
            },
        )?
        .0
    } else {
        run_lockstep(config, params, script, duration_s)?
    };
    write_outputs(&options.out_dir, &result)?;
    let s = &result.summary;
    if options.progress {
        println!(
            "  feed began {:.2} s after engagement; fed {:.3} m in {:.1} s; final pile depth {:.2} m",
            s.align_s, s.fed_m, s.feed_s, s.final_depth_m
        );
        println!(
            "  grip point off the line: max {:.2} mm, RMS {:.2} mm (bounds 20 / 5 mm)",
            s.lateral_max_m * 1e3,
            s.lateral_rms_m * 1e3
        );
        println!(
            "  pile orientation error:  max {:.3}°, RMS {:.3}° (bounds 0.15° / 0.05°)",
            s.orientation_max_rad.to_degrees(),
            s.orientation_rms_rad.to_degrees()
        );
        println!(
            "  as the daemon measured it: off the line max {:.2} mm, RMS {:.2} mm; orientation max {:.3}°, RMS {:.3}°",
            s.measured.lateral_max_m * 1e3,
            s.measured.lateral_rms_m * 1e3,
            s.measured.orientation_max_rad.to_degrees(),
            s.measured.orientation_rms_rad.to_degrees()
        );
        println!(
            "  wrote {}/trace.csv, frames.log, tracking.svg",
            options.out_dir.display()
        );
    }
    let violations = s.violations(1.9);
    // The same verdict on either clock: a missed bound is exit status 1.
    if !violations.is_empty() {
        return Err(DaemonError::Check(violations.join("; ")));
    }
    Ok(result)
}

fn output_err(path: &Path, e: impl std::fmt::Display) -> DaemonError {
    DaemonError::Output {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Writes `trace.csv`, `frames.log` (candump -L format) and `tracking.svg` into `dir`.
///
/// # Errors
/// [`DaemonError::Output`] naming the file.
pub fn write_outputs(dir: &Path, result: &SimulationResult) -> Result<(), DaemonError> {
    std::fs::create_dir_all(dir).map_err(|e| output_err(dir, e))?;
    let trace_path = dir.join("trace.csv");
    let file = std::fs::File::create(&trace_path).map_err(|e| output_err(&trace_path, e))?;
    let mut writer = crate::plant::TraceWriter::new(std::io::BufWriter::new(file))
        .map_err(|e| output_err(&trace_path, e))?;
    for row in &result.trace {
        writer.write(row).map_err(|e| output_err(&trace_path, e))?;
    }
    writer
        .into_inner()
        .and_then(|mut w| w.flush())
        .map_err(|e| output_err(&trace_path, e))?;

    let frames_path = dir.join("frames.log");
    let mut log = String::new();
    for (t_us, frame) in &result.frames {
        log.push_str(&super::candump::format_line(*t_us, "mem0", frame));
        log.push('\n');
    }
    std::fs::write(&frames_path, log).map_err(|e| output_err(&frames_path, e))?;

    let svg_path = dir.join("tracking.svg");
    super::plot::tracking_svg(&svg_path, result).map_err(|e| output_err(&svg_path, e))
}
