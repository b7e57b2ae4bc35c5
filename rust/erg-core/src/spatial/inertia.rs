use nalgebra::{Matrix3, Vector3};

use super::{Force, Motion, Pose};

/// Rigid-body inertia in a body frame: mass, centre of mass, rotational inertia about
/// the centre of mass (body axes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the body frame (m), dimension 3.
    pub com: Vector3<f64>,
    /// Rotational inertia about the centre of mass (kg·m²), 3×3 symmetric.
    pub rot_inertia: Matrix3<f64>,
}

impl Default for Inertia {
    fn default() -> Self {
        Self::zero()
    }
}

impl Inertia {
    /// The inertia of nothing.
    pub fn zero() -> Self {
        Self { mass: 0.0, com: Vector3::zeros(), rot_inertia: Matrix3::zeros() }
    }

    /// This inertia seen from the parent frame of `pose` (the body is rigidly attached
    /// to the pose's child frame).
    pub fn transformed(&self, pose: &Pose) -> Inertia {
        Inertia {
            mass: self.mass,
            com: pose.transform_point(&self.com),
            rot_inertia: pose.rot * self.rot_inertia * pose.rot.transpose(),
        }
    }

    /// The inertia of the rigid union of two bodies expressed in the same frame
    /// (parallel-axis theorem about the joint centre of mass).
    pub fn combined(&self, other: &Inertia) -> Inertia {
        let mass = self.mass + other.mass;
        if mass <= 0.0 {
            return Inertia::zero();
        }
        let com = (self.com * self.mass + other.com * other.mass) / mass;
        let shift = |i: &Inertia| {
            let d = i.com - com;
            (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * i.mass
        };
        Inertia {
            mass,
            com,
            rot_inertia: self.rot_inertia + shift(self) + other.rot_inertia + shift(other),
        }
    }
}

/// A spatial inertia about the world origin, world axes: mass `m`, first moment
/// `h = m c` and rotational inertia `I_O` about the origin. Inertias of different bodies
/// in this form add directly, which is what makes the composite-body sums cheap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldInertia {
    /// Mass (kg).
    pub mass: f64,
    /// First moment of mass `m c` (kg·m), dimension 3.
    pub h: Vector3<f64>,
    /// Rotational inertia about the world origin (kg·m²), 3×3 symmetric.
    pub i_o: Matrix3<f64>,
}

impl Default for WorldInertia {
    fn default() -> Self {
        Self { mass: 0.0, h: Vector3::zeros(), i_o: Matrix3::zeros() }
    }
}

impl WorldInertia {
    /// The body-frame inertia `inertia` of a body whose frame is at `pose` in the world.
    #[inline]
    pub fn from_body(inertia: &Inertia, pose: &Pose) -> Self {
        let c = pose.transform_point(&inertia.com);
        let r = pose.rot;
        let i_c = r * inertia.rot_inertia * r.transpose();
        let m = inertia.mass;
        WorldInertia {
            mass: m,
            h: c * m,
            i_o: i_c + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * m,
        }
    }

    /// `self += other`.
    #[inline]
    pub fn add_assign(&mut self, other: &WorldInertia) {
        self.mass += other.mass;
        self.h += other.h;
        self.i_o += other.i_o;
    }

    /// The momentum `I v` of a body moving with spatial velocity `v`.
    #[inline]
    pub fn apply(&self, v: &Motion) -> Force {
        Force {
            lin: v.lin * self.mass + v.ang.cross(&self.h),
            ang: self.h.cross(&v.lin) + self.i_o * v.ang,
        }
    }
}
