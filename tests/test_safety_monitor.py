"""The safety monitor's own soundness: its lever arms bound point speeds (Pinocchio
Jacobians), its per-tick distance bounds are below coal's exact distances and within
their stated tolerance, and it sees a violation when there is one."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import reference_dsm
from erg import benchmark
from safety_monitor import SafetyMonitor

Q0 = np.array(benchmark.Q_START)


@pytest.fixture(scope="module")
def monitor():
    return SafetyMonitor()


def surface_points(shape, rng, n):
    """n points on the surface of a capsule (joint frame), uniform in segment parameter."""
    s = rng.uniform(0.0, 1.0, (n, 1))
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return shape.p0 + s * (shape.p1 - shape.p0) + shape.radius * u


def point_velocities(model, data, q, dq, joint, points):
    """World velocities of points fixed to ``joint``'s body (given in its frame)."""
    pin.forwardKinematics(model, data, q, dq)
    M = data.oMi[joint]
    v = pin.getVelocity(model, data, joint, pin.LOCAL_WORLD_ALIGNED)
    world = points @ M.rotation.T + M.translation
    return v.linear + np.cross(v.angular, world - M.translation)


def test_shape_lever_arms_bound_point_speeds(monitor, rng):
    """‖ṗ‖ ≤ Σ_j r_j |q̇_j| for points on every shape, random states; and the bound is not
    vacuous (some points come within a factor 3 of it)."""
    model, data = monitor.model, monitor.model.createData()
    worst = 0.0
    for _ in range(60):
        q = rng.uniform(monitor.q_min, monitor.q_max)
        dq = rng.uniform(-1, 1, 7) * monitor.dq_max
        for shape, lever in zip(monitor.ref.shapes, monitor.levers):
            v = point_velocities(model, data, q, dq, shape.joint, surface_points(shape, rng, 20))
            speed, bound = np.linalg.norm(v, axis=1).max(), lever @ np.abs(dq)
            assert speed <= bound * (1 + 1e-12) + 1e-15, (shape.name, speed, bound)
            worst = max(worst, speed / bound if bound > 0 else 0.0)
    assert worst > 0.33, worst


def _sweep(n=150):
    """A joint-space sweep from the start pose through the benchmark scene's sphere_a."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    q1 = Q0 + np.array([0.6, 0.5, 0.0, 0.6, 0.0, 0.0, 0.0])
    return Q0 + s * (q1 - Q0) + 0.05 * np.sin(12 * s)


def _exact(monitor, q, obstacles):
    return (np.array([monitor.exact_min(qk, obstacles, "obstacles") for qk in q]),
            np.array([monitor.exact_min(qk, obstacles, None) for qk in q]))


def test_bounds_are_below_coal_and_within_tolerance_every_tick(monitor):
    obstacles = [o for o in benchmark.OBSTACLES if o["group"] == "obstacles"]
    q = _sweep()
    zero = np.zeros_like(q)
    report = monitor.check(q, zero, zero, obstacles)
    bounds = monitor.last_bounds
    d_obs, d_self = _exact(monitor, q, obstacles)
    for bound, exact in ((bounds["obstacles"], d_obs), (bounds["self"], d_self)):
        assert np.all(bound <= exact + 1e-7)
        slack = 2 * np.maximum(monitor.abs_tol, monitor.rel_tol * np.maximum(exact, 0)) + 1e-7
        assert np.all(exact - bound <= slack + monitor.rel_tol * np.abs(exact - bound))
    assert d_obs.min() < 0.0  # the sweep does pass through the sphere ...
    assert report.min_obstacle < 0.0 and report.min_obstacle_exact == pytest.approx(d_obs.min(), abs=2 * monitor.abs_tol)
    assert any("obstacle penetration" in v for v in report.violations())  # ... and it is reported
    assert report.coal_calls < 0.5 * len(q) * (len(monitor.ref.shapes) * len(obstacles) + 28)


def test_moving_obstacle_is_bounded_every_tick(monitor):
    """A sphere and a person's capsule moving 1 mm per tick towards a still arm."""
    n = 400
    q = np.tile(Q0, (n, 1))
    zero = np.zeros_like(q)
    track = [({"kind": "sphere", "center": (0.75 - 1e-3 * k, 0.0, 0.5), "radius": 0.05, "group": "obstacles"},
              {"kind": "capsule", "p0": (0.9 - 1e-3 * k, 0.2, 0.3), "p1": (0.9 - 1e-3 * k, 0.2, 0.9), "radius": 0.05,
               "group": "humans"}) for k in range(n)]
    scenes = [list(obs) for obs in track]
    report = monitor.check(q, zero, zero, lambda k: scenes[k])
    bounds = monitor.last_bounds
    for k in range(0, n, 7):
        for group, name in (("obstacles", "obstacles"), ("humans", "humans")):
            exact = monitor.exact_min(q[k], scenes[k], group)
            assert bounds[name][k] <= exact + 1e-7
            assert exact - bounds[name][k] <= 2 * max(monitor.abs_tol, monitor.rel_tol * exact) + 1e-7
    assert report.min_obstacle < 0.0  # the sphere ends inside the arm


def test_limits_come_from_the_urdf_and_are_checked(monitor):
    model, _, _ = reference_dsm.panda_model()
    np.testing.assert_array_equal(monitor.tau_max, [87, 87, 87, 87, 12, 12, 12])
    np.testing.assert_array_equal(monitor.dq_max, [2.175] * 4 + [2.61] * 3)
    q = np.tile(Q0, (3, 1))
    dq = np.zeros_like(q)
    tau = np.zeros_like(q)
    tau[1, 4] = 12.5
    dq[2, 0] = 2.2
    rep = monitor.check(q, dq, tau)
    assert rep.torque == pytest.approx(12.5 / 12) and rep.joint_speed == pytest.approx(2.2 / 2.175)
    bad = rep.violations()
    assert any("torque" in b for b in bad) and any("joint speed" in b for b in bad)
    q[0, 6] = model.upperPositionLimit[6] + 0.01
    assert monitor.check(q, np.zeros_like(q), np.zeros_like(q)).range_margin == pytest.approx(-0.01)
    assert math.isfinite(rep.min_self)
