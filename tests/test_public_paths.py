"""Public paths the other test files do not reach: add_human(exempt=, speed=), a
distance_stride other than 10 in the governor, predict on bad input, the governor
before reset, set_target_pose(**ik_options), ``erg demo`` and the installed ``erg``
script, the plots' contents (humans.png included) and scenario-file error paths."""

from __future__ import annotations

import math
import shutil
import subprocess
import sys

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

import erg
import scenario_runs
from erg import benchmark, plots, scenarios, scenes

Q0 = np.array(benchmark.Q_START)


@pytest.fixture(scope="module")
def robot():
    return erg.panda()


# -- add_human(exempt=…, speed=…) -------------------------------------------------------------

def test_add_human_exempt_drops_the_links_pairs(robot):
    """exempt: the person's limbs have no pair with the exempt links (and every pair with
    the others); speed: every limb carries it, and the DSM grows them by it."""
    near = erg.Human(erg.Human.from_benchmark().keypoints + (-0.4, 0.0, -0.3))
    plain, exempted = erg.Scene(), erg.Scene()
    a = plain.add_human(near)
    b = exempted.add_human(near, exempt=["panda_hand", "panda_link7"], speed=0.4)
    limbs_a, limbs_b = set(plain.human_shapes(a)), set(exempted.human_shapes(b))
    for o in exempted.obstacles():
        assert o["exempt"] == ["panda_hand", "panda_link7"] and o["speed"] == 0.4
    da, db = robot.distances(Q0, plain), robot.distances(Q0, exempted)
    humans = erg._core.PAIR_CLASSES.index("humans")  # a person's limbs are pairs of that class
    assert set(da["other"][da["kind"] == humans]) == limbs_a  # ("other" of a self pair is a robot shape)
    links_a = {str(robot.shape_links[s]) for s, k, other in zip(da["shape"], da["kind"], da["other"]) if k == humans and other in limbs_a}
    links_b = {str(robot.shape_links[s]) for s, k, other in zip(db["shape"], db["kind"], db["other"]) if k == humans and other in limbs_b}
    assert {"panda_hand", "panda_link7"} <= links_a
    assert links_b == links_a - {"panda_hand", "panda_link7"}
    # speed: with v_h = 0, a limb speed of 0.4 m/s lowers the humans class by κ·0.4·t
    cfg = erg.Config().updated({"prediction": {"mode": "exact"}, "terminal": {"energy_max": 2.0},
                                "humans": {"kappa": 1.0, "approach_speed": 0.0}})
    still = erg.Scene()
    still.add_human(near, exempt=["panda_hand", "panda_link7"])
    h = [erg.DynamicSafetyMargin(robot, s, cfg) for s in (still, exempted)]
    for dsm in h:
        dsm.evaluate(Q0, np.zeros(7), Q0)
    k = h[1].info["samples"]["humans"]
    assert h[1].info["classes"]["humans"] == pytest.approx(h[0].info["classes"]["humans"] - 0.4 * k * cfg.prediction.dt, abs=1e-12)


# -- the governor: distance_stride, before reset, set_target_pose(**ik_options) -------------------

@pytest.mark.parametrize("stride", [1, 4, 37])
def test_governor_with_other_distance_strides_stays_below_exact(robot, stride):
    """Δ of a governor step with stride s is never above the exact mode's from the same
    state, and q_v moves."""
    scene = scenes.benchmark_scene()[0]
    cfg = erg.Config().updated({"prediction": {"distance_stride": stride}})
    gov = erg.Governor(robot, scene, cfg)
    exact = erg.DynamicSafetyMargin(robot, scene, cfg.updated({"prediction": {"mode": "exact"}}))
    gov.reset(Q0)
    q_r = Q0 + np.array([0.4, 0.3, -0.2, 0.3, 0.2, -0.2, 0.1])
    gov.set_target(q_r)
    rng = np.random.default_rng(stride)
    for _ in range(20):
        q = gov.q_v + rng.uniform(-0.02, 0.02, 7)
        dq = rng.uniform(-0.3, 0.3, 7)
        q_v = gov.q_v
        gov.step(q, dq, 1e-3)
        assert gov.info["delta"] <= exact.evaluate(q, dq, q_v)
    assert np.max(np.abs(gov.q_v - Q0)) > 0.0


def test_governor_before_reset_raises_and_stays_unusable():
    gov = erg.Governor(erg.panda(), None, erg.Config())
    for call in (lambda: gov.step(Q0, np.zeros(7), 1e-3), lambda: gov.torque(Q0, np.zeros(7)),
                 lambda: gov.set_target(Q0), lambda: gov.set_target_pose(np.eye(4))):
        with pytest.raises(RuntimeError, match="reset"):
            call()
    gov.reset(Q0)
    np.testing.assert_array_equal(gov.step(Q0, np.zeros(7), 1e-3), Q0)


def test_set_target_pose_passes_ik_options(robot):
    """ik_options reach erg.ik.solve_ik: a looser position_tol leaves a larger error, a
    bad option is refused by name, and the governor's target is unchanged by a refusal."""
    gov = erg.Governor(robot, None, erg.Config())
    gov.reset(Q0)
    pose = robot.frame_placement(Q0 + np.array([0.3, 0.2, -0.1, 0.3, 0.1, -0.2, 0.2]))
    tight = gov.set_target_pose(pose, position_tol=1e-7, orientation_tol=1e-6)
    T = robot.frame_placement(tight.q)
    assert np.linalg.norm(T[:3, 3] - pose[:3, 3]) <= 1e-7
    loose = gov.set_target_pose(pose, position_tol=5e-3, orientation_tol=1e-1, max_iterations=3, restarts=0)
    assert np.linalg.norm(robot.frame_placement(loose.q)[:3, 3] - pose[:3, 3]) > 1e-7
    before = gov.q_r
    with pytest.raises(TypeError, match="no_such_option"):
        gov.set_target_pose(pose, no_such_option=1)
    np.testing.assert_array_equal(gov.q_r, before)


# -- predict on bad input -----------------------------------------------------------------------

@pytest.mark.parametrize("which", [0, 1, 2])
@pytest.mark.parametrize("bad", [np.zeros(6), np.full(7, np.nan), np.full(7, np.inf), "x", np.zeros((7, 1))])
def test_predict_bad_input_leaves_no_trace(robot, which, bad):
    dsm = erg.DynamicSafetyMargin(robot, None, erg.Config())
    good = [Q0, np.zeros(7), Q0 + 0.1]
    t, q, dq, tau = dsm.predict(*good)
    info = dsm.info
    args = list(good)
    args[which] = bad
    with pytest.raises(ValueError):
        dsm.predict(*args)
    assert dsm.info is info
    again = dsm.predict(*good)
    for a, b in zip(again, (t, q, dq, tau)):
        np.testing.assert_array_equal(a, b)


# -- the command line -----------------------------------------------------------------------------

def test_erg_demo_prints_gravity_and_timing():
    r = subprocess.run([sys.executable, "-m", "erg", "demo"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    g = erg.panda().gravity(Q0)
    assert "7 joints" in r.stdout and "gravity torques" in r.stdout and "µs per call" in r.stdout
    printed = r.stdout.split("(N·m):", 1)[1].split("]", 1)[0].strip(" [\n")
    np.testing.assert_allclose(np.array(printed.split(), dtype=float), g, atol=5e-3)  # printed to 3 decimals


def test_installed_erg_script_runs():
    """The ``erg`` console script of pyproject's [project.scripts]."""
    exe = shutil.which("erg")
    if exe is None:
        pytest.fail("the erg console script is not on PATH: pip install the package")
    r = subprocess.run([exe, "scenarios"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert set(scenarios.builtin()) <= {line.split()[0] for line in r.stdout.splitlines() if line.strip()}
    r = subprocess.run([exe, "simulate"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "the following arguments are required" in r.stderr


# -- plots ------------------------------------------------------------------------------------------

def _lines(fig):
    return [line for ax in fig.axes for line in ax.get_lines()]


def test_plots_show_the_log(tmp_path):
    """humans.png is written for a run with a person, and the plotted curves are the log's."""
    result = scenario_runs.run("human-pass")
    log = result.log
    paths = plots.save_plots(result, tmp_path)
    names = {p.stem for p in paths}
    assert "humans" in names and all(p.stat().st_size > 10_000 for p in paths)
    fig = plots.plot_humans(result)
    ys = [np.asarray(line.get_ydata(), float) for line in _lines(fig)]
    assert any(y.shape == log["min_human_distance"].shape and np.array_equal(y, log["min_human_distance"]) for y in ys)
    assert any(y.shape == log["delta"].shape and np.array_equal(y, log["delta"]) for y in ys)
    assert any(np.allclose(y, result.scenario.config.humans.delta) for y in ys if y.size <= 2 or np.ptp(y) == 0)
    robot = result.scenario.build_robot()
    fig = plots.plot_joint_speeds(result, robot)
    ys = [np.asarray(line.get_ydata(), float) for line in _lines(fig)]
    for i in range(robot.nq):
        assert any(y.shape == log["dq"][:, i].shape and np.array_equal(y, log["dq"][:, i]) for y in ys), i
    assert "humans" not in {p.stem for p in plots.save_plots(scenario_runs.run("reach"), tmp_path / "reach")}


# -- scenario files -----------------------------------------------------------------------------------

BASE = """
[scenario]
duration = 1.0

[[references]]
time = 0.0
q = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
"""


@pytest.mark.parametrize("extra, message", [
    ('[scenario]\nrobot = "ur5"', "robot"),
    ('[scenario]\nscene = "kitchen"', "scene"),
    ("[plant]\ndelay_ticks = -1", "delay_ticks"),
    ("[plant]\nsubsteps = 0", "substeps"),
    ("[plant]\nviscous = [0.1, 0.2]", "viscous"),
    ("[plant]\nnoise_q = -1e-5", "noise_q"),
    ("[plant]\npayload_mass = 1.0\npayload_com = [0, 0]", "payload_com"),
    ("[initial]\nq = [0, 0, 0]", "initial.q"),
    ("[initial]\ndq = [0, 0, 0, 0, 0, 0, 0]", "dq"),
    ("[expect]\ntolerance = 0", "tolerance"),
    ('[config.prediction]\nmode = "slow"', "mode"),
    ('[[obstacles]]\nkind = "wall"\nnormal = [0, 0, 0]\noffset = 0.0', "normal"),
    ('[[obstacles]]\nkind = "box"\npose = { xyz = [0, 0, 1], rpy = [0, 0, 0] }\nhalf_extents = [0.1, -0.1, 0.1]', "half_extents"),
    ('[[obstacles]]\nkind = "capsule"\np0 = [0, 0, 1]\np1 = [0, 0, 1]\nradius = 0.1', "p1"),
    ('[[obstacles]]\nkind = "sphere"\ncenter = [0, 0, 1]\nradius = 0.1\nspeed = -1', "speed"),
    ('[[humans]]\nkeypoints = "benchmark"\nmotion = [{ time = 0.0 }]\nexempt = ["nope"]', "exempt"),
])
def test_scenario_file_errors_name_the_field(tmp_path, extra, message):
    """Each bad table or key is refused with a ValueError that starts with the file's
    path and names the field."""
    text = BASE
    table = extra.split("\n", 1)[0]
    if table == "[scenario]":
        text = BASE.replace("[scenario]\n", extra + "\n", 1)
    else:
        text = BASE + "\n" + extra + "\n"
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(ValueError) as err:
        scenarios.load(path)
    assert str(err.value).startswith(f"{path}: ") and message in str(err.value), str(err.value)


def test_scenario_load_accepts_a_path_object_and_names_missing_files(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(BASE)
    assert scenarios.load(path).duration == 1.0
    with pytest.raises((ValueError, FileNotFoundError), match="missing.toml"):
        scenarios.load(tmp_path / "missing.toml")
    assert math.isfinite(scenarios.load(path).config.prediction.horizon)
