"""Reaching where told: exact arrival (inside influence margins too), speed against the
time-optimal bound, pose targets near obstacles, declared payloads.

Every closed-loop run is the Panda on ``erg.plant.Plant`` (Pinocchio) at 1 kHz under
``Governor.step`` + ``torque`` (``erg.responsiveness.run_to_target``), and asserts that no
hard limit was exceeded on the plant's true state: commanded torque, joint speed, end-effector
speeds, joint ranges, and erg's signed distances (obstacles and self) every 10 ticks.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import erg
from erg import benchmark, scenes
from erg.human import min_human_distance
from erg.plant import Plant
from erg.responsiveness import ARRIVED_POSITION, random_targets, run_to_target, time_optimal_bound

pytest.importorskip("ruckig")

ROBOT = erg.panda()
CFG = erg.Config()
Q_START = np.array(benchmark.Q_START)


def assert_no_violation(run) -> None:
    assert not run.violated, f"hard limits exceeded: {run.violated} ({run.worst}, range margin {run.range_margin:.4f} rad, "\
        f"distances {run.min_distance:.4f} / {run.min_self_distance:.4f} m)"


def _sphere_scene(center, radius):
    scene = erg.Scene()
    scene.add_sphere(center, radius)
    return scene


def _turned_target():
    """The start pose turned 0.4 rad about the base: the target, its hand position and
    the horizontal direction out from the base through the hand."""
    q_r = Q_START.copy()
    q_r[0] += 0.4
    ee = ROBOT.frame_placement(q_r)[:3, 3]
    return q_r, ee, np.array([ee[0], ee[1], 0.0]) / np.hypot(ee[0], ee[1])


def test_the_benchmark_start_pose_is_returned_to_exactly():
    """The §8 start pose is 89 mm from a sphere, inside its 0.15 m influence margin: with the
    class margins q_v stopped short of it; now it lands on it bit for bit, and the arm (no
    payload mismatch) comes to rest on it."""
    scene, _ = scenes.benchmark_scene()
    assert ROBOT.min_distance(Q_START, scene) < CFG.obstacles.zeta
    gov = erg.Governor(ROBOT, scene, CFG)
    start = Q_START + np.array([-0.3, -0.2, 0.2, -0.3, -0.2, 0.2, -0.3])
    run = run_to_target(gov, Plant.panda(), start, Q_START, duration=4.0, hold=0.5)
    assert run.landed is not None and gov.info["at_target"]
    np.testing.assert_array_equal(gov.q_v, Q_START)
    assert run.time is not None and run.final_error < 1e-3
    assert gov.info["target_admissible"] and not gov.info["stalled"]
    assert_no_violation(run)


def test_targets_a_centimetre_from_obstacles_are_reached_exactly():
    """Targets 2–3 cm from a sphere placed beside the hand (δ = 1 cm, ζ = 15 cm) are
    reached exactly from a start on the sphere's far side or beside it."""
    gov_targets = []
    for offset, clearance in (((0.0, 0.0, 0.0), 0.02), ((0.0, 0.0, 0.0), 0.03)):
        q_r, ee, radial = _turned_target()
        # the sphere beside the hand, on the side away from the base
        scene = erg.Scene()
        sid = scene.add_sphere(ee + radial * 0.3, 0.1)
        d = ROBOT.min_distance(q_r, scene)
        scene.update(sid, radius=0.1 + d - clearance)
        assert abs(ROBOT.min_distance(q_r, scene) - clearance) < 1e-9
        gov_targets.append((scene, q_r))
    for scene, q_r in gov_targets:
        gov = erg.Governor(ROBOT, scene, CFG)
        run = run_to_target(gov, Plant.panda(), Q_START, q_r, duration=3.0, hold=0.3)
        assert gov.info["at_target"], np.abs(gov.q_v - q_r).max()
        np.testing.assert_array_equal(gov.q_v, q_r)
        assert run.time is not None
        assert_no_violation(run)


def test_an_inadmissible_target_settles_at_an_admissible_approximation():
    """A target whose hand is inside a sphere: q_v settles next to it, never below the
    static margin δ at q_v (1 mm of slack for the discrete steps), and is not stalled
    (the target is not admissible: nothing for a planner to do)."""
    q_r = Q_START.copy()
    q_r[0] += 1.0
    scene = _sphere_scene(ROBOT.frame_placement(q_r)[:3, 3], 0.08)
    gov = erg.Governor(ROBOT, scene, CFG)
    plant = Plant.panda()
    plant.reset(Q_START)
    gov.reset(Q_START)
    gov.set_target(q_r)
    assert not gov.field.target_admissible
    history, lowest = [], math.inf
    for k in range(3000):
        q, dq = plant.measure()
        gov.step(q, dq, 1e-3)
        plant.step(gov.torque(q, dq))
        if k % 10 == 0:
            lowest = min(lowest, ROBOT.min_distance(gov.q_v, scene))
            q_true, _ = plant.state
            assert ROBOT.min_distance(q_true, scene) >= 0.0
        if k % 100 == 0:
            history.append(gov.q_v)
    info = gov.info
    assert not info["at_target"] and not info["target_admissible"] and not info["stalled"]
    assert np.abs(history[-1] - history[-6]).max() < 5e-3  # settled over the last 0.5 s
    assert lowest >= CFG.obstacles.delta - 1e-3, lowest
    assert ROBOT.min_distance(gov.q_v, scene) <= CFG.obstacles.zeta  # near the obstacle


def test_free_space_targets_within_the_ratio_bound():
    """Three seeded random free-space targets on the nominal plant (deterministic): time-to-
    target at most 2.4 × the time-optimal rest-to-rest bound (ruckig, the Panda's joint
    limits) in the median and 3.0 × for each (benches/responsiveness.py has the 12-target
    table)."""
    gov = erg.Governor(ROBOT, None, CFG)
    plant = Plant.panda()
    ratios = []
    for q_r in random_targets(ROBOT, 3, 5, lambda q: ROBOT.min_self_distance(q) > 0.02):
        bound = time_optimal_bound(Q_START, q_r, ROBOT.dq_max)
        run = run_to_target(gov, plant, Q_START, q_r, duration=3.0 * bound + 0.1, hold=0.1)
        assert run.time is not None, (run.final_error, bound)
        assert_no_violation(run)
        ratios.append(run.time / bound)
    assert max(ratios) <= 3.0 and np.median(ratios) <= 2.4, ratios  # measured: 2.77, 1.73, 2.26


HAND = ("panda_hand", "panda_leftfinger", "panda_rightfinger")


def test_pose_targets_near_walls_and_posts_land_within_a_millimetre():
    """Poses with the hand 2–6 cm from a wall or a post of the benchmark scene (inside their
    influence margin, the person's included), set by ``set_target_pose`` from a start up to 0.2 rad away: where the
    IK solution is admissible (all but at most one of the poses tried), q_v lands on it
    exactly and the plant's hand ends within 1 mm and 0.01 rad of the pose."""
    scene, _ = scenes.benchmark_scene()
    walls_posts = [o["id"] for o in scene.obstacles() if o["kind"] == "cylinder"
                   or (o["kind"] == "wall" and o["normal"][2] == 0.0)]
    rng = np.random.default_rng(21)
    gov = erg.Governor(ROBOT, scene, CFG)
    plant = Plant.panda()
    landed = skipped = 0
    for q in random_targets(ROBOT, 3000, 8, lambda q: True):
        pairs = ROBOT.distances(q, scene)
        hand = np.isin(pairs["link"], HAND) & np.isin(pairs["other"], walls_posts) & (pairs["kind"] == 0)
        if pairs["distance"].min() < 0.02 or ROBOT.min_self_distance(q) < 0.02 or not (pairs["distance"][hand] < 0.06).any():
            continue
        start = q + rng.uniform(-0.2, 0.2, 7)
        if ROBOT.min_distance(start, scene) < 0.02 or ROBOT.min_self_distance(start) < 0.02 \
                or np.any(start < ROBOT.q_min + 0.05) or np.any(start > ROBOT.q_max - 0.05):
            continue
        pose = ROBOT.frame_placement(q)
        gov.reset(start)
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # an unreachable pose warns: fail on it
            gov.set_target_pose(pose)
        if not gov.field.target_admissible:
            skipped += 1
            continue
        assert ROBOT.min_distance(gov.q_r, scene) < CFG.obstacles.zeta
        run = run_to_target(gov, plant, start, pose=pose, duration=4.0, hold=2.0)
        info = gov.info
        assert info["at_target"], (np.abs(gov.q_v - gov.q_r).max(), info["delta"], info["limiting_class"],
                                   info["stalled"], info["rho_parts"], run.landed)
        q_end, _ = plant.state
        X = ROBOT.frame_placement(q_end)
        assert np.linalg.norm(X[:3, 3] - pose[:3, 3]) <= 1e-3
        cos = (np.trace(X[:3, :3].T @ pose[:3, :3]) - 1.0) / 2.0
        assert math.acos(min(max(cos, -1.0), 1.0)) <= 0.01
        assert_no_violation(run)
        landed += 1
        if landed == 3:
            break
    assert landed == 3 and skipped <= 1, (landed, skipped)


def test_a_declared_payload_is_reached_exactly():
    """1 kg on the hand. Undeclared, PD+g settles off the target by K_P⁻¹ J_pᵀ m g (more
    than 0.005 rad on some joint); declared with ``set_payload``, the arm rests on it."""
    q_r = Q_START + np.array([0.3, 0.3, 0.0, 0.3, 0.0, 0.0, 0.0])
    com = (0.0, 0.0, 0.05)
    plant = Plant.panda(payload_mass=1.0, payload_com=com)
    gov = erg.Governor(ROBOT, None, CFG)
    offsets = []
    for declared in (False, True):
        if declared:
            gov.set_payload(1.0, com)
        run = run_to_target(gov, plant, Q_START, q_r, duration=5.0, hold=3.0)
        assert gov.info["at_target"]
        assert_no_violation(run)
        offsets.append(run.final_error)
    undeclared, declared = offsets
    gravity = ROBOT.with_payload(1.0, np.array(com)).gravity(q_r) - ROBOT.gravity(q_r)
    assert undeclared > 0.005
    assert undeclared == pytest.approx(np.abs(gravity / CFG.gains.kp).max(), rel=0.1)
    assert declared < 1e-4 < ARRIVED_POSITION
    gov.set_payload(0.0)
    assert gov.robot is ROBOT


def test_set_payload_refuses_bad_input_and_keeps_the_model():
    gov = erg.Governor(ROBOT, None, CFG)
    gov.reset(Q_START)
    for bad in ((-1.0, (0, 0, 0)), (math.nan, (0, 0, 0)), (1.0, (0, 0)), (1.0, (0, math.nan, 0))):
        with pytest.raises(ValueError):
            gov.set_payload(*bad)
        assert gov.robot is ROBOT


def test_stalled_when_q_v_is_stuck_short_of_an_admissible_target():
    """``info["stalled"]``: q_v still for 0.5 s short of an admissible target (here Δ is held
    at 0 by a stand-in DSM); never at the target, never for an inadmissible target."""
    gov = erg.Governor(ROBOT, None, CFG)
    gov.reset(Q_START)
    gov.set_target(Q_START + 0.3)
    info = {"classes": {"torque": 0.0}, "limiting_class": "terminal", "limiting_sample": 0, "limiting_pair": None,
            "compute_time": 1e-6}

    class Halted:
        def evaluate_with_field(self, field, q, dq, q_v, q_r):
            return field.evaluate(q_v, q_r), 0.0

    Halted.info = info
    gov.dsm = Halted()
    flags = []
    for _ in range(600):
        gov.step(Q_START, np.zeros(7), 1e-3)
        flags.append(gov.info["stalled"])
    assert not any(flags[:490]) and all(flags[510:])
    gov.set_target(Q_START)  # at the target: not stalled
    for _ in range(600):
        gov.step(Q_START, np.zeros(7), 1e-3)
    assert gov.info["at_target"] and not gov.info["stalled"]
    q_bad = Q_START.copy()
    q_bad[3] = ROBOT.q_max[3] + 0.2
    gov.set_target(q_bad)
    for _ in range(600):
        gov.step(Q_START, np.zeros(7), 1e-3)
    assert not gov.info["target_admissible"] and not gov.info["stalled"]


def test_a_target_beside_a_person_is_reached_exactly():
    """A person stands 12–20 cm from the hand's target (inside [humans] ζ = 0.3 m, beyond
    δ = 5 cm): the target is admissible and q_v lands on it bit for bit, the plant coming
    to rest there, with every hard limit kept. A person within δ of the target holds their
    margin: q_v settles at least δ from them and does not land."""
    q_r, ee, radial = _turned_target()
    base = erg.Human.from_benchmark().keypoints
    base = base - base.mean(axis=0)

    def scene_at(gap):
        # The person's centre on the line out from the hand; moved until the hand's
        # clearance at q_r is `gap` (the distance is affine in the shift along the normal).
        shift = 0.6
        for _ in range(6):
            scene = erg.Scene()
            scene.add_human(erg.Human(base + ee + radial * shift))
            d = min_human_distance(ROBOT, q_r, scene)
            shift -= d - gap
        assert abs(d - gap) < 1e-6, d
        return scene

    for gap in (0.12, 0.2):
        scene = scene_at(gap)
        gov = erg.Governor(ROBOT, scene, CFG)
        run = run_to_target(gov, Plant.panda(), Q_START, q_r, duration=4.0, hold=0.3)
        assert gov.field.target_admissible and gov.info["at_target"], (gap, np.abs(gov.q_v - q_r).max())
        np.testing.assert_array_equal(gov.q_v, q_r)
        assert run.time is not None and run.final_error < 1e-2
        assert_no_violation(run)
    scene = scene_at(0.6 * CFG.humans.delta)
    gov = erg.Governor(ROBOT, scene, CFG)
    start = Q_START - np.array([0.4, 0, 0, 0, 0, 0, 0])  # the start pose itself is within δ here
    assert min_human_distance(ROBOT, start, scene) > 2 * CFG.humans.delta
    run = run_to_target(gov, Plant.panda(), start, q_r, duration=3.0, hold=0.3)
    assert not gov.info["at_target"] and gov.info["rho_parts"]["repulsion"].any()
    assert min_human_distance(ROBOT, gov.q_v, scene) >= CFG.humans.delta - 1e-3
    assert_no_violation(run)


def test_straight_path_bound_is_the_time_optimal_profile_along_the_line():
    """With one joint moving and the Cartesian limits out of reach, the straight-path bound
    is the joint's own time-optimal trapezoid, which ruckig (jerk unlimited: an independent
    solver) also finds; with several joints it is never below ruckig's synchronised bound,
    nor below the same bound with accelerations unlimited; the Cartesian limits only raise it."""
    from erg.responsiveness import PANDA_ACCELERATION, straight_path_bound

    rng = np.random.default_rng(4)
    unlimited_jerk = [1e12] * 7
    for joint in (0, 1, 3):
        q0 = Q_START.copy()
        q1 = q0.copy()
        q1[joint] += rng.uniform(0.2, 1.0)
        free = straight_path_bound(ROBOT, q0, q1, v_max=math.inf, omega_max=math.inf, samples=2000)
        assert free == pytest.approx(time_optimal_bound(q0, q1, ROBOT.dq_max, PANDA_ACCELERATION, unlimited_jerk), rel=1e-3)
    for _ in range(5):
        q0, q1 = (np.clip(Q_START + rng.normal(0.0, 0.6, 7), ROBOT.q_min, ROBOT.q_max) for _ in range(2))
        free = straight_path_bound(ROBOT, q0, q1, v_max=math.inf, omega_max=math.inf)
        limited = straight_path_bound(ROBOT, q0, q1)
        assert free >= time_optimal_bound(q0, q1, ROBOT.dq_max, PANDA_ACCELERATION, unlimited_jerk) * (1 - 1e-3)
        assert free >= straight_path_bound(ROBOT, q0, q1, v_max=math.inf, omega_max=math.inf, ddq_max=None)
        assert limited >= free * (1 - 1e-9)
    assert straight_path_bound(ROBOT, Q_START, Q_START) == 0.0
