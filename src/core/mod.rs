//! The pure control core: plain values in, plain values out; no I/O, no clock, no async.
//!
//! # Module map
//! - [`geometry`]: forward kinematics (eqs 5, 6), absolute ↔ relative angles, the line frame
//!   (E_d, D_d, s, d), the line-constrained inverse kinematics (eq 11 and the corrected
//!   eq 13), the eq 7 follower and the inverse Jacobian.
//! - [`joint`]: cylinder joints, angle ↔ length (eq 9 and the corrected eq 10), behind the
//!   [`joint::JointTransform`] type.
//!
//! Conventions and corrections follow the project's kinematics notes: world frame at the
//! boom-foot pin, angles CCW from +x, θ2 = −(φ1 + φ2) clockwise for the angular-space law.

pub mod geometry;
pub mod joint;
pub mod supervisor;
