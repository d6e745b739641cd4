//! sheetpiler: an operator-assist controller for excavator-mounted sheet-pile drivers.
//!
//! The operator sets one value, the feed rate ḋ along the pile line, and holds an enable
//! button; the daemon computes boom, arm and piler-tilt setpoints by exact inverse kinematics
//! and servoes each hydraulic function over CAN.
//!
//! # Layout
//! - [`core`]: the pure control core (kinematics, cylinder transforms, control laws, PID,
//!   feed-forward, reachability, safety supervisor). Plain values in, plain values out: no
//!   I/O, no clock, no async.
//! - [`can`]: the bus contract. The codec is generated from `dbc/sheetpiler.dbc` at build time;
//!   a thin layer adds J1939 identifiers, rolling counters and checksums.
//! - [`bus`]: the edge adapter: a [`bus::Bus`] trait with a SocketCAN and an in-memory
//!   implementation.
//! - [`plant`]: the hydraulic plant model, the machine's side of the same frames (sensors,
//!   valve driver, dynamics, soil), used in-process by tests and the simulation mode and as
//!   the `sheetpiler-plant` binary on vcan.
//! - [`daemon`]: configuration, the control cycle (read → supervise → compute → write),
//!   systemd integration and the simulation mode behind `sheetpilerd`.

pub mod bus;
pub mod can;
pub mod core;
pub mod daemon;
pub mod plant;
