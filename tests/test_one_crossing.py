"""The governor's one call into the core per tick (``DynamicSafetyMargin.evaluate_with_field``)
equals the separate calls it replaces, bit for bit: the navigation field
(``NavigationField.evaluate``), the DSM (``DynamicSafetyMargin.evaluate``, which computes its
own distances at q_v for the automatic energy threshold) and ``robot.gravity(q)``; on random
states, in both prediction modes, in the benchmark scene, in free space and with a person
near the arm."""

from __future__ import annotations

import numpy as np
import pytest

import erg
from erg import scenes
from erg.navigation import NavigationField

ROBOT = erg.panda()
NQ = ROBOT.nq
LO, HI = ROBOT.q_min + 0.06, ROBOT.q_max - 0.06  # clear of joint_position.delta


def with_person():
    scene = scenes.benchmark_scene()[0]
    scene.add_human(erg.Human(erg.Human.from_benchmark().keypoints + (-0.4, 0.0, -0.3)))
    return scene


SCENES = {"benchmark": lambda: scenes.benchmark_scene()[0], "free": lambda: None, "person": with_person}
MODES = {"fast": {"mode": "fast"}, "exact": {"mode": "exact"}}


def states(rng, n):
    """(q, dq, q_v, q_r): q around the benchmark's start (every third one anywhere in
    range), q_v near it, q_r anywhere."""
    for k in range(n):
        q = rng.uniform(LO, HI) if k % 3 == 0 else np.clip(erg.benchmark.Q_START + rng.normal(0.0, 0.15, NQ), LO, HI)
        dq = rng.normal(0.0, 0.05, NQ)
        q_v = np.clip(q + rng.normal(0.0, 0.03, NQ), LO, HI)
        yield q, dq, q_v, rng.uniform(LO, HI)


def assert_same_report(got, ref):
    assert got.keys() == ref.keys()
    for key in ref:
        if key != "compute_time":
            assert got[key] == ref[key], key


@pytest.mark.parametrize("scene_name", sorted(SCENES))
@pytest.mark.parametrize("mode", sorted(MODES))
def test_one_call_equals_the_separate_calls(scene_name, mode):
    scene = SCENES[scene_name]()
    cfg = erg.Config(prediction=MODES[mode])
    dsm, field = erg.DynamicSafetyMargin(ROBOT, scene, cfg), NavigationField(ROBOT, scene, cfg)
    rng = np.random.default_rng(sorted(SCENES).index(scene_name) * 10 + sorted(MODES).index(mode))
    by_distance = moving = 0
    for q, dq, q_v, q_r in states(rng, 40):
        nf, delta = dsm.evaluate_with_field(field, q, dq, q_v, q_r)
        report, gravity = dsm.info, dsm.gravity(q)
        ref_nf = field.evaluate(q_v, q_r)
        assert delta == dsm.evaluate(q, dq, q_v)
        assert_same_report(report, dsm.info)
        for name, value in vars(ref_nf).items():
            np.testing.assert_array_equal(getattr(nf, name), value, err_msg=name)
        np.testing.assert_array_equal(gravity, ROBOT.gravity(q))
        # The automatic E_max below its joint-range term: a distance at q_v set it.
        d = np.minimum(q_v - ROBOT.q_min, ROBOT.q_max - q_v) - cfg.joint_position.delta
        by_distance += report["energy_max"] < (0.5 * cfg.gains.kp * d**2).min()
        moving += delta > 0.0
    assert by_distance > 5 or scene is None
    assert moving > 0


def test_gravity_is_the_steps_only_at_its_q():
    scene = scenes.benchmark_scene()[0]
    dsm, field = erg.DynamicSafetyMargin(ROBOT, scene), NavigationField(ROBOT, scene, erg.Config())
    q, dq, q_v, q_r = next(states(np.random.default_rng(3), 1))
    dsm.evaluate_with_field(field, q, dq, q_v, q_r)
    kept = dsm.gravity(q.copy())
    assert kept is dsm.gravity(q) and not kept.flags.writeable
    other = q + 1e-3
    np.testing.assert_array_equal(dsm.gravity(other), ROBOT.gravity(other))
    q[0] += 1e-3  # the caller's array changed in place: the copy taken is what counts
    np.testing.assert_array_equal(dsm.gravity(q), ROBOT.gravity(q))


def test_new_targets_and_scene_changes_take_the_margins_again():
    scene = scenes.benchmark_scene()[0]
    dsm, field = erg.DynamicSafetyMargin(ROBOT, scene), NavigationField(ROBOT, scene, erg.Config())
    rng = np.random.default_rng(5)
    q, dq, q_v, _ = next(states(rng, 1))
    for q_r in rng.uniform(LO, HI, (2, NQ)):
        nf, _ = dsm.evaluate_with_field(field, q, dq, q_v, q_r)
        np.testing.assert_array_equal(nf.rho, field.evaluate(q_v, q_r).rho)
    sid = scene.add_sphere(ROBOT.frame_placement(q_v)[:3, 3] + 0.05, 0.03)
    nf, _ = dsm.evaluate_with_field(field, q, dq, q_v, q_r)
    assert nf.min_distance < 0.1
    report = dsm.info
    assert dsm.evaluate(q, dq, q_v) == report["delta"]
    assert_same_report(report, dsm.info)
    scene.remove(sid)
    nf, _ = dsm.evaluate_with_field(field, q, dq, q_v, q_r)
    assert nf.min_distance == field.evaluate(q_v, q_r).min_distance


def test_a_field_of_another_scene_or_robot_is_refused():
    scene = scenes.benchmark_scene()[0]
    dsm = erg.DynamicSafetyMargin(ROBOT, scene)
    q = np.array(erg.benchmark.Q_START)
    with pytest.raises(ValueError, match="scene"):
        dsm.evaluate_with_field(NavigationField(ROBOT, scenes.benchmark_scene()[0]), q, q * 0, q, q)
    other = erg.panda()
    with pytest.raises(ValueError, match="another robot"):
        dsm.evaluate_with_field(NavigationField(other, scene), q, q * 0, q, q)
    with pytest.raises(ValueError, match="dq"):
        dsm.evaluate_with_field(NavigationField(ROBOT, scene), q, np.zeros(6), q, q)
