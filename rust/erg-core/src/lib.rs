//! `erg-core`: the numerical core of the trajectory-based Explicit Reference Governor.
//!
//! Pure Rust, no Python: a robot [`Model`] built from URDF, a
//! [`Data`] workspace that every algorithm writes into (Pinocchio's
//! model/data split), rigid-body kinematics and dynamics, collision geometry and the
//! distance-to-constraint evaluation, the navigation field, and the dynamic-safety-margin
//! rollout.
//!
//! Conventions: SI units, radians, world frame z up, gravity `(0, 0, -9.81)`.
//! Spatial vectors are `[linear; angular]`. Every vector of joint quantities has
//! dimension `nq` (one coordinate per actuated joint, continuous joints included).
#![warn(missing_docs)]

pub mod algorithms;
mod cpu;
pub mod dsm;
pub mod error;
pub mod geometry;
pub mod model;
pub mod navigation;
pub mod plan;
pub mod spatial;

pub use error::{ErgError, Result};
pub use model::{Data, Model};
