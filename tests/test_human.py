"""People (docs/method.md §10): erg.Human on key points, scene.add_human / update_human /
remove, bad key points, and the human-pass / human-approach scenarios closed loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

import erg
import scenario_runs
from erg import benchmark, scenarios, scenes
from erg.human import DEFAULT_RADII, KEYPOINTS, LEG_KEYPOINTS, REST_SPEED, Human, parse_humans

# The pair class code of self-collision pairs (robot.distances()["kind"]).
SELF = erg._core.PAIR_CLASSES.index("self_collision")

Q = np.array(benchmark.Q_START)


@pytest.fixture(scope="module")
def robot():
    return erg.panda()


def _shape_params(o: dict) -> tuple:
    keys = ("center", "radius") if o["kind"] == "sphere" else ("p0", "p1", "radius")
    return (o["kind"],) + tuple(tuple(np.atleast_1d(o[k]).tolist()) for k in keys)


def _limbs(scene, person):
    by_id = {o["id"]: o for o in scene.obstacles()}
    return [by_id[i] for i in scene.human_shapes(person)]


# -- the body ----------------------------------------------------------------------------------

def test_from_benchmark_is_the_benchmark_person_exactly():
    scene = erg.Scene()
    person = scene.add_human(Human.from_benchmark())
    limbs = _limbs(scene, person)
    assert [_shape_params(o) for o in limbs] == [_shape_params(o) for o in benchmark.HUMAN]
    assert all(o["group"] == "humans" and o["body"] == person for o in limbs)
    assert scene.human_ids == [person] and person in scene and len(scene) == 8


def test_benchmark_scene_puts_its_person_in_the_human_group():
    scene, ids = scenes.benchmark_scene()
    (person,) = scene.human_ids
    assert ids[-8:] == scene.human_shapes(person)
    groups = {o["id"]: o["group"] for o in scene.obstacles()}
    assert [groups[i] for i in ids] == [o["group"] for o in benchmark.OBSTACLES]


def test_layout_legs_and_radii():
    h = Human.from_benchmark()
    assert h.keypoint_names == KEYPOINTS and len(h.limbs) == 8
    legs = {n: p for n, p in zip(KEYPOINTS, h.keypoints)}
    for side, y in (("r", 0.1), ("l", -0.1)):
        legs |= {f"{side}_hip": (0.9, y, 0.95), f"{side}_knee": (0.9, y, 0.5), f"{side}_ankle": (0.9, y, 0.08)}
    w = Human(legs, legs=True, radii={"hand": 0.09})
    assert w.keypoint_names == KEYPOINTS + LEG_KEYPOINTS
    assert [limb.name for limb in w.limbs][-4:] == ["r_thigh", "l_thigh", "r_shin", "l_shin"]
    assert w.radii == {**DEFAULT_RADII, "hand": 0.09}
    scene = erg.Scene()
    shapes = _limbs(scene, scene.add_human(w))
    assert [o["radius"] for o in shapes if o["kind"] == "sphere"] == [0.12, 0.09, 0.09]
    with pytest.raises(ValueError, match="unknown body part 'tail'"):
        Human(h.keypoints, radii={"tail": 0.1})
    with pytest.raises(ValueError, match="'hand' must be a finite number > 0"):
        Human(h.keypoints, radii={"hand": -0.1})


# -- update_human: distances against a hand computation -----------------------------------------

def _point_segment(p, a, b) -> float:
    ab = b - a
    s = np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + s * ab)))


def _robot_capsules(robot, q):
    """World end points and radius of each robot collision capsule at q."""
    out = []
    for s in robot.shapes:
        T = robot.frame_placement(q, s["frame"])
        out.append((T[:3, :3] @ s["p0"] + T[:3, 3], T[:3, :3] @ s["p1"] + T[:3, 3], s["radius"]))
    return out


def _pair_distances(robot, q, scene, obstacle):
    d = robot.distances(q, scene)
    rows = (d["kind"] != SELF) & (d["other"] == obstacle)
    return dict(zip(d["shape"][rows].tolist(), d["distance"][rows]))


def test_update_human_moves_the_limbs_as_computed_by_hand(robot):
    scene = erg.Scene()
    human = Human.from_benchmark()
    person = scene.add_human(human)
    static = scene.add_sphere((-0.4, 0.0, 0.3), 0.1)
    names = human.keypoint_names
    head, r_hand, r_forearm = (scene.human_shapes(person)[k] for k in (0, 6, 4))
    before_static = _pair_distances(robot, Q, scene, static)

    # The person steps 0.35 m towards the robot and raises the right hand.
    pose = human.keypoints + (-0.35, 0.0, 0.0)
    pose[names.index("r_hand")] = (0.45, 0.25, 0.7)
    pose[names.index("r_wrist")] = (0.5, 0.28, 0.75)
    scene.update_human(person, pose)
    capsules = _robot_capsules(robot, Q)
    hand = _pair_distances(robot, Q, scene, r_hand)
    for k, (a, b, r) in enumerate(capsules):
        if k in hand:  # sphere – capsule: point–segment distance minus both radii
            assert hand[k] == pytest.approx(_point_segment(pose[names.index("r_hand")], a, b) - r - 0.07, abs=1e-9)
    head_d = _pair_distances(robot, Q, scene, head)
    for k, (a, b, r) in enumerate(capsules):
        if k in head_d:
            assert head_d[k] == pytest.approx(_point_segment(pose[0], a, b) - r - 0.12, abs=1e-9)
    # capsule – capsule: the forearm sampled finely, each sample a point–segment distance
    forearm = _pair_distances(robot, Q, scene, r_forearm)
    e, w = pose[names.index("r_elbow")], pose[names.index("r_wrist")]
    samples = e + np.linspace(0.0, 1.0, 20001)[:, None] * (w - e)
    for k, (a, b, r) in enumerate(capsules):
        if k in forearm:
            by_hand = min(_point_segment(p, a, b) for p in samples[::50]) - r - 0.05
            assert forearm[k] == pytest.approx(by_hand, abs=2e-4)
    assert min(hand.values()) < 0.25  # the raised hand is near the arm: a meaningful check
    # the other obstacles are untouched
    assert _pair_distances(robot, Q, scene, static) == before_static


def test_update_human_allocates_no_new_layout_and_remove_takes_the_body(robot):
    scene = erg.Scene()
    person = scene.add_human(Human.from_benchmark())
    limbs = scene.human_shapes(person)
    ids = scene.ids
    scene.update_human(person, Human.from_benchmark().keypoints + (0.0, 0.1, 0.0))
    assert scene.ids == ids and scene.human_shapes(person) == limbs
    with pytest.raises(ValueError, match="is a limb of body"):
        scene.remove(limbs[3])
    wall = scene.add_wall((0, 0, 1), 2.0)
    scene.remove(person)
    assert scene.ids == [wall] and scene.human_ids == [] and person not in scene
    with pytest.raises(ValueError, match="unknown body id"):
        scene.update_human(person, Human.from_benchmark().keypoints)


# -- bad key points ------------------------------------------------------------------------------

def _bad_arrays():
    good = Human.from_benchmark().keypoints
    nan = good.copy()
    nan[KEYPOINTS.index("l_elbow"), 2] = math.nan
    inf = good.copy()
    inf[0, 0] = math.inf
    folded = good.copy()
    folded[KEYPOINTS.index("r_wrist")] = folded[KEYPOINTS.index("r_elbow")]
    return [
        (nan, "'l_elbow' is missing or not finite"),
        (inf, "'head' is missing or not finite"),
        (good[:10], r"shape \(11, 3\)"),
        (np.vstack((good, good[:1])), r"shape \(11, 3\)"),
        (good.ravel(), r"shape \(11, 3\)"),
        (folded, "'r_elbow' and 'r_wrist' coincide"),
        ("head", "array of numbers"),
    ]


@pytest.mark.parametrize("keypoints, message", _bad_arrays())
def test_bad_keypoints_raise_and_keep_the_previous_pose(robot, keypoints, message):
    scene = erg.Scene()
    person = scene.add_human(Human.from_benchmark())
    moved = Human.from_benchmark().keypoints + (-0.2, 0.0, 0.0)
    scene.update_human(person, moved)
    before = [_shape_params(o) for o in scene.obstacles()]
    d_before = robot.distances(Q, scene)["distance"]
    with pytest.raises(ValueError, match=message):
        scene.update_human(person, keypoints)
    assert [_shape_params(o) for o in scene.obstacles()] == before
    np.testing.assert_array_equal(robot.distances(Q, scene)["distance"], d_before)


def test_bad_named_keypoints_and_bad_bodies():
    h = Human.from_benchmark()
    named = dict(zip(KEYPOINTS, h.keypoints))
    missing = {k: v for k, v in named.items() if k != "r_wrist"}
    with pytest.raises(ValueError, match="key point 'r_wrist' is missing"):
        h.keypoint_array(missing)
    with pytest.raises(ValueError, match="unknown key point 'nose'"):
        h.keypoint_array({**named, "nose": (0, 0, 0)})
    np.testing.assert_array_equal(h.keypoint_array(named), h.keypoints)
    # add_human checks the pose too, and a failed add leaves the scene as it was
    scene = erg.Scene()
    scene.add_sphere((0, 0, 2), 0.1)
    bad = h.keypoints.copy()
    bad[3] = math.nan
    with pytest.raises(ValueError, match="'r_shoulder' is missing or not finite"):
        scene.add_human(Human(bad))
    with pytest.raises(ValueError, match="speed"):
        scene.add_human(h, speed=-1.0)
    assert len(scene) == 1 and scene.human_ids == []


# -- scenarios ---------------------------------------------------------------------------------

def _run(name: str, approach_speed: float | None = None):
    return scenario_runs.run(name, approach_speed)


def _halted_long(run) -> list[dict]:
    return [h for h in run.metrics["halts"]["halts"] if (h["end"] or run.log["t"][-1]) - h["start"] > 0.2]


def _zero_delta_stretches(log) -> list[tuple[float, float | None]]:
    """(start, end) of every stretch of Δ = 0, read off the log itself (end None: to the
    end of the run)."""
    zero = np.concatenate(([False], log["delta"] <= 0.0, [False]))
    edges = np.flatnonzero(zero[1:] != zero[:-1])
    t = log["t"]
    return [(float(t[a]), float(t[b]) if b < t.size else None) for a, b in zip(edges[::2], edges[1::2])]


def _assert_rests_in_the_reported_time(run):
    """The halts reported are the log's stretches of Δ = 0; in every long one the arm is
    at rest (every |q̇_i| < REST_SPEED, until Δ > 0 again) from the reported time to rest
    on, and that is within 1.5× (model mismatch: 5 % heavier links, an unmodelled
    payload, friction, delay) of the controller model's prediction."""
    log = run.log
    stretches = _zero_delta_stretches(log)
    assert run.metrics["halts"]["count"] == len(stretches)
    listed = [(a, b) for a, b in stretches if (b if b is not None else log["t"][-1]) - a >= 0.01]
    assert [(h["start"], h["end"]) for h in run.metrics["halts"]["halts"]] == listed
    speed = np.abs(log["dq"]).max(axis=1)
    for h in _halted_long(run):
        assert h["time_to_rest"] is not None, h
        assert h["time_to_rest"] <= 1.5 * h["predicted_time_to_rest"] + 0.05, h
        end = h["end"] if h["end"] is not None else np.inf
        still = (log["t"] >= h["start"] + h["time_to_rest"] - 1e-9) & (log["t"] < end - 1e-9)
        assert still.any() and np.all(speed[still] < REST_SPEED)
        # and not already at rest a moment before the reported time (unless at once)
        if h["time_to_rest"] > 0.0:
            before = int(round((h["start"] + h["time_to_rest"]) / 1e-3)) - 1
            assert speed[before] >= REST_SPEED or h["time_to_rest"] < 2e-3


def _assert_monitor_sees_no_contact(name, approach_speed=None):
    """coal on the plant's true state, every tick: no person, obstacle or self contact,
    no limit exceeded; and the person was in the monitored scene."""
    rep = scenario_runs.report(name, approach_speed)
    rep.assert_safe(name)
    assert math.isfinite(rep.min_human) and rep.min_human > 0.0
    return rep


@pytest.mark.slow
def test_human_pass_waits_never_touches_and_reaches_after_the_person_left():
    run = _run("human-pass")
    m, log = run.metrics, run.log
    assert m["violations"] == 0, {k: c for k, c in m["classes"].items() if c["violations"]}
    assert m["classes"]["humans"]["worst_margin"] > 0.0
    rep = _assert_monitor_sees_no_contact("human-pass")
    # waits: Δ = 0 from before the target is set (1.5 s) until the person has passed
    # (README: from 0.93 s to 3.00 s, the arm already still)
    (halt,) = _halted_long(run)
    person = run.scenario.humans[0]
    assert halt["start"] < 1.5 < halt["end"]
    assert halt["start"] == pytest.approx(0.93, abs=0.01) and halt["end"] == pytest.approx(3.00, abs=0.01)
    # the person is still within reach when the halt starts and out of it when it ends
    assert log["min_human_distance"][int(round(halt["end"] * 1000))] > 0.8
    target = m["target"]
    assert target["met"] and target["reached_time"] > halt["end"]
    # progress: the arm did move to its target in their path once they had gone
    assert np.abs(log["q"][-1] - run.scenario.references[1].q).max() <= run.scenario.expect.tolerance
    # at the end the person has left (4 s: at y = +2 m)
    assert person.keypoints_at(log["t"][-1])[0, 1] == pytest.approx(2.0)
    _assert_rests_in_the_reported_time(run)
    assert rep.min_human <= m["classes"]["humans"]["worst_margin"] + 1e-6


@pytest.mark.slow
def test_human_approach_with_the_speed_bound_keeps_clear_and_rests():
    run = _run("human-approach")
    m = run.metrics
    assert run.scenario.config.humans.approach_speed == 1.6
    assert m["violations"] == 0, {k: c for k, c in m["classes"].items() if c["violations"]}
    assert m["classes"]["humans"]["worst_margin"] >= 0.0
    _assert_monitor_sees_no_contact("human-approach")
    halts = _halted_long(run)
    assert halts, "the person must bring the arm to a halt"
    # README: Δ = 0 at 0.94 s; at rest 0.90 s later (predicted 1.43 s); resumes at 5.56 s
    h = halts[0]
    assert h["start"] == pytest.approx(0.942, abs=0.01) and h["end"] == pytest.approx(5.559, abs=0.01)
    assert h["time_to_rest"] == pytest.approx(0.903, abs=0.01)
    assert h["predicted_time_to_rest"] == pytest.approx(1.428, abs=0.01)
    _assert_rests_in_the_reported_time(run)
    assert m["target"]["met"]


@pytest.mark.slow
def test_human_approach_without_the_speed_bound_reports(record_property):
    run = _run("human-approach", 0.0)
    m = run.metrics
    numbers = {
        "min_human_distance": m["classes"]["humans"]["worst_margin"],
        "at": m["classes"]["humans"]["worst_time"],
        "halts": m["halts"]["count"],
        "max_time_to_rest": m["halts"]["max_time_to_rest"],
        "violations": m["violations"],
    }
    record_property("human_approach_without_bound", numbers)
    print("human-approach, approach_speed = 0:", numbers)
    # the arm keeps working beside the person (Δ = 0 only for moments, no halt over
    # 0.2 s), 0.133 m from them at the closest, and reaches its target
    assert numbers["violations"] == 0 and not _halted_long(run)
    assert np.mean(run.log["delta"] > 0.0) > 0.95
    assert numbers["min_human_distance"] == pytest.approx(0.133, abs=1.5e-3)
    assert m["target"]["met"]
    _assert_monitor_sees_no_contact("human-approach", 0.0)
    _assert_rests_in_the_reported_time(run)
    # the seed's static assumption lets the arm work closer to the person than the bound
    assert numbers["min_human_distance"] < _run("human-approach").metrics["classes"]["humans"]["worst_margin"]


# -- scenario files ------------------------------------------------------------------------------

_ENTRY = {"keypoints": "benchmark", "motion": [{"time": 0.0}, {"time": 1.0, "offset": [-0.3, 0, 0]}]}


def test_parse_humans_interpolates_the_key_points():
    (p,) = parse_humans([_ENTRY])
    base = Human.from_benchmark().keypoints
    np.testing.assert_allclose(p.keypoints_at(0.5), base + (-0.15, 0, 0))
    np.testing.assert_allclose(p.keypoints_at(7.0), base + (-0.3, 0, 0))
    (q,) = parse_humans([{**_ENTRY, "motion": [{"time": 0.0, "keypoints": {"r_hand": [0.5, 0.3, 1.0]}}]}])
    assert q.keypoints_at(3.0)[KEYPOINTS.index("r_hand")].tolist() == [0.5, 0.3, 1.0]


@pytest.mark.parametrize("entry, message", [
    ({"motion": [{"time": 0.0}]}, "missing the required key 'keypoints'"),
    ({**_ENTRY, "keypoints": "somebody"}, "keypoints must be \"benchmark\" or a table"),
    ({**_ENTRY, "motion": []}, "at least one waypoint"),
    ({**_ENTRY, "motion": [{"time": 1.0}, {"time": 0.5}]}, r"motion\[1\].time must be >"),
    ({**_ENTRY, "motion": [{"time": 0.0, "keypoints": {"nose": [0, 0, 1]}}]}, "unknown key 'nose'"),
    ({**_ENTRY, "motion": [{"time": 0.0, "keypoints": {"r_wrist": [0.85, 0.3, 1.2]}}]}, "coincide"),
    ({**_ENTRY, "legs": True}, "'r_hip' is missing"),
    ({**_ENTRY, "radii": {"hand": 0.0}}, "'hand' must be a finite number > 0"),
    ({**_ENTRY, "speed": -1.0}, "speed must be >= 0"),
])
def test_parse_humans_names_the_bad_field(entry, message):
    with pytest.raises(ValueError, match=message):
        parse_humans([entry])


def test_the_navigation_field_repels_people_with_the_humans_margins(robot):
    """A person 0.1–0.8 m from the arm: the limbs repel with [humans] ζ (0.8 m: active),
    not with [obstacles] ζ (0.8 m too, but then [humans] ζ = 0.06 m: inactive)."""
    from erg.navigation import NavigationField

    scene = erg.Scene()
    person = scene.add_human(Human(Human.from_benchmark().keypoints + (-0.2, 0.0, -0.4)))
    near = min(min(_pair_distances(robot, Q, scene, i).values()) for i in scene.human_shapes(person))
    assert 0.1 < near < 0.8
    # The class margins themselves (not the target's clearance, which would be used at q_r).
    fixed = {"target_relative": False}
    as_people = NavigationField(robot, scene, erg.Config(humans={"zeta": 0.8}, obstacles={"zeta": 0.1}, navigation=fixed))
    as_obstacles = NavigationField(robot, scene, erg.Config(humans={"zeta": 0.06}, obstacles={"zeta": 0.8}, navigation=fixed))
    assert as_people.evaluate(Q, Q).active_pairs > 0
    assert as_obstacles.evaluate(Q, Q).active_pairs == 0
