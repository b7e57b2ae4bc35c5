use crate::error::{ErgError, Result};

/// In-place Cholesky factorisation `A = L Lᵀ` of a symmetric positive-definite matrix.
///
/// # Arguments
/// * `a` - `n × n` row-major; only its lower triangle is read.
/// * `l` - receives `L` in its lower triangle, `n × n` row-major.
///
/// # Returns
/// An error if `a` is not positive definite (a massless subtree, say).
pub fn cholesky_factor(a: &[f64], l: &mut [f64], n: usize) -> Result<()> {
    if a.len() < n * n || l.len() < n * n {
        return Err(ErgError::Invalid("cholesky: buffers smaller than n × n".into()));
    }
    let dot = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(a, b)| a * b).sum::<f64>();
    for j in 0..n {
        let row_j = &l[j * n..j * n + j];
        let d = a[j * n + j] - dot(row_j, row_j);
        if !(d > 0.0) {
            return Err(ErgError::Invalid(
                "the mass matrix is not positive definite (a joint moves no mass?)".into(),
            ));
        }
        let d = d.sqrt();
        l[j * n + j] = d;
        for i in j + 1..n {
            let (upper, lower) = l.split_at_mut(i * n);
            let s = a[i * n + j] - dot(&lower[..j], &upper[j * n..j * n + j]);
            lower[j] = s / d;
        }
    }
    Ok(())
}

/// Solves `L Lᵀ x = b` in place (`b` becomes `x`), with `L` from [`cholesky_factor`].
pub fn cholesky_solve(l: &[f64], b: &mut [f64], n: usize) {
    for i in 0..n {
        let row = &l[i * n..i * n + i];
        let s = b[i] - row.iter().zip(&b[..i]).map(|(x, y)| x * y).sum::<f64>();
        b[i] = s / l[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k * n + i] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
}
