"""Simulation scenarios: TOML files describing a run of ``erg.sim.simulate``.

The built-in scenarios are the ``*.toml`` files next to this module (``erg scenarios``
lists them); users write their own in the same format and run them with
``erg simulate path/to/file.toml``. SI units, radians, world frame z up.

Schema (every table optional unless marked *required*)::

    [scenario]                      # required
    name = "reach"                  # default: the file name without .toml
    description = "one line"        # shown by `erg scenarios`
    duration = 6.0                  # s, > 0, required
    robot = "panda"                 # the only robot so far
    scene = "empty"                 # or "benchmark": start from the benchmark scene

    [config]                        # overrides of erg.Config, any of its tables
    torque = { kappa = 0.3 }        # (or [config.torque] kappa = 0.3)

    [plant]                         # the simulated arm (erg.plant.panda); default ideal
    engine = "pinocchio"            # or "mujoco": MuJoCo computes the arm's dynamics
    payload_mass = 0.5              # kg the controller does not know about, on the TCP
    payload_com = [0, 0, 0.05]      # m, in the TCP frame
    mass_scale = 1.0                # factor on every link mass and inertia
    viscous = 0.0                   # N·m·s/rad, scalar or one per joint
    coulomb = 0.0                   # N·m, scalar or one per joint
    noise_q = 0.0                   # rad, std dev of the position measurement
    noise_dq = 0.0                  # rad/s, std dev of the velocity measurement
    delay_ticks = 1                 # measurement delay, control ticks
    substeps = 1                    # plant integration sub-steps per tick
    seed = 0                        # noise seed
    armature = 0.0                  # kg·m², rotor inertia per joint, scalar or one per joint

    [initial]
    q = [0, -0.785, 0, -2.356, 0, 1.571, 0.785]   # rad, inside the joint ranges
                                                  # (default: the benchmark start); dq = 0

    [[obstacles]]                   # any number, added after the `scene` ones
    kind = "sphere"                 # wall | sphere | cylinder | capsule | box
    name = "ball"                   # optional label
    center = [0.5, 0.0, 0.4]        # the erg.Scene.add_<kind> arguments:
    radius = 0.1                    #   wall: normal, offset; sphere: center, radius;
                                    #   cylinder, capsule: p0, p1, radius;
                                    #   box: pose, half_extents
    speed = 0.0                     # m/s, the bound the governor is told (0: static)
    exempt = []                     # robot link names the obstacle ignores
    motion = [                      # optional waypoints, linearly interpolated, held
      { time = 0.0, center = [0.5, 0.0, 0.4] },   # before the first and after the last;
      { time = 2.0, center = [0.5, 0.3, 0.4] },   # any subset of the kind's arguments,
    ]                                             # the same in every waypoint

    [[references]]                  # required, at least one, times strictly increasing
    time = 0.0                      # s, when the governor's target switches to this one
    q = [0.5, 0.2, 0, -1.8, 0, 2.0, 0.8]          # a joint target (rad), or
    # pose = { xyz = [0.4, 0.2, 0.5], rpy = [3.14159, 0, 0] }   # an end-effector pose
    # pose = [[1,0,0,0.4], [0,-1,0,0.2], [0,0,-1,0.5], [0,0,0,1]]  # (4x4, either form)

    [expect]
    outcome = "reach"               # or "approximation": the target is not admissible,
                                    # the arm must settle at an admissible approximation
    target = -1                     # index into references (default: the last)
    tolerance = 0.02                # rad, max joint error for a joint target (and the
                                    # settling band of "approximation")
    position_tolerance = 0.005      # m, for a pose target
    orientation_tolerance = 0.05    # rad, for a pose target

A pose's ``rpy`` is the URDF convention: ``R = Rz(yaw) Ry(pitch) Rx(roll)``. Box poses
take the same two forms. A motion's obstacle speed is not checked against ``speed``:
moving an obstacle faster than the bound the governor was told is a legitimate
experiment, and it voids the guarantee.

Malformed files raise ``ValueError`` naming the field, e.g.
``"my.toml: scenario obstacles[2].radius must be > 0, got -0.1"``.

People: ``[[humans]]`` entries, each an ``erg.Human`` with a key-point trajectory
(schema: ``erg.human.parse_humans``), added after the obstacles and moved every tick.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import os
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .. import benchmark
from .._core import Scene
from ..config import Config, _unknown_keys_message
from ..human import ScenarioHuman, parse_humans
from ..ik import validate_pose
from ..robots import panda

try:  # Python >= 3.11
    import tomllib as _toml
except ModuleNotFoundError:  # pragma: no cover - Python 3.10 fallback
    import tomli as _toml  # type: ignore[no-redef]

__all__ = ["Expect", "Obstacle", "Reference", "Scenario", "Track", "builtin", "load", "rpy_matrix"]

ROBOTS = ("panda",)
SCENES = ("empty", "benchmark")
OUTCOMES = ("reach", "approximation")


class _Bad(ValueError):
    """A field error; ``load`` adds the file name."""

    def __init__(self, field: str, problem: str):
        super().__init__(f"scenario {field} {problem}")


# --------------------------------------------------------------------------
# Field checks: each takes (value, field name) and returns the normalized value.
# --------------------------------------------------------------------------


def _real(x: Any, field: str) -> float:
    if not isinstance(x, numbers.Real) or isinstance(x, bool):
        raise _Bad(field, f"must be a number, got {x!r}")
    if not math.isfinite(x):
        raise _Bad(field, f"must be finite, got {x!r}")
    return float(x)


def _positive(x: Any, field: str) -> float:
    v = _real(x, field)
    if not v > 0.0:
        raise _Bad(field, f"must be > 0, got {x!r}")
    return v


def _nonnegative(x: Any, field: str) -> float:
    v = _real(x, field)
    if not v >= 0.0:
        raise _Bad(field, f"must be >= 0, got {x!r}")
    return v


def _array(x: Any, field: str, shape: tuple[int, ...]) -> np.ndarray:
    try:
        a = np.array(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise _Bad(field, f"must be an array of numbers of shape {shape}, got {x!r}") from None
    if isinstance(x, (str, bool)) or a.shape != shape:
        raise _Bad(field, f"must be an array of numbers of shape {shape}, got {x!r}")
    if not np.all(np.isfinite(a)):
        raise _Bad(field, f"must be finite, got {a.tolist()}")
    return a


def _point(x: Any, field: str) -> np.ndarray:
    return _array(x, field, (3,))


def _positive_point(x: Any, field: str) -> np.ndarray:
    a = _point(x, field)
    if not np.all(a > 0.0):
        raise _Bad(field, f"must be > 0 on every axis, got {a.tolist()}")
    return a


def _string(x: Any, field: str) -> str:
    if not isinstance(x, str):
        raise _Bad(field, f"must be a string, got {x!r}")
    return x


def _choice(x: Any, field: str, choices: tuple[str, ...]) -> str:
    if x not in choices:
        raise _Bad(field, f"must be {' or '.join(repr(c) for c in choices)}, got {x!r}")
    return x


def _table(x: Any, field: str, known: tuple[str, ...], required: tuple[str, ...] = ()) -> Mapping:
    if not isinstance(x, Mapping):
        raise _Bad(field, f"must be a table, got {x!r}")
    unknown = [str(k) for k in x if k not in known]
    if unknown:
        raise ValueError("scenario " + _unknown_keys_message("key", unknown, list(known), f" in {field}"))
    missing = [k for k in required if k not in x]
    if missing:
        raise _Bad(field, f"is missing the required key {missing[0]!r}")
    return x


def _list_of_tables(x: Any, field: str) -> list:
    if not isinstance(x, list) or not all(isinstance(e, Mapping) for e in x):
        raise _Bad(field, f"must be an array of tables ([[{field}]]), got {x!r}")
    return x


def rpy_matrix(rpy) -> np.ndarray:
    """Rotation (3, 3) of roll-pitch-yaw angles (rad), URDF convention Rz(y) Ry(p) Rx(r)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _rpy_of(R: np.ndarray) -> np.ndarray:
    """Roll-pitch-yaw (3,) of a rotation (3, 3), the inverse of :func:`rpy_matrix`."""
    return np.array(
        [math.atan2(R[2, 1], R[2, 2]), math.atan2(-R[2, 0], math.hypot(R[2, 1], R[2, 2])), math.atan2(R[1, 0], R[0, 0])]
    )


def _pose_xyzrpy(x: Any, field: str) -> np.ndarray:
    """A pose, as a table {xyz, rpy} or a 4x4 rigid transform, to (6,) [xyz, rpy].

    The 6-vector is what motion waypoints interpolate; :func:`_pose_matrix` maps it back."""
    if isinstance(x, Mapping):
        _table(x, field, ("xyz", "rpy"), ("xyz",))
        rpy = _point(x.get("rpy", (0.0, 0.0, 0.0)), f"{field}.rpy")
        return np.concatenate((_point(x["xyz"], f"{field}.xyz"), rpy))
    try:
        T = validate_pose(_array(x, field, (4, 4)))
    except _Bad:
        raise _Bad(field, f"must be a table {{xyz, rpy}} or a 4x4 rigid transform, got {x!r}") from None
    except ValueError as exc:
        raise _Bad(field, f"is not a rigid transform: {exc}") from None
    return np.concatenate((T[:3, 3], _rpy_of(T[:3, :3])))


def _pose_matrix(xyzrpy: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rpy_matrix(xyzrpy[3:])
    T[:3, 3] = xyzrpy[:3]
    return T


# The erg.Scene.add_<kind> arguments, in order, with their checks. A box pose is kept
# as (6,) [xyz, rpy] so that motions interpolate it componentwise.
_KINDS: dict[str, tuple[tuple[str, Callable[[Any, str], Any]], ...]] = {
    "wall": (("normal", _point), ("offset", _real)),
    "sphere": (("center", _point), ("radius", _positive)),
    "cylinder": (("p0", _point), ("p1", _point), ("radius", _positive)),
    "capsule": (("p0", _point), ("p1", _point), ("radius", _positive)),
    "box": (("pose", _pose_xyzrpy), ("half_extents", _positive_point)),
}


def _scene_args(values: Mapping[str, Any]) -> dict[str, Any]:
    """Scene argument values as erg.Scene takes them (a box pose as a 4x4 matrix)."""
    return {k: _pose_matrix(v) if k == "pose" else v for k, v in values.items()}


# --------------------------------------------------------------------------
# Records
# --------------------------------------------------------------------------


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
        return _scene_args(values)

    def add_to(self, scene) -> int:
        """Add the obstacle, in its written place, to an ``erg.Scene``; returns its id."""
        args = self.scene_args()
        adder = getattr(scene, f"add_{self.kind}")
        return adder(*(args[name] for name, _ in _KINDS[self.kind]), speed=self.speed, exempt=list(self.exempt))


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
        return dataclasses.replace(self, duration=_positive(duration, "duration"))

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


# --------------------------------------------------------------------------
# Parsing
# --------------------------------------------------------------------------

_SECTIONS = ("scenario", "config", "plant", "initial", "obstacles", "humans", "references", "expect")
_SCENARIO_KEYS = ("name", "description", "duration", "robot", "scene")
_PLANT_KEYS = (
    "payload_mass", "payload_com", "mass_scale", "viscous", "coulomb",
    "noise_q", "noise_dq", "delay_ticks", "substeps", "seed", "engine", "armature",
)
_OBSTACLE_KEYS = ("kind", "name", "speed", "exempt", "motion")


def _benchmark_obstacles() -> list[Obstacle]:
    """The benchmark scene's obstacles (``erg.benchmark.OBSTACLES`` but its person,
    who is a human: :data:`_BENCHMARK_PERSON`) as scenario obstacles."""
    out = []
    for ob in benchmark.OBSTACLES:
        if ob["group"] == "humans":
            continue
        args = {name: check(ob[name], name) for name, check in _KINDS[ob["kind"]]}
        out.append(Obstacle(ob["kind"], ob["name"], args, ob["speed"], tuple(ob["exempt"]), None))
    return out


# The benchmark person (docs/method.md §12), standing still, as a ``[[humans]]`` entry.
_BENCHMARK_PERSON = {"name": "benchmark person", "keypoints": "benchmark", "motion": [{"time": 0.0}]}


def _motion(x: Any, field: str, kind: str) -> Track:
    checks = dict(_KINDS[kind])
    waypoints = _list_of_tables(x, field)
    if len(waypoints) < 1:
        raise _Bad(field, "must have at least one waypoint")
    names = None
    times, columns = [], {}
    for i, wp in enumerate(waypoints):
        f = f"{field}[{i}]"
        _table(wp, f, ("time",) + tuple(checks), ("time",))
        t = _nonnegative(wp["time"], f"{f}.time")
        if times and not t > times[-1]:
            raise _Bad(f"{f}.time", f"must be > the previous waypoint's ({times[-1]:g}), got {t:g}")
        keys = tuple(k for k in wp if k != "time")
        if not keys:
            raise _Bad(f, f"must move at least one of {', '.join(checks)}")
        if names is not None and set(keys) != set(names):
            raise _Bad(f, f"must set the same keys as {field}[0] ({', '.join(names)}), got {', '.join(keys)}")
        names = keys
        times.append(t)
        for k in keys:
            columns.setdefault(k, []).append(checks[k](wp[k], f"{f}.{k}"))
    return Track(np.array(times), {k: np.array(v) for k, v in columns.items()})


def _obstacle(x: Any, field: str, links: list[str]) -> Obstacle:
    if not isinstance(x, Mapping) or "kind" not in x:
        raise _Bad(field, "must be a table with a 'kind'")
    kind = _choice(x["kind"], f"{field}.kind", tuple(_KINDS))
    arg_names = tuple(name for name, _ in _KINDS[kind])
    _table(x, field, _OBSTACLE_KEYS + arg_names, arg_names)
    args = {name: check(x[name], f"{field}.{name}") for name, check in _KINDS[kind]}
    exempt = x.get("exempt", [])
    if not isinstance(exempt, list) or not all(isinstance(e, str) for e in exempt):
        raise _Bad(f"{field}.exempt", f"must be an array of link names, got {exempt!r}")
    bad = [e for e in exempt if e not in links]
    if bad:
        raise _Bad(f"{field}.exempt", f"names unknown links {bad}; the robot's links: {', '.join(links)}")
    motion = _motion(x["motion"], f"{field}.motion", kind) if "motion" in x else None
    ob = Obstacle(
        kind=kind,
        name=_string(x.get("name", field), f"{field}.name"),
        args=args,
        speed=_nonnegative(x.get("speed", 0.0), f"{field}.speed"),
        exempt=tuple(exempt),
        motion=motion,
    )
    # The scene's own checks (e.g. a zero wall normal, coincident end points), on the
    # written place and on every waypoint.
    try:
        scene = Scene()
        oid = ob.add_to(scene)
        if motion is not None:
            for t in motion.times:
                args = ob.scene_args(t)
                scene.update(oid, **{k: args[k] for k in motion.values})
    except ValueError as exc:
        raise _Bad(field, f"is not a valid {kind}: {exc}") from None
    return ob


def _reference(x: Any, field: str, nq: int, duration: float) -> Reference:
    _table(x, field, ("time", "q", "pose"), ("time",))
    t = _nonnegative(x["time"], f"{field}.time")
    if not t < duration:
        raise _Bad(f"{field}.time", f"must be < scenario.duration ({duration:g} s), got {t:g}")
    if ("q" in x) == ("pose" in x):
        raise _Bad(field, "must have exactly one of 'q' (a joint target) and 'pose' (an end-effector pose)")
    if "q" in x:
        return Reference(t, q=_array(x["q"], f"{field}.q", (nq,)))
    return Reference(t, pose=_pose_matrix(_pose_xyzrpy(x["pose"], f"{field}.pose")))


def _plant(x: Any) -> dict[str, Any]:
    """The [plant] table as ``erg.plant.panda`` keyword arguments; the plant validates the values."""
    from .. import plant  # see Scenario.build_plant

    kwargs = dict(_table(x, "plant", _PLANT_KEYS))
    try:
        plant.panda(**kwargs)
    except ValueError as exc:
        raise ValueError(f"scenario plant.{exc}") from None
    return kwargs


def _expect(x: Any, n_refs: int) -> Expect:
    _table(x, "expect", tuple(f.name for f in dataclasses.fields(Expect)))
    target = x.get("target", -1)
    if not isinstance(target, int) or isinstance(target, bool) or not -n_refs <= target < n_refs:
        raise _Bad("expect.target", f"must be an index into the {n_refs} references, got {target!r}")
    return Expect(
        outcome=_choice(x.get("outcome", "reach"), "expect.outcome", OUTCOMES),
        target=target % n_refs,
        tolerance=_positive(x.get("tolerance", Expect.tolerance), "expect.tolerance"),
        position_tolerance=_positive(x.get("position_tolerance", Expect.position_tolerance), "expect.position_tolerance"),
        orientation_tolerance=_positive(
            x.get("orientation_tolerance", Expect.orientation_tolerance), "expect.orientation_tolerance"
        ),
    )


def parse(data: Mapping[str, Any], source: Path) -> Scenario:
    """A :class:`Scenario` from the parsed TOML ``data`` of the file ``source``.

    Raises:
        ValueError: naming the bad field ("scenario <field> ...").
    """
    _table(data, "(top level)", _SECTIONS, ("scenario", "references"))
    head = _table(data["scenario"], "scenario", _SCENARIO_KEYS, ("duration",))
    duration = _positive(head["duration"], "scenario.duration")
    robot_name = _choice(head.get("robot", "panda"), "scenario.robot", ROBOTS)
    robot = panda()
    try:
        config = Config().updated(data.get("config", {}))
        config.check_robot(robot)
    except ValueError as exc:
        raise ValueError(f"scenario config: {exc}") from None

    initial = _table(data.get("initial", {}), "initial", ("q",))
    q0 = _array(initial.get("q", benchmark.Q_START), "initial.q", (robot.nq,))
    outside = np.flatnonzero((q0 < robot.q_min) | (q0 > robot.q_max))
    if outside.size:
        j = int(outside[0])
        raise _Bad(
            f"initial.q[{j}]",
            f"= {q0[j]:g} rad is outside the joint range [{robot.q_min[j]:g}, {robot.q_max[j]:g}]",
        )

    scene = _choice(head.get("scene", "empty"), "scenario.scene", SCENES)
    obstacles = _benchmark_obstacles() if scene == "benchmark" else []
    entries = _list_of_tables(data.get("obstacles", []), "obstacles")
    obstacles += [_obstacle(x, f"obstacles[{i}]", robot.frame_names) for i, x in enumerate(entries)]

    entries = _list_of_tables(data["references"], "references")
    refs = [_reference(x, f"references[{i}]", robot.nq, duration) for i, x in enumerate(entries)]
    if not refs:
        raise _Bad("references", "must have at least one entry")
    for i in range(1, len(refs)):
        if not refs[i].time > refs[i - 1].time:
            raise _Bad(f"references[{i}].time", f"must be > references[{i - 1}].time ({refs[i - 1].time:g})")

    return Scenario(
        name=_string(head.get("name", source.stem), "scenario.name"),
        description=_string(head.get("description", ""), "scenario.description"),
        duration=duration,
        robot=robot_name,
        config=config,
        plant=_plant(data.get("plant", {})),
        initial_q=q0,
        obstacles=tuple(obstacles),
        references=tuple(refs),
        expect=_expect(data.get("expect", {}), len(refs)),
        source=source,
        humans=parse_humans(([_BENCHMARK_PERSON] if scene == "benchmark" else []) + list(data.get("humans", []))),
    )


def _builtin_dir():
    return resources.files(__name__)


def builtin() -> dict[str, str]:
    """The built-in scenarios: {name: description}, sorted by name."""
    out = {}
    for entry in sorted(_builtin_dir().iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".toml"):
            head = _toml.loads(entry.read_text(encoding="utf-8")).get("scenario", {})
            out[entry.name[: -len(".toml")]] = head.get("description", "")
    return out


def load(name_or_path: str | os.PathLike) -> Scenario:
    """A built-in scenario by name (see :func:`builtin`), or a scenario file by path.

    Raises:
        ValueError: unknown name, unreadable or malformed file; the message names the
            file and the bad field.
    """
    text = str(name_or_path)
    if text in builtin():
        path = Path(str(_builtin_dir() / f"{text}.toml"))
    else:
        path = Path(text)
        if not path.is_file():
            raise ValueError(
                f"no scenario file {text!r} and no built-in scenario of that name; "
                f"built-in: {', '.join(builtin())}"
            )
    try:
        data = _toml.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read: {exc}") from None
    except _toml.TOMLDecodeError as exc:
        raise ValueError(f"{path}: invalid TOML: {exc}") from None
    try:
        return parse(data, path)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
