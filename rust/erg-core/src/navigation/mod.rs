//! The navigation field ρ(q_v, q_r): the direction in which the governor moves the
//! applied reference (docs/method.md §5).
//!
//! `ρ = σ · (ρ_att + ρ_q + ρ_rep + ρ_circ)`: attraction to the target, joint-range and
//! distance repulsion with influence margins frozen at the target ([`TargetMargins`]),
//! and a circulation tangent to every active constraint ([`Circulation`]). The margins
//! are computed when the target is set (not per tick); [`NavigationField::evaluate`]
//! is the per-tick part, reading the distances of a [`PairDistances`] (e.g. a
//! [`DistanceWorkspace`](crate::geometry::DistanceWorkspace) after
//! [`distances`](crate::geometry::distances)) without allocating.

mod circulation;
mod field;
mod margins;
mod pairs;
mod settings;

pub use circulation::Circulation;
pub use field::{FieldValue, NavigationField};
pub use margins::{PairMargin, TargetMargins};
pub use pairs::PairDistances;
pub use settings::FieldSettings;
