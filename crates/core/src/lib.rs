//! The pure control core: plain values in, plain values out; no I/O, no clock, no async.
//!
//! # Module map
//! - [`config`]: [`ControllerConfig`] (serde, `deny_unknown_fields`), its validation with
//!   key-path errors, and the notes' test geometry as `Default`.
//! - [`geometry`]: forward kinematics (eqs 5, 6), absolute ↔ relative angles, the line frame
//!   (E_d, D_d, s, d), the line-constrained inverse kinematics (eq 11 and the corrected
//!   eq 13), the eq 7 follower and the inverse Jacobian.
//! - [`joint`]: cylinder joints, angle ↔ length (eq 9 and the corrected eq 10), behind the
//!   [`joint::JointTransform`] type.
//! - [`linkage`]: commissioning's linkage fit (each joint's pin triangle from a sweep of
//!   angle against cylinder length, by Levenberg–Marquardt, refused when the sweep does not
//!   pin it down) and the slow sweep that records it.
//! - [`hydraulics`]: cylinder end stops and areas; the valve flow law (eqs 3, 4) inverted at
//!   a nominal pressure drop and the coil current map (dead band, saturation, polarity).
//! - [`per_joint`]: [`per_joint::PerJoint`], the one per-joint container (measurements,
//!   outputs, supervisor inputs: no `[f64; 3]` by joint in the public interface).
//! - [`pid`]: the discrete PID of eq 2 (filtered derivative, saturation, anti-windup,
//!   bumpless engagement) and the depth gain schedule.
//! - [`reach`]: the typed cycle status [`Reachability`] and the joint/sensor/command names.
//! - [`controller`]: [`Controller::step`]; `controller/` holds the angular-space law (Align,
//!   Feed), the actuator-space law (SemiAuto), the feed-forward and the output guard.
//! - [`metrics`]: the tracking figures of a stroke (max/RMS lateral deviation and orientation
//!   error over the feed), the one implementation used by simulate, the pile log and the tests.
//! - [`fault`]: the fault catalogue (codes, J1939 SPN/FMI, severity) and the `FaultSet` bitset.
//! - [`sensor_zero`]: commissioning's sensor zeroing (each sensor's offset from a measured,
//!   still reference posture).
//! - [`supervisor`]: the safety supervisor state machine.
//! - [`flow_id`]: commissioning's flow gain of a valve from its cylinder's chamber
//!   pressures (each chamber's flow balance with compressibility and leakage, least squares).
//! - [`valve_id`]: commissioning's valve identification (start current and speed gain per
//!   valve and direction, from current steps and the stroke-speed signal).
//! - [`swing_id`]: commissioning's swing test (the hanging pile's period and damping ratio
//!   after one tilt pulse, and the loop-gain limit 2·ζ·ω_n they set).
//! - [`commission`]: the hold-to-run sequence of `calibrate valves`, `linkage` and `swing`
//!   on the machine (enable, faults, end stops and speed bound around each task).
//! - [`validate`]: the one configuration error type ([`validate::ConfigError`], naming the key
//!   path, the value and the allowed range) and its range checks, used by every config
//!   (the daemon's, the supervisor's, the controller's and the plant model's).
//!
//! Conventions and corrections follow the project's kinematics notes: world frame at the
//! boom-foot pin, angles CCW from +x, θ2 = −(φ1 + φ2) clockwise for the angular-space law.

pub mod commission;
pub mod config;
pub mod controller;
pub mod fault;
pub mod flow_id;
pub mod geometry;
pub mod hydraulics;
pub mod joint;
pub mod linkage;
pub mod metrics;
pub mod per_joint;
pub mod pid;
pub mod reach;
pub mod sensor_zero;
pub mod supervisor;
pub mod swing_id;
pub mod validate;
pub mod valve_id;

pub use config::{ConfigError, ControllerConfig};
pub use controller::{
    ControlInput, ControlOutput, Controller, FeedWithheld, Measurement, Mode, Setpoints,
};
pub use reach::{Command, Joint, Reachability, Sensor, UnreachableReason};
