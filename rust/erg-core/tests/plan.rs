//! The joint-space planner on the Panda: found paths are valid (checked independently
//! by dense sampling with exact distances), seeded runs repeat, bad input is an error.

mod common;

use erg_core::algorithms::forward_kinematics;
use erg_core::geometry::{min_distances, DistanceWorkspace, Group, ObstacleShape, PerClass, RobotGeometry, Scene};
use erg_core::plan::{plan, PlanStatus, PlannerSettings, Validity};
use erg_core::{Data, ErgError, Model};
use nalgebra::Vector3;

const START: [f64; 7] = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];

fn panda() -> (Model, RobotGeometry) {
    let dir = common::robots_dir();
    let model = common::panda();
    let geometry = RobotGeometry::new(&model, Some(&dir.join("panda_description/srdf/panda.srdf"))).unwrap();
    (model, geometry)
}

/// The hand's arc under joint 1 passes through a sphere half way to the goal.
fn saddle_scene() -> (Scene, [f64; 7]) {
    let mut scene = Scene::new();
    let v = Vector3::new;
    // The start pose's hand swung by 1.1 rad about z (it is at about (0.307, 0, 0.49)).
    let (c, s) = (1.1f64.cos(), 1.1f64.sin());
    scene.add(ObstacleShape::Sphere { center: v(0.307 * c, 0.307 * s, 0.49), radius: 0.12 }, 0.0, vec![], Group::Obstacle).unwrap();
    scene.add(ObstacleShape::Wall { normal: v(0.0, 0.0, -1.0), offset: 0.0 }, 0.0, vec!["panda_link0".into(), "panda_link1".into()], Group::Obstacle)
        .unwrap();
    let mut goal = START;
    goal[0] = 2.2;
    (scene, goal)
}

/// Smallest distance beyond δ over every pair at `q`, with no screen (exact).
fn clearance(model: &Model, geometry: &RobotGeometry, scene: &Scene, q: &[f64], delta: &PerClass<f64>) -> f64 {
    thread_local! {
        static WS: std::cell::RefCell<Option<(Data, DistanceWorkspace)>> = const { std::cell::RefCell::new(None) };
    }
    WS.with(|cell| {
        let mut cell = cell.borrow_mut();
        let (data, ws) = cell.get_or_insert_with(|| (Data::new(model), DistanceWorkspace::new(model, geometry)));
        exact_clearance(model, geometry, scene, q, delta, data, ws)
    })
}

fn exact_clearance(model: &Model, geometry: &RobotGeometry, scene: &Scene, q: &[f64], delta: &PerClass<f64>, data: &mut Data, ws: &mut DistanceWorkspace) -> f64 {
    forward_kinematics(model, data, q).unwrap();
    let inf = PerClass { obstacles: f64::INFINITY, humans: f64::INFINITY, self_collision: f64::INFINITY };
    let m = min_distances(model, data, geometry, scene, ws, 0.0, &inf).unwrap();
    (m.obstacles.value - delta.obstacles).min(m.humans.value - delta.humans).min(m.self_collision.value - delta.self_collision)
}

#[test]
fn saddle_path_is_valid_everywhere_and_repeats_with_its_seed() {
    let (model, geometry) = panda();
    let (scene, goal) = saddle_scene();
    // A budget that never binds: a seed fixes the path only if time does not cut it short.
    let settings = PlannerSettings { seed: 11, time_budget: 120.0, ..PlannerSettings::default() };
    let p = plan(&model, &geometry, &scene, &START, &goal, &settings).unwrap();
    assert_eq!(p.status, PlanStatus::Found);
    // the straight edge hits the sphere: a detour
    assert!(p.path.len() > 2, "{:?}", p.path);
    assert_eq!(p.path[0], START.to_vec());
    assert_eq!(p.path.last().unwrap(), &goal.to_vec());
    let mut worst = f64::INFINITY;
    for (w, c) in p.path.iter().zip(&p.clearance) {
        assert!((clearance(&model, &geometry, &scene, w, &settings.delta) - c).abs() < 1e-12);
    }
    for e in p.path.windows(2) {
        for k in 0..=100 {
            let t = k as f64 / 100.0;
            let q: Vec<f64> = e[0].iter().zip(&e[1]).map(|(a, b)| a + t * (b - a)).collect();
            worst = worst.min(clearance(&model, &geometry, &scene, &q, &settings.delta));
        }
    }
    assert!(worst > 0.0, "an edge point is {worst} m beyond δ");
    let again = plan(&model, &geometry, &scene, &START, &goal, &settings).unwrap();
    assert_eq!(again.path, p.path);
}

#[test]
fn certified_edges_keep_the_requirement_at_every_point() {
    let (model, geometry) = panda();
    let (scene, goal) = saddle_scene();
    let delta = PerClass { obstacles: 0.01, humans: 0.05, self_collision: 0.005 };
    let mut v = Validity::new(&model, &geometry, &scene, delta, 0.05, 0.03).unwrap();
    v.anchor(&START).unwrap();
    let mut rng = erg_core::plan::Rng::new(3);
    let (mut certified, mut refused) = (0, 0);
    let b = goal;
    for _ in 0..30 {
        let (lo, hi) = v.bounds();
        let a: Vec<f64> = lo.iter().zip(hi).map(|(l, h)| rng.range(*l, *h)).collect();
        if !v.edge(&a, &b).unwrap() {
            refused += 1;
            continue;
        }
        certified += 1;
        for k in 0..=100 {
            let t = k as f64 / 100.0;
            let q: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x + t * (y - x)).collect();
            let c = clearance(&model, &geometry, &scene, &q, &delta);
            assert!(c > v.required(&q), "certified edge point at {c} m, required {}", v.required(&q));
        }
    }
    assert!(certified > 0 && refused > 0, "{certified} certified, {refused} refused");
}

#[test]
fn inadmissible_ends_are_reported_and_bad_input_is_an_error() {
    let (model, geometry) = panda();
    let (scene, goal) = saddle_scene();
    let s = PlannerSettings::default();
    let mut inside = START;
    inside[0] = 1.1; // the hand in the sphere
    assert_eq!(plan(&model, &geometry, &scene, &START, &inside, &s).unwrap().status, PlanStatus::GoalInadmissible);
    assert_eq!(plan(&model, &geometry, &scene, &inside, &goal, &s).unwrap().status, PlanStatus::StartInadmissible);
    let mut beyond = START;
    beyond[3] = 0.0; // past joint 4's upper limit
    let p = plan(&model, &geometry, &scene, &START, &beyond, &s).unwrap();
    assert_eq!(p.status, PlanStatus::GoalInadmissible);
    assert!(p.path.is_empty());
    assert!(matches!(plan(&model, &geometry, &scene, &START[..6], &goal, &s), Err(ErgError::Dimension { .. })));
    let mut nan = goal;
    nan[2] = f64::NAN;
    assert!(matches!(plan(&model, &geometry, &scene, &START, &nan, &s), Err(ErgError::NonFinite(_))));
    for bad in [
        PlannerSettings { clearance: 0.0, ..s.clone() },
        PlannerSettings { step: f64::NAN, ..s.clone() },
        PlannerSettings { time_budget: -1.0, ..s.clone() },
        PlannerSettings { max_samples: 0, ..s.clone() },
        PlannerSettings { delta_q: -0.1, ..s.clone() },
    ] {
        assert!(matches!(plan(&model, &geometry, &scene, &START, &goal, &bad), Err(ErgError::Invalid(_))), "{bad:?}");
    }
}
