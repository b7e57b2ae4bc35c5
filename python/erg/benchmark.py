"""The fixed benchmark scene (docs/method.md §12), as plain data.

Every benchmark, cross-check and comparison uses this one scene so numbers stay comparable.
This module is data only: it imports nothing from ``erg`` (in particular not ``erg._core``), so
the pure-Python references in ``tests/`` can load it before the Rust core is built.

``OBSTACLES`` is a list of dicts, one per obstacle, with the keys of the ``erg.Scene.add_*``
arguments plus bookkeeping:

- ``"kind"``: ``"wall" | "sphere" | "cylinder" | "capsule" | "box"``
- shape data: wall ``normal`` (unit, pointing into the forbidden side ``normal·p > offset``) and
  ``offset``; sphere ``center``, ``radius``; cylinder / capsule ``p0``, ``p1``, ``radius``; box
  ``pose`` (4x4 nested tuple) and ``half_extents``
- ``"speed"``: bound on the obstacle's speed in m/s (0.0: static)
- ``"exempt"``: tuple of URDF link names the obstacle ignores
- ``"group"``: ``"obstacles"`` (the DSM's obstacle class) or ``"humans"`` (the human class)
- ``"name"``: a human-readable label
"""

from __future__ import annotations

import math

import numpy as np

#: Prediction horizon T (s) and integration step dt (s): N = 500 steps.
HORIZON = 0.5
DT = 1e-3

#: Start configuration (the Panda's "ready" pose), q̇ = 0.
Q_START = (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)

#: Offset of q_v from q on every joint (rad), before clipping to the joint ranges.
QV_OFFSET = 0.3


def _wall(angle_deg: float, offset: float = 0.6) -> dict:
    a = math.radians(angle_deg)
    return {
        "kind": "wall",
        "name": f"wall_{int(angle_deg)}",
        "normal": (math.cos(a), math.sin(a), 0.0),
        "offset": offset,
        "speed": 0.0,
        "exempt": (),
        "group": "obstacles",
    }


def _sphere(name, center, radius, group="obstacles") -> dict:
    return {"kind": "sphere", "name": name, "center": tuple(center), "radius": radius,
            "speed": 0.0, "exempt": (), "group": group}


def _segment(kind, name, p0, p1, radius, group="obstacles") -> dict:
    return {"kind": kind, "name": name, "p0": tuple(p0), "p1": tuple(p1), "radius": radius,
            "speed": 0.0, "exempt": (), "group": group}


#: The floor: forbidden side z < 0, i.e. normal (0, 0, -1), offset 0.
#: Both "panda_link0" and "panda_link1" are exempt. In panda_collision.urdf the lower end sphere of
#: panda_link1's capsule (r = 0.09) is centred at z = 0 in the world for every q (joint 1 is a
#: vertical axis at the base), so it penetrates the floor by 0.09 m in every configuration and
#: the DSM would be 0 everywhere. panda_link1 is therefore exempt as well: its distance to the
#: floor does not depend on q, so exempting it removes no information.
FLOOR = {
    "kind": "wall",
    "name": "floor",
    "normal": (0.0, 0.0, -1.0),
    "offset": 0.0,
    "speed": 0.0,
    "exempt": ("panda_link0", "panda_link1"),
    "group": "obstacles",
}

WALLS = [_wall(45.0), _wall(135.0), _wall(225.0), _wall(315.0), FLOOR]

SPHERES = [
    _sphere("sphere_a", (0.40, 0.30, 0.65), 0.12),
    _sphere("sphere_b", (-0.30, -0.35, 0.50), 0.10),
]

CYLINDERS = [
    _segment("cylinder", "cylinder_a", (0.45, -0.35, 0.0), (0.45, -0.35, 0.40), 0.08),
    _segment("cylinder", "cylinder_b", (-0.10, 0.50, 0.0), (-0.10, 0.50, 0.90), 0.06),
]

#: One human facing the robot: 3 spheres + 5 capsules, group "humans".
HUMAN = [
    _sphere("human_head", (0.9, 0.0, 1.65), 0.12, group="humans"),
    _segment("capsule", "human_torso", (0.9, 0.0, 1.0), (0.9, 0.0, 1.45), 0.18, group="humans"),
    _segment("capsule", "human_upper_arm_left", (0.9, 0.2, 1.45), (0.85, 0.3, 1.2), 0.05,
             group="humans"),
    _segment("capsule", "human_upper_arm_right", (0.9, -0.2, 1.45), (0.85, -0.3, 1.2), 0.05,
             group="humans"),
    _segment("capsule", "human_forearm_left", (0.85, 0.3, 1.2), (0.78, 0.3, 1.02), 0.05,
             group="humans"),
    _segment("capsule", "human_forearm_right", (0.85, -0.3, 1.2), (0.78, -0.3, 1.02), 0.05,
             group="humans"),
    _sphere("human_hand_left", (0.75, 0.3, 1.0), 0.07, group="humans"),
    _sphere("human_hand_right", (0.75, -0.3, 1.0), 0.07, group="humans"),
]

#: The whole scene, in a fixed order (walls, floor, spheres, cylinders, human).
OBSTACLES = WALLS + SPHERES + CYLINDERS + HUMAN


def benchmark_state(q_min, q_max):
    """The benchmark state: (q, dq, q_v) as float64 arrays.

    q = Q_START, dq = 0, q_v = clip(q + 0.3, q_min, q_max).
    """
    q = np.array(Q_START, dtype=float)
    dq = np.zeros_like(q)
    q_v = np.clip(q + QV_OFFSET, np.asarray(q_min, dtype=float), np.asarray(q_max, dtype=float))
    return q, dq, q_v


def populate(scene, obstacles=None):
    """Add the benchmark obstacles to an ``erg.Scene``-like object (its ``add_*`` calls).

    Returns the list of ids returned by the ``add_*`` calls, in ``OBSTACLES`` order.
    Duck-typed: nothing is imported here. The ``add_*`` calls have no notion of a "group": the
    human shapes are added as ordinary spheres / capsules; pass ``obstacles=`` to choose a subset
    (e.g. ``[o for o in OBSTACLES if o["group"] == "obstacles"]``).
    """
    ids = []
    for ob in OBSTACLES if obstacles is None else obstacles:
        kw = {"speed": ob["speed"], "exempt": list(ob["exempt"])}
        kind = ob["kind"]
        if kind == "wall":
            ids.append(scene.add_wall(ob["normal"], ob["offset"], **kw))
        elif kind == "sphere":
            ids.append(scene.add_sphere(ob["center"], ob["radius"], **kw))
        elif kind == "cylinder":
            ids.append(scene.add_cylinder(ob["p0"], ob["p1"], ob["radius"], **kw))
        elif kind == "capsule":
            ids.append(scene.add_capsule(ob["p0"], ob["p1"], ob["radius"], **kw))
        elif kind == "box":
            ids.append(scene.add_box(ob["pose"], ob["half_extents"], **kw))
        else:
            raise ValueError(f"unknown obstacle kind {kind!r}")
    return ids
