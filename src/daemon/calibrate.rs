//! `sheetpilerd calibrate valves`, `calibrate sensors` and `calibrate linkage` on the live
//! bus: the daemon's node in commissioning ([`DaemonNode::start_commissioning`],
//! [`DaemonNode::start_zeroing`], [`DaemonNode::start_linkage`]) on SocketCAN, the core's
//! hold-to-run [`Sequencer`] stepping one valve at a time or sweeping one joint at a time, or
//! its [`Zeroing`] averaging the sensors in a measured posture, then the calibration overlay.
//!
//! This module holds what the live procedure and the plant model's (`--plant`,
//! [`super::commission`], feature `sim`) share: the identification's settings per valve, the
//! postures the technician is asked for, the motion guards from the configuration, the
//! terminal lines, and the overlay written from the fits.

use std::fmt::Display;
use std::path::PathBuf;

use super::DaemonError;
use super::config::DaemonConfig;
use super::node::DaemonNode;
use super::overlay::{self, CalibrationOverlay, MachineIdentity};
use crate::core::commission::{Event, Guards, Outcome, Sequencer, Task, TaskError, TaskKind};
use crate::core::flow_id::{FlowFitError, FlowModel};
use crate::core::linkage::{self, FitLimits, LinkageError, LinkageFit, SweepConfig};
use crate::core::per_joint::PerJoint;
use crate::core::sensor_zero::{SENSOR_NAMES, ZeroConfig, ZeroEvent, Zeroing, is_inclinometer};
use crate::core::swing_id::{SwingConfig, SwingFit};
use crate::core::valve_id::{Direction, ValveFit, ValveIdConfig};

/// The valve channels' names, in channel order (0 boom, 1 arm, 2 tilt).
pub const VALVE_NAMES: [&str; 3] = ["boom", "arm", "tilt"];

/// Largest cylinder speed while a valve is identified, m/s: steps near the dead band move
/// the cylinders at a few mm/s, so 50 mm/s means a wrong valve, wire or configuration.
pub const MAX_SPEED_M_PER_S: f64 = 0.05;

/// The boom's gain steps above its start current, mA: its speed gain is the secant between
/// them. The start steps lie on the bend of the flow just above the start current (the toe's
/// soil first has to break free as the boom lifts), where their slope read the boom's gain
/// 8–21 % high on 5 of 10 machines (`tests/valve_identification.rs`); +40 mA is 5 % of the
/// spool's span above it, past the bend, and the two together add some 25 mm of travel. The
/// tilt keeps the slope over its start steps: gain steps swing the hanging pile.
pub const BOOM_GAIN_OFFSETS_MA: (f64, f64) = (40.0, 80.0);

/// The arm's gain steps above its start current, mA, for its flow balance. Its start steps
/// open the edges by 2–14 mA only, so the balance had little lever on the gain (within 3 % on
/// 28 of 40 sections, worst 6.1 %); two steps 20 and 40 mA above give it one (39 of 40, worst
/// 3.005 %, `tests/valve_identification.rs`). The balance takes the soil's growing load from
/// the chamber pressures, so the extra travel through the soil does not bias it; the secant
/// between the two steps' speeds it does (arm worst 23 %), so the arm's speed gain stays the
/// slope over its start steps.
pub const ARM_GAIN_OFFSETS_MA: (f64, f64) = (20.0, 40.0);

/// The arm's wait at zero current before its retract's drift counts, s: the extend's gain
/// steps push the toe further into the soil, which pushes the arm back for a while after;
/// with the 1 s of the other sections the retract's first step (70 % of the start current)
/// already moved on some of the 20 test machines, and with 2 s still; with 3 s on none, so
/// 4 s.
pub const ARM_RETRACT_DRIFT_SETTLE_S: f64 = 4.0;

/// The settings for valve channel `valve` in `direction` around the data sheet's dead band:
/// boom and arm as [`ValveIdConfig::around`], the boom with two gain steps
/// [`BOOM_GAIN_OFFSETS_MA`] above its start current (its speed gain their secant), the arm
/// with [`ARM_GAIN_OFFSETS_MA`] for its flow balance only, its retract after
/// [`ARM_RETRACT_DRIFT_SETTLE_S`] at rest; the tilt, identified with the pile hanging (the
/// soil holds it otherwise), slower against the swing (1 s settling, 2 s averaging, from 80 %
/// of the data sheet, 80 mm of travel). `flow` (boom and arm, where the chamber pressures are
/// heard) adds the flow balance ([`flow_model`]).
#[must_use]
pub fn settings(
    valve: usize,
    direction: Direction,
    deadband_ma: f64,
    flow: Option<FlowModel>,
) -> ValveIdConfig {
    let base = ValveIdConfig {
        flow,
        ..ValveIdConfig::around(deadband_ma)
    };
    let boom = ValveIdConfig {
        gain_offsets_ma: Some(BOOM_GAIN_OFFSETS_MA),
        ..base
    };
    let arm = ValveIdConfig {
        gain_offsets_ma: Some(ARM_GAIN_OFFSETS_MA),
        secant_gain: false,
        ..base
    };
    match (valve, direction) {
        (0, _) => boom,
        (1, Direction::Extend) => arm,
        (1, Direction::Retract) => ValveIdConfig {
            drift_settle_s: ARM_RETRACT_DRIFT_SETTLE_S,
            ..arm
        },
        (2, _) => ValveIdConfig {
            start_ma: 0.8 * deadband_ma,
            settle_s: 1.0,
            drift_settle_s: 3.0,
            dwell_s: 2.0,
            max_travel_m: 0.08,
            ..base
        },
        _ => base,
    }
}

/// The posture valve channel `valve` is identified in, as the technician is asked for it:
/// boom and arm with the pile's toe in the ground (a small, steady load), the tilt with the
/// pile hanging clear (the soil holds it otherwise).
#[must_use]
pub const fn posture(valve: usize) -> &'static str {
    if valve == 2 {
        "the pile gripped and hanging, its toe about 0.3 m above the ground, nothing in reach of it"
    } else {
        "the pile gripped, its toe about 0.3 m in the ground, the cylinders away from their end stops"
    }
}

/// The tasks for `valves` (channel numbers, in channel order, each once): extend (a positive
/// coil current) then retract, starting from the configuration's start current of that coil
/// direction; a valve whose posture differs from the one before waits for a fresh press.
#[must_use]
pub fn tasks(config: &DaemonConfig, valves: &[usize]) -> Vec<Task> {
    let v = &config.controller.valves;
    let mut out = Vec::new();
    let mut last_posture: Option<&str> = None;
    for (valve, cfg) in [&v.boom, &v.arm, &v.tilt].into_iter().enumerate() {
        if !valves.contains(&valve) {
            continue;
        }
        let new_posture = last_posture.is_some_and(|p| p != posture(valve));
        last_posture = Some(posture(valve));
        for (k, direction) in [Direction::Extend, Direction::Retract]
            .into_iter()
            .enumerate()
        {
            let [extend_ma, retract_ma] = cfg.deadbands_ma();
            let deadband_ma = if direction == Direction::Extend {
                extend_ma
            } else {
                retract_ma
            };
            out.push(Task {
                valve,
                direction,
                kind: TaskKind::Valve(settings(
                    valve,
                    direction,
                    deadband_ma,
                    flow_model(config, valve),
                )),
                new_posture: new_posture && k == 0,
            });
        }
    }
    out
}

/// The flow balance's model of valve channel `valve` from `config`: the cylinder's areas
/// and lengths, `[commissioning] supply_bar`, `tank_bar` and `hose_volume_l`, the valve's
/// nominal drop; `None` for the tilt (no transmitters) or without a configured supply.
#[must_use]
pub fn flow_model(config: &DaemonConfig, valve: usize) -> Option<FlowModel> {
    let (supply_pa, tank_pa) = config.commissioning.pressures_pa()?;
    let c = &config.controller;
    let (joint, dp_nom_bar) = match valve {
        0 => (&c.joints.boom, c.valves.boom.dp_nom_bar),
        1 => (&c.joints.arm, c.valves.arm.dp_nom_bar),
        _ => return None,
    };
    let cyl = crate::core::hydraulics::Cylinder::from_config(&joint.cylinder);
    Some(FlowModel {
        cap_area_m2: cyl.cap_area_m2(),
        rod_area_m2: cyl.annulus_area_m2(),
        supply_pa,
        tank_pa,
        nominal_drop_pa: dp_nom_bar * 1e5,
        retracted_m: joint.cylinder.retracted_m,
        stroke_m: joint.cylinder.stroke_m,
        hose_volume_m3: config.commissioning.hose_volume_l() * 1e-3,
    })
}

/// The motion guards from the configuration: each cylinder's end stops and end margin, and
/// [`MAX_SPEED_M_PER_S`].
#[must_use]
pub fn guards(config: &DaemonConfig) -> Guards {
    let j = &config.controller.joints;
    let cyl = [&j.boom.cylinder, &j.arm.cylinder, &j.tilt.cylinder];
    Guards {
        range_m: cyl.map(|c| (c.retracted_m, c.retracted_m + c.stroke_m)),
        end_margin_m: cyl.map(|c| c.end_margin_m),
        max_speed_m_per_s: MAX_SPEED_M_PER_S,
    }
}

fn direction_name(direction: Direction) -> &'static str {
    match direction {
        Direction::Extend => "extend",
        Direction::Retract => "retract",
    }
}

/// Says what happened (one line, to the log: the terminal of `calibrate`, the journal).
pub fn log_event(seq: &Sequencer, event: &Event) {
    let n = seq.tasks().len();
    let name = |index: usize| {
        seq.tasks().get(index).map_or_else(
            || "?".to_owned(),
            |t| {
                format!(
                    "{} {} ({} of {n})",
                    VALVE_NAMES.get(t.valve).copied().unwrap_or("?"),
                    direction_name(t.direction),
                    index + 1
                )
            },
        )
    };
    match *event {
        Event::Waiting {
            index,
            release_first,
        } => {
            let Some(t) = seq.tasks().get(index) else {
                return;
            };
            let (posture, verb) = match t.kind {
                TaskKind::Valve(_) => (posture(t.valve), "identify"),
                TaskKind::Sweep(_) => (LINKAGE_POSTURE, "sweep"),
                TaskKind::Swing(_) => (SWING_POSTURE, "pulse"),
            };
            if release_first {
                tracing::warn!(
                    "calibrate: release enable, then set the posture: {posture}; press and hold enable to {verb} {}",
                    name(index)
                );
            } else if let TaskKind::Sweep(c) = t.kind {
                tracing::info!(
                    "calibrate: with {posture}, press and hold enable to sweep {}: the cylinder will {} by up to {:.0} mm (less near its end stop) at {:.0} mm/s, from {:.0} mA up to at most {:.0} mA; release enable to stop at once",
                    name(index),
                    direction_name(t.direction),
                    c.travel_m * 1e3,
                    c.speed_m_per_s * 1e3,
                    c.start_ma,
                    c.max_ma
                );
            } else if let TaskKind::Swing(c) = t.kind {
                tracing::info!(
                    "calibrate: with {posture}, press and hold enable for the swing test: once the pile hangs still ({:.2} deg for {:.0} s), the tilt current ramps from {:.0} mA (at most to {:.0} mA) until the cylinder extends at {:.0} mm/s, holds for {:.2} s, then zero current for {:.0} s while the pile swings; keep holding enable throughout, release it to stop at once",
                    c.still_rad.to_degrees(),
                    c.still_s,
                    c.ramp_from_ma,
                    c.max_ma,
                    c.pulse_speed_m_per_s * 1e3,
                    c.pulse_s,
                    c.observe_s
                );
            } else if let TaskKind::Valve(c) = t.kind {
                tracing::info!(
                    "calibrate: with {}, press and hold enable to identify {}: the cylinder will {} by at most {:.0} mm, in {:.0} mA steps from {:.0} mA up to {:.0} mA; release enable to stop at once",
                    posture,
                    name(index),
                    direction_name(t.direction),
                    c.max_travel_m * 1e3,
                    c.step_ma,
                    c.start_ma,
                    c.max_ma
                );
            }
        }
        Event::Started { index } => match seq.tasks().get(index).map(|t| t.kind) {
            Some(TaskKind::Valve(c)) => tracing::info!(
                "calibrate: {}: zero current for {:.1} s (the drift), then the steps",
                name(index),
                c.drift_settle_s + c.dwell_s
            ),
            Some(TaskKind::Sweep(_)) | None => {
                tracing::info!("calibrate: {}: sweeping", name(index));
            }
            Some(TaskKind::Swing(_)) => tracing::info!(
                "calibrate: swing test: waiting for the pile to hang still, then the pulse"
            ),
        },
        Event::Step { index, current_ma } => {
            tracing::info!("calibrate: {}: step {current_ma:.0} mA", name(index));
        }
        Event::Released { index } => tracing::warn!(
            "calibrate: enable released: zero current; {} starts again on the next press",
            name(index)
        ),
        Event::Finished {
            index,
            result: Ok(Outcome::Swept { samples }),
        } => tracing::info!("calibrate: {}: swept, {samples} samples", name(index)),
        Event::Finished {
            result: Ok(Outcome::Swing(fit)),
            ..
        } => tracing::info!(
            "calibrate: swing test: period {:.3} s, damping ratio {:.4} over {} periods",
            fit.period_s,
            fit.damping_ratio,
            fit.cycles
        ),
        Event::Finished {
            index,
            result: Ok(Outcome::Valve(fit)),
        } => tracing::info!(
            "calibrate: {}: start current {:.1} mA (between {:.0} and {:.0} mA)",
            name(index),
            fit.start_current_ma,
            fit.bracket_ma.0,
            fit.bracket_ma.1
        ),
        Event::Finished {
            index,
            result: Err(e),
        } => tracing::warn!("calibrate: {}: not done: {e}", name(index)),
        Event::Blocked(Some(fault)) => tracing::warn!(
            "calibrate: fault {fault}: nothing moves until it clears (see DM1 and the log)"
        ),
        Event::Blocked(None) => tracing::info!("calibrate: the fault has cleared"),
        Event::Aborted(why) => {
            tracing::error!("calibrate: aborted with zero current: {why}");
        }
        Event::Done => tracing::info!("calibrate: every direction has its result"),
    }
}

/// The sequence's results per valve, extend (a positive coil current) then retract, as the
/// overlay keeps them.
#[must_use]
pub fn fits_by_valve(seq: &Sequencer) -> PerJoint<[Result<ValveFit, TaskError>; 2]> {
    let mut out: [[Result<ValveFit, TaskError>; 2]; 3] = [[Err(TaskError::NotRun); 2]; 3];
    for (task, result) in seq.tasks().iter().zip(seq.results()) {
        let k = usize::from(task.direction == Direction::Retract);
        if let Some(slot) = out.get_mut(task.valve).and_then(|pair| pair.get_mut(k)) {
            *slot = result.and_then(|o| o.valve_fit().ok_or(TaskError::NotRun));
        }
    }
    PerJoint::from(out)
}

/// Prints each valve direction's fit (or why not) and returns how many were identified.
pub fn print_fits<E: Display>(fits: &PerJoint<[Result<ValveFit, E>; 2]>) -> usize {
    let mut identified = 0;
    for (name, pair) in VALVE_NAMES.iter().zip(fits.iter()) {
        for (direction, fit) in ["extend", "retract"].into_iter().zip(pair) {
            match fit {
                Ok(f) => {
                    identified += 1;
                    let gain = match (f.gain_m_per_s_per_ma, f.secant) {
                        (Some(g), false) => format!("gain {:.4} mm/s per mA", g * 1e3),
                        (Some(g), true) => {
                            format!("gain {:.4} mm/s per mA (between the gain steps)", g * 1e3)
                        }
                        (None, false) => {
                            "gain not identified (speeds not on a rising line)".to_owned()
                        }
                        (None, true) => {
                            "gain not identified (the gain steps did not rise)".to_owned()
                        }
                    };
                    println!(
                        "{name:<4} {direction:<7} start current {:.1} mA (between {:.0} and {:.0} mA), {gain}, {} moving steps, residual {:.3} mm/s",
                        f.start_current_ma,
                        f.bracket_ma.0,
                        f.bracket_ma.1,
                        f.points,
                        f.residual_m_per_s * 1e3
                    );
                    match f.flow {
                        Ok(flow) => println!(
                            "{name:<4} {direction:<7} flow gain {:.4} L/min per mA at the nominal drop (opening from {:.1} mA), flow balance residual {:.1} % over {} moving and {} still steps",
                            flow.gain_l_per_min_per_ma,
                            flow.start_ma,
                            100.0 * flow.relative_residual,
                            flow.steps.0,
                            flow.steps.1
                        ),
                        Err(FlowFitError::NotConfigured) => {}
                        Err(e) => println!("{name:<4} {direction:<7} {e}"),
                    }
                }
                Err(e) => println!(
                    "{name:<4} {direction:<7} not identified: {e} (the configured start current stays)"
                ),
            }
        }
    }
    identified
}

/// A file that could not be written (73), named.
fn output_error(path: &std::path::Path, e: &dyn Display) -> DaemonError {
    DaemonError::Output {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Writes one report file and says so.
fn write_report_file(path: &std::path::Path, text: &str) -> Result<(), DaemonError> {
    std::fs::write(path, text).map_err(|e| output_error(path, &e))?;
    println!("wrote {}", path.display());
    Ok(())
}

/// Writes the valve fits' report into `dir`: `valves-steps.csv` (each identified
/// direction's moving steps, the start current and the line through them), `valves-flow.csv`
/// (each direction's flow gain from the chamber pressures, or why there is none) and, with
/// feature `sim`, `valves.svg` (speed against current per direction).
///
/// # Errors
/// A file that cannot be written (73).
pub fn write_valve_report<E>(
    dir: &std::path::Path,
    fits: &PerJoint<[Result<ValveFit, E>; 2]>,
) -> Result<(), DaemonError> {
    use std::fmt::Write as _;
    std::fs::create_dir_all(dir).map_err(|e| output_error(dir, &e))?;
    let mut csv = String::from(
        "valve,direction,current_ma,speed_mm_per_s,start_current_ma,slope_mm_per_s_per_ma,intercept_mm_per_s\n",
    );
    let mut panels = Vec::new();
    // The flow balance's result per direction, or why there is none.
    let mut flow = String::from(
        "valve,direction,flow_gain_l_per_min_per_ma,opening_ma,relative_residual,bulk_modulus_gpa,moving_steps,still_steps,note\n",
    );
    for (name, pair) in VALVE_NAMES.iter().zip(fits.iter()) {
        for (direction, fit) in ["extend", "retract"].into_iter().zip(pair) {
            let Ok(f) = fit else { continue };
            let _ = match f.flow {
                Ok(g) => writeln!(
                    flow,
                    "{name},{direction},{:.5},{:.1},{:.4},{:.3},{},{},",
                    g.gain_l_per_min_per_ma,
                    g.start_ma,
                    g.relative_residual,
                    g.bulk_modulus_pa * 1e-9,
                    g.steps.0,
                    g.steps.1
                ),
                Err(e) => writeln!(flow, "{name},{direction},,,,,,,\"{e}\""),
            };
            for &(i, v) in f.steps.iter().take(f.points) {
                let _ = writeln!(
                    csv,
                    "{name},{direction},{i:.1},{:.4},{:.1},{:.6},{:.4}",
                    v * 1e3,
                    f.start_current_ma,
                    f.line.0 * 1e3,
                    f.line.1 * 1e3
                );
            }
            panels.push((format!("{name} {direction}"), f));
        }
    }
    write_report_file(&dir.join("valves-steps.csv"), &csv)?;
    write_report_file(&dir.join("valves-flow.csv"), &flow)?;
    #[cfg(feature = "sim")]
    if !panels.is_empty() {
        let path = dir.join("valves.svg");
        super::fit_report::valves_svg(&path, &panels).map_err(|e| output_error(&path, &e))?;
        println!("wrote {}", path.display());
    }
    #[cfg(not(feature = "sim"))]
    let _ = panels;
    Ok(())
}

/// Prints the fits and writes them as the overlay's valve section ([`store`]).
///
/// # Errors
/// No direction identified, or [`store`]'s.
pub fn write_overlay<E: Display>(
    config: &DaemonConfig,
    fits: &PerJoint<[Result<ValveFit, E>; 2]>,
    source: String,
    out: Option<PathBuf>,
) -> Result<PathBuf, DaemonError> {
    let identified = print_fits(fits);
    if identified == 0 {
        return Err(DaemonError::Check(
            "no valve direction was identified: no overlay written".into(),
        ));
    }
    let valves = CalibrationOverlay::from_fits(
        MachineIdentity::of(config),
        String::new(),
        String::new(),
        fits,
    )
    .valves;
    let (path, applied) = store(config, source, out, |o| o.valves = valves)?;
    println!("on loading it the daemon sets: {}", applied.valve_summary());
    println!("({identified} of 6 valve directions identified)");
    Ok(path)
}

/// Writes the calibration overlay for the configuration's machine to `out` (else the
/// overlay's location for the configuration, else `calibration.toml` here) with `set`
/// applied: on top of the overlay already there when it is one of this machine (so
/// `calibrate valves` and `calibrate sensors` each replace their own section), else afresh.
/// Written to a temporary name and renamed, so a daemon never reads half a file. Returns the
/// path and what the overlay does on `config` (the daemon's log line on loading it).
///
/// # Errors
/// Values the daemon would refuse, or a file that cannot be written (73).
pub fn store(
    config: &DaemonConfig,
    source: String,
    out: Option<PathBuf>,
    set: impl FnOnce(&mut CalibrationOverlay),
) -> Result<(PathBuf, overlay::Applied), DaemonError> {
    let created = super::pilelog::iso_utc(
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64()),
    );
    let out = out
        .or_else(|| overlay::location(config).map(|(path, _)| path))
        .unwrap_or_else(|| PathBuf::from(overlay::FILE_NAME));
    let empty = PerJoint::splat([Err::<ValveFit, TaskError>(TaskError::NotRun); 2]);
    let fresh = CalibrationOverlay::from_fits(
        MachineIdentity::of(config),
        source.clone(),
        created.clone(),
        &empty,
    );
    let mut overlay = match std::fs::read_to_string(&out) {
        Ok(text) => match CalibrationOverlay::from_toml(&text) {
            Ok(old) if old.check(config).is_ok() => {
                println!("updating {} (its other section is kept)", out.display());
                old
            }
            Ok(_) | Err(_) => {
                println!(
                    "{} is not an overlay of this machine's: it is replaced",
                    out.display()
                );
                fresh
            }
        },
        Err(_) => fresh,
    };
    overlay.created = created;
    overlay.source = source;
    set(&mut overlay);
    // Refuse to write what the daemon would refuse to read: applied to the configuration
    // as the daemon will apply it on loading (the overlay's checks, then the whole
    // configuration's validation). `config` already holds the overlay's other sections
    // (the step measured against them), so only this step's share of the result is news.
    let applied = overlay
        .apply(&out, &mut config.clone())
        .map_err(|e| DaemonError::Check(format!("the measured values are not usable: {e}")))?;
    let text = overlay.to_toml().map_err(|e| output_error(&out, &e))?;
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| output_error(&out, &e))?;
    }
    let tmp = out.with_extension("toml.tmp");
    std::fs::write(&tmp, text).map_err(|e| output_error(&out, &e))?;
    std::fs::rename(&tmp, &out).map_err(|e| output_error(&out, &e))?;
    println!(
        "wrote {} for unit_number `{}`, serial_number `{}`",
        out.display(),
        config.j1939.unit_number,
        config.j1939.serial_number
    );
    Ok((out, applied))
}

/// What `sheetpilerd calibrate valves` (live) runs with.
#[derive(Debug, Clone)]
pub struct LiveOptions {
    /// Daemon configuration (the machine's identity, its data-sheet start currents, the
    /// bus); the embedded default when `None`.
    pub config: Option<PathBuf>,
    /// SocketCAN interface, instead of the configuration's `bus.interface`.
    pub interface: Option<String>,
    /// Valve channels to identify (0 boom, 1 arm, 2 tilt).
    pub valves: Vec<usize>,
    /// Where the overlay goes (as [`write_overlay`]).
    pub out: Option<PathBuf>,
    /// Where the report goes ([`write_valve_report`]), if anywhere.
    pub report: Option<PathBuf>,
}

/// The node for a commissioning run of `valves` on `config`: the sequence of
/// [`tasks`] under [`guards`].
///
/// # Errors
/// The node's configuration error, or no valve to identify.
pub fn commissioning_node(
    config: DaemonConfig,
    valves: &[usize],
) -> Result<DaemonNode, DaemonError> {
    let tasks = tasks(&config, valves);
    if tasks.is_empty() {
        return Err(DaemonError::Check("no valve to identify".into()));
    }
    let guards = guards(&config);
    let mut node = DaemonNode::new(config)?;
    node.start_commissioning(Sequencer::new(tasks, guards));
    Ok(node)
}

/// The overlay from a node whose commissioning is over: refused (nothing written) when the
/// sequence was aborted or never finished.
///
/// # Errors
/// An aborted or unfinished sequence, or [`write_overlay`]'s.
pub fn finish(
    node: &DaemonNode,
    source: String,
    out: Option<PathBuf>,
    report: Option<&std::path::Path>,
) -> Result<PathBuf, DaemonError> {
    let Some(seq) = node.commissioning() else {
        return Err(DaemonError::Check("the node was not commissioning".into()));
    };
    let fits = fits_by_valve(seq);
    if let Some(dir) = report {
        write_valve_report(dir, &fits)?;
    }
    if let Err(e) = sequence_over(seq) {
        print_fits(&fits);
        return Err(e);
    }
    write_overlay(node.config(), &fits, source, out)
}

/// Refuses a sequence that was aborted or did not finish (nothing is written from it).
fn sequence_over(seq: &Sequencer) -> Result<(), DaemonError> {
    if let Some(why) = seq.aborted() {
        return Err(DaemonError::Check(format!(
            "calibration aborted ({why}): nothing written"
        )));
    }
    if !seq.is_over() {
        return Err(DaemonError::Check(
            "calibration stopped before every direction had its result: nothing written".into(),
        ));
    }
    Ok(())
}

/// The posture of `calibrate linkage`, as the technician is asked for it: every joint free
/// to move (the soil would hold the pile), room for the sweeps.
pub const LINKAGE_POSTURE: &str = "the piler empty, or the pile hanging with its toe at least 3 m above the ground (the boom's sweep lowers it some 2.5 m), nothing within reach of the boom, the arm or the pile";

/// Each cylinder's sweep either side of where it starts, m (boom, arm, tilt): some 15° of
/// each joint either way, enough to pin its triangle down ([`crate::core::linkage::fit`]
/// refuses less).
pub const SWEEP_TRAVEL_M: [f64; 3] = [0.3, 0.3, 0.12];

/// The sweep tasks for `joints` (channel numbers, each once, in channel order): extend by
/// the travel, retract by twice it, extend back to where the first started (each stretch
/// swept once each way, so that the sensors' different lags cancel; each clipped at the end
/// margin and the joint's range), from the configuration's start current of that coil
/// direction, all in [`LINKAGE_POSTURE`].
#[must_use]
pub fn linkage_tasks(config: &DaemonConfig, joints: &[usize]) -> Vec<Task> {
    let v = &config.controller.valves;
    let j = &config.controller.joints;
    let mut out = Vec::new();
    for (valve, ((cfg, joint), travel_m)) in [&v.boom, &v.arm, &v.tilt]
        .into_iter()
        .zip([&j.boom, &j.arm, &j.tilt])
        .zip(SWEEP_TRAVEL_M)
        .enumerate()
    {
        // The joint's end stops are at its working range: the sweep keeps 2° from them.
        let margin_deg = 2.0;
        let phi_limits_rad = (
            (joint.phi_min_deg + margin_deg).to_radians(),
            (joint.phi_max_deg - margin_deg).to_radians(),
        );
        if !joints.contains(&valve) {
            continue;
        }
        for (direction, times, to_start) in [
            (Direction::Extend, 1.0, false),
            (Direction::Retract, 2.0, false),
            (Direction::Extend, 1.0, true),
        ] {
            let [extend_ma, retract_ma] = cfg.deadbands_ma();
            let start_ma = if direction == Direction::Extend {
                extend_ma
            } else {
                retract_ma
            };
            out.push(Task {
                valve,
                direction,
                kind: TaskKind::Sweep(SweepConfig {
                    phi_limits_rad,
                    to_start,
                    ..SweepConfig::around(start_ma, times * travel_m)
                }),
                new_posture: false,
            });
        }
    }
    out
}

/// The node for a linkage sweep of `joints` on `config` ([`linkage_tasks`] under
/// [`guards`]).
///
/// # Errors
/// The node's configuration error, or no joint to sweep.
pub fn linkage_node(config: DaemonConfig, joints: &[usize]) -> Result<DaemonNode, DaemonError> {
    let tasks = linkage_tasks(&config, joints);
    if tasks.is_empty() {
        return Err(DaemonError::Check("no joint to sweep".into()));
    }
    let guards = guards(&config);
    let mut node = DaemonNode::new(config)?;
    node.start_linkage(Sequencer::new(tasks, guards));
    Ok(node)
}

/// Each joint's fit from a finished sweep (`None`: the joint was not swept), against the
/// node's configured pins as the drawing.
#[must_use]
pub fn linkage_fits(
    node: &DaemonNode,
    limits: &FitLimits,
) -> [Option<Result<LinkageFit, LinkageError>>; 3] {
    let j = &node.config().controller.joints;
    let drawings = [&j.boom, &j.arm, &j.tilt];
    let Some(seq) = node.commissioning() else {
        return [None, None, None];
    };
    std::array::from_fn(|valve| {
        let swept = seq.tasks().iter().any(|t| t.valve == valve);
        let drawing = drawings.get(valve)?;
        swept.then(|| linkage::fit(drawing, seq.sweep_samples(valve), limits))
    })
}

/// Prints each joint's fit (or why not) and returns how many were fitted.
pub fn print_linkage_fits(fits: &[Option<Result<LinkageFit, LinkageError>>; 3]) -> usize {
    let mut fitted = 0;
    for (name, fit) in VALVE_NAMES.iter().zip(fits) {
        match fit {
            None => {}
            Some(Ok(f)) => {
                fitted += 1;
                println!(
                    "{name:<4} pin A [{:.4}, {:.4}] m ±{:.2} mm, pin B [{:.4}, {:.4}] m ±{:.2} mm (moved {:.1} / {:.1} mm from the configuration); residual RMS {:.3} mm, max {:.3} mm; {} samples over {:.1}..{:.1} deg; condition {:.0}",
                    f.pin_a_m[0],
                    f.pin_a_m[1],
                    f.pin_a_std_error_m * 1e3,
                    f.pin_b_m[0],
                    f.pin_b_m[1],
                    f.pin_b_std_error_m * 1e3,
                    f.moved_m[0] * 1e3,
                    f.moved_m[1] * 1e3,
                    f.rms_residual_m * 1e3,
                    f.max_residual_m * 1e3,
                    f.samples,
                    f.swept_rad.0.to_degrees(),
                    f.swept_rad.1.to_degrees(),
                    f.condition
                );
            }
            Some(Err(e)) => println!("{name:<4} not fitted: {e} (the configured pins stay)"),
        }
    }
    fitted
}

/// The overlay's linkage section from a node whose sweeps are over: refused (nothing
/// written) when the sequence was aborted or unfinished, or no joint was fitted.
///
/// # Errors
/// An aborted, unfinished or unfitted sweep, or [`store`]'s.
pub fn finish_linkage(
    node: &DaemonNode,
    source: String,
    out: Option<PathBuf>,
    report: Option<&std::path::Path>,
) -> Result<PathBuf, DaemonError> {
    let Some(seq) = node.commissioning() else {
        return Err(DaemonError::Check("the node was not sweeping".into()));
    };
    sequence_over(seq)?;
    let limits = FitLimits::default();
    let fits = linkage_fits(node, &limits);
    if let Some(dir) = report {
        write_linkage_report(dir, seq, &fits, &limits)?;
    }
    if print_linkage_fits(&fits) == 0 {
        return Err(DaemonError::Check(
            "no joint was fitted: no overlay written".into(),
        ));
    }
    let linkage = overlay::OverlayLinkage::from_fits(&fits);
    store(node.config(), source, out, |o| o.linkage = linkage).map(|(path, _)| path)
}

/// Writes the linkage report into `dir`: `linkage-samples.csv` (every sample of every joint
/// swept, with its residual when the joint was fitted) and, with feature `sim`,
/// `linkage.svg` (each fitted joint's residuals against its angle). Written whether or not
/// the fits were taken: a refused fit is when the technician needs it most.
///
/// # Errors
/// A file that cannot be written (73).
pub fn write_linkage_report(
    dir: &std::path::Path,
    seq: &Sequencer,
    fits: &[Option<Result<LinkageFit, LinkageError>>; 3],
    limits: &FitLimits,
) -> Result<(), DaemonError> {
    use std::fmt::Write as _;
    std::fs::create_dir_all(dir).map_err(|e| output_error(dir, &e))?;
    let mut csv = String::from("joint,phi_deg,z_m,residual_mm\n");
    for (valve, (name, fit)) in VALVE_NAMES.iter().zip(fits).enumerate() {
        let fit = fit.as_ref().and_then(|r| r.as_ref().ok());
        for s in seq.sweep_samples(valve) {
            let residual =
                fit.map_or_else(String::new, |f| format!("{:.4}", f.residual_m(s) * 1e3));
            let _ = writeln!(
                csv,
                "{name},{:.5},{:.6},{residual}",
                s.phi_rad.to_degrees(),
                s.z_m
            );
        }
    }
    write_report_file(&dir.join("linkage-samples.csv"), &csv)?;
    #[cfg(feature = "sim")]
    {
        let panels: Vec<super::fit_report::JointPanel<'_>> = VALVE_NAMES
            .iter()
            .zip(fits)
            .enumerate()
            .filter_map(|(valve, (name, fit))| {
                let fit = fit.as_ref()?.as_ref().ok()?;
                Some((*name, fit, seq.sweep_samples(valve)))
            })
            .collect();
        if !panels.is_empty() {
            let path = dir.join("linkage.svg");
            super::fit_report::linkage_svg(&path, &panels, limits)
                .map_err(|e| output_error(&path, &e))?;
            println!("wrote {}", path.display());
        }
    }
    #[cfg(not(feature = "sim"))]
    let _ = limits;
    Ok(())
}

/// The posture of `calibrate swing`, as the technician is asked for it: the pile hanging
/// free and plumb, clear of the ground and of anything else.
pub const SWING_POSTURE: &str = "the pile gripped and hanging plumb, its toe about 0.5 m above the ground, the vibrator off, nothing within reach of the pile";

/// The swing test's one task: the tilt pulsed once (extend) around its configured start
/// current ([`SwingConfig::around`]), in [`SWING_POSTURE`].
#[must_use]
pub fn swing_tasks(config: &DaemonConfig) -> Vec<Task> {
    let [extend_ma, _] = config.controller.valves.tilt.deadbands_ma();
    vec![Task {
        valve: 2,
        direction: Direction::Extend,
        kind: TaskKind::Swing(SwingConfig::around(extend_ma)),
        new_posture: false,
    }]
}

/// The node for the swing test on `config` ([`swing_tasks`] under [`guards`]).
///
/// # Errors
/// The node's configuration error.
pub fn swing_node(config: DaemonConfig) -> Result<DaemonNode, DaemonError> {
    let tasks = swing_tasks(&config);
    let guards = guards(&config);
    let mut node = DaemonNode::new(config)?;
    node.start_commissioning(Sequencer::new(tasks, guards));
    Ok(node)
}

/// The tilt joint's rate per unit spool fraction, rad/s, measured on the twin
/// (docs/robustness.md, "Why the hanging pile does not align"): × the tilt loop's kp, the
/// loop's gain that the swing's limit is compared with (kp 8: 8.4 rad/s).
pub const TILT_RATE_PER_UNIT_SPOOL_RAD_PER_S: f64 = 1.05;

/// What the swing's fit means for the control loops, as the technician reads it, against the
/// tilt loop of proportional gain `tilt_kp` (spool fraction per rad).
#[must_use]
pub fn swing_summary(fit: &SwingFit, tilt_kp: f64) -> String {
    let limit = fit.loop_gain_limit_per_s();
    let loop_gain = tilt_kp * TILT_RATE_PER_UNIT_SPOOL_RAD_PER_S;
    let verdict = if limit >= loop_gain {
        "above the tilt loop's, which can then align a hanging pile"
    } else {
        "below the tilt loop's, which drives a hanging pile's swing (align_swing): set the toe on the ground before engaging"
    };
    format!(
        "hanging swing: period {:.3} s ({:.2} Hz), damping ratio {:.4} over {} periods (envelope {:.3} -> {:.3} deg); a position loop through a valve stays stable with the pile hanging below 2*zeta*omega_n = {limit:.2} rad/s, against the tilt loop's {loop_gain:.1} rad/s (kp {tilt_kp}): {verdict}",
        fit.period_s,
        1.0 / fit.period_s,
        fit.damping_ratio,
        fit.cycles,
        fit.first_peak_rad.to_degrees(),
        fit.last_peak_rad.to_degrees()
    )
}

/// The swing test's result from a node whose sequence is over: printed with what it means
/// ([`swing_summary`]); with `report`, `swing.csv` (θ after the pulse) and `swing.txt` (the
/// summary) written there, whether or not there was a fit, and with feature `sim` and a fit
/// `swing.svg` ([`super::fit_report::swing_svg`]).
///
/// # Errors
/// An aborted or unfinished test, no fit (1), a report that cannot be written (73).
pub fn finish_swing(
    node: &DaemonNode,
    report: Option<&std::path::Path>,
) -> Result<SwingFit, DaemonError> {
    use std::fmt::Write as _;
    let Some(seq) = node.commissioning() else {
        return Err(DaemonError::Check("the node was not commissioning".into()));
    };
    sequence_over(seq)?;
    let result = seq
        .results()
        .first()
        .copied()
        .unwrap_or(Err(TaskError::NotRun));
    let tilt_kp = node.config().controller.pid.angular.tilt.kp;
    let summary = match result {
        Ok(Outcome::Swing(fit)) => Ok(fit),
        Ok(_) => Err("the task was not a swing test".to_owned()),
        Err(e) => Err(format!("swing test not done: {e}")),
    };
    if let Some(dir) = report {
        std::fs::create_dir_all(dir).map_err(|e| output_error(dir, &e))?;
        let mut csv = String::from("t_s,theta_deg\n");
        for (t, theta) in seq.swing_samples() {
            let _ = writeln!(csv, "{t:.3},{:.5}", theta.to_degrees());
        }
        write_report_file(&dir.join("swing.csv"), &csv)?;
        let text = match &summary {
            Ok(fit) => swing_summary(fit, tilt_kp),
            Err(e) => e.clone(),
        };
        write_report_file(&dir.join("swing.txt"), &format!("{text}\n"))?;
        #[cfg(feature = "sim")]
        if let Ok(fit) = &summary {
            let path = dir.join("swing.svg");
            super::fit_report::swing_svg(&path, seq.swing_samples(), fit)
                .map_err(|e| output_error(&path, &e))?;
            println!("wrote {}", path.display());
        }
    }
    match summary {
        Ok(fit) => {
            println!("{}", swing_summary(&fit, tilt_kp));
            Ok(fit)
        }
        Err(e) => Err(DaemonError::Check(e)),
    }
}

/// `sheetpilerd calibrate swing` on the live bus: the swing test while enable is held, then
/// its fit printed (and, with `report`, written). Runs with the machine's overlay applied
/// (the tilt's start current sets the pulse). Nothing goes into the overlay: the figure
/// tells the technician and the machine maker how much damping the machine has.
///
/// # Errors
/// A bad configuration or overlay (78), the bus (69), an aborted or interrupted test or no
/// fit (1), a report that cannot be written (73).
pub fn calibrate_swing_live(
    config: Option<&std::path::Path>,
    interface: Option<&str>,
    report: Option<&std::path::Path>,
) -> Result<SwingFit, DaemonError> {
    let (node, _) = run_live_sequence(
        config,
        interface,
        Measured::All,
        "swing",
        "test; hold enable throughout",
        swing_node,
    )?;
    finish_swing(&node, report)
}

/// What `sheetpilerd calibrate linkage` (live) runs with.
#[derive(Debug, Clone)]
pub struct LinkageOptions {
    /// Daemon configuration; the embedded default when `None`.
    pub config: Option<PathBuf>,
    /// SocketCAN interface, instead of the configuration's `bus.interface`.
    pub interface: Option<String>,
    /// Joints to sweep (0 boom, 1 arm, 2 tilt).
    pub joints: Vec<usize>,
    /// Where the overlay goes (as [`store`]).
    pub out: Option<PathBuf>,
    /// Where the report goes ([`write_linkage_report`]), if anywhere.
    pub report: Option<PathBuf>,
}

/// `sheetpilerd calibrate linkage` on the live bus: sweeps each joint slowly while enable is
/// held, then fits and writes each joint's pins. Runs with the machine's overlay applied (the
/// zeroed sensors are what the fit relies on; the valves' start currents start the sweeps).
///
/// # Errors
/// A bad configuration or overlay (78), the bus (69), an aborted or interrupted sweep or no
/// fit (1), an overlay that cannot be written (73).
pub fn calibrate_linkage_live(options: &LinkageOptions) -> Result<PathBuf, DaemonError> {
    let (node, source) = run_live_sequence(
        options.config.as_deref(),
        options.interface.as_deref(),
        Measured::All,
        "linkage",
        "sweeps; hold enable to move",
        |config| linkage_node(config, &options.joints),
    )?;
    finish_linkage(
        &node,
        source,
        options.out.clone(),
        options.report.as_deref(),
    )
}

/// `sheetpilerd calibrate valves` on the live bus: the hold-to-run sequence on SocketCAN,
/// then the overlay. Nothing moves until enable is pressed afresh; releasing it zeroes the
/// current in the next cycle; a fault while a valve is stepped aborts with zero current.
///
/// # Errors
/// A bad configuration (78), the bus (69), an aborted or interrupted sequence (1), an
/// overlay that cannot be written (73).
pub fn calibrate_live(options: &LiveOptions) -> Result<PathBuf, DaemonError> {
    let (node, source) = run_live_sequence(
        options.config.as_deref(),
        options.interface.as_deref(),
        Measured::AllButValves,
        "valves",
        "directions; hold enable to run each step",
        |config| commissioning_node(config, &options.valves),
    )?;
    finish(
        &node,
        source,
        options.out.clone(),
        options.report.as_deref(),
    )
}

/// Says what happened in a sensor zeroing (one line, to the log).
pub fn log_zero_event(z: &Zeroing, event: &ZeroEvent) {
    match *event {
        ZeroEvent::Waiting {
            release_first: true,
        } => tracing::warn!(
            "calibrate sensors: release enable; with the machine still in the measured posture (vibrator off), press and hold it"
        ),
        ZeroEvent::Waiting {
            release_first: false,
        } => tracing::info!(
            "calibrate sensors: with the machine still in the measured posture (vibrator off), press and hold enable for {:.1} s; nothing moves",
            z.window_s()
        ),
        ZeroEvent::Started => tracing::info!(
            "calibrate sensors: averaging for {:.1} s; keep enable held and the machine still",
            z.window_s()
        ),
        ZeroEvent::Released => tracing::warn!(
            "calibrate sensors: enable released before the window was full: press and hold it again"
        ),
        ZeroEvent::Finished => tracing::info!("calibrate sensors: every sensor has its result"),
        ZeroEvent::Aborted(fault) => {
            tracing::error!("calibrate sensors: aborted: fault {fault}");
        }
    }
}

/// The reference posture of `calibrate sensors`, as the technician measured it: each link's
/// absolute angle (the daemon's convention: CCW from the horizontal, degrees) and each
/// cylinder's pin-to-pin length (m); `None`: that sensor is not zeroed.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Reference {
    /// Boom, arm and piler (pile axis) angles, degrees.
    pub angle_deg: [Option<f64>; 3],
    /// Boom, arm and tilt cylinder pin-to-pin lengths, m.
    pub length_m: [Option<f64>; 3],
}

impl Reference {
    /// The six references in the sensors' own terms: the angles as they are, the lengths as
    /// the stroke from the configured fully retracted length, mm.
    #[must_use]
    pub fn in_sensor_terms(&self, config: &DaemonConfig) -> [Option<f64>; 6] {
        let j = &config.controller.joints;
        let retracted = [
            j.boom.cylinder.retracted_m,
            j.arm.cylinder.retracted_m,
            j.tilt.cylinder.retracted_m,
        ];
        let [a, b, c] = self.angle_deg;
        let [l0, l1, l2] = self.length_m;
        let mm = |l: Option<f64>, r: f64| l.map(|l| (l - r) * 1000.0);
        [
            a,
            b,
            c,
            mm(l0, retracted[0]),
            mm(l1, retracted[1]),
            mm(l2, retracted[2]),
        ]
    }
}

/// The node for a sensor zeroing against `reference`.
///
/// # Errors
/// The node's configuration error, or a reference with nothing in it.
pub fn zeroing_node(
    config: DaemonConfig,
    reference: &Reference,
) -> Result<DaemonNode, DaemonError> {
    let references = reference.in_sensor_terms(&config);
    if references.iter().all(Option::is_none) {
        return Err(DaemonError::Check(
            "no reference given: nothing to zero (--boom-deg, --arm-deg, --piler-deg, --boom-length-m, --arm-length-m, --tilt-length-m)".into(),
        ));
    }
    let mut node = DaemonNode::new(config)?;
    node.start_zeroing(Zeroing::new(ZeroConfig::default(), references));
    Ok(node)
}

/// Prints each sensor's result and writes the overlay's sensor section ([`store`]) from a
/// node whose zeroing is over; nothing when it was aborted, unfinished or zeroed nothing.
///
/// # Errors
/// An aborted, unfinished or empty zeroing, or [`store`]'s.
pub fn finish_zeroing(
    node: &DaemonNode,
    source: String,
    out: Option<PathBuf>,
) -> Result<PathBuf, DaemonError> {
    let Some(z) = node.zeroing() else {
        return Err(DaemonError::Check(
            "the node was not zeroing sensors".into(),
        ));
    };
    if let Some(fault) = z.aborted() {
        return Err(DaemonError::Check(format!(
            "sensor zeroing aborted (fault {fault}): nothing written"
        )));
    }
    if !z.is_over() {
        return Err(DaemonError::Check(
            "sensor zeroing stopped before its window was full: nothing written".into(),
        ));
    }
    let cal = &node.config().calibration;
    let configured = [
        cal.boom_incl.offset,
        cal.arm_incl.offset,
        cal.piler_incl.offset,
        cal.boom_stroke.offset,
        cal.arm_stroke.offset,
        cal.tilt_stroke.offset,
    ];
    let mut zeroed = 0;
    for (i, ((name, result), before)) in SENSOR_NAMES
        .iter()
        .zip(z.results())
        .zip(configured)
        .enumerate()
    {
        let unit = if is_inclinometer(i) { "°" } else { " mm" };
        match result {
            Ok(f) => {
                zeroed += 1;
                println!(
                    "{name:<11} offset {:.3}{unit} (configured {before:.3}{unit}), standard error {:.4}{unit}, spread {:.3}{unit}, drift {:.3}{unit} over {} readings",
                    f.offset, f.std_error, f.spread, f.drift, f.samples
                );
            }
            Err(e) => println!("{name:<11} not zeroed: {e} (the configured offset stays)"),
        }
    }
    if zeroed == 0 {
        return Err(DaemonError::Check(
            "no sensor was zeroed: no overlay written".into(),
        ));
    }
    let sensors = overlay::OverlaySensors::from_results(z.results());
    store(node.config(), source, out, |o| o.sensors = sensors).map(|(path, _)| path)
}

/// What `sheetpilerd calibrate sensors` runs with.
#[derive(Debug, Clone)]
pub struct SensorOptions {
    /// Daemon configuration; the embedded default when `None`.
    pub config: Option<PathBuf>,
    /// SocketCAN interface, instead of the configuration's `bus.interface`.
    pub interface: Option<String>,
    /// The measured posture.
    pub reference: Reference,
    /// Where the overlay goes (as [`store`]).
    pub out: Option<PathBuf>,
}

/// `sheetpilerd calibrate sensors` on the live bus: averages every sensor in the measured
/// reference posture while enable is held (nothing is driven), then writes the offsets.
///
/// # Errors
/// A bad configuration (78), the bus (69), an aborted or interrupted zeroing (1), an overlay
/// that cannot be written (73).
pub fn calibrate_sensors_live(options: &SensorOptions) -> Result<PathBuf, DaemonError> {
    let config = commissioning_config(
        options.config.as_deref(),
        options.interface.as_deref(),
        Measured::Nothing,
    )?;
    let interface = config.bus.interface.clone();
    let mut node = zeroing_node(config, &options.reference)?;
    println!(
        "sheetpiler calibrate sensors on {interface}: hold enable for the averaging window; nothing moves"
    );
    run_live(&mut node, &interface)?;
    let source = format!(
        "sheetpilerd {} calibrate sensors on {interface}",
        env!("CARGO_PKG_VERSION")
    );
    finish_zeroing(&node, source, options.out.clone())
}

/// What a calibrate step takes from the machine's overlay before it measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Measured {
    /// Nothing (`calibrate sensors`: the offsets are measured from the raw readings).
    Nothing,
    /// The sensors' offsets and the pins, not the start currents (`calibrate valves`: the
    /// identification starts afresh from the data sheet, but the supervisor must see the
    /// machine's own pins, or the drawing's make the inclinometers and strokes disagree).
    AllButValves,
    /// Everything (`calibrate linkage`: the zeroed sensors are what the fit relies on).
    All,
}

/// Applies the overlay's sections that `measured` names to `config` and says so.
///
/// # Errors
/// A missing configured overlay or a refused one (78).
pub fn apply_measured(config: &mut DaemonConfig, measured: Measured) -> Result<(), DaemonError> {
    if measured == Measured::Nothing {
        return Ok(());
    }
    if let Some((path, mut found)) = overlay::load(config)? {
        if measured == Measured::AllButValves {
            found.valves = overlay::OverlayValves::default();
        }
        let applied = found.apply(&path, config)?;
        println!("with the overlay {}: {}", path.display(), applied.summary());
    }
    Ok(())
}

/// The configuration commissioning measures against: the file (or the embedded default),
/// with what `measured` names of the machine's overlay, on `interface` when one is given.
///
/// # Errors
/// A bad configuration or overlay (78).
fn commissioning_config(
    path: Option<&std::path::Path>,
    interface: Option<&str>,
    measured: Measured,
) -> Result<DaemonConfig, DaemonError> {
    let mut config = match path {
        Some(path) => DaemonConfig::load(path),
        None => DaemonConfig::embedded_default(),
    }?;
    if let Some(interface) = interface {
        interface.clone_into(&mut config.bus.interface);
    }
    apply_measured(&mut config, measured)?;
    Ok(config)
}

/// A `calibrate <step>` sequence on the live bus: the configuration with what `measured`
/// names of the overlay, the node `make` builds from it, announced ("N <what>, release it
/// to stop at once") and run until it is over; returns the node and the overlay's source.
fn run_live_sequence(
    path: Option<&std::path::Path>,
    interface: Option<&str>,
    measured: Measured,
    step: &str,
    what: &str,
    make: impl FnOnce(DaemonConfig) -> Result<DaemonNode, DaemonError>,
) -> Result<(DaemonNode, String), DaemonError> {
    let config = commissioning_config(path, interface, measured)?;
    let interface = config.bus.interface.clone();
    let mut node = make(config)?;
    println!(
        "sheetpiler calibrate {step} on {interface}: {} {what}, release it to stop at once",
        node.commissioning().map_or(0, |s| s.tasks().len())
    );
    run_live(&mut node, &interface)?;
    let source = format!(
        "sheetpilerd {} calibrate {step} on {interface}",
        env!("CARGO_PKG_VERSION")
    );
    Ok((node, source))
}

/// Runs `node` (commissioning) on SocketCAN until it is over or SIGTERM/SIGINT.
fn run_live(node: &mut DaemonNode, interface: &str) -> Result<(), DaemonError> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let reason = runtime.block_on(async {
        let mut bus = crate::bus::socketcan::SocketCanBus::open(
            interface,
            &node.accept_filters(),
            node.config().bus.rx_buffer_bytes,
        )?;
        let mut notifier = super::service::Notifier::from_env();
        let (reason, _) = super::runtime::run(
            &mut bus,
            node,
            &mut notifier,
            super::runtime::RunOptions {
                max_cycles: None,
                stall_after_cycles: None,
            },
            super::shutdown_signal(),
        )
        .await?;
        Ok::<_, DaemonError>(reason)
    })?;
    tracing::info!(?reason, "calibrate: stopped; valves commanded to zero");
    Ok(())
}
