//! What the planner is asked for: margins, clearance, resolution and budget.

use crate::error::{ErgError, Result};
use crate::geometry::PerClass;

/// The planner's settings (SI units, radians).
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerSettings {
    /// Static safety margin δ per distance class (m): obstacles, humans, self pairs.
    pub delta: PerClass<f64>,
    /// Static margin of the joint ranges (rad): samples stay in
    /// `[q_min + delta_q, q_max − delta_q]`.
    pub delta_q: f64,
    /// Clearance (m) every waypoint and every edge point keeps beyond δ, except the
    /// edges leaving the start and reaching the goal, which keep half the endpoint's
    /// own clearance when that is smaller (a stalled `q_v` is often close to δ).
    pub clearance: f64,
    /// Longest extension of a tree towards a sample (rad, Euclidean).
    pub step: f64,
    /// Wall-clock budget of the search and the shortcutting together (s).
    pub time_budget: f64,
    /// Most samples the search draws.
    pub max_samples: usize,
    /// Shortcut attempts on the found path.
    pub shortcut_attempts: usize,
    /// Seed of the random samples: it fixes the path, unless the time budget cuts the
    /// search or the shortcutting short.
    pub seed: u64,
}

impl Default for PlannerSettings {
    fn default() -> Self {
        PlannerSettings {
            delta: PerClass { obstacles: 0.01, humans: 0.05, self_collision: 0.005 },
            delta_q: 0.05,
            clearance: 0.03,
            step: 0.5,
            time_budget: 1.0,
            max_samples: 20_000,
            shortcut_attempts: 200,
            seed: 0,
        }
    }
}

impl PlannerSettings {
    /// Checks every value: margins ≥ 0, clearance, step and budget > 0, finite.
    pub fn validate(&self) -> Result<()> {
        let d = &self.delta;
        for (name, x) in [("delta (obstacles)", d.obstacles), ("delta (humans)", d.humans), ("delta (self)", d.self_collision), ("delta_q", self.delta_q)] {
            if !(x.is_finite() && x >= 0.0) {
                return Err(ErgError::Invalid(format!("planner {name} must be finite and >= 0, got {x}")));
            }
        }
        for (name, x) in [("clearance", self.clearance), ("step", self.step), ("time_budget", self.time_budget)] {
            if !(x.is_finite() && x > 0.0) {
                return Err(ErgError::Invalid(format!("planner {name} must be finite and > 0, got {x}")));
            }
        }
        if self.max_samples == 0 {
            return Err(ErgError::Invalid("planner max_samples must be >= 1".into()));
        }
        Ok(())
    }
}
