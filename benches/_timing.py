"""Shared timing helpers for the Python benchmark scripts."""

from __future__ import annotations

import os
import platform
import time

import numpy as np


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
