//! The navigation field's parameters.

use crate::error::{ErgError, Result};

/// The parameters of [`NavigationField`](super::NavigationField) that are not frozen at
/// the target (`[navigation]` of the configuration).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldSettings {
    /// Smoothing radius η of the attraction (rad), > 0.
    pub eta: f64,
    /// Static safety margin δ_q of the joint ranges (rad), ≥ 0: the joint-range
    /// repulsion is 1 at δ_q from a limit.
    pub delta_q: f64,
    /// Gain of the circulation, ≥ 0; 0 disables it.
    pub circulation: f64,
    /// β ≥ 0: how fast a reduced pair margin grows back to its class's ζ away from the
    /// target.
    pub margin_growth: f64,
}

impl FieldSettings {
    /// Checks the ranges above.
    ///
    /// # Returns
    /// An error naming the first parameter out of its range.
    pub fn validate(&self) -> Result<()> {
        let checks = [
            ("eta", self.eta, self.eta > 0.0),
            ("delta_q", self.delta_q, self.delta_q >= 0.0),
            ("circulation", self.circulation, self.circulation >= 0.0),
            ("margin_growth", self.margin_growth, self.margin_growth >= 0.0),
        ];
        for (name, v, ok) in checks {
            if !(ok && v.is_finite()) {
                return Err(ErgError::Invalid(format!("[navigation] {name} out of range: {v}")));
            }
        }
        Ok(())
    }
}
