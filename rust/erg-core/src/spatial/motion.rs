use nalgebra::Vector3;

/// A spatial motion vector (twist or spatial acceleration) expressed at the world
/// origin with world-aligned axes: `[linear; angular]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    /// Linear part: velocity of the body-fixed point at the world origin (m/s).
    pub lin: Vector3<f64>,
    /// Angular part (rad/s).
    pub ang: Vector3<f64>,
}

/// A spatial force vector expressed at the world origin: `[force; moment]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Force {
    /// Force (N).
    pub lin: Vector3<f64>,
    /// Moment about the world origin (N·m).
    pub ang: Vector3<f64>,
}

impl Motion {
    /// The zero motion.
    pub fn zero() -> Self {
        Self::default()
    }

    /// `self × m`, the motion cross product.
    #[inline]
    pub fn cross(&self, m: &Motion) -> Motion {
        Motion {
            lin: self.ang.cross(&m.lin) + self.lin.cross(&m.ang),
            ang: self.ang.cross(&m.ang),
        }
    }

    /// `self ×* f`, the force cross product (dual of [`Motion::cross`]).
    #[inline]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force { lin: self.ang.cross(&f.lin), ang: self.lin.cross(&f.lin) + self.ang.cross(&f.ang) }
    }

    /// The power pairing `self · f`.
    #[inline]
    pub fn dot(&self, f: &Force) -> f64 {
        self.lin.dot(&f.lin) + self.ang.dot(&f.ang)
    }

    /// `self * s`.
    #[inline]
    pub fn scale(&self, s: f64) -> Motion {
        Motion { lin: self.lin * s, ang: self.ang * s }
    }

    /// `self + m`.
    #[inline]
    pub fn add(&self, m: &Motion) -> Motion {
        Motion { lin: self.lin + m.lin, ang: self.ang + m.ang }
    }
}

impl Force {
    /// The zero force.
    pub fn zero() -> Self {
        Self::default()
    }

    /// `self += f`.
    #[inline]
    pub fn add_assign(&mut self, f: &Force) {
        self.lin += f.lin;
        self.ang += f.ang;
    }
}
