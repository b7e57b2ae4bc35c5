"""Kinematics and rigid-body dynamics of erg against Pinocchio (1e-9 relative)."""

import numpy as np
import pinocchio as pin
import pytest

import erg
from pin_models import ARMS, build_twin, random_state, twin

N_STATES = 200
RTOL = 1e-9


def close(a, b, rtol=RTOL):
    """Norm-relative comparison: ‖a − b‖ ≤ rtol · max(‖b‖, 1)."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape
    err = np.linalg.norm(a - b)
    assert err <= rtol * max(np.linalg.norm(b), 1.0), f"error {err:.3e} vs norm {np.linalg.norm(b):.3e}"


@pytest.fixture(scope="module", params=[a[0] for a in ARMS])
def arm(request):
    return twin(request.param)


def test_structure(arm):
    r, m = arm.robot, arm.model
    assert r.nq == m.nv
    for name, jid in zip(r.joint_names, arm.joint_ids):
        j = m.joints[jid]
        if j.nq == 1:
            assert r.q_min[r.joint_names.index(name)] == pytest.approx(m.lowerPositionLimit[j.idx_q])
            assert r.q_max[r.joint_names.index(name)] == pytest.approx(m.upperPositionLimit[j.idx_q])
    assert sum(m.inertias[i].mass for i in range(1, m.njoints)) == pytest.approx(r.mass, rel=1e-12)


def test_dynamics(arm):
    r, m, d = arm.robot, arm.model, arm.data
    rng = np.random.default_rng(1)
    for _ in range(N_STATES):
        q, dq, ddq, tau = random_state(r, rng)
        qp, vp, ap, tp = arm.q_pin(q), arm.v_pin(dq), arm.v_pin(ddq), arm.v_pin(tau)
        close(r.gravity(q), arm.v_erg(pin.computeGeneralizedGravity(m, d, qp)))
        close(r.rnea(q, dq, ddq), arm.v_erg(pin.rnea(m, d, qp, vp, ap)))
        close(r.nonlinear_effects(q, dq), arm.v_erg(pin.nonLinearEffects(m, d, qp, vp)))
        M = pin.crba(m, d, qp)
        M = np.triu(M) + np.triu(M, 1).T
        Mp = arm.mat_erg(M[[m.joints[j].idx_v for j in arm.joint_ids], :])
        Me = r.mass_matrix(q)
        close(Me, Mp)
        assert np.array_equal(Me, Me.T)
        close(r.forward_dynamics(q, dq, tau), arm.v_erg(pin.aba(m, d, qp, vp, tp)))


def test_kinematics(arm):
    r, m, d = arm.robot, arm.model, arm.data
    rng = np.random.default_rng(2)
    frames = [f for f in r.frame_names if m.existFrame(f, pin.BODY)]
    assert r.ee_frame in frames and len(frames) >= r.nq
    for _ in range(N_STATES):
        q = random_state(r, rng)[0]
        qp = arm.q_pin(q)
        pin.framesForwardKinematics(m, d, qp)
        pin.computeJointJacobians(m, d, qp)
        for f in frames[:: max(1, len(frames) // 6)] + [r.ee_frame]:
            fid = m.getFrameId(f, pin.BODY)
            close(r.frame_placement(q, f), d.oMf[fid].homogeneous)
            J = pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
            close(r.frame_jacobian(q, f), arm.mat_erg(J))


def test_default_frame_is_end_effector():
    arm = twin("panda")
    q = np.zeros(7)
    assert np.array_equal(arm.robot.frame_placement(q), arm.robot.frame_placement(q, "panda_hand_tcp"))
    assert erg.panda().ee_frame == "panda_hand_tcp"


def test_panda_constants():
    r = erg.panda()
    assert r.nq == 7
    np.testing.assert_array_equal(r.tau_max, [87, 87, 87, 87, 12, 12, 12])
    np.testing.assert_array_equal(r.dq_max, [2.175] * 4 + [2.61] * 3)
    np.testing.assert_array_equal(r.tau_min, -r.tau_max)


def test_payload_against_pinocchio():
    base = twin("panda")
    mass, com = 1.5, np.array([0.01, -0.02, 0.05])
    inertia = np.array([[0.01, 0.001, 0.0], [0.001, 0.02, 0.002], [0.0, 0.002, 0.015]])
    heavy = base.robot.with_payload(mass, com, inertia)
    assert heavy.mass == pytest.approx(base.robot.mass + mass)
    m = base.model.copy()
    fid = m.getFrameId("panda_hand_tcp")
    frame = m.frames[fid]
    m.inertias[frame.parentJoint] += frame.placement.act(pin.Inertia(mass, com, inertia))
    d = m.createData()
    rng = np.random.default_rng(3)
    for _ in range(N_STATES):
        q, dq, ddq, tau = random_state(heavy, rng)
        close(heavy.gravity(q), pin.computeGeneralizedGravity(m, d, q))
        close(heavy.rnea(q, dq, ddq), pin.rnea(m, d, q, dq, ddq))
        close(heavy.forward_dynamics(q, dq, tau), pin.aba(m, d, q, dq, tau))
    # the original is untouched
    close(base.robot.gravity(np.zeros(7)), pin.computeGeneralizedGravity(base.model, base.data, np.zeros(7)))


def test_continuous_joint_is_one_angle():
    arm = twin("kinova")
    assert arm.robot.nq == 6 and arm.model.nq == 9
    assert np.isinf(arm.robot.q_max).any()
