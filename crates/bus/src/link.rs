//! The interface's state as the kernel reports it over netlink (`RTM_GETLINK`, through the
//! `socketcan` crate's `nl` module): administratively up or down, the CAN controller's state
//! (error-active … bus-off, stopped), its TX/RX error counters and the driver's statistics
//! (`IFLA_INFO_XSTATS`: bus-off entries and controller restarts among them, which `socketcan`
//! does not parse, so they are read here through `neli`); and beside it the carrier
//! (`/sys/class/net/<if>/carrier`), which the kernel's CAN drivers drop at bus-off until the
//! controller is restarted, and which an interface whose transceiver or adapter failed reports
//! off while still administratively up.
//!
//! The daemon polls it from a thread of its own (`sheetpiler::daemon::linkwatch`), so a link
//! that goes down is seen even while nothing is read or written, and a controller that went
//! bus-off and was restarted between two error frames still shows in its state, and one that
//! went bus-off and was restarted between two readings shows in the statistics' counts. A vcan
//! interface has no controller: its state and statistics are `None` and only up/down counts.

use neli::{
    consts::{
        nl::NlmF,
        rtnl::{Ifla, IflaInfo, RtAddrFamily, Rtm},
        socket::NlFamily,
    },
    nl::{NlPayload, NlmsghdrBuilder},
    rtnl::{Ifinfomsg, IfinfomsgBuilder},
    socket::synchronous::NlSocketHandle,
    utils::Groups,
};
use socketcan::nl::{CanInterface, CanState as NlCanState};

use super::CanState;

/// One reading of the interface's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LinkStatus {
    /// The interface exists, is administratively up (`IFF_UP`) and its controller is neither
    /// stopped nor sleeping.
    pub up: bool,
    /// The CAN controller's state; `None` for an interface without one (vcan) or when down.
    pub can_state: Option<CanState>,
    /// The controller's TX and RX error counters, when the driver reports them.
    pub error_counters: Option<(u16, u16)>,
    /// The carrier (`IFF_LOWER_UP`): `Some(false)` = no carrier, `None` = not readable (the
    /// interface is down or gone).
    pub carrier: Option<bool>,
    /// The driver's event counts since the interface was created; `None` for an interface
    /// without a CAN controller (vcan) or when they cannot be read.
    pub device_stats: Option<CanDeviceStats>,
}

impl LinkStatus {
    /// The status of an interface that is gone or down.
    pub const DOWN: Self = Self {
        up: false,
        can_state: None,
        error_counters: None,
        carrier: None,
        device_stats: None,
    };

    /// The status from what netlink reported (the `IFF_UP` flag, `IFLA_CAN_STATE`,
    /// `IFLA_CAN_BERR_COUNTER`, `IFLA_INFO_XSTATS`) and the carrier; pure, so the mapping is
    /// tested without a kernel. Up means administratively up, the controller neither stopped
    /// nor sleeping, and a carrier unless none is reported.
    #[must_use]
    pub fn from_netlink(
        admin_up: bool,
        state: Option<NlCanState>,
        counters: Option<(u16, u16)>,
        carrier: Option<bool>,
        device_stats: Option<CanDeviceStats>,
    ) -> Self {
        let can_state = match state {
            Some(NlCanState::ErrorActive) => Some(CanState::ErrorActive),
            Some(NlCanState::ErrorWarning) => Some(CanState::Warning),
            Some(NlCanState::ErrorPassive) => Some(CanState::ErrorPassive),
            Some(NlCanState::BusOff) => Some(CanState::BusOff),
            Some(NlCanState::Stopped | NlCanState::Sleeping) | None => None,
        };
        let stopped = matches!(state, Some(NlCanState::Stopped | NlCanState::Sleeping));
        Self {
            up: admin_up && !stopped && carrier != Some(false),
            can_state,
            error_counters: counters,
            carrier,
            device_stats,
        }
    }
}

/// The kernel's statistics of a CAN device (`struct can_device_stats` of
/// `linux/can/netlink.h`, sent as `IFLA_INFO_XSTATS`): counts of state changes and events the
/// driver saw, kept from the interface's creation; `ip -details -statistics link` shows them.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CanDeviceStats {
    /// Bus (protocol) errors.
    pub bus_error: u32,
    /// Changes to the error-warning state.
    pub error_warning: u32,
    /// Changes to the error-passive state.
    pub error_passive: u32,
    /// Changes to the bus-off state.
    pub bus_off: u32,
    /// Arbitrations lost.
    pub arbitration_lost: u32,
    /// Controller restarts (after bus-off, automatic or `ip link set … type can restart`).
    pub restarts: u32,
}

impl CanDeviceStats {
    /// The size of the kernel's struct: six native-endian `u32`.
    pub const KERNEL_LEN: usize = 24;

    /// Reads the kernel's struct; `None` when `bytes` is shorter than [`Self::KERNEL_LEN`]
    /// (a longer payload, from a kernel that added fields, is read for the six it has).
    #[must_use]
    pub fn from_kernel(bytes: &[u8]) -> Option<Self> {
        let word = |i: usize| -> Option<u32> {
            let b: [u8; 4] = bytes.get(4 * i..4 * i + 4)?.try_into().ok()?;
            Some(u32::from_ne_bytes(b))
        };
        Some(Self {
            bus_error: word(0)?,
            error_warning: word(1)?,
            error_passive: word(2)?,
            bus_off: word(3)?,
            arbitration_lost: word(4)?,
            restarts: word(5)?,
        })
    }

    /// What `self`, read after `earlier`, counted since, field by field; a count that went
    /// down (the interface was re-created, its driver's counts started again) adds nothing.
    #[must_use]
    pub fn counted_since(&self, earlier: &Self) -> Self {
        Self {
            bus_error: self.bus_error.saturating_sub(earlier.bus_error),
            error_warning: self.error_warning.saturating_sub(earlier.error_warning),
            error_passive: self.error_passive.saturating_sub(earlier.error_passive),
            bus_off: self.bus_off.saturating_sub(earlier.bus_off),
            arbitration_lost: self
                .arbitration_lost
                .saturating_sub(earlier.arbitration_lost),
            restarts: self.restarts.saturating_sub(earlier.restarts),
        }
    }

    /// Whether `self`, read after `earlier`, counts a bus-off entry or a controller restart
    /// that `earlier` did not: the controller went bus-off in between, whatever its state now.
    #[must_use]
    pub fn bus_off_since(&self, earlier: &Self) -> bool {
        let d = self.counted_since(earlier);
        d.bus_off > 0 || d.restarts > 0
    }

    /// Adds `other`'s counts to these, saturating.
    #[must_use]
    pub fn plus(&self, other: &Self) -> Self {
        Self {
            bus_error: self.bus_error.saturating_add(other.bus_error),
            error_warning: self.error_warning.saturating_add(other.error_warning),
            error_passive: self.error_passive.saturating_add(other.error_passive),
            bus_off: self.bus_off.saturating_add(other.bus_off),
            arbitration_lost: self.arbitration_lost.saturating_add(other.arbitration_lost),
            restarts: self.restarts.saturating_add(other.restarts),
        }
    }
}

/// Why the interface's state could not be read over netlink.
#[derive(Debug, thiserror::Error)]
pub enum LinkQueryError {
    /// The interface name is unknown to the kernel (unplugged, renamed, never created).
    #[error("CAN interface {interface} does not exist: {message}")]
    NoSuchInterface {
        /// Interface name.
        interface: String,
        /// What the kernel said.
        message: String,
    },
    /// The netlink request failed (no `AF_NETLINK` in the sandbox, no permission, …).
    #[error("cannot read the state of CAN interface {interface} over netlink: {message}")]
    Netlink {
        /// Interface name.
        interface: String,
        /// What the netlink stack said.
        message: String,
    },
}

/// Reads the state of `interface` once (one netlink round trip; blocking, so call it off the
/// control thread).
///
/// # Errors
/// [`LinkQueryError::NoSuchInterface`] when the name does not resolve,
/// [`LinkQueryError::Netlink`] when the request fails.
pub fn query(interface: &str) -> Result<LinkStatus, LinkQueryError> {
    let iface = CanInterface::open(interface).map_err(|e| LinkQueryError::NoSuchInterface {
        interface: interface.to_owned(),
        message: e.to_string(),
    })?;
    let details = iface.details().map_err(|e| LinkQueryError::Netlink {
        interface: interface.to_owned(),
        message: e.to_string(),
    })?;
    Ok(LinkStatus::from_netlink(
        details.is_up,
        details.can.state,
        details.can.berr_counter.map(|c| (c.txerr, c.rxerr)),
        carrier(interface),
        // The statistics are a second round trip; when it fails the rest of the reading
        // still stands (state, counters and carrier judge the link on their own).
        device_stats(details.index).ok().flatten(),
    ))
}

/// Reads the driver's statistics of the interface with index `if_index` (one `RTM_GETLINK`
/// round trip): `Ok(None)` when the kernel sends none (no CAN controller: vcan).
fn device_stats(if_index: u32) -> Result<Option<CanDeviceStats>, String> {
    let index = i32::try_from(if_index).map_err(|e| e.to_string())?;
    let sock = NlSocketHandle::connect(NlFamily::Route, None, Groups::empty())
        .map_err(|e| e.to_string())?;
    let info: Ifinfomsg = IfinfomsgBuilder::default()
        .ifi_family(RtAddrFamily::Unspecified)
        .ifi_index(index)
        .build()
        .map_err(|e| e.to_string())?;
    let request = NlmsghdrBuilder::default()
        .nl_type(Rtm::Getlink)
        .nl_flags(NlmF::REQUEST)
        .nl_payload(NlPayload::Payload(info))
        .build()
        .map_err(|e| e.to_string())?;
    sock.send(&request).map_err(|e| e.to_string())?;
    let (replies, _) = sock.recv::<Rtm, Ifinfomsg>().map_err(|e| e.to_string())?;
    for reply in replies {
        let reply = reply.map_err(|e| e.to_string())?;
        if let NlPayload::Err(error) = reply.nl_payload() {
            return Err(format!("netlink error {}", -*error.error()));
        }
        let Some(payload) = reply.get_payload() else {
            continue;
        };
        for attr in payload.rtattrs().iter() {
            if *attr.rta_type() != Ifla::Linkinfo {
                continue;
            }
            let nested = attr
                .get_attr_handle::<IflaInfo>()
                .map_err(|e| e.to_string())?;
            for inner in nested.get_attrs() {
                if *inner.rta_type() == IflaInfo::Xstats {
                    return Ok(CanDeviceStats::from_kernel(inner.rta_payload().as_ref()));
                }
            }
        }
        return Ok(None);
    }
    Ok(None)
}

/// The interface's carrier from sysfs: `Some(true)`/`Some(false)` for "1"/"0"; `None` when the
/// file cannot be read (the kernel refuses it while the interface is down) or says anything else.
fn carrier(interface: &str) -> Option<bool> {
    let text = std::fs::read_to_string(format!("/sys/class/net/{interface}/carrier")).ok()?;
    match text.trim() {
        "1" => Some(true),
        "0" => Some(false),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_controller_states_map_one_to_one_and_stopped_is_down() {
        let cases = [
            (NlCanState::ErrorActive, true, Some(CanState::ErrorActive)),
            (NlCanState::ErrorWarning, true, Some(CanState::Warning)),
            (NlCanState::ErrorPassive, true, Some(CanState::ErrorPassive)),
            (NlCanState::BusOff, true, Some(CanState::BusOff)),
            (NlCanState::Stopped, false, None),
            (NlCanState::Sleeping, false, None),
        ];
        for (nl, up, state) in cases {
            let s = LinkStatus::from_netlink(true, Some(nl), Some((200, 7)), Some(true), None);
            assert_eq!((s.up, s.can_state), (up, state), "{nl:?}");
            assert_eq!(s.error_counters, Some((200, 7)));
        }
    }

    #[test]
    fn an_interface_without_a_controller_counts_only_up_and_down() {
        assert_eq!(
            LinkStatus::from_netlink(true, None, None, Some(true), None),
            LinkStatus {
                up: true,
                can_state: None,
                error_counters: None,
                carrier: Some(true),
                device_stats: None,
            }
        );
        assert_eq!(
            LinkStatus::from_netlink(false, None, None, None, None),
            LinkStatus::DOWN
        );
    }

    #[test]
    fn no_carrier_is_down_even_when_administratively_up_and_an_unknown_carrier_is_not() {
        // A controller at bus-off without automatic restart: the driver drops the carrier.
        let s = LinkStatus::from_netlink(true, Some(NlCanState::BusOff), None, Some(false), None);
        assert!(!s.up);
        assert_eq!(s.can_state, Some(CanState::BusOff));
        assert!(LinkStatus::from_netlink(true, Some(NlCanState::ErrorActive), None, None, None).up);
    }

    #[test]
    fn the_kernels_device_statistics_are_read_field_by_field() {
        // struct can_device_stats as the kernel sends it: bus_error, error_warning,
        // error_passive, bus_off, arbitration_lost, restarts.
        let words: [u32; 6] = [1_000_017, 5, 3, 2, 40, 2];
        let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_ne_bytes()).collect();
        let stats = CanDeviceStats::from_kernel(&bytes).unwrap();
        assert_eq!(
            stats,
            CanDeviceStats {
                bus_error: 1_000_017,
                error_warning: 5,
                error_passive: 3,
                bus_off: 2,
                arbitration_lost: 40,
                restarts: 2,
            }
        );
        // Short payloads are refused, longer ones read for their first six words.
        assert_eq!(
            CanDeviceStats::from_kernel(&bytes[..CanDeviceStats::KERNEL_LEN - 1]),
            None
        );
        let mut longer = bytes.clone();
        longer.extend_from_slice(&9_u32.to_ne_bytes());
        assert_eq!(CanDeviceStats::from_kernel(&longer), Some(stats));
    }

    #[test]
    fn a_restart_or_a_bus_off_between_two_readings_counts_as_a_bus_off() {
        let before = CanDeviceStats {
            bus_off: 1,
            restarts: 1,
            ..CanDeviceStats::default()
        };
        assert!(!before.bus_off_since(&before));
        let more_errors = CanDeviceStats {
            bus_error: 900,
            error_passive: 4,
            ..before
        };
        assert!(
            !more_errors.bus_off_since(&before),
            "errors without a bus-off"
        );
        let restarted = CanDeviceStats {
            restarts: 2,
            ..before
        };
        assert!(restarted.bus_off_since(&before));
        let off = CanDeviceStats {
            bus_off: 2,
            ..before
        };
        assert!(off.bus_off_since(&before));
        // A re-created interface starts its counts again: nothing counted, no bus-off.
        let recreated = CanDeviceStats::default();
        assert!(!recreated.bus_off_since(&before));
        assert_eq!(recreated.counted_since(&before), CanDeviceStats::default());
        assert_eq!(
            restarted
                .counted_since(&before)
                .plus(&off.counted_since(&before)),
            CanDeviceStats {
                bus_off: 1,
                restarts: 1,
                ..CanDeviceStats::default()
            }
        );
    }

    #[test]
    fn the_loopback_interface_reads_as_up_without_a_can_controller_or_statistics() {
        // The whole netlink path against the kernel, on the one interface every machine has:
        // no CAN controller, so neither a CAN state nor the CAN device statistics.
        let s = query("lo").unwrap();
        assert!(s.up, "{s:?}");
        assert_eq!((s.can_state, s.device_stats), (None, None), "{s:?}");
        let index = CanInterface::open("lo").unwrap().details().unwrap().index;
        assert_eq!(device_stats(index), Ok(None));
    }

    #[test]
    fn the_carrier_of_an_unknown_interface_is_unknown() {
        assert_eq!(carrier("sheetpiler-none0"), None);
    }

    #[test]
    fn an_unknown_interface_is_named_in_the_error() {
        let e = query("sheetpiler-none0").unwrap_err();
        assert!(matches!(e, LinkQueryError::NoSuchInterface { .. }), "{e:?}");
        assert!(e.to_string().contains("sheetpiler-none0"), "{e}");
    }
}
