//! Signed distance, witness points and normal between two solids.

use nalgebra::{Isometry3, Point3, Unit, Vector3};
use parry3d_f64::query::epa::EPA;
use parry3d_f64::query::gjk::{self, CSOPoint, GJKResult, VoronoiSimplex};
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::{Cuboid, Cylinder, Segment};

use super::cylinder::CylinderAxis;
use super::primitive::{Core, HalfSpace, Rounded};
use super::segment::{segment_parameters, SquaredLength};

/// Relative orientations of the EPA warm-up in [`ConvexSolver::new`].
const WARM_UP_ORIENTATIONS: usize = 24;

/// The result of one distance query between a solid `a` and another solid `b`.
///
/// In [`distances`](super::distances), `a` is the pair's robot shape and `b` the
/// obstacle or the other robot shape.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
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
    /// Writes the contact of the closest points of the two cores and the dilation radii.
    #[inline(always)]
    fn write_cores(out: &mut Self, core_a: Vector3<f64>, core_b: Vector3<f64>, core_distance: f64, normal: Vector3<f64>, ra: f64, rb: f64) {
        out.distance = core_distance - ra - rb;
        out.point_a = core_a - normal * ra;
        out.point_b = core_b + normal * rb;
        out.normal = normal;
    }
}

/// Reusable state of the GJK/EPA queries: with it, no query allocates once its EPA
/// buffers have grown (they are grown at construction, see [`ConvexSolver::new`]).
pub struct ConvexSolver {
    simplex: VoronoiSimplex,
    epa: EPA,
}

impl std::fmt::Debug for ConvexSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ConvexSolver")
    }
}

impl Clone for ConvexSolver {
    /// A fresh solver: the state is scratch space, nothing of it needs copying.
    fn clone(&self) -> Self {
        Self::new()
    }
}

impl Default for ConvexSolver {
    fn default() -> Self {
        Self::new()
    }
}

impl ConvexSolver {
    /// A solver whose EPA buffers are pre-grown on deep overlaps of every core pairing
    /// at many relative orientations (curved cylinders need the most EPA iterations,
    /// and EPA stops at 100), so that penetration queries later reuse that capacity
    /// instead of allocating.
    pub fn new() -> Self {
        let mut s = ConvexSolver { simplex: VoronoiSimplex::new(), epa: EPA::new() };
        let cylinder = |iso| Rounded { core: Core::Cylinder(iso, Cylinder::new(0.4, 0.3)), radius: 0.0 };
        let cuboid = |iso| Rounded { core: Core::Box(iso, Cuboid::new(Vector3::new(0.3, 0.2, 0.1))), radius: 0.0 };
        let segment = |iso: Isometry3<f64>| {
            let (a, b) = (iso * Point3::new(0.0, -0.3, 0.0), iso * Point3::new(0.0, 0.3, 0.0));
            Rounded { core: Core::Segment(Segment::new(a, b)), radius: 0.05 }
        };
        for k in 0..WARM_UP_ORIENTATIONS {
            let a = k as f64 * 0.37;
            let iso = Isometry3::new(Vector3::new(0.01 * a.sin(), 0.02, 0.01 * a.cos()), Vector3::new(a, 0.5 * a, 0.25 * a));
            let (c, b) = (cylinder(Isometry3::identity()), cuboid(Isometry3::identity()));
            for (x, y) in [(cylinder(iso), c), (cuboid(iso), b), (cylinder(iso), b), (segment(iso), c), (segment(iso), b)] {
                s.rounded(&x, &y);
            }
        }
        s
    }

    /// Signed distance between two rounded solids.
    ///
    /// # Performance
    /// Segment/point cores (spheres, capsules) against each other: closed form.
    /// A segment against a box or cylinder core: a 1-D minimisation over the segment
    /// with exact point projections onto the core (a few projections, witness points
    /// and normal to ~1e-12). Everything else, and a segment reaching into a core:
    /// GJK on the cores (EPA when they overlap), then the radii are subtracted.
    #[inline(always)]
    pub fn rounded(&mut self, a: &Rounded, b: &Rounded) -> PairContact {
        let mut out = PairContact::default();
        self.rounded_into(a, a.core.squared_length(), b, b.core.squared_length(), &mut out);
        out
    }

    /// [`rounded`](ConvexSolver::rounded) into `out`, with the squared lengths of
    /// cores ([`Core::squared_length`]) given, cached by the caller.
    ///
    /// # Performance
    /// Every path stores its fields straight into `out`: a returned value would meet
    /// the other paths' in a stack temporary and be copied, with partial-width loads
    /// that stall store forwarding (a quarter of [`distances`](super::distances)).
    #[inline(always)]
    pub(crate) fn rounded_into(&mut self, a: &Rounded, la: SquaredLength, b: &Rounded, lb: SquaredLength, out: &mut PairContact) {
        let (ra, rb) = (a.radius, b.radius);
        match (&a.core, &b.core) {
            (Core::Segment(sa), Core::Segment(sb)) => capsule_capsule((sa, la, ra), (sb, lb, rb), out),
            (Core::Segment(sa), cb) => match segment_core((sa, la), (cb, lb)) {
                Some((pa, pb, d, n)) => PairContact::write_cores(out, pa, pb, d, n, ra, rb),
                None => self.gjk(a, b, out),
            },
            (ca, Core::Segment(sb)) => match segment_core((sb, lb), (ca, la)) {
                Some((pb, pa, d, n)) => PairContact::write_cores(out, pa, pb, d, -n, ra, rb),
                None => self.gjk(a, b, out),
            },
            _ => self.gjk(a, b, out),
        }
    }

    /// Out of line: GJK and EPA are large, and inlined they would crowd the
    /// closed-form paths of [`rounded`](ConvexSolver::rounded) with their registers.
    #[inline(never)]
    fn gjk(&mut self, a: &Rounded, b: &Rounded, out: &mut PairContact) {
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
                PairContact::write_cores(out, (pos1 * p1).coords, (pos1 * p2_1).coords, core_distance, normal, a.radius, b.radius)
            }
            // GJK or EPA gave up (100 iterations, degenerate simplex): fall back on the
            // bounding spheres, a lower bound on the distance, so the answer stays safe.
            _ => {
                let (sa, sb) = (a.bounding_sphere(), b.bounding_sphere());
                let d = sa.center - sb.center;
                let normal = Unit::try_new(d, 1e-12).map_or(Vector3::x(), |u| u.into_inner());
                PairContact::write_cores(out, sa.center, sb.center, d.norm(), normal, sa.radius, sb.radius)
            }
        }
    }
}

/// Signed distance from a rounded solid `a` to a half-space `b` (closed form: the
/// support point of `a` towards the forbidden side), written into `out`.
#[inline(always)]
pub fn rounded_halfspace(a: &Rounded, b: &HalfSpace, out: &mut PairContact) {
    let pa = a.support_point(&b.normal);
    let distance = b.offset - b.normal.dot(&pa);
    out.distance = distance;
    out.point_a = pa;
    out.point_b = pa + b.normal * distance;
    out.normal = -b.normal;
}

/// Signed distance between two capsules (or spheres): the closest points of the core
/// segments, then the radii.
///
/// # Performance
/// Closed form: the segment parameters, one square root and two divisions (one with
/// the lengths given).
#[inline(always)]
fn capsule_capsule((sa, la, ra): (&Segment, SquaredLength, f64), (sb, lb, rb): (&Segment, SquaredLength, f64), out: &mut PairContact) {
    let (da, db) = (sa.b - sa.a, sb.b - sb.a);
    let (s, t) = segment_parameters(&sa.a.coords, &da, la, &sb.a.coords, &db, lb);
    let (ca, cb) = (sa.a.coords + da * s, sb.a.coords + db * t);
    let d = ca - cb;
    let dist2 = d.norm_squared();
    if dist2 > 1e-24 {
        let dist = dist2.sqrt();
        PairContact::write_cores(out, ca, cb, dist, d * (1.0 / dist), ra, rb)
    } else {
        // The cores touch: any direction separates; prefer one normal to both.
        PairContact::write_cores(out, ca, cb, dist2.sqrt(), fallback_normal(&da, &db), ra, rb)
    }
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

/// Below this core distance (m) a segment is taken to reach into a core, and the
/// penetration is left to EPA.
const CORE_CONTACT: f64 = 1e-9;

/// Closest points of a segment and a box or cylinder core, if they are apart; each
/// with its [`Core::squared_length`] (cached by the caller).
///
/// The start of [`minimise_along_segment`] is the segment point closest to the
/// cylinder's axis (exact whenever the contact is on the curved side) or to the box
/// centre. Cylinders are solved in world coordinates ([`CylinderAxis`]), boxes in
/// their frame.
///
/// # Returns
/// `(point on segment, point on core, distance, unit normal from the core towards the
/// segment)` in world coordinates, or `None` if the segment meets (or comes within
/// [`CORE_CONTACT`] of) the core, or the core is a segment (closed-form elsewhere).
#[inline(never)] // iterative and rare next to capsule pairs: kept out of the callers' hot loops
fn segment_core((seg, l_seg): (&Segment, SquaredLength), (core, l_core): (&Core, SquaredLength)) -> Option<Closest> {
    match core {
        Core::Cylinder(iso, c) => {
            let cylinder = CylinderAxis::new(iso, c);
            let (a, d) = (seg.a.coords, seg.b - seg.a);
            let (e0, e1) = cylinder.ends();
            let start = segment_parameters(&a, &d, l_seg, &e0, &(e1 - e0), l_core).0;
            minimise_along_segment(&a, &d, start, &cylinder)
        }
        Core::Box(iso, c) => {
            let (a, b) = (iso.inverse_transform_point(&seg.a).coords, iso.inverse_transform_point(&seg.b).coords);
            let d = b - a;
            let start = if d.norm_squared() > 0.0 { (-a.dot(&d) / d.norm_squared()).clamp(0.0, 1.0) } else { 0.0 };
            let (p, q, dist, n) = minimise_along_segment(&a, &d, start, c)?;
            let world = |x: Vector3<f64>| iso.transform_point(&Point3::from(x)).coords;
            Some((world(p), world(q), dist, iso.rotation * n))
        }
        Core::Segment(_) => None,
    }
}

/// `(point on the segment, point on the core, distance, unit normal from the core
/// towards the segment)`.
type Closest = (Vector3<f64>, Vector3<f64>, f64, Vector3<f64>);

/// A convex solid by its exact point projection, for [`minimise_along_segment`].
///
/// A trait with always-inlined methods rather than a closure, and `if` rather than
/// `bool::then`: an outlined closure would return its seven floats through the stack
/// on every evaluation.
trait PointProjection {
    /// The point of the solid closest to `x`, its distance and the unit normal from it
    /// towards `x`; `None` if `x` is inside.
    fn project(&self, x: &Vector3<f64>) -> Option<(Vector3<f64>, f64, Vector3<f64>)>;
}

impl PointProjection for CylinderAxis {
    #[inline(always)]
    fn project(&self, x: &Vector3<f64>) -> Option<(Vector3<f64>, f64, Vector3<f64>)> {
        CylinderAxis::project(self, x)
    }
}

/// A box in its own frame.
impl PointProjection for Cuboid {
    #[inline(always)]
    fn project(&self, x: &Vector3<f64>) -> Option<(Vector3<f64>, f64, Vector3<f64>)> {
        let proj = self.project_local_point(&Point3::from(*x), true);
        let off = x - proj.point.coords;
        let dist = off.norm();
        if proj.is_inside { None } else { Some((proj.point.coords, dist, off * (1.0 / dist))) }
    }
}

/// One evaluation of [`minimise_along_segment`] at a point `p` of the segment.
#[derive(Clone, Copy)]
struct Sample {
    /// `g' = d · n`.
    slope: f64,
    p: Vector3<f64>,
    q: Vector3<f64>,
    dist: f64,
    normal: Vector3<f64>,
}

impl Sample {
    /// The evaluation at `a + s d`; `None` if that point is inside (or within
    /// [`CORE_CONTACT`] of) `core`.
    #[inline(always)]
    fn at(core: &impl PointProjection, a: &Vector3<f64>, d: &Vector3<f64>, s: f64) -> Option<Sample> {
        let p = a + d * s;
        let (q, dist, normal) = core.project(&p)?;
        if dist > CORE_CONTACT { Some(Sample { slope: d.dot(&normal), p, q, dist, normal }) } else { None }
    }
}

/// Minimises `g(s) = dist(a + s d, C)` over `s ∈ [0, 1]` for a convex `C` given by its
/// exact point projection.
///
/// `g` is convex and C¹ while the segment stays out of `C`, with
/// `g'(s) = d·n(s)`: from `start`, the bracket on the sign of `g'` is closed by an end
/// point, then Illinois regula falsi on `g'`.
///
/// # Performance
/// One projection when `start` is the minimum (the usual case: see
/// [`segment_core`]), and no division beyond the projection's.
#[inline(always)]
fn minimise_along_segment(a: &Vector3<f64>, d: &Vector3<f64>, start: f64, core: &impl PointProjection) -> Option<Closest> {
    let eval = |s: f64| Sample::at(core, a, d, s);
    let found = |e: Sample| Some((e.p, e.q, e.dist, e.normal));
    let flat = 1e-12 * d.norm();
    let first = eval(start)?;
    if first.slope.abs() <= flat {
        return found(first);
    }
    // Close the bracket with the end point the slope points away from.
    let end = if first.slope < 0.0 { 1.0 } else { 0.0 };
    if end == start {
        return found(first); // at an end, rising inwards: minimum there
    }
    let other = eval(end)?;
    if other.slope * first.slope > 0.0 {
        return found(other); // monotone up to the end: minimum there
    }
    let ((mut s_lo, mut f_lo), (mut s_hi, mut f_hi)) =
        if first.slope < 0.0 { ((start, first.slope), (end, other.slope)) } else { ((end, other.slope), (start, first.slope)) };
    let mut best = if first.dist < other.dist { first } else { other };
    let mut last_side = 0i8;
    for _ in 0..SEGMENT_CORE_ITERATIONS {
        let s = ((s_lo * f_hi - s_hi * f_lo) / (f_hi - f_lo)).clamp(s_lo, s_hi);
        let e = eval(s)?;
        if e.dist < best.dist {
            best = e;
        }
        if e.slope.abs() <= flat || s_hi - s_lo <= 1e-14 {
            break;
        }
        if e.slope < 0.0 {
            (s_lo, f_lo) = (s, e.slope);
            if last_side < 0 {
                f_hi *= 0.5; // Illinois: keep the stale end from stalling the bracket
            }
            last_side = -1;
        } else {
            (s_hi, f_hi) = (s, e.slope);
            if last_side > 0 {
                f_lo *= 0.5;
            }
            last_side = 1;
        }
    }
    found(best)
}

/// Iteration cap of [`minimise_along_segment`] (convergence is superlinear).
const SEGMENT_CORE_ITERATIONS: usize = 40;
