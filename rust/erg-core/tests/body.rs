//! A body (a person) in a scene: bad key points change nothing, and it is removed whole.

mod common;

use erg_core::geometry::{Group, ObstacleShape, Scene};
use nalgebra::Vector3;

#[test]
fn bad_key_points_keep_the_pose_and_remove_takes_the_body() {
    let mut scene = Scene::new();
    let points = common::human::benchmark_keypoints();
    let human = scene.add_body(common::human::names(), common::human::benchmark_limbs(), &points, 0.0, vec![], Group::Human).unwrap();
    let shapes: Vec<_> = scene.obstacles().iter().map(|o| o.shape).collect();
    let mut nan = points.clone();
    nan[3 * 4 + 1] = f64::NAN;
    let err = scene.update_body(human, &nan).unwrap_err().to_string();
    assert!(err.contains("r_elbow"), "{err}");
    assert!(scene.update_body(human, &points[..30]).is_err());
    let mut folded = points.clone();
    folded.copy_within(3 * 4..3 * 5, 3 * 5); // wrist on the elbow: the forearm has no axis
    assert!(scene.update_body(human, &folded).unwrap_err().to_string().contains("coincide"));
    assert_eq!(scene.obstacles().iter().map(|o| o.shape).collect::<Vec<_>>(), shapes);
    let limb = scene.body(human).unwrap().members[1];
    assert!(scene.remove(limb).is_err());
    let wall = scene.add(ObstacleShape::Wall { normal: Vector3::z(), offset: 2.0 }, 0.0, vec![], Group::Obstacle).unwrap();
    scene.remove(human).unwrap();
    assert_eq!(scene.obstacles().iter().map(|o| o.id).collect::<Vec<_>>(), vec![wall]);
    assert!(scene.bodies().is_empty());
}
