use nalgebra::Vector3;

use super::Model;
use crate::spatial::{Force, Motion, Pose, WorldInertia};

/// The workspace every algorithm writes into, sized once for one [`Model`].
///
/// Nothing in it is allocated after construction: the algorithms only overwrite it.
/// Vectors of joint quantities have dimension `nq`; matrices are row-major.
#[derive(Debug, Clone)]
pub struct Data {
    /// World pose of each body, `nq`.
    pub body_poses: Vec<Pose>,
    /// Motion subspace of each joint at the world origin, `nq`.
    pub subspaces: Vec<Motion>,
    /// World joint axes, `nq`.
    pub axes: Vec<Vector3<f64>>,
    /// Spatial velocities of the bodies, `nq`.
    pub(crate) velocities: Vec<Motion>,
    /// Spatial accelerations of the bodies (gravity excluded), `nq`.
    pub(crate) accelerations: Vec<Motion>,
    /// Spatial forces transmitted by the joints, `nq`.
    pub(crate) forces: Vec<Force>,
    /// Body inertias at the world origin, `nq` (see `world_inertias_impl`).
    pub(crate) world_inertias: Vec<WorldInertia>,
    /// Composite (subtree) inertias, `nq`.
    pub(crate) composite: Vec<WorldInertia>,
    /// Joint torques of the last [`rnea`](crate::algorithms::rnea), `nq`.
    pub tau: Vec<f64>,
    /// Gravity torques `g(q)`, `nq`.
    pub gravity: Vec<f64>,
    /// Nonlinear effects `C(q, q̇) q̇ + g(q)`, `nq`.
    pub nle: Vec<f64>,
    /// Joint accelerations of the last forward dynamics, `nq`.
    pub ddq: Vec<f64>,
    /// Mass matrix `M(q)`, `nq × nq`, full symmetric.
    pub mass_matrix: Vec<f64>,
    /// Cholesky factor of the mass matrix (lower triangle), `nq × nq`.
    pub(crate) cholesky: Vec<f64>,
    /// Frame Jacobian of the last [`frame_jacobian`](crate::algorithms::frame_jacobian), `6 × nq`.
    pub jacobian: Vec<f64>,
}

impl Data {
    /// A workspace sized for `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.nq();
        Data {
            body_poses: vec![Pose::identity(); n],
            subspaces: vec![Motion::zero(); n],
            axes: vec![Vector3::zeros(); n],
            velocities: vec![Motion::zero(); n],
            accelerations: vec![Motion::zero(); n],
            forces: vec![Force::zero(); n],
            world_inertias: vec![WorldInertia::default(); n],
            composite: vec![WorldInertia::default(); n],
            tau: vec![0.0; n],
            gravity: vec![0.0; n],
            nle: vec![0.0; n],
            ddq: vec![0.0; n],
            mass_matrix: vec![0.0; n * n],
            cholesky: vec![0.0; n * n],
            jacobian: vec![0.0; 6 * n],
        }
    }
}
