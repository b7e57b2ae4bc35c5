"""Tail latency of the ERG tick at 1 kHz, alone and beside a competing CPU load.

A loop paced at ``--rate`` Hz runs one tick per period on the benchmark scene and state
(docs/method.md §12; ``q_v`` put back before every tick, untimed, as in
``governor_step.py``: that ``reset`` + ``set_target`` takes about 0.1 ms of each period): ``Governor.step`` then ``Governor.torque``, with ``dt`` the time since
the last tick started (what a real loop passes; the governor clamps it to ``dt_max``). It
sleeps until shortly before each deadline, then spins to it. Per phase it prints the tick's
compute time (median, p99, p99.9, max), the wake-up lateness (start − deadline), and the
deadline-miss rate: the share of ticks that ended after the next tick's deadline (a missed
period; the loop then starts the next tick at once and skips no deadline, so the misses
show up as lateness and as a longer ``dt``).

The load phase starts ``--load`` processes (default: one per core) that spin on pure Python
arithmetic at normal priority: the loop competes for the cores as it would beside a
perception or logging process on an unconfigured machine (no real-time priority, no
isolated core).

    python benches/tail_latency.py [--seconds S] [--rate HZ] [--load N] [--mode exact|fast]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import time

import numpy as np

import erg

from _timing import benchmark_governor, machine

# Sleep until this long before a deadline, then spin: Linux wakes a sleeper up to ~0.1 ms
# late, which at 1 kHz is a tenth of the period.
SPIN = 2e-4


def burn(stop) -> None:
    """A competing process: pure-Python arithmetic until ``stop`` is set."""
    x = 0
    while not stop.is_set():
        for i in range(10000):
            x = (x + i * i) % 1000003


def run(gov, state, target, seconds: float, rate: float) -> dict[str, np.ndarray]:
    """The paced loop: per tick, compute time and lateness (s), and whether it missed."""
    q, dq, q_v = state
    period = 1.0 / rate
    ticks = int(seconds * rate)
    compute, late, missed = np.empty(ticks), np.empty(ticks), np.zeros(ticks, dtype=bool)
    clock = time.perf_counter
    deadline = clock() + period
    last = deadline - period
    for k in range(ticks):
        gov.reset(q_v)  # untimed: every tick the same step, as in governor_step.py
        gov.set_target(target)
        while (wait := deadline - clock()) > SPIN:
            time.sleep(wait - SPIN)
        while clock() < deadline:
            pass
        start = clock()
        gov.step(q, dq, start - last)
        gov.torque(q, dq)
        end = clock()
        compute[k], late[k] = end - start, start - deadline
        missed[k] = end > deadline + period
        last = start
        # A late tick moves the schedule: the next one starts now (no burst of catch-up ticks).
        deadline = max(deadline + period, end)
    return {"compute": compute, "late": late, "missed": missed}


def report(name: str, r: dict[str, np.ndarray]) -> None:
    us = lambda x, p: np.percentile(x, p) * 1e6  # noqa: E731
    c, lt = r["compute"], r["late"]
    print(f"  {name:6s} compute  median {us(c, 50):7.1f}  p99 {us(c, 99):7.1f}  p99.9 {us(c, 99.9):7.1f}  "
          f"max {c.max() * 1e6:8.1f} µs")
    print(f"         late     median {us(lt, 50):7.1f}  p99 {us(lt, 99):7.1f}  p99.9 {us(lt, 99.9):7.1f}  "
          f"max {lt.max() * 1e6:8.1f} µs")
    print(f"         deadline misses {r['missed'].sum()} of {c.size} ticks ({r['missed'].mean():.3%})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="per phase")
    parser.add_argument("--rate", type=float, default=1000.0, help="Hz")
    parser.add_argument("--load", type=int, default=os.cpu_count() or 1, help="competing processes")
    parser.add_argument("--mode", choices=("exact", "fast"), default=erg.Config().prediction.mode)
    args = parser.parse_args()

    gov, _, state = benchmark_governor(args.mode)
    target = gov.q_r
    run(gov, state, target, 0.5, args.rate)  # warm-up

    print(machine())
    print(f"step + torque at {args.rate:g} Hz, benchmark scene, {args.mode} DSM, {args.seconds:g} s per phase, "
          f"os.sched_getscheduler = {os.sched_getscheduler(0)} (0: SCHED_OTHER)")
    report("idle", run(gov, state, target, args.seconds, args.rate))
    stop = mp.Event()
    burners = [mp.Process(target=burn, args=(stop,), daemon=True) for _ in range(args.load)]
    for b in burners:
        b.start()
    try:
        time.sleep(0.2)  # let them reach the cores
        report(f"load {args.load}", run(gov, state, target, args.seconds, args.rate))
    finally:
        stop.set()
        for b in burners:
            b.join()


if __name__ == "__main__":
    main()
