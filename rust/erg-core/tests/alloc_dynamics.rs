//! The rigid-body algorithms allocate nothing once the workspace exists.

mod common;

use erg_core::algorithms as alg;
use erg_core::Data;

#[global_allocator]
static GLOBAL: common::counting::Counting = common::counting::Counting;

#[test]
fn dynamics_do_not_allocate() {
    let model = common::panda();
    let mut data = Data::new(&model);
    let q = common::Q_START;
    let dq = [0.1, -0.2, 0.3, -0.1, 0.2, -0.3, 0.4];
    let tau = [1.0, -2.0, 0.5, 3.0, 0.1, -0.2, 0.05];
    let ee = model.ee_frame;
    let before = common::counting::allocations();
    for _ in 0..100 {
        alg::gravity(&model, &mut data, &q).unwrap();
        alg::rnea(&model, &mut data, &q, &dq, &tau).unwrap();
        alg::nonlinear_effects(&model, &mut data, &q, &dq).unwrap();
        alg::mass_matrix(&model, &mut data, &q).unwrap();
        alg::forward_dynamics(&model, &mut data, &q, &dq, &tau).unwrap();
        alg::forward_kinematics(&model, &mut data, &q).unwrap();
        alg::frame_placement(&model, &data, ee).unwrap();
        alg::frame_jacobian(&model, &mut data, ee).unwrap();
    }
    assert_eq!(common::counting::allocations() - before, 0);
}
