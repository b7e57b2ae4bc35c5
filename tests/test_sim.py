"""erg.sim and erg.scenarios: every built-in scenario runs closed loop, to its full
duration, with zero violations — judged by erg's metrics and by the independent monitor
(``safety_monitor``: Pinocchio limits, coal distances at every tick) — and with the
outcomes the README's scenario table states; the scenario files are validated field by
field."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import erg
import scenario_runs
from erg import scenarios
from erg.sim import CLASSES, simulate

# The README's scenario table, as asserted here (times s, distances m; the README rounds
# times to 0.1 s or 0.01 s and distances to 1 mm): simulated duration, when the expected
# target is reached (or, for "infeasible", settled), the smallest obstacle distance
# (people included) or robot–person distance.
README = {
    "reach": {"duration": 6.0, "reached": 4.57},
    "obstacles": {"duration": 14.0, "reached": 10.44, "min_distance": 0.050},
    "walls": {"duration": 16.0, "reached": 9.69, "min_distance": 0.061},
    "pose": {"duration": 10.0, "reached": 7.10},
    "infeasible": {"duration": 8.0, "settled": 1.75, "min_distance": 0.064},
    "human-pass": {"duration": 7.0, "reached": 4.21, "min_human": 0.061},
    "human-approach": {"duration": 9.0, "reached": 6.62, "min_human": 0.239},
}
TIME_TOL = 0.06  # s: the README's 0.1 s rounding
DIST_TOL = 1.5e-3  # m: its 1 mm rounding


def test_every_builtin_is_tested():
    assert set(scenarios.builtin()) == set(README)
    assert all(scenarios.builtin().values()), "every built-in has a description"
    for name, row in README.items():
        assert scenarios.load(name).duration == row["duration"], name


def test_every_builtin_measures_one_tick_late():
    # The PD+g loop must be stable with a late measurement everywhere, joint 2 = 0 included
    # (walls, pose): every built-in's plant delays it.
    late = {name: scenarios.load(name).plant.get("delay_ticks", 0) for name in scenarios.builtin()}
    assert all(d >= 1 for d in late.values()), late


@pytest.fixture(params=sorted(README))
def run(request):
    return scenario_runs.run(request.param)


@pytest.mark.slow
def test_no_violation(run):
    m = run.metrics
    bad = {name: c for name, c in m["classes"].items() if c["violations"]}
    assert m["violations"] == 0, bad
    assert set(m["classes"]) == set(CLASSES)
    assert m["ticks"] == round(README[run.scenario.name]["duration"] * 1000)


@pytest.mark.slow
def test_independent_monitor_sees_no_violation(run):
    """The plant's true state at every tick, judged by Pinocchio and coal; and erg's own
    logged distances agree with coal's bounds (within the monitor's tolerance)."""
    name = run.scenario.name
    rep = scenario_runs.report(name)
    rep.assert_safe(name)
    assert rep.ticks == run.metrics["ticks"]
    log = run.log
    for erg_min, lower in ((log["min_obstacle_distance"].min(), min(rep.min_obstacle, rep.min_human)),
                           (log["min_human_distance"].min(), rep.min_human),
                           (log["min_self_distance"].min(), rep.min_self)):
        if math.isinf(lower):
            assert math.isinf(erg_min), name
            continue
        slack = max(2e-3, 0.1 * max(erg_min, 0.0)) + 1e-6  # the monitor's refresh rule
        assert lower - 1e-6 <= erg_min <= lower + slack, (name, erg_min, lower)


@pytest.mark.slow
def test_target_met_as_the_readme_says(run):
    name = run.scenario.name
    row = README[name]
    tg = run.metrics["target"]
    assert tg["met"], tg
    if tg["outcome"] == "approximation":
        assert tg["settled"] and not tg["reached"]
        assert tg["settled_time"] == pytest.approx(row["settled"], abs=TIME_TOL)
        # Admissible: clear of the obstacle it would have entered, by coal too.
        assert run.log["min_obstacle_distance"][-1] > 0.0
        assert scenario_runs.report(name).min_obstacle > 0.0
    else:
        assert tg["reached"] and tg["reached_time"] == pytest.approx(row["reached"], abs=TIME_TOL)
    for key, cls in (("min_distance", "obstacles"), ("min_human", "humans")):
        if key in row:
            assert run.metrics["classes"][cls]["worst_margin"] == pytest.approx(row[key], abs=DIST_TOL), cls


@pytest.mark.slow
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


@pytest.mark.slow
def test_reach_binds_torque_and_speed_limits():
    """The reach scenario presses on its limits (README: the shoulder torque 1.0 N·m from
    87 in the first 0.1 s, the joint and end-effector speeds 0.11 rad/s and 0.058 m/s from
    theirs). The step spends at most the DSM's torque margin, so the command (on the
    controller's model) comes to δ = 1 N·m of the limit and no closer, although the plant's
    unmodelled 1 kg payload pulls the arm off the predicted track."""
    m = scenario_runs.run("reach").metrics["classes"]
    assert m["torque"]["worst_margin"] == pytest.approx(1.0, abs=0.02)  # N·m of 87 (δ = 1)
    assert m["torque"]["worst_time"] < 0.1
    assert m["joint_speed"]["worst_margin"] == pytest.approx(0.11, abs=0.01)  # rad/s (δ = 0.1)
    assert m["ee_linear_speed"]["worst_margin"] == pytest.approx(0.058, abs=0.005)  # m/s (δ = 0.05)
    # and the monitor's ratios say the same of the true state (Pinocchio, URDF limits)
    rep = scenario_runs.report("reach")
    assert 0.95 < rep.torque <= 1.0 and 0.9 < rep.joint_speed <= 1.0 and 0.95 < rep.ee_linear <= 1.0


@pytest.mark.slow
def test_pose_reaches_to_the_readme_precision():
    tg = scenario_runs.run("pose").metrics["target"]
    assert tg["error"]["position"] < 1e-5  # README: 8 µm
    assert tg["error"]["orientation"] == pytest.approx(0.001, abs=5e-4)


@pytest.mark.slow
def test_infeasible_settles_away_from_its_target():
    tg = scenario_runs.run("infeasible").metrics["target"]
    assert tg["error"] == pytest.approx(0.3, abs=0.05)  # README: 0.3 rad from it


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
