//! The daemon's systemd integration seen from the service manager's side: the test plays
//! systemd, binding the datagram socket that `NOTIFY_SOCKET` names, and checks that the
//! daemon sends READY=1, STATUS= on mode changes, WATCHDOG=1 at about half the watchdog
//! interval, and that the pings stop when the control cycle stalls (so systemd would
//! restart it).
//!
//! `WATCHDOG_PID` is left unset: systemd sets it to the main PID so that children which
//! inherit the environment do not ping, but a test only learns the child's PID after
//! spawning it. sd-notify 0.5's `watchdog_enabled` accepts an unset `WATCHDOG_PID` (it
//! compares it with the own PID only when it is present), so the daemon still pings; a
//! `WATCHDOG_PID` of another process must silence it, which the last test checks.
//!
//! Timing is wall-clock, so every assertion is about presence or absence with wide margins,
//! never about tight intervals.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use std::os::unix::net::UnixDatagram;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The watchdog interval handed to the daemon, as systemd would for WatchdogSec=200ms.
const WATCHDOG_USEC: u64 = 200_000;

/// How long each run is watched.
const OBSERVE: Duration = Duration::from_secs(4);

/// The daemon's test hook: its control cycle stops meeting its deadline this long after
/// start.
const STALL_AFTER_S: f64 = 1.5;

/// Arguments that run the daemon against the in-process plant in real time (10 ms timer
/// cycles on the wall clock), writing its outputs to the temp dir.
const SIMULATE_ARGS: [&str; 2] = ["simulate", "--realtime"];

/// One notification assignment (`READY=1`, `STATUS=...`) and when it arrived.
#[derive(Debug, Clone)]
struct Notification {
    at: Duration,
    assignment: String,
}

/// Kills the daemon when the test ends, whether it passed or not.
struct Daemon(Child);

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A socket path short enough for `sun_path` (108 bytes) wherever the tree is checked out.
fn socket_path(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sheetpiler-notify-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir.join("notify.sock")
}

/// What one daemon run sent, and whether the daemon was still running at the end.
struct Run {
    notifications: Vec<Notification>,
    still_running: bool,
}

/// Starts the daemon with `extra_args`, plays the service manager for [`OBSERVE`], and
/// collects every assignment the daemon sent.
fn run_daemon(test: &str, extra_args: &[&str], watchdog_pid: Option<u32>) -> Run {
    let path = socket_path(test);
    let socket = UnixDatagram::bind(&path).unwrap();
    socket
        .set_read_timeout(Some(Duration::from_millis(50)))
        .unwrap();

    let mut command = Command::new(env!("CARGO_BIN_EXE_sheetpilerd"));
    command
        .args(SIMULATE_ARGS)
        .arg("--out")
        .arg(path.with_extension("out"))
        .args(extra_args)
        .env("NOTIFY_SOCKET", &path)
        .env("WATCHDOG_USEC", WATCHDOG_USEC.to_string())
        .env_remove("WATCHDOG_PID")
        .stdin(Stdio::null())
        .stdout(Stdio::null());
    if let Some(pid) = watchdog_pid {
        command.env("WATCHDOG_PID", pid.to_string());
    }
    let start = Instant::now();
    let mut daemon = Daemon(command.spawn().unwrap());

    let mut notifications = Vec::new();
    let mut buf = [0_u8; 4096];
    while start.elapsed() < OBSERVE {
        match socket.recv(&mut buf) {
            Ok(len) => {
                let at = start.elapsed();
                let text = String::from_utf8_lossy(&buf[..len]).into_owned();
                notifications.extend(text.lines().filter(|line| !line.is_empty()).map(|line| {
                    Notification {
                        at,
                        assignment: line.to_string(),
                    }
                }));
            }
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(e) => panic!("receiving notifications: {e}"),
        }
    }
    let still_running = daemon.0.try_wait().unwrap().is_none();
    let _ = std::fs::remove_dir_all(path.parent().unwrap());
    Run {
        notifications,
        still_running,
    }
}

fn times_of(run: &Run, assignment: &str) -> Vec<Duration> {
    run.notifications
        .iter()
        .filter(|n| n.assignment == assignment)
        .map(|n| n.at)
        .collect()
}

fn statuses(run: &Run) -> Vec<&str> {
    run.notifications
        .iter()
        .filter_map(|n| n.assignment.strip_prefix("STATUS="))
        .collect()
}

/// The median gap between consecutive times.
fn median_gap(times: &[Duration]) -> Option<Duration> {
    let mut gaps: Vec<Duration> = times.windows(2).map(|w| w[1] - w[0]).collect();
    gaps.sort();
    gaps.get(gaps.len() / 2).copied()
}

#[test]
fn ready_status_and_watchdog_pings_reach_the_service_manager() {
    let run = run_daemon("steady", &[], None);
    assert!(
        run.still_running,
        "the daemon exited early: {:?}",
        run.notifications
    );

    let ready = times_of(&run, "READY=1");
    assert_eq!(
        ready.len(),
        1,
        "READY=1 must be sent once: {:?}",
        run.notifications
    );
    let ready_at = ready[0];

    // STATUS= reports supervisor modes: the run goes through more than one, and a status is
    // sent when the mode changes, not repeated every cycle.
    let statuses = statuses(&run);
    assert!(
        !statuses.is_empty(),
        "no STATUS= sent: {:?}",
        run.notifications
    );
    assert!(
        statuses.windows(2).all(|w| w[0] != w[1]),
        "STATUS= repeated without a mode change: {statuses:?}"
    );
    let mut distinct = statuses.clone();
    distinct.sort_unstable();
    distinct.dedup();
    assert!(distinct.len() >= 2, "no mode change reported: {statuses:?}");

    // Pings at about WATCHDOG_USEC/2 once running: over the observed time that is
    // (OBSERVE - ready_at) / 100 ms of them. Demand a third of that and a median gap
    // between an eighth and the whole interval: loose enough for a loaded machine, tight
    // enough to catch a daemon that pings once, never, or every cycle.
    let interval = Duration::from_micros(WATCHDOG_USEC);
    let pings: Vec<Duration> = times_of(&run, "WATCHDOG=1")
        .into_iter()
        .filter(|t| *t >= ready_at)
        .collect();
    let expected = (OBSERVE - ready_at).as_secs_f64() / (interval / 2).as_secs_f64();
    assert!(
        pings.len() as f64 >= expected / 3.0,
        "{} WATCHDOG=1 after READY=1, expected about {expected:.0}",
        pings.len()
    );
    let median = median_gap(&pings).unwrap();
    assert!(
        median >= interval / 8 && median <= interval,
        "median gap between pings {median:?} for a watchdog interval of {interval:?}"
    );
}

#[test]
fn watchdog_pings_stop_when_the_control_cycle_stalls() {
    let stall = STALL_AFTER_S.to_string();
    let run = run_daemon("stall", &["--stall-after-s", &stall], None);
    // A daemon that exits also stops pinging; the point is a live but stalled one.
    assert!(
        run.still_running,
        "the daemon exited instead of stalling: {:?}",
        run.notifications
    );

    let ready_at = times_of(&run, "READY=1")
        .first()
        .copied()
        .expect("no READY=1");
    let stall_at = Duration::from_secs_f64(STALL_AFTER_S);
    assert!(ready_at < stall_at, "READY=1 only after the stall began");
    let pings = times_of(&run, "WATCHDOG=1");
    assert!(
        pings.iter().any(|t| *t >= ready_at && *t < stall_at),
        "no WATCHDOG=1 before the stall: {pings:?}"
    );
    // One interval of grace after the stall begins, for a ping already on its way, and more
    // for a slow machine; after that, silence until the end of the run.
    let silence_from = stall_at + Duration::from_secs(1);
    assert!(
        silence_from + Duration::from_secs(1) <= OBSERVE,
        "observation too short"
    );
    let late: Vec<&Duration> = pings.iter().filter(|t| **t >= silence_from).collect();
    assert!(
        late.is_empty(),
        "WATCHDOG=1 still sent during the stall: {late:?}"
    );
}

#[test]
fn no_watchdog_pings_when_watchdog_pid_names_another_process() {
    // systemd sets WATCHDOG_PID to the main process; anything else inheriting the
    // environment must not ping. Here it names the test process, not the daemon.
    let run = run_daemon("other-pid", &[], Some(std::process::id()));
    assert!(
        run.still_running,
        "the daemon exited early: {:?}",
        run.notifications
    );
    assert_eq!(
        times_of(&run, "READY=1").len(),
        1,
        "READY=1 must still be sent"
    );
    assert!(
        times_of(&run, "WATCHDOG=1").is_empty(),
        "WATCHDOG=1 sent although WATCHDOG_PID names another process"
    );
}
