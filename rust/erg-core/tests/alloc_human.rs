//! The per-tick path of a person in the scene — move the body to new key points, then
//! evaluate the DSM — allocates nothing once the scene is laid out.

mod common;

use erg_core::dsm::{Dsm, Mode};
use erg_core::geometry::Group;

#[global_allocator]
static GLOBAL: common::counting::Counting = common::counting::Counting;

#[test]
fn update_body_and_evaluate_do_not_allocate() {
    let model = common::panda();
    let geometry = common::panda_geometry(&model);
    let mut scene = common::benchmark_scene();
    // Replace the benchmark's eight loose human shapes by the same person as one body.
    let loose: Vec<_> = scene.obstacles().iter().filter(|o| o.group == Group::Human).map(|o| o.id).collect();
    for id in loose {
        scene.remove(id).unwrap();
    }
    let mut points = common::human::benchmark_keypoints();
    let human = scene.add_body(common::human::names(), common::human::benchmark_limbs(), &points, 0.0, vec![], Group::Human).unwrap();
    let (q, dq, q_v) = common::benchmark_state(&model);
    let mut settings = common::benchmark_settings(Mode::Exact);
    settings.human_speed = 1.6;
    let mut dsm = Dsm::new(&model, Some(&geometry), settings).unwrap();
    dsm.evaluate(&model, Some(&geometry), Some(&scene), &q, &dq, &q_v, true).unwrap(); // lays the pairs out
    let layout = scene.layout_stamp();
    let start = points.clone();
    let before = common::counting::allocations();
    for k in 0..40 {
        // The person steps towards the robot, 1 mm per tick.
        for (p, p0) in points.chunks_exact_mut(3).zip(start.chunks_exact(3)) {
            p[0] = p0[0] - 1e-3 * k as f64;
        }
        scene.update_body(human, &points).unwrap();
        let report = dsm.evaluate(&model, Some(&geometry), Some(&scene), &q, &dq, &q_v, k % 2 == 0).unwrap();
        assert!(report.delta >= 0.0);
    }
    assert_eq!(common::counting::allocations() - before, 0);
    assert_eq!(scene.layout_stamp(), layout, "an update must not change the layout");
    // The limbs moved with the key points: the head is 39 mm closer to the robot.
    let head = &scene.obstacles()[scene.index_of(scene.body(human).unwrap().members[0]).unwrap()];
    assert!(matches!(head.shape, erg_core::geometry::ObstacleShape::Sphere { center, .. } if (center.x - (0.9 - 0.039)).abs() < 1e-12));
}
