"""The real-arm loop (``erg.franka.run``) against the fake Panda paced at 1 kHz on the wall
clock: ``gov.step`` + ``gov.torque`` inside the loop (median, p99) and the deadline misses
per 10 000 ticks, optionally beside competing CPU-bound processes.

The fake's communication reflex is off, so that a burst of misses is counted rather than
ending the run. Nothing here is real time: a plain kernel, no CPU isolation; the numbers
say what the loop costs on this machine, not what a tuned real-time host guarantees.

    python benches/franka_loop.py [--scenario NAME] [--ticks N] [--load P] [--budget MS]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

import numpy as np

from erg import fake_franka, scenarios
from erg.franka import run

from _timing import machine, stats_us


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="human-pass")
    ap.add_argument("--ticks", type=int, default=10_000)
    ap.add_argument("--load", type=int, default=1, help="competing busy-loop processes")
    ap.add_argument("--budget", type=float, default=0.5, help="deadline, ms")
    args = ap.parse_args()

    sc = scenarios.load(args.scenario).with_duration(args.ticks * 1e-3)
    sim = fake_franka.Simulator(sc.build_plant(), sc.initial_q, realtime=True, max_lost_cycles=None).serve("bench")
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.load)]
    try:
        t0 = time.perf_counter()
        result = run(sc, fake_franka.Robot("bench"), franka=fake_franka, clock=sim.clock, budget=args.budget * 1e-3)
        wall = time.perf_counter() - t0
    finally:
        for hog in hogs:
            hog.terminate()
            hog.wait()
    log, m = result.log, result.metrics
    n = m["ticks"]
    median, p99 = stats_us(log["step_time"])
    gaps = np.diff(log["robot_time"]) * 1e3
    print(machine(), f"load average {os.getloadavg()[0]:.1f}, {args.load} competing busy loop(s)")
    print(f"{args.scenario}: {n} ticks in {wall:.1f} s wall; step + torque median {median:.0f} µs, p99 {p99:.0f} µs")
    print(f"deadline misses (budget {args.budget:g} ms): {m['deadline_misses']} = "
          f"{m['deadline_misses'] / n * 1e4:.0f} per 10 000 ticks; robot cycles between reads: "
          f"mean {gaps.mean():.2f}, max {gaps.max():.0f}; "
          f"control_command_success_rate mean {m['control_command_success_rate']['mean']:.3f}; "
          f"late commands reaching the robot: {sim.late_commands}")


if __name__ == "__main__":
    main()
