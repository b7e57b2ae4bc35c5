//! Joint-space gradients `J_pᵀ n` of the pair distances.

use nalgebra::Vector3;

use crate::model::{Data, Model};
use crate::spatial::Motion;

/// The wrench `w = (n, p × n)` of a unit force `n` at the point `p`: the gradient of
/// `n · p` along joint `j` is `S_j · w` for every joint `j` that moves `p`
/// (`n · (S_lin + S_ang × p) = n · S_lin + (p × n) · S_ang`).
#[inline]
pub(crate) fn wrench(point: &Vector3<f64>, normal: &Vector3<f64>) -> [f64; 6] {
    let m = point.cross(normal);
    [normal.x, normal.y, normal.z, m.x, m.y, m.z]
}

/// `S · w`, summed in two interleaved halves that match the memory order of `S`
/// (`lin.x lin.y lin.z ang.x ang.y ang.z`), so that the compiler can compute both
/// halves in one SIMD register.
#[inline(always)]
fn apply(s: &Motion, w: &[f64; 6]) -> f64 {
    let even = s.lin.x * w[0] + s.lin.z * w[2] + s.ang.y * w[4];
    let odd = s.lin.y * w[1] + s.ang.x * w[3] + s.ang.z * w[5];
    even + odd
}

/// `out = J_pᵀ n` for a point `p` on `body` (`None`: the fixed base), with `w` its
/// [`wrench`].
///
/// Writes only the entries of the joints that move `body`: the others are zero in
/// `out` and stay so (a pair's support pattern is fixed by the layout).
///
/// # Performance
/// One 6-term dot product per supporting joint.
#[inline]
pub(crate) fn point_gradient(model: &Model, data: &Data, body: Option<usize>, w: &[f64; 6], out: &mut [f64]) {
    let Some(b) = body else { return };
    for &j in &model.supports[b] {
        out[j] = apply(&data.subspaces[j], w);
    }
}

/// `out = J_{p_a}ᵀ n − J_{p_b}ᵀ n` for the two points of a self pair, with `wa`, `wb`
/// their [`wrench`]es.
///
/// The joints moving both bodies (the common prefix of their root paths) see the
/// difference `wa − wb`, so every entry is one dot product; as in
/// [`point_gradient`], only the entries of joints moving either body are written.
#[inline]
pub(crate) fn pair_gradient(
    model: &Model,
    data: &Data,
    (body_a, wa): (Option<usize>, &[f64; 6]),
    (body_b, wb): (Option<usize>, &[f64; 6]),
    out: &mut [f64],
) {
    let none: &[usize] = &[];
    let sa = body_a.map_or(none, |b| &model.supports[b]);
    let sb = body_b.map_or(none, |b| &model.supports[b]);
    let common = sa.iter().zip(sb).take_while(|(x, y)| x == y).count();
    let wd: [f64; 6] = std::array::from_fn(|c| wa[c] - wb[c]);
    for &j in &sa[..common] {
        out[j] = apply(&data.subspaces[j], &wd);
    }
    for &j in &sa[common..] {
        out[j] = apply(&data.subspaces[j], wa);
    }
    for &j in &sb[common..] {
        out[j] = -apply(&data.subspaces[j], wb);
    }
}
