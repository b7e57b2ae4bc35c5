use crate::error::{check_vector, Result};
use crate::model::{Data, Model};
use crate::spatial::Force;

use super::forward_kinematics_impl;

/// Gravity torques `g(q)`.
///
/// # Arguments
/// * `q` - joint positions, dimension `nq`.
///
/// # Returns
/// `data.gravity`, dimension `nq`.
///
/// # Performance
/// Forward kinematics plus one backward sum of subtree mass and first moment: cheaper
/// than RNEA with zero velocity. No allocation.
pub fn gravity<'a>(model: &Model, data: &'a mut Data, q: &[f64]) -> Result<&'a [f64]> {
    check_vector("q", q, model.nq())?;
    forward_kinematics_impl(model, data, q);
    gravity_impl(model, data);
    Ok(&data.gravity)
}

/// Gravity torques after forward kinematics, into `data.gravity`.
pub(crate) fn gravity_impl(model: &Model, data: &mut Data) {
    let a0 = -model.gravity;
    for i in 0..model.nq() {
        let inertia = &model.inertias[i];
        let h = data.body_poses[i].transform_point(&inertia.com) * inertia.mass;
        // Wrench of a body accelerated upwards by a0: (m a0, h × a0) at the origin.
        data.forces[i] = Force { lin: a0 * inertia.mass, ang: h.cross(&a0) };
    }
    for i in (0..model.nq()).rev() {
        let f = data.forces[i];
        data.gravity[i] = data.subspaces[i].dot(&f);
        if let Some(p) = model.joints[i].parent {
            data.forces[p].add_assign(&f);
        }
    }
}
