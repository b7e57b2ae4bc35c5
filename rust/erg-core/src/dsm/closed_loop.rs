// Lane loops index several parallel arrays by the same lane: that is the point of the
// layout, not an iterator in disguise.
#![allow(clippy::needless_range_loop)]

use nalgebra::{Matrix3, Vector3};

use crate::error::{ErgError, Result};
use crate::model::{JointKind, Model};
use crate::spatial::Pose;

/// One value per body: lane `i` is body (and joint) `i`; lanes `nq..L` are padding
/// (massless, decoupled, never moving).
type Lanes<const L: usize> = [f64; L];
/// A 3-vector per body, `[x, y, z]`.
type V3<const L: usize> = [Lanes<L>; 3];
/// A 3×3 matrix per body, row-major.
type M3<const L: usize> = [Lanes<L>; 9];
/// A symmetric 3×3 matrix per body, `[xx, yy, zz, xy, xz, yz]`.
type Sym3<const L: usize> = [Lanes<L>; 6];

/// Beyond this step of a joint angle (rad) per prediction step, sine and cosine are
/// recomputed rather than rotated by the step's Taylor series (whose remainder,
/// `δ¹³/13!`, is below 1e-22 up to here).
const INCREMENTAL_ANGLE_MAX: f64 = 0.1;

/// The PD+g closed loop of the prediction, `M q̈ + C q̇ + g = K_P (q_v − q) − K_D q̇ + g`,
/// for a model of at most `L` joints, in structure-of-arrays form.
///
/// Every per-body quantity is an array over the bodies, so the per-body algebra
/// (local and world axes, world inertias, gravity, the Newton–Euler body forces, the
/// composite-inertia columns of the mass matrix) runs as straight-line loops over the
/// lanes, which the compiler vectorizes (an AVX2 build is chosen at run time where the
/// CPU has it). Only what is inherently sequential — the pose, velocity and acceleration
/// recursions down the tree, the force and inertia sums up it, the `L D Lᵀ`
/// factorisation and its solves — walks the bodies one by one. The algorithms are those
/// of [`crate::algorithms`] (world frame at the origin, CRBA, Newton–Euler), with the
/// same results to rounding (`tests/rollout.rs`); gravity cancels between the PD+g law
/// and the dynamics, so a step only integrates `M q̈ = K_P (q_v − q) − K_D q̇ − C q̇`.
///
/// Angles are carried as sine and cosine from sample to sample and rotated by each
/// step's increment (a 13th-order series), which is exact to rounding and far cheaper
/// than a `sin_cos` per joint per step.
#[derive(Debug, Clone)]
pub(crate) struct ClosedLoop<const L: usize, const N: usize = 0> {
    n: usize,
    /// Parent lane of each body, `usize::MAX` for the base.
    parent: [usize; L],
    /// `subtree[j][i]`: 1 if body `j` supports body `i` (or is it), else 0.
    subtree: [[f64; L]; L],
    /// 1 for revolute joints, 0 for prismatic joints and padding.
    revolute: Lanes<L>,
    /// The joint's local rotation is `c · rot_c + s · rot_s + rot_1` with `(s, c)` the
    /// sine and cosine of the angle: `P R(a, θ)` with `P` the placement and `a` the axis
    /// (Rodrigues), i.e. `rot_c = P (I − a aᵀ)`, `rot_s = P [a]×`, `rot_1 = P a aᵀ`.
    rot_c: M3<L>,
    rot_s: M3<L>,
    rot_1: M3<L>,
    /// Placement translation.
    trans: V3<L>,
    /// `P a`: the prismatic joint's direction in the parent frame.
    slide: V3<L>,
    /// Joint axis in the body frame.
    axis: V3<L>,
    /// Body mass, centre of mass (body frame) and rotational inertia about it (body axes).
    mass: Lanes<L>,
    com: V3<L>,
    inertia: Sym3<L>,
    kp: Lanes<L>,
    kd: Lanes<L>,
    /// `−g`: the upward acceleration that gravity compensation provides.
    up: [f64; 3],

    /// Positions (rad or m), velocities.
    q: Lanes<L>,
    dq: Lanes<L>,
    /// The reference held over the prediction.
    q_v: Lanes<L>,
    /// Sine and cosine of the revolute angles (0 and 1 elsewhere).
    sin: Lanes<L>,
    cos: Lanes<L>,
    /// World body poses.
    rot: M3<L>,
    pos: V3<L>,
    /// Motion subspaces at the world origin.
    s_lin: V3<L>,
    s_ang: V3<L>,
    /// World centres of mass, and rotational inertias about them (world axes).
    com_w: V3<L>,
    i_cw: Sym3<L>,
    /// Composite (subtree) inertias at the world origin.
    c_m: Lanes<L>,
    c_h: V3<L>,
    c_i: Sym3<L>,
    /// Gravity torques `g(q)` and the PD+g torques.
    gravity: Lanes<L>,
    tau: Lanes<L>,
    /// Joint limits (infinite on the padding) and the margins to them, see
    /// [`Prediction::margins`].
    tau_max: Lanes<L>,
    q_min: Lanes<L>,
    q_max: Lanes<L>,
    dq_max: Lanes<L>,
    margins: [f64; 3],
    /// Body twists at the world origin.
    v_lin: V3<L>,
    v_ang: V3<L>,
    /// Bias accelerations, then body forces (the Newton–Euler recursion with q̈ = 0).
    a_lin: V3<L>,
    a_ang: V3<L>,
    f_lin: V3<L>,
    f_ang: V3<L>,
    /// Mass matrix (lower triangle, see `mass_matrix`), `L × L`.
    mass_matrix: [[f64; L]; L],
    /// The unit lower-triangular `L` of `M = L D Lᵀ`, strictly below the diagonal.
    unit: [[f64; L]; L],
    inv_diag: Lanes<L>,
    /// Whether the last factorisation succeeded.
    factored: bool,
    /// Whether the CPU runs the AVX2 build of the step (detected once, at construction).
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    avx2: bool,
    /// `K_P (q_v − q) − K_D q̇ − C q̇`, then `q̈`.
    ddq: Lanes<L>,
}

/// `a b + c`: fused (one rounding) in the FMA build, where it is one instruction;
/// unfused in the portable one, where `mul_add` would be a slow library call.
#[inline(always)]
fn madd<const F: bool>(a: f64, b: f64, c: f64) -> f64 {
    if F {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

#[inline(always)]
fn dot<const F: bool>(a: [f64; 3], b: [f64; 3]) -> f64 {
    madd::<F>(a[2], b[2], madd::<F>(a[1], b[1], a[0] * b[0]))
}

/// The 3×3 product `a b`, row-major.
#[inline(always)]
fn mul3<const F: bool>(a: &[f64; 9], b: &[f64; 9]) -> [f64; 9] {
    std::array::from_fn(|k| {
        let (r, c) = (k / 3, k % 3);
        dot::<F>([a[3 * r], a[3 * r + 1], a[3 * r + 2]], [b[c], b[3 + c], b[6 + c]])
    })
}

/// The 3×3 (row-major) matrix `r` times `v`.
#[inline(always)]
fn rot_mul<const F: bool>(r: &[f64; 9], v: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|k| dot::<F>([r[3 * k], r[3 * k + 1], r[3 * k + 2]], v))
}

#[inline(always)]
fn cross<const F: bool>(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [madd::<F>(a[1], b[2], -(a[2] * b[1])), madd::<F>(a[2], b[0], -(a[0] * b[2])), madd::<F>(a[0], b[1], -(a[1] * b[0]))]
}

#[inline(always)]
fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

#[inline(always)]
fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// `a s + b`.
#[inline(always)]
fn scale_add<const F: bool>(a: [f64; 3], s: f64, b: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|k| madd::<F>(a[k], s, b[k]))
}

/// Symmetric `[xx, yy, zz, xy, xz, yz]` times a vector.
#[inline(always)]
fn sym_mul<const F: bool>(i: [f64; 6], v: [f64; 3]) -> [f64; 3] {
    [dot::<F>([i[0], i[3], i[4]], v), dot::<F>([i[3], i[1], i[5]], v), dot::<F>([i[4], i[5], i[2]], v)]
}

/// `a · b + c · d`: a motion `(a, c)` applied to a force `(b, d)`.
#[inline(always)]
fn dot2<const F: bool>(a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3]) -> f64 {
    madd::<F>(c[2], d[2], madd::<F>(c[1], d[1], madd::<F>(c[0], d[0], dot::<F>(a, b))))
}

#[inline(always)]
fn get3<const L: usize>(v: &V3<L>, l: usize) -> [f64; 3] {
    [v[0][l], v[1][l], v[2][l]]
}

#[inline(always)]
fn set3<const L: usize>(v: &mut V3<L>, l: usize, x: [f64; 3]) {
    for k in 0..3 {
        v[k][l] = x[k];
    }
}

#[inline(always)]
fn get<const L: usize, const K: usize>(v: &[Lanes<L>; K], l: usize) -> [f64; K] {
    std::array::from_fn(|k| v[k][l])
}

/// The spatial inertia `(m, h, I_O)` at the world origin applied to the motion
/// `(lin, ang)`: the momentum `(m lin + ang × h, h × lin + I_O ang)`.
#[inline(always)]
fn apply_inertia<const F: bool>(m: f64, h: [f64; 3], i: [f64; 6], lin: [f64; 3], ang: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    (scale_add::<F>(lin, m, cross::<F>(ang, h)), add(cross::<F>(h, lin), sym_mul::<F>(i, ang)))
}

/// `sin δ` and `cos δ` for `|δ| ≤` [`INCREMENTAL_ANGLE_MAX`], Horner form.
#[inline(always)]
fn sin_cos_small<const F: bool>(d: f64) -> (f64, f64) {
    // Reciprocal constants: a division per term would cost more than the whole series.
    let d2 = d * d;
    // `1 − d² k x`.
    let t = |k: f64, x: f64| madd::<F>(-(d2 * k), x, 1.0);
    let s = d * t(1.0 / 6.0, t(1.0 / 20.0, t(1.0 / 42.0, t(1.0 / 72.0, t(1.0 / 110.0, 1.0)))));
    let c = t(0.5, t(1.0 / 12.0, t(1.0 / 30.0, t(1.0 / 56.0, t(1.0 / 90.0, t(1.0 / 132.0, 1.0))))));
    (s, c)
}

impl<const L: usize, const N: usize> ClosedLoop<L, N> {
    /// The closed loop of `model` under the gains `kp`, `kd` (dimension `nq` each).
    ///
    /// `N = 0`: any tree of at most `L` joints. `N > 0`: a serial chain of exactly `N`
    /// joints (joint `i`'s parent is joint `i − 1`), whose loop bounds and parents are
    /// then constants: the tree recursions and the `L D Lᵀ` unroll.
    ///
    /// # Returns
    /// An error if the model has more than `L` joints, or is not the chain `N` asks for.
    pub(crate) fn new(model: &Model, kp: &[f64], kd: &[f64]) -> Result<Self> {
        let n = model.nq();
        if n > L {
            return Err(ErgError::Invalid(format!("{n} joints do not fit a {L}-lane closed loop")));
        }
        if N > 0 && !is_chain(model, N) {
            return Err(ErgError::Invalid(format!("the model is not a serial chain of {N} joints")));
        }
        let z = [[0.0; L]; 3];
        let mut s = ClosedLoop {
            n,
            parent: [usize::MAX; L],
            subtree: [[0.0; L]; L],
            revolute: [0.0; L],
            rot_c: [[0.0; L]; 9],
            rot_s: [[0.0; L]; 9],
            rot_1: [[0.0; L]; 9],
            trans: z,
            slide: z,
            axis: z,
            mass: [0.0; L],
            com: z,
            inertia: [[0.0; L]; 6],
            kp: [0.0; L],
            kd: [0.0; L],
            up: (-model.gravity).into(),
            q: [0.0; L],
            dq: [0.0; L],
            q_v: [0.0; L],
            sin: [0.0; L],
            cos: [1.0; L],
            rot: [[0.0; L]; 9],
            pos: z,
            s_lin: z,
            s_ang: z,
            com_w: z,
            i_cw: [[0.0; L]; 6],
            c_m: [0.0; L],
            c_h: z,
            c_i: [[0.0; L]; 6],
            gravity: [0.0; L],
            tau: [0.0; L],
            tau_max: [f64::INFINITY; L],
            q_min: [f64::NEG_INFINITY; L],
            q_max: [f64::INFINITY; L],
            dq_max: [f64::INFINITY; L],
            margins: [f64::INFINITY; 3],
            v_lin: z,
            v_ang: z,
            a_lin: z,
            a_ang: z,
            f_lin: z,
            f_ang: z,
            mass_matrix: [[0.0; L]; L],
            unit: [[0.0; L]; L],
            inv_diag: [1.0; L],
            factored: false,
            avx2: crate::cpu::avx2_fma(),
            ddq: [0.0; L],
        };
        for l in 0..L {
            // Padding: an identity placement about z, so that its rows stay well formed.
            let (p, a) = match model.joints.get(l) {
                Some(j) => (j.placement, j.axis),
                None => (Pose::identity(), Vector3::z()),
            };
            let aat = a * a.transpose();
            let skew = Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0);
            let (c, sn, one) = (p.rot * (Matrix3::identity() - aat), p.rot * skew, p.rot * aat);
            for k in 0..9 {
                let (r, col) = (k / 3, k % 3);
                s.rot_c[k][l] = c[(r, col)];
                s.rot_s[k][l] = sn[(r, col)];
                s.rot_1[k][l] = one[(r, col)];
            }
            let slide = p.rot * a;
            for k in 0..3 {
                s.trans[k][l] = p.trans[k];
                s.slide[k][l] = slide[k];
                s.axis[k][l] = a[k];
            }
            let Some(j) = model.joints.get(l) else { continue };
            s.parent[l] = j.parent.unwrap_or(usize::MAX);
            s.revolute[l] = if j.kind == JointKind::Revolute { 1.0 } else { 0.0 };
            let inertia = &model.inertias[l];
            s.mass[l] = inertia.mass;
            let ic = &inertia.rot_inertia;
            for (k, (r, c)) in [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)].into_iter().enumerate() {
                s.inertia[k][l] = ic[(r, c)];
            }
            for k in 0..3 {
                s.com[k][l] = inertia.com[k];
            }
            (s.tau_max[l], s.q_min[l], s.q_max[l], s.dq_max[l]) = (j.tau_max, j.q_min, j.q_max, j.dq_max);
            s.kp[l] = kp[l];
            s.kd[l] = kd[l];
            for &a in &model.supports[l] {
                s.subtree[a][l] = 1.0;
            }
        }
        Ok(s)
    }

    /// The number of joints: a constant for a chain.
    #[inline(always)]
    fn len(&self) -> usize {
        if N > 0 {
            N
        } else {
            self.n
        }
    }

    /// Sine and cosine of every revolute angle from `q` itself.
    fn exact_angles(&mut self) {
        for l in 0..self.len() {
            (self.sin[l], self.cos[l]) = (self.revolute[l] * self.q[l]).sin_cos();
        }
    }

    /// World poses: the local joint transforms for all lanes at once, then the products
    /// down the tree, in place (a parent's lane precedes its children's).
    #[inline(always)]
    fn kinematics<const F: bool>(&mut self) {
        // Into the pose fields rather than local arrays, whose zeroing would not be
        // optimised away.
        for l in 0..L {
            let (s, c) = (self.sin[l], self.cos[l]);
            for k in 0..9 {
                self.rot[k][l] = madd::<F>(c, self.rot_c[k][l], madd::<F>(s, self.rot_s[k][l], self.rot_1[k][l]));
            }
            let d = (1.0 - self.revolute[l]) * self.q[l];
            for k in 0..3 {
                self.pos[k][l] = madd::<F>(d, self.slide[k][l], self.trans[k][l]);
            }
        }
        for i in 0..self.len() {
            if let Some(pa) = self.parent_of(i) {
                let r = mul3::<F>(&get(&self.rot, pa), &get(&self.rot, i));
                for k in 0..9 {
                    self.rot[k][i] = r[k];
                }
            }
        }
        // The placements in world axes for all lanes at once, then only their sums walk
        // down the tree.
        for l in 0..L {
            if let Some(pa) = self.parent_of(l) {
                let t = rot_mul::<F>(&get(&self.rot, pa), get3(&self.pos, l));
                set3(&mut self.pos, l, t);
            }
        }
        Self::sum_down(&self.parent, self.len(), &mut self.pos);
    }

    /// Motion subspaces, world centres of mass and inertias, and the composite inertias.
    #[inline(always)]
    fn inertias<const F: bool>(&mut self) {
        for l in 0..L {
            let r = get(&self.rot, l);
            let p = get3(&self.pos, l);
            let rv = |v: [f64; 3]| rot_mul::<F>(&r, v);
            let w = rv(get3(&self.axis, l));
            let rev = self.revolute[l];
            // Revolute: the body point at the origin moves with ω × (0 − p) = p × ω.
            set3(&mut self.s_ang, l, scale(w, rev));
            set3(&mut self.s_lin, l, scale_add::<F>(cross::<F>(p, w), rev, scale(w, 1.0 - rev)));
            let m = self.mass[l];
            let c = add(rv(get3(&self.com, l)), p);
            let ic = get(&self.inertia, l);
            // R I_c Rᵀ (row a of R I_c is I_c times row a of R, I_c being symmetric),
            // then the parallel-axis shift to the origin.
            let row = |a: usize| [r[3 * a], r[3 * a + 1], r[3 * a + 2]];
            let t = [sym_mul::<F>(ic, row(0)), sym_mul::<F>(ic, row(1)), sym_mul::<F>(ic, row(2))];
            let i_c = [
                dot::<F>(t[0], row(0)),
                dot::<F>(t[1], row(1)),
                dot::<F>(t[2], row(2)),
                dot::<F>(t[0], row(1)),
                dot::<F>(t[0], row(2)),
                dot::<F>(t[1], row(2)),
            ];
            let cc = dot::<F>(c, c);
            let i_o = [
                madd::<F>(m, madd::<F>(-c[0], c[0], cc), i_c[0]),
                madd::<F>(m, madd::<F>(-c[1], c[1], cc), i_c[1]),
                madd::<F>(m, madd::<F>(-c[2], c[2], cc), i_c[2]),
                madd::<F>(-(m * c[0]), c[1], i_c[3]),
                madd::<F>(-(m * c[0]), c[2], i_c[4]),
                madd::<F>(-(m * c[1]), c[2], i_c[5]),
            ];
            set3(&mut self.com_w, l, c);
            set3(&mut self.c_h, l, scale(c, m));
            for k in 0..6 {
                self.i_cw[k][l] = i_c[k];
                self.c_i[k][l] = i_o[k];
            }
            self.c_m[l] = m;
        }
        for i in (0..self.len()).rev() {
            if let Some(pa) = self.parent_of(i) {
                self.c_m[pa] += self.c_m[i];
                for k in 0..3 {
                    self.c_h[k][pa] += self.c_h[k][i];
                }
                for k in 0..6 {
                    self.c_i[k][pa] += self.c_i[k][i];
                }
            }
        }
    }

    /// The PD+g torques and the margins of [`Prediction::margins`].
    #[inline(always)]
    fn torques<const F: bool>(&mut self) {
        let mut m = [[0.0; L]; 3];
        for l in 0..L {
            let (q, dq) = (self.q[l], self.dq[l]);
            self.tau[l] = madd::<F>(self.kp[l], self.q_v[l] - q, madd::<F>(-self.kd[l], dq, self.gravity[l]));
            // Padding lanes have infinite limits.
            m[0][l] = self.tau_max[l] - self.tau[l].abs();
            m[1][l] = (self.q_max[l] - q).min(q - self.q_min[l]);
            m[2][l] = self.dq_max[l] - dq.abs();
        }
        self.margins = m.map(|x| x.into_iter().fold(f64::INFINITY, f64::min));
    }

    /// Body twists, then `C q̇` by Newton–Euler with `q̈ = 0` (gravity excluded), into
    /// `ddq ← K_P (q_v − q) − K_D q̇ − C q̇`.
    #[inline(always)]
    fn newton_euler<const F: bool>(&mut self) {
        for i in 0..self.len() {
            let (dq, sl, sa) = (self.dq[i], get3(&self.s_lin, i), get3(&self.s_ang, i));
            let (vl, va) = match self.parent_of(i) {
                None => (scale(sl, dq), scale(sa, dq)),
                Some(pa) => (scale_add::<F>(sl, dq, get3(&self.v_lin, pa)), scale_add::<F>(sa, dq, get3(&self.v_ang, pa))),
            };
            set3(&mut self.v_lin, i, vl);
            set3(&mut self.v_ang, i, va);
        }
        for l in 0..L {
            // The bias acceleration v × (S q̇) (= v_parent × S q̇, as S × S = 0).
            let dq = self.dq[l];
            let (ml, ma) = (scale(get3(&self.s_lin, l), dq), scale(get3(&self.s_ang, l), dq));
            let (vl, va) = (get3(&self.v_lin, l), get3(&self.v_ang, l));
            set3(&mut self.a_lin, l, add(cross::<F>(va, ml), cross::<F>(vl, ma)));
            set3(&mut self.a_ang, l, cross::<F>(va, ma));
        }
        Self::sum_down(&self.parent, self.len(), &mut self.a_lin);
        Self::sum_down(&self.parent, self.len(), &mut self.a_ang);
        for l in 0..L {
            // Newton–Euler about the centre of mass c, then the moment carried to the
            // origin: cheaper than applying the spatial inertia at the origin twice.
            let (m, c, i_c) = (self.mass[l], get3(&self.com_w, l), get(&self.i_cw, l));
            let (vl, w) = (get3(&self.v_lin, l), get3(&self.v_ang, l));
            let (al, alpha) = (get3(&self.a_lin, l), get3(&self.a_ang, l));
            let v_c = add(vl, cross::<F>(w, c));
            let a_c = add(add(al, cross::<F>(alpha, c)), cross::<F>(w, v_c));
            let f = scale(a_c, m);
            let n_c = add(sym_mul::<F>(i_c, alpha), cross::<F>(w, sym_mul::<F>(i_c, w)));
            set3(&mut self.f_lin, l, f);
            set3(&mut self.f_ang, l, add(n_c, cross::<F>(c, f)));
        }
        for l in 0..L {
            self.ddq[l] = madd::<F>(self.kp[l], self.q_v[l] - self.q[l], -self.kd[l] * self.dq[l]);
        }
        // `C q̇` joint by joint as the force sums climb the tree (leaves first: body i's
        // subtree force is complete when i is reached), cheaper than a lane pass after.
        for i in (0..self.len()).rev() {
            let (fl, fa) = (get3(&self.f_lin, i), get3(&self.f_ang, i));
            self.ddq[i] -= dot2::<F>(get3(&self.s_lin, i), fl, get3(&self.s_ang, i), fa);
            if let Some(pa) = self.parent_of(i) {
                for k in 0..3 {
                    self.f_lin[k][pa] += fl[k];
                    self.f_ang[k][pa] += fa[k];
                }
            }
        }
    }

    #[inline(always)]
    fn parent_of(&self, i: usize) -> Option<usize> {
        Self::parent_in(&self.parent, i)
    }

    /// Body `i`'s parent lane in `parent` ([`ClosedLoop::parent`]): a constant for a
    /// chain.
    #[inline(always)]
    fn parent_in(parent: &[usize; L], i: usize) -> Option<usize> {
        if N > 0 {
            i.checked_sub(1)
        } else {
            (parent[i] != usize::MAX).then_some(parent[i])
        }
    }

    /// `x[body] += x[parent]` over the first `n` bodies, root first, for every component
    /// of `x`: per-body terms summed down each path from the base.
    #[inline(always)]
    fn sum_down(parent: &[usize; L], n: usize, x: &mut [Lanes<L>]) {
        for i in 0..n {
            if let Some(pa) = Self::parent_in(parent, i) {
                for c in x.iter_mut() {
                    c[i] += c[pa];
                }
            }
        }
    }

    /// The lower triangle of the mass matrix from the composite inertias, `M_ij`
    /// (`i ≥ j`) stored in row `j`: `mass_matrix[j][i]`; and the gravity torques.
    #[inline(always)]
    fn mass_matrix<const F: bool>(&mut self) {
        let mut col_lin = [[0.0; L]; 3];
        let mut col_ang = [[0.0; L]; 3];
        for l in 0..L {
            let (sl, sa) = (get3(&self.s_lin, l), get3(&self.s_ang, l));
            let (fl, fa) = apply_inertia::<F>(self.c_m[l], get3(&self.c_h, l), get(&self.c_i, l), sl, sa);
            set3(&mut col_lin, l, fl);
            set3(&mut col_ang, l, fa);
            // Joint `l` carries its subtree accelerated upwards, `a = (up, 0)`:
            // `S_lᵀ I_l^c a = (I_l^c S_l) · a` (a spatial inertia is symmetric).
            self.gravity[l] = dot::<F>(fl, self.up);
        }
        // M_ij = S_j · (I_i^c S_i) for every i that body j supports (i itself included):
        // row j over all lanes at once, masked to j's subtree.
        for j in 0..self.len() {
            let (sl, sa) = (get3(&self.s_lin, j), get3(&self.s_ang, j));
            let (row, mask) = (&mut self.mass_matrix[j], &self.subtree[j]);
            for i in 0..L {
                row[i] = mask[i] * dot2::<F>(sl, get3(&col_lin, i), sa, get3(&col_ang, i));
            }
        }
    }

    /// The root-free Cholesky factorisation `M = L D Lᵀ` over the first `nq` lanes, and
    /// with it the forward substitution `ddq ← D⁻¹ L⁻¹ ddq`; false if `M` is not positive
    /// definite.
    ///
    /// # Performance
    /// The longest dependency chain of a prediction step: no square roots, one
    /// reciprocal per pivot, only the last product of each sum waiting for the element
    /// just computed, and each pivot's reciprocal needed only for its own column.
    #[inline(always)]
    fn factorize<const F: bool>(&mut self) -> bool {
        let n = self.len();
        let (m, u, x) = (&self.mass_matrix, &mut self.unit, &mut self.ddq);
        // Row i of `f`: L_ij D_j for j < i; `u[i][j] = L_ij`.
        let mut f = [0.0; L];
        for i in 0..n {
            for j in 0..i {
                let mut s = m[j][i];
                for k in 0..j {
                    s = madd::<F>(-f[k], u[j][k], s);
                }
                f[j] = s;
            }
            let (mut d, mut y) = (m[i][i], x[i]);
            for k in 0..i {
                u[i][k] = f[k] * self.inv_diag[k];
                d = madd::<F>(-f[k], u[i][k], d);
                y = madd::<F>(-u[i][k], x[k], y);
            }
            if !(d > 0.0) {
                return false;
            }
            self.inv_diag[i] = 1.0 / d;
            x[i] = y;
        }
        for i in 0..n {
            x[i] *= self.inv_diag[i];
        }
        true
    }

    /// `ddq ← L⁻ᵀ ddq`, completing `q̈ = M⁻¹ (K_P (q_v − q) − K_D q̇ − C q̇)`.
    #[inline(always)]
    fn back_substitute<const F: bool>(&mut self) {
        let (n, u, x) = (self.len(), &self.unit, &mut self.ddq);
        for i in (0..n).rev() {
            let mut s = x[i];
            for k in i + 1..n {
                s = madd::<F>(-u[k][i], x[k], s);
            }
            x[i] = s;
        }
    }
}

/// The closed-loop prediction as the rollout drives it, whatever the lane count.
pub(crate) trait Prediction: std::fmt::Debug + Send + Sync {
    /// Starts a prediction from the state `(q, dq)` with the reference `q_v` held,
    /// dimension `nq` each.
    fn reset(&mut self, q: &[f64], dq: &[f64], q_v: &[f64]);
    /// Everything at the current state that the step needs and the constraint checks
    /// read: poses, gravity torques, twists, and the factorised dynamics.
    fn sample(&mut self);
    /// The world body poses of the last `sample`, into `poses` (dimension `nq`).
    fn poses(&self, poses: &mut [Pose]);
    /// The velocity of the point `point` (body coordinates) of body `b` and the body's
    /// angular velocity, world axes, at the last `sample`.
    fn point_velocity(&self, b: usize, point: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>);
    /// The kinetic energy `½ q̇ᵀ M q̇` at the last `sample`.
    fn kinetic_energy(&self) -> f64;
    /// Whether the mass matrix of the last `sample` is positive definite (factorised).
    fn factored(&self) -> bool;
    /// One symplectic-Euler step of length `dt` from the last `sample`:
    /// `q̇ += dt q̈`, then `q += dt q̇`; false (and no step) if the mass matrix is not
    /// positive definite.
    fn advance(&mut self, dt: f64) -> bool;
    /// Positions, velocities and PD+g torques `τ = K_P (q_v − q) − K_D q̇ + g(q)` of the
    /// current sample, `nq` each.
    fn state(&self) -> (&[f64], &[f64], &[f64]);
    /// The smallest torque, joint-range and joint-speed margins over the joints at the
    /// current sample: `min τ_max − |τ|`, `min(q_max − q, q − q_min)`, `min q̇_max − |q̇|`.
    fn margins(&self) -> [f64; 3];
    /// A boxed copy.
    fn boxed_clone(&self) -> Box<dyn Prediction>;
}

impl Clone for Box<dyn Prediction> {
    fn clone(&self) -> Self {
        self.boxed_clone()
    }
}

/// Whether `model` is a serial chain of `n` joints: joint `i`'s parent is joint `i − 1`.
fn is_chain(model: &Model, n: usize) -> bool {
    model.nq() == n && model.joints.iter().enumerate().all(|(i, j)| j.parent == i.checked_sub(1))
}

/// The closed loop of `model` under the gains `kp`, `kd` (dimension `nq` each), with the
/// fewest lanes that hold its joints.
///
/// # Returns
/// An error beyond 32 joints.
pub(crate) fn prediction(model: &Model, kp: &[f64], kd: &[f64]) -> Result<Box<dyn Prediction>> {
    Ok(match model.nq() {
        7 if is_chain(model, 7) => Box::new(ClosedLoop::<8, 7>::new(model, kp, kd)?),
        0..=8 => Box::new(ClosedLoop::<8>::new(model, kp, kd)?),
        9..=16 => Box::new(ClosedLoop::<16>::new(model, kp, kd)?),
        17..=32 => Box::new(ClosedLoop::<32>::new(model, kp, kd)?),
        n => return Err(ErgError::Invalid(format!("the safety-margin rollout handles up to 32 joints, the robot has {n}"))),
    })
}

impl<const L: usize, const N: usize> Prediction for ClosedLoop<L, N> {
    fn reset(&mut self, q: &[f64], dq: &[f64], q_v: &[f64]) {
        self.q[..self.n].copy_from_slice(q);
        self.dq[..self.n].copy_from_slice(dq);
        self.q_v[..self.n].copy_from_slice(q_v);
        self.exact_angles();
    }

    fn sample(&mut self) {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: the CPU was found to support AVX2 and FMA in `new`.
            return unsafe { self.sample_avx2() };
        }
        self.sample_lanes::<false>();
    }

    fn poses(&self, poses: &mut [Pose]) {
        for (i, pose) in poses.iter_mut().enumerate().take(self.n) {
            *pose = Pose { rot: Matrix3::from_row_slice(&get(&self.rot, i)), trans: Vector3::from(get3(&self.pos, i)) };
        }
    }

    fn point_velocity(&self, b: usize, point: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        // Outside the FMA build: unfused.
        let p = rot_mul::<false>(&get(&self.rot, b), (*point).into());
        let (v, w) = (get3(&self.v_lin, b), get3(&self.v_ang, b));
        // The body point at x moves with v_O + ω × x.
        (Vector3::from(add(v, cross::<false>(w, add(p, get3(&self.pos, b))))), Vector3::from(w))
    }

    fn kinetic_energy(&self) -> f64 {
        // Only M_ij with i ≥ j is stored, in row j (see `mass_matrix`).
        let mut e = 0.0;
        for j in 0..self.n {
            let off: f64 = (j + 1..self.n).map(|i| self.mass_matrix[j][i] * self.dq[i]).sum();
            e += self.dq[j] * (0.5 * self.mass_matrix[j][j] * self.dq[j] + off);
        }
        e
    }

    fn factored(&self) -> bool {
        self.factored
    }

    fn advance(&mut self, dt: f64) -> bool {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: as in `sample`.
            return unsafe { self.advance_avx2(dt) };
        }
        self.advance_lanes::<false>(dt)
    }

    fn state(&self) -> (&[f64], &[f64], &[f64]) {
        (&self.q[..self.n], &self.dq[..self.n], &self.tau[..self.n])
    }

    fn margins(&self) -> [f64; 3] {
        self.margins
    }

    fn boxed_clone(&self) -> Box<dyn Prediction> {
        Box::new(self.clone())
    }
}

impl<const L: usize, const N: usize> ClosedLoop<L, N> {
    /// [`Prediction::sample`] compiled for AVX2 and FMA: twice the lanes per
    /// instruction, and each `a b + c` one fused instruction (and one rounding).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn sample_avx2(&mut self) {
        self.sample_lanes::<true>();
    }

    /// [`Prediction::advance`] compiled for AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn advance_avx2(&mut self, dt: f64) -> bool {
        self.advance_lanes::<true>(dt)
    }

    #[inline(always)]
    /// `F`: with fused multiply-adds (the FMA build).
    fn sample_lanes<const F: bool>(&mut self) {
        self.kinematics::<F>();
        self.inertias::<F>();
        self.newton_euler::<F>();
        self.mass_matrix::<F>();
        self.torques::<F>();
        self.factored = self.factorize::<F>();
    }

    #[inline(always)]
    fn advance_lanes<const F: bool>(&mut self, dt: f64) -> bool {
        if !self.factored {
            return false;
        }
        self.back_substitute::<F>();
        let mut big = 0.0f64;
        let mut step = [0.0; L];
        for l in 0..L {
            self.dq[l] = madd::<F>(dt, self.ddq[l], self.dq[l]);
            let q = madd::<F>(dt, self.dq[l], self.q[l]);
            // The change of the angle as stored, so that sine and cosine track q itself.
            step[l] = self.revolute[l] * (q - self.q[l]);
            self.q[l] = q;
            big = big.max(step[l].abs());
        }
        if big <= INCREMENTAL_ANGLE_MAX {
            for l in 0..L {
                let (sd, cd) = sin_cos_small::<F>(step[l]);
                let (s, c) = (self.sin[l], self.cos[l]);
                self.sin[l] = madd::<F>(s, cd, c * sd);
                self.cos[l] = madd::<F>(c, cd, -(s * sd));
            }
        } else {
            // Also a NaN step (a diverged prediction): the state carries the NaN on.
            self.exact_angles();
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ARM: &str = r#"<robot name="arm">
      <link name="base"/>
      <link name="a"><inertial><origin xyz="0 0 0.2"/><mass value="3"/><inertia ixx="0.05" ixy="0.001" ixz="0" iyy="0.04" iyz="0.002" izz="0.02"/></inertial></link>
      <link name="b"><inertial><origin xyz="0.1 0 0.1"/><mass value="1.5"/><inertia ixx="0.01" ixy="0" ixz="0.001" iyy="0.02" iyz="0" izz="0.015"/></inertial></link>
      <link name="c"><inertial><origin xyz="0 0.05 0"/><mass value="0.8"/><inertia ixx="0.004" ixy="0" ixz="0" iyy="0.003" iyz="0" izz="0.002"/></inertial></link>
      <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><origin xyz="0 0 0.3"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="100" velocity="3"/></joint>
      <joint name="j2" type="prismatic"><parent link="a"/><child link="b"/><origin xyz="0 0 0.4" rpy="0 0.3 0"/><axis xyz="1 0 0"/><limit lower="-0.5" upper="0.5" effort="100" velocity="1"/></joint>
      <joint name="j3" type="revolute"><parent link="b"/><child link="c"/><origin xyz="0.2 0 0.1" rpy="0 0 0.5"/><axis xyz="0.6 0 0.8"/><limit lower="-3" upper="3" effort="50" velocity="3"/></joint>
    </robot>"#;

    /// Runs `c` for 300 steps from a fixed state: (q, dq, tau) at the end.
    fn run<const N: usize>(mut c: ClosedLoop<8, N>) -> Vec<f64> {
        c.reset(&[0.2, 0.1, -0.4], &[0.5, -0.2, 1.0], &[1.0, -0.2, 0.3]);
        for _ in 0..300 {
            c.sample();
            assert!(c.advance(1e-3));
        }
        c.sample();
        let (q, dq, tau) = c.state();
        q.iter().chain(dq).chain(tau).copied().collect()
    }

    #[test]
    fn the_chain_specialisation_equals_the_generic_tree() {
        let model = Model::from_urdf_str(ARM, None, &[], None, &[]).unwrap();
        let (kp, kd) = ([30.0, 200.0, 5.0], [3.0, 20.0, 0.5]);
        let chain = run(ClosedLoop::<8, 3>::new(&model, &kp, &kd).unwrap());
        let tree = run(ClosedLoop::<8>::new(&model, &kp, &kd).unwrap());
        // The same operations in the same order: only the loop bounds became constants.
        assert_eq!(chain, tree);
        assert!(ClosedLoop::<8, 4>::new(&model, &kp, &kd).is_err(), "3 joints are not a chain of 4");
        assert!(!is_chain(&model, 4) && is_chain(&model, 3));
    }

    #[test]
    fn portable_and_avx2_builds_agree() {
        let model = Model::from_urdf_str(ARM, None, &[], None, &[]).unwrap();
        let mut portable = ClosedLoop::<8>::new(&model, &[30.0, 200.0, 5.0], &[3.0, 20.0, 0.5]).unwrap();
        if !crate::cpu::avx2_fma() {
            eprintln!("skipped: this CPU lacks AVX2/FMA, there is no AVX2 path to compare");
            return;
        }
        let avx2 = portable.clone();
        portable.avx2 = false;
        assert!(avx2.avx2, "the AVX2 build is the one compared with the portable one");
        let (a, b) = (run(portable), run(avx2));
        // The AVX2 build fuses each `a b + c` (one rounding instead of two): over 300 steps
        // the two drift apart by a few ulps (at most 1.9e-15 relative, measured).
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() <= 5e-15 * (1.0 + y.abs()), "{x} vs {y}");
        }
        assert!(a.iter().zip([0.2, 0.1, -0.4]).any(|(q, q0)| (q - q0).abs() > 0.05), "the arm moved");
    }
}
