//! J1939 source addresses of the nodes on the bus, configurable, defaulting to the DBC's.

use serde::{Deserialize, Serialize};

use super::spec::nodes;

/// J1939 null address (a node that has not claimed an address); never a valid sender.
pub const NULL_ADDRESS: u8 = 0xFE;
/// J1939 global (broadcast) destination address; never a valid sender.
pub const GLOBAL_ADDRESS: u8 = 0xFF;

/// The source address of every node the codec talks to or about.
///
/// [`Default`] is the addressing of `dbc/sheetpiler.dbc`; a machine whose sensors ship with
/// other addresses overrides them in the daemon's configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Addresses {
    /// Boom inclinometer (SSI2).
    pub boom_incl: u8,
    /// Arm inclinometer (SSI2).
    pub arm_incl: u8,
    /// Piler inclinometer (SSI2).
    pub piler_incl: u8,
    /// Boom cylinder stroke sensor.
    pub boom_stroke: u8,
    /// Arm cylinder stroke sensor.
    pub arm_stroke: u8,
    /// Piler tilt cylinder stroke sensor.
    pub tilt_stroke: u8,
    /// Cylinder pressure input module (the boom's and arm's chamber pressures).
    pub pressure_io: u8,
    /// Operator joystick (BJM1).
    pub joystick: u8,
    /// Proportional valve driver.
    pub valve_driver: u8,
    /// sheetpilerd itself.
    pub daemon: u8,
    /// Lock-step simulation clock (plant model, bench only).
    pub sim_clock: u8,
    /// Service tool (diagnostics receiver, simulator fault commands).
    pub service_tool: u8,
}

impl Default for Addresses {
    fn default() -> Self {
        Addresses {
            boom_incl: nodes::BOOM_INCL,
            arm_incl: nodes::ARM_INCL,
            piler_incl: nodes::PILER_INCL,
            boom_stroke: nodes::BOOM_STROKE,
            arm_stroke: nodes::ARM_STROKE,
            tilt_stroke: nodes::TILT_STROKE,
            pressure_io: nodes::PRESSURE_IO,
            joystick: nodes::JOYSTICK,
            valve_driver: nodes::VALVE_DRIVER,
            daemon: nodes::SHEETPILERD,
            sim_clock: nodes::PLANT_SIM,
            service_tool: nodes::SERVICE_TOOL,
        }
    }
}

/// Why an address assignment is unusable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum AddressError {
    /// Two nodes share a source address: their frames could not be told apart.
    #[error("source address {address:#04X} is used by both {first} and {second}")]
    Duplicate {
        /// The shared address.
        address: u8,
        /// First node using it.
        first: &'static str,
        /// Second node using it.
        second: &'static str,
    },
    /// The null (0xFE) or global (0xFF) address was given as a source address.
    #[error("{node} has address {address:#04X}, which J1939 reserves (0xFE null, 0xFF global)")]
    Reserved {
        /// The node.
        node: &'static str,
        /// The reserved address.
        address: u8,
    },
}

impl Addresses {
    /// Every node with its field name, in declaration order.
    pub fn named(&self) -> [(&'static str, u8); 12] {
        [
            ("boom_incl", self.boom_incl),
            ("arm_incl", self.arm_incl),
            ("piler_incl", self.piler_incl),
            ("boom_stroke", self.boom_stroke),
            ("arm_stroke", self.arm_stroke),
            ("tilt_stroke", self.tilt_stroke),
            ("pressure_io", self.pressure_io),
            ("joystick", self.joystick),
            ("valve_driver", self.valve_driver),
            ("daemon", self.daemon),
            ("sim_clock", self.sim_clock),
            ("service_tool", self.service_tool),
        ]
    }

    /// Checks that every address is distinct and none is 0xFE or 0xFF.
    pub fn validate(&self) -> Result<(), AddressError> {
        let named = self.named();
        for (i, &(node, address)) in named.iter().enumerate() {
            if address == NULL_ADDRESS || address == GLOBAL_ADDRESS {
                return Err(AddressError::Reserved { node, address });
            }
            if let Some(&(second, _)) = named.iter().skip(i + 1).find(|(_, a)| *a == address) {
                return Err(AddressError::Duplicate {
                    address,
                    first: node,
                    second,
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_the_dbc_addressing_and_valid() {
        let a = Addresses::default();
        // The DBC's header comment documents these addresses.
        assert_eq!((a.boom_incl, a.arm_incl, a.piler_incl), (0x90, 0x91, 0x92));
        assert_eq!(
            (a.boom_stroke, a.arm_stroke, a.tilt_stroke),
            (0x98, 0x99, 0x9A)
        );
        assert_eq!(a.pressure_io, 0x9C);
        assert_eq!(
            (
                a.joystick,
                a.valve_driver,
                a.daemon,
                a.sim_clock,
                a.service_tool
            ),
            (0x8C, 0x80, 0xA0, 0xFA, 0xF9)
        );
        assert_eq!(a.validate(), Ok(()));
    }

    #[test]
    fn duplicates_and_reserved_are_rejected() {
        let a = Addresses {
            tilt_stroke: 0x80,
            ..Addresses::default()
        };
        assert_eq!(
            a.validate(),
            Err(AddressError::Duplicate {
                address: 0x80,
                first: "tilt_stroke",
                second: "valve_driver"
            })
        );
        let b = Addresses {
            daemon: 0xFE,
            ..Addresses::default()
        };
        assert!(matches!(
            b.validate(),
            Err(AddressError::Reserved { node: "daemon", .. })
        ));
    }

    #[test]
    fn toml_overrides_and_rejects_unknown_fields() {
        let a: Addresses = toml::from_str("joystick = 0x8D").unwrap();
        assert_eq!(a.joystick, 0x8D);
        assert_eq!(a.daemon, Addresses::default().daemon);
        assert!(toml::from_str::<Addresses>("joystik = 1").is_err());
    }
}
