//! DaemonDiag and DaemonErrorCounts from the daemon, frames in → frames out: the CAN state
//! and counters error frames report, the feed-withheld reason, and a rate fault whose
//! leaky bucket outlasts its cause (on the bus and, once, in the log).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic,
    clippy::float_cmp
)]

mod daemon_common;

use std::io::Write;
use std::sync::{Arc, Mutex};

use daemon_common::{Rig, is_zero, valve_command};
use sheetpiler::bus::error_frame::*;
use sheetpiler::can::{
    self, Addresses, CanControllerState, DaemonDiag, DaemonErrorCounts, FeedWithheldReason, Frame,
    Message,
};
use sheetpiler::core::fault::Fault;
use sheetpiler::daemon::node::CycleReport;

fn diag(report: &CycleReport) -> Option<DaemonDiag> {
    report.frames.iter().find_map(|f| {
        (f.id == can::spec::daemon_diag::MESSAGE.id).then(|| {
            match can::decode(f, &Addresses::default()).unwrap() {
                Message::DaemonDiag(d) => d,
                other => panic!("{other:?}"),
            }
        })
    })
}

fn error_counts(report: &CycleReport) -> Option<DaemonErrorCounts> {
    report.frames.iter().find_map(|f| {
        (f.id == can::spec::daemon_error_counts::MESSAGE.id).then(|| {
            match can::decode(f, &Addresses::default()).unwrap() {
                Message::DaemonErrorCounts(c) => c,
                other => panic!("{other:?}"),
            }
        })
    })
}

/// Steps until a cycle sends DaemonDiag (at most its period in cycles).
fn next_diag(rig: &mut Rig) -> (CycleReport, DaemonDiag) {
    for _ in 0..10 {
        let r = rig.step();
        if let Some(d) = diag(&r) {
            return (r, d);
        }
    }
    panic!("no DaemonDiag within 100 ms");
}

/// Steps until a cycle sends DaemonErrorCounts (at most its period, 1 s).
fn next_error_counts(rig: &mut Rig) -> DaemonErrorCounts {
    (0..100)
        .find_map(|_| error_counts(&rig.step()))
        .expect("DaemonErrorCounts within 1 s")
}

/// One cycle after a bus fault: zero current and `fault` among the supervisor's faults.
fn assert_zero_with(rig: &mut Rig, fault: Fault) -> CycleReport {
    let r = rig.step();
    assert!(is_zero(&valve_command(&r)), "{:?}", valve_command(&r));
    assert!(
        r.supervisor.faults.contains(fault),
        "{fault:?} not in {:?}",
        r.supervisor.faults
    );
    r
}

#[test]
fn daemon_diag_goes_out_every_100_ms_and_error_counts_every_second() {
    let mut rig = Rig::new();
    let reports: Vec<CycleReport> = (0..300).map(|_| rig.step()).collect();
    assert_eq!(reports.iter().filter(|r| diag(r).is_some()).count(), 30);
    assert_eq!(
        reports.iter().filter(|r| error_counts(r).is_some()).count(),
        3
    );
    let d = reports.iter().find_map(diag).unwrap();
    assert_eq!(d.can_state, CanControllerState::ErrorActive);
    assert!(d.link_up);
    assert_eq!(
        d.error_counters, None,
        "no error frame yet: counters unknown"
    );
    assert_eq!(d.feed_withheld, FeedWithheldReason::None);
}

#[test]
fn error_passive_reaches_daemon_diag_with_the_kernel_counters() {
    let mut rig = Rig::new();
    rig.engage();
    let (id, data) = (
        CAN_ERR_FLAG | CAN_ERR_CRTL | CAN_ERR_CNT,
        [0, CAN_ERR_CRTL_TX_PASSIVE, 0, 0, 0, 0, 130, 4],
    );
    rig.node
        .on_error_frame(&ErrorFrame::from_kernel(id, &data).unwrap());
    let (r, d) = next_diag(&mut rig);
    assert!(is_zero(&valve_command(&r)));
    assert_eq!(d.can_state, CanControllerState::ErrorPassive);
    assert_eq!(d.error_counters, Some((130, 4)));
    // Within a second DaemonErrorCounts says the same per class.
    let counts = next_error_counts(&mut rig);
    assert_eq!(counts.error_passive, 1);
    assert_eq!(counts.bus_off, 0);
}

#[test]
fn a_withheld_feed_has_its_reason_on_the_bus() {
    use sheetpiler::core::supervisor::Mode;
    let config = sheetpiler::daemon::config::DaemonConfig::embedded_default().unwrap();
    let mut rig = Rig::with_config(config.clone());
    // A posture with the pile vertical (θd = 0): alignment settles, Feed follows.
    rig.machine.pose(&config, [35.0, -100.0, 65.0]);
    rig.engage();
    let mut in_feed = false;
    for _ in 0..200 {
        if rig.step().supervisor.mode == Mode::Feed {
            in_feed = true;
            break;
        }
    }
    assert!(in_feed, "a vertical pile aligns and enters Feed");
    // The operator pushes the feed lever while the piler reads 0.5° off (beyond the hold
    // tolerance): the controller withholds the feed, and DaemonDiag says why.
    rig.machine.joystick.feed_axis = 0.5;
    rig.machine.joystick.feed_neutral = false;
    rig.machine.incl_bias_deg[2] = 0.5;
    let mut seen = None;
    for _ in 0..20 {
        let r = rig.step();
        if let Some(d) = diag(&r)
            && r.control.feed_withheld.is_some()
        {
            seen = Some((d, r.control.feed_withheld.unwrap()));
            break;
        }
    }
    let (d, reason) = seen.expect("the feed is withheld and DaemonDiag goes out");
    assert_eq!(d.feed_withheld.raw(), reason.code());
    assert_eq!(
        d.feed_withheld,
        FeedWithheldReason::NotAligned,
        "{reason:?}"
    );
}

/// A `tracing` writer into a shared buffer, to read what the daemon logged.
#[derive(Clone, Default)]
struct Captured(Arc<Mutex<Vec<u8>>>);

impl Write for Captured {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[test]
fn a_rate_fault_held_past_its_cause_says_so_once_and_when_it_clears() {
    let log = Captured::default();
    let writer = log.clone();
    let subscriber = tracing_subscriber::fmt()
        .with_writer(move || writer.clone())
        .with_ansi(false)
        .finish();
    tracing::subscriber::with_default(subscriber, || {
        let mut rig = Rig::new();
        rig.engage();
        // A burst of 40 malformed frames (short payload on the boom inclinometer's id) in
        // one cycle: decode_error_rate, then silence.
        let real = rig.machine.frames()[0];
        let short = Frame::new(real.id, &real.data[..5]).unwrap();
        for _ in 0..40 {
            rig.node.on_frame(&short, rig.now_us + 1);
        }
        let r = rig.step();
        assert!(r.supervisor.faults.contains(Fault::DecodeErrorRate));
        assert!(is_zero(&valve_command(&r)));
        let b = r.supervisor.rate_buckets.decode_errors;
        assert!(b.holding && !b.held_past_cause);

        // Default config: rate 5/s, burst 10 ⇒ (40 − 10)/5 = 6 s of hold; the cause counts
        // as ended after 1 s without a decode error.
        let mut first_held = None;
        let mut cleared_at = None;
        for i in 1..=800u64 {
            let r = rig.step();
            let b = r.supervisor.rate_buckets.decode_errors;
            if b.held_past_cause && first_held.is_none() {
                first_held = Some((i, b.clear_in_s));
            }
            if let Some(d) = diag(&r) {
                assert_eq!(
                    d.decode_rate_held_past_cause, b.held_past_cause,
                    "cycle {i}"
                );
                if b.holding {
                    assert!((d.rate_fault_clear_s - b.clear_in_s).abs() <= 0.25, "{d:?}");
                    assert!((d.decode_bucket_level - b.level).abs() <= 0.25, "{d:?}");
                }
            }
            if !b.holding && cleared_at.is_none() {
                cleared_at = Some(i);
            }
        }
        let (held_cycle, clear_in_s) = first_held.expect("the hold past the cause is flagged");
        assert!(
            (99..=101).contains(&held_cycle),
            "after 1 s: cycle {held_cycle}"
        );
        assert!((clear_in_s - 5.0).abs() < 0.05, "{clear_in_s}");
        let cleared = cleared_at.expect("the bucket lets the fault go");
        assert!((599..=601).contains(&cleared), "after 6 s: cycle {cleared}");
    });
    let text = String::from_utf8(log.0.lock().unwrap().clone()).unwrap();
    let warnings: Vec<&str> = text
        .lines()
        .filter(|l| l.contains("the cause has ended but the rate limit still holds the fault"))
        .collect();
    assert_eq!(warnings.len(), 1, "logged once:\n{text}");
    assert!(
        warnings[0].contains("fault=\"decode_error_rate\"")
            || warnings[0].contains("fault=decode_error_rate"),
        "{}",
        warnings[0]
    );
    assert!(warnings[0].contains("clears_in_s=5.0"), "{}", warnings[0]);
}

#[test]
fn the_link_watch_reports_bus_off_and_a_link_down_as_faults_and_is_shown_on_the_bus() {
    use sheetpiler::bus::{CanState, LinkStatus};
    let mut rig = Rig::new();
    rig.engage();
    let r = rig.steps(3);
    assert!(r.supervisor.valves_enabled);
    let (_, d) = next_diag(&mut rig);
    assert!(
        !d.link_watched,
        "no watch on the in-memory bus until it reports"
    );

    // Netlink says bus-off with the kernel's counters (no error frame came): zero current,
    // fault bus_off, and DaemonDiag shows the state, the counters and the watch.
    rig.node.on_link_status(&LinkStatus {
        up: true,
        can_state: Some(CanState::BusOff),
        error_counters: Some((256, 0)),
        carrier: Some(true),
        device_stats: None,
    });
    assert_zero_with(&mut rig, Fault::BusOff);
    let (_, d) = next_diag(&mut rig);
    assert_eq!(d.can_state, CanControllerState::BusOff);
    assert_eq!(d.error_counters, Some((255, 0)), "256 saturates in 8 bits");
    assert!(d.link_watched);

    // A link that netlink reports down is a bus loss, even with no read or write failing; so is
    // one administratively up but without carrier (what a CAN driver reports at bus-off until
    // the controller restarts, or a failed transceiver).
    for lost in [
        LinkStatus::DOWN,
        LinkStatus::from_netlink(true, None, None, Some(false), None),
    ] {
        let mut rig = Rig::new();
        rig.engage();
        rig.steps(3);
        rig.node.on_link_status(&lost);
        assert_zero_with(&mut rig, Fault::BusDown);
        let (_, d) = next_diag(&mut rig);
        assert!(d.link_watched);
        assert_eq!(d.bus_down_events, 1, "{lost:?}");
    }

    // A watch that cannot read (any more) says so on the bus.
    let mut rig = Rig::new();
    rig.node.on_link_status(&LinkStatus::DOWN);
    rig.node
        .on_link_unwatched("Address family not supported by protocol");
    let (_, d) = next_diag(&mut rig);
    assert!(!d.link_watched);
}

/// The DM1 a cycle sent, if any: (SPN, FMI).
fn dm1(report: &CycleReport) -> Option<(u32, u8)> {
    report.frames.iter().find_map(|f| {
        (f.id == can::spec::dm1::MESSAGE.id).then(|| {
            match can::decode(f, &Addresses::default()).unwrap() {
                Message::Dm1(d) => (d.spn, d.fmi),
                other => panic!("{other:?}"),
            }
        })
    })
}

#[test]
fn a_bus_off_and_restart_between_two_link_readings_is_a_bus_off_fault_and_is_counted() {
    use sheetpiler::bus::{CanDeviceStats, CanState, LinkStatus};
    // The controller is error-active at both readings, and no error frame came (lost in an
    // overflowing queue, say): only the driver's statistics show that it went bus-off and was
    // restarted in between.
    let reading = |bus_off: u32, restarts: u32, bus_error: u32| LinkStatus {
        up: true,
        can_state: Some(CanState::ErrorActive),
        error_counters: Some((0, 0)),
        carrier: Some(true),
        device_stats: Some(CanDeviceStats {
            bus_error,
            error_warning: bus_off,
            error_passive: bus_off,
            bus_off,
            arbitration_lost: 0,
            restarts,
        }),
    };
    let mut rig = Rig::new();
    // What the driver counted before the daemon started is history, not a fault.
    rig.node.on_link_status(&reading(3, 3, 500));
    rig.engage();
    let r = rig.steps(3);
    assert!(r.supervisor.valves_enabled, "{:?}", r.supervisor.faults);
    // More bus errors without a bus-off: no fault.
    rig.node.on_link_status(&reading(3, 3, 520));
    let r = rig.step();
    assert!(r.supervisor.valves_enabled, "{:?}", r.supervisor.faults);

    rig.node.on_link_status(&reading(4, 4, 900));
    assert_zero_with(&mut rig, Fault::BusOff);
    // Latched: the controller is error-active again, and the current stays zero while
    // enable is held.
    let r = rig.steps(20);
    assert!(is_zero(&valve_command(&r)));
    assert!(r.supervisor.faults.contains(Fault::BusOff));
    // DaemonErrorCounts counts it (since the daemon started: 1, not the driver's 4).
    let counts = next_error_counts(&mut rig);
    assert_eq!((counts.bus_off, counts.restarted), (1, 1), "{counts:?}");
    assert_eq!(counts.error_passive, 1, "{counts:?}");
}

#[test]
fn dm1_goes_out_on_a_change_of_its_dtc_at_most_once_per_dtc_and_second() {
    // J1939-73: every second and on a state change, no more than one state change per DTC
    // per second. DM1 is due every 100 cycles of 10 ms (the node's cycles 0, 100, 200, ...;
    // the rig starts past the address claim, at cycle 25).
    let mut rig = Rig::new();
    // Runs `n` cycles; each DM1 sent with the node's cycle number.
    let run = |rig: &mut Rig, n: usize| -> Vec<(u64, (u32, u8))> {
        (0..n)
            .filter_map(|_| {
                let r = rig.step();
                dm1(&r).map(|d| (rig.now_us / daemon_common::PERIOD_US - 1, d))
            })
            .collect()
    };
    let sent = run(&mut rig, 176);
    assert_eq!(
        sent,
        vec![(100, (0, 0)), (200, (0, 0))],
        "periodic only while nothing changes"
    );
    // Engaged, the boom inclinometer falls silent: its timeout fault goes out in the cycle
    // it is detected, not with the next periodic DM1.
    rig.engage();
    let silent_from = rig.now_us / daemon_common::PERIOD_US;
    rig.machine.silent = Some(0);
    let sent = run(&mut rig, 10);
    let &(fault_dm1, (spn, _)) = sent.first().expect("a DM1 on the new fault");
    assert_ne!(spn, 0);
    assert!(
        fault_dm1 <= silent_from + 5,
        "DM1 at cycle {fault_dm1}, the sensor silent from {silent_from} (timeout 3 cycles)"
    );
    assert_ne!(fault_dm1 % 100, 0, "not the periodic DM1");
    // The sensor comes back and the operator releases enable: the fault clears within the
    // second of its state-change DM1, so its clearing waits for the periodic DM1.
    rig.machine.silent = None;
    rig.machine.joystick.enable = can::Button::Released;
    let sent = run(&mut rig, 250);
    let &(cleared, _) = sent
        .iter()
        .find(|s| s.1 == (0, 0))
        .expect("a DM1 reports the cleared fault");
    assert_eq!(
        cleared % 100,
        0,
        "cleared at {cleared}: not before the periodic DM1"
    );
    for w in sent.windows(2) {
        assert!(
            w[1].0 - w[0].0 <= 100,
            "never more than a second without DM1: {w:?}"
        );
    }
}
