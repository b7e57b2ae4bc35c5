"""erg.sim and erg.scenarios: every built-in scenario runs closed loop with zero
violations and reaches (or, for "infeasible", approximates) its target; the scenario
files are validated field by field."""

from __future__ import annotations

import dataclasses
import functools
import json

import numpy as np
import pytest

import erg
from erg import scenarios
from erg.sim import CLASSES, simulate

# name -> (simulated duration s, target index that must be met in that time). Shortened
# runs check the first target only; the full runs are what `erg simulate` does.
RUNS = {
    "reach": (6.0, 1),
    "obstacles": (6.0, 0),
    "walls": (5.0, 0),
    "pose": (8.0, 2),
    "infeasible": (8.0, 0),
    # people (tests/test_human.py checks the waiting, halting and distances)
    "human-pass": (7.0, 1),
    "human-approach": (9.0, 4),
}


def test_every_builtin_is_tested():
    assert set(scenarios.builtin()) == set(RUNS)
    assert all(scenarios.builtin().values()), "every built-in has a description"


@functools.lru_cache(maxsize=None)
def _run(name: str):
    duration, target = RUNS[name]
    sc = scenarios.load(name).with_duration(duration)
    return simulate(dataclasses.replace(sc, expect=dataclasses.replace(sc.expect, target=target)))


@pytest.fixture(params=sorted(RUNS))
def run(request):
    return _run(request.param)


def test_no_violation(run):
    m = run.metrics
    bad = {name: c for name, c in m["classes"].items() if c["violations"]}
    assert m["violations"] == 0, bad
    assert set(m["classes"]) == set(CLASSES)


def test_target_met(run):
    tg = run.metrics["target"]
    assert tg["met"], tg
    if tg["outcome"] == "approximation":
        assert tg["settled"] and not tg["reached"]
        # Admissible: clear of the obstacle it would have entered.
        assert run.log["min_obstacle_distance"][-1] > 0.0
    else:
        assert tg["reached"] and tg["reached_time"] is not None


def test_log_and_metrics_are_consistent(run, tmp_path):
    log, m = run.log, run.metrics
    n = m["ticks"]
    assert log["q"].shape == (n, 7) and log["ee_position"].shape == (n, 3)
    assert log["delta_classes"].shape == (n, len(log["class_names"]))
    assert np.all(log["delta"] >= 0.0)
    # The applied torque is the commanded one clipped to the limits.
    tau_max = erg.panda().tau_max
    np.testing.assert_array_equal(log["tau_applied"], np.clip(log["tau"], -tau_max, tau_max))
    # The reported worst joint-speed margin is the log's.
    dq_max = erg.panda().dq_max
    assert m["classes"]["joint_speed"]["worst_margin"] == pytest.approx((dq_max - np.abs(log["dq"])).min())
    assert 0.0 < m["step_time"]["median"] <= m["step_time"]["p99"]
    files = run.save(tmp_path)
    assert json.loads((tmp_path / "metrics.json").read_text())["violations"] == 0
    assert set(np.load(files[1]).files) >= {"t", "q", "tau", "delta", "min_obstacle_distance", "step_time"}


def test_reach_binds_torque_and_speed_limits():
    """The reach scenario is meant to press on its limits: within a little of their δ."""
    m = _run("reach").metrics["classes"]
    assert m["torque"]["worst_margin"] < 2.0  # N·m of 87 (δ = 1)
    assert m["joint_speed"]["worst_margin"] < 0.3  # rad/s (δ = 0.1)
    assert m["ee_linear_speed"]["worst_margin"] < 0.1  # m/s (δ = 0.05)


SMALL = """
[scenario]
duration = 0.3

[[obstacles]]
kind = "sphere"
center = [0.6, 0.0, 0.5]
radius = 0.1
speed = 0.5
motion = [{ time = 0.0, center = [0.6, 0.0, 0.5] }, { time = 0.2, center = [0.6, 0.1, 0.5] }]

[[references]]
time = 0.0
q = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
"""


def _write(tmp_path, text: str, name: str = "s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_scripted_motion_is_applied_every_tick(tmp_path):
    sc = scenarios.load(_write(tmp_path, SMALL))
    result = simulate(sc)
    robot = erg.panda()
    for k in (0, 100, 150, 250):
        t = result.log["t"][k]
        scene = erg.Scene()
        scene.add_sphere([0.6, 0.1 * min(t / 0.2, 1.0), 0.5], 0.1)
        expected = robot.min_distance(result.log["q"][k], scene)
        assert result.log["min_obstacle_distance"][k] == pytest.approx(expected, abs=1e-12)


def test_track_interpolates_and_holds():
    track = scenarios.Track(np.array([1.0, 3.0]), {"c": np.array([[0.0, 0.0], [2.0, 4.0]])})
    np.testing.assert_allclose(track.at(0.0)["c"], [0.0, 0.0])
    np.testing.assert_allclose(track.at(2.0)["c"], [1.0, 2.0])
    np.testing.assert_allclose(track.at(9.0)["c"], [2.0, 4.0])


def test_pose_forms_agree(tmp_path):
    R = scenarios.rpy_matrix([3.0, 0.2, -0.5])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, [0.4, 0.1, 0.5]
    rows = ", ".join("[" + ", ".join(repr(float(x)) for x in row) + "]" for row in T)
    text = SMALL.replace("q = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]", f"pose = [{rows}]")
    matrix = scenarios.load(_write(tmp_path, text)).references[0].pose
    text = SMALL.replace(
        "q = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]",
        "pose = { xyz = [0.4, 0.1, 0.5], rpy = [3.0, 0.2, -0.5] }",
    )
    table = scenarios.load(_write(tmp_path, text)).references[0].pose
    np.testing.assert_allclose(matrix, T, atol=1e-12)
    np.testing.assert_allclose(table, T, atol=1e-12)


@pytest.mark.parametrize(
    "old, new, message",
    [
        ("radius = 0.1", "radius = -0.1", "obstacles[0].radius must be > 0"),
        ("radius = 0.1", "raduis = 0.1", "unknown key 'raduis' in obstacles[0] (did you mean 'radius'?)"),
        ('kind = "sphere"', 'kind = "cone"', "obstacles[0].kind must be 'wall' or"),
        ("center = [0.6, 0.0, 0.5]\n", "center = [0.6, 0.0]\n", "obstacles[0].center must be an array"),
        ("speed = 0.5", 'speed = 0.5\nexempt = ["hand"]', "obstacles[0].exempt names unknown links ['hand']"),
        ("{ time = 0.2, center", "{ time = 0.0, center", "obstacles[0].motion[1].time must be >"),
        ("{ time = 0.2, center = [0.6, 0.1, 0.5] }", "{ time = 0.2, radius = 0.2 }", "motion[1] must set the same keys"),
        ("duration = 0.3", "duration = 0", "scenario.duration must be > 0"),
        ("duration = 0.3", "", "scenario is missing the required key 'duration'"),
        ("q = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]", "q = [0.0, 1.0]", "references[0].q must be an array"),
        ("time = 0.0\nq", "time = 5.0\nq", "references[0].time must be < scenario.duration"),
        ("[scenario]", "[plant]\nmass_scale = -1\n\n[scenario]", "scenario plant.mass_scale must be > 0"),
        ("[scenario]", "[plant]\npayload = 1\n\n[scenario]", "unknown key 'payload' in plant"),
        ("[scenario]", "[config.torque]\nkappa = -1\n\n[scenario]", "scenario config: [torque] kappa must be > 0"),
        ("[scenario]", "[initial]\nq = [9, 0, 0, -1, 0, 1, 0]\n\n[scenario]", "initial.q[0] = 9 rad is outside"),
        ("[scenario]", '[expect]\noutcome = "maybe"\n\n[scenario]', "expect.outcome must be 'reach' or"),
        ("[scenario]", "[expect]\ntarget = 3\n\n[scenario]", "expect.target must be an index"),
        ("[scenario]", "[extras]\n\n[scenario]", "unknown key 'extras' in (top level)"),
        ("[[references]]", "[[references]]\npose = { xyz = [1, 2, 3] }", "exactly one of 'q'"),
    ],
)
def test_malformed_files_name_the_field(tmp_path, old, new, message):
    assert old in SMALL
    path = _write(tmp_path, SMALL.replace(old, new, 1))
    with pytest.raises(ValueError) as err:
        scenarios.load(path)
    assert str(err.value).startswith(f"{path}: ")
    assert message in str(err.value)


def test_invalid_toml_and_unknown_names(tmp_path):
    with pytest.raises(ValueError, match="invalid TOML"):
        scenarios.load(_write(tmp_path, "[scenario\n"))
    with pytest.raises(ValueError, match="no built-in scenario of that name; built-in: human-approach, human-pass, infeasible, obstacles"):
        scenarios.load("no-such-scenario")
    with pytest.raises(ValueError, match="duration must be > 0"):
        scenarios.load("reach").with_duration(-1.0)
