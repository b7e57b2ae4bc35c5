use super::report::Class;

/// The distance classes, in the order of [`DistanceBounds`]' arrays.
pub(super) const DISTANCE_CLASSES: [Class; 3] = [Class::Obstacles, Class::Humans, Class::SelfCollision];

/// A lower bound on one class's minimum, valid at a reference sample.
#[derive(Debug, Clone, Copy)]
struct Reference {
    value: f64,
    pair: Option<usize>,
    t: f64,
}

/// Lower bounds on the distance classes' minima, carried from the sample where they
/// were last evaluated to later ones.
///
/// Between the reference configuration `q_ref` and `q`, every robot point has moved at
/// most `L = Σ_j r_j |q_j − q_ref,j|` (the lever arms `r_j`), so each robot–obstacle
/// value `d − s t` has dropped by at most `L + s_max (t − t_ref)`, and each self distance
/// by at most `2L`. The exact mode skips a class while this bound stays at or above what
/// could still lower its running minimum; the fast mode uses it as the margin between
/// its checks.
#[derive(Debug, Clone)]
pub(super) struct DistanceBounds {
    refs: [Reference; 3],
    /// Reference configurations, `3 × nq`.
    q_ref: Vec<f64>,
}

impl DistanceBounds {
    pub(super) fn new(nq: usize) -> Self {
        let unknown = Reference { value: f64::NEG_INFINITY, pair: None, t: 0.0 };
        DistanceBounds { refs: [unknown; 3], q_ref: vec![0.0; 3 * nq] }
    }

    /// Forgets every bound (start of an evaluation).
    pub(super) fn reset(&mut self) {
        for r in &mut self.refs {
            r.value = f64::NEG_INFINITY;
        }
    }

    /// The lower bound of class `c` at `q`, time `t`, for obstacles of speed at most
    /// `speed`; `−∞` (or NaN, with unbounded lever arms) when nothing is known.
    #[inline]
    pub(super) fn bound(&self, c: usize, lever: &[f64], q: &[f64], t: f64, speed: f64) -> f64 {
        let r = &self.refs[c];
        if r.value == f64::NEG_INFINITY {
            return r.value;
        }
        let n = q.len();
        let travel: f64 = lever.iter().zip(q.iter().zip(&self.q_ref[c * n..(c + 1) * n])).map(|(r, (a, b))| r * (a - b).abs()).sum();
        let moving = if DISTANCE_CLASSES[c] == Class::SelfCollision { 2.0 * travel } else { travel };
        r.value - moving - speed * (t - r.t)
    }

    /// The pair behind class `c`'s bound.
    pub(super) fn pair(&self, c: usize) -> Option<usize> {
        self.refs[c].pair
    }

    /// Class `c` is at least `value` at `q`, time `t`.
    pub(super) fn set(&mut self, c: usize, value: f64, pair: Option<usize>, q: &[f64], t: f64) {
        let n = q.len();
        self.refs[c] = Reference { value, pair, t };
        self.q_ref[c * n..(c + 1) * n].copy_from_slice(q);
    }
}
