//! Robot geometry of the Panda, distances against finite differences, the fast path
//! against the full evaluation.

mod common;

use erg_core::algorithms::forward_kinematics;
use erg_core::geometry::{
    distances, min_distances, DistanceWorkspace, Group, ObstacleShape, PairKind, PerClass, RobotGeometry, Scene,
};
use erg_core::{Data, Model};
use nalgebra::Vector3;

fn panda_geometry() -> Option<(Model, RobotGeometry)> {
    let Some(dir) = common::robots_dir() else {
        eprintln!("example-robot-data not found: skipped");
        return None;
    };
    let model = common::panda();
    let srdf = dir.join("panda_description/srdf/panda.srdf");
    let geometry = RobotGeometry::new(&model, Some(&srdf)).unwrap();
    Some((model, geometry))
}

/// A scene with one obstacle of every kind, all near the start configuration's hand.
pub fn mixed_scene() -> Scene {
    let mut s = Scene::new();
    let v = Vector3::new;
    s.add(ObstacleShape::Wall { normal: v(1.0, 0.0, 0.0), offset: 0.6 }, 0.0, vec![], Group::Obstacle).unwrap();
    s.add(ObstacleShape::Sphere { center: v(0.4, 0.3, 0.65), radius: 0.12 }, 0.2, vec![], Group::Obstacle).unwrap();
    s.add(ObstacleShape::Cylinder { p0: v(0.45, -0.35, 0.0), p1: v(0.45, -0.35, 0.4), radius: 0.08 }, 0.0, vec![], Group::Obstacle)
        .unwrap();
    s.add(ObstacleShape::Capsule { p0: v(0.9, 0.0, 1.0), p1: v(0.9, 0.0, 1.45), radius: 0.18 }, 1.6, vec![], Group::Human).unwrap();
    let pose = erg_core::spatial::Pose::from_xyz_rpy([0.5, 0.0, 0.2], [0.3, 0.2, 0.1]);
    s.add(ObstacleShape::Box { pose, half_extents: v(0.1, 0.05, 0.08) }, 0.0, vec![], Group::Obstacle).unwrap();
    s
}

#[test]
fn panda_shapes_are_capsules_and_pairs_follow_the_srdf() {
    let Some((model, g)) = panda_geometry() else { return };
    // 10 links with one capsule each, plus a second on link5 and link7: 13 capsules.
    assert_eq!(g.shapes.len(), 13);
    assert!(g.shapes.iter().all(|s| matches!(s.local.core, erg_core::geometry::Core::Segment(_))));
    let names: Vec<(&str, &str)> =
        g.self_pairs.iter().map(|&(a, b)| (g.shapes[a].link.as_str(), g.shapes[b].link.as_str())).collect();
    assert!(names.contains(&("panda_link0", "panda_link5")));
    assert!(!names.iter().any(|&(a, b)| (a, b) == ("panda_link1", "panda_link3") || (a, b) == ("panda_link3", "panda_link4")));
    // shapes on one body (link7, hand, fingers) never pair
    assert!(g.self_pairs.iter().all(|&(a, b)| g.shapes[a].body != g.shapes[b].body));
    assert!(model.nq() == 7);
}

#[test]
fn gradients_match_finite_differences_and_fast_path_matches_full() {
    let Some((model, g)) = panda_geometry() else { return };
    let scene = mixed_scene();
    let mut data = Data::new(&model);
    let mut ws = DistanceWorkspace::new(&model, &g);
    let q0 = [0.3, -0.4, 0.2, -2.0, 0.3, 1.8, 0.5];
    forward_kinematics(&model, &mut data, &q0).unwrap();
    distances(&model, &data, &g, &scene, &mut ws).unwrap();
    let base: Vec<f64> = ws.results().iter().map(|r| r.distance).collect();
    let grads = ws.gradients().to_vec();
    let h = 1e-6;
    for j in 0..7 {
        let mut fd = [vec![], vec![]];
        for (k, sign) in [1.0, -1.0].iter().enumerate() {
            let mut q = q0;
            q[j] += sign * h;
            forward_kinematics(&model, &mut data, &q).unwrap();
            distances(&model, &data, &g, &scene, &mut ws).unwrap();
            fd[k] = ws.results().iter().map(|r| r.distance).collect();
        }
        for p in 0..base.len() {
            let num = (fd[0][p] - fd[1][p]) / (2.0 * h);
            assert!((num - grads[p * 7 + j]).abs() < 1e-5, "pair {p} joint {j}: {num} vs {}", grads[p * 7 + j]);
        }
    }
    // the fast path with infinite cutoffs is the exact minimum, with cutoffs it is
    // exact below the cutoff
    forward_kinematics(&model, &mut data, &q0).unwrap();
    distances(&model, &data, &g, &scene, &mut ws).unwrap();
    let t = 0.3;
    let exact = |class: fn(&PairKind) -> bool, ws: &DistanceWorkspace| {
        ws.pairs()
            .iter()
            .zip(ws.results())
            .filter(|(p, _)| class(&p.kind))
            .map(|(p, r)| {
                let speed = match p.kind {
                    PairKind::Obstacle { index, .. } => scene.obstacles()[index].speed,
                    PairKind::SelfCollision { .. } => 0.0,
                };
                r.distance - speed * t
            })
            .fold(f64::INFINITY, f64::min)
    };
    let truth = PerClass {
        obstacles: exact(|k| matches!(k, PairKind::Obstacle { group: Group::Obstacle, .. }), &ws),
        humans: exact(|k| matches!(k, PairKind::Obstacle { group: Group::Human, .. }), &ws),
        self_collision: exact(|k| matches!(k, PairKind::SelfCollision { .. }), &ws),
    };
    let inf = PerClass { obstacles: f64::INFINITY, humans: f64::INFINITY, self_collision: f64::INFINITY };
    let m = min_distances(&model, &data, &g, &scene, &mut ws, t, &inf).unwrap();
    assert_eq!(m.obstacles.value, truth.obstacles);
    assert_eq!(m.humans.value, truth.humans);
    assert_eq!(m.self_collision.value, truth.self_collision);
    for c in [-0.1, 0.0, 0.05, 0.2, 1.0] {
        let cut = PerClass { obstacles: c, humans: c, self_collision: c };
        let m = min_distances(&model, &data, &g, &scene, &mut ws, t, &cut).unwrap();
        for (got, want) in [(m.obstacles.value, truth.obstacles), (m.humans.value, truth.humans), (m.self_collision.value, truth.self_collision)] {
            if want < c {
                assert_eq!(got, want);
            } else {
                assert!(got >= c);
            }
        }
    }
}

#[test]
fn mesh_collisions_are_refused_naming_the_link() {
    let urdf = r#"<robot name="m"><link name="base"/><link name="arm"><collision><geometry><mesh filename="x.stl"/></geometry></collision></link>
        <joint name="j" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"#;
    let model = Model::from_urdf_str(urdf, None, &[], None, &[]).unwrap();
    let err = RobotGeometry::new(&model, None).unwrap_err().to_string();
    assert!(err.contains("'arm'") && err.contains("primitive"), "{err}");
}
