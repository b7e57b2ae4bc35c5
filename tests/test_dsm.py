"""The Rust dynamic safety margin against the pure-Python reference of docs/method.md §7
(Pinocchio for the dynamics, coal for the distances)."""

import math

import numpy as np
import pytest

import erg
from erg import benchmark
import pinocchio as pin
from pin_models import ARMS, twin
from reference_dsm import ReferenceDSM
from safety_monitor import SafetyMonitor

N_CASES = 100
RTOL = 1e-9


@pytest.fixture(scope="module")
def robot():
    return erg.panda()


@pytest.fixture(scope="module")
def reference():
    return ReferenceDSM(exact_capsules=True)


def config(**tables):
    # The definition itself unless a test asks for the (default) fast mode.
    base = {"terminal": {"energy_max": 2.0}, "prediction": {"mode": "exact"}}
    base.update(tables)
    return erg.Config().updated(base)


def random_case(robot, rng, spread=0.4):
    q = np.clip(np.array(benchmark.Q_START) + rng.uniform(-spread, spread, 7), robot.q_min + 0.05, robot.q_max - 0.05)
    dq = rng.uniform(-0.6, 0.6, 7)
    q_v = np.clip(q + rng.uniform(-0.25, 0.25, 7), robot.q_min, robot.q_max)
    return q, dq, q_v


def assert_same(info, ref):
    for c, v in ref["classes"].items():
        got = info["classes"][c]
        if math.isinf(v):
            assert got == v, c
        else:
            assert abs(got - v) <= RTOL * max(abs(v), 1.0), f"{c}: {got!r} vs {v!r}"
    assert abs(info["delta"] - ref["delta"]) <= RTOL * max(ref["delta"], 1.0)
    assert info["limiting_class"] == ref["limiting_class"]
    assert info["limiting_sample"] == ref["limiting_sample"]


def scene_and_obstacles(which):
    scene = erg.Scene()
    obstacles = [] if which == "empty" else [dict(o, group="obstacles") for o in benchmark.OBSTACLES]
    benchmark.populate(scene, obstacles)
    return scene, obstacles


@pytest.mark.parametrize("which", ["empty", "benchmark"])
def test_exact_mode_equals_reference(robot, reference, which):
    scene, obstacles = scene_and_obstacles(which)
    cfg = config()
    dsm = erg.DynamicSafetyMargin(robot, scene, cfg)
    rng = np.random.default_rng(11 if which == "empty" else 12)
    limiting = set()
    for _ in range(N_CASES):
        q, dq, q_v = random_case(robot, rng)
        dsm.evaluate(q, dq, q_v)
        ref = reference.evaluate(q, dq, q_v, obstacles, cfg)
        assert_same(dsm.info, ref)
        limiting.add(ref["limiting_class"])
    # the cases exercise several classes, not one
    assert len(limiting) >= 3, limiting


def test_limiting_pair_is_named(robot, reference):
    scene, obstacles = scene_and_obstacles("benchmark")
    cfg = config(obstacles={"kappa": 0.01})  # make obstacles limit
    dsm = erg.DynamicSafetyMargin(robot, scene, cfg)
    q = np.array(benchmark.Q_START)
    dsm.evaluate(q, np.zeros(7), q)
    ref = reference.evaluate(q, np.zeros(7), q, obstacles, cfg)
    assert dsm.info["limiting_class"] == ref["limiting_class"] == "obstacles"
    pair = dsm.info["limiting_pair"]
    ref_shape, ref_obstacle = ref["limiting_pair"]
    assert pair["kind"] == "obstacle"
    assert pair["link"] == ref_shape.split("[")[0]
    assert benchmark.OBSTACLES[pair["obstacle"]]["name"] == ref_obstacle


def test_prediction_equals_pinocchio_rollout(robot, reference):
    cfg = config()
    dsm = erg.DynamicSafetyMargin(robot, None, cfg)
    rng = np.random.default_rng(5)
    for _ in range(20):
        q, dq, q_v = random_case(robot, rng)
        t, Q, DQ, TAU = dsm.predict(q, dq, q_v)
        T, Qr, DQr, TAUr = reference.rollout(q, dq, q_v, cfg.gains.kp, cfg.gains.kd, cfg.prediction.horizon, cfg.prediction.dt)
        assert t.shape == (501,) and Q.shape == DQ.shape == TAU.shape == (501, 7)
        np.testing.assert_allclose(t, T, rtol=0, atol=1e-15)
        for a, b in ((Q, Qr), (DQ, DQr), (TAU, TAUr)):
            assert np.max(np.abs(a - b)) <= RTOL * max(np.max(np.abs(b)), 1.0)


@pytest.mark.parametrize("arm", [a[0] for a in ARMS])
def test_prediction_equals_pinocchio_rollout_on_every_arm(arm):
    """The rollout's own (structure-of-arrays) dynamics against Pinocchio's ABA, on
    arms with continuous joints and other joint axes than the Panda's."""
    tw = twin(arm)
    robot, n = tw.robot, tw.robot.nq
    rng = np.random.default_rng(11)
    lo = np.where(np.isfinite(robot.q_min), robot.q_min, -np.pi)
    hi = np.where(np.isfinite(robot.q_max), robot.q_max, np.pi)
    q0 = rng.uniform(lo + 0.1, hi - 0.1)
    # Gains from each joint's own inertia at q0, damped lightly enough (ζ ≈ 0.5) that
    # 1 ms symplectic Euler stays stable over the whole range, where the coupled
    # inertias get smaller (the construction refuses gains that are not: the Kinova's
    # joint 4 with the arm folded).
    m_diag = np.diag(robot.mass_matrix(q0))
    cfg = erg.Config().updated({"gains": {"kp": 100.0 * m_diag, "kd": 10.0 * m_diag}, "terminal": {"energy_max": 1.0}})
    dsm = erg.DynamicSafetyMargin(robot, None, cfg)
    dq0, q_v = rng.uniform(-1.0, 1.0, n), q0 + rng.uniform(-0.4, 0.4, n)
    t, Q, DQ, TAU = dsm.predict(q0, dq0, q_v)
    kp, kd, dt = cfg.gains.kp, cfg.gains.kd, cfg.prediction.dt
    q, dq = q0.copy(), dq0.copy()
    for k in range(len(t)):
        qp = tw.q_pin(q)
        tau = kp * (q_v - q) - kd * dq + tw.v_erg(pin.computeGeneralizedGravity(tw.model, tw.data, qp))
        for a, b in ((Q[k], q), (DQ[k], dq), (TAU[k], tau)):
            assert np.max(np.abs(a - b)) <= RTOL * max(np.max(np.abs(b)), 1.0), (arm, k)
        ddq = tw.v_erg(pin.aba(tw.model, tw.data, qp, tw.v_pin(dq), tw.v_pin(tau)))
        dq = dq + dt * ddq
        q = q + dt * dq
    assert np.max(np.abs(Q[-1] - q0)) > 0.05  # it moved


def test_fast_never_above_exact(robot):
    scene, _ = scene_and_obstacles("benchmark")
    exact = erg.DynamicSafetyMargin(robot, scene, config())
    fast = erg.DynamicSafetyMargin(robot, scene, config(prediction={"mode": "fast", "distance_stride": 10}))
    rng = np.random.default_rng(9)
    positive = 0
    for _ in range(1000):
        q, dq, q_v = random_case(robot, rng, spread=0.6)
        dq *= 0.1
        q_v = q + 0.2 * (q_v - q)
        e, f = exact.evaluate(q, dq, q_v), fast.evaluate(q, dq, q_v)
        assert f <= e
        for c in ("obstacles", "self_collision"):
            assert fast.info["classes"][c] <= exact.info["classes"][c]
        for c in ("torque", "joint_position", "joint_speed", "ee_linear_speed", "terminal"):
            assert fast.info["classes"][c] == exact.info["classes"][c]
        positive += e > 0
    assert positive > 100  # the comparison is not all zeros


# The person of the benchmark scene brought 0.4 m closer and 0.3 m lower, within reach.
_NEAR = (-0.4, 0.0, -0.3)


def _human_scene(limb_speed=0.0, sphere_speed=0.0, near=_NEAR):
    """The floor, sphere_a with a speed bound and the benchmark person as a person (the
    humans class, moved by ``near``); and the matching reference obstacle list."""
    scene = erg.Scene()
    keep = [dict(o, speed=sphere_speed) if o["name"] == "sphere_a" else o
            for o in benchmark.OBSTACLES if o["name"] in ("floor", "sphere_a")]
    benchmark.populate(scene, keep)
    person = erg.Human(erg.Human.from_benchmark().keypoints + near)
    pid = scene.add_human(person, speed=limb_speed)
    limbs = {o["id"]: o for o in scene.obstacles()}
    humans = [dict(limbs[i], speed=limb_speed, exempt=()) for i in scene.human_shapes(pid)]
    return scene, keep + humans


@pytest.mark.parametrize("approach_speed, limb_speed, sphere_speed", [(0.0, 0.0, 0.0), (1.6, 0.0, 0.0),
                                                                      (0.8, 0.3, 0.0), (0.0, 0.0, 0.5)])
def test_humans_class_and_speed_growth_equal_reference(robot, reference, approach_speed, limb_speed, sphere_speed):
    """The humans class (v_h = approach_speed on top of each limb's own speed=) and the
    obstacles' speed= growth, against the reference; the person is near enough that the
    humans class limits Δ in some cases (0.2 s horizon: the reference is slow)."""
    scene, obstacles = _human_scene(limb_speed, sphere_speed)
    # Softer gains than the defaults: with the stiff default kp these random states drive
    # the predicted joint speeds to their limits, and joint_speed would limit every case.
    cfg = config(prediction={"horizon": 0.2, "mode": "exact"},
                 gains={"kp": [120.0, 120.0, 120.0, 100.0, 50.0, 45.0, 15.0],
                        "kd": [20.0, 30.0, 20.0, 20.0, 3.0, 3.0, 1.0]},
                 humans={"approach_speed": approach_speed, "kappa": 5.0}, obstacles={"kappa": 5.0})
    dsm = erg.DynamicSafetyMargin(robot, scene, cfg)
    rng = np.random.default_rng(21)
    limited = set()
    for _ in range(6):
        q, dq, q_v = random_case(robot, rng)
        dsm.evaluate(q, dq, q_v)
        ref = reference.evaluate(q, dq, q_v, obstacles, cfg)
        assert math.isfinite(ref["classes"]["humans"]) and math.isfinite(ref["classes"]["obstacles"])
        assert_same(dsm.info, ref)
        limited.add(ref["limiting_class"])
    assert ("obstacles" if sphere_speed > 0 else "humans") in limited, limited


def test_human_approach_speed_shrinks_margin(robot):
    """v_h lowers the humans class by κ_h · v_h · t at the limiting sample (the person is
    still and far: the minimum sits at the last sample, t = T)."""
    scene, _ = _human_scene(near=(0.0, 0.0, 0.0))
    q = np.array(benchmark.Q_START)
    base = config(obstacles={"kappa": 0.01}, humans={"kappa": 1.0})
    still = erg.DynamicSafetyMargin(robot, scene, base)
    still.evaluate(q, np.zeros(7), q)
    moving = erg.DynamicSafetyMargin(robot, scene, base.updated({"humans": {"approach_speed": 1.6}}))
    moving.evaluate(q, np.zeros(7), q)
    h0, h1 = still.info["classes"]["humans"], moving.info["classes"]["humans"]
    assert math.isfinite(h0) and h0 > 0
    assert h1 == pytest.approx(h0 - 1.0 * 1.6 * base.prediction.horizon, abs=1e-9)
    assert moving.info["classes"]["obstacles"] == still.info["classes"]["obstacles"]


def _full_speed_case(robot, rng):
    q = np.clip(np.array(benchmark.Q_START) + rng.uniform(-0.5, 0.5, 7), robot.q_min + 0.05, robot.q_max - 0.05)
    dq = rng.uniform(-1.0, 1.0, 7) * robot.dq_max * rng.choice([0.3, 0.6, 0.9])
    # ±0.1 rad of reference offset: K_P (q_v − q) then stays within ~40 N·m of the
    # 87 N·m limits with the default kp (400 N·m/rad on joint 1), so Δ is not all torque
    q_v = np.clip(q + rng.uniform(-0.1, 0.1, 7), robot.q_min, robot.q_max)
    return q, dq, q_v


@pytest.mark.parametrize("stride", [1, 3, 10, 25])
def test_fast_never_above_exact_at_full_speed(robot, stride):
    """Joint speeds up to 90 % of their limits and several strides: fast Δ ≤ exact Δ and,
    class by class, fast ≤ exact for the distance classes (the others equal); Δ is
    positive in many cases and the fast one is not vacuous (≥ half the exact one in most)."""
    scene, _ = scene_and_obstacles("benchmark")
    # the non-distance classes loosened, so that Δ is positive in many cases and the
    # distance classes are what it depends on
    loose = {"terminal": {"energy_max": 1e3}, "ee_speed": {"v_max": 10.0, "omega_max": 20.0}}
    exact = erg.DynamicSafetyMargin(robot, scene, config(**loose))
    fast = erg.DynamicSafetyMargin(robot, scene, config(prediction={"mode": "fast", "distance_stride": stride}, **loose))
    rng = np.random.default_rng(100 + stride)
    positive = close = 0
    for _ in range(150):
        q, dq, q_v = _full_speed_case(robot, rng)
        e, f = exact.evaluate(q, dq, q_v), fast.evaluate(q, dq, q_v)
        assert f <= e
        for c in ("obstacles", "self_collision"):
            assert fast.info["classes"][c] <= exact.info["classes"][c], c
        for c in ("torque", "joint_position", "joint_speed", "ee_linear_speed", "terminal"):
            assert fast.info["classes"][c] == exact.info["classes"][c], c
        positive += e > 0
        close += e > 0 and f >= 0.5 * e
    # (stride 25 at these speeds: the carried bound is loose, fast Δ is mostly far below)
    assert positive >= 10 and close >= (0.5 * positive if stride <= 10 else 1), (positive, close)


def _point_speeds(ref, q, dq, rng, per_shape=10):
    """Speeds of random points on the surface of every reference capsule (Pinocchio)."""
    model, data = ref.model, ref.data
    pin.forwardKinematics(model, data, q, dq)
    out = []
    for sh in ref.shapes:
        if sh.joint == 0:
            continue
        s = rng.uniform(0, 1, (per_shape, 1))
        u = rng.normal(size=(per_shape, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        local = sh.p0 + s * (sh.p1 - sh.p0) + sh.radius * u
        M = data.oMi[sh.joint]
        v = pin.getVelocity(model, data, sh.joint, pin.LOCAL_WORLD_ALIGNED)
        arm = local @ M.rotation.T  # world offsets from the joint origin
        out.append(np.linalg.norm(v.linear + np.cross(v.angular, arm), axis=1))
    return np.concatenate(out)


def test_fast_mode_lever_arms_bound_point_speeds(robot, reference):
    """The lever arms the fast mode carries its bounds with: ‖ṗ‖ ≤ Σ_j r_j |q̇_j| for
    points on every robot shape, speeds from Pinocchio's Jacobians, at random states."""
    dsm = erg.DynamicSafetyMargin(robot, None, config())
    lever = np.asarray(dsm._core.lever)
    assert lever.shape == (7,) and np.all(np.isfinite(lever)) and np.all(lever > 0)
    rng = np.random.default_rng(31)
    tightest = 0.0
    for _ in range(300):
        q = rng.uniform(robot.q_min, robot.q_max)
        dq = rng.uniform(-1, 1, 7) * robot.dq_max
        speeds = _point_speeds(reference, q, dq, rng)
        bound = lever @ np.abs(dq)
        assert speeds.max() <= bound * (1 + 1e-12), (speeds.max(), bound)
        tightest = max(tightest, speeds.max() / bound)
    assert tightest > 0.4  # a meaningful bound, not a vacuous one


@pytest.mark.parametrize("which", ["benchmark", "free"])
def test_auto_energy_threshold_is_sound(robot, which):
    """Configurations inside the sublevel set {E ≤ E_max} (the q-part: ½ eᵀ K_P e ≤ E_max,
    sampled inside and on its boundary) respect joint ranges, obstacles and self
    distances, judged by coal (free space: the threshold comes from the self pairs)."""
    scene, obstacles = scene_and_obstacles("benchmark") if which == "benchmark" else (None, [])
    cfg = erg.Config()  # energy_max = "auto"
    dsm = erg.DynamicSafetyMargin(robot, scene, cfg)
    kp = cfg.gains.kp
    monitor = SafetyMonitor()
    rng = np.random.default_rng(3)
    centres = [np.array(benchmark.Q_START)] + [random_case(robot, rng, spread=0.8)[0] for _ in range(5)]
    checked = 0
    tight = math.inf
    for q_v in centres:
        dsm.evaluate(q_v, np.zeros(7), q_v)
        e_max = dsm.info["energy_max"]
        assert dsm.info["energy_terminal"] == 0.0
        if e_max == 0.0:  # q_v itself too close to something: nothing to check
            continue
        assert e_max < math.inf
        checked += 1
        d0 = monitor.exact_min(q_v, obstacles, "obstacles") if obstacles else math.inf
        s0 = monitor.exact_min(q_v, [], None)
        for i in range(150):
            e = rng.normal(size=7)
            scale = 1.0 if i % 3 == 0 else rng.uniform(0, 1) ** 0.2  # a third on the boundary
            e *= math.sqrt(2 * e_max / (e @ (kp * e))) * scale
            q = q_v - e
            assert np.all(q >= robot.q_min + cfg.joint_position.delta - 1e-12)
            assert np.all(q <= robot.q_max - cfg.joint_position.delta + 1e-12)
            if obstacles:
                d = monitor.exact_min(q, obstacles, "obstacles")
                assert d >= cfg.obstacles.delta - 1e-9, (d, e_max)
                tight = min(tight, (d - cfg.obstacles.delta) / (d0 - cfg.obstacles.delta))
            s_d = monitor.exact_min(q, [], None)
            assert s_d >= cfg.self_collision.delta - 1e-9, (s_d, e_max)
            if not obstacles:
                tight = min(tight, (s_d - cfg.self_collision.delta) / (s0 - cfg.self_collision.delta))
    assert checked >= 3
    assert tight < 0.98  # the samples do move the distances towards the margin


def test_bad_input_leaves_no_trace(robot):
    dsm = erg.DynamicSafetyMargin(robot, None, config())
    q = np.array(benchmark.Q_START)
    good = dsm.evaluate(q, np.zeros(7), q)
    info = dsm.info
    for bad in (np.zeros(6), np.full(7, np.nan), "x"):
        with pytest.raises(ValueError):
            dsm.evaluate(bad, np.zeros(7), q)
        with pytest.raises(ValueError):
            dsm.evaluate(q, np.zeros(7), bad)
    assert dsm.info is info
    assert dsm.evaluate(q, np.zeros(7), q) == good


def test_config_mismatch_is_refused(robot):
    with pytest.raises(ValueError, match="kp"):
        erg.DynamicSafetyMargin(robot, None, erg.Config(gains={"kp": [1.0] * 6, "kd": [1.0] * 6}))


def test_moving_obstacles_exact_mode_equals_reference(robot, reference, speed=1.5):
    """Every obstacle of the benchmark scene with a speed bound (every distance shrinking by
    speed · t): the exact mode's pair screen must carry each pair's lower bound down at
    that speed too, or it skips a pair whose distance has come below the running minimum
    and Δ is above the definition. Against the reference, obstacle classes limiting."""
    obstacles = [dict(o, group="obstacles", speed=speed) for o in benchmark.OBSTACLES]
    scene = erg.Scene()
    benchmark.populate(scene, obstacles)
    cfg = config(obstacles={"kappa": 50.0})
    dsm = erg.DynamicSafetyMargin(robot, scene, cfg)
    rng = np.random.default_rng(31)
    limited = 0
    for _ in range(15):
        q, dq, q_v = random_case(robot, rng, spread=0.6)
        dsm.evaluate(q, dq, q_v)
        ref = reference.evaluate(q, dq, q_v, obstacles, cfg)
        assert_same(dsm.info, ref)
        limited += ref["limiting_class"] == "obstacles"
    assert limited >= 3, limited
