//! An in-memory CAN bus: every frame sent by one endpoint reaches every other endpoint, in
//! order, as on a real bus (without arbitration delays or losses).
//!
//! ```
//! # tokio_test_block_on(async {
//! use sheetpiler_bus::{Bus, memory::MemoryBus};
//! use sheetpiler_can::Frame;
//! let bus = MemoryBus::new();
//! let mut a = bus.endpoint();
//! let mut b = bus.endpoint();
//! let frame = Frame::new(0x0CF0_2990, &[0xFF; 8]).unwrap();
//! a.send(&frame).await.unwrap();
//! assert_eq!(b.recv().await.unwrap(), frame);
//! # });
//! # fn tokio_test_block_on<F: std::future::Future>(f: F) -> F::Output {
//! #     tokio::runtime::Builder::new_current_thread().build().unwrap().block_on(f)
//! # }
//! ```

use std::sync::{Arc, Mutex, PoisonError};

use tokio::sync::mpsc;

use super::{Bus, BusError, ErrorFrame, Received, Stamped};
use sheetpiler_can::Frame;

/// The receive queues of the attached endpoints, each with its endpoint number.
type Taps = Vec<(usize, mpsc::UnboundedSender<Stamped>)>;

/// The shared medium; create endpoints from it.
#[derive(Clone, Default)]
pub struct MemoryBus {
    taps: Arc<Mutex<Taps>>,
}

impl MemoryBus {
    /// A bus with no endpoints yet.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Attaches a new endpoint; it receives every frame sent by the others from now on.
    #[must_use]
    pub fn endpoint(&self) -> MemoryEndpoint {
        let (tx, rx) = mpsc::unbounded_channel();
        let mut taps = self.taps.lock().unwrap_or_else(PoisonError::into_inner);
        let id = taps.len();
        taps.push((id, tx));
        MemoryEndpoint {
            id,
            bus: self.clone(),
            rx,
        }
    }

    /// Delivers a CAN error frame to every endpoint, as a controller reports a bus problem
    /// to every socket with an error mask (tests inject bus-off, error-passive, ...).
    pub fn inject_error(&self, error: &ErrorFrame) {
        self.deliver(None, Received::Error(*error));
    }

    fn broadcast(&self, from: usize, frame: &Frame) {
        self.deliver(Some(from), Received::Frame(*frame));
    }

    fn deliver(&self, from: Option<usize>, received: Received) {
        // Stamped when sent: the medium has no delay, so that is when every tap receives it.
        let item = Stamped {
            received,
            at: tokio::time::Instant::now(),
        };
        let mut taps = self.taps.lock().unwrap_or_else(PoisonError::into_inner);
        // Endpoints that were dropped are forgotten, like a node unplugged from the bus.
        taps.retain(|(id, tx)| Some(*id) == from || tx.send(item).is_ok());
    }
}

/// One node's connection to a [`MemoryBus`].
pub struct MemoryEndpoint {
    id: usize,
    bus: MemoryBus,
    rx: mpsc::UnboundedReceiver<Stamped>,
}

impl MemoryEndpoint {
    /// Returns a received data frame if one is queued, without waiting (error frames
    /// queued before it are skipped).
    pub fn try_recv(&mut self) -> Option<Frame> {
        loop {
            match self.rx.try_recv().ok()?.received {
                Received::Frame(frame) => return Some(frame),
                Received::Error(_) => {}
            }
        }
    }

    /// Sends without waiting (the in-memory bus never blocks).
    pub fn send_now(&self, frame: &Frame) {
        self.bus.broadcast(self.id, frame);
    }
}

impl Bus for MemoryEndpoint {
    async fn recv_stamped(&mut self) -> Result<Stamped, BusError> {
        self.rx.recv().await.ok_or(BusError::Closed)
    }

    async fn send(&mut self, frame: &Frame) -> Result<(), BusError> {
        self.send_now(frame);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn frames_reach_every_other_endpoint_in_order_but_not_the_sender() {
        let bus = MemoryBus::new();
        let mut a = bus.endpoint();
        let mut b = bus.endpoint();
        let mut c = bus.endpoint();
        let f1 = Frame::new(0x18FF_30A0, &[1, 2, 3]).unwrap();
        let f2 = Frame::new(0x18FF_31A0, &[4]).unwrap();
        a.send(&f1).await.unwrap();
        a.send(&f2).await.unwrap();
        assert_eq!(b.recv().await.unwrap(), f1);
        assert_eq!(b.recv().await.unwrap(), f2);
        assert_eq!(c.try_recv(), Some(f1));
        assert_eq!(c.try_recv(), Some(f2));
        assert_eq!(a.try_recv(), None);
    }

    #[tokio::test(start_paused = true)]
    async fn a_frame_read_late_keeps_its_send_time() {
        let bus = MemoryBus::new();
        let a = bus.endpoint();
        let mut b = bus.endpoint();
        let f = Frame::new(0x18FF_30A0, &[1]).unwrap();
        let sent = tokio::time::Instant::now();
        a.send_now(&f);
        tokio::time::sleep(std::time::Duration::from_millis(25)).await;
        let got = b.recv_stamped().await.unwrap();
        assert_eq!(got.received, Received::Frame(f));
        assert_eq!(got.at, sent);
    }
}
