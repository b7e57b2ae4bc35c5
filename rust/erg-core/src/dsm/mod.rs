//! The trajectory-based dynamic safety margin (docs/method.md §7–§9).
//!
//! With the applied reference `q_v` held, the PD+g closed loop is predicted from the
//! measured state by symplectic Euler; every sample is checked against every
//! constraint class, and the margin `Δ = max(0, min_c κ_c min_k margin_c(k))` says how
//! fast `q_v` may move.

mod closed_loop;
mod distance_bounds;
mod energy;
mod evaluate;
mod lever;
mod pair_screen;
mod report;
mod settings;

pub use energy::energy_threshold;
pub use evaluate::{Dsm, Trajectory};
pub use lever::{lever_arms, self_lever_sum, shape_lever_arms};
pub use report::{Class, DsmReport, CLASSES};
pub use settings::{ClassGains, DsmSettings, EnergyMax, Mode};
