/// The largest closed-loop energy level whose sublevel set provably keeps the joint
/// ranges and the distances around `q_v` (the automatic `E_max`).
///
/// With `q_v` constant and exact gravity compensation, the PD+g closed loop has
/// `E = ½ q̇ᵀ M(q) q̇ + ½ eᵀ K_P e`, `e = q_v − q`, and `Ė = −q̇ᵀ K_D q̇ ≤ 0` (skew
/// symmetry of `Ṁ − 2C`), so `{E ≤ E_max}` is invariant. Inside it:
///
/// * joint ranges: `½ K_P,i e_i² ≤ E`, so `|e_i| ≤ √(2E / K_P,i)`; the range with
///   margin `δ_q` holds if `E ≤ ½ K_P,i d_i²`, `d_i = min(q_v,i − q_min,i,
///   q_max,i − q_v,i) − δ_q`, for every `i`;
/// * distances: along the joint-space segment from `q_v` to `q`, every robot point
///   moves at most `Σ_j r_j |e_j|` ([`lever_arms`](super::lever_arms)), and by
///   Cauchy–Schwarz `Σ_j r_j |e_j| ≤ √(Σ_j r_j² / K_P,j) · √(eᵀ K_P e) ≤ √(2E · Σ_j
///   r_j² / K_P,j)`. A robot–obstacle distance `d_o(q_v) − δ_o` is kept if
///   `E ≤ (d_o − δ_o)² / (2 Σ r²/K_P)`;
/// * self pairs: only the joints that move one shape of a pair but not the other change
///   its distance ([`self_lever_sum`](super::self_lever_sum)), so the same argument
///   over those joints keeps every self distance `≥ d_s − δ_s` if
///   `E ≤ (d_s − δ_s)² / (2 L_s)`, `L_s` the largest such sum over the pairs.
///
/// The threshold is the minimum of these (0 if `q_v` itself violates one). Moving
/// obstacles are taken where they are now: the terminal set is invariant only while
/// they stay there.
///
/// # Arguments
/// * `kp` - proportional gains, dimension `nq`.
/// * `range_margin` - the per-joint `d_i` (rad), dimension `nq`.
/// * `lever_sum` - `Σ_j r_j² / K_P,j` (m²/J).
/// * `self_lever_sum` - `L_s` (m²/J).
/// * `obstacle_margin`, `self_margin` - `d_o − δ_o` and `d_s − δ_s` at `q_v` (m),
///   `+inf` when there is no such pair.
pub fn energy_threshold(
    kp: &[f64],
    range_margin: impl Iterator<Item = f64>,
    lever_sum: f64,
    self_lever_sum: f64,
    obstacle_margin: f64,
    self_margin: f64,
) -> f64 {
    let mut e = f64::INFINITY;
    for (k, d) in kp.iter().zip(range_margin) {
        e = e.min(if d > 0.0 { 0.5 * k * d * d } else { 0.0 });
    }
    for (margin, sum) in [(obstacle_margin, lever_sum), (self_margin, self_lever_sum)] {
        // +inf: no such pair; −inf or NaN (a degenerate distance) gives 0.
        if margin != f64::INFINITY {
            e = e.min(if margin > 0.0 { margin * margin / (2.0 * sum) } else { 0.0 });
        }
    }
    e
}
