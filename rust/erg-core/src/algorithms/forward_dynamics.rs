use crate::error::{check_result, check_vector, Result};
use crate::model::{Data, Model};

use super::{cholesky_factor, cholesky_solve, composite_at, crba_impl, gravity_impl, rnea_impl};

/// Forward dynamics `q̈ = M(q)⁻¹ (τ − C(q, q̇) q̇ − g(q))`.
///
/// CRBA plus a Cholesky solve: for a 7-joint arm this beats ABA (measured in
/// `benches/`), and the factor is what the rollout reuses.
///
/// # Arguments
/// * `q`, `dq`, `tau` - positions, velocities, joint torques, dimension `nq` each.
///
/// # Returns
/// `data.ddq`, dimension `nq`; an error if it is not finite.
pub fn forward_dynamics<'a>(
    model: &Model,
    data: &'a mut Data,
    q: &[f64],
    dq: &[f64],
    tau: &[f64],
) -> Result<&'a [f64]> {
    let n = model.nq();
    check_vector("q", q, n)?;
    check_vector("dq", dq, n)?;
    check_vector("tau", tau, n)?;
    composite_at(model, data, q);
    gravity_impl(model, data);
    rnea_impl(model, data, dq, None);
    for i in 0..n {
        data.ddq[i] = tau[i] - data.tau[i];
    }
    solve_ddq_impl(model, data)?;
    check_result("the joint acceleration", &data.ddq)
}

/// Mass matrix from the composite inertias (after `composite_impl`), then
/// `data.ddq ← M⁻¹ data.ddq`.
fn solve_ddq_impl(model: &Model, data: &mut Data) -> Result<()> {
    let n = model.nq();
    crba_impl(model, data);
    cholesky_factor(&data.mass_matrix, &mut data.cholesky, n)?;
    cholesky_solve(&data.cholesky, &mut data.ddq, n);
    Ok(())
}
