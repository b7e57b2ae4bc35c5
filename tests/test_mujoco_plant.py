"""The MuJoCo plant (erg.mujoco_plant): a second physics engine under ``erg simulate``.

Its dynamics are checked against erg's own model and the Pinocchio plant, its mismatch
options against the Pinocchio plant's, and a governed run on it against the independent
safety monitor."""

import dataclasses
import json
import subprocess
import sys
import tomllib

import numpy as np
import pinocchio as pin
import pytest

import erg
from erg import plant as erg_plant
from erg import scenarios
from erg.plant import Plant
from erg.sim import simulate
from safety_monitor import SafetyMonitor, scenario_obstacles

try:
    import mujoco  # noqa: F401  (optional: pip install erg[mujoco])
except ImportError:
    mujoco = None
else:
    from erg.mujoco_plant import (AGREEMENT_TOLERANCE, MujocoDistances, MujocoPlant, _check_against_erg, gravity,
                                  mass_matrix)

needs_mujoco = pytest.mark.skipif(mujoco is None, reason="the optional mujoco package is not installed "
                                  "(pip install erg[mujoco])")

HOME = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
KP = np.array([120.0, 120.0, 120.0, 100.0, 50.0, 45.0, 15.0])
KD = np.array([8.0, 8.0, 8.0, 5.0, 2.0, 2.0, 1.0])


@pytest.fixture(scope="module")
def robot():
    return erg.panda()


@needs_mujoco
def test_load_time_check_agrees_with_erg(robot):
    plant = MujocoPlant.panda()
    assert plant.joint_names == robot.joint_names
    np.testing.assert_array_equal(plant.tau_max, robot.tau_max)
    # Measured on the Panda: ~1e-15 relative, the rounding of two implementations.
    assert plant.agreement["mass_matrix"] < 1e-13 and plant.agreement["gravity"] < 1e-13, plant.agreement


@needs_mujoco
def test_mass_matrix_and_gravity_match_erg_at_random_configurations(robot):
    plant = MujocoPlant.panda()
    data = mujoco.MjData(plant.model)
    rng = np.random.default_rng(7)
    for _ in range(50):
        q = rng.uniform(robot.q_min, robot.q_max)
        np.testing.assert_allclose(mass_matrix(plant.model, data, q), robot.mass_matrix(q), rtol=0, atol=1e-13)
        np.testing.assert_allclose(gravity(plant.model, data, q), robot.gravity(q), rtol=0, atol=1e-12)


@needs_mujoco
def test_load_time_check_raises_on_a_different_arm(robot):
    plant = MujocoPlant.panda()
    with pytest.raises(ValueError, match="disagree"):
        _check_against_erg(plant.model, robot.with_payload(0.01, [0.0, 0.0, 0.05]))
    assert AGREEMENT_TOLERANCE < 1e-6  # far tighter than any modelled mismatch


@needs_mujoco
@pytest.mark.parametrize("mismatch", [
    dict(payload_mass=1.5, payload_com=[0.01, -0.02, 0.05], payload_inertia=[[3e-3, 1e-4, 0], [1e-4, 3e-3, 0], [0, 0, 2e-3]]),
    dict(payload_mass=0.5, payload_com=[0.0, 0.0, 0.05]),  # a point mass
    dict(mass_scale=1.2, payload_mass=0.3),
    dict(armature=[0.1, 0.1, 0.1, 0.05, 0.02, 0.02, 0.01]),
])
def test_mismatch_is_the_pinocchio_plants(mismatch):
    mj, pn = MujocoPlant.panda(**mismatch), Plant.panda(**mismatch)
    nominal = Plant.panda()
    data = mujoco.MjData(mj.model)
    rng = np.random.default_rng(3)
    for _ in range(10):
        q = rng.uniform(-1.5, 1.5, 7)
        M = pin.crba(pn.model, pn.data, q)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(mass_matrix(mj.model, data, q), M, rtol=0, atol=1e-12)
        g = pin.computeGeneralizedGravity(pn.model, pn.data, q)
        np.testing.assert_allclose(gravity(mj.model, data, q), g, rtol=0, atol=1e-12)
    # ... and it is a mismatch: the nominal arm's M differs.
    assert np.abs(pin.crba(nominal.model, nominal.data, q) - pin.crba(pn.model, pn.data, q)).max() > 1e-3


def pd_run(plants, ticks, torque_from=None):
    """Every plant from HOME under PD+g to HOME + 0.3 for ``ticks``; the torque from each
    plant's own measurement, or from ``torque_from``'s (the same torque sequence for all).
    Returns the (ticks, len(plants), 7) positions."""
    robot = erg.panda()
    q_ref = HOME + 0.3
    for p in plants:
        p.reset(HOME)
    out = np.empty((ticks, len(plants), 7))
    for k in range(ticks):
        taus = []
        for p in plants:
            q, dq = (torque_from or p).measure()
            taus.append(KP * (q_ref - q) - KD * dq + robot.gravity(q))
        for i, (p, tau) in enumerate(zip(plants, taus)):
            p.step(tau)
            out[k, i] = p.state[0]
    return out


@needs_mujoco
@pytest.mark.parametrize("substeps", [1, 4])
def test_ideal_trajectories_agree_with_pinocchio(substeps):
    mj, pn = MujocoPlant.panda(substeps=substeps), Plant.panda(substeps=substeps)
    # The same torque sequence (from the Pinocchio plant's state), 1 s: both engines
    # integrate the same semi-implicit Euler step, so they part only by rounding, which
    # the open-loop arm amplifies (measured: 8e-13 rad at 1 s, 9e-6 rad at 3 s).
    same = pd_run([mj, pn], 1000, torque_from=pn)
    assert np.abs(same[:, 0] - same[:, 1]).max() < 1e-10
    # Each under its own feedback, 3 s: the loop keeps them together (measured: 1e-15 rad).
    closed = pd_run([mj, pn], 3000)
    assert np.abs(closed[:, 0] - closed[:, 1]).max() < 1e-12
    assert np.abs(closed[-1, 0] - (HOME + 0.3)).max() < 1e-3


@needs_mujoco
def test_energy_matches_pinocchio_and_friction_dissipates():
    q, dq = HOME + 0.1, np.linspace(-1.0, 1.0, 7)
    mj, pn = MujocoPlant.panda(armature=0.1), Plant.panda(armature=0.1)
    mj.reset(q, dq)
    pn.reset(q, dq)
    assert mj.energy() == pytest.approx(pn.energy(), abs=1e-9)
    energies = {}
    for name, kwargs in (("ideal", {}), ("friction", dict(viscous=0.5, coulomb=0.5))):
        p = MujocoPlant.panda(**kwargs)
        p.reset(HOME)
        for _ in range(1000):
            p.step(np.zeros(7))
        energies[name] = p.energy()
    assert energies["friction"] < energies["ideal"] - 1.0


@needs_mujoco
def test_stiff_coulomb_friction_holds_the_arm():
    # 100 N·m of dry friction exceeds every gravity torque: MuJoCo's frictionloss holds
    # the arm (almost) still, stably at 1 kHz.
    p = MujocoPlant.panda(coulomb=100.0)
    p.reset(HOME)
    for _ in range(1000):
        p.step(np.zeros(7))
        assert np.max(np.abs(p.state[1])) < 0.05
    assert np.max(np.abs(p.state[0] - HOME)) < 0.01


@needs_mujoco
def test_noise_delay_and_repeatability():
    def run():
        p = MujocoPlant.panda(delay_ticks=1, noise_q=1e-4, seed=5, coulomb=0.3)
        p.reset(HOME)
        seen, true = [], []
        for _ in range(100):
            true.append(p.state[0])
            p.step(np.full(7, 2.0))
            seen.append(p.measure()[0])
        return np.array(seen), np.array(true)

    seen, true = run()
    again, _ = run()
    np.testing.assert_array_equal(seen, again)  # reset clears MuJoCo's warm start too
    noise = seen - true  # the measurement is the state one tick old, plus noise
    assert np.std(noise) == pytest.approx(1e-4, rel=0.15)
    assert np.abs(noise).max() < 1e-3


@needs_mujoco
@pytest.mark.parametrize("kwargs, words", [
    (dict(viscous=-1.0), "viscous"),
    (dict(armature=[1.0, 2.0]), "armature"),
    (dict(substeps=0), "substeps"),
    (dict(payload_mass=1.0, payload_frame="nope"), "payload_frame"),
    (dict(payload_mass=1.0, payload_com=(0, 0)), "payload_com"),
    (dict(payload_mass=1.0, payload_inertia=np.diag([1e-3, 1e-3, 3e-3])), "payload_inertia"),  # A + B < C
])
def test_bad_construction_raises(kwargs, words):
    with pytest.raises(ValueError, match=words):
        MujocoPlant.panda(**kwargs)


def _reach_data():
    """The built-in ``reach`` scenario's file, as a table to edit and ``scenarios.parse``."""
    with open(scenarios.load("reach").source, "rb") as f:
        return tomllib.load(f)


@pytest.mark.skipif(mujoco is not None, reason="mujoco is installed")
def test_missing_mujoco_says_how_to_install():
    with pytest.raises(ImportError, match=r"pip install erg\[mujoco\]"):
        erg_plant.panda(engine="mujoco")


def test_bad_engine_raises_naming_it():
    with pytest.raises(ValueError, match="engine must be one of 'pinocchio', 'mujoco', got 'bullet'"):
        erg_plant.panda(engine="bullet")
    data = _reach_data()
    data["plant"]["engine"] = "bullet"
    with pytest.raises(ValueError, match="scenario plant.engine .*'bullet'"):
        scenarios.parse(data, scenarios.load("reach").source)


@needs_mujoco
def test_governed_reach_on_mujoco_is_safe_and_progresses():
    data = _reach_data()
    data["plant"]["engine"] = "mujoco"
    sc = scenarios.parse(data, scenarios.load("reach").source).with_duration(2.5)
    assert isinstance(sc.build_plant(), MujocoPlant)
    result = simulate(sc)
    log = result.log
    assert result.violations == 0, result.metrics["classes"]
    monitor = SafetyMonitor(sc.config.ee_speed.v_max, sc.config.ee_speed.omega_max)
    monitor.check(log["q"], log["dq"], log["tau"], scenario_obstacles(sc, len(log["t"]))).assert_safe("reach/mujoco")
    # Towards the first target (1.8 rad away at the start): within a tenth of that at 2.5 s.
    error = np.abs(log["q"] - sc.references[0].q).max(axis=1)
    assert error[-1] < 0.1 * error[0], (error[0], error[-1])
    # The same run on Pinocchio takes nearly the same path: the engines differ by their
    # friction models (tanh-smoothed vs MuJoCo's frictionloss) here, ~1 mrad.
    pin_run = simulate(dataclasses.replace(sc, plant={**sc.plant, "engine": "pinocchio"}))
    assert np.abs(pin_run.log["q"] - log["q"]).max() < 5e-3


@needs_mujoco
def test_cli_engine_option(tmp_path):
    r = subprocess.run([sys.executable, "-m", "erg", "simulate", "reach", "--engine", "mujoco", "--duration", "0.3",
                        "--no-plots", "--out", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["engine"] == "mujoco" and metrics["violations"] == 0


@needs_mujoco
@pytest.mark.parametrize("name", ["obstacles", "human-approach"])
def test_mujoco_distances_agree_with_erg(robot, name):
    """MuJoCo's own geoms and distance queries against erg's geometry: walls (the floor
    with its exempt links), spheres, cylinders and a moving person, at random times."""
    from erg.human import min_human_distance
    from erg.sim import scripted_motion

    sc = scenarios.load(name)
    truth = MujocoDistances(sc)
    scene, ids = sc.build_scene()
    place = scripted_motion(sc, scene, ids)
    rng = np.random.default_rng(3)
    apart = 0
    for _ in range(150):
        q, t = rng.uniform(robot.q_min, robot.q_max), rng.uniform(0.0, sc.duration)
        place(t)
        d, d_h = truth.min_distances(q, t)
        e, e_h = robot.min_distance(q, scene), min_human_distance(robot, q, scene)
        assert (d < 0.0) == (e < 0.0), (t, d, e)  # touching or not: the same answer
        if 0.0 <= e < 0.5:
            apart += 1
            # Measured 5e-5 m at most (MuJoCo's cylinder pieces of the hand's capsule).
            assert abs(d - e) < 1e-4, (t, d, e)
            if e_h < 0.5:
                assert abs(d_h - e_h) < 1e-4, (t, d_h, e_h)
    assert apart > 30


@needs_mujoco
def test_metrics_report_mujoco_distances_beside_ergs():
    sc = scenarios.load("obstacles")
    sc = dataclasses.replace(sc, plant={**sc.plant, "engine": "mujoco"}).with_duration(1.0)
    m = simulate(sc).metrics
    mj = m["mujoco_distances"]
    assert mj["obstacles"]["violations"] == 0 and m["classes"]["obstacles"]["violations"] == 0
    assert mj["max_disagreement"] < 1e-4
    # Checked every DISTANCE_STRIDE ticks: never below erg's worst over every tick.
    assert mj["obstacles"]["worst_margin"] >= m["classes"]["obstacles"]["worst_margin"] - 1e-4
    assert mj["humans"]["worst_margin"] >= m["classes"]["humans"]["worst_margin"] - 1e-4
