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

    /// The point of the solid cylinder closest to `x`, and whether `x` is inside
    /// (then the point is `x` itself).
    ///
    /// # Performance
    /// Closed form in world coordinates: about 25 flops, a square root and a division
    /// when `x` is radially outside; no frame change.
    #[inline]
    pub(crate) fn project(&self, x: &Vector3<f64>) -> (Vector3<f64>, bool) {
        let v = x - self.center;
        let y = v.dot(&self.axis);
        let radial = v - self.axis * y;
        let rho2 = radial.norm_squared();
        let axial_inside = y.abs() <= self.half_height;
        let radial_inside = rho2 <= self.radius * self.radius;
        if axial_inside && radial_inside {
            return (*x, true);
        }
        let on_axis = self.center + self.axis * y.clamp(-self.half_height, self.half_height);
        let offset = if radial_inside { radial } else { radial * (self.radius / rho2.sqrt()) };
        (on_axis + offset, false)
    }
}
