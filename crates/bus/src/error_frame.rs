//! The kernel's CAN error-frame layout (`linux/can/error.h`), decoded into [`ErrorFrame`].
//!
//! A SocketCAN socket with an error mask receives error frames: `can_id` carries
//! `CAN_ERR_FLAG` and one bit per error class, `data[1]` the controller's status (warning,
//! passive, overflow), `data[6..8]` the TX/RX error counters. One frame often carries
//! several classes at once (controller problem and counters, bus error and protocol
//! violation), so every bit is decoded; the `socketcan` crate's own `CanError` keeps only
//! the first class of a frame.

/// `can_id` flag of an error frame.
pub const CAN_ERR_FLAG: u32 = 0x2000_0000;
/// TX timeout (by netdevice driver).
pub const CAN_ERR_TX_TIMEOUT: u32 = 0x0001;
/// Lost arbitration (`data[0]`: bit number).
pub const CAN_ERR_LOSTARB: u32 = 0x0002;
/// Controller problems (`data[1]`).
pub const CAN_ERR_CRTL: u32 = 0x0004;
/// Protocol violations (`data[2]`, `data[3]`).
pub const CAN_ERR_PROT: u32 = 0x0008;
/// Transceiver status (`data[4]`).
pub const CAN_ERR_TRX: u32 = 0x0010;
/// No acknowledge on transmission.
pub const CAN_ERR_ACK: u32 = 0x0020;
/// Bus off.
pub const CAN_ERR_BUSOFF: u32 = 0x0040;
/// Bus error (may flood).
pub const CAN_ERR_BUSERROR: u32 = 0x0080;
/// Controller restarted.
pub const CAN_ERR_RESTARTED: u32 = 0x0100;
/// TX/RX error counters in `data[6]`/`data[7]`.
pub const CAN_ERR_CNT: u32 = 0x0200;
/// Every class above: the error mask the adapter asks the kernel for.
pub const CAN_ERR_MASK: u32 = 0x1FFF_FFFF;

/// `data[1]` controller status: RX buffer overflow.
pub const CAN_ERR_CRTL_RX_OVERFLOW: u8 = 0x01;
/// TX buffer overflow.
pub const CAN_ERR_CRTL_TX_OVERFLOW: u8 = 0x02;
/// Reached warning level for RX errors.
pub const CAN_ERR_CRTL_RX_WARNING: u8 = 0x04;
/// Reached warning level for TX errors.
pub const CAN_ERR_CRTL_TX_WARNING: u8 = 0x08;
/// Reached error-passive status RX.
pub const CAN_ERR_CRTL_RX_PASSIVE: u8 = 0x10;
/// Reached error-passive status TX.
pub const CAN_ERR_CRTL_TX_PASSIVE: u8 = 0x20;
/// Recovered to error-active state.
pub const CAN_ERR_CRTL_ACTIVE: u8 = 0x40;

/// The CAN controller's fault-confinement state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum CanState {
    /// Error-active: normal operation.
    #[default]
    ErrorActive,
    /// An error counter reached the warning level (96).
    Warning,
    /// An error counter reached error-passive (128): the node may no longer signal errors.
    ErrorPassive,
    /// Bus-off (TX errors > 255): the node has left the bus.
    BusOff,
}

impl CanState {
    /// Short name for logs.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::ErrorActive => "error-active",
            Self::Warning => "warning",
            Self::ErrorPassive => "error-passive",
            Self::BusOff => "bus-off",
        }
    }
}

/// One decoded kernel error frame: which classes it reports, and the state it implies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ErrorFrame {
    /// The class bits of `can_id` (without `CAN_ERR_FLAG`).
    pub class_bits: u32,
    /// `data[1]`: controller status bits (zero unless the frame reports `CAN_ERR_CRTL`).
    pub controller: u8,
    /// TX error counter, when the frame carries counters.
    pub tx_errors: Option<u8>,
    /// RX error counter, when the frame carries counters.
    pub rx_errors: Option<u8>,
}

impl ErrorFrame {
    /// Decodes the kernel layout; `None` unless `can_id` carries `CAN_ERR_FLAG`.
    #[must_use]
    pub fn from_kernel(can_id: u32, data: &[u8]) -> Option<Self> {
        if can_id & CAN_ERR_FLAG == 0 {
            return None;
        }
        let byte = |i: usize| data.get(i).copied().unwrap_or(0);
        let class_bits = can_id & CAN_ERR_MASK & !CAN_ERR_FLAG;
        let counters = class_bits & CAN_ERR_CNT != 0;
        Some(Self {
            class_bits,
            controller: if class_bits & CAN_ERR_CRTL != 0 {
                byte(1)
            } else {
                0
            },
            tx_errors: counters.then(|| byte(6)),
            rx_errors: counters.then(|| byte(7)),
        })
    }

    /// The frame in the kernel layout (`can_id` with `CAN_ERR_FLAG`, 8 data bytes), as a CAN
    /// driver emits it; for tests and injection.
    #[must_use]
    pub fn to_kernel(&self) -> (u32, [u8; 8]) {
        let mut data = [0u8; 8];
        data[1] = self.controller;
        let mut bits = self.class_bits;
        if let (Some(tx), Some(rx)) = (self.tx_errors, self.rx_errors) {
            bits |= CAN_ERR_CNT;
            data[6] = tx;
            data[7] = rx;
        }
        (bits | CAN_ERR_FLAG, data)
    }

    /// Whether the frame reports class `bit` (one of the `CAN_ERR_*` class constants).
    #[must_use]
    pub const fn has(&self, bit: u32) -> bool {
        self.class_bits & bit != 0
    }

    /// The state the frame reports, if it reports one: bus-off wins, then passive, warning,
    /// and a restart or "active again" returns to error-active.
    #[must_use]
    pub const fn state(&self) -> Option<CanState> {
        let c = self.controller;
        if self.has(CAN_ERR_BUSOFF) {
            Some(CanState::BusOff)
        } else if c & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE) != 0 {
            Some(CanState::ErrorPassive)
        } else if c & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING) != 0 {
            Some(CanState::Warning)
        } else if self.has(CAN_ERR_RESTARTED) || c & CAN_ERR_CRTL_ACTIVE != 0 {
            Some(CanState::ErrorActive)
        } else {
            None
        }
    }

    /// The controller reports an RX or TX buffer overflow.
    #[must_use]
    pub const fn overflow(&self) -> bool {
        self.controller & (CAN_ERR_CRTL_RX_OVERFLOW | CAN_ERR_CRTL_TX_OVERFLOW) != 0
    }
}

/// Error frames counted per class since start; never reset while the daemon runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ErrorCounts {
    /// Every error frame received.
    pub total: u64,
    /// Bus-off reports.
    pub bus_off: u64,
    /// Error-passive reports.
    pub error_passive: u64,
    /// Warning-level reports.
    pub warning: u64,
    /// Protocol violations and bus errors.
    pub protocol: u64,
    /// Missing acknowledgements.
    pub ack: u64,
    /// Lost arbitrations.
    pub lost_arbitration: u64,
    /// Controller RX/TX overflows.
    pub overflow: u64,
    /// Controller restarts (after bus-off).
    pub restarted: u64,
}

impl ErrorCounts {
    /// Counts one error frame in each class it reports.
    pub fn count(&mut self, e: &ErrorFrame) {
        let add = |n: &mut u64, yes: bool| *n += u64::from(yes);
        self.total += 1;
        let state = e.state();
        add(&mut self.bus_off, state == Some(CanState::BusOff));
        add(
            &mut self.error_passive,
            state == Some(CanState::ErrorPassive),
        );
        add(&mut self.warning, state == Some(CanState::Warning));
        add(
            &mut self.protocol,
            e.has(CAN_ERR_PROT) || e.has(CAN_ERR_BUSERROR),
        );
        add(&mut self.ack, e.has(CAN_ERR_ACK));
        add(&mut self.lost_arbitration, e.has(CAN_ERR_LOSTARB));
        add(&mut self.overflow, e.overflow());
        add(&mut self.restarted, e.has(CAN_ERR_RESTARTED));
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::indexing_slicing)]
    use super::*;

    #[test]
    fn the_kernel_layout_decodes_every_class() {
        // What a controller emits on going error-passive: CRTL with TX passive, counters.
        let (id, data) = (
            CAN_ERR_FLAG | CAN_ERR_CRTL | CAN_ERR_CNT,
            [0, CAN_ERR_CRTL_TX_PASSIVE, 0, 0, 0, 0, 130, 4],
        );
        let e = ErrorFrame::from_kernel(id, &data).unwrap();
        assert_eq!(e.state(), Some(CanState::ErrorPassive));
        assert_eq!((e.tx_errors, e.rx_errors), (Some(130), Some(4)));
        assert_eq!(e.to_kernel(), (id, data));
        let busoff = ErrorFrame::from_kernel(CAN_ERR_FLAG | CAN_ERR_BUSOFF, &[0; 8]).unwrap();
        assert_eq!(busoff.state(), Some(CanState::BusOff));
        let warn = ErrorFrame::from_kernel(
            CAN_ERR_FLAG | CAN_ERR_CRTL,
            &[0, CAN_ERR_CRTL_RX_WARNING, 0, 0, 0, 0, 0, 0],
        )
        .unwrap();
        assert_eq!(warn.state(), Some(CanState::Warning));
        let restart = ErrorFrame::from_kernel(CAN_ERR_FLAG | CAN_ERR_RESTARTED, &[]).unwrap();
        assert_eq!(restart.state(), Some(CanState::ErrorActive));
        assert!(ErrorFrame::from_kernel(0x0CF0_2990, &[0; 8]).is_none());

        let mut n = ErrorCounts::default();
        for (bits, ctrl) in [
            (CAN_ERR_BUSOFF, 0),
            (
                CAN_ERR_CRTL,
                CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_RX_OVERFLOW,
            ),
            (CAN_ERR_CRTL, CAN_ERR_CRTL_TX_WARNING),
            (CAN_ERR_PROT | CAN_ERR_BUSERROR, 0),
            (CAN_ERR_ACK, 0),
            (CAN_ERR_LOSTARB, 0),
            (CAN_ERR_RESTARTED, 0),
        ] {
            let mut data = [0; 8];
            data[1] = ctrl;
            n.count(&ErrorFrame::from_kernel(CAN_ERR_FLAG | bits, &data).unwrap());
        }
        assert_eq!(
            n,
            ErrorCounts {
                total: 7,
                bus_off: 1,
                error_passive: 1,
                warning: 1,
                protocol: 1,
                ack: 1,
                lost_arbitration: 1,
                overflow: 1,
                restarted: 1,
            }
        );
    }
}
