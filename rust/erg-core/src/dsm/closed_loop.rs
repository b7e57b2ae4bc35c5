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
/// lanes, which the compiler vectorizes. Only what is inherently sequential — the pose,
/// velocity and acceleration recursions down the tree and the force and inertia sums up
/// it, the Cholesky solve — walks the bodies one by one. Same algorithms as
/// [`crate::algorithms`] (world frame at the origin, CRBA + Cholesky), same results to
/// rounding; gravity cancels between the PD+g law and the dynamics, so the step only
/// integrates `M q̈ = K_P (q_v − q) − K_D q̇ − C q̇`.
///
/// Angles are carried as sine and cosine from sample to sample and rotated by each
/// step's increment (a 13th-order series), which is exact to rounding and far cheaper
/// than a `sin_cos` per joint per step.
#[derive(Debug, Clone)]
pub(crate) struct ClosedLoop<const L: usize> {
    n: usize,
    /// Parent lane of each body, `usize::MAX` for the base.
    parent: [usize; L],
    /// `(i, j)` for every body `i` and every proper ancestor `j` of it.
    ancestors: Vec<(usize, usize)>,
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
    /// Sine and cosine of the revolute angles (0 and 1 elsewhere).
    sin: Lanes<L>,
    cos: Lanes<L>,
    /// World body poses.
    rot: M3<L>,
    pos: V3<L>,
    /// Motion subspaces at the world origin.
    s_lin: V3<L>,
    s_ang: V3<L>,
    /// Body inertias at the world origin: mass is `mass`, first moment, inertia.
    b_h: V3<L>,
    b_i: Sym3<L>,
    /// Composite (subtree) inertias at the world origin.
    c_m: Lanes<L>,
    c_h: V3<L>,
    c_i: Sym3<L>,
    /// Gravity torques `g(q)`.
    gravity: Lanes<L>,
    /// Body twists at the world origin, and the parent's (zero at the base).
    v_lin: V3<L>,
    v_ang: V3<L>,
    vp_lin: V3<L>,
    vp_ang: V3<L>,
    /// Bias accelerations, then body forces (the Newton–Euler recursion with q̈ = 0).
    a_lin: V3<L>,
    a_ang: V3<L>,
    f_lin: V3<L>,
    f_ang: V3<L>,
    /// Mass matrix, and `L D Lᵀ` factors: `L_ij D_j` below the diagonal, `D` on it, `L × L`.
    mass_matrix: [[f64; L]; L],
    factor: [[f64; L]; L],
    /// The unit lower-triangular `L` of `M = L D Lᵀ`, strictly below the diagonal.
    unit: [[f64; L]; L],
    inv_diag: Lanes<L>,
    /// `K_P (q_v − q) − K_D q̇ − C q̇`, then `q̈`.
    ddq: Lanes<L>,
}

/// The 3×3 product `a b`, row-major.
#[inline(always)]
fn mul3(a: &[f64; 9], b: &[f64; 9]) -> [f64; 9] {
    std::array::from_fn(|k| {
        let (r, c) = (k / 3, k % 3);
        a[3 * r] * b[c] + a[3 * r + 1] * b[3 + c] + a[3 * r + 2] * b[6 + c]
    })
}

#[inline(always)]
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

#[inline(always)]
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

#[inline(always)]
fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// Symmetric `[xx, yy, zz, xy, xz, yz]` times a vector.
#[inline(always)]
fn sym_mul(i: [f64; 6], v: [f64; 3]) -> [f64; 3] {
    [
        i[0] * v[0] + i[3] * v[1] + i[4] * v[2],
        i[3] * v[0] + i[1] * v[1] + i[5] * v[2],
        i[4] * v[0] + i[5] * v[1] + i[2] * v[2],
    ]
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
fn apply_inertia(m: f64, h: [f64; 3], i: [f64; 6], lin: [f64; 3], ang: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    (add(scale(lin, m), cross(ang, h)), add(cross(h, lin), sym_mul(i, ang)))
}

/// `sin δ` and `cos δ` for `|δ| ≤` [`INCREMENTAL_ANGLE_MAX`], Horner form.
#[inline(always)]
fn sin_cos_small(d: f64) -> (f64, f64) {
    // Reciprocal constants: a division per term would cost more than the whole series.
    let d2 = d * d;
    let s = d * (1.0 - d2 * (1.0 / 6.0) * (1.0 - d2 * (1.0 / 20.0) * (1.0 - d2 * (1.0 / 42.0) * (1.0 - d2 * (1.0 / 72.0) * (1.0 - d2 * (1.0 / 110.0))))));
    let c = 1.0
        - d2 * 0.5 * (1.0 - d2 * (1.0 / 12.0) * (1.0 - d2 * (1.0 / 30.0) * (1.0 - d2 * (1.0 / 56.0) * (1.0 - d2 * (1.0 / 90.0) * (1.0 - d2 * (1.0 / 132.0))))));
    (s, c)
}

impl<const L: usize> ClosedLoop<L> {
    /// The closed loop of `model` under the gains `kp`, `kd` (dimension `nq` each).
    ///
    /// # Returns
    /// An error if the model has more than `L` joints.
    pub(crate) fn new(model: &Model, kp: &[f64], kd: &[f64]) -> Result<Self> {
        let n = model.nq();
        if n > L {
            return Err(ErgError::Invalid(format!("{n} joints do not fit a {L}-lane closed loop")));
        }
        let z = [[0.0; L]; 3];
        let mut s = ClosedLoop {
            n,
            parent: [usize::MAX; L],
            ancestors: Vec::new(),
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
            sin: [0.0; L],
            cos: [1.0; L],
            rot: [[0.0; L]; 9],
            pos: z,
            s_lin: z,
            s_ang: z,
            b_h: z,
            b_i: [[0.0; L]; 6],
            c_m: [0.0; L],
            c_h: z,
            c_i: [[0.0; L]; 6],
            gravity: [0.0; L],
            v_lin: z,
            v_ang: z,
            vp_lin: z,
            vp_ang: z,
            a_lin: z,
            a_ang: z,
            f_lin: z,
            f_ang: z,
            mass_matrix: [[0.0; L]; L],
            factor: [[0.0; L]; L],
            unit: [[0.0; L]; L],
            inv_diag: [1.0; L],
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
            s.kp[l] = kp[l];
            s.kd[l] = kd[l];
            s.ancestors.extend(model.supports[l].iter().filter(|&&a| a != l).map(|&a| (l, a)));
        }
        Ok(s)
    }

    /// Mass matrix from the composite inertias of the last [`sample`].
    ///
    /// [`sample`]: ClosedLoop::sample
    #[inline(always)]
    fn mass_matrix(&mut self) {
        let mut col_lin = [[0.0; L]; 3];
        let mut col_ang = [[0.0; L]; 3];
        for l in 0..L {
            let (sl, sa) = (get3(&self.s_lin, l), get3(&self.s_ang, l));
            let (fl, fa) = apply_inertia(self.c_m[l], get3(&self.c_h, l), get(&self.c_i, l), sl, sa);
            set3(&mut col_lin, l, fl);
            set3(&mut col_ang, l, fa);
            // Padding lanes get a unit diagonal: decoupled, they keep q̈ = 0.
            self.mass_matrix[l][l] = if l < self.n { dot(sl, fl) + dot(sa, fa) } else { 1.0 };
        }
        for &(i, j) in &self.ancestors {
            let m = dot(get3(&self.s_lin, j), get3(&col_lin, i)) + dot(get3(&self.s_ang, j), get3(&col_ang, i));
            self.mass_matrix[i][j] = m;
            self.mass_matrix[j][i] = m;
        }
    }

    /// `ddq ← M⁻¹ ddq` by the root-free Cholesky factorisation `M = L D Lᵀ` over the
    /// first `nq` lanes (the padding lanes keep `q̈ = 0`).
    ///
    /// # Performance
    /// The factorisation is the longest dependency chain of a prediction step: no square
    /// roots, one reciprocal per pivot, and every inner sum over independent products.
    #[inline(always)]
    fn solve(&mut self) -> Result<()> {
        let n = self.n;
        let (m, f, u) = (&self.mass_matrix, &mut self.factor, &mut self.unit);
        // Row i: f[i][j] = L_ij D_j and u[i][j] = L_ij for j < i, D_i in f[i][i]. Only the
        // last product of each sum waits for the element just computed, and a pivot's
        // reciprocal is needed only for its own column of L.
        for i in 0..n {
            for j in 0..i {
                let mut s = m[i][j];
                for k in 0..j {
                    s -= f[i][k] * u[j][k];
                }
                f[i][j] = s;
            }
            let mut d = m[i][i];
            for k in 0..i {
                u[i][k] = f[i][k] * self.inv_diag[k];
                d -= f[i][k] * u[i][k];
            }
            if !(d > 0.0) {
                return Err(ErgError::Invalid(
                    "the mass matrix is not positive definite (a joint moves no mass?)".into(),
                ));
            }
            f[i][i] = d;
            self.inv_diag[i] = 1.0 / d;
        }
        let x = &mut self.ddq;
        // L y = b, then D z = y, then Lᵀ x = z.
        for i in 0..n {
            let mut s = x[i];
            for k in 0..i {
                s -= u[i][k] * x[k];
            }
            x[i] = s;
        }
        for i in (0..n).rev() {
            let mut s = x[i] * self.inv_diag[i];
            for k in i + 1..n {
                s -= u[k][i] * x[k];
            }
            x[i] = s;
        }
        Ok(())
    }
}

/// The closed-loop prediction as the rollout drives it, whatever the lane count.
pub(crate) trait Prediction: std::fmt::Debug + Send + Sync {
    /// Starts a prediction from the state `(q, dq)`, dimension `nq` each.
    fn reset(&mut self, q: &[f64], dq: &[f64]);
    /// The sample at the current state: world poses (into `poses`, dimension `nq`),
    /// motion subspaces, world and composite inertias, gravity torques and body twists.
    fn sample(&mut self, poses: &mut [Pose]);
    /// The twist of body `b` at the world origin `(linear, angular)`, after `sample`.
    fn twist(&self, b: usize) -> (Vector3<f64>, Vector3<f64>);
    /// The kinetic energy `½ q̇ᵀ M q̇` at the last `sample`.
    fn kinetic_energy(&mut self) -> f64;
    /// One symplectic-Euler step of length `dt` from the last `sample` with the
    /// reference `q_v` (dimension `nq`) held: `q̇ += dt q̈`, then `q += dt q̇`. An error
    /// if the mass matrix is not positive definite.
    fn advance(&mut self, q_v: &[f64], dt: f64) -> Result<()>;
    /// Positions, velocities and gravity torques of the current sample, `nq` each.
    fn state(&self) -> (&[f64], &[f64], &[f64]);
    /// A boxed copy.
    fn boxed_clone(&self) -> Box<dyn Prediction>;
}

impl Clone for Box<dyn Prediction> {
    fn clone(&self) -> Self {
        self.boxed_clone()
    }
}

/// The closed loop of `model` under the gains `kp`, `kd` (dimension `nq` each), with the
/// fewest lanes that hold its joints.
///
/// # Returns
/// An error beyond 32 joints.
pub(crate) fn prediction(model: &Model, kp: &[f64], kd: &[f64]) -> Result<Box<dyn Prediction>> {
    Ok(match model.nq() {
        0..=8 => Box::new(ClosedLoop::<8>::new(model, kp, kd)?),
        9..=16 => Box::new(ClosedLoop::<16>::new(model, kp, kd)?),
        17..=32 => Box::new(ClosedLoop::<32>::new(model, kp, kd)?),
        n => return Err(ErgError::Invalid(format!("the safety-margin rollout handles up to 32 joints, the robot has {n}"))),
    })
}

impl<const L: usize> Prediction for ClosedLoop<L> {
    fn reset(&mut self, q: &[f64], dq: &[f64]) {
        self.q[..self.n].copy_from_slice(q);
        self.dq[..self.n].copy_from_slice(dq);
        for l in 0..self.n {
            let (s, c) = (self.revolute[l] * q[l]).sin_cos();
            self.sin[l] = s;
            self.cos[l] = c;
        }
    }

    #[inline(always)]
    fn sample(&mut self, poses: &mut [Pose]) {
        let mut loc_rot = [[0.0; L]; 9];
        let mut loc_pos = [[0.0; L]; 3];
        for l in 0..L {
            let (s, c) = (self.sin[l], self.cos[l]);
            for k in 0..9 {
                loc_rot[k][l] = c * self.rot_c[k][l] + s * self.rot_s[k][l] + self.rot_1[k][l];
            }
            let d = (1.0 - self.revolute[l]) * self.q[l];
            for k in 0..3 {
                loc_pos[k][l] = self.trans[k][l] + d * self.slide[k][l];
            }
        }
        for i in 0..self.n {
            let (lr, lp) = (get(&loc_rot, i), get(&loc_pos, i));
            let (r, p) = match self.parent[i] {
                usize::MAX => (lr, lp),
                pa => {
                    let (pr, pp) = (get(&self.rot, pa), get(&self.pos, pa));
                    let t = [
                        pr[0] * lp[0] + pr[1] * lp[1] + pr[2] * lp[2],
                        pr[3] * lp[0] + pr[4] * lp[1] + pr[5] * lp[2],
                        pr[6] * lp[0] + pr[7] * lp[1] + pr[8] * lp[2],
                    ];
                    (mul3(&pr, &lr), add(t, pp))
                }
            };
            for k in 0..9 {
                self.rot[k][i] = r[k];
            }
            set3(&mut self.pos, i, p);
            poses[i] = Pose { rot: Matrix3::from_row_slice(&r), trans: Vector3::from(p) };
        }
        for l in 0..L {
            let r = get(&self.rot, l);
            let p = get3(&self.pos, l);
            let rv = |v: [f64; 3]| {
                [
                    r[0] * v[0] + r[1] * v[1] + r[2] * v[2],
                    r[3] * v[0] + r[4] * v[1] + r[5] * v[2],
                    r[6] * v[0] + r[7] * v[1] + r[8] * v[2],
                ]
            };
            let w = rv(get3(&self.axis, l));
            let rev = self.revolute[l];
            // Revolute: the body point at the origin moves with ω × (0 − p) = p × ω.
            set3(&mut self.s_ang, l, scale(w, rev));
            set3(&mut self.s_lin, l, add(scale(cross(p, w), rev), scale(w, 1.0 - rev)));
            let m = self.mass[l];
            let c = add(rv(get3(&self.com, l)), p);
            let ic = get(&self.inertia, l);
            // R I_c Rᵀ, then the parallel-axis shift to the origin.
            let t = [
                [r[0] * ic[0] + r[1] * ic[3] + r[2] * ic[4], r[0] * ic[3] + r[1] * ic[1] + r[2] * ic[5], r[0] * ic[4] + r[1] * ic[5] + r[2] * ic[2]],
                [r[3] * ic[0] + r[4] * ic[3] + r[5] * ic[4], r[3] * ic[3] + r[4] * ic[1] + r[5] * ic[5], r[3] * ic[4] + r[4] * ic[5] + r[5] * ic[2]],
                [r[6] * ic[0] + r[7] * ic[3] + r[8] * ic[4], r[6] * ic[3] + r[7] * ic[1] + r[8] * ic[5], r[6] * ic[4] + r[7] * ic[5] + r[8] * ic[2]],
            ];
            let row = |a: usize| [r[3 * a], r[3 * a + 1], r[3 * a + 2]];
            let cc = dot(c, c);
            let i_o = [
                dot(t[0], row(0)) + m * (cc - c[0] * c[0]),
                dot(t[1], row(1)) + m * (cc - c[1] * c[1]),
                dot(t[2], row(2)) + m * (cc - c[2] * c[2]),
                dot(t[0], row(1)) - m * c[0] * c[1],
                dot(t[0], row(2)) - m * c[0] * c[2],
                dot(t[1], row(2)) - m * c[1] * c[2],
            ];
            let h = scale(c, m);
            set3(&mut self.b_h, l, h);
            set3(&mut self.c_h, l, h);
            for k in 0..6 {
                self.b_i[k][l] = i_o[k];
                self.c_i[k][l] = i_o[k];
            }
            self.c_m[l] = m;
        }
        for i in (0..self.n).rev() {
            let pa = self.parent[i];
            if pa != usize::MAX {
                self.c_m[pa] += self.c_m[i];
                for k in 0..3 {
                    self.c_h[k][pa] += self.c_h[k][i];
                }
                for k in 0..6 {
                    self.c_i[k][pa] += self.c_i[k][i];
                }
            }
        }
        for l in 0..L {
            // Joint `l` carries its subtree accelerated upwards: the wrench
            // (M up, H × up) at the origin.
            let up = self.up;
            let f_lin = scale(up, self.c_m[l]);
            let f_ang = cross(get3(&self.c_h, l), up);
            self.gravity[l] = dot(get3(&self.s_lin, l), f_lin) + dot(get3(&self.s_ang, l), f_ang);
        }
        for i in 0..self.n {
            let (vl, va) = match self.parent[i] {
                usize::MAX => ([0.0; 3], [0.0; 3]),
                pa => (get3(&self.v_lin, pa), get3(&self.v_ang, pa)),
            };
            set3(&mut self.vp_lin, i, vl);
            set3(&mut self.vp_ang, i, va);
            let dq = self.dq[i];
            set3(&mut self.v_lin, i, add(vl, scale(get3(&self.s_lin, i), dq)));
            set3(&mut self.v_ang, i, add(va, scale(get3(&self.s_ang, i), dq)));
        }
    }

    #[inline]
    fn twist(&self, b: usize) -> (Vector3<f64>, Vector3<f64>) {
        (Vector3::from(get3(&self.v_lin, b)), Vector3::from(get3(&self.v_ang, b)))
    }

    fn kinetic_energy(&mut self) -> f64 {
        self.mass_matrix();
        let mut e = 0.0;
        for i in 0..self.n {
            let row: f64 = (0..self.n).map(|j| self.mass_matrix[i][j] * self.dq[j]).sum();
            e += 0.5 * self.dq[i] * row;
        }
        e
    }

    #[inline(always)]
    fn advance(&mut self, q_v: &[f64], dt: f64) -> Result<()> {
        for l in 0..L {
            // The bias acceleration v_parent × (S q̇) of the body.
            let dq = self.dq[l];
            let (ml, ma) = (scale(get3(&self.s_lin, l), dq), scale(get3(&self.s_ang, l), dq));
            let (vl, va) = (get3(&self.vp_lin, l), get3(&self.vp_ang, l));
            set3(&mut self.a_lin, l, add(cross(va, ml), cross(vl, ma)));
            set3(&mut self.a_ang, l, cross(va, ma));
        }
        for i in 0..self.n {
            let pa = self.parent[i];
            if pa != usize::MAX {
                for k in 0..3 {
                    self.a_lin[k][i] += self.a_lin[k][pa];
                    self.a_ang[k][i] += self.a_ang[k][pa];
                }
            }
        }
        for l in 0..L {
            let (m, h, io) = (self.mass[l], get3(&self.b_h, l), get(&self.b_i, l));
            let (vl, va) = (get3(&self.v_lin, l), get3(&self.v_ang, l));
            let (pl, pa) = apply_inertia(m, h, io, vl, va);
            let (fl, fa) = apply_inertia(m, h, io, get3(&self.a_lin, l), get3(&self.a_ang, l));
            // f = I a + v ×* (I v)
            set3(&mut self.f_lin, l, add(fl, cross(va, pl)));
            set3(&mut self.f_ang, l, add(fa, add(cross(vl, pl), cross(va, pa))));
        }
        for i in (0..self.n).rev() {
            let pa = self.parent[i];
            if pa != usize::MAX {
                for k in 0..3 {
                    self.f_lin[k][pa] += self.f_lin[k][i];
                    self.f_ang[k][pa] += self.f_ang[k][i];
                }
            }
        }
        for l in 0..L {
            let c_dq = dot(get3(&self.s_lin, l), get3(&self.f_lin, l)) + dot(get3(&self.s_ang, l), get3(&self.f_ang, l));
            let q_v = if l < self.n { q_v[l] } else { 0.0 };
            self.ddq[l] = self.kp[l] * (q_v - self.q[l]) - self.kd[l] * self.dq[l] - c_dq;
        }
        self.mass_matrix();
        self.solve()?;
        let mut big = 0.0f64;
        let mut step = [0.0; L];
        for l in 0..L {
            self.dq[l] += dt * self.ddq[l];
            let q = self.q[l] + dt * self.dq[l];
            // The change of the angle as stored, so that sine and cosine track q itself.
            step[l] = self.revolute[l] * (q - self.q[l]);
            self.q[l] = q;
            big = big.max(step[l].abs());
        }
        if big <= INCREMENTAL_ANGLE_MAX {
            for l in 0..L {
                let (sd, cd) = sin_cos_small(step[l]);
                let (s, c) = (self.sin[l], self.cos[l]);
                self.sin[l] = s * cd + c * sd;
                self.cos[l] = c * cd - s * sd;
            }
        } else {
            // Also a NaN step (a diverged prediction): the state carries the NaN on.
            for l in 0..self.n {
                let (s, c) = (self.revolute[l] * self.q[l]).sin_cos();
                self.sin[l] = s;
                self.cos[l] = c;
            }
        }
        Ok(())
    }

    fn state(&self) -> (&[f64], &[f64], &[f64]) {
        (&self.q[..self.n], &self.dq[..self.n], &self.gravity[..self.n])
    }

    fn boxed_clone(&self) -> Box<dyn Prediction> {
        Box::new(self.clone())
    }
}
