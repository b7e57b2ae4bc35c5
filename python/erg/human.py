"""People as obstacles (docs/method.md §10): a body of spheres and capsules on skeleton key points.

A person is added with ``id = scene.add_human(human)`` and moved every control tick with
``scene.update_human(id, keypoints)``: one call into the Rust core, which moves the limbs
in place (no allocation, no change of the scene's layout). ``scene.remove(id)`` removes the
whole body. Its limbs are obstacles of the DSM's "humans" class (``[humans]`` κ, δ and
``approach_speed``) and of the navigation field's (``[humans]`` ζ, δ).

Key-point format
----------------
Named points, world frame (m, z up), in this order (:data:`KEYPOINTS`, then
:data:`LEG_KEYPOINTS` for a body with legs); ``r_``/``l_`` are the person's own right and
left::

    head                         centre of the head
    neck                         base of the neck (top of the torso capsule)
    pelvis                       centre of the pelvis (bottom of the torso capsule)
    r_shoulder r_elbow r_wrist   right arm joints
    r_hand                       centre of the right hand (palm)
    l_shoulder l_elbow l_wrist   left arm joints
    l_hand                       centre of the left hand
    r_hip r_knee r_ankle         right leg joints (legs=True only)
    l_hip l_knee l_ankle         left leg joints (legs=True only)

given either as a (K, 3) array in that order — the fast, per-tick form — or as a mapping
``{name: (x, y, z)}`` with every name (:meth:`Human.keypoint_array` converts it). A joint a
tracker lost is NaN: the update is refused (``ValueError`` naming it) and the previous pose
stays, which is the safe choice — a stale pose is still a person, an absent one is not.
Skeleton trackers (e.g. COCO/OpenPose or ZED BODY_18) give these joints except the head
and hand centres and the pelvis: take the head centre between the ears, the pelvis between
the hips, and the hand centre a hand's half-length (~0.08 m) beyond the wrist along the
forearm.

Shapes (:attr:`Human.limbs`, in this order): head sphere, torso capsule pelvis–neck,
upper arms shoulder–elbow, forearms elbow–wrist, hand spheres, and with legs thighs
hip–knee and shins knee–ankle (right before left). Radii default to the benchmark
person of docs/method.md §12 (:data:`DEFAULT_RADII`); :meth:`Human.from_benchmark` is
that person.

Elsewhere, and importable from here as before: the halting metrics (:func:`halts`,
:func:`halt_metrics`, :func:`stopping_time`, ``REST_SPEED``: ``erg.metrics``) and people in
scenario files (``[[humans]]``, :func:`parse_humans`, ``ScenarioHuman``:
``erg.scenarios.humans``, loaded on first use: that module builds on this one).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import NamedTuple

import numpy as np

from . import benchmark
from ._core import PAIR_CLASSES
from .metrics import REST_SPEED, Halt, halt_metrics, halts, stopping_time

__all__ = [
    "DEFAULT_RADII",
    "KEYPOINTS",
    "LEG_KEYPOINTS",
    "REST_SPEED",
    "Halt",
    "Human",
    "Limb",
    "ScenarioHuman",  # noqa: F822 (module __getattr__)
    "benchmark_keypoints",
    "halt_metrics",
    "halts",
    "min_human_distance",
    "parse_humans",  # noqa: F822 (module __getattr__)
    "stopping_time",
]

#: Upper-body key points, in array order.
# The pair class code of robot–person pairs (``robot.distances()["kind"]``).
_HUMANS = PAIR_CLASSES.index("humans")

KEYPOINTS = (
    "head", "neck", "pelvis",
    "r_shoulder", "r_elbow", "r_wrist", "r_hand",
    "l_shoulder", "l_elbow", "l_wrist", "l_hand",
)
#: Leg key points, after :data:`KEYPOINTS` when the body has legs.
LEG_KEYPOINTS = ("r_hip", "r_knee", "r_ankle", "l_hip", "l_knee", "l_ankle")

#: Radii (m) per body part: the benchmark person's; thigh and shin (it has no legs) are
#: adult averages with a few cm of clothing.
DEFAULT_RADII = {
    "head": 0.12,
    "torso": 0.18,
    "upper_arm": 0.05,
    "forearm": 0.05,
    "hand": 0.07,
    "thigh": 0.09,
    "shin": 0.07,
}


class Limb(NamedTuple):
    """One shape of a body: a sphere on one key point or a capsule between two."""

    name: str
    joints: tuple[str, ...]
    radius: float


def _limbs(radii: Mapping[str, float], legs: bool) -> tuple[Limb, ...]:
    def pair(part: str, a: str, b: str) -> list[Limb]:
        return [Limb(f"{s}_{part}", (f"{s}_{a}", f"{s}_{b}"), radii[part]) for s in ("r", "l")]

    limbs = [
        Limb("head", ("head",), radii["head"]),
        Limb("torso", ("pelvis", "neck"), radii["torso"]),
        *pair("upper_arm", "shoulder", "elbow"),
        *pair("forearm", "elbow", "wrist"),
        *(Limb(f"{s}_hand", (f"{s}_hand",), radii["hand"]) for s in ("r", "l")),
    ]
    if legs:
        limbs += pair("thigh", "hip", "knee") + pair("shin", "knee", "ankle")
    return tuple(limbs)


class Human:
    """A person: the key-point layout, the limbs and their radii, and a pose.

    Args:
        keypoints: the pose, (K, 3) array or mapping (see the module docstring).
        legs: whether the body has legs (six more key points, four more capsules).
        radii: radius overrides (m, > 0) by body part: ``head``, ``torso``,
            ``upper_arm``, ``forearm``, ``hand``, ``thigh``, ``shin``.

    Attributes:
        keypoint_names: (K,) names, the array order.
        limbs: the shapes, in the order of ``scene.human_shapes(id)``.
        keypoints: (K, 3) the pose given. Its values are checked by ``scene.add_human``.

    Raises:
        ValueError: unknown radius name or bad radius; wrong key-point count, missing or
            unknown names.
    """

    def __init__(self, keypoints, *, legs: bool = False, radii: Mapping[str, float] | None = None):
        merged = dict(DEFAULT_RADII)
        for part, r in (radii or {}).items():
            if part not in DEFAULT_RADII:
                raise ValueError(f"unknown body part {part!r} in radii; known: {', '.join(DEFAULT_RADII)}")
            if isinstance(r, bool) or not isinstance(r, (int, float)) or not (math.isfinite(r) and r > 0):
                raise ValueError(f"radius of {part!r} must be a finite number > 0, got {r!r}")
            merged[part] = float(r)
        self.legs = bool(legs)
        self.radii = merged
        self.keypoint_names = KEYPOINTS + (LEG_KEYPOINTS if self.legs else ())
        self.limbs = _limbs(merged, self.legs)
        self.keypoints = self.keypoint_array(keypoints)

    def keypoint_array(self, keypoints) -> np.ndarray:
        """Key points as the (K, 3) float64 array ``scene.update_human`` takes.

        Args:
            keypoints: (K, 3) array-like in :attr:`keypoint_names` order, or a mapping
                with exactly those names.

        Raises:
            ValueError: a missing or unknown name, or not K points of 3 coordinates.
        """
        names = self.keypoint_names
        if isinstance(keypoints, Mapping):
            unknown = [str(k) for k in keypoints if k not in names]
            if unknown:
                raise ValueError(f"unknown key point {unknown[0]!r}; expected: {', '.join(names)}")
            missing = [n for n in names if n not in keypoints]
            if missing:
                raise ValueError(f"key point {missing[0]!r} is missing")
            keypoints = [keypoints[n] for n in names]
        try:
            a = np.array(keypoints, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"key points must be numbers, got {keypoints!r}") from None
        if a.shape != (len(names), 3):
            raise ValueError(f"key points must have shape ({len(names)}, 3) ({', '.join(names)}), got {a.shape}")
        return a

    @classmethod
    def from_benchmark(cls, **kwargs) -> "Human":
        """The benchmark person (its 8 shapes exactly, with the default radii).

        ``erg.benchmark`` names the +y side "left" as the robot sees it; the person faces
        the robot (−x), so that is their right.
        """
        return cls(benchmark_keypoints(), **kwargs)

    def __repr__(self) -> str:
        return f"Human({len(self.keypoint_names)} key points, {len(self.limbs)} limbs)"


def benchmark_keypoints() -> dict[str, np.ndarray]:
    """The benchmark person's key points, read off ``erg.benchmark.HUMAN``."""
    shapes = {ob["name"]: ob for ob in benchmark.HUMAN}
    points = {
        "head": shapes["human_head"]["center"],
        "neck": shapes["human_torso"]["p1"],
        "pelvis": shapes["human_torso"]["p0"],
    }
    for side, label in (("r", "left"), ("l", "right")):
        points[f"{side}_shoulder"] = shapes[f"human_upper_arm_{label}"]["p0"]
        points[f"{side}_elbow"] = shapes[f"human_forearm_{label}"]["p0"]
        points[f"{side}_wrist"] = shapes[f"human_forearm_{label}"]["p1"]
        points[f"{side}_hand"] = shapes[f"human_hand_{label}"]["center"]
    return {k: np.array(v, dtype=np.float64) for k, v in points.items()}


def min_human_distance(robot, q, scene) -> float:
    """The smallest signed distance (m) between the robot at ``q`` and any person of
    ``scene`` (``inf`` without people)."""
    d = robot.distances(q, scene)
    mine = d["kind"] == _HUMANS
    return float(d["distance"][mine].min()) if mine.any() else math.inf


# People in scenario files build on this module (erg.scenarios.humans imports Human), so
# they are looked up on first use rather than imported here.
_SCENARIO_NAMES = ("ScenarioHuman", "parse_humans")


def __getattr__(name: str):
    if name in _SCENARIO_NAMES:
        from .scenarios import humans

        return getattr(humans, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
