"""Joint-space paths for what the navigation field cannot escape.

The navigation field is local: behind a post, or with the arm folded around a sphere,
it has equilibria short of an admissible target. :class:`PathPlanner` finds a
collision-free path with clearance between two configurations (RRT-Connect and
shortcutting in the Rust core, ``erg._core.Planner``; the GIL is released while it
plans). :class:`Detour` is the governor's side: it plans in a background thread when
a target is set and again when ``q_v`` stalls, and hands the governor the path's
waypoints one after the other as targets. Planning never runs inside
:meth:`erg.Governor.step`, which only picks up a finished plan; the dynamic safety
margin still filters every tick, so a waypoint is a suggestion, never a command.

``[planner] enabled = false`` turns all of it off (the field alone).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _core
from ._checks import joint_vector
from .config import Config

__all__ = ["Plan", "PathPlanner", "StallMonitor", "Detour"]

# The wall-clock budget of a replayable plan: none that matters (the core's sample count
# bounds the search).
_UNTIMED = 3600.0


@dataclass(frozen=True)
class Plan:
    """A planned path.

    Attributes:
        status: ``"found"``, ``"start_inadmissible"``, ``"goal_inadmissible"`` (outside
            the joint ranges less ``navigation.delta_q``, or not clear of every pair by
            more than its class's δ) or ``"not_found"`` (budget spent).
        path: (k, nq) waypoints from the start to the goal, both included (k = 0 unless
            found; k = 2 when the straight edge is valid).
        clearance: (k,) each waypoint's signed distance beyond δ, m (the smallest pair).
        samples, nodes, checks: samples drawn, tree nodes grown, distance evaluations.
        time: wall time, s.
    """

    status: str
    path: np.ndarray
    clearance: np.ndarray
    samples: int
    nodes: int
    checks: int
    time: float

    @property
    def found(self) -> bool:
        return self.status == "found"


class PathPlanner:
    """RRT-Connect in joint space over the core's distance queries.

    A configuration is valid when it is in the joint ranges less ``navigation.delta_q``
    and every robot–obstacle, robot–human and self pair is farther apart than its
    class's δ plus ``planner.clearance`` (less near the start and the goal, when they
    are closer: half their own clearance there, growing to the full clearance along the
    path). Edges are certified, not sampled: no robot point moves by more than
    ``Σ_j r_j |Δq_j|`` (``r``: the lever arms of the dynamic safety margin), so from a
    point with margin ``m`` the next ``m`` of that length along the edge is valid too.

    Args:
        robot: an ``erg.Robot`` with collision primitives.
        scene: an ``erg.Scene`` (copied at the start of each plan), or None.
        config: an ``erg.Config`` (its ``[planner]`` table and the classes' δ).
    """

    def __init__(self, robot: Any, scene: Any = None, config: Config | None = None):
        self.config = (config if config is not None else Config()).copy()
        self.robot = robot
        self.nq = robot.nq
        self._core = _core.Planner(robot, scene)

    def plan(self, q_start, q_goal, *, seed: int = 0, time_budget: float | None = None) -> Plan:
        """A path from ``q_start`` to ``q_goal``; blocks for at most the time budget
        (other Python threads run meanwhile).

        Args:
            q_start, q_goal: (nq,) configurations, rad.
            seed: seed of the random samples (the same seed gives the same path, unless
                the time budget cut the search or the shortcutting short).
            time_budget: s, > 0; default ``planner.time_budget``.

        Raises:
            ValueError: wrong shape, NaN or infinity, a bad seed or budget.
        """
        q_start = joint_vector(q_start, self.nq, "q_start")
        q_goal = joint_vector(q_goal, self.nq, "q_goal")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
        c, p = self.config, self.config.planner
        budget = p.time_budget if time_budget is None else time_budget
        out = self._core.plan(
            q_start,
            q_goal,
            delta=(c.obstacles.delta, c.humans.delta, c.self_collision.delta),
            delta_q=c.navigation.delta_q,
            clearance=p.clearance,
            step=p.step,
            time_budget=budget,
            seed=int(seed),
        )
        return Plan(**out)


class StallMonitor:
    """Whether ``q_v`` is stalled: it moved less than ``motion`` (rad, ∞-norm) over the
    last ``window`` seconds while more than ``distance`` (rad, 2-norm) from its target."""

    def __init__(self, window: float, motion: float, distance: float):
        self.window, self.motion, self.distance = window, motion, distance
        self.reset()

    def reset(self) -> None:
        self._anchor: np.ndarray | None = None
        self._elapsed = 0.0

    def update(self, q_v: np.ndarray, target: np.ndarray, dt: float) -> bool:
        if self._anchor is None or np.abs(q_v - self._anchor).max() >= self.motion:
            self._anchor, self._elapsed = q_v, 0.0
            return False
        self._elapsed += dt
        return self._elapsed >= self.window and float(np.linalg.norm(target - q_v)) > self.distance


def _densified(path: np.ndarray, spacing: float) -> np.ndarray:
    """``path`` with points added on each edge so that none is longer than ``spacing``."""
    out = [path[0]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        out.extend(a + (b - a) * (k / n) for k in range(1, n + 1))
    return np.array(out)


class Detour:
    """The governor's use of the planner: a plan in the background when a target is set
    (kept only if it is more than the straight edge) and when ``q_v`` stalls, and the
    path's waypoints handed out as the target to aim at.

    Args:
        robot, scene, config: as for :class:`PathPlanner`.

    Attributes:
        state: ``"off"`` (disabled), ``"idle"`` (aiming at the target), ``"planning"``,
            ``"following"`` (aiming at ``waypoints[index]``) or ``"failed"`` (the last
            plan found nothing or the target is inadmissible; the field alone until the
            next target).
        waypoints: (k, nq) the path followed, or None.
        index: the waypoint aimed at.
        plans: plans started since the last target.
        last_plan: the last :class:`Plan` picked up, or None.
        replayable: False (the default, for a real loop): a plan is taken up at the first
            tick after ``pickup_delay`` at which its thread has finished. True (what
            :func:`erg.sim.simulate` sets): :meth:`aim` waits for the plan at exactly
            ``pickup_delay`` and the search is bounded by its sample count instead of
            ``time_budget``, so that a simulation with planning is replayable bit for bit.
    """

    # Plans for one target before giving up on it (each after a stall).
    MAX_PLANS = 4

    def __init__(self, robot: Any, scene: Any = None, config: Config | None = None):
        config = config if config is not None else Config()
        self.settings = config.planner
        self.enabled = bool(self.settings.enabled)
        self.planner = None
        if self.enabled:
            try:
                self.planner = PathPlanner(robot, scene, config)
            except ValueError:
                # A robot whose collisions are meshes has no distances to plan with; the
                # DSM runs without them only in free space, and so does the governor.
                if scene is not None:
                    raise
                self.enabled = False
        self.stall = StallMonitor(self.settings.stall_window, self.settings.stall_motion, self.settings.stall_distance)
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._result: tuple[int, Any] | None = None
        self._pending: tuple[np.ndarray, np.ndarray] | None = None
        self._generation = 0
        self._seed = 0
        # Step time (sum of dt) and when the running plan may be taken up.
        self._clock = 0.0
        self._due = 0.0
        self.replayable = False
        self.reset()

    def reset(self) -> None:
        """Forget the target and any path (a plan still running is discarded)."""
        self._generation += 1
        self._pending = None
        self.waypoints: np.ndarray | None = None
        self._goal: np.ndarray | None = None
        self.index = 0
        self.plans = 0
        self.last_plan: Plan | None = None
        self.state = "idle" if self.enabled else "off"
        self.stall.reset()

    def set_target(self, q_v: np.ndarray, q_r: np.ndarray) -> None:
        """A new target: drop the old path and plan from ``q_v`` in the background. The
        target being planned for or followed, set again (a loop that streams an unchanged
        target), keeps its plan and starts nothing."""
        if not self.enabled:
            return
        if self.state in ("planning", "following") and np.array_equal(q_r, self._goal):
            return
        self.reset()
        self._goal = q_r.copy()
        self._request(q_v, q_r)

    def _request(self, q_v: np.ndarray, q_r: np.ndarray) -> None:
        self.plans += 1
        self.state = "planning"
        if self.replayable and self._thread is not None:
            self._thread.join()  # (an older target's plan) so that this one starts now, every run
        if self._thread is not None and self._thread.is_alive():
            self._pending = (q_v.copy(), q_r.copy())  # started when the running one ends
            return
        self._start(q_v.copy(), q_r.copy())

    def _start(self, q_start: np.ndarray, q_goal: np.ndarray) -> None:
        generation, seed = self._generation, self._seed
        self._seed += 1
        self._due = self._clock + self.settings.pickup_delay
        # Replayable: the search ends on its sample count, not on the wall clock.
        budget = _UNTIMED if self.replayable else None

        def work() -> None:
            try:
                result: Any = self.planner.plan(q_start, q_goal, seed=seed, time_budget=budget)
            except ValueError as exc:  # the governor's q_v or q_r outside what the core takes
                result = exc
            with self._lock:
                self._result = (generation, result)

        self._thread = threading.Thread(target=work, name="erg-planner", daemon=True)
        self._thread.start()

    def aim(self, q_v: np.ndarray, q_r: np.ndarray, dt: float) -> np.ndarray:
        """The target the field should aim at this tick: ``q_r``, or the waypoint being
        followed. Real-time: never waits for a plan (a finished one is picked up once
        ``pickup_delay`` of step time has passed since it was asked for, a new one is
        only started) — unless :attr:`replayable`, where it waits for it then."""
        if not self.enabled:
            return q_r
        self._clock += dt
        if self._clock < self._due:
            done = None  # not before pickup_delay, whether it is finished or not
        else:
            if self.replayable and self._thread is not None:
                self._thread.join()  # a simulation: the plan arrives at the same tick every run
            with self._lock:
                done, self._result = self._result, None
        if done is not None:
            self._adopt(done, q_v)
        if self._pending is not None and not (self._thread is not None and self._thread.is_alive()):
            (start, goal), self._pending = self._pending, None
            self._start(start, goal)
        if self.state == "following":
            last = len(self.waypoints) - 1
            while self.index < last and np.linalg.norm(self.waypoints[self.index] - q_v) < self.settings.switch_radius:
                self.index += 1
            aim = self.waypoints[self.index]
        else:
            aim = q_r
        if self.state in ("idle", "following") and self.stall.update(q_v, aim, dt):
            self.stall.reset()
            if self.plans < self.MAX_PLANS:
                self._request(q_v, q_r)
            else:
                self.state = "failed"
        return aim

    def _adopt(self, done: tuple[int, Any], q_v: np.ndarray) -> None:
        generation, plan = done
        if generation != self._generation:
            return  # planned for an older target
        self.stall.reset()
        if isinstance(plan, Exception) or not plan.found:
            self.last_plan = plan if isinstance(plan, Plan) else None
            # Budget spent, or q_v too close to δ to start from: the field goes on alone,
            # and the next stall plans again. An inadmissible target is final.
            retry = isinstance(plan, Plan) and plan.status in ("not_found", "start_inadmissible")
            retry = retry and self.plans < self.MAX_PLANS
            self.state = "idle" if retry else "failed"
            self.waypoints = None
            return
        self.last_plan = plan
        if len(plan.path) <= 2 and self.plans == 1:
            self.state = "idle"  # the straight edge is clear: the field alone
            return
        self.waypoints = _densified(plan.path, 2.0 * self.settings.switch_radius)
        self.index = 1
        self.state = "following"
