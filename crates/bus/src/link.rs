//! The interface's state as the kernel reports it over netlink (`RTM_GETLINK`, through the
//! `socketcan` crate's `nl` module): administratively up or down, the CAN controller's state
//! (error-active … bus-off, stopped) and its TX/RX error counters.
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
}

impl LinkStatus {
    /// The status of an interface that is gone or down.
    pub const DOWN: Self = Self {
        up: false,
        can_state: None,
        error_counters: None,
    };

    /// The status from what netlink reported: the `IFF_UP` flag, `IFLA_CAN_STATE` and
    /// `IFLA_CAN_BERR_COUNTER` (pure, so the mapping is tested without a kernel).
    #[must_use]
    pub fn from_netlink(
        admin_up: bool,
        state: Option<NlCanState>,
        counters: Option<(u16, u16)>,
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
            up: admin_up && !stopped,
            can_state,
            error_counters: counters,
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
    ))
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
            let s = LinkStatus::from_netlink(true, Some(nl), Some((200, 7)));
            assert_eq!((s.up, s.can_state), (up, state), "{nl:?}");
            assert_eq!(s.error_counters, Some((200, 7)));
        }
    }

    #[test]
    fn an_interface_without_a_controller_counts_only_up_and_down() {
        assert_eq!(
            LinkStatus::from_netlink(true, None, None),
            LinkStatus {
                up: true,
                can_state: None,
                error_counters: None
            }
        );
        assert_eq!(
            LinkStatus::from_netlink(false, None, None),
            LinkStatus::DOWN
        );
    }

    #[test]
    fn an_unknown_interface_is_named_in_the_error() {
        let e = query("sheetpiler-none0").unwrap_err();
        assert!(matches!(e, LinkQueryError::NoSuchInterface { .. }), "{e:?}");
        assert!(e.to_string().contains("sheetpiler-none0"), "{e}");
    }
}
