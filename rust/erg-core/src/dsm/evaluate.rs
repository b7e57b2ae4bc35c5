use super::distance_bounds::{DistanceBounds, DISTANCE_CLASSES};
use super::energy::energy_threshold;
use super::lever::{lever_arms, self_lever_sum};
use super::pair_screen::PairScreen;
use super::report::{Class, DsmReport, CLASSES};
use super::settings::{DsmSettings, EnergyMax, Mode};
use super::closed_loop::{prediction, Prediction};
use crate::algorithms::forward_kinematics_impl;
use crate::error::{check_vector, ErgError, Result};
use crate::geometry::{min_distances, DistanceWorkspace, Group, MinPair, PerClass, RobotGeometry, Scene};
use crate::model::{Data, Model};

/// The predicted trajectory of the last recorded evaluation: `N + 1` samples, joint
/// quantities row-major `(N + 1) × nq`.
#[derive(Debug, Clone, Default)]
pub struct Trajectory {
    /// Sample times `t_k = k dt` (s), `N + 1`.
    pub t: Vec<f64>,
    /// Predicted positions `q̂_k`.
    pub q: Vec<f64>,
    /// Predicted velocities `q̂̇_k`.
    pub dq: Vec<f64>,
    /// Predicted PD+g torques `τ̂_k`.
    pub tau: Vec<f64>,
}

/// The dynamic safety margin of one robot: settings plus every buffer the prediction
/// writes, allocated once.
#[derive(Debug, Clone)]
pub struct Dsm {
    settings: DsmSettings,
    steps: usize,
    data: Data,
    prediction: Box<dyn Prediction>,
    distances: Option<DistanceWorkspace>,
    screen: Option<PairScreen>,
    lever: Vec<f64>,
    lever_finite: bool,
    lever_sum: f64,
    self_lever_sum: f64,
    bounds: DistanceBounds,
    trajectory: Trajectory,
}

/// Beyond this joint speed (rad/s or m/s) no robot moves: the prediction's integration
/// has blown up (gains too stiff for its step; the Python `Config` refuses such gains
/// when it meets the robot, `erg.config.check_prediction_stable`).
const DIVERGED_SPEED: f64 = 1e4;

/// Whether a predicted sample is one no closed loop reaches: a non-finite position or
/// torque, or a speed beyond [`DIVERGED_SPEED`].
fn diverged(q: &[f64], dq: &[f64], tau: &[f64]) -> bool {
    !(q.iter().chain(tau).all(|v| v.is_finite()) && dq.iter().all(|v| v.abs() <= DIVERGED_SPEED))
}

/// Stands in when no scene is given: self-collisions are still checked.
static EMPTY_SCENE: std::sync::OnceLock<Scene> = std::sync::OnceLock::new();

/// Running minimum of one class: value, first sample, pair.
#[derive(Debug, Clone, Copy)]
struct Running {
    value: f64,
    sample: usize,
    pair: Option<usize>,
}

impl Running {
    const NONE: Running = Running { value: f64::INFINITY, sample: 0, pair: None };

    /// Keeps the first strict minimum; a NaN margin (a diverged prediction) counts as
    /// −∞ so that it can never let Δ through.
    #[inline]
    fn update(&mut self, margin: f64, sample: usize, pair: Option<usize>) {
        let m = if margin.is_nan() { f64::NEG_INFINITY } else { margin };
        if m < self.value {
            *self = Running { value: m, sample, pair };
        }
    }
}

impl Dsm {
    /// A margin evaluator for `model` (and its collision `geometry`, if obstacles or
    /// self-collisions are to be checked).
    ///
    /// # Returns
    /// An error if the settings are invalid for this model.
    pub fn new(model: &Model, geometry: Option<&RobotGeometry>, settings: DsmSettings) -> Result<Self> {
        let n = model.nq();
        settings.validate(n)?;
        let steps = settings.steps();
        let lever = geometry.map(|g| lever_arms(model, g)).unwrap_or_else(|| vec![0.0; n]);
        let lever_sum = lever.iter().zip(&settings.kp).map(|(r, k)| r * r / k).sum();
        let self_lever_sum = geometry.map_or(0.0, |g| self_lever_sum(model, g, &settings.kp));
        let samples = steps + 1;
        Ok(Dsm {
            steps,
            data: Data::new(model),
            prediction: prediction(model, &settings.kp, &settings.kd)?,
            distances: geometry.map(|g| DistanceWorkspace::new(model, g)),
            screen: geometry.map(|g| PairScreen::new(model, g, epoch_travel(&settings.mode))),
            lever_finite: lever.iter().all(|r| r.is_finite()),
            lever,
            lever_sum,
            self_lever_sum,
            bounds: DistanceBounds::new(n),
            trajectory: Trajectory {
                t: vec![0.0; samples],
                q: vec![0.0; samples * n],
                dq: vec![0.0; samples * n],
                tau: vec![0.0; samples * n],
            },
            settings,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &DsmSettings {
        &self.settings
    }

    /// The lever arms `r_j` used by the fast mode and the automatic energy threshold.
    pub fn lever(&self) -> &[f64] {
        &self.lever
    }

    /// The distance workspace (pairs of the last evaluation), if there is geometry.
    pub fn distance_workspace(&self) -> Option<&DistanceWorkspace> {
        self.distances.as_ref()
    }

    /// The prediction of the last evaluation made with `record = true`.
    pub fn trajectory(&self) -> &Trajectory {
        &self.trajectory
    }

    /// Evaluates the margin from the measured state with `q_v` held.
    ///
    /// # Arguments
    /// * `geometry` - the robot's collision geometry (the one given to [`Dsm::new`]);
    ///   `None` skips the distance classes.
    /// * `scene` - the obstacles; `None`: none (self-collisions are still checked).
    /// * `q`, `dq` - measured positions and velocities, dimension `nq`.
    /// * `q_v` - the applied reference, dimension `nq`.
    /// * `record` - also store the predicted trajectory ([`Dsm::trajectory`]).
    ///
    /// # Returns
    /// The report. A prediction that diverges (a non-finite state or torque, a joint
    /// speed beyond 1e4, or a mass matrix the blown-up state made singular) gives
    /// Δ = 0 limited by [`Class::Diverged`], and, if recorded, NaN samples from there
    /// on. An error only for bad inputs or a mass matrix that is not positive definite
    /// at the measured configuration.
    ///
    /// # Performance
    /// `N + 1` samples of the closed loop's structure-of-arrays dynamics (kinematics,
    /// inertias, gravity, Newton–Euler, mass matrix and its `L D Lᵀ` factors, about
    /// 0.4 µs for a Panda), plus the distance classes. In exact mode a pair is skipped
    /// only when a lower bound (carried from an epoch sample by lever arms, then its
    /// bounding spheres) shows it cannot lower its class's running minimum, which
    /// changes nothing; fast mode checks every `stride` samples, and only the classes
    /// that could limit Δ. No allocation.
    #[allow(clippy::too_many_arguments)]
    pub fn evaluate(
        &mut self,
        model: &Model,
        geometry: Option<&RobotGeometry>,
        scene: Option<&Scene>,
        q: &[f64],
        dq: &[f64],
        q_v: &[f64],
        record: bool,
    ) -> Result<DsmReport> {
        self.evaluate_impl(model, geometry, scene, q, dq, q_v, None, record)
    }

    /// [`evaluate`](Self::evaluate) with each distance class's smallest distance at `q_v`
    /// already known (`clearance`, e.g. [`DistanceWorkspace::class_minima`] after the
    /// navigation field's distances at `q_v` in the same scene): the automatic energy
    /// threshold then evaluates no distances of its own. The same report as
    /// `evaluate` when `clearance` is what `min_distances` finds at `q_v`.
    #[allow(clippy::too_many_arguments)]
    pub fn evaluate_with_clearance(
        &mut self,
        model: &Model,
        geometry: Option<&RobotGeometry>,
        scene: Option<&Scene>,
        q: &[f64],
        dq: &[f64],
        q_v: &[f64],
        clearance: &PerClass<f64>,
        record: bool,
    ) -> Result<DsmReport> {
        self.evaluate_impl(model, geometry, scene, q, dq, q_v, Some(clearance), record)
    }

    #[allow(clippy::too_many_arguments)]
    fn evaluate_impl(
        &mut self,
        model: &Model,
        geometry: Option<&RobotGeometry>,
        scene: Option<&Scene>,
        q: &[f64],
        dq: &[f64],
        q_v: &[f64],
        clearance: Option<&PerClass<f64>>,
        record: bool,
    ) -> Result<DsmReport> {
        let n = model.nq();
        check_vector("q", q, n)?;
        check_vector("dq", dq, n)?;
        check_vector("q_v", q_v, n)?;
        let scene = scene.unwrap_or_else(|| EMPTY_SCENE.get_or_init(Scene::new));
        let geometry = geometry.filter(|g| !(scene.is_empty() && g.self_pairs.is_empty()));
        let (dt, steps) = (self.settings.dt, self.steps);
        let energy_max = self.energy_max(model, geometry, scene, q_v, clearance)?;
        let s = &self.settings;
        let speeds = class_speeds(scene, s.human_speed);
        let speeds = [speeds.obstacles, speeds.humans, 0.0];
        let stride = match s.mode {
            Mode::Fast { stride } if self.lever_finite => stride,
            _ => 1,
        };
        let ee = &model.frames[model.ee_frame];
        self.prediction.reset(q, dq, q_v);
        let mut run = [Running::NONE; 9];
        self.bounds.reset();
        if let Some(screen) = self.screen.as_mut() {
            screen.reset();
        }
        let kappa = [
            s.torque.kappa,
            s.joint_position.kappa,
            s.joint_speed.kappa,
            s.ee_linear.kappa,
            s.ee_angular.kappa,
            s.obstacles.kappa,
            s.humans.kappa,
            s.self_collision.kappa,
        ];
        let mut energy_terminal = f64::NAN;
        let mut diverged_at = None;
        // Fast mode: each distance class's carried bound at the last check sample.
        let mut at_check = [f64::NEG_INFINITY; 3];
        for k in 0..=steps {
            let t = k as f64 * dt;
            self.prediction.sample();
            let (q_k, dq_k, tau_k) = self.prediction.state();
            if !self.prediction.factored() && k == 0 {
                // At the measured state the model itself is at fault, not the integration.
                return Err(ErgError::Invalid(
                    "the mass matrix is not positive definite at the measured configuration (a joint moves no mass?)".into(),
                ));
            }
            if !self.prediction.factored() || diverged(q_k, dq_k, tau_k) {
                diverged_at = Some(k);
                if record {
                    self.trajectory.t[k..].iter_mut().enumerate().for_each(|(i, t)| *t = (k + i) as f64 * dt);
                    for x in [&mut self.trajectory.q, &mut self.trajectory.dq, &mut self.trajectory.tau] {
                        x[k * n..].fill(f64::NAN);
                    }
                }
                break;
            }
            let [m_tau, m_pos, m_spd] = self.prediction.margins();
            run[Class::Torque.index()].update(m_tau - s.torque.delta, k, None);
            run[Class::JointPosition.index()].update(m_pos - s.joint_position.delta, k, None);
            run[Class::JointSpeed.index()].update(m_spd - s.joint_speed.delta, k, None);
            if let Some(b) = ee.body {
                let (v, ang) = self.prediction.point_velocity(b, &ee.placement.trans);
                run[Class::EeLinearSpeed.index()].update(s.v_max - v.norm() - s.ee_linear.delta, k, None);
                run[Class::EeAngularSpeed.index()].update(s.omega_max - ang.norm() - s.ee_angular.delta, k, None);
            }
            if let (Some(g), Some(ws), Some(screen)) = (geometry, self.distances.as_mut(), self.screen.as_mut()) {
                let deltas = [s.obstacles.delta, s.humans.delta, s.self_collision.delta];
                let check = stride > 1 && (k % stride == 0 || k == steps);
                // Fast mode: the smallest Δ_c so far. A class whose carried bound gives a
                // Δ_c at or above it, and will still after another stride shrinking as
                // fast as over the last one, cannot be what limits Δ now: its check is put
                // off. Any bound is a valid lower bound (Δ stays at or below exact); this
                // only keeps the deferred ones from getting looser than a check would.
                let leading = if check { (0..8).map(|c| kappa[c] * run[c].value).fold(f64::INFINITY, f64::min) } else { 0.0 };
                // Per class, the cutoff passed to the distance evaluation (shifted units):
                // −∞ skips the class. Exact mode: evaluate a class only if its bound could
                // beat the running minimum; fast mode: every class that could limit Δ, at
                // check samples.
                let mut cutoff = [f64::NEG_INFINITY; 3];
                for (c, class) in DISTANCE_CLASSES.iter().enumerate() {
                    let bound = || self.bounds.bound(c, &self.lever, q_k, t, speeds[c]);
                    if check {
                        let (bound, ties) = (bound(), leading / kappa[class.index()] + deltas[c]);
                        let shrink = (at_check[c] - bound).max(0.0);
                        at_check[c] = bound;
                        if !(bound > f64::NEG_INFINITY && bound - 2.0 * shrink >= ties) {
                            cutoff[c] = f64::INFINITY;
                        }
                    } else if stride == 1 {
                        let matters = run[class.index()].value + deltas[c];
                        if !(bound() >= matters) {
                            cutoff[c] = matters;
                        }
                    }
                }
                if cutoff.iter().any(|c| *c > f64::NEG_INFINITY) {
                    // Every human shape also approaches at `human_speed`: a common shift.
                    let shift = s.human_speed * t;
                    let raw = PerClass { obstacles: cutoff[0], humans: cutoff[1] + shift, self_collision: cutoff[2] };
                    self.prediction.poses(&mut self.data.body_poses);
                    let mins = screen.min_distances(model, &self.data, g, scene, ws, q_k, t, &raw)?;
                    let found = [mins.obstacles, MinPair { value: mins.humans.value - shift, ..mins.humans }, mins.self_collision];
                    for c in 0..3 {
                        if cutoff[c] > f64::NEG_INFINITY {
                            // Exact below the cutoff; at or above it, the cutoff bounds it.
                            self.bounds.set(c, found[c].value.min(cutoff[c]), found[c].pair, q_k, t);
                            at_check[c] = found[c].value.min(cutoff[c]);
                            run[DISTANCE_CLASSES[c].index()].update(found[c].value - deltas[c], k, found[c].pair);
                        }
                    }
                }
                if stride > 1 {
                    for (c, class) in DISTANCE_CLASSES.iter().enumerate() {
                        let bound = self.bounds.bound(c, &self.lever, q_k, t, speeds[c]);
                        run[class.index()].update(bound - deltas[c], k, self.bounds.pair(c));
                    }
                }
            }
            if record {
                self.trajectory.t[k] = t;
                self.trajectory.q[k * n..(k + 1) * n].copy_from_slice(q_k);
                self.trajectory.dq[k * n..(k + 1) * n].copy_from_slice(dq_k);
                self.trajectory.tau[k * n..(k + 1) * n].copy_from_slice(tau_k);
            }
            if k == steps {
                // E = ½ q̇ᵀ M q̇ + ½ (q_v − q)ᵀ K_P (q_v − q)
                let potential: f64 = (0..n).map(|i| 0.5 * s.kp[i] * (q_v[i] - q_k[i]).powi(2)).sum();
                energy_terminal = self.prediction.kinetic_energy() + potential;
                break;
            }
            let advanced = self.prediction.advance(dt);
            debug_assert!(advanced, "the factorisation was checked at this sample");
        }
        let mut report = DsmReport {
            delta: 0.0,
            class_delta: [f64::INFINITY; CLASSES.len()],
            class_sample: [0; CLASSES.len()],
            class_pair: [None; CLASSES.len()],
            limiting: Class::Terminal,
            energy_max,
            energy_terminal,
            samples: steps + 1,
        };
        for (c, r) in run.iter().take(8).enumerate() {
            if r.value < f64::INFINITY {
                report.class_delta[c] = kappa[c] * r.value;
            }
            report.class_sample[c] = r.sample;
            report.class_pair[c] = r.pair;
        }
        report.class_sample[Class::Terminal.index()] = steps;
        if let Some(k) = diverged_at {
            // No terminal sample to judge; the other classes keep their minima up to
            // the divergence, for the record.
            report.class_delta[Class::Diverged.index()] = f64::NEG_INFINITY;
            report.class_sample[Class::Diverged.index()] = k;
            report.limiting = Class::Diverged;
            return Ok(report);
        }
        let terminal = s.terminal_kappa * (energy_max - energy_terminal);
        report.class_delta[Class::Terminal.index()] = if terminal.is_nan() { f64::NEG_INFINITY } else { terminal };
        let mut best = f64::INFINITY;
        for c in CLASSES {
            if report.class_delta[c.index()] < best {
                best = report.class_delta[c.index()];
                report.limiting = c;
            }
        }
        report.delta = if best > 0.0 { best } else { 0.0 };
        Ok(report)
    }

    /// The configured `E_max`, or the automatic threshold at `q_v` (from `clearance`, the
    /// classes' smallest distances there, when given).
    fn energy_max(&mut self, model: &Model, geometry: Option<&RobotGeometry>, scene: &Scene, q_v: &[f64], clearance: Option<&PerClass<f64>>) -> Result<f64> {
        let s = &self.settings;
        if let EnergyMax::Fixed(e) = s.energy_max {
            return Ok(e);
        }
        let mut obstacle_margin = f64::INFINITY;
        let mut self_margin = f64::INFINITY;
        if let (Some(g), Some(ws)) = (geometry, self.distances.as_mut()) {
            let mins = match clearance {
                Some(c) => *c,
                None => {
                    forward_kinematics_impl(model, &mut self.data, q_v);
                    let inf = PerClass { obstacles: f64::INFINITY, humans: f64::INFINITY, self_collision: f64::INFINITY };
                    let m = min_distances(model, &self.data, g, scene, ws, 0.0, &inf)?;
                    PerClass { obstacles: m.obstacles.value, humans: m.humans.value, self_collision: m.self_collision.value }
                }
            };
            obstacle_margin = (mins.obstacles - s.obstacles.delta).min(mins.humans - s.humans.delta);
            self_margin = mins.self_collision - s.self_collision.delta;
        }
        let delta_q = s.joint_position.delta;
        let range = model.joints.iter().zip(q_v).map(|(j, &v)| (v - j.q_min).min(j.q_max - v) - delta_q);
        Ok(energy_threshold(&s.kp, range, self.lever_sum, self.self_lever_sum, obstacle_margin, self_margin))
    }
}

/// The screen's epoch length (m of shape travel), measured best on the benchmark scene
/// (instruction counts over 0.04–0.3 m):
/// the exact mode screens every sample (short epochs keep the bounds tight), the fast
/// mode only its check samples (an epoch per check would dominate).
fn epoch_travel(mode: &Mode) -> f64 {
    match mode {
        Mode::Exact => 0.05,
        Mode::Fast { .. } => 0.15,
    }
}

/// The largest obstacle speed per class (humans: plus the approach speed), which bounds
/// how much any pair's distance can shrink per second between two checks.
fn class_speeds(scene: &Scene, human_speed: f64) -> PerClass<f64> {
    let mut v = PerClass { obstacles: 0.0, humans: human_speed, self_collision: 0.0 };
    for o in scene.obstacles() {
        match o.group {
            Group::Obstacle => v.obstacles = v.obstacles.max(o.speed),
            Group::Human => v.humans = v.humans.max(o.speed + human_speed),
        }
    }
    v
}
