"""Ready-made scenes built from the plain data of :mod:`erg.benchmark`."""

from __future__ import annotations

from . import benchmark
from ._core import Scene
from .human import Human


def benchmark_scene() -> tuple[Scene, list[int]]:
    """The benchmark scene (docs/method.md §12): 4 walls and the floor, 2 spheres, 2 cylinders
    and the 8-shape human, added as one person (``scene.add_human``: the DSM's and the
    navigation field's "humans" class; its id is ``scene.human_ids[0]``).

    Returns:
        The scene and the obstacle ids, in ``erg.benchmark.OBSTACLES`` order (for the
        person, the ids of its limbs, ``scene.human_shapes(person)``).
    """
    scene = Scene()
    ids = benchmark.populate(scene, [ob for ob in benchmark.OBSTACLES if ob["group"] == "obstacles"])
    person = scene.add_human(Human.from_benchmark())
    return scene, ids + scene.human_shapes(person)
