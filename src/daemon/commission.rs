//! Commissioning against the plant model (feature `sim`): the core's valve identification
//! ([`crate::core::valve_id`]) run on the plant's own bus frames, stroke frames in, ValveCmd
//! out, one 10 ms cycle at a time, as it will run on the machine.
//!
//! Used by the matrix's `ours-identified` law (the closed loop with identified dead bands) and
//! by `tests/valve_identification.rs` (the identification against the truth).

use crate::can::{self, Addresses, Cylinder, Message, TxCounter, ValveCommand};
use crate::core::per_joint::PerJoint;
use crate::core::valve_id::{
    Direction, ValveFit, ValveIdConfig, ValveIdError, ValveIdentification,
};
use crate::plant::variants::Variant;
use crate::plant::{OperatorScript, PlantNode, PlantParams};

/// The cylinder of each valve channel (boom, arm, tilt).
const CYLINDERS: [Cylinder; 3] = [Cylinder::Boom, Cylinder::Arm, Cylinder::Tilt];

/// Longest identification, cycles (10 min of simulated time).
const MAX_CYCLES: u32 = 60_000;

/// Why an identification on the plant did not give a fit.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CommissionError {
    /// The procedure itself stopped without a result.
    #[error("valve {valve} {direction:?}: {error}")]
    Identification {
        /// Valve channel (0 boom, 1 arm, 2 tilt).
        valve: usize,
        /// Direction.
        direction: Direction,
        /// Why.
        error: ValveIdError,
    },
    /// The plant model could not be built or stepped, or a frame not encoded.
    #[error("plant: {0}")]
    Plant(String),
    /// The procedure did not finish within its time.
    #[error("valve {valve} {direction:?}: no result within {MAX_CYCLES} cycles")]
    Unfinished {
        /// Valve channel.
        valve: usize,
        /// Direction.
        direction: Direction,
    },
}

pub use super::calibrate::settings;

/// The pile's toe embedment for identifying `valve`: in the ground for boom and arm (a small
/// load, no swing), 0.3 m above it for the tilt, m.
#[must_use]
pub fn toe_embed_m(valve: usize) -> f64 {
    if valve == 2 { -0.3 } else { 0.3 }
}

/// Runs one identification of `valve` in `direction` with `cfg` on a plant built from
/// `params`.
///
/// # Errors
/// The procedure's own failure, a plant error or no result in time.
pub fn identify_on_plant(
    params: PlantParams,
    valve: usize,
    direction: Direction,
    cfg: ValveIdConfig,
) -> Result<ValveFit, CommissionError> {
    let plant_err = |e: &dyn std::fmt::Display| CommissionError::Plant(e.to_string());
    let cylinder = *CYLINDERS
        .get(valve)
        .ok_or_else(|| CommissionError::Plant(format!("no valve channel {valve}")))?;
    let addrs = Addresses::default();
    let mut node =
        PlantNode::new(params, OperatorScript::default(), addrs).map_err(|e| plant_err(&e))?;
    let mut id = ValveIdentification::new(cfg, direction);
    let mut counter = TxCounter::default();
    let mut current_ma = [0.0; 3];
    for _ in 0..MAX_CYCLES {
        for frame in node.emit() {
            if let Ok(Message::Stroke(c, s)) = can::decode(&frame, &addrs)
                && c == cylinder
            {
                current_ma = [0.0; 3];
                let i = id.step(s.speed_mm_per_s * 1e-3, s.position_mm * 1e-3, 0.01);
                if let Some(slot) = current_ma.get_mut(valve) {
                    *slot = i;
                }
            }
        }
        if let Some(r) = id.result() {
            return r.map_err(|error| CommissionError::Identification {
                valve,
                direction,
                error,
            });
        }
        let cmd = Message::ValveCommand(ValveCommand {
            current_ma,
            enabled: [true; 3],
            counter: counter.next(),
        });
        let frame = can::encode(&cmd, &addrs).map_err(|e| plant_err(&e))?;
        node.on_frame(&frame);
        node.advance().map_err(|e| plant_err(&e))?;
    }
    Err(CommissionError::Unfinished { valve, direction })
}

/// Identifies every valve of `variant`'s machine in both directions (each valve in its
/// posture, see [`toe_embed_m`]), starting from the data sheet's dead band.
///
/// # Errors
/// A variant whose plant cannot be built.
pub fn identify_machine(
    variant: &Variant,
    noise_seed: u64,
) -> Result<PerJoint<[Result<ValveFit, CommissionError>; 2]>, CommissionError> {
    let one = |valve: usize| -> Result<[Result<ValveFit, CommissionError>; 2], CommissionError> {
        let mut v = variant.clone();
        v.point.toe_embed_m = toe_embed_m(valve);
        let params = v
            .plant_params(noise_seed)
            .map_err(|e| CommissionError::Plant(e.to_string()))?;
        let cfg = settings(valve, params.valves.deadband_ma);
        Ok([Direction::Extend, Direction::Retract]
            .map(|direction| identify_on_plant(params.clone(), valve, direction, cfg)))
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
    use super::DaemonError;
    // The data sheet's figures, not a previous overlay: the identification starts afresh.
    let config = match &options.config {
        Some(path) => super::config::DaemonConfig::load(path),
        None => super::config::DaemonConfig::embedded_default(),
    }?;
    let variant = options
        .variant_seed
        .map_or_else(Variant::nominal, Variant::generate);
    let fits = identify_machine(&variant, options.noise_seed)
        .map_err(|e| DaemonError::Check(e.to_string()))?;
    let source = format!(
        "sheetpilerd {} calibrate valves --plant ({}, noise seed {})",
        env!("CARGO_PKG_VERSION"),
        options.variant_seed.map_or_else(
            || "the twin plant".to_owned(),
            |s| format!("plant variant {s}")
        ),
        options.noise_seed
    );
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
    let mut v = variant.clone().with_moved_pins();
    v.point.toe_embed_m = LINKAGE_TOE_EMBED_M;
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
