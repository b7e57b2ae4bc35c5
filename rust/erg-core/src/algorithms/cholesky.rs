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
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= l[j * n + k] * l[j * n + k];
        }
        if !(d > 0.0) {
            return Err(ErgError::Invalid(
                "the mass matrix is not positive definite (a joint moves no mass?)".into(),
            ));
        }
        let d = d.sqrt();
        l[j * n + j] = d;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= l[i * n + k] * l[j * n + k];
            }
            l[i * n + j] = s / d;
        }
    }
    Ok(())
}

/// Solves `L Lᵀ x = b` in place (`b` becomes `x`), with `L` from [`cholesky_factor`].
pub fn cholesky_solve(l: &[f64], b: &mut [f64], n: usize) {
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * n + k] * b[k];
        }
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
