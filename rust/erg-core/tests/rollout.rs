//! The safety-margin rollout's prediction (its own structure-of-arrays dynamics) against
//! symplectic Euler on the public algorithms, which the Python tests check against
//! Pinocchio: serial arms, continuous joints, a 16-joint tree, a prismatic joint.

mod common;

use erg_core::algorithms as alg;
use erg_core::dsm::{Dsm, DsmSettings, EnergyMax, Mode};
use erg_core::{Data, Model};

/// A branched robot with a prismatic joint and a revolute joint about a skew axis.
const BRANCHED: &str = r#"<robot name="branched">
  <link name="base"/>
  <link name="a"><inertial><origin xyz="0 0 0.2"/><mass value="3"/><inertia ixx="0.05" ixy="0.001" ixz="0" iyy="0.04" iyz="0.002" izz="0.02"/></inertial></link>
  <link name="b"><inertial><origin xyz="0.1 0 0.1"/><mass value="1.5"/><inertia ixx="0.01" ixy="0" ixz="0.001" iyy="0.02" iyz="0" izz="0.015"/></inertial></link>
  <link name="c"><inertial><origin xyz="0 0.05 0"/><mass value="0.8"/><inertia ixx="0.004" ixy="0" ixz="0" iyy="0.003" iyz="0" izz="0.002"/></inertial></link>
  <link name="d"><inertial><origin xyz="0 0 0.05"/><mass value="0.5"/><inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.001"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><origin xyz="0 0 0.3" rpy="0.1 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="100" velocity="3"/></joint>
  <joint name="j2" type="prismatic"><parent link="a"/><child link="b"/><origin xyz="0 0 0.4" rpy="0 0.3 0"/><axis xyz="1 0 0"/><limit lower="-0.5" upper="0.5" effort="100" velocity="1"/></joint>
  <joint name="j3" type="revolute"><parent link="a"/><child link="c"/><origin xyz="0.2 0 0.1" rpy="0 0 0.5"/><axis xyz="0.6 0 0.8"/><limit lower="-3" upper="3" effort="50" velocity="3"/></joint>
  <joint name="j4" type="continuous"><parent link="b"/><child link="d"/><origin xyz="0 0.1 0" rpy="1.5707963 0 0"/><axis xyz="0 1 0"/><limit effort="20" velocity="5"/></joint>
</robot>"#;

/// Gains scaled by each joint's own inertia at `q` (100 rad/s² per rad, critically
/// damped), so that 1 ms symplectic Euler is stable on arms and fingers alike.
fn settings(model: &Model, q: &[f64]) -> DsmSettings {
    let n = model.nq();
    let m = alg::mass_matrix(model, &mut Data::new(model), q).unwrap().to_vec();
    let mut s = common::benchmark_settings(Mode::Exact);
    s.kp = (0..n).map(|i| 100.0 * m[i * n + i]).collect();
    s.kd = (0..n).map(|i| 20.0 * m[i * n + i]).collect();
    s.energy_max = EnergyMax::Fixed(1.0);
    s
}

/// `max_k ‖a_k − b_k‖ / (1 + ‖b_k‖)` over rows of `n`.
fn worst(a: &[f64], b: &[f64], n: usize) -> f64 {
    let norm = |x: &[f64]| x.iter().map(|v| v * v).sum::<f64>().sqrt();
    a.chunks(n)
        .zip(b.chunks(n))
        .map(|(x, y)| {
            let d: Vec<f64> = x.iter().zip(y).map(|(p, q)| p - q).collect();
            norm(&d) / (1.0 + norm(y))
        })
        .fold(0.0, f64::max)
}

fn check(model: &Model) {
    let n = model.nq();
    let q0: Vec<f64> = (0..n).map(|i| 0.3 * ((i as f64) * 1.7).sin()).collect();
    let s = settings(model, &q0);
    let (dt, steps) = (s.dt, s.steps());
    let dq0: Vec<f64> = (0..n).map(|i| 0.8 * ((i as f64) * 0.9 + 0.4).cos()).collect();
    let q_v: Vec<f64> = q0.iter().enumerate().map(|(i, v)| v + 0.4 * ((i as f64) * 2.3).cos()).collect();

    let mut dsm = Dsm::new(model, None, s.clone()).unwrap();
    dsm.evaluate(model, None, None, &q0, &dq0, &q_v, true).unwrap();
    let got = dsm.trajectory();

    let mut data = Data::new(model);
    let (mut q, mut dq) = (q0.clone(), dq0.clone());
    let (mut rq, mut rdq, mut rtau) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..=steps {
        let g = alg::gravity(model, &mut data, &q).unwrap().to_vec();
        let tau: Vec<f64> = (0..n).map(|i| s.kp[i] * (q_v[i] - q[i]) - s.kd[i] * dq[i] + g[i]).collect();
        rq.extend_from_slice(&q);
        rdq.extend_from_slice(&dq);
        rtau.extend_from_slice(&tau);
        if k == steps {
            break;
        }
        let ddq = alg::forward_dynamics(model, &mut data, &q, &dq, &tau).unwrap().to_vec();
        for i in 0..n {
            dq[i] += dt * ddq[i];
            q[i] += dt * dq[i];
        }
    }
    for (what, a, b) in [("q", &got.q, &rq), ("dq", &got.dq, &rdq), ("tau", &got.tau, &rtau)] {
        let e = worst(a, b, n);
        assert!(e < 1e-10, "{}: {what} differs by {e:e}", model.name);
    }
}

fn load(relative: &str, locked: &[(&str, f64)]) -> Model {
    let path = common::robots_dir().join(relative);
    let locked: Vec<(String, f64)> = locked.iter().map(|(j, v)| (j.to_string(), *v)).collect();
    Model::from_urdf_file(&path, &locked, None, &[]).expect("URDF loads")
}

#[test]
fn prediction_matches_the_public_dynamics_on_serial_arms() {
    check(&common::panda());
    for (urdf, locked) in [
        ("ur_description/urdf/ur5_robot.urdf", vec![]),
        ("kinova_description/robots/kinova.urdf", vec![]),
        ("xarm_description/urdf/xarm7.urdf", vec![]),
        ("z1_description/urdf/z1.urdf", vec![("jointGripper", -0.5)]),
    ] {
        check(&load(urdf, &locked));
    }
}

#[test]
fn prediction_matches_the_public_dynamics_on_a_sixteen_joint_tree() {
    let hand = load("allegro_hand_description/urdf/allegro_right_hand.urdf", &[]);
    assert_eq!(hand.nq(), 16);
    check(&hand);
}

#[test]
fn prediction_matches_the_public_dynamics_with_prismatic_and_skew_joints() {
    let model = Model::from_urdf_str(BRANCHED, None, &[], None, &[]).unwrap();
    let on_first = model.joints.iter().filter(|j| j.parent == Some(0)).count();
    assert_eq!(on_first, 2, "the tree branches at the first body");
    check(&model);
}
