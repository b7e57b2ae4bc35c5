//! Building a [`Model`] from a URDF document with urdf-rs, after checking that the
//! document is one a robot could have: bounded nesting and size, finite numbers of
//! physical magnitude, non-negative limits, physical inertias, unique names.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Vector3};

use super::model::{CollisionElement, CollisionGeometry, Frame, Joint, JointKind, Model};
use super::package::resolve_uri;
use crate::error::{ErgError, Result};
use crate::spatial::{Inertia, Pose};

/// Deepest XML element nesting accepted. A URDF needs 5 (robot, link, collision,
/// geometry, box), Gazebo extensions a few more; urdf-rs's parser recurses per level
/// and overflows the stack in the tens of thousands, so deeper documents are refused
/// by a non-recursive pre-scan before urdf-rs sees them.
pub const MAX_XML_DEPTH: usize = 64;

/// Most actuated joints a model may have: every workspace holds `nq × nq` matrices and
/// each body keeps its chain to the root, so memory grows as `nq²` (256 joints: about
/// 1 MB per workspace). The safety-margin rollout itself takes at most 32.
pub const MAX_JOINTS: usize = 256;

/// Most links, and most joints, a document may have (fixed ones included), counted
/// before the document is parsed: urdf-rs takes about a second per few thousand.
pub const MAX_LINKS: usize = 4096;

/// Most `<collision>` elements a model may have: self-collision pairs grow as their
/// square, and each pair keeps an `nq`-wide gradient.
pub const MAX_COLLISIONS: usize = 512;

/// Largest magnitude of a URDF number (m, rad, kg, kg·m², N·m, rad/s). Far beyond any
/// robot, small enough that products of a few of them (`m g l`, `m l²` over a chain
/// of [`MAX_JOINTS`] links) stay finite, so a model that loads never computes NaN
/// from its own numbers.
pub const MAX_MAGNITUDE: f64 = 1e9;

/// Relative tolerance of the positive semi-definiteness check (of the principal
/// moments' sum): CAD exports round their tensors.
const INERTIA_TOLERANCE: f64 = 1e-3;
/// Relative tolerance of the triangle-inequality check (of the principal moments'
/// sum). Published URDFs miss it by a few percent (the Allegro hand's finger links by
/// 11 %, which the rollout tests use), which does no numerical harm, unlike an
/// indefinite tensor; a larger excess is refused as a broken tensor.
const TRIANGLE_TOLERANCE: f64 = 0.15;
/// Absolute tolerance of the inertia checks (kg·m²): all-zero tensors written with
/// rounding noise (1e-20) are zero.
const INERTIA_FLOOR: f64 = 1e-12;

/// Checks that every entry of `values` is finite and at most [`MAX_MAGNITUDE`].
///
/// # Arguments
/// * `what` - the element and attribute, e.g. `joint 'j1' <origin xyz>`.
fn check_numbers(what: &dyn Fn() -> String, values: &[f64]) -> Result<()> {
    for (k, &v) in values.iter().enumerate() {
        if !(v.abs() <= MAX_MAGNITUDE) {
            let entry = if values.len() > 1 { format!(" entry {k}") } else { String::new() };
            let why = if v.is_finite() { format!("exceeds {MAX_MAGNITUDE:e} in magnitude") } else { "is not finite".into() };
            return Err(ErgError::Urdf(format!("{}{entry} = {v} {why}", what())));
        }
    }
    Ok(())
}

fn check_origin(owner: &str, p: &urdf_rs::Pose) -> Result<()> {
    check_numbers(&|| format!("{owner} <origin xyz>"), &p.xyz.0)?;
    check_numbers(&|| format!("{owner} <origin rpy>"), &p.rpy.0)
}

fn urdf_pose(p: &urdf_rs::Pose) -> Pose {
    Pose::from_xyz_rpy(p.xyz.0, p.rpy.0)
}

/// `+inf` for URDF's "0 = unspecified" limits (negative ones are refused by `check_joint`).
fn limit_or_inf(v: f64) -> f64 {
    if v > 0.0 {
        v
    } else {
        f64::INFINITY
    }
}

/// Refuses a document nested deeper than [`MAX_XML_DEPTH`] or with more than
/// [`MAX_LINKS`] links or joints, before urdf-rs (whose parser recurses, and takes
/// seconds on tens of thousands of elements) reads it.
///
/// # Performance
/// One pass over the bytes, stopping at the first excess: no recursion, no allocation.
/// It only counts tags (comments, CDATA, declarations and quoted attribute values
/// skipped); whether the document is well formed is urdf-rs's to say.
fn check_xml(xml: &str) -> Result<()> {
    let b = xml.as_bytes();
    let find = |from: usize, pat: &[u8]| b[from..].windows(pat.len()).position(|w| w == pat).map(|k| from + k + pat.len());
    let (mut i, mut depth, mut links, mut joints) = (0usize, 0usize, 0usize, 0usize);
    while let Some(k) = b[i..].iter().position(|&c| c == b'<') {
        i += k + 1;
        let rest = &b[i..];
        if rest.starts_with(b"!--") {
            i = find(i, b"-->").unwrap_or(b.len());
        } else if rest.starts_with(b"![CDATA[") {
            i = find(i, b"]]>").unwrap_or(b.len());
        } else if rest.starts_with(b"?") {
            i = find(i, b"?>").unwrap_or(b.len());
        } else if rest.starts_with(b"!") {
            // A DOCTYPE, with its internal subset if any.
            let subset = rest.iter().position(|&c| c == b'[' || c == b'>').is_some_and(|k| rest[k] == b'[');
            i = if subset { find(i, b"]").and_then(|j| find(j, b">")) } else { find(i, b">") }.unwrap_or(b.len());
        } else if rest.starts_with(b"/") {
            depth = depth.saturating_sub(1);
            i = find(i, b">").unwrap_or(b.len());
        } else {
            let name_end = rest.iter().position(|c| c.is_ascii_whitespace() || *c == b'>' || *c == b'/').unwrap_or(rest.len());
            match &rest[..name_end] {
                b"link" => links += 1,
                b"joint" => joints += 1,
                _ => {}
            }
            // The end of the tag, outside quoted attribute values.
            let mut quote = None;
            let mut j = i;
            while j < b.len() {
                match (quote, b[j]) {
                    (None, b'"' | b'\'') => quote = Some(b[j]),
                    (Some(q), c) if c == q => quote = None,
                    (None, b'>') => break,
                    _ => {}
                }
                j += 1;
            }
            if !(j > i && b[j - 1] == b'/') {
                depth += 1;
            }
            i = (j + 1).min(b.len());
            if depth > MAX_XML_DEPTH {
                return Err(ErgError::Urdf(format!("XML elements nested deeper than {MAX_XML_DEPTH} levels (at byte {i})")));
            }
            if links.max(joints) > MAX_LINKS {
                return Err(ErgError::Urdf(format!("more than {MAX_LINKS} links or joints: not supported")));
            }
        }
    }
    Ok(())
}

/// Checks a link's `<inertial>`: finite numbers, mass ≥ 0, and — if the link moves —
/// a rotational inertia whose principal moments are ≥ 0 and satisfy the triangle
/// inequality (each at most the sum of the other two), as every rigid body's do.
///
/// # Arguments
/// * `moves` - whether the link is on a moving body (a fixed-base link's inertia never
///   enters the dynamics, and robots often give theirs placeholder values).
fn link_inertia(link: &urdf_rs::Link, moves: bool) -> Result<Inertia> {
    let inl = &link.inertial;
    let t = &inl.inertia;
    let owner = format!("link '{}'", link.name);
    check_origin(&format!("{owner} <inertial>"), &inl.origin)?;
    check_numbers(&|| format!("{owner} <mass value>"), &[inl.mass.value])?;
    check_numbers(&|| format!("{owner} <inertia ixx ixy ixz iyy iyz izz>"), &[t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz])?;
    if inl.mass.value < 0.0 {
        return Err(ErgError::Urdf(format!("{owner} <mass value> = {} must be >= 0", inl.mass.value)));
    }
    let local = Matrix3::new(t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz);
    if moves {
        let mut p = local.symmetric_eigenvalues();
        p.as_mut_slice().sort_by(f64::total_cmp);
        let sum = p.iter().map(|x| x.abs()).sum::<f64>();
        if p[0] < -(INERTIA_TOLERANCE * sum + INERTIA_FLOOR) {
            return Err(ErgError::Urdf(format!(
                "{owner} <inertia> is not positive semi-definite (principal moments {:.3e}, {:.3e}, {:.3e} kg·m²)",
                p[0], p[1], p[2]
            )));
        }
        if p[2] > p[0] + p[1] + TRIANGLE_TOLERANCE * sum + INERTIA_FLOOR {
            return Err(ErgError::Urdf(format!(
                "{owner} <inertia> principal moments {:.3e}, {:.3e}, {:.3e} kg·m² violate the triangle inequality \
                 (the largest exceeds the sum of the others): no rigid body has them",
                p[0], p[1], p[2]
            )));
        }
    }
    let origin = urdf_pose(&inl.origin);
    Ok(Inertia { mass: inl.mass.value, com: origin.trans, rot_inertia: origin.rot * local * origin.rot.transpose() })
}

fn collision_geometry(
    g: &urdf_rs::Geometry,
    link: &str,
    base_dir: Option<&Path>,
    package_dirs: &[PathBuf],
) -> Result<CollisionGeometry> {
    let positive = |what: &str, v: f64| {
        if v > 0.0 && v <= MAX_MAGNITUDE {
            Ok(v)
        } else {
            Err(ErgError::Urdf(format!("link '{link}' <collision> {what} = {v} must be > 0 and <= {MAX_MAGNITUDE:e}")))
        }
    };
    Ok(match g {
        urdf_rs::Geometry::Sphere { radius } => CollisionGeometry::Sphere { radius: positive("<sphere radius>", *radius)? },
        urdf_rs::Geometry::Cylinder { radius, length } => CollisionGeometry::Cylinder {
            radius: positive("<cylinder radius>", *radius)?,
            length: positive("<cylinder length>", *length)?,
        },
        urdf_rs::Geometry::Capsule { radius, length } => CollisionGeometry::Capsule {
            radius: positive("<capsule radius>", *radius)?,
            length: positive("<capsule length>", *length)?,
        },
        urdf_rs::Geometry::Box { size } => CollisionGeometry::Box {
            size: [positive("<box size>", size[0])?, positive("<box size>", size[1])?, positive("<box size>", size[2])?],
        },
        urdf_rs::Geometry::Mesh { filename, scale } => {
            let scale = scale.map(|s| s.0).unwrap_or([1.0; 3]);
            check_numbers(&|| format!("link '{link}' <collision> <mesh scale>"), &scale)?;
            CollisionGeometry::Mesh { uri: filename.clone(), path: resolve_uri(filename, base_dir, package_dirs).ok(), scale }
        }
    })
}

impl Model {
    /// Reads a URDF file.
    ///
    /// # Arguments
    /// * `path` - the URDF file (UTF-8).
    /// * `locked` - joints frozen at the given value (rad or m); they become fixed.
    /// * `ee_frame` - the end-effector link; `None`: the last link in tree order.
    /// * `package_dirs` - extra folders for `package://` mesh URIs.
    ///
    /// # Returns
    /// [`ErgError::Io`] if the file cannot be read, [`ErgError::Urdf`] if it is not
    /// UTF-8 or not a valid robot (see [`Model::from_urdf_str`]).
    pub fn from_urdf_file(
        path: &Path,
        locked: &[(String, f64)],
        ee_frame: Option<&str>,
        package_dirs: &[PathBuf],
    ) -> Result<Model> {
        let bytes = std::fs::read(path).map_err(|e| ErgError::Io(format!("cannot read URDF '{}': {e}", path.display())))?;
        let xml = String::from_utf8(bytes).map_err(|e| {
            ErgError::Urdf(format!("URDF '{}' is not UTF-8 text (invalid byte at offset {})", path.display(), e.utf8_error().valid_up_to()))
        })?;
        Self::from_urdf_str(&xml, path.parent(), locked, ee_frame, package_dirs)
    }

    /// Parses a URDF document; see [`Model::from_urdf_file`]. `base_dir` is the folder
    /// relative resource paths are resolved against.
    ///
    /// Refused, with an error naming the element and attribute: XML nested deeper than
    /// [`MAX_XML_DEPTH`]; more than [`MAX_LINKS`] links or joints, [`MAX_JOINTS`]
    /// actuated joints or [`MAX_COLLISIONS`] collisions; a number that is not finite or
    /// exceeds [`MAX_MAGNITUDE`]; a negative effort or velocity limit (0 means
    /// unspecified); a negative mass; a moving link's inertia that is not positive
    /// semi-definite (beyond 0.1 % of its trace) or violates the triangle inequality
    /// (beyond 15 %); duplicate link or joint names; a locked joint that is unknown or
    /// fixed.
    pub fn from_urdf_str(
        xml: &str,
        base_dir: Option<&Path>,
        locked: &[(String, f64)],
        ee_frame: Option<&str>,
        package_dirs: &[PathBuf],
    ) -> Result<Model> {
        check_xml(xml)?;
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
    // Finite and bounded (check_joint): the norm cannot overflow.
    let axis = Vector3::from(j.axis.xyz.0);
    if !(axis.norm() > 1e-12) {
        return Err(ErgError::Urdf(format!("joint '{}' <axis xyz> is zero", j.name)));
    }
    let axis = axis.normalize();
    if let Some((_, value)) = locked.iter().find(|(n, _)| n == &j.name) {
        if !value.is_finite() {
            return Err(ErgError::Invalid(format!("locked joint value of '{}' must be finite, got {value}", j.name)));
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

/// Checks the numbers of a joint (any type): origin, axis and limits finite and
/// bounded, effort and velocity limits ≥ 0.
fn check_joint(j: &urdf_rs::Joint) -> Result<()> {
    let owner = format!("joint '{}'", j.name);
    check_origin(&owner, &j.origin)?;
    check_numbers(&|| format!("{owner} <axis xyz>"), &j.axis.xyz.0)?;
    let l = &j.limit;
    check_numbers(&|| format!("{owner} <limit lower upper effort velocity>"), &[l.lower, l.upper, l.effort, l.velocity])?;
    for (attribute, v) in [("effort", l.effort), ("velocity", l.velocity)] {
        if v < 0.0 {
            return Err(ErgError::Urdf(format!("{owner} <limit {attribute}> = {v} must be >= 0 (0: unspecified)")));
        }
    }
    Ok(())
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
    let mut link_index: HashMap<&str, usize> = HashMap::with_capacity(robot.links.len());
    for (i, l) in robot.links.iter().enumerate() {
        if link_index.insert(l.name.as_str(), i).is_some() {
            return Err(ErgError::Urdf(format!("two links are named '{}'", l.name)));
        }
    }
    let mut joint_names = std::collections::HashSet::with_capacity(robot.joints.len());
    for j in &robot.joints {
        if !joint_names.insert(j.name.as_str()) {
            return Err(ErgError::Urdf(format!("two joints are named '{}'", j.name)));
        }
        check_joint(j)?;
    }
    for (name, _) in locked {
        match robot.joints.iter().find(|j| &j.name == name) {
            None => return Err(ErgError::UnknownName { kind: "joint", name: name.clone() }),
            Some(j) if j.joint_type == urdf_rs::JointType::Fixed => {
                return Err(ErgError::Invalid(format!("locked joint '{name}' is a fixed joint: only moving joints can be locked")))
            }
            Some(_) => {}
        }
    }
    let actuated = robot.joints.iter().filter(|j| j.joint_type != urdf_rs::JointType::Fixed && !locked.iter().any(|(n, _)| n == &j.name)).count();
    if actuated > MAX_JOINTS {
        return Err(ErgError::Urdf(format!("{actuated} moving joints: at most {MAX_JOINTS} are supported")));
    }
    let collisions_count: usize = robot.links.iter().map(|l| l.collision.len()).sum();
    if collisions_count > MAX_COLLISIONS {
        return Err(ErgError::Urdf(format!("{collisions_count} <collision> elements: at most {MAX_COLLISIONS} are supported")));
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
        let inertia = link_inertia(link, body.is_some())?.transformed(&pose);
        if let Some(b) = body {
            inertias[b] = inertias[b].combined(&inertia);
        }
        for c in &link.collision {
            check_origin(&format!("link '{}' <collision>", link.name), &c.origin)?;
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
