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
    let mut r = vec![0.0_f64; model.nq()];
    for (shape, arms) in geometry.shapes.iter().zip(shape_lever_arms(model, geometry)) {
        let Some(body) = shape.body else { continue };
        for (&j, arm) in model.supports[body].iter().zip(arms) {
            r[j] = r[j].max(arm);
        }
    }
    r
}

/// The lever arms of each robot shape alone: for shape `s`, entry `i` bounds how fast
/// its points move per unit speed of the `i`-th joint of its supporting chain
/// (`model.supports[body]`, root first), by the same argument as [`lever_arms`].
///
/// # Returns
/// One vector per shape, as long as its chain (empty for a shape on the fixed base).
pub fn shape_lever_arms(model: &Model, geometry: &RobotGeometry) -> Vec<Vec<f64>> {
    geometry
        .shapes
        .iter()
        .map(|shape| {
            let Some(body) = shape.body else { return Vec::new() };
            let sphere = shape.local.bounding_sphere();
            let chain = &model.supports[body];
            let mut arms = vec![0.0; chain.len()];
            // Walking up from the shape's body: reach from each joint origin to the shape.
            let mut reach = sphere.center.norm() + sphere.radius;
            for (i, &j) in chain.iter().enumerate().rev() {
                let joint = &model.joints[j];
                arms[i] = match joint.kind {
                    JointKind::Revolute => reach,
                    JointKind::Prismatic => 1.0,
                };
                reach += joint.placement.trans.norm();
                if joint.kind == JointKind::Prismatic {
                    reach += joint.q_min.abs().max(joint.q_max.abs());
                }
            }
            arms
        })
        .collect()
}

/// The self-collision counterpart of `Σ_j r_j² / K_P,j`: the largest, over the self pairs,
/// of `Σ_j r_j² / K_P,j` taken over the joints that move one shape of the pair but not the
/// other, with that shape's lever arm.
///
/// Joints supporting both bodies move the two shapes together and leave their distance
/// unchanged; relative to the last common body, shape `a` moves only with the joints of
/// its own chain beyond it, shape `b` with those of its chain. So the distance of the pair
/// changes by at most `Σ_{j ∈ S(a) △ S(b)} r_{s(j), j} |e_j|` along the joint-space segment
/// `q_v → q`, where `s(j)` is the shape that joint moves.
///
/// # Arguments
/// * `kp` - proportional gains, dimension `nq`.
///
/// # Returns
/// m²/J; 0 without self pairs.
pub fn self_lever_sum(model: &Model, geometry: &RobotGeometry, kp: &[f64]) -> f64 {
    let arms = shape_lever_arms(model, geometry);
    let chain = |s: usize| geometry.shapes[s].body.map(|b| model.supports[b].as_slice()).unwrap_or(&[]);
    // Σ over the joints of shape s's chain that the other shape's chain lacks.
    let own = |s: usize, other: usize| -> f64 {
        chain(s)
            .iter()
            .zip(&arms[s])
            .filter(|(j, _)| !chain(other).contains(j))
            .map(|(&j, r)| r * r / kp[j])
            .sum()
    };
    geometry.self_pairs.iter().map(|&(a, b)| own(a, b) + own(b, a)).fold(0.0, f64::max)
}
