//! The one place the daemon maps modes: the supervisor's [`Mode`] to the bus contract's
//! [`DaemonMode`] (DaemonStatus), and whether a reported mode feeds. `Commissioning` is the
//! node's own (`calibrate valves`, the control law off), not a supervisor mode. The supervisor's mode to
//! the control law's is the core's [`Mode::control_mode`]; nothing else converts between them.

use crate::can::DaemonMode;
use crate::core::supervisor::Mode;

/// The DaemonStatus value of a supervisor mode (one to one, the same names).
#[must_use]
pub const fn bus_mode(mode: Mode) -> DaemonMode {
    match mode {
        Mode::Standby => DaemonMode::Standby,
        Mode::Align => DaemonMode::Align,
        Mode::Feed => DaemonMode::Feed,
        Mode::Hold => DaemonMode::Hold,
        Mode::Fault => DaemonMode::Fault,
        Mode::SemiAuto => DaemonMode::SemiAuto,
    }
}

/// Whether a DaemonStatus says the daemon feeds: Feed mode with a non-zero feed rate.
#[must_use]
pub fn feeds_on_bus(mode: DaemonMode, feed_rate_mm_per_s: f64) -> bool {
    mode == DaemonMode::Feed && feed_rate_mm_per_s != 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mapping_is_one_to_one_and_keeps_the_names() {
        let all = Mode::ALL;
        for m in all {
            assert_eq!(bus_mode(m).name(), format!("{m:?}"));
        }
        let mut mapped: Vec<u8> = all.iter().map(|&m| bus_mode(m).raw()).collect();
        mapped.sort_unstable();
        let mut table: Vec<u8> = DaemonMode::ALL
            .iter()
            .filter(|&&m| m != DaemonMode::Commissioning)
            .map(|m| m.raw())
            .collect();
        table.sort_unstable();
        assert_eq!(
            mapped, table,
            "every DBC mode but Commissioning is some supervisor mode, once"
        );
        assert!(feeds_on_bus(DaemonMode::Feed, 0.01));
        assert!(!feeds_on_bus(DaemonMode::Feed, 0.0));
        assert!(!feeds_on_bus(DaemonMode::SemiAuto, 5.0));
    }
}
