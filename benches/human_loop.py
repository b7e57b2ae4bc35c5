"""Wall time of a 1 kHz tick with a moving person: ``scene.update_human`` + ``Governor.step``
on the benchmark scene (docs/method.md §12), its person added as one ``erg.Human``.

Each tick the person has moved (they sway 5 cm to each side and lean 10 cm towards the arm,
a new pose every tick, the poses precomputed as a tracker would deliver them). The state and
targets are those of ``benches/governor_step.py`` (q_v put back before every tick, so every
sample times a comparable step); the goal is the governor step's: median ≤ 300 µs,
p99 ≤ 600 µs, a person adding nothing that breaks a 1 kHz tick.

    python benches/human_loop.py [--repeats N] [--mode exact|fast] [--approach-speed V]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import erg
from erg import benchmark

from _timing import benchmark_governor, machine, stats_us

WARMUP = 200


def poses(human: erg.Human, n: int) -> np.ndarray:
    """(n, K, 3) key points: the person swaying in y and leaning towards the arm in x."""
    phase = np.linspace(0.0, 4.0 * np.pi, n)
    shift = np.zeros((n, 1, 3))
    shift[:, 0, 0] = -0.05 * (1.0 - np.cos(phase))
    shift[:, 0, 1] = 0.05 * np.sin(phase)
    return human.keypoints[None] + shift


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2000)
    parser.add_argument("--mode", choices=("exact", "fast"), default=erg.Config().prediction.mode)
    parser.add_argument("--approach-speed", type=float, default=1.6)
    args = parser.parse_args()

    gov, scene, (q, dq, q_v) = benchmark_governor(args.mode, humans={"approach_speed": args.approach_speed})
    person = scene.human_ids[0]
    target = gov.q_r
    trajectory = poses(erg.Human.from_benchmark(), args.repeats + WARMUP)

    update_times, tick_times, deltas = [], [], []
    clock = time.perf_counter_ns
    for i, keypoints in enumerate(trajectory):
        gov.reset(q_v)  # untimed, as in governor_step.py
        gov.set_target(target)
        t0 = clock()
        scene.update_human(person, keypoints)
        t1 = clock()
        gov.step(q, dq, benchmark.DT)
        t2 = clock()
        if i >= WARMUP:
            update_times.append((t1 - t0) * 1e-9)
            tick_times.append((t2 - t0) * 1e-9)
            deltas.append(gov.info["delta"])
    upd_med, upd_p99 = stats_us(np.array(update_times))
    med, p99 = stats_us(np.array(tick_times))
    print(machine())
    print(f"update_human + Governor.step, benchmark scene, {args.mode} DSM, approach speed "
          f"{args.approach_speed:g} m/s, Δ in [{min(deltas):.3f}, {max(deltas):.3f}], {args.repeats} ticks")
    print(f"  update_human   median {upd_med:8.1f} µs   p99 {upd_p99:8.1f} µs")
    print(f"  tick (both)    median {med:8.1f} µs   p99 {p99:8.1f} µs   (goal 300 / 600)")


if __name__ == "__main__":
    main()
