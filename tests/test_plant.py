"""The simulated plant (erg.plant): Pinocchio dynamics with mismatch, friction, noise, delay."""

import numpy as np
import pinocchio as pin
import pytest

import erg
from erg.plant import Plant
from pin_models import twin

HOME = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
KP = np.array([120.0, 120.0, 120.0, 100.0, 50.0, 45.0, 15.0])
KD = np.array([8.0, 8.0, 8.0, 5.0, 2.0, 2.0, 1.0])


@pytest.fixture(scope="module")
def robot():
    return erg.panda()


def test_matches_erg_robot(robot):
    plant = Plant.panda()
    assert plant.joint_names == robot.joint_names
    np.testing.assert_array_equal(plant.tau_max, robot.tau_max)
    assert plant.nq == robot.nq == 7


@pytest.mark.parametrize("substeps", [1, 4])
def test_step_is_semi_implicit_aba(substeps):
    arm = twin("panda")  # an independent Pinocchio model of the same URDF
    plant = Plant.panda(substeps=substeps)
    rng = np.random.default_rng(0)
    h = 1e-3 / substeps
    for _ in range(20):
        q = rng.uniform(arm.robot.q_min, arm.robot.q_max)
        dq = rng.uniform(-1.0, 1.0, 7)
        tau = rng.uniform(-10.0, 10.0, 7)
        plant.reset(q, dq)
        plant.step(tau)
        for _ in range(substeps):
            dq = dq + h * pin.aba(arm.model, arm.data, q, dq, tau)
            q = q + h * dq
        q_p, dq_p = plant.state
        np.testing.assert_allclose(q_p, q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(dq_p, dq, rtol=0, atol=1e-12)
        assert plant.t == pytest.approx(1e-3)


def test_payload_matches_erg_payload(robot):
    mass, com = 1.5, np.array([0.01, -0.02, 0.05])
    inertia = np.diag([2e-3, 3e-3, 1e-3])
    plant = Plant.panda(payload_mass=mass, payload_com=com, payload_inertia=inertia)
    nominal = Plant.panda()
    loaded = robot.with_payload(mass, com, inertia)
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = rng.uniform(robot.q_min, robot.q_max)
        g = pin.computeGeneralizedGravity(plant.model, plant.data, q)
        np.testing.assert_allclose(g, loaded.gravity(q), rtol=0, atol=1e-9 * max(1.0, np.linalg.norm(g)))
        g0 = pin.computeGeneralizedGravity(nominal.model, nominal.data, q)
        assert np.linalg.norm(g) > np.linalg.norm(g0)
    # The payload changes the dynamics too: ABA of the plant equals erg's loaded model.
    dq, tau = rng.uniform(-1, 1, 7), rng.uniform(-5, 5, 7)
    np.testing.assert_allclose(
        pin.aba(plant.model, plant.data, q, dq, tau), loaded.forward_dynamics(q, dq, tau), atol=1e-8
    )


def test_mass_scale_scales_gravity():
    scaled, nominal = Plant.panda(mass_scale=1.2), Plant.panda()
    q = np.array([0.3, -0.5, 0.2, -2.0, 0.4, 1.8, -0.3])
    g = pin.computeGeneralizedGravity(scaled.model, scaled.data, q)
    g0 = pin.computeGeneralizedGravity(nominal.model, nominal.data, q)
    np.testing.assert_allclose(g, 1.2 * g0, rtol=1e-12, atol=1e-12)
    M = pin.crba(scaled.model, scaled.data, q)
    M0 = pin.crba(nominal.model, nominal.data, q)
    np.testing.assert_allclose(np.triu(M), 1.2 * np.triu(M0), rtol=1e-12, atol=1e-14)


def test_armature_adds_rotor_inertia():
    armature = np.array([0.1, 0.1, 0.1, 0.1, 0.02, 0.02, 0.02])
    geared, nominal = Plant.panda(armature=armature), Plant.panda()
    q, dq, tau = np.array([0.3, -0.5, 0.2, -2.0, 0.4, 1.8, -0.3]), np.linspace(-1, 1, 7), np.full(7, 2.0)
    M = pin.crba(geared.model, geared.data, q)
    np.testing.assert_allclose(np.triu(M), np.triu(pin.crba(nominal.model, nominal.data, q) + np.diag(armature)),
                               rtol=0, atol=1e-14)
    # The step's dynamics carry it: (M + diag(armature)) q̈ = τ − C q̇ − g.
    geared.reset(q, dq)
    geared.step(tau)
    ddq = np.linalg.solve(np.triu(M) + np.triu(M, 1).T, tau - pin.nonLinearEffects(nominal.model, nominal.data, q, dq))
    np.testing.assert_allclose(geared.state[1], dq + 1e-3 * ddq, rtol=0, atol=1e-12)


def test_torque_clipping():
    plant = Plant.panda()
    plant.reset(HOME)
    plant.step(np.full(7, 1000.0))
    np.testing.assert_array_equal(plant.last_tau_applied, plant.tau_max)
    clipped = plant.state
    plant.reset(HOME)
    plant.step(plant.tau_max)
    np.testing.assert_array_equal(plant.state[0], clipped[0])
    plant.step(-np.full(7, 1e6))
    np.testing.assert_array_equal(plant.last_tau_applied, -plant.tau_max)


def test_delay_of_one_tick(robot):
    plant = Plant.panda(delay_ticks=1)
    plant.reset(HOME)
    np.testing.assert_array_equal(plant.measure()[0], HOME)  # nothing older than the reset
    tau = robot.gravity(HOME) + 1.0
    history = [plant.state]
    for _ in range(5):
        plant.step(tau)
        q_meas, dq_meas = plant.measure()
        np.testing.assert_array_equal(q_meas, history[-1][0])
        np.testing.assert_array_equal(dq_meas, history[-1][1])
        history.append(plant.state)
    undelayed = Plant.panda()
    undelayed.reset(HOME)
    undelayed.step(tau)
    np.testing.assert_array_equal(undelayed.measure()[0], undelayed.state[0])


def run_noisy(seed):
    plant = Plant.panda(seed=seed, noise_q=1e-3, noise_dq=1e-2)
    plant.reset(HOME)
    out = []
    for _ in range(200):
        plant.step(np.zeros(7))
        q_meas, dq_meas = plant.measure()
        np.testing.assert_array_equal(plant.measure()[0], q_meas)  # one draw per tick
        out.append(np.concatenate((q_meas - plant.state[0], dq_meas - plant.state[1])))
    return np.array(out)


def test_noise_is_seeded_and_reproducible():
    a, b, c = run_noisy(3), run_noisy(3), run_noisy(4)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert np.std(a[:, :7]) == pytest.approx(1e-3, rel=0.1)
    assert np.std(a[:, 7:]) == pytest.approx(1e-2, rel=0.1)


def free_fall_energy(plant, seconds=1.0):
    plant.reset(HOME)
    energy = [plant.energy()]
    for _ in range(round(seconds / plant.dt)):
        plant.step(np.zeros(7))
        energy.append(plant.energy())
    return np.array(energy)


def test_free_fall_conserves_energy_without_friction():
    # Without joint stops the arm tumbles (wrist speeds ~40 rad/s), converting
    # tens of J between potential and kinetic energy. Symplectic Euler keeps the
    # total within an O(h) band: halving the step halves the band.
    swings = []
    for substeps in (4, 8):
        energy = free_fall_energy(Plant.panda(substeps=substeps))
        swings.append(energy.max() - energy.min())
    assert swings[1] < 0.5, swings
    assert 1.6 < swings[0] / swings[1] < 2.4, swings


def test_friction_dissipates_energy():
    energy = free_fall_energy(Plant.panda(viscous=0.5, coulomb=0.5))
    frictionless = free_fall_energy(Plant.panda())
    assert energy[-1] < energy[0] - 1.0
    assert energy[-1] < frictionless[-1] - 1.0


def test_stiff_coulomb_friction_is_stable():
    # 100 N·m of Coulomb friction exceeds every gravity torque: the arm must
    # stay (almost) put, not blow up — explicit friction would at 1 kHz.
    plant = Plant.panda(coulomb=100.0)
    plant.reset(HOME)
    for _ in range(1000):
        plant.step(np.zeros(7))
        assert np.max(np.abs(plant.state[1])) < 0.05
    assert np.max(np.abs(plant.state[0] - HOME)) < 0.01


def test_pd_plus_gravity_converges(robot):
    plant = Plant.panda()
    q_ref = np.clip(HOME + 0.3, robot.q_min, robot.q_max)
    plant.reset(HOME)
    for _ in range(5000):
        q, dq = plant.measure()
        plant.step(KP * (q_ref - q) - KD * dq + robot.gravity(q))
    q, dq = plant.state
    assert np.max(np.abs(q - q_ref)) < 1e-3
    assert np.max(np.abs(dq)) < 1e-2


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(viscous=-1.0), "viscous"),
        (dict(coulomb=[1.0, 2.0]), "coulomb"),
        (dict(armature=-0.1), "armature"),
        (dict(substeps=0), "substeps"),
        (dict(dt=0.0), "dt"),
        (dict(delay_ticks=-1), "delay_ticks"),
        (dict(mass_scale=0.0), "mass_scale"),
        (dict(noise_q=np.nan), "noise_q"),
        (dict(payload_mass=1.0, payload_frame="nope"), "payload_frame"),
        (dict(payload_mass=1.0, payload_com=(0, 0)), "payload_com"),
        (dict(payload_mass=1.0, payload_inertia=[[1, 2, 0], [0, 1, 0], [0, 0, 1]]), "payload_inertia"),
    ],
)
def test_bad_construction_raises(kwargs, words):
    with pytest.raises(ValueError, match=words):
        Plant.panda(**kwargs)


def test_bad_state_and_torque_raise():
    plant = Plant.panda()
    with pytest.raises(ValueError, match="q"):
        plant.reset(np.zeros(6))
    with pytest.raises(ValueError, match="dq"):
        plant.reset(HOME, np.full(7, np.nan))
    plant.reset(HOME)
    with pytest.raises(ValueError, match="tau"):
        plant.step(np.zeros(8))
    with pytest.raises(ValueError, match="tau"):
        plant.step([0, 0, 0, np.nan, 0, 0, 0])
    np.testing.assert_array_equal(plant.state[0], HOME)  # unchanged by the bad calls
    with pytest.raises(ValueError, match="URDF"):
        Plant("/no/such.urdf")
    with pytest.raises(ValueError, match="locked"):
        Plant(erg.example_robot_data_dir() / "robots/panda_description/urdf/panda_collision.urdf", {"nope": 0.0})
