//! Criterion benchmarks of the distance evaluation on the benchmark scene (docs/method.md §12:
//! 5 walls, 2 spheres, 2 cylinders, the 8-shape human, the Panda's 28 self pairs) at the
//! start configuration. Goal: ≤ 5 µs for all pairs with gradients.

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use erg_core::algorithms::forward_kinematics;
use erg_core::geometry::{distances, min_distances, DistanceWorkspace, PerClass};
use erg_core::Data;

fn geometry(c: &mut Criterion) {
    let model = common::panda();
    let geometry = common::panda_geometry(&model);
    let scene = common::benchmark_scene();
    let mut data = Data::new(&model);
    let mut ws = DistanceWorkspace::new(&model, &geometry);
    forward_kinematics(&model, &mut data, &common::Q_START).unwrap();
    distances(&model, &data, &geometry, &scene, &mut ws).unwrap();
    let inf = PerClass { obstacles: f64::INFINITY, humans: f64::INFINITY, self_collision: f64::INFINITY };
    let cut = PerClass { obstacles: 0.1, humans: 0.1, self_collision: 0.05 };
    let mut g = c.benchmark_group("geometry");
    g.bench_function(format!("distances_all_{}_pairs_with_gradients", ws.pairs().len()), |b| {
        b.iter(|| {
            distances(&model, black_box(&data), &geometry, &scene, &mut ws).unwrap();
            ws.results()[0].distance
        })
    });
    g.bench_function("min_distances_exact", |b| {
        b.iter(|| min_distances(&model, black_box(&data), &geometry, &scene, &mut ws, black_box(0.25), &inf).unwrap())
    });
    g.bench_function("min_distances_cutoff_10cm", |b| {
        b.iter(|| min_distances(&model, black_box(&data), &geometry, &scene, &mut ws, black_box(0.25), &cut).unwrap())
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(50).measurement_time(std::time::Duration::from_secs(2)).warm_up_time(std::time::Duration::from_millis(500));
    targets = geometry
}
criterion_main!(benches);
