//! Valve-driver tests through the plant (issue 4): bad counter or checksum is ignored, no
//! command for 50 ms zeros the currents, the status reports the reason, a stopped driver is
//! silent.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]
// Currents pass through the driver unchanged, so exact float equality is what is tested.
#![allow(clippy::float_cmp)]

use sheetpiler::plant::Plant;
use sheetpiler::plant::driver::{DriverState, Reason, ValveCommand};
use sheetpiler::plant::faults::FaultCommand;
use sheetpiler::plant::params::PlantParams;

const DT: f64 = 0.01;

fn plant() -> Plant {
    Plant::new(PlantParams::default()).unwrap()
}

#[test]
fn bad_checksum_or_counter_is_ignored_and_reported() {
    let mut p = plant();
    assert!(p.command_valves(&ValveCommand::valid([700.0, -600.0, 0.0])));
    p.step(DT).unwrap();
    assert_eq!(
        p.truth().valve_current_ma.into_array(),
        [700.0, -600.0, 0.0]
    );

    let mut bad = ValveCommand::valid([1200.0; 3]);
    bad.checksum_ok = false;
    assert!(!p.command_valves(&bad));
    p.step(DT).unwrap();
    assert_eq!(
        p.truth().valve_current_ma.into_array(),
        [700.0, -600.0, 0.0]
    );
    let s = p.driver().status().unwrap();
    assert_eq!(
        (s.state, s.reason),
        (DriverState::Active, Reason::ChecksumFault)
    );
    assert_eq!(s.reason.code(), 2);

    let mut bad = ValveCommand::valid([1200.0; 3]);
    bad.counter_ok = false;
    assert!(!p.command_valves(&bad));
    p.step(DT).unwrap();
    assert_eq!(
        p.truth().valve_current_ma.into_array(),
        [700.0, -600.0, 0.0]
    );
    let s = p.driver().status().unwrap();
    assert_eq!(
        (s.reason, s.reason.code(), s.rejected_frames),
        (Reason::CounterFault, 3, 2)
    );

    // A valid command is obeyed again and clears the reason.
    assert!(p.command_valves(&ValveCommand::valid([0.0, 0.0, 500.0])));
    p.step(DT).unwrap();
    assert_eq!(p.truth().valve_current_ma.into_array(), [0.0, 0.0, 500.0]);
    assert_eq!(p.driver().status().unwrap().reason, Reason::None);
}

#[test]
fn no_valid_command_for_50_ms_zeros_every_channel() {
    let mut p = plant();
    assert_eq!(p.params().driver.command_timeout_s, 0.05);
    p.command_valves(&ValveCommand::valid([900.0, 900.0, -900.0]));
    let mut bad = ValveCommand::valid([900.0; 3]);
    bad.checksum_ok = false;
    // Four periods (40 ms) of only invalid frames: still obeying the last valid command.
    for _ in 0..4 {
        p.step(DT).unwrap();
        p.command_valves(&bad);
        assert_eq!(
            p.truth().valve_current_ma.into_array(),
            [900.0, 900.0, -900.0]
        );
    }
    // At 50 ms without a valid command every output is zero and the status says why.
    p.step(DT).unwrap();
    assert!((p.time_s() - 0.05).abs() < 1e-12);
    assert_eq!(p.truth().valve_current_ma.into_array(), [0.0; 3]);
    let s = p.driver().status().unwrap();
    assert_eq!((s.state.code(), s.reason.code()), (2, 1));
    assert_eq!(s.measured_ma, [0.0; 3]);
    // The spools close after the timeout.
    for _ in 0..20 {
        p.step(DT).unwrap();
    }
    assert!(p.truth().spool.iter().all(|x| x.abs() < 1e-3));
    // The next valid command resumes.
    assert!(p.command_valves(&ValveCommand::valid([500.0, 0.0, 0.0])));
    p.step(DT).unwrap();
    assert_eq!(p.driver().status().unwrap().state, DriverState::Active);
    assert_eq!(p.truth().valve_current_ma.into_array(), [500.0, 0.0, 0.0]);
}

#[test]
fn status_is_reported_at_its_rate_and_a_stopped_driver_is_silent() {
    let mut p = plant();
    let mut reports = 0;
    for _ in 0..10 {
        p.command_valves(&ValveCommand::valid([0.0; 3]));
        if p.step(DT).unwrap().driver_status.is_some() {
            reports += 1;
        }
    }
    // 100 ms at the DBC's 10 ms status period.
    assert_eq!(reports, 10);
    p.apply_fault(&"stop-driver".parse::<FaultCommand>().unwrap());
    for _ in 0..10 {
        assert!(!p.command_valves(&ValveCommand::valid([900.0; 3])));
        assert!(p.step(DT).unwrap().driver_status.is_none());
        assert_eq!(p.truth().valve_current_ma.into_array(), [0.0; 3]);
    }
    p.apply_fault(&"clear driver".parse::<FaultCommand>().unwrap());
    assert_eq!(p.driver().status().unwrap().state, DriverState::Standby);
    assert!(p.command_valves(&ValveCommand::valid([900.0; 3])));
}

#[test]
fn disabled_channel_and_coil_faults_give_no_current() {
    let mut p = plant();
    let mut c = ValveCommand::valid([800.0; 3]);
    c.enable = [true, false, true];
    p.command_valves(&c);
    p.step(DT).unwrap();
    assert_eq!(p.truth().valve_current_ma.into_array(), [800.0, 0.0, 800.0]);
    p.apply_fault(&"coil-open boom".parse::<FaultCommand>().unwrap());
    p.command_valves(&c);
    p.step(DT).unwrap();
    assert_eq!(p.truth().valve_current_ma.into_array(), [0.0, 0.0, 800.0]);
    let s = p.driver().status().unwrap();
    assert_eq!((s.state.code(), s.reason.code()), (3, 4));
}
