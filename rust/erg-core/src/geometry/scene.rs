//! Obstacles with stable ids, moved and resized in place.

use std::sync::atomic::{AtomicU64, Ordering};

use nalgebra::Vector3;

use super::body::{Body, Limb};
use super::primitive::{BoundingSphere, HalfSpace, Rounded};
use super::segment::SquaredLength;
use crate::error::{check_vector, ErgError, Result};
use crate::model::{Model, MAX_MAGNITUDE};
use crate::spatial::Pose;

/// Stable identifier of an obstacle in its [`Scene`].
pub type ObstacleId = usize;

/// Below this length (m) two points are the same point.
const MIN_LENGTH: f64 = 1e-9;

/// Which margin class of the DSM an obstacle belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Group {
    /// Walls, spheres, cylinders, capsules, boxes.
    Obstacle,
    /// Shapes of a person (updated every tick).
    Human,
}

/// An obstacle's shape as the user gives it (world coordinates, SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ObstacleShape {
    /// The half-space `normal·p > offset` is forbidden. Kept as given; the solid it is
    /// evaluated with divides both by `|normal|`.
    Wall {
        /// Normal into the forbidden side, non-zero.
        normal: Vector3<f64>,
        /// Offset (m).
        offset: f64,
    },
    /// A sphere.
    Sphere {
        /// Centre (m).
        center: Vector3<f64>,
        /// Radius (m), > 0.
        radius: f64,
    },
    /// A finite cylinder with flat caps, axis from `p0` to `p1`.
    Cylinder {
        /// Centre of one cap (m).
        p0: Vector3<f64>,
        /// Centre of the other cap (m), ≠ `p0`.
        p1: Vector3<f64>,
        /// Radius (m), > 0.
        radius: f64,
    },
    /// The segment `p0`–`p1` dilated by `radius`.
    Capsule {
        /// One end of the segment (m).
        p0: Vector3<f64>,
        /// The other end (m), ≠ `p0`.
        p1: Vector3<f64>,
        /// Radius (m), > 0.
        radius: f64,
    },
    /// A box.
    Box {
        /// World pose of the box centre.
        pose: Pose,
        /// Half side lengths (m), > 0.
        half_extents: Vector3<f64>,
    },
}

/// New values for some of an obstacle's parameters ([`Scene::update`]); `None` keeps
/// the current value. Each field applies to the kinds that have it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ObstaclePatch {
    /// Wall normal (normalised on use).
    pub normal: Option<Vector3<f64>>,
    /// Wall offset (m).
    pub offset: Option<f64>,
    /// Sphere centre (m).
    pub center: Option<Vector3<f64>>,
    /// Sphere, cylinder, capsule radius (m).
    pub radius: Option<f64>,
    /// Cylinder, capsule first end (m).
    pub p0: Option<Vector3<f64>>,
    /// Cylinder, capsule second end (m).
    pub p1: Option<Vector3<f64>>,
    /// Box pose.
    pub pose: Option<Pose>,
    /// Box half extents (m).
    pub half_extents: Option<Vector3<f64>>,
    /// Speed bound (m/s).
    pub speed: Option<f64>,
}

/// The geometry an obstacle is evaluated with: a half-space, or a rounded solid with
/// its bounding sphere and its core's squared length (computed when the obstacle is
/// set, not for every pair).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Solid {
    HalfSpace(HalfSpace),
    Rounded(Rounded, BoundingSphere, SquaredLength),
}

/// One obstacle of a [`Scene`].
#[derive(Debug, PartialEq)]
pub struct Obstacle {
    /// Its id, stable for the obstacle's lifetime.
    pub id: ObstacleId,
    /// Its shape.
    pub shape: ObstacleShape,
    /// Bound on its speed (m/s), ≥ 0: the DSM grows it by `speed · t`.
    pub speed: f64,
    /// Robot links it ignores.
    pub exempt: Vec<String>,
    /// Its DSM class.
    pub group: Group,
    pub(crate) solid: Solid,
}

impl Clone for Obstacle {
    fn clone(&self) -> Self {
        let Obstacle { id, shape, speed, exempt, group, solid } = self;
        Obstacle { id: *id, shape: *shape, speed: *speed, exempt: exempt.clone(), group: *group, solid: *solid }
    }

    /// Reuses `self`'s memory (see [`Scene::clone_from`]).
    fn clone_from(&mut self, source: &Self) {
        let Obstacle { id, shape, speed, exempt, group, solid } = source;
        (self.id, self.shape, self.speed, self.group, self.solid) = (*id, *shape, *speed, *group, *solid);
        self.exempt.clone_from(exempt);
    }
}

/// A set of obstacles in the world frame.
///
/// Adding and removing obstacles changes the scene's *layout* (and its
/// [`layout_stamp`](Scene::layout_stamp)), after which distance workspaces re-size
/// once; [`update`](Scene::update) and [`update_body`](Scene::update_body) change only
/// numbers, in place.
///
/// `clone_from` makes a copy that reuses the target's memory: copying a scene into the
/// same target again allocates nothing unless the layout changed (a per-tick snapshot).
/// The copy keeps the layout stamp, which names the layout, not the scene.
#[derive(Debug)]
pub struct Scene {
    obstacles: Vec<Obstacle>,
    bodies: Vec<Body>,
    next_id: ObstacleId,
    stamp: u64,
}

/// Stamps are unique across all scenes, so a workspace can tell scenes apart too.
static NEXT_STAMP: AtomicU64 = AtomicU64::new(1);

fn new_stamp() -> u64 {
    NEXT_STAMP.fetch_add(1, Ordering::Relaxed)
}

impl Clone for Scene {
    fn clone(&self) -> Self {
        Scene { obstacles: self.obstacles.clone(), bodies: self.bodies.clone(), next_id: self.next_id, stamp: self.stamp }
    }

    fn clone_from(&mut self, source: &Self) {
        // Vec::clone_from clones element-wise into the existing elements (Obstacle and
        // Body reuse their vectors), then appends or truncates.
        self.obstacles.clone_from(&source.obstacles);
        self.bodies.clone_from(&source.bodies);
        (self.next_id, self.stamp) = (source.next_id, source.stamp);
    }
}

impl Default for Scene {
    fn default() -> Self {
        Self::new()
    }
}

/// A length (m) in `(0, MAX_MAGNITUDE]`.
fn positive(what: &str, x: f64) -> Result<f64> {
    if x > 0.0 && x <= MAX_MAGNITUDE {
        Ok(x)
    } else {
        Err(ErgError::Invalid(format!("{what} must be > 0 and <= {MAX_MAGNITUDE:e}, got {x}")))
    }
}

/// A point (m) with finite coordinates of at most [`MAX_MAGNITUDE`]: then no distance,
/// squared length or bounding sphere derived from it overflows.
fn finite_point(what: &'static str, p: &Vector3<f64>) -> Result<()> {
    check_vector(what, p.as_slice(), 3)?;
    if p.amax() > MAX_MAGNITUDE {
        return Err(ErgError::Invalid(format!("{what} coordinates must be at most {MAX_MAGNITUDE:e} m in magnitude, got {p:?}")));
    }
    Ok(())
}

fn distinct(p0: &Vector3<f64>, p1: &Vector3<f64>) -> Result<()> {
    finite_point("p0", p0)?;
    finite_point("p1", p1)?;
    if (p1 - p0).norm() <= MIN_LENGTH {
        return Err(ErgError::Invalid(format!("p0 and p1 must be distinct, both are {p0:?}")));
    }
    Ok(())
}

/// The wall `normal·p > offset` with a unit normal: both divided by `|normal|`, the
/// normal scaled by its largest entry first so that the norm cannot overflow
/// (`[1e308, 1e308, 0]`) or underflow.
fn unit_wall(normal: &Vector3<f64>, offset: f64) -> Result<HalfSpace> {
    check_vector("normal", normal.as_slice(), 3)?;
    if !offset.is_finite() {
        return Err(ErgError::NonFinite("offset"));
    }
    let scale = normal.amax();
    if !(scale > 0.0) {
        return Err(ErgError::Invalid("wall normal must be non-zero".into()));
    }
    let n = normal / scale;
    let len = n.norm();
    let offset = offset / scale / len;
    if !(offset.abs() <= MAX_MAGNITUDE) {
        return Err(ErgError::Invalid(format!(
            "wall offset / |normal| must be at most {MAX_MAGNITUDE:e} m in magnitude, got {offset:e}"
        )));
    }
    Ok(HalfSpace { normal: n / len, offset })
}

impl ObstacleShape {
    /// Checks the parameters and returns the solid the shape is evaluated with (wall
    /// normalised, bounding sphere and core length computed). The shape itself is
    /// kept as the user gave it, so that [`Scene::update`] patches the user's values.
    fn solid(&self) -> Result<Solid> {
        let rounded = |r: Rounded| Solid::Rounded(r, r.bounding_sphere(), r.core.squared_length());
        Ok(match *self {
            ObstacleShape::Wall { normal, offset } => Solid::HalfSpace(unit_wall(&normal, offset)?),
            ObstacleShape::Sphere { center, radius } => {
                finite_point("center", &center)?;
                rounded(Rounded::sphere(center, positive("radius", radius)?))
            }
            ObstacleShape::Cylinder { p0, p1, radius } => {
                distinct(&p0, &p1)?;
                rounded(Rounded::cylinder(p0, p1, positive("radius", radius)?))
            }
            ObstacleShape::Capsule { p0, p1, radius } => {
                distinct(&p0, &p1)?;
                rounded(Rounded::capsule(p0, p1, positive("radius", radius)?))
            }
            ObstacleShape::Box { pose, half_extents } => {
                check_vector("pose", pose.rot.as_slice(), 9)?;
                finite_point("pose", &pose.trans)?;
                if (pose.rot.transpose() * pose.rot - nalgebra::Matrix3::identity()).amax() > 1e-9 || pose.rot.determinant() < 0.0 {
                    return Err(ErgError::Invalid("box pose must be a rigid transform (orthonormal rotation)".into()));
                }
                finite_point("half_extents", &half_extents)?;
                if half_extents.iter().any(|&h| h <= 0.0) {
                    return Err(ErgError::Invalid(format!("half_extents must be > 0, got {half_extents:?}")));
                }
                rounded(Rounded::cuboid(&pose, half_extents))
            }
        })
    }

    /// The kind's name, for messages and plots.
    pub fn kind(&self) -> &'static str {
        match self {
            ObstacleShape::Wall { .. } => "wall",
            ObstacleShape::Sphere { .. } => "sphere",
            ObstacleShape::Cylinder { .. } => "cylinder",
            ObstacleShape::Capsule { .. } => "capsule",
            ObstacleShape::Box { .. } => "box",
        }
    }

    /// The shape with `patch` applied; an error if `patch` sets a parameter the kind
    /// does not have.
    fn patched(&self, patch: &ObstaclePatch) -> Result<Self> {
        let kind = self.kind();
        let set = |name: &str, given: bool, allowed: bool| {
            if given && !allowed {
                Err(ErgError::Invalid(format!("a {kind} has no parameter '{name}'")))
            } else {
                Ok(())
            }
        };
        let wall = matches!(self, ObstacleShape::Wall { .. });
        let sphere = matches!(self, ObstacleShape::Sphere { .. });
        let segment = matches!(self, ObstacleShape::Cylinder { .. } | ObstacleShape::Capsule { .. });
        let cuboid = matches!(self, ObstacleShape::Box { .. });
        set("normal", patch.normal.is_some(), wall)?;
        set("offset", patch.offset.is_some(), wall)?;
        set("center", patch.center.is_some(), sphere)?;
        set("radius", patch.radius.is_some(), sphere || segment)?;
        set("p0", patch.p0.is_some(), segment)?;
        set("p1", patch.p1.is_some(), segment)?;
        set("pose", patch.pose.is_some(), cuboid)?;
        set("half_extents", patch.half_extents.is_some(), cuboid)?;
        Ok(match *self {
            ObstacleShape::Wall { normal, offset } => {
                ObstacleShape::Wall { normal: patch.normal.unwrap_or(normal), offset: patch.offset.unwrap_or(offset) }
            }
            ObstacleShape::Sphere { center, radius } => ObstacleShape::Sphere {
                center: patch.center.unwrap_or(center),
                radius: patch.radius.unwrap_or(radius),
            },
            ObstacleShape::Cylinder { p0, p1, radius } => ObstacleShape::Cylinder {
                p0: patch.p0.unwrap_or(p0),
                p1: patch.p1.unwrap_or(p1),
                radius: patch.radius.unwrap_or(radius),
            },
            ObstacleShape::Capsule { p0, p1, radius } => ObstacleShape::Capsule {
                p0: patch.p0.unwrap_or(p0),
                p1: patch.p1.unwrap_or(p1),
                radius: patch.radius.unwrap_or(radius),
            },
            ObstacleShape::Box { pose, half_extents } => ObstacleShape::Box {
                pose: patch.pose.unwrap_or(pose),
                half_extents: patch.half_extents.unwrap_or(half_extents),
            },
        })
    }
}

fn check_speed(speed: f64) -> Result<f64> {
    if speed >= 0.0 && speed <= MAX_MAGNITUDE {
        Ok(speed)
    } else {
        Err(ErgError::Invalid(format!("speed must be >= 0 and <= {MAX_MAGNITUDE:e} m/s, got {speed}")))
    }
}

impl Scene {
    /// An empty scene (allocates nothing).
    pub fn new() -> Self {
        Scene { obstacles: Vec::new(), bodies: Vec::new(), next_id: 0, stamp: new_stamp() }
    }

    /// Adds an obstacle.
    ///
    /// # Arguments
    /// * `speed` - bound on the obstacle's speed (m/s), ≥ 0 (0: static).
    /// * `exempt` - robot link names the obstacle ignores. The scene does not know the
    ///   robot: a name no robot link has exempts nothing (the obstacle is checked
    ///   against every shape, which is conservative), and
    ///   [`unknown_exempt`](Scene::unknown_exempt) finds such names for a robot.
    /// * `group` - the DSM class.
    ///
    /// # Returns
    /// The new obstacle's id.
    pub fn add(&mut self, shape: ObstacleShape, speed: f64, exempt: Vec<String>, group: Group) -> Result<ObstacleId> {
        let solid = shape.solid()?;
        let speed = check_speed(speed)?;
        let id = self.next_id;
        self.next_id += 1;
        self.obstacles.push(Obstacle { id, solid, shape, speed, exempt, group });
        self.stamp = new_stamp();
        Ok(id)
    }

    /// Moves or resizes obstacle `id` in place (its kind, group and exemptions stay).
    /// The patch applies to the values as the user last gave them (a wall's normal is
    /// not normalised in place, so repeating an update changes nothing). A limb of a
    /// body is refused: [`update_body`](Scene::update_body) would overwrite it.
    ///
    /// # Performance
    /// Linear search for `id` (and among the bodies' limbs), then constant time; no
    /// allocation (except for an error message), and the layout is unchanged.
    pub fn update(&mut self, id: ObstacleId, patch: &ObstaclePatch) -> Result<()> {
        let i = self.index_of(id)?;
        if let Some(b) = self.bodies.iter().find(|b| b.members.contains(&id)) {
            return Err(ErgError::Invalid(format!("obstacle {id} is a limb of person {}: move it with update_human", b.id)));
        }
        let o = &mut self.obstacles[i];
        let shape = o.shape.patched(patch)?;
        let solid = shape.solid()?;
        let speed = check_speed(patch.speed.unwrap_or(o.speed))?;
        o.shape = shape;
        o.solid = solid;
        o.speed = speed;
        Ok(())
    }

    /// The first exemption that names no link of `model`, as `(obstacle id, link)`:
    /// for the caller that knows the robot to refuse a typo (such a name exempts
    /// nothing, see [`add`](Scene::add)).
    pub fn unknown_exempt(&self, model: &Model) -> Option<(ObstacleId, &str)> {
        self.obstacles.iter().find_map(|o| {
            o.exempt.iter().find(|l| model.frames.iter().all(|f| f.name != **l)).map(|l| (o.id, l.as_str()))
        })
    }

    /// Removes obstacle or body `id` (a body with all its limbs); the other ids stay
    /// valid. A limb cannot be removed on its own.
    pub fn remove(&mut self, id: ObstacleId) -> Result<()> {
        if let Ok(b) = self.body_index(id) {
            let (start, n) = self.limb_range(&self.bodies[b])?;
            self.obstacles.drain(start..start + n);
            self.bodies.remove(b);
        } else if let Some(b) = self.bodies.iter().find(|b| b.members.contains(&id)) {
            return Err(ErgError::Invalid(format!("obstacle {id} is a limb of body {}: remove the body", b.id)));
        } else {
            let i = self.index_of(id)?;
            self.obstacles.remove(i);
        }
        self.stamp = new_stamp();
        Ok(())
    }

    /// Position of obstacle `id` in [`obstacles`](Scene::obstacles).
    pub fn index_of(&self, id: ObstacleId) -> Result<usize> {
        self.obstacles
            .iter()
            .position(|o| o.id == id)
            .ok_or_else(|| ErgError::UnknownName { kind: "obstacle id", name: id.to_string() })
    }

    /// The obstacles, in the order they were added.
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    /// For tests that need a solid no validated shape gives (a NaN centre).
    #[cfg(test)]
    pub(crate) fn obstacles_mut(&mut self) -> &mut [Obstacle] {
        &mut self.obstacles
    }

    /// Number of obstacles.
    pub fn len(&self) -> usize {
        self.obstacles.len()
    }

    /// Whether the scene has no obstacle.
    pub fn is_empty(&self) -> bool {
        self.obstacles.is_empty()
    }

    /// Changes whenever obstacles are added or removed (never on update); unique
    /// across scenes.
    pub fn layout_stamp(&self) -> u64 {
        self.stamp
    }

    // ---- Bodies (people): limbs on key points, moved together (geometry/body.rs) ----

    /// Adds a body: one obstacle per limb, in limb order, in the group `group`, all
    /// with the same speed bound and exemptions.
    ///
    /// # Arguments
    /// * `names` - key point names (unique), in the order of `points`.
    /// * `limbs` - the shapes, attached to key points by index.
    /// * `points` - the initial key points, 3 coordinates each, row-major.
    ///
    /// # Returns
    /// The body's id (the limbs' obstacle ids follow it, see [`Body::members`]).
    pub fn add_body(
        &mut self,
        names: Vec<String>,
        limbs: Vec<Limb>,
        points: &[f64],
        speed: f64,
        exempt: Vec<String>,
        group: Group,
    ) -> Result<ObstacleId> {
        Body::check_limbs(&names, &limbs)?;
        check_speed(speed)?;
        let mut body = Body { id: self.next_id, names, limbs, members: Vec::new() };
        body.check_points(points)?;
        // Everything is checked before the first limb is added: a failed call leaves
        // the scene as it was.
        for limb in &body.limbs {
            limb.shape(points).solid()?;
        }
        self.next_id += 1;
        for limb in &body.limbs {
            body.members.push(self.add(limb.shape(points), speed, exempt.clone(), group)?);
        }
        self.bodies.push(body);
        Ok(self.bodies.last().expect("just pushed").id)
    }

    /// Moves body `id`'s limbs to the key points `points` (3 coordinates each,
    /// row-major, in the body's key point order). On error nothing moves.
    ///
    /// # Performance
    /// Linear search for `id`, then linear in the number of limbs; no allocation
    /// (except for an error message), and the layout is unchanged.
    pub fn update_body(&mut self, id: ObstacleId, points: &[f64]) -> Result<()> {
        let b = self.body_index(id)?;
        self.bodies[b].check_points(points)?;
        let (start, _) = self.limb_range(&self.bodies[b])?;
        // Every limb is checked (bounded coordinates among others) before any moves.
        for limb in &self.bodies[b].limbs {
            limb.shape(points).solid()?;
        }
        for (o, limb) in self.obstacles[start..].iter_mut().zip(&self.bodies[b].limbs) {
            let shape = limb.shape(points);
            o.solid = shape.solid()?;
            o.shape = shape;
        }
        Ok(())
    }

    /// Body `id`.
    pub fn body(&self, id: ObstacleId) -> Result<&Body> {
        Ok(&self.bodies[self.body_index(id)?])
    }

    fn body_index(&self, id: ObstacleId) -> Result<usize> {
        self.bodies
            .iter()
            .position(|b| b.id == id)
            .ok_or_else(|| ErgError::UnknownName { kind: "body id", name: id.to_string() })
    }

    /// The bodies, in the order they were added.
    pub fn bodies(&self) -> &[Body] {
        &self.bodies
    }

    /// Where a body's limbs are in [`obstacles`](Scene::obstacles): (first index,
    /// count). They are contiguous because they are added together, obstacles keep
    /// their order, and limbs cannot be removed one by one.
    fn limb_range(&self, body: &Body) -> Result<(usize, usize)> {
        let start = self.index_of(body.members[0])?;
        debug_assert!(self.obstacles[start..start + body.members.len()].iter().map(|o| o.id).eq(body.members.iter().copied()));
        Ok((start, body.members.len()))
    }
}
