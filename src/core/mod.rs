//! The pure control core: plain values in, plain values out; no I/O, no clock, no async.
//!
//! (Module map written by the control-core issue.)

pub mod fault;
pub mod supervisor;
