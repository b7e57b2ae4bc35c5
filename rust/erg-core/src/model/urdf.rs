//! Building a [`Model`] from a URDF document with urdf-rs.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Vector3};

use super::model::{CollisionElement, CollisionGeometry, Frame, Joint, JointKind, Model};
use super::package::resolve_uri;
use crate::error::{ErgError, Result};
use crate::spatial::{Inertia, Pose};

fn urdf_pose(p: &urdf_rs::Pose) -> Pose {
    Pose::from_xyz_rpy(p.xyz.0, p.rpy.0)
}

/// `+inf` for URDF's "0 = unspecified" limits.
fn limit_or_inf(v: f64) -> f64 {
    if v > 0.0 {
        v
    } else {
        f64::INFINITY
    }
}

fn link_inertia(link: &urdf_rs::Link) -> Result<Inertia> {
    let inl = &link.inertial;
    let t = &inl.inertia;
    let vals = [inl.mass.value, t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz];
    if vals.iter().any(|v| !v.is_finite()) || inl.mass.value < 0.0 {
        return Err(ErgError::Urdf(format!("link '{}' has a non-finite or negative inertial", link.name)));
    }
    let local = Matrix3::new(t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz);
    let origin = urdf_pose(&inl.origin);
    Ok(Inertia {
        mass: inl.mass.value,
        com: origin.trans,
        rot_inertia: origin.rot * local * origin.rot.transpose(),
    })
}

fn collision_geometry(
    g: &urdf_rs::Geometry,
    link: &str,
    base_dir: Option<&Path>,
    package_dirs: &[PathBuf],
) -> Result<CollisionGeometry> {
    let positive = |what: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(ErgError::Urdf(format!("collision {what} of link '{link}' must be > 0, got {v}")))
        }
    };
    Ok(match g {
        urdf_rs::Geometry::Sphere { radius } => CollisionGeometry::Sphere { radius: positive("radius", *radius)? },
        urdf_rs::Geometry::Cylinder { radius, length } => CollisionGeometry::Cylinder {
            radius: positive("radius", *radius)?,
            length: positive("length", *length)?,
        },
        urdf_rs::Geometry::Capsule { radius, length } => CollisionGeometry::Capsule {
            radius: positive("radius", *radius)?,
            length: positive("length", *length)?,
        },
        urdf_rs::Geometry::Box { size } => CollisionGeometry::Box {
            size: [positive("box size", size[0])?, positive("box size", size[1])?, positive("box size", size[2])?],
        },
        urdf_rs::Geometry::Mesh { filename, scale } => CollisionGeometry::Mesh {
            uri: filename.clone(),
            path: resolve_uri(filename, base_dir, package_dirs).ok(),
            scale: scale.map(|s| s.0).unwrap_or([1.0; 3]),
        },
    })
}

impl Model {
    /// Reads a URDF file.
    ///
    /// # Arguments
    /// * `path` - the URDF file.
    /// * `locked` - joints frozen at the given value (rad or m); they become fixed.
    /// * `ee_frame` - the end-effector link; `None`: the last link in tree order.
    /// * `package_dirs` - extra folders for `package://` mesh URIs.
    pub fn from_urdf_file(
        path: &Path,
        locked: &[(String, f64)],
        ee_frame: Option<&str>,
        package_dirs: &[PathBuf],
    ) -> Result<Model> {
        let xml = std::fs::read_to_string(path)
            .map_err(|e| ErgError::Io(format!("cannot read URDF '{}': {e}", path.display())))?;
        Self::from_urdf_str(&xml, path.parent(), locked, ee_frame, package_dirs)
    }

    /// Parses a URDF document; see [`Model::from_urdf_file`]. `base_dir` is the folder
    /// relative resource paths are resolved against.
    pub fn from_urdf_str(
        xml: &str,
        base_dir: Option<&Path>,
        locked: &[(String, f64)],
        ee_frame: Option<&str>,
        package_dirs: &[PathBuf],
    ) -> Result<Model> {
        let robot = urdf_rs::read_from_string(xml).map_err(|e| ErgError::Urdf(e.to_string()))?;
        build(&robot, base_dir, locked, ee_frame, package_dirs)
    }
}

/// Where the child link of URDF joint `j` sits: on a new body if `j` is actuated, on
/// the parent's body otherwise (fixed, or locked at its value).
///
/// # Arguments
/// * `origin` - the joint origin in the frame of `parent`.
///
/// # Returns
/// The child link's body and its pose in that body's frame.
fn place_link(
    j: &urdf_rs::Joint,
    parent: Option<usize>,
    origin: Pose,
    locked: &[(String, f64)],
    joints: &mut Vec<Joint>,
    inertias: &mut Vec<Inertia>,
) -> Result<(Option<usize>, Pose)> {
    use urdf_rs::JointType as T;
    let kind = match j.joint_type {
        T::Fixed => return Ok((parent, origin)),
        T::Revolute | T::Continuous => JointKind::Revolute,
        T::Prismatic => JointKind::Prismatic,
        ref other => {
            return Err(ErgError::Urdf(format!(
                "joint '{}' has unsupported type {other:?} (revolute, continuous, prismatic and fixed are)",
                j.name
            )))
        }
    };
    let axis = Vector3::from(j.axis.xyz.0);
    if !(axis.iter().all(|v| v.is_finite()) && axis.norm() > 1e-12) {
        return Err(ErgError::Urdf(format!("joint '{}' has a zero or non-finite axis", j.name)));
    }
    let axis = axis.normalize();
    if let Some((_, value)) = locked.iter().find(|(n, _)| n == &j.name) {
        if !value.is_finite() {
            return Err(ErgError::NonFinite("locked joint value"));
        }
        let motion = match kind {
            JointKind::Revolute => Pose { rot: Pose::rotation(&axis, *value), trans: Vector3::zeros() },
            JointKind::Prismatic => Pose { rot: Matrix3::identity(), trans: axis * *value },
        };
        return Ok((parent, origin.compose(&motion)));
    }
    let continuous = j.joint_type == T::Continuous;
    let (q_min, q_max) = if continuous { (f64::NEG_INFINITY, f64::INFINITY) } else { (j.limit.lower, j.limit.upper) };
    if !(q_min <= q_max) {
        return Err(ErgError::Urdf(format!("joint '{}' has its lower limit above its upper limit", j.name)));
    }
    joints.push(Joint {
        name: j.name.clone(),
        kind,
        parent,
        placement: origin,
        axis,
        q_min,
        q_max,
        dq_max: limit_or_inf(j.limit.velocity),
        tau_max: limit_or_inf(j.limit.effort),
        continuous,
    });
    inertias.push(Inertia::zero());
    Ok((Some(joints.len() - 1), Pose::identity()))
}

fn build(
    robot: &urdf_rs::Robot,
    base_dir: Option<&Path>,
    locked: &[(String, f64)],
    ee_frame: Option<&str>,
    package_dirs: &[PathBuf],
) -> Result<Model> {
    if robot.links.is_empty() {
        return Err(ErgError::Urdf("the robot has no links".into()));
    }
    let link_index: HashMap<&str, usize> =
        robot.links.iter().enumerate().map(|(i, l)| (l.name.as_str(), i)).collect();
    if link_index.len() != robot.links.len() {
        return Err(ErgError::Urdf("duplicate link names".into()));
    }
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
    let mut has_parent = vec![false; robot.links.len()];
    for (ji, j) in robot.joints.iter().enumerate() {
        let p = *link_index
            .get(j.parent.link.as_str())
            .ok_or_else(|| ErgError::Urdf(format!("joint '{}' has unknown parent link '{}'", j.name, j.parent.link)))?;
        let c = *link_index
            .get(j.child.link.as_str())
            .ok_or_else(|| ErgError::Urdf(format!("joint '{}' has unknown child link '{}'", j.name, j.child.link)))?;
        if has_parent[c] {
            return Err(ErgError::Urdf(format!("link '{}' has two parent joints", j.child.link)));
        }
        has_parent[c] = true;
        children[p].push(ji);
    }
    for (name, _) in locked {
        if !robot.joints.iter().any(|j| &j.name == name) {
            return Err(ErgError::UnknownName { kind: "joint", name: name.clone() });
        }
    }
    let roots: Vec<usize> = (0..robot.links.len()).filter(|&i| !has_parent[i]).collect();
    if roots.len() != 1 {
        return Err(ErgError::Urdf(format!("expected one root link, found {}", roots.len())));
    }

    let mut joints: Vec<Joint> = Vec::new();
    let mut inertias: Vec<Inertia> = Vec::new();
    let mut frames: Vec<Frame> = Vec::new();
    let mut collisions: Vec<CollisionElement> = Vec::new();
    // Depth-first walk. Each entry: a link, the joint that leads to it (None for the
    // root), the body of that joint's parent link and the joint origin in its frame.
    // Bodies get their index when popped, so they come in depth-first order.
    let mut stack: Vec<(usize, Option<usize>, Option<usize>, Pose)> = vec![(roots[0], None, None, Pose::identity())];
    let mut visited = 0usize;
    while let Some((li, via, parent, origin)) = stack.pop() {
        visited += 1;
        let (body, pose) = match via {
            None => (None, Pose::identity()),
            Some(ji) => place_link(&robot.joints[ji], parent, origin, locked, &mut joints, &mut inertias)?,
        };
        let link = &robot.links[li];
        frames.push(Frame { name: link.name.clone(), body, placement: pose });
        let inertia = link_inertia(link)?.transformed(&pose);
        if let Some(b) = body {
            inertias[b] = inertias[b].combined(&inertia);
        }
        for c in &link.collision {
            collisions.push(CollisionElement {
                link: link.name.clone(),
                body,
                placement: pose.compose(&urdf_pose(&c.origin)),
                geometry: collision_geometry(&c.geometry, &link.name, base_dir, package_dirs)?,
            });
        }
        // Reverse so that the first child joint in the file is visited first.
        for &ji in children[li].iter().rev() {
            let j = &robot.joints[ji];
            let child = link_index[j.child.link.as_str()];
            stack.push((child, Some(ji), body, pose.compose(&urdf_pose(&j.origin))));
        }
    }
    if visited != robot.links.len() {
        return Err(ErgError::Urdf("the links do not form one tree".into()));
    }
    if joints.is_empty() {
        return Err(ErgError::Urdf("the robot has no actuated joint".into()));
    }
    let ee = match ee_frame {
        Some(name) => frames
            .iter()
            .position(|f| f.name == name)
            .ok_or_else(|| ErgError::UnknownName { kind: "frame", name: name.to_string() })?,
        // The last link on the last body: the tip of the last chain (UR's tool0).
        None => frames.iter().rposition(|f| f.body == Some(joints.len() - 1)).unwrap_or(frames.len() - 1),
    };
    let supports = (0..joints.len())
        .map(|b| {
            let mut chain = vec![b];
            while let Some(p) = joints[*chain.last().unwrap()].parent {
                chain.push(p);
            }
            chain.reverse();
            chain
        })
        .collect();
    Ok(Model {
        name: robot.name.clone(),
        joints,
        inertias,
        frames,
        collisions,
        gravity: Vector3::new(0.0, 0.0, -9.81),
        ee_frame: ee,
        supports,
    })
}
