"""An interactive 3-D replay of a simulation run: one self-contained HTML file.

``write_replay(result_or_log, path)`` writes a page that opens offline in a browser (no
server, no network: every script and the run's data are inside the file). It shows the
arm's collision capsules at the true state ``q`` and, translucent, at the applied
reference ``q_v`` (the ghost arm); the obstacles and people of the scenario, moving as
the run moved them; the end-effector path; the closest robot–obstacle (or person) pair
as a segment coloured by its distance; a timeline slider with play/pause and speed; and
per frame the time, Δ, the class that limited Δ and the minimum distances.

The run is subsampled to ``fps`` frames per simulated second (30 by default: the
display rate: 421 frames and 1.8 MB for the 14 s ``obstacles`` run, 0.85 MB of it
three.js).

Why three.js, embedded: the page needs a text panel, a coloured closest-pair segment
and its own timeline, which meshcat's static export (an animation of scene-tree
transforms with its own controls) does not give, and both meshcat and viser would add
heavy runtime dependencies (pyzmq, tornado, websockets, ...) to draw what a few hundred
lines of three.js draw. The page uses three.js r111 (MIT; ``erg/_replay/``, with its
licence) as Debian ships it (``libjs-three``): the classic single-file build with a
global ``THREE``, so that it can be inlined in a plain ``<script>`` without a bundler,
and no Python package is needed at all.

The data the page plays is the JSON in its ``<script id="erg-replay-data">`` element
(:func:`replay_data` builds it): ``t``, ``q``, ``q_v``, ``ee`` (the end-effector
position), ``delta``, ``limiting`` (class names), distances, per-frame link poses and
moving shapes, and the closest pair.
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["load_run", "replay_data", "write_replay"]

#: Decimals kept in the embedded data (0.1 mm, 1e-4 rad): far below what a screen shows.
DECIMALS = 4


def load_run(source: str | Path):
    """The scenario and log of a saved run: ``source`` is an output folder of
    ``erg simulate`` (``log.npz`` and ``metrics.json``) or its ``log.npz``. The scenario
    is reloaded from the source file ``metrics.json`` names (else its built-in name),
    with the run's duration."""
    from .scenarios import load

    source = Path(source)
    log_path = source / "log.npz" if source.is_dir() else source
    if not log_path.is_file():
        raise ValueError(f"no log.npz at {source}")
    metrics_path = log_path.with_name("metrics.json")
    if not metrics_path.is_file():
        raise ValueError(f"{log_path} has no metrics.json beside it: cannot tell which scenario ran")
    metrics = json.loads(metrics_path.read_text(encoding="utf-8"))
    scenario_file = Path(metrics.get("source", ""))
    scenario = load(scenario_file if scenario_file.is_file() else metrics["scenario"])
    scenario = scenario.with_duration(metrics["duration"])
    with np.load(log_path) as data:
        log = {k: data[k] for k in data.files}
    return scenario, log


def _frames(t: np.ndarray, fps: float) -> np.ndarray:
    """Indices of the ticks shown: one per 1/fps s of simulated time, and the last."""
    if t.size == 0:
        raise ValueError("the log is empty: nothing to replay")
    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps}")
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    # The tick nearest each 1/fps step (33 or 34 ticks apart at 30 fps and 1 kHz).
    idx = np.unique(np.round(np.arange(0.0, t[-1] - t[0], 1.0 / fps) / dt).astype(np.int64))
    return np.append(idx[idx < t.size - 1], t.size - 1)


def _shape_params(shape: dict[str, Any]) -> dict[str, Any]:
    """The geometric keys of a robot shape or scene obstacle, JSON-ready."""
    out = {"kind": shape["kind"]}
    for key in ("radius", "p0", "p1", "center", "pose", "half_extents", "normal", "offset"):
        if key in shape:
            out[key] = np.round(np.asarray(shape[key], dtype=float), DECIMALS).tolist()
    return out


def replay_data(scenario, log: dict[str, np.ndarray], fps: float = 30.0) -> dict[str, Any]:
    """The JSON-ready data of a replay of ``log`` (``erg.sim.simulate``'s) of ``scenario``."""
    from .sim import scripted_motion

    robot = scenario.build_robot()
    scene, ids = scenario.build_scene()
    place = scripted_motion(scenario, scene, ids)
    idx = _frames(log["t"], fps)
    shapes = robot.shapes
    links = list(dict.fromkeys(s["frame"] for s in shapes))  # the frames that carry a shape

    # What moves: the scripted obstacles and every shape of every person.
    moving = {oid for oid, ob in zip(ids, scenario.obstacles) if ob.motion is not None}
    for hid in scene.human_ids:
        moving.update(scene.human_shapes(hid))
    place(float(log["t"][0]))
    obstacles = [dict(_shape_params(o), id=o["id"], group=o["group"], moving=o["id"] in moving)
                 for o in scene.obstacles()]
    moving_ids = [o["id"] for o in obstacles if o["moving"]]

    def poses(q: np.ndarray) -> list[list[float]]:
        # Rows of the 3×4 [R | p] of each link frame, row-major.
        return [np.round(robot.frame_placement(q, f)[:3, :4], DECIMALS).ravel().tolist() for f in links]

    frame_poses, ghost_poses, moving_params, closest = [], [], [], []
    for k in idx:
        t = float(log["t"][k])
        q = log["q"][k]
        place(t)
        frame_poses.append(poses(q))
        ghost_poses.append(poses(log["q_v"][k]))
        by_id = {o["id"]: o for o in scene.obstacles()}
        moving_params.append([_shape_params(by_id[i]) for i in moving_ids])
        d = robot.distances(q, scene)
        env = np.flatnonzero(np.asarray(d["kind"]) != 2)  # obstacles and people, not self
        if env.size:
            j = env[np.argmin(d["distance"][env])]
            closest.append({
                "distance": round(float(d["distance"][j]), DECIMALS + 2),
                "a": np.round(d["point_robot"][j], DECIMALS).tolist(),
                "b": np.round(d["point_other"][j], DECIMALS).tolist(),
            })
        else:
            closest.append(None)

    names = [str(c) for c in log["class_names"]]

    def column(key: str, decimals: int = DECIMALS + 2) -> list:
        values = np.asarray(log[key], dtype=float)[idx]
        # JSON has no inf: a distance to nothing is null.
        return [None if not np.isfinite(v) else v for v in np.round(values, decimals).tolist()]

    return {
        "scenario": scenario.name,
        "robot": robot.name,
        "duration": float(scenario.duration),
        "fps": fps,
        "tick": idx.tolist(),
        "t": np.round(log["t"][idx], 6).tolist(),
        "q": np.round(log["q"][idx], DECIMALS + 2).tolist(),
        "q_v": np.round(log["q_v"][idx], DECIMALS + 2).tolist(),
        "ee": np.round(log["ee_position"][idx], DECIMALS + 2).tolist(),
        "delta": column("delta"),
        "limiting": [names[int(i)] for i in log["limiting"][idx]],
        "min_obstacle_distance": column("min_obstacle_distance"),
        "min_human_distance": column("min_human_distance"),
        "min_self_distance": column("min_self_distance"),
        "links": links,
        "shapes": [dict(_shape_params(s), link=links.index(s["frame"]), name=s["name"]) for s in shapes],
        "poses": frame_poses,
        "ghost_poses": ghost_poses,
        "obstacles": obstacles,
        "moving_ids": moving_ids,
        "moving": moving_params,
        "closest": closest,
    }


def _asset(name: str) -> str:
    return resources.files(__package__).joinpath("_replay", name).read_text(encoding="utf-8")


def _inline_script(code: str) -> str:
    # A "</script" inside the code would end the element early.
    return "<script>\n" + code.replace("</script", "<\\/script") + "\n</script>"


def write_replay(source, path: str | Path, fps: float = 30.0) -> Path:
    """Write the replay page of a run to ``path`` and return it.

    Args:
        source: an ``erg.sim.SimResult``, or a saved run: its output folder or ``log.npz``
            (:func:`load_run`).
        path: the HTML file to write (its folder is created).
        fps: frames per simulated second.
    """
    if hasattr(source, "log") and hasattr(source, "scenario"):
        scenario, log = source.scenario, source.log
    else:
        scenario, log = load_run(source)
    data = replay_data(scenario, log, fps)
    payload = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    page = _asset("replay.html").replace("{{TITLE}}", f"erg replay: {scenario.name}")
    page = page.replace("{{THREE}}", _inline_script(_asset("three.min.js")))
    page = page.replace("{{ORBIT}}", _inline_script(_asset("OrbitControls.js")))
    page = page.replace("{{VIEWER}}", _inline_script(_asset("viewer.js")))
    page = page.replace("{{DATA}}", payload)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(page, encoding="utf-8")
    return out
