//! Criterion benchmarks of the dynamic safety margin on the benchmark scene of
//! docs/method.md §12 (T = 0.5 s, dt = 1 ms: 501 samples). Anchor: Pinocchio C++'s
//! dynamics-only 500-step rollout takes 2.0 ms (docs/benchmarks.md, Goals and anchors).

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use erg_core::dsm::{Dsm, Mode};

fn dsm(c: &mut Criterion) {
    let model = common::panda();
    let geometry = common::panda_geometry(&model);
    let scene = common::benchmark_scene();
    let (q, dq, q_v) = common::benchmark_state(&model);
    let mut g = c.benchmark_group("dsm");
    for (name, mode, with_scene) in [
        ("exact", Mode::Exact, true),
        ("fast", Mode::Fast { stride: common::DISTANCE_STRIDE }, true),
        ("dynamics_only", Mode::Exact, false),
    ] {
        let mut dsm = Dsm::new(&model, with_scene.then_some(&geometry), common::benchmark_settings(mode)).unwrap();
        let scene = with_scene.then_some(&scene);
        g.bench_function(name, |b| {
            b.iter(|| {
                let geo = if scene.is_some() { Some(&geometry) } else { None };
                dsm.evaluate(&model, geo, scene, black_box(&q), black_box(&dq), black_box(&q_v), false).unwrap().delta
            })
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(3)).warm_up_time(std::time::Duration::from_millis(500));
    targets = dsm
}
criterion_main!(benches);
