"""The navigation field (docs/method.md §5) and the governor's contract outside the closed loop."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import erg
from erg import benchmark, scenes
from erg.navigation import NavigationField, attraction, circulation, distance_repulsion, joint_range_repulsion

# The pair class code of self-collision pairs (robot.distances()["kind"]).
SELF = erg._core.PAIR_CLASSES.index("self_collision")

ROBOT = erg.panda()
CFG = erg.Config()
Q_START = np.array(benchmark.Q_START)


def random_configs(n, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(ROBOT.q_min, ROBOT.q_max, size=(n, ROBOT.nq))


# -- the parts, against their formulas -----------------------------------------------------


def test_attraction_is_unit_far_and_proportional_near():
    q_v = np.zeros(7)
    far = np.full(7, 1.0)
    np.testing.assert_allclose(np.linalg.norm(attraction(q_v, far, 0.05)), 1.0)
    near = np.full(7, 0.001)
    np.testing.assert_allclose(attraction(q_v, near, 0.05), near / 0.05)
    np.testing.assert_array_equal(attraction(q_v, q_v, 0.05), 0.0)


def test_joint_range_repulsion_formula():
    lo, hi = ROBOT.q_min, ROBOT.q_max
    zq, dq = 0.3, 0.05
    q = (lo + hi) / 2
    np.testing.assert_array_equal(joint_range_repulsion(q, lo, hi, zq, dq), 0.0)
    q_low = lo + dq  # at the static margin: 1, pushing up
    np.testing.assert_allclose(joint_range_repulsion(q_low, lo, hi, zq, dq), 1.0)
    q_high = hi - 0.2  # inside the influence margin of the upper limit
    np.testing.assert_allclose(joint_range_repulsion(q_high, lo, hi, zq, dq), -(zq - 0.2) / (zq - dq))


def test_repulsion_matches_a_loop_over_pairs():
    """Vectorized field == the definition written pair by pair, with the class margins and
    with the margins relative to the target."""
    scene, _ = scenes.benchmark_scene()
    groups = {o["id"]: o["group"] for o in scene.obstacles()}
    assert "humans" in groups.values()
    fixed = CFG.updated({"navigation": {"target_relative": False}})
    for cfg in (fixed, CFG):
        field = NavigationField(ROBOT, scene, cfg)
        for q_v in [Q_START, *random_configs(20, 0)]:
            value = field.evaluate(q_v, Q_START)
            pairs = ROBOT.distances(q_v, scene)
            expected = np.zeros(7)
            for j, (kind, other, d, g) in enumerate(zip(pairs["kind"], pairs["other"], pairs["distance"], pairs["gradient"])):
                table = CFG.self_collision if kind == SELF else getattr(CFG, groups[other])
                zeta = _pair_margin(j, kind, other, q_v, Q_START, scene, groups, cfg)
                if d < zeta and np.linalg.norm(g) > 0:
                    expected += (zeta - d) / (zeta - table.delta) * g / np.linalg.norm(g)
            np.testing.assert_allclose(value.repulsion, expected, atol=1e-12)
            np.testing.assert_allclose(
                value.rho, value.scale * (value.attraction + value.joint_range + value.repulsion + value.circulation)
            )


def _pair_margin(j, kind, other, q_v, q_r, scene, groups, cfg):
    """ζ_j of pair j (in ``robot.distances`` order) at q_v for the target q_r, from the
    navigation module's definition."""
    group = "self_collision" if kind == SELF else groups[other]
    table = getattr(cfg, group)
    d_r = ROBOT.distances(q_r, scene)["distance"][j]
    if not cfg.navigation.target_relative or d_r < table.delta:
        return table.zeta
    zeta = min(table.zeta, max(d_r, table.delta + 1e-3))
    if zeta < table.zeta:
        g = ROBOT.distances(q_v, scene)["gradient"][j]
        reach = max(np.linalg.norm(q_r - q_v) - cfg.navigation.eta, 0.0)
        zeta = min(table.zeta, zeta + cfg.navigation.margin_growth * np.linalg.norm(g) * reach)
    return zeta


def _joint_margins(q_r, cfg):
    """(ζ_lo, ζ_hi) per joint for the target q_r, from the definition."""
    nav = cfg.navigation
    out = []
    for clearance in (q_r - ROBOT.q_min, ROBOT.q_max - q_r):
        out.append([min(nav.zeta_q, max(c, nav.delta_q + 1e-3)) if nav.target_relative and c >= nav.delta_q
                    else nav.zeta_q for c in clearance])
    return out


def _field_by_definition(q_v, q_r, scene, groups, cfg):
    """ρ written out term by term from the navigation module's definition (docs/method.md §5 with
    margins relative to the target and the speed factor σ), pair by pair and joint by joint.
    Returns ρ, ρ_circ and the active constraints' unit normals."""
    nav = cfg.navigation
    e = q_r - q_v
    att = e / max(np.linalg.norm(e), nav.eta)
    joint, rows = np.zeros(7), []
    z_lo, z_hi = _joint_margins(q_r, cfg)
    for i in range(7):
        low, high = q_v[i] - ROBOT.q_min[i], ROBOT.q_max[i] - q_v[i]
        joint[i] = max(z_lo[i] - low, 0.0) / (z_lo[i] - nav.delta_q) - max(z_hi[i] - high, 0.0) / (z_hi[i] - nav.delta_q)
        if low < z_lo[i] or high < z_hi[i]:
            rows.append(np.eye(7)[i])
    pairs = ROBOT.distances(q_v, scene)
    rep, amplitudes, normals = np.zeros(7), [], []
    for j, (kind, other, d, g) in enumerate(zip(pairs["kind"], pairs["other"], pairs["distance"], pairs["gradient"])):
        table = cfg.self_collision if kind == SELF else getattr(cfg, groups[other])
        zeta = _pair_margin(j, kind, other, q_v, q_r, scene, groups, cfg) if d < table.zeta else table.zeta
        if d < zeta:
            amplitudes.append((zeta - d) / (zeta - table.delta))
            n = g / np.linalg.norm(g) if np.linalg.norm(g) > 1e-12 else np.zeros(7)
            rep += amplitudes[-1] * n
            normals.append(n)
    circ = np.zeros(7)
    if amplitudes and nav.circulation > 0 and np.linalg.norm(att) > 0:
        n_mat = np.array(normals + rows)
        sv = np.linalg.svd(n_mat, compute_uv=False)
        if np.sum(sv > 1e-9 * sv[0]) < 7:
            t = att - np.linalg.pinv(n_mat, rcond=1e-9) @ (n_mat @ att)
            norm_att = np.linalg.norm(att)
            circ = nav.circulation * max(amplitudes) * norm_att * t / max(np.linalg.norm(t), 0.1 * norm_att)
    sigma = max(np.linalg.norm(e), nav.eta) / max(np.abs(e).max(), nav.eta)
    return sigma * (att + joint + rep + circ), circ, np.array(normals).reshape(-1, 7)


def test_field_matches_its_definition():
    """The whole field, circulation included, == the definition written out with loops, at
    random states and targets near and far (the benchmark scene, and free space)."""
    scene, _ = scenes.benchmark_scene()
    groups = {o["id"]: o["group"] for o in scene.obstacles()}
    cfg = CFG.updated({"navigation": {"circulation": 2.0}})
    rng = np.random.default_rng(7)
    circulating = 0
    for s in (scene, None):
        field = NavigationField(ROBOT, s, cfg)
        for i, q_v in enumerate(random_configs(200, 8)):
            q_r = q_v + rng.normal(0.0, 0.03 if i % 3 == 0 else 1.0, 7)
            value = field.evaluate(q_v, q_r)
            rho, circ, _ = _field_by_definition(q_v, q_r, s, groups, cfg)
            np.testing.assert_allclose(value.rho, rho, rtol=0, atol=1e-11)  # σ <= √7 scales the rounding
            np.testing.assert_allclose(value.circulation, circ, rtol=0, atol=1e-12)
            circulating += bool(np.any(circ))
    assert circulating > 50


def test_humans_use_their_own_margins():
    """Pairs of the humans class take [humans] ζ, δ: like the obstacle and self pairs, their
    margins are the target's clearance (nothing repels at the target), and with
    ``target_relative`` off each class's own (a stand-in robot whose pairs are at the same
    distances at q_v and q_r, to pin the numbers; every pair is asked for, in the core's
    fixed order). A pair the target violates keeps the class margin and is the held part."""

    class Robot:
        nq, q_min, q_max = 2, np.array([-3.0, -3.0]), np.array([3.0, 3.0])
        distance = np.array([0.1, 0.1, 0.03])

        def near_pairs(self, q, scene, zeta):
            np.testing.assert_array_equal(zeta, np.inf)
            return np.array([0, 1, 2]), self.distance, np.eye(3, 2), float(self.distance.min())

    ob, hu = CFG.obstacles, CFG.humans
    robot = Robot()
    field = NavigationField(robot, None, CFG)
    value = field.evaluate(np.zeros(2), np.zeros(2))
    assert not value.repulsion.any() and not value.held.any() and value.active_pairs == 0
    assert field.target_admissible and value.min_distance == 0.03
    # Just off the target (beyond η, where the margins grow back) each pair repels with its
    # own class's δ: ζ_j = d(q_r) + β‖∇d‖(‖e‖ − η).
    e = 0.01
    zeta_j = 0.1 + CFG.navigation.margin_growth * (e - CFG.navigation.eta)
    value = field.evaluate(np.array([0.0, e]), np.zeros(2))
    expected = [(zeta_j - 0.1) / (zeta_j - c.delta) for c in (ob, hu)]
    np.testing.assert_allclose(value.repulsion, expected, rtol=1e-12)
    assert not value.held.any()
    # A person within δ_h of the target: their pair is held (the target stays admissible:
    # they may walk off, and the governor does not land while the held pair repels).
    robot.distance = np.array([0.1, hu.delta / 2, 0.03])
    field = NavigationField(robot, None, CFG)
    value = field.evaluate(np.zeros(2), np.zeros(2))
    assert field.target_admissible
    np.testing.assert_allclose(value.held, [0.0, (hu.zeta - hu.delta / 2) / (hu.zeta - hu.delta)])
    np.testing.assert_array_equal(value.held, value.repulsion)
    robot.distance = np.array([0.1, 0.1, 0.03])
    fixed = CFG.updated({"navigation": {"target_relative": False}})
    value = NavigationField(robot, None, fixed).evaluate(np.zeros(2), np.zeros(2))
    expected = [(ob.zeta - 0.1) / (ob.zeta - ob.delta), (hu.zeta - 0.1) / (hu.zeta - hu.delta)]
    np.testing.assert_allclose(value.repulsion, expected)  # the self pair has no gradient
    np.testing.assert_array_equal(value.held, value.repulsion)
    assert value.active_pairs == 3


def test_target_relative_margins_vanish_at_admissible_targets():
    """At random admissible targets in the benchmark scene (inside influence margins
    included, the person's among them) the field at q_r is zero; just off the target it
    points back to it; at an inadmissible target the violated pairs keep repelling."""
    scene, _ = scenes.benchmark_scene()
    field = NavigationField(ROBOT, scene, CFG)
    rng = np.random.default_rng(3)
    inside = by_person = 0
    for q_r in random_configs(400, 11):
        cls, d, _, _ = ROBOT.near_pairs(q_r, scene, np.full(3, np.inf))
        delta = np.array([CFG.obstacles.delta, CFG.humans.delta, CFG.self_collision.delta])[cls]
        if not (d >= delta).all():
            continue
        field.set_target(q_r)
        assert field.target_admissible == bool(np.all(np.minimum(q_r - ROBOT.q_min, ROBOT.q_max - q_r) >= CFG.navigation.delta_q))
        if not field.target_admissible:
            continue
        zeta = np.array([CFG.obstacles.zeta, CFG.humans.zeta, CFG.self_collision.zeta])[cls]
        inside += bool((d < zeta).any())
        by_person += bool((d[cls == 1] < zeta[cls == 1]).any())
        value = field.evaluate(q_r, q_r)
        assert not value.rho.any() and value.active_pairs == 0
        e = rng.normal(0.0, 1e-4, 7)
        assert field.evaluate(q_r - e, q_r).rho @ e > 0.0  # towards the target
        if inside >= 20 and by_person >= 3:
            break
    assert inside >= 20 and by_person >= 3
    q_bad = Q_START.copy()
    q_bad[3] = ROBOT.q_max[3] + 0.1
    field.set_target(q_bad)
    assert not field.target_admissible
    assert field.evaluate(q_bad, q_bad).joint_range[3] < 0.0


def test_near_pairs_are_the_distances_within_their_class_margin():
    """``robot.near_pairs`` == ``robot.distances`` filtered by the class of each pair (from
    the scene's groups), in pair order, bit for bit; the minimum over every pair."""
    scene, _ = scenes.benchmark_scene()
    groups = {o["id"]: o["group"] for o in scene.obstacles()}
    codes = {"obstacles": 0, "humans": 1}
    zeta = np.array([CFG.obstacles.zeta, CFG.humans.zeta, CFG.self_collision.zeta])
    seen = np.zeros(3, dtype=int)
    for s in (scene, None):
        for q in [Q_START, *random_configs(100, 9)]:
            pairs = ROBOT.distances(q, s)
            cls = np.array([SELF if k == SELF else codes[groups[o]] for k, o in zip(pairs["kind"], pairs["other"])], dtype=np.int64)
            np.testing.assert_array_equal(pairs["kind"], cls)  # one set of class codes
            near = pairs["distance"] < zeta[cls]
            got_cls, got_d, got_g, got_min = ROBOT.near_pairs(q, s, zeta)
            np.testing.assert_array_equal(got_cls, cls[near])
            np.testing.assert_array_equal(got_d, pairs["distance"][near])
            np.testing.assert_array_equal(got_g, pairs["gradient"][near])
            assert got_g.shape == (near.sum(), 7) and got_min == pairs["distance"].min()
            seen += np.bincount(got_cls, minlength=3)
    assert np.all(seen > 0)  # every class was exercised


@pytest.mark.parametrize("zeta", [np.zeros(2), None, "abc", np.zeros((3, 1))])
def test_near_pairs_refuses_bad_margins(zeta):
    with pytest.raises(ValueError, match="zeta"):
        ROBOT.near_pairs(Q_START, None, zeta)


def test_one_distance_call_per_evaluation():
    scene, _ = scenes.benchmark_scene()

    class Counting:
        def __init__(self, robot):
            self.robot, self.calls = robot, []

        def __getattr__(self, name):
            self.calls.append(name)
            return getattr(self.robot, name)

    robot = Counting(ROBOT)
    field = NavigationField(robot, scene, CFG)
    field.set_target(Q_START + 0.3)
    robot.calls.clear()
    field.evaluate(Q_START, Q_START + 0.3)
    field.evaluate(Q_START, Q_START + 0.3)
    assert robot.calls == ["near_pairs", "near_pairs"]
    field.evaluate(Q_START, Q_START + 0.2)  # a new target: its margins are taken once
    assert robot.calls == ["near_pairs"] * 4
    scene.remove(scene.ids[0])  # the scene changed: again
    field.evaluate(Q_START, Q_START + 0.2)
    assert robot.calls == ["near_pairs"] * 6


def test_one_core_call_per_evaluation():
    """The core path: one crossing per evaluation; a new target or scene layout is found
    by the core (before any distance is computed) and costs the margins' near_pairs."""
    scene, _ = scenes.benchmark_scene()
    field = NavigationField(ROBOT, scene, CFG)
    calls = []

    class Spy:
        def __init__(self, target):
            self.target = target

        def __getattr__(self, name):
            calls.append(name)
            return getattr(self.target, name)

    field.robot, field._core = Spy(ROBOT), Spy(field._core)
    field.set_target(Q_START + 0.3)
    assert calls == ["near_pairs", "set_margins"]
    calls.clear()
    field.evaluate(Q_START, Q_START + 0.3)
    field.evaluate(Q_START, Q_START + 0.3)
    assert calls == ["evaluate", "evaluate"]
    calls.clear()
    field.evaluate(Q_START, Q_START + 0.2)  # a new target: its margins are taken once
    assert calls == ["evaluate", "near_pairs", "set_margins", "evaluate"]
    calls.clear()
    scene.remove(scene.ids[0])  # the scene changed: again
    field.evaluate(Q_START, Q_START + 0.2)
    assert calls == ["evaluate", "near_pairs", "set_margins", "evaluate"]


# -- circulation: never into an obstacle --------------------------------------------------


def test_circulation_never_points_into_an_active_obstacle():
    """∇d · ρ_circ >= 0 (in fact 0) for every pair within its influence margin, in the
    benchmark scene, at random configurations and targets (the active pairs from the
    field's definition)."""
    scene, _ = scenes.benchmark_scene()
    groups = {o["id"]: o["group"] for o in scene.obstacles()}
    cfg = CFG.updated({"navigation": {"circulation": 2.0}})
    field = NavigationField(ROBOT, scene, cfg)
    rng = np.random.default_rng(4)
    exercised = 0
    for q_v in random_configs(300, 5):
        q_r = rng.uniform(ROBOT.q_min, ROBOT.q_max)
        value = field.evaluate(q_v, q_r)
        grads = _field_by_definition(q_v, q_r, scene, groups, cfg)[2]
        circ = value.circulation
        if np.linalg.norm(circ) > 0:
            exercised += 1
        assert np.all(grads @ circ >= -1e-9 * np.linalg.norm(grads, axis=1) * np.linalg.norm(circ) - 1e-15)
    assert exercised > 50


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 12), st.integers(0, 2**32 - 1))
def test_circulation_is_tangent_to_every_constraint(m, seed):
    rng = np.random.default_rng(seed)
    normals = rng.standard_normal((m, 7))
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    att = rng.standard_normal(7)
    circ = circulation(att, normals, 1.5, 0.5)
    assert np.all(np.abs(normals @ circ) <= 1e-9 * max(np.linalg.norm(circ), 1.0))
    # parallel to the tangential part of the attraction: no new equilibria
    t = att - np.linalg.pinv(normals) @ (normals @ att)
    assert abs(np.linalg.norm(circ) * np.linalg.norm(t) - circ @ t) <= 1e-9 * max(np.linalg.norm(t), 1.0)


def test_circulation_escapes_a_near_saddle_and_vanishes_at_it():
    g = np.zeros(7)
    g[0] = 1.0
    att = -g.copy()
    att[1] = 0.05  # the attraction points almost straight into the obstacle
    circ = circulation(att, g[None, :], 1.0, 0.5)
    # the tangential part (0.05) is amplified to the circulation's ~0.5 · |att| / 0.1 · 0.05
    assert circ[1] > 0.2 and circ[0] == 0.0
    np.testing.assert_array_equal(circulation(-g, g[None, :], 1.0, 0.5), 0.0)
    np.testing.assert_array_equal(circulation(att, np.zeros((0, 7)), 1.0, 0.5), 0.0)
    np.testing.assert_array_equal(circulation(att, g[None, :], 0.0, 0.5), 0.0)


def test_distance_repulsion_amplitude_and_zero_gradients():
    amp, direction = distance_repulsion(np.array([[3.0, 4.0], [0.0, 0.0]]), np.array([0.01, 0.0]), 0.15, 0.01)
    np.testing.assert_allclose(amp, [1.0, 0.15 / 0.14])
    np.testing.assert_allclose(direction, [[0.6, 0.8], [0.0, 0.0]])


# -- the governor outside the loop ---------------------------------------------------------


@pytest.fixture
def gov():
    scene, _ = scenes.benchmark_scene()
    g = erg.Governor(ROBOT, scene, CFG)
    g.reset(Q_START)
    g.set_target(Q_START + 0.2)
    return g


def _state(g):
    return g.q_v, g.q_r


@pytest.mark.parametrize("bad", [np.zeros(6), np.full(7, np.nan), "abc", np.zeros((7, 1)), [1, 2, None, 4, 5, 6, 7]])
def test_bad_input_raises_and_keeps_state(gov, bad):
    before = _state(gov)
    with pytest.raises(ValueError):
        gov.step(bad, np.zeros(7), 1e-3)
    with pytest.raises(ValueError):
        gov.step(Q_START, bad, 1e-3)
    with pytest.raises(ValueError):
        gov.set_target(bad)
    with pytest.raises(ValueError):
        gov.set_target_pose(bad)
    for dt in (0.0, -1e-3, np.nan, "1"):
        with pytest.raises(ValueError):
            gov.step(Q_START, np.zeros(7), dt)
    for a, b in zip(before, _state(gov)):
        np.testing.assert_array_equal(a, b)


def test_non_rigid_pose_is_refused(gov):
    before = _state(gov)
    pose = ROBOT.frame_placement(Q_START, ROBOT.ee_frame)
    pose[:3, :3] *= 1.1
    with pytest.raises(ValueError, match="orthonormal"):
        gov.set_target_pose(pose)
    for a, b in zip(before, _state(gov)):
        np.testing.assert_array_equal(a, b)


def test_unreachable_pose_warns_and_targets_the_closest(gov):
    pose = np.eye(4)
    pose[:3, 3] = (3.0, 0.0, 0.5)
    with pytest.warns(RuntimeWarning, match="unreachable|not reached|closest"):
        result = gov.set_target_pose(pose)
    assert not result.reached
    np.testing.assert_array_equal(gov.q_r, result.q)
    assert gov.last_ik is result and gov.info["ik"] is result


def test_dsm_failure_leaves_q_v_alone(gov):
    before = gov.q_v

    def boom(*args):
        raise RuntimeError("DSM failed")

    gov.dsm.evaluate_with_field = boom
    with pytest.raises(RuntimeError):
        gov.step(Q_START, np.zeros(7), 1e-3)
    np.testing.assert_array_equal(gov.q_v, before)


def test_step_lands_on_the_target_instead_of_passing_it():
    g = erg.Governor(ROBOT, None, CFG.updated({"governor": {"dt_max": 1.0}}))  # a 1 s step
    g.reset(Q_START)
    target = Q_START.copy()
    target[0] += 0.01
    g.set_target(target)
    q_v = g.step(Q_START, np.zeros(7), 1.0)  # Δ·dt ≈ 1 rad ≫ the 0.01 rad left
    np.testing.assert_array_equal(q_v, target)
    assert g.info["at_target"]


def test_step_info_and_one_crossing(gov):
    """One step: one call into Rust (the field's evaluation and the DSM's together), and
    the torque at the step's q none (g(q) came with the step)."""
    calls = []
    robot, field = gov.field.robot, gov.field._core

    class Spy:
        def __init__(self, target, name=None):
            self.target, self.name = target, name

        def __getattr__(self, name):
            calls.append(self.name or name)
            return getattr(self.target, name)

    gov.field.robot = gov.dsm.robot = Spy(robot)
    gov.field._core = Spy(field, "field")
    core = gov.dsm._core

    class CoreSpy:
        def evaluate_with_field(self, spied, *args):
            calls.append("field and dsm")
            return core.evaluate_with_field(spied.target, *args)

    gov.dsm._core = CoreSpy()
    q_v = gov.step(Q_START, np.zeros(7), 1e-3)
    assert calls == ["field and dsm"]
    gov.torque(Q_START, np.zeros(7))
    assert calls == ["field and dsm"]
    gov.torque(Q_START + 0.01, np.zeros(7))  # another q: its own g(q)
    assert calls == ["field and dsm", "gravity"]
    info = gov.info
    assert info["delta"] >= 0.0
    # q_v ← q_v + dt·Δ·ρ; Q_START + 0.2 puts the hand 9 cm inside a sphere, and q_v does
    # not brake into an inadmissible target (it settles where ρ = 0 instead).
    assert not gov.field.target_admissible
    assert info["step_scale"] == 1.0
    np.testing.assert_allclose(q_v, Q_START + 1e-3 * info["delta"] * info["rho"], atol=1e-15)
    assert set(info["classes"]) >= {"torque", "joint_position", "obstacles", "self_collision", "terminal"}
    assert info["limiting_class"] in info["classes"]
    assert 0.0 < info["dsm_share"] <= 1.0 and info["compute_time"] > 0.0


@pytest.mark.parametrize("offset", [np.full(7, 0.02), np.eye(7)[0] * 0.3])
def test_step_brakes_into_an_admissible_target(offset):
    # Into an admissible target Δ is braked to √(2·a·|q_r − q_v|∞) (docs/method.md §3.3):
    # 0.02 rad away the brake binds (0.28 < Δ ≈ 1 rad/s), 0.3 rad away it does not (1.10).
    g = erg.Governor(ROBOT, scenes.benchmark_scene()[0], CFG)
    g.reset(Q_START)
    g.set_target(Q_START + offset)
    q_v = g.step(Q_START, np.zeros(7), 1e-3)
    info = g.info
    assert g.field.target_admissible and info["step_scale"] == 1.0 and not info["at_target"]
    far = np.abs(offset).max()
    brake = np.sqrt(2.0 * CFG.governor.deceleration * far)
    assert (brake < info["delta"]) == (far < 0.1)
    speed = min(info["delta"], brake)
    np.testing.assert_allclose(q_v, Q_START + 1e-3 * speed * info["rho"], atol=1e-15)


def test_step_info_is_the_steps_own(gov):
    """The info dict, built when read, describes its step: every documented entry, the
    field and the DSM as they were then (not as a later evaluation left them), the same
    dict at every read."""
    q_v_before = gov.q_v
    gov.step(Q_START, np.zeros(7), 1e-3)
    expected_field = gov.field.evaluate(q_v_before, gov.q_r)
    delta = gov.dsm.evaluate(Q_START, np.zeros(7), q_v_before)
    expected_dsm = dict(gov.dsm.info)
    gov.dsm.evaluate(Q_START + 0.1, np.full(7, 0.5), Q_START)  # another state: other details
    assert gov.dsm.info["classes"] != expected_dsm["classes"]
    info = gov.info
    assert info is gov.info
    assert set(info) == {"ok", "dt_used", "dt_clamped", "delta", "step_scale", "rho", "rho_parts", "rho_scale", "classes", "limiting_class",
                         "limiting_sample", "limiting_pair", "active_pairs", "min_distance", "at_target",
                         "target_admissible", "stalled", "compute_time", "dsm_time", "dsm_share"}
    assert info["delta"] == delta
    for key in ("classes", "limiting_class", "limiting_sample", "limiting_pair"):
        assert info[key] == expected_dsm[key], key
    np.testing.assert_array_equal(info["rho"], expected_field.rho)
    assert info["rho_scale"] == expected_field.scale
    for part, value in info["rho_parts"].items():
        np.testing.assert_array_equal(value, getattr(expected_field, part))
    assert info["active_pairs"] == expected_field.active_pairs
    assert info["min_distance"] == expected_field.min_distance
    assert info["at_target"] is False and info["stalled"] is False
    assert info["dsm_time"] <= info["compute_time"]
    gov.reset(Q_START)
    assert gov.info == {}


def test_torque_is_pd_plus_gravity(gov):
    q = Q_START + 0.01
    dq = np.full(7, 0.1)
    expected = CFG.gains.kp * (gov.q_v - q) - CFG.gains.kd * dq + ROBOT.gravity(q)
    np.testing.assert_allclose(gov.torque(q, dq), expected)


def test_exported():
    assert erg.Governor is erg.governor.Governor and "Governor" in erg.__all__
