"""The scenario schema as records: what ``erg.scenarios.parse`` makes of a file."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from .._core import Scene
from ..config import Config
from ..robots import panda
from .fields import point, pose_matrix, pose_xyzrpy, positive, positive_point, real

if TYPE_CHECKING:
    from .humans import ScenarioHuman

__all__ = ["OBSTACLE_ARGS", "Expect", "Obstacle", "Reference", "Scenario", "Track", "scene_args"]

# The erg.Scene.add_<kind> arguments, in order, with their checks. A box pose is kept
# as (6,) [xyz, rpy] so that motions interpolate it componentwise.
OBSTACLE_ARGS: dict[str, tuple[tuple[str, Callable[[Any, str], Any]], ...]] = {
    "wall": (("normal", point), ("offset", real)),
    "sphere": (("center", point), ("radius", positive)),
    "cylinder": (("p0", point), ("p1", point), ("radius", positive)),
    "capsule": (("p0", point), ("p1", point), ("radius", positive)),
    "box": (("pose", pose_xyzrpy), ("half_extents", positive_point)),
}


def scene_args(values: Mapping[str, Any]) -> dict[str, Any]:
    """Scene argument values as erg.Scene takes them (a box pose as a 4x4 matrix)."""
    return {k: pose_matrix(v) if k == "pose" else v for k, v in values.items()}


@dataclass(frozen=True)
class Track:
    """Piecewise-linear waypoints, held constant outside their time span.

    Attributes:
        times: (K,) strictly increasing, s.
        values: {name: (K, ...) array}: the value of each named quantity at each time.
    """

    times: np.ndarray
    values: Mapping[str, np.ndarray]

    def at(self, t: float) -> dict[str, np.ndarray]:
        """The interpolated values at time ``t`` (s), one array per name."""
        k = int(np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, self.times.size - 1))
        if k == self.times.size - 1 or t <= self.times[0]:
            return {name: v[k].copy() for name, v in self.values.items()}
        s = (t - self.times[k]) / (self.times[k + 1] - self.times[k])
        return {name: (1.0 - s) * v[k] + s * v[k + 1] for name, v in self.values.items()}


@dataclass(frozen=True)
class Obstacle:
    """One ``[[obstacles]]`` entry.

    Attributes:
        kind: "wall" | "sphere" | "cylinder" | "capsule" | "box".
        name: label for logs and plots.
        args: the add_<kind> arguments (a box pose as (6,) [xyz, rpy]).
        speed: speed bound given to the governor, m/s.
        exempt: robot link names the obstacle ignores.
        motion: scripted motion of some of ``args``, or None for a fixed obstacle.
    """

    kind: str
    name: str
    args: Mapping[str, Any]
    speed: float
    exempt: tuple[str, ...]
    motion: Track | None

    def scene_args(self, t: float | None = None) -> dict[str, Any]:
        """The add_<kind> arguments at time ``t`` (s; None: the ones written in the file)."""
        values = dict(self.args)
        if t is not None and self.motion is not None:
            values.update(self.motion.at(t))
        return scene_args(values)

    def add_to(self, scene) -> int:
        """Add the obstacle, in its written place, to an ``erg.Scene``; returns its id."""
        args = self.scene_args()
        adder = getattr(scene, f"add_{self.kind}")
        return adder(*(args[name] for name, _ in OBSTACLE_ARGS[self.kind]), speed=self.speed, exempt=list(self.exempt))


@dataclass(frozen=True)
class Reference:
    """One ``[[references]]`` entry: the target from ``time`` (s) on; exactly one of
    ``q`` ((nq,) rad) and ``pose`` ((4, 4) world pose of the end effector) is set."""

    time: float
    q: np.ndarray | None = None
    pose: np.ndarray | None = None


@dataclass(frozen=True)
class Expect:
    """``[expect]``: what counts as success.

    Attributes:
        outcome: "reach" (the target is reached) or "approximation" (it is not
            admissible; the arm settles at an admissible configuration instead).
        target: index into the references (normalized to >= 0).
        tolerance: rad, max joint error for a joint target; for "approximation" the
            band within which the arm must stay around where it settles.
        position_tolerance: m, for a pose target.
        orientation_tolerance: rad, for a pose target.
    """

    outcome: str = "reach"
    target: int = -1
    tolerance: float = 0.02
    position_tolerance: float = 0.005
    orientation_tolerance: float = 0.05


@dataclass(frozen=True)
class Scenario:
    """A parsed, validated scenario (see the module docstring for the file format).

    Attributes:
        name, description: identification.
        duration: simulated time, s.
        robot: robot name ("panda").
        config: the governor's configuration (defaults with the file's overrides).
        plant: keyword arguments of ``erg.plant.panda`` (``engine`` and the plant's).
        initial_q: (nq,) start configuration, rad (dq = 0).
        obstacles: the scene, in the order the obstacles are added.
        references: the targets, by increasing time.
        expect: success criterion.
        source: the file it came from.
        humans: the people (``[[humans]]``, ``erg.human.parse_humans``), moving along
            their key-point trajectories.
    """

    name: str
    description: str
    duration: float
    robot: str
    config: Config
    plant: Mapping[str, Any]
    initial_q: np.ndarray
    obstacles: tuple[Obstacle, ...]
    references: tuple[Reference, ...]
    expect: Expect
    source: Path
    humans: tuple[ScenarioHuman, ...] = ()

    def with_duration(self, duration: float) -> "Scenario":
        """The same scenario run for ``duration`` s (> 0) instead; references after it
        are never applied."""
        return dataclasses.replace(self, duration=positive(duration, "duration"))

    def build_robot(self):
        """The controller's model, a new ``erg.Robot``."""
        return panda()

    def build_plant(self):
        """The simulated arm, a new ``erg.plant.panda`` of the file's engine at 1 kHz with
        its mismatch."""
        from .. import plant  # here, not at the top: Pinocchio takes ~0.5 s to import

        return plant.panda(**self.plant)

    def build_scene(self):
        """A new ``erg.Scene`` with the obstacles, then the people (their ids:
        ``scene.human_ids``, in ``humans`` order); returns (scene, obstacle ids in
        obstacle order)."""
        scene = Scene()
        ids = [ob.add_to(scene) for ob in self.obstacles]
        for person in self.humans:
            person.add_to(scene)
        return scene, ids
