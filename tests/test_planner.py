"""The joint-space planner (``erg.planner``) and the governor's detours around what the
navigation field cannot escape.

Path validity is measured independently of erg: coal (through ``reference_dsm``) checks
every waypoint and points along every edge against the class margins δ; the closed-loop
runs use the harness of ``test_governor`` (Pinocchio plant, coal monitor).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import erg
import reference_dsm
from erg import benchmark, scenes
from erg.planner import PathPlanner, StallMonitor
pytest.skip("its helpers (assert_within_limits, run_all) left tests/test_governor.py when the suite moved to tests/safety_monitor.py; to be ported", allow_module_level=True)

from test_governor import CFG, Q_START, ROBOT, _scene_of, _sphere, assert_within_limits, run_all  # noqa: E402

CFG = CFG.updated({"planner": {"enabled": True}})  # planning is off by default

DELTA = {"obstacles": CFG.obstacles.delta, "humans": CFG.humans.delta}


@pytest.fixture(scope="module")
def coal_ref():
    ref = reference_dsm.ReferenceDSM()
    ref.req.gjk_tolerance = 1e-8
    return ref


def coal_clearance(ref, obstacles, q) -> float:
    """Smallest signed distance beyond its class's δ over every robot–obstacle and self
    pair at q, with coal (m)."""
    compiled = ref.compile_obstacles(obstacles)
    tfs = ref.piece_transforms(q)
    out = min(ref.shape_obstacle_distance(ref.shapes[s], tfs, ob) - DELTA[ob.group]
              for s, ob in ref.obstacle_pairs(compiled))
    shapes = ref.shapes
    self_d = min(ref.shape_shape_distance(shapes[a], shapes[b], tfs) for a, b in ref.self_pairs)
    return min(out, self_d - CFG.self_collision.delta)


def saddle():
    """Joint 1 swings the hand along an arc through a sphere: the attraction drives it
    straight in, and a large sphere leaves the field a saddle it cannot slide off."""
    q_r = Q_START.copy()
    q_r[0] = 2.2
    mid = Q_START.copy()
    mid[0] = 1.1
    hand = ROBOT.frame_placement(mid)[:3, 3]
    return q_r, [_sphere(hand, 0.12)]


def test_benchmark_scene_path_is_valid_by_coal(coal_ref):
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
        # the waypoints' reported clearance is the exact one, and coal agrees with it
        for q, c in zip(plan.path, plan.clearance):
            assert coal_clearance(coal_ref, benchmark.OBSTACLES, q) == pytest.approx(c, abs=1e-5)
        # every edge, sampled every 5 mrad: nowhere closer than δ (the certificate holds
        # beyond the start's and goal's neighbourhoods, which keep half their clearance)
        worst = math.inf
        for a, b in zip(plan.path[:-1], plan.path[1:]):
            n = max(2, int(np.ceil(np.abs(b - a).max() / 5e-3)))
            for t in np.linspace(0.0, 1.0, n + 1):
                worst = min(worst, coal_clearance(coal_ref, benchmark.OBSTACLES, a + t * (b - a)))
        assert worst > 0.0, worst
        assert np.all((plan.path >= ROBOT.q_min + CFG.navigation.delta_q) & (plan.path <= ROBOT.q_max - CFG.navigation.delta_q))
        if found == 3:
            break
    assert found == 3


def test_same_seed_same_path_and_inadmissible_ends_are_reported():
    scene, _ = scenes.benchmark_scene()
    planner = PathPlanner(ROBOT, scene, CFG)
    q_r, _ = saddle()
    a, b = (planner.plan(Q_START, q_r, seed=5, time_budget=60.0) for _ in range(2))
    assert a.found and np.array_equal(a.path, b.path)
    inside = Q_START.copy()
    inside[3] = ROBOT.q_max[3]  # on the joint limit: outside the ranges less delta_q
    assert planner.plan(Q_START, inside).status == "goal_inadmissible"
    assert planner.plan(inside, Q_START).status == "start_inadmissible"
    assert planner.plan(Q_START, inside).path.shape == (0, ROBOT.nq)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda p: p.plan(np.zeros(6), Q_START), "q_start"),
        (lambda p: p.plan(Q_START, np.full(7, np.nan)), "q_goal"),
        (lambda p: p.plan(Q_START, Q_START, seed=-1), "seed"),
        (lambda p: p.plan(Q_START, Q_START, time_budget=0.0), "time_budget"),
        (lambda p: p.plan(Q_START, Q_START, time_budget=math.inf), "time_budget"),
    ],
)
def test_bad_input_raises_value_error(call, match):
    with pytest.raises(ValueError, match=match):
        call(PathPlanner(ROBOT, None, CFG))


@pytest.mark.parametrize("table", [{"clearance": -0.01}, {"enabled": 1}, {"stall_window": math.nan}, {"speed": 1.0}])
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


def test_target_behind_a_sphere_is_reached_by_a_detour_without_violation():
    """A target behind a sphere on the hand's arc: the governor plans a detour at
    ``set_target`` (the straight edge is blocked), follows it, and gets there (as close as
    the field lets it inside ζ: the target is 8 cm from the sphere), with nothing closer
    than δ (coal) and within every limit; with ``[planner] enabled = false`` the run is
    as safe."""
    q_r, obstacles = saddle()
    off = CFG.updated({"planner": {"enabled": False}})
    [on_run], [off_run] = (run_all([{"q_r": q_r, "duration": 8.0}], scene_factory=_scene_of(obstacles),
                                   obstacles=obstacles, config=config) for config in (CFG, off))
    assert np.max(np.abs(on_run.q_v - q_r)) < 0.05, np.max(np.abs(on_run.q_v - q_r))
    for run in (on_run, off_run):
        assert run.min_obstacle >= CFG.obstacles.delta - 1e-3 and run.min_self >= 0.0
        assert_within_limits(run)


def test_blocked_straight_edge_gives_a_detour_to_follow():
    q_r, obstacles = saddle()
    gov = erg.Governor(ROBOT, _scene_of(obstacles)(), CFG)
    gov.reset(Q_START)
    gov.set_target(q_r)
    gov.detour._thread.join()
    q_v = gov.step(Q_START, np.zeros(7), 1e-3)
    assert gov.detour.state == "following" and len(gov.detour.waypoints) > 2
    assert np.array_equal(gov.detour.waypoints[-1], q_r) and np.array_equal(gov.q_r, q_r)
    assert not np.array_equal(q_v, Q_START)


class _FieldAlone:
    """The governor as it was before detours: it aims at the target, always."""

    def reset(self):
        pass

    def set_target(self, q_v, q_r):
        pass

    def aim(self, q_v, q_r, dt):
        return q_r


def test_planning_off_reproduces_the_field_alone():
    """``enabled = false`` gives the same q_v, bit for bit, as a governor that aims at the
    target only, on the saddle where a detour would be planned."""
    q_r, obstacles = saddle()
    scene = _scene_of(obstacles)()
    off = CFG.updated({"planner": {"enabled": False}})
    gov, ref = erg.Governor(ROBOT, scene, off), erg.Governor(ROBOT, scene, CFG)
    ref.detour = _FieldAlone()
    for g in (gov, ref):
        g.reset(Q_START)
        g.set_target(q_r)
    assert gov.detour.state == "off"
    rng = np.random.default_rng(0)
    for _ in range(200):
        q, dq = Q_START + rng.normal(0, 0.01, 7), rng.normal(0, 0.05, 7)
        assert np.array_equal(gov.step(q, dq, 1e-3), ref.step(q, dq, 1e-3))
