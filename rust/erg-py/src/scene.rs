//! `erg._core.Scene`: obstacles with stable ids (the API is in `python/erg/_core.pyi`).

use erg_core::geometry::{Group, Limb, ObstacleId, ObstaclePatch, ObstacleShape, Scene as CoreScene};
use erg_core::spatial::Pose;
use nalgebra::{Matrix3, Vector3};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};

use crate::arrays::{matrix, to_array1, to_array2, vector};
use crate::error::{invalid, Result};

/// A set of obstacles in the world frame: walls (half-spaces), spheres, finite
/// cylinders, capsules, boxes, and people (`add_human`). Each `add_*` returns a stable
/// integer id.
#[pyclass(module = "erg._core", name = "Scene")]
#[derive(Default)]
pub struct Scene {
    pub(crate) inner: CoreScene,
}

fn point(obj: &Bound<'_, PyAny>, name: &str) -> Result<Vector3<f64>> {
    Ok(Vector3::from_column_slice(vector(obj, name, 3)?.as_slice()))
}

fn opt_point(obj: Option<&Bound<'_, PyAny>>, name: &str) -> Result<Option<Vector3<f64>>> {
    obj.map(|o| point(o, name)).transpose()
}

/// A 4×4 homogeneous matrix as a pose (the rotation is checked by the core).
fn pose(obj: &Bound<'_, PyAny>) -> Result<Pose> {
    let m = matrix(obj, "pose", 4, 4)?;
    let m = m.as_slice();
    if m[12..] != [0.0, 0.0, 0.0, 1.0] {
        return Err(invalid("pose must be a homogeneous transform: last row (0, 0, 0, 1)"));
    }
    Ok(Pose { rot: Matrix3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]), trans: Vector3::new(m[3], m[7], m[11]) })
}

/// `exempt=`: None or a sequence of link names (a bare string is refused, not split).
fn exempt_links(obj: Option<&Bound<'_, PyAny>>) -> Result<Vec<String>> {
    match obj {
        None => Ok(Vec::new()),
        Some(o) if o.is_instance_of::<PyString>() => Err(invalid("exempt must be a list of link names, not a string")),
        Some(o) => o.extract::<Vec<String>>().map_err(|_| invalid("exempt must be a list of link names")),
    }
}

/// An id from Python (negative ids are unknown ids, not overflow errors).
fn obstacle_id(id: i64) -> Result<ObstacleId> {
    usize::try_from(id).map_err(|_| invalid(format!("unknown obstacle id '{id}'")))
}

/// An `erg.Human` limb (`.joints`: one key point name for a sphere, two for a capsule;
/// `.radius`) as a core limb.
fn limb(obj: &Bound<'_, PyAny>, names: &[String]) -> Result<Limb> {
    let joints: Vec<String> = obj.getattr("joints")?.extract().map_err(|_| invalid("limb joints must be key point names"))?;
    let radius: f64 = obj.getattr("radius")?.extract().map_err(|_| invalid("limb radius must be a number"))?;
    let index = |name: &String| {
        names.iter().position(|n| n == name).ok_or_else(|| invalid(format!("limb joint '{name}' is not a key point name")))
    };
    match joints.as_slice() {
        [at] => Ok(Limb::Sphere { at: index(at)?, radius }),
        [from, to] => Ok(Limb::Capsule { from: index(from)?, to: index(to)?, radius }),
        _ => Err(invalid(format!("a limb has 1 key point (sphere) or 2 (capsule), got {joints:?}"))),
    }
}

impl Scene {
    fn add(&mut self, shape: ObstacleShape, speed: f64, exempt: Option<&Bound<'_, PyAny>>) -> Result<ObstacleId> {
        Ok(self.inner.add(shape, speed, exempt_links(exempt)?, Group::Obstacle)?)
    }
}

#[pymethods]
impl Scene {
    #[new]
    fn py_new() -> Self {
        Scene::default()
    }

    /// Adds a wall: the half-space `normal·p > offset` is forbidden (normal normalised).
    #[pyo3(signature = (normal, offset, *, speed=0.0, exempt=None))]
    fn add_wall(&mut self, normal: &Bound<'_, PyAny>, offset: f64, speed: f64, exempt: Option<&Bound<'_, PyAny>>) -> Result<ObstacleId> {
        self.add(ObstacleShape::Wall { normal: point(normal, "normal")?, offset }, speed, exempt)
    }

    /// Adds a sphere.
    #[pyo3(signature = (center, radius, *, speed=0.0, exempt=None))]
    fn add_sphere(&mut self, center: &Bound<'_, PyAny>, radius: f64, speed: f64, exempt: Option<&Bound<'_, PyAny>>) -> Result<ObstacleId> {
        self.add(ObstacleShape::Sphere { center: point(center, "center")?, radius }, speed, exempt)
    }

    /// Adds a finite cylinder with flat caps, axis from `p0` to `p1`.
    #[pyo3(signature = (p0, p1, radius, *, speed=0.0, exempt=None))]
    fn add_cylinder(
        &mut self,
        p0: &Bound<'_, PyAny>,
        p1: &Bound<'_, PyAny>,
        radius: f64,
        speed: f64,
        exempt: Option<&Bound<'_, PyAny>>,
    ) -> Result<ObstacleId> {
        self.add(ObstacleShape::Cylinder { p0: point(p0, "p0")?, p1: point(p1, "p1")?, radius }, speed, exempt)
    }

    /// Adds a capsule: the segment `p0`–`p1` dilated by `radius`.
    #[pyo3(signature = (p0, p1, radius, *, speed=0.0, exempt=None))]
    fn add_capsule(
        &mut self,
        p0: &Bound<'_, PyAny>,
        p1: &Bound<'_, PyAny>,
        radius: f64,
        speed: f64,
        exempt: Option<&Bound<'_, PyAny>>,
    ) -> Result<ObstacleId> {
        self.add(ObstacleShape::Capsule { p0: point(p0, "p0")?, p1: point(p1, "p1")?, radius }, speed, exempt)
    }

    /// Adds a box: `pose` (4, 4) places its centre, `half_extents` (3,) its half sides.
    #[pyo3(signature = (pose, half_extents, *, speed=0.0, exempt=None))]
    fn add_box(
        &mut self,
        pose: &Bound<'_, PyAny>,
        half_extents: &Bound<'_, PyAny>,
        speed: f64,
        exempt: Option<&Bound<'_, PyAny>>,
    ) -> Result<ObstacleId> {
        let shape = ObstacleShape::Box { pose: self::pose(pose)?, half_extents: point(half_extents, "half_extents")? };
        self.add(shape, speed, exempt)
    }

    /// Moves or resizes obstacle `id` in place, with the `add_*` argument names; a
    /// parameter the obstacle's kind does not have raises ValueError.
    #[pyo3(signature = (id, *, normal=None, offset=None, center=None, radius=None, p0=None, p1=None, pose=None, half_extents=None, speed=None))]
    #[allow(clippy::too_many_arguments)]
    fn update(
        &mut self,
        id: i64,
        normal: Option<&Bound<'_, PyAny>>,
        offset: Option<f64>,
        center: Option<&Bound<'_, PyAny>>,
        radius: Option<f64>,
        p0: Option<&Bound<'_, PyAny>>,
        p1: Option<&Bound<'_, PyAny>>,
        pose: Option<&Bound<'_, PyAny>>,
        half_extents: Option<&Bound<'_, PyAny>>,
        speed: Option<f64>,
    ) -> Result<()> {
        let patch = ObstaclePatch {
            normal: opt_point(normal, "normal")?,
            offset,
            center: opt_point(center, "center")?,
            radius,
            p0: opt_point(p0, "p0")?,
            p1: opt_point(p1, "p1")?,
            pose: pose.map(self::pose).transpose()?,
            half_extents: opt_point(half_extents, "half_extents")?,
            speed,
        };
        Ok(self.inner.update(obstacle_id(id)?, &patch)?)
    }

    /// Removes obstacle or person `id`; the other ids stay valid.
    fn remove(&mut self, id: i64) -> Result<()> {
        Ok(self.inner.remove(obstacle_id(id)?)?)
    }

    // ---- People: erg.Human bodies (python/erg/human.py; core geometry/body.rs) -------

    /// Adds a person, an `erg.Human` (its `keypoint_names`, `limbs` and `keypoints`):
    /// one obstacle of the "humans" class per limb, all moved by `update_human`.
    /// Returns the body's id (`remove` removes the whole body).
    #[pyo3(signature = (human, *, speed=0.0, exempt=None))]
    fn add_human(&mut self, human: &Bound<'_, PyAny>, speed: f64, exempt: Option<&Bound<'_, PyAny>>) -> Result<ObstacleId> {
        let names: Vec<String> = human.getattr("keypoint_names")?.extract().map_err(|_| invalid("keypoint_names must be a list of strings"))?;
        let limbs = human.getattr("limbs")?.try_iter()?.map(|l| limb(&l?, &names)).collect::<Result<Vec<_>>>()?;
        let points = matrix(&human.getattr("keypoints")?, "keypoints", names.len(), 3)?;
        Ok(self.inner.add_body(names, limbs, points.as_slice(), speed, exempt_links(exempt)?, Group::Human)?)
    }

    /// Moves person `id` to new key points, a (K, 3) array in its `keypoint_names`
    /// order (`erg.Human.keypoint_array` converts the named form): one call, nothing
    /// allocated in the core. Bad key points (wrong count, NaN for a missing joint,
    /// coincident capsule ends) raise ValueError and leave the pose as it was.
    fn update_human(&mut self, id: i64, keypoints: &Bound<'_, PyAny>) -> Result<()> {
        let id = obstacle_id(id)?;
        let points = matrix(keypoints, "keypoints", self.inner.body(id)?.names.len(), 3)?;
        Ok(self.inner.update_body(id, points.as_slice())?)
    }

    /// The ids of the people (`add_human`), in the order they were added.
    #[getter]
    fn human_ids(&self) -> Vec<ObstacleId> {
        self.inner.bodies().iter().map(|b| b.id).collect()
    }

    /// The obstacle ids of person `id`'s limbs, in its `limbs` order.
    fn human_shapes(&self, id: i64) -> Result<Vec<ObstacleId>> {
        Ok(self.inner.body(obstacle_id(id)?)?.members.clone())
    }

    /// The obstacle ids, in the order they were added.
    #[getter]
    fn ids(&self) -> Vec<ObstacleId> {
        self.inner.obstacles().iter().map(|o| o.id).collect()
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __contains__(&self, id: i64) -> bool {
        obstacle_id(id).is_ok_and(|id| self.inner.index_of(id).is_ok() || self.inner.body(id).is_ok())
    }

    /// The obstacles as dicts (for plots and logs): id, kind, group, speed, exempt, body
    /// (the id of the person it is a limb of, or None) and the kind's `add_*` parameters.
    fn obstacles<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for o in self.inner.obstacles() {
            let d = PyDict::new(py);
            d.set_item("id", o.id)?;
            d.set_item("kind", o.shape.kind())?;
            d.set_item("group", match o.group {
                Group::Obstacle => "obstacles",
                Group::Human => "humans",
            })?;
            d.set_item("speed", o.speed)?;
            d.set_item("exempt", o.exempt.clone())?;
            d.set_item("body", self.inner.bodies().iter().find(|b| b.members.contains(&o.id)).map(|b| b.id))?;
            let v = |x: &Vector3<f64>| to_array1(py, x.as_slice());
            match &o.shape {
                ObstacleShape::Wall { normal, offset } => {
                    d.set_item("normal", v(normal))?;
                    d.set_item("offset", *offset)?;
                }
                ObstacleShape::Sphere { center, radius } => {
                    d.set_item("center", v(center))?;
                    d.set_item("radius", *radius)?;
                }
                ObstacleShape::Cylinder { p0, p1, radius } | ObstacleShape::Capsule { p0, p1, radius } => {
                    d.set_item("p0", v(p0))?;
                    d.set_item("p1", v(p1))?;
                    d.set_item("radius", *radius)?;
                }
                ObstacleShape::Box { pose, half_extents } => {
                    d.set_item("pose", to_array2(py, pose.to_homogeneous().transpose().as_slice(), 4, 4))?;
                    d.set_item("half_extents", v(half_extents))?;
                }
            }
            list.append(d)?;
        }
        Ok(list)
    }

    fn __repr__(&self) -> String {
        format!("Scene({} obstacles)", self.inner.len())
    }
}
