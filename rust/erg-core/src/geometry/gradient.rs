//! Joint-space gradients `J_pᵀ n` of the pair distances.

use nalgebra::Vector3;

use crate::model::{Data, Model};

/// One joint of a body's root path: its world-frame motion subspace
/// `(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)` and its index. Aligned so that the
/// subspace loads as three aligned SIMD pairs.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(16))]
struct PathJoint {
    subspace: [f64; 6],
    joint: usize,
}

/// For every body, the motion subspaces of the joints that move it (its root path,
/// root first), copied once per configuration into one contiguous array, so that a
/// pair's gradient streams through them without a gather.
#[derive(Debug, Clone)]
pub(crate) struct JointPaths {
    joints: Vec<PathJoint>,
    /// Body `b`'s path is `joints[start[b]..start[b + 1]]`.
    start: Vec<usize>,
}

impl JointPaths {
    /// The paths of `model`'s bodies (`model.supports`), subspaces zero until
    /// [`update`](JointPaths::update).
    pub(crate) fn new(model: &Model) -> Self {
        let mut start = vec![0];
        let mut joints = Vec::new();
        for supports in &model.supports {
            joints.extend(supports.iter().map(|&joint| PathJoint { subspace: [0.0; 6], joint }));
            start.push(joints.len());
        }
        JointPaths { joints, start }
    }

    /// Copies the subspaces of the last forward kinematics.
    pub(crate) fn update(&mut self, data: &Data) {
        for p in &mut self.joints {
            let s = &data.subspaces[p.joint];
            p.subspace = [s.lin.x, s.lin.y, s.lin.z, s.ang.x, s.ang.y, s.ang.z];
        }
    }

    /// The root path of `body` (`None`: the fixed base, moved by no joint).
    #[inline]
    fn path(&self, body: Option<usize>) -> &[PathJoint] {
        match body {
            Some(b) => &self.joints[self.start[b]..self.start[b + 1]],
            None => &[],
        }
    }

    /// `out = J_pᵀ n` for a point `p` on `body`, with `w` its [`wrench`].
    ///
    /// Writes only the entries of the joints that move `body`: the others are zero in
    /// `out` and stay so (a pair's support pattern is fixed by the layout).
    ///
    /// # Performance
    /// One 6-term dot product per joint of the path.
    #[inline]
    pub(crate) fn point_gradient(&self, body: Option<usize>, w: &[f64; 6], out: &mut [f64]) {
        write(self.path(body), w, 1.0, out);
    }

    /// `out = J_{p_a}ᵀ n − J_{p_b}ᵀ n` for the two points of a self pair, with `wa`,
    /// `wb` their [`wrench`]es.
    ///
    /// The joints moving both bodies (the common prefix of their root paths) see the
    /// difference `wa − wb`, so every entry is one dot product; as in
    /// [`point_gradient`](JointPaths::point_gradient), only the entries of joints
    /// moving either body are written.
    #[inline]
    pub(crate) fn pair_gradient(&self, (body_a, wa): (Option<usize>, &[f64; 6]), (body_b, wb): (Option<usize>, &[f64; 6]), out: &mut [f64]) {
        let (pa, pb) = (self.path(body_a), self.path(body_b));
        let common = pa.iter().zip(pb).take_while(|(x, y)| x.joint == y.joint).count();
        let wd: [f64; 6] = std::array::from_fn(|c| wa[c] - wb[c]);
        write(&pa[..common], &wd, 1.0, out);
        write(&pa[common..], wa, 1.0, out);
        write(&pb[common..], wb, -1.0, out);
    }
}

/// The wrench `w = (n, p × n)` of a unit force `n` at the point `p`: the gradient of
/// `n · p` along joint `j` is `S_j · w` for every joint `j` that moves `p`
/// (`n · (S_lin + S_ang × p) = n · S_lin + (p × n) · S_ang`).
#[inline(always)]
pub(crate) fn wrench(point: &Vector3<f64>, normal: &Vector3<f64>) -> [f64; 6] {
    let m = point.cross(normal);
    [normal.x, normal.y, normal.z, m.x, m.y, m.z]
}

/// `out[j] = sign · S_j · w` for the joints `j` of `path`.
///
/// The dot product is summed in two interleaved halves that match the memory order of
/// the subspace, so that the compiler computes both halves in one SIMD register.
#[inline(always)]
fn write(path: &[PathJoint], w: &[f64; 6], sign: f64, out: &mut [f64]) {
    let w = w.map(|x| sign * x);
    for p in path {
        let s = &p.subspace;
        let even = s[0] * w[0] + s[2] * w[2] + s[4] * w[4];
        let odd = s[1] * w[1] + s[3] * w[3] + s[5] * w[5];
        if let Some(o) = out.get_mut(p.joint) {
            *o = even + odd;
        }
    }
}
