//! The link watch: a thread beside the control loop that reads the CAN interface's state over
//! netlink every [`POLL_CYCLES`] control periods ([`crate::bus::link::query`]) and hands each
//! change to the loop, which gives it to the node (`DaemonNode::on_link_status`).
//!
//! Why a thread: the netlink round trip blocks, and the control thread must not. Why polling
//! rather than a multicast subscription: the `socketcan` crate offers the request, a reading
//! every 100 ms is well inside the sensors' 30 ms timeouts' consequences (a down link also
//! fails the next write at once), and a poll cannot miss a state it does not subscribe to.
//! If the very first reading fails (no `AF_NETLINK` in the sandbox, say) the watch ends and
//! says so; later failures (the interface vanished) count as a link that is down.

use std::time::Duration;

use tokio::sync::mpsc;

use crate::bus::{LinkQueryError, LinkStatus, link};

/// Control periods between two readings (100 ms at the default 10 ms cycle).
pub const POLL_CYCLES: u32 = 10;

/// What the watch tells the loop.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkReport {
    /// The interface's state changed (the first reading always counts as a change).
    Status(LinkStatus),
    /// The state cannot be read at all; the watch has ended. The text says why.
    Unwatched(String),
}

/// Starts watching `interface`, polling every `period`. The thread ends on its own within
/// one period after the receiver is dropped (the loop ended).
///
/// # Errors
/// The operating system's error when the thread cannot be spawned.
pub fn spawn(interface: String, period: Duration) -> std::io::Result<mpsc::Receiver<LinkReport>> {
    let (tx, rx) = mpsc::channel(8);
    std::thread::Builder::new()
        .name("sheetpiler-link".into())
        .spawn(move || {
            // Spawned from the control thread, it would inherit SCHED_FIFO.
            super::leave_realtime("sheetpiler-link");
            watch(&interface, period, &tx, link::query);
        })?;
    Ok(rx)
}

/// The watch's loop, with the query as a parameter so that it is tested without a kernel.
fn watch(
    interface: &str,
    period: Duration,
    tx: &mpsc::Sender<LinkReport>,
    query: impl Fn(&str) -> Result<LinkStatus, LinkQueryError>,
) {
    let mut last: Option<LinkStatus> = None;
    loop {
        let status = match query(interface) {
            Ok(status) => status,
            Err(error) if last.is_none() => {
                // Never read: nothing to compare with, the watch is off.
                let _ = tx.blocking_send(LinkReport::Unwatched(error.to_string()));
                return;
            }
            Err(LinkQueryError::NoSuchInterface { .. }) => LinkStatus::DOWN,
            Err(error) => {
                tracing::debug!(%error, "link watch: one reading failed");
                tokio_free_sleep(period);
                continue;
            }
        };
        if last != Some(status) {
            if tx.blocking_send(LinkReport::Status(status)).is_err() {
                return;
            }
            last = Some(status);
        } else if tx.is_closed() {
            return;
        }
        tokio_free_sleep(period);
    }
}

/// A plain thread sleep (this thread has no tokio runtime).
fn tokio_free_sleep(period: Duration) {
    std::thread::sleep(period);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bus::CanState;

    fn status(up: bool, state: Option<CanState>) -> LinkStatus {
        LinkStatus {
            up,
            can_state: state,
            error_counters: None,
            carrier: Some(up),
            device_stats: None,
        }
    }

    #[test]
    fn changes_are_reported_once_each_and_a_vanished_interface_is_down() {
        let gone = || LinkQueryError::NoSuchInterface {
            interface: "can0".into(),
            message: "No such device".into(),
        };
        let script = std::sync::Mutex::new(vec![
            Ok(status(true, Some(CanState::ErrorActive))),
            Ok(status(true, Some(CanState::ErrorActive))),
            Ok(status(true, Some(CanState::BusOff))),
            Ok(status(true, Some(CanState::BusOff))),
            Err(gone()),
        ]);
        let (tx, mut rx) = mpsc::channel(16);
        let watcher = std::thread::spawn(move || {
            watch("can0", Duration::from_millis(1), &tx, |_| {
                let mut s = script.lock().map_err(|_| gone())?;
                // The last reading repeats once the script is used up.
                if s.len() > 1 {
                    s.remove(0)
                } else {
                    Err(gone())
                }
            });
        });
        let got: Vec<_> = (0..3).filter_map(|_| rx.blocking_recv()).collect();
        drop(rx);
        watcher.join().unwrap();
        assert_eq!(
            got,
            vec![
                LinkReport::Status(status(true, Some(CanState::ErrorActive))),
                LinkReport::Status(status(true, Some(CanState::BusOff))),
                LinkReport::Status(LinkStatus::DOWN),
            ]
        );
    }

    #[test]
    fn a_watch_that_never_reads_ends_and_says_why() {
        let (tx, mut rx) = mpsc::channel(4);
        watch("can0", Duration::ZERO, &tx, |_| {
            Err(LinkQueryError::Netlink {
                interface: "can0".into(),
                message: "Address family not supported by protocol".into(),
            })
        });
        match rx.try_recv() {
            Ok(LinkReport::Unwatched(why)) => {
                assert!(
                    why.contains("can0") && why.contains("not supported"),
                    "{why}"
                );
            }
            other => panic!("{other:?}"),
        }
    }
}
