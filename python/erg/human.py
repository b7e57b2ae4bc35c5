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

Also here: the halting metric :func:`halts` (when Δ reaches 0, how long the arm takes to
come to rest under PD+g) and the scenario side of people (``[[humans]]`` entries with
key-point trajectories, :func:`parse_humans`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from . import benchmark
from ._core import PAIR_CLASSES, Scene
from .dsm import DynamicSafetyMargin

if TYPE_CHECKING:
    from .scenarios import Track

__all__ = [
    "DEFAULT_RADII",
    "KEYPOINTS",
    "LEG_KEYPOINTS",
    "REST_SPEED",
    "Halt",
    "Human",
    "Limb",
    "ScenarioHuman",
    "benchmark_keypoints",
    "halt_metrics",
    "halts",
    "min_human_distance",
    "parse_humans",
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

#: Joint speed (rad/s) below which, on every joint, the arm counts as at rest.
REST_SPEED = 0.01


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


# --------------------------------------------------------------------------
# Halting: Δ = 0 freezes q_v; PD+g brings the arm to rest
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Halt:
    """One stretch of Δ = 0 in a run.

    Attributes:
        start: when Δ reached 0, s.
        end: when Δ became > 0 again (None: it stayed 0 to the end), s.
        rest: when the arm came to rest (every joint slower than the rest speed, from
            then until ``end``), or None if it did not before ``end``, s.
        time_to_rest: ``rest − start`` (None if it did not come to rest), s.
        speed_at_start: the largest joint speed when Δ reached 0, rad/s.
    """

    start: float
    end: float | None
    rest: float | None
    time_to_rest: float | None
    speed_at_start: float


def halts(t: np.ndarray, dq: np.ndarray, delta: np.ndarray, rest_speed: float = REST_SPEED) -> list[Halt]:
    """The stretches of Δ = 0 in a run and how long the arm took to stop in each.

    Args:
        t: (N,) times, s.
        dq: (N, n) true joint speeds, rad/s.
        delta: (N,) Δ, rad/s (exactly 0 when halted: Δ = max(0, ...)).
        rest_speed: at rest when every |q̇_i| is below it, rad/s.

    Returns:
        The halts in time order.
    """
    halted = delta <= 0.0
    speed = np.abs(dq).max(axis=1)
    edges = np.flatnonzero(np.diff(np.concatenate(([False], halted, [False])).astype(np.int8)))
    out = []
    for a, b in zip(edges[::2], edges[1::2]):  # halted on ticks a .. b-1
        moving = np.flatnonzero(speed[a:b] >= rest_speed)
        k = a if moving.size == 0 else a + moving[-1] + 1
        rest = float(t[k]) if k < b else None
        out.append(Halt(
            start=float(t[a]),
            end=float(t[b]) if b < t.size else None,
            rest=rest,
            time_to_rest=None if rest is None else rest - float(t[a]),
            speed_at_start=float(speed[a]),
        ))
    return out


def stopping_time(robot, config, q, dq, q_v, rest_speed: float = REST_SPEED, horizon: float = 5.0) -> float | None:
    """The controller model's prediction of how long PD+g takes to bring the arm to rest
    from ``q``, ``dq`` with ``q_v`` frozen (what Δ = 0 does): the DSM's own closed-loop
    rollout, run for ``horizon`` s.

    Args:
        robot: the controller's model.
        config: an ``erg.Config`` (its gains and prediction step).
        q, dq, q_v: (nq,) the state and the frozen reference when Δ reached 0.
        rest_speed: at rest when every |q̇_i| stays below it, rad/s.
        horizon: how far to predict, s.

    Returns:
        The time (s) from which every predicted joint speed stays below ``rest_speed``,
        or None if the prediction has not come to rest within ``horizon``.
    """
    rollout = DynamicSafetyMargin(robot, None, config.updated({"prediction": {"horizon": horizon}}))
    t, _, dq_pred, _ = rollout.predict(q, dq, q_v)
    moving = np.flatnonzero(np.abs(dq_pred).max(axis=1) >= rest_speed)
    if moving.size == 0:
        return 0.0
    return float(t[moving[-1] + 1]) if moving[-1] + 1 < t.size else None


def halt_metrics(log: Mapping[str, np.ndarray], robot, config, rest_speed: float = REST_SPEED) -> dict:
    """JSON-ready summary of the halts of a simulation log (``t``, ``q``, ``dq``,
    ``q_v``, ``delta``).

    Args:
        log: the per-tick arrays of ``erg.sim.simulate``.
        robot, config: the controller's model and configuration, for the predicted
            stopping time (:func:`stopping_time`) of each halt.
        rest_speed: at rest when every |q̇_i| is below it, rad/s.

    Returns:
        ``count``; ``rest_speed`` (rad/s); ``max_time_to_rest`` (s, measured, over the
        halts in which the arm came to rest; None if none did); ``resumed_moving``
        (halts that ended, Δ > 0 again, before the arm was at rest); ``never_at_rest``
        (a final halt in which the arm was still moving at the end: 0 unless the run
        ended too soon); ``halts``: every halt of at least 10 ms as a dict of
        :class:`Halt` plus ``predicted_time_to_rest`` (s, the model's, from the state
        when Δ reached 0).
    """
    t = log["t"]
    found = halts(t, log["dq"], log["delta"], rest_speed)
    rested = [h.time_to_rest for h in found if h.time_to_rest is not None]
    listed = []
    for h in found:
        if (h.end if h.end is not None else float(t[-1])) - h.start < 0.01:
            continue
        k = int(np.searchsorted(t, h.start))
        predicted = stopping_time(robot, config, log["q"][k], log["dq"][k], log["q_v"][k], rest_speed)
        listed.append({**asdict(h), "predicted_time_to_rest": predicted})
    return {
        "count": len(found),
        "rest_speed": rest_speed,
        "max_time_to_rest": max(rested) if rested else None,
        "resumed_moving": sum(h.rest is None and h.end is not None for h in found),
        "never_at_rest": sum(h.rest is None and h.end is None for h in found),
        "halts": listed,
    }


# --------------------------------------------------------------------------
# Scenarios: [[humans]] entries with key-point trajectories
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class ScenarioHuman:
    """One ``[[humans]]`` entry of a scenario file (schema: :func:`parse_humans`).

    Attributes:
        name: label for logs and plots.
        human: the body, in its pose at time 0.
        speed: speed bound told to the governor for this person, m/s, on top of
            ``[humans] approach_speed``.
        motion: the key points over time (values ``{"keypoints": (W, K, 3)}``).
    """

    name: str
    human: Human
    speed: float
    motion: Track

    def keypoints_at(self, t: float) -> np.ndarray:
        """(K, 3) key points at time ``t`` (s), linearly interpolated."""
        return self.motion.at(t)["keypoints"]

    def add_to(self, scene) -> int:
        """Add the person, in its pose at time 0, to an ``erg.Scene``; returns its id."""
        return scene.add_human(self.human, speed=self.speed)


def parse_humans(entries: object, field: str = "humans") -> tuple[ScenarioHuman, ...]:
    """The ``[[humans]]`` entries of a scenario file.

    Schema of one entry::

        [[humans]]
        name = "visitor"                  # optional label
        legs = false                      # optional, default false
        radii = { hand = 0.08 }           # optional overrides of DEFAULT_RADII
        speed = 0.0                       # m/s, optional: bound on top of approach_speed
        keypoints = "benchmark"           # the reference pose: "benchmark" or a
                                          # table {head = [x, y, z], neck = ..., ...}
        motion = [                        # required, times strictly increasing: the
          { time = 0.0, offset = [1.5, 0, 0] },  # reference pose, with the waypoint's
          { time = 2.0 },                        # `keypoints` overrides (a table of
          { time = 3.0, keypoints = { r_hand = [0.5, 0.1, 1.1] } },  # some names),
        ]                                 # shifted by `offset` (m, default 0); linear
                                          # in between, held outside the time span

    Raises:
        ValueError: naming the bad field (and every waypoint's pose is checked).
    """
    # erg.scenarios imports this module, so its helpers are imported on use.
    from .scenarios import Track, _Bad, _list_of_tables, _nonnegative, _point, _string, _table

    out = []
    for i, x in enumerate(_list_of_tables(entries, field)):
        f = f"{field}[{i}]"
        _table(x, f, ("name", "legs", "radii", "speed", "keypoints", "motion"), ("keypoints", "motion"))
        legs = x.get("legs", False)
        if not isinstance(legs, bool):
            raise _Bad(f"{f}.legs", f"must be true or false, got {legs!r}")
        base = x["keypoints"]
        if base == "benchmark":
            base = benchmark_keypoints()
        elif not isinstance(base, Mapping):
            raise _Bad(f"{f}.keypoints", f"must be \"benchmark\" or a table of key points, got {base!r}")
        try:
            reference = Human(base, legs=legs, radii=x.get("radii"))
        except ValueError as exc:
            raise _Bad(f, str(exc)) from None
        names = reference.keypoint_names
        times, poses = [], []
        for j, wp in enumerate(_list_of_tables(x["motion"], f"{f}.motion")):
            g = f"{f}.motion[{j}]"
            _table(wp, g, ("time", "offset", "keypoints"), ("time",))
            t = _nonnegative(wp["time"], f"{g}.time")
            if times and not t > times[-1]:
                raise _Bad(f"{g}.time", f"must be > the previous waypoint's ({times[-1]:g}), got {t:g}")
            pose = reference.keypoints.copy()
            overrides = _table(wp.get("keypoints", {}), f"{g}.keypoints", names)
            for name, p in overrides.items():
                pose[names.index(name)] = _point(p, f"{g}.keypoints.{name}")
            pose += _point(wp.get("offset", (0.0, 0.0, 0.0)), f"{g}.offset")
            times.append(t)
            poses.append(pose)
        if not poses:
            raise _Bad(f"{f}.motion", "must have at least one waypoint")
        human = Human(poses[0], legs=legs, radii=reference.radii)
        person = ScenarioHuman(
            name=_string(x.get("name", f), f"{f}.name"),
            human=human,
            speed=_nonnegative(x.get("speed", 0.0), f"{f}.speed"),
            motion=Track(np.array(times), {"keypoints": np.array(poses)}),
        )
        _check_poses(person, f)
        out.append(person)
    return tuple(out)


def _check_poses(person: ScenarioHuman, field: str) -> None:
    """The scene's own checks (coincident capsule ends, ...) on every waypoint."""
    scene = Scene()
    try:
        hid = person.add_to(scene)
        for pose in person.motion.values["keypoints"]:
            scene.update_human(hid, pose)
    except ValueError as exc:
        raise ValueError(f"scenario {field} is not a valid person: {exc}") from None
