//! `erg._core.Dsm`: the dynamic safety margin over a robot and a scene.

use std::sync::{Arc, Mutex};
use std::time::Instant;

use erg_core::dsm::{ClassGains, Dsm as CoreDsm, DsmReport, DsmSettings, EnergyMax, Mode, Trajectory, CLASSES};
use erg_core::geometry::{Pair, PairKind, PerClass, RobotGeometry, Scene as CoreScene};
use erg_core::Model;
use numpy::{PyArray1, PyArray2};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyAny, PyDict, PyString};

use crate::arrays::{read_vector, to_array1, to_array2, vector};
use crate::error::{invalid, Result};
use crate::navigation::{FieldTuple, NavigationField};
use crate::pool::{lock, Lease, Pool};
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
    let per_joint = |key: &str| vector(&item(s, "gains", key)?, key, nq);
    let mode = match item(s, "prediction", "mode")?.extract::<String>()?.as_str() {
        "exact" => Mode::Exact,
        "fast" => Mode::Fast {
            stride: item(s, "prediction", "distance_stride")?
                .extract::<usize>()
                .map_err(|_| invalid("[prediction] distance_stride must be an integer >= 1"))?,
        },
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
///
/// Threads: an evaluation copies the caller's arrays (GIL held), then, GIL released,
/// copies the scene (taking the scene's lock for the copy only) and predicts on the
/// copy: a scene change made during the evaluation is seen by the next one. Two
/// evaluations of one Dsm run one after the other (the second waits, GIL released).
#[pyclass(module = "erg._core", name = "Dsm", frozen)]
pub struct Dsm {
    model: Arc<Model>,
    geometry: Option<Arc<RobotGeometry>>,
    scene: Option<Py<Scene>>,
    lever: Vec<f64>,
    /// Locked only by an evaluating thread with the GIL released, never while Python
    /// code runs: a thread waiting for it cannot be holding what the holder needs.
    state: Mutex<State>,
    /// Copies of the caller's q, dq, q_v (3 nq entries), one per concurrent call.
    inputs: Pool<Vec<f64>>,
}

/// What an evaluation writes: the core's buffers and the copy of the scene.
struct State {
    dsm: CoreDsm,
    snapshot: CoreScene,
}

/// What the report dict is made of, copied out of the state.
struct Outcome {
    report: DsmReport,
    /// The pair that limits Δ, if a distance class does.
    pair: Option<Pair>,
}

#[pymethods]
impl Dsm {
    /// `Dsm(robot, scene, settings)`, `settings` as `Config.to_dict()` gives it.
    #[new]
    fn new(robot: &Robot, scene: Option<Py<Scene>>, settings: &Bound<'_, PyDict>) -> Result<Self> {
        let model = robot.model.clone();
        if let Some(scene) = &scene {
            scene.get().bind_model(&model)?;
        }
        // Without obstacles, a robot whose collisions are meshes still gets a margin
        // (without self-collision); with obstacles, the geometry must be there.
        let geometry = match robot.geometry() {
            Ok(g) => Some(g.clone()),
            Err(_) if scene.is_none() => None,
            Err(e) => return Err(e),
        };
        let dsm = CoreDsm::new(&model, geometry.as_deref(), core_settings(settings, model.nq())?)?;
        let lever = dsm.lever().to_vec();
        let state = Mutex::new(State { dsm, snapshot: CoreScene::new() });
        Ok(Dsm { model, geometry, scene, lever, state, inputs: Pool::default() })
    }

    /// Evaluates Δ; returns the details as a dict. `record` keeps the prediction for
    /// `trajectory()`. Releases the GIL.
    #[pyo3(signature = (q, dq, q_v, record=false))]
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        dq: &Bound<'py, PyAny>,
        q_v: &Bound<'py, PyAny>,
        record: bool,
    ) -> Result<Bound<'py, PyDict>> {
        let input = self.inputs(q, dq, q_v)?;
        let [q, dq, q_v] = self.split(&input);
        let run = self.runner();
        let start = Instant::now();
        let outcome = py.detach(|| run.evaluate(q, dq, q_v, None, record))?;
        self.report_dict(py, &outcome, start.elapsed().as_secs_f64())
    }

    /// `field.evaluate(q_v, q_r, scene)` and `evaluate(q, dq, q_v)` in one call, GIL
    /// released once, on this DSM's scene: the field's distances at `q_v` also give the
    /// automatic energy threshold its clearance (computed once, not twice), and `g(q)`
    /// (`robot.gravity(q)`) is computed for the PD+g torque. Equal to the separate
    /// calls. Returns None, having evaluated nothing, when the field's margins are not
    /// current (as `NavigationField.evaluate`), else (the field's tuple, the report
    /// dict, `g(q)`); the report's `compute_time` is the DSM's part.
    #[pyo3(signature = (field, q, dq, q_v, q_r))]
    #[allow(clippy::type_complexity)]
    fn evaluate_with_field<'py>(
        &self,
        py: Python<'py>,
        field: &Bound<'py, NavigationField>,
        q: &Bound<'py, PyAny>,
        dq: &Bound<'py, PyAny>,
        q_v: &Bound<'py, PyAny>,
        q_r: &Bound<'py, PyAny>,
    ) -> Result<Option<(FieldTuple<'py>, Bound<'py, PyDict>, Bound<'py, PyArray1<f64>>)>> {
        let mut field = field.try_borrow_mut().map_err(PyErr::from)?;
        if !Arc::ptr_eq(&field.robot().model, &self.model) {
            return Err(invalid("the navigation field is for another robot than the DSM"));
        }
        let input = self.inputs(q, dq, q_v)?;
        let [q, dq, q_v_copy] = self.split(&input);
        let run = self.runner();
        let done = field.evaluate_then(py, q_v, q_r, run.scene, |ws| {
            let start = Instant::now();
            let outcome = run.evaluate(q, dq, q_v_copy, Some(&ws.class_minima()), false)?;
            Ok((outcome, start.elapsed().as_secs_f64()))
        })?;
        let Some((outcome, elapsed)) = done else { return Ok(None) };
        let gravity = field.robot().gravity_at(py, q)?;
        Ok(Some((field.value_tuple(py), self.report_dict(py, &outcome, elapsed)?, gravity)))
    }

    /// The last recorded prediction: `t` (N+1,), `q`, `dq`, `tau` (N+1, nq).
    #[allow(clippy::type_complexity)]
    fn trajectory<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>) {
        // Copied out under the lock (taken GIL released, like every lock of the state).
        let tr: Trajectory = py.detach(|| lock(&self.state).dsm.trajectory().clone());
        let (rows, n) = (tr.t.len(), self.model.nq());
        (to_array1(py, &tr.t), to_array2(py, &tr.q, rows, n), to_array2(py, &tr.dq, rows, n), to_array2(py, &tr.tau, rows, n))
    }

    /// The lever arms `r_j` (m/rad) bounding robot-point speeds: `‖ṗ‖ ≤ Σ r_j |q̇_j|`.
    #[getter]
    fn lever<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        to_array1(py, &self.lever)
    }
}

/// What an evaluation reads besides the caller's arrays (all `Sync`: it runs with the GIL
/// released).
struct Runner<'a> {
    model: &'a Model,
    geometry: Option<&'a RobotGeometry>,
    scene: Option<&'a Scene>,
    state: &'a Mutex<State>,
}

impl Runner<'_> {
    /// The core's evaluation on a fresh copy of the scene; `clearance`: each distance
    /// class's smallest distance at `q_v`, if already known (`Dsm::evaluate_with_clearance`).
    fn evaluate(&self, q: &[f64], dq: &[f64], q_v: &[f64], clearance: Option<&PerClass<f64>>, record: bool) -> erg_core::Result<Outcome> {
        let mut state = lock(self.state);
        let State { dsm, snapshot } = &mut *state;
        if let Some(s) = self.scene {
            s.copy_into(snapshot);
        }
        let scene = self.scene.map(|_| &*snapshot);
        let report = match clearance {
            Some(c) => dsm.evaluate_with_clearance(self.model, self.geometry, scene, q, dq, q_v, c, record)?,
            None => dsm.evaluate(self.model, self.geometry, scene, q, dq, q_v, record)?,
        };
        let pair = report.limiting_pair().and_then(|k| dsm.distance_workspace()?.pairs().get(k).copied());
        Ok(Outcome { report, pair })
    }
}

/// The class names as Python strings, made once (the report is built every tick).
static CLASS_NAMES: PyOnceLock<[Py<PyString>; CLASSES.len()]> = PyOnceLock::new();

impl Dsm {
    /// The caller's q, dq, q_v copied (GIL held), in that order.
    fn inputs(&self, q: &Bound<'_, PyAny>, dq: &Bound<'_, PyAny>, q_v: &Bound<'_, PyAny>) -> Result<Lease<'_, Vec<f64>>> {
        let n = self.model.nq();
        let mut input = self.inputs.lease(|| vec![0.0; 3 * n]);
        for (k, (obj, name)) in [(q, "q"), (dq, "dq"), (q_v, "q_v")].into_iter().enumerate() {
            read_vector(obj, name, input.get_mut(k * n..(k + 1) * n).ok_or_else(|| invalid("input buffer too small"))?)?;
        }
        Ok(input)
    }

    /// `inputs` as q, dq, q_v.
    fn split<'a>(&self, input: &'a [f64]) -> [&'a [f64]; 3] {
        let n = self.model.nq();
        std::array::from_fn(|k| input.get(k * n..(k + 1) * n).unwrap_or(&[]))
    }

    fn runner(&self) -> Runner<'_> {
        Runner { model: &self.model, geometry: self.geometry.as_deref(), scene: self.scene.as_ref().map(|s| s.get()), state: &self.state }
    }

    fn report_dict<'py>(&self, py: Python<'py>, outcome: &Outcome, elapsed: f64) -> Result<Bound<'py, PyDict>> {
        let r = &outcome.report;
        let names = CLASS_NAMES.get_or_init(py, || CLASSES.map(|c| PyString::intern(py, c.name()).unbind()));
        let d = PyDict::new(py);
        d.set_item(intern!(py, "delta"), r.delta)?;
        let classes = PyDict::new(py);
        let samples = PyDict::new(py);
        for ((name, delta), sample) in names.iter().zip(r.class_delta).zip(r.class_sample) {
            classes.set_item(name.bind(py), delta)?;
            samples.set_item(name.bind(py), sample)?;
        }
        d.set_item(intern!(py, "classes"), classes)?;
        d.set_item(intern!(py, "samples"), samples)?;
        d.set_item(intern!(py, "limiting_class"), names.get(r.limiting.index()).map(|n| n.bind(py)))?;
        d.set_item(intern!(py, "limiting_sample"), r.limiting_sample())?;
        d.set_item(intern!(py, "limiting_pair"), self.pair_dict(py, outcome.pair)?)?;
        d.set_item(intern!(py, "energy_max"), r.energy_max)?;
        d.set_item(intern!(py, "energy_terminal"), r.energy_terminal)?;
        d.set_item(intern!(py, "horizon_samples"), r.samples)?;
        d.set_item(intern!(py, "compute_time"), elapsed)?;
        Ok(d)
    }

    /// A distance pair named for people: robot shape and link, obstacle id or other shape.
    fn pair_dict<'py>(&self, py: Python<'py>, pair: Option<Pair>) -> Result<Option<Bound<'py, PyDict>>> {
        let (Some(p), Some(g)) = (pair, self.geometry.as_ref()) else {
            return Ok(None);
        };
        let Some(shape) = g.shapes.get(p.shape) else { return Ok(None) };
        let d = PyDict::new(py);
        d.set_item("shape", &shape.name)?;
        d.set_item("link", &shape.link)?;
        match p.kind {
            PairKind::Obstacle { id, .. } => {
                d.set_item("kind", "obstacle")?;
                d.set_item("obstacle", id)?;
            }
            PairKind::SelfCollision { other } => {
                d.set_item("kind", "self")?;
                let other = g.shapes.get(other);
                d.set_item("other_shape", other.map(|s| &s.name))?;
                d.set_item("other_link", other.map(|s| &s.link))?;
            }
        }
        Ok(Some(d))
    }
}
