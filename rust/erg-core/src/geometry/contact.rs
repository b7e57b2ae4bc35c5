//! Signed distance, witness points and normal between two solids.

use nalgebra::{Isometry3, Unit, Vector3};
use parry3d_f64::query::epa::EPA;
use parry3d_f64::query::gjk::{self, CSOPoint, GJKResult, VoronoiSimplex};
use parry3d_f64::shape::{Cuboid, Cylinder};

use super::primitive::{Core, HalfSpace, Rounded};
use super::segment::closest_points_segment_segment;

/// The result of one distance query between a solid `a` and another solid `b`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairContact {
    /// Signed distance (m), negative when the solids overlap (minus the penetration depth).
    pub distance: f64,
    /// Witness point on `a` (world).
    pub point_a: Vector3<f64>,
    /// Witness point on `b` (world).
    pub point_b: Vector3<f64>,
    /// Unit normal from `b` towards `a`: moving `a` along it increases the distance.
    pub normal: Vector3<f64>,
}

impl PairContact {
    /// From the closest points of the two cores and the dilation radii.
    #[inline]
    fn from_cores(core_a: Vector3<f64>, core_b: Vector3<f64>, core_distance: f64, normal: Vector3<f64>, ra: f64, rb: f64) -> Self {
        PairContact {
            distance: core_distance - ra - rb,
            point_a: core_a - normal * ra,
            point_b: core_b + normal * rb,
            normal,
        }
    }
}

/// Reusable state of the GJK/EPA queries: with it, no query allocates once its EPA
/// buffers have grown (they are grown at construction, see [`ConvexSolver::new`]).
#[derive(Clone)]
pub struct ConvexSolver {
    simplex: VoronoiSimplex,
    epa: EPA,
}

impl std::fmt::Debug for ConvexSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ConvexSolver")
    }
}

impl Default for ConvexSolver {
    fn default() -> Self {
        Self::new()
    }
}

impl ConvexSolver {
    /// A solver whose EPA buffers are pre-grown on deep cylinder–cylinder and box–box
    /// overlaps (curved shapes need the most EPA iterations), so that penetration
    /// queries later reuse that capacity instead of allocating.
    pub fn new() -> Self {
        let mut s = ConvexSolver { simplex: VoronoiSimplex::new(), epa: EPA::new() };
        let cyl = Rounded { core: Core::Cylinder(Isometry3::identity(), Cylinder::new(0.5, 0.3)), radius: 0.0 };
        let tilted = Isometry3::new(Vector3::new(0.01, 0.02, 0.0), Vector3::new(0.3, 0.2, 0.1));
        let cyl2 = Rounded { core: Core::Cylinder(tilted, Cylinder::new(0.4, 0.25)), radius: 0.0 };
        let bx = Rounded { core: Core::Box(Isometry3::identity(), Cuboid::new(Vector3::new(0.3, 0.2, 0.1))), radius: 0.0 };
        let bx2 = Rounded { core: Core::Box(tilted, Cuboid::new(Vector3::new(0.2, 0.3, 0.1))), radius: 0.0 };
        s.rounded(&cyl, &cyl2);
        s.rounded(&bx, &bx2);
        s.rounded(&cyl, &bx2);
        s
    }

    /// Signed distance between two rounded solids.
    ///
    /// # Performance
    /// Segment/point cores (spheres, capsules): closed form. Otherwise GJK on the cores
    /// (EPA when the cores overlap), then the radii are subtracted: GJK converges
    /// on the polytope-like cores far better than on the dilated solids.
    #[inline]
    pub fn rounded(&mut self, a: &Rounded, b: &Rounded) -> PairContact {
        match (&a.core, &b.core) {
            (Core::Segment(sa), Core::Segment(sb)) => {
                let (ca, cb) = closest_points_segment_segment(&sa.a.coords, &sa.b.coords, &sb.a.coords, &sb.b.coords);
                let d = ca - cb;
                let dist = d.norm();
                let normal = if dist > 1e-12 {
                    d / dist
                } else {
                    // The cores touch: any direction separates; prefer one normal to both.
                    fallback_normal(&(sa.b - sa.a), &(sb.b - sb.a))
                };
                PairContact::from_cores(ca, cb, dist, normal, a.radius, b.radius)
            }
            _ => self.gjk(a, b),
        }
    }

    fn gjk(&mut self, a: &Rounded, b: &Rounded) -> PairContact {
        let (pos1, g1) = a.core.support_map();
        let (pos2, g2) = b.core.support_map();
        let pos12 = pos1.inv_mul(&pos2);
        let dir = Unit::try_new(pos12.translation.vector, 1e-12).unwrap_or(Vector3::x_axis());
        self.simplex.reset(CSOPoint::from_shapes(&pos12, g1, g2, &dir));
        let mut result = gjk::closest_points(&pos12, g1, g2, f64::INFINITY, true, &mut self.simplex);
        if result == GJKResult::Intersection {
            result = match self.epa.closest_points(&pos12, g1, g2, &self.simplex) {
                Some((p1, p2, n)) => GJKResult::ClosestPoints(p1, p2, n),
                None => GJKResult::NoIntersection(Vector3::x_axis()),
            };
        }
        match result {
            GJKResult::ClosestPoints(p1, p2_1, n1) => {
                // Frame of `a`; n1 points out of `a`, towards `b`.
                let core_distance = (p2_1 - p1).dot(&n1);
                let normal = -(pos1 * n1.into_inner());
                PairContact::from_cores((pos1 * p1).coords, (pos1 * p2_1).coords, core_distance, normal, a.radius, b.radius)
            }
            // GJK or EPA gave up (100 iterations, degenerate simplex): fall back on the
            // bounding spheres, a lower bound on the distance, so the answer stays safe.
            _ => {
                let (sa, sb) = (a.bounding_sphere(), b.bounding_sphere());
                let d = sa.center - sb.center;
                let normal = Unit::try_new(d, 1e-12).map_or(Vector3::x(), |u| u.into_inner());
                PairContact::from_cores(sa.center, sb.center, d.norm(), normal, sa.radius, sb.radius)
            }
        }
    }
}

/// Signed distance from a rounded solid `a` to a half-space `b` (closed form: the
/// support point of `a` towards the forbidden side).
#[inline]
pub fn rounded_halfspace(a: &Rounded, b: &HalfSpace) -> PairContact {
    let pa = a.support_point(&b.normal);
    let distance = b.offset - b.normal.dot(&pa);
    PairContact { distance, point_a: pa, point_b: pa + b.normal * distance, normal: -b.normal }
}

/// A unit vector normal to `u` and `v` if they span a plane, else normal to whichever
/// is not zero, else x.
fn fallback_normal(u: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
    let c = u.cross(v);
    if c.norm_squared() > 1e-24 {
        return c.normalize();
    }
    let w = if u.norm_squared() > v.norm_squared() { u } else { v };
    if w.norm_squared() > 1e-24 {
        let other = if w.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
        w.cross(&other).normalize()
    } else {
        Vector3::x()
    }
}
