//! The benchmark person (docs/method.md §12) as an `erg.Human` body: key points in its
//! order (no legs) and its limbs.

use erg_core::geometry::Limb;

/// Key point names: head, neck, pelvis, then shoulder, elbow, wrist, hand of the right
/// (+y: the person faces the robot, −x) and the left (−y) side.
pub fn names() -> Vec<String> {
    ["head", "neck", "pelvis", "r_shoulder", "r_elbow", "r_wrist", "r_hand", "l_shoulder", "l_elbow", "l_wrist", "l_hand"]
        .iter()
        .map(|s| s.to_string())
        .collect()
}

/// The key points, 3 coordinates each.
pub fn benchmark_keypoints() -> Vec<f64> {
    let mut p = vec![0.9, 0.0, 1.65, 0.9, 0.0, 1.45, 0.9, 0.0, 1.0];
    for side in [1.0, -1.0] {
        p.extend_from_slice(&[0.9, 0.2 * side, 1.45, 0.85, 0.3 * side, 1.2, 0.78, 0.3 * side, 1.02, 0.75, 0.3 * side, 1.0]);
    }
    p
}

/// Head, torso, upper arms, forearms, hands (right before left), as in docs/method.md §12.
pub fn benchmark_limbs() -> Vec<Limb> {
    let sphere = |at, radius| Limb::Sphere { at, radius };
    let capsule = |from, to, radius| Limb::Capsule { from, to, radius };
    vec![
        sphere(0, 0.12),
        capsule(2, 1, 0.18),
        capsule(3, 4, 0.05),
        capsule(7, 8, 0.05),
        capsule(4, 5, 0.05),
        capsule(8, 9, 0.05),
        sphere(6, 0.07),
        sphere(10, 0.07),
    ]
}
