//! The robot's collision shapes and its self-collision pairs.

use std::path::Path;

use nalgebra::Vector3;

use super::primitive::Rounded;
use super::srdf::disabled_collision_pairs;
use crate::error::{ErgError, Result};
use crate::model::{CollisionElement, CollisionGeometry, Model};
use crate::spatial::Pose;

/// How far (m) a sphere's centre may be from a cylinder's cap centre and still close
/// that cylinder into a capsule. URDF writers round angles (`rpy="1.57 0 0"` for π/2),
/// which moves the caps of `panda_hand`'s 0.15 m cylinder 6e-5 m off its spheres.
const CAPSULE_TOLERANCE: f64 = 1e-4;

/// One collision shape of the robot, fixed to a body.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotShape {
    /// `"{link}/{k}"`: the declaring URDF link and the shape's rank on that link.
    pub name: String,
    /// The URDF link that declares it.
    pub link: String,
    /// The body it moves with, `None` for the fixed base.
    pub body: Option<usize>,
    /// The solid in the body frame.
    pub local: Rounded,
}

/// The robot's collision shapes and the pairs of them checked for self-collision.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotGeometry {
    /// Shapes, in URDF order (a merged capsule takes its cylinder's place).
    pub shapes: Vec<RobotShape>,
    /// Self-collision pairs `(a, b)`, `a < b`, indices into `shapes`.
    pub self_pairs: Vec<(usize, usize)>,
}

impl RobotGeometry {
    /// The geometry of `model`, with the SRDF's disabled pairs removed if `srdf` is given.
    ///
    /// # Arguments
    /// * `srdf` - an SRDF file; only its `<disable_collisions>` entries are read.
    ///
    /// # Returns
    /// An error naming the link if a collision is a mesh (primitive collisions only),
    /// or if the SRDF cannot be read or parsed.
    pub fn new(model: &Model, srdf: Option<&Path>) -> Result<Self> {
        let disabled = match srdf {
            Some(p) => {
                let text = std::fs::read_to_string(p)
                    .map_err(|e| ErgError::Io(format!("cannot read SRDF '{}': {e}", p.display())))?;
                disabled_collision_pairs(&text)?
            }
            None => Vec::new(),
        };
        Self::with_disabled_pairs(model, &disabled)
    }

    /// The geometry of `model` without the link pairs in `disabled` (either order).
    ///
    /// Self pairs are shapes on different bodies, minus parent–child bodies (one joint
    /// between them; the fixed base is the parent of the root bodies), minus `disabled`.
    pub fn with_disabled_pairs(model: &Model, disabled: &[(String, String)]) -> Result<Self> {
        let shapes = robot_shapes(model)?;
        let parent = |b: Option<usize>| b.map(|k| model.joints[k].parent);
        let mut self_pairs = Vec::new();
        for (i, a) in shapes.iter().enumerate() {
            for (j, b) in shapes.iter().enumerate().skip(i + 1) {
                let adjacent = a.body == b.body || parent(a.body) == Some(b.body) || parent(b.body) == Some(a.body);
                let off = disabled
                    .iter()
                    .any(|(l1, l2)| (*l1 == a.link && *l2 == b.link) || (*l1 == b.link && *l2 == a.link));
                if !adjacent && !off {
                    self_pairs.push((i, j));
                }
            }
        }
        Ok(RobotGeometry { shapes, self_pairs })
    }

    /// Index of the shape called `name`.
    pub fn shape_index(&self, name: &str) -> Result<usize> {
        self.shapes
            .iter()
            .position(|s| s.name == name)
            .ok_or_else(|| ErgError::UnknownName { kind: "shape", name: name.to_string() })
    }
}

/// The centre of a sphere element, if `e` is a sphere of radius `radius` on `link`.
fn sphere_center(e: &CollisionElement, link: &str, radius: f64) -> Option<Vector3<f64>> {
    match e.geometry {
        CollisionGeometry::Sphere { radius: r } if e.link == link && (r - radius).abs() <= 1e-12 => Some(e.placement.trans),
        _ => None,
    }
}

/// For each collision element: the two sphere elements that close it into a capsule,
/// if it is a cylinder with a sphere of its radius on each cap of the same link.
fn capsule_closures(elements: &[CollisionElement]) -> Vec<Option<(usize, usize)>> {
    let mut used = vec![false; elements.len()];
    let mut closures = vec![None; elements.len()];
    for (i, e) in elements.iter().enumerate() {
        let CollisionGeometry::Cylinder { radius, length } = e.geometry else { continue };
        let cap = |s: f64| e.placement.transform_point(&Vector3::new(0.0, 0.0, s * 0.5 * length));
        let find = |c: Vector3<f64>, used: &[bool]| {
            elements.iter().enumerate().position(|(k, s)| {
                !used[k] && sphere_center(s, &e.link, radius).is_some_and(|p| (p - c).norm() <= CAPSULE_TOLERANCE)
            })
        };
        if let Some(lo) = find(cap(-1.0), &used) {
            used[lo] = true;
            match find(cap(1.0), &used) {
                Some(hi) => {
                    used[hi] = true;
                    closures[i] = Some((lo, hi));
                }
                None => used[lo] = false,
            }
        }
    }
    closures
}

/// The robot's shapes from the URDF collisions (see [`RobotGeometry`]).
fn robot_shapes(model: &Model) -> Result<Vec<RobotShape>> {
    let elements = &model.collisions;
    let closures = capsule_closures(elements);
    let consumed: Vec<bool> = (0..elements.len())
        .map(|k| closures.iter().flatten().any(|&(lo, hi)| lo == k || hi == k))
        .collect();
    let mut shapes: Vec<RobotShape> = Vec::new();
    for (i, e) in elements.iter().enumerate() {
        if consumed[i] {
            continue;
        }
        let local = match (&e.geometry, closures[i]) {
            (CollisionGeometry::Cylinder { radius, .. }, Some((lo, hi))) => {
                // The sphere centres are the capsule's segment: they are what the URDF
                // places exactly (see CAPSULE_TOLERANCE).
                Rounded::capsule(elements[lo].placement.trans, elements[hi].placement.trans, *radius)
            }
            (CollisionGeometry::Cylinder { radius, length }, None) => {
                let half = Vector3::new(0.0, 0.0, 0.5 * length);
                let p = &e.placement;
                Rounded::cylinder(p.transform_point(&-half), p.transform_point(&half), *radius)
            }
            (CollisionGeometry::Sphere { radius }, _) => Rounded::sphere(e.placement.trans, *radius),
            (CollisionGeometry::Capsule { radius, length }, _) => {
                let half = Vector3::new(0.0, 0.0, 0.5 * length);
                Rounded::capsule(e.placement.transform_point(&-half), e.placement.transform_point(&half), *radius)
            }
            (CollisionGeometry::Box { size }, _) => {
                Rounded::cuboid(&e.placement, Vector3::new(size[0], size[1], size[2]) * 0.5)
            }
            (CollisionGeometry::Mesh { uri, .. }, _) => {
                return Err(ErgError::Invalid(format!(
                    "link '{}' has a mesh collision ('{uri}'): erg supports primitive collisions only \
                     (sphere, capsule, cylinder, box)",
                    e.link
                )))
            }
        };
        let rank = shapes.iter().filter(|s| s.link == e.link).count();
        shapes.push(RobotShape { name: format!("{}/{rank}", e.link), link: e.link.clone(), body: e.body, local });
    }
    Ok(shapes)
}

/// Places every shape of `geometry` in the world from the body poses.
#[inline]
pub(crate) fn place_shapes(geometry: &RobotGeometry, body_poses: &[Pose], out: &mut [Rounded]) {
    for (s, o) in geometry.shapes.iter().zip(out.iter_mut()) {
        *o = match s.body {
            Some(b) => s.local.transformed(&body_poses[b]),
            None => s.local,
        };
    }
}
