"""The joint-space planner (``erg.planner``) and the governor's detours around what the
navigation field cannot escape.

Validity is judged independently of erg, by ``safety_monitor`` (coal distances, Pinocchio
kinematics): a path is checked at points 2 mrad apart with the monitor's distance bound and
certified between them with its lever arms; the closed-loop runs use the harness of
``test_governor`` (Pinocchio plant with 1 kg of unmodelled payload, the monitor on the
plant's true state at every tick).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import erg
from erg import benchmark, scenes
from erg.planner import PathPlanner, StallMonitor
from safety_monitor import SafetyMonitor
from test_governor import CFG as DEFAULT
from test_governor import Q_START, ROBOT, SETTLED, Worker, _scene_of, _sphere, assert_safe

CFG = DEFAULT.updated({"planner": {"enabled": True}})  # planning is on by default, as here
FIELD_ALONE = DEFAULT.updated({"planner": {"enabled": False}})

DELTA = {"obstacles": CFG.obstacles.delta, "humans": CFG.humans.delta, None: CFG.self_collision.delta}


@pytest.fixture(scope="module")
def monitor():
    # tighter than its defaults: a path's bound within 1 mm or 2 % of coal's distance
    return SafetyMonitor(CFG.ee_speed.v_max, CFG.ee_speed.omega_max, abs_tol=1e-3, rel_tol=0.02)


def clearance(monitor, obstacles, q) -> float:
    """Coal's smallest distance beyond its class's δ over every robot–obstacle, robot–person
    and self pair at q, m."""
    return min(monitor.exact_min(q, obstacles, group) - delta for group, delta in DELTA.items())


def path_clearance(monitor, path, obstacles, spacing=2e-3) -> float:
    """A lower bound of the smallest distance beyond δ over every point of the polyline
    ``path`` (not only its samples), m: the monitor's bound at points ``spacing`` rad apart
    (∞-norm), less half the farthest any robot point moves between two of them (a point
    of an edge is within ``t·L`` of one end and ``(1 − t)·L`` of the other; self pairs:
    both shapes move)."""
    dense = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(np.ceil(np.abs(b - a).max() / spacing)))
        dense.append(a + np.outer(np.arange(1, n + 1) / n, b - a))
    dense = np.concatenate(dense)
    zeros = np.zeros_like(dense)
    report = monitor.check(dense, zeros, zeros, obstacles)
    half = 0.5 * float((np.abs(np.diff(dense, axis=0)) @ monitor.levers.T).max())
    return min(report.min_obstacle - DELTA["obstacles"] - half, report.min_human - DELTA["humans"] - half,
               report.min_self - DELTA[None] - 2.0 * half)


def _plate(angle, r0, r1, height, half_thickness=0.02):
    """A vertical plate standing on the floor in the half-plane at ``angle`` about the
    base's z axis, from ``r0`` to ``r1`` m from the axis."""
    c, s = math.cos(angle), math.sin(angle)
    pose = np.eye(4)
    pose[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    pose[:3, 3] = [c * 0.5 * (r0 + r1), s * 0.5 * (r0 + r1), 0.5 * height]
    half_extents = (0.5 * (r1 - r0), half_thickness, 0.5 * height)
    return {"kind": "box", "name": "plate", "pose": pose, "half_extents": half_extents,
            "speed": 0.0, "exempt": (), "group": "obstacles"}


def fence():
    """Joint 1 swings the arm from 0 to 2.2 rad; a plate 0.9 m tall stands across the way,
    from 0.22 m to 0.9 m from the base axis: the field presses the arm against it and
    settles there (every other joint of the target is the start's), while a path lifts
    the hand over it."""
    q_r = Q_START.copy()
    q_r[0] = 2.2
    return q_r, [_plate(1.1, 0.22, 0.9, 0.9)]


def saddle():
    """Joint 1 swings the hand along an arc through a sphere of 12 cm."""
    q_r = Q_START.copy()
    q_r[0] = 2.2
    mid = Q_START.copy()
    mid[0] = 1.1
    return q_r, [_sphere(ROBOT.frame_placement(mid)[:3, 3], 0.12)]


def test_benchmark_scene_paths_are_collision_free_by_the_monitor(monitor):
    """Three paths with a detour (more than the straight edge) to random admissible goals
    in the benchmark scene: the waypoints' reported clearance is coal's, and every point
    of every edge is clear of δ (the planner's clearance beyond it, less near the start
    and the goal) and inside the joint ranges less δ_q."""
    scene, _ = scenes.benchmark_scene()
    planner = PathPlanner(ROBOT, scene, CFG)
    rng = np.random.default_rng(3)
    lo, hi = ROBOT.q_min + 0.3, ROBOT.q_max - 0.3
    found = 0
    for _ in range(200):
        goal = rng.uniform(lo, hi)
        if ROBOT.min_distance(goal, scene) < 0.1 or ROBOT.min_self_distance(goal) < 0.05:
            continue
        plan = planner.plan(Q_START, goal, seed=1)
        if not plan.found or len(plan.path) < 3:
            continue
        found += 1
        assert np.array_equal(plan.path[0], Q_START) and np.array_equal(plan.path[-1], goal)
        # exact capsules: the URDF's pieces differ by up to 6.4e-5 m where it rounds angles
        for q, c in zip(plan.path, plan.clearance):
            assert clearance(monitor, benchmark.OBSTACLES, q) == pytest.approx(c, abs=1e-4)
        ends = min(plan.clearance[0], plan.clearance[-1])
        worst = path_clearance(monitor, plan.path, benchmark.OBSTACLES)
        # less the bound's slack: half the motion between samples (≤ 4.6 mm on the Panda at
        # 2 mrad) and the monitor's refresh tolerance (≤ 1 mm at these distances)
        assert worst >= min(CFG.planner.clearance, 0.5 * ends) - 6e-3, (worst, ends)
        margin = CFG.navigation.delta_q
        assert np.all((plan.path >= ROBOT.q_min + margin) & (plan.path <= ROBOT.q_max - margin))
        if found == 3:
            break
    assert found == 3


def test_the_fence_path_goes_over_the_plate(monitor):
    """The straight edge crosses the plate (coal); the path found around it does not, and
    keeps the planner's clearance beyond δ away from the start."""
    q_r, obstacles = fence()
    plan = PathPlanner(ROBOT, _scene_of(obstacles)(), CFG).plan(Q_START, q_r, seed=0)
    assert plan.found and len(plan.path) > 2
    assert min(clearance(monitor, obstacles, Q_START + t * (q_r - Q_START)) for t in np.linspace(0.0, 1.0, 45)) < 0.0
    assert path_clearance(monitor, plan.path, obstacles) > 0.0
    assert max(ROBOT.frame_placement(q)[2, 3] for q in plan.path) > 0.9 + 0.05  # above the plate


def test_same_seed_same_path_and_inadmissible_ends_are_reported():
    scene, _ = scenes.benchmark_scene()
    planner = PathPlanner(ROBOT, scene, CFG)
    q_r, _ = saddle()
    a, b = (planner.plan(Q_START, q_r, seed=5, time_budget=60.0) for _ in range(2))
    assert a.found and np.array_equal(a.path, b.path)
    at_limit = Q_START.copy()
    at_limit[3] = ROBOT.q_max[3]  # on the joint limit: outside the ranges less delta_q
    assert planner.plan(Q_START, at_limit).status == "goal_inadmissible"
    assert planner.plan(at_limit, Q_START).status == "start_inadmissible"
    assert planner.plan(Q_START, at_limit).path.shape == (0, ROBOT.nq)
    # the arm inside the plate: in range, but closer than δ
    q_r, obstacles = fence()
    in_plate = Q_START.copy()
    in_plate[0] = 1.1
    planner = PathPlanner(ROBOT, _scene_of(obstacles)(), CFG)
    assert planner.plan(Q_START, in_plate).status == "goal_inadmissible"
    assert planner.plan(in_plate, q_r).status == "start_inadmissible"


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda p: p.plan(np.zeros(6), Q_START), "q_start"),
        (lambda p: p.plan(Q_START, np.full(7, np.nan)), "q_goal"),
        (lambda p: p.plan(np.full(7, np.inf), Q_START), "q_start"),
        (lambda p: p.plan(Q_START, Q_START, seed=-1), "seed"),
        (lambda p: p.plan(Q_START, Q_START, seed=True), "seed"),
        (lambda p: p.plan(Q_START, Q_START, seed=1.0), "seed"),
        (lambda p: p.plan(Q_START, Q_START, time_budget=0.0), "time_budget"),
        (lambda p: p.plan(Q_START, Q_START, time_budget=math.inf), "time_budget"),
        (lambda p: p.plan(Q_START, Q_START, time_budget=math.nan), "time_budget"),
    ],
)
def test_bad_input_raises_value_error(call, match):
    with pytest.raises(ValueError, match=match):
        call(PathPlanner(ROBOT, None, CFG))


def test_bad_target_starts_no_plan():
    """A governor with planning refuses a bad target before the detour sees it: no plan
    is started and the old target is kept."""
    q_r, obstacles = fence()
    gov = erg.Governor(ROBOT, _scene_of(obstacles)(), CFG)
    gov.reset(Q_START)
    for bad in (np.full(7, np.nan), np.zeros(6)):
        with pytest.raises(ValueError, match="q_r"):
            gov.set_target(bad)
    assert gov.detour.state == "idle" and gov.detour.plans == 0 and np.array_equal(gov.q_r, Q_START)


@pytest.mark.parametrize("table", [{"clearance": -0.01}, {"enabled": 1}, {"stall_window": math.nan},
                                   {"time_budget": 0.0}, {"speed": 1.0}])
def test_bad_planner_config_raises_value_error(table):
    with pytest.raises(ValueError, match="planner"):
        erg.Config(planner=table)


def test_stall_monitor():
    m = StallMonitor(window=0.2, motion=1e-3, distance=0.01)
    q, far = np.zeros(7), np.ones(7)
    assert not any(m.update(q, far, 1e-3) for _ in range(150))
    assert any(m.update(q, far, 1e-3) for _ in range(100))  # still for 0.25 s
    m.reset()
    assert not any(m.update(q + 1e-3 * (k % 2), far, 1e-3) for k in range(300))  # it moves
    assert not any(m.update(q, q + 1e-3, 1e-3) for _ in range(300))  # at its target


def test_target_behind_a_plate_is_reached_only_with_planning():
    """The fence: with planning the governor follows a detour over the plate and lands on
    the target; the field alone settles against the plate, short of it. Both runs stay
    clear of δ and within every limit (the monitor, every tick, on the plant's true state)."""
    q_r, obstacles = fence()
    on, off = (Worker(1.0, _scene_of(obstacles), obstacles, config) for config in (CFG, FIELD_ALONE))
    on_run, off_run = on.run(q_r, 5.0), off.run(q_r, 4.5)
    assert on_run.reached, np.max(np.abs(on_run.q_v - q_r))
    plan = on.gov.detour.last_plan
    assert plan.found and len(plan.path) > 2
    assert not off_run.reached and off_run.drift < SETTLED and off_run.progress < 0.9, (off_run.drift, off_run.progress)
    for run in (on_run, off_run):
        assert run.report.min_obstacle > CFG.obstacles.delta and math.isfinite(run.report.min_self)
        assert_safe(run)


def test_blocked_straight_edge_gives_a_detour_to_follow():
    """``set_target`` plans in the background; the next ``step`` picks up the path and aims
    at its first waypoint, not at the target."""
    q_r, obstacles = fence()
    scene = _scene_of(obstacles)()
    now = CFG.updated({"planner": {"pickup_delay": 0.0}})  # taken up as soon as it is done
    gov, alone = erg.Governor(ROBOT, scene, now), erg.Governor(ROBOT, scene, FIELD_ALONE)
    for g in (gov, alone):
        g.reset(Q_START)
        g.set_target(q_r)
    assert gov.detour.state == "planning"
    gov.detour._thread.join()
    q_v, q_alone = gov.step(Q_START, np.zeros(7), 1e-3), alone.step(Q_START, np.zeros(7), 1e-3)
    detour = gov.detour
    assert detour.state == "following" and len(detour.waypoints) > 2 and detour.index >= 1
    assert np.array_equal(detour.waypoints[-1], q_r) and np.array_equal(gov.q_r, q_r)
    # towards the waypoint, and not where the field alone goes
    step, waypoint = q_v - Q_START, detour.waypoints[detour.index] - Q_START
    assert step @ waypoint > 0.0 and not np.allclose(q_v, q_alone)


def test_the_same_target_set_again_keeps_its_plan_and_a_new_one_replans():
    # A loop that streams an unchanged target must not restart the search every tick.
    q_r, obstacles = fence()
    gov = erg.Governor(ROBOT, _scene_of(obstacles)(), CFG.updated({"planner": {"pickup_delay": 0.0}}))
    gov.reset(Q_START)
    gov.set_target(q_r)
    thread = gov.detour._thread
    for _ in range(3):
        gov.set_target(q_r.copy())
    assert gov.detour._thread is thread and gov.detour.plans == 1 and gov.detour.state == "planning"
    thread.join()
    gov.step(Q_START, np.zeros(7), 1e-3)
    path = gov.detour.waypoints
    assert gov.detour.state == "following"
    gov.set_target(q_r.copy())
    assert gov.detour.waypoints is path and gov.detour.plans == 1
    other = q_r + 0.01
    gov.set_target(other)  # another target: the old path is dropped, a new plan starts
    assert gov.detour.waypoints is None and gov.detour.state == "planning" and gov.detour.plans == 1
    assert gov.detour._thread is not thread


def test_undo_step_holds_q_v_and_keeps_the_detour():
    # A missed deadline takes the step back (erg.sim.control_loop): q_v returns to its
    # value before it, while the path being followed, the target and the plan count stay.
    q_r, obstacles = fence()
    gov = erg.Governor(ROBOT, _scene_of(obstacles)(), CFG.updated({"planner": {"pickup_delay": 0.0}}))
    gov.undo_step()  # before any reset or step: nothing to take back
    gov.reset(Q_START)
    gov.undo_step()
    assert np.array_equal(gov.q_v, Q_START)
    gov.set_target(q_r)
    gov.detour._thread.join()
    for _ in range(5):
        gov.step(Q_START, np.zeros(7), 1e-3)
    path, index, before = gov.detour.waypoints, gov.detour.index, gov.q_v
    moved = gov.step(Q_START, np.zeros(7), 1e-3)
    assert not np.array_equal(moved, before)
    gov.undo_step()
    assert np.array_equal(gov.q_v, before) and np.array_equal(gov.q_r, q_r)
    assert gov.detour.state == "following" and gov.detour.waypoints is path and gov.detour.index == index
    assert gov.detour.plans == 1
    gov.undo_step()  # only the last step is taken back
    assert np.array_equal(gov.q_v, before)
    np.testing.assert_array_equal(gov.torque(Q_START, np.zeros(7)),
                                  np.clip(gov._kp * (before - Q_START) + ROBOT.gravity(Q_START), -ROBOT.tau_max, ROBOT.tau_max))


def test_a_plan_is_taken_up_after_pickup_delay_and_replayable_runs_repeat():
    """Not before ``pickup_delay`` of step time, even when the plan is long done; a
    replayable detour (what ``erg simulate`` uses) takes it up exactly then, so two runs
    give the same q_v, bit for bit."""
    q_r, obstacles = fence()
    delay, dt = 0.05, 1e-3
    cfg = CFG.updated({"planner": {"pickup_delay": delay}})
    runs = []
    for _ in range(2):
        gov = erg.Governor(ROBOT, _scene_of(obstacles)(), cfg)
        gov.detour.replayable = True
        gov.reset(Q_START)
        gov.set_target(q_r)
        gov.detour._thread.join()  # done long before it is due
        states, q_vs = [], []
        for _ in range(80):
            q_vs.append(gov.step(Q_START, np.zeros(7), dt))
            states.append(gov.detour.state)
        runs.append(np.array(q_vs))
        taken = states.index("following")
        assert set(states[:taken]) == {"planning"} and taken == round(delay / dt) - 1, taken
    np.testing.assert_array_equal(runs[0], runs[1])


class _FieldAlone:
    """The governor as it was before detours: it aims at the target, always."""

    def reset(self):
        pass

    def set_target(self, q_v, q_r):
        pass

    def aim(self, q_v, q_r, dt):
        return q_r


def test_planning_off_reproduces_the_field_alone():
    """The default configuration plans; ``enabled = false`` does not, and gives the same
    q_v, bit for bit, as a governor that aims at the target only, on the fence where a
    detour would be planned."""
    assert erg.Config().planner.enabled is True
    q_r, obstacles = fence()
    scene = _scene_of(obstacles)()
    gov, ref = erg.Governor(ROBOT, scene, FIELD_ALONE), erg.Governor(ROBOT, scene, CFG)
    ref.detour = _FieldAlone()
    for g in (gov, ref):
        g.reset(Q_START)
        g.set_target(q_r)
    assert gov.detour.state == "off" and gov.detour.planner is None
    rng = np.random.default_rng(0)
    moved = 0.0
    for _ in range(200):
        q, dq = Q_START + rng.normal(0, 0.01, 7), rng.normal(0, 0.05, 7)
        q_v = gov.step(q, dq, 1e-3)
        assert np.array_equal(q_v, ref.step(q, dq, 1e-3))
        moved = max(moved, float(np.abs(q_v - Q_START).max()))
    assert moved > 1e-3 and gov.detour.state == "off"  # it moved: the comparison is not of two frozen q_v
