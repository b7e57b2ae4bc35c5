//! Joint-space gradients `J_pᵀ n` of the pair distances.

use nalgebra::Vector3;

use crate::model::{Data, Model};

/// Joints per block: one AVX2 register of `f64`.
pub(crate) const LANES: usize = 4;

/// A block of [`LANES`] consecutive joints.
pub(crate) type Block = [f64; LANES];

/// The world-frame motion subspaces of all joints, stored by component over blocks of
/// [`LANES`] joints, and for every body a bit mask of the joints that move it.
///
/// With these, a gradient row is computed for all joints at once, a block at a time
/// (`Σ_c S_c w_c`, masked), instead of one joint of a root path at a time: straight-line
/// lane arithmetic that vectorizes, and no per-joint index or branch.
#[derive(Debug, Clone)]
pub(crate) struct JointColumns {
    /// Blocks per row: `⌈nq / LANES⌉`.
    blocks: usize,
    /// `subspace[k][c][l]`: component `c` of `(lin.x, lin.y, lin.z, ang.x, ang.y,
    /// ang.z)` of joint `LANES·k + l` (0 for the padding joints).
    subspace: Vec<[Block; 6]>,
    /// `masks[m · blocks + k]`: all bits set in the lanes of the joints moving the body
    /// of mask index `m` ([`mask_index`](JointColumns::mask_index)), zero elsewhere.
    masks: Vec<[u64; LANES]>,
}

impl JointColumns {
    /// The columns of `model`'s joints (subspaces zero until
    /// [`update`](JointColumns::update)) and the masks of its bodies
    /// (`model.supports`).
    pub(crate) fn new(model: &Model) -> Self {
        let blocks = model.nq().div_ceil(LANES);
        let mut masks = vec![[0u64; LANES]; (model.supports.len() + 1) * blocks];
        for (b, supports) in model.supports.iter().enumerate() {
            for &j in supports {
                masks[(b + 1) * blocks + j / LANES][j % LANES] = u64::MAX;
            }
        }
        JointColumns { blocks, subspace: vec![[[0.0; LANES]; 6]; blocks], masks }
    }

    /// Blocks per gradient row.
    pub(crate) fn blocks(&self) -> usize {
        self.blocks
    }

    /// The mask index of `body` (`None`: the fixed base, moved by no joint).
    pub(crate) fn mask_index(body: Option<usize>) -> usize {
        body.map_or(0, |b| b + 1)
    }

    /// Copies the subspaces of the last forward kinematics.
    pub(crate) fn update(&mut self, data: &Data) {
        for (j, s) in data.subspaces.iter().enumerate() {
            let block = &mut self.subspace[j / LANES];
            for (c, v) in [s.lin.x, s.lin.y, s.lin.z, s.ang.x, s.ang.y, s.ang.z].into_iter().enumerate() {
                block[c][j % LANES] = v;
            }
        }
    }

    /// The row of masks of mask index `m` ([`blocks`](JointColumns::blocks) blocks).
    #[inline(always)]
    fn masks(&self, m: usize) -> &[[u64; LANES]] {
        &self.masks[m * self.blocks..(m + 1) * self.blocks]
    }

    /// `out = J_pᵀ n` for a point `p` on the body of mask index `m`, with `w` its
    /// [`wrench`]; `out` holds [`blocks`](JointColumns::blocks) blocks, padding lanes
    /// zero.
    ///
    /// # Performance
    /// Per block, six multiply-adds and a mask over [`LANES`] joints.
    #[inline(always)]
    pub(crate) fn point_gradient<const FMA: bool>(&self, m: usize, w: &[f64; 6], out: &mut [Block]) {
        for ((s, mask), o) in self.subspace.iter().zip(self.masks(m)).zip(out) {
            let g = dot::<FMA>(s, w);
            *o = std::array::from_fn(|l| and(g[l], mask[l]));
        }
    }

    /// `out = J_{p_a}ᵀ n − J_{p_b}ᵀ n` for the two points of a self pair on the bodies
    /// of mask indices `ma`, `mb`, with `wa`, `wb` their [`wrench`]es.
    ///
    /// # Performance
    /// Twice [`point_gradient`](JointColumns::point_gradient)'s arithmetic.
    #[inline(always)]
    pub(crate) fn pair_gradient<const FMA: bool>(&self, (ma, wa): (usize, &[f64; 6]), (mb, wb): (usize, &[f64; 6]), out: &mut [Block]) {
        for (((s, mask_a), mask_b), o) in self.subspace.iter().zip(self.masks(ma)).zip(self.masks(mb)).zip(out) {
            let (ga, gb) = (dot::<FMA>(s, wa), dot::<FMA>(s, wb));
            *o = std::array::from_fn(|l| and(ga[l], mask_a[l]) - and(gb[l], mask_b[l]));
        }
    }
}

/// `Σ_c s[c] · w[c]` lane by lane; with `FMA`, as fused multiply-adds (for builds with
/// the instruction: elsewhere `mul_add` is a library call).
#[inline(always)]
fn dot<const FMA: bool>(s: &[Block; 6], w: &[f64; 6]) -> Block {
    std::array::from_fn(|l| {
        let mut acc = s[0][l] * w[0];
        for c in 1..6 {
            acc = if FMA { s[c][l].mul_add(w[c], acc) } else { acc + s[c][l] * w[c] };
        }
        acc
    })
}

/// `x` where `mask` is all ones, `+0` where it is zero.
#[inline(always)]
fn and(x: f64, mask: u64) -> f64 {
    f64::from_bits(x.to_bits() & mask)
}

/// The wrench `w = (n, p × n)` of a unit force `n` at the point `p`: the gradient of
/// `n · p` along joint `j` is `S_j · w` for every joint `j` that moves `p`
/// (`n · (S_lin + S_ang × p) = n · S_lin + (p × n) · S_ang`).
#[inline(always)]
pub(crate) fn wrench(point: &Vector3<f64>, normal: &Vector3<f64>) -> [f64; 6] {
    let m = point.cross(normal);
    [normal.x, normal.y, normal.z, m.x, m.y, m.z]
}
