use crate::error::{check_result, check_vector, Result};
use crate::model::{Data, Model};
use crate::spatial::Force;

use super::composite_at;

/// Gravity torques `g(q)`.
///
/// # Arguments
/// * `q` - joint positions, dimension `nq`.
///
/// # Returns
/// `data.gravity`, dimension `nq`; an error if it is not finite.
///
/// # Performance
/// Forward kinematics and the composite inertias (shared with CRBA), then one spatial
/// dot product per joint. No allocation.
pub fn gravity<'a>(model: &Model, data: &'a mut Data, q: &[f64]) -> Result<&'a [f64]> {
    check_vector("q", q, model.nq())?;
    composite_at(model, data, q);
    gravity_impl(model, data);
    check_result("the gravity torque", &data.gravity)
}

/// Gravity torques after `composite_impl`, into `data.gravity`.
pub(crate) fn gravity_impl(model: &Model, data: &mut Data) {
    let a0 = -model.gravity;
    for ((g, c), s) in data.gravity.iter_mut().zip(&data.composite).zip(&data.subspaces) {
        // Joint `i` carries its subtree accelerated upwards by a0: the wrench
        // (M a0, H × a0) at the origin, with M and H the subtree's mass and first moment.
        *g = s.dot(&Force { lin: a0 * c.mass, ang: c.h.cross(&a0) });
    }
}
