//! Shared by the integration tests and benchmarks: the Panda of the installed
//! example-robot-data Python package.
#![allow(dead_code)] // each test binary uses a different subset

pub mod counting;
pub mod human;

use std::path::PathBuf;
use std::process::Command;

use erg_core::Model;

/// The example-robot-data `robots/` folder: `$ERG_ROBOTS_DIR`, else asked of the Python
/// on `PATH` (the wheel installs it under `cmeel.prefix/share`).
///
/// # Panics
/// When neither finds it: the tests that need it fail rather than pass without checking.
pub fn robots_dir() -> PathBuf {
    if let Ok(d) = std::env::var("ERG_ROBOTS_DIR") {
        return PathBuf::from(d);
    }
    let out = Command::new("python3")
        .args(["-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"])
        .output()
        .expect("python3 not on PATH: install it with example-robot-data, or set ERG_ROBOTS_DIR");
    let site = PathBuf::from(String::from_utf8(out.stdout).expect("python3 printed a path").trim());
    let dir = site.join("cmeel.prefix/share/example-robot-data/robots");
    assert!(dir.is_dir(), "example-robot-data not found under {}: pip install example-robot-data or set ERG_ROBOTS_DIR", site.display());
    dir
}

/// `panda_collision.urdf` and `panda.srdf`.
pub fn panda_paths() -> (PathBuf, PathBuf) {
    let p = robots_dir().join("panda_description");
    (p.join("urdf/panda_collision.urdf"), p.join("srdf/panda.srdf"))
}

/// The Panda with its fingers locked, end-effector `panda_hand_tcp` (as `erg.panda()`).
pub fn panda() -> Model {
    let locked = [("panda_finger_joint1".to_string(), 0.0), ("panda_finger_joint2".to_string(), 0.0)];
    Model::from_urdf_file(&panda_paths().0, &locked, Some("panda_hand_tcp"), &[]).expect("Panda URDF loads")
}

/// The benchmark start configuration (docs/method.md §12).
pub const Q_START: [f64; 7] = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];

/// The Panda's collision geometry with its SRDF self pairs.
pub fn panda_geometry(model: &Model) -> erg_core::geometry::RobotGeometry {
    erg_core::geometry::RobotGeometry::new(model, Some(&panda_paths().1)).expect("Panda geometry builds")
}

/// The benchmark scene of docs/method.md §12 (as `erg.scenes.benchmark_scene()`, with the
/// human in its own group): 4 walls and the floor, 2 spheres, 2 cylinders, the 8-shape
/// human.
pub fn benchmark_scene() -> erg_core::geometry::Scene {
    use erg_core::geometry::{Group, ObstacleShape as S, Scene};
    use nalgebra::Vector3;
    let v = Vector3::new;
    let mut scene = Scene::new();
    let mut add = |shape, exempt: &[&str], group| {
        scene.add(shape, 0.0, exempt.iter().map(|s| s.to_string()).collect(), group).unwrap();
    };
    for deg in [45.0f64, 135.0, 225.0, 315.0] {
        let a = deg.to_radians();
        add(S::Wall { normal: v(a.cos(), a.sin(), 0.0), offset: 0.6 }, &[], Group::Obstacle);
    }
    add(S::Wall { normal: v(0.0, 0.0, -1.0), offset: 0.0 }, &["panda_link0", "panda_link1"], Group::Obstacle);
    add(S::Sphere { center: v(0.40, 0.30, 0.65), radius: 0.12 }, &[], Group::Obstacle);
    add(S::Sphere { center: v(-0.30, -0.35, 0.50), radius: 0.10 }, &[], Group::Obstacle);
    add(S::Cylinder { p0: v(0.45, -0.35, 0.0), p1: v(0.45, -0.35, 0.40), radius: 0.08 }, &[], Group::Obstacle);
    add(S::Cylinder { p0: v(-0.10, 0.50, 0.0), p1: v(-0.10, 0.50, 0.90), radius: 0.06 }, &[], Group::Obstacle);
    add(S::Sphere { center: v(0.9, 0.0, 1.65), radius: 0.12 }, &[], Group::Human);
    add(S::Capsule { p0: v(0.9, 0.0, 1.0), p1: v(0.9, 0.0, 1.45), radius: 0.18 }, &[], Group::Human);
    for side in [1.0, -1.0] {
        add(S::Capsule { p0: v(0.9, 0.2 * side, 1.45), p1: v(0.85, 0.3 * side, 1.2), radius: 0.05 }, &[], Group::Human);
        add(S::Capsule { p0: v(0.85, 0.3 * side, 1.2), p1: v(0.78, 0.3 * side, 1.02), radius: 0.05 }, &[], Group::Human);
        add(S::Sphere { center: v(0.75, 0.3 * side, 1.0), radius: 0.07 }, &[], Group::Human);
    }
    scene
}

/// `[prediction] distance_stride` of `erg.Config()`: the fast mode's stride.
pub const DISTANCE_STRIDE: usize = 10;

/// DSM settings of the benchmark (docs/method.md §12: T = 0.5 s, dt = 1 ms, all classes on),
/// with `erg.Config()`'s Panda defaults. One `field: value` per line, the gains as
/// `g(kappa, delta)`: tests/test_config.py reads them from here and fails if they drift
/// from `Config()`.
pub fn benchmark_settings(mode: erg_core::dsm::Mode) -> erg_core::dsm::DsmSettings {
    use erg_core::dsm::{ClassGains, DsmSettings, EnergyMax};
    let g = |kappa, delta| ClassGains { kappa, delta };
    DsmSettings {
        kp: vec![400.0, 300.0, 300.0, 250.0, 50.0, 45.0, 15.0],
        kd: vec![10.0, 40.0, 10.0, 30.0, 3.0, 3.0, 1.0],
        horizon: 0.5,
        dt: 1e-3,
        mode,
        torque: g(0.6, 1.0),
        joint_position: g(6.0, 0.05),
        joint_speed: g(3.0, 0.1),
        ee_linear: g(3.0, 0.05),
        ee_angular: g(3.0, 0.1),
        v_max: 1.7,
        omega_max: 2.5,
        obstacles: g(30.0, 0.01),
        humans: g(3.0, 0.05),
        human_speed: 0.0,
        self_collision: g(60.0, 0.005),
        terminal_kappa: 150.0,
        energy_max: EnergyMax::Auto,
    }
}

/// The benchmark state of docs/method.md §12: `q = Q_START`, `q̇ = 0`, `q_v` 0.3 rad away on
/// every joint, clipped to the joint ranges.
pub fn benchmark_state(model: &Model) -> ([f64; 7], [f64; 7], [f64; 7]) {
    let mut q_v = Q_START;
    for (i, v) in q_v.iter_mut().enumerate() {
        *v = (*v + 0.3).clamp(model.joints[i].q_min, model.joints[i].q_max);
    }
    (Q_START, [0.0; 7], q_v)
}
