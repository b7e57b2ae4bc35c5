//! The robot model (fixed after construction) and its workspace.

mod data;
mod model;
mod package;
mod urdf;

pub use data::Data;
pub use model::{CollisionElement, CollisionGeometry, Frame, Joint, JointKind, Model};
pub use package::resolve_uri;
pub use urdf::{MAX_COLLISIONS, MAX_JOINTS, MAX_LINKS, MAX_MAGNITUDE, MAX_XML_DEPTH};
