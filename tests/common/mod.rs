//! The shared preamble of the black-box tests that run the README's simulated stroke
//! (`pile_log`, `replay`, `metrics_cmd`): a fresh output folder and the lock-step run.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use sheetpiler::daemon::config::DaemonConfig;
use sheetpiler::daemon::simulate::{self, SimulationResult};
use sheetpiler::plant::{OperatorScript, PlantParams};

/// An empty folder `name` under cargo's test temporary directory (removed first).
pub fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// The README's stroke (the default operator script, 2 s beyond its end) in lock-step on the
/// default plant with `config`.
pub fn nominal_run(config: DaemonConfig) -> SimulationResult {
    let script = OperatorScript::default();
    let duration_s = script.end_s() + 2.0;
    simulate::run_lockstep(config, PlantParams::default(), script, duration_s).unwrap()
}

/// [`nominal_run`] with the embedded default configuration, its outputs (`frames.log`,
/// `trace.csv`, `tracking.svg`) written into a fresh folder `name`; returns the run and the
/// folder.
pub fn nominal_outputs(name: &str) -> (SimulationResult, PathBuf) {
    let result = nominal_run(DaemonConfig::embedded_default().unwrap());
    let dir = fresh_dir(name);
    simulate::write_outputs(&dir, &result).unwrap();
    (result, dir)
}
