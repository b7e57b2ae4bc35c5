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
(schema: ``erg.scenarios.humans.parse_humans``), added after the obstacles and moved every tick.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .. import benchmark
from .._checks import parse_toml_file
from .._core import Scene
from ..config import Config
from ..robots import panda
from .fields import (FieldError, array, choice, list_of_tables, nonnegative, pose_matrix, pose_xyzrpy, positive,
                     rpy_matrix, string, table)
from .humans import ScenarioHuman, parse_humans
from .records import OBSTACLE_ARGS, Expect, Obstacle, Reference, Scenario, Track

try:  # Python >= 3.11
    import tomllib as _toml
except ModuleNotFoundError:  # pragma: no cover - Python 3.10 fallback
    import tomli as _toml  # type: ignore[no-redef]

__all__ = ["Expect", "Obstacle", "Reference", "Scenario", "ScenarioHuman", "Track", "builtin", "load", "parse",
           "parse_humans", "rpy_matrix"]

ROBOTS = ("panda",)
SCENES = ("empty", "benchmark")
OUTCOMES = ("reach", "approximation")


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
        args = {name: check(ob[name], name) for name, check in OBSTACLE_ARGS[ob["kind"]]}
        out.append(Obstacle(ob["kind"], ob["name"], args, ob["speed"], tuple(ob["exempt"]), None))
    return out


# The benchmark person (docs/method.md §12), standing still, as a ``[[humans]]`` entry.
_BENCHMARK_PERSON = {"name": "benchmark person", "keypoints": "benchmark", "motion": [{"time": 0.0}]}


def _motion(x: Any, field: str, kind: str) -> Track:
    checks = dict(OBSTACLE_ARGS[kind])
    waypoints = list_of_tables(x, field)
    if len(waypoints) < 1:
        raise FieldError(field, "must have at least one waypoint")
    names = None
    times, columns = [], {}
    for i, wp in enumerate(waypoints):
        f = f"{field}[{i}]"
        table(wp, f, ("time",) + tuple(checks), ("time",))
        t = nonnegative(wp["time"], f"{f}.time")
        if times and not t > times[-1]:
            raise FieldError(f"{f}.time", f"must be > the previous waypoint's ({times[-1]:g}), got {t:g}")
        keys = tuple(k for k in wp if k != "time")
        if not keys:
            raise FieldError(f, f"must move at least one of {', '.join(checks)}")
        if names is not None and set(keys) != set(names):
            raise FieldError(f, f"must set the same keys as {field}[0] ({', '.join(names)}), got {', '.join(keys)}")
        names = keys
        times.append(t)
        for k in keys:
            columns.setdefault(k, []).append(checks[k](wp[k], f"{f}.{k}"))
    return Track(np.array(times), {k: np.array(v) for k, v in columns.items()})


def _obstacle(x: Any, field: str, links: list[str]) -> Obstacle:
    if not isinstance(x, Mapping) or "kind" not in x:
        raise FieldError(field, "must be a table with a 'kind'")
    kind = choice(x["kind"], f"{field}.kind", tuple(OBSTACLE_ARGS))
    arg_names = tuple(name for name, _ in OBSTACLE_ARGS[kind])
    table(x, field, _OBSTACLE_KEYS + arg_names, arg_names)
    args = {name: check(x[name], f"{field}.{name}") for name, check in OBSTACLE_ARGS[kind]}
    exempt = x.get("exempt", [])
    if not isinstance(exempt, list) or not all(isinstance(e, str) for e in exempt):
        raise FieldError(f"{field}.exempt", f"must be an array of link names, got {exempt!r}")
    bad = [e for e in exempt if e not in links]
    if bad:
        raise FieldError(f"{field}.exempt", f"names unknown links {bad}; the robot's links: {', '.join(links)}")
    motion = _motion(x["motion"], f"{field}.motion", kind) if "motion" in x else None
    ob = Obstacle(
        kind=kind,
        name=string(x.get("name", field), f"{field}.name"),
        args=args,
        speed=nonnegative(x.get("speed", 0.0), f"{field}.speed"),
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
        raise FieldError(field, f"is not a valid {kind}: {exc}") from None
    return ob


def _reference(x: Any, field: str, nq: int, duration: float) -> Reference:
    table(x, field, ("time", "q", "pose"), ("time",))
    t = nonnegative(x["time"], f"{field}.time")
    if not t < duration:
        raise FieldError(f"{field}.time", f"must be < scenario.duration ({duration:g} s), got {t:g}")
    if ("q" in x) == ("pose" in x):
        raise FieldError(field, "must have exactly one of 'q' (a joint target) and 'pose' (an end-effector pose)")
    if "q" in x:
        return Reference(t, q=array(x["q"], f"{field}.q", (nq,)))
    return Reference(t, pose=pose_matrix(pose_xyzrpy(x["pose"], f"{field}.pose")))


def _plant(x: Any) -> dict[str, Any]:
    """The [plant] table as ``erg.plant.panda`` keyword arguments; the plant validates the values."""
    from .. import plant  # see Scenario.build_plant

    kwargs = dict(table(x, "plant", _PLANT_KEYS))
    try:
        plant.panda(**kwargs)
    except ValueError as exc:
        raise ValueError(f"scenario plant.{exc}") from None
    return kwargs


def _expect(x: Any, n_refs: int) -> Expect:
    table(x, "expect", tuple(f.name for f in dataclasses.fields(Expect)))
    target = x.get("target", -1)
    if not isinstance(target, int) or isinstance(target, bool) or not -n_refs <= target < n_refs:
        raise FieldError("expect.target", f"must be an index into the {n_refs} references, got {target!r}")
    return Expect(
        outcome=choice(x.get("outcome", "reach"), "expect.outcome", OUTCOMES),
        target=target % n_refs,
        tolerance=positive(x.get("tolerance", Expect.tolerance), "expect.tolerance"),
        position_tolerance=positive(x.get("position_tolerance", Expect.position_tolerance), "expect.position_tolerance"),
        orientation_tolerance=positive(
            x.get("orientation_tolerance", Expect.orientation_tolerance), "expect.orientation_tolerance"
        ),
    )


def parse(data: Mapping[str, Any], source: Path) -> Scenario:
    """A :class:`Scenario` from the parsed TOML ``data`` of the file ``source``.

    Raises:
        ValueError: naming the bad field ("scenario <field> ...").
    """
    table(data, "(top level)", _SECTIONS, ("scenario", "references"))
    head = table(data["scenario"], "scenario", _SCENARIO_KEYS, ("duration",))
    duration = positive(head["duration"], "scenario.duration")
    robot_name = choice(head.get("robot", "panda"), "scenario.robot", ROBOTS)
    robot = panda()
    try:
        config = Config().updated(data.get("config", {}))
        config.check_robot(robot)
    except ValueError as exc:
        raise ValueError(f"scenario config: {exc}") from None

    initial = table(data.get("initial", {}), "initial", ("q",))
    q0 = array(initial.get("q", benchmark.Q_START), "initial.q", (robot.nq,))
    outside = np.flatnonzero((q0 < robot.q_min) | (q0 > robot.q_max))
    if outside.size:
        j = int(outside[0])
        raise FieldError(
            f"initial.q[{j}]",
            f"= {q0[j]:g} rad is outside the joint range [{robot.q_min[j]:g}, {robot.q_max[j]:g}]",
        )

    scene = choice(head.get("scene", "empty"), "scenario.scene", SCENES)
    obstacles = _benchmark_obstacles() if scene == "benchmark" else []
    entries = list_of_tables(data.get("obstacles", []), "obstacles")
    obstacles += [_obstacle(x, f"obstacles[{i}]", robot.frame_names) for i, x in enumerate(entries)]

    entries = list_of_tables(data["references"], "references")
    refs = [_reference(x, f"references[{i}]", robot.nq, duration) for i, x in enumerate(entries)]
    if not refs:
        raise FieldError("references", "must have at least one entry")
    for i in range(1, len(refs)):
        if not refs[i].time > refs[i - 1].time:
            raise FieldError(f"references[{i}].time", f"must be > references[{i - 1}].time ({refs[i - 1].time:g})")

    return Scenario(
        name=string(head.get("name", source.stem), "scenario.name"),
        description=string(head.get("description", ""), "scenario.description"),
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
    return parse_toml_file(path, lambda data: parse(data, path))
