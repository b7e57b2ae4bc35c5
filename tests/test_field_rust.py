"""The navigation field in the Rust core equals its numpy reference (``evaluate(...,
reference=True)``) to 1e-12 on random states: in the benchmark scene, in free space, with a
person near the arm (targets beside them, and inside them: the held part), with targets
inside the influence margins (the target-relative margins), near joint limits, with and
without circulation and margin growth, and where the active constraints leave no tangent
space."""

from __future__ import annotations

import numpy as np
import pytest

import erg
from erg import scenes
from erg.navigation import NavigationField

ROBOT = erg.panda()
NQ = ROBOT.nq
PARTS = ("rho", "attraction", "joint_range", "repulsion", "circulation", "held")
# The benchmark person brought 0.4 m closer and 0.3 m lower, within reach of the arm.
NEAR_PERSON = (-0.4, 0.0, -0.3)


def benchmark():
    return scenes.benchmark_scene()[0]


def with_person():
    scene = benchmark()
    scene.add_human(erg.Human(erg.Human.from_benchmark().keypoints + NEAR_PERSON))
    return scene


SCENES = {"benchmark": benchmark, "free": lambda: None, "person": with_person}
CONFIGS = {
    "default": {},
    "no_circulation": {"circulation": 0.0},
    "strong_circulation": {"circulation": 2.0},
    "no_growth": {"margin_growth": 0.0},
    "fast_growth": {"margin_growth": 4.0},
    "class_margins": {"target_relative": False},
}


def states(rng, n):
    """(q_v, q_r) pairs: anywhere; near the target (inside its margins, within η of it,
    at it); near joint limits."""
    lo, hi = ROBOT.q_min, ROBOT.q_max
    for k in range(n):
        q_r = rng.uniform(lo, hi)
        kind = k % 5
        if kind == 0:
            q_v = rng.uniform(lo, hi)
        elif kind == 1:
            q_v = np.clip(q_r + rng.normal(0.0, rng.choice([0.02, 0.1, 0.3]), NQ), lo, hi)
        elif kind == 2:
            q_v = q_r + rng.normal(0.0, 3e-4, NQ) if k % 2 else q_r.copy()
        else:
            # Some joints within ζ_q of a limit (some beyond δ_q, some past the limit).
            q_v = rng.uniform(lo, hi)
            side = rng.integers(0, 3, NQ)
            depth = rng.uniform(-0.02, 0.35, NQ)
            q_v = np.where(side == 0, lo + depth, np.where(side == 1, hi - depth, q_v))
            if kind == 4:
                q_r = np.clip(q_v + rng.normal(0.0, 0.05, NQ), lo, hi)
        yield q_v, q_r


def assert_same(got, ref):
    for name in PARTS:
        g, r = getattr(got, name), getattr(ref, name)
        assert g.shape == r.shape == (NQ,)
        # Absolute 1e-12, relative where a repulsion deep inside δ is large.
        np.testing.assert_allclose(g, r, rtol=1e-12, atol=1e-12, err_msg=name)
    assert got.active_pairs == ref.active_pairs
    assert got.min_distance == ref.min_distance
    assert got.scale == pytest.approx(ref.scale, rel=1e-14, abs=0.0)


@pytest.mark.parametrize("scene_name", sorted(SCENES))
@pytest.mark.parametrize("config_name", sorted(CONFIGS))
def test_rust_field_equals_the_reference(scene_name, config_name):
    scene = SCENES[scene_name]()
    cfg = erg.Config(navigation=CONFIGS[config_name])
    field = NavigationField(ROBOT, scene, cfg)
    assert field._core is not None  # the core path is the default for a real robot
    rng = np.random.default_rng(sorted(SCENES).index(scene_name) * 100 + sorted(CONFIGS).index(config_name))
    seen = dict(active=0, circulating=0, no_tangent=0, held=0, reduced=0, joint=0, at_target=0)
    for q_v, q_r in states(rng, 150):
        got = field.evaluate(q_v, q_r)
        ref = field.evaluate(q_v, q_r, reference=True)
        assert_same(got, ref)
        seen["active"] += got.active_pairs > 0
        seen["circulating"] += bool(got.circulation.any())
        seen["held"] += bool(got.held.any())
        seen["joint"] += bool(got.joint_range.any())
        seen["at_target"] += bool(not got.attraction.any())
        if got.active_pairs >= NQ and not got.circulation.any() and got.attraction.any() and field.gain > 0:
            seen["no_tangent"] += 1  # N of full rank: the projector's degenerate case
        d = ROBOT.near_pairs(q_v, scene, np.full(3, np.inf))[1]
        seen["reduced"] += bool(((field._pair_zeta < field._pair_zeta_class) & (d < field._pair_zeta_class)).any())
    # Every branch was taken (so that an agreement is not a vacuous one).
    assert seen["active"] > 30 and seen["joint"] > 30 and seen["at_target"] > 5
    if field.gain > 0:
        assert seen["circulating"] > 3
        if scene is not None:
            assert seen["no_tangent"] > 0
    else:
        assert seen["circulating"] == 0
    if scene_name == "person":
        assert seen["held"] > 5
    if field.relative and scene is not None:
        assert seen["reduced"] > 10


def test_many_active_constraints_leave_no_tangent_space():
    """Deep in the benchmark scene's clutter with joints at their limits: at least nq active
    constraints of full rank, and the circulation is exactly 0 in both."""
    scene = benchmark()
    field = NavigationField(ROBOT, scene, erg.Config(navigation={"circulation": 1.0}))
    rng = np.random.default_rng(7)
    degenerate = 0
    for q_v, q_r in states(rng, 600):
        got, ref = field.evaluate(q_v, q_r), field.evaluate(q_v, q_r, reference=True)
        assert_same(got, ref)
        rows = got.active_pairs + int(np.count_nonzero(got.joint_range))
        if rows >= NQ and got.attraction.any() and not ref.circulation.any():
            assert not got.circulation.any()
            degenerate += 1
    assert degenerate >= 10


def test_the_rust_path_takes_new_targets_and_scene_changes():
    """A new target, an obstacle added next to the arm and one removed: the margins are
    taken again and the core still equals the reference."""
    scene = benchmark()
    field = NavigationField(ROBOT, scene, erg.Config())
    rng = np.random.default_rng(11)
    q_v = rng.uniform(ROBOT.q_min, ROBOT.q_max)
    for q_r in rng.uniform(ROBOT.q_min, ROBOT.q_max, (3, NQ)):
        assert_same(field.evaluate(q_v, q_r), field.evaluate(q_v, q_r, reference=True))
    ee = ROBOT.frame_placement(q_v)[:3, 3]
    sid = scene.add_sphere(ee + 0.05, 0.03)
    got = field.evaluate(q_v, q_r)
    assert got.min_distance < 0.1
    assert_same(got, field.evaluate(q_v, q_r, reference=True))
    scene.remove(sid)
    assert_same(field.evaluate(q_v, q_r), field.evaluate(q_v, q_r, reference=True))


@pytest.mark.parametrize("bad", [np.zeros(6), np.zeros((7, 1)), "abc"])
def test_bad_input_raises_value_error(bad):
    field = NavigationField(ROBOT, benchmark(), erg.Config())
    q = np.zeros(NQ)
    field.evaluate(q, q + 0.1)
    with pytest.raises(ValueError, match="q_v"):
        field.evaluate(bad, q + 0.1)
    with pytest.raises(ValueError, match="margins"):
        field._core.set_margins(q, None, [0.1], [0.05], [0.2], [False], [False], np.full(NQ, 0.3), np.full(NQ, 0.3))
    assert_same(field.evaluate(q, q + 0.1), field.evaluate(q, q + 0.1, reference=True))  # unchanged
