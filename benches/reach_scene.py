"""Reach rate in the benchmark scene: random reachable joint targets driven to from the start
pose, with the governor on the nominal plant, each for up to 10 s simulated.

Targets (seeded): uniform in the joint ranges less ``navigation.zeta_q``; admissible with
clearance: every robot–obstacle, robot–human and self pair beyond δ + 1 cm (``--margin
delta``, the default: what the governor reaches exactly, its target-relative margins
included) or beyond its class's influence margin ζ (``--margin zeta``: no repulsion at the
target at all; in the benchmark scene few configurations are, and drawing 50 by rejection
takes a long time); and connected: the planner finds a path
from the start with a 5 s budget. Reached: |q − q_r|∞ < 0.01 rad with joint speeds below
0.05 rad/s, and still so 0.5 s later (or at 10 s). Violations: any erg signed distance
below 0 or a joint beyond its range on the plant's true state, any tick.

    python benches/reach_scene.py [--targets 50] [--seed 0] [--duration 10] [--margin delta|zeta]
                                  [--planner on|off] [--shard I/N]

``--shard I/N`` runs only the targets whose index is I modulo N (the same targets are
sampled), so that N processes can share the work; the summary then covers the shard.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import erg
from erg import benchmark, scenes
from erg.plant import Plant
from erg.planner import PathPlanner

DT = 1e-3
TOL_Q, TOL_DQ, HOLD = 0.01, 0.05, 0.5


def sample_targets(robot, scene, config, n: int, seed: int, margin: str) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    lo = robot.q_min + config.navigation.zeta_q
    hi = robot.q_max - config.navigation.zeta_q
    if margin == "zeta":
        need = {0: config.obstacles.zeta, 1: config.humans.zeta, 2: config.self_collision.zeta}
    else:
        need = {0: config.obstacles.delta + 0.01, 1: config.humans.delta + 0.01, 2: config.self_collision.delta + 0.01}
    planner = PathPlanner(robot, scene, config)
    q0 = np.array(benchmark.Q_START)
    out = []
    while len(out) < n:
        q = rng.uniform(lo, hi)
        d = robot.distances(q, scene)
        # kind: 0 obstacle (humans among them, by id), 1 self
        humans = set(scene.human_shapes(scene.human_ids[0])) if scene.human_ids else set()
        cls = [2 if k == 1 else (1 if o in humans else 0) for k, o in zip(d["kind"], d["other"])]
        if any(dist <= need[c] for dist, c in zip(d["distance"], cls)):
            continue
        if planner.plan(q0, q, seed=len(out), time_budget=5.0).found:
            out.append(q)
    return out


def run(robot, scene, config, q_r, duration: float) -> dict:
    plant = Plant.panda()
    gov = erg.Governor(robot, scene, config)
    gov.detour.replayable = True  # simulated time: a plan arrives at the same tick every run
    q0 = np.array(benchmark.Q_START)
    plant.reset(q0)
    gov.reset(q0)
    gov.set_target(q_r)
    since, worst_d, worst_range = None, np.inf, np.inf
    steps = int(round(duration / DT))
    for k in range(steps):
        q, dq = plant.measure()
        gov.step(q, dq, DT)
        plant.step(gov.torque(q, dq))
        if k % 10 == 0:
            worst_d = min(worst_d, robot.min_distance(q, scene), robot.min_self_distance(q))
            worst_range = min(worst_range, np.min(q - robot.q_min), np.min(robot.q_max - q))
        inside = np.abs(q - q_r).max() < TOL_Q and np.abs(dq).max() < TOL_DQ
        since = (since if since is not None else k) if inside else None
        if since is not None and (k - since) * DT >= HOLD:
            break
    q, dq = plant.measure()
    return {
        "reached": since is not None,
        "time": since * DT if since is not None else None,
        "error": float(np.abs(q - q_r).max()),
        "min_distance": worst_d,
        "range_margin": worst_range,
        "detour": gov.detour.state,
        "plans": gov.detour.plans,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--margin", choices=("delta", "zeta"), default="delta")
    parser.add_argument("--planner", choices=("on", "off"), default="on")
    parser.add_argument("--shard", default="0/1")
    args = parser.parse_args()
    shard, shards = (int(x) for x in args.shard.split("/"))

    robot = erg.panda()
    scene, _ = scenes.benchmark_scene()
    config = erg.Config(planner={"enabled": args.planner == "on"})
    targets = sample_targets(robot, scene, erg.Config(), args.targets, args.seed, args.margin)
    start = time.perf_counter()
    results, indices = [], [i for i in range(len(targets)) if i % shards == shard]
    for i in indices:
        r = run(robot, scene, config, targets[i], args.duration)
        results.append(r)
        t = f"{r['time']:.2f} s" if r["reached"] else "not reached"
        print(f"target {i:2d}: {t:>12}  error {r['error']:.3f} rad  min distance {r['min_distance']:.4f} m  "
              f"plans {r['plans']} ({r['detour']})", flush=True)
    reached = [r for r in results if r["reached"]]
    violations = sum(r["min_distance"] < 0.0 or r["range_margin"] < 0.0 for r in results)
    times = [r["time"] for r in reached]
    print(f"\nreached {len(reached)} of {len(results)} within {args.duration:g} s (margin {args.margin}, planner "
          f"{args.planner}); median time {np.median(times) if times else float('nan'):.2f} s; "
          f"runs with a violation: {violations}; wall {time.perf_counter() - start:.0f} s")
    failures = [(i, r) for i, r in zip(indices, results) if not r["reached"]]
    if failures:
        print("failures:", ", ".join(f"{i} (error {r['error']:.3f} rad, {r['detour']})" for i, r in failures))
        for i, _ in failures:
            print(f"  target {i}: q_r = {np.array2string(targets[i], precision=3, separator=', ')}")


if __name__ == "__main__":
    main()
