//! Shared by the integration tests and benchmarks: the Panda of the installed
//! example-robot-data Python package.
#![allow(dead_code)] // each test binary uses a different subset

use std::path::PathBuf;
use std::process::Command;

use erg_core::Model;

/// The example-robot-data `robots/` folder: `$ERG_ROBOTS_DIR`, else asked of the Python
/// on `PATH` (the wheel installs it under `cmeel.prefix/share`).
pub fn robots_dir() -> Option<PathBuf> {
    if let Ok(d) = std::env::var("ERG_ROBOTS_DIR") {
        return Some(PathBuf::from(d));
    }
    let out = Command::new("python3")
        .args(["-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"])
        .output()
        .ok()?;
    let site = PathBuf::from(String::from_utf8(out.stdout).ok()?.trim());
    let dir = site.join("cmeel.prefix/share/example-robot-data/robots");
    dir.is_dir().then_some(dir)
}

/// `panda_collision.urdf` and `panda.srdf`.
pub fn panda_paths() -> (PathBuf, PathBuf) {
    let d = robots_dir().expect("example-robot-data not found: pip install example-robot-data or set ERG_ROBOTS_DIR");
    let p = d.join("panda_description");
    (p.join("urdf/panda_collision.urdf"), p.join("srdf/panda.srdf"))
}

/// The Panda with its fingers locked, end-effector `panda_hand_tcp` (as `erg.panda()`).
pub fn panda() -> Model {
    let locked = [("panda_finger_joint1".to_string(), 0.0), ("panda_finger_joint2".to_string(), 0.0)];
    Model::from_urdf_file(&panda_paths().0, &locked, Some("panda_hand_tcp"), &[]).expect("Panda URDF loads")
}

/// The benchmark start configuration of DESIGN.md §8.
pub const Q_START: [f64; 7] = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];
