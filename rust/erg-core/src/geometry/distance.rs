//! Distances of every robot–obstacle and self pair for one configuration.

use nalgebra::Vector3;

use super::contact::{rounded_halfspace, ConvexSolver, PairContact};
use super::gradient::{wrench, Block, JointColumns, LANES};
use super::primitive::{BoundingSphere, Rounded};
use super::robot::{place_shapes, RobotGeometry};
use super::scene::{Group, ObstacleId, Scene, Solid};
use super::segment::SquaredLength;
use crate::error::Result;
use crate::model::{Data, Model};

/// What a robot shape is paired with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PairKind {
    /// An obstacle of the scene.
    Obstacle {
        /// Its position in [`Scene::obstacles`].
        index: usize,
        /// Its id.
        id: ObstacleId,
        /// Its DSM class.
        group: Group,
    },
    /// Another robot shape.
    SelfCollision {
        /// Index of the other shape (`b`; the pair's `shape` is `a`).
        other: usize,
    },
}

/// One evaluated pair: a robot shape and what it is paired with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pair {
    /// Index of the robot shape in [`RobotGeometry::shapes`].
    pub shape: usize,
    /// The other side.
    pub kind: PairKind,
}

/// The names of the pair classes, indexed by [`PairKind::class`]: the DSM's and the
/// configuration's names of the three distance classes.
pub const PAIR_CLASSES: [&str; 3] = ["obstacles", "humans", "self_collision"];

impl PairKind {
    /// The pair's margin class as an index in [`PerClass`] order, and in
    /// [`PAIR_CLASSES`]: 0 obstacles, 1 humans, 2 self-collision.
    #[inline]
    pub fn class(&self) -> usize {
        match self {
            PairKind::Obstacle { group: Group::Obstacle, .. } => 0,
            PairKind::Obstacle { group: Group::Human, .. } => 1,
            PairKind::SelfCollision { .. } => 2,
        }
    }
}

/// One value per margin class.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PerClass<T> {
    /// Robot–obstacle pairs of [`Group::Obstacle`].
    pub obstacles: T,
    /// Robot–obstacle pairs of [`Group::Human`].
    pub humans: T,
    /// Self-collision pairs.
    pub self_collision: T,
}

impl<T> PerClass<T> {
    fn get_mut(&mut self, kind: &PairKind) -> &mut T {
        match kind {
            PairKind::Obstacle { group: Group::Obstacle, .. } => &mut self.obstacles,
            PairKind::Obstacle { group: Group::Human, .. } => &mut self.humans,
            PairKind::SelfCollision { .. } => &mut self.self_collision,
        }
    }

    fn get(&self, kind: &PairKind) -> &T {
        match kind {
            PairKind::Obstacle { group: Group::Obstacle, .. } => &self.obstacles,
            PairKind::Obstacle { group: Group::Human, .. } => &self.humans,
            PairKind::SelfCollision { .. } => &self.self_collision,
        }
    }
}

/// The minimum of a class and the pair that attains it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MinPair {
    /// Minimum over the class's evaluated pairs of `distance − speed · t` (m), a NaN
    /// counted as `−inf`; `+inf` when no pair was evaluated.
    pub value: f64,
    /// Index into [`DistanceWorkspace::pairs`] of the minimising pair.
    pub pair: Option<usize>,
}

/// Everything a distance evaluation writes, sized once for a robot and a scene layout.
///
/// Created for one [`RobotGeometry`]; always pass that geometry with it. Synchronising
/// with a scene ([`sync`](DistanceWorkspace::sync), done by [`distances`] and
/// [`min_distances`]) allocates only when the scene's layout changed (obstacles added
/// or removed, or another scene): moving obstacles never re-sizes anything.
#[derive(Debug, Clone)]
pub struct DistanceWorkspace {
    nq: usize,
    layout: Option<u64>,
    placed: Vec<Rounded>,
    /// Per robot shape, its core's squared length (rigid: fixed at construction).
    lengths: Vec<SquaredLength>,
    bounds: Vec<BoundingSphere>,
    /// Per shape, the configuration count at which `placed` and `bounds` were last
    /// written ([`place_pair`](DistanceWorkspace::place_pair) places lazily).
    placed_at: Vec<u64>,
    configuration: u64,
    pairs: Vec<Pair>,
    /// Per pair, the [`JointColumns`] mask indices of the bodies of its robot shapes
    /// (the second used by self pairs only).
    pair_masks: Vec<[usize; 2]>,
    results: Vec<PairContact>,
    /// Per pair, [`JointColumns::blocks`] blocks of its gradient (padding lanes zero).
    gradients: Vec<Block>,
    columns: JointColumns,
    solver: ConvexSolver,
    /// Whether the gradients run in the AVX2/FMA build (detected once).
    avx2: bool,
}

impl DistanceWorkspace {
    /// A workspace for `geometry` on `model` (synchronised with no scene yet).
    pub fn new(model: &Model, geometry: &RobotGeometry) -> Self {
        let n = geometry.shapes.len();
        let placed = geometry.shapes.iter().map(|s| s.local).collect();
        let lengths = geometry.shapes.iter().map(|s| s.local.core.squared_length()).collect();
        DistanceWorkspace {
            nq: model.nq(),
            layout: None,
            placed,
            lengths,
            bounds: vec![BoundingSphere { center: Vector3::zeros(), radius: 0.0 }; n],
            placed_at: vec![0; n],
            configuration: 0,
            pairs: Vec::new(),
            pair_masks: Vec::new(),
            results: Vec::new(),
            gradients: Vec::new(),
            columns: JointColumns::new(model),
            solver: ConvexSolver::new(),
            avx2: crate::cpu::avx2_fma(),
        }
    }

    /// Lays out the pairs for `scene`: for each obstacle (scene order) the robot shapes
    /// it does not exempt (shape order), then the self pairs. A no-op if the scene's
    /// layout is the one already laid out.
    ///
    /// An exempted name that is no link of the robot exempts nothing: a typo in a
    /// perception thread must not stop the control loop, and checking more pairs is
    /// conservative. [`Scene::unknown_exempt`] finds such names.
    pub fn sync(&mut self, _model: &Model, geometry: &RobotGeometry, scene: &Scene) -> Result<()> {
        if self.layout == Some(scene.layout_stamp()) {
            return Ok(());
        }
        let mut pairs = Vec::new();
        for (index, o) in scene.obstacles().iter().enumerate() {
            let kind = PairKind::Obstacle { index, id: o.id, group: o.group };
            pairs.extend(
                (0..geometry.shapes.len())
                    .filter(|&s| !o.exempt.contains(&geometry.shapes[s].link))
                    .map(|shape| Pair { shape, kind }),
            );
        }
        pairs.extend(geometry.self_pairs.iter().map(|&(a, b)| Pair { shape: a, kind: PairKind::SelfCollision { other: b } }));
        self.results = vec![PairContact::default(); pairs.len()];
        self.gradients = vec![[0.0; LANES]; pairs.len() * self.columns.blocks()];
        let mask = |s: usize| JointColumns::mask_index(geometry.shapes[s].body);
        self.pair_masks = pairs
            .iter()
            .map(|p| match p.kind {
                PairKind::Obstacle { .. } => [mask(p.shape), 0],
                PairKind::SelfCollision { other } => [mask(p.shape), mask(other)],
            })
            .collect();
        self.pairs = pairs;
        self.layout = Some(scene.layout_stamp());
        Ok(())
    }

    /// The pairs, in evaluation order.
    pub fn pairs(&self) -> &[Pair] {
        &self.pairs
    }

    /// The results of the last [`distances`], one per pair: `point_a` on the pair's
    /// robot shape, `point_b` on the other side, the normal towards the robot shape.
    pub fn results(&self) -> &[PairContact] {
        &self.results
    }

    /// The gradient `∂distance/∂q` (`nq`) of pair `k` in the last [`distances`].
    ///
    /// # Panics
    /// If `k` is not below the number of [`pairs`](DistanceWorkspace::pairs).
    pub fn gradient(&self, k: usize) -> &[f64] {
        let blocks = self.columns.blocks();
        &self.gradients[k * blocks..(k + 1) * blocks].as_flattened()[..self.nq]
    }

    /// The robot shapes placed in the world by the last evaluation (after a DSM
    /// evaluation, which places lazily, only the shapes its screen let through are current).
    pub fn placed_shapes(&self) -> &[Rounded] {
        &self.placed
    }

    /// The layout stamp of the scene last synchronised with, `None` before any.
    pub fn layout(&self) -> Option<u64> {
        self.layout
    }

    /// Places the robot shapes and their bounding spheres for the poses in `data`
    /// (after forward kinematics).
    pub fn place(&mut self, geometry: &RobotGeometry, data: &Data) {
        place_shapes(geometry, &data.body_poses, &mut self.placed);
        for (b, p) in self.bounds.iter_mut().zip(self.placed.iter()) {
            *b = p.bounding_sphere();
        }
        self.configuration += 1;
        self.placed_at.fill(self.configuration);
    }

    /// Forgets the placement: the poses in `data` are about to change, and
    /// [`place_pair`](DistanceWorkspace::place_pair) will place shapes anew.
    pub fn new_configuration(&mut self) {
        self.configuration += 1;
    }

    /// Places the two shapes of pair `k` (and their bounding spheres) for the poses in
    /// `data`, unless already placed since the last
    /// [`new_configuration`](DistanceWorkspace::new_configuration).
    ///
    /// # Performance
    /// Only the shapes a pair screen lets through are transformed.
    #[inline]
    pub fn place_pair(&mut self, geometry: &RobotGeometry, data: &Data, k: usize) {
        let pair = self.pairs[k];
        self.place_shape(geometry, data, pair.shape);
        if let PairKind::SelfCollision { other } = pair.kind {
            self.place_shape(geometry, data, other);
        }
    }

    fn place_shape(&mut self, geometry: &RobotGeometry, data: &Data, s: usize) {
        if self.placed_at[s] == self.configuration {
            return;
        }
        let shape = &geometry.shapes[s];
        if let Some(b) = shape.body {
            self.placed[s] = shape.local.transformed(&data.body_poses[b]);
        }
        self.bounds[s] = self.placed[s].bounding_sphere();
        self.placed_at[s] = self.configuration;
    }

    /// A lower bound on `distance − speed · t` of pair `k` from the bounding spheres of
    /// the last [`place`](DistanceWorkspace::place) or
    /// [`place_pair`](DistanceWorkspace::place_pair).
    #[inline]
    pub fn pair_lower_bound(&self, scene: &Scene, k: usize, t: f64) -> f64 {
        let pair = &self.pairs[k];
        let a = &self.bounds[pair.shape];
        match pair.kind {
            PairKind::Obstacle { index, .. } => {
                let o = &scene.obstacles()[index];
                let lb = match &o.solid {
                    Solid::HalfSpace(h) => h.distance_lower_bound(a),
                    Solid::Rounded(_, b, _) => a.distance_lower_bound(b),
                };
                lb - o.speed * t
            }
            PairKind::SelfCollision { other } => a.distance_lower_bound(&self.bounds[other]),
        }
    }

    /// The speed bound of pair `k`'s other side (m/s; 0 for self pairs).
    pub fn pair_speed(&self, scene: &Scene, k: usize) -> f64 {
        pair_speed(scene, &self.pairs[k])
    }

    /// `distance − speed · t` of pair `k` for the shapes of the last
    /// [`place`](DistanceWorkspace::place) or [`place_pair`](DistanceWorkspace::place_pair).
    #[inline]
    pub fn pair_value(&mut self, scene: &Scene, k: usize, t: f64) -> f64 {
        let pair = self.pairs[k];
        let mut c = PairContact::default();
        contact(&mut self.solver, &self.placed, &self.lengths, scene, &pair, &mut c);
        c.distance - pair_speed(scene, &pair) * t
    }
}

/// Writes the contact of `pair` for the robot shapes `placed` into `out`.
// Always inlined: with two callers (distances, pair_value) the compiler would keep it
// out of line, and its result would go through memory on every pair.
#[inline(always)]
fn contact(solver: &mut ConvexSolver, placed: &[Rounded], lengths: &[SquaredLength], scene: &Scene, pair: &Pair, out: &mut PairContact) {
    let (a, la) = (&placed[pair.shape], lengths[pair.shape]);
    match pair.kind {
        PairKind::Obstacle { index, .. } => match &scene.obstacles()[index].solid {
            Solid::HalfSpace(h) => rounded_halfspace(a, h, out),
            Solid::Rounded(r, _, lr) => solver.rounded_into(a, la, r, *lr, out),
        },
        PairKind::SelfCollision { other } => solver.rounded_into(a, la, &placed[other], lengths[other], out),
    }
}

impl DistanceWorkspace {
    /// Each class's smallest distance over every pair of the last [`distances`] call (∞
    /// for a class without pairs; a NaN distance counts as −∞): what [`min_distances`]
    /// finds at `t = 0` without cutoffs, from distances already at hand.
    pub fn class_minima(&self) -> PerClass<f64> {
        let mut best = PerClass { obstacles: f64::INFINITY, humans: f64::INFINITY, self_collision: f64::INFINITY };
        for (pair, r) in self.pairs.iter().zip(&self.results) {
            let slot = best.get_mut(&pair.kind);
            if !(r.distance >= *slot) {
                *slot = if r.distance.is_nan() { f64::NEG_INFINITY } else { r.distance };
            }
        }
        best
    }
}

/// Speed bound of the pair's other side (0 for self pairs).
#[inline]
fn pair_speed(scene: &Scene, pair: &Pair) -> f64 {
    match pair.kind {
        PairKind::Obstacle { index, .. } => scene.obstacles()[index].speed,
        PairKind::SelfCollision { .. } => 0.0,
    }
}

/// Every pair's signed distance, witness points, normal and joint-space gradient.
///
/// Call after [`forward_kinematics`](crate::algorithms::forward_kinematics) on `data`.
/// The gradient is `J_p(q)ᵀ n` with `p` the robot witness point and `n` the normal,
/// `(J_a − J_b)ᵀ n` for self pairs.
///
/// # Returns
/// Nothing: results in [`DistanceWorkspace::results`] and
/// [`DistanceWorkspace::gradient`], in the order of [`DistanceWorkspace::pairs`].
///
/// # Performance
/// No allocation once the workspace is synchronised with the scene's layout.
/// Closed form for sphere, capsule and wall pairs, a 1-D minimisation (usually one
/// projection) for a capsule against a cylinder or box, GJK (EPA inside) otherwise.
/// The gradient rows are computed for all joints a block of four at a time (masked to
/// the joints moving the pair's shapes), in an AVX2/FMA build where the CPU has it.
pub fn distances(model: &Model, data: &Data, geometry: &RobotGeometry, scene: &Scene, ws: &mut DistanceWorkspace) -> Result<()> {
    ws.sync(model, geometry, scene)?;
    place_shapes(geometry, &data.body_poses, &mut ws.placed);
    ws.columns.update(data);
    let DistanceWorkspace { pairs, results, placed, lengths, solver, .. } = ws;
    // Contacts first, gradients second: each loop stays small, and the gradients'
    // independent multiply-adds are not queued behind the contacts' divisions.
    for (pair, result) in pairs.iter().zip(results.iter_mut()) {
        contact(solver, placed, lengths, scene, pair, result);
    }
    #[cfg(target_arch = "x86_64")]
    if ws.avx2 {
        // SAFETY: the CPU was found to support AVX2 and FMA in `DistanceWorkspace::new`.
        unsafe { gradients_avx2(ws) };
        return Ok(());
    }
    gradients::<false>(ws);
    Ok(())
}

/// The gradient pass of [`distances`], compiled for AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn gradients_avx2(ws: &mut DistanceWorkspace) {
    gradients::<true>(ws);
}

/// The gradient of every pair from its witness point(s) and normal in `ws.results`.
#[inline(always)]
fn gradients<const FMA: bool>(ws: &mut DistanceWorkspace) {
    let DistanceWorkspace { pairs, pair_masks, results, gradients, columns, .. } = ws;
    let rows = gradients.chunks_exact_mut(columns.blocks());
    for (((pair, [ma, mb]), r), row) in pairs.iter().zip(pair_masks.iter()).zip(results.iter()).zip(rows) {
        let wa = wrench(&r.point_a, &r.normal);
        match pair.kind {
            PairKind::Obstacle { .. } => columns.point_gradient::<FMA>(*ma, &wa, row),
            PairKind::SelfCollision { .. } => columns.pair_gradient::<FMA>((*ma, &wa), (*mb, &wrench(&r.point_b, &r.normal)), row),
        }
    }
}

/// The DSM's fast path: per class, the minimum over pairs of `distance − speed · t`
/// and the pair attaining it.
///
/// A pair is skipped when a bounding-sphere lower bound on its value is ≥ the class's
/// `cutoff` or ≥ the class's minimum so far: such a pair cannot bring the minimum
/// below the cutoff. Hence each returned value equals the true minimum whenever that
/// is < the cutoff, and is ≥ the cutoff otherwise. Pass `f64::INFINITY` cutoffs for
/// exact minima.
///
/// # Arguments
/// * `t` - prediction time (s) by which obstacles may have moved `speed · t`.
/// * `cutoff` - per class, the value above which the minimum no longer matters (m).
///
/// # Performance
/// No allocation once synchronised; no gradients, and pruned pairs cost a bounding
/// sphere test.
pub fn min_distances(
    model: &Model,
    data: &Data,
    geometry: &RobotGeometry,
    scene: &Scene,
    ws: &mut DistanceWorkspace,
    t: f64,
    cutoff: &PerClass<f64>,
) -> Result<PerClass<MinPair>> {
    ws.sync(model, geometry, scene)?;
    ws.place(geometry, data);
    let none = MinPair { value: f64::INFINITY, pair: None };
    let mut best = PerClass { obstacles: none, humans: none, self_collision: none };
    for k in 0..ws.pairs.len() {
        let kind = ws.pairs[k].kind;
        let cut = *cutoff.get(&kind);
        // A class with a −∞ cutoff is not wanted at all: skip it before any bound.
        if cut == f64::NEG_INFINITY {
            continue;
        }
        let bound = ws.pair_lower_bound(scene, k, t);
        if bound >= cut || bound >= best.get(&kind).value {
            continue;
        }
        let value = ws.pair_value(scene, k, t);
        let slot = best.get_mut(&kind);
        // A NaN distance (a degenerate contact) counts as −∞: an obstacle never vanishes.
        if !(value >= slot.value) {
            *slot = MinPair { value: if value.is_nan() { f64::NEG_INFINITY } else { value }, pair: Some(k) };
        }
    }
    Ok(best)
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;

    use super::*;
    use crate::algorithms::forward_kinematics;
    use crate::geometry::{Group, ObstacleShape};

    /// Five joints (two gradient blocks, three padding lanes), a shape on every link.
    const ARM: &str = r#"<robot name="arm">
      <link name="base"><collision><geometry><box size="0.3 0.3 0.1"/></geometry></collision></link>
      <link name="a"><collision><origin xyz="0 0 0.15"/><geometry><cylinder radius="0.06" length="0.3"/></geometry></collision></link>
      <link name="b"><collision><geometry><sphere radius="0.07"/></geometry></collision></link>
      <link name="c"><collision><origin xyz="0.15 0 0" rpy="0 1.5707963 0"/><geometry><cylinder radius="0.05" length="0.3"/></geometry></collision></link>
      <link name="d"><collision><geometry><sphere radius="0.05"/></geometry></collision></link>
      <link name="e"><collision><geometry><box size="0.08 0.1 0.12"/></geometry></collision></link>
      <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><origin xyz="0 0 0.05"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="j2" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0 0 0.35"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="j3" type="prismatic"><parent link="b"/><child link="c"/><origin xyz="0 0 0.05"/><axis xyz="1 0 0"/><limit lower="-0.2" upper="0.2" effort="1" velocity="1"/></joint>
      <joint name="j4" type="revolute"><parent link="c"/><child link="d"/><origin xyz="0.35 0 0"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="j5" type="revolute"><parent link="d"/><child link="e"/><origin xyz="0 0 -0.15"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
    </robot>"#;

    #[test]
    fn a_nan_distance_counts_as_minus_infinity() {
        let model = Model::from_urdf_str(ARM, None, &[], None, &[]).unwrap();
        let geometry = RobotGeometry::new(&model, None).unwrap();
        let mut scene = Scene::new();
        let v = Vector3::new;
        scene.add(ObstacleShape::Sphere { center: v(3.0, 0.0, 0.0), radius: 0.1 }, 0.0, vec![], Group::Obstacle).unwrap();
        scene.add(ObstacleShape::Sphere { center: v(5.0, 0.0, 0.0), radius: 0.1 }, 0.0, vec![], Group::Human).unwrap();
        let mut data = Data::new(&model);
        forward_kinematics(&model, &mut data, &[0.4, 0.9, 0.1, -1.2, 0.7]).unwrap();
        let mut ws = DistanceWorkspace::new(&model, &geometry);
        let inf = PerClass { obstacles: f64::INFINITY, humans: f64::INFINITY, self_collision: f64::INFINITY };
        let before = min_distances(&model, &data, &geometry, &scene, &mut ws, 0.0, &inf).unwrap();
        assert!(before.obstacles.value.is_finite() && before.humans.value.is_finite());
        let nan = Rounded::sphere(v(f64::NAN, 0.0, 0.0), 0.1);
        scene.obstacles_mut()[1].solid = Solid::Rounded(nan, nan.bounding_sphere(), nan.core.squared_length());
        let after = min_distances(&model, &data, &geometry, &scene, &mut ws, 0.0, &inf).unwrap();
        assert_eq!(after.humans.value, f64::NEG_INFINITY);
        assert!(after.humans.pair.is_some());
        assert_eq!(after.obstacles, before.obstacles);
    }

    #[test]
    fn portable_and_avx2_gradients_agree() {
        let model = Model::from_urdf_str(ARM, None, &[], None, &[]).unwrap();
        let geometry = RobotGeometry::new(&model, None).unwrap();
        let mut scene = Scene::new();
        let v = Vector3::new;
        let wall = ObstacleShape::Wall { normal: v(0.0, 0.0, 1.0), offset: -0.01 };
        let sphere = ObstacleShape::Sphere { center: v(0.5, 0.2, 0.4), radius: 0.1 };
        let capsule = ObstacleShape::Capsule { p0: v(-0.3, 0.4, 0.0), p1: v(-0.2, 0.3, 0.8), radius: 0.08 };
        let cylinder = ObstacleShape::Cylinder { p0: v(0.3, -0.4, 0.0), p1: v(0.3, -0.4, 0.7), radius: 0.1 };
        for shape in [wall, sphere, capsule, cylinder] {
            scene.add(shape, 0.0, vec![], Group::Obstacle).unwrap();
        }
        let mut data = Data::new(&model);
        let mut portable = DistanceWorkspace::new(&model, &geometry);
        if !crate::cpu::avx2_fma() {
            eprintln!("skipped: this CPU lacks AVX2/FMA, there is no AVX2 path to compare");
            return;
        }
        let mut simd = portable.clone();
        portable.avx2 = false;
        assert!(simd.avx2, "the AVX2 path is the one compared with the portable one");
        forward_kinematics(&model, &mut data, &[0.4, 0.9, 0.1, -1.2, 0.7]).unwrap();
        for ws in [&mut portable, &mut simd] {
            distances(&model, &data, &geometry, &scene, ws).unwrap();
        }
        let self_pairs = portable.pairs().iter().filter(|p| matches!(p.kind, PairKind::SelfCollision { .. })).count();
        assert!(self_pairs > 0 && self_pairs < portable.pairs().len(), "both pair kinds are exercised");
        let mut moving = 0;
        for k in 0..portable.pairs().len() {
            let (a, b) = (portable.gradient(k), simd.gradient(k));
            assert_eq!(a.len(), model.nq());
            for (x, y) in a.iter().zip(b) {
                assert!((x - y).abs() <= 1e-14 * (1.0 + y.abs()), "pair {k}: {x} vs {y}");
            }
            moving += usize::from(a.iter().any(|g| g.abs() > 1e-3));
        }
        assert!(moving > portable.pairs().len() / 2, "most pairs have a non-zero gradient");
    }
}
