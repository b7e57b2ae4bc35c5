use nalgebra::{Matrix3, Matrix4, Vector3};

/// A rigid transform `x ↦ R x + p` (the pose of a child frame in its parent).
///
/// A plain rotation matrix rather than a unit quaternion: composition and point
/// transformation are what the hot paths do, and they are cheapest this way.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Rotation, 3×3 orthonormal.
    pub rot: Matrix3<f64>,
    /// Translation (m), dimension 3.
    pub trans: Vector3<f64>,
}

impl Default for Pose {
    fn default() -> Self {
        Self::identity()
    }
}

impl Pose {
    /// The identity transform.
    pub fn identity() -> Self {
        Self { rot: Matrix3::identity(), trans: Vector3::zeros() }
    }

    /// A pose from URDF's `xyz` and `rpy` (fixed-axis roll, pitch, yaw:
    /// `R = Rz(yaw) Ry(pitch) Rx(roll)`).
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        let (sr, cr) = rpy[0].sin_cos();
        let (sp, cp) = rpy[1].sin_cos();
        let (sy, cy) = rpy[2].sin_cos();
        let rot = Matrix3::new(
            cy * cp,
            cy * sp * sr - sy * cr,
            cy * sp * cr + sy * sr,
            sy * cp,
            sy * sp * sr + cy * cr,
            sy * sp * cr - cy * sr,
            -sp,
            cp * sr,
            cp * cr,
        );
        Self { rot, trans: Vector3::from(xyz) }
    }

    /// A rotation of `angle` (rad) about the unit `axis` (Rodrigues' formula).
    #[inline]
    pub fn rotation(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
        let (s, c) = angle.sin_cos();
        let t = 1.0 - c;
        let (x, y, z) = (axis.x, axis.y, axis.z);
        Matrix3::new(
            t * x * x + c,
            t * x * y - s * z,
            t * x * z + s * y,
            t * x * y + s * z,
            t * y * y + c,
            t * y * z - s * x,
            t * x * z - s * y,
            t * y * z + s * x,
            t * z * z + c,
        )
    }

    /// `rot * R(axis, angle)` for a unit `axis`, with fast paths for the coordinate axes
    /// (most URDF joints), where the product only mixes two columns.
    #[inline]
    pub fn rotate_about(rot: &Matrix3<f64>, axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
        // Which coordinate axis, if any: (first column, second column, sign).
        let coordinate = if axis.x == 0.0 && axis.y == 0.0 {
            Some((0, 1, axis.z))
        } else if axis.y == 0.0 && axis.z == 0.0 {
            Some((1, 2, axis.x))
        } else if axis.x == 0.0 && axis.z == 0.0 {
            Some((2, 0, axis.y))
        } else {
            None
        };
        match coordinate {
            Some((a, b, sign)) => {
                let (s, c) = (angle * sign).sin_cos();
                let (ca, cb) = (rot.column(a).into_owned(), rot.column(b).into_owned());
                let mut out = *rot;
                out.set_column(a, &(ca * c + cb * s));
                out.set_column(b, &(cb * c - ca * s));
                out
            }
            None => rot * Self::rotation(axis, angle),
        }
    }

    /// `self * other`: the pose of `other`'s child frame in `self`'s parent frame.
    #[inline]
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose { rot: self.rot * other.rot, trans: self.rot * other.trans + self.trans }
    }

    /// The inverse transform.
    pub fn inverse(&self) -> Pose {
        let rt = self.rot.transpose();
        Pose { rot: rt, trans: -(rt * self.trans) }
    }

    /// Maps a point from the child frame to the parent frame.
    #[inline]
    pub fn transform_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rot * p + self.trans
    }

    /// The 4×4 homogeneous matrix.
    pub fn to_homogeneous(&self) -> Matrix4<f64> {
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.rot);
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.trans);
        m
    }
}
