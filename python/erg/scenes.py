"""Ready-made scenes built from the plain data of :mod:`erg.benchmark`."""

from __future__ import annotations

from . import benchmark
from ._core import Scene


def benchmark_scene() -> tuple[Scene, list[int]]:
    """The benchmark scene of DESIGN.md §8: 4 walls and the floor, 2 spheres, 2 cylinders
    and the 8-shape human.

    Returns:
        The scene and the obstacle ids, in ``erg.benchmark.OBSTACLES`` order.
    """
    scene = Scene()
    return scene, benchmark.populate(scene)
