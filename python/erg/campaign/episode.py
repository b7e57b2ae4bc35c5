"""One episode, run: the one function every executor calls (:func:`run_episode`).

The episode's scenario goes through its own file text: it is drawn
(``erg.campaign.sampling``), written as TOML and parsed back, and the run is of the parsed
text, so that the file a campaign writes for an episode replays it bit for bit with
``erg simulate`` (wall-clock step times aside).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from ..scenarios import Scenario, parse
from .sampling import sample_episode

try:  # Python >= 3.11
    import tomllib as _toml
except ModuleNotFoundError:  # pragma: no cover - Python 3.10 fallback
    import tomli as _toml  # type: ignore[no-redef]

__all__ = ["contact", "episode_name", "episode_scenario", "episode_text", "flatten", "run_episode"]


def episode_name(index: int) -> str:
    """The scenario name (and file stem) of episode ``index``."""
    return f"episode-{index:06d}"


def episode_text(spec: dict[str, Any], seed: int, index: int) -> tuple[str, dict[str, Any]]:
    """Episode ``index`` as scenario-file text, and what was drawn (``sample_episode``'s info)."""
    data, info = sample_episode(spec, seed, index)
    header = (f"# erg campaign episode {index} of seed {seed}: replay with\n"
              f"#   erg simulate {episode_name(index)}.toml\n")
    return header + tomli_w.dumps(data), info


def episode_scenario(text: str, index: int) -> Scenario:
    """The scenario of an episode's file text (source: ``episode-NNNNNN.toml``)."""
    return parse(_toml.loads(text), Path(f"{episode_name(index)}.toml"))


def flatten(metrics: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """``metrics`` (nested tables) as one flat row: keys joined by ".", lists as JSON text."""
    row: dict[str, Any] = {}
    for key, value in metrics.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            row.update(flatten(value, f"{name}."))
        elif isinstance(value, list):
            row[name] = json.dumps(value)
        else:
            row[name] = value
    return row


def contact(log: dict[str, np.ndarray]) -> dict[str, Any]:
    """The first tick at which the arm touches an obstacle or a person (a distance
    violation), and what the arm was doing: ``contact.time`` (s), ``contact.arm_speed``
    (rad/s, its fastest joint), ``contact.halted_for`` (s of Δ = 0 up to it); all None
    without contact. A contact with the arm at rest after a halt is an obstacle or a
    person moving into the stopped arm, which no reference governor can prevent."""
    touching = np.flatnonzero(log["min_obstacle_distance"] < 0.0)
    if touching.size == 0:
        return {"contact.time": None, "contact.arm_speed": None, "contact.halted_for": None}
    k = int(touching[0])
    moving = np.flatnonzero(log["delta"][: k + 1] > 0.0)
    start = 0 if moving.size == 0 else int(moving[-1]) + 1
    return {"contact.time": float(log["t"][k]), "contact.arm_speed": float(np.abs(log["dq"][k]).max()),
            "contact.halted_for": float(log["t"][k] - log["t"][start]) if start <= k else 0.0}


def run_episode(spec: dict[str, Any], seed: int, index: int) -> dict[str, Any]:
    """Draw and simulate episode ``index``: its row.

    Args:
        spec: a parsed spec (``erg.campaign.spec.load_spec``).
        seed: the campaign's seed.
        index: the episode.

    Returns:
        ``index``, ``seed``, what was drawn (``erg.campaign.sampling.sample_episode``'s
        info), ``wall_time`` (s, the whole episode), and every metric of ``erg simulate``'s
        ``metrics.json``, flattened (:func:`flatten`: ``classes.obstacles.worst_margin``,
        ``target.reached_time``, ``halts.halts`` as JSON text, ...), and the first
        contact (:func:`contact`).
    """
    from ..sim import simulate  # the governor and the plant: what a worker needs, not a reader

    t0 = time.perf_counter()
    text, info = episode_text(spec, seed, index)
    result = simulate(episode_scenario(text, index))
    return {"index": index, "seed": seed, **info, "wall_time": time.perf_counter() - t0, **flatten(result.metrics),
            **contact(result.log)}
