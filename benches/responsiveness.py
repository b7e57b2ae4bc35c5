"""Responsiveness: the governed Panda's time-to-target against the time-optimal bound.

Per target, from rest at the benchmark start pose, on the nominal plant with the default
configuration: the ruckig bound (time-optimal rest-to-rest under the joints' speed,
acceleration and jerk limits, ``erg.responsiveness``), erg's time-to-target
(``|q − q_r|∞ < 0.01 rad`` and joint speeds below 0.05 rad/s from then on), their ratio,
the time-optimal bound along the straight joint path under the Cartesian speed limits too
(``straight_path_bound``, joint speeds and accelerations included: the hand's 2.5 rad/s,
which the joint bound ignores, is what most moves hit) and erg's time over the larger of the
two,
and the class that limited Δ on the most ticks while q_v was moving; medians and worst,
for seeded random targets in free space and in the benchmark scene (targets at least the
static margins δ from every obstacle, person and self pair; a run that the governor reports
stalled, or that has not arrived after ``--timeout`` s, counts as not reached). Every run
also checks the hard limits on the plant's true state. Run::

    python benches/responsiveness.py                  # 12 free-space + 8 scene targets
    python benches/responsiveness.py --free 12 --scene 0
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

import erg
from erg import benchmark, scenes
from erg.plant import Plant
from erg.responsiveness import random_targets, run_to_target, straight_path_bound, time_optimal_bound

from _timing import machine


def scene_admissible(robot, scene, config):
    """q at least δ from every obstacle, person and self pair of the benchmark scene."""
    delta = np.array([config.obstacles.delta, config.humans.delta, config.self_collision.delta])

    def admissible(q):
        cls, d, _, _ = robot.near_pairs(q, scene, np.full(3, np.inf))
        return bool((d >= delta[cls] + 1e-3).all())

    return admissible


def table(title: str, rows) -> None:
    """Print one row per target: (ruckig bound, straight-path Cartesian bound, Reach)."""
    print(f"\n{title}")
    print(f"{'#':>3s} {'bound s':>8s} {'path s':>7s} {'erg s':>7s} {'ratio':>6s} {'/path':>6s}  "
          f"{'limited most by':16s} violations")
    ratios, path_ratios = [], []
    for i, (bound, path, run) in enumerate(rows):
        ratio = run.time / bound if run.time is not None else math.inf
        ratios.append(ratio)
        path_ratios.append(run.time / max(bound, path) if run.time is not None else math.inf)
        erg_time = f"{run.time:7.3f}" if run.time is not None else ("stalled" if run.stalled else "   -   ")
        print(f"{i:3d} {bound:8.3f} {path:7.3f} {erg_time:>7s} {ratio:6.2f} {path_ratios[-1]:6.2f}  "
              f"{run.most_limiting:16s} {', '.join(run.violated) or 'none'}")
    reached = [r for r in ratios if math.isfinite(r)]
    if reached:
        on_path = [r for r in path_ratios if math.isfinite(r)]
        print(f"reached {len(reached)} of {len(ratios)}; ratio over the reached: median {np.median(reached):.2f}, "
              f"worst {max(reached):.2f}; against the larger of the two bounds: median {np.median(on_path):.2f}, "
              f"worst {max(on_path):.2f}")
    else:
        print(f"reached 0 of {len(ratios)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--free", type=int, default=12, help="free-space targets (default 12)")
    parser.add_argument("--scene", type=int, default=8, help="benchmark-scene targets (default 8)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--timeout", type=float, default=10.0, help="longest run in the scene, s")
    args = parser.parse_args()
    print(machine())
    robot, config = erg.panda(), erg.Config()
    q0 = np.array(benchmark.Q_START)
    plant = Plant.panda()
    start = time.perf_counter()

    if args.free:
        gov = erg.Governor(robot, None, config)
        rows = []
        for q_r in random_targets(robot, args.free, args.seed, lambda q: robot.min_self_distance(q) > 0.02):
            bound = time_optimal_bound(q0, q_r, robot.dq_max)
            rows.append((bound, straight_path_bound(robot, q0, q_r),
                         run_to_target(gov, plant, q0, q_r, duration=3.0 * bound + 2.0)))
        table(f"free space: {args.free} random targets (seed {args.seed}), nominal plant", rows)

    if args.scene:
        scene, _ = scenes.benchmark_scene()
        gov = erg.Governor(robot, scene, config)
        rows = []
        for q_r in random_targets(robot, args.scene, args.seed, scene_admissible(robot, scene, config)):
            bound = time_optimal_bound(q0, q_r, robot.dq_max)
            rows.append((bound, straight_path_bound(robot, q0, q_r),
                         run_to_target(gov, plant, q0, q_r, duration=args.timeout, stop_on_stall=True)))
        table(f"benchmark scene: {args.scene} random admissible targets (seed {args.seed}), nominal plant, "
              f"at most {args.timeout:g} s", rows)
    print(f"\n({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
