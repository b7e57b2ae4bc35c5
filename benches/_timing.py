"""Shared timing helpers for the Python benchmark scripts."""

from __future__ import annotations

import os
import platform
import time

import numpy as np

import erg
from erg import benchmark, scenes


def time_call(fn, repeats: int = 2000, warmup: int = 200) -> np.ndarray:
    """Wall time of each of `repeats` calls of `fn()` (seconds), after `warmup` calls."""
    for _ in range(warmup):
        fn()
    out = np.empty(repeats)
    clock = time.perf_counter_ns
    for i in range(repeats):
        t0 = clock()
        fn()
        out[i] = clock() - t0
    return out * 1e-9


def benchmark_governor(mode: str, **tables):
    """The governor of the benchmark scene and state (docs/method.md §12), reset at the
    benchmark ``q_v`` with the benchmark target set (``gov.q_r``).

    Planning is off: the per-tick benches reset and set the target again before every
    timed tick, to time one step over and over, and with planning each ``set_target``
    would start a plan (a real loop sets a target once).

    Args:
        mode: the DSM's prediction mode, "fast" or "exact".
        tables: further ``erg.Config`` tables, e.g. ``humans={"approach_speed": 1.6}``.

    Returns:
        ``(gov, scene, (q, dq, q_v))``, the state as (nq,) arrays.
    """
    robot = erg.panda()
    scene, _ = scenes.benchmark_scene()
    config = erg.Config(prediction={"horizon": benchmark.HORIZON, "dt": benchmark.DT, "mode": mode},
                        planner={"enabled": False}, **tables)
    gov = erg.Governor(robot, scene, config)
    q, dq, q_v = (np.array(x, dtype=np.float64) for x in benchmark.benchmark_state(robot.q_min, robot.q_max))
    gov.reset(q_v)
    gov.set_target(np.clip(q_v + benchmark.QV_OFFSET, robot.q_min, robot.q_max))
    return gov, scene, (q, dq, q_v)


def stats_us(samples: np.ndarray) -> tuple[float, float]:
    """Median and 99th percentile in microseconds."""
    return float(np.median(samples) * 1e6), float(np.percentile(samples, 99) * 1e6)


def machine() -> str:
    """One line naming the machine the numbers were measured on."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}"
