"""The governor's real-time contract under loop conditions a user's integration meets: late
ticks, large tracking errors, a reset outside the ranges, a failed evaluation, gains whose
prediction diverges. Every case that once broke it is kept as a regression test, beside
property tests over any dt and state."""

from __future__ import annotations

import math
import re
import time
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import erg
from erg import benchmark, scenes
from erg.config import check_prediction_stable
from pin_models import ARMS, twin

ROBOT = erg.panda()
Q_START = np.array(benchmark.Q_START)
TAU_MAX = ROBOT.tau_max
DT_MAX = erg.Config().governor.dt_max
# A far target: the attraction is saturated, Δ is what the margins allow.
Q_FAR = np.clip(Q_START + np.array([1.2, 0.6, -1.0, 0.8, 1.5, -0.8, 1.4]), ROBOT.q_min + 0.1, ROBOT.q_max - 0.1)
SETTINGS = settings(derandomize=True, deadline=None, max_examples=100, database=None)


def governor(scene=None, config=None, target=Q_FAR, q=Q_START) -> erg.Governor:
    gov = erg.Governor(ROBOT, scene, config)
    gov.reset(q)
    gov.set_target(target)
    return gov


def move_bound(info: dict) -> float:
    """The largest |q_v change| a step may make, ∞-norm: dt_used·Δ·(σ|ρ_att| + σ|rest|),
    the attraction's part at most 1 (σ makes Δ the farthest joint's speed) and at most
    the way to q_r (where q_v lands)."""
    parts = info["rho_parts"]
    rest = parts["joint_range"] + parts["repulsion"] + parts["circulation"]
    return info["dt_used"] * info["delta"] * (1.0 + info["rho_scale"] * np.abs(rest).max())


# -- long ticks ---------------------------------------------------------------------------


@pytest.mark.parametrize("dt", [2.0, 1e6])
def test_a_long_tick_moves_q_v_as_a_dt_max_tick_does(dt):
    """dt = 2 s once jumped q_v 1.2 rad, and dt = 1e6 put it at −3.7e5 rad: now a late
    tick is the step of dt_max, exactly, and says so."""
    late, nominal = governor(), governor()
    q_v = late.step(Q_START, np.zeros(7), dt)
    np.testing.assert_array_equal(q_v, nominal.step(Q_START, np.zeros(7), DT_MAX))
    info = late.info
    assert info["ok"] and info["dt_clamped"] and info["dt_used"] == DT_MAX
    assert info["delta"] > 0.1  # the reference does move
    assert np.abs(q_v - Q_START).max() <= move_bound(info) + 1e-15
    assert np.abs(q_v - Q_START).max() < 0.05  # against the 1.2 rad of the unclamped step
    tau = late.torque(Q_START, np.zeros(7))
    assert np.all(np.abs(tau) <= TAU_MAX)


def test_a_tick_up_to_dt_max_runs_at_its_length():
    for dt in (1e-4, 1e-3, DT_MAX):
        gov = governor()
        gov.step(Q_START, np.zeros(7), dt)
        assert gov.info["dt_used"] == dt and not gov.info["dt_clamped"]


def test_dt_max_is_a_validated_config_key():
    cfg = erg.Config(governor={"dt_max": 0.01})
    assert cfg.governor.dt_max == 0.01
    gov = governor(config=cfg)
    gov.step(Q_START, np.zeros(7), 0.005)
    assert gov.info["dt_used"] == 0.005 and not gov.info["dt_clamped"]
    for bad in (0.0, -1e-3, float("nan"), float("inf"), "fast", True):
        with pytest.raises(ValueError, match=r"\[governor\] dt_max"):
            erg.Config(governor={"dt_max": bad})


@pytest.mark.parametrize("dt", [0.0, -1e-3, float("nan"), float("inf"), -float("inf"), True, "0.001", None, np.array([1e-3, 1e-3])])
def test_a_bad_dt_is_refused_and_changes_nothing(dt):
    gov = governor()
    gov.step(Q_START, np.zeros(7), 1e-3)
    before = (gov.q_v, gov.q_r, gov.info)
    with pytest.raises(ValueError, match="dt"):
        gov.step(Q_START, np.zeros(7), dt)
    np.testing.assert_array_equal(gov.q_v, before[0])
    np.testing.assert_array_equal(gov.q_r, before[1])
    assert gov.info is before[2]


# -- torque ---------------------------------------------------------------------------


def test_a_large_tracking_error_is_clipped_to_tau_max():
    """With q 0.4 rad from q_v the PD+g once commanded 1.6 × τ_max."""
    gov = governor()
    q, dq = Q_START + 0.4, np.zeros(7)
    raw = gov._kp * (gov.q_v - q) - gov._kd * dq + ROBOT.gravity(q)
    assert np.abs(raw / TAU_MAX).max() > 1.5  # the case itself
    tau = gov.torque(q, dq)
    clipped = np.abs(raw) > TAU_MAX
    np.testing.assert_array_equal(tau[clipped], np.sign(raw[clipped]) * TAU_MAX[clipped])
    np.testing.assert_array_equal(tau[~clipped], raw[~clipped])
    np.testing.assert_array_equal(gov.torque_clipped != 0.0, clipped)
    np.testing.assert_allclose(tau + gov.torque_clipped, raw, rtol=1e-15)
    # the next command in range reports no clipping
    tau = gov.torque(Q_START, np.zeros(7))
    assert not gov.torque_clipped.any()
    np.testing.assert_allclose(tau, ROBOT.gravity(Q_START), atol=1e-12)


def test_an_infinite_command_is_clipped_and_a_returned_copy_cannot_change_the_report():
    gov = governor()
    with np.errstate(over="ignore"):
        tau = gov.torque(Q_START, np.full(7, 1e308))  # −K_D·dq: −inf, or −1e308 for kd = 1
    np.testing.assert_array_equal(tau, -TAU_MAX)
    assert np.all(gov.torque_clipped <= -1e307)
    report = gov.torque_clipped
    report[:] = 0.0
    assert gov.torque_clipped.all()


# -- reset ------------------------------------------------------------------------------


@pytest.mark.parametrize("joint", range(7))
@pytest.mark.parametrize("side", ["min", "max"])
def test_reset_outside_a_range_is_refused_and_changes_nothing(joint, side):
    gov = governor()
    gov.step(Q_START, np.zeros(7), 1e-3)
    before = (gov.q_v, gov.q_r, gov.info)
    q = Q_START.copy()
    q[joint] = ROBOT.q_min[joint] - 1e-9 if side == "min" else ROBOT.q_max[joint] + 1e-9
    with pytest.raises(ValueError, match=rf"q\[{joint}\].*{ROBOT.joint_names[joint]}.*outside its range"):
        gov.reset(q)
    np.testing.assert_array_equal(gov.q_v, before[0])
    np.testing.assert_array_equal(gov.q_r, before[1])
    assert gov.info is before[2]


def test_reset_within_delta_of_a_limit_warns_that_the_reference_holds():
    """Accepted (the arm is where it is), but Δ is 0 there: said, not silent."""
    gov = erg.Governor(ROBOT, None)
    delta = gov.config.joint_position.delta
    q = Q_START.copy()
    q[0] = ROBOT.q_max[0]  # on the limit: inside the closed range
    with pytest.warns(RuntimeWarning, match=r"q\[0\].*Δ stays 0"):
        gov.reset(q)
    gov.set_target(Q_START)
    gov.step(q, np.zeros(7), 1e-3)
    assert gov.info["delta"] == 0.0 and np.array_equal(gov.q_v, q)
    q[0] = ROBOT.q_max[0] - 1.5 * delta
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gov.reset(q)


# -- failed steps ---------------------------------------------------------------------------


# What the step calls of each part: the DSM's one call into the core, which evaluates the
# field through the field's margins check.
STEP_CALLS = {"dsm": "evaluate_with_field", "field": "with_margins"}


@pytest.mark.parametrize("part", ["dsm", "field"])
@pytest.mark.parametrize("read_before", [False, True])
def test_a_failed_step_is_marked_in_info_and_q_v_holds(part, read_before):
    gov = governor()
    gov.step(Q_START, np.zeros(7), 1e-3)
    if read_before:
        assert gov.info["ok"]
    q_v = gov.q_v

    def boom(*args):
        raise RuntimeError(f"{part} failed")

    setattr(getattr(gov, part), STEP_CALLS[part], boom)
    with pytest.raises(RuntimeError, match=f"{part} failed"):
        gov.step(Q_START, np.zeros(7), 1e-3)
    info = gov.info
    assert info["ok"] is False and info["error"] == f"RuntimeError: {part} failed"
    assert "delta" not in info and "rho" not in info  # not the previous step's data
    np.testing.assert_array_equal(gov.q_v, q_v)
    delattr(getattr(gov, part), STEP_CALLS[part])  # the class's method again
    gov.step(Q_START, np.zeros(7), 1e-3)
    assert gov.info["ok"] and gov.info["delta"] > 0.0


# -- gains whose prediction diverges ------------------------------------------------------------

KD_UNSTABLE = np.array([20.0, 30.0, 20.0, 20.0, 3.0, 3.0, 14.0])


@pytest.mark.parametrize("build", [erg.DynamicSafetyMargin, erg.Governor])
def test_gains_whose_prediction_diverges_are_refused_naming_the_gain_and_its_bound(build):
    """kd₇ = 14 at dt = 1 ms once made every evaluation raise "mass matrix is not positive
    definite"; now the construction refuses it, and the bound it names is kept."""
    cfg = erg.Config(gains={"kd": KD_UNSTABLE})
    with pytest.raises(ValueError, match=r"(?s)\[gains\] kd\[6\] = 14 .*panda_joint7.*dt = 0.001") as err:
        build(ROBOT, None, cfg)
    bound = float(re.search(r"kd\[6\] must be below ([0-9.e+-]+)", str(err.value)).group(1))
    assert 1.0 < bound < 14.0
    build(ROBOT, None, erg.Config(gains={"kd": np.r_[KD_UNSTABLE[:6], bound]}))  # passes
    with pytest.raises(ValueError, match=r"kd\[6\]"):
        build(ROBOT, None, erg.Config(gains={"kd": np.r_[KD_UNSTABLE[:6], 1.02 * bound]}))


def test_the_refused_gains_do_break_the_prediction():
    """Not a spurious refusal: the same gains, past the check, blow the rollout up (the
    core then reports the diverged class, Δ = 0); the defaults from the same state do not."""
    core = erg._core.Dsm(ROBOT, None, erg.Config(gains={"kd": KD_UNSTABLE}).to_dict())
    report = core.evaluate(Q_START, np.full(7, 0.01), Q_START, False)
    assert report["delta"] == 0.0 and report["limiting_class"] == "diverged"
    assert 0 < report["limiting_sample"] < report["horizon_samples"] - 1
    assert math.isnan(report["energy_terminal"])
    stable = erg._core.Dsm(ROBOT, None, erg.Config().to_dict()).evaluate(Q_START, np.full(7, 0.01), Q_START, False)
    assert stable["classes"]["diverged"] == math.inf and math.isfinite(stable["energy_terminal"])


def test_a_stiffness_too_high_for_dt_names_kp():
    kp = np.array(erg.Config().gains.kp)
    kp[6] = 1e5
    with pytest.raises(ValueError, match=r"(?s)\[gains\] kp\[6\] = 100000 N·m/rad .*kp\[6\] must be below [0-9]+ N·m/rad") as err:
        erg.Governor(ROBOT, None, erg.Config(gains={"kp": kp}))
    # the bound it names is kept (rounded down to three significant digits)
    bound = float(re.search(r"kp\[6\] must be below ([0-9.e+-]+)", str(err.value)).group(1))
    assert 1e3 < bound < 1e5
    erg.Governor(ROBOT, None, erg.Config(gains={"kp": np.r_[kp[:6], bound]}))
    with pytest.raises(ValueError, match=r"kp\[6\]"):
        erg.Governor(ROBOT, None, erg.Config(gains={"kp": np.r_[kp[:6], 1.5 * bound]}))
    # the same stiffness is stable with a finer prediction step
    erg.Governor(ROBOT, None, erg.Config(gains={"kp": kp}, prediction={"dt": 2e-4}))


def test_several_gains_too_large_are_listed():
    kd = np.array([200.0, 300.0, 200.0, 200.0, 30.0, 30.0, 10.0])
    with pytest.raises(ValueError, match=r"too large on their own: kd\[0\] = 200 \(must be below [0-9.]+\), kd\[2\].*kd\[4\].*kd\[6\]"):
        erg.Governor(ROBOT, None, erg.Config(gains={"kd": kd}))


def arm_config(robot):
    """The gains tests/test_dsm.py gives every arm."""
    n = robot.nq
    lo = np.where(np.isfinite(robot.q_min), robot.q_min, -np.pi)
    hi = np.where(np.isfinite(robot.q_max), robot.q_max, np.pi)
    q0 = np.random.default_rng(11).uniform(lo + 0.1, hi - 0.1)
    m_diag = np.diag(robot.mass_matrix(q0))
    assert m_diag.size == n
    return erg.Config().updated({"gains": {"kp": 100.0 * m_diag, "kd": 10.0 * m_diag}})


def test_default_gains_are_accepted_quickly():
    cfg = erg.Config()
    times = []
    for _ in range(5):
        start = time.perf_counter()
        cfg.check_robot(ROBOT)
        times.append(time.perf_counter() - start)
    assert min(times) < 0.05
    for name, *_ in ARMS:
        robot = twin(name).robot
        arm_config(robot).check_robot(robot)


@SETTINGS
@given(
    n=st.integers(1, 7),
    seed=st.integers(0, 2**32 - 1),
    scale=st.floats(0.01, 0.99),  # at φ = 4 exactly a Jordan block sits on −1
    split=st.floats(0.0, 1.0),
)
def test_the_stability_condition_is_sufficient(n, seed, scale, split):
    """dt²·λ_max(K_P, M) + 2·dt·λ_max(K_D, M) < 4 ⇒ the linearised symplectic Euler step
    of q̈ = −M⁻¹(K_P e + K_D ė) has spectral radius < 1, for any SPD M and diagonal
    gains (the Rayleigh-quotient argument of check_prediction_stable)."""
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, n))
    mass = a @ a.T + 1e-3 * np.eye(n)
    kp, kd = rng.uniform(0.1, 10.0, n), rng.uniform(0.1, 10.0, n)
    dt = 1.0
    l_inv = np.linalg.inv(np.linalg.cholesky(mass))
    lam = lambda k: np.linalg.eigvalsh((l_inv * k) @ l_inv.T)[-1]  # noqa: E731
    # scale the gains to φ = 4·scale, split between the two terms
    kp *= 4.0 * scale * split / (dt * dt * lam(kp))
    kd *= 4.0 * scale * (1.0 - split) / (2.0 * dt * lam(kd)) + 1e-12
    a_m, b_m = np.linalg.solve(mass, np.diag(kp)), np.linalg.solve(mass, np.diag(kd))
    eye = np.eye(n)
    step = np.block([[eye - dt * dt * a_m, dt * (eye - dt * b_m)], [-dt * a_m, eye - dt * b_m]])
    assert np.abs(np.linalg.eigvals(step)).max() < 1.0 + 1e-9


def test_the_stability_condition_is_necessary_for_one_joint():
    """Beyond it a single joint's prediction diverges, so the check refuses no more than
    it must where one joint dominates (the Panda's wrist)."""

    class OneJoint:
        nq, joint_names = 1, ["j"]

        @staticmethod
        def mass_matrix(q):
            return np.array([[0.01]])

    for kd, ok in ((19.9, True), (20.1, False)):  # 2·dt·kd/m < 4 ⇔ kd < 20 (kp ≈ 0)
        cfg = erg.Config(gains={"kp": [1e-6], "kd": [kd]})
        if ok:
            check_prediction_stable(cfg.gains, 1e-3, OneJoint, np.array([-1.0]), np.array([1.0]))
        else:
            with pytest.raises(ValueError, match=r"kd\[0\]"):
                check_prediction_stable(cfg.gains, 1e-3, OneJoint, np.array([-1.0]), np.array([1.0]))
        # the scalar step itself: x' = x + dt·v', v' = v − dt·(kp x + kd v)/m
        x, v, dt, m = 1.0, 1.0, 1e-3, 0.01
        for _ in range(3000):
            v -= dt * (1e-6 * x + kd * v) / m
            x += dt * v
        assert (abs(x) + abs(v) < 10.0) == ok


# -- properties over any dt and state ------------------------------------------------------------

SCENE, _ = scenes.benchmark_scene()
GOV = governor(SCENE)
CLOSE = governor(SCENE)  # the same step at dt_max, for comparison

unit = st.floats(-1.0, 1.0)
configs = st.lists(unit, min_size=7, max_size=7).map(
    lambda u: np.clip(Q_START + 0.6 * np.array(u), ROBOT.q_min, ROBOT.q_max)
)
speeds = st.lists(st.floats(-3.0, 3.0), min_size=7, max_size=7).map(np.array)
dts = st.one_of(st.floats(1e-6, 1e6, exclude_min=False), st.sampled_from([DT_MAX, 2.0, 1e6]))


@pytest.mark.filterwarnings("ignore:reset.*Δ stays 0:RuntimeWarning")  # states on a limit
@SETTINGS
@given(q_v=configs, q_r=configs, q=configs, dq=speeds, dt=dts)
def test_any_step_moves_q_v_within_dt_max_and_commands_within_tau_max(q_v, q_r, q, dq, dt):
    for gov in (GOV, CLOSE):
        gov.reset(q_v)
        gov.set_target(q_r)
    new = GOV.step(q, dq, dt)
    info = GOV.info
    assert info["ok"] and info["dt_used"] == min(dt, DT_MAX) and info["dt_clamped"] == (dt > DT_MAX)
    assert np.abs(new - q_v).max() <= move_bound(info) + 1e-12
    if dt > DT_MAX:
        np.testing.assert_array_equal(new, CLOSE.step(q, dq, DT_MAX))
    tau = GOV.torque(q, dq)
    assert np.all(np.abs(tau) <= TAU_MAX)


# κ_τ = 5 (the `reach` scenario's): one step of dt·Δ·ρ moves the torque by K_P·step, up to
# 2× the torque margin Δ_τ was computed from (K_P,1·dt·κ_τ = 2).
STIFF_TORQUE = erg.Config(torque={"kappa": 5.0})
GOV_STIFF = governor(SCENE, STIFF_TORQUE)


def command_within_delta(gov, q, dq) -> None:
    """After a step with Δ > 0, the command at the measured state is δ_τ inside ±τ_max."""
    tau = gov.torque(q, dq)
    if gov.info["delta"] > 0.0:
        assert np.all(np.abs(tau) <= TAU_MAX - gov.config.torque.delta + 1e-9), np.abs(tau) - TAU_MAX
        assert 0.0 <= gov.info["step_scale"] <= 1.0


@pytest.mark.filterwarnings("ignore:reset.*Δ stays 0:RuntimeWarning")
@SETTINGS
@given(q_v=configs, q=configs, dq=st.lists(st.floats(-0.5, 0.5), min_size=7, max_size=7).map(np.array))
def test_a_step_spends_at_most_the_torque_margin_so_the_command_stays_delta_inside(q_v, q, dq):
    """The DSM judges the q_v before the step; the torque is commanded on the one after,
    K_P·step further. With Δ > 0 the command at the measured state stays δ_τ inside
    ±τ_max, whatever the state (docs/method.md §3.3)."""
    GOV_STIFF.reset(np.clip(q + 0.05 * (q_v - Q_START), ROBOT.q_min + 0.06, ROBOT.q_max - 0.06))
    GOV_STIFF.set_target(Q_FAR)
    GOV_STIFF.step(q, dq, 1e-3)
    command_within_delta(GOV_STIFF, q, dq)


def test_reach_start_the_torque_bound_acts_and_the_command_stays_delta_inside():
    """The `reach` scenario's first 0.3 s on the controller's own model: the stretched
    shoulder's torque binds. Without the bound the command came 0.42 N·m from the 87 N·m
    limit, inside δ_τ = 1 N·m; with it every command is δ_τ inside, and the bound did act."""
    from erg import scenarios
    from erg.plant import Plant

    sc = scenarios.load("reach")
    gov, plant = erg.Governor(ROBOT, None, sc.config), Plant.panda()
    plant.reset(sc.initial_q)
    gov.reset(sc.initial_q)
    gov.set_target(sc.references[0].q)
    scaled = 0
    for _ in range(300):
        q, dq = plant.measure()
        gov.step(q, dq, 1e-3)
        command_within_delta(gov, q, dq)
        plant.step(gov.torque(q, dq))
        scaled += gov.info["step_scale"] < 1.0
    assert scaled >= 10


NAN7 = np.full(7, np.nan)
INVALID = [
    ("step", (NAN7, np.zeros(7), 1e-3)),
    ("step", (Q_START, np.r_[np.zeros(6), np.inf], 1e-3)),
    ("step", (Q_START[:6], np.zeros(7), 1e-3)),
    ("step", (Q_START, np.zeros(7), 0.0)),
    ("step", (Q_START, np.zeros(7), -1.0)),
    ("step", (Q_START, np.zeros(7), float("nan"))),
    ("step", (Q_START, np.zeros(7), float("inf"))),
    ("step", (Q_START, np.zeros(7), "1e-3")),
    ("reset", (NAN7,)),
    ("reset", (ROBOT.q_max + 0.01,)),
    ("reset", (ROBOT.q_min - 1e-12,)),
    ("reset", (np.zeros(8),)),
    ("set_target", (NAN7,)),
    ("set_target", ("far",)),
    ("torque", (NAN7, np.zeros(7))),
    ("torque", (Q_START, np.zeros(3))),
]


@pytest.mark.filterwarnings("ignore:reset.*Δ stays 0:RuntimeWarning")  # states on a limit
@SETTINGS
@given(q_v=configs, q_r=configs, dq=speeds, call=st.sampled_from(INVALID), read=st.booleans())
def test_any_invalid_input_leaves_q_v_q_r_and_info_unchanged(q_v, q_r, dq, call, read):
    GOV.reset(q_v)
    GOV.set_target(q_r)
    GOV.step(q_v, dq, 1e-3)
    GOV.torque(q_v, dq)
    if read:
        info = GOV.info
    before = (GOV.q_v, GOV.q_r, GOV._info, GOV._last, GOV.torque_clipped)
    name, args = call
    with pytest.raises(ValueError):
        getattr(GOV, name)(*args)
    np.testing.assert_array_equal(GOV.q_v, before[0])
    np.testing.assert_array_equal(GOV.q_r, before[1])
    assert GOV._info is before[2] and GOV._last is before[3]
    np.testing.assert_array_equal(GOV.torque_clipped, before[4])
    if read:
        assert GOV.info is info
