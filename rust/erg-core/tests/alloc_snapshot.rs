//! A per-tick copy of the scene (what the bindings give each computation) allocates
//! nothing once the copy has the scene's layout.

mod common;

use erg_core::geometry::{Group, Scene};

#[global_allocator]
static GLOBAL: common::counting::Counting = common::counting::Counting;

/// A per-tick snapshot (`clone_from` into the same target) allocates nothing once the
/// target has the scene's layout, and is an exact copy with the same layout stamp.
#[test]
fn snapshot_copies_do_not_allocate() {
    let mut scene = common::benchmark_scene();
    let mut points = common::human::benchmark_keypoints();
    let human = scene.add_body(common::human::names(), common::human::benchmark_limbs(), &points, 0.0, vec!["panda_link0".into()], Group::Human).unwrap();
    let mut snapshot = Scene::new();
    snapshot.clone_from(&scene); // lays the copy out
    let before = common::counting::allocations();
    for k in 0..20 {
        points[0] += 1e-3;
        scene.update_body(human, &points).unwrap();
        snapshot.clone_from(&scene);
        assert_eq!(snapshot.obstacles(), scene.obstacles(), "tick {k}");
    }
    assert_eq!(common::counting::allocations() - before, 0);
    assert_eq!(snapshot.layout_stamp(), scene.layout_stamp());
    assert_eq!(snapshot.bodies(), scene.bodies());
}
