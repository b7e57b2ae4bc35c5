use crate::error::{check_result, check_vector, Result};
use crate::model::{Data, Model};
use crate::spatial::Motion;

use super::{composite_at, gravity_impl};

/// Inverse dynamics by the recursive Newton–Euler algorithm:
/// `τ = M(q) q̈ + C(q, q̇) q̇ + g(q)`.
///
/// # Arguments
/// * `q`, `dq`, `ddq` - positions, velocities, accelerations, dimension `nq` each.
///
/// # Returns
/// `data.tau`, dimension `nq`; an error if it is not finite.
///
/// # Performance
/// O(nq), in world coordinates at the world origin so that no frame change is needed
/// between bodies; no allocation.
pub fn rnea<'a>(model: &Model, data: &'a mut Data, q: &[f64], dq: &[f64], ddq: &[f64]) -> Result<&'a [f64]> {
    let n = model.nq();
    check_vector("q", q, n)?;
    check_vector("dq", dq, n)?;
    check_vector("ddq", ddq, n)?;
    composite_at(model, data, q);
    gravity_impl(model, data);
    rnea_impl(model, data, dq, Some(ddq));
    check_result("the inverse dynamics torque", &data.tau)
}

/// Nonlinear effects `C(q, q̇) q̇ + g(q)` (RNEA with `q̈ = 0`).
///
/// # Returns
/// `data.nle`, dimension `nq`; an error if it is not finite.
pub fn nonlinear_effects<'a>(model: &Model, data: &'a mut Data, q: &[f64], dq: &[f64]) -> Result<&'a [f64]> {
    let n = model.nq();
    check_vector("q", q, n)?;
    check_vector("dq", dq, n)?;
    composite_at(model, data, q);
    gravity_impl(model, data);
    rnea_impl(model, data, dq, None);
    data.nle.copy_from_slice(&data.tau);
    check_result("the nonlinear effects", &data.nle)
}

/// RNEA after `gravity_impl`; `ddq = None` means zero acceleration. Writes `data.tau`.
pub(crate) fn rnea_impl(model: &Model, data: &mut Data, dq: &[f64], ddq: Option<&[f64]>) {
    // Gravity is not propagated as a base acceleration but added as `data.gravity`: the
    // same torques the rollout's PD+g law applies, so a robot at rest balances exactly.
    for i in 0..model.nq() {
        let s = data.subspaces[i];
        let vj = s.scale(dq[i]);
        let (v_p, a_p) = match model.joints[i].parent {
            Some(p) => (data.velocities[p], data.accelerations[p]),
            None => (Motion::zero(), Motion::zero()),
        };
        let v = v_p.add(&vj);
        let mut a = a_p.add(&v.cross(&vj));
        if let Some(ddq) = ddq {
            a = a.add(&s.scale(ddq[i]));
        }
        let y = data.world_inertias[i];
        let mut f = y.apply(&a);
        f.add_assign(&v.cross_force(&y.apply(&v)));
        data.velocities[i] = v;
        data.accelerations[i] = a;
        data.forces[i] = f;
    }
    for i in (0..model.nq()).rev() {
        let f = data.forces[i];
        data.tau[i] = data.subspaces[i].dot(&f) + data.gravity[i];
        if let Some(p) = model.joints[i].parent {
            data.forces[p].add_assign(&f);
        }
    }
}
