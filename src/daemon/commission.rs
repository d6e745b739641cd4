//! Commissioning against the plant model (feature `sim`): the daemon's own node in
//! commissioning ([`super::calibrate::commissioning_node`], [`super::calibrate::linkage_node`])
//! and its loop against the plant over the in-memory bus, in lock-step, the technician's
//! enable held: the procedure as it runs on the machine, one 10 ms cycle at a time, and the
//! only one (nothing drives the core's procedures past the node).
//!
//! Used by `calibrate valves --plant`, `calibrate linkage --plant`, `calibrate swing
//! --plant`, the matrix's
//! `ours-identified` law (the closed loop with identified dead bands) and the commissioning
//! tests (the procedures against the truth).

use crate::core::commission::TaskError;
use crate::core::per_joint::PerJoint;
use crate::core::valve_id::ValveFit;
use crate::plant::variants::Variant;
use crate::plant::{OperatorScript, PlantParams};

pub use super::calibrate::settings;

/// Longest valve identification of one valve (both directions) on the plant, simulated s.
pub const VALVE_DURATION_S: f64 = 300.0;

/// The pile's toe embedment for identifying `valve`: in the ground for boom and arm (a small
/// load, no swing), 0.3 m above it for the tilt, m.
#[must_use]
pub fn toe_embed_m(valve: usize) -> f64 {
    if valve == 2 { -0.3 } else { 0.3 }
}

/// The plant `valve` is identified on: `variant` in that valve's posture, as
/// [`super::calibrate::posture`] asks: the boom end at stroke start A, the pile plumb, its
/// toe [`toe_embed_m`] (every cylinder well away from its end stops; the variant's own start
/// may leave one too near to step it, which the node refuses).
///
/// # Errors
/// The variant's plant parameters are invalid.
pub fn valve_plant(
    variant: &Variant,
    valve: usize,
    noise_seed: u64,
) -> Result<PlantParams, super::DaemonError> {
    let mut v = variant.clone();
    v.point.toe_embed_m = toe_embed_m(valve);
    v.point.start = crate::plant::variants::StrokeStart::A;
    v.point.theta_d_deg = 0.0;
    if valve == 2
        && let Some(m) = v.machine.as_mut()
    {
        m.initial_tilt_deg = 0.0;
    }
    v.plant_params(noise_seed)
        .map_err(|e| super::DaemonError::Check(format!("variant {}: {e}", v.seed)))
}

/// Identifies `valve` in both directions (extend, retract) on a plant built from `params`
/// through the daemon's node and loop ([`super::calibrate::commissioning_node`] on `config`),
/// enable held from 1 s.
///
/// # Errors
/// The node's configuration, or the plant run.
pub fn identify_valve_on_plant(
    config: &super::config::DaemonConfig,
    params: PlantParams,
    valve: usize,
) -> Result<[Result<ValveFit, TaskError>; 2], super::DaemonError> {
    let mut config = config.clone();
    config.cycle.trigger = super::config::CycleTrigger::SimSync;
    let node = super::calibrate::commissioning_node(config, &[valve])?;
    let (_, node) =
        super::simulate::run_node_lockstep(node, params, held_enable(), &[], VALVE_DURATION_S)?;
    let Some(seq) = node.commissioning() else {
        return Err(super::DaemonError::Check(
            "the node was not commissioning".into(),
        ));
    };
    let fits = super::calibrate::fits_by_valve(seq);
    Ok(fits
        .into_array()
        .get(valve)
        .copied()
        .unwrap_or([Err(TaskError::NotRun); 2]))
}

/// Identifies every valve of `variant`'s machine in both directions (each valve in its
/// posture, [`valve_plant`]), starting from `config`'s start currents.
///
/// # Errors
/// A variant whose plant cannot be built, or a node or plant failure.
pub fn identify_machine(
    config: &super::config::DaemonConfig,
    variant: &Variant,
    noise_seed: u64,
) -> Result<PerJoint<[Result<ValveFit, TaskError>; 2]>, super::DaemonError> {
    let one = |valve: usize| {
        identify_valve_on_plant(config, valve_plant(variant, valve, noise_seed)?, valve)
    };
    Ok(PerJoint {
        boom: one(0)?,
        arm: one(1)?,
        piler: one(2)?,
    })
}

/// What `sheetpilerd calibrate valves --plant` runs on.
#[derive(Debug, Clone)]
pub struct CalibrateOptions {
    /// Daemon configuration (its machine identity and data-sheet start currents); the
    /// embedded default when `None`.
    pub config: Option<std::path::PathBuf>,
    /// The plant variant to commission (its valves differ from the configuration); the twin
    /// plant when `None`.
    pub variant_seed: Option<u64>,
    /// Sensor noise seed.
    pub noise_seed: u64,
    /// Where the overlay goes; else the overlay's location for the configuration, else
    /// `calibration.toml` in the current directory.
    pub out: Option<std::path::PathBuf>,
    /// Where the report goes, if anywhere.
    pub report: Option<std::path::PathBuf>,
}

/// Identifies every valve in both directions on the plant model, prints each fit and writes
/// the calibration overlay for the configuration's machine (written to a temporary name,
/// then renamed, so a daemon never reads half a file).
///
/// # Errors
/// A bad configuration (78), a plant that cannot be built, an overlay that cannot be written
/// (73), or no direction identified at all.
pub fn calibrate_on_plant(
    options: &CalibrateOptions,
) -> Result<std::path::PathBuf, super::DaemonError> {
    // The data sheet's figures, not a previous overlay: the identification starts afresh.
    let config = match &options.config {
        Some(path) => super::config::DaemonConfig::load(path),
        None => super::config::DaemonConfig::embedded_default(),
    }?;
    let variant = options
        .variant_seed
        .map_or_else(Variant::nominal, Variant::generate);
    let fits = identify_machine(&config, &variant, options.noise_seed)?;
    let source = format!(
        "sheetpilerd {} calibrate valves --plant ({}, noise seed {})",
        env!("CARGO_PKG_VERSION"),
        options.variant_seed.map_or_else(
            || "the twin plant".to_owned(),
            |s| format!("plant variant {s}")
        ),
        options.noise_seed
    );
    if let Some(dir) = &options.report {
        super::calibrate::write_valve_report(dir, &fits)?;
    }
    super::calibrate::write_overlay(&config, &fits, source, options.out.clone())
}

/// The pile's toe for `calibrate linkage` on the plant: 4 m above the ground, m. Every joint
/// is free, and the boom's sweep below its start (some 2.5 m at the boom end) stays clear of
/// the ground: a pile that reaches the soil holds the joints, and the fit is of the soil.
pub const LINKAGE_TOE_EMBED_M: f64 = -4.0;

/// Longest linkage run on the plant, simulated s (the nine sweeps take about 3 min).
pub const LINKAGE_DURATION_S: f64 = 480.0;

/// What `sheetpilerd calibrate linkage --plant` runs with.
#[derive(Debug, Clone)]
pub struct LinkagePlantOptions {
    /// Daemon configuration; the embedded default when `None`.
    pub config: Option<std::path::PathBuf>,
    /// Joints to sweep (0 boom, 1 arm, 2 tilt).
    pub joints: Vec<usize>,
    /// Plant variant (its pins moved from the drawing, [`Variant::with_moved_pins`]); the
    /// twin when `None`.
    pub variant_seed: Option<u64>,
    /// Sensor noise seed.
    pub noise_seed: u64,
    /// Where the overlay goes.
    pub out: Option<std::path::PathBuf>,
    /// Where the report goes, if anywhere.
    pub report: Option<std::path::PathBuf>,
}

/// The plant `calibrate linkage` sweeps on: `variant`, its pins moved, in the sweep's posture
/// (as [`super::calibrate::LINKAGE_POSTURE`] asks: boom end at stroke start A, the pile
/// hanging plumb, its toe [`LINKAGE_TOE_EMBED_M`] above the ground).
///
/// # Errors
/// The variant's plant parameters are invalid.
pub fn linkage_plant(variant: &Variant, noise_seed: u64) -> Result<PlantParams, String> {
    plumb_at_a(
        variant.clone().with_moved_pins(),
        LINKAGE_TOE_EMBED_M,
        noise_seed,
    )
}

/// The plant of `v` with the boom end at stroke start A, the pile plumb (no initial tilt) and
/// its toe `toe_embed_m` in the ground (negative: above it): the commissioning postures of
/// [`linkage_plant`] and [`swing_plant`].
fn plumb_at_a(mut v: Variant, toe_embed_m: f64, noise_seed: u64) -> Result<PlantParams, String> {
    v.point.toe_embed_m = toe_embed_m;
    v.point.start = crate::plant::variants::StrokeStart::A;
    v.point.theta_d_deg = 0.0;
    if let Some(m) = v.machine.as_mut() {
        m.initial_tilt_deg = 0.0;
    }
    v.plant_params(noise_seed).map_err(|e| e.to_string())
}

/// The technician of the plant runs: enable released at first, pressed after 1 s and held.
#[must_use]
pub fn held_enable() -> OperatorScript {
    OperatorScript {
        neutral_band_pct: 2.0,
        steps: [(0.0, false), (1.0, true)]
            .into_iter()
            .map(|(at_s, enable)| crate::plant::operator::OperatorStep {
                at_s,
                feed_axis_pct: 0.0,
                boom_axis_pct: 0.0,
                enable,
            })
            .collect(),
    }
}

/// Runs the linkage sweep of `joints` through the daemon's node and loop against the plant
/// (lock-step, in process) and returns the node, whose sequence holds the samples.
///
/// # Errors
/// The node's configuration, or the plant run.
pub fn sweep_on_plant(
    mut config: super::config::DaemonConfig,
    joints: &[usize],
    params: PlantParams,
) -> Result<super::node::DaemonNode, super::DaemonError> {
    config.cycle.trigger = super::config::CycleTrigger::SimSync;
    let node = super::calibrate::linkage_node(config, joints)?;
    let (_, node) =
        super::simulate::run_node_lockstep(node, params, held_enable(), &[], LINKAGE_DURATION_S)?;
    Ok(node)
}

/// The toe's height above the ground in the swing test on the plant, m ([`swing_plant`]).
pub const SWING_TOE_ABOVE_M: f64 = 0.5;

/// Longest simulated time of the swing test on the plant, s: enable at 1 s, the pile still
/// for 1 s (up to a minute if it starts swinging), the pulse, 10 s observed; the run ends
/// with the test.
pub const SWING_DURATION_S: f64 = 90.0;

/// The plant `calibrate swing` runs on: `variant` in [`super::calibrate::SWING_POSTURE`]
/// (boom end at stroke start A, the pile hanging plumb, its toe [`SWING_TOE_ABOVE_M`] above
/// the ground).
///
/// # Errors
/// The variant's plant parameters are invalid.
pub fn swing_plant(variant: &Variant, noise_seed: u64) -> Result<PlantParams, String> {
    plumb_at_a(variant.clone(), -SWING_TOE_ABOVE_M, noise_seed)
}

/// Runs the swing test through the daemon's node and loop against the plant `params`
/// (lock-step, in process, enable held from 1 s) and returns the run (the plant's true
/// state, the frames) and the node (the test's result).
///
/// # Errors
/// The node's configuration, or the plant run.
pub fn swing_on_plant(
    mut config: super::config::DaemonConfig,
    params: PlantParams,
) -> Result<(super::simulate::SimulationResult, super::node::DaemonNode), super::DaemonError> {
    config.cycle.trigger = super::config::CycleTrigger::SimSync;
    let node = super::calibrate::swing_node(config)?;
    super::simulate::run_node_lockstep(node, params, held_enable(), &[], SWING_DURATION_S)
}

/// `sheetpilerd calibrate swing --plant`: the swing test on the plant model (the twin, or
/// plant variant `variant_seed`) through the live node, then its fit.
///
/// # Errors
/// A bad configuration (78), a plant failure, an aborted test or no fit (1), a report that
/// cannot be written (73).
pub fn calibrate_swing_on_plant(
    config: Option<&std::path::Path>,
    variant_seed: Option<u64>,
    noise_seed: u64,
    report: Option<&std::path::Path>,
) -> Result<crate::core::swing_id::SwingFit, super::DaemonError> {
    use super::DaemonError;
    let config = match config {
        Some(path) => super::config::DaemonConfig::load(path),
        None => super::config::DaemonConfig::embedded_default(),
    }?;
    let variant = variant_seed.map_or_else(Variant::nominal, Variant::generate);
    let params = swing_plant(&variant, noise_seed).map_err(DaemonError::Check)?;
    let (_, node) = swing_on_plant(config, params)?;
    super::calibrate::finish_swing(&node, report)
}

/// `sheetpilerd calibrate linkage --plant`: the sweeps on the plant model through the live
/// node, then the fits and the overlay.
///
/// # Errors
/// A bad configuration (78), a plant failure, an aborted sweep or no fit (1), an overlay
/// that cannot be written (73).
pub fn linkage_on_plant(
    options: &LinkagePlantOptions,
) -> Result<std::path::PathBuf, super::DaemonError> {
    use super::DaemonError;
    let config = match &options.config {
        Some(path) => super::config::DaemonConfig::load(path),
        None => super::config::DaemonConfig::embedded_default(),
    }?;
    let variant = options
        .variant_seed
        .map_or_else(Variant::nominal, Variant::generate);
    let params = linkage_plant(&variant, options.noise_seed).map_err(DaemonError::Check)?;
    let node = sweep_on_plant(config, &options.joints, params)?;
    let source = format!(
        "sheetpilerd {} calibrate linkage --plant ({}, noise seed {})",
        env!("CARGO_PKG_VERSION"),
        options.variant_seed.map_or_else(
            || "the twin plant, pins moved".to_owned(),
            |s| format!("plant variant {s}, pins moved")
        ),
        options.noise_seed
    );
    super::calibrate::finish_linkage(
        &node,
        source,
        options.out.clone(),
        options.report.as_deref(),
    )
}
