"""URDF paths that the example-robot-data arms do not exercise, against Pinocchio reading
the same file: an arm with an actuated prismatic joint (kinematics, dynamics, the DSM's
own rollout, the lever arms), the joint limits of every arm against the URDF (a limit of 0
read as unbounded), ``panda(finger_width=…)`` and ``from_urdf(package_dirs=…)``."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

import erg
from pin_models import ARMS, ROBOTS, build_twin, twin

RTOL = 1e-9

_INERTIAL = """<inertial><origin xyz="{com}" rpy="0.1 -0.2 0.3"/><mass value="{m}"/>
      <inertia ixx="{i}" ixy="0.001" ixz="-0.002" iyy="{i2}" iyz="0.0015" izz="{i3}"/></inertial>"""

# base → revolute (z) → prismatic (along a tilted axis) → revolute (y) → revolute (x);
# the prismatic joint's velocity limit is 0 ("unspecified": unbounded) and the last
# joint's effort limit too.
PRISMATIC_URDF = f"""<robot name="slider">
  <link name="base"/>
  <link name="l1">{_INERTIAL.format(com="0.0 0.02 0.1", m=2.0, i=0.02, i2=0.03, i3=0.025)}
    <collision><origin xyz="0 0 0.1"/><geometry><sphere radius="0.06"/></geometry></collision></link>
  <link name="l2">{_INERTIAL.format(com="0.15 0 0", m=1.5, i=0.01, i2=0.02, i3=0.02)}
    <collision><origin xyz="0.15 0 0" rpy="0 1.5707963 0"/><geometry><capsule radius="0.04" length="0.2"/></geometry></collision></link>
  <link name="l3">{_INERTIAL.format(com="0 0 0.12", m=1.0, i=0.008, i2=0.009, i3=0.004)}
    <collision><origin xyz="0 0 0.12"/><geometry><cylinder radius="0.03" length="0.2"/></geometry></collision></link>
  <link name="l4">{_INERTIAL.format(com="0.05 0 0.02", m=0.5, i=0.005, i2=0.006, i3=0.005)}
    <collision><origin xyz="0.05 0 0"/><geometry><box size="0.08 0.04 0.04"/></geometry></collision></link>
  <link name="tool"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.2"/>
    <axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="40" velocity="2"/></joint>
  <joint name="slide" type="prismatic"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.25" rpy="0 0.3 0"/>
    <axis xyz="0.6 0 0.8"/><limit lower="-0.1" upper="0.3" effort="200" velocity="0"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0.3 0 0" rpy="0.2 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="20" velocity="3"/></joint>
  <joint name="j4" type="revolute"><parent link="l3"/><child link="l4"/><origin xyz="0 0 0.24"/>
    <axis xyz="1 0 0"/><limit lower="-2" upper="2" effort="0" velocity="3"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="l4"/><child link="tool"/><origin xyz="0.1 0 0"/></joint>
</robot>"""


@pytest.fixture(scope="module")
def slider(tmp_path_factory):
    path = tmp_path_factory.mktemp("urdf") / "slider.urdf"
    path.write_text(PRISMATIC_URDF)
    return build_twin(path, {}, "tool")


def _state(robot, rng):
    q = rng.uniform(robot.q_min, robot.q_max)
    return q, rng.uniform(-1.5, 1.5, robot.nq), rng.uniform(-3, 3, robot.nq), rng.uniform(-10, 10, robot.nq)


def _close(a, b, what):
    err = np.max(np.abs(np.asarray(a) - np.asarray(b)))
    assert err <= RTOL * max(np.max(np.abs(b)), 1.0), (what, err)


def test_prismatic_arm_equals_pinocchio(slider, rng):
    r, m, d = slider.robot, slider.model, slider.data
    assert r.joint_names == ["j1", "slide", "j3", "j4"]
    assert m.joints[m.getJointId("slide")].shortname().startswith("JointModelPrismatic")
    tool = m.getFrameId("tool")
    for _ in range(100):
        q, dq, ddq, tau = _state(r, rng)
        _close(r.gravity(q), pin.computeGeneralizedGravity(m, d, q), "gravity")
        _close(r.rnea(q, dq, ddq), pin.rnea(m, d, q, dq, ddq), "rnea")
        M = pin.crba(m, d, q)
        _close(r.mass_matrix(q), np.triu(M) + np.triu(M, 1).T, "mass matrix")
        _close(r.forward_dynamics(q, dq, tau), pin.aba(m, d, q, dq, tau), "forward dynamics")
        pin.framesForwardKinematics(m, d, q)
        _close(r.frame_placement(q, "tool"), d.oMf[tool].homogeneous, "placement")
        pin.computeJointJacobians(m, d, q)
        _close(r.frame_jacobian(q, "tool"), pin.getFrameJacobian(m, d, tool, pin.LOCAL_WORLD_ALIGNED), "jacobian")


def test_prismatic_arm_rollout_equals_pinocchio(slider, rng):
    """The DSM's own structure-of-arrays rollout with a prismatic joint, against
    Pinocchio's ABA step by step."""
    r, m, d = slider.robot, slider.model, slider.data
    q0 = rng.uniform(r.q_min + 0.05, r.q_max - 0.05)
    m_diag = np.diag(r.mass_matrix(q0))
    cfg = erg.Config().updated({"gains": {"kp": 100.0 * m_diag, "kd": 20.0 * m_diag},
                                "terminal": {"energy_max": 1.0}, "prediction": {"mode": "exact"}})
    dsm = erg.DynamicSafetyMargin(r, None, cfg)
    dq0, q_v = rng.uniform(-0.5, 0.5, 4), np.clip(q0 + rng.uniform(-0.2, 0.2, 4), r.q_min, r.q_max)
    t, Q, DQ, TAU = dsm.predict(q0, dq0, q_v)
    kp, kd, dt = cfg.gains.kp, cfg.gains.kd, cfg.prediction.dt
    q, dq = q0.copy(), dq0.copy()
    for k in range(len(t)):
        tau = kp * (q_v - q) - kd * dq + pin.computeGeneralizedGravity(m, d, q)
        for a, b in ((Q[k], q), (DQ[k], dq), (TAU[k], tau)):
            assert np.max(np.abs(a - b)) <= RTOL * max(np.max(np.abs(b)), 1.0), k
        dq = dq + dt * pin.aba(m, d, q, dq, tau)
        q = q + dt * dq
    assert abs(Q[-1, 1] - q0[1]) > 1e-3  # the slider moved


def test_prismatic_lever_arms_bound_point_speeds(slider, rng):
    """The lever arms with a prismatic joint (r = 1 for it, its travel added to the reach
    of the joints above it) bound the speeds of points on every shape (Pinocchio)."""
    r, m, d = slider.robot, slider.model, slider.data
    m_diag = np.diag(r.mass_matrix(np.zeros(4)))
    cfg = erg.Config().updated({"gains": {"kp": 100.0 * m_diag, "kd": 20.0 * m_diag}})
    lever = np.asarray(erg.DynamicSafetyMargin(r, None, cfg)._core.lever)
    assert lever[1] == 1.0 and np.all(np.isfinite(lever))
    shapes = r.shapes
    for _ in range(300):
        q, dq, _, _ = _state(r, rng)
        pin.forwardKinematics(m, d, q, dq)
        pin.updateFramePlacements(m, d)
        for s in shapes:
            frame = m.getFrameId(s["frame"])
            joint = m.frames[frame].parentJoint
            M = d.oMi[joint]
            v = pin.getVelocity(m, d, joint, pin.LOCAL_WORLD_ALIGNED)
            F = d.oMf[frame]
            # extreme points of the shape: a box's corners; a capsule's, cylinder's or
            # sphere's end points pushed out by its radius in random directions
            if s["kind"] == "box":
                corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T * s["half_extents"]
                local = corners @ s["pose"][:3, :3].T + s["pose"][:3, 3]
            else:
                u = rng.normal(size=(10, 3))
                u *= s["radius"] / np.linalg.norm(u, axis=1, keepdims=True)
                local = np.vstack((s["p0"] + u[:5], s["p1"] + u[5:]))
            points = local @ F.rotation.T + F.translation
            speeds = np.linalg.norm(v.linear + np.cross(v.angular, points - M.translation), axis=1)
            assert speeds.max() <= lever @ np.abs(dq) * (1 + 1e-12) + 1e-15, s["name"]


def _urdf_limits(path):
    """{joint: (lower, upper, velocity, effort)} read from the URDF text itself."""
    out = {}
    for j in ET.parse(path).getroot().iter("joint"):
        lim = j.find("limit")
        if j.get("type") in ("revolute", "prismatic", "continuous") and lim is not None:
            out[j.get("name")] = tuple(float(lim.get(k, "0")) for k in ("lower", "upper", "velocity", "effort"))
    return out


@pytest.mark.parametrize("arm", [a[0] for a in ARMS])
def test_limits_equal_the_urdf(arm):
    """q_min/q_max, dq_max and tau_max of every arm against Pinocchio's reading of the URDF
    (and the URDF text): equal where given, +inf where the URDF says 0 (unspecified);
    continuous joints unbounded in position."""
    tw = twin(arm)
    r, m = tw.robot, tw.model
    urdf = _urdf_limits(ROBOTS / next(a[1] for a in ARMS if a[0] == arm))
    np.testing.assert_array_equal(r.tau_min, -r.tau_max)
    for i, (name, jid) in enumerate(zip(r.joint_names, tw.joint_ids)):
        j = m.joints[jid]
        vel, eff = m.velocityLimit[j.idx_v], m.effortLimit[j.idx_v]
        assert r.dq_max[i] == (vel if vel > 0 else math.inf), (name, r.dq_max[i], vel)
        assert r.tau_max[i] == (eff if eff > 0 else math.inf), (name, r.tau_max[i], eff)
        if name in urdf:
            lower, upper, v, e = urdf[name]
            assert vel == v and eff == e  # Pinocchio read the same file
        if j.nq == 1:
            assert (r.q_min[i], r.q_max[i]) == (m.lowerPositionLimit[j.idx_q], m.upperPositionLimit[j.idx_q])
        else:  # continuous
            assert r.q_min[i] == -math.inf and r.q_max[i] == math.inf


def test_zero_limits_are_unbounded(slider):
    r, m = slider.robot, slider.model
    assert m.velocityLimit[1] == 0.0 and m.effortLimit[3] == 0.0  # Pinocchio keeps the 0
    assert r.dq_max[1] == math.inf and r.tau_max[3] == math.inf
    np.testing.assert_array_equal(r.dq_max[[0, 2, 3]], [2.0, 3.0, 3.0])
    np.testing.assert_array_equal(r.tau_max[:3], [40.0, 200.0, 20.0])


@pytest.mark.parametrize("width", [0.0, 0.02, 0.04])
def test_panda_finger_width_against_pinocchio(width):
    """The fingers locked at ``finger_width``: finger frames and shapes where Pinocchio's
    reduced model puts them, dynamics unchanged in shape."""
    robot = erg.panda(finger_width=width)
    _, rel, locked, ee = ARMS[0]
    tw = build_twin(ROBOTS / rel, {k: width for k in locked}, ee, robot=robot)
    m, d = tw.model, tw.data
    q = np.array([0.1, -0.5, 0.2, -2.0, 0.3, 1.5, 0.6])
    pin.framesForwardKinematics(m, d, q)
    for frame in ("panda_leftfinger", "panda_rightfinger", "panda_hand_tcp"):
        np.testing.assert_allclose(robot.frame_placement(q, frame), d.oMf[m.getFrameId(frame)].homogeneous, atol=1e-12)
    left = robot.frame_placement(q, "panda_leftfinger")[:3, 3]
    right = robot.frame_placement(q, "panda_rightfinger")[:3, 3]
    assert np.linalg.norm(left - right) == pytest.approx(2 * width, abs=1e-12)
    np.testing.assert_allclose(robot.gravity(q), pin.computeGeneralizedGravity(m, d, q), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("width", [-0.01, 0.05, math.nan])
def test_panda_finger_width_out_of_range(width):
    with pytest.raises(ValueError, match="finger_width"):
        erg.panda(finger_width=width)


MESH_URDF = """<robot name="meshy">
  <link name="base"/>
  <link name="arm"><inertial><mass value="1"/><origin xyz="0.5 0 0"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="package://mypkg/meshes/arm.stl"/></geometry></visual>
    <collision><geometry><mesh filename="package://mypkg/meshes/arm.stl"/></geometry></collision></link>
  <joint name="j" type="revolute"><parent link="base"/><child link="arm"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="2"/></joint>
</robot>"""


def test_package_dirs_and_package_uris(tmp_path):
    """A URDF with package:// mesh URIs loads with package_dirs (str or Path), without, and
    with a folder that does not hold the package; its dynamics do not depend on it; its
    mesh collision is refused at the first distance call, naming the link and the URI."""
    pkg = tmp_path / "share" / "mypkg" / "meshes"
    pkg.mkdir(parents=True)
    (pkg / "arm.stl").write_bytes(b"solid arm\nendsolid arm\n")
    urdf = tmp_path / "elsewhere" / "meshy.urdf"
    urdf.parent.mkdir()
    urdf.write_text(MESH_URDF)
    robots = [erg.Robot.from_urdf(urdf, package_dirs=dirs)
              for dirs in (None, [tmp_path / "share"], [str(tmp_path / "share" / "mypkg")], [tmp_path / "nothing"])]
    for r in robots:
        assert r.gravity([0.3]).tolist() == robots[0].gravity([0.3]).tolist()
        with pytest.raises(ValueError, match=r"link 'arm' has a mesh collision \('package://mypkg/meshes/arm.stl'\)"):
            r.min_self_distance([0.0])
    with pytest.raises((TypeError, ValueError)):
        erg.Robot.from_urdf(urdf, package_dirs=3)


def test_example_robot_data_urdfs_with_package_uris_load():
    """example-robot-data's UR5 URDF names its meshes by package:// URIs: it loads with its
    share folder as package_dirs and without (found through its ancestors), identically."""
    path = ROBOTS / "ur_description" / "urdf" / "ur5_robot.urdf"
    assert "package://" in path.read_text()
    share = erg.example_robot_data_dir().parent
    a = erg.Robot.from_urdf(path, ee_frame="tool0", package_dirs=[share])
    b = erg.Robot.from_urdf(path, ee_frame="tool0")
    q = np.linspace(-1.0, 1.0, a.nq)
    np.testing.assert_array_equal(a.mass_matrix(q), b.mass_matrix(q))
