//! The planner's entry point: search, shortcut, and the waypoints' clearances.

use std::time::{Duration, Instant};

use super::rng::Rng;
use super::rrt_connect::rrt_connect;
use super::settings::PlannerSettings;
use super::shortcut::shortcut;
use super::validity::Validity;
use crate::error::{check_vector, Result};
use crate::geometry::{RobotGeometry, Scene};
use crate::model::Model;

/// How a plan ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanStatus {
    /// A path was found.
    Found,
    /// The start is outside the sampling box or has no clearance beyond δ.
    StartInadmissible,
    /// The goal is outside the sampling box or has no clearance beyond δ.
    GoalInadmissible,
    /// The budget (time or samples) ran out.
    NotFound,
}

impl PlanStatus {
    /// A short name for people and bindings.
    pub fn name(self) -> &'static str {
        match self {
            PlanStatus::Found => "found",
            PlanStatus::StartInadmissible => "start_inadmissible",
            PlanStatus::GoalInadmissible => "goal_inadmissible",
            PlanStatus::NotFound => "not_found",
        }
    }
}

/// A planned path and what it took.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// How it ended.
    pub status: PlanStatus,
    /// Waypoints from the start to the goal, both included (empty unless found); every
    /// edge between consecutive waypoints is valid (see [`Validity`]).
    pub path: Vec<Vec<f64>>,
    /// Each waypoint's clearance beyond δ (m, exact).
    pub clearance: Vec<f64>,
    /// Samples the search drew.
    pub samples: usize,
    /// Nodes the two trees grew.
    pub nodes: usize,
    /// Distance evaluations.
    pub checks: usize,
    /// Wall time (s).
    pub time: f64,
}

/// A path with clearance from `start` to `goal` in `scene`: the straight edge if it is
/// valid, else bidirectional RRT-Connect, then shortcutting, within the time budget.
///
/// # Arguments
/// * `start`, `goal` - configurations (rad, `nq` each), in the joint ranges less
///   `delta_q` and clear of every constraint by more than δ.
///
/// # Returns
/// The [`Plan`] (its status says why there is no path); an error for malformed input
/// (lengths, non-finite values, settings) or a scene the robot does not fit.
pub fn plan(model: &Model, geometry: &RobotGeometry, scene: &Scene, start: &[f64], goal: &[f64], settings: &PlannerSettings) -> Result<Plan> {
    let began = Instant::now();
    settings.validate()?;
    check_vector("q_start", start, model.nq())?;
    check_vector("q_goal", goal, model.nq())?;
    let deadline = began + Duration::from_secs_f64(settings.time_budget);
    let mut validity = Validity::new(model, geometry, scene, settings.delta, settings.delta_q, settings.clearance)?;
    validity.anchor(start)?;
    validity.anchor(goal)?;
    let mut out = Plan { status: PlanStatus::NotFound, path: Vec::new(), clearance: Vec::new(), samples: 0, nodes: 2, checks: 0, time: 0.0 };
    let status = if !validity.point(start)? {
        Some(PlanStatus::StartInadmissible)
    } else if !validity.point(goal)? {
        Some(PlanStatus::GoalInadmissible)
    } else {
        None
    };
    let path = match status {
        Some(_) => None,
        None if validity.edge(start, goal)? => Some(vec![start.to_vec(), goal.to_vec()]),
        None => {
            let mut rng = Rng::new(settings.seed);
            let search = rrt_connect(start, goal, &mut validity, settings.step, settings.max_samples, deadline, &mut rng)?;
            out.samples = search.samples;
            out.nodes = search.nodes;
            match search.path {
                Some(mut path) => {
                    shortcut(&mut path, &mut validity, settings.shortcut_attempts, deadline, &mut rng)?;
                    Some(path)
                }
                None => None,
            }
        }
    };
    out.status = status.unwrap_or(if path.is_some() { PlanStatus::Found } else { PlanStatus::NotFound });
    if let Some(path) = path {
        out.clearance = path.iter().map(|q| validity.exact_clearance(q)).collect::<Result<_>>()?;
        out.path = path;
    }
    out.checks = validity.checks();
    out.time = began.elapsed().as_secs_f64();
    Ok(out)
}
