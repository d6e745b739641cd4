//! Safety supervisor: a pure state machine that decides the control mode and owns the safe
//! state.
//!
//! The daemon calls [`Supervisor::step`] once per control cycle (read → **supervise** →
//! compute → write) with a [`SupervisorInput`] of plain values: the time, the operator's
//! joystick, the freshness and status of every sensor, the valve driver status, the
//! angle-against-stroke disagreement, the controller's report of the previous cycle and the
//! bus health. It returns a [`SupervisorOutput`]: the [`Mode`] the control law runs in,
//! whether valve currents may be non-zero, the allowed feed rate, the active faults with the
//! one DM1 reports, and the transitions of this cycle so that each change is logged once.
//!
//! # Rules
//! - Hold-to-run: valves are enabled only in [`Mode::Align`], [`Mode::Feed`] and
//!   [`Mode::SemiAuto`], and only while the enable button is held. Releasing it drops to
//!   [`Mode::Hold`] in the same cycle.
//! - Engagement ([`Mode::Standby`] or [`Mode::Hold`] → [`Mode::Align`]) needs an enable *press*
//!   (enable seen released since the last engagement or since start), both levers neutral and
//!   no active fault. A press with a lever out of neutral raises
//!   [`Fault::NotNeutralAtEngagement`].
//! - Hold keeps the pile line for `resume_window_s`: an engagement from Hold within it is
//!   [`Cause::Resumed`] (the controller re-aligns onto the kept line and the stroke goes on);
//!   after it Hold becomes Standby ([`Cause::LineExpired`]) and the line is dropped. Fault
//!   and Standby drop it too (the law's Standby), so after a fault a new line is captured.
//! - Align → Feed (assisted) or SemiAuto once the controller reports `aligned`.
//! - Any fault → [`Mode::Fault`] in the cycle it is detected. Fault is left for Standby only
//!   when enable is released and no fault is active; latching faults
//!   ([`crate::fault::FaultInfo::latching`]) clear only once enable is released.
//! - Any manual input on the lever the running mode does not use (boom lever in assisted
//!   mode, feed lever in semi-auto) cancels the assistance: Hold. So does a change of the
//!   mode request.
//!
//! Time is the daemon's monotonic clock in microseconds, passed in; the supervisor never
//! reads a clock. Nothing here allocates.
//!
//! # Module map
//! - [`config`]: [`SupervisorConfig`] (serde, every key required) and its validation.
//! - [`io`]: the input and output types of one cycle ([`SupervisorInput`],
//!   [`SupervisorOutput`], [`Mode`], ...).
//! - [`detect`]: the per-cycle detectors (timeouts, debounce, leaky buckets, freeze
//!   tracking, plausibility of angle against stroke).
//! - [`machine`]: the [`Supervisor`] state machine itself.

pub mod config;
pub mod detect;
pub mod io;
pub mod machine;

pub use config::SupervisorConfig;
pub use io::*;
pub use machine::Supervisor;
