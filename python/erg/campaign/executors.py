"""Where episodes run: this process, a local process pool, or a Ray cluster.

Each executor runs ``erg.campaign.episode.run_episode(spec, seed, index)`` — the same
function — on the indices given and yields the rows as they finish (in any order). Only
where the function runs differs, so a campaign gives the same rows on one core, on all of
them or on a cluster.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any

from .episode import run_episode

__all__ = ["default_workers", "run_local", "run_ray"]


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def run_local(spec: dict[str, Any], seed: int, indices: Iterable[int], workers: int) -> Iterator[dict[str, Any]]:
    """The rows of ``indices``, from ``workers`` processes (1: in this process).

    At most two episodes per worker are in flight, so that an interrupted campaign has
    little work thrown away and memory stays flat for any number of episodes.

    Args:
        spec, seed: the campaign's.
        indices: the episodes to run.
        workers: processes (>= 1).
    """
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    todo = iter(indices)
    if workers == 1:
        for index in todo:
            yield run_episode(spec, seed, index)
        return
    # spawn, not fork: the parent holds Rust and BLAS thread pools a fork would copy mid-state.
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        pending = set()
        try:
            while True:
                for index in todo:
                    pending.add(pool.submit(run_episode, spec, seed, index))
                    if len(pending) >= 2 * workers:
                        break
                if not pending:
                    return
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    yield future.result()
        finally:
            for future in pending:
                future.cancel()


def run_ray(spec: dict[str, Any], seed: int, indices: Iterable[int], address: str) -> Iterator[dict[str, Any]]:
    """The rows of ``indices``, from Ray tasks (one per episode, one CPU each).

    Args:
        spec, seed: the campaign's.
        indices: the episodes to run.
        address: a Ray cluster's address (``ray.init(address=...)``, e.g. "auto" or
            "ray://head:10001"), or "local": a Ray instance on this machine, started here.

    Raises:
        ImportError: Ray is not installed (``pip install erg[cluster]``).
    """
    try:
        import ray
    except ImportError as exc:
        raise ImportError(f"--ray needs the ray package (pip install erg[cluster]): {exc}") from None
    started = not ray.is_initialized()
    if started:
        # The workers import erg as this process does (the same PYTHONPATH).
        env = {"env_vars": {"PYTHONPATH": os.environ["PYTHONPATH"]}} if "PYTHONPATH" in os.environ else None
        ray.init(address=None if address == "local" else address, runtime_env=env,
                 include_dashboard=False, log_to_driver=False)
    try:
        task = ray.remote(num_cpus=1)(run_episode)
        spec_ref = ray.put(spec)
        todo = iter(indices)
        window = 2 * max(1, int(ray.cluster_resources().get("CPU", 1)))
        pending: list = []
        while True:
            for index in todo:
                pending.append(task.remote(spec_ref, seed, index))
                if len(pending) >= window:
                    break
            if not pending:
                return
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                yield ray.get(ref)
    finally:
        if started:
            ray.shutdown()
