//! `erg._core.Robot`: the model, its workspace, and the rigid-body algorithms.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Arc;

use erg_core::algorithms as alg;
use erg_core::{Data, Model};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::arrays::{matrix, to_array1, to_array2, vector};
use crate::collision::{NearPairs, RobotCollision, RobotParts};
use crate::scene::Scene;
use crate::error::{invalid, Result};

/// A robot arm: a fixed kinematic and inertial model plus the workspace its
/// algorithms write into.
#[pyclass(module = "erg._core", name = "Robot")]
pub struct Robot {
    pub(crate) model: Arc<Model>,
    pub(crate) data: Data,
    pub(crate) srdf: Option<PathBuf>,
    pub(crate) collision: RobotCollision,
}

impl Robot {
    pub(crate) fn new(model: Model, srdf: Option<PathBuf>) -> Self {
        let data = Data::new(&model);
        Robot { model: Arc::new(model), data, srdf, collision: RobotCollision::default() }
    }

    fn parts(&mut self) -> RobotParts<'_> {
        RobotParts { model: &self.model, data: &mut self.data, srdf: self.srdf.as_deref(), collision: &mut self.collision }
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
    fn from_urdf(
        path: PathBuf,
        locked_joints: Option<HashMap<String, f64>>,
        ee_frame: Option<&str>,
        srdf: Option<PathBuf>,
        package_dirs: Option<Vec<PathBuf>>,
    ) -> Result<Self> {
        let mut locked: Vec<(String, f64)> = locked_joints.unwrap_or_default().into_iter().collect();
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
        self.model.frames[self.model.ee_frame].name.clone()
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
    fn gravity<'py>(&mut self, py: Python<'py>, q: &Bound<'py, PyAny>) -> Result<Bound<'py, PyArray1<f64>>> {
        let q = vector(q, "q", self.model.nq())?;
        Ok(to_array1(py, alg::gravity(&self.model, &mut self.data, q.as_slice())?))
    }

    /// Inverse dynamics M(q) q̈ + C(q, q̇) q̇ + g(q), (nq,).
    fn rnea<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        dq: &Bound<'py, PyAny>,
        ddq: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyArray1<f64>>> {
        let n = self.model.nq();
        let (q, dq, ddq) = (vector(q, "q", n)?, vector(dq, "dq", n)?, vector(ddq, "ddq", n)?);
        Ok(to_array1(py, alg::rnea(&self.model, &mut self.data, q.as_slice(), dq.as_slice(), ddq.as_slice())?))
    }

    /// Nonlinear effects C(q, q̇) q̇ + g(q), (nq,).
    fn nonlinear_effects<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        dq: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyArray1<f64>>> {
        let n = self.model.nq();
        let (q, dq) = (vector(q, "q", n)?, vector(dq, "dq", n)?);
        Ok(to_array1(py, alg::nonlinear_effects(&self.model, &mut self.data, q.as_slice(), dq.as_slice())?))
    }

    /// Joint-space mass matrix M(q), (nq, nq), full symmetric.
    fn mass_matrix<'py>(&mut self, py: Python<'py>, q: &Bound<'py, PyAny>) -> Result<Bound<'py, PyArray2<f64>>> {
        let n = self.model.nq();
        let q = vector(q, "q", n)?;
        Ok(to_array2(py, alg::mass_matrix(&self.model, &mut self.data, q.as_slice())?, n, n))
    }

    /// Forward dynamics q̈ = M⁻¹ (τ − C q̇ − g), (nq,).
    fn forward_dynamics<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        dq: &Bound<'py, PyAny>,
        tau: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyArray1<f64>>> {
        let n = self.model.nq();
        let (q, dq, tau) = (vector(q, "q", n)?, vector(dq, "dq", n)?, vector(tau, "tau", n)?);
        Ok(to_array1(py, alg::forward_dynamics(&self.model, &mut self.data, q.as_slice(), dq.as_slice(), tau.as_slice())?))
    }

    /// World pose (4, 4) of a link frame (default: the end-effector frame).
    #[pyo3(signature = (q, frame=None))]
    fn frame_placement<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        frame: Option<&str>,
    ) -> Result<Bound<'py, PyArray2<f64>>> {
        let f = self.frame(frame)?;
        let q = vector(q, "q", self.model.nq())?;
        alg::forward_kinematics(&self.model, &mut self.data, q.as_slice())?;
        let m = alg::frame_placement(&self.model, &self.data, f)?.to_homogeneous();
        Ok(to_array2(py, m.transpose().as_slice(), 4, 4))
    }

    /// Frame Jacobian (6, nq), world-aligned axes at the frame origin, rows [v; ω].
    #[pyo3(signature = (q, frame=None))]
    fn frame_jacobian<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        frame: Option<&str>,
    ) -> Result<Bound<'py, PyArray2<f64>>> {
        let f = self.frame(frame)?;
        let n = self.model.nq();
        let q = vector(q, "q", n)?;
        alg::forward_kinematics(&self.model, &mut self.data, q.as_slice())?;
        Ok(to_array2(py, alg::frame_jacobian(&self.model, &mut self.data, f)?, 6, n))
    }

    /// A new Robot carrying a rigid payload on the end-effector link.
    ///
    /// `com` is in the end-effector frame, `inertia` (3, 3) about the payload's centre
    /// of mass in end-effector axes.
    #[pyo3(signature = (mass, com, inertia=None))]
    fn with_payload(&self, mass: f64, com: &Bound<'_, PyAny>, inertia: Option<&Bound<'_, PyAny>>) -> Result<Self> {
        let com = vector(com, "com", 3)?;
        let com: [f64; 3] = com.as_slice().try_into().map_err(|_| invalid("com must have 3 entries"))?;
        let mut i = [0.0; 9];
        if let Some(obj) = inertia {
            i.copy_from_slice(matrix(obj, "inertia", 3, 3)?.as_slice());
        }
        Ok(Robot::new(self.model.with_payload(mass, com, i)?, self.srdf.clone()))
    }

    fn __repr__(&self) -> String {
        format!("Robot('{}', nq={}, ee_frame='{}')", self.model.name, self.model.nq(), self.ee_frame())
    }

    // ---- Collision geometry and distances (rust/erg-py/src/collision.rs) ----------

    /// Every robot–obstacle pair (walls included) and every self pair at `q`, as a dict
    /// of arrays over the P pairs: `kind` (0 obstacle, 1 self), `shape` (robot shape
    /// index), `link` (its link names), `other` (obstacle id, or the other shape's
    /// index), `distance` (P,) signed, `point_robot`, `point_other`, `normal` (P, 3)
    /// (unit, from the other object towards the robot shape) and `gradient` (P, nq).
    #[pyo3(signature = (q, scene=None))]
    fn distances<'py>(&mut self, py: Python<'py>, q: &Bound<'py, PyAny>, scene: Option<PyRef<'py, Scene>>) -> Result<Bound<'py, PyDict>> {
        self.parts().distances(py, q, scene.as_deref().map(|s| &s.inner))
    }

    /// The pairs closer than their class's influence margin, for the navigation field:
    /// `(cls, distance, gradient, min_distance)` with `cls` (m,) the class codes (0
    /// obstacles, 1 humans, 2 self), `distance` (m,) the signed distances (each below
    /// `zeta[cls]`), `gradient` (m, nq) their joint-space gradients (as in
    /// `distances`), and `min_distance` the smallest signed distance over every pair
    /// (`inf` if none). `zeta` (3,): the influence margins of the three classes, m.
    #[pyo3(signature = (q, scene, zeta))]
    fn near_pairs<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        scene: Option<PyRef<'py, Scene>>,
        zeta: &Bound<'py, PyAny>,
    ) -> Result<NearPairs<'py>> {
        self.parts().near_pairs(py, q, scene.as_deref().map(|s| &s.inner), zeta)
    }

    /// The smallest signed distance over the robot–obstacle pairs (walls included);
    /// `inf` for an empty scene.
    fn min_distance(&mut self, py: Python<'_>, q: &Bound<'_, PyAny>, scene: PyRef<'_, Scene>) -> Result<f64> {
        let m = self.parts().minima(py, q, Some(&scene.inner))?;
        Ok(m.obstacles.min(m.humans))
    }

    /// The smallest signed distance over the self-collision pairs.
    fn min_self_distance(&mut self, py: Python<'_>, q: &Bound<'_, PyAny>) -> Result<f64> {
        Ok(self.parts().minima(py, q, None)?.self_collision)
    }

    /// Collision shape names, `"{link}/{k}"`.
    #[getter]
    fn shape_names(&mut self) -> Result<Vec<String>> {
        Ok(self.parts().geometry()?.shapes.iter().map(|s| s.name.clone()).collect())
    }

    /// The URDF link of each collision shape.
    #[getter]
    fn shape_links(&mut self) -> Result<Vec<String>> {
        Ok(self.parts().geometry()?.shapes.iter().map(|s| s.link.clone()).collect())
    }

    /// The collision shapes as dicts: name, link, frame (local coordinates are in that
    /// link's frame), kind, radius, and p0/p1 (sphere, capsule, cylinder) or
    /// pose/half_extents (box).
    #[getter]
    fn shapes<'py>(&mut self, py: Python<'py>) -> Result<Bound<'py, PyList>> {
        self.parts().shapes(py)
    }

    /// Self-collision pairs `(a, b)` of shape indices.
    #[getter]
    fn self_pairs(&mut self) -> Result<Vec<(usize, usize)>> {
        Ok(self.parts().geometry()?.self_pairs.clone())
    }
}
