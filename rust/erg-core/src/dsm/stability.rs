//! Whether the prediction's symplectic Euler is stable for given PD gains and step.

use nalgebra::{DMatrix, DVector};

use crate::algorithms::mass_matrix;
use crate::error::{check_vector, ErgError, Result};
use crate::model::{Data, Model};

/// How close given gains bring the prediction's integration to instability, over a set
/// of configurations; see [`gain_stability`].
#[derive(Debug, Clone, PartialEq)]
pub struct GainStability {
    /// The largest, over the configurations, of `λ_max(M⁻¹ X) / 4` with
    /// `X = dt² K_P + 2 dt K_D`: below 1 the step is stable at every configuration.
    pub ratio: f64,
    /// Index of the configuration attaining `ratio`.
    pub configuration: usize,
    /// Per joint, the supremum of `kd_i` (the other gains as given) for which the
    /// ratio stays below 1 at every configuration; 0 if no `kd_i > 0` does (N·m·s/rad).
    pub kd_max: Vec<f64>,
    /// Per joint, the same for `kp_i` (N·m/rad).
    pub kp_max: Vec<f64>,
}

/// The stability of the prediction's symplectic Euler step `dt` under the diagonal
/// gains `kp`, `kd`, at each configuration of `configurations`.
///
/// What it guarantees: at each given configuration, with `M` frozen there and `C q̇`
/// neglected (the prediction linearised about rest; gravity compensation cancels
/// exactly), `ratio < 1`, i.e. `dt² K_P + 2 dt K_D ≺ 4 M`, is sufficient for the
/// step never to amplify a motion. With `w_k = q_k − q_{k−1}` and
/// `p_k = (q_k + q_{k−1})/2 − q_v`, the discrete energy
/// `E_k = ½ w_kᵀ (M − dt K_D/2 − dt² K_P/4) w_k + ½ dt² p_kᵀ K_P p_k` is then positive
/// definite, and `E_{k+1} − E_k = −(dt/4) (w_{k+1} + w_k)ᵀ K_D (w_{k+1} + w_k) ≤ 0`.
/// For one joint of inertia `m` the condition `dt² k_p + 2 dt k_d < 4 m` is also
/// necessary. Not covered: configurations between those given, and fast motions
/// where `C q̇` matters; a prediction that diverges anyway is reported as
/// [`Class::Diverged`](super::Class::Diverged).
///
/// # Arguments
/// * `kp`, `kd` - the gains, dimension `nq` each, > 0.
/// * `dt` - the prediction step (s), > 0.
/// * `configurations` - `m × nq` row-major, `m ≥ 1` (e.g. [`sample_configurations`]).
///
/// # Returns
/// An error for bad arguments or a mass matrix that is not positive definite at one
/// of the configurations (a joint moving no mass).
///
/// # Performance
/// Per configuration a mass matrix and `nq + 1` Cholesky factorisations of `nq × nq`;
/// it allocates: call it when gains are set, not per tick.
pub fn gain_stability(model: &Model, kp: &[f64], kd: &[f64], dt: f64, configurations: &[f64]) -> Result<GainStability> {
    let n = model.nq();
    check_vector("kp", kp, n)?;
    check_vector("kd", kd, n)?;
    if !(dt > 0.0 && dt.is_finite()) {
        return Err(ErgError::Invalid(format!("dt must be finite and > 0, got {dt}")));
    }
    if kp.iter().chain(kd).any(|&g| g <= 0.0) {
        return Err(ErgError::Invalid("gains kp and kd must be > 0".into()));
    }
    if configurations.is_empty() || configurations.len() % n != 0 {
        return Err(ErgError::Invalid(format!("configurations must be m × {n} values, m >= 1, got {}", configurations.len())));
    }
    let x = DVector::from_iterator(n, (0..n).map(|i| dt * dt * kp[i] + 2.0 * dt * kd[i]));
    let mut out = GainStability { ratio: 0.0, configuration: 0, kd_max: vec![f64::INFINITY; n], kp_max: vec![f64::INFINITY; n] };
    let mut data = Data::new(model);
    for (c, q) in configurations.chunks_exact(n).enumerate() {
        let m = DMatrix::from_row_slice(n, n, mass_matrix(model, &mut data, q)?);
        let not_pd = || ErgError::Invalid(format!("the mass matrix is not positive definite at configuration {c} (a joint moves no mass?)"));
        let chol = m.clone().cholesky().ok_or_else(not_pd)?;
        // λ_max(M⁻¹ X) = λ_max(L⁻¹ X L⁻ᵀ), symmetric.
        let l_inv = chol.l().solve_lower_triangular(&DMatrix::identity(n, n)).ok_or_else(not_pd)?;
        let s = &l_inv * DMatrix::from_diagonal(&x) * l_inv.transpose();
        let ratio = s.symmetric_eigenvalues().max() / 4.0;
        if !(ratio <= out.ratio) {
            (out.ratio, out.configuration) = (ratio, c);
        }
        // Joint i alone: 4M − X + x_i e_i e_iᵀ − t e_i e_iᵀ ≻ 0  ⇔  t < 1 / (A_i⁻¹)_ii
        // if A_i = 4M − X + x_i e_i e_iᵀ ≻ 0 (a rank-one Schur complement), else never.
        let a = m * 4.0 - DMatrix::from_diagonal(&x);
        for i in 0..n {
            let mut a_i = a.clone();
            a_i[(i, i)] += x[i];
            let x_max = a_i.cholesky().map_or(0.0, |ch| 1.0 / ch.inverse()[(i, i)]);
            out.kd_max[i] = out.kd_max[i].min(((x_max - dt * dt * kp[i]) / (2.0 * dt)).max(0.0));
            out.kp_max[i] = out.kp_max[i].min(((x_max - 2.0 * dt * kd[i]) / (dt * dt)).max(0.0));
        }
    }
    Ok(out)
}

/// `count` configurations spread over the joint ranges (continuous joints over
/// `[−π, π]`), the mid-range configuration first, the rest pseudo-random with a fixed
/// seed: the same every call. Row-major, `count × nq`.
pub fn sample_configurations(model: &Model, count: usize) -> Vec<f64> {
    let pi = std::f64::consts::PI;
    let ranges: Vec<(f64, f64)> = model.joints.iter().map(|j| (j.q_min.max(-pi), j.q_max.min(pi))).collect();
    // splitmix64: a reproducible stream without a dependency.
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut uniform = || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        (z ^ (z >> 31)) as f64 / u64::MAX as f64
    };
    let mut out = Vec::with_capacity(count * ranges.len());
    for c in 0..count {
        for &(lo, hi) in &ranges {
            let u = if c == 0 { 0.5 } else { uniform() };
            out.push(lo + u * (hi - lo));
        }
    }
    out
}
