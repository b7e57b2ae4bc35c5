//! `erg._core.Planner`: joint-space paths with clearance, planned with the GIL released
//! (so a background thread can plan while the control loop runs).

use std::sync::Arc;

use erg_core::geometry::{PerClass, RobotGeometry, Scene as CoreScene};
use erg_core::plan::{plan, PlannerSettings};
use erg_core::Model;
use pyo3::prelude::*;
use pyo3::types::{PyAny, PyDict};

use crate::arrays::{to_array1, to_array2, vector};
use crate::error::Result;
use crate::robot::Robot;
use crate::scene::Scene;

/// A planner for one robot in one scene (read when each plan starts).
#[pyclass(module = "erg._core", name = "Planner", frozen)]
pub struct Planner {
    model: Arc<Model>,
    geometry: RobotGeometry,
    scene: Option<Py<Scene>>,
}

#[pymethods]
impl Planner {
    #[new]
    #[pyo3(signature = (robot, scene=None))]
    fn new(robot: &Robot, scene: Option<Py<Scene>>) -> Result<Self> {
        let model = robot.model.clone();
        let geometry = RobotGeometry::new(&model, robot.srdf.as_deref())?;
        Ok(Planner { model, geometry, scene })
    }

    /// A path from `q_start` to `q_goal` (see `erg_core::plan::plan`), as a dict:
    /// `status`, `path` (k, nq), `clearance` (k,), `samples`, `nodes`, `checks`, `time`.
    /// The scene is copied when the call starts; the GIL is released while planning.
    #[pyo3(signature = (q_start, q_goal, *, delta=(0.01, 0.05, 0.005), delta_q=0.05, clearance=0.03, step=0.5, time_budget=1.0, max_samples=20_000, shortcut_attempts=200, seed=0))]
    #[allow(clippy::too_many_arguments)]
    fn plan<'py>(
        &self,
        py: Python<'py>,
        q_start: &Bound<'py, PyAny>,
        q_goal: &Bound<'py, PyAny>,
        delta: (f64, f64, f64),
        delta_q: f64,
        clearance: f64,
        step: f64,
        time_budget: f64,
        max_samples: usize,
        shortcut_attempts: usize,
        seed: u64,
    ) -> Result<Bound<'py, PyDict>> {
        let n = self.model.nq();
        let start = vector(q_start, "q_start", n)?.as_slice().to_vec();
        let goal = vector(q_goal, "q_goal", n)?.as_slice().to_vec();
        let settings = PlannerSettings {
            delta: PerClass { obstacles: delta.0, humans: delta.1, self_collision: delta.2 },
            delta_q,
            clearance,
            step,
            time_budget,
            max_samples,
            shortcut_attempts,
            seed,
        };
        let mut scene = CoreScene::new();
        if let Some(s) = &self.scene {
            s.get().copy_into(&mut scene);
        }
        let (model, geometry) = (&*self.model, &self.geometry);
        let p = py.detach(|| plan(model, geometry, &scene, &start, &goal, &settings))?;
        let d = PyDict::new(py);
        d.set_item("status", p.status.name())?;
        let flat: Vec<f64> = p.path.iter().flatten().copied().collect();
        d.set_item("path", to_array2(py, &flat, p.path.len(), n))?;
        d.set_item("clearance", to_array1(py, &p.clearance))?;
        d.set_item("samples", p.samples)?;
        d.set_item("nodes", p.nodes)?;
        d.set_item("checks", p.checks)?;
        d.set_item("time", p.time)?;
        Ok(d)
    }
}
