//! Distance evaluation allocates nothing once the workspace is laid out for the scene.

mod common;

use erg_core::algorithms::forward_kinematics;
use erg_core::geometry::{distances, min_distances, DistanceWorkspace, Group, ObstaclePatch, ObstacleShape, PerClass, Scene};
use erg_core::Data;
use nalgebra::Vector3;

#[global_allocator]
static GLOBAL: common::counting::Counting = common::counting::Counting;

/// A small deterministic generator (no dependency, no allocation).
fn uniform(state: &mut u64, lo: f64, hi: f64) -> f64 {
    *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    lo + (hi - lo) * ((*state >> 11) as f64 / (1u64 << 53) as f64)
}

#[test]
fn distances_do_not_allocate() {
    let model = common::panda();
    let g = common::panda_geometry(&model);
    let v = Vector3::new;
    let mut scene = Scene::new();
    scene.add(ObstacleShape::Wall { normal: v(0.0, 0.0, -1.0), offset: 0.0 }, 0.0, vec!["panda_link0".into()], Group::Obstacle).unwrap();
    scene.add(ObstacleShape::Sphere { center: v(0.4, 0.3, 0.65), radius: 0.12 }, 0.0, vec![], Group::Obstacle).unwrap();
    // large obstacles through the workspace, so that random configurations penetrate
    // them deeply (EPA) as well as staying clear (GJK)
    scene.add(ObstacleShape::Cylinder { p0: v(0.3, -0.3, 0.0), p1: v(0.3, -0.3, 0.9), radius: 0.15 }, 0.0, vec![], Group::Obstacle).unwrap();
    let pose = erg_core::spatial::Pose::from_xyz_rpy([-0.3, 0.2, 0.5], [0.3, 0.2, 0.1]);
    scene.add(ObstacleShape::Box { pose, half_extents: v(0.2, 0.15, 0.3) }, 0.0, vec![], Group::Obstacle).unwrap();
    let human = scene.add(ObstacleShape::Capsule { p0: v(0.9, 0.0, 1.0), p1: v(0.9, 0.0, 1.45), radius: 0.18 }, 1.6, vec![], Group::Human).unwrap();
    let mut data = Data::new(&model);
    let mut ws = DistanceWorkspace::new(&model, &g);
    forward_kinematics(&model, &mut data, &common::Q_START).unwrap();
    distances(&model, &data, &g, &scene, &mut ws).unwrap(); // lays the workspace out
    let cut = PerClass { obstacles: 0.1, humans: 0.1, self_collision: 0.05 };
    let mut rng = 7u64;
    let mut q = [0.0; 7];
    let mut penetrating = 0;
    let before = common::counting::allocations();
    for k in 0..500 {
        for (i, j) in model.joints.iter().enumerate() {
            q[i] = uniform(&mut rng, j.q_min, j.q_max);
        }
        forward_kinematics(&model, &mut data, &q).unwrap();
        distances(&model, &data, &g, &scene, &mut ws).unwrap();
        penetrating += ws.results().iter().filter(|r| r.distance < -0.05).count();
        min_distances(&model, &data, &g, &scene, &mut ws, 0.25, &cut).unwrap();
        let patch = ObstaclePatch { p0: Some(v(0.9, 0.01 * k as f64, 1.0)), ..Default::default() };
        scene.update(human, &patch).unwrap();
    }
    assert_eq!(common::counting::allocations() - before, 0);
    assert!(penetrating > 100, "the test must exercise deep penetrations, got {penetrating}");
}
