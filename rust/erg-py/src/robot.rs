//! `erg._core.Robot`: the model, its workspace, and the rigid-body algorithms.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::{Arc, OnceLock};

use erg_core::algorithms as alg;
use erg_core::geometry::{DistanceWorkspace, RobotGeometry};
use erg_core::Model;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::arrays::{array, read_matrix, real, to_array1, to_array2};
use crate::collision::{shapes, NearPairs, Workspace};
use crate::error::Result;
use crate::pool::{Lease, Pool};
use crate::scene::Scene;

/// A robot arm: a fixed kinematic and inertial model, its collision geometry, and the
/// workspaces its algorithms write into.
///
/// Threads: a Robot may be used from several threads at once. The model and geometry
/// are shared read-only; each call takes a workspace of its own from the robot's pool
/// (a new one only if every other is in use by a concurrent call), so concurrent calls
/// neither wait for each other nor raise.
#[pyclass(module = "erg._core", name = "Robot", frozen)]
pub struct Robot {
    pub(crate) model: Arc<Model>,
    pub(crate) srdf: Option<PathBuf>,
    geometry: OnceLock<Arc<RobotGeometry>>,
    workspaces: Pool<Workspace>,
}

impl Robot {
    pub(crate) fn new(model: Model, srdf: Option<PathBuf>) -> Self {
        Robot { model: Arc::new(model), srdf, geometry: OnceLock::new(), workspaces: Pool::default() }
    }

    fn workspace(&self) -> Lease<'_, Workspace> {
        self.workspaces.lease(|| Workspace::new(&self.model))
    }

    /// The collision geometry, built on first use (an error, e.g. mesh collisions, is
    /// not kept: the next call tries again and fails the same way).
    pub(crate) fn geometry(&self) -> Result<&Arc<RobotGeometry>> {
        if let Some(g) = self.geometry.get() {
            return Ok(g);
        }
        let g = Arc::new(RobotGeometry::new(&self.model, self.srdf.as_deref())?);
        // Two threads may build it at once: the first one stored is kept.
        Ok(self.geometry.get_or_init(|| g))
    }

    /// Every pair's distance and gradient at `q` in `scene`, then `f` on them, GIL
    /// released (see [`Workspace::with_distances`]).
    pub(crate) fn with_distances<T: Send>(
        &self,
        py: Python<'_>,
        q: &Bound<'_, PyAny>,
        scene: Option<&Scene>,
        f: impl FnOnce(&DistanceWorkspace) -> erg_core::Result<T> + Send,
    ) -> Result<T> {
        let g = self.geometry()?;
        self.workspace().with_distances(py, &self.model, g, q, scene, f)
    }

    /// g(q) as `gravity` returns it, from a `q` already copied (nq entries).
    pub(crate) fn gravity_at<'py>(&self, py: Python<'py>, q: &[f64]) -> Result<Bound<'py, PyArray1<f64>>> {
        let mut ws = self.workspace();
        let (data, []) = ws.args(self.model.nq(), [])?;
        Ok(to_array1(py, alg::gravity(&self.model, data, q)?))
    }

    fn frame(&self, frame: Option<&str>) -> Result<usize> {
        Ok(match frame {
            Some(name) => self.model.frame_index(name)?,
            None => self.model.ee_frame,
        })
    }

    fn joint_vector(&self, f: impl Fn(&erg_core::model::Joint) -> f64) -> Vec<f64> {
        self.model.joints.iter().map(f).collect()
    }
}

#[pymethods]
impl Robot {
    /// Builds a robot from a URDF file.
    #[staticmethod]
    #[pyo3(signature = (path, locked_joints=None, ee_frame=None, srdf=None, package_dirs=None))]
    fn from_urdf<'py>(
        path: PathBuf,
        locked_joints: Option<HashMap<String, Bound<'py, PyAny>>>,
        ee_frame: Option<&str>,
        srdf: Option<PathBuf>,
        package_dirs: Option<Vec<PathBuf>>,
    ) -> Result<Self> {
        let mut locked = Vec::new();
        for (name, value) in locked_joints.unwrap_or_default() {
            let value = real(&value, &format!("locked_joints['{name}']"))?;
            locked.push((name, value));
        }
        locked.sort_by(|a, b| a.0.cmp(&b.0));
        let model = Model::from_urdf_file(&path, &locked, ee_frame, &package_dirs.unwrap_or_default())?;
        if let Some(s) = &srdf {
            if !s.is_file() {
                return Err(erg_core::ErgError::Io(format!("cannot read SRDF '{}'", s.display())).into());
            }
        }
        Ok(Robot::new(model, srdf))
    }

    /// Number of actuated joints.
    #[getter]
    fn nq(&self) -> usize {
        self.model.nq()
    }

    /// The URDF robot name.
    #[getter]
    fn name(&self) -> &str {
        &self.model.name
    }

    /// Actuated joint names, in configuration order.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.model.joints.iter().map(|j| j.name.clone()).collect()
    }

    /// Every link frame name.
    #[getter]
    fn frame_names(&self) -> Vec<String> {
        self.model.frames.iter().map(|f| f.name.clone()).collect()
    }

    /// The end-effector frame name.
    #[getter]
    fn ee_frame(&self) -> String {
        self.model.frames.get(self.model.ee_frame).map_or_else(String::new, |f| f.name.clone())
    }

    /// Lower joint limits (rad or m), (nq,).
    #[getter]
    fn q_min<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        to_array1(py, &self.joint_vector(|j| j.q_min))
    }

    /// Upper joint limits (rad or m), (nq,).
    #[getter]
    fn q_max<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        to_array1(py, &self.joint_vector(|j| j.q_max))
    }

    /// Joint speed limits (rad/s or m/s), (nq,).
    #[getter]
    fn dq_max<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        to_array1(py, &self.joint_vector(|j| j.dq_max))
    }

    /// Joint effort limits (N·m or N), (nq,); the lower limits are their negatives.
    #[getter]
    fn tau_max<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        to_array1(py, &self.joint_vector(|j| j.tau_max))
    }

    /// Lower effort limits, `-tau_max`, (nq,).
    #[getter]
    fn tau_min<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        to_array1(py, &self.joint_vector(|j| -j.tau_max))
    }

    /// Total mass of the moving bodies (kg).
    #[getter]
    fn mass(&self) -> f64 {
        self.model.inertias.iter().map(|i| i.mass).sum()
    }

    /// The SRDF path given at construction, if any.
    #[getter]
    fn srdf(&self) -> Option<PathBuf> {
        self.srdf.clone()
    }

    /// Gravity torques g(q), (nq,).
    fn gravity<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> Result<Bound<'py, PyArray1<f64>>> {
        let mut ws = self.workspace();
        let (data, [q]) = ws.args(self.model.nq(), [(q, "q")])?;
        Ok(to_array1(py, alg::gravity(&self.model, data, q)?))
    }

    /// Inverse dynamics M(q) q̈ + C(q, q̇) q̇ + g(q), (nq,).
    fn rnea<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        dq: &Bound<'py, PyAny>,
        ddq: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyArray1<f64>>> {
        let mut ws = self.workspace();
        let (data, [q, dq, ddq]) = ws.args(self.model.nq(), [(q, "q"), (dq, "dq"), (ddq, "ddq")])?;
        Ok(to_array1(py, alg::rnea(&self.model, data, q, dq, ddq)?))
    }

    /// Nonlinear effects C(q, q̇) q̇ + g(q), (nq,).
    fn nonlinear_effects<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        dq: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyArray1<f64>>> {
        let mut ws = self.workspace();
        let (data, [q, dq]) = ws.args(self.model.nq(), [(q, "q"), (dq, "dq")])?;
        Ok(to_array1(py, alg::nonlinear_effects(&self.model, data, q, dq)?))
    }

    /// Joint-space mass matrix M(q), (nq, nq), full symmetric.
    fn mass_matrix<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> Result<Bound<'py, PyArray2<f64>>> {
        let n = self.model.nq();
        let mut ws = self.workspace();
        let (data, [q]) = ws.args(n, [(q, "q")])?;
        Ok(to_array2(py, alg::mass_matrix(&self.model, data, q)?, n, n))
    }

    /// Forward dynamics q̈ = M⁻¹ (τ − C q̇ − g), (nq,).
    fn forward_dynamics<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        dq: &Bound<'py, PyAny>,
        tau: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyArray1<f64>>> {
        let mut ws = self.workspace();
        let (data, [q, dq, tau]) = ws.args(self.model.nq(), [(q, "q"), (dq, "dq"), (tau, "tau")])?;
        Ok(to_array1(py, alg::forward_dynamics(&self.model, data, q, dq, tau)?))
    }

    /// World pose (4, 4) of a link frame (default: the end-effector frame).
    #[pyo3(signature = (q, frame=None))]
    fn frame_placement<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        frame: Option<&str>,
    ) -> Result<Bound<'py, PyArray2<f64>>> {
        let f = self.frame(frame)?;
        let mut ws = self.workspace();
        let (data, [q]) = ws.args(self.model.nq(), [(q, "q")])?;
        alg::forward_kinematics(&self.model, data, q)?;
        let m = alg::frame_placement(&self.model, data, f)?.to_homogeneous();
        Ok(to_array2(py, m.transpose().as_slice(), 4, 4))
    }

    /// Frame Jacobian (6, nq), world-aligned axes at the frame origin, rows [v; ω].
    #[pyo3(signature = (q, frame=None))]
    fn frame_jacobian<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        frame: Option<&str>,
    ) -> Result<Bound<'py, PyArray2<f64>>> {
        let f = self.frame(frame)?;
        let n = self.model.nq();
        let mut ws = self.workspace();
        let (data, [q]) = ws.args(n, [(q, "q")])?;
        alg::forward_kinematics(&self.model, data, q)?;
        Ok(to_array2(py, alg::frame_jacobian(&self.model, data, f)?, 6, n))
    }

    /// A new Robot carrying a rigid payload on the end-effector link.
    ///
    /// `com` is in the end-effector frame, `inertia` (3, 3) about the payload's centre
    /// of mass in end-effector axes.
    #[pyo3(signature = (mass, com, inertia=None))]
    fn with_payload(&self, mass: &Bound<'_, PyAny>, com: &Bound<'_, PyAny>, inertia: Option<&Bound<'_, PyAny>>) -> Result<Self> {
        let mass = real(mass, "mass")?;
        let com = array::<3>(com, "com")?;
        let mut i = [0.0; 9];
        if let Some(obj) = inertia {
            read_matrix(obj, "inertia", 3, &mut i)?;
        }
        Ok(Robot::new(self.model.with_payload(mass, com, i)?, self.srdf.clone()))
    }

    fn __repr__(&self) -> String {
        format!("Robot('{}', nq={}, ee_frame='{}')", self.model.name, self.model.nq(), self.ee_frame())
    }

    // ---- Collision geometry and distances (rust/erg-py/src/collision.rs) ----------

    /// Every robot–obstacle pair (walls included) and every self pair at `q`, as a dict
    /// of arrays over the P pairs: `kind` (the pair class, as in `near_pairs`: an index
    /// in `PAIR_CLASSES`, 0 obstacles, 1 humans, 2 self), `shape` (robot shape
    /// index), `link` (its link names), `other` (obstacle id, or the other shape's
    /// index), `distance` (P,) signed, `point_robot`, `point_other`, `normal` (P, 3)
    /// (unit, from the other object towards the robot shape) and `gradient` (P, nq).
    /// The scene is copied when the call starts.
    #[pyo3(signature = (q, scene=None))]
    fn distances<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>, scene: Option<&Scene>) -> Result<Bound<'py, PyDict>> {
        let g = self.geometry()?;
        self.workspace().distances(py, &self.model, g, q, scene)
    }

    /// The pairs closer than their class's influence margin, for the navigation field:
    /// `(cls, distance, gradient, min_distance)` with `cls` (m,) the class codes
    /// (indices in `PAIR_CLASSES`: 0 obstacles, 1 humans, 2 self), `distance` (m,) the
    /// signed distances (each below `zeta[cls]`), `gradient` (m, nq) their joint-space
    /// gradients (as in `distances`), and `min_distance` the smallest signed distance
    /// over every pair (`inf` if none). `zeta` (3,): the influence margins of the three
    /// classes, m. The scene is copied when the call starts.
    #[pyo3(signature = (q, scene, zeta))]
    fn near_pairs<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        scene: Option<&Scene>,
        zeta: &Bound<'py, PyAny>,
    ) -> Result<NearPairs<'py>> {
        let g = self.geometry()?;
        self.workspace().near_pairs(py, &self.model, g, q, scene, zeta)
    }

    /// The smallest signed distance over the robot–obstacle pairs (walls included);
    /// `inf` for an empty scene.
    fn min_distance(&self, py: Python<'_>, q: &Bound<'_, PyAny>, scene: &Scene) -> Result<f64> {
        let g = self.geometry()?;
        let m = self.workspace().minima(py, &self.model, g, q, Some(scene))?;
        Ok(m.obstacles.min(m.humans))
    }

    /// The smallest signed distance over the self-collision pairs.
    fn min_self_distance(&self, py: Python<'_>, q: &Bound<'_, PyAny>) -> Result<f64> {
        let g = self.geometry()?;
        Ok(self.workspace().minima(py, &self.model, g, q, None)?.self_collision)
    }

    /// Collision shape names, `"{link}/{k}"`.
    #[getter]
    fn shape_names(&self) -> Result<Vec<String>> {
        Ok(self.geometry()?.shapes.iter().map(|s| s.name.clone()).collect())
    }

    /// The URDF link of each collision shape.
    #[getter]
    fn shape_links(&self) -> Result<Vec<String>> {
        Ok(self.geometry()?.shapes.iter().map(|s| s.link.clone()).collect())
    }

    /// The collision shapes as dicts: name, link, frame (local coordinates are in that
    /// link's frame), kind, radius, and p0/p1 (sphere, capsule, cylinder) or
    /// pose/half_extents (box).
    #[getter]
    fn shapes<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyList>> {
        shapes(py, &self.model, self.geometry()?)
    }

    /// Self-collision pairs `(a, b)` of shape indices.
    #[getter]
    fn self_pairs(&self) -> Result<Vec<(usize, usize)>> {
        Ok(self.geometry()?.self_pairs.clone())
    }
}
