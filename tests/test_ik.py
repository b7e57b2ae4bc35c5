"""Kinematic inversion (erg.ik) checked with Pinocchio's frame placement, not erg's."""

import numpy as np
import pinocchio as pin
import pytest

from erg.ik import IKResult, rotation_vector, solve_ik
from pin_models import twin

HOME = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


@pytest.fixture(scope="module")
def panda():
    return twin("panda")


def pin_errors(arm, q, target, frame="panda_hand_tcp"):
    """(position error m, orientation error rad) of frame at q, by Pinocchio."""
    pin.framesForwardKinematics(arm.model, arm.data, arm.q_pin(q))
    oMf = arm.data.oMf[arm.model.getFrameId(frame, pin.BODY)]
    pos = np.linalg.norm(target[:3, 3] - oMf.translation)
    ori = np.linalg.norm(pin.log3(target[:3, :3] @ oMf.rotation.T))
    return pos, ori


def in_range(robot, q, margin=0.0):
    return np.all(q >= robot.q_min + margin - 1e-12) and np.all(q <= robot.q_max - margin + 1e-12)


def test_random_reachable_poses(panda):
    robot = panda.robot
    rng = np.random.default_rng(7)
    iterations = []
    for _ in range(50):
        q_true = rng.uniform(robot.q_min, robot.q_max)
        target = robot.frame_placement(q_true)
        res = solve_ik(robot, target, HOME)
        assert isinstance(res, IKResult)
        assert res.reached, res.message
        pos, ori = pin_errors(panda, res.q, target)
        assert pos < 1e-3 and ori < 1e-2
        # The reported errors are the true ones (and within the tolerances).
        assert res.position_error == pytest.approx(pos, abs=1e-9)
        assert res.orientation_error == pytest.approx(ori, abs=1e-8)
        assert res.position_error <= 1e-5 and res.orientation_error <= 1e-4
        assert in_range(robot, res.q)
        iterations.append(res.iterations)
    assert np.median(iterations) < 100


def test_other_frame_and_margin(panda):
    robot = panda.robot
    rng = np.random.default_rng(3)
    margin = 0.05
    for _ in range(10):
        q_true = rng.uniform(robot.q_min + 0.2, robot.q_max - 0.2)
        target = robot.frame_placement(q_true, "panda_link7")
        res = solve_ik(robot, target, HOME, frame="panda_link7", margin=margin)
        assert res.reached, res.message
        pos, ori = pin_errors(panda, res.q, target, "panda_link7")
        assert pos < 1e-3 and ori < 1e-2
        assert in_range(robot, res.q, margin)


def test_start_at_solution_stays_there(panda):
    robot = panda.robot
    res = solve_ik(robot, robot.frame_placement(HOME), HOME)
    assert res.reached and res.iterations == 0
    np.testing.assert_array_equal(res.q, HOME)


def test_unreachable_pose_returns_closest(panda):
    robot = panda.robot
    target = robot.frame_placement(HOME)
    target[:3, 3] += (2.0, 0.0, 0.0)
    res = solve_ik(robot, target, HOME)
    assert not res.reached
    assert "not reached" in res.message
    assert in_range(robot, res.q)
    pos, ori = pin_errors(panda, res.q, target)
    assert res.position_error == pytest.approx(pos, abs=1e-9)
    assert res.orientation_error == pytest.approx(ori, abs=1e-8)
    # The Panda reaches about 0.86 m from the shoulder: the best it can do is
    # stretch towards the target, well closer than from the start (2 m).
    assert 1.0 < pos < 1.6


def null_projector(robot, q):
    J = robot.frame_jacobian(q)
    _, _, Vt = np.linalg.svd(J)
    return Vt[6:].T @ Vt[6:]


def test_posture_moves_in_null_space_only(panda):
    robot = panda.robot
    target = robot.frame_placement(HOME)
    # 0.4 rad along the self-motion at HOME: reachable up to the manifold's curvature.
    _, _, Vt = np.linalg.svd(robot.frame_jacobian(HOME))
    posture = HOME + 0.4 * Vt[6]
    res = solve_ik(robot, target, HOME, posture=posture)
    assert res.reached, res.message
    pos, ori = pin_errors(panda, res.q, target)
    assert pos <= 1e-5 and ori <= 1e-4
    # It moved along the self-motion towards the posture...
    assert np.linalg.norm(res.q - posture) < 0.1 * np.linalg.norm(HOME - posture)
    # ...to where the posture error has no component left in the null space
    # (a constrained minimum of ‖q − posture‖ over the configurations reaching the pose).
    assert np.linalg.norm(null_projector(robot, res.q) @ (posture - res.q)) < 1e-3
    # Without a posture (default: the start), the solution stays at the start.
    res_default = solve_ik(robot, target, HOME)
    np.testing.assert_allclose(res_default.q, HOME, atol=1e-12)


def testrotation_vector_matches_pinocchio():
    rng = np.random.default_rng(5)
    axes = rng.normal(size=(40, 3))
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    angles = np.concatenate((rng.uniform(0, np.pi, 20), [0.0, 1e-8, 1e-4, np.pi - 1e-2, np.pi - 1e-4] * 4))
    for axis, angle in zip(axes, angles):
        R = pin.exp3(angle * axis)
        expected = pin.log3(R)
        np.testing.assert_allclose(rotation_vector(R), expected, atol=1e-7 if angle > np.pi - 1e-3 else 1e-12)


def valid_pose(robot):
    return robot.frame_placement(HOME)


@pytest.mark.parametrize(
    "mutate, words",
    [
        (lambda T: T[:3], "shape"),
        (lambda T: np.where(np.eye(4) == 1, np.nan, T), "NaN"),
        (lambda T: np.vstack((T[:3], [0.0, 0.0, 1.0, 1.0])), "last row"),
        (lambda T: np.diag([1.01, 1.0, 1.0, 1.0]) @ T, "orthonormal"),
        (lambda T: np.diag([-1.0, 1.0, 1.0, 1.0]) @ T, "det"),
        (lambda T: "pose", "pose"),
    ],
)
def test_bad_pose_raises(panda, mutate, words):
    with pytest.raises(ValueError, match=words):
        solve_ik(panda.robot, mutate(valid_pose(panda.robot)), HOME)


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(q0=np.zeros(6)), "q0"),
        (dict(q0=np.full(7, np.nan)), "q0"),
        (dict(posture=np.zeros(8)), "posture"),
        (dict(posture=[0, 0, 0, np.inf, 0, 0, 0]), "posture"),
        (dict(frame="no_such_link"), "frame"),
        (dict(margin=-0.1), "margin"),
        (dict(margin=2.0), "margin"),
        (dict(max_iterations=0), "max_iterations"),
    ],
)
def test_bad_arguments_raise(panda, kwargs, words):
    args = dict(q0=HOME) | kwargs
    q0 = args.pop("q0")
    with pytest.raises(ValueError, match=words):
        solve_ik(panda.robot, valid_pose(panda.robot), q0, **args)
