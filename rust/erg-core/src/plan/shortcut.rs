//! Path shortening by random shortcuts within validity.

use std::time::Instant;

use super::rng::Rng;
use super::validity::Validity;
use crate::error::Result;

/// The point at arc length `s` along `path` (Euclidean), and the index of the edge it
/// lies on (`path[i] → path[i + 1]`).
fn point_at(path: &[Vec<f64>], cumulative: &[f64], s: f64) -> (usize, Vec<f64>) {
    let i = cumulative.partition_point(|&c| c <= s).saturating_sub(1).min(path.len() - 2);
    let len = cumulative[i + 1] - cumulative[i];
    let t = if len > 0.0 { ((s - cumulative[i]) / len).clamp(0.0, 1.0) } else { 0.0 };
    (i, path[i].iter().zip(&path[i + 1]).map(|(a, b)| a + t * (b - a)).collect())
}

/// Shortens a valid `path` in place: `attempts` times, two random points along it
/// (anywhere on its edges) are joined by a straight edge if that edge is valid, and
/// the stretch between them is dropped; a last pass removes every waypoint whose two
/// neighbours see each other. The ends stay where they are, and every edge stays valid
/// (a point on a valid edge is valid, and each new edge is checked).
///
/// # Returns
/// An error only for malformed input.
pub fn shortcut(path: &mut Vec<Vec<f64>>, validity: &mut Validity<'_>, attempts: usize, deadline: Instant, rng: &mut Rng) -> Result<()> {
    for _ in 0..attempts {
        if path.len() < 3 || Instant::now() >= deadline {
            break;
        }
        let mut cumulative = vec![0.0];
        for w in path.windows(2) {
            let d = w[0].iter().zip(&w[1]).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
            cumulative.push(cumulative.last().copied().unwrap_or(0.0) + d);
        }
        let total = cumulative[cumulative.len() - 1];
        let (s1, s2) = (rng.range(0.0, total), rng.range(0.0, total));
        let (s1, s2) = (s1.min(s2), s1.max(s2));
        let ((i, p), (j, r)) = (point_at(path, &cumulative, s1), point_at(path, &cumulative, s2));
        // Worth it only if it skips at least one waypoint.
        if j <= i {
            continue;
        }
        if validity.edge(&p, &r)? {
            path.splice(i + 1..=j, [p, r]);
        }
    }
    let mut k = 1;
    while k + 1 < path.len() && Instant::now() < deadline {
        if validity.edge(&path[k - 1], &path[k + 1])? {
            path.remove(k);
        } else {
            k += 1;
        }
    }
    Ok(())
}
