use super::lever::shape_lever_arms;
use crate::error::Result;
use crate::geometry::{DistanceWorkspace, MinPair, PairKind, PerClass, RobotGeometry, Scene};
use crate::model::{Data, Model};

/// Absorbs rounding in the carried bounds (m): the closed-form distances are exact to
/// ~1e-15 and the convex solver to ~1e-12, far below this.
const SLACK: f64 = 1e-9;

/// Per-pair screening of the distance classes along one prediction.
///
/// At an epoch configuration `q_e` (time `t_e`) every pair `p` gets a lower bound `b_p`
/// on its value `d_p − s_p t` (its bounding-sphere bound), and each class's pairs are
/// sorted by it. Between `q_e` and `q` a point of robot shape `a` moves at most
/// `L_a = Σ_i r_{a,i} |q_i − q_e,i|` over its chain (per-shape lever arms), so
/// `d_p − s_p t ≥ b_p − L_p − s_p (t − t_e)` with `L_p = L_a` for an obstacle pair. A
/// self pair's distance depends only on the joints that are not common ancestors of
/// both shapes (the common ones move both rigidly), so there `L_p` sums the lever arms
/// of those joints only. A pair whose screened bound is at or above what could still
/// change the class's minimum is skipped without touching its geometry, and the sorted
/// order ends each class's scan at the first `b_p` beyond the largest possible travel.
///
/// Whenever a pair's bound or exact value `v` is computed at a later sample `k`, the
/// triangle inequality `L(q, q_k) ≤ L(q, q_e) + L(q_k, q_e)` keeps
/// `v − L_p(q_k) + s_p (t_k − t_e)` valid as its epoch bound: `b_p` is raised to it when
/// larger (the sort key stays the epoch's).
#[derive(Debug, Clone)]
pub(super) struct PairScreen {
    /// The robot shapes' chains, concatenated: joint and lever arm per entry, with one
    /// extra zero-lever entry closing each shape (its travel tail is then 0).
    chain_joint: Vec<usize>,
    chain_lever: Vec<f64>,
    /// Start of each shape's chain in the concatenation.
    chain_start: Vec<usize>,
    /// Per chain entry, the travel of its shape from that joint down (tail sums).
    tail: Vec<f64>,
    /// `|q − q_e|` per joint.
    step: Vec<f64>,
    /// The workspace layout the pair tables below are built for.
    layout: Option<u64>,
    /// Per pair: the `tail` entries whose sum is its travel.
    travel_at: Vec<[usize; 2]>,
    /// Per pair: class (0 obstacles, 1 humans, 2 self) and speed bound.
    class: Vec<u8>,
    speed: Vec<f64>,
    /// Per pair: the epoch bound (raised along the epoch) and the sort key.
    bound: Vec<f64>,
    key: Vec<f64>,
    /// Pair indices grouped by class, each group sorted by `key` at the epoch.
    order: Vec<usize>,
    class_end: [usize; 3],
    class_speed: [f64; 3],
    q_e: Vec<f64>,
    t_e: f64,
    epoch: bool,
    /// A new epoch starts once some robot shape may have moved this far (m) since the
    /// last one.
    epoch_travel: f64,
}

impl PairScreen {
    /// A screen for `geometry` on `model` (no pair layout yet).
    ///
    /// # Arguments
    /// * `epoch_travel` - the shape travel (m) after which a new epoch starts. Larger:
    ///   fewer epochs (each bounds every pair by its bounding spheres and sorts) but
    ///   looser screens in between.
    pub(super) fn new(model: &Model, geometry: &RobotGeometry, epoch_travel: f64) -> Self {
        let (mut chain_joint, mut chain_lever, mut chain_start) = (Vec::new(), Vec::new(), Vec::new());
        for (shape, arms) in geometry.shapes.iter().zip(shape_lever_arms(model, geometry)) {
            chain_start.push(chain_joint.len());
            if let Some(body) = shape.body {
                chain_joint.extend_from_slice(&model.supports[body]);
                chain_lever.extend_from_slice(&arms);
            }
            chain_joint.push(0);
            chain_lever.push(0.0);
        }
        let entries = chain_joint.len();
        PairScreen {
            chain_joint,
            chain_lever,
            chain_start,
            tail: vec![0.0; entries],
            step: vec![0.0; model.nq()],
            layout: None,
            travel_at: Vec::new(),
            class: Vec::new(),
            speed: Vec::new(),
            bound: Vec::new(),
            key: Vec::new(),
            order: Vec::new(),
            class_end: [0; 3],
            class_speed: [0.0; 3],
            q_e: vec![0.0; model.nq()],
            t_e: 0.0,
            epoch: false,
            epoch_travel,
        }
    }

    /// Forgets the epoch (start of an evaluation: the obstacles may have moved).
    pub(super) fn reset(&mut self) {
        self.epoch = false;
    }

    /// Builds the pair tables for the workspace's layout; allocates only when it changed.
    fn sync(&mut self, model: &Model, geometry: &RobotGeometry, ws: &DistanceWorkspace) {
        if self.layout == ws.layout() {
            return;
        }
        let pairs = ws.pairs();
        let chain_len = |s: usize| geometry.shapes[s].body.map_or(0, |b| model.supports[b].len());
        self.travel_at = pairs
            .iter()
            .map(|p| match p.kind {
                PairKind::Obstacle { .. } => [self.chain_start[p.shape], self.chain_start[p.shape] + chain_len(p.shape)],
                PairKind::SelfCollision { other } => {
                    let chain = |s: usize| geometry.shapes[s].body.map_or(&[][..], |b| &model.supports[b][..]);
                    let common = chain(p.shape).iter().zip(chain(other)).take_while(|(a, b)| a == b).count();
                    [self.chain_start[p.shape] + common, self.chain_start[other] + common]
                }
            })
            .collect();
        self.class = pairs.iter().map(|p| p.kind.class() as u8).collect();
        self.speed = vec![0.0; pairs.len()];
        self.bound = vec![0.0; pairs.len()];
        self.key = vec![0.0; pairs.len()];
        self.order = (0..pairs.len()).collect();
        self.order.sort_by_key(|&p| self.class[p]);
        for c in 0..3 {
            self.class_end[c] = self.class.iter().filter(|&&k| k as usize <= c).count();
        }
        self.layout = ws.layout();
    }

    /// Starts an epoch at the current sample: every pair's bounding-sphere bound, each
    /// class sorted by it.
    fn start_epoch(&mut self, scene: &Scene, ws: &DistanceWorkspace, q: &[f64], t: f64) {
        self.class_speed = [0.0; 3];
        for p in 0..self.key.len() {
            let b = ws.pair_lower_bound(scene, p, t);
            self.bound[p] = b;
            self.key[p] = b;
            self.speed[p] = ws.pair_speed(scene, p);
            let c = self.class[p] as usize;
            self.class_speed[c] = self.class_speed[c].max(self.speed[p]);
        }
        let mut start = 0;
        for &end in &self.class_end {
            insertion_sort(&mut self.order[start..end], &self.key);
            start = end;
        }
        self.q_e.copy_from_slice(q);
        self.t_e = t;
        self.tail.fill(0.0);
        self.epoch = true;
    }

    /// The travel tails of every shape since the epoch; returns the largest shape travel.
    fn update_travel(&mut self, q: &[f64]) -> f64 {
        for ((s, a), b) in self.step.iter_mut().zip(q).zip(&self.q_e) {
            *s = (a - b).abs();
        }
        let mut largest = 0.0_f64;
        for (s, &start) in self.chain_start.iter().enumerate() {
            let end = self.chain_start.get(s + 1).copied().unwrap_or(self.tail.len()) - 1;
            // The closing entry stays 0; sum the tail from the leaf up.
            let mut acc = 0.0;
            for i in (start..end).rev() {
                acc += self.chain_lever[i] * self.step[self.chain_joint[i]];
                self.tail[i] = acc;
            }
            // NaN (a diverged prediction) or +inf (unbounded levers) force a new epoch.
            largest = if acc.is_nan() || largest.is_nan() { f64::NAN } else { largest.max(acc) };
        }
        largest
    }

    /// [`min_distances`](crate::geometry::min_distances) at configuration `q`, time `t`, with the same contract and the
    /// same results (ties go to the first pair in layout order), computing only the
    /// pairs the screen cannot exclude.
    ///
    /// # Arguments
    /// * `data` - forward kinematics at `q`.
    /// * `cutoff` - per class, as for [`min_distances`](crate::geometry::min_distances) (`−∞`: class not wanted).
    ///
    /// # Performance
    /// A few operations per robot shape and per screened pair; bounding spheres and
    /// distances only for the pairs that pass. No allocation once synchronised.
    #[allow(clippy::too_many_arguments)]
    // Kept out of the rollout loop: inlined, it costs the dynamics more than the call.
    #[inline(never)]
    pub(super) fn min_distances(
        &mut self,
        model: &Model,
        data: &Data,
        geometry: &RobotGeometry,
        scene: &Scene,
        ws: &mut DistanceWorkspace,
        q: &[f64],
        t: f64,
        cutoff: &PerClass<f64>,
    ) -> Result<PerClass<MinPair>> {
        ws.sync(model, geometry, scene)?;
        self.sync(model, geometry, ws);
        let mut largest = if self.epoch { self.update_travel(q) } else { f64::NAN };
        if largest <= self.epoch_travel {
            ws.new_configuration();
        } else {
            ws.place(geometry, data);
            self.start_epoch(scene, ws, q, t);
            largest = 0.0;
        }
        let since = t - self.t_e;
        let cut = [cutoff.obstacles, cutoff.humans, cutoff.self_collision];
        let none = MinPair { value: f64::INFINITY, pair: None };
        let mut best = [none; 3];
        let mut start = 0;
        for c in 0..3 {
            let (range, cut) = (start..self.class_end[c], cut[c]);
            start = self.class_end[c];
            if cut == f64::NEG_INFINITY {
                continue;
            }
            let moving = if c == 2 { 2.0 * largest } else { largest };
            let reach = moving + self.class_speed[c] * since + SLACK;
            let best = &mut best[c];
            for &p in &self.order[range] {
                // Sorted keys: no later pair of the class can pass either.
                let first = self.key[p] - reach;
                if first >= cut || first > best.value {
                    break;
                }
                let [i, j] = self.travel_at[p];
                let travel = self.tail[i] + self.tail[j];
                let lost = travel + self.speed[p] * since;
                let screened = self.bound[p] - lost - SLACK;
                if screened >= cut || screened > best.value {
                    continue;
                }
                ws.place_pair(geometry, data, p);
                let gained = travel - self.speed[p] * since;
                let lb = ws.pair_lower_bound(scene, p, t);
                if lb >= cut || lb > best.value {
                    self.bound[p] = self.bound[p].max(lb - gained);
                    continue;
                }
                let value = ws.pair_value(scene, p, t);
                self.bound[p] = self.bound[p].max(value - gained);
                if value.is_nan() {
                    // A NaN distance counts as −∞: an obstacle never vanishes.
                    *best = MinPair { value: f64::NEG_INFINITY, pair: Some(p) };
                } else if value < best.value || (value == best.value && best.pair.is_some_and(|b| p < b)) {
                    *best = MinPair { value, pair: Some(p) };
                }
            }
        }
        Ok(PerClass { obstacles: best[0], humans: best[1], self_collision: best[2] })
    }
}

/// Sorts `order` by `key[order[i]]` in place (in the order of `f64::total_cmp`).
///
/// # Performance
/// Linear in the length plus the number of inversions: the previous epoch's order is
/// almost sorted for the next one (bounds change little between epochs), where this
/// costs a few times less than a general sort.
fn insertion_sort(order: &mut [usize], key: &[f64]) {
    for i in 1..order.len() {
        let p = order[i];
        let k = key[p];
        let mut j = i;
        while j > 0 && key[order[j - 1]].total_cmp(&k).is_gt() {
            order[j] = order[j - 1];
            j -= 1;
        }
        order[j] = p;
    }
}

