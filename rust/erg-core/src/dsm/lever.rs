use crate::geometry::RobotGeometry;
use crate::model::{JointKind, Model};

/// Configuration-independent lever arms: `r_j` bounds how fast any point of any robot
/// shape moves per unit speed of joint `j`, so that `‖ṗ‖ ≤ Σ_j r_j |q̇_j|` everywhere.
///
/// For a revolute joint, a point's speed from joint `j` is `|q̇_j|` times its distance
/// to the axis, at most its distance to the joint origin, which is at most the sum of
/// the joint offsets down the chain plus the shape's bounding sphere (rotations do not
/// change lengths; prismatic joints on the way add their largest travel). A prismatic
/// joint moves its points at `|q̇_j|`: `r_j = 1`.
///
/// # Returns
/// `r`, dimension `nq` (m/rad or 1); `+inf` where a prismatic joint with an unbounded
/// range lies between the joint and a shape.
pub fn lever_arms(model: &Model, geometry: &RobotGeometry) -> Vec<f64> {
    let n = model.nq();
    let mut r = vec![0.0_f64; n];
    for shape in &geometry.shapes {
        let Some(body) = shape.body else { continue };
        let sphere = shape.local.bounding_sphere();
        let chain = &model.supports[body];
        // Walking up from the shape's body: reach from each joint origin to the shape.
        let mut reach = sphere.center.norm() + sphere.radius;
        for &j in chain.iter().rev() {
            let joint = &model.joints[j];
            r[j] = r[j].max(match joint.kind {
                JointKind::Revolute => reach,
                JointKind::Prismatic => 1.0,
            });
            reach += joint.placement.trans.norm();
            if joint.kind == JointKind::Prismatic {
                reach += joint.q_min.abs().max(joint.q_max.abs());
            }
        }
    }
    r
}
