//! `erg._core.Scene`: obstacles with stable ids, safe to change from any thread (the API is
//! in `python/erg/_core.pyi`).

use std::sync::{Mutex, MutexGuard};

use erg_core::geometry::{Group, Limb, Obstacle, ObstacleId, ObstaclePatch, ObstacleShape, Scene as CoreScene};
use erg_core::model::Model;
use erg_core::spatial::Pose;
use nalgebra::{Matrix3, Vector3};
use pyo3::exceptions::{PyAttributeError, PyOverflowError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};

use crate::arrays::{array, opt_real, read_matrix, real, to_array1, to_array2, type_name};
use crate::error::{invalid, Error, Result};
use crate::pool::{lock, Pool};

/// A set of obstacles in the world frame: walls (half-spaces), spheres, finite
/// cylinders, capsules, boxes, and people (`add_human`). Each `add_*` returns a stable
/// integer id.
///
/// Threads: every method may be called from any thread at any time, also while a
/// computation reads the scene on another thread. Each call is atomic (it checks its
/// arguments, then applies the whole change under the scene's lock, held for well under
/// a microsecond and never while Python code runs), and nothing is ever refused for
/// being busy. Computations read a copy taken when they start (`Robot.distances`,
/// `near_pairs`, `min_distance`, `Dsm.evaluate`; a `Governor.step` takes one copy for
/// both its field and its DSM): they see every call that returned before they started,
/// and none that started after.
#[pyclass(module = "erg._core", name = "Scene", frozen)]
#[derive(Default)]
pub struct Scene {
    inner: Mutex<CoreScene>,
    /// Key point buffers for `update_human` (no allocation per update).
    keypoints: Pool<Vec<f64>>,
    /// The link names of the robots the scene was given to (`Dsm`): once known, an
    /// `exempt=` naming another link is refused where it is given. Empty until then.
    links: Mutex<Vec<String>>,
}

impl Scene {
    /// The scene, locked. Held only to copy it or to apply one checked change: never
    /// while Python code runs (a callback could re-enter) or the GIL is released.
    fn lock(&self) -> MutexGuard<'_, CoreScene> {
        lock(&self.inner)
    }

    /// Copies the scene into `snapshot`, reusing its memory: nothing is allocated unless
    /// obstacles were added or removed since the last copy into it.
    pub(crate) fn copy_into(&self, snapshot: &mut CoreScene) {
        snapshot.clone_from(&self.lock());
    }

    /// Gives the scene to a robot: refuses an exemption already in it that names no
    /// link of `model`, then remembers the robot's links, so that a later `add_*` with
    /// such a name (a typo in a perception thread) is refused by that call, not found
    /// inside a step. A scene shared by several robots accepts the links of any.
    pub(crate) fn bind_model(&self, model: &Model) -> Result<()> {
        if let Some((id, link)) = self.lock().unknown_exempt(model) {
            return Err(invalid(format!("obstacle {id}: exempt link '{link}' is not a link of the robot")));
        }
        let mut known = lock(&self.links);
        for f in &model.frames {
            if !known.contains(&f.name) {
                known.push(f.name.clone());
            }
        }
        Ok(())
    }

    /// `exempt=`: None or a sequence of link names (a bare string is refused, not
    /// split), each a link of the robots the scene was given to, once it has been.
    fn exempt_links(&self, obj: Option<&Bound<'_, PyAny>>) -> Result<Vec<String>> {
        let names = match obj {
            None => return Ok(Vec::new()),
            Some(o) if o.is_instance_of::<PyString>() => return Err(invalid("exempt must be a list of link names, not a string")),
            Some(o) => o.extract::<Vec<String>>().map_err(|_| invalid("exempt must be a list of link names"))?,
        };
        let known = lock(&self.links);
        if let Some(bad) = names.iter().find(|n| !known.is_empty() && !known.contains(n)) {
            return Err(invalid(format!("exempt link '{bad}' is not a link of the robot this scene is used with")));
        }
        Ok(names)
    }
}

/// An obstacle or body id: any Python int (numpy integers too). An int that is no id at
/// all (negative, beyond 64 bits) is an unknown id, ValueError, like any other unknown id.
pub struct Id(ObstacleId);

impl<'a, 'py> FromPyObject<'a, 'py> for Id {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        match obj.extract::<ObstacleId>() {
            Ok(id) => Ok(Id(id)),
            Err(e) if e.is_instance_of::<PyOverflowError>(obj.py()) => {
                Err(PyValueError::new_err(format!("unknown obstacle id '{}'", obj.as_any())))
            }
            // A TypeError, which PyO3 prefixes with the argument's name.
            Err(e) => Err(e),
        }
    }
}

fn point(obj: &Bound<'_, PyAny>, name: &str) -> Result<Vector3<f64>> {
    Ok(Vector3::from(array::<3>(obj, name)?))
}

fn opt_point(obj: Option<&Bound<'_, PyAny>>, name: &str) -> Result<Option<Vector3<f64>>> {
    obj.map(|o| point(o, name)).transpose()
}

/// A 4×4 homogeneous matrix as a pose (the rotation is checked by the core).
fn pose(obj: &Bound<'_, PyAny>) -> Result<Pose> {
    let mut m = [0.0; 16];
    read_matrix(obj, "pose", 4, &mut m)?;
    if m[12..] != [0.0, 0.0, 0.0, 1.0] {
        return Err(invalid("pose must be a homogeneous transform: last row (0, 0, 0, 1)"));
    }
    Ok(Pose { rot: Matrix3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]), trans: Vector3::new(m[3], m[7], m[11]) })
}

/// `obj.name`, a missing attribute being a TypeError (`what` is not what was asked for).
fn attribute<'py>(obj: &Bound<'py, PyAny>, name: &str, what: &str) -> Result<Bound<'py, PyAny>> {
    obj.getattr(name).map_err(|e| {
        if e.is_instance_of::<PyAttributeError>(obj.py()) {
            Error::Py(PyTypeError::new_err(format!("{what}, got {} (no .{name})", type_name(obj))))
        } else {
            Error::Py(e)
        }
    })
}

const HUMAN: &str = "human must be an erg.Human (keypoint_names, limbs, keypoints)";

/// An `erg.Human` limb (`.joints`: one key point name for a sphere, two for a capsule;
/// `.radius`) as a core limb.
fn limb(obj: &Bound<'_, PyAny>, names: &[String]) -> Result<Limb> {
    let what = "a limb must have .joints and .radius";
    let joints: Vec<String> =
        attribute(obj, "joints", what)?.extract().map_err(|_| invalid("limb joints must be key point names"))?;
    let radius = real(&attribute(obj, "radius", what)?, "limb radius")?;
    let index = |name: &String| {
        names.iter().position(|n| n == name).ok_or_else(|| invalid(format!("limb joint '{name}' is not a key point name")))
    };
    match joints.as_slice() {
        [at] => Ok(Limb::Sphere { at: index(at)?, radius }),
        [from, to] => Ok(Limb::Capsule { from: index(from)?, to: index(to)?, radius }),
        _ => Err(invalid(format!("a limb has 1 key point (sphere) or 2 (capsule), got {joints:?}"))),
    }
}

/// The `speed=` of `add_*`: 0 (static) when not given.
fn speed(obj: Option<&Bound<'_, PyAny>>) -> Result<f64> {
    Ok(opt_real(obj, "speed")?.unwrap_or(0.0))
}

impl Scene {
    fn add(&self, shape: ObstacleShape, speed: Option<&Bound<'_, PyAny>>, exempt: Option<&Bound<'_, PyAny>>) -> Result<ObstacleId> {
        let (speed, exempt) = (self::speed(speed)?, self.exempt_links(exempt)?);
        Ok(self.lock().add(shape, speed, exempt, Group::Obstacle)?)
    }
}

#[pymethods]
impl Scene {
    #[new]
    fn py_new() -> Self {
        Scene::default()
    }

    /// An independent copy of the scene (same ids, same obstacles).
    fn copy(&self) -> Self {
        Scene { inner: Mutex::new(self.lock().clone()), keypoints: Pool::default(), links: Mutex::new(lock(&self.links).clone()) }
    }

    /// `scene.bind(robot)`: tells the scene it is used with `robot` (an `erg.Robot`;
    /// `Governor` and `DynamicSafetyMargin` do it). An obstacle already exempting a link
    /// the robot does not have raises ValueError; from then on `add_*` and `add_human`
    /// refuse such an `exempt=` name themselves, so a typo is caught where it is made,
    /// never inside a step. A scene bound to several robots accepts the links of any.
    fn bind(&self, robot: &crate::robot::Robot) -> Result<()> {
        self.bind_model(&robot.model)
    }

    /// Makes this scene a copy of `source` in place, reusing its memory: nothing is
    /// allocated unless obstacles were added or removed since the last copy (the
    /// governor's per-step snapshot).
    fn copy_from(&self, source: &Scene) {
        if std::ptr::eq(self, source) {
            return;
        }
        // Two locks, always taken in address order, so that two opposite copies cannot
        // deadlock.
        let (mut dst, src) = if (self as *const Scene) < (source as *const Scene) {
            let dst = self.lock();
            (dst, source.lock())
        } else {
            let src = source.lock();
            (self.lock(), src)
        };
        dst.clone_from(&src);
    }

    /// Adds a wall: the half-space `normal·p > offset` is forbidden (normal normalised).
    #[pyo3(signature = (normal, offset, *, speed=None, exempt=None))]
    fn add_wall(
        &self,
        normal: &Bound<'_, PyAny>,
        offset: &Bound<'_, PyAny>,
        speed: Option<&Bound<'_, PyAny>>,
        exempt: Option<&Bound<'_, PyAny>>,
    ) -> Result<ObstacleId> {
        self.add(ObstacleShape::Wall { normal: point(normal, "normal")?, offset: real(offset, "offset")? }, speed, exempt)
    }

    /// Adds a sphere.
    #[pyo3(signature = (center, radius, *, speed=None, exempt=None))]
    fn add_sphere(
        &self,
        center: &Bound<'_, PyAny>,
        radius: &Bound<'_, PyAny>,
        speed: Option<&Bound<'_, PyAny>>,
        exempt: Option<&Bound<'_, PyAny>>,
    ) -> Result<ObstacleId> {
        self.add(ObstacleShape::Sphere { center: point(center, "center")?, radius: real(radius, "radius")? }, speed, exempt)
    }

    /// Adds a finite cylinder with flat caps, axis from `p0` to `p1`.
    #[pyo3(signature = (p0, p1, radius, *, speed=None, exempt=None))]
    fn add_cylinder(
        &self,
        p0: &Bound<'_, PyAny>,
        p1: &Bound<'_, PyAny>,
        radius: &Bound<'_, PyAny>,
        speed: Option<&Bound<'_, PyAny>>,
        exempt: Option<&Bound<'_, PyAny>>,
    ) -> Result<ObstacleId> {
        let shape = ObstacleShape::Cylinder { p0: point(p0, "p0")?, p1: point(p1, "p1")?, radius: real(radius, "radius")? };
        self.add(shape, speed, exempt)
    }

    /// Adds a capsule: the segment `p0`–`p1` dilated by `radius`.
    #[pyo3(signature = (p0, p1, radius, *, speed=None, exempt=None))]
    fn add_capsule(
        &self,
        p0: &Bound<'_, PyAny>,
        p1: &Bound<'_, PyAny>,
        radius: &Bound<'_, PyAny>,
        speed: Option<&Bound<'_, PyAny>>,
        exempt: Option<&Bound<'_, PyAny>>,
    ) -> Result<ObstacleId> {
        let shape = ObstacleShape::Capsule { p0: point(p0, "p0")?, p1: point(p1, "p1")?, radius: real(radius, "radius")? };
        self.add(shape, speed, exempt)
    }

    /// Adds a box: `pose` (4, 4) places its centre, `half_extents` (3,) its half sides.
    #[pyo3(signature = (pose, half_extents, *, speed=None, exempt=None))]
    fn add_box(
        &self,
        pose: &Bound<'_, PyAny>,
        half_extents: &Bound<'_, PyAny>,
        speed: Option<&Bound<'_, PyAny>>,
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
        &self,
        id: Id,
        normal: Option<&Bound<'_, PyAny>>,
        offset: Option<&Bound<'_, PyAny>>,
        center: Option<&Bound<'_, PyAny>>,
        radius: Option<&Bound<'_, PyAny>>,
        p0: Option<&Bound<'_, PyAny>>,
        p1: Option<&Bound<'_, PyAny>>,
        pose: Option<&Bound<'_, PyAny>>,
        half_extents: Option<&Bound<'_, PyAny>>,
        speed: Option<&Bound<'_, PyAny>>,
    ) -> Result<()> {
        let patch = ObstaclePatch {
            normal: opt_point(normal, "normal")?,
            offset: opt_real(offset, "offset")?,
            center: opt_point(center, "center")?,
            radius: opt_real(radius, "radius")?,
            p0: opt_point(p0, "p0")?,
            p1: opt_point(p1, "p1")?,
            pose: pose.map(self::pose).transpose()?,
            half_extents: opt_point(half_extents, "half_extents")?,
            speed: opt_real(speed, "speed")?,
        };
        Ok(self.lock().update(id.0, &patch)?)
    }

    /// Removes obstacle or person `id`; the other ids stay valid.
    fn remove(&self, id: Id) -> Result<()> {
        Ok(self.lock().remove(id.0)?)
    }

    // ---- People: erg.Human bodies (python/erg/human.py; core geometry/body.rs) -------

    /// Adds a person, an `erg.Human` (its `keypoint_names`, `limbs` and `keypoints`):
    /// one obstacle of the "humans" class per limb, all moved by `update_human`.
    /// Returns the body's id (`remove` removes the whole body).
    #[pyo3(signature = (human, *, speed=None, exempt=None))]
    fn add_human(&self, human: &Bound<'_, PyAny>, speed: Option<&Bound<'_, PyAny>>, exempt: Option<&Bound<'_, PyAny>>) -> Result<ObstacleId> {
        let names: Vec<String> = attribute(human, "keypoint_names", HUMAN)?
            .extract()
            .map_err(|_| invalid("keypoint_names must be a list of strings"))?;
        let limbs = attribute(human, "limbs", HUMAN)?.try_iter()?.map(|l| limb(&l?, &names)).collect::<Result<Vec<_>>>()?;
        let mut points = vec![0.0; 3 * names.len()];
        read_matrix(&attribute(human, "keypoints", HUMAN)?, "keypoints", 3, &mut points)?;
        let (speed, exempt) = (self::speed(speed)?, self.exempt_links(exempt)?);
        Ok(self.lock().add_body(names, limbs, &points, speed, exempt, Group::Human)?)
    }

    /// Moves person `id` to new key points, a (K, 3) array in its `keypoint_names`
    /// order (`erg.Human.keypoint_array` converts the named form): one call, nothing
    /// allocated. Bad key points (wrong count, NaN for a missing joint, coincident
    /// capsule ends) raise ValueError and leave the pose as it was.
    fn update_human(&self, id: Id, keypoints: &Bound<'_, PyAny>) -> Result<()> {
        let k = self.lock().body(id.0)?.names.len();
        let mut points = self.keypoints.lease(Vec::new);
        points.resize(3 * k, 0.0);
        // Read with the lock released (the array-like may run Python code); the core
        // checks the count again, in case the body changed meanwhile.
        read_matrix(keypoints, "keypoints", 3, &mut points)?;
        Ok(self.lock().update_body(id.0, &points)?)
    }

    /// The ids of the people (`add_human`), in the order they were added.
    #[getter]
    fn human_ids(&self) -> Vec<ObstacleId> {
        self.lock().bodies().iter().map(|b| b.id).collect()
    }

    /// The obstacle ids of person `id`'s limbs, in its `limbs` order.
    fn human_shapes(&self, id: Id) -> Result<Vec<ObstacleId>> {
        Ok(self.lock().body(id.0)?.members.clone())
    }

    /// A number that changes whenever obstacles or people are added or removed (never
    /// on an update), unique across scenes and kept by `copy`/`copy_from`: a layout
    /// check that allocates nothing, unlike `ids`.
    #[getter]
    pub(crate) fn layout_stamp(&self) -> u64 {
        self.lock().layout_stamp()
    }

    /// The obstacle ids, in the order they were added.
    #[getter]
    fn ids(&self) -> Vec<ObstacleId> {
        self.lock().obstacles().iter().map(|o| o.id).collect()
    }

    fn __len__(&self) -> usize {
        self.lock().len()
    }

    /// Whether `id` is an obstacle's or a person's id (False for anything else).
    fn __contains__(&self, id: &Bound<'_, PyAny>) -> bool {
        let Ok(Id(id)) = id.extract::<Id>() else {
            return false;
        };
        let scene = self.lock();
        scene.index_of(id).is_ok() || scene.body(id).is_ok()
    }

    /// The obstacles as dicts (for plots and logs): id, kind, group, speed, exempt, body
    /// (the id of the person it is a limb of, or None) and the kind's `add_*` parameters.
    fn obstacles<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyList>> {
        // Copied out first: building Python objects may run Python code.
        let (obstacles, bodies): (Vec<Obstacle>, Vec<(ObstacleId, Vec<ObstacleId>)>) = {
            let scene = self.lock();
            (scene.obstacles().to_vec(), scene.bodies().iter().map(|b| (b.id, b.members.clone())).collect())
        };
        let list = PyList::empty(py);
        for o in &obstacles {
            let d = PyDict::new(py);
            d.set_item("id", o.id)?;
            d.set_item("kind", o.shape.kind())?;
            d.set_item("group", match o.group {
                Group::Obstacle => "obstacles",
                Group::Human => "humans",
            })?;
            d.set_item("speed", o.speed)?;
            d.set_item("exempt", o.exempt.clone())?;
            d.set_item("body", bodies.iter().find(|b| b.1.contains(&o.id)).map(|b| b.0))?;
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
        format!("Scene({} obstacles)", self.lock().len())
    }
}
