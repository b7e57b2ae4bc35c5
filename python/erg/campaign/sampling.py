"""One episode drawn from a spec: an ordinary scenario, as the data of a scenario file.

:func:`sample_episode` turns (spec, seed, index) into the parsed-TOML form of a scenario
(``erg.scenarios`` schema): only numbers, strings, booleans, lists and tables, so that
``tomli_w`` writes it and ``erg simulate`` reads back exactly what the campaign ran. Every
draw comes from ``numpy.random.default_rng([seed, index])`` in a fixed order, so an
episode depends on (spec, seed, index) only — not on the worker that runs it, nor on the
episodes before it.

What is drawn, in order: the duration; the plant's mismatch (and its noise seed); the
start configuration (uniform per joint around the benchmark start, inside the joint
ranges and clear of itself); the obstacles (kind by kind, each redrawn until it keeps
``scene.clearance`` from the arm at the start, or left out); the people (a benchmark
person turned to face the base, walking a straight line at a constant speed below
``humans.speed_bound``, the governor's ``approach_speed``); the targets (joint or pose;
the last one inadmissible — inside an obstacle — with ``targets.inadmissible_fraction``,
expected then to be approximated, not reached).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .. import benchmark
from .._core import Scene
from ..human import Human, benchmark_keypoints
from ..robots import panda
from ..scenarios import rpy_matrix

__all__ = ["KINDS", "sample_episode"]

#: The obstacle kinds a spec counts, in the order they are drawn, with their spec keys.
KINDS = {"wall": "walls", "sphere": "spheres", "cylinder": "cylinders", "capsule": "capsules", "box": "boxes"}

_robot = None


def _model():
    """The controller's model, built once per process (the checks only read it)."""
    global _robot
    if _robot is None:
        _robot = panda()
    return _robot


def _uniform(rng: np.random.Generator, bounds) -> float:
    lo, hi = bounds
    return float(rng.uniform(lo, hi)) if hi > lo else float(lo)


def _integer(rng: np.random.Generator, bounds) -> int:
    lo, hi = bounds
    return int(rng.integers(lo, hi + 1))


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def sample_episode(spec: dict[str, Any], seed: int, index: int) -> tuple[dict[str, Any], dict[str, Any]]:
    """Episode ``index`` of the campaign of ``spec`` and ``seed``.

    Args:
        spec: a parsed spec (``erg.campaign.spec.load_spec``).
        seed: the campaign's seed (>= 0).
        index: the episode's index (>= 0).

    Returns:
        (data, info): ``data`` the scenario as parsed TOML (``erg.scenarios.parse`` reads
        it), ``info`` what was drawn, for the episode's row: ``engine``, the obstacle count
        per kind (``n_wall``, ...), ``n_moving``, ``n_humans``, ``human_speed`` (m/s, the
        fastest person; 0 without), ``target_kind`` ("q" or "pose"), ``admissible``
        (whether the judged target is), ``within_bounds`` (every person and moving
        obstacle no faster than the bound the governor is told).
    """
    rng = np.random.default_rng([seed, index])
    robot = _model()
    duration = round(_uniform(rng, spec["campaign"]["duration"]), 3)
    plant = _plant(rng, spec["plant"])
    q0 = _initial(rng, robot, spec["initial"]["spread"])
    scene = Scene()
    obstacles, counts = _obstacles(rng, robot, q0, spec["scene"], duration, scene)
    humans, human_speed = _humans(rng, robot, q0, spec["humans"], duration)
    refs, kind, admissible = _targets(rng, robot, q0, spec["targets"], duration, scene)

    config = {k: dict(v) if isinstance(v, dict) else v for k, v in spec["config"].items()}
    if humans:
        config["humans"] = {**config.get("humans", {}), "approach_speed": float(spec["humans"]["speed_bound"])}
    data = {
        "scenario": {
            "name": f"episode-{index:06d}",
            "description": f"erg campaign, seed {seed}, episode {index}",
            "duration": duration,
            "robot": "panda",
        },
        "config": config,
        "plant": plant,
        "initial": {"q": q0.tolist()},
        "obstacles": obstacles,
        "humans": humans,
        "references": refs,
        "expect": {**spec["expect"], "outcome": "reach" if admissible else "approximation"},
    }
    info = {
        "engine": plant["engine"],
        **{f"n_{k}": counts[k] for k in KINDS},
        "n_moving": sum(1 for ob in obstacles if "motion" in ob),
        "n_humans": len(humans),
        "human_speed": human_speed,
        "target_kind": kind,
        "admissible": admissible,
        "within_bounds": human_speed <= spec["humans"]["speed_bound"],
    }
    return data, info


def _plant(rng: np.random.Generator, spec: dict[str, Any]) -> dict[str, Any]:
    """The [plant] table: each range drawn, the engine one of the spec's."""
    out: dict[str, Any] = {}
    for key, value in spec.items():
        if key == "engine":
            out[key] = value[int(rng.integers(len(value)))]
        elif key in ("delay_ticks", "substeps"):
            out[key] = _integer(rng, value)
        elif key == "payload_com":
            out[key] = list(value)
        else:
            out[key] = _uniform(rng, value)
    out["seed"] = int(rng.integers(2**31))
    return out


def _clear_of_itself(robot, q: np.ndarray, clearance: float) -> bool:
    return robot.min_self_distance(q) >= clearance


def _initial(rng: np.random.Generator, robot, spread: float) -> np.ndarray:
    """A start configuration around the benchmark start, inside the ranges, clear of
    itself and of the floor (the benchmark start if 100 draws are not)."""
    start = np.array(benchmark.Q_START)
    floor = _floor_scene()
    lo, hi = robot.q_min + 0.05, robot.q_max - 0.05
    for _ in range(100):
        q = np.clip(start + rng.uniform(-spread, spread, size=robot.nq), lo, hi)
        if _clear_of_itself(robot, q, 0.02) and robot.min_distance(q, floor) >= 0.05:
            return q
    return start


def _floor_scene() -> Scene:
    scene = Scene()
    f = benchmark.FLOOR
    scene.add_wall(f["normal"], f["offset"], exempt=list(f["exempt"]))
    return scene


def _obstacle(rng: np.random.Generator, kind: str, spec: dict[str, Any]) -> dict[str, Any]:
    """One obstacle's [[obstacles]] table (its place), drawn."""
    lo, hi = np.array(spec["region_min"]), np.array(spec["region_max"])
    if kind == "wall":
        azimuth = rng.uniform(-math.pi, math.pi)
        return {"normal": [math.cos(azimuth), math.sin(azimuth), 0.0],
                "offset": _uniform(rng, spec["wall_distance"])}
    center = rng.uniform(lo, hi)
    if kind == "sphere":
        return {"center": center.tolist(), "radius": _uniform(rng, spec["radius"])}
    if kind in ("cylinder", "capsule"):
        half = 0.5 * _uniform(rng, spec["length"]) * _unit(rng)
        return {"p0": (center - half).tolist(), "p1": (center + half).tolist(), "radius": _uniform(rng, spec["radius"])}
    rpy = rng.uniform(-math.pi, math.pi, size=3)
    return {"pose": {"xyz": center.tolist(), "rpy": rpy.tolist()},
            "half_extents": [_uniform(rng, spec["half_extent"]) for _ in range(3)]}


def _moved(ob: dict[str, Any], kind: str, shift: np.ndarray) -> dict[str, Any]:
    """The place-defining arguments of ``ob`` shifted by ``shift`` (m)."""
    if kind == "sphere":
        return {"center": (np.array(ob["center"]) + shift).tolist()}
    if kind in ("cylinder", "capsule"):
        return {"p0": (np.array(ob["p0"]) + shift).tolist(), "p1": (np.array(ob["p1"]) + shift).tolist()}
    return {"pose": {"xyz": (np.array(ob["pose"]["xyz"]) + shift).tolist(), "rpy": ob["pose"]["rpy"]}}


def _add(scene: Scene, kind: str, ob: dict[str, Any], exempt=()) -> int:
    if kind == "box":
        pose = np.eye(4)
        pose[:3, :3] = rpy_matrix(ob["pose"]["rpy"])
        pose[:3, 3] = ob["pose"]["xyz"]
        return scene.add_box(pose, ob["half_extents"])
    names = {"wall": ("normal", "offset"), "sphere": ("center", "radius"),
             "cylinder": ("p0", "p1", "radius"), "capsule": ("p0", "p1", "radius")}[kind]
    return getattr(scene, f"add_{kind}")(*(ob[n] for n in names), exempt=list(exempt))


def _obstacles(rng, robot, q0, spec, duration, scene) -> tuple[list[dict[str, Any]], dict[str, int]]:
    """The [[obstacles]] tables (each also added to ``scene``, static and at its start,
    for the target checks) and how many of each kind were kept."""
    out: list[dict[str, Any]] = []
    counts = dict.fromkeys(KINDS, 0)
    if spec["floor"]:
        f = benchmark.FLOOR
        floor = {"kind": "wall", "name": "floor", "normal": list(f["normal"]), "offset": f["offset"],
                 "exempt": list(f["exempt"])}
        out.append(floor)
        _add(scene, "wall", floor, f["exempt"])
    for kind in KINDS:
        for i in range(_integer(rng, spec[KINDS[kind]])):
            moving = kind != "wall" and rng.uniform() < spec["moving_fraction"]
            speed = _uniform(rng, spec["speed"]) if moving else 0.0
            heading = _unit(rng)
            for _ in range(spec["attempts"]):
                ob = _obstacle(rng, kind, spec)
                probe = Scene()
                _add(probe, kind, ob)
                if robot.min_distance(q0, probe) >= spec["clearance"]:
                    break
            else:
                continue  # no place clear of the arm: left out
            entry = {"kind": kind, "name": f"{kind}_{i}", **ob}
            if moving:
                entry["speed"] = speed
                entry["motion"] = [{"time": 0.0, **_moved(ob, kind, np.zeros(3))},
                                   {"time": duration, **_moved(ob, kind, speed * duration * heading)}]
            out.append(entry)
            _add(scene, kind, ob)
            counts[kind] += 1
    return out, counts


def _humans(rng, robot, q0, spec, duration) -> tuple[list[dict[str, Any]], float]:
    """The [[humans]] tables: the benchmark person turned to face the base, walking a
    straight line; and the fastest one's speed (m/s)."""
    out: list[dict[str, Any]] = []
    fastest = 0.0
    base = benchmark_keypoints()
    pelvis = base["pelvis"]
    for i in range(_integer(rng, spec["count"])):
        speed = _uniform(rng, spec["speed"])
        for _ in range(spec["attempts"]):
            azimuth = rng.uniform(-math.pi, math.pi)
            start = _uniform(rng, spec["distance"]) * np.array([math.cos(azimuth), math.sin(azimuth), 0.0])
            heading = rng.uniform(-math.pi, math.pi)
            velocity = speed * np.array([math.cos(heading), math.sin(heading), 0.0])
            # The closest the pelvis's path comes to the base axis over the episode.
            s = np.clip(-start[:2] @ velocity[:2] / max(velocity[:2] @ velocity[:2], 1e-12), 0.0, duration)
            if np.linalg.norm(start[:2] + s * velocity[:2]) >= spec["min_distance"]:
                break
        else:
            continue
        c, s_ = math.cos(azimuth), math.sin(azimuth)
        turn = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
        # The benchmark person stands on +x facing -x; turned by the azimuth about its
        # pelvis's vertical, then moved so that its pelvis is at ``start``.
        keypoints = {name: (turn @ (p - pelvis) + [start[0], start[1], pelvis[2]]).tolist() for name, p in base.items()}
        person = Human(keypoints)
        probe = Scene()
        probe.add_human(person)
        if robot.min_distance(q0, probe) < 0.1:
            continue
        out.append({
            "name": f"person_{i}",
            "keypoints": keypoints,
            "motion": [{"time": 0.0}, {"time": duration, "offset": (velocity * duration).tolist()}],
        })
        fastest = max(fastest, speed)
    return out, fastest


def _targets(rng, robot, q0, spec, duration, scene) -> tuple[list[dict[str, Any]], str, bool]:
    """The [[references]] tables, evenly spread over the first half of the episode
    (the last one at 0 for one target); the kind of the last one and whether it is
    admissible."""
    n = _integer(rng, spec["count"])
    lo, hi = robot.q_min + 0.05, robot.q_max - 0.05
    refs = []
    previous = q0
    kind, admissible = "q", True
    for i in range(n):
        last = i == n - 1
        want_admissible = not (last and rng.uniform() < spec["inadmissible_fraction"])
        # An inadmissible pose could still have an admissible inverse: only joint targets are.
        pose = rng.uniform() < spec["pose_fraction"] and want_admissible
        q, ok = previous, False
        for _ in range(spec["attempts"]):
            q = np.clip(previous + rng.uniform(-spec["spread"], spec["spread"], size=robot.nq), lo, hi)
            d = robot.min_distance(q, scene)
            if want_admissible:
                ok = d >= spec["clearance"] and _clear_of_itself(robot, q, spec["clearance"])
            else:
                ok = d < 0.0 and _clear_of_itself(robot, q, spec["clearance"])
            if ok:
                break
        if not ok:  # none found: the previous reference again (admissible)
            q, want_admissible = previous, True
        time = round(0.5 * duration * i / n, 3)
        if pose:
            T = robot.frame_placement(q)
            refs.append({"time": time, "pose": T.tolist()})
        else:
            refs.append({"time": time, "q": q.tolist()})
        previous = q
        kind, admissible = ("pose" if pose else "q"), want_admissible
    return refs, kind, admissible
