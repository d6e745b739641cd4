//! The message set stays under 40 % worst-case bus load at the DBC's 500 kbit/s.
//! `cargo test --test can_bus_load -- --nocapture` prints the table.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use sheetpiler::can::ValveDriverProfile::{self, AxiomaticPropB, ValveCmd};
use sheetpiler::can::bus_load::{self, Scope};
use sheetpiler::can::spec;

/// Design limit from the issue: leave 60 % of the bus for retries, tools and growth.
const MAX_LOAD: f64 = 0.40;

#[test]
fn bus_load_is_under_forty_percent() {
    assert_eq!(
        spec::BITRATE_BIT_PER_S,
        500_000,
        "the DBC documents 500 kbit/s"
    );
    println!("{}", bus_load::report(spec::BITRATE_BIT_PER_S));
    // Both valve driver profiles: the off-the-shelf driver's three command frames per cycle
    // must fit too.
    for profile in [ValveCmd, AxiomaticPropB] {
        let machine = bus_load::worst_case_load(spec::BITRATE_BIT_PER_S, Scope::OnMachine, profile);
        let bench = bus_load::worst_case_load(spec::BITRATE_BIT_PER_S, Scope::WithBench, profile);
        assert!(
            machine < MAX_LOAD,
            "{profile:?}: on-machine load {:.1} %",
            100.0 * machine
        );
        // The bench adds the lock-step clock; with the default profile it fits as well, or CI
        // would not be realistic. With the Axiomatic profile's three command frames the
        // bench is at 43 %: no machine carries SimSync, and vcan has no bit rate, so the
        // bench's figure is reported (README), not held to the machine's limit.
        if profile == ValveCmd {
            assert!(
                bench < MAX_LOAD,
                "{profile:?}: bench load {:.1} %",
                100.0 * bench
            );
        }
        assert!(bench > machine);
    }
}

fn load(scope: Scope, profile: ValveDriverProfile) -> f64 {
    bus_load::worst_case_load(500_000, scope, profile)
}

#[test]
fn bus_load_matches_a_hand_count() {
    // Periodic on-machine frames per second, all 8 bytes (163 worst-case bits each):
    // 10 messages at 10 ms, joystick and cylinder pressures at 20 ms, DaemonDiag at 100 ms,
    // DaemonSetpoints at 200 ms, DM1 and DaemonErrorCounts at 1 s.
    let frames_per_s = 10.0 * 100.0 + 2.0 * 50.0 + 10.0 + 5.0 + 2.0;
    let expected = frames_per_s * 163.0 / 500_000.0;
    let machine = load(Scope::OnMachine, ValveCmd);
    assert!(
        (machine - expected).abs() < 1e-12,
        "{machine} vs {expected}"
    );
    // Bench: plus SimSync at 10 ms; SimFaultCmd is on demand.
    let bench = load(Scope::WithBench, ValveCmd);
    assert!((bench - (frames_per_s + 100.0) * 163.0 / 500_000.0).abs() < 1e-12);

    // axiomatic-propb: ValveCmd and ValveStatus leave, three AxValveCmd at 10 ms and six
    // output feedbacks at 1 s come.
    let propb_frames_per_s = frames_per_s - 2.0 * 100.0 + 3.0 * 100.0 + 6.0;
    let propb = load(Scope::OnMachine, AxiomaticPropB);
    let expected = propb_frames_per_s * 163.0 / 500_000.0;
    assert!((propb - expected).abs() < 1e-12, "{propb} vs {expected}");
}
