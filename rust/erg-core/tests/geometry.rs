//! Robot geometry of the Panda, distances against finite differences, the fast path
//! against the full evaluation.

mod common;

use erg_core::algorithms::forward_kinematics;
use erg_core::geometry::{
    distances, min_distances, DistanceWorkspace, Group, ObstacleShape, PairKind, PerClass, RobotGeometry, Scene,
};
use erg_core::{Data, Model};
use nalgebra::Vector3;

fn panda_geometry() -> (Model, RobotGeometry) {
    let model = common::panda();
    let geometry = common::panda_geometry(&model);
    (model, geometry)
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
    let (model, g) = panda_geometry();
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
    let (model, g) = panda_geometry();
    let scene = mixed_scene();
    let mut data = Data::new(&model);
    let mut ws = DistanceWorkspace::new(&model, &g);
    let q0 = [0.3, -0.4, 0.2, -2.0, 0.3, 1.8, 0.5];
    forward_kinematics(&model, &mut data, &q0).unwrap();
    distances(&model, &data, &g, &scene, &mut ws).unwrap();
    let base: Vec<f64> = ws.results().iter().map(|r| r.distance).collect();
    let grads: Vec<f64> = (0..base.len()).flat_map(|k| ws.gradient(k).to_vec()).collect();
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

/// A small deterministic generator in [-0.5, 0.5).
fn uniform(state: &mut u64) -> f64 {
    *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
}

/// `min_{s ∈ [0, 1]} f(s)` for a convex `f`, by golden-section search to machine precision.
fn golden_min(f: impl Fn(f64) -> f64) -> f64 {
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..200 {
        let (x1, x2) = (hi - r * (hi - lo), lo + r * (hi - lo));
        if f(x1) < f(x2) {
            hi = x2;
        } else {
            lo = x1;
        }
    }
    f(0.0).min(f(1.0)).min(f(0.5 * (lo + hi)))
}

#[test]
fn capsule_cylinder_distances_match_a_brute_force_minimisation() {
    use erg_core::geometry::{ConvexSolver, Core, Rounded};
    use nalgebra::Point3;
    use parry3d_f64::query::PointQuery;
    let v = Vector3::new;
    let cylinder = Rounded::cylinder(v(0.1, -0.2, 0.0), v(0.3, 0.1, 0.6), 0.09);
    let Core::Cylinder(pose, shape) = cylinder.core else { unreachable!() };
    let mut solver = ConvexSolver::new();
    let mut state = 3u64;
    let mut checked = 0;
    for _ in 0..3000 {
        let mut point = || v(0.2, -0.05, 0.3) + v(uniform(&mut state), uniform(&mut state), uniform(&mut state)) * 1.4;
        let (a, b) = (point(), point());
        let radius = 0.02;
        let capsule = Rounded::capsule(a, b, radius);
        // the segment's distance to the cylinder through parry's own projection
        let dist = |s: f64| {
            let local = pose.inverse_transform_point(&Point3::from(a + (b - a) * s));
            let p = shape.project_local_point(&local, true);
            if p.is_inside { 0.0 } else { (local - p.point).norm() }
        };
        let reference = golden_min(dist);
        if reference < 1e-6 {
            continue; // touching or penetrating: EPA's business, not the closed form's
        }
        for c in [solver.rounded(&capsule, &cylinder), solver.rounded(&cylinder, &capsule)] {
            assert!((c.distance - (reference - radius)).abs() < 1e-12, "{a:?} {b:?}: {} vs {}", c.distance, reference - radius);
            // witness points a signed distance apart along a unit normal
            assert!(((c.point_a - c.point_b).dot(&c.normal) - c.distance).abs() < 1e-12 && (c.normal.norm() - 1.0).abs() < 1e-12);
        }
        checked += 1;
    }
    assert!(checked > 1500, "{checked}");
}

#[test]
fn capsule_pairs_match_a_brute_force_minimisation() {
    use erg_core::geometry::{ConvexSolver, Rounded};
    let mut solver = ConvexSolver::new();
    let mut state = 5u64;
    for k in 0..2000 {
        let mut point = || Vector3::new(uniform(&mut state), uniform(&mut state), uniform(&mut state));
        let (a0, a1, b0) = (point(), point(), point());
        // every few pairs a sphere, or parallel segments
        let b1 = match k % 5 {
            0 => b0,
            1 => b0 + (a1 - a0) * 0.7,
            _ => point(),
        };
        let (ra, rb) = (0.01, 0.02);
        let c = solver.rounded(&Rounded::capsule(a0, a1, ra), &Rounded::capsule(b0, b1, rb));
        let reference = golden_min(|s| {
            let p = a0 + (a1 - a0) * s;
            golden_min(|t| (p - (b0 + (b1 - b0) * t)).norm())
        });
        assert!((c.distance - (reference - ra - rb)).abs() < 1e-12, "pair {k}: {} vs {}", c.distance, reference - ra - rb);
        assert!(((c.point_a - c.point_b).dot(&c.normal) - c.distance).abs() < 1e-12 && (c.normal.norm() - 1.0).abs() < 1e-12);
    }
}

#[test]
fn gradients_match_the_point_jacobians_on_the_benchmark_scene() {
    use erg_core::algorithms::point_gradient;
    let (model, g) = panda_geometry();
    let scene = common::benchmark_scene();
    let mut data = Data::new(&model);
    let mut ws = DistanceWorkspace::new(&model, &g);
    let mut state = 9u64;
    for trial in 0..20 {
        let q: Vec<f64> = if trial == 0 {
            common::Q_START.to_vec()
        } else {
            model.joints.iter().map(|j| j.q_min + (j.q_max - j.q_min) * (uniform(&mut state) + 0.5)).collect()
        };
        forward_kinematics(&model, &mut data, &q).unwrap();
        distances(&model, &data, &g, &scene, &mut ws).unwrap();
        for (k, (pair, r)) in ws.pairs().iter().zip(ws.results()).enumerate() {
            let mut want = vec![0.0; 7];
            point_gradient(&model, &data, g.shapes[pair.shape].body, &r.point_a, &r.normal, 1.0, &mut want);
            if let PairKind::SelfCollision { other } = pair.kind {
                point_gradient(&model, &data, g.shapes[other].body, &r.point_b, &r.normal, -1.0, &mut want);
            }
            let got = ws.gradient(k);
            for (x, y) in got.iter().zip(&want) {
                assert!((x - y).abs() < 1e-13, "trial {trial} pair {k}: {got:?} vs {want:?}");
            }
        }
    }
}

#[test]
fn pair_classes_are_the_dsm_distance_classes() {
    use erg_core::dsm::Class;
    let names = [Class::Obstacles, Class::Humans, Class::SelfCollision].map(Class::name);
    assert_eq!(erg_core::geometry::PAIR_CLASSES, names);
}
