//! Shared by the commissioning tests (`calibrate_live`, `calibrate_sensors`,
//! `calibrate_linkage`, `commissioned_loop`): the daemon's configuration in lock-step and a
//! technician's enable button as a script.
// (each test binary uses its own part of it)
#![allow(dead_code)]

use sheetpiler::daemon::config::{CycleTrigger, DaemonConfig};
use sheetpiler::plant::OperatorScript;
use sheetpiler::plant::operator::OperatorStep;

/// The embedded configuration, its cycle triggered by the plant's SimSync.
pub fn config() -> DaemonConfig {
    let mut config = DaemonConfig::embedded_default().expect("the embedded configuration");
    config.cycle.trigger = CycleTrigger::SimSync;
    config
}

/// Enable per `(time s, pressed)`, levers neutral throughout.
pub fn script(enable: &[(f64, bool)]) -> OperatorScript {
    OperatorScript {
        neutral_band_pct: 2.0,
        steps: enable
            .iter()
            .map(|&(at_s, enable)| OperatorStep {
                at_s,
                feed_axis_pct: 0.0,
                boom_axis_pct: 0.0,
                enable,
            })
            .collect(),
    }
}
