"""Pinocchio twins of erg robots, and conversions between their coordinates.

Pinocchio stores a continuous joint as (cos θ, sin θ) and may order joints
differently; everything here maps by joint name.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

import erg

ROBOTS = erg.example_robot_data_dir() / "robots"

# (name, URDF path relative to robots/, locked joints, end-effector frame)
ARMS = [
    ("panda", "panda_description/urdf/panda_collision.urdf",
     {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}, "panda_hand_tcp"),
    ("ur5", "ur_description/urdf/ur5_robot.urdf", {}, "tool0"),
    ("kinova", "kinova_description/robots/kinova.urdf", {}, "j2s6s200_end_effector"),
    ("xarm7", "xarm_description/urdf/xarm7.urdf", {}, "link_eef"),
    ("z1", "z1_description/urdf/z1.urdf", {"jointGripper": -0.5}, "link06"),
]


@dataclass
class Twin:
    robot: erg.Robot
    model: pin.Model
    data: pin.Data
    joint_ids: list[int]  # pinocchio joint id of each erg joint

    def q_pin(self, q: np.ndarray) -> np.ndarray:
        out = pin.neutral(self.model)
        for qi, jid in zip(q, self.joint_ids):
            j = self.model.joints[jid]
            if j.nq == 2:
                out[j.idx_q : j.idx_q + 2] = (np.cos(qi), np.sin(qi))
            else:
                out[j.idx_q] = qi
        return out

    def v_pin(self, v: np.ndarray) -> np.ndarray:
        out = np.zeros(self.model.nv)
        for vi, jid in zip(v, self.joint_ids):
            out[self.model.joints[jid].idx_v] = vi
        return out

    def v_erg(self, v: np.ndarray) -> np.ndarray:
        return np.array([v[self.model.joints[jid].idx_v] for jid in self.joint_ids])

    def mat_erg(self, m: np.ndarray) -> np.ndarray:
        """Reorder the columns of a (rows, nv) Pinocchio matrix to erg's joints."""
        return m[:, [self.model.joints[jid].idx_v for jid in self.joint_ids]]


def build_twin(urdf: Path, locked: dict[str, float], ee: str | None, robot: erg.Robot | None = None) -> Twin:
    full = pin.buildModelFromUrdf(str(urdf))
    if locked:
        ids = [full.getJointId(n) for n in locked]
        q_ref = pin.neutral(full)
        for n, v in locked.items():
            j = full.joints[full.getJointId(n)]
            q_ref[j.idx_q] = v
        model = pin.buildReducedModel(full, ids, q_ref)
    else:
        model = full
    if robot is None:
        robot = erg.Robot.from_urdf(urdf, locked_joints=locked, ee_frame=ee)
    joint_ids = [model.getJointId(n) for n in robot.joint_names]
    assert all(0 < i < model.njoints for i in joint_ids)
    return Twin(robot, model, model.createData(), joint_ids)


def twin(name: str) -> Twin:
    _, rel, locked, ee = next(a for a in ARMS if a[0] == name)
    return build_twin(ROBOTS / rel, locked, ee)


def random_state(robot: erg.Robot, rng: np.random.Generator):
    lo = np.where(np.isfinite(robot.q_min), robot.q_min, -np.pi)
    hi = np.where(np.isfinite(robot.q_max), robot.q_max, np.pi)
    q = rng.uniform(lo, hi)
    dq = rng.uniform(-2.0, 2.0, robot.nq)
    ddq = rng.uniform(-5.0, 5.0, robot.nq)
    tau = rng.uniform(-20.0, 20.0, robot.nq)
    return q, dq, ddq, tau
