//! `erg._core.Dsm`: the dynamic safety margin over a robot and a scene.

use std::sync::Arc;

use erg_core::dsm::{ClassGains, Dsm as CoreDsm, DsmReport, DsmSettings, EnergyMax, Mode, CLASSES};
use erg_core::geometry::{PairKind, RobotGeometry};
use erg_core::Model;
use numpy::{PyArray1, PyArray2};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyAny, PyDict, PyString};

use crate::arrays::{to_array1, to_array2, vector};
use crate::error::{invalid, Result};
use crate::robot::Robot;
use crate::scene::Scene;

/// `settings[table][key]` as a float.
fn number(settings: &Bound<'_, PyDict>, table: &str, key: &str) -> Result<f64> {
    item(settings, table, key)?.extract::<f64>().map_err(|_| invalid(format!("[{table}] {key} must be a number")))
}

fn item<'py>(settings: &Bound<'py, PyDict>, table: &str, key: &str) -> Result<Bound<'py, PyAny>> {
    let t = settings.get_item(table)?.ok_or_else(|| invalid(format!("settings lack the [{table}] table")))?;
    t.get_item(key).map_err(|_| invalid(format!("settings lack [{table}] {key}")))
}

fn gains(settings: &Bound<'_, PyDict>, table: &str, kappa: (&str, &str), delta: &str) -> Result<ClassGains> {
    Ok(ClassGains { kappa: number(settings, kappa.0, kappa.1)?, delta: number(settings, table, delta)? })
}

/// The core settings from `Config.to_dict()`.
fn core_settings(s: &Bound<'_, PyDict>, nq: usize) -> Result<DsmSettings> {
    let per_joint = |key: &str| -> Result<Vec<f64>> { Ok(vector(&item(s, "gains", key)?, key, nq)?.as_slice().to_vec()) };
    let mode = match item(s, "prediction", "mode")?.extract::<String>()?.as_str() {
        "exact" => Mode::Exact,
        "fast" => Mode::Fast { stride: item(s, "prediction", "distance_stride")?.extract::<usize>()? },
        other => return Err(invalid(format!("[prediction] mode must be 'exact' or 'fast', got '{other}'"))),
    };
    let e = item(s, "terminal", "energy_max")?;
    let energy_max = match e.extract::<String>() {
        Ok(s) if s == "auto" => EnergyMax::Auto,
        Ok(s) => return Err(invalid(format!("[terminal] energy_max must be a number or 'auto', got '{s}'"))),
        Err(_) => EnergyMax::Fixed(number(s, "terminal", "energy_max")?),
    };
    Ok(DsmSettings {
        kp: per_joint("kp")?,
        kd: per_joint("kd")?,
        horizon: number(s, "prediction", "horizon")?,
        dt: number(s, "prediction", "dt")?,
        mode,
        torque: gains(s, "torque", ("torque", "kappa"), "delta")?,
        joint_position: gains(s, "joint_position", ("joint_position", "kappa"), "delta")?,
        joint_speed: gains(s, "joint_speed", ("joint_speed", "kappa"), "delta")?,
        ee_linear: gains(s, "ee_speed", ("ee_speed", "kappa"), "delta_linear")?,
        ee_angular: gains(s, "ee_speed", ("ee_speed", "kappa"), "delta_angular")?,
        v_max: number(s, "ee_speed", "v_max")?,
        omega_max: number(s, "ee_speed", "omega_max")?,
        obstacles: gains(s, "obstacles", ("obstacles", "kappa"), "delta")?,
        humans: gains(s, "humans", ("humans", "kappa"), "delta")?,
        human_speed: number(s, "humans", "approach_speed")?,
        self_collision: gains(s, "self_collision", ("self_collision", "kappa"), "delta")?,
        terminal_kappa: number(s, "terminal", "kappa")?,
        energy_max,
    })
}

/// The dynamic safety margin of a robot in a scene (`erg.DynamicSafetyMargin` wraps it).
#[pyclass(module = "erg._core", name = "Dsm")]
pub struct Dsm {
    model: Arc<Model>,
    geometry: Option<RobotGeometry>,
    scene: Option<Py<Scene>>,
    dsm: CoreDsm,
    /// Copies of the inputs, so the GIL can be released while the core reads them.
    state: Vec<f64>,
}

#[pymethods]
impl Dsm {
    /// `Dsm(robot, scene, settings)`, `settings` as `Config.to_dict()` gives it.
    #[new]
    fn new(robot: &Robot, scene: Option<Py<Scene>>, settings: &Bound<'_, PyDict>) -> Result<Self> {
        let model = robot.model.clone();
        // Without obstacles, a robot whose collisions are meshes still gets a margin
        // (without self-collision); with obstacles, the geometry must be there.
        let geometry = match RobotGeometry::new(&model, robot.srdf.as_deref()) {
            Ok(g) => Some(g),
            Err(_) if scene.is_none() => None,
            Err(e) => return Err(e.into()),
        };
        let dsm = CoreDsm::new(&model, geometry.as_ref(), core_settings(settings, model.nq())?)?;
        Ok(Dsm { state: vec![0.0; 3 * model.nq()], model, geometry, scene, dsm })
    }

    /// Evaluates Δ; returns the details as a dict. `record` keeps the prediction for
    /// `trajectory()`. Releases the GIL.
    #[pyo3(signature = (q, dq, q_v, record=false))]
    fn evaluate<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        dq: &Bound<'py, PyAny>,
        q_v: &Bound<'py, PyAny>,
        record: bool,
    ) -> Result<Bound<'py, PyDict>> {
        let n = self.model.nq();
        self.state[..n].copy_from_slice(vector(q, "q", n)?.as_slice());
        self.state[n..2 * n].copy_from_slice(vector(dq, "dq", n)?.as_slice());
        self.state[2 * n..].copy_from_slice(vector(q_v, "q_v", n)?.as_slice());
        let scene = self.scene.as_ref().map(|s| s.borrow(py));
        let scene_ref = scene.as_deref().map(|s| &s.inner);
        let (model, geometry, dsm, state) = (&*self.model, self.geometry.as_ref(), &mut self.dsm, &self.state);
        let start = std::time::Instant::now();
        let report = py.detach(|| dsm.evaluate(model, geometry, scene_ref, &state[..n], &state[n..2 * n], &state[2 * n..], record))?;
        let elapsed = start.elapsed().as_secs_f64();
        self.report_dict(py, &report, elapsed)
    }

    /// The last recorded prediction: `t` (N+1,), `q`, `dq`, `tau` (N+1, nq).
    #[allow(clippy::type_complexity)]
    fn trajectory<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>) {
        let tr = self.dsm.trajectory();
        let (rows, n) = (tr.t.len(), self.model.nq());
        (to_array1(py, &tr.t), to_array2(py, &tr.q, rows, n), to_array2(py, &tr.dq, rows, n), to_array2(py, &tr.tau, rows, n))
    }

    /// The lever arms `r_j` (m/rad) bounding robot-point speeds: `‖ṗ‖ ≤ Σ r_j |q̇_j|`.
    #[getter]
    fn lever<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        to_array1(py, self.dsm.lever())
    }
}

/// The class names as Python strings, made once (the report is built every tick).
static CLASS_NAMES: PyOnceLock<[Py<PyString>; CLASSES.len()]> = PyOnceLock::new();

impl Dsm {
    fn report_dict<'py>(&self, py: Python<'py>, r: &DsmReport, elapsed: f64) -> Result<Bound<'py, PyDict>> {
        let names = CLASS_NAMES.get_or_init(py, || CLASSES.map(|c| PyString::intern(py, c.name()).unbind()));
        let d = PyDict::new(py);
        d.set_item(intern!(py, "delta"), r.delta)?;
        let classes = PyDict::new(py);
        let samples = PyDict::new(py);
        for c in CLASSES {
            classes.set_item(names[c.index()].bind(py), r.class_delta[c.index()])?;
            samples.set_item(names[c.index()].bind(py), r.class_sample[c.index()])?;
        }
        d.set_item(intern!(py, "classes"), classes)?;
        d.set_item(intern!(py, "samples"), samples)?;
        d.set_item(intern!(py, "limiting_class"), names[r.limiting.index()].bind(py))?;
        d.set_item(intern!(py, "limiting_sample"), r.limiting_sample())?;
        d.set_item(intern!(py, "limiting_pair"), self.pair_dict(py, r.limiting_pair())?)?;
        d.set_item(intern!(py, "energy_max"), r.energy_max)?;
        d.set_item(intern!(py, "energy_terminal"), r.energy_terminal)?;
        d.set_item(intern!(py, "horizon_samples"), r.samples)?;
        d.set_item(intern!(py, "compute_time"), elapsed)?;
        Ok(d)
    }

    /// A distance pair named for people: robot shape and link, obstacle id or other shape.
    fn pair_dict<'py>(&self, py: Python<'py>, pair: Option<usize>) -> Result<Option<Bound<'py, PyDict>>> {
        let (Some(k), Some(g), Some(ws)) = (pair, self.geometry.as_ref(), self.dsm.distance_workspace()) else {
            return Ok(None);
        };
        let p = ws.pairs()[k];
        let d = PyDict::new(py);
        let shape = &g.shapes[p.shape];
        d.set_item("shape", &shape.name)?;
        d.set_item("link", &shape.link)?;
        match p.kind {
            PairKind::Obstacle { id, .. } => {
                d.set_item("kind", "obstacle")?;
                d.set_item("obstacle", id)?;
            }
            PairKind::SelfCollision { other } => {
                d.set_item("kind", "self")?;
                d.set_item("other_shape", &g.shapes[other].name)?;
                d.set_item("other_link", &g.shapes[other].link)?;
            }
        }
        Ok(Some(d))
    }
}
