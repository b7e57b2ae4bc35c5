//! Articulated obstacles — people: spheres and capsules attached to skeleton key
//! points, added to a [`Scene`](super::Scene) as one body and moved together
//! ([`Scene::add_body`](super::Scene::add_body), [`Scene::update_body`](super::Scene::update_body)).

use nalgebra::Vector3;

use super::scene::{ObstacleId, ObstacleShape};
use crate::error::{ErgError, Result};

/// Below this distance (m) two key points are the same point: a capsule between them
/// has no axis.
const MIN_LIMB_LENGTH: f64 = 1e-6;

/// One shape of a body, attached to key points by their index.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Limb {
    /// A sphere centred on a key point (head, hand).
    Sphere {
        /// Key point index.
        at: usize,
        /// Radius (m), > 0.
        radius: f64,
    },
    /// A capsule between two key points (torso, arm segments, legs).
    Capsule {
        /// Key point index of one end.
        from: usize,
        /// Key point index of the other end.
        to: usize,
        /// Radius (m), > 0.
        radius: f64,
    },
}

/// A body of a [`Scene`](super::Scene): its key points' names, its limbs, and the ids of
/// the obstacles that are its limbs (contiguous in the scene, in limb order).
#[derive(Debug, PartialEq)]
pub struct Body {
    /// The body's id, from the same counter as obstacle ids (never an obstacle's).
    pub id: ObstacleId,
    /// Key point names, in the order the key points are given.
    pub names: Vec<String>,
    /// The shapes.
    pub limbs: Vec<Limb>,
    /// Obstacle id of each limb.
    pub members: Vec<ObstacleId>,
}

impl Clone for Body {
    fn clone(&self) -> Self {
        Body { id: self.id, names: self.names.clone(), limbs: self.limbs.clone(), members: self.members.clone() }
    }

    /// Reuses `self`'s memory (see [`Scene`](super::Scene)'s `clone_from`).
    fn clone_from(&mut self, source: &Self) {
        self.id = source.id;
        self.names.clone_from(&source.names);
        self.limbs.clone_from(&source.limbs);
        self.members.clone_from(&source.members);
    }
}

impl Body {
    /// Checks the key point names (unique) and the limbs against them.
    pub(crate) fn check_limbs(names: &[String], limbs: &[Limb]) -> Result<()> {
        if limbs.is_empty() {
            return Err(ErgError::Invalid("a body needs at least one limb".into()));
        }
        if let Some((i, name)) = names.iter().enumerate().find(|(i, name)| names[..*i].contains(name)) {
            return Err(ErgError::Invalid(format!("key point name '{name}' appears twice (index {i})")));
        }
        let n = names.len();
        for (k, limb) in limbs.iter().enumerate() {
            let (points, radius) = match *limb {
                Limb::Sphere { at, radius } => ([at, at], radius),
                Limb::Capsule { from, to, radius } => ([from, to], radius),
            };
            if let Some(p) = points.iter().find(|&&p| p >= n) {
                return Err(ErgError::Invalid(format!("limb {k} refers to key point {p}; the body has {n}")));
            }
            if !(radius.is_finite() && radius > 0.0) {
                return Err(ErgError::Invalid(format!("limb {k}: radius must be finite and > 0, got {radius}")));
            }
        }
        Ok(())
    }

    /// Checks key points `points` (3 per key point, row-major) for this body: the count,
    /// finiteness (a NaN is a missing joint), and that no capsule's two ends coincide.
    ///
    /// # Performance
    /// No allocation unless it fails.
    pub(crate) fn check_points(&self, points: &[f64]) -> Result<()> {
        let n = self.names.len();
        if points.len() != 3 * n {
            return Err(ErgError::Invalid(format!(
                "key points must be {n} points of 3 coordinates ({} numbers), got {} numbers",
                3 * n,
                points.len()
            )));
        }
        if let Some(i) = points.chunks_exact(3).position(|p| p.iter().any(|v| !v.is_finite())) {
            return Err(ErgError::Invalid(format!(
                "key point '{}' is missing or not finite: {:?}",
                self.names[i],
                &points[3 * i..3 * i + 3]
            )));
        }
        for limb in &self.limbs {
            if let Limb::Capsule { from, to, .. } = *limb {
                if (point(points, from) - point(points, to)).norm() <= MIN_LIMB_LENGTH {
                    return Err(ErgError::Invalid(format!(
                        "key points '{}' and '{}' coincide: their capsule has no axis",
                        self.names[from], self.names[to]
                    )));
                }
            }
        }
        Ok(())
    }
}

/// Key point `i` of `points` (3 per key point, row-major; checked by the caller).
fn point(points: &[f64], i: usize) -> Vector3<f64> {
    Vector3::from_column_slice(&points[3 * i..3 * i + 3])
}

impl Limb {
    /// The limb's shape for key points `points` (checked by [`Body::check_points`]).
    pub(crate) fn shape(&self, points: &[f64]) -> ObstacleShape {
        match *self {
            Limb::Sphere { at, radius } => ObstacleShape::Sphere { center: point(points, at), radius },
            Limb::Capsule { from, to, radius } => ObstacleShape::Capsule { p0: point(points, from), p1: point(points, to), radius },
        }
    }
}
