//! The navigation field's evaluation allocates nothing once its margins are set, and its
//! circulation never points into an active pair (the Panda in the benchmark scene).

mod common;

use erg_core::algorithms::forward_kinematics;
use erg_core::geometry::{distances, DistanceWorkspace};
use erg_core::navigation::{FieldSettings, NavigationField, PairMargin};
use erg_core::Data;

#[global_allocator]
static GLOBAL: common::counting::Counting = common::counting::Counting;

/// A small deterministic generator (no dependency, no allocation).
fn uniform(state: &mut u64, lo: f64, hi: f64) -> f64 {
    *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    lo + (hi - lo) * ((*state >> 11) as f64 / (1u64 << 53) as f64)
}

#[test]
fn evaluate_allocates_nothing_and_circulation_stays_tangent() {
    let model = common::panda();
    let g = common::panda_geometry(&model);
    let scene = common::benchmark_scene();
    let mut data = Data::new(&model);
    let mut ws = DistanceWorkspace::new(&model, &g);
    let (q_min, q_max): (Vec<f64>, Vec<f64>) = model.joints.iter().map(|j| (j.q_min, j.q_max)).unzip();
    let settings = FieldSettings { eta: 1e-3, delta_q: 0.05, circulation: 0.5, margin_growth: 1.0 };
    let mut field = NavigationField::new(settings, &q_min, &q_max).unwrap();
    // Class margins (ζ, δ of obstacles, humans, self), reduced to the target's clearance
    // for the obstacle and self pairs it keeps clear, as erg.NavigationField.set_target.
    let q_r = common::Q_START;
    forward_kinematics(&model, &mut data, &q_r).unwrap();
    distances(&model, &data, &g, &scene, &mut ws).unwrap();
    let class: [(f64, f64); 3] = [(0.15, 0.01), (0.3, 0.05), (0.05, 0.005)];
    let margins: Vec<PairMargin> = ws
        .pairs()
        .iter()
        .zip(ws.results())
        .map(|(p, r)| {
            let (zeta_class, delta) = class[p.kind.class()];
            let relative = r.distance >= delta && p.kind.class() != 1;
            let zeta = if relative { zeta_class.min(r.distance.max(delta + 1e-3)) } else { zeta_class };
            PairMargin { zeta, zeta_class, delta, grows: relative && zeta < zeta_class, held: !relative }
        })
        .collect();
    field.set_margins(&q_r, Some(scene.layout_stamp()), &margins, &[0.3; 7], &[0.3; 7]).unwrap();

    let mut rng = 5u64;
    let mut q_v = [0.0; 7];
    let (mut circulating, mut active) = (0, 0);
    let before = common::counting::allocations();
    for _ in 0..500 {
        for (i, j) in model.joints.iter().enumerate() {
            q_v[i] = uniform(&mut rng, j.q_min, j.q_max);
        }
        forward_kinematics(&model, &mut data, &q_v).unwrap();
        distances(&model, &data, &g, &scene, &mut ws).unwrap();
        let v = field.evaluate(&q_v, &q_r, &ws).unwrap();
        active += v.active_pairs;
        let c2: f64 = v.circulation.iter().map(|x| x * x).sum();
        if c2 == 0.0 {
            continue;
        }
        circulating += 1;
        // Every pair active with its margin frozen at the target is active with the
        // grown one too: the circulation is tangent to it.
        for (k, r) in ws.results().iter().enumerate() {
            if margin_amplitude(&margins[k], r.distance) > 0.0 {
                let gk = ws.gradient(k);
                let along: f64 = gk.iter().zip(&v.circulation).map(|(a, b)| a * b).sum();
                let gn = gk.iter().map(|x| x * x).sum::<f64>().sqrt();
                assert!(along.abs() <= 1e-9 * gn * c2.sqrt(), "pair {k}: ∇d · ρ_circ = {along}");
            }
        }
    }
    assert_eq!(common::counting::allocations() - before, 0);
    assert!(circulating > 20 && active > 500, "{circulating} circulating, {active} active pairs");
}

/// The amplitude with the margin frozen at the target (no growth): it is > 0 only if the
/// amplitude with a grown margin is (a larger ζ raises the amplitude where d > δ).
fn margin_amplitude(m: &PairMargin, d: f64) -> f64 {
    ((m.zeta - d) / (m.zeta - m.delta)).max(0.0)
}
