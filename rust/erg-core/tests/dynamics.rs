//! Physical identities of the dynamics that need no external reference (the
//! Pinocchio comparison is in the Python tests).

mod common;

use erg_core::algorithms as alg;
use erg_core::Data;

#[test]
fn forward_dynamics_inverts_rnea() {
    let model = common::panda();
    let mut data = Data::new(&model);
    let q = common::Q_START;
    let dq = [0.3, -0.2, 0.5, 0.1, -0.4, 0.2, 1.0];
    let ddq = [1.0, -2.0, 0.5, 3.0, 0.1, -0.2, 4.0];
    let tau: Vec<f64> = alg::rnea(&model, &mut data, &q, &dq, &ddq).unwrap().to_vec();
    let back = alg::forward_dynamics(&model, &mut data, &q, &dq, &tau).unwrap();
    for (a, b) in back.iter().zip(ddq) {
        assert!((a - b).abs() < 1e-9, "{a} vs {b}");
    }
}

#[test]
fn gravity_equals_rnea_at_rest() {
    let model = common::panda();
    let mut data = Data::new(&model);
    let q = common::Q_START;
    let g = alg::gravity(&model, &mut data, &q).unwrap().to_vec();
    let r = alg::rnea(&model, &mut data, &q, &[0.0; 7], &[0.0; 7]).unwrap();
    for (a, b) in g.iter().zip(r) {
        assert!((a - b).abs() < 1e-12);
    }
}

#[test]
fn bad_lengths_and_nan_are_errors() {
    let model = common::panda();
    let mut data = Data::new(&model);
    assert!(alg::gravity(&model, &mut data, &[0.0; 6]).is_err());
    assert!(alg::gravity(&model, &mut data, &[f64::NAN; 7]).is_err());
    assert!(alg::forward_dynamics(&model, &mut data, &[0.0; 7], &[0.0; 7], &[0.0; 8]).is_err());
}
