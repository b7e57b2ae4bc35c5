//! Closest points between two segments, in closed form.

use nalgebra::Vector3;

/// Below this squared length (m²) a segment is treated as a point.
const DEGENERATE: f64 = 1e-24;

/// The closest points of the segments `p1`–`q1` and `p2`–`q2` (either may be a point).
///
/// # Returns
/// `(c1, c2)`: the point on the first segment and the point on the second.
///
/// # Performance
/// Closed form (Ericson, *Real-Time Collision Detection*, §5.1.9): five dot products
/// and one to two divisions, no iteration.
#[inline]
pub fn closest_points_segment_segment(
    p1: &Vector3<f64>,
    q1: &Vector3<f64>,
    p2: &Vector3<f64>,
    q2: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let (d1, d2) = (q1 - p1, q2 - p2);
    let (s, t) = segment_parameters(p1, &d1, p2, &d2);
    (p1 + d1 * s, p2 + d2 * t)
}

/// The parameters `(s, t) ∈ [0, 1]²` of the closest points `p1 + s d1` and
/// `p2 + t d2` of two segments given by a start and a direction (either may be a point).
///
/// # Performance
/// Closed form (Ericson, *Real-Time Collision Detection*, §5.1.9): five dot products
/// and one to two divisions, no iteration.
#[inline(always)]
pub(crate) fn segment_parameters(p1: &Vector3<f64>, d1: &Vector3<f64>, p2: &Vector3<f64>, d2: &Vector3<f64>) -> (f64, f64) {
    let r = p1 - p2;
    let a = d1.norm_squared();
    let e = d2.norm_squared();
    let f = d2.dot(&r);
    if a <= DEGENERATE && e <= DEGENERATE {
        return (0.0, 0.0);
    }
    if a <= DEGENERATE {
        return (0.0, (f / e).clamp(0.0, 1.0));
    }
    let c = d1.dot(&r);
    if e <= DEGENERATE {
        return ((-c / a).clamp(0.0, 1.0), 0.0);
    }
    let b = d1.dot(d2);
    let denom = a * e - b * b;
    // Parallel segments (denom = 0): any s works; take 0 and let t follow.
    let s = if denom > 0.0 { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
    // t = (b s + f) / e, clamped; a clamped t moves s to the point closest to that end.
    let t_num = b * s + f;
    if t_num < 0.0 {
        ((-c / a).clamp(0.0, 1.0), 0.0)
    } else if t_num > e {
        (((b - c) / a).clamp(0.0, 1.0), 1.0)
    } else {
        (s, t_num / e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_segments() {
        let (c1, c2) = closest_points_segment_segment(
            &Vector3::new(-1.0, 0.0, 0.0),
            &Vector3::new(1.0, 0.0, 0.0),
            &Vector3::new(0.0, -1.0, 1.0),
            &Vector3::new(0.0, 1.0, 1.0),
        );
        assert!((c1 - Vector3::zeros()).norm() < 1e-15);
        assert!((c2 - Vector3::new(0.0, 0.0, 1.0)).norm() < 1e-15);
    }

    #[test]
    fn point_and_parallel_cases() {
        let z = Vector3::zeros();
        let (c1, c2) = closest_points_segment_segment(&z, &z, &Vector3::new(1.0, -1.0, 0.0), &Vector3::new(1.0, 1.0, 0.0));
        assert_eq!((c1, c2), (z, Vector3::new(1.0, 0.0, 0.0)));
        let (c1, c2) = closest_points_segment_segment(
            &z,
            &Vector3::new(1.0, 0.0, 0.0),
            &Vector3::new(2.0, 1.0, 0.0),
            &Vector3::new(3.0, 1.0, 0.0),
        );
        assert!(((c2 - c1).norm() - 2f64.sqrt()).abs() < 1e-15);
    }
}
