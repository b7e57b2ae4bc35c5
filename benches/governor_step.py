"""Wall time of ``Governor.step`` (and ``step`` + ``torque``) on the benchmark scene, with the
DSM's share.

The scene and state are the benchmark's (docs/method.md §12: q = start, q̇ = 0, q_v 0.3 rad
away on every joint, clipped), with the target 0.3 rad further on; the governor's q_v is put
back before every call so that every sample times the same step. Goal: median ≤ 300 µs,
p99 ≤ 600 µs, so that the whole ERG fits inside a 1 kHz control tick with room for the rest
of the loop (docs/benchmarks.md, Goals and anchors).

    python benches/governor_step.py [--repeats N] [--mode exact|fast]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import erg
from erg import benchmark

from _timing import benchmark_governor, machine, stats_us, time_call

WARMUP = 200


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2000)
    parser.add_argument("--mode", choices=("exact", "fast"), default=erg.Config().prediction.mode)
    args = parser.parse_args()

    gov, scene, (q, dq, q_v) = benchmark_governor(args.mode)
    robot = gov.robot

    target = gov.q_r
    step_times, tick_times, dsm_times = [], [], []
    clock = time.perf_counter_ns
    for i in range(args.repeats + WARMUP):
        gov.reset(q_v)  # untimed: every sample times the same step from the same q_v
        gov.set_target(target)
        t0 = clock()
        gov.step(q, dq, benchmark.DT)
        t1 = clock()
        gov.torque(q, dq)
        t2 = clock()
        if i >= WARMUP:
            step_times.append((t1 - t0) * 1e-9)
            tick_times.append((t2 - t0) * 1e-9)
            dsm_times.append(gov.info["dsm_time"])
    # The parts of "the rest", each timed in its own loop (so with warmer caches than
    # inside the step): the navigation field (one Rust call, whose floor is the core's
    # distance evaluation of every pair, as in near_pairs), and its numpy reference.
    field = gov.field
    field_times = time_call(lambda: field.evaluate(q_v, target), args.repeats)
    near_times = time_call(lambda: robot.near_pairs(q_v, scene, field._zeta), args.repeats)
    reference_times = time_call(lambda: field.evaluate(q_v, target, reference=True), args.repeats)
    samples, dsm = np.array(step_times), np.array(dsm_times)
    med, p99 = stats_us(samples)
    dsm_med, dsm_p99 = stats_us(dsm)
    print(machine())
    print(f"Governor.step, benchmark scene, {args.mode} DSM, Δ = {gov.info['delta']:.3f} "
          f"({gov.info['limiting_class']}), {args.repeats} calls")
    tick_med, tick_p99 = stats_us(np.array(tick_times))
    print(f"  step     median {med:8.1f} µs   p99 {p99:8.1f} µs   (goal 300 / 600)")
    print(f"  + torque median {tick_med:8.1f} µs   p99 {tick_p99:8.1f} µs   (the tick: step, then torque at the same q)")
    print(f"  DSM      median {dsm_med:8.1f} µs   p99 {dsm_p99:8.1f} µs   share {dsm_med / med:.0%} of the median"
          "   (the core's evaluate, timed in Rust)")
    rest_med, rest_p99 = stats_us(samples - dsm)
    print(f"  the rest median {rest_med:8.1f} µs   p99 {rest_p99:8.1f} µs   (step − DSM per call: "
          "navigation field and g(q) in the same call, checks, numpy, the binding)")
    print(f"    navigation field alone    median {stats_us(field_times)[0]:8.1f} µs "
          f"({field.evaluate(q_v, target).active_pairs} pairs within their margin)")
    print(f"    robot.near_pairs alone    median {stats_us(near_times)[0]:8.1f} µs   (the distances the field's call computes)")
    print(f"    the field in numpy        median {stats_us(reference_times)[0]:8.1f} µs   (evaluate(reference=True), near_pairs included)")

if __name__ == "__main__":
    main()
