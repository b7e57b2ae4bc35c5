//! Rigid-body algorithms on a [`Model`](crate::Model), writing into its [`Data`](crate::Data).
//!
//! Every public function checks its inputs (lengths, finiteness) and returns an
//! [`ErgError`](crate::ErgError) rather than panicking; the crate-internal `*_impl`
//! variants skip the checks for the rollout's inner loop. None allocates.

mod cholesky;
mod crba;
mod forward_dynamics;
mod gravity;
mod kinematics;
mod rnea;

pub use cholesky::{cholesky_factor, cholesky_solve};
pub use crba::mass_matrix;
pub use forward_dynamics::forward_dynamics;
pub use gravity::gravity;
pub use kinematics::{forward_kinematics, frame_jacobian, frame_placement, point_gradient};
pub use rnea::{nonlinear_effects, rnea};

pub(crate) use crba::{composite_at, crba_impl};
pub(crate) use gravity::gravity_impl;
pub(crate) use kinematics::{forward_kinematics_impl, world_inertias_impl};
pub(crate) use rnea::rnea_impl;
