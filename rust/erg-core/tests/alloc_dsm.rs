//! A dynamic-safety-margin evaluation allocates nothing once built, in both modes, with
//! obstacles moving between evaluations.

mod common;

use erg_core::dsm::{Dsm, Mode};
use erg_core::geometry::ObstaclePatch;
use nalgebra::Vector3;

#[global_allocator]
static GLOBAL: common::counting::Counting = common::counting::Counting;

#[test]
fn evaluate_does_not_allocate() {
    let model = common::panda();
    let geometry = common::panda_geometry(&model);
    let mut scene = common::benchmark_scene();
    let (q, dq, q_v) = common::benchmark_state(&model);
    let sphere = scene.obstacles()[5].id;
    for mode in [Mode::Exact, Mode::Fast { stride: common::DISTANCE_STRIDE }] {
        let mut dsm = Dsm::new(&model, Some(&geometry), common::benchmark_settings(mode)).unwrap();
        // The first evaluation lays the pairs out for this scene.
        dsm.evaluate(&model, Some(&geometry), Some(&scene), &q, &dq, &q_v, true).unwrap();
        let before = common::counting::allocations();
        for k in 0..20 {
            let patch = ObstaclePatch { center: Some(Vector3::new(0.4, 0.3, 0.6 + 0.005 * k as f64)), ..Default::default() };
            scene.update(sphere, &patch).unwrap();
            let report = dsm.evaluate(&model, Some(&geometry), Some(&scene), &q, &dq, &q_v, k % 2 == 0).unwrap();
            assert!(report.delta >= 0.0);
        }
        assert_eq!(common::counting::allocations() - before, 0, "{mode:?}");
    }
}
