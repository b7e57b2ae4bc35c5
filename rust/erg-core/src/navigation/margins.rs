//! The influence margins frozen when the target is set.

use crate::error::{check_vector, ErgError, Result};

/// One pair's margins, taken from the target's clearance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairMargin {
    /// The pair's influence margin ζ_j at the target (m): its class's ζ_c, or less for a
    /// pair the target is closer than ζ_c to.
    pub zeta: f64,
    /// Its class's influence margin ζ_c (m), ≥ `zeta`: no pair farther is active.
    pub zeta_class: f64,
    /// Its class's safety margin δ_c (m), < `zeta`: the repulsion is 1 at δ_c.
    pub delta: f64,
    /// Whether `zeta` grows back towards ζ_c away from the target (a reduced margin).
    pub grows: bool,
    /// Whether the pair's repulsion is *held*: its margin is not relative to the target
    /// (the people's), so it may not vanish at the target.
    pub held: bool,
}

/// Every pair's and every joint side's margins, and what they were taken for: the
/// target and the scene's layout.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TargetMargins {
    pub(super) pairs: Vec<PairMargin>,
    /// Per joint, ζ of the lower and of the upper side (rad).
    pub(super) zeta_low: Vec<f64>,
    pub(super) zeta_high: Vec<f64>,
    target: Vec<f64>,
    layout: Option<u64>,
    set: bool,
}

impl TargetMargins {
    /// Replaces the margins.
    ///
    /// # Arguments
    /// * `target` - the target `q_r` they were taken at (`nq`, finite).
    /// * `layout` - the layout stamp of the scene they were taken in (`None`: no scene).
    /// * `pairs` - one per pair, in the distance evaluation's order; finite, with
    ///   `delta < zeta <= zeta_class`.
    /// * `zeta_low`, `zeta_high` - per joint (`nq`), finite and > `delta_q`.
    ///
    /// # Returns
    /// An error, leaving the margins unchanged, if an argument is out of its range.
    ///
    /// # Performance
    /// Allocates only when there are more pairs than ever before.
    pub fn set(
        &mut self,
        target: &[f64],
        layout: Option<u64>,
        pairs: &[PairMargin],
        zeta_low: &[f64],
        zeta_high: &[f64],
        delta_q: f64,
    ) -> Result<()> {
        let n = target.len();
        check_vector("q_r", target, n)?;
        check_vector("zeta_low", zeta_low, n)?;
        check_vector("zeta_high", zeta_high, n)?;
        for (side, zeta) in [("zeta_low", zeta_low), ("zeta_high", zeta_high)] {
            if let Some(i) = zeta.iter().position(|&z| z <= delta_q) {
                return Err(ErgError::Invalid(format!("{side}[{i}] = {} must be > delta_q = {delta_q}", zeta[i])));
            }
        }
        for (k, p) in pairs.iter().enumerate() {
            let finite = p.zeta.is_finite() && p.zeta_class.is_finite() && p.delta.is_finite();
            if !(finite && p.delta < p.zeta && p.zeta <= p.zeta_class) {
                return Err(ErgError::Invalid(format!(
                    "pair {k}: margins must be finite with delta < zeta <= zeta_class, got {} < {} <= {}",
                    p.delta, p.zeta, p.zeta_class
                )));
            }
        }
        for (dst, src) in [(&mut self.target, target), (&mut self.zeta_low, zeta_low), (&mut self.zeta_high, zeta_high)] {
            dst.clear();
            dst.extend_from_slice(src);
        }
        self.pairs.clear();
        self.pairs.extend_from_slice(pairs);
        self.layout = layout;
        self.set = true;
        Ok(())
    }

    /// Whether the margins were taken at `q_r` (entry by entry, `==`) in a scene of
    /// this layout: if not, the target must be set again.
    pub fn is_current(&self, q_r: &[f64], layout: Option<u64>) -> bool {
        self.set && self.layout == layout && self.target.len() == q_r.len() && self.target.iter().zip(q_r).all(|(a, b)| a == b)
    }

    /// The number of pairs the margins are for.
    pub fn pair_count(&self) -> usize {
        self.pairs.len()
    }
}
