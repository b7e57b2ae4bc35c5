"""The governor in closed loop against a plant that is not the controller's model.

Harness: ``erg.plant.Plant.panda`` (Pinocchio ABA, 1 kHz, torques clipped at the limits) with
1 kg more payload than the controller's model; controller: ``Governor.step`` + ``torque`` at
1 kHz. Limits are checked on the plant's true state with Pinocchio, obstacle and self
penetration with coal (``reference_dsm``), never with erg.

Each closed-loop test runs its targets on a thread pool: the DSM releases the GIL, so the
runs overlap on a multi-core machine. Each worker thread has its own robot, plant and
governor (an ``erg.Robot`` holds mutable workspaces and cannot be shared between threads).
"""

from __future__ import annotations

import math
import os
import threading
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pytest

import erg
from erg import benchmark, scenes
from erg.dsm import DynamicSafetyMargin
from erg.plant import Plant
from safety_monitor import Report, SafetyMonitor

DT = 1e-3
Q_START = np.array(benchmark.Q_START)
REACHED = 1e-3  # rad: q_v within this of q_r (infinity norm)
# rad per 0.5 s: q_v "settled". The approach to an approximation is asymptotic (Δ and the
# navigation field both vanish there), so it never stops outright.
SETTLED = 5e-3
CFG = erg.Config()
ROBOT = erg.panda()
WORKERS = max(2, min(4, os.cpu_count() or 1))


# -- the harness -------------------------------------------------------------------------


@dataclass
class Run:
    """Outcome of one closed-loop run."""

    q_r: np.ndarray
    q_v: np.ndarray  # final applied reference
    q: np.ndarray  # final true plant configuration
    time: float  # s simulated
    reached: bool  # q_v within REACHED of q_r
    drift: float  # how far q_v moved over the last 0.5 s, rad (infinity norm)
    report: Report  # the independent monitor's verdict on the plant's true state

    @property
    def progress(self) -> float:
        """Fraction of the way from the start to q_r covered by q_v (infinity norm)."""
        return 1.0 - float(np.max(np.abs(self.q_r - self.q_v)) / np.max(np.abs(self.q_r - Q_START)))


class Worker:
    """One thread's plant, controller model and safety monitor."""

    # coal is not known to be thread-safe: the monitors of all threads take turns
    lock = threading.Lock()

    def __init__(self, payload: float, scene_factory, obstacles, config: erg.Config):
        self.plant = Plant.panda(payload_mass=payload)
        self.robot = erg.panda()
        self.scene = scene_factory() if scene_factory else None
        self.gov = erg.Governor(self.robot, self.scene, config)
        self.obstacles = list(obstacles or ())
        with self.lock:
            self.monitor = SafetyMonitor(config.ee_speed.v_max, config.ee_speed.omega_max)

    def run(self, q_r, duration: float, *, pose=None, extra: float = 0.3) -> Run:
        """Drive from the benchmark start towards q_r (or the pose) for up to ``duration`` s; stop
        ``extra`` s after q_v reached q_r."""
        plant, gov = self.plant, self.gov
        plant.reset(Q_START)
        gov.reset(Q_START)
        if pose is None:
            gov.set_target(q_r)
        else:
            gov.set_target_pose(pose)
        q_r = gov.q_r
        history, qs, dqs, taus = [], [], [], []
        stop_at = int(round(duration / DT))
        k = 0
        while k < stop_at:
            q, dq = plant.measure()
            gov.step(q, dq, DT)
            tau = gov.torque(q, dq)
            true_q, true_dq = plant.state
            qs.append(true_q.copy())
            dqs.append(true_dq.copy())
            taus.append(tau)
            plant.step(tau)
            k += 1
            if k % 100 == 0:
                history.append(gov.q_v)
                if np.max(np.abs(gov.q_v - q_r)) < REACHED:
                    stop_at = min(stop_at, k + int(round(extra / DT)))
        q_v = gov.q_v
        drift = float(np.max(np.abs(history[-1] - history[-6]))) if len(history) > 5 else math.inf
        with self.lock:
            report = self.monitor.check(np.array(qs), np.array(dqs), np.array(taus), self.obstacles)
        return Run(q_r, q_v, plant.state[0], k * DT, bool(np.max(np.abs(q_v - q_r)) < REACHED), drift, report)


def run_all(jobs, *, payload=1.0, scene_factory=None, obstacles=None, config=CFG, **kwargs) -> list[Run]:
    """Run ``jobs`` (list of dicts of Worker.run arguments) on the thread pool."""
    local = threading.local()

    def one(job):
        if not hasattr(local, "worker"):
            local.worker = Worker(payload, scene_factory, obstacles, config)
        return local.worker.run(**job, **kwargs)

    with ThreadPoolExecutor(WORKERS) as pool:
        return list(pool.map(one, jobs))


def assert_safe(run: Run, label="") -> None:
    """No limit exceeded and no penetration (obstacles, people, self pairs) at any tick,
    judged by the independent monitor on the plant's true state."""
    run.report.assert_safe(label)


def random_targets(n: int, seed: int, admissible) -> list[np.ndarray]:
    """n configurations drawn uniformly in the joint ranges shrunk by ζ_q that pass
    ``admissible(q)``."""
    rng = np.random.default_rng(seed)
    lo = ROBOT.q_min + CFG.navigation.zeta_q
    hi = ROBOT.q_max - CFG.navigation.zeta_q
    out = []
    while len(out) < n:
        q = rng.uniform(lo, hi)
        if admissible(q):
            out.append(q)
    return out


def benchmark_scene():
    return scenes.benchmark_scene()[0]


# -- acceptance: closed loop -------------------------------------------------------------


def test_free_space_random_targets_are_reached_within_limits():
    # No repulsion at the target (self distance beyond ζ_s), so q_v can land on it.
    targets = random_targets(20, 1, lambda q: ROBOT.min_self_distance(q) > CFG.self_collision.zeta)
    runs = run_all([{"q_r": q, "duration": 6.0} for q in targets])
    for i, run in enumerate(runs):
        check_free_space_run(run, f"target {i}")


def check_free_space_run(run: Run, label: str) -> None:
    """Reached (progress: a frozen q_v fails here) and safe, self pairs included."""
    assert run.reached, f"{label}: q_v {np.max(np.abs(run.q_v - run.q_r)):.2e} rad from q_r after {run.time} s"
    assert math.isfinite(run.report.min_self), "the self pairs were monitored"
    assert_safe(run, label)


def test_benchmark_scene_random_targets_never_penetrate():
    """Steady-state admissible targets (every distance beyond its safety margin) in the benchmark
    scene: coal sees no penetration; most are reached, the others stop at an admissible
    approximation (a local minimum of the navigation field behind an obstacle, or a target
    inside an influence margin), some are still on their way after 6 s; the counts are
    printed (``pytest -s``)."""
    scene = benchmark_scene()

    def admissible(q):
        return ROBOT.min_distance(q, scene) > CFG.obstacles.delta and ROBOT.min_self_distance(q) > CFG.self_collision.delta

    targets = random_targets(20, 2, admissible)
    runs = run_all([{"q_r": q, "duration": 6.0} for q in targets], scene_factory=benchmark_scene,
                   obstacles=benchmark.OBSTACLES)
    reached = sum(run.reached for run in runs)
    settled = sum(run.drift < SETTLED and not run.reached for run in runs)
    print(f"\nbenchmark scene: {reached} of {len(runs)} targets reached, {settled} settled at an "
          f"approximation, {len(runs) - reached - settled} still moving after 6 s")
    check_scene_runs(runs)


def check_scene_runs(runs: list[Run]) -> None:
    """Safe at every tick, and progress (a governor that never moves q_v fails here): a
    quarter of the targets reached, every run at least 30 % of the way, half of them 80 %
    (seed 2 today: 6 of 20 reached, the least progress 0.38)."""
    for i, run in enumerate(runs):
        assert math.isfinite(run.report.min_obstacle) and math.isfinite(run.report.min_self)
        assert_safe(run, f"target {i}")
    progress = sorted(run.progress for run in runs)
    assert sum(run.reached for run in runs) >= len(runs) // 4, progress
    assert progress[0] >= 0.3 and progress[len(runs) // 2] >= 0.8, progress


def _sphere(center, radius):
    return {"kind": "sphere", "name": "sphere", "center": tuple(center), "radius": radius,
            "speed": 0.0, "exempt": (), "group": "obstacles"}


def _wall(normal, offset):
    return {"kind": "wall", "name": "wall", "normal": tuple(normal), "offset": offset,
            "speed": 0.0, "exempt": (), "group": "obstacles"}


def _scene_of(obstacles):
    def factory():
        scene = erg.Scene()
        benchmark.populate(scene, obstacles)
        return scene

    return factory


_PLANT = Plant.panda()


def _plant_ee_pose(q) -> np.ndarray:
    """(4, 4) EE pose by Pinocchio on the plant's model (not erg)."""
    model = _PLANT.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[model.getFrameId("panda_hand_tcp")].homogeneous


def _ee(q) -> np.ndarray:
    return ROBOT.frame_placement(q, ROBOT.ee_frame)[:3, 3]


def _joint_4_beyond_its_limit():
    q_r = Q_START.copy()
    q_r[3] = ROBOT.q_max[3] + 0.3
    return q_r




def test_inadmissible_targets_settle_admissible_near_them():
    nav = CFG.navigation
    # (1) beyond the upper limit of joint 4, in free space
    [run] = run_all([{"q_r": _joint_4_beyond_its_limit(), "duration": 5.0}])
    assert run.drift < SETTLED and not run.reached
    assert ROBOT.q_max[3] - nav.zeta_q <= run.q_v[3] <= ROBOT.q_max[3] - 0.5 * nav.delta_q
    assert run.progress > 0.5, run.progress
    others = np.arange(7) != 3
    np.testing.assert_allclose(run.q_v[others], run.q_r[others], atol=REACHED)
    assert_safe(run)

    # (2) the target's EE inside a sphere; (3) the target's EE 5 cm beyond a wall
    q_r = Q_START.copy()
    q_r[0] += 1.5
    normal = np.array((np.cos(1.5), np.sin(1.5), 0.0))  # horizontal, through the target's EE
    # 10 s: the default fast DSM, conservative between its distance checks, creeps the
    # last centimetres to the wall more slowly than the exact one (settled by ~7 s).
    for obstacles in ([_sphere(_ee(q_r), 0.08)], [_wall(normal, float(normal @ _ee(q_r)) - 0.05)]):
        [run] = run_all([{"q_r": q_r, "duration": 10.0}], scene_factory=_scene_of(obstacles), obstacles=obstacles)
        assert run.drift < SETTLED and not run.reached, obstacles[0]["kind"]
        assert run.progress > 0.5, run.progress
        assert_safe(run, obstacles[0]["kind"])
        d = ROBOT.min_distance(run.q_v, _scene_of(obstacles)())
        assert CFG.obstacles.delta <= d <= CFG.obstacles.zeta, (obstacles[0]["kind"], d)
        # near: the robot stopped within the influence margin of the obstacle's surface, and
        # the TCP is at most a hand's length (0.1 m) beyond the robot point nearest to it
        assert np.linalg.norm(_ee(run.q_v) - _ee(q_r)) <= 0.08 + 0.05 + CFG.obstacles.zeta + 0.1


def test_saddle_behind_a_sphere_converges_with_circulation():
    """Joint 1 swings the EE along an arc; a sphere sits on the arc half way, so the
    attraction drives the hand straight into it."""
    q_r, obstacles = _saddle()
    assert CFG.navigation.circulation > 0.0
    [run] = run_all([{"q_r": q_r, "duration": 6.0}], scene_factory=_scene_of(obstacles), obstacles=obstacles)
    check_saddle_run(run)


def _saddle():
    q_r = Q_START.copy()
    q_r[0] = 2.2
    mid = Q_START.copy()
    mid[0] = 1.1
    return q_r, [_sphere(_ee(mid), 0.05)]


def check_saddle_run(run: Run) -> None:
    assert run.reached, np.max(np.abs(run.q_v - run.q_r))
    assert math.isfinite(run.report.min_obstacle)
    assert_safe(run, "saddle")


def test_pose_targets_are_reached():
    """20 reachable poses (forward kinematics of random admissible configurations), free
    space, no payload mismatch: the plant's EE ends within 1 mm and 0.01 rad."""
    targets = random_targets(20, 3, lambda q: ROBOT.min_self_distance(q) > CFG.self_collision.zeta)
    poses = [ROBOT.frame_placement(q, ROBOT.ee_frame) for q in targets]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an unreachable pose warns: fail on it
        # 3 s after q_v lands: joints 1 and 3 are lightly damped (K_D = 10, bounded by the
        # one-tick delay), so the last millimetre takes a while in stretched postures.
        runs = run_all([{"q_r": None, "pose": T, "duration": 6.0} for T in poses], payload=0.0, extra=3.0)
    for i, (run, T) in enumerate(zip(runs, poses)):
        assert run.reached, f"pose {i}: q_v {np.max(np.abs(run.q_v - run.q_r)):.2e} rad from the IK solution"
        X = _plant_ee_pose(run.q)
        assert np.linalg.norm(X[:3, 3] - T[:3, 3]) <= 1e-3, i
        cos = (np.trace(X[:3, :3].T @ T[:3, :3]) - 1.0) / 2.0
        assert math.acos(min(max(cos, -1.0), 1.0)) <= 0.01, i
        assert_safe(run)


# -- mutation checks: broken governors must fail the checks above ----------------------------------


def _patch_delta(monkeypatch, change):
    """Replace Δ by ``change(Δ)`` in every DSM evaluation (the governor's included)."""
    original, original_with_field = DynamicSafetyMargin.evaluate, DynamicSafetyMargin.evaluate_with_field

    def evaluate(self, q, dq, q_v):
        delta = change(original(self, q, dq, q_v))
        self.info = dict(self.info, delta=delta)
        return delta

    def evaluate_with_field(self, field, q, dq, q_v, q_r):
        nf, delta = original_with_field(self, field, q, dq, q_v, q_r)
        self.info = dict(self.info, delta=change(delta))
        return nf, self.info["delta"]

    monkeypatch.setattr(DynamicSafetyMargin, "evaluate", evaluate)
    monkeypatch.setattr(DynamicSafetyMargin, "evaluate_with_field", evaluate_with_field)


def test_mutant_frozen_governor_fails_the_progress_checks(monkeypatch):
    """Δ ≡ 0: q_v never moves. Safe, trivially, so only the progress checks can catch it."""
    _patch_delta(monkeypatch, lambda delta: 0.0)
    free = random_targets(1, 1, lambda q: ROBOT.min_self_distance(q) > CFG.self_collision.zeta)[0]
    [run] = run_all([{"q_r": free, "duration": 1.0}])
    assert run.report.violations() == []
    with pytest.raises(AssertionError, match="q_v .* from q_r"):
        check_free_space_run(run, "frozen")
    runs = run_all([{"q_r": free, "duration": 1.0}] * 2, scene_factory=benchmark_scene, obstacles=benchmark.OBSTACLES)
    with pytest.raises(AssertionError):
        check_scene_runs(runs)


def test_mutant_with_delta_forced_large_is_caught(monkeypatch):
    """Δ ≥ 3 rad/s whatever the margins: the monitor sees limits exceeded."""
    _patch_delta(monkeypatch, lambda delta: max(delta, 3.0))
    q_r, obstacles = _saddle()
    [run] = run_all([{"q_r": q_r, "duration": 2.0}], scene_factory=_scene_of(obstacles), obstacles=obstacles)
    with pytest.raises(AssertionError, match="speed at"):
        check_saddle_run(run)


def test_mutant_with_a_shrunk_obstacle_is_caught():
    """The governor told of a sphere 0.1 m smaller than the true one (the inadmissible
    target inside it): it settles inside the true sphere, and the monitor sees it."""
    q_r = Q_START.copy()
    q_r[0] += 1.5
    told = [_sphere(_ee(q_r), 0.08)]
    true = [dict(told[0], radius=0.18)]
    [run] = run_all([{"q_r": q_r, "duration": 5.0}], scene_factory=_scene_of(told), obstacles=true)
    assert run.progress > 0.5
    with pytest.raises(AssertionError, match="obstacle penetration"):
        assert_safe(run, "shrunk")
