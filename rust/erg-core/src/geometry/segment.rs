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
/// and a few divisions, no iteration.
#[inline]
pub fn closest_points_segment_segment(
    p1: &Vector3<f64>,
    q1: &Vector3<f64>,
    p2: &Vector3<f64>,
    q2: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let (d1, d2) = (q1 - p1, q2 - p2);
    let (s, t) = segment_parameters(p1, &d1, SquaredLength::of(&d1), p2, &d2, SquaredLength::of(&d2));
    (p1 + d1 * s, p2 + d2 * t)
}

/// A segment's squared length and its reciprocal (0 for a point), computed once per
/// segment rather than once per pair: a rigid motion keeps it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct SquaredLength {
    value: f64,
    inverse: f64,
}

impl SquaredLength {
    /// The squared length of the direction `d`.
    #[inline]
    pub(crate) fn of(d: &Vector3<f64>) -> Self {
        let value = d.norm_squared();
        SquaredLength { value, inverse: if value > DEGENERATE { 1.0 / value } else { 0.0 } }
    }
}

/// The parameters `(s, t) ∈ [0, 1]²` of the closest points `p1 + s d1` and
/// `p2 + t d2` of two segments given by a start, a direction and its
/// [`SquaredLength`] (either may be a point).
///
/// # Performance
/// Closed form (Ericson, *Real-Time Collision Detection*, §5.1.9): five dot products
/// and, for two proper segments, one division (the reciprocal lengths do the rest).
#[inline(always)]
pub(crate) fn segment_parameters(
    p1: &Vector3<f64>,
    d1: &Vector3<f64>,
    l1: SquaredLength,
    p2: &Vector3<f64>,
    d2: &Vector3<f64>,
    l2: SquaredLength,
) -> (f64, f64) {
    let r = p1 - p2;
    let (a, e) = (l1.value, l2.value);
    let f = d2.dot(&r);
    if a <= DEGENERATE && e <= DEGENERATE {
        return (0.0, 0.0);
    }
    if a <= DEGENERATE {
        return (0.0, (f * l2.inverse).clamp(0.0, 1.0));
    }
    let c = d1.dot(&r);
    if e <= DEGENERATE {
        return ((-c * l1.inverse).clamp(0.0, 1.0), 0.0);
    }
    let b = d1.dot(d2);
    let denom = a * e - b * b;
    // Parallel segments (denom = 0): any s works; take 0 and let t follow.
    let s = if denom > 0.0 { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
    // t = (b s + f) / e, clamped; a clamped t moves s to the point closest to that end.
    let t_num = b * s + f;
    if t_num < 0.0 {
        ((-c * l1.inverse).clamp(0.0, 1.0), 0.0)
    } else if t_num > e {
        (((b - c) * l1.inverse).clamp(0.0, 1.0), 1.0)
    } else {
        (s, t_num * l2.inverse)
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
