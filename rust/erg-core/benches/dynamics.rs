//! Criterion benchmarks of each rigid-body call on the Panda (anchors, docs/benchmarks.md:
//! Pinocchio C++ ABA 2.9 µs, RNEA 1.3 µs, gravity 0.8 µs, forward kinematics 0.65 µs).

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use erg_core::algorithms as alg;
use erg_core::Data;

fn dynamics(c: &mut Criterion) {
    let model = common::panda();
    let mut data = Data::new(&model);
    let q = common::Q_START;
    let dq = [0.3, -0.2, 0.5, 0.1, -0.4, 0.2, 1.0];
    let ddq = [1.0, -2.0, 0.5, 3.0, 0.1, -0.2, 4.0];
    let ee = model.ee_frame;
    let mut g = c.benchmark_group("panda");
    g.bench_function("forward_kinematics", |b| {
        b.iter(|| alg::forward_kinematics(&model, &mut data, black_box(&q)).unwrap())
    });
    g.bench_function("frame_jacobian", |b| {
        b.iter(|| {
            alg::forward_kinematics(&model, &mut data, black_box(&q)).unwrap();
            alg::frame_jacobian(&model, &mut data, ee).unwrap()[0]
        })
    });
    g.bench_function("gravity", |b| b.iter(|| alg::gravity(&model, &mut data, black_box(&q)).unwrap()[0]));
    g.bench_function("rnea", |b| {
        b.iter(|| alg::rnea(&model, &mut data, black_box(&q), black_box(&dq), black_box(&ddq)).unwrap()[0])
    });
    g.bench_function("nonlinear_effects", |b| {
        b.iter(|| alg::nonlinear_effects(&model, &mut data, black_box(&q), black_box(&dq)).unwrap()[0])
    });
    g.bench_function("mass_matrix", |b| b.iter(|| alg::mass_matrix(&model, &mut data, black_box(&q)).unwrap()[0]));
    g.bench_function("forward_dynamics", |b| {
        b.iter(|| alg::forward_dynamics(&model, &mut data, black_box(&q), black_box(&dq), black_box(&ddq)).unwrap()[0])
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(50).measurement_time(std::time::Duration::from_secs(2)).warm_up_time(std::time::Duration::from_millis(500));
    targets = dynamics
}
criterion_main!(benches);
