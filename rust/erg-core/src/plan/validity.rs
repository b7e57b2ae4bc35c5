//! Valid configurations and edges: clearance beyond the static margins, certified along
//! whole joint-space segments by the lever-arm bound.

use crate::algorithms::forward_kinematics;
use crate::dsm::lever_arms;
use crate::error::{check_vector, ErgError, Result};
use crate::geometry::{min_distances, DistanceWorkspace, PerClass, RobotGeometry, Scene};
use crate::model::{Data, Model};

/// Clearances beyond this (m) are not resolved: the distance screen skips pairs farther
/// than it, and an edge check then advances by at most this much per evaluation.
const CLEARANCE_CAP: f64 = 0.25;

/// Below this margin (m) an edge point counts as touching the requirement: the
/// advancement would crawl.
const MIN_MARGIN: f64 = 1e-4;

/// Distance evaluations one edge may take before it is declared invalid (it is then
/// within a few [`MIN_MARGIN`] of the requirement along most of its length).
const MAX_EDGE_CHECKS: usize = 2000;

/// How fast (m of required clearance per m of lever length) the requirement grows from
/// an anchor's own clearance to the full clearance: slow, so that a path may leave a
/// start close to δ while its clearance grows more slowly than the (conservative)
/// lever bound.
const RAMP_SLOPE: f64 = 0.1;

/// Checks configurations and joint-space segments against a scene.
///
/// The *clearance* of `q` is the smallest, over every robot–obstacle and self pair, of
/// its signed distance less its class's δ (capped at 0.25 m). No robot point moves by
/// more than `L(Δq) = Σ_j r_j |Δq_j|` (m) when the joints move by `Δq` (`r`: the
/// lever arms, [`lever_arms`]), and for a self pair only the joints moving one shape but
/// not the other change its distance, each counted once: so the clearance is
/// 1-Lipschitz in `L`. An edge is certified by conservative advancement: from a point
/// whose clearance exceeds the requirement by `m`, every point within `L ≤ m` along
/// the edge meets the requirement too, so the next point checked is that far on.
///
/// The *requirement* at `q` is the planner's clearance `c`, relaxed near the anchors
/// (the start and the goal, whose own clearance may be smaller):
/// `min(c, min_a (c_a + 0.1 · L(q − q_a)))`, `c_a` half the anchor's clearance (at
/// most `c`). It is 0.1-Lipschitz in `L`, so the margin (clearance less requirement)
/// is 1.1-Lipschitz and edges advance by margin / 1.1.
pub struct Validity<'a> {
    model: &'a Model,
    geometry: &'a RobotGeometry,
    scene: &'a Scene,
    data: Data,
    ws: DistanceWorkspace,
    lever: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    delta: PerClass<f64>,
    cutoff: PerClass<f64>,
    point: Vec<f64>,
    checks: usize,
    full: f64,
    anchors: Vec<(Vec<f64>, f64)>,
}

impl<'a> Validity<'a> {
    /// A checker for `scene`, with the static margins `delta` per class, `delta_q` off
    /// the joint limits, and `clearance` (m) required beyond the margins (no anchors yet).
    ///
    /// # Returns
    /// An error if the scene exempts a link the robot lacks, or if a joint's range
    /// less `delta_q` is empty.
    pub fn new(model: &'a Model, geometry: &'a RobotGeometry, scene: &'a Scene, delta: PerClass<f64>, delta_q: f64, clearance: f64) -> Result<Self> {
        let mut ws = DistanceWorkspace::new(model, geometry);
        ws.sync(model, geometry, scene)?;
        let lower: Vec<f64> = model.joints.iter().map(|j| j.q_min + delta_q).collect();
        let upper: Vec<f64> = model.joints.iter().map(|j| j.q_max - delta_q).collect();
        if let Some(j) = (0..lower.len()).find(|&j| !(lower[j] < upper[j])) {
            return Err(ErgError::Invalid(format!("joint {} has no range left within delta_q = {delta_q}", model.joints[j].name)));
        }
        let lever = lever_arms(model, geometry);
        if lever.iter().any(|r| !r.is_finite()) {
            return Err(ErgError::Invalid("a prismatic joint with an unbounded range: no lever-arm bound to plan with".into()));
        }
        let cutoff = PerClass {
            obstacles: delta.obstacles + CLEARANCE_CAP,
            humans: delta.humans + CLEARANCE_CAP,
            self_collision: delta.self_collision + CLEARANCE_CAP,
        };
        Ok(Validity {
            model,
            geometry,
            scene,
            data: Data::new(model),
            ws,
            lever,
            lower,
            upper,
            delta,
            cutoff,
            point: vec![0.0; model.nq()],
            checks: 0,
            full: clearance,
            anchors: Vec::new(),
        })
    }

    /// Number of joints.
    pub fn nq(&self) -> usize {
        self.lower.len()
    }

    /// The sampling box `[q_min + delta_q, q_max − delta_q]`: lower and upper corners.
    pub fn bounds(&self) -> (&[f64], &[f64]) {
        (&self.lower, &self.upper)
    }

    /// Whether `q` lies in the sampling box (which is convex: so do the edges between
    /// points in it).
    pub fn in_range(&self, q: &[f64]) -> bool {
        q.iter().zip(&self.lower).zip(&self.upper).all(|((x, lo), hi)| lo <= x && x <= hi)
    }

    /// `L(b − a) = Σ_j r_j |b_j − a_j|` (m): a bound on how far any robot point moves
    /// between `a` and `b`.
    pub fn lever_length(&self, a: &[f64], b: &[f64]) -> f64 {
        a.iter().zip(b).zip(&self.lever).map(|((x, y), r)| r * (y - x).abs()).sum()
    }

    /// The clearance of `q` (m), capped at 0.25 m.
    ///
    /// # Returns
    /// An error if `q` has the wrong length or is not finite.
    pub fn clearance(&mut self, q: &[f64]) -> Result<f64> {
        let cutoff = self.cutoff;
        self.min_clearance(q, &cutoff).map(|c| c.min(CLEARANCE_CAP))
    }

    /// The clearance of `q` (m), not capped.
    pub fn exact_clearance(&mut self, q: &[f64]) -> Result<f64> {
        let inf = PerClass { obstacles: f64::INFINITY, humans: f64::INFINITY, self_collision: f64::INFINITY };
        self.min_clearance(q, &inf)
    }

    fn min_clearance(&mut self, q: &[f64], cutoff: &PerClass<f64>) -> Result<f64> {
        check_vector("q", q, self.nq())?;
        forward_kinematics(self.model, &mut self.data, q)?;
        let m = min_distances(self.model, &self.data, self.geometry, self.scene, &mut self.ws, 0.0, cutoff)?;
        self.checks += 1;
        let d = &self.delta;
        Ok((m.obstacles.value - d.obstacles).min(m.humans.value - d.humans).min(m.self_collision.value - d.self_collision))
    }

    /// Adds `q` as an anchor (the requirement near it is relaxed to half its own
    /// clearance) and returns its clearance (m).
    ///
    /// # Returns
    /// An error if `q` has the wrong length or is not finite.
    pub fn anchor(&mut self, q: &[f64]) -> Result<f64> {
        let c = self.exact_clearance(q)?;
        self.anchors.push((q.to_vec(), (0.5 * c).min(self.full)));
        Ok(c)
    }

    /// The clearance required at `q` (m).
    pub fn required(&self, q: &[f64]) -> f64 {
        self.anchors.iter().fold(self.full, |r, (a, c)| r.min(c + RAMP_SLOPE * self.lever_length(q, a)))
    }

    /// Clearance less requirement at `q` (m), `−inf` outside the sampling box; a
    /// configuration is valid where it is positive.
    pub fn margin(&mut self, q: &[f64]) -> Result<f64> {
        check_vector("q", q, self.nq())?;
        if !self.in_range(q) {
            return Ok(f64::NEG_INFINITY);
        }
        Ok(self.clearance(q)? - self.required(q))
    }

    /// Whether `q` is valid: in the sampling box, with a margin of at least 0.1 mm.
    pub fn point(&mut self, q: &[f64]) -> Result<bool> {
        Ok(self.margin(q)? >= MIN_MARGIN)
    }

    /// Whether every point of the segment `a → b` is valid (in the box, margin > 0).
    /// Conservative: a valid verdict is certain; an invalid one may be wrong by the
    /// 0.1 mm resolution.
    ///
    /// # Returns
    /// An error if `a` or `b` has the wrong length or is not finite.
    pub fn edge(&mut self, a: &[f64], b: &[f64]) -> Result<bool> {
        check_vector("a", a, self.nq())?;
        check_vector("b", b, self.nq())?;
        if !(self.in_range(a) && self.in_range(b)) {
            return Ok(false);
        }
        let length = self.lever_length(a, b) * (1.0 + RAMP_SLOPE);
        let mut t = 0.0;
        for _ in 0..MAX_EDGE_CHECKS {
            let mut point = std::mem::take(&mut self.point);
            for ((p, x), y) in point.iter_mut().zip(a).zip(b) {
                *p = x + t * (y - x);
            }
            let margin = self.margin(&point);
            self.point = point;
            let margin = margin?;
            if margin < MIN_MARGIN {
                return Ok(false);
            }
            if length <= 0.0 {
                return Ok(true);
            }
            t += margin / length;
            if t >= 1.0 {
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// Distance evaluations so far.
    pub fn checks(&self) -> usize {
        self.checks
    }
}
