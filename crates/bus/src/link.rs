//! The interface's state as the kernel reports it over netlink (`RTM_GETLINK`, through the
//! `socketcan` crate's `nl` module): administratively up or down, the CAN controller's state
//! (error-active … bus-off, stopped) and its TX/RX error counters; and beside it the carrier
//! (`/sys/class/net/<if>/carrier`), which the kernel's CAN drivers drop at bus-off until the
//! controller is restarted, and which an interface whose transceiver or adapter failed reports
//! off while still administratively up.
//!
//! The daemon polls it from a thread of its own (`sheetpiler::daemon::linkwatch`), so a link
//! that goes down is seen even while nothing is read or written, and a controller that went
//! bus-off and was restarted between two error frames still shows in its state. A vcan
//! interface has no controller: its state is `None` and only up/down counts.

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
}

impl LinkStatus {
    /// The status of an interface that is gone or down.
    pub const DOWN: Self = Self {
        up: false,
        can_state: None,
        error_counters: None,
        carrier: None,
    };

    /// The status from what netlink reported (the `IFF_UP` flag, `IFLA_CAN_STATE`,
    /// `IFLA_CAN_BERR_COUNTER`) and the carrier; pure, so the mapping is tested without a
    /// kernel. Up means administratively up, the controller neither stopped nor sleeping, and
    /// a carrier unless none is reported.
    #[must_use]
    pub fn from_netlink(
        admin_up: bool,
        state: Option<NlCanState>,
        counters: Option<(u16, u16)>,
        carrier: Option<bool>,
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
    ))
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
            let s = LinkStatus::from_netlink(true, Some(nl), Some((200, 7)), Some(true));
            assert_eq!((s.up, s.can_state), (up, state), "{nl:?}");
            assert_eq!(s.error_counters, Some((200, 7)));
        }
    }

    #[test]
    fn an_interface_without_a_controller_counts_only_up_and_down() {
        assert_eq!(
            LinkStatus::from_netlink(true, None, None, Some(true)),
            LinkStatus {
                up: true,
                can_state: None,
                error_counters: None,
                carrier: Some(true),
            }
        );
        assert_eq!(
            LinkStatus::from_netlink(false, None, None, None),
            LinkStatus::DOWN
        );
    }

    #[test]
    fn no_carrier_is_down_even_when_administratively_up_and_an_unknown_carrier_is_not() {
        // A controller at bus-off without automatic restart: the driver drops the carrier.
        let s = LinkStatus::from_netlink(true, Some(NlCanState::BusOff), None, Some(false));
        assert!(!s.up);
        assert_eq!(s.can_state, Some(CanState::BusOff));
        assert!(LinkStatus::from_netlink(true, Some(NlCanState::ErrorActive), None, None).up);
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
