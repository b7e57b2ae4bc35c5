//! Joint-space path planning for what the navigation field cannot escape.
//!
//! The navigation field is local: in clutter it has equilibria short of the target
//! (a target straight behind a post, an arm folded around a sphere). [`plan`] finds a
//! collision-free joint-space path with clearance between two admissible
//! configurations by bidirectional RRT-Connect, then shortens it by shortcutting; the
//! governor follows its waypoints as successive targets while the dynamic safety
//! margin keeps filtering every tick, so the path needs clearance, not exactness.
//!
//! - [`PlannerSettings`]: margins, clearance, step, budget, seed.
//! - [`Validity`]: what a valid configuration and a valid edge are, checked with the
//!   distance workspace and the lever-arm bound (conservative advancement).
//! - [`rrt_connect`]: the search; [`shortcut`]: the path shortening; [`Rng`]: the seeded
//!   random numbers both draw.
//! - [`plan`]: both, and the waypoints' clearances, as a [`Plan`].

mod planner;
mod rng;
mod rrt_connect;
mod settings;
mod shortcut;
mod validity;

pub use planner::{plan, Plan, PlanStatus};
pub use rng::Rng;
pub use rrt_connect::{rrt_connect, Search};
pub use settings::PlannerSettings;
pub use shortcut::shortcut;
pub use validity::Validity;
