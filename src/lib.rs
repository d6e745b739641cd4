//! sheetpiler: an operator-assist controller for excavator-mounted sheet-pile drivers.
//!
//! The operator sets one value, the feed rate ḋ along the pile line, and holds an enable
//! button; the daemon computes boom, arm and piler-tilt setpoints by exact inverse kinematics
//! and servoes each hydraulic function over CAN.
//!
//! # Layout
//! This crate is the daemon; the layers below it are crates of their own in the workspace,
//! so the compiler keeps the boundaries (the core cannot reach the bus, the clock or tokio):
//! - [`core`] (`crates/core`, `sheetpiler-core`): the pure control core (kinematics, cylinder
//!   transforms, control laws, PID, feed-forward, reachability, safety supervisor). Plain
//!   values in, plain values out: no I/O, no clock, no async.
//! - [`can`] (`crates/can`, `sheetpiler-can`): the bus contract. The codec is generated from
//!   `dbc/sheetpiler.dbc` at build time; a thin layer adds J1939 identifiers, rolling counters
//!   and checksums.
//! - [`bus`] (`crates/bus`, `sheetpiler-bus`): the edge adapter: a [`bus::Bus`] trait with a
//!   SocketCAN and an in-memory implementation.
//! - [`plant`] (`crates/plant`, `sheetpiler-plant`, feature `sim`): the hydraulic plant model,
//!   the machine's side of the same frames (sensors, valve driver, dynamics, soil), used
//!   in-process by tests and the simulation mode and as the `sheetpiler-plant` binary on vcan.
//! - [`daemon`] (this crate): configuration, the control cycle (read → supervise → compute →
//!   write), systemd integration and, with `sim`, the simulation mode behind `sheetpilerd`.

pub use sheetpiler_bus as bus;
pub use sheetpiler_can as can;
pub use sheetpiler_core as core;
#[cfg(feature = "sim")]
pub use sheetpiler_plant as plant;

pub mod daemon;
