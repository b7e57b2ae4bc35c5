//! The DSM fed the classes' smallest distances at q_v from the navigation field's
//! distances (`DistanceWorkspace::class_minima`) gives the report of its own evaluation,
//! bit for bit, in both modes, on the benchmark scene and without obstacles.

mod common;

use erg_core::algorithms::forward_kinematics;
use erg_core::dsm::{Dsm, Mode};
use erg_core::geometry::{distances, DistanceWorkspace, PerClass, Scene};
use erg_core::{Data, Model};

/// A deterministic spread of states around the benchmark's: q, dq, q_v within range.
fn states(model: &Model) -> Vec<([f64; 7], [f64; 7], [f64; 7])> {
    let (q0, _, qv0) = common::benchmark_state(model);
    (0..12)
        .map(|k| {
            let wave = |i: usize, a: f64, f: f64| a * ((k * 7 + i) as f64 * f).sin();
            let clamp = |i: usize, v: f64| v.clamp(model.joints[i].q_min + 0.06, model.joints[i].q_max - 0.06);
            let q = std::array::from_fn(|i| clamp(i, q0[i] + wave(i, 0.4, 1.3)));
            let dq = std::array::from_fn(|i| wave(i, 0.5, 0.7));
            let q_v = std::array::from_fn(|i| clamp(i, qv0[i] + wave(i, 0.5, 2.1)));
            (q, dq, q_v)
        })
        .collect()
}

#[test]
fn clearance_from_the_fields_distances_changes_nothing() {
    let model = common::panda();
    let geometry = common::panda_geometry(&model);
    let benchmark = common::benchmark_scene();
    let mut data = Data::new(&model);
    let mut ws = DistanceWorkspace::new(&model, &geometry);
    for (scene, name) in [(benchmark, "benchmark scene"), (Scene::new(), "self pairs only")] {
        for mode in [Mode::Exact, Mode::Fast { stride: common::DISTANCE_STRIDE }] {
            let mut own = Dsm::new(&model, Some(&geometry), common::benchmark_settings(mode)).unwrap();
            let mut fed = own.clone();
            let mut mattered = 0;
            for (q, dq, q_v) in states(&model) {
                forward_kinematics(&model, &mut data, &q_v).unwrap();
                distances(&model, &data, &geometry, &scene, &mut ws).unwrap();
                let clearance = ws.class_minima();
                let a = own.evaluate(&model, Some(&geometry), Some(&scene), &q, &dq, &q_v, false).unwrap();
                let b = fed.evaluate_with_clearance(&model, Some(&geometry), Some(&scene), &q, &dq, &q_v, &clearance, false).unwrap();
                assert_eq!(a, b, "{name}, {mode:?}, q_v = {q_v:?}");
                // The clearance is what the threshold is made of, not a value it ignores.
                let closer = PerClass { obstacles: clearance.obstacles - 1e-3, humans: clearance.humans - 1e-3, self_collision: clearance.self_collision - 1e-3 };
                let c = fed.evaluate_with_clearance(&model, Some(&geometry), Some(&scene), &q, &dq, &q_v, &closer, false).unwrap();
                mattered += usize::from(c.energy_max < a.energy_max);
            }
            assert!(mattered > 0, "{name}, {mode:?}: the clearance never set the threshold");
        }
    }
}
