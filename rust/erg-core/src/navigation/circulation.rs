//! The circulation: the attraction's part tangent to every active constraint.

/// Singular values of the constraint matrix below this fraction of the largest are
/// rounding, not constraints: their directions are left in the tangent space.
const RANK_TOL: f64 = 1e-9;
/// Below this fraction of the attraction the tangential part is no longer normalized
/// but fades linearly to 0 (continuous where it vanishes, at an equilibrium on a
/// constraint's surface).
const TANGENT_FLOOR: f64 = 0.1;
/// Jacobi sweeps that orthogonalize the rows (quadratic convergence: 5 to 8 suffice for
/// `nq` = 7; the cap only bounds the time of a pathological input).
const MAX_SWEEPS: usize = 64;

/// The constraint rows of one evaluation and the workspace that finds their common
/// tangent space.
///
/// With `N` the `m × nq` matrix of the active constraints' unit directions (rows) and
/// `P = I − N⁺N` the orthogonal projector onto its null space, the circulation is
/// `gain · a_max · ‖ρ_att‖ · t / max(‖t‖, 0.1 ‖ρ_att‖)` with `t = P ρ_att`, and 0 when
/// `N` has rank `nq` (no tangent space left). The rank counts the singular values of
/// `N` above `1e-9` of the largest. They are found exactly as a singular value
/// decomposition would: Householder QR reduces `N` to `nq` rows when `m > nq` (same
/// row space, same singular values), then one-sided Jacobi rotations make the rows
/// mutually orthogonal, so that they are `σ_i v_iᵀ`: their norms are the singular values
/// and their directions the right singular vectors. With `m ≥ nq` a cheap certificate
/// on `R` usually shows full rank first, and the sweeps are skipped.
#[derive(Debug, Clone, Default)]
pub struct Circulation {
    nq: usize,
    /// The rows, `m × nq` row-major.
    rows: Vec<f64>,
}

impl Circulation {
    /// A workspace for `nq` joints, with room for `rows` constraints.
    pub fn new(nq: usize, rows: usize) -> Self {
        Circulation { nq, rows: Vec::with_capacity(rows * nq) }
    }

    /// Makes room for `rows` constraints (allocates only when more than ever before).
    pub fn reserve(&mut self, rows: usize) {
        self.rows.reserve((rows * self.nq).saturating_sub(self.rows.len()));
    }

    /// Forgets the rows.
    pub fn clear(&mut self) {
        self.rows.clear();
    }

    /// The number of rows pushed since the last [`clear`](Self::clear).
    pub fn len(&self) -> usize {
        self.rows.len().checked_div(self.nq).unwrap_or(0)
    }

    /// Whether no row was pushed since the last [`clear`](Self::clear).
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// Row `i` (empty if there is no such row).
    pub fn row(&self, i: usize) -> &[f64] {
        self.rows.get(i * self.nq..(i + 1) * self.nq).unwrap_or(&[])
    }

    /// Adds the constraint row `scale · g` (`g` of `nq` entries; extra entries are
    /// ignored, missing ones are 0).
    ///
    /// # Performance
    /// No allocation within the room made by [`new`](Self::new) or
    /// [`reserve`](Self::reserve).
    pub fn push_scaled(&mut self, g: &[f64], scale: f64) {
        let start = self.rows.len();
        self.rows.resize(start + self.nq, 0.0);
        for (r, x) in self.rows[start..].iter_mut().zip(g) {
            *r = x * scale;
        }
    }

    /// Adds the constraint row `e_i` (joint `i` within its margin of a limit).
    pub fn push_axis(&mut self, i: usize) {
        let start = self.rows.len();
        self.rows.resize(start + self.nq, 0.0);
        if let Some(x) = self.rows.get_mut(start + i) {
            *x = 1.0;
        }
    }

    /// The circulation of the rows pushed, written into `out`.
    ///
    /// # Arguments
    /// * `rho_att` - the attraction (`nq`).
    /// * `scale` - the gain × the largest repulsion amplitude among the active pairs, ≥ 0.
    /// * `out` - the circulation (`nq`); 0 when no row was pushed, `scale` or `ρ_att`
    ///   is 0, or no tangent space is left.
    ///
    /// # Performance
    /// `O(m nq²)` for the QR reduction, then `O(nq³)` per Jacobi sweep; no allocation.
    /// The rows are overwritten.
    pub fn evaluate(&mut self, rho_att: &[f64], scale: f64, out: &mut [f64]) {
        out.fill(0.0);
        let att_norm = dot(rho_att, rho_att).sqrt();
        if self.is_empty() || scale == 0.0 || att_norm == 0.0 {
            return;
        }
        let n = self.nq;
        let k = if self.len() >= n {
            householder_rows(&mut self.rows, n);
            if full_rank_certified(&self.rows[..n * n], n) {
                return; // no tangent space left, without the Jacobi sweeps
            }
            n
        } else {
            self.len()
        };
        let rows = &mut self.rows[..k * n];
        orthogonalize_rows(rows, n);
        let sigma_max = rows.chunks_exact(n).map(|r| dot(r, r)).fold(0.0, f64::max).sqrt();
        // t = ρ_att minus its part in the row space (the rows are orthogonal).
        out.copy_from_slice(rho_att);
        let mut rank = 0;
        for r in rows.chunks_exact(n) {
            let s2 = dot(r, r);
            if s2.sqrt() > RANK_TOL * sigma_max {
                rank += 1;
                let c = dot(r, rho_att) / s2;
                for (o, x) in out.iter_mut().zip(r) {
                    *o -= c * x;
                }
            }
        }
        if rank == n {
            // No tangent space left: t would be rounding noise.
            out.fill(0.0);
            return;
        }
        let t_norm = dot(out, out).sqrt();
        let f = scale * att_norm / t_norm.max(TANGENT_FLOOR * att_norm);
        for o in out.iter_mut() {
            *o *= f;
        }
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Whether the upper-triangular `n × n` row-major `r` has full rank beyond doubt:
/// `σ_min / σ_max ≥ 1 / (‖R‖_F ‖R⁻¹‖_F) > 1e-5`, four orders of magnitude above the
/// rank tolerance, so the singular values would find no tangent space either (the usual
/// case with `nq` or more active constraints, at `O(nq³/6)` instead of Jacobi sweeps).
fn full_rank_certified(r: &[f64], n: usize) -> bool {
    if n > CERTIFY_MAX {
        return false;
    }
    let mut inverse = 0.0;
    let mut x = [0.0_f64; CERTIFY_MAX];
    for c in 0..n {
        // Column c of R⁻¹ (zero below row c) by back substitution.
        for i in (0..=c).rev() {
            let d = r[i * n + i];
            if d == 0.0 {
                return false;
            }
            let s: f64 = (i + 1..=c).map(|j| r[i * n + j] * x[j]).sum();
            x[i] = (if i == c { 1.0 } else { 0.0 } - s) / d;
        }
        inverse += dot(&x[..=c], &x[..=c]);
    }
    let product = dot(r, r).sqrt() * inverse.sqrt();
    product.is_finite() && product < 1e5
}

/// The largest `nq` the full-rank certificate handles (larger arms take the sweeps).
const CERTIFY_MAX: usize = 32;

/// Householder QR of the `m × n` row-major `a` (`m ≥ n`), in place: its first `n` rows
/// become `R`, whose rows span the row space of `a` and have its singular values
/// (`a = Q R`, `Q` with orthonormal columns).
fn householder_rows(a: &mut [f64], n: usize) {
    let m = a.len() / n;
    for j in 0..n {
        let norm = (j..m).map(|i| a[i * n + j] * a[i * n + j]).sum::<f64>().sqrt();
        if norm == 0.0 {
            continue;
        }
        // v = x − α e_1 with α of the sign opposite to x_1: no cancellation.
        let alpha = if a[j * n + j] > 0.0 { -norm } else { norm };
        a[j * n + j] -= alpha;
        let v2 = (j..m).map(|i| a[i * n + j] * a[i * n + j]).sum::<f64>();
        if v2 > 0.0 {
            for c in j + 1..n {
                let f = 2.0 * (j..m).map(|i| a[i * n + j] * a[i * n + c]).sum::<f64>() / v2;
                for i in j..m {
                    a[i * n + c] -= f * a[i * n + j];
                }
            }
        }
        a[j * n + j] = alpha;
        for i in j + 1..m {
            a[i * n + j] = 0.0;
        }
    }
}

/// One-sided Jacobi on the rows of the `k × n` row-major `a`: plane rotations between
/// pairs of rows until every two are orthogonal to working precision. The rows then
/// are `σ_i v_iᵀ`, the singular values times the right singular vectors of the input.
fn orthogonalize_rows(a: &mut [f64], n: usize) {
    let k = a.len() / n;
    let tol = f64::EPSILON * n as f64;
    for _ in 0..MAX_SWEEPS {
        let mut rotated = false;
        for p in 0..k {
            for q in p + 1..k {
                let (head, tail) = a.split_at_mut(q * n);
                let (rp, rq) = (&mut head[p * n..(p + 1) * n], &mut tail[..n]);
                let (alpha, beta, gamma) = (dot(rp, rp), dot(rq, rq), dot(rp, rq));
                if !(gamma.abs() > tol * (alpha * beta).sqrt()) {
                    continue;
                }
                rotated = true;
                let zeta = (beta - alpha) / (2.0 * gamma);
                let t = zeta.signum() / (zeta.abs() + zeta.hypot(1.0));
                let c = 1.0 / t.hypot(1.0);
                let s = c * t;
                for (x, y) in rp.iter_mut().zip(rq.iter_mut()) {
                    let (u, v) = (*x, *y);
                    *x = c * u - s * v;
                    *y = s * u + c * v;
                }
            }
        }
        if !rotated {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::DMatrix;

    use super::*;

    /// A small deterministic generator in [-1, 1).
    fn uniform(state: &mut u64) -> f64 {
        *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        2.0 * ((*state >> 11) as f64 / (1u64 << 53) as f64) - 1.0
    }

    /// `rho_att` minus its projection on the row space of `rows` (m × n), by nalgebra's
    /// SVD with the same rank tolerance; None when the rank is n.
    fn tangent_by_svd(rows: &[f64], n: usize, rho_att: &[f64]) -> Option<Vec<f64>> {
        let m = rows.len() / n;
        let svd = DMatrix::from_row_slice(m, n, rows).svd(false, true);
        let vt = svd.v_t.expect("asked for");
        let sigma_max = svd.singular_values.max();
        let mut t = rho_att.to_vec();
        let mut rank = 0;
        for (i, &s) in svd.singular_values.iter().enumerate() {
            if s > RANK_TOL * sigma_max {
                rank += 1;
                let v = vt.row(i);
                let c: f64 = v.iter().zip(rho_att).map(|(a, b)| a * b).sum();
                t.iter_mut().zip(v.iter()).for_each(|(x, a)| *x -= c * a);
            }
        }
        (rank < n).then_some(t)
    }

    /// Rows of rank `rank` in R^n: random combinations of `rank` random vectors.
    fn rows_of_rank(state: &mut u64, m: usize, n: usize, rank: usize) -> Vec<f64> {
        let basis: Vec<f64> = (0..rank * n).map(|_| uniform(state)).collect();
        let mut rows = vec![0.0; m * n];
        for r in rows.chunks_exact_mut(n) {
            for b in basis.chunks_exact(n) {
                let c = uniform(state);
                r.iter_mut().zip(b).for_each(|(x, y)| *x += c * y);
            }
        }
        rows
    }

    #[test]
    fn equals_the_svd_projection_for_every_row_count_and_rank() {
        let n = 7;
        let mut state = 3u64;
        let mut ws = Circulation::new(n, 0);
        let mut out = vec![0.0; n];
        let (mut full, mut tangent) = (0, 0);
        for m in 1..=20 {
            // Rank deficient by one, plus a last direction of relative size `tiny`: full
            // rank without the certificate (1e-7), or within the rank tolerance (1e-11).
            for (rank, tiny) in (1..=m.min(n)).map(|r| (r, 0.0)).chain([(n - 1, 1e-7), (n - 1, 1e-11)]) {
                if tiny > 0.0 && m < n {
                    continue;
                }
                let mut rows = rows_of_rank(&mut state, m, n, rank);
                let extra = rows_of_rank(&mut state, m, n, 1);
                rows.iter_mut().zip(&extra).for_each(|(x, y)| *x += tiny * y);
                let rho_att: Vec<f64> = (0..n).map(|_| uniform(&mut state)).collect();
                ws.clear();
                ws.reserve(m);
                for r in rows.chunks_exact(n) {
                    ws.push_scaled(r, 1.0);
                }
                ws.evaluate(&rho_att, 0.7, &mut out);
                match tangent_by_svd(&rows, n, &rho_att) {
                    None => {
                        full += 1;
                        assert!(out.iter().all(|&x| x == 0.0), "m = {m}, rank = {rank}: no tangent space left");
                    }
                    Some(t) => {
                        tangent += 1;
                        let att = rho_att.iter().map(|x| x * x).sum::<f64>().sqrt();
                        let tn = t.iter().map(|x| x * x).sum::<f64>().sqrt();
                        let f = 0.7 * att / tn.max(TANGENT_FLOOR * att);
                        for (o, x) in out.iter().zip(&t) {
                            assert!((o - f * x).abs() <= 1e-12, "m = {m}, rank = {rank}: {o} vs {}", f * x);
                        }
                        // Tangent to every row, but for directions within the rank
                        // tolerance: |r · ρ_circ| ≤ 1e-9 σ_max ‖ρ_circ‖ (‖N‖_F ≥ σ_max).
                        let (on, frobenius) = (dot(&out, &out).sqrt(), dot(&rows, &rows).sqrt());
                        for r in rows.chunks_exact(n) {
                            assert!(dot(r, &out).abs() <= 1e-9 * on * frobenius + 1e-14 * dot(r, r).sqrt());
                        }
                    }
                }
            }
        }
        assert!(full > 10 && tangent > 50, "{full} full-rank, {tangent} with a tangent space");
    }

    #[test]
    fn nothing_active_or_no_attraction_is_zero_and_zero_rows_leave_everything() {
        let mut ws = Circulation::new(3, 4);
        let mut out = [1.0; 3];
        ws.evaluate(&[1.0, 0.0, 0.0], 1.0, &mut out);
        assert_eq!(out, [0.0; 3]); // no rows
        ws.push_scaled(&[0.0, 0.0, 0.0], 1.0);
        ws.evaluate(&[0.0; 3], 1.0, &mut out);
        assert_eq!(out, [0.0; 3]); // no attraction
        ws.clear();
        ws.push_scaled(&[0.0, 0.0, 0.0], 1.0); // a pair that q cannot move: no constraint
        ws.evaluate(&[0.3, 0.4, 0.0], 2.0, &mut out);
        assert_eq!(out, [0.6, 0.8, 0.0]);
        ws.clear();
        ws.push_axis(0);
        ws.evaluate(&[0.3, 0.4, 0.0], 1.0, &mut out); // ‖t‖ = 0.4 ≥ 0.1 ‖ρ_att‖: normalized
        assert!((out[0]).abs() < 1e-15 && (out[1] - 0.5).abs() < 1e-15 && out[2] == 0.0);
    }
}
