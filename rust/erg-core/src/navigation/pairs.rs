//! What the field reads of the distance evaluation at q_v.

use crate::geometry::DistanceWorkspace;

/// The signed distances and joint-space gradients of a fixed, ordered set of pairs
/// (the field's margins are matched to the pairs by their position in that order).
pub trait PairDistances {
    /// Number of pairs.
    fn count(&self) -> usize;
    /// Signed distance of pair `k` (m); NaN if `k` is not below [`count`](Self::count).
    fn distance(&self, k: usize) -> f64;
    /// Joint-space gradient `∇_q d` of pair `k` (m/rad, `nq`); empty if `k` is not
    /// below [`count`](Self::count).
    fn gradient(&self, k: usize) -> &[f64];
}

/// Every pair of the last [`distances`](crate::geometry::distances), in its order.
impl PairDistances for DistanceWorkspace {
    fn count(&self) -> usize {
        self.results().len()
    }

    fn distance(&self, k: usize) -> f64 {
        self.results().get(k).map_or(f64::NAN, |r| r.distance)
    }

    fn gradient(&self, k: usize) -> &[f64] {
        if k < self.results().len() {
            DistanceWorkspace::gradient(self, k)
        } else {
            &[]
        }
    }
}
