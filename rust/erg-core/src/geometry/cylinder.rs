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

    /// The point of the solid cylinder closest to `x` and its distance, `None` if `x`
    /// is inside.
    ///
    /// # Performance
    /// Closed form in world coordinates, no frame change: about 25 flops, a square
    /// root and a division when `x` is radially outside, the distance from the same
    /// radial length (a second square root only off a rim).
    #[inline]
    pub(crate) fn project(&self, x: &Vector3<f64>) -> Option<(Vector3<f64>, f64)> {
        let v = x - self.center;
        let y = v.dot(&self.axis);
        let radial = v - self.axis * y;
        let rho2 = radial.norm_squared();
        let beyond_cap = y.abs() - self.half_height;
        let on_axis = self.center + self.axis * y.clamp(-self.half_height, self.half_height);
        if rho2 <= self.radius * self.radius {
            // Over a cap (or inside): the closest point is straight down on the cap.
            return (beyond_cap > 0.0).then(|| (on_axis + radial, beyond_cap));
        }
        let rho = rho2.sqrt();
        let q = on_axis + radial * (self.radius / rho);
        let off_side = rho - self.radius;
        let dist = if beyond_cap > 0.0 { (off_side * off_side + beyond_cap * beyond_cap).sqrt() } else { off_side };
        Some((q, dist))
    }
}
