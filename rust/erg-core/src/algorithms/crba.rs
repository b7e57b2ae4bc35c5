use crate::error::{check_result, check_vector, Result};
use crate::model::{Data, Model};

use super::{forward_kinematics_impl, world_inertias_impl};

/// Joint-space mass matrix `M(q)` by the composite-rigid-body algorithm.
///
/// # Arguments
/// * `q` - joint positions, dimension `nq`.
///
/// # Returns
/// `data.mass_matrix`, `nq × nq` row-major, full symmetric; an error if it is not
/// finite.
///
/// # Performance
/// Composite inertias summed at the world origin (no frame changes), then one
/// spatial dot product per (joint, ancestor) pair. No allocation.
pub fn mass_matrix<'a>(model: &Model, data: &'a mut Data, q: &[f64]) -> Result<&'a [f64]> {
    check_vector("q", q, model.nq())?;
    composite_at(model, data, q);
    crba_impl(model, data);
    check_result("the mass matrix", &data.mass_matrix)
}

/// Forward kinematics at `q`, then the body and composite (subtree) inertias at the
/// world origin: what every dynamics call starts from.
pub(crate) fn composite_at(model: &Model, data: &mut Data, q: &[f64]) {
    forward_kinematics_impl(model, data, q);
    world_inertias_impl(model, data);
    composite_impl(model, data);
}

/// Composite (subtree) inertias at the world origin into `data.composite`, after
/// `world_inertias_impl`: shared by CRBA and the gravity torques.
fn composite_impl(model: &Model, data: &mut Data) {
    data.composite.copy_from_slice(&data.world_inertias);
    for i in (0..model.nq()).rev() {
        if let Some(p) = model.joints[i].parent {
            let c = data.composite[i];
            data.composite[p].add_assign(&c);
        }
    }
}

/// CRBA after forward kinematics and [`composite_impl`], into `data.mass_matrix`.
pub(crate) fn crba_impl(model: &Model, data: &mut Data) {
    let n = model.nq();
    data.mass_matrix.iter_mut().for_each(|x| *x = 0.0);
    for i in 0..n {
        let f = data.composite[i].apply(&data.subspaces[i]);
        for &j in &model.supports[i] {
            let m = data.subspaces[j].dot(&f);
            data.mass_matrix[i * n + j] = m;
            data.mass_matrix[j * n + i] = m;
        }
    }
}
