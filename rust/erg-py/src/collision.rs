//! The workspace of one `erg._core.Robot` call, and the geometry side of the Robot:
//! shapes, self pairs and distances.
//!
//! The robot's collision geometry is built on first use, so that a robot whose URDF
//! has mesh collisions still loads for dynamics; distance calls then raise ValueError.

use erg_core::algorithms::forward_kinematics;
use erg_core::geometry::{
    distances, min_distances, Core, DistanceWorkspace, PerClass, RobotGeometry, Scene as CoreScene, PAIR_CLASSES,
};
use erg_core::{Data, Model};
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::arrays::{read_vector, to_array1, to_array2};
use crate::error::{invalid, Result};
use crate::scene::Scene;

/// What one Robot call computes in: the kinematic and dynamic workspace, copies of the
/// caller's arrays and of the scene, and the distance workspace. Leased from the
/// Robot's pool for the duration of a call (crate::pool).
pub struct Workspace {
    data: Data,
    /// The caller's arrays (up to three of nq entries), copied before the core runs.
    input: Vec<f64>,
    distances: Option<DistanceWorkspace>,
    /// The scene of the current call, copied from the caller's.
    snapshot: CoreScene,
    /// Stands in for `scene=None` (self pairs only).
    empty: CoreScene,
    /// The pairs of the last `near_pairs` within their margin (indices; kept for their
    /// capacity, so that no call allocates).
    near: Vec<usize>,
}

/// What `near_pairs` returns: class codes (m,), distances (m,), gradients (m, nq), and
/// the smallest distance over all pairs.
pub type NearPairs<'py> = (Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>, f64);

impl Workspace {
    pub fn new(model: &Model) -> Self {
        Workspace {
            data: Data::new(model),
            input: vec![0.0; 3 * model.nq()],
            distances: None,
            snapshot: CoreScene::new(),
            empty: CoreScene::new(),
            near: Vec::new(),
        }
    }

    /// Copies the arrays `args` (nq entries each) into the workspace; returns the
    /// workspace's data and the copies, in order.
    pub fn args<const K: usize>(&mut self, n: usize, args: [(&Bound<'_, PyAny>, &str); K]) -> Result<(&mut Data, [&[f64]; K])> {
        for (k, (obj, name)) in args.into_iter().enumerate() {
            let slot = self.input.get_mut(k * n..(k + 1) * n).ok_or_else(|| invalid("too many arguments for the workspace"))?;
            read_vector(obj, name, slot)?;
        }
        let input = &self.input;
        Ok((&mut self.data, std::array::from_fn(|k| input.get(k * n..(k + 1) * n).unwrap_or(&[]))))
    }

    /// Forward kinematics at `q`, then `f` on the geometry and a copy of `scene` (taken
    /// now: a change made by another thread during the call is not seen), GIL released.
    fn with_kinematics<T: Send>(
        &mut self,
        py: Python<'_>,
        model: &Model,
        geometry: &RobotGeometry,
        q: &Bound<'_, PyAny>,
        scene: Option<&Scene>,
        f: impl FnOnce(&Model, &Data, &RobotGeometry, &CoreScene, &mut DistanceWorkspace) -> erg_core::Result<T> + Send,
    ) -> Result<T> {
        let n = model.nq();
        self.args(n, [(q, "q")])?;
        if let Some(s) = scene {
            s.copy_into(&mut self.snapshot);
        }
        let Workspace { data, input, distances, snapshot, empty, .. } = self;
        let scene = if scene.is_some() { &*snapshot } else { &*empty };
        let ws = distances.get_or_insert_with(|| DistanceWorkspace::new(model, geometry));
        let q = input.get(..n).unwrap_or(&[]);
        Ok(py.detach(|| {
            forward_kinematics(model, data, q)?;
            f(model, data, geometry, scene, ws)
        })?)
    }

    /// Every pair's distance and gradient at `q` (in a copy of `scene`), then `f` on
    /// them, GIL released (the navigation field's evaluation).
    pub fn with_distances<T: Send>(
        &mut self,
        py: Python<'_>,
        model: &Model,
        g: &RobotGeometry,
        q: &Bound<'_, PyAny>,
        scene: Option<&Scene>,
        f: impl FnOnce(&DistanceWorkspace) -> erg_core::Result<T> + Send,
    ) -> Result<T> {
        self.with_kinematics(py, model, g, q, scene, |m, d, g, s, ws| {
            distances(m, d, g, s, ws)?;
            f(ws)
        })
    }

    /// `robot.distances(q, scene)`: every pair, as a dict of numpy arrays.
    pub fn distances<'py>(
        &mut self,
        py: Python<'py>,
        model: &Model,
        g: &RobotGeometry,
        q: &Bound<'py, PyAny>,
        scene: Option<&Scene>,
    ) -> Result<Bound<'py, PyDict>> {
        self.with_kinematics(py, model, g, q, scene, distances)?;
        let nq = model.nq();
        let Some(ws) = self.distances.as_ref() else { return Err(invalid("distance workspace missing")) };
        let pairs = ws.pairs();
        let res = ws.results();
        let flat = |f: &dyn Fn(usize) -> [f64; 3]| (0..res.len()).flat_map(f).collect::<Vec<f64>>();
        let out = PyDict::new(py);
        let other: Vec<i64> = pairs
            .iter()
            .map(|p| match p.kind {
                erg_core::geometry::PairKind::Obstacle { id, .. } => id as i64,
                erg_core::geometry::PairKind::SelfCollision { other } => other as i64,
            })
            .collect();
        out.set_item("kind", PyArray1::from_vec(py, pairs.iter().map(|p| p.kind.class() as i64).collect()))?;
        out.set_item("shape", PyArray1::from_vec(py, pairs.iter().map(|p| p.shape as i64).collect()))?;
        out.set_item("link", pairs.iter().map(|p| g.shapes.get(p.shape).map_or("", |s| &s.link)).collect::<Vec<_>>())?;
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
    /// margin, for the navigation field. Written straight into the returned arrays:
    /// nothing is allocated by Rust after the first call with a layout.
    pub fn near_pairs<'py>(
        &mut self,
        py: Python<'py>,
        model: &Model,
        g: &RobotGeometry,
        q: &Bound<'py, PyAny>,
        scene: Option<&Scene>,
        zeta: &Bound<'py, PyAny>,
    ) -> Result<NearPairs<'py>> {
        let mut zeta_ = [0.0; PAIR_CLASSES.len()];
        read_vector(zeta, "zeta", &mut zeta_)?;
        self.with_kinematics(py, model, g, q, scene, distances)?;
        let nq = model.nq();
        let Workspace { distances: Some(ws), near, .. } = self else { return Err(invalid("distance workspace missing")) };
        let mut min = f64::INFINITY;
        near.clear();
        near.reserve(ws.pairs().len());
        for (k, (p, r)) in ws.pairs().iter().zip(ws.results()).enumerate() {
            min = min.min(r.distance);
            if zeta_.get(p.kind.class()).is_some_and(|&z| r.distance < z) {
                near.push(k);
            }
        }
        let m = near.len();
        let (class, distance, gradient) = (PyArray1::<i64>::zeros(py, m, false), PyArray1::<f64>::zeros(py, m, false), PyArray2::<f64>::zeros(py, [m, nq], false));
        // Safety: fresh arrays, C-contiguous and aligned, referenced only here.
        let (Ok(c), Ok(d), Ok(gr)) = (unsafe { class.as_slice_mut() }, unsafe { distance.as_slice_mut() }, unsafe { gradient.as_slice_mut() }) else {
            return Err(invalid("numpy returned non-contiguous arrays"));
        };
        let rows = if nq == 0 { None } else { Some(gr.chunks_exact_mut(nq)) };
        let (pairs, results) = (ws.pairs(), ws.results());
        for (j, &k) in near.iter().enumerate() {
            if let (Some(p), Some(r)) = (pairs.get(k), results.get(k)) {
                c[j] = p.kind.class() as i64;
                d[j] = r.distance;
            }
        }
        if let Some(rows) = rows {
            for (row, &k) in rows.zip(near.iter()) {
                row.copy_from_slice(ws.gradient(k));
            }
        }
        Ok((class, distance, gradient, min))
    }

    /// Per-class minima of the signed distance at `q` (exact: no cutoff).
    pub fn minima(
        &mut self,
        py: Python<'_>,
        model: &Model,
        g: &RobotGeometry,
        q: &Bound<'_, PyAny>,
        scene: Option<&Scene>,
    ) -> Result<PerClass<f64>> {
        let inf = PerClass { obstacles: f64::INFINITY, humans: f64::INFINITY, self_collision: f64::INFINITY };
        let m = self.with_kinematics(py, model, g, q, scene, |m, d, g, s, ws| min_distances(m, d, g, s, ws, 0.0, &inf))?;
        Ok(PerClass { obstacles: m.obstacles.value, humans: m.humans.value, self_collision: m.self_collision.value })
    }
}

/// The shapes as dicts (for plots): name, link, frame (the body frame the local
/// coordinates are in), kind, radius and the kind's parameters.
pub fn shapes<'py>(py: Python<'py>, model: &Model, g: &RobotGeometry) -> Result<Bound<'py, PyList>> {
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

/// The link whose frame is the frame of `body` (the base: the root link).
fn body_frame(model: &Model, body: Option<usize>) -> String {
    model
        .frames
        .iter()
        .find(|f| f.body == body && f.placement == erg_core::spatial::Pose::identity())
        .map_or_else(String::new, |f| f.name.clone())
}
