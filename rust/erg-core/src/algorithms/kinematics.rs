use nalgebra::Vector3;

use crate::error::{check_result, check_vector, ErgError, Result};
use crate::model::{Data, JointKind, Model};
use crate::spatial::{Motion, Pose, WorldInertia};

/// Forward kinematics: world pose of every body and motion subspace of every joint.
///
/// # Arguments
/// * `q` - joint positions, dimension `nq`.
///
/// # Performance
/// One Rodrigues rotation and one 3×3 product per joint; no allocation.
pub fn forward_kinematics(model: &Model, data: &mut Data, q: &[f64]) -> Result<()> {
    check_vector("q", q, model.nq())?;
    forward_kinematics_impl(model, data, q);
    // A prismatic coordinate of 1e300 m overflows the poses below it.
    for p in &data.body_poses {
        check_result("the forward kinematics", p.trans.as_slice())?;
    }
    Ok(())
}

pub(crate) fn forward_kinematics_impl(model: &Model, data: &mut Data, q: &[f64]) {
    for (i, j) in model.joints.iter().enumerate() {
        let pl = &j.placement;
        let local = match j.kind {
            JointKind::Revolute => Pose { rot: Pose::rotate_about(&pl.rot, &j.axis, q[i]), trans: pl.trans },
            JointKind::Prismatic => Pose { rot: pl.rot, trans: pl.trans + pl.rot * (j.axis * q[i]) },
        };
        let world = match j.parent {
            Some(p) => data.body_poses[p].compose(&local),
            None => local,
        };
        let axis = world.rot * j.axis;
        data.subspaces[i] = match j.kind {
            // The body point at the world origin moves with ω × (0 − o) = o × ω.
            JointKind::Revolute => Motion { lin: world.trans.cross(&axis), ang: axis },
            JointKind::Prismatic => Motion { lin: axis, ang: Vector3::zeros() },
        };
        data.axes[i] = axis;
        data.body_poses[i] = world;
    }
}

/// Body inertias at the world origin from the current body poses, into
/// `data.world_inertias`: computed once per configuration and shared by RNEA and CRBA.
pub(crate) fn world_inertias_impl(model: &Model, data: &mut Data) {
    for ((w, inertia), pose) in data.world_inertias.iter_mut().zip(&model.inertias).zip(&data.body_poses) {
        *w = WorldInertia::from_body(inertia, pose);
    }
}

/// World pose of frame `frame` from the last [`forward_kinematics`].
///
/// # Arguments
/// * `frame` - index into `model.frames`.
pub fn frame_placement(model: &Model, data: &Data, frame: usize) -> Result<Pose> {
    let f = model
        .frames
        .get(frame)
        .ok_or_else(|| ErgError::Invalid(format!("frame index {frame} out of range")))?;
    Ok(match f.body {
        Some(b) => data.body_poses[b].compose(&f.placement),
        None => f.placement,
    })
}

/// Frame Jacobian at the frame origin with world-aligned axes (Pinocchio's
/// `LOCAL_WORLD_ALIGNED`), rows `[v; ω]`, from the last [`forward_kinematics`].
///
/// # Returns
/// `data.jacobian`, 6 × `nq` row-major.
pub fn frame_jacobian<'a>(model: &Model, data: &'a mut Data, frame: usize) -> Result<&'a [f64]> {
    let origin = frame_placement(model, data, frame)?.trans;
    frame_jacobian_impl(model, data, model.frames[frame].body, &origin);
    check_result("the frame Jacobian", &data.jacobian)
}

/// Jacobian of the body point `point` (world coordinates) of body `body` into
/// `data.jacobian`.
fn frame_jacobian_impl(model: &Model, data: &mut Data, body: Option<usize>, point: &Vector3<f64>) {
    let n = model.nq();
    data.jacobian.iter_mut().for_each(|x| *x = 0.0);
    let Some(b) = body else { return };
    for &j in &model.supports[b] {
        let s = &data.subspaces[j];
        // Shift the twist from the world origin to the point.
        let v = s.lin + s.ang.cross(point);
        for r in 0..3 {
            data.jacobian[r * n + j] = v[r];
            data.jacobian[(r + 3) * n + j] = s.ang[r];
        }
    }
}

/// The joint-space gradient `J_p(q)ᵀ dir` of `dir · p`, for a point `p` (world
/// coordinates) fixed to body `body`, from the last [`forward_kinematics`].
///
/// # Arguments
/// * `body` - the body the point moves with, `None` for the fixed base (zero gradient).
/// * `sign` - added into `out` with this factor (−1 for the other side of a self pair).
/// * `out` - accumulated into, dimension `nq`.
#[inline]
pub fn point_gradient(
    model: &Model,
    data: &Data,
    body: Option<usize>,
    point: &Vector3<f64>,
    dir: &Vector3<f64>,
    sign: f64,
    out: &mut [f64],
) {
    let Some(b) = body else { return };
    // n · (S_lin + S_ang × p) = n · S_lin + (p × n) · S_ang
    let pxn = point.cross(dir);
    for &j in &model.supports[b] {
        let s = &data.subspaces[j];
        out[j] += sign * (dir.dot(&s.lin) + pxn.dot(&s.ang));
    }
}
