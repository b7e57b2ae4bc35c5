//! Finite inputs never give NaN: overflowing dynamics are errors, overflowing shapes are
//! refused, NaN distances count as −∞, scene updates keep the user's values, and a
//! diverging prediction gives Δ = 0 with the "diverged" class.

mod common;

use erg_core::algorithms as alg;
use erg_core::dsm::{Class, Dsm, DsmSettings, EnergyMax, Mode, ClassGains};
use erg_core::geometry::{min_distances, DistanceWorkspace, Group, ObstaclePatch, ObstacleShape, PerClass, Scene};
use erg_core::Data;
use nalgebra::Vector3;

#[test]
fn overflowing_dynamics_are_errors_not_nan() {
    let model = common::panda();
    let mut data = Data::new(&model);
    let q = common::Q_START;
    let huge = [1e300; 7];
    let err = alg::nonlinear_effects(&model, &mut data, &q, &huge).unwrap_err();
    assert!(err.to_string().contains("nonlinear effects overflows"), "{err}");
    assert!(alg::rnea(&model, &mut data, &q, &huge, &[0.0; 7]).is_err());
    assert!(alg::rnea(&model, &mut data, &q, &[0.0; 7], &[1e308; 7]).is_err());
    assert!(alg::forward_dynamics(&model, &mut data, &q, &[0.0; 7], &[1e308; 7]).is_err());
    assert!(alg::forward_dynamics(&model, &mut data, &q, &huge, &[0.0; 7]).is_err());
    // Ordinary inputs still work, and the workspace is not poisoned.
    assert!(alg::nonlinear_effects(&model, &mut data, &q, &[0.5; 7]).unwrap().iter().all(|v| v.is_finite()));
    // A payload too heavy to be a payload is refused where it is given.
    assert!(model.with_payload(1e308, [0.0; 3], [0.0; 9]).is_err());
    assert!(model.with_payload(1.0, [1e300, 0.0, 0.0], [0.0; 9]).is_err());
    let heavy = model.with_payload(1e9, [0.0, 0.0, 0.1], [0.0; 9]).unwrap();
    let mut hd = Data::new(&heavy);
    assert!(alg::gravity(&heavy, &mut hd, &q).unwrap().iter().all(|v| v.is_finite()));
}

fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
    Vector3::new(x, y, z)
}

#[test]
fn shapes_whose_derived_quantities_overflow_are_refused() {
    let mut scene = Scene::new();
    let ob = Group::Obstacle;
    assert!(scene.add(ObstacleShape::Sphere { center: v(0.0, 0.0, 0.0), radius: 1.797e308 }, 0.0, vec![], ob).is_err());
    assert!(scene.add(ObstacleShape::Sphere { center: v(1e300, 0.0, 0.0), radius: 0.1 }, 0.0, vec![], ob).is_err());
    assert!(scene.add(ObstacleShape::Capsule { p0: v(-1e308, 0.0, 0.0), p1: v(1e308, 0.0, 0.0), radius: 0.1 }, 0.0, vec![], ob).is_err());
    assert!(scene.add(ObstacleShape::Sphere { center: v(0.5, 0.0, 0.5), radius: 0.1 }, 1e300, vec![], ob).is_err());
    // Wall: a huge but finite normal is a direction (scaled before its norm).
    let id = scene.add(ObstacleShape::Wall { normal: v(1e308, 1e308, 0.0), offset: 1.5 }, 0.0, vec![], ob).unwrap();
    let model = common::panda();
    let geometry = common::panda_geometry(&model);
    let mut data = Data::new(&model);
    alg::forward_kinematics(&model, &mut data, &common::Q_START).unwrap();
    let mut ws = DistanceWorkspace::new(&model, &geometry);
    let inf = PerClass { obstacles: f64::INFINITY, humans: f64::INFINITY, self_collision: f64::INFINITY };
    let d = min_distances(&model, &data, &geometry, &scene, &mut ws, 0.0, &inf).unwrap().obstacles.value;
    // The same plane as n = (1, 1, 0)/√2, offset 1.5/(1e308 √2).
    let mut unit = Scene::new();
    unit.add(ObstacleShape::Wall { normal: v(1.0, 1.0, 0.0), offset: 1.5e-308 }, 0.0, vec![], ob).unwrap();
    let e = min_distances(&model, &data, &geometry, &unit, &mut ws, 0.0, &inf).unwrap().obstacles.value;
    assert!(d.is_finite() && (d - e).abs() < 1e-12, "{d} vs {e}");
    assert!(scene.add(ObstacleShape::Wall { normal: v(0.0, 0.0, 0.0), offset: 1.0 }, 0.0, vec![], ob).is_err());
    // A tiny normal would make the normalised offset overflow.
    assert!(scene.add(ObstacleShape::Wall { normal: v(1e-300, 0.0, 0.0), offset: 1e10 }, 0.0, vec![], ob).is_err());
    assert!(scene.update(id, &ObstaclePatch { normal: Some(v(0.0, 0.0, 0.0)), ..Default::default() }).is_err());
}

#[test]
fn repeated_wall_updates_leave_the_plane_where_it_is() {
    let model = common::panda();
    let geometry = common::panda_geometry(&model);
    let mut data = Data::new(&model);
    alg::forward_kinematics(&model, &mut data, &common::Q_START).unwrap();
    let mut ws = DistanceWorkspace::new(&model, &geometry);
    let inf = PerClass { obstacles: f64::INFINITY, humans: f64::INFINITY, self_collision: f64::INFINITY };
    let mut scene = Scene::new();
    let id = scene.add(ObstacleShape::Wall { normal: v(0.0, 0.0, 2.0), offset: 3.0 }, 0.0, vec![], Group::Obstacle).unwrap();
    let first = min_distances(&model, &data, &geometry, &scene, &mut ws, 0.0, &inf).unwrap().obstacles.value;
    for _ in 0..5 {
        scene.update(id, &ObstaclePatch { normal: Some(v(0.0, 0.0, 2.0)), ..Default::default() }).unwrap();
        let d = min_distances(&model, &data, &geometry, &scene, &mut ws, 0.0, &inf).unwrap().obstacles.value;
        assert!((d - first).abs() < 1e-12, "{d} vs {first}");
    }
    // The user's values are kept as given.
    assert_eq!(scene.obstacles()[0].shape, ObstacleShape::Wall { normal: v(0.0, 0.0, 2.0), offset: 3.0 });
}

#[test]
fn limbs_are_moved_by_their_body_only() {
    let mut scene = Scene::new();
    let points = common::human::benchmark_keypoints();
    let person = scene.add_body(common::human::names(), common::human::benchmark_limbs(), &points, 0.0, vec![], Group::Human).unwrap();
    let limb = scene.body(person).unwrap().members[0];
    let before = scene.obstacles()[0].shape;
    let err = scene.update(limb, &ObstaclePatch { radius: Some(0.5), ..Default::default() }).unwrap_err();
    assert!(err.to_string().contains("limb of person"), "{err}");
    let err = scene.update(limb, &ObstaclePatch { speed: Some(1.0), ..Default::default() }).unwrap_err();
    assert!(err.to_string().contains("update_human"), "{err}");
    assert_eq!(scene.obstacles()[0].shape, before);
    assert_eq!(scene.obstacles()[0].speed, 0.0);
}

#[test]
fn an_unknown_exempt_link_exempts_nothing_and_is_reported() {
    let model = common::panda();
    let geometry = common::panda_geometry(&model);
    let mut data = Data::new(&model);
    alg::forward_kinematics(&model, &mut data, &common::Q_START).unwrap();
    let inf = PerClass { obstacles: f64::INFINITY, humans: f64::INFINITY, self_collision: f64::INFINITY };
    let floor = ObstacleShape::Wall { normal: v(0.0, 0.0, -1.0), offset: 0.0 };
    let mut typo = Scene::new();
    typo.add(floor, 0.0, vec!["panda_lnk0".into()], Group::Obstacle).unwrap();
    let mut none = Scene::new();
    none.add(floor, 0.0, vec![], Group::Obstacle).unwrap();
    assert_eq!(typo.unknown_exempt(&model), Some((0, "panda_lnk0")));
    assert_eq!(none.unknown_exempt(&model), None);
    let mut ws = DistanceWorkspace::new(&model, &geometry);
    let a = min_distances(&model, &data, &geometry, &typo, &mut ws, 0.0, &inf).unwrap().obstacles.value;
    let b = min_distances(&model, &data, &geometry, &none, &mut ws, 0.0, &inf).unwrap().obstacles.value;
    assert_eq!(a, b);
}

fn settings(kd7: f64) -> DsmSettings {
    let g = |kappa: f64, delta: f64| ClassGains { kappa, delta };
    DsmSettings {
        kp: vec![120.0, 120.0, 120.0, 100.0, 50.0, 45.0, 15.0],
        kd: vec![20.0, 30.0, 20.0, 20.0, 3.0, 3.0, kd7],
        horizon: 0.5,
        dt: 1e-3,
        mode: Mode::Exact,
        torque: g(1.0, 0.0),
        joint_position: g(1.0, 0.0),
        joint_speed: g(1.0, 0.0),
        ee_linear: g(1.0, 0.0),
        ee_angular: g(1.0, 0.0),
        v_max: 1.7,
        omega_max: 2.5,
        obstacles: g(1.0, 0.0),
        humans: g(1.0, 0.0),
        human_speed: 0.0,
        self_collision: g(1.0, 0.0),
        terminal_kappa: 1.0,
        energy_max: EnergyMax::Fixed(1.0),
    }
}

#[test]
fn a_diverging_prediction_gives_zero_with_the_diverged_class() {
    let model = common::panda();
    let q = common::Q_START;
    let q_v: Vec<f64> = q.iter().map(|x| x + 0.05).collect();
    for kd7 in [14.0, 20.0, 100.0] {
        let mut dsm = Dsm::new(&model, None, settings(kd7)).unwrap();
        let r = dsm.evaluate(&model, None, None, &q, &[0.0; 7], &q_v, true).unwrap();
        assert_eq!(r.limiting, Class::Diverged, "kd7 = {kd7}");
        assert_eq!(r.delta, 0.0);
        let k = r.class_sample[Class::Diverged.index()];
        assert!(k > 0 && k <= r.samples - 1, "{k}");
        let tr = dsm.trajectory();
        assert!(tr.q[k * 7..].iter().all(|x| x.is_nan()));
        assert!(tr.q[..k * 7].iter().all(|x| x.is_finite()));
    }
    // Stable gains: the class never limits, and reads +inf.
    let mut dsm = Dsm::new(&model, None, settings(1.0)).unwrap();
    let r = dsm.evaluate(&model, None, None, &q, &[0.0; 7], &q_v, false).unwrap();
    assert_ne!(r.limiting, Class::Diverged);
    assert_eq!(r.class_delta[Class::Diverged.index()], f64::INFINITY);
    // A measured speed no robot reaches diverges at once.
    let r = dsm.evaluate(&model, None, None, &q, &[1e300; 7], &q_v, false).unwrap();
    assert_eq!((r.limiting, r.delta, r.class_sample[Class::Diverged.index()]), (Class::Diverged, 0.0, 0));
}

