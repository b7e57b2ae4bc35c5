//! Collision geometry and distance-to-constraint evaluation.
//!
//! Every solid is a convex *core* (point, segment, box or cylinder) dilated by a
//! radius ([`Rounded`]): spheres and capsules are segments with a radius, so the pairs
//! the robot meets most (capsule–capsule, capsule–sphere, capsule–wall) are closed-form
//! segment problems, a segment against a box or cylinder is a 1-D minimisation with
//! exact projections, and the rest (and penetrating box or cylinder pairs) go through
//! GJK/EPA on the cores (parry). Walls are half-spaces ([`HalfSpace`]).
//!
//! - [`RobotGeometry`]: the robot's shapes from its URDF collisions, and the
//!   self-collision pairs (SRDF-filtered).
//! - [`Scene`]: obstacles with stable ids, moved in place; [`Body`]: a person's
//!   spheres and capsules on skeleton key points, moved together.
//! - [`DistanceWorkspace`], [`distances`], [`min_distances`]: every pair's signed
//!   distance, witness points, normal and joint-space gradient, or only the per-class
//!   minima (the DSM's fast path), without heap allocation.

mod body;
mod contact;
mod cylinder;
mod distance;
mod gradient;
mod primitive;
mod robot;
mod scene;
mod segment;
mod srdf;

pub use body::{Body, Limb};
pub use contact::{ConvexSolver, PairContact};
pub use distance::{distances, min_distances, DistanceWorkspace, MinPair, Pair, PairKind, PerClass, PAIR_CLASSES};
pub use primitive::{BoundingSphere, Core, HalfSpace, Rounded};
pub use robot::{RobotGeometry, RobotShape};
pub use scene::{Group, Obstacle, ObstacleId, ObstaclePatch, ObstacleShape, Scene};
pub use segment::closest_points_segment_segment;
pub use srdf::disabled_collision_pairs;
