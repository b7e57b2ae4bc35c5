//! Small fixed-size spatial algebra: rigid poses, spatial motion and force vectors
//! expressed at the world origin, and rigid-body inertias.

mod inertia;
mod motion;
mod pose;

pub use inertia::{Inertia, WorldInertia};
pub use motion::{Force, Motion};
pub use pose::Pose;
