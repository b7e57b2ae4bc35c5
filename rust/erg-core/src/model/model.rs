use std::path::PathBuf;

use nalgebra::Vector3;

use super::MAX_MAGNITUDE;
use crate::error::{check_vector, ErgError, Result};
use crate::spatial::{Inertia, Pose};

/// How an actuated joint moves its child body.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis (URDF `revolute` and `continuous`); coordinate in rad.
    Revolute,
    /// Translation along the axis (URDF `prismatic`); coordinate in m.
    Prismatic,
}

/// One actuated joint, and the rigid body it moves (they share an index).
///
/// The body frame is the joint's child-link frame: `placement * motion(q)` in the
/// parent body's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// URDF joint name.
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Index of the parent body, `None` for the fixed base.
    pub parent: Option<usize>,
    /// Pose of the joint frame at `q = 0` in the parent body frame.
    pub placement: Pose,
    /// Unit joint axis in the joint frame, dimension 3.
    pub axis: Vector3<f64>,
    /// Lower position limit (rad or m), `-inf` for continuous joints.
    pub q_min: f64,
    /// Upper position limit (rad or m), `+inf` for continuous joints.
    pub q_max: f64,
    /// Speed limit (rad/s or m/s); `+inf` when the URDF gives 0 (unspecified).
    pub dq_max: f64,
    /// Effort limit (N·m or N); `+inf` when the URDF gives 0 (unspecified).
    pub tau_max: f64,
    /// Whether the URDF joint is `continuous` (unbounded revolute).
    pub continuous: bool,
}

/// A named frame rigidly attached to a body: every URDF link is one.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// URDF link name.
    pub name: String,
    /// Body the frame is attached to, `None` for the fixed base.
    pub body: Option<usize>,
    /// Pose of the frame in the body frame.
    pub placement: Pose,
}

/// The geometry of one URDF `<collision>` element.
#[derive(Debug, Clone, PartialEq)]
pub enum CollisionGeometry {
    /// Sphere of the given radius (m).
    Sphere {
        /// Radius (m).
        radius: f64,
    },
    /// Cylinder along the local z axis, centred at the origin.
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Full length (m).
        length: f64,
    },
    /// Capsule along the local z axis, centred at the origin.
    Capsule {
        /// Radius (m).
        radius: f64,
        /// Length of the segment between the two sphere centres (m).
        length: f64,
    },
    /// Box centred at the origin.
    Box {
        /// Full side lengths (m), dimension 3.
        size: [f64; 3],
    },
    /// A mesh file. Resolution is attempted at load time but a missing file is not an
    /// error there: dynamics do not need it.
    Mesh {
        /// The URDF's `filename` attribute.
        uri: String,
        /// The resolved file, if it was found.
        path: Option<PathBuf>,
        /// Per-axis scale, dimension 3.
        scale: [f64; 3],
    },
}

/// One URDF `<collision>` element, placed on its body.
#[derive(Debug, Clone, PartialEq)]
pub struct CollisionElement {
    /// The URDF link that declares it.
    pub link: String,
    /// Body it moves with, `None` for the fixed base.
    pub body: Option<usize>,
    /// Pose of the geometry in the body frame.
    pub placement: Pose,
    /// The shape.
    pub geometry: CollisionGeometry,
}

/// A serial or tree-shaped robot with a fixed base: joints, body inertias and frames.
///
/// A `Model` never changes once built; algorithms write into a [`Data`](super::Data).
/// Bodies are numbered like their joints, in URDF depth-first tree order, so a
/// parent's index is always smaller than its child's.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// The URDF robot name.
    pub name: String,
    /// Actuated joints, `nq` of them.
    pub joints: Vec<Joint>,
    /// Body inertias in body frames (links joined by fixed or locked joints merged), `nq`.
    pub inertias: Vec<Inertia>,
    /// Every URDF link frame.
    pub frames: Vec<Frame>,
    /// The URDF's collision elements.
    pub collisions: Vec<CollisionElement>,
    /// Gravity in the world frame (m/s²), dimension 3.
    pub gravity: Vector3<f64>,
    /// Index into `frames` of the end-effector frame.
    pub ee_frame: usize,
    /// For each body, the bodies from the root to it (itself included), in order.
    pub supports: Vec<Vec<usize>>,
}

impl Model {
    /// Number of actuated joints (configuration dimension).
    pub fn nq(&self) -> usize {
        self.joints.len()
    }

    /// Index of the frame called `name`.
    pub fn frame_index(&self, name: &str) -> Result<usize> {
        self.frames
            .iter()
            .position(|f| f.name == name)
            .ok_or_else(|| ErgError::UnknownName { kind: "frame", name: name.to_string() })
    }

    /// Whether body `ancestor` is on the path from the root to body `body` (or is it).
    #[inline]
    pub fn supports_body(&self, ancestor: usize, body: usize) -> bool {
        self.supports[body].contains(&ancestor)
    }

    /// A new model with a rigid payload fixed to the end-effector frame's body.
    ///
    /// # Arguments
    /// * `mass` - payload mass (kg), ≥ 0 (all three at most
    ///   [`MAX_MAGNITUDE`](super::MAX_MAGNITUDE) in magnitude).
    /// * `com` - payload centre of mass in the end-effector frame (m).
    /// * `rot_inertia` - rotational inertia about the centre of mass, end-effector axes
    ///   (kg·m²), row-major 3×3, symmetric positive semi-definite.
    pub fn with_payload(&self, mass: f64, com: [f64; 3], rot_inertia: [f64; 9]) -> Result<Model> {
        if !(mass >= 0.0 && mass <= MAX_MAGNITUDE) {
            return Err(ErgError::Invalid(format!("payload mass must be >= 0 and <= {MAX_MAGNITUDE:e} kg, got {mass}")));
        }
        check_vector("payload com", &com, 3)?;
        check_vector("payload inertia", &rot_inertia, 9)?;
        // Bounded like a URDF's numbers, so that the dynamics cannot overflow.
        for (what, v) in [("payload com", &com[..]), ("payload inertia", &rot_inertia[..])] {
            if v.iter().any(|x| x.abs() > MAX_MAGNITUDE) {
                return Err(ErgError::Invalid(format!("{what} entries must be at most {MAX_MAGNITUDE:e} in magnitude, got {v:?}")));
            }
        }
        let i = nalgebra::Matrix3::from_row_slice(&rot_inertia);
        if (i - i.transpose()).amax() > 1e-12 * (1.0 + i.amax()) {
            return Err(ErgError::Invalid("payload inertia must be symmetric".into()));
        }
        if i.symmetric_eigenvalues().min() < -1e-12 {
            return Err(ErgError::Invalid("payload inertia must be positive semi-definite".into()));
        }
        let frame = &self.frames[self.ee_frame];
        let body = frame.body.ok_or_else(|| {
            ErgError::Invalid("the end-effector frame is on the fixed base: a payload there has no effect".into())
        })?;
        let payload = Inertia { mass, com: Vector3::from(com), rot_inertia: i }.transformed(&frame.placement);
        let mut model = self.clone();
        model.inertias[body] = model.inertias[body].combined(&payload);
        Ok(model)
    }
}
