"""Times each rigid-body call through Python for erg and Pinocchio in one run.

    python benches/dynamics_vs_pinocchio.py [--repeats N]

Prints median and p99 per call and the ratio erg / Pinocchio (< 1: erg faster).
Both sides pay Python's call overhead; the Rust core alone is measured by
`cargo bench -p erg-core --bench dynamics`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

import erg

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _timing import machine, stats_us, time_call  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5000)
    args = ap.parse_args()

    robot = erg.panda()
    urdf = erg.example_robot_data_dir() / "robots/panda_description/urdf/panda_collision.urdf"
    full = pin.buildModelFromUrdf(str(urdf))
    model = pin.buildReducedModel(full, [full.getJointId("panda_finger_joint1"), full.getJointId("panda_finger_joint2")], pin.neutral(full))
    data = model.createData()
    fid = model.getFrameId("panda_hand_tcp")

    rng = np.random.default_rng(0)
    q = rng.uniform(robot.q_min, robot.q_max)
    dq, ddq = rng.uniform(-1, 1, 7), rng.uniform(-1, 1, 7)

    def pin_placement():
        pin.forwardKinematics(model, data, q)
        return pin.updateFramePlacement(model, data, fid)

    calls = {
        "gravity": (lambda: robot.gravity(q), lambda: pin.computeGeneralizedGravity(model, data, q)),
        "rnea": (lambda: robot.rnea(q, dq, ddq), lambda: pin.rnea(model, data, q, dq, ddq)),
        "nonlinear_effects": (lambda: robot.nonlinear_effects(q, dq), lambda: pin.nonLinearEffects(model, data, q, dq)),
        "mass_matrix": (lambda: robot.mass_matrix(q), lambda: pin.crba(model, data, q)),
        "forward_dynamics": (lambda: robot.forward_dynamics(q, dq, ddq), lambda: pin.aba(model, data, q, dq, ddq)),
        "frame_placement": (lambda: robot.frame_placement(q), pin_placement),
        "frame_jacobian": (
            lambda: robot.frame_jacobian(q),
            lambda: pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED),
        ),
    }
    print(f"machine: {machine()}")
    print(f"{'call':<20}{'erg med':>10}{'erg p99':>10}{'pin med':>10}{'pin p99':>10}{'ratio':>8}   (µs)")
    for name, (f_erg, f_pin) in calls.items():
        e_med, e_p99 = stats_us(time_call(f_erg, args.repeats))
        p_med, p_p99 = stats_us(time_call(f_pin, args.repeats))
        print(f"{name:<20}{e_med:>10.2f}{e_p99:>10.2f}{p_med:>10.2f}{p_p99:>10.2f}{e_med / p_med:>8.2f}")


if __name__ == "__main__":
    main()
