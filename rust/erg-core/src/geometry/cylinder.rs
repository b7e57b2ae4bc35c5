//! A finite cylinder by its axis in world coordinates, and the exact projection of
//! points onto it.

use nalgebra::{Isometry3, Vector3};
use parry3d_f64::shape::Cylinder;

/// A solid finite cylinder: the points within `radius` of the axis segment
/// `center ± half_height · axis`, between the two cap planes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct CylinderAxis {
    /// Centre (m).
    pub(crate) center: Vector3<f64>,
    /// Unit axis direction.
    pub(crate) axis: Vector3<f64>,
    /// Half length (m).
    pub(crate) half_height: f64,
    /// Radius (m).
    pub(crate) radius: f64,
}

impl CylinderAxis {
    /// The cylinder `cylinder` at `pose` (parry's convention: axis along the local y).
    #[inline]
    pub(crate) fn new(pose: &Isometry3<f64>, cylinder: &Cylinder) -> Self {
        CylinderAxis {
            center: pose.translation.vector,
            axis: pose.rotation * Vector3::y(),
            half_height: cylinder.half_height,
            radius: cylinder.radius,
        }
    }

    /// The two cap centres.
    #[inline]
    pub(crate) fn ends(&self) -> (Vector3<f64>, Vector3<f64>) {
        let h = self.axis * self.half_height;
        (self.center - h, self.center + h)
    }

    /// The point of the solid cylinder closest to `x`, its distance and the unit
    /// normal from that point towards `x`; `None` if `x` is inside.
    ///
    /// # Performance
    /// Closed form in world coordinates, no frame change: about 25 flops, a square
    /// root and a division when `x` is radially outside; the distance and the normal
    /// come from the same radial length (a second square root and division only off a
    /// rim).
    #[inline(always)]
    pub(crate) fn project(&self, x: &Vector3<f64>) -> Option<(Vector3<f64>, f64, Vector3<f64>)> {
        let v = x - self.center;
        let y = v.dot(&self.axis);
        let radial = v - self.axis * y;
        let rho2 = radial.norm_squared();
        let beyond_cap = y.abs() - self.half_height;
        let on_axis = self.center + self.axis * y.clamp(-self.half_height, self.half_height);
        if rho2 <= self.radius * self.radius {
            // Over a cap (or inside): the closest point is straight down on the cap.
            // (`if`, not `bool::then`: its closure may be outlined and return through memory.)
            return if beyond_cap > 0.0 { Some((on_axis + radial, beyond_cap, self.axis * y.signum())) } else { None };
        }
        let inv_rho = 1.0 / rho2.sqrt();
        let q = on_axis + radial * (self.radius * inv_rho);
        if beyond_cap > 0.0 {
            // Off a rim.
            let off = x - q;
            let dist = off.norm();
            return Some((q, dist, off * (1.0 / dist)));
        }
        Some((q, rho2 * inv_rho - self.radius, radial * inv_rho))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, Translation3, UnitQuaternion};
    use parry3d_f64::query::PointQuery;

    #[test]
    fn projection_matches_parry_in_every_region() {
        let pose = Isometry3::from_parts(
            Translation3::new(0.3, -0.2, 0.5),
            UnitQuaternion::from_euler_angles(0.4, -0.7, 1.1),
        );
        let shape = Cylinder::new(0.35, 0.12);
        let cylinder = CylinderAxis::new(&pose, &shape);
        let mut state = 11u64;
        let mut next = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let (mut inside, mut outside) = (0, 0);
        for _ in 0..4000 {
            // local points over the sides, the caps, the rims and inside
            let local = Point3::new(next() * 0.6, next() * 1.2, next() * 0.6);
            let x = (pose * local).coords;
            let reference = shape.project_local_point(&local, true);
            match cylinder.project(&x) {
                None => {
                    assert!(reference.is_inside, "{local:?}");
                    inside += 1;
                }
                Some((q, dist, normal)) => {
                    assert!(!reference.is_inside, "{local:?}");
                    let q_ref = (pose * reference.point).coords;
                    assert!((q - q_ref).norm() < 1e-15 * 4.0, "{local:?}: {q:?} vs {q_ref:?}");
                    assert!((dist - (x - q_ref).norm()).abs() < 1e-15 * 4.0, "{local:?}");
                    assert!((q + normal * dist - x).norm() < 1e-15 * 4.0, "{local:?}");
                    outside += 1;
                }
            }
        }
        assert!(inside > 100 && outside > 1000);
    }
}
