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
    // Row by row (Cholesky–Banachiewicz): row `i` of `L` needs only the finished rows
    // above it, so every inner product runs over two contiguous slices.
    for (i, a_row) in a.chunks_exact(n).take(n).enumerate() {
        let (done, rest) = l.split_at_mut(i * n);
        let row = &mut rest[..=i];
        for (j, l_j) in done.chunks_exact(n).enumerate() {
            row[j] = sub_dot(a_row[j], &row[..j], &l_j[..j]) / l_j[j];
        }
        let d = sub_dot(a_row[i], &row[..i], &row[..i]);
        if !(d > 0.0) {
            return Err(ErgError::Invalid(
                "the mass matrix is not positive definite (a joint moves no mass?)".into(),
            ));
        }
        row[i] = d.sqrt();
    }
    Ok(())
}

/// Solves `L Lᵀ x = b` in place (`b` becomes `x`), with `L` from [`cholesky_factor`].
pub fn cholesky_solve(l: &[f64], b: &mut [f64], n: usize) {
    let rows = l.chunks_exact(n).take(n);
    for (i, row) in rows.clone().enumerate() {
        let (done, rest) = b.split_at_mut(i);
        rest[0] = sub_dot(rest[0], &row[..i], done) / row[i];
    }
    // `Lᵀ x = y` walks `L` by rows too: once `x_i` is known, subtract its column of
    // `Lᵀ` (row `i` of `L`) from the entries above.
    for (i, row) in rows.enumerate().rev() {
        let (above, rest) = b.split_at_mut(i);
        rest[0] /= row[i];
        let x = rest[0];
        above.iter_mut().zip(row).for_each(|(y, l)| *y -= l * x);
    }
}

/// `s − x · y` over the common length.
#[inline]
fn sub_dot(mut s: f64, x: &[f64], y: &[f64]) -> f64 {
    for (a, b) in x.iter().zip(y) {
        s -= a * b;
    }
    s
}
