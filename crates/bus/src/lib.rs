//! The edge adapter between the daemon (or the plant) and a CAN bus.
//!
//! Everything above [`Bus`] is identical whether frames travel over SocketCAN
//! ([`socketcan::SocketCanBus`]) or over the in-memory bus ([`memory::MemoryBus`]) that the
//! in-process tests and the simulation mode share with the plant model. So what the in-process
//! tests prove about the cycle holds on the real bus. Besides data frames a bus delivers
//! the controller's error frames ([`error_frame`], the kernel's layout) as
//! [`Received::Error`], so bus-off and error-passive reach the daemon on both adapters.
//!
//! Every item comes with the time it reached the host ([`Stamped::at`], on tokio's monotonic
//! clock): the kernel's receive timestamp on SocketCAN, the send time on the in-memory bus.
//! The daemon judges freshness and rates by it, not by when it got round to reading.
//!
//! [`link`] reads the interface's state over netlink (up/down, the controller's state and
//! error counters), for the daemon's link watch beside the bus.

pub mod error_frame;
pub mod link;
pub mod memory;
pub mod socketcan;

pub use error_frame::{CanState, ErrorCounts, ErrorFrame};
pub use link::{CanDeviceStats, LinkQueryError, LinkStatus};

use sheetpiler_can::Frame;

/// Why a bus operation failed. The cycle maps any of them to the safe state.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The interface could not be opened or configured; the message names it.
    #[error("cannot open CAN interface {interface}: {source}")]
    Open {
        /// Interface name, e.g. `can0`.
        interface: String,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// Reading or writing failed, for example because the interface went down.
    #[error("CAN I/O on {interface} failed: {source}")]
    Io {
        /// Interface name.
        interface: String,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The other end of an in-memory bus is gone.
    #[error("in-memory bus closed")]
    Closed,
}

impl BusError {
    /// True when the error says the interface is down (ENETDOWN/ENXIO/ENODEV), so the caller
    /// can hold and retry instead of exiting.
    #[must_use]
    pub fn is_link_down(&self) -> bool {
        match self {
            Self::Io { source, .. } | Self::Open { source, .. } => matches!(
                source.raw_os_error(),
                Some(code) if code == ENETDOWN || code == ENXIO || code == ENODEV
            ),
            Self::Closed => false,
        }
    }
}

// errno values on Linux (asm-generic), named here so the check above reads as what it means.
const ENXIO: i32 = 6;
const ENODEV: i32 = 19;
const ENETDOWN: i32 = 100;

/// What a bus endpoint received: a data frame of the contract, or a CAN error frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Received {
    /// A 29-bit data frame.
    Frame(Frame),
    /// A CAN error frame (bus-off, error-passive, protocol errors, ...).
    Error(ErrorFrame),
}

/// A received item with the time it reached this host, on tokio's monotonic clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stamped {
    /// The data frame or error frame.
    pub received: Received,
    /// When it was received: the kernel's receive timestamp mapped onto the monotonic clock
    /// (SocketCAN), or the send time (in-memory bus). Never later than the read.
    pub at: tokio::time::Instant,
}

/// A CAN bus endpoint: receive any frame that passes the endpoint's filter, send frames.
///
/// Implementations keep their own receive queue so that a reader that is briefly slow loses
/// nothing; frames lost anyway show up as gaps in the senders' rolling counters.
#[allow(async_fn_in_trait)]
pub trait Bus {
    /// Waits for the next received data frame or error frame, with its receive time.
    async fn recv_stamped(&mut self) -> Result<Stamped, BusError>;
    /// Waits for the next received data frame or error frame.
    async fn recv_any(&mut self) -> Result<Received, BusError> {
        Ok(self.recv_stamped().await?.received)
    }
    /// Waits for the next received data frame, skipping error frames (for nodes that do not
    /// judge the bus, such as the plant model).
    async fn recv(&mut self) -> Result<Frame, BusError> {
        loop {
            if let Received::Frame(frame) = self.recv_any().await? {
                return Ok(frame);
            }
        }
    }
    /// Sends one frame (waits for room in the transmit queue, never drops silently).
    async fn send(&mut self, frame: &Frame) -> Result<(), BusError>;
    /// The kernel interface behind this bus, whose state [`link::query`] can read; `None`
    /// for a bus without one (in-memory).
    fn interface(&self) -> Option<&str> {
        None
    }
}
