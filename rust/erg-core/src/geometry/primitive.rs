//! Convex solids as a core dilated by a radius, and half-spaces.

use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::shape::{Cuboid, Cylinder, Segment, SupportMap};

use super::segment::SquaredLength;
use crate::spatial::Pose;

/// The convex core of a [`Rounded`] solid, in world coordinates (or in a body frame
/// for a robot shape before placement).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Core {
    /// A segment; `a == b` is a point (the core of a sphere).
    Segment(Segment),
    /// A box at `pose` (parry's `Cuboid`: half extents).
    Box(Isometry3<f64>, Cuboid),
    /// A finite cylinder at `pose`, axis along the pose's local **y** (parry's convention).
    Cylinder(Isometry3<f64>, Cylinder),
}

/// A convex solid: every point within `radius` of the core.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rounded {
    /// The core.
    pub core: Core,
    /// Dilation radius (m), ≥ 0 (0 for boxes and cylinders).
    pub radius: f64,
}

/// A half-space `{p : n·p > d}`: the forbidden side of a wall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HalfSpace {
    /// Unit normal pointing into the forbidden side.
    pub normal: Vector3<f64>,
    /// Offset (m): the boundary plane is `n·p = d`.
    pub offset: f64,
}

/// A sphere enclosing a solid, for cheap lower bounds on distances.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundingSphere {
    /// Centre (m).
    pub center: Vector3<f64>,
    /// Radius (m).
    pub radius: f64,
}

impl BoundingSphere {
    /// A lower bound on the distance between anything inside `self` and inside `other`.
    #[inline]
    pub fn distance_lower_bound(&self, other: &BoundingSphere) -> f64 {
        (self.center - other.center).norm() - self.radius - other.radius
    }
}

impl HalfSpace {
    /// A lower bound on the signed distance from anything inside `sphere` to `self`.
    #[inline]
    pub fn distance_lower_bound(&self, sphere: &BoundingSphere) -> f64 {
        self.offset - self.normal.dot(&sphere.center) - sphere.radius
    }
}

/// A parry isometry from a pose (rotation assumed orthonormal).
pub(crate) fn isometry(pose: &Pose) -> Isometry3<f64> {
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(pose.rot));
    Isometry3::from_parts(Translation3::from(pose.trans), rot)
}

/// The rotation taking the y axis (parry's cylinder axis) to the unit vector `axis`.
pub(crate) fn y_to(axis: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(&Vector3::y(), axis)
        // rotation_between is undefined only for the antipode, -y: turn about x.
        .unwrap_or_else(|| UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI))
}

impl Core {
    /// The [`SquaredLength`] of the core's segment: a segment core's own, a cylinder's
    /// axis (cap centre to cap centre); zero for a box, which has none.
    #[inline]
    pub(crate) fn squared_length(&self) -> SquaredLength {
        match self {
            Core::Segment(s) => SquaredLength::of(&(s.b - s.a)),
            Core::Cylinder(_, c) => SquaredLength::of(&Vector3::new(0.0, 2.0 * c.half_height, 0.0)),
            Core::Box(..) => SquaredLength::default(),
        }
    }

    /// The core as a parry support map and its pose (identity for a segment, whose
    /// end points are already world coordinates).
    #[inline]
    pub(crate) fn support_map(&self) -> (Isometry3<f64>, &dyn SupportMap) {
        match self {
            Core::Segment(s) => (Isometry3::identity(), s),
            Core::Box(iso, c) => (*iso, c),
            Core::Cylinder(iso, c) => (*iso, c),
        }
    }
}

impl Rounded {
    /// A sphere of `radius` at `center`.
    pub fn sphere(center: Vector3<f64>, radius: f64) -> Self {
        Rounded::capsule(center, center, radius)
    }

    /// A capsule: the segment `a`–`b` dilated by `radius`.
    pub fn capsule(a: Vector3<f64>, b: Vector3<f64>, radius: f64) -> Self {
        Rounded { core: Core::Segment(Segment::new(a.into(), b.into())), radius }
    }

    /// A finite cylinder with flat caps, axis from `p0` to `p1` (distinct).
    pub fn cylinder(p0: Vector3<f64>, p1: Vector3<f64>, radius: f64) -> Self {
        let axis = p1 - p0;
        let len = axis.norm();
        let pose = Isometry3::from_parts(Translation3::from((p0 + p1) * 0.5), y_to(&(axis / len)));
        Rounded { core: Core::Cylinder(pose, Cylinder::new(0.5 * len, radius)), radius: 0.0 }
    }

    /// A box at `pose` with `half_extents`.
    pub fn cuboid(pose: &Pose, half_extents: Vector3<f64>) -> Self {
        Rounded { core: Core::Box(isometry(pose), Cuboid::new(half_extents)), radius: 0.0 }
    }

    /// The solid moved by `pose` (body frame to world).
    ///
    /// # Performance
    /// Segments: two point transforms. Boxes and cylinders: one matrix-to-quaternion
    /// conversion as well.
    #[inline]
    pub fn transformed(&self, pose: &Pose) -> Rounded {
        let core = match &self.core {
            Core::Segment(s) => {
                let a = pose.transform_point(&s.a.coords);
                let b = pose.transform_point(&s.b.coords);
                Core::Segment(Segment::new(a.into(), b.into()))
            }
            Core::Box(iso, c) => Core::Box(isometry(pose) * iso, *c),
            Core::Cylinder(iso, c) => Core::Cylinder(isometry(pose) * iso, *c),
        };
        Rounded { core, radius: self.radius }
    }

    /// The farthest point of the solid along the unit direction `dir`.
    #[inline(always)]
    pub fn support_point(&self, dir: &Vector3<f64>) -> Vector3<f64> {
        let core = match &self.core {
            Core::Segment(s) => s.local_support_point(dir).coords,
            _ => {
                let (iso, shape) = self.core.support_map();
                iso.transform_point(&shape.local_support_point(&iso.inverse_transform_vector(dir))).coords
            }
        };
        core + dir * self.radius
    }

    /// The smallest sphere centred on the core's centre that encloses the solid.
    #[inline]
    pub fn bounding_sphere(&self) -> BoundingSphere {
        let (center, r) = match &self.core {
            Core::Segment(s) => (Point3::from((s.a.coords + s.b.coords) * 0.5).coords, 0.5 * (s.b - s.a).norm()),
            Core::Box(iso, c) => (iso.translation.vector, c.half_extents.norm()),
            Core::Cylinder(iso, c) => (iso.translation.vector, c.half_height.hypot(c.radius)),
        };
        BoundingSphere { center, radius: r + self.radius }
    }
}
