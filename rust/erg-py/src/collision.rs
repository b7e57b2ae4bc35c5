//! The geometry side of `erg._core.Robot`: shapes, self pairs and distances.
//!
//! The robot's collision geometry is built on first use, so that a robot whose URDF
//! has mesh collisions still loads for dynamics; distance calls then raise ValueError.

use std::path::Path;

use erg_core::algorithms::forward_kinematics;
use erg_core::geometry::{
    distances, min_distances, Core, DistanceWorkspace, PairKind, PerClass, RobotGeometry, Scene as CoreScene,
};
use erg_core::{Data, Model};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::arrays::{to_array1, to_array2, vector};
use crate::error::Result;

/// The lazily built geometry of one robot and its distance workspace.
#[derive(Default)]
pub struct RobotCollision {
    built: Option<(RobotGeometry, DistanceWorkspace)>,
    /// Stands in for `scene=None` (self pairs only).
    empty: CoreScene,
}

/// What `near_pairs` returns: class codes (m,), distances (m,), gradients (m, nq), and
/// the smallest distance over all pairs.
pub type NearPairs<'py> = (Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>, f64);

/// The model, workspace and SRDF of a robot, borrowed together with its collision state.
pub struct RobotParts<'a> {
    pub model: &'a Model,
    pub data: &'a mut Data,
    pub srdf: Option<&'a Path>,
    pub collision: &'a mut RobotCollision,
}

impl RobotParts<'_> {
    fn built(&mut self) -> Result<(&RobotGeometry, &mut DistanceWorkspace)> {
        if self.collision.built.is_none() {
            let g = RobotGeometry::new(self.model, self.srdf)?;
            let ws = DistanceWorkspace::new(self.model, &g);
            self.collision.built = Some((g, ws));
        }
        let (g, ws) = self.collision.built.as_mut().expect("built above");
        Ok((g, ws))
    }

    /// The robot's geometry (built on first use).
    pub fn geometry(&mut self) -> Result<&RobotGeometry> {
        Ok(self.built()?.0)
    }

    /// Runs forward kinematics at `q` and `f` on the geometry, GIL released.
    fn with_kinematics<T: Send>(
        &mut self,
        py: Python<'_>,
        q: &Bound<'_, PyAny>,
        scene: Option<&CoreScene>,
        f: impl FnOnce(&Model, &Data, &RobotGeometry, &CoreScene, &mut DistanceWorkspace) -> erg_core::Result<T> + Send,
    ) -> Result<T> {
        let q = vector(q, "q", self.model.nq())?;
        let q = q.as_slice();
        self.built()?;
        let model = self.model;
        let data = &mut *self.data;
        let collision = &mut *self.collision;
        let scene = scene.unwrap_or(&collision.empty);
        let (g, ws) = collision.built.as_mut().expect("built above");
        Ok(py.detach(|| {
            forward_kinematics(model, data, q)?;
            f(model, data, g, scene, ws)
        })?)
    }

    /// `robot.distances(q, scene)`: every pair, as a dict of numpy arrays.
    pub fn distances<'py>(&mut self, py: Python<'py>, q: &Bound<'py, PyAny>, scene: Option<&CoreScene>) -> Result<Bound<'py, PyDict>> {
        self.with_kinematics(py, q, scene, distances)?;
        let nq = self.model.nq();
        let (g, ws) = self.built()?;
        let pairs = ws.pairs();
        let res = ws.results();
        let flat = |f: &dyn Fn(usize) -> [f64; 3]| (0..res.len()).flat_map(f).collect::<Vec<f64>>();
        let out = PyDict::new(py);
        let kind: Vec<i64> = pairs.iter().map(|p| i64::from(matches!(p.kind, PairKind::SelfCollision { .. }))).collect();
        let other: Vec<i64> = pairs
            .iter()
            .map(|p| match p.kind {
                PairKind::Obstacle { id, .. } => id as i64,
                PairKind::SelfCollision { other } => other as i64,
            })
            .collect();
        out.set_item("kind", PyArray1::from_vec(py, kind))?;
        out.set_item("shape", PyArray1::from_vec(py, pairs.iter().map(|p| p.shape as i64).collect()))?;
        out.set_item("link", pairs.iter().map(|p| g.shapes[p.shape].link.clone()).collect::<Vec<_>>())?;
        out.set_item("other", PyArray1::from_vec(py, other))?;
        out.set_item("distance", to_array1(py, &res.iter().map(|r| r.distance).collect::<Vec<_>>()))?;
        out.set_item("point_robot", to_array2(py, &flat(&|k| res[k].point_a.into()), res.len(), 3))?;
        out.set_item("point_other", to_array2(py, &flat(&|k| res[k].point_b.into()), res.len(), 3))?;
        out.set_item("normal", to_array2(py, &flat(&|k| res[k].normal.into()), res.len(), 3))?;
        let gradient: Vec<f64> = (0..res.len()).flat_map(|k| ws.gradient(k).iter().copied()).collect();
        out.set_item("gradient", to_array2(py, &gradient, res.len(), nq))?;
        Ok(out)
    }

    /// `robot.near_pairs(q, scene, zeta)`: the pairs closer than their class's influence
    /// margin, for the navigation field: class codes (0 obstacles, 1 humans, 2 self),
    /// signed distances, gradients (m, nq), and the smallest distance over all pairs.
    pub fn near_pairs<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        scene: Option<&CoreScene>,
        zeta: &Bound<'py, PyAny>,
    ) -> Result<NearPairs<'py>> {
        let zeta = vector(zeta, "zeta", 3)?;
        let zeta = zeta.as_slice();
        self.with_kinematics(py, q, scene, distances)?;
        let nq = self.model.nq();
        let (_, ws) = self.built()?;
        let (mut class, mut distance, mut gradient) = (Vec::new(), Vec::new(), Vec::new());
        let mut min = f64::INFINITY;
        for (k, (p, r)) in ws.pairs().iter().zip(ws.results()).enumerate() {
            min = min.min(r.distance);
            let c = p.kind.class();
            if r.distance < zeta[c] {
                class.push(c as i64);
                distance.push(r.distance);
                gradient.extend_from_slice(ws.gradient(k));
            }
        }
        let m = class.len();
        Ok((PyArray1::from_vec(py, class), PyArray1::from_vec(py, distance), to_array2(py, &gradient, m, nq), min))
    }

    /// Per-class minima of the signed distance at `q` (exact: no cutoff).
    pub fn minima(&mut self, py: Python<'_>, q: &Bound<'_, PyAny>, scene: Option<&CoreScene>) -> Result<PerClass<f64>> {
        let inf = PerClass { obstacles: f64::INFINITY, humans: f64::INFINITY, self_collision: f64::INFINITY };
        let m = self.with_kinematics(py, q, scene, |m, d, g, s, ws| min_distances(m, d, g, s, ws, 0.0, &inf))?;
        Ok(PerClass { obstacles: m.obstacles.value, humans: m.humans.value, self_collision: m.self_collision.value })
    }

    /// The shapes as dicts (for plots): name, link, frame (the body frame the local
    /// coordinates are in), kind, radius and the kind's parameters.
    pub fn shapes<'py>(&mut self, py: Python<'py>) -> Result<Bound<'py, PyList>> {
        let model = self.model;
        let g = self.geometry()?;
        let list = PyList::empty(py);
        for s in &g.shapes {
            let d = PyDict::new(py);
            d.set_item("name", &s.name)?;
            d.set_item("link", &s.link)?;
            d.set_item("frame", body_frame(model, s.body))?;
            d.set_item("radius", s.local.radius)?;
            match &s.local.core {
                Core::Segment(seg) => {
                    let sphere = seg.a == seg.b;
                    d.set_item("kind", if sphere { "sphere" } else { "capsule" })?;
                    d.set_item("p0", to_array1(py, seg.a.coords.as_slice()))?;
                    d.set_item("p1", to_array1(py, seg.b.coords.as_slice()))?;
                }
                Core::Box(iso, c) => {
                    d.set_item("kind", "box")?;
                    d.set_item("pose", to_array2(py, iso.to_homogeneous().transpose().as_slice(), 4, 4))?;
                    d.set_item("half_extents", to_array1(py, c.half_extents.as_slice()))?;
                }
                Core::Cylinder(iso, c) => {
                    d.set_item("kind", "cylinder")?;
                    d.set_item("radius", c.radius)?;
                    let axis = iso * nalgebra::Point3::new(0.0, c.half_height, 0.0);
                    let base = iso * nalgebra::Point3::new(0.0, -c.half_height, 0.0);
                    d.set_item("p0", to_array1(py, base.coords.as_slice()))?;
                    d.set_item("p1", to_array1(py, axis.coords.as_slice()))?;
                }
            }
            list.append(d)?;
        }
        Ok(list)
    }
}

/// The link whose frame is the frame of `body` (the base: the root link).
fn body_frame(model: &Model, body: Option<usize>) -> String {
    model
        .frames
        .iter()
        .find(|f| f.body == body && f.placement == erg_core::spatial::Pose::identity())
        .map_or_else(String::new, |f| f.name.clone())
}
