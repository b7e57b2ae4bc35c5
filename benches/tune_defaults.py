"""The study behind the governor's default gains κ, PD gains and η: speed against safety.

For each variant of the defaults it drives the Panda from the benchmark start pose to the
same seeded random free-space targets twice:

- on the nominal plant (the controller's model, Pinocchio), timing the arrival against the
  time-optimal rest-to-rest bound (ruckig; ``erg.responsiveness``): the median and worst
  ratio;
- on the scenario plant's full mismatch (an undeclared 0.5 kg payload, link masses ×1.05,
  viscous and Coulomb friction, measurement noise, one tick of delay: what every scenario
  file uses), recording the largest ratio of the commanded torque, the joint speeds and the
  end-effector speeds to their hard limits, and whether any limit (joint ranges and
  self-collision included) was exceeded.

Each line is one variant; the columns are the trade-off (faster on the left, closer to the
limits on the right). The variants are built from the previous defaults ("before") by
scaling every class's κ, then one class's κ, the PD gains and η; the last ones change one
key of the shipped defaults. Run (a few minutes per
variant on one core)::

    python benches/tune_defaults.py            # every variant, 6 targets each
    python benches/tune_defaults.py -n 12 -v shipped "before"
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

import erg
from erg import benchmark
from erg.plant import Plant
from erg.responsiveness import random_targets, run_to_target, time_optimal_bound

#: The scenario files' plant mismatch (python/erg/scenarios/*.toml).
MISMATCH = dict(payload_mass=0.5, payload_com=(0.0, 0.0, 0.05), mass_scale=1.05, viscous=0.1, coulomb=0.2,
                noise_q=1e-5, noise_dq=1e-3, delay_ticks=1, seed=2)

KAPPA_CLASSES = ("torque", "joint_position", "joint_speed", "ee_speed", "terminal", "obstacles", "self_collision")

#: The defaults before this study.
BEFORE = {
    "kappa": {"torque": 0.2, "joint_position": 2.0, "joint_speed": 1.0, "ee_speed": 2.0, "terminal": 50.0,
              "obstacles": 10.0, "self_collision": 20.0},
    "gains": {"kp": [120.0, 120.0, 120.0, 100.0, 50.0, 45.0, 15.0], "kd": [20.0, 30.0, 20.0, 20.0, 3.0, 3.0, 1.0]},
    "eta": 0.05,
}
#: The previous gains with joints 1 and 3 damped at 10 instead of 20 N·m·s/rad. With joint 2
#: near 0 the axes of joints 1 and 3 line up, and their counter-rotation moves almost no mass:
#: dt·λ_max(M⁻¹K_D) reaches 1.46 there. Symplectic Euler on a damper whose velocity is
#: measured one tick late (v ← v − a·v_prev, a = dt·λ) is stable only for a < 1: with the
#: scenario plant's one tick of delay the previous gains blow that mode up (joint speeds
#: beyond 3× their limit, measured on targets with joint 2 near 0). Joints 1 and 3 at 10 give
#: a = 0.75; joints 2 and 4 do not enter that mode.
STABLE = {"kp": BEFORE["gains"]["kp"], "kd": [10.0, 30.0, 10.0, 20.0, 3.0, 3.0, 1.0]}
#: Stiffer proximal joints (smaller tracking lag K_D/K_P · q̇ and payload offset), joints 2 and
#: 4 damped about critically at mid-range inertias; a = 0.76.
STABLE_STIFF = {"kp": [200.0, 250.0, 200.0, 200.0, 50.0, 45.0, 15.0], "kd": [10.0, 40.0, 10.0, 30.0, 3.0, 3.0, 1.0]}
#: The same bound on that mode (a = 0.75) shared unevenly: it weighs joint 3's damping about
#: twice joint 1's, and joint 1 is the heavy one (M_11 up to 3.6 kg·m² against M_33 ≤ 1.5),
#: whose lightly damped swing (decay rate K_D / 2M) set the time-to-target of the worst
#: targets; joint 3 softer so that its lower damping still leaves ζ ≈ 0.3–0.6.
BALANCED = {"kp": [200.0, 250.0, 120.0, 200.0, 50.0, 45.0, 15.0], "kd": [15.0, 40.0, 8.0, 30.0, 3.0, 3.0, 1.0]}
#: With K_D bounded, the swing a joint is left with when q_v stops (the coupling torques of the
#: other joints over K_P, and the lag K_D/K_P · q̇) shrinks as 1/K_P while its decay rate
#: K_D/2M stays: stiffer joints 1 and 3 arrive sooner even though less damped.
STIFF_13 = {"kp": [400.0, 300.0, 300.0, 250.0, 50.0, 45.0, 15.0], "kd": [10.0, 40.0, 10.0, 30.0, 3.0, 3.0, 1.0]}
STIFF_13_BALANCED = {"kp": STIFF_13["kp"], "kd": BALANCED["kd"]}
#: Joints 1 and 3 also swing together (their common mode, heavy, damped by K_D,1 + K_D,3),
#: which the light counter-rotation bound leaves room for when joint 1 takes most of the
#: damping: a = 0.81 with 22 and 6.
STIFF_13_J1 = {"kp": [400.0, 300.0, 200.0, 250.0, 50.0, 45.0, 15.0], "kd": [22.0, 40.0, 6.0, 30.0, 3.0, 3.0, 1.0]}


def variant(kappa_scale: float = 1.0, kappa: dict | None = None, gains: dict | None = None,
            eta: float | None = None) -> dict:
    """Config overrides: every κ of BEFORE × ``kappa_scale``, then ``kappa`` (class: factor
    on top), the PD ``gains`` (default BEFORE's) and η."""
    factors = kappa or {}
    out = {c: {"kappa": BEFORE["kappa"][c] * kappa_scale * factors.get(c, 1.0)} for c in KAPPA_CLASSES}
    out["gains"] = gains or BEFORE["gains"]
    out["navigation"] = {"eta": BEFORE["eta"] if eta is None else eta}
    return out


VARIANTS = {
    "before": variant(),
    "kappa x3": variant(3.0),
    "stable": variant(gains=STABLE),
    "kappa x2, stable": variant(2.0, gains=STABLE),
    "kappa x3, stable": variant(3.0, gains=STABLE),
    "kappa x3, stable stiff": variant(3.0, gains=STABLE_STIFF),
    "kappa x4, stable stiff": variant(4.0, gains=STABLE_STIFF),
    "kappa x3, balanced": variant(3.0, gains=BALANCED),
    "kappa x4, balanced": variant(4.0, gains=BALANCED),
    "kappa x3, stiff 1-3": variant(3.0, gains=STIFF_13),
    "kappa x3, stiff 1-3 balanced": variant(3.0, gains=STIFF_13_BALANCED),
    "kappa x3, stiff 1-3, damped 1": variant(3.0, gains=STIFF_13_J1),
    "kappa x3, stable stiff, ee x2": variant(3.0, {"ee_speed": 2.0}, gains=STABLE_STIFF),
    "kappa x3, stable stiff, eta 0.01": variant(3.0, gains=STABLE_STIFF, eta=0.01),
    "shipped": None,  # erg.Config() as it is now: "kappa x3, stiff 1-3" with ee_speed kappa x1.5, η 1 mrad
    # The landing: q_v slowed to √(2·a·|q_r − q_v|∞) on its way in ([governor] deceleration). A
    # q_v that stops dead leaves the arm a PD lag K_D/K_P·q̇ behind at speed (0.1 rad on joint 2),
    # swinging in for ~0.7 s; too gentle a landing costs more than it saves.
    "shipped, no landing": {"governor": {"deceleration": 1e9}},
    "shipped, deceleration 1": {"governor": {"deceleration": 1.0}},
    "shipped, deceleration 3": {"governor": {"deceleration": 3.0}},
    "shipped, deceleration 5": {"governor": {"deceleration": 5.0}},
}


def run_variant(overrides, targets, q0, robot, mismatch: bool):
    config = erg.Config() if overrides is None else erg.Config().updated(overrides)
    plant = Plant.panda(**(MISMATCH if mismatch else {}))
    gov = erg.Governor(robot, None, config)
    out = []
    for q_r in targets:
        bound = time_optimal_bound(q0, q_r, robot.dq_max)
        # Mismatched, the arm never arrives (the undeclared payload's static offset): the
        # motion itself, where the limits are approached, is what is judged.
        duration = 1.5 * bound + 0.5 if mismatch else 3.0 * bound + 1.0
        out.append((bound, run_to_target(gov, plant, q0, q_r, duration=duration)))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-n", type=int, default=6, help="free-space targets per variant (default 6)")
    parser.add_argument("-v", "--variants", nargs="*", default=list(VARIANTS), help="variants to run")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    robot = erg.panda()
    q0 = np.array(benchmark.Q_START)
    targets = random_targets(robot, args.n, args.seed, lambda q: robot.min_self_distance(q) > 0.02)
    print(f"{args.n} free-space targets (seed {args.seed}) from the benchmark start; ratio = time-to-target / "
          "ruckig bound on the nominal plant; limits = largest fraction of a hard limit on the mismatched plant")
    print(f"{'variant':28s} {'median':>6s} {'worst':>6s} {'limit':>15s}   {'torque':>6s} {'dq':>5s} {'v_ee':>5s} "
          f"{'w_ee':>5s}  exceeded")
    for name in args.variants:
        start = time.perf_counter()
        nominal = run_variant(VARIANTS[name], targets, q0, robot, mismatch=False)
        ratios = [r.time / b if r.time is not None else math.inf for b, r in nominal]
        limiting = {}
        for _, r in nominal:
            for c, k in r.limiting.items():
                limiting[c] = limiting.get(c, 0) + k
        mism = run_variant(VARIANTS[name], targets, q0, robot, mismatch=True)
        worst = {k: max(r.worst[k] for _, r in mism) for k in mism[0][1].worst}
        exceeded = sorted({v for _, r in nominal + mism for v in r.violated})
        top = max(limiting, key=limiting.get) if limiting else "-"
        print(f"{name:28s} {np.median(ratios):6.2f} {max(ratios):6.2f} {top:>15s}   {worst['torque']:6.2f} "
              f"{worst['joint_speed']:5.2f} {worst['ee_linear']:5.2f} {worst['ee_angular']:5.2f}  "
              f"{', '.join(exceeded) or 'none'}   ({time.perf_counter() - start:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
