"""People in scenario files: ``[[humans]]`` entries, each an ``erg.Human`` moving along
a key-point trajectory (:func:`parse_humans` gives the schema)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .._core import Scene
from ..human import Human, benchmark_keypoints
from .fields import FieldError, list_of_tables, nonnegative, point, string, table
from .records import Track

__all__ = ["ScenarioHuman", "parse_humans"]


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
    out = []
    for i, x in enumerate(list_of_tables(entries, field)):
        f = f"{field}[{i}]"
        table(x, f, ("name", "legs", "radii", "speed", "keypoints", "motion"), ("keypoints", "motion"))
        legs = x.get("legs", False)
        if not isinstance(legs, bool):
            raise FieldError(f"{f}.legs", f"must be true or false, got {legs!r}")
        base = x["keypoints"]
        if base == "benchmark":
            base = benchmark_keypoints()
        elif not isinstance(base, Mapping):
            raise FieldError(f"{f}.keypoints", f"must be \"benchmark\" or a table of key points, got {base!r}")
        try:
            reference = Human(base, legs=legs, radii=x.get("radii"))
        except ValueError as exc:
            raise FieldError(f, str(exc)) from None
        names = reference.keypoint_names
        times, poses = [], []
        for j, wp in enumerate(list_of_tables(x["motion"], f"{f}.motion")):
            g = f"{f}.motion[{j}]"
            table(wp, g, ("time", "offset", "keypoints"), ("time",))
            t = nonnegative(wp["time"], f"{g}.time")
            if times and not t > times[-1]:
                raise FieldError(f"{g}.time", f"must be > the previous waypoint's ({times[-1]:g}), got {t:g}")
            pose = reference.keypoints.copy()
            overrides = table(wp.get("keypoints", {}), f"{g}.keypoints", names)
            for name, p in overrides.items():
                pose[names.index(name)] = point(p, f"{g}.keypoints.{name}")
            pose += point(wp.get("offset", (0.0, 0.0, 0.0)), f"{g}.offset")
            times.append(t)
            poses.append(pose)
        if not poses:
            raise FieldError(f"{f}.motion", "must have at least one waypoint")
        human = Human(poses[0], legs=legs, radii=reference.radii)
        person = ScenarioHuman(
            name=string(x.get("name", f), f"{f}.name"),
            human=human,
            speed=nonnegative(x.get("speed", 0.0), f"{f}.speed"),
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
